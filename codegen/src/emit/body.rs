//! The generated functions' bodies: one straight-line statement per IR node of the
//! function's schedule, its pivot checks and its output writes, grouped under a section
//! comment per derived quantity (the function's named intermediates, its pivots, its outputs).
//! The methods made of them are [`super::methods`]'s.

use std::collections::{BTreeMap, HashMap, HashSet};

use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote};

use super::{lit, rt, ulit, EmitError, Hoist};
use crate::derive::{Function, Input, Model};
use crate::ir::{Graph, Id, Node, OpCount, Var, VarKind};
use crate::lower::Label;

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

pub(super) struct FnEmitter<'a> {
    pub g: &'a Graph,
    pub names: HashMap<Id, TokenStream>,
    pub math: TokenStream,
    /// The nodes that are the spec's definitions (`crate::lower::definition_labels`).
    pub labels: &'a BTreeMap<Id, Label>,
    /// The section each node belongs to (the first of [`sections`] that reaches it), and the
    /// sections' labels.
    pub owner: HashMap<Id, usize>,
    pub section_labels: Vec<String>,
}

impl<'a> FnEmitter<'a> {
    /// An emitter of the nodes of `model` with the hoisted values of `order` read from
    /// `self.d`.
    pub(super) fn new(model: &'a Model, hoist: &Hoist, order: &[Id]) -> Self {
        let mut names = HashMap::new();
        for id in order {
            if let Some(&i) = hoist.index.get(id) {
                let i = ulit(i);
                names.insert(*id, quote!(self.d[#i]));
            }
        }
        FnEmitter {
            g: &model.graph,
            names,
            math: rt("math"),
            labels: &model.labels,
            owner: HashMap::new(),
            section_labels: Vec::new(),
        }
    }

    /// Name the sections of `order` (a schedule): each node to the first of `sections`
    /// whose roots reach it. Returns `order` grouped by section, in the sections' order (the
    /// nodes of no section last), each group in `order`'s order: a schedule still, since a
    /// node's children belong to its section or to an earlier one.
    pub(super) fn set_sections(
        &mut self,
        order: &[Id],
        sections: Vec<(String, Vec<Id>)>,
    ) -> Vec<Id> {
        let in_order: HashSet<Id> = order.iter().copied().collect();
        // Through nodes this body does not compute too (a tick's shared values, the roots of
        // the ticks for their shared method), claiming only those it does.
        let mut visited = HashSet::new();
        for (k, (label, roots)) in sections.into_iter().enumerate() {
            let mut stack = roots;
            while let Some(id) = stack.pop() {
                if self.owner.contains_key(&id) || !visited.insert((k, id)) {
                    continue;
                }
                if in_order.contains(&id) {
                    self.owner.insert(id, k);
                }
                stack.extend(self.g.node(id).children());
            }
            self.section_labels.push(label);
        }
        // Stable: ids stay in schedule order within a section; a node of no section (none
        // reaches it) has no child in one, so it may come last. Besides reading better, the
        // grouping keeps values near their uses: FLEBOT II's spec tick is 10 instructions
        // shorter than in plain id order (callgrind, BENCHMARKS.md "The generated module's
        // layout").
        let mut grouped: Vec<Id> = order.to_vec();
        grouped.sort_by_key(|id| self.owner.get(id).map_or(usize::MAX, |k| *k));
        grouped
    }
}

impl FnEmitter<'_> {
    pub(super) fn operand(&self, id: Id) -> TokenStream {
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

fn input_type(model: &Model, i: Input) -> TokenStream {
    let na = rt("nalgebra");
    let n = match i {
        Input::Theta | Input::ThetaDot | Input::FTheta | Input::ShiftTheta => model.n_r,
        Input::E | Input::EDot | Input::FE | Input::ShiftE => model.n_f,
        Input::Control => {
            let ci = rt("ControlInput");
            let (r, f) = (ulit(model.n_r), ulit(model.n_f));
            return quote!(&#ci<#r, #f>);
        }
        Input::Pose => {
            let pi = rt("PoseInput");
            let (r, f) = (ulit(model.n_r), ulit(model.n_f));
            return quote!(&#pi<#r, #f>);
        }
    };
    quote!(&#na::SVector<f64, #n>)
}

/// Most intermediates a generated function keeps in one run of `let` bindings; a function
/// with more computes them in parts (see [`parted_body`]), and `derived` in one array `t`.
pub const MAX_LETS: usize = 1536;

/// The number of intermediates `emit_body` would compute for `order`.
pub(super) fn computed_count(em: &FnEmitter<'_>, order: &[Id]) -> usize {
    order
        .iter()
        .filter(|id| !em.names.contains_key(id))
        .filter(|id| !matches!(em.g.node(**id), Node::Const(_) | Node::Var(_)))
        .count()
}

/// The statements computing the nodes `order` (a schedule: children first), with `names`
/// already holding the operands that are not computed here. Intermediates are `let`s, or one
/// array `t` when `in_array` (`derived`'s, when it is large: see [`parted_body`]).
pub(super) fn emit_body(
    em: &mut FnEmitter<'_>,
    order: &[Id],
    var_source: &dyn Fn(&Var) -> Result<TokenStream, EmitError>,
    in_array: bool,
) -> Result<Vec<TokenStream>, EmitError> {
    let g = em.g;
    let mut stmts = Vec::new();
    let mut tmp = 0usize;
    let mut section = None;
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
        // The first statement of a run of one derived quantity: its name.
        if let Some(&k) = em.owner.get(id) {
            if section != Some(k) {
                stmts.push(crate::comments::comment(&format!(
                    "── {}",
                    em.section_labels[k]
                )));
                section = Some(k);
            }
        }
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
    }
    Ok(stmts)
}

/// The schedule of `roots` (children first) that a method computes: without the values that
/// depend on run-time parameters alone, except the hoisted ones it reads from `self.d`.
pub(super) fn order_of(g: &Graph, hoist: &Hoist, roots: &[Id]) -> Vec<Id> {
    let mut out = g.schedule(roots);
    out.retain(|id| !hoist.param_only[id.index()] || hoist.index.contains_key(id));
    out
}

/// The sections of a function, in the order that decides which one a shared node belongs
/// to: its named intermediates (derivation order), its pivots, its outputs.
pub(super) fn sections_of(f: &Function) -> Vec<(String, Vec<Id>)> {
    let mut s: Vec<(String, Vec<Id>)> = f
        .sections
        .iter()
        .map(|sec| (sec.label.clone(), sec.roots.clone()))
        .collect();
    for gd in &f.guards {
        s.push((
            format!("pivot {} of the LDLᵀ of {}", gd.pivot, gd.matrix),
            vec![gd.node],
        ));
    }
    for (o, d) in f.outputs.iter().zip(f.desc.outputs) {
        let doc = d.doc.trim_end_matches('.');
        s.push((format!("{}: {doc}", o.name), o.mat.data.clone()));
    }
    s
}

/// Most intermediates in one part of a function's body (see [`parted_body`]).
pub const PART_LETS: usize = 1024;

/// `order` cut into parts of at most [`PART_LETS`] intermediates (the variables read, and
/// the values already named, not counted), in `order`'s order.
fn parts_of(em: &FnEmitter<'_>, order: &[Id]) -> Vec<Vec<Id>> {
    let mut parts: Vec<Vec<Id>> = vec![Vec::new()];
    let mut count = 0;
    for &id in order {
        if em.names.contains_key(&id) {
            continue;
        }
        match em.g.node(id) {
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
    parts
}

/// The statements of `order` and then `finish`'s tokens (the checks and writes of a method,
/// which read `roots`). Every `let` opens a lexical scope nested in the previous one, and
/// LLVM's debug-info writer recurses once per level: a few thousand lets in one function
/// overflow the stack of rustc's code-generation threads in a debug build
/// (llvm/llvm-project#92724; here from about 3 000). A body with more than [`MAX_LETS`]
/// intermediates is therefore computed in parts of at most [`PART_LETS`]: each a block of
/// `let`s that ends in the array of its values read after it (by a later part or by
/// `roots`), `let part_k: [f64; N] = { … };`, so that no more than PART_LETS plus the number
/// of parts `let`s are ever nested. One body for every profile, with or without debug
/// information, as fast to compile as plain `let`s (it replaced two bodies, an array under
/// `debug_assertions` and `let`s in release, which doubled every large function).
pub(super) fn parted_body(
    em: &mut FnEmitter<'_>,
    order: &[Id],
    var_source: &dyn Fn(&Var) -> Result<TokenStream, EmitError>,
    finish: &dyn Fn(&FnEmitter<'_>) -> TokenStream,
    roots: &[Id],
) -> Result<TokenStream, EmitError> {
    if computed_count(em, order) <= MAX_LETS {
        let stmts = emit_body(em, order, var_source, false)?;
        let tail = finish(em);
        return Ok(quote! {
            #(#stmts)*
            #tail
        });
    }
    let g = em.g;
    let parts = parts_of(em, order);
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
    let mut stmts = Vec::new();
    for (k, part) in parts.iter().enumerate() {
        let inner = emit_body(em, part, var_source, false)?;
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
    }
    let tail = finish(em);
    Ok(quote! {
        #(#stmts)*
        #tail
    })
}

/// Where a generated function reads a variable: its argument, through nalgebra's indexing
/// (`theta[1]`, `x.kp[(0, 2)]`); an error when the function does not take that argument.
pub(super) fn input_source(f: &Function, var: &Var) -> Result<TokenStream, EmitError> {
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
pub(super) fn guard_checks(
    em: &FnEmitter<'_>,
    f: &Function,
    singular: &TokenStream,
) -> Vec<TokenStream> {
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
pub(super) fn output_writes(em: &FnEmitter<'_>, f: &Function) -> Vec<TokenStream> {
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

/// The parameters of a generated function: its inputs, then (with `outputs`) one `&mut` per
/// output.
pub(super) fn signature_params(model: &Model, f: &Function, outputs: bool) -> Vec<TokenStream> {
    let na = rt("nalgebra");
    let mut params = Vec::new();
    for i in &f.inputs {
        let ident = format_ident!("{}", i.name());
        let ty = input_type(model, *i);
        params.push(quote!(#ident: #ty));
    }
    for o in f.outputs.iter().filter(|_| outputs) {
        let ident = format_ident!("{}", o.name.to_lowercase());
        let (rl, cl) = (ulit(o.mat.rows), ulit(o.mat.cols));
        params.push(quote!(#ident: &mut #na::SMatrix<f64, #rl, #cl>));
    }
    params
}

/// Most operations of a generated method marked `#[inline]` (the size from which a body is
/// computed in parts, [`MAX_LETS`]). `#[inline]` makes a function compiled again in every
/// crate that calls it (every test binary, every example); a function this large is compiled
/// once, in the crate that includes the module, and called. Below it the hint stays: taking
/// FLEBOT II's 644-operation tick out of line costs `Controller::tick` 152 instructions of
/// 1 742 (callgrind, `examples/tick_once generated`), the inlined tick keeping its outputs in
/// registers (BENCHMARKS.md "Generated functions out of line").
pub const INLINE_OPS: usize = MAX_LETS;

/// A generated method: its doc (the table's, and the op count), signature and body.
pub(super) fn method(
    f: &Function,
    params: &[TokenStream],
    body: &TokenStream,
    counts: OpCount,
    singular: &TokenStream,
) -> TokenStream {
    let name = format_ident!("{}", f.name);
    let doc = format!(" {}", f.doc);
    let doc_ops = format!(" Generated: {counts}.");
    // A small function is offered for inlining into its callers' crates; a large one is
    // compiled once, in the crate that includes the module (see [`INLINE_OPS`]).
    let inline = if counts.total() <= INLINE_OPS {
        quote!(#[inline])
    } else {
        quote!()
    };
    if !f.fallible {
        quote! {
            #[doc = #doc]
            #[doc = ""]
            #[doc = #doc_ops]
            #inline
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
            #inline
            pub fn #name(&self, #(#params),*) -> Result<(), #singular> {
                #body
                Ok(())
            }
        }
    }
}
