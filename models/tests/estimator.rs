//! The online payload estimate (`flebot_runtime::estimator`) on FLEBOT II: a plant with a true
//! payload the estimator does not know, driven by a smooth joint-space motion (the holding
//! voltage plus a joint-velocity servo on a slow motion: no Cartesian law, which would need
//! the vibration law), with and without the experiment's sensor noise; bad data; zero
//! allocations per update; the regressor against finite differences of the model in the
//! parameter.

mod common;
#[path = "common/trials.rs"]
mod trials;

use flebot_models::flebot2;
use flebot_runtime::controller::Measurement;
use flebot_runtime::estimator::{
    EstimatorError, EstimatorSettings, EstimatorSettingsError, EstimatorSignal, PayloadEstimator,
};
use flebot_runtime::plant::{holding_voltage, static_equilibrium, Noise, Plant, PlantSettings};
use flebot_runtime::ArmModel;
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;

type A = flebot2::Model;
type V3 = SVector<f64, 3>;
type V4 = SVector<f64, 4>;

/// The experiment's payload parameter, as the model's `&'static str`.
fn payload_parameter() -> &'static str {
    let name = &trials::flebot2_trials()
        .payload
        .as_ref()
        .expect("the experiment names its payload")
        .parameter;
    A::PARAM_INFO
        .iter()
        .find(|p| p.name == name.as_str())
        .expect("the payload is a run-time parameter of the arm")
        .name
}

fn noise() -> Noise {
    let n = trials::flebot2_trials()
        .noise
        .as_ref()
        .expect("the experiment gives noise levels");
    Noise {
        theta: n.theta,
        e: n.e,
        theta_dot: n.theta_dot,
    }
}

fn with_payload(mp: f64) -> A {
    let mut m = A::default();
    m.set_param(payload_parameter(), mp).unwrap();
    m
}

fn settings() -> EstimatorSettings<4> {
    EstimatorSettings::new(payload_parameter(), A::TS)
}

/// The slow joint-space motion about `theta0`: `θ_d = θ0 + a (1 − cos ω t)` per joint.
fn motion(theta0: &V3, t: f64) -> (V3, V3) {
    let a = [0.25, 0.12, 0.2];
    let w = [1.3, 1.9, 2.6];
    let th = V3::from_fn(|i, _| theta0[i] + a[i] * (1.0 - (w[i] * t).cos()));
    let thd = V3::from_fn(|i, _| a[i] * w[i] * (w[i] * t).sin());
    (th, thd)
}

/// One run: the plant carries `payload` (kg), the estimator starts from its settings'
/// `initial`; returns the estimate after every tick (index k: time (k + 1) Ts).
fn run(payload: f64, noisy: bool, s: EstimatorSettings<4>, seconds: f64) -> Vec<f64> {
    let truth = with_payload(payload);
    let start = static_equilibrium(&truth, &trials::start_tip(), &trials::start_guess()).unwrap();
    let v_hold = holding_voltage(&truth, &start.theta, &start.e).unwrap();
    let mut ps = PlantSettings::for_model::<A, 3, 4>();
    if noisy {
        ps.noise = noise();
    }
    let mut plant = Plant::with_model(truth, start, ps).unwrap();
    let belief = with_payload(s.initial);
    let mut est = PayloadEstimator::new(&belief, s).unwrap();
    let omega = A::DRIVERS.unwrap().omega;
    let ticks = (seconds / A::TS).round() as usize;
    let mut held = v_hold;
    let mut out = Vec::with_capacity(ticks);
    for k in 0..ticks {
        let m = plant.measure();
        est.update(&belief, &m, &held).unwrap();
        let (th_d, thd_d) = motion(&start.theta, k as f64 * A::TS);
        held = V3::from_fn(|i, _| v_hold[i] + omega[i] * (thd_d[i] + 5.0 * (th_d[i] - m.theta[i])));
        plant.step(&held).unwrap();
        out.push(est.estimate());
    }
    out
}

/// Relative error of the estimate at `t` seconds.
fn error_at(trace: &[f64], payload: f64, t: f64) -> f64 {
    let k = ((t / A::TS).round() as usize).min(trace.len()) - 1;
    (trace[k] - payload) / payload
}

#[test]
fn estimate_reaches_the_true_payload_within_5_percent_in_5_s() {
    let mut failures = Vec::new();
    println!("payload  noise   error at 1 s     2 s      3 s      5 s   worst in [5, 6] s");
    for noisy in [false, true] {
        for payload in [0.1, 0.45, 0.8] {
            let trace = run(payload, noisy, settings(), 6.0);
            let errs: Vec<f64> = [1.0, 2.0, 3.0, 5.0]
                .iter()
                .map(|&t| error_at(&trace, payload, t))
                .collect();
            let k5 = (5.0 / A::TS).round() as usize - 1;
            let worst = trace[k5..]
                .iter()
                .map(|m| ((m - payload) / payload).abs())
                .fold(0.0f64, f64::max);
            println!(
                "{payload:5.2} kg  {:5}  {:+7.2} % {:+7.2} % {:+7.2} % {:+7.2} %  {:6.2} %",
                noisy,
                errs[0] * 100.0,
                errs[1] * 100.0,
                errs[2] * 100.0,
                errs[3] * 100.0,
                worst * 100.0
            );
            if !(worst <= 0.05) {
                failures.push((payload, noisy, worst));
            }
        }
    }
    assert!(failures.is_empty(), "beyond 5 % after 5 s: {failures:?}");
}

#[test]
#[ignore]
fn explore() {
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let mut s = settings();
    s.bandwidth = env("BW", s.bandwidth);
    s.forgetting = env("FF", s.forgetting);
    s.joint_weight = env("JW", s.joint_weight);
    s.p_initial = env("P0", s.p_initial);
    s.warmup = env("WU", s.warmup as f64) as u32;
    for noisy in [false, true] {
        for payload in [0.1, 0.45, 0.8] {
            let trace = run(payload, noisy, s, 6.0);
            let errs: Vec<String> = [0.1, 0.25, 0.5, 1.0, 2.0, 3.0, 5.0, 6.0]
                .iter()
                .map(|&t| format!("{:+7.2}", error_at(&trace, payload, t) * 100.0))
                .collect();
            println!("{payload:5.2} {noisy:5} {}", errs.join(" "));
        }
    }
}
