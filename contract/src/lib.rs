//! The contract between flebot's generator, the code it generates and the runtime that runs
//! it: the traits a generated model implements ([`ArmModel`], the arm's dynamics;
//! [`TipModel`], a point tip and its Jacobians; [`ControlModel`], the composite law's terms
//! and generated ticks; [`PoseModel`], a frame tip for pose tasks), the table of
//! generated functions they are expanded from ([`functions`], with [`FunctionId`](functions::FunctionId)),
//! the scalar functions generated code calls ([`math`]: std or libm), the types generated
//! signatures name ([`Singular`], [`ParamInfo`], [`ParamError`], [`Drivers`], [`ControlInput`],
//! [`ControlOutput`], [`ControlTerms`], [`PoseInput`], [`PoseOutput`]) and the one statement of eq (46)'s coefficients
//! ([`eq46_coefficients`]).
//!
//! It is what `flebot-codegen` (so every build script) and generated code depend on, and
//! nothing else: no controller, no plant, no random numbers. Generated code names it through
//! one path, by default `::flebot_runtime`, which re-exports all of it (a user's crate
//! depends on the runtime alone); `::flebot_contract` works as well.
//!
//! With the default `std` feature off it is `#![no_std]` and [`math`] is `libm`'s. It
//! re-exports [`nalgebra`], so that generated code (and a user) need not pin its version.
#![cfg_attr(not(feature = "std"), no_std)]

pub use nalgebra;

#[macro_use]
pub mod functions;
mod law;
pub mod math;
mod model;
mod params;
mod pose_law;

pub use law::{eq46_coefficients, ControlInput, ControlModel, ControlOutput, ControlTerms};
pub use model::{ArmModel, Drivers, PoseModel, TipModel};
pub use params::{ParamError, ParamInfo};
pub use pose_law::{PoseInput, PoseOutput};

/// A factorisation in a generated function met a non-positive pivot: the matrix is singular
/// at this configuration (or an input was not finite).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Singular {
    /// Which matrix, e.g. "M22(theta, 0)".
    pub matrix: &'static str,
    /// 1-based pivot of its LDLᵀ factorisation.
    pub pivot: usize,
}

impl core::fmt::Display for Singular {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{} is singular here (LDLᵀ pivot {} not positive)",
            self.matrix, self.pivot
        )
    }
}

impl core::error::Error for Singular {}
