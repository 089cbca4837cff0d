//! The payload estimate (`flebot_runtime::estimator`) in the closed loop of trial 1 with the
//! full law: the plant carries 0.1, 0.45 or 0.8 kg, the controller starts believing the
//! experiment's 0.3 kg and, every tick, takes the estimate into its model (the estimator
//! reads the measurement and the command the drivers held over the last period). The
//! default sensor noise is on. Measured: the estimation error along the trial and the
//! tracking error at its end, against the paper's path p_d.

use flebot_runtime::controller::{Controller, FullLaw, Law, Reference, SettingsBuilder};
use flebot_runtime::estimator::{parameter_name, EstimatorSettings, PayloadEstimator};
use flebot_runtime::plant::{holding_voltage, static_equilibrium, Plant, PlantSettings};
use flebot_runtime::ArmModel;
use nalgebra::SVector;

type F2 = flebot_models::flebot2::Model;

struct Outcome {
    /// Relative error of the estimate at 1, 2, 3, 4 s and at the end of the trial.
    errors: [f64; 5],
    /// |p_d(T) − p| at the end, m.
    final_error: f64,
    /// When the controller or the plant failed (a divergence), s.
    failed_at: Option<f64>,
}

/// Trial 1 on a plant carrying `payload`; with `wired` the controller takes the estimate
/// into its model every tick, without it the estimator only watches.
fn trial1(payload: f64, wired: bool) -> Outcome {
    let setup = crate::trials::flebot2();
    let exp = &setup.experiment;
    let pay = exp
        .payload
        .as_ref()
        .expect("the experiment names its payload");
    let param = parameter_name::<F2, 3, 4>(&pay.parameter).expect("a run-time parameter");
    let mut truth = F2::default();
    truth.set_param(param, payload).unwrap();
    let mut belief = F2::default();
    belief.set_param(param, pay.controller).unwrap();
    let start = static_equilibrium(
        &truth,
        &SVector::from_column_slice(&exp.start.tip),
        &SVector::from_column_slice(&exp.start.guess),
    )
    .unwrap();
    let settings = SettingsBuilder::<F2, 3, 4>::default()
        .law(Law::Full(FullLaw::default()))
        .build()
        .unwrap();
    let mut ctl = Controller::<F2, 3, 4>::with_model(belief, settings);
    let plant_settings = PlantSettings {
        noise: setup.noise().unwrap(),
        ..PlantSettings::for_model::<F2, 3, 4>()
    };
    let mut plant = Plant::with_model(truth, start, plant_settings).unwrap();
    let mut held = holding_voltage(&belief, &start.theta, &start.e).unwrap();
    ctl.hold_at(&start.theta, &start.e, &held).unwrap();
    let mut s = EstimatorSettings::new(param, F2::TS);
    s.initial = pay.controller;
    let mut est = PayloadEstimator::new(&belief, s).unwrap();
    let ts = F2::TS;
    let n = ((exp.t_motion + exp.hold) / ts).round() as usize;
    let mut trace = Vec::with_capacity(n);
    let mut failed_at = None;
    for k in 0..n {
        let t = k as f64 * ts;
        let d = setup.path.at(t, exp.t_motion);
        let r = Reference {
            p: SVector::from_column_slice(&d.p),
            p_dot: SVector::from_column_slice(&d.p_dot),
            p_ddot: SVector::from_column_slice(&d.p_ddot),
        };
        let m = plant.measure();
        let x = est
            .update(ctl.model(), &m, &held)
            .expect("an estimator update");
        if wired {
            ctl.set_param(param, x).unwrap();
        }
        trace.push(x);
        let Ok(cmd) = ctl.tick(&m, &r) else {
            failed_at = Some(t);
            break;
        };
        held = cmd.v_ref;
        if plant.step(&held).is_err() {
            failed_at = Some(t);
            break;
        }
    }
    let at = |t: f64| {
        let k = ((t / ts).round() as usize).min(trace.len()) - 1;
        (trace[k] - payload) / payload
    };
    let end = setup.path.at(exp.t_motion, exp.t_motion);
    let p_end = SVector::<f64, 3>::from_column_slice(&end.p);
    Outcome {
        errors: [
            at(1.0),
            at(2.0),
            at(3.0),
            at(4.0),
            at(exp.t_motion + exp.hold),
        ],
        final_error: (p_end - plant.tip()).norm(),
        failed_at,
    }
}

#[test]
fn full_law_with_the_estimate_in_the_loop() {
    let mut bad = Vec::new();
    println!(
        "payload  loop      estimate error at 1 s, 2 s, 3 s, 4 s, end       |  final tip error"
    );
    for payload in [0.1, 0.45, 0.8] {
        for wired in [true, false] {
            let o = trial1(payload, wired);
            let e: Vec<String> = o
                .errors
                .iter()
                .map(|x| format!("{:+.2} %", x * 100.0))
                .collect();
            let end = match o.failed_at {
                Some(t) => format!("failed at {t:.2} s"),
                None => format!("{:.2} mm", o.final_error * 1e3),
            };
            let label = if wired { "wired  " } else { "watching" };
            println!("{payload:4.2} kg  {label}  {}  |  {end}", e.join(", "));
            // Wired: the targets of issue 13. Watching (the controller keeps 0.3 kg): the
            // estimate alone, over the part of the trial the loop survives.
            let reached = o.errors[4].abs() <= 0.05;
            if wired && !(reached && o.failed_at.is_none() && o.final_error <= 5e-3) {
                bad.push((payload, wired));
            }
            if !wired && o.failed_at.is_none() && !reached {
                bad.push((payload, wired));
            }
        }
    }
    assert!(bad.is_empty(), "missed: {bad:?}");
}
