//! `flebot simulate --sweep`: the robustness map. A grid of plants and sampling periods (the
//! experiment's `[sweep]`: plant payload × plant stiffness error × sensor noise × Ts) × control
//! law, each point both trials of the experiment, the controller believing the experiment's
//! controller payload and the model's stiffness and running at the point's Ts. The points run
//! in parallel on a rayon pool (the feature `parallel`); each one is a plain [`run_arm`] of its own [`Options`]
//! ([`point_options`]), so the results do not depend on the number of threads.

use flebot_model_spec::experiment::Sweep;
use flebot_runtime::ControlModel;
use nalgebra::{Const, DimMin};

use crate::run::{run_arm, Trial};
use crate::{Law, Options, Setup};

/// One point of the grid.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridPoint {
    pub law: Law,
    /// The plant's payload, kg.
    pub plant_payload: f64,
    /// The plant's relative stiffness error.
    pub stiffness_error: f64,
    /// Sensor noise, multiple of the experiment's `[noise]` levels (0: exact sensors).
    pub noise: f64,
    /// Sampling period, multiple of the arm's Ts.
    pub ts_factor: f64,
}

/// What one trial of a point gave.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialOutcome {
    /// p_d(T) − p(T) per task-space axis, mm (None: the trial did not reach its end).
    pub final_error_mm: Option<Vec<f64>>,
    /// RMS of |p_d − p| over [1 s, T], mm.
    pub rms_error_mm: Option<f64>,
    /// The observed full law's stiffness scale at the trial's end and whether it was
    /// identifiable (issue 29; None for the other laws).
    pub stiffness_estimate: Option<(f64, bool)>,
    /// A pose task's orientation error `log(R_d(T) R(T)ᵀ)` per axis, mrad (None: a point
    /// task, or the trial did not reach its end).
    pub final_error_mrad: Option<Vec<f64>>,
}

/// The outcome of one grid point.
#[derive(Clone, Debug, PartialEq)]
pub struct PointResult {
    pub point: GridPoint,
    /// The point's sampling period, s.
    pub ts: f64,
    /// Every trial reached its end.
    pub stable: bool,
    /// Why not: the first failed trial, when, and why (or why the run could not start).
    pub failure: Option<String>,
    pub trials: Vec<TrialOutcome>,
    /// max over the trials of |p_d(T) − p(T)| per axis, mm (None: not stable).
    pub final_error_mm: Option<Vec<f64>>,
    /// The largest of those, mm.
    pub final_error_max_mm: Option<f64>,
    /// The largest of the trials' RMS errors, mm.
    pub rms_error_max_mm: Option<f64>,
    /// A pose task's: max over the trials of the orientation error at T per axis, mrad, and
    /// the largest of those (None: a point task, or not stable).
    pub final_error_mrad: Option<Vec<f64>>,
    pub final_error_max_mrad: Option<f64>,
}

/// The robustness map: its axes and every point's outcome, in [`grid`] order.
#[derive(Clone, Debug, PartialEq)]
pub struct RobustnessMap {
    pub axes: Sweep,
    pub laws: Vec<Law>,
    /// The arm's sampling period, s (the unit of `ts_factor`).
    pub ts_arm: f64,
    /// What the controller believes, kg.
    pub controller_payload: f64,
    /// The experiment's trials, each point's.
    pub trials: usize,
    pub points: Vec<PointResult>,
}

impl RobustnessMap {
    /// Every trial of a point reaching its end, in words (the stability figure's legend).
    pub fn all_reached(&self) -> &'static str {
        match self.trials {
            1 => "the trial reached its end",
            2 => "both trials reached their end",
            _ => "every trial reached its end",
        }
    }

    /// The trials a figure's maximum is over: `trial 1`, `trials 1 and 2`, `trials 1 to n`.
    pub fn trials_named(&self) -> String {
        match self.trials {
            1 => "trial 1".into(),
            2 => "trials 1 and 2".into(),
            n => format!("trials 1 to {n}"),
        }
    }

    /// The point of `law` at the given axis indices (payload, stiffness, noise, Ts).
    pub fn at(&self, law: Law, ip: usize, is: usize, inz: usize, its: usize) -> &PointResult {
        let a = &self.axes;
        let il = self.laws.iter().position(|l| *l == law).unwrap_or(0);
        let k = (((il * a.noise.len() + inz) * a.ts_factor.len() + its) * a.stiffness_error.len()
            + is)
            * a.payload.len()
            + ip;
        &self.points[k]
    }
}

/// The experiment's `[sweep]`, or an error saying it has none.
pub fn axes(setup: &Setup) -> Result<&Sweep, String> {
    setup.experiment.sweep.as_ref().ok_or_else(|| {
        format!(
            "--sweep: the experiment {} has no [sweep] section (its grid of plant payloads, \
             stiffness errors, noise levels and sampling periods; README \"Robustness map\")",
            setup.experiment.source.name
        )
    })
}

/// The grid, laws outermost, then noise, Ts, stiffness error, payload (innermost).
pub fn grid(axes: &Sweep, laws: &[Law]) -> Vec<GridPoint> {
    let mut out = Vec::with_capacity(axes.points() * laws.len());
    for &law in laws {
        for &noise in &axes.noise {
            for &ts_factor in &axes.ts_factor {
                for &stiffness_error in &axes.stiffness_error {
                    for &plant_payload in &axes.payload {
                        out.push(GridPoint {
                            law,
                            plant_payload,
                            stiffness_error,
                            noise,
                            ts_factor,
                        });
                    }
                }
            }
        }
    }
    out
}

/// The options of one point: `base` (the flags: T, hold, integrator, seed, the controller's
/// payload, …) with the point's law, plant payload, stiffness error, noise and Ts, nothing
/// recorded.
pub fn point_options(setup: &Setup, base: &Options, p: &GridPoint) -> Options {
    let noise = setup
        .noise()
        .filter(|_| p.noise > 0.0)
        .map(|n| flebot_runtime::plant::Noise {
            theta: n.theta * p.noise,
            e: n.e * p.noise,
            theta_dot: n.theta_dot * p.noise,
        });
    Options {
        law: p.law,
        plant_payload: p.plant_payload,
        stiffness_error: p.stiffness_error,
        noise,
        ts: setup.ts * p.ts_factor,
        record: false,
        ..base.clone()
    }
}

/// What a point's trials gave.
pub fn outcome<const NR: usize, const NF: usize>(
    p: GridPoint,
    ts: f64,
    run: Result<Vec<Trial<NR, NF>>, String>,
) -> PointResult {
    let trials = match run {
        Ok(t) => t,
        Err(e) => return not_started(p, ts, &e),
    };
    let outcomes: Vec<TrialOutcome> = trials
        .iter()
        .map(|t| TrialOutcome {
            final_error_mm: t.metrics.as_ref().map(|m| m.final_error_mm.to_vec()),
            rms_error_mm: t.metrics.as_ref().map(|m| m.rms_error_mm),
            stiffness_estimate: t.stiffness_estimate,
            final_error_mrad: None,
        })
        .collect();
    let stable = trials.iter().all(|t| t.stable && t.metrics.is_some());
    let failure = trials.iter().find(|t| !t.stable).map(|t| match &t.failure {
        Some((time, why)) => format!("{} at {time:.3} s: {why}", t.name),
        None => format!("{}: failed", t.name),
    });
    aggregate(p, ts, outcomes, stable, failure, NR)
}

/// A point's result from its trials' outcomes (`m` task-space axes of position): the largest
/// final errors per axis and RMS error over the trials, and a pose task's orientation errors.
pub(crate) fn aggregate(
    p: GridPoint,
    ts: f64,
    outcomes: Vec<TrialOutcome>,
    stable: bool,
    failure: Option<String>,
    m: usize,
) -> PointResult {
    let (mut fe, mut rms) = (vec![0.0f64; m], 0.0f64);
    let mut fo: Option<Vec<f64>> = None;
    for o in &outcomes {
        if let (Some(f), Some(r)) = (&o.final_error_mm, o.rms_error_mm) {
            for (m, x) in fe.iter_mut().zip(f) {
                *m = m.max(x.abs());
            }
            rms = rms.max(r);
        }
        if let Some(f) = &o.final_error_mrad {
            let acc = fo.get_or_insert_with(|| vec![0.0; f.len()]);
            for (m, x) in acc.iter_mut().zip(f) {
                *m = m.max(x.abs());
            }
        }
    }
    let max = fe.iter().fold(0.0f64, |m, x| m.max(*x));
    let max_mrad = fo.as_ref().map(|f| f.iter().fold(0.0f64, |m, x| m.max(*x)));
    PointResult {
        point: p,
        ts,
        stable,
        failure,
        trials: outcomes,
        final_error_mm: stable.then_some(fe),
        final_error_max_mm: stable.then_some(max),
        rms_error_max_mm: stable.then_some(rms),
        final_error_mrad: fo.filter(|_| stable),
        final_error_max_mrad: max_mrad.filter(|_| stable),
    }
}

/// A point that did not start.
pub(crate) fn not_started(p: GridPoint, ts: f64, e: &str) -> PointResult {
    PointResult {
        point: p,
        ts,
        stable: false,
        failure: Some(format!("did not start: {e}")),
        trials: Vec::new(),
        final_error_mm: None,
        final_error_max_mm: None,
        rms_error_max_mm: None,
        final_error_mrad: None,
        final_error_max_mrad: None,
    }
}

/// The robustness map of the arm `A` around `base`, on `jobs` threads (None: all cores),
/// `done` called after each point (from the worker threads). Every point's options are
/// checked before any runs; a point whose run cannot start (e.g. no static equilibrium for
/// its plant) is an unstable point with the reason.
pub fn sweep_arm<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    base: &Options,
    laws: &[Law],
    jobs: Option<usize>,
    done: &(dyn Fn() + Sync),
) -> Result<RobustnessMap, String>
where
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    let axes = axes(setup)?;
    let controller_payload = setup
        .experiment
        .payload
        .as_ref()
        .map(|_| base.controller_payload)
        .ok_or("--sweep: the experiment has no [payload] section")?;
    let points = grid(axes, laws);
    let opts: Vec<Options> = points
        .iter()
        .map(|p| point_options(setup, base, p))
        .collect();
    for (p, o) in points.iter().zip(&opts) {
        o.validate::<A, NR, NF>(setup).map_err(|e| {
            format!(
                "--sweep: the point (payload {} kg, stiffness error {}, noise x{}, Ts x{}): {e}",
                p.plant_payload, p.stiffness_error, p.noise, p.ts_factor
            )
        })?;
    }
    // The path at every point's ticks (a few Ts, each checked once): a path that is not
    // finite at one is the experiment's error, not an unstable point.
    for o in &opts {
        setup.check_path_at_ticks(o.t_motion, o.ts)?;
    }
    if let Some(n) = jobs.filter(|n| !(1..=crate::work::MAX_JOBS).contains(n)) {
        return Err(format!(
            "--jobs {n}: between 1 and {} threads (more than the machine's cores gain nothing)",
            crate::work::MAX_JOBS
        ));
    }
    let run = |p: &GridPoint, o: &Options| {
        let r = outcome(*p, o.ts, run_arm::<A, NR, NF>(setup, o));
        done();
        r
    };
    let results = run_points(&points, &opts, jobs, &run)?;
    Ok(RobustnessMap {
        axes: axes.clone(),
        laws: laws.to_vec(),
        ts_arm: setup.ts,
        controller_payload,
        trials: setup.experiment.trials,
        points: results,
    })
}

/// Every grid point's `run`, on `jobs` threads with the feature `parallel` (None: all
/// cores), in grid order.
pub(crate) fn run_points(
    points: &[GridPoint],
    opts: &[Options],
    jobs: Option<usize>,
    run: &(dyn Fn(&GridPoint, &Options) -> PointResult + Sync),
) -> Result<Vec<PointResult>, String> {
    #[cfg(feature = "parallel")]
    let results: Vec<PointResult> = {
        use rayon::prelude::*;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(jobs.unwrap_or(0))
            .build()
            .map_err(|e| format!("--jobs: cannot start the thread pool: {e}"))?;
        pool.install(|| {
            points
                .par_iter()
                .zip(opts.par_iter())
                .map(|(p, o)| run(p, o))
                .collect()
        })
    };
    // Without the feature `parallel`: one point after the other (the results are the same).
    #[cfg(not(feature = "parallel"))]
    let results: Vec<PointResult> = {
        let _ = jobs;
        points
            .iter()
            .zip(opts.iter())
            .map(|(p, o)| run(p, o))
            .collect()
    };
    Ok(results)
}

/// One law's figures over the map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LawSummary {
    pub law: Law,
    pub points: usize,
    pub stable: usize,
    /// The worst and the median final error over the stable points, mm.
    pub worst_mm: Option<f64>,
    pub median_mm: Option<f64>,
}

/// Per law: points, stable points, worst and median final error.
pub fn summary(map: &RobustnessMap) -> Vec<LawSummary> {
    map.laws
        .iter()
        .map(|&law| {
            let pts: Vec<&PointResult> = map.points.iter().filter(|r| r.point.law == law).collect();
            let mut fe: Vec<f64> = pts.iter().filter_map(|r| r.final_error_max_mm).collect();
            fe.sort_by(f64::total_cmp);
            let median = (!fe.is_empty()).then(|| {
                let n = fe.len();
                if n % 2 == 1 {
                    fe[n / 2]
                } else {
                    0.5 * (fe[n / 2 - 1] + fe[n / 2])
                }
            });
            LawSummary {
                law,
                points: pts.len(),
                stable: fe.len(),
                worst_mm: fe.last().copied(),
                median_mm: median,
            }
        })
        .collect()
}

fn fmt_mm(x: Option<f64>) -> String {
    x.map_or("-".into(), |x| format!("{x:.2}"))
}

/// The summary as text: what varies, then per law the fraction stable and the worst and
/// median final error; then the stable count per law, noise and Ts.
pub fn map_table(setup: &Setup, map: &RobustnessMap) -> String {
    use std::fmt::Write as _;
    let a = &map.axes;
    let list = |v: &[f64], f: &dyn Fn(f64) -> String| -> String {
        v.iter().map(|x| f(*x)).collect::<Vec<_>>().join(", ")
    };
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Robustness map of {} ({} points per law, each {}; the controller believes {} kg, \
         the nominal stiffness and the point's Ts)",
        setup.experiment.name,
        a.points(),
        match map.trials {
            1 => "trial 1 alone".to_string(),
            2 => "trial 1 and trial 2".to_string(),
            n => format!("trials 1 to {n}"),
        },
        map.controller_payload
    );
    let _ = writeln!(
        out,
        "  plant payload, kg:    {}\n  stiffness error, %:   {}\n  sensor noise, x [noise]: {}\n  Ts, ms:               {}",
        list(&a.payload, &|x| format!("{x}")),
        list(&a.stiffness_error, &|x| format!("{:+}", x * 100.0)),
        list(&a.noise, &|x| format!("{x}")),
        list(&a.ts_factor, &|x| format!("{}", x * map.ts_arm * 1e3)),
    );
    let _ = writeln!(
        out,
        "\n{:<8} {:>8} {:>9} {:>22} {:>22}",
        "law", "points", "stable", "worst final error, mm", "median final error, mm"
    );
    for s in summary(map) {
        let _ = writeln!(
            out,
            "{:<8} {:>8} {:>8.1}% {:>22} {:>22}",
            s.law.name(),
            s.points,
            100.0 * s.stable as f64 / s.points.max(1) as f64,
            fmt_mm(s.worst_mm),
            fmt_mm(s.median_mm)
        );
    }
    let _ = writeln!(
        out,
        "(final error: max over both trials and the axes of |p_d(T) - p(T)|, stable points only)"
    );
    let _ = writeln!(out, "\nStable points per noise and Ts (of {} each):", {
        a.payload.len() * a.stiffness_error.len()
    });
    for &law in &map.laws {
        for (inz, nz) in a.noise.iter().enumerate() {
            let cells: Vec<String> = (0..a.ts_factor.len())
                .map(|its| {
                    let n = (0..a.stiffness_error.len())
                        .flat_map(|is| (0..a.payload.len()).map(move |ip| (ip, is)))
                        .filter(|&(ip, is)| map.at(law, ip, is, inz, its).stable)
                        .count();
                    format!("Ts {} ms: {n:>3}", a.ts_factor[its] * map.ts_arm * 1e3)
                })
                .collect();
            let _ = writeln!(
                out,
                "  {:<6} noise x{nz:<4} {}",
                law.name(),
                cells.join("   ")
            );
        }
    }
    out
}

/// The map as JSON: the axes, the summary and every point.
pub fn map_json(map: &RobustnessMap) -> serde_json::Value {
    use serde_json::json;
    let r = |x: f64, d: i32| {
        let f = 10f64.powi(d);
        (x * f).round() / f
    };
    let a = &map.axes;
    json!({
        "axes": {
            "plant_payload_kg": a.payload,
            "stiffness_error": a.stiffness_error,
            "noise_factor": a.noise,
            "ts_factor": a.ts_factor,
            "ts_arm_s": map.ts_arm,
            "laws": map.laws.iter().map(|l| l.name()).collect::<Vec<_>>(),
        },
        "controller_payload_kg": map.controller_payload,
        "summary": summary(map).iter().map(|s| json!({
            "law": s.law.name(),
            "points": s.points,
            "stable": s.stable,
            "worst_final_error_mm": s.worst_mm.map(|x| r(x, 4)),
            "median_final_error_mm": s.median_mm.map(|x| r(x, 4)),
        })).collect::<Vec<_>>(),
        "points": map.points.iter().map(point_json).collect::<Vec<_>>(),
    })
}

/// One point of the map as JSON (a pose task's orientation figures beside the position's).
fn point_json(p: &PointResult) -> serde_json::Value {
    use serde_json::json;
    let r = |x: f64, d: i32| {
        let f = 10f64.powi(d);
        (x * f).round() / f
    };
    let v = |x: &Option<Vec<f64>>| {
        x.as_ref()
            .map(|v| v.iter().map(|x| r(*x, 4)).collect::<Vec<_>>())
    };
    let mut o = json!({
        "law": p.point.law.name(),
        "plant_payload_kg": p.point.plant_payload,
        "stiffness_error": p.point.stiffness_error,
        "noise_factor": p.point.noise,
        "ts_factor": p.point.ts_factor,
        "ts_s": p.ts,
        "stable": p.stable,
        "failure": p.failure,
        "final_error_mm": v(&p.final_error_mm),
        "final_error_max_mm": p.final_error_max_mm.map(|x| r(x, 4)),
        "rms_error_max_mm": p.rms_error_max_mm.map(|x| r(x, 4)),
        "trials": p.trials.iter().map(|t| {
            let mut o = json!({
                "final_error_mm": v(&t.final_error_mm),
                "rms_error_mm": t.rms_error_mm.map(|x| r(x, 4)),
            });
            if let (Some((est, id)), Some(m)) = (t.stiffness_estimate, o.as_object_mut()) {
                m.insert("stiffness_scale_estimate".into(), r(est, 5).into());
                m.insert("stiffness_identifiable".into(), id.into());
            }
            if let (Some(_), Some(m)) = (&t.final_error_mrad, o.as_object_mut()) {
                m.insert("final_error_mrad".into(), json!(v(&t.final_error_mrad)));
            }
            o
        }).collect::<Vec<_>>(),
    });
    if let (Some(_), Some(m)) = (&p.final_error_mrad, o.as_object_mut()) {
        m.insert("final_error_mrad".into(), json!(v(&p.final_error_mrad)));
        m.insert(
            "final_error_max_mrad".into(),
            json!(p.final_error_max_mrad.map(|x| r(x, 4))),
        );
    }
    o
}
