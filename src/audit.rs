//! `flebot audit`: the paper's printed model (the spec's `[printed]` transcription of the
//! Appendix and eq 54–56) against the first-principles derivation, with dimensional analysis.
//!
//! The comparison engine is the `flebot_audit` crate; this module fixes what the paper needs: the
//! configurations of the working region and the trajectory of eq (50) (for the reach of Table
//! I's L3), both from the experiment file experiments/flebot2-trials.toml, and the two renderings (a table, or JSON with `--json`). Deterministic: the same spec
//! gives the same output, byte for byte.

use flebot_audit::{self as audit, fmt_num, Config, Finding, Options, Report, Status, Targets};
use serde_json::{json, Value};

/// Number of configurations (each at e = 0 and at one e ≠ 0).
pub const N_CONFIGS: usize = 24;

/// The experiment whose working region and path the audit uses (the embedded FLEBOT II
/// trials, experiments/flebot2-trials.toml).
fn experiment() -> &'static flebot_model_spec::experiment::Experiment {
    &crate::simulate::flebot2().experiment
}

/// The radical inverse of `i` in `base` (a Halton sequence: deterministic, well spread).
fn halton(mut i: usize, base: usize) -> f64 {
    let mut f = 1.0;
    let mut r = 0.0;
    while i > 0 {
        f /= base as f64;
        r += f * (i % base) as f64;
        i /= base;
    }
    r
}

/// The working region of the experiment's `[region]` (FLEBOT II: θ1 ∈ [−1, 1],
/// θ2 ∈ [0.9, 1.45], θ3 ∈ [−1.5, −0.5] rad), and per configuration one deflection with
/// |e_i| ≤ its `e_max` (2 cm).
pub fn configurations(n_f: usize) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    const THETA_BASES: [usize; 3] = [2, 3, 5];
    const E_BASES: [usize; 6] = [7, 11, 13, 17, 19, 23];
    let region = &experiment().region;
    let mut thetas = Vec::new();
    let mut es = Vec::new();
    // Halton indices from 5: the first points of the sequence sit on the region's mid-lines
    // (theta1 = 0 at index 1), where sines vanish and hide entries.
    for i in 5..5 + N_CONFIGS {
        thetas.push(
            region
                .theta
                .iter()
                .zip(THETA_BASES)
                .map(|(&(lo, hi), b)| lo + (hi - lo) * halton(i, b))
                .collect(),
        );
        es.push(
            (0..n_f)
                .map(|j| region.e_max * (2.0 * halton(i, E_BASES[j % E_BASES.len()]) - 1.0))
                .collect(),
        );
    }
    (thetas, es)
}

/// The region as one line of the JSON summary.
fn region_summary() -> String {
    let region = &experiment().region;
    let boxes: Vec<String> = region
        .theta
        .iter()
        .enumerate()
        .map(|(i, (lo, hi))| format!("theta{} in [{lo}, {hi}]", i + 1))
        .collect();
    format!(
        "{} rad; each at e = 0 and at one e with |e_i| <= {} m",
        boxes.join(", "),
        region.e_max
    )
}

/// The experiment's desired path p(s) (FLEBOT II: eq (50), a full circle), sampled at its
/// `samples` points s = k / samples.
pub fn trajectory_eq50() -> Targets {
    Targets {
        name: "the trajectory of eq (50)".into(),
        points: crate::simulate::flebot2().path.samples(),
    }
}

/// Audit a spec with the paper's settings.
pub fn audit_spec(spec: &flebot_model_spec::Spec) -> Result<Report, String> {
    let (thetas, deflections) = configurations(spec.n_f());
    let opts = Options {
        thetas,
        deflections,
        tolerance: 1e-6,
        targets: (spec.m() == 3).then(trajectory_eq50),
    };
    audit::audit(spec, &opts)
}

/// Audit the embedded FLEBOT II spec.
pub fn audit_flebot2() -> Result<Report, String> {
    let spec = flebot_model_spec::load(flebot_models::FLEBOT2_PATH, flebot_models::FLEBOT2_TOML)
        .map_err(|e| e.to_string())?;
    audit_spec(&spec)
}

fn num(x: Option<f64>) -> Value {
    match x {
        Some(v) if v.is_finite() => json!(v),
        _ => Value::Null,
    }
}

fn config_json(c: &Config) -> Value {
    json!({ "theta": c.theta, "e": c.e })
}

fn finding_json(f: &Finding) -> Value {
    json!({
        "quantity": f.quantity,
        "row": f.row,
        "col": f.col,
        "status": f.status.as_str(),
        "printed": num(f.printed),
        "derived": num(f.derived),
        "max_rel_error": num(f.max_rel_error),
        "diagnosis": f.diagnosis,
        "tolerance": f.tolerance,
        "tolerance_basis": f.tolerance_basis,
        "compared_at": f.compared_at,
        "reference": f.reference,
        "expression": f.expression,
        "dimension": f.dimension,
        "expected_dimension": f.expected_dimension,
        "dimension_ok": f.dimension_ok,
        "sample": config_json(&f.sample),
    })
}

/// `Q(r,c)`, or `Q` for a scalar quantity.
pub fn label(f: &Finding, scalar: bool) -> String {
    if scalar {
        f.quantity.clone()
    } else {
        format!("{}({},{})", f.quantity, f.row, f.col)
    }
}

/// Whether a quantity has a single entry in the report.
fn scalars(r: &Report) -> std::collections::BTreeSet<String> {
    let mut count = std::collections::BTreeMap::<&str, usize>::new();
    for f in &r.findings {
        *count.entry(f.quantity.as_str()).or_default() += 1;
    }
    count
        .into_iter()
        .filter(|(_, n)| *n == 1)
        .map(|(q, _)| q.to_string())
        .collect()
}

/// The report as JSON: `{"findings": [...], "summary": {...}}`.
pub fn to_json(r: &Report) -> Value {
    let sc = scalars(r);
    let mut by_q = serde_json::Map::new();
    let mut order: Vec<&str> = Vec::new();
    for f in &r.findings {
        if !order.contains(&f.quantity.as_str()) {
            order.push(&f.quantity);
        }
    }
    for q in &order {
        let fs: Vec<&Finding> = r.findings.iter().filter(|f| f.quantity == *q).collect();
        let mism = fs.iter().filter(|f| f.status == Status::Mismatch).count();
        by_q.insert(
            q.to_string(),
            json!({ "entries": fs.len(), "matches": fs.len() - mism, "mismatches": mism }),
        );
    }
    let mismatched: Vec<String> = r
        .mismatches()
        .map(|f| label(f, sc.contains(&f.quantity)))
        .collect();
    let dim_bad: Vec<String> = r
        .findings
        .iter()
        .filter(|f| !f.dimension_ok)
        .map(|f| label(f, sc.contains(&f.quantity)))
        .collect();
    let n_mis = mismatched.len();
    json!({
        "findings": r.findings.iter().map(finding_json).collect::<Vec<_>>(),
        "summary": {
            "spec": flebot_models::FLEBOT2_PATH,
            "entries": r.findings.len(),
            "matches": r.findings.len() - n_mis,
            "mismatches": n_mis,
            "mismatched": mismatched,
            "dimensionally_inconsistent": dim_bad,
            "by_quantity": by_q,
            "configurations": r.configs.len(),
            "region": region_summary(),
            "symbolic_tolerance": r.tolerance,
            "configs": r.configs.iter().map(config_json).collect::<Vec<_>>(),
            "notes": r.notes,
            "dimension_warnings": r.dimension_warnings,
            "not_compared": r.not_compared,
        }
    })
}

/// The report as a readable table, each diagnosis under its entry.
pub fn to_text(r: &Report) -> String {
    use std::fmt::Write;
    let sc = scalars(r);
    let mut s = String::new();
    let _ = writeln!(
        s,
        "flebot audit: {} [printed] (the paper's Appendix, eq 54-56, Table I) against the first-principles derivation",
        flebot_models::FLEBOT2_PATH
    );
    let _ = writeln!(
        s,
        "{} configurations: {}; symbolic tolerance {} (relative), printed numbers to their printed precision",
        r.configs.len(),
        region_summary(),
        fmt_num(r.tolerance)
    );
    let _ = writeln!(
        s,
        "printed and derived values at the sample configuration theta = {:?} (e = 0, or e = {:?} where compared at e != 0)\n",
        r.configs[0].theta.iter().map(|x| fmt_num(*x)).collect::<Vec<_>>(),
        r.configs[0].e.iter().map(|x| fmt_num(*x)).collect::<Vec<_>>()
    );
    let _ = writeln!(
        s,
        "{:<18} {:<9} {:>14} {:>14} {:>12}  dimension",
        "entry", "status", "printed", "derived", "max rel err"
    );
    let _ = writeln!(s, "{}", "-".repeat(86));
    for f in &r.findings {
        let opt = |x: Option<f64>| x.map_or("-".to_string(), fmt_num);
        let dim = match (&f.dimension, f.dimension_ok) {
            (_, false) => "INCONSISTENT".to_string(),
            (Some(d), true) => d.split(' ').next().unwrap_or("").to_string(),
            (None, true) => "?".to_string(),
        };
        let _ = writeln!(
            s,
            "{:<18} {:<9} {:>14} {:>14} {:>12}  {}",
            label(f, sc.contains(&f.quantity)),
            f.status.as_str(),
            opt(f.printed),
            opt(f.derived),
            opt(f.max_rel_error),
            dim
        );
        if f.status == Status::Mismatch || !f.dimension_ok {
            for part in &f.parts {
                let _ = writeln!(s, "    - {part}");
            }
        }
    }
    let n_mis = r.mismatches().count();
    let _ = writeln!(
        s,
        "\n{} entries compared: {} match, {} mismatch",
        r.findings.len(),
        r.findings.len() - n_mis,
        n_mis
    );
    let mism: Vec<String> = r
        .mismatches()
        .map(|f| label(f, sc.contains(&f.quantity)))
        .collect();
    if !mism.is_empty() {
        let _ = writeln!(s, "mismatches: {}", mism.join(", "));
    }
    for n in &r.notes {
        let _ = writeln!(s, "note: {n}");
    }
    for w in &r.dimension_warnings {
        let _ = writeln!(s, "dimension warning: {w}");
    }
    for n in &r.not_compared {
        let _ = writeln!(s, "not compared: {n}");
    }
    s
}

/// `flebot audit [--json]`: the report's text.
pub fn run(json: bool) -> Result<String, String> {
    let r = audit_flebot2()?;
    if json {
        Ok(serde_json::to_string_pretty(&to_json(&r)).map_err(|e| e.to_string())? + "\n")
    } else {
        Ok(to_text(&r))
    }
}
