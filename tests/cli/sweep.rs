//! `flebot simulate --sweep`, the robustness map, on a reduced grid (the embedded FLEBOT II
//! trials with T = 1 s, a 0.5 s hold and a small `[sweep]`, written into a temporary
//! experiment file): the grid and its order, a point equal to the same run through `run_arm`
//! alone, identical maps on 1 and 2 threads, the errors, the CLI flags and the files written.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

use flebot::simulate::{self as sim, Law, Options, Setup};
use flebot_models::flebot2;
use flebot_runtime::plant::Noise;

/// The embedded trials, shortened, with `sweep` as their `[sweep]` section (none: `""`).
fn experiment_text(sweep: &str) -> String {
    let text = sim::FLEBOT2_TRIALS_TOML;
    let cut = text
        .find("\n[sweep]")
        .expect("the embedded trials have a [sweep]");
    let head =
        text[..cut]
            .replacen("T = 4.0", "T = 1.0", 1)
            .replacen("hold = 1.5", "hold = 0.5", 1);
    assert_ne!(head, text[..cut], "the timing was shortened");
    format!("{head}\n{sweep}")
}

const SMALL: &str = "[sweep]\npayload = [0.3, 0.5]\nstiffness_error = [0.0, 0.1]\n\
                     noise = [0.0, 1.0]\nts_factor = [1.0, 2.0]\n";
const TINY: &str = "[sweep]\npayload = [0.3]\nstiffness_error = [0.0, 0.1]\n\
                    noise = [0.0]\nts_factor = [1.0]\n";

fn setup(sweep: &str) -> Setup {
    let exp = flebot_model_spec::experiment::load("small.toml", &experiment_text(sweep))
        .unwrap_or_else(|e| panic!("{e}"));
    Setup::new::<flebot2::Model, 3, 4>(exp, sim::flebot2_deflections()).unwrap()
}

fn sweep(setup: &Setup, jobs: Option<usize>) -> sim::RobustnessMap {
    let base = Options::for_setup(setup);
    sim::sweep_arm::<flebot2::Model, 3, 4>(setup, &base, &Law::ALL, jobs, &|| {}).unwrap()
}

#[test]
fn the_grid_runs_in_order_and_a_point_is_its_run_alone() {
    let s = setup(SMALL);
    let map = sweep(&s, Some(2));
    let a = &map.axes;
    assert_eq!(a.points(), 16);
    assert_eq!(map.points.len(), 32);
    assert_eq!(map.ts_arm, flebot2::TS);
    assert_eq!(map.controller_payload, 0.3);
    // Every point where `at` says, with the point's Ts.
    for law in Law::ALL {
        for (ip, &payload) in a.payload.iter().enumerate() {
            for (is, &stiffness) in a.stiffness_error.iter().enumerate() {
                for (inz, &noise) in a.noise.iter().enumerate() {
                    for (its, &ts) in a.ts_factor.iter().enumerate() {
                        let r = map.at(law, ip, is, inz, its);
                        let p = r.point;
                        assert_eq!(
                            (
                                p.law,
                                p.plant_payload,
                                p.stiffness_error,
                                p.noise,
                                p.ts_factor
                            ),
                            (law, payload, stiffness, noise, ts)
                        );
                        assert_eq!(r.ts, ts * flebot2::TS);
                    }
                }
            }
        }
    }
    // One point by hand: payload 0.5 kg, +10 % stiffness, the default noise, 2 Ts.
    let n = s.noise().expect("[noise]");
    let by_hand = Options {
        law: Law::Paper,
        plant_payload: 0.5,
        stiffness_error: 0.1,
        noise: Some(Noise {
            theta: n.theta,
            e: n.e,
            theta_dot: n.theta_dot,
        }),
        ts: 2.0 * flebot2::TS,
        ..Options::for_setup(&s)
    };
    let trials = sim::run_arm::<flebot2::Model, 3, 4>(&s, &by_hand).unwrap();
    let r = map.at(Law::Paper, 1, 1, 1, 1);
    assert_eq!(r.stable, trials.iter().all(|t| t.stable));
    for (o, t) in r.trials.iter().zip(&trials) {
        let m = t.metrics.as_ref();
        assert_eq!(o.final_error_mm, m.map(|m| m.final_error_mm.to_vec()));
        assert_eq!(o.rms_error_mm, m.map(|m| m.rms_error_mm));
    }
    if r.stable {
        let worst = trials
            .iter()
            .flat_map(|t| t.metrics.as_ref().unwrap().final_error_mm)
            .fold(0.0f64, |m, x| m.max(x.abs()));
        assert_eq!(r.final_error_max_mm, Some(worst));
    } else {
        assert!(r.failure.is_some() && r.final_error_max_mm.is_none());
    }
    // The nominal point at the arm's Ts is the plain run of the experiment (controller and
    // plant at 0.3 kg): the axes change the run.
    let nominal = map.at(Law::Paper, 0, 0, 0, 0);
    let plain = sim::run_arm::<flebot2::Model, 3, 4>(&s, &Options::for_setup(&s)).unwrap();
    let fe = plain[1].metrics.as_ref().unwrap().final_error_mm.to_vec();
    assert_eq!(nominal.trials[1].final_error_mm.as_ref(), Some(&fe));
    for (ip, is, inz, its) in [(1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1)] {
        let o = map.at(Law::Paper, ip, is, inz, its);
        assert_ne!(o.trials, nominal.trials, "{:?}", o.point);
    }
    let text = sim::map_table(&s, &map);
    assert!(
        text.contains("Robustness map of FLEBOT II (16 points per law"),
        "{text}"
    );
    assert!(
        text.contains("\npaper ") && text.contains("\nfull "),
        "{text}"
    );
}

#[test]
fn one_thread_and_two_give_the_same_map() {
    let s = setup(SMALL);
    let (one, two) = (sweep(&s, Some(1)), sweep(&s, Some(2)));
    assert_eq!(one, two);
    assert_eq!(
        sim::map_json(&one).to_string(),
        sim::map_json(&two).to_string()
    );
}

#[test]
fn the_sweep_needs_its_section_and_valid_points() {
    let s = setup("");
    let base = Options::for_setup(&s);
    let err =
        sim::sweep_arm::<flebot2::Model, 3, 4>(&s, &base, &Law::ALL, None, &|| {}).unwrap_err();
    assert!(err.contains("has no [sweep] section"), "{err}");
    // A Ts factor the run refuses: the point is named before anything runs.
    let s = setup(&TINY.replace("ts_factor = [1.0]", "ts_factor = [0.001]"));
    let err =
        sim::sweep_arm::<flebot2::Model, 3, 4>(&s, &base, &Law::ALL, None, &|| {}).unwrap_err();
    assert!(
        err.contains("Ts x0.001") && err.contains("sampling period"),
        "{err}"
    );
    let s = setup(TINY);
    let err =
        sim::sweep_arm::<flebot2::Model, 3, 4>(&s, &base, &Law::ALL, Some(0), &|| {}).unwrap_err();
    assert!(err.contains("--jobs 0"), "{err}");
}

/// A temporary directory, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        static N: AtomicUsize = AtomicUsize::new(0);
        let dir = std::env::temp_dir().join(format!(
            "flebot-sweep-{tag}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
    fn path(&self) -> &Path {
        &self.0
    }
    fn file(&self, name: &str, text: &str) -> String {
        let p = self.0.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn flebot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flebot"))
        .args(args)
        .output()
        .expect("run flebot")
}

fn text(b: &[u8]) -> String {
    String::from_utf8(b.to_vec()).expect("utf-8")
}

#[test]
fn cli_sweep_prints_the_map_as_text_and_json() {
    let dir = TempDir::new("cli");
    let exp = dir.file("tiny.toml", &experiment_text(TINY));
    let o = flebot(&["simulate", "--experiment", &exp, "--sweep", "--jobs", "2"]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let out = text(&o.stdout);
    assert!(out.contains("trial 1"), "{out}");
    assert!(
        out.contains("Robustness map of FLEBOT II (2 points per law"),
        "{out}"
    );
    // stderr is not a terminal here: no progress bar, only the closing line.
    let err = text(&o.stderr);
    assert!(
        err.contains("swept 2 points (4 runs of both trials)"),
        "{err}"
    );
    assert!(!err.contains('\r') && !err.contains("points, "), "{err}");
    let o = flebot(&[
        "simulate",
        "--experiment",
        &exp,
        "--sweep",
        "--json",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert_eq!(text(&o.stderr), "", "--quiet: nothing on stderr");
    let out = text(&o.stdout);
    assert_eq!(out.lines().count(), 1, "one JSON object:\n{out}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["trials"][0]["name"], "trial 1");
    let points = j["sweep"]["points"].as_array().expect("points");
    assert_eq!(points.len(), 4);
    for p in points {
        for key in [
            "law",
            "plant_payload_kg",
            "stiffness_error",
            "noise_factor",
            "ts_s",
            "stable",
            "failure",
            "final_error_mm",
            "final_error_max_mm",
            "rms_error_max_mm",
            "trials",
        ] {
            assert!(p.get(key).is_some(), "{key} in {p}");
        }
    }
    assert_eq!(j["sweep"]["summary"][0]["law"], "paper");
    assert_eq!(j["sweep"]["summary"][1]["law"], "full");
    assert_eq!(j["sweep"]["controller_payload_kg"], 0.3);
}

#[test]
fn cli_sweep_writes_the_heat_maps_into_index_html() {
    let dir = TempDir::new("out");
    let exp = dir.file("tiny.toml", &experiment_text(TINY));
    let out = dir.path().join("out");
    let out_s = out.display().to_string();
    let o = flebot(&[
        "simulate",
        "--experiment",
        &exp,
        "--sweep",
        "--quiet",
        "--out",
        &out_s,
    ]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(index.contains("<h2>Robustness map</h2>"), "{index}");
    for f in [sim::MAP_ERROR_FIGURE, sim::MAP_STABILITY_FIGURE] {
        assert!(index.contains(&format!("src=\"{f}\"")), "{f} in index.html");
        let svg = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{f}"
        );
        // Both laws' panels.
        assert!(
            svg.contains("paper: noise x0") && svg.contains("full: noise x0"),
            "{f}"
        );
    }
    // No temporary file left behind (the atomic writer renames each one).
    let left: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn cli_sweep_refuses_what_it_cannot_run() {
    let dir = TempDir::new("bad");
    let none = dir.file("none.toml", &experiment_text(""));
    let tiny = dir.file("tiny.toml", &experiment_text(TINY));
    for (args, code, says) in [
        (
            vec!["simulate", "--experiment", &none, "--sweep"],
            2,
            "has no [sweep] section",
        ),
        (
            vec!["simulate", "--experiment", &tiny, "--sweep", "--jobs", "0"],
            2,
            "--jobs 0",
        ),
        (vec!["simulate", "--jobs", "2"], 2, "--sweep"),
        (
            vec!["simulate", "--sweep", "--plant-payload", "0.4"],
            2,
            "cannot be used with",
        ),
        (
            vec!["simulate", "--sweep", "--noise"],
            2,
            "cannot be used with",
        ),
    ] {
        let o = flebot(&args);
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(o.stdout.is_empty(), "{args:?}: nothing on stdout");
    }
}
