//! The graph's traversals: schedules (every node a set of roots reaches, children first),
//! operation counts, dependence and substitution.

use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

use super::{Graph, Id, Node, OpCount};

impl Graph {
    /// Every node reachable from `roots`, in arena order (children before parents).
    pub fn schedule(&self, roots: &[Id]) -> Vec<Id> {
        self.schedule_until(roots, |_| false)
    }

    /// [`schedule`](Self::schedule) of `roots` without descending below the nodes `stop`
    /// holds (values a function receives from another).
    pub fn schedule_until(&self, roots: &[Id], stop: impl Fn(Id) -> bool) -> Vec<Id> {
        // Sparse: the rewrites leave many unreachable nodes in the arena, and a schedule of a
        // few roots should not cost a pass over all of them.
        let mut seen = HashSet::default();
        let mut stack: Vec<Id> = roots.to_vec();
        let mut out = Vec::new();
        while let Some(id) = stack.pop() {
            if !seen.insert(id) {
                continue;
            }
            out.push(id);
            if !stop(id) {
                stack.extend(self.nodes[id.index()].children());
            }
        }
        out.sort_unstable();
        if let Some(m) = &self.meter {
            m.charge(out.len() as u64, self.nodes.len());
        }
        out
    }

    /// Operation counts of the nodes reachable from `roots` (each shared node counted once).
    pub fn op_count(&self, roots: &[Id]) -> OpCount {
        self.op_count_nodes(self.schedule(roots))
    }

    /// Operations of exactly these nodes (each counted once per appearance).
    pub fn op_count_nodes(&self, ids: impl IntoIterator<Item = Id>) -> OpCount {
        let mut c = OpCount::default();
        for id in ids {
            match self.node(id) {
                Node::Const(_) | Node::Var(_) => {}
                Node::Add(..) | Node::Sub(..) => c.add += 1,
                Node::Mul(..) => c.mul += 1,
                Node::Div(..) => c.div += 1,
                Node::Neg(_) => c.neg += 1,
                Node::Powi(_, n) => {
                    let k = n.unsigned_abs();
                    // x^n by repeated multiplication: n - 1 multiplies (and a division if n < 0).
                    c.mul += (k.saturating_sub(1)) as usize;
                    if n < 0 {
                        c.div += 1;
                    }
                }
                Node::Sin(_) | Node::Cos(_) | Node::Tan(_) | Node::Exp(_) | Node::Ln(_) => {
                    c.transcendental += 1
                }
                Node::Sqrt(_) => c.sqrt += 1,
            }
        }
        c
    }

    /// Whether `root` depends on variable `v`.
    pub fn depends_on(&self, root: Id, v: u32) -> bool {
        self.schedule(&[root])
            .iter()
            .any(|&id| self.node(id) == Node::Var(v))
    }

    /// Replace variables by expressions (e.g. the deflections by 0) and refold.
    pub fn substitute<S: std::hash::BuildHasher>(
        &mut self,
        roots: &[Id],
        map: &std::collections::HashMap<u32, Id, S>,
    ) -> Vec<Id> {
        let order = self.schedule(roots);
        let mut new: HashMap<Id, Id> =
            HashMap::with_capacity_and_hasher(order.len(), Default::default());
        for id in order {
            let n = self.node(id);
            let r = match n {
                Node::Var(v) => map.get(&v).copied().unwrap_or(id),
                _ => {
                    let m = &new;
                    let kids: Vec<(Id, Id)> = n.children().map(|c| (c, m[&c])).collect();
                    if kids.iter().all(|(a, b)| a == b) {
                        id
                    } else {
                        self.rebuild(n, |c| {
                            kids.iter()
                                .find(|(a, _)| *a == c)
                                .map(|(_, b)| *b)
                                .unwrap_or(c)
                        })
                    }
                }
            };
            new.insert(id, r);
        }
        roots.iter().map(|r| new[r]).collect()
    }
}
