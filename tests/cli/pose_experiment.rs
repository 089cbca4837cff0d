//! `flebot simulate --experiment experiments/ur5-flex-pose.toml` (issue 26): the pose law in
//! closed loop on the UR5 with its forearm flexible (`models/ur5_flex.toml`), through the
//! binary, with sensor noise at the experiment's levels, against the targets read from
//! `--json`: within 0.5 mm and 1 mrad of the path's end on every axis, within 5 mm and 10 mrad
//! along it after the catch-up, the residual vibration under 0.05 mm; and the orientation
//! path's bad input as typed errors naming the file and the key; `--out`'s CSV and figures
//! against the same run's report.

use std::path::PathBuf;
use std::process::{Command, Output};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const EXPERIMENT: &str = "experiments/ur5-flex-pose.toml";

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

#[test]
fn ur5_flex_tracks_its_6d_path_with_noise_within_the_targets() {
    let t0 = std::time::Instant::now();
    // With --out: the same run's CSV and figures, checked against its JSON below.
    let dir = std::env::temp_dir().join(format!("flebot-pose-out-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let o = flebot(&[
        "simulate",
        "--experiment",
        EXPERIMENT,
        "--noise",
        "--json",
        "--out",
        dir.to_str().expect("a UTF-8 temporary directory"),
    ]);
    let took = t0.elapsed();
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    outputs_agree_with_the_report(&dir, &v);
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(v["task"], "pose");
    assert_eq!(v["arm"], "ur5_flex");
    assert!(
        v["options"].as_str().unwrap().contains("noise on"),
        "{}",
        v["options"]
    );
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
    // The orientation path was followed: trial 2 starts where trial 1 ended, at the last
    // keyframe (31 degrees from the first), and catches up with the path's start.
    let r2 = numbers(&trials[1]["start"]["rotation_vector_rad"]);
    let last = [0.1035, 1.6141, 0.4657];
    assert!(
        r2.iter().zip(last).all(|(a, b)| (a - b).abs() < 2e-3),
        "trial 2 starts at {r2:?}, not at the last keyframe {last:?}"
    );
    eprintln!("ur5-flex-pose.toml, both trials with noise: {took:?}");
}

/// `--out`'s files against the run's `--json`: per trial a CSV (t, p, p_d, φ, the deflections
/// and ē, the joints, the commands) whose row at T gives the final errors the report prints and
/// whose first row is the start, its figures, and `index.html` naming every figure.
fn outputs_agree_with_the_report(dir: &std::path::Path, v: &serde_json::Value) {
    let (nr, nf) = (6, 2);
    let index = std::fs::read_to_string(dir.join("index.html")).expect("index.html");
    for (i, t) in v["trials"].as_array().expect("trials").iter().enumerate() {
        let csv = std::fs::read_to_string(dir.join(format!("trial{}.csv", i + 1))).expect("csv");
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
        assert_eq!(header.len(), 1 + 9 + 2 * nf + 2 * nr, "{header:?}");
        assert_eq!(&header[..4], ["t", "p_x", "p_y", "p_z"]);
        assert_eq!(header[7], "phi_x");
        let rows: Vec<Vec<f64>> = lines
            .map(|l| l.split(',').map(|x| x.parse().expect("a number")).collect())
            .collect();
        assert!(rows
            .iter()
            .all(|r| r.len() == header.len() && r.iter().all(|x| x.is_finite())));
        let start = numbers(&t["start"]["p_m"]);
        assert!(
            (0..3).all(|k| (rows[0][1 + k] - start[k]).abs() < 1e-6),
            "{start:?}"
        );
        let t_end = numbers(&t["window_s"])[1];
        let end = rows
            .iter()
            .find(|r| r[0] >= t_end - 1e-9)
            .expect("a row at T");
        let (fp, fo) = (
            numbers(&t["final_error_mm"]),
            numbers(&t["final_error_mrad"]),
        );
        for k in 0..3 {
            let (ep, eo) = ((end[4 + k] - end[1 + k]) * 1e3, end[7 + k] * 1e3);
            assert!(
                (ep - fp[k]).abs() < 1e-4,
                "axis {k}: CSV {ep} mm, report {}",
                fp[k]
            );
            assert!(
                (eo - fo[k]).abs() < 1e-4,
                "axis {k}: CSV {eo} mrad, report {}",
                fo[k]
            );
        }
        for stem in ["tracking_x", "error_z", "orientation_error", "voltages"] {
            let file = format!("trial{}_{stem}.svg", i + 1);
            let svg = std::fs::read_to_string(dir.join(&file)).expect("a figure");
            assert!(
                svg.starts_with("<svg") && svg.contains("<polyline"),
                "{file}"
            );
            assert!(index.contains(&file), "index.html does not show {file}");
        }
    }
}

/// The experiment file with `from` replaced by `to`, written to a scratch file.
fn variant(name: &str, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(PathBuf::from(ROOT).join(EXPERIMENT)).unwrap();
    assert!(text.contains(from), "`{from}` not in the experiment");
    let dir = PathBuf::from(ROOT).join("target/scratch/pose_experiment");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text.replacen(from, to, 1)).unwrap();
    path
}

/// `simulate --experiment` of the variant fails with `code`, naming the file and each needle.
fn refused(name: &str, from: &str, to: &str, code: i32, needles: &[&str]) {
    let path = variant(name, from, to);
    let p = path.to_str().unwrap();
    let o = flebot(&["simulate", "--experiment", p, "--json"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(code), "{name}: {err}");
    assert!(!err.contains("panicked"), "{name}: {err}");
    assert!(o.stdout.is_empty(), "{name}: printed {:?}", o.stdout);
    assert!(
        err.contains(&format!("{name}.toml")),
        "{name}: no file in {err}"
    );
    for n in needles {
        assert!(err.contains(n), "{name}: `{n}` not in\n{err}");
    }
}

#[test]
fn bad_orientation_input_is_a_typed_error_naming_the_key_and_the_file() {
    const KEYS: &str = "rotation_vectors = [";
    // A quaternion that is not a unit one is not a rotation.
    refused(
        "not_a_rotation",
        KEYS,
        "quaternions = [[1.0, 0.2, 0.0, 0.0], ",
        1,
        &["quaternions[0] is not a rotation", "norm"],
    );
    // A quaternion of three entries.
    refused(
        "short_quaternion",
        KEYS,
        "quaternions = [[1.0, 0.0, 0.0], ",
        1,
        &["quaternions[0] has 3 entries, expected 4"],
    );
    // NaN in a rotation vector.
    refused(
        "nan_keyframe",
        KEYS,
        "rotation_vectors = [[nan, 0.0, 0.0], ",
        1,
        &["rotation_vectors[0] entry 0 is not a finite number"],
    );
    // An unknown key of [path.orientation].
    refused(
        "unknown_key",
        KEYS,
        "slerp = true\nrotation_vectors = [",
        1,
        &["slerp", "[path.orientation]"],
    );
    // Knots that do not increase.
    refused(
        "knots",
        KEYS,
        "at = [0.5, 0.5]\nrotation_vectors = [",
        1,
        &["[path.orientation] at", "increase strictly"],
    );
    // No orientation path for a pose arm.
    refused(
        "no_orientation",
        "[path.orientation]",
        "[path.no_orientation]",
        1,
        &["no_orientation"],
    );
    // An orientation path on a point-task arm.
    refused(
        "point_arm",
        "arm = \"ur5_flex\"",
        "arm = \"arm3_flex\"",
        1,
        &["[path.orientation]", "point task"],
    );
    // The paper's law on a pose arm is a usage error naming the flag.
    let o = flebot(&["simulate", "--experiment", EXPERIMENT, "--law", "paper"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--law"), "{}", stderr(&o));
}

/// `--sweep` on the pose demonstration: its payload axis (the last link's mass, a run-time
/// parameter of the generated module) × stiffness error, every point stable, the controller
/// believing no payload; the orientation's final errors beside the position's.
#[test]
fn the_sweep_runs_on_the_pose_demo_with_a_payload_axis() {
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
    let mut seen = Vec::new();
    for p in points {
        assert_eq!(p["stable"], true, "{p}");
        assert_eq!(p["law"], "full");
        let (fp, fo) = (
            numbers(&p["final_error_mm"]),
            numbers(&p["final_error_mrad"]),
        );
        assert_eq!((fp.len(), fo.len()), (3, 3));
        assert!(
            fp.iter().all(|x| *x < 1.0) && fo.iter().all(|x| *x < 2.0),
            "{p}"
        );
        seen.push(p["plant_payload_kg"].as_f64().unwrap());
    }
    // The plant's payload changes the run (not only its label).
    let finals: Vec<f64> = points
        .iter()
        .map(|p| p["final_error_max_mm"].as_f64().unwrap())
        .collect();
    assert!(finals.windows(2).any(|w| w[0] != w[1]), "{finals:?}");
    assert_eq!(map["summary"][0]["stable"], 12);
}

/// `flebot eval --random` on the pose arm: the full law's vibration poles achieved (the
/// oracle's gain on its exact ZOH model) equal the designed `ρ² e^{±jω_i Ts}` at random
/// configurations of the experiment's working region; and `eval` at one configuration reports
/// both lists.
#[test]
fn eval_reports_the_pose_arms_vibration_poles_as_designed() {
    let o = flebot(&[
        "eval",
        "--spec",
        "models/ur5_flex.toml",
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
    let o = flebot(&[
        "eval",
        "--spec",
        "models/ur5_flex.toml",
        "--theta",
        "0.3,-1.1,1.5,-1.8,-1.4,0.5",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let d = v["poles_designed_full"].as_array().unwrap();
    let a = v["poles_achieved_full"].as_array().unwrap();
    assert_eq!((d.len(), a.len()), (4, 4));
    for p in d {
        let (re, im) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
        assert!((re.hypot(im) - 0.9).abs() < 1e-12, "{p}");
    }
    assert!(v["poles_error_full"].as_f64().unwrap() < 1e-9);
    assert_eq!(numbers(&v["J_theta"][0]).len(), 6);
    assert_eq!(v["J_theta"].as_array().unwrap().len(), 6);
    // --random is for a pose task.
    let o = flebot(&[
        "eval",
        "--spec",
        "models/arm3_flex.toml",
        "--random",
        "4",
        "--experiment",
        "experiments/arm3-flex-trials.toml",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("not a pose task"), "{}", stderr(&o));
}

/// `flebot check` says the task: a pose (m = 6) or a position.
#[test]
fn check_prints_the_task() {
    let o = flebot(&["check", "models/ur5_flex.toml"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("task pose, m = 6"), "{out}");
    let o = flebot(&["check", "models/arm3_flex.toml"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("task position, m = 3"), "{out}");
}

/// The orientation path's ω and α are the derivatives of its rotation (central differences
/// of `R_d(t)` on SO(3)), through three keyframes at uneven knots, quaternions and rotation
/// vectors alike; it holds before the first knot and after the last, and meets each keyframe
/// at its knot.
#[test]
fn the_orientation_path_is_slerp_with_its_exact_derivatives() {
    use flebot::simulate as sim;
    use flebot_runtime::so3;
    let text = std::fs::read_to_string(PathBuf::from(ROOT).join(EXPERIMENT)).unwrap();
    let keys = "rotation_vectors = [[0.2465, 1.7865, -0.0995], [0.1035, 1.6141, 0.4657]]";
    assert!(text.contains(keys));
    // The middle keyframe as a quaternion, [w, x, y, z] of exp([0.3, -0.2, 0.4]) (0.5385 rad).
    let q = {
        let v = nalgebra::Vector3::<f64>::new(0.3, -0.2, 0.4);
        let (a, u) = (v.norm(), v.normalize());
        [
            (a / 2.0).cos(),
            (a / 2.0).sin() * u[0],
            (a / 2.0).sin() * u[1],
            (a / 2.0).sin() * u[2],
        ]
    };
    let qs = format!(
        "quaternions = [[0.9, 0.1, 0.3, 0.2], [{}, {}, {}, {}], [0.5, -0.5, 0.5, 0.5]]\nat = [0.1, 0.35, 0.9]",
        q[0], q[1], q[2], q[3]
    );
    // Normalised by the loader within 1e-6 only: write the first as a unit one.
    let n = (0.81f64 + 0.01 + 0.09 + 0.04).sqrt();
    let qs = qs.replace(
        "[0.9, 0.1, 0.3, 0.2]",
        &format!("[{}, {}, {}, {}]", 0.9 / n, 0.1 / n, 0.3 / n, 0.2 / n),
    );
    let exp = flebot_model_spec::experiment::load("slerp.toml", &text.replace(keys, &qs))
        .unwrap_or_else(|e| panic!("{e}"));
    let names = vec!["forearm_link_y".into(), "forearm_link_z".into()];
    let setup = sim::Setup::new_pose::<flebot_models::ur5_flex::Model, 6, 2>(exp, names).unwrap();
    let t_motion = setup.experiment.t_motion;
    let at = |t: f64| sim::pose::pose_reference(&setup, t, t_motion);
    let h = 1e-5;
    let mut worst = (0.0f64, 0.0f64);
    for k in 1..80 {
        let t = t_motion * k as f64 / 80.0;
        let (m, c, p) = (at(t - h), at(t), at(t + h));
        let w = so3::log(&(p.r * m.r.transpose())) / (2.0 * h);
        let a = (p.omega - m.omega) / (2.0 * h);
        let scale = 1.0 + c.omega.norm();
        worst.0 = worst.0.max((w - c.omega).norm() / scale);
        worst.1 = worst.1.max((a - c.alpha).norm() / (1.0 + c.alpha.norm()));
    }
    assert!(worst.0 < 1e-7 && worst.1 < 1e-4, "{worst:?}");
    // At each knot its keyframe; s(t) of the quintic: find the instants by bisection.
    let s_of = |t: f64| setup.path.time_law(t, t_motion)[0];
    for (knot, key) in [(0.35, q)] {
        let (mut lo, mut hi) = (0.0, t_motion);
        for _ in 0..80 {
            let mid = 0.5 * (lo + hi);
            if s_of(mid) < knot {
                lo = mid
            } else {
                hi = mid
            }
        }
        let r = at(0.5 * (lo + hi)).r;
        let want = sim::pose::rotation_of_quaternion(key);
        assert!((r - want).amax() < 1e-9, "{r} {want}");
    }
    // Before the first knot (s < 0.1) and after the last (s > 0.9) it holds, at rest.
    let (early, late) = (at(0.05 * t_motion), at(0.99 * t_motion));
    assert_eq!((early.omega.norm(), late.omega.norm()), (0.0, 0.0));
    assert!((late.r - sim::pose::rotation_of_quaternion([0.5, -0.5, 0.5, 0.5])).amax() < 1e-12);
}

/// The pose law learns the payload (its `[payload]` parameter, the last link's mass) as the
/// point law does: the UR5 carrying 2 kg more than its controller believes, with noise. The
/// estimate ends within 1 % of the plant's at the end of each trial, and the targets
/// hold.
#[test]
fn the_pose_law_learns_a_payload_it_was_not_told() {
    let o = flebot(&[
        "simulate",
        "--experiment",
        EXPERIMENT,
        "--noise",
        "--plant-payload",
        "2.1879",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    for t in v["trials"].as_array().expect("trials") {
        let name = &t["name"];
        assert_eq!(t["stable"], true, "{name}: {}", t["failure"]);
        let est = t["payload_estimate_kg"].as_f64().expect("an estimate");
        assert!((est - 2.1879).abs() < 0.01 * 2.1879, "{name}: {est} kg");
        let fp = numbers(&t["final_error_mm"]);
        let fo = numbers(&t["final_error_mrad"]);
        assert!(fp.iter().all(|x| x.abs() < 0.5), "{name}: final {fp:?} mm");
        assert!(
            fo.iter().all(|x| x.abs() < 1.0),
            "{name}: final {fo:?} mrad"
        );
        for (d, x) in t["residual_vibration_mm"].as_object().expect("measured") {
            let x = x.as_f64().unwrap();
            assert!(x < 0.05, "{name}: residual vibration of {d} {x} mm");
        }
    }
}

/// `eval --random --experiment` on another arm's experiment is refused, naming both arms (its
/// region is the other arm's joints).
#[test]
fn eval_refuses_another_arms_experiment() {
    let o = flebot(&[
        "eval",
        "--spec",
        "models/ur5_flex.toml",
        "--random",
        "2",
        "--experiment",
        "experiments/panda-flex-pose.toml",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("panda_flex") && e.contains("ur5_flex"), "{e}");
    assert!(e.contains("experiments/panda-flex-pose.toml:"), "{e}");
}

/// `check` warns when a redundant pose task's posture is a singular configuration: the iiwa
/// imported as a pose task gets the middle of its joint limits, all zeros, straight up (the
/// pose Jacobian of rank 3 there); the Panda's shipped posture is regular. And when a mode is
/// above the Nyquist frequency of the spec's Ts.
#[test]
fn check_warns_of_a_singular_posture() {
    let dir = std::env::temp_dir().join(format!("flebot-posture-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("iiwa_flex.toml");
    let o = flebot(&[
        "import-urdf",
        "benches/peer/urdf/iiwa.urdf",
        "--flexible",
        "lbr_iiwa_link_4=60",
        "--beam-rotation",
        "cayley",
        "--task",
        "pose",
        "--name",
        "iiwa_flex",
        "-o",
        spec.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = flebot(&["check", spec.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (out, err) = (String::from_utf8_lossy(&o.stdout), stderr(&o));
    assert!(err.contains("posture is a singular configuration"), "{err}");
    assert!(err.contains("3 of 6 singular values"), "{err}");
    assert!(out.contains("1 warning)"), "{out}");
    let o = flebot(&["check", "models/panda_flex.toml"]);
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    // A Ts whose Nyquist frequency is below the modes (the UR5's 5.5 Hz at Ts = 0.2 s).
    let text = std::fs::read_to_string(format!("{ROOT}/models/ur5_flex.toml")).unwrap();
    let slow = dir.join("ur5_slow.toml");
    let from = "Ts = { value = 0.0078125";
    assert!(text.contains(from));
    std::fs::write(&slow, text.replacen(from, "Ts = { value = 0.2", 1)).unwrap();
    let o = flebot(&["check", slow.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("above the Nyquist frequency"),
        "{}",
        stderr(&o)
    );
    let o = flebot(&["check", "models/ur5_flex.toml"]);
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}
