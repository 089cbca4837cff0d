//! The run-time parameter plan: which nodes are computed once per parameter set
//! (`Model::d`) rather than per call.

use std::collections::HashMap;

use crate::ir::{Graph, Id, Node, VarKind};

/// The run-time parameter plan: the nodes that depend on run-time parameters only (not on
/// θ, e or their rates) are computed once when the parameters are set (`Model::d`), and the
/// per-call code reads them from there.
pub(crate) struct Hoist {
    /// Hoisted node -> its index in `Model::d`.
    pub index: HashMap<Id, usize>,
    /// The hoisted nodes in index order.
    pub order: Vec<Id>,
    /// Per node of the graph: depends on a run-time parameter and on no coordinate.
    pub param_only: Vec<bool>,
}

/// Plan the hoisting over every root of the module (outputs, pivot checks, k).
pub(crate) fn plan_hoist(g: &Graph, roots: &[Id]) -> Hoist {
    let sched = g.schedule(roots);
    let n = g.len();
    let (mut state, mut param) = (vec![false; n], vec![false; n]);
    for &id in &sched {
        let i = id.index();
        match g.node(id) {
            Node::Const(_) => {}
            Node::Var(v) => match g.var_info(v).kind {
                VarKind::Param(_) => param[i] = true,
                _ => state[i] = true,
            },
            node => {
                for c in node.children() {
                    state[i] |= state[c.index()];
                    param[i] |= param[c.index()];
                }
            }
        }
    }
    let param_only: Vec<bool> = (0..n).map(|i| param[i] && !state[i]).collect();
    let mut set = std::collections::BTreeSet::new();
    for &r in roots {
        if param_only[r.index()] {
            set.insert(r);
        }
    }
    for &id in &sched {
        if state[id.index()] {
            for c in g.node(id).children() {
                if param_only[c.index()] {
                    set.insert(c);
                }
            }
        }
    }
    let order: Vec<Id> = set.into_iter().collect();
    let index = order.iter().enumerate().map(|(i, id)| (*id, i)).collect();
    Hoist {
        index,
        order,
        param_only,
    }
}

/// The names of the run-time parameters of a derived model (its parameter variables).
pub(crate) fn runtime_params(g: &Graph) -> std::collections::BTreeSet<String> {
    g.vars()
        .iter()
        .filter_map(|v| match &v.kind {
            VarKind::Param(p) => Some(p.clone()),
            _ => None,
        })
        .collect()
}
