//! `import`: a URDF as a spec with a `[chain]`, built as data ([`SpecDoc`]).
//!
//! The plan comes first ([`plan`]): the tree, the locked joints (`--lock`, and a `<mimic>`
//! joint whose leader is locked follows it), the tip and the path to it, the branches off the
//! path, the beams. Then the parts are written: the frames and beams ([`frames`]), the bodies
//! with the branches composed onto their parent links ([`bodies`]), and the rest (rotors,
//! energy, illustrative drivers and controller defaults).

mod bodies;
mod frames;
mod plan;

use crate::names::{identifier, Namer};
use crate::spec::{one_line, Param, SpecDoc};
use crate::{flag_error, num, ImportOptions, Urdf, UrdfError, DRIVER_VOLTS};

pub(crate) use plan::Plan;

/// An imported spec: the data, and what the import decided that a user should hear (a mimic
/// joint locked because its leader is).
#[derive(Clone, Debug)]
pub struct Imported {
    pub spec: SpecDoc,
    pub notes: Vec<String>,
}

impl Imported {
    /// The spec's TOML text.
    pub fn to_toml(&self) -> String {
        self.spec.to_toml()
    }
}

/// The parameters being written, in one scope of names.
pub(crate) struct Writer {
    pub names: Namer,
    pub params: Vec<Param>,
    /// Where the URDF is named in sources (`URDF path:`).
    pub path: String,
}

impl Writer {
    /// A parameter holding |value| with `unit`, and the expression that reads it: `0` for 0,
    /// `name` or `-name` (a parameter with a unit of length, mass or inertia holds a
    /// magnitude: the loader wants masses and inertias > 0, and warns on negative lengths).
    pub fn param(&mut self, name: &str, value: f64, unit: &str, source: &str) -> String {
        if value == 0.0 {
            return "0".into();
        }
        let name = self.names.take(name, false);
        let sign = if value < 0.0 {
            format!(
                " = {} (its magnitude: the sign is where it is read)",
                num(value)
            )
        } else {
            String::new()
        };
        self.params.push(Param {
            name: name.clone(),
            value: value.abs(),
            unit: unit.into(),
            source: format!("{} {source}{sign}", self.path),
        });
        if value < 0.0 {
            format!("-{name}")
        } else {
            name
        }
    }

    /// A parameter with its value as it is, always written (a stiffness, a driver constant,
    /// gravity).
    pub fn plain(&mut self, name: &str, value: f64, unit: &str, source: &str) -> String {
        let name = self.names.take(name, false);
        self.params.push(Param {
            name: name.clone(),
            value,
            unit: unit.into(),
            source: source.into(),
        });
        name
    }
}

pub(crate) fn finite(
    p: &Plan<'_>,
    kind: &str,
    name: &str,
    what: &str,
    v: &[f64],
) -> Result<(), UrdfError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(UrdfError::BadElement {
            at: p.urdf.at(&p.path, kind, name),
            message: format!("{what} {v:?} is not finite"),
        })
    }
}

/// Import a URDF: the spec, as data ([`Imported::to_toml`] writes it).
pub fn import(urdf: &Urdf, opts: &ImportOptions) -> Result<Imported, UrdfError> {
    let robot = &urdf.robot;
    let mut w = Writer {
        names: Namer::default(),
        params: Vec::new(),
        path: format!("URDF {}:", one_line(&opts.path)),
    };
    let p = plan::plan(urdf, opts, &mut w.names)?;
    let joints = p.free_joints();
    if let Some(a) = &opts.armature {
        if a.len() != joints.len() {
            return Err(flag_error(
                "--armature",
                format!(
                    "{} values for {} joints (one rotor inertia per joint, kg*m^2)",
                    a.len(),
                    joints.len()
                ),
            ));
        }
        if let Some(x) = a.iter().find(|x| !(**x >= 0.0)) {
            return Err(flag_error(
                "--armature",
                format!("{x} kg*m^2: a rotor inertia must be >= 0"),
            ));
        }
    }
    let mut spec = SpecDoc::default();
    let beams = frames::write_beams(&p, &mut w, &mut spec)?;
    frames::write_frames(&p, &mut w, &beams, &mut spec)?;
    bodies::write_bodies(&p, &mut w, &mut spec)?;
    write_rest(&p, &mut w, opts, &joints, &beams, &mut spec);
    spec.name = match &opts.name {
        Some(n) => identifier(n),
        None => identifier(if robot.name.is_empty() {
            "robot"
        } else {
            &robot.name
        }),
    };
    spec.header = vec![
        format!(
            "Written by `flebot import-urdf` from {} (robot \"{}\"). Every length, mass",
            one_line(&opts.path),
            one_line(&robot.name)
        ),
        "and inertia is a parameter whose source names the URDF element it came from; a".into(),
        "parameter holds a magnitude, and its sign is written where it is read. The".into(),
        "[actuators] and [controller] sections are illustrative DEFAULTS TO EDIT, not data of"
            .into(),
        "the URDF.".into(),
    ];
    spec.title = format!("{} (imported from {})", robot.name, opts.path);
    spec.coordinates_comment = if joints.len() < p.revolute_count() {
        "The URDF's revolute and continuous joints on the chain to the tip, in document order \
         (locked joints are fixed frames)."
            .into()
    } else {
        "The URDF's revolute and continuous joints in document order.".into()
    };
    spec.joints = joints.iter().map(|&j| p.frame[j].clone()).collect();
    spec.deflections = beams.deflections.clone();
    if opts.cayley && beams.deflections.is_empty() {
        return Err(crate::flag_error(
            "--beam-rotation",
            "cayley turns beams, and no link is --flexible".into(),
        ));
    }
    spec.cayley = opts.cayley;
    spec.parameters = std::mem::take(&mut w.params);
    spec.tip_comment = format!(
        "The tip p: the origin of URDF link \"{}\"{}.",
        robot.links[p.tip].name,
        if opts.tip.is_none() {
            ", the end of the longest chain (--tip LINK picks another)"
        } else {
            ""
        }
    );
    spec.tip = p.link_frame(p.tip);
    if opts.pose {
        pose_task(&mut spec, &p, &joints, opts);
    }
    frame_count(&p, &spec)?;
    let imported = Imported {
        spec,
        notes: p.notes.clone(),
    };
    // What is written must load: the spec's own loader is the judge.
    if let Err(e) = flebot_model_spec::load(&opts.path, &imported.to_toml()) {
        return Err(UrdfError::Unsound {
            path: opts.path.clone(),
            message: e.first().to_string(),
        });
    }
    Ok(imported)
}

/// A pose task (`--task pose`): the tip frame's comment, the task's gains, and for more than six
/// joints the posture of the spare joints.
fn pose_task(spec: &mut SpecDoc, p: &Plan<'_>, joints: &[usize], opts: &ImportOptions) {
    // A pose task (issue 26): the tip is the frame, six task coordinates.
    spec.pose = true;
    spec.tip_comment = format!(
        "The task: the pose (origin and rotation) of the frame of URDF link \"{}\"{}.",
        p.urdf.robot.links[p.tip].name,
        if opts.tip.is_none() {
            ", the end of the longest chain (--tip LINK picks another)"
        } else {
            ""
        }
    );
    if let Some(c) = spec.controller_comment.get_mut(1) {
        *c = "1 for a rigid arm), one pole pair per deflection and the PI gains per task \
              coordinate (x, y, z, then the rotation vector's three): (s + 8)^2, critically \
              damped at 8 rad/s."
            .into();
    }
    // Measured on the flexible UR5 (tests/control/pose_law.rs): the position task's
    // (8, 16) leaves 1.3 mm and 1.7 mrad at the end of a 3 s motion with these drivers
    // (their velocity loop is slow: Ψ Ω of 10 V at stall and no-load speed).
    spec.kp = vec![16.0; 6];
    spec.ki = vec![64.0; 6];
    if joints.len() > 6 {
        spec.posture = Some((posture(p, joints), POSTURE_GAIN));
        spec.controller_comment.extend([
            format!(
                "{} joints for 6 task coordinates: the spare joints are drawn to the posture, rad",
                joints.len()
            ),
            "(the middle of each joint's URDF limits) at the rate posture_gain, 1/s, in the null"
                .into(),
            "space of the pose Jacobian (DESIGN 3e).".into(),
        ]);
    }
}

/// The posture gain a redundant pose task is imported with, 1/s. Measured on the flexible
/// Panda (experiments/panda-flex-pose.toml with noise, the spec's posture_gain edited): with 0
/// the self-motion drifts under gravity (joint 1 by 0.28 rad over trial 1), with 1, 2, 5, 10
/// by 0.021, 0.006, 0.003, 0.002 rad; the final errors stay within 0.13 mm and 0.87 mrad and
/// the errors along the path within 3.3 mm and 7.8 mrad at every gain; 5 keeps the posture's
/// motion below the task's 8 rad/s.
const POSTURE_GAIN: f64 = 5.0;

/// The middle of each joint's URDF limits, rad (0 for a continuous joint or one without
/// limits): the posture objective of a redundant pose task, away from the limits.
fn posture(p: &Plan<'_>, joints: &[usize]) -> Vec<f64> {
    joints
        .iter()
        .map(|&j| {
            let joint = &p.urdf.robot.joints[j];
            let (lo, hi) = (joint.limit.lower, joint.limit.upper);
            let limited = !matches!(joint.joint_type, urdf_rs::JointType::Continuous)
                && lo.is_finite()
                && hi.is_finite()
                && lo < hi;
            if limited {
                0.5 * (lo + hi)
            } else {
                0.0
            }
        })
        .collect()
}

/// The chain's frames within the spec's limit ([`crate::MAX_FRAMES`]).
fn frame_count(p: &Plan<'_>, spec: &SpecDoc) -> Result<(), UrdfError> {
    let n = spec.joint_frames.len() + spec.fixed_frames.len() + spec.beams.len();
    if n <= crate::MAX_FRAMES {
        return Ok(());
    }
    Err(UrdfError::BadElement {
        at: p.at_link(p.tip),
        message: format!(
            "the chain from the root to this tip has {n} frames ({} joints, {} fixed or locked \
             joints and beams' frames, {} beams): a spec holds at most {}; pick a tip nearer \
             the root (--tip LINK), or merge the URDF's chains of fixed joints",
            spec.joint_frames.len(),
            spec.fixed_frames.len(),
            spec.beams.len(),
            crate::MAX_FRAMES
        ),
    })
}

/// `[rotors]`, `[energy]`, `[actuators]` and `[controller]`.
fn write_rest(
    p: &Plan<'_>,
    w: &mut Writer,
    opts: &ImportOptions,
    joints: &[usize],
    beams: &frames::BeamsOut,
    spec: &mut SpecDoc,
) {
    if let Some(a) = &opts.armature {
        let items: Vec<String> = joints
            .iter()
            .zip(a)
            .map(|(&j, x)| {
                w.param(
                    &format!("{}_rotor", p.frame[j]),
                    *x,
                    "kg*m^2",
                    "(not a URDF field) --armature: rotor inertia on the joint angle",
                )
            })
            .collect();
        spec.rotors = Some((
            "--armature: M11 += diag(inertia) (Pinocchio's model.armature)".into(),
            items,
        ));
    }
    spec.gravity = [0, 1, 2].map(|k| {
        w.plain(
            &format!("gravity_{}", ["x", "y", "z"][k]),
            opts.gravity[k],
            "m/s^2",
            "flebot import-urdf --gravity (default 0,0,-9.81): gravity in the root link's frame",
        )
    });
    spec.energy_comment = if beams.deflections.is_empty() {
        "A rigid arm: no elastic energy.".into()
    } else {
        "elastic: the beams' (1/2 (3 EI/L^3) (y^2 + z^2) + 1/2 (GJ/L) twist^2 per beam)".into()
    };
    for &j in joints {
        let joint = &p.urdf.robot.joints[j];
        let (e, v) = (joint.limit.effort, joint.limit.velocity);
        let f = &p.frame[j];
        let limited = e.is_finite() && e > 0.0 && v.is_finite() && v > 0.0;
        let (pv, ov, why) = if limited {
            (e / DRIVER_VOLTS, DRIVER_VOLTS / v, format!("illustrative driver, a default to edit: URDF joint `{}` <limit effort={} velocity={}>, so that {} V gives the effort at stall and the velocity at no load", joint.name, num(e), num(v), num(DRIVER_VOLTS)))
        } else {
            (1.0, 1.0, format!("illustrative driver, a default to edit: URDF joint `{}` gives no effort and velocity limits", joint.name))
        };
        spec.psi
            .push(w.plain(&format!("Psi_{f}"), pv, "N*m/V", &why));
        spec.omega
            .push(w.plain(&format!("Omega_{f}"), ov, "V*s/rad", &why));
    }
    spec.actuators_comment = vec![
        "DEFAULTS TO EDIT: velocity-reference drivers tau = Psi (V_ref - Omega theta_dot) made up from".into(),
        "the URDF's joint limits (a URDF has no driver data).".into(),
    ];
    spec.controller_comment = vec![
        "DEFAULTS TO EDIT: the sampling period, the scale factor k (the first beam's 3 EI/L^3,"
            .into(),
        "1 for a rigid arm), one pole pair per deflection and the PI gains per tip coordinate."
            .into(),
    ];
    spec.ts = Param {
        name: "Ts".into(),
        value: 0.0078125,
        unit: "s".into(),
        source: "flebot import-urdf default (128 Hz), to edit".into(),
    };
    spec.scale = beams.scale.clone().unwrap_or_else(|| "1".into());
    spec.poles = vec![[0.9, 0.1]; beams.deflections.len()];
    spec.kp = vec![8.0; 3];
    spec.ki = vec![16.0; 3];
    spec.voltage_limit = DRIVER_VOLTS;
}
