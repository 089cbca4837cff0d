//! The expression IR: one flat arena of nodes in which children always precede parents, and
//! hash-consing, so that an identical subexpression is one node (common-subexpression
//! elimination for free). Constructors fold constants and apply a few rewrites that only ever
//! make an expression smaller (x + 0, x * 1, x * 0, -(-x), c1 * (c2 * x), ...).

use std::sync::Arc;

use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

use crate::meter::Meter;

mod traverse;

/// A node's index in the arena.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Id(pub u32);

impl Id {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

/// What a variable stands for at run time.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum VarKind {
    /// Joint angle `i` (theta).
    Joint(usize),
    /// Deflection `i` (e).
    Deflection(usize),
    /// Joint rate `i` (theta dot).
    JointRate(usize),
    /// Deflection rate `i` (e dot).
    DeflectionRate(usize),
    /// A spec parameter kept symbolic (a run-time input) instead of being folded.
    Param(String),
    /// An entry of another argument of a generated function (a force, a reference, a gain):
    /// `arg` is the function parameter it belongs to, `access` the Rust expression that reads
    /// it there (e.g. `x.kp[(0, 1)]`, `f_e[2]`).
    Arg { arg: String, access: String },
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Var {
    /// Name used in generated code and messages.
    pub name: String,
    pub kind: VarKind,
}

/// A node. Floats are stored as bits so that nodes are `Eq + Hash`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    Const(u64),
    Var(u32),
    Add(Id, Id),
    Sub(Id, Id),
    Mul(Id, Id),
    Div(Id, Id),
    Neg(Id),
    Powi(Id, i32),
    Sin(Id),
    Cos(Id),
    Tan(Id),
    Sqrt(Id),
    Exp(Id),
    Ln(Id),
}

impl Node {
    /// The children of a node.
    pub fn children(&self) -> impl Iterator<Item = Id> {
        let (a, b) = match *self {
            Node::Const(_) | Node::Var(_) => (None, None),
            Node::Add(a, b) | Node::Sub(a, b) | Node::Mul(a, b) | Node::Div(a, b) => {
                (Some(a), Some(b))
            }
            Node::Neg(a)
            | Node::Powi(a, _)
            | Node::Sin(a)
            | Node::Cos(a)
            | Node::Tan(a)
            | Node::Sqrt(a)
            | Node::Exp(a)
            | Node::Ln(a) => (Some(a), None),
        };
        a.into_iter().chain(b)
    }
}

/// Operation counts of a set of nodes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct OpCount {
    pub add: usize,
    pub mul: usize,
    pub div: usize,
    pub neg: usize,
    /// sin, cos, tan, exp, ln
    pub transcendental: usize,
    pub sqrt: usize,
}

impl OpCount {
    pub fn total(&self) -> usize {
        self.add + self.mul + self.div + self.neg + self.transcendental + self.sqrt
    }
}

impl std::fmt::Display for OpCount {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ops ({} add/sub, {} mul, {} div, {} neg, {} sin/cos/tan/exp/ln, {} sqrt)",
            self.total(),
            self.add,
            self.mul,
            self.div,
            self.neg,
            self.transcendental,
            self.sqrt
        )
    }
}

/// The arena.
#[derive(Clone, Debug, Default)]
pub struct Graph {
    nodes: Vec<Node>,
    memo: HashMap<Node, Id>,
    vars: Vec<Var>,
    /// Term operations the polynomial rewrite (trig.rs) has done on this graph so far: the
    /// rewrite stops when it reaches [`REWRITE_BUDGET`], so that a large arm's derivation
    /// stays fast (its code is then less lean, never wrong).
    pub rewrite_work: usize,
    /// The derivation's budget (crate::budget): when it is exhausted the graph stops growing
    /// and every node asked for is the constant 0.
    meter: Option<Arc<Meter>>,
    /// Nodes the constructors do not look into ([`Graph::set_opaque`]).
    opaque: HashSet<Id>,
}

/// Term operations the polynomial rewrite may do in one derivation (FLEBOT II's derivation
/// does about 76 000, 1/27 of it; the synthetic chain of ten flexible links of
/// tests/generator/growth.rs would do about 7 million, and stops at this bound).
pub const REWRITE_BUDGET: usize = 1 << 21;

/// Relative size below which a sum of constants that cancel is taken as exactly zero
/// (the same bound as the polynomial rewrite's, trig.rs).
pub const ROUNDOFF: f64 = 64.0 * f64::EPSILON;

fn bits(x: f64) -> u64 {
    // One zero, so that 0.0 and -0.0 are the same node.
    if x == 0.0 {
        0
    } else {
        x.to_bits()
    }
}

impl Graph {
    pub fn new() -> Self {
        Self::default()
    }

    /// A graph whose growth and traversals are charged to `meter` (none: unbounded).
    pub fn metered(meter: Option<Arc<Meter>>) -> Self {
        Graph {
            meter,
            ..Self::default()
        }
    }

    /// Charge this graph's growth to `meter` from now on (none: unbounded).
    pub fn set_meter(&mut self, meter: Option<Arc<Meter>>) {
        self.meter = meter;
    }

    /// Charge `units` of work done on this graph outside its constructors (a rewrite's term
    /// operations, a traversal's visits) to its budget.
    pub fn charge(&self, units: u64) {
        if let Some(m) = &self.meter {
            m.charge(units, self.nodes.len());
        }
    }

    /// Whether the graph stopped growing because its budget is exhausted.
    pub fn out_of_budget(&self) -> bool {
        self.meter.as_ref().is_some_and(|m| m.tripped().is_some())
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }
    pub fn node(&self, id: Id) -> Node {
        self.nodes[id.index()]
    }

    /// What a constructor sees of a node: the node, or a leaf for an opaque one.
    fn peek(&self, id: Id) -> Node {
        if self.opaque.contains(&id) {
            Node::Var(u32::MAX)
        } else {
            self.nodes[id.index()]
        }
    }

    /// Make the constructors treat `ids` (constants excepted) as atoms until the next call:
    /// what is built on them reads each whole, as values received from a call (derive.rs).
    pub fn set_opaque(&mut self, ids: impl IntoIterator<Item = Id>) {
        self.opaque = ids
            .into_iter()
            .filter(|&id| !matches!(self.nodes[id.index()], Node::Const(_)))
            .collect();
    }
    pub fn vars(&self) -> &[Var] {
        &self.vars
    }
    pub fn var_info(&self, v: u32) -> &Var {
        &self.vars[v as usize]
    }

    /// Declare a variable (or return the existing one of the same kind).
    pub fn var(&mut self, name: &str, kind: VarKind) -> Id {
        let idx = match self.vars.iter().position(|v| v.kind == kind) {
            Some(i) => i,
            None => {
                self.vars.push(Var {
                    name: name.to_string(),
                    kind,
                });
                self.vars.len() - 1
            }
        };
        self.intern(Node::Var(idx as u32))
    }

    /// The variable index of a `Var` node of this kind, if declared.
    pub fn var_index(&self, kind: &VarKind) -> Option<u32> {
        self.vars
            .iter()
            .position(|v| &v.kind == kind)
            .map(|i| i as u32)
    }

    fn intern(&mut self, n: Node) -> Id {
        // Out of budget, the graph stops growing: every node asked for is the constant 0.
        let n = match &self.meter {
            Some(m) if !m.charge(1, self.nodes.len()) => Node::Const(0),
            _ => n,
        };
        if let Some(&id) = self.memo.get(&n) {
            return id;
        }
        let id = Id(self.nodes.len() as u32);
        self.nodes.push(n);
        self.memo.insert(n, id);
        id
    }

    pub fn constant(&mut self, x: f64) -> Id {
        self.intern(Node::Const(bits(x)))
    }
    pub fn zero(&mut self) -> Id {
        self.constant(0.0)
    }
    pub fn one(&mut self) -> Id {
        self.constant(1.0)
    }

    /// The value of a constant node.
    pub fn as_const(&self, id: Id) -> Option<f64> {
        match self.nodes[id.index()] {
            Node::Const(b) => Some(f64::from_bits(b)),
            _ => None,
        }
    }
    pub fn is_zero(&self, id: Id) -> bool {
        self.as_const(id) == Some(0.0)
    }

    fn fold(&mut self, x: f64) -> Option<Id> {
        // Never fold into a NaN or an infinity: keep the operation for run time instead.
        x.is_finite().then(|| self.constant(x))
    }

    /// Fold a sum of two constants; a sum within round-off of zero (the two cancel to a few
    /// units in the last place of the larger) is zero: such a residue is an artefact of the
    /// order in which constants were folded, not a value of the model, and keeping it would
    /// turn structural zeros into run-time work.
    fn fold_sum(&mut self, x: f64, y: f64) -> Option<Id> {
        let s = x + y;
        if s != 0.0 && s.abs() <= ROUNDOFF * x.abs().max(y.abs()) {
            return Some(self.zero());
        }
        self.fold(s)
    }

    pub fn add(&mut self, a: Id, b: Id) -> Id {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => {
                if let Some(c) = self.fold_sum(x, y) {
                    return c;
                }
            }
            (Some(0.0), None) => return b,
            (None, Some(0.0)) => return a,
            _ => {}
        }
        if let Node::Neg(nb) = self.peek(b) {
            return self.sub(a, nb);
        }
        if let Node::Neg(na) = self.peek(a) {
            return self.sub(b, na);
        }
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        self.intern(Node::Add(a, b))
    }

    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        if a == b {
            return self.zero();
        }
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => {
                if let Some(c) = self.fold_sum(x, -y) {
                    return c;
                }
            }
            (Some(0.0), None) => return self.neg(b),
            (None, Some(0.0)) => return a,
            _ => {}
        }
        if let Node::Neg(nb) = self.peek(b) {
            return self.add(a, nb);
        }
        if let Node::Neg(na) = self.peek(a) {
            // -x - b = -(x + b)
            let s = self.add(na, b);
            return self.neg(s);
        }
        self.intern(Node::Sub(a, b))
    }

    pub fn mul(&mut self, a: Id, b: Id) -> Id {
        // Constants to the left.
        let (a, b) = match (self.as_const(a), self.as_const(b)) {
            (None, Some(_)) => (b, a),
            _ => (a, b),
        };
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => {
                if let Some(c) = self.fold(x * y) {
                    return c;
                }
            }
            (Some(x), None) => {
                if x == 0.0 {
                    return a;
                }
                if x == 1.0 {
                    return b;
                }
                if x == -1.0 {
                    return self.neg(b);
                }
                match self.peek(b) {
                    // c1 * (c2 * y) = (c1 c2) * y
                    Node::Mul(c2, y) if self.as_const(c2).is_some() => {
                        let cc = self.mul(a, c2);
                        if self.as_const(cc).is_some() {
                            return self.mul(cc, y);
                        }
                    }
                    // c * (-y) = (-c) * y
                    Node::Neg(y) => {
                        let nc = self.constant(-x);
                        return self.mul(nc, y);
                    }
                    _ => {}
                }
            }
            _ => {}
        }
        match (self.peek(a), self.peek(b)) {
            (Node::Neg(x), Node::Neg(y)) => return self.mul(x, y),
            (Node::Neg(x), _) if self.as_const(b).is_none() => {
                let p = self.mul(x, b);
                return self.neg(p);
            }
            (_, Node::Neg(y)) if self.as_const(a).is_none() => {
                let p = self.mul(a, y);
                return self.neg(p);
            }
            _ => {}
        }
        let (a, b) = if self.as_const(a).is_some() || a <= b {
            (a, b)
        } else {
            (b, a)
        };
        self.intern(Node::Mul(a, b))
    }

    pub fn div(&mut self, a: Id, b: Id) -> Id {
        match (self.as_const(a), self.as_const(b)) {
            (Some(x), Some(y)) => {
                if let Some(c) = self.fold(x / y) {
                    return c;
                }
            }
            (Some(0.0), _) => return a,
            (_, Some(1.0)) => return a,
            (_, Some(y)) if y != 0.0 && (1.0 / y).is_finite() => {
                // Division by a constant: multiply by its reciprocal.
                let r = self.constant(1.0 / y);
                return self.mul(r, a);
            }
            _ => {}
        }
        if a == b {
            // x / x: valid wherever the expression is defined at all.
            return self.one();
        }
        if let Node::Neg(x) = self.peek(a) {
            let q = self.div(x, b);
            return self.neg(q);
        }
        self.intern(Node::Div(a, b))
    }

    pub fn neg(&mut self, a: Id) -> Id {
        if let Some(x) = self.as_const(a) {
            return self.constant(-x);
        }
        match self.peek(a) {
            Node::Neg(x) => x,
            Node::Sub(x, y) => self.sub(y, x),
            Node::Mul(c, y) if self.as_const(c).is_some() => {
                let nc = self.constant(-self.as_const(c).unwrap_or(0.0));
                self.mul(nc, y)
            }
            _ => self.intern(Node::Neg(a)),
        }
    }

    pub fn powi(&mut self, a: Id, n: i32) -> Id {
        if n == 0 {
            return self.one();
        }
        if n == 1 {
            return a;
        }
        if let Some(x) = self.as_const(a) {
            if let Some(c) = self.fold(x.powi(n)) {
                return c;
            }
        }
        if let Node::Powi(x, m) = self.peek(a) {
            if let Some(k) = m.checked_mul(n) {
                return self.powi(x, k);
            }
        }
        self.intern(Node::Powi(a, n))
    }

    fn unary(&mut self, a: Id, f: fn(f64) -> f64, mk: fn(Id) -> Node) -> Id {
        if let Some(x) = self.as_const(a) {
            if let Some(c) = self.fold(f(x)) {
                return c;
            }
        }
        self.intern(mk(a))
    }
    pub fn sin(&mut self, a: Id) -> Id {
        if let Node::Neg(x) = self.peek(a) {
            let s = self.sin(x);
            return self.neg(s);
        }
        self.unary(a, f64::sin, Node::Sin)
    }
    pub fn cos(&mut self, a: Id) -> Id {
        if let Node::Neg(x) = self.peek(a) {
            return self.cos(x);
        }
        self.unary(a, f64::cos, Node::Cos)
    }
    pub fn tan(&mut self, a: Id) -> Id {
        self.unary(a, f64::tan, Node::Tan)
    }
    pub fn sqrt(&mut self, a: Id) -> Id {
        self.unary(a, f64::sqrt, Node::Sqrt)
    }
    pub fn exp(&mut self, a: Id) -> Id {
        self.unary(a, f64::exp, Node::Exp)
    }
    pub fn ln(&mut self, a: Id) -> Id {
        self.unary(a, f64::ln, Node::Ln)
    }

    /// Rebuild a node with new children through the folding constructors.
    pub fn rebuild(&mut self, n: Node, map: impl Fn(Id) -> Id) -> Id {
        match n {
            Node::Const(_) | Node::Var(_) => self.intern(n),
            Node::Add(a, b) => self.add(map(a), map(b)),
            Node::Sub(a, b) => self.sub(map(a), map(b)),
            Node::Mul(a, b) => self.mul(map(a), map(b)),
            Node::Div(a, b) => self.div(map(a), map(b)),
            Node::Neg(a) => self.neg(map(a)),
            Node::Powi(a, k) => self.powi(map(a), k),
            Node::Sin(a) => self.sin(map(a)),
            Node::Cos(a) => self.cos(map(a)),
            Node::Tan(a) => self.tan(map(a)),
            Node::Sqrt(a) => self.sqrt(map(a)),
            Node::Exp(a) => self.exp(map(a)),
            Node::Ln(a) => self.ln(map(a)),
        }
    }
}
