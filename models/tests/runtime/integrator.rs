//! The plant's integrators against a fine RK4 reference (h = Ts/1024, or Ts/512 in the
//! tests): a forced open-loop run from a moving state, the paper's trials 1 and 2 in closed
//! loop (`flebot::simulate::run`), the energy drift of the unforced undamped plant, a long
//! run, and hostile settings.
//!
//! The study table of `runtime/src/plant.rs`'s module doc comes from the ignored test
//! `integrator_study`:
//!
//! ```text
//! cargo test --release -p flebot-models --test runtime -- --ignored --nocapture integrator_study
//! ```

use std::time::Instant;

use crate::trials as sim;
use flebot_models::flebot2::Model;
use flebot_runtime::plant::{
    holding_voltage, static_equilibrium, Integrator, Plant, PlantError, PlantSettings, PlantState,
    MAX_STEPS,
};
use flebot_runtime::ArmModel;
use flebot_sim::Options;
use nalgebra::SVector;

type V3 = SVector<f64, 3>;
type V4 = SVector<f64, 4>;

fn rk4(substeps: usize) -> Integrator {
    Integrator::Rk4 { substeps }
}

fn rosw(steps: usize) -> Integrator {
    Integrator::RosenbrockW { steps }
}

fn settings(integrator: Integrator) -> PlantSettings {
    PlantSettings {
        integrator,
        ..PlantSettings::for_model::<Model, 3, 4>()
    }
}

/// Trial 1's start: at rest in static equilibrium.
fn start() -> PlantState<3, 4> {
    let start = &sim::flebot2().experiment.start;
    static_equilibrium(
        &Model::default(),
        &V3::from_column_slice(&start.tip),
        &V3::from_column_slice(&start.guess),
    )
    .expect("static equilibrium")
}

/// benches/sim.rs's moving state: trial 1's start configuration with joint and deflection
/// rates.
fn moving() -> PlantState<3, 4> {
    let mut s = start();
    s.theta_dot = V3::new(0.4, -0.3, 0.5);
    s.e_dot = V4::new(0.02, -0.01, 0.015, -0.02);
    s
}

/// The forcing of the open-loop run at tick `k`: the holding voltage plus, per joint, a
/// slow sine and a 3.1 Hz square wave (a jump of V_ref every 0.16 s, on top of the
/// zero-order hold's steps), scaled by Ω so that each commands about 0.3 and 0.1 rad/s.
fn forcing(k: usize, v_hold: &V3) -> V3 {
    let omega = Model::DRIVERS.expect("drivers").omega;
    let t = k as f64 * Model::TS;
    V3::from_fn(|i, _| {
        let ph = i as f64;
        let sq = if (2.0 * std::f64::consts::PI * 3.1 * t + 2.0 * ph).sin() >= 0.0 {
            1.0
        } else {
            -1.0
        };
        v_hold[i] + omega[i] * (0.3 * (2.0 * std::f64::consts::PI * 0.7 * t + ph).sin() + 0.1 * sq)
    })
}

/// Tip positions after each of `ticks` sampling periods of the forced open-loop run.
fn forced_run(integrator: Integrator, ticks: usize) -> Vec<V3> {
    let v_hold = holding_voltage(&Model::default(), &start().theta, &start().e).unwrap();
    let mut plant = Plant::<Model, 3, 4>::new(moving(), settings(integrator)).unwrap();
    (0..ticks)
        .map(|k| {
            plant.step(&forcing(k, &v_hold)).expect("forced run");
            plant.tip()
        })
        .collect()
}

/// Tip positions of trials 1 and 2 (closed loop, default options) with `integrator`.
fn trials_run(integrator: Integrator) -> (Vec<V3>, Vec<V3>) {
    let trials = sim::run(&Options {
        integrator,
        record: true,
        ..sim::flebot2_options()
    })
    .expect("trials run");
    assert!(trials.iter().all(|t| t.stable), "{integrator}: unstable");
    let tips = |i: usize| trials[i].series.iter().map(|s| s.p).collect::<Vec<_>>();
    (tips(0), tips(1))
}

/// (end, max) of |a − b| over the samples, mm.
fn tip_errors(a: &[V3], b: &[V3]) -> (f64, f64) {
    assert_eq!(a.len(), b.len());
    let max = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).norm())
        .fold(0.0f64, f64::max);
    let end = (a[a.len() - 1] - b[b.len() - 1]).norm();
    (end * 1e3, max * 1e3)
}

/// Largest |E(t) − E(0)| over `secs` of the unforced (drivers off) undamped (ζ = 0) plant
/// from a deflected, moving state, relative to the energy of the excitation E(0) − E_eq
/// above the static equilibrium.
fn energy_drift(integrator: Integrator, secs: f64) -> f64 {
    let eq = start();
    let mut s = eq;
    s.e += V4::new(0.004, -0.003, 0.003, 0.005);
    s.theta_dot = V3::new(0.4, -0.3, 0.5);
    s.e_dot = V4::new(0.02, -0.03, 0.025, 0.015);
    let st = PlantSettings {
        integrator,
        damping_ratio: 0.0,
        drivers: false,
        ..PlantSettings::for_model::<Model, 3, 4>()
    };
    let e_eq = Plant::<Model, 3, 4>::new(eq, st).unwrap().energy().total();
    let mut plant = Plant::<Model, 3, 4>::new(s, st).unwrap();
    let e0 = plant.energy().total();
    let mut worst = 0.0f64;
    for _ in 0..(secs / Model::TS).round() as usize {
        plant.step(&V3::zeros()).expect("unforced run");
        worst = worst.max((plant.energy().total() - e0).abs());
    }
    worst / (e0 - e_eq).abs()
}

/// Wall time of one sampling period (benches/sim.rs's `sim/plant_step`), µs.
fn wall_per_ts(integrator: Integrator) -> f64 {
    let v_hold = holding_voltage(&Model::default(), &start().theta, &start().e).unwrap();
    let mut plant = Plant::<Model, 3, 4>::new(moving(), settings(integrator)).unwrap();
    let n = (200_000 / integrator.calls_per_period()).clamp(50, 5_000);
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t0 = Instant::now();
        for _ in 0..n {
            plant.set_state(std::hint::black_box(moving()));
            std::hint::black_box(plant.step(std::hint::black_box(&v_hold))).ok();
        }
        best = best.min(t0.elapsed().as_secs_f64() / n as f64 * 1e6);
    }
    best
}

/// The study: RK4 at Ts/64 .. Ts/8 and ROS34PW2 at Ts/1 .. Ts/8 against RK4 at Ts/1024.
#[test]
#[ignore = "the study behind the plant's module doc: slow, prints a table"]
fn integrator_study() {
    let ticks = 512; // 4 s of the forced run
    let reference = rk4(1024);
    let f_ref = forced_run(reference, ticks);
    let (t1_ref, t2_ref) = trials_run(reference);
    let drift_ref = energy_drift(reference, 5.0);
    println!("reference {reference}: energy drift over 5 s {drift_ref:.2e}");
    println!(
        "| method | calls/Ts | wall µs/Ts | forced run end / max tip error, mm | trials 1, 2 end tip error, mm | trials max tip error, mm | energy drift 5 s |"
    );
    println!("|---|---|---|---|---|---|---|");
    let candidates = [
        rk4(64),
        rk4(32),
        rk4(16),
        rk4(8),
        rosw(1),
        rosw(2),
        rosw(3),
        rosw(4),
        rosw(8),
    ];
    for m in candidates {
        let wall = wall_per_ts(m);
        let (fe, fm) = tip_errors(&forced_run(m, ticks), &f_ref);
        let (t1, t2) = trials_run(m);
        let (e1, m1) = tip_errors(&t1, &t1_ref);
        let (e2, m2) = tip_errors(&t2, &t2_ref);
        let drift = energy_drift(m, 5.0);
        println!(
            "| {m} | {} | {wall:.1} | {fe:.2e} / {fm:.2e} | {e1:.2e}, {e2:.2e} | {:.2e} | {drift:.2e} |",
            m.calls_per_period(),
            m1.max(m2),
        );
    }
}

#[test]
fn default_integrator_is_rosenbrock_w() {
    assert_eq!(
        PlantSettings::for_model::<Model, 3, 4>().integrator,
        Integrator::DEFAULT
    );
    assert_eq!(sim::flebot2_options().integrator, Integrator::DEFAULT);
    assert!(matches!(
        Integrator::DEFAULT,
        Integrator::RosenbrockW { .. }
    ));
    // At most a quarter of the model evaluations of RK4 at Ts/64 (the old default).
    assert!(4 * Integrator::DEFAULT.calls_per_period() <= rk4(64).calls_per_period());
}

#[test]
fn default_integrator_matches_fine_rk4_on_a_forced_run() {
    let ticks = 512;
    let reference = forced_run(rk4(512), ticks);
    let (end, max) = tip_errors(&forced_run(Integrator::DEFAULT, ticks), &reference);
    println!("forced run, 4 s: end tip error {end:.3e} mm, max {max:.3e} mm");
    assert!(end < 0.01, "end tip error {end} mm");
    assert!(max < 0.01, "max tip error {max} mm");
    // The arm moved: the errors are small against a real motion.
    let travel = (reference[0] - reference[ticks / 2]).norm() * 1e3;
    assert!(travel > 10.0, "travel {travel} mm");
}

#[test]
fn default_integrator_matches_fine_rk4_on_trials_1_and_2() {
    let (r1, r2) = trials_run(rk4(512));
    let (d1, d2) = trials_run(Integrator::DEFAULT);
    let (e1, m1) = tip_errors(&d1, &r1);
    let (e2, m2) = tip_errors(&d2, &r2);
    println!(
        "trial 1: end {e1:.3e} mm, max {m1:.3e} mm; trial 2: end {e2:.3e} mm, max {m2:.3e} mm"
    );
    assert!(e1 < 0.01 && e2 < 0.01, "end tip errors {e1}, {e2} mm");
    assert!(m1 < 0.01 && m2 < 0.01, "max tip errors {m1}, {m2} mm");
}

#[test]
fn rosenbrock_w_converges() {
    // With the drivers off and no damping (C = 0) the W-method is of order 3: halving the
    // step divides the energy drift by about 8. Forced, with the drivers' stiff damping
    // (h / tau from 0.6 to 2.3 here), the tip error falls at least like h^2 from Ts/4 on
    // (below that, at h / tau near 9, order reduction: the error ratio of Ts/2 -> Ts/4 was
    // about 3 over this 1 s run; the W matrix is also the stage's own M(Q_i) + γ h C).
    let (d2, d4, d8) = (
        energy_drift(rosw(2), 2.0),
        energy_drift(rosw(4), 2.0),
        energy_drift(rosw(8), 2.0),
    );
    println!("ROS34PW2 energy drift over 2 s at Ts/2, Ts/4, Ts/8: {d2:.3e}, {d4:.3e}, {d8:.3e}");
    assert!(
        d2 / d4 > 6.0 && d4 / d8 > 6.0,
        "order below 3: {d2} -> {d4} -> {d8}"
    );
    let ticks = 128;
    let reference = forced_run(rk4(1024), ticks);
    let err = |n| tip_errors(&forced_run(rosw(n), ticks), &reference).0;
    let (e4, e8, e16) = (err(4), err(8), err(16));
    println!(
        "ROS34PW2 forced end tip error at Ts/4, Ts/8, Ts/16: {e4:.3e}, {e8:.3e}, {e16:.3e} mm"
    );
    assert!(
        e4 / e8 > 3.5 && e8 / e16 > 3.5,
        "order below 2: {e4} -> {e8} -> {e16}"
    );
}

#[test]
fn default_integrator_energy_drift_is_bounded() {
    // Unforced, undamped: the damping matrix C is zero, and the W-method (order 3, its
    // Jacobian only q̇ = v) dissipates the elastic modes slightly.
    let d = energy_drift(Integrator::DEFAULT, 5.0);
    let d_half = energy_drift(
        Integrator::DEFAULT.with_steps(2 * Integrator::DEFAULT.steps()),
        5.0,
    );
    println!("relative energy drift over 5 s: {d:.3e} (default), {d_half:.3e} (half the step)");
    assert!(d < 1e-4, "energy drift {d}");
    assert!(
        d_half < d / 6.0,
        "drift must shrink at least like h^3: {d} -> {d_half}"
    );
}

#[test]
fn default_integrator_is_stable_over_a_long_run() {
    // Trials 1 and 2 with a 60 s motion and a 20 s hold each (2 x 10 240 sampling periods):
    // stable, the arm at rest at the end, and the same tips as RK4 at Ts/64 throughout.
    let run = |integrator| {
        let trials = sim::run(&Options {
            integrator,
            t_motion: 60.0,
            hold: 20.0,
            record: true,
            ..sim::flebot2_options()
        })
        .expect("trials run");
        assert!(trials.iter().all(|t| t.stable), "{integrator}: unstable");
        trials
    };
    let (d, r) = (run(Integrator::DEFAULT), run(rk4(64)));
    for (a, b) in d.iter().zip(&r) {
        let end = a.series.last().unwrap();
        assert!(end.p.iter().chain(end.theta.iter()).all(|x| x.is_finite()));
        assert!(
            end.theta_dot.amax() < 1e-3,
            "{}: theta_dot {}",
            a.name,
            end.theta_dot
        );
        let pa: Vec<V3> = a.series.iter().map(|s| s.p).collect();
        let pb: Vec<V3> = b.series.iter().map(|s| s.p).collect();
        let (end_err, max_err) = tip_errors(&pa, &pb);
        println!(
            "{}, 80 s: vs RK4 Ts/64 end {end_err:.3e} mm, max {max_err:.3e} mm",
            a.name
        );
        assert!(end_err < 0.01 && max_err < 0.01, "{end_err}, {max_err} mm");
    }
}

#[test]
fn hostile_integrator_settings_are_rejected() {
    let s = moving();
    for (integrator, name) in [
        (rk4(0), "integrator.substeps"),
        (rosw(0), "integrator.steps"),
        (rk4(MAX_STEPS + 1), "integrator.substeps"),
        (rosw(MAX_STEPS + 1), "integrator.steps"),
        (rosw(usize::MAX), "integrator.steps"),
    ] {
        match Plant::<Model, 3, 4>::new(s, settings(integrator)) {
            Err(PlantError::Settings { setting, .. }) => assert_eq!(setting, name),
            other => panic!("{integrator:?}: {other:?}"),
        }
    }
    for ts in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        let st = PlantSettings {
            ts,
            ..settings(rosw(2))
        };
        assert!(matches!(
            Plant::<Model, 3, 4>::new(s, st),
            Err(PlantError::Settings { setting: "ts", .. })
        ));
    }
    for z in [-0.1, f64::NAN, f64::INFINITY] {
        let st = PlantSettings {
            damping_ratio: z,
            ..settings(rosw(2))
        };
        assert!(matches!(
            Plant::<Model, 3, 4>::new(s, st),
            Err(PlantError::Settings {
                setting: "damping_ratio",
                ..
            })
        ));
    }
    // A step far too long for the explicitly treated elastic modes: an error, not a panic
    // and not a non-finite Ok state.
    let st = PlantSettings {
        ts: 5.0,
        ..settings(rosw(1))
    };
    let mut plant = Plant::<Model, 3, 4>::new(s, st).unwrap();
    let v = V3::new(50.0, -50.0, 50.0);
    for _ in 0..50 {
        match plant.step(&v) {
            Ok(()) => assert!(plant.state().is_finite()),
            Err(_) => break,
        }
    }
    // The CLI refuses an out-of-range step count before running.
    for integrator in [rk4(0), rosw(0), rosw(sim::MAX_SUBSTEPS + 1)] {
        let o = Options {
            integrator,
            ..sim::flebot2_options()
        };
        assert!(
            o.validate::<Model, 3, 4>(sim::flebot2()).is_err(),
            "{integrator:?}"
        );
    }
}

/// The generated forward dynamics (`ArmModel::forward_dynamics`, the plant's only model
/// evaluation) against the hand-written block Schur solve on the separate generated model
/// functions (`Plant::dynamics_reference`), to 1e-12 normwise relative, with random forces
/// and non-negative diagonal shifts (an implicit stage's γhC), over the working region.
mod forward_dynamics {
    use super::*;
    use proptest::prelude::*;

    fn check<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
        theta: &[f64],
        v: &[f64],
        shift: f64,
    ) -> Result<(), TestCaseError> {
        let sv = |x: &[f64]| SVector::<f64, NR>::from_iterator(x.iter().copied());
        let sf = |x: &[f64]| SVector::<f64, NF>::from_iterator(x.iter().copied());
        let s = PlantState {
            theta: sv(theta),
            e: sf(&v[..NF]).map(|x| 0.02 * x),
            theta_dot: sv(&v[NF..NF + NR]).map(|x| 2.0 * x),
            e_dot: sf(&v[NF + NR..2 * NF + NR]).map(|x| 0.3 * x),
        };
        let plant = Plant::<A, NR, NF>::new(
            PlantState::at_rest(s.theta, s.e),
            PlantSettings::for_model::<A, NR, NF>(),
        )
        .expect("plant");
        let f_theta = sv(&v[2 * NF + NR..2 * NF + 2 * NR]).map(|x| 20.0 * x);
        let f_e = sf(&v[2 * NF + 2 * NR..3 * NF + 2 * NR]);
        let shift_theta = SVector::<f64, NR>::repeat(shift);
        let shift_e = SVector::<f64, NF>::repeat(0.01 * shift);
        let (a, b) = plant
            .dynamics(&s, &f_theta, &f_e, &shift_theta, &shift_e)
            .expect("generated");
        let (ra, rb) = plant
            .dynamics_reference(&s, &f_theta, &f_e, &shift_theta, &shift_e)
            .expect("reference");
        // Normwise over q̈ = [θ̈; ë] (one block can be round-off while the other is not).
        let scale = a.amax().max(b.amax()).max(ra.amax()).max(rb.amax());
        let err = (a - ra).amax().max((b - rb).amax()) / scale;
        prop_assert!(err <= 1e-12, "q_ddot differs by {err:.3e} at {s:?}");
        Ok(())
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 256, failure_persistence: None, ..ProptestConfig::default() })]
        #[test]
        fn flebot2_generated_equals_reference(
            theta in (-3.0..3.0f64, -0.2..1.4f64, -2.4..-0.4f64),
            v in proptest::collection::vec(-1.0..1.0f64, 18),
            shift in prop_oneof![Just(0.0), 0.0..0.5f64],
        ) {
            check::<Model, 3, 4>(&[theta.0, theta.1, theta.2], &v, shift)?;
        }

        #[test]
        fn planar2_generated_equals_reference(
            theta in (-3.0..3.0f64, 0.3..2.8f64),
            v in proptest::collection::vec(-1.0..1.0f64, 7),
            shift in prop_oneof![Just(0.0), 0.0..0.5f64],
        ) {
            check::<flebot_models::planar2::Model, 2, 1>(&[theta.0, theta.1], &v, shift)?;
        }
    }
}
