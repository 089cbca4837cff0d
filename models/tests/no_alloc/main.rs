//! No allocation: every generated model function, every controller tick (each law and
//! failure) and plant step, counted by `allocation-counter`'s global allocator (which every
//! test binary of this crate links), and the soak (faults of eight kinds, ignored: minutes).
//! A binary of its own, apart from the other tests of this crate.

#[path = "../common/mod.rs"]
mod common;
#[path = "../common/trials.rs"]
mod trials;

mod controller;
mod model_functions;
mod pose;
mod pose_posture;
mod soak;
