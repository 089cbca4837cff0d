//! The closed loop's other costs: one plant step (one sampling period Ts = 7.8125 ms) with the
//! default integrator (`plant_step`: ROS34PW2 at Ts/8, 32 evaluations of the generated mass
//! matrix, Coriolis, elastic and gravity terms and a shifted block Schur solve) and with the
//! former default (`plant_step_rk4_64`: RK4 at Ts/64, 256 evaluations), the plant step plus
//! one controller tick, and the paper's trials 1 and 2 end to end (`flebot::simulate::run` with the default options: T = 4 s + 1.5 s hold
//! each, 2 × 704 ticks, static-equilibrium start, metrics; no recording).

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use flebot_models::flebot2::Model;
use flebot_runtime::controller::{Controller, Reference};
use flebot_runtime::plant::{
    holding_voltage, static_equilibrium, Integrator, Plant, PlantSettings, DEFAULT_SUBSTEPS,
};
use nalgebra::SVector;

type V3 = SVector<f64, 3>;

fn sim(c: &mut Criterion) {
    // The start of trial 1: at rest in static equilibrium, tip at the experiment's start point.
    let start = &flebot::simulate::flebot2().experiment.start;
    let start = static_equilibrium(
        &Model::default(),
        &V3::from_column_slice(&start.tip),
        &V3::from_column_slice(&start.guess),
    )
    .expect("static equilibrium");
    let v_hold =
        holding_voltage(&Model::default(), &start.theta, &start.e).expect("FLEBOT II has drivers");
    // A moving state: the same configuration with joint and deflection rates.
    let mut moving = start;
    moving.theta_dot = V3::new(0.4, -0.3, 0.5);
    moving.e_dot = SVector::<f64, 4>::new(0.02, -0.01, 0.015, -0.02);
    let mut plant =
        Plant::<Model, 3, 4>::new(start, PlantSettings::for_model::<Model, 3, 4>()).unwrap();
    let mut rk4 = Plant::<Model, 3, 4>::new(
        start,
        PlantSettings {
            integrator: Integrator::Rk4 {
                substeps: DEFAULT_SUBSTEPS,
            },
            ..PlantSettings::for_model::<Model, 3, 4>()
        },
    )
    .unwrap();
    let mut ctl = Controller::<Model, 3, 4>::from_spec().unwrap();
    let mut tip = V3::zeros();
    flebot_models::flebot2::Model::default().tip_position(&start.theta, &start.e, &mut tip);
    let r = Reference {
        p: tip,
        p_dot: V3::zeros(),
        p_ddot: V3::zeros(),
    };

    let mut g = c.benchmark_group("sim");
    g.bench_function("plant_step", |b| {
        b.iter(|| {
            plant.set_state(black_box(moving));
            black_box(plant.step(black_box(&v_hold))).ok();
            black_box(plant.state().theta)
        })
    });
    g.bench_function("plant_step_rk4_64", |b| {
        b.iter(|| {
            rk4.set_state(black_box(moving));
            black_box(rk4.step(black_box(&v_hold))).ok();
            black_box(rk4.state().theta)
        })
    });
    g.bench_function("plant_step_and_tick", |b| {
        b.iter(|| {
            plant.set_state(black_box(moving));
            ctl.reset();
            let m = plant.measure();
            let v = ctl.tick(&m, &r).map(|c| c.v_ref).unwrap_or(v_hold);
            black_box(plant.step(&v)).ok();
            black_box(plant.state().theta)
        })
    });
    g.finish();

    let mut g = c.benchmark_group("trial");
    g.sample_size(10);
    g.measurement_time(Duration::from_secs(8));
    let opts = flebot::simulate::flebot2_options();
    g.bench_function("trials_1_and_2", |b| {
        b.iter(|| {
            let trials = flebot::simulate::run(black_box(&opts)).expect("trials run");
            assert!(trials.iter().all(|t| t.stable));
            black_box(trials)
        })
    });
    g.finish();
}

criterion_group!(benches, sim);
criterion_main!(benches);
