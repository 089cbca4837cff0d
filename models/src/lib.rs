//! The arms flebot ships, generated from their specs by `build.rs` through the public build
//! API (`flebot_codegen::compile_spec`, `Config::variant`) and included with
//! [`flebot_runtime::include_model!`], exactly as a user's crate does for its own arm.
//!
//! Nothing here is written by hand for a particular arm: every module is generated.
#![cfg_attr(not(feature = "std"), no_std)]

/// FLEBOT II (Konno, Deman and Uchiyama), generated from `models/flebot2.toml`.
pub mod flebot2 {
    flebot_runtime::include_model!("flebot2");
}

/// The planar two-link arm with one flexible link, generated from `models/planar2.toml`.
pub mod planar2 {
    flebot_runtime::include_model!("planar2");
}

/// FLEBOT II written with the `[chain]` section, generated from `models/flebot2_chain.toml`:
/// the same model as [`flebot2`] (tests/chain.rs).
pub mod flebot2_chain {
    flebot_runtime::include_model!("flebot2_chain");
}

/// A 6-joint spatial rigid arm with full inertia tensors, imported from
/// `benches/peer/urdf/arm6.urdf` (`models/arm6.toml`): the model functions only (a 3-coordinate
/// tip for 6 joints: no controller).
#[cfg(feature = "imported")]
pub mod arm6 {
    flebot_runtime::include_model!("arm6");
}

/// A 3-joint spatial arm imported from `benches/peer/urdf/arm3.urdf` with its upper arm `a2`
/// made flexible (`models/arm3_flex.toml`): rigid bodies with inertia tensors and a beam.
#[cfg(feature = "imported")]
pub mod arm3_flex {
    flebot_runtime::include_model!("arm3_flex");
}

/// The UR5 with its forearm flexible, a pose task (`models/ur5_flex.toml`, issue 26): its tip
/// is a frame, so the module implements `ArmModel` and `PoseModel` (the pose law,
/// `flebot_runtime::controller::PoseController`). Its last link's mass `wrist_3_link_m` is a
/// run-time parameter (`build.rs`): the payload axis of `experiments/ur5-flex-pose.toml`.
#[cfg(feature = "imported")]
pub mod ur5_flex {
    flebot_runtime::include_model!("ur5_flex");
}

/// The Panda with its fingers locked and its forearm (link 4) flexible, a pose task
/// (`models/panda_flex.toml`, issue 26): seven joints for the six task coordinates, the spare
/// joint drawn to the spec's `[controller] posture` in the null space of the pose Jacobian.
/// Its hand's mass `panda_hand_m` is a run-time parameter (`build.rs`): the payload axis of
/// `experiments/panda-flex-pose.toml`.
#[cfg(feature = "imported")]
pub mod panda_flex {
    flebot_runtime::include_model!("panda_flex");
}

/// The real robots imported from their URDFs (`benches/peer/urdf`, LICENSES.md there), with the
/// `peer-arms` feature: UR5 (`models/ur5.toml`), Panda with its fingers locked
/// (`models/panda.toml`) and KUKA iiwa (`models/iiwa.toml`). Model functions only (a
/// 3-coordinate tip); the flexible UR5 and Panda are [`ur5_flex`] and [`panda_flex`] (default
/// feature `imported`).
#[cfg(feature = "peer-arms")]
pub mod peer_arms {
    pub mod ur5 {
        flebot_runtime::include_model!("ur5");
    }
    pub mod panda {
        flebot_runtime::include_model!("panda");
    }
    pub mod iiwa {
        flebot_runtime::include_model!("iiwa");
    }
}

/// The imported arm6 derived the Lagrangian way (M from the bodies' Jacobians, h from M's
/// derivatives): the reference the recursive module above is benchmarked against
/// (`benches/recursive.rs`).
#[cfg(feature = "lagrange-peers")]
pub mod lagrange {
    /// [`crate::arm6`], Lagrangian.
    pub mod arm6 {
        flebot_runtime::include_model!("lagrange/arm6");
    }
}

/// FLEBOT II and the planar arm generated a second time with `libm`'s functions (the
/// `libm-twins` feature, for `tests/libm_matches_std.rs`): the same code as [`crate::flebot2`]
/// and [`crate::planar2`], byte for byte but for the runtime path they name (`rt`, this
/// module's [`runtime`]), so that one `std` build compares the libm path of generated code
/// with the std path and the interpreter. (That the runtime and the modules build without
/// `std` at all is the firmware's build, `examples/firmware`.)
#[cfg(feature = "libm-twins")]
pub mod libm {
    /// The runtime as the twins see it: everything of `flebot_runtime`, with `math` its
    /// `libm` implementations whatever the `std` feature.
    pub mod runtime {
        pub use flebot_runtime::math::libm_fns as math;
        pub use flebot_runtime::*;
    }
    /// [`crate::flebot2`] on libm.
    pub mod flebot2 {
        flebot_runtime::include_model!("libm/flebot2");
    }
    /// [`crate::planar2`] on libm.
    pub mod planar2 {
        flebot_runtime::include_model!("libm/planar2");
    }
}

/// FLEBOT II with every parameter folded (the benchmarks' `generated`, and the reference of
/// the run-time parameter tests).
pub mod flebot2_folded {
    flebot_runtime::include_model!("flebot2_folded");
}

/// FLEBOT II with every mass and stiffness a run-time parameter.
pub mod flebot2_all {
    flebot_runtime::include_model!("flebot2_all");
}

/// The planar arm with every mass, length and stiffness a run-time parameter.
pub mod planar2_all {
    flebot_runtime::include_model!("planar2_all");
}

/// The FLEBOT II spec, embedded (what `flebot` runs when no spec is given).
pub const FLEBOT2_TOML: &str = include_str!("../flebot2.toml");
/// Path of the FLEBOT II spec relative to the workspace root.
pub const FLEBOT2_PATH: &str = "models/flebot2.toml";
/// The chain-written FLEBOT II spec, embedded.
pub const FLEBOT2_CHAIN_TOML: &str = include_str!("../flebot2_chain.toml");
/// Path of the chain-written FLEBOT II spec relative to the workspace root.
pub const FLEBOT2_CHAIN_PATH: &str = "models/flebot2_chain.toml";
/// The imported 6-joint arm's spec, embedded.
pub const ARM6_TOML: &str = include_str!("../arm6.toml");
/// Path of the 6-joint arm's spec relative to the workspace root.
pub const ARM6_PATH: &str = "models/arm6.toml";
/// The imported 3-joint arm with a flexible link, embedded.
pub const ARM3_FLEX_TOML: &str = include_str!("../arm3_flex.toml");
/// Path of the 3-joint flexible arm's spec relative to the workspace root.
pub const ARM3_FLEX_PATH: &str = "models/arm3_flex.toml";
/// The flexible UR5's spec (a pose task), embedded.
pub const UR5_FLEX_TOML: &str = include_str!("../ur5_flex.toml");
/// Path of the flexible UR5's spec relative to the workspace root.
pub const UR5_FLEX_PATH: &str = "models/ur5_flex.toml";
/// The flexible Panda's spec (a pose task with a posture), embedded.
pub const PANDA_FLEX_TOML: &str = include_str!("../panda_flex.toml");
/// Path of the flexible Panda's spec relative to the workspace root.
pub const PANDA_FLEX_PATH: &str = "models/panda_flex.toml";
/// The planar two-link spec, embedded.
pub const PLANAR2_TOML: &str = include_str!("../planar2.toml");
/// Path of the planar two-link spec relative to the workspace root.
pub const PLANAR2_PATH: &str = "models/planar2.toml";
/// The FLEBOT II trials (the paper's experiment), embedded: what `flebot simulate` runs
/// without `--experiment`.
pub const FLEBOT2_TRIALS_TOML: &str = include_str!("../../experiments/flebot2-trials.toml");
/// Path of the FLEBOT II trials relative to the workspace root.
pub const FLEBOT2_TRIALS_PATH: &str = "experiments/flebot2-trials.toml";

/// The arms of this crate a controller runs on (their generated module implements the
/// controller's contract): `closed_loop_arms!(callback)` expands to
/// `callback! { module SPEC_PATH SPEC_TOML, … }`: each module with the constants of the spec
/// it was generated from (a variant's is its spec's). The one list of them, so that a dispatch by name
/// (`flebot simulate --experiment`) cannot drift from the modules: each module's `NAME`,
/// `N_R` and `N_F` come with it.
#[cfg(feature = "imported")]
#[macro_export]
macro_rules! closed_loop_arms {
    ($callback:ident) => {
        $callback! {
            flebot2 FLEBOT2_PATH FLEBOT2_TOML,
            planar2 PLANAR2_PATH PLANAR2_TOML,
            planar2_all PLANAR2_PATH PLANAR2_TOML,
            arm3_flex ARM3_FLEX_PATH ARM3_FLEX_TOML,
        }
    };
}

/// The arms of this crate the pose law runs on (a pose task, `[chain] task = "pose"`: their
/// generated module implements `PoseModel`): `pose_arms!(callback)` expands to
/// `callback! { module SPEC_PATH SPEC_TOML, … }`, as [`closed_loop_arms!`] does for the
/// point-task arms.
#[cfg(feature = "imported")]
#[macro_export]
macro_rules! pose_arms {
    ($callback:ident) => {
        $callback! {
            ur5_flex UR5_FLEX_PATH UR5_FLEX_TOML,
            panda_flex PANDA_FLEX_PATH PANDA_FLEX_TOML,
        }
    };
}

/// The arms of this crate the pose law runs on: none without the feature `imported`.
#[cfg(not(feature = "imported"))]
#[macro_export]
macro_rules! pose_arms {
    ($callback:ident) => {
        $callback! {}
    };
}

/// The arms of this crate a controller runs on (without the feature `imported`: the arms
/// imported from URDFs are left out); see the other definition.
#[cfg(not(feature = "imported"))]
#[macro_export]
macro_rules! closed_loop_arms {
    ($callback:ident) => {
        $callback! {
            flebot2 FLEBOT2_PATH FLEBOT2_TOML,
            planar2 PLANAR2_PATH PLANAR2_TOML,
            planar2_all PLANAR2_PATH PLANAR2_TOML,
        }
    };
}
