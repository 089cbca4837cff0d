//! The experiment loader (`flebot_model_spec::experiment`) on the FLEBOT II trials and on
//! files it must refuse: each refusal located at the offending line of the file.

use flebot_model_spec::experiment::{load, Experiment, ExperimentError};

const TRIALS: &str = include_str!("../../experiments/flebot2-trials.toml");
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
    ] {
        let text = TRIALS.replacen(from, to, 1);
        let err = edited(from, to).expect_err(what);
        let d = err.first();
        assert!(err.to_string().contains(says), "{what}: {err}");
        assert_eq!(d.file, "edited.toml", "{what}");
        assert_eq!(d.line, line_of(&text, line_needle), "{what}: {err}");
    }
}
