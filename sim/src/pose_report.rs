//! A pose experiment's results as JSON and as a text table ([`crate::pose`]): per trial the
//! start, the final errors per axis (x, y, z in mm, the rotation vector's three in mrad), the
//! largest and RMS errors after the catch-up, the peak and residual vibration.

use std::fmt::Write as _;

use serde_json::{json, Value};

use crate::pose::{PoseMetrics, PoseTrial};
use crate::report::fmt_v;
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

/// One line saying what runs on a pose arm.
pub fn pose_describe(setup: &Setup, opts: &Options) -> String {
    use flebot_runtime::controller::{Ebar, SlowAcceleration};
    let payload = match &setup.experiment.payload {
        Some(p) => format!(
            ", plant {} {} kg (controller {} kg)",
            p.parameter, opts.plant_payload, opts.controller_payload
        ),
        None => String::new(),
    };
    let posture = match &setup.posture {
        Some(p) => format!(", posture k_0 = {} 1/s (spec)", p.gain),
        None => String::new(),
    };
    let stiffness = if opts.stiffness_error != 0.0 {
        format!(", plant stiffness {:+} %", opts.stiffness_error * 100.0)
    } else {
        String::new()
    };
    format!(
        "pose law (PI on SO(3) + the full law's vibration part on the true input channel, \
         exact ZOH, pole radius {}; catch-up blend {} s{posture}), e_bar {}, T = {} s + {} s \
         hold{payload}{stiffness}, Ts = {} ms, plant {}, noise {}, {} start",
        opts.full_radius,
        opts.catch_up,
        match opts.ebar {
            Ebar::Eq18(SlowAcceleration::Desired) => "eq 18 (desired path's acceleration)",
            Ebar::Eq18(SlowAcceleration::Commanded) =>
                "eq 18 (commanded slow motion's acceleration)",
            Ebar::Gravity => "gravity-only",
        },
        opts.t_motion,
        opts.hold,
        opts.ts * 1e3,
        opts.integrator,
        match opts.noise {
            None => "off".to_string(),
            Some(n) => format!(
                "on (sigma theta {} rad, e {} m, theta_dot {} rad/s, seed {})",
                n.theta, n.e, n.theta_dot, opts.seed
            ),
        },
        if opts.cold_start { "cold" } else { "holding" }
    )
}

/// A pose trial as JSON.
pub fn pose_trial_json<const NR: usize, const NF: usize>(
    setup: &Setup,
    t: &PoseTrial<NR, NF>,
) -> Value {
    let named = |v: &[f64], digits: i32| -> Value {
        let mut o = serde_json::Map::new();
        for (n, x) in setup.deflections.iter().zip(v) {
            o.insert(n.clone(), round(*x, digits));
        }
        Value::Object(o)
    };
    let mut o = json!({
        "name": t.name,
        "T": t.t_motion,
        "stable": t.stable,
        "failure": t.failure.as_ref().map(|(time, why)| json!({"time_s": round(*time, 4), "reason": why})),
        "start": {
            "theta_rad": arr(t.theta0.as_slice(), 6),
            "e_mm": arr((t.e0 * 1e3).as_slice(), 4),
            "p_m": arr(t.p0.as_slice(), 6),
            "rotation_vector_rad": arr(t.r0.as_slice(), 6),
        },
    });
    let m = t.metrics.as_ref();
    let map = o.as_object_mut().expect("object");
    let mut put = |key: &str, f: &dyn Fn(&PoseMetrics<NR, NF>) -> Value| {
        map.insert(key.into(), m.map_or(Value::Null, f));
    };
    put("final_error_mm", &|m| arr(&m.final_error_mm, 4));
    put("final_error_mrad", &|m| arr(&m.final_error_mrad, 4));
    put("window_s", &|m| arr(&[m.window_s.0, m.window_s.1], 4));
    put("max_error_mm", &|m| arr(&m.max_error_mm, 4));
    put("max_error_mrad", &|m| arr(&m.max_error_mrad, 4));
    put("max_error_norm_mm", &|m| round(m.max_error_norm_mm, 4));
    put("max_error_norm_mrad", &|m| round(m.max_error_norm_mrad, 4));
    put("rms_error_mm", &|m| round(m.rms_error_mm, 4));
    put("rms_error_mrad", &|m| round(m.rms_error_mrad, 4));
    put("peak_deflection_mm", &|m| named(&m.peak_deflection_mm, 4));
    put("residual_vibration_mm", &|m| {
        m.residual_vibration_mm
            .as_ref()
            .map_or(Value::Null, |r| named(r, 5))
    });
    put("max_vref_V", &|m| arr(&m.max_vref_v, 3));
    if let Some(est) = t.payload_estimate {
        map.insert("payload_estimate_kg".into(), round(est, 5));
    }
    o
}

/// The whole pose report as JSON: `{"task": "pose", "arm", "options", "deflections",
/// "trials"}`.
pub fn pose_report_json<const NR: usize, const NF: usize>(
    setup: &Setup,
    opts: &Options,
    trials: &[PoseTrial<NR, NF>],
) -> Value {
    json!({
        "task": "pose",
        "arm": setup.experiment.arm,
        "options": pose_describe(setup, opts),
        "deflections": setup.deflections,
        "trials": trials.iter().map(|t| pose_trial_json(setup, t)).collect::<Vec<_>>(),
    })
}

/// A trial's cell from its metrics (`-` for a trial that did not reach its end).
fn metric<'a, const NR: usize, const NF: usize>(
    f: &'a dyn Fn(&PoseMetrics<NR, NF>) -> String,
) -> impl Fn(&PoseTrial<NR, NF>) -> String + 'a {
    move |tr| tr.metrics.as_ref().map_or("-".into(), f)
}

const LABEL: usize = 40;
const CELL: usize = 36;

/// The pose trials as a text table, one column per trial.
pub fn pose_trials_table<const NR: usize, const NF: usize>(
    setup: &Setup,
    opts: &Options,
    trials: &[PoseTrial<NR, NF>],
) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} closed-loop simulation: {}",
        setup.experiment.name,
        pose_describe(setup, opts)
    );
    if let Some(t1) = trials.first() {
        let _ = writeln!(
            out,
            "trial 1 start (static equilibrium): tip {} m, rotation vector {} rad, theta {} rad, e {} mm",
            fmt_v(t1.p0.as_slice(), 4),
            fmt_v(t1.r0.as_slice(), 4),
            fmt_v(t1.theta0.as_slice(), 4),
            fmt_v((t1.e0 * 1e3).as_slice(), 3)
        );
    }
    let _ = write!(out, "{:LABEL$}", "");
    for tr in trials {
        let _ = write!(out, "{:CELL$}", tr.name);
    }
    out.push('\n');
    let mut row = |label: &str, f: &dyn Fn(&PoseTrial<NR, NF>) -> String| {
        let _ = write!(out, "{label:LABEL$}");
        for tr in trials {
            // A cell wider than the column (seven joints' voltages) keeps two spaces before
            // the next.
            let cell = f(tr);
            let width = CELL.max(cell.chars().count() + 2);
            let _ = write!(out, "{cell:width$}");
        }
        out.push('\n');
    };
    row("stable", &|tr| match &tr.failure {
        None => "yes".into(),
        Some((time, why)) => format!("NO at {time:.3} s: {why}"),
    });
    row(
        "final error p x,y,z mm",
        &metric::<NR, NF>(&|m| fmt_v(&m.final_error_mm, 3)),
    );
    row(
        "final error log(R_d R^T) mrad",
        &metric::<NR, NF>(&|m| fmt_v(&m.final_error_mrad, 3)),
    );
    let window = trials
        .iter()
        .find_map(|t| t.metrics.as_ref())
        .map_or(String::new(), |m| format!(" [{} s, T]", m.window_s.0));
    row(
        &format!("max |error| per axis{window} mm"),
        &metric::<NR, NF>(&|m| fmt_v(&m.max_error_mm, 3)),
    );
    row(
        &format!("max |error| per axis{window} mrad"),
        &metric::<NR, NF>(&|m| fmt_v(&m.max_error_mrad, 3)),
    );
    row(
        "max / RMS norm mm",
        &metric::<NR, NF>(&|m| format!("{:.3} / {:.3}", m.max_error_norm_mm, m.rms_error_mm)),
    );
    row(
        "max / RMS norm mrad",
        &metric::<NR, NF>(&|m| format!("{:.3} / {:.3}", m.max_error_norm_mrad, m.rms_error_mrad)),
    );
    row(
        "peak |e - e_bar| mm",
        &metric::<NR, NF>(&|m| fmt_v(&m.peak_deflection_mm, 3)),
    );
    row(
        "residual vibration [T+0.5, T+1.5] mm",
        &metric::<NR, NF>(&|m| {
            m.residual_vibration_mm
                .map_or("not measured (hold < 1.5 s)".into(), |r| fmt_v(&r, 4))
        }),
    );
    row(
        "max |V_ref| V",
        &metric::<NR, NF>(&|m| fmt_v(&m.max_vref_v, 2)),
    );
    if trials.iter().any(|t| t.payload_estimate.is_some()) {
        let name = setup
            .experiment
            .payload
            .as_ref()
            .map_or("", |p| &p.parameter);
        row(&format!("payload estimate {name} (kg)"), &|tr| {
            tr.payload_estimate
                .map_or("-".into(), |v| format!("{v:.4}"))
        });
    }
    out
}
