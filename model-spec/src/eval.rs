//! The one evaluator of spec expressions to numbers (f64), for every place that needs a number
//! from an expression without deriving anything: the loader's constant evaluation and physical
//! checks ([`crate::consts`]), `flebot export-urdf` (a chain's frames at θ and e = 0), tools.
//!
//! [`eval`] gives a finite number or says why not ([`EvalError`]: a name with no value here, or
//! a subexpression that is NaN or infinite); [`eval_each`] goes on past the first problem and
//! reports each one ([`Event`]), which is what the loader needs to put an error on every
//! non-finite constant subexpression. Names are looked up through [`Names`]; [`Env`] is the
//! usual one: a spec's parameters, coordinates at given values, and every definition that then
//! evaluates.
//!
//! The arithmetic is plain f64 (`sin`, `cos`, `tan`, `sqrt`, `exp`, `ln`, `powi` of std), the
//! same operations in the same order as the expression's tree, so that two callers get the
//! same bits.

use std::collections::HashMap;

use crate::diag::Span;
use crate::expr::{BinOp, Expr, ExprKind, Func};
use crate::{Spec, Value};

/// Where an evaluation reads the values of names.
pub trait Names {
    /// The value of a scalar name, or `None` when it has none here (a coordinate left
    /// symbolic, a definition that did not evaluate, an unknown name).
    fn scalar(&self, name: &str) -> Option<f64>;
    /// The value of entry `i` of a vector name (`name[i]`), or `None`.
    fn element(&self, name: &str, i: usize) -> Option<f64>;
}

/// What [`eval_each`] reports on its way.
#[derive(Clone, Copy, Debug)]
pub enum Event<'e> {
    /// This name (or `name[i]`) has no value: the expression has none either.
    Missing(&'e Expr),
    /// This subexpression's operands are finite and it is not (the innermost non-finite
    /// subexpression on its path): its value.
    NonFinite(&'e Expr, f64),
}

/// Why an expression has no number.
#[derive(Clone, Debug, PartialEq)]
pub enum EvalError {
    /// It reads a name with no value here; `index` for `name[i]`.
    Missing {
        name: String,
        index: Option<usize>,
        span: Span,
    },
    /// A subexpression (at `span`) evaluates to `value`, NaN or infinite.
    NonFinite { value: f64, span: Span },
}

impl EvalError {
    /// Where in the spec's text the problem is.
    pub fn span(&self) -> Span {
        match self {
            EvalError::Missing { span, .. } | EvalError::NonFinite { span, .. } => *span,
        }
    }
}

impl std::fmt::Display for EvalError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EvalError::Missing {
                name, index: None, ..
            } => write!(f, "`{name}` has no value"),
            EvalError::Missing {
                name,
                index: Some(i),
                ..
            } => write!(f, "`{name}[{i}]` has no value"),
            EvalError::NonFinite { value, .. } => write!(f, "evaluates to {value}"),
        }
    }
}

impl std::error::Error for EvalError {}

/// The value of `e`, a finite number, or the first problem met (in evaluation order: operands
/// left to right, innermost first).
pub fn eval(e: &Expr, names: &dyn Names) -> Result<f64, EvalError> {
    let mut first = None;
    let v = eval_each(e, names, &mut |ev| {
        if first.is_none() {
            first = Some(match ev {
                Event::Missing(at) => {
                    let (name, index) = match &at.kind {
                        ExprKind::Index(n, i, _) => (n.clone(), Some(*i)),
                        ExprKind::Name(n) => (n.clone(), None),
                        _ => (String::new(), None),
                    };
                    EvalError::Missing {
                        name,
                        index,
                        span: at.span,
                    }
                }
                Event::NonFinite(at, value) => EvalError::NonFinite {
                    value,
                    span: at.span,
                },
            });
        }
    });
    match (v, first) {
        (Some(x), _) => Ok(x),
        (None, Some(err)) => Err(err),
        // `eval_each` gives `None` only after an event.
        (None, None) => Err(EvalError::NonFinite {
            value: f64::NAN,
            span: e.span,
        }),
    }
}

/// The value of `e` when every name it reads has one and every subexpression is finite, else
/// `None`. Every operand is evaluated (no short cut), and each problem is reported to `report`:
/// a name with no value, and each innermost non-finite subexpression (its enclosing
/// expressions are then `None` and not reported again).
pub fn eval_each<'e>(
    e: &'e Expr,
    names: &dyn Names,
    report: &mut dyn FnMut(Event<'e>),
) -> Option<f64> {
    let v = match &e.kind {
        ExprKind::Num(x) => return Some(*x),
        ExprKind::Name(n) => {
            let v = names.scalar(n);
            if v.is_none() {
                report(Event::Missing(e));
            }
            return v;
        }
        ExprKind::Index(n, i, _) => {
            let v = names.element(n, *i);
            if v.is_none() {
                report(Event::Missing(e));
            }
            return v;
        }
        ExprKind::Neg(a) => -eval_each(a, names, report)?,
        ExprKind::Bin(op, a, b) => {
            let (a, b) = (eval_each(a, names, report), eval_each(b, names, report));
            let (x, y) = (a?, b?);
            match op {
                BinOp::Add => x + y,
                BinOp::Sub => x - y,
                BinOp::Mul => x * y,
                BinOp::Div => x / y,
            }
        }
        ExprKind::Call(f, a) => {
            let x = eval_each(a, names, report)?;
            match f {
                Func::Sin => x.sin(),
                Func::Cos => x.cos(),
                Func::Tan => x.tan(),
                Func::Sqrt => x.sqrt(),
                Func::Exp => x.exp(),
                Func::Ln => x.ln(),
            }
        }
        ExprKind::Powi(a, n) => eval_each(a, names, report)?.powi(*n),
    };
    if v.is_finite() {
        Some(v)
    } else {
        report(Event::NonFinite(e, v));
        None
    }
}

/// Values of a spec's names: its parameters (at their values in the spec), its coordinates at
/// the values given (or none), and every definition that evaluates with those (in the spec's
/// order, which the loader has sorted so that a definition follows what it reads).
#[derive(Clone, Debug, Default)]
pub struct Env {
    scalars: HashMap<String, f64>,
    vectors: HashMap<String, Vec<Option<f64>>>,
}

impl Names for Env {
    fn scalar(&self, name: &str) -> Option<f64> {
        self.scalars.get(name).copied()
    }
    fn element(&self, name: &str, i: usize) -> Option<f64> {
        self.vectors.get(name)?.get(i).copied().flatten()
    }
}

impl Env {
    /// An empty environment: every name has no value.
    pub fn new() -> Env {
        Env::default()
    }

    /// The spec's parameters, joint angles at `theta` and deflections at `e` (`None`: the
    /// coordinates have no value, so that only what reads none of them evaluates), then its
    /// definitions.
    pub fn of_spec(spec: &Spec, coordinates: Option<(&[f64], &[f64])>) -> Env {
        let mut env = Env::new();
        for p in &spec.parameters {
            env.set(&p.name, p.value);
        }
        if let Some((theta, e)) = coordinates {
            for (c, x) in spec.joints.iter().zip(theta) {
                env.set(&c.name, *x);
            }
            for (c, x) in spec.deflections.iter().zip(e) {
                env.set(&c.name, *x);
            }
        }
        for d in &spec.definitions {
            match &d.value {
                Value::Scalar(x) => {
                    if let Ok(v) = eval(x, &env) {
                        env.set(&d.name, v);
                    }
                }
                Value::Vector(xs) => {
                    let v = xs.iter().map(|x| eval(x, &env).ok()).collect();
                    env.vectors.insert(d.name.clone(), v);
                }
                Value::Matrix(_) => {}
            }
        }
        env
    }

    /// Give `name` a value (replacing any).
    pub fn set(&mut self, name: &str, value: f64) {
        self.scalars.insert(name.to_string(), value);
    }

    /// `eval(e, self)`.
    pub fn eval(&self, e: &Expr) -> Result<f64, EvalError> {
        eval(e, self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn expr(text: &str) -> Expr {
        crate::expr::parse(text, 0, true, Span::new(0, text.len())).expect("parses")
    }

    #[test]
    fn arithmetic_and_functions() {
        let mut env = Env::new();
        env.set("a", 2.0);
        env.set("b", 0.5);
        let cases = [
            ("a + b * 3", 3.5),
            ("-(a - b) / b", -3.0),
            ("pow(a, 3) + sqrt(4)", 10.0),
            ("sin(0) + cos(0) + exp(0) + ln(1) + tan(0)", 2.0),
        ];
        for (text, want) in cases {
            assert_eq!(env.eval(&expr(text)).unwrap(), want, "{text}");
        }
    }

    #[test]
    fn problems_are_reported_innermost_and_each() {
        let env = Env::new();
        let e = expr("1 / 0 + ln(0) + x");
        let mut seen = Vec::new();
        assert_eq!(
            eval_each(&e, &env, &mut |ev| seen.push(match ev {
                Event::Missing(_) => "missing".to_string(),
                Event::NonFinite(_, v) => v.to_string(),
            })),
            None
        );
        assert_eq!(seen, ["inf", "-inf", "missing"]);
        assert_eq!(
            env.eval(&e).unwrap_err().to_string(),
            "evaluates to inf",
            "the first problem"
        );
        assert_eq!(
            env.eval(&expr("y[2]")).unwrap_err().to_string(),
            "`y[2]` has no value"
        );
    }
}
