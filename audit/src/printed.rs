//! Numeric evaluation of a spec's printed transcription (`[printed]`): for tests and the audit.
//! The transcription lives in its own scope (the parameters, the coordinates and the printed
//! definitions, not the model's definitions) and is lowered into its own graph, entry by entry,
//! so that one entry that reads an undefined symbol (as printed) does not hide the others.

use std::collections::BTreeSet;

use flebot_model_spec::{Definition, Spec};

use flebot_codegen::interp::{Program, Real, SingularAt};
use flebot_codegen::ir::{Graph, Id, VarKind};
use flebot_codegen::lower::{base_env, Coords, Env, Unresolved};

/// A printed quantity or definition lowered entry by entry (row-major).
#[derive(Clone, Debug)]
pub struct Lowered {
    pub name: String,
    pub rows: usize,
    pub cols: usize,
    /// Each entry's node, or the symbol it could not resolve.
    pub entries: Vec<Result<Id, Unresolved>>,
}

/// The printed transcription of a spec, lowered into its own graph.
#[derive(Clone, Debug)]
pub struct Printed {
    pub graph: Graph,
    pub coords: Coords,
    /// Parameters (folded), coordinates and the printed definitions that could be lowered.
    /// Public so that a caller can bind a reading of an undefined symbol before lowering.
    pub env: Env,
    definitions: Vec<Definition>,
    quantities: Vec<Definition>,
}

impl Printed {
    /// `None` when the spec has no `[printed]` section.
    pub fn new(spec: &Spec) -> Option<Printed> {
        let p = spec.printed.as_ref()?;
        let mut graph = Graph::new();
        let coords = Coords::declare(&mut graph, spec);
        let mut env = base_env(&mut graph, spec, &coords, &BTreeSet::new());
        env.bind_all(&mut graph, &p.definitions);
        Some(Printed {
            graph,
            coords,
            env,
            definitions: p.definitions.clone(),
            quantities: p.quantities.clone(),
        })
    }

    /// Names of the printed quantities, in spec order.
    pub fn quantity_names(&self) -> Vec<&str> {
        self.quantities.iter().map(|d| d.name.as_str()).collect()
    }

    /// Lower a printed quantity (looked up first) or printed definition by name.
    pub fn lower(&mut self, name: &str) -> Option<Lowered> {
        let d = self
            .quantities
            .iter()
            .chain(&self.definitions)
            .find(|d| d.name == name)?;
        let (rows, cols) = d.value.shape();
        let entries = d
            .value
            .entries()
            .into_iter()
            .map(|e| self.env.lower(&mut self.graph, e))
            .collect();
        Some(Lowered {
            name: name.to_string(),
            rows,
            cols,
            entries,
        })
    }

    /// Bind `name` to what `other` is bound to (e.g. to evaluate a reading of a symbol the
    /// transcription never defines). Returns false when `other` is unbound.
    pub fn alias(&mut self, name: &str, other: &str) -> bool {
        match self.env.names.get(other).cloned() {
            Some(b) => {
                self.env.names.insert(name.to_string(), b);
                true
            }
            None => false,
        }
    }

    /// The values of the graph's variables at a state (missing entries are 0).
    pub fn var_values<T: Real>(
        &self,
        theta: &[T],
        e: &[T],
        theta_dot: &[T],
        e_dot: &[T],
    ) -> Vec<T> {
        let get = |v: &[T], i: usize| v.get(i).copied().unwrap_or(T::cst(0.0));
        self.graph
            .vars()
            .iter()
            .map(|v| match &v.kind {
                VarKind::Joint(i) => get(theta, *i),
                VarKind::Deflection(i) => get(e, *i),
                VarKind::JointRate(i) => get(theta_dot, *i),
                VarKind::DeflectionRate(i) => get(e_dot, *i),
                VarKind::Param(_) | VarKind::Arg { .. } => T::cst(f64::NAN),
            })
            .collect()
    }

    /// Evaluate a lowered quantity: each entry's value, or the symbol it could not resolve.
    pub fn eval<T: Real>(
        &self,
        l: &Lowered,
        vars: &[T],
    ) -> Result<Vec<Result<T, Unresolved>>, SingularAt> {
        let ids: Vec<Id> = l
            .entries
            .iter()
            .filter_map(|e| e.as_ref().ok().copied())
            .collect();
        let n = ids.len();
        let prog = Program::from_roots(
            &self.graph,
            &l.name,
            &[],
            &[(l.name.clone(), n, 1, ids)],
            &[],
        );
        let vals = prog.eval(vars)?;
        let mut it = vals[0].data.iter();
        Ok(l.entries
            .iter()
            .map(|e| match e {
                Ok(_) => Ok(*it.next().expect("one value per lowered entry")),
                Err(u) => Err(u.clone()),
            })
            .collect())
    }

    /// Lower and evaluate a printed quantity or definition on f64 at (theta, e).
    pub fn eval_f64(&mut self, name: &str, theta: &[f64], e: &[f64]) -> Option<Evaluated> {
        let l = self.lower(name)?;
        let vars = self.var_values(theta, e, &[], &[]);
        let entries = self.eval(&l, &vars).ok()?;
        Some(Evaluated {
            name: l.name,
            rows: l.rows,
            cols: l.cols,
            entries,
        })
    }
}

/// A printed quantity evaluated on f64 (row-major).
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluated {
    pub name: String,
    pub rows: usize,
    pub cols: usize,
    pub entries: Vec<Result<f64, Unresolved>>,
}

impl Evaluated {
    pub fn at(&self, r: usize, c: usize) -> &Result<f64, Unresolved> {
        &self.entries[r * self.cols + c]
    }
}
