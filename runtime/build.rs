//! Compiles the model specs into straight-line Rust in OUT_DIR. A bad spec fails the build with
//! the same file:line:column diagnostics as `flebot check`.

use std::path::PathBuf;

fn main() {
    let manifest = PathBuf::from(
        std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"),
    );
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    let specs = manifest.join("..").join("model-spec");
    println!("cargo:rerun-if-changed=build.rs");
    let mut failed = false;
    for name in ["flebot2", "planar2"] {
        let spec = specs.join(format!("{name}.toml"));
        println!("cargo:rerun-if-changed={}", spec.display());
        let opts = codegen::EmitOptions {
            spec_path: format!("model-spec/{name}.toml"),
            ..Default::default()
        };
        match codegen::compile_file(&spec, &out_dir.join(format!("{name}.rs")), opts) {
            Ok(_) => {}
            Err(e) => {
                failed = true;
                for line in e.to_string().lines() {
                    println!("cargo:warning={line}");
                }
                eprintln!("{e}");
            }
        }
    }
    if failed {
        std::process::exit(1);
    }
}
