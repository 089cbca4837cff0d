//! A parameter kept symbolic (a run-time input, here the payload mass) gives, at its spec
//! value, the same numbers as the folded model, and different ones at another value; emission
//! refuses it with a clear error (run-time parameters are not emitted yet).

use std::collections::BTreeSet;

use flebot_codegen::interp::var_values;
use flebot_codegen::{derive, Interpreter, Options};

fn eval_all(model: &flebot_codegen::Model, mp: f64) -> Vec<(String, Vec<f64>)> {
    let interp = Interpreter::new(model);
    let theta = [0.3, 1.0, -1.2];
    let e = [0.01, -0.005, 0.004, 0.012];
    let td = [0.5, -0.4, 1.1];
    let ed = [0.02, -0.1, 0.05, 0.03];
    let vars = var_values(model, &theta, &e, &td, &ed, &|n| (n == "mp").then_some(mp));
    let mut out = Vec::new();
    for p in &interp.programs {
        for v in p.eval::<f64>(&vars).expect("regular configuration") {
            out.push((format!("{}.{}", p.name, v.name), v.data));
        }
    }
    out
}

#[test]
fn symbolic_payload_matches_folded_and_varies() {
    let spec = flebot_model_spec::load(
        "models/flebot2.toml",
        include_str!("../../../models/flebot2.toml"),
    )
    .unwrap();
    let folded = derive(&spec, &Options::default()).unwrap();
    let symbolic = derive(
        &spec,
        &Options {
            symbolic: BTreeSet::from(["mp".to_string()]),
        },
    )
    .unwrap();
    assert!(symbolic.graph.vars().iter().any(|v| v.name == "mp"));
    let mp = spec.parameter("mp").unwrap().value;
    let a = eval_all(&folded, mp);
    let b = eval_all(&symbolic, mp);
    assert_eq!(a.len(), b.len());
    for ((na, va), (nb, vb)) in a.iter().zip(&b) {
        assert_eq!(na, nb);
        let scale = va.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        for (x, y) in va.iter().zip(vb) {
            assert!(
                (x - y).abs() <= 1e-12 * scale,
                "{na}: folded {x} vs symbolic {y}"
            );
        }
    }
    // Another payload changes the mass matrix but not the stiffness.
    let c = eval_all(&symbolic, 0.6);
    let get = |v: &[(String, Vec<f64>)], n: &str| v.iter().find(|(k, _)| k == n).unwrap().1.clone();
    assert_ne!(get(&b, "mass_matrix.M22"), get(&c, "mass_matrix.M22"));
    assert_eq!(get(&b, "stiffness.K22"), get(&c, "stiffness.K22"));
}

#[test]
fn emission_of_a_symbolic_parameter_is_a_run_time_field() {
    // Emission of a model derived with `mp` symbolic: once an error ("emission of run-time
    // parameters is not supported"), now a field of `Params` read through `Model::d`.
    let spec = flebot_model_spec::load(
        "models/flebot2.toml",
        include_str!("../../../models/flebot2.toml"),
    )
    .unwrap();
    let model = derive(
        &spec,
        &Options {
            symbolic: BTreeSet::from(["mp".to_string()]),
        },
    )
    .unwrap();
    let (code, counts) = flebot_codegen::Config::new()
        .emit(&model, "flebot2.toml")
        .unwrap();
    assert!(code.contains("pub struct Params {") && code.contains("pub mp: f64,"));
    assert!(
        code.contains("let p_mp: f64 = p.mp;"),
        "mp read once, in derived()"
    );
    assert!(
        code.contains("self.d["),
        "the functions read the hoisted values"
    );
    assert!(counts["set_params"].total() > 0);
    // A parameter that feeds a compile-time setting cannot be a run-time one.
    let model = derive(
        &spec,
        &Options {
            symbolic: BTreeSet::from(["Psi1".to_string()]),
        },
    )
    .unwrap();
    let err = flebot_codegen::Config::new()
        .emit(&model, "flebot2.toml")
        .unwrap_err();
    assert!(
        err.to_string()
            .contains("actuators.psi reads a run-time parameter"),
        "{err}"
    );
}
