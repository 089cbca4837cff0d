//! One function per section of the spec: each reads its table, reports what is wrong in it,
//! and returns what it found (the names it declares go into the main scope as it reads them).

use toml::de::{DeTable, DeValue};

use super::chain::Build;
use super::cx::{sp, valid_ident, Coordinates, Cx, RawDef, V};
use crate::diag::{ErrorKind, Span};
use crate::expr::Expr;
use crate::{Actuators, Body, Coord, Parameter};

/// The top-level keys of a spec.
pub(super) const SECTIONS: [&str; 12] = [
    "model",
    "coordinates",
    "parameters",
    "definitions",
    "chain",
    "kinematics",
    "bodies",
    "rotors",
    "energy",
    "actuators",
    "controller",
    "printed",
];

/// `[model]`: the name (an identifier: it names the generated module), title and reference.
pub(super) struct Model {
    pub(super) name: String,
    pub(super) title: Option<String>,
    pub(super) reference: Option<String>,
}

pub(super) fn model(cx: &mut Cx, root: &DeTable<'_>) -> Model {
    let mut out = Model {
        name: String::from("model"),
        title: None,
        reference: None,
    };
    let Some((ks, t)) = cx.section(root, "model", true) else {
        return out;
    };
    cx.check_keys(t, "[model]", &["name", "title", "reference"]);
    if let Some((_, n)) = cx.req(t, "name", "[model]", ks) {
        if let Some(s) = cx.string(n, "model.name") {
            if valid_ident(&s) && syn::parse_str::<syn::Ident>(&s).is_ok() {
                out.name = s;
            } else {
                cx.error(
                    ErrorKind::InvalidName,
                    sp(n),
                    format!("model.name `{s}` is not an identifier or is a Rust keyword (it names the generated module)"),
                );
            }
        }
    }
    out.title = cx
        .get(t, "title")
        .and_then(|(_, v)| cx.string(v, "model.title"));
    out.reference = cx
        .get(t, "reference")
        .and_then(|(_, v)| cx.string(v, "model.reference"));
    out
}

pub(super) fn coordinates(cx: &mut Cx, root: &DeTable<'_>) -> Coordinates {
    let mut out = Coordinates::default();
    let Some((ks, t)) = cx.section(root, "coordinates", true) else {
        return out;
    };
    cx.check_keys(t, "[coordinates]", &["joints", "deflections"]);
    if let Some((names, n)) = coordinate_list(cx, t, ks, "joints") {
        (out.joints, out.n_r) = (names, n);
    }
    if let Some((names, n)) = coordinate_list(cx, t, ks, "deflections") {
        (out.deflections, out.n_f) = (names, n);
    }
    // A pre-check of the derivation's size, before any work: the derivation's own budget
    // (flebot-codegen's `budget`) bounds the rest.
    let max = crate::limits::MAX_COORDINATES;
    if out.n_r + out.n_f > max {
        cx.error_help(
            ErrorKind::Limit,
            ks,
            format!(
                "{} joints and {} deflections: at most {max} coordinates",
                out.n_r, out.n_f
            ),
            "the derivation's work grows with a high power of the coordinates; lock joints or \
             drop deflections (README \"Limits and failure behaviour\")",
        );
    }
    out
}

/// The valid names of `coordinates.key`, and how many entries it has.
fn coordinate_list(
    cx: &mut Cx,
    t: &DeTable<'_>,
    ks: Span,
    key: &str,
) -> Option<(Vec<Coord>, usize)> {
    let (_, a) = cx.req(t, key, "[coordinates]", ks)?;
    let arr = cx.array(a, &format!("coordinates.{key}"))?;
    // A rigid arm has no deflections; every arm has a joint.
    if arr.is_empty() && key == "joints" {
        cx.error(
            ErrorKind::Shape,
            sp(a),
            format!("coordinates.{key} is empty"),
        );
    }
    let mut out = Vec::new();
    for e in arr.iter() {
        if let Some(s) = cx.string(e, &format!("a name in coordinates.{key}")) {
            if cx.declare(&s, sp(e)) {
                out.push(Coord {
                    name: s,
                    span: sp(e),
                });
            }
        }
    }
    Some((out, arr.len()))
}

/// `[parameters]`: numbers, or tables { value, unit, source, printed, note, runtime }.
pub(super) fn parameters(cx: &mut Cx, root: &DeTable<'_>) -> Vec<Parameter> {
    let mut out = Vec::new();
    let Some((_, t)) = cx.section(root, "parameters", true) else {
        return out;
    };
    for (k, pv) in cx.entries(t) {
        if let Some(p) = parameter(cx, k.get_ref(), sp(k), pv) {
            if cx.declare(&p.name, p.span) {
                out.push(p);
            }
        }
    }
    out
}

fn parameter(cx: &mut Cx, name: &str, span: Span, pv: &V<'_>) -> Option<Parameter> {
    let what = format!("parameter `{name}`");
    let mut p = Parameter {
        name: name.to_string(),
        span,
        value: 0.0,
        value_span: sp(pv),
        unit: None,
        unit_span: None,
        source: None,
        printed: None,
        note: None,
        runtime: false,
    };
    match pv.get_ref() {
        DeValue::Table(pt) => parameter_table(cx, pt, &what, &mut p)?,
        DeValue::Integer(_) | DeValue::Float(_) => p.value = cx.number(pv, &what)?,
        other => {
            cx.error(
                ErrorKind::WrongType,
                sp(pv),
                format!(
                    "{what} must be a number or a table {{ value, unit, source }}, found {}",
                    other.type_str()
                ),
            );
            return None;
        }
    }
    Some(p)
}

/// The fields of a parameter written as a table; `None` when it has no valid value.
fn parameter_table(cx: &mut Cx, pt: &DeTable<'_>, what: &str, p: &mut Parameter) -> Option<()> {
    cx.check_keys(
        pt,
        what,
        &["value", "unit", "source", "printed", "note", "runtime"],
    );
    if let Some((_, rv)) = cx.get(pt, "runtime") {
        p.runtime = cx.boolean(rv, &format!("{what} runtime")).unwrap_or(false);
    }
    let (_, vv) = cx.req(pt, "value", what, p.span)?;
    p.value = cx.number(vv, &format!("{what} value"))?;
    p.value_span = sp(vv);
    if let Some((unit, at)) = cx.get(pt, "unit").and_then(|(_, u)| cx.text(u, "unit")) {
        (p.unit, p.unit_span) = (Some(unit), Some(at));
    }
    p.source = cx
        .get(pt, "source")
        .and_then(|(_, u)| cx.string(u, "source"));
    p.printed = cx
        .get(pt, "printed")
        .and_then(|(_, u)| cx.number(u, "printed"));
    p.note = cx.get(pt, "note").and_then(|(_, u)| cx.string(u, "note"));
    Some(())
}

/// `[definitions]`: scalars and vectors of expressions.
pub(super) fn definitions(cx: &mut Cx, root: &DeTable<'_>) -> Vec<RawDef> {
    let mut out = Vec::new();
    let Some((_, t)) = cx.section(root, "definitions", false) else {
        return out;
    };
    for (k, dv) in cx.entries(t) {
        let dname = k.get_ref().to_string();
        let val = cx.value(dv, &format!("definition `{dname}`"), false);
        if cx.declare(&dname, sp(k)) {
            if let Some(val) = val {
                out.push((dname, sp(k), val));
            }
        }
    }
    out
}

/// `[kinematics]`: the tip position (optional with a `[chain]`, whose tip frame's origin it is
/// then). Any dimension: the model functions need none in particular; the Cartesian
/// controller needs as many entries as joints and says so when built.
pub(super) fn kinematics(cx: &mut Cx, root: &DeTable<'_>, chain: bool) -> Option<Vec<Expr>> {
    let (ks, t) = cx.section(root, "kinematics", !chain)?;
    cx.check_keys(t, "[kinematics]", &["tip"]);
    let (_, tv) = cx.req(t, "tip", "[kinematics]", ks)?;
    let tip = cx.expr_vec(tv, "kinematics.tip", None)?;
    if tip.is_empty() {
        cx.error(ErrorKind::Shape, sp(tv), "kinematics.tip is empty");
    }
    Some(tip)
}

/// `[[bodies]]`: point masses, each with a position of `m` entries, or bodies on a chain frame
/// (`frame`, `position` an offset in it, `inertia` a 3×3 tensor about the centre of mass).
pub(super) fn bodies(cx: &mut Cx, root: &DeTable<'_>, m: usize, frames: &[String]) -> Vec<Body> {
    let mut out = Vec::new();
    let Some((_, v)) = cx.req(root, "bodies", "the spec", Span::new(0, 0)) else {
        return out;
    };
    let Some(a) = cx.array(v, "[[bodies]]") else {
        return out;
    };
    for (i, b) in a.iter().enumerate() {
        out.extend(body(cx, i, b, m, frames));
    }
    out
}

fn body(cx: &mut Cx, i: usize, b: &V<'_>, m: usize, frames: &[String]) -> Option<Body> {
    let bt = cx.table(b, &format!("bodies[{i}]"))?;
    cx.check_keys(
        bt,
        "[[bodies]]",
        &["name", "mass", "position", "frame", "inertia"],
    );
    let bname = cx
        .get(bt, "name")
        .and_then(|(_, n)| cx.string(n, "body name"))
        .unwrap_or_else(|| format!("body{i}"));
    let what = format!("body `{bname}`");
    let mass = cx
        .req(bt, "mass", &what, sp(b))
        .and_then(|(_, mv)| cx.expr(mv, &format!("{what} mass")));
    let frame = match cx.get(bt, "frame") {
        None => None,
        Some((_, fv)) => {
            let f = cx.string(fv, &format!("{what} frame"))?;
            if f != "base" && !frames.contains(&f) {
                cx.error_help(
                    ErrorKind::UnknownSymbol,
                    sp(fv),
                    format!("{what} frame `{f}` is not a frame of the chain"),
                    "a body's frame is \"base\" or a joint, fixed frame or beam of [chain]",
                );
                return None;
            }
            Some(f)
        }
    };
    let pos = match (&frame, cx.get(bt, "position")) {
        // On a frame, the position is an offset in it (its origin by default).
        (Some(_), Some((_, pv))) => cx.expr_vec(
            pv,
            &format!("{what} position"),
            Some((3, "x, y, z in its frame")),
        ),
        (Some(_), None) => Some(vec![Build { span: sp(b) }.num(0.0); 3]),
        (None, _) => cx.req(bt, "position", &what, sp(b)).and_then(|(_, pv)| {
            cx.expr_vec(
                pv,
                &format!("{what} position"),
                Some((m, "the dimension of the tip")),
            )
        }),
    };
    let inertia = match cx.get(bt, "inertia") {
        None => None,
        Some((_, iv)) => {
            if frame.is_none() {
                cx.error_help(
                    ErrorKind::Shape,
                    sp(iv),
                    format!("{what} has an inertia tensor but no frame"),
                    "a rigid body's orientation is its frame's: add frame = \"…\" (a frame of [chain], or \"base\")",
                );
                return None;
            }
            Some(inertia_tensor(cx, iv, &what)?)
        }
    };
    let (mass, offset) = (mass?, pos?);
    let (position, rotation, offset) = match &frame {
        Some(f) => {
            let at = super::chain::attach(f, &offset, sp(b));
            (
                at.position,
                inertia.as_ref().map(|_| at.rotation),
                Some(offset),
            )
        }
        None => (offset, None, None),
    };
    Some(Body {
        name: bname,
        span: sp(b),
        mass,
        position,
        frame,
        offset,
        inertia,
        rotation,
    })
}

/// `inertia = [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]`, row-major; the symmetry is
/// checked on the values (consts.rs).
fn inertia_tensor(cx: &mut Cx, iv: &V<'_>, what: &str) -> Option<Vec<Expr>> {
    let w = format!("{what} inertia");
    let rows = cx.array(iv, &w)?;
    if rows.len() != 3 {
        cx.error(
            ErrorKind::Shape,
            sp(iv),
            format!("{w} has {} rows, expected 3 (a 3×3 tensor)", rows.len()),
        );
        return None;
    }
    let mut out = Vec::with_capacity(9);
    for (i, r) in rows.iter().enumerate() {
        out.extend(cx.expr_vec(r, &format!("{w} row {}", i + 1), Some((3, "a 3×3 tensor")))?);
    }
    Some(out)
}

/// `[rotors]`: the rotor inertia of each joint (none when the section is absent).
pub(super) fn rotors(cx: &mut Cx, root: &DeTable<'_>, n_r: usize) -> Vec<Expr> {
    let Some((ks, t)) = cx.section(root, "rotors", false) else {
        return Vec::new();
    };
    cx.check_keys(t, "[rotors]", &["inertia"]);
    let Some((_, iv)) = cx.req(t, "inertia", "[rotors]", ks) else {
        return Vec::new();
    };
    cx.expr_vec(iv, "rotors.inertia", Some((n_r, "one per joint")))
        .unwrap_or_default()
}

/// `[energy]`: the elastic energy and the gravity vector.
pub(super) struct Energy {
    pub(super) elastic: Option<Expr>,
    pub(super) gravity: Vec<Expr>,
}

pub(super) fn energy(
    cx: &mut Cx,
    root: &DeTable<'_>,
    n_f: usize,
    m: usize,
    beams: Option<Expr>,
) -> Energy {
    let mut out = Energy {
        elastic: None,
        gravity: Vec::new(),
    };
    let Some((ks, t)) = cx.section(root, "energy", true) else {
        return out;
    };
    cx.check_keys(t, "[energy]", &["elastic", "gravity"]);
    // A rigid arm (no deflections) stores no elastic energy, and the chain's beams may give
    // it: the key may then be left out.
    let given = cx.get(t, "elastic").is_some();
    if let (false, Some(e)) = (given, beams) {
        out.elastic = Some(e);
    } else if n_f == 0 && !given {
        out.elastic = Some(Expr {
            kind: crate::ExprKind::Num(0.0),
            span: ks,
        });
    } else if let Some((_, ev)) = cx.req(t, "elastic", "[energy]", ks) {
        out.elastic = cx.expr(ev, "energy.elastic");
    }
    if let Some((_, gv)) = cx.req(t, "gravity", "[energy]", ks) {
        out.gravity = cx
            .expr_vec(gv, "energy.gravity", Some((m, "the dimension of the tip")))
            .unwrap_or_default();
    }
    out
}

/// `[actuators]`: the driver constants Psi and Omega of eq (11), one per joint.
pub(super) fn actuators(cx: &mut Cx, root: &DeTable<'_>, n_r: usize) -> Option<Actuators> {
    let (ks, t) = cx.section(root, "actuators", false)?;
    cx.check_keys(t, "[actuators]", &["psi", "omega"]);
    let mut constants = |key: &str| {
        let (_, x) = cx.req(t, key, "[actuators]", ks)?;
        cx.expr_vec(x, &format!("actuators.{key}"), Some((n_r, "one per joint")))
    };
    let psi = constants("psi");
    let omega = constants("omega");
    Some(Actuators {
        psi: psi?,
        omega: omega?,
    })
}

/// `[printed]` before resolution: its source, definitions and quantities.
pub(super) struct RawPrinted {
    pub(super) source: Option<String>,
    pub(super) definitions: Vec<RawDef>,
    pub(super) quantities: Vec<RawDef>,
}

pub(super) fn printed(cx: &mut Cx, root: &DeTable<'_>) -> Option<RawPrinted> {
    let (_, t) = cx.section(root, "printed", false)?;
    cx.check_keys(t, "[printed]", &["source", "definitions", "quantities"]);
    let source = cx
        .get(t, "source")
        .and_then(|(_, s)| cx.string(s, "printed.source"));
    let definitions = printed_values(cx, t, "definitions", false);
    let quantities = printed_values(cx, t, "quantities", true);
    Some(RawPrinted {
        source,
        definitions,
        quantities,
    })
}

/// The named values of `[printed.key]` (names are not declared: the transcription has a scope
/// of its own).
fn printed_values(cx: &mut Cx, t: &DeTable<'_>, key: &str, allow_matrix: bool) -> Vec<RawDef> {
    let mut out = Vec::new();
    let Some((_, dv)) = cx.get(t, key) else {
        return out;
    };
    let Some(dt) = cx.table(dv, &format!("[printed.{key}]")) else {
        return out;
    };
    for (k, x) in cx.entries(dt) {
        let n = k.get_ref().to_string();
        if !valid_ident(&n) {
            cx.error(
                ErrorKind::InvalidName,
                sp(k),
                format!("`{n}` is not a valid name"),
            );
            continue;
        }
        if let Some(val) = cx.value(x, &format!("printed `{n}`"), allow_matrix) {
            out.push((n, sp(k), val));
        }
    }
    out
}
