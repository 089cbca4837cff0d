//! The composite controller of the paper, one tick per sampling period: the Cartesian PI law
//! for gross motion, eq (13), plus the pole-assignment law that damps the vibrations,
//! eq (24)-(48). Generic over any generated [`ArmModel`]; no allocation, no panic for any
//! `f64` input.
//!
//! This file is long: the controller's type, its state between ticks and the two paths of
//! its tick (the generated one's branches, the reference's statement) in one place; each law's
//! parts are in their own files below.
//!
//! Steps 1–5 below (and the voltages step 6 bounds) are one generated straight-line function
//! per spec, [`ControlModel::control_tick_spec`] (the spec's settings folded in) or
//! [`ControlModel::control_tick`] (any settings); [`Controller::tick`] keeps the branches and
//! hands over to the hand-written statement of the same steps, [`Controller::tick_reference`],
//! wherever the generated function cannot decide alone (see [`Controller::tick`]).
//!
//! Per tick (`Ts` seconds, the command held by the drivers until the next tick):
//! 1. `p = f(θ, e)`, `J_θ(θ, e)` and the fast-subsystem terms at `(θ, 0)` from one generated
//!    function ([`ControlModel::control_terms`], in the reference).
//! 2. Gross motion: `u = ṗ_d + K_P (p_d − p) + K_I z`, `V_refg = Ω J_θ⁻¹ u`, with
//!    `z = ∫(p_d − p) dt`.
//! 3. Quasi-static deflection ē, eq (18): `K22 ē = −(g2 + M21 θ̈̄ + h2)` at e = 0 with, by
//!    default, `θ̈̄ = J_θ⁻¹(p̈_d − J̇_θ θ̇)`, the joint acceleration the desired path asks for
//!    (from the reference and the tachometers: no derivative of a strain signal); or the
//!    acceleration the PI law commands ([`SlowAcceleration`]); or gravity only.
//! 4. Vibration: `χ2 = e − ē`, `χ1 = ∫ χ2 dt`, `V_reff = Ω M21⁺ (K1 χ1 + K2 χ2)`.
//! 5. `V_ref = V_refg + V_reff`, clamped per joint at the driver limit; while any channel is
//!    clamped both integrators hold (conditional integration: no wind-up).
//! 6. Integrator bound (clamping anti-windup, for hostile inputs): after every successful
//!    tick, the voltage each integral term stands for on its own at that tick's
//!    configuration, `V_z = Ω J_θ⁻¹ K_I z` and `V_χ = Ω M21⁺ K1 χ1`, is at most
//!    `integrator_limit` per joint (`|V_z|_∞ ≤ L`, `|V_χ|_∞ ≤ L`); a state beyond it is scaled
//!    back onto it along its own direction. Conditional integration alone cannot prevent
//!    wind-up under a reference whose feed-forward cancels its error (unsaturated ticks with
//!    a huge error), near singularities (where the damped step keeps the command small while
//!    the error is large) nor with no driver limit; a wound-up state then holds the drivers
//!    in saturation, where it is frozen, or in a saturating limit cycle, for ever. The default
//!    `L` ([`SettingsBuilder::integrator_limit`]) is half the spec's driver limit, so that the
//!    two integral terms together cannot ask more than the drivers can give: once the error
//!    is small the command leaves saturation and the integrators unwind. It is inactive in
//!    the paper's trials (the integrators stand for at most 3.1 V there, χ1 for 2.4 V) and
//!    in the static holding of the working region; the soak test
//!    (`models/tests/no_alloc/soak.rs`) measured the alternatives: with `L` = 20 × the driver limit
//!    the arm failed to come back after 25 of 31 faults, with `L` = the driver limit after 11
//!    of 49, with half of it after none of 75.
//!
//! Singularity measure: `σ̂ = 1 / ‖J_θ⁻¹‖_F`, a lower bound of the smallest singular value
//! `σ_min` of `J_θ` (`σ̂ ≤ σ_min ≤ √n_r · σ̂`), in metres per radian. Below the threshold the
//! tick fails with [`ControlError::NearSingular`], or, when configured, takes a damped
//! least-squares step `J_θᵀ (J_θ J_θᵀ + λ² I)⁻¹ u`.
//!
//! **The full law** ([`Law::Full`], issue 13; docs/DESIGN.md 3c) replaces step 4 by a
//! design on the true input channel ([`crate::fast`]: exact ZOH of the fast subsystem with the
//! joints' velocities as inputs, every pole at `radius` times its open-loop position), adds the
//! deflection's motion `−J_e ē̇` to step 2, and with [`Settings::catch_up`] tracks a reference
//! that blends from the tip onto the path ([`Controller::begin_motion`]). With
//! [`Controller::set_estimator`] every tick first updates the model's payload from the online
//! estimate ([`crate::estimator`]); a failed tick undoes that too. The full law runs on
//! [`Controller::tick_reference`]'s path (no generated tick).
//!
//! **The observed law** ([`Law::Observed`], issue 29; docs/DESIGN.md 3d) is the full law
//! acting on a Kalman filter's estimate of its fast state ([`crate::observer`]) with an LQ gain
//! ([`crate::fast::design_lq`]), its ē and ē̇ taken along the reference's motion by default
//! ([`SlowMotion`]); with [`Controller::set_stiffness_estimator`] the full laws
//! also learn a stiffness scale beside the payload ([`crate::stiffness`]) and apply it to the
//! model's K22.

//!
//! The parts: [`settings`](Settings) (what every law shares, and the [`Law`] with only its
//! own settings), the signals ([`Reference`], [`Command`], [`State`], [`ControlError`]), the
//! generated path (`generated.rs`), the reference path's laws (`ebar.rs`: eq (18);
//! `paper.rs`: eq (46)-(48); `full.rs`: the full law; `observed.rs`: its observer), J_θ⁻¹ (`jinverse.rs`), the catch-up
//! blend (`blend.rs`), what it learns (`learning.rs`), and the end of every tick, one path
//! for both (`limits.rs`: the driver limit, conditional integration, the integrator bound).
//!
//! **The pose law** ([`PoseController`], issue 26; docs/DESIGN.md 3e) is a controller of its
//! own for arms whose tip is a frame ([`crate::PoseModel`]): the rigid-body PI on SO(3) with
//! the full law's vibration part (`pose.rs`, its signals and settings `pose_signals.rs`).

mod blend;
mod ebar;
mod full;
mod generated;
mod jinverse;
mod learning;
mod limits;
mod observed;
mod paper;
pub mod pose;
mod pose_signals;
mod settings;
mod signals;

use nalgebra::{Cholesky, Const, DimMin, SMatrix, SVector};

use self::blend::Blend;
use self::jinverse::JInverse;
use self::learning::{Estimators, Undo};
use self::limits::{IntegralVoltage, LawOutput, Refused};
use crate::estimator::PayloadEstimator;
use crate::observer::FastObserver;
use crate::stiffness::StiffnessEstimator;
use crate::{ControlInput, ControlModel, ControlTerms, ParamError};

pub use self::full::FULL_EBAR_RATE_FILTER;
pub use self::pose::{
    PoseCommand, PoseController, PoseError, PoseReference, PoseSettings, PoseSignal, PoseState,
    Posture,
};
pub use self::settings::{
    Ebar, FullLaw, GainLaw, Law, ObservedLaw, PaperLaw, Settings, SettingsBuilder, SettingsError,
    SingularityPolicy, SlowAcceleration, SlowMotion, DEFAULT_FULL_RADIUS, DEFAULT_GAUGE_SIGMA,
    DEFAULT_OBSERVED_LQ, DEFAULT_OBSERVED_RADIUS, DEFAULT_SINGULARITY_THRESHOLD, INTEGRATOR_SHARE,
    MAX_FULL_RADIUS, MIN_FULL_RADIUS, REFERENCE_RATE_HORIZON, UNLIMITED_INTEGRATOR_LIMIT,
};
pub use self::signals::{Command, ControlError, Reference, Signal, State};
/// The measurement of a tick (defined in [`crate::measurement`], which the estimator and the
/// plant share).
pub use crate::Measurement;

/// The eq (46) coefficients (defined in the contract, [`crate::eq46_coefficients`]).
pub use crate::eq46_coefficients;

/// The composite controller (Model: the generated `A` and the settings; Data: the state and
/// a preallocated workspace).
#[derive(Clone, Debug)]
pub struct Controller<A, const NR: usize, const NF: usize> {
    settings: Settings<NR, NF>,
    state: State<NR, NF>,
    terms: ControlTerms<NR, NF>,
    /// The generated tick's coefficients, set once from the settings (the reference and
    /// the state are filled per tick).
    input: ControlInput<NR, NF>,
    /// What the settings decide once (they do not change after construction).
    flags: generated::Flags,
    /// ē of the last successful tick.
    e_bar: SVector<f64, NF>,
    /// `[|Ω J_θ⁻¹ K_I z|_∞, |Ω M21⁺ K1 χ1|_∞]` after the last successful tick, V.
    integral_voltage: [f64; 2],
    /// The controller's model of the arm, with its run-time parameters (its belief, e.g.
    /// about the payload: independent of the plant's).
    model: A,
    /// The catch-up blend ([`Settings::catch_up`]).
    blend: Blend<NR>,
    /// The full law's ē̇ feed-forward.
    full: full::FullState<NF>,
    /// The observed law along the reference: the terms at its points, the last p̈_r (its jerk).
    terms_ahead: ControlTerms<NR, NF>,
    p_ddot_prev: SVector<f64, NR>,
    /// The online estimates ([`Controller::set_estimator`]) and the command the drivers
    /// hold since the last successful tick (what they regress on).
    estimators: Estimators<NR, NF>,
    applied: SVector<f64, NR>,
    /// The observed law's observer of the fast state (issue 29; `None` for the other laws).
    observer: Option<FastObserver<NF>>,
}

/// What the reference tick's vibration law computes (zeros, and χ1 held, when it is off).
struct Vibration<const NR: usize, const NF: usize> {
    v_reff: SVector<f64, NR>,
    chi1_next: SVector<f64, NF>,
    e_bar: SVector<f64, NF>,
    /// `V_χ = Ω ∘ (chi_gain χ1)`: the voltage χ1 stands for (M21⁺K1 for the paper's law,
    /// −K1 for the full law).
    chi_gain: SMatrix<f64, NR, NF>,
}

impl<A, const NR: usize, const NF: usize> Controller<A, NR, NF>
where
    A: ControlModel<NR, NF>,
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    /// With the model's default run-time parameters (the spec's values).
    pub fn new(settings: Settings<NR, NF>) -> Self {
        Self::with_model(A::default(), settings)
    }

    /// With a model whose run-time parameters are already set.
    pub fn with_model(model: A, settings: Settings<NR, NF>) -> Self {
        Controller {
            settings,
            state: State::default(),
            terms: ControlTerms::default(),
            input: generated::input(&settings),
            flags: generated::Flags::of::<A, NR, NF>(&settings),
            e_bar: SVector::zeros(),
            integral_voltage: [0.0; 2],
            model,
            blend: Blend::new(),
            full: full::FullState::new(),
            terms_ahead: ControlTerms::default(),
            p_ddot_prev: SVector::zeros(),
            estimators: Estimators::none(),
            applied: SVector::zeros(),
            observer: observed::observer_of(&settings),
        }
    }

    /// With the spec's settings (the paper's law at the spec's poles).
    pub fn from_spec() -> Result<Self, SettingsError> {
        Ok(Self::new(SettingsBuilder::<A, NR, NF>::default().build()?))
    }

    /// With the spec's settings and this law.
    pub fn with_law(law: Law<NF>) -> Result<Self, SettingsError> {
        Ok(Self::new(
            SettingsBuilder::<A, NR, NF>::default().law(law).build()?,
        ))
    }

    /// The controller's model (and its run-time parameters).
    pub fn model(&self) -> &A {
        &self.model
    }

    /// Replace the model's run-time parameters (checked; on an error nothing changes). The
    /// integrator state is kept.
    pub fn set_params(&mut self, p: A::Params) -> Result<(), ParamError> {
        self.model.set_params(p)
    }

    /// Set one run-time parameter of the model by name (checked).
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), ParamError> {
        self.model.set_param(name, value)
    }

    pub fn settings(&self) -> &Settings<NR, NF> {
        &self.settings
    }
    pub fn state(&self) -> &State<NR, NF> {
        &self.state
    }
    /// Set the integrator state (e.g. to continue from an earlier run).
    pub fn set_state(&mut self, s: State<NR, NF>) {
        self.state = s;
    }
    pub fn reset(&mut self) {
        self.state = State::default();
        self.blend = Blend::new();
        self.full.e_bar_valid = false;
        if let Some(o) = self.observer.as_mut() {
            o.reset();
        }
    }

    /// Learn the model's payload while running: every tick first feeds the measurement and
    /// the command the drivers held since the previous tick to `estimator`
    /// ([`crate::estimator`]), then sets the model's parameter (the estimator's
    /// `settings().parameter`) to the estimate, so that the law of this tick (the full law's
    /// design, ē, J) uses it. A sample the estimator refuses (a NaN, an implausible row)
    /// leaves the model as it is and does not fail the tick. `None` stops learning (the
    /// model keeps its last estimate).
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

    /// Learn a stiffness scale beside the payload ([`crate::stiffness`], issue 29; it needs
    /// the payload estimator of [`Self::set_estimator`], whose rows it regresses on). The full
    /// laws' K22 (their ē and their design) is then the model's times the scale, once the
    /// scale is identifiable. `None`: the model's stiffness.
    pub fn set_stiffness_estimator(&mut self, st: Option<StiffnessEstimator>) {
        self.estimators.stiffness = st;
    }

    /// The stiffness estimator, if one runs.
    pub fn stiffness_estimator(&self) -> Option<&StiffnessEstimator> {
        self.estimators.stiffness.as_ref()
    }

    /// The stiffness scale the full laws apply to the model's K22 (1 without an estimator).
    pub fn stiffness_scale(&self) -> f64 {
        self.estimators.stiffness_scale()
    }

    /// The observed law's observer of the fast state ([`Law::Observed`]), if it runs.
    pub fn observer(&self) -> Option<&FastObserver<NF>> {
        self.observer.as_ref()
    }

    /// The command the drivers hold since the last successful tick (zero before the first;
    /// [`Self::hold_at`] sets it to the holding voltage).
    pub fn applied(&self) -> &SVector<f64, NR> {
        &self.applied
    }

    /// A new motion starts: with a catch-up blend ([`Settings::catch_up`]), the next tick
    /// takes the tip's offset from its reference and blends from there onto the reference
    /// over `catch_up` seconds. (A new controller starts so too.)
    pub fn begin_motion(&mut self) {
        self.blend = Blend::new();
    }

    /// Set the integrators for a bumpless start at rest at `(θ, e)` with the reference at
    /// the arm's tip and at rest: `χ1 = 0` and `z` such that the gross-motion command
    /// `V_refg = Ω J_θ⁻¹ K_I z` equals `v_hold`, the voltage that holds the arm there
    /// (e.g. [`crate::plant::holding_voltage`] at a static equilibrium), so that the first
    /// tick neither drops nor jerks the arm.
    pub fn hold_at(
        &mut self,
        theta: &SVector<f64, NR>,
        e: &SVector<f64, NF>,
        v_hold: &SVector<f64, NR>,
    ) -> Result<(), ControlError> {
        let v = *v_hold;
        let (mut jt, mut je) = (
            SMatrix::<f64, NR, NR>::zeros(),
            SMatrix::<f64, NR, NF>::zeros(),
        );
        self.model.jacobians(theta, e, &mut jt, &mut je);
        let qd = v.component_div(&self.settings.omega);
        let mut z: SVector<f64, NR> = jt * qd;
        Cholesky::<f64, Const<NR>>::new(self.settings.ki)
            .ok_or(ControlError::NonFiniteCommand)?
            .solve_mut(&mut z);
        if !z.iter().all(|x| x.is_finite()) {
            return Err(ControlError::NonFiniteCommand);
        }
        self.state = State {
            z,
            chi1: SVector::zeros(),
        };
        self.applied = v;
        if let Some(o) = self.observer.as_mut() {
            o.reset();
        }
        Ok(())
    }

    /// ē of the last successful tick.
    pub fn e_bar(&self) -> &SVector<f64, NF> {
        &self.e_bar
    }

    /// The voltages the integrators stand for on their own after the last successful tick,
    /// at its configuration: `[|Ω J_θ⁻¹ K_I z|_∞, |Ω M21⁺ K1 χ1|_∞]`, V; each at most
    /// `settings().integrator_limit` (the module doc, step 6). Zeros before the first tick;
    /// the second is 0 without a vibration law (χ1 then commands nothing).
    pub fn integral_voltage(&self) -> [f64; 2] {
        self.integral_voltage
    }

    /// One tick. On error the state is left untouched.
    ///
    /// Runs the model's generated tick ([`ControlModel::control_tick`]: the whole law as one
    /// straight-line function) and keeps here only the branches: the input checks, the
    /// singularity test, the driver limit, conditional integration and the integrator bound.
    /// Whenever the generated tick cannot decide alone — the model has none, a pivot check
    /// failed, J_θ is below the singularity threshold (an error, or the damped step), or a
    /// value is not finite — the tick is the reference implementation's
    /// ([`Self::tick_reference`]), so the two give the same result on every input (to
    /// rounding: `tests/control/generated_tick.rs`).
    pub fn tick(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
    ) -> Result<Command<NR>, ControlError> {
        self.check_inputs(m, r)?;
        let undo = self.learn(m);
        let c = if self.flags.generated {
            match self.generated_unchecked(m, r) {
                Some(c) => Ok(c),
                None => self.tick_unchecked(m, r),
            }
        } else {
            self.tick_unchecked(m, r)
        };
        self.commit_learning(c, undo)
    }

    /// Feed the estimators (if any) this tick's measurement and update the model's
    /// parameters; what to restore if the tick then fails.
    #[inline(always)]
    fn learn(&mut self, m: &Measurement<NR, NF>) -> Option<Undo<A, NR, NF>> {
        match self.estimators.payload {
            None => None,
            Some(_) => self.estimators.learn(&mut self.model, m, &self.applied),
        }
    }

    /// After a tick: on success the command is what the drivers hold now; on an error the
    /// estimators and the model's parameters go back to what they were before the tick (the
    /// state is left untouched, the estimators included).
    fn commit_learning(
        &mut self,
        c: Result<Command<NR>, ControlError>,
        undo: Option<Undo<A, NR, NF>>,
    ) -> Result<Command<NR>, ControlError> {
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
    /// decides, `Ok(None)` (state untouched) where `tick` falls back on the reference, or
    /// where the settings' law has no generated tick (the full law, a catch-up blend). It
    /// does not feed the estimators. For tests and benchmarks.
    pub fn tick_generated(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
    ) -> Result<Option<Command<NR>>, ControlError> {
        self.check_inputs(m, r)?;
        if !self.flags.generated {
            return Ok(None);
        }
        Ok(self.generated_unchecked(m, r))
    }

    /// The reference implementation of [`Self::tick`], by hand from the generated model
    /// terms ([`ControlModel::control_terms`]) with nalgebra: the readable statement of the
    /// law, and what the generated tick is tested against.
    pub fn tick_reference(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
    ) -> Result<Command<NR>, ControlError> {
        self.check_inputs(m, r)?;
        let undo = self.learn(m);
        let c = self.tick_unchecked(m, r);
        self.commit_learning(c, undo)
    }

    /// Every input finite, and the measurements within their ranges.
    #[inline(always)]
    fn check_inputs(&self, m: &Measurement<NR, NF>, r: &Reference<NR>) -> Result<(), ControlError> {
        let s = &self.settings;
        signals::check_inputs(m, r, s.max_deflection, s.max_joint_rate)
    }

    /// The tick through the generated law, or `None` when it must be the reference's (see
    /// [`Self::tick`]). Changes the state only when it returns `Some`.
    fn generated_unchecked(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
    ) -> Option<Command<NR>> {
        generated::tick(
            &self.model,
            &self.settings,
            self.flags,
            &mut self.input,
            &mut self.state,
            &mut self.integral_voltage,
            &mut self.e_bar,
            m,
            r,
        )
    }

    /// The reference tick after the input checks.
    fn tick_unchecked(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
    ) -> Result<Command<NR>, ControlError> {
        let s = &self.settings;
        self.model
            .control_terms(&m.theta, &m.e, &m.theta_dot, &mut self.terms)
            .map_err(ControlError::Model)?;
        if s.law.is_full() {
            // The learnt stiffness scale on the full laws' K22 (issue 29).
            let k = self.estimators.stiffness_scale();
            if k != 1.0 {
                self.terms.k22_0 *= k;
            }
        }
        let t = &self.terms;
        let (blended, blend) = if s.catch_up > 0.0 {
            self.blend.apply(r, &t.p, s.catch_up, s.ts)
        } else {
            (*r, self.blend)
        };
        let r = &blended;
        // Gross motion, eq (13).
        let err = r.p - t.p;
        let mut u = r.p_dot + s.kp * err + s.ki * self.state.z;
        let j = JInverse::new(t.j_theta, s.singularity_threshold, s.singularity);
        let along = self.along_reference(m, r, &err, &j)?;
        let s = &self.settings;
        // The observed law's output is written in place, not returned: moved by value, its
        // blocks cost every law's tick a copy (issue 27's instruction count).
        let mut observed = None;
        let e_bar_along = along.as_ref().map(|a| a.e_bar);
        let vib = self.vibration(m, r, &err, &j, &mut observed, e_bar_along)?;
        // ē̇, and the ē̇ the observed law's observer is forced by.
        let (ebar_rate, forcing) = match (s.law.is_full(), self.full.e_bar_valid, &vib) {
            (true, true, Some(v)) => self.deflection_rate(m, v, along.as_ref(), &j, &mut u)?,
            _ => (SVector::zeros(), SVector::zeros()),
        };
        let qd_cmd = j.solve(&u).ok_or(j.near_singular())?;
        let v_refg = s.omega.component_mul(&qd_cmd);
        let vib = vib.unwrap_or(Vibration {
            v_reff: SVector::zeros(),
            chi1_next: self.state.chi1,
            e_bar: SVector::zeros(),
            chi_gain: SMatrix::zeros(),
        });
        // The observed law: the observer's prediction is the next χ1 (it does not hold).
        let held = self.state.chi1;
        let (chi1_next, observer) = match &observed {
            Some(o) => {
                let next = observed::predict(o, s, &v_refg, &vib.v_reff, &forcing)?;
                self.state.chi1 = next.estimate().chi1;
                (self.state.chi1, Some(next))
            }
            None => (vib.chi1_next, None),
        };
        let law = LawOutput {
            v_refg,
            v_reff: vib.v_reff,
            err,
            chi1_next,
            e_bar: vib.e_bar,
            sigma: j.sigma,
            damped: !j.regular,
        };
        let volt = IntegralVoltage::Mapped {
            j: &j,
            chi_gain: vib.chi_gain,
        };
        let (state, iv) = (&mut self.state, &mut self.integral_voltage);
        let c = match limits::finish(s, self.flags.vibration, state, iv, &law, volt) {
            Ok(c) => c,
            Err(r) => {
                self.state.chi1 = held;
                return Err(match r {
                    Refused::Error(e) => e,
                    Refused::Fallback => ControlError::NonFiniteCommand,
                });
            }
        };
        if let Some(mut o) = observer {
            o.set_chi1(&self.state.chi1);
            self.observer = Some(o);
        }
        self.e_bar = law.e_bar;
        self.blend = blend;
        self.full.e_bar_valid = self.flags.vibration;
        self.full.e_bar_rate = ebar_rate;
        self.p_ddot_prev = r.p_ddot;
        Ok(c)
    }

    /// The observed law's ē and ē̇ along the reference (issue 29; `None` for the other laws and
    /// [`SlowMotion::Measured`]).
    #[inline(always)]
    fn along_reference(
        &mut self,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
        err: &SVector<f64, NR>,
        j: &JInverse<NR>,
    ) -> Result<Option<observed::AlongReference<NR, NF>>, ControlError> {
        let s = &self.settings;
        let Law::Observed(o) = s.law else {
            return Ok(None);
        };
        if o.slow_motion != SlowMotion::Reference {
            return Ok(None);
        }
        let scale = self.estimators.stiffness_scale();
        let previous = (&self.full.e_bar_rate, &self.p_ddot_prev);
        let scratch = &mut self.terms_ahead;
        let model = &self.model;
        observed::along_reference(model, scratch, s, scale, o.ebar, m, r, err, j, previous)
            .map(Some)
    }

    /// The full laws' ē̇ of this tick with its feed-forward `−J_e ē̇` taken off `u`, and the ē̇
    /// the observed law's observer is forced by: the filtered difference of ē and ē̇ itself,
    /// or ē̇ along the reference and the part of it the feed-forward does not carry.
    #[inline(always)]
    fn deflection_rate(
        &self,
        m: &Measurement<NR, NF>,
        v: &Vibration<NR, NF>,
        along: Option<&observed::AlongReference<NR, NF>>,
        j: &JInverse<NR>,
        u: &mut SVector<f64, NR>,
    ) -> Result<(SVector<f64, NF>, SVector<f64, NF>), ControlError> {
        match along {
            None => {
                let rate = self
                    .full
                    .e_bar_rate(&v.e_bar, &self.e_bar, self.settings.ts);
                *u -= full::deflection_motion(&self.model, m, &rate);
                Ok((rate, rate))
            }
            Some(a) => {
                let je_rate = a.je * a.rate;
                *u -= je_rate;
                Ok((
                    a.rate,
                    observed::forcing(&self.terms, j, &je_rate, &a.rate)?,
                ))
            }
        }
    }

    /// The vibration law of the reference tick (`None` for the PI law alone): ē of eq (18),
    /// then the paper's law or the full law.
    fn vibration(
        &self,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
        err: &SVector<f64, NR>,
        j: &JInverse<NR>,
        observed: &mut Option<observed::Observed<NR, NF>>,
        e_bar_along: Option<SVector<f64, NF>>,
    ) -> Result<Option<Vibration<NR, NF>>, ControlError> {
        let (s, t) = (&self.settings, &self.terms);
        let (kp, ki, chi1) = (&s.kp, &s.ki, &self.state.chi1);
        let v = match s.law {
            Law::Pi => return Ok(None),
            Law::Paper(p) => {
                let e_bar = ebar::quasi_static(p.ebar, t, kp, ki, m, r, err, j)?;
                let chi2 = m.e - e_bar;
                paper::vibration(&p, s, t, &self.model, chi1, chi2, e_bar)
            }
            Law::Full(f) => {
                let e_bar = ebar::quasi_static(f.ebar, t, kp, ki, m, r, err, j)?;
                let chi2 = full::deflection(m) - e_bar;
                full::vibration(&f, s, t, chi1, chi2, e_bar)?
            }
            Law::Observed(o) => {
                let e_bar = match e_bar_along {
                    Some(e_bar) => e_bar,
                    None => ebar::quasi_static(o.ebar, t, kp, ki, m, r, err, j)?,
                };
                let chi2 = full::deflection(m) - e_bar;
                let obs = self.observer.as_ref();
                let (v, out) = observed::vibration(&o, s, t, obs, chi2, e_bar)?;
                *observed = Some(out);
                v
            }
        };
        Ok(Some(v))
    }
}
