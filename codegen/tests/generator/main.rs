//! The build API and the generator's passes: build-script errors and the `Config` options,
//! the table of generated functions against what is derived and emitted, run-time
//! parameters, and the trigonometric rewrites. One test binary (the golden files are
//! `golden.rs` and `golden_compiled.rs`); see `tests/README.md` at the root.

mod articulated;
mod budget;
mod build_errors;
mod function_table;
mod pose;
mod recursive;
mod symbolic_params;
mod trig;
