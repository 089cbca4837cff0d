//! The library behind the `flebot` command: evaluation of every model quantity at a
//! configuration, through the generated code (embedded FLEBOT II spec) or through the IR
//! interpreter (any spec file), in one shape so that both print alike; and the closed-loop
//! simulation of the paper's trials ([`simulate`]).

pub mod audit;
pub mod eval;
pub mod simulate;
