//! The `flebot` command line: `eval --json` (keys, shapes, values; generated vs interpreter
//! path; the planar spec), input validation, `check` and `codegen`.
//!
//! This file is long: the command's `eval`, `check` and `codegen` checks share the shape table
//! and the runner of this file.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

use serde_json::{Map, Value};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// Run `flebot` from the workspace root (so that `model-spec/...` paths resolve).
fn flebot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flebot"))
        .args(args)
        .current_dir(ROOT)
        .output()
        .expect("run flebot")
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).expect("utf-8 stdout")
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).expect("utf-8 stderr")
}

fn ok(args: &[&str]) -> Output {
    let o = flebot(args);
    assert!(
        o.status.success(),
        "flebot {args:?} failed ({}):\n{}",
        o.status,
        stderr(&o)
    );
    o
}

fn fails(args: &[&str]) -> String {
    let o = flebot(args);
    assert!(
        !o.status.success(),
        "flebot {args:?} succeeded:\n{}",
        stdout(&o)
    );
    assert_ne!(o.status.code(), Some(0));
    stderr(&o)
}

/// `flebot eval ... --json`: exactly one JSON object on stdout.
fn eval_json(args: &[&str]) -> Map<String, Value> {
    let mut all = vec!["eval"];
    all.extend_from_slice(args);
    all.push("--json");
    let o = ok(&all);
    let out = stdout(&o);
    let lines: Vec<&str> = out.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "expected one line of JSON, got:\n{out}");
    match serde_json::from_str::<Value>(out.trim()) {
        Ok(Value::Object(m)) => m,
        Ok(v) => panic!("not a JSON object: {v}"),
        Err(e) => panic!("not JSON ({e}):\n{out}"),
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Shape {
    Scalar,
    Vector(usize),
    Matrix(usize, usize),
}

/// The shape of every key of `flebot eval --json` for n_r joints, n_f deflections and tip
/// dimension m.
fn shapes(nr: usize, nf: usize, m: usize) -> Vec<(&'static str, Shape)> {
    use Shape::*;
    vec![
        ("p", Vector(m)),
        ("J_theta", Matrix(m, nr)),
        ("J_e", Matrix(m, nf)),
        ("M11", Matrix(nr, nr)),
        ("M12", Matrix(nr, nf)),
        ("M21", Matrix(nf, nr)),
        ("M22", Matrix(nf, nf)),
        ("K22", Matrix(nf, nf)),
        ("K22_tilde", Matrix(nf, nf)),
        ("g1", Vector(nr)),
        ("g2", Vector(nf)),
        ("h1", Vector(nr)),
        ("h2", Vector(nf)),
        ("R", Matrix(nr, nf)),
        ("K1", Matrix(nf, nf)),
        ("K2", Matrix(nf, nf)),
        ("G", Matrix(2 * nf, 2 * nf)),
        ("H", Matrix(2 * nf, nf)),
        ("e_bar_gravity", Vector(nf)),
        ("k", Scalar),
        ("mu", Scalar),
        ("epsilon", Scalar),
        // Eigenvalues of the 2n_f x 2n_f closed loops, one [re, im] row each.
        ("poles_designed", Matrix(2 * nf, 2)),
        ("poles_achieved", Matrix(2 * nf, 2)),
        ("poles_achieved_full", Matrix(2 * nf, 2)),
        ("poles_observer", Matrix(2 * nf, 2)),
    ]
}

fn number(key: &str, v: &Value) -> f64 {
    let x = v
        .as_f64()
        .unwrap_or_else(|| panic!("{key}: `{v}` is not a number"));
    assert!(x.is_finite(), "{key}: {x} is not finite");
    x
}

fn row(key: &str, v: &Value, n: usize) -> Vec<f64> {
    let a = v
        .as_array()
        .unwrap_or_else(|| panic!("{key}: `{v}` is not an array"));
    assert_eq!(a.len(), n, "{key}: {} entries, expected {n}: {v}", a.len());
    a.iter().map(|x| number(key, x)).collect()
}

/// Check the keys (exactly `flebot::eval::KEYS`) and every value's shape; return each key's
/// numbers, row-major.
fn check_shapes(
    json: &Map<String, Value>,
    nr: usize,
    nf: usize,
    m: usize,
) -> Vec<(String, Vec<f64>)> {
    let keys: BTreeSet<&str> = json.keys().map(String::as_str).collect();
    let expected: BTreeSet<&str> = flebot::eval::KEYS.iter().copied().collect();
    assert_eq!(
        flebot::eval::KEYS.len(),
        expected.len(),
        "duplicate entries in KEYS"
    );
    assert_eq!(
        keys, expected,
        "keys of `flebot eval --json` differ from KEYS"
    );
    let table = shapes(nr, nf, m);
    let tabled: BTreeSet<&str> = table.iter().map(|(k, _)| *k).collect();
    assert_eq!(
        tabled, expected,
        "this test's shape table is out of date with flebot::eval::KEYS"
    );
    let mut out = Vec::new();
    for (key, shape) in table {
        let v = &json[key];
        let data = match shape {
            Shape::Scalar => vec![number(key, v)],
            Shape::Vector(n) => row(key, v, n),
            Shape::Matrix(r, c) => {
                let rows = v
                    .as_array()
                    .unwrap_or_else(|| panic!("{key}: `{v}` is not an array of rows"));
                assert_eq!(rows.len(), r, "{key}: {} rows, expected {r}", rows.len());
                rows.iter().flat_map(|x| row(key, x, c)).collect()
            }
        };
        out.push((key.to_string(), data));
    }
    out
}

/// A few configurations of FLEBOT II: (theta, e, theta_dot, e_dot).
const FLEBOT2_STATES: [[&str; 4]; 4] = [
    ["0.1,0.2,0.3", "0,0,0,0", "0,0,0", "0,0,0,0"],
    [
        "-0.7,1.1,-0.4",
        "0.002,-0.001,0.003,0.0005",
        "0.5,-1.2,0.8",
        "0.01,-0.02,0.03,0.04",
    ],
    [
        "2.5,-0.3,0.9",
        "-0.004,0.002,0,0.001",
        "-2,0.4,1.5",
        "0,0.1,-0.1,0",
    ],
    [
        "1.2,0.8,-1.9",
        "0.01,0.01,-0.01,-0.01",
        "0,0,3",
        "0.2,0,0,0.2",
    ],
];

fn state_args<'a>(s: &'a [&'a str; 4]) -> Vec<&'a str> {
    vec![
        "--theta",
        s[0],
        "--e",
        s[1],
        "--theta-dot",
        s[2],
        "--e-dot",
        s[3],
    ]
}

#[test]
fn eval_json_has_exactly_the_keys_with_the_right_shapes() {
    // Only --theta (the rest default to zeros) ...
    let json = eval_json(&["--theta", "0.1,0.2,0.3"]);
    let vals = check_shapes(&json, 3, 4, 3);
    // ... and every flag, with negative numbers (not taken for flags).
    for s in &FLEBOT2_STATES {
        check_shapes(&eval_json(&state_args(s)), 3, 4, 3);
    }
    // The scalars are those of the generated module.
    let get = |k: &str| vals.iter().find(|(n, _)| n == k).unwrap().1[0];
    assert_eq!(get("k"), flebot_models::flebot2::K);
    assert_eq!(get("mu"), flebot_models::flebot2::MU);
    assert_eq!(get("epsilon"), flebot_models::flebot2::EPSILON);
}

#[test]
fn eval_text_output_names_every_key() {
    let o = ok(&["eval", "--theta", "0.1,0.2,0.3"]);
    let out = stdout(&o);
    for key in flebot::eval::KEYS {
        assert!(
            out.lines()
                .any(|l| l.starts_with(&format!("{key} =")) || l.starts_with(&format!("{key} ("))),
            "`{key}` missing from the text output:\n{out}"
        );
    }
}

/// Entrywise: |a - b| <= 1e-12 * max(|a|, |b|, largest |entry| of the quantity / 1e3), so that
/// an entry that is zero in exact arithmetic but a round-off residue in floating point (R(2,2)
/// of FLEBOT II, about 1e-15 against entries of 8) is compared at the scale of its matrix.
fn assert_close(what: &str, a: &[f64], b: &[f64]) {
    assert_eq!(a.len(), b.len(), "{what}: lengths differ");
    let scale = a.iter().chain(b).fold(0.0f64, |m, x| m.max(x.abs())) * 1e-3;
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        let tol = 1e-12 * x.abs().max(y.abs()).max(scale);
        assert!(
            (x - y).abs() <= tol,
            "{what}[{i}]: {x:e} vs {y:e} (difference {:e}, tolerance {tol:e})",
            (x - y).abs()
        );
    }
}

#[test]
fn interpreter_path_matches_generated_path() {
    let mut max_rel = 0.0f64;
    for s in &FLEBOT2_STATES {
        let args = state_args(s);
        let gen = check_shapes(&eval_json(&args), 3, 4, 3);
        let mut with_spec = args.clone();
        with_spec.extend(["--spec", "models/flebot2.toml"]);
        let int = check_shapes(&eval_json(&with_spec), 3, 4, 3);
        for ((k, a), (k2, b)) in gen.iter().zip(&int) {
            assert_eq!(k, k2);
            assert_close(&format!("{k} at theta = {}", s[0]), a, b);
            for (x, y) in a.iter().zip(b) {
                if x != y {
                    max_rel = max_rel.max((x - y).abs() / x.abs().max(y.abs()));
                }
            }
        }
    }
    eprintln!("largest entrywise relative difference, generated vs interpreter: {max_rel:e}");
}

#[test]
fn eval_planar2_spec_has_two_joints_and_one_deflection() {
    let (q1, q2) = (0.3f64, -1.1f64);
    let theta = format!("{q1},{q2}");
    let json = eval_json(&["--spec", "models/planar2.toml", "--theta", &theta]);
    let vals = check_shapes(&json, 2, 1, 2);
    let get = |k: &str| vals.iter().find(|(n, _)| n == k).unwrap().1.clone();
    // Values the spec determines in closed form (L1 = 0.4, L2 = 0.6, EI = 20, mp = 0.5).
    let p = get("p");
    let p_exact = [
        0.4 * q1.cos() + 0.6 * (q1 + q2).cos(),
        0.4 * q1.sin() + 0.6 * (q1 + q2).sin(),
    ];
    assert_close("planar2 p", &p, &p_exact);
    let k = 3.0 * 20.0 / 0.6f64.powi(3);
    assert_close("planar2 k", &get("k"), &[k]);
    assert_close("planar2 mu", &get("mu"), &[1.0 / k]);
    assert_close("planar2 epsilon", &get("epsilon"), &[(1.0 / k).sqrt()]);
    assert_close("planar2 K22", &get("K22"), &[k]);
    assert_close("planar2 M22", &get("M22"), &[0.5]);

    // Three angles for a two-joint spec is an error naming the expected count.
    let err = fails(&[
        "eval",
        "--spec",
        "models/planar2.toml",
        "--theta",
        "0.1,0.2,0.3",
    ]);
    assert!(
        err.contains("--theta") && err.contains("expected 2"),
        "{err}"
    );
    // And the deflection vector has one entry.
    let err = fails(&[
        "eval",
        "--spec",
        "models/planar2.toml",
        "--theta",
        "0.1,0.2",
        "--e",
        "0,0",
    ]);
    assert!(err.contains("--e:") && err.contains("expected 1"), "{err}");
}

#[test]
fn bad_numbers_are_rejected_naming_the_flag_and_the_entry() {
    let cases: [(&[&str], &[&str]); 7] = [
        (
            &["--theta", "1,2"],
            &["--theta", "expected 3", "found 2", "`1,2`"],
        ),
        (
            &["--theta", "nan,0,0"],
            &["--theta", "entry 1", "`nan`", "not finite"],
        ),
        (
            &["--theta", "a,b,c"],
            &["--theta", "entry 1", "`a`", "not a number"],
        ),
        (
            &["--theta", "0,0,inf"],
            &["--theta", "entry 3", "`inf`", "not finite"],
        ),
        (
            &["--theta", "0,0,0", "--e", "0,0,0,x"],
            &["--e:", "entry 4", "`x`", "not a number"],
        ),
        (
            &["--theta", "0,0,0", "--theta-dot", "0,1e999,0"],
            &["--theta-dot", "entry 2", "`1e999`", "not finite"],
        ),
        (
            &["--theta", "0,0,0", "--e-dot", "0,0,0"],
            &["--e-dot", "expected 4", "found 3"],
        ),
    ];
    for (args, needles) in cases {
        let mut all = vec!["eval"];
        all.extend_from_slice(args);
        all.push("--json");
        let o = flebot(&all);
        assert!(!o.status.success(), "flebot {all:?} succeeded");
        assert!(
            stdout(&o).is_empty(),
            "flebot {all:?} printed on stdout: {}",
            stdout(&o)
        );
        let err = stderr(&o);
        for n in needles {
            assert!(
                err.contains(n),
                "flebot {all:?}: `{n}` not in stderr:\n{err}"
            );
        }
    }
}

#[test]
fn check_flebot2_succeeds_with_the_d23_warning() {
    let o = ok(&["check", "models/flebot2.toml"]);
    let err = stderr(&o);
    assert!(
        err.contains("models/flebot2.toml:")
            && err.contains("warning[unknown-symbol]: unknown symbol `D23`"),
        "no D23 warning on stderr:\n{err}"
    );
    let out = stdout(&o);
    assert!(
        out.starts_with("models/flebot2.toml: ok (3 joints, 4 deflections"),
        "{out}"
    );
    // planar2 has no warnings.
    let o = ok(&["check", "models/planar2.toml"]);
    assert!(stderr(&o).is_empty(), "{}", stderr(&o));
    assert!(
        stdout(&o).contains("ok (2 joints, 1 deflections"),
        "{}",
        stdout(&o)
    );
}

/// A fresh directory under the system temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        static N: AtomicUsize = AtomicUsize::new(0);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap()
            .as_nanos();
        let dir = std::env::temp_dir().join(format!(
            "flebot-cli-{tag}-{}-{nanos}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

#[test]
fn check_bad_spec_fails_with_file_line_column() {
    let dir = TempDir::new("check");
    let from = "kw = '3 * EI / pow(L2, 3)'";
    let text = flebot_models::PLANAR2_TOML.replace(from, "kw = '3 * EJ / pow(L2, 3)'");
    assert_ne!(text, flebot_models::PLANAR2_TOML);
    let spec = dir.path().join("bad.toml");
    std::fs::write(&spec, &text).unwrap();
    // Where `EJ` is.
    let off = text.find("EJ").unwrap();
    let line = text[..off].matches('\n').count() + 1;
    let col = off - text[..off].rfind('\n').map_or(0, |i| i + 1) + 1;
    let path = spec.to_str().unwrap();
    let err = fails(&["check", path]);
    let loc = format!("{path}:{line}:{col}:");
    assert!(
        err.contains(&format!("{loc} error[unknown-symbol]: unknown symbol `EJ`")),
        "expected `{loc} error[unknown-symbol]: ...` on stderr:\n{err}"
    );

    // A file that does not exist.
    let missing = dir.path().join("missing.toml");
    let err = fails(&["check", missing.to_str().unwrap()]);
    assert!(
        err.contains("missing.toml") && err.contains("cannot read spec"),
        "{err}"
    );
}

fn generated(spec: &flebot_model_spec::Spec, path: &str) -> String {
    flebot_codegen::generate(spec, path).unwrap().code
}

#[test]
fn codegen_is_deterministic_and_equals_generate() {
    let a = stdout(&ok(&["codegen"]));
    let b = stdout(&ok(&["codegen"]));
    assert!(
        a.starts_with("// @generated by flebot-codegen from models/flebot2.toml."),
        "{}",
        &a[..a.len().min(200)]
    );
    assert!(a == b, "two runs of `flebot codegen` differ");
    assert!(
        a == generated(&flebot::specs::flebot2(), "models/flebot2.toml"),
        "`flebot codegen` differs from flebot_codegen::generate (and so from what build.rs wrote: \
         models/tests/build_output.rs)"
    );

    let p = stdout(&ok(&["codegen", "--spec", "models/planar2.toml"]));
    assert!(p.starts_with("// @generated by flebot-codegen from models/planar2.toml."));
    assert!(
        p == generated(&flebot::specs::planar2(), "models/planar2.toml"),
        "`flebot codegen --spec models/planar2.toml` differs from flebot_codegen::generate"
    );
}

// ---------------------------------------------------------------------------------------------
// eval --param
// ---------------------------------------------------------------------------------------------

/// The numbers of `flebot eval --json` with these arguments, by key (checked shapes).
fn eval_values(args: &[&str]) -> Vec<(String, Vec<f64>)> {
    check_shapes(&eval_json(args), 3, 4, 3)
}

fn value<'a>(vals: &'a [(String, Vec<f64>)], key: &str) -> &'a [f64] {
    &vals.iter().find(|(k, _)| k == key).unwrap().1
}

/// `flebot eval` with these arguments fails with this status; its stderr.
fn fails_with(code: i32, args: &[&str]) -> String {
    let o = flebot(args);
    assert_eq!(
        o.status.code(),
        Some(code),
        "flebot {args:?}: status {}, expected {code}; stderr:\n{}",
        o.status,
        stderr(&o)
    );
    assert!(stdout(&o).is_empty(), "flebot {args:?}: {}", stdout(&o));
    let err = stderr(&o);
    assert!(
        !err.contains("panicked"),
        "flebot {args:?} panicked:\n{err}"
    );
    err
}

fn parse_state(s: &[&str; 4]) -> flebot::eval::State {
    let parse = |t: &str| -> Vec<f64> { t.split(',').map(|x| x.parse().unwrap()).collect() };
    flebot::eval::State {
        theta: parse(s[0]),
        e: parse(s[1]),
        theta_dot: parse(s[2]),
        e_dot: parse(s[3]),
    }
}

/// Quantities as `flebot eval --json` prints them, parsed back (serde_json's float parsing may
/// be an ulp off: compare what went through the same printing and parsing).
fn as_printed(qs: &[flebot::eval::Quantity]) -> Map<String, Value> {
    let text = flebot::eval::to_json(qs).to_string();
    match serde_json::from_str::<Value>(&text).unwrap() {
        Value::Object(m) => m,
        v => panic!("not an object: {v}"),
    }
}

/// Entrywise |a - b| <= tol * (the larger entry of a and b in magnitude): relative to the
/// quantity (an entry that vanishes analytically may differ by rounding).
fn assert_close_to_scale(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}: lengths differ");
    let scale = a.iter().chain(b).fold(0.0f64, |m, x| m.max(x.abs()));
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(
            (x - y).abs() <= tol * scale,
            "{what}[{i}]: {x:e} vs {y:e} (difference {:e}, tolerance {:e})",
            (x - y).abs(),
            tol * scale
        );
    }
}

/// [re, im] rows of eigenvalues, equal as multisets to `tol` relative to the largest modulus.
fn assert_same_poles(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}: lengths differ");
    let scale = a.iter().chain(b).fold(0.0f64, |m, x| m.max(x.abs()));
    let mut unmatched: Vec<(f64, f64)> = b.chunks(2).map(|p| (p[0], p[1])).collect();
    for p in a.chunks(2) {
        let i = unmatched
            .iter()
            .position(|q| (p[0] - q.0).abs() <= tol * scale && (p[1] - q.1).abs() <= tol * scale)
            .unwrap_or_else(|| panic!("{what}: pole {p:?} has no match in {b:?}"));
        unmatched.swap_remove(i);
    }
}

#[test]
fn eval_param_mp_generated_equals_interpreter_and_moves_the_model() {
    for s in &FLEBOT2_STATES {
        let mut gen_args = state_args(s);
        gen_args.extend(["--param", "mp=0.45"]);
        let gen = eval_values(&gen_args);
        let mut int_args = gen_args.clone();
        int_args.extend(["--spec", "models/flebot2.toml"]);
        let int = eval_values(&int_args);
        // Through the generated code (Model::set_param) and through the interpreter on the
        // spec with mp = 0.45: the same numbers, to 1e-9 relative to each quantity's largest
        // entry (entries that vanish analytically may differ by rounding).
        for ((k, a), (k2, b)) in gen.iter().zip(&int) {
            assert_eq!(k, k2);
            let what = format!("{k} at theta = {}", s[0]);
            if k.starts_with("poles_") {
                // Eigenvalues: as sets (a conjugate pair whose real parts differ in the last
                // bit may come in either order).
                assert_same_poles(&what, a, b, 1e-9);
            } else {
                assert_close_to_scale(&what, a, b, 1e-9);
            }
        }
        // And it is the generated model with mp set (through the same JSON printing and
        // parsing: bit for bit).
        let mut model = flebot_models::flebot2::Model::default();
        model.set_param("mp", 0.45).unwrap();
        let lib = flebot::eval_generated!(flebot_models::flebot2, &parse_state(s), model);
        assert_eq!(eval_json(&gen_args), as_printed(&lib));
        // The payload shows: M11, g1 and the tip mass M22 differ from the default's.
        let default = eval_values(&state_args(s));
        for key in ["M11", "M22", "g1"] {
            assert_ne!(
                value(&gen, key),
                value(&default, key),
                "{key} at theta = {} did not change with mp = 0.45",
                s[0]
            );
        }
        // Kinematics do not depend on the payload.
        assert_eq!(value(&gen, "p"), value(&default, "p"));
    }
}

#[test]
fn eval_param_folded_parameter_goes_through_the_interpreter() {
    let s = &FLEBOT2_STATES[1];
    let mut args = state_args(s);
    args.extend(["--param", "L2=0.55"]);
    let l2 = eval_values(&args);
    let default = eval_values(&state_args(s));
    assert_ne!(value(&l2, "J_theta"), value(&default, "J_theta"));
    assert_ne!(value(&l2, "p"), value(&default, "p"));
    // The same as the interpreter on the spec file with L2 replaced.
    let mut with_spec = args.clone();
    with_spec.extend(["--spec", "models/flebot2.toml"]);
    assert_eq!(eval_values(&with_spec), l2);
    // Against the interpreter on the embedded spec edited by hand.
    let mut spec = flebot::specs::flebot2();
    spec.parameters
        .iter_mut()
        .find(|p| p.name == "L2")
        .unwrap()
        .value = 0.55;
    let direct = flebot::eval::eval_interpreted(&spec, &parse_state(s)).unwrap();
    assert_eq!(eval_json(&args), as_printed(&direct));
    // A run-time and a folded parameter together: the interpreter, both replaced.
    let mut both = args.clone();
    both.extend(["--param", "mp=0.45"]);
    let b = eval_values(&both);
    assert_ne!(value(&b, "M11"), value(&l2, "M11"));
    assert_eq!(value(&b, "p"), value(&l2, "p"));
    // And on another spec.
    let planar = eval_values_planar(&["--theta", "0.3,-1.1", "--param", "mp=1.0"]);
    assert_close("planar2 M22 with mp = 1", value(&planar, "M22"), &[1.0]);
}

fn eval_values_planar(args: &[&str]) -> Vec<(String, Vec<f64>)> {
    let mut all = vec!["--spec", "models/planar2.toml"];
    all.extend_from_slice(args);
    check_shapes(&eval_json(&all), 2, 1, 2)
}

#[test]
fn eval_param_errors() {
    let th = ["eval", "--theta", "0.1,0.2,0.3", "--json"];
    let with = |extra: &[&'static str]| -> Vec<&'static str> {
        let mut v = th.to_vec();
        v.extend_from_slice(extra);
        v
    };
    // Unknown: a usage error naming it and listing the spec's parameters.
    for extra in [
        &["--param", "nosuch=1"][..],
        &["--param", "mp=0.4", "--param", "nosuch=1"],
        &["--param", "nosuch=1", "--spec", "models/flebot2.toml"],
    ] {
        let err = fails_with(2, &with(extra));
        assert!(
            err.contains("`nosuch`") && err.contains("L2") && err.contains("mp"),
            "{extra:?}: {err}"
        );
    }
    let err = fails_with(
        2,
        &[
            "eval",
            "--spec",
            "models/planar2.toml",
            "--theta",
            "0,0",
            "--param",
            "L3=1",
        ],
    );
    assert!(err.contains("`L3`") && err.contains("L2"), "{err}");
    // A value the model refuses: status 1, the ParamError naming mp, on both paths.
    for extra in [
        &["--param", "mp=-1"][..],
        &["--param", "mp=0"],
        &["--param", "mp=-1", "--spec", "models/flebot2.toml"],
        &["--param", "mp=-1", "--param", "L2=0.5"],
    ] {
        let err = fails_with(1, &with(extra));
        assert!(
            err.contains("mp") && err.contains("must be > 0"),
            "{extra:?}: {err}"
        );
    }
    // A stiffness too (interpreter path).
    let err = fails_with(1, &with(&["--param", "E2I2=-3"]));
    assert!(err.contains("E2I2") && err.contains("must be > 0"), "{err}");
    // Malformed NAME=VALUE or a non-finite value: usage errors.
    for (arg, needle) in [
        ("mp", "NAME=VALUE"),
        ("=1", "name is empty"),
        ("mp=abc", "not a number"),
        ("mp=", "not a number"),
        ("mp=nan", "not finite"),
        ("mp=inf", "not finite"),
        ("L2=1e999", "not finite"),
    ] {
        let err = fails_with(2, &with(&["--param", arg]));
        assert!(err.contains(needle), "--param {arg}: {err}");
    }
    let err = fails_with(2, &with(&["--param", "mp=0.4", "--param", "mp=0.5"]));
    assert!(err.contains("mp") && err.contains("twice"), "{err}");
}
