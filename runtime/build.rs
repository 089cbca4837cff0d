//! Compiles the model specs into straight-line Rust in OUT_DIR. A bad spec fails the build with
//! the same file:line:column diagnostics as `flebot check`.
//!
//! Besides each spec as written, it compiles *variants*: a spec with some parameters set to
//! other values (the values are folded into the code, so a plant that carries a different
//! payload than its controller needs a model of its own). A variant is made by textual
//! substitution of each parameter's `value` in the spec text (at the span the loader reports),
//! then loaded, validated and generated like any spec, under its own model name.

use std::path::{Path, PathBuf};

/// Parameter overrides of a variant: (parameter, value).
type Overrides = &'static [(&'static str, f64)];

/// (spec, variant model name, parameter overrides).
const VARIANTS: &[(&str, &str, Overrides)] = &[
    ("flebot2", "flebot2_mp045", &[("mp", 0.45)]),
    ("flebot2", "flebot2_mp060", &[("mp", 0.60)]),
];

fn main() {
    let manifest = PathBuf::from(
        std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"),
    );
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let specs = manifest.join("..").join("model-spec");
    println!("cargo:rerun-if-changed=build.rs");
    let mut failed = false;
    let mut report = |what: &str, e: &dyn std::fmt::Display| {
        failed = true;
        println!("cargo:warning={what}:");
        for line in e.to_string().lines() {
            println!("cargo:warning={line}");
        }
        eprintln!("{what}:\n{e}");
    };
    for name in ["flebot2", "planar2"] {
        let spec = specs.join(format!("{name}.toml"));
        println!("cargo:rerun-if-changed={}", spec.display());
        let opts = codegen::EmitOptions {
            spec_path: format!("model-spec/{name}.toml"),
            ..Default::default()
        };
        if let Err(e) = codegen::compile_file(&spec, &out_dir.join(format!("{name}.rs")), opts) {
            report(name, &e);
        }
    }
    for (base, variant, overrides) in VARIANTS {
        if let Err(e) = compile_variant(&specs, &out_dir, base, variant, overrides) {
            report(variant, &e);
        }
    }
    if failed {
        std::process::exit(1);
    }
}

/// Substitute `overrides` into the text of spec `base`, and generate `OUT_DIR/{variant}.rs`
/// with model name `variant`.
fn compile_variant(
    specs: &Path,
    out_dir: &Path,
    base: &str,
    variant: &str,
    overrides: &[(&str, f64)],
) -> Result<(), String> {
    let path = specs.join(format!("{base}.toml"));
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let shown = format!("model-spec/{base}.toml");
    let spec = model_spec::load(&shown, &text).map_err(|e| e.to_string())?;
    let mut spans = Vec::new();
    for (param, value) in overrides {
        let p = spec
            .parameter(param)
            .ok_or_else(|| format!("{shown}: variant {variant}: no parameter `{param}`"))?;
        spans.push((p.value_span.start, p.value_span.end, *param, *value));
    }
    // Substitute from the end so that earlier spans stay valid.
    spans.sort_by_key(|s| std::cmp::Reverse(s.0));
    let mut edited = text.clone();
    for (start, end, _, value) in &spans {
        edited.replace_range(*start..*end, &format!("{value:?}"));
    }
    let what: Vec<String> = overrides
        .iter()
        .map(|(p, v)| format!("{p} = {v}"))
        .collect();
    let shown_variant = format!("{shown} with {}", what.join(", "));
    let mut spec = model_spec::load(&shown_variant, &edited).map_err(|e| e.to_string())?;
    for (param, value) in overrides {
        let got = spec.parameter(param).map(|p| p.value);
        if got != Some(*value) {
            return Err(format!(
                "{shown}: variant {variant}: substituting {param} = {value} gave {got:?}"
            ));
        }
    }
    spec.name = variant.to_string();
    let opts = codegen::EmitOptions {
        spec_path: shown_variant,
        ..Default::default()
    };
    let generated = codegen::generate(&spec, &opts).map_err(|e| e.to_string())?;
    codegen::write_if_changed(&out_dir.join(format!("{variant}.rs")), &generated.code)
        .map_err(|e| format!("{variant}.rs: {e}"))?;
    Ok(())
}
