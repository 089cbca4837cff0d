//! What the values alone say about a mismatch: a zero on one side, a flipped sign, a constant
//! factor (named where it is a small rational, a parameter power or a simple function of a
//! constant definition), or an approximation that drops deflection terms.

use std::collections::BTreeMap;

use crate::context::Cx;
use crate::numbers::{floor, fmt_num, rel, Pair, Tol};

impl Cx<'_> {
    /// Diagnose a mismatch from the values alone.
    pub(crate) fn diagnose(
        &self,
        status_pairs: &[Pair],
        all: &[Pair],
        tol: Tol,
        e0_only: bool,
    ) -> Vec<String> {
        let mut out = Vec::new();
        let t = tol.rel.max(1e-9);
        let sp: Vec<(f64, f64, f64)> = status_pairs
            .iter()
            .filter_map(|p| p.p.map(|x| (x, p.d, p.scale)))
            .collect();
        if sp.is_empty() {
            return out;
        }
        let zero = |x: f64, s: f64| x.abs() <= floor(s) * 1e3;
        let d_zero = sp.iter().all(|&(_, d, s)| zero(d, s));
        let p_zero = sp.iter().all(|&(p, _, s)| zero(p, s));
        if d_zero && !p_zero {
            out.push("the derivation gives 0 here; the printed entry is not 0".into());
            return out;
        }
        if p_zero && !d_zero {
            out.push("printed 0, but the derived entry is not 0".into());
            return out;
        }
        // Sign flipped.
        if sp.iter().all(|&(p, d, s)| rel(p, -d, s) <= t) {
            out.push("sign flipped: printed ≈ −derived at every configuration".into());
            return out;
        }
        // A constant factor.
        let ratios: Vec<f64> = sp
            .iter()
            .filter(|&&(p, d, s)| !zero(p, s) && !zero(d, s))
            .map(|&(p, d, _)| p / d)
            .collect();
        let zeros_agree = sp.iter().all(|&(p, d, s)| zero(p, s) == zero(d, s));
        if zeros_agree && ratios.len() >= 2 {
            let r0 = ratios[0];
            if ratios.iter().all(|r| (r - r0).abs() <= t * r0.abs()) {
                let name = self.name_factor(r0);
                out.push(format!(
                    "a constant factor: printed / derived = {}{} at every configuration",
                    fmt_num(r0),
                    name.map(|n| format!(" ({n})")).unwrap_or_default()
                ));
                return out;
            }
        }
        // An approximation that drops deflection terms.
        if !e0_only {
            let e0: Vec<&Pair> = all.iter().filter(|p| !p.at_e).collect();
            let e1: Vec<&Pair> = all.iter().filter(|p| p.at_e).collect();
            let ok = |v: &[&Pair]| {
                v.iter()
                    .all(|p| matches!(p.p, Some(x) if tol.agrees(x, p.d, p.scale)))
            };
            if !e0.is_empty() && !e1.is_empty() && ok(&e0) && !ok(&e1) {
                let m = e1
                    .iter()
                    .filter_map(|p| p.p.map(|x| rel(x, p.d, p.scale)))
                    .fold(0.0, f64::max);
                out.push(format!(
                    "matches at e = 0 but not at e ≠ 0 (up to {} relative at |e| ≤ 2 cm): an approximation that drops or garbles deflection terms",
                    fmt_num(m)
                ));
                return out;
            }
        }
        let m = sp.iter().map(|&(p, d, s)| rel(p, d, s)).fold(0.0, f64::max);
        let (p, d, _) = sp[0];
        out.push(format!(
            "differs (up to {} relative; e.g. {} printed against {} derived) with no sign flip, constant factor or e = 0 agreement",
            fmt_num(m),
            fmt_num(p),
            fmt_num(d)
        ));
        out
    }

    /// A name for a constant factor: a small rational, or a parameter power.
    fn name_factor(&self, r: f64) -> Option<String> {
        for den in 1..=4i32 {
            for num in -8..=8i32 {
                if num == 0 {
                    continue;
                }
                let q = num as f64 / den as f64;
                if (r - q).abs() <= 1e-9 * r.abs() {
                    return Some(if den == 1 {
                        format!("{num}")
                    } else {
                        format!("{num}/{den}")
                    });
                }
            }
        }
        for p in &self.spec.parameters {
            for k in [1, -1, 2, -2] {
                if (r - p.value.powi(k)).abs() <= 1e-9 * r.abs() {
                    return Some(if k == 1 {
                        p.name.clone()
                    } else {
                        format!("{}^{k}", p.name)
                    });
                }
            }
        }
        // Simple functions of the model's constant definitions.
        let zero = vec![0.0; self.spec.n_f()];
        for d in &self.spec.definitions {
            if d.depends_on_coordinates {
                continue;
            }
            let Some(prog) = self.params.definition(&d.name) else {
                continue;
            };
            let Some(v) = self
                .params
                .eval(&prog, &self.opts.thetas[0], &zero, &BTreeMap::new())
                .first()
                .copied()
            else {
                continue;
            };
            let n = &d.name;
            let forms = [
                (v, n.clone()),
                (1.0 / v, format!("1/{n}")),
                (1.0 - v, format!("1 - {n}")),
                (1.0 + v, format!("1 + {n}")),
                (1.0 / (1.0 - v), format!("1/(1 - {n})")),
                (1.0 / (1.0 + v), format!("1/(1 + {n})")),
            ];
            for (x, label) in forms {
                if x.is_finite() && (r - x).abs() <= 1e-9 * r.abs() {
                    return Some(label);
                }
            }
        }
        None
    }
}
