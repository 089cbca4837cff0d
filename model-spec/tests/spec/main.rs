//! The spec format: every class of bad spec with its located error, chains, experiments and
//! the unit analysis. One test binary; see `tests/README.md` at the root.

#[path = "../common/mod.rs"]
mod common;

mod bad_specs;
mod chain_specs;
mod experiment;
mod posture;
mod units;
