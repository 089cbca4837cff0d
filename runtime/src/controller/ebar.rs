//! The quasi-static deflection ē of eq (18) that both vibration laws regulate around, for the
//! reference tick: `K22 ē = −(g2 + M21 θ̈̄ + h2)` at e = 0 (or gravity alone), with θ̈̄ the
//! slow joint acceleration [`SlowAcceleration`] names.

use nalgebra::{Cholesky, Const, SMatrix, SVector};

use super::jinverse::JInverse;
use super::{ControlError, Ebar, Reference, SlowAcceleration};
use crate::{ControlTerms, Measurement, Singular};

/// ē at this tick from the model terms `t` (at (θ, 0)); `err = p_r − p`.
#[allow(clippy::too_many_arguments)]
pub(super) fn quasi_static<const NR: usize, const NF: usize>(
    ebar: Ebar,
    t: &ControlTerms<NR, NF>,
    kp: &SMatrix<f64, NR, NR>,
    ki: &SMatrix<f64, NR, NR>,
    m: &Measurement<NR, NF>,
    r: &Reference<NR>,
    err: &SVector<f64, NR>,
    j: &JInverse<NR>,
) -> Result<SVector<f64, NF>, ControlError> {
    let Some(k22) = Cholesky::<f64, Const<NF>>::new(t.k22_0) else {
        return Err(ControlError::Model(Singular {
            matrix: "K22(theta, 0)",
            pivot: 0,
        }));
    };
    let mut load = t.g2_0;
    if let Ebar::Eq18(slow) = ebar {
        let accel = match slow {
            SlowAcceleration::Desired => r.p_ddot - t.jdot_theta_dot,
            SlowAcceleration::Commanded => {
                r.p_ddot + kp * (r.p_dot - t.j_theta * m.theta_dot) + ki * err - t.jdot_theta_dot
            }
        };
        let qdd = j.solve(&accel).ok_or(j.near_singular())?;
        load += t.m21_0 * qdd + t.h2_0;
    }
    let mut x: SVector<f64, NF> = load;
    k22.solve_mut(&mut x);
    Ok(-x)
}
