//! The dynamics contract: what a generated model of an arm is, whatever law controls it.

use crate::{ParamError, ParamInfo};

/// The speed-reference motor drivers of a joint set, `τ = Ψ (V_ref − Ω θ̇)` (eq 11): the
/// spec's `[actuators]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drivers<const NR: usize> {
    /// Ψ, N·m/V per joint.
    pub psi: [f64; NR],
    /// Ω, V·s/rad per joint.
    pub omega: [f64; NR],
}

/// A generated arm model with `NR` joints and `NF` deflections (tip dimension `NR`): its
/// kinematics, dynamics, drivers and run-time parameters, what the plant simulator, the
/// parameter estimator and any control law read. Every function writes into caller-provided
/// fixed-size buffers: no allocation. The paper's law's terms are [`ControlModel`](crate::ControlModel).
pub trait ArmModel<const NR: usize, const NF: usize>: Clone + Default {
    /// The generated `Params`: one `f64` field per run-time parameter (empty when all are
    /// folded).
    type Params: Clone + Copy + Default + core::fmt::Debug + PartialEq;
    const NAME: &'static str;
    /// Sampling period of the arm's digital control, s (the period the drivers hold a
    /// command for).
    const TS: f64;
    /// The motor drivers (`None` when the spec has no `[actuators]`: the model functions
    /// work, but the controller and the plant, which speak in driver voltages, refuse it).
    const DRIVERS: Option<Drivers<NR>>;
    /// The drivers' voltage limit, V.
    const VOLTAGE_LIMIT: Option<f64>;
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
    // ([`functions`](crate::functions)) of part `dynamics`, with its doc, inputs, outputs and
    // fallibility.
    model_functions!(trait_methods, dynamics);
}
