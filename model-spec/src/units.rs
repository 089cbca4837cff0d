//! Dimensional analysis of a spec: units of parameters, dimensions of every expression.
//!
//! A dimension is a vector of integer exponents over the base dimensions m, kg, s, A and rad.
//! Unit strings of parameters are products and quotients of SI-coherent symbols with integer
//! powers: `m`, `kg`, `s`, `A`, `rad`, `N` (= kg·m·s⁻²), `J` (= N·m), `W` (= J/s),
//! `V` (= kg·m²·s⁻³·A⁻¹), `Pa`, `Hz`, `C`, `ohm`; e.g. `"N*m^2"`, `"V*s/rad"`, `"m/s^2"`,
//! `"1/s"`, `"kg*m^2"`; `""` and `"1"` are dimensionless. A parameter without a `unit` has an
//! unknown dimension and is not checked (it fits anywhere). Coordinates: joints are angles
//! (rad), deflections lengths (m). Number literals are dimensionless, except the literal `0`,
//! which fits any dimension (a structural zero in a matrix).
//!
//! Rules: `+` and `-` need equal dimensions; `*` and `/` add and subtract exponents;
//! `pow(x, n)` multiplies them by n; `sqrt` halves them (an odd exponent is an error);
//! `sin cos tan exp ln` need a dimensionless argument (an angle in rad is dimensionless for
//! this purpose) and return a dimensionless value.
//!
//! **The radian.** rad is tracked as a pseudo-dimension so that, e.g., Ω in V·s/rad times θ̇ in
//! rad/s gives V. But SI counts rad as 1 (m/m), and trigonometry and the slaved deflection
//! angles of a lumped model (φ = K·e/L, a ratio) mix angles with plain numbers. The rule:
//! two dimensions are *compatible* when their m, kg, s, A exponents are equal and their rad
//! exponents are equal **or one of them is 0** (a plain ratio stands for an angle); a sum of
//! compatible terms keeps the non-zero rad exponent. So `theta1 + 0.5` and `L·(C3 − φ·S3)` are
//! fine, while `V*s/rad` against `V*s/rad^2` is a mismatch. A transcendental function takes an
//! argument whose m, kg, s, A exponents are 0 and whose rad exponent is 0 or 1.
//!
//! Definitions have the dimension inferred from their expression (per entry for a vector).
//! The model's slots have expected dimensions: tip and body positions m, masses kg, rotor
//! inertias kg·m²(/rad²), the elastic energy J, gravity m/s², Ψ N·m/V(/rad), Ω V·s/rad, the
//! scale factor k N/m (energy per deflection²), `controller.Ts` s. Mismatches in the model are
//! errors (the loader fails on them: the code is generated from the model); in a printed
//! transcription they are warnings, findings about the source.
//!
//! This file is long: the unit algebra and the dimensional analysis of every section of a spec,
//! which share one checker.

use std::collections::BTreeMap;
use std::fmt;

use crate::diag::{Diagnostic, ErrorKind, Severity, Source, Span};
use crate::expr::{BinOp, Expr, ExprKind, Func};
use crate::{Spec, Value};

/// Names of the base dimensions, in the order of [`Dim`]'s exponents.
pub const BASE: [&str; 5] = ["m", "kg", "s", "A", "rad"];

/// Exponents over (m, kg, s, A, rad).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Dim(pub [i32; 5]);

impl Dim {
    pub const ONE: Dim = Dim([0, 0, 0, 0, 0]);
    pub const M: Dim = Dim([1, 0, 0, 0, 0]);
    pub const KG: Dim = Dim([0, 1, 0, 0, 0]);
    pub const S: Dim = Dim([0, 0, 1, 0, 0]);
    pub const A: Dim = Dim([0, 0, 0, 1, 0]);
    pub const RAD: Dim = Dim([0, 0, 0, 0, 1]);
    /// N = kg·m·s⁻²
    pub const N: Dim = Dim([1, 1, -2, 0, 0]);
    /// J = N·m
    pub const J: Dim = Dim([2, 1, -2, 0, 0]);
    /// V = kg·m²·s⁻³·A⁻¹
    pub const V: Dim = Dim([2, 1, -3, -1, 0]);

    #[allow(clippy::should_implement_trait)]
    pub fn mul(self, o: Dim) -> Dim {
        let mut r = self.0;
        for (a, b) in r.iter_mut().zip(o.0) {
            *a = a.saturating_add(b);
        }
        Dim(r)
    }
    #[allow(clippy::should_implement_trait)]
    pub fn div(self, o: Dim) -> Dim {
        self.mul(o.powi(-1))
    }
    pub fn powi(self, n: i32) -> Dim {
        Dim(self.0.map(|a| a.saturating_mul(n)))
    }
    /// The square root, when every exponent is even.
    pub fn sqrt(self) -> Option<Dim> {
        self.0
            .iter()
            .all(|a| a % 2 == 0)
            .then(|| Dim(self.0.map(|a| a / 2)))
    }
    /// The same dimension with the rad exponent set to 0.
    pub fn without_rad(self) -> Dim {
        let mut r = self.0;
        r[4] = 0;
        Dim(r)
    }
    pub fn is_dimensionless(self) -> bool {
        self == Dim::ONE
    }
    /// A valid argument of a transcendental function: a plain number or an angle.
    pub fn is_angle_like(self) -> bool {
        self.without_rad().is_dimensionless() && (self.0[4] == 0 || self.0[4] == 1)
    }
    /// Equal up to the radian rule of the module documentation.
    pub fn compatible(self, o: Dim) -> bool {
        self.without_rad() == o.without_rad()
            && (self.0[4] == o.0[4] || self.0[4] == 0 || o.0[4] == 0)
    }
    /// The dimension of a sum of two compatible terms (the non-zero rad exponent wins).
    pub fn join(self, o: Dim) -> Dim {
        if self.0[4] == 0 {
            o
        } else {
            self
        }
    }
    /// A name for messages: the base form, with a familiar unit beside it when there is one,
    /// e.g. `kg*m/s^2 (N)`.
    pub fn describe(self) -> String {
        const NAMED: [(&str, Dim); 10] = [
            ("N", Dim::N),
            ("J = N*m", Dim::J),
            ("N/m", Dim([0, 1, -2, 0, 0])),
            ("N*m^2", Dim([3, 1, -2, 0, 0])),
            ("V", Dim::V),
            ("N*m/V", Dim([0, 0, 1, 1, 0])),
            ("N*m/(V*rad)", Dim([0, 0, 1, 1, -1])),
            ("V*s/rad", Dim([2, 1, -2, -1, -1])),
            ("W", Dim([2, 1, -3, 0, 0])),
            ("Pa", Dim([-1, 1, -2, 0, 0])),
        ];
        match NAMED.iter().find(|(_, d)| *d == self) {
            Some((n, _)) => format!("{self} ({n})"),
            None => self.to_string(),
        }
    }
}

impl fmt::Display for Dim {
    /// `kg*m^2/s^2`, `1/s`, `m/rad`, `1`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // Display order: kg, m, s, A, rad.
        const ORDER: [usize; 5] = [1, 0, 2, 3, 4];
        let part = |i: usize, e: i32| {
            if e == 1 {
                BASE[i].to_string()
            } else {
                format!("{}^{e}", BASE[i])
            }
        };
        let num: Vec<String> = ORDER
            .iter()
            .filter(|&&i| self.0[i] > 0)
            .map(|&i| part(i, self.0[i]))
            .collect();
        let den: Vec<String> = ORDER
            .iter()
            .filter(|&&i| self.0[i] < 0)
            .map(|&i| part(i, -self.0[i]))
            .collect();
        let num = if num.is_empty() {
            "1".to_string()
        } else {
            num.join("*")
        };
        match den.len() {
            0 => write!(f, "{num}"),
            1 => write!(f, "{num}/{}", den[0]),
            _ => write!(f, "{num}/({})", den.join("*")),
        }
    }
}

/// A unit string that does not parse: the message and the byte range inside the string.
#[derive(Clone, Debug, PartialEq)]
pub struct UnitError {
    pub message: String,
    pub at: std::ops::Range<usize>,
    pub help: Option<String>,
}

/// The symbols a unit string may use, with their dimensions.
pub const UNIT_SYMBOLS: [(&str, Dim); 14] = [
    ("m", Dim::M),
    ("kg", Dim::KG),
    ("s", Dim::S),
    ("A", Dim::A),
    ("rad", Dim::RAD),
    ("N", Dim::N),
    ("J", Dim::J),
    ("W", Dim([2, 1, -3, 0, 0])),
    ("V", Dim::V),
    ("Pa", Dim([-1, 1, -2, 0, 0])),
    ("Hz", Dim([0, 0, -1, 0, 0])),
    ("C", Dim([0, 0, 1, 1, 0])),
    ("ohm", Dim([2, 1, -3, -2, 0])),
    ("Ohm", Dim([2, 1, -3, -2, 0])),
];

/// Parse a unit string (see the module documentation) into a dimension.
pub fn parse_unit(s: &str) -> Result<Dim, UnitError> {
    let mut p = UnitParser {
        s: s.as_bytes(),
        text: s,
        i: 0,
    };
    p.skip_ws();
    if p.i == p.s.len() {
        return Ok(Dim::ONE);
    }
    let d = p.product()?;
    p.skip_ws();
    if p.i < p.s.len() {
        return Err(p.err_here("unexpected text in unit", None));
    }
    Ok(d)
}

struct UnitParser<'a> {
    s: &'a [u8],
    text: &'a str,
    i: usize,
}

impl UnitParser<'_> {
    fn skip_ws(&mut self) {
        while self.i < self.s.len() && self.s[self.i].is_ascii_whitespace() {
            self.i += 1;
        }
    }
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }
    /// The character at the cursor (whole, when not ASCII).
    fn here(&self) -> std::ops::Range<usize> {
        let len = self.text[self.i..]
            .chars()
            .next()
            .map_or(1, |c| c.len_utf8());
        self.i..(self.i + len).min(self.s.len()).max(self.i)
    }
    fn err_here(&self, msg: &str, help: Option<&str>) -> UnitError {
        UnitError {
            message: msg.to_string(),
            at: self.here(),
            help: help.map(str::to_string),
        }
    }
    fn mul_sep(&mut self) -> Option<bool> {
        // Some(true): '*' or '·' (or a space between factors); Some(false): '/'.
        self.skip_ws();
        if self.text[self.i..].starts_with('·') {
            self.i += '·'.len_utf8();
            return Some(true);
        }
        match self.peek() {
            Some(b'*') => {
                self.i += 1;
                Some(true)
            }
            Some(b'/') => {
                self.i += 1;
                Some(false)
            }
            Some(c) if c.is_ascii_alphabetic() || c == b'(' => Some(true),
            _ => None,
        }
    }
    fn product(&mut self) -> Result<Dim, UnitError> {
        let mut d = self.factor()?;
        while let Some(mul) = self.mul_sep() {
            let f = self.factor()?;
            d = if mul { d.mul(f) } else { d.div(f) };
        }
        Ok(d)
    }
    fn factor(&mut self) -> Result<Dim, UnitError> {
        self.skip_ws();
        let base = match self.peek() {
            Some(b'(') => {
                self.i += 1;
                let d = self.product()?;
                self.skip_ws();
                if self.peek() != Some(b')') {
                    return Err(self.err_here("expected `)` in unit", None));
                }
                self.i += 1;
                d
            }
            Some(b'1') => {
                self.i += 1;
                Dim::ONE
            }
            Some(c) if c.is_ascii_alphabetic() => {
                let start = self.i;
                while self.peek().is_some_and(|c| c.is_ascii_alphabetic()) {
                    self.i += 1;
                }
                let sym = &self.text[start..self.i];
                match UNIT_SYMBOLS.iter().find(|(n, _)| *n == sym) {
                    Some((_, d)) => *d,
                    None => {
                        let help = if sym.len() > 1
                            && UNIT_SYMBOLS.iter().any(|(n, _)| sym.starts_with(n))
                        {
                            "write products with `*`, e.g. `N*m`, `V*s/rad`; units are SI-coherent: m kg s A rad N J W V Pa Hz C ohm"
                        } else {
                            "units are SI-coherent (values are SI): m kg s A rad N J W V Pa Hz C ohm, with * / ^n and parentheses"
                        };
                        return Err(UnitError {
                            message: format!("unknown unit `{sym}`"),
                            at: start..self.i,
                            help: Some(help.to_string()),
                        });
                    }
                }
            }
            None => return Err(self.err_here("unit ends where a unit symbol is expected", None)),
            _ => return Err(self.err_here("expected a unit symbol", None)),
        };
        self.skip_ws();
        if self.peek() == Some(b'^') {
            self.i += 1;
            self.skip_ws();
            let paren = self.peek() == Some(b'(');
            if paren {
                self.i += 1;
            }
            let neg = self.peek() == Some(b'-');
            if neg {
                self.i += 1;
            }
            let start = self.i;
            while self.peek().is_some_and(|c| c.is_ascii_digit()) {
                self.i += 1;
            }
            if start == self.i {
                return Err(self.err_here(
                    "the exponent after `^` must be an integer",
                    Some("e.g. m^2, s^-1"),
                ));
            }
            let n: i32 = self.text[start..self.i]
                .parse()
                .ok()
                .filter(|n: &i32| n.unsigned_abs() <= crate::limits::MAX_POW_EXPONENT as u32)
                .ok_or_else(|| UnitError {
                    message: format!(
                        "exponent out of range (|n| <= {})",
                        crate::limits::MAX_POW_EXPONENT
                    ),
                    at: start..self.i,
                    help: None,
                })?;
            if paren {
                if self.peek() != Some(b')') {
                    return Err(self.err_here("expected `)` after the exponent", None));
                }
                self.i += 1;
            }
            return Ok(base.powi(if neg { -n } else { n }));
        }
        Ok(base)
    }
}

/// What an issue is about.
#[derive(Clone, Debug, PartialEq)]
pub enum IssueKind {
    /// `left ± right` with incompatible dimensions; the span is the right operand's.
    Sum {
        left: (Span, Dim),
        right: (Span, Dim),
    },
    /// A transcendental function of a dimensioned argument; the span is the argument's.
    Transcendental { func: Func, arg: Dim },
    /// `sqrt` of a dimension with an odd exponent; the span is the argument's.
    OddSqrt { arg: Dim },
    /// An expression in a slot of the model with the wrong dimension.
    Expected { found: Dim, expected: Dim },
    /// A unit string that does not parse.
    Unit,
    /// Reads a definition that is itself dimensionally inconsistent (not a diagnostic of its
    /// own: the definition's issue is reported where it is).
    ReadsInconsistent(String),
}

/// A dimensional finding, located in the spec file.
#[derive(Clone, Debug, PartialEq)]
pub struct Issue {
    pub kind: IssueKind,
    pub span: Span,
    pub message: String,
    pub help: Option<String>,
}

impl Issue {
    /// Whether the issue is reported as a diagnostic (not a mere consequence of another).
    pub fn primary(&self) -> bool {
        !matches!(self.kind, IssueKind::ReadsInconsistent(_))
    }
}

/// The dimensions of a name in scope, per entry (a scalar has one), and whether its
/// definition is dimensionally inconsistent.
#[derive(Clone, Debug, PartialEq)]
pub struct Entry {
    pub dims: Vec<Option<Dim>>,
    pub vector: bool,
    pub inconsistent: bool,
}

/// Names with dimensions: parameters, coordinates, definitions.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scope {
    pub names: BTreeMap<String, Entry>,
}

impl Scope {
    fn insert_scalar(&mut self, name: &str, d: Option<Dim>) {
        self.names.insert(
            name.to_string(),
            Entry {
                dims: vec![d],
                vector: false,
                inconsistent: false,
            },
        );
    }

    /// The dimension of an expression (`None`: unknown, or fits any dimension, such as the
    /// literal 0 or a parameter without a unit), with the issues found inside it.
    pub fn infer(&self, e: &Expr) -> (Option<Dim>, Vec<Issue>) {
        let mut issues = Vec::new();
        let d = self.infer_into(e, &mut issues);
        (d, issues)
    }

    fn infer_into(&self, e: &Expr, issues: &mut Vec<Issue>) -> Option<Dim> {
        match &e.kind {
            ExprKind::Num(x) => (*x != 0.0).then_some(Dim::ONE),
            ExprKind::Name(n) => {
                let entry = self.names.get(n)?;
                self.note_inconsistent(n, entry, e.span, issues);
                if entry.vector {
                    None
                } else {
                    entry.dims.first().copied().flatten()
                }
            }
            ExprKind::Index(n, i, s) => {
                let entry = self.names.get(n)?;
                self.note_inconsistent(n, entry, *s, issues);
                entry.dims.get(*i).copied().flatten()
            }
            ExprKind::Neg(a) => self.infer_into(a, issues),
            ExprKind::Bin(op, a, b) => {
                let da = self.infer_into(a, issues);
                let db = self.infer_into(b, issues);
                match op {
                    BinOp::Add | BinOp::Sub => match (da, db) {
                        (Some(x), Some(y)) if x.compatible(y) => Some(x.join(y)),
                        (Some(x), Some(y)) => {
                            let verb = if *op == BinOp::Add { "add" } else { "subtract" };
                            let prep = if *op == BinOp::Add { "to" } else { "from" };
                            issues.push(Issue {
                                kind: IssueKind::Sum {
                                    left: (a.span, x),
                                    right: (b.span, y),
                                },
                                span: b.span,
                                message: format!(
                                    "dimension mismatch: cannot {verb} {} {prep} {}",
                                    y.describe(),
                                    x.describe()
                                ),
                                help: Some(
                                    "the terms of a sum or difference must have the same dimension"
                                        .into(),
                                ),
                            });
                            None
                        }
                        (Some(x), None) | (None, Some(x)) => Some(x),
                        (None, None) => None,
                    },
                    BinOp::Mul => Some(da?.mul(db?)),
                    BinOp::Div => Some(da?.div(db?)),
                }
            }
            ExprKind::Call(f, a) => {
                let da = self.infer_into(a, issues);
                if *f == Func::Sqrt {
                    let d = da?;
                    return match d.sqrt() {
                        Some(r) => Some(r),
                        None => {
                            issues.push(Issue {
                                kind: IssueKind::OddSqrt { arg: d },
                                span: a.span,
                                message: format!(
                                    "sqrt of {}: an odd exponent has no square root",
                                    d.describe()
                                ),
                                help: Some(
                                    "the argument of sqrt must have even exponents, e.g. m^2"
                                        .into(),
                                ),
                            });
                            None
                        }
                    };
                }
                if let Some(d) = da {
                    if !d.is_angle_like() {
                        issues.push(Issue {
                            kind: IssueKind::Transcendental { func: *f, arg: d },
                            span: a.span,
                            message: format!(
                                "{} of an argument of dimension {}: the argument must be dimensionless (or an angle in rad)",
                                f.name(),
                                d.describe()
                            ),
                            help: Some("divide by a reference quantity of the same dimension".into()),
                        });
                    }
                }
                Some(Dim::ONE)
            }
            ExprKind::Powi(a, n) => Some(self.infer_into(a, issues)?.powi(*n)),
        }
    }

    fn note_inconsistent(&self, n: &str, entry: &Entry, span: Span, issues: &mut Vec<Issue>) {
        if entry.inconsistent {
            issues.push(Issue {
                kind: IssueKind::ReadsInconsistent(n.to_string()),
                span,
                message: format!("reads `{n}`, which is dimensionally inconsistent"),
                help: None,
            });
        }
    }

    /// Infer a value entry by entry (row-major).
    fn infer_entries(&self, v: &Value) -> Vec<EntryDims> {
        v.entries()
            .into_iter()
            .map(|e| {
                let (dim, issues) = self.infer(e);
                EntryDims { dim, issues }
            })
            .collect()
    }

    /// Infer a value entry by entry and bind it.
    fn bind(&mut self, name: &str, v: &Value, issues: &mut Vec<Issue>) -> Vec<EntryDims> {
        let entries = self.infer_entries(v);
        let inconsistent = entries.iter().any(|e| !e.issues.is_empty());
        for e in &entries {
            issues.extend(e.issues.iter().cloned());
        }
        self.names.insert(
            name.to_string(),
            Entry {
                dims: entries.iter().map(|e| e.dim).collect(),
                vector: matches!(v, Value::Vector(_)),
                inconsistent,
            },
        );
        entries
    }
}

/// The dimension of one entry of a value, with the issues found inside it.
#[derive(Clone, Debug, PartialEq)]
pub struct EntryDims {
    pub dim: Option<Dim>,
    pub issues: Vec<Issue>,
}

impl EntryDims {
    pub fn consistent(&self) -> bool {
        self.issues.is_empty()
    }
}

/// The dimensions of everything in a spec.
#[derive(Clone, Debug, Default)]
pub struct Analysis {
    /// Per parameter: its dimension (`None` without a unit, or with one that does not parse).
    pub parameters: BTreeMap<String, Option<Dim>>,
    /// The model's scope: parameters, coordinates and definitions.
    pub scope: Scope,
    /// The printed transcription's scope: parameters, coordinates and printed definitions.
    pub printed_scope: Scope,
    pub definitions: BTreeMap<String, Vec<EntryDims>>,
    pub printed_definitions: BTreeMap<String, Vec<EntryDims>>,
    /// Printed quantities, entries in row-major order.
    pub printed_quantities: BTreeMap<String, Vec<EntryDims>>,
    /// Issues of the model (parameters, definitions and the model's slots).
    pub model_issues: Vec<Issue>,
    /// Issues of the printed transcription.
    pub printed_issues: Vec<Issue>,
}

/// The dimension expected of a generalised coordinate's rate-free quantity: joints rad,
/// deflections m (a chain beam's `twist`, rad).
pub fn coordinate_dims(spec: &Spec) -> Vec<Dim> {
    spec.joints
        .iter()
        .map(|_| Dim::RAD)
        .chain(
            spec.deflections
                .iter()
                .map(|c| deflection_dim(spec, &c.name)),
        )
        .collect()
}

/// A deflection is a length, unless a chain beam owns it as its twist (an angle).
fn deflection_dim(spec: &Spec, name: &str) -> Dim {
    let twist =
        spec.chain.iter().flat_map(|c| &c.frames).any(
            |f| matches!(&f.kind, crate::FrameKind::Beam(b) if b.twist.as_deref() == Some(name)),
        );
    if twist {
        Dim::RAD
    } else {
        Dim::M
    }
}

/// Analyse a spec's dimensions.
pub fn analyse(spec: &Spec) -> Analysis {
    let mut a = Analysis::default();
    let base = base_scope(spec, &mut a);
    // The model.
    let mut scope = base.clone();
    let mut issues = Vec::new();
    for d in &spec.definitions {
        let e = scope.bind(&d.name, &d.value, &mut issues);
        a.definitions.insert(d.name.clone(), e);
    }
    model_slots(spec, &mut scope, &mut issues);
    sampling_period_unit(spec, &mut issues);
    a.model_issues.extend(issues);
    a.scope = scope;
    // The printed transcription, in its own scope.
    if let Some(p) = &spec.printed {
        analyse_printed(p, base, &mut a);
    }
    a
}

/// The scope of parameters (with the dimensions of their units; a unit that does not parse is
/// an issue of the model) and coordinates.
fn base_scope(spec: &Spec, a: &mut Analysis) -> Scope {
    let mut base = Scope::default();
    for p in &spec.parameters {
        let d = p.unit.as_ref().and_then(|u| match parse_unit(u) {
            Ok(d) => Some(d),
            Err(err) => {
                a.model_issues.push(Issue {
                    kind: IssueKind::Unit,
                    span: p.unit_span.map_or(p.span, |at| at.at(err.at.clone())),
                    message: format!("parameter `{}`: {} in \"{u}\"", p.name, err.message),
                    help: err.help,
                });
                None
            }
        });
        a.parameters.insert(p.name.clone(), d);
        base.insert_scalar(&p.name, d);
    }
    for c in &spec.joints {
        base.insert_scalar(&c.name, Some(Dim::RAD));
    }
    for c in &spec.deflections {
        base.insert_scalar(&c.name, Some(deflection_dim(spec, &c.name)));
    }
    base
}

/// Checks expressions in the model's slots against their expected dimensions.
struct Slots<'a> {
    scope: &'a Scope,
    issues: &'a mut Vec<Issue>,
}

impl Slots<'_> {
    /// The dimension of `e`; an issue when it is known, consistent and not `expected`.
    fn check(&mut self, e: &Expr, what: &str, expected: Dim) -> Option<Dim> {
        let (d, is) = self.scope.infer(e);
        let bad = !is.is_empty();
        self.issues.extend(is);
        if let (Some(d), false) = (d, bad) {
            if !d.compatible(expected) {
                self.issues.push(Issue {
                    kind: IssueKind::Expected { found: d, expected },
                    span: e.span,
                    message: format!(
                        "{what} has dimension {}, expected {}",
                        d.describe(),
                        expected.describe()
                    ),
                    help: None,
                });
            }
        }
        d
    }

    /// Every entry of a vector slot, named `{what} entry {i}{note}`.
    fn entries(&mut self, es: &[Expr], what: &str, note: &str, expected: Dim) -> Vec<Option<Dim>> {
        es.iter()
            .enumerate()
            .map(|(i, e)| self.check(e, &format!("{what} entry {i}{note}"), expected))
            .collect()
    }
}

/// The slots of the model: tip and body positions, masses, rotor inertias, the energies, the
/// actuator constants and the scale factor. Binds `tip` in `scope`.
fn model_slots(spec: &Spec, scope: &mut Scope, issues: &mut Vec<Issue>) {
    let tip_dims = Slots {
        scope,
        issues: &mut *issues,
    }
    .entries(&spec.tip, "kinematics.tip", " (a position)", Dim::M);
    scope.names.insert(
        "tip".into(),
        Entry {
            dims: tip_dims,
            vector: true,
            inconsistent: false,
        },
    );
    let mut s = Slots { scope, issues };
    for b in &spec.bodies {
        s.check(&b.mass, &format!("body `{}` mass", b.name), Dim::KG);
        s.entries(
            &b.position,
            &format!("body `{}` position", b.name),
            "",
            Dim::M,
        );
        if let Some(i) = &b.inertia {
            let what = format!("body `{}` inertia", b.name);
            s.entries(i, &what, " (kg*m^2)", Dim::KG.mul(Dim::M.powi(2)));
        }
    }
    if let Some(c) = &spec.chain {
        chain_slots(&mut s, c);
    }
    // Energies per generalised coordinate: an inertia is energy / (rate of the joint)^2.
    let per_rad2 = Dim::J.mul(Dim::S.powi(2)).div(Dim::RAD.powi(2));
    s.entries(
        &spec.rotors,
        "rotors.inertia",
        " (kg*m^2 per rad^2)",
        per_rad2,
    );
    s.check(&spec.elastic, "energy.elastic (an energy)", Dim::J);
    let accel = Dim::M.div(Dim::S.powi(2));
    s.entries(&spec.gravity, "energy.gravity", " (an acceleration)", accel);
    if let Some(act) = &spec.actuators {
        // tau = Psi (V_ref - Omega theta_dot): Omega theta_dot is a voltage, Psi V a torque.
        let omega = Dim::V.mul(Dim::S).div(Dim::RAD);
        let psi = Dim::J.div(Dim::RAD).div(Dim::V);
        s.entries(&act.psi, "actuators.psi", " (torque per volt)", psi);
        s.entries(
            &act.omega,
            "actuators.omega",
            " (volt per joint rate)",
            omega,
        );
    }
    // A rigid arm has no fast subsystem for k to scale (its default is the number 1).
    if !spec.deflections.is_empty() {
        s.check(
            &spec.controller.scale,
            "controller.scale (a stiffness: energy per deflection^2)",
            Dim::J.div(Dim::M.powi(2)),
        );
    }
}

/// The chain's own slots: origins m (rpy angles), beam lengths m, stiffnesses N·m², tip
/// rotations dimensionless.
fn chain_slots(s: &mut Slots<'_>, c: &crate::Chain) {
    let n_m2 = Dim::N.mul(Dim::M.powi(2));
    for f in &c.frames {
        let what = format!("chain frame `{}`", f.name);
        s.entries(&f.xyz, &format!("{what} origin.xyz"), " (a length)", Dim::M);
        s.entries(
            &f.rpy,
            &format!("{what} origin.rpy"),
            " (an angle)",
            Dim::RAD,
        );
        if let crate::FrameKind::Beam(b) = &f.kind {
            s.check(&b.length, &format!("{what} length"), Dim::M);
            s.entries(
                &b.rotation,
                &format!("{what} rotation"),
                " (a small angle)",
                Dim::RAD,
            );
            for (e, key) in [(&b.ei_y, "ei.y"), (&b.ei_z, "ei.z"), (&b.gj, "gj")] {
                if let Some(e) = e {
                    s.check(e, &format!("{what} {key} (N*m^2)"), n_m2);
                }
            }
        }
    }
}

/// The unit of `controller.Ts`, when the spec writes one: a time.
fn sampling_period_unit(spec: &Spec, issues: &mut Vec<Issue>) {
    let c = &spec.controller;
    let (Some(u), Some(at)) = (&c.ts_unit, c.ts_unit_span) else {
        return;
    };
    match parse_unit(u) {
        Ok(d) if d.compatible(Dim::S) => {}
        Ok(d) => issues.push(Issue {
            kind: IssueKind::Expected {
                found: d,
                expected: Dim::S,
            },
            span: at.span,
            message: format!(
                "controller.Ts has unit {}, expected s (the sampling period)",
                d.describe()
            ),
            help: None,
        }),
        Err(err) => issues.push(Issue {
            kind: IssueKind::Unit,
            span: at.at(err.at.clone()),
            message: format!("controller.Ts: {} in \"{u}\"", err.message),
            help: err.help,
        }),
    }
}

/// The printed transcription's definitions and quantities, in its own scope.
fn analyse_printed(p: &crate::Printed, base: Scope, a: &mut Analysis) {
    let mut pscope = base;
    let mut issues = Vec::new();
    for d in &p.definitions {
        let e = pscope.bind(&d.name, &d.value, &mut issues);
        a.printed_definitions.insert(d.name.clone(), e);
    }
    for q in &p.quantities {
        let entries = pscope.infer_entries(&q.value);
        for e in &entries {
            issues.extend(e.issues.iter().cloned());
        }
        a.printed_quantities.insert(q.name.clone(), entries);
    }
    a.printed_issues = issues;
    a.printed_scope = pscope;
}

fn to_diagnostics(src: &Source, issues: &[Issue], sev: Severity) -> Vec<Diagnostic> {
    let mut seen = std::collections::BTreeSet::new();
    issues
        .iter()
        .filter(|i| i.primary())
        .filter(|i| seen.insert((i.span, i.message.clone())))
        .map(|i| {
            let mut d = src.diagnostic(sev, ErrorKind::Dimension, i.span, i.message.clone());
            d.help = i.help.clone();
            d
        })
        .collect()
}

/// Every dimensional finding of a spec: errors for the model (what code is generated from),
/// warnings for the printed transcription.
pub fn check(spec: &Spec) -> Vec<Diagnostic> {
    let a = analyse(spec);
    let mut d = to_diagnostics(&spec.source, &a.model_issues, Severity::Error);
    d.extend(to_diagnostics(
        &spec.source,
        &a.printed_issues,
        Severity::Warning,
    ));
    d
}

/// The errors of the model part only (the loader fails on them).
pub(crate) fn check_model(spec: &Spec) -> Vec<Diagnostic> {
    let a = analyse(spec);
    to_diagnostics(&spec.source, &a.model_issues, Severity::Error)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_parse() {
        let n = Dim::N;
        assert_eq!(parse_unit("m").unwrap(), Dim::M);
        assert_eq!(parse_unit("N*m^2").unwrap(), n.mul(Dim::M.powi(2)));
        assert_eq!(
            parse_unit("V*s/rad").unwrap(),
            Dim::V.mul(Dim::S).div(Dim::RAD)
        );
        assert_eq!(parse_unit("m/s^2").unwrap(), Dim([1, 0, -2, 0, 0]));
        assert_eq!(parse_unit("N*m/V").unwrap(), Dim([0, 0, 1, 1, 0]));
        assert_eq!(parse_unit("kg*m^2").unwrap(), Dim([2, 1, 0, 0, 0]));
        assert_eq!(parse_unit("1/s").unwrap(), Dim([0, 0, -1, 0, 0]));
        assert_eq!(parse_unit("s^-1").unwrap(), Dim([0, 0, -1, 0, 0]));
        assert_eq!(parse_unit("W/(m*A)").unwrap(), Dim([1, 1, -3, -1, 0]));
        assert_eq!(parse_unit("").unwrap(), Dim::ONE);
        assert_eq!(parse_unit("1").unwrap(), Dim::ONE);
        assert_eq!(parse_unit("N m").unwrap(), Dim::J);
        let e = parse_unit("Nm/V").unwrap_err();
        assert_eq!(e.at, 0..2);
        assert!(e.help.unwrap().contains("N*m"));
        assert!(parse_unit("m^").is_err());
        assert!(parse_unit("m*").is_err());
        assert!(parse_unit("(m").is_err());
        assert!(parse_unit("m)").is_err());
        assert!(parse_unit("é").is_err());
    }

    #[test]
    fn display_and_rules() {
        assert_eq!(Dim::N.to_string(), "kg*m/s^2");
        assert_eq!(Dim::ONE.to_string(), "1");
        assert_eq!(Dim([0, 0, -1, 0, 0]).to_string(), "1/s");
        assert_eq!(Dim::V.to_string(), "kg*m^2/(s^3*A)");
        assert_eq!(Dim::M.div(Dim::RAD).to_string(), "m/rad");
        assert!(Dim::RAD.compatible(Dim::ONE));
        assert!(!Dim::RAD.compatible(Dim::RAD.powi(2)));
        assert!(!Dim::M.compatible(Dim::KG));
        assert!(Dim::RAD.is_angle_like());
        assert!(!Dim::M.is_angle_like());
        assert_eq!(Dim::M.powi(3).sqrt(), None);
        assert_eq!(Dim::M.powi(4).sqrt(), Some(Dim::M.powi(2)));
    }
}
