//! One pose-law tick on each pose demonstration, the flexible UR5 (`models/ur5_flex.toml`,
//! group `pose_tick`) and the flexible Panda with its posture objective
//! (`models/panda_flex.toml`, group `pose_tick_panda`), two ways, in one criterion run: `generated` (the runtime's `PoseController::tick`: the generated
//! `pose_terms`, the law on fixed-size matrices, the full law's design on the exact ZOH model
//! every tick) and `dmatrix` (the tests' `DMatrix` oracle of the same law,
//! `tests/oracles/pose_law.rs`, on the same generated `pose_terms`: an SVD pseudo-inverse, a
//! matrix exponential and a Kronecker-product Stein solve for the design, heap matrices). The
//! two agree to 1e-9 in closed loop (`tests/control/pose_law.rs`).
//!
//! Inputs: 64 seeded states about each demonstration's start (±0.3 rad per joint, deflections
//! of up to 2 mm, joint rates of up to 0.5 rad/s), the reference the tip frame 1 cm and
//! 10 mrad away, moving; the controllers' state reset every tick (no setup in the timed loop
//! but that copy). `cargo bench --features bench --bench pose_tick -- --warm-up-time 1 --measurement-time 3`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use flebot_runtime::controller::{PoseController, PoseReference, PoseSettings, PoseState, Posture};
use flebot_runtime::{so3, Measurement};
use nalgebra::{DVector, Matrix3, SVector, Vector3};
use rand::{RngExt, SeedableRng};

#[path = "../tests/oracles/full_law.rs"]
mod full_law_oracle;
#[allow(dead_code)]
#[path = "../tests/oracles/pose_law.rs"]
mod pose_oracle;

use pose_oracle::PoseOracle;

/// The two ticks of one arm, in a module of their own.
macro_rules! pose_bench {
    ($module:ident, $group:literal, $arm:path, $spec:path, $nr:literal, $nf:literal, $theta0:expr) => {
        mod $module {
            use super::*;

            type U = $arm;
            const NR: usize = $nr;
            const NF: usize = $nf;
            const N_CASES: usize = 64;
            const GROUP: &str = $group;
            const SPEC: &str = $spec;
            const THETA0: [f64; $nr] = $theta0;

            fn cases() -> Vec<(Measurement<NR, NF>, PoseReference)> {
                let model = U::default();
                let mut rng = rand::rngs::SmallRng::seed_from_u64(0x5EED);
                let theta0 = SVector::<f64, NR>::from(THETA0);
                (0..N_CASES)
                    .map(|_| {
                        let theta = theta0 + SVector::from_fn(|_, _| rng.random_range(-0.3..0.3));
                        let e = SVector::from_fn(|_, _| rng.random_range(-2e-3..2e-3));
                        let theta_dot = SVector::from_fn(|_, _| rng.random_range(-0.5..0.5));
                        let (mut p, mut r) = (SVector::<f64, 3>::zeros(), Matrix3::zeros());
                        model.tip_frame(&theta, &e, &mut p, &mut r);
                        let dp = Vector3::from_fn(|_, _| rng.random_range(-0.01..0.01));
                        let dphi = Vector3::from_fn(|_, _| rng.random_range(-0.01..0.01));
                        let reference = PoseReference {
                            p: p + dp,
                            p_dot: Vector3::new(0.05, -0.02, 0.03),
                            p_ddot: Vector3::new(0.1, 0.2, -0.1),
                            r: so3::exp(&dphi) * r,
                            omega: Vector3::new(0.1, -0.05, 0.2),
                            alpha: Vector3::new(0.2, 0.1, -0.3),
                        };
                        let m = Measurement {
                            theta,
                            e,
                            theta_dot,
                        };
                        (m, reference)
                    })
                    .collect()
            }

            pub fn pose_tick(c: &mut Criterion) {
                let cases = cases();
                let model = U::default();
                let mut s = PoseSettings::spec::<U, NF>().expect("the spec's settings");
                // The spec's posture objective (the Panda's), as `flebot simulate` passes it.
                let doc = flebot_model_spec::load("pose_tick", SPEC).expect("the shipped spec");
                s.posture = doc.controller.posture.as_ref().map(|p| Posture {
                    theta: SVector::from_iterator(p.theta.iter().copied()),
                    gain: p.gain,
                });
                let mut ctl = PoseController::<U, NR, NF>::new(s).expect("controller");
                let mut oracle = PoseOracle::new(pose_oracle::settings_of(&s), NF);
                let mut g = c.benchmark_group(GROUP);
                let mut i = 0usize;
                g.bench_function("generated", |b| {
                    b.iter(|| {
                        i = (i + 1) % N_CASES;
                        ctl.set_state(PoseState::default());
                        let (m, r) = &cases[i];
                        black_box(ctl.tick(black_box(m), black_box(r)).ok())
                    })
                });
                g.bench_function("dmatrix", |b| {
                    b.iter(|| {
                        i = (i + 1) % N_CASES;
                        oracle.z = DVector::zeros(6);
                        oracle.chi1 = DVector::zeros(NF);
                        let (m, r) = &cases[i];
                        let terms = pose_oracle::terms_of(&model, black_box(m));
                        let reference = pose_oracle::reference_of(r);
                        let theta = DVector::from_column_slice(m.theta.as_slice());
                        let e = DVector::from_column_slice(m.e.as_slice());
                        black_box(
                            oracle
                                .tick(&terms, black_box(&reference), &theta, &e)
                                .map(|c| c.v_ref),
                        )
                    })
                });
                g.finish();
            }
        }
    };
}

pose_bench!(
    ur5,
    "pose_tick",
    flebot_models::ur5_flex::Model,
    flebot_models::UR5_FLEX_TOML,
    6,
    2,
    [0.3, -1.1, 1.5, -1.8, -1.4, 0.5]
);
// About the Panda's experiment's start (experiments/panda-flex-pose.toml).
pose_bench!(
    panda,
    "pose_tick_panda",
    flebot_models::panda_flex::Model,
    flebot_models::PANDA_FLEX_TOML,
    7,
    2,
    [0.132, -0.3028, -0.113, -2.2027, 1.1755, 1.6321, 0.3107]
);

criterion_group!(benches, ur5::pose_tick, panda::pose_tick);
criterion_main!(benches);
