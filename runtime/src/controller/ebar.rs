//! The quasi-static deflection ē of eq (18) that both vibration laws regulate around, for the
//! reference tick: `K22 ē = −(g2 + M21 θ̈̄ + h2)` at e = 0 (or gravity alone), with θ̈̄ the
//! slow joint acceleration [`SlowAcceleration`] names.

use nalgebra::{Cholesky, Const, SMatrix, SVector};

use super::jinverse::JInverse;
use super::{ControlError, Ebar, Reference, Settings, SlowAcceleration};
use crate::{ControlModel, ControlTerms, Measurement, Singular};

/// ē at this tick from the model terms `t` (at (θ, 0)); `err = p_r − p`.
// Inlined: out of line (three callers) it cost every law's tick 161 instructions (callgrind).
#[inline(always)]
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

/// ē and ē̇ along the reference's own motion ([`SlowMotion::Reference`], issue 29): eq (18)
/// at this tick's configuration with the reference's joint velocity `qd_r`, and `h` ahead
/// along the reference's joint motion (`θ + h θ̇_r + h²/2 θ̈̄`, `θ̇_r + h θ̈̄`, `e + h ē̇`, the
/// reference's acceleration `p_ddot_ahead`); `(ē, (ē(t + h) − ē(t)) / h)`. `scratch` takes
/// the model's terms at both points (with `scale` on K22, as the tick's). The tachometers do
/// not enter; the encoders and the gauges only as the point the model is evaluated at.
///
/// [`SlowMotion::Reference`]: super::SlowMotion::Reference
#[allow(clippy::too_many_arguments)]
pub(super) fn along_reference<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    scratch: &mut ControlTerms<NR, NF>,
    ebar: Ebar,
    s: &Settings<NR, NF>,
    scale: f64,
    m: &Measurement<NR, NF>,
    r: &Reference<NR>,
    err: &SVector<f64, NR>,
    qd_r: &SVector<f64, NR>,
    e_bar_rate: &SVector<f64, NF>,
    p_ddot_ahead: &SVector<f64, NR>,
    h: f64,
) -> Result<(SVector<f64, NF>, SVector<f64, NF>), ControlError> {
    // ē of eq (18) at `m` for the reference `r`, and θ̈̄ there.
    let at = |scratch: &mut ControlTerms<NR, NF>,
              m: &Measurement<NR, NF>,
              r: &Reference<NR>|
     -> Result<(SVector<f64, NF>, SVector<f64, NR>), ControlError> {
        model
            .control_terms(&m.theta, &m.e, &m.theta_dot, scratch)
            .map_err(ControlError::Model)?;
        if scale != 1.0 {
            scratch.k22_0 *= scale;
        }
        let j = JInverse::new(scratch.j_theta, s.singularity_threshold, s.singularity);
        let e_bar = quasi_static(ebar, scratch, &s.kp, &s.ki, m, r, err, &j)?;
        let qdd = j
            .solve(&(r.p_ddot - scratch.jdot_theta_dot))
            .ok_or(j.near_singular())?;
        Ok((e_bar, qdd))
    };
    let now = Measurement {
        theta: m.theta,
        e: m.e,
        theta_dot: *qd_r,
    };
    let (e_bar, qdd) = at(scratch, &now, r)?;
    let ahead = Measurement {
        theta: m.theta + qd_r * h + qdd * (0.5 * h * h),
        e: m.e + e_bar_rate * h,
        theta_dot: qd_r + qdd * h,
    };
    let r_ahead = Reference {
        p: r.p + r.p_dot * h + r.p_ddot * (0.5 * h * h),
        p_dot: r.p_dot + r.p_ddot * h,
        p_ddot: *p_ddot_ahead,
    };
    let (e_ahead, _) = at(scratch, &ahead, &r_ahead)?;
    Ok((e_bar, (e_ahead - e_bar) / h))
}
