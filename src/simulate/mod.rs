//! `flebot simulate`: the simulation library ([`flebot_sim`], re-exported whole) with what
//! the command adds: the FLEBOT II trials embedded ([`flebot2`], [`run`], [`suite`]) and the
//! CSV, SVG and HTML outputs ([`figures`], [`map_figures`], [`pose_figures`], on plotters).

pub use flebot_sim::*;

pub mod figures;
pub mod map_figures;
pub mod pose_figures;

pub use figures::{
    csv, sweep_figure, write_atomic, write_outputs, write_outputs_with_map, SWEEP_FIGURE,
};
pub use map_figures::{map_figure, MapKind, MAP_ERROR_FIGURE, MAP_STABILITY_FIGURE};
pub use pose_figures::{pose_csv, write_pose_outputs};

use std::sync::OnceLock;

pub use flebot_models::{FLEBOT2_TRIALS_PATH, FLEBOT2_TRIALS_TOML};

/// The FLEBOT II model, and its numbers of joints and deflections (the generated module's).
pub type Flebot2 = flebot_models::flebot2::Model;
/// FLEBOT II's joints.
pub const NR: usize = flebot_models::flebot2::N_R;
/// FLEBOT II's deflections.
pub const NF: usize = flebot_models::flebot2::N_F;

/// The FLEBOT II trials (`experiments/flebot2-trials.toml`, embedded) on the generated
/// FLEBOT II model (loaded once).
pub fn flebot2() -> &'static Setup {
    static SETUP: OnceLock<Setup> = OnceLock::new();
    SETUP.get_or_init(|| {
        let exp = flebot_model_spec::experiment::load(FLEBOT2_TRIALS_PATH, FLEBOT2_TRIALS_TOML)
            .unwrap_or_else(|e| panic!("the embedded experiment does not load:\n{e}"));
        Setup::new::<Flebot2, NR, NF>(exp, flebot2_deflections())
            .unwrap_or_else(|e| panic!("the embedded experiment does not fit FLEBOT II: {e}"))
    })
}

/// The deflection names of the embedded FLEBOT II spec (ey2, ey3, ez2, ez3).
pub fn flebot2_deflections() -> Vec<String> {
    crate::specs::flebot2()
        .deflections
        .iter()
        .map(|c| c.name.clone())
        .collect()
}

/// The options of the FLEBOT II trials.
pub fn flebot2_options() -> Options {
    Options::for_setup(flebot2())
}

/// The FLEBOT II trials ([`flebot2`]) with `opts`.
pub fn run(opts: &Options) -> Result<Vec<Trial<NR, NF>>, String> {
    run_arm::<Flebot2, NR, NF>(flebot2(), opts)
}

/// The FLEBOT II suite around `base`.
pub fn suite(base: &Options) -> Result<Vec<Ablation<NR, NF>>, String> {
    suite_arm::<Flebot2, NR, NF>(flebot2(), base)
}
