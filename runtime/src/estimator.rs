//! An online estimate of the payload: recursive least squares with forgetting on the
//! equations of motion, which are linear in a point mass carried by the arm.
//!
//! # The regression
//!
//! The deflection rows of the equations of motion,
//! `M21 θ̈ + M22 ë + h2 + g2 + ∂U/∂e = −D ė`, and the joint rows,
//! `M11 θ̈ + M12 ë + h1 + g1 + ∂U/∂θ = Ψ (V_ref − Ω θ̇)`, are affine in the mass of a point
//! body: `M`, `h` and `g` are sums over the bodies of terms linear in each mass, and `U`, `D`
//! and the drivers do not depend on it. Write `f(m) = M(m) q̈ + h(m) + g(m)` per row; then
//! `f(m) = f(m_a) + (m − m_a) φ` with the regressor `φ = (f(m_b) − f(m_a)) / (m_b − m_a)`, computed
//! generically by evaluating the generated functions on a scratch copy of the caller's model
//! with the parameter set to `m_a` and to `m_b` (the settings' `min` and `max`). Each row gives
//! `m φ = y` with
//! - deflection rows: `y = m_a φ − f(m_a) − ∂U/∂e − D ė`,
//! - joint rows: `y = m_a φ − f(m_a) − ∂U/∂θ + τ`.
//!
//! # No raw derivative
//!
//! The accelerations are second central differences of the sampled encoders and strain
//! gauges over the last three samples, `(q_k − 2 q_{k−1} + q_{k−2}) / Ts²`: the average of
//! `q̈` over `[t_{k−2}, t_k]` with a triangular weight centred at `t_{k−1}`. Every other term is
//! evaluated at `t_{k−1}` (its triangular average to `O(Ts² f̈ / 12)`); for the joint rows the
//! torque's held command enters as the triangular average of the two commands held over the
//! window, `(V_{[k−2, k−1]} + V_{[k−1, k]}) / 2`, which is exact for a zero-order hold, and
//! its back-emf term `Ω θ̇` the triangular average `(θ_k − θ_{k−2}) / (2 Ts)` (see
//! [`RowInput::tau`]: the drivers' time constant is shorter than `Ts`). Each
//! sample's row equation `m φ_k = y_k` therefore holds to second order in `Ts` before any
//! filtering, and both sides are then passed through the same unity-gain low-pass
//! `G(z) = ((1 − a) / (1 − a z⁻¹))²`, `a = exp(−λ Ts)`: since `G` is linear and `m` constant,
//! `m G[φ] = G[y]` holds as well, while `G` removes the noise that the differences amplify
//! (the raw second difference is used only through `G`, whose product with the difference
//! operator is a proper, bounded filter). The velocities inside `h` and `D ė` are the
//! tachometers' `θ̇_{k−1}` and the central difference `(e_k − e_{k−2}) / (2 Ts)`, also used
//! only through `G`.
//!
//! # Which rows
//!
//! Both row sets identify the payload to a fraction of a percent on a model-exact plant,
//! with the default sensor noise, moving or at rest (`models/tests/runtime/estimator.rs`). They
//! differ in what a model error does to them: the deflection rows hold `∂U/∂e = K e`, so a
//! stiffness error of ±20 % biases the estimate by −90 % to +220 % (FLEBOT II, 0.1–0.8 kg),
//! while the joint rows, which see the payload through its weight and inertia on the joints,
//! stay within 0.4 % under the same error; they rely instead on the drivers' `Ψ`, `Ω`, the
//! rotor inertias and no joint friction. The default is the joint rows alone
//! (`deflection_weight` 0, `joint_weight` 1); mixing both (weights 1 and 10) still carries
//! most of the stiffness bias.
//!
//! # The estimator
//!
//! Scalar RLS in information form with forgetting factor `λ_f`: with `s = G[φ]ᵀ W G[φ]`
//! (`W = diag(w_e … w_e, w_j … w_j)`: the deflection rows weighted by `deflection_weight`,
//! the joint rows by `joint_weight`), `R ← λ_f R + s`,
//! `m̂ ← m̂ + G[φ]ᵀ W (G[y] − G[φ] m̂) / R`. Bounded:
//! - an update happens only when `s ≥ min_excitation` (the dead zone: an uninformative
//!   sample neither moves the estimate nor forgets, so the covariance `P = 1/R` cannot wind
//!   up while the arm is not excited);
//! - a sample no arm produces is not used: a regressor above `max_regressor` (a deflection
//!   row's `φ` is the payload's acceleration, gravity included, projected on the
//!   deflections; a joint row's, that acceleration times a lever arm), or a sample with a
//!   large part of `y` along `φ` that no payload in `[min, max]` explains (the `outlier`
//!   gate). Both gates
//!   apply to each raw sample, which is then refused with [`EstimatorError::Implausible`]
//!   and never enters the filter (where a burst of garbage would linger for many filter
//!   time constants and pin `R` at its bound), and to the filtered rows;
//! - `P` is clamped to `[p_min, p_max]` (`p_min` keeps the estimate able to follow a change);
//! - `m̂` is clamped to `[min, max]`;
//! - every input is checked first: a NaN, an infinity or a measurement beyond its range
//!   returns a typed [`EstimatorError`] and leaves everything untouched (the sample is
//!   dropped and the difference window restarts, so a dropped sample never enters a
//!   difference); a regression row that comes out non-finite does the same.
//!
//! No allocation, no panic, no_std: the state is a few fixed-size vectors, the model is
//! cloned onto the stack.
//!
//! This file is long: one estimator: its module doc states the regression, the filters and the
//! gates, and the code is their one state machine.

use nalgebra::{SMatrix, SVector};

use crate::Measurement;
use crate::{math, ArmModel, ParamError};

/// Settings of a [`PayloadEstimator`] (checked by [`PayloadEstimator::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EstimatorSettings<const NF: usize> {
    /// The run-time parameter that is the payload (a name of `A::PARAM_INFO`, e.g. the
    /// experiment's `[payload] parameter`).
    pub parameter: &'static str,
    /// Sampling period, s.
    pub ts: f64,
    /// Bounds of the estimate, in the parameter's unit (`0 < min < max`); they are also the
    /// two values the regressor is evaluated at.
    pub min: f64,
    pub max: f64,
    /// The first estimate (in `[min, max]`).
    pub initial: f64,
    /// Forgetting factor `λ_f` in `(0, 1]` (memory about `Ts / (1 − λ_f)` s).
    pub forgetting: f64,
    /// Bandwidth `λ` of the low-pass `G`, rad/s (`0 < λ Ts ≤ 1`).
    pub bandwidth: f64,
    /// Bounds of the covariance `P = 1/R` (`0 < p_min ≤ p_max`, finite), and its first value.
    pub p_min: f64,
    pub p_max: f64,
    pub p_initial: f64,
    /// Samples the low-pass runs after a (re)start before the first update (it starts from
    /// the first row set, whose accelerations are raw: the filter must forget them first).
    pub warmup: u32,
    /// The dead zone: no update while `G[φ]ᵀ W G[φ]` is below this (≥ 0).
    pub min_excitation: f64,
    /// The largest plausible regressor `‖G[φ]‖_W`: a deflection row's `φ` is a force per kg,
    /// an acceleration of the payload (m/s²) projected on the deflections, so this bounds the
    /// accelerations (gravity included) the arm can give its payload. A sample beyond it is
    /// data no arm produces and is not used (> 0; infinite: no bound).
    pub max_regressor: f64,
    /// The outlier gate: a sample is not used when the part of its `y` along `φ` that no
    /// value in `[min, max]` explains, `|m_s − clamp(m_s, min, max)| ‖φ‖_W` with the sample's
    /// own least-squares value `m_s = φᵀ W y / φᵀ W φ`, exceeds
    /// `outlier · (max − min) · max_regressor` (what the whole range of payloads under the
    /// largest plausible acceleration explains). An absolute test: a sample with a small
    /// regressor has a noisy `m_s` but carries little weight, and passes (≥ 0; infinite: no
    /// gate).
    pub outlier: f64,
    /// Weight of the deflection rows (≥ 0; 0: joint rows only).
    pub deflection_weight: f64,
    /// Weight of the joint rows (≥ 0; 0: deflection rows only). One of the two weights must
    /// be > 0.
    pub joint_weight: f64,
    /// The structural damping `D` on `ė` the model assumes, N·s/m per deflection (≥ 0).
    pub damping: [f64; NF],
    /// Admissible ranges of the measurement (> 0; infinite: none): `|e_i|`, `|θ̇_i|` and
    /// `|V_ref,i|` above them are rejected.
    pub max_deflection: f64,
    pub max_joint_rate: f64,
    pub max_voltage: f64,
}

impl<const NF: usize> EstimatorSettings<NF> {
    /// The defaults for the parameter `parameter` sampled every `ts`: bounds 0.01–5, start
    /// 0.3, `λ_f` = 0.995, `λ` = 20 rad/s, a warm-up of 32 samples, `P` in `[1e-9, 1]`
    /// starting at 1, dead zone 1e-6, regressor bound 100, outlier gate 0.5, the joint rows
    /// alone (see the module doc), no damping, no range limits.
    pub fn new(parameter: &'static str, ts: f64) -> Self {
        EstimatorSettings {
            parameter,
            ts,
            min: 0.01,
            max: 5.0,
            initial: 0.3,
            forgetting: 0.995,
            bandwidth: 20.0,
            p_min: 1e-9,
            p_max: 1.0,
            p_initial: 1.0,
            warmup: 32,
            min_excitation: 1e-6,
            max_regressor: 100.0,
            outlier: 0.5,
            deflection_weight: 0.0,
            joint_weight: 1.0,
            damping: [0.0; NF],
            max_deflection: f64::INFINITY,
            max_joint_rate: f64::INFINITY,
            max_voltage: f64::INFINITY,
        }
    }

    fn validate<A: ArmModel<NR, NF>, const NR: usize>(
        &self,
    ) -> Result<usize, EstimatorSettingsError> {
        let bad = |setting, value| Err(EstimatorSettingsError::Bad { setting, value });
        let index = A::PARAM_INFO
            .iter()
            .position(|p| p.name == self.parameter)
            .ok_or(EstimatorSettingsError::UnknownParameter {
                name: self.parameter,
            })?;
        let info = &A::PARAM_INFO[index];
        for (setting, v) in [("min", self.min), ("max", self.max)] {
            if info.check(v).is_err() || !(v > 0.0) {
                return bad(setting, v);
            }
        }
        if !(self.max > self.min) {
            return bad("max", self.max);
        }
        let positive = [
            ("ts", self.ts),
            ("bandwidth", self.bandwidth),
            ("p_min", self.p_min),
            ("p_max", self.p_max),
        ];
        for (setting, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(setting, v);
            }
        }
        if !(self.initial >= self.min && self.initial <= self.max) {
            return bad("initial", self.initial);
        }
        if !(self.forgetting > 0.0 && self.forgetting <= 1.0) {
            return bad("forgetting", self.forgetting);
        }
        if !(self.bandwidth * self.ts <= 1.0) {
            return bad("bandwidth", self.bandwidth);
        }
        if !(self.p_max >= self.p_min) {
            return bad("p_max", self.p_max);
        }
        if !(self.p_initial >= self.p_min && self.p_initial <= self.p_max) {
            return bad("p_initial", self.p_initial);
        }
        for (setting, v) in [
            ("min_excitation", self.min_excitation),
            ("deflection_weight", self.deflection_weight),
            ("joint_weight", self.joint_weight),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(setting, v);
            }
        }
        if !(self.deflection_weight > 0.0 || self.joint_weight > 0.0) {
            return bad("deflection_weight", self.deflection_weight);
        }
        if self.joint_weight > 0.0 && A::DRIVERS.is_none() {
            // The joint rows need the drivers' torque.
            return bad("joint_weight", self.joint_weight);
        }
        if let Some(&d) = self.damping.iter().find(|d| !(d.is_finite() && **d >= 0.0)) {
            return bad("damping", d);
        }
        if !(self.outlier >= 0.0) {
            return bad("outlier", self.outlier);
        }
        for (setting, v) in [
            ("max_regressor", self.max_regressor),
            ("max_deflection", self.max_deflection),
            ("max_joint_rate", self.max_joint_rate),
            ("max_voltage", self.max_voltage),
        ] {
            if !(v > 0.0) {
                return bad(setting, v);
            }
        }
        Ok(index)
    }
}

/// The `&'static str` of `A`'s run-time parameter `name` (what [`EstimatorSettings::parameter`]
/// takes, e.g. from an experiment's `[payload] parameter`), or `None` when `A` has none of
/// that name.
pub fn parameter_name<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    name: &str,
) -> Option<&'static str> {
    A::PARAM_INFO
        .iter()
        .find(|p| p.name == name)
        .map(|p| p.name)
}

/// A setting of the estimator that failed validation, naming the setting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EstimatorSettingsError {
    /// The model has no run-time parameter of this name.
    UnknownParameter { name: &'static str },
    /// The setting is out of its range (see [`EstimatorSettings`]).
    Bad { setting: &'static str, value: f64 },
}

impl EstimatorSettingsError {
    /// The name of the setting at fault.
    pub fn setting(&self) -> &'static str {
        match self {
            EstimatorSettingsError::UnknownParameter { .. } => "parameter",
            EstimatorSettingsError::Bad { setting, .. } => setting,
        }
    }
}

impl core::fmt::Display for EstimatorSettingsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            EstimatorSettingsError::UnknownParameter { name } => {
                write!(
                    f,
                    "estimator parameter = {name:?} is not a run-time parameter of the model"
                )
            }
            EstimatorSettingsError::Bad { setting, value } => {
                write!(f, "estimator setting {setting} = {value} is out of range")
            }
        }
    }
}

impl core::error::Error for EstimatorSettingsError {}

/// Which input of [`PayloadEstimator::update`] an error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EstimatorSignal {
    Theta,
    E,
    ThetaDot,
    VRef,
}

impl EstimatorSignal {
    pub fn name(self) -> &'static str {
        match self {
            EstimatorSignal::Theta => "measurement.theta",
            EstimatorSignal::E => "measurement.e",
            EstimatorSignal::ThetaDot => "measurement.theta_dot",
            EstimatorSignal::VRef => "v_ref_applied",
        }
    }
}

/// Why an update was refused. The estimator is untouched (apart from restarting its
/// difference window) when an update fails.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EstimatorError {
    /// A NaN or an infinity in an input.
    NonFinite {
        signal: EstimatorSignal,
        index: usize,
    },
    /// An input beyond its admissible range.
    OutOfRange {
        signal: EstimatorSignal,
        index: usize,
        value: f64,
        limit: f64,
    },
    /// The model refused the parameter values (on its scratch copy).
    Model(ParamError),
    /// The regression rows came out non-finite (finite but extreme inputs).
    NonFiniteRegression,
    /// The sample's rows are data no arm produces: the regressor norm `regressor` is above
    /// `max_regressor`, or the sample's own least-squares value `own` fails the outlier gate.
    Implausible { regressor: f64, own: f64 },
}

impl core::fmt::Display for EstimatorError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            EstimatorError::NonFinite { signal, index } => {
                write!(f, "{}[{index}] is not finite", signal.name())
            }
            EstimatorError::OutOfRange {
                signal,
                index,
                value,
                limit,
            } => write!(
                f,
                "{}[{index}] = {value} is beyond its range ±{limit}",
                signal.name()
            ),
            EstimatorError::Model(e) => write!(f, "{e}"),
            EstimatorError::NonFiniteRegression => {
                write!(f, "the payload regression is not finite at this sample")
            }
            EstimatorError::Implausible { regressor, own } => write!(
                f,
                "implausible sample: regressor {regressor:.3e}, its own estimate {own:.3e} (max_regressor or outlier gate)"
            ),
        }
    }
}

impl core::error::Error for EstimatorError {}

/// One sample the difference window keeps.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Sample<const NR: usize, const NF: usize> {
    theta: SVector<f64, NR>,
    e: SVector<f64, NF>,
    theta_dot: SVector<f64, NR>,
    /// The command held over the interval that ends at this sample.
    v_ref: SVector<f64, NR>,
}

/// The rows of the regression `m φ = y` at one instant (see the module doc), or their
/// filtered values: deflection rows (N, N/kg) and joint rows (N·m, N·m/kg).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rows<const NR: usize, const NF: usize> {
    pub phi_e: SVector<f64, NF>,
    pub y_e: SVector<f64, NF>,
    pub phi_j: SVector<f64, NR>,
    pub y_j: SVector<f64, NR>,
    /// issue 29: the model's elastic forces `∂U/∂e`, `∂U/∂θ` at the instant (already in `y`,
    /// with the model's stiffness): the regressor of a stiffness scale ([`crate::stiffness`]).
    pub u_e: SVector<f64, NF>,
    pub u_j: SVector<f64, NR>,
}

impl<const NR: usize, const NF: usize> Rows<NR, NF> {
    pub fn zeros() -> Self {
        Rows {
            phi_e: SVector::zeros(),
            y_e: SVector::zeros(),
            phi_j: SVector::zeros(),
            y_j: SVector::zeros(),
            u_e: SVector::zeros(),
            u_j: SVector::zeros(),
        }
    }
    pub fn is_finite(&self) -> bool {
        self.phi_e
            .iter()
            .chain(self.y_e.iter())
            .chain(self.phi_j.iter())
            .chain(self.y_j.iter())
            .chain(self.u_e.iter())
            .chain(self.u_j.iter())
            .all(|x| x.is_finite())
    }
    /// `self += (u − self) (1 − a)`: one first-order low-pass stage.
    fn low_pass(&mut self, u: &Self, b: f64) {
        self.phi_e += (u.phi_e - self.phi_e) * b;
        self.y_e += (u.y_e - self.y_e) * b;
        self.phi_j += (u.phi_j - self.phi_j) * b;
        self.y_j += (u.y_j - self.y_j) * b;
        self.u_e += (u.u_e - self.u_e) * b;
        self.u_j += (u.u_j - self.u_j) * b;
    }
}

/// What the regression reads at one instant (`t_{k−1}` in the estimator): the configuration,
/// the velocities, the accelerations and the joint torque.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RowInput<const NR: usize, const NF: usize> {
    pub theta: SVector<f64, NR>,
    pub e: SVector<f64, NF>,
    pub theta_dot: SVector<f64, NR>,
    pub e_dot: SVector<f64, NF>,
    pub theta_ddot: SVector<f64, NR>,
    pub e_ddot: SVector<f64, NF>,
    /// The joint torque, N·m (the estimator: `Ψ (V̄ − Ω θ̄̇)` with the triangular averages of
    /// the held command and of `θ̇` over the window; the latter is `(θ_k − θ_{k−2}) / (2 Ts)`,
    /// the exact triangular average of `θ̇` with the trapezoidal rule for `∫θ`, which follows
    /// the drivers' fast transients after each command step where the tachometers' `θ̇_{k−1}`
    /// does not).
    pub tau: SVector<f64, NR>,
}

/// `f = M q̈ + h + g` per row for `model` at `x`: (deflection rows, joint rows).
fn row_terms<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    x: &RowInput<NR, NF>,
) -> (SVector<f64, NF>, SVector<f64, NR>) {
    let mut m11 = SMatrix::<f64, NR, NR>::zeros();
    let mut m12 = SMatrix::<f64, NR, NF>::zeros();
    let mut m21 = SMatrix::<f64, NF, NR>::zeros();
    let mut m22 = SMatrix::<f64, NF, NF>::zeros();
    model.mass_matrix(&x.theta, &x.e, &mut m11, &mut m12, &mut m21, &mut m22);
    let (mut h1, mut h2) = (SVector::zeros(), SVector::zeros());
    model.coriolis(&x.theta, &x.e, &x.theta_dot, &x.e_dot, &mut h1, &mut h2);
    let (mut g1, mut g2) = (SVector::zeros(), SVector::zeros());
    model.gravity(&x.theta, &x.e, &mut g1, &mut g2);
    (
        m21 * x.theta_ddot + m22 * x.e_ddot + h2 + g2,
        m11 * x.theta_ddot + m12 * x.e_ddot + h1 + g1,
    )
}

/// The rows of the regression at `x` for the run-time parameter `parameter` of `model`:
/// `φ = (f(m_b) − f(m_a)) / (m_b − m_a)` from the generated functions evaluated on a scratch
/// copy of `model` with the parameter at `m_a` and at `m_b` (its other parameters are
/// `model`'s), `y_e = m_a φ_e − f_e(m_a) − ∂U/∂e − D ė` and
/// `y_j = m_a φ_j − f_j(m_a) − ∂U/∂θ + τ`, `D = diag(damping)`. Where the model is affine in
/// the parameter, `m φ = y` holds exactly for the true `m` along any motion of the model.
pub fn payload_rows<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    parameter: &str,
    (m_a, m_b): (f64, f64),
    damping: &[f64; NF],
    x: &RowInput<NR, NF>,
) -> Result<Rows<NR, NF>, EstimatorError> {
    let mut scratch = model.clone();
    scratch
        .set_param(parameter, m_a)
        .map_err(EstimatorError::Model)?;
    let (fa_e, fa_j) = row_terms(&scratch, x);
    scratch
        .set_param(parameter, m_b)
        .map_err(EstimatorError::Model)?;
    let (fb_e, fb_j) = row_terms(&scratch, x);
    let (mut u1, mut u2) = (SVector::zeros(), SVector::zeros());
    scratch.elastic_force(&x.theta, &x.e, &mut u1, &mut u2);
    let phi_e = (fb_e - fa_e) / (m_b - m_a);
    let phi_j = (fb_j - fa_j) / (m_b - m_a);
    let d_e_dot = SVector::<f64, NF>::from_fn(|i, _| damping[i] * x.e_dot[i]);
    Ok(Rows {
        phi_e,
        y_e: phi_e * m_a - fa_e - u2 - d_e_dot,
        phi_j,
        y_j: phi_j * m_a - fa_j - u1 + x.tau,
        u_e: u2,
        u_j: u1,
    })
}

/// The online payload estimate (see the module doc). `NR` joints, `NF` deflections.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PayloadEstimator<const NR: usize, const NF: usize> {
    settings: EstimatorSettings<NF>,
    /// `1 − a`, `a = exp(−λ Ts)`.
    b: f64,
    estimate: f64,
    /// Information `R = 1/P`.
    info: f64,
    /// The last two accepted samples, newest last, and how many are valid (0..=2).
    history: [Sample<NR, NF>; 2],
    valid: usize,
    /// The two low-pass stages (`primed`: initialised by the first row set).
    stage1: Rows<NR, NF>,
    stage2: Rows<NR, NF>,
    primed: bool,
    /// Filtered row sets since the filter was primed (saturating).
    filtered: u32,
    updated: bool,
    updates: u64,
}

impl<const NR: usize, const NF: usize> PayloadEstimator<NR, NF> {
    /// An estimator for the model type `A` (its `PARAM_INFO` must list `settings.parameter`;
    /// the model value itself is not read).
    pub fn new<A: ArmModel<NR, NF>>(
        _model: &A,
        settings: EstimatorSettings<NF>,
    ) -> Result<Self, EstimatorSettingsError> {
        settings.validate::<A, NR>()?;
        let empty = Sample {
            theta: SVector::zeros(),
            e: SVector::zeros(),
            theta_dot: SVector::zeros(),
            v_ref: SVector::zeros(),
        };
        Ok(PayloadEstimator {
            settings,
            b: 1.0 - math::exp(-settings.bandwidth * settings.ts),
            estimate: settings.initial,
            info: 1.0 / settings.p_initial,
            history: [empty; 2],
            valid: 0,
            stage1: Rows::zeros(),
            stage2: Rows::zeros(),
            primed: false,
            filtered: 0,
            updated: false,
            updates: 0,
        })
    }

    pub fn settings(&self) -> &EstimatorSettings<NF> {
        &self.settings
    }

    /// The current estimate, in the parameter's unit.
    pub fn estimate(&self) -> f64 {
        self.estimate
    }

    /// The covariance `P = 1/R` of the estimate.
    pub fn covariance(&self) -> f64 {
        1.0 / self.info
    }

    /// Whether the last [`update`](Self::update) moved the estimate (the sample was informative).
    pub fn updated(&self) -> bool {
        self.updated
    }

    /// How many updates moved the estimate since the start (or the last reset).
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// issue 29: the low-passed rows `G[φ]`, `G[y]`, `G[∂U]` of the last accepted sample,
    /// once the filter is past its warm-up (what [`crate::stiffness`] regresses on).
    /// With the rows, how many row sets the filter has taken since it was primed (it grows by
    /// one with every accepted sample).
    pub fn filtered(&self) -> Option<(&Rows<NR, NF>, u32)> {
        (self.primed && self.filtered > self.settings.warmup)
            .then_some((&self.stage2, self.filtered))
    }

    /// Restart at `value` (clamped to `[min, max]`; a non-finite value keeps the settings'
    /// `initial`) with the first covariance, an empty window and fresh filters.
    pub fn reset(&mut self, value: f64) {
        let s = &self.settings;
        self.estimate = if value.is_finite() {
            value.clamp(s.min, s.max)
        } else {
            s.initial
        };
        self.info = 1.0 / s.p_initial;
        self.valid = 0;
        self.primed = false;
        self.filtered = 0;
        self.updated = false;
        self.updates = 0;
    }

    /// One sample: the measurement at `t_k` and the command the drivers held over
    /// `[t_{k−1}, t_k]` (the one the controller output at the previous tick). `model` is the
    /// caller's model (the controller's: its other parameters are used, its payload is not
    /// read). Returns the current estimate; on an error nothing changes but the difference
    /// window, which restarts.
    pub fn update<A: ArmModel<NR, NF>>(
        &mut self,
        model: &A,
        m: &Measurement<NR, NF>,
        v_ref_applied: &SVector<f64, NR>,
    ) -> Result<f64, EstimatorError> {
        self.updated = false;
        if let Err(e) = self.check(m, v_ref_applied) {
            self.valid = 0;
            return Err(e);
        }
        let sample = Sample {
            theta: m.theta,
            e: m.e,
            theta_dot: m.theta_dot,
            v_ref: *v_ref_applied,
        };
        if self.valid < 2 {
            self.push(sample);
            return Ok(self.estimate);
        }
        let x = self.window::<A>(&sample);
        let st = &self.settings;
        let rows = match payload_rows(model, st.parameter, (st.min, st.max), &st.damping, &x) {
            Ok(r) if r.is_finite() => r,
            Ok(_) => {
                self.valid = 0;
                return Err(EstimatorError::NonFiniteRegression);
            }
            Err(e) => {
                self.valid = 0;
                return Err(e);
            }
        };
        if let Err(e) = self.plausible(&rows) {
            self.valid = 0;
            return Err(e);
        }
        self.push(sample);
        self.filter_and_update(&rows);
        Ok(self.estimate)
    }

    /// `(φᵀ W φ, φᵀ W y, the largest regressor norm of a row set in use)` of a row set.
    fn weighed(&self, r: &Rows<NR, NF>) -> (f64, f64, f64) {
        let (we, wj) = (self.settings.deflection_weight, self.settings.joint_weight);
        let (ee, jj) = (r.phi_e.dot(&r.phi_e), r.phi_j.dot(&r.phi_j));
        let norm = |w: f64, x: f64| if w > 0.0 { math::sqrt(x) } else { 0.0 };
        (
            we * ee + wj * jj,
            we * r.phi_e.dot(&r.y_e) + wj * r.phi_j.dot(&r.y_j),
            norm(we, ee).max(norm(wj, jj)),
        )
    }

    /// Whether a row set passes the gates of `max_regressor` (on the norm of each row set
    /// in use) and `outlier`.
    fn passes(&self, r: &Rows<NR, NF>) -> bool {
        let s = &self.settings;
        let (excitation, cross, norm) = self.weighed(r);
        // A sample without information (φ = 0) passes: the dead zone handles it.
        if excitation == 0.0 {
            return norm <= s.max_regressor;
        }
        // The part of y along φ that no payload in [min, max] explains, in the rows' unit.
        let own = cross / excitation;
        let beyond = (own - own.clamp(s.min, s.max)) * math::sqrt(excitation);
        let limit = if s.outlier == 0.0 {
            0.0
        } else {
            s.outlier * (s.max - s.min) * s.max_regressor
        };
        norm <= s.max_regressor && beyond * beyond <= limit * limit
    }

    /// A raw sample no arm produces (see the module doc) is refused before it reaches the
    /// filter, where it would linger for many filter time constants.
    fn plausible(&self, r: &Rows<NR, NF>) -> Result<(), EstimatorError> {
        if self.passes(r) {
            return Ok(());
        }
        let (excitation, cross, norm) = self.weighed(r);
        Err(EstimatorError::Implausible {
            regressor: norm,
            own: cross / excitation,
        })
    }

    fn check(&self, m: &Measurement<NR, NF>, v: &SVector<f64, NR>) -> Result<(), EstimatorError> {
        let s = &self.settings;
        let signals: [(EstimatorSignal, &[f64], f64); 4] = [
            (EstimatorSignal::Theta, m.theta.as_slice(), f64::INFINITY),
            (EstimatorSignal::E, m.e.as_slice(), s.max_deflection),
            (
                EstimatorSignal::ThetaDot,
                m.theta_dot.as_slice(),
                s.max_joint_rate,
            ),
            (EstimatorSignal::VRef, v.as_slice(), s.max_voltage),
        ];
        for (signal, values, limit) in signals {
            for (index, &value) in values.iter().enumerate() {
                if !value.is_finite() {
                    return Err(EstimatorError::NonFinite { signal, index });
                }
                if !(math::sqrt(value * value) <= limit) {
                    return Err(EstimatorError::OutOfRange {
                        signal,
                        index,
                        value,
                        limit,
                    });
                }
            }
        }
        Ok(())
    }

    fn push(&mut self, s: Sample<NR, NF>) {
        self.history[0] = self.history[1];
        self.history[1] = s;
        self.valid = (self.valid + 1).min(2);
    }

    /// The differences over the last three samples (`history[0]`, `history[1]`, `now`),
    /// centred at `history[1]`.
    fn window<A: ArmModel<NR, NF>>(&self, now: &Sample<NR, NF>) -> RowInput<NR, NF> {
        let ts = self.settings.ts;
        let [a, b] = &self.history;
        let v_ref = (b.v_ref + now.v_ref) * 0.5;
        let theta_rate = (now.theta - a.theta) / (2.0 * ts);
        let tau = match A::DRIVERS {
            Some(d) => SVector::<f64, NR>::from_fn(|i, _| {
                d.psi[i] * (v_ref[i] - d.omega[i] * theta_rate[i])
            }),
            None => SVector::zeros(),
        };
        RowInput {
            theta: b.theta,
            e: b.e,
            theta_dot: b.theta_dot,
            e_dot: (now.e - a.e) / (2.0 * ts),
            theta_ddot: (now.theta - b.theta * 2.0 + a.theta) / (ts * ts),
            e_ddot: (now.e - b.e * 2.0 + a.e) / (ts * ts),
            tau,
        }
    }

    /// Filter the rows and, when they carry information, take the RLS step.
    fn filter_and_update(&mut self, rows: &Rows<NR, NF>) {
        if !self.primed {
            self.stage1 = *rows;
            self.stage2 = *rows;
            self.primed = true;
        } else {
            self.stage1.low_pass(rows, self.b);
            let s1 = self.stage1;
            self.stage2.low_pass(&s1, self.b);
        }
        self.filtered = self.filtered.saturating_add(1);
        let s = &self.settings;
        if self.filtered <= s.warmup {
            return;
        }
        let g = &self.stage2;
        let (excitation, cross, _) = self.weighed(g);
        // φᵀ W (y − φ m̂).
        let gradient = cross - excitation * self.estimate;
        if !(excitation >= s.min_excitation && excitation > 0.0 && self.passes(g)) {
            return;
        }
        let info = (s.forgetting * self.info + excitation).clamp(1.0 / s.p_max, 1.0 / s.p_min);
        let next = (self.estimate + gradient / info).clamp(s.min, s.max);
        if info.is_finite() && next.is_finite() {
            self.info = info;
            self.estimate = next;
            self.updated = true;
            self.updates = self.updates.saturating_add(1);
        }
    }
}
