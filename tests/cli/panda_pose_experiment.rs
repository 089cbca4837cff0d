//! `flebot simulate --experiment experiments/panda-flex-pose.toml` (issue 26): the pose law in
//! closed loop on the Panda with its forearm flexible (`models/panda_flex.toml`: seven joints
//! for the six task coordinates, the spare joint drawn to the spec's `[controller] posture`),
//! through the binary, with sensor noise at the experiment's levels, against the issue's
//! targets read from `--json`: within 0.5 mm and 1 mrad of the path's end on every axis,
//! within 5 mm and 10 mrad along it after the catch-up, the residual vibration under 0.05 mm;
//! the posture held at the end of the motion; `--sweep` with its payload axis; `eval`'s
//! vibration poles as designed at random configurations of the working region.

use std::process::{Command, Output};

use nalgebra::{SMatrix, SVector};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const EXPERIMENT: &str = "experiments/panda-flex-pose.toml";

type P = flebot_models::panda_flex::Model;

fn flebot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flebot"))
        .args(args)
        .current_dir(ROOT)
        .output()
        .expect("run flebot")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("not an array: {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap_or_else(|| panic!("not a number: {x}")))
        .collect()
}

/// `|(I − J⁺J)(θ_0 − θ)|_∞` at `theta` (unit joint weights, the spec's posture θ_0, e = 0):
/// how far the self-motion is from the point the posture holds.
fn posture_residual(theta: &[f64]) -> f64 {
    let spec = flebot_model_spec::load(
        flebot_models::PANDA_FLEX_PATH,
        flebot_models::PANDA_FLEX_TOML,
    )
    .unwrap();
    let p = spec.controller.posture.expect("the spec's posture");
    let th = SVector::<f64, 7>::from_iterator(theta.iter().copied());
    let (mut j, mut je) = (SMatrix::<f64, 6, 7>::zeros(), SMatrix::<f64, 6, 2>::zeros());
    P::default().pose_jacobians(&th, &SVector::zeros(), &mut j, &mut je);
    let jp = j.transpose() * (j * j.transpose()).try_inverse().expect("J Jᵀ regular");
    let y = SVector::<f64, 7>::from_iterator(p.theta.iter().copied()) - th;
    (y - jp * (j * y)).amax()
}

#[test]
fn panda_flex_tracks_its_6d_path_with_noise_and_a_posture_within_the_targets() {
    let t0 = std::time::Instant::now();
    let o = flebot(&["simulate", "--experiment", EXPERIMENT, "--noise", "--json"]);
    let took = t0.elapsed();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["task"], "pose");
    assert_eq!(v["arm"], "panda_flex");
    let options = v["options"].as_str().unwrap();
    assert!(options.contains("noise on"), "{options}");
    assert!(options.contains("posture k_0 = 5 1/s"), "{options}");
    let trials = v["trials"].as_array().expect("trials");
    assert_eq!(trials.len(), 2);
    for t in trials {
        let name = &t["name"];
        assert_eq!(t["stable"], true, "{name}: {}", t["failure"]);
        let (fp, fo) = (
            numbers(&t["final_error_mm"]),
            numbers(&t["final_error_mrad"]),
        );
        assert!(fp.iter().all(|x| x.abs() < 0.5), "{name}: final {fp:?} mm");
        assert!(
            fo.iter().all(|x| x.abs() < 1.0),
            "{name}: final {fo:?} mrad"
        );
        let (mp, mo) = (
            t["max_error_norm_mm"].as_f64().unwrap(),
            t["max_error_norm_mrad"].as_f64().unwrap(),
        );
        assert!(mp < 5.0, "{name}: {mp} mm after the catch-up");
        assert!(mo < 10.0, "{name}: {mo} mrad after the catch-up");
        let residual = t["residual_vibration_mm"].as_object().expect("measured");
        assert_eq!(residual.len(), 2, "{residual:?}");
        for (d, x) in residual {
            let x = x.as_f64().unwrap();
            assert!(x < 0.05, "{name}: residual vibration of {d} {x} mm");
        }
    }
    // Trial 1 starts where the posture holds the self-motion (the experiment's guess), and
    // trial 2 from where trial 1 ended, 1.5 s after a motion that turned the tip by 31
    // degrees: the spare joint is held there too (without the posture it drifts by 0.3 rad
    // under gravity, tests/control/pose_posture.rs).
    for t in trials {
        let theta = numbers(&t["start"]["theta_rad"]);
        let r = posture_residual(&theta);
        assert!(
            r < 0.01,
            "{}: (I - J+J)(theta_0 - theta) = {r} rad",
            t["name"]
        );
    }
    let r2 = numbers(&trials[1]["start"]["rotation_vector_rad"]);
    let last = [-1.5413, -0.7015, 0.0088];
    assert!(
        r2.iter().zip(last).all(|(a, b)| (a - b).abs() < 2e-3),
        "trial 2 starts at {r2:?}, not at the last keyframe {last:?}"
    );
    eprintln!("panda-flex-pose.toml, both trials with noise: {took:?}");
}

/// `--sweep` on the Panda: its payload axis (the hand's mass, a run-time parameter of the
/// generated module) × stiffness error, every point stable, the controller believing no
/// payload. Up to 1 kg in the hand every point ends within the final targets; the
/// corner of 2 kg on a plant 10 % softer ends within 5 mm (README: the integrator bound).
#[test]
fn the_sweep_runs_on_the_panda_with_a_payload_axis() {
    let o = flebot(&[
        "simulate",
        "--experiment",
        EXPERIMENT,
        "--sweep",
        "--json",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let map = &v["sweep"];
    let payloads = numbers(&map["axes"]["plant_payload_kg"]);
    assert_eq!(payloads.len(), 4);
    assert!(payloads.iter().any(|p| *p > 2.0), "{payloads:?}");
    let points = map["points"].as_array().unwrap();
    assert_eq!(points.len(), 12);
    for p in points {
        assert_eq!(p["stable"], true, "{p}");
        assert_eq!(p["law"], "full");
        let (fp, fo) = (
            numbers(&p["final_error_mm"]),
            numbers(&p["final_error_mrad"]),
        );
        assert_eq!((fp.len(), fo.len()), (3, 3));
        let (mm, mrad) = (
            p["final_error_max_mm"].as_f64().unwrap(),
            p["final_error_max_mrad"].as_f64().unwrap(),
        );
        if p["plant_payload_kg"].as_f64().unwrap() < 2.0 {
            assert!(mm < 0.5 && mrad < 1.0, "{p}");
        } else {
            assert!(mm < 5.0 && mrad < 10.0, "{p}");
        }
    }
    let finals: Vec<f64> = points
        .iter()
        .map(|p| p["final_error_max_mm"].as_f64().unwrap())
        .collect();
    assert!(finals.windows(2).any(|w| w[0] != w[1]), "{finals:?}");
    assert_eq!(map["summary"][0]["stable"], 12);
}

/// `flebot eval --random` on the Panda: the full law's vibration poles achieved equal the
/// designed `ρ² e^{±jω_i Ts}` at random configurations of the experiment's working region.
#[test]
fn eval_reports_the_pandas_vibration_poles_as_designed() {
    let o = flebot(&[
        "eval",
        "--spec",
        "models/panda_flex.toml",
        "--random",
        "16",
        "--seed",
        "26",
        "--experiment",
        EXPERIMENT,
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["configurations"], 16);
    assert_eq!(v["failed"], 0);
    let worst = v["worst_poles_error_full"].as_f64().unwrap();
    assert!(worst < 1e-9, "{worst:e}");
    let o = flebot(&["check", "models/panda_flex.toml"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("task pose, m = 6"), "{out}");
    assert!(out.contains("0 warnings"), "{out}");
}
