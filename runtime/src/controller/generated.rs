//! The generated path of a tick: the model's straight-line tick
//! ([`ControlModel::control_tick_spec`], the spec's settings folded in, or
//! [`ControlModel::control_tick`], every setting read from its [`ControlInput`]) computes
//! steps 1–4 and the voltages of step 6; the controller keeps the branches and the end of the
//! tick ([`super::limits`]).

use nalgebra::{SMatrix, SVector};

use super::limits::{self, IntegralVoltage, LawOutput};
use super::{Command, Ebar, GainLaw, Law, Reference, Settings, SlowAcceleration, State};
use crate::{eq46_coefficients, ControlInput, ControlModel, ControlOutput, Measurement};

impl<const NR: usize, const NF: usize> Settings<NR, NF> {
    /// Whether Ts and the paper's law's poles are the spec's, so that the generated gains
    /// apply (checked on the values in force: the fields are public).
    pub fn spec_gains<A: ControlModel<NR, NF>>(&self) -> bool {
        matches!(self.law, Law::Paper(p) if self.ts == A::TS && p.poles == A::POLES)
    }

    /// Whether the settings are those [`ControlModel::control_tick_spec`] folds in: the
    /// spec's diagonal K_P, K_I and Ts and the drivers' Ω, with the PI law alone or the
    /// paper's law at the spec's poles in physical time with ē of eq (18) and the desired
    /// slow acceleration.
    pub fn is_spec_law<A: ControlModel<NR, NF>>(&self) -> bool {
        let law = match self.law {
            Law::Pi => true,
            Law::Paper(p) => {
                p.poles == A::POLES
                    && p.gains == GainLaw::Physical
                    && p.ebar == Ebar::Eq18(SlowAcceleration::Desired)
            }
            Law::Full(_) | Law::Observed(_) => false,
        };
        law && self.catch_up == 0.0
            && self.ts == A::TS
            && self.kp == SMatrix::from_diagonal(&SVector::from(A::KP))
            && self.ki == SMatrix::from_diagonal(&SVector::from(A::KI))
            && A::DRIVERS.is_some_and(|d| self.omega == SVector::from(d.omega))
    }
}

/// The generated tick's coefficients from validated settings (the per-tick fields are
/// filled by [`law`]). Without the paper's law the vibration coefficients are 0 (its outputs
/// are not used).
pub(super) fn input<const NR: usize, const NF: usize>(
    s: &Settings<NR, NF>,
) -> ControlInput<NR, NF> {
    let mut x = ControlInput {
        kp: s.kp,
        ki: s.ki,
        omega: s.omega,
        ts: s.ts,
        kappa: 1.0,
        ..ControlInput::default()
    };
    if let Law::Paper(p) = s.law {
        x.eq18 = if matches!(p.ebar, super::Ebar::Eq18(_)) {
            1.0
        } else {
            0.0
        };
        x.commanded = if p.ebar == super::Ebar::Eq18(super::SlowAcceleration::Commanded) {
            1.0
        } else {
            0.0
        };
        for (i, pole) in p.poles.iter().copied().enumerate() {
            (x.c1[i], x.c2[i]) = eq46_coefficients(pole, s.ts);
        }
    }
    x
}

/// What a controller's settings decide once, for every tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Flags {
    /// The generated tick implements the settings' law: the PI law alone or the paper's,
    /// without a catch-up blend (the full law is the reference tick's alone).
    pub generated: bool,
    /// The settings are the spec's ([`Settings::is_spec_law`]): `control_tick_spec` applies.
    pub spec_tick: bool,
    /// A vibration law acts (not the PI law alone).
    pub vibration: bool,
    /// The paper's law with the gains as printed (κ = 1/k).
    pub paper_gains: bool,
}

impl Flags {
    pub(super) fn of<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
        s: &Settings<NR, NF>,
    ) -> Flags {
        Flags {
            generated: matches!(s.law, Law::Pi | Law::Paper(_)) && s.catch_up == 0.0,
            spec_tick: s.is_spec_law::<A>(),
            vibration: s.law.vibration(),
            paper_gains: matches!(&s.law, Law::Paper(p) if p.gains == GainLaw::Paper),
        }
    }
}

/// The tick through the generated law: the model's generated tick computes what the law
/// asks and the integrator bound's voltages, and [`limits::finish`] ends the tick (committing
/// `state`, `integral_voltage` and `e_bar`). `None`, with nothing changed, where the reference
/// must decide (no generated tick, a failed pivot, σ̂ below the threshold or not finite, a
/// value not finite). One function, so that the generated tick's outputs stay locals.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn tick<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    s: &Settings<NR, NF>,
    f: Flags,
    x: &mut ControlInput<NR, NF>,
    state: &mut State<NR, NF>,
    integral_voltage: &mut [f64; 2],
    e_bar: &mut SVector<f64, NF>,
    m: &Measurement<NR, NF>,
    r: &Reference<NR>,
) -> Option<Command<NR>> {
    x.p_d = r.p;
    x.p_dot_d = r.p_dot;
    x.p_ddot_d = r.p_ddot;
    x.z = state.z;
    x.chi1 = state.chi1;
    if f.paper_gains {
        x.kappa = 1.0 / model.scale();
    }
    // A local, not a field: once the generated function is inlined its outputs stay in
    // registers.
    let mut out = ControlOutput::default();
    let r = if f.spec_tick {
        model.control_tick_spec(&m.theta, &m.e, &m.theta_dot, x, &mut out)
    } else {
        model.control_tick(&m.theta, &m.e, &m.theta_dot, x, &mut out)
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
    let (v_reff, chi1_next, e_bar_now) = if f.vibration {
        (o.v_reff, state.chi1 + o.chi2 * s.ts, o.e_bar)
    } else {
        (SVector::zeros(), state.chi1, SVector::zeros())
    };
    let law = LawOutput {
        v_refg: o.v_refg,
        v_reff,
        err: o.err,
        chi1_next,
        e_bar: e_bar_now,
        sigma: o.sigma,
        damped: false,
    };
    let volt = IntegralVoltage::Linear {
        vz_held: o.vz_held,
        vz_step: o.vz_step,
        vchi_held: o.vchi_held,
        vchi_step: o.vchi_step,
    };
    match limits::finish(s, f.vibration, state, integral_voltage, &law, volt) {
        Ok(c) => {
            *e_bar = law.e_bar;
            Some(c)
        }
        Err(_) => None,
    }
}
