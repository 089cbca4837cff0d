//! The Model/Data split: the generated `A: ArmModel` holds the constants (it is a unit type
//! with associated constants), [`Data`] is the preallocated workspace every model quantity is
//! written into. Fill it with the free functions below, which allocate nothing and return a
//! reference to what they computed (Pinocchio's `rnea(model, data, q, v, a)` style).

use nalgebra::{SMatrix, SVector};

use crate::{ArmModel, Singular};

/// Every model quantity at one configuration, preallocated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Data<const NR: usize, const NF: usize> {
    /// Tip position p(θ, e), m (NR).
    pub p: SVector<f64, NR>,
    /// J_θ = ∂p/∂θ (NR × NR).
    pub j_theta: SMatrix<f64, NR, NR>,
    /// J_e = ∂p/∂e (NR × NF).
    pub j_e: SMatrix<f64, NR, NF>,
    /// Mass-matrix blocks (NR × NR, NR × NF, NF × NR, NF × NF).
    pub m11: SMatrix<f64, NR, NR>,
    pub m12: SMatrix<f64, NR, NF>,
    pub m21: SMatrix<f64, NF, NR>,
    pub m22: SMatrix<f64, NF, NF>,
    /// K22 = ∂²U/∂e² and K̃22 = K22/k (NF × NF).
    pub k22: SMatrix<f64, NF, NF>,
    pub k22_tilde: SMatrix<f64, NF, NF>,
    /// Gravity terms (NR, NF).
    pub g1: SVector<f64, NR>,
    pub g2: SVector<f64, NF>,
    /// Coriolis and centrifugal terms (NR, NF).
    pub h1: SVector<f64, NR>,
    pub h2: SVector<f64, NF>,
    /// Elastic forces ∂U/∂θ, ∂U/∂e (NR, NF).
    pub u1: SVector<f64, NR>,
    pub u2: SVector<f64, NF>,
    /// Elastic energy U and gravitational potential V_g, J.
    pub energy: (f64, f64),
    /// M21⁺(θ, 0) and R = M21⁺M22 at (θ, 0) (NR × NF).
    pub m21_pinv: SMatrix<f64, NR, NF>,
    pub r: SMatrix<f64, NR, NF>,
    /// Gains of eq (46) at (θ, 0), physical time (NF × NF).
    pub k1: SMatrix<f64, NF, NF>,
    pub k2: SMatrix<f64, NF, NF>,
    /// −K22⁻¹g2 at (θ, 0) (NF).
    pub e_bar_gravity: SVector<f64, NF>,
}

impl<const NR: usize, const NF: usize> Default for Data<NR, NF> {
    fn default() -> Self {
        Data {
            p: SVector::zeros(),
            j_theta: SMatrix::zeros(),
            j_e: SMatrix::zeros(),
            m11: SMatrix::zeros(),
            m12: SMatrix::zeros(),
            m21: SMatrix::zeros(),
            m22: SMatrix::zeros(),
            k22: SMatrix::zeros(),
            k22_tilde: SMatrix::zeros(),
            g1: SVector::zeros(),
            g2: SVector::zeros(),
            h1: SVector::zeros(),
            h2: SVector::zeros(),
            u1: SVector::zeros(),
            u2: SVector::zeros(),
            energy: (0.0, 0.0),
            m21_pinv: SMatrix::zeros(),
            r: SMatrix::zeros(),
            k1: SMatrix::zeros(),
            k2: SMatrix::zeros(),
            e_bar_gravity: SVector::zeros(),
        }
    }
}

/// p, J_θ, J_e at (θ, e).
pub fn kinematics<'d, A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    data: &'d mut Data<NR, NF>,
    theta: &SVector<f64, NR>,
    e: &SVector<f64, NF>,
) -> &'d Data<NR, NF> {
    model.tip_position(theta, e, &mut data.p);
    model.jacobians(theta, e, &mut data.j_theta, &mut data.j_e);
    data
}

/// M, K22, g, h, ∂U/∂q and the energies at (θ, e, θ̇, ė): everything the equations of motion
/// `M q̈ + h + ∂(U + V_g)/∂q = [τ; 0]` need.
pub fn dynamics<'d, A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    data: &'d mut Data<NR, NF>,
    theta: &SVector<f64, NR>,
    e: &SVector<f64, NF>,
    theta_dot: &SVector<f64, NR>,
    e_dot: &SVector<f64, NF>,
) -> &'d Data<NR, NF> {
    model.mass_matrix(
        theta,
        e,
        &mut data.m11,
        &mut data.m12,
        &mut data.m21,
        &mut data.m22,
    );
    model.stiffness(theta, e, &mut data.k22, &mut data.k22_tilde);
    model.gravity(theta, e, &mut data.g1, &mut data.g2);
    model.coriolis(theta, e, theta_dot, e_dot, &mut data.h1, &mut data.h2);
    model.elastic_force(theta, e, &mut data.u1, &mut data.u2);
    data.energy = model.potential(theta, e);
    data
}

/// M21⁺, R, the gains K1, K2 and the gravity-only ē at (θ, 0): the fast subsystem's terms.
/// On a singular factorisation the outputs computed before it are kept and the error says
/// which matrix failed.
pub fn fast_subsystem<'d, A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    data: &'d mut Data<NR, NF>,
    theta: &SVector<f64, NR>,
) -> Result<&'d Data<NR, NF>, Singular> {
    model.gains(theta, &mut data.k1, &mut data.k2);
    model.m21_pinv(theta, &mut data.m21_pinv)?;
    model.r_matrix(theta, &mut data.r)?;
    model.e_bar_gravity(theta, &mut data.e_bar_gravity)?;
    Ok(data)
}
