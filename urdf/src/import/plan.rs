//! What an import decides before it writes anything: the locked joints, the tip and the path
//! to it, the branches off the path, the beams, and each path joint's frame name.

use crate::geometry::{axis_angle, unit, Pose};
use crate::names::{identifier, Namer};
use crate::tree::{is_revolute, kind_name, Tree};
use crate::{flag_error, num, At, Flexible, ImportOptions, Urdf, UrdfError};
use urdf_rs::JointType;

/// A joint made rigid: at `value` (rad or m), and why (the flag, or the mimic it follows).
#[derive(Clone, Debug)]
pub(crate) struct Locked {
    pub value: f64,
    pub why: String,
}

/// A beam on a link: the link, its stiffnesses, and its child joint (the beam's tip).
pub(crate) struct BeamPlan {
    pub link: usize,
    pub flex: Flexible,
    pub child_joint: usize,
}

/// A subtree off the path to the tip: the joint that starts it (its parent link is on the
/// path) and its links; every joint in it is fixed or locked.
pub(crate) struct Branch {
    pub joint: usize,
    pub links: Vec<usize>,
}

pub(crate) struct Plan<'a> {
    pub urdf: &'a Urdf,
    /// The URDF's name in messages.
    pub path: String,
    pub tree: Tree,
    /// Per joint, its frame name (empty off the path).
    pub frame: Vec<String>,
    pub on_path: Vec<bool>,
    pub locked: Vec<Option<Locked>>,
    pub beams: Vec<BeamPlan>,
    pub branches: Vec<Branch>,
    pub tip: usize,
    pub notes: Vec<String>,
}

impl Plan<'_> {
    /// The frame of a link on the path: its parent joint's, or `base` for the root.
    pub fn link_frame(&self, l: usize) -> String {
        match self.tree.parent_joint[l] {
            Some(j) => self.frame[j].clone(),
            None => "base".into(),
        }
    }

    fn joint(&self, j: usize) -> &urdf_rs::Joint {
        &self.urdf.robot.joints[j]
    }

    /// A revolute or continuous joint that is not locked.
    pub fn is_free(&self, j: usize) -> bool {
        is_revolute(&self.joint(j).joint_type) && self.locked[j].is_none()
    }

    /// The joint coordinates: the free joints on the path, in document order.
    pub fn free_joints(&self) -> Vec<usize> {
        (0..self.frame.len())
            .filter(|&j| self.on_path[j] && self.is_free(j))
            .collect()
    }

    /// How many revolute and continuous joints the URDF has.
    pub fn revolute_count(&self) -> usize {
        self.urdf
            .robot
            .joints
            .iter()
            .filter(|j| is_revolute(&j.joint_type))
            .count()
    }

    /// A fixed or locked joint's child frame in its parent link's: its origin, then the lock's
    /// rotation about (or translation along) its normalised axis.
    pub fn rigid_pose(&self, j: usize) -> Pose {
        let joint = self.joint(j);
        let origin = Pose::origin(joint.origin.xyz.0, joint.origin.rpy.0);
        let Some(l) = &self.locked[j] else {
            return origin;
        };
        let u = unit(joint.axis.xyz.0).unwrap_or([1.0, 0.0, 0.0]);
        let motion = if matches!(joint.joint_type, JointType::Prismatic) {
            Pose {
                r: crate::geometry::IDENTITY,
                p: u.map(|x| x * l.value),
            }
        } else {
            Pose {
                r: axis_angle(u, l.value),
                p: [0.0; 3],
            }
        };
        origin.then(&motion)
    }

    pub fn at_joint(&self, j: usize) -> At {
        self.urdf.at(&self.path, "joint", &self.joint(j).name)
    }

    pub fn at_link(&self, l: usize) -> At {
        self.urdf
            .at(&self.path, "link", &self.urdf.robot.links[l].name)
    }
}

/// `--lock` resolved, and every `<mimic>` joint whose leader is locked locked with it.
fn locks(
    urdf: &Urdf,
    opts: &ImportOptions,
) -> Result<(Vec<Option<Locked>>, Vec<String>), UrdfError> {
    let joints = &urdf.robot.joints;
    let index: std::collections::HashMap<&str, usize> = joints
        .iter()
        .enumerate()
        .map(|(k, j)| (j.name.as_str(), k))
        .collect();
    let find = |flag: &str, name: &str| {
        index
            .get(name)
            .copied()
            .ok_or_else(|| UrdfError::UnknownJoint {
                flag: flag.to_string(),
                joint: name.to_string(),
                known: joints.iter().map(|j| j.name.clone()).collect(),
            })
    };
    let mut locked: Vec<Option<Locked>> = vec![None; joints.len()];
    for l in &opts.lock {
        let flag = format!(
            "--lock {}{}",
            l.joint,
            l.value.map_or(String::new(), |v| format!("={}", num(v)))
        );
        let j = find(&flag, &l.joint)?;
        let joint = &joints[j];
        let unit = match joint.joint_type {
            JointType::Revolute | JointType::Continuous => "rad",
            JointType::Prismatic => "m",
            ref t => {
                return Err(flag_error(
                    &flag,
                    format!(
                        "joint `{}` is {}: only revolute, continuous and prismatic joints can be locked",
                        joint.name,
                        kind_name(t)
                    ),
                ))
            }
        };
        if locked[j].is_some() {
            return Err(flag_error(&flag, "the joint is locked twice".into()));
        }
        let v = l.value.unwrap_or(0.0);
        let (lo, hi) = (joint.limit.lower, joint.limit.upper);
        if !matches!(joint.joint_type, JointType::Continuous) && lo < hi && !(lo..=hi).contains(&v)
        {
            return Err(flag_error(
                &flag,
                format!(
                    "{} {unit} is outside joint `{}`'s limits [{}, {}]",
                    num(v),
                    joint.name,
                    num(lo),
                    num(hi)
                ),
            ));
        }
        locked[j] = Some(Locked {
            value: v,
            why: format!("{flag} ({} {unit})", num(v)),
        });
    }
    let notes = follow_mimics(urdf, opts, &find, &mut locked)?;
    Ok((locked, notes))
}

/// Every `<mimic>` joint whose leader is locked, locked with it (see [`locks`]); the notes
/// that say so.
fn follow_mimics(
    urdf: &Urdf,
    opts: &ImportOptions,
    find: &dyn Fn(&str, &str) -> Result<usize, UrdfError>,
    locked: &mut [Option<Locked>],
) -> Result<Vec<String>, UrdfError> {
    let joints = &urdf.robot.joints;
    // A mimic joint follows its leader: locked with it (q = multiplier q_leader + offset),
    // down chains of mimics, in one walk from the locked joints (each joint's followers in
    // document order).
    let mut followers: Vec<Vec<usize>> = vec![Vec::new(); joints.len()];
    for (j, joint) in joints.iter().enumerate() {
        if let Some(m) = &joint.mimic {
            let leader = find(&format!("joint `{}` <mimic joint>", joint.name), &m.joint)?;
            followers[leader].push(j);
        }
    }
    let mut notes = Vec::new();
    let mut queue: std::collections::VecDeque<usize> =
        (0..joints.len()).filter(|&j| locked[j].is_some()).collect();
    while let Some(leader) = queue.pop_front() {
        let lv = locked[leader].as_ref().map_or(0.0, |l| l.value);
        for &j in &followers[leader] {
            if locked[j].is_some() {
                continue;
            }
            let joint = &joints[j];
            let Some(m) = &joint.mimic else { continue };
            let (k, o) = (m.multiplier.unwrap_or(1.0), m.offset.unwrap_or(0.0));
            let v = k * lv + o;
            if !v.is_finite() {
                return Err(UrdfError::BadElement {
                    at: urdf.at(&opts.path, "joint", &joint.name),
                    message: format!(
                        "<mimic joint=\"{}\" multiplier=\"{}\" offset=\"{}\">: the locked \
                         value {} * {} + {} is not finite",
                        m.joint,
                        num(k),
                        num(o),
                        num(k),
                        num(lv),
                        num(o)
                    ),
                });
            }
            let why = format!(
                "its <mimic joint=\"{}\"> (q = {} q_{} + {}) with `{}` locked at {}",
                m.joint,
                num(k),
                identifier(&m.joint),
                num(o),
                m.joint,
                num(lv)
            );
            notes.push(format!(
                "joint `{}` locked at {}: {why}",
                joint.name,
                num(v)
            ));
            locked[j] = Some(Locked { value: v, why });
            queue.push_back(j);
        }
    }
    Ok(notes)
}

/// Every joint the chain cannot have is locked; no free `<mimic>` joint.
fn check_kinds(urdf: &Urdf, path: &str, locked: &[Option<Locked>]) -> Result<(), UrdfError> {
    for (j, joint) in urdf.robot.joints.iter().enumerate() {
        if locked[j].is_some() {
            continue;
        }
        // Where the joint is, found only for an error (a scan of the text per joint would
        // make a long URDF quadratic).
        let at = || urdf.at(path, "joint", &joint.name);
        let t = &joint.joint_type;
        if !matches!(t, JointType::Fixed) && !is_revolute(t) {
            let hint = if matches!(t, JointType::Prismatic) {
                format!(
                    "; lock it at a position with --lock {}[=VALUE] (m, 0 by default)",
                    joint.name
                )
            } else {
                String::new()
            };
            return Err(UrdfError::UnsupportedJoint {
                at: at(),
                kind: kind_name(t).to_string(),
                hint,
            });
        }
        if let (Some(m), true) = (&joint.mimic, is_revolute(t)) {
            return Err(UrdfError::BadElement {
                at: at(),
                message: format!(
                    "<mimic joint=\"{}\">: it moves with joint `{}`, which a spec's independent \
                     coordinates cannot say; lock the leader (--lock {}[=VALUE]: this joint then \
                     follows it, locked too) or this joint (--lock {}[=VALUE])",
                    m.joint, m.joint, m.joint, joint.name
                ),
            });
        }
    }
    Ok(())
}

pub(crate) fn plan<'a>(
    urdf: &'a Urdf,
    opts: &ImportOptions,
    names: &mut Namer,
) -> Result<Plan<'a>, UrdfError> {
    let robot = &urdf.robot;
    let tree = Tree::new(robot, &opts.path)?;
    let (locked, notes) = locks(urdf, opts)?;
    check_kinds(urdf, &opts.path, &locked)?;
    let free = |j: usize| is_revolute(&robot.joints[j].joint_type) && locked[j].is_none();
    if !(0..robot.joints.len()).any(free) {
        return Err(UrdfError::NoJoints {
            path: opts.path.clone(),
        });
    }
    let tip = match &opts.tip {
        Some(t) => find_link(&tree, robot, "--tip", t)?,
        None => tree.default_tip(&free),
    };
    if tip == tree.root {
        return Err(flag_error(
            "--tip",
            format!(
                "link `{}` is the root, fixed to the world: the tip must move (give --tip LINK)",
                robot.links[tip].name
            ),
        ));
    }
    let path = tree.path_to(tip).unwrap_or_default();
    let mut on_path = vec![false; robot.joints.len()];
    for &j in &path {
        on_path[j] = true;
    }
    let mut plan = Plan {
        urdf,
        path: opts.path.clone(),
        frame: Vec::new(),
        on_path,
        locked,
        beams: Vec::new(),
        branches: Vec::new(),
        tip,
        notes,
        tree,
    };
    tip_moves(&plan, &path)?;
    plan.branches = branches(&plan)?;
    plan.beams = beams(&plan, opts)?;
    plan.frame = (0..robot.joints.len())
        .map(|j| {
            if plan.on_path[j] {
                names.take(&identifier(&robot.joints[j].name), true)
            } else {
                String::new()
            }
        })
        .collect();
    Ok(plan)
}

/// The tip must move with the joints: at three configurations, some free joint on the path
/// moves it (the column `axis × (p − o)` of J_θ), else every controller law divides by zero
/// (a joint axis through the tip, a tip on the root's side of every joint).
fn tip_moves(p: &Plan<'_>, path: &[usize]) -> Result<(), UrdfError> {
    let robot = &p.urdf.robot;
    let mut scale = 0.0f64;
    for &j in path {
        let d = robot.joints[j].origin.xyz.0;
        scale += (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    }
    for config in 0..3 {
        let mut pose = Pose::IDENTITY;
        let mut axes: Vec<([f64; 3], [f64; 3])> = Vec::new();
        for (k, &j) in path.iter().enumerate() {
            if p.is_free(j) {
                let joint = &robot.joints[j];
                let o = pose.then(&Pose::origin(joint.origin.xyz.0, joint.origin.rpy.0));
                let u = unit(joint.axis.xyz.0).unwrap_or([0.0; 3]);
                let theta = 0.4 + 0.9 * ((3 * k + 5 * config) % 7) as f64;
                axes.push((crate::geometry::apply(&o.r, u), o.p));
                pose = o.then(&Pose {
                    r: axis_angle(u, theta),
                    p: [0.0; 3],
                });
            } else {
                pose = pose.then(&p.rigid_pose(j));
            }
        }
        let tip = pose.p;
        let moves = axes.iter().any(|(a, o)| {
            let r = [tip[0] - o[0], tip[1] - o[1], tip[2] - o[2]];
            let c = [
                a[1] * r[2] - a[2] * r[1],
                a[2] * r[0] - a[0] * r[2],
                a[0] * r[1] - a[1] * r[0],
            ];
            c.iter().map(|x| x * x).sum::<f64>().sqrt() > 1e-9 * scale.max(1e-300)
        });
        if moves {
            return Ok(());
        }
    }
    Err(UrdfError::BadElement {
        at: p.at_link(p.tip),
        message: "the tip never moves: every free joint on the chain to it turns about an axis \
                  through its origin (J_theta = 0 at every configuration, and a controller \
                  cannot steer it); pick another tip (--tip LINK)"
            .into(),
    })
}

/// The subtrees off the path (from the root and every link on it), each checked rigid.
fn branches(p: &Plan<'_>) -> Result<Vec<Branch>, UrdfError> {
    let robot = &p.urdf.robot;
    let mut path_links = vec![p.tree.root];
    path_links.extend(
        (0..robot.joints.len())
            .filter(|&j| p.on_path[j])
            .map(|j| p.tree.child[j]),
    );
    let mut out = Vec::new();
    for &l in &path_links {
        for &j in &p.tree.children[l] {
            if p.on_path[j] {
                continue;
            }
            let links = p.tree.subtree(p.tree.child[j]);
            let mut joints = vec![j];
            joints.extend(
                links
                    .iter()
                    .filter_map(|&b| p.tree.parent_joint[b])
                    .filter(|&k| k != j),
            );
            if let Some(&k) = joints.iter().find(|&&k| p.is_free(k)) {
                return Err(UrdfError::BadElement {
                    at: p.at_joint(k),
                    message: format!(
                        "a free joint on a branch off the chain to the tip (link `{}`): a \
                         branch rides on its parent link as a rigid body; lock the joint (--lock \
                         {}[=VALUE]) or pick a tip beyond it (--tip LINK)",
                        robot.links[p.tip].name, robot.joints[k].name
                    ),
                });
            }
            out.push(Branch { joint: j, links });
        }
    }
    out.sort_by_key(|b| b.links.iter().min().copied());
    Ok(out)
}

/// The link named by a flag.
fn find_link(
    tree: &Tree,
    robot: &urdf_rs::Robot,
    flag: &str,
    name: &str,
) -> Result<usize, UrdfError> {
    tree.link
        .get(name)
        .copied()
        .ok_or_else(|| UrdfError::UnknownLink {
            flag: flag.to_string(),
            link: name.to_string(),
            known: robot.links.iter().map(|l| l.name.clone()).collect(),
        })
}

fn beams(p: &Plan<'_>, opts: &ImportOptions) -> Result<Vec<BeamPlan>, UrdfError> {
    let robot = &p.urdf.robot;
    let mut beams: Vec<BeamPlan> = Vec::new();
    for f in &opts.flexible {
        let link = find_link(&p.tree, robot, &format!("--flexible {}", f.link), &f.link)?;
        if beams.iter().any(|b| b.link == link) {
            return Err(flag_error(
                &format!("--flexible {}", f.link),
                "the link is given twice".into(),
            ));
        }
        let bad = |message: String| UrdfError::BadElement {
            at: p.at_link(link),
            message,
        };
        let child_joint = match p.tree.children[link].as_slice() {
            [j] => *j,
            other => {
                return Err(bad(format!(
                    "a flexible link needs exactly one child joint (the beam's tip), it has {}",
                    other.len()
                )))
            }
        };
        if !p.on_path[child_joint] {
            return Err(bad(format!(
                "it is not on the chain to the tip (link `{}`): a flexible link must carry the \
                 tip",
                robot.links[p.tip].name
            )));
        }
        // The deflections' inertia is what rides on the beam's tip: without a mass there,
        // M22 is singular at every configuration.
        let carried = p
            .tree
            .subtree(p.tree.child[child_joint])
            .iter()
            .any(|&l| robot.links[l].inertial.mass.value > 0.0);
        if !carried {
            return Err(bad(format!(
                "nothing with a mass is beyond its child joint `{}`: a beam there has \
                 deflections without inertia (M22 singular)",
                robot.joints[child_joint].name
            )));
        }
        beams.push(BeamPlan {
            link,
            flex: f.clone(),
            child_joint,
        });
    }
    Ok(beams)
}
