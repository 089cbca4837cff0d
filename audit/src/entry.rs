//! The comparison of one printed quantity with its derived side, entry by entry: the pairs of
//! values, the status, the dimensional verdict and the diagnosis of a disagreement.

use std::collections::BTreeMap;

use flebot_model_spec::units::IssueKind;
use flebot_model_spec::{Expr, Spec};

use crate::context::{Compare, Cx, Side};
use crate::matrix::max_abs;
use crate::numbers::{
    fmt_num, max_rel, pairs_agree, precision_basis, printed_agrees, printed_precision,
    reads_parameters, Pair, Tol,
};
use crate::{Finding, Status};

/// One entry of a printed quantity.
pub(crate) struct Entry<'e> {
    pub name: &'e str,
    /// Row-major index, row and column (0-based).
    pub idx: usize,
    pub r: usize,
    pub c: usize,
    pub expr: &'e Expr,
}

/// The values of one entry and how they compare.
struct Compared {
    /// Every pair, at e = 0 and (when the side has them) at e ≠ 0.
    pairs: Vec<Pair>,
    /// The pairs the status is decided on.
    status_pairs: Vec<Pair>,
    tol: Tol,
    /// A printed number, compared to its printed precision.
    numeric: bool,
    status: Status,
}

/// The dimensional verdict of an entry.
struct Dims {
    dimension: Option<String>,
    expected: Option<String>,
    ok: bool,
}

impl<'a> Cx<'a> {
    /// Compare a printed matrix quantity with the derived side, entry by entry.
    pub(crate) fn compare(&mut self, name: &str, side: &Side, how: &Compare) {
        let Some(q) = self.quantity(name).cloned() else {
            return;
        };
        let cols = q.value.shape().1;
        let defs = self.printed_scalar_definitions();
        for (idx, expr) in q.value.entries().into_iter().enumerate() {
            let en = Entry {
                name,
                idx,
                r: idx / cols,
                c: idx % cols,
                expr,
            };
            let finding = self.compare_entry(&en, side, how, &defs);
            self.findings.push(finding);
        }
    }

    fn compare_entry(
        &mut self,
        en: &Entry,
        side: &Side,
        how: &Compare,
        defs: &BTreeMap<String, Expr>,
    ) -> Finding {
        let spec: &'a Spec = self.spec;
        let text = &spec.source.text;
        let numeric = how.numbers && !reads_parameters(en.expr, spec, defs);
        let tol = self.entry_tol(en.expr, numeric);
        let pairs = self.pairs(en, side);
        let status_pairs: Vec<Pair> = pairs
            .iter()
            .copied()
            .filter(|p| !(how.e0_only && p.at_e))
            .collect();
        let sample_at_e = side.at1.is_some() && !how.e0_only;
        let sample = pairs
            .iter()
            .find(|p| p.cfg == 0 && p.at_e == sample_at_e)
            .copied();
        let status = if pairs_agree(&status_pairs, tol) {
            Status::Match
        } else {
            Status::Mismatch
        };
        let (dims, mut diag) = self.dimension_verdict(en, numeric, how);
        let cmp = Compared {
            pairs,
            status_pairs,
            tol,
            numeric,
            status,
        };
        diag.extend(self.diagnosis(en, &cmp, how));
        diag.extend(self.remark(how.remark, en, status));
        Finding {
            quantity: en.name.to_string(),
            row: en.r + 1,
            col: en.c + 1,
            status,
            printed: sample.and_then(|s| s.p),
            derived: sample.map(|s| s.d),
            max_rel_error: max_rel(&cmp.status_pairs),
            tolerance: tol.rel,
            tolerance_basis: if tol.numeric {
                precision_basis(tol.rel)
            } else {
                format!("symbolic: relative {}", fmt_num(tol.rel))
            },
            compared_at: self.compared_at(side.at1.is_some(), how.e0_only),
            reference: side.reference.clone(),
            sample: self.cfg(sample.map_or(0, |s| s.cfg), sample_at_e),
            expression: text
                .get(en.expr.span.start..en.expr.span.end)
                .unwrap_or("")
                .to_string(),
            dimension: dims.dimension,
            expected_dimension: dims.expected,
            dimension_ok: dims.ok,
            diagnosis: diag.join("; "),
            parts: diag,
        }
    }

    /// A printed number to its printed precision (when it has one), else the symbolic tolerance.
    fn entry_tol(&self, expr: &Expr, numeric: bool) -> Tol {
        let precision = numeric
            .then(|| printed_precision(expr, &self.spec.source.text))
            .flatten();
        match precision {
            Some(p) => Tol {
                rel: p,
                numeric: true,
            },
            None => Tol {
                rel: self.opts.tolerance,
                numeric: false,
            },
        }
    }

    /// The pairs of an entry, at e = 0 and (when the side has them) at e ≠ 0, per configuration.
    fn pairs(&self, en: &Entry, side: &Side) -> Vec<Pair> {
        let mut pairs = Vec::new();
        for i in 0..self.n() {
            for at_e in [false, true] {
                let m = if at_e {
                    match &side.at1 {
                        Some(v) => v[i].as_ref(),
                        None => continue,
                    }
                } else {
                    side.at0[i].as_ref()
                };
                let Some(m) = m else { continue };
                let pv = if at_e { &self.p1 } else { &self.p0 }[i]
                    .get(en.name)
                    .and_then(|v| v[en.idx]);
                pairs.push(Pair {
                    p: pv,
                    d: m[(en.r, en.c)],
                    scale: max_abs(m),
                    at_e,
                    cfg: i,
                });
            }
        }
        pairs
    }

    /// The inferred and the expected dimension of an entry, with a part for each problem.
    fn dimension_verdict(&self, en: &Entry, numeric: bool, how: &Compare) -> (Dims, Vec<String>) {
        let mut diag = Vec::new();
        if numeric {
            let dims = Dims {
                dimension: Some("1 (a printed number, unit implied)".to_string()),
                expected: None,
                ok: true,
            };
            return (dims, diag);
        }
        let text = &self.spec.source.text;
        let ed = self
            .dims
            .printed_quantities
            .get(en.name)
            .and_then(|v| v.get(en.idx));
        let exp = how
            .dimension_of
            .as_deref()
            .and_then(|n| self.expected_dim(n, en.r, en.c));
        let mut ok = true;
        if let Some(ed) = ed {
            for is in &ed.issues {
                ok = false;
                let snippet = text.get(is.span.start..is.span.end).unwrap_or("");
                diag.push(format!(
                    "dimensionally inconsistent: {} (at `{snippet}`)",
                    is.message
                ));
            }
            if let (Some(d), Some(x)) = (ed.dim, exp) {
                if ed.issues.is_empty() && !d.compatible(x) {
                    ok = false;
                    diag.push(format!(
                        "dimension {} where {} is expected",
                        d.describe(),
                        x.describe()
                    ));
                }
            }
        }
        let dims = Dims {
            dimension: ed.and_then(|e| e.dim).map(|d| d.to_string()),
            expected: exp.map(|d| d.to_string()),
            ok,
        };
        (dims, diag)
    }

    /// Where an entry was compared, in words.
    fn compared_at(&self, has_e: bool, e0_only: bool) -> String {
        match (has_e, e0_only) {
            (false, _) => format!("e = 0 ({} configurations)", self.n()),
            (true, false) => format!("e = 0 and |e| ≤ 2 cm ({} configurations each)", self.n()),
            (true, true) => format!(
                "e = 0 ({} configurations; e ≠ 0 reported in the diagnosis)",
                self.n()
            ),
        }
    }

    /// The symbols the transcription never defines that an entry reads.
    fn unresolved(&self, expr: &Expr) -> Vec<String> {
        let Some(p) = &self.spec.printed else {
            return Vec::new();
        };
        p.undefined
            .iter()
            .filter(|(_, s)| expr.span.start <= s.start && s.end <= expr.span.end)
            .map(|(n, _)| n.clone())
            .collect()
    }

    /// The diagnosis of an entry: of its undefined symbols, of a mismatch, or (compared at
    /// e = 0 only) of what happens at e ≠ 0.
    fn diagnosis(&mut self, en: &Entry, cmp: &Compared, how: &Compare) -> Vec<String> {
        let unresolved = self.unresolved(en.expr);
        if !unresolved.is_empty() {
            let mut diag = Vec::new();
            for u in &unresolved {
                diag.push(format!(
                    "undefined symbol `{u}`: the transcription defines it nowhere, so the entry cannot be evaluated as printed"
                ));
                diag.extend(self.readings(u, en.expr, &cmp.pairs, cmp.tol));
            }
            diag
        } else if cmp.status == Status::Mismatch {
            self.mismatch_parts(en, cmp, how)
        } else if how.e0_only {
            self.e0_only_parts(en.expr, &cmp.pairs, cmp.tol)
        } else {
            Vec::new()
        }
    }

    /// A mismatch: what the values say, the repairs of its dimensions, the alternative readings
    /// it agrees with, and (when nothing else explains it) the slips that make it match.
    fn mismatch_parts(&mut self, en: &Entry, cmp: &Compared, how: &Compare) -> Vec<String> {
        let spec: &'a Spec = self.spec;
        let text = &spec.source.text;
        let (pairs, tol) = (&cmp.status_pairs, cmp.tol);
        let mut diag = self.diagnose(pairs, &cmp.pairs, tol, how.e0_only);
        let issues = self
            .dims
            .printed_quantities
            .get(en.name)
            .and_then(|v| v.get(en.idx))
            .map(|ed| ed.issues.clone())
            .unwrap_or_default();
        for is in &issues {
            if let IssueKind::Sum { left, right } = &is.kind {
                diag.extend(self.repairs(en.expr, text, *left, *right, &cmp.pairs, tol));
            }
        }
        let repaired_by_dims = diag.iter().any(|d| d.starts_with("the repair "));
        let (matched, unmatched) = self.alternative_parts(en, &how.alternatives, pairs, tol);
        if !cmp.numeric && how.slip_search && !repaired_by_dims && matched.is_empty() {
            diag.push(match self.edit_repairs(en.expr, text, pairs, tol, true) {
                Some(found) => format!(
                    "{found} matches the derivation at every configuration: a slip of the transcript"
                ),
                None => "no single or double slip (a flipped sign, a symbol one character off) explains it"
                    .into(),
            });
        }
        if !matched.is_empty() {
            diag.push(format!(
                "the printed value agrees with {}",
                matched.join(", ")
            ));
        }
        if !unmatched.is_empty() {
            diag.push(format!("not with {}", unmatched.join(", ")));
        }
        diag
    }

    /// The alternative readings of an entry the printed values agree with, and the others,
    /// each with its value at the sample configuration.
    fn alternative_parts(
        &self,
        en: &Entry,
        which: &crate::context::Alternatives,
        pairs: &[Pair],
        tol: Tol,
    ) -> (Vec<String>, Vec<String>) {
        let mut matched = Vec::new();
        let mut unmatched = Vec::new();
        for a in self.alternatives(which, en, pairs) {
            let sample_v = a.vals.first().copied().flatten();
            let shown = format!("{} (= {})", a.label, sample_v.map_or("?".into(), fmt_num));
            if printed_agrees(pairs, &a.vals, tol) {
                matched.push(shown);
            } else {
                unmatched.push(shown);
            }
        }
        (matched, unmatched)
    }

    /// Matched at e = 0: what happens at e ≠ 0.
    fn e0_only_parts(&mut self, expr: &Expr, pairs: &[Pair], tol: Tol) -> Vec<String> {
        let spec: &'a Spec = self.spec;
        let e_pairs: Vec<Pair> = pairs.iter().copied().filter(|p| p.at_e).collect();
        if e_pairs.is_empty() {
            return Vec::new();
        }
        if pairs_agree(&e_pairs, tol) {
            return vec!["compared at e = 0; it also matches at e ≠ 0".into()];
        }
        let m = max_rel(&e_pairs).unwrap_or(f64::INFINITY);
        let mut diag = vec![format!(
            "compared at e = 0; at |e| ≤ 2 cm it differs by up to {} (relative): the printed form is exact only at e = 0 (deflection terms dropped or different)",
            fmt_num(m)
        )];
        if let Some(found) = self.edit_repairs(expr, &spec.source.text, pairs, tol, false) {
            diag.push(format!(
                "{found} makes it exact at e ≠ 0 as well: a slip of the transcript"
            ));
        }
        diag
    }
}
