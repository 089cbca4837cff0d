//! The derived side: the spec's derived quantities evaluated by codegen's interpreter, and the
//! model's definitions with every parameter symbolic (to evaluate them with other values).

use std::collections::BTreeMap;

use flebot_codegen::derive::{derive, Model};
use flebot_codegen::interp::{self, Interpreter, Program};
use flebot_codegen::ir::{Graph, Id, VarKind};
use flebot_codegen::lower::{base_env, Bound, Coords, Env, Unresolved};
use flebot_model_spec::Spec;

use crate::matrix::{from_rows, Mat};

/// The derived quantities of a spec, evaluated by the interpreter.
pub(crate) struct Derived {
    model: Model,
    interp: Interpreter,
    k_prog: Program,
}

impl Derived {
    pub(crate) fn new(spec: &Spec) -> Result<Derived, String> {
        let model = derive(spec, &Default::default()).map_err(|e| format!("model: {e}"))?;
        let interp = Interpreter::new(&model);
        let k_prog = Program::from_roots(
            &model.graph,
            "k",
            &[],
            &[("k".into(), 1, 1, vec![model.k])],
            &[],
        );
        Ok(Derived {
            model,
            interp,
            k_prog,
        })
    }

    fn vars(&self, theta: &[f64], e: &[f64]) -> Vec<f64> {
        let z_r = vec![0.0; self.model.n_r];
        let z_f = vec![0.0; self.model.n_f];
        interp::var_values(&self.model, theta, e, &z_r, &z_f, &|_| None)
    }

    /// Every output of the functions the audit compares, by name.
    pub(crate) fn at(&self, theta: &[f64], e: &[f64]) -> BTreeMap<String, Mat> {
        let vars = self.vars(theta, e);
        let mut out = BTreeMap::new();
        for f in [
            "tip_position",
            "jacobians",
            "mass_matrix",
            "stiffness",
            "gravity",
            "r_matrix",
        ] {
            let Some(p) = self.interp.program(f) else {
                continue;
            };
            if let Ok(vals) = p.eval(&vars) {
                for v in vals {
                    out.insert(v.name.clone(), from_rows(v.rows, v.cols, &v.data));
                }
            }
        }
        if let Ok(v) = self.k_prog.eval(&vars) {
            out.insert("k".into(), from_rows(1, 1, &v[0].data));
        }
        out
    }
}

/// The model's definitions and a few expressions of the spec with every parameter symbolic, so
/// that they can be evaluated with other parameter values.
pub(crate) struct ParamEval {
    graph: Graph,
    env: Env,
    pub tip: Vec<Id>,
    /// The spec's scale factor k (`controller.scale`).
    scale: Program,
    defaults: BTreeMap<String, f64>,
}

impl ParamEval {
    pub(crate) fn new(spec: &Spec) -> Result<ParamEval, String> {
        let mut graph = Graph::new();
        let coords = Coords::declare(&mut graph, spec);
        let symbolic = spec.parameters.iter().map(|p| p.name.clone()).collect();
        let mut env = base_env(&mut graph, spec, &coords, &symbolic);
        env.bind_all(&mut graph, &spec.definitions);
        let un = |u: Unresolved| format!("cannot lower `{}`", u.0);
        let tip = env.lower_vec(&mut graph, &spec.tip).map_err(un)?;
        let scale = env.lower(&mut graph, &spec.controller.scale).map_err(un)?;
        let defaults = spec
            .parameters
            .iter()
            .map(|p| (p.name.clone(), p.value))
            .collect();
        Ok(ParamEval {
            scale: values_program(&graph, vec![scale]),
            graph,
            env,
            tip,
            defaults,
        })
    }

    fn vars(&self, theta: &[f64], e: &[f64], over: &BTreeMap<String, f64>) -> Vec<f64> {
        self.graph
            .vars()
            .iter()
            .map(|v| match &v.kind {
                VarKind::Joint(i) => theta.get(*i).copied().unwrap_or(0.0),
                VarKind::Deflection(i) => e.get(*i).copied().unwrap_or(0.0),
                VarKind::Param(n) => over
                    .get(n)
                    .or_else(|| self.defaults.get(n))
                    .copied()
                    .unwrap_or(f64::NAN),
                _ => 0.0,
            })
            .collect()
    }

    /// A program computing the nodes `ids` (one output `v`, a column).
    pub(crate) fn program(&self, ids: Vec<Id>) -> Program {
        values_program(&self.graph, ids)
    }

    pub(crate) fn eval(
        &self,
        prog: &Program,
        theta: &[f64],
        e: &[f64],
        over: &BTreeMap<String, f64>,
    ) -> Vec<f64> {
        prog.eval(&self.vars(theta, e, over))
            .map(|v| v[0].data.clone())
            .unwrap_or_default()
    }

    /// A model definition (scalar) as a program.
    pub(crate) fn definition(&self, name: &str) -> Option<Program> {
        match self.env.names.get(name)? {
            Bound::Scalar(id) => Some(self.program(vec![*id])),
            _ => None,
        }
    }

    /// The spec's scale factor k (`controller.scale`) at θ and e = 0 with one parameter set to
    /// `value` (NaN when it cannot be evaluated).
    pub(crate) fn scale_with(&self, theta: &[f64], n_f: usize, name: &str, value: f64) -> f64 {
        let over = BTreeMap::from([(name.to_string(), value)]);
        self.eval(&self.scale, theta, &vec![0.0; n_f], &over)
            .first()
            .copied()
            .unwrap_or(f64::NAN)
    }
}

fn values_program(graph: &Graph, ids: Vec<Id>) -> Program {
    let n = ids.len();
    Program::from_roots(graph, "eval", &[], &[("v".into(), n, 1, ids)], &[])
}
