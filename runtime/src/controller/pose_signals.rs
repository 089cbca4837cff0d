//! The pose law's signals (issue 26; docs/DESIGN.md 3e): the reference it tracks (a position
//! path and an orientation path on SO(3)), the command it gives, its state between ticks,
//! why a tick fails, and its settings.

use nalgebra::{Matrix3, SVector, Vector3};

use super::{Ebar, SettingsError, SingularityPolicy};
use super::{DEFAULT_FULL_RADIUS, DEFAULT_SINGULARITY_THRESHOLD, INTEGRATOR_SHARE};
use super::{MAX_FULL_RADIUS, MIN_FULL_RADIUS, UNLIMITED_INTEGRATOR_LIMIT};
use crate::fast::FastError;
use crate::{PoseModel, Singular};

/// The reference of one pose tick: the tip frame's desired origin and its derivatives, its
/// desired rotation, angular velocity and angular acceleration (both in the base frame:
/// `Ṙ_d = [ω_d]× R_d`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseReference {
    pub p: Vector3<f64>,
    pub p_dot: Vector3<f64>,
    pub p_ddot: Vector3<f64>,
    pub r: Matrix3<f64>,
    pub omega: Vector3<f64>,
    pub alpha: Vector3<f64>,
}

impl PoseReference {
    /// At rest at the pose `(p, r)`.
    pub fn at_rest(p: Vector3<f64>, r: Matrix3<f64>) -> Self {
        PoseReference {
            p,
            p_dot: Vector3::zeros(),
            p_ddot: Vector3::zeros(),
            r,
            omega: Vector3::zeros(),
            alpha: Vector3::zeros(),
        }
    }
}

/// The command of one pose tick, V, and the task error it acted on.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseCommand<const NR: usize> {
    /// V_ref = V_refg + V_reff, after the driver limit.
    pub v_ref: SVector<f64, NR>,
    /// The gross-motion part (the rigid-body PI on SO(3)).
    pub v_refg: SVector<f64, NR>,
    /// The vibration part (the full law's, on the true input channel).
    pub v_reff: SVector<f64, NR>,
    /// Whether any channel was clamped (the integrators held).
    pub saturated: bool,
    /// Whether the pose Jacobian was near singular and the damped step was taken.
    pub damped: bool,
    /// σ̂ = 1/‖(J W⁻¹ Jᵀ)⁻¹‖_F^½ this tick (0 where singular).
    pub sigma: f64,
    /// The task error this tick: `p_r − p` (m), then `log(R_r Rᵀ)` (rad).
    pub error: SVector<f64, 6>,
}

/// The pose law's state between ticks.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseState<const NF: usize> {
    /// `∫ [p_r − p; log(R_r Rᵀ)] dt` (m·s, rad·s).
    pub z: SVector<f64, 6>,
    /// χ1 of the full law (its ZOH model's prediction of `∫(e − ē) dt`), m·s.
    pub chi1: SVector<f64, NF>,
}

impl<const NF: usize> Default for PoseState<NF> {
    fn default() -> Self {
        PoseState {
            z: SVector::zeros(),
            chi1: SVector::zeros(),
        }
    }
}

/// Which signal a pose tick's input error is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PoseSignal {
    Theta,
    E,
    ThetaDot,
    P,
    PDot,
    PDdot,
    R,
    Omega,
    Alpha,
}

impl PoseSignal {
    pub fn name(self) -> &'static str {
        match self {
            PoseSignal::Theta => "measurement.theta",
            PoseSignal::E => "measurement.e",
            PoseSignal::ThetaDot => "measurement.theta_dot",
            PoseSignal::P => "reference.p",
            PoseSignal::PDot => "reference.p_dot",
            PoseSignal::PDdot => "reference.p_ddot",
            PoseSignal::R => "reference.r",
            PoseSignal::Omega => "reference.omega",
            PoseSignal::Alpha => "reference.alpha",
        }
    }
}

/// Why a pose tick failed. The controller's state is untouched when a tick fails.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PoseError {
    /// A NaN or an infinity in an input.
    NonFinite { signal: PoseSignal, index: usize },
    /// A measurement beyond its admissible range.
    OutOfRange {
        signal: PoseSignal,
        index: usize,
        value: f64,
        limit: f64,
    },
    /// The reference's `r` is not a rotation: `max(|RᵀR − I|, |det R − 1|) = defect`.
    NotARotation { defect: f64, tolerance: f64 },
    /// The pose Jacobian is near singular: σ̂ below the threshold.
    NearSingular { sigma: f64, threshold: f64 },
    /// K22(θ, 0) is not positive definite here.
    Model(Singular),
    /// The model's terms came out not finite (extreme but finite inputs).
    NonFiniteModel,
    /// The full law's design has no gain here ([`crate::fast`]).
    Design(FastError),
    /// The command came out not finite.
    NonFiniteCommand,
}

impl core::error::Error for PoseError {}

impl core::fmt::Display for PoseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            PoseError::NonFinite { signal, index } => {
                write!(f, "{}[{index}] is not finite", signal.name())
            }
            PoseError::OutOfRange {
                signal,
                index,
                value,
                limit,
            } => write!(
                f,
                "{}[{index}] = {value} is beyond its range ±{limit}",
                signal.name()
            ),
            PoseError::NotARotation { defect, tolerance } => write!(
                f,
                "reference.r is not a rotation: max(|RᵀR − I|, |det R − 1|) = {defect:.3e} > {tolerance:.3e}"
            ),
            PoseError::NearSingular { sigma, threshold } => write!(
                f,
                "the pose Jacobian is near singular: σ̂ = {sigma:.3e} < threshold {threshold:.3e}"
            ),
            PoseError::Model(s) => write!(f, "{s}"),
            PoseError::NonFiniteModel => write!(f, "the model's pose terms are not finite"),
            PoseError::Design(e) => write!(f, "full law: {e}"),
            PoseError::NonFiniteCommand => write!(f, "the command is not finite"),
        }
    }
}

/// The posture objective of a redundant arm (more than six joints; DESIGN 3e): the spare
/// joints' command `(I − J⁺J) k_0 W⁻¹ (θ_0 − θ)`, in the null space of the pose Jacobian, so
/// that it moves no task coordinate (to first order).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Posture<const NR: usize> {
    /// θ_0, rad.
    pub theta: SVector<f64, NR>,
    /// k_0 >= 0, 1/s.
    pub gain: f64,
}

/// The pose law's settings (validated by [`PoseSettings::validate`], which the controller's
/// constructor calls). [`PoseSettings::spec`] gives the spec's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseSettings<const NR: usize> {
    /// Sampling period, s.
    pub ts: f64,
    /// Diagonal of K_P: x, y, z, then the rotation vector's three, 1/s.
    pub kp: SVector<f64, 6>,
    /// Diagonal of K_I, 1/s².
    pub ki: SVector<f64, 6>,
    /// The drivers' back-emf coefficients Ω (V·s/rad).
    pub omega: SVector<f64, NR>,
    /// Joint weights W of the pseudo-inverse `W⁻¹Jᵀ(J W⁻¹ Jᵀ)⁻¹` (any positive values for a
    /// square J: the inverse does not depend on them).
    pub weights: SVector<f64, NR>,
    /// The full law's pole radius ρ².
    pub radius: f64,
    /// Which quasi-static deflection the vibration law regulates around.
    pub ebar: Ebar,
    /// Catch-up blend time, s (0: none).
    pub catch_up: f64,
    /// Driver voltage limit per joint, V (infinite: none).
    pub voltage_limit: f64,
    /// Bound of the integrators' voltages, V.
    pub integrator_limit: f64,
    /// Threshold on σ̂.
    pub singularity_threshold: f64,
    pub singularity: SingularityPolicy,
    /// Largest admissible |e_i|, m, and |θ̇_i|, rad/s.
    pub max_deflection: f64,
    pub max_joint_rate: f64,
    /// Largest admissible defect of the reference's rotation.
    pub rotation_tolerance: f64,
    /// The posture objective (None: the weighted minimum-velocity solution). Only for more
    /// than six joints: [`PoseSettings::validate`] refuses it on six.
    pub posture: Option<Posture<NR>>,
}

impl<const NR: usize> PoseSettings<NR> {
    /// The spec's settings: its Ts, gains, drivers and voltage limit, the full law at
    /// [`DEFAULT_FULL_RADIUS`] with ē of eq (18) along the desired motion, no catch-up blend,
    /// unit joint weights, the integrator bound at [`INTEGRATOR_SHARE`] of the driver limit, no
    /// posture (the spec's `[controller] posture` is not a generated constant: a caller that
    /// loads the spec sets [`PoseSettings::posture`] from it, as `flebot_sim` does).
    pub fn spec<A: PoseModel<NR, NF>, const NF: usize>() -> Result<Self, SettingsError> {
        let drivers = A::DRIVERS.ok_or(SettingsError::NoDrivers)?;
        let voltage_limit = A::VOLTAGE_LIMIT.unwrap_or(f64::INFINITY);
        let s = PoseSettings {
            ts: A::TS,
            kp: SVector::from(A::KP),
            ki: SVector::from(A::KI),
            omega: SVector::from(drivers.omega),
            weights: SVector::repeat(1.0),
            radius: DEFAULT_FULL_RADIUS,
            ebar: Ebar::default(),
            catch_up: 0.0,
            voltage_limit,
            integrator_limit: if voltage_limit.is_finite() {
                INTEGRATOR_SHARE * voltage_limit
            } else {
                UNLIMITED_INTEGRATOR_LIMIT
            },
            singularity_threshold: A::SINGULARITY_THRESHOLD
                .unwrap_or(DEFAULT_SINGULARITY_THRESHOLD),
            singularity: SingularityPolicy::Error,
            max_deflection: 0.1,
            max_joint_rate: 20.0,
            rotation_tolerance: 1e-6,
            posture: None,
        };
        s.validate()?;
        Ok(s)
    }

    /// Every setting in its range, naming the first that is not.
    pub fn validate(&self) -> Result<(), SettingsError> {
        if !(self.ts.is_finite() && self.ts > 0.0) {
            return Err(SettingsError::SamplingTime { value: self.ts });
        }
        for (joint, &value) in self.omega.iter().enumerate() {
            if !(value.is_finite() && value > 0.0) {
                return Err(SettingsError::DriverGain { joint, value });
            }
        }
        let positive = |v: &[f64]| v.iter().all(|x| x.is_finite() && *x > 0.0);
        if !positive(self.kp.as_slice()) {
            return Err(SettingsError::GainNotPositiveDefinite { gain: "K_P" });
        }
        if !positive(self.ki.as_slice()) {
            return Err(SettingsError::GainNotPositiveDefinite { gain: "K_I" });
        }
        if !positive(self.weights.as_slice()) {
            return Err(SettingsError::Range {
                setting: "weights",
                value: self.weights.min(),
            });
        }
        if !(MIN_FULL_RADIUS..=MAX_FULL_RADIUS).contains(&self.radius) {
            return Err(SettingsError::FullRadius { value: self.radius });
        }
        if !(self.catch_up.is_finite() && self.catch_up >= 0.0) {
            return Err(SettingsError::CatchUp {
                value: self.catch_up,
            });
        }
        if !(self.voltage_limit > 0.0) {
            return Err(SettingsError::VoltageLimit {
                value: self.voltage_limit,
            });
        }
        if !(self.integrator_limit.is_finite() && self.integrator_limit > 0.0) {
            return Err(SettingsError::IntegratorLimit {
                value: self.integrator_limit,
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
            ("rotation_tolerance", self.rotation_tolerance),
        ] {
            if !(value > 0.0) {
                return Err(SettingsError::Range { setting, value });
            }
        }
        if let Some(p) = &self.posture {
            if NR <= 6 {
                return Err(SettingsError::PostureWithoutSpareJoint { joints: NR });
            }
            if let Some(joint) = p.theta.iter().position(|x| !x.is_finite()) {
                return Err(SettingsError::Posture {
                    joint,
                    value: p.theta[joint],
                });
            }
            if !(p.gain.is_finite() && p.gain >= 0.0) {
                return Err(SettingsError::PostureGain { value: p.gain });
            }
        }
        Ok(())
    }
}

/// Every input finite, the measurements within their ranges and the reference's rotation a
/// rotation.
pub(super) fn check_inputs<const NR: usize, const NF: usize>(
    m: &crate::Measurement<NR, NF>,
    r: &PoseReference,
    s: &PoseSettings<NR>,
) -> Result<(), PoseError> {
    fn finite(v: &[f64], signal: PoseSignal) -> Result<(), PoseError> {
        match v.iter().position(|x| !x.is_finite()) {
            Some(index) => Err(PoseError::NonFinite { signal, index }),
            None => Ok(()),
        }
    }
    fn range(v: &[f64], signal: PoseSignal, limit: f64) -> Result<(), PoseError> {
        match v.iter().position(|x| !(libm::fabs(*x) <= limit)) {
            Some(index) => Err(PoseError::OutOfRange {
                signal,
                index,
                value: v[index],
                limit,
            }),
            None => Ok(()),
        }
    }
    finite(m.theta.as_slice(), PoseSignal::Theta)?;
    finite(m.e.as_slice(), PoseSignal::E)?;
    finite(m.theta_dot.as_slice(), PoseSignal::ThetaDot)?;
    finite(r.p.as_slice(), PoseSignal::P)?;
    finite(r.p_dot.as_slice(), PoseSignal::PDot)?;
    finite(r.p_ddot.as_slice(), PoseSignal::PDdot)?;
    finite(r.r.as_slice(), PoseSignal::R)?;
    finite(r.omega.as_slice(), PoseSignal::Omega)?;
    finite(r.alpha.as_slice(), PoseSignal::Alpha)?;
    range(m.e.as_slice(), PoseSignal::E, s.max_deflection)?;
    range(
        m.theta_dot.as_slice(),
        PoseSignal::ThetaDot,
        s.max_joint_rate,
    )?;
    let defect = crate::so3::rotation_defect(&r.r);
    if !(defect <= s.rotation_tolerance) {
        return Err(PoseError::NotARotation {
            defect,
            tolerance: s.rotation_tolerance,
        });
    }
    Ok(())
}
