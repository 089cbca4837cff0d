//! URDF in and out: `flebot import-urdf` writes a spec with a `[chain]` from a URDF (with
//! annotations of which links are flexible beams), `flebot export-urdf` writes the rigid part
//! of a chain spec (deflections locked at 0) as a URDF. The URDF conventions are those of
//! `benches/peer/urdf/NOTES.md` (Pinocchio's): child frame = parent · Trans(xyz) · Rot(rpy) ·
//! Rot(axis, θ), R(rpy) = Rz(y) Ry(p) Rx(r), the axis normalised, the inertial's rpy rotating
//! its tensor, the root link fixed to the world.
//!
//! Nothing here knows a particular arm: every number of the spec comes from the URDF or a flag.
//!
//! This file is long: the URDF importer (issue 25's `urdf` branch moves it into the `flebot-
//! urdf` crate).

use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;
use std::path::Path;

mod export;
pub use export::export;

/// Largest URDF file read, bytes (checked before it is read to the end).
pub const MAX_URDF_BYTES: u64 = 16 << 20;

/// The drivers' voltage of the illustrative `[actuators]`: full voltage gives the URDF's
/// `<limit effort>` at stall and its `<limit velocity>` at no load.
pub const DRIVER_VOLTS: f64 = 10.0;

/// Why an import or export failed: what, and where (the file, the joint, the link, the flag).
#[derive(Clone, Debug, PartialEq)]
pub enum UrdfError {
    /// The file cannot be read (missing, a directory, too large, not UTF-8).
    Read { path: String, message: String },
    /// Not a URDF the reader understands (XML syntax, a missing attribute, a bad number).
    Malformed { path: String, message: String },
    /// No revolute or continuous joint: nothing to move.
    NoJoints { path: String },
    /// A joint type the chain does not have (prismatic, floating, planar, spherical).
    UnsupportedJoint {
        path: String,
        joint: String,
        kind: String,
    },
    /// Links and joints do not form one tree (a loop, several roots, a link twice).
    NotATree { path: String, message: String },
    /// A link named by a flag (`--flexible`, `--tip`) that the URDF does not have.
    UnknownLink {
        flag: String,
        link: String,
        known: Vec<String>,
    },
    /// A flag's value is malformed or out of range.
    BadFlag { flag: String, message: String },
    /// A link or joint whose data cannot be imported (a negative mass, a beam of no length).
    BadElement {
        path: String,
        element: String,
        message: String,
    },
    /// `export-urdf` of a spec without a `[chain]`, or with something URDF cannot say.
    Export { spec: String, message: String },
    /// The output cannot be written (nothing is left behind).
    Write { path: String, message: String },
}

impl std::fmt::Display for UrdfError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            UrdfError::Read { path, message } => write!(f, "{path}: cannot read URDF: {message}"),
            UrdfError::Malformed { path, message } => {
                write!(f, "{path}: malformed URDF: {message}")
            }
            UrdfError::NoJoints { path } => write!(
                f,
                "{path}: no revolute or continuous joint: a spec needs at least one joint"
            ),
            UrdfError::UnsupportedJoint { path, joint, kind } => write!(
                f,
                "{path}: joint `{joint}` is {kind}: import-urdf handles revolute, continuous and \
                 fixed joints only"
            ),
            UrdfError::NotATree { path, message } => {
                write!(f, "{path}: not a kinematic tree: {message}")
            }
            UrdfError::UnknownLink { flag, link, known } => write!(
                f,
                "{flag}: the URDF has no link `{link}` (its links: {})",
                known.join(", ")
            ),
            UrdfError::BadFlag { flag, message } => write!(f, "{flag}: {message}"),
            UrdfError::BadElement {
                path,
                element,
                message,
            } => write!(f, "{path}: {element}: {message}"),
            UrdfError::Export { spec, message } => write!(f, "{spec}: export-urdf: {message}"),
            UrdfError::Write { path, message } => write!(f, "{path}: cannot write: {message}"),
        }
    }
}

impl std::error::Error for UrdfError {}

/// `--flexible LINK=EI[,EIz[,GJ]]`: the link's frame gets a beam to its child joint.
#[derive(Clone, Debug, PartialEq)]
pub struct Flexible {
    pub link: String,
    /// Bending stiffness for the deflection along the beam's y and z, N·m².
    pub ei_y: f64,
    pub ei_z: f64,
    /// Torsional stiffness, N·m² (a twist coordinate when given).
    pub gj: Option<f64>,
}

/// What `import-urdf` is told besides the URDF.
#[derive(Clone, Debug)]
pub struct ImportOptions {
    /// The URDF's name in messages and in the spec's sources.
    pub path: String,
    pub flexible: Vec<Flexible>,
    /// The link whose origin is the tip (default: the URDF's last link).
    pub tip: Option<String>,
    /// m/s², in the base (root link) frame.
    pub gravity: [f64; 3],
    /// `[model] name` (default: the robot's name, made an identifier).
    pub name: Option<String>,
    /// Rotor inertias per joint, kg·m² (`[rotors]`; Pinocchio's armature).
    pub armature: Option<Vec<f64>>,
}

impl ImportOptions {
    pub fn new(path: &str) -> Self {
        ImportOptions {
            path: path.to_string(),
            flexible: Vec::new(),
            tip: None,
            gravity: [0.0, 0.0, -9.81],
            name: None,
            armature: None,
        }
    }
}

fn flag_error(flag: &str, message: String) -> UrdfError {
    UrdfError::BadFlag {
        flag: flag.to_string(),
        message,
    }
}

/// Comma-separated finite numbers; `n` of them when given.
pub fn parse_numbers(flag: &str, s: &str, n: Option<usize>) -> Result<Vec<f64>, UrdfError> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if let Some(n) = n {
        if parts.len() != n {
            return Err(flag_error(
                flag,
                format!(
                    "expected {n} comma-separated numbers, found {} in `{s}`",
                    parts.len()
                ),
            ));
        }
    }
    parts
        .iter()
        .enumerate()
        .map(|(i, p)| match p.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(flag_error(
                flag,
                format!("entry {} (`{p}`) is not a finite number", i + 1),
            )),
        })
        .collect()
}

/// `--gravity x,y,z` (m/s²).
pub fn parse_gravity(s: &str) -> Result<[f64; 3], UrdfError> {
    let v = parse_numbers("--gravity", s, Some(3))?;
    Ok([v[0], v[1], v[2]])
}

/// `--flexible LINK=EI[,EIz[,GJ]]` (N·m², each > 0; EIz defaults to EI).
pub fn parse_flexible(s: &str) -> Result<Flexible, UrdfError> {
    let flag = format!("--flexible {s}");
    let Some((link, values)) = s.split_once('=') else {
        return Err(flag_error(
            &flag,
            "expected LINK=EI[,EIz[,GJ]] (N*m^2)".into(),
        ));
    };
    if link.trim().is_empty() {
        return Err(flag_error(&flag, "no link name before `=`".into()));
    }
    let v = parse_numbers(&flag, values, None)?;
    if v.len() > 3 {
        return Err(flag_error(
            &flag,
            format!(
                "expected 1 to 3 stiffnesses EI[,EIz[,GJ]], found {}",
                v.len()
            ),
        ));
    }
    for (x, what) in v.iter().zip(["EI", "EIz", "GJ"]) {
        if !(*x > 0.0) {
            return Err(flag_error(
                &flag,
                format!("{what} = {x} N*m^2: a stiffness must be > 0"),
            ));
        }
    }
    Ok(Flexible {
        link: link.trim().to_string(),
        ei_y: v[0],
        ei_z: v.get(1).copied().unwrap_or(v[0]),
        gj: v.get(2).copied(),
    })
}

/// Read and parse a URDF file (at most [`MAX_URDF_BYTES`]).
pub fn read(path: &Path) -> Result<urdf_rs::Robot, UrdfError> {
    use std::io::Read;
    let name = path.display().to_string();
    let fail = |message: String| UrdfError::Read {
        path: name.clone(),
        message,
    };
    let f = std::fs::File::open(path).map_err(|e| fail(e.to_string()))?;
    let mut bytes = Vec::new();
    f.take(MAX_URDF_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| fail(e.to_string()))?;
    if bytes.len() as u64 > MAX_URDF_BYTES {
        return Err(fail(format!("larger than {} MiB", MAX_URDF_BYTES >> 20)));
    }
    let text = String::from_utf8(bytes).map_err(|e| fail(format!("not UTF-8: {e}")))?;
    parse(&name, &text)
}

/// Deepest element nesting read (a URDF needs 4 or 5): the XML readers behind `urdf-rs`
/// recurse per level, and 200 000 nested elements overflow the stack.
pub const MAX_XML_DEPTH: usize = 64;

/// Parse a URDF document.
pub fn parse(name: &str, text: &str) -> Result<urdf_rs::Robot, UrdfError> {
    let malformed = |message: String| UrdfError::Malformed {
        path: name.to_string(),
        message,
    };
    if let Some(at) = too_deep(text, MAX_XML_DEPTH) {
        return Err(malformed(format!(
            "elements nested deeper than {MAX_XML_DEPTH} levels (at byte {at})"
        )));
    }
    urdf_rs::read_from_string(text).map_err(|e| malformed(e.to_string()))
}

/// The byte offset where element nesting first exceeds `max`, if it does. A scan of the
/// tags only (comments, CDATA, declarations and processing instructions skipped, quoted
/// attribute values respected), run before any recursive reader sees the text; malformed
/// XML is left to the reader to report.
fn too_deep(text: &str, max: usize) -> Option<usize> {
    let b = text.as_bytes();
    let (mut i, mut depth) = (0, 0usize);
    let skip_to = |from: usize, end: &str| {
        text[from..]
            .find(end)
            .map_or(b.len(), |k| from + k + end.len())
    };
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &text[i..];
        if rest.starts_with("<!--") {
            i = skip_to(i + 4, "-->");
        } else if rest.starts_with("<![CDATA[") {
            i = skip_to(i + 9, "]]>");
        } else if rest.starts_with("<?") || rest.starts_with("<!") {
            i = skip_to(i + 2, ">");
        } else if rest.starts_with("</") {
            depth = depth.saturating_sub(1);
            i = skip_to(i + 2, ">");
        } else {
            // An opening tag: find its end outside quotes; `/>` closes it at once.
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (None, q @ (b'"' | b'\'')) => quote = Some(q),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            if !(j > i + 1 && b[j - 1] == b'/') {
                depth += 1;
                if depth > max {
                    return Some(i);
                }
            }
            i = j + 1;
        }
    }
    None
}

// ------------------------------------------------------------------------------- geometry

type M3 = [[f64; 3]; 3];

/// R = Rz(yaw) Ry(pitch) Rx(roll).
pub(crate) fn rpy_matrix(rpy: [f64; 3]) -> M3 {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
}

/// The roll, pitch, yaw of a rotation matrix (the inverse of [`rpy_matrix`]).
pub(crate) fn matrix_rpy(r: &M3) -> [f64; 3] {
    let cp = r[2][1].hypot(r[2][2]);
    let pitch = (-r[2][0]).atan2(cp);
    if cp > 1e-9 {
        [r[2][1].atan2(r[2][2]), pitch, r[1][0].atan2(r[0][0])]
    } else {
        // Gimbal lock: only roll - yaw (or roll + yaw) is defined; take roll = 0.
        [0.0, pitch, (-r[0][1]).atan2(r[1][1])]
    }
}

pub(crate) fn matmul(a: &M3, b: &M3) -> M3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

pub(crate) fn transpose(a: &M3) -> M3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = a[j][i];
        }
    }
    out
}

// ---------------------------------------------------------------------------------- names

/// Rust keywords and the spec's function names: a name of the spec can be none of them.
const RESERVED: &[&str] = &[
    "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn", "for",
    "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return",
    "self", "Self", "static", "struct", "super", "trait", "true", "type", "unsafe", "use", "where",
    "while", "async", "await", "dyn", "abstract", "become", "box", "do", "final", "macro",
    "override", "priv", "typeof", "unsized", "virtual", "yield", "try", "gen", "union", "sin",
    "cos", "tan", "sqrt", "exp", "ln", "pow", "powi", "base",
];

/// A URDF name made an identifier of the spec: letters, digits and `_`, not starting with a
/// digit, not a keyword (a `_` is appended).
pub fn identifier(raw: &str) -> String {
    let mut s: String = raw
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if s.is_empty() || s == "_" {
        s = "unnamed".into();
    }
    if s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert_str(0, "n_");
    }
    if RESERVED.contains(&s.as_str()) {
        s.push('_');
    }
    s
}

/// The names given out so far (one scope: coordinates, parameters, frames and their `o_`,
/// `R_` definitions).
#[derive(Default)]
struct Namer {
    used: HashSet<String>,
}

impl Namer {
    /// `base`, or `base_2`, `base_3`, … when taken; with `frame`, also `o_<name>`, `R_<name>`.
    fn take(&mut self, base: &str, frame: bool) -> String {
        let free = |n: &str, used: &HashSet<String>| {
            !used.contains(n)
                && !(frame
                    && (used.contains(&format!("o_{n}")) || used.contains(&format!("R_{n}"))))
        };
        let mut name = base.to_string();
        let mut k = 2;
        while !free(&name, &self.used) {
            name = format!("{base}_{k}");
            k += 1;
        }
        if frame {
            self.used.insert(format!("o_{name}"));
            self.used.insert(format!("R_{name}"));
        }
        self.used.insert(name.clone());
        name
    }
}

// ----------------------------------------------------------------------------------- tree

/// The URDF as a tree: for each link its parent joint and child joints.
struct Tree {
    link: HashMap<String, usize>,
    parent_joint: Vec<Option<usize>>,
    children: Vec<Vec<usize>>,
    root: usize,
}

fn kind_name(t: &urdf_rs::JointType) -> &'static str {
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

fn is_moving(t: &urdf_rs::JointType) -> bool {
    matches!(
        t,
        urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
    )
}

fn tree(robot: &urdf_rs::Robot, path: &str) -> Result<Tree, UrdfError> {
    let not_tree = |message: String| UrdfError::NotATree {
        path: path.to_string(),
        message,
    };
    for j in &robot.joints {
        if !matches!(j.joint_type, urdf_rs::JointType::Fixed) && !is_moving(&j.joint_type) {
            return Err(UrdfError::UnsupportedJoint {
                path: path.to_string(),
                joint: j.name.clone(),
                kind: kind_name(&j.joint_type).to_string(),
            });
        }
    }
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
    // Every link must reach the root: a cycle of joints away from it is a loop.
    for start in 0..n {
        let (mut at, mut steps) = (start, 0);
        while let Some(j) = parent_joint[at] {
            at = link[&robot.joints[j].parent.link];
            steps += 1;
            if steps > n {
                return Err(not_tree(format!(
                    "the joints above link `{}` form a loop",
                    robot.links[start].name
                )));
            }
        }
    }
    Ok(Tree {
        link,
        parent_joint,
        children,
        root,
    })
}

// ------------------------------------------------------------------------------ the spec

/// A TOML basic string's content.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '"' => out.push_str("\\\""),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out
}

/// A comment's text on one line.
fn one_line(s: &str) -> String {
    s.chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect()
}

/// A number as the spec writes it: the shortest text that reads back to the same f64.
fn num(x: f64) -> String {
    let x = if x == 0.0 { 0.0 } else { x };
    format!("{x:?}")
}

/// The spec being written.
struct Writer {
    names: Namer,
    params: String,
    /// Where the URDF is named in sources.
    path: String,
}

impl Writer {
    /// A parameter holding |value| with `unit`, and the expression that reads it: `'0'` for 0,
    /// `'name'` or `'-name'` (a parameter with a unit of length, mass or inertia holds a
    /// magnitude: the loader wants masses and inertias > 0, and warns on negative lengths).
    fn param(&mut self, name: &str, value: f64, unit: &str, source: &str) -> String {
        if value == 0.0 {
            return "'0'".into();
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
        let _ = writeln!(
            self.params,
            "{name} = {{ value = {}, unit = \"{unit}\", source = \"{}\" }}",
            num(value.abs()),
            esc(&format!("{} {source}{sign}", self.path))
        );
        if value < 0.0 {
            format!("'-{name}'")
        } else {
            format!("'{name}'")
        }
    }

    /// A parameter with its value as it is, always written (a stiffness, a driver constant,
    /// gravity).
    fn plain(&mut self, name: &str, value: f64, unit: &str, source: &str) -> String {
        let name = self.names.take(name, false);
        let _ = writeln!(
            self.params,
            "{name} = {{ value = {}, unit = \"{unit}\", source = \"{}\" }}",
            num(value),
            esc(source)
        );
        name
    }
}

/// `[a, b, c]` of expression strings.
fn list(items: &[String]) -> String {
    format!("[{}]", items.join(", "))
}

fn finite(path: &str, element: &str, what: &str, v: &[f64]) -> Result<(), UrdfError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(UrdfError::BadElement {
            path: path.into(),
            element: element.into(),
            message: format!("{what} {v:?} is not finite"),
        })
    }
}

/// A beam on a link: its frames and its child joint's new parent.
struct BeamPlan {
    link: usize,
    flex: Flexible,
    child_joint: usize,
}

/// What the import has decided before writing: frame names, the beams.
struct Plan<'a> {
    robot: &'a urdf_rs::Robot,
    tree: Tree,
    /// Per joint, its frame name.
    frame: Vec<String>,
    beams: Vec<BeamPlan>,
    tip: usize,
}

impl Plan<'_> {
    /// The frame of a link: its parent joint's, or `base` for the root.
    fn link_frame(&self, l: usize) -> String {
        match self.tree.parent_joint[l] {
            Some(j) => self.frame[j].clone(),
            None => "base".into(),
        }
    }
}

fn plan<'a>(
    robot: &'a urdf_rs::Robot,
    opts: &ImportOptions,
    names: &mut Namer,
) -> Result<Plan<'a>, UrdfError> {
    let tree = tree(robot, &opts.path)?;
    if !robot.joints.iter().any(|j| is_moving(&j.joint_type)) {
        return Err(UrdfError::NoJoints {
            path: opts.path.clone(),
        });
    }
    let known = || robot.links.iter().map(|l| l.name.clone()).collect();
    let find = |flag: &str, name: &str| {
        tree.link
            .get(name)
            .copied()
            .ok_or_else(|| UrdfError::UnknownLink {
                flag: flag.to_string(),
                link: name.to_string(),
                known: known(),
            })
    };
    let tip = match &opts.tip {
        Some(t) => find("--tip", t)?,
        None => robot.links.len() - 1,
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
    let mut beams: Vec<BeamPlan> = Vec::new();
    for f in &opts.flexible {
        let link = find(&format!("--flexible {}", f.link), &f.link)?;
        if beams.iter().any(|b| b.link == link) {
            return Err(flag_error(
                &format!("--flexible {}", f.link),
                "the link is given twice".into(),
            ));
        }
        let child_joint = match tree.children[link].as_slice() {
            [j] => *j,
            other => {
                return Err(UrdfError::BadElement {
                    path: opts.path.clone(),
                    element: format!("link `{}`", f.link),
                    message: format!(
                        "a flexible link needs exactly one child joint (the beam's tip), it has {}",
                        other.len()
                    ),
                })
            }
        };
        // The deflections' inertia is what rides on the beam's tip: without a mass there,
        // M22 is singular at every configuration.
        let mut stack = vec![tree.link[&robot.joints[child_joint].child.link]];
        let mut carried = false;
        while let Some(l) = stack.pop() {
            carried |= robot.links[l].inertial.mass.value > 0.0;
            for &j in &tree.children[l] {
                stack.push(tree.link[&robot.joints[j].child.link]);
            }
        }
        if !carried {
            return Err(UrdfError::BadElement {
                path: opts.path.clone(),
                element: format!("link `{}`", f.link),
                message: format!(
                    "nothing with a mass is beyond its child joint `{}`: a beam there has \
                     deflections without inertia (M22 singular)",
                    robot.joints[child_joint].name
                ),
            });
        }
        beams.push(BeamPlan {
            link,
            flex: f.clone(),
            child_joint,
        });
    }
    let frame = robot
        .joints
        .iter()
        .map(|j| names.take(&identifier(&j.name), true))
        .collect();
    Ok(Plan {
        robot,
        tree,
        frame,
        beams,
        tip,
    })
}

/// Import a URDF: the spec's text.
pub fn import(robot: &urdf_rs::Robot, opts: &ImportOptions) -> Result<String, UrdfError> {
    let mut w = Writer {
        names: Namer::default(),
        params: String::new(),
        path: format!("URDF {}:", one_line(&opts.path)),
    };
    let p = plan(robot, opts, &mut w.names)?;
    let joints: Vec<usize> = (0..robot.joints.len())
        .filter(|&j| is_moving(&robot.joints[j].joint_type))
        .collect();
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
    let beams = write_beams(&p, &mut w, opts)?;
    let (chain_joints, chain_fixed) = write_frames(&p, &mut w, opts, &beams)?;
    let bodies = write_bodies(&p, &mut w, opts)?;
    let rest = write_rest(&p, &mut w, opts, &joints, &beams)?;
    let name = match &opts.name {
        Some(n) => identifier(n),
        None => identifier(if robot.name.is_empty() {
            "robot"
        } else {
            &robot.name
        }),
    };
    let coords = |v: Vec<String>| {
        list(
            &v.into_iter()
                .map(|n| format!("\"{n}\""))
                .collect::<Vec<_>>(),
        )
    };
    let mut s = String::new();
    let _ = write!(
        s,
        "# Written by `flebot import-urdf` from {path} (robot \"{robot}\"). Every length, mass\n\
         # and inertia is a parameter whose source names the URDF element it came from; a\n\
         # parameter holds a magnitude, and its sign is written where it is read. The\n\
         # [actuators] and [controller] sections are illustrative DEFAULTS TO EDIT, not data of\n\
         # the URDF.\n\n\
         [model]\nname = \"{name}\"\ntitle = \"{title}\"\n\n\
         [coordinates]\n# The URDF's revolute and continuous joints in document order.\n\
         joints = {joints}\ndeflections = {defl}\n\n[parameters]\n{params}\n\
         [chain]\n# The tip p: the origin of URDF link \"{tip}\".\ntip = \"{tip_frame}\"\n\n\
         {chain_joints}{chain_fixed}{beam_fixed}{beam_entries}{bodies}{rest}",
        path = one_line(&opts.path),
        robot = one_line(&robot.name),
        title = esc(&format!("{} (imported from {})", robot.name, opts.path)),
        joints = coords(joints.iter().map(|&j| p.frame[j].clone()).collect()),
        defl = coords(beams.deflections.clone()),
        beam_fixed = beams.fixed,
        beam_entries = beams.beams,
        params = w.params,
        tip = one_line(&robot.links[p.tip].name),
        tip_frame = p.link_frame(p.tip),
    );
    Ok(s)
}

/// What the beams add: their entries, the fixed frames that turn a beam's x onto its child
/// joint, the deflection coordinates, each child joint's new parent, and k of the first beam.
#[derive(Default)]
struct BeamsOut {
    beams: String,
    fixed: String,
    deflections: Vec<String>,
    reparent: HashMap<usize, String>,
    scale: Option<String>,
}

/// A `[[chain.fixed]]` entry.
fn fixed_entry(
    out: &mut String,
    comment: &str,
    name: &str,
    parent: &str,
    xyz: &[String],
    rpy: [f64; 3],
) {
    let _ = writeln!(
        out,
        "[[chain.fixed]]\n# {}\nname = \"{name}\"\nparent = \"{parent}\"\norigin = {{ xyz = {}, rpy = ['{}', '{}', '{}'] }}\n",
        one_line(comment),
        list(xyz),
        num(rpy[0]),
        num(rpy[1]),
        num(rpy[2])
    );
}

/// `[[chain.beams]]` and what they need (see [`BeamsOut`]). A beam runs along its parent
/// frame's +x: when the child joint's origin is not on the link's x axis, a fixed frame
/// `<link>_align` (rpy = [0, pitch, yaw]) turns x onto it, and `<link>_unalign` after the beam
/// turns back, so that at e = 0 the child joint sits exactly where the URDF puts it.
fn write_beams(p: &Plan<'_>, w: &mut Writer, opts: &ImportOptions) -> Result<BeamsOut, UrdfError> {
    let mut out = BeamsOut::default();
    for b in &p.beams {
        let (link, joint) = (&p.robot.links[b.link], &p.robot.joints[b.child_joint]);
        let ln = identifier(&link.name);
        let d = joint.origin.xyz.0;
        let element = format!("link `{}`", link.name);
        finite(&opts.path, &element, "child joint origin", &d)?;
        let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if !(len > 1e-9) {
            return Err(UrdfError::BadElement {
                path: opts.path.clone(),
                element,
                message: format!(
                    "its child joint `{}` is at its origin: a flexible link needs a length",
                    joint.name
                ),
            });
        }
        let y = w.names.take(&format!("{ln}_y"), false);
        let z = w.names.take(&format!("{ln}_z"), false);
        let twist = b
            .flex
            .gj
            .map(|_| w.names.take(&format!("{ln}_twist"), false));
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
                w.path, joint.name, d, link.name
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
        out.scale
            .get_or_insert_with(|| format!("'3 * {ei_y} / pow({l}, 3)'"));
        let mut parent = p.link_frame(b.link);
        let aligned = d[1] == 0.0 && d[2] == 0.0 && d[0] > 0.0;
        let align = [0.0, -d[2].atan2(d[0].hypot(d[1])), d[1].atan2(d[0])];
        let zero = vec!["'0'".to_string(); 3];
        if !aligned {
            let name = w.names.take(&format!("{ln}_align"), true);
            fixed_entry(&mut out.fixed, &format!("turns x of link \"{}\" onto its child joint \"{}\" (the beam's direction; numbers computed from the URDF's xyz)", link.name, joint.name), &name, &parent, &zero, align);
            parent = name;
        }
        let beam = w.names.take(&format!("{ln}_beam"), true);
        let _ = writeln!(
            out.beams,
            "[[chain.beams]]\n# URDF link \"{}\" made flexible ({flag}): a cantilever from its origin to joint \"{}\"\n\
             name = \"{beam}\"\nparent = \"{parent}\"\nlength = '{l}'\n\
             deflections = {{ y = \"{y}\", z = \"{z}\"{} }}\nrotation = \"free\"\n\
             ei = {{ y = '{ei_y}', z = '{ei_z}' }}\n{}",
            one_line(&link.name),
            one_line(&joint.name),
            twist.as_ref().map_or(String::new(), |t| format!(", twist = \"{t}\"")),
            gj.map_or(String::new(), |g| format!("gj = '{g}'\n"))
        );
        let mut end = beam.clone();
        if !aligned {
            let back = matrix_rpy(&transpose(&rpy_matrix(align)));
            let name = w.names.take(&format!("{ln}_unalign"), true);
            fixed_entry(
                &mut out.fixed,
                &format!(
                    "turns back from the beam's direction to the axes of link \"{}\"",
                    link.name
                ),
                &name,
                &beam,
                &zero,
                back,
            );
            end = name;
        }
        out.deflections
            .extend([Some(y), Some(z), twist].into_iter().flatten());
        out.reparent.insert(b.child_joint, end);
    }
    Ok(out)
}

/// `[[chain.joints]]` and `[[chain.fixed]]` of the URDF's joints, in document order.
fn write_frames(
    p: &Plan<'_>,
    w: &mut Writer,
    opts: &ImportOptions,
    beams: &BeamsOut,
) -> Result<(String, String), UrdfError> {
    let (mut joints, mut fixed) = (String::new(), String::new());
    for (k, j) in p.robot.joints.iter().enumerate() {
        let f = &p.frame[k];
        let element = format!("joint `{}`", j.name);
        finite(&opts.path, &element, "origin xyz", &j.origin.xyz.0)?;
        finite(&opts.path, &element, "origin rpy", &j.origin.rpy.0)?;
        let (parent, xyz) = match beams.reparent.get(&k) {
            Some(end) => (end.clone(), vec!["'0'".to_string(); 3]),
            None => {
                let xyz = (0..3)
                    .map(|i| {
                        let src = format!("joint `{}` origin xyz[{i}]", j.name);
                        w.param(
                            &format!("{f}_{}", ["x", "y", "z"][i]),
                            j.origin.xyz.0[i],
                            "m",
                            &src,
                        )
                    })
                    .collect();
                (p.link_frame(p.tree.link[&j.parent.link]), xyz)
            }
        };
        let moved = if beams.reparent.contains_key(&k) {
            " (on the flexible parent link's beam: its offset is the beam's length)"
        } else {
            ""
        };
        let head = format!(
            "# URDF joint \"{}\" ({}{}): parent link \"{}\", child link \"{}\"{moved}\nname = \"{f}\"\nparent = \"{parent}\"\n\
             origin = {{ xyz = {}, rpy = ['{}', '{}', '{}'] }}\n",
            one_line(&j.name),
            kind_name(&j.joint_type),
            if matches!(j.joint_type, urdf_rs::JointType::Continuous) { ": a revolute joint without limits" } else { "" },
            one_line(&j.parent.link),
            one_line(&j.child.link),
            list(&xyz),
            num(j.origin.rpy.0[0]),
            num(j.origin.rpy.0[1]),
            num(j.origin.rpy.0[2]),
        );
        if is_moving(&j.joint_type) {
            let a = j.axis.xyz.0;
            finite(&opts.path, &element, "axis", &a)?;
            if !(a.iter().map(|x| x * x).sum::<f64>() > 1e-24) {
                return Err(UrdfError::BadElement {
                    path: opts.path.clone(),
                    element,
                    message: format!("axis {a:?} has no direction"),
                });
            }
            let _ = writeln!(
                joints,
                "[[chain.joints]]\n{head}axis = [{}, {}, {}]\n",
                num(a[0]),
                num(a[1]),
                num(a[2])
            );
        } else {
            let _ = writeln!(fixed, "[[chain.fixed]]\n{head}");
        }
    }
    Ok((joints, fixed))
}

/// `[[bodies]]`: each link's inertial (but the root's) on the link's frame, its tensor rotated
/// by the inertial's rpy (I_link = R I Rᵀ).
fn write_bodies(p: &Plan<'_>, w: &mut Writer, opts: &ImportOptions) -> Result<String, UrdfError> {
    let mut out = String::new();
    let mut names = HashSet::new();
    for (l, link) in p.robot.links.iter().enumerate() {
        let inertial = &link.inertial;
        let m = inertial.mass.value;
        let i = &inertial.inertia;
        let element = format!("link `{}`", link.name);
        let tensor = [
            [i.ixx, i.ixy, i.ixz],
            [i.ixy, i.iyy, i.iyz],
            [i.ixz, i.iyz, i.izz],
        ];
        finite(&opts.path, &element, "inertial mass", &[m])?;
        finite(
            &opts.path,
            &element,
            "inertial origin xyz",
            &inertial.origin.xyz.0,
        )?;
        finite(
            &opts.path,
            &element,
            "inertial origin rpy",
            &inertial.origin.rpy.0,
        )?;
        finite(&opts.path, &element, "inertia", &tensor.concat())?;
        if l == p.tree.root {
            if m != 0.0 {
                let _ = writeln!(out, "# The root link \"{}\" is fixed to the world: its inertial ({} kg) does not enter the model.\n", one_line(&link.name), num(m));
            }
            continue;
        }
        let bad = |message: String| UrdfError::BadElement {
            path: opts.path.clone(),
            element: element.clone(),
            message,
        };
        if m < 0.0 {
            return Err(bad(format!("mass {m} kg is negative")));
        }
        if m == 0.0 {
            continue;
        }
        let rpy = inertial.origin.rpy.0;
        let r = rpy_matrix(rpy);
        let rotated = matmul(&matmul(&r, &tensor), &transpose(&r));
        if (0..3).any(|k| rotated[k][k] < 0.0) {
            return Err(bad(format!("inertia {tensor:?} has a negative moment")));
        }
        let ln = identifier(&link.name);
        let mut body = ln.clone();
        let mut k = 2;
        while !names.insert(body.clone()) {
            body = format!("{ln}_{k}");
            k += 1;
        }
        let mass = w.param(
            &format!("{ln}_m"),
            m,
            "kg",
            &format!("link `{}` inertial mass", link.name),
        );
        let c: Vec<String> = (0..3)
            .map(|k| {
                w.param(
                    &format!("{ln}_c{}", ["x", "y", "z"][k]),
                    inertial.origin.xyz.0[k],
                    "m",
                    &format!(
                        "link `{}` inertial origin xyz[{k}] (the centre of mass)",
                        link.name
                    ),
                )
            })
            .collect();
        let _ = write!(
            out,
            "[[bodies]]\n# URDF link \"{}\"\nname = \"{body}\"\nmass = {mass}\nframe = \"{}\"\nposition = {}\n",
            one_line(&link.name),
            p.link_frame(l),
            list(&c)
        );
        match inertia_entry(w, &ln, &link.name, &rotated, rpy) {
            Some(t) => {
                let _ = writeln!(out, "inertia = {t}\n");
            }
            None => out.push('\n'),
        }
    }
    if !out.contains("[[bodies]]") {
        return Err(UrdfError::BadElement {
            path: opts.path.clone(),
            element: "links".into(),
            message: "no link but the root has a mass: the arm has no inertia".into(),
        });
    }
    Ok(out)
}

/// A body's `inertia = ...` (its upper triangle as parameters, symmetric by construction), or
/// `None` for a point mass (a zero tensor).
fn inertia_entry(
    w: &mut Writer,
    ln: &str,
    link: &str,
    rotated: &M3,
    rpy: [f64; 3],
) -> Option<String> {
    if rotated.iter().flatten().all(|x| *x == 0.0) {
        return None;
    }
    let axes = ["x", "y", "z"];
    let note = if rpy == [0.0; 3] {
        String::new()
    } else {
        format!(", rotated by its origin rpy {rpy:?}")
    };
    let mut e: [[String; 3]; 3] = Default::default();
    for a in 0..3 {
        for b in a..3 {
            let key = format!("i{}{}", axes[a], axes[b]);
            let source = format!("link `{link}` inertial {key}{note}");
            let v = w.param(&format!("{ln}_{key}"), rotated[a][b], "kg*m^2", &source);
            e[a][b] = v.clone();
            e[b][a] = v;
        }
    }
    let rows: Vec<String> = e.iter().map(|r| list(r)).collect();
    Some(list(&rows))
}

/// `[rotors]`, `[energy]`, `[actuators]` and `[controller]`.
fn write_rest(
    p: &Plan<'_>,
    w: &mut Writer,
    opts: &ImportOptions,
    joints: &[usize],
    beams: &BeamsOut,
) -> Result<String, UrdfError> {
    let mut out = String::new();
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
        let _ = writeln!(out, "[rotors]\n# --armature: M11 += diag(inertia) (Pinocchio's model.armature)\ninertia = {}\n", list(&items));
    }
    let g: Vec<String> = (0..3)
        .map(|k| format!("'{}'", w.plain(&format!("gravity_{}", ["x", "y", "z"][k]), opts.gravity[k], "m/s^2", "flebot import-urdf --gravity (default 0,0,-9.81): gravity in the root link's frame")))
        .collect();
    let elastic = if beams.deflections.is_empty() {
        "# A rigid arm: no elastic energy.\n"
    } else {
        "# elastic: the beams' (1/2 (3 EI/L^3) (y^2 + z^2) + 1/2 (GJ/L) twist^2 per beam)\n"
    };
    let _ = writeln!(out, "[energy]\n{elastic}gravity = {}\n", list(&g));
    let (mut psi, mut omega) = (Vec::new(), Vec::new());
    for &j in joints {
        let joint = &p.robot.joints[j];
        let (e, v) = (joint.limit.effort, joint.limit.velocity);
        let f = &p.frame[j];
        let limited = e.is_finite() && e > 0.0 && v.is_finite() && v > 0.0;
        let (pv, ov, why) = if limited {
            (e / DRIVER_VOLTS, DRIVER_VOLTS / v, format!("illustrative driver, a default to edit: URDF joint `{}` <limit effort={} velocity={}>, so that {} V gives the effort at stall and the velocity at no load", joint.name, num(e), num(v), num(DRIVER_VOLTS)))
        } else {
            (1.0, 1.0, format!("illustrative driver, a default to edit: URDF joint `{}` gives no effort and velocity limits", joint.name))
        };
        psi.push(format!(
            "'{}'",
            w.plain(&format!("Psi_{f}"), pv, "N*m/V", &why)
        ));
        omega.push(format!(
            "'{}'",
            w.plain(&format!("Omega_{f}"), ov, "V*s/rad", &why)
        ));
    }
    let _ = writeln!(
        out,
        "[actuators]\n# DEFAULTS TO EDIT: velocity-reference drivers tau = Psi (V_ref - Omega theta_dot) made up from\n\
         # the URDF's joint limits (a URDF has no driver data).\npsi = {}\nomega = {}\n",
        list(&psi),
        list(&omega)
    );
    let n_f = beams.deflections.len();
    let poles = vec!["[0.9, 0.1]".to_string(); n_f];
    let _ = writeln!(
        out,
        "[controller]\n# DEFAULTS TO EDIT: the sampling period, the scale factor k (the first beam's 3 EI/L^3,\n\
         # 1 for a rigid arm), one pole pair per deflection and the PI gains per tip coordinate.\n\
         Ts = {{ value = 0.0078125, unit = \"s\", source = \"flebot import-urdf default (128 Hz), to edit\" }}\n\
         scale = {}\npoles = {}\nKP = [8.0, 8.0, 8.0]\nKI = [16.0, 16.0, 16.0]\nvoltage_limit = {}",
        beams.scale.as_deref().unwrap_or("'1'"),
        list(&poles),
        num(DRIVER_VOLTS)
    );
    Ok(out)
}

/// Write `text` to `path` atomically: a temporary file in the same directory, then a rename,
/// so that `path` is either untouched or complete; the temporary file never stays behind.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), UrdfError> {
    use std::io::Write;
    let fail = |message: String| UrdfError::Write {
        path: path.display().to_string(),
        message,
    };
    let file_name = path
        .file_name()
        .ok_or_else(|| fail("not a file name".into()))?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    let tmp = dir.join(format!(
        ".{}.tmp-{}",
        file_name.to_string_lossy(),
        std::process::id()
    ));
    let result = std::fs::File::create_new(&tmp)
        .and_then(|mut f| {
            f.write_all(text.as_bytes())?;
            f.sync_all()
        })
        .and_then(|()| std::fs::rename(&tmp, path));
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(fail(e.to_string()));
    }
    Ok(())
}
