//! The composite law's contract: the terms of the paper's law (eq 13, 18, 46-48) that a
//! generated model provides beside its dynamics, its generated ticks and their inputs and
//! outputs, and eq (46)'s coefficients.

use nalgebra::{SMatrix, SVector};

use crate::ArmModel;

// `ControlTerms`: the outputs of `control_terms` in the table of generated functions.
model_functions!(control_terms);

/// The inputs of one generated controller tick ([`ControlModel::control_tick`]) beside the
/// measurement: the reference, the integrator state and the law's coefficients (filled by the
/// runtime's controller from its settings).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlInput<const NR: usize, const NF: usize> {
    /// Desired tip position p_d and its derivatives.
    pub p_d: SVector<f64, NR>,
    pub p_dot_d: SVector<f64, NR>,
    pub p_ddot_d: SVector<f64, NR>,
    /// z = ∫(p_d − p) dt.
    pub z: SVector<f64, NR>,
    /// χ1 = ∫(e − ē) dt.
    pub chi1: SVector<f64, NF>,
    pub kp: SMatrix<f64, NR, NR>,
    pub ki: SMatrix<f64, NR, NR>,
    /// The drivers' Ω, V·s/rad.
    pub omega: SVector<f64, NR>,
    /// `(1 − 2a + a² + b²) / Ts²` per deflection (the pole pair a ± b j), eq (46).
    pub c1: SVector<f64, NF>,
    /// `(2 − 2a) / Ts` per deflection.
    pub c2: SVector<f64, NF>,
    /// Stiffness factor of K1: 1 (physical time) or 1/k (as printed).
    pub kappa: f64,
    pub ts: f64,
    /// 1 for eq (18) with the motion terms, 0 for gravity only.
    pub eq18: f64,
    /// 1 for the commanded slow acceleration, 0 for the desired one.
    pub commanded: f64,
}

impl<const NR: usize, const NF: usize> Default for ControlInput<NR, NF> {
    #[inline]
    fn default() -> Self {
        ControlInput {
            p_d: SVector::zeros(),
            p_dot_d: SVector::zeros(),
            p_ddot_d: SVector::zeros(),
            z: SVector::zeros(),
            chi1: SVector::zeros(),
            kp: SMatrix::zeros(),
            ki: SMatrix::zeros(),
            omega: SVector::zeros(),
            c1: SVector::zeros(),
            c2: SVector::zeros(),
            kappa: 1.0,
            ts: 1.0,
            eq18: 1.0,
            commanded: 0.0,
        }
    }
}

/// What one generated controller tick computes (see [`ControlModel::control_tick`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOutput<const NR: usize, const NF: usize> {
    /// Gross-motion command Ω ∘ J_θ⁻¹ u, eq (13), before the driver limit.
    pub v_refg: SVector<f64, NR>,
    /// Vibration command Ω ∘ M21⁺ (K1 χ1 + K2 χ2), eq (47).
    pub v_reff: SVector<f64, NR>,
    /// p_d − p.
    pub err: SVector<f64, NR>,
    /// χ2 = e − ē.
    pub chi2: SVector<f64, NF>,
    /// ē of eq (18).
    pub e_bar: SVector<f64, NF>,
    /// σ̂ = 1/‖J_θ⁻¹‖_F (not finite or 0 where J_θ is singular).
    pub sigma: f64,
    /// Ω ∘ J_θ⁻¹ K_I z and Ω ∘ J_θ⁻¹ K_I (p_d − p) Ts: the integrator bound's voltages.
    pub vz_held: SVector<f64, NR>,
    pub vz_step: SVector<f64, NR>,
    /// Ω ∘ M21⁺ K1 χ1 and Ω ∘ M21⁺ K1 χ2 Ts.
    pub vchi_held: SVector<f64, NR>,
    pub vchi_step: SVector<f64, NR>,
}

impl<const NR: usize, const NF: usize> Default for ControlOutput<NR, NF> {
    #[inline]
    fn default() -> Self {
        ControlOutput {
            v_refg: SVector::zeros(),
            v_reff: SVector::zeros(),
            err: SVector::zeros(),
            chi2: SVector::zeros(),
            e_bar: SVector::zeros(),
            sigma: 0.0,
            vz_held: SVector::zeros(),
            vz_step: SVector::zeros(),
            vchi_held: SVector::zeros(),
            vchi_step: SVector::zeros(),
        }
    }
}

/// The terms of the paper's composite law a generated model provides beside its dynamics:
/// the spec's `[controller]` settings (the poles of eq (53), K_P and K_I of eq (52), the
/// singularity threshold), the fast subsystem's terms at (θ, 0) (M21⁺, R, K1 and K2 of
/// eq (46), ē under gravity), everything one tick reads ([`ControlTerms`]) and the generated
/// ticks. What the controller needs of a model beyond [`ArmModel`].
pub trait ControlModel<const NR: usize, const NF: usize>: ArmModel<NR, NF> {
    /// Closed-loop poles [a, b] per deflection (a ± b j), eq (53).
    const POLES: [[f64; 2]; NF];
    /// Diagonal of K_P, eq (13).
    const KP: [f64; NR];
    /// Diagonal of K_I, eq (13).
    const KI: [f64; NR];
    /// Smallest admissible singular value of J_θ, m/rad (`None`: the controller's default).
    const SINGULARITY_THRESHOLD: Option<f64>;

    // One method per entry of the table of generated functions
    // ([`functions`](crate::functions)) of part `law`.
    model_functions!(trait_methods, law);
}

/// The coefficients of eq (46) for one deflection's closed-loop pole pair λ1,2 = a ± b j at
/// sampling period `ts`: `K1 = c1 M22 − K22` and `K2 = c2 M22` row by row, with
/// `c1 = (1 − λ1)(1 − λ2) / Ts² = (1 − 2a + a² + b²) / Ts²` and
/// `c2 = ((1 − λ1) + (1 − λ2)) / Ts = (2 − 2a) / Ts`. The one place eq (46) is written: the
/// controller, the generator (for the spec's poles) and the tests' references use it.
pub fn eq46_coefficients([a, b]: [f64; 2], ts: f64) -> (f64, f64) {
    (
        (1.0 - 2.0 * a + a * a + b * b) / (ts * ts),
        (2.0 - 2.0 * a) / ts,
    )
}

#[cfg(test)]
mod tests {
    use super::eq46_coefficients;

    /// Per deflection the closed loop of eq (46) is `z² − (2 − c2 Ts) z + (1 − c2 Ts + c1 Ts²)`
    /// (the M22 of the row cancels): its roots must be the designed pair a ± b j.
    #[test]
    fn eq46_coefficients_place_the_pole_pair() {
        for (a, b, ts) in [(0.9, 0.05, 1.0 / 128.0), (0.5, 0.0, 0.01), (-0.3, 0.7, 2.0)] {
            let (c1, c2) = eq46_coefficients([a, b], ts);
            let sum = 2.0 - c2 * ts;
            let product = 1.0 - c2 * ts + c1 * ts * ts;
            assert!(
                (sum - 2.0 * a).abs() < 1e-14,
                "λ1 + λ2 = {sum}, not {}",
                2.0 * a
            );
            assert!(
                (product - (a * a + b * b)).abs() < 1e-14,
                "λ1 λ2 = {product}"
            );
        }
    }
}
