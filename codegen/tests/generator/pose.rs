//! A pose task's generated functions (issue 26; `[chain] task = "pose"`): the tip frame, its
//! 6-row pose Jacobians and the pose law's terms, checked through the interpreter
//! - against central differences of the tip frame itself (`J_v = ∂p/∂q`, column k of `J_ω`
//!   = `vee(∂R/∂q_k Rᵀ)`, the bias `[a; α]` = the time derivative of `J_θ θ̇` along
//!   `θ̇` at e = 0), on the flexible UR5 (recursive path, beams as Cayley rotations), so that
//!   the deflection columns are checked too;
//! - the recursive path's rotation terms against the Lagrangian path's (the loader's `R_tip`
//!   differentiated symbolically) on arm6 made a pose task, to 1e-12;
//! - `pose_terms` against the functions it gathers (tip_frame, pose_jacobians, the mass
//!   matrix, stiffness and gravity at e = 0, h2 at e = 0, ė = 0), bit for bit;
//! - the loader's refusals (a pose task on fewer than six joints, a bad `task` value).

use flebot_codegen::interp::{var_values, Interpreter};
use flebot_codegen::{derive, Model};
use flebot_model_spec::{DynamicsPath, Spec};
use nalgebra::{DMatrix, Matrix3, Vector3};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};

fn shipped(file: &str) -> (String, String) {
    let path = format!("{}/../models/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    (path, text)
}

fn load(name: &str, text: &str) -> Spec {
    flebot_model_spec::load(name, text).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The outputs of function `f` of `model` at a state, as column-major matrices.
fn eval(
    ip: &Interpreter,
    model: &Model,
    spec: &Spec,
    f: &str,
    q: (&[f64], &[f64], &[f64]),
) -> Vec<DMatrix<f64>> {
    let param = |n: &str| spec.parameter(n).map(|p| p.value);
    let zeros = vec![0.0; spec.n_f()];
    let vars = var_values(model, q.0, q.1, q.2, &zeros, &param);
    let prog = ip.program(f).unwrap_or_else(|| panic!("no {f}"));
    prog.eval::<f64>(&vars)
        .unwrap_or_else(|e| panic!("{f}: {e:?}"))
        .into_iter()
        .map(|v| DMatrix::from_fn(v.rows, v.cols, |r, c| v.at(r, c)))
        .collect()
}

fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(m[(2, 1)], m[(0, 2)], m[(1, 0)])
}

fn m3(d: &DMatrix<f64>) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| d[(r, c)])
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let scale = a.amax().max(b.amax()).max(1e-300);
    (a - b).amax() / scale
}

#[test]
fn ur5_flex_pose_jacobians_are_the_tip_frames_derivatives() {
    let (path, text) = shipped("ur5_flex.toml");
    let spec = load(&path, &text);
    assert!(spec.pose_task());
    let model = derive(&spec, &Default::default()).unwrap();
    assert!(model.dynamics.is_recursive(), "{:?}", model.dynamics);
    let ip = Interpreter::new(&model);
    let (n_r, n_f) = (spec.n_r(), spec.n_f());
    let n_q = n_r + n_f;
    let mut rng = SmallRng::seed_from_u64(26);
    let (mut worst_j, mut worst_b, mut worst_r) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..12 {
        let th: Vec<f64> = (0..n_r).map(|_| rng.random_range(-3.0..3.0)).collect();
        let e: Vec<f64> = (0..n_f).map(|_| rng.random_range(-0.02..0.02)).collect();
        let thd: Vec<f64> = (0..n_r).map(|_| rng.random_range(-1.5..1.5)).collect();
        let frame = |th: &[f64], e: &[f64]| {
            let o = eval(&ip, &model, &spec, "tip_frame", (th, e, &thd));
            (o[0].clone(), m3(&o[1]))
        };
        let (p, r) = frame(&th, &e);
        worst_r = worst_r.max((r.transpose() * r - Matrix3::identity()).amax());
        let jac = eval(&ip, &model, &spec, "pose_jacobians", (&th, &e, &thd));
        let mut j = DMatrix::zeros(6, n_q);
        j.view_mut((0, 0), (6, n_r)).copy_from(&jac[0]);
        j.view_mut((0, n_r), (6, n_f)).copy_from(&jac[1]);
        // Central differences of the tip frame, coordinate by coordinate.
        let h = 1e-6;
        let mut fd = DMatrix::zeros(6, n_q);
        for k in 0..n_q {
            let (mut tp, mut tm, mut ep, mut em) = (th.clone(), th.clone(), e.clone(), e.clone());
            if k < n_r {
                tp[k] += h;
                tm[k] -= h;
            } else {
                ep[k - n_r] += h;
                em[k - n_r] -= h;
            }
            let ((pp, rp), (pm, rm)) = (frame(&tp, &ep), frame(&tm, &em));
            let dp = (pp - pm) / (2.0 * h);
            let w = vee(&((rp - rm) / (2.0 * h) * r.transpose()));
            for i in 0..3 {
                fd[(i, k)] = dp[i];
                fd[(3 + i, k)] = w[i];
            }
        }
        worst_j = worst_j.max(rel(&j, &fd));
        // The bias: d/dt (J_θ θ̇) along θ̇ at e = 0 (ė = 0, θ̈ = 0).
        let zero = vec![0.0; n_f];
        let at = |s: f64| {
            let t: Vec<f64> = th.iter().zip(&thd).map(|(a, b)| a + s * b).collect();
            let jt = eval(&ip, &model, &spec, "pose_jacobians", (&t, &zero, &thd));
            &jt[0] * DMatrix::from_column_slice(n_r, 1, &thd)
        };
        let fd_bias = (at(h) - at(-h)) / (2.0 * h);
        let terms = eval(&ip, &model, &spec, "pose_terms", (&th, &e, &thd));
        worst_b = worst_b.max(rel(&terms[9], &fd_bias));
        // pose_terms gathers the other functions' values exactly.
        assert_eq!(terms[0], p);
        assert_eq!(m3(&terms[1]), r);
        assert_eq!(terms[2], jac[0]);
        assert_eq!(terms[3], jac[1]);
        let mm = eval(&ip, &model, &spec, "mass_matrix", (&th, &zero, &thd));
        let st = eval(&ip, &model, &spec, "stiffness", (&th, &zero, &thd));
        let gr = eval(&ip, &model, &spec, "gravity", (&th, &zero, &thd));
        let co = eval(&ip, &model, &spec, "coriolis", (&th, &zero, &thd));
        assert!(rel(&terms[4], &mm[2]) < 1e-14, "M21_0");
        assert!(rel(&terms[5], &mm[3]) < 1e-14, "M22_0");
        assert!(rel(&terms[6], &st[0]) < 1e-14, "K22_0");
        assert!(rel(&terms[7], &gr[1]) < 1e-14, "g2_0");
        assert!(rel(&terms[8], &co[1]) < 1e-12, "h2_0");
        // The tip frame's origin is the point tip.
        let tp = eval(&ip, &model, &spec, "tip_position", (&th, &e, &thd));
        assert!(rel(&tp[0], &p) < 1e-14);
    }
    eprintln!("ur5_flex pose: J vs differences {worst_j:.1e}, bias {worst_b:.1e}, |RᵀR − I| {worst_r:.1e}");
    assert!(worst_r < 1e-14, "R is not a rotation: {worst_r:e}");
    assert!(
        worst_j < 1e-8,
        "pose Jacobian vs central differences: {worst_j:e}"
    );
    assert!(
        worst_b < 1e-7,
        "pose bias vs central differences: {worst_b:e}"
    );
}

#[test]
fn arm6_pose_terms_recursive_equal_lagrange() {
    let (path, text) = shipped("arm6.toml");
    let text = text
        .replacen("\n[chain]\n", "\n[chain]\ntask = \"pose\"\n", 1)
        .replacen(
            "KP = [8.0, 8.0, 8.0]",
            "KP = [8.0, 8.0, 8.0, 8.0, 8.0, 8.0]",
            1,
        )
        .replacen(
            "KI = [16.0, 16.0, 16.0]",
            "KI = [16.0, 16.0, 16.0, 16.0, 16.0, 16.0]",
            1,
        );
    let spec = load(&path, &text);
    assert!(spec.pose_task());
    let with = |p: DynamicsPath| {
        let mut s = spec.clone();
        s.chain.as_mut().unwrap().dynamics = Some(p);
        derive(&s, &Default::default()).unwrap()
    };
    let (rec, lag) = (with(DynamicsPath::Recursive), with(DynamicsPath::Lagrange));
    let (ir, il) = (Interpreter::new(&rec), Interpreter::new(&lag));
    let mut rng = SmallRng::seed_from_u64(6);
    let mut worst = 0.0f64;
    for _ in 0..12 {
        let th: Vec<f64> = (0..6).map(|_| rng.random_range(-3.1..3.1)).collect();
        let thd: Vec<f64> = (0..6).map(|_| rng.random_range(-2.0..2.0)).collect();
        for f in ["tip_frame", "pose_jacobians", "pose_terms"] {
            let a = eval(&ir, &rec, &spec, f, (&th, &[], &thd));
            let b = eval(&il, &lag, &spec, f, (&th, &[], &thd));
            for (x, y) in a.iter().zip(&b) {
                worst = worst.max(rel(x, y));
            }
        }
    }
    eprintln!("arm6 pose: recursive vs Lagrangian {worst:.1e}");
    assert!(worst <= 1e-12, "{worst:e}");
}

#[test]
fn a_pose_task_needs_six_joints_and_a_known_word() {
    let (path, text) = shipped("arm3_flex.toml");
    let three = text.replacen("\n[chain]\n", "\n[chain]\ntask = \"pose\"\n", 1);
    let e = flebot_model_spec::load(&path, &three)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("6 task coordinates") && e.contains("3 joints"),
        "{e}"
    );
    let bad = text.replacen("\n[chain]\n", "\n[chain]\ntask = \"orientation\"\n", 1);
    let e = flebot_model_spec::load(&path, &bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("chain.task must be"), "{e}");
    // A position task is what no key says.
    let pos = text.replacen("\n[chain]\n", "\n[chain]\ntask = \"position\"\n", 1);
    assert!(!flebot_model_spec::load(&path, &pos).unwrap().pose_task());
}
