//! Alternative readings of a mismatching entry (what else the printed value may be), and the
//! remarks some comparisons add to every entry.

use crate::context::{Alt, Alternatives, Cx, Remark};
use crate::dispatch::eq_base;
use crate::entry::Entry;
use crate::matrix::{max_abs, pinv, Mat};
use crate::numbers::{fmt_num, rel, Pair};
use crate::Status;

impl Cx<'_> {
    /// The alternative readings of an entry, evaluated at the pairs.
    pub(crate) fn alternatives(
        &self,
        which: &Alternatives,
        en: &Entry,
        pairs: &[Pair],
    ) -> Vec<Alt> {
        match which {
            Alternatives::None => Vec::new(),
            Alternatives::R => r_alternatives(self, en.r, en.c, pairs),
            Alternatives::Number { base } => number_alternatives(self, base, en, pairs),
        }
    }

    /// The remark a comparison adds to an entry's diagnosis.
    pub(crate) fn remark(&self, which: Remark, en: &Entry, status: Status) -> Option<String> {
        match which {
            Remark::None => None,
            Remark::DirectToo => Some(self.direct_too(en)),
            Remark::K22Form => (status == Status::Mismatch).then(|| {
                "the Appendix prints K22 in a non-symmetric form (upper triangular), its rows for e recombined by T = K22_printed · K22⁻¹ (the T·M22 and T·g2 comparisons test that reading)".to_string()
            }),
        }
    }

    /// For a T·X comparison: whether the printed entry equals the derived X entry itself too.
    fn direct_too(&self, en: &Entry) -> String {
        let nm = en.name;
        let agree = (0..self.n()).all(|i| {
            let p = self.p0[i].get(nm).and_then(|v| v[en.idx]);
            let d = self.d0[i].get(nm).map(|m| (m[(en.r, en.c)], max_abs(m)));
            matches!((p, d), (Some(p), Some((d, s))) if rel(p, d, s) <= self.opts.tolerance)
        });
        if agree {
            format!("equal to the derived {nm} entry itself, too (T's row is trivial here)")
        } else {
            format!(
                "differs from the derived (symmetric) {nm} entry itself, as the recombined form does"
            )
        }
    }
}

/// Alternatives for an entry of R: computed from the printed matrices, or in the paper's form.
fn r_alternatives(cx: &Cx, r: usize, c: usize, pairs: &[Pair]) -> Vec<Alt> {
    let mut a = Vec::new();
    let t = &cx.t;
    let val = |f: &dyn Fn(usize) -> Option<Mat>| -> Vec<Option<f64>> {
        pairs.iter().map(|p| f(p.cfg).map(|m| m[(r, c)])).collect()
    };
    if cx.quantity("M12").is_some() && cx.quantity("M22").is_some() {
        a.push(Alt {
            label: "R from the printed M12 and M22, (M12ᵀ)⁺·M22".into(),
            vals: val(&|i| {
                let m12 = cx.printed_matrix("M12", i, false)?;
                let m22 = cx.printed_matrix("M22", i, false)?;
                Some(pinv(&m12.transpose())? * m22)
            }),
        });
    }
    if t.iter().all(Option::is_some) {
        a.push(Alt {
            label: "M21⁺·(T·M22), the paper-form M22 with the derived M21".into(),
            vals: val(&|i| {
                let m21 = cx.d0[i].get("M21")?;
                let m22 = cx.d0[i].get("M22")?;
                Some(pinv(m21)? * (t[i].as_ref()? * m22))
            }),
        });
        a.push(Alt {
            label: "(T·M21)⁺·(T·M22), every row for e in the paper's form".into(),
            vals: val(&|i| {
                let ti = t[i].as_ref()?;
                let m21 = ti * cx.d0[i].get("M21")?;
                let m22 = ti * cx.d0[i].get("M22")?;
                Some(pinv(&m21)? * m22)
            }),
        });
    }
    a
}

/// Alternatives for a printed number of `X_eqNN`: the transcription's own symbolic X, and the
/// values computed with the printed k.
fn number_alternatives(cx: &Cx, base: &str, en: &Entry, pairs: &[Pair]) -> Vec<Alt> {
    let (name, r, c) = (en.name, en.r, en.c);
    let mut a = Vec::new();
    let pk = cx.p0[0].get("k").and_then(|v| v[0]);
    let dk = |i: usize| cx.d0[i].get("k").map(|m| m[0]);
    let printed_at = |q: &str, i: usize| -> Option<f64> {
        let cols = cx.quantity(q)?.value.shape().1;
        cx.p0[i].get(q)?.get(r * cols + c).copied().flatten()
    };
    let vals = |f: &dyn Fn(usize) -> Option<f64>| -> Vec<Option<f64>> {
        pairs.iter().map(|p| f(p.cfg)).collect()
    };
    match base {
        "K22" => {
            if cx.quantity("K22").is_some() {
                a.push(Alt {
                    label: "the Appendix's symbolic K22 evaluated".into(),
                    vals: vals(&|i| printed_at("K22", i)),
                });
            }
            for (n, v, k22) in &cx.implied_k22 {
                let cols = cx.quantity("K22").map_or(0, |q| q.value.shape().1);
                a.push(Alt {
                    label: format!(
                        "the Appendix's K22 with {n} = {} (the value the printed k implies)",
                        fmt_num(*v)
                    ),
                    vals: vals(&|i| k22.get(i)?.get(r * cols + c).copied().flatten()),
                });
            }
        }
        "K22_tilde" => {
            if let Some(k) = pk {
                a.push(Alt {
                    label: format!("the derived K22 / printed k = {}", fmt_num(k)),
                    vals: vals(&|i| Some(cx.d0[i].get("K22")?[(r, c)] / k)),
                });
            }
            if cx.quantity("K22").is_some() {
                a.push(Alt {
                    label: "the Appendix's K22 / derived k".into(),
                    vals: vals(&|i| Some(printed_at("K22", i)? / dk(i)?)),
                });
                if let Some(k) = pk {
                    a.push(Alt {
                        label: "the Appendix's K22 / printed k".into(),
                        vals: vals(&|i| Some(printed_at("K22", i)? / k)),
                    });
                }
            }
            let eq54 = cx
                .spec
                .printed
                .as_ref()
                .and_then(|p| {
                    p.quantities
                        .iter()
                        .find(|q| q.name != name && eq_base(&q.name) == Some("K22"))
                })
                .map(|q| q.name.clone());
            if let (Some(q54), Some(k)) = (eq54, pk) {
                a.push(Alt {
                    label: format!("{q54} / printed k"),
                    vals: vals(&|i| Some(printed_at(&q54, i)? / k)),
                });
            }
        }
        _ => {}
    }
    a
}
