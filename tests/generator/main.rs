//! The generator on specs nobody wrote by hand: random well-formed arms and specs named after
//! the generated code's own identifiers (compiled in a scratch crate, bit for bit against the
//! interpreter), the fuzz corpus replayed, and how the cost grows with the arm. One test
//! binary; see `tests/README.md` for where a new test goes.

#[path = "../../fuzz/harness.rs"]
mod harness;
#[path = "../oracles/state_functions.rs"]
mod state_functions;

mod fuzz_corpus;
mod generated_compiles;
mod growth;
mod random_specs;
