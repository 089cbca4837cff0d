//! Emission of straight-line Rust with `quote`, formatted by `prettyplease`. Pure: it returns
//! text; writing is [`crate::write_if_changed`]'s job.

use std::collections::{BTreeMap, HashMap};

use proc_macro2::{Ident, Literal, TokenStream};
use quote::{format_ident, quote};

use flebot_runtime::functions::{Dim, Form, InputType, OutputDesc, Sizes};

use crate::derive::{Function, Input, Model};
use crate::ir::{Graph, Id, Node, OpCount, Var, VarKind};

/// What emission needs besides the model: where the runtime is, whether to implement its
/// model trait, and where the spec came from. Built by [`crate::Config`]; crate-private so
/// that the public surface is the builder.
#[derive(Debug)]
pub(crate) struct EmitOptions {
    /// Path of the runtime crate (`::flebot_runtime`). The generated code names
    /// `RT::math` (`sin`, `cos`, `tan`, `sqrt`, `exp`, `ln`, `powi`), `RT::Singular`,
    /// `RT::ArmModel`, `RT::ControlTerms`, `RT::Drivers`, `RT::ParamInfo`, `RT::ParamError` and
    /// `RT::nalgebra`, and nothing else.
    pub runtime: syn::Path,
    /// Emit `struct Model` and its `RT::ArmModel` impl.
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

/// `RT::name`.
fn rt(opts: &EmitOptions, name: &str) -> TokenStream {
    let base = &opts.runtime;
    let name = format_ident!("{}", name);
    quote!(#base::#name)
}

/// The attributes every generated item carries, so that a user's crate compiles it without a
/// warning whatever it uses of it (and whatever clippy groups it enables).
fn allow_attrs() -> TokenStream {
    quote!(#[allow(
        dead_code,
        unused_variables,
        unused_parens,
        non_snake_case,
        clippy::all,
        clippy::pedantic
    )])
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

/// The local of a variable in generated code: `q_<name>` for a coordinate, `qd_<name>` for
/// its rate, `p_<name>` for a parameter. With the temporaries `t_<n>` and the sines and
/// cosines `s_<local>` / `c_<local>` these prefixes are hygienic: no two spec names give the
/// same local (the loader makes names unique and Rust identifiers), and no local equals a
/// function argument (`theta`, `e`, `theta_dot`, `e_dot`) or an output (`p`, `j_theta`, `m11`,
/// `r`, `u`, …), none of which starts with one of these prefixes.
fn local_for(var: &Var) -> Ident {
    let name = var.name.as_str();
    match var.kind {
        VarKind::Joint(_) | VarKind::Deflection(_) => format_ident!("q_{}", name),
        VarKind::JointRate(_) | VarKind::DeflectionRate(_) => {
            format_ident!("qd_{}", name.strip_suffix("_dot").unwrap_or(name))
        }
        VarKind::Param(_) => format_ident!("p_{}", name),
        VarKind::Arg { .. } => format_ident!("a_{}", name),
    }
}

struct FnEmitter<'a> {
    g: &'a Graph,
    names: HashMap<Id, TokenStream>,
    math: TokenStream,
    /// The nodes that are the spec's definitions (`crate::lower::definition_labels`).
    labels: &'a BTreeMap<Id, crate::lower::Label>,
}

impl FnEmitter<'_> {
    fn operand(&self, id: Id) -> TokenStream {
        if let Some(c) = self.g.as_const(id) {
            return lit(c);
        }
        self.names[&id].clone()
    }

    fn expr(&self, n: Node) -> TokenStream {
        let m = &self.math;
        let o = |id: Id| self.operand(id);
        match n {
            Node::Const(_) | Node::Var(_) => unreachable!("leaves are not statements"),
            Node::Add(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(#a + #b)
            }
            Node::Sub(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(#a - #b)
            }
            Node::Mul(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(#a * #b)
            }
            Node::Div(a, b) => {
                let (a, b) = (o(a), o(b));
                quote!(#a / #b)
            }
            Node::Neg(a) => {
                let a = o(a);
                quote!(-#a)
            }
            Node::Powi(a, 2) => {
                let a = o(a);
                quote!(#a * #a)
            }
            Node::Powi(a, 3) => {
                let a = o(a);
                quote!(#a * #a * #a)
            }
            Node::Powi(a, k) => {
                let a = o(a);
                quote!(#m::powi(#a, #k))
            }
            Node::Sin(a) => {
                let a = o(a);
                quote!(#m::sin(#a))
            }
            Node::Cos(a) => {
                let a = o(a);
                quote!(#m::cos(#a))
            }
            Node::Tan(a) => {
                let a = o(a);
                quote!(#m::tan(#a))
            }
            Node::Sqrt(a) => {
                let a = o(a);
                quote!(#m::sqrt(#a))
            }
            Node::Exp(a) => {
                let a = o(a);
                quote!(#m::exp(#a))
            }
            Node::Ln(a) => {
                let a = o(a);
                quote!(#m::ln(#a))
            }
        }
    }
}

fn input_type(model: &Model, opts: &EmitOptions, i: Input) -> TokenStream {
    let na = rt(opts, "nalgebra");
    let n = match i {
        Input::Theta | Input::ThetaDot | Input::FTheta | Input::ShiftTheta => model.n_r,
        Input::E | Input::EDot | Input::FE | Input::ShiftE => model.n_f,
        Input::Control => {
            let ci = rt(opts, "ControlInput");
            let (r, f) = (ulit(model.n_r), ulit(model.n_f));
            return quote!(&#ci<#r, #f>);
        }
    };
    quote!(&#na::SVector<f64, #n>)
}

/// Most intermediates a generated function keeps in one run of `let` bindings; a function
/// with more computes them in parts (see `emit_function`), and `derived` in one array `t`.
pub const MAX_LETS: usize = 1536;

/// The run-time parameter plan: the nodes that depend on run-time parameters only (not on
/// θ, e or their rates) are computed once when the parameters are set (`Model::d`), and the
/// per-call code reads them from there.
pub(crate) struct Hoist {
    /// Hoisted node -> its index in `Model::d`.
    pub index: HashMap<Id, usize>,
    /// The hoisted nodes in index order.
    pub order: Vec<Id>,
    /// Per node of the graph: depends on a run-time parameter and on no coordinate.
    pub param_only: Vec<bool>,
}

/// Plan the hoisting over every root of the module (outputs, pivot checks, k).
pub(crate) fn plan_hoist(g: &Graph, roots: &[Id]) -> Hoist {
    let sched = g.schedule(roots);
    let n = g.len();
    let (mut state, mut param) = (vec![false; n], vec![false; n]);
    for &id in &sched {
        let i = id.index();
        match g.node(id) {
            Node::Const(_) => {}
            Node::Var(v) => match g.var_info(v).kind {
                VarKind::Param(_) => param[i] = true,
                _ => state[i] = true,
            },
            node => {
                for c in node.children() {
                    state[i] |= state[c.index()];
                    param[i] |= param[c.index()];
                }
            }
        }
    }
    let param_only: Vec<bool> = (0..n).map(|i| param[i] && !state[i]).collect();
    let mut set = std::collections::BTreeSet::new();
    for &r in roots {
        if param_only[r.index()] {
            set.insert(r);
        }
    }
    for &id in &sched {
        if state[id.index()] {
            for c in g.node(id).children() {
                if param_only[c.index()] {
                    set.insert(c);
                }
            }
        }
    }
    let order: Vec<Id> = set.into_iter().collect();
    let index = order.iter().enumerate().map(|(i, id)| (*id, i)).collect();
    Hoist {
        index,
        order,
        param_only,
    }
}

/// The number of intermediates `emit_body` would compute for `order`.
fn computed_count(em: &FnEmitter<'_>, order: &[Id]) -> usize {
    order
        .iter()
        .filter(|id| !em.names.contains_key(id))
        .filter(|id| !matches!(em.g.node(**id), Node::Const(_) | Node::Var(_)))
        .count()
}

/// The statements computing the nodes `order` (a schedule: children first), with `names`
/// already holding the operands that are not computed here. Intermediates are `let`s, or one
/// array `t` when `in_array` (see [`emit_function`]).
fn emit_body(
    em: &mut FnEmitter<'_>,
    order: &[Id],
    var_source: &dyn Fn(&Var) -> Result<TokenStream, EmitError>,
    in_array: bool,
) -> Result<(Vec<TokenStream>, Vec<Id>), EmitError> {
    let g = em.g;
    let mut stmts = Vec::new();
    let mut emitted = Vec::new();
    let mut tmp = 0usize;
    let computed = computed_count(em, order);
    if in_array {
        let n = ulit(computed);
        stmts.push(quote!(let mut t = [0.0f64; #n];));
    }
    for id in order {
        if em.names.contains_key(id) {
            continue;
        }
        let n = match g.node(*id) {
            Node::Const(_) => continue,
            Node::Var(v) => {
                let var = g.var_info(v);
                let name = local_for(var);
                let src = var_source(var)?;
                stmts.push(quote!(let #name: f64 = #src;));
                em.names.insert(*id, quote!(#name));
                continue;
            }
            n => n,
        };
        // A spec definition: named after it, with a comment saying where the spec has it.
        let label = em.labels.get(id);
        if let Some(l) = label {
            stmts.push(crate::comments::comment(&l.comment));
        }
        let e = em.expr(n);
        if in_array {
            let i = ulit(tmp);
            tmp += 1;
            stmts.push(quote!(t[#i] = #e;));
            em.names.insert(*id, quote!(t[#i]));
        } else {
            let name = match (label, n) {
                (Some(l), _) => format_ident!("{}", l.ident),
                (None, Node::Sin(a) | Node::Cos(a)) if matches!(g.node(a), Node::Var(_)) => {
                    let Node::Var(v) = g.node(a) else {
                        unreachable!()
                    };
                    let base = local_for(g.var_info(v));
                    let pre = if matches!(n, Node::Sin(_)) { "s" } else { "c" };
                    format_ident!("{}_{}", pre, base)
                }
                _ => {
                    tmp += 1;
                    format_ident!("t_{}", tmp)
                }
            };
            stmts.push(quote!(let #name = #e;));
            em.names.insert(*id, quote!(#name));
        }
        emitted.push(*id);
    }
    Ok((stmts, emitted))
}

/// Most intermediates in one part of a function's body (see [`emit_parts`]).
pub const PART_LETS: usize = 1024;

/// The statements computing `order` in parts of at most [`PART_LETS`] intermediates: each part
/// a block of `let`s that ends in the array of its values read after it (by a later part or
/// by `roots`), `let part_k: [f64; N] = { … };`, so that no more than PART_LETS plus the
/// number of parts `let`s are ever nested.
fn emit_parts(
    em: &mut FnEmitter<'_>,
    order: &[Id],
    var_source: &dyn Fn(&Var) -> Result<TokenStream, EmitError>,
    roots: &[Id],
) -> Result<(Vec<TokenStream>, Vec<Id>), EmitError> {
    let g = em.g;
    let mut parts: Vec<Vec<Id>> = vec![Vec::new()];
    let mut count = 0;
    for &id in order {
        if em.names.contains_key(&id) {
            continue;
        }
        match g.node(id) {
            Node::Const(_) => continue,
            Node::Var(_) => {}
            _ if count == PART_LETS => {
                parts.push(Vec::new());
                count = 1;
            }
            _ => count += 1,
        }
        if let Some(p) = parts.last_mut() {
            p.push(id);
        }
    }
    // The last part that reads each node (parts.len() for the roots).
    let mut last: HashMap<Id, usize> = HashMap::new();
    for (k, part) in parts.iter().enumerate() {
        for &id in part {
            for c in g.node(id).children() {
                let l = last.entry(c).or_insert(k);
                *l = (*l).max(k);
            }
        }
    }
    for &r in roots {
        last.insert(r, parts.len());
    }
    let (mut stmts, mut emitted) = (Vec::new(), Vec::new());
    for (k, part) in parts.iter().enumerate() {
        let (inner, ids) = emit_body(em, part, var_source, false)?;
        let out: Vec<Id> = part
            .iter()
            .copied()
            .filter(|id| last.get(id).is_some_and(|&l| l > k))
            .collect();
        let vals: Vec<TokenStream> = out.iter().map(|&id| em.operand(id)).collect();
        let (name, n) = (format_ident!("part_{}", k + 1), ulit(out.len()));
        stmts.push(quote!(let #name: [f64; #n] = { #(#inner)* [#(#vals),*] };));
        for (j, id) in out.into_iter().enumerate() {
            let j = ulit(j);
            em.names.insert(id, quote!(#name[#j]));
        }
        emitted.extend(ids);
    }
    Ok((stmts, emitted))
}

/// Emit one function, as a method of the generated `Model` (it reads the hoisted
/// parameter-only values from `self.d`). Returns the method and its op count (of the
/// per-call code: the hoisted work is counted once, in `set_params`).
fn emit_function(
    model: &Model,
    f: &Function,
    opts: &EmitOptions,
    hoist: &Hoist,
    labels: &BTreeMap<Id, crate::lower::Label>,
) -> Result<(TokenStream, OpCount), EmitError> {
    let g = &model.graph;
    let singular = rt(opts, "Singular");
    let mut em = FnEmitter {
        g,
        names: HashMap::new(),
        math: rt(opts, "math"),
        labels,
    };
    let roots = f.roots();
    let order: Vec<Id> = g
        .schedule(&roots)
        .into_iter()
        .filter(|id| !hoist.param_only[id.index()] || hoist.index.contains_key(id))
        .collect();
    for id in &order {
        if let Some(&i) = hoist.index.get(id) {
            let i = ulit(i);
            em.names.insert(*id, quote!(self.d[#i]));
        }
    }
    let var_source = |var: &Var| input_source(f, var);
    // Every `let` opens a lexical scope nested in the previous one, and LLVM's debug-info
    // writer recurses once per level: a few thousand lets in one function overflow the stack
    // of rustc's code-generation threads in a debug build (llvm/llvm-project#92724; here
    // from about 3 000). A function with more than MAX_LETS intermediates therefore computes
    // them in parts of at most PART_LETS, each a block that hands on, in one array, the values
    // the later parts and the outputs read (`emit_parts`): one body for every profile, as
    // fast to compile as `let`s.
    let (stmts, emitted) = if computed_count(&em, &order) > MAX_LETS {
        emit_parts(&mut em, &order, &var_source, &roots)?
    } else {
        emit_body(&mut em, &order, &var_source, false)?
    };
    let counts = g.op_count_nodes(emitted);
    let checks = guard_checks(&em, f, &singular);
    let writes = output_writes(&em, f);
    let body = quote! {
        #(#stmts)*
        #(#checks)*
        #(#writes)*
    };
    let params = signature_params(model, opts, f);
    Ok((method(f, &params, &body, counts, &singular), counts))
}

/// Where a generated function reads a variable: its argument, through nalgebra's indexing
/// (`theta[1]`, `x.kp[(0, 2)]`); an error when the function does not take that argument.
fn input_source(f: &Function, var: &Var) -> Result<TokenStream, EmitError> {
    let src = match &var.kind {
        VarKind::Joint(i) => {
            let i = ulit(*i);
            quote!(theta[#i])
        }
        VarKind::Deflection(i) => {
            let i = ulit(*i);
            quote!(e[#i])
        }
        VarKind::JointRate(i) => {
            let i = ulit(*i);
            quote!(theta_dot[#i])
        }
        VarKind::DeflectionRate(i) => {
            let i = ulit(*i);
            quote!(e_dot[#i])
        }
        VarKind::Param(p) => {
            return Err(EmitError(format!(
                "internal error: run-time parameter `{p}` was not hoisted"
            )))
        }
        VarKind::Arg { access, .. } => syn::parse_str::<syn::Expr>(access)
            .map(|e| quote!(#e))
            .map_err(|err| {
                EmitError(format!("internal error: argument access `{access}`: {err}"))
            })?,
    };
    let needed = match &var.kind {
        VarKind::Joint(_) => f.inputs.contains(&Input::Theta),
        VarKind::Deflection(_) => f.inputs.contains(&Input::E),
        VarKind::JointRate(_) => f.inputs.contains(&Input::ThetaDot),
        VarKind::DeflectionRate(_) => f.inputs.contains(&Input::EDot),
        VarKind::Param(_) => false,
        VarKind::Arg { arg, .. } => f.inputs.iter().any(|i| i.name() == arg),
    };
    if !needed {
        return Err(EmitError(format!(
            "function `{}` reads `{}`, which is not among its inputs",
            f.name, var.name
        )));
    }
    Ok(src)
}

/// The pivot checks of a function: `Err(Singular)` before any output is written.
fn guard_checks(em: &FnEmitter<'_>, f: &Function, singular: &TokenStream) -> Vec<TokenStream> {
    f.guards
        .iter()
        .map(|gd| {
            let v = em.operand(gd.node);
            let (m, p) = (&gd.matrix, ulit(gd.pivot));
            quote!(if !(#v > 0.0) { return Err(#singular { matrix: #m, pivot: #p }); })
        })
        .collect()
}

/// An output's entry as the comment names it, 1-based: `M22(3,2)`, `p(2)` for a column,
/// `U` for a scalar.
fn entry_name(name: &str, rows: usize, cols: usize, r: usize, c: usize) -> String {
    match (rows, cols) {
        (1, 1) => name.to_string(),
        (_, 1) => format!("{name}({})", r + 1),
        _ => format!("{name}({},{})", r + 1, c + 1),
    }
}

/// The writes of a function's outputs through nalgebra's indexing (`m22[(2, 1)] = …`,
/// `p[0] = …` for a column), each followed by its entry's comment (`// M22(3,2)`).
fn output_writes(em: &FnEmitter<'_>, f: &Function) -> Vec<TokenStream> {
    let mut writes = Vec::new();
    for o in &f.outputs {
        let ident = format_ident!("{}", o.name.to_lowercase());
        let (rows, cols) = (o.mat.rows, o.mat.cols);
        for rr in 0..rows {
            for cc in 0..cols {
                let v = em.operand(o.mat.at(rr, cc));
                let marker = crate::comments::trailing(&entry_name(&o.name, rows, cols, rr, cc));
                let (r, c) = (ulit(rr), ulit(cc));
                writes.push(if cols == 1 {
                    quote!(#ident[#r] = #v; #marker)
                } else {
                    quote!(#ident[(#r, #c)] = #v; #marker)
                });
            }
        }
    }
    writes
}

/// The parameters of a generated function: its inputs, then one `&mut` per output.
fn signature_params(model: &Model, opts: &EmitOptions, f: &Function) -> Vec<TokenStream> {
    let na = rt(opts, "nalgebra");
    let mut params = Vec::new();
    for i in &f.inputs {
        let ident = format_ident!("{}", i.name());
        let ty = input_type(model, opts, *i);
        params.push(quote!(#ident: #ty));
    }
    for o in &f.outputs {
        let ident = format_ident!("{}", o.name.to_lowercase());
        let (rl, cl) = (ulit(o.mat.rows), ulit(o.mat.cols));
        params.push(quote!(#ident: &mut #na::SMatrix<f64, #rl, #cl>));
    }
    params
}

/// A generated method: its doc (the table's, and the op count), signature and body.
fn method(
    f: &Function,
    params: &[TokenStream],
    body: &TokenStream,
    counts: OpCount,
    singular: &TokenStream,
) -> TokenStream {
    let name = format_ident!("{}", f.name);
    let doc = format!(" {}", f.doc);
    let doc_ops = format!(" Generated: {counts}.");
    let allow = allow_attrs();
    if !f.fallible {
        quote! {
            #[doc = #doc]
            #[doc = ""]
            #[doc = #doc_ops]
            #[inline]
            #allow
            pub fn #name(&self, #(#params),*) {
                #body
            }
        }
    } else {
        let doc_err = " Returns `Err(Singular)` without touching the outputs when a pivot of the factorised matrix is not positive (the matrix is singular or a value is not finite).";
        quote! {
            #[doc = #doc]
            #[doc = ""]
            #[doc = #doc_ops]
            #[doc = ""]
            #[doc = #doc_err]
            #[inline]
            #allow
            pub fn #name(&self, #(#params),*) -> Result<(), #singular> {
                #body
                Ok(())
            }
        }
    }
}

/// The generated `impl RT::ArmModel for Model`: the constants, the parameter methods, and
/// one method per derived function whose table entry puts it in the trait, delegating to the
/// generated method as the entry's [`Form`] says.
fn trait_impl(model: &Model, opts: &EmitOptions, s: &Settings) -> TokenStream {
    let (n_r, n_f) = (ulit(model.n_r), ulit(model.n_f));
    let t = rt(opts, "ArmModel");
    let pinfo = rt(opts, "ParamInfo");
    let perr = rt(opts, "ParamError");
    let drivers_ty = rt(opts, "Drivers");
    let drivers = if s.psi.is_empty() {
        quote!(None)
    } else {
        quote!(Some(#drivers_ty { psi: PSI, omega: OMEGA }))
    };
    let methods = model.functions.iter().map(|f| trait_method(model, opts, f));
    let allow = allow_attrs();
    quote! {
        #allow
        impl #t<#n_r, #n_f> for Model {
            type Params = Params;
            const NAME: &'static str = NAME;
            const TS: f64 = TS;
            const POLES: [[f64; 2]; #n_f] = POLES;
            const KP: [f64; #n_r] = KP;
            const KI: [f64; #n_r] = KI;
            const DRIVERS: Option<#drivers_ty<#n_r>> = #drivers;
            const VOLTAGE_LIMIT: Option<f64> = VOLTAGE_LIMIT;
            const SINGULARITY_THRESHOLD: Option<f64> = SINGULARITY_THRESHOLD;
            const PARAM_INFO: &'static [#pinfo] = &PARAM_INFO;
            #[inline]
            fn params(&self) -> &Params { Self::params(self) }
            #[inline]
            fn set_params(&mut self, p: Params) -> Result<(), #perr> { Self::set_params(self, p) }
            #[inline]
            fn param(&self, name: &str) -> Option<f64> { self.params.get(name) }
            #[inline]
            fn set_param(&mut self, name: &str, value: f64) -> Result<(), #perr> { Self::set_param(self, name, value) }
            #[inline]
            fn scale(&self) -> f64 { Self::scale(self) }
            #(#methods)*
        }
    }
}

/// `&SVector<f64, n>` for an input vector of the trait.
fn vector_type(opts: &EmitOptions, model: &Model, d: Dim) -> TokenStream {
    let na = rt(opts, "nalgebra");
    let sizes = Sizes {
        n_r: model.n_r,
        n_f: model.n_f,
        m: model.m,
        bodies: 0,
    };
    let n = ulit(d.size(sizes));
    quote!(&#na::SVector<f64, #n>)
}

/// `&mut SVector<f64, r>` for an output the table makes a column, `&mut SMatrix<f64, r, c>`
/// otherwise.
fn output_type(opts: &EmitOptions, rows: usize, cols: usize, column: bool) -> TokenStream {
    let na = rt(opts, "nalgebra");
    let (r, c) = (ulit(rows), ulit(cols));
    if column {
        quote!(&mut #na::SVector<f64, #r>)
    } else {
        quote!(&mut #na::SMatrix<f64, #r, #c>)
    }
}

/// The trait method of one generated function, by its table entry's form (none for
/// [`Form::Inherent`]).
fn trait_method(model: &Model, opts: &EmitOptions, f: &Function) -> TokenStream {
    let singular = rt(opts, "Singular");
    let na = rt(opts, "nalgebra");
    let (n_r, n_f) = (ulit(model.n_r), ulit(model.n_f));
    let name = format_ident!("{}", f.name);
    let args: Vec<Ident> = f
        .inputs
        .iter()
        .map(|i| format_ident!("{}", i.name()))
        .collect();
    let params: Vec<TokenStream> = f
        .desc
        .inputs
        .iter()
        .zip(&args)
        .map(|(i, a)| {
            let ty = match i.ty {
                InputType::Vector(d) => vector_type(opts, model, d),
                InputType::Control => {
                    let ci = rt(opts, "ControlInput");
                    quote!(&#ci<#n_r, #n_f>)
                }
            };
            quote!(#a: #ty)
        })
        .collect();
    let outs: Vec<Ident> = f
        .outputs
        .iter()
        .map(|o| format_ident!("{}", o.name.to_lowercase()))
        .collect();
    let ret = if f.fallible {
        quote!(-> Result<(), #singular>)
    } else {
        quote!()
    };
    match f.desc.form {
        Form::Inherent => quote!(),
        Form::Outputs => {
            let out_params =
                f.desc
                    .outputs
                    .iter()
                    .zip(&f.outputs)
                    .zip(&outs)
                    .map(|((d, o), id)| {
                        let ty = output_type(opts, o.mat.rows, o.mat.cols, d.cols == Dim::One);
                        quote!(#id: #ty)
                    });
            quote! {
                #[inline]
                fn #name(&self, #(#params,)* #(#out_params),*) #ret {
                    Self::#name(self, #(#args,)* #(#outs),*)
                }
            }
        }
        Form::Pair => quote! {
            #[inline]
            fn #name(&self, #(#params),*) -> (f64, f64) {
                #(let mut #outs = #na::SVector::<f64, 1>::zeros();)*
                Self::#name(self, #(#args,)* #(&mut #outs),*);
                (#(#outs[0]),*)
            }
        },
        Form::Terms => {
            let ct = rt(opts, "ControlTerms");
            quote! {
                #[inline]
                fn #name(&self, #(#params,)* out: &mut #ct<#n_r, #n_f>) #ret {
                    Self::#name(self, #(#args,)* #(&mut out.#outs),*)
                }
            }
        }
        Form::Tick => {
            let co = rt(opts, "ControlOutput");
            // A 1 × 1 output is an `f64` field of ControlOutput.
            let scalar = |o: &OutputDesc| o.rows == Dim::One && o.cols == Dim::One;
            let scalars: Vec<&Ident> = f
                .desc
                .outputs
                .iter()
                .zip(&outs)
                .filter(|(o, _)| scalar(o))
                .map(|(_, id)| id)
                .collect();
            let dests = f.desc.outputs.iter().zip(&outs).map(|(o, id)| {
                if scalar(o) {
                    quote!(&mut #id)
                } else {
                    quote!(&mut out.#id)
                }
            });
            quote! {
                #[inline]
                fn #name(&self, #(#params,)* out: &mut #co<#n_r, #n_f>) -> Option<Result<(), #singular>> {
                    #(let mut #scalars = #na::SVector::<f64, 1>::zeros();)*
                    let r = Self::#name(self, #(#args,)* #(#dests),*);
                    #(out.#scalars = #scalars[0];)*
                    Some(r)
                }
            }
        }
    }
}

/// Numeric value of a constant expression of the spec (actuators, settings).
/// The names of the run-time parameters of a derived model (its parameter variables).
pub(crate) fn runtime_params(g: &Graph) -> std::collections::BTreeSet<String> {
    g.vars()
        .iter()
        .filter_map(|v| match &v.kind {
            VarKind::Param(p) => Some(p.clone()),
            _ => None,
        })
        .collect()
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

pub fn settings(spec: &flebot_model_spec::Spec, model: &mut Model) -> Result<Settings, EmitError> {
    let mut g = std::mem::take(&mut model.graph);
    let symbolic = runtime_params(&g);
    let mut env = crate::lower::base_env(&mut g, spec, &model.coords, &symbolic);
    env.bind_all(&mut g, &spec.definitions);
    let mut vals = |es: &[flebot_model_spec::Expr], what: &str| -> Result<Vec<f64>, EmitError> {
        es.iter()
            .map(|e| {
                let id = env
                    .lower(&mut g, e)
                    .map_err(|u| EmitError(format!("{what}: cannot lower {}", u.0)))?;
                g.as_const(id).ok_or_else(|| {
                    EmitError(format!(
                        "{what} reads a run-time parameter: driver gains are compile-time constants (fold the parameter)"
                    ))
                })
            })
            .collect()
    };
    let (psi, omega) = match &spec.actuators {
        Some(a) => (
            vals(&a.psi, "actuators.psi")?,
            vals(&a.omega, "actuators.omega")?,
        ),
        None => (vec![], vec![]),
    };
    model.graph = g;
    let c = &spec.controller;
    Ok(Settings {
        ts: c.ts,
        k: model.graph.as_const(model.k),
        poles: c.poles.iter().map(|p| [p.re, p.im]).collect(),
        kp: c.kp.clone(),
        ki: c.ki.clone(),
        psi,
        omega,
        voltage_limit: c.voltage_limit,
        singularity_threshold: c.singularity_threshold,
    })
}

fn ulit(n: usize) -> Literal {
    Literal::usize_unsuffixed(n)
}

fn arr(xs: &[f64]) -> TokenStream {
    let l = xs.iter().map(|x| lit(*x));
    quote!([#(#l),*])
}

/// Emit the whole module. Returns the formatted source and each function's op count (the
/// per-call code; with run-time parameters also `set_params`, the work done once per
/// parameter set).
pub(crate) fn emit(
    spec: &flebot_model_spec::Spec,
    model: &mut Model,
    opts: &EmitOptions,
) -> Result<(String, BTreeMap<String, OpCount>), EmitError> {
    let s = settings(spec, model)?;
    let runtime = runtime_params(&model.graph);
    // Every root of the module: the outputs and pivot checks of every function, and k.
    let mut all_roots: Vec<Id> = model.functions.iter().flat_map(|f| f.roots()).collect();
    all_roots.push(model.k);
    let hoist = plan_hoist(&model.graph, &all_roots);
    let labels = crate::lower::definition_labels(&mut model.graph, spec, &model.coords);
    let mut items = Vec::new();
    let mut counts = BTreeMap::new();
    let mut ordered = Vec::new();
    for f in &model.functions {
        let (item, c) = emit_function(model, f, opts, &hoist, &labels)?;
        items.push(item);
        counts.insert(f.name.clone(), c);
        ordered.push((f.name.clone(), c));
    }
    check_numbers(spec, &s)?;
    let params = params_items(spec, &runtime, opts);
    let (derived, set_params) = derived_fn(spec, model, &hoist, &labels, opts)?;
    if !runtime.is_empty() {
        counts.insert("set_params".to_string(), set_params);
        ordered.push(("set_params".to_string(), set_params));
    }
    let constants = constant_items(spec, model, &s, &ordered);
    let model_items = model_items(model, opts, &s, &hoist, &items);
    // The runtime's `ArmModel` (the controller's and the plant's model) has a tip of as many
    // coordinates as joints; a model with another tip dimension has the methods only.
    let trait_impl = if opts.model_trait && model.m == model.n_r {
        trait_impl(model, opts, &s)
    } else {
        quote!()
    };
    let file = quote! {
        #constants
        #params
        #derived
        #model_items
        #trait_impl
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
fn check_numbers(spec: &flebot_model_spec::Spec, s: &Settings) -> Result<(), EmitError> {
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
    numbers.extend(spec.parameters.iter().map(|p| (p.name.as_str(), p.value)));
    if let Some((what, x)) = numbers.iter().find(|(_, x)| !x.is_finite()) {
        return Err(EmitError(format!(
            "{what} = {x} is not finite: it cannot be written into the generated module"
        )));
    }
    Ok(())
}

/// The module's constants: name, sizes, the controller's settings, the parameters and the op
/// counts.
fn constant_items(
    spec: &flebot_model_spec::Spec,
    model: &Model,
    s: &Settings,
    ordered: &[(String, OpCount)],
) -> TokenStream {
    let (n_r, n_f, m) = (ulit(model.n_r), ulit(model.n_f), ulit(model.m));
    let name = &model.name;
    let ts = lit(s.ts);
    let poles: Vec<TokenStream> = s.poles.iter().map(|p| arr(p)).collect();
    let kp = arr(&s.kp);
    let ki = arr(&s.ki);
    let (psi, omega) = (arr(&s.psi), arr(&s.omega));
    let n_act = ulit(s.psi.len());
    let opt = |x: Option<f64>| match x {
        Some(v) => {
            let l = lit(v);
            quote!(Some(#l))
        }
        None => quote!(None),
    };
    let vl = opt(s.voltage_limit);
    let st = opt(s.singularity_threshold);
    let param_entries = spec.parameters.iter().map(|p| {
        let (n, v) = (&p.name, lit(p.value));
        let u = p.unit.clone().unwrap_or_default();
        quote!((#n, #v, #u))
    });
    let n_params = ulit(spec.parameters.len());
    let allow = allow_attrs();
    let op_entries = ordered.iter().map(|(n, c)| {
        let t = ulit(c.total());
        quote!((#n, #t))
    });
    let n_fns = ulit(ordered.len());
    // k: a constant, or computed with the hoisted values.
    let scale_items = match s.k {
        Some(k) => {
            let (kl, mu, eps) = (lit(k), lit(1.0 / k), lit((1.0 / k).sqrt()));
            quote! {
                /// Scale factor k of eq (14).
                #allow
                pub const K: f64 = #kl;
                /// mu = 1 / k.
                #allow
                pub const MU: f64 = #mu;
                /// epsilon = sqrt(mu).
                #allow
                pub const EPSILON: f64 = #eps;
            }
        }
        None => quote!(),
    };
    quote! {
        /// Name of the spec this module was generated from.
        #allow
        pub const NAME: &str = #name;
        /// Number of joints (theta).
        #allow
        pub const N_R: usize = #n_r;
        /// Number of deflections (e).
        #allow
        pub const N_F: usize = #n_f;
        /// Dimension of the tip position p.
        #allow
        pub const M: usize = #m;
        /// Sampling period Ts, s.
        #allow
        pub const TS: f64 = #ts;
        #scale_items
        /// Closed-loop poles [a, b] (a +- b j), one pair per deflection, eq (53).
        #allow
        pub const POLES: [[f64; 2]; #n_f] = [#(#poles),*];
        /// Diagonal of K_P, eq (13).
        #allow
        pub const KP: [f64; #m] = #kp;
        /// Diagonal of K_I, eq (13).
        #allow
        pub const KI: [f64; #m] = #ki;
        /// Driver gains Psi, eq (11) (empty when the spec has no actuators).
        #allow
        pub const PSI: [f64; #n_act] = #psi;
        /// Back-emf coefficients Omega, eq (11).
        #allow
        pub const OMEGA: [f64; #n_act] = #omega;
        /// Driver voltage limit, V.
        #allow
        pub const VOLTAGE_LIMIT: Option<f64> = #vl;
        /// Smallest admissible singular value of J_theta.
        #allow
        pub const SINGULARITY_THRESHOLD: Option<f64> = #st;
        /// The spec's parameters: (name, value, unit); the run-time ones at their defaults.
        #allow
        pub const PARAMETERS: [(&str, f64, &str); #n_params] = [#(#param_entries),*];
        /// Operation count of each generated function (per call; `set_params`: once per
        /// parameter set).
        #allow
        pub const OP_COUNTS: [(&str, usize); #n_fns] = [#(#op_entries),*];

    }
}

/// `Params`, `PARAM_INFO` and `impl Params`: the run-time parameters and their metadata.
fn params_items(
    spec: &flebot_model_spec::Spec,
    runtime: &std::collections::BTreeSet<String>,
    opts: &EmitOptions,
) -> TokenStream {
    let allow = allow_attrs();
    let pinfo = rt(opts, "ParamInfo");
    let perr = rt(opts, "ParamError");
    let rparams: Vec<&flebot_model_spec::Parameter> = spec
        .parameters
        .iter()
        .filter(|p| runtime.contains(&p.name))
        .collect();
    let fields: Vec<Ident> = rparams
        .iter()
        .map(|p| format_ident!("{}", p.name))
        .collect();
    let defaults: Vec<TokenStream> = rparams.iter().map(|p| lit(p.value)).collect();
    let field_docs: Vec<String> = rparams
        .iter()
        .map(|p| {
            let mut d = format!(" `{}`", p.name);
            if let Some(u) = &p.unit {
                d.push_str(&format!(", {u}"));
            }
            if let Some(src) = &p.source {
                d.push_str(&format!(" ({src})"));
            }
            d
        })
        .collect();
    let infos: Vec<TokenStream> = rparams
        .iter()
        .map(|p| {
            let n = &p.name;
            let u = p.unit.clone().unwrap_or_default();
            let src = p.source.clone().unwrap_or_default();
            let v = lit(p.value);
            let pos = match flebot_model_spec::consts::positive_quantity(p.unit.as_deref()) {
                Some(w) => quote!(Some(#w)),
                None => quote!(None),
            };
            quote!(#pinfo { name: #n, unit: #u, source: #src, default: #v, positive: #pos })
        })
        .collect();
    let idx: Vec<Literal> = (0..rparams.len()).map(ulit).collect();
    let names: Vec<&str> = rparams.iter().map(|p| p.name.as_str()).collect();
    let n_rt = ulit(rparams.len());
    quote! {
        /// The run-time parameters (`runtime = true` in the spec, or
        /// `Config::runtime_parameters`); every other parameter is folded into the code.
        /// `Default` is the spec's values.
        #[derive(Clone, Copy, Debug, PartialEq)]
        #allow
        pub struct Params {
            #(#[doc = #field_docs] pub #fields: f64,)*
        }

        #allow
        impl Default for Params {
            fn default() -> Self {
                Params { #(#fields: #defaults,)* }
            }
        }

        /// Name, unit, source, default and sign rule of each run-time parameter, in the order
        /// of the fields of [`Params`].
        #allow
        pub const PARAM_INFO: [#pinfo; #n_rt] = [#(#infos),*];

        #allow
        impl Params {
            /// The value of the run-time parameter `name`.
            pub fn get(&self, name: &str) -> Option<f64> {
                match name {
                    #(#names => Some(self.#fields),)*
                    _ => None,
                }
            }
            /// Set the run-time parameter `name` (checked: finite, and > 0 where its unit
            /// says so).
            pub fn set(&mut self, name: &str, value: f64) -> Result<(), #perr> {
                match name {
                    #(#names => {
                        PARAM_INFO[#idx].check(value)?;
                        self.#fields = value;
                        Ok(())
                    })*
                    _ => Err(#perr::Unknown),
                }
            }
            /// Check every value: finite, and > 0 where its unit says so.
            pub fn validate(&self) -> Result<(), #perr> {
                #(PARAM_INFO[#idx].check(self.#fields)?;)*
                Ok(())
            }
        }

    }
}

/// `fn derived(p: &Params)`: the values that depend on the run-time parameters alone
/// (`Model::d`), and its op count.
fn derived_fn(
    spec: &flebot_model_spec::Spec,
    model: &Model,
    hoist: &Hoist,
    labels: &BTreeMap<Id, crate::lower::Label>,
    opts: &EmitOptions,
) -> Result<(TokenStream, OpCount), EmitError> {
    let allow = allow_attrs();
    let mut dem = FnEmitter {
        g: &model.graph,
        names: HashMap::new(),
        math: rt(opts, "math"),
        labels,
    };
    let dorder = model.graph.schedule(&hoist.order);
    let dsource = |var: &Var| -> Result<TokenStream, EmitError> {
        match &var.kind {
            VarKind::Param(p) => {
                let f = format_ident!("{}", p);
                Ok(quote!(p.#f))
            }
            _ => Err(EmitError(format!(
                "internal error: a hoisted value reads the coordinate `{}`",
                var.name
            ))),
        }
    };
    let (dstmts, demitted) = {
        let big = computed_count(&dem, &dorder) > MAX_LETS;
        emit_body(&mut dem, &dorder, &dsource, big)?
    };
    check_derived_finite(spec, model, hoist)?;
    let dvals: Vec<TokenStream> = hoist.order.iter().map(|id| dem.operand(*id)).collect();
    let n_d = ulit(hoist.order.len());
    let item = quote! {
        /// The values that depend on the run-time parameters only, computed once per set.
        #allow
        fn derived(p: &Params) -> [f64; #n_d] {
            #(#dstmts)*
            [#(#dvals),*]
        }

    };
    Ok((item, model.graph.op_count_nodes(demitted)))
}

/// `Model::default()` cannot fail: what depends on the parameters alone must be finite at
/// the spec's values.
fn check_derived_finite(
    spec: &flebot_model_spec::Spec,
    model: &Model,
    hoist: &Hoist,
) -> Result<(), EmitError> {
    if !hoist.order.is_empty() {
        let n = hoist.order.len();
        let prog = crate::interp::Program::from_roots(
            &model.graph,
            "derived",
            &[],
            &[("d".to_string(), n, 1, hoist.order.clone())],
            &[],
        );
        let vars: Vec<f64> = model
            .graph
            .vars()
            .iter()
            .map(|v| match &v.kind {
                VarKind::Param(p) => spec
                    .parameters
                    .iter()
                    .find(|q| &q.name == p)
                    .map_or(f64::NAN, |q| q.value),
                _ => 0.0,
            })
            .collect();
        let ok = prog
            .eval::<f64>(&vars)
            .map(|v| {
                v.iter()
                    .all(|o| (0..o.rows).all(|r| o.at(r, 0).is_finite()))
            })
            .unwrap_or(false);
        if !ok {
            return Err(EmitError(
                "a value that depends on the run-time parameters alone is not finite at the spec's values".into(),
            ));
        }
    }
    Ok(())
}

/// `struct Model`, its constructors and parameter methods, and the generated functions
/// (`items`) as its methods.
fn model_items(
    model: &Model,
    opts: &EmitOptions,
    s: &Settings,
    hoist: &Hoist,
    items: &[TokenStream],
) -> TokenStream {
    let allow = allow_attrs();
    let perr = rt(opts, "ParamError");
    let n_d = ulit(hoist.order.len());
    let scale_expr = match s.k {
        Some(_) => quote!(K),
        None => {
            let i = ulit(hoist.index[&model.k]);
            quote!(self.d[#i])
        }
    };
    let no_trait = if model.m == model.n_r {
        quote!()
    } else {
        let why = format!(
            " It does not implement `ArmModel`: its tip has {} coordinates and {} joints, and the \
             Cartesian controller and the plant need as many tip coordinates as joints.",
            model.m, model.n_r
        );
        quote!(#[doc = ""] #[doc = #why])
    };
    quote! {
    /// The generated model with its run-time parameters: the functions are its methods.
    /// Construction and `set_params` check the parameters and compute what depends on
    /// them alone; the methods do no allocation and do not panic.
    #no_trait
    #[derive(Clone, Copy, Debug, PartialEq)]
    #allow
    pub struct Model {
        params: Params,
        d: [f64; #n_d],
    }

    #allow
    impl Default for Model {
        /// The spec's parameter values (checked when the module was generated).
        fn default() -> Self {
            let params = <Params as Default>::default();
            Model { params, d: derived(&params) }
        }
    }

    #allow
    impl Model {
        /// The model with these run-time parameters, or the first one that is wrong.
        pub fn new(params: Params) -> Result<Model, #perr> {
            params.validate()?;
            let d = derived(&params);
            if d.iter().any(|x| !x.is_finite()) {
                return Err(#perr::NonFiniteModel);
            }
            Ok(Model { params, d })
        }
        /// The run-time parameters in force.
        pub fn params(&self) -> &Params {
            &self.params
        }
        /// Replace the run-time parameters; on an error the model is unchanged.
        pub fn set_params(&mut self, params: Params) -> Result<(), #perr> {
            *self = Self::new(params)?;
            Ok(())
        }
        /// Set one run-time parameter by name; on an error the model is unchanged.
        pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), #perr> {
            let mut p = self.params;
            p.set(name, value)?;
            self.set_params(p)
        }
        /// The scale factor k of eq (14).
        pub fn scale(&self) -> f64 {
            #scale_expr
        }
        #(#items)*
    }
    }
}

/// The `@generated` header: origin, sizes and op counts.
fn file_header(model: &Model, opts: &EmitOptions, ordered: &[(String, OpCount)]) -> String {
    let name = &model.name;
    let mut header = String::new();
    header.push_str(&format!(
        "// @generated by flebot-codegen from {}. Do not edit: edit the spec.\n",
        crate::comments::one_line(&opts.origin)
    ));
    header.push_str(&format!(
        "// Model `{name}`: n_r = {} joints, n_f = {} deflections, tip dimension {}.\n",
        model.n_r, model.n_f, model.m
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
