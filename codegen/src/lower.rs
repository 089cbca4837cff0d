//! Lowering of a validated spec's expressions into the IR. Parameters are folded into
//! constants unless they are listed as symbolic, in which case they become run-time variables.

use std::collections::{BTreeMap, BTreeSet};

use flebot_model_spec::{BinOp, Definition, Expr, ExprKind, Func, Spec, Value};

use crate::ir::{Graph, Id, Node, VarKind};

/// What a name stands for during lowering.
#[derive(Clone, Debug)]
pub enum Bound {
    Scalar(Id),
    Vector(Vec<Id>),
    Matrix(Vec<Vec<Id>>),
}

/// A lowering failure (only possible for names a spec was allowed to leave undefined, i.e. in
/// the printed transcription).
#[derive(Clone, Debug, PartialEq)]
pub struct Unresolved(pub String);

/// The name environment.
#[derive(Clone, Debug, Default)]
pub struct Env {
    pub names: BTreeMap<String, Bound>,
}

impl Env {
    pub fn lower(&self, g: &mut Graph, e: &Expr) -> Result<Id, Unresolved> {
        Ok(match &e.kind {
            ExprKind::Num(x) => g.constant(*x),
            ExprKind::Name(n) => match self.names.get(n) {
                Some(Bound::Scalar(id)) => *id,
                _ => return Err(Unresolved(n.clone())),
            },
            ExprKind::Index(n, i, _) => match self.names.get(n) {
                Some(Bound::Vector(v)) if *i < v.len() => v[*i],
                _ => return Err(Unresolved(format!("{n}[{i}]"))),
            },
            ExprKind::Neg(a) => {
                let a = self.lower(g, a)?;
                g.neg(a)
            }
            ExprKind::Bin(op, a, b) => {
                let a = self.lower(g, a)?;
                let b = self.lower(g, b)?;
                match op {
                    BinOp::Add => g.add(a, b),
                    BinOp::Sub => g.sub(a, b),
                    BinOp::Mul => g.mul(a, b),
                    BinOp::Div => g.div(a, b),
                }
            }
            ExprKind::Call(f, a) => {
                let a = self.lower(g, a)?;
                match f {
                    Func::Sin => g.sin(a),
                    Func::Cos => g.cos(a),
                    Func::Tan => g.tan(a),
                    Func::Sqrt => g.sqrt(a),
                    Func::Exp => g.exp(a),
                    Func::Ln => g.ln(a),
                }
            }
            ExprKind::Powi(a, n) => {
                let a = self.lower(g, a)?;
                g.powi(a, *n)
            }
        })
    }

    pub fn lower_vec(&self, g: &mut Graph, es: &[Expr]) -> Result<Vec<Id>, Unresolved> {
        es.iter().map(|e| self.lower(g, e)).collect()
    }

    pub fn lower_value(&self, g: &mut Graph, v: &Value) -> Result<Bound, Unresolved> {
        Ok(match v {
            Value::Scalar(e) => Bound::Scalar(self.lower(g, e)?),
            Value::Vector(es) => Bound::Vector(self.lower_vec(g, es)?),
            Value::Matrix(rows) => Bound::Matrix(
                rows.iter()
                    .map(|r| self.lower_vec(g, r))
                    .collect::<Result<_, _>>()?,
            ),
        })
    }

    /// Bind definitions in order (they are topologically sorted by the loader). A definition
    /// that cannot be lowered is left unbound (and so is everything that reads it).
    pub fn bind_all(&mut self, g: &mut Graph, defs: &[Definition]) {
        for d in defs {
            if let Ok(b) = self.lower_value(g, &d.value) {
                self.names.insert(d.name.clone(), b);
            }
        }
    }
}

/// The coordinate variables of a spec, declared in a graph.
#[derive(Clone, Debug)]
pub struct Coords {
    pub theta: Vec<Id>,
    pub e: Vec<Id>,
    pub theta_dot: Vec<Id>,
    pub e_dot: Vec<Id>,
}

impl Coords {
    pub fn declare(g: &mut Graph, spec: &Spec) -> Coords {
        let theta = spec
            .joints
            .iter()
            .enumerate()
            .map(|(i, c)| g.var(&c.name, VarKind::Joint(i)))
            .collect();
        let e = spec
            .deflections
            .iter()
            .enumerate()
            .map(|(i, c)| g.var(&c.name, VarKind::Deflection(i)))
            .collect();
        let theta_dot = spec
            .joints
            .iter()
            .enumerate()
            .map(|(i, c)| g.var(&format!("{}_dot", c.name), VarKind::JointRate(i)))
            .collect();
        let e_dot = spec
            .deflections
            .iter()
            .enumerate()
            .map(|(i, c)| g.var(&format!("{}_dot", c.name), VarKind::DeflectionRate(i)))
            .collect();
        Coords {
            theta,
            e,
            theta_dot,
            e_dot,
        }
    }
    /// q = [theta | e]
    pub fn q(&self) -> Vec<Id> {
        self.theta.iter().chain(&self.e).copied().collect()
    }
    pub fn q_dot(&self) -> Vec<Id> {
        self.theta_dot.iter().chain(&self.e_dot).copied().collect()
    }
}

/// The base environment of a spec: parameters (folded or symbolic) and coordinates.
pub fn base_env(g: &mut Graph, spec: &Spec, coords: &Coords, symbolic: &BTreeSet<String>) -> Env {
    let mut env = Env::default();
    for p in &spec.parameters {
        let id = if symbolic.contains(&p.name) {
            g.var(&p.name, VarKind::Param(p.name.clone()))
        } else {
            g.constant(p.value)
        };
        env.names.insert(p.name.clone(), Bound::Scalar(id));
    }
    for (c, id) in spec.joints.iter().zip(&coords.theta) {
        env.names.insert(c.name.clone(), Bound::Scalar(*id));
    }
    for (c, id) in spec.deflections.iter().zip(&coords.e) {
        env.names.insert(c.name.clone(), Bound::Scalar(*id));
    }
    env
}

/// The name generated code gives a node that is exactly one of the spec's definitions (or an
/// entry of one), and the comment that says where the spec defines it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Label {
    /// The local: `d_<name>` (`d_<name>_<i>` for an entry of a vector, `d_<name>_<i>_<j>` of
    /// a matrix). The prefix keeps it apart from every other local of generated code (`q_`,
    /// `qd_`, `p_`, `a_`, `s_`, `c_`, `t_`), from the arguments and the outputs.
    pub ident: String,
    /// `D10 (flebot2.toml:74)`: the definition, its entry, and the file and line.
    pub comment: String,
}

/// The spec's definitions as nodes of `g`: each definition (each entry of a vector or a
/// matrix) as `env` bound it ([`Env::bind_all`]: derivation's own nodes, no second lowering),
/// to its [`Label`]. Only operations are listed (a definition that folds to a constant, or is
/// a coordinate, is not a statement of generated code); when two definitions are the same
/// node, or two names would be the same local, the first keeps it and the other is left out.
pub fn definition_labels(g: &Graph, spec: &Spec, env: &Env) -> BTreeMap<Id, Label> {
    let file = std::path::Path::new(&spec.source.name)
        .file_name()
        .map_or_else(
            || spec.source.name.clone(),
            |f| f.to_string_lossy().into_owned(),
        );
    let mut labels = BTreeMap::new();
    let mut used = BTreeSet::new();
    for d in &spec.definitions {
        // What `Env::bind_all` bound to the definition (nothing when it does not lower).
        let Some(bound) = env.names.get(&d.name) else {
            continue;
        };
        let line = spec.source.line_col(d.span.start).0;
        let entries: Vec<(String, String, Id)> = match bound {
            Bound::Scalar(id) => vec![(String::new(), String::new(), *id)],
            Bound::Vector(v) => v
                .iter()
                .enumerate()
                .map(|(i, id)| (format!("_{i}"), format!("[{i}]"), *id))
                .collect(),
            Bound::Matrix(rows) => rows
                .iter()
                .enumerate()
                .flat_map(|(i, r)| {
                    r.iter()
                        .enumerate()
                        .map(move |(j, id)| (format!("_{i}_{j}"), format!("[{i}][{j}]"), *id))
                })
                .collect(),
        };
        for (suffix, index, id) in entries {
            if matches!(g.node(id), Node::Const(_) | Node::Var(_)) || labels.contains_key(&id) {
                continue;
            }
            let ident = format!("d_{}{suffix}", d.name);
            if used.insert(ident.clone()) {
                let comment = format!("{}{index} ({file}:{line})", d.name);
                labels.insert(id, Label { ident, comment });
            }
        }
    }
    labels
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC: &str = r#"
[model]
name = "labels"
[coordinates]
joints = ["q1", "q2"]
deflections = ["w"]
[parameters]
L = { value = 0.5, unit = "m" }
k = { value = 100.0, unit = "N/m", runtime = true }
m = { value = 1.0, unit = "kg" }
g = { value = 9.81, unit = "m/s^2" }
[definitions]
c1 = 'cos(q1)'
same = 'cos(q1)'
konst = '2 * L'
stiff = '3 * k'
just_q = 'q1'
v = ['L * c1', 'L * sin(q1)']
v_0 = 'c1 * c1'
[kinematics]
tip = ['v[0] + w * cos(q2)', 'v[1] + w * sin(q2)']
[[bodies]]
name = "tip"
mass = 'm'
position = ['tip[0]', 'tip[1]']
[energy]
elastic = '0.5 * stiff * pow(w, 2)'
gravity = ['0', '-g']
[controller]
Ts = { value = 0.01, unit = "s" }
scale = 'k'
poles = [[0.9, 0.1]]
KP = [1.0, 1.0]
KI = [1.0, 1.0]
"#;

    #[test]
    fn definitions_are_labelled_once_with_their_line() {
        let spec = flebot_model_spec::load("dir/labels.toml", SPEC).unwrap();
        let mut g = Graph::new();
        let coords = Coords::declare(&mut g, &spec);
        g.var("k", VarKind::Param("k".into()));
        let mut env = base_env(&mut g, &spec, &coords, &["k".to_string()].into());
        env.bind_all(&mut g, &spec.definitions);
        let labels = definition_labels(&g, &spec, &env);
        let mut got: Vec<(String, String)> = labels
            .values()
            .map(|l| (l.ident.clone(), l.comment.clone()))
            .collect();
        got.sort();
        let want = [
            // `same` is the node of `c1` (the first keeps it); `konst` folds to a constant,
            // `just_q` is a coordinate; `v_0` would be the local of `v[0]`.
            ("d_c1", "c1 (labels.toml:13)"),
            ("d_stiff", "stiff (labels.toml:16)"),
            ("d_v_0", "v[0] (labels.toml:18)"),
            ("d_v_1", "v[1] (labels.toml:18)"),
        ];
        let want: Vec<(String, String)> = want
            .iter()
            .map(|(a, b)| (a.to_string(), b.to_string()))
            .collect();
        assert_eq!(got, want);
    }

    #[test]
    fn generated_code_names_the_definitions_it_keeps() {
        let spec = flebot_model_spec::load("labels.toml", SPEC).unwrap();
        let code = crate::generate(&spec, "labels.toml").unwrap().code;
        // Hoisted (it depends on the run-time parameter k alone), in `derived`.
        assert!(
            code.contains("        // stiff (labels.toml:16)\n        let d_stiff = 3.0 * p_k;\n"),
            "{code}"
        );
        assert!(code.contains("            // c1 (labels.toml:13)\n            let d_c1 = "));
        assert!(!code.contains("d_same") && !code.contains("d_konst"));
        assert!(!code.contains(crate::comments::MARKER));
    }

    #[test]
    fn flebot2_with_run_time_stiffnesses_names_d10_and_d12() {
        let text = include_str!("../../models/flebot2.toml");
        let spec = flebot_model_spec::load("models/flebot2.toml", text).unwrap();
        let code = crate::Config::new()
            .runtime_parameters(&["E2I2", "E3I3", "G2J2", "G3J3"])
            .generate(&spec, "flebot2.toml")
            .unwrap()
            .code;
        for (d, line) in [("D10", 74), ("D12", 76)] {
            let want = format!("// {d} (flebot2.toml:{line})\n        let d_{d} = ");
            assert!(code.contains(&want), "{want}");
        }
    }
}
