//! The observed full law's senses (issue 29): what `--law observed` adds to the full law's
//! controller, from the experiment: the observer of the fast state with the experiment's
//! `[noise]` levels as its covariances, and the online estimate of the payload and the
//! stiffness scale.

use flebot_runtime::controller::Controller;
use flebot_runtime::estimator::{parameter_name, EstimatorSettings, PayloadEstimator};
use flebot_runtime::observer::{FastObserver, ObserverSettings};
use flebot_runtime::stiffness::{StiffnessEstimator, StiffnessSettings};
use flebot_runtime::ArmModel;
use nalgebra::{Const, DimMin};

use super::{Options, Setup};

/// The strain gauges' noise the observer assumes when the experiment has no `[noise]`, m.
pub const DEFAULT_GAUGE_SIGMA: f64 = 2e-5;

fn env(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// The observer's settings for `setup`: `σ_e` the experiment's strain-gauge level (whether or
/// not the run itself has noise: the filter is designed for the sensors the experiment
/// states).
pub fn observer_settings(setup: &Setup) -> ObserverSettings {
    let sigma_e = setup.noise().map_or(DEFAULT_GAUGE_SIGMA, |n| n.e);
    let mut s = ObserverSettings::new(sigma_e);
    s.sigma_u = env("FLEBOT_OBS_SIGMA_U", s.sigma_u);
    s.sigma_x = env("FLEBOT_OBS_SIGMA_X", s.sigma_x);
    s.sigma_bias = env("FLEBOT_OBS_BIAS", s.sigma_bias / sigma_e) * sigma_e;
    s.forcing = env("FLEBOT_OBS_FORCING", 1.0) > 0.0;
    s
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
    let obs = FastObserver::<NF>::new(observer_settings(setup))
        .map_err(|e| format!("observer: {e}"))?;
    ctl.set_observer(Some(obs));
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
        if env("FLEBOT_OBS_STIFF", 1.0) > 0.0 {
            let st = StiffnessEstimator::new(StiffnessSettings::default())
                .map_err(|e| format!("stiffness estimator: {e}"))?;
            ctl.set_stiffness_estimator(Some(st));
        }
    }
    Ok(())
}
