//! The observed law's parts in the reference tick (issue 29; docs/DESIGN.md 3d): the full
//! law acting on a Kalman filter's estimate of its fast state ([`crate::observer`]) instead of
//! the raw strain gauges, with the LQ gain of [`crate::fast::design_lq`].
//!
//! Per tick: the observer is corrected by this tick's `χ2 = e − ē`; the law acts on the
//! estimate, `u_f = −(K1 χ̂1 + K2 χ̂2)`; once the driver limit has cut the command, the
//! observer predicts the next tick with the fast input the drivers actually get (the cut
//! counted against `u_f`) and `ē̇` as known forcing; its `χ̂1` is the controller's `χ1` (an
//! estimate, not an integral: it does not hold while the drivers saturate), brought onto the
//! integrator bound with the rest of the state.

use nalgebra::{Cholesky, Const, SMatrix, SVector};

use super::jinverse::JInverse;
use super::{ControlError, Ebar, Settings, SettingsError, Vibration};
use super::{Measurement, Reference};
use super::{MAX_FULL_RADIUS, MIN_FULL_RADIUS};
use crate::fast::Zoh;
use crate::observer::FastObserver;
use crate::{ControlModel, ControlTerms, Singular};

/// The observed law's default LQ state weights (issue 29; [`crate::fast::LqWeights`]):
/// `Q = 3e3 · blockdiag(K22, M22)` against `R = diag(Ω)²`, the fast subsystem's energy
/// weighted against the voltage (README "The full law with its senses": measured against the
/// minimum-energy gain; 1e4 lost the 1.5 s band at 0.7–0.8 kg).
pub const DEFAULT_OBSERVED_LQ: crate::fast::LqWeights = crate::fast::LqWeights {
    chi1: 3e3,
    chi2: 3e3,
};
/// The observed law's default radius bound ρ² of its LQ design (every pole inside ρ; the
/// weights, not the bound, place them).
pub const DEFAULT_OBSERVED_RADIUS: f64 = 0.99;
/// The strain gauges' noise the observed law's observer assumes by default, m.
pub const DEFAULT_GAUGE_SIGMA: f64 = 2e-5;
/// The horizon of the observed law's ē̇ along the reference ([`SlowMotion::Reference`]), in
/// ticks: `ē̇ = (ē(t + h) − ē(t)) / h`, `h = 2 Ts`. Measured on the FLEBOT II trials with the
/// default noise, seeds 1–5, with a temporary knob (docs/DESIGN.md 3d): the largest trial-2
/// peak of `|e − ē|` 0.105 mm at 1 tick (the mean over the tick the command is held), 0.100 at
/// 1.5, 0.099 at 2, 0.113 at 2.5, 0.128 at 3; the residual vibration the same at every horizon.
pub const REFERENCE_RATE_HORIZON: f64 = 2.0;

/// Which joint motion the observed law takes for the slow motion of eq (18), whose ē it
/// regulates around and whose ē̇ it feeds forward (issue 29; docs/DESIGN.md 3d).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SlowMotion {
    /// The measured one, as the full law: ē of eq (18) at the tachometers' θ̇, ē̇ the
    /// tick-to-tick change of ē through the low-pass [`FULL_EBAR_RATE_FILTER`](super::FULL_EBAR_RATE_FILTER), the observer
    /// forced by ē̇ on its χ2 row (the observed law until 2026-12-24).
    Measured,
    /// The reference's (the default): ē of eq (18) at the joint velocity the reference asks
    /// for, `θ̇_r = J_θ⁻¹(ṗ_r − J_e ē̇)` (the previous tick's ē̇), and ē̇ from the model along
    /// the reference's own joint motion, `(ē(t + h) − ē(t)) / h` with ē(t + h) of eq (18) at
    /// `θ + h θ̇_r + h²/2 θ̈̄`, `θ̇_r + h θ̈̄` and the reference's acceleration `h` ahead (its
    /// jerk the change of the reference's acceleration over the last tick), `h` =
    /// [`REFERENCE_RATE_HORIZON`] ticks: no tachometer reading and no difference of a
    /// measured signal reaches ē or ē̇. The observer's known forcing is then the part of ē̇
    /// the feed-forward `−J_e ē̇` does not carry: `(I − M22⁻¹ M21 J_θ⁻¹ J_e) ē̇` (the deflection
    /// rows, with the joints moved by the feed-forward: 0 for a massless link whose payload
    /// is at the tip).
    Reference,
}

/// The observed law (issue 29; docs/DESIGN.md 3d): the full law acting on a Kalman filter's
/// estimate of its fast state ([`crate::observer`]) instead of the raw strain gauges, with an
/// LQ gain ([`crate::fast::design_lq`]). The stiffness scale it may learn beside the payload is
/// an estimator of the controller ([`Controller::set_stiffness_estimator`](super::Controller::set_stiffness_estimator)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObservedLaw {
    /// ρ² in [`MIN_FULL_RADIUS`], [`MAX_FULL_RADIUS`]: with LQ weights, the bound every pole
    /// lies inside (ρ); with both weights 0, the minimum-energy design's radius, as
    /// [`FullLaw::radius`]. Default [`DEFAULT_OBSERVED_RADIUS`].
    pub radius: f64,
    /// The LQ state weights (finite, ≥ 0; both 0: the minimum-energy gain). Default
    /// [`DEFAULT_OBSERVED_LQ`].
    pub lq: crate::fast::LqWeights,
    /// The observer's covariances (default: [`ObserverSettings::new`] at
    /// [`DEFAULT_GAUGE_SIGMA`]).
    pub observer: crate::observer::ObserverSettings,
    pub ebar: Ebar,
    /// The slow motion of ē and ē̇ (default [`SlowMotion::Reference`]).
    pub slow_motion: SlowMotion,
}

impl Default for ObservedLaw {
    fn default() -> Self {
        ObservedLaw {
            radius: DEFAULT_OBSERVED_RADIUS,
            lq: DEFAULT_OBSERVED_LQ,
            observer: crate::observer::ObserverSettings::new(DEFAULT_GAUGE_SIGMA),
            ebar: Ebar::default(),
            slow_motion: SlowMotion::Reference,
        }
    }
}

/// The observed law's radius, LQ weights and observer settings in their ranges.
pub(super) fn check_observed(o: &ObservedLaw) -> Result<(), SettingsError> {
    if !(MIN_FULL_RADIUS..=MAX_FULL_RADIUS).contains(&o.radius) {
        return Err(SettingsError::FullRadius { value: o.radius });
    }
    if !o.lq.is_valid() {
        return Err(SettingsError::LqWeights {
            chi1: o.lq.chi1,
            chi2: o.lq.chi2,
        });
    }
    match crate::observer::FastObserver::<1>::new(o.observer) {
        Err(crate::observer::ObserverError::Setting { setting, value }) => {
            Err(SettingsError::Observer { setting, value })
        }
        _ => Ok(()),
    }
}

/// The observer's part of one observed-law tick: the observer corrected by this tick's
/// measurement, the tick's ZOH model and the fast input commanded.
pub(super) struct Observed<const NR: usize, const NF: usize> {
    observer: FastObserver<NF>,
    zoh: Zoh<NR, NF>,
    u: SVector<f64, NR>,
}

/// The observer the observed law starts with (`None` for another law, or settings the
/// builder did not check: the first tick then reports the observer's error).
pub(super) fn observer_of<const NR: usize, const NF: usize>(
    s: &Settings<NR, NF>,
) -> Option<FastObserver<NF>> {
    match s.law {
        super::Law::Observed(o) => FastObserver::new(o.observer).ok(),
        _ => None,
    }
}

/// The observed law's vibration command from this tick's `χ2 = e − ē`: the LQ gain on the
/// exact ZOH model at (θ, 0), the observer corrected by `χ2`, the command on its estimate.
/// `chi1_next` is the estimate's χ̂1 until [`predict`] replaces it.
pub(super) fn vibration<const NR: usize, const NF: usize>(
    law: &ObservedLaw,
    s: &Settings<NR, NF>,
    t: &ControlTerms<NR, NF>,
    observer: Option<&FastObserver<NF>>,
    chi2: SVector<f64, NF>,
    e_bar: SVector<f64, NF>,
) -> Result<(Vibration<NR, NF>, Observed<NR, NF>), ControlError> {
    let z = crate::fast::zoh(&t.m22_0, &t.k22_0, &t.m21_0, s.ts).map_err(ControlError::Design)?;
    let g = crate::fast::design_lq(&z, law.radius, &s.omega, &law.lq, &t.k22_0, &t.m22_0)
        .map_err(ControlError::Design)?;
    let mut observer = match observer {
        Some(o) => *o,
        None => FastObserver::new(law.observer).map_err(ControlError::Observer)?,
    };
    observer.correct(&chi2).map_err(ControlError::Observer)?;
    let x = observer.estimate();
    let u = -(g.k1 * x.chi1 + g.k2 * x.chi2);
    Ok((
        Vibration {
            v_reff: s.omega.component_mul(&u),
            chi1_next: x.chi1,
            e_bar,
            chi_gain: -g.k1,
        },
        Observed {
            observer,
            zoh: z,
            u,
        },
    ))
}

/// The observer predicted to the next tick with the fast input the drivers get: the command
/// `v_refg + v_reff` cut at the driver limit as [`super::limits::finish`] cuts it, the cut
/// counted against `u_f`. A command that is not finite is refused as the finish refuses it.
pub(super) fn predict<const NR: usize, const NF: usize>(
    o: &Observed<NR, NF>,
    s: &Settings<NR, NF>,
    v_refg: &SVector<f64, NR>,
    v_reff: &SVector<f64, NR>,
    e_bar_rate: &SVector<f64, NF>,
) -> Result<FastObserver<NF>, ControlError> {
    let wanted = v_refg + v_reff;
    if !wanted.iter().all(|x| x.is_finite()) {
        return Err(ControlError::NonFiniteCommand);
    }
    let v_ref = wanted.map(|v| {
        if libm::fabs(v) > s.voltage_limit {
            libm::copysign(s.voltage_limit, v)
        } else {
            v
        }
    });
    let cut = (v_ref - wanted).component_div(&s.omega);
    let mut next = o.observer;
    next.predict(&o.zoh, &(o.u + cut), e_bar_rate)
        .map_err(ControlError::Observer)?;
    Ok(next)
}

/// The observer's known forcing under [`SlowMotion::Reference`]: the part of ē̇ the
/// feed-forward does not carry, `ē̇ − M22⁻¹ M21 J_θ⁻¹ (J_e ē̇)` at (θ, 0) (`je_rate`: `J_e ē̇`,
/// the feed-forward's tip velocity). The deflection rows with the joints moved by `−J_e ē̇`
/// give `M22 χ̈1 + K22 χ1 = −M21 u − (M22 − M21 J_θ⁻¹ J_e) ē̇`, of which the observer's
/// `−[S2; S] f` is the ZOH with `f` the returned vector.
pub(super) fn forcing<const NR: usize, const NF: usize>(
    t: &ControlTerms<NR, NF>,
    j: &JInverse<NR>,
    je_rate: &SVector<f64, NR>,
    e_bar_rate: &SVector<f64, NF>,
) -> Result<SVector<f64, NF>, ControlError> {
    let qd = j.solve(je_rate).ok_or(j.near_singular())?;
    let Some(m22) = Cholesky::<f64, Const<NF>>::new(t.m22_0) else {
        return Err(ControlError::Model(Singular {
            matrix: "M22(theta, 0)",
            pivot: 0,
        }));
    };
    let mut carried: SVector<f64, NF> = t.m21_0 * qd;
    m22.solve_mut(&mut carried);
    Ok(e_bar_rate - carried)
}

/// ē and ē̇ of one observed-law tick along the reference ([`SlowMotion::Reference`]), and
/// `J_e(θ, e)` (the feed-forward reads it).
pub(super) struct AlongReference<const NR: usize, const NF: usize> {
    pub e_bar: SVector<f64, NF>,
    pub rate: SVector<f64, NF>,
    pub je: SMatrix<f64, NR, NF>,
}

/// ē and ē̇ of the observed law along the reference ([`SlowMotion::Reference`]): the
/// reference's joint velocity `θ̇_r = J_θ⁻¹(ṗ_r − J_e ē̇)` (`previous.0`: the previous tick's
/// ē̇), its acceleration [`REFERENCE_RATE_HORIZON`] ticks ahead by the change of `p̈_r` since
/// the last tick (`previous.1`), and eq (18) at both points (`ebar.rs`, in `scratch`).
#[allow(clippy::too_many_arguments)]
pub(super) fn along_reference<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    scratch: &mut ControlTerms<NR, NF>,
    s: &Settings<NR, NF>,
    scale: f64,
    ebar: Ebar,
    m: &Measurement<NR, NF>,
    r: &Reference<NR>,
    err: &SVector<f64, NR>,
    j: &JInverse<NR>,
    previous: (&SVector<f64, NF>, &SVector<f64, NR>),
) -> Result<AlongReference<NR, NF>, ControlError> {
    let (rate, p_ddot) = previous;
    let (mut jt, mut je) = (SMatrix::zeros(), SMatrix::zeros());
    model.jacobians(&m.theta, &m.e, &mut jt, &mut je);
    let qd_r = j.solve(&(r.p_dot - je * rate)).ok_or(j.near_singular())?;
    let h = REFERENCE_RATE_HORIZON * s.ts;
    let jerk = (r.p_ddot - p_ddot) / s.ts;
    let ahead = r.p_ddot + jerk * h;
    let (e_bar, rate) = super::ebar::along_reference(
        model, scratch, ebar, s, scale, m, r, err, &qd_r, rate, &ahead, h,
    )?;
    Ok(AlongReference { e_bar, rate, je })
}
