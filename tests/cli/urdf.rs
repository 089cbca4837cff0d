//! The `flebot import-urdf` and `flebot export-urdf` commands (the library's own tests are in
//! urdf/tests): hostile inputs give typed errors (exit 2) and never a panic or a half-written
//! file; a closed pipe and a full disk; export → import through the commands gives the same M,
//! g, J, h, p.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};

use flebot_urdf::{self as urdf, ImportOptions};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn fixture(name: &str) -> PathBuf {
    Path::new(ROOT).join("benches/peer/urdf").join(name)
}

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

/// A fresh directory of this test run.
fn scratch() -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "flebot-urdf-test-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn load(text: &str) -> flebot_model_spec::Spec {
    flebot_model_spec::load("imported.toml", text)
        .unwrap_or_else(|e| panic!("imported spec does not load:\n{e}\n{text}"))
}

/// M11, h1, g1, J_theta, p at (θ, θ̇) with e = ė = 0, through the interpreter (derived once).
struct Quantities {
    model: flebot_codegen::Model,
    n_f: usize,
}

impl Quantities {
    fn new(spec: &flebot_model_spec::Spec) -> Self {
        let model = flebot_codegen::derive(spec, &Default::default()).expect("derive");
        Quantities {
            model,
            n_f: spec.n_f(),
        }
    }
    fn at(&self, theta: &[f64], theta_dot: &[f64]) -> Vec<(&'static str, Vec<f64>)> {
        let interp = flebot_codegen::Interpreter::new(&self.model);
        let z = vec![0.0; self.n_f];
        let vars =
            flebot_codegen::interp::var_values(&self.model, theta, &z, theta_dot, &z, &|_| None);
        [
            ("M", "mass_matrix", "M11"),
            ("h", "coriolis", "h1"),
            ("g", "gravity", "g1"),
            ("J", "jacobians", "J_theta"),
            ("p", "tip_position", "p"),
        ]
        .into_iter()
        .map(|(key, func, out)| {
            let vals = interp.program(func).unwrap().eval::<f64>(&vars).unwrap();
            let v = vals.into_iter().find(|v| v.name == out).unwrap();
            (key, v.data)
        })
        .collect()
    }
}

/// max |a − b| / max |b| (normwise relative).
fn rel(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let d = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let s = b.iter().map(|y| y.abs()).fold(1e-12, f64::max);
    d / s
}

#[test]
fn export_of_a_spec_without_chain_is_an_error() {
    let o = flebot(&["export-urdf", "models/planar2.toml"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("no [chain] section"), "{}", stderr(&o));
    assert!(o.stdout.is_empty());
}

fn expect_typed(args: &[&str], needle: &str) {
    let o = flebot(args);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "flebot {args:?}: {e}");
    assert!(
        e.contains(needle),
        "flebot {args:?}: `{needle}` not in: {e}"
    );
    assert!(!e.contains("panicked"), "{e}");
    assert!(o.stdout.is_empty(), "flebot {args:?} wrote to stdout");
}

#[test]
fn hostile_inputs_give_typed_errors() {
    let dir = scratch();
    let arm3 = std::fs::read_to_string(fixture("arm3.urdf")).unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p.to_str().unwrap().to_string()
    };
    let malformed = write(
        "malformed.urdf",
        "<robot name=\"x\"><link name=\"a\"></robot>",
    );
    expect_typed(&["import-urdf", &malformed], "malformed URDF");
    let n = 200_000;
    let deep = write(
        "deep.urdf",
        &format!(
            "<robot name=\"r\">{}{}</robot>",
            "<a>".repeat(n),
            "</a>".repeat(n)
        ),
    );
    expect_typed(&["import-urdf", &deep], "nested deeper than 64");
    let prismatic = write(
        "prismatic.urdf",
        &arm3.replacen(
            "name=\"j2\" type=\"revolute\"",
            "name=\"j2\" type=\"prismatic\"",
            1,
        ),
    );
    expect_typed(&["import-urdf", &prismatic], "joint `j2` is prismatic");
    expect_typed(&["import-urdf", &prismatic], "--lock j2[=VALUE]");
    let lp = write(
        "loop.urdf",
        &arm3.replacen("<parent link=\"base_link\"/>", "<parent link=\"tool\"/>", 1),
    );
    expect_typed(&["import-urdf", &lp], "loop");
    let fixed_only = write(
        "fixed.urdf",
        "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><joint name=\"f\" type=\"fixed\">\
         <parent link=\"a\"/><child link=\"b\"/></joint></robot>",
    );
    expect_typed(
        &["import-urdf", &fixed_only],
        "no revolute or continuous joint",
    );
    let a3 = fixture("arm3.urdf");
    let a3 = a3.to_str().unwrap();
    expect_typed(
        &["import-urdf", a3, "--flexible", "nope=10"],
        "no link `nope`",
    );
    expect_typed(&["import-urdf", a3, "--flexible", "a2=-1"], "must be > 0");
    expect_typed(&["import-urdf", a3, "--flexible", "a2=0,1"], "must be > 0");
    expect_typed(&["import-urdf", a3, "--flexible", "a2"], "LINK=EI");
    expect_typed(
        &["import-urdf", a3, "--flexible", "tool=10"],
        "exactly one child joint",
    );
    expect_typed(
        &["import-urdf", a3, "--flexible", "a3=10"],
        "nothing with a mass",
    );
    expect_typed(&["import-urdf", a3, "--tip", "nope"], "no link `nope`");
    expect_typed(&["import-urdf", a3, "--lock", "nope=1"], "no joint `nope`");
    expect_typed(
        &["import-urdf", a3, "--lock", "j2=x"],
        "not a finite number",
    );
    expect_typed(&["import-urdf", a3, "--tip", "base_link"], "root");
    expect_typed(&["import-urdf", a3, "--gravity", "0,0"], "expected 3");
    expect_typed(
        &["import-urdf", a3, "--gravity", "0,0,inf"],
        "not a finite number",
    );
    expect_typed(
        &["import-urdf", a3, "--armature", "1,2"],
        "2 values for 3 joints",
    );
    expect_typed(&["import-urdf", a3, "--armature", "1,-2,0"], ">= 0");
    let missing = dir.join("missing.urdf");
    expect_typed(
        &["import-urdf", missing.to_str().unwrap()],
        "cannot read URDF",
    );
    // -o into a directory that does not exist: an error, and no file anywhere.
    let nowhere = dir.join("no/such/dir/out.toml");
    expect_typed(
        &["import-urdf", a3, "-o", nowhere.to_str().unwrap()],
        "cannot write",
    );
    assert!(!dir.join("no").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn output_is_complete_or_absent() {
    let dir = scratch();
    let out = dir.join("arm3.toml");
    // A failing import leaves an existing file as it was, and no temporary file behind.
    std::fs::write(&out, "before").unwrap();
    let o = flebot(&[
        "import-urdf",
        fixture("arm3.urdf").to_str().unwrap(),
        "--flexible",
        "nope=1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "before");
    let o = flebot(&[
        "import-urdf",
        fixture("arm3.urdf").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    load(&text);
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "left behind: {names:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn closed_stdout_and_full_disk() {
    // A closed pipe ends the command quietly (status 0, as every flebot command: the reader
    // asked for no more), never a panic; /dev/full is a typed error (status 1).
    let mut child = Command::new(env!("CARGO_BIN_EXE_flebot"))
        .args(["import-urdf", fixture("arm6.urdf").to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    assert!(o.status.success(), "{}", stderr(&o));
    if Path::new("/dev/full").exists() {
        let full = std::fs::File::create("/dev/full").unwrap();
        let o = Command::new(env!("CARGO_BIN_EXE_flebot"))
            .args(["import-urdf", fixture("arm6.urdf").to_str().unwrap()])
            .stdout(full)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(stderr(&o).contains("cannot write to standard output"));
    }
}

#[test]
fn export_then_import_gives_the_same_model() {
    let dir = scratch();
    let spec_path = dir.join("arm6.toml");
    let o = flebot(&[
        "import-urdf",
        fixture("arm6.urdf").to_str().unwrap(),
        "-o",
        spec_path.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let urdf_path = dir.join("arm6.urdf");
    let o = flebot(&[
        "export-urdf",
        spec_path.to_str().unwrap(),
        "-o",
        urdf_path.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let again = urdf::import(
        &urdf::read(&urdf_path).unwrap(),
        &ImportOptions::new("arm6.urdf"),
    )
    .unwrap()
    .to_toml();
    let first = Quantities::new(&flebot_model_spec::load_file(&spec_path).unwrap());
    let second = Quantities::new(&load(&again));
    let theta = [0.4, -0.3, -2.1, -0.9, 0.6, -2.9];
    let theta_dot = [1.5, 1.4, -2.2, 1.8, -1.9, 1.5];
    for ((k, a), (_, b)) in first
        .at(&theta, &theta_dot)
        .into_iter()
        .zip(second.at(&theta, &theta_dot))
    {
        assert!(
            rel(&b, &a) <= 1e-12,
            "round trip: {k} differs: {a:?} vs {b:?}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
