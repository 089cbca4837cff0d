//! `[[bodies]]`: each path link's inertial on its frame (the root's left out: it is fixed to
//! the world), and each branch off the path as one rigid body on its parent link's frame,
//! its links' masses and inertias moved through its fixed and locked joints and composed
//! ([`Inertial::compose`]).

use std::collections::HashMap;

use super::plan::Branch;
use super::{finite, Plan, Writer};
use crate::geometry::{matmul, rpy_matrix, transpose, Inertial, Pose, M3};
use crate::names::{identifier, Namer};
use crate::spec::{Body, SpecDoc};
use crate::{num, UrdfError};

/// A link's mass and inertia tensor as a rigid body can have them: a tensor with a mass (a
/// body of no mass has no rotational inertia either: flebot's bodies need a mass, and
/// dropping the tensor would change M), positive semi-definite, its principal moments
/// obeying the triangle inequality (I1 + I2 >= I3: no real body breaks it). A relative
/// tolerance of 1e-9 of the largest moment admits the rounding of printed URDFs.
fn physical_inertia(m: f64, tensor: &M3) -> Result<(), String> {
    let nonzero = tensor.iter().flatten().any(|x| *x != 0.0);
    if m == 0.0 {
        return if nonzero {
            Err(format!(
                "mass 0 kg with a non-zero inertia tensor {tensor:?}: a body of no mass cannot \
                 have rotational inertia here (it would be dropped and M would be wrong); give \
                 the link its mass, or a zero tensor"
            ))
        } else {
            Ok(())
        };
    }
    if !nonzero {
        return Ok(());
    }
    let e = crate::geometry::symmetric_eigenvalues(tensor);
    let tol = 1e-9 * e[2].abs().max(f64::MIN_POSITIVE);
    if !(e[0] >= -tol) {
        return Err(format!(
            "inertia {tensor:?} is not positive semi-definite (principal moments {e:?} kg*m^2): \
             no rigid body has a negative moment"
        ));
    }
    if !(e[0] + e[1] >= e[2] - tol) {
        return Err(format!(
            "inertia {tensor:?} has principal moments {e:?} kg*m^2 that break the triangle \
             inequality ({} + {} < {}): no rigid body has them",
            e[0], e[1], e[2]
        ));
    }
    Ok(())
}

/// A link's inertial in its own frame (the tensor rotated by the inertial's rpy), checked.
fn link_inertial(p: &Plan<'_>, l: usize) -> Result<Inertial, UrdfError> {
    let link = &p.urdf.robot.links[l];
    let inertial = &link.inertial;
    let m = inertial.mass.value;
    let i = &inertial.inertia;
    let tensor = [
        [i.ixx, i.ixy, i.ixz],
        [i.ixy, i.iyy, i.iyz],
        [i.ixz, i.iyz, i.izz],
    ];
    let name = &link.name;
    finite(p, "link", name, "inertial mass", &[m])?;
    finite(
        p,
        "link",
        name,
        "inertial origin xyz",
        &inertial.origin.xyz.0,
    )?;
    finite(
        p,
        "link",
        name,
        "inertial origin rpy",
        &inertial.origin.rpy.0,
    )?;
    finite(p, "link", name, "inertia", &tensor.concat())?;
    let r = rpy_matrix(inertial.origin.rpy.0);
    let rotated = matmul(&matmul(&r, &tensor), &transpose(&r));
    if l != p.tree.root {
        let bad = |message: String| UrdfError::BadElement {
            at: p.at_link(l),
            message,
        };
        if m < 0.0 {
            return Err(bad(format!("mass {m} kg is negative")));
        }
        physical_inertia(m, &tensor).map_err(bad)?;
    }
    Ok(Inertial {
        mass: m,
        com: inertial.origin.xyz.0,
        inertia: rotated,
    })
}

/// Each link of a branch in the frame of the branch's parent link: the rigid poses of the
/// joints from the branch's first joint down to it, composed top down in one walk (not a walk
/// up from every link: a long fixed chain would make that quadratic).
fn branch_poses(p: &Plan<'_>, branch: &Branch) -> HashMap<usize, Pose> {
    let first = p.tree.child[branch.joint];
    let mut out = HashMap::new();
    out.insert(first, Pose::IDENTITY.then(&p.rigid_pose(branch.joint)));
    let mut stack = vec![first];
    while let Some(l) = stack.pop() {
        let at = out[&l];
        for &j in &p.tree.children[l] {
            let c = p.tree.child[j];
            out.insert(c, at.then(&p.rigid_pose(j)));
            stack.push(c);
        }
    }
    out
}

/// Where a body's numbers came from, for the parameters' sources.
struct Sources<'s> {
    mass: String,
    com: &'s dyn Fn(usize) -> String,
    inertia: &'s dyn Fn(&str) -> String,
}

/// A body's entry on `frame` (its numbers as parameters named after `ln`).
fn body(
    w: &mut Writer,
    ln: &str,
    name: String,
    frame: String,
    comment: String,
    b: &Inertial,
    src: &Sources<'_>,
) -> Body {
    let mass = w.param(&format!("{ln}_m"), b.mass, "kg", &src.mass);
    let position = [0, 1, 2].map(|k| {
        w.param(
            &format!("{ln}_c{}", ["x", "y", "z"][k]),
            b.com[k],
            "m",
            &(src.com)(k),
        )
    });
    Body {
        note: Vec::new(),
        comment,
        name,
        frame,
        mass,
        position,
        inertia: inertia_entry(w, ln, &b.inertia, src.inertia),
    }
}

/// A body's inertia tensor (its upper triangle as parameters, symmetric by construction), or
/// `None` for a point mass (a zero tensor).
fn inertia_entry(
    w: &mut Writer,
    ln: &str,
    tensor: &M3,
    source: &dyn Fn(&str) -> String,
) -> Option<[[String; 3]; 3]> {
    if tensor.iter().flatten().all(|x| *x == 0.0) {
        return None;
    }
    let axes = ["x", "y", "z"];
    let mut e: [[String; 3]; 3] = Default::default();
    for a in 0..3 {
        for b in a..3 {
            let key = format!("i{}{}", axes[a], axes[b]);
            let v = w.param(
                &format!("{ln}_{key}"),
                tensor[a][b],
                "kg*m^2",
                &source(&key),
            );
            e[a][b] = v.clone();
            e[b][a] = v;
        }
    }
    Some(e)
}

/// Each path link's body, and each branch's composite, in the links' document order.
/// A path link's body on its own frame (`None` without a mass).
fn link_body(
    p: &Plan<'_>,
    w: &mut Writer,
    l: usize,
    inertial: &Inertial,
    names: &mut Namer,
) -> Option<Body> {
    if inertial.mass == 0.0 {
        return None;
    }
    let link = &p.urdf.robot.links[l];
    let ln = identifier(&link.name);
    let rpy = link.inertial.origin.rpy.0;
    let rotated = if rpy == [0.0; 3] {
        String::new()
    } else {
        format!(", rotated by its origin rpy {rpy:?}")
    };
    let (n, r) = (link.name.clone(), rotated);
    let com = |k: usize| format!("link `{n}` inertial origin xyz[{k}] (the centre of mass)");
    let tensor = |key: &str| format!("link `{n}` inertial {key}{r}");
    let src = Sources {
        mass: format!("link `{}` inertial mass", link.name),
        com: &com,
        inertia: &tensor,
    };
    let name = names.take(&ln, false);
    Some(body(
        w,
        &ln,
        name,
        p.link_frame(l),
        format!("URDF link \"{}\"", link.name),
        inertial,
        &src,
    ))
}

/// A branch's composite body on its parent link's frame, or why it has none (a note).
fn branch_body(
    p: &Plan<'_>,
    w: &mut Writer,
    branch: &Branch,
    names: &mut Namer,
) -> Result<Result<Body, String>, UrdfError> {
    let robot = &p.urdf.robot;
    let joint = &robot.joints[branch.joint];
    let mut ordered = branch.links.clone();
    ordered.sort_unstable();
    let link_names: Vec<String> = ordered
        .iter()
        .map(|&k| format!("`{}`", robot.links[k].name))
        .collect();
    let what = format!(
        "the branch at joint `{}` (links {}), off the chain to the tip",
        joint.name,
        link_names.join(", ")
    );
    let parent = p.tree.parent[branch.joint];
    if parent == p.tree.root {
        return Ok(Err(format!(
            "{what} hangs from the root link, fixed to the world: it does not enter the model."
        )));
    }
    let poses = branch_poses(p, branch);
    let parts = ordered
        .iter()
        .map(|&k| Ok(link_inertial(p, k)?.moved(&poses[&k])))
        .collect::<Result<Vec<_>, UrdfError>>()?;
    let Some(c) = Inertial::compose(&parts) else {
        return Ok(Err(format!(
            "{what} has no mass: it does not enter the model."
        )));
    };
    let ln = identifier(&robot.links[p.tree.child[branch.joint]].name);
    let frame_of = format!("link `{}`'s frame", robot.links[parent].name);
    let com = |k: usize| format!("composed centre of mass[{k}] of {what}, in {frame_of}");
    let tensor = |key: &str| {
        format!("composed inertia {key} about that centre of mass (parallel axes) of {what}, in {frame_of}")
    };
    let src = Sources {
        mass: format!("total mass of {what}"),
        com: &com,
        inertia: &tensor,
    };
    let name = names.take(&ln, false);
    let locked: Vec<String> = ordered
        .iter()
        .filter_map(|&k| p.tree.parent_joint[k])
        .filter_map(|j| {
            let l = p.locked[j].as_ref()?;
            Some(format!("`{}` locked by {}", robot.joints[j].name, l.why))
        })
        .collect();
    let comment = format!(
        "URDF links {} (the branch at joint \"{}\"): one rigid body on link \"{}\"{}",
        link_names.join(", "),
        joint.name,
        robot.links[parent].name,
        if locked.is_empty() {
            String::new()
        } else {
            format!("; {}", locked.join("; "))
        }
    );
    Ok(Ok(body(
        w,
        &ln,
        name,
        p.link_frame(parent),
        comment,
        &c,
        &src,
    )))
}

/// Each path link's body, and each branch's composite, in the links' document order (a
/// branch where its first link is).
pub(crate) fn write_bodies(
    p: &Plan<'_>,
    w: &mut Writer,
    spec: &mut SpecDoc,
) -> Result<(), UrdfError> {
    let robot = &p.urdf.robot;
    let mut names = Namer::default();
    let mut note: Vec<String> = Vec::new();
    let branch_of: HashMap<usize, &Branch> = p
        .branches
        .iter()
        .map(|b| (p.tree.child[b.joint], b))
        .collect();
    for (l, link) in robot.links.iter().enumerate() {
        let inertial = link_inertial(p, l)?;
        let made = if l == p.tree.root {
            if inertial.mass != 0.0 {
                note.push(format!("The root link \"{}\" is fixed to the world: its inertial ({} kg) does not enter the model.", link.name, num(inertial.mass)));
            }
            None
        } else if p.tree.parent_joint[l].is_some_and(|j| p.on_path[j]) {
            link_body(p, w, l, &inertial, &mut names)
        } else if let Some(&branch) = branch_of.get(&l) {
            match branch_body(p, w, branch, &mut names)? {
                Ok(b) => Some(b),
                Err(why) => {
                    note.push(why);
                    None
                }
            }
        } else {
            None // a link further down a branch: composed with the branch's first link
        };
        if let Some(mut b) = made {
            b.note = std::mem::take(&mut note);
            spec.bodies.push(b);
        }
    }
    spec.after_bodies = note;
    if spec.bodies.is_empty() {
        return Err(UrdfError::BadElement {
            at: crate::At {
                path: p.path.clone(),
                line: None,
                element: "links".into(),
            },
            message: "no link but the root has a mass: the arm has no inertia".into(),
        });
    }
    Ok(())
}
