//! The library behind the `flebot` command: evaluation of every model quantity at a
//! configuration, through the generated code (embedded FLEBOT II spec) or through the IR
//! interpreter (any spec file), in one shape so that both print alike; and the closed-loop
//! simulation of the paper's trials ([`simulate`]).

pub mod audit;
pub mod check;
pub mod eval;
pub mod simulate;

/// The specs flebot ships, loaded (their text and paths are `flebot_models::*_TOML`,
/// `*_PATH`). They are checked by `flebot-models`' build script, so loading cannot fail.
pub mod specs {
    use flebot_model_spec::{load, Spec, SpecError};
    use flebot_models::{
        ARM3_FLEX_PATH, ARM3_FLEX_TOML, ARM6_PATH, ARM6_TOML, FLEBOT2_CHAIN_PATH,
        FLEBOT2_CHAIN_TOML, FLEBOT2_PATH, FLEBOT2_TOML, PLANAR2_PATH, PLANAR2_TOML, UR5_FLEX_PATH,
        UR5_FLEX_TOML,
    };

    /// The embedded FLEBOT II spec.
    pub fn flebot2() -> Spec {
        load(FLEBOT2_PATH, FLEBOT2_TOML).unwrap_or_else(|e| unreachable_spec(e))
    }

    /// The embedded chain-written FLEBOT II spec.
    pub fn flebot2_chain() -> Spec {
        load(FLEBOT2_CHAIN_PATH, FLEBOT2_CHAIN_TOML).unwrap_or_else(|e| unreachable_spec(e))
    }

    /// The embedded 6-joint arm imported from a URDF.
    pub fn arm6() -> Spec {
        load(ARM6_PATH, ARM6_TOML).unwrap_or_else(|e| unreachable_spec(e))
    }

    /// The embedded 3-joint arm with a flexible link, imported from a URDF.
    pub fn arm3_flex() -> Spec {
        load(ARM3_FLEX_PATH, ARM3_FLEX_TOML).unwrap_or_else(|e| unreachable_spec(e))
    }

    /// The embedded UR5 with its forearm flexible (a pose task), imported from its URDF.
    pub fn ur5_flex() -> Spec {
        load(UR5_FLEX_PATH, UR5_FLEX_TOML).unwrap_or_else(|e| unreachable_spec(e))
    }

    /// The embedded planar two-link spec.
    pub fn planar2() -> Spec {
        load(PLANAR2_PATH, PLANAR2_TOML).unwrap_or_else(|e| unreachable_spec(e))
    }

    #[cold]
    fn unreachable_spec(e: SpecError) -> ! {
        // The embedded specs are compiled by the build script of flebot-models, which fails
        // the build on a bad spec.
        panic!("embedded spec does not load:\n{e}")
    }
}
