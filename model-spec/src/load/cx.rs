//! The loaders' context: the diagnostics found so far, the names declared in the main scope,
//! and typed access to the TOML document (every value read with its span; a value of the wrong
//! type is reported once, where it is). The spec loader and the experiment loader
//! ([`crate::experiment`], which adds its ranged readers) read through this one context.

use std::collections::BTreeMap;

use toml::de::{DeArray, DeTable, DeValue};
use toml::Spanned;

use crate::diag::{Diagnostic, ErrorKind, Severity, Source, Span, TextSpan};
use crate::expr::{self, Expr};
use crate::{Coord, Value};

pub(crate) type V<'i> = Spanned<DeValue<'i>>;
pub(crate) type Key<'i> = Spanned<std::borrow::Cow<'i, str>>;

pub(crate) struct Cx<'s> {
    pub(crate) src: &'s Source,
    pub(crate) diags: Vec<Diagnostic>,
    /// Names in the main scope, for duplicate detection: name -> span of first definition.
    pub(crate) names: BTreeMap<String, Span>,
}

pub(crate) fn sp<T>(s: &Spanned<T>) -> Span {
    s.span().into()
}

pub(crate) fn valid_ident(s: &str) -> bool {
    let mut c = s.chars();
    matches!(c.next(), Some(ch) if ch.is_ascii_alphabetic() || ch == '_')
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_')
        && s != "_"
}

const RESERVED: [&str; 8] = ["sin", "cos", "tan", "sqrt", "exp", "ln", "pow", "powi"];

/// Where the content of a string token starts, whether offsets inside it map 1:1 to the file
/// (no escapes), and whether it is a multi-line string.
struct StringContent {
    offset: usize,
    exact: bool,
    multiline: bool,
}

impl<'s> Cx<'s> {
    pub(crate) fn new(src: &'s Source) -> Self {
        Cx {
            src,
            diags: Vec::new(),
            names: BTreeMap::new(),
        }
    }
    pub(crate) fn push(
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
    pub(crate) fn error(&mut self, kind: ErrorKind, span: Span, msg: impl Into<String>) {
        self.push(Severity::Error, kind, span, msg.into(), None);
    }
    pub(crate) fn error_help(
        &mut self,
        kind: ErrorKind,
        span: Span,
        msg: impl Into<String>,
        help: impl Into<String>,
    ) {
        self.push(Severity::Error, kind, span, msg.into(), Some(help.into()));
    }
    pub(crate) fn has_errors(&self) -> bool {
        self.diags.iter().any(|d| d.severity == Severity::Error)
    }
    pub(crate) fn loc(&self, span: Span) -> String {
        let (l, c) = self.src.line_col(span.start);
        format!("line {l}, column {c}")
    }

    /// Declare a name of the main scope (coordinate, parameter, definition): it must be a valid
    /// identifier, neither a function name nor a Rust keyword, and not declared before.
    pub(crate) fn declare(&mut self, n: &str, span: Span) -> bool {
        if !valid_ident(n) {
            self.error(
                ErrorKind::InvalidName,
                span,
                format!(
                    "`{n}` is not a valid name (letters, digits, _; not starting with a digit)"
                ),
            );
            return false;
        }
        if RESERVED.contains(&n) {
            self.error(
                ErrorKind::InvalidName,
                span,
                format!("`{n}` is reserved (a function name)"),
            );
            return false;
        }
        // Expressions are parsed as Rust expressions and compiled to Rust: a keyword (`use`,
        // `type`, `self`, `match`, …) can be neither.
        if syn::parse_str::<syn::Ident>(n).is_err() {
            self.error_help(
                ErrorKind::InvalidName,
                span,
                format!("`{n}` is reserved (a Rust keyword)"),
                format!("rename it, e.g. `{n}_`"),
            );
            return false;
        }
        if let Some(first) = self.names.get(n) {
            let at = self.loc(*first);
            self.error(
                ErrorKind::DuplicateName,
                span,
                format!("duplicate name `{n}` (first defined at {at})"),
            );
            return false;
        }
        self.names.insert(n.to_string(), span);
        true
    }

    /// The entries of a table in file order.
    pub(crate) fn entries<'a, 'i>(&self, t: &'a DeTable<'i>) -> Vec<(&'a Key<'i>, &'a V<'i>)> {
        let mut v: Vec<_> = t.iter().collect();
        v.sort_by_key(|(k, _)| k.span().start);
        v
    }

    pub(crate) fn check_keys(&mut self, t: &DeTable<'_>, section: &str, allowed: &[&str]) {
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

    pub(crate) fn get<'a, 'i>(&self, t: &'a DeTable<'i>, key: &str) -> Option<(Span, &'a V<'i>)> {
        t.iter()
            .find(|(k, _)| k.get_ref() == key)
            .map(|(k, v)| (sp(k), v))
    }

    pub(crate) fn req<'a, 'i>(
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

    /// A top-level section `[key]` that must be a table: the span of its key and the table.
    /// A required one that is absent is reported at the start of the file.
    pub(crate) fn section<'a, 'i>(
        &mut self,
        root: &'a DeTable<'i>,
        key: &str,
        required: bool,
    ) -> Option<(Span, &'a DeTable<'i>)> {
        let (ks, v) = if required {
            self.req(root, key, "the spec", Span::new(0, 0))?
        } else {
            self.get(root, key)?
        };
        let t = self.table(v, &format!("[{key}]"))?;
        Some((ks, t))
    }

    pub(crate) fn wrong_type(&mut self, v: &V<'_>, what: &str, expected: &str) {
        self.error(
            ErrorKind::WrongType,
            sp(v),
            format!(
                "{what} must be {expected}, found {}",
                v.get_ref().type_str()
            ),
        );
    }

    pub(crate) fn table<'a, 'i>(&mut self, v: &'a V<'i>, what: &str) -> Option<&'a DeTable<'i>> {
        match v.get_ref() {
            DeValue::Table(t) => Some(t),
            _ => {
                self.wrong_type(v, what, "a table");
                None
            }
        }
    }

    pub(crate) fn array<'a, 'i>(&mut self, v: &'a V<'i>, what: &str) -> Option<&'a DeArray<'i>> {
        match v.get_ref() {
            DeValue::Array(a) => Some(a),
            _ => {
                self.wrong_type(v, what, "an array");
                None
            }
        }
    }

    pub(crate) fn string(&mut self, v: &V<'_>, what: &str) -> Option<String> {
        match v.get_ref() {
            DeValue::String(s) => Some(s.to_string()),
            _ => {
                self.wrong_type(v, what, "a string");
                None
            }
        }
    }

    pub(crate) fn boolean(&mut self, v: &V<'_>, what: &str) -> Option<bool> {
        match v.get_ref() {
            DeValue::Boolean(b) => Some(*b),
            _ => {
                self.wrong_type(v, what, "true or false");
                None
            }
        }
    }

    /// A string with where its text lies in the file (for positions inside it, e.g. in a unit).
    pub(crate) fn text(&mut self, v: &V<'_>, what: &str) -> Option<(String, TextSpan)> {
        let s = self.string(v, what)?;
        Some((s, self.text_span(sp(v))))
    }

    pub(crate) fn number(&mut self, v: &V<'_>, what: &str) -> Option<f64> {
        let parsed = match v.get_ref() {
            DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
                .ok()
                .map(|x| x as f64),
            DeValue::Float(f) => f.as_str().replace('_', "").parse::<f64>().ok(),
            _ => {
                self.wrong_type(v, what, "a number");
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

    /// Where the content of the string token at `span` starts, and how offsets map.
    fn string_content(&self, span: Span) -> StringContent {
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
        let (offset, exact, multiline) = if raw.starts_with("'''") {
            (skip_nl(span.start + 3), true, true)
        } else if raw.starts_with('\'') {
            (span.start + 1, true, false)
        } else if raw.starts_with("\"\"\"") {
            (skip_nl(span.start + 3), !raw.contains('\\'), true)
        } else if raw.starts_with('"') {
            (span.start + 1, !raw.contains('\\'), false)
        } else {
            (span.start, false, false)
        };
        StringContent {
            offset,
            exact,
            multiline,
        }
    }

    /// The text of a one-line string without escapes maps 1:1 to the file; any other string is
    /// located as a whole token.
    fn text_span(&self, span: Span) -> TextSpan {
        let c = self.string_content(span);
        if c.exact && !c.multiline && span.end >= span.start + 2 {
            TextSpan {
                span: Span::new(span.start + 1, span.end - 1),
                exact: true,
            }
        } else {
            TextSpan { span, exact: false }
        }
    }

    /// An expression: a string, or a plain number.
    pub(crate) fn expr(&mut self, v: &V<'_>, what: &str) -> Option<Expr> {
        match v.get_ref() {
            DeValue::Integer(_) | DeValue::Float(_) => {
                let x = self.number(v, what)?;
                Some(Expr {
                    kind: crate::ExprKind::Num(x),
                    span: sp(v),
                })
            }
            _ => self.expr_string(v, what),
        }
    }

    /// An expression that must be a string (the experiment's path: a plain number is refused).
    pub(crate) fn expr_string(&mut self, v: &V<'_>, what: &str) -> Option<Expr> {
        let span = sp(v);
        let DeValue::String(s) = v.get_ref() else {
            self.wrong_type(v, what, "an expression string");
            return None;
        };
        let c = self.string_content(span);
        match expr::parse(s, c.offset, c.exact, span) {
            Ok(e) => Some(e),
            Err(e) => {
                let msg = format!("{what}: {}", e.message);
                self.push(Severity::Error, e.kind, e.span, msg, e.help);
                None
            }
        }
    }

    pub(crate) fn expr_vec(
        &mut self,
        v: &V<'_>,
        what: &str,
        len: Option<(usize, &str)>,
    ) -> Option<Vec<Expr>> {
        let a = self.array(v, what)?;
        if let Some((n, why)) = len {
            if !self.has_len(v, a, what, n, why) {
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

    /// Whether the array `a` (the value `v`) has `n` entries; reports it when not.
    fn has_len(&mut self, v: &V<'_>, a: &DeArray<'_>, what: &str, n: usize, why: &str) -> bool {
        if a.len() != n {
            self.error(
                ErrorKind::Shape,
                sp(v),
                format!("{what} has {} entries, expected {n} ({why})", a.len()),
            );
        }
        a.len() == n
    }

    pub(crate) fn numbers(
        &mut self,
        v: &V<'_>,
        what: &str,
        n: usize,
        why: &str,
    ) -> Option<Vec<f64>> {
        let a = self.array(v, what)?;
        if !self.has_len(v, a, what, n, why) {
            return None;
        }
        let mut out = Vec::new();
        for (i, e) in a.iter().enumerate() {
            out.push(self.number(e, &format!("{what} entry {i}"))?);
        }
        Some(out)
    }

    /// A definition value: string (scalar), array of strings (vector), array of arrays (matrix).
    pub(crate) fn value(&mut self, v: &V<'_>, what: &str, allow_matrix: bool) -> Option<Value> {
        let DeValue::Array(a) = v.get_ref() else {
            return self.expr(v, what).map(Value::Scalar);
        };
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
        self.matrix(a, what).map(Value::Matrix)
    }

    /// The rows of a matrix, each an array of the same length as the first.
    fn matrix(&mut self, a: &DeArray<'_>, what: &str) -> Option<Vec<Vec<Expr>>> {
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
        ok.then_some(rows)
    }
}

/// `[coordinates]`: the joints and the deflections.
#[derive(Default)]
pub(super) struct Coordinates {
    pub(super) joints: Vec<Coord>,
    pub(super) deflections: Vec<Coord>,
    /// How many joints and deflections the spec declares, valid or not: the shape checks of
    /// the other sections must not report every vector as too long because one name was
    /// rejected.
    pub(super) n_r: usize,
    pub(super) n_f: usize,
}

/// A named value before resolution: name, span of the name, value.
pub(super) type RawDef = (String, Span, Value);
