//! Single model functions of FLEBOT II: each generated function against the general
//! implementation it is tested against (benches/common/mod.rs; `tests/control/bench_impls.rs` checks
//! that they agree):
//! - `mass_matrix`: `Σ m J_bᵀ J_b + diag(I_m, 0)` with body Jacobians by central differences
//!   of the generated `body_positions`, on `DMatrix`;
//! - `coriolis`: `Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q` with `∂M/∂q` by central differences of the generated
//!   `mass_matrix`, on `DMatrix`;
//! - `jacobians`: central differences of the generated `tip_position`, on `DMatrix`;
//! - `r_matrix`: `M21⁺ M22` with the SVD pseudo-inverse, on `DMatrix` and on fixed-size types
//!   (M21, M22 from the generated `mass_matrix` at e = 0);
//! - `gains`: eq (46) on `DMatrix` from the generated M22 and K22 at e = 0.
//!
//! Inputs: 64 seeded states of the working region, cycled.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use flebot_models::flebot2 as gen;

mod common;
use common::*;

const N: usize = 64;

fn model(c: &mut Criterion) {
    let xs = states(N, 0xF00D);
    let inertia = Inertia::flebot2();
    let dlaw = DynLaw::of(&<Generated>::new().law());
    let mut i = 0usize;
    let mut next = || {
        i = (i + 1) % N;
        black_box(&xs[i])
    };

    let mut g = c.benchmark_group("mass_matrix");
    g.bench_function("generated", |b| {
        b.iter(|| {
            let (th, e, _, _) = next();
            let (mut m11, mut m12, mut m21, mut m22) =
                (M33::zeros(), M34::zeros(), M43::zeros(), M44::zeros());
            gen::Model::default().mass_matrix(th, e, &mut m11, &mut m12, &mut m21, &mut m22);
            black_box((m11, m12, m21, m22))
        })
    });
    g.bench_function("sum_mjtj_fd", |b| {
        b.iter(|| {
            let (th, e, _, _) = next();
            black_box(mass_matrix_general(&inertia, th, e))
        })
    });
    g.finish();

    let mut g = c.benchmark_group("coriolis");
    g.bench_function("generated", |b| {
        b.iter(|| {
            let (th, e, td, ed) = next();
            let (mut h1, mut h2) = (V3::zeros(), V4::zeros());
            gen::Model::default().coriolis(th, e, td, ed, &mut h1, &mut h2);
            black_box((h1, h2))
        })
    });
    g.bench_function("dm_dq_fd", |b| {
        b.iter(|| {
            let (th, e, td, ed) = next();
            black_box(coriolis_general(th, e, td, ed))
        })
    });
    g.finish();

    let mut g = c.benchmark_group("jacobians");
    g.bench_function("generated", |b| {
        b.iter(|| {
            let (th, e, _, _) = next();
            let (mut j, mut je) = (M33::zeros(), M34::zeros());
            gen::Model::default().jacobians(th, e, &mut j, &mut je);
            black_box((j, je))
        })
    });
    g.bench_function("central_fd", |b| {
        b.iter(|| {
            let (th, e, _, _) = next();
            black_box(jacobians_fd(th, e))
        })
    });
    g.finish();

    let mut g = c.benchmark_group("r_matrix");
    g.bench_function("generated", |b| {
        b.iter(|| {
            let (th, _, _, _) = next();
            let mut r = M34::zeros();
            black_box(gen::Model::default().r_matrix(th, &mut r)).ok();
            black_box(r)
        })
    });
    g.bench_function("svd_static", |b| {
        b.iter(|| {
            let (th, _, _, _) = next();
            black_box(r_matrix_svd_static(th))
        })
    });
    g.bench_function("svd_dynamic", |b| {
        b.iter(|| {
            let (th, _, _, _) = next();
            black_box(r_matrix_svd_dynamic(th))
        })
    });
    g.finish();

    let mut g = c.benchmark_group("gains");
    g.bench_function("generated", |b| {
        b.iter(|| {
            let (th, _, _, _) = next();
            let (mut k1, mut k2) = (M44::zeros(), M44::zeros());
            gen::Model::default().gains(th, &mut k1, &mut k2);
            black_box((k1, k2))
        })
    });
    g.bench_function("eq46_dynamic", |b| {
        b.iter(|| {
            let (th, _, _, _) = next();
            black_box(gains_general(&dlaw, th))
        })
    });
    g.finish();
}

criterion_group!(benches, model);
criterion_main!(benches);
