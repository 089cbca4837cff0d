//! Derivation of every generated quantity from a spec's kinematics, bodies and energies.
//! Nothing here knows about FLEBOT II: it works for any spec that validates.

use std::collections::{BTreeSet, HashMap};

use flebot_model_spec::Spec;

use crate::diff::Differentiator;
use crate::ir::{Graph, Id, Node, OpCount};
use crate::linalg::{ldlt_solve, Guard, Mat};
use crate::lower::{base_env, Bound, Coords, Env};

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
}

impl Input {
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
        }
    }
}

/// An argument vector or matrix of a generated function as IR variables
/// ([`VarKind::Arg`](crate::ir::VarKind::Arg)): `input`'s field `field` (the argument itself
/// when `None`), read column-major through nalgebra's storage.
fn arg_mat(g: &mut Graph, input: Input, field: Option<&str>, rows: usize, cols: usize) -> Mat {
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
                access: format!("{path}.data.0[{c}][{r}]"),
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
}

/// A derivation failure: a property of the model, not of the spec's syntax.
#[derive(Clone, Debug, PartialEq)]
pub struct DeriveError(pub String);

impl std::fmt::Display for DeriveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}
impl std::error::Error for DeriveError {}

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

/// Derive every quantity of a spec.
pub fn derive(spec: &Spec, opts: &Options) -> Result<Model, DeriveError> {
    let mut g = Graph::new();
    let coords = Coords::declare(&mut g, spec);
    let mut env: Env = base_env(&mut g, spec, &coords, &opts.symbolic);
    env.bind_all(&mut g, &spec.definitions);
    let unres = |e: crate::lower::Unresolved| DeriveError(format!("cannot lower `{}`", e.0));
    let tip = env.lower_vec(&mut g, &spec.tip).map_err(unres)?;
    env.names.insert("tip".into(), Bound::Vector(tip.clone()));

    let (n_r, n_f, m) = (spec.n_r(), spec.n_f(), spec.m());
    let n_q = n_r + n_f;
    let q = coords.q();
    let qd = coords.q_dot();
    let qvars: Vec<u32> = q.iter().map(|&id| var_of(&g, id)).collect();
    let mut diffs: Vec<Differentiator> = qvars.iter().map(|&v| Differentiator::new(v)).collect();

    // Kinematics: p, J_theta, J_e (eq 1-4).
    let j = jacobian(&mut g, &tip, &q, &mut diffs);
    let j_theta = j.block(0, m, 0, n_r);
    let j_e = j.block(0, m, n_r, n_q);

    // Mass matrix M = sum m J_b^T J_b + diag(I_m, 0).
    let mut mass = Mat::zeros(&mut g, n_q, n_q);
    let mut body_pos = Vec::new();
    let mut v_grav = g.zero();
    let gvec = env.lower_vec(&mut g, &spec.gravity).map_err(unres)?;
    for b in &spec.bodies {
        let mb = env.lower(&mut g, &b.mass).map_err(unres)?;
        let r = env.lower_vec(&mut g, &b.position).map_err(unres)?;
        let jb = jacobian(&mut g, &r, &q, &mut diffs);
        let jtj = jb.transpose().mul(&mut g, &jb);
        let contrib = jtj.scale(&mut g, mb);
        mass = mass.add(&mut g, &contrib);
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
    let rotors = env.lower_vec(&mut g, &spec.rotors).map_err(unres)?;
    for (i, im) in rotors.iter().enumerate() {
        let v = g.add(mass.at(i, i), *im);
        mass.set(i, i, v);
    }
    // Expanded with sin² + cos² = 1 and rebuilt nested where that is cheaper (trig.rs): the
    // rotational symmetry of the arm shows, and h below is derived from the leaner form.
    let mass_built = mass.clone();
    let mass = Mat::new(n_q, n_q, crate::trig::simplify(&mut g, &mass.data));
    let m11 = mass.block(0, n_r, 0, n_r);
    let m12 = mass.block(0, n_r, n_r, n_q);
    let m21 = mass.block(n_r, n_q, 0, n_r);
    let m22 = mass.block(n_r, n_q, n_r, n_q);

    // Potentials and generalised forces.
    let u = env.lower(&mut g, &spec.elastic).map_err(unres)?;
    let du: Vec<Id> = diffs.iter_mut().map(|d| d.diff(&mut g, u)).collect();
    let dv: Vec<Id> = diffs.iter_mut().map(|d| d.diff(&mut g, v_grav)).collect();
    let g1 = Mat::col(dv[..n_r].to_vec());
    let g2 = Mat::col(dv[n_r..].to_vec());
    let u1 = Mat::col(du[..n_r].to_vec());
    let u2 = Mat::col(du[n_r..].to_vec());

    // K22 = d2U/de2.
    let mut k22 = Mat::zeros(&mut g, n_f, n_f);
    for i in 0..n_f {
        for jj in 0..n_f {
            let v = diffs[n_r + jj].diff(&mut g, du[n_r + i]);
            k22.set(i, jj, v);
        }
    }
    let k = env.lower(&mut g, &spec.controller.scale).map_err(unres)?;
    if let Some(kv) = g.as_const(k) {
        if kv <= 0.0 {
            return Err(DeriveError(format!(
                "controller.scale evaluates to {kv}: the scale factor k must be > 0"
            )));
        }
    }
    let k22_tilde = k22.map(|&x| g.div(x, k));

    // Coriolis and centrifugal terms: h = Mdot qdot - dT/dq, T = 1/2 qdot^T M qdot, derived
    // from the rewritten M and from M as built, whichever is cheaper (the rewritten M is
    // smaller, but its derivatives need not be).
    let coriolis = |g: &mut Graph, mass: &Mat, diffs: &mut [Differentiator]| -> Vec<Id> {
        let mqd = mass.mul(g, &Mat::col(qd.clone()));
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
    };
    let h_built = coriolis(&mut g, &mass_built, &mut diffs);
    let h_rewritten = coriolis(&mut g, &mass, &mut diffs);
    let h = if crate::trig::cost(&g, &h_rewritten) <= crate::trig::cost(&g, &h_built) {
        h_rewritten
    } else {
        h_built
    };
    let h1 = Mat::col(h[..n_r].to_vec());
    let h2 = Mat::col(h[n_r..].to_vec());

    // Quantities at (theta, e = 0).
    let zero = g.zero();
    let e_zero: HashMap<u32, Id> = coords.e.iter().map(|&id| (var_of(&g, id), zero)).collect();
    // At e = 0, with sin² + cos² = 1 applied where it lowers the cost (trig.rs).
    let at0 = |g: &mut Graph, m: &Mat| -> Mat {
        let sub = g.substitute(&m.data, &e_zero);
        Mat::new(m.rows, m.cols, crate::trig::simplify(g, &sub))
    };
    let m21_0 = at0(&mut g, &m21);
    let m22_0 = at0(&mut g, &m22);
    let k22_0 = at0(&mut g, &k22);
    let k22t_0 = at0(&mut g, &k22_tilde);
    let g2_0 = at0(&mut g, &g2);

    // M21+ (eq 48) and R = M21+ M22 (eq 56).
    let mut pinv_guards = Vec::new();
    let m21t = m21_0.transpose();
    let (m21_pinv, r_mat) = if n_f >= n_r {
        let a = m21t.mul(&mut g, &m21_0);
        let pinv = ldlt_solve(&mut g, &a, &m21t, "M21ᵀM21(theta, 0)", &mut pinv_guards)
            .map_err(DeriveError)?;
        let rhs = m21t.mul(&mut g, &m22_0);
        let mut rg = Vec::new();
        let r = ldlt_solve(&mut g, &a, &rhs, "M21ᵀM21(theta, 0)", &mut rg).map_err(DeriveError)?;
        (pinv, r)
    } else {
        let a = m21_0.mul(&mut g, &m21t);
        let x = ldlt_solve(&mut g, &a, &m21_0, "M21M21ᵀ(theta, 0)", &mut pinv_guards)
            .map_err(DeriveError)?;
        let pinv = x.transpose();
        let r = pinv.mul(&mut g, &m22_0);
        (pinv, r)
    };

    // Gains, eq (46): K1 = [I - (L1 + L2) + L1 L2] M22 Ts^-2 - K22, K2 = [2I - (L1 + L2)] M22 / Ts.
    let ts = spec.controller.ts;
    let c1: Vec<f64> = spec
        .controller
        .poles
        .iter()
        .map(|p| 1.0 - 2.0 * p.re + p.re * p.re + p.im * p.im)
        .collect();
    let c2: Vec<f64> = spec
        .controller
        .poles
        .iter()
        .map(|p| 2.0 - 2.0 * p.re)
        .collect();
    let d1 = Mat::diag(&mut g, &c1);
    let d2 = Mat::diag(&mut g, &c2);
    let inv_ts2 = g.constant(1.0 / (ts * ts));
    let inv_ts = g.constant(1.0 / ts);
    let dm = d1.mul(&mut g, &m22_0);
    let dm = dm.scale(&mut g, inv_ts2);
    let gain_k1 = dm.sub(&mut g, &k22_0);
    let gain_k1_paper = dm.sub(&mut g, &k22t_0);
    let gain_k2 = d2.mul(&mut g, &m22_0);
    let gain_k2 = gain_k2.scale(&mut g, inv_ts);
    let (gain_k1_tick, gain_k1_paper_tick, gain_k2_tick) =
        (gain_k1.clone(), gain_k1_paper.clone(), gain_k2.clone());
    let (j_theta_tick, m21_pinv_tick) = (j_theta.clone(), m21_pinv.clone());

    // Fast subsystem, eq (34)-(35): G = [[I, Ts I], [-M22^-1 K22 Ts, I]], H = [0; M22^-1 Ts].
    let ts_c = g.constant(ts);
    let eye = Mat::identity(&mut g, n_f);
    let ts_eye = eye.scale(&mut g, ts_c);
    let zeros_ff = Mat::zeros(&mut g, n_f, n_f);
    let fast = |g: &mut Graph, stiff: &Mat| -> Result<(Mat, Mat, Vec<Guard>), DeriveError> {
        let mut guards = Vec::new();
        let rhs = Mat::blocks(stiff, &eye, &zeros_ff, &zeros_ff).block(0, n_f, 0, 2 * n_f);
        let x = ldlt_solve(g, &m22_0, &rhs, "M22(theta, 0)", &mut guards).map_err(DeriveError)?;
        let minv_k = x.block(0, n_f, 0, n_f);
        let minv = x.block(0, n_f, n_f, 2 * n_f);
        let lower_left = minv_k.scale(g, ts_c).neg(g);
        let gm = Mat::blocks(&eye, &ts_eye, &lower_left, &eye);
        let hm = Mat::vstack(&zeros_ff, &minv.scale(g, ts_c));
        Ok((gm, hm, guards))
    };
    let (gm, hm, fast_guards) = fast(&mut g, &k22_0)?;
    let (gm_p, hm_p, fast_guards_p) = fast(&mut g, &k22t_0)?;

    // Gravity-only quasi-static deflection: K22 e_bar = -g2 at (theta, 0).
    let mut eb_guards = Vec::new();
    let neg_g2 = g2_0.neg(&mut g);
    let e_bar = ldlt_solve(&mut g, &k22_0, &neg_g2, "K22(theta, 0)", &mut eb_guards)
        .map_err(DeriveError)?;

    // Terms of the quasi-static deflection of eq (18) along the slow motion, at e = 0, e_dot = 0:
    // h2(theta, theta_dot, 0, 0) and Jdot_theta theta_dot (for theta_ddot from p_ddot_d).
    let mut zero_e_ed = e_zero.clone();
    for &id in &coords.e_dot {
        zero_e_ed.insert(var_of(&g, id), zero);
    }
    let h2_sub = g.substitute(&h2.data, &zero_e_ed);
    let h2_slow = Mat::new(n_f, 1, crate::trig::simplify(&mut g, &h2_sub));
    let jtd = j_theta.mul(&mut g, &Mat::col(coords.theta_dot.clone()));
    let mut jdot_td = Vec::with_capacity(m);
    for i in 0..m {
        let mut acc = g.zero();
        for (dk, &td) in diffs.iter_mut().zip(&coords.theta_dot).take(n_r) {
            let d = dk.diff(&mut g, jtd.data[i]);
            let p = g.mul(d, td);
            acc = g.add(acc, p);
        }
        jdot_td.push(acc);
    }
    let jdot_sub = g.substitute(&jdot_td, &e_zero);
    let jdot_td = Mat::new(m, 1, crate::trig::simplify(&mut g, &jdot_sub));
    let control_guards = pinv_guards.clone();

    let te = vec![Input::Theta, Input::E];
    let th = vec![Input::Theta];
    let out = |name: &str, mat: Mat| Output {
        name: name.to_string(),
        mat,
    };
    // `guards` is Some for a function that factorises a matrix (it returns Result, even when
    // every pivot folded to a positive constant for this spec), None otherwise.
    let f = |name: &str,
             doc: &str,
             inputs: &[Input],
             outputs: Vec<Output>,
             guards: Option<Vec<Guard>>| {
        Function {
            name: name.into(),
            doc: doc.into(),
            inputs: inputs.to_vec(),
            outputs,
            fallible: guards.is_some(),
            guards: guards.unwrap_or_default(),
        }
    };
    let mut functions = vec![
        f("tip_position", "Tip position p = f(theta, e), eq (1).", &te, vec![out("p", Mat::col(tip.clone()))], None),
        f(
            "jacobians",
            "Rigid and flexible Jacobians J_theta = dp/dtheta and J_e = dp/de, eq (3)-(4).",
            &te,
            vec![out("J_theta", j_theta), out("J_e", j_e)],
            None,
        ),
        f(
            "mass_matrix",
            "Blocks of the mass matrix M(q) = sum m J_b^T J_b + diag(I_m, 0), eq (7)-(8).",
            &te,
            vec![out("M11", m11), out("M12", m12), out("M21", m21), out("M22", m22)],
            None,
        ),
        f(
            "stiffness",
            "Stiffness K22 = d2U/de2 and the scaled K22~ = K22 / k, eq (8), (14)-(16).",
            &te,
            vec![out("K22", k22), out("K22_tilde", k22_tilde)],
            None,
        ),
        f("gravity", "Gravity terms g1, g2 = dV_g/dq, eq (7)-(8).", &te, vec![out("g1", g1), out("g2", g2)], None),
        f(
            "coriolis",
            "Coriolis and centrifugal terms h = Mdot qdot - d(1/2 qdot^T M qdot)/dq, eq (7)-(8).",
            &[Input::Theta, Input::E, Input::ThetaDot, Input::EDot],
            vec![out("h1", h1), out("h2", h2)],
            None,
        ),
        f(
            "elastic_force",
            "Elastic generalised forces dU/dtheta and dU/de (K22 e for a quadratic energy).",
            &te,
            vec![out("u1", u1), out("u2", u2)],
            None,
        ),
        f(
            "potential",
            "Elastic energy U and gravitational potential V_g (for energy checks).",
            &te,
            vec![out("U", Mat::col(vec![u])), out("V_g", Mat::col(vec![v_grav]))],
            None,
        ),
        f(
            "body_positions",
            "Positions of the lumped bodies, one column per body, in spec order.",
            &te,
            vec![out("r", Mat::new(spec.bodies.len(), m, body_pos).transpose())],
            None,
        ),
        f(
            "m21_pinv",
            "Pseudo-inverse M21+ of M21(theta, 0), eq (48), by an LDLᵀ solve of the normal equations.",
            &th,
            vec![out("M21_pinv", m21_pinv)],
            Some(pinv_guards.clone()),
        ),
        f("r_matrix", "R = M21+ M22 at (theta, 0), eq (56).", &th, vec![out("R", r_mat)], Some(pinv_guards)),
        f(
            "gains",
            "Pole-assignment gains K1, K2 of eq (46) at (theta, 0) in physical time (K22, not K22~), with the spec's Ts and poles folded in.",
            &th,
            vec![out("K1", gain_k1), out("K2", gain_k2.clone())],
            None,
        ),
        f(
            "gains_paper",
            "Pole-assignment gains K1, K2 of eq (46) as printed (with K22~ = K22/k), at (theta, 0).",
            &th,
            vec![out("K1", gain_k1_paper), out("K2", gain_k2)],
            None,
        ),
        f(
            "fast_subsystem",
            "Discrete fast subsystem G, H of eq (34)-(35) at (theta, 0), physical time (K22).",
            &th,
            vec![out("G", gm), out("H", hm)],
            Some(fast_guards),
        ),
        f(
            "fast_subsystem_paper",
            "Discrete fast subsystem G, H of eq (34)-(35) as printed (K22~), at (theta, 0).",
            &th,
            vec![out("G", gm_p), out("H", hm_p)],
            Some(fast_guards_p),
        ),
        f(
            "e_bar_gravity",
            "Quasi-static deflection under gravity alone: e_bar = -K22^-1 g2 at (theta, 0), eq (18) without motion terms.",
            &th,
            vec![out("e_bar", e_bar)],
            Some(eb_guards),
        ),
        f(
            "control_terms",
            "Everything one controller tick reads, in one straight-line function so that shared work is done once: p, J_theta at (theta, e) (eq 13); M21+, the gains K1, K2 (physical) and K1 with K22~ (paper) at (theta, 0) (eq 46-48); M21, K22, g2 and h2(theta, theta_dot, 0, 0) at e = 0 and Jdot_theta theta_dot, the terms of eq (18).",
            &[Input::Theta, Input::E, Input::ThetaDot],
            vec![
                out("p", Mat::col(tip.clone())),
                out("J_theta", j_theta_tick),
                out("M21_pinv", m21_pinv_tick),
                out("K1", gain_k1_tick),
                out("K1_paper", gain_k1_paper_tick),
                out("K2", gain_k2_tick),
                out("M21_0", m21_0.clone()),
                out("M22_0", m22_0.clone()),
                out("K22_0", k22_0.clone()),
                out("g2_0", g2_0.clone()),
                out("h2_0", h2_slow),
                out("Jdot_theta_dot", jdot_td),
            ],
            Some(control_guards),
        ),
    ];
    for f in &mut functions {
        simplify_outputs(&mut g, f);
    }
    let fd = forward_dynamics(&mut g, &functions, n_r, n_f)?;
    functions.push(fd);
    if n_r <= crate::linalg::MAX_ADJUGATE && m == n_r {
        let tick = control_tick(&mut g, &functions, &coords, n_r, n_f, None)?;
        functions.push(tick);
        // The same tick with the spec's settings folded in, when its drivers are constants.
        let omega: Option<Vec<Id>> = spec.actuators.as_ref().and_then(|a| {
            let w: Vec<Id> = a
                .omega
                .iter()
                .filter_map(|e| env.lower(&mut g, e).ok())
                .collect();
            (w.len() == n_r && w.iter().all(|&id| g.as_const(id).is_some())).then_some(w)
        });
        if let Some(omega) = omega {
            let c = &spec.controller;
            let folded = SpecLaw {
                kp: c.kp.clone(),
                ki: c.ki.clone(),
                omega,
                c1: c1.clone(),
                c2: c2.clone(),
                ts,
            };
            let tick = control_tick(&mut g, &functions, &coords, n_r, n_f, Some(&folded))?;
            functions.push(tick);
        }
    }
    for f in &mut functions {
        // A nested sum (sin(a + b + c) beside sin(a + b)) keeps the inner call after one pass
        // (the expansion reads the original sin(a + b)); a second pass removes it.
        let mut new = f.roots();
        for _ in 0..4 {
            let next = crate::trig::expand_angle_sums(&mut g, &new);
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
    }
    check_finite(&g, &functions)?;
    Ok(Model {
        name: spec.name.clone(),
        graph: g,
        coords,
        n_r,
        n_f,
        m,
        functions,
        k,
    })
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
) -> Result<Function, DeriveError> {
    let n_q = n_r + n_f;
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
    Ok(Function {
        name: "forward_dynamics".into(),
        doc: "Forward dynamics q_ddot = (M(q) + diag(shift))^-1 (f - h(q, q_dot) - g(q) - dU/dq), f = [f_theta; f_e], by one LDLᵀ of the shifted mass matrix (the plant; shift = 0 for plain forward dynamics).".into(),
        inputs: vec![
            Input::Theta,
            Input::E,
            Input::ThetaDot,
            Input::EDot,
            Input::FTheta,
            Input::FE,
            Input::ShiftTheta,
            Input::ShiftE,
        ],
        outputs: vec![
            Output {
                name: "theta_ddot".into(),
                mat: qdd.block(0, n_r, 0, 1),
            },
            Output {
                name: "e_ddot".into(),
                mat: qdd.block(n_r, n_q, 0, 1),
            },
        ],
        guards,
        fallible: true,
    })
}

/// The spec's settings, folded into `control_tick_spec`: diagonal K_P and K_I, the drivers'
/// Ω, the pole coefficients `c1 = 1 − 2a + a² + b²` and `c2 = 2 − 2a` (not yet divided by
/// Ts² and Ts) and Ts; physical time (κ = 1), ē of eq (18) with the desired slow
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
) -> Result<Function, DeriveError> {
    let t = |name: &str| output_of(functions, "control_terms", name);
    let (p, jt, pinv) = (t("p"), t("J_theta"), t("M21_pinv"));
    let (m21, m22, k22) = (t("M21_0"), t("M22_0"), t("K22_0"));
    let (g2, h2, jdot) = (t("g2_0"), t("h2_0"), t("Jdot_theta_dot"));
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
            let cst =
                |g: &mut Graph, xs: &[f64]| Mat::col(xs.iter().map(|&v| g.constant(v)).collect());
            let c1: Vec<f64> = l.c1.iter().map(|c| c / (l.ts * l.ts)).collect();
            let c2: Vec<f64> = l.c2.iter().map(|c| c / l.ts).collect();
            (
                Mat::diag(g, &l.kp),
                Mat::diag(g, &l.ki),
                Mat::col(l.omega.clone()),
                cst(g, &c1),
                cst(g, &c2),
                g.constant(1.0),
                g.constant(l.ts),
                g.constant(1.0),
                g.zero(),
            )
        }
    };
    let theta_dot = Mat::col(coords.theta_dot.clone());
    let e = Mat::col(coords.e.clone());

    // Gross motion, eq (13).
    let err = p_d.sub(g, &p);
    let kp_err = kp.mul(g, &err);
    let ki_z = ki.mul(g, &z);
    let u = pd_d.add(g, &kp_err).add(g, &ki_z);
    let (adj, det) = crate::linalg::adjugate(g, &jt);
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
    let v_refg = omega.hadamard(g, &qd_cmd);

    // Quasi-static deflection, eq (18).
    let jtd = jt.mul(g, &theta_dot);
    let rate_err = pd_d.sub(g, &jtd);
    let kp_rate = kp.mul(g, &rate_err);
    let ki_err = ki.mul(g, &err);
    let extra = kp_rate.add(g, &ki_err).scale(g, commanded);
    let accel = pdd_d.sub(g, &jdot).add(g, &extra);
    let qdd = jinv.mul(g, &accel);
    let motion = m21.mul(g, &qdd).add(g, &h2).scale(g, eq18);
    let load = g2.add(g, &motion);
    let mut guards = Vec::new();
    let e_bar = ldlt_solve(g, &k22, &load, "K22(theta, 0)", &mut guards)
        .map_err(DeriveError)?
        .neg(g);
    // The pivots of M21+ (computed in control_terms) stay checked here too.
    let pinv_guards = functions
        .iter()
        .find(|f| f.name == "control_terms")
        .map(|f| f.guards.clone())
        .unwrap_or_default();
    let mut all_guards = pinv_guards;
    all_guards.extend(guards);

    // Vibration, eq (46)-(48).
    let chi2 = e.sub(g, &e_bar);
    let m_chi1 = m22.mul(g, &chi1);
    let m_chi2 = m22.mul(g, &chi2);
    let k_chi1 = k22.mul(g, &chi1).scale(g, kappa);
    let k_chi2 = k22.mul(g, &chi2).scale(g, kappa);
    let k1_chi1 = c1.hadamard(g, &m_chi1).sub(g, &k_chi1);
    let k1_chi2 = c1.hadamard(g, &m_chi2).sub(g, &k_chi2);
    let k2_chi2 = c2.hadamard(g, &m_chi2);
    let w = k1_chi1.add(g, &k2_chi2);
    let pinv_w = pinv.mul(g, &w);
    let v_reff = omega.hadamard(g, &pinv_w);

    // The integrator bound's voltages.
    let jinv_ki_z = jinv.mul(g, &ki_z);
    let vz_held = omega.hadamard(g, &jinv_ki_z);
    let jinv_ki_err = jinv.mul(g, &ki_err).scale(g, ts);
    let vz_step = omega.hadamard(g, &jinv_ki_err);
    let pinv_k1_chi1 = pinv.mul(g, &k1_chi1);
    let vchi_held = omega.hadamard(g, &pinv_k1_chi1);
    let pinv_k1_chi2 = pinv.mul(g, &k1_chi2).scale(g, ts);
    let vchi_step = omega.hadamard(g, &pinv_k1_chi2);

    let out = |name: &str, mat: Mat| Output {
        name: name.to_string(),
        mat,
    };
    let (name, doc) = match folded {
        None => ("control_tick", "One controller tick, straight-line from the model terms to the commands: the gross-motion law of eq (13) with J_theta^-1 = adj/det and the singularity measure, e_bar of eq (18), the vibration law of eq (46)-(48) through M21+, and the voltages the integrator bound needs; every setting read from `x`."),
        Some(_) => ("control_tick_spec", "`control_tick` with the spec's settings folded in (diagonal K_P, K_I, the drivers' Omega, Ts and the poles; physical time; e_bar of eq (18) with the desired slow acceleration): only the reference and the integrator state are read from `x`."),
    };
    Ok(Function {
        name: name.into(),
        doc: doc.into(),
        inputs: vec![Input::Theta, Input::E, Input::ThetaDot, Input::Control],
        outputs: vec![
            out("v_refg", v_refg),
            out("v_reff", v_reff),
            out("err", err),
            out("chi2", chi2),
            out("e_bar", e_bar),
            out("sigma", Mat::col(vec![sigma])),
            out("vz_held", vz_held),
            out("vz_step", vz_step),
            out("vchi_held", vchi_held),
            out("vchi_step", vchi_step),
        ],
        guards: all_guards,
        fallible: true,
    })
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
