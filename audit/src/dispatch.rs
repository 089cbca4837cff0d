//! The audit's entry point: evaluate both sides at every configuration, then compare each
//! printed quantity by the plan its name calls for.

use std::collections::BTreeMap;

use flebot_model_spec::units;
use flebot_model_spec::{Severity, Spec};

use crate::context::{Alternatives, Compare, Cx, PrintedValues, Remark, Side};
use crate::eval::{Derived, ParamEval};
use crate::matrix::{fmt_matrix, from_rows, inverse, Mat};
use crate::parameters::{implied_parameters, parameter_findings, scale_finding};
use crate::printed::{Evaluated, Printed};
use crate::{Config, Options, Report};

/// How one printed quantity is compared.
#[derive(Clone, Debug)]
enum Plan {
    /// With the derived quantity of the same name (at e = 0, and at e ≠ 0 with `with_e`).
    Direct { with_e: bool, how: Compare },
    /// With T·X, X the derived quantity of the same name (the paper's recombined rows for e).
    Recombined(Compare),
    /// `k`, `mu`, `epsilon`: a constant against the spec's scale factor.
    Scale,
    /// `X_eqNN`, a number printed in the text, against the derived quantity `base`.
    Number { base: String },
    /// `X_eqNN` against the model's definition `base` (a function of θ at most).
    Definition { base: String },
    /// Nothing to compare it with: a note says so.
    NotCompared(String),
}

/// The plan for the printed quantity `name`. `have_t`: the transcription prints K22 and T is
/// known at every configuration.
fn plan(cx: &Cx, name: &str, have_t: bool) -> Plan {
    let symbolic = Compare::symbolic(name);
    match name {
        "p" | "J_theta" | "J_e" => Plan::Direct {
            with_e: true,
            how: symbolic,
        },
        "M11" | "M12" | "g1" => Plan::Direct {
            with_e: true,
            how: Compare {
                e0_only: true,
                ..symbolic
            },
        },
        "M21" | "M22" | "g2" if have_t => Plan::Recombined(Compare {
            remark: Remark::DirectToo,
            ..symbolic
        }),
        "K22" if have_t => Plan::Direct {
            with_e: false,
            how: Compare {
                slip_search: false,
                remark: Remark::K22Form,
                ..symbolic
            },
        },
        "M21" | "M22" | "g2" | "K22" | "K22_tilde" => Plan::Direct {
            with_e: false,
            how: symbolic,
        },
        "R" => Plan::Direct {
            with_e: false,
            how: Compare {
                alternatives: Alternatives::R,
                ..symbolic
            },
        },
        "k" | "mu" | "epsilon" => Plan::Scale,
        other => match eq_base(other) {
            None => Plan::NotCompared(format!(
                "printed `{other}` is not compared (no derived quantity of that name)"
            )),
            Some(base) if cx.d0[0].contains_key(base) => Plan::Number { base: base.into() },
            Some(base) if cx.params.definition(base).is_some() => {
                Plan::Definition { base: base.into() }
            }
            Some(base) => Plan::NotCompared(format!(
                "printed `{other}` is not compared (no derived quantity or definition `{base}`)"
            )),
        },
    }
}

/// Carry out the plan for the printed quantity `name`.
fn run(cx: &mut Cx, name: &str, plan: Plan) {
    match plan {
        Plan::Direct { with_e, how } => {
            let side = cx.direct(name, with_e);
            cx.compare(name, &side, &how);
        }
        Plan::Recombined(how) => {
            let side = cx.recombined(name);
            cx.compare(name, &side, &how);
        }
        Plan::Scale => scale_finding(cx, name),
        Plan::Number { base } => {
            let side = cx.direct(&base, false);
            let how = Compare {
                numbers: true,
                slip_search: true,
                dimension_of: (base != "K22" && base != "K22_tilde").then(|| base.clone()),
                alternatives: Alternatives::Number { base },
                ..Compare::default()
            };
            cx.compare(name, &side, &how);
        }
        Plan::Definition { base } => compare_with_definition(cx, name, &base),
        Plan::NotCompared(note) => cx.notes.push(note),
    }
}

/// A printed number against the model's definition `base`, with the definition's dimension as
/// the expected one.
fn compare_with_definition(cx: &mut Cx, name: &str, base: &str) {
    let Some(prog) = cx.params.definition(base) else {
        return;
    };
    let zero = vec![0.0; cx.spec.n_f()];
    let at0: Vec<Option<Mat>> = cx
        .opts
        .thetas
        .iter()
        .map(|th| {
            let v = cx.params.eval(&prog, th, &zero, &BTreeMap::new());
            v.first().map(|x| from_rows(1, 1, &[*x]))
        })
        .collect();
    let side = Side {
        at0,
        at1: None,
        reference: format!("the model's definition {base}"),
    };
    let how = Compare {
        numbers: true,
        slip_search: true,
        ..Compare::default()
    };
    cx.compare(name, &side, &how);
    let expected = cx.dims.definitions.get(base).and_then(|v| v[0].dim);
    if let (Some(f), Some(d)) = (cx.findings.last_mut(), expected) {
        f.expected_dimension = Some(d.to_string());
        if let Some(pd) = cx.dims.printed_quantities.get(name).and_then(|v| v[0].dim) {
            if !pd.compatible(d) {
                f.dimension_ok = false;
            }
        }
    }
}

/// `K22_eq54` → `K22`, `D8_eq56` → `D8`.
pub(crate) fn eq_base(name: &str) -> Option<&str> {
    let i = name.rfind("_eq")?;
    let digits = &name[i + 3..];
    (!digits.is_empty() && digits.chars().all(|c| c.is_ascii_digit())).then_some(&name[..i])
}

/// The entries of an evaluated printed quantity (`None` where it cannot be evaluated).
fn entries(v: &Evaluated) -> Vec<Option<f64>> {
    v.entries.iter().map(|x| x.as_ref().ok().copied()).collect()
}

/// The printed quantities `names` at (θ, e).
fn printed_at(printed: &mut Printed, names: &[String], th: &[f64], e: &[f64]) -> PrintedValues {
    names
        .iter()
        .filter_map(|n| Some((n.clone(), entries(&printed.eval_f64(n, th, e)?))))
        .collect()
}

/// Audit a spec's printed transcription.
pub fn audit(spec: &Spec, opts: &Options) -> Result<Report, String> {
    if spec.printed.is_none() {
        return Err(format!(
            "{}: the spec has no [printed] section",
            spec.source.name
        ));
    }
    if opts.thetas.is_empty() || opts.thetas.len() != opts.deflections.len() {
        return Err("the audit needs configurations, one deflection per configuration".into());
    }
    let mut cx = context(spec, opts)?;
    let names: Vec<String> = cx
        .printed
        .quantity_names()
        .into_iter()
        .map(String::from)
        .collect();
    cx.implied_k22 = implied_k22(&cx);
    parameter_findings(&mut cx);
    cx.t = recombinations(&cx);
    let have_t = cx.t.iter().all(Option::is_some) && cx.quantity("K22").is_some();
    if have_t {
        if let Some(t) = &cx.t[0] {
            cx.notes.push(format!(
                "T = K22_printed · K22⁻¹ at the sample configuration (theta = {:?}): {}",
                cx.opts.thetas[0],
                fmt_matrix(t)
            ));
        }
    }
    for name in &names {
        let p = plan(&cx, name, have_t);
        run(&mut cx, name, p);
    }
    Ok(report(cx, spec))
}

/// Both sides evaluated at every configuration, at e = 0 and at its deflection.
fn context<'a>(spec: &'a Spec, opts: &'a Options) -> Result<Cx<'a>, String> {
    let derived = Derived::new(spec)?;
    let mut printed = Printed::new(spec).ok_or("no [printed] section")?;
    let names: Vec<String> = printed
        .quantity_names()
        .into_iter()
        .map(String::from)
        .collect();
    let zero = vec![0.0; spec.n_f()];
    let (mut d0, mut d1, mut p0, mut p1) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (th, e) in opts.thetas.iter().zip(&opts.deflections) {
        d0.push(derived.at(th, &zero));
        d1.push(derived.at(th, e));
        p0.push(printed_at(&mut printed, &names, th, &zero));
        p1.push(printed_at(&mut printed, &names, th, e));
    }
    Ok(Cx {
        spec,
        opts,
        printed,
        dims: units::analyse(spec),
        d0,
        d1,
        p0,
        p1,
        params: ParamEval::new(spec)?,
        implied_k22: Vec::new(),
        t: Vec::new(),
        findings: Vec::new(),
        notes: Vec::new(),
    })
}

/// The Appendix's K22 with each parameter value that reproduces the printed k.
fn implied_k22(cx: &Cx) -> Vec<crate::context::ImpliedK22> {
    let (Some(kp), true) = (
        cx.p0[0].get("k").and_then(|v| v[0]),
        cx.quantity("K22").is_some(),
    ) else {
        return Vec::new();
    };
    let zero = vec![0.0; cx.spec.n_f()];
    let mut out = Vec::new();
    for (name, value) in implied_parameters(cx, kp) {
        let mut s2 = cx.spec.clone();
        if let Some(p) = s2.parameters.iter_mut().find(|p| p.name == name) {
            p.value = value;
        }
        let Some(mut pr) = Printed::new(&s2) else {
            continue;
        };
        let vals = cx
            .opts
            .thetas
            .iter()
            .map(|th| {
                pr.eval_f64("K22", th, &zero)
                    .map(|v| entries(&v))
                    .unwrap_or_default()
            })
            .collect();
        out.push((name, value, vals));
    }
    out
}

/// T = K22_printed · K22⁻¹ per configuration (e = 0), when the transcription prints K22.
fn recombinations(cx: &Cx) -> Vec<Option<Mat>> {
    (0..cx.n())
        .map(|i| {
            let kp = cx.printed_matrix("K22", i, false)?;
            let kd = cx.d0[i].get("K22")?;
            Some(kp * inverse(kd)?)
        })
        .collect()
}

/// The report: the findings, the configurations, the notes (those that say what is not
/// compared apart) and the dimension warnings of the transcription.
fn report(cx: Cx, spec: &Spec) -> Report {
    let dimension_warnings = units::check(spec)
        .into_iter()
        .filter(|d| d.severity == Severity::Warning)
        .map(|d| format!("{}:{}:{}: {}", d.file, d.line, d.column, d.message))
        .collect();
    let (not_compared, notes) = cx
        .notes
        .into_iter()
        .partition(|n| n.contains("is not compared"));
    Report {
        findings: cx.findings,
        configs: cx
            .opts
            .thetas
            .iter()
            .zip(&cx.opts.deflections)
            .map(|(t, e)| Config {
                theta: t.clone(),
                e: e.clone(),
            })
            .collect(),
        tolerance: cx.opts.tolerance,
        not_compared,
        notes,
        dimension_warnings,
    }
}

#[cfg(test)]
mod tests {
    use super::eq_base;

    #[test]
    fn eq_base_of_names() {
        assert_eq!(eq_base("K22_eq54"), Some("K22"));
        assert_eq!(eq_base("D8_eq56"), Some("D8"));
        assert_eq!(eq_base("K22"), None);
        assert_eq!(eq_base("x_eq"), None);
        assert_eq!(eq_base("x_eq5a"), None);
    }
}
