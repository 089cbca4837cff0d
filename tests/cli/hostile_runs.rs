//! Hostile input, second round (issue 30), through the binary: runs whose work multiplies
//! past a budget (class 4), writers pointed at what is not a regular file or at a full disk
//! (class 5), output that would be silently wrong (class 8: a hold too short for the
//! residual window, a one-trial sweep, a path non-finite between the loader's checks, the
//! paper's deflections), flags that lie (class 9), and the derivation's budget flags
//! (class 1). Each case failed on the main before this file (c412558): replaced a link, left a
//! temporary file, printed 0 for an unmeasured window, exited 0, or named no flag.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const BIN: &str = env!("CARGO_BIN_EXE_flebot");

fn flebot(args: &[&str]) -> (Output, Duration) {
    let t0 = Instant::now();
    let o = Command::new(BIN)
        .args(args)
        .current_dir(ROOT)
        .output()
        .expect("run flebot");
    (o, t0.elapsed())
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `flebot args` fails with `code` within `secs` s, and its standard error has every needle.
fn fails(args: &[&str], code: i32, secs: u64, needles: &[&str]) -> String {
    let (o, t) = flebot(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
    assert!(t < Duration::from_secs(secs), "{args:?}: took {t:?}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: `{n}` not in\n{err}");
    }
    err
}

/// A fresh scratch directory of this test.
fn scratch(name: &str) -> PathBuf {
    let d = PathBuf::from(ROOT)
        .join("target/scratch/hostile_runs")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn temporary_files(d: &Path) -> Vec<String> {
    std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp") || n.starts_with(".flebot"))
        .collect()
}

/// The embedded FLEBOT II trials with each `(from, to)` replaced once.
fn trials_with(edits: &[(&str, &str)]) -> String {
    let mut t = flebot::simulate::FLEBOT2_TRIALS_TOML.to_string();
    for (from, to) in edits {
        assert_eq!(t.matches(from).count(), 1, "`{from}` once in the trials");
        t = t.replacen(from, to, 1);
    }
    t
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

// Class 4: the work of a run.

#[test]
fn jobs_have_an_upper_bound() {
    for n in ["257", "100000", "18446744073709551615"] {
        fails(
            &["simulate", "--sweep", "--jobs", n, "--quiet"],
            2,
            10,
            &[&format!("--jobs {n}"), "256"],
        );
    }
}

#[test]
fn a_run_whose_limits_multiply_is_refused_before_it_starts() {
    let d = scratch("work");
    // Every limit at its documented maximum alone would be accepted: 16 trials, T and hold
    // of 300 s, a sweep of 64 x 64 x 2 x 1 points.
    let axis: Vec<String> = (0..64)
        .map(|k| format!("{}", 0.1 + 0.01 * k as f64))
        .collect();
    let stiff: Vec<String> = (0..64)
        .map(|k| format!("{}", -0.3 + 0.01 * k as f64))
        .collect();
    let exp = trials_with(&[
        ("trials = 2", "trials = 16"),
        ("T = 4.0", "T = 300.0"),
        ("hold = 1.5", "hold = 300.0"),
        (
            "payload = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8]",
            &format!("payload = [{}]", axis.join(", ")),
        ),
        (
            "stiffness_error = [-0.2, -0.1, 0.0, 0.1, 0.2]",
            &format!("stiffness_error = [{}]", stiff.join(", ")),
        ),
    ]);
    let f = write(&d, "huge.toml", &exp);
    fails(
        &["simulate", "--experiment", &f, "--sweep", "--quiet"],
        2,
        20,
        &[
            "--max-work",
            "plant model evaluations",
            "CPU-hours at FLEBOT II's 0.8 µs",
        ],
    );
    // The suite of the embedded trials at the longest T and hold and the finest RK4 step.
    fails(
        &[
            "simulate",
            "--suite",
            "--T",
            "300",
            "--hold",
            "300",
            "--substeps",
            "1024",
        ],
        2,
        10,
        &["--max-work"],
    );
    // The limit is the flag's: a small run is refused below its estimate (and runs above it,
    // as every other test of `simulate` does under the default).
    fails(
        &[
            "simulate",
            "--law",
            "paper",
            "--T",
            "1",
            "--max-work",
            "1000",
        ],
        2,
        10,
        &["--max-work 1000", "runs of the experiment's trials"],
    );
}

// Class 5: writers.

/// The spec of a chain for export, and a URDF for import.
const CHAIN_SPEC: &str = "models/ur5.toml";
const URDF: &str = "benches/peer/urdf/arm3.urdf";

#[cfg(unix)]
#[test]
fn writers_refuse_links_and_special_files_and_leave_them_as_they_were() {
    use std::os::unix::fs::{symlink, FileTypeExt};
    let d = scratch("links");
    let victim = d.join("victim.txt");
    std::fs::write(&victim, "keep me").unwrap();
    let link = d.join("link.out");
    symlink(&victim, &link).unwrap();
    let dangling = d.join("dangling.out");
    symlink(d.join("created-through-a-link"), &dangling).unwrap();
    let fifo = d.join("fifo.out");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    // A character device of our own (/dev/null's numbers) where the system allows it (root).
    let device = d.join("null.out");
    let have_device = Command::new("mknod")
        .args([device.to_str().unwrap(), "c", "1", "3"])
        .status()
        .is_ok_and(|s| s.success());
    let mut targets = vec![
        (link.clone(), "symbolic link"),
        (dangling.clone(), "symbolic link"),
        (fifo.clone(), "a FIFO"),
        (d.join("a-directory"), "a directory"),
    ];
    std::fs::create_dir(d.join("a-directory")).unwrap();
    if have_device {
        targets.push((device.clone(), "a character device"));
    }
    for (t, what) in &targets {
        let t = t.to_str().unwrap();
        // Status 2: the value of -o (as every write error of the URDF commands).
        fails(&["export-urdf", CHAIN_SPEC, "-o", t], 2, 10, &[t, what]);
        fails(&["import-urdf", URDF, "-o", t], 2, 10, &[t, what]);
    }
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep me");
    let kind = |p: &Path| std::fs::symlink_metadata(p).unwrap().file_type();
    assert!(kind(&link).is_symlink() && kind(&dangling).is_symlink());
    assert!(kind(&fifo).is_fifo());
    if have_device {
        assert!(kind(&device).is_char_device());
    }
    assert!(!d.join("created-through-a-link").exists());
    assert!(temporary_files(&d).is_empty(), "{:?}", temporary_files(&d));

    // simulate --out: a file it writes is a link to the victim.
    let out = d.join("out");
    std::fs::create_dir(&out).unwrap();
    symlink(&victim, out.join("index.html")).unwrap();
    fails(
        &[
            "simulate",
            "--law",
            "paper",
            "--T",
            "1",
            "--hold",
            "0.5",
            "--out",
            out.to_str().unwrap(),
        ],
        1,
        120,
        &["index.html", "symbolic link"],
    );
    assert_eq!(std::fs::read_to_string(&victim).unwrap(), "keep me");
    assert!(kind(&out.join("index.html")).is_symlink());
    assert!(
        temporary_files(&out).is_empty(),
        "{:?}",
        temporary_files(&out)
    );
}

/// `flebot args` under a file-size limit of `kib` KiB (a disk that fills: every write past it
/// fails with EFBIG; SIGXFSZ ignored, as a full disk sends none).
fn with_file_limit(kib: u32, args: &[&str]) -> Output {
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    Command::new("bash")
        .arg("-c")
        .arg(format!(
            "ulimit -f {kib} && trap '' XFSZ && exec '{BIN}' {}",
            quoted.join(" ")
        ))
        .current_dir(ROOT)
        .output()
        .expect("run bash")
}

#[cfg(unix)]
#[test]
fn a_full_disk_leaves_no_temporary_file_and_the_old_output_intact() {
    let d = scratch("full");
    let urdf = d.join("ur5.urdf");
    std::fs::write(&urdf, "the previous export").unwrap();
    let toml = d.join("arm3.toml");
    std::fs::write(&toml, "the previous import").unwrap();
    for (args, target) in [
        (
            vec!["export-urdf", CHAIN_SPEC, "-o", urdf.to_str().unwrap()],
            &urdf,
        ),
        (
            vec!["import-urdf", URDF, "-o", toml.to_str().unwrap()],
            &toml,
        ),
    ] {
        let o = with_file_limit(1, &args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("cannot write"), "{}", stderr(&o));
        assert!(std::fs::read_to_string(target)
            .unwrap()
            .starts_with("the previous"));
    }
    assert!(temporary_files(&d).is_empty(), "{:?}", temporary_files(&d));
    // simulate --out: its CSV files are far over 16 KiB.
    let out = d.join("out");
    let o = with_file_limit(
        16,
        &[
            "simulate",
            "--law",
            "paper",
            "--T",
            "1",
            "--hold",
            "0.5",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        temporary_files(&out).is_empty(),
        "{:?}",
        temporary_files(&out)
    );
}

#[test]
fn help_and_version_into_a_full_device_fail() {
    for args in [
        &["--help"][..],
        &["--version"],
        &["simulate", "--help"],
        &["help", "check"],
    ] {
        let o = Command::new(BIN)
            .args(args)
            .stdout(
                std::fs::OpenOptions::new()
                    .write(true)
                    .open("/dev/full")
                    .unwrap(),
            )
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("cannot write to standard output"));
    }
    // And they still succeed where they can write; a bad flag is still status 2.
    let (o, _) = flebot(&["--version"]);
    assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).starts_with("flebot "));
    fails(&["--no-such-flag"], 2, 5, &["--no-such-flag"]);
}

// Class 8: output that would be silently wrong.

#[test]
fn a_hold_under_the_residual_window_reports_no_residual() {
    for hold in ["0", "1.4"] {
        let (o, _) = flebot(&[
            "simulate", "--law", "paper", "--T", "1", "--hold", hold, "--json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        for t in v["trials"].as_array().unwrap() {
            assert!(t["residual_vibration_mm"].is_null(), "--hold {hold}: {t}");
        }
        let (o, _) = flebot(&["simulate", "--law", "paper", "--T", "1", "--hold", hold]);
        let text = String::from_utf8_lossy(&o.stdout);
        assert!(
            text.contains("not measured: the hold is under 1.5 s"),
            "{text}"
        );
    }
    // A hold that covers the window measures it.
    let (o, _) = flebot(&[
        "simulate", "--law", "paper", "--T", "1", "--hold", "1.5", "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(v["trials"][0]["residual_vibration_mm"].is_array());
}

#[test]
fn a_one_trial_sweep_says_one_trial() {
    let d = scratch("one_trial");
    let mut exp = trials_with(&[
        ("trials = 2", "trials = 1"),
        ("T = 4.0", "T = 1.0"),
        ("hold = 1.5", "hold = 0.5"),
    ]);
    // The paper's second trial goes with the second trial.
    let cut = exp.find("\n[sweep]").unwrap();
    exp.truncate(cut);
    let second = exp.rfind("[[paper.trials]]").unwrap();
    exp.truncate(second);
    exp.push_str(
        "[sweep]\npayload = [0.3]\nstiffness_error = [0.0]\nnoise = [0.0]\nts_factor = [1.0]\n",
    );
    let f = write(&d, "one.toml", &exp);
    let (o, _) = flebot(&[
        "simulate",
        "--experiment",
        &f,
        "--sweep",
        "--law",
        "paper",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("each trial 1 alone"), "{text}");
    assert!(!text.contains("trial 2"), "{text}");
}

#[test]
fn a_path_not_finite_between_the_loaders_checks_is_an_error() {
    let d = scratch("path");
    // s(t) is infinite at t = 2.0078125 s, tick 257 of Ts = 7.8125 ms, and finite (within
    // 1e-8 of the quintic) at every instant the loader checks (t = k * 4 ms).
    let exp = trials_with(&[(
        "s = '10 * pow(u, 3) - 15 * pow(u, 4) + 6 * pow(u, 5)'",
        "s = '10 * pow(u, 3) - 15 * pow(u, 4) + 6 * pow(u, 5) + 1e-12 / (t - 2.0078125)'",
    )]);
    let f = write(&d, "nan.toml", &exp);
    fails(
        &["simulate", "--experiment", &f, "--law", "paper"],
        1,
        60,
        &[
            "nan.toml",
            "[path]",
            "t = 2.0078125 s",
            "between the instants the loader checks",
        ],
    );
}

#[test]
fn the_papers_deflections_name_each_deflection_of_the_arm_once() {
    let d = scratch("deflections");
    let twice = trials_with(&[(
        "['ez3', 'link 3 horizontal']",
        "['ey2', 'link 3 horizontal']",
    )]);
    let f = write(&d, "twice.toml", &twice);
    fails(
        &["simulate", "--experiment", &f, "--law", "paper"],
        1,
        10,
        &["twice.toml:", "`ey2` is named twice"],
    );
    let missing = trials_with(&[(
        "['ez3', 'link 3 horizontal']",
        "['ez9', 'link 3 horizontal']",
    )]);
    let f = write(&d, "missing.toml", &missing);
    fails(
        &["simulate", "--experiment", &f, "--law", "paper"],
        1,
        10,
        &[
            "missing.toml",
            "`ez9` is not a deflection",
            "ey2, ey3, ez2, ez3",
        ],
    );
}

// Class 9: flags that lie.

#[test]
fn payload_flags_out_of_range_name_the_flag() {
    for v in ["1e-9", "1e6", "100"] {
        fails(
            &["simulate", "--controller-payload", v],
            2,
            10,
            &["--controller-payload", "[0.01, 5]"],
        );
    }
    // Without a law that learns it, a belief is any positive value; a plant the arm cannot
    // hold names its flag.
    fails(
        &["simulate", "--law", "paper", "--plant-payload", "1e6"],
        1,
        30,
        &["--plant-payload", "trial 1 start"],
    );
}

// Class 1: the derivation's budget, through the command.

#[test]
fn budget_flags_lower_and_name_the_limits() {
    let spec = "models/flebot2.toml";
    fails(
        &["check", spec, "--budget-work", "1000"],
        1,
        30,
        &["budget exhausted", "--budget-work N"],
    );
    fails(
        &["check", spec, "--budget-nodes", "100"],
        1,
        30,
        &["budget exhausted", "--budget-nodes N"],
    );
    fails(
        &["codegen", "--spec", spec, "--budget-ops", "10"],
        1,
        60,
        &["budget exhausted", "--budget-ops N", "it would have"],
    );
    fails(
        &["check", spec, "--budget-work", "0"],
        2,
        10,
        &["at least 1"],
    );
    // Within the defaults, and with a raised one, the spec checks.
    for extra in [&[][..], &["--budget-work", "1000000000"]] {
        let mut args = vec!["check", spec];
        args.extend_from_slice(extra);
        let (o, _) = flebot(&args);
        assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    }
}
