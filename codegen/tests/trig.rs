//! sin² + cos² = 1: the rewrite finds rotational symmetry, keeps values, and never costs more.

use flebot_codegen::interp::{var_values, Program};
use flebot_codegen::ir::{Graph, VarKind};
use flebot_codegen::{derive, Input};

#[test]
fn rotation_cancels_and_values_are_kept() {
    let mut g = Graph::new();
    let t = g.var("t", VarKind::Joint(0));
    let a = g.var("a", VarKind::Deflection(0));
    let b = g.var("b", VarKind::Deflection(1));
    let (s, c) = (g.sin(t), g.cos(t));
    // y = C a - S b, z = S a + C b: y² + z² = a² + b², y·z' terms cancel likewise.
    let ca = g.mul(c, a);
    let sb = g.mul(s, b);
    let y = g.sub(ca, sb);
    let sa = g.mul(s, a);
    let cb = g.mul(c, b);
    let z = g.add(sa, cb);
    let yy = g.mul(y, y);
    let zz = g.mul(z, z);
    let r = g.add(yy, zz);
    let out = flebot_codegen::trig::simplify(&mut g, &[r]);
    let tv = g.var_index(&VarKind::Joint(0)).unwrap();
    assert!(g.depends_on(r, tv));
    assert!(!g.depends_on(out[0], tv), "sin/cos of t should be gone");
    assert!(g.op_count(&out).total() < g.op_count(&[r]).total());
    for (tt, aa, bb) in [(0.3, 0.7, -1.1), (2.0, -0.2, 0.4), (-1.3, 1.5, 0.9)] {
        let prog = |root| {
            Program::from_roots(
                &g,
                "x",
                &[Input::Theta, Input::E],
                &[("v".into(), 1, 1, vec![root])],
                &[],
            )
        };
        let vars = [tt, aa, bb];
        let before = prog(r).eval::<f64>(&vars).unwrap()[0].data[0];
        let after = prog(out[0]).eval::<f64>(&vars).unwrap()[0].data[0];
        assert!(
            (before - after).abs() <= 1e-14 * before.abs().max(1.0),
            "{before} vs {after}"
        );
        assert!((after - (aa * aa + bb * bb)).abs() <= 1e-14 * after.abs().max(1.0));
    }
}

#[test]
fn nothing_to_gain_keeps_the_original() {
    let mut g = Graph::new();
    let t = g.var("t", VarKind::Joint(0));
    let s = g.sin(t);
    let two = g.constant(2.0);
    let e = g.mul(two, s);
    assert_eq!(flebot_codegen::trig::simplify(&mut g, &[e]), vec![e]);
}

#[test]
fn flebot2_fast_subsystem_does_not_depend_on_theta1() {
    // The arm is symmetric about the joint-1 axis and gravity acts along it: at e = 0, M21,
    // M22, K22, g2 and so R, the gains, G and H cannot depend on θ1, and after the rewrite the
    // generated code does not compute sin θ1 or cos θ1 for them.
    let spec = flebot_model_spec::load(
        "models/flebot2.toml",
        include_str!("../../models/flebot2.toml"),
    )
    .unwrap();
    let model = derive(&spec, &Default::default()).unwrap();
    let t1 = model.graph.var_index(&VarKind::Joint(0)).unwrap();
    for name in [
        "r_matrix",
        "m21_pinv",
        "gains",
        "fast_subsystem",
        "e_bar_gravity",
    ] {
        let f = model.function(name).unwrap();
        for root in f.roots() {
            assert!(
                !model.graph.depends_on(root, t1),
                "{name} still reads theta1"
            );
        }
    }
    // The mass matrix at (θ, e) does not either (the kinetic energy is invariant under a
    // rotation about the joint-1 axis, and the rewrite finds it at e ≠ 0 too), while the tip
    // position and the Jacobians, which turn with joint 1, do.
    for name in ["mass_matrix", "coriolis"] {
        let f = model.function(name).unwrap();
        assert!(
            f.roots().iter().all(|r| !model.graph.depends_on(*r, t1)),
            "{name} still reads theta1"
        );
    }
    for name in ["tip_position", "jacobians"] {
        let f = model.function(name).unwrap();
        assert!(f.roots().iter().any(|r| model.graph.depends_on(*r, t1)));
    }
    // And the values are those of the unsimplified expressions: the interpreter's R equals
    // the SVD route elsewhere (tests/controller.rs); here, R is the same at two θ1.
    let interp = flebot_codegen::Interpreter::new(&model);
    let prog = interp.program("r_matrix").unwrap();
    let at = |t1: f64| {
        let vars = var_values(
            &model,
            &[t1, 1.1, -1.0],
            &[0.0; 4],
            &[0.0; 3],
            &[0.0; 4],
            &|_| None,
        );
        prog.eval::<f64>(&vars).unwrap()[0].data.clone()
    };
    assert_eq!(at(0.3), at(-0.8));
}
