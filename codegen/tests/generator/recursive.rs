//! The recursive path (codegen/src/recursive.rs) against the Lagrangian path on the same
//! kinematics: every function both derive, at random states, through the interpreter, to
//! 1e-12 normwise relative; on every shipped chain spec the recursion applies to and on
//! random chains (joints with arbitrary axes and origins, fixed frames, beams, point bodies
//! and bodies with full inertia tensors, rotors).
//!
//! The random chains are small by default (CI); `cargo test -p flebot-codegen --release
//! --test generator recursive:: -- --ignored` runs bigger ones.

use flebot_codegen::interp::{var_values_with, Interpreter};
use flebot_codegen::{derive, Model};
use flebot_model_spec::{DynamicsPath, Spec};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};

const TOL: f64 = 1e-12;

fn load(name: &str, text: &str) -> Spec {
    flebot_model_spec::load(name, text).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn try_path(spec: &Spec, path: DynamicsPath) -> Result<Model, String> {
    let mut s = spec.clone();
    s.chain.as_mut().expect("a chain spec").dynamics = Some(path);
    derive(&s, &Default::default()).map_err(|e| e.to_string())
}

fn with_path(spec: &Spec, path: DynamicsPath) -> Model {
    try_path(spec, path).unwrap_or_else(|e| panic!("{}: {e}", spec.name))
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

/// A shipped spec with its beams turned by proper rotations (`beam_rotation = "cayley"`).
fn cayley(file: &str) -> Spec {
    let path = format!("{}/../models/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let text = text.replacen("\n[chain]\n", "\n[chain]\nbeam_rotation = \"cayley\"\n", 1);
    load(&path, &text)
}

#[test]
fn arm3_flex_keeps_the_lagrangian_path_without_proper_rotations() {
    let spec = shipped("arm3_flex.toml");
    let c = flebot_codegen::recursive::choose(&spec).unwrap();
    assert!(
        !c.is_recursive() && c.reason.contains("beam_rotation"),
        "{c:?}"
    );
    // Asking for the recursion there is an error that says why.
    let mut s = spec.clone();
    s.chain.as_mut().unwrap().dynamics = Some(DynamicsPath::Recursive);
    let e = flebot_codegen::recursive::choose(&s)
        .unwrap_err()
        .to_string();
    assert!(e.contains("a2_beam") && e.contains("cayley"), "{e}");
    // FLEBOT II as a chain: first-order kinematics.
    let c = flebot_codegen::recursive::choose(&shipped("flebot2_chain.toml")).unwrap();
    assert!(
        !c.is_recursive() && c.reason.contains("deflection_order"),
        "{c:?}"
    );
}

#[test]
fn arm3_flex_recursive_equals_lagrange() {
    let (w, at) = worst(&cayley("arm3_flex.toml"), 16, 0.05, 2);
    eprintln!("worst {w:e} {at}");
    assert!(w <= TOL, "{w:e} {at}");
}

/// A random chain spec: `n` movable elements (revolute joints with arbitrary axes and
/// origins, and beams of one to three deflections, "free" or with a nonlinear rotation of
/// their own deflections), fixed frames between them, a tree (a parent anywhere before), point
/// bodies and bodies with full inertia tensors on joints, beams, fixed frames and the base,
/// rotors, gravity in any direction.
pub(super) fn random_chain(rng: &mut SmallRng, n: usize, beams: bool) -> String {
    let mut u = |a: f64, b: f64| rng.random_range(a..b);
    let mut frames: Vec<String> = vec!["base".into()];
    let (mut joints, mut defl) = (Vec::new(), Vec::new());
    let mut chain = String::new();
    let mut bodies = String::new();
    let mut k = 0;
    while joints.len() + defl.len() < n || joints.is_empty() {
        k += 1;
        let parent = frames[frames.len() - 1 - (u(0.0, 1.0) * 1.6) as usize % frames.len()].clone();
        let xyz = format!(
            "['{:.3} * m_', '{:.3} * m_', '{:.3} * m_']",
            u(-0.3, 0.3),
            u(-0.3, 0.3),
            u(-0.3, 0.3)
        );
        let rpy = format!(
            "['{:.3}', '{:.3}', '{:.3}']",
            u(-3.0, 3.0),
            u(-1.5, 1.5),
            u(-3.0, 3.0)
        );
        if u(0.0, 1.0) < 0.3 {
            let name = format!("f{k}");
            chain += &format!("[[chain.fixed]]\nname = \"{name}\"\nparent = \"{parent}\"\norigin = {{ xyz = {xyz}, rpy = {rpy} }}\n\n");
            frames.push(name);
        } else if beams && u(0.0, 1.0) < 0.35 {
            let name = format!("b{k}");
            chain += &random_beam(&mut u, &name, &parent, &mut defl);
            frames.push(name);
        } else {
            let name = format!("j{k}");
            let axis = match (u(0.0, 1.0) * 4.0) as usize {
                0 => "[0, 0, 1]".to_string(),
                1 => "[1, 0, 0]".to_string(),
                2 => "[0, -1, 0]".to_string(),
                _ => format!(
                    "[{:.2}, {:.2}, {:.2}]",
                    u(-1.0, 1.0),
                    u(-1.0, 1.0),
                    u(0.1, 1.0)
                ),
            };
            chain += &format!("[[chain.joints]]\nname = \"{name}\"\nparent = \"{parent}\"\norigin = {{ xyz = {xyz}, rpy = {rpy} }}\naxis = {axis}\n\n");
            joints.push(name.clone());
            frames.push(name);
        }
    }
    // Bodies: one on every frame but the first fixed ones, a few more anywhere (the base too).
    for (i, f) in frames
        .iter()
        .enumerate()
        .skip(1)
        .chain([(0, &"base".to_string())])
    {
        let m = u(0.2, 3.0);
        let off = format!(
            "['{:.3} * m_', '{:.3} * m_', '{:.3} * m_']",
            u(-0.2, 0.2),
            u(-0.2, 0.2),
            u(-0.2, 0.2)
        );
        let inertia = if u(0.0, 1.0) < 0.7 {
            // A = diagonal + small off-diagonal: symmetric positive definite.
            let (a, b, c) = (u(0.01, 0.05), u(0.01, 0.05), u(0.01, 0.05));
            let (x, y, z) = (u(-0.004, 0.004), u(-0.004, 0.004), u(-0.004, 0.004));
            let e = |v: f64| format!("'{v:.4} * kgm2'");
            let (a, b, c, x, y, z) = (e(a), e(b), e(c), e(x), e(y), e(z));
            format!("inertia = [[{a}, {x}, {y}], [{x}, {b}, {z}], [{y}, {z}, {c}]]\n")
        } else {
            String::new()
        };
        bodies += &format!("[[bodies]]\nname = \"body{i}\"\nmass = '{m:.3} * kg_'\nframe = \"{f}\"\nposition = {off}\n{inertia}\n");
    }
    let q = |v: &[String]| {
        v.iter()
            .map(|s| format!("\"{s}\""))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let rotors: Vec<String> = joints
        .iter()
        .map(|_| format!("'{:.3} * kgm2'", u(0.0, 0.2)))
        .collect();
    let poles: Vec<String> = defl.iter().map(|_| "[0.9, 0.1]".to_string()).collect();
    // The tip: an offset from the last movable element.
    let last = joints.iter().chain(&defl).count();
    let _ = last;
    let mover = frames
        .iter()
        .rev()
        .find(|f| f.starts_with('j') || f.starts_with('b'))
        .cloned()
        .unwrap_or_default();
    chain += &format!(
        "[[chain.fixed]]\nname = \"tool\"\nparent = \"{mover}\"\norigin = {{ xyz = ['{:.3} * m_', '{:.3} * m_', '{:.3} * m_'] }}\n\n",
        u(0.05, 0.3), u(-0.1, 0.1), u(-0.1, 0.1)
    );
    let tip = "tool";
    format!(
        "[model]\nname = \"random\"\n[coordinates]\njoints = [{}]\ndeflections = [{}]\n[parameters]\nm_ = {{ value = 1.0, unit = \"m\" }}\nrad_ = {{ value = 1.0, unit = \"rad\" }}\nNpm = {{ value = 1.0, unit = \"N/m\" }}\nkg_ = {{ value = 1.0, unit = \"kg\" }}\nkgm2 = {{ value = 1.0, unit = \"kg*m^2\" }}\nNm2 = {{ value = 1.0, unit = \"N*m^2\" }}\nms2 = {{ value = 1.0, unit = \"m/s^2\" }}\n[chain]\ntip = \"{tip}\"\nbeam_rotation = \"cayley\"\n\n{chain}{bodies}[rotors]\ninertia = [{}]\n[energy]\ngravity = ['{:.2} * ms2', '{:.2} * ms2', '{:.2} * ms2']\n[controller]\nTs = {{ value = 0.01, unit = \"s\" }}\nscale = 'Npm'\npoles = [{}]\nKP = [1.0, 1.0, 1.0]\nKI = [1.0, 1.0, 1.0]\n",
        q(&joints),
        q(&defl),
        rotors.join(", "),
        u(-5.0, 5.0), u(-5.0, 5.0), u(-10.0, 0.0),
        poles.join(", "),
    )
}

/// One random beam's `[[chain.beams]]` entry; its deflections are pushed onto `defl`.
fn random_beam(
    u: &mut impl FnMut(f64, f64) -> f64,
    name: &str,
    parent: &str,
    defl: &mut Vec<String>,
) -> String {
    let len = u(0.2, 0.6);
    let mut d = String::new();
    let mut owned = Vec::new();
    for key in ["y", "z", "twist"] {
        // One twisting beam at most: the unit analysis refuses two in series (rad²
        // beside rad), as it did before the recursion.
        let twisted = defl.iter().any(|d: &String| d.ends_with("_twist"));
        if key == "twist" && twisted && !owned.is_empty() {
            continue;
        }
        if u(0.0, 1.0) < 0.6
            || (key == "twist" && owned.is_empty() && !twisted)
            || (key == "z" && owned.is_empty() && twisted)
        {
            let c = format!("{name}_{key}");
            d += &format!("{key} = \"{c}\", ");
            let unitless = if key == "twist" {
                format!("({c} / rad_)")
            } else {
                format!("({c} / m_)")
            };
            owned.push((key, unitless));
            defl.push(c);
        }
    }
    let rot = if u(0.0, 1.0) < 0.5 {
        "\"free\"".to_string()
    } else {
        // A nonlinear rotation of the beam's own deflections.
        let c = |i: usize| owned[i % owned.len()].1.clone();
        format!(
            "['{:.2} * {} + 0.3 * {} * {}', '{:.2} * {}', '{:.2} * {} - 0.5 * pow({}, 2)']",
            u(-2.0, 2.0),
            c(0),
            c(1),
            c(2),
            u(-4.0, 4.0),
            c(1),
            u(-4.0, 4.0),
            c(2),
            c(0)
        )
    };
    format!(
        "[[chain.beams]]\nname = \"{name}\"\nparent = \"{parent}\"\nlength = '{len:.3} * m_'\ndeflections = {{ {} }}\nrotation = {rot}\nei = {{ y = '{:.1} * Nm2', z = '{:.1} * Nm2' }}\ngj = '{:.1} * Nm2'\n\n",
        d.trim_end_matches(", "),
        u(5.0, 50.0), u(5.0, 50.0), u(5.0, 50.0),
    )
}

fn random_chains(count: usize, n: usize, seed: u64) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut compared = 0;
    for i in 0..count {
        let text = random_chain(&mut rng, n, i % 4 != 0);
        let spec = flebot_model_spec::load(&format!("random{i}.toml"), &text)
            .unwrap_or_else(|e| panic!("random chain {i}:\n{text}\n{e}"));
        // A random tree may leave a joint off the tip's path (J_θ singular everywhere, so no
        // tick): both paths must refuse it alike.
        match (
            try_path(&spec, DynamicsPath::Recursive),
            try_path(&spec, DynamicsPath::Lagrange),
        ) {
            (Err(a), Err(b)) => {
                assert_eq!(a, b, "random chain {i}: the paths fail differently\n{text}");
                continue;
            }
            (Ok(_), Ok(_)) => {}
            (a, b) => panic!(
                "random chain {i}: one path fails: {:?} {:?}\n{text}",
                a.err(),
                b.err()
            ),
        }
        let (w, at) = worst(&spec, 4, 0.05, seed + i as u64);
        eprintln!(
            "random chain {i}: {} joints, {} deflections, worst {w:e}",
            spec.n_r(),
            spec.n_f()
        );
        assert!(w <= TOL, "random chain {i}: {w:e} at {at}\n{text}");
        compared += 1;
    }
    assert!(
        compared * 3 >= count * 2,
        "only {compared} of {count} random chains derived"
    );
}

#[test]
fn random_small_chains_recursive_equal_lagrange() {
    random_chains(12, 3, 7);
}

/// `cargo test -p flebot-codegen --release --test generator recursive:: -- --ignored`
#[test]
#[ignore = "bigger random chains (about a minute in release)"]
fn random_bigger_chains_recursive_equal_lagrange() {
    random_chains(40, 6, 11);
}
