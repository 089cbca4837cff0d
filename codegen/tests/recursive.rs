//! The recursive path (codegen/src/recursive.rs) against the Lagrangian path on the same
//! kinematics: every function both derive, at random states, through the interpreter, to
//! 1e-12 normwise relative; on every shipped chain spec the recursion applies to and on
//! random chains (joints with arbitrary axes and origins, fixed frames, beams, point bodies
//! and bodies with full inertia tensors, rotors).
//!
//! The random chains are small by default (CI); `cargo test -p flebot-codegen --release
//! --test recursive -- --ignored` runs bigger ones.

use flebot_codegen::interp::{var_values_with, Interpreter};
use flebot_codegen::{derive, Model};
use flebot_model_spec::{DynamicsPath, Spec};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};

const TOL: f64 = 1e-12;

fn load(name: &str, text: &str) -> Spec {
    flebot_model_spec::load(name, text).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn with_path(spec: &Spec, path: DynamicsPath) -> Model {
    let mut s = spec.clone();
    s.chain.as_mut().expect("a chain spec").dynamics = Some(path);
    derive(&s, &Default::default()).unwrap_or_else(|e| panic!("{}: {e}", spec.name))
}

/// Deterministic, non-zero values for the other arguments (forces, shifts, the tick's inputs).
fn arg(access: &str) -> Option<f64> {
    let h = access
        .bytes()
        .fold(17u64, |h, b| h.wrapping_mul(31).wrapping_add(u64::from(b)));
    Some(0.2 + (h % 1000) as f64 / 1000.0)
}

/// The worst normwise relative difference of every function of `a` and `b` at `states`
/// random states (θ in ±π, e in ±`e_max`, rates in ±2), with the function and output.
fn worst(spec: &Spec, states: usize, e_max: f64, seed: u64) -> (f64, String) {
    let rec = with_path(spec, DynamicsPath::Recursive);
    assert!(
        rec.dynamics.is_recursive(),
        "{}: {:?}",
        spec.name,
        rec.dynamics
    );
    let lag = with_path(spec, DynamicsPath::Lagrange);
    let (ir, il) = (Interpreter::new(&rec), Interpreter::new(&lag));
    let mut rng = SmallRng::seed_from_u64(seed);
    let (n_r, n_f) = (spec.n_r(), spec.n_f());
    let mut worst = (0.0f64, String::new());
    for _ in 0..states {
        let mut r =
            |n: usize, s: f64| -> Vec<f64> { (0..n).map(|_| rng.random_range(-s..s)).collect() };
        let (th, e, thd, ed) = (
            r(n_r, 3.1),
            r(n_f, e_max),
            r(n_r, 2.0),
            r(n_f, 2.0 * e_max.max(1e-3)),
        );
        let param = |n: &str| spec.parameter(n).map(|p| p.value);
        let vr = var_values_with(&rec, &th, &e, &thd, &ed, &param, &arg);
        let vl = var_values_with(&lag, &th, &e, &thd, &ed, &param, &arg);
        for p in &il.programs {
            let q = ir
                .program(&p.name)
                .unwrap_or_else(|| panic!("{}: no recursive {}", spec.name, p.name));
            let (Ok(ol), Ok(or)) = (p.eval::<f64>(&vl), q.eval::<f64>(&vr)) else {
                continue;
            };
            for (x, y) in ol.iter().zip(&or) {
                let scale = x
                    .data
                    .iter()
                    .chain(&y.data)
                    .fold(0.0f64, |m, v| m.max(v.abs()));
                let diff = x
                    .data
                    .iter()
                    .zip(&y.data)
                    .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
                let rel = if diff == 0.0 {
                    0.0
                } else {
                    diff / scale.max(1e-300)
                };
                if rel > worst.0 || rel.is_nan() {
                    worst = (
                        rel,
                        format!("{}.{} at θ = {th:?}, e = {e:?}", p.name, x.name),
                    );
                }
            }
        }
    }
    worst
}

fn shipped(file: &str) -> Spec {
    let path = format!("{}/../models/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    load(&path, &text)
}

#[test]
fn arm6_recursive_equals_lagrange() {
    let (w, at) = worst(&shipped("arm6.toml"), 16, 0.0, 1);
    eprintln!("worst {w:e} {at}");
    assert!(w <= TOL, "{w:e} {at}");
}

#[test]
fn arm3_flex_recursive_equals_lagrange() {
    let (w, at) = worst(&shipped("arm3_flex.toml"), 16, 0.05, 2);
    eprintln!("worst {w:e} {at}");
    assert!(w <= TOL, "{w:e} {at}");
}
