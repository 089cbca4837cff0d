//! An interpreter of the IR: the numeric reference for tests, and the engine for specs that
//! were not compiled in. A [`Program`] is a function's schedule flattened into slots, so one
//! evaluation costs what the function costs. It is generic over [`Real`], so the same program
//! runs on `f64` and (with the `dual` feature) on num-dual's dual numbers.

use std::ops::{Add, Div, Mul, Neg, Sub};

use crate::derive::{Function, Input, Model};
use crate::ir::{Graph, Id, Node, VarKind};
use crate::linalg::Guard;

/// The scalar operations the interpreter needs.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    fn cst(x: f64) -> Self;
    /// The real part (the value itself for f64).
    fn re(&self) -> f64;
    fn sin(self) -> Self;
    fn cos(self) -> Self;
    fn tan(self) -> Self;
    fn sqrt(self) -> Self;
    fn exp(self) -> Self;
    fn ln(self) -> Self;
    fn powi(self, n: i32) -> Self;
}

#[cfg(not(feature = "dual"))]
impl Real for f64 {
    fn cst(x: f64) -> Self {
        x
    }
    fn re(&self) -> f64 {
        *self
    }
    fn sin(self) -> Self {
        f64::sin(self)
    }
    fn cos(self) -> Self {
        f64::cos(self)
    }
    fn tan(self) -> Self {
        f64::tan(self)
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn exp(self) -> Self {
        f64::exp(self)
    }
    fn ln(self) -> Self {
        f64::ln(self)
    }
    fn powi(self, n: i32) -> Self {
        f64::powi(self, n)
    }
}

#[cfg(feature = "dual")]
impl<T: num_dual::DualNum<Primitive = f64> + Copy> Real for T {
    fn cst(x: f64) -> Self {
        T::from(x)
    }
    fn re(&self) -> f64 {
        num_dual::DualStruct::re(self)
    }
    fn sin(self) -> Self {
        num_dual::DualNum::sin(&self)
    }
    fn cos(self) -> Self {
        num_dual::DualNum::cos(&self)
    }
    fn tan(self) -> Self {
        num_dual::DualNum::tan(&self)
    }
    fn sqrt(self) -> Self {
        num_dual::DualNum::sqrt(&self)
    }
    fn exp(self) -> Self {
        num_dual::DualNum::exp(&self)
    }
    fn ln(self) -> Self {
        num_dual::DualNum::ln(&self)
    }
    fn powi(self, n: i32) -> Self {
        num_dual::DualNum::powi(&self, n)
    }
}

#[derive(Clone, Copy, Debug)]
enum Instr {
    Const(f64),
    Var(u32),
    Add(u32, u32),
    Sub(u32, u32),
    Mul(u32, u32),
    Div(u32, u32),
    Neg(u32),
    Sq(u32),
    Cube(u32),
    Powi(u32, i32),
    Sin(u32),
    Cos(u32),
    Tan(u32),
    Sqrt(u32),
    Exp(u32),
    Ln(u32),
}

/// A matrix result of an evaluation, row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Value<T> {
    pub name: String,
    pub rows: usize,
    pub cols: usize,
    pub data: Vec<T>,
}

impl<T: Copy> Value<T> {
    pub fn at(&self, r: usize, c: usize) -> T {
        self.data[r * self.cols + c]
    }
}

/// A pivot that failed: the matrix is singular (or a value is not finite) at this input.
#[derive(Clone, Debug, PartialEq)]
pub struct SingularAt {
    pub matrix: String,
    pub pivot: usize,
}

impl std::fmt::Display for SingularAt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} is singular here (LDLᵀ pivot {} not positive)",
            self.matrix, self.pivot
        )
    }
}

/// A function compiled for the interpreter.
#[derive(Clone, Debug)]
pub struct Program {
    pub name: String,
    pub inputs: Vec<Input>,
    instrs: Vec<Instr>,
    outputs: Vec<(String, usize, usize, Vec<u32>)>,
    guards: Vec<(u32, Guard)>,
}

impl Program {
    pub fn new(g: &Graph, f: &Function) -> Program {
        Self::from_roots(
            g,
            &f.name,
            &f.inputs,
            &f.outputs
                .iter()
                .map(|o| (o.name.clone(), o.mat.rows, o.mat.cols, o.mat.data.clone()))
                .collect::<Vec<_>>(),
            &f.guards,
        )
    }

    /// A program of arbitrary roots (for tests: any node can be evaluated).
    pub fn from_roots(
        g: &Graph,
        name: &str,
        inputs: &[Input],
        outputs: &[(String, usize, usize, Vec<Id>)],
        guards: &[Guard],
    ) -> Program {
        let mut roots: Vec<Id> = outputs.iter().flat_map(|o| o.3.iter().copied()).collect();
        roots.extend(guards.iter().map(|g| g.node));
        let order = g.schedule(&roots);
        let mut slot = vec![u32::MAX; g.len()];
        let mut instrs = Vec::with_capacity(order.len());
        for (i, id) in order.iter().enumerate() {
            slot[id.index()] = i as u32;
            let s = |c: Id| slot[c.index()];
            instrs.push(match g.node(*id) {
                Node::Const(b) => Instr::Const(f64::from_bits(b)),
                Node::Var(v) => Instr::Var(v),
                Node::Add(a, b) => Instr::Add(s(a), s(b)),
                Node::Sub(a, b) => Instr::Sub(s(a), s(b)),
                Node::Mul(a, b) => Instr::Mul(s(a), s(b)),
                Node::Div(a, b) => Instr::Div(s(a), s(b)),
                Node::Neg(a) => Instr::Neg(s(a)),
                Node::Powi(a, 2) => Instr::Sq(s(a)),
                Node::Powi(a, 3) => Instr::Cube(s(a)),
                Node::Powi(a, n) => Instr::Powi(s(a), n),
                Node::Sin(a) => Instr::Sin(s(a)),
                Node::Cos(a) => Instr::Cos(s(a)),
                Node::Tan(a) => Instr::Tan(s(a)),
                Node::Sqrt(a) => Instr::Sqrt(s(a)),
                Node::Exp(a) => Instr::Exp(s(a)),
                Node::Ln(a) => Instr::Ln(s(a)),
            });
        }
        let outputs = outputs
            .iter()
            .map(|(n, r, c, ids)| {
                (
                    n.clone(),
                    *r,
                    *c,
                    ids.iter().map(|id| slot[id.index()]).collect(),
                )
            })
            .collect();
        let guards = guards
            .iter()
            .map(|gd| (slot[gd.node.index()], gd.clone()))
            .collect();
        Program {
            name: name.to_string(),
            inputs: inputs.to_vec(),
            instrs,
            outputs,
            guards,
        }
    }

    pub fn len(&self) -> usize {
        self.instrs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.instrs.is_empty()
    }

    /// Evaluate into `scratch` (resized as needed); `vars[i]` is the value of variable `i`.
    pub fn run<T: Real>(&self, vars: &[T], scratch: &mut Vec<T>) -> Result<(), SingularAt> {
        scratch.clear();
        for ins in &self.instrs {
            let v = |i: u32| scratch[i as usize];
            let x = match *ins {
                Instr::Const(c) => T::cst(c),
                Instr::Var(i) => vars[i as usize],
                Instr::Add(a, b) => v(a) + v(b),
                Instr::Sub(a, b) => v(a) - v(b),
                Instr::Mul(a, b) => v(a) * v(b),
                Instr::Div(a, b) => v(a) / v(b),
                Instr::Neg(a) => -v(a),
                Instr::Sq(a) => v(a) * v(a),
                Instr::Cube(a) => v(a) * v(a) * v(a),
                Instr::Powi(a, n) => v(a).powi(n),
                Instr::Sin(a) => v(a).sin(),
                Instr::Cos(a) => v(a).cos(),
                Instr::Tan(a) => v(a).tan(),
                Instr::Sqrt(a) => v(a).sqrt(),
                Instr::Exp(a) => v(a).exp(),
                Instr::Ln(a) => v(a).ln(),
            };
            scratch.push(x);
        }
        for (s, gd) in &self.guards {
            // `!(x > 0)` so that NaN fails too, as in the generated code.
            if !(scratch[*s as usize].re() > 0.0) {
                return Err(SingularAt {
                    matrix: gd.matrix.clone(),
                    pivot: gd.pivot,
                });
            }
        }
        Ok(())
    }

    /// Evaluate and collect the outputs.
    pub fn eval<T: Real>(&self, vars: &[T]) -> Result<Vec<Value<T>>, SingularAt> {
        let mut scratch = Vec::with_capacity(self.instrs.len());
        self.run(vars, &mut scratch)?;
        Ok(self.outputs_of(&scratch))
    }

    pub fn outputs_of<T: Real>(&self, scratch: &[T]) -> Vec<Value<T>> {
        self.outputs
            .iter()
            .map(|(n, r, c, slots)| Value {
                name: n.clone(),
                rows: *r,
                cols: *c,
                data: slots.iter().map(|s| scratch[*s as usize]).collect(),
            })
            .collect()
    }
}

/// The values of a model's variables at a state (symbolic parameters from `params`); the
/// other arguments of a function (forces, references, gains: [`VarKind::Arg`]) are 0.
pub fn var_values<T: Real>(
    model: &Model,
    theta: &[T],
    e: &[T],
    theta_dot: &[T],
    e_dot: &[T],
    params: &dyn Fn(&str) -> Option<T>,
) -> Vec<T> {
    var_values_with(model, theta, e, theta_dot, e_dot, params, &|_| None)
}

/// [`var_values`] with the other arguments from `args`, by the access expression of their
/// [`VarKind::Arg`] (e.g. `f_theta[1]`, `x.kp[(0, 1)]`, `x.ts`); 0 where it
/// gives none.
pub fn var_values_with<T: Real>(
    model: &Model,
    theta: &[T],
    e: &[T],
    theta_dot: &[T],
    e_dot: &[T],
    params: &dyn Fn(&str) -> Option<T>,
    args: &dyn Fn(&str) -> Option<T>,
) -> Vec<T> {
    model
        .graph
        .vars()
        .iter()
        .map(|v| match &v.kind {
            VarKind::Joint(i) => theta.get(*i).copied().unwrap_or(T::cst(0.0)),
            VarKind::Deflection(i) => e.get(*i).copied().unwrap_or(T::cst(0.0)),
            VarKind::JointRate(i) => theta_dot.get(*i).copied().unwrap_or(T::cst(0.0)),
            VarKind::DeflectionRate(i) => e_dot.get(*i).copied().unwrap_or(T::cst(0.0)),
            VarKind::Param(name) => params(name).unwrap_or(T::cst(f64::NAN)),
            VarKind::Arg { access, .. } => args(access).unwrap_or(T::cst(0.0)),
        })
        .collect()
}

/// A whole model compiled for the interpreter.
#[derive(Clone, Debug)]
pub struct Interpreter {
    pub programs: Vec<Program>,
}

impl Interpreter {
    pub fn new(model: &Model) -> Self {
        Interpreter {
            programs: model
                .functions
                .iter()
                .map(|f| Program::new(&model.graph, f))
                .collect(),
        }
    }
    pub fn program(&self, name: &str) -> Option<&Program> {
        self.programs.iter().find(|p| p.name == name)
    }
}
