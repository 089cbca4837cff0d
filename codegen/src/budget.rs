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

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};

use flebot_model_spec::Spec;

use crate::derive::{DeriveError, Model, Options};

/// Most IR nodes a derivation may build (memory: with the derivation's tables about 300
/// bytes each, so about 600 MB; the largest shipped model builds 117 513).
pub const MAX_NODES: usize = 2_000_000;
/// Most work units a derivation may do: a node built or looked up, a node visited by a
/// traversal, 16 term operations of the trigonometric rewrite; 25 ns to 1 µs each (more in
/// a larger graph, and on a loaded machine). The largest shipped model does 10.6 million; a
/// Lagrangian chain of 16 joints 37 million (4 s), one of 20 joints 77 million (17 s alone,
/// 63 s on the loaded machine) and is refused.
pub const MAX_WORK: u64 = 40_000_000;
/// Most operations the generated module may have (the sum of its functions' op counts):
/// emission costs about 8 KB and 0.1 ms per operation.
pub const MAX_EMITTED_OPS: usize = 300_000;

/// The limits of one derivation and emission.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Budget {
    pub max_nodes: usize,
    pub max_work: u64,
    pub max_emitted_ops: usize,
}

impl Default for Budget {
    fn default() -> Self {
        Budget {
            max_nodes: MAX_NODES,
            max_work: MAX_WORK,
            max_emitted_ops: MAX_EMITTED_OPS,
        }
    }
}

impl Budget {
    /// No limit at all (tests of the derivation itself).
    pub fn unlimited() -> Self {
        Budget {
            max_nodes: usize::MAX,
            max_work: u64::MAX,
            max_emitted_ops: usize::MAX,
        }
    }
}

/// Which limit was reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// [`Budget::max_nodes`]: the IR graph's size (memory).
    Nodes,
    /// [`Budget::max_work`]: the derivation's work (time).
    Work,
    /// [`Budget::max_emitted_ops`]: the generated module's size (emission's memory and time).
    EmittedOps,
}

/// A budget exhausted: which limit, its value, how far the work got, and the model's size.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BudgetError {
    pub limit: Limit,
    pub max: u64,
    /// What had been used when the limit was reached (for [`Limit::EmittedOps`], the
    /// operations the module would have).
    pub used: u64,
    /// The model: joints, deflections, frames of its chain (0 without one), and the dynamics
    /// path (`recursive` or `lagrange`, when known).
    pub joints: usize,
    pub deflections: usize,
    pub frames: usize,
    pub path: Option<&'static str>,
}

impl std::fmt::Display for BudgetError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (what, stage) = match self.limit {
            Limit::Nodes => ("IR nodes (memory)", "derivation"),
            Limit::Work => ("units of work (time)", "derivation"),
            Limit::EmittedOps => ("operations in the generated module", "emission"),
        };
        let path = self
            .path
            .map_or(String::new(), |p| format!(", {p} dynamics"));
        write!(
            f,
            "budget exhausted: the {stage} of a model of {} joints and {} deflections{}{path} \
             needs more than {} {what}{}; make the model smaller (fewer coordinates: lock \
             joints, fewer beams or deflections per beam){}, or raise the limit in a build \
             script (flebot_codegen::Config::budget) on a machine that has the memory (README \
             \"Limits and failure behaviour\")",
            self.joints,
            self.deflections,
            if self.frames > 0 {
                format!(" ({} chain frames)", self.frames)
            } else {
                String::new()
            },
            self.max,
            if self.limit == Limit::EmittedOps {
                format!(" (it would have {})", self.used)
            } else {
                String::new()
            },
            if self.path == Some("recursive") {
                ""
            } else {
                ", use chain.dynamics = \"recursive\" where it applies (its cost grows far \
                 slower than the Lagrangian path's)"
            }
        )
    }
}

impl std::error::Error for BudgetError {}

/// A derivation's meter: its limits, the work done so far, and the limit reached first.
/// Shared by the graph and its clones (a clone's work counts against the same budget).
#[derive(Debug)]
pub struct Meter {
    budget: Budget,
    work: AtomicU64,
    tripped: OnceLock<(Limit, u64)>,
}

impl Meter {
    pub fn new(budget: Budget) -> Arc<Meter> {
        Arc::new(Meter {
            budget,
            work: AtomicU64::new(0),
            tripped: OnceLock::new(),
        })
    }

    /// Charge `units` of work to a graph of `nodes` nodes; false once a limit is reached.
    #[inline]
    pub fn charge(&self, units: u64, nodes: usize) -> bool {
        if self.tripped.get().is_some() {
            return false;
        }
        // One graph grows on one thread: a relaxed read and write is enough.
        let w = self.work.load(Ordering::Relaxed).saturating_add(units);
        self.work.store(w, Ordering::Relaxed);
        if w > self.budget.max_work {
            let _ = self.tripped.set((Limit::Work, w));
            return false;
        }
        if nodes >= self.budget.max_nodes {
            let _ = self.tripped.set((Limit::Nodes, nodes as u64));
            return false;
        }
        true
    }

    /// The limit reached, if any, and what was used then.
    pub fn tripped(&self) -> Option<(Limit, u64)> {
        self.tripped.get().copied()
    }

    /// Work done so far.
    pub fn work(&self) -> u64 {
        self.work.load(Ordering::Relaxed)
    }

    fn error(
        &self,
        spec: &Spec,
        limit: Limit,
        used: u64,
        path: Option<&'static str>,
    ) -> BudgetError {
        let max = match limit {
            Limit::Nodes => self.budget.max_nodes as u64,
            Limit::Work => self.budget.max_work,
            Limit::EmittedOps => self.budget.max_emitted_ops as u64,
        };
        size_error(spec, limit, max, used, path)
    }
}

fn size_error(
    spec: &Spec,
    limit: Limit,
    max: u64,
    used: u64,
    path: Option<&'static str>,
) -> BudgetError {
    BudgetError {
        limit,
        max,
        used,
        joints: spec.n_r(),
        deflections: spec.n_f(),
        frames: spec.chain.as_ref().map_or(0, |c| c.frames.len()),
        path,
    }
}

/// Why a budgeted derivation failed: the model (a property of the spec), or the budget.
#[derive(Clone, Debug, PartialEq)]
pub enum Failure {
    Derive(DeriveError),
    Budget(BudgetError),
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Failure::Derive(e) => write!(f, "{e}"),
            Failure::Budget(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for Failure {}

impl From<Failure> for DeriveError {
    fn from(f: Failure) -> DeriveError {
        match f {
            Failure::Derive(e) => e,
            Failure::Budget(e) => DeriveError(e.to_string()),
        }
    }
}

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
    let meter = Meter::new(budget);
    let result = crate::derive::derive_metered(spec, opts, Some(meter.clone()));
    if let Some((limit, used)) = meter.tripped() {
        let path = crate::recursive::choose(spec).ok().map(|c| {
            if c.is_recursive() {
                "recursive"
            } else {
                "lagrange"
            }
        });
        return Err(Failure::Budget(meter.error(spec, limit, used, path)));
    }
    let mut model = result.map_err(Failure::Derive)?;
    // Emission may add nodes to the graph: it is bounded by `check_emission` instead, and a
    // graph that stopped growing would emit wrong code.
    model.graph.set_meter(None);
    Ok(model)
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
