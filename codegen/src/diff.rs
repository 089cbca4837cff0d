//! Symbolic differentiation on the IR: one forward pass over the nodes reachable from the
//! roots, in arena order, building each derivative from its children's.
//!
//! | node      | derivative                    |
//! |-----------|-------------------------------|
//! | c         | 0                             |
//! | x (var)   | 1 for the variable, else 0    |
//! | a + b     | a' + b'                       |
//! | a - b     | a' - b'                       |
//! | a * b     | a' b + a b'                   |
//! | a / b     | (a' - (a/b) b') / b           |
//! | -a        | -a'                           |
//! | a^n       | n a^(n-1) a'                  |
//! | sin a     | cos a · a'                    |
//! | cos a     | -sin a · a'                   |
//! | tan a     | (1 + tan² a) a'               |
//! | sqrt a    | a' / (2 sqrt a)               |
//! | exp a     | exp a · a'                    |
//! | ln a      | a' / a                        |

use rustc_hash::FxHashMap as HashMap;

use crate::ir::{Graph, Id, Node};

/// Derivatives of nodes with respect to one variable, memoised across calls.
pub struct Differentiator {
    var: u32,
    memo: HashMap<Id, Id>,
}

impl Differentiator {
    pub fn new(var: u32) -> Self {
        Differentiator {
            var,
            memo: HashMap::default(),
        }
    }

    /// d root / d var.
    pub fn diff(&mut self, g: &mut Graph, root: Id) -> Id {
        if let Some(&d) = self.memo.get(&root) {
            return d;
        }
        let order = g.schedule(&[root]);
        for id in order {
            if self.memo.contains_key(&id) {
                continue;
            }
            let d = self.rule(g, id);
            self.memo.insert(id, d);
        }
        self.memo[&root]
    }

    fn rule(&mut self, g: &mut Graph, id: Id) -> Id {
        let d = |s: &Self, c: Id| s.memo[&c];
        match g.node(id) {
            Node::Const(_) => g.zero(),
            Node::Var(v) => {
                if v == self.var {
                    g.one()
                } else {
                    g.zero()
                }
            }
            Node::Add(a, b) => {
                let (da, db) = (d(self, a), d(self, b));
                g.add(da, db)
            }
            Node::Sub(a, b) => {
                let (da, db) = (d(self, a), d(self, b));
                g.sub(da, db)
            }
            Node::Mul(a, b) => {
                let (da, db) = (d(self, a), d(self, b));
                let l = g.mul(da, b);
                let r = g.mul(a, db);
                g.add(l, r)
            }
            Node::Div(a, b) => {
                let (da, db) = (d(self, a), d(self, b));
                if g.is_zero(db) {
                    return g.div(da, b);
                }
                let q = g.mul(id, db);
                let num = g.sub(da, q);
                g.div(num, b)
            }
            Node::Neg(a) => {
                let da = d(self, a);
                g.neg(da)
            }
            Node::Powi(a, n) => {
                let da = d(self, a);
                if g.is_zero(da) {
                    return g.zero();
                }
                let c = g.constant(n as f64);
                let p = match n.checked_sub(1) {
                    Some(m) => g.powi(a, m),
                    // n = i32::MIN: x^(n-1) = x^(n/2) x^(n/2 - 1).
                    None => {
                        let (h, h1) = (g.powi(a, n / 2), g.powi(a, n / 2 - 1));
                        g.mul(h, h1)
                    }
                };
                let cp = g.mul(c, p);
                g.mul(cp, da)
            }
            Node::Sin(a) => {
                let da = d(self, a);
                if g.is_zero(da) {
                    return g.zero();
                }
                let c = g.cos(a);
                g.mul(c, da)
            }
            Node::Cos(a) => {
                let da = d(self, a);
                if g.is_zero(da) {
                    return g.zero();
                }
                let s = g.sin(a);
                let p = g.mul(s, da);
                g.neg(p)
            }
            Node::Tan(a) => {
                let da = d(self, a);
                if g.is_zero(da) {
                    return g.zero();
                }
                let t2 = g.mul(id, id);
                let one = g.one();
                let s = g.add(one, t2);
                g.mul(s, da)
            }
            Node::Sqrt(a) => {
                let da = d(self, a);
                if g.is_zero(da) {
                    return g.zero();
                }
                let two = g.constant(2.0);
                let den = g.mul(two, id);
                g.div(da, den)
            }
            Node::Exp(a) => {
                let da = d(self, a);
                g.mul(id, da)
            }
            Node::Ln(a) => {
                let da = d(self, a);
                g.div(da, a)
            }
        }
    }
}
