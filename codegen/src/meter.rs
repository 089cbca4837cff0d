//! The limits of a derivation and of its emission, and the meter the IR graph charges its
//! growth to; what they mean and how they are used: [`crate::budget`].

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};

use flebot_model_spec::Spec;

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

impl Limit {
    /// The command-line flag that raises this limit (`flebot check`, `flebot codegen`).
    pub fn flag(self) -> &'static str {
        match self {
            Limit::Nodes => "--budget-nodes",
            Limit::Work => "--budget-work",
            Limit::EmittedOps => "--budget-ops",
        }
    }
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
             joints, fewer beams or deflections per beam){}, or raise the limit on a machine \
             that has the memory and the time (`flebot check` and `flebot codegen`: {} N; a \
             build script: flebot_codegen::Config::budget; README \"Limits and failure \
             behaviour\")",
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
            },
            self.limit.flag(),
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

    pub(crate) fn error(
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

pub(crate) fn size_error(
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
