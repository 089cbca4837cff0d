//! The observed full law's senses (issue 29): what `--law observed` adds to the full law, from
//! the experiment: the observed law ([`Law::Observed`](flebot_runtime::controller::Law::Observed): its LQ weights and radius from the
//! options, the observer's covariances from the experiment's `[noise]` levels) and the online
//! estimate of the payload and of the stiffness scale beside it.

use flebot_runtime::controller::{Controller, ObservedLaw, DEFAULT_GAUGE_SIGMA};
use flebot_runtime::fast::LqWeights;
use flebot_runtime::observer::ObserverSettings;
use flebot_runtime::stiffness::{StiffnessEstimator, StiffnessSettings};
use flebot_runtime::ControlModel;
use nalgebra::{Const, DimMin};

use crate::{Options, Setup};

/// The observer's settings for `setup`: `σ_e` the experiment's strain-gauge level (whether or
/// not the run itself has noise: the filter is designed for the sensors the experiment
/// states; [`DEFAULT_GAUGE_SIGMA`] when it states none or zero), the other settings
/// [`ObserverSettings::new`]'s.
pub fn observer_settings(setup: &Setup) -> ObserverSettings {
    let sigma_e = setup
        .noise()
        .map(|n| n.e)
        .filter(|e| *e > 0.0)
        .unwrap_or(DEFAULT_GAUGE_SIGMA);
    ObserverSettings::new(sigma_e)
}

/// The observed law of `opts` on the arm `A`: with LQ weights, their design inside
/// `--lq-radius`; with both weights 0, the minimum-energy design at `--full-radius`; either
/// given at the arm's Ts (the same continuous-time decay at the run's).
pub fn observed_law<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    opts: &Options,
) -> ObservedLaw {
    let lq = LqWeights {
        chi1: opts.lq[0],
        chi2: opts.lq[1],
    };
    let r = if lq.is_zero() {
        opts.full_radius
    } else {
        opts.lq_radius
    };
    ObservedLaw {
        radius: if opts.ts == A::TS {
            r
        } else {
            r.powf(opts.ts / A::TS)
        },
        lq,
        observer: observer_settings(setup),
        ebar: opts.ebar,
        slow_motion: opts.slow_motion,
    }
}

/// Attach the senses' estimators to the observed law's controller `ctl`: the payload and the
/// stiffness scale beside it (with the experiment's `[payload]` and `estimate_payload`).
pub fn attach<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    opts: &Options,
    ctl: &mut Controller<A, NR, NF>,
) -> Result<(), String>
where
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    if let Some(est) =
        crate::options::payload_estimator(setup, opts, ctl.settings().ts, ctl.model())?
    {
        ctl.set_estimator(Some(est));
        let st = StiffnessEstimator::new(StiffnessSettings::default())
            .map_err(|e| format!("stiffness estimator: {e}"))?;
        ctl.set_stiffness_estimator(Some(st));
    }
    Ok(())
}
