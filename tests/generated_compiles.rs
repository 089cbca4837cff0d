//! Generated modules compile, without a warning, in a crate that is not flebot's: a scratch
//! crate (under `target/scratch/`, its build cached between runs) that depends on
//! `flebot-runtime` only, as a user's does, with `#![deny(warnings)]`. Each case is a spec the
//! loader accepts; the scratch program runs what each case claims.
//!
//! Cases: a spec without `[actuators]` (the model functions work; the controller and the plant
//! refuse it with `NoDrivers`).

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The planar spec with its `[actuators]` section removed, as model `noact`.
fn spec_without_actuators() -> String {
    let text = flebot_models::PLANAR2_TOML;
    let a = text.find("[actuators]").unwrap();
    let b = a + text[a..].find("\n\n").unwrap();
    let mut t = text[..a].to_string() + &text[b + 2..];
    t = t.replacen("name = \"planar2\"", "name = \"noact\"", 1);
    assert!(!t.contains("[actuators]"));
    t
}

const MAIN: &str = r#"#![deny(warnings)]
use flebot_runtime::controller::{Controller, SettingsError};
use flebot_runtime::nalgebra::{Vector1, Vector2};
use flebot_runtime::plant::{Plant, PlantError, PlantSettings, PlantState};
use flebot_runtime::ArmModel;

pub mod noact {
    include!("noact.rs");
}

fn main() {
    type A = noact::Model;
    assert!(A::DRIVERS.is_none());
    assert!(noact::PSI.is_empty() && noact::OMEGA.is_empty());
    let mut p = Vector2::zeros();
    A::tip_position(&Vector2::new(0.1, 0.2), &Vector1::new(0.0), &mut p);
    assert!(p.iter().all(|x| x.is_finite()) && p.norm() > 0.1);
    assert!(matches!(Controller::<A, 2, 1>::from_spec(), Err(SettingsError::NoDrivers)));
    let at_rest = PlantState::at_rest(Vector2::new(0.1, 0.2), Vector1::new(0.0));
    assert!(matches!(
        Plant::<A, 2, 1>::new(at_rest, PlantSettings::for_model::<A, 2, 1>()),
        Err(PlantError::NoDrivers)
    ));
    let mut off = PlantSettings::for_model::<A, 2, 1>();
    off.drivers = false;
    assert!(Plant::<A, 2, 1>::new(at_rest, off).is_ok(), "a plant without drivers runs unforced");
    println!("noact: ok");
}
"#;

fn write_crate(dir: &Path) {
    std::fs::create_dir_all(dir.join("src")).unwrap();
    let manifest = format!(
        "[package]\nname = \"generated-compiles\"\nversion = \"0.0.0\"\nedition = \"2021\"\npublish = false\n\n\
         [dependencies]\nflebot-runtime = {{ path = {:?} }}\n\n[workspace]\n",
        root().join("runtime").display().to_string()
    );
    std::fs::write(dir.join("Cargo.toml"), manifest).unwrap();
    // The workspace's lock file pins the same (cached) versions.
    std::fs::copy(root().join("Cargo.lock"), dir.join("Cargo.lock")).unwrap();
    std::fs::write(dir.join("src/main.rs"), MAIN).unwrap();
    let spec = flebot_model_spec::load("noact.toml", &spec_without_actuators())
        .unwrap_or_else(|e| panic!("{e}"));
    let code = flebot_codegen::generate(&spec, "noact.toml").unwrap().code;
    flebot_codegen::write_if_changed(&dir.join("src/noact.rs"), &code).unwrap();
}

#[test]
fn generated_modules_compile_without_warnings_in_a_user_crate() {
    let dir = root().join("target/scratch/generated-compiles");
    write_crate(&dir);
    let out = Command::new(env!("CARGO"))
        .args(["run", "--offline", "--quiet"])
        .current_dir(&dir)
        .env("CARGO_TARGET_DIR", dir.join("target"))
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .output()
        .expect("cargo runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "scratch crate failed:\n{stderr}");
    assert!(!stderr.contains("warning"), "warnings:\n{stderr}");
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "noact: ok");
}
