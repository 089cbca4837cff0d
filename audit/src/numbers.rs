//! The numbers of a comparison: pairs of printed and derived values, relative errors,
//! tolerances (symbolic, or a printed number's precision) and their rendering.

use std::collections::BTreeMap;

use flebot_model_spec::{Expr, ExprKind, Spec};

/// One printed value against one derived value.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Pair {
    pub p: Option<f64>,
    pub d: f64,
    /// Magnitude of the quantity at this configuration (for the floor below which a value
    /// counts as zero).
    pub scale: f64,
    pub at_e: bool,
    pub cfg: usize,
}

/// The magnitude below which a value counts as zero, for a quantity of magnitude `scale`.
pub(crate) fn floor(scale: f64) -> f64 {
    1e-9 * scale.max(1e-300)
}

/// |p − d| / max(|p|, |d|), 0 when both are below the floor.
pub(crate) fn rel(p: f64, d: f64, scale: f64) -> f64 {
    let den = p.abs().max(d.abs());
    if den <= floor(scale) {
        0.0
    } else {
        (p - d).abs() / den
    }
}

/// How a printed entry is compared: symbolic (relative tolerance) or a printed number (half a
/// unit of its last digit, relative to the printed value).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Tol {
    pub rel: f64,
    pub numeric: bool,
}

impl Tol {
    pub(crate) fn agrees(&self, p: f64, d: f64, scale: f64) -> bool {
        if !(p.is_finite() && d.is_finite()) {
            return false;
        }
        if self.numeric {
            (p - d).abs() <= self.rel * p.abs() + floor(scale)
        } else {
            rel(p, d, scale) <= self.rel
        }
    }
}

/// Whether the values agree with the derived ones at every pair (false when there are none).
pub(crate) fn all_agree(pairs: &[Pair], vals: &[Option<f64>], tol: Tol) -> bool {
    !pairs.is_empty()
        && pairs
            .iter()
            .zip(vals)
            .all(|(pr, v)| matches!(v, Some(x) if tol.agrees(*x, pr.d, pr.scale)))
}

/// The largest relative error over the pairs (`None`: a printed value is missing).
pub(crate) fn max_rel(pairs: &[Pair]) -> Option<f64> {
    let mut m: f64 = 0.0;
    for pr in pairs {
        let p = pr.p?;
        if !(p.is_finite() && pr.d.is_finite()) {
            return Some(f64::INFINITY);
        }
        m = m.max(rel(p, pr.d, pr.scale));
    }
    Some(m)
}

/// Whether the printed value of every pair agrees with its derived one (false when there are
/// none, or a printed value is missing).
pub(crate) fn pairs_agree(pairs: &[Pair], tol: Tol) -> bool {
    !pairs.is_empty()
        && pairs
            .iter()
            .all(|p| matches!(p.p, Some(x) if tol.agrees(x, p.d, p.scale)))
}

/// The values at the pairs from an evaluation at every configuration (at e = 0, at e ≠ 0).
pub(crate) fn at_pairs(pairs: &[Pair], (z, w): &(Vec<f64>, Vec<f64>)) -> Vec<Option<f64>> {
    pairs
        .iter()
        .map(|p| Some(if p.at_e { w[p.cfg] } else { z[p.cfg] }))
        .collect()
}

/// Whether the printed values agree with an alternative reading at every pair (to the same
/// tolerance: a printed number to its printed precision).
pub(crate) fn printed_agrees(pairs: &[Pair], vals: &[Option<f64>], tol: Tol) -> bool {
    !pairs.is_empty()
        && pairs.iter().zip(vals).all(|(pr, v)| match (pr.p, v) {
            (Some(p), Some(v)) => tol.agrees(p, *v, pr.scale.max(v.abs())),
            _ => false,
        })
}

/// How a printed number's tolerance is described in a finding.
pub(crate) fn precision_basis(rel: f64) -> String {
    format!(
        "printed precision: half a unit of the last printed digit, relative {}",
        fmt_num(rel)
    )
}

/// Significant-digit rendering for messages.
pub fn fmt_num(x: f64) -> String {
    if x == 0.0 {
        return "0".into();
    }
    if !x.is_finite() {
        return format!("{x}");
    }
    let a = x.abs();
    if (1e-3..1e5).contains(&a) {
        let digits = (5 - a.log10().floor() as i32).clamp(0, 9) as usize;
        let s = format!("{x:.digits$}");
        let s = if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        };
        if s == "-0" {
            "0".into()
        } else {
            s
        }
    } else {
        format!("{x:.5e}")
    }
}

/// The precision of the number literals of a printed entry: the largest relative half-unit of
/// the last printed digit (`None`: no number with a precision, i.e. structural 0 and 1 only).
pub(crate) fn printed_precision(e: &Expr, text: &str) -> Option<f64> {
    let mut worst: Option<f64> = None;
    let mut stack = vec![e];
    while let Some(x) = stack.pop() {
        match &x.kind {
            ExprKind::Num(v) => {
                let lit = text.get(x.span.start..x.span.end).unwrap_or("").trim();
                let lit = lit
                    .trim_start_matches(['(', '-', ' '])
                    .trim_end_matches(')');
                let v = v.abs();
                let structural = !lit.contains(['.', 'e', 'E']) && v < 10.0;
                if structural || v == 0.0 {
                    continue;
                }
                let half = half_unit(lit);
                if let Some(h) = half {
                    let r = h / v;
                    worst = Some(worst.map_or(r, |w: f64| w.max(r)));
                }
            }
            ExprKind::Neg(a) | ExprKind::Call(_, a) | ExprKind::Powi(a, _) => stack.push(a),
            ExprKind::Bin(_, a, b) => {
                stack.push(a);
                stack.push(b);
            }
            _ => {}
        }
    }
    worst
}

/// Half a unit of the last digit of a decimal literal: "2.17" → 0.005, "462" → 0.5.
pub(crate) fn half_unit(lit: &str) -> Option<f64> {
    let (mant, exp) = match lit.find(['e', 'E']) {
        Some(i) => (&lit[..i], lit[i + 1..].parse::<i32>().ok()?),
        None => (lit, 0),
    };
    let decimals = mant.find('.').map_or(0, |i| mant.len() - i - 1) as i32;
    Some(0.5 * 10f64.powi(exp - decimals))
}

/// Whether an entry reads any parameter (else it is a printed number, possibly times a
/// function of the coordinates, such as `-657 * C3`).
pub(crate) fn reads_parameters(
    e: &Expr,
    spec: &Spec,
    printed_defs: &BTreeMap<String, Expr>,
) -> bool {
    let mut names = Vec::new();
    e.names(&mut names);
    names.iter().any(|(n, _, _)| {
        spec.parameter(n).is_some()
            || printed_defs
                .get(n.as_str())
                .is_some_and(|d| reads_parameters(d, spec, printed_defs))
    })
}
