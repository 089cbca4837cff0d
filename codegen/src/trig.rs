//! Polynomial rewriting: sin² x + cos² x = 1, and nested (Horner) rebuilding.
//!
//! An expression built from `+ − ×`, constants and integer powers is expanded into a
//! polynomial over its other nodes ("atoms": variables, sin, cos, quotients, ...). Every
//! `sin(x)^k` with k ≥ 2 whose `cos(x)` is also an atom of the expression is rewritten as
//! `sin(x)^(k−2) (1 − cos(x)²)`, like terms are collected, and the polynomial is rebuilt,
//! nested: the atom in the most terms is factored out (`p = a·q + r`, recursively), a common
//! coefficient is factored out of a sum, and signs are kept outside nodes so that x and −x are
//! one node. Terms whose coefficients cancel to round-off (|c| ≤ 64 ε · the largest coefficient
//! of the terms that produced them) are dropped. This is how rotational symmetry shows: the
//! mass matrix of an arm turning about a vertical axis does not depend on that joint angle,
//! but only after (C₁a − S₁b)² + (S₁a + C₁b)² = a² + b².
//!
//! Expanding everything loses good factorisations (a square of a long sum), so [`simplify`]
//! first works angle by angle: the expressions as polynomials in sin x and cos x only, every
//! subexpression free of them an opaque coefficient (a and b above stay as they are); then
//! once fully expanded. After each pass, root by root, the rewritten form is kept only when it
//! lowers the weighted cost of the whole set (shared nodes counted once; see [`cost`]).
//! Expansion gives up beyond [`MAX_TERMS`] terms, after [`EXPAND_BUDGET`] term operations in
//! one pass, and once a derivation has spent [`crate::ir::REWRITE_BUDGET`]: the rewrite is
//! best-effort, and the generator's time stays polynomial in the size of the arm.
//!
//! This file is long: one rewrite, sines and cosines as polynomials, with its cost model, its
//! budgets and its tests; its passes share the polynomial type.

use std::collections::BTreeMap;

use rustc_hash::{FxHashMap as HashMap, FxHashSet as HashSet};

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
    /// `self + sign·o`; `None` if a coefficient overflows.
    fn add(&self, o: &Poly, sign: f64) -> Option<Poly> {
        let mut r = self.clone();
        for (m, (c, mag)) in &o.terms {
            r.add_term(m.clone(), sign * c, *mag);
        }
        r.terms
            .values()
            .all(|(c, g)| c.is_finite() && g.is_finite())
            .then_some(r)
    }
    /// `self · o`; `None` beyond [`MAX_TERMS`] terms, or if a coefficient product overflows or
    /// underflows (the graph's own folding refuses those too, and keeps the operation).
    fn mul(&self, o: &Poly) -> Option<Poly> {
        if self.terms.len().saturating_mul(o.terms.len()) > MAX_TERMS * 4 {
            return None;
        }
        let mut r = Poly::default();
        for (ma, (ca, ga)) in &self.terms {
            for (mb, (cb, gb)) in &o.terms {
                if *ca == 0.0 || *cb == 0.0 {
                    continue; // a term that cancelled (pruned later)
                }
                let (c, g) = (ca * cb, ga * gb);
                if !c.is_normal() || !g.is_finite() {
                    return None;
                }
                r.add_term(mono_mul(ma, mb), c, g);
            }
        }
        (r.terms.len() <= MAX_TERMS && r.terms.values().all(|(c, _)| c.is_finite())).then_some(r)
    }
    fn prune(&mut self) {
        self.terms
            .retain(|_, (c, mag)| c.abs() > crate::ir::ROUNDOFF * *mag);
    }
}

/// The product of two monomials (a merge of two sorted lists).
fn mono_mul(a: &Mono, b: &Mono) -> Mono {
    let mut r = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        match a[i].0.cmp(&b[j].0) {
            std::cmp::Ordering::Less => {
                r.push(a[i]);
                i += 1;
            }
            std::cmp::Ordering::Greater => {
                r.push(b[j]);
                j += 1;
            }
            std::cmp::Ordering::Equal => {
                r.push((a[i].0, a[i].1 + b[j].1));
                i += 1;
                j += 1;
            }
        }
    }
    r.extend_from_slice(&a[i..]);
    r.extend_from_slice(&b[j..]);
    r
}

struct Expander<'g> {
    g: &'g Graph,
    memo: HashMap<Id, Option<Poly>>,
    /// When set, only these nodes are expanded; every other node is an atom (an opaque
    /// coefficient), so that a rewrite about one angle keeps the rest of an expression as it is.
    expand: Option<HashSet<Id>>,
    /// Term operations done so far, and the most this pass may do ([`EXPAND_BUDGET`], or
    /// less when the graph's [`crate::ir::REWRITE_BUDGET`] is nearly spent).
    work: usize,
    limit: usize,
}

impl Expander<'_> {
    /// Whether a node is an atom of the expansion (its children are not looked at).
    fn is_atom(&self, id: Id) -> bool {
        if self.expand.as_ref().is_some_and(|e| !e.contains(&id)) {
            return true;
        }
        !matches!(
            self.g.node(id),
            Node::Const(_) | Node::Add(..) | Node::Sub(..) | Node::Neg(_) | Node::Mul(..)
        ) && !matches!(self.g.node(id), Node::Powi(_, n) if (0..=8).contains(&n))
    }

    /// The polynomials of `roots` (None where expansion gives up). Only the nodes above the
    /// atoms are visited, children before parents (ids are in arena order), without recursion.
    fn polys(&mut self, roots: &[Id]) -> Vec<Option<Poly>> {
        let mut seen = HashSet::default();
        let mut stack: Vec<Id> = roots.to_vec();
        let mut order = Vec::new();
        while let Some(id) = stack.pop() {
            if self.memo.contains_key(&id) || !seen.insert(id) {
                continue;
            }
            order.push(id);
            if !self.is_atom(id) {
                stack.extend(self.g.node(id).children());
            }
        }
        order.sort_unstable();
        for id in order {
            let p = self.node_poly(id);
            self.memo.insert(id, p);
        }
        roots.iter().map(|r| self.memo[r].clone()).collect()
    }

    fn node_poly(&mut self, id: Id) -> Option<Poly> {
        if self.is_atom(id) {
            return Some(Poly::atom(id));
        }
        let size = |s: &Self, c: Id| {
            s.memo
                .get(&c)
                .and_then(|p| p.as_ref())
                .map_or(0, |p| p.terms.len())
        };
        let work = match self.g.node(id) {
            Node::Mul(a, b) => size(self, a).saturating_mul(size(self, b)),
            Node::Powi(a, n) => size(self, a).saturating_pow(n.unsigned_abs().min(8)),
            n => n.children().map(|c| size(self, c)).sum(),
        };
        self.work = self.work.saturating_add(work);
        if self.work > self.limit {
            return None;
        }
        let memo = &self.memo;
        let get = |c: Id| memo.get(&c).and_then(|p| p.as_ref());
        Some(match self.g.node(id) {
            Node::Const(b) => Poly::constant(f64::from_bits(b)),
            Node::Add(a, b) => get(a)?.add(get(b)?, 1.0)?,
            Node::Sub(a, b) => get(a)?.add(get(b)?, -1.0)?,
            Node::Neg(a) => Poly::default().add(get(a)?, -1.0)?,
            Node::Mul(a, b) => get(a)?.mul(get(b)?)?,
            Node::Powi(a, n) if (0..=8).contains(&n) => {
                let base = get(a)?;
                let mut r = Poly::constant(1.0);
                for _ in 0..n {
                    r = r.mul(base)?;
                }
                r
            }
            _ => unreachable!("atoms are handled above"),
        })
    }
}

/// Largest number of term operations (a product of polynomials of m and n terms costs m·n)
/// one expansion pass may do before it gives up on the roots it has not reached: the
/// rewrite is best-effort, and keeps the generator's time polynomial in the size of the arm.
/// FLEBOT II's largest pass (the Coriolis terms) does about 20 000, 1/13 of it.
pub const EXPAND_BUDGET: usize = 1 << 18;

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
        // Nothing to rewrite, but the terms that cancelled to round-off go all the same (an
        // earlier pass may have removed the sines that made a pair: the potential of FLEBOT II
        // kept a -1.1e-13 ey2 ey3 otherwise).
        let mut out = p.clone();
        out.prune();
        return Some(out);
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

/// A monomial's product, atoms in id order (so that equal monomials are one node).
fn product(g: &mut Graph, m: &[(Id, u32)]) -> Id {
    let mut t = g.one();
    for (a, e) in m {
        let f = g.powi(*a, *e as i32);
        t = g.mul(t, f);
    }
    t
}

/// Rebuild a polynomial as a sum of monomials (the form the expansion gives).
fn rebuild_flat(g: &mut Graph, p: &Poly) -> Id {
    let mut acc = g.zero();
    for (m, (c, _)) in &p.terms {
        let pm = product(g, m);
        let cm = g.constant(*c);
        let t = g.mul(cm, pm);
        acc = g.add(acc, t);
    }
    acc
}

/// Rebuild a polynomial in nested (multivariate Horner) form: the atom that occurs in the
/// most terms is factored out, `p = a·q + r`, and both parts are rebuilt the same way; a
/// common coefficient magnitude is factored out of a sum. Signs are kept out of the nodes
/// (a part is built as ±node, and combined by `+` or `−`), so that x and −x are one node.
/// Sub-polynomials that come out equal in different outputs are one node (hash-consing), so
/// the choice of atoms is made deterministically (most terms, then lowest id).
fn rebuild_horner(g: &mut Graph, p: &Poly) -> Id {
    let mut terms: Vec<(Mono, f64)> = p.terms.iter().map(|(m, (c, _))| (m.clone(), *c)).collect();
    terms.retain(|(_, c)| *c != 0.0);
    let (n, negated) = horner(g, terms);
    if negated {
        g.neg(n)
    } else {
        n
    }
}

/// `±a ± b` for signed parts.
fn signed_add(g: &mut Graph, (a, na): (Id, bool), (b, nb): (Id, bool)) -> (Id, bool) {
    match (na, nb) {
        (false, false) => (g.add(a, b), false),
        (false, true) => (g.sub(a, b), false),
        (true, false) => (g.sub(b, a), false),
        (true, true) => (g.add(a, b), true),
    }
}

/// A polynomial as (node, negated): its value is the node, or minus it.
fn horner(g: &mut Graph, terms: Vec<(Mono, f64)>) -> (Id, bool) {
    match terms.len() {
        0 => return (g.zero(), false),
        1 => {
            let (m, c) = &terms[0];
            let pm = product(g, m);
            let cm = g.constant(c.abs());
            return (g.mul(cm, pm), *c < 0.0);
        }
        _ => {}
    }
    // Common coefficient magnitude: c·(x ± y ± ...) costs one multiply instead of several.
    let c0 = terms[0].1.abs();
    if c0 != 1.0 && terms.iter().all(|(_, c)| c.abs() == c0) {
        let inner: Vec<(Mono, f64)> = terms.iter().map(|(m, c)| (m.clone(), c.signum())).collect();
        let (q, nq) = horner(g, inner);
        let cm = g.constant(c0);
        return (g.mul(cm, q), nq);
    }
    // The atom in the most terms.
    let mut count: BTreeMap<Id, usize> = BTreeMap::new();
    for (m, _) in &terms {
        for (a, _) in m {
            *count.entry(*a).or_insert(0) += 1;
        }
    }
    let best = count
        .iter()
        .max_by(|x, y| x.1.cmp(y.1).then(y.0.cmp(x.0)))
        .map(|(a, n)| (*a, *n));
    match best {
        Some((a, n)) if n >= 2 => {
            let (mut with, mut without) = (Vec::new(), Vec::new());
            for (m, c) in terms {
                match m.iter().position(|(x, _)| *x == a) {
                    Some(i) => {
                        let mut q = m;
                        if q[i].1 == 1 {
                            q.remove(i);
                        } else {
                            q[i].1 -= 1;
                        }
                        with.push((q, c));
                    }
                    None => without.push((m, c)),
                }
            }
            let (q, nq) = horner(g, with);
            let aq = (g.mul(a, q), nq);
            if without.is_empty() {
                return aq;
            }
            let r = horner(g, without);
            signed_add(g, r, aq)
        }
        _ => {
            // No atom shared by two terms: a plain sum.
            let mut it = terms.into_iter();
            let first = it.next().map(|t| horner(g, vec![t]));
            let mut acc = first.unwrap_or((g.zero(), false));
            for t in it {
                let x = horner(g, vec![t]);
                acc = signed_add(g, acc, x);
            }
            acc
        }
    }
}

/// The (sin x, cos x) pairs that occur in `roots`.
fn trig_pairs(g: &Graph, roots: &[Id]) -> Vec<(Id, Id)> {
    let sched = g.schedule(roots);
    // Each argument's first cosine in the schedule (a lookup, not a scan per sine).
    let mut cos_of: HashMap<Id, Id> = HashMap::default();
    for &c in &sched {
        if let Node::Cos(x) = g.node(c) {
            cos_of.entry(x).or_insert(c);
        }
    }
    let mut pairs = Vec::new();
    for &a in &sched {
        if let Node::Sin(x) = g.node(a) {
            if let Some(&c) = cos_of.get(&x) {
                pairs.push((a, c));
            }
        }
    }
    pairs
}

/// Simplify a set of expressions together. Two kinds of pass, each keeping, root by root,
/// whichever form lowers the cost of the whole set (shared nodes once; see [`cost`]):
/// - for each angle x whose sine and cosine both occur: the expressions expanded as
///   polynomials in sin x and cos x only (every subexpression free of them is an opaque
///   coefficient), sin² x + cos² x = 1 applied, and rebuilt nested; this is how a rotation
///   cancels, e.g. (C₁a − S₁b)² + (S₁a + C₁b)² = a² + b² with a and b kept as they are;
/// - the expressions expanded completely, reduced the same way, and rebuilt nested or flat.
///
/// A root whose expansion gives up is kept as it was.
pub fn simplify(g: &mut Graph, roots: &[Id]) -> Vec<Id> {
    simplify_beside(g, roots, &[])
}

/// [`simplify`], with `fixed` roots that are computed beside `roots` and not rewritten (a
/// function's pivot checks): their nodes count in every cost comparison, so that a rewrite
/// that only seems cheaper because it stops sharing with them is not taken.
pub fn simplify_beside(g: &mut Graph, roots: &[Id], fixed: &[Id]) -> Vec<Id> {
    // Work on distinct roots (M_ij and M_ji are one node and must stay one).
    let mut uniq: Vec<Id> = roots.to_vec();
    uniq.sort_unstable();
    uniq.dedup();
    let new = simplify_distinct(g, &uniq, fixed);
    let map: HashMap<Id, Id> = uniq.into_iter().zip(new).collect();
    roots.iter().map(|r| map[r]).collect()
}

fn simplify_distinct(g: &mut Graph, roots: &[Id], fixed: &[Id]) -> Vec<Id> {
    let mut cur = roots.to_vec();
    for (s, c) in trig_pairs(g, roots) {
        if g.out_of_budget() {
            // The derivation's budget is spent (crate::budget): its result is discarded.
            return cur;
        }
        let sched = g.schedule(&cur);
        let mut dep = HashSet::default();
        for id in sched {
            if id == s || id == c || g.node(id).children().any(|k| dep.contains(&k)) {
                dep.insert(id);
            }
        }
        cur = pass(g, &cur, fixed, Some(dep));
    }
    pass(g, &cur, fixed, None)
}

/// One expansion pass (see [`simplify`]).
fn pass(g: &mut Graph, roots: &[Id], fixed: &[Id], expand: Option<HashSet<Id>>) -> Vec<Id> {
    if g.out_of_budget() {
        return roots.to_vec();
    }
    let mut ex = Expander {
        g,
        memo: HashMap::default(),
        expand,
        work: 0,
        limit: EXPAND_BUDGET.min(crate::ir::REWRITE_BUDGET.saturating_sub(g.rewrite_work)),
    };
    let polys = ex.polys(roots);
    let ex_nodes = ex.memo.len() as u64;
    let work = ex.work;
    g.rewrite_work = g.rewrite_work.saturating_add(work);
    // A term operation costs a few ns, a tenth of a node built or visited.
    g.charge(work as u64 / 16 + ex_nodes);
    let reduced: Vec<Option<Poly>> = polys
        .iter()
        .map(|p| p.as_ref().and_then(|p| reduce(g, p)))
        .collect();
    if reduced.iter().all(Option::is_none) {
        return roots.to_vec();
    }
    // Two candidate forms per root: nested, and the flat sum of the older rewrite.
    let mut best: Vec<Id> = roots.to_vec();
    let with_fixed = |v: &[Id]| -> Vec<Id> { v.iter().chain(fixed).copied().collect() };
    let first = Live::new(g, &with_fixed(&best));
    g.charge(first.visits);
    let mut best_cost = first.cost;
    for build in [rebuild_horner as fn(&mut Graph, &Poly) -> Id, rebuild_flat] {
        let cand: Vec<Id> = roots
            .iter()
            .zip(&reduced)
            .map(|(&r, p)| p.as_ref().map_or(r, |p| build(g, p)))
            .collect();
        if cand == roots {
            continue;
        }
        // All rewritten, then entry by entry whichever of the two forms is cheaper overall.
        let all = Live::new(g, &with_fixed(&cand));
        g.charge(all.visits);
        let mut cur = if all.cost < best_cost {
            cand.clone()
        } else {
            best.clone()
        };
        let mut live = Live::new(g, &with_fixed(&cur));
        for i in 0..cur.len() {
            if live.visits > 1 << 16 {
                g.charge(std::mem::take(&mut live.visits));
                if g.out_of_budget() {
                    return roots.to_vec();
                }
            }
            let alt = if cur[i] == cand[i] { best[i] } else { cand[i] };
            if alt == cur[i] {
                continue;
            }
            let before = live.cost;
            live.remove(g, cur[i]);
            live.add(g, alt);
            if live.cost < before {
                cur[i] = alt;
            } else {
                live.remove(g, alt);
                live.add(g, cur[i]);
            }
        }
        g.charge(live.visits);
        if live.cost < best_cost {
            best = cur;
            best_cost = live.cost;
        }
    }
    best
}

/// What a node costs when the rewrite chooses between two forms: an operation counts 1, a
/// division [`DIV_WEIGHT`], a sine, cosine, tangent, exponential, logarithm or square root
/// [`CALL_WEIGHT`] (a library call is tens of additions' time), so that no rewrite trades
/// one sin for a few multiplications. The op counts reported stay plain counts.
fn weight(g: &Graph, id: Id) -> usize {
    let c = g.op_count_nodes([id]);
    c.add + c.mul + c.neg + DIV_WEIGHT * c.div + CALL_WEIGHT * (c.transcendental + c.sqrt)
}

/// Weight of a division in [`cost`].
pub const DIV_WEIGHT: usize = 4;
/// Weight of a sin, cos, tan, exp, ln or sqrt in [`cost`].
pub const CALL_WEIGHT: usize = 16;

/// The weighted cost of the nodes reachable from `roots` (each shared node once), as the
/// rewrite weighs them (see [`weight`]).
pub fn cost(g: &Graph, roots: &[Id]) -> usize {
    g.schedule(roots).into_iter().map(|id| weight(g, id)).sum()
}

/// The nodes reachable from a multiset of roots, with reference counts, and their total
/// weighted cost: adding or removing a root updates the cost in time proportional to the
/// nodes it alone reaches.
struct Live {
    count: HashMap<Id, u32>,
    cost: usize,
    /// Nodes visited so far (charged to the derivation's budget, crate::budget).
    visits: u64,
}

impl Live {
    fn new(g: &Graph, roots: &[Id]) -> Live {
        let mut l = Live {
            count: HashMap::default(),
            cost: 0,
            visits: 0,
        };
        for &r in roots {
            l.add(g, r);
        }
        l
    }
    fn add(&mut self, g: &Graph, root: Id) {
        let mut stack = vec![root];
        while let Some(id) = stack.pop() {
            self.visits += 1;
            let c = self.count.entry(id).or_insert(0);
            *c += 1;
            if *c == 1 {
                self.cost += weight(g, id);
                stack.extend(g.node(id).children());
            }
        }
    }
    fn remove(&mut self, g: &Graph, root: Id) {
        let mut stack = vec![root];
        while let Some(id) = stack.pop() {
            self.visits += 1;
            let Some(c) = self.count.get_mut(&id) else {
                continue;
            };
            *c -= 1;
            if *c == 0 {
                self.count.remove(&id);
                self.cost -= weight(g, id);
                stack.extend(g.node(id).children());
            }
        }
    }
}

/// `sin(a ± b)` and `cos(a ± b)` by the addition formulas wherever the sines and cosines of
/// `a` and `b` are computed by the same roots anyway: two multiplications and an addition
/// instead of a library call (FLEBOT II's `sin(theta2 + theta3)`: one `sincos` less per
/// call of every function that reads it). Returns the new roots.
pub fn expand_angle_sums(g: &mut Graph, roots: &[Id]) -> Vec<Id> {
    let order = g.schedule(roots);
    let ids: HashMap<Node, Id> = order.iter().map(|&id| (g.node(id), id)).collect();
    let has = |x: Id| ids.contains_key(&Node::Sin(x)) && ids.contains_key(&Node::Cos(x));
    let mut new: HashMap<Id, Id> = HashMap::default();
    for &id in &order {
        let n = g.node(id);
        let r = match n {
            Node::Sin(arg) | Node::Cos(arg) => {
                let split = match g.node(arg) {
                    Node::Add(a, b) if has(a) && has(b) => Some((a, b, false)),
                    Node::Sub(a, b) if has(a) && has(b) => Some((a, b, true)),
                    _ => None,
                };
                match split {
                    Some((a, b, minus)) => {
                        // The original nodes: computed by these roots anyway (a rebuilt
                        // copy has the same value).
                        let (sa, ca) = (ids[&Node::Sin(a)], ids[&Node::Cos(a)]);
                        let (sb, cb) = (ids[&Node::Sin(b)], ids[&Node::Cos(b)]);
                        if matches!(n, Node::Sin(_)) {
                            let (x, y) = (g.mul(sa, cb), g.mul(ca, sb));
                            if minus {
                                g.sub(x, y)
                            } else {
                                g.add(x, y)
                            }
                        } else {
                            let (x, y) = (g.mul(ca, cb), g.mul(sa, sb));
                            if minus {
                                g.add(x, y)
                            } else {
                                g.sub(x, y)
                            }
                        }
                    }
                    None => {
                        let m = &new;
                        g.rebuild(n, |c| m[&c])
                    }
                }
            }
            Node::Const(_) | Node::Var(_) => id,
            _ => {
                let m = &new;
                g.rebuild(n, |c| m[&c])
            }
        };
        new.insert(id, r);
    }
    roots.iter().map(|r| new[r]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ir::VarKind;

    /// Terms whose coefficients cancel to round-off go even where no sine has its cosine
    /// beside it (nothing to rewrite): 0.30000000000000004·xy − 0.3·xy is 0, not 5.6e-17·xy.
    #[test]
    fn round_off_residue_goes_without_a_trig_pair() {
        let mut g = Graph::new();
        let x = g.var("x", VarKind::Joint(0));
        let y = g.var("y", VarKind::Deflection(0));
        let xy = g.mul(x, y);
        let a = g.constant(0.1 * 3.0);
        let b = g.constant(0.3);
        let (ax, bx) = (g.mul(a, xy), g.mul(b, xy));
        let r = g.sub(ax, bx);
        assert_ne!(0.1 * 3.0 - 0.3, 0.0);
        let out = simplify(&mut g, &[r]);
        assert!(g.is_zero(out[0]), "{:?}", g.node(out[0]));
        // A coefficient that does not cancel stays.
        let c = g.constant(0.2);
        let cx = g.mul(c, xy);
        let s = g.sub(ax, cx);
        let out = simplify(&mut g, &[s]);
        assert!(!g.is_zero(out[0]));
    }
}
