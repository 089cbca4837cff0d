//! Shared strategies and helpers of the property tests: the working regions, the derived
//! models and their interpreters, every generated function evaluated into `DMatrix`es, dual-
//! number evaluations of the interpreter programs, relative-error checks, and a runner that
//! records the worst error of every check (printed with `--nocapture`).
//!
//! This file is long: the harness the model tests share: working regions, derived models and
//! interpreters, dual numbers and the error recorder.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::sync::OnceLock;

use flebot_codegen::interp::{var_values_with, Value};
use flebot_codegen::{Interpreter, Model, Program, Real};
use flebot_model_spec::Spec;
use nalgebra::{DMatrix, SMatrix, SVector};
use num_dual::{Dual64, HyperDual64};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestError, TestRunner};

/// Cases per property (the brief asks for at least 256).
pub const CASES: u32 = 256;

// ---------------------------------------------------------------------------------------------
// Working regions
// ---------------------------------------------------------------------------------------------

/// A box of configurations and rates.
#[derive(Clone, Debug)]
pub struct Region {
    pub theta: Vec<(f64, f64)>,
    /// |e_i| <= e_max, m.
    pub e_max: f64,
    pub n_f: usize,
    /// |theta_dot_i| <= theta_dot_max, rad/s.
    pub theta_dot_max: f64,
    /// |e_dot_i| <= e_dot_max, m/s.
    pub e_dot_max: f64,
}

/// FLEBOT II. The brief's box was theta2 in [0.5, 1.3], theta3 in [-1.8, -0.5]; its corner
/// (0.5, -1.8) is singular: det J_theta = r * L2 * L3 * sin(theta3) with the in-plane reach
/// r = L2 sin(theta2) + L3 sin(theta2 + theta3) (the tip's distance from the axis of joint 1),
/// and r = -0.18 m there (r = 0 runs through the box). So theta2 starts at 0.9 (and goes to
/// 1.45, which the paper's trajectory reaches, about 1.43) and theta3 stops at -1.5: then
/// r >= 0.14 m (at e = 0) and |sin theta3| >= 0.48 everywhere, and over the whole box, e
/// included, sigma_min(J_theta) >= 0.088 m/rad with a condition number <= 11.5 (checked by
/// `working_region_is_well_conditioned`; the proposed box reaches sigma_min = 0).
pub fn flebot2_region() -> Region {
    let region = &flebot2_experiment().region;
    Region {
        theta: region.theta.clone(),
        e_max: region.e_max,
        n_f: 4,
        theta_dot_max: 2.0,
        e_dot_max: 0.2,
    }
}

/// The FLEBOT II trials (experiments/flebot2-trials.toml, loaded once): the working region,
/// the start point and the path the tests use.
pub fn flebot2_experiment() -> &'static flebot_model_spec::experiment::Experiment {
    &flebot::simulate::flebot2().experiment
}

/// The box the brief proposed for FLEBOT II (for the region check only).
pub fn flebot2_region_proposed() -> Region {
    Region {
        theta: vec![(-1.0, 1.0), (0.5, 1.3), (-1.8, -0.5)],
        ..flebot2_region()
    }
}

/// planar2: q1 anywhere in [-1, 1], the elbow q2 away from 0 and pi (det J_theta = L1 L2 sin q2).
pub fn planar2_region() -> Region {
    Region {
        theta: vec![(-1.0, 1.0), (0.5, 2.6)],
        e_max: 0.02,
        n_f: 1,
        theta_dot_max: 2.0,
        e_dot_max: 0.2,
    }
}

/// A state (radians, metres, SI).
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    pub theta: Vec<f64>,
    pub e: Vec<f64>,
    pub theta_dot: Vec<f64>,
    pub e_dot: Vec<f64>,
}

impl State {
    /// q = [theta | e]
    pub fn q(&self) -> Vec<f64> {
        self.theta.iter().chain(&self.e).copied().collect()
    }
    pub fn q_dot(&self) -> Vec<f64> {
        self.theta_dot.iter().chain(&self.e_dot).copied().collect()
    }
    /// The same configuration with e = 0 and no rates.
    pub fn rigid(&self) -> State {
        State {
            theta: self.theta.clone(),
            e: vec![0.0; self.e.len()],
            theta_dot: vec![0.0; self.theta.len()],
            e_dot: vec![0.0; self.e.len()],
        }
    }
}

fn sym(m: f64) -> impl Strategy<Value = f64> + Clone {
    -m..=m
}

/// Any state of a region.
pub fn state(r: &Region) -> impl Strategy<Value = State> {
    let theta: Vec<_> = r.theta.iter().map(|&(a, b)| a..=b).collect();
    let n_r = r.theta.len();
    (
        theta,
        proptest::collection::vec(sym(r.e_max), r.n_f),
        proptest::collection::vec(sym(r.theta_dot_max), n_r),
        proptest::collection::vec(sym(r.e_dot_max), r.n_f),
    )
        .prop_map(|(theta, e, theta_dot, e_dot)| State {
            theta,
            e,
            theta_dot,
            e_dot,
        })
}

/// Configurations of a region with e = 0 and no rates (for the quantities at (theta, 0)).
pub fn rigid_state(r: &Region) -> impl Strategy<Value = State> {
    state(r).prop_map(|s| s.rigid())
}

/// A grid of `n` points per joint over the region (e = 0, no rates).
pub fn grid(r: &Region, n: usize) -> Vec<State> {
    let axes: Vec<Vec<f64>> = r
        .theta
        .iter()
        .map(|&(a, b)| {
            (0..n)
                .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
                .collect()
        })
        .collect();
    let mut out: Vec<Vec<f64>> = vec![vec![]];
    for ax in &axes {
        out = out
            .iter()
            .flat_map(|p| {
                ax.iter().map(move |x| {
                    let mut p = p.clone();
                    p.push(*x);
                    p
                })
            })
            .collect();
    }
    out.into_iter()
        .map(|theta| State {
            e: vec![0.0; r.n_f],
            theta_dot: vec![0.0; theta.len()],
            e_dot: vec![0.0; r.n_f],
            theta,
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Models
// ---------------------------------------------------------------------------------------------

/// Outputs of every function: function name -> (output name -> matrix) or the error text.
pub type Outputs = BTreeMap<String, Result<BTreeMap<String, DMatrix<f64>>, String>>;

/// A spec, its derived model, the interpreter, and its generated module.
pub struct Ctx {
    pub spec: Spec,
    pub model: Model,
    pub interp: Interpreter,
    generated: fn(&State) -> Outputs,
    /// Names of the generated functions (the module's OP_COUNTS).
    pub generated_names: Vec<&'static str>,
    pub n_r: usize,
    pub n_f: usize,
}

pub fn flebot2() -> &'static Ctx {
    static C: OnceLock<Ctx> = OnceLock::new();
    C.get_or_init(|| {
        Ctx::new(
            flebot::specs::flebot2(),
            gen_flebot2,
            // `set_params` is the once-per-parameter-set work, not a function with outputs
            // (`models/tests/runtime/runtime_params.rs` covers it).
            flebot_models::flebot2::OP_COUNTS
                .iter()
                .map(|(n, _)| *n)
                .filter(|n| *n != "set_params")
                .collect(),
        )
    })
}

pub fn flebot2_chain() -> &'static Ctx {
    static C: OnceLock<Ctx> = OnceLock::new();
    C.get_or_init(|| {
        Ctx::new(
            flebot::specs::flebot2_chain(),
            gen_flebot2_chain,
            flebot_models::flebot2_chain::OP_COUNTS
                .iter()
                .map(|(n, _)| *n)
                .filter(|n| *n != "set_params")
                .collect(),
        )
    })
}

pub fn arm6() -> &'static Ctx {
    static C: OnceLock<Ctx> = OnceLock::new();
    C.get_or_init(|| {
        Ctx::new(
            flebot::specs::arm6(),
            gen_arm6,
            flebot_models::arm6::OP_COUNTS
                .iter()
                .map(|(n, _)| *n)
                .collect(),
        )
    })
}

/// The UR5 with its forearm flexible, a pose task (its module keeps the last link's mass at
/// run time, at its default here; the interpreter's model has it folded).
pub fn ur5_flex() -> &'static Ctx {
    static C: OnceLock<Ctx> = OnceLock::new();
    C.get_or_init(|| {
        Ctx::new(
            flebot::specs::ur5_flex(),
            gen_ur5_flex,
            flebot_models::ur5_flex::OP_COUNTS
                .iter()
                .map(|(n, _)| *n)
                .filter(|n| *n != "set_params")
                .collect(),
        )
    })
}

/// The flexible UR5: its pose experiment's working region.
pub fn ur5_flex_region() -> Region {
    experiment_region("ur5-flex-pose.toml", 2)
}

pub fn arm3_flex() -> &'static Ctx {
    static C: OnceLock<Ctx> = OnceLock::new();
    C.get_or_init(|| {
        Ctx::new(
            flebot::specs::arm3_flex(),
            gen_arm3_flex,
            flebot_models::arm3_flex::OP_COUNTS
                .iter()
                .map(|(n, _)| *n)
                .collect(),
        )
    })
}

/// The imported 3-joint arm with a flexible link: its experiment's working region.
pub fn arm3_flex_region() -> Region {
    experiment_region("arm3-flex-trials.toml", 2)
}

/// The working region of the shipped experiment `experiments/FILE` (its `[region]`), rates
/// up to 2 rad/s and 0.2 m/s, for an arm of `n_f` deflections.
fn experiment_region(file: &str, n_f: usize) -> Region {
    let path = format!("{}/experiments/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let exp = flebot_model_spec::experiment::load(file, &text).unwrap();
    Region {
        theta: exp.region.theta.clone(),
        e_max: exp.region.e_max,
        n_f,
        theta_dot_max: 2.0,
        e_dot_max: 0.2,
    }
}

/// The 6-joint arm: within its URDF's joint limits.
pub fn arm6_region() -> Region {
    Region {
        theta: vec![
            (-3.0, 3.0),
            (-2.2, 2.2),
            (-2.6, 2.6),
            (-3.0, 3.0),
            (-2.5, 2.5),
            (-3.1, 3.1),
        ],
        e_max: 0.0,
        n_f: 0,
        theta_dot_max: 3.0,
        e_dot_max: 0.0,
    }
}

pub fn planar2() -> &'static Ctx {
    static C: OnceLock<Ctx> = OnceLock::new();
    C.get_or_init(|| {
        Ctx::new(
            flebot::specs::planar2(),
            gen_planar2,
            flebot_models::planar2::OP_COUNTS
                .iter()
                .map(|(n, _)| *n)
                .collect(),
        )
    })
}

fn to_d<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_iterator(R, C, m.iter().copied())
}
fn z<const R: usize, const C: usize>() -> SMatrix<f64, R, C> {
    SMatrix::zeros()
}

/// Call every generated function of a module (they share names across specs).
macro_rules! generated_all {
    ($fname:ident, $m:path) => {
        generated_all!(@impl $fname, $m, ticks);
    };
    // A module without `ArmModel` (a tip of another dimension than the joints): no ticks.
    ($fname:ident, $m:path, functions_only) => {
        generated_all!(@impl $fname, $m, no_ticks);
    };
    // A pose task's module: no ticks, the tip frame's functions.
    ($fname:ident, $m:path, pose) => {
        generated_all!(@impl $fname, $m, pose);
    };
    (@ticks no_ticks, $gm:ident, $th:ident, $e:ident, $td:ident, $ok:ident, $out:ident) => {};
    (@ticks pose, $gm:ident, $th:ident, $e:ident, $td:ident, $ok:ident, $out:ident) => {
        generated_pose!($gm, $th, $e, $td, $ok, $out);
    };
    (@ticks ticks, $gm:ident, $th:ident, $e:ident, $td:ident, $ok:ident, $out:ident) => {
        generated_ticks!($gm, $th, $e, $td, $ok, $out);
    };
    (@impl $fname:ident, $m:path, $ticks:ident) => {
        fn $fname(s: &State) -> Outputs {
            use $m as gm;
            let th = SVector::<f64, { gm::N_R }>::from_column_slice(&s.theta);
            let e = SVector::<f64, { gm::N_F }>::from_column_slice(&s.e);
            let td = SVector::<f64, { gm::N_R }>::from_column_slice(&s.theta_dot);
            let ed = SVector::<f64, { gm::N_F }>::from_column_slice(&s.e_dot);
            let ok =
                |v: Vec<(&str, DMatrix<f64>)>| -> Result<BTreeMap<String, DMatrix<f64>>, String> {
                    Ok(v.into_iter().map(|(n, m)| (n.to_string(), m)).collect())
                };
            let mut out = Outputs::new();
            {
                let mut p = z();
                gm::Model::default().tip_position(&th, &e, &mut p);
                out.insert("tip_position".into(), ok(vec![("p", to_d(&p))]));
            }
            {
                let (mut a, mut b) = (z(), z());
                gm::Model::default().jacobians(&th, &e, &mut a, &mut b);
                out.insert(
                    "jacobians".into(),
                    ok(vec![("J_theta", to_d(&a)), ("J_e", to_d(&b))]),
                );
            }
            {
                let (mut a, mut b, mut c, mut d) = (z(), z(), z(), z());
                gm::Model::default().mass_matrix(&th, &e, &mut a, &mut b, &mut c, &mut d);
                out.insert(
                    "mass_matrix".into(),
                    ok(vec![
                        ("M11", to_d(&a)),
                        ("M12", to_d(&b)),
                        ("M21", to_d(&c)),
                        ("M22", to_d(&d)),
                    ]),
                );
            }
            {
                let (mut a, mut b) = (z(), z());
                gm::Model::default().stiffness(&th, &e, &mut a, &mut b);
                out.insert(
                    "stiffness".into(),
                    ok(vec![("K22", to_d(&a)), ("K22_tilde", to_d(&b))]),
                );
            }
            {
                let (mut a, mut b) = (z(), z());
                gm::Model::default().gravity(&th, &e, &mut a, &mut b);
                out.insert(
                    "gravity".into(),
                    ok(vec![("g1", to_d(&a)), ("g2", to_d(&b))]),
                );
            }
            {
                let (mut a, mut b) = (z(), z());
                gm::Model::default().coriolis(&th, &e, &td, &ed, &mut a, &mut b);
                out.insert(
                    "coriolis".into(),
                    ok(vec![("h1", to_d(&a)), ("h2", to_d(&b))]),
                );
            }
            {
                let (mut a, mut b) = (z(), z());
                gm::Model::default().elastic_force(&th, &e, &mut a, &mut b);
                out.insert(
                    "elastic_force".into(),
                    ok(vec![("u1", to_d(&a)), ("u2", to_d(&b))]),
                );
            }
            {
                let (mut a, mut b) = (z(), z());
                gm::Model::default().potential(&th, &e, &mut a, &mut b);
                out.insert(
                    "potential".into(),
                    ok(vec![("U", to_d(&a)), ("V_g", to_d(&b))]),
                );
            }
            {
                let mut a = z();
                gm::Model::default().body_positions(&th, &e, &mut a);
                out.insert("body_positions".into(), ok(vec![("r", to_d(&a))]));
            }
            {
                let mut a = z();
                let r = gm::Model::default()
                    .m21_pinv(&th, &mut a)
                    .map_err(|e| e.to_string());
                out.insert(
                    "m21_pinv".into(),
                    r.and_then(|()| ok(vec![("M21_pinv", to_d(&a))])),
                );
            }
            {
                let mut a = z();
                let r = gm::Model::default()
                    .r_matrix(&th, &mut a)
                    .map_err(|e| e.to_string());
                out.insert(
                    "r_matrix".into(),
                    r.and_then(|()| ok(vec![("R", to_d(&a))])),
                );
            }
            {
                let (mut a, mut b) = (z(), z());
                gm::Model::default().gains(&th, &mut a, &mut b);
                out.insert("gains".into(), ok(vec![("K1", to_d(&a)), ("K2", to_d(&b))]));
            }
            {
                let (mut a, mut b) = (z(), z());
                gm::Model::default().gains_paper(&th, &mut a, &mut b);
                out.insert(
                    "gains_paper".into(),
                    ok(vec![("K1", to_d(&a)), ("K2", to_d(&b))]),
                );
            }
            {
                let (mut a, mut b) = (z(), z());
                let r = gm::Model::default()
                    .fast_subsystem(&th, &mut a, &mut b)
                    .map_err(|e| e.to_string());
                out.insert(
                    "fast_subsystem".into(),
                    r.and_then(|()| ok(vec![("G", to_d(&a)), ("H", to_d(&b))])),
                );
            }
            {
                let (mut a, mut b) = (z(), z());
                let r = gm::Model::default()
                    .fast_subsystem_paper(&th, &mut a, &mut b)
                    .map_err(|e| e.to_string());
                out.insert(
                    "fast_subsystem_paper".into(),
                    r.and_then(|()| ok(vec![("G", to_d(&a)), ("H", to_d(&b))])),
                );
            }
            {
                let mut a = z();
                let r = gm::Model::default()
                    .e_bar_gravity(&th, &mut a)
                    .map_err(|e| e.to_string());
                out.insert(
                    "e_bar_gravity".into(),
                    r.and_then(|()| ok(vec![("e_bar", to_d(&a))])),
                );
            }
            {
                let (mut p, mut jt, mut pinv, mut k1, mut k1p, mut k2) =
                    (z(), z(), z(), z(), z(), z());
                let (mut m21, mut m22, mut k22, mut g2, mut h2, mut jd) =
                    (z(), z(), z(), z(), z(), z());
                let r = gm::Model::default()
                    .control_terms(
                        &th, &e, &td, &mut p, &mut jt, &mut pinv, &mut k1, &mut k1p, &mut k2,
                        &mut m21, &mut m22, &mut k22, &mut g2, &mut h2, &mut jd,
                    )
                    .map_err(|e| e.to_string());
                out.insert(
                    "control_terms".into(),
                    r.and_then(|()| {
                        ok(vec![
                            ("p", to_d(&p)),
                            ("J_theta", to_d(&jt)),
                            ("M21_pinv", to_d(&pinv)),
                            ("K1", to_d(&k1)),
                            ("K1_paper", to_d(&k1p)),
                            ("K2", to_d(&k2)),
                            ("M21_0", to_d(&m21)),
                            ("M22_0", to_d(&m22)),
                            ("K22_0", to_d(&k22)),
                            ("g2_0", to_d(&g2)),
                            ("h2_0", to_d(&h2)),
                            ("Jdot_theta_dot", to_d(&jd)),
                        ])
                    }),
                );
            }
            {
                // The other arguments are 0, as `var_values` gives them to the interpreter
                // (`tests/control/generated_tick.rs` and the plant tests cover them at other values).
                let (zr, zf) = (z(), z());
                let (mut a, mut b) = (z(), z());
                let r = gm::Model::default()
                    .forward_dynamics(&th, &e, &td, &ed, &zr, &zf, &zr, &zf, &mut a, &mut b)
                    .map_err(|e| e.to_string());
                out.insert(
                    "forward_dynamics".into(),
                    r.and_then(|()| ok(vec![("theta_ddot", to_d(&a)), ("e_ddot", to_d(&b))])),
                );
            }
            generated_all!(@ticks $ticks, gm, th, e, td, ok, out);
            out
        }
    };
}

/// The pose tick's input `y` of the tests (`pose_tick` has every matrix an argument, so the
/// interpreter's default of 0 would make J W⁻¹ Jᵀ singular): entry (r, c) of field `field`,
/// a well-conditioned J_θ (the identity's first six columns plus a small dense part), an SPD
/// K22, positive weights and settings, small values elsewhere; the same values on both sides.
pub fn pose_field(field: &str, r: usize, c: usize) -> f64 {
    let small = 0.1 * (1.0 + r as f64 + 3.0 * c as f64 + field.len() as f64).sin();
    match field {
        "j_theta" => f64::from(u8::from(r == c)) + small,
        "k22_0" => 100.0 * f64::from(u8::from(r == c)) + 1.0,
        "inv_weights" | "omega" | "kp" | "ki" => 1.0 + 0.1 * r as f64,
        "ts" => 0.01,
        "rate_on" | "eq18" | "commanded" => 1.0,
        "rate_gain" => 0.3,
        _ => small,
    }
}

/// [`pose_field`] by the access expression of a `y` argument (`y.j_theta[(0, 1)]`,
/// `y.kp[3]`, `y.ts`); `None` for any other argument.
pub fn pose_arg(access: &str) -> Option<f64> {
    let rest = access.strip_prefix("y.")?;
    let (field, idx) = match rest.split_once('[') {
        None => (rest, Vec::new()),
        Some((f, i)) => {
            let i = i
                .trim_end_matches(']')
                .trim_matches(|c| c == '(' || c == ')');
            (
                f,
                i.split(',')
                    .map(|x| x.trim().parse::<usize>().ok())
                    .collect::<Option<Vec<_>>>()?,
            )
        }
    };
    let r = idx.first().copied().unwrap_or(0);
    let c = idx.get(1).copied().unwrap_or(0);
    Some(pose_field(field, r, c))
}

/// A `PoseInput` of [`pose_field`]'s values.
pub fn pose_input<const NR: usize, const NF: usize>() -> flebot_runtime::PoseInput<NR, NF> {
    fn f<const R: usize, const C: usize>(name: &str) -> SMatrix<f64, R, C> {
        SMatrix::from_fn(|r, c| pose_field(name, r, c))
    }
    flebot_runtime::PoseInput {
        p: f("p"),
        r: f("r"),
        j_theta: f("j_theta"),
        j_e: f("j_e"),
        m21_0: f("m21_0"),
        m22_0: f("m22_0"),
        k22_0: f("k22_0"),
        g2_0: f("g2_0"),
        h2_0: f("h2_0"),
        bias: f("bias"),
        p_r: f("p_r"),
        p_dot_r: f("p_dot_r"),
        p_ddot_r: f("p_ddot_r"),
        omega_r: f("omega_r"),
        alpha_r: f("alpha_r"),
        omega_e: f("omega_e"),
        phi: f("phi"),
        jr: f("jr"),
        z: f("z"),
        chi1: f("chi1"),
        e_bar_prev: f("e_bar_prev"),
        e_bar_rate_prev: f("e_bar_rate_prev"),
        rate_on: pose_field("rate_on", 0, 0),
        rate_gain: pose_field("rate_gain", 0, 0),
        k1: f("k1"),
        k2: f("k2"),
        ad_a: f("ad_a"),
        ad_b: f("ad_b"),
        bd_top: f("bd_top"),
        kp: f("kp"),
        ki: f("ki"),
        omega: f("omega"),
        inv_weights: f("inv_weights"),
        ts: pose_field("ts", 0, 0),
        eq18: pose_field("eq18", 0, 0),
        commanded: pose_field("commanded", 0, 0),
    }
}

/// The pose task's functions (`tip_frame`, `pose_jacobians`, `pose_terms`) into `out`.
macro_rules! generated_pose {
    ($gm:ident, $th:ident, $e:ident, $td:ident, $ok:ident, $out:ident) => {
        let m = $gm::Model::default();
        {
            let (mut p, mut r) = (z(), z());
            m.tip_frame(&$th, &$e, &mut p, &mut r);
            $out.insert(
                "tip_frame".into(),
                $ok(vec![("p", to_d(&p)), ("R", to_d(&r))]),
            );
        }
        {
            let (mut a, mut b) = (z(), z());
            m.pose_jacobians(&$th, &$e, &mut a, &mut b);
            $out.insert(
                "pose_jacobians".into(),
                $ok(vec![("J_theta", to_d(&a)), ("J_e", to_d(&b))]),
            );
        }
        {
            let (mut p, mut r, mut jt, mut je, mut m21) = (z(), z(), z(), z(), z());
            let (mut m22, mut k22, mut g2, mut h2, mut bias) = (z(), z(), z(), z(), z());
            m.pose_terms(
                &$th, &$e, &$td, &mut p, &mut r, &mut jt, &mut je, &mut m21, &mut m22, &mut k22,
                &mut g2, &mut h2, &mut bias,
            );
            $out.insert(
                "pose_terms".into(),
                $ok(vec![
                    ("p", to_d(&p)),
                    ("R", to_d(&r)),
                    ("J_theta", to_d(&jt)),
                    ("J_e", to_d(&je)),
                    ("M21_0", to_d(&m21)),
                    ("M22_0", to_d(&m22)),
                    ("K22_0", to_d(&k22)),
                    ("g2_0", to_d(&g2)),
                    ("h2_0", to_d(&h2)),
                    ("pose_bias", to_d(&bias)),
                ]),
            );
        }
        {
            let y = pose_input();
            let mut o = flebot_runtime::PoseOutput::default();
            if let Some(r) = flebot_runtime::PoseModel::pose_tick(&m, &$th, &$e, &$td, &y, &mut o) {
                $out.insert(
                    "pose_tick".into(),
                    r.map_err(|e| e.to_string()).and_then(|()| {
                        $ok(vec![
                            ("v_refg", to_d(&o.v_refg)),
                            ("v_reff", to_d(&o.v_reff)),
                            ("err", to_d(&o.err)),
                            ("chi1_next", to_d(&o.chi1_next)),
                            ("e_bar", to_d(&o.e_bar)),
                            ("e_bar_rate", to_d(&o.e_bar_rate)),
                            ("sigma", DMatrix::from_element(1, 1, o.sigma)),
                            ("vz_held", to_d(&o.vz_held)),
                            ("vz_step", to_d(&o.vz_step)),
                            ("vchi_held", to_d(&o.vchi_held)),
                            ("vchi_step", to_d(&o.vchi_step)),
                        ])
                    }),
                );
            }
        }
    };
}

/// The generated ticks (`ControlModel::control_tick`, `control_tick_spec`) into `out`.
macro_rules! generated_ticks {
    ($gm:ident, $th:ident, $e:ident, $td:ident, $ok:ident, $out:ident) => {
        for (name, spec_law) in [("control_tick", false), ("control_tick_spec", true)] {
            let x = flebot_runtime::ControlInput {
                kappa: 0.0,
                ts: 0.0,
                eq18: 0.0,
                commanded: 0.0,
                ..Default::default()
            };
            let mut o = flebot_runtime::ControlOutput::default();
            let m = $gm::Model::default();
            let r = if spec_law {
                flebot_runtime::ControlModel::control_tick_spec(&m, &$th, &$e, &$td, &x, &mut o)
            } else {
                flebot_runtime::ControlModel::control_tick(&m, &$th, &$e, &$td, &x, &mut o)
            };
            let Some(r) = r else { continue };
            $out.insert(
                name.into(),
                r.map_err(|e| e.to_string()).and_then(|()| {
                    $ok(vec![
                        ("v_refg", to_d(&o.v_refg)),
                        ("v_reff", to_d(&o.v_reff)),
                        ("err", to_d(&o.err)),
                        ("chi2", to_d(&o.chi2)),
                        ("e_bar", to_d(&o.e_bar)),
                        ("sigma", DMatrix::from_element(1, 1, o.sigma)),
                        ("vz_held", to_d(&o.vz_held)),
                        ("vz_step", to_d(&o.vz_step)),
                        ("vchi_held", to_d(&o.vchi_held)),
                        ("vchi_step", to_d(&o.vchi_step)),
                    ])
                }),
            );
        }
    };
}

generated_all!(gen_flebot2, flebot_models::flebot2);
generated_all!(gen_planar2, flebot_models::planar2);
generated_all!(gen_flebot2_chain, flebot_models::flebot2_chain);
generated_all!(gen_arm6, flebot_models::arm6, functions_only);
generated_all!(gen_arm3_flex, flebot_models::arm3_flex);
generated_all!(gen_ur5_flex, flebot_models::ur5_flex, pose);

impl Ctx {
    fn new(
        spec: Spec,
        generated: fn(&State) -> Outputs,
        generated_names: Vec<&'static str>,
    ) -> Ctx {
        // The spec's run-time parameters stay symbolic, as in the generated module (at the
        // spec's values: `vars`), so that the interpreter evaluates the same graph.
        let opts = flebot_codegen::Options {
            symbolic: spec
                .parameters
                .iter()
                .filter(|p| p.runtime)
                .map(|p| p.name.clone())
                .collect(),
        };
        let model = flebot_codegen::derive(&spec, &opts).expect("spec derives");
        let interp = Interpreter::new(&model);
        Ctx {
            n_r: model.n_r,
            n_f: model.n_f,
            spec,
            model,
            interp,
            generated,
            generated_names,
        }
    }

    pub fn n_q(&self) -> usize {
        self.n_r + self.n_f
    }

    /// Every generated function at a state.
    pub fn generated(&self, s: &State) -> Outputs {
        (self.generated)(s)
    }

    /// One output of a generated function (panics when the function failed).
    pub fn gen(&self, s: &State, func: &str, out: &str) -> DMatrix<f64> {
        match self.generated(s).remove(func) {
            Some(Ok(mut o)) => o
                .remove(out)
                .unwrap_or_else(|| panic!("no output {func}.{out}")),
            Some(Err(e)) => panic!("{func} failed at {s:?}: {e}"),
            None => panic!("no generated function {func}"),
        }
    }

    pub fn program(&self, name: &str) -> &Program {
        self.interp
            .program(name)
            .unwrap_or_else(|| panic!("no program {name}"))
    }

    /// Every interpreter program at a state, on f64.
    pub fn interpreted(&self, s: &State) -> Outputs {
        let vars = self.vars(&s.theta, &s.e, &s.theta_dot, &s.e_dot);
        self.interp
            .programs
            .iter()
            .map(|p| {
                let r = p.eval::<f64>(&vars).map_err(|e| e.to_string()).map(|vals| {
                    vals.into_iter()
                        .map(|v| {
                            let m = DMatrix::from_row_slice(v.rows, v.cols, &v.data);
                            (v.name, m)
                        })
                        .collect()
                });
                (p.name.clone(), r)
            })
            .collect()
    }

    pub fn vars<T: Real>(&self, theta: &[T], e: &[T], theta_dot: &[T], e_dot: &[T]) -> Vec<T> {
        let spec = &self.spec;
        var_values_with(
            &self.model,
            theta,
            e,
            theta_dot,
            e_dot,
            &|n| spec.parameter(n).map(|p| T::cst(p.value)),
            &|access| pose_arg(access).map(T::cst),
        )
    }

    /// Run a program on any `Real` (panics on a singular pivot).
    pub fn run<T: Real>(&self, prog: &str, vars: &[T]) -> BTreeMap<String, Value<T>> {
        self.program(prog)
            .eval(vars)
            .unwrap_or_else(|e| panic!("{prog}: {e}"))
            .into_iter()
            .map(|v| (v.name.clone(), v))
            .collect()
    }

    /// Variables on dual numbers: q + eps * dq, q_dot + eps * dqd.
    pub fn dual_vars(&self, s: &State, dq: &[f64], dqd: &[f64]) -> Vec<Dual64> {
        let (q, qd) = (s.q(), s.q_dot());
        let d = |x: &[f64], dx: &[f64]| -> Vec<Dual64> {
            x.iter().zip(dx).map(|(a, b)| Dual64::new(*a, *b)).collect()
        };
        let q = d(&q, dq);
        let qd = d(&qd, dqd);
        let n_r = self.n_r;
        self.vars(&q[..n_r], &q[n_r..], &qd[..n_r], &qd[n_r..])
    }

    /// Dual-number variables seeded in coordinate q_k.
    pub fn dual_vars_q(&self, s: &State, k: usize) -> Vec<Dual64> {
        let mut dq = vec![0.0; self.n_q()];
        dq[k] = 1.0;
        self.dual_vars(s, &dq, &vec![0.0; self.n_q()])
    }

    /// Hyper-dual variables: eps1 on q_i, eps2 on q_j (the rates are plain).
    pub fn hyper_vars_q(&self, s: &State, i: usize, j: usize) -> Vec<HyperDual64> {
        let n_r = self.n_r;
        let q: Vec<HyperDual64> = s
            .q()
            .iter()
            .enumerate()
            .map(|(k, x)| {
                HyperDual64::new(
                    *x,
                    f64::from(u8::from(k == i)),
                    f64::from(u8::from(k == j)),
                    0.0,
                )
            })
            .collect();
        let c =
            |v: &[f64]| -> Vec<HyperDual64> { v.iter().map(|x| HyperDual64::from(*x)).collect() };
        let td = c(&s.theta_dot);
        let ed = c(&s.e_dot);
        self.vars(&q[..n_r], &q[n_r..], &td, &ed)
    }

    /// A constant expression of the spec (a body mass, a rotor inertia), lowered alone.
    pub fn constant(&self, e: &flebot_model_spec::Expr) -> f64 {
        let mut g = flebot_codegen::Graph::new();
        let coords = flebot_codegen::lower::Coords::declare(&mut g, &self.spec);
        let mut env =
            flebot_codegen::lower::base_env(&mut g, &self.spec, &coords, &Default::default());
        env.bind_all(&mut g, &self.spec.definitions);
        let id = env.lower(&mut g, e).expect("lowers");
        g.as_const(id).expect("a constant")
    }

    /// The full mass matrix [[M11, M12], [M21, M22]] of a set of outputs.
    pub fn mass(o: &BTreeMap<String, DMatrix<f64>>) -> DMatrix<f64> {
        let (m11, m12, m21, m22) = (&o["M11"], &o["M12"], &o["M21"], &o["M22"]);
        let (nr, nf) = (m11.nrows(), m22.nrows());
        let mut m = DMatrix::zeros(nr + nf, nr + nf);
        m.view_mut((0, 0), (nr, nr)).copy_from(m11);
        m.view_mut((0, nr), (nr, nf)).copy_from(m12);
        m.view_mut((nr, 0), (nf, nr)).copy_from(m21);
        m.view_mut((nr, nr), (nf, nf)).copy_from(m22);
        m
    }

    /// The generated full mass matrix at a state.
    pub fn gen_mass(&self, s: &State) -> DMatrix<f64> {
        match self.generated(s).remove("mass_matrix") {
            Some(Ok(o)) => Self::mass(&o),
            other => panic!("mass_matrix: {other:?}"),
        }
    }

    /// The generated h = [h1; h2] at a state.
    pub fn gen_h(&self, s: &State) -> DMatrix<f64> {
        let h1 = self.gen(s, "coriolis", "h1");
        let h2 = self.gen(s, "coriolis", "h2");
        let mut h = DMatrix::zeros(self.n_q(), 1);
        h.view_mut((0, 0), (self.n_r, 1)).copy_from(&h1);
        h.view_mut((self.n_r, 0), (self.n_f, 1)).copy_from(&h2);
        h
    }
}

/// A program output on dual numbers as a matrix of its derivative parts.
pub fn eps(v: &Value<Dual64>) -> DMatrix<f64> {
    DMatrix::from_row_slice(
        v.rows,
        v.cols,
        &v.data.iter().map(|d| d.eps).collect::<Vec<_>>(),
    )
}

// ---------------------------------------------------------------------------------------------
// Checks
// ---------------------------------------------------------------------------------------------

/// The largest absolute entry (0 for an empty matrix).
pub fn scale(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0f64, |a, x| a.max(x.abs()))
}

/// max |a - b| / max(1, scale(reference)).
pub fn rel_err(a: &DMatrix<f64>, reference: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), reference.shape(), "shapes differ");
    let d = a
        .iter()
        .zip(reference.iter())
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    if d.is_nan() || a.iter().any(|x| !x.is_finite()) {
        return f64::INFINITY;
    }
    d / scale(reference).max(1.0)
}

/// Records the worst error of each named check over a property's cases.
#[derive(Default)]
pub struct Worst(std::cell::RefCell<BTreeMap<String, f64>>);

impl Worst {
    /// Check |a - b| <= tol * max(1, scale(b)) and record the error.
    pub fn close(
        &self,
        what: &str,
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        tol: f64,
    ) -> Result<(), TestCaseError> {
        if a.shape() != b.shape() {
            return Err(TestCaseError::fail(format!(
                "{what}: shapes {:?} and {:?} differ",
                a.shape(),
                b.shape()
            )));
        }
        let err = rel_err(a, b);
        self.record(what, err);
        if err.is_nan() || err > tol {
            return Err(TestCaseError::fail(format!(
                "{what}: relative error {err:e} > {tol:e}\n got {a}\n want {b}"
            )));
        }
        Ok(())
    }

    /// Record a measured value (kept: the maximum).
    pub fn record(&self, what: &str, err: f64) {
        let mut m = self.0.borrow_mut();
        let e = m.entry(what.to_string()).or_insert(0.0);
        if err > *e || err.is_nan() {
            *e = err;
        }
    }

    pub fn print(&self, test: &str) {
        for (k, v) in self.0.borrow().iter() {
            println!("[{test}] worst {k}: {v:.3e}");
        }
    }
}

/// Run a property over `CASES` cases; print the worst errors; panic with the minimal failing
/// input if it fails.
pub fn check<S: Strategy>(
    test: &str,
    strategy: S,
    body: impl Fn(&Worst, S::Value) -> Result<(), TestCaseError>,
) where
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
        Ok(()) => {}
        Err(TestError::Fail(why, input)) => {
            panic!("{test} failed: {why}\nminimal failing input: {input:#?}")
        }
        Err(TestError::Abort(why)) => panic!("{test} aborted: {why}"),
    }
}
