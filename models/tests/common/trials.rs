//! The FLEBOT II trials (experiments/flebot2-trials.toml, embedded and loaded once): the start
//! point of trial 1 and the first guess of its inverse kinematics, for the tests that start
//! where the paper's trials start. Each test binary that uses it declares
//! `#[path = "common/trials.rs"] mod trials;`.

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
