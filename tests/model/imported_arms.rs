//! The arms shipped from URDFs (that they are the importer's output: urdf/tests/urdf/shipped_specs.rs):
//! the 3-joint arm with its flexible link goes through derive, codegen, the controller and the
//! plant in closed loop (`experiments/arm3-flex-trials.toml`), both laws, with sensor noise.

use std::process::Command;

use serde_json::Value;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn flebot(args: &[&str]) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_flebot"))
        .args(args)
        .current_dir(ROOT)
        .output()
        .expect("run flebot");
    assert!(
        o.status.success(),
        "flebot {args:?} failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn imported_flexible_arm_in_closed_loop() {
    let out = flebot(&[
        "simulate",
        "--experiment",
        "experiments/arm3-flex-trials.toml",
        "--noise",
        "--json",
    ]);
    let v: Value = serde_json::from_str(&out).unwrap();
    for law in ["paper", "full"] {
        let trials = v["laws"][law]["trials"].as_array().expect("trials");
        assert_eq!(trials.len(), 2, "{law}: both trials");
        for t in trials {
            let name = format!("{law} law, {}", t["name"]);
            assert_eq!(t["stable"], Value::Bool(true), "{name}: {t}");
            let fe: Vec<f64> = t["final_error_mm"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect();
            // Targets for this arm: within 1 mm at the end of the motion on every axis, within
            // 5 mm along the whole path after the first second, and the link quiet after it.
            assert!(
                fe.iter().all(|x| x.abs() < 1.0),
                "{name}: final error {fe:?} mm"
            );
            let max = t["max_error_mm"].as_f64().unwrap();
            assert!(max < 5.0, "{name}: max error {max} mm over [1 s, T]");
            for r in t["residual_vibration_mm"].as_array().unwrap() {
                let r = r.as_f64().unwrap();
                assert!(r < 0.05, "{name}: residual vibration {r} mm");
            }
        }
    }
}
