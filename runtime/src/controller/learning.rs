//! What the controller learns while it runs: every tick, before the law, each estimator is
//! fed the measurement and the command the drivers held since the previous tick, and the
//! model's parameter is set to its estimate; a tick that fails undoes it: the payload
//! ([`crate::estimator`]) and, from the same rows, a stiffness scale ([`crate::stiffness`],
//! issue 29) that the full laws apply to the model's K22 once it is identifiable.

use crate::estimator::PayloadEstimator;
use crate::stiffness::StiffnessEstimator;
use crate::{ArmModel, Measurement};
use nalgebra::SVector;

/// The controller's online estimators.
#[derive(Clone, Copy, Debug)]
pub(super) struct Estimators<const NR: usize, const NF: usize> {
    pub payload: Option<PayloadEstimator<NR, NF>>,
    /// The stiffness scale learnt beside the payload (it regresses on the payload
    /// estimator's rows: without one it is not fed).
    pub stiffness: Option<StiffnessEstimator>,
}

/// What a failed tick restores: the estimators and the model before the tick.
pub(super) struct Undo<A, const NR: usize, const NF: usize> {
    estimators: Estimators<NR, NF>,
    model: A,
}

impl<const NR: usize, const NF: usize> Estimators<NR, NF> {
    pub(super) fn none() -> Self {
        Estimators {
            payload: None,
            stiffness: None,
        }
    }

    /// Feed every estimator this tick's measurement and update the model's parameters. A
    /// sample an estimator refuses (a NaN, an implausible row) leaves the model as it is.
    /// Returns what to restore if the tick then fails (`None` when nothing learns). Out of
    /// line: inlined, its code made the tick that learns nothing 3 instructions longer
    /// (callgrind).
    #[inline(never)]
    pub(super) fn learn<A: ArmModel<NR, NF>>(
        &mut self,
        model: &mut A,
        m: &Measurement<NR, NF>,
        applied: &SVector<f64, NR>,
    ) -> Option<Undo<A, NR, NF>> {
        // (The controller calls this only when something learns: the clone is not wasted.)
        let undo = Undo {
            estimators: *self,
            model: model.clone(),
        };
        let est = self.payload.as_mut()?;
        if let Ok(v) = est.update(model, m, applied) {
            let name = est.settings().parameter;
            if model.param(name) != Some(v) {
                // The estimator keeps v inside the parameter's admissible range.
                let _ = model.set_param(name, v);
            }
            if let Some(st) = self.stiffness.as_mut() {
                // The stiffness scale from the same rows (a refused sample leaves it as it is).
                let _ = st.update(est);
            }
        }
        Some(undo)
    }
}

impl<const NR: usize, const NF: usize> Estimators<NR, NF> {
    /// The stiffness scale the full laws apply to the model's K22 (1 without an estimator, or
    /// before it is identifiable).
    pub(super) fn stiffness_scale(&self) -> f64 {
        self.stiffness.map_or(1.0, |s| s.scale())
    }
}

impl<A, const NR: usize, const NF: usize> Undo<A, NR, NF> {
    /// Put the estimators and the model back as they were before the tick.
    pub(super) fn restore(self, estimators: &mut Estimators<NR, NF>, model: &mut A) {
        *estimators = self.estimators;
        *model = self.model;
    }
}
