//! Constant evaluation of the model's expressions and physical validation, as part of
//! loading: every subexpression that depends on no coordinate is evaluated, and one that
//! comes out NaN or infinite (`0 / 0`, `ln(0)`, `sqrt(-1)`, `1e308 * 1e308`, a division by a
//! constant zero) is an error at its own span; masses, inertias, stiffnesses, times and driver
//! gains must be positive; values far outside the usual range of SI quantities get warnings.
//! The printed transcription (`[printed]`) is not evaluated: it is evidence, not the model.

use std::collections::HashMap;

use crate::diag::{Diagnostic, ErrorKind, Severity, Span};
use crate::eval::{eval_each, Event, Names};
use crate::expr::Expr;
use crate::units::{parse_unit, Dim};
use crate::{Spec, Value};

/// The values known so far: `None` for what depends on a coordinate (or on something already
/// reported).
#[derive(Default)]
struct Known<'a> {
    scalars: HashMap<&'a str, Option<f64>>,
    vectors: HashMap<&'a str, Vec<Option<f64>>>,
}

impl Names for Known<'_> {
    fn scalar(&self, name: &str) -> Option<f64> {
        self.scalars.get(name).copied().flatten()
    }
    fn element(&self, name: &str, i: usize) -> Option<f64> {
        self.vectors.get(name)?.get(i).copied().flatten()
    }
}

struct Eval<'a> {
    spec: &'a Spec,
    known: Known<'a>,
    out: Vec<Diagnostic>,
}

impl<'a> Eval<'a> {
    /// The constant value of `e` (the shared evaluator, [`crate::eval`]), or `None` when it
    /// reads a coordinate; an error on each innermost constant subexpression that is not
    /// finite.
    fn eval(&mut self, e: &Expr) -> Option<f64> {
        let mut bad: Vec<(Span, f64)> = Vec::new();
        let v = eval_each(e, &self.known, &mut |ev| {
            if let Event::NonFinite(at, x) = ev {
                bad.push((at.span, x));
            }
        });
        for (span, x) in bad {
            let text = self
                .spec
                .source
                .diagnostic(Severity::Error, ErrorKind::NonFinite, span, "")
                .snippet;
            let mut d = self.spec.source.diagnostic(
                Severity::Error,
                ErrorKind::NonFinite,
                span,
                format!("`{text}` is a constant that evaluates to {x}"),
            );
            d.help = Some(
                "a constant subexpression must be finite: check the parameters it reads and divisions by zero"
                    .to_string(),
            );
            self.out.push(d);
        }
        v
    }

    /// Evaluate `e`, and when it is a constant check it with `ok` (its message on failure).
    fn positive(&mut self, e: &Expr, what: &str, allow_zero: bool) {
        if let Some(x) = self.eval(e) {
            let bad = if allow_zero { x < 0.0 } else { x <= 0.0 };
            if bad {
                let cmp = if allow_zero { ">= 0" } else { "> 0" };
                let mut d = self.spec.source.diagnostic(
                    Severity::Error,
                    ErrorKind::Physical,
                    e.span,
                    format!("{what} = {x}: must be {cmp}"),
                );
                d.help = Some("a physical quantity of this kind cannot be negative or zero".into());
                self.out.push(d);
            }
        }
    }
}

impl Eval<'_> {
    /// Every body's mass, position and inertia tensor; every beam's length and stiffnesses.
    fn bodies_and_beams(&mut self, spec: &Spec) {
        for b in &spec.bodies {
            self.positive(&b.mass, &format!("the mass of body `{}`", b.name), false);
            for e in &b.position {
                self.eval(e);
            }
            if let Some(i) = &b.inertia {
                self.inertia(i, b);
            }
        }
        for f in spec.chain.iter().flat_map(|c| &c.frames) {
            if let crate::FrameKind::Beam(beam) = &f.kind {
                let what = format!("chain beam `{}`", f.name);
                self.positive(&beam.length, &format!("the length of {what}"), false);
                for (e, key) in [(&beam.ei_y, "ei.y"), (&beam.ei_z, "ei.z"), (&beam.gj, "gj")] {
                    if let Some(e) = e {
                        self.positive(e, &format!("{what} {key}"), false);
                    }
                }
            }
        }
    }

    /// A body's inertia tensor, when constant: symmetric and positive semi-definite (a point
    /// mass is the zero tensor), else an error at the tensor.
    fn inertia(&mut self, i: &[Expr], b: &crate::Body) {
        let vals: Vec<Option<f64>> = i.iter().map(|e| self.eval(e)).collect();
        let mut m = [0.0f64; 9];
        for (k, v) in vals.iter().enumerate() {
            match v {
                Some(x) => m[k] = *x,
                None => return,
            }
        }
        let scale = m.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        let tol = 1e-12 * scale;
        let asym = [(0, 1), (0, 2), (1, 2)]
            .into_iter()
            .map(|(r, c)| (m[3 * r + c] - m[3 * c + r]).abs())
            .fold(0.0f64, f64::max);
        // Positive semi-definite: every principal minor >= 0 (to round-off).
        let minor2 = |a: usize, c: usize| m[4 * a] * m[4 * c] - m[3 * a + c] * m[3 * c + a];
        let det = m[0] * (m[4] * m[8] - m[5] * m[7]) - m[1] * (m[3] * m[8] - m[5] * m[6])
            + m[2] * (m[3] * m[7] - m[4] * m[6]);
        let psd = [m[0], m[4], m[8]].iter().all(|&x| x >= -tol)
            && [(0, 1), (0, 2), (1, 2)]
                .iter()
                .all(|&(a, c)| minor2(a, c) >= -tol * scale)
            && det >= -tol * scale * scale;
        let problem = if asym > tol {
            Some(format!(
                "is not symmetric (off-diagonal entries differ by {asym:e})"
            ))
        } else if !psd {
            Some("is not positive semi-definite (a negative principal moment)".to_string())
        } else {
            None
        };
        if let (Some(p), Some(first)) = (problem, i.first()) {
            let mut d = self.spec.source.diagnostic(
                Severity::Error,
                ErrorKind::Physical,
                first.span,
                format!("the inertia tensor of body `{}` {p}", b.name),
            );
            d.help = Some(
                "an inertia tensor about the centre of mass is symmetric with principal moments >= 0"
                    .into(),
            );
            self.out.push(d);
        }
    }
}

/// What sign a parameter of this dimension must have.
/// What a parameter with this unit is when its unit says it must be > 0 (`"a mass"`, `"a
/// stiffness"`, …), or `None` (any sign, or no unit). The rule the loader applies to values
/// in the spec; generated code applies it to run-time parameters.
pub fn positive_quantity(unit: Option<&str>) -> Option<&'static str> {
    match parse_unit(unit?).ok().map(sign_of)? {
        Sign::Positive(what) => Some(what),
        _ => None,
    }
}

enum Sign {
    Positive(&'static str),
    /// Negative is plausible (an offset), but unusual for a length: a warning.
    LengthLike,
    Any,
}

fn sign_of(d: Dim) -> Sign {
    let d = d.without_rad();
    let is = |x: [i32; 5]| d == Dim(x);
    if is([0, 1, 0, 0, 0]) {
        Sign::Positive("a mass")
    } else if is([2, 1, 0, 0, 0]) {
        Sign::Positive("an inertia")
    } else if is([0, 1, -2, 0, 0]) || is([2, 1, -2, 0, 0]) || is([3, 1, -2, 0, 0]) {
        Sign::Positive("a stiffness (N/m, N*m/rad, EI or GJ)")
    } else if is([0, 0, 1, 0, 0]) || is([0, 0, -1, 0, 0]) {
        Sign::Positive("a time or a frequency")
    } else if is([0, 0, 1, 1, 0]) || is([2, 1, -2, -1, 0]) {
        Sign::Positive("a driver gain (N*m/V or V*s/rad)")
    } else if is([1, 0, 0, 0, 0]) {
        Sign::LengthLike
    } else {
        Sign::Any
    }
}

/// Errors and warnings of the constant evaluation and the physical checks.
pub(crate) fn check(spec: &Spec) -> Vec<Diagnostic> {
    let mut ev = Eval {
        spec,
        known: Known::default(),
        out: Vec::new(),
    };
    for p in &spec.parameters {
        ev.known.scalars.insert(&p.name, Some(p.value));
        let dim = p.unit.as_deref().and_then(|u| parse_unit(u).ok());
        let warn = |ev: &mut Eval, message: String, help: &str| {
            let mut d = spec.source.diagnostic(
                Severity::Warning,
                ErrorKind::Physical,
                p.value_span,
                message,
            );
            d.help = Some(help.into());
            ev.out.push(d);
        };
        match dim.map(sign_of).unwrap_or(Sign::Any) {
            Sign::Positive(what) if !(p.value > 0.0) => {
                let mut d = spec.source.diagnostic(
                    Severity::Error,
                    ErrorKind::Physical,
                    p.value_span,
                    format!(
                        "parameter `{}` = {} is {what} ({}): it must be > 0",
                        p.name,
                        p.value,
                        p.unit.as_deref().unwrap_or("")
                    ),
                );
                d.help = Some(
                    "masses, inertias, stiffnesses, times and driver gains are positive".into(),
                );
                ev.out.push(d);
            }
            Sign::LengthLike if !(p.value > 0.0) => warn(
                &mut ev,
                format!(
                    "parameter `{}` = {} m is not a positive length",
                    p.name, p.value
                ),
                "fine for an offset; a link length must be > 0",
            ),
            _ => {}
        }
        let a = p.value.abs();
        if a != 0.0 && !(1e-9..=1e9).contains(&a) {
            warn(
                &mut ev,
                format!(
                    "parameter `{}` = {:e} is far outside the usual range of SI values",
                    p.name, p.value
                ),
                "check the unit: values are in SI (m, kg, s, N, V)",
            );
        }
    }
    for c in spec.joints.iter().chain(&spec.deflections) {
        ev.known.scalars.insert(&c.name, None);
    }
    for d in &spec.definitions {
        match &d.value {
            Value::Scalar(e) => {
                let v = ev.eval(e);
                ev.known.scalars.insert(&d.name, v);
            }
            Value::Vector(es) => {
                let vs = es.iter().map(|e| ev.eval(e)).collect();
                ev.known.vectors.insert(&d.name, vs);
            }
            Value::Matrix(rows) => {
                for e in rows.iter().flatten() {
                    ev.eval(e);
                }
            }
        }
    }
    for e in &spec.tip {
        ev.eval(e);
    }
    ev.bodies_and_beams(spec);
    for (i, e) in spec.rotors.iter().enumerate() {
        ev.positive(e, &format!("rotors.inertia[{i}]"), true);
    }
    ev.eval(&spec.elastic);
    for e in &spec.gravity {
        ev.eval(e);
    }
    if let Some(a) = &spec.actuators {
        for (i, e) in a.psi.iter().enumerate() {
            ev.positive(e, &format!("actuators.psi[{i}]"), false);
        }
        for (i, e) in a.omega.iter().enumerate() {
            ev.positive(e, &format!("actuators.omega[{i}]"), false);
        }
    }
    ev.positive(&spec.controller.scale, "controller.scale", false);
    let ts = spec.controller.ts;
    if ts.is_finite() && ts > 0.0 && !(1e-6..=10.0).contains(&ts) {
        let mut d = spec.source.diagnostic(
            Severity::Warning,
            ErrorKind::Physical,
            spec.controller.ts_span,
            format!("controller.Ts = {ts:e} s is far outside the usual range (1 us to 10 s)"),
        );
        d.help = Some("Ts is in seconds: 128 Hz is 0.0078125".into());
        ev.out.push(d);
    }
    ev.out
}
