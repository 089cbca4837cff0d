//! The work and memory budget of a derivation and of its emission: every stage ends in a
//! typed [`BudgetError`] naming the limit and what to do, well before the machine runs out.
//!
//! - The derivation's IR graph is metered as it grows ([`Meter`]): its node count (memory:
//!   each node costs about 50 bytes in the arena and its hash-consing table) and its work
//!   (every node built or looked up, every node a traversal visits: time). When a limit is
//!   passed the graph stops growing (every further node is one constant, so the rest of the
//!   derivation runs out at once) and [`derive`] returns the budget error, whatever the
//!   derivation made of the constant.
//! - Emission costs far more per operation than derivation (the generated text, its token
//!   tree and its pretty-printing: about 8 KB of memory and 0.1 ms per operation on the
//!   reference machine of BENCHMARKS.md), so the operations to be emitted (the sum of the
//!   functions' op counts) are checked against [`Budget::max_emitted_ops`] before emission
//!   starts ([`check_emission`]).
//!
//! The defaults ([`Budget::default`]) keep a derivation under about 30 s and 3 GB on that
//! machine; the largest shipped model (`models/panda_flex.toml`, 207 658 operations emitted)
//! is within them. A build script can raise them ([`crate::Config::budget`]).

use flebot_model_spec::Spec;

pub use crate::derive::Failure;
use crate::derive::{Model, Options};
use crate::meter::size_error;
pub use crate::meter::{Budget, BudgetError, Limit, Meter, MAX_EMITTED_OPS, MAX_NODES, MAX_WORK};

fn path_name(m: &Model) -> &'static str {
    if m.dynamics.is_recursive() {
        "recursive"
    } else {
        "lagrange"
    }
}

/// Derive a spec within `budget`: the model, the derivation's failure, or the budget error
/// (which wins over whatever the derivation made of a graph that stopped growing).
pub fn derive(spec: &Spec, opts: &Options, budget: Budget) -> Result<Model, Failure> {
    crate::derive::derive_within(spec, opts, budget)
}

/// The operations emission would write (the sum of the functions' op counts, as the
/// module's header states them) against [`Budget::max_emitted_ops`]; the sum is returned.
pub fn check_emission(spec: &Spec, model: &Model, budget: Budget) -> Result<usize, BudgetError> {
    let mut total = 0usize;
    for f in &model.functions {
        total = total.saturating_add(model.op_count(f).total());
    }
    if total > budget.max_emitted_ops {
        return Err(size_error(
            spec,
            Limit::EmittedOps,
            budget.max_emitted_ops as u64,
            total as u64,
            Some(path_name(model)),
        ));
    }
    Ok(total)
}
