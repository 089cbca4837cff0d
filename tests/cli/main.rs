//! The `flebot` command: `eval`, `check`, `codegen`, `audit` and `simulate` (its trials, suite
//! and robustness map), hostile input through the binary, and README's "Your own arm"
//! against the example crate. One test binary; see `tests/README.md` for where a new test
//! goes.

mod audit;
mod cli;
mod hostile;
mod hostile_runs;
mod panda_pose_experiment;
mod pose_experiment;
mod readme;
mod simulate;
mod sweep;
mod urdf;
