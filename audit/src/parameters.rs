//! The constants: the printed scale factor k, mu and epsilon against the spec's, the parameter
//! values that reproduce a printed k, and every parameter whose printed value differs from the
//! one the spec uses (with the scale factor and the reach of the targets with either).

use std::collections::BTreeMap;

use flebot_model_spec::Parameter;

use crate::context::Cx;
use crate::eval::ParamEval;
use crate::matrix::{from_rows, inverse, Mat};
use crate::numbers::{fmt_num, half_unit, precision_basis, printed_precision, rel, Tol};
use crate::{Finding, Status};

/// A printed number (a constant) against the value the audit derives, to the printed precision
/// `tol`; the fields that differ between constants are the caller's.
fn constant_finding(cx: &Cx, quantity: &str, printed: f64, derived: f64, tol: f64) -> Finding {
    let t = Tol {
        rel: tol,
        numeric: true,
    };
    Finding {
        quantity: quantity.to_string(),
        row: 1,
        col: 1,
        status: if t.agrees(printed, derived, derived.abs()) {
            Status::Match
        } else {
            Status::Mismatch
        },
        printed: Some(printed),
        derived: Some(derived),
        max_rel_error: Some(rel(printed, derived, derived.abs())),
        tolerance: tol,
        tolerance_basis: precision_basis(tol),
        compared_at: "constant".into(),
        reference: String::new(),
        sample: cx.cfg(0, false),
        expression: String::new(),
        dimension: Some("1 (a printed number, unit implied)".into()),
        expected_dimension: None,
        dimension_ok: true,
        diagnosis: String::new(),
        parts: Vec::new(),
    }
}

/// A printed scalar at the sample configuration, e = 0.
fn printed_scalar(cx: &Cx, name: &str) -> Option<f64> {
    cx.p0[0].get(name).and_then(|v| v[0])
}

/// The printed k, mu or epsilon against the spec's scale factor k, 1/k, sqrt(1/k).
pub(crate) fn scale_finding(cx: &mut Cx, name: &str) {
    let Some(q) = cx.quantity(name).cloned() else {
        return;
    };
    let text = &cx.spec.source.text;
    let e = q.value.entries()[0].clone();
    let expr_text = text.get(e.span.start..e.span.end).unwrap_or("").to_string();
    let (Some(printed), Some(k)) = (printed_scalar(cx, name), cx.d0[0].get("k").map(|m| m[0]))
    else {
        return;
    };
    let (pk, pmu) = (printed_scalar(cx, "k"), printed_scalar(cx, "mu"));
    let (derived, reference, alts): (f64, &str, Vec<(String, f64)>) = match name {
        "k" => (k, "k (controller.scale)", vec![]),
        "mu" => (
            1.0 / k,
            "1 / k",
            pk.map(|p| vec![("1 / printed k".to_string(), 1.0 / p)])
                .unwrap_or_default(),
        ),
        _ => (
            (1.0 / k).sqrt(),
            "sqrt(1 / k)",
            [
                pmu.map(|m| ("sqrt(printed mu)".to_string(), m.sqrt())),
                pk.map(|p| ("sqrt(1 / printed k)".to_string(), (1.0 / p).sqrt())),
            ]
            .into_iter()
            .flatten()
            .collect(),
        ),
    };
    let tol = printed_precision(&e, text).unwrap_or(cx.opts.tolerance);
    let mut f = constant_finding(cx, name, printed, derived, tol);
    if f.status == Status::Mismatch {
        let with_k = if name == "k" {
            String::new()
        } else {
            format!(" with k = {}", fmt_num(k))
        };
        f.parts.push(format!(
            "derived {reference} = {}{with_k}, printed {} differs by {} relative, beyond its printed precision",
            fmt_num(derived),
            fmt_num(printed),
            fmt_num(rel(printed, derived, derived.abs()))
        ));
        let t = Tol {
            rel: tol,
            numeric: true,
        };
        let matched: Vec<String> = alts
            .into_iter()
            .filter(|(_, v)| t.agrees(printed, *v, v.abs()))
            .map(|(l, v)| format!("{l} (= {})", fmt_num(v)))
            .collect();
        if !matched.is_empty() {
            f.parts
                .push(format!("consistent with {}", matched.join(" and ")));
        }
        if name == "k" {
            f.parts.extend(implied_parameter_parts(cx, printed));
        }
    }
    f.reference = reference.into();
    f.expression = expr_text;
    f.diagnosis = f.parts.join("; ");
    cx.findings.push(f);
}

/// "k = … needs X = … (the spec: …)" for each parameter value that reproduces a printed k.
fn implied_parameter_parts(cx: &Cx, k_printed: f64) -> Vec<String> {
    implied_parameters(cx, k_printed)
        .into_iter()
        .map(|(n, v)| {
            let p = cx.spec.parameter(&n);
            format!(
                "k = {} needs {n} = {} {} (the spec: {})",
                fmt_num(k_printed),
                fmt_num(v),
                p.and_then(|p| p.unit.clone()).unwrap_or_default(),
                p.map_or("?".into(), |p| fmt_num(p.value))
            )
        })
        .collect()
}

/// Which single parameter value reproduces a printed scale factor k: (name, value).
pub(crate) fn implied_parameters(cx: &Cx, k_printed: f64) -> Vec<(String, f64)> {
    let th = &cx.opts.thetas[0];
    let n_f = cx.spec.n_f();
    let k_of = |name: &str, v: f64| cx.params.scale_with(th, n_f, name, v);
    let mut out = Vec::new();
    for p in &cx.spec.parameters {
        let k0 = k_of(&p.name, p.value);
        let k1 = k_of(&p.name, p.value * 1.01);
        if !(k0.is_finite() && k1.is_finite())
            || (k1 - k0).abs() <= 1e-12 * k0.abs()
            || p.value == 0.0
        {
            continue;
        }
        // Secant on log k against log v.
        let (mut x0, mut x1) = (p.value.ln(), (p.value * 1.01).ln());
        let f = |x: f64| k_of(&p.name, x.exp()).ln() - k_printed.ln();
        let (mut f0, mut f1) = (f(x0), f(x1));
        for _ in 0..60 {
            if (f1 - f0).abs() < 1e-300 {
                break;
            }
            let x2 = x1 - f1 * (x1 - x0) / (f1 - f0);
            x0 = x1;
            f0 = f1;
            x1 = x2;
            f1 = f(x1);
            if f1.abs() < 1e-13 {
                break;
            }
        }
        if f1.abs() < 1e-9 {
            out.push((p.name.clone(), x1.exp()));
        }
    }
    out
}

/// Every parameter whose printed value differs from the one the spec uses.
pub(crate) fn parameter_findings(cx: &mut Cx) {
    let params: Vec<Parameter> = cx
        .spec
        .parameters
        .iter()
        .filter(|p| p.printed.is_some())
        .cloned()
        .collect();
    for p in params {
        let f = parameter_finding(cx, &p);
        cx.findings.push(f);
    }
}

fn parameter_finding(cx: &Cx, p: &Parameter) -> Finding {
    let printed = p.printed.unwrap_or(f64::NAN);
    // Precision of the printed literal.
    let lit = find_printed_literal(&cx.spec.source.text, p).unwrap_or_default();
    let tol = half_unit(&lit).map_or(cx.opts.tolerance, |h| h / printed.abs());
    let mut f = constant_finding(cx, &p.name, printed, p.value, tol);
    let unit = p.unit.clone().unwrap_or_default();
    // The scale factor with either value.
    let th = &cx.opts.thetas[0];
    let k_with = |v: f64| cx.params.scale_with(th, cx.spec.n_f(), &p.name, v);
    let (k_p, k_v) = (k_with(printed), k_with(p.value));
    if (k_p - k_v).abs() > 1e-12 * k_v.abs() {
        f.parts.push(format!(
            "the scale factor k is {} with {} = {} {unit} and {} with {}{}",
            fmt_num(k_p),
            p.name,
            fmt_num(printed),
            fmt_num(k_v),
            fmt_num(p.value),
            printed_scalar(cx, "k")
                .map(|k| format!(" (the paper prints k = {})", fmt_num(k)))
                .unwrap_or_default()
        ));
    }
    f.parts.extend(reach_parts(cx, p, printed, &unit));
    if let Some(note) = &p.note {
        f.parts.push(format!("the spec's note: {note}"));
    }
    f.compared_at = format!(
        "parameter value{}",
        p.source
            .as_ref()
            .map(|s| format!(" (spec source: {s})"))
            .unwrap_or_default()
    );
    f.reference = "the value the spec uses".into();
    f.expression = lit;
    f.dimension = cx
        .dims
        .parameters
        .get(&p.name)
        .copied()
        .flatten()
        .map(|d| d.to_string());
    f.diagnosis = f.parts.join("; ");
    f
}

/// Whether the targets are reachable with the printed value of a parameter and with the
/// spec's (and, when only the spec's reaches them all, the smallest value that does).
fn reach_parts(cx: &Cx, p: &Parameter, printed: f64, unit: &str) -> Vec<String> {
    let Some(tg) = &cx.opts.targets else {
        return Vec::new();
    };
    let (n_r, n_f) = (cx.spec.n_r(), cx.spec.n_f());
    let gaps = |v: f64| {
        let over = BTreeMap::from([(p.name.clone(), v)]);
        reach_gaps(&cx.params, &over, n_r, n_f, &tg.points)
    };
    let reach_tol = 1e-6;
    let gp = gaps(printed);
    let gv = gaps(p.value);
    let unreach_p = gp.iter().filter(|g| **g > reach_tol).count();
    let unreach_v = gv.iter().filter(|g| **g > reach_tol).count();
    if gp == gv && unreach_p == 0 {
        return Vec::new();
    }
    let maxg = gp.iter().fold(0.0f64, |a, b| a.max(*b));
    let ming = gp.iter().fold(f64::INFINITY, |a, b| a.min(*b));
    let mut out = vec![
        format!(
            "with {} = {} {unit} the tip cannot reach {} of the {} points of {} (it misses them by {} to {} m, the first point by {} m)",
            p.name,
            fmt_num(printed),
            unreach_p,
            gp.len(),
            tg.name,
            fmt_num(ming),
            fmt_num(maxg),
            fmt_num(gp[0]),
        ),
        format!(
            "with {} = {} {unit} {}",
            p.name,
            fmt_num(p.value),
            if unreach_v == 0 {
                "every point is reachable".to_string()
            } else {
                format!("{unreach_v} points are still unreachable")
            }
        ),
    ];
    // The smallest value that reaches every point, between the two.
    if unreach_p > 0 && unreach_v == 0 {
        let (mut lo, mut hi) = (printed, p.value);
        for _ in 0..14 {
            let mid = 0.5 * (lo + hi);
            if gaps(mid).iter().all(|g| *g <= reach_tol) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        out.push(format!(
            "reaching every point needs {} ≥ {} {unit} (bisection)",
            p.name,
            fmt_num(0.5 * (lo + hi))
        ));
    }
    out
}

/// Reachability of a set of target points by the tip at e = 0: per point, the distance from the
/// closest tip position (a grid over the joint angles, refined by Levenberg–Marquardt).
fn reach_gaps(
    pe: &ParamEval,
    over: &BTreeMap<String, f64>,
    n_r: usize,
    n_f: usize,
    targets: &[Vec<f64>],
) -> Vec<f64> {
    let prog = pe.program(pe.tip.clone());
    let zero = vec![0.0; n_f];
    let tip = |th: &[f64]| pe.eval(&prog, th, &zero, over);
    let steps: usize = if n_r <= 3 { 16 } else { 6 };
    let grid: Vec<(Vec<f64>, Vec<f64>)> = (0..steps.pow(n_r as u32))
        .map(|k| {
            let th = grid_point(k, steps, n_r);
            let p = tip(&th);
            (th, p)
        })
        .collect();
    targets
        .iter()
        .map(|t| {
            let start = grid
                .iter()
                .min_by(|a, b| {
                    dist2(&a.1, t)
                        .partial_cmp(&dist2(&b.1, t))
                        .unwrap_or(std::cmp::Ordering::Equal)
                })
                .map(|g| g.0.clone())
                .unwrap_or_else(|| vec![0.0; n_r]);
            closest(&tip, start, t).sqrt()
        })
        .collect()
}

/// Point `k` of a grid of `steps` angles per joint over [−π, π) (cell centres).
fn grid_point(k: usize, steps: usize, n_r: usize) -> Vec<f64> {
    use std::f64::consts::PI;
    let mut rest = k;
    (0..n_r)
        .map(|_| {
            let i = rest % steps;
            rest /= steps;
            -PI + (i as f64 + 0.5) * 2.0 * PI / steps as f64
        })
        .collect()
}

fn dist2(p: &[f64], t: &[f64]) -> f64 {
    p.iter().zip(t).map(|(a, b)| (a - b) * (a - b)).sum::<f64>()
}

/// Levenberg–Marquardt from `start` on |tip(θ) − t|²: the smallest squared distance found.
fn closest(tip: &dyn Fn(&[f64]) -> Vec<f64>, start: Vec<f64>, t: &[f64]) -> f64 {
    let n_r = start.len();
    let mut best = start;
    let mut f = dist2(&tip(&best), t);
    let mut lambda = 1e-3;
    for _ in 0..200 {
        let p = tip(&best);
        let res: Vec<f64> = p.iter().zip(t).map(|(a, b)| a - b).collect();
        let jm = central_jacobian(tip, &best, p.len());
        let jt = jm.transpose();
        let mut a = &jt * &jm;
        for i in 0..n_r {
            a[(i, i)] += lambda * (1.0 + a[(i, i)]);
        }
        let g = &jt * from_rows(res.len(), 1, &res);
        let Some(inv) = inverse(&a) else { break };
        let step = inv * g;
        let cand: Vec<f64> = best.iter().zip(step.iter()).map(|(x, s)| x - s).collect();
        let fc = dist2(&tip(&cand), t);
        if fc < f {
            let done = f - fc < 1e-30;
            best = cand;
            f = fc;
            lambda = (lambda * 0.3).max(1e-12);
            if done {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e8 {
                break;
            }
        }
    }
    f
}

/// The m × n Jacobian of `tip` at θ by central differences (step 1e-6).
fn central_jacobian(tip: &dyn Fn(&[f64]) -> Vec<f64>, theta: &[f64], m: usize) -> Mat {
    let h = 1e-6;
    let mut jac = Mat::zeros(m, theta.len());
    for j in 0..theta.len() {
        let mut a = theta.to_vec();
        a[j] += h;
        let mut b = theta.to_vec();
        b[j] -= h;
        let (pa, pb) = (tip(&a), tip(&b));
        for i in 0..m {
            jac[(i, j)] = (pa[i] - pb[i]) / (2.0 * h);
        }
    }
    jac
}

/// The text of a parameter's `printed = ...` literal.
fn find_printed_literal(text: &str, p: &Parameter) -> Option<String> {
    let line_end = text[p.span.start..]
        .find('\n')
        .map_or(text.len(), |i| p.span.start + i);
    let line = &text[p.span.start..line_end];
    let i = line.find("printed")?;
    let rest = line[i + "printed".len()..]
        .trim_start()
        .strip_prefix('=')?
        .trim_start();
    let lit: String = rest
        .chars()
        .take_while(|c| c.is_ascii_digit() || matches!(c, '.' | 'e' | 'E' | '-' | '+' | '_'))
        .collect();
    (!lit.is_empty()).then_some(lit)
}
