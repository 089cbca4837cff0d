//! Closed-loop simulation of a flebot arm, as a library: an experiment ([`Setup`], from an
//! experiment file such as `experiments/flebot2-trials.toml`) run on any generated model: the
//! composite controller ([`flebot_runtime::controller::Controller`] on the arm's generated
//! model) driving the simulated arm ([`flebot_runtime::plant::Plant`]), with the figures of
//! merit the paper reports, ablations of the control law, a robustness map and text and JSON
//! reports. The `flebot simulate` command is a thin layer over it (its flags, the embedded
//! arms, CSV and SVG figures); a user's crate runs its own arm with [`run_arm`]:
//!
//! ```ignore
//! let exp = flebot_model_spec::experiment::load_file("trials.toml")?;
//! let setup = flebot_sim::Setup::new::<arm::Model, 3, 2>(exp, deflection_names)?;
//! let trials = flebot_sim::run_arm::<arm::Model, 3, 2>(&setup, &flebot_sim::Options::for_setup(&setup))?;
//! ```
//!
//! Nothing of an experiment is written here:
//!
//! - The desired path p_d(t) = p(s(t)) is the experiment's (eq (50)-(51) for FLEBOT II), with
//!   velocity and acceleration derived symbolically; p_d(T) held for `hold` seconds after.
//! - Trial 1 starts at rest in static equilibrium under gravity with the tip at the
//!   experiment's start point, the inverse kinematics started from its guess. The controller's
//!   integrator is warm-started at the voltage that holds that state (`z = K_I⁻¹ J_θ Ω⁻¹
//!   V_hold`, `χ1 = 0`): the start is an equilibrium of the closed loop, as if the controller
//!   had been holding the arm there (`cold_start` sets `z = 0`).
//! - Each next trial starts from the state in which the previous one ends: plant state and
//!   controller state.
//! - The plant may carry a different payload than the controller's model believes: both are
//!   the experiment's payload parameter (a run-time parameter of one generated model), any
//!   value > 0 ([`Options::plant_payload`], [`Options::controller_payload`]).
//! - The robustness map ([`sweep_arm`]) runs the experiment's `[sweep]` grid (plant payload ×
//!   stiffness error × noise × Ts × law), on a rayon pool with the feature `parallel`.
//! - The suite ([`suite_arm`]) adds ablations of the control law and the experiment's payload
//!   sweep (the plant's payload against a controller that keeps believing the sweep's
//!   controller payload and one told the truth).
//!
//! A pose task's arm (its tip a frame, `[chain] task = "pose"`, issue 26) runs its experiment
//! (a path with an orientation, `[path.orientation]`) with [`Setup::new_pose`] and
//! [`run_pose_arm`]: the pose law ([`flebot_runtime::controller::PoseController`]), the
//! errors per axis in mm and mrad ([`pose`], [`pose_report`], [`pose_sweep`]).
//!
//! Modules: [`experiment`] (the experiment on an arm), [`options`], [`run`](mod@run) (the
//! loop), [`series`] (the recorded samples), [`metrics`], [`suite`](mod@suite),
//! [`robustness`], [`report`] (JSON, text), [`work`] (a run's work, estimated before it
//! starts). It depends on the runtime, the spec format and
//! the generator's IR (for the path), not on clap, plotters or any arm.

pub mod experiment;
pub mod metrics;
pub mod options;
pub mod pose;
pub mod pose_report;
pub mod pose_sweep;
pub mod report;
pub mod robustness;
pub mod run;
pub mod senses;
pub mod series;
pub mod suite;
pub mod work;

pub use experiment::Setup;
pub use metrics::Metrics;
pub use options::{
    model_with_payload, Law, Options, MAX_GAUGE_FILTER, MAX_HOLD, MAX_SUBSTEPS, MAX_T, MAX_TS,
    MIN_T, MIN_TS,
};
pub use pose::{run_pose_arm, PoseMetrics, PoseSample, PoseTrial};
pub use pose_report::{pose_report_json, pose_trials_table};
pub use pose_sweep::sweep_pose_arm;
pub use report::{
    ablations_table, failure_kind, laws_json, laws_table, report_json, sweep_rows, sweep_table,
    trial_json, trials_table,
};
pub use robustness::{
    map_json, map_table, point_options, sweep_arm, GridPoint, PointResult, RobustnessMap,
};
pub use run::{run_arm, Trial};
pub use series::Sample;
pub use suite::{run_ablations, suite_arm, suite_plan, Ablation, SweepPoint};
pub use work::Work;
