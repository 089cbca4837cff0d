//! One controller tick of FLEBOT II, four ways (see benches/common/mod.rs):
//! `generated` (the runtime's `Controller::tick`), `nalgebra_static` and `nalgebra_dynamic`
//! (the same law by hand on fixed-size and heap matrices, from the generated non-fused model
//! functions, with `try_inverse` and the SVD pseudo-inverse), and `interpreter` (the IR
//! interpreter evaluating the model each tick, then the heap law). `tests/bench_impls.rs`
//! checks that all four give the same command to 1e-9.
//!
//! Inputs: a fixed seeded list of 64 states of the working region, cycled (no setup in the
//! timed loop).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};

mod common;
use common::*;

const N_CASES: usize = 64;
const SEED: u64 = 0x5EED;

fn tick(c: &mut Criterion) {
    let cases = cases(N_CASES, SEED);
    let mut gen = Generated::new();
    let law = gen.law();
    let stat = Static { law };
    let dynm = Dynamic::new(&law);
    let mut interp = Interp::new(&law);

    let mut g = c.benchmark_group("tick");
    let mut i = 0usize;
    g.bench_function("generated", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(gen.tick(black_box(&cases[i])))
        })
    });
    g.bench_function("nalgebra_static", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(stat.tick(black_box(&cases[i])))
        })
    });
    g.bench_function("nalgebra_dynamic", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(dynm.tick(black_box(&cases[i])))
        })
    });
    g.bench_function("interpreter", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(interp.tick(black_box(&cases[i])))
        })
    });
    g.finish();
}

/// Where the time of a tick goes: the model evaluation and the law of each implementation,
/// separately (the law on precomputed model terms).
fn tick_parts(c: &mut Criterion) {
    use flebot_models::flebot2::Model;
    use flebot_runtime::{ArmModel, ControlTerms};
    let cases = cases(N_CASES, SEED);
    let gen = Generated::new();
    let law = gen.law();
    let dynm = Dynamic::new(&law);
    let mut interp = Interp::new(&law);
    let sterms: Vec<StaticTerms> = cases.iter().map(|c| static_terms(&c.m)).collect();
    let dcases: Vec<DynCase> = cases.iter().map(DynCase::of).collect();
    let dterms: Vec<DynTerms> = dcases.iter().map(dyn_terms).collect();

    let mut g = c.benchmark_group("tick_parts");
    let mut i = 0usize;
    let mut out = ControlTerms::<NR, NF>::default();
    g.bench_function("generated_model", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            let m = &black_box(&cases[i]).m;
            black_box(Model::control_terms(&m.theta, &m.e, &m.theta_dot, &mut out)).ok();
            black_box(&out);
        })
    });
    g.bench_function("static_model", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(static_terms(&black_box(&cases[i]).m))
        })
    });
    g.bench_function("static_law", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(static_law(&law, black_box(&sterms[i]), &cases[i]))
        })
    });
    g.bench_function("dynamic_model", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            let d = DynCase::of(black_box(&cases[i]));
            black_box(dyn_terms(&d))
        })
    });
    g.bench_function("dynamic_law", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(dyn_law(&dynm.law, black_box(&dterms[i]), &dcases[i]))
        })
    });
    g.bench_function("interpreter_model", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            let d = DynCase::of(black_box(&cases[i]));
            black_box(interp.terms(&d))
        })
    });
    g.finish();
}

criterion_group!(benches, tick, tick_parts);
criterion_main!(benches);
