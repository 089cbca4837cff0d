//! The controller's signals besides the measurement ([`crate::Measurement`]): the reference
//! it tracks, the command it gives, its state between ticks, and why a tick fails; and the
//! check of a tick's inputs.

use nalgebra::SVector;

use crate::{Measurement, Singular};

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
    /// The observed law's observer refused the tick ([`crate::observer`]).
    Observer(crate::observer::ObserverError),
}

impl core::error::Error for ControlError {}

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
            ControlError::Observer(e) => write!(f, "observed law: {e}"),
        }
    }
}

/// `Σ x·0`: 0 when every entry is finite, NaN otherwise (`∞·0` and `NaN·0` are NaN); a
/// few multiply-adds, no branch. Callers add the sums of several vectors pairwise so that
/// the additions do not form one long dependency chain.
#[inline(always)]
pub(super) fn nan_unless_finite(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |acc, x| acc + x * 0.0)
}

/// Every input finite, and the measurements within their ranges (`max_deflection` for e,
/// `max_joint_rate` for θ̇).
#[inline(always)]
pub(super) fn check_inputs<const NR: usize, const NF: usize>(
    m: &Measurement<NR, NF>,
    r: &Reference<NR>,
    max_deflection: f64,
    max_joint_rate: f64,
) -> Result<(), ControlError> {
    // Fast path: one branch-free pass; the checks below name the culprit.
    let f = |v: &[f64]| nan_unless_finite(v);
    let sum = (f(m.theta.as_slice()) + f(m.e.as_slice()))
        + (f(m.theta_dot.as_slice()) + f(r.p.as_slice()))
        + (f(r.p_dot.as_slice()) + f(r.p_ddot.as_slice()));
    let ok = sum == 0.0;
    let mut in_range = true;
    for x in m.e.as_slice() {
        in_range &= libm::fabs(*x) <= max_deflection;
    }
    for x in m.theta_dot.as_slice() {
        in_range &= libm::fabs(*x) <= max_joint_rate;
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
    check_range(&m.e, Signal::E, max_deflection)?;
    check_range(&m.theta_dot, Signal::ThetaDot, max_joint_rate)?;
    Ok(())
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
