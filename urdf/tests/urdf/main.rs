//! The URDF library: the fixtures of benches/peer/urdf against Pinocchio's stored values,
//! locks, mimic joints, the default tip and branches, the real robots, and the shipped specs
//! the importer wrote. One test binary (the command's own tests are in the root's
//! `tests/cli/urdf.rs`); see `tests/README.md` at the root.

mod beam_rotation;
mod common;
mod fixtures;
mod fuzz_corpus;
mod hostile;
mod lock_and_branches;
mod real_robots;
mod shipped_specs;
