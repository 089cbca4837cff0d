//! The model compiler: turns a validated `model_spec::Spec` into straight-line Rust.
//!
//! Pipeline: [`lower`] (spec expressions to the hash-consed [`ir`], parameters folded or kept
//! symbolic) → [`derive`] (p, J_θ, J_e, M, K22, g, h, R, gains, G, H, ē by symbolic
//! differentiation ([`diff`]), substitution e = 0 and structural-zero-aware LDLᵀ solves
//! ([`linalg`])) → [`emit`] (quote + prettyplease, deterministic, with an `@generated` header
//! stating the op counts). [`interp`] evaluates the same IR numerically: the reference for
//! tests, and the engine for specs that were not compiled in.
//!
//! It is not a general computer-algebra system: no simplification beyond folding, local
//! rewrites and hash-consing, and no control flow in generated code except pivot guards.

pub mod audit;
pub mod derive;
pub mod diff;
pub mod emit;
pub mod interp;
pub mod ir;
pub mod linalg;
pub mod lower;
pub mod printed;
pub mod trig;

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

pub use derive::{derive, Function, Input, Model, Options};
pub use emit::{EmitOptions, Settings};
pub use interp::{Interpreter, Program, Real};
pub use ir::{Graph, Id, OpCount};

/// The output of [`generate`].
#[derive(Clone, Debug)]
pub struct Generated {
    pub code: String,
    pub op_counts: BTreeMap<String, OpCount>,
    /// Nodes in the IR arena (everything derived, reachable or not).
    pub graph_nodes: usize,
    pub elapsed: Duration,
}

/// Why generation failed.
#[derive(Debug)]
pub enum Error {
    Spec(model_spec::SpecError),
    Derive(derive::DeriveError),
    Emit(emit::EmitError),
    Io(std::io::Error),
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Error::Spec(e) => write!(f, "{e}"),
            Error::Derive(e) => write!(f, "model: {e}"),
            Error::Emit(e) => write!(f, "emission: {e}"),
            Error::Io(e) => write!(f, "i/o: {e}"),
        }
    }
}
impl std::error::Error for Error {}

/// Derive and emit a spec. Pure: returns the text.
pub fn generate(spec: &model_spec::Spec, opts: &EmitOptions) -> Result<Generated, Error> {
    let t0 = Instant::now();
    let mut model = derive(spec, &Options::default()).map_err(Error::Derive)?;
    let (code, op_counts) = emit::emit(spec, &mut model, opts).map_err(Error::Emit)?;
    Ok(Generated {
        code,
        op_counts,
        graph_nodes: model.graph.len(),
        elapsed: t0.elapsed(),
    })
}

/// Write `contents` to `path` unless the file already holds exactly that (so that an
/// unchanged output does not trigger rebuilds). Writes through a temporary file and a rename,
/// so a reader never sees a half-written file. Returns whether it wrote.
pub fn write_if_changed(path: &Path, contents: &str) -> std::io::Result<bool> {
    if let Ok(old) = std::fs::read_to_string(path) {
        if old == contents {
            return Ok(false);
        }
    }
    let tmp = path.with_extension("rs.tmp");
    std::fs::write(&tmp, contents)?;
    std::fs::rename(&tmp, path)?;
    Ok(true)
}

/// Load a spec file, generate its module and write it to `out` if changed. Used by build
/// scripts: on failure the error's `Display` holds file:line:column diagnostics.
pub fn compile_file(
    spec_path: &Path,
    out: &Path,
    mut opts: EmitOptions,
) -> Result<Generated, Error> {
    let spec = model_spec::load_file(spec_path).map_err(Error::Spec)?;
    if opts.spec_path == "<spec>" {
        opts.spec_path = spec_path.display().to_string();
    }
    let generated = generate(&spec, &opts)?;
    write_if_changed(out, &generated.code).map_err(Error::Io)?;
    Ok(generated)
}
