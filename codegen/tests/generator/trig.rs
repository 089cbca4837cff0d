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
        include_str!("../../../models/flebot2.toml"),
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
    // the SVD route elsewhere (tests/model/control_terms.rs); here, R is the same at two θ1.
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

/// Evaluate one root at (θ, e) = (vars) with the interpreter.
fn eval_root(g: &Graph, root: flebot_codegen::ir::Id, vars: &[f64]) -> f64 {
    Program::from_roots(
        g,
        "x",
        &[Input::Theta, Input::E],
        &[("v".into(), 1, 1, vec![root])],
        &[],
    )
    .eval::<f64>(vars)
    .unwrap()[0]
        .data[0]
}

#[test]
fn extreme_coefficients_are_not_folded_into_infinities_or_zeros() {
    // (1e200 a)(1e200 b) + (sin² t + cos² t): expanding would multiply the coefficients to
    // 1e400 = inf (and 1e-200 · 1e-200 to 0); the rewrite must keep such products as they are.
    for c in [1e200, 1e-200] {
        let mut g = Graph::new();
        let t = g.var("t", VarKind::Joint(0));
        let a = g.var("a", VarKind::Deflection(0));
        let b = g.var("b", VarKind::Deflection(1));
        let k = g.constant(c);
        let ka = g.mul(k, a);
        let kb = g.mul(k, b);
        let p = g.mul(ka, kb);
        let (s, co) = (g.sin(t), g.cos(t));
        let (ss, cc) = (g.mul(s, s), g.mul(co, co));
        let one = g.add(ss, cc);
        let r = g.add(p, one);
        let out = flebot_codegen::trig::simplify(&mut g, &[r]);
        let (x, y) = (1.0 / c, 2.0 / c);
        let vars = [0.4, x, y];
        let before = eval_root(&g, r, &vars);
        let after = eval_root(&g, out[0], &vars);
        assert!(
            before.is_finite() && (before - 3.0).abs() < 1e-12,
            "{before}"
        );
        assert!(
            (after - before).abs() <= 1e-14 * before.abs(),
            "c = {c:e}: {before} became {after}"
        );
    }
}

#[test]
fn constants_that_cancel_to_round_off_are_zero() {
    // 0.1 + 0.2 - 0.3 is 5.6e-17 in floating point, a residue of the order of folding: the
    // graph folds it to exactly 0. A difference well above round-off is kept.
    let mut g = Graph::new();
    let (a, b, c) = (g.constant(0.1), g.constant(0.2), g.constant(0.3));
    let ab = g.add(a, b);
    let r = g.sub(ab, c);
    assert_eq!(g.as_const(r), Some(0.0));
    let d = g.constant(0.3 + 1e-12);
    let r2 = g.sub(d, c);
    assert!(g.as_const(r2).is_some_and(|x| (x - 1e-12).abs() < 1e-16));
}

/// No pivot check of a shipped arm is a constant in disguise: a pivot that the round-off
/// residue of a structural zero makes depend on the coordinates (K22(θ, 0) with a
/// −1.1e-13·cos θ3 off the diagonal has a pivot K33 − (1e-13 cos θ3)²/K22) would be checked on
/// every call although it never changes. Each guard is evaluated at 40 states (the parameters
/// symbolic or folded, every variable in [0.2, 1.2] along a Weyl sequence); a guard whose
/// value does not move by more than 1e-9 relative is such a check.
#[test]
fn no_pivot_check_is_constant() {
    let specs = [
        ("flebot2.toml", include_str!("../../../models/flebot2.toml")),
        ("planar2.toml", include_str!("../../../models/planar2.toml")),
        (
            "arm.toml",
            include_str!("../../../examples/own-arm/arm.toml"),
        ),
    ];
    for (name, text) in specs {
        let spec = flebot_model_spec::load(name, text).unwrap();
        let runtime: std::collections::BTreeSet<String> = spec
            .parameters
            .iter()
            .filter(|p| p.runtime)
            .map(|p| p.name.clone())
            .collect();
        for symbolic in [runtime, Default::default()] {
            let model = derive(&spec, &flebot_codegen::Options { symbolic }).unwrap();
            let n = model.graph.vars().len();
            let mut checked = 0;
            for f in &model.functions {
                for gd in &f.guards {
                    let values: Vec<f64> = (0..40)
                        .map(|k| {
                            let vars: Vec<f64> = (0..n)
                                .map(|i| {
                                    let x = (k * n + i) as f64 * 0.618_033_988_749_895;
                                    0.2 + (x - x.floor())
                                })
                                .collect();
                            eval_root(&model.graph, gd.node, &vars)
                        })
                        .collect();
                    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
                    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                    assert!(
                        hi - lo > 1e-9 * hi.abs().max(lo.abs()),
                        "{name}: {} checks pivot {} of {} although it is {lo:e} at every state",
                        f.name,
                        gd.pivot,
                        gd.matrix
                    );
                    checked += 1;
                }
            }
            assert!(checked > 0, "{name}: no pivot checks at all");
        }
    }
}

/// No output of a shipped arm's functions (the spec's run-time parameters symbolic, or all
/// folded) computes with a constant within round-off of zero: such a residue (FLEBOT II's
/// potential had -1.1e-13·ey2·ey3, the K22_0(3,2) -1.1e-13·cos θ3) costs operations
/// and turns structural zeros into run-time work. (The pivot tolerance 1e-12 of the
/// guards is deliberate; guards are not outputs.)
#[test]
fn shipped_models_have_no_round_off_constants() {
    let specs = [
        ("flebot2.toml", include_str!("../../../models/flebot2.toml")),
        ("planar2.toml", include_str!("../../../models/planar2.toml")),
        (
            "arm.toml",
            include_str!("../../../examples/own-arm/arm.toml"),
        ),
    ];
    for (name, text) in specs {
        let spec = flebot_model_spec::load(name, text).unwrap();
        let runtime = spec.parameters.iter().filter(|p| p.runtime);
        for symbolic in [
            runtime.map(|p| p.name.clone()).collect(),
            Default::default(),
        ] {
            let model =
                flebot_codegen::derive(&spec, &flebot_codegen::Options { symbolic }).unwrap();
            for f in &model.functions {
                let roots: Vec<flebot_codegen::Id> = f
                    .outputs
                    .iter()
                    .flat_map(|o| o.mat.data.iter().copied())
                    .collect();
                for id in model.graph.schedule(&roots) {
                    if let Some(c) = model.graph.as_const(id) {
                        assert!(
                            c == 0.0 || c.abs() > 1e-9,
                            "{name}: {} computes with the constant {c:e}",
                            f.name
                        );
                    }
                }
            }
        }
    }
}
