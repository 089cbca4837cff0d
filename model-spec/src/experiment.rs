//! The experiment as data: what `flebot simulate` runs on an arm, read from a TOML file (the
//! FLEBOT II trials are `experiments/flebot2-trials.toml`; README "Experiments").
//!
//! A file gives the desired tip path (the geometric path `p(s)` and the time law `s(t)`, as
//! expressions in the spec grammar, [`crate::expr`]), the timing, the start point and the first
//! guess of its inverse kinematics, the working region, the payload cases, the figures-of-merit
//! settings, the sensor noise levels, the figures the paper reports and the robustness map's
//! axes (`[sweep]`, [`Sweep`]). [`load`] returns a
//! checked [`Experiment`] or an [`ExperimentError`] whose every [`Diagnostic`] names the file,
//! line, column and offending text, as the spec loader's do. Loading never panics.
//!
//! Checked here: the sections and keys, the types, every number finite and in its range, the
//! names the path reads, and the dimensions against each other (the path, the start point and
//! the reported errors have one length; the guess and the region another). The dimensions
//! against an arm, and the path's values, are checked where the arm and an evaluator are (the
//! `flebot` CLI and `flebot_codegen::experiment`).
//!
//! This file is long: the experiment format, one loader per section with its checks, sharing the
//! located errors of this file.

use std::fmt;

use toml::de::{DeTable, DeValue};

use crate::diag::{Diagnostic, ErrorKind, Severity, Source, Span};
use crate::expr::{self, Expr};
use crate::load::cx::{sp, Cx, V};

/// Shortest motion T, s (the metrics window is [1 s, T]).
pub const MIN_T: f64 = 1.0;
/// Longest motion T, s (with the hold, the time series of 10 minutes is kept in memory).
pub const MAX_T: f64 = 300.0;
/// Longest hold after the motion, s.
pub const MAX_HOLD: f64 = 300.0;
/// Most trials run one after the other.
pub const MAX_TRIALS: usize = 16;
/// Most points of `path.samples`.
pub const MAX_SAMPLES: usize = 4096;
/// Most payloads of a sweep.
pub const MAX_SWEEP: usize = 256;
/// Most values of one axis of the robustness map ([`Sweep`]).
pub const MAX_SWEEP_AXIS: usize = 64;
/// Most points of the robustness map (the product of its axes' lengths).
pub const MAX_SWEEP_POINTS: usize = 100_000;
/// Largest relative stiffness error of the robustness map's plants.
pub const MAX_STIFFNESS_ERROR: f64 = 10.0;
/// Largest multiple of the `[noise]` levels, and of the arm's sampling period, in the map.
pub const MAX_SWEEP_FACTOR: f64 = 100.0;
/// Most task-space dimensions and joints.
pub const MAX_DIM: usize = 16;
/// The names a path may read besides its definitions: time, duration, path parameter, π.
pub const PATH_NAMES: [&str; 4] = ["t", "T", "s", "pi"];
/// The figures of a trial that the paper numbers (the keys of `figures`), in the order the
/// report writes them.
pub const FIGURES: [&str; 5] = ["deflection", "tracking", "error", "accel", "trace"];

/// A checked experiment.
#[derive(Clone, Debug)]
pub struct Experiment {
    pub source: Source,
    /// Short name of the arm and its experiment, for titles (`FLEBOT II`).
    pub name: String,
    /// The embedded arm it runs on (`flebot2`), and where the file says so.
    pub arm: String,
    pub arm_span: Span,
    /// Trials run one after the other, each from the state in which the previous one ends.
    pub trials: usize,
    /// Duration T of the motion, s.
    pub t_motion: f64,
    /// Hold of p_d(T) after T, s.
    pub hold: f64,
    pub path: Path,
    pub start: Start,
    pub region: Region,
    pub payload: Option<Payload>,
    pub metrics: MetricsSettings,
    /// Sensor noise standard deviations of `--noise` (None: the file gives none).
    pub noise: Option<NoiseLevels>,
    /// What the paper reports, per trial (may be fewer than `trials`).
    pub paper: Vec<PaperTrial>,
    /// The deflections in the order of the paper's figures, each with its caption (empty:
    /// the arm's order, no caption).
    pub deflection_figures: Vec<(String, String)>,
    /// The robustness map of `flebot simulate --sweep` (None: the file has no `[sweep]`).
    pub sweep: Option<Sweep>,
}

/// The robustness map (`[sweep]`): a grid of plants and sampling periods, each point both
/// trials, with the controller believing the experiment's controller payload, the model's
/// stiffness and the period the grid point runs at.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// The plant's payloads, kg (the experiment needs a `[payload]` section).
    pub payload: Vec<f64>,
    /// The plant's relative stiffness errors (0: the model's; each in (−1,
    /// [`MAX_STIFFNESS_ERROR`]]): every elastic force of the plant times `1 + error`.
    pub stiffness_error: Vec<f64>,
    /// Sensor noise, multiples of the `[noise]` levels (0: exact sensors; a positive one
    /// needs a `[noise]` section).
    pub noise: Vec<f64>,
    /// Sampling periods of the controller and the plant's zero-order hold, multiples of the
    /// arm's Ts.
    pub ts_factor: Vec<f64>,
}

impl Sweep {
    /// The number of grid points (per law).
    pub fn points(&self) -> usize {
        self.payload.len() * self.stiffness_error.len() * self.noise.len() * self.ts_factor.len()
    }
}

/// A named expression of the path.
#[derive(Clone, Debug, PartialEq)]
pub struct PathDefinition {
    pub name: String,
    pub span: Span,
    pub value: Expr,
}

/// The desired path: p_d(t) = p(s(t)) on [0, T], p_d(0) before, p_d(T) after.
#[derive(Clone, Debug, PartialEq)]
pub struct Path {
    /// The geometric path p(s), one expression per task-space coordinate (reads s, pi and
    /// definitions that do not read t or T).
    pub p: Vec<Expr>,
    /// The time law s(t) (reads t, T, pi and definitions that do not read s).
    pub s: Expr,
    /// Named expressions, in file order; each reads the names above it.
    pub definitions: Vec<PathDefinition>,
    /// Points of p(s) at s = k / samples (the audit's targets).
    pub samples: usize,
    /// The tip frame's orientation along the path (`[path.orientation]`, a pose task's; None:
    /// a position path).
    pub orientation: Option<Orientation>,
}

/// Most keyframes of an orientation path.
pub const MAX_KEYFRAMES: usize = 256;
/// Largest departure of a keyframe quaternion's norm from 1.
pub const QUATERNION_TOLERANCE: f64 = 1e-6;

/// The orientation path of a pose task (`[path.orientation]`): keyframes of the tip frame's
/// rotation (its axes in the base frame) at knots of the path parameter s, with the path's
/// time law s(t); between two knots the rotation moves along the geodesic of SO(3) from one
/// keyframe to the next, `R(s) = R_k exp(σ log(R_kᵀ R_(k+1)))`, σ = (s − s_k)/(s_(k+1) − s_k)
/// (slerp), before the first knot and after the last it holds.
#[derive(Clone, Debug, PartialEq)]
pub struct Orientation {
    /// The keyframes as unit quaternions `[w, x, y, z]` (given so, normalised, or from
    /// rotation vectors `r`: `[cos(|r|/2), sin(|r|/2) r/|r|]`).
    pub keyframes: Vec<[f64; 4]>,
    /// The knots s_k, strictly increasing (default `k / (n − 1)`, `[0]` for one keyframe).
    pub at: Vec<f64>,
    /// Where the file gives the keyframes.
    pub span: Span,
}

/// The unit quaternion `[w, x, y, z]` of the rotation vector `r` (rad).
pub fn quaternion_of_rotation_vector(r: [f64; 3]) -> [f64; 4] {
    let a = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    if a < 1e-8 {
        // sin(a/2)/a = 1/2 − a²/48 + …
        let k = 0.5 - a * a / 48.0;
        return [1.0 - a * a / 8.0, k * r[0], k * r[1], k * r[2]];
    }
    let k = (0.5 * a).sin() / a;
    [(0.5 * a).cos(), k * r[0], k * r[1], k * r[2]]
}

impl Path {
    /// Dimension of the task space.
    pub fn dim(&self) -> usize {
        self.p.len()
    }
}

/// Trial 1's start: the tip position at rest in static equilibrium, and the first guess of θ
/// for its inverse kinematics.
#[derive(Clone, Debug, PartialEq)]
pub struct Start {
    pub tip: Vec<f64>,
    pub guess: Vec<f64>,
    /// A pose task's start orientation, a unit quaternion `[w, x, y, z]` (`[start]
    /// orientation`, a rotation vector in the file; None: the orientation path's at s(0)).
    pub orientation: Option<[f64; 4]>,
}

/// The working region: a box of joint angles, rad, and |e_i| ≤ e_max, m.
#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    pub theta: Vec<(f64, f64)>,
    pub e_max: f64,
}

/// The payload cases.
#[derive(Clone, Debug, PartialEq)]
pub struct Payload {
    /// The arm's run-time parameter that is the payload.
    pub parameter: String,
    pub parameter_span: Span,
    /// The plant's and the controller's payload, kg.
    pub plant: f64,
    pub controller: f64,
    /// The suite's sweep of the plant's payload, kg.
    pub sweep: Vec<f64>,
    /// What the controller keeps believing in the sweep's first series, kg.
    pub sweep_controller: f64,
}

/// How the figures of merit are taken.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MetricsSettings {
    /// Tracking band of the convergence time, m.
    pub band: f64,
    /// A deflection beyond this is a divergence, m.
    pub divergence: f64,
}

/// Sensor noise standard deviations: encoders, rad; strain gauges, m; tachometers, rad/s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseLevels {
    pub theta: f64,
    pub e: f64,
    pub theta_dot: f64,
}

/// What the paper reports for one trial.
#[derive(Clone, Debug, PartialEq)]
pub struct PaperTrial {
    /// p_d(T) − p(T), mm.
    pub final_error_mm: Option<Vec<f64>>,
    /// Convergence time, s (approximate).
    pub convergence_time_s: Option<f64>,
    /// The paper's number of the first figure of each kind ([`FIGURES`]).
    pub figures: Vec<(String, usize)>,
}

impl PaperTrial {
    /// The paper's figure number of the `i`-th figure of kind `what`.
    pub fn figure(&self, what: &str, i: usize) -> Option<usize> {
        self.figures
            .iter()
            .find(|(k, _)| k == what)
            .map(|(_, n)| n + i)
    }
}

/// Why an experiment file was refused: every error found, located in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct ExperimentError {
    pub diagnostics: Vec<Diagnostic>,
}

impl ExperimentError {
    /// The first error (there is always one).
    pub fn first(&self) -> &Diagnostic {
        &self.diagnostics[0]
    }
}

impl fmt::Display for ExperimentError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.diagnostics.len();
        for d in &self.diagnostics {
            write!(f, "{d}")?;
        }
        write!(
            f,
            "{n} error{} in experiment",
            if n == 1 { "" } else { "s" }
        )
    }
}

impl std::error::Error for ExperimentError {}

/// Load and check an experiment from its text (`name` is the file name used in messages).
pub fn load(name: &str, text: &str) -> Result<Experiment, ExperimentError> {
    let source = Source::new(name, text);
    let mut cx = Cx::new(&source);
    let parsed = match DeTable::parse(text) {
        Ok(t) => t,
        Err(e) => {
            let span = e.span().map(Span::from).unwrap_or_default();
            cx.error(
                ErrorKind::TomlSyntax,
                span,
                format!("TOML: {}", e.message().trim()),
            );
            return Err(cx.fail());
        }
    };
    let exp = sections(&mut cx, parsed.get_ref());
    match exp {
        Some(e) if cx.diags.is_empty() => Ok(Experiment { source, ..e }),
        _ => Err(cx.fail()),
    }
}

/// Read and load an experiment file.
pub fn load_file(path: impl AsRef<std::path::Path>) -> Result<Experiment, ExperimentError> {
    let path = path.as_ref();
    let name = path.display().to_string();
    let fail = |kind, message: String| {
        let src = Source::new(name.clone(), "");
        let d = src.diagnostic(Severity::Error, kind, Span::default(), message);
        Err(ExperimentError {
            diagnostics: vec![d],
        })
    };
    // Bounded before it is read to the end (`--experiment /dev/zero` stops at once).
    match crate::read_bounded(path, crate::limits::MAX_FILE_BYTES) {
        Ok(Some(text)) => load(&name, &text),
        Ok(None) => fail(
            ErrorKind::Limit,
            format!(
                "cannot read the experiment: larger than {} MiB",
                crate::limits::MAX_FILE_BYTES >> 20
            ),
        ),
        Err(e) => fail(ErrorKind::Io, format!("cannot read the experiment: {e}")),
    }
}

/// The experiment's own readers on the loaders' shared context ([`crate::load::cx`]): its
/// failure, keys with their names, ranged numbers and counts.
impl Cx<'_> {
    fn fail(&mut self) -> ExperimentError {
        ExperimentError {
            diagnostics: std::mem::take(&mut self.diags),
        }
    }

    /// The entries of a table in file order, unknown keys reported.
    fn keys<'a, 'i>(
        &mut self,
        t: &'a DeTable<'i>,
        section: &str,
        allowed: &[&str],
    ) -> Vec<(String, Span, &'a V<'i>)> {
        self.check_keys(t, section, allowed);
        self.entries(t)
            .into_iter()
            .map(|(k, v)| (k.get_ref().to_string(), sp(k), v))
            .collect()
    }

    /// A number in `[lo, hi]` (`lo_open`: `> lo`), with the unit for the message.
    fn ranged(&mut self, v: &V<'_>, what: &str, lo: f64, lo_open: bool, hi: f64) -> Option<f64> {
        let x = self.number(v, what)?;
        let ok = if lo_open { x > lo } else { x >= lo } && x <= hi;
        if !ok {
            let open = if lo_open { "(" } else { "[" };
            self.error(
                ErrorKind::BadSetting,
                sp(v),
                format!("{what} = {x} is out of its range {open}{lo}, {hi}]"),
            );
            return None;
        }
        Some(x)
    }

    fn count(&mut self, v: &V<'_>, what: &str, lo: usize, hi: usize) -> Option<usize> {
        let x = match v.get_ref() {
            DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix()).ok(),
            _ => {
                self.wrong_type(v, what, "an integer");
                return None;
            }
        };
        match x.and_then(|x| usize::try_from(x).ok()) {
            Some(n) if (lo..=hi).contains(&n) => Some(n),
            _ => {
                self.error(
                    ErrorKind::BadSetting,
                    sp(v),
                    format!("{what} must be an integer between {lo} and {hi}"),
                );
                None
            }
        }
    }

    /// Whether `n`, the number of entries of `v`, is in `len`; reports it when not.
    fn len_in(&mut self, v: &V<'_>, what: &str, n: usize, len: (usize, usize)) -> bool {
        let ok = (len.0..=len.1).contains(&n);
        if !ok {
            let expected = if len.0 == len.1 {
                len.0.to_string()
            } else {
                format!("{} to {}", len.0, len.1)
            };
            self.error(
                ErrorKind::Shape,
                sp(v),
                format!("{what} has {n} entries, expected {expected}"),
            );
        }
        ok
    }

    /// An array of numbers, each in `(lo, hi]` or `[lo, hi]`; `len` bounds its length.
    fn numbers_in(
        &mut self,
        v: &V<'_>,
        what: &str,
        len: (usize, usize),
        range: Option<(f64, bool, f64)>,
    ) -> Option<Vec<f64>> {
        let a = self.array(v, what)?;
        if !self.len_in(v, what, a.len(), len) {
            return None;
        }
        let mut out = Vec::with_capacity(a.len());
        let mut ok = true;
        for (i, e) in a.iter().enumerate() {
            let w = format!("{what} entry {i}");
            let x = match range {
                Some((lo, open, hi)) => self.ranged(e, &w, lo, open, hi),
                None => self.number(e, &w),
            };
            ok &= x.is_some();
            out.extend(x);
        }
        ok.then_some(out)
    }
}

const SECTIONS: [&str; 10] = [
    "experiment",
    "timing",
    "path",
    "start",
    "region",
    "payload",
    "metrics",
    "noise",
    "paper",
    "sweep",
];

/// The sections of the file, each by its own reader; None when one of them failed.
fn sections(cx: &mut Cx<'_>, root: &DeTable<'_>) -> Option<Experiment> {
    let top = Span::new(0, 0);
    cx.keys(root, "the experiment file", &SECTIONS);
    let section = |cx: &mut Cx<'_>, name: &str| {
        cx.req(root, name, "the experiment file", top)
            .and_then(|(_, v)| cx.table(v, &format!("[{name}]")).map(|t| (t, sp(v))))
    };
    let head = section(cx, "experiment").and_then(|(t, s)| experiment_section(cx, t, s));
    let timing = section(cx, "timing").and_then(|(t, s)| timing_section(cx, t, s));
    let path = section(cx, "path").and_then(|(t, s)| path_section(cx, t, s));
    let start = section(cx, "start").and_then(|(t, s)| start_section(cx, t, s));
    let region = section(cx, "region").and_then(|(t, s)| region_section(cx, t, s));
    let metrics = section(cx, "metrics").and_then(|(t, s)| metrics_section(cx, t, s));
    let optional = |cx: &mut Cx<'_>, name: &str| {
        cx.get(root, name)
            .map(|(_, v)| cx.table(v, &format!("[{name}]")).map(|t| (t, sp(v))))
    };
    let payload = optional(cx, "payload").map(|t| t.and_then(|(t, s)| payload_section(cx, t, s)));
    let noise = optional(cx, "noise").map(|t| t.and_then(|(t, _)| noise_section(cx, t)));
    let paper = optional(cx, "paper").map(|t| t.and_then(|(t, s)| paper_section(cx, t, s)));
    let sweep = optional(cx, "sweep").map(|t| t.and_then(|(t, s)| sweep_section(cx, t, s)));
    let (paper, deflection_figures) = present(paper)?.unwrap_or_default();
    let ((name, arm, arm_span, trials), (t_motion, hold)) = (head?, timing?);
    let exp = Experiment {
        source: Source::new("", ""),
        name,
        arm,
        arm_span,
        trials,
        t_motion,
        hold,
        path: path?,
        start: start?,
        region: region?,
        payload: present(payload)?,
        metrics: metrics?,
        noise: present(noise)?,
        paper,
        deflection_figures,
        sweep: present(sweep)?,
    };
    dimensions(cx, root, &exp);
    sweep_needs(cx, root, &exp);
    Some(exp)
}

/// An optional section: absent is `Some(None)`, present and read `Some(Some(_))`, present but
/// refused `None`.
fn present<T>(x: Option<Option<T>>) -> Option<Option<T>> {
    match x {
        None => Some(None),
        Some(x) => x.map(Some),
    }
}

fn experiment_section(
    cx: &mut Cx<'_>,
    t: &DeTable<'_>,
    at: Span,
) -> Option<(String, String, Span, usize)> {
    cx.keys(t, "[experiment]", &["name", "arm", "trials"]);
    let w = "[experiment]";
    let name = cx
        .req(t, "name", w, at)
        .and_then(|(_, v)| cx.string(v, "name"));
    let arm = cx
        .req(t, "arm", w, at)
        .and_then(|(_, v)| cx.string(v, "arm").map(|s| (s, sp(v))));
    let trials = cx
        .req(t, "trials", w, at)
        .and_then(|(_, v)| cx.count(v, "trials", 1, MAX_TRIALS));
    let (arm, arm_span) = arm?;
    Some((name?, arm, arm_span, trials?))
}

fn timing_section(cx: &mut Cx<'_>, t: &DeTable<'_>, at: Span) -> Option<(f64, f64)> {
    cx.keys(t, "[timing]", &["T", "hold"]);
    let t_motion = cx
        .req(t, "T", "[timing]", at)
        .and_then(|(_, v)| cx.ranged(v, "T (s)", MIN_T, false, MAX_T));
    let hold = cx
        .req(t, "hold", "[timing]", at)
        .and_then(|(_, v)| cx.ranged(v, "hold (s)", 0.0, false, MAX_HOLD));
    Some((t_motion?, hold?))
}

/// What a path name depends on: the time (t, T) and the path parameter (s).
#[derive(Clone, Copy, Default)]
struct Reads {
    time: bool,
    s: bool,
}

fn path_section(cx: &mut Cx<'_>, t: &DeTable<'_>, at: Span) -> Option<Path> {
    cx.keys(
        t,
        "[path]",
        &["p", "s", "samples", "definitions", "orientation"],
    );
    let mut scope: Vec<(String, Reads)> = vec![
        (
            "t".into(),
            Reads {
                time: true,
                s: false,
            },
        ),
        (
            "T".into(),
            Reads {
                time: true,
                s: false,
            },
        ),
        (
            "s".into(),
            Reads {
                time: false,
                s: true,
            },
        ),
        ("pi".into(), Reads::default()),
    ];
    let mut definitions = Vec::new();
    let mut ok = true;
    if let Some((_, v)) = cx.get(t, "definitions") {
        let dt = cx.table(v, "[path.definitions]")?;
        for (k, v) in cx.entries(dt) {
            let (name, span) = (k.get_ref().to_string(), sp(k));
            if scope.iter().any(|(n, _)| *n == name) || !is_ident(&name) {
                cx.error(
                    ErrorKind::InvalidName,
                    span,
                    format!(
                        "path definition `{name}`: not a free name (taken, or not an \
                         identifier; t, T, s and pi are the path's own)"
                    ),
                );
                ok = false;
                continue;
            }
            let Some(e) = cx.expr_string(v, &format!("path definition `{name}`")) else {
                ok = false;
                continue;
            };
            let reads = reads(cx, &e, &scope, &format!("path definition `{name}`"));
            ok &= reads.is_some();
            scope.push((name.clone(), reads.unwrap_or_default()));
            definitions.push(PathDefinition {
                name,
                span,
                value: e,
            });
        }
    }
    let p = cx.req(t, "p", "[path]", at).and_then(|(_, v)| {
        let a = cx.array(v, "p")?;
        if !cx.len_in(v, "p", a.len(), (1, MAX_DIM)) {
            return None;
        }
        let mut out = Vec::new();
        for (i, e) in a.iter().enumerate() {
            let what = format!("p entry {i}");
            let x = cx.expr_string(e, &what)?;
            let r = reads(cx, &x, &scope, &what)?;
            if r.time {
                cx.error_help(
                    ErrorKind::NotConstant,
                    x.span,
                    format!("{what} reads the time: p is the geometric path p(s)"),
                    "write the time law in `s` and let p read s",
                );
                return None;
            }
            out.push(x);
        }
        Some(out)
    });
    let s = cx.req(t, "s", "[path]", at).and_then(|(_, v)| {
        let x = cx.expr_string(v, "s")?;
        let r = reads(cx, &x, &scope, "s")?;
        if r.s {
            cx.error(
                ErrorKind::CyclicDefinition,
                x.span,
                "s, the time law s(t), reads s",
            );
            return None;
        }
        Some(x)
    });
    let samples = cx
        .req(t, "samples", "[path]", at)
        .and_then(|(_, v)| cx.count(v, "samples", 1, MAX_SAMPLES));
    let orientation = cx
        .get(t, "orientation")
        .map(|(_, v)| orientation_section(cx, v));
    let orientation = present(orientation)?;
    let (p, s, samples) = (p?, s?, samples?);
    ok.then_some(Path {
        p,
        s,
        definitions,
        samples,
        orientation,
    })
}

/// `[path.orientation]`: `rotation_vectors` (rad) or `quaternions` (`[w, x, y, z]`, unit to
/// [`QUATERNION_TOLERANCE`]), exactly one of them, and the optional knots `at`.
fn orientation_section(cx: &mut Cx<'_>, v: &V<'_>) -> Option<Orientation> {
    let w = "[path.orientation]";
    let t = cx.table(v, w)?;
    let at_span = sp(v);
    cx.keys(t, w, &["rotation_vectors", "quaternions", "at"]);
    let rv = cx.get(t, "rotation_vectors");
    let qs = cx.get(t, "quaternions");
    let (key, kv) = match (rv, qs) {
        (Some(r), None) => ("rotation_vectors", r.1),
        (None, Some(q)) => ("quaternions", q.1),
        (Some(_), Some((_, q))) => {
            cx.error(
                ErrorKind::Shape,
                sp(q),
                format!("{w}: rotation_vectors and quaternions both given (one of them)"),
            );
            return None;
        }
        (None, None) => {
            cx.error_help(
                ErrorKind::MissingKey,
                at_span,
                format!("{w}: no keyframes"),
                "give rotation_vectors = [[rx, ry, rz], ...] (rad) or quaternions = [[w, x, y, z], ...]",
            );
            return None;
        }
    };
    let a = cx.array(kv, key)?;
    if !cx.len_in(kv, key, a.len(), (1, MAX_KEYFRAMES)) {
        return None;
    }
    let mut keyframes = Vec::with_capacity(a.len());
    let mut ok = true;
    for (i, e) in a.iter().enumerate() {
        let what = format!("{w} {key}[{i}]");
        let n = if key == "quaternions" { 4 } else { 3 };
        let Some(x) = cx.numbers_in(e, &what, (n, n), None) else {
            ok = false;
            continue;
        };
        if n == 3 {
            keyframes.push(quaternion_of_rotation_vector([x[0], x[1], x[2]]));
            continue;
        }
        let norm = x.iter().map(|c| c * c).sum::<f64>().sqrt();
        if !((norm - 1.0).abs() <= QUATERNION_TOLERANCE) {
            cx.error_help(
                ErrorKind::BadSetting,
                sp(e),
                format!(
                    "{what} is not a rotation: the quaternion [w, x, y, z] has norm {norm}, \
                     not 1 (to {QUATERNION_TOLERANCE:e})"
                ),
                "write a unit quaternion (w first), or the keyframe as a rotation vector",
            );
            ok = false;
            continue;
        }
        keyframes.push([x[0] / norm, x[1] / norm, x[2] / norm, x[3] / norm]);
    }
    let n = a.len();
    let at = match cx.get(t, "at") {
        None if n == 1 => vec![0.0],
        None => (0..n).map(|k| k as f64 / (n - 1) as f64).collect(),
        Some((_, av)) => {
            let knots = cx.numbers_in(av, &format!("{w} at"), (n, n), None)?;
            if let Some(k) = (1..n).find(|&k| !(knots[k] > knots[k - 1])) {
                cx.error(
                    ErrorKind::BadSetting,
                    sp(av),
                    format!(
                        "{w} at: the knots must increase strictly, but entry {k} ({}) is not \
                         above entry {} ({})",
                        knots[k],
                        k - 1,
                        knots[k - 1]
                    ),
                );
                return None;
            }
            knots
        }
    };
    ok.then_some(Orientation {
        keyframes,
        at,
        span: sp(kv),
    })
}

fn is_ident(n: &str) -> bool {
    let mut c = n.chars();
    c.next()
        .is_some_and(|f| f.is_ascii_alphabetic() || f == '_')
        && c.all(|x| x.is_ascii_alphanumeric() || x == '_')
        && !expr::Func::ALL.iter().any(|(f, _)| *f == n)
        && n != "pow"
}

/// What `e` reads, every name resolved in `scope` (an unknown or indexed name is an error).
fn reads(cx: &mut Cx<'_>, e: &Expr, scope: &[(String, Reads)], what: &str) -> Option<Reads> {
    let mut names = Vec::new();
    e.names(&mut names);
    let mut r = Reads::default();
    let mut ok = true;
    for (n, span, index) in names {
        match scope.iter().find(|(k, _)| *k == n) {
            Some((_, x)) if index.is_none() => {
                r.time |= x.time;
                r.s |= x.s;
            }
            _ => {
                let known: Vec<&str> = scope.iter().map(|(k, _)| k.as_str()).collect();
                cx.error_help(
                    ErrorKind::UnknownSymbol,
                    span,
                    format!("{what}: `{n}` is not a name of the path (nor a scalar one)"),
                    format!("the names in scope here: {}", known.join(", ")),
                );
                ok = false;
            }
        }
    }
    ok.then_some(r)
}

fn start_section(cx: &mut Cx<'_>, t: &DeTable<'_>, at: Span) -> Option<Start> {
    cx.keys(t, "[start]", &["tip", "guess", "orientation"]);
    let orientation = cx.get(t, "orientation").map(|(_, v)| {
        let what = "[start] orientation (a rotation vector, rad)";
        cx.numbers_in(v, what, (3, 3), None)
            .map(|r| quaternion_of_rotation_vector([r[0], r[1], r[2]]))
    });
    let tip = cx
        .req(t, "tip", "[start]", at)
        .and_then(|(_, v)| cx.numbers_in(v, "tip (m)", (1, MAX_DIM), None));
    let guess = cx
        .req(t, "guess", "[start]", at)
        .and_then(|(_, v)| cx.numbers_in(v, "guess (rad)", (1, MAX_DIM), None));
    let orientation = present(orientation)?;
    Some(Start {
        tip: tip?,
        guess: guess?,
        orientation,
    })
}

fn region_section(cx: &mut Cx<'_>, t: &DeTable<'_>, at: Span) -> Option<Region> {
    cx.keys(t, "[region]", &["theta", "e_max"]);
    let theta = cx.req(t, "theta", "[region]", at).and_then(|(_, v)| {
        let a = cx.array(v, "theta")?;
        let mut out = Vec::new();
        for (i, r) in a.iter().enumerate() {
            let what = format!("theta entry {i} ([low, high], rad)");
            let lh = cx.numbers_in(r, &what, (2, 2), None)?;
            if !(lh[0] < lh[1]) {
                cx.error(
                    ErrorKind::BadSetting,
                    sp(r),
                    format!("{what}: low {} is not below high {}", lh[0], lh[1]),
                );
                return None;
            }
            out.push((lh[0], lh[1]));
        }
        if !cx.len_in(v, "theta", out.len(), (1, MAX_DIM)) {
            return None;
        }
        Some(out)
    });
    let e_max = cx
        .req(t, "e_max", "[region]", at)
        .and_then(|(_, v)| cx.ranged(v, "e_max (m)", 0.0, false, 1.0));
    Some(Region {
        theta: theta?,
        e_max: e_max?,
    })
}

fn payload_section(cx: &mut Cx<'_>, t: &DeTable<'_>, at: Span) -> Option<Payload> {
    let w = "[payload]";
    cx.keys(
        t,
        w,
        &[
            "parameter",
            "plant",
            "controller",
            "sweep",
            "sweep_controller",
        ],
    );
    let kg = |cx: &mut Cx<'_>, key: &str| {
        cx.req(t, key, w, at)
            .and_then(|(_, v)| cx.ranged(v, &format!("{key} (kg)"), 0.0, true, 1e6))
    };
    let parameter = cx
        .req(t, "parameter", w, at)
        .and_then(|(_, v)| cx.string(v, "parameter").map(|s| (s, sp(v))));
    let plant = kg(cx, "plant");
    let controller = kg(cx, "controller");
    let sweep_controller = kg(cx, "sweep_controller");
    let sweep = cx
        .req(t, "sweep", w, at)
        .and_then(|(_, v)| cx.numbers_in(v, "sweep (kg)", (1, MAX_SWEEP), Some((0.0, true, 1e6))));
    let (parameter, parameter_span) = parameter?;
    Some(Payload {
        parameter,
        parameter_span,
        plant: plant?,
        controller: controller?,
        sweep: sweep?,
        sweep_controller: sweep_controller?,
    })
}

fn metrics_section(cx: &mut Cx<'_>, t: &DeTable<'_>, at: Span) -> Option<MetricsSettings> {
    cx.keys(t, "[metrics]", &["band", "divergence"]);
    let band = cx
        .req(t, "band", "[metrics]", at)
        .and_then(|(_, v)| cx.ranged(v, "band (m)", 0.0, true, 10.0));
    let divergence = cx
        .req(t, "divergence", "[metrics]", at)
        .and_then(|(_, v)| cx.ranged(v, "divergence (m)", 0.0, true, 10.0));
    Some(MetricsSettings {
        band: band?,
        divergence: divergence?,
    })
}

fn noise_section(cx: &mut Cx<'_>, t: &DeTable<'_>) -> Option<NoiseLevels> {
    let keys = cx.keys(t, "[noise]", &["theta", "e", "theta_dot"]);
    let mut x = [0.0; 3];
    let mut ok = true;
    for (k, _, v) in keys {
        let Some(i) = ["theta", "e", "theta_dot"].iter().position(|n| *n == k) else {
            continue;
        };
        let r = cx.ranged(v, &format!("noise {k}"), 0.0, false, 1.0);
        ok &= r.is_some();
        x[i] = r.unwrap_or(0.0);
    }
    ok.then_some(NoiseLevels {
        theta: x[0],
        e: x[1],
        theta_dot: x[2],
    })
}

fn sweep_section(cx: &mut Cx<'_>, t: &DeTable<'_>, at: Span) -> Option<Sweep> {
    let w = "[sweep]";
    cx.keys(t, w, &["payload", "stiffness_error", "noise", "ts_factor"]);
    let len = (1, MAX_SWEEP_AXIS);
    let axis = |cx: &mut Cx<'_>, key: &str, what: &str, range: (f64, bool, f64)| {
        cx.req(t, key, w, at)
            .and_then(|(_, v)| cx.numbers_in(v, what, len, Some(range)))
    };
    let payload = axis(cx, "payload", "sweep payload (kg)", (0.0, true, 1e6));
    let stiffness_error = axis(
        cx,
        "stiffness_error",
        "sweep stiffness_error",
        (-1.0, true, MAX_STIFFNESS_ERROR),
    );
    let noise = axis(
        cx,
        "noise",
        "sweep noise (multiple of [noise])",
        (0.0, false, MAX_SWEEP_FACTOR),
    );
    let ts_factor = axis(
        cx,
        "ts_factor",
        "sweep ts_factor (multiple of the arm's Ts)",
        (0.0, true, MAX_SWEEP_FACTOR),
    );
    let s = Sweep {
        payload: payload?,
        stiffness_error: stiffness_error?,
        noise: noise?,
        ts_factor: ts_factor?,
    };
    if s.points() > MAX_SWEEP_POINTS {
        cx.error(
            ErrorKind::Shape,
            at,
            format!(
                "[sweep] has {} points (the product of its axes' lengths), more than {MAX_SWEEP_POINTS}",
                s.points()
            ),
        );
        return None;
    }
    Some(s)
}

/// What `[sweep]` needs of the other sections: `[payload]` for its payloads, `[noise]` for a
/// positive noise factor.
fn sweep_needs(cx: &mut Cx<'_>, root: &DeTable<'_>, e: &Experiment) {
    let Some(s) = &e.sweep else { return };
    let span_of = |key: &str| -> Span {
        let Some((_, v)) = root.iter().find(|(k, _)| k.get_ref() == "sweep") else {
            return Span::default();
        };
        match v.get_ref() {
            DeValue::Table(t) => t
                .iter()
                .find(|(k, _)| k.get_ref() == key)
                .map_or(sp(v), |(_, v)| sp(v)),
            _ => sp(v),
        }
    };
    if e.payload.is_none() {
        cx.error(
            ErrorKind::Shape,
            span_of("payload"),
            "[sweep] payload: the experiment has no [payload] section (its parameter and the \
             controller's payload)",
        );
    }
    if e.noise.is_none() && s.noise.iter().any(|x| *x > 0.0) {
        cx.error(
            ErrorKind::Shape,
            span_of("noise"),
            "[sweep] noise: a positive multiple of the sensor noise, but the experiment has no \
             [noise] levels",
        );
    }
}

type Paper = (Vec<PaperTrial>, Vec<(String, String)>);

fn paper_section(cx: &mut Cx<'_>, t: &DeTable<'_>, at: Span) -> Option<Paper> {
    cx.keys(t, "[paper]", &["trials", "deflections"]);
    let mut deflections = Vec::new();
    if let Some((_, v)) = cx.get(t, "deflections") {
        for (i, e) in cx.array(v, "deflections")?.iter().enumerate() {
            let what = format!("deflections entry {i} ([name, caption])");
            let a = cx.array(e, &what)?;
            let pair: Vec<String> = a.iter().filter_map(|x| cx.string(x, &what)).collect();
            if pair.len() != 2 {
                cx.error(
                    ErrorKind::Shape,
                    sp(e),
                    format!("{what} must be two strings"),
                );
                return None;
            }
            if deflections
                .iter()
                .any(|(n, _): &(String, String)| *n == pair[0])
            {
                cx.error(
                    ErrorKind::Shape,
                    sp(e),
                    format!(
                        "{what}: the deflection `{}` is named twice (each figure shows one \
                         deflection once)",
                        pair[0]
                    ),
                );
                return None;
            }
            deflections.push((pair[0].clone(), pair[1].clone()));
        }
    }
    let (_, v) = cx.req(t, "trials", "[paper]", at)?;
    let a = cx.array(v, "paper.trials")?;
    let mut out = Vec::new();
    for (i, e) in a.iter().enumerate() {
        let what = format!("[[paper.trials]] {}", i + 1);
        let tt = cx.table(e, &what)?;
        cx.keys(
            tt,
            &what,
            &["final_error_mm", "convergence_time_s", "figures"],
        );
        let fe = match cx.get(tt, "final_error_mm") {
            Some((_, v)) => Some(cx.numbers_in(v, "final_error_mm", (1, MAX_DIM), None)?),
            None => None,
        };
        let ct = match cx.get(tt, "convergence_time_s") {
            Some((_, v)) => Some(cx.ranged(v, "convergence_time_s", 0.0, false, MAX_T)?),
            None => None,
        };
        let mut figures = Vec::new();
        if let Some((_, v)) = cx.get(tt, "figures") {
            let ft = cx.table(v, "figures")?;
            for (k, _, n) in cx.keys(ft, "figures", &FIGURES) {
                let n = cx.count(n, &format!("figure number {k}"), 1, 10_000)?;
                figures.push((k, n));
            }
        }
        out.push(PaperTrial {
            final_error_mm: fe,
            convergence_time_s: ct,
            figures,
        });
    }
    Some((out, deflections))
}

/// The dimensions against each other: path, start tip and reported errors; guess and region;
/// at most `trials` reported trials.
fn dimensions(cx: &mut Cx<'_>, root: &DeTable<'_>, e: &Experiment) {
    let span_of = |section: &str, key: &str| -> Span {
        let t = root.iter().find(|(k, _)| k.get_ref() == section);
        let Some((_, v)) = t else {
            return Span::default();
        };
        match v.get_ref() {
            DeValue::Table(t) => t
                .iter()
                .find(|(k, _)| k.get_ref() == key)
                .map_or(sp(v), |(_, v)| sp(v)),
            _ => sp(v),
        }
    };
    let m = e.path.dim();
    if e.start.tip.len() != m {
        cx.error(
            ErrorKind::Shape,
            span_of("start", "tip"),
            format!(
                "tip has {} entries, but the path p has {m} (one per task-space coordinate)",
                e.start.tip.len()
            ),
        );
    }
    if e.start.orientation.is_some() && e.path.orientation.is_none() {
        cx.error(
            ErrorKind::Shape,
            span_of("start", "orientation"),
            "[start] orientation: the path has no orientation ([path.orientation]: a pose \
             task's keyframes)",
        );
    }
    if e.path.orientation.is_some() && m != 3 {
        cx.error(
            ErrorKind::Shape,
            span_of("path", "orientation"),
            format!(
                "[path.orientation]: a pose task's path p has 3 entries (the tip frame's \
                 origin), this one has {m}"
            ),
        );
    }
    if e.region.theta.len() != e.start.guess.len() {
        // Located at the region; the message names the guess's line too: either may be the
        // one that is wrong.
        let (l, _) = cx.src.line_col(span_of("start", "guess").start);
        cx.error(
            ErrorKind::Shape,
            span_of("region", "theta"),
            format!(
                "theta has {} ranges, but the start's guess (line {l}) has {} joint angles: \
                 both take one per joint of the arm",
                e.region.theta.len(),
                e.start.guess.len()
            ),
        );
    }
    if e.paper.len() > e.trials {
        cx.error(
            ErrorKind::Shape,
            span_of("paper", "trials"),
            format!(
                "the paper reports {} trials, but the experiment runs {}",
                e.paper.len(),
                e.trials
            ),
        );
    }
    for (i, p) in e.paper.iter().enumerate() {
        if p.final_error_mm.as_ref().is_some_and(|f| f.len() != m) {
            cx.error(
                ErrorKind::Shape,
                span_of("paper", "trials"),
                format!(
                    "[[paper.trials]] {}: final_error_mm must have {m} entries, as the path",
                    i + 1
                ),
            );
        }
    }
}
