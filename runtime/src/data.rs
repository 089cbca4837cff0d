//! The Model/Data split: the generated `A: ArmModel` holds the constants and the run-time
//! parameters, [`Data`] is the preallocated workspace every model quantity is
//! written into. Fill it with the free functions below, which allocate nothing and return a
//! reference to what they computed (Pinocchio's `rnea(model, data, q, v, a)` style).

use nalgebra::SVector;

use crate::{ArmModel, ControlModel, Singular};

/// The type of an output of the table (`M`, the tip dimension, is `NR`).
macro_rules! output_ty {
    (M, $c:tt) => { nalgebra::SMatrix<f64, NR, $c> };
    ($r:tt, M) => { nalgebra::SMatrix<f64, $r, NR> };
    ($r:tt, $c:tt) => { nalgebra::SMatrix<f64, $r, $c> };
}

/// Callback of `model_functions!`: `Data`, one field per output marked `in FIELD` (and per
/// function marked so, for a pair).
macro_rules! data_struct {
    ($(
        doc $doc:literal;
        fn $name:ident = $id:ident($($arg:ident: $ty:ident),*) $form:ident $fall:ident $part:ident [
            $($out:ident = $ir:literal: $r:tt x $c:tt $odoc:literal $(in $field:ident)?),* $(,)?
        ] $(in $dfield:ident $ddoc:literal)?;
    )*) => {
        /// Every model quantity at one configuration, preallocated: one field per output of
        /// [`functions`](crate::functions) that names one.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct Data<const NR: usize, const NF: usize> {
            $(
                $( $( #[doc = $odoc] pub $field: output_ty!($r, $c), )? )*
                $( #[doc = $ddoc] pub $dfield: (f64, f64), )?
            )*
        }

        impl<const NR: usize, const NF: usize> Default for Data<NR, NF> {
            fn default() -> Self {
                Data {
                    $(
                        $( $( $field: nalgebra::SMatrix::zeros(), )? )*
                        $( $dfield: (0.0, 0.0), )?
                    )*
                }
            }
        }
    };
}

// `Data`: one field per output of the table of generated functions that names one.
flebot_contract::model_functions!(data_struct);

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
pub fn fast_subsystem<'d, A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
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
