//! One controller tick of FLEBOT II, four ways (see benches/common/mod.rs):
//! `generated` (the runtime's `Controller::tick` on the fully folded module;
//! `generated_runtime_mp` with the payload a run-time parameter, `generated_runtime_all` with
//! every mass and stiffness one), `nalgebra_static` and `nalgebra_dynamic`
//! (the same law by hand on fixed-size and heap matrices, from the generated non-fused model
//! functions, with `try_inverse` and the SVD pseudo-inverse), and `interpreter` (the IR
//! interpreter evaluating the model each tick, then the heap law). `full_law` is the full law
//! of issue 13 on the same model (its design every tick), `full_law_learning` with its online
//! payload estimate, `full_law_observed` the observed full law of issue 29 (the learning one
//! plus the stiffness scale and the Kalman filter of the fast state), `full_law_observed_lq`
//! the same with its LQ gain (Newton on the Riccati equation every tick). `tests/control/bench_impls.rs`
//! checks that all four give the same command to 1e-9.
//!
//! Inputs: a fixed seeded list of 64 states of the working region, cycled (no setup in the
//! timed loop).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};

mod common;
#[path = "../tests/oracles/full_law.rs"]
mod full_law_oracle;
use common::*;

const N_CASES: usize = 64;
const SEED: u64 = 0x5EED;

fn tick(c: &mut Criterion) {
    let cases = cases(N_CASES, SEED);
    let mut gen: Generated = Generated::new();
    let mut gen_mp: Generated<flebot_models::flebot2::Model> = Generated::new();
    let mut gen_all: Generated<flebot_models::flebot2_all::Model> = Generated::new();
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
    g.bench_function("handwritten", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(gen.tick_reference(black_box(&cases[i])))
        })
    });
    g.bench_function("generated_runtime_mp", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(gen_mp.tick(black_box(&cases[i])))
        })
    });
    g.bench_function("generated_runtime_all", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(gen_all.tick(black_box(&cases[i])))
        })
    });
    let mut full: Full = Full::new();
    g.bench_function("full_law", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(full.tick(black_box(&cases[i])))
        })
    });
    let mut learning = Full::learning();
    g.bench_function("full_law_learning", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(learning.tick(black_box(&cases[i])))
        })
    });
    let mut observed = Full::observed();
    g.bench_function("full_law_observed", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(observed.tick(black_box(&cases[i])))
        })
    });
    let mut observed_lq = Full::observed_lq();
    g.bench_function("full_law_observed_lq", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            black_box(observed_lq.tick(black_box(&cases[i])))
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
    // The cost of changing a run-time parameter: checks and the parameter-only work.
    let mut g = c.benchmark_group("set_params");
    let mut mp = flebot_models::flebot2::Model::default();
    let mut all = flebot_models::flebot2_all::Model::default();
    let (p_mp, p_all) = (*mp.params(), *all.params());
    g.bench_function("runtime_mp", |b| {
        b.iter(|| black_box(mp.set_params(black_box(p_mp))))
    });
    g.bench_function("runtime_all", |b| {
        b.iter(|| black_box(all.set_params(black_box(p_all))))
    });
    g.finish();
}

/// Where the time of a tick goes: the model evaluation and the law of each implementation,
/// separately (the law on precomputed model terms).
fn tick_parts(c: &mut Criterion) {
    use flebot_models::flebot2_folded::Model;
    use flebot_runtime::{ArmModel, ControlModel, ControlTerms};
    let model = Model::default();
    let cases = cases(N_CASES, SEED);
    let gen: Generated = Generated::new();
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
            black_box(ControlModel::control_terms(
                &model,
                &m.theta,
                &m.e,
                &m.theta_dot,
                &mut out,
            ))
            .ok();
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
    // The full law's design alone (exact ZOH + minimum-energy gain) on precomputed terms:
    // the runtime's fixed-size block form, and the general DMatrix one of `flebot eval`
    // (matrix exponential, Kronecker Stein solve).
    let fast_terms: Vec<ControlTerms<NR, NF>> = cases
        .iter()
        .map(|c| {
            let mut t = ControlTerms::<NR, NF>::default();
            let (e0, rate0) = (nalgebra::SVector::zeros(), nalgebra::SVector::zeros());
            ControlModel::control_terms(&model, &c.m.theta, &e0, &rate0, &mut t).expect("regular");
            t
        })
        .collect();
    let omega = nalgebra::SVector::<f64, NR>::from(
        <Model as ArmModel<NR, NF>>::DRIVERS.expect("drivers").omega,
    );
    let radius = flebot_runtime::controller::DEFAULT_FULL_RADIUS;
    let ts = <Model as ArmModel<NR, NF>>::TS;
    g.bench_function("full_design", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            let t = black_box(&fast_terms[i]);
            let z = flebot_runtime::fast::zoh(&t.m22_0, &t.k22_0, &t.m21_0, ts).expect("zoh");
            black_box(flebot_runtime::fast::design(&z, radius, &omega)).ok();
        })
    });
    let dyn_fast: Vec<_> = fast_terms
        .iter()
        .map(|t| {
            let d = |m: &[f64], r, c| nalgebra::DMatrix::from_column_slice(r, c, m);
            (
                d(t.m22_0.as_slice(), NF, NF),
                d(t.k22_0.as_slice(), NF, NF),
                d(t.m21_0.as_slice(), NF, NR),
            )
        })
        .collect();
    g.bench_function("full_design_dmatrix", |b| {
        b.iter(|| {
            i = (i + 1) % N_CASES;
            let (m22, k22, m21) = black_box(&dyn_fast[i]);
            let (ad, bd) = crate::full_law_oracle::full_law_zoh(m22, k22, m21, ts).expect("zoh");
            black_box(crate::full_law_oracle::full_law_gain(
                &ad,
                &bd,
                omega.as_slice(),
                radius,
            ));
        })
    });
    g.finish();
}

criterion_group!(benches, tick, tick_parts);
criterion_main!(benches);
