//! Name resolution: every name an expression reads must be in scope, with the right shape;
//! definitions are sorted topologically (a cycle is an error); the slots that must be constant
//! may not depend on a coordinate.

use std::collections::BTreeMap;

use super::cx::Cx;
use super::cx::RawDef;
use super::sections::RawPrinted;
use super::Sections;
use crate::diag::{levenshtein, ErrorKind, Severity, Span};
use crate::expr::Expr;
use crate::{Definition, Printed, Value};

#[derive(Clone, Debug)]
pub(super) enum Sym {
    Param,
    Coord,
    /// A definition: its index in the raw list and its length when it is a vector.
    Def(usize, Option<usize>),
    /// `tip`, the vector kinematics.tip (readable by bodies and energies, not by definitions).
    Tip(usize),
}

pub(super) type Scope = BTreeMap<String, Sym>;

/// Parameters and coordinates: the scope that the model's and the transcription's definitions
/// are added to.
pub(super) fn base_scope(s: &Sections) -> Scope {
    let mut scope = Scope::new();
    for p in &s.parameters {
        scope.insert(p.name.clone(), Sym::Param);
    }
    for c in s.coords.joints.iter().chain(&s.coords.deflections) {
        scope.insert(c.name.clone(), Sym::Coord);
    }
    scope
}

/// The names an expression reads, with their spans and indices.
fn names(e: &Expr) -> Vec<(String, Span, Option<usize>)> {
    let mut ns = Vec::new();
    e.names(&mut ns);
    ns
}

/// The names a value reads, entry by entry.
fn value_names(v: &Value) -> Vec<(String, Span, Option<usize>)> {
    let mut ns = Vec::new();
    for e in v.entries() {
        e.names(&mut ns);
    }
    ns
}

/// Whether an expression depends on a coordinate: directly, through a definition that does,
/// or through `tip` when the tip does (`tip_depends`).
fn reads_coordinate(e: &Expr, scope: &Scope, defs: &[Definition], tip_depends: bool) -> bool {
    names(e).iter().any(|(n, _, _)| match scope.get(n) {
        Some(Sym::Coord) => true,
        Some(Sym::Def(_, _)) => defs
            .iter()
            .any(|d| &d.name == n && d.depends_on_coordinates),
        Some(Sym::Tip(_)) => tip_depends,
        _ => false,
    })
}

/// Resolve the model: its definitions, the name `tip`, and every slot.
pub(super) fn model(
    cx: &mut Cx,
    s: &Sections,
    defs: Vec<RawDef>,
    scope: &mut Scope,
) -> Vec<Definition> {
    let definitions = resolve_defs(cx, scope, defs, Severity::Error, &mut Vec::new());
    if let Some(first) = cx.names.get("tip").copied() {
        let at = cx.loc(first);
        cx.error(
            ErrorKind::DuplicateName,
            first,
            format!(
                "`tip` is the name of kinematics.tip (first used at {at}); choose another name"
            ),
        );
    }
    scope.insert("tip".to_string(), Sym::Tip(s.tip.len()));
    let tip_depends = s
        .tip
        .iter()
        .any(|e| reads_coordinate(e, scope, &definitions, false));
    let slots = Slots {
        scope,
        definitions: &definitions,
        tip_depends,
    };
    slots.check_all(cx, s);
    definitions
}

/// Checks the expressions of the model's slots against the scope.
struct Slots<'a> {
    scope: &'a Scope,
    definitions: &'a [Definition],
    tip_depends: bool,
}

impl Slots<'_> {
    fn check(&self, cx: &mut Cx, e: &Expr, what: &str, constant: bool) {
        check_refs(cx, e, self.scope, Severity::Error, &mut Vec::new());
        if constant && reads_coordinate(e, self.scope, self.definitions, self.tip_depends) {
            cx.error_help(
                ErrorKind::NotConstant,
                e.span,
                format!("{what} must be constant but depends on a coordinate"),
                "use parameters and definitions of parameters only",
            );
        }
    }

    fn check_all(&self, cx: &mut Cx, s: &Sections) {
        for e in &s.tip {
            // The tip may not read itself.
            if let Some((_, span, _)) = names(e).iter().find(|(n, _, _)| n == "tip") {
                cx.error(
                    ErrorKind::CyclicDefinition,
                    *span,
                    "kinematics.tip reads `tip`: cyclic definition",
                );
            }
            self.check(cx, e, "kinematics.tip", false);
        }
        if let Some(c) = &s.chain {
            for (e, what) in &c.constants {
                self.check(cx, e, what, true);
            }
        }
        for b in &s.bodies {
            self.check(cx, &b.mass, &format!("body `{}` mass", b.name), true);
            for e in b.inertia.iter().flatten() {
                self.check(cx, e, &format!("body `{}` inertia", b.name), true);
            }
            for e in &b.position {
                self.check(cx, e, &format!("body `{}` position", b.name), false);
            }
        }
        for e in &s.rotors {
            self.check(cx, e, "rotor inertia", true);
        }
        if let Some(e) = &s.energy.elastic {
            self.check(cx, e, "energy.elastic", false);
        }
        for e in &s.energy.gravity {
            self.check(cx, e, "energy.gravity", true);
        }
        if let Some(a) = &s.actuators {
            for e in a.psi.iter().chain(&a.omega) {
                self.check(cx, e, "actuator constant", true);
            }
        }
        if let Some(c) = &s.controller {
            self.check(cx, &c.scale, "controller.scale", true);
        }
    }
}

/// Resolve the printed transcription in its own scope (parameters, coordinates and its own
/// definitions); unknown names are warnings, collected in `undefined`.
pub(super) fn printed(cx: &mut Cx, base: &Scope, raw: RawPrinted) -> Printed {
    let mut pscope = base.clone();
    let mut undefined = Vec::new();
    let definitions = resolve_defs(
        cx,
        &mut pscope,
        raw.definitions,
        Severity::Warning,
        &mut undefined,
    );
    let mut quantities = Vec::new();
    for (n, span, value) in raw.quantities {
        for e in value.entries() {
            check_refs(cx, e, &pscope, Severity::Warning, &mut undefined);
        }
        quantities.push(Definition {
            name: n,
            span,
            value,
            depends_on_coordinates: true,
        });
    }
    Printed {
        source: raw.source,
        definitions,
        quantities,
        undefined,
    }
}

/// Check every name an expression reads against the scope. Unknown names are reported with
/// `unknown` severity (errors in the model, warnings in a transcription) and collected.
fn check_refs(
    cx: &mut Cx,
    e: &Expr,
    scope: &Scope,
    unknown: Severity,
    undefined: &mut Vec<(String, Span)>,
) {
    for (n, span, idx) in names(e) {
        match (scope.get(&n), idx) {
            (None, _) => {
                let help = suggest(&n, scope.keys()).map(|s| format!("did you mean `{s}`?"));
                let msg = format!("unknown symbol `{n}`");
                let msg = if unknown == Severity::Warning {
                    format!("{msg} (kept as printed; the transcription cannot be evaluated where it is used)")
                } else {
                    msg
                };
                cx.push(unknown, ErrorKind::UnknownSymbol, span, msg, help);
                undefined.push((n, span));
            }
            (Some(Sym::Def(_, Some(len)) | Sym::Tip(len)), None) => cx.error_help(
                ErrorKind::Shape,
                span,
                format!("`{n}` is a vector of {len} entries, used as a scalar"),
                format!("write {n}[i] with 0 <= i < {len}"),
            ),
            (Some(Sym::Def(_, Some(len)) | Sym::Tip(len)), Some(i)) if i >= *len => cx.error(
                ErrorKind::Shape,
                span,
                format!("index {i} is out of range for `{n}`, a vector of {len} entries"),
            ),
            (Some(Sym::Def(_, None)) | Some(Sym::Param) | Some(Sym::Coord), Some(_)) => cx.error(
                ErrorKind::Shape,
                span,
                format!("`{n}` is a scalar and cannot be indexed"),
            ),
            _ => {}
        }
    }
}

fn suggest<'a>(n: &str, cands: impl Iterator<Item = &'a String>) -> Option<&'a String> {
    let mut best: Option<(usize, &String)> = None;
    for c in cands {
        let d = levenshtein(n, c);
        if d <= 2 && d < n.len() && best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, c));
        }
    }
    best.map(|(_, c)| c)
}

/// Resolve a list of definitions in `scope`: check names, detect cycles, sort topologically.
fn resolve_defs(
    cx: &mut Cx,
    scope: &mut Scope,
    raw: Vec<RawDef>,
    unknown: Severity,
    undefined: &mut Vec<(String, Span)>,
) -> Vec<Definition> {
    bind_defs(cx, scope, &raw, unknown);
    for (_, _, v) in &raw {
        for e in v.entries() {
            check_refs(cx, e, scope, unknown, undefined);
        }
    }
    // Dependency edges between definitions, and which read a coordinate directly.
    let (deps, direct_coord): (Vec<Vec<usize>>, Vec<bool>) = raw
        .iter()
        .map(|(_, _, v)| {
            let ns = value_names(v);
            let mut d: Vec<usize> = ns
                .iter()
                .filter_map(|(n, _, _)| match scope.get(n) {
                    Some(Sym::Def(j, _)) => Some(*j),
                    _ => None,
                })
                .collect();
            d.sort_unstable();
            d.dedup();
            let coord = ns
                .iter()
                .any(|(n, _, _)| matches!(scope.get(n), Some(Sym::Coord)));
            (d, coord)
        })
        .unzip();
    let order = topological_order(cx, &raw, &deps);
    let mut depends = vec![false; raw.len()];
    for &i in &order {
        depends[i] = direct_coord[i] || deps[i].iter().any(|&j| depends[j]);
    }
    let mut raw: Vec<Option<RawDef>> = raw.into_iter().map(Some).collect();
    order
        .into_iter()
        .filter_map(|i| {
            raw[i].take().map(|(name, span, value)| Definition {
                name,
                span,
                value,
                depends_on_coordinates: depends[i],
            })
        })
        .collect()
}

/// Add the definitions to the scope (in a transcription, one may not shadow a parameter or a
/// coordinate; in the model, duplicates were reported when the names were declared).
fn bind_defs(cx: &mut Cx, scope: &mut Scope, raw: &[RawDef], unknown: Severity) {
    for (i, (n, span, v)) in raw.iter().enumerate() {
        if scope.contains_key(n) {
            if unknown == Severity::Warning {
                cx.error(
                    ErrorKind::DuplicateName,
                    *span,
                    format!("printed definition `{n}` shadows a parameter or coordinate"),
                );
            }
            continue;
        }
        let len = match v {
            Value::Vector(x) => Some(x.len()),
            _ => None,
        };
        scope.insert(n.clone(), Sym::Def(i, len));
    }
}

/// The definitions in an order where each comes after the ones it reads (iterative DFS); the
/// first cycle found is reported.
fn topological_order(cx: &mut Cx, raw: &[RawDef], deps: &[Vec<usize>]) -> Vec<usize> {
    // 0 = new, 1 = on stack, 2 = done.
    let mut state = vec![0u8; raw.len()];
    let mut order = Vec::new();
    let mut reported = false;
    for start in 0..raw.len() {
        if state[start] != 0 {
            continue;
        }
        let mut stack: Vec<(usize, usize)> = vec![(start, 0)];
        state[start] = 1;
        while let Some(&mut (node, ref mut next)) = stack.last_mut() {
            if *next < deps[node].len() {
                let child = deps[node][*next];
                *next += 1;
                match state[child] {
                    0 => {
                        state[child] = 1;
                        stack.push((child, 0));
                    }
                    1 if !reported => {
                        let pos = stack.iter().position(|(n, _)| *n == child).unwrap_or(0);
                        let mut path: Vec<&str> = stack[pos..]
                            .iter()
                            .map(|(n, _)| raw[*n].0.as_str())
                            .collect();
                        path.push(&raw[child].0);
                        cx.error(
                            ErrorKind::CyclicDefinition,
                            raw[child].1,
                            format!("cyclic definition: {}", path.join(" -> ")),
                        );
                        reported = true;
                    }
                    _ => {}
                }
            } else {
                state[node] = 2;
                order.push(node);
                stack.pop();
            }
        }
    }
    order
}
