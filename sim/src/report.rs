//! The results as JSON and as text tables, beside the figures the paper reports.

use std::fmt::Write as _;

use serde_json::{json, Value};

use crate::metrics::Metrics;
use crate::run::Trial;
use crate::suite::Ablation;
use crate::{Options, Setup};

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
pub fn trial_json<const NR: usize, const NF: usize>(t: &Trial<NR, NF>) -> Value {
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
    let mut put = |key: &str, f: &dyn Fn(&Metrics<NR, NF>) -> Value| {
        map.insert(key.into(), m.map_or(Value::Null, f));
    };
    put("final_error_mm", &|m| arr(&m.final_error_mm, 3));
    put("convergence_time_s", &|m| {
        m.convergence_time_s.map_or(Value::Null, |x| round(x, 4))
    });
    put("rms_error_mm", &|m| round(m.rms_error_mm, 3));
    put("max_error_mm", &|m| round(m.max_error_mm, 3));
    put("peak_deflection_mm", &|m| arr(&m.peak_deflection_mm, 3));
    put("residual_vibration_mm", &|m| {
        m.residual_vibration_mm
            .as_ref()
            .map_or(Value::Null, |r| arr(r, 4))
    });
    put("max_vref_V", &|m| arr(&m.max_vref_v, 3));
    if let Some(est) = t.payload_estimate {
        map.insert("payload_estimate_kg".into(), round(est, 5));
    }
    if let Some((est, identifiable)) = t.stiffness_estimate {
        map.insert("stiffness_scale_estimate".into(), round(est, 5));
        map.insert("stiffness_identifiable".into(), identifiable.into());
    }
    o
}

/// What the paper reports, as JSON: `{"final_error_mm": {"trial 1": …}, "convergence_time_s":
/// {…}}`.
fn paper_json(setup: &Setup) -> Value {
    let mut fe = serde_json::Map::new();
    let mut ct = serde_json::Map::new();
    for (i, p) in setup.experiment.paper.iter().enumerate() {
        let name = format!("trial {}", i + 1);
        if let Some(f) = &p.final_error_mm {
            fe.insert(name.clone(), json!(f));
        }
        if let Some(c) = p.convergence_time_s {
            ct.insert(name, json!(c));
        }
    }
    json!({"final_error_mm": fe, "convergence_time_s": ct})
}

/// The whole report as JSON: `{"options", "deflections", "paper", "trials", "ablations"}`.
pub fn report_json<const NR: usize, const NF: usize>(
    setup: &Setup,
    opts: &Options,
    trials: &[Trial<NR, NF>],
    ablations: &[Ablation<NR, NF>],
) -> Value {
    json!({
        "options": opts.describe(setup),
        "deflections": setup.deflections,
        "paper": paper_json(setup),
        "trials": trials.iter().map(trial_json).collect::<Vec<_>>(),
        "ablations": ablations.iter().map(|a| json!({
            "name": a.name,
            "options": a.options.describe(setup),
            "sweep": a.sweep.map(|p| json!({
                "plant_payload_kg": p.plant_payload,
                "controller_payload_kg": p.controller_payload,
                "controller_told": p.told,
            })),
            "trials": a.trials.iter().map(trial_json).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
    })
}

pub fn fmt_v(v: &[f64], prec: usize) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:+.prec$}")).collect();
    format!("[{}]", parts.join(" "))
}

/// The residual vibration, or why there is none (the run ends before T + 1.5 s).
fn fmt_residual<const NR: usize, const NF: usize>(m: &Metrics<NR, NF>) -> String {
    match &m.residual_vibration_mm {
        Some(r) => fmt_v(r, 3),
        None => format!(
            "- (not measured: the hold is under {} s)",
            crate::metrics::RESIDUAL_WINDOW.1
        ),
    }
}

fn fmt_opt(x: Option<f64>, prec: usize) -> String {
    match x {
        Some(x) => format!("{x:.prec$}"),
        None => "never".into(),
    }
}

/// A table of trials: a label column and, per trial, its value and the paper's.
struct Table<'a, const NR: usize, const NF: usize> {
    out: String,
    trials: &'a [Trial<NR, NF>],
}

const LABEL: usize = 34;
const CELL: usize = 30;
const PAPER: usize = 22;

impl<const NR: usize, const NF: usize> Table<'_, NR, NF> {
    fn row(&mut self, label: &str, cells: Vec<(String, String)>) {
        let _ = write!(self.out, "{label:LABEL$}");
        for (a, b) in cells {
            let _ = write!(self.out, "{a:CELL$}{b:PAPER$}");
        }
        self.out.push('\n');
    }

    /// A row of a metric, with the paper's value of trial i beside it (`paper(i)`).
    fn metric(
        &mut self,
        label: &str,
        f: &dyn Fn(&Metrics<NR, NF>) -> String,
        paper: &dyn Fn(usize) -> String,
    ) {
        let cells = self
            .trials
            .iter()
            .enumerate()
            .map(|(i, t)| (t.metrics.as_ref().map_or("-".to_string(), f), paper(i)))
            .collect();
        self.row(label, cells);
    }
}

/// The results of the trials as a text table, beside the paper's values.
pub fn trials_table<const NR: usize, const NF: usize>(
    setup: &Setup,
    opts: &Options,
    trials: &[Trial<NR, NF>],
) -> String {
    let exp = &setup.experiment;
    let axes = setup.axes().join(",");
    let joints: Vec<String> = (1..=NR).map(|j| j.to_string()).collect();
    let mut t = Table {
        out: String::new(),
        trials,
    };
    let _ = writeln!(
        t.out,
        "{} closed-loop simulation: {}",
        exp.name,
        opts.describe(setup)
    );
    if let Some(t1) = trials.first() {
        let _ = writeln!(
            t.out,
            "trial 1 start (static equilibrium): tip {} m, theta {} rad, e {} mm",
            fmt_v(t1.p0.as_slice(), 4),
            fmt_v(t1.theta0.as_slice(), 4),
            fmt_v((t1.e0 * 1e3).as_slice(), 3)
        );
    }
    let _ = write!(t.out, "{:LABEL$}", "");
    for (i, tr) in trials.iter().enumerate() {
        let paper = if i < exp.paper.len() { "paper" } else { "" };
        let _ = write!(t.out, "{:CELL$}{paper:PAPER$}", tr.name);
    }
    t.out.push('\n');
    let stable = trials
        .iter()
        .map(|tr| {
            let s = match &tr.failure {
                None => "yes".to_string(),
                Some((time, why)) => format!("NO at {time:.3} s: {why}"),
            };
            (s, String::new())
        })
        .collect();
    t.row("stable", stable);
    let paper_fe = |i: usize| {
        let f = exp.paper.get(i).and_then(|p| p.final_error_mm.as_ref());
        f.map_or(String::new(), |f| fmt_v(f, 1))
    };
    t.metric(
        &format!("final error p_d(T)-p(T) {axes} mm"),
        &|m| fmt_v(&m.final_error_mm, 2),
        &paper_fe,
    );
    let paper_ct = |i: usize| {
        let c = exp.paper.get(i).and_then(|p| p.convergence_time_s);
        c.map_or(String::new(), |c| format!("about {c}"))
    };
    let band_mm = exp.metrics.band * 1e3;
    t.metric(
        &format!("convergence ({band_mm} mm band) s"),
        &|m| fmt_opt(m.convergence_time_s, 3),
        &paper_ct,
    );
    let none = |_| String::new();
    type Row<'a, const NR: usize, const NF: usize> =
        (String, &'a dyn Fn(&Metrics<NR, NF>) -> String);
    let rows: [Row<'_, NR, NF>; 5] = [
        ("rms |p_d-p| over [1 s, T] mm".into(), &|m| {
            format!("{:.3}", m.rms_error_mm)
        }),
        ("max |p_d-p| over [1 s, T] mm".into(), &|m| {
            format!("{:.3}", m.max_error_mm)
        }),
        (
            format!("peak |e-e_bar| {} mm", setup.deflections.join(",")),
            &|m| fmt_v(&m.peak_deflection_mm, 2),
        ),
        ("residual vib. [T+0.5, T+1.5] mm".into(), &|m| {
            fmt_residual(m)
        }),
        (format!("max |V_ref| joints {} V", joints.join(",")), &|m| {
            fmt_v(&m.max_vref_v, 3)
        }),
    ];
    for (label, f) in rows {
        t.metric(&label, f, &none);
    }
    t.out
}

fn max_of(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |x, y| x.max(*y))
}

/// The ablations as a text table, one row per trial.
pub fn ablations_table<const NR: usize, const NF: usize>(ablations: &[Ablation<NR, NF>]) -> String {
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
                        "{:42} {:7} {:6} {:24} {:>7} {:>8.3} {:>8.3} {:>9.3} {:>9} {:>8.3}",
                        a.name,
                        tn,
                        "yes",
                        fmt_v(&m.final_error_mm, 2),
                        fmt_opt(m.convergence_time_s, 3),
                        m.rms_error_mm,
                        m.max_error_mm,
                        max_of(&m.peak_deflection_mm),
                        m.residual_vibration_mm
                            .map_or("-".into(), |r| format!("{:.4}", max_of(&r))),
                        max_of(&m.max_vref_v),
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

/// A row of the payload sweep: the plant's payload, the ablation with the controller at the
/// sweep's controller payload, the one with the controller told.
pub type SweepRow<'a, const NR: usize, const NF: usize> = (
    f64,
    Option<&'a Ablation<NR, NF>>,
    Option<&'a Ablation<NR, NF>>,
);

/// The rows of the payload sweep among `ablations`, by payload.
pub fn sweep_rows<const NR: usize, const NF: usize>(
    ablations: &[Ablation<NR, NF>],
) -> Vec<SweepRow<'_, NR, NF>> {
    let mut rows: Vec<SweepRow<'_, NR, NF>> = Vec::new();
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
/// the experiment's divergence, a non-finite state) or `stopped` (the controller refused a
/// tick, e.g. J_theta near singular).
pub fn failure_kind<const NR: usize, const NF: usize>(t: &Trial<NR, NF>) -> Option<&'static str> {
    let (_, why) = t.failure.as_ref()?;
    Some(if why.starts_with("controller") {
        "stopped"
    } else if why.starts_with("not run") {
        "not run"
    } else {
        "diverged"
    })
}

/// The sweep's controller payload (the first series'), kg.
pub fn sweep_controller(setup: &Setup) -> f64 {
    setup
        .experiment
        .payload
        .as_ref()
        .map_or(f64::NAN, |p| p.sweep_controller)
}

/// The payload sweep as a compact text table: rms |p_d − p| over [1 s, T] of each trial for
/// each plant payload, the controller at the sweep's controller payload and told the truth
/// (empty when `ablations` has no sweep).
pub fn sweep_table<const NR: usize, const NF: usize>(
    setup: &Setup,
    ablations: &[Ablation<NR, NF>],
) -> String {
    let rows = sweep_rows(ablations);
    let mut out = String::new();
    if rows.is_empty() {
        return out;
    }
    let cell = |a: Option<&Ablation<NR, NF>>| -> String {
        let Some(a) = a else { return "-".into() };
        let parts: Vec<String> = a
            .trials
            .iter()
            .map(|t| match (&t.metrics, &t.failure) {
                (Some(m), _) => format!("{:.3}", m.rms_error_mm),
                (None, Some((time, _))) => match failure_kind(t) {
                    Some("not run") | None => "-".into(),
                    Some(k) => format!("{k} {time:.2} s"),
                },
                (None, None) => "-".into(),
            })
            .collect();
        parts.join(" / ")
    };
    let names: Vec<String> = rows[0]
        .1
        .or(rows[0].2)
        .map(|a| a.trials.iter().map(|t| t.name.clone()).collect())
        .unwrap_or_default();
    let _ = writeln!(
        out,
        "payload sweep: rms |p_d-p| over [1 s, T] mm, {}",
        names.join(" / ")
    );
    let header = format!(
        "{:>9}  {:34} {}",
        "plant kg",
        format!("controller {:.2} kg", sweep_controller(setup)),
        "controller told"
    );
    let _ = writeln!(out, "{}", header.trim_end());
    for (m, fixed, told) in rows {
        let line = format!("{m:>9.2}  {:34} {}", cell(fixed), cell(told));
        let _ = writeln!(out, "{}", line.trim_end());
    }
    out
}

/// The side-by-side table's header: what each law is, the start, the column titles.
fn laws_header<const NR: usize, const NF: usize>(
    setup: &Setup,
    runs: &[(Options, Vec<Trial<NR, NF>>)],
    n_trials: usize,
) -> String {
    let exp = &setup.experiment;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} closed-loop simulation, the laws side by side:",
        exp.name
    );
    for (o, _) in runs {
        let _ = writeln!(out, "  {} law: {}", o.law.name(), o.describe(setup));
    }
    if let Some(t1) = runs.first().and_then(|r| r.1.first()) {
        let _ = writeln!(
            out,
            "trial 1 start (static equilibrium): tip {} m, theta {} rad, e {} mm",
            fmt_v(t1.p0.as_slice(), 4),
            fmt_v(t1.theta0.as_slice(), 4),
            fmt_v((t1.e0 * 1e3).as_slice(), 3)
        );
    }
    let _ = write!(out, "{:LABEL$}", "");
    for i in 0..n_trials {
        // An experiment without a paper's figures has no paper column.
        if !setup.experiment.paper.is_empty() {
            let _ = write!(out, "{:PAPER$}", format!("trial {} paper", i + 1));
        }
        for (o, _) in runs {
            let _ = write!(
                out,
                "{:CELL$}",
                format!("trial {} {} law", i + 1, o.law.name())
            );
        }
    }
    out.push('\n');
    out
}

/// The laws side by side (`flebot simulate`, default `--law both`): per trial the paper's
/// figures, then each law's value.
pub fn laws_table<const NR: usize, const NF: usize>(
    setup: &Setup,
    runs: &[(Options, Vec<Trial<NR, NF>>)],
) -> String {
    let exp = &setup.experiment;
    let axes = setup.axes().join(",");
    let joints: Vec<String> = (1..=NR).map(|j| j.to_string()).collect();
    let n_trials = runs.iter().map(|r| r.1.len()).max().unwrap_or(0);
    let mut out = laws_header(setup, runs, n_trials);
    let row = |out: &mut String,
               label: &str,
               paper: &dyn Fn(usize) -> String,
               f: &dyn Fn(&Trial<NR, NF>) -> String| {
        let _ = write!(out, "{label:LABEL$}");
        for i in 0..n_trials {
            if !exp.paper.is_empty() {
                let _ = write!(out, "{:PAPER$}", paper(i));
            }
            for (_, trials) in runs {
                let cell = trials.get(i).map_or(String::new(), f);
                let _ = write!(out, "{cell:CELL$}");
            }
        }
        out.push('\n');
    };
    let none = |_: usize| String::new();
    let metric = |f: &dyn Fn(&Metrics<NR, NF>) -> String, t: &Trial<NR, NF>| {
        t.metrics.as_ref().map_or("-".to_string(), f)
    };
    row(&mut out, "stable", &none, &|t| match &t.failure {
        None => "yes".to_string(),
        Some((time, _)) => format!("NO at {time:.3} s"),
    });
    let paper_fe = |i: usize| {
        let f = exp.paper.get(i).and_then(|p| p.final_error_mm.as_ref());
        f.map_or(String::new(), |f| fmt_v(f, 1))
    };
    row(
        &mut out,
        &format!("final error p_d(T)-p(T) {axes} mm"),
        &paper_fe,
        &|t| metric(&|m| fmt_v(&m.final_error_mm, 2), t),
    );
    let paper_ct = |i: usize| {
        let c = exp.paper.get(i).and_then(|p| p.convergence_time_s);
        c.map_or(String::new(), |c| format!("about {c}"))
    };
    let band_mm = exp.metrics.band * 1e3;
    row(
        &mut out,
        &format!("convergence ({band_mm} mm band) s"),
        &paper_ct,
        &|t| metric(&|m| fmt_opt(m.convergence_time_s, 3), t),
    );
    row(&mut out, "rms |p_d-p| over [1 s, T] mm", &none, &|t| {
        metric(&|m| format!("{:.3}", m.rms_error_mm), t)
    });
    row(&mut out, "max |p_d-p| over [1 s, T] mm", &none, &|t| {
        metric(&|m| format!("{:.3}", m.max_error_mm), t)
    });
    row(
        &mut out,
        &format!("peak |e-e_bar| {} mm", setup.deflections.join(",")),
        &none,
        &|t| metric(&|m| fmt_v(&m.peak_deflection_mm, 2), t),
    );
    row(&mut out, "residual vib. [T+0.5, T+1.5] mm", &none, &|t| {
        metric(&fmt_residual, t)
    });
    row(
        &mut out,
        &format!("max |V_ref| joints {} V", joints.join(",")),
        &none,
        &|t| metric(&|m| fmt_v(&m.max_vref_v, 3), t),
    );
    if runs
        .iter()
        .any(|r| r.1.iter().any(|t| t.payload_estimate.is_some()))
    {
        row(&mut out, "payload estimate at the end (kg)", &none, &|t| {
            t.payload_estimate
                .map_or(String::new(), |v| format!("{v:.4}"))
        });
    }
    if runs
        .iter()
        .any(|r| r.1.iter().any(|t| t.stiffness_estimate.is_some()))
    {
        row(&mut out, "stiffness scale at the end", &none, &|t| {
            t.stiffness_estimate
                .map_or(String::new(), |(v, _)| format!("{v:.4}"))
        });
    }
    for (o, trials) in runs {
        for t in trials {
            if let Some((time, why)) = &t.failure {
                let _ = writeln!(
                    out,
                    "{} law, {}: stopped at {time:.3} s: {why}",
                    o.law.name(),
                    t.name
                );
            }
        }
    }
    out
}

/// The laws' runs as JSON, `{"paper": {"options", "trials"}, "full": {…}}`.
pub fn laws_json<const NR: usize, const NF: usize>(
    setup: &Setup,
    runs: &[(Options, Vec<Trial<NR, NF>>)],
) -> Value {
    let mut m = serde_json::Map::new();
    for (o, trials) in runs {
        m.insert(
            o.law.name().into(),
            json!({
                "options": o.describe(setup),
                "trials": trials.iter().map(trial_json).collect::<Vec<_>>(),
            }),
        );
    }
    Value::Object(m)
}
