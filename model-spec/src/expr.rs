//! Expressions of a spec: parsed with `syn` (Rust expression syntax) into a small AST whose
//! spans are byte ranges of the spec file.
//!
//! Grammar: number literals, names, `a + b`, `a - b`, `a * b`, `a / b`, `-a`, `(a)`, `v[i]`
//! (element `i`, 0-based, of a vector definition), and the calls `sin`, `cos`, `tan`, `sqrt`,
//! `exp`, `ln` (one argument) and `pow(x, n)` with an integer literal `n`.

use crate::diag::{ErrorKind, Span};
use syn::spanned::Spanned;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Func {
    Sin,
    Cos,
    Tan,
    Sqrt,
    Exp,
    Ln,
}

impl Func {
    pub const ALL: [(&'static str, Func); 6] = [
        ("sin", Func::Sin),
        ("cos", Func::Cos),
        ("tan", Func::Tan),
        ("sqrt", Func::Sqrt),
        ("exp", Func::Exp),
        ("ln", Func::Ln),
    ];
    pub fn name(self) -> &'static str {
        Func::ALL
            .iter()
            .find(|(_, f)| *f == self)
            .map(|(n, _)| *n)
            .unwrap_or("?")
    }
}

/// Names of the functions the grammar knows (for help texts).
pub const FUNCTIONS: &str = "sin, cos, tan, sqrt, exp, ln, pow(x, n)";

#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    Num(f64),
    Name(String),
    /// `v[i]`: the name, the index, and the span of the name.
    Index(String, usize, Span),
    Neg(Box<Expr>),
    Bin(BinOp, Box<Expr>, Box<Expr>),
    Call(Func, Box<Expr>),
    Powi(Box<Expr>, i32),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

impl Expr {
    /// Every name the expression reads, with its span and whether it was indexed.
    pub fn names(&self, out: &mut Vec<(String, Span, Option<usize>)>) {
        match &self.kind {
            ExprKind::Num(_) => {}
            ExprKind::Name(n) => out.push((n.clone(), self.span, None)),
            ExprKind::Index(n, i, s) => out.push((n.clone(), *s, Some(*i))),
            ExprKind::Neg(a) | ExprKind::Call(_, a) | ExprKind::Powi(a, _) => a.names(out),
            ExprKind::Bin(_, a, b) => {
                a.names(out);
                b.names(out);
            }
        }
    }
}

/// An expression error: kind, span in the file, message and optional help.
#[derive(Clone, Debug)]
pub struct ExprError {
    pub kind: ErrorKind,
    pub span: Span,
    pub message: String,
    pub help: Option<String>,
}

/// Parse `text`, whose first byte sits at `offset` in the file. When `exact` is false (a TOML
/// string with escapes), spans inside the text cannot be mapped and every span is the string's.
pub fn parse(text: &str, offset: usize, exact: bool, whole: Span) -> Result<Expr, ExprError> {
    let map = |r: std::ops::Range<usize>| -> Span {
        if exact {
            Span::new(offset + r.start, offset + r.end)
        } else {
            whole
        }
    };
    if text.trim().is_empty() {
        return Err(ExprError {
            kind: ErrorKind::ExprSyntax,
            span: whole,
            message: "empty expression".into(),
            help: None,
        });
    }
    // Bounded before any recursive parser sees it: deep nesting would overflow the stack of
    // the lexer, syn and every pass over the tree, and very long tokens take super-linear time.
    if let Err((r, message, help)) = within_limits(text) {
        return Err(ExprError {
            kind: ErrorKind::Limit,
            span: map(r),
            message,
            help: Some(help),
        });
    }
    // Lex first: a lexing error (an unbalanced delimiter, a stray character) carries the position
    // of the offending character. Through `syn::parse_str` it became "cannot parse string into
    // token stream" with an empty span, and one at byte 0 was taken for the end of input below.
    let tokens: proc_macro2::TokenStream = match text.parse() {
        Ok(t) => t,
        Err(e) => return Err(lex_error(text, e.span().byte_range().start, &map)),
    };
    let parsed: syn::Expr = match syn::parse2(tokens) {
        Ok(e) => e,
        Err(e) => {
            let r = e.span().byte_range();
            let span = if r.start == 0 && r.end == 0 {
                // syn reports "unexpected end of input" at the call site: point at the end.
                let end = text.trim_end().len();
                map(end..end + 1)
            } else {
                map(r)
            };
            return Err(ExprError {
                kind: ErrorKind::ExprSyntax,
                span,
                message: format!("expression syntax: {e}"),
                help: None,
            });
        }
    };
    Lower { map: &map }.lower(&parsed)
}

/// Check `text` against [`crate::limits`] in one linear scan: its length, the nesting depth
/// (brackets, parentheses of calls, and runs of unary minus, which nest like parentheses),
/// the length of each number or name, and the number of binary operators. Returns the byte
/// range at fault, a message and a help text.
fn within_limits(text: &str) -> Result<(), (std::ops::Range<usize>, String, String)> {
    use crate::limits::*;
    if text.len() > MAX_EXPR_BYTES {
        return Err((
            0..text.len().min(40),
            format!(
                "expression of {} bytes: at most {MAX_EXPR_BYTES}",
                text.len()
            ),
            "split it into named [definitions]".into(),
        ));
    }
    let bytes = text.as_bytes();
    let mut brackets = 0usize;
    let mut unary = 0usize;
    let mut operators = 0usize;
    // Whether the last significant character ends an operand (then `-` is binary).
    let mut after_operand = false;
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        if c.is_ascii_alphanumeric() || c == b'_' || c == b'.' || c >= 0x80 {
            let start = i;
            while i < bytes.len() {
                let d = bytes[i];
                let exp_sign = (d == b'+' || d == b'-')
                    && matches!(bytes[i - 1], b'e' | b'E')
                    && bytes[start].is_ascii_digit();
                if d.is_ascii_alphanumeric() || d == b'_' || d == b'.' || d >= 0x80 || exp_sign {
                    i += 1;
                } else {
                    break;
                }
            }
            if i - start > MAX_TOKEN_BYTES {
                return Err((
                    start..i,
                    format!(
                        "a number or name of {} bytes: at most {MAX_TOKEN_BYTES}",
                        i - start
                    ),
                    "write long numbers with an exponent (1.5e-3)".into(),
                ));
            }
            unary = 0;
            after_operand = true;
            continue;
        }
        match c {
            b'(' | b'[' => {
                brackets += 1;
                after_operand = false;
            }
            b')' | b']' => {
                brackets = brackets.saturating_sub(1);
                unary = 0;
                after_operand = true;
            }
            b'-' if !after_operand => unary += 1,
            b'+' | b'-' | b'*' | b'/' => {
                operators += 1;
                after_operand = false;
                if operators > MAX_OPERATORS {
                    return Err((
                        i..i + 1,
                        format!("more than {MAX_OPERATORS} binary operators in one expression"),
                        "split it into named [definitions]".into(),
                    ));
                }
            }
            b',' => after_operand = false,
            _ => {}
        }
        if brackets + unary > MAX_DEPTH {
            return Err((
                i..i + 1,
                format!("expression nested deeper than {MAX_DEPTH} levels"),
                "name the inner parts in [definitions]".into(),
            ));
        }
        i += 1;
    }
    Ok(())
}

/// The error for a text that does not lex, at byte `at` of `text` (where the lexer stopped).
fn lex_error(text: &str, at: usize, map: &dyn Fn(std::ops::Range<usize>) -> Span) -> ExprError {
    let at = (0..=at.min(text.len()))
        .rev()
        .find(|&i| text.is_char_boundary(i))
        .unwrap_or(0);
    let rest = &text[at..];
    let Some(c) = rest.chars().next() else {
        let end = text.trim_end().len();
        return ExprError {
            kind: ErrorKind::ExprSyntax,
            span: map(end..end + 1),
            message: "expression syntax: unexpected end of input".into(),
            help: None,
        };
    };
    let closing = |open: char| match open {
        '(' => ')',
        '[' => ']',
        _ => '}',
    };
    let (message, help) = match c {
        '(' | '[' | '{' => (
            format!("expression syntax: unclosed `{c}`"),
            Some(format!("add the matching `{}`", closing(c))),
        ),
        ')' | ']' | '}' => (
            format!("expression syntax: unmatched `{c}`"),
            Some("every `(` needs a `)` and every `[` a `]`, properly nested".to_string()),
        ),
        '/' if rest.starts_with("/*") => ("expression syntax: unterminated comment".into(), None),
        _ => (
            format!("expression syntax: unexpected character `{c}`"),
            None,
        ),
    };
    ExprError {
        kind: ErrorKind::ExprSyntax,
        span: map(at..at + c.len_utf8()),
        message,
        help,
    }
}

struct Lower<'a> {
    map: &'a dyn Fn(std::ops::Range<usize>) -> Span,
}

impl Lower<'_> {
    fn span_of<T: Spanned>(&self, t: &T) -> Span {
        (self.map)(t.span().byte_range())
    }

    fn err<T: Spanned>(
        &self,
        kind: ErrorKind,
        t: &T,
        message: String,
        help: Option<&str>,
    ) -> ExprError {
        ExprError {
            kind,
            span: self.span_of(t),
            message,
            help: help.map(str::to_string),
        }
    }

    fn lower(&self, e: &syn::Expr) -> Result<Expr, ExprError> {
        let span = self.span_of(e);
        let kind = match e {
            syn::Expr::Lit(l) => ExprKind::Num(self.number(&l.lit)?),
            syn::Expr::Paren(p) => return self.lower(&p.expr).map(|inner| Expr { span, ..inner }),
            syn::Expr::Group(g) => return self.lower(&g.expr),
            syn::Expr::Path(p) => ExprKind::Name(self.ident(&p.path)?),
            syn::Expr::Unary(u) => self.unary(u)?,
            syn::Expr::Binary(b) => self.binary(b)?,
            syn::Expr::Index(ix) => self.index(ix)?,
            syn::Expr::Call(c) => self.call(c)?,
            syn::Expr::MethodCall(m) => {
                return Err(self.err(
                    ErrorKind::UnsupportedFunction,
                    &m.method,
                    format!(
                        "method calls are not part of the grammar (`.{}()`)",
                        m.method
                    ),
                    Some(&format!("call a function instead: {FUNCTIONS}")),
                ))
            }
            other => {
                return Err(self.err(
                    ErrorKind::ExprSyntax,
                    other,
                    "not an arithmetic expression".into(),
                    Some("numbers, names, + - * /, parentheses, v[i] and function calls"),
                ))
            }
        };
        Ok(Expr { kind, span })
    }

    /// `-a` (the only unary operator).
    fn unary(&self, u: &syn::ExprUnary) -> Result<ExprKind, ExprError> {
        match u.op {
            syn::UnOp::Neg(_) => Ok(ExprKind::Neg(Box::new(self.lower(&u.expr)?))),
            _ => Err(self.err(
                ErrorKind::UnsupportedOperator,
                &u.op,
                format!("unsupported unary operator `{}`", tokens(&u.op)),
                Some("only unary minus is allowed"),
            )),
        }
    }

    /// `a + b`, `a - b`, `a * b`, `a / b`.
    fn binary(&self, b: &syn::ExprBinary) -> Result<ExprKind, ExprError> {
        let op = match b.op {
            syn::BinOp::Add(_) => BinOp::Add,
            syn::BinOp::Sub(_) => BinOp::Sub,
            syn::BinOp::Mul(_) => BinOp::Mul,
            syn::BinOp::Div(_) => BinOp::Div,
            syn::BinOp::BitXor(_) => {
                return Err(self.err(
                    ErrorKind::UnsupportedOperator,
                    &b.op,
                    "unsupported operator `^`".into(),
                    Some("write a power as pow(x, n) with an integer n"),
                ))
            }
            _ => {
                return Err(self.err(
                    ErrorKind::UnsupportedOperator,
                    &b.op,
                    format!("unsupported operator `{}`", tokens(&b.op)),
                    Some("the operators are + - * / and unary -"),
                ))
            }
        };
        Ok(ExprKind::Bin(
            op,
            Box::new(self.lower(&b.left)?),
            Box::new(self.lower(&b.right)?),
        ))
    }

    /// The name that `e` must be (a vector that is indexed, a function that is called), or
    /// the error `kind`, `message`, `help` at `e`.
    fn name_of(
        &self,
        e: &syn::Expr,
        kind: ErrorKind,
        message: &str,
        help: &str,
    ) -> Result<String, ExprError> {
        match e {
            syn::Expr::Path(p) => self.ident(&p.path),
            other => Err(self.err(kind, other, message.into(), Some(help))),
        }
    }

    /// `v[i]`: a named vector and an integer literal.
    fn index(&self, ix: &syn::ExprIndex) -> Result<ExprKind, ExprError> {
        let name = self.name_of(
            &ix.expr,
            ErrorKind::ExprSyntax,
            "only a named vector can be indexed",
            "write name[i] with a vector definition `name`",
        )?;
        let i = match &*ix.index {
            syn::Expr::Lit(syn::ExprLit {
                lit: syn::Lit::Int(i),
                ..
            }) if i.suffix().is_empty() => i.base10_parse::<usize>().map_err(|_| {
                self.err(
                    ErrorKind::ExprSyntax,
                    &ix.index,
                    "index is not a valid integer".into(),
                    None,
                )
            })?,
            other => {
                return Err(self.err(
                    ErrorKind::ExprSyntax,
                    other,
                    "an index must be an integer literal".into(),
                    None,
                ))
            }
        };
        Ok(ExprKind::Index(name, i, self.span_of(&*ix.expr)))
    }

    /// `pow(x, n)` (or `powi`) and the one-argument functions of [`Func`].
    fn call(&self, c: &syn::ExprCall) -> Result<ExprKind, ExprError> {
        let fname = self.name_of(
            &c.func,
            ErrorKind::UnsupportedFunction,
            "only named functions can be called",
            FUNCTIONS,
        )?;
        let args: Vec<&syn::Expr> = c.args.iter().collect();
        let arity = |n: usize, what: &str| {
            if args.len() == n {
                Ok(())
            } else {
                Err(self.err(
                    ErrorKind::UnsupportedFunction,
                    c,
                    format!("`{fname}` takes {what}, found {}", args.len()),
                    None,
                ))
            }
        };
        if fname == "pow" || fname == "powi" {
            arity(2, "2 arguments (x, n)")?;
            let n = self.int_exponent(args[1])?;
            Ok(ExprKind::Powi(Box::new(self.lower(args[0])?), n))
        } else if let Some((_, f)) = Func::ALL.iter().find(|(n, _)| *n == fname) {
            arity(1, "1 argument")?;
            Ok(ExprKind::Call(*f, Box::new(self.lower(args[0])?)))
        } else {
            Err(self.err(
                ErrorKind::UnsupportedFunction,
                &*c.func,
                format!("unsupported function `{fname}`"),
                Some(&format!("the functions are {FUNCTIONS}")),
            ))
        }
    }

    fn int_exponent(&self, e: &syn::Expr) -> Result<i32, ExprError> {
        let (neg, inner) = match e {
            syn::Expr::Unary(syn::ExprUnary {
                op: syn::UnOp::Neg(_),
                expr,
                ..
            }) => (true, &**expr),
            other => (false, other),
        };
        match inner {
            syn::Expr::Lit(syn::ExprLit {
                lit: syn::Lit::Int(i),
                ..
            }) if i.suffix().is_empty() => {
                let n: i32 = i.base10_parse().map_err(|_| {
                    self.err(
                        ErrorKind::ExprSyntax,
                        e,
                        "exponent out of range".into(),
                        None,
                    )
                })?;
                if n > crate::limits::MAX_POW_EXPONENT {
                    return Err(self.err(
                        ErrorKind::Limit,
                        e,
                        format!(
                            "exponent {}{n} of pow(x, n): |n| must be at most {}",
                            if neg { "-" } else { "" },
                            crate::limits::MAX_POW_EXPONENT
                        ),
                        Some("write the power as a product of smaller ones"),
                    ));
                }
                Ok(if neg { -n } else { n })
            }
            _ => Err(self.err(
                ErrorKind::ExprSyntax,
                e,
                "the exponent of pow(x, n) must be an integer literal".into(),
                Some("write sqrt(x) for x^(1/2)"),
            )),
        }
    }

    fn ident(&self, p: &syn::Path) -> Result<String, ExprError> {
        match p.get_ident() {
            Some(i) => Ok(i.to_string()),
            None => Err(self.err(
                ErrorKind::ExprSyntax,
                p,
                format!("`{}` is not a plain name", tokens(p)),
                None,
            )),
        }
    }

    fn number(&self, lit: &syn::Lit) -> Result<f64, ExprError> {
        let (text, suffix) = match lit {
            syn::Lit::Int(i) => (i.base10_digits().to_string(), i.suffix().to_string()),
            syn::Lit::Float(f) => (f.base10_digits().to_string(), f.suffix().to_string()),
            _ => {
                return Err(self.err(
                    ErrorKind::ExprSyntax,
                    lit,
                    "only number literals are allowed".into(),
                    None,
                ))
            }
        };
        if !suffix.is_empty() {
            return Err(self.err(
                ErrorKind::ExprSyntax,
                lit,
                format!("number literal with a type suffix `{suffix}`"),
                Some("write plain numbers: 12, 0.5, 1e-3"),
            ));
        }
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(
                ErrorKind::NonFinite,
                lit,
                format!("number literal `{}` is not a finite f64", tokens(lit)),
                None,
            )),
        }
    }
}

fn tokens<T: quote::ToTokens>(t: &T) -> String {
    t.to_token_stream().to_string()
}
