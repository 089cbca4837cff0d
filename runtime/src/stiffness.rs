//! The stiffness learnt beside the payload (issue 29): a scale `s` of every elastic force of
//! the model (`∂U/∂q → s ∂U/∂q`, the plant's `stiffness_error` is `s − 1`), estimated on line
//! from the same regression rows as the payload ([`crate::estimator`]).
//!
//! # The regression
//!
//! The payload estimator's rows hold the model's elastic forces `∂U/∂e`, `∂U/∂θ` with the
//! model's stiffness: `m φ = y` with `y = m_a φ − f(m_a) − ∂U + …` ([`crate::estimator`]). On an
//! arm whose elastic forces are `s ∂U`, the rows read `m φ + s ∂U = y + ∂U`, affine in
//! `(m, s)` jointly. The deflection rows are where a stiffness error biases the payload
//! (−90…+220 % under ±20 %, the estimator's module doc); the joint rows see it only through
//! `∂U/∂θ` (the dependence of the stiffness on the configuration) and identify the payload to
//! 0.4 % under the same error. So the estimate is taken in two stages on the same filtered
//! rows `G[·]`: `m̂` from the joint rows (the payload estimator as it is), then `s` by scalar
//! RLS on `s G[∂U] = G[y] + G[∂U] − m̂ G[φ]`, deflection rows weighted by the payload
//! estimator's `deflection_weight` setting of this estimator and joint rows by its
//! `joint_weight`.
//!
//! # Identifiability
//!
//! `s` is identifiable wherever the elastic forces are not zero: whenever the links are
//! loaded, by gravity (FLEBOT II's static sag, 18 mm on link 2: identifiable at rest from
//! the first samples) or by the motion (an arm moving in a horizontal plane: only while it
//! accelerates). The information `R_s = Σ λ^k ‖G[∂U]‖²_W` says how well: the estimator reports
//! [`identifiable`](StiffnessEstimator::identifiable) once `R_s` exceeds `min_information`,
//! and the controller uses the estimate only from then on ([`StiffnessEstimator::scale`]);
//! a sample with less than `min_excitation` is not taken (the dead zone: the covariance does
//! not wind up while nothing loads the links).
//!
//! # Gates
//!
//! The estimate is clamped to `[min, max]`; a sample whose own least-squares value
//! `s_own = G[∂U]ᵀ W t / ‖G[∂U]‖²_W` lies beyond `[min, max]` by more than `outlier (max − min)`
//! is refused ([`StiffnessError::Implausible`]); the information is bounded
//! (`[1/p_max, 1/p_min]`). No allocation, no panic, no_std.

use nalgebra::SVector;

use crate::estimator::{PayloadEstimator, Rows};

/// Settings of a [`StiffnessEstimator`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StiffnessSettings {
    /// Bounds of the scale (`0 < min < 1 < max`, finite).
    pub min: f64,
    pub max: f64,
    /// The first estimate (in `[min, max]`).
    pub initial: f64,
    /// Forgetting factor `λ` in `(0, 1]`.
    pub forgetting: f64,
    /// Bounds of the covariance `1/R_s` (`0 < p_min ≤ p_max`).
    pub p_min: f64,
    pub p_max: f64,
    /// The dead zone: no update while `‖G[∂U]‖²_W` is below this, N² (≥ 0).
    pub min_excitation: f64,
    /// Information `R_s` from which the scale counts as identified, N² (≥ 0).
    pub min_information: f64,
    /// The outlier gate, in units of `max − min` (≥ 0; infinite: no gate).
    pub outlier: f64,
    /// Weights of the deflection and joint rows (≥ 0, one > 0).
    pub deflection_weight: f64,
    pub joint_weight: f64,
}

impl Default for StiffnessSettings {
    /// Scale in `[0.5, 2]` from 1, `λ` = 0.995, `P` in `[1e-9, 1]`, dead zone 1e-4 N², identified
    /// from 1 N², outlier gate 1, the deflection rows alone (the joint rows' `∂U/∂θ` is tiny
    /// and their residual carries the drivers' and rotors' modelling errors).
    fn default() -> Self {
        StiffnessSettings {
            min: 0.5,
            max: 2.0,
            initial: 1.0,
            forgetting: 0.995,
            p_min: 1e-9,
            p_max: 1.0,
            min_excitation: 1e-4,
            min_information: 1.0,
            outlier: 1.0,
            deflection_weight: 1.0,
            joint_weight: 0.0,
        }
    }
}

impl StiffnessSettings {
    fn validate(&self) -> Result<(), StiffnessError> {
        let bad = |setting, value| Err(StiffnessError::Setting { setting, value });
        if !(self.min.is_finite() && self.min > 0.0 && self.min < 1.0) {
            return bad("min", self.min);
        }
        if !(self.max.is_finite() && self.max > 1.0) {
            return bad("max", self.max);
        }
        if !(self.initial >= self.min && self.initial <= self.max) {
            return bad("initial", self.initial);
        }
        if !(self.forgetting > 0.0 && self.forgetting <= 1.0) {
            return bad("forgetting", self.forgetting);
        }
        if !(self.p_min.is_finite() && self.p_min > 0.0) {
            return bad("p_min", self.p_min);
        }
        if !(self.p_max.is_finite() && self.p_max >= self.p_min) {
            return bad("p_max", self.p_max);
        }
        for (setting, v) in [
            ("min_excitation", self.min_excitation),
            ("min_information", self.min_information),
            ("deflection_weight", self.deflection_weight),
            ("joint_weight", self.joint_weight),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(setting, v);
            }
        }
        if !(self.outlier >= 0.0) {
            return bad("outlier", self.outlier);
        }
        if !(self.deflection_weight > 0.0 || self.joint_weight > 0.0) {
            return bad("deflection_weight", self.deflection_weight);
        }
        Ok(())
    }
}

/// Why a step was refused or a setting is wrong (the estimate is untouched).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StiffnessError {
    Setting {
        setting: &'static str,
        value: f64,
    },
    /// The sample's own value `own` is beyond the bounds by more than the outlier gate.
    Implausible {
        own: f64,
    },
    /// The rows came out non-finite.
    NonFinite,
}

impl core::fmt::Display for StiffnessError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            StiffnessError::Setting { setting, value } => {
                write!(
                    f,
                    "stiffness estimator setting {setting} = {value} is out of range"
                )
            }
            StiffnessError::Implausible { own } => write!(
                f,
                "stiffness estimator: a sample says the stiffness scale is {own:.3}, beyond \
                 the plausible range"
            ),
            StiffnessError::NonFinite => write!(f, "stiffness estimator: a row is not finite"),
        }
    }
}

impl core::error::Error for StiffnessError {}

/// The online stiffness scale (the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StiffnessEstimator {
    settings: StiffnessSettings,
    estimate: f64,
    info: f64,
    /// The information gathered since the start, with forgetting (unbounded, unlike `info`).
    gathered: f64,
    /// The payload estimator's row count at the last sample taken.
    seen: u32,
    updates: u64,
}

impl StiffnessEstimator {
    pub fn new(settings: StiffnessSettings) -> Result<Self, StiffnessError> {
        settings.validate()?;
        Ok(StiffnessEstimator {
            settings,
            estimate: settings.initial,
            info: 1.0 / settings.p_max,
            gathered: 0.0,
            seen: 0,
            updates: 0,
        })
    }

    pub fn settings(&self) -> &StiffnessSettings {
        &self.settings
    }

    /// The scale `s` (1: the model's stiffness).
    pub fn estimate(&self) -> f64 {
        self.estimate
    }

    /// The information `R_s` gathered (with forgetting), N².
    pub fn information(&self) -> f64 {
        self.gathered
    }

    /// Whether enough information was gathered (`R_s ≥ min_information`).
    pub fn identifiable(&self) -> bool {
        self.gathered >= self.settings.min_information
    }

    /// The scale to use: the estimate once [`identifiable`](Self::identifiable), the first
    /// value before.
    pub fn scale(&self) -> f64 {
        if self.identifiable() {
            self.estimate
        } else {
            self.settings.initial
        }
    }

    /// Updates that moved the estimate.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// The regression of one filtered row set: `(‖g‖²_W, gᵀ W t)` with `g = G[∂U]` and
    /// `t = G[y] + G[∂U] − m̂ G[φ]`.
    pub fn regression<const NR: usize, const NF: usize>(
        &self,
        rows: &Rows<NR, NF>,
        payload: f64,
    ) -> (f64, f64) {
        let (we, wj) = (self.settings.deflection_weight, self.settings.joint_weight);
        let te: SVector<f64, NF> = rows.y_e + rows.u_e - rows.phi_e * payload;
        let tj: SVector<f64, NR> = rows.y_j + rows.u_j - rows.phi_j * payload;
        (
            we * rows.u_e.norm_squared() + wj * rows.u_j.norm_squared(),
            we * rows.u_e.dot(&te) + wj * rows.u_j.dot(&tj),
        )
    }

    /// One step after the payload estimator's update of this tick: takes its filtered rows
    /// when it accepted a new sample (else nothing happens) and its payload estimate.
    /// Returns the scale.
    pub fn update<const NR: usize, const NF: usize>(
        &mut self,
        payload: &PayloadEstimator<NR, NF>,
    ) -> Result<f64, StiffnessError> {
        let Some((rows, count)) = payload.filtered() else {
            return Ok(self.estimate);
        };
        if count == self.seen {
            return Ok(self.estimate);
        }
        self.seen = count;
        let s = &self.settings;
        let (excitation, cross) = self.regression(rows, payload.estimate());
        if !(excitation.is_finite() && cross.is_finite()) {
            return Err(StiffnessError::NonFinite);
        }
        if !(excitation >= s.min_excitation && excitation > 0.0) {
            return Ok(self.estimate);
        }
        let own = cross / excitation;
        let span = s.outlier * (s.max - s.min);
        if !(own >= s.min - span && own <= s.max + span) {
            return Err(StiffnessError::Implausible { own });
        }
        let info = (s.forgetting * self.info + excitation).clamp(1.0 / s.p_max, 1.0 / s.p_min);
        self.gathered = s.forgetting * self.gathered + excitation;
        let next =
            (self.estimate + (cross - excitation * self.estimate) / info).clamp(s.min, s.max);
        if info.is_finite() && next.is_finite() {
            self.info = info;
            self.estimate = next;
            self.updates = self.updates.saturating_add(1);
        }
        Ok(self.estimate)
    }
}
