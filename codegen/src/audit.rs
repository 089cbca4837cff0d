//! The audit: a spec's printed transcription (`[printed]`) against its first-principles
//! derivation, entry by entry, at many configurations, with a diagnosis of every disagreement.
//!
//! Which printed quantity is compared with what follows the names of the derived outputs
//! (`p`, `J_theta`, `J_e`, `M11`, `M12`, `M21`, `M22`, `K22`, `K22_tilde`, `g1`, `g2`, `R`):
//! - `p`, `J_theta`, `J_e` at e = 0 and e ≠ 0; `M11`, `M12`, `g1` at e = 0 (their e ≠ 0 values
//!   are reported in the diagnosis only); `R` at e = 0.
//! - When the transcription prints `K22`, its rows for e may be the Lagrange rows recombined by
//!   an invertible T(θ): T = K22_printed · K22⁻¹ is recovered at each θ, and `M21`, `M22`, `g2`
//!   are compared with T·M21, T·M22, T·g2. `K22` itself is compared directly.
//! - `X_eqNN` (a number or formula printed in the text, eq NN) against the derived `X` or the
//!   model's definition `X`; bare numbers to their printed precision (half a unit of the last
//!   printed digit; integers below 10 are structural, exact).
//! - `k`, `mu`, `epsilon`: the scale factor k of the spec, 1/k, sqrt(1/k).
//! - Every parameter with a `printed` value (the source's, when the spec uses another): the
//!   values, the scale factor with each, and whether the targets (e.g. a trajectory) are
//!   reachable with each.
//!
//! Symbolic entries match when the relative error stays below the tolerance (1e-6) at every
//! configuration. A mismatch gets a diagnosis where one can be found: dimensionally
//! inconsistent (with a repair by a missing factor when one makes it match), an undefined
//! symbol (with the readings of it that match), a flipped sign, a constant factor, an
//! approximation that drops deflection terms (matches at e = 0 only), or which alternative
//! reading it matches (e.g. a number computed with the printed k).

use std::collections::BTreeMap;

use flebot_model_spec::units::{self, Analysis, Dim, IssueKind};
use flebot_model_spec::{BinOp, Expr, ExprKind, Spec};

use crate::derive::{derive, Model};
use crate::interp::{self, Interpreter, Program};
use crate::ir::{Graph, Id, VarKind};
use crate::lower::{base_env, Bound, Coords, Env};
use crate::printed::Printed;

/// One configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    pub theta: Vec<f64>,
    pub e: Vec<f64>,
}

/// Points the tip must reach (e.g. a desired trajectory), in the base frame, metres.
#[derive(Clone, Debug, PartialEq)]
pub struct Targets {
    pub name: String,
    pub points: Vec<Vec<f64>>,
}

/// What to audit at.
#[derive(Clone, Debug)]
pub struct Options {
    /// Joint configurations; each is evaluated at e = 0 and at `deflections[i]`.
    pub thetas: Vec<Vec<f64>>,
    /// One non-zero deflection per configuration.
    pub deflections: Vec<Vec<f64>>,
    /// Relative tolerance for symbolic entries.
    pub tolerance: f64,
    pub targets: Option<Targets>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Status {
    Match,
    Mismatch,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Match => "match",
            Status::Mismatch => "mismatch",
        }
    }
}

/// One compared entry.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    pub quantity: String,
    /// 1-based, as the paper prints them (1, 1 for a scalar).
    pub row: usize,
    pub col: usize,
    pub status: Status,
    /// At the sample configuration (`None`: the printed entry cannot be evaluated).
    pub printed: Option<f64>,
    pub derived: Option<f64>,
    /// Largest |printed − derived| / max(|printed|, |derived|) over the configurations.
    pub max_rel_error: Option<f64>,
    /// Relative tolerance used for the status.
    pub tolerance: f64,
    /// How the tolerance was chosen.
    pub tolerance_basis: String,
    /// Where it was compared (e = 0, e ≠ 0, constant).
    pub compared_at: String,
    /// What it was compared with.
    pub reference: String,
    /// The sample configuration of `printed` and `derived`.
    pub sample: Config,
    /// The printed entry as transcribed.
    pub expression: String,
    /// Inferred dimension of the printed entry (`None`: unknown or inconsistent).
    pub dimension: Option<String>,
    pub expected_dimension: Option<String>,
    /// The dimensional verdict: consistent and as expected.
    pub dimension_ok: bool,
    /// The diagnosis, one statement per part (`diagnosis` joins them with "; ").
    pub parts: Vec<String>,
    pub diagnosis: String,
}

/// The audit's result.
#[derive(Clone, Debug)]
pub struct Report {
    pub findings: Vec<Finding>,
    pub configs: Vec<Config>,
    pub tolerance: f64,
    /// Printed quantities the audit does not know how to compare.
    pub not_compared: Vec<String>,
    /// Facts found on the way (T at the sample configuration, implied parameter values, ...).
    pub notes: Vec<String>,
    /// `units::check` warnings of the transcription, rendered on one line each.
    pub dimension_warnings: Vec<String>,
}

impl Report {
    pub fn mismatches(&self) -> impl Iterator<Item = &Finding> {
        self.findings
            .iter()
            .filter(|f| f.status == Status::Mismatch)
    }
}

// ---- small dense matrices --------------------------------------------------------------------

#[derive(Clone, Debug, PartialEq)]
struct M {
    rows: usize,
    cols: usize,
    d: Vec<f64>,
}

impl M {
    fn new(rows: usize, cols: usize, d: Vec<f64>) -> M {
        debug_assert_eq!(d.len(), rows * cols);
        M { rows, cols, d }
    }
    fn at(&self, r: usize, c: usize) -> f64 {
        self.d[r * self.cols + c]
    }
    fn t(&self) -> M {
        let mut d = Vec::with_capacity(self.d.len());
        for c in 0..self.cols {
            for r in 0..self.rows {
                d.push(self.at(r, c));
            }
        }
        M::new(self.cols, self.rows, d)
    }
    fn mul(&self, o: &M) -> M {
        let mut d = vec![0.0; self.rows * o.cols];
        for r in 0..self.rows {
            for c in 0..o.cols {
                d[r * o.cols + c] = (0..self.cols).map(|k| self.at(r, k) * o.at(k, c)).sum();
            }
        }
        M::new(self.rows, o.cols, d)
    }
    #[allow(dead_code)]
    fn scale(&self, s: f64) -> M {
        M::new(self.rows, self.cols, self.d.iter().map(|x| x * s).collect())
    }
    fn max_abs(&self) -> f64 {
        self.d.iter().fold(0.0, |a, x| a.max(x.abs()))
    }
    /// Gauss–Jordan with partial pivoting; `None` when singular.
    fn inverse(&self) -> Option<M> {
        let n = self.rows;
        if n != self.cols {
            return None;
        }
        let mut a = self.d.clone();
        let mut inv = vec![0.0; n * n];
        for i in 0..n {
            inv[i * n + i] = 1.0;
        }
        let scale = self.max_abs().max(f64::MIN_POSITIVE);
        for col in 0..n {
            let piv = (col..n).max_by(|&x, &y| {
                a[x * n + col]
                    .abs()
                    .partial_cmp(&a[y * n + col].abs())
                    .unwrap_or(std::cmp::Ordering::Equal)
            })?;
            if a[piv * n + col].abs().partial_cmp(&(1e-13 * scale))
                != Some(std::cmp::Ordering::Greater)
            {
                return None;
            }
            for k in 0..n {
                a.swap(col * n + k, piv * n + k);
                inv.swap(col * n + k, piv * n + k);
            }
            let p = a[col * n + col];
            for k in 0..n {
                a[col * n + k] /= p;
                inv[col * n + k] /= p;
            }
            for r in 0..n {
                if r != col {
                    let f = a[r * n + col];
                    if f != 0.0 {
                        for k in 0..n {
                            a[r * n + k] -= f * a[col * n + k];
                            inv[r * n + k] -= f * inv[col * n + k];
                        }
                    }
                }
            }
        }
        Some(M::new(n, n, inv))
    }
    /// Left pseudo-inverse (AᵀA)⁻¹Aᵀ of a tall matrix, right one Aᵀ(AAᵀ)⁻¹ of a wide one.
    fn pinv(&self) -> Option<M> {
        let at = self.t();
        if self.rows >= self.cols {
            Some(at.mul(self).inverse()?.mul(&at))
        } else {
            Some(at.mul(&self.mul(&at).inverse()?))
        }
    }
}

// ---- evaluation ------------------------------------------------------------------------------

/// The derived quantities of a spec, evaluated by the interpreter.
struct Derived {
    model: Model,
    interp: Interpreter,
    k_prog: Program,
}

impl Derived {
    fn new(spec: &Spec) -> Result<Derived, String> {
        let model = derive(spec, &Default::default()).map_err(|e| format!("model: {e}"))?;
        let interp = Interpreter::new(&model);
        let k_prog = Program::from_roots(
            &model.graph,
            "k",
            &[],
            &[("k".into(), 1, 1, vec![model.k])],
            &[],
        );
        Ok(Derived {
            model,
            interp,
            k_prog,
        })
    }

    fn vars(&self, theta: &[f64], e: &[f64]) -> Vec<f64> {
        let z_r = vec![0.0; self.model.n_r];
        let z_f = vec![0.0; self.model.n_f];
        interp::var_values(&self.model, theta, e, &z_r, &z_f, &|_| None)
    }

    /// Every output of the functions the audit compares, by name.
    fn at(&self, theta: &[f64], e: &[f64]) -> BTreeMap<String, M> {
        let vars = self.vars(theta, e);
        let mut out = BTreeMap::new();
        for f in [
            "tip_position",
            "jacobians",
            "mass_matrix",
            "stiffness",
            "gravity",
            "r_matrix",
        ] {
            let Some(p) = self.interp.program(f) else {
                continue;
            };
            if let Ok(vals) = p.eval(&vars) {
                for v in vals {
                    out.insert(v.name.clone(), M::new(v.rows, v.cols, v.data));
                }
            }
        }
        if let Ok(v) = self.k_prog.eval(&vars) {
            out.insert("k".into(), M::new(1, 1, v[0].data.clone()));
        }
        out
    }
}

/// The model's definitions and a few expressions of the spec with every parameter symbolic, so
/// that they can be evaluated with other parameter values.
struct ParamEval {
    graph: Graph,
    env: Env,
    tip: Vec<Id>,
    scale: Id,
    defaults: BTreeMap<String, f64>,
}

impl ParamEval {
    fn new(spec: &Spec) -> Result<ParamEval, String> {
        let mut graph = Graph::new();
        let coords = Coords::declare(&mut graph, spec);
        let symbolic = spec.parameters.iter().map(|p| p.name.clone()).collect();
        let mut env = base_env(&mut graph, spec, &coords, &symbolic);
        env.bind_all(&mut graph, &spec.definitions);
        let un = |u: crate::lower::Unresolved| format!("cannot lower `{}`", u.0);
        let tip = env.lower_vec(&mut graph, &spec.tip).map_err(un)?;
        let scale = env.lower(&mut graph, &spec.controller.scale).map_err(un)?;
        let defaults = spec
            .parameters
            .iter()
            .map(|p| (p.name.clone(), p.value))
            .collect();
        Ok(ParamEval {
            graph,
            env,
            tip,
            scale,
            defaults,
        })
    }

    fn vars(&self, theta: &[f64], e: &[f64], over: &BTreeMap<String, f64>) -> Vec<f64> {
        self.graph
            .vars()
            .iter()
            .map(|v| match &v.kind {
                VarKind::Joint(i) => theta.get(*i).copied().unwrap_or(0.0),
                VarKind::Deflection(i) => e.get(*i).copied().unwrap_or(0.0),
                VarKind::Param(n) => over
                    .get(n)
                    .or_else(|| self.defaults.get(n))
                    .copied()
                    .unwrap_or(f64::NAN),
                _ => 0.0,
            })
            .collect()
    }

    fn program(&self, ids: Vec<Id>) -> Program {
        let n = ids.len();
        Program::from_roots(&self.graph, "eval", &[], &[("v".into(), n, 1, ids)], &[])
    }

    fn eval(
        &self,
        prog: &Program,
        theta: &[f64],
        e: &[f64],
        over: &BTreeMap<String, f64>,
    ) -> Vec<f64> {
        prog.eval(&self.vars(theta, e, over))
            .map(|v| v[0].data.clone())
            .unwrap_or_default()
    }

    /// A model definition (scalar) as a program.
    fn definition(&self, name: &str) -> Option<Program> {
        match self.env.names.get(name)? {
            Bound::Scalar(id) => Some(self.program(vec![*id])),
            _ => None,
        }
    }
}

// ---- comparison ------------------------------------------------------------------------------

/// One printed value against one derived value.
#[derive(Clone, Copy, Debug)]
struct Pair {
    p: Option<f64>,
    d: f64,
    /// Magnitude of the quantity at this configuration (for the floor below which a value
    /// counts as zero).
    scale: f64,
    at_e: bool,
    cfg: usize,
}

fn floor(scale: f64) -> f64 {
    1e-9 * scale.max(1e-300)
}

fn rel(p: f64, d: f64, scale: f64) -> f64 {
    let den = p.abs().max(d.abs());
    if den <= floor(scale) {
        0.0
    } else {
        (p - d).abs() / den
    }
}

/// How a printed entry is compared: symbolic (relative tolerance) or a printed number (half a
/// unit of its last digit, relative to the printed value).
#[derive(Clone, Copy, Debug)]
struct Tol {
    rel: f64,
    numeric: bool,
}

impl Tol {
    fn agrees(&self, p: f64, d: f64, scale: f64) -> bool {
        if !(p.is_finite() && d.is_finite()) {
            return false;
        }
        if self.numeric {
            (p - d).abs() <= self.rel * p.abs() + floor(scale)
        } else {
            rel(p, d, scale) <= self.rel
        }
    }
}

fn all_agree(pairs: &[Pair], vals: &[Option<f64>], tol: Tol) -> bool {
    !pairs.is_empty()
        && pairs
            .iter()
            .zip(vals)
            .all(|(pr, v)| matches!(v, Some(x) if tol.agrees(*x, pr.d, pr.scale)))
}

fn max_rel(pairs: &[Pair]) -> Option<f64> {
    let mut m: f64 = 0.0;
    for pr in pairs {
        let p = pr.p?;
        if !(p.is_finite() && pr.d.is_finite()) {
            return Some(f64::INFINITY);
        }
        m = m.max(rel(p, pr.d, pr.scale));
    }
    Some(m)
}

/// Significant-digit rendering for messages.
pub fn fmt_num(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if (1e-3..1e5).contains(&a) {
        let digits = (5 - a.log10().floor() as i32).clamp(0, 9) as usize;
        let s = format!("{x:.digits$}");
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        if s == "-0" {
            "0".into()
        } else {
            s
        }
    } else {
        format!("{x:.5e}")
    }
}

/// The precision of the number literals of a printed entry: the largest relative half-unit of
/// the last printed digit (`None`: no number with a precision, i.e. structural 0 and 1 only).
fn printed_precision(e: &Expr, text: &str) -> Option<f64> {
    let mut worst: Option<f64> = None;
    let mut stack = vec![e];
    while let Some(x) = stack.pop() {
        match &x.kind {
            ExprKind::Num(v) => {
                let lit = text.get(x.span.start..x.span.end).unwrap_or("").trim();
                let lit = lit
                    .trim_start_matches(['(', '-', ' '])
                    .trim_end_matches(')');
                let v = v.abs();
                let structural = !lit.contains(['.', 'e', 'E']) && v < 10.0;
                if structural || v == 0.0 {
                    continue;
                }
                let half = half_unit(lit);
                if let Some(h) = half {
                    let r = h / v;
                    worst = Some(worst.map_or(r, |w: f64| w.max(r)));
                }
            }
            ExprKind::Neg(a) | ExprKind::Call(_, a) | ExprKind::Powi(a, _) => stack.push(a),
            ExprKind::Bin(_, a, b) => {
                stack.push(a);
                stack.push(b);
            }
            _ => {}
        }
    }
    worst
}

/// Half a unit of the last digit of a decimal literal: "2.17" → 0.005, "462" → 0.5.
fn half_unit(lit: &str) -> Option<f64> {
    let (mant, exp) = match lit.find(['e', 'E']) {
        Some(i) => (&lit[..i], lit[i + 1..].parse::<i32>().ok()?),
        None => (lit, 0),
    };
    let decimals = mant.find('.').map_or(0, |i| mant.len() - i - 1) as i32;
    Some(0.5 * 10f64.powi(exp - decimals))
}

/// Whether an entry reads any parameter (else it is a printed number, possibly times a
/// function of the coordinates, such as `-657 * C3`).
fn reads_parameters(e: &Expr, spec: &Spec, printed_defs: &BTreeMap<String, &Expr>) -> bool {
    let mut names = Vec::new();
    e.names(&mut names);
    names.iter().any(|(n, _, _)| {
        spec.parameter(n).is_some()
            || printed_defs
                .get(n.as_str())
                .is_some_and(|d| reads_parameters(d, spec, printed_defs))
    })
}

/// A copy of `e` with the subexpression at `target` replaced.
fn replace(e: &Expr, target: flebot_model_spec::Span, with: &dyn Fn(&Expr) -> Expr) -> Expr {
    if e.span == target {
        return with(e);
    }
    let kind = match &e.kind {
        ExprKind::Neg(a) => ExprKind::Neg(Box::new(replace(a, target, with))),
        ExprKind::Call(f, a) => ExprKind::Call(*f, Box::new(replace(a, target, with))),
        ExprKind::Powi(a, n) => ExprKind::Powi(Box::new(replace(a, target, with)), *n),
        ExprKind::Bin(op, a, b) => ExprKind::Bin(
            *op,
            Box::new(replace(a, target, with)),
            Box::new(replace(b, target, with)),
        ),
        k => k.clone(),
    };
    Expr { kind, span: e.span }
}

/// Per-entry context shared by the comparisons.
struct Cx<'a> {
    spec: &'a Spec,
    opts: &'a Options,
    printed: Printed,
    dims: Analysis,
    /// Per configuration: derived outputs at (θ, 0) and (θ, e).
    d0: Vec<BTreeMap<String, M>>,
    d1: Vec<BTreeMap<String, M>>,
    /// Per configuration: printed quantities at (θ, 0) and (θ, e).
    p0: Vec<BTreeMap<String, Vec<Option<f64>>>>,
    p1: Vec<BTreeMap<String, Vec<Option<f64>>>>,
    params: ParamEval,
    /// The Appendix's K22 evaluated with a parameter set to the value the printed k implies:
    /// (parameter, value, per configuration at e = 0 the entries).
    implied_k22: Vec<ImpliedK22>,
    findings: Vec<Finding>,
    notes: Vec<String>,
}

/// (parameter, value, per configuration at e = 0 the entries of the Appendix's K22).
type ImpliedK22 = (String, f64, Vec<Vec<Option<f64>>>);
/// The alternative readings of an entry (row, col) at the given pairs.
type AltsFn = dyn Fn(&Cx, usize, usize, &[Pair]) -> Vec<Alt>;

/// The derived side of one compared quantity: per configuration, the matrix to compare with.
struct Side {
    at0: Vec<Option<M>>,
    at1: Option<Vec<Option<M>>>,
    reference: String,
}

/// An alternative reading of a mismatching entry: a label and the values at the same pairs.
struct Alt {
    label: String,
    vals: Vec<Option<f64>>,
}

impl Cx<'_> {
    fn n(&self) -> usize {
        self.opts.thetas.len()
    }
    fn cfg(&self, i: usize, at_e: bool) -> Config {
        Config {
            theta: self.opts.thetas[i].clone(),
            e: if at_e {
                self.opts.deflections[i].clone()
            } else {
                vec![0.0; self.spec.n_f()]
            },
        }
    }

    fn quantity(&self, name: &str) -> Option<&flebot_model_spec::Definition> {
        self.spec
            .printed
            .as_ref()?
            .quantities
            .iter()
            .find(|q| q.name == name)
    }

    fn printed_matrix(&self, name: &str, cfg: usize, at_e: bool) -> Option<M> {
        let q = self.quantity(name)?;
        let (r, c) = q.value.shape();
        let v = if at_e { &self.p1 } else { &self.p0 }[cfg].get(name)?;
        let d: Option<Vec<f64>> = v.iter().copied().collect();
        Some(M::new(r, c, d?))
    }

    /// Evaluate an expression of the printed scope at every configuration (e = 0, then e ≠ 0).
    fn eval_printed_expr(&mut self, e: &Expr) -> Option<(Vec<f64>, Vec<f64>)> {
        let id = self.printed.env.lower(&mut self.printed.graph, e).ok()?;
        let prog = Program::from_roots(
            &self.printed.graph,
            "alt",
            &[],
            &[("alt".into(), 1, 1, vec![id])],
            &[],
        );
        let mut z = Vec::new();
        let mut w = Vec::new();
        let zero = vec![0.0; self.spec.n_f()];
        for i in 0..self.n() {
            let th = &self.opts.thetas[i];
            let v0 = self.printed.var_values(th, &zero, &[], &[]);
            let v1 = self
                .printed
                .var_values(th, &self.opts.deflections[i], &[], &[]);
            z.push(prog.eval(&v0).ok()?[0].data[0]);
            w.push(prog.eval(&v1).ok()?[0].data[0]);
        }
        Some((z, w))
    }

    fn expected_dim(&self, name: &str, r: usize, c: usize) -> Option<Dim> {
        let q = units::coordinate_dims(self.spec);
        let n_r = self.spec.n_r();
        let energy = Dim::J;
        // An inertia is an energy per (rate)^2: J s^2 / (q_i q_j).
        let inertia = energy.mul(Dim::S.powi(2));
        Some(match name {
            "p" => Dim::M,
            "J_theta" => Dim::M.div(q[c]),
            "J_e" => Dim::M.div(q[n_r + c]),
            "M11" => inertia.div(q[r]).div(q[c]),
            "M12" => inertia.div(q[r]).div(q[n_r + c]),
            "M21" => inertia.div(q[n_r + r]).div(q[c]),
            "M22" => inertia.div(q[n_r + r]).div(q[n_r + c]),
            "K22" => energy.div(q[n_r + r]).div(q[n_r + c]),
            "K22_tilde" => Dim::ONE,
            "g1" => energy.div(q[r]),
            "g2" => energy.div(q[n_r + r]),
            "R" => q[r].div(q[n_r + c]),
            _ => return None,
        })
    }

    /// Compare a printed matrix quantity with the derived side, entry by entry.
    #[allow(clippy::too_many_arguments)]
    fn compare(
        &mut self,
        name: &str,
        side: &Side,
        status_e0_only: bool,
        numeric_ok: bool,
        repair_search: bool,
        dim_name: Option<&str>,
        alts: &AltsFn,
        extra: &dyn Fn(&Cx, usize, usize, Status) -> Option<String>,
    ) {
        let Some(q) = self.quantity(name).cloned() else {
            return;
        };
        let (rows, cols) = q.value.shape();
        let text = self.spec.source.text.clone();
        let printed_defs_owned: Vec<(String, Expr)> = self
            .spec
            .printed
            .as_ref()
            .map(|p| {
                p.definitions
                    .iter()
                    .filter_map(|d| match &d.value {
                        flebot_model_spec::Value::Scalar(e) => Some((d.name.clone(), e.clone())),
                        _ => None,
                    })
                    .collect()
            })
            .unwrap_or_default();
        let printed_defs: BTreeMap<String, &Expr> = printed_defs_owned
            .iter()
            .map(|(n, e)| (n.clone(), e))
            .collect();
        let entries: Vec<Expr> = q.value.entries().into_iter().cloned().collect();
        for r in 0..rows {
            for c in 0..cols {
                let idx = r * cols + c;
                let expr = &entries[idx];
                let expr_text = text
                    .get(expr.span.start..expr.span.end)
                    .unwrap_or("")
                    .to_string();
                let numeric = numeric_ok && !reads_parameters(expr, self.spec, &printed_defs);
                let tol = if numeric {
                    match printed_precision(expr, &text) {
                        Some(p) => Tol {
                            rel: p,
                            numeric: true,
                        },
                        None => Tol {
                            rel: self.opts.tolerance,
                            numeric: false,
                        },
                    }
                } else {
                    Tol {
                        rel: self.opts.tolerance,
                        numeric: false,
                    }
                };
                // The pairs, at e = 0 and (when the side has them) at e ≠ 0.
                let mut pairs = Vec::new();
                for i in 0..self.n() {
                    for at_e in [false, true] {
                        let m = if at_e {
                            match &side.at1 {
                                Some(v) => v[i].as_ref(),
                                None => continue,
                            }
                        } else {
                            side.at0[i].as_ref()
                        };
                        let Some(m) = m else { continue };
                        let pv = if at_e { &self.p1 } else { &self.p0 }[i]
                            .get(name)
                            .and_then(|v| v[idx]);
                        pairs.push(Pair {
                            p: pv,
                            d: m.at(r, c),
                            scale: m.max_abs(),
                            at_e,
                            cfg: i,
                        });
                    }
                }
                let status_pairs: Vec<Pair> = pairs
                    .iter()
                    .copied()
                    .filter(|p| !(status_e0_only && p.at_e))
                    .collect();
                let has_e = side.at1.is_some();
                let sample_at_e = has_e && !status_e0_only;
                let sample = pairs
                    .iter()
                    .find(|p| p.cfg == 0 && p.at_e == sample_at_e)
                    .copied();
                let unresolved = self
                    .spec
                    .printed
                    .as_ref()
                    .map(|p| {
                        p.undefined
                            .iter()
                            .filter(|(_, s)| expr.span.start <= s.start && s.end <= expr.span.end)
                            .map(|(n, _)| n.clone())
                            .collect::<Vec<_>>()
                    })
                    .unwrap_or_default();

                let ok = status_pairs
                    .iter()
                    .all(|p| matches!(p.p, Some(x) if tol.agrees(x, p.d, p.scale)))
                    && !status_pairs.is_empty();
                let status = if ok { Status::Match } else { Status::Mismatch };
                let mut diag: Vec<String> = Vec::new();

                // Dimensions.
                let (dimension, expected, dim_ok) = if numeric {
                    (
                        Some("1 (a printed number, unit implied)".to_string()),
                        None,
                        true,
                    )
                } else {
                    let ed = self
                        .dims
                        .printed_quantities
                        .get(name)
                        .and_then(|v| v.get(idx))
                        .cloned();
                    let exp = dim_name.and_then(|n| self.expected_dim(n, r, c));
                    let mut ok = true;
                    if let Some(ed) = &ed {
                        for is in &ed.issues {
                            ok = false;
                            let snippet = text.get(is.span.start..is.span.end).unwrap_or("");
                            diag.push(format!(
                                "dimensionally inconsistent: {} (at `{snippet}`)",
                                is.message
                            ));
                        }
                        if let (Some(d), Some(x)) = (ed.dim, exp) {
                            if ed.issues.is_empty() && !d.compatible(x) {
                                ok = false;
                                diag.push(format!(
                                    "dimension {} where {} is expected",
                                    d.describe(),
                                    x.describe()
                                ));
                            }
                        }
                    }
                    (
                        ed.and_then(|e| e.dim).map(|d| d.to_string()),
                        exp.map(|d| d.to_string()),
                        ok,
                    )
                };

                if !unresolved.is_empty() {
                    for u in &unresolved {
                        diag.push(format!(
                            "undefined symbol `{u}`: the transcription defines it nowhere, so the entry cannot be evaluated as printed"
                        ));
                        let readings = self.readings(u, expr, &pairs, tol);
                        diag.extend(readings);
                    }
                } else if status == Status::Mismatch {
                    diag.extend(self.diagnose(&status_pairs, &pairs, tol, status_e0_only));
                    if let Some(ed) = self
                        .dims
                        .printed_quantities
                        .get(name)
                        .and_then(|v| v.get(idx))
                        .cloned()
                    {
                        for is in &ed.issues {
                            if let IssueKind::Sum { left, right } = &is.kind {
                                diag.extend(self.repairs(expr, &text, *left, *right, &pairs, tol));
                            }
                        }
                    }
                    let repaired_by_dims = diag.iter().any(|d| d.starts_with("the repair "));
                    let alternatives = alts(self, r, c, &status_pairs);
                    let mut matched = Vec::new();
                    let mut unmatched = Vec::new();
                    for a in &alternatives {
                        let sample_v = a.vals.first().copied().flatten();
                        let shown =
                            format!("{} (= {})", a.label, sample_v.map_or("?".into(), fmt_num));
                        if printed_agrees(&status_pairs, &a.vals, tol) {
                            matched.push(shown);
                        } else {
                            unmatched.push(shown);
                        }
                    }
                    if !numeric && repair_search && !repaired_by_dims && matched.is_empty() {
                        match self.edit_repairs(expr, &text, &status_pairs, tol, true) {
                            Some(found) => diag.push(format!(
                                "{found} matches the derivation at every configuration: a slip of the transcript"
                            )),
                            None => diag.push(
                                "no single or double slip (a flipped sign, a symbol one character off) explains it"
                                    .into(),
                            ),
                        }
                    }
                    if !matched.is_empty() {
                        diag.push(format!(
                            "the printed value agrees with {}",
                            matched.join(", ")
                        ));
                    }
                    if !unmatched.is_empty() {
                        diag.push(format!("not with {}", unmatched.join(", ")));
                    }
                } else if status_e0_only {
                    // Matched at e = 0: say what happens at e ≠ 0.
                    let e_pairs: Vec<Pair> = pairs.iter().copied().filter(|p| p.at_e).collect();
                    if !e_pairs.is_empty() {
                        let m = max_rel(&e_pairs).unwrap_or(f64::INFINITY);
                        if e_pairs
                            .iter()
                            .all(|p| matches!(p.p, Some(x) if tol.agrees(x, p.d, p.scale)))
                        {
                            diag.push("compared at e = 0; it also matches at e ≠ 0".into());
                        } else {
                            diag.push(format!(
                                "compared at e = 0; at |e| ≤ 2 cm it differs by up to {} (relative): the printed form is exact only at e = 0 (deflection terms dropped or different)",
                                fmt_num(m)
                            ));
                            if let Some(found) = self.edit_repairs(expr, &text, &pairs, tol, false)
                            {
                                diag.push(format!(
                                    "{found} makes it exact at e ≠ 0 as well: a slip of the transcript"
                                ));
                            }
                        }
                    }
                }
                if let Some(x) = extra(self, r, c, status) {
                    diag.push(x);
                }

                let compared_at = match (side.at1.is_some(), status_e0_only) {
                    (false, _) => format!("e = 0 ({} configurations)", self.n()),
                    (true, false) => {
                        format!("e = 0 and |e| ≤ 2 cm ({} configurations each)", self.n())
                    }
                    (true, true) => format!(
                        "e = 0 ({} configurations; e ≠ 0 reported in the diagnosis)",
                        self.n()
                    ),
                };
                let tolerance_basis = if tol.numeric {
                    format!(
                        "printed precision: half a unit of the last printed digit, relative {}",
                        fmt_num(tol.rel)
                    )
                } else {
                    format!("symbolic: relative {}", fmt_num(tol.rel))
                };
                let s_cfg = sample.map_or(0, |s| s.cfg);
                self.findings.push(Finding {
                    quantity: name.to_string(),
                    row: r + 1,
                    col: c + 1,
                    status,
                    printed: sample.and_then(|s| s.p),
                    derived: sample.map(|s| s.d),
                    max_rel_error: max_rel(&status_pairs),
                    tolerance: tol.rel,
                    tolerance_basis,
                    compared_at,
                    reference: side.reference.clone(),
                    sample: self.cfg(s_cfg, sample_at_e),
                    expression: expr_text,
                    dimension,
                    expected_dimension: expected,
                    dimension_ok: dim_ok,
                    diagnosis: diag.join("; "),
                    parts: diag,
                });
            }
        }
    }

    /// Diagnose a mismatch from the values alone.
    fn diagnose(
        &self,
        status_pairs: &[Pair],
        all: &[Pair],
        tol: Tol,
        e0_only: bool,
    ) -> Vec<String> {
        let mut out = Vec::new();
        let t = tol.rel.max(1e-9);
        let sp: Vec<(f64, f64, f64)> = status_pairs
            .iter()
            .filter_map(|p| p.p.map(|x| (x, p.d, p.scale)))
            .collect();
        if sp.is_empty() {
            return out;
        }
        let zero = |x: f64, s: f64| x.abs() <= floor(s) * 1e3;
        let d_zero = sp.iter().all(|&(_, d, s)| zero(d, s));
        let p_zero = sp.iter().all(|&(p, _, s)| zero(p, s));
        if d_zero && !p_zero {
            out.push("the derivation gives 0 here; the printed entry is not 0".into());
            return out;
        }
        if p_zero && !d_zero {
            out.push("printed 0, but the derived entry is not 0".into());
            return out;
        }
        // Sign flipped.
        if sp.iter().all(|&(p, d, s)| rel(p, -d, s) <= t) {
            out.push("sign flipped: printed ≈ −derived at every configuration".into());
            return out;
        }
        // A constant factor.
        let ratios: Vec<f64> = sp
            .iter()
            .filter(|&&(p, d, s)| !zero(p, s) && !zero(d, s))
            .map(|&(p, d, _)| p / d)
            .collect();
        let zeros_agree = sp.iter().all(|&(p, d, s)| zero(p, s) == zero(d, s));
        if zeros_agree && ratios.len() >= 2 {
            let r0 = ratios[0];
            if ratios.iter().all(|r| (r - r0).abs() <= t * r0.abs()) {
                let name = self.name_factor(r0);
                out.push(format!(
                    "a constant factor: printed / derived = {}{} at every configuration",
                    fmt_num(r0),
                    name.map(|n| format!(" ({n})")).unwrap_or_default()
                ));
                return out;
            }
        }
        // An approximation that drops deflection terms.
        if !e0_only {
            let e0: Vec<&Pair> = all.iter().filter(|p| !p.at_e).collect();
            let e1: Vec<&Pair> = all.iter().filter(|p| p.at_e).collect();
            let ok = |v: &[&Pair]| {
                v.iter()
                    .all(|p| matches!(p.p, Some(x) if tol.agrees(x, p.d, p.scale)))
            };
            if !e0.is_empty() && !e1.is_empty() && ok(&e0) && !ok(&e1) {
                let m = e1
                    .iter()
                    .filter_map(|p| p.p.map(|x| rel(x, p.d, p.scale)))
                    .fold(0.0, f64::max);
                out.push(format!(
                    "matches at e = 0 but not at e ≠ 0 (up to {} relative at |e| ≤ 2 cm): an approximation that drops or garbles deflection terms",
                    fmt_num(m)
                ));
                return out;
            }
        }
        let m = sp.iter().map(|&(p, d, s)| rel(p, d, s)).fold(0.0, f64::max);
        let (p, d, _) = sp[0];
        out.push(format!(
            "differs (up to {} relative; e.g. {} printed against {} derived) with no sign flip, constant factor or e = 0 agreement",
            fmt_num(m),
            fmt_num(p),
            fmt_num(d)
        ));
        out
    }

    /// A name for a constant factor: a small rational, or a parameter power.
    fn name_factor(&self, r: f64) -> Option<String> {
        for den in 1..=4i32 {
            for num in -8..=8i32 {
                if num == 0 {
                    continue;
                }
                let q = num as f64 / den as f64;
                if (r - q).abs() <= 1e-9 * r.abs() {
                    return Some(if den == 1 {
                        format!("{num}")
                    } else {
                        format!("{num}/{den}")
                    });
                }
            }
        }
        for p in &self.spec.parameters {
            for k in [1, -1, 2, -2] {
                if (r - p.value.powi(k)).abs() <= 1e-9 * r.abs() {
                    return Some(if k == 1 {
                        p.name.clone()
                    } else {
                        format!("{}^{k}", p.name)
                    });
                }
            }
        }
        // Simple functions of the model's constant definitions.
        let zero = vec![0.0; self.spec.n_f()];
        for d in &self.spec.definitions {
            if d.depends_on_coordinates {
                continue;
            }
            let Some(prog) = self.params.definition(&d.name) else {
                continue;
            };
            let Some(v) = self
                .params
                .eval(&prog, &self.opts.thetas[0], &zero, &BTreeMap::new())
                .first()
                .copied()
            else {
                continue;
            };
            let n = &d.name;
            let forms = [
                (v, n.clone()),
                (1.0 / v, format!("1/{n}")),
                (1.0 - v, format!("1 - {n}")),
                (1.0 + v, format!("1 + {n}")),
                (1.0 / (1.0 - v), format!("1/(1 - {n})")),
                (1.0 / (1.0 + v), format!("1/(1 + {n})")),
            ];
            for (x, label) in forms {
                if x.is_finite() && (r - x).abs() <= 1e-9 * r.abs() {
                    return Some(label);
                }
            }
        }
        None
    }

    /// Readings of an undefined symbol that make the entry match: every bound name within one
    /// edit of it.
    fn readings(&mut self, u: &str, expr: &Expr, pairs: &[Pair], tol: Tol) -> Vec<String> {
        let mut cands: Vec<String> = self
            .printed
            .env
            .names
            .iter()
            .filter(|(n, b)| {
                matches!(b, Bound::Scalar(_)) && flebot_model_spec::diag::levenshtein(n, u) == 1
            })
            .map(|(n, _)| n.clone())
            .collect();
        cands.sort();
        let mut good = Vec::new();
        let mut bad = Vec::new();
        for c in &cands {
            if !self.printed.alias(u, c) {
                continue;
            }
            let vals = self.eval_printed_expr(expr);
            self.printed.env.names.remove(u);
            let Some((z, w)) = vals else { continue };
            let v: Vec<Option<f64>> = pairs
                .iter()
                .map(|p| Some(if p.at_e { w[p.cfg] } else { z[p.cfg] }))
                .collect();
            if all_agree(pairs, &v, tol) {
                good.push(c.clone());
            } else {
                bad.push(c.clone());
            }
        }
        let mut out = Vec::new();
        if !good.is_empty() {
            out.push(format!(
                "reading `{u}` as {} matches the derivation at every configuration (e = 0 and e ≠ 0): most likely a scanning error",
                good.iter().map(|g| format!("`{g}`")).collect::<Vec<_>>().join(" or ")
            ));
        }
        if !bad.is_empty() {
            out.push(format!(
                "the readings {} do not",
                bad.iter()
                    .map(|g| format!("`{g}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        out
    }

    /// Repairs of a sum of unlike dimensions by a missing parameter factor on one operand.
    fn repairs(
        &mut self,
        expr: &Expr,
        text: &str,
        left: (flebot_model_spec::Span, Dim),
        right: (flebot_model_spec::Span, Dim),
        pairs: &[Pair],
        tol: Tol,
    ) -> Vec<String> {
        let mut tries: Vec<(flebot_model_spec::Span, String, i32)> = Vec::new();
        let params: Vec<(String, Dim)> = self
            .dims
            .parameters
            .iter()
            .filter_map(|(n, d)| d.map(|d| (n.clone(), d)))
            .collect();
        for ((span, d), (_, other)) in [(right, left), (left, right)] {
            let need = other.div(d);
            for (n, pd) in &params {
                for k in [1, -1, 2, -2] {
                    if pd.powi(k).compatible(need) && pd.powi(k).without_rad() == need.without_rad()
                    {
                        tries.push((span, n.clone(), k));
                    }
                }
            }
        }
        let mut good = Vec::new();
        for (span, p, k) in tries {
            let pe = Expr {
                kind: ExprKind::Name(p.clone()),
                span,
            };
            let factor = if k.abs() == 1 {
                pe
            } else {
                Expr {
                    kind: ExprKind::Powi(Box::new(pe), 2),
                    span,
                }
            };
            let op = if k > 0 { BinOp::Mul } else { BinOp::Div };
            let new = replace(expr, span, &|x| Expr {
                kind: ExprKind::Bin(op, Box::new(x.clone()), Box::new(factor.clone())),
                span: x.span,
            });
            let Some((z, w)) = self.eval_printed_expr(&new) else {
                continue;
            };
            let v: Vec<Option<f64>> = pairs
                .iter()
                .map(|pr| Some(if pr.at_e { w[pr.cfg] } else { z[pr.cfg] }))
                .collect();
            if all_agree(pairs, &v, tol) {
                let operand = text.get(span.start..span.end).unwrap_or("?");
                let f = if k.abs() == 1 {
                    p.clone()
                } else {
                    format!("pow({p}, 2)")
                };
                let fixed = if k > 0 {
                    format!("{f} * {operand}")
                } else {
                    format!("{operand} / {f}")
                };
                good.push(format!("`{operand}` → `{fixed}`"));
            }
        }
        if good.is_empty() {
            vec!["no single missing parameter factor repairs it".into()]
        } else {
            vec![format!(
                "the repair {} makes it dimensionally consistent and matches the derivation: a factor lost in the transcript",
                good.join(" or ")
            )]
        }
    }
}

/// One small edit of a printed entry: the kind of slip a scanner makes.
#[derive(Clone, Debug, PartialEq)]
enum Edit {
    /// `a + b` ↔ `a - b` (the node's span).
    Flip(flebot_model_spec::Span),
    /// `-a` → `a`.
    DropNeg(flebot_model_spec::Span),
    /// A name replaced by another one.
    Rename(flebot_model_spec::Span, String),
}

impl Edit {
    fn span(&self) -> flebot_model_spec::Span {
        match self {
            Edit::Flip(s) | Edit::DropNeg(s) | Edit::Rename(s, _) => *s,
        }
    }
}

fn apply_edits(e: &Expr, edits: &[&Edit]) -> Expr {
    let kind = match &e.kind {
        ExprKind::Bin(op, a, b) => {
            let flip = edits.iter().any(|x| **x == Edit::Flip(e.span));
            let op = match (op, flip) {
                (BinOp::Add, true) => BinOp::Sub,
                (BinOp::Sub, true) => BinOp::Add,
                (o, _) => *o,
            };
            ExprKind::Bin(
                op,
                Box::new(apply_edits(a, edits)),
                Box::new(apply_edits(b, edits)),
            )
        }
        ExprKind::Neg(a) => {
            if edits.iter().any(|x| **x == Edit::DropNeg(e.span)) {
                return apply_edits(a, edits);
            }
            ExprKind::Neg(Box::new(apply_edits(a, edits)))
        }
        ExprKind::Call(f, a) => ExprKind::Call(*f, Box::new(apply_edits(a, edits))),
        ExprKind::Powi(a, n) => ExprKind::Powi(Box::new(apply_edits(a, edits)), *n),
        ExprKind::Name(n) => {
            match edits.iter().find_map(|x| match x {
                Edit::Rename(s, to) if *s == e.span => Some(to.clone()),
                _ => None,
            }) {
                Some(to) => ExprKind::Name(to),
                None => ExprKind::Name(n.clone()),
            }
        }
        k => k.clone(),
    };
    Expr { kind, span: e.span }
}

/// The text of an entry with edits applied (spliced into the transcribed text).
fn edited_text(e: &Expr, text: &str, edits: &[&Edit]) -> String {
    let base = e.span.start;
    let mut out = text.get(e.span.start..e.span.end).unwrap_or("").to_string();
    let mut splices: Vec<(usize, usize, String)> = Vec::new();
    fn walk(x: &Expr, text: &str, edits: &[&Edit], sp: &mut Vec<(usize, usize, String)>) {
        match &x.kind {
            ExprKind::Bin(op, a, b) => {
                if edits.iter().any(|y| **y == Edit::Flip(x.span)) {
                    let gap = text.get(a.span.end..b.span.start).unwrap_or("");
                    let ch = if *op == BinOp::Add { '+' } else { '-' };
                    if let Some(i) = gap.find(ch) {
                        let to = if ch == '+' { "-" } else { "+" };
                        sp.push((a.span.end + i, a.span.end + i + 1, to.into()));
                    }
                }
                walk(a, text, edits, sp);
                walk(b, text, edits, sp);
            }
            ExprKind::Neg(a) => {
                if edits.iter().any(|y| **y == Edit::DropNeg(x.span)) {
                    let head = text.get(x.span.start..a.span.start).unwrap_or("");
                    if let Some(i) = head.find('-') {
                        sp.push((x.span.start + i, x.span.start + i + 1, String::new()));
                    }
                }
                walk(a, text, edits, sp);
            }
            ExprKind::Call(_, a) | ExprKind::Powi(a, _) => walk(a, text, edits, sp),
            ExprKind::Name(_) => {
                if let Some(to) = edits.iter().find_map(|y| match y {
                    Edit::Rename(s, to) if *s == x.span => Some(to.clone()),
                    _ => None,
                }) {
                    // The span may include parentheses around the name.
                    let t = text.get(x.span.start..x.span.end).unwrap_or("");
                    let lead = t.len() - t.trim_start_matches(['(', ' ']).len();
                    let trail = t.len() - t.trim_end_matches([')', ' ']).len();
                    sp.push((x.span.start + lead, x.span.end - trail, to));
                }
            }
            _ => {}
        }
    }
    walk(e, text, edits, &mut splices);
    splices.sort_by_key(|s| std::cmp::Reverse(s.0));
    for (a, b, to) in splices {
        if a >= base && b >= a && b - base <= out.len() {
            out.replace_range(a - base..b - base, &to);
        }
    }
    out
}

impl Cx<'_> {
    /// The candidate slips of an entry: every ± flipped, every unary minus dropped, every name
    /// replaced by a bound name one character off with the same dimension.
    fn candidate_edits(&self, e: &Expr) -> Vec<Edit> {
        let mut out = Vec::new();
        let scope = &self.dims.printed_scope;
        let mut stack = vec![e];
        while let Some(x) = stack.pop() {
            match &x.kind {
                ExprKind::Bin(op, a, b) => {
                    if matches!(op, BinOp::Add | BinOp::Sub) {
                        out.push(Edit::Flip(x.span));
                    }
                    stack.push(a);
                    stack.push(b);
                }
                ExprKind::Neg(a) => {
                    out.push(Edit::DropNeg(x.span));
                    stack.push(a);
                }
                ExprKind::Call(_, a) | ExprKind::Powi(a, _) => stack.push(a),
                ExprKind::Name(n) => {
                    let dim = scope
                        .names
                        .get(n)
                        .and_then(|en| en.dims.first().copied().flatten());
                    let mut cands: Vec<&String> = scope
                        .names
                        .iter()
                        .filter(|(c, en)| {
                            !en.vector
                                && flebot_model_spec::diag::levenshtein(n, c) == 1
                                && matches!(
                                    self.printed.env.names.get(c.as_str()),
                                    Some(Bound::Scalar(_))
                                )
                                && match (dim, en.dims.first().copied().flatten()) {
                                    (Some(a), Some(b)) => a.compatible(b),
                                    _ => false,
                                }
                        })
                        .map(|(c, _)| c)
                        .collect();
                    cands.sort();
                    for c in cands {
                        out.push(Edit::Rename(x.span, c.clone()));
                    }
                }
                _ => {}
            }
        }
        out.sort_by_key(|ed| (ed.span(), format!("{ed:?}")));
        out
    }

    /// Search single (then, when `pairs_too`, double) slips that make the entry match at every
    /// pair. Returns "the repair `old` → `new`" (the first few found), or `None`.
    fn edit_repairs(
        &mut self,
        expr: &Expr,
        text: &str,
        pairs: &[Pair],
        tol: Tol,
        pairs_too: bool,
    ) -> Option<String> {
        let edits = self.candidate_edits(expr);
        let matches = |cx: &mut Cx, set: &[&Edit]| -> bool {
            let new = apply_edits(expr, set);
            let Some((z, w)) = cx.eval_printed_expr(&new) else {
                return false;
            };
            let v: Vec<Option<f64>> = pairs
                .iter()
                .map(|pr| Some(if pr.at_e { w[pr.cfg] } else { z[pr.cfg] }))
                .collect();
            all_agree(pairs, &v, tol)
        };
        let mut found: Vec<String> = Vec::new();
        for ed in &edits {
            if matches(self, &[ed]) {
                found.push(edited_text(expr, text, &[ed]));
            }
        }
        if found.is_empty() && pairs_too {
            'outer: for i in 0..edits.len() {
                for j in i + 1..edits.len() {
                    if edits[i].span() == edits[j].span() {
                        continue;
                    }
                    if matches(self, &[&edits[i], &edits[j]]) {
                        found.push(edited_text(expr, text, &[&edits[i], &edits[j]]));
                        if found.len() >= 3 {
                            break 'outer;
                        }
                    }
                }
            }
        }
        found.dedup();
        if found.is_empty() {
            return None;
        }
        let old = text.get(expr.span.start..expr.span.end).unwrap_or("");
        Some(format!(
            "the repair `{old}` → {}",
            found
                .iter()
                .map(|f| format!("`{f}`"))
                .collect::<Vec<_>>()
                .join(" or ")
        ))
    }
}

/// Whether the printed values agree with an alternative reading at every pair (to the same
/// tolerance: a printed number to its printed precision).
fn printed_agrees(pairs: &[Pair], vals: &[Option<f64>], tol: Tol) -> bool {
    !pairs.is_empty()
        && pairs.iter().zip(vals).all(|(pr, v)| match (pr.p, v) {
            (Some(p), Some(v)) => tol.agrees(p, *v, pr.scale.max(v.abs())),
            _ => false,
        })
}

/// Reachability of a set of target points by the tip at e = 0: per point, the distance from the
/// closest tip position (a grid over the joint angles, refined by Levenberg–Marquardt).
fn reach_gaps(
    pe: &ParamEval,
    over: &BTreeMap<String, f64>,
    n_r: usize,
    n_f: usize,
    targets: &[Vec<f64>],
) -> Vec<f64> {
    let prog = pe.program(pe.tip.clone());
    let zero = vec![0.0; n_f];
    let tip = |th: &[f64]| pe.eval(&prog, th, &zero, over);
    let steps: usize = if n_r <= 3 { 16 } else { 6 };
    let mut grid: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
    let total = steps.pow(n_r as u32);
    for k in 0..total {
        let mut th = Vec::with_capacity(n_r);
        let mut rest = k;
        for _ in 0..n_r {
            let i = rest % steps;
            rest /= steps;
            th.push(
                -std::f64::consts::PI
                    + (i as f64 + 0.5) * 2.0 * std::f64::consts::PI / steps as f64,
            );
        }
        let p = tip(&th);
        grid.push((th, p));
    }
    let dist2 = |p: &[f64], t: &[f64]| p.iter().zip(t).map(|(a, b)| (a - b) * (a - b)).sum::<f64>();
    targets
        .iter()
        .map(|t| {
            let mut best = grid
                .iter()
                .min_by(|a, b| {
                    dist2(&a.1, t)
                        .partial_cmp(&dist2(&b.1, t))
                        .unwrap_or(std::cmp::Ordering::Equal)
                })
                .map(|g| g.0.clone())
                .unwrap_or_else(|| vec![0.0; n_r]);
            let mut f = dist2(&tip(&best), t);
            let mut lambda = 1e-3;
            for _ in 0..200 {
                let p = tip(&best);
                let m = p.len();
                let res: Vec<f64> = p.iter().zip(t).map(|(a, b)| a - b).collect();
                let mut jac = vec![0.0; m * n_r];
                for j in 0..n_r {
                    let h = 1e-6;
                    let mut a = best.clone();
                    a[j] += h;
                    let mut b = best.clone();
                    b[j] -= h;
                    let (pa, pb) = (tip(&a), tip(&b));
                    for i in 0..m {
                        jac[i * n_r + j] = (pa[i] - pb[i]) / (2.0 * h);
                    }
                }
                let jm = M::new(m, n_r, jac);
                let jt = jm.t();
                let mut a = jt.mul(&jm);
                for i in 0..n_r {
                    a.d[i * n_r + i] += lambda * (1.0 + a.d[i * n_r + i]);
                }
                let g = jt.mul(&M::new(m, 1, res));
                let Some(inv) = a.inverse() else { break };
                let step = inv.mul(&g);
                let cand: Vec<f64> = best.iter().zip(&step.d).map(|(x, s)| x - s).collect();
                let fc = dist2(&tip(&cand), t);
                if fc < f {
                    let done = f - fc < 1e-30;
                    best = cand;
                    f = fc;
                    lambda = (lambda * 0.3).max(1e-12);
                    if done {
                        break;
                    }
                } else {
                    lambda *= 10.0;
                    if lambda > 1e8 {
                        break;
                    }
                }
            }
            f.sqrt()
        })
        .collect()
}

/// Audit a spec's printed transcription.
pub fn audit(spec: &Spec, opts: &Options) -> Result<Report, String> {
    if spec.printed.is_none() {
        return Err(format!(
            "{}: the spec has no [printed] section",
            spec.source.name
        ));
    }
    if opts.thetas.is_empty() || opts.thetas.len() != opts.deflections.len() {
        return Err("the audit needs configurations, one deflection per configuration".into());
    }
    let derived = Derived::new(spec)?;
    let mut printed = Printed::new(spec).ok_or("no [printed] section")?;
    let names: Vec<String> = printed
        .quantity_names()
        .into_iter()
        .map(String::from)
        .collect();
    let zero = vec![0.0; spec.n_f()];
    let mut d0 = Vec::new();
    let mut d1 = Vec::new();
    let mut p0 = Vec::new();
    let mut p1 = Vec::new();
    for (th, e) in opts.thetas.iter().zip(&opts.deflections) {
        d0.push(derived.at(th, &zero));
        d1.push(derived.at(th, e));
        let mut a = BTreeMap::new();
        let mut b = BTreeMap::new();
        for n in &names {
            if let Some(v) = printed.eval_f64(n, th, &zero) {
                a.insert(
                    n.clone(),
                    v.entries.iter().map(|x| x.as_ref().ok().copied()).collect(),
                );
            }
            if let Some(v) = printed.eval_f64(n, th, e) {
                b.insert(
                    n.clone(),
                    v.entries.iter().map(|x| x.as_ref().ok().copied()).collect(),
                );
            }
        }
        p0.push(a);
        p1.push(b);
    }
    let params = ParamEval::new(spec)?;
    let dims = units::analyse(spec);
    let dimension_warnings = units::check(spec)
        .into_iter()
        .filter(|d| d.severity == flebot_model_spec::Severity::Warning)
        .map(|d| format!("{}:{}:{}: {}", d.file, d.line, d.column, d.message))
        .collect();
    let mut cx = Cx {
        spec,
        opts,
        printed,
        dims,
        d0,
        d1,
        p0,
        p1,
        params,
        implied_k22: Vec::new(),
        findings: Vec::new(),
        notes: Vec::new(),
    };
    // The Appendix's K22 with each parameter value that reproduces the printed k.
    if let (Some(kp), true) = (
        cx.p0[0].get("k").and_then(|v| v[0]),
        cx.quantity("K22").is_some(),
    ) {
        for (name, value) in implied_parameters(&cx, kp) {
            let mut s2 = spec.clone();
            if let Some(p) = s2.parameters.iter_mut().find(|p| p.name == name) {
                p.value = value;
            }
            let Some(mut pr) = Printed::new(&s2) else {
                continue;
            };
            let vals = opts
                .thetas
                .iter()
                .map(|th| {
                    pr.eval_f64("K22", th, &zero)
                        .map(|v| v.entries.iter().map(|x| x.as_ref().ok().copied()).collect())
                        .unwrap_or_default()
                })
                .collect();
            cx.implied_k22.push((name, value, vals));
        }
    }

    parameter_findings(&mut cx);

    let n = cx.n();
    let get = |v: &[BTreeMap<String, M>], name: &str| -> Vec<Option<M>> {
        v.iter().map(|m| m.get(name).cloned()).collect()
    };
    let direct = |cx: &Cx, name: &str, with_e: bool| Side {
        at0: get(&cx.d0, name),
        at1: with_e.then(|| get(&cx.d1, name)),
        reference: format!("derived {name}"),
    };
    // T = K22_printed · K22⁻¹ per configuration (e = 0), when the transcription prints K22.
    let t_mats: Vec<Option<M>> = (0..n)
        .map(|i| {
            let kp = cx.printed_matrix("K22", i, false)?;
            let kd = cx.d0[i].get("K22")?;
            Some(kp.mul(&kd.inverse()?))
        })
        .collect();
    let have_t = t_mats.iter().all(Option::is_some) && cx.quantity("K22").is_some();
    if have_t {
        if let Some(t) = &t_mats[0] {
            cx.notes.push(format!(
                "T = K22_printed · K22⁻¹ at the sample configuration (theta = {:?}): {}",
                cx.opts.thetas[0],
                fmt_matrix(t)
            ));
        }
    }
    let t_side = |cx: &Cx, name: &str| -> Side {
        Side {
            at0: (0..n)
                .map(|i| Some(t_mats[i].as_ref()?.mul(cx.d0[i].get(name)?)))
                .collect(),
            at1: None,
            reference: format!(
                "T·{name}, T = K22_printed · K22⁻¹ (the paper's recombined rows for e)"
            ),
        }
    };
    let none_alts = |_: &Cx, _: usize, _: usize, _: &[Pair]| -> Vec<Alt> { Vec::new() };
    let no_extra = |_: &Cx, _: usize, _: usize, _: Status| -> Option<String> { None };

    for name in names.clone() {
        match name.as_str() {
            "p" | "J_theta" | "J_e" => {
                let s = direct(&cx, &name, true);
                cx.compare(
                    &name,
                    &s,
                    false,
                    false,
                    true,
                    Some(&name),
                    &none_alts,
                    &no_extra,
                );
            }
            "M11" | "M12" | "g1" => {
                let s = direct(&cx, &name, true);
                cx.compare(
                    &name,
                    &s,
                    true,
                    false,
                    true,
                    Some(&name),
                    &none_alts,
                    &no_extra,
                );
            }
            "M21" | "M22" | "g2" if have_t => {
                let s = t_side(&cx, &name);
                let nm = name.clone();
                // Whether the direct comparison would match too.
                let extra = move |cx: &Cx, r: usize, c: usize, _: Status| -> Option<String> {
                    let q = cx.quantity(&nm)?;
                    let cols = q.value.shape().1;
                    let agree = (0..cx.n()).all(|i| {
                        let p = cx.p0[i].get(&nm).and_then(|v| v[r * cols + c]);
                        let d = cx.d0[i].get(&nm).map(|m| (m.at(r, c), m.max_abs()));
                        matches!((p, d), (Some(p), Some((d, s))) if rel(p, d, s) <= cx.opts.tolerance)
                    });
                    Some(if agree {
                        format!(
                            "equal to the derived {nm} entry itself, too (T's row is trivial here)"
                        )
                    } else {
                        format!("differs from the derived (symmetric) {nm} entry itself, as the recombined form does")
                    })
                };
                cx.compare(
                    &name,
                    &s,
                    false,
                    false,
                    true,
                    Some(&name),
                    &none_alts,
                    &extra,
                );
            }
            "K22" if have_t => {
                let s = direct(&cx, &name, false);
                let extra = |_: &Cx, _: usize, _: usize, st: Status| -> Option<String> {
                    (st == Status::Mismatch).then(|| {
                        "the Appendix prints K22 in a non-symmetric form (upper triangular), its rows for e recombined by T = K22_printed · K22⁻¹ (the T·M22 and T·g2 comparisons test that reading)".to_string()
                    })
                };
                cx.compare(
                    &name,
                    &s,
                    false,
                    false,
                    false,
                    Some(&name),
                    &none_alts,
                    &extra,
                );
            }
            "M21" | "M22" | "g2" | "K22" | "K22_tilde" => {
                let s = direct(&cx, &name, false);
                cx.compare(
                    &name,
                    &s,
                    false,
                    false,
                    true,
                    Some(&name),
                    &none_alts,
                    &no_extra,
                );
            }
            "R" => {
                let s = direct(&cx, &name, false);
                let t2 = t_mats.clone();
                let alts = move |cx: &Cx, r: usize, c: usize, pairs: &[Pair]| -> Vec<Alt> {
                    r_alternatives(cx, &t2, r, c, pairs)
                };
                cx.compare(&name, &s, false, false, true, Some(&name), &alts, &no_extra);
            }
            "k" | "mu" | "epsilon" => scale_finding(&mut cx, &name),
            other => {
                let Some(base) = eq_base(other) else {
                    cx.notes.push(format!(
                        "printed `{other}` is not compared (no derived quantity of that name)"
                    ));
                    continue;
                };
                if cx.d0[0].contains_key(base) {
                    let s = direct(&cx, base, false);
                    let (b, nm) = (base.to_string(), other.to_string());
                    let alts = move |cx: &Cx, r: usize, c: usize, pairs: &[Pair]| -> Vec<Alt> {
                        number_alternatives(cx, &b, &nm, r, c, pairs)
                    };
                    let dn = if base == "K22" || base == "K22_tilde" {
                        None
                    } else {
                        Some(base)
                    };
                    cx.compare(other, &s, false, true, true, dn, &alts, &no_extra);
                } else if let Some(prog) = cx.params.definition(base) {
                    // A model definition (a function of θ at most).
                    let at0: Vec<Option<M>> = (0..n)
                        .map(|i| {
                            let v =
                                cx.params
                                    .eval(&prog, &cx.opts.thetas[i], &zero, &BTreeMap::new());
                            v.first().map(|x| M::new(1, 1, vec![*x]))
                        })
                        .collect();
                    let s = Side {
                        at0,
                        at1: None,
                        reference: format!("the model's definition {base}"),
                    };
                    let nm = other.to_string();
                    let bs = base.to_string();
                    cx.compare(&nm, &s, false, true, true, None, &none_alts, &no_extra);
                    // Expected dimension: the definition's.
                    if let (Some(f), Some(d)) = (
                        cx.findings.last_mut(),
                        cx.dims.definitions.get(&bs).and_then(|v| v[0].dim),
                    ) {
                        f.expected_dimension = Some(d.to_string());
                        if let Some(pd) = cx.dims.printed_quantities.get(&nm).and_then(|v| v[0].dim)
                        {
                            if !pd.compatible(d) {
                                f.dimension_ok = false;
                            }
                        }
                    }
                } else {
                    cx.notes.push(format!("printed `{other}` is not compared (no derived quantity or definition `{base}`)"));
                }
            }
        }
    }
    let not_compared = cx
        .notes
        .iter()
        .filter(|n| n.contains("is not compared"))
        .cloned()
        .collect();
    Ok(Report {
        findings: cx.findings,
        configs: opts
            .thetas
            .iter()
            .zip(&opts.deflections)
            .map(|(t, e)| Config {
                theta: t.clone(),
                e: e.clone(),
            })
            .collect(),
        tolerance: opts.tolerance,
        not_compared,
        notes: cx
            .notes
            .into_iter()
            .filter(|n| !n.contains("is not compared"))
            .collect(),
        dimension_warnings,
    })
}

/// `K22_eq54` → `K22`, `D8_eq56` → `D8`.
fn eq_base(name: &str) -> Option<&str> {
    let i = name.rfind("_eq")?;
    let digits = &name[i + 3..];
    (!digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit())).then_some(&name[..i])
}

fn fmt_matrix(m: &M) -> String {
    let rows: Vec<String> = (0..m.rows)
        .map(|r| {
            let v: Vec<String> = (0..m.cols).map(|c| fmt_num(m.at(r, c))).collect();
            format!("[{}]", v.join(", "))
        })
        .collect();
    format!("[{}]", rows.join(", "))
}

/// Alternatives for an entry of R: computed from the printed matrices, or in the paper's form.
fn r_alternatives(cx: &Cx, t: &[Option<M>], r: usize, c: usize, pairs: &[Pair]) -> Vec<Alt> {
    let mut a = Vec::new();
    let val = |f: &dyn Fn(usize) -> Option<M>| -> Vec<Option<f64>> {
        pairs.iter().map(|p| f(p.cfg).map(|m| m.at(r, c))).collect()
    };
    if cx.quantity("M12").is_some() && cx.quantity("M22").is_some() {
        a.push(Alt {
            label: "R from the printed M12 and M22, (M12ᵀ)⁺·M22".into(),
            vals: val(&|i| {
                let m12 = cx.printed_matrix("M12", i, false)?;
                let m22 = cx.printed_matrix("M22", i, false)?;
                Some(m12.t().pinv()?.mul(&m22))
            }),
        });
    }
    if t.iter().all(Option::is_some) {
        a.push(Alt {
            label: "M21⁺·(T·M22), the paper-form M22 with the derived M21".into(),
            vals: val(&|i| {
                let m21 = cx.d0[i].get("M21")?;
                let m22 = cx.d0[i].get("M22")?;
                Some(m21.pinv()?.mul(&t[i].as_ref()?.mul(m22)))
            }),
        });
        a.push(Alt {
            label: "(T·M21)⁺·(T·M22), every row for e in the paper's form".into(),
            vals: val(&|i| {
                let ti = t[i].as_ref()?;
                let m21 = ti.mul(cx.d0[i].get("M21")?);
                let m22 = ti.mul(cx.d0[i].get("M22")?);
                Some(m21.pinv()?.mul(&m22))
            }),
        });
    }
    a
}

/// Alternatives for a printed number of `X_eqNN`: the transcription's own symbolic X, and the
/// values computed with the printed k.
fn number_alternatives(
    cx: &Cx,
    base: &str,
    name: &str,
    r: usize,
    c: usize,
    pairs: &[Pair],
) -> Vec<Alt> {
    let mut a = Vec::new();
    let pk = cx.p0[0].get("k").and_then(|v| v[0]);
    let dk = |i: usize| cx.d0[i].get("k").map(|m| m.d[0]);
    let printed_at = |q: &str, i: usize| -> Option<f64> {
        let cols = cx.quantity(q)?.value.shape().1;
        cx.p0[i].get(q)?.get(r * cols + c).copied().flatten()
    };
    let vals = |f: &dyn Fn(usize) -> Option<f64>| -> Vec<Option<f64>> {
        pairs.iter().map(|p| f(p.cfg)).collect()
    };
    match base {
        "K22" => {
            if cx.quantity("K22").is_some() {
                a.push(Alt {
                    label: "the Appendix's symbolic K22 evaluated".into(),
                    vals: vals(&|i| printed_at("K22", i)),
                });
            }
            for (n, v, k22) in &cx.implied_k22 {
                let cols = cx.quantity("K22").map_or(0, |q| q.value.shape().1);
                a.push(Alt {
                    label: format!(
                        "the Appendix's K22 with {n} = {} (the value the printed k implies)",
                        fmt_num(*v)
                    ),
                    vals: vals(&|i| k22.get(i)?.get(r * cols + c).copied().flatten()),
                });
            }
        }
        "K22_tilde" => {
            if let Some(k) = pk {
                a.push(Alt {
                    label: format!("the derived K22 / printed k = {}", fmt_num(k)),
                    vals: vals(&|i| Some(cx.d0[i].get("K22")?.at(r, c) / k)),
                });
            }
            if cx.quantity("K22").is_some() {
                a.push(Alt {
                    label: "the Appendix's K22 / derived k".into(),
                    vals: vals(&|i| Some(printed_at("K22", i)? / dk(i)?)),
                });
                if let Some(k) = pk {
                    a.push(Alt {
                        label: "the Appendix's K22 / printed k".into(),
                        vals: vals(&|i| Some(printed_at("K22", i)? / k)),
                    });
                }
            }
            let eq54 = cx
                .spec
                .printed
                .as_ref()
                .and_then(|p| {
                    p.quantities
                        .iter()
                        .find(|q| q.name != name && eq_base(&q.name) == Some("K22"))
                })
                .map(|q| q.name.clone());
            if let (Some(q54), Some(k)) = (eq54, pk) {
                a.push(Alt {
                    label: format!("{q54} / printed k"),
                    vals: vals(&|i| Some(printed_at(&q54, i)? / k)),
                });
            }
        }
        _ => {}
    }
    a
}

/// The printed k, mu, epsilon against the spec's scale factor.
fn scale_finding(cx: &mut Cx, name: &str) {
    let Some(q) = cx.quantity(name).cloned() else {
        return;
    };
    let text = cx.spec.source.text.clone();
    let e = q.value.entries()[0].clone();
    let expr_text = text.get(e.span.start..e.span.end).unwrap_or("").to_string();
    let Some(printed) = cx.p0[0].get(name).and_then(|v| v[0]) else {
        return;
    };
    let Some(k) = cx.d0[0].get("k").map(|m| m.d[0]) else {
        return;
    };
    let pk = cx.p0[0].get("k").and_then(|v| v[0]);
    let pmu = cx.p0[0].get("mu").and_then(|v| v[0]);
    let (derived, reference, mut alts): (f64, &str, Vec<(String, f64)>) = match name {
        "k" => (k, "k (controller.scale)", vec![]),
        "mu" => (
            1.0 / k,
            "1 / k",
            pk.map(|p| vec![("1 / printed k".to_string(), 1.0 / p)])
                .unwrap_or_default(),
        ),
        _ => (
            (1.0 / k).sqrt(),
            "sqrt(1 / k)",
            [
                pmu.map(|m| ("sqrt(printed mu)".to_string(), m.sqrt())),
                pk.map(|p| ("sqrt(1 / printed k)".to_string(), (1.0 / p).sqrt())),
            ]
            .into_iter()
            .flatten()
            .collect(),
        ),
    };
    let tol = printed_precision(&e, &text).unwrap_or(cx.opts.tolerance);
    let t = Tol {
        rel: tol,
        numeric: true,
    };
    let ok = t.agrees(printed, derived, derived.abs());
    let mut diag = Vec::new();
    if !ok {
        diag.push(format!(
            "derived {reference} = {}{}, printed {} differs by {} relative, beyond its printed precision",
            fmt_num(derived),
            if name == "k" { String::new() } else { format!(" with k = {}", fmt_num(k)) },
            fmt_num(printed),
            fmt_num(rel(printed, derived, derived.abs()))
        ));
        let matched: Vec<String> = alts
            .drain(..)
            .filter(|(_, v)| t.agrees(printed, *v, v.abs()))
            .map(|(l, v)| format!("{l} (= {})", fmt_num(v)))
            .collect();
        if !matched.is_empty() {
            diag.push(format!("consistent with {}", matched.join(" and ")));
        }
        if name == "k" {
            for (n, v) in implied_parameters(cx, printed) {
                let p = cx.spec.parameter(&n);
                diag.push(format!(
                    "k = {} needs {n} = {} {} (the spec: {})",
                    fmt_num(printed),
                    fmt_num(v),
                    p.and_then(|p| p.unit.clone()).unwrap_or_default(),
                    p.map_or("?".into(), |p| fmt_num(p.value))
                ));
            }
        }
    }
    cx.findings.push(Finding {
        quantity: name.to_string(),
        row: 1,
        col: 1,
        status: if ok { Status::Match } else { Status::Mismatch },
        printed: Some(printed),
        derived: Some(derived),
        max_rel_error: Some(rel(printed, derived, derived.abs())),
        tolerance: tol,
        tolerance_basis: format!(
            "printed precision: half a unit of the last printed digit, relative {}",
            fmt_num(tol)
        ),
        compared_at: "constant".into(),
        reference: reference.into(),
        sample: cx.cfg(0, false),
        expression: expr_text,
        dimension: Some("1 (a printed number, unit implied)".into()),
        expected_dimension: None,
        dimension_ok: true,
        diagnosis: diag.join("; "),
        parts: diag,
    });
}

/// Which single parameter value reproduces a printed scale factor k: (name, value).
fn implied_parameters(cx: &Cx, k_printed: f64) -> Vec<(String, f64)> {
    let pe = &cx.params;
    let prog = pe.program(vec![pe.scale]);
    let th = cx.opts.thetas[0].clone();
    let zero = vec![0.0; cx.spec.n_f()];
    let k_of = |name: &str, v: f64| -> f64 {
        let mut over = BTreeMap::new();
        over.insert(name.to_string(), v);
        pe.eval(&prog, &th, &zero, &over)
            .first()
            .copied()
            .unwrap_or(f64::NAN)
    };
    let mut out = Vec::new();
    for p in &cx.spec.parameters {
        let k0 = k_of(&p.name, p.value);
        let k1 = k_of(&p.name, p.value * 1.01);
        if !(k0.is_finite() && k1.is_finite())
            || (k1 - k0).abs() <= 1e-12 * k0.abs()
            || p.value == 0.0
        {
            continue;
        }
        // Secant on log k against log v.
        let (mut x0, mut x1) = (p.value.ln(), (p.value * 1.01).ln());
        let f = |x: f64| k_of(&p.name, x.exp()).ln() - k_printed.ln();
        let (mut f0, mut f1) = (f(x0), f(x1));
        for _ in 0..60 {
            if (f1 - f0).abs() < 1e-300 {
                break;
            }
            let x2 = x1 - f1 * (x1 - x0) / (f1 - f0);
            x0 = x1;
            f0 = f1;
            x1 = x2;
            f1 = f(x1);
            if f1.abs() < 1e-13 {
                break;
            }
        }
        if f1.abs() < 1e-9 {
            out.push((p.name.clone(), x1.exp()));
        }
    }
    out
}

/// Parameters whose printed value differs from the one the spec uses.
fn parameter_findings(cx: &mut Cx) {
    let params: Vec<flebot_model_spec::Parameter> = cx
        .spec
        .parameters
        .iter()
        .filter(|p| p.printed.is_some())
        .cloned()
        .collect();
    let text = cx.spec.source.text.clone();
    for p in params {
        let printed = p.printed.unwrap_or(f64::NAN);
        // Precision of the printed literal.
        let lit = find_printed_literal(&text, &p).unwrap_or_default();
        let tol = half_unit(&lit).map_or(cx.opts.tolerance, |h| h / printed.abs());
        let t = Tol {
            rel: tol,
            numeric: true,
        };
        let ok = t.agrees(printed, p.value, p.value.abs());
        let mut diag = Vec::new();
        let unit = p.unit.clone().unwrap_or_default();
        // The scale factor with either value.
        let prog = cx.params.program(vec![cx.params.scale]);
        let zero = vec![0.0; cx.spec.n_f()];
        let th = cx.opts.thetas[0].clone();
        let k_with = |v: f64| {
            let mut over = BTreeMap::new();
            over.insert(p.name.clone(), v);
            cx.params
                .eval(&prog, &th, &zero, &over)
                .first()
                .copied()
                .unwrap_or(f64::NAN)
        };
        let (k_p, k_v) = (k_with(printed), k_with(p.value));
        if (k_p - k_v).abs() > 1e-12 * k_v.abs() {
            let pk = cx.p0[0].get("k").and_then(|v| v[0]);
            diag.push(format!(
                "the scale factor k is {} with {} = {} {unit} and {} with {}{}",
                fmt_num(k_p),
                p.name,
                fmt_num(printed),
                fmt_num(k_v),
                fmt_num(p.value),
                pk.map(|k| format!(" (the paper prints k = {})", fmt_num(k)))
                    .unwrap_or_default()
            ));
        }
        if let Some(tg) = &cx.opts.targets {
            let (n_r, n_f) = (cx.spec.n_r(), cx.spec.n_f());
            let gaps = |v: f64| {
                let mut over = BTreeMap::new();
                over.insert(p.name.clone(), v);
                reach_gaps(&cx.params, &over, n_r, n_f, &tg.points)
            };
            let reach_tol = 1e-6;
            let gp = gaps(printed);
            let gv = gaps(p.value);
            let unreach_p = gp.iter().filter(|g| **g > reach_tol).count();
            let unreach_v = gv.iter().filter(|g| **g > reach_tol).count();
            let maxg = gp.iter().fold(0.0f64, |a, b| a.max(*b));
            let ming = gp.iter().fold(f64::INFINITY, |a, b| a.min(*b));
            if gp != gv || unreach_p > 0 {
                diag.push(format!(
                    "with {} = {} {unit} the tip cannot reach {} of the {} points of {} (it misses them by {} to {} m, the first point by {} m)",
                    p.name,
                    fmt_num(printed),
                    unreach_p,
                    gp.len(),
                    tg.name,
                    fmt_num(ming),
                    fmt_num(maxg),
                    fmt_num(gp[0]),
                ));
                diag.push(format!(
                    "with {} = {} {unit} {}",
                    p.name,
                    fmt_num(p.value),
                    if unreach_v == 0 {
                        "every point is reachable".to_string()
                    } else {
                        format!("{unreach_v} points are still unreachable")
                    }
                ));
                // The smallest value that reaches every point, between the two.
                if unreach_p > 0 && unreach_v == 0 {
                    let (mut lo, mut hi) = (printed, p.value);
                    for _ in 0..14 {
                        let mid = 0.5 * (lo + hi);
                        if gaps(mid).iter().all(|g| *g <= reach_tol) {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    diag.push(format!(
                        "reaching every point needs {} ≥ {} {unit} (bisection)",
                        p.name,
                        fmt_num(0.5 * (lo + hi))
                    ));
                }
            }
        }
        if let Some(note) = &p.note {
            diag.push(format!("the spec's note: {note}"));
        }
        cx.findings.push(Finding {
            quantity: p.name.clone(),
            row: 1,
            col: 1,
            status: if ok { Status::Match } else { Status::Mismatch },
            printed: Some(printed),
            derived: Some(p.value),
            max_rel_error: Some(rel(printed, p.value, p.value.abs())),
            tolerance: tol,
            tolerance_basis: format!(
                "printed precision: half a unit of the last printed digit, relative {}",
                fmt_num(tol)
            ),
            compared_at: format!(
                "parameter value{}",
                p.source
                    .as_ref()
                    .map(|s| format!(" (spec source: {s})"))
                    .unwrap_or_default()
            ),
            reference: "the value the spec uses".into(),
            sample: cx.cfg(0, false),
            expression: lit,
            dimension: cx
                .dims
                .parameters
                .get(&p.name)
                .copied()
                .flatten()
                .map(|d| d.to_string()),
            expected_dimension: None,
            dimension_ok: true,
            diagnosis: diag.join("; "),
            parts: diag,
        });
    }
}

/// The text of a parameter's `printed = ...` literal.
fn find_printed_literal(text: &str, p: &flebot_model_spec::Parameter) -> Option<String> {
    let line_end = text[p.span.start..]
        .find('\n')
        .map_or(text.len(), |i| p.span.start + i);
    let line = &text[p.span.start..line_end];
    let i = line.find("printed")?;
    let rest = line[i + "printed".len()..]
        .trim_start()
        .strip_prefix('=')?
        .trim_start();
    let lit: String = rest
        .chars()
        .take_while(|c| c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '-' | '+' | '_'))
        .collect();
    (!lit.is_empty()).then_some(lit)
}
