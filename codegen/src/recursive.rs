//! Recursive dynamics of a `[chain]` spec, unrolled into the IR at build time: the mass
//! matrix by the composite-rigid-body algorithm, the bias forces h by recursive Newton–Euler
//! (gravity off), the gravity forces g from the composite masses and first moments, the tip's
//! Jacobians and the bias acceleration J̇θ̇ from the links' spatial frames, the tip and the
//! bodies' positions by forward kinematics (Featherstone, *Rigid Body Dynamics Algorithms*,
//! ch. 5-6; the conventions are [`crate::spatial`]'s).
//!
//! Every link is one movable element of the chain, in a frame of its own:
//! - a revolute joint's frame is turned so that its axis is z (a constant rotation folded
//!   into the link's inertia and into its children's constant transforms), so that its motion
//!   subspace is the constant `(e_z, 0)`, its transform `Rz(q)` after constant steps, and its
//!   generalised force the z moment;
//! - a beam is a joint whose transform reads only its own deflections: the tip at
//!   `[L, y, z]`, turned by the proper (Cayley) rotation of its tip rotation φ (the bending's after the twist's); its motion
//!   subspace `S(e)` (angular part `vee(Rᵀ ∂R/∂e_k)`, linear part `Rᵀ ∂t/∂e_k`, in the tip's
//!   coordinates) and its velocity-product term `c_J = Σ_k ė_k ∂(S ė)/∂e_k` are derived
//!   symbolically;
//! - fixed frames are merged into the link they ride on (their transforms and the bodies on
//!   them become constants of that link).
//!
//! Each body's inertia is a constant (or run-time-parameter) expression in its link's frame;
//! the recursions run in the links' own coordinates; only the tip's Jacobians and the
//! positions are in the base frame. The work is linear in the number of links except the mass
//! matrix's off-diagonal blocks (one force transform per ancestor pair).
//!
//! This file is long: the recursions and what they need of the chain (its links, frames,
//! beams and bodies in the links' coordinates) read together; the spatial algebra itself is
//! `spatial.rs`.

use std::collections::{BTreeMap, BTreeSet};

use flebot_model_spec::{DynamicsPath, ExprKind, ForwardMethod, FrameKind, Spec};

use crate::diff::Differentiator;
use crate::error::{unres, DeriveError};
use crate::ir::{Graph, Id, Node};
use crate::linalg::Mat;
use crate::lower::{Coords, Env};
use crate::spatial::{
    add3, constant_rotation, cross, dot, identity3, mul_mm, mul_mtv, mul_mv, mul_numbers, rot_z,
    rpy_matrix, sub3, sym_congruence, z_onto, Force, Inertia, Motion, Step, Sym3, M3, V3,
};

mod articulated;
pub use articulated::{ForwardInputs, PIVOTS};

/// Which derivation of the dynamics a spec gets, and why.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Choice {
    pub path: DynamicsPath,
    /// Why, in a phrase (`flebot check` prints it).
    pub reason: String,
}

impl Choice {
    pub fn is_recursive(&self) -> bool {
        self.path == DynamicsPath::Recursive
    }
}

/// The path a spec gets: recursive for a `[chain]` spec wherever the recursion reproduces its
/// model (every body on a chain frame, kinematics exact, each beam's rotation reading only
/// its own deflections), unless it asks for `dynamics = "lagrange"`; the Lagrangian
/// derivation otherwise. A spec that asks for `dynamics = "recursive"` where it does not
/// apply is an error naming why.
pub fn choose(spec: &Spec) -> Result<Choice, DeriveError> {
    let lagrange = |reason: String| {
        Ok(Choice {
            path: DynamicsPath::Lagrange,
            reason,
        })
    };
    let Some(chain) = &spec.chain else {
        return lagrange("no [chain]: the kinematics are written by hand".into());
    };
    if chain.dynamics == Some(DynamicsPath::Lagrange) {
        return lagrange("the spec asks for it (chain.dynamics = \"lagrange\")".into());
    }
    match obstacle(spec) {
        None => Ok(Choice {
            path: DynamicsPath::Recursive,
            reason: if chain.dynamics.is_some() {
                "the spec asks for it (chain.dynamics = \"recursive\")".into()
            } else {
                "a [chain] whose bodies all ride on its frames (the default)".into()
            },
        }),
        Some(why) if chain.dynamics == Some(DynamicsPath::Recursive) => Err(DeriveError(format!(
            "chain.dynamics = \"recursive\", but the recursion cannot reproduce this model: {why}; use dynamics = \"lagrange\""
        ))),
        Some(why) => lagrange(why),
    }
}

/// How the recursive path computes the forward dynamics: the spec's
/// `chain.forward_dynamics`, else the LDLᵀ of the recursive M (measured faster than the
/// articulated-body recursion on arm6, UR5, Panda and iiwa, with 5-24 % fewer operations
/// on every shipped chain:
/// BENCHMARKS.md "Forward dynamics: the articulated-body recursion against the LDLᵀ").
pub fn forward_method(spec: &Spec) -> ForwardMethod {
    spec.chain
        .as_ref()
        .and_then(|c| c.forward)
        .unwrap_or(ForwardMethod::Ldlt)
}

/// Why the recursion cannot reproduce a chain spec's model, if it cannot.
fn obstacle(spec: &Spec) -> Option<String> {
    let chain = spec.chain.as_ref()?;
    if spec.first_order_kinematics {
        return Some(
            "deflection_order = 1: first-order kinematics are not rigid transforms".into(),
        );
    }
    if spec.gravity.len() != 3 || spec.m() != 3 {
        return Some("the tip or gravity is not a 3-vector".into());
    }
    if let Some(b) = spec.bodies.iter().find(|b| b.frame.is_none()) {
        return Some(format!(
            "body `{}` has no frame (its position is written by hand)",
            b.name
        ));
    }
    let coords: BTreeSet<&str> = spec
        .joints
        .iter()
        .chain(&spec.deflections)
        .map(|c| c.name.as_str())
        .collect();
    let mut reads = Reads::new(spec, &coords);
    for f in &chain.frames {
        let FrameKind::Beam(b) = &f.kind else {
            continue;
        };
        let moves = [&b.y, &b.z, &b.twist].iter().any(|c| c.is_some());
        if moves && !chain.cayley {
            return Some(format!(
                "beam `{}` turns by I + [φ]× (chain.beam_rotation = \"small-angle\", the default), which is not a rigid rotation; chain.beam_rotation = \"cayley\" makes it one",
                f.name
            ));
        }
        let own: BTreeSet<&str> = [&b.y, &b.z, &b.twist]
            .into_iter()
            .flatten()
            .map(String::as_str)
            .collect();
        for e in b.rotation.iter().chain([&b.length]) {
            if let Some(c) = reads
                .coordinates(e)
                .into_iter()
                .find(|c| !own.contains(c.as_str()))
            {
                return Some(format!(
                    "beam `{}`'s rotation or length reads `{c}`, not only its own deflections",
                    f.name
                ));
            }
        }
    }
    None
}

/// The coordinates an expression reads, through the spec's definitions (memoised).
struct Reads<'s> {
    spec: &'s Spec,
    coords: &'s BTreeSet<&'s str>,
    memo: BTreeMap<String, BTreeSet<String>>,
}

impl<'s> Reads<'s> {
    fn new(spec: &'s Spec, coords: &'s BTreeSet<&'s str>) -> Self {
        Reads {
            spec,
            coords,
            memo: BTreeMap::new(),
        }
    }
    fn coordinates(&mut self, e: &flebot_model_spec::Expr) -> BTreeSet<String> {
        let mut names = Vec::new();
        e.names(&mut names);
        let mut out = BTreeSet::new();
        for (n, _, _) in names {
            out.extend(self.name(&n));
        }
        out
    }
    fn name(&mut self, n: &str) -> BTreeSet<String> {
        if self.coords.contains(n) {
            return [n.to_string()].into();
        }
        if let Some(r) = self.memo.get(n) {
            return r.clone();
        }
        // Definitions are sorted (no cycles): the recursion ends.
        self.memo.insert(n.to_string(), BTreeSet::new());
        let mut out = BTreeSet::new();
        if let Some(d) = self.spec.definition(n) {
            for e in d.value.entries() {
                out.extend(self.coordinates(e));
            }
        }
        self.memo.insert(n.to_string(), out.clone());
        out
    }
}

/// Where a chain frame is: on a link (or the base), at a constant pose in its coordinates.
#[derive(Clone, Debug)]
struct Place {
    link: Option<usize>,
    p: V3,
    r: M3,
}

/// One movable element of the chain.
#[derive(Clone, Debug)]
struct Link {
    parent: Option<usize>,
    /// From the parent link's frame (or the base) to this link's, the joint's own steps last.
    steps: Vec<Step>,
    /// The same transform with a dense constant rotation merged into the joint's rotation
    /// (for the recursions, which apply it to many vectors).
    merged: Vec<Step>,
    /// Indices into q = [θ | e] of the coordinates it owns.
    coords: Vec<usize>,
    /// The motion subspace: one column per coordinate, in the link's coordinates.
    s: Vec<Motion>,
    /// The joint's velocity-product term `Ṡ q̇` (zero for a revolute joint).
    c_j: Motion,
    /// The bodies riding on it, in its coordinates.
    inertia: Inertia,
}

/// The kinematic tree of a chain spec, as the recursions read it.
pub struct Tree {
    links: Vec<Link>,
    places: BTreeMap<String, Place>,
    /// q and q̇ as nodes, in the order of q = [θ | e].
    q_dot: Vec<Id>,
}

/// What the recursive path derives.
pub struct Terms {
    /// The tip from the links' forward kinematics, when the tip is a frame's origin (`None`:
    /// `[kinematics]` gives it, and it is lowered as written).
    pub tip: Option<Vec<Id>>,
    /// The same tip by point transforms from its link down to the base (matrix-vector
    /// products only: cheaper when nothing else needs the links' poses), with `tip`.
    pub tip_alone: Option<Vec<Id>>,
    /// The tip's Jacobian [J_θ | J_e] from the spatial frames (with `tip`).
    pub jacobian: Option<Mat>,
    /// The tip's acceleration with q̈ = 0 (J̇ q̇), with `tip`.
    pub tip_bias: Option<Vec<Id>>,
    /// A pose task's (issue 26; with `tip`): the tip frame's rotation in the base frame
    /// (row-major), the angular rows of its Jacobian (3 × n_q: ω = J_ω q̇ in the base frame)
    /// and its angular acceleration with q̈ = 0 (J̇_ω q̇).
    pub tip_frame: Option<(Vec<Id>, Mat, Vec<Id>)>,
    /// The full mass matrix (rotors included).
    pub mass: Mat,
    /// h(q, q̇): bias forces without gravity.
    pub h: Vec<Id>,
    /// g(q) = ∂V_g/∂q.
    pub gravity: Vec<Id>,
    /// The bodies' centres of mass in the base frame, body after body (3 entries each).
    pub body_pos: Vec<Id>,
    /// V_g = −Σ m gravity · r.
    pub v_grav: Id,
    /// The chain, for the forward dynamics by the articulated-body recursion.
    pub forward: ForwardInputs,
}

fn all_const(g: &Graph, xs: &[Id]) -> Option<Vec<f64>> {
    xs.iter().map(|&x| g.as_const(x)).collect()
}

/// A B, multiplied as numbers (and snapped) when both are constant.
fn compose(g: &mut Graph, a: &M3, b: &M3) -> M3 {
    match (all_const(g, a), all_const(g, b)) {
        (Some(x), Some(y)) => {
            let (x, y): ([f64; 9], [f64; 9]) = (
                x.try_into().unwrap_or([0.0; 9]),
                y.try_into().unwrap_or([0.0; 9]),
            );
            constant_rotation(g, &mul_numbers(&x, &y))
        }
        _ => mul_mm(g, a, b),
    }
}

/// Whether a rotation is constant with one ±1 per row (applying it costs nothing).
fn is_signed_permutation(g: &Graph, r: &M3) -> bool {
    r.iter()
        .all(|&x| matches!(g.as_const(x), Some(v) if v == 0.0 || v.abs() == 1.0))
}

fn is_identity(g: &Graph, r: &M3) -> bool {
    r.iter()
        .enumerate()
        .all(|(k, &x)| g.as_const(x) == Some(if k % 4 == 0 { 1.0 } else { 0.0 }))
}

/// The roll-pitch-yaw rotation of three lowered angles (numbers when they are constant).
fn rpy(g: &mut Graph, a: [Id; 3]) -> M3 {
    if let Some(v) = all_const(g, &a) {
        return constant_rotation(g, &rpy_matrix([v[0], v[1], v[2]]));
    }
    let rot = |g: &mut Graph, x: Id, axis: usize| -> M3 {
        let (c, s) = (g.cos(x), g.sin(x));
        let (z, o, ns) = (g.zero(), g.one(), g.neg(s));
        match axis {
            0 => [o, z, z, z, c, ns, z, s, c],
            1 => [c, z, s, z, o, z, ns, z, c],
            _ => [c, ns, z, s, c, z, z, z, o],
        }
    };
    let (rx, ry, rz) = (rot(g, a[0], 0), rot(g, a[1], 1), rot(g, a[2], 2));
    let zy = mul_mm(g, &rz, &ry);
    mul_mm(g, &zy, &rx)
}

/// The rotation of a beam's tip rotation φ, as the loader writes it
/// (`model-spec/src/load/chain.rs`): `C(0, φy, φz) C(φx, 0, 0)`.
fn beam_rotation(g: &mut Graph, phi: V3) -> M3 {
    let z = g.zero();
    let bend = cayley(g, [z, phi[1], phi[2]]);
    let twist = cayley(g, [phi[0], z, z]);
    mul_mm(g, &bend, &twist)
}

/// The Cayley rotation `C(φ) = I + ([φ]× + ½[φ]×²) / (1 + |φ|²/4)`.
fn cayley(g: &mut Graph, phi: V3) -> M3 {
    let sq: Vec<Id> = phi.iter().map(|&x| g.mul(x, x)).collect();
    let n2 = g.add(sq[0], sq[1]);
    let n2 = g.add(n2, sq[2]);
    let quarter = g.constant(0.25);
    let q = g.mul(quarter, n2);
    let one = g.one();
    let den = g.add(one, q);
    let k = g.div(one, den);
    let half = g.constant(0.5);
    let mut r = [g.zero(); 9];
    for i in 0..3 {
        for j in 0..3 {
            r[3 * i + j] = if i == j {
                let (a, b) = ((i + 1) % 3, (i + 2) % 3);
                let s = g.add(sq[a], sq[b]);
                let hs = g.mul(half, s);
                let t = g.mul(k, hs);
                g.sub(one, t)
            } else {
                // k (±φ_c + ½ φ_i φ_j), + for (i, j) a cyclic successor pair's transpose.
                let c = 3 - i - j;
                let pr = g.mul(phi[i], phi[j]);
                let hp = g.mul(half, pr);
                let lin = if (j + 1) % 3 == i {
                    phi[c]
                } else {
                    g.neg(phi[c])
                };
                let s = g.add(lin, hp);
                g.mul(k, s)
            };
        }
    }
    r
}

/// vee of the skew part `Rᵀ dR` (its (2,1), (0,2), (1,0) entries).
fn vee_rt_dr(g: &mut Graph, r: &M3, dr: &M3) -> V3 {
    let entry = |g: &mut Graph, i: usize, j: usize| {
        dot(
            g,
            &[r[i], r[3 + i], r[6 + i]],
            &[dr[j], dr[3 + j], dr[6 + j]],
        )
    };
    [entry(g, 2, 1), entry(g, 0, 2), entry(g, 1, 0)]
}

impl Tree {
    /// The links of a chain spec whose path is recursive ([`choose`]).
    pub fn build(
        g: &mut Graph,
        spec: &Spec,
        env: &Env,
        coords: &Coords,
    ) -> Result<Tree, DeriveError> {
        let chain = spec
            .chain
            .as_ref()
            .ok_or_else(|| DeriveError("internal error: recursive path without a chain".into()))?;
        let index: BTreeMap<&str, usize> = spec
            .joints
            .iter()
            .chain(&spec.deflections)
            .enumerate()
            .map(|(i, c)| (c.name.as_str(), i))
            .collect();
        let mut tree = Tree {
            links: Vec::new(),
            places: BTreeMap::new(),
            q_dot: coords.q_dot(),
        };
        let q = coords.q();
        for f in &chain.frames {
            let parent = match &f.parent {
                None => Place {
                    link: None,
                    p: crate::spatial::zero3(g),
                    r: identity3(g),
                },
                Some(p) => tree.places.get(p).cloned().ok_or_else(|| {
                    DeriveError(format!("internal error: frame `{p}` before its child"))
                })?,
            };
            let xyz: V3 = lower3(g, env, &f.xyz)?;
            let place = match &f.kind {
                FrameKind::Fixed => {
                    let rp = lower3(g, env, &f.rpy)?;
                    let rr = rpy(g, rp);
                    let moved = mul_mv(g, &parent.r, xyz);
                    Place {
                        link: parent.link,
                        p: add3(g, parent.p, moved),
                        r: compose(g, &parent.r, &rr),
                    }
                }
                FrameKind::Revolute { axis } => {
                    let rp = lower3(g, env, &f.rpy)?;
                    let rr = rpy(g, rp);
                    let a = z_onto(*axis);
                    let a_ids = constant_rotation(g, &a);
                    let pre = compose(g, &parent.r, &rr);
                    let r_c = compose(g, &pre, &a_ids);
                    let moved = mul_mv(g, &parent.r, xyz);
                    let p_c = add3(g, parent.p, moved);
                    let qi = index[f.name.as_str()];
                    let (c, s) = (g.cos(q[qi]), g.sin(q[qi]));
                    let rz = rot_z(g, c, s);
                    let mut steps = constant_steps(g, p_c, r_c);
                    // The recursions, which apply a link's transform to many vectors, may merge
                    // a constant rotation that is not a signed permutation with the joint's
                    // (one dense rotation instead of two; `derive` keeps the cheaper); a
                    // single application (the positions, gravity) keeps them apart.
                    let mut merged = steps.clone();
                    match merged.last_mut() {
                        Some(Step::Rot(r)) if !is_signed_permutation(g, r) => {
                            *r = mul_mm(g, r, &rz)
                        }
                        _ => merged.push(Step::Rot(rz)),
                    }
                    steps.push(Step::Rot(rz));
                    let (z, o) = (g.zero(), g.one());
                    tree.links.push(Link {
                        parent: parent.link,
                        steps,
                        merged,
                        coords: vec![qi],
                        s: vec![Motion {
                            w: [z, z, o],
                            v: [z, z, z],
                        }],
                        c_j: Motion::zero(g),
                        inertia: Inertia::zero(g),
                    });
                    // The URDF frame in the link's (axis-along-z) frame: turned by Aᵀ.
                    let at = [a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8]];
                    Place {
                        link: Some(tree.links.len() - 1),
                        p: crate::spatial::zero3(g),
                        r: constant_rotation(g, &at),
                    }
                }
                FrameKind::Beam(b) => tree.beam(g, env, &index, &q, &parent, b)?,
            };
            tree.places.insert(f.name.clone(), place);
        }
        tree.attach_bodies(g, spec, env)?;
        Ok(tree)
    }

    /// A beam: a link of its own deflections (or, owning none, a fixed frame).
    fn beam(
        &mut self,
        g: &mut Graph,
        env: &Env,
        index: &BTreeMap<&str, usize>,
        q: &[Id],
        parent: &Place,
        b: &flebot_model_spec::Beam,
    ) -> Result<Place, DeriveError> {
        let len = env.lower(g, &b.length).map_err(unres)?;
        let coord = |g: &mut Graph, c: &Option<String>| match c {
            Some(n) => q[index[n.as_str()]],
            None => g.zero(),
        };
        let t = [len, coord(g, &b.y), coord(g, &b.z)];
        let phi = lower3(g, env, &b.rotation)?;
        let r = beam_rotation(g, phi);
        let owned: Vec<usize> = [&b.y, &b.z, &b.twist]
            .into_iter()
            .flatten()
            .map(|n| index[n.as_str()])
            .collect();
        if owned.is_empty() {
            let moved = mul_mv(g, &parent.r, t);
            return Ok(Place {
                link: parent.link,
                p: add3(g, parent.p, moved),
                r: compose(g, &parent.r, &r),
            });
        }
        let mut steps = constant_steps(g, parent.p, parent.r);
        steps.push(Step::Trans(t));
        steps.push(Step::Rot(r));
        // S(e): column k = (vee(Rᵀ ∂R/∂e_k), Rᵀ ∂t/∂e_k).
        let mut s = Vec::with_capacity(owned.len());
        let mut diffs: Vec<Differentiator> = owned
            .iter()
            .map(|&k| Differentiator::new(var_index(g, q[k])))
            .collect();
        for d in diffs.iter_mut() {
            let dr: Vec<Id> = r.iter().map(|&x| d.diff(g, x)).collect();
            let dr: M3 = dr.try_into().unwrap_or([g.zero(); 9]);
            let dt: Vec<Id> = t.iter().map(|&x| d.diff(g, x)).collect();
            let w = vee_rt_dr(g, &r, &dr);
            let v = mul_mtv(g, &r, [dt[0], dt[1], dt[2]]);
            s.push(Motion { w, v });
        }
        // v_J = S ė and c_J = Σ_k ė_k ∂v_J/∂e_k (S's coordinates change in the tip's frame).
        let mut v_j = Motion::zero(g);
        for (col, &k) in s.iter().zip(&owned) {
            let t = col.scale(g, self.q_dot[k]);
            v_j = v_j.add(g, t);
        }
        let v_j_entries = v_j.entries();
        let mut c = [g.zero(); 6];
        for (d, &k) in diffs.iter_mut().zip(&owned) {
            for (ci, &x) in c.iter_mut().zip(&v_j_entries) {
                let dx = d.diff(g, x);
                let t = g.mul(dx, self.q_dot[k]);
                *ci = g.add(*ci, t);
            }
        }
        self.links.push(Link {
            parent: parent.link,
            merged: steps.clone(),
            steps,
            coords: owned,
            s,
            c_j: Motion {
                w: [c[0], c[1], c[2]],
                v: [c[3], c[4], c[5]],
            },
            inertia: Inertia::zero(g),
        });
        Ok(Place {
            link: Some(self.links.len() - 1),
            p: crate::spatial::zero3(g),
            r: identity3(g),
        })
    }

    /// Each body's inertia into its link's coordinates (bodies fixed to the base are left
    /// out: they do not move).
    fn attach_bodies(&mut self, g: &mut Graph, spec: &Spec, env: &Env) -> Result<(), DeriveError> {
        for b in &spec.bodies {
            let Some(at) = self.body_place(g, env, b)? else {
                continue;
            };
            let (link, c) = at;
            let m = env.lower(g, &b.mass).map_err(unres)?;
            let place = &self.places[b.frame.as_deref().unwrap_or("base")];
            let i_c: Sym3 = match &b.inertia {
                None => [g.zero(); 6],
                Some(i) => {
                    let v = env.lower_vec(g, i).map_err(unres)?;
                    let s = [v[0], v[1], v[2], v[4], v[5], v[8]];
                    let r = place.r;
                    sym_congruence(g, &r, &s)
                }
            };
            let body = Inertia::body(g, m, c, i_c);
            let l = &mut self.links[link];
            l.inertia = l.inertia.add(g, body);
        }
        Ok(())
    }

    /// A body's link and centre of mass in its coordinates; `None` on the base.
    fn body_place(
        &self,
        g: &mut Graph,
        env: &Env,
        b: &flebot_model_spec::Body,
    ) -> Result<Option<(usize, V3)>, DeriveError> {
        let frame = b.frame.as_deref().unwrap_or("base");
        if frame == "base" {
            return Ok(None);
        }
        let place = self
            .places
            .get(frame)
            .ok_or_else(|| DeriveError(format!("body `{}`: no frame `{frame}`", b.name)))?;
        let Some(link) = place.link else {
            return Ok(None);
        };
        let off = match &b.offset {
            Some(o) => lower3(g, env, o)?,
            None => crate::spatial::zero3(g),
        };
        let moved = mul_mv(g, &place.r, off);
        Ok(Some((link, add3(g, place.p, moved))))
    }
}

/// The steps of a constant pose (origin `p`, axes `r`), leaving out a zero translation and an
/// identity rotation.
fn constant_steps(g: &Graph, p: V3, r: M3) -> Vec<Step> {
    let mut steps = Vec::with_capacity(3);
    if !p.iter().all(|&x| g.is_zero(x)) {
        steps.push(Step::Trans(p));
    }
    if !is_identity(g, &r) {
        steps.push(Step::Rot(r));
    }
    steps
}

fn lower3(g: &mut Graph, env: &Env, e: &[flebot_model_spec::Expr]) -> Result<V3, DeriveError> {
    let v = env.lower_vec(g, e).map_err(unres)?;
    v.try_into()
        .map_err(|_| DeriveError("internal error: a 3-vector of another length".into()))
}

fn var_index(g: &Graph, id: Id) -> u32 {
    match g.node(id) {
        Node::Var(v) => v,
        _ => unreachable!("coordinate nodes are variables"),
    }
}

/// One variant of M, h and g: its cost, the composite inertias, M, h, g.
type Variant = (usize, Vec<Inertia>, Mat, Vec<Id>, Vec<Id>);

/// Every quantity of the recursive path.
pub fn derive(
    g: &mut Graph,
    spec: &Spec,
    env: &Env,
    coords: &Coords,
) -> Result<Terms, DeriveError> {
    let tree = Tree::build(g, spec, env, coords)?;
    let n_q = spec.n_r() + spec.n_f();
    let rotors = env.lower_vec(g, &spec.rotors).map_err(unres)?;
    let gvec = lower3(g, env, &spec.gravity)?;
    // M, h and g with the links' constant rotations apart and merged into the joints': the
    // variant whose three together (the forward dynamics' work) cost less is kept.
    let mut best: Option<Variant> = None;
    for merged in [false, true] {
        let composite = tree.composite(g, merged);
        let mut mass = tree.mass_matrix(g, &composite, n_q, merged);
        for (i, im) in rotors.iter().enumerate() {
            let v = g.add(mass.at(i, i), *im);
            mass.set(i, i, v);
        }
        let h = tree.bias_forces(g, n_q, merged);
        let gravity = tree.gravity(g, &composite, gvec, n_q);
        let roots: Vec<Id> = mass
            .data
            .iter()
            .chain(&h)
            .chain(&gravity)
            .copied()
            .collect();
        let cost = g.op_count(&roots).total();
        if best.as_ref().is_none_or(|b| cost < b.0) {
            best = Some((cost, composite, mass, h, gravity));
        }
    }
    let Some((_, composite, mass, h, gravity)) = best else {
        unreachable!("two variants were tried")
    };
    let world = tree.world(g);
    let (body_pos, fixed_v) = tree.positions(g, spec, env, &world, gvec)?;
    let v_grav = tree.potential(g, &composite, &world, gvec, fixed_v);
    let tip_frame = spec.chain.as_ref().map(|c| c.tip.as_str()).unwrap_or("");
    let (tip, jacobian, tip_bias) = if tip_is_frame_origin(spec, tip_frame) {
        let (p, j) = tree.tip_jacobian(g, &world, tip_frame, n_q);
        let bias = tree.tip_bias(g, tip_frame);
        (Some(p.to_vec()), Some(j), Some(bias.to_vec()))
    } else {
        (None, None, None)
    };
    let tip_alone = tip.as_ref().map(|_| tree.tip_alone(g, tip_frame).to_vec());
    let pose = match (&tip, spec.pose_task()) {
        (Some(_), true) => Some(tree.tip_rotation(g, &world, tip_frame, n_q)),
        _ => None,
    };
    Ok(Terms {
        tip,
        tip_alone,
        jacobian,
        tip_bias,
        tip_frame: pose,
        mass,
        h,
        gravity,
        body_pos,
        v_grav,
        forward: ForwardInputs {
            tree,
            gravity: gvec,
            rotors,
        },
    })
}

/// Whether the spec's tip is `o_<tip>` as the loader writes it (no `[kinematics]` tip).
fn tip_is_frame_origin(spec: &Spec, tip: &str) -> bool {
    let name = format!("o_{tip}");
    spec.tip.len() == 3
        && spec
            .tip
            .iter()
            .enumerate()
            .all(|(k, e)| matches!(&e.kind, ExprKind::Index(n, i, _) if *n == name && *i == k))
}

/// The links' poses in the base frame: axes and origin.
struct World {
    r: Vec<M3>,
    o: Vec<V3>,
}

impl Tree {
    /// Link i's transform, with its constant rotation merged into the joint's or not.
    fn steps(&self, i: usize, merged: bool) -> &[Step] {
        match merged {
            true => &self.links[i].merged,
            false => &self.links[i].steps,
        }
    }

    /// The composite inertia of each link's subtree, in its coordinates.
    fn composite(&self, g: &mut Graph, merged: bool) -> Vec<Inertia> {
        let mut ic: Vec<Inertia> = self.links.iter().map(|l| l.inertia).collect();
        for i in (0..self.links.len()).rev() {
            if let Some(p) = self.links[i].parent {
                let up = ic[i].up(g, self.steps(i, merged));
                ic[p] = ic[p].add(g, up);
            }
        }
        ic
    }

    /// M by the composite-rigid-body algorithm: `M_ii = Sᵢᵀ Iᶜᵢ Sᵢ`, and `F = Iᶜᵢ Sᵢ`
    /// carried to each ancestor j for `M_ji = Sⱼᵀ F`.
    fn mass_matrix(&self, g: &mut Graph, ic: &[Inertia], n_q: usize, merged: bool) -> Mat {
        let mut m = Mat::zeros(g, n_q, n_q);
        for (i, link) in self.links.iter().enumerate() {
            let mut fs: Vec<Force> = link.s.iter().map(|s| ic[i].mul(g, s)).collect();
            for (a, f) in fs.iter().enumerate() {
                for (b, s) in link.s.iter().enumerate().take(a + 1) {
                    let x = f.power(g, s);
                    m.set(link.coords[a], link.coords[b], x);
                    m.set(link.coords[b], link.coords[a], x);
                }
            }
            let mut j = i;
            while let Some(p) = self.links[j].parent {
                let steps = self.steps(j, merged);
                fs = fs.into_iter().map(|f| f.up(g, steps)).collect();
                j = p;
                let lj = &self.links[j];
                for (f, &ci) in fs.iter().zip(&link.coords) {
                    for (s, &cj) in lj.s.iter().zip(&lj.coords) {
                        let x = f.power(g, s);
                        m.set(ci, cj, x);
                        m.set(cj, ci, x);
                    }
                }
            }
        }
        m
    }

    /// The joint velocity `S q̇` of a link.
    fn joint_velocity(&self, g: &mut Graph, link: &Link) -> Motion {
        let mut v = Motion::zero(g);
        for (s, &k) in link.s.iter().zip(&link.coords) {
            let t = s.scale(g, self.q_dot[k]);
            v = v.add(g, t);
        }
        v
    }

    /// Each link's velocity and its acceleration with q̈ = 0 and no gravity.
    fn velocities(&self, g: &mut Graph, merged: bool) -> (Vec<Motion>, Vec<Motion>) {
        let n = self.links.len();
        let (mut v, mut a) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for (i, link) in self.links.iter().enumerate() {
            let (vp, ap) = match link.parent {
                Some(p) => (v[p], a[p]),
                None => (Motion::zero(g), Motion::zero(g)),
            };
            let vj = self.joint_velocity(g, link);
            let vi = Motion::down(vp, g, self.steps(i, merged)).add(g, vj);
            let ai = Motion::down(ap, g, self.steps(i, merged)).add(g, link.c_j);
            let cross = vi.cross(g, vj);
            let ai = ai.add(g, cross);
            v.push(vi);
            a.push(ai);
        }
        (v, a)
    }

    /// h(q, q̇) by recursive Newton–Euler with q̈ = 0 and no gravity.
    fn bias_forces(&self, g: &mut Graph, n_q: usize, merged: bool) -> Vec<Id> {
        let (v, a) = self.velocities(g, merged);
        let mut f: Vec<Force> = Vec::with_capacity(self.links.len());
        for (i, link) in self.links.iter().enumerate() {
            let ia = link.inertia.mul(g, &a[i]);
            let iv = link.inertia.mul(g, &v[i]);
            let vx = v[i].cross_force(g, iv);
            f.push(ia.add(g, vx));
        }
        let mut h = vec![g.zero(); n_q];
        for i in (0..self.links.len()).rev() {
            let link = &self.links[i];
            for (s, &k) in link.s.iter().zip(&link.coords) {
                h[k] = f[i].power(g, s);
            }
            if let Some(p) = link.parent {
                let up = f[i].up(g, self.steps(i, merged));
                f[p] = f[p].add(g, up);
            }
        }
        h
    }

    /// g(q): the composite mass and first moment of each subtree under the base's
    /// acceleration −gravity, carried down into each link's coordinates.
    fn gravity(&self, g: &mut Graph, ic: &[Inertia], gvec: V3, n_q: usize) -> Vec<Id> {
        let up = crate::spatial::neg3(g, gvec);
        let mut acc: Vec<V3> = Vec::with_capacity(self.links.len());
        let mut out = vec![g.zero(); n_q];
        for (i, link) in self.links.iter().enumerate() {
            let mut a = link.parent.map_or(up, |p| acc[p]);
            for s in &link.steps {
                if let Step::Rot(r) = s {
                    a = mul_mtv(g, r, a);
                }
            }
            acc.push(a);
            // I a for a = (0, a): (h × a, m a).
            let f = Force {
                n: cross(g, ic[i].h, a),
                f: crate::spatial::scale3(g, ic[i].m, a),
            };
            for (s, &k) in link.s.iter().zip(&link.coords) {
                out[k] = f.power(g, s);
            }
        }
        out
    }

    /// The links' poses in the base frame.
    fn world(&self, g: &mut Graph) -> World {
        let mut w = World {
            r: Vec::with_capacity(self.links.len()),
            o: Vec::with_capacity(self.links.len()),
        };
        for link in &self.links {
            let (mut r, mut o) = match link.parent {
                Some(p) => (w.r[p], w.o[p]),
                None => (identity3(g), crate::spatial::zero3(g)),
            };
            for s in &link.steps {
                match s {
                    Step::Trans(p) => {
                        let moved = mul_mv(g, &r, *p);
                        o = add3(g, o, moved);
                    }
                    Step::Rot(x) => r = compose(g, &r, x),
                }
            }
            w.r.push(r);
            w.o.push(o);
        }
        w
    }

    /// A point at `c` in a place's link coordinates (or on the base), in the base frame.
    fn point(&self, g: &mut Graph, world: &World, link: Option<usize>, c: V3) -> V3 {
        match link {
            None => c,
            Some(l) => {
                let moved = mul_mv(g, &world.r[l], c);
                add3(g, world.o[l], moved)
            }
        }
    }

    /// V_g = −Σ m gravity · r from the composite masses and first moments of the links on
    /// the base: `Σ_r (−g)·(mᶜ_r o_r) + (R_rᵀ(−g))·hᶜ_r`, plus `fixed` (the bodies that do not
    /// move).
    fn potential(&self, g: &mut Graph, ic: &[Inertia], world: &World, gvec: V3, fixed: Id) -> Id {
        let up = crate::spatial::neg3(g, gvec);
        let mut v = fixed;
        for (i, link) in self.links.iter().enumerate() {
            if link.parent.is_some() {
                continue;
            }
            let a = mul_mtv(g, &world.r[i], up);
            let mo = crate::spatial::scale3(g, ic[i].m, world.o[i]);
            let x = dot(g, &up, &mo);
            let y = dot(g, &a, &ic[i].h);
            let xy = g.add(x, y);
            v = g.add(v, xy);
        }
        v
    }

    /// The bodies' centres of mass in the base frame, and −Σ m gravity · r over the bodies
    /// that do not move (on the base or on fixed frames off it).
    fn positions(
        &self,
        g: &mut Graph,
        spec: &Spec,
        env: &Env,
        world: &World,
        gvec: V3,
    ) -> Result<(Vec<Id>, Id), DeriveError> {
        let mut pos = Vec::with_capacity(3 * spec.bodies.len());
        let mut v = g.zero();
        for b in &spec.bodies {
            let frame = b.frame.as_deref().unwrap_or("base");
            let off = match &b.offset {
                Some(o) => lower3(g, env, o)?,
                None => crate::spatial::zero3(g),
            };
            let r = if frame == "base" {
                off
            } else {
                let place = self.places[frame].clone();
                let moved = mul_mv(g, &place.r, off);
                let c = add3(g, place.p, moved);
                self.point(g, world, place.link, c)
            };
            let moves = frame != "base" && self.places[frame].link.is_some();
            if !moves {
                let m = env.lower(g, &b.mass).map_err(unres)?;
                let d = dot(g, &gvec, &r);
                let w = g.mul(m, d);
                v = g.sub(v, w);
            }
            pos.extend(r);
        }
        Ok((pos, v))
    }

    /// The origin of frame `tip` in the base frame, carried from its link down to the base
    /// one step at a time (`x ← R x`, `x ← x + p`).
    fn tip_alone(&self, g: &mut Graph, tip: &str) -> V3 {
        let place = self.places[tip].clone();
        let mut x = place.p;
        for i in self.ancestors(place.link) {
            for s in self.links[i].steps.iter().rev() {
                x = match s {
                    Step::Rot(r) => mul_mv(g, r, x),
                    Step::Trans(p) => add3(g, x, *p),
                };
            }
        }
        x
    }

    /// The links from `link` up to the base.
    fn ancestors(&self, link: Option<usize>) -> Vec<usize> {
        let mut out = Vec::new();
        let mut j = link;
        while let Some(i) = j {
            out.push(i);
            j = self.links[i].parent;
        }
        out
    }

    /// The tip (the origin of frame `tip`) and its Jacobian [J_θ | J_e] in the base frame:
    /// column k of link i is `v + ω × (p − o_i)` with `(ω, v)` its motion subspace's column
    /// turned into the base frame.
    fn tip_jacobian(&self, g: &mut Graph, world: &World, tip: &str, n_q: usize) -> (V3, Mat) {
        let place = self.places[tip].clone();
        let p = self.point(g, world, place.link, place.p);
        let mut j = Mat::zeros(g, 3, n_q);
        for i in self.ancestors(place.link) {
            let rel = sub3(g, p, world.o[i]);
            let link = &self.links[i];
            for (s, &k) in link.s.iter().zip(&link.coords) {
                let w = mul_mv(g, &world.r[i], s.w);
                let v = mul_mv(g, &world.r[i], s.v);
                let wr = cross(g, w, rel);
                let col = add3(g, v, wr);
                for (r, &x) in col.iter().enumerate() {
                    j.set(r, k, x);
                }
            }
        }
        (p, j)
    }

    /// A pose task's rotation terms of frame `tip` (issue 26): its rotation `R_l · R_place`
    /// in the base frame, the angular rows of its Jacobian (column k of link i is its motion
    /// subspace's angular part turned into the base frame, `R_i ω_k`: the frame rides on the
    /// link, so its angular velocity is its link's) and its angular acceleration at q̈ = 0,
    /// `R_l ω̇_l` with ω̇_l the link's bias acceleration (spatial and classical angular
    /// accelerations are the same; `d(R_l ω_l)/dt = R_l ω̇_l` since `ω × ω = 0`).
    fn tip_rotation(
        &self,
        g: &mut Graph,
        world: &World,
        tip: &str,
        n_q: usize,
    ) -> (Vec<Id>, Mat, Vec<Id>) {
        let place = self.places[tip].clone();
        let mut j = Mat::zeros(g, 3, n_q);
        let Some(l) = place.link else {
            let zero = crate::spatial::zero3(g);
            return (place.r.to_vec(), j, zero.to_vec());
        };
        let r = compose(g, &world.r[l], &place.r);
        for i in self.ancestors(place.link) {
            let link = &self.links[i];
            for (s, &k) in link.s.iter().zip(&link.coords) {
                let w = mul_mv(g, &world.r[i], s.w);
                for (row, &x) in w.iter().enumerate() {
                    j.set(row, k, x);
                }
            }
        }
        let (_, a) = self.velocities(g, false);
        let alpha = mul_mv(g, &world.r[l], a[l].w);
        (r.to_vec(), j, alpha.to_vec())
    }

    /// The tip's acceleration with q̈ = 0, J̇ q̇, in the base frame: the classical
    /// acceleration of the tip point from its link's spatial velocity (ω, v_O) and bias
    /// acceleration (ω̇, a_O): `a_O + ω × v_O + ω̇ × c + ω × (ω × c)`.
    fn tip_bias(&self, g: &mut Graph, tip: &str) -> V3 {
        let place = self.places[tip].clone();
        let Some(l) = place.link else {
            return crate::spatial::zero3(g);
        };
        let (v, a) = self.velocities(g, false);
        let (v, a) = (v[l], a[l]);
        let c = place.p;
        let wv = cross(g, v.w, v.v);
        let dwc = cross(g, a.w, c);
        let wc = cross(g, v.w, c);
        let wwc = cross(g, v.w, wc);
        let mut acc = add3(g, a.v, wv);
        acc = add3(g, acc, dwc);
        acc = add3(g, acc, wwc);
        let world = self.world(g);
        mul_mv(g, &world.r[l], acc)
    }
}
