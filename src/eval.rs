//! `flebot eval`: the model quantities at one configuration.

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
pub const KEYS: [&str; 22] = [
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
];

/// Evaluate through a generated module (any module `build.rs` produced: they share names).
#[macro_export]
macro_rules! eval_generated {
    ($m:path, $state:expr) => {{
        use nalgebra::{SMatrix, SVector};
        use $crate::eval::Quantity;
        use $m as gm;
        const NR: usize = gm::N_R;
        const NF: usize = gm::N_F;
        let s: &$crate::eval::State = $state;
        let theta = SVector::<f64, NR>::from_column_slice(&s.theta);
        let e = SVector::<f64, NF>::from_column_slice(&s.e);
        let theta_dot = SVector::<f64, NR>::from_column_slice(&s.theta_dot);
        let e_dot = SVector::<f64, NF>::from_column_slice(&s.e_dot);
        let mut out: Vec<Quantity> = Vec::new();
        let mut p = SVector::<f64, NR>::zeros();
        gm::tip_position(&theta, &e, &mut p);
        out.push(Quantity::vector("p", &p));
        let (mut jt, mut je) = (
            SMatrix::<f64, NR, NR>::zeros(),
            SMatrix::<f64, NR, NF>::zeros(),
        );
        gm::jacobians(&theta, &e, &mut jt, &mut je);
        out.push(Quantity::matrix("J_theta", &jt));
        out.push(Quantity::matrix("J_e", &je));
        let (mut m11, mut m12, mut m21, mut m22) = (
            SMatrix::<f64, NR, NR>::zeros(),
            SMatrix::<f64, NR, NF>::zeros(),
            SMatrix::<f64, NF, NR>::zeros(),
            SMatrix::<f64, NF, NF>::zeros(),
        );
        gm::mass_matrix(&theta, &e, &mut m11, &mut m12, &mut m21, &mut m22);
        out.push(Quantity::matrix("M11", &m11));
        out.push(Quantity::matrix("M12", &m12));
        out.push(Quantity::matrix("M21", &m21));
        out.push(Quantity::matrix("M22", &m22));
        let (mut k22, mut k22t) = (
            SMatrix::<f64, NF, NF>::zeros(),
            SMatrix::<f64, NF, NF>::zeros(),
        );
        gm::stiffness(&theta, &e, &mut k22, &mut k22t);
        out.push(Quantity::matrix("K22", &k22));
        out.push(Quantity::matrix("K22_tilde", &k22t));
        let (mut g1, mut g2) = (SVector::<f64, NR>::zeros(), SVector::<f64, NF>::zeros());
        gm::gravity(&theta, &e, &mut g1, &mut g2);
        out.push(Quantity::vector("g1", &g1));
        out.push(Quantity::vector("g2", &g2));
        let (mut h1, mut h2) = (SVector::<f64, NR>::zeros(), SVector::<f64, NF>::zeros());
        gm::coriolis(&theta, &e, &theta_dot, &e_dot, &mut h1, &mut h2);
        out.push(Quantity::vector("h1", &h1));
        out.push(Quantity::vector("h2", &h2));
        let mut r = SMatrix::<f64, NR, NF>::zeros();
        out.push(match gm::r_matrix(&theta, &mut r) {
            Ok(()) => Quantity::matrix("R", &r),
            Err(err) => Quantity::missing("R", err.to_string()),
        });
        let (mut k1, mut k2) = (
            SMatrix::<f64, NF, NF>::zeros(),
            SMatrix::<f64, NF, NF>::zeros(),
        );
        gm::gains(&theta, &mut k1, &mut k2);
        out.push(Quantity::matrix("K1", &k1));
        out.push(Quantity::matrix("K2", &k2));
        let mut gg = SMatrix::<f64, { 2 * NF }, { 2 * NF }>::zeros();
        let mut hh = SMatrix::<f64, { 2 * NF }, NF>::zeros();
        match gm::fast_subsystem(&theta, &mut gg, &mut hh) {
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
        out.push(match gm::e_bar_gravity(&theta, &mut eb) {
            Ok(()) => Quantity::vector("e_bar_gravity", &eb),
            Err(err) => Quantity::missing("e_bar_gravity", err.to_string()),
        });
        out.push(Quantity::scalar("k", gm::K));
        out.push(Quantity::scalar("mu", gm::MU));
        out.push(Quantity::scalar("epsilon", gm::EPSILON));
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
pub fn eval_interpreted(spec: &model_spec::Spec, s: &State) -> Result<Vec<Quantity>, String> {
    let model = codegen::derive(spec, &Default::default()).map_err(|e| e.to_string())?;
    let interp = codegen::Interpreter::new(&model);
    let vars =
        codegen::interp::var_values(&model, &s.theta, &s.e, &s.theta_dot, &s.e_dot, &|_| None);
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
                    let row: Vec<String> = (0..q.cols)
                        .map(|c| format!("{:>14.6}", q.at(r, c)))
                        .collect();
                    s.push_str(&format!("  [{} ]\n", row.join("")));
                }
            }
        }
    }
    s
}
