//! The FLEBOT II trials (experiments/flebot2-trials.toml, embedded and loaded once): the start
//! point of trial 1 and the first guess of its inverse kinematics, for the tests that start
//! where the paper's trials start. Each test binary that uses it declares
//! `#[path = "../common/trials.rs"] mod trials;` in its `main.rs`.

use std::sync::OnceLock;

use flebot_model_spec::experiment::{self, Experiment};
use nalgebra::SVector;

/// The experiment, loaded once.
pub fn flebot2_trials() -> &'static Experiment {
    static EXP: OnceLock<Experiment> = OnceLock::new();
    EXP.get_or_init(|| {
        let text = include_str!("../../../experiments/flebot2-trials.toml");
        experiment::load("experiments/flebot2-trials.toml", text)
            .unwrap_or_else(|e| panic!("the FLEBOT II trials do not load:\n{e}"))
    })
}

/// Trial 1's start point, m.
pub fn start_tip() -> SVector<f64, 3> {
    SVector::from_column_slice(&flebot2_trials().start.tip)
}

/// The first guess of its inverse kinematics (the elbow branch θ3 < 0), rad.
pub fn start_guess() -> SVector<f64, 3> {
    SVector::from_column_slice(&flebot2_trials().start.guess)
}

/// The FLEBOT II trials as the simulator runs them (`flebot_sim`), on the generated FLEBOT II
/// model, prepared once: what `flebot simulate` runs by default.
#[allow(dead_code)]
pub fn flebot2() -> &'static flebot_sim::Setup {
    static SETUP: OnceLock<flebot_sim::Setup> = OnceLock::new();
    SETUP.get_or_init(|| {
        let spec =
            flebot_model_spec::load(flebot_models::FLEBOT2_PATH, flebot_models::FLEBOT2_TOML)
                .unwrap_or_else(|e| panic!("the FLEBOT II spec does not load:\n{e}"));
        let names = spec.deflections.into_iter().map(|c| c.name).collect();
        flebot_sim::Setup::new::<flebot_models::flebot2::Model, 3, 4>(
            flebot2_trials().clone(),
            names,
        )
        .unwrap_or_else(|e| panic!("the FLEBOT II trials do not fit FLEBOT II: {e}"))
    })
}

/// The simulator's options of the FLEBOT II trials.
#[allow(dead_code)]
pub fn flebot2_options() -> flebot_sim::Options {
    flebot_sim::Options::for_setup(flebot2())
}

/// The FLEBOT II trials with `opts`.
#[allow(dead_code)]
pub fn run(opts: &flebot_sim::Options) -> Result<Vec<flebot_sim::Trial<3, 4>>, String> {
    flebot_sim::run_arm::<flebot_models::flebot2::Model, 3, 4>(flebot2(), opts)
}

#[allow(unused_imports)]
pub use flebot_sim::MAX_SUBSTEPS;
