//! The spec format of a lumped flexible-arm model, its loader and its validator.
//!
//! A spec is a TOML file (see `models/flebot2.toml` in the workspace, and the README's "How to write
//! a spec") that declares the coordinates, the numeric parameters with their units and sources,
//! named definitions (expressions), the tip kinematics, the lumped bodies, rotor inertias, the
//! elastic energy, the gravity vector, the actuators and the controller settings, plus an
//! optional transcription of a printed model (`[printed]`) that the derivation never reads.
//!
//! [`load`] returns a validated [`Spec`] or a [`SpecError`] whose every [`Diagnostic`] names
//! the file, line, column and offending text. Loading never panics on any input.
//!
//! This crate knows nothing of derivatives or code: that is `flebot-codegen`'s job.

pub mod consts;
pub mod diag;
pub mod eval;
pub mod experiment;
pub mod expr;
mod load;
pub mod output;
pub mod units;

/// The limits of the format, each checked before the work it bounds, with a typed error
/// ([`ErrorKind::Limit`]) naming the place (README "Limits and failure behaviour").
pub mod limits {
    /// Largest spec or experiment file, bytes (checked before it is read to the end).
    pub const MAX_FILE_BYTES: u64 = 4 << 20;
    /// Longest expression, bytes.
    pub const MAX_EXPR_BYTES: usize = 4096;
    /// Deepest nesting of parentheses, brackets, calls and unary minus in one expression.
    pub const MAX_DEPTH: usize = 64;
    /// Longest number literal or name, bytes.
    pub const MAX_TOKEN_BYTES: usize = 64;
    /// Most binary operators in one expression.
    pub const MAX_OPERATORS: usize = 512;
    /// Largest |n| of `pow(x, n)`.
    pub const MAX_POW_EXPONENT: i32 = 64;
    /// Most frames (joints, fixed frames and beams) in a `[chain]`.
    pub const MAX_CHAIN_FRAMES: usize = 256;
    /// Most coordinates (joints and deflections together): a pre-check of the derivation's
    /// size (flebot-codegen's budget bounds its work and memory).
    pub const MAX_COORDINATES: usize = 128;
}

pub use diag::{Diagnostic, ErrorKind, Severity, Source, Span, SpecError, TextSpan};
pub use expr::{BinOp, Expr, ExprKind, Func};

/// A coordinate (joint angle or deflection).
#[derive(Clone, Debug, PartialEq)]
pub struct Coord {
    pub name: String,
    pub span: Span,
}

/// A numeric parameter with its provenance.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    pub name: String,
    pub span: Span,
    pub value: f64,
    pub value_span: Span,
    pub unit: Option<String>,
    /// Where the unit string is (set by the loader whenever `unit` is).
    pub unit_span: Option<TextSpan>,
    pub source: Option<String>,
    /// The value the source prints, when the spec uses another one (see `note`).
    pub printed: Option<f64>,
    pub note: Option<String>,
    /// `runtime = true`: generated code reads this parameter at run time (a field of the
    /// generated `Params`) instead of folding its value in.
    pub runtime: bool,
}

/// The value of a definition: a scalar expression, a vector or a matrix of them.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Scalar(Expr),
    Vector(Vec<Expr>),
    Matrix(Vec<Vec<Expr>>),
}

impl Value {
    /// (rows, cols): a scalar is (1, 1) and a vector of n is (n, 1).
    pub fn shape(&self) -> (usize, usize) {
        match self {
            Value::Scalar(_) => (1, 1),
            Value::Vector(v) => (v.len(), 1),
            Value::Matrix(m) => (m.len(), m.first().map_or(0, |r| r.len())),
        }
    }
    /// The entries in row-major order.
    pub fn entries(&self) -> Vec<&Expr> {
        match self {
            Value::Scalar(e) => vec![e],
            Value::Vector(v) => v.iter().collect(),
            Value::Matrix(m) => m.iter().flatten().collect(),
        }
    }
}

/// A named expression.
#[derive(Clone, Debug, PartialEq)]
pub struct Definition {
    pub name: String,
    pub span: Span,
    pub value: Value,
    /// Whether it depends (transitively) on a coordinate.
    pub depends_on_coordinates: bool,
}

/// A body: a point mass, or a rigid body with an inertia tensor when it is attached to a
/// frame of the `[chain]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Body {
    pub name: String,
    pub span: Span,
    pub mass: Expr,
    /// The centre of mass in the base frame (for a body on a chain frame, `o + R·offset`,
    /// built by the loader from the frame's `o_<frame>` and `R_<frame>`).
    pub position: Vec<Expr>,
    /// The chain frame the body is attached to (`frame = "…"`), if any.
    pub frame: Option<String>,
    /// The centre of mass in the frame's axes, as written (with `frame`).
    pub offset: Option<Vec<Expr>>,
    /// The inertia tensor about the centre of mass in the frame's axes, row-major (9 entries,
    /// symmetric); `None` for a point mass.
    pub inertia: Option<Vec<Expr>>,
    /// The frame's rotation matrix (9 entries, row-major, in the base frame), with `inertia`.
    pub rotation: Option<Vec<Expr>>,
}

/// How a chain frame follows from its parent.
#[derive(Clone, Debug, PartialEq)]
pub enum FrameKind {
    /// A revolute joint about `axis` (unit, in the frame after `origin`); the frame's name is
    /// its joint coordinate.
    Revolute { axis: [f64; 3] },
    /// A fixed transform.
    Fixed,
    /// A flexible segment along its parent's +x: tip at `[length, y, z]`, rotated by
    /// `I + [phi]x` (small angles), or with `beam_rotation = "cayley"` by the proper rotation
    /// whose first order that is.
    Beam(Box<Beam>),
}

/// A flexible segment of a chain.
#[derive(Clone, Debug, PartialEq)]
pub struct Beam {
    pub length: Expr,
    /// The deflection coordinates it owns: tip displacement along y and z, twist about x.
    pub y: Option<String>,
    pub z: Option<String>,
    pub twist: Option<String>,
    /// The tip rotation (phi_x, phi_y, phi_z): as written, or the slope a bare tip force
    /// gives (`rotation = "free"`, the default: phi_x = twist, phi_y = -3z/2L, phi_z = 3y/2L).
    pub rotation: [Expr; 3],
    /// Bending stiffness EI for the deflection along y and along z, torsional stiffness GJ.
    pub ei_y: Option<Expr>,
    pub ei_z: Option<Expr>,
    pub gj: Option<Expr>,
}

/// One frame of a `[chain]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub name: String,
    pub span: Span,
    /// `None`: the base.
    pub parent: Option<String>,
    /// The fixed transform from the parent's frame (translation, then roll-pitch-yaw about
    /// fixed axes, R = Rz(yaw) Ry(pitch) Rx(roll), as URDF); zero for a beam.
    pub xyz: [Expr; 3],
    pub rpy: [Expr; 3],
    pub kind: FrameKind,
}

/// The `[chain]` section: frames in file order (every parent before its children).
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    pub frames: Vec<Frame>,
    /// The frame whose origin is the tip p (when `[kinematics]` does not give it).
    pub tip: String,
    /// `deflection_order = 1`: the tip and every body's position and rotation are taken to
    /// first order in the deflections (the lumped model's kinematics).
    pub first_order: bool,
    /// `dynamics = "recursive" | "lagrange"`: how M, h, g, the forward dynamics and the
    /// Jacobians are derived (`None`: the default, recursive wherever it applies; see
    /// `flebot_codegen::recursive::path`).
    pub dynamics: Option<DynamicsPath>,
    /// Where `dynamics` is written (for diagnostics).
    pub dynamics_span: Option<Span>,
    /// `forward_dynamics = "articulated" | "ldlt"`: on the recursive path, q̈ by the
    /// articulated-body recursion or by the LDLᵀ of the recursive M (`None`: the default,
    /// the LDLᵀ, `flebot_codegen::recursive::forward_method`).
    pub forward: Option<ForwardMethod>,
    /// `beam_rotation = "cayley"`: a beam's tip turns by the proper (Cayley) rotation of φ;
    /// `false` (`"small-angle"`, the default): by `I + [φ]×`, which is not a rotation.
    pub cayley: bool,
    /// `task = "pose"` (issue 26; where it is written): the tip is the frame `tip`, its
    /// origin and its rotation, six task coordinates (`None`: `"position"`, the default, the
    /// tip is the frame's origin).
    pub pose: Option<Span>,
}

/// The derivation a `[chain]` spec asks for with `dynamics = "…"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DynamicsPath {
    /// Spatial-algebra recursions (composite-rigid-body M, recursive Newton–Euler h and g),
    /// written out symbolically at build time.
    Recursive,
    /// The Lagrangian derivation: M = Σ Jᵀ m J + J_ωᵀ I J_ω, h from M's derivatives, g = ∂V/∂q.
    Lagrange,
}

/// How the recursive path computes the forward dynamics (`forward_dynamics = "…"` of
/// `[chain]`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ForwardMethod {
    /// The articulated-body algorithm, unrolled (three passes over the links).
    Articulated,
    /// The LDLᵀ of the whole `M + diag(shift)` from the recursive M, h and g.
    Ldlt,
}

/// Motor drivers of speed-reference type, eq (11): `tau = Psi (V_ref - Omega theta_dot)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Actuators {
    pub psi: Vec<Expr>,
    pub omega: Vec<Expr>,
}

/// One conjugate pair `re +- im j` of closed-loop poles, for one deflection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PolePair {
    pub re: f64,
    pub im: f64,
    pub span: Span,
}

/// Controller settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Controller {
    /// Sampling period, s.
    pub ts: f64,
    pub ts_span: Span,
    /// The unit written for Ts (`Ts = { value, unit }`), checked by the unit analysis.
    pub ts_unit: Option<String>,
    pub ts_unit_span: Option<TextSpan>,
    /// The scale factor k of eq (14).
    pub scale: Expr,
    /// One pair per deflection, in the order of the deflections.
    pub poles: Vec<PolePair>,
    pub poles_span: Span,
    /// Diagonal of K_P and K_I, eq (13).
    pub kp: Vec<f64>,
    pub ki: Vec<f64>,
    /// Driver voltage limit, V (optional).
    pub voltage_limit: Option<f64>,
    /// Smallest admissible singular value of J_theta, m/rad (optional).
    pub singularity_threshold: Option<f64>,
    /// The posture objective of a redundant pose task (`posture`, `posture_gain`; DESIGN 3e).
    pub posture: Option<Posture>,
}

/// The posture objective of a redundant pose task (more than six joints): the spare joints'
/// motion `(I − J⁺J) k_0 W⁻¹ (θ_0 − θ)` in the null space of the pose Jacobian (DESIGN 3e).
#[derive(Clone, Debug, PartialEq)]
pub struct Posture {
    /// θ_0, rad, one per joint.
    pub theta: Vec<f64>,
    /// k_0 >= 0, 1/s.
    pub gain: f64,
    /// Where `controller.posture` is written.
    pub span: Span,
}

/// A transcription of a printed model: its own definitions and the quantities as printed.
#[derive(Clone, Debug, PartialEq)]
pub struct Printed {
    pub source: Option<String>,
    /// Topologically sorted.
    pub definitions: Vec<Definition>,
    pub quantities: Vec<Definition>,
    /// Names used in the transcription that it never defines (as printed: reported, not fatal).
    pub undefined: Vec<(String, Span)>,
}

/// A validated spec.
#[derive(Clone, Debug)]
pub struct Spec {
    pub source: Source,
    pub name: String,
    pub title: Option<String>,
    pub reference: Option<String>,
    pub joints: Vec<Coord>,
    pub deflections: Vec<Coord>,
    pub parameters: Vec<Parameter>,
    /// Topologically sorted: every definition comes after the ones it reads.
    pub definitions: Vec<Definition>,
    pub tip: Vec<Expr>,
    pub bodies: Vec<Body>,
    /// Rotor inertia per joint (may be empty: no rotors).
    pub rotors: Vec<Expr>,
    pub elastic: Expr,
    pub gravity: Vec<Expr>,
    pub actuators: Option<Actuators>,
    pub controller: Controller,
    pub printed: Option<Printed>,
    /// The kinematic chain, when the spec has a `[chain]` section (its frames are already
    /// definitions `o_<frame>`, `R_<frame>`, read by the tip and the bodies).
    pub chain: Option<Chain>,
    /// Whether derive takes the kinematics (tip, bodies) to first order in e.
    pub first_order_kinematics: bool,
    /// Findings that do not stop the spec from compiling.
    pub warnings: Vec<Diagnostic>,
}

impl Spec {
    pub fn n_r(&self) -> usize {
        self.joints.len()
    }
    pub fn n_f(&self) -> usize {
        self.deflections.len()
    }
    /// Dimension of the tip position p.
    pub fn m(&self) -> usize {
        self.tip.len()
    }
    /// Whether the task is the pose of the chain's tip frame (`[chain] task = "pose"`).
    pub fn pose_task(&self) -> bool {
        self.chain.as_ref().is_some_and(|c| c.pose.is_some())
    }
    /// The task's dimension: 6 for a pose task, else the tip's [`Spec::m`].
    pub fn task_dim(&self) -> usize {
        if self.pose_task() {
            6
        } else {
            self.m()
        }
    }
    pub fn parameter(&self, name: &str) -> Option<&Parameter> {
        self.parameters.iter().find(|p| p.name == name)
    }
    pub fn definition(&self, name: &str) -> Option<&Definition> {
        self.definitions.iter().find(|d| d.name == name)
    }
}

/// Load and validate a spec from its text; `name` is the file name used in diagnostics.
pub fn load(name: &str, text: &str) -> Result<Spec, SpecError> {
    load::load(Source::new(name, text))
}

/// Read and load a spec file.
pub fn load_file(path: impl AsRef<std::path::Path>) -> Result<Spec, SpecError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let fail = |kind, message: String| {
        let src = Source::new(name.clone(), "");
        Err(SpecError {
            diagnostics: vec![src.diagnostic(Severity::Error, kind, Span::default(), message)],
        })
    };
    match read_bounded(path, limits::MAX_FILE_BYTES) {
        Ok(Some(text)) => load(&name, &text),
        Ok(None) => fail(
            ErrorKind::Limit,
            format!(
                "cannot read spec: larger than {} MiB",
                limits::MAX_FILE_BYTES >> 20
            ),
        ),
        Err(e) => fail(ErrorKind::Io, format!("cannot read spec: {e}")),
    }
}

/// The file's text, or `None` if it holds more than `max` bytes (read no further than that:
/// `/dev/zero` ends at once), or an I/O or UTF-8 error.
pub(crate) fn read_bounded(path: &std::path::Path, max: u64) -> std::io::Result<Option<String>> {
    use std::io::Read;
    let f = std::fs::File::open(path)?;
    let mut bytes = Vec::new();
    f.take(max + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Ok(None);
    }
    String::from_utf8(bytes)
        .map(Some)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
}
