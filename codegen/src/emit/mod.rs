//! Emission of straight-line Rust with `quote`, formatted by `prettyplease`, from what
//! [`derive`](crate::derive) produced (the [`Model`] alone: no second lowering of the spec).
//! Pure: it returns text; writing is [`crate::write_if_changed`]'s job.
//!
//! The module it writes is one wrapping module, `generated`, with one `#![allow(…)]` and one
//! `use` of the runtime path (`rt`), re-exported whole (`pub use self::generated::*;`), so
//! that a user's `pub mod arm { include_model!("arm"); }` has `arm::Model`. Its parts:
//! [`body`] (the functions' straight-line bodies, with section comments naming the derived
//! quantities), [`methods`] (the methods of `Model` made of them), [`hoist`] (what is computed once per parameter set), [`items`] (constants,
//! `Params`, `Model`) and [`traits`] (the contract's trait impls).

mod body;
mod hoist;
mod items;
mod methods;
mod traits;

use std::collections::BTreeMap;

use proc_macro2::{Literal, TokenStream};
use quote::{format_ident, quote};

use crate::derive::Model;
use crate::ir::{Id, OpCount};

pub use body::MAX_LETS;
pub(crate) use hoist::{plan_hoist, runtime_params, Hoist};

/// What emission needs besides the model: where the runtime is, whether to implement its
/// model trait, and where the spec came from. Built by [`crate::Config`]; crate-private so
/// that the public surface is the builder.
#[derive(Debug)]
pub(crate) struct EmitOptions {
    /// Path of the runtime crate (`::flebot_runtime`) or of the contract
    /// (`::flebot_contract`), brought into the generated module as `rt`. The generated code
    /// names `rt::math` (`sin`, `cos`, `tan`, `sqrt`, `exp`, `ln`, `powi`), `rt::Singular`,
    /// `rt::ArmModel`, `rt::ControlModel`, `rt::ControlTerms`, `rt::ControlInput`,
    /// `rt::ControlOutput`, `rt::Drivers`, `rt::ParamInfo`, `rt::ParamError` and
    /// `rt::nalgebra`, and nothing else: the contract's items.
    pub runtime: syn::Path,
    /// Emit `struct Model` and its `rt::ArmModel` and `rt::ControlModel` impls.
    pub model_trait: bool,
    /// Where the spec came from, for the header (escaped there: one line, printable).
    pub origin: String,
}

#[derive(Clone, Debug, PartialEq)]
pub struct EmitError(pub String);

impl std::fmt::Display for EmitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}
impl std::error::Error for EmitError {}

/// Parse a Rust path (`::flebot_runtime`, `crate::rt`).
pub(crate) fn parse_path(s: &str) -> Result<syn::Path, EmitError> {
    syn::parse_str(s).map_err(|e| EmitError(format!("invalid Rust path `{s}`: {e}")))
}

/// `rt::name`: an item of the runtime path, which the module brings in as `rt`.
fn rt(name: &str) -> TokenStream {
    let name = format_ident!("{}", name);
    quote!(rt::#name)
}

/// The runtime path as seen from inside the wrapping module: one level deeper than where the
/// module is included, so a relative path (`self::…`, `super::…`) gains a `super`.
fn runtime_use_path(opts: &EmitOptions) -> TokenStream {
    let p = &opts.runtime;
    let relative = p.leading_colon.is_none()
        && p.segments
            .first()
            .is_some_and(|s| s.ident == "self" || s.ident == "super");
    if !relative {
        return quote!(#p);
    }
    let rest = p.segments.iter().skip(usize::from(
        p.segments.first().is_some_and(|s| s.ident == "self"),
    ));
    quote!(super #(:: #rest)*)
}

/// A float literal. Only finite values reach it: derivation refuses non-finite constants
/// (`derive::check_finite`) and [`emit`] the non-finite settings; a NaN would make
/// `Literal::f64_unsuffixed` panic, so one that got through anyway becomes a compile error
/// of the generated code, never a panic or a silent NaN.
fn lit(x: f64) -> TokenStream {
    if !x.is_finite() {
        return quote!(compile_error!(
            "flebot-codegen: a non-finite constant reached emission"
        ));
    }
    let l = Literal::f64_unsuffixed(x.abs());
    if x.is_sign_negative() && x != 0.0 {
        quote!((-#l))
    } else {
        quote!(#l)
    }
}

fn ulit(n: usize) -> Literal {
    Literal::usize_unsuffixed(n)
}

fn arr(xs: &[f64]) -> TokenStream {
    let l = xs.iter().map(|x| lit(*x));
    quote!([#(#l),*])
}

/// Constants of the spec the runtime needs, evaluated.
#[derive(Clone, Debug)]
pub struct Settings {
    pub ts: f64,
    /// The scale factor k when it is a constant (it depends on run-time parameters otherwise).
    pub k: Option<f64>,
    pub poles: Vec<[f64; 2]>,
    pub kp: Vec<f64>,
    pub ki: Vec<f64>,
    pub psi: Vec<f64>,
    pub omega: Vec<f64>,
    pub voltage_limit: Option<f64>,
    pub singularity_threshold: Option<f64>,
}

/// The settings of a derived model: its controller settings, and the drivers' gains, which
/// must be constants (folded parameters).
pub fn settings(model: &Model) -> Result<Settings, EmitError> {
    let g = &model.graph;
    let vals = |ids: &[Id], what: &str| -> Result<Vec<f64>, EmitError> {
        ids.iter()
            .map(|&id| {
                g.as_const(id).ok_or_else(|| {
                    EmitError(format!(
                        "{what} reads a run-time parameter: driver gains are compile-time constants (fold the parameter)"
                    ))
                })
            })
            .collect()
    };
    let (psi, omega) = match &model.drivers {
        Some((psi, omega)) => (vals(psi, "actuators.psi")?, vals(omega, "actuators.omega")?),
        None => (vec![], vec![]),
    };
    let c = &model.controller;
    Ok(Settings {
        ts: c.ts,
        k: g.as_const(model.k),
        poles: c.poles.iter().map(|p| [p.re, p.im]).collect(),
        kp: c.kp.clone(),
        ki: c.ki.clone(),
        psi,
        omega,
        voltage_limit: c.voltage_limit,
        singularity_threshold: c.singularity_threshold,
    })
}

/// Emit the whole module. Returns the formatted source and each function's op count (the
/// per-call code; with run-time parameters also `set_params`, the work done once per
/// parameter set).
pub(crate) fn emit(
    model: &Model,
    opts: &EmitOptions,
) -> Result<(String, BTreeMap<String, OpCount>), EmitError> {
    let s = settings(model)?;
    let runtime = runtime_params(&model.graph);
    // Every root of the module: the outputs and pivot checks of every function, and k.
    let mut all_roots: Vec<Id> = model.functions.iter().flat_map(|f| f.roots()).collect();
    all_roots.push(model.k);
    let hoist = plan_hoist(&model.graph, &all_roots);
    let (fn_items, ordered) = methods::functions(model, &hoist)?;
    let mut counts: BTreeMap<String, OpCount> = ordered.iter().cloned().collect();
    let mut ordered = ordered;
    check_numbers(model, &s)?;
    let params = items::params_items(model, &runtime);
    let (derived, set_params) = items::derived_fn(model, &hoist)?;
    if !runtime.is_empty() {
        counts.insert("set_params".to_string(), set_params);
        ordered.push(("set_params".to_string(), set_params));
    }
    let constants = items::constant_items(model, &s, &ordered);
    let model_items = items::model_items(model, &s, &hoist, &fn_items);
    // The contract's traits: the dynamics for every model, the point tip's and the paper's
    // law's where the tip has as many coordinates as joints, the pose task's for a frame tip.
    let trait_impl = if opts.model_trait {
        traits::trait_impls(model, &s)
    } else {
        quote!()
    };
    let doc = format!(
        " The model `{}` generated from its spec (re-exported by the module that includes it).",
        model.name
    );
    let rt_path = runtime_use_path(opts);
    let file = quote! {
        #[doc = #doc]
        pub mod generated {
            #![allow(
                dead_code,
                unused_variables,
                unused_parens,
                non_snake_case,
                clippy::all,
                clippy::pedantic
            )]
            use #rt_path as rt;
            #constants
            #params
            #derived
            #model_items
            #trait_impl
        }
        pub use self::generated::*;
    };
    let parsed: syn::File = syn::parse2(file).map_err(|e| {
        EmitError(format!(
            "internal error: generated code does not parse: {e}"
        ))
    })?;
    let body = crate::comments::render(&prettyplease::unparse(&parsed));
    Ok((file_header(model, opts, &ordered) + &body, counts))
}

/// Every number written into the module must be finite (a literal cannot be NaN or inf).
fn check_numbers(model: &Model, s: &Settings) -> Result<(), EmitError> {
    let mut numbers: Vec<(&str, f64)> = vec![("controller.Ts", s.ts)];
    if let Some(k) = s.k {
        numbers.extend([
            ("controller.scale k", k),
            ("mu = 1/k", 1.0 / k),
            ("epsilon = sqrt(1/k)", (1.0 / k).sqrt()),
        ]);
    }
    numbers.extend(s.poles.iter().flatten().map(|x| ("controller.poles", *x)));
    numbers.extend(s.kp.iter().map(|x| ("controller.KP", *x)));
    numbers.extend(s.ki.iter().map(|x| ("controller.KI", *x)));
    numbers.extend(s.psi.iter().map(|x| ("actuators.psi", *x)));
    numbers.extend(s.omega.iter().map(|x| ("actuators.omega", *x)));
    numbers.extend(s.voltage_limit.map(|x| ("controller.voltage_limit", x)));
    numbers.extend(
        s.singularity_threshold
            .map(|x| ("controller.singularity_threshold", x)),
    );
    numbers.extend(model.parameters.iter().map(|p| (p.name.as_str(), p.value)));
    if let Some((what, x)) = numbers.iter().find(|(_, x)| !x.is_finite()) {
        return Err(EmitError(format!(
            "{what} = {x} is not finite: it cannot be written into the generated module"
        )));
    }
    Ok(())
}

/// The `@generated` header: origin, sizes and op counts.
fn file_header(model: &Model, opts: &EmitOptions, ordered: &[(String, OpCount)]) -> String {
    let name = &model.name;
    let mut header = String::new();
    header.push_str(&format!(
        "// @generated by flebot-codegen from {}. Do not edit: edit the spec.\n",
        crate::comments::one_line(&opts.origin)
    ));
    // A pose task's module has the tip frame (its `Part::Pose` functions): task dimension 6.
    let task = if model.function("tip_frame").is_some() {
        "a pose task (the tip frame's position and orientation), task dimension 6".to_string()
    } else {
        format!("tip dimension {}", model.m)
    };
    header.push_str(&format!(
        "// Model `{name}`: n_r = {} joints, n_f = {} deflections, {task}.\n",
        model.n_r, model.n_f
    ));
    header.push_str(
        "// Operation counts (after constant folding and common-subexpression elimination):\n",
    );
    let total: usize = ordered.iter().map(|(_, c)| c.total()).sum();
    for (n, c) in ordered {
        header.push_str(&format!("//   {n:<22} {c}\n"));
    }
    header.push_str(&format!(
        "//   {:<22} {total} ops in all functions (shared work counted per function)\n",
        "total"
    ));
    header.push('\n');
    header
}
