//! `[controller] posture` and `posture_gain` (issue 26, DESIGN 3e): the posture objective of a
//! redundant pose task, loaded from the shipped flexible Panda (7 joints, a pose task), and
//! every bad form of it a located, typed error; refused on an arm without a spare joint (the
//! flexible UR5: six joints for the six task coordinates).

use flebot_model_spec::{load, ErrorKind, Severity};

use crate::common::{edit_text, line_col};

const PANDA: &str = include_str!("../../../models/panda_flex.toml");
const PANDA_PATH: &str = "models/panda_flex.toml";
const UR5: &str = include_str!("../../../models/ur5_flex.toml");

/// The shipped Panda's posture line, as the importer writes it.
fn posture_line() -> &'static str {
    PANDA
        .lines()
        .find(|l| l.starts_with("posture = "))
        .expect("models/panda_flex.toml has a posture")
}

fn gain_line() -> &'static str {
    PANDA
        .lines()
        .find(|l| l.starts_with("posture_gain = "))
        .expect("models/panda_flex.toml has a posture_gain")
}

/// The spec `text` fails to load with an error of `kind` at the line of `needle`, whose
/// message contains every one of `words`.
fn refused(text: &str, kind: ErrorKind, needle: &str, words: &[&str]) {
    let err = load(PANDA_PATH, text).expect_err("the spec must be refused");
    let d = err
        .diagnostics
        .iter()
        .find(|d| d.severity == Severity::Error)
        .expect("an error");
    assert_eq!(d.kind, kind, "{d}");
    let want = line_col(text, text.find(needle).expect("needle")).0;
    let got = line_col(text, d.span.start).0;
    assert_eq!(
        got, want,
        "{d}: at line {got}, not at `{needle}` (line {want})"
    );
    let shown = d.to_string();
    for w in words {
        assert!(shown.contains(w), "`{w}` not in {shown}");
    }
}

#[test]
fn the_shipped_panda_loads_its_posture_without_a_warning() {
    let spec = load(PANDA_PATH, PANDA).unwrap_or_else(|e| panic!("{e}"));
    let p = spec.controller.posture.as_ref().expect("a posture");
    assert_eq!(p.theta.len(), 7);
    assert!(p.gain > 0.0);
    // The middle of the Panda's joint limits (benches/peer/urdf/panda.urdf): joint 4 in
    // [-3.0718, -0.0698], joint 6 in [-0.0175, 3.7525], the others symmetric.
    let want = [
        0.0,
        0.0,
        0.0,
        0.5 * (-3.0718 - 0.0698),
        0.0,
        0.5 * (-0.0175 + 3.7525),
        0.0,
    ];
    for (a, b) in p.theta.iter().zip(want) {
        assert!((a - b).abs() < 1e-9, "{:?}", p.theta);
    }
    let noted: Vec<String> = spec
        .warnings
        .iter()
        .filter(|w| w.message.contains("posture"))
        .map(|w| w.to_string())
        .collect();
    assert!(noted.is_empty(), "{noted:?}");
    // Without its posture: the warning says what the pose law does then, and how to fix it.
    let bare = edit_text(PANDA, &format!("{}\n", posture_line()), "");
    let bare = edit_text(&bare, &format!("{}\n", gain_line()), "");
    let spec = load(PANDA_PATH, &bare).unwrap_or_else(|e| panic!("{e}"));
    assert!(spec.controller.posture.is_none());
    let w = spec
        .warnings
        .iter()
        .find(|w| w.message.contains("no posture"))
        .expect("a warning");
    let shown = w.to_string();
    assert!(
        shown.contains("7 joints") && shown.contains("posture_gain"),
        "{shown}"
    );
}

#[test]
fn a_bad_posture_is_a_located_typed_error() {
    let line = posture_line();
    let gain = gain_line();
    // One entry short.
    refused(
        &edit_text(
            PANDA,
            line,
            "posture = [0.0, 0.0, 0.0, -1.5708, 0.0, 1.8675]",
        ),
        ErrorKind::Shape,
        "posture = [",
        &["controller.posture", "6", "7"],
    );
    // Not a finite number.
    refused(
        &edit_text(
            PANDA,
            line,
            "posture = [0.0, nan, 0.0, -1.5708, 0.0, 1.8675, 0.0]",
        ),
        ErrorKind::NonFinite,
        "nan",
        &["controller.posture entry 1", "not a finite number"],
    );
    // Not a number.
    refused(
        &edit_text(
            PANDA,
            line,
            "posture = [0.0, \"up\", 0.0, -1.5708, 0.0, 1.8675, 0.0]",
        ),
        ErrorKind::WrongType,
        "\"up\"",
        &["controller.posture entry 1"],
    );
    // A negative gain.
    refused(
        &edit_text(PANDA, gain, "posture_gain = -1.0"),
        ErrorKind::BadSetting,
        "posture_gain = -1.0",
        &["controller.posture_gain = -1", ">= 0"],
    );
    // An infinite gain.
    refused(
        &edit_text(PANDA, gain, "posture_gain = inf"),
        ErrorKind::NonFinite,
        "posture_gain = inf",
        &["controller.posture_gain"],
    );
    // One key without the other.
    refused(
        &edit_text(PANDA, &format!("{gain}\n"), ""),
        ErrorKind::MissingKey,
        "posture = [",
        &["controller.posture is given without controller.posture_gain"],
    );
    refused(
        &edit_text(PANDA, &format!("{line}\n"), ""),
        ErrorKind::MissingKey,
        "posture_gain = ",
        &["controller.posture_gain is given without controller.posture"],
    );
}

/// A posture on the flexible UR5 (six joints, six task coordinates: no spare joint) is
/// refused where it is written, not ignored.
#[test]
fn a_posture_on_an_arm_without_a_spare_joint_is_refused() {
    let text = edit_text(
        UR5,
        "voltage_limit = 10.0\n",
        "voltage_limit = 10.0\nposture = [0.3, -1.1, 1.5, -1.8, -1.4, 0.5]\nposture_gain = 2.0\n",
    );
    let err = load("models/ur5_flex.toml", &text).expect_err("refused");
    let d = err
        .diagnostics
        .iter()
        .find(|d| d.severity == Severity::Error)
        .expect("an error");
    assert_eq!(d.kind, ErrorKind::BadSetting, "{d}");
    let at = line_col(&text, d.span.start).0;
    assert_eq!(at, line_col(&text, text.find("posture = [").unwrap()).0);
    let shown = d.to_string();
    assert!(
        shown.contains("no spare joint") && shown.contains("6 joints"),
        "{shown}"
    );
}
