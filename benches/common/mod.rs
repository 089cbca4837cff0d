//! The implementations the benchmarks compare (shared with `tests/bench_impls.rs`, which checks
//! that they compute the same thing, so that the benchmarks time equal work).
//!
//! One controller tick (eq (13), (18) with θ̈̄ = J_θ⁻¹(p̈_d − J̇_θ θ̇), (46)-(48)), four ways:
//! - [`Generated`]: the runtime's `Controller::tick` (the fused generated `control_terms`).
//! - [`Static`]: by hand on nalgebra fixed-size types, from the generated NON-fused model
//!   functions (`tip_position`, `jacobians`, `mass_matrix`, `stiffness`, `gravity`, `coriolis`
//!   at e = 0, ė = 0), `J̇_θ θ̇` by a central finite difference of `jacobians` at
//!   `(θ ± h θ̇, 0)` (two more `jacobians` calls), `J_θ⁻¹` and `K22⁻¹` by `try_inverse`, `M21⁺`
//!   by the SVD `pseudo_inverse`, K1, K2 by eq (46) as matrix products.
//! - [`Dynamic`]: the same law on `DMatrix`/`DVector` (the model outputs copied into fresh
//!   heap matrices, as a general implementation with run-time sizes would hold them;
//!   allocations included).
//! - [`Interp`]: the IR interpreter evaluating the NON-fused programs each tick (the same
//!   quantities as `Static`, `J̇_θ θ̇` by the `jacobians` program on dual numbers), then the
//!   `Dynamic` law (a spec loaded at run time has run-time sizes).
//!
//! And the general counterparts of single model functions (benches/model.rs): M by
//! `Σ m J_bᵀ J_b` from central-difference body Jacobians, h from central-difference ∂M/∂q,
//! J by central differences of `tip_position`, R by the SVD pseudo-inverse, K1, K2 by eq (46)
//! on `DMatrix`.
//!
//! This file is long: every implementation the benchmarks time, side by side, so that they
//! visibly compute the same law.
#![allow(
    dead_code,
    clippy::too_many_arguments,
    clippy::neg_cmp_op_on_partial_ord
)]

use flebot_codegen::ir::VarKind;
use flebot_codegen::{Interpreter, Model};
// The baselines read the fully folded module (as the generated tick did before run-time
// parameters); `Generated<M>` runs any FLEBOT II module.
use flebot_models::flebot2_folded as gen;
use flebot_runtime::controller::{
    eq46_coefficients, Command, ControlError, Controller, Measurement, Reference, SettingsBuilder,
    State,
};
use flebot_runtime::ControlModel;
use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use num_dual::Dual64;
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};

pub const NR: usize = 3;
pub const NF: usize = 4;
pub const NQ: usize = NR + NF;

pub type V3 = SVector<f64, NR>;
pub type V4 = SVector<f64, NF>;
pub type M33 = SMatrix<f64, NR, NR>;
pub type M44 = SMatrix<f64, NF, NF>;
pub type M43 = SMatrix<f64, NF, NR>;
pub type M34 = SMatrix<f64, NR, NF>;

/// Singular values below this are dropped by the SVD pseudo-inverses (M21 has singular values
/// of order 0.1 to 2 kg in the working region).
pub const PINV_EPS: f64 = 1e-12;

/// Step of the central differences, in the differentiated variable's own unit (rad or m):
/// about the cube root of the machine epsilon.
pub const FD_STEP: f64 = 6e-6;

// ---------------------------------------------------------------------------------------------
// Inputs
// ---------------------------------------------------------------------------------------------

/// The seeded generator of the input lists: rand's `SmallRng`, uniform draws in a box.
pub struct Rng(SmallRng);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(SmallRng::seed_from_u64(seed))
    }
    /// Uniform in [a, b].
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        self.0.random_range(a..=b)
    }
    pub fn sym(&mut self, m: f64) -> f64 {
        self.range(-m, m)
    }
}

/// The inputs of one tick and the integrator state before it.
#[derive(Clone, Copy, Debug)]
pub struct Case {
    pub m: Measurement<NR, NF>,
    pub r: Reference<NR>,
    pub s: State<NR, NF>,
}

/// The working region of the benchmarks: the experiment's (experiments/flebot2-trials.toml,
/// θ1 ∈ [-1, 1], θ2 ∈ [0.9, 1.45], θ3 ∈ [-1.5, -0.5], |e_i| ≤ 0.02 m).
pub fn region() -> &'static flebot_model_spec::experiment::Region {
    &flebot::simulate::flebot2().experiment.region
}

/// A fixed, seeded list of `n` tick inputs in the working region: |θ̇| ≤ 2 rad/s, p_d within
/// 5 cm of p(θ, e), |ṗ_d| ≤ 0.5 m/s, |p̈_d| ≤ 2 m/s², |z| ≤ 0.05 m·s, |χ1| ≤ 1e-4 m·s.
pub fn cases(n: usize, seed: u64) -> Vec<Case> {
    let mut g = Rng::new(seed);
    let (theta_box, e_max) = (&region().theta, region().e_max);
    (0..n)
        .map(|_| {
            let theta = V3::from_fn(|i, _| g.range(theta_box[i].0, theta_box[i].1));
            let e = V4::from_fn(|_, _| g.sym(e_max));
            let theta_dot = V3::from_fn(|_, _| g.sym(2.0));
            let mut p = V3::zeros();
            gen::Model::default().tip_position(&theta, &e, &mut p);
            let dp = 0.05 / 3f64.sqrt();
            let p_d = p + V3::from_fn(|_, _| g.sym(dp));
            Case {
                m: Measurement {
                    theta,
                    e,
                    theta_dot,
                },
                r: Reference {
                    p: p_d,
                    p_dot: V3::from_fn(|_, _| g.sym(0.5)),
                    p_ddot: V3::from_fn(|_, _| g.sym(2.0)),
                },
                s: State {
                    z: V3::from_fn(|_, _| g.sym(0.05)),
                    chi1: V4::from_fn(|_, _| g.sym(1e-4)),
                },
            }
        })
        .collect()
}

/// Model states (θ, e, θ̇, ė) of the working region, for the model-function benchmarks.
pub fn states(n: usize, seed: u64) -> Vec<(V3, V4, V3, V4)> {
    let mut g = Rng::new(seed);
    let (theta_box, e_max) = (&region().theta, region().e_max);
    (0..n)
        .map(|_| {
            (
                V3::from_fn(|i, _| g.range(theta_box[i].0, theta_box[i].1)),
                V4::from_fn(|_, _| g.sym(e_max)),
                V3::from_fn(|_, _| g.sym(2.0)),
                V4::from_fn(|_, _| g.sym(0.5)),
            )
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// What a tick returns
// ---------------------------------------------------------------------------------------------

/// The command of one tick and the integrator state after it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Out {
    pub v_ref: V3,
    pub v_refg: V3,
    pub v_reff: V3,
    pub e_bar: V4,
    pub z: V3,
    pub chi1: V4,
    pub sigma: f64,
    pub saturated: bool,
}

/// The numbers of the law (read from the validated runtime settings, so every implementation
/// runs with the same ones).
#[derive(Clone, Copy, Debug)]
pub struct Law {
    pub ts: f64,
    pub poles: [[f64; 2]; NF],
    pub kp: M33,
    pub ki: M33,
    pub omega: V3,
    pub voltage_limit: f64,
    pub threshold: f64,
}

impl Law {
    pub fn of<M: ControlModel<NR, NF>>(c: &Controller<M, NR, NF>) -> Law {
        let s = c.settings();
        let flebot_runtime::controller::Law::Paper(paper) = s.law else {
            panic!("the benchmarks' law is the paper's");
        };
        Law {
            ts: s.ts,
            poles: paper.poles,
            kp: s.kp,
            ki: s.ki,
            omega: V3::from(gen::OMEGA),
            voltage_limit: s.voltage_limit,
            threshold: s.singularity_threshold,
        }
    }
    /// The diagonals of eq (46), `(1 − λ1)(1 − λ2) / Ts²` and `((1 − λ1) + (1 − λ2)) / Ts`
    /// ([`eq46_coefficients`]): K1 = diag(c1) M22 − K22, K2 = diag(c2) M22.
    fn diagonals(&self) -> ([f64; NF], [f64; NF]) {
        let mut c1 = [0.0; NF];
        let mut c2 = [0.0; NF];
        for (i, pole) in self.poles.iter().enumerate() {
            (c1[i], c2[i]) = eq46_coefficients(*pole, self.ts);
        }
        (c1, c2)
    }
}

/// Driver limit (conditional integration: both integrators hold while any channel clamps).
fn finish(
    law: &Law,
    c: &Case,
    err: V3,
    v_refg: V3,
    v_reff: V3,
    e_bar: V4,
    chi1_next: V4,
    sigma: f64,
) -> Result<Out, &'static str> {
    let mut v_ref = v_refg + v_reff;
    let mut saturated = false;
    for v in v_ref.iter_mut() {
        if v.abs() > law.voltage_limit {
            *v = law.voltage_limit.copysign(*v);
            saturated = true;
        }
    }
    if !v_ref.iter().chain(chi1_next.iter()).all(|x| x.is_finite()) {
        return Err("non-finite command");
    }
    let (z, chi1) = if saturated {
        (c.s.z, c.s.chi1)
    } else {
        (c.s.z + err * law.ts, chi1_next)
    };
    Ok(Out {
        v_ref,
        v_refg,
        v_reff,
        e_bar,
        z,
        chi1,
        sigma,
        saturated,
    })
}

// ---------------------------------------------------------------------------------------------
// generated: the runtime's controller
// ---------------------------------------------------------------------------------------------

pub struct Generated<M: ControlModel<NR, NF> = gen::Model> {
    pub ctl: Controller<M, NR, NF>,
}

impl<M: ControlModel<NR, NF>> Default for Generated<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<M: ControlModel<NR, NF>> Generated<M> {
    pub fn new() -> Self {
        Generated {
            // The baselines implement the paper's law (conditional integration) without the
            // runtime's integrator bound (`controller.rs` step 6): a bound this large is never
            // reached, so all four compute the same law; its cost is paid every tick anyway.
            ctl: Controller::new(
                SettingsBuilder::<M, NR, NF>::default()
                    .integrator_limit(1e12)
                    .build()
                    .expect("the spec's settings are valid"),
            ),
        }
    }
    pub fn law(&self) -> Law {
        Law::of(&self.ctl)
    }
    /// The tick alone (what the benchmark times): set the prior state, tick.
    #[inline]
    pub fn tick(&mut self, c: &Case) -> Result<Command<NR>, ControlError> {
        self.ctl.set_state(c.s);
        self.ctl.tick(&c.m, &c.r)
    }
    /// The hand-written reference tick (`Controller::tick_reference`) on the same model.
    pub fn tick_reference(&mut self, c: &Case) -> Result<Command<NR>, ControlError> {
        self.ctl.set_state(c.s);
        self.ctl.tick_reference(&c.m, &c.r)
    }
    /// The tick as an [`Out`] (for the tests).
    pub fn out(&mut self, c: &Case) -> Result<Out, ControlError> {
        let cmd = self.tick(c)?;
        Ok(Out {
            v_ref: cmd.v_ref,
            v_refg: cmd.v_refg,
            v_reff: cmd.v_reff,
            e_bar: *self.ctl.e_bar(),
            z: self.ctl.state().z,
            chi1: self.ctl.state().chi1,
            sigma: cmd.sigma,
            saturated: cmd.saturated,
        })
    }
}

/// The full law (issue 13) on the same model: its own design every tick, the catch-up blend
/// and the ē̇ feed-forward (`Controller::tick` hands it to the reference path).
pub struct Full<M: ControlModel<NR, NF> = gen::Model> {
    pub ctl: Controller<M, NR, NF>,
}

impl<M: ControlModel<NR, NF>> Default for Full<M> {
    fn default() -> Self {
        Self::new()
    }
}

impl<M: ControlModel<NR, NF>> Full<M> {
    pub fn new() -> Self {
        Self::with_law(flebot_runtime::controller::Law::Full(
            flebot_runtime::controller::FullLaw::default(),
        ))
    }
    /// The full law or the observed law (issue 29) `law`, with the catch-up blend.
    pub fn with_law(law: flebot_runtime::controller::Law<NF>) -> Self {
        Full {
            ctl: Controller::new(
                SettingsBuilder::<M, NR, NF>::default()
                    .law(law)
                    .catch_up(1.0)
                    .integrator_limit(1e12)
                    .build()
                    .expect("the full law's settings are valid"),
            ),
        }
    }
    #[inline]
    pub fn tick(&mut self, c: &Case) -> Result<Command<NR>, ControlError> {
        self.ctl.set_state(c.s);
        self.ctl.tick(&c.m, &c.r)
    }
}

impl Full<flebot_models::flebot2::Model> {
    /// With the online payload estimate on (its update every tick), on the model whose
    /// payload `mp` is a run-time parameter.
    pub fn learning() -> Self {
        let mut f = Self::new();
        let ts = f.ctl.settings().ts;
        let est = flebot_runtime::estimator::EstimatorSettings::new("mp", ts);
        let est = flebot_runtime::estimator::PayloadEstimator::new(f.ctl.model(), est)
            .expect("the estimator's settings are valid");
        f.ctl.set_estimator(Some(est));
        f
    }

    /// issue 29: the observed law with the minimum-energy gain at the full law's radius (its
    /// LQ weights 0), with the payload estimate, the stiffness scale and the observer of the
    /// fast state (the experiment's strain-gauge noise, the default's).
    pub fn observed() -> Self {
        use flebot_runtime::controller::{ObservedLaw, DEFAULT_FULL_RADIUS};
        Self::observed_with(ObservedLaw {
            radius: DEFAULT_FULL_RADIUS,
            lq: flebot_runtime::fast::LqWeights {
                chi1: 0.0,
                chi2: 0.0,
            },
            ..ObservedLaw::default()
        })
    }

    /// issue 29: the observed law at its defaults (`simulate --law observed`'s LQ gain,
    /// [`ObservedLaw::default`](flebot_runtime::controller::ObservedLaw)), learning as
    /// [`Self::observed`].
    pub fn observed_lq() -> Self {
        Self::observed_with(flebot_runtime::controller::ObservedLaw::default())
    }

    fn observed_with(law: flebot_runtime::controller::ObservedLaw) -> Self {
        let mut f = Self::with_law(flebot_runtime::controller::Law::Observed(law));
        let ts = f.ctl.settings().ts;
        let est = flebot_runtime::estimator::EstimatorSettings::new("mp", ts);
        let est = flebot_runtime::estimator::PayloadEstimator::new(f.ctl.model(), est)
            .expect("the estimator's settings are valid");
        f.ctl.set_estimator(Some(est));
        f.ctl.set_stiffness_estimator(Some(
            flebot_runtime::stiffness::StiffnessEstimator::new(Default::default())
                .expect("the stiffness estimator's settings are valid"),
        ));
        f
    }
}

// ---------------------------------------------------------------------------------------------
// nalgebra_static
// ---------------------------------------------------------------------------------------------

/// The model quantities one tick reads, from the non-fused generated functions.
#[derive(Clone, Copy, Debug)]
pub struct StaticTerms {
    pub p: V3,
    pub j: M33,
    pub m21: M43,
    pub m22: M44,
    pub k22: M44,
    pub g2: V4,
    pub h2: V4,
    pub jdot_td: V3,
}

/// `J̇_θ(θ, 0) θ̇` by a central difference of the generated `jacobians` along θ̇.
#[inline]
pub fn jdot_theta_dot_fd(theta: &V3, theta_dot: &V3) -> V3 {
    let h = FD_STEP / theta_dot.amax().max(1.0);
    let z = V4::zeros();
    let (mut jp, mut jm, mut je) = (M33::zeros(), M33::zeros(), M34::zeros());
    gen::Model::default().jacobians(&(theta + theta_dot * h), &z, &mut jp, &mut je);
    gen::Model::default().jacobians(&(theta - theta_dot * h), &z, &mut jm, &mut je);
    (jp - jm) * theta_dot / (2.0 * h)
}

#[inline]
pub fn static_terms(m: &Measurement<NR, NF>) -> StaticTerms {
    let (th, e, td) = (&m.theta, &m.e, &m.theta_dot);
    let z4 = V4::zeros();
    let mut p = V3::zeros();
    gen::Model::default().tip_position(th, e, &mut p);
    let (mut j, mut je) = (M33::zeros(), M34::zeros());
    gen::Model::default().jacobians(th, e, &mut j, &mut je);
    let (mut m11, mut m12, mut m21, mut m22) =
        (M33::zeros(), M34::zeros(), M43::zeros(), M44::zeros());
    gen::Model::default().mass_matrix(th, &z4, &mut m11, &mut m12, &mut m21, &mut m22);
    let (mut k22, mut k22t) = (M44::zeros(), M44::zeros());
    gen::Model::default().stiffness(th, &z4, &mut k22, &mut k22t);
    let (mut g1, mut g2) = (V3::zeros(), V4::zeros());
    gen::Model::default().gravity(th, &z4, &mut g1, &mut g2);
    let (mut h1, mut h2) = (V3::zeros(), V4::zeros());
    gen::Model::default().coriolis(th, &z4, td, &z4, &mut h1, &mut h2);
    StaticTerms {
        p,
        j,
        m21,
        m22,
        k22,
        g2,
        h2,
        jdot_td: jdot_theta_dot_fd(th, td),
    }
}

/// The law on fixed-size types.
#[inline]
pub fn static_law(law: &Law, t: &StaticTerms, c: &Case) -> Result<Out, &'static str> {
    // Gross motion, eq (13).
    let err = c.r.p - t.p;
    let u = c.r.p_dot + law.kp * err + law.ki * c.s.z;
    let jinv = t.j.try_inverse().ok_or("J_theta is singular")?;
    let n = jinv.norm();
    let sigma = if n.is_finite() && n > 0.0 {
        1.0 / n
    } else {
        0.0
    };
    if !(sigma >= law.threshold) {
        return Err("J_theta is near singular");
    }
    let v_refg = law.omega.component_mul(&(jinv * u));
    // ē, eq (18).
    let qdd = jinv * (c.r.p_ddot - t.jdot_td);
    let load = t.g2 + t.m21 * qdd + t.h2;
    let k22inv = t.k22.try_inverse().ok_or("K22 is singular")?;
    let e_bar = -(k22inv * load);
    let chi2 = c.m.e - e_bar;
    // Gains, eq (46).
    let (c1, c2) = law.diagonals();
    let d1 = M44::from_diagonal(&V4::from(c1));
    let d2 = M44::from_diagonal(&V4::from(c2));
    let k1 = d1 * t.m22 - t.k22;
    let k2 = d2 * t.m22;
    // Eq (47)-(48).
    let m21p: M34 = t.m21.pseudo_inverse(PINV_EPS)?;
    let v_reff = law
        .omega
        .component_mul(&(m21p * (k1 * c.s.chi1 + k2 * chi2)));
    let chi1_next = c.s.chi1 + chi2 * law.ts;
    finish(law, c, err, v_refg, v_reff, e_bar, chi1_next, sigma)
}

pub struct Static {
    pub law: Law,
}

impl Static {
    #[inline]
    pub fn tick(&self, c: &Case) -> Result<Out, &'static str> {
        let t = static_terms(&c.m);
        static_law(&self.law, &t, c)
    }
}

// ---------------------------------------------------------------------------------------------
// nalgebra_dynamic
// ---------------------------------------------------------------------------------------------

/// The model quantities one tick reads, on the heap.
#[derive(Clone, Debug)]
pub struct DynTerms {
    pub p: DVector<f64>,
    pub j: DMatrix<f64>,
    pub m21: DMatrix<f64>,
    pub m22: DMatrix<f64>,
    pub k22: DMatrix<f64>,
    pub g2: DVector<f64>,
    pub h2: DVector<f64>,
    pub jdot_td: DVector<f64>,
}

fn dm<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_column_slice(R, C, m.as_slice())
}
fn dv<const N: usize>(v: &SVector<f64, N>) -> DVector<f64> {
    DVector::from_column_slice(v.as_slice())
}

/// The law on `DMatrix`/`DVector`, everything allocated as it goes. Inputs as a general
/// implementation holds them: run-time-sized vectors.
pub struct DynCase {
    pub theta: DVector<f64>,
    pub e: DVector<f64>,
    pub theta_dot: DVector<f64>,
    pub p_d: DVector<f64>,
    pub p_d_dot: DVector<f64>,
    pub p_d_ddot: DVector<f64>,
    pub z: DVector<f64>,
    pub chi1: DVector<f64>,
}

impl DynCase {
    pub fn of(c: &Case) -> DynCase {
        DynCase {
            theta: dv(&c.m.theta),
            e: dv(&c.m.e),
            theta_dot: dv(&c.m.theta_dot),
            p_d: dv(&c.r.p),
            p_d_dot: dv(&c.r.p_dot),
            p_d_ddot: dv(&c.r.p_ddot),
            z: dv(&c.s.z),
            chi1: dv(&c.s.chi1),
        }
    }
}

/// The same law as [`Law`], with run-time sizes.
#[derive(Clone, Debug)]
pub struct DynLaw {
    pub ts: f64,
    pub kp: DMatrix<f64>,
    pub ki: DMatrix<f64>,
    pub omega: DVector<f64>,
    /// The diagonal matrices of eq (46) ([`eq46_coefficients`], divided by Ts² and Ts).
    pub d1: DMatrix<f64>,
    pub d2: DMatrix<f64>,
    pub voltage_limit: f64,
    pub threshold: f64,
}

impl DynLaw {
    pub fn of(law: &Law) -> DynLaw {
        let (c1, c2) = law.diagonals();
        DynLaw {
            ts: law.ts,
            kp: dm(&law.kp),
            ki: dm(&law.ki),
            omega: dv(&law.omega),
            d1: DMatrix::from_diagonal(&DVector::from_column_slice(&c1)),
            d2: DMatrix::from_diagonal(&DVector::from_column_slice(&c2)),
            voltage_limit: law.voltage_limit,
            threshold: law.threshold,
        }
    }
}

/// What the dynamic law returns.
#[derive(Clone, Debug)]
pub struct DynOut {
    pub v_ref: DVector<f64>,
    pub v_refg: DVector<f64>,
    pub v_reff: DVector<f64>,
    pub e_bar: DVector<f64>,
    pub z: DVector<f64>,
    pub chi1: DVector<f64>,
    pub sigma: f64,
    pub saturated: bool,
}

impl DynOut {
    pub fn to_out(&self) -> Out {
        Out {
            v_ref: V3::from_column_slice(self.v_ref.as_slice()),
            v_refg: V3::from_column_slice(self.v_refg.as_slice()),
            v_reff: V3::from_column_slice(self.v_reff.as_slice()),
            e_bar: V4::from_column_slice(self.e_bar.as_slice()),
            z: V3::from_column_slice(self.z.as_slice()),
            chi1: V4::from_column_slice(self.chi1.as_slice()),
            sigma: self.sigma,
            saturated: self.saturated,
        }
    }
}

pub fn dyn_law(law: &DynLaw, t: &DynTerms, c: &DynCase) -> Result<DynOut, &'static str> {
    let err = &c.p_d - &t.p;
    let u = &c.p_d_dot + &law.kp * &err + &law.ki * &c.z;
    let jinv = t.j.clone().try_inverse().ok_or("J_theta is singular")?;
    let n = jinv.norm();
    let sigma = if n.is_finite() && n > 0.0 {
        1.0 / n
    } else {
        0.0
    };
    if !(sigma >= law.threshold) {
        return Err("J_theta is near singular");
    }
    let v_refg = law.omega.component_mul(&(&jinv * &u));
    let qdd = &jinv * (&c.p_d_ddot - &t.jdot_td);
    let load = &t.g2 + &t.m21 * qdd + &t.h2;
    let k22inv = t.k22.clone().try_inverse().ok_or("K22 is singular")?;
    let e_bar = -(k22inv * load);
    let chi2 = &c.e - &e_bar;
    let k1 = &law.d1 * &t.m22 - &t.k22;
    let k2 = &law.d2 * &t.m22;
    let m21p = t.m21.clone().pseudo_inverse(PINV_EPS)?;
    let v_reff = law
        .omega
        .component_mul(&(m21p * (k1 * &c.chi1 + k2 * &chi2)));
    let chi1_next = &c.chi1 + &chi2 * law.ts;
    let mut v_ref = &v_refg + &v_reff;
    let mut saturated = false;
    for v in v_ref.iter_mut() {
        if v.abs() > law.voltage_limit {
            *v = law.voltage_limit.copysign(*v);
            saturated = true;
        }
    }
    if !v_ref.iter().chain(chi1_next.iter()).all(|x| x.is_finite()) {
        return Err("non-finite command");
    }
    let (z, chi1) = if saturated {
        (c.z.clone(), c.chi1.clone())
    } else {
        (&c.z + &err * law.ts, chi1_next)
    };
    Ok(DynOut {
        v_ref,
        v_refg,
        v_reff,
        e_bar,
        z,
        chi1,
        sigma,
        saturated,
    })
}

/// The model quantities from the generated non-fused functions, held on the heap.
pub fn dyn_terms(c: &DynCase) -> DynTerms {
    let th = V3::from_column_slice(c.theta.as_slice());
    let e = V4::from_column_slice(c.e.as_slice());
    let td = V3::from_column_slice(c.theta_dot.as_slice());
    let z4 = V4::zeros();
    let mut p = V3::zeros();
    gen::Model::default().tip_position(&th, &e, &mut p);
    let (mut j, mut je) = (M33::zeros(), M34::zeros());
    gen::Model::default().jacobians(&th, &e, &mut j, &mut je);
    let (mut m11, mut m12, mut m21, mut m22) =
        (M33::zeros(), M34::zeros(), M43::zeros(), M44::zeros());
    gen::Model::default().mass_matrix(&th, &z4, &mut m11, &mut m12, &mut m21, &mut m22);
    let (mut k22, mut k22t) = (M44::zeros(), M44::zeros());
    gen::Model::default().stiffness(&th, &z4, &mut k22, &mut k22t);
    let (mut g1, mut g2) = (V3::zeros(), V4::zeros());
    gen::Model::default().gravity(&th, &z4, &mut g1, &mut g2);
    let (mut h1, mut h2) = (V3::zeros(), V4::zeros());
    gen::Model::default().coriolis(&th, &z4, &td, &z4, &mut h1, &mut h2);
    // J̇θ̇ by the central difference, on the heap.
    let h = FD_STEP / c.theta_dot.amax().max(1.0);
    let (mut jp, mut jm) = (M33::zeros(), M33::zeros());
    gen::Model::default().jacobians(&(th + td * h), &z4, &mut jp, &mut je);
    gen::Model::default().jacobians(&(th - td * h), &z4, &mut jm, &mut je);
    let jdot_td = (dm(&jp) - dm(&jm)) * &c.theta_dot / (2.0 * h);
    DynTerms {
        p: dv(&p),
        j: dm(&j),
        m21: dm(&m21),
        m22: dm(&m22),
        k22: dm(&k22),
        g2: dv(&g2),
        h2: dv(&h2),
        jdot_td,
    }
}

pub struct Dynamic {
    pub law: DynLaw,
}

impl Dynamic {
    pub fn new(law: &Law) -> Self {
        Dynamic {
            law: DynLaw::of(law),
        }
    }
    /// From the fixed-size inputs: converts them to heap vectors first (part of the timed
    /// work, as a general implementation would receive them).
    #[inline]
    pub fn tick(&self, c: &Case) -> Result<DynOut, &'static str> {
        let d = DynCase::of(c);
        let t = dyn_terms(&d);
        dyn_law(&self.law, &t, &d)
    }
}

// ---------------------------------------------------------------------------------------------
// interpreter
// ---------------------------------------------------------------------------------------------

/// The IR interpreter of FLEBOT II's derived model, with its buffers.
pub struct Interp {
    pub model: Model,
    pub interp: Interpreter,
    law: DynLaw,
    kinds: Vec<VarKind>,
    prog: [usize; 6],
    vars: Vec<f64>,
    scratch: Vec<f64>,
    dvars: Vec<Dual64>,
    dscratch: Vec<Dual64>,
}

const PROGS: [&str; 6] = [
    "tip_position",
    "jacobians",
    "mass_matrix",
    "stiffness",
    "gravity",
    "coriolis",
];

/// An output of a program run as a matrix (row-major in the program).
fn mat(v: flebot_codegen::interp::Value<f64>) -> DMatrix<f64> {
    DMatrix::from_row_slice(v.rows, v.cols, &v.data)
}

impl Interp {
    pub fn new(law: &Law) -> Self {
        let model = flebot_codegen::derive(&flebot::specs::flebot2(), &Default::default())
            .expect("derives");
        let interp = Interpreter::new(&model);
        let prog = PROGS.map(|n| {
            interp
                .programs
                .iter()
                .position(|p| p.name == n)
                .expect("program")
        });
        let kinds: Vec<VarKind> = model.graph.vars().iter().map(|v| v.kind.clone()).collect();
        let nv = kinds.len();
        Interp {
            model,
            interp,
            law: DynLaw::of(law),
            kinds,
            prog,
            vars: vec![0.0; nv],
            scratch: Vec::new(),
            dvars: vec![Dual64::from(0.0); nv],
            dscratch: Vec::new(),
        }
    }

    fn fill(&mut self, theta: &DVector<f64>, e: Option<&DVector<f64>>, td: &DVector<f64>) {
        for (x, k) in self.vars.iter_mut().zip(&self.kinds) {
            *x = match k {
                VarKind::Joint(i) => theta[*i],
                VarKind::Deflection(i) => e.map_or(0.0, |e| e[*i]),
                VarKind::JointRate(i) => td[*i],
                VarKind::DeflectionRate(_) | VarKind::Arg { .. } => 0.0,
                VarKind::Param(_) => f64::NAN,
            };
        }
    }

    /// Run program `k` on the current variables; its outputs (row-major).
    fn run(&mut self, k: usize) -> Vec<flebot_codegen::interp::Value<f64>> {
        let p = &self.interp.programs[self.prog[k]];
        p.run(&self.vars, &mut self.scratch).expect("no pivots");
        p.outputs_of(&self.scratch)
    }

    /// The model quantities of one tick from the interpreter.
    pub fn terms(&mut self, c: &DynCase) -> DynTerms {
        // (θ, e): p and J_θ.
        self.fill(&c.theta, Some(&c.e), &c.theta_dot);
        let p = mat(self.run(0).swap_remove(0)).column(0).into_owned();
        let j = mat(self.run(1).swap_remove(0));
        // (θ, 0, θ̇, 0): M21, M22, K22, g2, h2.
        self.fill(&c.theta, None, &c.theta_dot);
        let mut mass = self.run(2);
        let m22 = mat(mass.swap_remove(3));
        let m21 = mat(mass.swap_remove(2));
        let k22 = mat(self.run(3).swap_remove(0));
        let g2 = mat(self.run(4).swap_remove(1)).column(0).into_owned();
        let h2 = mat(self.run(5).swap_remove(1)).column(0).into_owned();
        // J̇_θ θ̇: `jacobians` on θ + ε θ̇ (e = 0).
        for (x, k) in self.dvars.iter_mut().zip(&self.kinds) {
            *x = match k {
                VarKind::Joint(i) => Dual64::new(c.theta[*i], c.theta_dot[*i]),
                _ => Dual64::from(0.0),
            };
        }
        let pj = &self.interp.programs[self.prog[1]];
        pj.run(&self.dvars, &mut self.dscratch).expect("no pivots");
        let jt = pj.outputs_of(&self.dscratch).swap_remove(0);
        let jdot = DMatrix::from_row_slice(
            jt.rows,
            jt.cols,
            &jt.data.iter().map(|d| d.eps).collect::<Vec<_>>(),
        );
        let jdot_td = jdot * &c.theta_dot;
        DynTerms {
            p,
            j,
            m21,
            m22,
            k22,
            g2,
            h2,
            jdot_td,
        }
    }

    #[inline]
    pub fn tick(&mut self, c: &Case) -> Result<DynOut, &'static str> {
        let d = DynCase::of(c);
        let t = self.terms(&d);
        dyn_law(&self.law, &t, &d)
    }
}

// ---------------------------------------------------------------------------------------------
// General counterparts of single model functions (benches/model.rs)
// ---------------------------------------------------------------------------------------------

/// The lumped masses and rotor inertias, lowered from the spec (not from the generated module).
#[derive(Clone, Debug)]
pub struct Inertia {
    pub body_mass: Vec<f64>,
    pub rotor: Vec<f64>,
}

impl Inertia {
    pub fn flebot2() -> Inertia {
        let spec = flebot::specs::flebot2();
        let mut g = flebot_codegen::Graph::new();
        let coords = flebot_codegen::lower::Coords::declare(&mut g, &spec);
        let mut env = flebot_codegen::lower::base_env(&mut g, &spec, &coords, &Default::default());
        env.bind_all(&mut g, &spec.definitions);
        let mut num = |e: &flebot_model_spec::Expr| {
            let id = env.lower(&mut g, e).expect("lowers");
            g.as_const(id).expect("a constant")
        };
        Inertia {
            body_mass: spec.bodies.iter().map(|b| num(&b.mass)).collect(),
            rotor: spec.rotors.iter().map(&mut num).collect(),
        }
    }
}

fn split_q(q: &DVector<f64>) -> (V3, V4) {
    (V3::from_fn(|i, _| q[i]), V4::from_fn(|i, _| q[NR + i]))
}

/// Central-difference Jacobian (rows: the outputs of `f`, columns: q) on `DMatrix`.
pub fn fd_jacobian(q: &DVector<f64>, f: impl Fn(&DVector<f64>) -> DVector<f64>) -> DMatrix<f64> {
    let n = q.len();
    let mut cols = Vec::with_capacity(n);
    for k in 0..n {
        let mut qp = q.clone();
        let mut qm = q.clone();
        qp[k] += FD_STEP;
        qm[k] -= FD_STEP;
        cols.push((f(&qp) - f(&qm)) / (2.0 * FD_STEP));
    }
    DMatrix::from_columns(&cols)
}

/// Positions of the bodies stacked into one vector [r_1; r_2; ...].
fn body_positions_stacked(q: &DVector<f64>) -> DVector<f64> {
    let (th, e) = split_q(q);
    let mut r = SMatrix::<f64, 3, 2>::zeros();
    gen::Model::default().body_positions(&th, &e, &mut r);
    DVector::from_column_slice(r.as_slice())
}

/// `M = Σ m_b J_bᵀ J_b + diag(I_m, 0)` with each body's Jacobian by central differences of the
/// generated `body_positions`, on `DMatrix` (7×7).
pub fn mass_matrix_general(inertia: &Inertia, theta: &V3, e: &V4) -> DMatrix<f64> {
    let q = DVector::from_iterator(NQ, theta.iter().chain(e.iter()).copied());
    let jall = fd_jacobian(&q, body_positions_stacked);
    let mut m = DMatrix::<f64>::zeros(NQ, NQ);
    for (b, mb) in inertia.body_mass.iter().enumerate() {
        let jb = jall.rows(3 * b, 3);
        m += jb.transpose() * jb * *mb;
    }
    for (i, im) in inertia.rotor.iter().enumerate() {
        m[(i, i)] += im;
    }
    m
}

/// The full mass matrix from the generated `mass_matrix`, as a `DMatrix`.
pub fn mass_full(q: &DVector<f64>) -> DMatrix<f64> {
    let (th, e) = split_q(q);
    let (mut m11, mut m12, mut m21, mut m22) =
        (M33::zeros(), M34::zeros(), M43::zeros(), M44::zeros());
    gen::Model::default().mass_matrix(&th, &e, &mut m11, &mut m12, &mut m21, &mut m22);
    let mut m = DMatrix::<f64>::zeros(NQ, NQ);
    m.view_mut((0, 0), (NR, NR)).copy_from(&m11);
    m.view_mut((0, NR), (NR, NF)).copy_from(&m12);
    m.view_mut((NR, 0), (NF, NR)).copy_from(&m21);
    m.view_mut((NR, NR), (NF, NF)).copy_from(&m22);
    m
}

/// `h = Ṁ q̇ − ½ ∂(q̇ᵀ M q̇)/∂q` with `∂M/∂q_k` by central differences of the generated
/// `mass_matrix` (14 calls), on `DMatrix`.
pub fn coriolis_general(theta: &V3, e: &V4, theta_dot: &V3, e_dot: &V4) -> DVector<f64> {
    let q = DVector::from_iterator(NQ, theta.iter().chain(e.iter()).copied());
    let qd = DVector::from_iterator(NQ, theta_dot.iter().chain(e_dot.iter()).copied());
    let mut h = DVector::<f64>::zeros(NQ);
    for k in 0..NQ {
        let mut qp = q.clone();
        let mut qm = q.clone();
        qp[k] += FD_STEP;
        qm[k] -= FD_STEP;
        let dmk = (mass_full(&qp) - mass_full(&qm)) / (2.0 * FD_STEP);
        let dmk_qd = &dmk * &qd;
        // Ṁ q̇ = Σ_k q̇_k (∂M/∂q_k) q̇ ; ∂T/∂q_k = ½ q̇ᵀ (∂M/∂q_k) q̇.
        h += &dmk_qd * qd[k];
        h[k] -= 0.5 * qd.dot(&dmk_qd);
    }
    h
}

/// `[J_θ | J_e]` by central differences of the generated `tip_position` (14 calls), on
/// `DMatrix` (3×7).
pub fn jacobians_fd(theta: &V3, e: &V4) -> DMatrix<f64> {
    let q = DVector::from_iterator(NQ, theta.iter().chain(e.iter()).copied());
    fd_jacobian(&q, |q| {
        let (th, e) = split_q(q);
        let mut p = V3::zeros();
        gen::Model::default().tip_position(&th, &e, &mut p);
        DVector::from_column_slice(p.as_slice())
    })
}

/// `M21(θ, 0)`, `M22(θ, 0)` from the generated `mass_matrix`.
#[inline]
pub fn m21_m22_0(theta: &V3) -> (M43, M44) {
    let z4 = V4::zeros();
    let (mut m11, mut m12, mut m21, mut m22) =
        (M33::zeros(), M34::zeros(), M43::zeros(), M44::zeros());
    gen::Model::default().mass_matrix(theta, &z4, &mut m11, &mut m12, &mut m21, &mut m22);
    (m21, m22)
}

/// `R = M21⁺ M22` at (θ, 0): M21, M22 from the generated `mass_matrix`, M21⁺ by SVD on
/// `DMatrix`.
pub fn r_matrix_svd_dynamic(theta: &V3) -> Result<DMatrix<f64>, &'static str> {
    let (m21, m22) = m21_m22_0(theta);
    Ok(dm(&m21).pseudo_inverse(PINV_EPS)? * dm(&m22))
}

/// The same on fixed-size types.
#[inline]
pub fn r_matrix_svd_static(theta: &V3) -> Result<M34, &'static str> {
    let (m21, m22) = m21_m22_0(theta);
    Ok(m21.pseudo_inverse(PINV_EPS)? * m22)
}

/// K1, K2 of eq (46) on `DMatrix` from M22(θ, 0) and K22(θ, 0) of the generated functions.
pub fn gains_general(law: &DynLaw, theta: &V3) -> (DMatrix<f64>, DMatrix<f64>) {
    let (_, m22) = m21_m22_0(theta);
    let (mut k22, mut k22t) = (M44::zeros(), M44::zeros());
    gen::Model::default().stiffness(theta, &V4::zeros(), &mut k22, &mut k22t);
    let (m22, k22) = (dm(&m22), dm(&k22));
    let k1 = &law.d1 * &m22 - k22;
    let k2 = &law.d2 * &m22;
    (k1, k2)
}
