//! `flebot export-urdf`: the rigid part of a chain spec as a URDF (deflections locked at 0).
//!
//! Every chain frame is a link (named after the frame) on a joint of the same name: a revolute
//! joint for a joint of the chain, a fixed joint for a fixed frame, and for a beam a fixed
//! joint with origin [L, 0, 0] (its tip at e = 0; its tip rotation must vanish there). The base
//! is the link `base_link`. Parameters and the definitions that read no coordinate are
//! evaluated to numbers. A body becomes its frame's link's `<inertial>` (centre of mass at its
//! offset, the tensor in the frame's axes, rpy 0); a second body on the same frame becomes a
//! link of its own on a fixed joint with the identity origin (exact: no parallel-axis sums).
//! What URDF has no field for is written as XML comments: the rotor inertias (Pinocchio's
//! armature) and gravity, one line each that `benches/peer/pinocchio_peer.py` reads.

use std::collections::HashMap;
use std::fmt::Write as _;

use flebot_model_spec::eval::Env;
use flebot_model_spec::{Expr, FrameKind, Spec};

use crate::UrdfError;

/// The values of a spec's names at joint angles `theta` and e = 0 (the shared evaluator of
/// `flebot_model_spec::eval`).
fn env_at(spec: &Spec, theta: &[f64]) -> Env {
    Env::of_spec(spec, Some((theta, &vec![0.0; spec.n_f()])))
}

/// `&`, `<`, `>`, `"` and `'` escaped for an XML attribute.
fn xml(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

/// A comment's text: one line, no `--` (not allowed inside an XML comment: a space goes
/// between two dashes, so that `---` cannot leave one), and no `-` at its end (which would
/// make `--->`).
fn comment(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        let c = if c.is_control() { ' ' } else { c };
        if c == '-' && out.ends_with('-') {
            out.push(' ');
        }
        out.push(c);
    }
    if out.ends_with('-') {
        out.push(' ');
    }
    out
}

fn nums(v: &[f64]) -> String {
    v.iter()
        .map(|x| crate::num(*x))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The URDF of a spec's `[chain]` with every deflection locked at 0.
pub fn export(spec: &Spec) -> Result<String, UrdfError> {
    let fail = |message: String| UrdfError::Export {
        spec: spec.source.name.clone(),
        message,
    };
    let Some(chain) = &spec.chain else {
        return Err(fail(
            "the spec has no [chain] section: only a chain (joints, fixed frames, beams) \
             says what the links and joints are"
                .into(),
        ));
    };
    let env = env_at(spec, &vec![0.0; spec.n_r()]);
    // A second configuration, to check that a beam's tip rotation vanishes at e = 0 for
    // every θ, not only at θ = 0.
    let theta: Vec<f64> = (0..spec.n_r())
        .map(|k| 0.3 + 0.7 * k as f64 % 2.1 - 1.0)
        .collect();
    let env2 = env_at(spec, &theta);
    let value = |e: &Expr, what: &str| {
        env.eval(e)
            .map_err(|m| fail(format!("{what}: not a constant ({m})")))
    };
    let three = |es: &[Expr], what: &str| -> Result<Vec<f64>, UrdfError> {
        es.iter().map(|e| value(e, what)).collect()
    };
    let names = link_names(spec);
    let link = |frame: &str| names[frame].clone();
    let mut links: Vec<String> = vec![link("base")];
    let mut revolute: HashMap<String, String> = HashMap::new();
    let mut fixed = String::new();
    for f in &chain.frames {
        let parent = link(f.parent.as_deref().unwrap_or("base"));
        links.push(link(&f.name));
        let (xyz, rpy) = match &f.kind {
            FrameKind::Beam(b) => {
                for (k, phi) in b.rotation.iter().enumerate() {
                    for ev in [&env, &env2] {
                        let x = ev.eval(phi).map_err(|m| {
                            fail(format!("beam `{}` rotation[{k}] at e = 0: {m}", f.name))
                        })?;
                        if x.abs() > 1e-12 {
                            return Err(fail(format!(
                                "beam `{}` rotation[{k}] = {x} at e = 0: a beam whose tip \
                                 turns with the deflections locked is not a fixed joint",
                                f.name
                            )));
                        }
                    }
                }
                let l = value(&b.length, &format!("beam `{}` length", f.name))?;
                (vec![l, 0.0, 0.0], vec![0.0; 3])
            }
            _ => (
                three(&f.xyz, &format!("frame `{}` origin xyz", f.name))?,
                three(&f.rpy, &format!("frame `{}` origin rpy", f.name))?,
            ),
        };
        let origin = format!("<origin xyz=\"{}\" rpy=\"{}\"/>", nums(&xyz), nums(&rpy));
        let head = |kind: &str| {
            format!(
                "  <joint name=\"{n}\" type=\"{kind}\">\n    <parent link=\"{p}\"/>\n    \
                 <child link=\"{c}\"/>\n    {origin}\n",
                n = xml(&f.name),
                c = xml(&link(&f.name)),
                p = xml(&parent)
            )
        };
        match &f.kind {
            FrameKind::Revolute { axis } => {
                let (effort, velocity) = limits(spec, &env, &f.name);
                let mut text = String::new();
                let _ = write!(
                    text,
                    "{}    <axis xyz=\"{}\"/>\n    <limit lower=\"{}\" upper=\"{}\" effort=\"{}\" \
                     velocity=\"{}\"/>\n  </joint>\n",
                    head("revolute"),
                    nums(axis),
                    crate::num(-std::f64::consts::PI),
                    crate::num(std::f64::consts::PI),
                    crate::num(effort),
                    crate::num(velocity)
                );
                revolute.insert(f.name.clone(), text);
            }
            FrameKind::Fixed | FrameKind::Beam(_) => {
                let what = if matches!(f.kind, FrameKind::Beam(_)) {
                    "    <!-- a beam, locked: its tip at e = 0 -->\n"
                } else {
                    ""
                };
                let _ = writeln!(fixed, "{}{what}  </joint>", head("fixed"));
            }
        }
    }
    let (inertials, extra) = bodies(spec, &env, &fail, &names, &mut links)?;
    // The revolute joints in the order of the spec's joint coordinates (import-urdf takes
    // them in document order), and the tip's link first after the base (import-urdf's default
    // tip is the end of the longest chain, the first in the document of those as long: the
    // tip when the chain ends there).
    let revolute: String = spec
        .joints
        .iter()
        .filter_map(|c| revolute.get(&c.name).cloned())
        .collect();
    let tip = link(&chain.tip);
    if let Some(k) = links.iter().position(|l| *l == tip) {
        let tip = links.remove(k);
        links.insert(1.min(links.len()), tip);
    }
    write_document(
        spec, &env, &fail, &links, &inertials, &revolute, &fixed, &extra,
    )
}

/// The URDF link of each chain frame (and of `base`): the name of the one body on it when
/// that names nothing else (so that import-urdf's specs keep their link names), else
/// `<frame>_link` (`base_link` for the base); never a joint's name, which would make a
/// Pinocchio frame name ambiguous.
fn link_names(spec: &Spec) -> HashMap<String, String> {
    let frames: Vec<&str> = spec
        .chain
        .iter()
        .flat_map(|c| c.frames.iter().map(|f| f.name.as_str()))
        .collect();
    let mut out = HashMap::new();
    let mut taken: Vec<String> = frames.iter().map(|f| f.to_string()).collect();
    for f in std::iter::once("base").chain(frames.iter().copied()) {
        let on: Vec<&str> = spec
            .bodies
            .iter()
            .filter(|b| b.frame.as_deref() == Some(f))
            .map(|b| b.name.as_str())
            .collect();
        let mut name = match on.as_slice() {
            [b] if !taken.iter().any(|t| t == b) && *b != "base_link" => b.to_string(),
            _ if f == "base" => "base_link".to_string(),
            _ => format!("{f}_link"),
        };
        while taken.contains(&name) {
            name.push('_');
        }
        taken.push(name.clone());
        out.insert(f.to_string(), name);
    }
    out
}

/// The URDF `<limit effort velocity>` of a joint, from the spec's drivers the way import-urdf
/// made them (effort = Psi · V, velocity = V / Omega at the controller's voltage limit, 10 V
/// without one), or 1 and 1 without `[actuators]`.
fn limits(spec: &Spec, env: &Env, joint: &str) -> (f64, f64) {
    let volts = spec.controller.voltage_limit.unwrap_or(crate::DRIVER_VOLTS);
    let k = spec.joints.iter().position(|c| c.name == joint);
    match (&spec.actuators, k) {
        (Some(a), Some(k)) => {
            let psi = env.eval(&a.psi[k]).unwrap_or(f64::NAN);
            let omega = env.eval(&a.omega[k]).unwrap_or(f64::NAN);
            let (e, v) = (psi * volts, volts / omega);
            if e.is_finite() && e > 0.0 && v.is_finite() && v > 0.0 {
                (e, v)
            } else {
                (1.0, 1.0)
            }
        }
        _ => (1.0, 1.0),
    }
}

/// Each link's `<inertial>` (by link name), and the extra links and fixed joints of second
/// bodies on a frame.
fn bodies(
    spec: &Spec,
    env: &Env,
    fail: &dyn Fn(String) -> UrdfError,
    names: &HashMap<String, String>,
    links: &mut Vec<String>,
) -> Result<(HashMap<String, String>, String), UrdfError> {
    let mut inertials: HashMap<String, String> = HashMap::new();
    let mut extra = String::new();
    for b in &spec.bodies {
        let Some(frame) = &b.frame else {
            return Err(fail(format!(
                "body `{}` has no frame: its position is an expression, which URDF cannot say \
                 (attach it to a chain frame with frame = \"...\")",
                b.name
            )));
        };
        let what = |s: &str| format!("body `{}` {s}", b.name);
        let ev = |e: &Expr, s: &str| {
            env.eval(e)
                .map_err(|m| fail(format!("{}: not a constant ({m})", what(s))))
        };
        let mass = ev(&b.mass, "mass")?;
        let offset: Vec<f64> = match &b.offset {
            Some(o) => o
                .iter()
                .map(|e| ev(e, "position"))
                .collect::<Result<_, _>>()?,
            None => vec![0.0; 3],
        };
        let i: Vec<f64> = match &b.inertia {
            Some(t) => t
                .iter()
                .map(|e| ev(e, "inertia"))
                .collect::<Result<_, _>>()?,
            None => vec![0.0; 9],
        };
        let text = format!(
            "    <inertial>\n      <!-- body \"{}\" -->\n      <origin xyz=\"{}\" rpy=\"0 0 0\"/>\n      \
             <mass value=\"{}\"/>\n      <inertia ixx=\"{}\" ixy=\"{}\" ixz=\"{}\" iyy=\"{}\" \
             iyz=\"{}\" izz=\"{}\"/>\n    </inertial>\n",
            comment(&b.name),
            nums(&offset),
            crate::num(mass),
            crate::num(i[0]),
            crate::num(i[1]),
            crate::num(i[2]),
            crate::num(i[4]),
            crate::num(i[5]),
            crate::num(i[8])
        );
        let host = names[frame.as_str()].clone();
        if inertials.contains_key(&host) {
            // A link of its own, fixed to the frame's link at its origin.
            let mut name = format!("{}_body", b.name);
            while links.contains(&name) {
                name.push('_');
            }
            let _ = write!(
                extra,
                "  <joint name=\"{n}\" type=\"fixed\">\n    <!-- a second body on frame \"{h}\" -->\n    \
                 <parent link=\"{h}\"/>\n    <child link=\"{n}\"/>\n    <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n  </joint>\n",
                n = xml(&name),
                h = xml(&host)
            );
            links.push(name.clone());
            inertials.insert(name, text);
        } else {
            inertials.insert(host, text);
        }
    }
    Ok((inertials, extra))
}

/// The document: header comments (rotors, gravity, what was dropped), links, joints.
#[allow(clippy::too_many_arguments)]
fn write_document(
    spec: &Spec,
    env: &Env,
    fail: &dyn Fn(String) -> UrdfError,
    links: &[String],
    inertials: &HashMap<String, String>,
    revolute: &str,
    fixed: &str,
    extra: &str,
) -> Result<String, UrdfError> {
    let mut s = String::from("<?xml version=\"1.0\"?>\n");
    let _ = writeln!(
        s,
        "<!-- Written by flebot export-urdf from {}: the rigid part of the spec, every \
         deflection locked at 0 (a beam is a fixed joint at its tip at e = 0). Joint limits \
         are not in a spec: lower/upper are -pi/pi, effort and velocity come from its drivers. -->",
        comment(&spec.source.name)
    );
    let rotors: Vec<f64> = spec
        .rotors
        .iter()
        .map(|e| env.eval(e).map_err(|m| fail(format!("rotors: {m}"))))
        .collect::<Result<_, _>>()?;
    if !rotors.is_empty() {
        let _ = writeln!(
            s,
            "<!-- flebot rotors (kg*m^2, one per joint in the order {}; URDF has no field for \
             them, Pinocchio's model.armature): armature=\"{}\" -->",
            comment(
                &spec
                    .joints
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
            nums(&rotors)
        );
    }
    let gravity: Vec<f64> = spec
        .gravity
        .iter()
        .map(|e| env.eval(e).map_err(|m| fail(format!("gravity: {m}"))))
        .collect::<Result<_, _>>()?;
    if let Some(chain) = &spec.chain {
        let _ = writeln!(
            s,
            "<!-- flebot tip (the origin of [chain] tip \"{}\"): link=\"{}\" -->",
            comment(&chain.tip),
            xml(&link_names(spec)[chain.tip.as_str()])
        );
    }
    if gravity.len() == 3 {
        let _ = writeln!(
            s,
            "<!-- flebot gravity (m/s^2, in base_link's frame; not a URDF field): gravity=\"{}\" -->",
            nums(&gravity)
        );
    }
    let _ = writeln!(s, "<robot name=\"{}\">", xml(&spec.name));
    for l in links {
        match inertials.get(l) {
            Some(i) => {
                let _ = write!(s, "  <link name=\"{}\">\n{i}  </link>\n", xml(l));
            }
            None => {
                let _ = writeln!(s, "  <link name=\"{}\"/>", xml(l));
            }
        }
    }
    s.push_str(revolute);
    s.push_str(fixed);
    s.push_str(extra);
    s.push_str("</robot>\n");
    Ok(s)
}
