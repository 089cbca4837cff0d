//! J_θ⁻¹ for the reference tick: the inverse and the singularity measure
//! `σ̂ = 1/‖J_θ⁻¹‖_F`, or the damped least-squares stand-in where J_θ is near singular.

use nalgebra::{Cholesky, Const, SMatrix, SVector};

use super::{ControlError, SingularityPolicy};

/// The map `y ↦ J_θ⁻¹ y` of one reference tick, or its damped least-squares stand-in where
/// J_θ is singular or below the singularity threshold (`None` under
/// [`SingularityPolicy::Error`]).
pub(super) struct JInverse<const NR: usize> {
    j: SMatrix<f64, NR, NR>,
    inv: Option<SMatrix<f64, NR, NR>>,
    /// σ̂ = 1/‖J_θ⁻¹‖_F (0 where J_θ has no inverse or its norm is not finite).
    pub(super) sigma: f64,
    threshold: f64,
    /// J_θ⁻¹ exists and σ̂ ≥ the threshold.
    pub(super) regular: bool,
    policy: SingularityPolicy,
}

impl<const NR: usize> JInverse<NR> {
    pub(super) fn new(j: SMatrix<f64, NR, NR>, threshold: f64, policy: SingularityPolicy) -> Self {
        let inv = j.try_inverse();
        let sigma = match &inv {
            Some(ji) => {
                let n = ji.norm();
                if n.is_finite() && n > 0.0 {
                    1.0 / n
                } else {
                    0.0
                }
            }
            None => 0.0,
        };
        JInverse {
            j,
            inv,
            sigma,
            threshold,
            regular: inv.is_some() && sigma >= threshold,
            policy,
        }
    }

    pub(super) fn near_singular(&self) -> ControlError {
        ControlError::NearSingular {
            sigma: self.sigma,
            threshold: self.threshold,
        }
    }

    pub(super) fn solve(&self, y: &SVector<f64, NR>) -> Option<SVector<f64, NR>> {
        match (&self.inv, self.regular) {
            (Some(ji), true) => Some(ji * y),
            _ => match self.policy {
                SingularityPolicy::Error => None,
                SingularityPolicy::DampedLeastSquares { damping } => {
                    let jjt = self.j * self.j.transpose()
                        + SMatrix::<f64, NR, NR>::identity() * (damping * damping);
                    Cholesky::<f64, Const<NR>>::new(jjt).map(|c| {
                        let mut x: SVector<f64, NR> = *y;
                        c.solve_mut(&mut x);
                        self.j.transpose() * x
                    })
                }
            },
        }
    }
}
