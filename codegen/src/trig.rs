//! Trigonometric simplification: sin² x + cos² x = 1.
//!
//! An expression built from `+ − ×`, constants and integer powers is expanded into a
//! polynomial over its other nodes ("atoms": variables, sin, cos, quotients, ...). Every
//! `sin(x)^k` with k ≥ 2 whose `cos(x)` is also an atom of the expression is rewritten as
//! `sin(x)^(k−2) (1 − cos(x)²)`, like terms are collected, and the polynomial is rebuilt.
//! Terms whose coefficients cancel to round-off (|c| ≤ 64 ε · the largest coefficient of the
//! terms that produced them) are dropped. This is how rotational symmetry shows: the mass
//! matrix of an arm turning about a vertical axis does not depend on that joint angle at
//! e = 0, but only after (C₁a − S₁b)² + (S₁a + C₁b)² = a² + b².
//!
//! The caller keeps the rewritten expressions only when they cost fewer operations (expansion
//! can also lose a good factorisation), and expansion gives up beyond [`MAX_TERMS`] terms.

use std::collections::{BTreeMap, HashMap};

use crate::ir::{Graph, Id, Node};

/// Largest polynomial (number of terms) expansion may produce before giving up.
pub const MAX_TERMS: usize = 4096;

/// A monomial: atoms with positive exponents, sorted by atom id.
type Mono = Vec<(Id, u32)>;

/// A polynomial: monomial -> (coefficient, magnitude of the largest contribution).
#[derive(Clone, Debug, Default)]
struct Poly {
    terms: BTreeMap<Mono, (f64, f64)>,
}

impl Poly {
    fn constant(c: f64) -> Poly {
        let mut p = Poly::default();
        if c != 0.0 {
            p.terms.insert(Vec::new(), (c, c.abs()));
        }
        p
    }
    fn atom(id: Id) -> Poly {
        let mut p = Poly::default();
        p.terms.insert(vec![(id, 1)], (1.0, 1.0));
        p
    }
    fn add_term(&mut self, m: Mono, c: f64, mag: f64) {
        let e = self.terms.entry(m).or_insert((0.0, 0.0));
        e.0 += c;
        e.1 = e.1.max(mag);
    }
    fn add(&self, o: &Poly, sign: f64) -> Poly {
        let mut r = self.clone();
        for (m, (c, mag)) in &o.terms {
            r.add_term(m.clone(), sign * c, *mag);
        }
        r
    }
    fn mul(&self, o: &Poly) -> Option<Poly> {
        if self.terms.len().saturating_mul(o.terms.len()) > MAX_TERMS * 4 {
            return None;
        }
        let mut r = Poly::default();
        for (ma, (ca, ga)) in &self.terms {
            for (mb, (cb, gb)) in &o.terms {
                r.add_term(mono_mul(ma, mb), ca * cb, ga * gb);
            }
        }
        (r.terms.len() <= MAX_TERMS).then_some(r)
    }
    fn prune(&mut self) {
        self.terms
            .retain(|_, (c, mag)| c.abs() > 64.0 * f64::EPSILON * *mag);
    }
}

fn mono_mul(a: &Mono, b: &Mono) -> Mono {
    let mut r: BTreeMap<Id, u32> = a.iter().copied().collect();
    for (id, e) in b {
        *r.entry(*id).or_insert(0) += e;
    }
    r.into_iter().collect()
}

struct Expander<'g> {
    g: &'g Graph,
    memo: HashMap<Id, Option<Poly>>,
}

impl Expander<'_> {
    fn poly(&mut self, id: Id) -> Option<Poly> {
        if let Some(p) = self.memo.get(&id) {
            return p.clone();
        }
        // Children first (iteratively over the schedule, so deep graphs do not recurse).
        for c in self.g.schedule(&[id]) {
            if !self.memo.contains_key(&c) {
                let p = self.node_poly(c);
                self.memo.insert(c, p);
            }
        }
        self.memo[&id].clone()
    }

    fn node_poly(&mut self, id: Id) -> Option<Poly> {
        let get = |s: &Self, c: Id| s.memo.get(&c).cloned().flatten();
        Some(match self.g.node(id) {
            Node::Const(b) => Poly::constant(f64::from_bits(b)),
            Node::Add(a, b) => get(self, a)?.add(&get(self, b)?, 1.0),
            Node::Sub(a, b) => get(self, a)?.add(&get(self, b)?, -1.0),
            Node::Neg(a) => Poly::default().add(&get(self, a)?, -1.0),
            Node::Mul(a, b) => get(self, a)?.mul(&get(self, b)?)?,
            Node::Powi(a, n) if (0..=8).contains(&n) => {
                let base = get(self, a)?;
                let mut r = Poly::constant(1.0);
                for _ in 0..n {
                    r = r.mul(&base)?;
                }
                r
            }
            _ => Poly::atom(id),
        })
    }
}

/// Largest number of rewriting steps [`reduce`] may take on one polynomial before giving up.
/// A monomial with k squared sines whose cosines are atoms too expands into 2^k terms (a
/// spec of nested `cos(cos(…))` gives k = 24 in the mass matrix): the rewrite is abandoned,
/// and the expression kept as it was, long before that.
pub const MAX_REDUCE_STEPS: usize = 16 * MAX_TERMS;

/// Rewrite sin(x)^k as sin(x)^(k-2) (1 - cos(x)^2) wherever cos(x) is an atom too; `None`
/// when that would take more than [`MAX_REDUCE_STEPS`] steps or give more than
/// [`MAX_TERMS`] terms.
fn reduce(g: &Graph, p: &Poly) -> Option<Poly> {
    // sin atom -> its cos atom
    let mut pairs: BTreeMap<Id, Id> = BTreeMap::new();
    let atoms: Vec<Id> = p
        .terms
        .keys()
        .flat_map(|m| m.iter().map(|(a, _)| *a))
        .collect();
    for &a in &atoms {
        if let Node::Sin(x) = g.node(a) {
            if let Some(&c) = atoms.iter().find(|&&c| g.node(c) == Node::Cos(x)) {
                pairs.insert(a, c);
            }
        }
    }
    if pairs.is_empty() {
        return Some(p.clone());
    }
    let mut work: Vec<(Mono, f64, f64)> = p
        .terms
        .iter()
        .map(|(m, (c, g))| (m.clone(), *c, *g))
        .collect();
    let mut out = Poly::default();
    let mut steps = 0usize;
    while let Some((m, c, mag)) = work.pop() {
        steps += 1;
        if steps > MAX_REDUCE_STEPS || out.terms.len() > MAX_TERMS {
            return None;
        }
        let hit = m.iter().position(|(a, e)| *e >= 2 && pairs.contains_key(a));
        match hit {
            None => out.add_term(m, c, mag),
            Some(i) => {
                let (s, e) = m[i];
                let cos = pairs[&s];
                let mut base = m.clone();
                if e == 2 {
                    base.remove(i);
                } else {
                    base[i].1 = e - 2;
                }
                // s^2 -> 1 - c^2
                work.push((base.clone(), c, mag));
                work.push((mono_mul(&base, &vec![(cos, 2)]), -c, mag));
            }
        }
    }
    out.prune();
    Some(out)
}

fn rebuild(g: &mut Graph, p: &Poly) -> Id {
    let mut acc = g.zero();
    for (m, (c, _)) in &p.terms {
        let mut t = g.constant(*c);
        for (a, e) in m {
            let f = g.powi(*a, *e as i32);
            t = g.mul(t, f);
        }
        acc = g.add(acc, t);
    }
    acc
}

/// Simplify a set of expressions together; returns the new roots, or the old ones when the
/// rewrite does not lower their (shared) operation count or expansion gives up.
pub fn simplify(g: &mut Graph, roots: &[Id]) -> Vec<Id> {
    let mut ex = Expander {
        g,
        memo: HashMap::new(),
    };
    let mut polys = Vec::with_capacity(roots.len());
    for &r in roots {
        match ex.poly(r) {
            Some(p) => polys.push(p),
            None => return roots.to_vec(),
        }
    }
    let mut reduced: Vec<Poly> = Vec::with_capacity(polys.len());
    for p in &polys {
        match reduce(g, p) {
            Some(r) => reduced.push(r),
            None => return roots.to_vec(),
        }
    }
    let new: Vec<Id> = reduced.iter().map(|p| rebuild(g, p)).collect();
    if g.op_count(&new).total() < g.op_count(roots).total() {
        new
    } else {
        roots.to_vec()
    }
}
