//! What to simulate: the options of a run (`flebot simulate`'s flags), their ranges, and the
//! one line that describes them.

use flebot_runtime::controller::{Ebar, GainLaw, SlowAcceleration};
use flebot_runtime::estimator::{parameter_name, EstimatorSettings, PayloadEstimator};
use flebot_runtime::plant::{Integrator, Noise, PlantSettings};
use flebot_runtime::ArmModel;

pub use flebot_model_spec::experiment::{MAX_HOLD, MAX_T, MIN_T};

use crate::Setup;

/// Which control law runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Law {
    /// The paper's composite law: eq (13) plus the pole assignment of eq (46)-(48) (with the
    /// variants of [`Options::ebar`], [`Options::gains`], …).
    Paper,
    /// The full law (issue 13): the vibration law designed on the true input channel
    /// (three joint inputs through M21, exact ZOH model), the blended catch-up and the online
    /// payload estimate.
    Full,
    /// The full law with its senses (issue 29): the full law acting on a Kalman filter's
    /// estimate of its fast state ([`flebot_runtime::observer`], the experiment's `[noise]`
    /// levels as its covariances) and learning the stiffness beside the payload
    /// (`flebot_runtime::stiffness`).
    Observed,
}

impl Law {
    /// The paper's and today's full law (`--law both`, the default).
    pub const ALL: [Law; 2] = [Law::Paper, Law::Full];
    /// Every law (`--law all`).
    pub const EVERY: [Law; 3] = [Law::Paper, Law::Full, Law::Observed];
    /// `"paper"`, `"full"` or `"observed"` (the `--law` value and the JSON key suffix).
    pub fn name(self) -> &'static str {
        match self {
            Law::Paper => "paper",
            Law::Full => "full",
            Law::Observed => "observed",
        }
    }
    /// The full law, with or without its senses.
    pub fn is_full(self) -> bool {
        matches!(self, Law::Full | Law::Observed)
    }
}

/// What to simulate.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// The control law.
    pub law: Law,
    /// The full law's pole radius ρ² ([`flebot_runtime::fast`]).
    pub full_radius: f64,
    /// The full law's catch-up blend time, s (0: none).
    pub catch_up: f64,
    /// The observed law's LQ state weights `[χ1, χ2]` (issue 29,
    /// [`flebot_runtime::fast::LqWeights`]; both 0: the minimum-energy gain at
    /// `full_radius`, as the full law's).
    pub lq: [f64; 2],
    /// The observed law's LQ design's radius bound ρ² (every pole inside ρ), at the arm's Ts.
    pub lq_radius: f64,
    /// The observed law's slow motion of ē and ē̇ (issue 29,
    /// [`flebot_runtime::controller::SlowMotion`]; `--slow-motion`).
    pub slow_motion: flebot_runtime::controller::SlowMotion,
    /// The full law learns the experiment's payload on line (`--no-payload-estimate`: off).
    pub estimate_payload: bool,
    /// Duration T of the motion, s.
    pub t_motion: f64,
    /// Hold of p_d(T) after T, s.
    pub hold: f64,
    /// The vibration law on (off: the PI law alone).
    pub vibration: bool,
    /// The quasi-static deflection of the vibration laws: eq (18) with the desired path's
    /// slow acceleration (the default) or the commanded slow motion's, or gravity only.
    pub ebar: Ebar,
    /// The paper's law's gain law of eq (46).
    pub gains: GainLaw,
    /// Payload of the plant, kg (any positive value: the experiment's payload parameter, a
    /// run-time parameter of the plant's model; unused when the experiment has none).
    pub plant_payload: f64,
    /// The payload the controller's model believes, kg (independent of the plant's).
    pub controller_payload: f64,
    /// The plant's relative stiffness error (0: the model's): every elastic force of the
    /// plant times `1 + stiffness_error` ([`PlantSettings::stiffness_error`]); the controller
    /// keeps the model's.
    ///
    /// [`PlantSettings::stiffness_error`]: flebot_runtime::plant::PlantSettings::stiffness_error
    pub stiffness_error: f64,
    /// The sampling period, s: the controller's (its gains designed at it) and the plant's
    /// zero-order hold (default: the arm's Ts).
    pub ts: f64,
    /// Sensor noise (None: exact sensors).
    pub noise: Option<Noise>,
    /// Time constant of the strain gauges' low-pass, s (0: none).
    pub gauge_filter: f64,
    pub seed: u64,
    /// The plant's integrator and its steps per Ts (default [`Integrator::DEFAULT`];
    /// `--integrator`, `--substeps` for RK4, `--rosw-steps` for ROS34PW2).
    pub integrator: Integrator,
    /// Start trial 1 with the controller's integrators at zero instead of holding.
    pub cold_start: bool,
    /// Keep the time series (for CSV and figures).
    pub record: bool,
}

/// Most integration steps per Ts, RK4 or ROS34PW2 (1024: h = 7.6 µs, far below any time scale
/// of the arm).
pub const MAX_SUBSTEPS: usize = 1024;
/// Longest strain-gauge filter time constant, s.
pub const MAX_GAUGE_FILTER: f64 = 1.0;
/// The observed law's LQ weights `[χ1, χ2]` (issue 29): the runtime's
/// [`DEFAULT_OBSERVED_LQ`](flebot_runtime::controller::DEFAULT_OBSERVED_LQ).
pub const DEFAULT_LQ: [f64; 2] = [
    flebot_runtime::controller::DEFAULT_OBSERVED_LQ.chi1,
    flebot_runtime::controller::DEFAULT_OBSERVED_LQ.chi2,
];
/// The observed LQ design's radius bound ρ² (its poles inside ρ; the LQ weights, not the
/// bound, place them): the runtime's
/// [`DEFAULT_OBSERVED_RADIUS`](flebot_runtime::controller::DEFAULT_OBSERVED_RADIUS).
pub const DEFAULT_LQ_RADIUS: f64 = flebot_runtime::controller::DEFAULT_OBSERVED_RADIUS;

/// Shortest and longest sampling period of a run, s.
pub const MIN_TS: f64 = 1e-4;
pub const MAX_TS: f64 = 1.0;

impl Options {
    /// The plant's settings these options ask for (step, stiffness error, integrator, noise,
    /// gauge filter, seed), model `A`'s defaults for the rest: one place for the point and the
    /// pose trials.
    pub(crate) fn plant_settings<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
        &self,
    ) -> PlantSettings {
        PlantSettings {
            ts: self.ts,
            stiffness_error: self.stiffness_error,
            integrator: self.integrator,
            noise: self.noise.unwrap_or_default(),
            gauge_filter: self.gauge_filter,
            seed: self.seed,
            ..PlantSettings::for_model::<A, NR, NF>()
        }
    }

    /// The experiment's own timing and payloads, the composite law, exact sensors.
    pub fn for_setup(setup: &Setup) -> Self {
        let e = &setup.experiment;
        let (plant_payload, controller_payload) = e
            .payload
            .as_ref()
            .map_or((0.0, 0.0), |p| (p.plant, p.controller));
        Options {
            law: Law::Paper,
            full_radius: flebot_runtime::controller::DEFAULT_FULL_RADIUS,
            catch_up: 1.0,
            lq: DEFAULT_LQ,
            lq_radius: DEFAULT_LQ_RADIUS,
            slow_motion: flebot_runtime::controller::SlowMotion::Reference,
            estimate_payload: true,
            t_motion: e.t_motion,
            hold: e.hold,
            vibration: true,
            ebar: Ebar::Eq18(SlowAcceleration::Desired),
            gains: GainLaw::Physical,
            plant_payload,
            controller_payload,
            stiffness_error: 0.0,
            ts: setup.ts,
            noise: None,
            gauge_filter: 0.0,
            seed: 1,
            integrator: Integrator::DEFAULT,
            cold_start: false,
            record: false,
        }
    }

    /// Check every option against its range (README "Limits and failure behaviour") and the
    /// payloads against the arm `A`'s payload parameter.
    pub fn validate<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
        &self,
        setup: &Setup,
    ) -> Result<(), String> {
        if !(self.t_motion.is_finite() && (MIN_T..=MAX_T).contains(&self.t_motion)) {
            return Err(format!(
                "--T {}: the duration of the motion must be between {MIN_T} s (the metrics \
                 window is [1 s, T]) and {MAX_T} s",
                self.t_motion
            ));
        }
        setup.path.check(self.t_motion).map_err(|e| {
            format!(
                "--T {}: {}: [path]: {e}",
                self.t_motion, setup.experiment.source.name
            )
        })?;
        if !(self.ts.is_finite() && (MIN_TS..=MAX_TS).contains(&self.ts)) {
            return Err(format!(
                "Ts = {} s: the sampling period must be between {MIN_TS} and {MAX_TS} s",
                self.ts
            ));
        }
        let most = flebot_model_spec::experiment::MAX_STIFFNESS_ERROR;
        if !(self.stiffness_error > -1.0 && self.stiffness_error <= most) {
            return Err(format!(
                "stiffness error {}: must be in (-1, {most}] (the plant's elastic forces \
                 times 1 + error)",
                self.stiffness_error
            ));
        }
        if !(self.hold.is_finite() && (0.0..=MAX_HOLD).contains(&self.hold)) {
            return Err(format!(
                "--hold {}: must be between 0 and {MAX_HOLD} s",
                self.hold
            ));
        }
        for (flag, v) in [
            ("--plant-payload", self.plant_payload),
            ("--controller-payload", self.controller_payload),
        ] {
            model_with_payload::<A, NR, NF>(setup, v).map_err(|e| format!("{flag} {v}: {e}"))?;
        }
        if let (true, true, Some(p)) = (
            self.law.is_full(),
            self.estimate_payload,
            setup.experiment.payload.as_ref(),
        ) {
            // The full law learns the payload from what the controller believes: within the
            // estimator's bounds (flebot_runtime::estimator::EstimatorSettings::new).
            let est = flebot_runtime::estimator::EstimatorSettings::<NF>::new("", self.ts);
            let v = self.controller_payload;
            if !(est.min..=est.max).contains(&v) {
                return Err(format!(
                    "--controller-payload {v}: the {} law learns the payload `{}` within \
                     [{}, {}] and starts from the controller's: give one in that range, or \
                     --law paper, or --no-payload-estimate",
                    self.law.name(),
                    p.parameter,
                    est.min,
                    est.max
                ));
            }
        }
        use flebot_runtime::controller::{MAX_FULL_RADIUS, MIN_FULL_RADIUS};
        if !(MIN_FULL_RADIUS..=MAX_FULL_RADIUS).contains(&self.full_radius) {
            return Err(format!(
                "--full-radius {}: the full law's pole radius must be between \
                 {MIN_FULL_RADIUS} and {MAX_FULL_RADIUS}",
                self.full_radius
            ));
        }
        if !(MIN_FULL_RADIUS..=MAX_FULL_RADIUS).contains(&self.lq_radius) {
            return Err(format!(
                "--lq-radius {}: the LQ design's radius bound must be between \
                 {MIN_FULL_RADIUS} and {MAX_FULL_RADIUS}",
                self.lq_radius
            ));
        }
        if !self.lq.iter().all(|w| w.is_finite() && *w >= 0.0) {
            return Err(format!(
                "--lq {},{}: the LQ weights must be finite and >= 0",
                self.lq[0], self.lq[1]
            ));
        }
        if !(self.catch_up.is_finite() && (0.0..=MAX_T).contains(&self.catch_up)) {
            return Err(format!(
                "--catch-up {}: the catch-up blend time must be between 0 and {MAX_T} s",
                self.catch_up
            ));
        }
        let (flag, n) = match self.integrator {
            Integrator::Rk4 { substeps } => ("--substeps", substeps),
            Integrator::RosenbrockW { steps } => ("--rosw-steps", steps),
        };
        if !(1..=MAX_SUBSTEPS).contains(&n) {
            return Err(format!("{flag} {n}: must be between 1 and {MAX_SUBSTEPS}"));
        }
        if !(self.gauge_filter.is_finite() && (0.0..=MAX_GAUGE_FILTER).contains(&self.gauge_filter))
        {
            return Err(format!(
                "--gauge-filter-ms {}: must be between 0 and {} ms",
                self.gauge_filter * 1e3,
                MAX_GAUGE_FILTER * 1e3
            ));
        }
        Ok(())
    }

    /// One line saying what runs.
    pub fn describe(&self, setup: &Setup) -> String {
        let stiffness = if self.stiffness_error != 0.0 {
            format!(", plant stiffness {:+} %", self.stiffness_error * 100.0)
        } else {
            String::new()
        };
        let payload = if setup.experiment.payload.is_some() {
            format!(
                ", plant payload {} kg (controller {} kg)",
                self.plant_payload, self.controller_payload
            )
        } else {
            String::new()
        };
        format!(
            "{} law{}, e_bar {}, gains {}, T = {} s + {} s hold{payload}{stiffness}, \
             Ts = {} ms, plant {}, zeta = {}, noise {}, gauge filter {}, {} start",
            match (self.vibration, self.law) {
                (false, _) => "PI-only",
                (true, Law::Paper) => "composite",
                (true, Law::Full) => "full",
                (true, Law::Observed) => "observed full",
            },
            match (self.vibration, self.law) {
                (false, _) => " (eq 13)".to_string(),
                (true, Law::Paper) => " (eq 13 + eq 46-48)".to_string(),
                (true, Law::Full) => format!(
                    " (eq 13 + J_e e_bar_dot feed-forward + vibration law on the true input \
                     channel, exact ZOH, pole radius {}; catch-up blend {} s)",
                    self.full_radius, self.catch_up
                ),
                (true, Law::Observed) => format!(
                    " (the full law, {}, catch-up blend {} s, acting on a Kalman filter's \
                     estimate of its fast state; {}; stiffness learnt beside the payload)",
                    if self.lq == [0.0, 0.0] {
                        format!("pole radius {}", self.full_radius)
                    } else {
                        format!(
                            "LQ gain Q = blockdiag({:e} K22, {:e} M22), poles inside radius {}",
                            self.lq[0], self.lq[1], self.lq_radius
                        )
                    },
                    self.catch_up,
                    match self.slow_motion {
                        flebot_runtime::controller::SlowMotion::Reference =>
                            "e_bar and its rate along the reference's motion",
                        flebot_runtime::controller::SlowMotion::Measured =>
                            "e_bar at the measured joint rates, its rate filtered",
                    }
                ),
            },
            match self.ebar {
                Ebar::Eq18(SlowAcceleration::Desired) => "eq 18 (desired path's acceleration)",
                Ebar::Eq18(SlowAcceleration::Commanded) =>
                    "eq 18 (commanded slow motion's acceleration)",
                Ebar::Gravity => "gravity-only",
            },
            match self.gains {
                GainLaw::Physical => "physical (K22)",
                GainLaw::Paper => "paper-literal (K22~)",
            },
            self.t_motion,
            self.hold,
            self.ts * 1e3,
            self.integrator,
            flebot_runtime::plant::DEFAULT_DAMPING_RATIO,
            match self.noise {
                None => "off".to_string(),
                Some(n) => format!(
                    "on (sigma theta {} rad, e {} m, theta_dot {} rad/s, seed {})",
                    n.theta, n.e, n.theta_dot, self.seed
                ),
            },
            if self.gauge_filter > 0.0 {
                format!("{} ms", self.gauge_filter * 1e3)
            } else {
                "off".into()
            },
            if self.cold_start { "cold" } else { "holding" }
        )
    }
}

/// The arm's model with the experiment's payload parameter set to `payload` (checked: finite,
/// > 0); the default model when the experiment has no payload.
pub fn model_with_payload<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    payload: f64,
) -> Result<A, flebot_runtime::ParamError> {
    let mut m = A::default();
    if let Some(p) = &setup.experiment.payload {
        m.set_param(&p.parameter, payload)?;
    }
    Ok(m)
}

/// The payload estimator of a full law (`estimate_payload` and the experiment's `[payload]`;
/// `None` otherwise) on the model `model` ticking every `ts`: it learns the experiment's
/// payload parameter, starting from what the controller believes (`controller_payload`).
pub fn payload_estimator<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    opts: &Options,
    ts: f64,
    model: &A,
) -> Result<Option<PayloadEstimator<NR, NF>>, String> {
    let (true, Some(p)) = (opts.estimate_payload, setup.experiment.payload.as_ref()) else {
        return Ok(None);
    };
    let name = parameter_name::<A, NR, NF>(&p.parameter).ok_or_else(|| {
        format!(
            "[payload] parameter `{}` is not a run-time parameter",
            p.parameter
        )
    })?;
    let est = EstimatorSettings {
        initial: opts.controller_payload,
        ..EstimatorSettings::new(name, ts)
    };
    PayloadEstimator::new(model, est)
        .map(Some)
        .map_err(|e| format!("payload estimator: {} ({e})", e.setting()))
}
