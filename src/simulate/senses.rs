//! The observed full law's senses (issue 29): what `--law observed` adds to the full law's
//! controller, from the experiment: the observer of the fast state with the experiment's
//! `[noise]` levels as its covariances, and the online estimate of the payload and the
//! stiffness scale.

use flebot_runtime::controller::Controller;
use flebot_runtime::estimator::{parameter_name, EstimatorSettings, PayloadEstimator};
use flebot_runtime::fast::LqWeights;
use flebot_runtime::observer::{FastObserver, ObserverSettings};
use flebot_runtime::stiffness::{StiffnessEstimator, StiffnessSettings};
use flebot_runtime::ArmModel;
use nalgebra::{Const, DimMin};

use super::{Options, Setup};

/// The strain gauges' noise the observer assumes when the experiment has no `[noise]`, m.
pub const DEFAULT_GAUGE_SIGMA: f64 = 2e-5;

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

/// Attach the senses to the full law's controller `ctl`.
pub fn attach<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    opts: &Options,
    ctl: &mut Controller<A, NR, NF>,
) -> Result<(), String>
where
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    let obs =
        FastObserver::<NF>::new(observer_settings(setup)).map_err(|e| format!("observer: {e}"))?;
    ctl.set_observer(Some(obs));
    if opts.lq != [0.0, 0.0] {
        ctl.set_lq_weights(Some(LqWeights {
            chi1: opts.lq[0],
            chi2: opts.lq[1],
        }));
    }
    if let (true, Some(p)) = (opts.estimate_payload, setup.experiment.payload.as_ref()) {
        let name = parameter_name::<A, NR, NF>(&p.parameter).ok_or_else(|| {
            format!(
                "[payload] parameter `{}` is not a run-time parameter",
                p.parameter
            )
        })?;
        let est = EstimatorSettings {
            initial: opts.controller_payload,
            ..EstimatorSettings::new(name, ctl.settings().ts)
        };
        let est = PayloadEstimator::new(ctl.model(), est)
            .map_err(|e| format!("payload estimator: {} ({e})", e.setting()))?;
        ctl.set_estimator(Some(est));
        let st = StiffnessEstimator::new(StiffnessSettings::default())
            .map_err(|e| format!("stiffness estimator: {e}"))?;
        ctl.set_stiffness_estimator(Some(st));
    }
    Ok(())
}
