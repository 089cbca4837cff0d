//! The run-time half of flebot, for any arm: the [`ArmModel`] trait that generated models
//! implement, the composite [`controller`], the [`plant`] simulator, the [`math`] functions
//! generated code calls (std or libm) and the [`Data`](data) workspace. It knows no arm and
//! has no build script: a user's crate generates its model with `flebot-codegen` in its own
//! `build.rs` and includes it with [`include_model!`]:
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
//! names nalgebra through this crate ([`nalgebra`]), so a user need not pin its version.
#![cfg_attr(not(feature = "std"), no_std)]

pub use nalgebra;
use nalgebra::{SMatrix, SVector};

/// Include the module that `flebot_codegen` generated for the model `$name` (the spec's
/// `[model] name`, or a variant's name) from `OUT_DIR`:
/// `pub mod arm { flebot_runtime::include_model!("arm"); }`, like `tonic::include_proto!`.
#[macro_export]
macro_rules! include_model {
    ($name:literal) => {
        include!(concat!(env!("OUT_DIR"), "/", $name, ".rs"));
    };
}

/// The speed-reference motor drivers of a joint set, `τ = Ψ (V_ref − Ω θ̇)` (eq 11): the
/// spec's `[actuators]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drivers<const NR: usize> {
    /// Ψ, N·m/V per joint.
    pub psi: [f64; NR],
    /// Ω, V·s/rad per joint.
    pub omega: [f64; NR],
}

#[macro_use]
pub mod functions;
pub mod controller;
pub mod data;
pub mod estimator;
pub mod fast;
pub mod math;
pub mod observer;
pub mod plant;
pub mod stiffness;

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

/// A run-time parameter of a generated model: what `PARAM_INFO` lists, field by field of the
/// generated `Params`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamInfo {
    pub name: &'static str,
    /// The spec's unit (`"kg"`, `"N*m^2"`; empty when it gives none).
    pub unit: &'static str,
    /// The spec's source (empty when it gives none).
    pub source: &'static str,
    /// The spec's value: the default.
    pub default: f64,
    /// What the unit makes the parameter (`"a mass"`, …) when it must be > 0.
    pub positive: Option<&'static str>,
}

impl ParamInfo {
    /// Check a value for this parameter: finite, and > 0 where the unit says so.
    pub fn check(&self, value: f64) -> Result<(), ParamError> {
        if !value.is_finite() {
            return Err(ParamError::NotFinite {
                name: self.name,
                value,
            });
        }
        match self.positive {
            Some(what) if !(value > 0.0) => Err(ParamError::NotPositive {
                name: self.name,
                value,
                what,
                unit: self.unit,
            }),
            _ => Ok(()),
        }
    }
}

/// A run-time parameter value that a generated model refuses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamError {
    /// The model has no run-time parameter of that name (it is folded, or does not exist).
    Unknown,
    NotFinite {
        name: &'static str,
        value: f64,
    },
    /// The unit makes it `what` (a mass, a stiffness, …), which must be > 0.
    NotPositive {
        name: &'static str,
        value: f64,
        what: &'static str,
        unit: &'static str,
    },
    /// Every parameter is valid on its own, but a value that depends on them (e.g. a
    /// reciprocal of a sum) is not finite.
    NonFiniteModel,
}

impl core::fmt::Display for ParamError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ParamError::Unknown => write!(f, "no such run-time parameter"),
            ParamError::NotFinite { name, value } => {
                write!(f, "parameter {name} = {value} is not finite")
            }
            ParamError::NotPositive {
                name,
                value,
                what,
                unit,
            } => write!(
                f,
                "parameter {name} = {value} is {what} ({unit}): it must be > 0"
            ),
            ParamError::NonFiniteModel => write!(
                f,
                "these parameter values make a model quantity that is not finite"
            ),
        }
    }
}

impl core::error::Error for ParamError {}

// `ControlTerms`: the outputs of `control_terms` in the table of generated functions.
model_functions!(control_terms);

/// The inputs of one generated controller tick ([`ArmModel::control_tick`]) beside the
/// measurement: the reference, the integrator state and the law's coefficients (filled by the
/// [`controller`] from its settings).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlInput<const NR: usize, const NF: usize> {
    /// Desired tip position p_d and its derivatives.
    pub p_d: SVector<f64, NR>,
    pub p_dot_d: SVector<f64, NR>,
    pub p_ddot_d: SVector<f64, NR>,
    /// z = ∫(p_d − p) dt.
    pub z: SVector<f64, NR>,
    /// χ1 = ∫(e − ē) dt.
    pub chi1: SVector<f64, NF>,
    pub kp: SMatrix<f64, NR, NR>,
    pub ki: SMatrix<f64, NR, NR>,
    /// The drivers' Ω, V·s/rad.
    pub omega: SVector<f64, NR>,
    /// `(1 − 2a + a² + b²) / Ts²` per deflection (the pole pair a ± b j), eq (46).
    pub c1: SVector<f64, NF>,
    /// `(2 − 2a) / Ts` per deflection.
    pub c2: SVector<f64, NF>,
    /// Stiffness factor of K1: 1 (physical time) or 1/k (as printed).
    pub kappa: f64,
    pub ts: f64,
    /// 1 for eq (18) with the motion terms, 0 for gravity only.
    pub eq18: f64,
    /// 1 for the commanded slow acceleration, 0 for the desired one.
    pub commanded: f64,
}

impl<const NR: usize, const NF: usize> Default for ControlInput<NR, NF> {
    fn default() -> Self {
        ControlInput {
            p_d: SVector::zeros(),
            p_dot_d: SVector::zeros(),
            p_ddot_d: SVector::zeros(),
            z: SVector::zeros(),
            chi1: SVector::zeros(),
            kp: SMatrix::zeros(),
            ki: SMatrix::zeros(),
            omega: SVector::zeros(),
            c1: SVector::zeros(),
            c2: SVector::zeros(),
            kappa: 1.0,
            ts: 1.0,
            eq18: 1.0,
            commanded: 0.0,
        }
    }
}

/// What one generated controller tick computes (see [`ArmModel::control_tick`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOutput<const NR: usize, const NF: usize> {
    /// Gross-motion command Ω ∘ J_θ⁻¹ u, eq (13), before the driver limit.
    pub v_refg: SVector<f64, NR>,
    /// Vibration command Ω ∘ M21⁺ (K1 χ1 + K2 χ2), eq (47).
    pub v_reff: SVector<f64, NR>,
    /// p_d − p.
    pub err: SVector<f64, NR>,
    /// χ2 = e − ē.
    pub chi2: SVector<f64, NF>,
    /// ē of eq (18).
    pub e_bar: SVector<f64, NF>,
    /// σ̂ = 1/‖J_θ⁻¹‖_F (not finite or 0 where J_θ is singular).
    pub sigma: f64,
    /// Ω ∘ J_θ⁻¹ K_I z and Ω ∘ J_θ⁻¹ K_I (p_d − p) Ts: the integrator bound's voltages.
    pub vz_held: SVector<f64, NR>,
    pub vz_step: SVector<f64, NR>,
    /// Ω ∘ M21⁺ K1 χ1 and Ω ∘ M21⁺ K1 χ2 Ts.
    pub vchi_held: SVector<f64, NR>,
    pub vchi_step: SVector<f64, NR>,
}

impl<const NR: usize, const NF: usize> Default for ControlOutput<NR, NF> {
    fn default() -> Self {
        ControlOutput {
            v_refg: SVector::zeros(),
            v_reff: SVector::zeros(),
            err: SVector::zeros(),
            chi2: SVector::zeros(),
            e_bar: SVector::zeros(),
            sigma: 0.0,
            vz_held: SVector::zeros(),
            vz_step: SVector::zeros(),
            vchi_held: SVector::zeros(),
            vchi_step: SVector::zeros(),
        }
    }
}

/// A generated arm model with `NR` joints and `NF` deflections (tip dimension `NR`).
/// Every function writes into caller-provided fixed-size buffers: no allocation.
pub trait ArmModel<const NR: usize, const NF: usize>: Clone + Default {
    /// The generated `Params`: one `f64` field per run-time parameter (empty when all are
    /// folded).
    type Params: Clone + Copy + Default + core::fmt::Debug + PartialEq;
    const NAME: &'static str;
    /// Sampling period, s.
    const TS: f64;
    /// Closed-loop poles [a, b] per deflection (a ± b j).
    const POLES: [[f64; 2]; NF];
    const KP: [f64; NR];
    const KI: [f64; NR];
    /// The motor drivers (`None` when the spec has no `[actuators]`: the model functions
    /// work, but the controller and the plant, which speak in driver voltages, refuse it).
    const DRIVERS: Option<Drivers<NR>>;
    const VOLTAGE_LIMIT: Option<f64>;
    const SINGULARITY_THRESHOLD: Option<f64>;
    /// The run-time parameters, in the order of the fields of [`ArmModel::Params`].
    const PARAM_INFO: &'static [ParamInfo];

    /// The run-time parameters in force.
    fn params(&self) -> &Self::Params;
    /// Replace them (checked); on an error the model is unchanged. Computes what depends on
    /// the parameters alone, once.
    fn set_params(&mut self, p: Self::Params) -> Result<(), ParamError>;
    /// One run-time parameter by name.
    fn param(&self, name: &str) -> Option<f64>;
    /// Set one run-time parameter by name (checked); on an error the model is unchanged.
    fn set_param(&mut self, name: &str, value: f64) -> Result<(), ParamError>;
    /// Scale factor k of eq (14).
    fn scale(&self) -> f64;

    // The model functions: one method per entry of the table of generated functions
    // ([`functions`]), with its doc, inputs, outputs and fallibility.
    model_functions!(trait_methods);
}
