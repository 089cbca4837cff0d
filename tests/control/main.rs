//! The controller against implementations that share none of its code: one tick against a
//! `DMatrix` reference written from the paper's equations (`tests/oracles/tick.rs`), the
//! generated tick against the hand-written one, the full law's design against general
//! `DMatrix` algorithms (`tests/oracles/full_law.rs`), the pose law in closed loop against its
//! `DMatrix` oracle (`tests/oracles/pose_law.rs`), and the benchmarks' implementations
//! against the controller. One test binary; see `tests/README.md` for where a new test goes.

#[path = "../../benches/common/mod.rs"]
mod bench;
#[path = "../oracles/tick.rs"]
mod ctl;
#[path = "../oracles/full_law.rs"]
mod full_law_oracle;
#[path = "../oracles/pose_law.rs"]
mod pose_oracle;

mod bench_impls;
mod controller_tick;
mod full_law;
mod generated_tick;
mod observer;
mod observer_lq;
mod pose_generated;
mod pose_law;
mod pose_posture;
