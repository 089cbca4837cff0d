//! Diagnostics: plain data (kind, message, file, byte span, line, column, offending text),
//! rendered at the edge with a source line and a caret.

use std::fmt;

/// A byte range in the spec file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Span {
    pub start: usize,
    pub end: usize,
}

impl Span {
    pub fn new(start: usize, end: usize) -> Self {
        Span {
            start,
            end: end.max(start),
        }
    }
}

/// Where the text of a string value lies in the file: the span of its content when byte
/// offsets inside the string map 1:1 to the file (`exact`: a one-line string without escapes),
/// else the span of the whole string token.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct TextSpan {
    pub span: Span,
    pub exact: bool,
}

impl TextSpan {
    /// The file span of the byte range `r` of the string's text (the whole token when the
    /// string does not map 1:1).
    pub fn at(&self, r: std::ops::Range<usize>) -> Span {
        if self.exact {
            Span::new(self.span.start + r.start, self.span.start + r.end)
        } else {
            self.span
        }
    }
}

impl From<std::ops::Range<usize>> for Span {
    fn from(r: std::ops::Range<usize>) -> Self {
        Span::new(r.start, r.end)
    }
}

/// What is wrong with a spec.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ErrorKind {
    /// The file could not be read.
    Io,
    /// TOML syntax (reported by the `toml` parser), duplicate keys included.
    TomlSyntax,
    /// A required key is absent.
    MissingKey,
    /// A key that the format does not know.
    UnknownKey,
    /// A value of the wrong TOML type.
    WrongType,
    /// An expression that does not parse.
    ExprSyntax,
    /// An operator outside the expression grammar (`^`, `%`, `==`, ...).
    UnsupportedOperator,
    /// A function outside the expression grammar, or a call with the wrong arity.
    UnsupportedFunction,
    /// A name that is not a parameter, coordinate or definition in scope.
    UnknownSymbol,
    /// The same name defined twice.
    DuplicateName,
    /// Not a valid identifier, or a reserved name.
    InvalidName,
    /// Definitions that depend on each other in a cycle.
    CyclicDefinition,
    /// A vector or matrix of the wrong length or shape, or a vector used as a scalar.
    Shape,
    /// NaN, an infinity, or a literal that overflows.
    NonFinite,
    /// An expression that must be constant depends on a coordinate.
    NotConstant,
    /// A controller setting out of its admissible range.
    BadSetting,
    /// A dimensional inconsistency: a sum of unlike dimensions, a transcendental function of a
    /// dimensioned argument, a unit that does not parse, or a slot of the wrong dimension.
    Dimension,
    /// Beyond a documented limit of the format (file size, expression length, nesting depth,
    /// token length, operator count, `pow` exponent): see `flebot_model_spec::limits`.
    Limit,
    /// A physical value out of its range: a mass, stiffness, inertia, time or driver gain that
    /// is not positive, a length that is zero.
    Physical,
}

impl ErrorKind {
    pub fn code(self) -> &'static str {
        match self {
            ErrorKind::Io => "io",
            ErrorKind::TomlSyntax => "toml-syntax",
            ErrorKind::MissingKey => "missing-key",
            ErrorKind::UnknownKey => "unknown-key",
            ErrorKind::WrongType => "wrong-type",
            ErrorKind::ExprSyntax => "expr-syntax",
            ErrorKind::UnsupportedOperator => "unsupported-operator",
            ErrorKind::UnsupportedFunction => "unsupported-function",
            ErrorKind::UnknownSymbol => "unknown-symbol",
            ErrorKind::DuplicateName => "duplicate-name",
            ErrorKind::InvalidName => "invalid-name",
            ErrorKind::CyclicDefinition => "cyclic-definition",
            ErrorKind::Shape => "shape",
            ErrorKind::NonFinite => "non-finite",
            ErrorKind::NotConstant => "not-constant",
            ErrorKind::BadSetting => "bad-setting",
            ErrorKind::Dimension => "dimension",
            ErrorKind::Limit => "limit",
            ErrorKind::Physical => "physical",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Severity {
    Error,
    Warning,
}

/// One finding about a spec, located in its file.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    pub severity: Severity,
    pub kind: ErrorKind,
    pub message: String,
    pub file: String,
    pub span: Span,
    /// 1-based line of `span.start`.
    pub line: usize,
    /// 1-based column (in characters) of `span.start`.
    pub column: usize,
    /// The offending text (the source under `span`, at most one line of it).
    pub snippet: String,
    /// The whole source line, for rendering.
    pub source_line: String,
    pub help: Option<String>,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let sev = match self.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
        };
        writeln!(
            f,
            "{}:{}:{}: {sev}[{}]: {}",
            self.file,
            self.line,
            self.column,
            self.kind.code(),
            self.message
        )?;
        if !self.source_line.is_empty() {
            let num = self.line.to_string();
            let pad = " ".repeat(num.len());
            writeln!(f, "{pad} |")?;
            writeln!(f, "{num} | {}", self.source_line)?;
            let caret_len = self.snippet.chars().count().max(1);
            writeln!(
                f,
                "{pad} | {}{}",
                " ".repeat(self.column.saturating_sub(1)),
                "^".repeat(caret_len)
            )?;
        }
        if let Some(help) = &self.help {
            writeln!(
                f,
                "{pad} = help: {help}",
                pad = " ".repeat(self.line.to_string().len())
            )?;
        }
        Ok(())
    }
}

/// All the errors (and warnings) found in a spec. Loading fails when any error is present.
#[derive(Clone, Debug, PartialEq)]
pub struct SpecError {
    pub diagnostics: Vec<Diagnostic>,
}

impl SpecError {
    pub fn errors(&self) -> impl Iterator<Item = &Diagnostic> {
        self.diagnostics
            .iter()
            .filter(|d| d.severity == Severity::Error)
    }
    /// The first error (there is always one).
    pub fn first(&self) -> &Diagnostic {
        self.errors().next().unwrap_or(&self.diagnostics[0])
    }
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.errors().count();
        for d in &self.diagnostics {
            write!(f, "{d}")?;
        }
        write!(f, "{n} error{} in spec", if n == 1 { "" } else { "s" })
    }
}

impl std::error::Error for SpecError {}

/// The spec text with its name, for locating spans.
#[derive(Clone, Debug)]
pub struct Source {
    pub name: String,
    pub text: String,
    line_starts: Vec<usize>,
}

impl Source {
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> Self {
        let text = text.into();
        let mut line_starts = vec![0];
        for (i, b) in text.bytes().enumerate() {
            if b == b'\n' {
                line_starts.push(i + 1);
            }
        }
        Source {
            name: name.into(),
            text,
            line_starts,
        }
    }

    /// 1-based line and column (characters) of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let line = match self.line_starts.binary_search(&offset) {
            Ok(i) => i,
            Err(i) => i - 1,
        };
        let start = self.line_starts[line];
        let col = self
            .text
            .get(start..offset)
            .map(|s| s.chars().count())
            .unwrap_or(0);
        (line + 1, col + 1)
    }

    fn line_text(&self, line: usize) -> &str {
        let start = self.line_starts[line - 1];
        let end = self
            .line_starts
            .get(line)
            .copied()
            .unwrap_or(self.text.len());
        self.text[start..end].trim_end_matches(['\n', '\r'])
    }

    pub fn diagnostic(
        &self,
        severity: Severity,
        kind: ErrorKind,
        span: Span,
        message: impl Into<String>,
    ) -> Diagnostic {
        let start = floor_char(&self.text, span.start.min(self.text.len()));
        let end = floor_char(&self.text, span.end.min(self.text.len()).max(start));
        let (line, column) = self.line_col(start);
        let source_line = self.line_text(line).to_string();
        let snippet = self.text[start..end]
            .lines()
            .next()
            .unwrap_or("")
            .to_string();
        Diagnostic {
            severity,
            kind,
            message: message.into(),
            file: self.name.clone(),
            span: Span::new(start, end),
            line,
            column,
            snippet,
            source_line,
            help: None,
        }
    }
}

fn floor_char(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// Edit distance between two names (for "did you mean" hints and the audit's slip search).
pub fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}
