//! `flebot eval --spec ARM.toml` for a pose task (`[chain] task = "pose"`, issue 26): the
//! tip frame, its pose Jacobians and the model quantities through the IR interpreter, and the
//! full law's vibration poles at (θ, 0) designed against achieved, as `eval` reports them for
//! FLEBOT II: `poles_designed_full` are `ρ² e^{±jω_i Ts}`, ω_i² the eigenvalues of
//! `M22⁻¹K22` (the design of `flebot_runtime::fast`: every mode's pair at radius ρ² at its
//! own frequency), `poles_achieved_full` the eigenvalues of `A_d − B_d K` for the tests'
//! oracle of the full law (a matrix exponential and a Kronecker-product Stein solve, none of
//! `flebot_runtime::fast`'s code), and `poles_error_full` the largest distance between the two
//! lists matched by angle.

use nalgebra::{Complex, DMatrix};

use super::{dm, poles_full, poles_observer, Kind, Quantity, State};

/// Which function and output of the derived pose model gives each key.
const SOURCES: [(&str, &str, &str, Kind); 14] = [
    ("p", "tip_frame", "p", Kind::Vector),
    ("R_tip", "tip_frame", "R", Kind::Matrix),
    ("J_theta", "pose_jacobians", "J_theta", Kind::Matrix),
    ("J_e", "pose_jacobians", "J_e", Kind::Matrix),
    ("M11", "mass_matrix", "M11", Kind::Matrix),
    ("M12", "mass_matrix", "M12", Kind::Matrix),
    ("M21", "mass_matrix", "M21", Kind::Matrix),
    ("M22", "mass_matrix", "M22", Kind::Matrix),
    ("K22", "stiffness", "K22", Kind::Matrix),
    ("K22_tilde", "stiffness", "K22_tilde", Kind::Matrix),
    ("g1", "gravity", "g1", Kind::Vector),
    ("g2", "gravity", "g2", Kind::Vector),
    ("h1", "coriolis", "h1", Kind::Vector),
    ("h2", "coriolis", "h2", Kind::Vector),
];

/// The keys of `flebot eval --json` for a pose task, in order.
pub const KEYS: [&str; 21] = [
    "p",
    "R_tip",
    "rotation_vector_tip",
    "J_theta",
    "J_e",
    "M11",
    "M12",
    "M21",
    "M22",
    "K22",
    "K22_tilde",
    "g1",
    "g2",
    "h1",
    "h2",
    "k",
    "epsilon",
    "poles_designed_full",
    "poles_achieved_full",
    "poles_error_full",
    "poles_observer",
];

/// The output `output` of the interpreted function `func` at `vars`.
pub(crate) fn pick(
    interp: &flebot_codegen::Interpreter,
    func: &str,
    output: &str,
    kind: Kind,
    vars: &[f64],
) -> Quantity {
    let Some(prog) = interp.program(func) else {
        return Quantity::missing(output, format!("no function {func}"));
    };
    match prog.eval::<f64>(vars) {
        Ok(vals) => match vals.into_iter().find(|v| v.name == output) {
            Some(v) => Quantity {
                name: output.into(),
                rows: v.rows,
                cols: v.cols,
                data: v.data,
                kind,
                error: None,
            },
            None => Quantity::missing(output, format!("no output {output} of {func}")),
        },
        Err(err) => Quantity::missing(output, err.to_string()),
    }
}

/// M22, K22 and M21 at (θ, 0) through the interpreter.
fn fast_terms(
    model: &flebot_codegen::Model,
    interp: &flebot_codegen::Interpreter,
    s: &State,
) -> [Quantity; 3] {
    let zeros = vec![0.0; s.e.len()];
    let vars0 =
        flebot_codegen::interp::var_values(model, &s.theta, &zeros, &s.theta_dot, &zeros, &|_| {
            None
        });
    [
        pick(interp, "mass_matrix", "M22", Kind::Matrix, &vars0),
        pick(interp, "stiffness", "K22", Kind::Matrix, &vars0),
        pick(interp, "mass_matrix", "M21", Kind::Matrix, &vars0),
    ]
}

/// Evaluate a pose-task spec through the IR interpreter.
pub fn eval_pose_interpreted(
    spec: &flebot_model_spec::Spec,
    s: &State,
) -> Result<Vec<Quantity>, String> {
    let model = flebot_codegen::derive(spec, &Default::default()).map_err(|e| e.to_string())?;
    let interp = flebot_codegen::Interpreter::new(&model);
    let vars =
        flebot_codegen::interp::var_values(&model, &s.theta, &s.e, &s.theta_dot, &s.e_dot, &|_| {
            None
        });
    let mut out = Vec::new();
    for (key, func, output, kind) in SOURCES.iter() {
        let q = pick(&interp, func, output, *kind, &vars);
        out.push(Quantity {
            name: (*key).into(),
            ..q
        });
    }
    // The tip's rotation as a rotation vector (what an experiment's keyframes are written in).
    let r = out.iter().find(|q| q.name == "R_tip" && q.error.is_none());
    out.insert(
        2,
        match r {
            Some(q) => {
                let m = nalgebra::Matrix3::from_row_slice(&q.data);
                let v = flebot_runtime::so3::log(&m);
                Quantity::vector("rotation_vector_tip", &v)
            }
            None => Quantity::missing("rotation_vector_tip", "R_tip unavailable here".into()),
        },
    );
    let k = model
        .graph
        .as_const(model.k)
        .ok_or("controller.scale is not constant")?;
    out.push(Quantity::scalar("k", k));
    out.push(Quantity::scalar("epsilon", (1.0 / k).sqrt()));
    let [m22, k22, m21] = fast_terms(&model, &interp, s);
    out.extend(vibration_poles(&m22, &k22, &m21, spec.controller.ts));
    Ok(out)
}

/// The full law's vibration poles at (θ, 0) from M22, K22, M21 there: designed, achieved (the
/// oracle's gain on its exact ZOH model, at the default radius), their largest distance, and
/// the observer's.
pub fn vibration_poles(m22: &Quantity, k22: &Quantity, m21: &Quantity, ts: f64) -> Vec<Quantity> {
    let names = [
        "poles_designed_full",
        "poles_achieved_full",
        "poles_error_full",
        "poles_observer",
    ];
    if let Some(why) = [m22, k22, m21].iter().find_map(|q| q.error.clone()) {
        return names
            .iter()
            .map(|n| Quantity::missing(n, format!("M22, K22 or M21 at (theta, 0): {why}")))
            .collect();
    }
    let (m22, k22, m21) = (dm(m22), dm(k22), dm(m21));
    let designed = designed_poles(&m22, &k22, ts);
    let achieved = poles_full(&m22, &k22, &m21, ts, &vec![1.0; m21.ncols()]);
    let error = match (&designed, &achieved.error) {
        (Ok(d), None) => Quantity::scalar("poles_error_full", pole_distance(d, &achieved)),
        (Err(why), _) | (_, Some(why)) => Quantity::missing("poles_error_full", why.clone()),
    };
    let designed = match designed {
        Ok(d) => pairs("poles_designed_full", &d),
        Err(why) => Quantity::missing("poles_designed_full", why),
    };
    vec![
        designed,
        achieved,
        error,
        poles_observer(&m22, &k22, &m21, ts),
    ]
}

/// `ρ² e^{±jω_i Ts}` at the full law's default radius, ω_i² the eigenvalues of `M22⁻¹K22`.
fn designed_poles(
    m22: &DMatrix<f64>,
    k22: &DMatrix<f64>,
    ts: f64,
) -> Result<Vec<Complex<f64>>, String> {
    let radius = flebot_runtime::controller::DEFAULT_FULL_RADIUS;
    if m22.nrows() == 0 {
        return Ok(Vec::new());
    }
    let inv = m22
        .clone()
        .try_inverse()
        .ok_or("M22(theta, 0) is singular here")?;
    let w = inv * k22;
    if !w.iter().all(|x| x.is_finite()) {
        return Err("M22^-1 K22 is not finite here".into());
    }
    let mut out = Vec::new();
    for l in w.complex_eigenvalues().iter() {
        if !(l.re > 0.0) || l.im.abs() > 1e-9 * l.re {
            return Err(format!(
                "M22^-1 K22 has the eigenvalue {l}: not a vibration mode"
            ));
        }
        let om = l.re.sqrt();
        for sign in [1.0, -1.0] {
            out.push(Complex::from_polar(radius, sign * om * ts));
        }
    }
    Ok(out)
}

/// The poles as an n×2 quantity of [re, im] rows, in `eigen_pairs`' order (increasing real
/// part, then decreasing imaginary part).
fn pairs(name: &str, z: &[Complex<f64>]) -> Quantity {
    let mut p: Vec<(f64, f64)> = z.iter().map(|c| (c.re, c.im)).collect();
    p.sort_by(|x, y| x.0.total_cmp(&y.0).then(y.1.total_cmp(&x.1)));
    Quantity {
        name: name.into(),
        rows: p.len(),
        cols: 2,
        data: p.iter().flat_map(|(r, i)| [*r, *i]).collect(),
        kind: Kind::Matrix,
        error: None,
    }
}

/// The largest distance between the designed poles and the achieved ones (an n×2 quantity),
/// matched by their angle.
fn pole_distance(designed: &[Complex<f64>], achieved: &Quantity) -> f64 {
    let mut a: Vec<Complex<f64>> = (0..achieved.rows)
        .map(|r| Complex::new(achieved.at(r, 0), achieved.at(r, 1)))
        .collect();
    let mut d = designed.to_vec();
    if a.len() != d.len() {
        return f64::INFINITY;
    }
    let key = |c: &Complex<f64>| c.im.atan2(c.re);
    a.sort_by(|x, y| key(x).total_cmp(&key(y)));
    d.sort_by(|x, y| key(x).total_cmp(&key(y)));
    a.iter()
        .zip(&d)
        .map(|(x, y)| (x - y).norm())
        .fold(0.0, f64::max)
}

/// The full law's vibration poles at one configuration of a random sample: θ, and the
/// largest distance between the achieved poles and the designed ones (or why there is none).
#[derive(Clone, Debug, PartialEq)]
pub struct PoleSample {
    pub theta: Vec<f64>,
    pub error: Result<f64, String>,
}

/// `flebot eval --random N`: the full law's vibration poles, achieved against designed, at
/// `n` configurations drawn uniformly (seeded) from the box `region` of joint angles, e = 0,
/// at rest; the spec derived once.
pub fn random_vibration_poles(
    spec: &flebot_model_spec::Spec,
    region: &[(f64, f64)],
    n: usize,
    seed: u64,
) -> Result<Vec<PoleSample>, String> {
    use rand::{RngExt, SeedableRng};
    if region.len() != spec.n_r() {
        return Err(format!(
            "the region has {} joint ranges, the spec {} joints",
            region.len(),
            spec.n_r()
        ));
    }
    let model = flebot_codegen::derive(spec, &Default::default()).map_err(|e| e.to_string())?;
    let interp = flebot_codegen::Interpreter::new(&model);
    let mut rng = rand::rngs::SmallRng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let theta: Vec<f64> = region
            .iter()
            .map(|&(lo, hi)| rng.random_range(lo..hi))
            .collect();
        let s = State {
            theta: theta.clone(),
            e: vec![0.0; spec.n_f()],
            theta_dot: vec![0.0; spec.n_r()],
            e_dot: vec![0.0; spec.n_f()],
        };
        let [m22, k22, m21] = fast_terms(&model, &interp, &s);
        let q = vibration_poles(&m22, &k22, &m21, spec.controller.ts);
        let err = q.iter().find(|q| q.name == "poles_error_full").map_or(
            Err("no poles_error_full".to_string()),
            |q| match &q.error {
                Some(why) => Err(why.clone()),
                None => Ok(q.data[0]),
            },
        );
        out.push(PoleSample { theta, error: err });
    }
    Ok(out)
}

/// The random sample as JSON: the worst error over the sample and every configuration's.
pub fn random_json(samples: &[PoleSample], seed: u64) -> serde_json::Value {
    use serde_json::json;
    let worst = samples
        .iter()
        .filter_map(|s| s.error.as_ref().ok())
        .fold(0.0f64, |m, x| m.max(*x));
    json!({
        "configurations": samples.len(),
        "seed": seed,
        "failed": samples.iter().filter(|s| s.error.is_err()).count(),
        "worst_poles_error_full": worst,
        "samples": samples.iter().map(|s| json!({
            "theta": s.theta,
            "poles_error_full": s.error.as_ref().ok(),
            "why": s.error.as_ref().err(),
        })).collect::<Vec<_>>(),
    })
}

/// The random sample as text.
pub fn random_text(samples: &[PoleSample], seed: u64) -> String {
    let worst = samples
        .iter()
        .filter_map(|s| s.error.as_ref().ok())
        .fold(0.0f64, |m, x| m.max(*x));
    let failed = samples.iter().filter(|s| s.error.is_err()).count();
    let mut out = format!(
        "full law's vibration poles, achieved against designed, at {} random configurations \
         (seed {seed}) at e = 0: worst distance {worst:.3e}{}\n",
        samples.len(),
        if failed > 0 {
            format!(", {failed} without a design")
        } else {
            String::new()
        }
    );
    for s in samples {
        let th: Vec<String> = s.theta.iter().map(|x| format!("{x:+.4}")).collect();
        match &s.error {
            Ok(e) => out.push_str(&format!("  theta [{}]: {e:.3e}\n", th.join(" "))),
            Err(why) => out.push_str(&format!("  theta [{}]: {why}\n", th.join(" "))),
        }
    }
    out
}
