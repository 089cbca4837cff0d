//! The run loop: the composite controller on the arm's generated model driving the simulated
//! arm, tick by tick along the experiment's desired path, trial after trial.

use flebot_runtime::controller::{Controller, FullLaw, Law, PaperLaw, Reference, SettingsBuilder};
use flebot_runtime::plant::{holding_voltage_with, static_equilibrium_with, Plant};
use flebot_runtime::ControlModel;
use nalgebra::SVector;
use nalgebra::{Const, DimMin};

use crate::metrics::{metrics, Metrics};
use crate::options::model_with_payload;
use crate::series::Sample;
use crate::{Options, Setup};

/// The outcome of one trial.
#[derive(Clone, Debug, PartialEq)]
pub struct Trial<const NR: usize, const NF: usize> {
    pub name: String,
    pub t_motion: f64,
    pub stable: bool,
    /// (time, reason) of a divergence or controller error.
    pub failure: Option<(f64, String)>,
    /// The state it started from.
    pub theta0: SVector<f64, NR>,
    pub e0: SVector<f64, NF>,
    pub p0: SVector<f64, NR>,
    /// None when the trial did not reach its end.
    pub metrics: Option<Metrics<NR, NF>>,
    /// Time series (when recorded).
    pub series: Vec<Sample<NR, NF>>,
    /// The controller's payload estimate at the trial's end (the full law's), kg.
    pub payload_estimate: Option<f64>,
    /// The observed full law's stiffness scale at the trial's end (1 + the plant's stiffness
    /// error when learnt exactly) and whether it was identifiable (issue 29).
    pub stiffness_estimate: Option<(f64, bool)>,
}

/// The experiment's trials on the arm `A` with `opts`: trial 1 from rest in static
/// equilibrium at the start point, each next one from the state (plant and controller) in which
/// the previous one ends.
pub fn run_arm<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    opts: &Options,
) -> Result<Vec<Trial<NR, NF>>, String>
where
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    opts.validate::<A, NR, NF>(setup)?;
    setup.check_path_at_ticks(opts.t_motion, opts.ts)?;
    let model = model_with_payload::<A, NR, NF>(setup, opts.plant_payload)
        .map_err(|e| format!("--plant-payload: {e}"))?;
    let exp = &setup.experiment;
    // The plant's own equilibrium (its payload and its stiffness).
    let start = static_equilibrium_with(
        &model,
        opts.stiffness_error,
        &SVector::from_column_slice(&exp.start.tip),
        &SVector::from_column_slice(&exp.start.guess),
    )
    .map_err(|e| match &exp.payload {
        Some(p) => format!(
            "trial 1 start (the plant's {} = {}, --plant-payload; its stiffness error {}): {e}",
            p.parameter, opts.plant_payload, opts.stiffness_error
        ),
        None => format!("trial 1 start: {e}"),
    })?;
    let settings = opts.plant_settings::<A, NR, NF>();
    let mut plant = Plant::with_model(model, start, settings).map_err(|e| e.to_string())?;
    let mut ctl = controller::<A, NR, NF>(setup, opts)?;
    if !opts.cold_start {
        // The integrators hold the plant's own static equilibrium (with the plant's payload).
        let v = holding_voltage_with(plant.model(), opts.stiffness_error, &start.theta, &start.e)
            .map_err(|e| e.to_string())?;
        ctl.hold_at(&start.theta, &start.e, &v)
            .map_err(|e| format!("trial 1 start: {e}"))?;
    }
    let mut trials: Vec<Trial<NR, NF>> = Vec::with_capacity(exp.trials);
    for k in 1..=exp.trials {
        let name = format!("trial {k}");
        let failed = trials.iter().find(|t| !t.stable).map(|t| t.name.clone());
        trials.push(match failed {
            Some(f) => not_run(name, opts, &format!("not run: {f} failed")),
            // The same plant (state, gauge filter, noise generator) and the same controller
            // state (integrators) as the previous trial's end.
            None => run_trial(setup, &name, &mut plant, &mut ctl, opts),
        });
    }
    Ok(trials)
}

fn not_run<const NR: usize, const NF: usize>(
    name: String,
    opts: &Options,
    why: &str,
) -> Trial<NR, NF> {
    Trial {
        name,
        t_motion: opts.t_motion,
        stable: false,
        failure: Some((0.0, why.into())),
        theta0: SVector::from_element(f64::NAN),
        e0: SVector::from_element(f64::NAN),
        p0: SVector::from_element(f64::NAN),
        metrics: None,
        series: Vec::new(),
        payload_estimate: None,
        stiffness_estimate: None,
    }
}

fn controller<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    opts: &Options,
) -> Result<Controller<A, NR, NF>, String>
where
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    let law = match (opts.vibration, opts.law) {
        (false, _) => Law::Pi,
        (true, crate::Law::Paper) => Law::Paper(PaperLaw {
            poles: poles_at::<A, NR, NF>(opts.ts),
            gains: opts.gains,
            ebar: opts.ebar,
        }),
        (true, crate::Law::Full) => Law::Full(FullLaw {
            // Given at the arm's Ts; the same continuous-time decay at the run's.
            radius: if opts.ts == A::TS {
                opts.full_radius
            } else {
                opts.full_radius.powf(opts.ts / A::TS)
            },
            ebar: opts.ebar,
        }),
        (true, crate::Law::Observed) => {
            Law::Observed(crate::senses::observed_law::<A, NR, NF>(setup, opts))
        }
    };
    let mut b = SettingsBuilder::<A, NR, NF>::default().ts(opts.ts).law(law);
    if opts.law.is_full() {
        b = b.catch_up(opts.catch_up);
    }
    let settings = b
        .max_deflection(setup.experiment.metrics.divergence)
        .build()
        .map_err(|e| format!("controller settings: {} ({e})", e.setting()))?;
    let model = model_with_payload::<A, NR, NF>(setup, opts.controller_payload)
        .map_err(|e| format!("--controller-payload: {e}"))?;
    let mut ctl = Controller::with_model(model, settings);
    if opts.law == crate::Law::Observed {
        crate::senses::attach::<A, NR, NF>(setup, opts, &mut ctl)?;
        return Ok(ctl);
    }
    if opts.law == crate::Law::Full {
        ctl.set_estimator(crate::options::payload_estimator(
            setup,
            opts,
            settings.ts,
            ctl.model(),
        )?);
    }
    Ok(ctl)
}

/// The spec's closed-loop poles (z-plane, designed at the arm's Ts) for a controller at `ts`:
/// `z^(ts / Ts)`, the same continuous-time poles `ln z / Ts` (the spec's own at `ts = Ts`).
fn poles_at<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(ts: f64) -> [[f64; 2]; NF] {
    if ts == A::TS {
        return A::POLES;
    }
    let r = ts / A::TS;
    A::POLES.map(|[a, b]| {
        let (m, phi) = (a.hypot(b).powf(r), b.atan2(a) * r);
        [m * phi.cos(), m * phi.sin()]
    })
}

/// The desired path at `t` as the controller's reference.
fn reference<const NR: usize>(setup: &Setup, t: f64, t_motion: f64) -> Reference<NR> {
    let d = setup.path.at(t, t_motion);
    Reference {
        p: SVector::from_column_slice(&d.p),
        p_dot: SVector::from_column_slice(&d.p_dot),
        p_ddot: SVector::from_column_slice(&d.p_ddot),
    }
}

fn run_trial<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    name: &str,
    plant: &mut Plant<A, NR, NF>,
    ctl: &mut Controller<A, NR, NF>,
    opts: &Options,
) -> Trial<NR, NF>
where
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    let ts = opts.ts;
    let max_deflection = setup.experiment.metrics.divergence;
    let n_total = ((opts.t_motion + opts.hold) / ts).round() as usize;
    let start = *plant.state();
    plant.set_time(0.0);
    ctl.begin_motion();
    let mut series: Vec<Sample<NR, NF>> = Vec::with_capacity(n_total + 1);
    let mut failure = None;
    let mut last_ebar = SVector::zeros();
    let mut last_v = SVector::zeros();
    for k in 0..=n_total {
        let t = k as f64 * ts;
        let r = reference::<NR>(setup, t, opts.t_motion);
        let st = *plant.state();
        let mut sample = Sample {
            t,
            p: plant.tip(),
            p_d: r.p,
            e: st.e,
            e_bar: last_ebar,
            theta: st.theta,
            theta_dot: st.theta_dot,
            theta_ddot: SVector::zeros(),
            v_ref: last_v,
        };
        if k == n_total {
            // The end state: no tick (the next trial's first tick is at this instant).
            series.push(sample);
            break;
        }
        let m = plant.measure();
        let cmd = match ctl.tick(&m, &r) {
            Ok(c) => c,
            Err(e) => {
                failure = Some((t, format!("controller: {e}")));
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
        if let Some(i) = s.e.iter().position(|x| x.abs() > max_deflection) {
            failure = Some((
                t + ts,
                format!(
                    "deflection e[{i}] = {:.4} m beyond {max_deflection} m",
                    s.e[i]
                ),
            ));
            break;
        }
    }
    joint_accelerations(&mut series);
    let metrics = failure
        .is_none()
        .then(|| metrics(&series, opts.t_motion, setup.experiment.metrics.band));
    let mut p0 = SVector::zeros();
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
        payload_estimate: ctl.estimator().map(|e| e.estimate()),
        stiffness_estimate: ctl
            .stiffness_estimator()
            .map(|s| (s.estimate(), s.identifiable())),
    }
}

/// Joint accelerations by central differences of the tachometer-free θ̇.
fn joint_accelerations<const NR: usize, const NF: usize>(series: &mut [Sample<NR, NF>]) {
    let n = series.len();
    for k in 0..n {
        let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
        if b > a {
            series[k].theta_ddot =
                (series[b].theta_dot - series[a].theta_dot) / (series[b].t - series[a].t);
        }
    }
}
