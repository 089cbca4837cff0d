//! Repairs of a mismatching entry: readings of an undefined symbol, a missing parameter factor
//! that makes a sum dimensionally consistent, and the slips of a scanner (a flipped sign, a
//! dropped minus, a name one character off) that make it match.

use flebot_model_spec::units::Dim;
use flebot_model_spec::{BinOp, Expr, ExprKind, Span};

use flebot_codegen::lower::Bound;

use crate::context::Cx;
use crate::numbers::{all_agree, at_pairs, Pair, Tol};

impl Cx<'_> {
    /// Whether an expression of the printed scope agrees with the derived values at every pair
    /// (`None`: it cannot be evaluated).
    fn expr_agrees(&mut self, e: &Expr, pairs: &[Pair], tol: Tol) -> Option<bool> {
        let vals = self.eval_printed_expr(e)?;
        Some(all_agree(pairs, &at_pairs(pairs, &vals), tol))
    }

    /// Readings of an undefined symbol that make the entry match: every bound name within one
    /// edit of it.
    pub(crate) fn readings(
        &mut self,
        u: &str,
        expr: &Expr,
        pairs: &[Pair],
        tol: Tol,
    ) -> Vec<String> {
        let mut cands: Vec<String> = self
            .printed
            .env
            .names
            .iter()
            .filter(|(n, b)| {
                matches!(b, Bound::Scalar(_)) && flebot_model_spec::diag::levenshtein(n, u) == 1
            })
            .map(|(n, _)| n.clone())
            .collect();
        cands.sort();
        let mut good = Vec::new();
        let mut bad = Vec::new();
        for c in &cands {
            if !self.printed.alias(u, c) {
                continue;
            }
            let agrees = self.expr_agrees(expr, pairs, tol);
            self.printed.env.names.remove(u);
            match agrees {
                Some(true) => good.push(c.clone()),
                Some(false) => bad.push(c.clone()),
                None => {}
            }
        }
        let mut out = Vec::new();
        if !good.is_empty() {
            out.push(format!(
                "reading `{u}` as {} matches the derivation at every configuration (e = 0 and e ≠ 0): most likely a scanning error",
                good.iter().map(|g| format!("`{g}`")).collect::<Vec<_>>().join(" or ")
            ));
        }
        if !bad.is_empty() {
            out.push(format!(
                "the readings {} do not",
                bad.iter()
                    .map(|g| format!("`{g}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
        out
    }

    /// Repairs of a sum of unlike dimensions by a missing parameter factor on one operand.
    pub(crate) fn repairs(
        &mut self,
        expr: &Expr,
        text: &str,
        left: (Span, Dim),
        right: (Span, Dim),
        pairs: &[Pair],
        tol: Tol,
    ) -> Vec<String> {
        let mut tries: Vec<(Span, String, i32)> = Vec::new();
        let params: Vec<(String, Dim)> = self
            .dims
            .parameters
            .iter()
            .filter_map(|(n, d)| d.map(|d| (n.clone(), d)))
            .collect();
        for ((span, d), (_, other)) in [(right, left), (left, right)] {
            let need = other.div(d);
            for (n, pd) in &params {
                for k in [1, -1, 2, -2] {
                    if pd.powi(k).compatible(need) && pd.powi(k).without_rad() == need.without_rad()
                    {
                        tries.push((span, n.clone(), k));
                    }
                }
            }
        }
        let mut good = Vec::new();
        for (span, p, k) in tries {
            let pe = Expr {
                kind: ExprKind::Name(p.clone()),
                span,
            };
            let factor = if k.abs() == 1 {
                pe
            } else {
                Expr {
                    kind: ExprKind::Powi(Box::new(pe), 2),
                    span,
                }
            };
            let op = if k > 0 { BinOp::Mul } else { BinOp::Div };
            let new = replace(expr, span, &|x| Expr {
                kind: ExprKind::Bin(op, Box::new(x.clone()), Box::new(factor.clone())),
                span: x.span,
            });
            if self.expr_agrees(&new, pairs, tol) == Some(true) {
                let operand = text.get(span.start..span.end).unwrap_or("?");
                let f = if k.abs() == 1 {
                    p.clone()
                } else {
                    format!("pow({p}, 2)")
                };
                let fixed = if k > 0 {
                    format!("{f} * {operand}")
                } else {
                    format!("{operand} / {f}")
                };
                good.push(format!("`{operand}` → `{fixed}`"));
            }
        }
        if good.is_empty() {
            vec!["no single missing parameter factor repairs it".into()]
        } else {
            vec![format!(
                "the repair {} makes it dimensionally consistent and matches the derivation: a factor lost in the transcript",
                good.join(" or ")
            )]
        }
    }
}

/// A copy of `e` with the subexpression at `target` replaced.
fn replace(e: &Expr, target: Span, with: &dyn Fn(&Expr) -> Expr) -> Expr {
    if e.span == target {
        return with(e);
    }
    let kind = match &e.kind {
        ExprKind::Neg(a) => ExprKind::Neg(Box::new(replace(a, target, with))),
        ExprKind::Call(f, a) => ExprKind::Call(*f, Box::new(replace(a, target, with))),
        ExprKind::Powi(a, n) => ExprKind::Powi(Box::new(replace(a, target, with)), *n),
        ExprKind::Bin(op, a, b) => ExprKind::Bin(
            *op,
            Box::new(replace(a, target, with)),
            Box::new(replace(b, target, with)),
        ),
        k => k.clone(),
    };
    Expr { kind, span: e.span }
}

/// One small edit of a printed entry: the kind of slip a scanner makes.
#[derive(Clone, Debug, PartialEq)]
enum Edit {
    /// `a + b` ↔ `a - b` (the node's span).
    Flip(Span),
    /// `-a` → `a`.
    DropNeg(Span),
    /// A name replaced by another one.
    Rename(Span, String),
}

impl Edit {
    fn span(&self) -> Span {
        match self {
            Edit::Flip(s) | Edit::DropNeg(s) | Edit::Rename(s, _) => *s,
        }
    }
}

fn apply_edits(e: &Expr, edits: &[&Edit]) -> Expr {
    let kind = match &e.kind {
        ExprKind::Bin(op, a, b) => {
            let flip = edits.iter().any(|x| **x == Edit::Flip(e.span));
            let op = match (op, flip) {
                (BinOp::Add, true) => BinOp::Sub,
                (BinOp::Sub, true) => BinOp::Add,
                (o, _) => *o,
            };
            ExprKind::Bin(
                op,
                Box::new(apply_edits(a, edits)),
                Box::new(apply_edits(b, edits)),
            )
        }
        ExprKind::Neg(a) => {
            if edits.iter().any(|x| **x == Edit::DropNeg(e.span)) {
                return apply_edits(a, edits);
            }
            ExprKind::Neg(Box::new(apply_edits(a, edits)))
        }
        ExprKind::Call(f, a) => ExprKind::Call(*f, Box::new(apply_edits(a, edits))),
        ExprKind::Powi(a, n) => ExprKind::Powi(Box::new(apply_edits(a, edits)), *n),
        ExprKind::Name(n) => {
            match edits.iter().find_map(|x| match x {
                Edit::Rename(s, to) if *s == e.span => Some(to.clone()),
                _ => None,
            }) {
                Some(to) => ExprKind::Name(to),
                None => ExprKind::Name(n.clone()),
            }
        }
        k => k.clone(),
    };
    Expr { kind, span: e.span }
}

/// The text of an entry with edits applied (spliced into the transcribed text).
fn edited_text(e: &Expr, text: &str, edits: &[&Edit]) -> String {
    let base = e.span.start;
    let mut out = text.get(e.span.start..e.span.end).unwrap_or("").to_string();
    let mut splices: Vec<(usize, usize, String)> = Vec::new();
    fn walk(x: &Expr, text: &str, edits: &[&Edit], sp: &mut Vec<(usize, usize, String)>) {
        match &x.kind {
            ExprKind::Bin(op, a, b) => {
                if edits.iter().any(|y| **y == Edit::Flip(x.span)) {
                    let gap = text.get(a.span.end..b.span.start).unwrap_or("");
                    let ch = if *op == BinOp::Add { '+' } else { '-' };
                    if let Some(i) = gap.find(ch) {
                        let to = if ch == '+' { "-" } else { "+" };
                        sp.push((a.span.end + i, a.span.end + i + 1, to.into()));
                    }
                }
                walk(a, text, edits, sp);
                walk(b, text, edits, sp);
            }
            ExprKind::Neg(a) => {
                if edits.iter().any(|y| **y == Edit::DropNeg(x.span)) {
                    let head = text.get(x.span.start..a.span.start).unwrap_or("");
                    if let Some(i) = head.find('-') {
                        sp.push((x.span.start + i, x.span.start + i + 1, String::new()));
                    }
                }
                walk(a, text, edits, sp);
            }
            ExprKind::Call(_, a) | ExprKind::Powi(a, _) => walk(a, text, edits, sp),
            ExprKind::Name(_) => {
                if let Some(to) = edits.iter().find_map(|y| match y {
                    Edit::Rename(s, to) if *s == x.span => Some(to.clone()),
                    _ => None,
                }) {
                    // The span may include parentheses around the name.
                    let t = text.get(x.span.start..x.span.end).unwrap_or("");
                    let lead = t.len() - t.trim_start_matches(['(', ' ']).len();
                    let trail = t.len() - t.trim_end_matches([')', ' ']).len();
                    sp.push((x.span.start + lead, x.span.end - trail, to));
                }
            }
            _ => {}
        }
    }
    walk(e, text, edits, &mut splices);
    splices.sort_by_key(|s| std::cmp::Reverse(s.0));
    for (a, b, to) in splices {
        if a >= base && b >= a && b - base <= out.len() {
            out.replace_range(a - base..b - base, &to);
        }
    }
    out
}

impl Cx<'_> {
    /// The candidate slips of an entry: every ± flipped, every unary minus dropped, every name
    /// replaced by a bound name one character off with the same dimension.
    fn candidate_edits(&self, e: &Expr) -> Vec<Edit> {
        let mut out = Vec::new();
        let scope = &self.dims.printed_scope;
        let mut stack = vec![e];
        while let Some(x) = stack.pop() {
            match &x.kind {
                ExprKind::Bin(op, a, b) => {
                    if matches!(op, BinOp::Add | BinOp::Sub) {
                        out.push(Edit::Flip(x.span));
                    }
                    stack.push(a);
                    stack.push(b);
                }
                ExprKind::Neg(a) => {
                    out.push(Edit::DropNeg(x.span));
                    stack.push(a);
                }
                ExprKind::Call(_, a) | ExprKind::Powi(a, _) => stack.push(a),
                ExprKind::Name(n) => {
                    let dim = scope
                        .names
                        .get(n)
                        .and_then(|en| en.dims.first().copied().flatten());
                    let mut cands: Vec<&String> = scope
                        .names
                        .iter()
                        .filter(|(c, en)| {
                            !en.vector
                                && flebot_model_spec::diag::levenshtein(n, c) == 1
                                && matches!(
                                    self.printed.env.names.get(c.as_str()),
                                    Some(Bound::Scalar(_))
                                )
                                && match (dim, en.dims.first().copied().flatten()) {
                                    (Some(a), Some(b)) => a.compatible(b),
                                    _ => false,
                                }
                        })
                        .map(|(c, _)| c)
                        .collect();
                    cands.sort();
                    for c in cands {
                        out.push(Edit::Rename(x.span, c.clone()));
                    }
                }
                _ => {}
            }
        }
        out.sort_by_key(|ed| (ed.span(), format!("{ed:?}")));
        out
    }

    /// Search single (then, when `pairs_too`, double) slips that make the entry match at every
    /// pair. Returns "the repair `old` → `new`" (the first few found), or `None`.
    pub(crate) fn edit_repairs(
        &mut self,
        expr: &Expr,
        text: &str,
        pairs: &[Pair],
        tol: Tol,
        pairs_too: bool,
    ) -> Option<String> {
        let edits = self.candidate_edits(expr);
        let matches = |cx: &mut Cx, set: &[&Edit]| -> bool {
            cx.expr_agrees(&apply_edits(expr, set), pairs, tol) == Some(true)
        };
        let mut found: Vec<String> = Vec::new();
        for ed in &edits {
            if matches(self, &[ed]) {
                found.push(edited_text(expr, text, &[ed]));
            }
        }
        if found.is_empty() && pairs_too {
            'outer: for i in 0..edits.len() {
                for j in i + 1..edits.len() {
                    if edits[i].span() == edits[j].span() {
                        continue;
                    }
                    if matches(self, &[&edits[i], &edits[j]]) {
                        found.push(edited_text(expr, text, &[&edits[i], &edits[j]]));
                        if found.len() >= 3 {
                            break 'outer;
                        }
                    }
                }
            }
        }
        found.dedup();
        if found.is_empty() {
            return None;
        }
        let old = text.get(expr.span.start..expr.span.end).unwrap_or("");
        Some(format!(
            "the repair `{old}` → {}",
            found
                .iter()
                .map(|f| format!("`{f}`"))
                .collect::<Vec<_>>()
                .join(" or ")
        ))
    }
}
