//! The model compiler: turns a validated `flebot_model_spec::Spec` into straight-line Rust.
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

pub mod budget;
pub mod comments;
pub mod derive;
pub mod diff;
pub mod emit;
mod error;
pub mod experiment;
pub mod interp;
pub mod ir;
pub mod linalg;
pub mod lower;
mod meter;
mod pose;
mod pose_tick;
pub mod recursive;
pub mod spatial;
pub mod trig;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

pub use derive::{derive, Function, Input, Model, Options};
pub use emit::Settings;
pub use flebot_model_spec::{DynamicsPath, ForwardMethod};
pub use interp::{Interpreter, Program, Real};
pub use ir::{Graph, Id, OpCount};

/// The default path of the runtime crate in generated code.
pub const DEFAULT_RUNTIME_PATH: &str = "::flebot_runtime";

/// The output of [`generate`] and [`Config::generate`].
#[derive(Clone, Debug)]
pub struct Generated {
    pub code: String,
    pub op_counts: BTreeMap<String, OpCount>,
    /// Nodes in the IR arena (everything derived, reachable or not).
    pub graph_nodes: usize,
    pub elapsed: Duration,
}

/// Why generation failed. `Display` (and `Debug`, so that a build script's
/// `fn main() -> Result<(), Box<dyn Error>>` shows it readably) gives the diagnostics with
/// file:line:column, as `flebot check` does.
pub enum Error {
    /// The spec does not load or validate.
    Spec(flebot_model_spec::SpecError),
    /// The derivation failed (e.g. a mass matrix singular at every configuration).
    Derive(derive::DeriveError),
    /// Emission failed.
    Emit(emit::EmitError),
    /// The model is too large for the derivation's or the emission's budget ([`budget`]).
    Budget(budget::BudgetError),
    /// A [`Config`] setting is wrong (a variant names no parameter, `OUT_DIR` unset, …).
    Config(String),
    /// Reading a spec or writing a module failed.
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Error::Spec(e) => write!(f, "{e}"),
            Error::Derive(e) => write!(f, "model: {e}"),
            Error::Emit(e) => write!(f, "emission: {e}"),
            Error::Budget(e) => write!(f, "model: {e}"),
            Error::Config(e) => write!(f, "flebot-codegen configuration: {e}"),
            Error::Io { path, source } => write!(f, "{}: {source}", path.display()),
        }
    }
}
impl std::fmt::Debug for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{self}")
    }
}
impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            Error::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// A spec with some parameter values replaced, under a model name of its own.
#[derive(Clone, Debug)]
struct Variant {
    name: String,
    overrides: Vec<(String, f64)>,
    /// The variant's own run-time parameters (None: the configuration's).
    runtime: Option<Vec<String>>,
}

/// The build-script API, in the style of `prost-build`: a builder of how specs become Rust
/// modules in `OUT_DIR`.
///
/// ```no_run
/// // build.rs
/// fn main() -> Result<(), flebot_codegen::Error> {
///     flebot_codegen::Config::new()
///         .variant("arm_heavy", &[("m_payload", 0.8)])
///         .compile_specs(&["arm.toml"])
/// }
/// ```
#[derive(Clone, Debug)]
pub struct Config {
    out_dir: Option<PathBuf>,
    runtime_path: String,
    model_trait: bool,
    variants: Vec<Variant>,
    /// None: the spec's `runtime = true` parameters.
    runtime: Option<Vec<String>>,
    /// None: the spec's `chain.dynamics` (recursive wherever it applies).
    dynamics: Option<flebot_model_spec::DynamicsPath>,
    /// None: the spec's `chain.forward_dynamics` (the LDLᵀ of the recursive M).
    forward: Option<flebot_model_spec::ForwardMethod>,
    /// The derivation's and emission's limits ([`budget`]).
    budget: budget::Budget,
}

impl Default for Config {
    fn default() -> Self {
        Config::new()
    }
}

impl Config {
    /// Modules into `$OUT_DIR`, referring to the runtime as `::flebot_runtime`, with the
    /// `ArmModel` impl, no variants.
    pub fn new() -> Self {
        Config {
            out_dir: None,
            runtime_path: DEFAULT_RUNTIME_PATH.to_string(),
            model_trait: true,
            variants: Vec::new(),
            runtime: None,
            dynamics: None,
            forward: None,
            budget: budget::Budget::default(),
        }
    }

    /// The work and memory limits of each spec's derivation and emission (default:
    /// [`budget::Budget::default`]); past one, generation ends in [`Error::Budget`].
    pub fn budget(&mut self, budget: budget::Budget) -> &mut Self {
        self.budget = budget;
        self
    }

    /// Derive the dynamics of every `[chain]` spec this way, whatever its `chain.dynamics`
    /// says (e.g. `Lagrange` for a reference module beside the recursive one; a spec the
    /// recursion does not apply to fails with `Recursive`). Specs without a chain are
    /// Lagrangian whatever this says.
    pub fn dynamics(&mut self, path: flebot_model_spec::DynamicsPath) -> &mut Self {
        self.dynamics = Some(path);
        self
    }

    /// Compute the forward dynamics of every spec on the recursive path this way, whatever
    /// its `chain.forward_dynamics` says (the Lagrangian path always uses the LDLᵀ).
    pub fn forward_dynamics(&mut self, method: flebot_model_spec::ForwardMethod) -> &mut Self {
        self.forward = Some(method);
        self
    }

    /// Keep exactly these parameters as run-time data (fields of the generated `Params`,
    /// set with `set_params`) and fold every other one, whatever the spec's `runtime = true`
    /// says; `&[]` folds them all. Without this call the spec's flags decide. A parameter
    /// that feeds a compile-time setting (the drivers' Ψ and Ω, `Ts`, the poles) cannot be a
    /// run-time one: generation says which.
    pub fn runtime_parameters(&mut self, names: &[&str]) -> &mut Self {
        self.runtime = Some(names.iter().map(|n| n.to_string()).collect());
        self
    }

    /// Also compile each spec as the module `name` with its own set of run-time parameters
    /// (as [`Config::runtime_parameters`]) and the spec's values: e.g. a fully folded module
    /// beside one with the payload at run time.
    pub fn runtime_variant(&mut self, name: impl Into<String>, runtime: &[&str]) -> &mut Self {
        self.variants.push(Variant {
            name: name.into(),
            overrides: Vec::new(),
            runtime: Some(runtime.iter().map(|n| n.to_string()).collect()),
        });
        self
    }

    /// The derivation options for `spec`: its run-time parameters, checked to exist.
    fn derive_options(
        spec: &flebot_model_spec::Spec,
        runtime: Option<&Vec<String>>,
    ) -> Result<Options, Error> {
        let names: BTreeSet<String> = match runtime {
            Some(list) => list.iter().cloned().collect(),
            None => spec
                .parameters
                .iter()
                .filter(|p| p.runtime)
                .map(|p| p.name.clone())
                .collect(),
        };
        for n in &names {
            if !spec.parameters.iter().any(|p| &p.name == n) {
                return Err(Error::Config(format!(
                    "run-time parameter `{n}`: {} has no such parameter",
                    spec.name
                )));
            }
        }
        Ok(Options { symbolic: names })
    }

    /// Write the modules here instead of `$OUT_DIR`.
    pub fn out_dir(&mut self, dir: impl Into<PathBuf>) -> &mut Self {
        self.out_dir = Some(dir.into());
        self
    }

    /// The path by which generated code names the runtime crate (default
    /// `::flebot_runtime`; e.g. `::my_runtime` when it is renamed in `Cargo.toml`, or
    /// `::flebot_contract`). The path must provide the contract's items (`flebot_contract`,
    /// which the runtime re-exports): `math`, `Singular`, `ArmModel`, `ControlModel`,
    /// `ControlTerms`, `ControlInput`, `ControlOutput`, `Drivers`, `ParamInfo`, `ParamError`
    /// and `nalgebra`. A relative path (`self::…`, `super::…`) is relative to the module that
    /// includes the generated file.
    pub fn runtime_path(&mut self, path: impl Into<String>) -> &mut Self {
        self.runtime_path = path.into();
        self
    }

    /// Whether to emit the contract's trait impls, `ArmModel` and `ControlModel` (default
    /// true). Without them the module needs of the runtime path only `math`, `Singular`,
    /// `ParamInfo`, `ParamError`, `ControlInput` and `nalgebra`.
    pub fn model_trait(&mut self, on: bool) -> &mut Self {
        self.model_trait = on;
        self
    }

    /// Also compile each spec with these parameters set to these values, as the module
    /// `name` (`$OUT_DIR/<name>.rs`). Parameters are folded into the code, so a model with
    /// another payload is another module. It is an error if the spec has no such parameter,
    /// a value is not finite, or `name` is not a Rust identifier; with variants,
    /// [`Config::compile_specs`] takes one spec.
    pub fn variant(&mut self, name: impl Into<String>, overrides: &[(&str, f64)]) -> &mut Self {
        self.variants.push(Variant {
            name: name.into(),
            overrides: overrides.iter().map(|(p, v)| (p.to_string(), *v)).collect(),
            runtime: None,
        });
        self
    }

    fn emit_options(&self, origin: &str) -> Result<emit::EmitOptions, Error> {
        Ok(emit::EmitOptions {
            runtime: emit::parse_path(&self.runtime_path).map_err(Error::Emit)?,
            model_trait: self.model_trait,
            origin: origin.to_string(),
        })
    }

    /// Derive and emit one loaded spec. Pure: returns the text. `origin` names where the
    /// spec came from in the module's header.
    pub fn generate(
        &self,
        spec: &flebot_model_spec::Spec,
        origin: &str,
    ) -> Result<Generated, Error> {
        self.generate_with(spec, origin, self.runtime.as_ref())
    }

    fn generate_with(
        &self,
        spec: &flebot_model_spec::Spec,
        origin: &str,
        runtime: Option<&Vec<String>>,
    ) -> Result<Generated, Error> {
        let t0 = Instant::now();
        let opts = Self::derive_options(spec, runtime)?;
        let forced;
        let spec = match (self.dynamics, self.forward, &spec.chain) {
            (None, None, _) | (_, _, None) => spec,
            (path, forward, Some(_)) => {
                let mut s = spec.clone();
                if let Some(c) = s.chain.as_mut() {
                    c.dynamics = path.or(c.dynamics);
                    c.forward = forward.or(c.forward);
                }
                forced = s;
                &forced
            }
        };
        let model = budget::derive(spec, &opts, self.budget).map_err(|f| match f {
            budget::Failure::Derive(e) => Error::Derive(e),
            budget::Failure::Budget(e) => Error::Budget(e),
        })?;
        budget::check_emission(spec, &model, self.budget).map_err(Error::Budget)?;
        let (code, op_counts) = self.emit(&model, origin)?;
        Ok(Generated {
            code,
            op_counts,
            graph_nodes: model.graph.len(),
            elapsed: t0.elapsed(),
        })
    }

    /// Emit an already derived model (e.g. one derived with [`Options`] of its own): the
    /// module's text and each function's op count. Emission reads the derived model alone.
    pub fn emit(
        &self,
        model: &Model,
        origin: &str,
    ) -> Result<(String, BTreeMap<String, OpCount>), Error> {
        let opts = self.emit_options(origin)?;
        emit::emit(model, &opts).map_err(Error::Emit)
    }

    /// The spec with a variant's overrides applied, or a [`Error::Config`] naming what is
    /// wrong.
    fn apply_variant(
        spec: &flebot_model_spec::Spec,
        origin: &str,
        v: &Variant,
    ) -> Result<flebot_model_spec::Spec, Error> {
        if syn::parse_str::<proc_macro2::Ident>(&v.name).is_err() {
            return Err(Error::Config(format!(
                "variant name `{}` is not a Rust identifier (it names the generated module)",
                v.name
            )));
        }
        let mut out = spec.clone();
        out.name = v.name.clone();
        for (param, value) in &v.overrides {
            let Some(p) = out.parameters.iter_mut().find(|p| &p.name == param) else {
                return Err(Error::Config(format!(
                    "variant `{}`: {origin} has no parameter `{param}`",
                    v.name
                )));
            };
            if !value.is_finite() {
                return Err(Error::Config(format!(
                    "variant `{}`: {param} = {value} is not finite",
                    v.name
                )));
            }
            p.value = *value;
        }
        Ok(out)
    }

    /// For each spec: load and validate it, derive, emit `<out_dir>/<model name>.rs` (and
    /// one module per variant) if changed, and print `cargo:rerun-if-changed` for it. On
    /// failure the diagnostics (file:line:column, as `flebot check`) are also printed as
    /// `cargo:warning` lines, so that cargo shows them, and the first error is returned.
    pub fn compile_specs(&self, specs: &[impl AsRef<Path>]) -> Result<(), Error> {
        if !self.variants.is_empty() && specs.len() != 1 {
            return Err(cargo_warn(Error::Config(format!(
                "{} variants given for {} specs: compile a spec with variants in a call of its own",
                self.variants.len(),
                specs.len()
            ))));
        }
        let out_dir = match &self.out_dir {
            Some(d) => d.clone(),
            None => std::env::var_os("OUT_DIR")
                .map(PathBuf::from)
                .ok_or_else(|| {
                    cargo_warn(Error::Config(
                        "OUT_DIR is not set: call from a build script, or set Config::out_dir"
                            .into(),
                    ))
                })?,
        };
        for path in specs {
            let path = path.as_ref();
            println!("cargo:rerun-if-changed={}", path.display());
            self.compile_one(path, &out_dir).map_err(cargo_warn)?;
        }
        Ok(())
    }

    fn compile_one(&self, path: &Path, out_dir: &Path) -> Result<(), Error> {
        let spec = flebot_model_spec::load_file(path).map_err(Error::Spec)?;
        let origin = path.display().to_string();
        let mut models = vec![(spec.clone(), origin.clone(), self.runtime.clone())];
        for v in &self.variants {
            let mut what: Vec<String> = v
                .overrides
                .iter()
                .map(|(p, x)| format!("{p} = {x:?}"))
                .collect();
            if let Some(r) = &v.runtime {
                what.push(format!("run-time parameters [{}]", r.join(", ")));
            }
            models.push((
                Self::apply_variant(&spec, &origin, v)?,
                format!("{origin} with {}", what.join(", ")),
                v.runtime.clone().or_else(|| self.runtime.clone()),
            ));
        }
        for (spec, origin, runtime) in &models {
            let g = self.generate_with(spec, origin, runtime.as_ref())?;
            let out = out_dir.join(format!("{}.rs", spec.name));
            write_if_changed(&out, &g.code).map_err(|source| Error::Io { path: out, source })?;
        }
        Ok(())
    }
}

/// Print `e` as `cargo:warning` lines (one per line of its text) and pass it on.
fn cargo_warn(e: Error) -> Error {
    for line in e.to_string().lines() {
        println!("cargo:warning={line}");
    }
    e
}

/// Compile one spec into `$OUT_DIR/<model name>.rs` with the default [`Config`]: the
/// one-line build script, `flebot_codegen::compile_spec("arm.toml")`.
pub fn compile_spec(path: impl AsRef<Path>) -> Result<(), Error> {
    Config::new().compile_specs(&[path.as_ref()])
}

/// Derive and emit a spec with the default [`Config`]. Pure: returns the text.
pub fn generate(spec: &flebot_model_spec::Spec, origin: &str) -> Result<Generated, Error> {
    Config::new().generate(spec, origin)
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
