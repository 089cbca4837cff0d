//! An experiment's desired path ([`flebot_model_spec::experiment::Path`]) compiled into the IR:
//! p_d(t) = p(s(t)) lowered once ([`crate::lower`]), its velocity and acceleration by symbolic
//! differentiation in t ([`crate::diff`]), evaluated by the interpreter ([`crate::interp`]).
//! Nothing of a particular path is written here.
//!
//! On [0, T] the path is p(s(t)); before 0 it is p_d(0) and after T it is p_d(T), at rest.

use flebot_model_spec::experiment::Path;

use crate::diff::Differentiator;
use crate::interp::Program;
use crate::ir::{Graph, Id, VarKind};
use crate::lower::{Bound, Env};

/// The desired path at one instant: position, velocity, acceleration.
#[derive(Clone, Debug, PartialEq)]
pub struct PathPoint {
    pub p: Vec<f64>,
    pub p_dot: Vec<f64>,
    pub p_ddot: Vec<f64>,
}

/// The compiled desired path of an experiment.
#[derive(Clone, Debug)]
pub struct DesiredPath {
    dim: usize,
    /// p, ṗ, p̈ and s of (t, T).
    timed: Program,
    /// p of s (the geometric path).
    geometric: Program,
    /// s, ṡ, s̈ of (t, T) (an orientation path's time law).
    time_law: Program,
    samples: usize,
}

fn arg(g: &mut Graph, name: &str) -> Id {
    g.var(
        name,
        VarKind::Arg {
            arg: name.into(),
            access: name.into(),
        },
    )
}

/// Lower `path`'s definitions with the names of `env`; those that read a name still unbound
/// are left for a second pass.
fn lower_p(g: &mut Graph, env: &mut Env, path: &Path) -> Result<Vec<Id>, String> {
    let defs: Vec<_> = path
        .definitions
        .iter()
        .map(|d| flebot_model_spec::Definition {
            name: d.name.clone(),
            span: d.span,
            value: flebot_model_spec::Value::Scalar(d.value.clone()),
            depends_on_coordinates: false,
        })
        .collect();
    env.bind_all(g, &defs);
    path.p
        .iter()
        .map(|e| env.lower(g, e).map_err(|u| format!("p reads `{}`", u.0)))
        .collect()
}

fn base_env(g: &mut Graph) -> Env {
    let mut env = Env::default();
    let pi = g.constant(std::f64::consts::PI);
    env.names.insert("pi".into(), Bound::Scalar(pi));
    env
}

impl DesiredPath {
    /// Compile a (checked) path. Fails only on a name the loader would have refused.
    pub fn new(path: &Path) -> Result<Self, String> {
        let mut g = Graph::new();
        let mut env = base_env(&mut g);
        let t = arg(&mut g, "t");
        let tt = arg(&mut g, "T");
        env.names.insert("t".into(), Bound::Scalar(t));
        env.names.insert("T".into(), Bound::Scalar(tt));
        // First the definitions that do not read s (those s(t) may read), then s, then the rest.
        let mut first = env.clone();
        lower_p(&mut g, &mut first, path).ok();
        let s = first
            .lower(&mut g, &path.s)
            .map_err(|u| format!("s reads `{}`", u.0))?;
        env.names.insert("s".into(), Bound::Scalar(s));
        let p = lower_p(&mut g, &mut env, path)?;
        let var_t = g
            .var_index(&VarKind::Arg {
                arg: "t".into(),
                access: "t".into(),
            })
            .ok_or("no t")?;
        let mut d = Differentiator::new(var_t);
        let v: Vec<Id> = p.iter().map(|x| d.diff(&mut g, *x)).collect();
        let a: Vec<Id> = v.iter().map(|x| d.diff(&mut g, *x)).collect();
        let n = p.len();
        let outputs = [("p", p), ("p_dot", v), ("p_ddot", a), ("s", vec![s])]
            .map(|(name, ids)| (name.to_string(), ids.len(), 1, ids));
        let timed = Program::from_roots(&g, "desired_path", &[], &outputs, &[]);
        // The time law and its derivatives, after (and apart from) the path's program.
        let sd = d.diff(&mut g, s);
        let sdd = d.diff(&mut g, sd);
        let time_law = Program::from_roots(
            &g,
            "time_law",
            &[],
            &[("s".to_string(), 3, 1, vec![s, sd, sdd])],
            &[],
        );
        let mut g2 = Graph::new();
        let mut env2 = base_env(&mut g2);
        let sv = arg(&mut g2, "s");
        env2.names.insert("s".into(), Bound::Scalar(sv));
        let p2 = lower_p(&mut g2, &mut env2, path)?;
        let geometric = Program::from_roots(
            &g2,
            "geometric_path",
            &[],
            &[("p".to_string(), n, 1, p2)],
            &[],
        );
        Ok(DesiredPath {
            dim: n,
            timed,
            geometric,
            time_law,
            samples: path.samples,
        })
    }

    /// Dimension of the task space.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// p(s(t)), its velocity and acceleration at `t`, for a motion of duration `t_motion`:
    /// p_d(0) at rest before 0, p_d(T) at rest after T.
    pub fn at(&self, t: f64, t_motion: f64) -> PathPoint {
        let (tc, moving) = if t >= t_motion {
            (t_motion, false)
        } else if t <= 0.0 {
            (0.0, false)
        } else {
            (t, true)
        };
        let out = self.eval_timed(tc, t_motion);
        let zero = vec![0.0; self.dim];
        let mut it = out.into_iter();
        let mut next = || it.next().map(|v| v.data).unwrap_or_default();
        let (p, v, a) = (next(), next(), next());
        PathPoint {
            p,
            p_dot: if moving { v } else { zero.clone() },
            p_ddot: if moving { a } else { zero },
        }
    }

    fn eval_timed(&self, t: f64, t_motion: f64) -> Vec<crate::interp::Value<f64>> {
        // No guards in the program: evaluation cannot fail.
        self.timed.eval(&[t, t_motion]).unwrap_or_default()
    }

    /// s(t) for a motion of duration `t_motion` (unclamped).
    pub fn s(&self, t: f64, t_motion: f64) -> f64 {
        self.eval_timed(t, t_motion)
            .get(3)
            .map_or(f64::NAN, |v| v.data[0])
    }

    /// `(s, ṡ, s̈)` at `t` for a motion of duration `t_motion`, as [`DesiredPath::at`] holds
    /// the path: s(0) at rest before 0, s(T) at rest after T.
    pub fn time_law(&self, t: f64, t_motion: f64) -> [f64; 3] {
        let (tc, moving) = if t >= t_motion {
            (t_motion, false)
        } else if t <= 0.0 {
            (0.0, false)
        } else {
            (t, true)
        };
        let v = self
            .time_law
            .eval(&[tc, t_motion])
            .ok()
            .and_then(|o| o.into_iter().next())
            .map(|v| v.data)
            .unwrap_or_default();
        let get = |i: usize| v.get(i).copied().unwrap_or(f64::NAN);
        if moving {
            [get(0), get(1), get(2)]
        } else {
            [get(0), 0.0, 0.0]
        }
    }

    /// The points of the geometric path at s = k / samples, k = 0 .. samples − 1.
    pub fn samples(&self) -> Vec<Vec<f64>> {
        (0..self.samples)
            .map(|k| {
                let s = k as f64 / self.samples as f64;
                self.geometric
                    .eval(&[s])
                    .ok()
                    .and_then(|o| o.into_iter().next())
                    .map(|v| v.data)
                    .unwrap_or_default()
            })
            .collect()
    }

    /// Check the path over a motion of `t_motion`: s(0) = 0, s(T) = 1, and p, ṗ, p̈ finite at
    /// 1001 instants of [0, T]. The error names what is wrong and when.
    pub fn check(&self, t_motion: f64) -> Result<(), String> {
        for (t, want) in [(0.0, 0.0), (t_motion, 1.0)] {
            let s = self.s(t, t_motion);
            if !((s - want).abs() <= 1e-9) {
                return Err(format!(
                    "the time law gives s({t}) = {s}, expected {want} (s runs from 0 at t = 0 \
                     to 1 at t = T)"
                ));
            }
        }
        let n = 1000;
        for k in 0..=n {
            let t = t_motion * k as f64 / n as f64;
            let out = self.eval_timed(t, t_motion);
            for v in out.iter().take(3) {
                if let Some(i) = v.data.iter().position(|x| !x.is_finite()) {
                    return Err(format!(
                        "the path's {}[{i}] is {} at t = {t} s",
                        v.name, v.data[i]
                    ));
                }
            }
        }
        Ok(())
    }
}
