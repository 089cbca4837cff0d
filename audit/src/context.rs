//! The audit's shared state: the spec, the options, the printed and derived values at every
//! configuration, and what a comparison of one printed quantity is told.

use std::collections::BTreeMap;

use flebot_codegen::interp::Program;
use flebot_model_spec::units::{self, Analysis, Dim};
use flebot_model_spec::{Definition, Expr, Spec};

use crate::eval::ParamEval;
use crate::matrix::{from_rows, Mat};
use crate::printed::Printed;
use crate::{Config, Finding, Options};

/// Printed values of quantities by name, each entry (row-major) or `None` where it cannot be
/// evaluated.
pub(crate) type PrintedValues = BTreeMap<String, Vec<Option<f64>>>;

/// What a comparison of one printed quantity is told, beyond the derived side.
#[derive(Clone, Debug, Default)]
pub(crate) struct Compare {
    /// The status comes from the configurations at e = 0 only; the diagnosis says what
    /// happens at e ≠ 0.
    pub e0_only: bool,
    /// An entry that reads no parameter is a printed number (possibly times a function of the
    /// coordinates), compared to its printed precision.
    pub numbers: bool,
    /// When nothing else explains a mismatch, search the slips of a scanner (a flipped sign, a
    /// name one character off) that make it match.
    pub slip_search: bool,
    /// The derived quantity whose dimensions the entry must have (`None`: not checked).
    pub dimension_of: Option<String>,
    /// Alternative readings to test a mismatching entry against.
    pub alternatives: Alternatives,
    /// A statement added to every entry's diagnosis.
    pub remark: Remark,
}

impl Compare {
    /// A symbolic quantity compared with the derived quantity of the same name, with the slip
    /// search.
    pub(crate) fn symbolic(name: &str) -> Compare {
        Compare {
            slip_search: true,
            dimension_of: Some(name.to_string()),
            ..Compare::default()
        }
    }
}

/// Alternative readings of a mismatching entry.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(crate) enum Alternatives {
    #[default]
    None,
    /// R computed from the printed matrices, or in the paper's recombined form.
    R,
    /// A printed number `X_eqNN` of the derived `base`: the transcription's symbolic X, and
    /// values computed with the printed k.
    Number { base: String },
}

/// A statement added to every entry's diagnosis.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) enum Remark {
    #[default]
    None,
    /// For T·X comparisons: whether the entry equals the derived X itself too.
    DirectToo,
    /// For K22 against the derived (symmetric) K22: the paper's form, on a mismatch.
    K22Form,
}

/// Per-entry context shared by the comparisons.
pub(crate) struct Cx<'a> {
    pub spec: &'a Spec,
    pub opts: &'a Options,
    pub printed: Printed,
    pub dims: Analysis,
    /// Per configuration: derived outputs at (θ, 0) and (θ, e).
    pub d0: Vec<BTreeMap<String, Mat>>,
    pub d1: Vec<BTreeMap<String, Mat>>,
    /// Per configuration: printed quantities at (θ, 0) and (θ, e).
    pub p0: Vec<PrintedValues>,
    pub p1: Vec<PrintedValues>,
    pub params: ParamEval,
    /// The Appendix's K22 evaluated with a parameter set to the value the printed k implies:
    /// (parameter, value, per configuration at e = 0 the entries).
    pub implied_k22: Vec<ImpliedK22>,
    /// Per configuration at e = 0: T = K22_printed · K22⁻¹ (when the transcription prints K22
    /// and the derived K22 is invertible).
    pub t: Vec<Option<Mat>>,
    pub findings: Vec<Finding>,
    pub notes: Vec<String>,
}

/// (parameter, value, per configuration at e = 0 the entries of the Appendix's K22).
pub(crate) type ImpliedK22 = (String, f64, Vec<Vec<Option<f64>>>);

/// The derived side of one compared quantity: per configuration, the matrix to compare with.
pub(crate) struct Side {
    pub at0: Vec<Option<Mat>>,
    pub at1: Option<Vec<Option<Mat>>>,
    pub reference: String,
}

/// An alternative reading of a mismatching entry: a label and the values at the same pairs.
pub(crate) struct Alt {
    pub label: String,
    pub vals: Vec<Option<f64>>,
}

impl Cx<'_> {
    /// The number of configurations.
    pub(crate) fn n(&self) -> usize {
        self.opts.thetas.len()
    }
    /// Configuration `i`, at its deflection or at e = 0.
    pub(crate) fn cfg(&self, i: usize, at_e: bool) -> Config {
        Config {
            theta: self.opts.thetas[i].clone(),
            e: if at_e {
                self.opts.deflections[i].clone()
            } else {
                vec![0.0; self.spec.n_f()]
            },
        }
    }

    /// The printed quantity `name`.
    pub(crate) fn quantity(&self, name: &str) -> Option<&Definition> {
        self.spec
            .printed
            .as_ref()?
            .quantities
            .iter()
            .find(|q| q.name == name)
    }

    /// A printed quantity at a configuration (`None`: an entry cannot be evaluated).
    pub(crate) fn printed_matrix(&self, name: &str, cfg: usize, at_e: bool) -> Option<Mat> {
        let q = self.quantity(name)?;
        let (r, c) = q.value.shape();
        let v = if at_e { &self.p1 } else { &self.p0 }[cfg].get(name)?;
        let d: Option<Vec<f64>> = v.iter().copied().collect();
        Some(from_rows(r, c, &d?))
    }

    /// Evaluate an expression of the printed scope at every configuration (e = 0, then e ≠ 0).
    pub(crate) fn eval_printed_expr(&mut self, e: &Expr) -> Option<(Vec<f64>, Vec<f64>)> {
        let id = self.printed.env.lower(&mut self.printed.graph, e).ok()?;
        let prog = Program::from_roots(
            &self.printed.graph,
            "alt",
            &[],
            &[("alt".into(), 1, 1, vec![id])],
            &[],
        );
        let mut z = Vec::new();
        let mut w = Vec::new();
        let zero = vec![0.0; self.spec.n_f()];
        for i in 0..self.n() {
            let th = &self.opts.thetas[i];
            let v0 = self.printed.var_values(th, &zero, &[], &[]);
            let v1 = self
                .printed
                .var_values(th, &self.opts.deflections[i], &[], &[]);
            z.push(prog.eval(&v0).ok()?[0].data[0]);
            w.push(prog.eval(&v1).ok()?[0].data[0]);
        }
        Some((z, w))
    }

    /// The dimension entry (r, c) of a derived quantity has.
    pub(crate) fn expected_dim(&self, name: &str, r: usize, c: usize) -> Option<Dim> {
        let q = units::coordinate_dims(self.spec);
        let n_r = self.spec.n_r();
        let energy = Dim::J;
        // An inertia is an energy per (rate)^2: J s^2 / (q_i q_j).
        let inertia = energy.mul(Dim::S.powi(2));
        Some(match name {
            "p" => Dim::M,
            "J_theta" => Dim::M.div(q[c]),
            "J_e" => Dim::M.div(q[n_r + c]),
            "M11" => inertia.div(q[r]).div(q[c]),
            "M12" => inertia.div(q[r]).div(q[n_r + c]),
            "M21" => inertia.div(q[n_r + r]).div(q[c]),
            "M22" => inertia.div(q[n_r + r]).div(q[n_r + c]),
            "K22" => energy.div(q[n_r + r]).div(q[n_r + c]),
            "K22_tilde" => Dim::ONE,
            "g1" => energy.div(q[r]),
            "g2" => energy.div(q[n_r + r]),
            "R" => q[r].div(q[n_r + c]),
            _ => return None,
        })
    }

    /// The derived quantity `name` itself, at e = 0 and (`with_e`) at e ≠ 0.
    pub(crate) fn direct(&self, name: &str, with_e: bool) -> Side {
        let get = |v: &[BTreeMap<String, Mat>]| v.iter().map(|m| m.get(name).cloned()).collect();
        Side {
            at0: get(&self.d0),
            at1: with_e.then(|| get(&self.d1)),
            reference: format!("derived {name}"),
        }
    }

    /// T·X of the derived X = `name` (the paper's rows for e recombined), at e = 0.
    pub(crate) fn recombined(&self, name: &str) -> Side {
        Side {
            at0: (0..self.n())
                .map(|i| Some(self.t[i].as_ref()? * self.d0[i].get(name)?))
                .collect(),
            at1: None,
            reference: format!(
                "T·{name}, T = K22_printed · K22⁻¹ (the paper's recombined rows for e)"
            ),
        }
    }

    /// The printed definitions that are scalars, by name.
    pub(crate) fn printed_scalar_definitions(&self) -> BTreeMap<String, Expr> {
        let Some(p) = &self.spec.printed else {
            return BTreeMap::new();
        };
        p.definitions
            .iter()
            .filter_map(|d| match &d.value {
                flebot_model_spec::Value::Scalar(e) => Some((d.name.clone(), e.clone())),
                _ => None,
            })
            .collect()
    }
}
