//! Helpers of the controller tests (`tests/control/controller_tick.rs`): a reference implementation of one
//! controller tick written directly from eq (13), (18), (46)-(48) on nalgebra `DMatrix`es,
//! with every model quantity from the interpreter's NON-fused programs (`tip_position`,
//! `jacobians`, `mass_matrix`, `stiffness`, `gravity`, `coriolis`, never `control_terms`),
//! `J̇_θ θ̇` by dual numbers, `J_θ⁻¹` by `try_inverse`, `M21⁺` by SVD; strategies of inputs;
//! conversions to the runtime's fixed-size types; and a recorder of the worst errors.
//!
//! Shares no code with `flebot_runtime::controller` and no generated function.
//!
//! This file is long: one oracle: a controller tick from the paper's equations on `DMatrix`es,
//! with the interpreter's programs it reads and the strategies of its inputs.
#![allow(dead_code)]

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::sync::OnceLock;

use flebot_codegen::interp::var_values;
use flebot_codegen::{Interpreter, Model};
use flebot_model_spec::Spec;
use flebot_runtime::controller::{
    eq46_coefficients, Ebar, GainLaw, Law, Measurement, Reference, Settings, SingularityPolicy,
    SlowAcceleration, State,
};
use nalgebra::{DMatrix, DVector, SMatrix, SVector};
use num_dual::Dual64;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestError, TestRunner};

/// Cases per property (the brief asks for at least 256).
pub const CASES: u32 = 256;

// ---------------------------------------------------------------------------------------------
// The model through the interpreter
// ---------------------------------------------------------------------------------------------

/// A spec, its derived model and the interpreter of its programs, plus the constants the
/// control law reads, lowered from the spec itself (not from the generated module).
pub struct Arm {
    pub spec: Spec,
    pub model: Model,
    pub interp: Interpreter,
    pub n_r: usize,
    pub n_f: usize,
    /// Ω of eq (11), lowered from `[actuators] omega`.
    pub omega: DVector<f64>,
    /// The scale factor k of eq (14).
    pub k: f64,
}

pub fn flebot2() -> &'static Arm {
    static A: OnceLock<Arm> = OnceLock::new();
    A.get_or_init(|| Arm::new(flebot::specs::flebot2()))
}

pub fn planar2() -> &'static Arm {
    static A: OnceLock<Arm> = OnceLock::new();
    A.get_or_init(|| Arm::new(flebot::specs::planar2()))
}

/// Outputs of one program by name, as matrices.
pub type Outs = BTreeMap<String, DMatrix<f64>>;

impl Arm {
    fn new(spec: Spec) -> Arm {
        let model = flebot_codegen::derive(&spec, &Default::default()).expect("spec derives");
        let interp = Interpreter::new(&model);
        let omega = {
            let mut g = flebot_codegen::Graph::new();
            let coords = flebot_codegen::lower::Coords::declare(&mut g, &spec);
            let mut env =
                flebot_codegen::lower::base_env(&mut g, &spec, &coords, &Default::default());
            env.bind_all(&mut g, &spec.definitions);
            let a = spec.actuators.as_ref().expect("the spec has actuators");
            DVector::from_iterator(
                a.omega.len(),
                a.omega.iter().map(|e| {
                    let id = env.lower(&mut g, e).expect("omega lowers");
                    g.as_const(id).expect("omega is a constant")
                }),
            )
        };
        let k = model.graph.as_const(model.k).expect("k is a constant");
        Arm {
            n_r: model.n_r,
            n_f: model.n_f,
            spec,
            model,
            interp,
            omega,
            k,
        }
    }

    /// Evaluate a program (on f64) at (θ, e, θ̇, ė).
    pub fn eval(
        &self,
        prog: &str,
        theta: &[f64],
        e: &[f64],
        theta_dot: &[f64],
        e_dot: &[f64],
    ) -> Result<Outs, String> {
        let vars = var_values(&self.model, theta, e, theta_dot, e_dot, &|_| None);
        let p = self
            .interp
            .program(prog)
            .unwrap_or_else(|| panic!("no program {prog}"));
        p.eval::<f64>(&vars).map_err(|e| e.to_string()).map(|vals| {
            vals.into_iter()
                .map(|v| (v.name, DMatrix::from_row_slice(v.rows, v.cols, &v.data)))
                .collect()
        })
    }

    /// A program at (θ, e) with zero rates (panics if a pivot fails).
    pub fn at(&self, prog: &str, theta: &[f64], e: &[f64]) -> Outs {
        let zr = vec![0.0; self.n_r];
        let zf = vec![0.0; self.n_f];
        self.eval(prog, theta, e, &zr, &zf)
            .unwrap_or_else(|err| panic!("{prog} at {theta:?}, {e:?}: {err}"))
    }

    /// A program at (θ, 0).
    pub fn at0(&self, prog: &str, theta: &[f64]) -> Outs {
        self.at(prog, theta, &vec![0.0; self.n_f])
    }

    pub fn tip(&self, theta: &[f64], e: &[f64]) -> DVector<f64> {
        self.at("tip_position", theta, e)["p"]
            .column(0)
            .into_owned()
    }

    pub fn j_theta(&self, theta: &[f64], e: &[f64]) -> DMatrix<f64> {
        self.at("jacobians", theta, e)["J_theta"].clone()
    }

    /// `J̇_θ(θ, 0) θ̇`: the `jacobians` program on dual numbers θ + ε θ̇ (e = 0), times θ̇.
    pub fn jdot_theta_dot(&self, theta: &[f64], theta_dot: &[f64]) -> DVector<f64> {
        let th: Vec<Dual64> = theta
            .iter()
            .zip(theta_dot)
            .map(|(a, b)| Dual64::new(*a, *b))
            .collect();
        let c = |n: usize| vec![Dual64::from(0.0); n];
        let vars = var_values(
            &self.model,
            &th,
            &c(self.n_f),
            &c(self.n_r),
            &c(self.n_f),
            &|_| None,
        );
        let outs = self
            .interp
            .program("jacobians")
            .expect("jacobians")
            .eval::<Dual64>(&vars)
            .expect("jacobians has no pivots");
        let jt = outs.iter().find(|v| v.name == "J_theta").expect("J_theta");
        let jdot = DMatrix::from_row_slice(
            jt.rows,
            jt.cols,
            &jt.data.iter().map(|d| d.eps).collect::<Vec<_>>(),
        );
        jdot * DVector::from_column_slice(theta_dot)
    }
}

// ---------------------------------------------------------------------------------------------
// The reference tick
// ---------------------------------------------------------------------------------------------

/// The inputs of one tick and the prior integrator state, as plain vectors.
#[derive(Clone, Debug, PartialEq)]
pub struct Inputs {
    pub theta: Vec<f64>,
    pub e: Vec<f64>,
    pub theta_dot: Vec<f64>,
    pub p_d: Vec<f64>,
    pub p_d_dot: Vec<f64>,
    pub p_d_ddot: Vec<f64>,
    pub z: Vec<f64>,
    pub chi1: Vec<f64>,
}

/// The settings the reference reads (plain numbers: no runtime type in the computation).
#[derive(Clone, Debug)]
pub struct RefSettings {
    pub ts: f64,
    /// [a, b]: the pair a ± b j, per deflection.
    pub poles: Vec<[f64; 2]>,
    pub kp: DMatrix<f64>,
    pub ki: DMatrix<f64>,
    /// ē of eq (18) (true) or gravity only (false).
    pub eq18: bool,
    /// θ̈̄ of eq (18): the PI law's commanded acceleration (true) or the desired path's (false).
    pub commanded: bool,
    /// K̃22 = K22/k in eq (46) (true) or K22 (false).
    pub paper: bool,
    pub vibration: bool,
    pub voltage_limit: f64,
    pub threshold: f64,
    /// Damped least squares below the threshold (None: an error).
    pub damping: Option<f64>,
    /// The integrator bound, V (step 6 of the controller's module doc).
    pub integrator_limit: f64,
}

impl RefSettings {
    /// Read the numbers of validated runtime settings.
    pub fn of<const NR: usize, const NF: usize>(s: &Settings<NR, NF>) -> RefSettings {
        let (poles, ebar, paper, vibration) = match s.law {
            Law::Paper(p) => (p.poles.to_vec(), p.ebar, p.gains == GainLaw::Paper, true),
            Law::Pi => (vec![[0.0; 2]; NF], Ebar::default(), false, false),
            Law::Full(_) | Law::Observed(_) => panic!("the reference tick states the paper's law"),
        };
        RefSettings {
            ts: s.ts,
            poles,
            kp: DMatrix::from_iterator(NR, NR, s.kp.iter().copied()),
            ki: DMatrix::from_iterator(NR, NR, s.ki.iter().copied()),
            eq18: matches!(ebar, Ebar::Eq18(_)),
            commanded: ebar == Ebar::Eq18(SlowAcceleration::Commanded),
            paper,
            vibration,
            voltage_limit: s.voltage_limit,
            threshold: s.singularity_threshold,
            damping: match s.singularity {
                SingularityPolicy::Error => None,
                SingularityPolicy::DampedLeastSquares { damping } => Some(damping),
            },
            integrator_limit: s.integrator_limit,
        }
    }
}

/// What the reference computes for one tick.
#[derive(Clone, Debug)]
pub struct RefTick {
    pub p: DVector<f64>,
    /// σ̂ = 1/‖J_θ⁻¹‖_F (0 when J_θ has no inverse).
    pub sigma: f64,
    pub damped: bool,
    pub u: DVector<f64>,
    pub v_refg: DVector<f64>,
    pub v_reff: DVector<f64>,
    pub v_ref: DVector<f64>,
    pub saturated: bool,
    /// The smallest singular value of J_θ, by SVD.
    pub sigma_min: f64,
    /// Sizes of the terms v_reff and ē are made of (componentwise bounds, ∞-norm):
    /// `|Ω| |M21⁺| (|K1| |χ1| + |K2| (|e| + |ē|))` and `|K22⁻¹| (|g2| + |M21| |θ̈̄| + |h2|)`.
    /// A relative error against them is immune to cancellation among the terms.
    pub v_reff_terms: f64,
    pub e_bar_terms: f64,
    pub e_bar: DVector<f64>,
    pub chi2: DVector<f64>,
    pub k1: DMatrix<f64>,
    pub k2: DMatrix<f64>,
    /// The integrator state after the tick.
    pub z: DVector<f64>,
    pub chi1: DVector<f64>,
}

#[derive(Clone, Debug)]
pub enum RefOutcome {
    Ok(Box<RefTick>),
    NearSingular { sigma: f64 },
}

/// `Jᵀ (J Jᵀ + λ² I)⁻¹ y` by an LU solve.
pub fn dls(j: &DMatrix<f64>, lambda: f64, y: &DVector<f64>) -> DVector<f64> {
    let n = j.nrows();
    let a = j * j.transpose() + DMatrix::<f64>::identity(n, n) * (lambda * lambda);
    j.transpose() * a.lu().solve(y).expect("J Jᵀ + λ² I is invertible")
}

/// M21⁺ by SVD.
pub fn pinv(m: &DMatrix<f64>) -> DMatrix<f64> {
    let smax = m.singular_values().max();
    m.clone()
        .pseudo_inverse(1e-13 * smax)
        .expect("SVD pseudo-inverse")
}

/// K1, K2 of eq (46): `K1 = diag(c1) M22 − K22` (or `− K22/k`), `K2 = diag(c2) M22`, with
/// the coefficients of [`eq46_coefficients`] (`c1 = (1 − λ1)(1 − λ2)/Ts²`,
/// `c2 = (2 − λ1 − λ2)/Ts`, λ1,2 = a_i ± j b_i), as dense matrix products.
pub fn gains_eq46(
    m22: &DMatrix<f64>,
    stiff: &DMatrix<f64>,
    poles: &[[f64; 2]],
    ts: f64,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = m22.nrows();
    let c: Vec<(f64, f64)> = poles.iter().map(|p| eq46_coefficients(*p, ts)).collect();
    let c1 = DMatrix::from_diagonal(&DVector::from_iterator(n, c.iter().map(|c| c.0)));
    let c2 = DMatrix::from_diagonal(&DVector::from_iterator(n, c.iter().map(|c| c.1)));
    (&c1 * m22 - stiff, &c2 * m22)
}

/// The model quantities one reference tick reads: p and J_θ at (θ, e); the fast-subsystem
/// terms at e = 0, ė = 0.
struct RefTerms {
    p: DVector<f64>,
    j: DMatrix<f64>,
    m21: DMatrix<f64>,
    m22: DMatrix<f64>,
    k22: DMatrix<f64>,
    g2: DVector<f64>,
    h2: DVector<f64>,
    jdot_td: DVector<f64>,
}

/// J_θ⁻¹ y by LU where J_θ is regular, else the damped least-squares step.
fn ref_solve(j: &DMatrix<f64>, regular: bool, s: &RefSettings, y: &DVector<f64>) -> DVector<f64> {
    if regular {
        j.clone().lu().solve(y).expect("J_theta is regular")
    } else {
        dls(j, s.damping.expect("damped"), y)
    }
}

/// What the vibration law of the reference computes (zeros and χ1 held when it is off).
struct RefVibration {
    v_reff: DVector<f64>,
    e_bar: DVector<f64>,
    chi2: DVector<f64>,
    v_reff_terms: f64,
    e_bar_terms: f64,
    chi1_map: DMatrix<f64>,
    chi1_next: DVector<f64>,
}

impl Arm {
    fn ref_terms(&self, x: &Inputs) -> RefTerms {
        let zf = vec![0.0; self.n_f];
        let th = &x.theta;
        let mass = self.at0("mass_matrix", th);
        RefTerms {
            p: self.tip(th, &x.e),
            j: self.j_theta(th, &x.e),
            m21: mass["M21"].clone(),
            m22: mass["M22"].clone(),
            k22: self.at0("stiffness", th)["K22"].clone(),
            g2: self.at0("gravity", th)["g2"].column(0).into_owned(),
            h2: self
                .eval("coriolis", th, &zf, &x.theta_dot, &zf)
                .expect("coriolis")["h2"]
                .column(0)
                .into_owned(),
            jdot_td: self.jdot_theta_dot(th, &x.theta_dot),
        }
    }

    /// Vibration, eq (18), (46)-(48).
    #[allow(clippy::too_many_arguments)]
    fn ref_vibration(
        &self,
        s: &RefSettings,
        x: &Inputs,
        t: &RefTerms,
        err: &DVector<f64>,
        regular: bool,
        (k1, k2): (&DMatrix<f64>, &DMatrix<f64>),
        omega: &DMatrix<f64>,
    ) -> RefVibration {
        let (nr, nf) = (self.n_r, self.n_f);
        let v = |a: &[f64]| DVector::from_column_slice(a);
        let chi1 = v(&x.chi1);
        if !s.vibration {
            return RefVibration {
                v_reff: DVector::zeros(nr),
                e_bar: DVector::zeros(nf),
                chi2: DVector::zeros(nf),
                v_reff_terms: 0.0,
                e_bar_terms: 0.0,
                chi1_map: DMatrix::zeros(nr, nf),
                chi1_next: chi1,
            };
        }
        let mut load = t.g2.clone();
        let mut load_terms = t.g2.abs();
        if s.eq18 {
            // θ̈̄ = J⁻¹(ẏ − J̇θ̇): ẏ = p̈_d (desired), or the derivative of eq (13)'s
            // bracket with ṗ ≈ J_θ θ̇ (commanded).
            let mut y = v(&x.p_d_ddot) - &t.jdot_td;
            if s.commanded {
                y += &s.kp * (v(&x.p_d_dot) - &t.j * v(&x.theta_dot)) + &s.ki * err;
            }
            let qdd = ref_solve(&t.j, regular, s, &y);
            load_terms += t.m21.abs() * qdd.abs() + t.h2.abs();
            load += &t.m21 * qdd + &t.h2;
        }
        let e_bar = -t.k22.clone().lu().solve(&load).expect("K22 is regular");
        let k22_inv = t.k22.clone().try_inverse().expect("K22 is regular");
        let chi2 = v(&x.e) - &e_bar;
        let m21_pinv = pinv(&t.m21);
        let chi2_terms = v(&x.e).abs() + e_bar.abs();
        RefVibration {
            v_reff: omega * &m21_pinv * (k1 * &chi1 + k2 * &chi2),
            v_reff_terms: (omega.abs()
                * m21_pinv.abs()
                * (k1.abs() * chi1.abs() + k2.abs() * chi2_terms))
                .amax(),
            e_bar_terms: (k22_inv.abs() * load_terms).amax(),
            chi1_map: omega * &m21_pinv * k1,
            chi1_next: &chi1 + &chi2 * s.ts,
            e_bar,
            chi2,
        }
    }

    /// One tick of the composite controller, written from the paper.
    pub fn reference_tick(&self, s: &RefSettings, x: &Inputs) -> RefOutcome {
        let v = |a: &[f64]| DVector::from_column_slice(a);
        let t = self.ref_terms(x);
        let j = &t.j;

        // Gross motion, eq (13).
        let err = v(&x.p_d) - &t.p;
        let z = v(&x.z);
        let u = v(&x.p_d_dot) + &s.kp * &err + &s.ki * &z;
        let jinv = j.clone().try_inverse();
        let sigma = match &jinv {
            Some(ji) => {
                let n = ji.norm();
                if n.is_finite() && n > 0.0 {
                    1.0 / n
                } else {
                    0.0
                }
            }
            None => 0.0,
        };
        let regular = jinv.is_some() && sigma >= s.threshold;
        if !regular && s.damping.is_none() {
            return RefOutcome::NearSingular { sigma };
        }
        let omega = DMatrix::from_diagonal(&self.omega);
        let qd_cmd = if regular {
            jinv.as_ref().expect("regular") * &u
        } else {
            dls(j, s.damping.expect("damped"), &u)
        };
        let v_refg = &omega * qd_cmd;
        let stiff = if s.paper {
            &t.k22 / self.k
        } else {
            t.k22.clone()
        };
        let (k1, k2) = gains_eq46(&t.m22, &stiff, &s.poles, s.ts);
        let vib = self.ref_vibration(s, x, &t, &err, regular, (&k1, &k2), &omega);

        let mut v_ref = &v_refg + &vib.v_reff;
        let mut saturated = false;
        for c in v_ref.iter_mut() {
            if c.abs() > s.voltage_limit {
                *c = s.voltage_limit.copysign(*c);
                saturated = true;
            }
        }
        let (z_next, chi1_next) = if saturated {
            (z, v(&x.chi1))
        } else {
            (&z + &err * s.ts, vib.chi1_next.clone())
        };
        // Step 6: each integral term stands for at most `integrator_limit` per joint at this
        // configuration, `|Ω J_θ⁻¹ K_I z|_∞` and `|Ω M21⁺ K1 χ1|_∞`; beyond it the state is
        // scaled back along its direction.
        let bound = |x: DVector<f64>, volts: f64| {
            if volts <= s.integrator_limit {
                x
            } else {
                x * (s.integrator_limit / volts)
            }
        };
        let z_volts = (&omega * ref_solve(j, regular, s, &(&s.ki * &z_next))).amax();
        let chi_volts = (&vib.chi1_map * &chi1_next).amax();
        RefOutcome::Ok(Box::new(RefTick {
            sigma,
            damped: !regular,
            u,
            v_refg,
            v_ref,
            saturated,
            sigma_min: j.singular_values().min(),
            v_reff_terms: vib.v_reff_terms,
            e_bar_terms: vib.e_bar_terms,
            z: bound(z_next, z_volts),
            chi1: bound(chi1_next, chi_volts),
            p: t.p,
            v_reff: vib.v_reff,
            e_bar: vib.e_bar,
            chi2: vib.chi2,
            k1,
            k2,
        }))
    }
}

// ---------------------------------------------------------------------------------------------
// Inputs: strategies and conversions
// ---------------------------------------------------------------------------------------------

/// A box of states and references.
#[derive(Clone, Debug)]
pub struct Region {
    pub theta: Vec<(f64, f64)>,
    pub e_max: f64,
    pub theta_dot_max: f64,
    /// |p_d − p|_∞ bound (so that |p_d − p| ≤ 5 cm).
    pub dp_max: f64,
    pub p_dot_max: f64,
    pub p_ddot_max: f64,
    pub z_max: f64,
    pub chi1_max: f64,
}

/// The FLEBOT II working region of experiments/flebot2-trials.toml (θ1 ∈ [-1, 1],
/// θ2 ∈ [0.9, 1.45], θ3 ∈ [-1.5, -0.5], |e| ≤ 0.02), |θ̇| ≤ 2, p_d within 5 cm of p.
pub fn flebot2_region() -> Region {
    let region = &flebot::simulate::flebot2().experiment.region;
    Region {
        theta: region.theta.clone(),
        e_max: region.e_max,
        theta_dot_max: 2.0,
        dp_max: 0.05 / 3f64.sqrt(),
        p_dot_max: 0.5,
        p_ddot_max: 2.0,
        z_max: 0.05,
        chi1_max: 0.01,
    }
}

/// planar2: the elbow q2 away from 0 and π (det J_θ = L1 L2 sin q2).
pub fn planar2_region() -> Region {
    Region {
        theta: vec![(-1.0, 1.0), (0.5, 2.6)],
        dp_max: 0.05 / 2f64.sqrt(),
        ..flebot2_region()
    }
}

fn sym(m: f64, n: usize) -> proptest::collection::VecStrategy<std::ops::RangeInclusive<f64>> {
    proptest::collection::vec(-m..=m, n)
}

/// Random inputs of a region: p_d = p(θ, e) + a random offset.
pub fn inputs(arm: &'static Arm, r: &Region) -> impl Strategy<Value = Inputs> {
    let (nr, nf) = (arm.n_r, arm.n_f);
    let theta: Vec<_> = r.theta.iter().map(|&(a, b)| a..=b).collect();
    (
        theta,
        sym(r.e_max, nf),
        sym(r.theta_dot_max, nr),
        sym(r.dp_max, nr),
        sym(r.p_dot_max, nr),
        sym(r.p_ddot_max, nr),
        sym(r.z_max, nr),
        sym(r.chi1_max, nf),
    )
        .prop_map(
            move |(theta, e, theta_dot, dp, p_d_dot, p_d_ddot, z, chi1)| {
                let p = arm.tip(&theta, &e);
                let p_d = p.iter().zip(&dp).map(|(a, b)| a + b).collect();
                Inputs {
                    theta,
                    e,
                    theta_dot,
                    p_d,
                    p_d_dot,
                    p_d_ddot,
                    z,
                    chi1,
                }
            },
        )
}

pub fn sv<const N: usize>(x: &[f64]) -> SVector<f64, N> {
    SVector::<f64, N>::from_column_slice(x)
}

pub fn to_d<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_iterator(R, C, m.iter().copied())
}

pub fn to_dv<const N: usize>(m: &SVector<f64, N>) -> DVector<f64> {
    DVector::from_iterator(N, m.iter().copied())
}

impl Inputs {
    pub fn measurement<const NR: usize, const NF: usize>(&self) -> Measurement<NR, NF> {
        Measurement {
            theta: sv(&self.theta),
            e: sv(&self.e),
            theta_dot: sv(&self.theta_dot),
        }
    }
    pub fn reference<const NR: usize>(&self) -> Reference<NR> {
        Reference {
            p: sv(&self.p_d),
            p_dot: sv(&self.p_d_dot),
            p_ddot: sv(&self.p_d_ddot),
        }
    }
    pub fn state<const NR: usize, const NF: usize>(&self) -> State<NR, NF> {
        State {
            z: sv(&self.z),
            chi1: sv(&self.chi1),
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Errors and the runner
// ---------------------------------------------------------------------------------------------

/// max|a − b| / scale (0 when a == b exactly; infinite when a is not finite).
pub fn err_over(a: &DMatrix<f64>, b: &DMatrix<f64>, scale: f64) -> f64 {
    assert_eq!(a.shape(), b.shape(), "shapes differ");
    if a.iter().any(|x| !x.is_finite()) {
        return f64::INFINITY;
    }
    let d = a
        .iter()
        .zip(b.iter())
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    if d == 0.0 {
        0.0
    } else {
        d / scale
    }
}

/// The largest absolute entry.
pub fn inf_norm(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

/// Records the worst value of each named check over a property's cases.
#[derive(Default)]
pub struct Worst(RefCell<BTreeMap<String, f64>>);

impl Worst {
    pub fn record(&self, what: &str, err: f64) {
        let mut m = self.0.borrow_mut();
        let e = m.entry(what.to_string()).or_insert(0.0);
        if err > *e || err.is_nan() {
            *e = err;
        }
    }

    /// |a − b|_∞ ≤ tol · scale; records the error.
    pub fn close_scaled(
        &self,
        what: &str,
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        scale: f64,
        tol: f64,
    ) -> Result<(), TestCaseError> {
        if a.shape() != b.shape() {
            return Err(TestCaseError::fail(format!(
                "{what}: shapes {:?} and {:?} differ",
                a.shape(),
                b.shape()
            )));
        }
        let err = err_over(a, b, scale);
        self.record(what, err);
        if !(err <= tol) {
            return Err(TestCaseError::fail(format!(
                "{what}: relative error {err:e} > {tol:e} (scale {scale:e})\n got {a}\n want {b}"
            )));
        }
        Ok(())
    }

    /// Relative to the reference's own size: |a − b|_∞ ≤ tol · |b|_∞.
    pub fn close(
        &self,
        what: &str,
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        tol: f64,
    ) -> Result<(), TestCaseError> {
        self.close_scaled(what, a, b, inf_norm(b), tol)
    }

    pub fn get(&self, what: &str) -> Option<f64> {
        self.0.borrow().get(what).copied()
    }

    pub fn print(&self, test: &str) {
        for (k, v) in self.0.borrow().iter() {
            println!("[{test}] worst {k}: {v:.3e}");
        }
    }
}

/// Run a property over `CASES` cases, print the worst values, panic with the minimal failing
/// input when it fails.
pub fn check<S: Strategy>(
    test: &str,
    strategy: S,
    body: impl Fn(&Worst, S::Value) -> Result<(), TestCaseError>,
) -> Worst
where
    S::Value: std::fmt::Debug,
{
    let config = Config {
        cases: CASES,
        failure_persistence: None,
        ..Config::with_cases(CASES)
    };
    let mut runner = TestRunner::new(config);
    let worst = Worst::default();
    let result = runner.run(&strategy, |v| body(&worst, v));
    worst.print(test);
    match result {
        Ok(()) => worst,
        Err(TestError::Fail(why, input)) => {
            panic!("{test} failed: {why}\nminimal failing input: {input:#?}")
        }
        Err(TestError::Abort(why)) => panic!("{test} aborted: {why}"),
    }
}
