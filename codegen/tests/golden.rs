//! Golden files of the generated code, in the style of prost's checked-in output: the module
//! each small spec generates with the default [`flebot_codegen::Config`] (what a one-line
//! build script writes) is checked in under `tests/golden/`, and this test fails when
//! emission gives anything else, with a unified diff excerpt. A change to emission is therefore
//! a diff of these files in review. `tests/golden_compiled.rs` compiles them.
//!
//! To accept a change, re-bless and review the diff of `codegen/tests/golden/`:
//! `FLEBOT_BLESS=1 cargo test -p flebot-codegen --test golden`.

use std::path::{Path, PathBuf};

/// (module, spec file relative to the workspace root). The module is the spec's model name.
const CASES: [(&str, &str); 3] = [
    ("planar2", "models/planar2.toml"),
    ("twoflex", "examples/own-arm/arm.toml"),
    ("flebot2", "models/flebot2.toml"),
];

/// The command that re-blesses the files.
const BLESS: &str = "FLEBOT_BLESS=1 cargo test -p flebot-codegen --test golden";

/// Most lines of diff shown per file.
const EXCERPT_LINES: usize = 60;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("codegen/ is in the workspace")
        .to_path_buf()
}

fn golden_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

/// The module `spec` generates, the spec named by its path relative to the workspace root
/// (in the header and in the comments), so that the text does not depend on where the
/// checkout is.
fn generate(name: &str, spec: &str) -> String {
    let path = workspace().join(spec);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let loaded = flebot_model_spec::load(spec, &text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        loaded.name, name,
        "{spec}: the golden module is the model's name"
    );
    flebot_codegen::Config::new()
        .generate(&loaded, spec)
        .unwrap_or_else(|e| panic!("{spec}: {e}"))
        .code
}

/// The files under `golden/`, sorted.
fn golden_files() -> Vec<String> {
    let mut files: Vec<String> = std::fs::read_dir(golden_dir())
        .map(|d| {
            d.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    files.sort();
    files
}

fn blessing() -> bool {
    std::env::var_os("FLEBOT_BLESS").is_some_and(|v| !v.is_empty() && v != "0")
}

/// A unified diff of `old` (the golden file) against `new` (what emission gives), cut to
/// [`EXCERPT_LINES`] lines.
fn excerpt(file: &str, old: &str, new: &str) -> String {
    let diff = similar::TextDiff::from_lines(old, new);
    let text = diff
        .unified_diff()
        .context_radius(2)
        .header(&format!("golden/{file}"), "generated")
        .to_string();
    let lines: Vec<&str> = text.lines().collect();
    let mut out = lines[..lines.len().min(EXCERPT_LINES)].join("\n");
    if lines.len() > EXCERPT_LINES {
        out.push_str(&format!(
            "\n... {} more lines of diff",
            lines.len() - EXCERPT_LINES
        ));
    }
    out
}

#[test]
fn generated_code_is_the_golden_files() {
    let bless = blessing();
    let mut failures = Vec::new();
    for (name, spec) in CASES {
        let code = generate(name, spec);
        let file = format!("{name}.rs");
        let path = golden_dir().join(&file);
        if bless {
            std::fs::create_dir_all(golden_dir()).unwrap();
            flebot_codegen::write_if_changed(&path, &code)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            continue;
        }
        match std::fs::read_to_string(&path) {
            Ok(old) if old == code => {}
            Ok(old) => failures.push(format!(
                "{spec}: the generated code is not tests/golden/{file}:\n{}",
                excerpt(&file, &old, &code)
            )),
            Err(e) => failures.push(format!("tests/golden/{file}: {e}")),
        }
    }
    if bless {
        for stale in golden_files()
            .into_iter()
            .filter(|f| !CASES.iter().any(|(n, _)| *f == format!("{n}.rs")))
        {
            std::fs::remove_file(golden_dir().join(stale)).unwrap();
        }
    }
    assert!(
        failures.is_empty(),
        "{}\n\nIf the change is intended, re-bless and review the diff of codegen/tests/golden/:\n    {BLESS}",
        failures.join("\n\n")
    );
}

/// Every file under `golden/` is a case (a case removed leaves no stale file behind).
#[test]
fn golden_directory_holds_the_cases_only() {
    if blessing() {
        return; // the blessing writes them, and removes the others
    }
    let files = golden_files();
    let mut expected: Vec<String> = CASES.iter().map(|(n, _)| format!("{n}.rs")).collect();
    expected.sort();
    assert_eq!(
        files, expected,
        "files of codegen/tests/golden/ vs the cases of golden.rs"
    );
}

/// The excerpt shows what changed, where, and no more than its bound.
#[test]
fn a_difference_is_shown_as_a_short_unified_diff() {
    let old: String = (0..200).map(|i| format!("let t_{i} = {i}.0;\n")).collect();
    let new = old.replace("let t_7 = 7.0;", "let t_7 = 8.0;");
    let x = excerpt("m.rs", &old, &new);
    assert!(
        x.starts_with("--- golden/m.rs\n+++ generated\n@@ -6,5 +6,5 @@"),
        "{x}"
    );
    assert!(x.contains("\n-let t_7 = 7.0;\n+let t_7 = 8.0;\n"), "{x}");
    let all: String = old.replace(".0;", ".5;");
    let long = excerpt("m.rs", &old, &all);
    assert_eq!(long.lines().count(), EXCERPT_LINES + 1, "{long}");
    assert!(long.ends_with("more lines of diff"), "{long}");
}
