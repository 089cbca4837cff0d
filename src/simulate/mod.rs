//! `flebot simulate`: an experiment ([`Setup`], from an experiment file such as the embedded
//! `experiments/flebot2-trials.toml`) in closed loop: the composite controller
//! ([`flebot_runtime::controller::Controller`] on the arm's generated model) driving the
//! simulated arm ([`flebot_runtime::plant::Plant`]), with the figures of merit the paper
//! reports, ablations of the control law, and CSV / SVG / HTML output.
//!
//! The simulator is generic over the arm (`A: ArmModel<NR, NF>`): [`run_arm`] and
//! [`suite_arm`] run any generated arm with an experiment prepared for it ([`Setup::new`]);
//! [`run`] and [`suite`] are the FLEBOT II trials. Nothing of an experiment is written here:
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
//! - The robustness map ([`sweep_arm`], `--sweep`) runs the experiment's `[sweep]` grid
//!   (plant payload × stiffness error × noise × Ts × law) in parallel.
//! - The suite ([`suite_arm`]) adds ablations of the control law and the experiment's payload
//!   sweep (the plant's payload against a controller that keeps believing the sweep's
//!   controller payload and one told the truth).
//!
//! Modules: [`experiment`] (the experiment on an arm), [`options`], [`run`](mod@run) (the
//! loop), [`metrics`], [`suite`](mod@suite), [`report`] (JSON, text), [`figures`] (CSV, SVG,
//! HTML).

pub mod experiment;
pub mod figures;
pub mod map_figures;
pub mod metrics;
pub mod options;
pub mod report;
pub mod robustness;
pub mod run;
pub mod senses;
pub mod suite;

pub use experiment::{Setup, FLEBOT2_TRIALS_PATH, FLEBOT2_TRIALS_TOML};
pub use figures::{
    csv, sweep_figure, write_atomic, write_outputs, write_outputs_with_map, SWEEP_FIGURE,
};
pub use map_figures::{map_figure, MapKind, MAP_ERROR_FIGURE, MAP_STABILITY_FIGURE};
pub use metrics::Metrics;
pub use options::{
    model_with_payload, Law, Options, MAX_GAUGE_FILTER, MAX_HOLD, MAX_SUBSTEPS, MAX_T, MAX_TS,
    MIN_T, MIN_TS,
};
pub use report::{
    ablations_table, failure_kind, laws_json, laws_table, report_json, sweep_rows, sweep_table,
    trial_json, trials_table,
};
pub use robustness::{
    map_json, map_table, point_options, sweep_arm, GridPoint, PointResult, RobustnessMap,
};
pub use run::{run_arm, Sample, Trial};
pub use suite::{run_ablations, suite_arm, suite_plan, Ablation, SweepPoint};

/// The FLEBOT II model.
pub type Flebot2 = flebot_models::flebot2::Model;

/// The FLEBOT II trials ([`Setup::flebot2`]) with `opts`.
pub fn run(opts: &Options) -> Result<Vec<Trial<3, 4>>, String> {
    run_arm::<Flebot2, 3, 4>(Setup::flebot2(), opts)
}

/// The FLEBOT II suite around `base`.
pub fn suite(base: &Options) -> Result<Vec<Ablation<3, 4>>, String> {
    suite_arm::<Flebot2, 3, 4>(Setup::flebot2(), base)
}
