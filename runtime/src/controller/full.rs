//! The full law's parts in the reference tick (issue 13; docs/DESIGN.md 3c): the vibration
//! command designed afresh every tick on the exact ZOH model of the fast subsystem
//! ([`crate::fast`]), and the feed-forward of the quasi-static deflection's motion `−J_e ē̇`
//! in the gross-motion command.
//!
//! Where the full law grows: the deflection state it closes the loop on is the measured `e`
//! (with `χ2 = e − ē`), taken in one place, [`deflection`]; the observed law (issue 29,
//! `observed.rs`) corrects its observer with it instead of acting on it. The parameters it
//! learns are the controller's [`Estimators`](super::learning::Estimators).

use nalgebra::{SMatrix, SVector};

use super::{ControlError, FullLaw, Settings, Vibration};
use crate::{ControlTerms, Measurement, TipModel};

/// Whether the full law advances χ1 by its model's first row (else by the rectangle rule).
const FULL_CHI1_MODEL_ROW: bool = true;

/// Time constant of the first-order low-pass on the full law's ē̇ (the finite difference of ē
/// over one tick), s. Measured on the FLEBOT II trials (README): 0 diverges with the default
/// sensor noise (the tachometers reach ē through h2 and J̇θ̇, and 1/Ts amplifies them);
/// 0.01–0.03 s give the same convergence (0.81 s) and final errors ≤ 0.42 mm; longer lags
/// the feed-forward (rms 1.2 mm at 0.1 s).
pub const FULL_EBAR_RATE_FILTER: f64 = 0.02;

/// The deflections the full law's vibration state is built from at this tick: the strain
/// gauges' (the place of an observer's estimate).
#[inline]
pub(super) fn deflection<const NR: usize, const NF: usize>(
    m: &Measurement<NR, NF>,
) -> SVector<f64, NF> {
    m.e
}

/// The full law's state between ticks: the previous tick's ē and the filtered ē̇.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct FullState<const NF: usize> {
    /// The controller's ē is the previous tick's (the feed-forward reads it).
    pub e_bar_valid: bool,
    pub e_bar_rate: SVector<f64, NF>,
}

impl<const NF: usize> FullState<NF> {
    pub(super) fn new() -> Self {
        FullState {
            e_bar_valid: false,
            e_bar_rate: SVector::zeros(),
        }
    }

    /// The filtered ē̇ of this tick from this tick's ē and the previous one's.
    // Inlined: out of line (since the observed law's ē̇ along the reference) it and
    // `deflection_motion` cost the full law's tick 517 instructions (callgrind).
    #[inline(always)]
    pub(super) fn e_bar_rate(
        &self,
        e_bar: &SVector<f64, NF>,
        previous: &SVector<f64, NF>,
        ts: f64,
    ) -> SVector<f64, NF> {
        // (ē also moves when the payload estimate does; holding ē̇ on such ticks was
        // measured and made the 0.8 kg trial slightly worse: README.)
        let raw = (e_bar - previous) / ts;
        let a = ts / (FULL_EBAR_RATE_FILTER + ts);
        self.e_bar_rate + (raw - self.e_bar_rate) * a
    }
}

/// The feed-forward of the quasi-static deflection's motion: the tip moves by `J_e ē̇` besides
/// `J_θ θ̇`, so the joints are asked for `ṗ − J_e ē̇` (`u` minus the returned term).
#[inline(always)]
pub(super) fn deflection_motion<A: TipModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    m: &Measurement<NR, NF>,
    e_bar_rate: &SVector<f64, NF>,
) -> SVector<f64, NR> {
    let (mut jt, mut je) = (SMatrix::zeros(), SMatrix::zeros());
    model.jacobians(&m.theta, &m.e, &mut jt, &mut je);
    je * e_bar_rate
}

/// The full law's vibration command: the exact ZOH model of the fast subsystem at (θ, 0) and
/// its minimum-energy gain, designed afresh every tick; `u_f = −(K1 χ1 + K2 χ2)` (joint
/// velocities), `V_reff = Ω ∘ u_f`. χ1 advances by the model's own first row,
/// `χ1⁺ = C χ1 + S χ2 + S2 b u_f`, so that the state the controller carries is the state the
/// design closes the loop on.
// Inlined: out of line (two callers since the observed law) it cost the full law's tick
// 322 instructions more than at c412558 (callgrind, examples/tick_once full_law).
#[inline(always)]
pub(super) fn vibration<const NR: usize, const NF: usize>(
    law: &FullLaw,
    s: &Settings<NR, NF>,
    t: &ControlTerms<NR, NF>,
    chi1: &SVector<f64, NF>,
    chi2: SVector<f64, NF>,
    e_bar: SVector<f64, NF>,
) -> Result<Vibration<NR, NF>, ControlError> {
    let z = crate::fast::zoh(&t.m22_0, &t.k22_0, &t.m21_0, s.ts).map_err(ControlError::Design)?;
    let g = crate::fast::design(&z, law.radius, &s.omega).map_err(ControlError::Design)?;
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
    })
}
