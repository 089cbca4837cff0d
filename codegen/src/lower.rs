//! Lowering of a validated spec's expressions into the IR. Parameters are folded into
//! constants unless they are listed as symbolic, in which case they become run-time variables.

use std::collections::{BTreeMap, BTreeSet};

use flebot_model_spec::{BinOp, Definition, Expr, ExprKind, Func, Spec, Value};

use crate::ir::{Graph, Id, VarKind};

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
