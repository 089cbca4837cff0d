//! The pose law's generated tick (issue 26; docs/DESIGN.md 3e): its inputs beside the
//! measurement ([`PoseInput`]: the model's pose terms, the blended reference, what the runtime
//! computes of SO(3) and of the full law's design, the law's state and settings) and what it
//! computes ([`PoseOutput`]). [`PoseModel::pose_tick`](crate::PoseModel::pose_tick) is `None`
//! where the generator does not emit it (beyond its size limit).

use nalgebra::{Matrix3, SMatrix, SVector};

/// The inputs of one generated pose tick beside the measurement, filled by the runtime's
/// `PoseController` (the model terms by `pose_terms` into their fields).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseInput<const NR: usize, const NF: usize> {
    /// The outputs of `pose_terms` at this tick's (θ, e, θ̇).
    pub p: SVector<f64, 3>,
    pub r: Matrix3<f64>,
    pub j_theta: SMatrix<f64, 6, NR>,
    pub j_e: SMatrix<f64, 6, NF>,
    pub m21_0: SMatrix<f64, NF, NR>,
    pub m22_0: SMatrix<f64, NF, NF>,
    pub k22_0: SMatrix<f64, NF, NF>,
    pub g2_0: SVector<f64, NF>,
    pub h2_0: SVector<f64, NF>,
    pub bias: SVector<f64, 6>,
    /// The blended reference: position, velocity, acceleration; angular velocity and
    /// acceleration in the base frame.
    pub p_r: SVector<f64, 3>,
    pub p_dot_r: SVector<f64, 3>,
    pub p_ddot_r: SVector<f64, 3>,
    pub omega_r: SVector<f64, 3>,
    pub alpha_r: SVector<f64, 3>,
    /// `Eᵀ ω_r`, `E = R_r Rᵀ`.
    pub omega_e: SVector<f64, 3>,
    /// `φ = log(R_r Rᵀ)` and the right Jacobian `J_r(φ)` of SO(3).
    pub phi: SVector<f64, 3>,
    pub jr: Matrix3<f64>,
    /// The integrators: `z = ∫[e_p; φ] dt` and the full law's χ1.
    pub z: SVector<f64, 6>,
    pub chi1: SVector<f64, NF>,
    /// ē of the last tick and its filtered rate; `rate_on` 1 when they are valid (0: the
    /// rate is 0), `rate_gain` the filter's `Ts / (τ + Ts)`.
    pub e_bar_prev: SVector<f64, NF>,
    pub e_bar_rate_prev: SVector<f64, NF>,
    pub rate_on: f64,
    pub rate_gain: f64,
    /// The full law's design this tick: its gains and the ZOH model's `A_d` blocks of χ1's
    /// row and `B_d`'s top block.
    pub k1: SMatrix<f64, NR, NF>,
    pub k2: SMatrix<f64, NR, NF>,
    pub ad_a: SMatrix<f64, NF, NF>,
    pub ad_b: SMatrix<f64, NF, NF>,
    pub bd_top: SMatrix<f64, NF, NR>,
    /// The settings: diagonals of K_P and K_I, the drivers' Ω, `W⁻¹` (the inverse joint
    /// weights), Ts, 1 for ē of eq (18) with the motion terms (0: gravity only), 1 for the
    /// commanded slow acceleration (0: the desired one).
    pub kp: SVector<f64, 6>,
    pub ki: SVector<f64, 6>,
    pub omega: SVector<f64, NR>,
    pub inv_weights: SVector<f64, NR>,
    pub ts: f64,
    pub eq18: f64,
    pub commanded: f64,
}

impl<const NR: usize, const NF: usize> Default for PoseInput<NR, NF> {
    fn default() -> Self {
        PoseInput {
            p: SVector::zeros(),
            r: Matrix3::zeros(),
            j_theta: SMatrix::zeros(),
            j_e: SMatrix::zeros(),
            m21_0: SMatrix::zeros(),
            m22_0: SMatrix::zeros(),
            k22_0: SMatrix::zeros(),
            g2_0: SVector::zeros(),
            h2_0: SVector::zeros(),
            bias: SVector::zeros(),
            p_r: SVector::zeros(),
            p_dot_r: SVector::zeros(),
            p_ddot_r: SVector::zeros(),
            omega_r: SVector::zeros(),
            alpha_r: SVector::zeros(),
            omega_e: SVector::zeros(),
            phi: SVector::zeros(),
            jr: Matrix3::zeros(),
            z: SVector::zeros(),
            chi1: SVector::zeros(),
            e_bar_prev: SVector::zeros(),
            e_bar_rate_prev: SVector::zeros(),
            rate_on: 0.0,
            rate_gain: 0.0,
            k1: SMatrix::zeros(),
            k2: SMatrix::zeros(),
            ad_a: SMatrix::zeros(),
            ad_b: SMatrix::zeros(),
            bd_top: SMatrix::zeros(),
            kp: SVector::zeros(),
            ki: SVector::zeros(),
            omega: SVector::zeros(),
            inv_weights: SVector::zeros(),
            ts: 1.0,
            eq18: 1.0,
            commanded: 0.0,
        }
    }
}

/// What one generated pose tick computes (see [`PoseModel::pose_tick`](crate::PoseModel::pose_tick)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseOutput<const NR: usize, const NF: usize> {
    /// `Ω ∘ J⁺ (u − J_e ē̇)`, before the driver limit.
    pub v_refg: SVector<f64, NR>,
    /// `Ω ∘ u_f`, `u_f = −(K1 χ1 + K2 χ2)`.
    pub v_reff: SVector<f64, NR>,
    /// `[p_r − p; φ]`.
    pub err: SVector<f64, 6>,
    /// The ZOH model's next χ1.
    pub chi1_next: SVector<f64, NF>,
    /// ē of eq (18) and its filtered rate.
    pub e_bar: SVector<f64, NF>,
    pub e_bar_rate: SVector<f64, NF>,
    /// σ̂ = ‖(J W⁻¹ Jᵀ)⁻¹‖_F^(−½).
    pub sigma: f64,
    /// The integrator bound's voltages: `Ω ∘ J⁺ [K_I,p z_p; J_r K_I,o z_o]` of the held z and
    /// of one step `[e_p; φ] Ts`; `Ω ∘ K1 χ1` and `Ω ∘ K1 (χ1_next − χ1)`.
    pub vz_held: SVector<f64, NR>,
    pub vz_step: SVector<f64, NR>,
    pub vchi_held: SVector<f64, NR>,
    pub vchi_step: SVector<f64, NR>,
}

impl<const NR: usize, const NF: usize> Default for PoseOutput<NR, NF> {
    #[inline]
    fn default() -> Self {
        PoseOutput {
            v_refg: SVector::zeros(),
            v_reff: SVector::zeros(),
            err: SVector::zeros(),
            chi1_next: SVector::zeros(),
            e_bar: SVector::zeros(),
            e_bar_rate: SVector::zeros(),
            sigma: 0.0,
            vz_held: SVector::zeros(),
            vz_step: SVector::zeros(),
            vchi_held: SVector::zeros(),
            vchi_step: SVector::zeros(),
        }
    }
}
