//! The composite controller of the paper, one tick per sampling period: the Cartesian PI law
//! for gross motion, eq (13), plus the pole-assignment law that damps the vibrations,
//! eq (24)-(48). Generic over any generated [`ArmModel`]; no allocation, no panic for any
//! `f64` input.
//!
//! Steps 1–5 below (and the voltages step 6 bounds) are one generated straight-line function
//! per spec, [`ArmModel::control_tick_spec`] (the spec's settings folded in) or
//! [`ArmModel::control_tick`] (any settings); [`Controller::tick`] keeps the branches and
//! hands over to the hand-written statement of the same steps, [`Controller::tick_reference`],
//! wherever the generated function cannot decide alone (see [`Controller::tick`]).
//!
//! Per tick (`Ts` seconds, the command held by the drivers until the next tick):
//! 1. `p = f(θ, e)`, `J_θ(θ, e)` and the fast-subsystem terms at `(θ, 0)` from one generated
//!    function ([`ArmModel::control_terms`], in the reference).
//! 2. Gross motion: `u = ṗ_d + K_P (p_d − p) + K_I z`, `V_refg = Ω J_θ⁻¹ u`, with
//!    `z = ∫(p_d − p) dt`.
//! 3. Quasi-static deflection ē, eq (18): `K22 ē = −(g2 + M21 θ̈̄ + h2)` at e = 0 with, by
//!    default, `θ̈̄ = J_θ⁻¹(p̈_d − J̇_θ θ̇)`, the joint acceleration the desired path asks for
//!    (from the reference and the tachometers: no derivative of a strain signal); or the
//!    acceleration the PI law commands ([`SlowAcceleration`]); or gravity only.
//! 4. Vibration: `χ2 = e − ē`, `χ1 = ∫ χ2 dt`, `V_reff = Ω M21⁺ (K1 χ1 + K2 χ2)`.
//! 5. `V_ref = V_refg + V_reff`, clamped per joint at the driver limit; while any channel is
//!    clamped both integrators hold (conditional integration: no wind-up).
//! 6. Integrator bound (clamping anti-windup, for hostile inputs): after every successful
//!    tick, the voltage each integral term stands for on its own at that tick's
//!    configuration, `V_z = Ω J_θ⁻¹ K_I z` and `V_χ = Ω M21⁺ K1 χ1`, is at most
//!    `integrator_limit` per joint (`|V_z|_∞ ≤ L`, `|V_χ|_∞ ≤ L`); a state beyond it is scaled
//!    back onto it along its own direction. Conditional integration alone cannot prevent
//!    wind-up under a reference whose feed-forward cancels its error (unsaturated ticks with
//!    a huge error), near singularities (where the damped step keeps the command small while
//!    the error is large) nor with no driver limit; a wound-up state then holds the drivers
//!    in saturation, where it is frozen, or in a saturating limit cycle, for ever. The default
//!    `L` ([`SettingsBuilder::integrator_limit`]) is half the spec's driver limit, so that the
//!    two integral terms together cannot ask more than the drivers can give: once the error
//!    is small the command leaves saturation and the integrators unwind. It is inactive in
//!    the paper's trials (the integrators stand for at most 3.1 V there, χ1 for 2.4 V) and
//!    in the static holding of the working region; the soak test
//!    (`models/tests/soak.rs`) measured the alternatives: with `L` = 20 × the driver limit
//!    the arm failed to come back after 25 of 31 faults, with `L` = the driver limit after 11
//!    of 49, with half of it after none of 75.
//!
//! Singularity measure: `σ̂ = 1 / ‖J_θ⁻¹‖_F`, a lower bound of the smallest singular value
//! `σ_min` of `J_θ` (`σ̂ ≤ σ_min ≤ √n_r · σ̂`), in metres per radian. Below the threshold the
//! tick fails with [`ControlError::NearSingular`], or, when configured, takes a damped
//! least-squares step `J_θᵀ (J_θ J_θᵀ + λ² I)⁻¹ u`.
//!
//! **The full law** ([`VibrationLaw::Full`], issue 13; docs/DESIGN.md 3c) replaces step 4 by a
//! design on the true input channel ([`crate::fast`]: exact ZOH of the fast subsystem with the
//! joints' velocities as inputs, every pole at `radius` times its open-loop position), adds the
//! deflection's motion `−J_e ē̇` to step 2, and with [`Settings::catch_up`] tracks a reference
//! that blends from the tip onto the path ([`Controller::begin_motion`]). With
//! [`Controller::set_estimator`] every tick first updates the model's payload from the online
//! estimate ([`crate::estimator`]); a failed tick undoes that too. The full law runs on
//! [`Controller::tick_reference`]'s path (no generated tick).

use core::marker::PhantomData;

use nalgebra::{Cholesky, Const, DimMin, SMatrix, SVector};

use crate::estimator::PayloadEstimator;
use crate::observer::FastObserver;
use crate::stiffness::StiffnessEstimator;
use crate::{ArmModel, ControlInput, ControlOutput, ControlTerms, ParamError, Singular};

/// The full law's default pole radius ρ² ([`crate::fast`]): every fast-subsystem pole at 0.90
/// times its open-loop position (the paper's poles of eq (53) have |z| = 0.92 and 0.93).
pub const DEFAULT_FULL_RADIUS: f64 = 0.90;
/// The smallest radius the full law accepts: every mode's amplitude halved per tick, far
/// beyond what a flexible arm's drivers can do; and towards 0 the Gramian of the design, whose
/// terms shrink like ρ^2k, becomes singular in f64 (the gain differs from a Kronecker solve by
/// 3e-7 at 0.1, the poles drift by 3.7e-6 at 0.01).
pub const MIN_FULL_RADIUS: f64 = 0.5;
/// The largest radius the full law accepts (1 − 1e-11 needs more than 40 doublings).
pub const MAX_FULL_RADIUS: f64 = 0.999;

/// Which quasi-static deflection ē the vibration law regulates around.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ebar {
    /// Eq (18) with gravity, the slow acceleration of the desired path and h2.
    Eq18,
    /// Gravity only: `ē = −K22⁻¹ g2` (the crude variant).
    Gravity,
}

/// Which slow joint acceleration θ̈̄ eq (18) uses. `Desired` is the default: it reads only the
/// reference and, quadratically, the tachometers, so sensor noise hardly reaches ē; `Commanded`
/// follows the catch-up motion of the PI law too (better when starting far from the path) but
/// passes tachometer and position noise through K_P and K_I into ē.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SlowAcceleration {
    /// The acceleration the gross-motion law commands: `θ̈̄ = J_θ⁻¹(u̇ − J̇_θ θ̇)` with
    /// `u̇ = p̈_d + K_P(ṗ_d − J_θ θ̇) + K_I(p_d − p)`, the derivative of eq (13)'s bracket taken
    /// analytically (tachometers and encoders only; no derivative of a strain signal; the
    /// `J_e ė` part of ṗ is left out).
    Commanded,
    /// The acceleration of the desired path: `θ̈̄ = J_θ⁻¹(p̈_d − J̇_θ θ̇)`.
    Desired,
}

/// Which gain law of eq (46).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GainLaw {
    /// Physical time: K22 in eq (46) (the default, consistent with sampling Ts in seconds).
    Physical,
    /// As printed: K̃22 = K22 / k (derived in the stretched time τ = t/ε, sampled in seconds).
    Paper,
}

/// Which vibration law acts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum VibrationLaw {
    /// The paper's pole assignment, eq (46)-(48): designed for `n_f` inputs, applied through
    /// M21⁺ (with n_f > n_r some designed poles are not the ones closed).
    Paper,
    /// The full law ([`crate::fast`]): designed on the true input channel (the joints' fast
    /// velocity through M21) on the exact ZOH model, every pole at `radius` times its
    /// open-loop position, recomputed every tick at (θ, 0) with the model's run-time
    /// parameters.
    Full {
        /// ρ² in [`MIN_FULL_RADIUS`], [`MAX_FULL_RADIUS`] (default [`DEFAULT_FULL_RADIUS`]).
        radius: f64,
    },
}

/// What to do when `J_θ` is near singular.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SingularityPolicy {
    /// Return [`ControlError::NearSingular`].
    Error,
    /// Damped least squares with damping `λ` (m/rad).
    DampedLeastSquares { damping: f64 },
}

/// A setting that failed validation, naming the setting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SettingsError {
    /// `Ts` must be finite and > 0.
    SamplingTime { value: f64 },
    /// A pole is NaN or infinite.
    PoleNotFinite { index: usize },
    /// A pole lies on or outside the unit circle.
    PoleOutsideUnitCircle { index: usize, re: f64, im: f64 },
    /// Poles must come as conjugate pairs, two per deflection: entries 2i and 2i+1.
    PolesNotConjugate { index: usize },
    /// Wrong number of poles (two per deflection).
    PoleCount { expected: usize, found: usize },
    /// `K_P` or `K_I` is not symmetric.
    GainNotSymmetric { gain: &'static str },
    /// `K_P` or `K_I` is not positive definite (or not finite).
    GainNotPositiveDefinite { gain: &'static str },
    /// The driver voltage limit must be > 0 (infinite: no limit).
    VoltageLimit { value: f64 },
    /// The singularity threshold must be finite and >= 0.
    SingularityThreshold { value: f64 },
    /// The damping of the damped least-squares step must be finite and > 0.
    Damping { value: f64 },
    /// A measurement range limit must be > 0 (infinite: no limit).
    Range { setting: &'static str, value: f64 },
    /// The model has no motor drivers (its spec has no `[actuators]`): the law commands
    /// driver voltages `V_ref = Ω θ̇_ref` and needs Ω.
    NoDrivers,
    /// A driver's back-emf coefficient Ω must be finite and > 0.
    DriverGain { joint: usize, value: f64 },
    /// The integrator limit must be finite and > 0 V.
    IntegratorLimit { value: f64 },
    /// The full law's pole radius must be in [`MIN_FULL_RADIUS`], [`MAX_FULL_RADIUS`].
    FullRadius { value: f64 },
    /// The catch-up blend time must be finite and >= 0 s.
    CatchUp { value: f64 },
}

impl SettingsError {
    /// The name of the setting at fault.
    pub fn setting(&self) -> &'static str {
        match self {
            SettingsError::SamplingTime { .. } => "Ts",
            SettingsError::PoleNotFinite { .. }
            | SettingsError::PoleOutsideUnitCircle { .. }
            | SettingsError::PolesNotConjugate { .. }
            | SettingsError::PoleCount { .. } => "poles",
            SettingsError::GainNotSymmetric { gain }
            | SettingsError::GainNotPositiveDefinite { gain } => gain,
            SettingsError::VoltageLimit { .. } => "voltage_limit",
            SettingsError::SingularityThreshold { .. } => "singularity_threshold",
            SettingsError::Damping { .. } => "damping",
            SettingsError::Range { setting, .. } => setting,
            SettingsError::NoDrivers | SettingsError::DriverGain { .. } => "actuators",
            SettingsError::IntegratorLimit { .. } => "integrator_limit",
            SettingsError::FullRadius { .. } => "full_radius",
            SettingsError::CatchUp { .. } => "catch_up",
        }
    }
}

impl core::fmt::Display for SettingsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            SettingsError::SamplingTime { value } => write!(f, "Ts = {value}: the sampling period must be finite and > 0 s"),
            SettingsError::PoleNotFinite { index } => write!(f, "poles[{index}] is not finite"),
            SettingsError::PoleOutsideUnitCircle { index, re, im } => write!(
                f,
                "poles[{index}] = {re} {im:+}j has modulus {}: poles must lie strictly inside the unit circle",
                libm::hypot(re, im)
            ),
            SettingsError::PolesNotConjugate { index } => {
                write!(f, "poles[{index}] and poles[{}] are not a conjugate pair", index + 1)
            }
            SettingsError::PoleCount { expected, found } => {
                write!(f, "poles: expected {expected} (a conjugate pair per deflection), found {found}")
            }
            SettingsError::GainNotSymmetric { gain } => write!(f, "{gain} is not symmetric"),
            SettingsError::GainNotPositiveDefinite { gain } => write!(f, "{gain} is not positive definite"),
            SettingsError::VoltageLimit { value } => write!(f, "voltage_limit = {value} must be > 0 V"),
            SettingsError::SingularityThreshold { value } => {
                write!(f, "singularity_threshold = {value} must be finite and >= 0")
            }
            SettingsError::Damping { value } => write!(f, "damping = {value} must be finite and > 0"),
            SettingsError::Range { setting, value } => write!(f, "{setting} = {value} must be > 0"),
            SettingsError::NoDrivers => write!(
                f,
                "the model has no [actuators]: the controller commands driver voltages V_ref = Omega theta_dot_ref and needs the drivers' Omega"
            ),
            SettingsError::DriverGain { joint, value } => write!(
                f,
                "actuators.omega[{joint}] = {value} must be finite and > 0"
            ),
            SettingsError::IntegratorLimit { value } => {
                write!(f, "integrator_limit = {value} must be finite and > 0 V")
            }
            SettingsError::FullRadius { value } => {
                write!(f, "full_radius = {value}: the full law's pole radius must be between {MIN_FULL_RADIUS} and {MAX_FULL_RADIUS}")
            }
            SettingsError::CatchUp { value } => {
                write!(f, "catch_up = {value}: the catch-up blend time must be finite and >= 0 s")
            }
        }
    }
}

/// Validated controller settings.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive] // settings come from `SettingsBuilder::build`, which validates them
pub struct Settings<const NR: usize, const NF: usize> {
    pub ts: f64,
    /// [a, b] per deflection: the pair a ± b j.
    pub poles: [[f64; 2]; NF],
    pub kp: SMatrix<f64, NR, NR>,
    pub ki: SMatrix<f64, NR, NR>,
    /// Driver voltage limit per joint, V (infinite: none).
    pub voltage_limit: f64,
    /// Threshold on σ̂ = 1/‖J_θ⁻¹‖_F, m/rad.
    pub singularity_threshold: f64,
    pub singularity: SingularityPolicy,
    pub ebar: Ebar,
    /// The slow acceleration of eq (18) (with `Ebar::Eq18`).
    pub slow_acceleration: SlowAcceleration,
    pub gains: GainLaw,
    /// Whether the vibration law is on (off: the PI law alone).
    pub vibration: bool,
    /// Largest admissible |e_i|, m (a strain gauge reading beyond it is a sensor fault).
    pub max_deflection: f64,
    /// Largest admissible |θ̇_i|, rad/s.
    pub max_joint_rate: f64,
    /// The drivers' back-emf coefficients Ω (V·s/rad): `V_refg = Ω θ̇_cmd`.
    pub omega: SVector<f64, NR>,
    /// Bound `L` of the integrators, V (default half the driver limit: 5 V for FLEBOT II's
    /// 10 V): after every successful tick `|Ω J_θ⁻¹ K_I z|_∞ ≤ L` and `|Ω M21⁺ K1 χ1|_∞ ≤ L`
    /// at that tick's configuration (the module doc, step 6).
    pub integrator_limit: f64,
    /// The vibration law (with `vibration` on).
    pub law: VibrationLaw,
    /// Catch-up blend time, s (0: none). With `T_b > 0` the law tracks
    /// `p_r = p_d + β(τ/T_b) (p₀ − p_d(0))` instead of `p_d`, where `p₀ − p_d(0)` is the tip's
    /// offset from the reference at the first tick after [`Controller::begin_motion`] and
    /// `β = 1 − 10x³ + 15x⁴ − 6x⁵` (1 at the start, 0 from `T_b` on, flat at both ends): the
    /// reference starts where the arm is and blends onto the path, so the catch-up is a
    /// motion the law is asked to make (ē follows its acceleration) rather than an error the
    /// integrators and the vibration law fight over.
    pub catch_up: f64,
}

impl<const NR: usize, const NF: usize> Settings<NR, NF> {
    /// Whether Ts and the poles are the spec's, so that the generated gains apply (checked
    /// on the values in force: the fields are public).
    pub fn spec_gains<A: ArmModel<NR, NF>>(&self) -> bool {
        self.ts == A::TS && self.poles == A::POLES
    }

    /// Whether the law's settings are the spec's (diagonal K_P, K_I, Ts and the poles), in
    /// physical time with ē of eq (18) and the desired slow acceleration: the settings that
    /// [`ArmModel::control_tick_spec`] folds in.
    pub fn is_spec_law<A: ArmModel<NR, NF>>(&self) -> bool {
        self.law == VibrationLaw::Paper
            && self.catch_up == 0.0
            && self.spec_gains::<A>()
            && self.kp == SMatrix::from_diagonal(&SVector::from(A::KP))
            && self.ki == SMatrix::from_diagonal(&SVector::from(A::KI))
            && self.gains == GainLaw::Physical
            && self.ebar == Ebar::Eq18
            && self.slow_acceleration == SlowAcceleration::Desired
            && A::DRIVERS.is_some_and(|d| self.omega == SVector::from(d.omega))
    }
}

/// Builder of [`Settings`]: starts from the spec's values; every override is validated by
/// [`SettingsBuilder::build`].
#[derive(Clone, Debug)]
pub struct SettingsBuilder<A, const NR: usize, const NF: usize> {
    ts: f64,
    poles: PolesIn<NF>,
    kp: SMatrix<f64, NR, NR>,
    ki: SMatrix<f64, NR, NR>,
    voltage_limit: f64,
    singularity_threshold: f64,
    singularity: SingularityPolicy,
    ebar: Ebar,
    slow_acceleration: SlowAcceleration,
    gains: GainLaw,
    vibration: bool,
    max_deflection: f64,
    max_joint_rate: f64,
    /// None: the default of [`SettingsBuilder::integrator_limit`].
    integrator_limit: Option<f64>,
    law: VibrationLaw,
    catch_up: f64,
    _a: PhantomData<A>,
}

#[derive(Clone, Debug)]
#[allow(
    clippy::large_enum_variant,
    reason = "the builder must not allocate (no_std): a fixed array, not a Box"
)]
enum PolesIn<const NF: usize> {
    Pairs([[f64; 2]; NF]),
    /// A list of complex poles (re, im), 2 per deflection, checked for conjugacy.
    List {
        poles: [(f64, f64); 16],
        len: usize,
    },
}

/// Default smallest admissible σ̂ of J_θ when the spec gives none, m/rad.
pub const DEFAULT_SINGULARITY_THRESHOLD: f64 = 1e-3;

/// Default integrator limit as a multiple of the spec's driver limit: each of the two
/// integral terms may ask half of it, so that together they cannot hold the drivers in
/// saturation (the module doc, step 6).
pub const INTEGRATOR_SHARE: f64 = 0.5;

/// Default integrator limit with no driver limit at all (no saturation, so no lock-up to
/// prevent: the bound only keeps the integrators finite and bounded), V.
pub const UNLIMITED_INTEGRATOR_LIMIT: f64 = 1e3;

impl<A: ArmModel<NR, NF>, const NR: usize, const NF: usize> Default for SettingsBuilder<A, NR, NF> {
    fn default() -> Self {
        SettingsBuilder {
            ts: A::TS,
            poles: PolesIn::Pairs(A::POLES),
            kp: SMatrix::from_diagonal(&SVector::from(A::KP)),
            ki: SMatrix::from_diagonal(&SVector::from(A::KI)),
            voltage_limit: A::VOLTAGE_LIMIT.unwrap_or(f64::INFINITY),
            singularity_threshold: A::SINGULARITY_THRESHOLD
                .unwrap_or(DEFAULT_SINGULARITY_THRESHOLD),
            singularity: SingularityPolicy::Error,
            ebar: Ebar::Eq18,
            slow_acceleration: SlowAcceleration::Desired,
            gains: GainLaw::Physical,
            vibration: true,
            max_deflection: 0.1,
            max_joint_rate: 20.0,
            integrator_limit: None,
            law: VibrationLaw::Paper,
            catch_up: 0.0,
            _a: PhantomData,
        }
    }
}

impl<A: ArmModel<NR, NF>, const NR: usize, const NF: usize> SettingsBuilder<A, NR, NF> {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn ts(mut self, ts: f64) -> Self {
        self.ts = ts;
        self
    }
    /// Poles as conjugate pairs [a, b] (a ± b j), one per deflection.
    pub fn pole_pairs(mut self, pairs: [[f64; 2]; NF]) -> Self {
        self.poles = PolesIn::Pairs(pairs);
        self
    }
    /// Poles as a list of complex numbers (re, im), two per deflection: entries 2i and 2i+1
    /// must be conjugates. At most 16 poles.
    pub fn poles(mut self, list: &[(f64, f64)]) -> Self {
        let mut poles = [(0.0, 0.0); 16];
        let len = list.len();
        for (d, s) in poles.iter_mut().zip(list) {
            *d = *s;
        }
        self.poles = PolesIn::List { poles, len };
        self
    }
    pub fn kp(mut self, kp: SMatrix<f64, NR, NR>) -> Self {
        self.kp = kp;
        self
    }
    pub fn ki(mut self, ki: SMatrix<f64, NR, NR>) -> Self {
        self.ki = ki;
        self
    }
    pub fn voltage_limit(mut self, v: f64) -> Self {
        self.voltage_limit = v;
        self
    }
    pub fn singularity_threshold(mut self, s: f64) -> Self {
        self.singularity_threshold = s;
        self
    }
    pub fn singularity_policy(mut self, p: SingularityPolicy) -> Self {
        self.singularity = p;
        self
    }
    pub fn ebar(mut self, e: Ebar) -> Self {
        self.ebar = e;
        self
    }
    pub fn slow_acceleration(mut self, a: SlowAcceleration) -> Self {
        self.slow_acceleration = a;
        self
    }
    pub fn gain_law(mut self, g: GainLaw) -> Self {
        self.gains = g;
        self
    }
    pub fn vibration(mut self, on: bool) -> Self {
        self.vibration = on;
        self
    }
    pub fn max_deflection(mut self, m: f64) -> Self {
        self.max_deflection = m;
        self
    }
    pub fn max_joint_rate(mut self, m: f64) -> Self {
        self.max_joint_rate = m;
        self
    }
    /// The integrator bound `L`, V (finite, > 0): the largest per-joint voltage that each
    /// integral term, `Ω J_θ⁻¹ K_I z` and `Ω M21⁺ K1 χ1`, may stand for on its own (the module
    /// doc, step 6). Default: [`INTEGRATOR_SHARE`] (one half) times the driver limit in force
    /// ([`Self::voltage_limit`], by default the spec's), so that the two integral terms
    /// together cannot hold the drivers in saturation; with no driver limit at all,
    /// [`UNLIMITED_INTEGRATOR_LIMIT`]. A larger bound lets the integrators hold larger loads
    /// (a heavy payload far out) at the price of wind-up after faults.
    pub fn integrator_limit(mut self, l: f64) -> Self {
        self.integrator_limit = Some(l);
        self
    }

    /// The vibration law (default [`VibrationLaw::Paper`]).
    pub fn law(mut self, law: VibrationLaw) -> Self {
        self.law = law;
        self
    }

    /// Catch-up blend time, s ([`Settings::catch_up`]; default 0: none).
    pub fn catch_up(mut self, t: f64) -> Self {
        self.catch_up = t;
        self
    }

    pub fn build(self) -> Result<Settings<NR, NF>, SettingsError> {
        if !(self.ts.is_finite() && self.ts > 0.0) {
            return Err(SettingsError::SamplingTime { value: self.ts });
        }
        let drivers = A::DRIVERS.ok_or(SettingsError::NoDrivers)?;
        for (joint, &value) in drivers.omega.iter().enumerate() {
            if !(value.is_finite() && value > 0.0) {
                return Err(SettingsError::DriverGain { joint, value });
            }
        }
        let poles = match self.poles {
            PolesIn::Pairs(p) => p,
            PolesIn::List { poles, len } => {
                if len != 2 * NF {
                    return Err(SettingsError::PoleCount {
                        expected: 2 * NF,
                        found: len,
                    });
                }
                let mut pairs = [[0.0; 2]; NF];
                for (i, pair) in pairs.iter_mut().enumerate() {
                    let (a, b) = (poles[2 * i], poles[2 * i + 1]);
                    for (k, z) in [(2 * i, a), (2 * i + 1, b)] {
                        if !(z.0.is_finite() && z.1.is_finite()) {
                            return Err(SettingsError::PoleNotFinite { index: k });
                        }
                    }
                    let tol = 1e-12 * (1.0 + libm::fabs(a.1));
                    if libm::fabs(a.0 - b.0) > tol || libm::fabs(a.1 + b.1) > tol {
                        return Err(SettingsError::PolesNotConjugate { index: 2 * i });
                    }
                    *pair = [a.0, libm::fabs(a.1)];
                }
                pairs
            }
        };
        for (i, p) in poles.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(SettingsError::PoleNotFinite { index: 2 * i });
            }
            if !(libm::hypot(p[0], p[1]) < 1.0) {
                return Err(SettingsError::PoleOutsideUnitCircle {
                    index: 2 * i,
                    re: p[0],
                    im: p[1],
                });
            }
        }
        check_gain(&self.kp, "K_P")?;
        check_gain(&self.ki, "K_I")?;
        if !(self.voltage_limit > 0.0) {
            return Err(SettingsError::VoltageLimit {
                value: self.voltage_limit,
            });
        }
        if !(self.singularity_threshold.is_finite() && self.singularity_threshold >= 0.0) {
            return Err(SettingsError::SingularityThreshold {
                value: self.singularity_threshold,
            });
        }
        if let SingularityPolicy::DampedLeastSquares { damping } = self.singularity {
            if !(damping.is_finite() && damping > 0.0) {
                return Err(SettingsError::Damping { value: damping });
            }
        }
        if !(self.max_deflection > 0.0) {
            return Err(SettingsError::Range {
                setting: "max_deflection",
                value: self.max_deflection,
            });
        }
        if !(self.max_joint_rate > 0.0) {
            return Err(SettingsError::Range {
                setting: "max_joint_rate",
                value: self.max_joint_rate,
            });
        }
        let integrator_limit = match self.integrator_limit {
            Some(l) => l,
            None if !self.voltage_limit.is_finite() => UNLIMITED_INTEGRATOR_LIMIT,
            None => INTEGRATOR_SHARE * self.voltage_limit,
        };
        if !(integrator_limit.is_finite() && integrator_limit > 0.0) {
            return Err(SettingsError::IntegratorLimit {
                value: integrator_limit,
            });
        }
        if let VibrationLaw::Full { radius } = self.law {
            if !(MIN_FULL_RADIUS..=MAX_FULL_RADIUS).contains(&radius) {
                return Err(SettingsError::FullRadius { value: radius });
            }
        }
        if !(self.catch_up.is_finite() && self.catch_up >= 0.0) {
            return Err(SettingsError::CatchUp {
                value: self.catch_up,
            });
        }
        Ok(Settings {
            law: self.law,
            catch_up: self.catch_up,
            ts: self.ts,
            poles,
            kp: self.kp,
            ki: self.ki,
            voltage_limit: self.voltage_limit,
            singularity_threshold: self.singularity_threshold,
            singularity: self.singularity,
            ebar: self.ebar,
            slow_acceleration: self.slow_acceleration,
            gains: self.gains,
            vibration: self.vibration,
            max_deflection: self.max_deflection,
            max_joint_rate: self.max_joint_rate,
            omega: SVector::from(drivers.omega),
            integrator_limit,
        })
    }
}

fn check_gain<const N: usize>(
    k: &SMatrix<f64, N, N>,
    gain: &'static str,
) -> Result<(), SettingsError> {
    let scale = k.iter().fold(0.0f64, |m, x| m.max(libm::fabs(*x)));
    if !k.iter().all(|x| x.is_finite()) || scale == 0.0 {
        return Err(SettingsError::GainNotPositiveDefinite { gain });
    }
    for r in 0..N {
        for c in 0..r {
            if libm::fabs(k[(r, c)] - k[(c, r)]) > 1e-12 * scale {
                return Err(SettingsError::GainNotSymmetric { gain });
            }
        }
    }
    if Cholesky::<f64, Const<N>>::new(*k).is_none() {
        return Err(SettingsError::GainNotPositiveDefinite { gain });
    }
    Ok(())
}

/// The measurements of one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement<const NR: usize, const NF: usize> {
    /// Joint angles (encoders), rad.
    pub theta: SVector<f64, NR>,
    /// Deflections (strain gauges), m.
    pub e: SVector<f64, NF>,
    /// Joint rates (tachometers), rad/s.
    pub theta_dot: SVector<f64, NR>,
}

/// The reference of one tick: the desired tip position and its derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<const NR: usize> {
    pub p: SVector<f64, NR>,
    pub p_dot: SVector<f64, NR>,
    pub p_ddot: SVector<f64, NR>,
}

/// The command of one tick, V.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command<const NR: usize> {
    /// V_ref = V_refg + V_reff, after the driver limit.
    pub v_ref: SVector<f64, NR>,
    /// The gross-motion part, eq (13).
    pub v_refg: SVector<f64, NR>,
    /// The vibration part, eq (47).
    pub v_reff: SVector<f64, NR>,
    /// Whether any channel was clamped (the integrators held).
    pub saturated: bool,
    /// Whether J_θ was near singular and the damped least-squares step was taken.
    pub damped: bool,
    /// σ̂ = 1/‖J_θ⁻¹‖_F this tick, m/rad (0 when J_θ is exactly singular).
    pub sigma: f64,
}

/// Which signal a measurement error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signal {
    Theta,
    E,
    ThetaDot,
    P,
    PDot,
    PDdot,
}

impl Signal {
    pub fn name(self) -> &'static str {
        match self {
            Signal::Theta => "measurement.theta",
            Signal::E => "measurement.e",
            Signal::ThetaDot => "measurement.theta_dot",
            Signal::P => "reference.p",
            Signal::PDot => "reference.p_dot",
            Signal::PDdot => "reference.p_ddot",
        }
    }
}

/// Why a tick failed. The controller state is untouched when a tick fails.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ControlError {
    /// A NaN or an infinity in an input.
    NonFinite { signal: Signal, index: usize },
    /// A measurement beyond its admissible range.
    OutOfRange {
        signal: Signal,
        index: usize,
        value: f64,
        limit: f64,
    },
    /// J_θ near singular: σ̂ below the threshold.
    NearSingular { sigma: f64, threshold: f64 },
    /// A matrix of the fast subsystem is singular here (M21ᵀM21 or K22).
    Model(Singular),
    /// The command came out non-finite (inputs finite but extreme).
    NonFiniteCommand,
    /// The full law's design has no gain here ([`crate::fast`]).
    Design(crate::fast::FastError),
    /// The full law's observer refused the tick ([`crate::observer`]).
    Observer(crate::observer::ObserverError),
}

impl core::error::Error for ControlError {}
impl core::error::Error for SettingsError {}

impl core::fmt::Display for ControlError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            ControlError::NonFinite { signal, index } => write!(f, "{}[{index}] is not finite", signal.name()),
            ControlError::OutOfRange { signal, index, value, limit } => {
                write!(f, "{}[{index}] = {value} is beyond its range ±{limit}", signal.name())
            }
            ControlError::NearSingular { sigma, threshold } => write!(
                f,
                "J_theta is near singular: 1/|J_theta^-1|_F = {sigma:.3e} m/rad < threshold {threshold:.3e}"
            ),
            ControlError::Model(s) => write!(f, "{s}"),
            ControlError::NonFiniteCommand => write!(f, "the command is not finite"),
            ControlError::Design(e) => write!(f, "full law: {e}"),
            ControlError::Observer(e) => write!(f, "full law: {e}"),
        }
    }
}

/// The controller's state between ticks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State<const NR: usize, const NF: usize> {
    /// z = ∫(p_d − p) dt, m·s (with a catch-up blend, ∫(p_r − p) dt: the blended reference).
    pub z: SVector<f64, NR>,
    /// χ1 = ∫(e − ē) dt, m·s (the full law advances it by its ZOH model's first row: the
    /// model's prediction of that integral).
    pub chi1: SVector<f64, NF>,
}

impl<const NR: usize, const NF: usize> Default for State<NR, NF> {
    fn default() -> Self {
        State {
            z: SVector::zeros(),
            chi1: SVector::zeros(),
        }
    }
}

/// The composite controller (Model: the generated `A` and the settings; Data: the state and
/// a preallocated workspace).
#[derive(Clone, Debug)]
pub struct Controller<A, const NR: usize, const NF: usize> {
    settings: Settings<NR, NF>,
    state: State<NR, NF>,
    terms: ControlTerms<NR, NF>,
    /// The generated tick's coefficients, set once from the settings (the reference and
    /// the state are filled per tick).
    input: ControlInput<NR, NF>,
    /// Whether the settings are the spec's, so that `control_tick_spec` applies.
    spec_tick: bool,
    /// ē of the last successful tick.
    e_bar: SVector<f64, NF>,
    /// `[|Ω J_θ⁻¹ K_I z|_∞, |Ω M21⁺ K1 χ1|_∞]` after the last successful tick, V.
    integral_voltage: [f64; 2],
    /// The controller's model of the arm, with its run-time parameters (its belief, e.g.
    /// about the payload: independent of the plant's).
    model: A,
    /// The catch-up blend ([`Settings::catch_up`]).
    blend: Blend<NR>,
    /// `e_bar` is the previous tick's (the full law's ē̇ feed-forward reads it).
    e_bar_valid: bool,
    e_bar_rate: SVector<f64, NF>,
    /// The online payload estimate ([`Controller::set_estimator`]) and the command the
    /// drivers hold since the last successful tick (what it regresses on).
    estimator: Option<PayloadEstimator<NR, NF>>,
    applied: SVector<f64, NR>,
    /// issue 29 hook: the full law's observer of the fast state ([`crate::observer`];
    /// [`Controller::set_observer`]).
    observer: Option<FastObserver<NF>>,
    /// issue 29 hook: the stiffness scale learnt beside the payload
    /// ([`Controller::set_stiffness_estimator`]).
    stiffness: Option<StiffnessEstimator>,
    /// issue 29 hook: the full law's LQ state weights ([`Controller::set_lq_weights`]).
    lq: Option<crate::fast::LqWeights>,
}

/// What a failed tick restores of the learning: the payload estimator, the model, the
/// stiffness estimator.
type Undo<const NR: usize, const NF: usize, A> =
    (PayloadEstimator<NR, NF>, A, Option<StiffnessEstimator>);

/// The catch-up blend's state: the offset `p₀ − p_d(0)` and the time since it was taken.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Blend<const NR: usize> {
    /// The next tick takes the offset (after [`Controller::begin_motion`]).
    pending: bool,
    offset: SVector<f64, NR>,
    /// Time since the offset was taken, s.
    t: f64,
}

impl<const NR: usize> Blend<NR> {
    fn new() -> Self {
        Blend {
            pending: true,
            offset: SVector::zeros(),
            t: 0.0,
        }
    }

    /// The blended reference at this tick and the blend's next state (`p`: the tip now;
    /// `duration`: `T_b` > 0).
    fn apply(
        &self,
        r: &Reference<NR>,
        p: &SVector<f64, NR>,
        duration: f64,
        ts: f64,
    ) -> (Reference<NR>, Blend<NR>) {
        let (offset, t) = if self.pending {
            (p - r.p, 0.0)
        } else {
            (self.offset, self.t)
        };
        let x = t / duration;
        // β = 1 − (10x³ − 15x⁴ + 6x⁵) on [0, 1], 0 after.
        let (b, db, ddb) = if x >= 1.0 {
            (0.0, 0.0, 0.0)
        } else {
            let x2 = x * x;
            (
                1.0 - x2 * x * (10.0 - 15.0 * x + 6.0 * x2),
                -30.0 * x2 * (1.0 - 2.0 * x + x2) / duration,
                -60.0 * x * (1.0 - 3.0 * x + 2.0 * x2) / (duration * duration),
            )
        };
        (
            Reference {
                p: r.p + offset * b,
                p_dot: r.p_dot + offset * db,
                p_ddot: r.p_ddot + offset * ddb,
            },
            Blend {
                pending: false,
                offset,
                t: if x >= 1.0 { t } else { t + ts },
            },
        )
    }
}

/// The integrator bound of step 6: `x` itself when the voltage it stands for on its own,
/// `|map(x)|_∞`, is at most `limit`, else `x` scaled back along its direction onto the bound;
/// with that voltage. Computed on `x / |x|_∞` so that no intermediate overflows. `None` when
/// `x` or the map is not finite.
fn bound_state<const N: usize, const M: usize>(
    x: &SVector<f64, N>,
    limit: f64,
    map: impl Fn(&SVector<f64, N>) -> Option<SVector<f64, M>>,
) -> Option<(SVector<f64, N>, f64)> {
    if !x.iter().all(|v| v.is_finite()) {
        return None;
    }
    let xmax = x.amax();
    if xmax == 0.0 {
        return Some((*x, 0.0));
    }
    let d = x / xmax;
    let vd = map(&d)?;
    let md = vd.amax();
    if !md.is_finite() {
        return None;
    }
    let v = xmax * md;
    if v <= limit {
        Some((*x, v))
    } else {
        Some((d * (limit / md), limit))
    }
}

/// `Σ x·0`: 0 when every entry is finite, NaN otherwise (`∞·0` and `NaN·0` are NaN); a
/// few multiply-adds, no branch. Callers add the sums of several vectors pairwise so that
/// the additions do not form one long dependency chain.
#[inline(always)]
fn nan_unless_finite(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |acc, x| acc + x * 0.0)
}

/// The coefficients of eq (46) for one deflection's closed-loop pole pair λ1,2 = a ± b j at
/// sampling period `ts`: `K1 = c1 M22 − K22` and `K2 = c2 M22` row by row, with
/// `c1 = (1 − λ1)(1 − λ2) / Ts² = (1 − 2a + a² + b²) / Ts²` and
/// `c2 = ((1 − λ1) + (1 − λ2)) / Ts = (2 − 2a) / Ts`. The one place eq (46) is written: the
/// controller, the generator (for the spec's poles) and the tests' references use it.
pub fn eq46_coefficients([a, b]: [f64; 2], ts: f64) -> (f64, f64) {
    (
        (1.0 - 2.0 * a + a * a + b * b) / (ts * ts),
        (2.0 - 2.0 * a) / ts,
    )
}

/// The generated tick's coefficients from validated settings (the per-tick fields are
/// filled by the tick).
fn law_input<const NR: usize, const NF: usize>(s: &Settings<NR, NF>) -> ControlInput<NR, NF> {
    let mut x = ControlInput {
        kp: s.kp,
        ki: s.ki,
        omega: s.omega,
        ts: s.ts,
        kappa: 1.0,
        eq18: if s.ebar == Ebar::Eq18 { 1.0 } else { 0.0 },
        commanded: if s.slow_acceleration == SlowAcceleration::Commanded {
            1.0
        } else {
            0.0
        },
        ..ControlInput::default()
    };
    for (i, pole) in s.poles.iter().copied().enumerate() {
        (x.c1[i], x.c2[i]) = eq46_coefficients(pole, s.ts);
    }
    x
}

fn check_finite<const N: usize>(v: &SVector<f64, N>, signal: Signal) -> Result<(), ControlError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(ControlError::NonFinite { signal, index }),
        None => Ok(()),
    }
}

fn check_range<const N: usize>(
    v: &SVector<f64, N>,
    signal: Signal,
    limit: f64,
) -> Result<(), ControlError> {
    match v.iter().position(|x| libm::fabs(*x) > limit) {
        Some(index) => Err(ControlError::OutOfRange {
            signal,
            index,
            value: v[index],
            limit,
        }),
        None => Ok(()),
    }
}

impl<A, const NR: usize, const NF: usize> Controller<A, NR, NF>
where
    A: ArmModel<NR, NF>,
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    /// With the model's default run-time parameters (the spec's values).
    pub fn new(settings: Settings<NR, NF>) -> Self {
        Self::with_model(A::default(), settings)
    }

    /// With a model whose run-time parameters are already set.
    pub fn with_model(model: A, settings: Settings<NR, NF>) -> Self {
        Controller {
            settings,
            state: State::default(),
            terms: ControlTerms::default(),
            input: law_input(&settings),
            spec_tick: settings.is_spec_law::<A>(),
            e_bar: SVector::zeros(),
            integral_voltage: [0.0; 2],
            model,
            blend: Blend::new(),
            e_bar_valid: false,
            e_bar_rate: SVector::zeros(),
            estimator: None,
            applied: SVector::zeros(),
            observer: None,
            stiffness: None,
            lq: None,
        }
    }

    /// The controller's model (and its run-time parameters).
    pub fn model(&self) -> &A {
        &self.model
    }

    /// Replace the model's run-time parameters (checked; on an error nothing changes). The
    /// integrator state is kept.
    pub fn set_params(&mut self, p: A::Params) -> Result<(), ParamError> {
        self.model.set_params(p)
    }

    /// Set one run-time parameter of the model by name (checked).
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), ParamError> {
        self.model.set_param(name, value)
    }

    /// With the spec's settings.
    pub fn from_spec() -> Result<Self, SettingsError> {
        Ok(Self::new(SettingsBuilder::<A, NR, NF>::default().build()?))
    }

    pub fn settings(&self) -> &Settings<NR, NF> {
        &self.settings
    }
    pub fn state(&self) -> &State<NR, NF> {
        &self.state
    }
    /// Set the integrator state (e.g. to continue from an earlier run).
    pub fn set_state(&mut self, s: State<NR, NF>) {
        self.state = s;
    }
    pub fn reset(&mut self) {
        self.state = State::default();
        self.blend = Blend::new();
        self.e_bar_valid = false;
        if let Some(o) = self.observer.as_mut() {
            o.reset();
        }
    }

    /// issue 29 hook: the full law estimates its fast state with `observer`
    /// ([`crate::observer`]) from this tick's `e − ē` and acts on the estimate; `χ1` of the
    /// state is then the observer's prediction. `None`: the present full law (χ2 measured,
    /// χ1 advanced by the model). Only the full law reads it.
    pub fn set_observer(&mut self, observer: Option<FastObserver<NF>>) {
        self.observer = observer;
    }

    /// The observer of the fast state, if one runs.
    pub fn observer(&self) -> Option<&FastObserver<NF>> {
        self.observer.as_ref()
    }

    /// Learn the model's payload while running: every tick first feeds the measurement and
    /// the command the drivers held since the previous tick to `estimator`
    /// ([`crate::estimator`]), then sets the model's parameter (the estimator's
    /// `settings().parameter`) to the estimate, so that the law of this tick (the full law's
    /// design, ē, J) uses it. A sample the estimator refuses (a NaN, an implausible row)
    /// leaves the model as it is and does not fail the tick. `None` stops learning (the
    /// model keeps its last estimate).
    pub fn set_estimator(&mut self, estimator: Option<PayloadEstimator<NR, NF>>) {
        self.estimator = estimator.map(|mut e| {
            // It starts from what the model believes now.
            if let Some(v) = self.model.param(e.settings().parameter) {
                e.reset(v);
            }
            e
        });
    }

    /// The payload estimator, if one runs.
    pub fn estimator(&self) -> Option<&PayloadEstimator<NR, NF>> {
        self.estimator.as_ref()
    }

    /// The command the drivers hold since the last successful tick (zero before the first;
    /// [`Self::hold_at`] sets it to the holding voltage).
    pub fn applied(&self) -> &SVector<f64, NR> {
        &self.applied
    }

    /// Feed the estimator (if any) this tick's measurement; update the model's parameter.
    /// Returns what to restore if the tick then fails (the estimator and the model before).
    fn learn(&mut self, m: &Measurement<NR, NF>) -> Option<Undo<NR, NF, A>> {
        let est = self.estimator.as_mut()?;
        let undo = (*est, self.model.clone(), self.stiffness);
        if let Ok(v) = est.update(&self.model, m, &self.applied) {
            let name = est.settings().parameter;
            if self.model.param(name) != Some(v) {
                // The estimator keeps v inside the parameter's admissible range.
                let _ = self.model.set_param(name, v);
            }
            if let Some(st) = self.stiffness.as_mut() {
                // issue 29 hook: the stiffness scale from the same rows (a refused sample
                // leaves it as it is).
                let _ = st.update(est);
            }
        }
        Some(undo)
    }

    /// issue 29 hook: learn a stiffness scale beside the payload ([`crate::stiffness`]; it
    /// needs the payload estimator of [`Self::set_estimator`], whose rows it regresses on).
    /// The full law's K22 (its ē and its design) is then the model's times the scale, once the
    /// scale is identifiable. `None`: the model's stiffness.
    pub fn set_stiffness_estimator(&mut self, st: Option<StiffnessEstimator>) {
        self.stiffness = st;
    }

    /// issue 29 hook: the full law's gain is the LQ gain with these state weights
    /// ([`crate::fast::design_lq`]: `Q = blockdiag(chi1 K22, chi2 M22)` against the voltage,
    /// every pole inside the radius ρ of [`VibrationLaw::Full`]'s ρ²) instead of the
    /// minimum-energy gain. `None` or both weights 0: the minimum-energy gain. Weights not
    /// finite or negative make every full-law tick fail with a typed error.
    pub fn set_lq_weights(&mut self, w: Option<crate::fast::LqWeights>) {
        self.lq = w;
    }

    /// The full law's LQ state weights, if any.
    pub fn lq_weights(&self) -> Option<&crate::fast::LqWeights> {
        self.lq.as_ref()
    }

    /// The stiffness estimator, if one runs.
    pub fn stiffness_estimator(&self) -> Option<&StiffnessEstimator> {
        self.stiffness.as_ref()
    }

    /// The stiffness scale the full law applies to the model's K22 (1 without an estimator).
    pub fn stiffness_scale(&self) -> f64 {
        self.stiffness.map_or(1.0, |s| s.scale())
    }

    /// A new motion starts: with a catch-up blend ([`Settings::catch_up`]), the next tick
    /// takes the tip's offset from its reference and blends from there onto the reference
    /// over `catch_up` seconds. (A new controller starts so too.)
    pub fn begin_motion(&mut self) {
        self.blend = Blend::new();
    }
    /// Set the integrators for a bumpless start at rest at `(θ, e)` with the reference at
    /// the arm's tip and at rest: `χ1 = 0` and `z` such that the gross-motion command
    /// `V_refg = Ω J_θ⁻¹ K_I z` equals `v_hold`, the voltage that holds the arm there
    /// (e.g. [`crate::plant::holding_voltage`] at a static equilibrium), so that the first
    /// tick neither drops nor jerks the arm.
    pub fn hold_at(
        &mut self,
        theta: &SVector<f64, NR>,
        e: &SVector<f64, NF>,
        v_hold: &SVector<f64, NR>,
    ) -> Result<(), ControlError> {
        let v = *v_hold;
        let (mut jt, mut je) = (
            SMatrix::<f64, NR, NR>::zeros(),
            SMatrix::<f64, NR, NF>::zeros(),
        );
        self.model.jacobians(theta, e, &mut jt, &mut je);
        let qd = v.component_div(&self.settings.omega);
        let mut z: SVector<f64, NR> = jt * qd;
        Cholesky::<f64, Const<NR>>::new(self.settings.ki)
            .ok_or(ControlError::NonFiniteCommand)?
            .solve_mut(&mut z);
        if !z.iter().all(|x| x.is_finite()) {
            return Err(ControlError::NonFiniteCommand);
        }
        self.state = State {
            z,
            chi1: SVector::zeros(),
        };
        self.applied = v;
        if let Some(o) = self.observer.as_mut() {
            o.reset();
        }
        Ok(())
    }

    /// ē of the last successful tick.
    pub fn e_bar(&self) -> &SVector<f64, NF> {
        &self.e_bar
    }

    /// The voltages the integrators stand for on their own after the last successful tick,
    /// at its configuration: `[|Ω J_θ⁻¹ K_I z|_∞, |Ω M21⁺ K1 χ1|_∞]`, V; each at most
    /// `settings().integrator_limit` (the module doc, step 6). Zeros before the first tick;
    /// the second is 0 with the vibration law off (χ1 then commands nothing).
    pub fn integral_voltage(&self) -> [f64; 2] {
        self.integral_voltage
    }

    /// The gains K1, K2 in force at this tick's configuration (reads the workspace of the
    /// last `control_terms` evaluation).
    fn gains(&self, k1: &mut SMatrix<f64, NF, NF>, k2: &mut SMatrix<f64, NF, NF>) {
        let t = &self.terms;
        let s = &self.settings;
        if s.spec_gains::<A>() {
            *k1 = match s.gains {
                GainLaw::Physical => t.k1,
                GainLaw::Paper => t.k1_paper,
            };
            *k2 = t.k2;
            return;
        }
        // Eq (46) with overridden Ts or poles: K1 = diag(c1) M22 − K22, K2 = diag(c2) M22.
        let stiff = match s.gains {
            GainLaw::Physical => t.k22_0,
            GainLaw::Paper => t.k22_0 / self.model.scale(),
        };
        for r in 0..NF {
            let (c1, c2) = eq46_coefficients(s.poles[r], s.ts);
            for c in 0..NF {
                k1[(r, c)] = c1 * t.m22_0[(r, c)] - stiff[(r, c)];
                k2[(r, c)] = c2 * t.m22_0[(r, c)];
            }
        }
    }

    /// One tick. On error the state is left untouched.
    ///
    /// Runs the model's generated tick ([`ArmModel::control_tick`]: the whole law as one
    /// straight-line function) and keeps here only the branches: the input checks, the
    /// singularity test, the driver limit, conditional integration and the integrator bound.
    /// Whenever the generated tick cannot decide alone — the model has none, a pivot check
    /// failed, J_θ is below the singularity threshold (an error, or the damped step), or a
    /// value is not finite — the tick is the reference implementation's
    /// ([`Self::tick_reference`]), so the two give the same result on every input (to
    /// rounding: `tests/generated_tick.rs`).
    pub fn tick(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
    ) -> Result<Command<NR>, ControlError> {
        self.check_inputs(m, r)?;
        let undo = self.learn(m);
        let c = if self.spec_tick_applies() {
            match self.generated_unchecked(m, r) {
                Some(c) => Ok(c),
                None => self.tick_unchecked(m, r),
            }
        } else {
            self.tick_unchecked(m, r)
        };
        self.commit_learning(c, undo)
    }

    /// After a tick: on success the command is what the drivers hold now; on an error the
    /// estimator and the model's parameter go back to what they were before the tick (the
    /// state is left untouched, the estimator included).
    fn commit_learning(
        &mut self,
        c: Result<Command<NR>, ControlError>,
        undo: Option<Undo<NR, NF, A>>,
    ) -> Result<Command<NR>, ControlError> {
        match c {
            Ok(c) => {
                self.applied = c.v_ref;
                Ok(c)
            }
            Err(e) => {
                if let Some((est, model, stiffness)) = undo {
                    self.estimator = Some(est);
                    self.model = model;
                    self.stiffness = stiffness;
                }
                Err(e)
            }
        }
    }

    /// Whether the generated tick implements the settings' law (the paper's, without a
    /// catch-up blend; the full law is [`Self::tick_reference`]'s alone).
    fn spec_tick_applies(&self) -> bool {
        self.settings.law == VibrationLaw::Paper && self.settings.catch_up == 0.0
    }

    /// The generated path of [`Self::tick`] alone: the command when the generated tick
    /// decides, `Ok(None)` (state untouched) where `tick` falls back on the reference, or
    /// where the settings' law has no generated tick (the full law, a catch-up blend). It
    /// does not feed the payload estimator. For tests and benchmarks.
    pub fn tick_generated(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
    ) -> Result<Option<Command<NR>>, ControlError> {
        self.check_inputs(m, r)?;
        if !self.spec_tick_applies() {
            return Ok(None);
        }
        Ok(self.generated_unchecked(m, r))
    }

    /// The reference implementation of [`Self::tick`], by hand from the generated model
    /// terms ([`ArmModel::control_terms`]) with nalgebra: the readable statement of the law,
    /// and what the generated tick is tested against.
    pub fn tick_reference(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
    ) -> Result<Command<NR>, ControlError> {
        self.check_inputs(m, r)?;
        let undo = self.learn(m);
        let c = self.tick_unchecked(m, r);
        self.commit_learning(c, undo)
    }

    /// Every input finite, and the measurements within their ranges.
    #[inline(always)]
    fn check_inputs(&self, m: &Measurement<NR, NF>, r: &Reference<NR>) -> Result<(), ControlError> {
        let s = &self.settings;
        // Fast path: one branch-free pass; the checks below name the culprit.
        let f = |v: &[f64]| nan_unless_finite(v);
        let sum = (f(m.theta.as_slice()) + f(m.e.as_slice()))
            + (f(m.theta_dot.as_slice()) + f(r.p.as_slice()))
            + (f(r.p_dot.as_slice()) + f(r.p_ddot.as_slice()));
        let ok = sum == 0.0;
        let mut in_range = true;
        for x in m.e.as_slice() {
            in_range &= libm::fabs(*x) <= s.max_deflection;
        }
        for x in m.theta_dot.as_slice() {
            in_range &= libm::fabs(*x) <= s.max_joint_rate;
        }
        if ok && in_range {
            return Ok(());
        }
        check_finite(&m.theta, Signal::Theta)?;
        check_finite(&m.e, Signal::E)?;
        check_finite(&m.theta_dot, Signal::ThetaDot)?;
        check_finite(&r.p, Signal::P)?;
        check_finite(&r.p_dot, Signal::PDot)?;
        check_finite(&r.p_ddot, Signal::PDdot)?;
        check_range(&m.e, Signal::E, s.max_deflection)?;
        check_range(&m.theta_dot, Signal::ThetaDot, s.max_joint_rate)?;
        Ok(())
    }

    /// The tick through the generated law, or `None` when it must be the reference's (see
    /// [`Self::tick`]). Changes the state only when it returns `Some`.
    fn generated_unchecked(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
    ) -> Option<Command<NR>> {
        let s = &self.settings;
        let x = &mut self.input;
        x.p_d = r.p;
        x.p_dot_d = r.p_dot;
        x.p_ddot_d = r.p_ddot;
        x.z = self.state.z;
        x.chi1 = self.state.chi1;
        if s.gains == GainLaw::Paper {
            x.kappa = 1.0 / self.model.scale();
        }
        // A local, not a field: once the generated function is inlined its outputs stay in
        // registers.
        let mut out = ControlOutput::default();
        let r = if self.spec_tick {
            self.model
                .control_tick_spec(&m.theta, &m.e, &m.theta_dot, x, &mut out)
        } else {
            self.model
                .control_tick(&m.theta, &m.e, &m.theta_dot, x, &mut out)
        };
        match r {
            Some(Ok(())) => {}
            _ => return None,
        }
        let o = &out;
        // Below the threshold the reference decides (an error, or the damped step).
        // σ̂ = ∞ (det J_θ overflowed while its adjugate did not) is a singular J_θ to the
        // reference (σ̂ = 0 there), so it decides that too.
        if !(o.sigma >= s.singularity_threshold && o.sigma < f64::INFINITY) {
            return None;
        }
        let v_refg = o.v_refg;
        let (v_reff, chi1_next, e_bar) = if s.vibration {
            (o.v_reff, self.state.chi1 + o.chi2 * s.ts, o.e_bar)
        } else {
            (SVector::zeros(), self.state.chi1, SVector::zeros())
        };
        let mut v_ref = v_refg + v_reff;
        let mut saturated = false;
        for v in v_ref.as_mut_slice() {
            if libm::fabs(*v) > s.voltage_limit {
                *v = libm::copysign(s.voltage_limit, *v);
                saturated = true;
            }
        }
        // Conditional integration, and the integrator bound by linearity: the voltage a
        // candidate state stands for is the held state's plus one step's.
        let (z, vz, chi1, vchi) = if saturated {
            (self.state.z, o.vz_held, self.state.chi1, o.vchi_held)
        } else {
            (
                self.state.z + o.err * s.ts,
                o.vz_held + o.vz_step,
                chi1_next,
                o.vchi_held + o.vchi_step,
            )
        };
        let f = |v: &[f64]| nan_unless_finite(v);
        let sum = ((f(v_ref.as_slice()) + f(v_refg.as_slice()))
            + (f(v_reff.as_slice()) + f(z.as_slice())))
            + ((f(vz.as_slice()) + f(vchi.as_slice()))
                + (f(chi1_next.as_slice()) + f(chi1.as_slice())));
        if sum != 0.0 {
            return None;
        }
        let lim = s.integrator_limit;
        let bound = |v: &SVector<f64, NR>| {
            let a = v
                .as_slice()
                .iter()
                .fold(0.0f64, |m, x| m.max(libm::fabs(*x)));
            if a <= lim {
                (1.0, a)
            } else {
                (lim / a, lim)
            }
        };
        let (fz, volt_z) = bound(&vz);
        let (fchi, volt_chi) = if s.vibration {
            bound(&vchi)
        } else {
            (1.0, 0.0)
        };
        // x · 1 is x exactly.
        self.state.z = z * fz;
        self.state.chi1 = chi1 * fchi;
        self.integral_voltage = [volt_z, volt_chi];
        self.e_bar = e_bar;
        Some(Command {
            v_ref,
            v_refg,
            v_reff,
            saturated,
            damped: false,
            sigma: o.sigma,
        })
    }

    /// The reference tick after the input checks.
    fn tick_unchecked(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
    ) -> Result<Command<NR>, ControlError> {
        let s = self.settings;
        self.model
            .control_terms(&m.theta, &m.e, &m.theta_dot, &mut self.terms)
            .map_err(ControlError::Model)?;
        if let (VibrationLaw::Full { .. }, Some(st)) = (s.law, &self.stiffness) {
            // issue 29 hook: the learnt stiffness scale on the full law's K22.
            let k = st.scale();
            if k != 1.0 {
                self.terms.k22_0 *= k;
            }
        }
        let t = &self.terms;
        let (blended, blend) = if s.catch_up > 0.0 {
            self.blend.apply(r, &t.p, s.catch_up, s.ts)
        } else {
            (*r, self.blend)
        };
        let r = &blended;
        // Gross motion, eq (13).
        let err = r.p - t.p;
        let mut u = r.p_dot + s.kp * err + s.ki * self.state.z;
        let j = JInverse::new(t.j_theta, s.singularity_threshold, s.singularity);
        let full = s.vibration && matches!(s.law, VibrationLaw::Full { .. });
        let vib = if s.vibration {
            Some(self.vibration(m, r, &err, &j)?)
        } else {
            None
        };
        let mut ebar_rate = SVector::zeros();
        if let (true, Some(v)) = (full && self.e_bar_valid, &vib) {
            // The full law's feed-forward of the quasi-static deflection's motion: the tip
            // moves by J_e ē̇ besides J_θ θ̇, so ask the joints for ṗ − J_e ē̇.
            let (mut jt, mut je) = (SMatrix::zeros(), SMatrix::zeros());
            self.model.jacobians(&m.theta, &m.e, &mut jt, &mut je);
            // (ē also moves when the payload estimate does; holding ē̇ on such ticks was
            // measured and made the 0.8 kg trial slightly worse: README.)
            let raw = (v.e_bar - self.e_bar) / s.ts;
            let a = s.ts / (FULL_EBAR_RATE_FILTER + s.ts);
            ebar_rate = self.e_bar_rate + (raw - self.e_bar_rate) * a;
            u -= je * ebar_rate;
        }
        let qd_cmd = j.solve(&u).ok_or(j.near_singular())?;
        let v_refg = s.omega.component_mul(&qd_cmd);
        let vib = if let Some(v) = vib {
            v
        } else {
            Vibration {
                v_reff: SVector::zeros(),
                chi1_next: self.state.chi1,
                e_bar: SVector::zeros(),
                chi_gain: SMatrix::zeros(),
                observed: None,
            }
        };
        let c = self.limit_and_integrate(&err, v_refg, vib, &j, &ebar_rate)?;
        self.blend = blend;
        self.e_bar_valid = s.vibration;
        self.e_bar_rate = ebar_rate;
        Ok(c)
    }

    /// Vibration damping of the reference tick, eq (18), (24)-(48).
    fn vibration(
        &self,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
        err: &SVector<f64, NR>,
        j: &JInverse<NR>,
    ) -> Result<Vibration<NR, NF>, ControlError> {
        let (s, t) = (&self.settings, &self.terms);
        let Some(k22) = Cholesky::<f64, Const<NF>>::new(t.k22_0) else {
            return Err(ControlError::Model(Singular {
                matrix: "K22(theta, 0)",
                pivot: 0,
            }));
        };
        let mut load = t.g2_0;
        if s.ebar == Ebar::Eq18 {
            let accel = match s.slow_acceleration {
                SlowAcceleration::Desired => r.p_ddot - t.jdot_theta_dot,
                SlowAcceleration::Commanded => {
                    r.p_ddot + s.kp * (r.p_dot - t.j_theta * m.theta_dot) + s.ki * err
                        - t.jdot_theta_dot
                }
            };
            let qdd = j.solve(&accel).ok_or(j.near_singular())?;
            load += t.m21_0 * qdd + t.h2_0;
        }
        let mut x: SVector<f64, NF> = load;
        k22.solve_mut(&mut x);
        let e_bar = -x;
        let chi2 = m.e - e_bar;
        if let VibrationLaw::Full { radius } = s.law {
            return self.full_vibration(chi2, e_bar, radius);
        }
        let (mut k1, mut k2) = (SMatrix::zeros(), SMatrix::zeros());
        self.gains(&mut k1, &mut k2);
        let w = k1 * self.state.chi1 + k2 * chi2;
        Ok(Vibration {
            v_reff: s.omega.component_mul(&(t.m21_pinv * w)),
            chi1_next: self.state.chi1 + chi2 * s.ts,
            e_bar,
            chi_gain: t.m21_pinv * k1,
            observed: None,
        })
    }

    /// The full law's vibration command ([`crate::fast`]): the exact ZOH model of the fast
    /// subsystem at (θ, 0) and its minimum-energy gain, designed afresh every tick;
    /// `u_f = −(K1 χ1 + K2 χ2)` (joint velocities), `V_reff = Ω ∘ u_f`. χ1 advances by the
    /// model's own first row, `χ1⁺ = C χ1 + S χ2 + S2 b u_f`, so that the state the
    /// controller carries is the state the design closes the loop on.
    fn full_vibration(
        &self,
        chi2: SVector<f64, NF>,
        e_bar: SVector<f64, NF>,
        radius: f64,
    ) -> Result<Vibration<NR, NF>, ControlError> {
        let (s, t) = (&self.settings, &self.terms);
        let z =
            crate::fast::zoh(&t.m22_0, &t.k22_0, &t.m21_0, s.ts).map_err(ControlError::Design)?;
        let g = match &self.lq {
            // issue 29 hook: the LQ gain with Q > 0.
            Some(w) => crate::fast::design_lq(&z, radius, &s.omega, w, &t.k22_0, &t.m22_0),
            None => crate::fast::design(&z, radius, &s.omega),
        }
        .map_err(ControlError::Design)?;
        if let Some(mut observer) = self.observer {
            // issue 29 hook: act on the observer's estimate (corrected by e − ē).
            observer.correct(&chi2).map_err(ControlError::Observer)?;
            let x = observer.estimate();
            let u = -(g.k1 * x.chi1 + g.k2 * x.chi2);
            return Ok(Vibration {
                v_reff: s.omega.component_mul(&u),
                // Replaced by the observer's prediction at the commit.
                chi1_next: x.chi1,
                e_bar,
                chi_gain: -g.k1,
                observed: Some(Observed {
                    observer,
                    zoh: z,
                    u,
                }),
            });
        }
        let chi1 = self.state.chi1;
        let u = -(g.k1 * chi1 + g.k2 * chi2);
        let chi1_next = if FULL_CHI1_MODEL_ROW {
            z.ad.a * chi1 + z.ad.b * chi2 + z.bd.top * u
        } else {
            chi1 + chi2 * s.ts
        };
        Ok(Vibration {
            v_reff: s.omega.component_mul(&u),
            chi1_next,
            e_bar,
            chi_gain: -g.k1,
            observed: None,
        })
    }

    /// The end of the reference tick: the driver limit, conditional integration and the
    /// integrator bound; commits the state.
    fn limit_and_integrate(
        &mut self,
        err: &SVector<f64, NR>,
        v_refg: SVector<f64, NR>,
        mut vib: Vibration<NR, NF>,
        j: &JInverse<NR>,
        ebar_rate: &SVector<f64, NF>,
    ) -> Result<Command<NR>, ControlError> {
        let s = self.settings;
        let mut v_ref = v_refg + vib.v_reff;
        let mut saturated = false;
        for v in v_ref.iter_mut() {
            if libm::fabs(*v) > s.voltage_limit {
                *v = libm::copysign(s.voltage_limit, *v);
                saturated = true;
            }
        }
        if !v_ref
            .iter()
            .chain(v_refg.iter())
            .chain(vib.v_reff.iter())
            .all(|x| x.is_finite())
            || !vib.chi1_next.iter().all(|x| x.is_finite())
        {
            return Err(ControlError::NonFiniteCommand);
        }
        // issue 29 hook: the observer predicts the next tick with the fast input applied
        // (the driver limit's cut counted against it); its χ̂1 is the state's χ1.
        let mut observer = None;
        if let Some(o) = &vib.observed {
            let cut = (v_ref - (v_refg + vib.v_reff)).component_div(&s.omega);
            let mut next = o.observer;
            next.predict(&o.zoh, &(o.u + cut), ebar_rate)
                .map_err(ControlError::Observer)?;
            vib.chi1_next = next.estimate().chi1;
            observer = Some(next);
        }
        // Conditional integration, then the integrator bound (step 6), applied to the held
        // state too: a state beyond the bound (wound up, set from outside, or from another
        // configuration) is brought back onto it. A candidate that is not finite is not taken.
        let (z_next, mut chi1_cand) = if saturated {
            (self.state.z, self.state.chi1)
        } else {
            (self.state.z + err * s.ts, vib.chi1_next)
        };
        if observer.is_some() {
            // The observer's χ̂1 is an estimate, not an integral: it never holds.
            chi1_cand = vib.chi1_next;
        }
        let lim = s.integrator_limit;
        let z_map = |d: &SVector<f64, NR>| j.solve(&(s.ki * d)).map(|q| s.omega.component_mul(&q));
        let bounded_z =
            bound_state(&z_next, lim, z_map).or_else(|| bound_state(&self.state.z, lim, z_map));
        let bounded_chi1 = if s.vibration {
            let chi_map = |d: &SVector<f64, NF>| Some(s.omega.component_mul(&(vib.chi_gain * d)));
            bound_state(&chi1_cand, lim, chi_map)
                .or_else(|| bound_state(&self.state.chi1, lim, chi_map))
        } else {
            Some((chi1_cand, 0.0))
        };
        if let Some((z, v)) = bounded_z {
            self.state.z = z;
            self.integral_voltage[0] = v;
        }
        if let Some((chi1, v)) = bounded_chi1 {
            self.state.chi1 = chi1;
            self.integral_voltage[1] = v;
        }
        if let Some(mut o) = observer {
            o.set_chi1(&self.state.chi1);
            self.observer = Some(o);
        }
        self.e_bar = vib.e_bar;
        Ok(Command {
            v_ref,
            v_refg,
            v_reff: vib.v_reff,
            saturated,
            damped: !j.regular,
            sigma: j.sigma,
        })
    }
}

/// What the reference tick's vibration law computes (zeros, and χ1 held, when it is off).
struct Vibration<const NR: usize, const NF: usize> {
    v_reff: SVector<f64, NR>,
    chi1_next: SVector<f64, NF>,
    e_bar: SVector<f64, NF>,
    /// `V_χ = Ω ∘ (chi_gain χ1)`: the voltage χ1 stands for (M21⁺K1 for the paper's law,
    /// −K1 for the full law).
    chi_gain: SMatrix<f64, NR, NF>,
    /// issue 29 hook: the observer corrected by this tick's measurement, the tick's ZOH model
    /// and the fast input commanded (predicted at the commit with the input applied).
    observed: Option<Observed<NR, NF>>,
}

/// The observer's part of one full-law tick (issue 29).
struct Observed<const NR: usize, const NF: usize> {
    observer: FastObserver<NF>,
    zoh: crate::fast::Zoh<NR, NF>,
    u: SVector<f64, NR>,
}

/// Whether the full law advances χ1 by its model's first row (else by the rectangle rule).
const FULL_CHI1_MODEL_ROW: bool = true;

/// Time constant of the first-order low-pass on the full law's ē̇ (the finite difference of ē
/// over one tick), s. Measured on the FLEBOT II trials (README): 0 diverges with the default
/// sensor noise (the tachometers reach ē through h2 and J̇θ̇, and 1/Ts amplifies them);
/// 0.01–0.03 s give the same convergence (0.81 s) and final errors ≤ 0.42 mm; longer lags
/// the feed-forward (rms 1.2 mm at 0.1 s).
pub const FULL_EBAR_RATE_FILTER: f64 = 0.02;

/// The map `y ↦ J_θ⁻¹ y` of one reference tick, or its damped least-squares stand-in where
/// J_θ is singular or below the singularity threshold (`None` under
/// [`SingularityPolicy::Error`]).
struct JInverse<const NR: usize> {
    j: SMatrix<f64, NR, NR>,
    inv: Option<SMatrix<f64, NR, NR>>,
    /// σ̂ = 1/‖J_θ⁻¹‖_F (0 where J_θ has no inverse or its norm is not finite).
    sigma: f64,
    threshold: f64,
    /// J_θ⁻¹ exists and σ̂ ≥ the threshold.
    regular: bool,
    policy: SingularityPolicy,
}

impl<const NR: usize> JInverse<NR> {
    fn new(j: SMatrix<f64, NR, NR>, threshold: f64, policy: SingularityPolicy) -> Self {
        let inv = j.try_inverse();
        let sigma = match &inv {
            Some(ji) => {
                let n = ji.norm();
                if n.is_finite() && n > 0.0 {
                    1.0 / n
                } else {
                    0.0
                }
            }
            None => 0.0,
        };
        JInverse {
            j,
            inv,
            sigma,
            threshold,
            regular: inv.is_some() && sigma >= threshold,
            policy,
        }
    }

    fn near_singular(&self) -> ControlError {
        ControlError::NearSingular {
            sigma: self.sigma,
            threshold: self.threshold,
        }
    }

    fn solve(&self, y: &SVector<f64, NR>) -> Option<SVector<f64, NR>> {
        match (&self.inv, self.regular) {
            (Some(ji), true) => Some(ji * y),
            _ => match self.policy {
                SingularityPolicy::Error => None,
                SingularityPolicy::DampedLeastSquares { damping } => {
                    let jjt = self.j * self.j.transpose()
                        + SMatrix::<f64, NR, NR>::identity() * (damping * damping);
                    Cholesky::<f64, Const<NR>>::new(jjt).map(|c| {
                        let mut x: SVector<f64, NR> = *y;
                        c.solve_mut(&mut x);
                        self.j.transpose() * x
                    })
                }
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::eq46_coefficients;

    /// Per deflection the closed loop of eq (46) is `z² − (2 − c2 Ts) z + (1 − c2 Ts + c1 Ts²)`
    /// (the M22 of the row cancels): its roots must be the designed pair a ± b j.
    #[test]
    fn eq46_coefficients_place_the_pole_pair() {
        for (a, b, ts) in [(0.9, 0.05, 1.0 / 128.0), (0.5, 0.0, 0.01), (-0.3, 0.7, 2.0)] {
            let (c1, c2) = eq46_coefficients([a, b], ts);
            let sum = 2.0 - c2 * ts;
            let product = 1.0 - c2 * ts + c1 * ts * ts;
            assert!(
                (sum - 2.0 * a).abs() < 1e-14,
                "λ1 + λ2 = {sum}, not {}",
                2.0 * a
            );
            assert!(
                (product - (a * a + b * b)).abs() < 1e-14,
                "λ1 λ2 = {product}"
            );
        }
    }
}
