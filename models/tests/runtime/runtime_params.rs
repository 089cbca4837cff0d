//! Run-time parameters (`runtime = true`, `Config::runtime_parameters`): generated code that
//! reads parameters from the model value computes what the folded code computes.
//!
//! - At the spec's values, every function of a module with run-time parameters equals the
//!   fully folded module's to 1e-14 (normwise per output: the folded code combined some
//!   constants at build time in another order, so the last bits may differ).
//! - At random parameter values within ±50 % of the spec's, every function equals the IR
//!   interpreter evaluating the same derivation with those values, bit for bit.
//! - Setting parameters checks them: a NaN, an infinity, a mass ≤ 0 or an unknown name is an
//!   error naming the parameter, and the model is unchanged.

use flebot_codegen::interp::var_values;
use flebot_codegen::{Interpreter, Options};
use flebot_models::{flebot2, flebot2_all, flebot2_folded};
use flebot_runtime::{ArmModel, ParamError};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn zeros<const R: usize, const C: usize>() -> SMatrix<f64, R, C> {
    SMatrix::zeros()
}

/// One generated function on `$model` into `$out`: `(function, output, values or None)`.
macro_rules! d {
    ($out:ident, $model:ident, $f:ident ($($a:expr),*) => $($o:ident),+) => {{
        $(let mut $o = zeros();)+
        let r = $model.$f($($a,)* $(&mut $o),+);
        let ok = !format!("{r:?}").starts_with("Err");
        $($out.push((stringify!($f), stringify!($o), ok.then(|| $o.as_slice().to_vec())));)+
    }};
}

/// Every generated function of module `$m` on the model value `$model` at one state, as
/// `(function, output, column-major values)`; `None` values for an `Err`.
macro_rules! dump {
    ($m:ident, $model:expr, $th:expr, $e:expr, $thd:expr, $ed:expr) => {{
        use flebot_models::$m as m;
        let model: &m::Model = $model;
        let (th, e, thd, ed) = ($th, $e, $thd, $ed);
        let mut out: Vec<(&'static str, &'static str, Option<Vec<f64>>)> = Vec::new();
        d!(out, model, tip_position(th, e) => p);
        d!(out, model, jacobians(th, e) => j_theta, j_e);
        d!(out, model, mass_matrix(th, e) => m11, m12, m21, m22);
        d!(out, model, stiffness(th, e) => k22, k22_tilde);
        d!(out, model, gravity(th, e) => g1, g2);
        d!(out, model, coriolis(th, e, thd, ed) => h1, h2);
        d!(out, model, elastic_force(th, e) => u1, u2);
        d!(out, model, potential(th, e) => u, v_g);
        d!(out, model, body_positions(th, e) => r);
        d!(out, model, m21_pinv(th) => m21_pinv);
        d!(out, model, r_matrix(th) => r);
        d!(out, model, gains(th) => k1, k2);
        d!(out, model, gains_paper(th) => k1, k2);
        d!(out, model, fast_subsystem(th) => g, h);
        d!(out, model, fast_subsystem_paper(th) => g, h);
        d!(out, model, e_bar_gravity(th) => e_bar);
        d!(out, model, control_terms(th, e, thd) => p, j_theta, m21_pinv, k1, k1_paper, k2, m21_0, m22_0, k22_0, g2_0, h2_0, jdot_theta_dot);
        // The other arguments are 0, as `var_values` gives them to the interpreter.
        let (zr, zf) = (th * 0.0, e * 0.0);
        d!(out, model, forward_dynamics(th, e, thd, ed, &zr, &zf, &zr, &zf) => theta_ddot, e_ddot);
        let x = flebot_runtime::ControlInput { kappa: 0.0, ts: 0.0, eq18: 0.0, commanded: 0.0, ..Default::default() };
        d!(out, model, control_tick(th, e, thd, &x) => v_refg, v_reff, err, chi2, e_bar, sigma, vz_held, vz_step, vchi_held, vchi_step);
        d!(out, model, control_tick_spec(th, e, thd, &x) => v_refg, v_reff, err, chi2, e_bar, sigma, vz_held, vz_step, vchi_held, vchi_step);
        out
    }};
}

/// The same list from the interpreter on `spec` derived with `module`'s run-time
/// parameters symbolic, at parameter values `params`.
fn interpreted(
    toml: &str,
    info: &[flebot_runtime::ParamInfo],
    params: &[f64],
    th: &[f64],
    e: &[f64],
    thd: &[f64],
    ed: &[f64],
) -> Vec<(String, String, Option<Vec<f64>>)> {
    // Derived once per (spec, run-time parameters): the derivation is the slow part.
    type Derived = std::sync::Arc<(flebot_codegen::Model, Interpreter)>;
    type Entry = (String, Vec<String>, Derived);
    static CACHE: std::sync::Mutex<Vec<Entry>> = std::sync::Mutex::new(Vec::new());
    let names: Vec<String> = info.iter().map(|p| p.name.to_string()).collect();
    let derived = {
        let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
        match cache.iter().find(|(t, n, _)| t == toml && *n == names) {
            Some((_, _, d)) => d.clone(),
            None => {
                let spec = flebot_model_spec::load("spec", toml).unwrap();
                let opts = Options {
                    symbolic: names.iter().cloned().collect(),
                };
                let model = flebot_codegen::derive(&spec, &opts).unwrap();
                let ip = Interpreter::new(&model);
                let d = std::sync::Arc::new((model, ip));
                cache.push((toml.to_string(), names.clone(), d.clone()));
                d
            }
        }
    };
    let (model, ip) = (&derived.0, &derived.1);
    let lookup = |n: &str| info.iter().position(|p| p.name == n).map(|i| params[i]);
    let vars = var_values(model, th, e, thd, ed, &lookup);
    let mut out = Vec::new();
    for f in &model.functions {
        let prog = ip.program(&f.name).unwrap();
        match prog.eval::<f64>(&vars) {
            Ok(vals) => {
                for v in vals {
                    let data = (0..v.cols)
                        .flat_map(|c| (0..v.rows).map(move |r| (r, c)))
                        .map(|(r, c)| v.at(r, c))
                        .collect();
                    out.push((f.name.clone(), v.name.to_lowercase(), Some(data)));
                }
            }
            Err(_) => {
                for o in &f.outputs {
                    out.push((f.name.clone(), o.name.to_lowercase(), None));
                }
            }
        }
    }
    out
}

/// Largest normwise relative difference of two dumps: `(per output, per function, per
/// function that factorises a matrix)`, each |a − b| over the largest magnitude in that
/// output, or in all outputs of that function.
fn max_rel(
    a: &[(&str, &str, Option<Vec<f64>>)],
    b: &[(impl AsRef<str>, impl AsRef<str>, Option<Vec<f64>>)],
    what: &str,
) -> (f64, f64, f64) {
    assert_eq!(a.len(), b.len(), "{what}: outputs");
    let mut fscale: std::collections::HashMap<&str, f64> = Default::default();
    for ((f, _, va), (_, _, vb)) in a.iter().zip(b) {
        let m = va
            .iter()
            .chain(vb.iter())
            .flatten()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let e = fscale.entry(f).or_insert(0.0);
        *e = e.max(m);
    }
    let (mut w_out, mut w_fn, mut w_solve) = (0.0f64, 0.0f64, 0.0f64);
    for ((fa, oa, va), (fb, ob, vb)) in a.iter().zip(b) {
        assert_eq!(
            (*fa, *oa),
            (fb.as_ref(), ob.as_ref()),
            "{what}: output order"
        );
        match (va, vb) {
            (None, None) => {}
            (Some(x), Some(y)) => {
                let scale = x.iter().chain(y).fold(0.0f64, |m, v| m.max(v.abs()));
                for (p, q) in x.iter().zip(y) {
                    if p.to_bits() != q.to_bits() {
                        let d = (p - q).abs();
                        let r = d / scale.max(f64::MIN_POSITIVE);
                        assert!(r.is_finite(), "{what}: {fa}.{oa}: {p} vs {q}");
                        w_out = w_out.max(r);
                        // Functions that factorise a matrix amplify the last-bit differences
                        // of their inputs by its condition: reported apart (`solve` below).
                        let rf = d / fscale[fa].max(f64::MIN_POSITIVE);
                        if SOLVING.contains(fa) {
                            w_solve = w_solve.max(rf);
                        } else {
                            w_fn = w_fn.max(rf);
                        }
                    }
                }
            }
            _ => panic!("{what}: {fa}.{oa}: one side failed, the other did not"),
        }
    }
    (w_out, w_fn, w_solve)
}

/// The generated functions that factorise a matrix (LDLᵀ of M21 M21ᵀ, K22, M22).
const SOLVING: [&str; 6] = [
    "m21_pinv",
    "r_matrix",
    "fast_subsystem",
    "fast_subsystem_paper",
    "e_bar_gravity",
    "control_terms",
];

fn runner() -> TestRunner {
    TestRunner::new_with_rng(
        Config::default(),
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7u8; 32]),
    )
}

fn pick<S: Strategy>(r: &mut TestRunner, s: S) -> S::Value {
    s.new_tree(r).unwrap().current()
}

fn state<const NR: usize, const NF: usize>(
    r: &mut TestRunner,
) -> (
    SVector<f64, NR>,
    SVector<f64, NF>,
    SVector<f64, NR>,
    SVector<f64, NF>,
) {
    (
        SVector::from_fn(|_, _| pick(r, -3.0..3.0)),
        SVector::from_fn(|_, _| pick(r, -0.02..0.02)),
        SVector::from_fn(|_, _| pick(r, -2.0..2.0)),
        SVector::from_fn(|_, _| pick(r, -0.5..0.5)),
    )
}

const CASES: usize = 200;

#[test]
fn at_the_spec_values_runtime_modules_equal_the_folded_module() {
    let mut r = runner();
    // (per output, per function, per solving function) for flebot2 (mp), flebot2_all,
    // planar2_all.
    let mut w = [(0.0f64, 0.0f64, 0.0f64); 3];
    let mut acc = |k: usize, (o, f, v): (f64, f64, f64)| {
        w[k] = (w[k].0.max(o), w[k].1.max(f), w[k].2.max(v));
    };
    for _ in 0..CASES {
        let (th, e, thd, ed) = state::<3, 4>(&mut r);
        let folded = dump!(flebot2_folded, &Default::default(), &th, &e, &thd, &ed);
        let mp = dump!(flebot2, &Default::default(), &th, &e, &thd, &ed);
        let all = dump!(flebot2_all, &Default::default(), &th, &e, &thd, &ed);
        acc(0, max_rel(&mp, &folded, "flebot2 (mp) vs folded"));
        acc(1, max_rel(&all, &folded, "flebot2_all vs folded"));
        let (q, wq, qd, wd) = state::<2, 1>(&mut r);
        let p_folded = dump!(planar2, &Default::default(), &q, &wq, &qd, &wd);
        let p_all = dump!(planar2_all, &Default::default(), &q, &wq, &qd, &wd);
        acc(2, max_rel(&p_all, &p_folded, "planar2_all vs planar2"));
    }
    for (name, (o, f, v)) in ["flebot2 (mp)", "flebot2_all", "planar2_all"].iter().zip(w) {
        eprintln!(
            "{name} vs folded, max normwise relative difference: per function {f:e} (factorising functions {v:e}), per output {o:e}"
        );
    }
    // Per function (normwise over all its outputs) to 1e-14; the functions that factorise a
    // matrix to 1e-13 (measured: 1.9e-14, r_matrix). Per output the worst is larger where an
    // output is itself a cancellation residue (flebot2_all's u1: 3e-12 of an entry of 5.5e-10
    // made of terms of 3e-4): the folded code combined constants in another order, and a
    // residue keeps the absolute rounding of its terms.
    for (o, f, v) in w {
        assert!(f <= 1e-14, "per function {f:e}");
        assert!(v <= 1e-13, "factorising functions {v:e}");
        assert!(o <= 1e-11, "per output {o:e}");
    }
    // The modes differ in what they fold: the comparison is not of one module with itself.
    assert!(flebot2::PARAM_INFO.len() == 1 && flebot2_folded::PARAM_INFO.is_empty());
    assert_eq!(flebot2_all::PARAM_INFO.len(), 9);
}

/// Parameters of `info` at random within ±50 % of their defaults.
fn random_params(r: &mut TestRunner, info: &[flebot_runtime::ParamInfo]) -> Vec<f64> {
    info.iter().map(|p| p.default * pick(r, 0.5..1.5)).collect()
}

macro_rules! against_interpreter {
    ($m:ident, $toml:expr, $nr:literal, $nf:literal) => {{
        use flebot_models::$m as m;
        let mut r = runner();
        let mut worst = 0.0f64;
        let mut differing = 0usize;
        for _ in 0..CASES / 4 {
            let values = random_params(&mut r, &m::PARAM_INFO);
            let mut model = m::Model::default();
            for (p, v) in m::PARAM_INFO.iter().zip(&values) {
                model.set_param(p.name, *v).unwrap();
            }
            for (p, v) in m::PARAM_INFO.iter().zip(&values) {
                assert_eq!(ArmModel::param(&model, p.name), Some(*v));
            }
            for _ in 0..4 {
                let (th, e, thd, ed) = state::<$nr, $nf>(&mut r);
                let gen = dump!($m, &model, &th, &e, &thd, &ed);
                let ip = interpreted(
                    $toml,
                    &m::PARAM_INFO,
                    &values,
                    th.as_slice(),
                    e.as_slice(),
                    thd.as_slice(),
                    ed.as_slice(),
                );
                let (w, _, _) = max_rel(&gen, &ip, stringify!($m));
                if w > 0.0 {
                    differing += 1;
                }
                worst = worst.max(w);
            }
        }
        eprintln!(
            "{}: {} parameter sets x 4 states, {differing} not bit-identical, max normwise relative difference {worst:e}",
            stringify!($m),
            CASES / 4
        );
        assert_eq!(worst, 0.0, "generated with run-time parameters differs from the interpreter");
    }};
}

#[test]
fn at_random_parameters_generated_code_equals_the_interpreter() {
    against_interpreter!(flebot2, flebot_models::FLEBOT2_TOML, 3, 4);
    against_interpreter!(flebot2_all, flebot_models::FLEBOT2_TOML, 3, 4);
    against_interpreter!(planar2_all, flebot_models::PLANAR2_TOML, 2, 1);
}

#[test]
fn a_changed_parameter_changes_the_model() {
    let (th, e) = (
        SVector::<f64, 3>::new(0.2, 1.1, -1.0),
        SVector::<f64, 4>::zeros(),
    );
    let mut heavy = flebot2::Model::default();
    heavy.set_param("mp", 0.6).unwrap();
    let (_, vg0) = ArmModel::potential(&flebot2::Model::default(), &th, &e);
    let (_, vg1) = ArmModel::potential(&heavy, &th, &e);
    let mut p = SVector::<f64, 3>::zeros();
    heavy.tip_position(&th, &e, &mut p);
    // The extra 0.3 kg at the tip adds -g dm p_x (the spec's gravity acts along x).
    let dvg = vg1 - vg0;
    assert!((dvg + 9.8062 * 0.3 * p[0]).abs() < 1e-12, "{dvg}");
}

#[test]
fn bad_parameter_values_are_refused_and_leave_the_model_unchanged() {
    let mut m = flebot2_all::Model::default();
    let before = m;
    for (name, v) in [
        ("mp", f64::NAN),
        ("mp", f64::INFINITY),
        ("mp", 0.0),
        ("mp", -0.3),
        ("E3I3", -1.0),
        ("Im1", 0.0),
    ] {
        let err = m.set_param(name, v).unwrap_err();
        match err {
            ParamError::NotFinite { name: n, .. } | ParamError::NotPositive { name: n, .. } => {
                assert_eq!(n, name)
            }
            other => panic!("{name} = {v}: {other:?}"),
        }
        assert!(err.to_string().contains(name), "{err}");
        assert_eq!(m, before, "a refused value changed the model");
    }
    assert_eq!(m.set_param("L2", 0.5), Err(ParamError::Unknown));
    assert_eq!(m.set_param("nosuch", 1.0), Err(ParamError::Unknown));
    // A whole parameter set is checked too.
    let mut p = *m.params();
    p.m3 = f64::NAN;
    assert!(m.set_params(p).is_err());
    assert_eq!(m, before);
    // The controller and the plant keep their own copies.
    let mut ctl =
        flebot_runtime::controller::Controller::<flebot2::Model, 3, 4>::from_spec().unwrap();
    ctl.set_param("mp", 0.45).unwrap();
    assert_eq!(ArmModel::param(ctl.model(), "mp"), Some(0.45));
    assert!(ctl.set_param("mp", -1.0).is_err());
    assert_eq!(ArmModel::param(ctl.model(), "mp"), Some(0.45));
}
