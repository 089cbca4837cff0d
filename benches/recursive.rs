//! The recursive module of the imported arm6 (composite-rigid-body M, recursive Newton–Euler
//! h, composite gravity, the tip Jacobian from the spatial frames, forward dynamics by the
//! LDLᵀ of the recursive M) against the Lagrangian module of the same spec, in the same run:
//!
//! ```text
//! cargo bench --features bench,lagrange-peers --bench recursive -- --warm-up-time 1 --measurement-time 3
//! ```
//!
//! Inputs: 64 seeded states (θ in ±π, e in ±2 cm, rates in ±2), cycled.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use flebot_runtime::nalgebra::{SMatrix, SVector};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};

const N: usize = 64;

type State<const NR: usize, const NF: usize> = (
    SVector<f64, NR>,
    SVector<f64, NF>,
    SVector<f64, NR>,
    SVector<f64, NF>,
);

fn states<const NR: usize, const NF: usize>(seed: u64) -> Vec<State<NR, NF>> {
    let mut rng = SmallRng::seed_from_u64(seed);
    (0..N)
        .map(|_| {
            (
                SVector::from_fn(|_, _| rng.random_range(-3.1..3.1)),
                SVector::from_fn(|_, _| rng.random_range(-0.02..0.02)),
                SVector::from_fn(|_, _| rng.random_range(-2.0..2.0)),
                SVector::from_fn(|_, _| rng.random_range(-0.05..0.05)),
            )
        })
        .collect()
}

/// One criterion group per function, `recursive` and `lagrange` in it.
macro_rules! arm {
    ($c:expr, $name:literal, $rec:path, $lag:path, $nr:literal, $nf:literal) => {{
        use $lag as lag;
        use $rec as rec;
        let xs = states::<$nr, $nf>(0xF00D);
        let (mr, ml) = (rec::Model::default(), lag::Model::default());
        let mut i = 0usize;
        let mut next = || {
            i = (i + 1) % N;
            black_box(&xs[i])
        };
        macro_rules! both {
            ($f:literal, |$m:ident, $s:ident| $body:expr) => {{
                let mut g = $c.benchmark_group(concat!($name, "/", $f));
                g.bench_function("recursive", |b| {
                    b.iter(|| {
                        let $m = &mr;
                        let $s = next();
                        black_box($body)
                    })
                });
                g.bench_function("lagrange", |b| {
                    b.iter(|| {
                        let $m = &ml;
                        let $s = next();
                        black_box($body)
                    })
                });
                g.finish();
            }};
        }
        both!("mass_matrix", |m, s| {
            let mut o = (
                SMatrix::<f64, $nr, $nr>::zeros(),
                SMatrix::<f64, $nr, $nf>::zeros(),
                SMatrix::<f64, $nf, $nr>::zeros(),
                SMatrix::<f64, $nf, $nf>::zeros(),
            );
            m.mass_matrix(&s.0, &s.1, &mut o.0, &mut o.1, &mut o.2, &mut o.3);
            o
        });
        both!("coriolis", |m, s| {
            let mut o = (SVector::<f64, $nr>::zeros(), SVector::<f64, $nf>::zeros());
            m.coriolis(&s.0, &s.1, &s.2, &s.3, &mut o.0, &mut o.1);
            o
        });
        both!("gravity", |m, s| {
            let mut o = (SVector::<f64, $nr>::zeros(), SVector::<f64, $nf>::zeros());
            m.gravity(&s.0, &s.1, &mut o.0, &mut o.1);
            o
        });
        both!("jacobians", |m, s| {
            let mut o = (
                SMatrix::<f64, 3, $nr>::zeros(),
                SMatrix::<f64, 3, $nf>::zeros(),
            );
            m.jacobians(&s.0, &s.1, &mut o.0, &mut o.1);
            o
        });
        both!("forward_dynamics", |m, s| {
            let mut o = (SVector::<f64, $nr>::zeros(), SVector::<f64, $nf>::zeros());
            let f = (SVector::<f64, $nr>::zeros(), SVector::<f64, $nf>::zeros());
            let r = m.forward_dynamics(
                &s.0, &s.1, &s.2, &s.3, &f.0, &f.1, &f.0, &f.1, &mut o.0, &mut o.1,
            );
            (r.is_ok(), o)
        });
    }};
}

fn recursive(c: &mut Criterion) {
    arm!(
        c,
        "arm6",
        flebot_models::arm6,
        flebot_models::lagrange::arm6,
        6,
        0
    );
}

criterion_group!(benches, recursive);
criterion_main!(benches);
