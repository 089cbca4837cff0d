//! `flebot simulate`: the paper's trials 1 and 2 (docs/DESIGN.md section 4) in closed loop: the
//! composite controller ([`flebot_runtime::controller::Controller`] on the generated FLEBOT II model)
//! driving the simulated arm ([`flebot_runtime::plant::Plant`]), with the figures of merit the paper
//! reports, ablations of the control law, and CSV / SVG / HTML output.
//!
//! - Desired path, eq (50)-(51): `p_d = [0.59 + 0.09 sin 2πs, 0.59 − 0.09 cos 2πs, 0.09 sin 2πs]`
//!   m with the quintic `s(t)`, duration `T`; `p_d(T)` held for `hold` seconds after.
//! - Trial 1 starts at rest in static equilibrium under gravity with the tip at
//!   [0.542, 0.556, −0.065] m, on the elbow branch θ3 < 0 (the working region's). The
//!   controller's integrator is warm-started at the voltage that holds that state
//!   (`z = K_I⁻¹ J_θ Ω⁻¹ V_hold`, `χ1 = 0`): the start is an equilibrium of the closed loop,
//!   as if the controller had been holding the arm there (`cold_start` sets `z = 0`: the arm
//!   then sags about a millimetre before the integrator takes over).
//! - Trial 2 starts from the state in which trial 1 ends: plant state and controller state.
//! - The plant may carry a different payload than the controller's model believes: both are
//!   the spec's run-time parameter `mp` ([`PAYLOAD_PARAM`]) of one generated model, any value
//!   > 0 ([`Options::plant_payload`], [`Options::controller_payload`]; 0.3 kg by default).
//! - The suite ([`suite`]) adds ablations of the control law and a payload sweep
//!   ([`SWEEP_PAYLOADS`]: the plant's payload against a controller that keeps believing
//!   [`SWEEP_CONTROLLER_PAYLOAD`] and one told the truth).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use flebot_models::flebot2;
use flebot_runtime::controller::{
    ControlError, Controller, Ebar, GainLaw, Reference, SettingsBuilder, SlowAcceleration,
};
use flebot_runtime::plant::{
    holding_voltage, static_equilibrium, Integrator, Noise, Plant, PlantSettings,
};
use flebot_runtime::ArmModel;
use nalgebra::SVector;
use serde_json::{json, Value};

type V3 = SVector<f64, 3>;
type V4 = SVector<f64, 4>;
/// The controller's model.
type Ctl = flebot2::Model;

/// Trial 1's start point, m (section 6).
pub const START: [f64; 3] = [0.542, 0.556, -0.065];
/// Guess of θ for the inverse kinematics of the start point: selects the elbow branch
/// θ3 < 0.
pub const START_GUESS: [f64; 3] = [-0.1, 1.3, -1.2];
/// Tracking band of the convergence time, m.
pub const CONVERGENCE_BAND: f64 = 0.005;
/// A deflection beyond this is a divergence, m.
pub const MAX_DEFLECTION: f64 = 0.1;
/// The plant payloads of the suite's sweep, kg: 0.10, 0.15, …, 0.80.
pub const SWEEP_PAYLOADS: [f64; 15] = [
    0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.40, 0.45, 0.50, 0.55, 0.60, 0.65, 0.70, 0.75, 0.80,
];
/// The payload the controller keeps believing in the sweep's first series, kg (the spec's).
pub const SWEEP_CONTROLLER_PAYLOAD: f64 = 0.3;
/// The run-time parameter of the FLEBOT II spec that is the payload (`runtime = true` in
/// `models/flebot2.toml`).
pub const PAYLOAD_PARAM: &str = "mp";
/// Sensor noise of `--noise` (standard deviations): encoders 3e-5 rad (the quantisation of a
/// 2^16-count encoder, 2π/2^16/√12), strain gauges 2e-5 m (0.02 mm), tachometers 5e-3 rad/s.
pub const DEFAULT_NOISE: Noise = Noise {
    theta: 3e-5,
    e: 2e-5,
    theta_dot: 5e-3,
};

/// The paper's final errors, mm (trial 1, trial 2).
pub const PAPER_FINAL_ERROR_MM: [[f64; 3]; 2] = [[2.2, -0.5, 0.9], [-0.6, 0.5, 0.6]];

/// What to simulate.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Duration T of the motion, s.
    pub t_motion: f64,
    /// Hold of p_d(T) after T, s.
    pub hold: f64,
    /// The vibration law on (off: the PI law alone).
    pub vibration: bool,
    pub ebar: Ebar,
    /// With `Ebar::Eq18`: which slow acceleration eq (18) uses (the desired path's, the
    /// default, or the commanded slow motion's).
    pub slow_acceleration: SlowAcceleration,
    pub gains: GainLaw,
    /// Payload of the plant, kg (any positive value: the spec's run-time parameter
    /// [`PAYLOAD_PARAM`] of the plant's model).
    pub plant_payload: f64,
    /// The payload the controller's model believes, kg (independent of the plant's).
    pub controller_payload: f64,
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

impl Default for Options {
    fn default() -> Self {
        Options {
            t_motion: 4.0,
            hold: 1.5,
            vibration: true,
            ebar: Ebar::Eq18,
            slow_acceleration: SlowAcceleration::Desired,
            gains: GainLaw::Physical,
            plant_payload: 0.3,
            controller_payload: 0.3,
            noise: None,
            gauge_filter: 0.0,
            seed: 1,
            integrator: Integrator::DEFAULT,
            cold_start: false,
            record: false,
        }
    }
}

/// Shortest motion, s: the metrics are taken over [1 s, T].
pub const MIN_T: f64 = 1.0;
/// Longest motion, s (with the hold, the time series of 10 minutes is kept in memory).
pub const MAX_T: f64 = 300.0;
/// Longest hold after the motion, s.
pub const MAX_HOLD: f64 = 300.0;
/// Most integration steps per Ts, RK4 or ROS34PW2 (1024: h = 7.6 µs, far below any time scale
/// of the arm).
pub const MAX_SUBSTEPS: usize = 1024;
/// Longest strain-gauge filter time constant, s.
pub const MAX_GAUGE_FILTER: f64 = 1.0;

impl Options {
    /// Check every option against its range (README "Limits and failure behaviour").
    pub fn validate(&self) -> Result<(), String> {
        if !(self.t_motion.is_finite() && (MIN_T..=MAX_T).contains(&self.t_motion)) {
            return Err(format!(
                "--T {}: the duration of the motion must be between {MIN_T} s (the metrics \
                 window is [1 s, T]) and {MAX_T} s",
                self.t_motion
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
            model_with_payload(v).map_err(|e| format!("{flag} {v}: {e}"))?;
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
    pub fn describe(&self) -> String {
        format!(
            "{} law{}, e_bar {}, gains {}, T = {} s + {} s hold, plant payload {} kg (controller {} kg), \
             Ts = {} ms, plant {}, zeta = {}, noise {}, gauge filter {}, {} start",
            if self.vibration { "composite" } else { "PI-only" },
            if self.vibration { " (eq 13 + eq 46-48)" } else { " (eq 13)" },
            match (self.ebar, self.slow_acceleration) {
                (Ebar::Eq18, SlowAcceleration::Desired) => "eq 18 (desired path's acceleration)",
                (Ebar::Eq18, SlowAcceleration::Commanded) => "eq 18 (commanded slow motion's acceleration)",
                (Ebar::Gravity, _) => "gravity-only",
            },
            match self.gains {
                GainLaw::Physical => "physical (K22)",
                GainLaw::Paper => "paper-literal (K22~)",
            },
            self.t_motion,
            self.hold,
            self.plant_payload,
            self.controller_payload,
            Ctl::TS * 1e3,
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

/// The desired path of eq (50)-(51) at time `t`: (p, ṗ, p̈).
pub fn desired(t: f64, t_motion: f64) -> (V3, V3, V3) {
    let (s, sd, sdd) = if t >= t_motion {
        (1.0, 0.0, 0.0)
    } else if t <= 0.0 {
        (0.0, 0.0, 0.0)
    } else {
        let u = t / t_motion;
        (
            10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5),
            (30.0 * u * u - 60.0 * u.powi(3) + 30.0 * u.powi(4)) / t_motion,
            (60.0 * u - 180.0 * u * u + 120.0 * u.powi(3)) / (t_motion * t_motion),
        )
    };
    let tau = 2.0 * std::f64::consts::PI;
    let (ph, phd, phdd) = (tau * s, tau * sd, tau * sdd);
    let (sn, cs) = ph.sin_cos();
    let r = 0.09;
    let p = V3::new(0.59 + r * sn, 0.59 - r * cs, r * sn);
    let pd = V3::new(r * cs * phd, r * sn * phd, r * cs * phd);
    let ax = r * (cs * phdd - sn * phd * phd);
    let ay = r * (sn * phdd + cs * phd * phd);
    (p, pd, V3::new(ax, ay, ax))
}

/// One sample of a trial (at a tick).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    pub t: f64,
    /// True tip position, m.
    pub p: V3,
    pub p_d: V3,
    /// True deflections, m.
    pub e: V4,
    /// The controller's ē of this tick, m.
    pub e_bar: V4,
    pub theta: V3,
    pub theta_dot: V3,
    /// Central finite difference of θ̇ over the ticks, rad/s².
    pub theta_ddot: V3,
    /// The command held over the next Ts, V.
    pub v_ref: V3,
}

/// The figures of merit of a trial that reached its end.
#[derive(Clone, Debug, PartialEq)]
pub struct Metrics {
    /// p_d(T) − p(T), mm.
    pub final_error_mm: [f64; 3],
    /// First time after which |p_d − p| < 5 mm until T (None: not within 5 mm at T).
    pub convergence_time_s: Option<f64>,
    /// RMS and max of |p_d − p| over [1 s, T], mm.
    pub rms_error_mm: f64,
    pub max_error_mm: f64,
    /// max |e_i − ē_i| over the trial, per deflection, mm.
    pub peak_deflection_mm: [f64; 4],
    /// max |e_i − ē_i| over [T + 0.5, T + 1.5], per deflection, mm.
    pub residual_vibration_mm: [f64; 4],
    /// max |V_ref,i| per joint, V.
    pub max_vref_v: [f64; 3],
}

/// The outcome of one trial.
#[derive(Clone, Debug, PartialEq)]
pub struct Trial {
    pub name: String,
    pub t_motion: f64,
    pub stable: bool,
    /// (time, reason) of a divergence or controller error.
    pub failure: Option<(f64, String)>,
    /// The state it started from.
    pub theta0: V3,
    pub e0: V4,
    pub p0: V3,
    /// None when the trial did not reach its end.
    pub metrics: Option<Metrics>,
    /// Time series (when recorded).
    pub series: Vec<Sample>,
}

fn run_trial<P: ArmModel<3, 4>>(
    name: &str,
    plant: &mut Plant<P, 3, 4>,
    ctl: &mut Controller<Ctl, 3, 4>,
    opts: &Options,
) -> Trial {
    let ts = Ctl::TS;
    let n_total = ((opts.t_motion + opts.hold) / ts).round() as usize;
    let start = *plant.state();
    plant.set_time(0.0);
    let mut series: Vec<Sample> = Vec::with_capacity(n_total + 1);
    let mut failure = None;
    let mut last_ebar = V4::zeros();
    let mut last_v = V3::zeros();
    for k in 0..=n_total {
        let t = k as f64 * ts;
        let (p_d, p_dot, p_ddot) = desired(t, opts.t_motion);
        let st = *plant.state();
        let mut sample = Sample {
            t,
            p: plant.tip(),
            p_d,
            e: st.e,
            e_bar: last_ebar,
            theta: st.theta,
            theta_dot: st.theta_dot,
            theta_ddot: V3::zeros(),
            v_ref: last_v,
        };
        if k == n_total {
            // The end state: no tick (trial 2's first tick is at this instant).
            series.push(sample);
            break;
        }
        let m = plant.measure();
        let r = Reference {
            p: p_d,
            p_dot,
            p_ddot,
        };
        let cmd = match ctl.tick(&m, &r) {
            Ok(c) => c,
            Err(e) => {
                failure = Some((t, format!("controller: {}", describe_control_error(&e))));
                break;
            }
        };
        last_ebar = *ctl.e_bar();
        last_v = cmd.v_ref;
        sample.e_bar = last_ebar;
        sample.v_ref = last_v;
        series.push(sample);
        if let Err(e) = plant.step(&cmd.v_ref) {
            failure = Some((t + ts, format!("plant: {e}")));
            break;
        }
        let s = plant.state();
        if let Some(i) = s.e.iter().position(|x| x.abs() > MAX_DEFLECTION) {
            failure = Some((
                t + ts,
                format!(
                    "deflection e[{i}] = {:.4} m beyond {MAX_DEFLECTION} m",
                    s.e[i]
                ),
            ));
            break;
        }
    }
    // Joint accelerations by central differences of the tachometer-free θ̇.
    let n = series.len();
    for k in 0..n {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        if b > a {
            series[k].theta_ddot =
                (series[b].theta_dot - series[a].theta_dot) / (series[b].t - series[a].t);
        }
    }
    let metrics = if failure.is_none() {
        Some(metrics(&series, opts))
    } else {
        None
    };
    let mut p0 = V3::zeros();
    plant.model().tip_position(&start.theta, &start.e, &mut p0);
    Trial {
        name: name.into(),
        t_motion: opts.t_motion,
        stable: failure.is_none(),
        failure,
        theta0: start.theta,
        e0: start.e,
        p0,
        metrics,
        series: if opts.record { series } else { Vec::new() },
    }
}

fn describe_control_error(e: &ControlError) -> String {
    e.to_string()
}

fn metrics(series: &[Sample], opts: &Options) -> Metrics {
    let t_end = opts.t_motion;
    let tol = 1e-9;
    let k_end = series
        .iter()
        .position(|s| s.t >= t_end - tol)
        .unwrap_or(series.len() - 1);
    let err = |s: &Sample| s.p_d - s.p;
    let fin = err(&series[k_end]) * 1e3;
    // Convergence: the last sample up to T outside the band; converged at the next one.
    let outside = series[..=k_end]
        .iter()
        .rposition(|s| err(s).norm() >= CONVERGENCE_BAND);
    let convergence_time_s = match outside {
        None => Some(0.0),
        Some(i) if i == k_end => None,
        Some(i) => Some(series[i + 1].t),
    };
    let window: Vec<f64> = series[..=k_end]
        .iter()
        .filter(|s| s.t >= 1.0 - tol)
        .map(|s| err(s).norm())
        .collect();
    let (rms, max) = if window.is_empty() {
        (f64::NAN, f64::NAN)
    } else {
        (
            (window.iter().map(|x| x * x).sum::<f64>() / window.len() as f64).sqrt(),
            window.iter().fold(0.0f64, |m, x| m.max(*x)),
        )
    };
    let mut peak = [0.0f64; 4];
    let mut residual = [0.0f64; 4];
    let mut vmax = [0.0f64; 3];
    for (k, s) in series.iter().enumerate() {
        let ticked = k + 1 < series.len(); // the last sample carries no tick of its own
        for i in 0..4 {
            let d = (s.e[i] - s.e_bar[i]).abs() * 1e3;
            if ticked {
                peak[i] = peak[i].max(d);
                if s.t >= t_end + 0.5 - tol && s.t <= t_end + 1.5 + tol {
                    residual[i] = residual[i].max(d);
                }
            }
        }
        if ticked {
            for (m, v) in vmax.iter_mut().zip(s.v_ref.iter()) {
                *m = m.max(v.abs());
            }
        }
    }
    Metrics {
        final_error_mm: [fin[0], fin[1], fin[2]],
        convergence_time_s,
        rms_error_mm: rms * 1e3,
        max_error_mm: max * 1e3,
        peak_deflection_mm: peak,
        residual_vibration_mm: residual,
        max_vref_v: vmax,
    }
}

fn controller(opts: &Options) -> Result<Controller<Ctl, 3, 4>, String> {
    let settings = SettingsBuilder::<Ctl, 3, 4>::default()
        .ebar(opts.ebar)
        .slow_acceleration(opts.slow_acceleration)
        .gain_law(opts.gains)
        .vibration(opts.vibration)
        .max_deflection(MAX_DEFLECTION)
        .build()
        .map_err(|e| format!("controller settings: {} ({e})", e.setting()))?;
    let model = model_with_payload(opts.controller_payload)
        .map_err(|e| format!("--controller-payload: {e}"))?;
    Ok(Controller::with_model(model, settings))
}

fn run_pair<P: ArmModel<3, 4>>(model: P, opts: &Options) -> Result<Vec<Trial>, String> {
    let start = static_equilibrium(&model, &V3::from(START), &V3::from(START_GUESS))
        .map_err(|e| format!("trial 1 start: {e}"))?;
    let settings = PlantSettings {
        integrator: opts.integrator,
        noise: opts.noise.unwrap_or_default(),
        gauge_filter: opts.gauge_filter,
        seed: opts.seed,
        ..PlantSettings::for_model::<P, 3, 4>()
    };
    let mut plant = Plant::with_model(model, start, settings).map_err(|e| e.to_string())?;
    let mut ctl = controller(opts)?;
    if !opts.cold_start {
        // The integrators hold the plant's own static equilibrium (with the plant's payload).
        let v =
            holding_voltage(plant.model(), &start.theta, &start.e).map_err(|e| e.to_string())?;
        ctl.hold_at(&start.theta, &start.e, &v)
            .map_err(|e| format!("trial 1 start: {e}"))?;
    }
    let t1 = run_trial("trial 1", &mut plant, &mut ctl, opts);
    if !t1.stable {
        let t2 = Trial {
            name: "trial 2".into(),
            t_motion: opts.t_motion,
            stable: false,
            failure: Some((0.0, "not run: trial 1 failed".into())),
            theta0: V3::from_element(f64::NAN),
            e0: V4::from_element(f64::NAN),
            p0: V3::from_element(f64::NAN),
            metrics: None,
            series: Vec::new(),
        };
        return Ok(vec![t1, t2]);
    }
    // Trial 2 continues from trial 1's end: the same plant (state, gauge filter, noise
    // generator) and the same controller state (integrators).
    let t2 = run_trial("trial 2", &mut plant, &mut ctl, opts);
    Ok(vec![t1, t2])
}

/// Trials 1 and 2 with `opts`.
pub fn run(opts: &Options) -> Result<Vec<Trial>, String> {
    opts.validate()?;
    let plant =
        model_with_payload(opts.plant_payload).map_err(|e| format!("--plant-payload: {e}"))?;
    run_pair(plant, opts)
}

/// The FLEBOT II model with its payload parameter set (checked: finite, > 0).
pub fn model_with_payload(payload: f64) -> Result<Ctl, flebot_runtime::ParamError> {
    let mut m = Ctl::default();
    m.set_param(PAYLOAD_PARAM, payload)?;
    Ok(m)
}

/// One ablation: a name and its options.
#[derive(Clone, Debug)]
pub struct Ablation {
    pub name: String,
    pub options: Options,
    /// Set on the rows of the payload sweep.
    pub sweep: Option<SweepPoint>,
    pub trials: Vec<Trial>,
}

/// Where a row of the payload sweep sits: the plant's payload, and whether the controller
/// keeps believing [`SWEEP_CONTROLLER_PAYLOAD`] or is told the plant's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepPoint {
    pub plant_payload: f64,
    pub controller_payload: f64,
    /// The controller's payload is the plant's.
    pub told: bool,
}

impl SweepPoint {
    /// The row's name: `plant payload 0.45 kg (controller 0.30 kg)` or `plant payload 0.45
    /// kg (controller told)`.
    pub fn name(&self) -> String {
        if self.told {
            format!(
                "plant payload {:.2} kg (controller told)",
                self.plant_payload
            )
        } else {
            format!(
                "plant payload {:.2} kg (controller {:.2} kg)",
                self.plant_payload, self.controller_payload
            )
        }
    }
}

/// The ablations around `base`, without running them: PI only; gravity-only ē; eq 18 with the
/// commanded slow acceleration; paper-literal gains; T = 4, 3, 2, 1.5, 1 s; a cold integrator
/// start, the default sensor noise, and a numerical check with RK4 at half its default step; then the
/// payload sweep: each plant payload of [`SWEEP_PAYLOADS`] with the controller at
/// [`SWEEP_CONTROLLER_PAYLOAD`], and with the controller told the plant's payload.
pub fn suite_plan(base: &Options) -> Vec<Ablation> {
    let mut list = Vec::new();
    let with = |f: &dyn Fn(&mut Options)| {
        let mut o = base.clone();
        o.record = false;
        f(&mut o);
        o
    };
    let mut push = |name: String, options: Options, sweep: Option<SweepPoint>| {
        list.push(Ablation {
            name,
            options,
            sweep,
            trials: Vec::new(),
        })
    };
    push(
        "PI only (no vibration law)".into(),
        with(&|o| o.vibration = false),
        None,
    );
    push(
        "gravity-only e_bar".into(),
        with(&|o| o.ebar = Ebar::Gravity),
        None,
    );
    push(
        "eq 18 e_bar, commanded slow acceleration".into(),
        with(&|o| {
            o.ebar = Ebar::Eq18;
            o.slow_acceleration = SlowAcceleration::Commanded
        }),
        None,
    );
    push(
        "paper-literal gains (K22~)".into(),
        with(&|o| o.gains = GainLaw::Paper),
        None,
    );
    for t in [4.0, 3.0, 2.0, 1.5, 1.0] {
        push(format!("T = {t} s"), with(&|o| o.t_motion = t), None);
    }
    push(
        "cold integrator start".into(),
        with(&|o| o.cold_start = true),
        None,
    );
    push(
        "sensor noise (default levels)".into(),
        with(&|o| o.noise = Some(DEFAULT_NOISE)),
        None,
    );
    // An independent check of the integrator: RK4 at half the default RK4 step (or at half
    // the step of an RK4 base).
    let check = match base.integrator {
        Integrator::Rk4 { substeps } => Integrator::Rk4 {
            substeps: 2 * substeps,
        },
        Integrator::RosenbrockW { .. } => Integrator::Rk4 {
            substeps: 2 * flebot_runtime::plant::DEFAULT_SUBSTEPS,
        },
    };
    push(
        format!("{check} (numerical check)"),
        with(&|o| o.integrator = check),
        None,
    );
    for told in [false, true] {
        for m in SWEEP_PAYLOADS {
            let point = SweepPoint {
                plant_payload: m,
                controller_payload: if told { m } else { SWEEP_CONTROLLER_PAYLOAD },
                told,
            };
            let options = with(&|o| {
                o.plant_payload = point.plant_payload;
                o.controller_payload = point.controller_payload;
            });
            push(point.name(), options, Some(point));
        }
    }
    list
}

/// Run the ablations of [`suite_plan`] around `base`, on as many threads as the machine has
/// cores (each run is independent and deterministic: the order of the result is the plan's).
pub fn suite(base: &Options) -> Result<Vec<Ablation>, String> {
    run_ablations(suite_plan(base))
}

/// Run each ablation's trials (a bounded pool of scoped threads pulling from a shared
/// index); the first error, in the plan's order, is returned.
pub fn run_ablations(mut plan: Vec<Ablation>) -> Result<Vec<Ablation>, String> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, plan.len().max(1));
    let next = AtomicUsize::new(0);
    let results: Vec<(usize, Result<Vec<Trial>, String>)> = std::thread::scope(|sc| {
        let plan = &plan;
        let next = &next;
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                sc.spawn(move || {
                    let mut done = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(a) = plan.get(i) else { break };
                        done.push((i, run(&a.options)));
                    }
                    done
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| {
                h.join()
                    .unwrap_or_else(|_| vec![(usize::MAX, Err("ablation panicked".into()))])
            })
            .collect()
    });
    let mut slots: Vec<Option<Result<Vec<Trial>, String>>> = vec![None; plan.len()];
    for (i, r) in results {
        match slots.get_mut(i) {
            Some(s) => *s = Some(r),
            None => return Err(r.err().unwrap_or_else(|| "ablation panicked".into())),
        }
    }
    for (a, r) in plan.iter_mut().zip(slots) {
        let r = r.ok_or_else(|| format!("{}: not run", a.name))?;
        a.trials = r.map_err(|e| format!("{}: {e}", a.name))?;
    }
    Ok(plan)
}

// ---------------------------------------------------------------------------------------------
// Output: JSON, text
// ---------------------------------------------------------------------------------------------

fn round(x: f64, digits: i32) -> Value {
    if !x.is_finite() {
        return Value::Null;
    }
    let f = 10f64.powi(digits);
    json!((x * f).round() / f)
}

fn arr(v: &[f64], digits: i32) -> Value {
    Value::Array(v.iter().map(|x| round(*x, digits)).collect())
}

/// A trial as JSON: name, T, stable, failure, start, and the figures of merit.
pub fn trial_json(t: &Trial) -> Value {
    let mut o = json!({
        "name": t.name,
        "T": t.t_motion,
        "stable": t.stable,
        "failure": t.failure.as_ref().map(|(time, why)| json!({"time_s": round(*time, 4), "reason": why})),
        "start": {
            "theta_rad": arr(t.theta0.as_slice(), 6),
            "e_mm": arr((t.e0 * 1e3).as_slice(), 4),
            "p_m": arr(t.p0.as_slice(), 6),
        },
    });
    let m = t.metrics.as_ref();
    let map = o.as_object_mut().expect("object");
    map.insert(
        "final_error_mm".into(),
        m.map_or(Value::Null, |m| arr(&m.final_error_mm, 3)),
    );
    map.insert(
        "convergence_time_s".into(),
        m.and_then(|m| m.convergence_time_s)
            .map_or(Value::Null, |x| round(x, 4)),
    );
    map.insert(
        "rms_error_mm".into(),
        m.map_or(Value::Null, |m| round(m.rms_error_mm, 3)),
    );
    map.insert(
        "max_error_mm".into(),
        m.map_or(Value::Null, |m| round(m.max_error_mm, 3)),
    );
    map.insert(
        "peak_deflection_mm".into(),
        m.map_or(Value::Null, |m| arr(&m.peak_deflection_mm, 3)),
    );
    map.insert(
        "residual_vibration_mm".into(),
        m.map_or(Value::Null, |m| arr(&m.residual_vibration_mm, 4)),
    );
    map.insert(
        "max_vref_V".into(),
        m.map_or(Value::Null, |m| arr(&m.max_vref_v, 3)),
    );
    o
}

/// The whole report as JSON: `{"options", "trials", "ablations"}`.
pub fn report_json(opts: &Options, trials: &[Trial], ablations: &[Ablation]) -> Value {
    json!({
        "options": opts.describe(),
        "deflections": deflection_names(),
        "paper": {
            "final_error_mm": {"trial 1": PAPER_FINAL_ERROR_MM[0], "trial 2": PAPER_FINAL_ERROR_MM[1]},
            "convergence_time_s": {"trial 1": 1.0},
        },
        "trials": trials.iter().map(trial_json).collect::<Vec<_>>(),
        "ablations": ablations.iter().map(|a| json!({
            "name": a.name,
            "options": a.options.describe(),
            "sweep": a.sweep.map(|p| json!({
                "plant_payload_kg": p.plant_payload,
                "controller_payload_kg": p.controller_payload,
                "controller_told": p.told,
            })),
            "trials": a.trials.iter().map(trial_json).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

/// The deflection names of the spec (ey2, ey3, ez2, ez3).
pub fn deflection_names() -> Vec<String> {
    crate::specs::flebot2()
        .deflections
        .iter()
        .map(|c| c.name.clone())
        .collect()
}

fn fmt_v(v: &[f64], prec: usize) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:+.prec$}")).collect();
    format!("[{}]", parts.join(" "))
}

fn fmt_opt(x: Option<f64>, prec: usize) -> String {
    match x {
        Some(x) => format!("{x:.prec$}"),
        None => "never".into(),
    }
}

/// The results of trials 1 and 2 as a text table, beside the paper's values.
pub fn trials_table(opts: &Options, trials: &[Trial]) -> String {
    let names = deflection_names().join(",");
    let mut out = String::new();
    let _ = writeln!(out, "FLEBOT II closed-loop simulation: {}", opts.describe());
    if let Some(t) = trials.first() {
        let _ = writeln!(
            out,
            "trial 1 start (static equilibrium): tip {} m, theta {} rad, e {} mm",
            fmt_v(t.p0.as_slice(), 4),
            fmt_v(t.theta0.as_slice(), 4),
            fmt_v((t.e0 * 1e3).as_slice(), 3)
        );
    }
    let w = 34;
    let col = 30;
    let _ = write!(out, "{:w$}", "");
    for (i, t) in trials.iter().enumerate() {
        let _ = write!(
            out,
            "{:col$}{:22}",
            t.name,
            if i < 2 { "paper" } else { "" }
        );
    }
    out.push('\n');
    let row = |out: &mut String, label: &str, cells: Vec<(String, String)>| {
        let _ = write!(out, "{label:w$}");
        for (a, b) in cells {
            let _ = write!(out, "{a:col$}{b:22}");
        }
        out.push('\n');
    };
    let get = |f: &dyn Fn(&Metrics) -> String| -> Vec<String> {
        trials
            .iter()
            .map(|t| t.metrics.as_ref().map_or("-".to_string(), f))
            .collect()
    };
    let paper = |i: usize, s: &str| -> String {
        if i < 2 {
            s.to_string()
        } else {
            String::new()
        }
    };
    row(
        &mut out,
        "stable",
        trials
            .iter()
            .map(|t| {
                (
                    match &t.failure {
                        None => "yes".to_string(),
                        Some((time, why)) => format!("NO at {time:.3} s: {why}"),
                    },
                    String::new(),
                )
            })
            .collect(),
    );
    let fe = get(&|m| fmt_v(&m.final_error_mm, 2));
    row(
        &mut out,
        "final error p_d(T)-p(T) x,y,z mm",
        fe.into_iter()
            .enumerate()
            .map(|(i, s)| (s, paper(i, &fmt_v(&PAPER_FINAL_ERROR_MM[i.min(1)], 1))))
            .collect(),
    );
    let ct = get(&|m| fmt_opt(m.convergence_time_s, 3));
    row(
        &mut out,
        "convergence (5 mm band) s",
        ct.into_iter()
            .enumerate()
            .map(|(i, s)| {
                (
                    s,
                    if i == 0 {
                        "about 1".into()
                    } else {
                        String::new()
                    },
                )
            })
            .collect(),
    );
    let plain = |out: &mut String, label: &str, v: Vec<String>| {
        row(
            out,
            label,
            v.into_iter().map(|s| (s, String::new())).collect(),
        );
    };
    plain(
        &mut out,
        "rms |p_d-p| over [1 s, T] mm",
        get(&|m| format!("{:.3}", m.rms_error_mm)),
    );
    plain(
        &mut out,
        "max |p_d-p| over [1 s, T] mm",
        get(&|m| format!("{:.3}", m.max_error_mm)),
    );
    plain(
        &mut out,
        &format!("peak |e-e_bar| {names} mm"),
        get(&|m| fmt_v(&m.peak_deflection_mm, 2)),
    );
    plain(
        &mut out,
        "residual vib. [T+0.5, T+1.5] mm",
        get(&|m| fmt_v(&m.residual_vibration_mm, 3)),
    );
    plain(
        &mut out,
        "max |V_ref| joints 1,2,3 V",
        get(&|m| fmt_v(&m.max_vref_v, 3)),
    );
    out
}

/// The ablations as a text table, one row per trial.
pub fn ablations_table(ablations: &[Ablation]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:42} {:7} {:6} {:24} {:>7} {:>8} {:>8} {:>9} {:>9} {:>8}",
        "ablation",
        "trial",
        "stable",
        "final error x,y,z mm",
        "conv s",
        "rms mm",
        "max mm",
        "peak d mm",
        "resid mm",
        "max V"
    );
    for a in ablations {
        for t in &a.trials {
            let tn = t.name.replace("trial ", "");
            match (&t.metrics, &t.failure) {
                (Some(m), _) => {
                    let _ = writeln!(
                        out,
                        "{:42} {:7} {:6} {:24} {:>7} {:>8.3} {:>8.3} {:>9.3} {:>9.4} {:>8.3}",
                        a.name,
                        tn,
                        "yes",
                        fmt_v(&m.final_error_mm, 2),
                        fmt_opt(m.convergence_time_s, 3),
                        m.rms_error_mm,
                        m.max_error_mm,
                        m.peak_deflection_mm.iter().fold(0.0f64, |x, y| x.max(*y)),
                        m.residual_vibration_mm
                            .iter()
                            .fold(0.0f64, |x, y| x.max(*y)),
                        m.max_vref_v.iter().fold(0.0f64, |x, y| x.max(*y)),
                    );
                }
                (None, Some((time, why))) => {
                    let _ = writeln!(
                        out,
                        "{:42} {:7} {:6} failed at {time:.3} s: {why}",
                        a.name, tn, "NO"
                    );
                }
                (None, None) => {}
            }
        }
    }
    out
}

/// The rows of the payload sweep among `ablations`: (plant payload, the row with the
/// controller at [`SWEEP_CONTROLLER_PAYLOAD`], the row with the controller told), by payload.
pub fn sweep_rows(ablations: &[Ablation]) -> Vec<(f64, Option<&Ablation>, Option<&Ablation>)> {
    let mut rows: Vec<(f64, Option<&Ablation>, Option<&Ablation>)> = Vec::new();
    for a in ablations {
        let Some(p) = a.sweep else { continue };
        let i = match rows.iter().position(|r| r.0 == p.plant_payload) {
            Some(i) => i,
            None => {
                rows.push((p.plant_payload, None, None));
                rows.len() - 1
            }
        };
        if p.told {
            rows[i].2 = Some(a);
        } else {
            rows[i].1 = Some(a);
        }
    }
    rows.sort_by(|a, b| a.0.total_cmp(&b.0));
    rows
}

/// How a trial that did not reach its end ended: `diverged` (the plant: a deflection beyond
/// [`MAX_DEFLECTION`], a non-finite state) or `stopped` (the controller refused a tick, e.g.
/// J_theta near singular).
pub fn failure_kind(t: &Trial) -> Option<&'static str> {
    let (_, why) = t.failure.as_ref()?;
    Some(if why.starts_with("controller") {
        "stopped"
    } else if why.starts_with("not run") {
        "not run"
    } else {
        "diverged"
    })
}

/// The payload sweep as a compact text table: rms |p_d − p| over [1 s, T] of trials 1 and 2
/// for each plant payload, controller at [`SWEEP_CONTROLLER_PAYLOAD`] and told the truth
/// (empty when `ablations` has no sweep).
pub fn sweep_table(ablations: &[Ablation]) -> String {
    let rows = sweep_rows(ablations);
    let mut out = String::new();
    if rows.is_empty() {
        return out;
    }
    let cell = |a: Option<&Ablation>| -> String {
        let Some(a) = a else { return "-".into() };
        let parts: Vec<String> = a
            .trials
            .iter()
            .map(|t| match (&t.metrics, &t.failure) {
                (Some(m), _) => format!("{:.3}", m.rms_error_mm),
                (None, Some((time, _))) => match failure_kind(t) {
                    Some("not run") => "-".into(),
                    Some(k) => format!("{k} {time:.2} s"),
                    None => "-".into(),
                },
                (None, None) => "-".into(),
            })
            .collect();
        parts.join(" / ")
    };
    let _ = writeln!(
        out,
        "payload sweep: rms |p_d-p| over [1 s, T] mm, trial 1 / trial 2"
    );
    let header = format!(
        "{:>9}  {:34} {}",
        "plant kg",
        format!("controller {SWEEP_CONTROLLER_PAYLOAD:.2} kg"),
        "controller told"
    );
    let _ = writeln!(out, "{}", header.trim_end());
    for (m, fixed, told) in rows {
        let line = format!("{m:>9.2}  {:34} {}", cell(fixed), cell(told));
        let _ = writeln!(out, "{}", line.trim_end());
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Output: CSV, SVG, HTML
// ---------------------------------------------------------------------------------------------

/// Write `contents` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), String> {
    let file = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{file}.tmp{}", std::process::id()));
    std::fs::write(&tmp, contents).map_err(|e| format!("{}: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: {e}", path.display())
    })
}

/// The time series of a trial as CSV.
pub fn csv(t: &Trial) -> String {
    let names = deflection_names();
    let mut out = String::from("t");
    for ax in ["x", "y", "z"] {
        let _ = write!(out, ",p_{ax}");
    }
    for ax in ["x", "y", "z"] {
        let _ = write!(out, ",p_d_{ax}");
    }
    for n in &names {
        let _ = write!(out, ",e_{n}");
    }
    for n in &names {
        let _ = write!(out, ",e_bar_{n}");
    }
    for what in ["theta", "theta_dot", "theta_ddot", "v_ref"] {
        for j in 1..=3 {
            let _ = write!(out, ",{what}_{j}");
        }
    }
    out.push('\n');
    for s in &t.series {
        let _ = write!(out, "{}", s.t);
        let vals =
            s.p.iter()
                .chain(s.p_d.iter())
                .chain(s.e.iter())
                .chain(s.e_bar.iter())
                .chain(s.theta.iter())
                .chain(s.theta_dot.iter())
                .chain(s.theta_ddot.iter())
                .chain(s.v_ref.iter());
        for v in vals {
            let _ = write!(out, ",{v:e}");
        }
        out.push('\n');
    }
    out
}

/// A line of a figure.
struct Line<'a> {
    label: &'a str,
    points: Vec<(f64, f64)>,
    /// The desired path / reference: dashed.
    dashed: bool,
}

fn bounds(lines: &[Line]) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for l in lines {
        for &(x, y) in &l.points {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    let pad = |a: f64, b: f64| {
        if !(a.is_finite() && b.is_finite()) {
            (0.0, 1.0)
        } else if b - a < 1e-12 {
            (a - 0.5 - a.abs() * 0.05, b + 0.5 + b.abs() * 0.05)
        } else {
            let m = 0.05 * (b - a);
            (a - m, b + m)
        }
    };
    ((x0, if x1 > x0 { x1 } else { x0 + 1.0 }), pad(y0, y1))
}

fn figure(
    title: &str,
    x_label: &str,
    y_label: &str,
    lines: &[Line],
    equal: bool,
) -> Result<String, String> {
    use plotters::prelude::*;
    let mut svg = String::new();
    {
        let size = if equal { (520, 520) } else { (640, 420) };
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let ((mut x0, mut x1), (mut y0, mut y1)) = bounds(lines);
        if equal {
            // Same scale on both axes for the traces.
            let (xs, ys) = (x1 - x0, y1 - y0);
            let s = xs.max(ys);
            let (xc, yc) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
            x0 = xc - s / 2.0;
            x1 = xc + s / 2.0;
            y0 = yc - s / 2.0;
            y1 = yc + s / 2.0;
        }
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| e.to_string())?;
        let colors = [
            RGBColor(31, 119, 180),
            RGBColor(214, 39, 40),
            RGBColor(44, 160, 44),
        ];
        for (i, l) in lines.iter().enumerate() {
            let color = if l.dashed {
                RGBColor(90, 90, 90)
            } else {
                colors[i % colors.len()]
            };
            let style = ShapeStyle {
                color: color.to_rgba(),
                filled: false,
                stroke_width: if l.dashed { 1 } else { 2 },
            };
            let pts = l.points.clone();
            if l.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 3, 4, style))
                    .map_err(|e| e.to_string())?
                    .label(l.label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            } else {
                chart
                    .draw_series(LineSeries::new(pts, style))
                    .map_err(|e| e.to_string())?
                    .label(l.label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

/// (file name, caption) of the figures of one trial, in the order written.
struct Fig {
    file: String,
    caption: String,
}

fn trial_figures(dir: &Path, t: &Trial, index: usize) -> Result<Vec<Fig>, String> {
    let tag = format!("trial{}", index + 1);
    let names = deflection_names();
    let s = &t.series;
    let mut figs = Vec::new();
    // The paper's figure numbers: trial 1 5-14, trial 2 15-30.
    let paper_no = |what: &str, i: usize| -> Option<usize> {
        match (index, what) {
            (0, "deflection") => Some(5 + i),
            (0, "tracking") => Some(9 + i),
            (0, "error") => Some(12 + i),
            (1, "deflection") => Some(15 + i),
            (1, "tracking") => Some(19 + i),
            (1, "error") => Some(22 + i),
            (1, "accel") => Some(25 + i),
            (1, "trace") => Some(28 + i),
            _ => None,
        }
    };
    let mut put =
        |what: &str, i: usize, stem: String, title: String, svg: String| -> Result<(), String> {
            let file = format!("{tag}_{stem}.svg");
            write_atomic(&dir.join(&file), svg.as_bytes())?;
            let caption = match paper_no(what, i) {
                Some(n) => format!("{title} (cf. the paper's Fig. {n})"),
                None => title,
            };
            figs.push(Fig { file, caption });
            Ok(())
        };
    // Deflections: the paper's order is link 2 vertical, link 2 horizontal, link 3 vertical,
    // link 3 horizontal = ey2, ez2, ey3, ez3 (coordinates 0, 2, 1, 3).
    let order = [
        (0usize, "link 2 vertical"),
        (2, "link 2 horizontal"),
        (1, "link 3 vertical"),
        (3, "link 3 horizontal"),
    ];
    for (i, (c, what)) in order.iter().enumerate() {
        let title = format!("{}: {what} deflection {}", t.name, names[*c]);
        let lines = [
            Line {
                label: "e",
                points: s.iter().map(|x| (x.t, x.e[*c] * 1e3)).collect(),
                dashed: false,
            },
            Line {
                label: "e_bar",
                points: s.iter().map(|x| (x.t, x.e_bar[*c] * 1e3)).collect(),
                dashed: true,
            },
        ];
        let svg = figure(
            &title,
            "t [s]",
            &format!("{} [mm]", names[*c]),
            &lines,
            false,
        )?;
        put(
            "deflection",
            i,
            format!("deflection_{}", names[*c]),
            title,
            svg,
        )?;
    }
    let axes = ["x", "y", "z"];
    for (i, ax) in axes.iter().enumerate() {
        let title = format!("{}: tracking in {ax}", t.name);
        let lines = [
            Line {
                label: "p",
                points: s.iter().map(|x| (x.t, x.p[i] * 1e2)).collect(),
                dashed: false,
            },
            Line {
                label: "p_d",
                points: s.iter().map(|x| (x.t, x.p_d[i] * 1e2)).collect(),
                dashed: true,
            },
        ];
        let svg = figure(&title, "t [s]", &format!("p_{ax} [cm]"), &lines, false)?;
        put("tracking", i, format!("tracking_{ax}"), title, svg)?;
    }
    for (i, ax) in axes.iter().enumerate() {
        let title = format!("{}: tracking error in {ax}", t.name);
        let lines = [Line {
            label: "p_d - p",
            points: s.iter().map(|x| (x.t, (x.p_d[i] - x.p[i]) * 1e3)).collect(),
            dashed: false,
        }];
        let svg = figure(
            &title,
            "t [s]",
            &format!("p_d{ax} - p_{ax} [mm]"),
            &lines,
            false,
        )?;
        put("error", i, format!("error_{ax}"), title, svg)?;
    }
    for j in 0..3 {
        let title = format!("{}: acceleration of joint {}", t.name, j + 1);
        let lines = [Line {
            label: "theta_ddot (finite difference)",
            points: s.iter().map(|x| (x.t, x.theta_ddot[j])).collect(),
            dashed: false,
        }];
        let svg = figure(
            &title,
            "t [s]",
            &format!("theta{}_ddot [rad/s^2]", j + 1),
            &lines,
            false,
        )?;
        put("accel", j, format!("accel_joint{}", j + 1), title, svg)?;
    }
    for (i, (a, b)) in [(0usize, 1usize), (0, 2), (1, 2)].iter().enumerate() {
        let plane = format!("{}-{}", axes[*a], axes[*b]);
        let title = format!("{}: trace of the tip in the {plane} plane", t.name);
        let lines = [
            Line {
                label: "p",
                points: s.iter().map(|x| (x.p[*a] * 1e2, x.p[*b] * 1e2)).collect(),
                dashed: false,
            },
            Line {
                label: "p_d",
                points: s
                    .iter()
                    .map(|x| (x.p_d[*a] * 1e2, x.p_d[*b] * 1e2))
                    .collect(),
                dashed: true,
            },
        ];
        let svg = figure(
            &title,
            &format!("p_{} [cm]", axes[*a]),
            &format!("p_{} [cm]", axes[*b]),
            &lines,
            true,
        )?;
        put(
            "trace",
            i,
            format!("trace_{}{}", axes[*a], axes[*b]),
            title,
            svg,
        )?;
    }
    Ok(figs)
}

/// The file of the payload sweep's figure in `--out`.
pub const SWEEP_FIGURE: &str = "payload_sweep.svg";

/// The payload sweep as an SVG: trial 1's rms tracking error over [1 s, T] (mm, log scale)
/// against the plant's payload, one series with the controller at
/// [`SWEEP_CONTROLLER_PAYLOAD`] and one with the controller told the truth; a run whose
/// trial 1 diverged or stopped is a cross at the top edge (and a gap in its line). None when
/// `ablations` has no sweep.
pub fn sweep_figure(ablations: &[Ablation]) -> Result<Option<String>, String> {
    use plotters::prelude::*;
    let rows = sweep_rows(ablations);
    if rows.is_empty() {
        return Ok(None);
    }
    // Per series: (payload, Some(rms) | None: unstable).
    let series = [false, true].map(|told| {
        let label = if told {
            "controller told the truth".to_string()
        } else {
            format!("controller believes {SWEEP_CONTROLLER_PAYLOAD:.2} kg")
        };
        let pts: Vec<(f64, Option<f64>)> = rows
            .iter()
            .filter_map(|(m, fixed, t)| {
                let a = if told { t } else { fixed };
                let trial = a.as_ref()?.trials.first()?;
                Some((
                    *m,
                    trial
                        .metrics
                        .as_ref()
                        .map(|x| x.rms_error_mm)
                        .filter(|x| x.is_finite() && *x > 0.0),
                ))
            })
            .collect();
        (label, pts)
    });
    let finite: Vec<f64> = series
        .iter()
        .flat_map(|(_, p)| p.iter().filter_map(|x| x.1))
        .collect();
    let (lo, hi) = if finite.is_empty() {
        (1.0, 100.0)
    } else {
        (
            finite.iter().copied().fold(f64::INFINITY, f64::min),
            finite.iter().copied().fold(0.0, f64::max),
        )
    };
    // Room below the smallest value for the legend, and above the largest for the unstable
    // markers.
    let (y0, y1) = (lo / 6.0, (hi * 6.0).max(lo * 20.0));
    // Labels at 1, 2, 5 times the powers of ten in range.
    let keys: Vec<f64> = (-3..=5)
        .flat_map(|k| [1.0, 2.0, 5.0].map(|f| f * 10f64.powi(k)))
        .filter(|y| (y0..=y1).contains(y))
        .collect();
    let x0 = rows[0].0 - 0.03;
    let x1 = rows[rows.len() - 1].0 + 0.03;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 460)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Payload sweep: trial 1 rms tracking error vs the plant's payload",
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale().with_key_points(keys))
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("plant payload mp [kg]")
            .y_desc("rms |p_d - p| over [1 s, T] [mm] (log)")
            .x_label_formatter(&|x| format!("{x:.2}"))
            .y_label_formatter(&|y| {
                let s = format!("{y:.3}");
                s.trim_end_matches('0').trim_end_matches('.').to_string()
            })
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| e.to_string())?;
        let colors = [RGBColor(214, 39, 40), RGBColor(31, 119, 180)];
        for (i, (label, pts)) in series.iter().enumerate() {
            let color = colors[i];
            let style = ShapeStyle {
                color: color.to_rgba(),
                filled: false,
                stroke_width: 2,
            };
            // Lines through consecutive stable runs only: an unstable run is a gap.
            let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            for &(m, r) in pts {
                match r {
                    Some(r) => segments.last_mut().expect("a segment").push((m, r)),
                    None => segments.push(Vec::new()),
                }
            }
            for seg in segments.iter().filter(|s| s.len() > 1) {
                chart
                    .draw_series(LineSeries::new(seg.clone(), style))
                    .map_err(|e| e.to_string())?;
            }
            chart
                .draw_series(
                    pts.iter()
                        .filter_map(|&(m, r)| r.map(|r| Circle::new((m, r), 3, style.filled()))),
                )
                .map_err(|e| e.to_string())?
                .label(label.as_str())
                .legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (20, 0)], style)
                        + Circle::new((10, 0), 3, style.filled())
                });
            // Unstable runs: crosses near the top edge (the two series a little apart).
            let y_mark = y1 / if i == 0 { 1.35 } else { 1.9 };
            let unstable: Vec<(f64, f64)> = pts
                .iter()
                .filter(|(_, r)| r.is_none())
                .map(|&(m, _)| (m, y_mark))
                .collect();
            if !unstable.is_empty() {
                chart
                    .draw_series(unstable.iter().map(|&p| Cross::new(p, 5, style)))
                    .map_err(|e| e.to_string())?
                    .label(format!("{label}: trial 1 diverged or stopped (top edge)"))
                    .legend(move |(x, y)| Cross::new((x + 10, y), 5, style));
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(Some(svg))
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// Write per-trial CSV, the SVG figures and `index.html` into `dir`.
pub fn write_outputs(
    dir: &Path,
    opts: &Options,
    trials: &[Trial],
    ablations: &[Ablation],
) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut written = Vec::new();
    let mut sections = String::new();
    for (i, t) in trials.iter().enumerate() {
        if t.series.is_empty() {
            continue;
        }
        let file = format!("trial{}.csv", i + 1);
        let path = dir.join(&file);
        write_atomic(&path, csv(t).as_bytes())?;
        written.push(path);
        let figs = trial_figures(dir, t, i)?;
        let _ = writeln!(
            sections,
            "<h2>{}</h2>\n<p>Time series: <a href=\"{file}\">{file}</a></p>\n<div class=\"figs\">",
            html_escape(&t.name)
        );
        for f in &figs {
            let _ = writeln!(
                sections,
                "<figure><img src=\"{}\" alt=\"{}\"><figcaption>{}</figcaption></figure>",
                f.file,
                html_escape(&f.caption),
                html_escape(&f.caption)
            );
            written.push(dir.join(&f.file));
        }
        sections.push_str("</div>\n");
    }
    let mut html = String::new();
    let _ = write!(
        html,
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>FLEBOT II simulation</title>\n\
         <style>body{{font-family:sans-serif;margin:2em}} pre{{background:#f6f6f6;padding:1em;overflow-x:auto}} \
         .figs{{display:flex;flex-wrap:wrap;gap:8px}} figure{{margin:0;width:640px}} img{{width:640px}} \
         figcaption{{font-size:0.85em;color:#444}}</style></head><body>\n\
         <h1>FLEBOT II closed-loop simulation</h1>\n<p>{}</p>\n<h2>Results</h2>\n<pre>{}</pre>\n",
        html_escape(&opts.describe()),
        html_escape(&trials_table(opts, trials))
    );
    if !ablations.is_empty() {
        let _ = write!(
            html,
            "<h2>Ablations</h2>\n<pre>{}</pre>\n",
            html_escape(&ablations_table(ablations))
        );
    }
    if let Some(svg) = sweep_figure(ablations)? {
        let path = dir.join(SWEEP_FIGURE);
        write_atomic(&path, svg.as_bytes())?;
        written.push(path);
        let caption = format!(
            "Trial 1's rms tracking error over [1 s, T] against the plant's payload: the \
             controller believing {SWEEP_CONTROLLER_PAYLOAD:.2} kg, and told the truth; a cross \
             at the top edge is a run whose trial 1 diverged or stopped"
        );
        let _ = write!(
            html,
            "<h2>Payload sweep</h2>\n<div class=\"figs\"><figure style=\"width:720px\">\
             <img src=\"{SWEEP_FIGURE}\" alt=\"{c}\" style=\"width:720px\">\
             <figcaption>{c}</figcaption></figure></div>\n<pre>{}</pre>\n",
            html_escape(&sweep_table(ablations)),
            c = html_escape(&caption)
        );
    }
    html.push_str(&sections);
    html.push_str("</body></html>\n");
    let index = dir.join("index.html");
    write_atomic(&index, html.as_bytes())?;
    written.push(index);
    Ok(written)
}
