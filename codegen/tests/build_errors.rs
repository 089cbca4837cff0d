//! What a build script sees: `compile_file` on a bad spec fails with `file:line:column`
//! diagnostics in its `Display` (build.rs prints exactly that), writes nothing, and
//! `write_if_changed` leaves an unchanged output alone and never leaves a temporary file.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, SystemTime};

use codegen::{compile_file, write_if_changed, EmitOptions, Error};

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
    let text = model_spec::PLANAR2_TOML;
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
    let out = dir.path().join("bad.rs");
    let err = match compile_file(&spec, &out, EmitOptions::default()) {
        Ok(_) => panic!("a bad spec compiled"),
        Err(e) => e,
    };
    assert!(matches!(err, Error::Spec(_)), "not a spec error: {err:?}");
    assert!(!out.exists(), "an output was written for a bad spec");
    assert_eq!(dir.files(), ["bad.toml"], "stray files");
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
    let out = dir.path().join("nope.rs");
    let err = compile_file(&spec, &out, EmitOptions::default()).unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains(&spec.display().to_string()), "{msg}");
    assert!(msg.contains("cannot read spec"), "{msg}");
    assert!(!out.exists());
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

#[test]
fn compile_file_does_not_rewrite_an_unchanged_output() {
    let dir = TempDir::new("compile");
    let spec = dir.path().join("planar2.toml");
    fs::write(&spec, model_spec::PLANAR2_TOML).unwrap();
    let out = dir.path().join("planar2.rs");
    let opts = || EmitOptions {
        spec_path: "model-spec/planar2.toml".into(),
        ..Default::default()
    };

    let first = compile_file(&spec, &out, opts()).unwrap();
    assert_eq!(fs::read_to_string(&out).unwrap(), first.code);
    assert!(first
        .code
        .starts_with("// @generated by flebot-codegen from model-spec/planar2.toml."));
    let old = set_old_mtime(&out);

    let second = compile_file(&spec, &out, opts()).unwrap();
    assert_eq!(second.code, first.code, "generation is not deterministic");
    assert_eq!(
        fs::metadata(&out).unwrap().modified().unwrap(),
        old,
        "output rewritten"
    );
    assert_eq!(dir.files(), ["planar2.rs", "planar2.toml"]);

    // Without a spec_path the header names the file it was given.
    let third = compile_file(&spec, &out, EmitOptions::default()).unwrap();
    assert!(third.code.starts_with(&format!(
        "// @generated by flebot-codegen from {}.",
        spec.display()
    )));
    assert_eq!(fs::read_to_string(&out).unwrap(), third.code);
    assert_eq!(dir.files(), ["planar2.rs", "planar2.toml"]);
}
