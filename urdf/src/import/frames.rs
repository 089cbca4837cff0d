//! The chain's frames: `[[chain.joints]]` for the free joints on the path, `[[chain.fixed]]`
//! for its fixed and locked joints, and for each flexible link a `[[chain.beams]]` entry with
//! the fixed frames that turn the beam's x onto its child joint and back.

use std::collections::HashMap;

use super::{finite, Plan, Writer};
use crate::geometry::{matrix_rpy, rpy_matrix, transpose};
use crate::names::identifier;
use crate::spec::{Beam, Frame, SpecDoc};
use crate::tree::kind_name;
use crate::{num, UrdfError};

/// What the beams add: the deflection coordinates, the fixed frames that turn a beam's x onto
/// its child joint (and back), each child joint's new parent, and k of the first beam.
#[derive(Default)]
pub(crate) struct BeamsOut {
    pub deflections: Vec<String>,
    pub fixed: Vec<Frame>,
    pub reparent: HashMap<usize, String>,
    pub scale: Option<String>,
}

fn zero3() -> [String; 3] {
    ["0".to_string(), "0".to_string(), "0".to_string()]
}

/// A beam's length and stiffnesses as parameters, and the flag that made it.
fn beam_parameters(
    w: &mut Writer,
    b: &super::plan::BeamPlan,
    link_name: &str,
    joint_name: &str,
    d: [f64; 3],
    len: f64,
) -> (String, String, String, Option<String>, String) {
    let ln = identifier(link_name);
    let flag = format!(
        "flebot import-urdf --flexible {}={},{}{}",
        b.flex.link,
        num(b.flex.ei_y),
        num(b.flex.ei_z),
        b.flex.gj.map_or(String::new(), |g| format!(",{}", num(g)))
    );
    let l = w.plain(
            &format!("L_{ln}"),
            len,
            "m",
            &format!(
                "{} joint `{}` origin xyz {:?}: its distance from link `{}`'s origin (the beam's length)",
                w.path, joint_name, d, link_name
            ),
        );
    let ei_y = w.plain(
        &format!("EI_{ln}_y"),
        b.flex.ei_y,
        "N*m^2",
        &format!("{flag}: bending stiffness for the deflection along the beam's y"),
    );
    let ei_z = w.plain(
        &format!("EI_{ln}_z"),
        b.flex.ei_z,
        "N*m^2",
        &format!("{flag}: bending stiffness for the deflection along the beam's z"),
    );
    let gj = b.flex.gj.map(|g| {
        w.plain(
            &format!("GJ_{ln}"),
            g,
            "N*m^2",
            &format!("{flag}: torsional stiffness"),
        )
    });
    (l, ei_y, ei_z, gj, flag)
}

/// The beam's stiffnesses at its tip (3 EI/L^3 for each bending direction, GJ/L for the
/// twist) within [`crate::BEAM_STIFFNESS`]: outside it the model's numbers overflow, or its
/// vibration is faster or slower than any controller period can say.
fn beam_stiffness_in_range(
    b: &super::plan::BeamPlan,
    link: &str,
    len: f64,
) -> Result<(), UrdfError> {
    let (lo, hi) = crate::BEAM_STIFFNESS;
    let k = [
        ("3 EI/L^3 (y)", 3.0 * b.flex.ei_y / len.powi(3), "N/m"),
        ("3 EI/L^3 (z)", 3.0 * b.flex.ei_z / len.powi(3), "N/m"),
        ("GJ/L", b.flex.gj.map_or(1.0, |g| g / len), "N*m/rad"),
    ];
    for (what, x, unit) in k {
        if !(x >= lo && x <= hi) {
            return Err(crate::flag_error(
                &format!("--flexible {}", b.flex.link),
                format!(
                    "link `{link}` (beam length {} m): {what} = {x:e} {unit}, outside [{lo:e}, \
                     {hi:e}]: give a stiffness a real beam of that length can have",
                    num(len)
                ),
            ));
        }
    }
    Ok(())
}

/// `[[chain.beams]]` and what they need (see [`BeamsOut`]). A beam runs along its parent
/// frame's +x: when the child joint's origin is not on the link's x axis, a fixed frame
/// `<link>_align` (rpy = [0, pitch, yaw]) turns x onto it, and `<link>_unalign` after the beam
/// turns back, so that at e = 0 the child joint sits exactly where the URDF puts it.
pub(crate) fn write_beams(
    p: &Plan<'_>,
    w: &mut Writer,
    spec: &mut SpecDoc,
) -> Result<BeamsOut, UrdfError> {
    let mut out = BeamsOut::default();
    let robot = &p.urdf.robot;
    for b in &p.beams {
        let (link, joint) = (&robot.links[b.link], &robot.joints[b.child_joint]);
        let ln = identifier(&link.name);
        let d = joint.origin.xyz.0;
        finite(p, "link", &link.name, "child joint origin", &d)?;
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if !(len > 1e-9) {
            return Err(UrdfError::BadElement {
                at: p.at_link(b.link),
                message: format!(
                    "its child joint `{}` is at its origin: a flexible link needs a length",
                    joint.name
                ),
            });
        }
        beam_stiffness_in_range(b, &link.name, len)?;
        let y = w.names.take(&format!("{ln}_y"), false);
        let z = w.names.take(&format!("{ln}_z"), false);
        let twist = b
            .flex
            .gj
            .map(|_| w.names.take(&format!("{ln}_twist"), false));
        let (l, ei_y, ei_z, gj, flag) = beam_parameters(w, b, &link.name, &joint.name, d, len);
        out.scale
            .get_or_insert_with(|| format!("3 * {ei_y} / pow({l}, 3)"));
        let mut parent = p.link_frame(b.link);
        let aligned = d[1] == 0.0 && d[2] == 0.0 && d[0] > 0.0;
        let align = [0.0, -d[2].atan2(d[0].hypot(d[1])), d[1].atan2(d[0])];
        if !aligned {
            let name = w.names.take(&format!("{ln}_align"), true);
            out.fixed.push(Frame {
                comment: format!("turns x of link \"{}\" onto its child joint \"{}\" (the beam's direction; numbers computed from the URDF's xyz)", link.name, joint.name),
                name: name.clone(),
                parent,
                xyz: zero3(),
                rpy: align,
                axis: None,
            });
            parent = name;
        }
        let beam = w.names.take(&format!("{ln}_beam"), true);
        spec.beams.push(Beam {
            comment: format!(
                "URDF link \"{}\" made flexible ({flag}): a cantilever from its origin to joint \"{}\"",
                link.name, joint.name
            ),
            name: beam.clone(),
            parent,
            length: l,
            ei_y,
            ei_z,
            gj,
            y: y.clone(),
            z: z.clone(),
            twist: twist.clone(),
        });
        let mut end = beam.clone();
        if !aligned {
            let back = matrix_rpy(&transpose(&rpy_matrix(align)));
            let name = w.names.take(&format!("{ln}_unalign"), true);
            out.fixed.push(Frame {
                comment: format!(
                    "turns back from the beam's direction to the axes of link \"{}\"",
                    link.name
                ),
                name: name.clone(),
                parent: beam,
                xyz: zero3(),
                rpy: back,
                axis: None,
            });
            end = name;
        }
        out.deflections
            .extend([Some(y), Some(z), twist].into_iter().flatten());
        out.reparent.insert(b.child_joint, end);
    }
    Ok(out)
}

/// `[[chain.joints]]` and `[[chain.fixed]]` of the path's joints, in document order, then the
/// beams' fixed frames.
pub(crate) fn write_frames(
    p: &Plan<'_>,
    w: &mut Writer,
    beams: &BeamsOut,
    spec: &mut SpecDoc,
) -> Result<(), UrdfError> {
    let robot = &p.urdf.robot;
    for (k, j) in robot.joints.iter().enumerate() {
        if !p.on_path[k] {
            continue;
        }
        let f = &p.frame[k];
        finite(p, "joint", &j.name, "origin xyz", &j.origin.xyz.0)?;
        finite(p, "joint", &j.name, "origin rpy", &j.origin.rpy.0)?;
        let locked = p.locked[k].as_ref();
        let pose = p.rigid_pose(k);
        let reparented = beams.reparent.get(&k);
        // The frame's offset: the URDF's xyz (a beam's length covers it on a flexible parent),
        // plus a locked prismatic joint's travel along its axis.
        let d: [f64; 3] = match reparented {
            Some(_) => [0, 1, 2].map(|i| pose.p[i] - j.origin.xyz.0[i]),
            None => pose.p,
        };
        let moved = if d != j.origin.xyz.0 && reparented.is_none() {
            ", moved along its axis by the lock"
        } else {
            ""
        };
        let xyz = [0, 1, 2].map(|i| {
            if reparented.is_some() && d[i] == 0.0 {
                return "0".to_string();
            }
            let src = format!("joint `{}` origin xyz[{i}]{moved}", j.name);
            w.param(&format!("{f}_{}", ["x", "y", "z"][i]), d[i], "m", &src)
        });
        let parent = match reparented {
            Some(end) => end.clone(),
            None => p.link_frame(p.tree.parent[k]),
        };
        let rpy = if locked.is_some() {
            let r = matrix_rpy(&pose.r);
            if rpy_matrix(j.origin.rpy.0) == pose.r {
                j.origin.rpy.0
            } else {
                r
            }
        } else {
            j.origin.rpy.0
        };
        let kind = match locked {
            Some(l) => format!("{}, locked by {}", kind_name(&j.joint_type), l.why),
            None if matches!(j.joint_type, urdf_rs::JointType::Continuous) => {
                "continuous: a revolute joint without limits".into()
            }
            None => kind_name(&j.joint_type).into(),
        };
        let comment = format!(
            "URDF joint \"{}\" ({kind}): parent link \"{}\", child link \"{}\"{}",
            j.name,
            j.parent.link,
            j.child.link,
            if reparented.is_some() {
                " (on the flexible parent link's beam: its offset is the beam's length)"
            } else {
                ""
            }
        );
        let mut frame = Frame {
            comment,
            name: f.clone(),
            parent,
            xyz,
            rpy,
            axis: None,
        };
        if p.is_free(k) {
            let a = j.axis.xyz.0;
            finite(p, "joint", &j.name, "axis", &a)?;
            let Some(u) = crate::geometry::unit(a) else {
                return Err(UrdfError::BadElement {
                    at: p.at_joint(k),
                    message: format!("axis {a:?} has no direction"),
                });
            };
            // The axis as written (the spec normalises it), unless its length is out of the
            // range a spec's check admits: then its direction.
            let n = a.iter().map(|x| x * x).sum::<f64>().sqrt();
            frame.axis = Some(if (1e-6..=1e6).contains(&n) { a } else { u });
            spec.joint_frames.push(frame);
        } else {
            spec.fixed_frames.push(frame);
        }
    }
    spec.fixed_frames.extend(beams.fixed.iter().cloned());
    Ok(())
}
