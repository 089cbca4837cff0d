//! Hostile input against the `flebot` binary: each class of bad input gets a clear, typed error
//! naming what and where, exit status 1 (bad input) or 2 (bad usage), within a second, with
//! bounded memory; never a panic, a signal, a hang or a NaN printed as a result. Each case
//! failed on the code before this test existed (stack overflow, hang, panic, or silent
//! acceptance).

use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn flebot(args: &[&str]) -> (Output, Duration) {
    let t0 = Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_flebot"))
        .args(args)
        .current_dir(ROOT)
        .output()
        .expect("run flebot");
    (o, t0.elapsed())
}

/// A scratch file (removed on drop).
struct Scratch(PathBuf);
impl Scratch {
    fn new(name: &str, text: &str) -> Scratch {
        let dir = PathBuf::from(ROOT).join("target/scratch/hostile");
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        Scratch(p)
    }
    fn path(&self) -> &str {
        self.0.to_str().unwrap()
    }
}
impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The planar spec with `from` replaced (once) by `to`.
fn planar(from: &str, to: &str) -> String {
    let t = flebot_models::PLANAR2_TOML;
    assert_eq!(t.matches(from).count(), 1, "`{from}` once in planar2.toml");
    t.replacen(from, to, 1)
}

/// `flebot check` on `text`: fails with status `code` within a second, no panic, and its
/// first error has code `kind` at the line of `at` (the first occurrence of `at` in `text`).
fn check_fails(name: &str, text: &str, kind: &str, at: &str) -> String {
    let f = Scratch::new(&format!("{name}.toml"), text);
    let (o, t) = flebot(&["check", f.path()]);
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(
        o.status.code(),
        Some(1),
        "{name}: status {:?}\n{err}",
        o.status
    );
    assert!(t < Duration::from_secs(1), "{name}: took {t:?}");
    assert!(
        !err.contains("panicked") && !err.contains("stack overflow"),
        "{name}:\n{err}"
    );
    let line = text[..text.find(at).expect("`at` in text")]
        .matches('\n')
        .count()
        + 1;
    let want = format!("{}:{line}:", f.path());
    let first = err.lines().find(|l| l.contains(": error[")).unwrap_or("");
    assert!(
        first.starts_with(&want) && first.contains(&format!("error[{kind}]")),
        "{name}: expected `{want}<col>: error[{kind}]`, got:\n{err}"
    );
    err
}

const KW: &str = "kw = '3 * EI / pow(L2, 3)'";

#[test]
fn deep_and_long_expressions_are_limits_not_stack_overflows() {
    let deep = |open: &str, close: &str, n: usize| {
        format!(
            "kw = '{}3 * EI / pow(L2, 3){}'",
            open.repeat(n),
            close.repeat(n)
        )
    };
    for (name, text) in [
        ("parens", planar(KW, &deep("(", ")", 5000))),
        ("parens_short", planar(KW, &deep("(", ")", 65))),
        ("unary", planar(KW, &deep("-", "", 5000))),
        ("unary_short", planar(KW, &deep("-", "", 65))),
        ("calls", planar(KW, &deep("sqrt(", ")", 3000))),
        ("calls_short", planar(KW, &deep("exp(", ")", 70))),
        (
            "long_sum",
            planar(
                KW,
                &format!("kw = '3 * EI / pow(L2, 3){}'", " + 0 * EI".repeat(20000)),
            ),
        ),
        (
            "many_ops",
            planar(
                KW,
                &format!("kw = '3 * EI / pow(L2, 3){}'", "+L2-L2".repeat(300)),
            ),
        ),
        (
            "long_literal",
            planar(
                KW,
                &format!("kw = '3{} * EI / pow(L2, 3)'", "0".repeat(200000)),
            ),
        ),
        (
            "literal_65",
            planar(
                KW,
                &format!("kw = '3.{} * EI / pow(L2, 3)'", "0".repeat(64)),
            ),
        ),
    ] {
        let err = check_fails(name, &text, "limit", "kw = '");
        assert!(
            err.contains("definition `kw`"),
            "{name}: names the definition:\n{err}"
        );
    }
    // At the limits themselves a spec still loads: 64 levels, a 64-byte literal.
    let ok = planar(
        KW,
        &format!(
            "kw = '{}3 * EI / pow(L2, 3){}'",
            "(".repeat(63),
            ")".repeat(63)
        ),
    );
    let f = Scratch::new("depth63.toml", &ok);
    assert!(flebot(&["check", f.path()]).0.status.success());
}

#[test]
fn constants_that_are_not_finite_are_errors_at_their_span() {
    for (name, expr, snippet) in [
        (
            "overflow",
            "kw = '1e308 * 1e308 * EI / pow(L2, 3)'",
            "`1e308 * 1e308`",
        ),
        (
            "zero_by_zero",
            "kw = '(0 / 0) * 3 * EI / pow(L2, 3)'",
            "`(0 / 0)`",
        ),
        (
            "ln_zero",
            "kw = '3 * EI / pow(L2, 3) + ln(0) * 0'",
            "`ln(0)`",
        ),
        (
            "sqrt_negative",
            "kw = '3 * EI / pow(L2, 3) * sqrt(-1)'",
            "`sqrt(-1)`",
        ),
        (
            "divide_by_zero",
            "kw = '3 * EI / pow(L2, 3) + 0 * EI / pow(L2 - L2, 3)'",
            "pow(L2 - L2, 3)",
        ),
    ] {
        let err = check_fails(name, &planar(KW, expr), "non-finite", "kw = '");
        assert!(
            err.contains(snippet) && err.contains("evaluates to"),
            "{name}:\n{err}"
        );
    }
    // A huge parameter makes 3 * EI infinite.
    let err = check_fails(
        "huge_param",
        &planar("EI = { value = 20.0", "EI = { value = 1e308"),
        "non-finite",
        KW,
    );
    assert!(err.contains("`3 * EI`"), "{err}");
    // A tiny Ts passes the loader (with a warning) but its gains are infinite: refused by the
    // derivation, never emitted.
    let f = Scratch::new(
        "tiny_ts.toml",
        &planar("Ts = { value = 0.005", "Ts = { value = 1e-320"),
    );
    let (o, _) = flebot(&["codegen", "--spec", f.path()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        o.stdout.is_empty() && err.contains("not finite") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn integer_exponents_are_bounded() {
    let e = "elastic = '0.5 * kw * pow(w, 2)'";
    let at = "elastic = '";
    let err = check_fails(
        "pow_big",
        &planar(e, "elastic = '0.5 * kw * pow(w, 2147483647)'"),
        "limit",
        at,
    );
    assert!(err.contains("|n| must be at most 64"), "{err}");
    check_fails(
        "pow_65",
        &planar(e, "elastic = '0.5 * kw * pow(w, 2) + 0 * pow(w, -65)'"),
        "limit",
        at,
    );
    // A unit exponent beyond the limit, and dimensions that would overflow by nesting.
    check_fails(
        "unit_exp",
        &planar("unit = \"N*m^2\"", "unit = \"N*m^99999999999\""),
        "dimension",
        "N*m^9",
    );
}

#[test]
fn physically_meaningless_values_are_errors() {
    for (name, from, to) in [
        ("negative_mass", "m2 = { value = 2.0", "m2 = { value = -2.0"),
        (
            "zero_stiffness",
            "EI = { value = 20.0",
            "EI = { value = 0.0",
        ),
        ("zero_driver", "W1 = { value = 2.0", "W1 = { value = 0.0"),
        (
            "negative_inertia",
            "J1 = { value = 0.20",
            "J1 = { value = -0.20",
        ),
    ] {
        let text = planar(from, to);
        let err = check_fails(name, &text, "physical", to);
        assert!(err.contains("must be > 0"), "{name}:\n{err}");
    }
}

#[test]
fn spec_files_are_read_with_a_bound() {
    let (o, t) = flebot(&["check", "/dev/zero"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(t < Duration::from_secs(2), "took {t:?}");
    assert!(
        err.contains("error[limit]") && err.contains("larger than 4 MiB"),
        "{err}"
    );
}

#[test]
fn closed_and_full_output_streams_are_not_panics() {
    // A reader that closes the pipe after one byte: quiet exit, status 0.
    for args in [
        &["codegen"][..],
        &["audit"],
        &["eval", "--theta", "0.3,1.0,-1.2"],
    ] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_flebot"))
            .args(args)
            .current_dir(ROOT)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut one = [0u8; 1];
        child.stdout.as_mut().unwrap().read_exact(&mut one).unwrap();
        drop(child.stdout.take());
        let mut err = String::new();
        child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut err)
            .unwrap();
        let status = child.wait().unwrap();
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(status.code(), Some(0), "{args:?}: {status:?} {err}");
    }
    // A full device: an error naming it, status 1.
    let full = std::fs::File::options()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_flebot"))
        .args(["codegen"])
        .current_dir(ROOT)
        .stdout(full)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("cannot write to standard output") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn simulate_options_are_bounded_and_checked_before_the_run() {
    for args in [
        &["simulate", "--T", "0.5"][..],
        &["simulate", "--T", "1e9"],
        &["simulate", "--hold", "1e12"],
        &["simulate", "--substeps", "100000000"],
        &["simulate", "--gauge-filter-ms", "1e9"],
        &["simulate", "--out", "/proc/flebot-cannot-write-here"],
    ] {
        let (o, t) = flebot(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            t < Duration::from_secs(1),
            "{args:?} took {t:?}: checked after the run?"
        );
        assert!(
            err.contains(args[1]) && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn eval_never_prints_a_nan() {
    // The tip is finite only for |q1| >= 0.1 rad.
    let text = planar(
        "c1 = 'cos(q1)'",
        "c1 = 'cos(q1) * sqrt(q1 * q1 - 0.01) / sqrt(q1 * q1 - 0.0099)'",
    );
    let f = Scratch::new("sqrt_q1.toml", &text);
    let (o, _) = flebot(&["eval", "--spec", f.path(), "--theta", "0.5,0.2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (o, _) = flebot(&["eval", "--spec", f.path(), "--theta", "0.05,0.2", "--json"]);
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert_eq!(o.status.code(), Some(1), "{out}{err}");
    assert!(
        out.is_empty() && err.contains("not finite at this state") && err.contains("p"),
        "{err}"
    );
}

#[test]
fn rewrites_have_a_budget_not_exponential_time() {
    // sin(x)² → 1 − cos(x)² on a product of 24 squared sines whose cosines are atoms too (the
    // mass matrix of a tip at cos(cos(…cos(q1)…))) expands into 2²⁴ terms: before the rewrite
    // had a step budget, depth 16 took 8.8 s and depth 20 more than 100 s.
    let nested = (0..24).fold("q1".to_string(), |acc, _| format!("cos({acc})"));
    let text = planar("c1 = 'cos(q1)'", &format!("c1 = '{nested}'"));
    let f = Scratch::new("nested_cos.toml", &text);
    let (o, t) = flebot(&["codegen", "--spec", f.path()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(t < Duration::from_secs(10), "codegen took {t:?}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("pub fn mass_matrix"));
}
