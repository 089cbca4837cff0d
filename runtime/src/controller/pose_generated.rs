//! The generated path of a pose tick (docs/DESIGN.md 3e): the model's straight-line
//! [`PoseModel::pose_tick`] computes the pseudo-inverse and σ̂, the gross-motion twist, ē of
//! eq (18) and its rate, the vibration command and the voltages of the
//! integrator bound; the controller keeps what branches or iterates: the catch-up blend,
//! `φ = log(R_r Rᵀ)` and `J_r(φ)` (both branch near the identity and a half turn), the full
//! law's design, the singularity test, the driver limit, the conditional integration and the
//! bound. `None`, with nothing changed, wherever the reference path must decide: no generated
//! tick, the terms or a value not finite, a design error, a failed pivot, σ̂ below the
//! threshold.

use nalgebra::SVector;

use crate::controller::pose::{PoseCommand, PoseController, PoseReference, PoseSettings};
use crate::controller::{Ebar, SlowAcceleration, FULL_EBAR_RATE_FILTER};
use crate::{so3, Measurement, PoseInput, PoseModel, PoseOutput};

/// The generated tick's inputs that the settings fix, once (the per-tick fields are filled
/// by [`PoseController::tick_generated_unchecked`]).
pub(super) fn input<const NR: usize, const NF: usize>(s: &PoseSettings<NR>) -> PoseInput<NR, NF> {
    let (eq18, commanded) = match s.ebar {
        Ebar::Gravity => (0.0, 0.0),
        Ebar::Eq18(SlowAcceleration::Desired) => (1.0, 0.0),
        Ebar::Eq18(SlowAcceleration::Commanded) => (1.0, 1.0),
    };
    PoseInput {
        kp: s.kp,
        ki: s.ki,
        omega: s.omega,
        inv_weights: s.weights.map(|w| 1.0 / w),
        ts: s.ts,
        eq18,
        commanded,
        rate_gain: s.ts / (FULL_EBAR_RATE_FILTER + s.ts),
        ..PoseInput::default()
    }
}

/// Whether the model has a generated pose tick (asked once, of a default input).
pub(super) fn has_pose_tick<A: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
) -> bool {
    let z = SVector::zeros();
    let mut out = PoseOutput::default();
    model
        .pose_tick(&z, &SVector::zeros(), &z, &PoseInput::default(), &mut out)
        .is_some()
}

impl<A: PoseModel<NR, NF>, const NR: usize, const NF: usize> PoseController<A, NR, NF> {
    /// The tick through the generated law (the inputs already checked); `None`, with nothing
    /// changed, where the reference must decide.
    pub(super) fn tick_generated_unchecked(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &PoseReference,
    ) -> Option<PoseCommand<NR>> {
        let s = self.settings;
        let y = &mut self.input;
        self.model.pose_terms(
            &m.theta,
            &m.e,
            &m.theta_dot,
            &mut y.p,
            &mut y.r,
            &mut y.j_theta,
            &mut y.j_e,
            &mut y.m21_0,
            &mut y.m22_0,
            &mut y.k22_0,
            &mut y.g2_0,
            &mut y.h2_0,
            &mut y.bias,
        );
        let (r, blend) = if s.catch_up > 0.0 {
            self.blend.apply(r, &y.p, &y.r, s.catch_up, s.ts)
        } else {
            (*r, self.blend)
        };
        let e_rot = r.r * y.r.transpose();
        y.phi = so3::log(&e_rot);
        y.jr = so3::right_jacobian(&y.phi);
        y.omega_e = e_rot.transpose() * r.omega;
        (y.p_r, y.p_dot_r, y.p_ddot_r) = (r.p, r.p_dot, r.p_ddot);
        (y.omega_r, y.alpha_r) = (r.omega, r.alpha);
        let z = crate::fast::zoh(&y.m22_0, &y.k22_0, &y.m21_0, s.ts).ok()?;
        let gains = crate::fast::design(&z, s.radius, &s.omega).ok()?;
        (y.k1, y.k2) = (gains.k1, gains.k2);
        (y.ad_a, y.ad_b, y.bd_top) = (z.ad.a, z.ad.b, z.bd.top);
        (y.z, y.chi1) = (self.state.z, self.state.chi1);
        y.e_bar_prev = self.e_bar;
        y.e_bar_rate_prev = self.full.e_bar_rate;
        y.rate_on = if self.full.e_bar_valid { 1.0 } else { 0.0 };
        // A local: once the generated function is inlined its outputs stay in registers.
        let mut o = PoseOutput::default();
        match self
            .model
            .pose_tick(&m.theta, &m.e, &m.theta_dot, y, &mut o)
        {
            Some(Ok(())) => {}
            _ => return None,
        }
        // Below the threshold (or σ̂ not finite) the reference decides: an error, or the
        // damped step.
        if !(o.sigma >= s.singularity_threshold && o.sigma < f64::INFINITY) {
            return None;
        }
        let c = self.finish_linear(&o)?;
        self.e_bar = o.e_bar;
        self.blend = blend;
        self.full.e_bar_valid = true;
        self.full.e_bar_rate = o.e_bar_rate;
        Some(c)
    }

    /// The driver limit, conditional integration and the integrator bound from the generated
    /// tick's voltages, by linearity (a state beyond the bound is scaled back onto it by the
    /// ratio of the limit to its voltage), and the commit of the integrators; `None`, with
    /// nothing changed, when a value is not finite.
    fn finish_linear(&mut self, o: &PoseOutput<NR, NF>) -> Option<PoseCommand<NR>> {
        let s = &self.settings;
        let mut v_ref = o.v_refg + o.v_reff;
        let mut saturated = false;
        for v in v_ref.iter_mut() {
            if libm::fabs(*v) > s.voltage_limit {
                *v = libm::copysign(s.voltage_limit, *v);
                saturated = true;
            }
        }
        let (z, chi1, vz, vchi) = if saturated {
            (self.state.z, self.state.chi1, o.vz_held, o.vchi_held)
        } else {
            (
                self.state.z + o.err * s.ts,
                o.chi1_next,
                o.vz_held + o.vz_step,
                o.vchi_held + o.vchi_step,
            )
        };
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let all_finite = finite(v_ref.as_slice())
            && finite(o.v_refg.as_slice())
            && finite(o.v_reff.as_slice())
            && finite(o.err.as_slice())
            && finite(o.e_bar.as_slice())
            && finite(o.e_bar_rate.as_slice())
            && finite(z.as_slice())
            && finite(chi1.as_slice())
            && finite(vz.as_slice())
            && finite(vchi.as_slice());
        if !all_finite {
            return None;
        }
        let lim = s.integrator_limit;
        let bound = |v: &SVector<f64, NR>| {
            let a = v.amax();
            if a <= lim {
                (1.0, a)
            } else {
                (lim / a, lim)
            }
        };
        let (fz, volt_z) = bound(&vz);
        let (fchi, volt_chi) = bound(&vchi);
        self.state.z = z * fz;
        self.state.chi1 = chi1 * fchi;
        self.integral_voltage = [volt_z, volt_chi];
        Some(PoseCommand {
            v_ref,
            v_refg: o.v_refg,
            v_reff: o.v_reff,
            saturated,
            damped: false,
            sigma: o.sigma,
            error: o.err,
        })
    }
}
