//! The audit: a spec's printed transcription (`[printed]`) against its first-principles
//! derivation, entry by entry, at many configurations, with a diagnosis of every disagreement.
//!
//! Which printed quantity is compared with what follows the names of the derived outputs
//! (`p`, `J_theta`, `J_e`, `M11`, `M12`, `M21`, `M22`, `K22`, `K22_tilde`, `g1`, `g2`, `R`):
//! - `p`, `J_theta`, `J_e` at e = 0 and e ≠ 0; `M11`, `M12`, `g1` at e = 0 (their e ≠ 0 values
//!   are reported in the diagnosis only); `R` at e = 0.
//! - When the transcription prints `K22`, its rows for e may be the Lagrange rows recombined by
//!   an invertible T(θ): T = K22_printed · K22⁻¹ is recovered at each θ, and `M21`, `M22`, `g2`
//!   are compared with T·M21, T·M22, T·g2. `K22` itself is compared directly.
//! - `X_eqNN` (a number or formula printed in the text, eq NN) against the derived `X` or the
//!   model's definition `X`; bare numbers to their printed precision (half a unit of the last
//!   printed digit; integers below 10 are structural, exact).
//! - `k`, `mu`, `epsilon`: the scale factor k of the spec, 1/k, sqrt(1/k).
//! - Every parameter with a `printed` value (the source's, when the spec uses another): the
//!   values, the scale factor with each, and whether the targets (e.g. a trajectory) are
//!   reachable with each.
//!
//! Symbolic entries match when the relative error stays below the tolerance (1e-6) at every
//! configuration. A mismatch gets a diagnosis where one can be found: dimensionally
//! inconsistent (with a repair by a missing factor when one makes it match), an undefined
//! symbol (with the readings of it that match), a flipped sign, a constant factor, an
//! approximation that drops deflection terms (matches at e = 0 only), or which alternative
//!
//! The crate is the audit only: `flebot-codegen` (which every build script depends on) does not
//! carry it. Its linear algebra is nalgebra's.

mod alternatives;
mod context;
mod diagnose;
mod dispatch;
mod entry;
mod eval;
mod matrix;
mod numbers;
mod parameters;
pub mod printed;
mod repair;

pub use dispatch::audit;
pub use numbers::fmt_num;

/// One configuration.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    pub theta: Vec<f64>,
    pub e: Vec<f64>,
}

/// Points the tip must reach (e.g. a desired trajectory), in the base frame, metres.
#[derive(Clone, Debug, PartialEq)]
pub struct Targets {
    pub name: String,
    pub points: Vec<Vec<f64>>,
}

/// What to audit at.
#[derive(Clone, Debug)]
pub struct Options {
    /// Joint configurations; each is evaluated at e = 0 and at `deflections[i]`.
    pub thetas: Vec<Vec<f64>>,
    /// One non-zero deflection per configuration.
    pub deflections: Vec<Vec<f64>>,
    /// Relative tolerance for symbolic entries.
    pub tolerance: f64,
    pub targets: Option<Targets>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Status {
    Match,
    Mismatch,
}

impl Status {
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Match => "match",
            Status::Mismatch => "mismatch",
        }
    }
}

/// One compared entry.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    pub quantity: String,
    /// 1-based, as the paper prints them (1, 1 for a scalar).
    pub row: usize,
    pub col: usize,
    pub status: Status,
    /// At the sample configuration (`None`: the printed entry cannot be evaluated).
    pub printed: Option<f64>,
    pub derived: Option<f64>,
    /// Largest |printed − derived| / max(|printed|, |derived|) over the configurations.
    pub max_rel_error: Option<f64>,
    /// Relative tolerance used for the status.
    pub tolerance: f64,
    /// How the tolerance was chosen.
    pub tolerance_basis: String,
    /// Where it was compared (e = 0, e ≠ 0, constant).
    pub compared_at: String,
    /// What it was compared with.
    pub reference: String,
    /// The sample configuration of `printed` and `derived`.
    pub sample: Config,
    /// The printed entry as transcribed.
    pub expression: String,
    /// Inferred dimension of the printed entry (`None`: unknown or inconsistent).
    pub dimension: Option<String>,
    pub expected_dimension: Option<String>,
    /// The dimensional verdict: consistent and as expected.
    pub dimension_ok: bool,
    /// The diagnosis, one statement per part (`diagnosis` joins them with "; ").
    pub parts: Vec<String>,
    pub diagnosis: String,
}

/// The audit's result.
#[derive(Clone, Debug)]
pub struct Report {
    pub findings: Vec<Finding>,
    pub configs: Vec<Config>,
    pub tolerance: f64,
    /// Printed quantities the audit does not know how to compare.
    pub not_compared: Vec<String>,
    /// Facts found on the way (T at the sample configuration, implied parameter values, ...).
    pub notes: Vec<String>,
    /// `units::check` warnings of the transcription, rendered on one line each.
    pub dimension_warnings: Vec<String>,
}

impl Report {
    pub fn mismatches(&self) -> impl Iterator<Item = &Finding> {
        self.findings
            .iter()
            .filter(|f| f.status == Status::Mismatch)
    }
}
