//! The experiment a simulation runs: the loaded file ([`flebot_model_spec::experiment`]), its
//! desired path compiled ([`flebot_codegen::experiment::DesiredPath`]), and what the reports
//! need of the arm it runs on (its sampling period, the names of its deflections), checked
//! against the arm's dimensions.

use flebot_codegen::experiment::DesiredPath;
use flebot_model_spec::experiment::{Experiment, NoiseLevels};
use flebot_runtime::plant::Noise;
use flebot_runtime::ArmModel;

/// An experiment ready to run on one arm.
#[derive(Clone, Debug)]
pub struct Setup {
    pub experiment: Experiment,
    pub path: DesiredPath,
    /// The arm's sampling period, s.
    pub ts: f64,
    /// The arm's deflection names, in coordinate order (tables, CSV, figures).
    pub deflections: Vec<String>,
}

impl Setup {
    /// Prepare `experiment` for the arm `A` (whose deflections are named `deflections`):
    /// the path compiled and checked over [0, T], every dimension checked against the arm's,
    /// and its payload parameter against the arm's run-time parameters.
    pub fn new<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
        experiment: Experiment,
        deflections: Vec<String>,
    ) -> Result<Self, String> {
        let file = experiment.source.name.clone();
        let path = DesiredPath::new(&experiment.path).map_err(|e| format!("{file}: {e}"))?;
        path.check(experiment.t_motion)
            .map_err(|e| format!("{file}: [path]: {e}"))?;
        let at = |span: flebot_model_spec::Span| {
            let (l, c) = experiment.source.line_col(span.start);
            format!("{file}:{l}:{c}")
        };
        let arm = format!("the arm `{}` ({NR} joints, {NF} deflections)", A::NAME);
        let dims = [
            ("the path p", experiment.path.dim()),
            ("the start tip", experiment.start.tip.len()),
            ("the start guess", experiment.start.guess.len()),
            ("the region's theta", experiment.region.theta.len()),
        ];
        for (what, n) in dims {
            if n != NR {
                return Err(format!(
                    "{file}: {what} has {n} entries, but {arm} needs {NR} (one per joint and \
                     task-space coordinate)"
                ));
            }
        }
        if deflections.len() != NF {
            return Err(format!("{} deflection names for {arm}", deflections.len()));
        }
        if experiment.arm != A::NAME {
            return Err(format!(
                "{}: the experiment is for the arm `{}`, not {arm}",
                at(experiment.arm_span),
                experiment.arm
            ));
        }
        if let Some(p) = &experiment.payload {
            if !A::PARAM_INFO.iter().any(|i| i.name == p.parameter) {
                let names: Vec<&str> = A::PARAM_INFO.iter().map(|i| i.name).collect();
                return Err(format!(
                    "{}: the payload parameter `{}` is not a run-time parameter of {arm} (it \
                     has: {})",
                    at(p.parameter_span),
                    p.parameter,
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                ));
            }
        }
        Ok(Setup {
            experiment,
            path,
            ts: A::TS,
            deflections,
        })
    }

    /// The sensor noise of `--noise` (None: the experiment gives no levels).
    pub fn noise(&self) -> Option<Noise> {
        self.experiment.noise.map(|n: NoiseLevels| Noise {
            theta: n.theta,
            e: n.e,
            theta_dot: n.theta_dot,
        })
    }

    /// Names of the task-space axes: x, y, z (or 1, 2, … beyond three).
    pub fn axes(&self) -> Vec<String> {
        let m = self.experiment.path.dim();
        (0..m)
            .map(|i| match (m <= 3, i) {
                (true, 0) => "x".into(),
                (true, 1) => "y".into(),
                (true, 2) => "z".into(),
                _ => (i + 1).to_string(),
            })
            .collect()
    }
}
