//! The experiment loader (`flebot_model_spec::experiment`) on the FLEBOT II trials and on
//! files it must refuse: each refusal located at the offending line of the file.

use flebot_model_spec::experiment::{load, Experiment, ExperimentError};

const TRIALS: &str = include_str!("../../../experiments/flebot2-trials.toml");
const NAME: &str = "experiments/flebot2-trials.toml";

/// The trials with the first occurrence of `from` replaced by `to`.
fn edited(from: &str, to: &str) -> Result<Experiment, ExperimentError> {
    assert!(TRIALS.contains(from), "{from}");
    load("edited.toml", &TRIALS.replacen(from, to, 1))
}

/// The 1-based line of the first occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str) -> usize {
    text[..text.find(needle).unwrap()].matches('\n').count() + 1
}

#[test]
fn the_trials_load_with_every_section() {
    let e = load(NAME, TRIALS).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((e.arm.as_str(), e.trials), ("flebot2", 2));
    assert_eq!(e.path.dim(), 3);
    assert_eq!((e.start.tip.len(), e.start.guess.len()), (3, 3));
    assert_eq!(e.region.theta.len(), 3);
    assert!(e.region.theta.iter().all(|(lo, hi)| lo < hi));
    let p = e.payload.as_ref().expect("[payload]");
    assert_eq!(p.parameter, "mp");
    assert!(p.sweep.windows(2).all(|w| w[0] < w[1]), "{:?}", p.sweep);
    assert!(e.noise.is_some());
    assert_eq!(e.paper.len(), 2);
    assert_eq!(e.deflection_figures.len(), 4);
    // The paper's trial 2 numbers its figures from 15 (deflections) to 28 (tip traces).
    assert!(e.paper[1].figure("trace", 0).is_some());
}

#[test]
fn refusals_are_located_in_the_file() {
    for (what, from, to, line_needle, says) in [
        (
            "unknown key",
            "hold = 1.5",
            "hold = 1.5\nholdd = 2",
            "holdd",
            "holdd",
        ),
        (
            "start tip of two entries",
            "tip = [0.542, 0.556, -0.065]",
            "tip = [0.542, 0.556]",
            "tip = [0.542, 0.556]",
            "tip",
        ),
        (
            "a deflection entry that is not a pair",
            "['ey2', 'link 2 vertical']",
            "['ey2']",
            "['ey2']",
            "deflections entry 0",
        ),
        (
            "a guess of two joint angles beside a region of three",
            "guess = [-0.1, 1.3, -1.2]",
            "guess = [-0.1, 1.3]",
            "theta = [[-1.0",
            // Located at the region, naming the guess's line (40) as well.
            "the start's guess (line 40) has 2 joint angles",
        ),
    ] {
        let text = TRIALS.replacen(from, to, 1);
        let err = edited(from, to).expect_err(what);
        let d = err.first();
        assert!(err.to_string().contains(says), "{what}: {err}");
        assert_eq!(d.file, "edited.toml", "{what}");
        assert_eq!(d.line, line_of(&text, line_needle), "{what}: {err}");
    }
}

#[test]
fn the_sweep_loads_and_is_optional() {
    let e = load(NAME, TRIALS).unwrap_or_else(|e| panic!("{e}"));
    let s = e.sweep.as_ref().expect("[sweep]");
    assert_eq!(s.payload.first(), Some(&0.1));
    assert_eq!(s.payload.last(), Some(&0.8));
    assert_eq!(s.stiffness_error.first(), Some(&-0.2));
    assert_eq!(s.stiffness_error.last(), Some(&0.2));
    assert!(
        s.noise.contains(&0.0) && s.noise.contains(&1.0),
        "{:?}",
        s.noise
    );
    assert!(s.ts_factor.contains(&1.0), "{:?}", s.ts_factor);
    assert_eq!(
        s.points(),
        s.payload.len() * s.stiffness_error.len() * s.noise.len() * s.ts_factor.len()
    );
    // Without the section the file loads, without a map.
    let start = TRIALS.find("[sweep]").expect("[sweep]");
    let none = load("no-sweep.toml", &TRIALS[..start]).unwrap_or_else(|e| panic!("{e}"));
    assert!(none.sweep.is_none());
}

#[test]
fn bad_sweeps_are_refused_where_they_are() {
    let sweep = TRIALS.find("[sweep]").expect("[sweep]");
    for (what, from, to, line_needle, says) in [
        (
            "a negative payload",
            "payload = [0.1, 0.2,",
            "payload = [-0.1, 0.2,",
            "payload = [-0.1",
            "sweep payload (kg) entry 0 = -0.1 is out of its range",
        ),
        (
            "a stiffness error of -100 %",
            "stiffness_error = [-0.2,",
            "stiffness_error = [-1.0,",
            "stiffness_error = [-1.0",
            "sweep stiffness_error entry 0 = -1 is out of its range",
        ),
        (
            "a zero Ts factor",
            "ts_factor = [0.5,",
            "ts_factor = [0.0,",
            "ts_factor = [0.0",
            "ts_factor",
        ),
        (
            "a noise factor that is a string",
            "noise = [0.0, 1.0, 2.0]",
            "noise = [0.0, 'x', 2.0]",
            "noise = [0.0, 'x'",
            "noise",
        ),
        (
            "an empty axis",
            "noise = [0.0, 1.0, 2.0]",
            "noise = []",
            "noise = []",
            "noise",
        ),
        (
            "an unknown key",
            "ts_factor = [0.5,",
            "ts = 1\nts_factor = [0.5,",
            "ts = 1",
            "ts",
        ),
        (
            "a missing axis",
            "ts_factor = [0.5, 1.0, 2.0]",
            "",
            "[sweep]",
            "ts_factor",
        ),
    ] {
        // Only the [sweep] section is edited.
        let (head, tail) = TRIALS.split_at(sweep);
        assert!(tail.contains(from), "{what}: {from}");
        let text = format!("{head}{}", tail.replacen(from, to, 1));
        let err = load("edited.toml", &text).expect_err(what);
        let d = err.first();
        assert!(err.to_string().contains(says), "{what}: {err}");
        assert_eq!(d.file, "edited.toml", "{what}");
        assert_eq!(d.line, line_of(&text, line_needle), "{what}: {err}");
        assert!(d.column >= 1, "{what}: {err}");
    }
}

#[test]
fn a_sweep_needs_the_payload_and_the_noise_it_varies() {
    let cut = |section: &str| -> String {
        let start = TRIALS.find(section).expect(section);
        let end = TRIALS[start + 1..]
            .find("\n[")
            .map_or(TRIALS.len(), |i| start + 1 + i + 1);
        format!("{}{}", &TRIALS[..start], &TRIALS[end..])
    };
    let text = cut("[payload]");
    let err = load("edited.toml", &text).expect_err("no [payload]");
    assert!(err.to_string().contains("no [payload] section"), "{err}");
    assert_eq!(err.first().line, line_of(&text, "payload = [0.1"), "{err}");
    let text = cut("[noise]");
    let err = load("edited.toml", &text).expect_err("no [noise]");
    assert!(err.to_string().contains("no [noise] levels"), "{err}");
    assert_eq!(err.first().line, line_of(&text, "noise = [0.0"), "{err}");
    // Exact sensors only: no [noise] needed.
    let exact = text.replacen("noise = [0.0, 1.0, 2.0]", "noise = [0.0]", 1);
    let e = load("edited.toml", &exact).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(e.sweep.expect("[sweep]").noise, vec![0.0]);
}

#[test]
fn an_experiment_file_is_read_no_further_than_the_limit() {
    // `--experiment /dev/zero` took 7 GB in 11 s before: the read stops at the limit.
    let t0 = std::time::Instant::now();
    let e = flebot_model_spec::experiment::load_file("/dev/zero").unwrap_err();
    assert!(t0.elapsed().as_secs() < 5, "{:?}", t0.elapsed());
    let d = e.first();
    assert_eq!(d.kind, flebot_model_spec::ErrorKind::Limit, "{e}");
    assert!(d.message.contains("larger than 4 MiB"), "{e}");
    // A file just over the limit, and one at it (which is read, and fails as TOML).
    let dir = std::env::temp_dir().join(format!("flebot-exp-limit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let max = flebot_model_spec::limits::MAX_FILE_BYTES as usize;
    for (len, limit) in [(max + 1, true), (max, false)] {
        let p = dir.join(format!("e{len}.toml"));
        std::fs::write(&p, "#".repeat(len - 1) + "\n").unwrap();
        let e = flebot_model_spec::experiment::load_file(&p).unwrap_err();
        assert_eq!(
            e.first().kind == flebot_model_spec::ErrorKind::Limit,
            limit,
            "{len}: {e}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
