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
    /// A pose task's orientation path on SO(3) (None: a position task).
    pub orientation: Option<crate::pose::OrientationPath>,
    /// A redundant pose task's posture objective, the arm's spec's `[controller] posture` and
    /// `posture_gain` (None: none; set by whoever loads the spec, [`Setup::with_posture`]).
    pub posture: Option<flebot_model_spec::Posture>,
    /// The (T, Ts) pairs whose ticks [`Setup::check_path_at_ticks`] found the path finite at
    /// (a sweep's points share a few).
    checked: std::sync::Arc<std::sync::Mutex<Vec<(u64, u64)>>>,
}

impl Setup {
    /// Prepare `experiment` for the arm `A` (whose deflections are named `deflections`):
    /// the path compiled and checked over [0, T], every dimension checked against the arm's,
    /// and its payload parameter against the arm's run-time parameters.
    pub fn new<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
        experiment: Experiment,
        deflections: Vec<String>,
    ) -> Result<Self, String> {
        if let Some(o) = &experiment.path.orientation {
            let (l, c) = experiment.source.line_col(o.span.start);
            return Err(format!(
                "{}:{l}:{c}: [path.orientation]: the arm `{}` has a point task (a tip of {NR} \
                 coordinates); an orientation path is a pose task's (`[chain] task = \"pose\"`)",
                experiment.source.name,
                A::NAME
            ));
        }
        Self::build::<A, NR, NF>(experiment, deflections, NR)
    }

    /// Prepare `experiment` for the pose-task arm `A` (a [`flebot_runtime::PoseModel`]): as
    /// [`Setup::new`], with a path of the tip frame's origin (3 coordinates) and its
    /// orientation (`[path.orientation]`, required), the start's tip a position.
    pub fn new_pose<A: flebot_runtime::PoseModel<NR, NF>, const NR: usize, const NF: usize>(
        experiment: Experiment,
        deflections: Vec<String>,
    ) -> Result<Self, String> {
        let Some(o) = &experiment.path.orientation else {
            return Err(format!(
                "{}: [path]: the arm `{}` has a pose task (`[chain] task = \"pose\"`): its path \
                 needs the tip frame's orientation, [path.orientation] (rotation_vectors or \
                 quaternions; README \"Experiments\")",
                experiment.source.name,
                A::NAME
            ));
        };
        let orientation = crate::pose::OrientationPath::new(o);
        let mut s = Self::build::<A, NR, NF>(experiment, deflections, 3)?;
        s.orientation = Some(orientation);
        Ok(s)
    }

    /// [`Setup::new`] for a task of `task` coordinates (the path's and the start tip's).
    fn build<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
        experiment: Experiment,
        deflections: Vec<String>,
        task: usize,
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
            ("the path p", experiment.path.dim(), task),
            ("the start tip", experiment.start.tip.len(), task),
            ("the start guess", experiment.start.guess.len(), NR),
            ("the region's theta", experiment.region.theta.len(), NR),
        ];
        for (what, n, want) in dims {
            if n != want {
                return Err(if task == NR {
                    format!(
                        "{file}: {what} has {n} entries, but {arm} needs {NR} (one per joint and \
                         task-space coordinate)"
                    )
                } else {
                    format!(
                        "{file}: {what} has {n} entries, but {arm} needs {want} (a pose task: \
                         the path and the start tip are the frame's origin, the guess and the \
                         region one entry per joint)"
                    )
                });
            }
        }
        if deflections.len() != NF {
            return Err(format!("{} deflection names for {arm}", deflections.len()));
        }
        for (i, (name, _)) in experiment.deflection_figures.iter().enumerate() {
            if !deflections.contains(name) {
                return Err(format!(
                    "{file}: [paper] deflections entry {i}: `{name}` is not a deflection of \
                     {arm} (it has: {}); its figure would be missing",
                    deflections.join(", ")
                ));
            }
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
            orientation: None,
            posture: None,
            checked: Default::default(),
        })
    }

    /// With the posture objective of the arm's spec (`spec.controller.posture`): the pose
    /// law's spare joints are drawn to it (DESIGN 3e). Its length is checked against the
    /// arm's joints when the controller is made.
    pub fn with_posture(mut self, posture: Option<flebot_model_spec::Posture>) -> Self {
        self.posture = posture;
        self
    }

    /// The desired path at every tick of a run of `t_motion` s sampled every `ts` s: p, ṗ
    /// and p̈ finite (the loader checks them at 1001 instants of [0, T]; a path can be
    /// non-finite between them, and a run must not find out by stopping a trial). The error
    /// names the file, the quantity and the instant.
    pub fn check_path_at_ticks(&self, t_motion: f64, ts: f64) -> Result<(), String> {
        let key = (t_motion.to_bits(), ts.to_bits());
        let seen = |s: &Self| s.checked.lock().is_ok_and(|c| c.contains(&key));
        if seen(self) {
            return Ok(());
        }
        let n = (t_motion / ts).ceil() as usize;
        for k in 0..=n {
            let t = (k as f64 * ts).min(t_motion);
            let d = self.path.at(t, t_motion);
            for (what, v) in [("p", &d.p), ("p_dot", &d.p_dot), ("p_ddot", &d.p_ddot)] {
                if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                    return Err(format!(
                        "{}: [path]: the desired path's {what}[{i}] is {} at t = {t} s (tick {k} \
                         of a run at Ts = {} ms), between the instants the loader checks",
                        self.experiment.source.name,
                        v[i],
                        ts * 1e3
                    ));
                }
            }
        }
        if let Ok(mut c) = self.checked.lock() {
            c.push(key);
        }
        Ok(())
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
