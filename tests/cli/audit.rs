//! `flebot audit`: the printed transcription against the derivation.
//!
//! - The audit of the real transcription is deterministic, and its full list of
//!   (quantity, row, col, status) is pinned below (generated once by running the audit, read
//!   entry by entry against the paper and the derivation, then pasted).
//! - A planted wrong entry (a flipped sign, a dropped factor) is reported as a mismatch, with
//!   the right diagnosis, and nothing else changes.
//! - The corrections the README's "Errata of the source" gives make their entries match.

use flebot::audit::{audit_flebot2, audit_spec, to_json, to_text};
use flebot_audit::{Finding, Report, Status};
use flebot_model_spec::load;
use flebot_models::{FLEBOT2_PATH, FLEBOT2_TOML};

const M: Status = Status::Match;
const X: Status = Status::Mismatch;

/// Every entry the audit compares, in its order, with its status.
const EXPECTED: &[(&str, usize, usize, Status)] = &[
    ("L3", 1, 1, X),
    ("p", 1, 1, M),
    ("p", 2, 1, M),
    ("p", 3, 1, M),
    ("J_theta", 1, 1, M),
    ("J_theta", 1, 2, M),
    ("J_theta", 1, 3, M),
    ("J_theta", 2, 1, M),
    ("J_theta", 2, 2, M),
    ("J_theta", 2, 3, M),
    ("J_theta", 3, 1, M),
    ("J_theta", 3, 2, M),
    ("J_theta", 3, 3, M),
    ("J_e", 1, 1, M),
    ("J_e", 1, 2, M),
    ("J_e", 1, 3, M),
    ("J_e", 1, 4, M),
    ("J_e", 2, 1, M),
    ("J_e", 2, 2, M),
    ("J_e", 2, 3, M),
    ("J_e", 2, 4, M),
    ("J_e", 3, 1, X),
    ("J_e", 3, 2, M),
    ("J_e", 3, 3, M),
    ("J_e", 3, 4, M),
    ("M11", 1, 1, M),
    ("M11", 1, 2, M),
    ("M11", 1, 3, M),
    ("M11", 2, 1, M),
    ("M11", 2, 2, M),
    ("M11", 2, 3, M),
    ("M11", 3, 1, M),
    ("M11", 3, 2, M),
    ("M11", 3, 3, M),
    ("M12", 1, 1, M),
    ("M12", 1, 2, M),
    ("M12", 1, 3, M),
    ("M12", 1, 4, M),
    ("M12", 2, 1, X),
    ("M12", 2, 2, X),
    ("M12", 2, 3, M),
    ("M12", 2, 4, M),
    ("M12", 3, 1, M),
    ("M12", 3, 2, X),
    ("M12", 3, 3, M),
    ("M12", 3, 4, M),
    ("M22", 1, 1, M),
    ("M22", 1, 2, M),
    ("M22", 1, 3, M),
    ("M22", 1, 4, M),
    ("M22", 2, 1, X),
    ("M22", 2, 2, M),
    ("M22", 2, 3, M),
    ("M22", 2, 4, M),
    ("M22", 3, 1, M),
    ("M22", 3, 2, M),
    ("M22", 3, 3, M),
    ("M22", 3, 4, M),
    ("M22", 4, 1, M),
    ("M22", 4, 2, M),
    ("M22", 4, 3, M),
    ("M22", 4, 4, M),
    ("K22", 1, 1, M),
    ("K22", 1, 2, X),
    ("K22", 1, 3, M),
    ("K22", 1, 4, M),
    ("K22", 2, 1, M),
    ("K22", 2, 2, X),
    ("K22", 2, 3, M),
    ("K22", 2, 4, M),
    ("K22", 3, 1, M),
    ("K22", 3, 2, M),
    ("K22", 3, 3, M),
    ("K22", 3, 4, X),
    ("K22", 4, 1, M),
    ("K22", 4, 2, M),
    ("K22", 4, 3, M),
    ("K22", 4, 4, X),
    ("g1", 1, 1, M),
    ("g1", 2, 1, M),
    ("g1", 3, 1, M),
    ("g2", 1, 1, M),
    ("g2", 2, 1, M),
    ("g2", 3, 1, M),
    ("g2", 4, 1, M),
    ("R", 1, 1, M),
    ("R", 1, 2, M),
    ("R", 1, 3, X),
    ("R", 1, 4, X),
    ("R", 2, 1, M),
    ("R", 2, 2, M),
    ("R", 2, 3, M),
    ("R", 2, 4, M),
    ("R", 3, 1, M),
    ("R", 3, 2, M),
    ("R", 3, 3, M),
    ("R", 3, 4, M),
    ("K22_eq54", 1, 1, M),
    ("K22_eq54", 1, 2, X),
    ("K22_eq54", 1, 3, M),
    ("K22_eq54", 1, 4, M),
    ("K22_eq54", 2, 1, M),
    ("K22_eq54", 2, 2, X),
    ("K22_eq54", 2, 3, M),
    ("K22_eq54", 2, 4, M),
    ("K22_eq54", 3, 1, M),
    ("K22_eq54", 3, 2, M),
    ("K22_eq54", 3, 3, M),
    ("K22_eq54", 3, 4, X),
    ("K22_eq54", 4, 1, M),
    ("K22_eq54", 4, 2, M),
    ("K22_eq54", 4, 3, M),
    ("K22_eq54", 4, 4, X),
    ("K22_tilde_eq55", 1, 1, X),
    ("K22_tilde_eq55", 1, 2, X),
    ("K22_tilde_eq55", 1, 3, M),
    ("K22_tilde_eq55", 1, 4, M),
    ("K22_tilde_eq55", 2, 1, M),
    ("K22_tilde_eq55", 2, 2, X),
    ("K22_tilde_eq55", 2, 3, M),
    ("K22_tilde_eq55", 2, 4, M),
    ("K22_tilde_eq55", 3, 1, M),
    ("K22_tilde_eq55", 3, 2, M),
    ("K22_tilde_eq55", 3, 3, X),
    ("K22_tilde_eq55", 3, 4, X),
    ("K22_tilde_eq55", 4, 1, M),
    ("K22_tilde_eq55", 4, 2, M),
    ("K22_tilde_eq55", 4, 3, M),
    ("K22_tilde_eq55", 4, 4, X),
    ("k", 1, 1, X),
    ("mu", 1, 1, X),
    ("epsilon", 1, 1, X),
    ("D8_eq56", 1, 1, M),
    ("D9_eq56", 1, 1, M),
];

fn key(f: &Finding) -> (String, usize, usize, Status) {
    (f.quantity.clone(), f.row, f.col, f.status)
}

/// The transcription with the one occurrence of `from` replaced by `to`.
fn edit(from: &str, to: &str) -> String {
    assert_eq!(
        FLEBOT2_TOML.matches(from).count(),
        1,
        "the edit target {from:?} must occur exactly once"
    );
    FLEBOT2_TOML.replacen(from, to, 1)
}

fn audit_text(text: &str) -> Report {
    let spec = load(FLEBOT2_PATH, text).unwrap_or_else(|e| panic!("{e}"));
    audit_spec(&spec).unwrap()
}

fn find<'a>(r: &'a Report, q: &str, row: usize, col: usize) -> &'a Finding {
    r.findings
        .iter()
        .find(|f| f.quantity == q && f.row == row && f.col == col)
        .unwrap_or_else(|| panic!("no finding {q}({row},{col})"))
}

/// The findings of `b` that differ from `a` in (quantity, row, col, status).
fn changed(a: &Report, b: &Report) -> Vec<(String, usize, usize, Status)> {
    assert_eq!(a.findings.len(), b.findings.len());
    a.findings
        .iter()
        .zip(&b.findings)
        .filter(|(x, y)| key(x) != key(y))
        .map(|(_, y)| key(y))
        .collect()
}

#[test]
fn real_transcription_findings() {
    let r = audit_flebot2().unwrap();
    let got: Vec<(String, usize, usize, Status)> = r.findings.iter().map(key).collect();
    let want: Vec<(String, usize, usize, Status)> = EXPECTED
        .iter()
        .map(|(q, r, c, s)| (q.to_string(), *r, *c, *s))
        .collect();
    assert_eq!(got, want);
    assert!(r.configs.len() >= 20);
    // The diagnoses of the errata.
    let d = |q: &str, row: usize, col: usize| find(&r, q, row, col).diagnosis.clone();
    assert!(d("J_e", 3, 1).contains("undefined symbol `D23`"));
    assert!(d("J_e", 3, 1).contains("reading `D23` as `C23` matches"));
    assert!(d("M22", 2, 1).contains("dimensionally inconsistent"));
    assert!(d("M22", 2, 1).contains("`D10` → `L3 * D10`"));
    assert!(d("M12", 3, 2).contains("`mp * L3 * (1 - D8)`"));
    assert!(d("M12", 2, 2).contains("`mp * (L2 * C3 + L3) * (1 - D8)`"));
    assert!(d("R", 1, 3).contains("(T·M21)⁺·(T·M22)"));
    assert!(d("K22_tilde_eq55", 1, 1).contains("printed k = 462"));
    assert!(d("k", 1, 1).contains("L3 = 0.441245"));
    assert!(d("mu", 1, 1).contains("1 / printed k"));
    assert!(d("L3", 1, 1).contains("cannot reach 64 of the 64 points"));
    assert!(!find(&r, "M22", 2, 1).dimension_ok);
    assert_eq!(
        r.findings.iter().filter(|f| !f.dimension_ok).count(),
        1,
        "only M22(2,1) is dimensionally inconsistent"
    );
    assert_eq!(r.dimension_warnings.len(), 1);
}

#[test]
fn deterministic() {
    let a = audit_flebot2().unwrap();
    let b = audit_flebot2().unwrap();
    assert_eq!(to_json(&a), to_json(&b));
    assert_eq!(to_text(&a), to_text(&b));
}

#[test]
fn planted_sign_flip_is_the_only_change() {
    let real = audit_flebot2().unwrap();
    let t = edit("g2 = ['(m3 + mp) * S2 * g'", "g2 = ['-(m3 + mp) * S2 * g'");
    let r = audit_text(&t);
    assert_eq!(changed(&real, &r), vec![("g2".to_string(), 1, 1, X)]);
    let f = find(&r, "g2", 1, 1);
    assert!(f.diagnosis.contains("sign flipped"), "{}", f.diagnosis);
    assert!(
        f.diagnosis.contains("`(m3 + mp) * S2 * g`"),
        "the slip search undoes the minus: {}",
        f.diagnosis
    );
    assert!((f.printed.unwrap() + f.derived.unwrap()).abs() < 1e-9);
    // Every other finding is the same, diagnosis included.
    for (a, b) in real.findings.iter().zip(&r.findings) {
        if (a.quantity.as_str(), a.row, a.col) != ("g2", 1, 1) {
            assert_eq!(a, b);
        }
    }
}

#[test]
fn planted_dropped_factor_is_found_by_dimensions() {
    let real = audit_flebot2().unwrap();
    let t = edit(
        "['-S2 + L3 * S23 * D10', '-S23 * (1 - D8)'",
        "['-S2 + S23 * D10', '-S23 * (1 - D8)'",
    );
    let r = audit_text(&t);
    assert_eq!(changed(&real, &r), vec![("J_e".to_string(), 1, 1, X)]);
    let f = find(&r, "J_e", 1, 1);
    assert!(!f.dimension_ok);
    assert!(
        f.diagnosis.contains("cannot add 1/m to 1"),
        "{}",
        f.diagnosis
    );
    assert!(
        f.diagnosis.contains("`S23 * D10` → `L3 * S23 * D10`"),
        "{}",
        f.diagnosis
    );
}

#[test]
fn planted_wrong_number_is_found_at_its_precision() {
    let real = audit_flebot2().unwrap();
    let t = edit("K22_eq54 = [\n  ['1004'", "K22_eq54 = [\n  ['1040'");
    let r = audit_text(&t);
    assert_eq!(changed(&real, &r), vec![("K22_eq54".to_string(), 1, 1, X)]);
    let f = find(&r, "K22_eq54", 1, 1);
    assert!(f.tolerance_basis.contains("printed precision"));
    assert!((f.tolerance - 0.5 / 1040.0).abs() < 1e-12);
}

#[test]
fn readme_corrections_match() {
    // The corrected entries of the README's errata, planted into the transcription.
    let mut t = FLEBOT2_TOML.to_string();
    for (from, to) in [
        (
            "'S1 * (C2 - L3 * D23 * D10)'",
            "'S1 * (C2 - L3 * C23 * D10)'",
        ),
        (
            "'m3 * L2 + mp * L3 * (D6 + D7)'",
            "'m3 * L2 + mp * (L2 * D6 + L3 * D7)'",
        ),
        (
            "'mp * (L2 * C2 + L3) * (1 + D8)'",
            "'mp * (L2 * C3 + L3) * (1 - D8)'",
        ),
        (
            "['mp * L3 * D7', 'mp * L3 * (1 + D8)'",
            "['mp * L3 * D7', 'mp * L3 * (1 - D8)'",
        ),
        ("'mp * (C3 - D10)'", "'mp * (C3 - L3 * D10)'"),
    ] {
        assert_eq!(t.matches(from).count(), 1, "{from}");
        t = t.replacen(from, to, 1);
    }
    let r = audit_text(&t);
    for (q, row, col) in [
        ("J_e", 3, 1),
        ("M12", 2, 1),
        ("M12", 2, 2),
        ("M12", 3, 2),
        ("M22", 2, 1),
    ] {
        let f = find(&r, q, row, col);
        assert_eq!(f.status, M, "{q}({row},{col}): {}", f.diagnosis);
        assert!(f.dimension_ok);
    }
    assert!(r.dimension_warnings.is_empty());
    // What remains is the form of K22 and R, and the printed numbers.
    let left: Vec<String> = r
        .mismatches()
        .map(|f| f.quantity.clone())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    assert_eq!(
        left,
        [
            "K22",
            "K22_eq54",
            "K22_tilde_eq55",
            "L3",
            "R",
            "epsilon",
            "k",
            "mu"
        ]
    );
}

#[test]
fn cli_audit_json() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_flebot"))
        .args(["audit", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let findings = v["findings"].as_array().unwrap();
    assert_eq!(findings.len(), EXPECTED.len());
    for (f, (q, r, c, s)) in findings.iter().zip(EXPECTED) {
        assert_eq!(f["quantity"], *q);
        assert_eq!(f["row"], *r);
        assert_eq!(f["col"], *c);
        assert_eq!(f["status"], s.as_str());
        for k in ["printed", "derived", "max_rel_error", "diagnosis"] {
            assert!(f.get(k).is_some(), "{k} missing in {f}");
        }
    }
    let n_mis = EXPECTED.iter().filter(|e| e.3 == X).count();
    assert_eq!(v["summary"]["mismatches"], n_mis);
    assert_eq!(v["summary"]["entries"], EXPECTED.len());
    // The table.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_flebot"))
        .arg("audit")
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("M22(2,1)           mismatch"));
    assert!(text.contains(&format!("{} entries compared", EXPECTED.len())));
}
