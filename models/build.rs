// The build script the README's "Your own arm" tells a user to write, for the arms flebot
// ships. FLEBOT II keeps its payload `mp` as a run-time parameter (`runtime = true` in the
// spec): the simulator sets the plant's and the controller's payloads independently. More
// modules exist for the benchmarks and the tests that compare the modes: every parameter
// folded, and every mass and stiffness (and, for the planar arm, length) at run time.
fn main() -> Result<(), flebot_codegen::Error> {
    flebot_codegen::Config::new()
        .runtime_variant("flebot2_folded", &[])
        .runtime_variant(
            "flebot2_all",
            &[
                "m3", "mp", "E2I2", "E3I3", "G2J2", "G3J3", "Im1", "Im2", "Im3",
            ],
        )
        .compile_specs(&["flebot2.toml"])?;
    flebot_codegen::Config::new()
        .runtime_variant("planar2_all", &["L1", "L2", "EI", "m2", "mp", "J1", "J2"])
        .compile_specs(&["planar2.toml"])?;
    // FLEBOT II written with the [chain] section (the chain machinery's test arm).
    flebot_codegen::compile_spec("flebot2_chain.toml")?;
    // With the `imported` feature: the arms imported from URDFs, a 6-joint spatial rigid arm
    // (`flebot import-urdf benches/peer/urdf/arm6.urdf`: its tip has 3 coordinates, so the
    // module has the model functions and no ArmModel impl) and a 3-joint spatial arm with its
    // upper arm made flexible (`models/arm3_flex.toml`, closed-loop in
    // experiments/arm3-flex-trials.toml), and the UR5 and the Panda with a forearm flexible as
    // pose tasks (`models/ur5_flex.toml`, `models/panda_flex.toml`, issue 26: the pose law's
    // closed loop).
    if std::env::var_os("CARGO_FEATURE_IMPORTED").is_some() {
        flebot_codegen::Config::new().compile_specs(&["arm6.toml", "arm3_flex.toml"])?;
        // The flexible UR5's last link's mass at run time: the payload axis of its sweep (a
        // payload at wrist_3's origin adds to it; experiments/ur5-flex-pose.toml), as
        // FLEBOT II's `mp`. Its spec stays the importer's output exactly.
        flebot_codegen::Config::new()
            .runtime_parameters(&["wrist_3_link_m"])
            .compile_specs(&["ur5_flex.toml"])?;
        // The flexible Panda (7 joints, a pose task with a posture for its spare joint;
        // experiments/panda-flex-pose.toml): its hand's mass at run time, the payload axis of
        // its sweep (a payload held at the hand's centre of mass adds to it).
        flebot_codegen::Config::new()
            .runtime_parameters(&["panda_hand_m"])
            .compile_specs(&["panda_flex.toml"])?;
    }
    // With the `peer-arms` feature (not a default): the real robots of benches/peer/urdf.
    if std::env::var_os("CARGO_FEATURE_PEER_ARMS").is_some() {
        flebot_codegen::Config::new().compile_specs(&["ur5.toml", "panda.toml", "iiwa.toml"])?;
    }
    // With `libm-twins`: FLEBOT II and the planar arm again, naming `crate::libm::runtime`
    // (whose `math` is libm's) instead of the runtime: tests/libm_matches_std.rs.
    if std::env::var_os("CARGO_FEATURE_LIBM_TWINS").is_some() {
        let out = std::path::PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
        let dir = out.join("libm");
        std::fs::create_dir_all(&dir).map_err(|source| flebot_codegen::Error::Io {
            path: dir.clone(),
            source,
        })?;
        flebot_codegen::Config::new()
            .runtime_path("crate::libm::runtime")
            .out_dir(dir)
            .compile_specs(&["flebot2.toml", "planar2.toml"])?;
    }
    // With `lagrange-peers`: arm6 derived the Lagrangian way (the reference its recursive
    // module is benchmarked against, benches/recursive.rs), in OUT_DIR/lagrange.
    if std::env::var_os("CARGO_FEATURE_LAGRANGE_PEERS").is_some() {
        let out = std::path::PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
        let dir = out.join("lagrange");
        std::fs::create_dir_all(&dir).map_err(|source| flebot_codegen::Error::Io {
            path: dir.clone(),
            source,
        })?;
        flebot_codegen::Config::new()
            .dynamics(flebot_codegen::DynamicsPath::Lagrange)
            .out_dir(dir)
            .compile_specs(&["arm6.toml"])?;
    }
    Ok(())
}
