//! The run-time half of flebot, for any arm: the composite [`controller`], the [`plant`]
//! simulator, the payload [`estimator`], the full law's design ([`fast`]) and the
//! [`Data`](data) workspace, over the contract generated models implement
//! ([`flebot_contract`], re-exported here whole: [`ArmModel`], [`ControlModel`], [`math`],
//! [`Singular`], …). It knows no arm and has no build script: a user's crate generates its
//! model with `flebot-codegen` in its own `build.rs` and includes it with [`include_model!`]:
//!
//! ```ignore
//! // build.rs
//! fn main() -> Result<(), flebot_codegen::Error> {
//!     flebot_codegen::compile_spec("arm.toml")
//! }
//! // src/main.rs
//! pub mod arm {
//!     flebot_runtime::include_model!("arm");
//! }
//! ```
//!
//! With the default `std` feature off it is `#![no_std]` and uses `libm`. Generated code
//! names the contract and nalgebra through this crate ([`nalgebra`]), so a user depends on
//! this crate alone and need not pin nalgebra's version.
#![cfg_attr(not(feature = "std"), no_std)]

pub use flebot_contract::*;

/// Include the module that `flebot_codegen` generated for the model `$name` (the spec's
/// `[model] name`, or a variant's name) from `OUT_DIR`:
/// `pub mod arm { flebot_runtime::include_model!("arm"); }`, like `tonic::include_proto!`.
#[macro_export]
macro_rules! include_model {
    ($name:literal) => {
        include!(concat!(env!("OUT_DIR"), "/", $name, ".rs"));
    };
}

pub mod controller;
pub mod data;
pub mod estimator;
pub mod fast;
pub mod measurement;
pub mod observer;
pub mod plant;
pub mod stiffness;

pub use measurement::Measurement;
