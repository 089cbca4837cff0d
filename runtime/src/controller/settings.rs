//! The controller's settings: what every law shares ([`Settings`]), the law and only its own
//! settings ([`Law`]), their builder ([`SettingsBuilder`], from the spec's values) and the
//! typed error of a setting that fails validation.
//!
//! This file is long: every setting of every law, its builder, its validation and its typed
//! error in one place, so that a setting and its check cannot drift apart (the observed law's
//! own settings are in `observed.rs`).
//!
//! A law carries only what it reads, so that no nonsense combination can be said: the
//! paper's poles and gain law belong to [`PaperLaw`], the full law's pole radius to
//! [`FullLaw`], and the PI law alone has neither.
//!
//! ```compile_fail,E0560
//! use flebot_runtime::controller::{Ebar, FullLaw, GainLaw, Law};
//! // The full law has no gain law of eq (46): this does not compile.
//! let law: Law<4> = Law::Full(FullLaw { radius: 0.9, ebar: Ebar::default(), gains: GainLaw::Paper });
//! ```
//!
//! ```compile_fail,E0560
//! use flebot_runtime::controller::{Law, PaperLaw};
//! // The paper's law has no pole radius.
//! let law: Law<4> = Law::Paper(PaperLaw { radius: 0.9, ..PaperLaw::new([[0.9, 0.1]; 4]) });
//! ```
//!
//! ```
//! use flebot_runtime::controller::{Ebar, FullLaw, GainLaw, Law, PaperLaw};
//! // What compiles: each law with its own settings.
//! let paper: Law<4> = Law::Paper(PaperLaw { gains: GainLaw::Paper, ..PaperLaw::new([[0.9, 0.1]; 4]) });
//! let full: Law<4> = Law::Full(FullLaw { radius: 0.8, ..FullLaw::default() });
//! let pi: Law<4> = Law::Pi;
//! # let _ = (paper, full, pi, Ebar::Gravity);
//! ```

use core::marker::PhantomData;

use nalgebra::{Cholesky, Const, SMatrix, SVector};

use super::observed::check_observed;
pub use super::observed::{
    ObservedLaw, SlowMotion, DEFAULT_GAUGE_SIGMA, DEFAULT_OBSERVED_LQ, DEFAULT_OBSERVED_RADIUS,
    REFERENCE_RATE_HORIZON,
};
use crate::ControlModel;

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

/// Default smallest admissible σ̂ of J_θ when the spec gives none, m/rad.
pub const DEFAULT_SINGULARITY_THRESHOLD: f64 = 1e-3;

/// Default integrator limit as a multiple of the spec's driver limit: each of the two
/// integral terms may ask half of it, so that together they cannot hold the drivers in
/// saturation (the module doc of [`crate::controller`], step 6).
pub const INTEGRATOR_SHARE: f64 = 0.5;

/// Default integrator limit with no driver limit at all (no saturation, so no lock-up to
/// prevent: the bound only keeps the integrators finite and bounded), V.
pub const UNLIMITED_INTEGRATOR_LIMIT: f64 = 1e3;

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

/// Which quasi-static deflection ē a vibration law regulates around.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Ebar {
    /// Eq (18) with gravity, h2 and this slow acceleration of the arm (the default:
    /// [`SlowAcceleration::Desired`]).
    Eq18(SlowAcceleration),
    /// Gravity only: `ē = −K22⁻¹ g2` (the crude variant).
    Gravity,
}

impl Default for Ebar {
    fn default() -> Self {
        Ebar::Eq18(SlowAcceleration::Desired)
    }
}

/// Which gain law of eq (46).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GainLaw {
    /// Physical time: K22 in eq (46) (the default, consistent with sampling Ts in seconds).
    Physical,
    /// As printed: K̃22 = K22 / k (derived in the stretched time τ = t/ε, sampled in seconds).
    Paper,
}

/// The paper's pole assignment, eq (46)-(48): designed for `n_f` inputs, applied through M21⁺
/// (with n_f > n_r some designed poles are not the ones closed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaperLaw<const NF: usize> {
    /// [a, b] per deflection: the pair a ± b j (inside the unit circle).
    pub poles: [[f64; 2]; NF],
    pub gains: GainLaw,
    pub ebar: Ebar,
}

impl<const NF: usize> PaperLaw<NF> {
    /// With these poles, in physical time, ē of eq (18) with the desired slow acceleration
    /// (the spec's law with the spec's poles: `PaperLaw::new(arm::POLES)`).
    pub const fn new(poles: [[f64; 2]; NF]) -> Self {
        PaperLaw {
            poles,
            gains: GainLaw::Physical,
            ebar: Ebar::Eq18(SlowAcceleration::Desired),
        }
    }

    /// Poles given as a list of complex numbers (re, im), two per deflection, entries 2i
    /// and 2i+1 conjugates, as the pairs [a, b] of [`PaperLaw::poles`].
    pub fn pairs(list: &[(f64, f64)]) -> Result<[[f64; 2]; NF], SettingsError> {
        if list.len() != 2 * NF {
            return Err(SettingsError::PoleCount {
                expected: 2 * NF,
                found: list.len(),
            });
        }
        let mut pairs = [[0.0; 2]; NF];
        for (i, pair) in pairs.iter_mut().enumerate() {
            let (a, b) = (list[2 * i], list[2 * i + 1]);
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
        Ok(pairs)
    }
}

/// The full law ([`crate::fast`]; docs/DESIGN.md 3c): designed on the true input channel (the
/// joints' fast velocity through M21) on the exact ZOH model, every pole at `radius` times
/// its open-loop position, recomputed every tick at (θ, 0) with the model's run-time
/// parameters; the gross-motion command adds the deflection's motion `−J_e ē̇`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FullLaw {
    /// ρ² in [`MIN_FULL_RADIUS`], [`MAX_FULL_RADIUS`] (default [`DEFAULT_FULL_RADIUS`]).
    pub radius: f64,
    pub ebar: Ebar,
}

impl Default for FullLaw {
    fn default() -> Self {
        FullLaw {
            radius: DEFAULT_FULL_RADIUS,
            ebar: Ebar::default(),
        }
    }
}

/// The control law: the gross-motion law of eq (13) with the vibration law it carries.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Law<const NF: usize> {
    /// The PI law of eq (13) alone: no vibration law (χ1 is held, ē is 0).
    Pi,
    /// The paper's pole assignment, eq (46)-(48).
    Paper(PaperLaw<NF>),
    /// The full law (issue 13).
    Full(FullLaw),
    /// The full law on an observer's estimate of its fast state, with an LQ gain (issue 29).
    Observed(ObservedLaw),
}

impl<const NF: usize> Law<NF> {
    /// Whether a vibration law acts (not [`Law::Pi`]).
    pub fn vibration(&self) -> bool {
        !matches!(self, Law::Pi)
    }

    /// ē of the vibration law (`None` for [`Law::Pi`]).
    pub fn ebar(&self) -> Option<Ebar> {
        match self {
            Law::Pi => None,
            Law::Paper(p) => Some(p.ebar),
            Law::Full(f) => Some(f.ebar),
            Law::Observed(o) => Some(o.ebar),
        }
    }

    /// Whether the law is the full law, with or without its observer (the laws of
    /// [`crate::fast`]'s design).
    pub fn is_full(&self) -> bool {
        matches!(self, Law::Full(_) | Law::Observed(_))
    }
}

/// What to do when `J_θ` is near singular.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SingularityPolicy {
    /// Return [`ControlError::NearSingular`](super::ControlError::NearSingular).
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
    /// The observed law's LQ weights must be finite and >= 0.
    LqWeights { chi1: f64, chi2: f64 },
    /// An observer setting out of its range (the observed law).
    Observer { setting: &'static str, value: f64 },
    /// The pose law's posture θ_0 has an entry that is not finite.
    Posture { joint: usize, value: f64 },
    /// The pose law's posture gain k_0 must be finite and >= 0 (1/s).
    PostureGain { value: f64 },
    /// A posture objective on an arm with no spare joint (six joints or fewer for the six
    /// task coordinates): it could have no effect, so it is refused.
    PostureWithoutSpareJoint { joints: usize },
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
            SettingsError::LqWeights { .. } => "lq",
            SettingsError::Observer { setting, .. } => setting,
            SettingsError::Posture { .. } | SettingsError::PostureWithoutSpareJoint { .. } => {
                "posture"
            }
            SettingsError::PostureGain { .. } => "posture_gain",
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
            SettingsError::LqWeights { chi1, chi2 } => {
                write!(f, "lq = {chi1},{chi2}: the LQ weights must be finite and >= 0")
            }
            SettingsError::Observer { setting, value } => {
                write!(f, "observer {setting} = {value} is out of its range")
            }
            SettingsError::Posture { joint, value } => {
                write!(f, "posture[{joint}] = {value} is not finite")
            }
            SettingsError::PostureGain { value } => {
                write!(f, "posture_gain = {value}: the posture gain must be finite and >= 0 (1/s)")
            }
            SettingsError::PostureWithoutSpareJoint { joints } => write!(
                f,
                "posture: an arm of {joints} joints has no spare joint for the pose task's six coordinates, so a posture objective could have no effect"
            ),
        }
    }
}

impl core::error::Error for SettingsError {}

/// Validated controller settings: what every law shares, and the law with its own.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive] // settings come from `SettingsBuilder::build`, which validates them
pub struct Settings<const NR: usize, const NF: usize> {
    pub ts: f64,
    pub kp: SMatrix<f64, NR, NR>,
    pub ki: SMatrix<f64, NR, NR>,
    /// Driver voltage limit per joint, V (infinite: none).
    pub voltage_limit: f64,
    /// Threshold on σ̂ = 1/‖J_θ⁻¹‖_F, m/rad.
    pub singularity_threshold: f64,
    pub singularity: SingularityPolicy,
    /// Largest admissible |e_i|, m (a strain gauge reading beyond it is a sensor fault).
    pub max_deflection: f64,
    /// Largest admissible |θ̇_i|, rad/s.
    pub max_joint_rate: f64,
    /// The drivers' back-emf coefficients Ω (V·s/rad): `V_refg = Ω θ̇_cmd`.
    pub omega: SVector<f64, NR>,
    /// Bound `L` of the integrators, V (default half the driver limit: 5 V for FLEBOT II's
    /// 10 V): after every successful tick `|Ω J_θ⁻¹ K_I z|_∞ ≤ L` and `|Ω M21⁺ K1 χ1|_∞ ≤ L`
    /// at that tick's configuration (the module doc of [`crate::controller`], step 6).
    pub integrator_limit: f64,
    /// Catch-up blend time, s (0: none). With `T_b > 0` the law tracks
    /// `p_r = p_d + β(τ/T_b) (p₀ − p_d(0))` instead of `p_d`, where `p₀ − p_d(0)` is the tip's
    /// offset from the reference at the first tick after
    /// [`Controller::begin_motion`](super::Controller::begin_motion) and
    /// `β = 1 − 10x³ + 15x⁴ − 6x⁵` (1 at the start, 0 from `T_b` on, flat at both ends): the
    /// reference starts where the arm is and blends onto the path, so the catch-up is a
    /// motion the law is asked to make (ē follows its acceleration) rather than an error the
    /// integrators and the vibration law fight over.
    pub catch_up: f64,
    /// The law.
    pub law: Law<NF>,
}

/// Builder of [`Settings`]: starts from the spec's values and the paper's law at the spec's
/// poles; every override is validated by [`SettingsBuilder::build`].
#[derive(Clone, Debug)]
pub struct SettingsBuilder<A, const NR: usize, const NF: usize> {
    ts: f64,
    kp: SMatrix<f64, NR, NR>,
    ki: SMatrix<f64, NR, NR>,
    voltage_limit: f64,
    singularity_threshold: f64,
    singularity: SingularityPolicy,
    max_deflection: f64,
    max_joint_rate: f64,
    /// None: the default of [`SettingsBuilder::integrator_limit`].
    integrator_limit: Option<f64>,
    catch_up: f64,
    law: Law<NF>,
    _a: PhantomData<A>,
}

impl<A: ControlModel<NR, NF>, const NR: usize, const NF: usize> Default
    for SettingsBuilder<A, NR, NF>
{
    fn default() -> Self {
        SettingsBuilder {
            ts: A::TS,
            kp: SMatrix::from_diagonal(&SVector::from(A::KP)),
            ki: SMatrix::from_diagonal(&SVector::from(A::KI)),
            voltage_limit: A::VOLTAGE_LIMIT.unwrap_or(f64::INFINITY),
            singularity_threshold: A::SINGULARITY_THRESHOLD
                .unwrap_or(DEFAULT_SINGULARITY_THRESHOLD),
            singularity: SingularityPolicy::Error,
            max_deflection: 0.1,
            max_joint_rate: 20.0,
            integrator_limit: None,
            catch_up: 0.0,
            law: Law::Paper(PaperLaw::new(A::POLES)),
            _a: PhantomData,
        }
    }
}

impl<A: ControlModel<NR, NF>, const NR: usize, const NF: usize> SettingsBuilder<A, NR, NF> {
    pub fn new() -> Self {
        Self::default()
    }
    /// The law (default: [`Law::Paper`] with the spec's poles, [`PaperLaw::new`]).
    pub fn law(mut self, law: Law<NF>) -> Self {
        self.law = law;
        self
    }
    /// The paper's law with `f` applied to its settings in force (the spec's, when the law
    /// was another): `.paper(|p| PaperLaw { gains: GainLaw::Paper, ..p })`.
    pub fn paper(mut self, f: impl FnOnce(PaperLaw<NF>) -> PaperLaw<NF>) -> Self {
        let p = match self.law {
            Law::Paper(p) => p,
            _ => PaperLaw::new(A::POLES),
        };
        self.law = Law::Paper(f(p));
        self
    }
    /// The full law with `f` applied to its settings in force (its defaults, when the law was
    /// another): `.full(|f| FullLaw { radius: 0.8, ..f })`.
    pub fn full(mut self, f: impl FnOnce(FullLaw) -> FullLaw) -> Self {
        let l = match self.law {
            Law::Full(l) => l,
            _ => FullLaw::default(),
        };
        self.law = Law::Full(f(l));
        self
    }
    /// The observed law with `f` applied to its settings in force (its defaults, when the law
    /// was another): `.observed(|o| ObservedLaw { radius: 0.95, ..o })`.
    pub fn observed(mut self, f: impl FnOnce(ObservedLaw) -> ObservedLaw) -> Self {
        let l = match self.law {
            Law::Observed(l) => l,
            _ => ObservedLaw::default(),
        };
        self.law = Law::Observed(f(l));
        self
    }
    pub fn ts(mut self, ts: f64) -> Self {
        self.ts = ts;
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
    /// doc of [`crate::controller`], step 6). Default: [`INTEGRATOR_SHARE`] (one half) times
    /// the driver limit in force ([`Self::voltage_limit`], by default the spec's), so that the
    /// two integral terms together cannot hold the drivers in saturation; with no driver
    /// limit at all, [`UNLIMITED_INTEGRATOR_LIMIT`]. A larger bound lets the integrators hold
    /// larger loads (a heavy payload far out) at the price of wind-up after faults.
    pub fn integrator_limit(mut self, l: f64) -> Self {
        self.integrator_limit = Some(l);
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
        if let Law::Paper(p) = &self.law {
            check_poles(&p.poles)?;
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
        for (setting, value) in [
            ("max_deflection", self.max_deflection),
            ("max_joint_rate", self.max_joint_rate),
        ] {
            if !(value > 0.0) {
                return Err(SettingsError::Range { setting, value });
            }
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
        if let Law::Full(f) = &self.law {
            if !(MIN_FULL_RADIUS..=MAX_FULL_RADIUS).contains(&f.radius) {
                return Err(SettingsError::FullRadius { value: f.radius });
            }
        }
        if let Law::Observed(o) = &self.law {
            check_observed(o)?;
        }
        if !(self.catch_up.is_finite() && self.catch_up >= 0.0) {
            return Err(SettingsError::CatchUp {
                value: self.catch_up,
            });
        }
        Ok(Settings {
            ts: self.ts,
            kp: self.kp,
            ki: self.ki,
            voltage_limit: self.voltage_limit,
            singularity_threshold: self.singularity_threshold,
            singularity: self.singularity,
            max_deflection: self.max_deflection,
            max_joint_rate: self.max_joint_rate,
            omega: SVector::from(drivers.omega),
            integrator_limit,
            catch_up: self.catch_up,
            law: self.law,
        })
    }
}

/// Every pole pair finite and strictly inside the unit circle.
fn check_poles<const NF: usize>(poles: &[[f64; 2]; NF]) -> Result<(), SettingsError> {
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
    Ok(())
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
