//! `[controller]`: the sampling period, the scale factor k, the closed-loop poles, the gains and
//! the optional limits, each read and checked by a function of its own.

use toml::de::{DeTable, DeValue};

use super::cx::{sp, Cx, V};
use crate::diag::{ErrorKind, Span, TextSpan};
use crate::expr::Expr;
use crate::{Controller, PolePair, Posture};

const KEYS: [&str; 9] = [
    "Ts",
    "scale",
    "poles",
    "KP",
    "KI",
    "voltage_limit",
    "singularity_threshold",
    "posture",
    "posture_gain",
];

/// `[controller]` of a spec whose task has `m` coordinates and `n_r` joints (`pose`: the
/// span of `chain.task = "pose"`, for a pose task).
pub(super) fn controller(
    cx: &mut Cx,
    root: &DeTable<'_>,
    n_f: usize,
    m: usize,
    n_r: usize,
    pose: Option<Span>,
) -> Option<Controller> {
    let (ks, t) = cx.section(root, "controller", true)?;
    cx.check_keys(t, "[controller]", &KEYS);
    let ts = cx
        .req(t, "Ts", "[controller]", ks)
        .and_then(|(_, v)| sampling_period(cx, v));
    let scale = scale(cx, t, ks, n_f);
    let poles = cx
        .req(t, "poles", "[controller]", ks)
        .and_then(|(_, v)| poles(cx, v, n_f));
    let kp = gains(cx, t, ks, "KP", m);
    let ki = gains(cx, t, ks, "KI", m);
    let voltage_limit = optional_positive(cx, t, "voltage_limit");
    let singularity_threshold = optional_positive(cx, t, "singularity_threshold");
    let posture = posture(cx, t, n_r, m, pose);
    let (ts, scale, (poles, poles_span), kp, ki) = (ts?, scale?, poles?, kp?, ki?);
    Some(Controller {
        ts: ts.value,
        ts_span: ts.span,
        ts_unit_span: ts.unit.as_ref().map(|(_, at)| *at),
        ts_unit: ts.unit.map(|(u, _)| u),
        scale,
        poles,
        poles_span,
        kp,
        ki,
        voltage_limit,
        singularity_threshold,
        posture: posture?,
    })
}

/// Whether `[controller]` writes a posture (the loader's warning on a redundant pose task).
pub(super) fn has_posture(root: &DeTable<'_>) -> bool {
    let is = |k: &super::cx::Key<'_>, name: &str| k.get_ref() == name;
    root.iter()
        .find(|(k, _)| is(k, "controller"))
        .and_then(|(_, v)| match v.get_ref() {
            DeValue::Table(t) => Some(t),
            _ => None,
        })
        .is_some_and(|t| t.iter().any(|(k, _)| is(k, "posture")))
}

/// `controller.posture` (rad, one per joint) and `controller.posture_gain` (1/s, >= 0), given
/// together: the spare joints' objective of a redundant pose task (n_r > 6, DESIGN 3e),
/// refused where there is no spare joint (a posture there could have no effect). `None`
/// inside: an error was reported; `Some(None)`: no posture.
fn posture(
    cx: &mut Cx,
    t: &DeTable<'_>,
    n_r: usize,
    m: usize,
    pose: Option<Span>,
) -> Option<Option<Posture>> {
    let theta = cx.get(t, "posture");
    let gain = cx.get(t, "posture_gain");
    let (theta, gain) = match (theta, gain) {
        (None, None) => return Some(None),
        (Some((_, v)), None) | (None, Some((_, v))) => {
            let (given, missing) = if theta.is_some() {
                ("posture", "posture_gain")
            } else {
                ("posture_gain", "posture")
            };
            cx.error_help(
                ErrorKind::MissingKey,
                sp(v),
                format!("controller.{given} is given without controller.{missing}"),
                "the posture objective is the pair: posture = [rad, one per joint] and posture_gain = k0 (1/s)",
            );
            return None;
        }
        (Some((_, a)), Some((_, b))) => (a, b),
    };
    if pose.is_none() || n_r <= m {
        let task = if pose.is_some() { "pose" } else { "position" };
        cx.error_help(
            ErrorKind::BadSetting,
            sp(theta),
            format!(
                "controller.posture: the arm has no spare joint ({n_r} joints for a {task} task of {m} coordinates), so a posture objective could have no effect"
            ),
            "a posture is for a redundant pose task (chain.task = \"pose\" on more than six joints): remove posture and posture_gain",
        );
        return None;
    }
    let th = cx.numbers(
        theta,
        "controller.posture",
        n_r,
        "the posture, rad, one per joint",
    );
    let k0 = cx.number(gain, "controller.posture_gain");
    let k0 = match k0 {
        Some(k) if k < 0.0 => {
            cx.error_help(
                ErrorKind::BadSetting,
                sp(gain),
                format!("controller.posture_gain = {k}: the posture gain must be >= 0 (1/s)"),
                "a negative gain drives the spare joints away from the posture",
            );
            None
        }
        k => k,
    };
    Some(Some(Posture {
        theta: th?,
        gain: k0?,
        span: sp(theta),
    }))
}

/// `controller.Ts`, a number or a table { value, unit, source }.
struct Ts {
    value: f64,
    span: Span,
    unit: Option<(String, TextSpan)>,
}

fn sampling_period(cx: &mut Cx, v: &V<'_>) -> Option<Ts> {
    let (value, span, unit) = match v.get_ref() {
        DeValue::Table(tt) => {
            cx.check_keys(tt, "controller.Ts", &["value", "unit", "source"]);
            let (_, vv) = cx.req(tt, "value", "controller.Ts", sp(v))?;
            let x = cx.number(vv, "controller.Ts")?;
            (x, sp(vv), ts_unit(cx, tt))
        }
        _ => (cx.number(v, "controller.Ts")?, sp(v), None),
    };
    if value <= 0.0 {
        cx.error(
            ErrorKind::BadSetting,
            span,
            format!("controller.Ts = {value}: the sampling period must be > 0 s"),
        );
        return None;
    }
    Some(Ts { value, span, unit })
}

/// The unit of `controller.Ts`, when it is a string (the unit analysis checks it; any other
/// value is not read).
fn ts_unit(cx: &mut Cx, tt: &DeTable<'_>) -> Option<(String, TextSpan)> {
    match cx.get(tt, "unit")? {
        (_, u) if matches!(u.get_ref(), DeValue::String(_)) => cx.text(u, "controller.Ts unit"),
        _ => None,
    }
}

/// The scale factor k only scales the fast subsystem: a rigid arm needs none.
fn scale(cx: &mut Cx, t: &DeTable<'_>, ks: Span, n_f: usize) -> Option<Expr> {
    if n_f == 0 && cx.get(t, "scale").is_none() {
        return Some(Expr {
            kind: crate::ExprKind::Num(1.0),
            span: ks,
        });
    }
    cx.req(t, "scale", "[controller]", ks)
        .and_then(|(_, v)| cx.expr(v, "controller.scale"))
}

/// `controller.poles`: one pair [re, im] per deflection, strictly inside the unit circle.
fn poles(cx: &mut Cx, v: &V<'_>, n_f: usize) -> Option<(Vec<PolePair>, Span)> {
    let a = cx.array(v, "controller.poles")?;
    if a.len() != n_f {
        cx.error_help(
            ErrorKind::Shape,
            sp(v),
            format!(
                "controller.poles has {} pairs, expected {n_f} (one per deflection)",
                a.len()
            ),
            "write one [re, im] pair per deflection: the poles re +- im j",
        );
        return None;
    }
    let mut out = Vec::new();
    let mut ok = true;
    for (i, p) in a.iter().enumerate() {
        match pole(cx, i, p) {
            Some(pair) => out.push(pair),
            None => ok = false,
        }
    }
    ok.then(|| (out, sp(v)))
}

fn pole(cx: &mut Cx, i: usize, p: &V<'_>) -> Option<PolePair> {
    let nums = cx.numbers(p, &format!("controller.poles[{i}]"), 2, "[re, im]")?;
    let r = nums[0].hypot(nums[1]);
    if r >= 1.0 {
        cx.error_help(
            ErrorKind::BadSetting,
            sp(p),
            format!(
                "controller.poles[{i}] = {} +- {}j has modulus {r:.6}: poles must lie strictly inside the unit circle",
                nums[0], nums[1]
            ),
            "a discrete-time pole z is stable only for |z| < 1",
        );
        return None;
    }
    Some(PolePair {
        re: nums[0],
        im: nums[1],
        span: sp(p),
    })
}

/// The diagonal of `controller.key` (KP or KI), one positive entry per tip coordinate.
fn gains(cx: &mut Cx, t: &DeTable<'_>, ks: Span, key: &str, m: usize) -> Option<Vec<f64>> {
    let (_, v) = cx.req(t, key, "[controller]", ks)?;
    let g = cx.numbers(
        v,
        &format!("controller.{key}"),
        m,
        "the diagonal, one per tip coordinate",
    )?;
    if let Some(i) = g.iter().position(|x| *x <= 0.0) {
        // Point at the offending entry, not at the whole array.
        let at = v
            .get_ref()
            .as_array()
            .and_then(|a| a.get(i))
            .map_or(sp(v), sp);
        cx.error(
            ErrorKind::BadSetting,
            at,
            format!("controller.{key}[{i}] = {}: the gain must be positive definite (every diagonal entry > 0)", g[i]),
        );
        return None;
    }
    Some(g)
}

/// An optional setting that must be > 0 when given.
fn optional_positive(cx: &mut Cx, t: &DeTable<'_>, key: &str) -> Option<f64> {
    let (_, v) = cx.get(t, key)?;
    let x = cx.number(v, &format!("controller.{key}"))?;
    if x <= 0.0 {
        cx.error(
            ErrorKind::BadSetting,
            sp(v),
            format!("controller.{key} = {x} must be > 0"),
        );
        return None;
    }
    Some(x)
}
