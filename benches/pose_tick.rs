//! One pose-law tick on each pose demonstration, the flexible UR5 (`models/ur5_flex.toml`,
//! group `pose_tick`) and the flexible Panda with its posture objective
//! (`models/panda_flex.toml`, group `pose_tick_panda`), three ways, in one criterion run:
//! `generated` (the runtime's `PoseController::tick`: the generated `pose_terms`, the full
//! law's design on the exact ZOH model every tick, then the generated `pose_tick` for the
//! rest of the law), `reference` (`PoseController::tick_reference`: the same terms and
//! design, the rest of the law by hand on fixed-size matrices) and `dmatrix` (the tests' `DMatrix` oracle of the same law,
//! `tests/oracles/pose_law.rs`, on the same generated `pose_terms`: an SVD pseudo-inverse, a
//! matrix exponential and a Kronecker-product Stein solve for the design, heap matrices). The
//! three agree to 1e-9 in closed loop (`tests/control/pose_law.rs`), the first two to 1e-12
//! at random inputs (`tests/control/pose_generated.rs`). The Panda's seven joints are past the
//! generated tick's size limit (six, docs/DESIGN.md 3e): its `generated` is `tick`, which is
//! there the reference path.
//!
//! Inputs (`benches/common/pose.rs`, shared with `examples/pose_tick_once.rs`): 64 seeded
//! states about each demonstration's start (±0.3 rad per joint, deflections of up to 2 mm,
//! joint rates of up to 0.5 rad/s), the reference the tip frame 1 cm and 10 mrad away,
//! moving; the controllers' state reset every tick (no setup in the timed loop
//! but that copy). `cargo bench --features bench --bench pose_tick -- --warm-up-time 1 --measurement-time 3`.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use flebot_runtime::controller::{PoseController, PoseState};
use nalgebra::DVector;

#[allow(dead_code)]
#[path = "common/pose.rs"]
mod pose;
use pose::*;

#[path = "../tests/oracles/full_law.rs"]
mod full_law_oracle;
#[allow(dead_code)]
#[path = "../tests/oracles/pose_law.rs"]
mod pose_oracle;

use pose_oracle::PoseOracle;

/// The three ticks of one arm, in a module of their own.
macro_rules! pose_bench {
    ($module:ident, $group:literal, $arm:path, $spec:path, $nr:literal, $nf:literal, $theta0:expr) => {
        mod $module {
            use super::*;

            type U = $arm;
            const NR: usize = $nr;
            const NF: usize = $nf;
            const GROUP: &str = $group;
            const SPEC: &str = $spec;
            const THETA0: [f64; $nr] = $theta0;

            pub fn pose_tick(c: &mut Criterion) {
                let cases = pose_cases::<U, NR, NF>(THETA0);
                let model = U::default();
                // The spec's posture objective (the Panda's), as `flebot simulate` passes it.
                let s = pose_settings::<U, NR, NF>(SPEC);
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
                g.bench_function("reference", |b| {
                    b.iter(|| {
                        i = (i + 1) % N_CASES;
                        ctl.set_state(PoseState::default());
                        let (m, r) = &cases[i];
                        black_box(ctl.tick_reference(black_box(m), black_box(r)).ok())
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
    UR5_THETA0
);
// About the Panda's experiment's start (experiments/panda-flex-pose.toml).
pose_bench!(
    panda,
    "pose_tick_panda",
    flebot_models::panda_flex::Model,
    flebot_models::PANDA_FLEX_TOML,
    7,
    2,
    PANDA_THETA0
);

criterion_group!(benches, ur5::pose_tick, panda::pose_tick);
criterion_main!(benches);
