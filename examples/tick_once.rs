//! Runs N controller ticks of one implementation (benches/common/mod.rs) over the benchmark's
//! seeded inputs, for an instruction count under callgrind:
//!
//! ```text
//! cargo build --release --example tick_once
//! valgrind --tool=callgrind target/release/examples/tick_once generated 10000
//! ```
//!
//! Implementations: `generated` (the fully folded module), `handwritten` (its reference tick,
//! `Controller::tick_reference`), `generated_runtime_mp` (the payload
//! at run time), `generated_runtime_all` (every mass and stiffness at run time),
//! `nalgebra_static`, `nalgebra_dynamic`, `interpreter`, `full_law`, `full_law_runtime_mp` and
//! `full_law_learning` (the full law of issue 13; the last two with the payload at run time,
//! the last with its payload estimate), `full_law_observed` and `full_law_observed_lq` (the
//! observed full law of issue 29 with its minimum-energy and its LQ gain), `none` (setup
//! only), and
//! `plant_step`: N steps of the plant over one sampling period each, from benches/sim.rs's
//! moving state at the holding voltage (the `sim/plant_step` benchmark: the default
//! integrator), and `plant_step_rk4_64` the same with RK4 at Ts/64 (`sim/plant_step_rk4_64`). Instructions per tick = the difference of the totals of two runs with
//! different N, divided by the difference of N (setup cancels).

use std::hint::black_box;

#[path = "../benches/common/mod.rs"]
mod common;
use common::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(String::as_str).unwrap_or("generated");
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let cases = cases(64, 0x5EED);
    let mut gen: Generated = Generated::new();
    let law = gen.law();
    let mut sum = 0.0;
    match which {
        "generated" => {
            for i in 0..n {
                let c = gen.tick(black_box(&cases[i % 64])).expect("tick");
                sum += black_box(c).v_ref[0];
            }
        }
        "handwritten" => {
            for i in 0..n {
                let c = gen.tick_reference(black_box(&cases[i % 64])).expect("tick");
                sum += black_box(c).v_ref[0];
            }
        }
        "generated_runtime_mp" => {
            let mut g: Generated<flebot_models::flebot2::Model> = Generated::new();
            for i in 0..n {
                let c = g.tick(black_box(&cases[i % 64])).expect("tick");
                sum += black_box(c).v_ref[0];
            }
        }
        "generated_runtime_all" => {
            let mut g: Generated<flebot_models::flebot2_all::Model> = Generated::new();
            for i in 0..n {
                let c = g.tick(black_box(&cases[i % 64])).expect("tick");
                sum += black_box(c).v_ref[0];
            }
        }
        "nalgebra_static" => {
            let s = Static { law };
            for i in 0..n {
                sum += black_box(s.tick(black_box(&cases[i % 64])).expect("tick")).v_ref[0];
            }
        }
        "nalgebra_dynamic" => {
            let d = Dynamic::new(&law);
            for i in 0..n {
                sum += black_box(d.tick(black_box(&cases[i % 64])).expect("tick")).v_ref[0];
            }
        }
        "interpreter" => {
            let mut it = Interp::new(&law);
            for i in 0..n {
                sum += black_box(it.tick(black_box(&cases[i % 64])).expect("tick")).v_ref[0];
            }
        }
        "full_law" => {
            let mut f: Full = Full::new();
            for i in 0..n {
                let c = f.tick(black_box(&cases[i % 64])).expect("tick");
                sum += black_box(c).v_ref[0];
            }
        }
        "full_law_runtime_mp" | "full_law_learning" => {
            let mut f = if which == "full_law_learning" {
                Full::learning()
            } else {
                Full::<flebot_models::flebot2::Model>::new()
            };
            for i in 0..n {
                let c = f.tick(black_box(&cases[i % 64])).expect("tick");
                sum += black_box(c).v_ref[0];
            }
        }
        "full_law_observed" | "full_law_observed_lq" => {
            // issue 29: the observed full law (observer, payload and stiffness learnt), with
            // the minimum-energy or the LQ gain.
            let mut f = if which == "full_law_observed_lq" {
                Full::observed_lq()
            } else {
                Full::observed()
            };
            for i in 0..n {
                let c = f.tick(black_box(&cases[i % 64])).expect("tick");
                sum += black_box(c).v_ref[0];
            }
        }
        "plant_step" => sum = plant_steps(n, None),
        "plant_step_rk4_64" => sum = plant_steps(n, Some(64)),
        "none" => {}
        other => {
            eprintln!("unknown implementation `{other}`: generated, handwritten, generated_runtime_mp, generated_runtime_all, nalgebra_static, nalgebra_dynamic, interpreter, plant_step, plant_step_rk4_64, none");
            std::process::exit(2);
        }
    }
    println!("{which} x {n}: checksum {sum:.6e}");
}

/// N plant steps (one Ts each) as `sim/plant_step` does them (RK4 with `rk4` substeps, or the
/// default integrator); returns a checksum.
fn plant_steps(n: usize, rk4: Option<usize>) -> f64 {
    use flebot_models::flebot2::Model;
    use flebot_runtime::plant::{
        holding_voltage, static_equilibrium, Integrator, Plant, PlantSettings,
    };
    type V3 = nalgebra::SVector<f64, 3>;
    // Trial 1's start, from the experiment (experiments/flebot2-trials.toml).
    let start = &flebot::simulate::flebot2().experiment.start;
    let start = static_equilibrium(
        &Model::default(),
        &V3::from_column_slice(&start.tip),
        &V3::from_column_slice(&start.guess),
    )
    .expect("static equilibrium");
    let v_hold = holding_voltage(&Model::default(), &start.theta, &start.e).expect("drivers");
    let mut moving = start;
    moving.theta_dot = V3::new(0.4, -0.3, 0.5);
    moving.e_dot = nalgebra::SVector::<f64, 4>::new(0.02, -0.01, 0.015, -0.02);
    let mut settings = PlantSettings::for_model::<Model, 3, 4>();
    if let Some(substeps) = rk4 {
        settings.integrator = Integrator::Rk4 { substeps };
    }
    let mut plant = Plant::<Model, 3, 4>::new(start, settings).expect("plant");
    let mut sum = 0.0;
    for _ in 0..n {
        plant.set_state(black_box(moving));
        black_box(plant.step(black_box(&v_hold))).ok();
        sum += plant.state().theta[0];
    }
    sum
}
