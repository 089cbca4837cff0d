//! Walks the TOML document (with spans on every value), parses the expressions, then resolves
//! names, detects cycles and checks shapes and settings. Collects every error it can find.

use std::collections::BTreeMap;

use toml::de::{DeArray, DeTable, DeValue};
use toml::Spanned;

use crate::diag::{levenshtein, Diagnostic, ErrorKind, Severity, Source, Span, SpecError};
use crate::expr::{self, Expr};
use crate::{
    Actuators, Body, Controller, Coord, Definition, Parameter, PolePair, Printed, Spec, Value,
};

type V<'i> = Spanned<DeValue<'i>>;

struct Cx<'s> {
    src: &'s Source,
    diags: Vec<Diagnostic>,
}

fn sp<T>(s: &Spanned<T>) -> Span {
    s.span().into()
}

impl<'s> Cx<'s> {
    fn push(
        &mut self,
        sev: Severity,
        kind: ErrorKind,
        span: Span,
        msg: String,
        help: Option<String>,
    ) {
        let mut d = self.src.diagnostic(sev, kind, span, msg);
        d.help = help;
        self.diags.push(d);
    }
    fn error(&mut self, kind: ErrorKind, span: Span, msg: impl Into<String>) {
        self.push(Severity::Error, kind, span, msg.into(), None);
    }
    fn error_help(
        &mut self,
        kind: ErrorKind,
        span: Span,
        msg: impl Into<String>,
        help: impl Into<String>,
    ) {
        self.push(Severity::Error, kind, span, msg.into(), Some(help.into()));
    }
    fn has_errors(&self) -> bool {
        self.diags.iter().any(|d| d.severity == Severity::Error)
    }
    fn loc(&self, span: Span) -> String {
        let (l, c) = self.src.line_col(span.start);
        format!("line {l}, column {c}")
    }

    /// The entries of a table in file order.
    fn entries<'a, 'i>(
        &self,
        t: &'a DeTable<'i>,
    ) -> Vec<(&'a Spanned<std::borrow::Cow<'i, str>>, &'a V<'i>)> {
        let mut v: Vec<_> = t.iter().collect();
        v.sort_by_key(|(k, _)| k.span().start);
        v
    }

    fn check_keys(&mut self, t: &DeTable<'_>, section: &str, allowed: &[&str]) {
        for (k, _) in self.entries(t) {
            if !allowed.contains(&k.get_ref().as_ref()) {
                self.error_help(
                    ErrorKind::UnknownKey,
                    sp(k),
                    format!("unknown key `{}` in {section}", k.get_ref()),
                    format!("expected one of: {}", allowed.join(", ")),
                );
            }
        }
    }

    fn get<'a, 'i>(&self, t: &'a DeTable<'i>, key: &str) -> Option<(Span, &'a V<'i>)> {
        t.iter()
            .find(|(k, _)| k.get_ref() == key)
            .map(|(k, v)| (sp(k), v))
    }

    fn req<'a, 'i>(
        &mut self,
        t: &'a DeTable<'i>,
        key: &str,
        section: &str,
        at: Span,
    ) -> Option<(Span, &'a V<'i>)> {
        let r = self.get(t, key);
        if r.is_none() {
            self.error(
                ErrorKind::MissingKey,
                at,
                format!("missing key `{key}` in {section}"),
            );
        }
        r
    }

    fn table<'a, 'i>(&mut self, v: &'a V<'i>, what: &str) -> Option<&'a DeTable<'i>> {
        match v.get_ref() {
            DeValue::Table(t) => Some(t),
            other => {
                self.error(
                    ErrorKind::WrongType,
                    sp(v),
                    format!("{what} must be a table, found {}", other.type_str()),
                );
                None
            }
        }
    }

    fn array<'a, 'i>(&mut self, v: &'a V<'i>, what: &str) -> Option<&'a DeArray<'i>> {
        match v.get_ref() {
            DeValue::Array(a) => Some(a),
            other => {
                self.error(
                    ErrorKind::WrongType,
                    sp(v),
                    format!("{what} must be an array, found {}", other.type_str()),
                );
                None
            }
        }
    }

    fn string(&mut self, v: &V<'_>, what: &str) -> Option<String> {
        match v.get_ref() {
            DeValue::String(s) => Some(s.to_string()),
            other => {
                self.error(
                    ErrorKind::WrongType,
                    sp(v),
                    format!("{what} must be a string, found {}", other.type_str()),
                );
                None
            }
        }
    }

    fn number(&mut self, v: &V<'_>, what: &str) -> Option<f64> {
        let parsed = match v.get_ref() {
            DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
                .ok()
                .map(|x| x as f64),
            DeValue::Float(f) => f.as_str().replace('_', "").parse::<f64>().ok(),
            other => {
                self.error(
                    ErrorKind::WrongType,
                    sp(v),
                    format!("{what} must be a number, found {}", other.type_str()),
                );
                return None;
            }
        };
        match parsed {
            Some(x) if x.is_finite() => Some(x),
            _ => {
                self.error(
                    ErrorKind::NonFinite,
                    sp(v),
                    format!("{what} is not a finite number"),
                );
                None
            }
        }
    }

    /// Where the content of a string token starts, and whether offsets map 1:1.
    fn string_content(&self, span: Span) -> (usize, bool) {
        let text = &self.src.text;
        let raw = text.get(span.start..span.end).unwrap_or("");
        let skip_nl = |o: usize| {
            if text[o..].starts_with("\r\n") {
                o + 2
            } else if text[o..].starts_with('\n') {
                o + 1
            } else {
                o
            }
        };
        if raw.starts_with("'''") {
            (skip_nl(span.start + 3), true)
        } else if raw.starts_with('\'') {
            (span.start + 1, true)
        } else if raw.starts_with("\"\"\"") {
            (skip_nl(span.start + 3), !raw.contains('\\'))
        } else if raw.starts_with('"') {
            (span.start + 1, !raw.contains('\\'))
        } else {
            (span.start, false)
        }
    }

    /// An expression: a string, or a plain number.
    fn expr(&mut self, v: &V<'_>, what: &str) -> Option<Expr> {
        let span = sp(v);
        match v.get_ref() {
            DeValue::String(s) => {
                let (offset, exact) = self.string_content(span);
                match expr::parse(s, offset, exact, span) {
                    Ok(e) => Some(e),
                    Err(e) => {
                        self.push(
                            Severity::Error,
                            e.kind,
                            e.span,
                            format!("{what}: {}", e.message),
                            e.help,
                        );
                        None
                    }
                }
            }
            DeValue::Integer(_) | DeValue::Float(_) => {
                let x = self.number(v, what)?;
                Some(Expr {
                    kind: crate::ExprKind::Num(x),
                    span,
                })
            }
            other => {
                self.error(
                    ErrorKind::WrongType,
                    span,
                    format!(
                        "{what} must be an expression string, found {}",
                        other.type_str()
                    ),
                );
                None
            }
        }
    }

    fn expr_vec(&mut self, v: &V<'_>, what: &str, len: Option<(usize, &str)>) -> Option<Vec<Expr>> {
        let a = self.array(v, what)?;
        if let Some((n, why)) = len {
            if a.len() != n {
                self.error(
                    ErrorKind::Shape,
                    sp(v),
                    format!("{what} has {} entries, expected {n} ({why})", a.len()),
                );
                return None;
            }
        }
        let mut out = Vec::new();
        let mut ok = true;
        for (i, e) in a.iter().enumerate() {
            match self.expr(e, &format!("{what} entry {i}")) {
                Some(x) => out.push(x),
                None => ok = false,
            }
        }
        ok.then_some(out)
    }

    fn numbers(&mut self, v: &V<'_>, what: &str, n: usize, why: &str) -> Option<Vec<f64>> {
        let a = self.array(v, what)?;
        if a.len() != n {
            self.error(
                ErrorKind::Shape,
                sp(v),
                format!("{what} has {} entries, expected {n} ({why})", a.len()),
            );
            return None;
        }
        let mut out = Vec::new();
        for (i, e) in a.iter().enumerate() {
            out.push(self.number(e, &format!("{what} entry {i}"))?);
        }
        Some(out)
    }

    /// A definition value: string (scalar), array of strings (vector), array of arrays (matrix).
    fn value(&mut self, v: &V<'_>, what: &str, allow_matrix: bool) -> Option<Value> {
        match v.get_ref() {
            DeValue::Array(a) => {
                let nested = a.iter().any(|e| matches!(e.get_ref(), DeValue::Array(_)));
                if !nested {
                    if a.is_empty() {
                        self.error(
                            ErrorKind::Shape,
                            sp(v),
                            format!("{what} is an empty vector"),
                        );
                        return None;
                    }
                    return self.expr_vec(v, what, None).map(Value::Vector);
                }
                if !allow_matrix {
                    self.error_help(
                        ErrorKind::Shape,
                        sp(v),
                        format!("{what} is a matrix; definitions are scalars or vectors"),
                        "matrices belong in [printed.quantities]",
                    );
                    return None;
                }
                let mut rows = Vec::new();
                let mut cols: Option<usize> = None;
                let mut ok = true;
                for (i, r) in a.iter().enumerate() {
                    let Some(ra) = self.array(r, &format!("{what} row {}", i + 1)) else {
                        ok = false;
                        continue;
                    };
                    match cols {
                        None => cols = Some(ra.len()),
                        Some(c) if c != ra.len() => {
                            self.error(
                                ErrorKind::Shape,
                                sp(r),
                                format!(
                                    "{what} row {} has {} entries, row 1 has {c}",
                                    i + 1,
                                    ra.len()
                                ),
                            );
                            ok = false;
                            continue;
                        }
                        _ => {}
                    }
                    match self.expr_vec(r, &format!("{what} entry {i}"), None) {
                        Some(x) => rows.push(x),
                        None => ok = false,
                    }
                }
                ok.then_some(Value::Matrix(rows))
            }
            _ => self.expr(v, what).map(Value::Scalar),
        }
    }
}

fn valid_ident(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_')
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
        && s != "_"
}

const RESERVED: [&str; 8] = ["sin", "cos", "tan", "sqrt", "exp", "ln", "pow", "powi"];

pub(crate) fn load(source: Source) -> Result<Spec, SpecError> {
    let mut cx = Cx {
        src: &source,
        diags: Vec::new(),
    };
    let root = match DeTable::parse(&source.text) {
        Ok(t) => t,
        Err(e) => {
            let span = e.span().map(Span::from).unwrap_or_default();
            let msg = e.message().trim().to_string();
            cx.error(ErrorKind::TomlSyntax, span, format!("TOML: {msg}"));
            return Err(SpecError {
                diagnostics: cx.diags,
            });
        }
    };
    let root = root.get_ref();
    let top = Span::new(0, 0);
    cx.check_keys(
        root,
        "the spec",
        &[
            "model",
            "coordinates",
            "parameters",
            "definitions",
            "kinematics",
            "bodies",
            "rotors",
            "energy",
            "actuators",
            "controller",
            "printed",
        ],
    );

    // [model]
    let mut name = String::from("model");
    let mut title = None;
    let mut reference = None;
    if let Some((ks, v)) = cx.req(root, "model", "the spec", top) {
        if let Some(t) = cx.table(v, "[model]") {
            cx.check_keys(t, "[model]", &["name", "title", "reference"]);
            if let Some((_, n)) = cx.req(t, "name", "[model]", ks) {
                if let Some(s) = cx.string(n, "model.name") {
                    if valid_ident(&s) && syn::parse_str::<syn::Ident>(&s).is_ok() {
                        name = s;
                    } else {
                        cx.error(
                            ErrorKind::InvalidName,
                            sp(n),
                            format!("model.name `{s}` is not an identifier or is a Rust keyword (it names the generated module)"),
                        );
                    }
                }
            }
            title = cx
                .get(t, "title")
                .and_then(|(_, v)| cx.string(v, "model.title"));
            reference = cx
                .get(t, "reference")
                .and_then(|(_, v)| cx.string(v, "model.reference"));
        }
    }

    // Names in the main scope, for duplicate detection: name -> span of first definition.
    let mut names: BTreeMap<String, Span> = BTreeMap::new();
    let declare = |cx: &mut Cx, n: &str, span: Span, names: &mut BTreeMap<String, Span>| -> bool {
        if !valid_ident(n) {
            cx.error(
                ErrorKind::InvalidName,
                span,
                format!(
                    "`{n}` is not a valid name (letters, digits, _; not starting with a digit)"
                ),
            );
            return false;
        }
        if RESERVED.contains(&n) {
            cx.error(
                ErrorKind::InvalidName,
                span,
                format!("`{n}` is reserved (a function name)"),
            );
            return false;
        }
        // Expressions are parsed as Rust expressions and compiled to Rust: a keyword (`use`,
        // `type`, `self`, `match`, …) can be neither.
        if syn::parse_str::<syn::Ident>(n).is_err() {
            cx.error_help(
                ErrorKind::InvalidName,
                span,
                format!("`{n}` is reserved (a Rust keyword)"),
                format!("rename it, e.g. `{n}_`"),
            );
            return false;
        }
        if let Some(first) = names.get(n) {
            let at = cx.loc(*first);
            cx.error(
                ErrorKind::DuplicateName,
                span,
                format!("duplicate name `{n}` (first defined at {at})"),
            );
            return false;
        }
        names.insert(n.to_string(), span);
        true
    };

    // [coordinates]
    let mut joints = Vec::new();
    let mut deflections = Vec::new();
    let mut coords_span = top;
    // How many joints and deflections the spec declares, valid or not: the shape checks below
    // must not report every vector as too long because one name was rejected.
    let (mut n_r, mut n_f) = (0usize, 0usize);
    if let Some((ks, v)) = cx.req(root, "coordinates", "the spec", top) {
        coords_span = ks;
        if let Some(t) = cx.table(v, "[coordinates]") {
            cx.check_keys(t, "[coordinates]", &["joints", "deflections"]);
            for (key, out, count) in [
                ("joints", &mut joints, &mut n_r),
                ("deflections", &mut deflections, &mut n_f),
            ] {
                if let Some((_, a)) = cx.req(t, key, "[coordinates]", ks) {
                    if let Some(arr) = cx.array(a, &format!("coordinates.{key}")) {
                        *count = arr.len();
                        // A rigid arm has no deflections; every arm has a joint.
                        if arr.is_empty() && key == "joints" {
                            cx.error(
                                ErrorKind::Shape,
                                sp(a),
                                format!("coordinates.{key} is empty"),
                            );
                        }
                        for e in arr.iter() {
                            if let Some(s) = cx.string(e, &format!("a name in coordinates.{key}")) {
                                if declare(&mut cx, &s, sp(e), &mut names) {
                                    out.push(Coord {
                                        name: s,
                                        span: sp(e),
                                    });
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    // [parameters]
    let mut parameters = Vec::new();
    if let Some((_, v)) = cx.req(root, "parameters", "the spec", top) {
        if let Some(t) = cx.table(v, "[parameters]") {
            for (k, pv) in cx.entries(t) {
                let pname = k.get_ref().to_string();
                let what = format!("parameter `{pname}`");
                let mut runtime = false;
                let (value, value_span, unit, psource, printed, note) = match pv.get_ref() {
                    DeValue::Table(pt) => {
                        cx.check_keys(
                            pt,
                            &what,
                            &["value", "unit", "source", "printed", "note", "runtime"],
                        );
                        if let Some((_, rv)) = cx.get(pt, "runtime") {
                            match rv.get_ref() {
                                DeValue::Boolean(b) => runtime = *b,
                                other => cx.error(
                                    ErrorKind::WrongType,
                                    sp(rv),
                                    format!(
                                        "{what} runtime must be true or false, found {}",
                                        other.type_str()
                                    ),
                                ),
                            }
                        }
                        let Some((_, vv)) = cx.req(pt, "value", &what, sp(k)) else {
                            continue;
                        };
                        let Some(value) = cx.number(vv, &format!("{what} value")) else {
                            continue;
                        };
                        let unit = cx.get(pt, "unit").and_then(|(_, u)| cx.string(u, "unit"));
                        let s = cx
                            .get(pt, "source")
                            .and_then(|(_, u)| cx.string(u, "source"));
                        let pr = cx
                            .get(pt, "printed")
                            .and_then(|(_, u)| cx.number(u, "printed"));
                        let note = cx.get(pt, "note").and_then(|(_, u)| cx.string(u, "note"));
                        (value, sp(vv), unit, s, pr, note)
                    }
                    DeValue::Integer(_) | DeValue::Float(_) => {
                        let Some(value) = cx.number(pv, &what) else {
                            continue;
                        };
                        (value, sp(pv), None, None, None, None)
                    }
                    other => {
                        cx.error(
                            ErrorKind::WrongType,
                            sp(pv),
                            format!("{what} must be a number or a table {{ value, unit, source }}, found {}", other.type_str()),
                        );
                        continue;
                    }
                };
                if declare(&mut cx, &pname, sp(k), &mut names) {
                    parameters.push(Parameter {
                        name: pname,
                        span: sp(k),
                        value,
                        value_span,
                        unit,
                        source: psource,
                        printed,
                        note,
                        runtime,
                    });
                }
            }
        }
    }

    // [definitions]
    let mut raw_defs: Vec<(String, Span, Value)> = Vec::new();
    if let Some((_, v)) = cx.get(root, "definitions") {
        if let Some(t) = cx.table(v, "[definitions]") {
            for (k, dv) in cx.entries(t) {
                let dname = k.get_ref().to_string();
                let val = cx.value(dv, &format!("definition `{dname}`"), false);
                if declare(&mut cx, &dname, sp(k), &mut names) {
                    if let Some(val) = val {
                        raw_defs.push((dname, sp(k), val));
                    }
                }
            }
        }
    }

    // [kinematics]
    let mut tip = Vec::new();
    let tip_span;
    if let Some((ks, v)) = cx.req(root, "kinematics", "the spec", top) {
        if let Some(t) = cx.table(v, "[kinematics]") {
            cx.check_keys(t, "[kinematics]", &["tip"]);
            if let Some((_, tv)) = cx.req(t, "tip", "[kinematics]", ks) {
                tip_span = sp(tv);
                tip = cx.expr_vec(tv, "kinematics.tip", None).unwrap_or_default();
                if let Some(a) = tv.get_ref().as_array() {
                    if n_r > 0 && a.len() != n_r {
                        cx.error_help(
                            ErrorKind::Shape,
                            tip_span,
                            format!(
                                "kinematics.tip has {} entries but there are {n_r} joints",
                                a.len()
                            ),
                            "the Cartesian law inverts J_theta = dp/dtheta, which must be square",
                        );
                    }
                }
            }
        }
    }
    let m = if tip.is_empty() { n_r } else { tip.len() };

    // [[bodies]]
    let mut bodies = Vec::new();
    if let Some((_, v)) = cx.req(root, "bodies", "the spec", top) {
        if let Some(a) = cx.array(v, "[[bodies]]") {
            for (i, b) in a.iter().enumerate() {
                let Some(bt) = cx.table(b, &format!("bodies[{i}]")) else {
                    continue;
                };
                cx.check_keys(bt, "[[bodies]]", &["name", "mass", "position"]);
                let bname = cx
                    .get(bt, "name")
                    .and_then(|(_, n)| cx.string(n, "body name"))
                    .unwrap_or_else(|| format!("body{i}"));
                let what = format!("body `{bname}`");
                let mass = cx
                    .req(bt, "mass", &what, sp(b))
                    .and_then(|(_, mv)| cx.expr(mv, &format!("{what} mass")));
                let pos = cx.req(bt, "position", &what, sp(b)).and_then(|(_, pv)| {
                    cx.expr_vec(
                        pv,
                        &format!("{what} position"),
                        Some((m, "the dimension of the tip")),
                    )
                });
                if let (Some(mass), Some(position)) = (mass, pos) {
                    bodies.push(Body {
                        name: bname,
                        span: sp(b),
                        mass,
                        position,
                    });
                }
            }
        }
    }

    // [rotors]
    let mut rotors = Vec::new();
    if let Some((ks, v)) = cx.get(root, "rotors") {
        if let Some(t) = cx.table(v, "[rotors]") {
            cx.check_keys(t, "[rotors]", &["inertia"]);
            if let Some((_, iv)) = cx.req(t, "inertia", "[rotors]", ks) {
                rotors = cx
                    .expr_vec(iv, "rotors.inertia", Some((n_r, "one per joint")))
                    .unwrap_or_default();
            }
        }
    }

    // [energy]
    let mut elastic = None;
    let mut gravity = Vec::new();
    if let Some((ks, v)) = cx.req(root, "energy", "the spec", top) {
        if let Some(t) = cx.table(v, "[energy]") {
            cx.check_keys(t, "[energy]", &["elastic", "gravity"]);
            // A rigid arm (no deflections) stores no elastic energy: the key may be left out.
            if n_f == 0 && cx.get(t, "elastic").is_none() {
                elastic = Some(Expr {
                    kind: crate::ExprKind::Num(0.0),
                    span: ks,
                });
            } else if let Some((_, ev)) = cx.req(t, "elastic", "[energy]", ks) {
                elastic = cx.expr(ev, "energy.elastic");
            }
            if let Some((_, gv)) = cx.req(t, "gravity", "[energy]", ks) {
                gravity = cx
                    .expr_vec(gv, "energy.gravity", Some((m, "the dimension of the tip")))
                    .unwrap_or_default();
            }
        }
    }

    // [actuators]
    let mut actuators = None;
    if let Some((ks, v)) = cx.get(root, "actuators") {
        if let Some(t) = cx.table(v, "[actuators]") {
            cx.check_keys(t, "[actuators]", &["psi", "omega"]);
            let psi = cx
                .req(t, "psi", "[actuators]", ks)
                .and_then(|(_, x)| cx.expr_vec(x, "actuators.psi", Some((n_r, "one per joint"))));
            let omega = cx
                .req(t, "omega", "[actuators]", ks)
                .and_then(|(_, x)| cx.expr_vec(x, "actuators.omega", Some((n_r, "one per joint"))));
            if let (Some(psi), Some(omega)) = (psi, omega) {
                actuators = Some(Actuators { psi, omega });
            }
        }
    }

    // [controller]
    let mut controller = None;
    if let Some((ks, v)) = cx.req(root, "controller", "the spec", top) {
        if let Some(t) = cx.table(v, "[controller]") {
            controller = load_controller(&mut cx, t, ks, n_f, m);
        }
    }

    // [printed]
    let mut printed_raw = None;
    if let Some((_, v)) = cx.get(root, "printed") {
        if let Some(t) = cx.table(v, "[printed]") {
            cx.check_keys(t, "[printed]", &["source", "definitions", "quantities"]);
            let psource = cx
                .get(t, "source")
                .and_then(|(_, s)| cx.string(s, "printed.source"));
            let mut pdefs: Vec<(String, Span, Value)> = Vec::new();
            let mut pq: Vec<(String, Span, Value)> = Vec::new();
            for (key, out, allow_matrix) in [
                ("definitions", &mut pdefs, false),
                ("quantities", &mut pq, true),
            ] {
                if let Some((_, dv)) = cx.get(t, key) {
                    if let Some(dt) = cx.table(dv, &format!("[printed.{key}]")) {
                        for (k, x) in cx.entries(dt) {
                            let n = k.get_ref().to_string();
                            if !valid_ident(&n) {
                                cx.error(
                                    ErrorKind::InvalidName,
                                    sp(k),
                                    format!("`{n}` is not a valid name"),
                                );
                                continue;
                            }
                            if let Some(val) = cx.value(x, &format!("printed `{n}`"), allow_matrix)
                            {
                                out.push((n, sp(k), val));
                            }
                        }
                    }
                }
            }
            printed_raw = Some((psource, pdefs, pq));
        }
    }

    let _ = coords_span;
    if cx.has_errors() {
        return Err(SpecError {
            diagnostics: cx.diags,
        });
    }

    // ---- resolution ----
    let mut scope: BTreeMap<String, Sym> = BTreeMap::new();
    for p in &parameters {
        scope.insert(p.name.clone(), Sym::Param);
    }
    for c in joints.iter().chain(&deflections) {
        scope.insert(c.name.clone(), Sym::Coord);
    }
    let base_scope = scope.clone();
    let definitions = resolve_defs(
        &mut cx,
        &mut scope,
        raw_defs,
        Severity::Error,
        &mut Vec::new(),
    );
    if let Some(first) = names.get("tip") {
        let at = cx.loc(*first);
        cx.error(
            ErrorKind::DuplicateName,
            *first,
            format!(
                "`tip` is the name of kinematics.tip (first used at {at}); choose another name"
            ),
        );
    }
    scope.insert("tip".to_string(), Sym::Tip(tip.len()));
    let tip_depends = tip.iter().any(|e| {
        let mut ns = Vec::new();
        e.names(&mut ns);
        ns.iter().any(|(n, _, _)| match scope.get(n) {
            Some(Sym::Coord) => true,
            Some(Sym::Def(_, _)) => definitions
                .iter()
                .any(|d| &d.name == n && d.depends_on_coordinates),
            _ => false,
        })
    });
    let depends = |e: &Expr, scope: &BTreeMap<String, Sym>, defs: &[Definition]| -> bool {
        let mut ns = Vec::new();
        e.names(&mut ns);
        ns.iter().any(|(n, _, _)| match scope.get(n) {
            Some(Sym::Coord) => true,
            Some(Sym::Def(_, _)) => defs
                .iter()
                .any(|d| &d.name == n && d.depends_on_coordinates),
            Some(Sym::Tip(_)) => tip_depends,
            _ => false,
        })
    };

    let check = |cx: &mut Cx, e: &Expr, what: &str, constant: bool| {
        check_refs(cx, e, &scope, Severity::Error, &mut Vec::new());
        if constant && depends(e, &scope, &definitions) {
            cx.error_help(
                ErrorKind::NotConstant,
                e.span,
                format!("{what} must be constant but depends on a coordinate"),
                "use parameters and definitions of parameters only",
            );
        }
    };
    for e in &tip {
        // The tip may not read itself.
        let mut ns = Vec::new();
        e.names(&mut ns);
        if let Some((_, span, _)) = ns.iter().find(|(n, _, _)| n == "tip") {
            cx.error(
                ErrorKind::CyclicDefinition,
                *span,
                "kinematics.tip reads `tip`: cyclic definition",
            );
        }
        check(&mut cx, e, "kinematics.tip", false);
    }
    for b in &bodies {
        check(&mut cx, &b.mass, &format!("body `{}` mass", b.name), true);
        for e in &b.position {
            check(&mut cx, e, &format!("body `{}` position", b.name), false);
        }
    }
    for e in &rotors {
        check(&mut cx, e, "rotor inertia", true);
    }
    if let Some(e) = &elastic {
        check(&mut cx, e, "energy.elastic", false);
    }
    for e in &gravity {
        check(&mut cx, e, "energy.gravity", true);
    }
    if let Some(a) = &actuators {
        for e in a.psi.iter().chain(&a.omega) {
            check(&mut cx, e, "actuator constant", true);
        }
    }
    if let Some(c) = &controller {
        check(&mut cx, &c.scale, "controller.scale", true);
    }

    let mut warnings = Vec::new();
    let printed = printed_raw.map(|(psource, pdefs, pq)| {
        let mut pscope = base_scope.clone();
        let mut undefined = Vec::new();
        let definitions = resolve_defs(
            &mut cx,
            &mut pscope,
            pdefs,
            Severity::Warning,
            &mut undefined,
        );
        let mut quantities = Vec::new();
        for (n, span, value) in pq {
            for e in value.entries() {
                check_refs(&mut cx, e, &pscope, Severity::Warning, &mut undefined);
            }
            quantities.push(Definition {
                name: n,
                span,
                value,
                depends_on_coordinates: true,
            });
        }
        Printed {
            source: psource,
            definitions,
            quantities,
            undefined,
        }
    });

    if cx.has_errors() {
        return Err(SpecError {
            diagnostics: cx.diags,
        });
    }
    warnings.append(&mut cx.diags);
    let (Some(elastic), Some(controller)) = (elastic, controller) else {
        // Unreachable: a missing key was reported as an error above.
        return Err(SpecError {
            diagnostics: warnings,
        });
    };
    let mut spec = Spec {
        source: source.clone(),
        name,
        title,
        reference,
        joints,
        deflections,
        parameters,
        definitions,
        tip,
        bodies,
        rotors,
        elastic,
        gravity,
        actuators,
        controller,
        printed,
        warnings,
    };
    // Dimensional analysis of the model (what the code is generated from): its errors fail the
    // load. The printed transcription's dimensional findings are `units::check`'s warnings.
    let dimension_errors = crate::units::check_model(&spec);
    if !dimension_errors.is_empty() {
        let mut diagnostics = spec.warnings;
        diagnostics.extend(dimension_errors);
        return Err(SpecError { diagnostics });
    }
    // Constants that are not finite, and physical values out of range.
    let (errors, warnings): (Vec<_>, Vec<_>) = crate::consts::check(&spec)
        .into_iter()
        .partition(|d| d.severity == Severity::Error);
    spec.warnings.extend(warnings);
    if !errors.is_empty() {
        let mut diagnostics = spec.warnings;
        diagnostics.extend(errors);
        return Err(SpecError { diagnostics });
    }
    Ok(spec)
}

fn load_controller(
    cx: &mut Cx,
    t: &DeTable<'_>,
    ks: Span,
    n_f: usize,
    m: usize,
) -> Option<Controller> {
    cx.check_keys(
        t,
        "[controller]",
        &[
            "Ts",
            "scale",
            "poles",
            "KP",
            "KI",
            "voltage_limit",
            "singularity_threshold",
        ],
    );
    let ts = cx.req(t, "Ts", "[controller]", ks).and_then(|(_, v)| {
        let (x, s) = match v.get_ref() {
            DeValue::Table(tt) => {
                cx.check_keys(tt, "controller.Ts", &["value", "unit", "source"]);
                let (_, vv) = cx.req(tt, "value", "controller.Ts", sp(v))?;
                (cx.number(vv, "controller.Ts")?, sp(vv))
            }
            _ => (cx.number(v, "controller.Ts")?, sp(v)),
        };
        if x <= 0.0 {
            cx.error(
                ErrorKind::BadSetting,
                s,
                format!("controller.Ts = {x}: the sampling period must be > 0 s"),
            );
            return None;
        }
        Some((x, s))
    });
    // The scale factor k only scales the fast subsystem: a rigid arm needs none.
    let scale = if n_f == 0 && cx.get(t, "scale").is_none() {
        Some(Expr {
            kind: crate::ExprKind::Num(1.0),
            span: ks,
        })
    } else {
        cx.req(t, "scale", "[controller]", ks)
            .and_then(|(_, v)| cx.expr(v, "controller.scale"))
    };
    let poles = cx.req(t, "poles", "[controller]", ks).and_then(|(_, v)| {
        let a = cx.array(v, "controller.poles")?;
        if a.len() != n_f {
            cx.error_help(
                ErrorKind::Shape,
                sp(v),
                format!("controller.poles has {} pairs, expected {n_f} (one per deflection)", a.len()),
                "write one [re, im] pair per deflection: the poles re +- im j",
            );
            return None;
        }
        let mut out = Vec::new();
        let mut ok = true;
        for (i, p) in a.iter().enumerate() {
            let Some(nums) = cx.numbers(p, &format!("controller.poles[{i}]"), 2, "[re, im]") else {
                ok = false;
                continue;
            };
            let r = nums[0].hypot(nums[1]);
            if r >= 1.0 {
                cx.error_help(
                    ErrorKind::BadSetting,
                    sp(p),
                    format!(
                        "controller.poles[{i}] = {} +- {}j has modulus {r:.6}: poles must lie strictly inside the unit circle",
                        nums[0], nums[1]
                    ),
                    "a discrete-time pole z is stable only for |z| < 1",
                );
                ok = false;
                continue;
            }
            out.push(PolePair { re: nums[0], im: nums[1], span: sp(p) });
        }
        ok.then(|| (out, sp(v)))
    });
    let mut gains = |key: &str| -> Option<Vec<f64>> {
        let (_, v) = cx.req(t, key, "[controller]", ks)?;
        let g = cx.numbers(
            v,
            &format!("controller.{key}"),
            m,
            "the diagonal, one per tip coordinate",
        )?;
        if let Some(i) = g.iter().position(|x| *x <= 0.0) {
            // Point at the offending entry, not at the whole array.
            let at = v
                .get_ref()
                .as_array()
                .and_then(|a| a.get(i))
                .map_or(sp(v), sp);
            cx.error(
                ErrorKind::BadSetting,
                at,
                format!("controller.{key}[{i}] = {}: the gain must be positive definite (every diagonal entry > 0)", g[i]),
            );
            return None;
        }
        Some(g)
    };
    let kp = gains("KP");
    let ki = gains("KI");
    let mut opt_pos = |key: &str| -> Option<f64> {
        let (_, v) = cx.get(t, key)?;
        let x = cx.number(v, &format!("controller.{key}"))?;
        if x <= 0.0 {
            cx.error(
                ErrorKind::BadSetting,
                sp(v),
                format!("controller.{key} = {x} must be > 0"),
            );
            return None;
        }
        Some(x)
    };
    let voltage_limit = opt_pos("voltage_limit");
    let singularity_threshold = opt_pos("singularity_threshold");
    let ((ts, ts_span), scale, (poles, poles_span), kp, ki) = (ts?, scale?, poles?, kp?, ki?);
    Some(Controller {
        ts,
        ts_span,
        scale,
        poles,
        poles_span,
        kp,
        ki,
        voltage_limit,
        singularity_threshold,
    })
}

#[derive(Clone, Debug)]
enum Sym {
    Param,
    Coord,
    /// A definition: its index in the raw list and its length when it is a vector.
    Def(usize, Option<usize>),
    /// `tip`, the vector kinematics.tip (readable by bodies and energies, not by definitions).
    Tip(usize),
}

/// Check every name an expression reads against the scope. Unknown names are reported with
/// `unknown` severity (errors in the model, warnings in a transcription) and collected.
fn check_refs(
    cx: &mut Cx,
    e: &Expr,
    scope: &BTreeMap<String, Sym>,
    unknown: Severity,
    undefined: &mut Vec<(String, Span)>,
) {
    let mut ns = Vec::new();
    e.names(&mut ns);
    for (n, span, idx) in ns {
        match (scope.get(&n), idx) {
            (None, _) => {
                let help = suggest(&n, scope.keys()).map(|s| format!("did you mean `{s}`?"));
                let msg = format!("unknown symbol `{n}`");
                let msg = if unknown == Severity::Warning {
                    format!("{msg} (kept as printed; the transcription cannot be evaluated where it is used)")
                } else {
                    msg
                };
                cx.push(unknown, ErrorKind::UnknownSymbol, span, msg, help);
                undefined.push((n, span));
            }
            (Some(Sym::Def(_, Some(len)) | Sym::Tip(len)), None) => cx.error_help(
                ErrorKind::Shape,
                span,
                format!("`{n}` is a vector of {len} entries, used as a scalar"),
                format!("write {n}[i] with 0 <= i < {len}"),
            ),
            (Some(Sym::Def(_, Some(len)) | Sym::Tip(len)), Some(i)) if i >= *len => cx.error(
                ErrorKind::Shape,
                span,
                format!("index {i} is out of range for `{n}`, a vector of {len} entries"),
            ),
            (Some(Sym::Def(_, None)) | Some(Sym::Param) | Some(Sym::Coord), Some(_)) => cx.error(
                ErrorKind::Shape,
                span,
                format!("`{n}` is a scalar and cannot be indexed"),
            ),
            _ => {}
        }
    }
}

fn suggest<'a>(n: &str, cands: impl Iterator<Item = &'a String>) -> Option<&'a String> {
    let mut best: Option<(usize, &String)> = None;
    for c in cands {
        let d = levenshtein(n, c);
        if d <= 2 && d < n.len() && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, c));
        }
    }
    best.map(|(_, c)| c)
}

/// Resolve a list of definitions in `scope`: check names, detect cycles, sort topologically.
fn resolve_defs(
    cx: &mut Cx,
    scope: &mut BTreeMap<String, Sym>,
    raw: Vec<(String, Span, Value)>,
    unknown: Severity,
    undefined: &mut Vec<(String, Span)>,
) -> Vec<Definition> {
    for (i, (n, span, v)) in raw.iter().enumerate() {
        if scope.contains_key(n) {
            if unknown == Severity::Warning {
                // In a transcription, a definition may not shadow a parameter or coordinate.
                cx.error(
                    ErrorKind::DuplicateName,
                    *span,
                    format!("printed definition `{n}` shadows a parameter or coordinate"),
                );
            }
            continue;
        }
        let len = match v {
            Value::Vector(x) => Some(x.len()),
            _ => None,
        };
        scope.insert(n.clone(), Sym::Def(i, len));
    }
    for (_, _, v) in &raw {
        for e in v.entries() {
            check_refs(cx, e, scope, unknown, undefined);
        }
    }
    // Dependency edges between definitions.
    let deps: Vec<Vec<usize>> = raw
        .iter()
        .map(|(_, _, v)| {
            let mut ns = Vec::new();
            for e in v.entries() {
                e.names(&mut ns);
            }
            let mut d: Vec<usize> = ns
                .iter()
                .filter_map(|(n, _, _)| match scope.get(n) {
                    Some(Sym::Def(j, _)) => Some(*j),
                    _ => None,
                })
                .collect();
            d.sort_unstable();
            d.dedup();
            d
        })
        .collect();
    let direct_coord: Vec<bool> = raw
        .iter()
        .map(|(_, _, v)| {
            let mut ns = Vec::new();
            for e in v.entries() {
                e.names(&mut ns);
            }
            ns.iter()
                .any(|(n, _, _)| matches!(scope.get(n), Some(Sym::Coord)))
        })
        .collect();
    // Iterative DFS: 0 = new, 1 = on stack, 2 = done.
    let mut state = vec![0u8; raw.len()];
    let mut order = Vec::new();
    let mut reported = false;
    for start in 0..raw.len() {
        if state[start] != 0 {
            continue;
        }
        let mut stack: Vec<(usize, usize)> = vec![(start, 0)];
        state[start] = 1;
        while let Some(&mut (node, ref mut next)) = stack.last_mut() {
            if *next < deps[node].len() {
                let child = deps[node][*next];
                *next += 1;
                match state[child] {
                    0 => {
                        state[child] = 1;
                        stack.push((child, 0));
                    }
                    1 if !reported => {
                        let pos = stack.iter().position(|(n, _)| *n == child).unwrap_or(0);
                        let mut path: Vec<&str> = stack[pos..]
                            .iter()
                            .map(|(n, _)| raw[*n].0.as_str())
                            .collect();
                        path.push(&raw[child].0);
                        cx.error(
                            ErrorKind::CyclicDefinition,
                            raw[child].1,
                            format!("cyclic definition: {}", path.join(" -> ")),
                        );
                        reported = true;
                    }
                    _ => {}
                }
            } else {
                state[node] = 2;
                order.push(node);
                stack.pop();
            }
        }
    }
    let mut depends = vec![false; raw.len()];
    for &i in &order {
        depends[i] = direct_coord[i] || deps[i].iter().any(|&j| depends[j]);
    }
    let mut raw: Vec<Option<(String, Span, Value)>> = raw.into_iter().map(Some).collect();
    order
        .into_iter()
        .filter_map(|i| {
            raw[i].take().map(|(name, span, value)| Definition {
                name,
                span,
                value,
                depends_on_coordinates: depends[i],
            })
        })
        .collect()
}
