//! Runs N pose-law ticks, or one part of them, on the inputs of benches/pose_tick.rs, for an
//! instruction count under callgrind (where the pose tick's instructions go):
//!
//! ```text
//! cargo build --release --example pose_tick_once
//! valgrind --tool=callgrind target/release/examples/pose_tick_once ur5 tick 2000
//! ```
//!
//! Arms: `ur5` (models/ur5_flex.toml) and `panda` (models/panda_flex.toml, its posture
//! objective on). Parts: `tick` (`PoseController::tick`), `reference` (its reference path,
//! `PoseController::tick_reference`), `terms` (the generated `pose_terms` alone), `so3`
//! (what the tick computes of SO(3): `log(R_r Rᵀ)`, `J_r(φ)`), `zoh` (the full law's exact
//! ZOH model, `fast::zoh`), `design` (`fast::zoh` then `fast::design`), `none` (setup only);
//! and `time` (not for callgrind: the wall time per tick of `tick` and `tick_reference`, the
//! fastest of alternating blocks of 1 000 ticks, `pose_tick_once ur5 time 400000`).
//! Instructions per tick = the difference of the totals of two runs with different N,
//! divided by the difference of N (setup cancels).

use std::hint::black_box;

use flebot_runtime::controller::{PoseController, PoseState};
use flebot_runtime::{fast, so3, Measurement, PoseModel};
use nalgebra::{Matrix3, SMatrix, SVector};

#[allow(dead_code)]
#[path = "../benches/common/pose.rs"]
mod pose;
use pose::*;

fn run<U: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    theta0: [f64; NR],
    spec: &str,
    what: &str,
    n: usize,
) -> f64 {
    let cases = pose_cases::<U, NR, NF>(theta0);
    let s = pose_settings::<U, NR, NF>(spec);
    let mut ctl = PoseController::<U, NR, NF>::new(s).expect("controller");
    let model = U::default();
    let mut sum = 0.0;
    let terms = |m: &Measurement<NR, NF>| {
        let (mut p, mut r) = (SVector::<f64, 3>::zeros(), Matrix3::zeros());
        let (mut jt, mut je) = (
            SMatrix::<f64, 6, NR>::zeros(),
            SMatrix::<f64, 6, NF>::zeros(),
        );
        let (mut m21, mut m22, mut k22) = (SMatrix::zeros(), SMatrix::zeros(), SMatrix::zeros());
        let (mut g2, mut h2, mut bias) = (SVector::zeros(), SVector::zeros(), SVector::zeros());
        model.pose_terms(
            &m.theta,
            &m.e,
            &m.theta_dot,
            &mut p,
            &mut r,
            &mut jt,
            &mut je,
            &mut m21,
            &mut m22,
            &mut k22,
            &mut g2,
            &mut h2,
            &mut bias,
        );
        (p, r, jt, m21, m22, k22)
    };
    for i in 0..n {
        let (m, r) = black_box(&cases[i % N_CASES]);
        sum += match what {
            "tick" => {
                ctl.set_state(PoseState::default());
                black_box(ctl.tick(m, r).expect("tick")).v_ref[0]
            }
            "reference" => {
                ctl.set_state(PoseState::default());
                black_box(ctl.tick_reference(m, r).expect("tick")).v_ref[0]
            }
            "terms" => black_box(terms(m)).0[0],
            "so3" => {
                let (_, rot, ..) = terms(m);
                let phi = so3::log(&(r.r * rot.transpose()));
                black_box(so3::right_jacobian(&phi))[0]
            }
            "zoh" => {
                let (_, _, _, m21, m22, k22) = terms(m);
                black_box(fast::zoh(&m22, &k22, &m21, s.ts).expect("zoh"))
                    .ad
                    .a[0]
            }
            "design" => {
                let (_, _, _, m21, m22, k22) = terms(m);
                let z = fast::zoh(&m22, &k22, &m21, s.ts).expect("zoh");
                black_box(fast::design(&z, s.radius, &s.omega).expect("design")).k1[0]
            }
            "time" => return race(&mut ctl, &cases, n),
            "none" => 0.0,
            other => panic!("unknown part `{other}`"),
        };
    }
    sum
}

/// `time`: the wall time per tick of `tick` and `tick_reference`, alternating blocks of 1 000
/// ticks of each, the fastest block of each (the one least disturbed by other processes on a
/// shared machine), printed in ns per tick.
fn race<U: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    ctl: &mut PoseController<U, NR, NF>,
    cases: &[(
        Measurement<NR, NF>,
        flebot_runtime::controller::PoseReference,
    )],
    n: usize,
) -> f64 {
    const BLOCK: usize = 1000;
    let mut best = [f64::INFINITY; 2];
    let mut sum = 0.0;
    for _ in 0..(n / BLOCK).max(1) {
        for (k, b) in best.iter_mut().enumerate() {
            let t0 = std::time::Instant::now();
            for i in 0..BLOCK {
                let (m, r) = black_box(&cases[i % N_CASES]);
                ctl.set_state(PoseState::default());
                let c = if k == 0 {
                    ctl.tick(m, r)
                } else {
                    ctl.tick_reference(m, r)
                };
                sum += black_box(c.expect("tick")).v_ref[0];
            }
            *b = b.min(t0.elapsed().as_secs_f64() * 1e9 / BLOCK as f64);
        }
    }
    println!(
        "tick {:.0} ns, tick_reference {:.0} ns (the fastest of {} blocks of {BLOCK})",
        best[0],
        best[1],
        (n / BLOCK).max(1)
    );
    sum
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arm = args.get(1).map(String::as_str).unwrap_or("ur5");
    let what = args.get(2).map(String::as_str).unwrap_or("tick");
    let n: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let sum = match arm {
        "ur5" => run::<flebot_models::ur5_flex::Model, 6, 2>(
            UR5_THETA0,
            flebot_models::UR5_FLEX_TOML,
            what,
            n,
        ),
        "panda" => run::<flebot_models::panda_flex::Model, 7, 2>(
            PANDA_THETA0,
            flebot_models::PANDA_FLEX_TOML,
            what,
            n,
        ),
        other => panic!("unknown arm `{other}` (ur5 or panda)"),
    };
    println!("{sum}");
}
