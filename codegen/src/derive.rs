//! Derivation of every generated quantity from a spec's kinematics, bodies and energies.
//! Nothing here knows about FLEBOT II: it works for any spec that validates.
//!
//! This file is long: every quantity's derivation in dependency order; issue 25 (recursive
//! dynamics) changes its dynamics path in another branch, so it is split after that merge.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use flebot_contract::functions::{FunctionDesc, FunctionId, Sizes, FUNCTIONS};
use flebot_model_spec::{ForwardMethod, Spec};

use crate::diff::Differentiator;
use crate::error::unres;
use crate::ir::{Graph, Id, Node, OpCount};
use crate::linalg::{ldlt_solve, Guard, Mat};
use crate::lower::{base_env, Bound, Coords, Env, Label};

/// An input argument of a generated function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Input {
    Theta,
    E,
    ThetaDot,
    EDot,
    /// Generalised force on the joints, `f_theta` (forward dynamics).
    FTheta,
    /// Generalised force on the deflections, `f_e`.
    FE,
    /// Added to the diagonal of M11, `shift_theta` (an implicit integrator's `M + γhC`).
    ShiftTheta,
    /// Added to the diagonal of M22, `shift_e`.
    ShiftE,
    /// The rest of a controller tick's inputs, `x: &ControlInput` (the reference, the
    /// integrator state and the law's coefficients; see the runtime's `ControlInput`).
    Control,
    /// The rest of a pose tick's inputs, `y: &PoseInput` (the model terms, the blended
    /// reference, the state, the design and the settings; see the runtime's `PoseInput`).
    Pose,
}

impl Input {
    /// Every input, in the order of the generated functions' arguments.
    pub const ALL: [Input; 10] = [
        Input::Theta,
        Input::E,
        Input::ThetaDot,
        Input::EDot,
        Input::FTheta,
        Input::FE,
        Input::ShiftTheta,
        Input::ShiftE,
        Input::Control,
        Input::Pose,
    ];

    /// The input of this argument name (the table's [`InputDesc::name`](flebot_contract::functions::InputDesc)).
    pub fn from_name(name: &str) -> Option<Input> {
        Input::ALL.into_iter().find(|i| i.name() == name)
    }

    pub fn name(self) -> &'static str {
        match self {
            Input::Theta => "theta",
            Input::E => "e",
            Input::ThetaDot => "theta_dot",
            Input::EDot => "e_dot",
            Input::FTheta => "f_theta",
            Input::FE => "f_e",
            Input::ShiftTheta => "shift_theta",
            Input::ShiftE => "shift_e",
            Input::Control => "x",
            Input::Pose => "y",
        }
    }
}

/// An argument vector or matrix of a generated function as IR variables
/// ([`VarKind::Arg`](crate::ir::VarKind::Arg)): `input`'s field `field` (the argument itself
/// when `None`), read through nalgebra's indexing (`x.kp[(0, 1)]`, `f_e[2]` for a column).
pub(crate) fn arg_mat(
    g: &mut Graph,
    input: Input,
    field: Option<&str>,
    rows: usize,
    cols: usize,
) -> Mat {
    let arg = input.name();
    let path = match field {
        Some(f) => format!("{arg}.{f}"),
        None => arg.to_string(),
    };
    let mut data = Vec::with_capacity(rows * cols);
    for r in 0..rows {
        for c in 0..cols {
            let name = if cols == 1 {
                format!("{}_{r}", path.replace('.', "_"))
            } else {
                format!("{}_{r}_{c}", path.replace('.', "_"))
            };
            let kind = crate::ir::VarKind::Arg {
                arg: arg.to_string(),
                access: if cols == 1 {
                    format!("{path}[{r}]")
                } else {
                    format!("{path}[({r}, {c})]")
                },
            };
            data.push(g.var(&name, kind));
        }
    }
    Mat::new(rows, cols, data)
}

/// A scalar field of an argument (`x.ts`).
fn arg_scalar(g: &mut Graph, input: Input, field: &str) -> Id {
    let arg = input.name();
    let kind = crate::ir::VarKind::Arg {
        arg: arg.to_string(),
        access: format!("{arg}.{field}"),
    };
    g.var(&format!("{arg}_{field}"), kind)
}

/// One output matrix of a generated function.
#[derive(Clone, Debug)]
pub struct Output {
    pub name: String,
    pub mat: Mat,
}

/// A named derived quantity inside a generated function (J_θ⁻¹, σ̂, ē, a pivot, …): emission
/// writes its label as a section comment over the statements that first compute it.
#[derive(Clone, Debug)]
pub struct Section {
    pub label: String,
    pub roots: Vec<Id>,
}

/// A generated function: inputs, outputs, the pivots it must check.
#[derive(Clone, Debug)]
pub struct Function {
    pub name: String,
    pub doc: String,
    pub inputs: Vec<Input>,
    pub outputs: Vec<Output>,
    pub guards: Vec<Guard>,
    /// Whether the function factorises a matrix and so returns `Result` (even when every
    /// pivot folded to a positive constant for this spec).
    pub fallible: bool,
    /// Its entry in the table of generated functions (name, doc, inputs, outputs and
    /// fallibility above are copied from it).
    pub desc: &'static FunctionDesc,
    /// Named intermediate quantities, in the order they are derived (the outputs and the
    /// pivots are named by themselves).
    pub sections: Vec<Section>,
    /// The functions whose outputs this one reads by calling them instead of inlining their
    /// work (a forward dynamics of more than [`FORWARD_BY_CALLS_OPS`]: M, h, g and ∂U/∂q;
    /// see `derive` and `emit::methods::calls_of`). Empty for the others.
    pub composed_from: Vec<FunctionId>,
}

impl Function {
    pub fn roots(&self) -> Vec<Id> {
        let mut r: Vec<Id> = self
            .outputs
            .iter()
            .flat_map(|o| o.mat.data.iter().copied())
            .collect();
        r.extend(self.guards.iter().map(|g| g.node));
        r
    }
    pub fn output(&self, name: &str) -> Option<&Output> {
        self.outputs.iter().find(|o| o.name == name)
    }
}

/// Options of the derivation.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// Parameters kept symbolic (run-time inputs) instead of folded.
    pub symbolic: BTreeSet<String>,
}

/// Everything derived from a spec.
#[derive(Clone, Debug)]
pub struct Model {
    pub name: String,
    pub graph: Graph,
    pub coords: Coords,
    pub n_r: usize,
    pub n_f: usize,
    pub m: usize,
    pub functions: Vec<Function>,
    /// Scale factor k of eq (14) (a node: constant unless parameters stay symbolic).
    pub k: Id,
    /// What emission writes besides the functions, taken from the spec here so that
    /// emission reads the derived model alone: the parameters (values, units, sources;
    /// which of them are run-time ones is the graph's), the `[controller]` settings, the
    /// drivers' Ψ and Ω as nodes (`None` without `[actuators]`) and the spec's definitions'
    /// nodes with the names and comments they get in generated code.
    pub parameters: Vec<flebot_model_spec::Parameter>,
    pub controller: flebot_model_spec::Controller,
    pub drivers: Option<(Vec<Id>, Vec<Id>)>,
    pub labels: BTreeMap<Id, Label>,
    /// How M, h, g, the forward dynamics and the Jacobians were derived, and why.
    pub dynamics: crate::recursive::Choice,
}

pub use crate::error::DeriveError;

impl Model {
    pub fn function(&self, name: &str) -> Option<&Function> {
        self.functions.iter().find(|f| f.name == name)
    }
    pub fn op_count(&self, f: &Function) -> OpCount {
        self.graph.op_count(&f.roots())
    }
}

fn jacobian(g: &mut Graph, f: &[Id], vars: &[Id], diffs: &mut [Differentiator]) -> Mat {
    let mut data = Vec::with_capacity(f.len() * vars.len());
    for &fi in f {
        for d in diffs.iter_mut() {
            data.push(d.diff(g, fi));
        }
    }
    Mat::new(f.len(), vars.len(), data)
}

fn var_of(g: &Graph, id: Id) -> u32 {
    match g.node(id) {
        crate::ir::Node::Var(v) => v,
        _ => unreachable!("coordinate nodes are variables"),
    }
}

/// What every stage of the derivation shares: the graph, the coordinates, the spec's names
/// and one differentiator per generalised coordinate.
struct Ctx<'s> {
    spec: &'s Spec,
    g: Graph,
    coords: Coords,
    env: Env,
    q: Vec<Id>,
    diffs: Vec<Differentiator>,
    n_r: usize,
    n_f: usize,
    m: usize,
    /// e = 0, for the quantities at (θ, 0).
    e_zero: HashMap<u32, Id>,
    /// The dynamics path (recursive or Lagrangian).
    choice: crate::recursive::Choice,
}

/// The quantities the generated functions are assembled from, derived once in this order
/// (each stage reads the ones before it).
struct Quantities {
    tip: Vec<Id>,
    /// The tip as `tip_position` computes it alone (the recursive path's point transforms
    /// from the tip down to the base; `tip` otherwise).
    tip_alone: Vec<Id>,
    j_theta: Mat,
    j_e: Mat,
    mass: MassTerms,
    elastic: Elastic,
    h1: Mat,
    h2: Mat,
    at0: AtZero,
    /// M21⁺ and R = M21⁺M22 at (θ, 0), and the pivots of their factorisation.
    m21_pinv: Mat,
    r_mat: Mat,
    pinv_guards: Vec<Guard>,
    gains: Gains,
    /// G, H of eq (34)-(35) and their pivots, physical time and as printed.
    fast: (Mat, Mat, Vec<Guard>),
    fast_paper: (Mat, Mat, Vec<Guard>),
    e_bar: Mat,
    e_bar_guards: Vec<Guard>,
    h2_slow: Mat,
    jdot_theta_dot: Mat,
    /// A pose task's tip frame, its pose Jacobians and its twist acceleration (issue 26).
    pose: Option<crate::pose::Pose>,
    /// The recursive path's chain, for the forward dynamics by the articulated-body
    /// recursion (`None` on the Lagrangian path).
    forward: Option<crate::recursive::ForwardInputs>,
}

impl Quantities {
    fn derive(cx: &mut Ctx<'_>) -> Result<Quantities, DeriveError> {
        // The recursive path (recursive.rs) gives the tip, its Jacobians, M, h, g and the
        // bodies' positions from the links' spatial frames; the rest is derived from them
        // as on the Lagrangian path.
        let rec = match cx.choice.is_recursive() {
            true => Some(crate::recursive::derive(
                &mut cx.g, cx.spec, &cx.env, &cx.coords,
            )?),
            false => None,
        };
        let tip = match rec.as_ref().and_then(|r| r.tip.clone()) {
            Some(t) => t,
            None => {
                let tip = cx.env.lower_vec(&mut cx.g, &cx.spec.tip).map_err(unres)?;
                first_order(cx, tip)
            }
        };
        cx.env
            .names
            .insert("tip".into(), Bound::Vector(tip.clone()));
        let (j_theta, j_e) = match rec.as_ref().and_then(|r| r.jacobian.as_ref()) {
            Some(j) => (
                j.block(0, cx.m, 0, cx.n_r),
                j.block(0, cx.m, cx.n_r, cx.n_r + cx.n_f),
            ),
            None => kinematics(cx, &tip),
        };
        let mass = match &rec {
            Some(r) => MassTerms::recursive(cx, r),
            None => mass_terms(cx)?,
        };
        let elastic = elastic_terms(cx, mass.v_grav, rec.as_ref().map(|r| &r.gravity[..]))?;
        let (h1, h2) = match &rec {
            Some(r) => (
                Mat::col(r.h[..cx.n_r].to_vec()),
                Mat::col(r.h[cx.n_r..].to_vec()),
            ),
            None => coriolis_terms(cx, &mass),
        };
        let at0 = AtZero::derive(cx, &mass, &elastic);
        let (m21_pinv, r_mat, pinv_guards) = pseudo_inverse(cx, &at0)?;
        let gains = Gains::derive(cx, &at0);
        let (fast, fast_paper) = fast_subsystems(cx, &at0)?;
        let (e_bar, e_bar_guards) = e_bar_gravity(cx, &at0)?;
        let tip_bias = rec.as_ref().and_then(|r| r.tip_bias.as_deref());
        let (h2_slow, jdot_theta_dot) = slow_terms(cx, &h2, &j_theta, tip_bias);
        let tip_alone = rec
            .as_ref()
            .and_then(|r| r.tip_alone.clone())
            .unwrap_or_else(|| tip.clone());
        let pose = match cx.spec.pose_task() {
            true => Some(pose_quantities(
                cx,
                &tip,
                (&j_theta, &j_e),
                &jdot_theta_dot,
                rec.as_ref().and_then(|r| r.tip_frame.as_ref()),
            )?),
            false => None,
        };
        Ok(Quantities {
            tip,
            tip_alone,
            j_theta,
            j_e,
            mass,
            elastic,
            h1,
            h2,
            at0,
            m21_pinv,
            r_mat,
            pinv_guards,
            gains,
            fast,
            fast_paper,
            e_bar,
            e_bar_guards,
            h2_slow,
            jdot_theta_dot,
            pose,
            forward: rec.map(|r| r.forward),
        })
    }

    /// The outputs (in the table's order) and, for a function that factorises, the pivots of
    /// the table's function `id`; `None` for a function assembled from other functions'
    /// simplified outputs (see [`derive_composed`]). Exhaustive: a new entry of the table
    /// does not compile until it is derived here.
    fn outputs(&self, id: FunctionId, n_bodies: usize) -> Option<Outputs> {
        let ms = &self.mass;
        let el = &self.elastic;
        let z = &self.at0;
        let gn = &self.gains;
        let col = |v: &[Id]| Mat::col(v.to_vec());
        let plain = |mats: Vec<&Mat>| Some((mats.into_iter().cloned().collect(), Vec::new()));
        use FunctionId as F;
        match id {
            F::TipPosition => plain(vec![&col(&self.tip_alone)]),
            F::Jacobians => plain(vec![&self.j_theta, &self.j_e]),
            F::MassMatrix => plain(vec![&ms.m11, &ms.m12, &ms.m21, &ms.m22]),
            F::Stiffness => plain(vec![&el.k22, &el.k22_tilde]),
            F::Gravity => plain(vec![&el.g1, &el.g2]),
            F::Coriolis => plain(vec![&self.h1, &self.h2]),
            F::ElasticForce => plain(vec![&el.u1, &el.u2]),
            F::Potential => plain(vec![&col(&[el.u]), &col(&[ms.v_grav])]),
            F::BodyPositions => {
                let r = Mat::new(n_bodies, self.tip.len(), ms.body_pos.clone()).transpose();
                plain(vec![&r])
            }
            F::M21Pinv => Some((vec![self.m21_pinv.clone()], self.pinv_guards.clone())),
            F::RMatrix => Some((vec![self.r_mat.clone()], self.pinv_guards.clone())),
            F::Gains => plain(vec![&gn.k1, &gn.k2]),
            F::GainsPaper => plain(vec![&gn.k1_paper, &gn.k2]),
            F::FastSubsystem => Some(fast_outputs(&self.fast)),
            F::FastSubsystemPaper => Some(fast_outputs(&self.fast_paper)),
            F::EBarGravity => Some((vec![self.e_bar.clone()], self.e_bar_guards.clone())),
            F::ControlTerms => Some((
                vec![
                    col(&self.tip),
                    self.j_theta.clone(),
                    self.m21_pinv.clone(),
                    gn.k1.clone(),
                    gn.k1_paper.clone(),
                    gn.k2.clone(),
                    z.m21.clone(),
                    z.m22.clone(),
                    z.k22.clone(),
                    z.g2.clone(),
                    self.h2_slow.clone(),
                    self.jdot_theta_dot.clone(),
                ],
                self.pinv_guards.clone(),
            )),
            F::ForwardDynamics | F::ControlTick | F::ControlTickSpec | F::PoseTick => None,
            F::TipFrame => self.pose.as_ref().and_then(|p| plain(vec![&p.p, &p.r])),
            F::PoseJacobians => self
                .pose
                .as_ref()
                .and_then(|p| plain(vec![&p.j_theta, &p.j_e])),
            F::PoseTerms => self.pose.as_ref().and_then(|p| {
                plain(vec![
                    &p.p,
                    &p.r,
                    &p.j_theta,
                    &p.j_e,
                    &z.m21,
                    &z.m22,
                    &z.k22,
                    &z.g2,
                    &self.h2_slow,
                    &p.bias,
                ])
            }),
        }
    }

    /// Whether a function the table has is one this spec does not have (rather than one
    /// assembled from others: [`derive_composed`]).
    fn absent(&self, id: FunctionId) -> bool {
        use FunctionId as F;
        matches!(
            id,
            F::TipFrame | F::PoseJacobians | F::PoseTerms | F::PoseTick
        ) && self.pose.is_none()
    }
}

/// A pose task's quantities (issue 26; `crate::pose`): the tip frame from the recursive
/// path's spatial frames when it gave them (`rec`), else from the loader's definition of the
/// tip frame's rotation, differentiated; the linear rows are the tip's (`j`, `jdot_theta_dot`).
fn pose_quantities(
    cx: &mut Ctx<'_>,
    tip: &[Id],
    j: (&Mat, &Mat),
    jdot_theta_dot: &Mat,
    rec: Option<&(Vec<Id>, Mat, Vec<Id>)>,
) -> Result<crate::pose::Pose, DeriveError> {
    let j_v = Mat::hstack(j.0, j.1);
    if let Some((r, j_w, alpha)) = rec {
        let g = &mut cx.g;
        let zero = g.zero();
        let mut zero_e_ed = cx.e_zero.clone();
        for &id in &cx.coords.e_dot {
            zero_e_ed.insert(var_of(g, id), zero);
        }
        let alpha = g.substitute(alpha, &zero_e_ed);
        return Ok(crate::pose::assemble(
            tip,
            r,
            &j_v,
            j_w,
            cx.n_r,
            &jdot_theta_dot.data,
            &alpha,
        ));
    }
    let frame = cx
        .spec
        .chain
        .as_ref()
        .map(|c| c.tip.clone())
        .unwrap_or_default();
    let name = format!("R_{frame}");
    let r: Vec<Id> = match cx.env.names.get(&name) {
        Some(Bound::Vector(v)) if v.len() == 9 => v.clone(),
        Some(Bound::Matrix(m)) if m.len() == 3 && m.iter().all(|row| row.len() == 3) => {
            m.iter().flatten().copied().collect()
        }
        _ => {
            return Err(DeriveError(format!(
                "the pose task's tip frame `{frame}` has no rotation `{name}`"
            )))
        }
    };
    let r = first_order(cx, r);
    let j_w = crate::pose::spatial_angular_jacobian(&mut cx.g, &r, &mut cx.diffs);
    let j_w_theta = j_w.block(0, 3, 0, cx.n_r);
    let alpha = crate::pose::angular_bias(
        &mut cx.g,
        &j_w_theta,
        &cx.coords.theta_dot,
        &mut cx.diffs[..cx.n_r],
        &cx.e_zero,
    );
    Ok(crate::pose::assemble(
        tip,
        &r,
        &j_v,
        &j_w,
        cx.n_r,
        &jdot_theta_dot.data,
        &alpha,
    ))
}

fn fast_outputs(f: &(Mat, Mat, Vec<Guard>)) -> Outputs {
    (vec![f.0.clone(), f.1.clone()], f.2.clone())
}

/// Kinematics: J_θ and J_e of the tip p (eq 1-4).
fn kinematics(cx: &mut Ctx<'_>, tip: &[Id]) -> (Mat, Mat) {
    let (n_r, n_q, m) = (cx.n_r, cx.n_r + cx.n_f, cx.m);
    let j = jacobian(&mut cx.g, tip, &cx.q, &mut cx.diffs);
    (j.block(0, m, 0, n_r), j.block(0, m, n_r, n_q))
}

/// The mass matrix as built and rewritten, its blocks, the bodies' positions and the
/// gravitational potential.
struct MassTerms {
    built: Mat,
    rewritten: Mat,
    m11: Mat,
    m12: Mat,
    m21: Mat,
    m22: Mat,
    body_pos: Vec<Id>,
    v_grav: Id,
}

impl MassTerms {
    /// The recursive path's M (composite-rigid-body; not rewritten: it is already lean), the
    /// bodies' positions and V_g.
    fn recursive(cx: &Ctx<'_>, r: &crate::recursive::Terms) -> MassTerms {
        let (n_r, n_q) = (cx.n_r, cx.n_r + cx.n_f);
        let m = &r.mass;
        MassTerms {
            m11: m.block(0, n_r, 0, n_r),
            m12: m.block(0, n_r, n_r, n_q),
            m21: m.block(n_r, n_q, 0, n_r),
            m22: m.block(n_r, n_q, n_r, n_q),
            built: m.clone(),
            rewritten: m.clone(),
            body_pos: r.body_pos.clone(),
            v_grav: r.v_grav,
        }
    }
}

/// The kinematics to first order in e about e = 0 (`deflection_order = 1` of `[chain]`):
/// `f(θ, 0) + Σ_i ∂f/∂e_i(θ, 0) e_i`; `f` itself otherwise.
fn first_order(cx: &mut Ctx<'_>, f: Vec<Id>) -> Vec<Id> {
    if !cx.spec.first_order_kinematics || cx.n_f == 0 {
        return f;
    }
    let g = &mut cx.g;
    let zero = g.zero();
    let e_zero: HashMap<u32, Id> = cx
        .coords
        .e
        .iter()
        .map(|&id| (var_of(g, id), zero))
        .collect();
    let mut out = g.substitute(&f, &e_zero);
    for (i, &e) in cx.coords.e.iter().enumerate() {
        let d: Vec<Id> = f.iter().map(|&x| cx.diffs[cx.n_r + i].diff(g, x)).collect();
        let d0 = g.substitute(&d, &e_zero);
        for (o, di) in out.iter_mut().zip(d0) {
            let t = g.mul(di, e);
            *o = g.add(*o, t);
        }
    }
    out
}

/// The body-frame angular-velocity Jacobian of a rotation R(q) (9 ids, row-major): column k is
/// vee(Rᵀ ∂R/∂q_k), since [ω_b]× = Rᵀ Ṙ.
fn angular_jacobian(g: &mut Graph, r: &[Id], diffs: &mut [Differentiator]) -> Mat {
    let rm = Mat::new(3, 3, r.to_vec());
    let rt = rm.transpose();
    let n_q = diffs.len();
    let mut j = Mat::zeros(g, 3, n_q);
    for (k, d) in diffs.iter_mut().enumerate() {
        let dr: Vec<Id> = r.iter().map(|&x| d.diff(g, x)).collect();
        let w = rt.mul(g, &Mat::new(3, 3, dr));
        j.set(0, k, w.at(2, 1));
        j.set(1, k, w.at(0, 2));
        j.set(2, k, w.at(1, 0));
    }
    j
}

/// Mass matrix M = Σ (m J_bᵀ J_b + J_ωᵀ I J_ω) + diag(I_m, 0) and V_g = −Σ m g·r, with J_ω the
/// body-frame angular-velocity Jacobian of a body with an inertia tensor I (in its frame).
fn mass_terms(cx: &mut Ctx<'_>) -> Result<MassTerms, DeriveError> {
    let (n_r, n_q) = (cx.n_r, cx.n_r + cx.n_f);
    let mut mass = Mat::zeros(&mut cx.g, n_q, n_q);
    let mut body_pos = Vec::new();
    let mut v_grav = cx.g.zero();
    let gvec = cx
        .env
        .lower_vec(&mut cx.g, &cx.spec.gravity)
        .map_err(unres)?;
    for b in &cx.spec.bodies {
        let mb = cx.env.lower(&mut cx.g, &b.mass).map_err(unres)?;
        let r = cx.env.lower_vec(&mut cx.g, &b.position).map_err(unres)?;
        let r = first_order(cx, r);
        let g = &mut cx.g;
        let jb = jacobian(g, &r, &cx.q, &mut cx.diffs);
        let jtj = jb.transpose().mul(g, &jb);
        let contrib = jtj.scale(g, mb);
        mass = mass.add(g, &contrib);
        if let (Some(inertia), Some(rot)) = (&b.inertia, &b.rotation) {
            let i_b = cx.env.lower_vec(&mut cx.g, inertia).map_err(unres)?;
            let rot = cx.env.lower_vec(&mut cx.g, rot).map_err(unres)?;
            let rot = first_order(cx, rot);
            let g = &mut cx.g;
            let jw = angular_jacobian(g, &rot, &mut cx.diffs);
            let iw = Mat::new(3, 3, i_b).mul(g, &jw);
            let contrib = jw.transpose().mul(g, &iw);
            mass = mass.add(g, &contrib);
        }
        let g = &mut cx.g;
        // V_g = -m g . r
        let mut dot = g.zero();
        for (gi, ri) in gvec.iter().zip(&r) {
            let p = g.mul(*gi, *ri);
            dot = g.add(dot, p);
        }
        let w = g.mul(mb, dot);
        v_grav = g.sub(v_grav, w);
        body_pos.extend(r);
    }
    let g = &mut cx.g;
    let rotors = cx.env.lower_vec(g, &cx.spec.rotors).map_err(unres)?;
    for (i, im) in rotors.iter().enumerate() {
        let v = g.add(mass.at(i, i), *im);
        mass.set(i, i, v);
    }
    // Expanded with sin² + cos² = 1 and rebuilt nested where that is cheaper (trig.rs): the
    // rotational symmetry of the arm shows, and h below is derived from the leaner form.
    let rewritten = Mat::new(n_q, n_q, crate::trig::simplify(g, &mass.data));
    Ok(MassTerms {
        m11: rewritten.block(0, n_r, 0, n_r),
        m12: rewritten.block(0, n_r, n_r, n_q),
        m21: rewritten.block(n_r, n_q, 0, n_r),
        m22: rewritten.block(n_r, n_q, n_r, n_q),
        built: mass,
        rewritten,
        body_pos,
        v_grav,
    })
}

/// The potentials' generalised forces, the stiffness and the scale factor k.
struct Elastic {
    u: Id,
    g1: Mat,
    g2: Mat,
    u1: Mat,
    u2: Mat,
    k22: Mat,
    k22_tilde: Mat,
    k: Id,
}

/// ∂V_g/∂q (`grav` when the recursive path gave it), ∂U/∂q, K22 = ∂²U/∂e², k and
/// K̃22 = K22/k.
fn elastic_terms(
    cx: &mut Ctx<'_>,
    v_grav: Id,
    grav: Option<&[Id]>,
) -> Result<Elastic, DeriveError> {
    let (n_r, n_f) = (cx.n_r, cx.n_f);
    let g = &mut cx.g;
    let u = cx.env.lower(g, &cx.spec.elastic).map_err(unres)?;
    let du: Vec<Id> = cx.diffs.iter_mut().map(|d| d.diff(g, u)).collect();
    let dv: Vec<Id> = match grav {
        Some(gr) => gr.to_vec(),
        None => cx.diffs.iter_mut().map(|d| d.diff(g, v_grav)).collect(),
    };
    let mut k22 = Mat::zeros(g, n_f, n_f);
    for i in 0..n_f {
        for jj in 0..n_f {
            let v = cx.diffs[n_r + jj].diff(g, du[n_r + i]);
            k22.set(i, jj, v);
        }
    }
    let k = cx.env.lower(g, &cx.spec.controller.scale).map_err(unres)?;
    if let Some(kv) = g.as_const(k) {
        if kv <= 0.0 {
            return Err(DeriveError(format!(
                "controller.scale evaluates to {kv}: the scale factor k must be > 0"
            )));
        }
    }
    let k22_tilde = k22.map(|&x| g.div(x, k));
    Ok(Elastic {
        u,
        g1: Mat::col(dv[..n_r].to_vec()),
        g2: Mat::col(dv[n_r..].to_vec()),
        u1: Mat::col(du[..n_r].to_vec()),
        u2: Mat::col(du[n_r..].to_vec()),
        k22,
        k22_tilde,
        k,
    })
}

/// h = Ṁ q̇ − ∂T/∂q with T = ½ q̇ᵀ M q̇.
fn coriolis(g: &mut Graph, mass: &Mat, qd: &[Id], diffs: &mut [Differentiator]) -> Vec<Id> {
    let n_q = qd.len();
    let mqd = mass.mul(g, &Mat::col(qd.to_vec()));
    let mut t2 = g.zero();
    for (a, b) in qd.iter().zip(&mqd.data) {
        let p = g.mul(*a, *b);
        t2 = g.add(t2, p);
    }
    let half = g.constant(0.5);
    let kin = g.mul(half, t2);
    let mut h = Vec::with_capacity(n_q);
    for i in 0..n_q {
        let mut acc = g.zero();
        for kk in 0..n_q {
            let d = diffs[kk].diff(g, mqd.data[i]);
            let p = g.mul(d, qd[kk]);
            acc = g.add(acc, p);
        }
        let dt = diffs[i].diff(g, kin);
        h.push(g.sub(acc, dt));
    }
    h
}

/// Coriolis and centrifugal terms h1, h2, derived from the rewritten M and from M as built,
/// whichever is cheaper (the rewritten M is smaller, but its derivatives need not be).
fn coriolis_terms(cx: &mut Ctx<'_>, mass: &MassTerms) -> (Mat, Mat) {
    let qd = cx.coords.q_dot();
    let h_built = coriolis(&mut cx.g, &mass.built, &qd, &mut cx.diffs);
    let h_rewritten = coriolis(&mut cx.g, &mass.rewritten, &qd, &mut cx.diffs);
    let h = if crate::trig::cost(&cx.g, &h_rewritten) <= crate::trig::cost(&cx.g, &h_built) {
        h_rewritten
    } else {
        h_built
    };
    (
        Mat::col(h[..cx.n_r].to_vec()),
        Mat::col(h[cx.n_r..].to_vec()),
    )
}

/// Quantities at (θ, e = 0), with sin² + cos² = 1 applied where it lowers the cost.
struct AtZero {
    m21: Mat,
    m22: Mat,
    k22: Mat,
    k22_tilde: Mat,
    g2: Mat,
}

impl AtZero {
    fn derive(cx: &mut Ctx<'_>, mass: &MassTerms, el: &Elastic) -> AtZero {
        let zero = cx.g.zero();
        let g = &cx.g;
        cx.e_zero = cx
            .coords
            .e
            .iter()
            .map(|&id| (var_of(g, id), zero))
            .collect();
        // (Not rewritten on the recursive path: see `derive`.)
        let rewrite = !cx.choice.is_recursive();
        let mut at0 = |m: &Mat| -> Mat {
            let sub = cx.g.substitute(&m.data, &cx.e_zero);
            let data = if rewrite {
                crate::trig::simplify(&mut cx.g, &sub)
            } else {
                sub
            };
            Mat::new(m.rows, m.cols, data)
        };
        AtZero {
            m21: at0(&mass.m21),
            m22: at0(&mass.m22),
            k22: at0(&el.k22),
            k22_tilde: at0(&el.k22_tilde),
            g2: at0(&el.g2),
        }
    }
}

/// M21⁺ (eq 48) and R = M21⁺ M22 (eq 56) at (θ, 0), by LDLᵀ solves of the normal equations.
fn pseudo_inverse(cx: &mut Ctx<'_>, z: &AtZero) -> Result<(Mat, Mat, Vec<Guard>), DeriveError> {
    let g = &mut cx.g;
    let mut guards = Vec::new();
    let m21t = z.m21.transpose();
    if cx.n_f >= cx.n_r {
        let a = m21t.mul(g, &z.m21);
        let what = "M21ᵀM21(theta, 0)";
        let pinv = ldlt_solve(g, &a, &m21t, what, &mut guards).map_err(DeriveError)?;
        let rhs = m21t.mul(g, &z.m22);
        let r = ldlt_solve(g, &a, &rhs, what, &mut Vec::new()).map_err(DeriveError)?;
        Ok((pinv, r, guards))
    } else {
        let a = z.m21.mul(g, &m21t);
        let x = ldlt_solve(g, &a, &z.m21, "M21M21ᵀ(theta, 0)", &mut guards).map_err(DeriveError)?;
        let pinv = x.transpose();
        let r = pinv.mul(g, &z.m22);
        Ok((pinv, r, guards))
    }
}

/// The gains of eq (46) and the pole coefficients they are made of.
struct Gains {
    /// `c1 = (1 − 2a + a² + b²) / Ts²` and `c2 = (2 − 2a) / Ts` per deflection
    /// ([`flebot_contract::eq46_coefficients`]).
    c1: Vec<f64>,
    c2: Vec<f64>,
    k1: Mat,
    k1_paper: Mat,
    k2: Mat,
}

impl Gains {
    /// Eq (46): K1 = [I − (L1 + L2) + L1 L2] M22 Ts⁻² − K22 (K̃22 as printed),
    /// K2 = [2I − (L1 + L2)] M22 / Ts, at (θ, 0): `K1 = c1 ∘ M22 − K22`, `K2 = c2 ∘ M22` row
    /// by row, the coefficients from the runtime's one statement of eq (46).
    fn derive(cx: &mut Ctx<'_>, z: &AtZero) -> Gains {
        let g = &mut cx.g;
        let c = &cx.spec.controller;
        let (c1, c2): (Vec<f64>, Vec<f64>) = c
            .poles
            .iter()
            .map(|p| flebot_contract::eq46_coefficients([p.re, p.im], c.ts))
            .unzip();
        let dm = Mat::diag(g, &c1).mul(g, &z.m22);
        let k1 = dm.sub(g, &z.k22);
        let k1_paper = dm.sub(g, &z.k22_tilde);
        let k2 = Mat::diag(g, &c2).mul(g, &z.m22);
        Gains {
            c1,
            c2,
            k1,
            k1_paper,
            k2,
        }
    }
}

/// Fast subsystem, eq (34)-(35): G = [[I, Ts I], [−M22⁻¹ K22 Ts, I]], H = [0; M22⁻¹ Ts], with
/// K22 (physical time) and with K̃22 (as printed).
#[allow(clippy::type_complexity)]
fn fast_subsystems(
    cx: &mut Ctx<'_>,
    z: &AtZero,
) -> Result<((Mat, Mat, Vec<Guard>), (Mat, Mat, Vec<Guard>)), DeriveError> {
    let n_f = cx.n_f;
    let g = &mut cx.g;
    let ts_c = g.constant(cx.spec.controller.ts);
    let eye = Mat::identity(g, n_f);
    let ts_eye = eye.scale(g, ts_c);
    let zeros_ff = Mat::zeros(g, n_f, n_f);
    let fast = |g: &mut Graph, stiff: &Mat| -> Result<(Mat, Mat, Vec<Guard>), DeriveError> {
        let mut guards = Vec::new();
        let rhs = Mat::blocks(stiff, &eye, &zeros_ff, &zeros_ff).block(0, n_f, 0, 2 * n_f);
        let x = ldlt_solve(g, &z.m22, &rhs, "M22(theta, 0)", &mut guards).map_err(DeriveError)?;
        let minv_k = x.block(0, n_f, 0, n_f);
        let minv = x.block(0, n_f, n_f, 2 * n_f);
        let lower_left = minv_k.scale(g, ts_c).neg(g);
        let gm = Mat::blocks(&eye, &ts_eye, &lower_left, &eye);
        let hm = Mat::vstack(&zeros_ff, &minv.scale(g, ts_c));
        Ok((gm, hm, guards))
    };
    let physical = fast(g, &z.k22)?;
    let paper = fast(g, &z.k22_tilde)?;
    Ok((physical, paper))
}

/// Gravity-only quasi-static deflection: K22 ē = −g2 at (θ, 0).
fn e_bar_gravity(cx: &mut Ctx<'_>, z: &AtZero) -> Result<(Mat, Vec<Guard>), DeriveError> {
    let mut guards = Vec::new();
    let neg_g2 = z.g2.neg(&mut cx.g);
    let e_bar = ldlt_solve(&mut cx.g, &z.k22, &neg_g2, "K22(theta, 0)", &mut guards)
        .map_err(DeriveError)?;
    Ok((e_bar, guards))
}

/// The terms of the quasi-static deflection of eq (18) along the slow motion, at e = 0,
/// ė = 0: h2(θ, θ̇, 0, 0) and J̇_θ θ̇ (for θ̈ from p̈_d; `tip_bias`, the tip's acceleration
/// at q̈ = 0, when the recursive path gave it).
fn slow_terms(cx: &mut Ctx<'_>, h2: &Mat, j_theta: &Mat, tip_bias: Option<&[Id]>) -> (Mat, Mat) {
    let g = &mut cx.g;
    let zero = g.zero();
    let mut zero_e_ed = cx.e_zero.clone();
    for &id in &cx.coords.e_dot {
        zero_e_ed.insert(var_of(g, id), zero);
    }
    let h2_sub = g.substitute(&h2.data, &zero_e_ed);
    if let Some(bias) = tip_bias {
        // The recursive path: h2 and the tip's bias acceleration as they are (see `derive`).
        let sub = g.substitute(bias, &zero_e_ed);
        return (Mat::new(cx.n_f, 1, h2_sub), Mat::new(cx.m, 1, sub));
    }
    let h2_slow = Mat::new(cx.n_f, 1, crate::trig::simplify(g, &h2_sub));
    let jtd = j_theta.mul(g, &Mat::col(cx.coords.theta_dot.clone()));
    let mut jdot_td = Vec::with_capacity(cx.m);
    for i in 0..cx.m {
        let mut acc = g.zero();
        for (dk, &td) in cx.diffs.iter_mut().zip(&cx.coords.theta_dot).take(cx.n_r) {
            let d = dk.diff(g, jtd.data[i]);
            let p = g.mul(d, td);
            acc = g.add(acc, p);
        }
        jdot_td.push(acc);
    }
    let jdot_sub = g.substitute(&jdot_td, &cx.e_zero);
    let jdot_td = Mat::new(cx.m, 1, crate::trig::simplify(g, &jdot_sub));
    (h2_slow, jdot_td)
}

/// The function of the table's entry `desc` with these outputs (in the table's order) and
/// pivots, its shapes checked against the table.
fn assemble(
    desc: &'static FunctionDesc,
    (mats, guards, sections): (Vec<Mat>, Vec<Guard>, Vec<Section>),
    sizes: Sizes,
) -> Result<Function, DeriveError> {
    let internal = |what: String| DeriveError(format!("internal error: `{}`: {what}", desc.name));
    if mats.len() != desc.outputs.len() {
        return Err(internal(format!(
            "{} outputs derived, {} in the table",
            mats.len(),
            desc.outputs.len()
        )));
    }
    let mut outputs = Vec::with_capacity(mats.len());
    for (o, mat) in desc.outputs.iter().zip(mats) {
        let (r, c) = (o.rows.size(sizes), o.cols.size(sizes));
        if (mat.rows, mat.cols) != (r, c) {
            return Err(internal(format!(
                "{} is {}×{}, the table says {r}×{c}",
                o.ir, mat.rows, mat.cols
            )));
        }
        outputs.push(Output {
            name: o.ir.to_string(),
            mat,
        });
    }
    let inputs = desc
        .inputs
        .iter()
        .map(|i| Input::from_name(i.name).ok_or_else(|| internal(format!("input `{}`", i.name))))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Function {
        name: desc.name.to_string(),
        doc: desc.doc.to_string(),
        inputs,
        outputs,
        guards,
        fallible: desc.fallible,
        desc,
        sections,
        composed_from: Vec::new(),
    })
}

/// Derive every quantity of a spec: one function per entry of the table
/// ([`flebot_contract::functions::FUNCTIONS`]) that this spec has.
///
/// Within the default budget ([`crate::budget`]): a model too large to derive and emit
/// ends in a budget error ([`crate::budget::derive`] returns it typed).
pub fn derive(spec: &Spec, opts: &Options) -> Result<Model, DeriveError> {
    derive_within(spec, opts, Default::default()).map_err(Into::into)
}

/// Why a budgeted derivation failed: the model (a property of the spec), or the budget.
#[derive(Clone, Debug, PartialEq)]
pub enum Failure {
    Derive(DeriveError),
    Budget(crate::meter::BudgetError),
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

/// [`derive`] within `budget` ([`crate::budget::derive`]): the model, the derivation's failure, or the budget error
/// (which wins over whatever the derivation made of a graph that stopped growing).
pub(crate) fn derive_within(
    spec: &Spec,
    opts: &Options,
    budget: crate::meter::Budget,
) -> Result<Model, Failure> {
    let meter = crate::meter::Meter::new(budget);
    let result = derive_metered(spec, opts, Some(meter.clone()));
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

/// [`derive`] on a graph whose growth is charged to `meter` ([`crate::budget`]).
pub(crate) fn derive_metered(
    spec: &Spec,
    opts: &Options,
    meter: Option<std::sync::Arc<crate::meter::Meter>>,
) -> Result<Model, DeriveError> {
    let mut g = Graph::metered(meter);
    let coords = Coords::declare(&mut g, spec);
    let mut env: Env = base_env(&mut g, spec, &coords, &opts.symbolic);
    env.bind_all(&mut g, &spec.definitions);
    let labels = crate::lower::definition_labels(&g, spec, &env);
    let q = coords.q();
    let diffs = q
        .iter()
        .map(|&id| Differentiator::new(var_of(&g, id)))
        .collect();
    let choice = crate::recursive::choose(spec)?;
    let mut cx = Ctx {
        spec,
        g,
        coords,
        env,
        q,
        diffs,
        n_r: spec.n_r(),
        n_f: spec.n_f(),
        m: spec.m(),
        e_zero: HashMap::new(),
        choice,
    };
    let quantities = Quantities::derive(&mut cx)?;
    let sizes = Sizes {
        n_r: cx.n_r,
        n_f: cx.n_f,
        m: cx.m,
        bodies: spec.bodies.len(),
    };
    let mut functions = Vec::new();
    for desc in FUNCTIONS {
        if let Some((mats, guards)) = quantities.outputs(desc.id, sizes.bodies) {
            functions.push(assemble(desc, (mats, guards, Vec::new()), sizes)?);
        }
    }
    for f in &mut functions {
        // The recursive path's outputs are not rewritten: the rewrite finds little in them
        // and cost most of a build (Panda: h 936 ops either way, 1.0 s of 1.3 s; the potential
        // and the tip are lean by construction, recursive.rs).
        if !cx.choice.is_recursive() {
            simplify_outputs(&mut cx.g, f);
        }
    }
    for desc in FUNCTIONS {
        if functions.iter().any(|f| f.name == desc.name) || quantities.absent(desc.id) {
            continue;
        }
        if let Some(composed) = derive_composed(&mut cx, &functions, &quantities, desc.id)? {
            functions.push(assemble(desc, composed, sizes)?);
        }
    }
    // A large forward dynamics by the LDLᵀ is emitted as calls of M, h, g and ∂U/∂q's
    // bodies (emit/methods.rs, `calls_of`): it is then assembled from their outputs as
    // rewritten below, so that the calls compute exactly its nodes (the rewrite of a function
    // depends on the sines and cosines it holds, and the forward dynamics holds all of
    // theirs). A small one stays one schedule, derived and rewritten as before.
    let by_calls = functions.iter().position(|f| {
        f.desc.id == FunctionId::ForwardDynamics
            && !(crate::recursive::forward_method(cx.spec) == ForwardMethod::Articulated
                && quantities.forward.is_some())
            && cx.g.op_count(&f.roots()).total() > FORWARD_BY_CALLS_OPS
    });
    let by_calls = by_calls.map(|i| (i, functions.remove(i)));
    expand_angle_sums(&mut cx.g, &mut functions);
    if let Some((i, old)) = by_calls {
        let callees = [
            FunctionId::MassMatrix,
            FunctionId::Coriolis,
            FunctionId::Gravity,
            FunctionId::ElasticForce,
        ];
        // Their outputs as atoms: the solve reads each entry whole (the value the call gives).
        let atoms: Vec<Id> = functions
            .iter()
            .filter(|f| callees.contains(&f.desc.id))
            .flat_map(|f| f.outputs.iter().flat_map(|o| o.mat.data.iter().copied()))
            .collect();
        cx.g.set_opaque(atoms);
        let composed = derive_composed(&mut cx, &functions, &quantities, old.desc.id);
        cx.g.set_opaque([]);
        let composed = composed?
            .ok_or_else(|| DeriveError("internal error: the forward dynamics vanished".into()))?;
        let mut f = assemble(old.desc, composed, sizes)?;
        f.composed_from = callees.to_vec();
        functions.insert(i, f);
    }
    check_finite(&cx.g, &functions)?;
    let drivers = match &spec.actuators {
        Some(a) => Some((
            cx.env.lower_vec(&mut cx.g, &a.psi).map_err(unres)?,
            cx.env.lower_vec(&mut cx.g, &a.omega).map_err(unres)?,
        )),
        None => None,
    };
    Ok(Model {
        name: spec.name.clone(),
        graph: cx.g,
        coords: cx.coords,
        n_r: cx.n_r,
        n_f: cx.n_f,
        m: cx.m,
        functions,
        k: quantities.elastic.k,
        parameters: spec.parameters.clone(),
        controller: spec.controller.clone(),
        drivers,
        labels,
        dynamics: cx.choice,
    })
}

/// Operations above which the LDLᵀ forward dynamics calls M, h, g and ∂U/∂q instead of
/// inlining them (the size from which emission computes a body in parts, `emit::MAX_LETS`):
/// FLEBOT II's 1 208 and the UR5's 997 stay one schedule, arm6's 2 558 and the Panda's 1 756
/// call (docs/DESIGN.md section 7).
pub const FORWARD_BY_CALLS_OPS: usize = 1536;

/// A function's output matrices (in the table's order) and its pivot guards.
type Outputs = (Vec<Mat>, Vec<Guard>);

/// A composed function's outputs, pivots and named intermediate quantities.
type Composed = (Vec<Mat>, Vec<Guard>, Vec<Section>);

/// The functions assembled from other functions' simplified outputs, by the table's name:
/// `None` when this spec has no such function (the closed-form ticks need a square J_θ of at
/// most `MAX_ADJUGATE` joints; the spec-folded one, constant drivers).
fn derive_composed(
    cx: &mut Ctx<'_>,
    functions: &[Function],
    quantities: &Quantities,
    id: FunctionId,
) -> Result<Option<Composed>, DeriveError> {
    use FunctionId as F;
    let gains = &quantities.gains;
    let ticks = cx.n_r <= crate::linalg::MAX_ADJUGATE && cx.m == cx.n_r;
    match id {
        F::ForwardDynamics => {
            let articulated = quantities.forward.as_ref().filter(|_| {
                crate::recursive::forward_method(cx.spec) == ForwardMethod::Articulated
            });
            forward_dynamics(&mut cx.g, functions, cx.n_r, cx.n_f, articulated)
                .map(|(mats, guards)| Some((mats, guards, Vec::new())))
        }
        F::ControlTick if ticks => {
            control_tick(&mut cx.g, functions, &cx.coords, cx.n_r, cx.n_f, None).map(Some)
        }
        F::ControlTickSpec if ticks => {
            // The tick with the spec's settings folded in, when its drivers are constants.
            let Some(omega) = constant_omega(cx) else {
                return Ok(None);
            };
            let c = &cx.spec.controller;
            let folded = SpecLaw {
                kp: c.kp.clone(),
                ki: c.ki.clone(),
                omega,
                c1: gains.c1.clone(),
                c2: gains.c2.clone(),
                ts: c.ts,
            };
            control_tick(
                &mut cx.g,
                functions,
                &cx.coords,
                cx.n_r,
                cx.n_f,
                Some(&folded),
            )
            .map(Some)
        }
        F::ControlTick | F::ControlTickSpec => Ok(None),
        // The pose law's tick, up to the size where it pays (pose_tick.rs).
        F::PoseTick if cx.n_r <= crate::pose_tick::MAX_POSE_TICK_JOINTS => {
            let c = &cx.coords;
            let y = crate::pose_tick::Fields {
                mat: &|g, f, r, c| arg_mat(g, Input::Pose, Some(f), r, c),
                scalar: &|g, f| arg_scalar(g, Input::Pose, f),
            };
            let (mats, guards, sections) =
                crate::pose_tick::pose_tick(&mut cx.g, &c.theta, &c.e, &c.theta_dot, &y)
                    .map_err(DeriveError)?;
            let sections = sections
                .into_iter()
                .map(|(label, roots)| Section {
                    label: label.to_string(),
                    roots,
                })
                .collect();
            Ok(Some((mats, guards, sections)))
        }
        F::PoseTick => Ok(None),
        other => Err(DeriveError(format!(
            "internal error: `{}` is derived directly, not composed",
            other.desc().name
        ))),
    }
}

/// The drivers' Ω when the spec gives them all as constants.
fn constant_omega(cx: &mut Ctx<'_>) -> Option<Vec<Id>> {
    let a = cx.spec.actuators.as_ref()?;
    let w: Vec<Id> = a
        .omega
        .iter()
        .filter_map(|e| cx.env.lower(&mut cx.g, e).ok())
        .collect();
    (w.len() == cx.n_r && w.iter().all(|&id| cx.g.as_const(id).is_some())).then_some(w)
}

/// Rewrite sines and cosines of sums of angles in every function (trig.rs). A nested sum
/// (sin(a + b + c) beside sin(a + b)) keeps the inner call after one pass (the expansion
/// reads the original sin(a + b)); a second pass removes it.
fn expand_angle_sums(g: &mut Graph, functions: &mut [Function]) {
    for f in functions {
        let mut new = f.roots();
        // The sections' roots go through the same rewrite, so that they name the rewritten
        // nodes; only those the function computes anyway (any other node would widen the
        // schedule the rewrite reads, and change it).
        let reach: std::collections::HashSet<Id> = g.schedule(&new).into_iter().collect();
        for sec in &f.sections {
            new.extend(sec.roots.iter().copied().filter(|r| reach.contains(r)));
        }
        for _ in 0..4 {
            let next = crate::trig::expand_angle_sums(g, &new);
            if next == new {
                break;
            }
            new = next;
        }
        let mut it = new.into_iter();
        for o in &mut f.outputs {
            for x in o.mat.data.iter_mut() {
                *x = it.next().unwrap_or(*x);
            }
        }
        for gd in &mut f.guards {
            gd.node = it.next().unwrap_or(gd.node);
        }
        for sec in &mut f.sections {
            sec.roots.retain(|r| reach.contains(r));
            for r in &mut sec.roots {
                *r = it.next().unwrap_or(*r);
            }
        }
    }
}

/// One output of an already derived function (the simplified form).
fn output_of(functions: &[Function], func: &str, out: &str) -> Mat {
    functions
        .iter()
        .find(|f| f.name == func)
        .and_then(|f| f.output(out))
        .map(|o| o.mat.clone())
        .unwrap_or_else(|| unreachable!("{func}.{out} is derived before it is used"))
}

/// Forward dynamics for the plant: `q̈ = (M(q) + diag(shift))⁻¹ (f − h(q, q̇) − g(q) − ∂U/∂q)`
/// from the simplified M, h, g and ∂U/∂q, by one straight-line LDLᵀ of the whole (shifted)
/// mass matrix, structural zeros folded away. `shift = 0` is plain forward dynamics; an
/// implicit integrator passes `γ h C` (C the damping of the drivers and the structure).
fn forward_dynamics(
    g: &mut Graph,
    functions: &[Function],
    n_r: usize,
    n_f: usize,
    articulated: Option<&crate::recursive::ForwardInputs>,
) -> Result<Outputs, DeriveError> {
    let n_q = n_r + n_f;
    if let Some(fi) = articulated {
        return forward_articulated(g, functions, n_r, n_f, fi);
    }
    let (m11, m12, m21, m22) = (
        output_of(functions, "mass_matrix", "M11"),
        output_of(functions, "mass_matrix", "M12"),
        output_of(functions, "mass_matrix", "M21"),
        output_of(functions, "mass_matrix", "M22"),
    );
    let mut mass = Mat::blocks(&m11, &m12, &m21, &m22);
    let shift = Mat::vstack(
        &arg_mat(g, Input::ShiftTheta, None, n_r, 1),
        &arg_mat(g, Input::ShiftE, None, n_f, 1),
    );
    for i in 0..n_q {
        let v = g.add(mass.at(i, i), shift.data[i]);
        mass.set(i, i, v);
    }
    let f = Mat::vstack(
        &arg_mat(g, Input::FTheta, None, n_r, 1),
        &arg_mat(g, Input::FE, None, n_f, 1),
    );
    let col = |func: &str, a: &str, b: &str| {
        Mat::vstack(
            &output_of(functions, func, a),
            &output_of(functions, func, b),
        )
    };
    let h = col("coriolis", "h1", "h2");
    let grav = col("gravity", "g1", "g2");
    let du = col("elastic_force", "u1", "u2");
    let rhs = f.sub(g, &h).sub(g, &grav).sub(g, &du);
    let mut guards = Vec::new();
    let qdd = ldlt_solve(g, &mass, &rhs, "M(q) + diag(shift)", &mut guards).map_err(DeriveError)?;
    let outputs = vec![qdd.block(0, n_r, 0, 1), qdd.block(n_r, n_q, 0, 1)];
    Ok((outputs, guards))
}

/// The forward dynamics of [`forward_dynamics`] by the articulated-body recursion on the
/// recursive path's chain (recursive/articulated.rs): `tau = f − ∂U/∂q` (the simplified
/// elastic forces), h and g from the recursion itself, `diag(shift)` and the rotors as
/// armature on its pivots.
fn forward_articulated(
    g: &mut Graph,
    functions: &[Function],
    n_r: usize,
    n_f: usize,
    fi: &crate::recursive::ForwardInputs,
) -> Result<Outputs, DeriveError> {
    let n_q = n_r + n_f;
    let shift = Mat::vstack(
        &arg_mat(g, Input::ShiftTheta, None, n_r, 1),
        &arg_mat(g, Input::ShiftE, None, n_f, 1),
    );
    let f = Mat::vstack(
        &arg_mat(g, Input::FTheta, None, n_r, 1),
        &arg_mat(g, Input::FE, None, n_f, 1),
    );
    let du = Mat::vstack(
        &output_of(functions, "elastic_force", "u1"),
        &output_of(functions, "elastic_force", "u2"),
    );
    let tau = f.sub(g, &du);
    let (qdd, guards) = fi.articulated(g, &tau.data, &shift.data)?;
    let qdd = Mat::col(qdd);
    let outputs = vec![qdd.block(0, n_r, 0, 1), qdd.block(n_r, n_q, 0, 1)];
    Ok((outputs, guards))
}

/// The spec's settings, folded into `control_tick_spec`: diagonal K_P and K_I, the drivers'
/// Ω, the pole coefficients `c1 = (1 − 2a + a² + b²) / Ts²` and `c2 = (2 − 2a) / Ts` of eq (46)
/// and Ts; physical time (κ = 1), ē of eq (18) with the desired slow
/// acceleration.
struct SpecLaw {
    kp: Vec<f64>,
    ki: Vec<f64>,
    omega: Vec<Id>,
    c1: Vec<f64>,
    c2: Vec<f64>,
    ts: f64,
}

/// The whole computation of one controller tick, from the model terms of `control_terms` to
/// the commands, straight-line (the runtime's `Controller::tick` keeps the branches: input
/// checks, the singularity test, the driver limit, conditional integration and the integrator
/// bound, and falls back on its reference implementation whenever this one cannot be used).
/// With `x` the runtime's `ControlInput` (reference p_d, ṗ_d, p̈_d; integrators z, χ1; gains
/// K_P, K_I; Ω; the pole coefficients c1 = (1 − 2a + a² + b²)/Ts², c2 = (2 − 2a)/Ts per
/// deflection; κ = 1 (physical) or 1/k (as printed); Ts; the switches eq18 and commanded):
///
/// - gross motion, eq (13): `err = p_d − p`, `u = ṗ_d + K_P err + K_I z`,
///   `J⁻¹ = adj(J_θ)/det J_θ`, `σ̂ = 1/‖J⁻¹‖_F`, `V_refg = Ω ∘ J⁻¹ u`;
/// - ē, eq (18): `θ̈̄ = J⁻¹(p̈_d − J̇θ̇ + commanded·(K_P(ṗ_d − J_θθ̇) + K_I err))`,
///   `K22 ē = −(g2 + eq18·(M21 θ̈̄ + h2))` (LDLᵀ);
/// - vibration, eq (46)-(48): `χ2 = e − ē`, `K1 χ = c1 ∘ (M22 χ) − κ K22 χ`,
///   `K2 χ = c2 ∘ (M22 χ)`, `V_reff = Ω ∘ M21⁺ (K1 χ1 + K2 χ2)`;
/// - what the integrator bound needs, by linearity: the voltages of the held integrators,
///   `Ω ∘ J⁻¹ K_I z` and `Ω ∘ M21⁺ K1 χ1`, and of one step of them, `Ω ∘ J⁻¹ K_I err Ts` and
///   `Ω ∘ M21⁺ K1 χ2 Ts`.
fn control_tick(
    g: &mut Graph,
    functions: &[Function],
    coords: &Coords,
    n_r: usize,
    n_f: usize,
    folded: Option<&SpecLaw>,
) -> Result<Composed, DeriveError> {
    let t = |name: &str| output_of(functions, "control_terms", name);
    let terms = TickTerms {
        p: t("p"),
        jt: t("J_theta"),
        pinv: t("M21_pinv"),
        m21: t("M21_0"),
        m22: t("M22_0"),
        k22: t("K22_0"),
        g2: t("g2_0"),
        h2: t("h2_0"),
        jdot: t("Jdot_theta_dot"),
    };
    let law = Law::new(g, n_r, n_f, folded);
    let theta_dot = Mat::col(coords.theta_dot.clone());
    let e = Mat::col(coords.e.clone());
    let mut gross = gross_motion(g, &terms, &law);
    let (e_bar, guards) = quasi_static(g, &terms, &law, &mut gross, &theta_dot)?;
    // The pivots of M21+ (computed in control_terms) stay checked here too.
    let mut all_guards = functions
        .iter()
        .find(|f| f.desc.id == FunctionId::ControlTerms)
        .map(|f| f.guards.clone())
        .unwrap_or_default();
    all_guards.extend(guards);

    // Vibration, eq (46)-(48).
    let (pinv, omega) = (&terms.pinv, &law.omega);
    let chi2 = e.sub(g, &e_bar);
    let m_chi1 = terms.m22.mul(g, &law.chi1);
    let m_chi2 = terms.m22.mul(g, &chi2);
    let k_chi1 = terms.k22.mul(g, &law.chi1).scale(g, law.kappa);
    let k_chi2 = terms.k22.mul(g, &chi2).scale(g, law.kappa);
    let k1_chi1 = law.c1.hadamard(g, &m_chi1).sub(g, &k_chi1);
    let k1_chi2 = law.c1.hadamard(g, &m_chi2).sub(g, &k_chi2);
    let k2_chi2 = law.c2.hadamard(g, &m_chi2);
    let w = k1_chi1.add(g, &k2_chi2);
    let pinv_w = pinv.mul(g, &w);
    let v_reff = omega.hadamard(g, &pinv_w);

    // The integrator bound's voltages.
    let jinv_ki_z = gross.jinv.mul(g, &gross.ki_z);
    let vz_held = omega.hadamard(g, &jinv_ki_z);
    let jinv_ki_err = gross.jinv.mul(g, &gross.ki_err).scale(g, law.ts);
    let vz_step = omega.hadamard(g, &jinv_ki_err);
    let pinv_k1_chi1 = pinv.mul(g, &k1_chi1);
    let vchi_held = omega.hadamard(g, &pinv_k1_chi1);
    let pinv_k1_chi2 = pinv.mul(g, &k1_chi2).scale(g, law.ts);
    let vchi_step = omega.hadamard(g, &pinv_k1_chi2);
    let gross_u = gross.u.clone();
    let outputs = vec![
        gross.v_refg,
        v_reff,
        gross.err,
        chi2,
        e_bar,
        Mat::col(vec![gross.sigma]),
        vz_held,
        vz_step,
        vchi_held,
        vchi_step,
    ];
    let sec = |label: &str, mats: &[&Mat]| Section {
        label: label.to_string(),
        roots: mats.iter().flat_map(|m| m.data.iter().copied()).collect(),
    };
    let (ts, o) = (&terms, &outputs);
    let sections = vec![
        sec("p = f(θ, e), eq (1)", &[&ts.p]),
        sec("J_θ(θ, e) = ∂p/∂θ, eq (3)", &[&ts.jt]),
        sec("M21(θ, 0)", &[&ts.m21]),
        sec("M22(θ, 0)", &[&ts.m22]),
        sec("M21⁺(θ, 0) = (M21ᵀM21)⁻¹M21ᵀ by LDLᵀ, eq (48)", &[&ts.pinv]),
        sec("K22(θ, 0)", &[&ts.k22]),
        sec("g2(θ, 0)", &[&ts.g2]),
        sec("h2(θ, θ̇, 0, 0)", &[&ts.h2]),
        sec("J̇_θ θ̇ at e = 0", &[&ts.jdot]),
        sec("gross motion, eq (13): u = ṗ_d + K_P (p_d − p) + K_I z", &[&o[2], &gross_u]),
        sec("J_θ⁻¹ = adj(J_θ) / det J_θ", &[&gross.jinv]),
        sec("σ̂ = 1/‖J_θ⁻¹‖_F", &[&o[5]]),
        sec("V_refg = Ω ∘ J_θ⁻¹ u, eq (13)", &[&o[0]]),
        sec("ē of eq (18): K22(θ, 0) ē = −(g2 + M21 θ̈̄ + h2), LDLᵀ", &[&o[4]]),
        sec("χ2 = e − ē and K1 χ1, K2 χ2 of eq (46)", &[&o[3], &k1_chi1, &k2_chi2]),
        sec("V_reff = Ω ∘ M21⁺ (K1 χ1 + K2 χ2), eq (47)", &[&o[1]]),
        sec(
            "the integrator bound's voltages: Ω ∘ J_θ⁻¹ K_I z, Ω ∘ M21⁺ K1 χ1, and one step of each",
            &[&o[6], &o[7], &o[8], &o[9]],
        ),
    ];
    Ok((outputs, all_guards, sections))
}

/// The model terms a tick reads (the outputs of `control_terms`).
struct TickTerms {
    p: Mat,
    jt: Mat,
    pinv: Mat,
    m21: Mat,
    m22: Mat,
    k22: Mat,
    g2: Mat,
    h2: Mat,
    jdot: Mat,
}

/// The reference, the integrator state and the law's coefficients of a tick: arguments read
/// from `x`, or the spec's settings folded in.
struct Law {
    p_d: Mat,
    pd_d: Mat,
    pdd_d: Mat,
    z: Mat,
    chi1: Mat,
    kp: Mat,
    ki: Mat,
    omega: Mat,
    c1: Mat,
    c2: Mat,
    kappa: Id,
    ts: Id,
    eq18: Id,
    commanded: Id,
}

impl Law {
    fn new(g: &mut Graph, n_r: usize, n_f: usize, folded: Option<&SpecLaw>) -> Law {
        let x = Input::Control;
        let v = |g: &mut Graph, f: &str, n: usize| arg_mat(g, x, Some(f), n, 1);
        let (p_d, pd_d, pdd_d) = (
            v(g, "p_d", n_r),
            v(g, "p_dot_d", n_r),
            v(g, "p_ddot_d", n_r),
        );
        let (z, chi1) = (v(g, "z", n_r), v(g, "chi1", n_f));
        let (kp, ki, omega, c1, c2, kappa, ts, eq18, commanded) = match folded {
            None => (
                arg_mat(g, x, Some("kp"), n_r, n_r),
                arg_mat(g, x, Some("ki"), n_r, n_r),
                v(g, "omega", n_r),
                v(g, "c1", n_f),
                v(g, "c2", n_f),
                arg_scalar(g, x, "kappa"),
                arg_scalar(g, x, "ts"),
                arg_scalar(g, x, "eq18"),
                arg_scalar(g, x, "commanded"),
            ),
            Some(l) => {
                let cst = |g: &mut Graph, xs: &[f64]| {
                    Mat::col(xs.iter().map(|&v| g.constant(v)).collect())
                };
                (
                    Mat::diag(g, &l.kp),
                    Mat::diag(g, &l.ki),
                    Mat::col(l.omega.clone()),
                    cst(g, &l.c1),
                    cst(g, &l.c2),
                    g.constant(1.0),
                    g.constant(l.ts),
                    g.constant(1.0),
                    g.zero(),
                )
            }
        };
        Law {
            p_d,
            pd_d,
            pdd_d,
            z,
            chi1,
            kp,
            ki,
            omega,
            c1,
            c2,
            kappa,
            ts,
            eq18,
            commanded,
        }
    }
}

/// The gross-motion law of a tick and what the rest of it reuses.
struct Gross {
    err: Mat,
    u: Mat,
    ki_z: Mat,
    ki_err: Mat,
    jinv: Mat,
    sigma: Id,
    v_refg: Mat,
}

/// Gross motion, eq (13): `err = p_d − p`, `u = ṗ_d + K_P err + K_I z`,
/// `J⁻¹ = adj(J_θ)/det J_θ`, `σ̂ = 1/‖J⁻¹‖_F`, `V_refg = Ω ∘ J⁻¹ u`.
fn gross_motion(g: &mut Graph, t: &TickTerms, law: &Law) -> Gross {
    let err = law.p_d.sub(g, &t.p);
    let kp_err = law.kp.mul(g, &err);
    let ki_z = law.ki.mul(g, &law.z);
    let u = law.pd_d.add(g, &kp_err).add(g, &ki_z);
    let (adj, det) = crate::linalg::adjugate(g, &t.jt);
    let one = g.constant(1.0);
    let inv_det = g.div(one, det);
    let jinv = adj.scale(g, inv_det);
    let mut sq = g.zero();
    for &a in &jinv.data {
        let a2 = g.mul(a, a);
        sq = g.add(sq, a2);
    }
    let norm = g.sqrt(sq);
    let sigma = g.div(one, norm);
    let qd_cmd = jinv.mul(g, &u);
    let v_refg = law.omega.hadamard(g, &qd_cmd);
    Gross {
        err,
        u,
        ki_z,
        ki_err: Mat::col(Vec::new()),
        jinv,
        sigma,
        v_refg,
    }
}

/// The quasi-static deflection of eq (18):
/// `θ̈̄ = J⁻¹(p̈_d − J̇θ̇ + commanded·(K_P(ṗ_d − J_θθ̇) + K_I err))`,
/// `K22 ē = −(g2 + eq18·(M21 θ̈̄ + h2))` (LDLᵀ). Also sets `gross.ki_err`.
fn quasi_static(
    g: &mut Graph,
    t: &TickTerms,
    law: &Law,
    gross: &mut Gross,
    theta_dot: &Mat,
) -> Result<(Mat, Vec<Guard>), DeriveError> {
    let jtd = t.jt.mul(g, theta_dot);
    let rate_err = law.pd_d.sub(g, &jtd);
    let kp_rate = law.kp.mul(g, &rate_err);
    let ki_err = law.ki.mul(g, &gross.err);
    let extra = kp_rate.add(g, &ki_err).scale(g, law.commanded);
    let accel = law.pdd_d.sub(g, &t.jdot).add(g, &extra);
    let qdd = gross.jinv.mul(g, &accel);
    let motion = t.m21.mul(g, &qdd).add(g, &t.h2).scale(g, law.eq18);
    let load = t.g2.add(g, &motion);
    let mut guards = Vec::new();
    let e_bar = ldlt_solve(g, &t.k22, &load, "K22(theta, 0)", &mut guards)
        .map_err(DeriveError)?
        .neg(g);
    gross.ki_err = ki_err;
    Ok((e_bar, guards))
}

/// The last pass over a function: its outputs rewritten together (trig.rs), entry by entry
/// where that lowers the function's cost. Guards are left as they are (they are the pivots
/// the outputs divide by, and stay atoms of the rewrite), and counted in every comparison.
fn simplify_outputs(g: &mut Graph, f: &mut Function) {
    let roots: Vec<Id> = f
        .outputs
        .iter()
        .flat_map(|o| o.mat.data.iter().copied())
        .collect();
    let guards: Vec<Id> = f.guards.iter().map(|gd| gd.node).collect();
    let new = crate::trig::simplify_beside(g, &roots, &guards);
    let mut it = new.into_iter();
    for o in &mut f.outputs {
        for x in o.mat.data.iter_mut() {
            if let Some(n) = it.next() {
                *x = n;
            }
        }
    }
}

/// Refuse a model in which a derived constant is NaN or infinite: folding never makes one (it
/// keeps the operation instead), so such a value shows as a constant operation that was not
/// folded. The loader refuses non-finite constants of the spec's own expressions; this
/// catches those that only derivation makes (e.g. a gain 1/Ts^2 with a tiny Ts, or a stiffness
/// so large that K22 squared overflows).
fn check_finite(g: &Graph, functions: &[Function]) -> Result<(), DeriveError> {
    let bad = |id: Id| {
        let n = g.node(id);
        match n {
            Node::Const(_) => g.as_const(id).is_some_and(|x| !x.is_finite()),
            Node::Var(_) => false,
            _ => n.children().all(|k| g.as_const(k).is_some()),
        }
    };
    let roots: Vec<Id> = functions.iter().flat_map(|f| f.roots()).collect();
    if !g.schedule(&roots).into_iter().any(bad) {
        return Ok(());
    }
    // Name the first function output that reads one (the error path only).
    for f in functions {
        for o in &f.outputs {
            for r in 0..o.mat.rows {
                for c in 0..o.mat.cols {
                    if g.schedule(&[o.mat.at(r, c)]).into_iter().any(bad) {
                        return Err(DeriveError(format!(
                            "{}({}, {}) of `{}` has a constant that is not finite: a parameter or setting is out of range (too large, too small, or zero where it divides)",
                            o.name, r + 1, c + 1, f.name
                        )));
                    }
                }
            }
        }
    }
    Err(DeriveError(
        "a guard of a generated function has a constant that is not finite".into(),
    ))
}
