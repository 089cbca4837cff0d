//! `[chain]`: a kinematic tree of revolute joints, fixed transforms and flexible beams, lowered
//! to definitions: every frame `f` becomes `o_<f>` (its origin, 3 entries) and `R_<f>` (its
//! rotation matrix, 9 entries row-major), both in the base frame, each written in terms of its
//! parent's. The tip and the bodies read them; so may any definition.
//!
//! This file is long: the `[chain]` loader and its lowering to definitions; issue 25 (recursive
//! dynamics) adds its key here in another branch, so it is split after that merge.

use toml::de::{DeTable, DeValue};

use super::cx::{sp, valid_ident, Cx};
use super::cx::{Coordinates, RawDef};
use crate::diag::{ErrorKind, Span};
use crate::expr::{BinOp, Expr, ExprKind, Func};
use crate::{Beam, Chain, Frame, FrameKind, Value};

/// Expressions built by the loader, with the obvious folds (0 and 1, numbers), all at `span`.
#[derive(Clone, Copy)]
pub(super) struct Build {
    pub(super) span: Span,
}

impl Build {
    fn mk(&self, kind: ExprKind) -> Expr {
        Expr {
            kind,
            span: self.span,
        }
    }
    pub(super) fn num(&self, x: f64) -> Expr {
        self.mk(ExprKind::Num(x))
    }
    fn is(e: &Expr, x: f64) -> bool {
        matches!(e.kind, ExprKind::Num(v) if v == x)
    }
    fn as_num(e: &Expr) -> Option<f64> {
        match e.kind {
            ExprKind::Num(v) => Some(v),
            _ => None,
        }
    }
    pub(super) fn index(&self, name: &str, i: usize) -> Expr {
        self.mk(ExprKind::Index(name.to_string(), i, self.span))
    }
    pub(super) fn name(&self, name: &str) -> Expr {
        self.mk(ExprKind::Name(name.to_string()))
    }
    fn bin(&self, op: BinOp, a: Expr, b: Expr) -> Expr {
        if let (Some(x), Some(y)) = (Self::as_num(&a), Self::as_num(&b)) {
            let v = match op {
                BinOp::Add => x + y,
                BinOp::Sub => x - y,
                BinOp::Mul => x * y,
                BinOp::Div => x / y,
            };
            if v.is_finite() {
                return self.num(v);
            }
        }
        self.mk(ExprKind::Bin(op, Box::new(a), Box::new(b)))
    }
    pub(super) fn add(&self, a: Expr, b: Expr) -> Expr {
        if Self::is(&a, 0.0) {
            return b;
        }
        if Self::is(&b, 0.0) {
            return a;
        }
        self.bin(BinOp::Add, a, b)
    }
    pub(super) fn sub(&self, a: Expr, b: Expr) -> Expr {
        if Self::is(&b, 0.0) {
            return a;
        }
        if Self::is(&a, 0.0) {
            return self.neg(b);
        }
        self.bin(BinOp::Sub, a, b)
    }
    pub(super) fn mul(&self, a: Expr, b: Expr) -> Expr {
        if Self::is(&a, 0.0) || Self::is(&b, 0.0) {
            return self.num(0.0);
        }
        if Self::is(&a, 1.0) {
            return b;
        }
        if Self::is(&b, 1.0) {
            return a;
        }
        if Self::is(&a, -1.0) {
            return self.neg(b);
        }
        if Self::is(&b, -1.0) {
            return self.neg(a);
        }
        self.bin(BinOp::Mul, a, b)
    }
    pub(super) fn div(&self, a: Expr, b: Expr) -> Expr {
        if Self::is(&a, 0.0) {
            return self.num(0.0);
        }
        if Self::is(&b, 1.0) {
            return a;
        }
        self.bin(BinOp::Div, a, b)
    }
    pub(super) fn neg(&self, a: Expr) -> Expr {
        match a.kind {
            ExprKind::Num(v) => self.num(-v),
            ExprKind::Neg(inner) => *inner,
            _ => self.mk(ExprKind::Neg(Box::new(a))),
        }
    }
    fn call(&self, f: Func, a: Expr) -> Expr {
        if let Some(x) = Self::as_num(&a) {
            match f {
                Func::Sin => return self.num(x.sin()),
                Func::Cos => return self.num(x.cos()),
                _ => {}
            }
        }
        self.mk(ExprKind::Call(f, Box::new(a)))
    }
    pub(super) fn powi(&self, a: Expr, n: i32) -> Expr {
        self.mk(ExprKind::Powi(Box::new(a), n))
    }
    /// Σ a_k b_k.
    fn dot(&self, a: Vec<Expr>, b: Vec<Expr>) -> Expr {
        a.into_iter()
            .zip(b)
            .fold(self.num(0.0), |acc, (x, y)| self.add(acc, self.mul(x, y)))
    }
    /// The product of two 3×3 matrices (row-major).
    pub(super) fn matmul(&self, a: &[Expr], b: &[Expr]) -> Vec<Expr> {
        let mut out = Vec::with_capacity(9);
        for i in 0..3 {
            for j in 0..3 {
                let row: Vec<Expr> = (0..3).map(|k| a[3 * i + k].clone()).collect();
                let col: Vec<Expr> = (0..3).map(|k| b[3 * k + j].clone()).collect();
                out.push(self.dot(row, col));
            }
        }
        out
    }
    /// A 3×3 matrix (row-major) times a 3-vector.
    pub(super) fn matvec(&self, a: &[Expr], v: &[Expr]) -> Vec<Expr> {
        (0..3)
            .map(|i| self.dot((0..3).map(|k| a[3 * i + k].clone()).collect(), v.to_vec()))
            .collect()
    }
    pub(super) fn identity(&self) -> Vec<Expr> {
        (0..9)
            .map(|k| self.num(if k % 4 == 0 { 1.0 } else { 0.0 }))
            .collect()
    }
    /// R = Rz(yaw) Ry(pitch) Rx(roll) (URDF's fixed-axis roll-pitch-yaw).
    fn rpy(&self, rpy: &[Expr; 3]) -> Vec<Expr> {
        let c = |e: &Expr| self.call(Func::Cos, e.clone());
        let s = |e: &Expr| self.call(Func::Sin, e.clone());
        let (cr, sr, cp, sp_, cy, sy) = (
            c(&rpy[0]),
            s(&rpy[0]),
            c(&rpy[1]),
            s(&rpy[1]),
            c(&rpy[2]),
            s(&rpy[2]),
        );
        let m = |a: &Expr, b: &Expr| self.mul(a.clone(), b.clone());
        let m3 = |a: &Expr, b: &Expr, c: &Expr| self.mul(self.mul(a.clone(), b.clone()), c.clone());
        vec![
            m(&cy, &cp),
            self.sub(m3(&cy, &sp_, &sr), m(&sy, &cr)),
            self.add(m3(&cy, &sp_, &cr), m(&sy, &sr)),
            m(&sy, &cp),
            self.add(m3(&sy, &sp_, &sr), m(&cy, &cr)),
            self.sub(m3(&sy, &sp_, &cr), m(&cy, &sr)),
            self.neg(sp_.clone()),
            m(&cp, &sr),
            m(&cp, &cr),
        ]
    }
    /// The rotation by `q` about the unit axis `a` (Rodrigues):
    /// R_ij = a_i a_j + (δ_ij − a_i a_j) cos q + [a]×_ij sin q.
    fn axis_rotation(&self, a: [f64; 3], q: &str) -> Vec<Expr> {
        let cross = [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]];
        let (c, s) = (
            self.call(Func::Cos, self.name(q)),
            self.call(Func::Sin, self.name(q)),
        );
        let mut out = Vec::with_capacity(9);
        for i in 0..3 {
            for j in 0..3 {
                let aa = a[i] * a[j];
                let delta = if i == j { 1.0 } else { 0.0 };
                let t = self.add(self.num(aa), self.mul(self.num(delta - aa), c.clone()));
                out.push(self.add(t, self.mul(self.num(cross[i][j]), s.clone())));
            }
        }
        out
    }
    /// I + [φ]× (`beam_rotation = "small-angle"`, the default): not orthonormal (its columns
    /// have length √(1 + φ²)), and linear in φ.
    fn small_rotation(&self, phi: &[Expr; 3]) -> Vec<Expr> {
        let (x, y, z) = (phi[0].clone(), phi[1].clone(), phi[2].clone());
        vec![
            self.num(1.0),
            self.neg(z.clone()),
            y.clone(),
            z,
            self.num(1.0),
            self.neg(x.clone()),
            self.neg(y),
            x,
            self.num(1.0),
        ]
    }

    /// `beam_rotation = "cayley"`: the Cayley rotation of the bending `(0, φy, φz)` after
    /// the one of the twist `(φx, 0, 0)`, each `C(φ) = I + ([φ]× + ½[φ]×²) / (1 + |φ|²/4)`:
    /// orthonormal for every φ (a proper rigid transform, as the recursive dynamics need) and
    /// `I + [φ]×` to first order (the angle of `C(φ)` is `2 atan(|φ|/2) = |φ| − |φ|³/12 + …`).
    /// The twist stands apart so that no sum mixes it (rad) with a slope (a number).
    /// docs/DESIGN.md "Beams as proper rotations".
    fn proper_rotation(&self, phi: &[Expr; 3]) -> Vec<Expr> {
        let zero = self.num(0.0);
        let bend = self.cayley(&[zero.clone(), phi[1].clone(), phi[2].clone()]);
        let twist = self.cayley(&[phi[0].clone(), zero.clone(), zero]);
        self.matmul(&bend, &twist)
    }

    /// `C(φ) = I + ([φ]× + ½[φ]×²) / (1 + |φ|²/4)` (row-major).
    fn cayley(&self, phi: &[Expr; 3]) -> Vec<Expr> {
        if phi.iter().all(|e| Self::is(e, 0.0)) {
            return self.identity();
        }
        let sq = |e: &Expr| self.mul(e.clone(), e.clone());
        let [x, y, z] = phi;
        let norm2 = self.add(self.add(sq(x), sq(y)), sq(z));
        let k = self.div(
            self.num(1.0),
            self.add(self.num(1.0), self.mul(self.num(0.25), norm2)),
        );
        let half = |e: Expr| self.mul(self.num(0.5), e);
        let diag = |a: &Expr, b: &Expr| {
            self.sub(
                self.num(1.0),
                self.mul(k.clone(), half(self.add(sq(a), sq(b)))),
            )
        };
        // k (±φ_c + ½ φ_a φ_b) for the off-diagonal entry (a, b).
        let off = |a: &Expr, b: &Expr, c: &Expr, sign: f64| {
            let pr = half(self.mul(a.clone(), b.clone()));
            let lin = if sign > 0.0 {
                c.clone()
            } else {
                self.neg(c.clone())
            };
            self.mul(k.clone(), self.add(lin, pr))
        };
        vec![
            diag(y, z),
            off(x, y, z, -1.0),
            off(x, z, y, 1.0),
            off(x, y, z, 1.0),
            diag(x, z),
            off(y, z, x, -1.0),
            off(x, z, y, -1.0),
            off(y, z, x, 1.0),
            diag(x, y),
        ]
    }
}

/// The name of a frame's origin and rotation definitions.
pub(crate) fn origin_name(frame: &str) -> String {
    format!("o_{frame}")
}
pub(crate) fn rotation_name(frame: &str) -> String {
    format!("R_{frame}")
}

/// What `[chain]` gives: the chain, its frames as definitions, and the parse's own findings.
pub(super) struct ChainOut {
    pub(super) chain: Chain,
    pub(super) defs: Vec<RawDef>,
    /// Constant slots (origins, lengths, stiffnesses) to be checked after resolution.
    pub(super) constants: Vec<(Expr, String)>,
    /// The elastic energy of the beams that give a stiffness (None: no beam does).
    pub(super) elastic: Option<Expr>,
}

const CHAIN_KEYS: [&str; 9] = [
    "joints",
    "fixed",
    "beams",
    "tip",
    "deflection_order",
    "dynamics",
    "forward_dynamics",
    "beam_rotation",
    "task",
];
const JOINT_KEYS: [&str; 5] = ["name", "parent", "origin", "axis", "type"];
const FIXED_KEYS: [&str; 3] = ["name", "parent", "origin"];
const BEAM_KEYS: [&str; 8] = [
    "name",
    "parent",
    "length",
    "deflections",
    "rotation",
    "ei",
    "gj",
    "note",
];

/// `[chain]`, or `None` when the spec has none.
pub(super) fn chain(cx: &mut Cx, root: &DeTable<'_>, coords: &Coordinates) -> Option<ChainOut> {
    let (ks, t) = cx.section(root, "chain", false)?;
    cx.check_keys(t, "[chain]", &CHAIN_KEYS);
    let mut r = Reader {
        coords,
        frames: Vec::new(),
        owned: Vec::new(),
        constants: Vec::new(),
    };
    // Frames are read in the order joints, fixed, beams, then sorted by their parents.
    for (key, kind) in [("joints", 0), ("fixed", 1), ("beams", 2)] {
        let Some((_, a)) = cx.get(t, key) else {
            continue;
        };
        let Some(arr) = cx.array(a, &format!("chain.{key}")) else {
            continue;
        };
        if arr.len() + r.frames.len() > crate::limits::MAX_CHAIN_FRAMES {
            cx.error(
                ErrorKind::Limit,
                sp(a),
                format!(
                    "[chain] has more than {} frames (joints, fixed frames and beams)",
                    crate::limits::MAX_CHAIN_FRAMES
                ),
            );
            return None;
        }
        for (i, v) in arr.iter().enumerate() {
            let what = format!("chain.{key}[{i}]");
            let Some(ft) = cx.table(v, &what) else {
                continue;
            };
            let frame = match kind {
                0 => r.joint(cx, ft, sp(v), &what),
                1 => r.fixed(cx, ft, sp(v), &what),
                _ => r.beam(cx, ft, sp(v), &what),
            };
            if let Some(f) = frame {
                r.frames.push(f);
            }
        }
    }
    if r.frames.is_empty() {
        cx.error(
            ErrorKind::Shape,
            ks,
            "[chain] has no joints, fixed frames or beams",
        );
        return None;
    }
    let order = r.sorted(cx)?;
    let frames: Vec<Frame> = order.into_iter().map(|i| r.frames[i].clone()).collect();
    let tip = match cx.get(t, "tip") {
        Some((_, v)) => {
            let name = cx.string(v, "chain.tip")?;
            if !frames.iter().any(|f| f.name == name) {
                cx.error(
                    ErrorKind::UnknownSymbol,
                    sp(v),
                    format!("chain.tip `{name}` is not a frame of the chain"),
                );
                return None;
            }
            name
        }
        None => frames.last().map(|f| f.name.clone())?,
    };
    let first_order = match cx.get(t, "deflection_order") {
        None => false,
        Some((_, v)) => match v.get_ref() {
            DeValue::Integer(i) if i.as_str() == "1" => true,
            DeValue::String(s) if s.as_ref() == "exact" => false,
            _ => {
                cx.error_help(
                    ErrorKind::WrongType,
                    sp(v),
                    "chain.deflection_order must be 1 or \"exact\"",
                    "1: the kinematics to first order in the deflections (a lumped model's)",
                );
                false
            }
        },
    };
    let (dynamics, dynamics_span, cayley) = path_keys(cx, t);
    let pose = task_key(cx, t);
    let forward = forward_key(cx, t);
    let mut defs = Vec::new();
    for f in &frames {
        let (o, rot) = frame_definitions(f, cayley);
        for (name, value) in [(origin_name(&f.name), o), (rotation_name(&f.name), rot)] {
            if cx.declare(&name, f.span) {
                defs.push((name, f.span, value));
            }
        }
    }
    let elastic = beam_energy(&frames);
    Some(ChainOut {
        chain: Chain {
            frames,
            tip,
            first_order,
            dynamics,
            dynamics_span,
            forward,
            cayley,
            pose,
        },
        defs,
        constants: r.constants,
        elastic,
    })
}

/// `task = "position" | "pose"` of `[chain]` (issue 26): whether the tip is a point (its
/// origin) or a frame (its origin and its rotation); `Some(span)` for a pose task.
fn task_key(cx: &mut Cx, t: &DeTable<'_>) -> Option<Span> {
    let (_, v) = cx.get(t, "task")?;
    match v.get_ref().as_str() {
        Some("position") => None,
        Some("pose") => Some(sp(v)),
        _ => {
            cx.error_help(
                ErrorKind::WrongType,
                sp(v),
                "chain.task must be \"position\" or \"pose\"",
                "position (the default): the tip is the origin of chain.tip; pose: the tip is the frame chain.tip, its origin and its rotation (six task coordinates)",
            );
            None
        }
    }
}

/// `forward_dynamics = "articulated" | "ldlt"` of `[chain]`.
fn forward_key(cx: &mut Cx, t: &DeTable<'_>) -> Option<crate::ForwardMethod> {
    let (_, v) = cx.get(t, "forward_dynamics")?;
    match v.get_ref().as_str() {
        Some("articulated") => Some(crate::ForwardMethod::Articulated),
        Some("ldlt") => Some(crate::ForwardMethod::Ldlt),
        _ => {
            cx.error_help(
                ErrorKind::WrongType,
                sp(v),
                "chain.forward_dynamics must be \"articulated\" or \"ldlt\"",
                "ldlt: the LDLᵀ of the recursive mass matrix (the default); articulated: the articulated-body recursion (both on the recursive path only)",
            );
            None
        }
    }
}

/// `dynamics = "recursive" | "lagrange"` (and where it is written) and
/// `beam_rotation = "small-angle" | "cayley"` of `[chain]`.
fn path_keys(cx: &mut Cx, t: &DeTable<'_>) -> (Option<crate::DynamicsPath>, Option<Span>, bool) {
    let (dynamics, dynamics_span) = match cx.get(t, "dynamics") {
        None => (None, None),
        Some((_, v)) => {
            let path = match v.get_ref().as_str() {
                Some("recursive") => Some(crate::DynamicsPath::Recursive),
                Some("lagrange") => Some(crate::DynamicsPath::Lagrange),
                _ => {
                    cx.error_help(
                        ErrorKind::WrongType,
                        sp(v),
                        "chain.dynamics must be \"recursive\" or \"lagrange\"",
                        "recursive: spatial-algebra recursions (the default wherever they apply); lagrange: M from the bodies' Jacobians, h from M's derivatives",
                    );
                    None
                }
            };
            (path, Some(sp(v)))
        }
    };
    let cayley = match cx.get(t, "beam_rotation") {
        None => false,
        Some((_, v)) => match v.get_ref().as_str() {
            Some("small-angle") => false,
            Some("cayley") => true,
            _ => {
                cx.error_help(
                    ErrorKind::WrongType,
                    sp(v),
                    "chain.beam_rotation must be \"small-angle\" or \"cayley\"",
                    "small-angle (the default): a beam's tip turns by I + [phi]x; cayley: by the proper rotation whose first order that is (the recursive dynamics need it)",
                );
                false
            }
        },
    };
    (dynamics, dynamics_span, cayley)
}

/// `o_f = o_parent + R_parent · t`, `R_f = R_parent · R_local`, where (t, R_local) is the
/// fixed transform (and the joint's rotation), or for a beam `[L, y, z]` and `I + [φ]×`.
fn frame_definitions(f: &Frame, cayley: bool) -> (Value, Value) {
    let b = Build { span: f.span };
    let (r_parent, o_parent): (Vec<Expr>, Vec<Expr>) = match &f.parent {
        None => (b.identity(), vec![b.num(0.0), b.num(0.0), b.num(0.0)]),
        Some(p) => (
            (0..9).map(|k| b.index(&rotation_name(p), k)).collect(),
            (0..3).map(|k| b.index(&origin_name(p), k)).collect(),
        ),
    };
    let (t, local) = match &f.kind {
        FrameKind::Revolute { axis } => (
            f.xyz.to_vec(),
            b.matmul(&b.rpy(&f.rpy), &b.axis_rotation(*axis, &f.name)),
        ),
        FrameKind::Fixed => (f.xyz.to_vec(), b.rpy(&f.rpy)),
        FrameKind::Beam(beam) => {
            let coord = |c: &Option<String>| c.as_deref().map_or(b.num(0.0), |n| b.name(n));
            (
                vec![beam.length.clone(), coord(&beam.y), coord(&beam.z)],
                if cayley {
                    b.proper_rotation(&beam.rotation)
                } else {
                    b.small_rotation(&beam.rotation)
                },
            )
        }
    };
    let moved = b.matvec(&r_parent, &t);
    let o = o_parent
        .into_iter()
        .zip(moved)
        .map(|(a, m)| b.add(a, m))
        .collect();
    (Value::Vector(o), Value::Vector(b.matmul(&r_parent, &local)))
}

/// Σ over beams: ½ (3 EI_y / L³) y² + ½ (3 EI_z / L³) z² + ½ (GJ / L) twist² (a cantilever
/// with a tip load), for the beams that give a stiffness.
fn beam_energy(frames: &[Frame]) -> Option<Expr> {
    let mut total: Option<Expr> = None;
    for f in frames {
        let FrameKind::Beam(beam) = &f.kind else {
            continue;
        };
        let b = Build { span: f.span };
        let l = &beam.length;
        let terms = [
            (&beam.y, &beam.ei_y, 3.0, 3),
            (&beam.z, &beam.ei_z, 3.0, 3),
            (&beam.twist, &beam.gj, 1.0, 1),
        ];
        for (coord, stiff, c, pow) in terms {
            let (Some(q), Some(k)) = (coord, stiff) else {
                continue;
            };
            let kq = b.div(b.mul(b.num(0.5 * c), k.clone()), b.powi(l.clone(), pow));
            let term = b.mul(kq, b.powi(b.name(q), 2));
            total = Some(match total {
                None => term,
                Some(t) => b.add(t, term),
            });
        }
    }
    total
}

struct Reader<'a> {
    coords: &'a Coordinates,
    frames: Vec<Frame>,
    /// Coordinates a chain element owns, with where.
    owned: Vec<(String, Span)>,
    constants: Vec<(Expr, String)>,
}

impl Reader<'_> {
    /// The name and parent of a frame.
    fn head(
        &mut self,
        cx: &mut Cx,
        t: &DeTable<'_>,
        at: Span,
        what: &str,
    ) -> Option<(String, Option<String>)> {
        let (_, nv) = cx.req(t, "name", what, at)?;
        let name = cx.string(nv, &format!("{what} name"))?;
        if !valid_ident(&name) {
            cx.error(
                ErrorKind::InvalidName,
                sp(nv),
                format!("{what} name `{name}` is not an identifier"),
            );
            return None;
        }
        if let Some(prev) = self.frames.iter().find(|f| f.name == name) {
            let loc = cx.loc(prev.span);
            cx.error(
                ErrorKind::DuplicateName,
                sp(nv),
                format!("chain frame `{name}` is declared twice (first at {loc})"),
            );
            return None;
        }
        let (_, pv) = cx.req(t, "parent", what, at)?;
        let parent = cx.string(pv, &format!("{what} parent"))?;
        let parent = (parent != "base").then_some(parent);
        Some((name, parent))
    }

    /// `origin = { xyz = [...], rpy = [...] }` (each optional, zero by default).
    fn origin(
        &mut self,
        cx: &mut Cx,
        t: &DeTable<'_>,
        what: &str,
        at: Span,
    ) -> Option<([Expr; 3], [Expr; 3])> {
        let b = Build { span: at };
        let zero = || [b.num(0.0), b.num(0.0), b.num(0.0)];
        let Some((_, ov)) = cx.get(t, "origin") else {
            return Some((zero(), zero()));
        };
        let ot = cx.table(ov, &format!("{what} origin"))?;
        cx.check_keys(ot, &format!("{what} origin"), &["xyz", "rpy"]);
        let mut three = |key: &str| -> Option<[Expr; 3]> {
            let Some((_, v)) = cx.get(ot, key) else {
                return Some(zero());
            };
            let w = format!("{what} origin.{key}");
            let e = cx.expr_vec(v, &w, Some((3, "x, y, z")))?;
            for x in &e {
                self.constants.push((x.clone(), w.clone()));
            }
            e.try_into().ok()
        };
        let xyz = three("xyz");
        let rpy = three("rpy");
        Some((xyz?, rpy?))
    }

    /// A coordinate a chain element owns: declared in `[coordinates]` in `list`, owned once.
    fn own(&mut self, cx: &mut Cx, name: &str, at: Span, deflection: bool) -> bool {
        let list = if deflection {
            &self.coords.deflections
        } else {
            &self.coords.joints
        };
        if !list.iter().any(|c| c.name == name) {
            let kind = if deflection { "deflections" } else { "joints" };
            cx.error_help(
                ErrorKind::UnknownSymbol,
                at,
                format!("`{name}` is not in coordinates.{kind}"),
                if deflection {
                    "a beam's deflections are deflection coordinates"
                } else {
                    "a joint's name is its joint coordinate"
                },
            );
            return false;
        }
        if let Some((_, prev)) = self.owned.iter().find(|(n, _)| n == name) {
            let loc = cx.loc(*prev);
            cx.error(
                ErrorKind::DuplicateName,
                at,
                format!("coordinate `{name}` is owned by two chain elements (first at {loc})"),
            );
            return false;
        }
        self.owned.push((name.to_string(), at));
        true
    }

    fn joint(&mut self, cx: &mut Cx, t: &DeTable<'_>, at: Span, what: &str) -> Option<Frame> {
        cx.check_keys(t, what, &JOINT_KEYS);
        let (name, parent) = self.head(cx, t, at, what)?;
        let what = format!("chain joint `{name}`");
        if let Some((_, tv)) = cx.get(t, "type") {
            let ty = cx.string(tv, &format!("{what} type"))?;
            if ty != "revolute" {
                cx.error_help(
                    ErrorKind::WrongType,
                    sp(tv),
                    format!("{what} has type `{ty}`; chain joints are revolute"),
                    "a fixed transform is a [[chain.fixed]] entry; prismatic joints are not supported",
                );
                return None;
            }
        }
        let owned = self.own(cx, &name, at, false);
        let origin = self.origin(cx, t, &what, at);
        let (_, av) = cx.req(t, "axis", &what, at)?;
        let axis = cx.numbers(av, &format!("{what} axis"), 3, "x, y, z")?;
        let norm = axis.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(norm.is_finite() && norm > 1e-12) {
            cx.error(
                ErrorKind::Shape,
                sp(av),
                format!("{what} axis {axis:?} has no direction"),
            );
            return None;
        }
        let (xyz, rpy) = origin?;
        owned.then_some(Frame {
            name,
            span: at,
            parent,
            xyz,
            rpy,
            kind: FrameKind::Revolute {
                axis: [axis[0] / norm, axis[1] / norm, axis[2] / norm],
            },
        })
    }

    fn fixed(&mut self, cx: &mut Cx, t: &DeTable<'_>, at: Span, what: &str) -> Option<Frame> {
        cx.check_keys(t, what, &FIXED_KEYS);
        let (name, parent) = self.head(cx, t, at, what)?;
        let (xyz, rpy) = self.origin(cx, t, &format!("chain frame `{name}`"), at)?;
        Some(Frame {
            name,
            span: at,
            parent,
            xyz,
            rpy,
            kind: FrameKind::Fixed,
        })
    }

    fn beam(&mut self, cx: &mut Cx, t: &DeTable<'_>, at: Span, what: &str) -> Option<Frame> {
        cx.check_keys(t, what, &BEAM_KEYS);
        let (name, parent) = self.head(cx, t, at, what)?;
        let what = format!("chain beam `{name}`");
        let b = Build { span: at };
        let length = cx
            .req(t, "length", &what, at)
            .and_then(|(_, v)| cx.expr(v, &format!("{what} length")));
        let mut coords = [None, None, None];
        if let Some((_, dv)) = cx.get(t, "deflections") {
            if let Some(dt) = cx.table(dv, &format!("{what} deflections")) {
                cx.check_keys(dt, &format!("{what} deflections"), &["y", "z", "twist"]);
                for (k, key) in ["y", "z", "twist"].iter().enumerate() {
                    if let Some((_, v)) = cx.get(dt, key) {
                        if let Some(n) = cx.string(v, &format!("{what} deflections.{key}")) {
                            if self.own(cx, &n, sp(v), true) {
                                coords[k] = Some(n);
                            }
                        }
                    }
                }
            }
        }
        let [y, z, twist] = coords;
        let length = length?;
        self.constants
            .push((length.clone(), format!("{what} length")));
        let rotation = match cx.get(t, "rotation") {
            Some((_, v)) if !matches!(v.get_ref(), DeValue::String(_)) => {
                let e = cx.expr_vec(
                    v,
                    &format!("{what} rotation"),
                    Some((3, "phi_x, phi_y, phi_z")),
                )?;
                e.try_into().ok()?
            }
            Some((_, v)) if v.get_ref().as_str() != Some("free") => {
                cx.error_help(
                    ErrorKind::WrongType,
                    sp(v),
                    format!("{what} rotation must be \"free\" or three expressions"),
                    "\"free\": the tip slope a bare tip force gives (phi_z = 3y/2L, phi_y = -3z/2L)",
                );
                return None;
            }
            _ => {
                let slope = |c: &Option<String>, sign: f64| match c {
                    None => b.num(0.0),
                    Some(n) => b.div(b.mul(b.num(1.5 * sign), b.name(n)), length.clone()),
                };
                let twist_angle = twist.as_deref().map_or(b.num(0.0), |n| b.name(n));
                [twist_angle, slope(&z, -1.0), slope(&y, 1.0)]
            }
        };
        let (mut ei_y, mut ei_z) = (None, None);
        if let Some((_, v)) = cx.get(t, "ei") {
            if let Some(et) = cx.table(v, &format!("{what} ei")) {
                cx.check_keys(et, &format!("{what} ei"), &["y", "z"]);
                for (key, slot) in [("y", &mut ei_y), ("z", &mut ei_z)] {
                    if let Some((_, x)) = cx.get(et, key) {
                        *slot = cx.expr(x, &format!("{what} ei.{key}"));
                    }
                }
            }
        }
        let gj = cx
            .get(t, "gj")
            .and_then(|(_, v)| cx.expr(v, &format!("{what} gj")));
        for (e, key) in [(&ei_y, "ei.y"), (&ei_z, "ei.z"), (&gj, "gj")] {
            if let Some(e) = e {
                self.constants.push((e.clone(), format!("{what} {key}")));
            }
        }
        let zero = || [b.num(0.0), b.num(0.0), b.num(0.0)];
        Some(Frame {
            name,
            span: at,
            parent,
            xyz: zero(),
            rpy: zero(),
            kind: FrameKind::Beam(Box::new(Beam {
                length,
                y,
                z,
                twist,
                rotation,
                ei_y,
                ei_z,
                gj,
            })),
        })
    }

    /// The frames in an order where every parent comes before its children; an unknown
    /// parent or a loop is an error.
    fn sorted(&self, cx: &mut Cx) -> Option<Vec<usize>> {
        let n = self.frames.len();
        let mut ok = true;
        let mut parent_of = vec![None; n];
        for (i, f) in self.frames.iter().enumerate() {
            if let Some(p) = &f.parent {
                match self.frames.iter().position(|g| &g.name == p) {
                    Some(j) => parent_of[i] = Some(j),
                    None => {
                        cx.error_help(
                            ErrorKind::UnknownSymbol,
                            f.span,
                            format!("chain frame `{}` has parent `{p}`, which is not a frame of the chain", f.name),
                            "a parent is \"base\" or the name of a joint, fixed frame or beam",
                        );
                        ok = false;
                    }
                }
            }
        }
        if !ok {
            return None;
        }
        let mut order = Vec::with_capacity(n);
        let mut placed = vec![false; n];
        while order.len() < n {
            let before = order.len();
            for i in 0..n {
                if !placed[i] && parent_of[i].is_none_or(|p| placed[p]) {
                    placed[i] = true;
                    order.push(i);
                }
            }
            if order.len() == before {
                let i = (0..n).find(|&i| !placed[i]).unwrap_or(0);
                cx.error(
                    ErrorKind::CyclicDefinition,
                    self.frames[i].span,
                    format!("chain frame `{}` is its own ancestor", self.frames[i].name),
                );
                return None;
            }
        }
        Some(order)
    }
}

/// A body's `frame`, `position` (an offset in the frame) and `inertia`: the position in the
/// base frame, the frame's rotation, the tensor.
pub(super) struct Attached {
    pub(super) position: Vec<Expr>,
    pub(super) rotation: Vec<Expr>,
}

/// `o_f + R_f · offset` and `R_f` (identity and the offset itself on the base).
pub(super) fn attach(frame: &str, offset: &[Expr], span: Span) -> Attached {
    let b = Build { span };
    if frame == "base" {
        return Attached {
            position: offset.to_vec(),
            rotation: b.identity(),
        };
    }
    let r: Vec<Expr> = (0..9).map(|k| b.index(&rotation_name(frame), k)).collect();
    let moved = b.matvec(&r, offset);
    let position = (0..3)
        .map(|k| b.add(b.index(&origin_name(frame), k), moved[k].clone()))
        .collect();
    Attached {
        position,
        rotation: r,
    }
}
