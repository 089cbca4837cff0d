//! The flebot side of the peer benchmark (benches/peer/README.md "flebot vs Pinocchio: time"):
//! `peer_bench.py` makes a crate of this file for each arm exactly as README "Your own arm"
//! shows (the arm's spec, `build.rs` calling `flebot_codegen::compile_spec`, a release build)
//! with `__MODEL__` replaced by the spec's model name, and runs it on the states file it gives
//! Pinocchio's side. It times the generated `mass_matrix`, `coriolis`, `gravity`,
//! `forward_dynamics`, `jacobians` and `tip_position`: the minimum over ROUNDS rounds of the
//! mean time per call over the states, and prints one JSON object (the nanoseconds per call,
//! and the values at the first state for the driver to check against Pinocchio's).
//!
//!     peer-arm STATES ROUNDS

use std::hint::black_box;
use std::time::Instant;

use flebot_runtime::nalgebra::{SMatrix, SVector};

pub mod arm {
    flebot_runtime::include_model!("__MODEL__");
}

const N: usize = arm::N_R;
const F: usize = arm::N_F;
const P: usize = arm::M;

fn time(rounds: usize, n: usize, mut f: impl FnMut(usize)) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        let t = Instant::now();
        for i in 0..n {
            f(i);
        }
        best = best.min(t.elapsed().as_secs_f64() * 1e9 / n as f64);
    }
    best
}

fn json<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> String {
    let rows: Vec<String> = (0..R)
        .map(|i| {
            let r: Vec<String> = (0..C).map(|j| format!("{:?}", m[(i, j)])).collect();
            format!("[{}]", r.join(", "))
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let text = std::fs::read_to_string(&args[1]).expect("the states file");
    let rounds: usize = args[2].parse().expect("ROUNDS");
    let mut it = text
        .split_whitespace()
        .map(|t| t.parse::<f64>().expect("a number"));
    let (n, nq) = (it.next().unwrap() as usize, it.next().unwrap() as usize);
    assert_eq!(nq, N, "the states have {nq} coordinates, the arm {N}");
    let mut next = || SVector::<f64, N>::from_fn(|_, _| it.next().expect("a state"));
    let mut states = Vec::with_capacity(n);
    for _ in 0..n {
        let (q, v, tau) = (next(), next(), next());
        states.push((q, v, tau));
    }
    let model = arm::Model::default();
    let (e, e0) = (SVector::<f64, F>::zeros(), SVector::<f64, F>::zeros());
    let zero = SVector::<f64, N>::zeros();
    let (mut m11, mut m12, mut m21, mut m22) = (
        SMatrix::<f64, N, N>::zeros(),
        SMatrix::<f64, N, F>::zeros(),
        SMatrix::<f64, F, N>::zeros(),
        SMatrix::<f64, F, F>::zeros(),
    );
    let (mut h1, mut h2) = (SMatrix::<f64, N, 1>::zeros(), SMatrix::<f64, F, 1>::zeros());
    let (mut g1, mut g2) = (SMatrix::<f64, N, 1>::zeros(), SMatrix::<f64, F, 1>::zeros());
    let (mut qdd, mut edd) = (SMatrix::<f64, N, 1>::zeros(), SMatrix::<f64, F, 1>::zeros());
    let (mut jt, mut je) = (SMatrix::<f64, P, N>::zeros(), SMatrix::<f64, P, F>::zeros());
    let mut p = SMatrix::<f64, P, 1>::zeros();
    let s = &states;
    let t_m = time(rounds, n, |i| {
        model.mass_matrix(
            black_box(&s[i].0),
            &e,
            &mut m11,
            &mut m12,
            &mut m21,
            &mut m22,
        );
        black_box(&mut m11);
    });
    let t_h = time(rounds, n, |i| {
        model.coriolis(
            black_box(&s[i].0),
            &e,
            black_box(&s[i].1),
            &e0,
            &mut h1,
            &mut h2,
        );
        black_box(&mut h1);
    });
    let t_g = time(rounds, n, |i| {
        model.gravity(black_box(&s[i].0), &e, &mut g1, &mut g2);
        black_box(&mut g1);
    });
    let t_fd = time(rounds, n, |i| {
        let r = model.forward_dynamics(
            black_box(&s[i].0),
            &e,
            black_box(&s[i].1),
            &e0,
            black_box(&s[i].2),
            &e0,
            &zero,
            &e0,
            &mut qdd,
            &mut edd,
        );
        let _ = black_box(r);
        black_box(&mut qdd);
    });
    let t_j = time(rounds, n, |i| {
        model.jacobians(black_box(&s[i].0), &e, &mut jt, &mut je);
        black_box(&mut jt);
    });
    let t_p = time(rounds, n, |i| {
        model.tip_position(black_box(&s[i].0), &e, &mut p);
        black_box(&mut p);
    });
    // The values at the first state.
    let (q, v, tau) = &states[0];
    model.mass_matrix(q, &e, &mut m11, &mut m12, &mut m21, &mut m22);
    model.coriolis(q, &e, v, &e0, &mut h1, &mut h2);
    model.gravity(q, &e, &mut g1, &mut g2);
    model
        .forward_dynamics(q, &e, v, &e0, tau, &e0, &zero, &e0, &mut qdd, &mut edd)
        .expect("forward dynamics at the first state");
    model.jacobians(q, &e, &mut jt, &mut je);
    model.tip_position(q, &e, &mut p);
    println!(
        "{{\"ns\": {{\"mass_matrix\": {t_m:.3}, \"coriolis\": {t_h:.3}, \"gravity\": {t_g:.3}, \
         \"forward_dynamics\": {t_fd:.3}, \"jacobians\": {t_j:.3}, \"tip_position\": {t_p:.3}}}, \
         \"states\": {n}, \"rounds\": {rounds}, \"first\": {{\"M\": {}, \"h\": {}, \"g\": {}, \
         \"qdd\": {}, \"J\": {}, \"p\": {}}}}}",
        json(&m11),
        json(&h1.transpose()),
        json(&g1.transpose()),
        json(&qdd.transpose()),
        json(&jt),
        json(&p.transpose())
    );
}
