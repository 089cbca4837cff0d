//! What the controller learns while it runs: every tick, before the law, each estimator is
//! fed the measurement and the command the drivers held since the previous tick, and the
//! model's parameter is set to its estimate; a tick that fails undoes it. Today the payload
//! ([`crate::estimator`]); another estimated parameter is another field of [`Estimators`].

use crate::estimator::PayloadEstimator;
use crate::{ArmModel, Measurement};
use nalgebra::SVector;

/// The controller's online estimators.
#[derive(Clone, Copy, Debug)]
pub(super) struct Estimators<const NR: usize, const NF: usize> {
    pub payload: Option<PayloadEstimator<NR, NF>>,
}

/// What a failed tick restores: the estimators and the model before the tick.
pub(super) struct Undo<A, const NR: usize, const NF: usize> {
    estimators: Estimators<NR, NF>,
    model: A,
}

impl<const NR: usize, const NF: usize> Estimators<NR, NF> {
    pub(super) fn none() -> Self {
        Estimators { payload: None }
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
        }
        Some(undo)
    }
}

impl<A, const NR: usize, const NF: usize> Undo<A, NR, NF> {
    /// Put the estimators and the model back as they were before the tick.
    pub(super) fn restore(self, estimators: &mut Estimators<NR, NF>, model: &mut A) {
        *estimators = self.estimators;
        *model = self.model;
    }
}
