//! What a build script sees: `Config::compile_specs` on a bad spec fails with
//! `file:line:column` diagnostics in its `Display` and `Debug` (what a `build.rs` returning
//! the error prints), writes nothing, and `write_if_changed` leaves an unchanged output alone
//! and never leaves a temporary file. And the builder's settings: variants, the runtime path,
//! the header.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, SystemTime};

use flebot_codegen::{write_if_changed, Config, Error};

/// A fresh directory under the system temp dir, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        static N: AtomicUsize = AtomicUsize::new(0);
        let nanos = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .unwrap()
            .as_nanos();
        let dir = std::env::temp_dir().join(format!(
            "flebot-codegen-{tag}-{}-{nanos}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
    fn path(&self) -> &Path {
        &self.0
    }
    fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(&self.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

/// 1-based line and column (characters) of the first `needle` after `context`.
fn line_col(text: &str, context: &str, needle: &str) -> (usize, usize) {
    let c = text.find(context).expect("context in text");
    let off = c + text[c..].find(needle).expect("needle after context");
    let line = text[..off].matches('\n').count() + 1;
    let start = text[..off].rfind('\n').map_or(0, |i| i + 1);
    (line, text[start..off].chars().count() + 1)
}

fn edit(from: &str, to: &str) -> String {
    let text = include_str!("../../../models/planar2.toml");
    assert_eq!(
        text.matches(from).count(),
        1,
        "`{from}` once in planar2.toml"
    );
    text.replace(from, to)
}

fn set_old_mtime(path: &Path) -> SystemTime {
    let old = SystemTime::UNIX_EPOCH + Duration::from_secs(1_000_000_000);
    fs::File::options()
        .write(true)
        .open(path)
        .unwrap()
        .set_modified(old)
        .unwrap();
    assert_eq!(fs::metadata(path).unwrap().modified().unwrap(), old);
    old
}

/// Compile a bad spec and return the error's Display, after checking that nothing was written.
fn compile_bad(dir: &TempDir, text: &str) -> (PathBuf, String) {
    let spec = dir.path().join("bad.toml");
    fs::write(&spec, text).unwrap();
    let err = match Config::new().out_dir(dir.path()).compile_specs(&[&spec]) {
        Ok(()) => panic!("a bad spec compiled"),
        Err(e) => e,
    };
    assert!(matches!(err, Error::Spec(_)), "not a spec error: {err:?}");
    assert_eq!(
        dir.files(),
        ["bad.toml"],
        "an output or a stray file was written"
    );
    // `fn main() -> Result<(), flebot_codegen::Error>` in build.rs prints the Debug form.
    assert_eq!(format!("{err:?}"), err.to_string());
    (spec, err.to_string())
}

#[test]
fn unknown_symbol_is_reported_at_file_line_column() {
    let dir = TempDir::new("unknown-symbol");
    let text = edit("kw = '3 * EI / pow(L2, 3)'", "kw = '3 * EJ / pow(L2, 3)'");
    let (spec, msg) = compile_bad(&dir, &text);
    let (line, col) = line_col(&text, "kw = '", "EJ");
    let loc = format!("{}:{line}:{col}", spec.display());
    assert!(
        msg.contains(&format!(
            "{loc}: error[unknown-symbol]: unknown symbol `EJ`"
        )),
        "expected `{loc}: error[unknown-symbol]: unknown symbol `EJ`` in:\n{msg}"
    );
    // The source line and a caret under the symbol, like rustc.
    assert!(msg.contains("kw = '3 * EJ / pow(L2, 3)'"), "{msg}");
    assert!(msg.contains("did you mean `EI`?"), "{msg}");
    assert!(msg.trim_end().ends_with("1 error in spec"), "{msg}");
}

#[test]
fn wrong_shape_is_reported_at_file_line_column() {
    let dir = TempDir::new("shape");
    let text = edit("KP = [5.0, 5.0]", "KP = [5.0]");
    let (spec, msg) = compile_bad(&dir, &text);
    let (line, col) = line_col(&text, "KP = [5.0]", "[5.0]");
    let loc = format!("{}:{line}:{col}", spec.display());
    assert!(
        msg.contains(&format!(
            "{loc}: error[shape]: controller.KP has 1 entries, expected 2"
        )),
        "expected `{loc}: error[shape]: ...` in:\n{msg}"
    );
}

#[test]
fn toml_syntax_error_is_reported_at_file_line_column() {
    let dir = TempDir::new("toml");
    let text = edit("name = \"planar2\"", "name = \"planar2");
    let (spec, msg) = compile_bad(&dir, &text);
    let (line, _) = line_col(&text, "name = \"planar2", "name");
    let prefix = format!("{}:{line}:", spec.display());
    let first = msg.lines().next().unwrap();
    assert!(
        first.starts_with(&prefix),
        "expected `{prefix}<column>: ...`, got:\n{msg}"
    );
    let rest = &first[prefix.len()..];
    let (col, tail) = rest.split_once(':').unwrap();
    assert!(col.parse::<usize>().is_ok(), "column `{col}` in:\n{msg}");
    assert!(tail.starts_with(" error[toml-syntax]: TOML:"), "{msg}");
}

#[test]
fn missing_spec_file_is_an_error_naming_the_file() {
    let dir = TempDir::new("missing");
    let spec = dir.path().join("nope.toml");
    let err = Config::new()
        .out_dir(dir.path())
        .compile_specs(&[&spec])
        .unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains(&spec.display().to_string()), "{msg}");
    assert!(msg.contains("cannot read spec"), "{msg}");
    assert!(dir.files().is_empty());
}

#[test]
fn write_if_changed_skips_an_unchanged_file_and_leaves_no_tmp() {
    let dir = TempDir::new("write");
    let out = dir.path().join("out.rs");

    assert!(
        write_if_changed(&out, "fn a() {}\n").unwrap(),
        "first write"
    );
    assert_eq!(fs::read_to_string(&out).unwrap(), "fn a() {}\n");
    assert_eq!(dir.files(), ["out.rs"]);

    let old = set_old_mtime(&out);
    assert!(
        !write_if_changed(&out, "fn a() {}\n").unwrap(),
        "rewrote an unchanged file"
    );
    assert_eq!(
        fs::metadata(&out).unwrap().modified().unwrap(),
        old,
        "mtime changed"
    );
    assert_eq!(dir.files(), ["out.rs"]);

    assert!(
        write_if_changed(&out, "fn b() {}\n").unwrap(),
        "did not write a change"
    );
    assert_eq!(fs::read_to_string(&out).unwrap(), "fn b() {}\n");
    assert_ne!(fs::metadata(&out).unwrap().modified().unwrap(), old);
    assert_eq!(dir.files(), ["out.rs"], "a temporary file was left behind");
}

/// Compile `text` (written as `dir/arm.toml`) with `config` into `dir`.
fn compile_with(dir: &TempDir, config: &mut Config, text: &str) -> Result<(), Error> {
    let spec = dir.path().join("arm.toml");
    fs::write(&spec, text).unwrap();
    config.out_dir(dir.path()).compile_specs(&[&spec])
}

#[test]
fn compile_specs_does_not_rewrite_an_unchanged_output() {
    let dir = TempDir::new("compile");
    let spec = dir.path().join("planar2.toml");
    fs::write(&spec, include_str!("../../../models/planar2.toml")).unwrap();
    let out = dir.path().join("planar2.rs");
    let compile = || Config::new().out_dir(dir.path()).compile_specs(&[&spec]);

    compile().unwrap();
    let first = fs::read_to_string(&out).unwrap();
    // The header names the spec as it was given.
    assert!(first.starts_with(&format!(
        "// @generated by flebot-codegen from {}.",
        spec.display()
    )));
    let old = set_old_mtime(&out);

    compile().unwrap();
    assert_eq!(
        fs::read_to_string(&out).unwrap(),
        first,
        "generation is not deterministic"
    );
    assert_eq!(
        fs::metadata(&out).unwrap().modified().unwrap(),
        old,
        "output rewritten"
    );
    assert_eq!(dir.files(), ["planar2.rs", "planar2.toml"]);
}

#[test]
fn compile_spec_writes_to_out_dir_or_says_it_is_unset() {
    // Outside a build script OUT_DIR is not set (this test binary's package has no build.rs).
    if std::env::var_os("OUT_DIR").is_none() {
        let err = flebot_codegen::compile_spec("planar2.toml").unwrap_err();
        assert!(matches!(err, Error::Config(_)), "{err}");
        assert!(err.to_string().contains("OUT_DIR is not set"), "{err}");
    }
}

#[test]
fn generated_code_names_the_runtime_only_through_its_path() {
    let dir = TempDir::new("runtime-path");
    let text = include_str!("../../../models/planar2.toml");
    compile_with(&dir, Config::new().runtime_path("::my_rt"), text).unwrap();
    let code = fs::read_to_string(dir.path().join("planar2.rs")).unwrap();
    // The runtime path is named once, by the one `use` of the wrapping module.
    assert_eq!(
        code.matches("::my_rt").count(),
        1,
        "the runtime path named once"
    );
    assert!(code.contains("use ::my_rt as rt;"));
    assert!(
        code.contains("rt::nalgebra::SVector"),
        "nalgebra not through the runtime"
    );
    assert!(code.contains("rt::math::sin") || code.contains("rt::math::cos"));
    assert!(code.contains("impl rt::ArmModel<2, 1> for Model"));
    assert!(code.contains("impl rt::ControlModel<2, 1> for Model"));
    assert!(!code.contains("flebot_runtime"), "the default path leaked");
    assert!(
        !code.contains("crate::"),
        "a crate-relative path in generated code"
    );
    // Every path the code names outside itself starts with the runtime path's alias `rt` (or
    // is core's Option/Result/Some/None/Ok/Err, which need no path, or the wrapping module).
    let code_lines = code.lines().filter(|l| {
        let l = l.trim_start();
        // Comments, the allow attribute (on one line or spread over several) and the `use`s.
        !(l.starts_with("//")
            || l.starts_with("#![allow(")
            || l.starts_with("clippy::")
            || l.starts_with("use ::my_rt as rt;")
            || l.starts_with("pub use self::generated::*;"))
    });
    for line in code_lines {
        // Each maximal run of path characters that holds `::` and does not continue a path
        // past generic arguments (`SVector::<f64, 1>::zeros`).
        let is_path_char = |c: char| c.is_alphanumeric() || c == '_' || c == ':';
        let mut rest = line;
        let mut prev = ' ';
        while let Some(start) = rest.find(is_path_char) {
            let before = rest[..start].chars().last().unwrap_or(prev);
            let len = rest[start..]
                .find(|c: char| !is_path_char(c))
                .unwrap_or(rest.len() - start);
            let token = &rest[start..start + len];
            if token.contains("::") && before != '>' {
                assert!(
                    token.starts_with("rt::") || token.starts_with("Self::"),
                    "a path not under the runtime path: `{token}` in `{line}`"
                );
            }
            prev = token.chars().last().unwrap_or(prev);
            rest = &rest[start + len..];
        }
    }
    // An invalid runtime path is a configuration error, not generated code that fails later.
    let err = compile_with(&dir, Config::new().runtime_path("not a path"), text).unwrap_err();
    assert!(
        err.to_string().contains("invalid Rust path `not a path`"),
        "{err}"
    );
}

#[test]
fn variants_replace_parameter_values_and_name_the_module() {
    let dir = TempDir::new("variant");
    let text = include_str!("../../../models/planar2.toml");
    compile_with(
        &dir,
        Config::new().variant("planar2_heavy", &[("m2", 0.9)]),
        text,
    )
    .unwrap();
    assert_eq!(dir.files(), ["arm.toml", "planar2.rs", "planar2_heavy.rs"]);
    let heavy = fs::read_to_string(dir.path().join("planar2_heavy.rs")).unwrap();
    assert!(heavy.contains("pub const NAME: &str = \"planar2_heavy\";"));
    assert!(
        heavy.contains("(\"m2\", 0.9, \"kg\")"),
        "the parameter table keeps the new value"
    );
    let base = fs::read_to_string(dir.path().join("planar2.rs")).unwrap();
    assert_ne!(
        base.split_once('\n').unwrap().1,
        heavy.split_once('\n').unwrap().1
    );

    // What can be wrong with a variant, each named.
    let cases: [(&str, (&str, f64), &str); 4] = [
        ("v", ("nope", 1.0), "has no parameter `nope`"),
        ("v", ("m2", f64::NAN), "m2 = NaN is not finite"),
        (
            "not-an-ident",
            ("m2", 1.0),
            "`not-an-ident` is not a Rust identifier",
        ),
        ("fn", ("m2", 1.0), "`fn` is not a Rust identifier"),
    ];
    for (name, over, want) in cases {
        let d = TempDir::new("variant-bad");
        let err = compile_with(&d, Config::new().variant(name, &[over]), text).unwrap_err();
        assert!(matches!(err, Error::Config(_)), "{err}");
        assert!(
            err.to_string().contains(want),
            "expected `{want}` in `{err}`"
        );
        assert_eq!(d.files(), ["arm.toml"], "a bad variant wrote output");
    }
    // Variants with two specs are ambiguous.
    let err = Config::new()
        .variant("v", &[("m2", 1.0)])
        .out_dir(dir.path())
        .compile_specs(&["a.toml", "b.toml"])
        .unwrap_err();
    assert!(err.to_string().contains("in a call of its own"), "{err}");
}

#[test]
fn the_header_is_one_comment_line_whatever_the_path() {
    let spec = flebot_model_spec::load("x", include_str!("../../../models/planar2.toml")).unwrap();
    let evil = "arm.toml\npub fn injected() {}\r\n//";
    let code = flebot_codegen::generate(&spec, evil).unwrap().code;
    let first = code.lines().next().unwrap();
    assert!(first.starts_with(
        "// @generated by flebot-codegen from arm.toml\\npub fn injected() {}\\r\\n//."
    ));
    assert!(
        !code.lines().any(|l| l.starts_with("pub fn injected")),
        "the path injected code"
    );
}
