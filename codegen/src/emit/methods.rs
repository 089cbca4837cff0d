//! The generated methods of `Model`: one per derived function, each from its body
//! ([`super::body`]), in the table's order. The two ticks share the statements that do not
//! depend on the settings `control_tick_spec` folds in: one private method computes them,
//! both read its values (no verbatim duplicate body).

use std::collections::{HashMap, HashSet};

use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote};

use flebot_contract::functions::FunctionId;

use super::body::{
    computed_count, guard_checks, input_source, method, order_of, output_writes, sections_of,
    signature_params, two_bodies, FnEmitter, MAX_LETS,
};
use super::{rt, ulit, EmitError, Hoist};
use crate::derive::{Function, Model};
use crate::ir::{Id, Node, OpCount, Var};

/// The statements two ticks share: everything both compute (no setting `control_tick_spec`
/// folds in reads it), computed once by a private method (`name`) that returns the values
/// either tick reads, `boundary`, as one array.
struct Shared {
    name: Ident,
    /// The shared method's schedule.
    order: Vec<Id>,
    /// The values it returns, by their index in the array.
    index: HashMap<Id, usize>,
    boundary: Vec<Id>,
}

/// What `control_tick` and `control_tick_spec` share, when the model has both and they share
/// any computed value.
fn shared_ticks(model: &Model, hoist: &Hoist) -> Option<Shared> {
    let g = &model.graph;
    let tick = |id| model.functions.iter().find(|f| f.desc.id == id);
    let (a, b) = (tick(FunctionId::ControlTick)?, tick(FunctionId::ControlTickSpec)?);
    let none = HashMap::new();
    let (oa, ob) = (
        order_of(g, hoist, &a.roots(), &none),
        order_of(g, hoist, &b.roots(), &none),
    );
    let computed = |id: &Id| {
        !hoist.index.contains_key(id) && !matches!(g.node(*id), Node::Const(_) | Node::Var(_))
    };
    let in_b: HashSet<Id> = ob.iter().copied().collect();
    let shared: HashSet<Id> = oa
        .iter()
        .copied()
        .filter(|id| computed(id) && in_b.contains(id))
        .collect();
    // Read by a node either tick computes itself, or a root of either.
    let mut boundary: Vec<Id> = Vec::new();
    let mut seen = HashSet::new();
    for f in [a, b] {
        for r in f.roots() {
            if shared.contains(&r) && seen.insert(r) {
                boundary.push(r);
            }
        }
    }
    for id in oa.iter().chain(&ob) {
        if shared.contains(id) {
            continue;
        }
        for c in g.node(*id).children() {
            if shared.contains(&c) && seen.insert(c) {
                boundary.push(c);
            }
        }
    }
    if boundary.is_empty() {
        return None;
    }
    boundary.sort_unstable();
    let index: HashMap<Id, usize> = boundary.iter().enumerate().map(|(i, id)| (*id, i)).collect();
    Some(Shared {
        name: format_ident!("{}_shared", a.name),
        order: order_of(g, hoist, &boundary, &none),
        index,
        boundary,
    })
}

/// The shared method of the two ticks.
fn shared_method(model: &Model, f: &Function, hoist: &Hoist, sh: &Shared) -> Result<TokenStream, EmitError> {
    let mut em = FnEmitter::new(model, hoist, &sh.order);
    let order = em.set_sections(&sh.order, sections_of(f));
    let var_source = |var: &Var| input_source(f, var);
    let finish = |em: &FnEmitter<'_>| {
        let vals = sh.boundary.iter().map(|id| em.operand(*id));
        quote!([#(#vals),*])
    };
    let values = quote!(values);
    let two = computed_count(&em, &order) > MAX_LETS;
    let body = two_bodies(&mut em, &order, &var_source, &finish, &values)?;
    let body = if two {
        quote!(#body #values)
    } else {
        body
    };
    let name = &sh.name;
    let n = ulit(sh.boundary.len());
    let params = signature_params(model, f, false);
    let doc = format!(
        " What `control_tick` and `control_tick_spec` both compute (nothing here reads a setting `control_tick_spec` folds in): computed once, read by both from the {} values returned.",
        sh.boundary.len()
    );
    Ok(quote! {
        #[doc = #doc]
        #[inline(always)]
        fn #name(&self, #(#params),*) -> [f64; #n] {
            #body
        }
    })
}

/// One function as a method of the generated `Model` (it reads the hoisted parameter-only
/// values from `self.d`; a tick reads the shared values from its shared method's array).
/// Returns the method and its op count (of the per-call code, shared work included: the
/// hoisted work is counted once, in `set_params`).
fn emit_function(
    model: &Model,
    f: &Function,
    hoist: &Hoist,
    shared: Option<&Shared>,
) -> Result<(TokenStream, OpCount), EmitError> {
    let g = &model.graph;
    let roots = f.roots();
    let none = HashMap::new();
    let full = order_of(g, hoist, &roots, &none);
    let counts = g.op_count_nodes(full.iter().copied().filter(|id| !hoist.index.contains_key(id)));
    let (order, prelude) = match shared {
        Some(sh) => {
            let args = f.inputs.iter().map(|i| format_ident!("{}", i.name()));
            let name = &sh.name;
            (
                order_of(g, hoist, &roots, &sh.index),
                quote!(let shared = self.#name(#(#args),*);),
            )
        }
        None => (full, quote!()),
    };
    let mut em = FnEmitter::new(model, hoist, &order);
    if let Some(sh) = shared {
        for (id, i) in &sh.index {
            let i = ulit(*i);
            em.names.insert(*id, quote!(shared[#i]));
        }
    }
    let order = em.set_sections(&order, sections_of(f));
    let singular = rt("Singular");
    let var_source = |var: &Var| input_source(f, var);
    let finish = |em: &FnEmitter<'_>| {
        let checks = guard_checks(em, f, &singular);
        let writes = output_writes(em, f);
        quote! {
            #(#checks)*
            #(#writes)*
        }
    };
    let body = two_bodies(&mut em, &order, &var_source, &finish, &quote!(()))?;
    let params = signature_params(model, f, true);
    let body = quote!(#prelude #body);
    Ok((method(f, &params, &body, counts, &singular), counts))
}

/// Every function of the model as a method, in the table's order (the ticks' shared method
/// before the first tick), and each function's op count.
#[allow(clippy::type_complexity)]
pub(super) fn functions(
    model: &Model,
    hoist: &Hoist,
) -> Result<(Vec<TokenStream>, Vec<(String, OpCount)>), EmitError> {
    let shared = shared_ticks(model, hoist);
    let is_tick = |f: &Function| {
        matches!(f.desc.id, FunctionId::ControlTick | FunctionId::ControlTickSpec)
    };
    let mut items = Vec::new();
    let mut ordered = Vec::new();
    for f in &model.functions {
        let sh = shared.as_ref().filter(|_| is_tick(f));
        if let (Some(sh), FunctionId::ControlTick) = (sh, f.desc.id) {
            items.push(shared_method(model, f, hoist, sh)?);
        }
        let (item, c) = emit_function(model, f, hoist, sh)?;
        items.push(item);
        ordered.push((f.name.clone(), c));
    }
    Ok((items, ordered))
}

