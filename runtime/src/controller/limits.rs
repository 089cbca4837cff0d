//! The end of every tick, whichever path computed the law (the generated tick or the
//! reference): the driver limit, conditional integration and the integrator bound (the
//! module doc of [`crate::controller`], steps 5 and 6), then the commit of the state. One
//! path for both ticks; they differ only in how the bound learns the voltage an integrator
//! state stands for ([`IntegralVoltage`]).

use nalgebra::{SMatrix, SVector};

use super::jinverse::JInverse;
use super::signals::nan_unless_finite;
use super::{Command, ControlError, Settings, State};

/// What a tick's law asks, before the driver limit and the integrators.
pub(super) struct LawOutput<const NR: usize, const NF: usize> {
    /// The gross-motion command, eq (13).
    pub v_refg: SVector<f64, NR>,
    /// The vibration command (zeros without a vibration law).
    pub v_reff: SVector<f64, NR>,
    /// `p_r − p`, the rate of z.
    pub err: SVector<f64, NR>,
    /// χ1 after this tick when the integrators run (χ1 itself without a vibration law).
    pub chi1_next: SVector<f64, NF>,
    /// ē of this tick (zeros without a vibration law).
    pub e_bar: SVector<f64, NF>,
    pub sigma: f64,
    /// The damped least-squares step was taken.
    pub damped: bool,
}

/// How the integrator bound knows the voltage an integrator state stands for on its own at
/// this tick's configuration: `V_z = Ω ∘ J_θ⁻¹ K_I z`, `V_χ = Ω ∘ (G χ1)` with `G` the
/// vibration law's χ1 gain.
pub(super) enum IntegralVoltage<'a, const NR: usize, const NF: usize> {
    /// The generated tick's, by linearity: the held state's and one step's
    /// (`Ω ∘ J⁻¹K_I z`, `Ω ∘ J⁻¹K_I err Ts`, `Ω ∘ M21⁺K1 χ1`, `Ω ∘ M21⁺K1 χ2 Ts`). The bound
    /// scales a state back by the ratio of the limit to its voltage. A value that is not
    /// finite hands the tick to the reference ([`Refused::Fallback`]).
    Linear {
        vz_held: SVector<f64, NR>,
        vz_step: SVector<f64, NR>,
        vchi_held: SVector<f64, NR>,
        vchi_step: SVector<f64, NR>,
    },
    /// The reference tick's: a state mapped through this tick's J_θ⁻¹ (or its damped
    /// stand-in) and the χ1 gain (M21⁺K1 for the paper's law, −K1 for the full law), on its
    /// direction `x / |x|_∞` so that no intermediate overflows ([`bound_state`]). A candidate
    /// that is not finite is not taken: the held state is bounded instead.
    Mapped {
        j: &'a JInverse<NR>,
        chi_gain: SMatrix<f64, NR, NF>,
    },
}

/// Why the end of a tick committed nothing.
pub(super) enum Refused {
    /// The generated tick cannot decide: the reference runs the tick.
    Fallback,
    Error(ControlError),
}

/// The driver limit, conditional integration and the integrator bound (of χ1 only with a
/// vibration law, `vibration`), then the commit of `state` and `integral_voltage` (nothing
/// changes on an error). The caller commits ē.
#[inline(always)]
pub(super) fn finish<const NR: usize, const NF: usize>(
    s: &Settings<NR, NF>,
    vibration: bool,
    state: &mut State<NR, NF>,
    integral_voltage: &mut [f64; 2],
    law: &LawOutput<NR, NF>,
    volt: IntegralVoltage<'_, NR, NF>,
) -> Result<Command<NR>, Refused> {
    let mut v_ref = law.v_refg + law.v_reff;
    let mut saturated = false;
    for v in v_ref.as_mut_slice() {
        if libm::fabs(*v) > s.voltage_limit {
            *v = libm::copysign(s.voltage_limit, *v);
            saturated = true;
        }
    }
    // Conditional integration: while any channel is clamped both integrators hold.
    let (z, chi1) = if saturated {
        (state.z, state.chi1)
    } else {
        (state.z + law.err * s.ts, law.chi1_next)
    };
    let lim = s.integrator_limit;
    match volt {
        IntegralVoltage::Linear {
            vz_held,
            vz_step,
            vchi_held,
            vchi_step,
        } => {
            // The voltage a candidate state stands for is the held state's plus one step's.
            let (vz, vchi) = if saturated {
                (vz_held, vchi_held)
            } else {
                (vz_held + vz_step, vchi_held + vchi_step)
            };
            let f = |v: &[f64]| nan_unless_finite(v);
            let sum = ((f(v_ref.as_slice()) + f(law.v_refg.as_slice()))
                + (f(law.v_reff.as_slice()) + f(z.as_slice())))
                + ((f(vz.as_slice()) + f(vchi.as_slice()))
                    + (f(law.chi1_next.as_slice()) + f(chi1.as_slice())));
            if sum != 0.0 {
                return Err(Refused::Fallback);
            }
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
            let (fchi, volt_chi) = if vibration { bound(&vchi) } else { (1.0, 0.0) };
            // x · 1 is x exactly.
            state.z = z * fz;
            state.chi1 = chi1 * fchi;
            *integral_voltage = [volt_z, volt_chi];
        }
        IntegralVoltage::Mapped { j, chi_gain } => {
            if !v_ref
                .iter()
                .chain(law.v_refg.iter())
                .chain(law.v_reff.iter())
                .all(|x| x.is_finite())
                || !law.chi1_next.iter().all(|x| x.is_finite())
            {
                return Err(Refused::Error(ControlError::NonFiniteCommand));
            }
            // The bound applies to the held state too: a state beyond it (wound up, set from
            // outside, or from another configuration) is brought back onto it.
            let z_map =
                |d: &SVector<f64, NR>| j.solve(&(s.ki * d)).map(|q| s.omega.component_mul(&q));
            let bounded_z =
                bound_state(&z, lim, z_map).or_else(|| bound_state(&state.z, lim, z_map));
            let bounded_chi1 = if vibration {
                let chi_map = |d: &SVector<f64, NF>| Some(s.omega.component_mul(&(chi_gain * d)));
                bound_state(&chi1, lim, chi_map).or_else(|| bound_state(&state.chi1, lim, chi_map))
            } else {
                Some((chi1, 0.0))
            };
            if let Some((z, v)) = bounded_z {
                state.z = z;
                integral_voltage[0] = v;
            }
            if let Some((chi1, v)) = bounded_chi1 {
                state.chi1 = chi1;
                integral_voltage[1] = v;
            }
        }
    }
    Ok(Command {
        v_ref,
        v_refg: law.v_refg,
        v_reff: law.v_reff,
        saturated,
        damped: law.damped,
        sigma: law.sigma,
    })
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
