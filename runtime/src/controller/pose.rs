//! The pose law (issue 26; docs/DESIGN.md 3e): the tip frame's position and orientation
//! tracked by a rigid-body PI on SO(3), with the full law's vibration part on the true input
//! channel (3c), for any arm whose generated model has a frame tip ([`PoseModel`]). Generic
//! over the number of joints (at least six: the task's six coordinates are resolved by the
//! weighted, damped pseudo-inverse of the pose Jacobian); no allocation, no panic for any
//! `f64` input, typed errors ([`PoseError`]), the state untouched by a failed tick.
//!
//! This file is long: one controller, its state and its tick's entry points (the generated
//! path's is `pose_generated.rs`), what it learns around both paths, and the reference path's
//! law step by step with the helpers only it uses (the pose terms, the task inverse).
//!
//! Two paths compute the same tick: the generated one ([`PoseModel::pose_tick`], steps 3-6's
//! straight-line algebra in one generated function; `pose_generated.rs`), which
//! [`PoseController::tick`] takes where the model has it and it can decide, and the reference
//! path below ([`PoseController::tick_reference`], by hand on fixed-size matrices), which
//! decides everywhere else (no generated tick, a failed pivot, σ̂ below the threshold, a design
//! error, a value not finite).
//!
//! Per tick (`Ts` seconds; the command held by the drivers until the next):
//! 0. With an estimator ([`PoseController::set_estimator`]), the payload learnt from this
//!    measurement and the command held since the last tick, the model's parameter set to it
//!    (undone if the tick then fails), as the point controller does.
//! 1. The pose terms from one generated function ([`PoseModel::pose_terms`]): the tip frame
//!    `(p, R)` and its pose Jacobians `[J_v; J_ω]` at (θ, e); M21, M22, K22, g2, h2 and the
//!    twist acceleration `J̇q̇` at (θ, 0).
//! 2. The reference, blended from the tip onto the path with [`PoseSettings::catch_up`]: the
//!    position as the point law's blend, the orientation by `R_r = exp(β φ₀) R_d`,
//!    `φ₀ = log(R₀ R_d(t₀)ᵀ)` (the geodesic from the tip's orientation onto the path's).
//! 3. The task error `[p_r − p; φ]`, `φ = log(R_r Rᵀ)`, and the gross-motion twist
//!    `u = [ṗ_r + K_P,p e_p + K_I,p z_p; Eᵀ ω_r + J_r(φ)(K_P,o φ + K_I,o z_o)] − J_e ē̇`,
//!    `E = R_r Rᵀ`, `ż = [e_p; φ]`: with the joints following the command, the orientation
//!    error obeys `φ̇ = −K_P,o φ − K_I,o z_o` exactly (the SO(3) kinematics
//!    `φ̇ = J_l⁻¹(φ) ω_r − J_r⁻¹(φ) ω`), as the position error does.
//! 4. ē of eq (18) with the slow joint acceleration `J⁺([p̈_r; α_r] − J̇q̇)`.
//! 5. The full law's vibration command, designed afresh on the exact ZOH model of the fast
//!    subsystem at (θ, 0) (`crate::fast`), `u_f = −(K1 χ1 + K2 χ2)`, χ2 = e − ē.
//! 6. `V_refg = Ω ∘ (J⁺ u + the posture term)`, `V_reff = Ω ∘ u_f`, the driver limit,
//!    conditional integration and the integrator bound
//!    (`|Ω ∘ J⁺ [K_I,p z_p; J_r(φ) K_I,o z_o]|_∞ ≤ L`, `|Ω ∘ K1 χ1|_∞ ≤ L`), as the point
//!    law's (module doc of [`crate::controller`], step 6).
//!
//! `J⁺ = W⁻¹Jᵀ(J W⁻¹ Jᵀ)⁻¹` (the inverse for six joints), with `σ̂ = ‖(J W⁻¹ Jᵀ)⁻¹‖_F^(-½)`, a
//! lower bound of the smallest singular value of `J W^(-½)`; below the threshold the tick
//! fails with [`PoseError::NearSingular`] or takes the damped step
//! `W⁻¹Jᵀ(J W⁻¹ Jᵀ + λ² I)⁻¹`. With more than six joints, [`PoseSettings::posture`] adds the
//! spare joints' motion in the null space of J: `θ̇_g = J⁺ u + (I − J⁺J) k_0 W⁻¹ (θ_0 − θ)`,
//! `V_refg = Ω ∘ θ̇_g` (the damped J⁺ in both terms where damped); without it the law takes the
//! weighted minimum-velocity solution `J⁺ u`. The posture term has no integrator (the bound of
//! step 6 is the task's), and ē's slow acceleration (step 4) is the task's: the posture's own
//! acceleration, of order `k_0² |θ_0 − θ|`, is left out.

use nalgebra::{Cholesky, Const, Matrix3, SMatrix, SVector, Vector3};

use super::blend::beta;
use super::full::FullState;
use super::learning::{Estimators, Undo};
use super::limits::bound_state;
use super::pose_signals::check_inputs;
use super::{Ebar, SettingsError, SingularityPolicy, SlowAcceleration};
use crate::estimator::PayloadEstimator;
use crate::so3;
use crate::{Measurement, PoseInput, PoseModel, Singular};

#[path = "pose_generated.rs"]
mod generated;

pub use super::pose_signals::{
    PoseCommand, PoseError, PoseReference, PoseSettings, PoseSignal, PoseState, Posture,
};

/// The pose terms of one tick (the outputs of [`PoseModel::pose_terms`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseTerms<const NR: usize, const NF: usize> {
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
}

impl<const NR: usize, const NF: usize> Default for PoseTerms<NR, NF> {
    fn default() -> Self {
        PoseTerms {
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
        }
    }
}

impl<const NR: usize, const NF: usize> PoseTerms<NR, NF> {
    /// The terms at a measured state.
    pub fn at<A: PoseModel<NR, NF>>(model: &A, m: &Measurement<NR, NF>) -> Self {
        let mut t = PoseTerms::default();
        model.pose_terms(
            &m.theta,
            &m.e,
            &m.theta_dot,
            &mut t.p,
            &mut t.r,
            &mut t.j_theta,
            &mut t.j_e,
            &mut t.m21_0,
            &mut t.m22_0,
            &mut t.k22_0,
            &mut t.g2_0,
            &mut t.h2_0,
            &mut t.bias,
        );
        t
    }

    fn is_finite(&self) -> bool {
        let f = |s: &[f64]| s.iter().all(|x| x.is_finite());
        f(self.p.as_slice())
            && f(self.r.as_slice())
            && f(self.j_theta.as_slice())
            && f(self.j_e.as_slice())
            && f(self.m21_0.as_slice())
            && f(self.m22_0.as_slice())
            && f(self.k22_0.as_slice())
            && f(self.g2_0.as_slice())
            && f(self.h2_0.as_slice())
            && f(self.bias.as_slice())
    }
}

/// `y ↦ J⁺ y` of one tick, or its damped stand-in (`None` under [`SingularityPolicy::Error`]
/// below the threshold).
struct PoseInverse<const NR: usize> {
    /// `W⁻¹ Jᵀ`.
    wjt: SMatrix<f64, NR, 6>,
    /// The Cholesky factor in force: of `J W⁻¹ Jᵀ`, or of `J W⁻¹ Jᵀ + λ² I` when damped.
    chol: Option<Cholesky<f64, Const<6>>>,
    sigma: f64,
    regular: bool,
    threshold: f64,
}

impl<const NR: usize> PoseInverse<NR> {
    fn new(j: &SMatrix<f64, 6, NR>, s: &PoseSettings<NR>) -> Self {
        let mut wjt = j.transpose();
        for (r, w) in s.weights.iter().enumerate() {
            for c in 0..6 {
                wjt[(r, c)] /= w;
            }
        }
        let a = j * wjt;
        let chol = Cholesky::<f64, Const<6>>::new(a);
        let sigma = match &chol {
            Some(c) => {
                let n = c.inverse().norm();
                if n.is_finite() && n > 0.0 {
                    1.0 / libm::sqrt(n)
                } else {
                    0.0
                }
            }
            None => 0.0,
        };
        let regular = chol.is_some() && sigma >= s.singularity_threshold;
        let chol = match (regular, s.singularity) {
            (true, _) => chol,
            (false, SingularityPolicy::Error) => None,
            (false, SingularityPolicy::DampedLeastSquares { damping }) => {
                Cholesky::<f64, Const<6>>::new(
                    a + SMatrix::<f64, 6, 6>::identity() * (damping * damping),
                )
            }
        };
        PoseInverse {
            wjt,
            chol,
            sigma,
            regular,
            threshold: s.singularity_threshold,
        }
    }

    /// The posture's null-space motion `(I − J⁺J) k_0 W⁻¹ (θ_0 − θ)` (zero without a posture).
    fn posture(
        &self,
        j: &SMatrix<f64, 6, NR>,
        theta: &SVector<f64, NR>,
        s: &PoseSettings<NR>,
    ) -> Result<SVector<f64, NR>, PoseError> {
        let Some(p) = &s.posture else {
            return Ok(SVector::zeros());
        };
        let y = (p.theta - theta).component_div(&s.weights) * p.gain;
        Ok(y - self.solve(&(j * y))?)
    }

    fn solve(&self, y: &SVector<f64, 6>) -> Result<SVector<f64, NR>, PoseError> {
        match &self.chol {
            Some(c) => Ok(self.wjt * c.solve(y)),
            None => Err(PoseError::NearSingular {
                sigma: self.sigma,
                threshold: self.threshold,
            }),
        }
    }
}

/// The orientation part of the catch-up blend: the tip's offset from the path at the first
/// tick (position, and the rotation vector `φ₀ = log(R₀ R_d(t₀)ᵀ)`) and the time since.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PoseBlend {
    pending: bool,
    offset: Vector3<f64>,
    phi0: Vector3<f64>,
    t: f64,
}

impl PoseBlend {
    fn new() -> Self {
        PoseBlend {
            pending: true,
            offset: Vector3::zeros(),
            phi0: Vector3::zeros(),
            t: 0.0,
        }
    }

    /// The blended reference and the blend's next state: `p_r = p_d + β (p₀ − p_d(t₀))`,
    /// `R_r = exp(β φ₀) R_d`, `ω_r = β̇ φ₀ + Q ω_d`, `α_r = β̈ φ₀ + β̇ φ₀ × (Q ω_d) + Q α_d`
    /// with `Q = exp(β φ₀)`.
    fn apply(
        &self,
        r: &PoseReference,
        p: &Vector3<f64>,
        rot: &Matrix3<f64>,
        duration: f64,
        ts: f64,
    ) -> (PoseReference, PoseBlend) {
        let (offset, phi0, t) = if self.pending {
            (p - r.p, so3::log(&(rot * r.r.transpose())), 0.0)
        } else {
            (self.offset, self.phi0, self.t)
        };
        let (b, db, ddb) = beta(t, duration);
        let q = so3::exp(&(phi0 * b));
        let qw = q * r.omega;
        let blended = PoseReference {
            p: r.p + offset * b,
            p_dot: r.p_dot + offset * db,
            p_ddot: r.p_ddot + offset * ddb,
            r: q * r.r,
            omega: phi0 * db + qw,
            alpha: phi0 * ddb + (phi0 * db).cross(&qw) + q * r.alpha,
        };
        let next = PoseBlend {
            pending: false,
            offset,
            phi0,
            t: if t >= duration { t } else { t + ts },
        };
        (blended, next)
    }
}

/// The pose controller: the settings, the state, and the controller's own model of the arm.
#[derive(Clone, Debug)]
pub struct PoseController<A, const NR: usize, const NF: usize> {
    settings: PoseSettings<NR>,
    state: PoseState<NF>,
    model: A,
    blend: PoseBlend,
    full: FullState<NF>,
    e_bar: SVector<f64, NF>,
    integral_voltage: [f64; 2],
    /// What it learns (the payload), as the point controller ([`Self::set_estimator`]).
    estimators: Estimators<NR, NF>,
    /// The command the drivers hold since the last successful tick (the estimator's input).
    applied: SVector<f64, NR>,
    /// The generated tick's inputs (the settings' fields filled once), and whether the
    /// model has a generated tick.
    input: PoseInput<NR, NF>,
    generated: bool,
}

impl<A: PoseModel<NR, NF>, const NR: usize, const NF: usize> PoseController<A, NR, NF> {
    /// With the model's default run-time parameters and these settings (validated).
    pub fn new(settings: PoseSettings<NR>) -> Result<Self, SettingsError> {
        Self::with_model(A::default(), settings)
    }

    /// With a model whose run-time parameters are already set.
    pub fn with_model(model: A, settings: PoseSettings<NR>) -> Result<Self, SettingsError> {
        settings.validate()?;
        let generated = generated::has_pose_tick(&model);
        Ok(PoseController {
            input: generated::input(&settings),
            generated,
            settings,
            state: PoseState::default(),
            model,
            blend: PoseBlend::new(),
            full: FullState::new(),
            e_bar: SVector::zeros(),
            integral_voltage: [0.0; 2],
            estimators: Estimators::none(),
            applied: SVector::zeros(),
        })
    }

    /// Learn the model's payload while running, as [`super::Controller::set_estimator`]
    /// does for a point task: every tick first feeds the measurement and the command held
    /// since the previous tick to `estimator` ([`crate::estimator`]: the joint rows of the
    /// equations of motion, whatever the task) and sets the model's parameter to the
    /// estimate, so that this tick's pose terms, ē and design use it; a failed tick undoes
    /// that. `None` stops learning (the model keeps its last estimate).
    pub fn set_estimator(&mut self, estimator: Option<PayloadEstimator<NR, NF>>) {
        self.estimators.payload = estimator.map(|mut e| {
            // It starts from what the model believes now.
            if let Some(v) = self.model.param(e.settings().parameter) {
                e.reset(v);
            }
            e
        });
    }

    /// The payload estimator, if one runs.
    pub fn estimator(&self) -> Option<&PayloadEstimator<NR, NF>> {
        self.estimators.payload.as_ref()
    }

    /// The command the drivers hold since the last successful tick (or [`Self::hold_at`]'s).
    pub fn applied(&self) -> &SVector<f64, NR> {
        &self.applied
    }

    pub fn settings(&self) -> &PoseSettings<NR> {
        &self.settings
    }
    pub fn model(&self) -> &A {
        &self.model
    }
    pub fn state(&self) -> &PoseState<NF> {
        &self.state
    }
    pub fn set_state(&mut self, s: PoseState<NF>) {
        self.state = s;
    }
    /// ē of the last successful tick.
    pub fn e_bar(&self) -> &SVector<f64, NF> {
        &self.e_bar
    }
    /// `[|V_z|_∞, |V_χ|_∞]` after the last successful tick, V.
    pub fn integral_voltage(&self) -> [f64; 2] {
        self.integral_voltage
    }
    /// A new motion: the next tick takes the tip's offset for the catch-up blend.
    pub fn begin_motion(&mut self) {
        self.blend = PoseBlend::new();
    }

    /// Set the integrators for a bumpless start at rest: `χ1 = 0` and `z` such that the
    /// gross-motion command `Ω ∘ J⁺ [K_I,p z_p; K_I,o z_o]` (at zero error) is `v_hold`. With
    /// more than six joints the integrators reach only the part of `Ω⁻¹ v_hold` in the range
    /// of `J⁺`; the rest (gravity's share along the self-motion) is the posture term's to hold,
    /// which at a start where `(I − J⁺J)(θ_0 − θ) = 0` begins at zero: the bump is that share.
    pub fn hold_at(
        &mut self,
        m: &Measurement<NR, NF>,
        v_hold: &SVector<f64, NR>,
    ) -> Result<(), PoseError> {
        let t = PoseTerms::at(&self.model, m);
        if !t.is_finite() {
            return Err(PoseError::NonFiniteModel);
        }
        let twist = t.j_theta * v_hold.component_div(&self.settings.omega);
        let z = twist.component_div(&self.settings.ki);
        if !z.iter().all(|x| x.is_finite()) {
            return Err(PoseError::NonFiniteCommand);
        }
        self.state = PoseState {
            z,
            chi1: SVector::zeros(),
        };
        self.full = FullState::new();
        self.applied = *v_hold;
        Ok(())
    }

    /// One tick: through the model's generated pose tick where it has one and its guards
    /// pass, through the reference path otherwise (module doc of `pose_generated.rs`). On
    /// error the state is left untouched (the estimator and the model's parameters included).
    pub fn tick(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &PoseReference,
    ) -> Result<PoseCommand<NR>, PoseError> {
        check_inputs(m, r, &self.settings)?;
        let undo = self.learn(m);
        let c = match self.generated {
            true => match self.tick_generated_unchecked(m, r) {
                Some(c) => Ok(c),
                None => self.tick_law(m, r),
            },
            false => self.tick_law(m, r),
        };
        self.commit_learning(c, undo)
    }

    /// Feed the estimator (if any) this tick's measurement and set the model's parameter to
    /// its estimate; what to restore if the tick then fails.
    #[inline(always)]
    fn learn(&mut self, m: &Measurement<NR, NF>) -> Option<Undo<A, NR, NF>> {
        match self.estimators.payload {
            None => None,
            Some(_) => self.estimators.learn(&mut self.model, m, &self.applied),
        }
    }

    /// After a tick: on success the command is what the drivers hold now; on an error the
    /// estimator and the model's parameters go back to what they were before the tick.
    fn commit_learning(
        &mut self,
        c: Result<PoseCommand<NR>, PoseError>,
        undo: Option<Undo<A, NR, NF>>,
    ) -> Result<PoseCommand<NR>, PoseError> {
        match c {
            Ok(c) => {
                self.applied = c.v_ref;
                Ok(c)
            }
            Err(e) => {
                if let Some(u) = undo {
                    u.restore(&mut self.estimators, &mut self.model);
                }
                Err(e)
            }
        }
    }

    /// The generated path of [`Self::tick`] alone: the command when the generated tick
    /// decides, `Ok(None)` (nothing changed) where `tick` falls back on the reference path
    /// or the model has no generated pose tick. It does not feed the estimator. For tests and
    /// benchmarks.
    pub fn tick_generated(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &PoseReference,
    ) -> Result<Option<PoseCommand<NR>>, PoseError> {
        check_inputs(m, r, &self.settings)?;
        if !self.generated {
            return Ok(None);
        }
        Ok(self.tick_generated_unchecked(m, r))
    }

    /// Whether the model has a generated pose tick ([`PoseModel::pose_tick`]).
    pub fn has_generated(&self) -> bool {
        self.generated
    }

    /// One tick through the reference path alone (the hand-written fixed-size law; what the
    /// tests and benches compare the generated tick with), learning as [`Self::tick`] does.
    /// On error the state is untouched.
    pub fn tick_reference(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &PoseReference,
    ) -> Result<PoseCommand<NR>, PoseError> {
        check_inputs(m, r, &self.settings)?;
        let undo = self.learn(m);
        let c = self.tick_law(m, r);
        self.commit_learning(c, undo)
    }

    /// The reference path's law on checked inputs, with the model as it is.
    fn tick_law(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &PoseReference,
    ) -> Result<PoseCommand<NR>, PoseError> {
        let s = self.settings;
        let t = PoseTerms::at(&self.model, m);
        if !t.is_finite() {
            return Err(PoseError::NonFiniteModel);
        }
        let (r, blend) = if s.catch_up > 0.0 {
            self.blend.apply(r, &t.p, &t.r, s.catch_up, s.ts)
        } else {
            (*r, self.blend)
        };
        // The task error and the gross-motion twist on SO(3).
        let e_rot = r.r * t.r.transpose();
        let phi = so3::log(&e_rot);
        let jr = so3::right_jacobian(&phi);
        let ep = r.p - t.p;
        let mut error = SVector::<f64, 6>::zeros();
        error.fixed_rows_mut::<3>(0).copy_from(&ep);
        error.fixed_rows_mut::<3>(3).copy_from(&phi);
        let u = self.gross_twist(&r, &error, &e_rot, &jr, &self.state.z);
        let j = PoseInverse::new(&t.j_theta, &s);
        // ē of eq (18), then the full law's vibration command.
        let e_bar = self.quasi_static(&t, &r, m, &j)?;
        let chi1 = self.state.chi1;
        let chi2 = m.e - e_bar;
        let z = crate::fast::zoh(&t.m22_0, &t.k22_0, &t.m21_0, s.ts).map_err(PoseError::Design)?;
        let g = crate::fast::design(&z, s.radius, &s.omega).map_err(PoseError::Design)?;
        let u_f = -(g.k1 * chi1 + g.k2 * chi2);
        let chi1_next = z.ad.a * chi1 + z.ad.b * chi2 + z.bd.top * u_f;
        let e_bar_rate = if self.full.e_bar_valid {
            self.full.e_bar_rate(&e_bar, &self.e_bar, s.ts)
        } else {
            SVector::zeros()
        };
        let u = u - t.j_e * e_bar_rate;
        let v_refg = s
            .omega
            .component_mul(&(j.solve(&u)? + j.posture(&t.j_theta, &m.theta, &s)?));
        let v_reff = s.omega.component_mul(&u_f);
        let c = self.finish(&v_refg, &v_reff, &error, &chi1_next, &jr, &j, &g.k1)?;
        self.e_bar = e_bar;
        self.blend = blend;
        self.full.e_bar_valid = true;
        self.full.e_bar_rate = e_bar_rate;
        Ok(PoseCommand { error, ..c })
    }

    /// `[ṗ_r + K_P,p e_p + K_I,p z_p; Eᵀ ω_r + J_r(φ)(K_P,o φ + K_I,o z_o)]`.
    fn gross_twist(
        &self,
        r: &PoseReference,
        error: &SVector<f64, 6>,
        e_rot: &Matrix3<f64>,
        jr: &Matrix3<f64>,
        z: &SVector<f64, 6>,
    ) -> SVector<f64, 6> {
        let s = &self.settings;
        let pi = s.kp.component_mul(error) + s.ki.component_mul(z);
        let lin = r.p_dot + pi.fixed_rows::<3>(0);
        let ang = e_rot.transpose() * r.omega + jr * pi.fixed_rows::<3>(3);
        let mut u = SVector::<f64, 6>::zeros();
        u.fixed_rows_mut::<3>(0).copy_from(&lin);
        u.fixed_rows_mut::<3>(3).copy_from(&ang);
        u
    }

    /// ē of eq (18) at (θ, 0): `K22 ē = −(g2 + M21 θ̈̄ + h2)` with
    /// `θ̈̄ = J⁺(ẍ − J̇q̇)`, `ẍ` the reference's `[p̈_r; α_r]` (desired) or the acceleration the
    /// PI asks (commanded); gravity only with [`Ebar::Gravity`].
    fn quasi_static(
        &self,
        t: &PoseTerms<NR, NF>,
        r: &PoseReference,
        m: &Measurement<NR, NF>,
        j: &PoseInverse<NR>,
    ) -> Result<SVector<f64, NF>, PoseError> {
        let Some(k22) = Cholesky::<f64, Const<NF>>::new(t.k22_0) else {
            return Err(PoseError::Model(Singular {
                matrix: "K22(theta, 0)",
                pivot: 0,
            }));
        };
        let mut load = t.g2_0;
        if let Ebar::Eq18(slow) = self.settings.ebar {
            let mut acc = SVector::<f64, 6>::zeros();
            acc.fixed_rows_mut::<3>(0).copy_from(&r.p_ddot);
            acc.fixed_rows_mut::<3>(3).copy_from(&r.alpha);
            if slow == SlowAcceleration::Commanded {
                let mut v_r = SVector::<f64, 6>::zeros();
                v_r.fixed_rows_mut::<3>(0).copy_from(&r.p_dot);
                v_r.fixed_rows_mut::<3>(3).copy_from(&r.omega);
                let twist = t.j_theta * m.theta_dot;
                let s = &self.settings;
                let e_p = r.p - t.p;
                let phi = so3::log(&(r.r * t.r.transpose()));
                let mut err = SVector::<f64, 6>::zeros();
                err.fixed_rows_mut::<3>(0).copy_from(&e_p);
                err.fixed_rows_mut::<3>(3).copy_from(&phi);
                acc += s.kp.component_mul(&(v_r - twist)) + s.ki.component_mul(&err);
            }
            let qdd = j.solve(&(acc - t.bias))?;
            load += t.m21_0 * qdd + t.h2_0;
        }
        Ok(-k22.solve(&load))
    }

    /// The driver limit, conditional integration, the integrator bound and the commit of the
    /// integrators (nothing changes on an error).
    #[allow(clippy::too_many_arguments)]
    fn finish(
        &mut self,
        v_refg: &SVector<f64, NR>,
        v_reff: &SVector<f64, NR>,
        error: &SVector<f64, 6>,
        chi1_next: &SVector<f64, NF>,
        jr: &Matrix3<f64>,
        j: &PoseInverse<NR>,
        k1: &SMatrix<f64, NR, NF>,
    ) -> Result<PoseCommand<NR>, PoseError> {
        let s = self.settings;
        let mut v_ref = v_refg + v_reff;
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !(finite(v_ref.as_slice()) && finite(chi1_next.as_slice())) {
            return Err(PoseError::NonFiniteCommand);
        }
        let mut saturated = false;
        for v in v_ref.iter_mut() {
            if libm::fabs(*v) > s.voltage_limit {
                *v = libm::copysign(s.voltage_limit, *v);
                saturated = true;
            }
        }
        let (z, chi1) = if saturated {
            (self.state.z, self.state.chi1)
        } else {
            (self.state.z + error * s.ts, *chi1_next)
        };
        let z_map = |d: &SVector<f64, 6>| {
            let mut w = s.ki.component_mul(d);
            let o = jr * w.fixed_rows::<3>(3);
            w.fixed_rows_mut::<3>(3).copy_from(&o);
            j.solve(&w).ok().map(|q| s.omega.component_mul(&q))
        };
        let chi_map = |d: &SVector<f64, NF>| Some(s.omega.component_mul(&(k1 * d)));
        let lim = s.integrator_limit;
        let bz = bound_state(&z, lim, z_map).or_else(|| bound_state(&self.state.z, lim, z_map));
        let bc = bound_state(&chi1, lim, chi_map)
            .or_else(|| bound_state(&self.state.chi1, lim, chi_map));
        if let Some((z, v)) = bz {
            self.state.z = z;
            self.integral_voltage[0] = v;
        }
        if let Some((c, v)) = bc {
            self.state.chi1 = c;
            self.integral_voltage[1] = v;
        }
        Ok(PoseCommand {
            v_ref,
            v_refg: *v_refg,
            v_reff: *v_reff,
            saturated,
            damped: !j.regular,
            sigma: j.sigma,
            error: *error,
        })
    }
}
