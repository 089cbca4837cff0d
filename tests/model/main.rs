//! The model functions (generated and interpreted) against implementations that share none of
//! their code: dual-number derivatives, general nalgebra algorithms, physics invariants, the
//! paper's own numbers, the chain machinery against the hand-derived spec, and the arms
//! imported from URDFs. One test binary; the harness is `tests/oracles/harness.rs`. See
//! `tests/README.md` for where a new test goes.

#[path = "../oracles/harness.rs"]
mod common;

mod chain;
mod control_terms;
mod derivatives;
mod generated_vs_interpreter;
mod imported_arms;
mod mass_matrix;
mod paper;
