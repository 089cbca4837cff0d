//! `flebot eval`: the model quantities at one configuration.
//!
//! This file is long: every quantity `eval` prints, from the generated module (one macro) and
//! from the interpreter, with the designs it derives from them (the paper's poles, the full
//! law's, the observed law's filter) side by side, so that the two paths stay one list.

use nalgebra::DMatrix;

pub mod pose;

/// The full law's design by general `DMatrix` algorithms: the test oracle of
/// `flebot_runtime::fast`, which `flebot eval` prints `poles_achieved_full` from.
#[path = "../tests/oracles/full_law.rs"]
mod full_law_oracle;
use nalgebra::{SMatrix, SVector};

/// One quantity: a row-major matrix (a vector when `vector`), or a scalar (1×1, `scalar`).
#[derive(Clone, Debug, PartialEq)]
pub struct Quantity {
    pub name: String,
    pub rows: usize,
    pub cols: usize,
    pub data: Vec<f64>,
    pub kind: Kind,
    /// Why the value is missing (e.g. a singular matrix): `data` is empty then.
    pub error: Option<String>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Scalar,
    Vector,
    Matrix,
}

impl Quantity {
    pub fn matrix<const R: usize, const C: usize>(name: &str, m: &SMatrix<f64, R, C>) -> Quantity {
        let mut data = Vec::with_capacity(R * C);
        for r in 0..R {
            for c in 0..C {
                data.push(m[(r, c)]);
            }
        }
        Quantity {
            name: name.into(),
            rows: R,
            cols: C,
            data,
            kind: Kind::Matrix,
            error: None,
        }
    }
    pub fn vector<const R: usize>(name: &str, v: &SVector<f64, R>) -> Quantity {
        Quantity {
            name: name.into(),
            rows: R,
            cols: 1,
            data: v.iter().copied().collect(),
            kind: Kind::Vector,
            error: None,
        }
    }
    pub fn scalar(name: &str, x: f64) -> Quantity {
        Quantity {
            name: name.into(),
            rows: 1,
            cols: 1,
            data: vec![x],
            kind: Kind::Scalar,
            error: None,
        }
    }
    pub fn missing(name: &str, why: String) -> Quantity {
        Quantity {
            name: name.into(),
            rows: 0,
            cols: 0,
            data: vec![],
            kind: Kind::Matrix,
            error: Some(why),
        }
    }
    pub fn at(&self, r: usize, c: usize) -> f64 {
        self.data[r * self.cols + c]
    }

    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::Value;
        if self.error.is_some() {
            return Value::Null;
        }
        match self.kind {
            Kind::Scalar => num(self.data[0]),
            Kind::Vector => Value::Array(self.data.iter().map(|x| num(*x)).collect()),
            Kind::Matrix => Value::Array(
                (0..self.rows)
                    .map(|r| Value::Array((0..self.cols).map(|c| num(self.at(r, c))).collect()))
                    .collect(),
            ),
        }
    }
}

fn num(x: f64) -> serde_json::Value {
    serde_json::Number::from_f64(x)
        .map(serde_json::Value::Number)
        .unwrap_or(serde_json::Value::Null)
}

/// The configuration to evaluate at (radians, metres, SI).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct State {
    pub theta: Vec<f64>,
    pub e: Vec<f64>,
    pub theta_dot: Vec<f64>,
    pub e_dot: Vec<f64>,
}

/// The keys of `flebot eval --json`, in order.
pub const KEYS: [&str; 26] = [
    "p",
    "J_theta",
    "J_e",
    "M11",
    "M12",
    "M21",
    "M22",
    "K22",
    "K22_tilde",
    "g1",
    "g2",
    "h1",
    "h2",
    "R",
    "K1",
    "K2",
    "G",
    "H",
    "e_bar_gravity",
    "k",
    "mu",
    "epsilon",
    "poles_designed",
    "poles_achieved",
    "poles_achieved_full",
    "poles_observer",
];

pub(crate) fn dm(q: &Quantity) -> nalgebra::DMatrix<f64> {
    nalgebra::DMatrix::from_row_slice(q.rows, q.cols, &q.data)
}

/// Eigenvalues of a real square matrix as an n×2 quantity of [re, im] rows, sorted by
/// increasing real part, then decreasing imaginary part (deterministic).
fn eigen_pairs(name: &str, a: nalgebra::DMatrix<f64>) -> Quantity {
    // nalgebra's eigenvalue iteration does not terminate on NaN or infinite entries.
    if !a.iter().all(|x| x.is_finite()) {
        return Quantity::missing(name, "the closed-loop matrix is not finite here".into());
    }
    // nalgebra's Schur decomposition indexes out of bounds on a 0×0 matrix (a rigid arm).
    let ev = if a.nrows() == 0 {
        nalgebra::DVector::<nalgebra::Complex<f64>>::zeros(0)
    } else {
        a.complex_eigenvalues()
    };
    let mut pairs: Vec<(f64, f64)> = ev.iter().map(|z| (z.re, z.im)).collect();
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then(y.1.total_cmp(&x.1)));
    let data = pairs.iter().flat_map(|(r, i)| [*r, *i]).collect();
    Quantity {
        name: name.into(),
        rows: pairs.len(),
        cols: 2,
        data,
        kind: Kind::Matrix,
        error: None,
    }
}

/// `poles_designed` (eigenvalues of G − H K) and `poles_achieved` (of G − H M21 M21⁺ K, the
/// loop the law closes when n_f > n_r), from the quantities G, H, K1, K2 already evaluated and
/// M21(θ, 0), M21⁺(θ, 0).
pub fn poles(
    qs: &[Quantity],
    m21_0: Option<&Quantity>,
    m21_pinv: Option<&Quantity>,
) -> Vec<Quantity> {
    let get = |n: &str| qs.iter().find(|q| q.name == n && q.error.is_none());
    let (Some(g), Some(h), Some(k1), Some(k2), Some(m21), Some(pinv)) = (
        get("G"),
        get("H"),
        get("K1"),
        get("K2"),
        m21_0.filter(|q| q.error.is_none()),
        m21_pinv.filter(|q| q.error.is_none()),
    ) else {
        let why = "G, H, K1, K2 or M21+ unavailable at this configuration".to_string();
        return vec![
            Quantity::missing("poles_designed", why.clone()),
            Quantity::missing("poles_achieved", why),
        ];
    };
    let (g, h) = (dm(g), dm(h));
    let nf = k1.rows;
    let mut k = nalgebra::DMatrix::zeros(nf, 2 * nf);
    k.view_mut((0, 0), (nf, nf)).copy_from(&dm(k1));
    k.view_mut((0, nf), (nf, nf)).copy_from(&dm(k2));
    let designed = &g - &h * &k;
    let proj = dm(m21) * dm(pinv);
    let achieved = &g - &h * proj * &k;
    vec![
        eigen_pairs("poles_designed", designed),
        eigen_pairs("poles_achieved", achieved),
    ]
}

/// `poles_achieved_full`: the eigenvalues of `A_d − B_d K` for the full law's gain K at the
/// default radius, on the exact ZOH model, both by the tests' oracle of the full law
/// (`tests/oracles/full_law.rs`: a matrix exponential and a Kronecker-product Stein solve,
/// none of `flebot_runtime::fast`'s code), so that the figure `flebot eval` prints is an
/// independent check of the controller's own design.
/// The poles do not depend on the weights Ω (only the gain does).
pub fn poles_full(
    m22: &DMatrix<f64>,
    k22: &DMatrix<f64>,
    m21: &DMatrix<f64>,
    ts: f64,
    omega: &[f64],
) -> Quantity {
    let name = "poles_achieved_full";
    if m22.nrows() == 0 {
        // A rigid arm: no fast subsystem, no poles (nalgebra's LU of a 0 × 0 system panics).
        return eigen_pairs(name, DMatrix::zeros(0, 0));
    }
    let radius = flebot_runtime::controller::DEFAULT_FULL_RADIUS;
    let Some((ad, bd)) = full_law_oracle::full_law_zoh(m22, k22, m21, ts) else {
        return Quantity::missing(name, "M22(theta, 0) is singular or not finite here".into());
    };
    match full_law_oracle::full_law_gain(&ad, &bd, omega, radius) {
        Some(k) => eigen_pairs(name, &ad - &bd * k),
        None => Quantity::missing(
            name,
            "no finite gain: a deflection mode the joints cannot excite here".into(),
        ),
    }
}

/// `poles_observer` (issue 29): the poles of the observed full law's stationary Kalman
/// filter at this configuration, the eigenvalues of its error dynamics `(I − K H) A_d` on the
/// exact ZOH model (`H = [0 I]`: the strain gauges read `χ2`), with the default noise model
/// of `flebot_runtime::observer::ObserverSettings::new` (strain gauges 2e-5 m, the fast
/// input's uncertainty 5e-3 rad/s per tick: `Q = B_d σ_u² B_dᵀ`, `R = σ_e² I`). Computed by a
/// road of its own: DMatrix algebra, the Riccati recursion
/// `P ← A (P − P Hᵀ (H P Hᵀ + R)⁻¹ H P) Aᵀ + Q` iterated from `P = Q` to a fixed point
/// (`tests/oracles/full_law.rs`, `observer_error_dynamics`).
/// By the separation principle the closed loop of the observed law has these poles and
/// `poles_achieved_full`.
pub fn poles_observer(
    m22: &DMatrix<f64>,
    k22: &DMatrix<f64>,
    m21: &DMatrix<f64>,
    ts: f64,
) -> Quantity {
    let name = "poles_observer";
    let nf = m22.nrows();
    if nf == 0 {
        return eigen_pairs(name, DMatrix::zeros(0, 0));
    }
    let Some((ad, bd)) = full_law_oracle::full_law_zoh(m22, k22, m21, ts) else {
        return Quantity::missing(name, "M22(theta, 0) is singular or not finite here".into());
    };
    let d = flebot_runtime::observer::ObserverSettings::new(
        flebot_runtime::controller::DEFAULT_GAUGE_SIGMA,
    );
    match full_law_oracle::observer_error_dynamics(&ad, &bd, d.sigma_e, d.sigma_u) {
        Ok(f) => eigen_pairs(name, f),
        Err(why) => Quantity::missing(name, why.into()),
    }
}

/// Evaluate through a generated module (any module `build.rs` produced: they share names),
/// with its default model (the spec's values), or with the given model value (e.g. one whose
/// run-time parameters were set with `set_param`).
#[macro_export]
macro_rules! eval_generated {
    ($m:path, $state:expr) => {{
        use $m as gm0;
        $crate::eval_generated!($m, $state, gm0::Model::default())
    }};
    ($m:path, $state:expr, $model:expr) => {{
        use nalgebra::{SMatrix, SVector};
        use $crate::eval::Quantity;
        use $m as gm;
        let model: gm::Model = $model;
        const NR: usize = gm::N_R;
        const NF: usize = gm::N_F;
        let s: &$crate::eval::State = $state;
        let theta = SVector::<f64, NR>::from_column_slice(&s.theta);
        let e = SVector::<f64, NF>::from_column_slice(&s.e);
        let theta_dot = SVector::<f64, NR>::from_column_slice(&s.theta_dot);
        let e_dot = SVector::<f64, NF>::from_column_slice(&s.e_dot);
        let mut out: Vec<Quantity> = Vec::new();
        let mut p = SVector::<f64, NR>::zeros();
        model.tip_position(&theta, &e, &mut p);
        out.push(Quantity::vector("p", &p));
        let (mut jt, mut je) = (
            SMatrix::<f64, NR, NR>::zeros(),
            SMatrix::<f64, NR, NF>::zeros(),
        );
        model.jacobians(&theta, &e, &mut jt, &mut je);
        out.push(Quantity::matrix("J_theta", &jt));
        out.push(Quantity::matrix("J_e", &je));
        let (mut m11, mut m12, mut m21, mut m22) = (
            SMatrix::<f64, NR, NR>::zeros(),
            SMatrix::<f64, NR, NF>::zeros(),
            SMatrix::<f64, NF, NR>::zeros(),
            SMatrix::<f64, NF, NF>::zeros(),
        );
        model.mass_matrix(&theta, &e, &mut m11, &mut m12, &mut m21, &mut m22);
        out.push(Quantity::matrix("M11", &m11));
        out.push(Quantity::matrix("M12", &m12));
        out.push(Quantity::matrix("M21", &m21));
        out.push(Quantity::matrix("M22", &m22));
        let (mut k22, mut k22t) = (
            SMatrix::<f64, NF, NF>::zeros(),
            SMatrix::<f64, NF, NF>::zeros(),
        );
        model.stiffness(&theta, &e, &mut k22, &mut k22t);
        out.push(Quantity::matrix("K22", &k22));
        out.push(Quantity::matrix("K22_tilde", &k22t));
        let (mut g1, mut g2) = (SVector::<f64, NR>::zeros(), SVector::<f64, NF>::zeros());
        model.gravity(&theta, &e, &mut g1, &mut g2);
        out.push(Quantity::vector("g1", &g1));
        out.push(Quantity::vector("g2", &g2));
        let (mut h1, mut h2) = (SVector::<f64, NR>::zeros(), SVector::<f64, NF>::zeros());
        model.coriolis(&theta, &e, &theta_dot, &e_dot, &mut h1, &mut h2);
        out.push(Quantity::vector("h1", &h1));
        out.push(Quantity::vector("h2", &h2));
        let mut r = SMatrix::<f64, NR, NF>::zeros();
        out.push(match model.r_matrix(&theta, &mut r) {
            Ok(()) => Quantity::matrix("R", &r),
            Err(err) => Quantity::missing("R", err.to_string()),
        });
        let (mut k1, mut k2) = (
            SMatrix::<f64, NF, NF>::zeros(),
            SMatrix::<f64, NF, NF>::zeros(),
        );
        model.gains(&theta, &mut k1, &mut k2);
        out.push(Quantity::matrix("K1", &k1));
        out.push(Quantity::matrix("K2", &k2));
        let mut gg = SMatrix::<f64, { 2 * NF }, { 2 * NF }>::zeros();
        let mut hh = SMatrix::<f64, { 2 * NF }, NF>::zeros();
        match model.fast_subsystem(&theta, &mut gg, &mut hh) {
            Ok(()) => {
                out.push(Quantity::matrix("G", &gg));
                out.push(Quantity::matrix("H", &hh));
            }
            Err(err) => {
                out.push(Quantity::missing("G", err.to_string()));
                out.push(Quantity::missing("H", err.to_string()));
            }
        }
        let mut eb = SVector::<f64, NF>::zeros();
        out.push(match model.e_bar_gravity(&theta, &mut eb) {
            Ok(()) => Quantity::vector("e_bar_gravity", &eb),
            Err(err) => Quantity::missing("e_bar_gravity", err.to_string()),
        });
        out.push(Quantity::scalar("k", gm::K));
        out.push(Quantity::scalar("mu", gm::MU));
        out.push(Quantity::scalar("epsilon", gm::EPSILON));
        let e0 = SVector::<f64, NF>::zeros();
        model.mass_matrix(&theta, &e0, &mut m11, &mut m12, &mut m21, &mut m22);
        let m21_0 = Quantity::matrix("M21_0", &m21);
        let mut pinv = SMatrix::<f64, NR, NF>::zeros();
        let pinv_q = match model.m21_pinv(&theta, &mut pinv) {
            Ok(()) => Quantity::matrix("M21_pinv", &pinv),
            Err(err) => Quantity::missing("M21_pinv", err.to_string()),
        };
        let extra = $crate::eval::poles(&out, Some(&m21_0), Some(&pinv_q));
        out.extend(extra);
        model.stiffness(&theta, &e0, &mut k22, &mut k22t);
        let omega: Vec<f64> = match <gm::Model as flebot_runtime::ArmModel<NR, NF>>::DRIVERS {
            Some(d) => d.omega.to_vec(),
            None => vec![1.0; NR],
        };
        out.push($crate::eval::poles_full(
            &nalgebra::DMatrix::from_fn(NF, NF, |r, c| m22[(r, c)]),
            &nalgebra::DMatrix::from_fn(NF, NF, |r, c| k22[(r, c)]),
            &nalgebra::DMatrix::from_fn(NF, NR, |r, c| m21[(r, c)]),
            <gm::Model as flebot_runtime::ArmModel<NR, NF>>::TS,
            &omega,
        ));
        out.push($crate::eval::poles_observer(
            &nalgebra::DMatrix::from_fn(NF, NF, |r, c| m22[(r, c)]),
            &nalgebra::DMatrix::from_fn(NF, NF, |r, c| k22[(r, c)]),
            &nalgebra::DMatrix::from_fn(NF, NR, |r, c| m21[(r, c)]),
            <gm::Model as flebot_runtime::ArmModel<NR, NF>>::TS,
        ));
        out
    }};
}

/// Which function and output of the derived model gives each key.
const SOURCES: [(&str, &str, &str, Kind); 19] = [
    ("p", "tip_position", "p", Kind::Vector),
    ("J_theta", "jacobians", "J_theta", Kind::Matrix),
    ("J_e", "jacobians", "J_e", Kind::Matrix),
    ("M11", "mass_matrix", "M11", Kind::Matrix),
    ("M12", "mass_matrix", "M12", Kind::Matrix),
    ("M21", "mass_matrix", "M21", Kind::Matrix),
    ("M22", "mass_matrix", "M22", Kind::Matrix),
    ("K22", "stiffness", "K22", Kind::Matrix),
    ("K22_tilde", "stiffness", "K22_tilde", Kind::Matrix),
    ("g1", "gravity", "g1", Kind::Vector),
    ("g2", "gravity", "g2", Kind::Vector),
    ("h1", "coriolis", "h1", Kind::Vector),
    ("h2", "coriolis", "h2", Kind::Vector),
    ("R", "r_matrix", "R", Kind::Matrix),
    ("K1", "gains", "K1", Kind::Matrix),
    ("K2", "gains", "K2", Kind::Matrix),
    ("G", "fast_subsystem", "G", Kind::Matrix),
    ("H", "fast_subsystem", "H", Kind::Matrix),
    ("e_bar_gravity", "e_bar_gravity", "e_bar", Kind::Vector),
];

/// Evaluate a spec through the IR interpreter.
pub fn eval_interpreted(
    spec: &flebot_model_spec::Spec,
    s: &State,
) -> Result<Vec<Quantity>, String> {
    let model = flebot_codegen::derive(spec, &Default::default()).map_err(|e| e.to_string())?;
    let interp = flebot_codegen::Interpreter::new(&model);
    let vars =
        flebot_codegen::interp::var_values(&model, &s.theta, &s.e, &s.theta_dot, &s.e_dot, &|_| {
            None
        });
    let mut out = Vec::new();
    for (key, func, output, kind) in SOURCES {
        let prog = interp
            .program(func)
            .ok_or_else(|| format!("no function {func}"))?;
        match prog.eval::<f64>(&vars) {
            Ok(vals) => {
                let v = vals
                    .into_iter()
                    .find(|v| v.name == output)
                    .ok_or_else(|| format!("no output {output}"))?;
                out.push(Quantity {
                    name: key.into(),
                    rows: v.rows,
                    cols: v.cols,
                    data: v.data,
                    kind,
                    error: None,
                });
            }
            Err(err) => out.push(Quantity::missing(key, err.to_string())),
        }
    }
    let k = model
        .graph
        .as_const(model.k)
        .ok_or("controller.scale is not constant")?;
    out.push(Quantity::scalar("k", k));
    out.push(Quantity::scalar("mu", 1.0 / k));
    out.push(Quantity::scalar("epsilon", (1.0 / k).sqrt()));
    let zeros = vec![0.0; s.e.len()];
    let vars0 =
        flebot_codegen::interp::var_values(&model, &s.theta, &zeros, &s.theta_dot, &zeros, &|_| {
            None
        });
    let pick = |func: &str, output: &str, vars: &[f64]| -> Option<Quantity> {
        let prog = interp.program(func)?;
        Some(match prog.eval::<f64>(vars) {
            Ok(vals) => {
                let v = vals.into_iter().find(|v| v.name == output)?;
                Quantity {
                    name: output.into(),
                    rows: v.rows,
                    cols: v.cols,
                    data: v.data,
                    kind: Kind::Matrix,
                    error: None,
                }
            }
            Err(err) => Quantity::missing(output, err.to_string()),
        })
    };
    let m21_0 = pick("mass_matrix", "M21", &vars0);
    let pinv = pick("m21_pinv", "M21_pinv", &vars0);
    let extra = poles(&out, m21_0.as_ref(), pinv.as_ref());
    out.extend(extra);
    let m22_0 = pick("mass_matrix", "M22", &vars0);
    let k22_0 = pick("stiffness", "K22", &vars0);
    let fast = match (m22_0, k22_0, m21_0) {
        (Some(m22), Some(k22), Some(m21))
            if m22.error.is_none() && k22.error.is_none() && m21.error.is_none() =>
        {
            Some((dm(&m22), dm(&k22), dm(&m21)))
        }
        _ => None,
    };
    out.push(match &fast {
        // Unit weights: the poles do not depend on them.
        Some((m22, k22, m21)) => {
            poles_full(m22, k22, m21, spec.controller.ts, &vec![1.0; s.theta.len()])
        }
        None => Quantity::missing(
            "poles_achieved_full",
            "M22, K22 or M21 unavailable here".into(),
        ),
    });
    out.push(match &fast {
        Some((m22, k22, m21)) => poles_observer(m22, k22, m21, spec.controller.ts),
        None => Quantity::missing("poles_observer", "M22, K22 or M21 unavailable here".into()),
    });
    Ok(out)
}

/// The JSON object of `flebot eval --json`.
pub fn to_json(qs: &[Quantity]) -> serde_json::Value {
    let mut map = serde_json::Map::new();
    for q in qs {
        map.insert(q.name.clone(), q.to_json());
    }
    serde_json::Value::Object(map)
}

/// Human-readable text.
pub fn to_text(qs: &[Quantity]) -> String {
    let mut s = String::new();
    for q in qs {
        if let Some(err) = &q.error {
            s.push_str(&format!("{} = unavailable: {err}\n", q.name));
            continue;
        }
        match q.kind {
            Kind::Scalar => s.push_str(&format!("{} = {:.6}\n", q.name, q.data[0])),
            Kind::Vector => {
                let v: Vec<String> = q.data.iter().map(|x| format!("{x:.6}")).collect();
                s.push_str(&format!("{} = [{}]\n", q.name, v.join(", ")));
            }
            Kind::Matrix => {
                s.push_str(&format!("{} ({}x{}) =\n", q.name, q.rows, q.cols));
                for r in 0..q.rows {
                    // 13 columns and a space: the same as 14 columns for any entry that fits,
                    // and a space before one that does not (a huge or absurd input's).
                    let row: Vec<String> = (0..q.cols)
                        .map(|c| format!("{:>13.6}", q.at(r, c)))
                        .collect();
                    s.push_str(&format!("  [ {} ]\n", row.join(" ")));
                }
            }
        }
    }
    s
}

/// The quantities, or an error naming every one that has a NaN or an infinite entry at this
/// state (a result is never printed with a NaN in it).
pub fn require_finite(qs: Vec<Quantity>) -> Result<Vec<Quantity>, String> {
    let bad: Vec<&str> = qs
        .iter()
        .filter(|q| !q.data.iter().all(|x| x.is_finite()))
        .map(|q| q.name.as_str())
        .collect();
    if bad.is_empty() {
        Ok(qs)
    } else {
        Err(format!(
            "not finite at this state: {} (the spec divides by zero, or takes sqrt or ln of a negative value, here)",
            bad.join(", ")
        ))
    }
}

/// Why `flebot eval --param` cannot set a parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamIssue {
    /// The spec has no parameter of that name (a usage error): the message names it and lists
    /// the spec's parameters.
    Unknown(String),
    /// The model refuses the value (not finite, or ≤ 0 for a mass, a stiffness, …).
    Refused(String),
}

/// `NAME=VALUE` of `--param`: a name and a finite number.
pub fn parse_param(s: &str) -> Result<(String, f64), String> {
    let Some((name, value)) = s.split_once('=') else {
        return Err(format!(
            "--param `{s}`: expected NAME=VALUE (e.g. --param mp=0.45)"
        ));
    };
    let (name, value) = (name.trim(), value.trim());
    if name.is_empty() {
        return Err(format!("--param `{s}`: the parameter name is empty"));
    }
    match value.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok((name.to_string(), x)),
        Ok(_) => Err(format!("--param {name}: `{value}` is not finite")),
        Err(_) => Err(format!("--param {name}: `{value}` is not a number")),
    }
}

/// The message for a parameter `name` that `spec` does not have: names it and lists the
/// spec's parameters.
pub fn unknown_parameter(spec: &flebot_model_spec::Spec, name: &str) -> String {
    let known: Vec<&str> = spec.parameters.iter().map(|p| p.name.as_str()).collect();
    format!(
        "--param {name}: the spec {} has no parameter `{name}` (its parameters: {})",
        spec.name,
        if known.is_empty() {
            "none".to_string()
        } else {
            known.join(", ")
        }
    )
}

/// Replace the values of parameters of `spec` (the interpreter path of `flebot eval
/// --param`): each name must be a parameter of the spec, and each value finite and > 0 where
/// the parameter's unit makes it a mass, an inertia, a stiffness, a time or a driver gain (the
/// rule the loader applies to the spec's values and generated models to run-time parameters).
pub fn set_spec_parameters(
    spec: &mut flebot_model_spec::Spec,
    params: &[(String, f64)],
) -> Result<(), ParamIssue> {
    for (name, value) in params {
        let Some(i) = spec.parameters.iter().position(|p| &p.name == name) else {
            return Err(ParamIssue::Unknown(unknown_parameter(spec, name)));
        };
        let p = &mut spec.parameters[i];
        if !value.is_finite() {
            return Err(ParamIssue::Refused(format!(
                "--param {name}={value}: parameter {name} = {value} is not finite"
            )));
        }
        if let Some(what) = flebot_model_spec::consts::positive_quantity(p.unit.as_deref()) {
            if !(*value > 0.0) {
                return Err(ParamIssue::Refused(format!(
                    "--param {name}={value}: parameter {name} = {value} is {what} ({}): it must be > 0",
                    p.unit.as_deref().unwrap_or("")
                )));
            }
        }
        p.value = *value;
    }
    Ok(())
}
