//! URDF in and out of flebot specs, as a library (the `flebot import-urdf` and `export-urdf`
//! commands are thin glue over it).
//!
//! - [`import`]: a URDF ([`read`] or [`parse`]) becomes a spec with a `[chain]`, built as data
//!   ([`spec::SpecDoc`]) and written as TOML by `toml_edit` ([`Imported::to_toml`]), every
//!   number a parameter whose source names the URDF element it came from. The chain is the path
//!   from the root link to the tip (by default the end of the longest chain, [`tree`]); a
//!   joint can be made rigid at a value ([`Lock`], `--lock`); a branch off the path rides on
//!   its parent link as one rigid body, its masses and inertias composed exactly
//!   ([`geometry::Inertial::compose`]); links can be made flexible beams ([`Flexible`]).
//! - [`export`]: the rigid part of a chain spec (deflections locked at 0) as a URDF.
//!
//! The URDF conventions are those of `benches/peer/urdf/NOTES.md` (Pinocchio's): child frame
//! = parent · Trans(xyz) · Rot(rpy) · Rot(axis, θ), R(rpy) = Rz(y) Ry(p) Rx(r), the axis
//! normalised, the inertial's rpy rotating its tensor, the root link fixed to the world.
//!
//! Nothing here knows a particular arm: every number of a spec comes from the URDF or a flag.
//! It is not a URDF validator: what the import does not need (visuals, collisions,
//! transmissions, gazebo tags) is not read.

mod export;
pub mod geometry;
mod import;
pub mod names;
mod read;
pub mod spec;
pub mod tree;

pub use export::export;
pub use import::{import, Imported};
pub use read::{parse, read, Urdf, MAX_URDF_BYTES, MAX_XML_DEPTH};

use std::path::Path;

/// The drivers' voltage of the illustrative `[actuators]`: full voltage gives the URDF's
/// `<limit effort>` at stall and its `<limit velocity>` at no load.
pub const DRIVER_VOLTS: f64 = 10.0;

/// The range of a beam's tip stiffness an import admits (3 EI/L^3 in N/m, GJ/L in N·m/rad).
pub const BEAM_STIFFNESS: (f64, f64) = (1e-6, 1e12);

/// Most frames (joints, fixed frames, beams) of an imported chain: the spec's limit.
pub const MAX_FRAMES: usize = flebot_model_spec::limits::MAX_CHAIN_FRAMES;

/// Where in the URDF something is: the element (`joint `j2``), and its line when known.
#[derive(Clone, Debug, PartialEq)]
pub struct At {
    pub path: String,
    /// 1-based line of the element's start tag, when it could be found.
    pub line: Option<usize>,
    pub element: String,
}

impl std::fmt::Display for At {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{l}: {}", self.path, self.element),
            None => write!(f, "{}: {}", self.path, self.element),
        }
    }
}

/// Why an import or export failed: what, and where (the file and line, the element, the flag).
#[derive(Clone, Debug, PartialEq)]
pub enum UrdfError {
    /// The file cannot be read (missing, a directory, too large, not UTF-8).
    Read { path: String, message: String },
    /// Not a URDF the reader understands (XML syntax, a missing attribute, a bad number).
    Malformed { path: String, message: String },
    /// No revolute or continuous joint left free: nothing to move.
    NoJoints { path: String },
    /// A joint type the chain does not have (prismatic, floating, planar, spherical) that is
    /// not locked.
    UnsupportedJoint { at: At, kind: String, hint: String },
    /// Links and joints do not form one tree (a loop, several roots, a link twice).
    NotATree { path: String, message: String },
    /// A link named by a flag (`--flexible`, `--tip`) that the URDF does not have.
    UnknownLink {
        flag: String,
        link: String,
        known: Vec<String>,
    },
    /// A joint named by a flag (`--lock`) that the URDF does not have.
    UnknownJoint {
        flag: String,
        joint: String,
        known: Vec<String>,
    },
    /// A flag's value is malformed or out of range.
    BadFlag { flag: String, message: String },
    /// A link or joint whose data cannot be imported (a negative mass, a beam of no length,
    /// a mimic joint whose leader moves, a free joint on a branch).
    BadElement { at: At, message: String },
    /// `export-urdf` of a spec without a `[chain]`, or with something URDF cannot say.
    Export { spec: String, message: String },
    /// The spec the import built does not load (a bug of the import: every URDF it cannot
    /// say should have been refused with its reason before).
    Unsound { path: String, message: String },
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
                "{path}: no revolute or continuous joint (that is not locked): a spec needs at \
                 least one joint"
            ),
            UrdfError::UnsupportedJoint { at, kind, hint } => write!(
                f,
                "{at} is {kind}: import-urdf handles revolute, continuous and fixed joints{hint}"
            ),
            UrdfError::NotATree { path, message } => {
                write!(f, "{path}: not a kinematic tree: {message}")
            }
            UrdfError::UnknownLink { flag, link, known } => write!(
                f,
                "{flag}: the URDF has no link `{link}` (its links: {})",
                known.join(", ")
            ),
            UrdfError::UnknownJoint { flag, joint, known } => write!(
                f,
                "{flag}: the URDF has no joint `{joint}` (its joints: {})",
                known.join(", ")
            ),
            UrdfError::BadFlag { flag, message } => write!(f, "{flag}: {message}"),
            UrdfError::BadElement { at, message } => write!(f, "{at}: {message}"),
            UrdfError::Export { spec, message } => write!(f, "{spec}: export-urdf: {message}"),
            UrdfError::Write { path, message } => write!(f, "{path}: cannot write: {message}"),
            UrdfError::Unsound { path, message } => write!(
                f,
                "{path}: import-urdf built a spec that does not load, and wrote nothing (a bug \
                 of import-urdf, please report it with the URDF): {message}"
            ),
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

/// `--lock JOINT[=VALUE]`: the joint becomes rigid at VALUE (rad for a revolute or
/// continuous joint, m for a prismatic one; 0 when left out).
#[derive(Clone, Debug, PartialEq)]
pub struct Lock {
    pub joint: String,
    pub value: Option<f64>,
}

/// What `import-urdf` is told besides the URDF.
#[derive(Clone, Debug)]
pub struct ImportOptions {
    /// The URDF's name in messages and in the spec's sources.
    pub path: String,
    pub flexible: Vec<Flexible>,
    pub lock: Vec<Lock>,
    /// The link whose origin is the tip (default: the end of the longest chain, see
    /// [`tree::Tree::default_tip`]).
    pub tip: Option<String>,
    /// m/s², in the base (root link) frame.
    pub gravity: [f64; 3],
    /// `[model] name` (default: the robot's name, made an identifier).
    pub name: Option<String>,
    /// Rotor inertias per joint, kg·m² (`[rotors]`; Pinocchio's armature).
    pub armature: Option<Vec<f64>>,
    /// `--beam-rotation cayley`: `[chain] beam_rotation = "cayley"` (the beams turn by proper
    /// rotations, which the recursive dynamics need); false writes no key (small angles).
    pub cayley: bool,
    /// `--task pose`: `[chain] task = "pose"` (issue 26: the tip frame's pose is the task, six
    /// gains per PI matrix); false writes no key (a position task).
    pub pose: bool,
}

impl ImportOptions {
    pub fn new(path: &str) -> Self {
        ImportOptions {
            path: path.to_string(),
            flexible: Vec::new(),
            lock: Vec::new(),
            tip: None,
            gravity: [0.0, 0.0, -9.81],
            name: None,
            armature: None,
            cayley: false,
            pose: false,
        }
    }
}

pub(crate) fn flag_error(flag: &str, message: String) -> UrdfError {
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

/// `--beam-rotation small-angle|cayley`: whether the beams turn by proper (Cayley) rotations.
pub fn parse_beam_rotation(s: &str) -> Result<bool, UrdfError> {
    match s.trim() {
        "small-angle" => Ok(false),
        "cayley" => Ok(true),
        _ => Err(flag_error(
            "--beam-rotation",
            format!("expected small-angle or cayley, found `{s}`"),
        )),
    }
}

/// `--task position|pose`: whether the task is the tip frame's pose (issue 26).
pub fn parse_task(s: &str) -> Result<bool, UrdfError> {
    match s.trim() {
        "position" => Ok(false),
        "pose" => Ok(true),
        _ => Err(flag_error(
            "--task",
            format!("expected position or pose, found `{s}`"),
        )),
    }
}

/// `--lock JOINT[=VALUE]` (VALUE a finite number: rad, or m for a prismatic joint).
pub fn parse_lock(s: &str) -> Result<Lock, UrdfError> {
    let flag = format!("--lock {s}");
    let (joint, value) = match s.split_once('=') {
        Some((j, v)) => (j.trim(), Some(parse_numbers(&flag, v, Some(1))?[0])),
        None => (s.trim(), None),
    };
    if joint.is_empty() {
        return Err(flag_error(
            &flag,
            "expected JOINT[=VALUE]: no joint name".into(),
        ));
    }
    Ok(Lock {
        joint: joint.to_string(),
        value,
    })
}

/// A number as specs and URDFs are written here: the shortest text that reads back to the
/// same f64 (`-0` as `0.0`).
pub(crate) fn num(x: f64) -> String {
    let x = if x == 0.0 { 0.0 } else { x };
    format!("{x:?}")
}

/// Write `text` to `path` atomically and never over what is not a regular file
/// ([`flebot_model_spec::output::write_atomic`]: `path` is either untouched or complete, a
/// symbolic link or a device is refused, the temporary file never stays behind).
pub fn write_atomic(path: &Path, text: &str) -> Result<(), UrdfError> {
    flebot_model_spec::output::write_atomic(path, text.as_bytes()).map_err(|e| UrdfError::Write {
        path: path.display().to_string(),
        message: e.message,
    })
}
