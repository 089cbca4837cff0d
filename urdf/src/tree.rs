//! The URDF's links and joints as a tree: the root, each link's parent joint and child joints,
//! the path from the root to a link, and the default tip (the end of the longest chain).

use std::collections::{HashMap, HashSet};

use crate::UrdfError;

/// The URDF as a tree: for each link its parent joint and child joints (indices into
/// `robot.links` and `robot.joints`).
pub struct Tree {
    pub link: HashMap<String, usize>,
    pub parent_joint: Vec<Option<usize>>,
    pub children: Vec<Vec<usize>>,
    /// Per joint, its child link.
    pub child: Vec<usize>,
    /// Per joint, its parent link.
    pub parent: Vec<usize>,
    pub root: usize,
}

pub fn kind_name(t: &urdf_rs::JointType) -> &'static str {
    use urdf_rs::JointType as J;
    match t {
        J::Revolute => "revolute",
        J::Continuous => "continuous",
        J::Prismatic => "prismatic",
        J::Fixed => "fixed",
        J::Floating => "floating",
        J::Planar => "planar",
        J::Spherical => "spherical",
    }
}

/// Revolute or continuous: a joint of the chain.
pub fn is_revolute(t: &urdf_rs::JointType) -> bool {
    matches!(
        t,
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
    )
}

impl Tree {
    /// The tree of a URDF, or why its links and joints are not one.
    pub fn new(robot: &urdf_rs::Robot, path: &str) -> Result<Tree, UrdfError> {
        let not_tree = |message: String| UrdfError::NotATree {
            path: path.to_string(),
            message,
        };
        let mut link = HashMap::new();
        for (i, l) in robot.links.iter().enumerate() {
            if link.insert(l.name.clone(), i).is_some() {
                return Err(not_tree(format!("link `{}` is declared twice", l.name)));
            }
        }
        let mut names = HashSet::new();
        let n = robot.links.len();
        let mut parent_joint: Vec<Option<usize>> = vec![None; n];
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); n];
        let (mut child, mut parent) = (Vec::new(), Vec::new());
        for (k, j) in robot.joints.iter().enumerate() {
            if !names.insert(j.name.as_str()) {
                return Err(not_tree(format!("joint `{}` is declared twice", j.name)));
            }
            let find = |which: &str, l: &str| {
                link.get(l).copied().ok_or_else(|| {
                    not_tree(format!(
                        "joint `{}`: its {which} link `{l}` is not a link of the URDF",
                        j.name
                    ))
                })
            };
            let (p, c) = (
                find("parent", &j.parent.link)?,
                find("child", &j.child.link)?,
            );
            if let Some(prev) = parent_joint[c] {
                return Err(not_tree(format!(
                    "link `{}` is the child of joints `{}` and `{}` (a closed loop or a second \
                     parent: a URDF is a tree)",
                    j.child.link, robot.joints[prev].name, j.name
                )));
            }
            parent_joint[c] = Some(k);
            children[p].push(k);
            child.push(c);
            parent.push(p);
        }
        let roots: Vec<usize> = (0..n).filter(|&i| parent_joint[i].is_none()).collect();
        let root = match roots.as_slice() {
            [r] => *r,
            [] if n > 0 => {
                return Err(not_tree(
                    "every link is some joint's child: the joints form a loop".into(),
                ))
            }
            [] => return Err(not_tree("no links".into())),
            _ => {
                let names: Vec<&str> = roots
                    .iter()
                    .map(|&i| robot.links[i].name.as_str())
                    .collect();
                return Err(not_tree(format!(
                    "several root links (no parent joint): {}",
                    names.join(", ")
                )));
            }
        };
        let tree = Tree {
            link,
            parent_joint,
            children,
            child,
            parent,
            root,
        };
        // Every link must reach the root: a cycle of joints away from it is a loop. One walk
        // down from the root (not a walk up from every link: a long chain would make that
        // quadratic).
        let depth = tree.depths();
        if let Some(start) = (0..n).find(|&l| depth[l].is_none()) {
            return Err(not_tree(format!(
                "the joints above link `{}` form a loop",
                robot.links[start].name
            )));
        }
        Ok(tree)
    }

    /// Per link, the joints between it and the root (`None` for a link the root does not
    /// reach: it hangs below a loop), in one walk down the tree.
    fn depths(&self) -> Vec<Option<usize>> {
        let mut depth = vec![None; self.parent_joint.len()];
        depth[self.root] = Some(0);
        let mut stack = vec![self.root];
        while let Some(l) = stack.pop() {
            let d = depth[l].unwrap_or(0);
            for &j in &self.children[l] {
                let c = self.child[j];
                if depth[c].is_none() {
                    depth[c] = Some(d + 1);
                    stack.push(c);
                }
            }
        }
        depth
    }

    /// The joints from the root down to `link`, root first (`None` on a loop).
    pub fn path_to(&self, link: usize) -> Option<Vec<usize>> {
        let mut out = Vec::new();
        let mut at = link;
        while let Some(j) = self.parent_joint[at] {
            out.push(j);
            at = self.parent[j];
            if out.len() > self.parent_joint.len() {
                return None;
            }
        }
        out.reverse();
        Some(out)
    }

    /// The end of the longest chain: the link with the most joints that `counts` (the free
    /// ones) between it and the root, then the most joints of any kind, then the first in
    /// document order.
    pub fn default_tip(&self, counts: &dyn Fn(usize) -> bool) -> usize {
        // Each link's key from its parent's, top down (one pass, not a path per link).
        let n = self.parent_joint.len();
        let mut key: Vec<(usize, usize)> = vec![(0, 0); n];
        let mut stack = vec![self.root];
        while let Some(l) = stack.pop() {
            for &j in &self.children[l] {
                let c = self.child[j];
                key[c] = (key[l].0 + usize::from(counts(j)), key[l].1 + 1);
                stack.push(c);
            }
        }
        let mut best = (self.root, (0usize, 0usize));
        for (l, &k) in key.iter().enumerate() {
            if k > best.1 {
                best = (l, k);
            }
        }
        best.0
    }

    /// `link` and every link below it.
    pub fn subtree(&self, link: usize) -> Vec<usize> {
        let mut out = Vec::new();
        let mut stack = vec![link];
        while let Some(l) = stack.pop() {
            out.push(l);
            for &j in self.children[l].iter().rev() {
                stack.push(self.child[j]);
            }
        }
        out
    }
}
