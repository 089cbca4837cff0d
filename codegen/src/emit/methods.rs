//! The generated methods of `Model`: one per derived function, each from its body
//! ([`super::body`]), in the table's order.
//!
//! `control_tick` and `control_tick_spec` begin with the same statements (the model terms
//! and what reads no setting the spec tick folds in). They are not shared by a private method
//! (or a block) that both call, because that was measured to cost: computing the shared values
//! first and reading them back costs the spec tick 8 instructions per tick more (callgrind:
//! 1752.8 against 1744.8 for `Controller::tick` on FLEBOT II, BENCHMARKS.md "The generated
//! module's layout"), the scheduler no longer interleaving them with their uses.

use std::collections::{HashMap, HashSet};

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

use super::body::{
    guard_checks, input_source, method, order_of, output_writes, parted_body, sections_of,
    signature_params, FnEmitter,
};
use super::{rt, ulit, EmitError, Hoist};
use crate::derive::{Function, Model};
use crate::ir::{Id, Node, OpCount, Var, VarKind};

/// The functions a composed function calls instead of inlining their work, where it reads
/// each of their outputs' entries (`mass_matrix_m11[(0, 1)]`), and the table of sines and
/// cosines of the coordinates it computes once for all of them.
#[derive(Default)]
struct Calls<'a> {
    callees: Vec<&'a Function>,
    reads: HashMap<Id, TokenStream>,
    trig: Vec<Id>,
}

/// How a composed function gets the outputs of the functions it was assembled from, when
/// derivation says so ([`Function::composed_from`]: the forward dynamics of more than
/// [`MAX_LETS`](super::MAX_LETS) operations; a smaller one is one schedule, the shared
/// kinematics computed once): by calling those functions, whose work is then in the module
/// once, not twice.
/// What they share is mostly the sines and cosines of the joints (arm6: 2 587 operations apart
/// against 2 558 in one schedule, but 30 calls of `sin`/`cos` against 10), so each callee is
/// emitted as a body that reads them from a table (`<name>_trig`) and a method that fills the
/// table's entries it reads and calls that body; the composed function fills the table once
/// and calls the bodies (docs/DESIGN.md section 7). A callee is called only when it takes no
/// argument the composed function lacks and its outputs are read.
fn calls_of<'a>(model: &'a Model, f: &Function, hoist: &Hoist) -> Calls<'a> {
    if f.composed_from.is_empty() {
        return Calls::default();
    }
    let g = &model.graph;
    let mut reads = HashMap::new();
    let mut callees = Vec::new();
    for id in &f.composed_from {
        let Some(c) = model.functions.iter().find(|c| c.desc.id == *id) else {
            continue;
        };
        if !c.inputs.iter().all(|i| f.inputs.contains(i)) || (c.fallible && !f.fallible) {
            continue;
        }
        for o in &c.outputs {
            let local = format_ident!("{}_{}", c.name, o.name.to_lowercase());
            for r in 0..o.mat.rows {
                for col in 0..o.mat.cols {
                    let x = o.mat.at(r, col);
                    if matches!(g.node(x), Node::Const(_) | Node::Var(_))
                        || hoist.param_only[x.index()]
                    {
                        continue;
                    }
                    let (rl, cl) = (ulit(r), ulit(col));
                    reads.entry(x).or_insert_with(|| quote!(#local[(#rl, #cl)]));
                }
            }
        }
        callees.push(c);
    }
    // Only the callees whose values the function's own schedule reads.
    let order = g.schedule_until(&f.roots(), |id| reads.contains_key(&id));
    let reached: HashSet<Id> = order.iter().copied().collect();
    reads.retain(|id, _| reached.contains(id));
    callees.retain(|c| c.roots().iter().any(|r| reads.contains_key(r)));
    // The sines and cosines of the coordinates that the callees compute.
    let mut trig: Vec<Id> = callees
        .iter()
        .flat_map(|c| order_of(g, hoist, &c.roots()))
        .filter(|&id| is_coordinate_trig(model, id))
        .collect::<HashSet<Id>>()
        .into_iter()
        .collect();
    trig.sort_unstable();
    Calls {
        callees,
        reads,
        trig,
    }
}

/// `sin` or `cos` of a coordinate (a joint angle or a deflection).
fn is_coordinate_trig(model: &Model, id: Id) -> bool {
    let g = &model.graph;
    let (Node::Sin(a) | Node::Cos(a)) = g.node(id) else {
        return false;
    };
    let Node::Var(v) = g.node(a) else {
        return false;
    };
    matches!(
        g.var_info(v).kind,
        VarKind::Joint(_) | VarKind::Deflection(_)
    )
}

/// `let mut trig = [0.0; N];` and the statements that fill its entries `fill` (indices into
/// `table`) for function `f`, which reads the coordinates.
fn trig_fill(
    model: &Model,
    f: &Function,
    table: &[Id],
    fill: &[usize],
) -> Result<Vec<TokenStream>, EmitError> {
    let g = &model.graph;
    let math = rt("math");
    let n = ulit(table.len());
    let mut stmts = vec![if fill.is_empty() {
        quote!(let trig = [0.0f64; #n];)
    } else {
        quote!(let mut trig = [0.0f64; #n];)
    }];
    for &k in fill {
        let (fname, a) = match g.node(table[k]) {
            Node::Sin(a) => ("sin", a),
            Node::Cos(a) => ("cos", a),
            _ => unreachable!("the table holds sines and cosines"),
        };
        let Node::Var(v) = g.node(a) else {
            unreachable!("of coordinates")
        };
        let src = input_source(f, g.var_info(v))?;
        let (fname, kl) = (format_ident!("{}", fname), ulit(k));
        stmts.push(quote!(trig[#kl] = #math::#fname(#src);));
    }
    Ok(stmts)
}

/// The statements that call `calls`' functions into locals, before the body that reads them.
fn call_statements(
    model: &Model,
    f: &Function,
    calls: &Calls<'_>,
) -> Result<Vec<TokenStream>, EmitError> {
    let na = rt("nalgebra");
    let mut stmts = Vec::new();
    if calls.callees.is_empty() {
        return Ok(stmts);
    }
    let names: Vec<&str> = calls.callees.iter().map(|c| c.name.as_str()).collect();
    stmts.push(crate::comments::comment(&format!(
        "── the outputs of {}, by their generated bodies, with the sines and cosines computed once",
        names.join(", ")
    )));
    let all: Vec<usize> = (0..calls.trig.len()).collect();
    stmts.extend(trig_fill(model, f, &calls.trig, &all)?);
    for c in &calls.callees {
        let locals: Vec<_> = c
            .outputs
            .iter()
            .map(|o| format_ident!("{}_{}", c.name, o.name.to_lowercase()))
            .collect();
        for (o, l) in c.outputs.iter().zip(&locals) {
            let (rl, cl) = (ulit(o.mat.rows), ulit(o.mat.cols));
            stmts.push(quote!(let mut #l = #na::SMatrix::<f64, #rl, #cl>::zeros();));
        }
        let args = c.inputs.iter().map(|i| format_ident!("{}", i.name()));
        let name = format_ident!("{}_trig", c.name);
        let q = if c.fallible { quote!(?) } else { quote!() };
        stmts.push(quote!(self.#name(&trig, #(#args,)* #(&mut #locals),*) #q;));
    }
    Ok(stmts)
}

/// A callee of a composed function: its body reading the table `trig` of sines and cosines
/// (`<name>_trig`, compiled once, called by the method and by the composed function), and the
/// method, which fills the entries of the table that the body reads and calls it.
fn emit_split(
    model: &Model,
    f: &Function,
    hoist: &Hoist,
    table: &[Id],
) -> Result<(TokenStream, OpCount), EmitError> {
    let g = &model.graph;
    // The method's work is what it was inline: the same count.
    let counts = g.op_count_nodes(
        order_of(g, hoist, &f.roots())
            .into_iter()
            .filter(|id| !hoist.index.contains_key(id)),
    );
    let stop: HashSet<Id> = table.iter().copied().collect();
    let mut order = g.schedule_until(&f.roots(), |id| stop.contains(&id));
    order.retain(|id| !hoist.param_only[id.index()] || hoist.index.contains_key(id));
    let reached: HashSet<Id> = order.iter().copied().collect();
    let fill: Vec<usize> = (0..table.len())
        .filter(|&k| reached.contains(&table[k]))
        .collect();
    let mut em = FnEmitter::new(model, hoist, &order);
    for &k in &fill {
        let kl = ulit(k);
        em.names.insert(table[k], quote!(trig[#kl]));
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
    let inner = parted_body(&mut em, &order, &var_source, &finish, &f.roots())?;
    let params = signature_params(model, f, true);
    let n = ulit(table.len());
    let name = format_ident!("{}_trig", f.name);
    let doc = format!(
        " The body of [`Self::{}`], with the sines and cosines of the coordinates read from \
         `trig` (the table the forward dynamics fills once for the functions it calls).",
        f.name
    );
    let inner_fn = if f.fallible {
        quote! {
            #[doc = #doc]
            fn #name(&self, trig: &[f64; #n], #(#params),*) -> Result<(), #singular> {
                #inner
                Ok(())
            }
        }
    } else {
        quote! {
            #[doc = #doc]
            fn #name(&self, trig: &[f64; #n], #(#params),*) {
                #inner
            }
        }
    };
    let mut wrapper = trig_fill(model, f, table, &fill)?;
    let args = f
        .inputs
        .iter()
        .map(|i| format_ident!("{}", i.name()))
        .chain(
            f.outputs
                .iter()
                .map(|o| format_ident!("{}", o.name.to_lowercase())),
        );
    let q = if f.fallible { quote!(?) } else { quote!() };
    wrapper.push(quote!(self.#name(&trig, #(#args),*) #q;));
    let outer = method(f, &params, &quote!(#(#wrapper)*), counts, &singular);
    Ok((
        quote! {
            #outer
            #inner_fn
        },
        counts,
    ))
}

/// One function as a method of the generated `Model` (it reads the hoisted parameter-only
/// values from `self.d`). Returns the method and its op count (of the per-call code: the
/// hoisted work is counted once, in `set_params`).
fn emit_function(
    model: &Model,
    f: &Function,
    hoist: &Hoist,
    calls: &Calls<'_>,
) -> Result<(TokenStream, OpCount), EmitError> {
    let g = &model.graph;
    let order = if calls.reads.is_empty() {
        order_of(g, hoist, &f.roots())
    } else {
        let mut out = g.schedule_until(&f.roots(), |id| calls.reads.contains_key(&id));
        out.retain(|id| !hoist.param_only[id.index()] || hoist.index.contains_key(id));
        out
    };
    // The function's own work and the table of sines and cosines it fills; the callees'
    // bodies are counted in their own methods' counts.
    let counts = g.op_count_nodes(
        order
            .iter()
            .copied()
            .filter(|id| !hoist.index.contains_key(id) && !calls.reads.contains_key(id))
            .chain(calls.trig.iter().copied()),
    );
    let mut em = FnEmitter::new(model, hoist, &order);
    em.names
        .extend(calls.reads.iter().map(|(k, v)| (*k, v.clone())));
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
    let prelude = call_statements(model, f, calls)?;
    let body = quote! {
        #(#prelude)*
        #body
    };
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
    let calls: Vec<Calls<'_>> = model
        .functions
        .iter()
        .map(|f| calls_of(model, f, hoist))
        .collect();
    // The functions another one calls, with the table of sines and cosines it shares.
    let mut split: HashMap<&str, &[Id]> = HashMap::new();
    for c in &calls {
        for callee in &c.callees {
            split.insert(callee.name.as_str(), &c.trig);
        }
    }
    let mut items = Vec::new();
    let mut ordered = Vec::new();
    for (f, c) in model.functions.iter().zip(&calls) {
        let (item, count) = match split.get(f.name.as_str()) {
            Some(table) => emit_split(model, f, hoist, table)?,
            None => emit_function(model, f, hoist, c)?,
        };
        items.push(item);
        ordered.push((f.name.clone(), count));
    }
    Ok((items, ordered))
}
