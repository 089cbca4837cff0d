//! The recursive path's forward dynamics by the articulated-body algorithm
//! (codegen/src/recursive/articulated.rs) against the LDLᵀ of the recursive M, h and g (the
//! same kinematics, `chain.forward_dynamics = "ldlt"`): q̈ at random states with random joint
//! forces and shifts, through the interpreter, to 1e-12 normwise relative, on every shipped
//! chain spec the recursion applies to and on random chains (joints, fixed frames, beams of
//! one to three deflections, bodies with inertia, rotors); and a pivot that vanishes is the
//! same typed `Singular` on both.

use flebot_codegen::interp::{var_values_with, Interpreter};
use flebot_codegen::{derive, Model};
use flebot_model_spec::{ForwardMethod, Spec};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};

const TOL: f64 = 1e-12;

fn with(spec: &Spec, method: ForwardMethod) -> Result<Model, String> {
    let mut s = spec.clone();
    s.chain.as_mut().expect("a chain spec").forward = Some(method);
    derive(&s, &Default::default()).map_err(|e| e.to_string())
}

fn load(name: &str, text: &str) -> Spec {
    flebot_model_spec::load(name, text).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn shipped(file: &str, cayley: bool) -> Spec {
    let path = format!("{}/../models/{file}", env!("CARGO_MANIFEST_DIR"));
    let mut text = std::fs::read_to_string(&path).unwrap();
    if cayley {
        text = text.replacen("\n[chain]\n", "\n[chain]\nbeam_rotation = \"cayley\"\n", 1);
    }
    load(&path, &text)
}

/// The worst normwise relative difference of q̈ between the two methods at `states` random
/// states (θ in ±π, e in ±`e_max`, rates in ±2, forces in ±5, shifts in [0, 0.1)).
fn worst(spec: &Spec, states: usize, e_max: f64, seed: u64) -> f64 {
    let aba = with(spec, ForwardMethod::Articulated).unwrap();
    let ldlt = with(spec, ForwardMethod::Ldlt).unwrap();
    assert!(aba.dynamics.is_recursive(), "{}", spec.name);
    let (ia, il) = (Interpreter::new(&aba), Interpreter::new(&ldlt));
    let (pa, pl) = (
        ia.program("forward_dynamics").unwrap(),
        il.program("forward_dynamics").unwrap(),
    );
    let mut rng = SmallRng::seed_from_u64(seed);
    let (n_r, n_f) = (spec.n_r(), spec.n_f());
    let mut worst = 0.0f64;
    for _ in 0..states {
        let mut r =
            |n: usize, s: f64| -> Vec<f64> { (0..n).map(|_| rng.random_range(-s..s)).collect() };
        let (th, e, thd, ed) = (r(n_r, 3.1), r(n_f, e_max), r(n_r, 2.0), r(n_f, 0.1));
        let (f_th, f_e, s_th, s_e) = (r(n_r, 5.0), r(n_f, 5.0), r(n_r, 0.05), r(n_f, 0.05));
        let arg = |a: &str| -> Option<f64> {
            let (name, rest) = a.split_once('[')?;
            let i: usize = rest.trim_end_matches(']').parse().ok()?;
            match name {
                "f_theta" => f_th.get(i).copied(),
                "f_e" => f_e.get(i).copied(),
                "shift_theta" => s_th.get(i).map(|x| x + 0.05),
                "shift_e" => s_e.get(i).map(|x| x + 0.05),
                _ => None,
            }
        };
        let param = |n: &str| spec.parameter(n).map(|p| p.value);
        let va = var_values_with(&aba, &th, &e, &thd, &ed, &param, &arg);
        let vl = var_values_with(&ldlt, &th, &e, &thd, &ed, &param, &arg);
        let (oa, ol) = (pa.eval::<f64>(&va).unwrap(), pl.eval::<f64>(&vl).unwrap());
        let flat = |o: &[flebot_codegen::interp::Value<f64>]| -> Vec<f64> {
            o.iter().flat_map(|m| m.data.clone()).collect()
        };
        let (a, l) = (flat(&oa), flat(&ol));
        let scale = a.iter().chain(&l).fold(0.0f64, |m, v| m.max(v.abs()));
        let diff = a
            .iter()
            .zip(&l)
            .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
        assert!(
            scale > 0.0 && diff.is_finite(),
            "{}: {a:?} {l:?}",
            spec.name
        );
        worst = worst.max(diff / scale);
    }
    worst
}

#[test]
fn shipped_chains_articulated_equals_ldlt() {
    for (file, cayley, e_max) in [
        ("arm6.toml", false, 0.0),
        ("ur5.toml", false, 0.0),
        ("panda.toml", false, 0.0),
        ("iiwa.toml", false, 0.0),
        ("ur5_flex.toml", false, 0.05),
        ("panda_flex.toml", false, 0.05),
        ("arm3_flex.toml", true, 0.05),
    ] {
        let spec = shipped(file, cayley);
        if !flebot_codegen::recursive::choose(&spec)
            .unwrap()
            .is_recursive()
        {
            panic!("{file}: expected on the recursive path");
        }
        let w = worst(&spec, 8, e_max, 3);
        eprintln!("{file}: worst {w:e}");
        assert!(w <= TOL, "{file}: {w:e}");
    }
}

#[test]
fn random_chains_articulated_equals_ldlt() {
    let mut rng = SmallRng::seed_from_u64(25);
    let mut compared = 0;
    let count = 16;
    for i in 0..count {
        let text = super::recursive::random_chain(&mut rng, 3, i % 4 != 0);
        let spec = load(&format!("random{i}.toml"), &text);
        // A random tree may leave a joint off the tip's path (no tick): both methods are
        // refused alike (the refusal is not the forward dynamics').
        match (
            with(&spec, ForwardMethod::Articulated),
            with(&spec, ForwardMethod::Ldlt),
        ) {
            (Err(a), Err(b)) => {
                assert_eq!(a, b, "random chain {i}\n{text}");
                continue;
            }
            (Ok(_), Ok(_)) => {}
            (a, b) => panic!("random chain {i}: {:?} {:?}\n{text}", a.err(), b.err()),
        }
        let w = worst(&spec, 4, 0.05, 100 + i as u64);
        eprintln!(
            "random chain {i}: {} + {}: worst {w:e}",
            spec.n_r(),
            spec.n_f()
        );
        assert!(w <= TOL, "random chain {i}: {w:e}\n{text}");
        compared += 1;
    }
    assert!(
        compared * 2 >= count,
        "only {compared} of {count} random chains derived"
    );
}

/// A link that carries nothing, at the end of the chain, with no rotor and no shift: M is
/// singular there, and both methods say so, typed, naming the pivot of its coordinate.
#[test]
fn a_vanishing_pivot_is_singular_on_both() {
    let path = format!("{}/../models/ur5.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let spec = load(&path, &text);
    let last = spec.n_r() - 1;
    for method in [ForwardMethod::Articulated, ForwardMethod::Ldlt] {
        let mut s = spec.clone();
        // Every body off the last joint's link: its pivot is its rotor alone (zero).
        let frame = s
            .chain
            .as_ref()
            .unwrap()
            .frames
            .iter()
            .rev()
            .find(|f| matches!(f.kind, flebot_model_spec::FrameKind::Revolute { .. }));
        let frame = frame.unwrap().name.clone();
        let before: Vec<String> = s.bodies.iter().map(|b| b.name.clone()).collect();
        s.bodies
            .retain(|b| !on_or_after(&spec, b.frame.as_deref(), &frame));
        assert!(s.bodies.len() < before.len(), "no body to take off");
        s.chain.as_mut().unwrap().forward = Some(method);
        let m = derive(&s, &Default::default()).unwrap_or_else(|e| panic!("{method:?}: {e}"));
        let ip = Interpreter::new(&m);
        let p = ip.program("forward_dynamics").unwrap();
        let param = |n: &str| s.parameter(n).map(|p| p.value);
        let th = vec![0.3; s.n_r()];
        let vars = var_values_with(&m, &th, &[], &th, &[], &param, &|_| None);
        let err = p.eval::<f64>(&vars).unwrap_err();
        assert_eq!(err.matrix, "M(q) + diag(shift)", "{method:?}");
        assert_eq!(err.pivot, last + 1, "{method:?}: {err}");
    }
}

/// Whether frame `f` is `frame` or comes after it in the chain (a descendant: the chains
/// shipped are serial).
fn on_or_after(spec: &Spec, f: Option<&str>, frame: &str) -> bool {
    let frames = &spec.chain.as_ref().unwrap().frames;
    let pos = |n: &str| frames.iter().position(|x| x.name == n);
    match (f.and_then(pos), pos(frame)) {
        (Some(a), Some(b)) => a >= b,
        _ => false,
    }
}

/// The key is read, and a value it does not know is a typed error naming it.
#[test]
fn forward_dynamics_key() {
    let path = format!("{}/../models/ur5.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let with_key = |v: &str| {
        text.replacen(
            "\n[chain]\n",
            &format!("\n[chain]\nforward_dynamics = {v}\n"),
            1,
        )
    };
    let s = load(&path, &with_key("\"ldlt\""));
    assert_eq!(s.chain.unwrap().forward, Some(ForwardMethod::Ldlt));
    let s = load(&path, &with_key("\"articulated\""));
    assert_eq!(s.chain.unwrap().forward, Some(ForwardMethod::Articulated));
    let e = flebot_model_spec::load(&path, &with_key("\"fast\"")).unwrap_err();
    assert!(
        e.to_string().contains("chain.forward_dynamics must be"),
        "{e}"
    );
}
