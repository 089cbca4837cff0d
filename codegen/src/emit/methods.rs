//! The generated methods of `Model`: one per derived function, each from its body
//! ([`super::body`]), in the table's order.
//!
//! `control_tick` and `control_tick_spec` begin with the same statements (the model terms
//! and what reads no setting the spec tick folds in). They are not shared by a private method
//! (or a block) that both call, because that was measured to cost: computing the shared values
//! first and reading them back costs the spec tick 8 instructions per tick more (callgrind:
//! 1752.8 against 1744.8 for `Controller::tick` on FLEBOT II, BENCHMARKS.md "The generated
//! module's layout"), the scheduler no longer interleaving them with their uses.

use proc_macro2::TokenStream;
use quote::quote;

use super::body::{
    guard_checks, input_source, method, order_of, output_writes, parted_body, sections_of,
    signature_params, FnEmitter,
};
use super::{rt, EmitError, Hoist};
use crate::derive::{Function, Model};
use crate::ir::{OpCount, Var};

/// One function as a method of the generated `Model` (it reads the hoisted parameter-only
/// values from `self.d`). Returns the method and its op count (of the per-call code: the
/// hoisted work is counted once, in `set_params`).
fn emit_function(
    model: &Model,
    f: &Function,
    hoist: &Hoist,
) -> Result<(TokenStream, OpCount), EmitError> {
    let g = &model.graph;
    let order = order_of(g, hoist, &f.roots());
    let counts = g.op_count_nodes(
        order
            .iter()
            .copied()
            .filter(|id| !hoist.index.contains_key(id)),
    );
    let mut em = FnEmitter::new(model, hoist, &order);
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
    let body = parted_body(&mut em, &order, &var_source, &finish, &f.roots())?;
    let params = signature_params(model, f, true);
    Ok((method(f, &params, &body, counts, &singular), counts))
}

/// Every function of the model as a method, in the table's order, and each function's op
/// count.
#[allow(clippy::type_complexity)]
pub(super) fn functions(
    model: &Model,
    hoist: &Hoist,
) -> Result<(Vec<TokenStream>, Vec<(String, OpCount)>), EmitError> {
    let mut items = Vec::new();
    let mut ordered = Vec::new();
    for f in &model.functions {
        let (item, c) = emit_function(model, f, hoist)?;
        items.push(item);
        ordered.push((f.name.clone(), c));
    }
    Ok((items, ordered))
}
