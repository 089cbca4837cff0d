//! What the URDF tests share: the fixtures of benches/peer/urdf, the import as
//! `flebot import-urdf` does it, and the model quantities at e = 0 through the interpreter.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use flebot_urdf::{parse_beam_rotation, parse_flexible, parse_lock, ImportOptions, UrdfError};
use serde_json::Value;

pub const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

pub fn fixture(name: &str) -> PathBuf {
    Path::new(ROOT).join("benches/peer/urdf").join(name)
}

/// `flebot import-urdf benches/peer/urdf/NAME FLAGS` through the library (the flags it takes:
/// --flexible, --lock, --name, --tip, --beam-rotation), with `edit` applied last.
pub fn import_with(
    name: &str,
    flags: &[&str],
    edit: impl FnOnce(&mut ImportOptions),
) -> Result<String, UrdfError> {
    let mut opts = ImportOptions::new(&format!("benches/peer/urdf/{name}"));
    let mut it = flags.iter();
    while let Some(f) = it.next() {
        let v = it.next().expect("a flag's value");
        match *f {
            "--flexible" => opts.flexible.push(parse_flexible(v)?),
            "--lock" => opts.lock.push(parse_lock(v)?),
            "--name" => opts.name = Some(v.to_string()),
            "--tip" => opts.tip = Some(v.to_string()),
            "--beam-rotation" => opts.cayley = parse_beam_rotation(v)?,
            other => panic!("flag {other} not handled here"),
        }
    }
    edit(&mut opts);
    let u = flebot_urdf::read(&fixture(name))?;
    Ok(flebot_urdf::import(&u, &opts)?.to_toml())
}

pub fn import(name: &str, edit: impl FnOnce(&mut ImportOptions)) -> Result<String, UrdfError> {
    import_with(name, &[], edit)
}

pub fn load(text: &str) -> flebot_model_spec::Spec {
    flebot_model_spec::load("imported.toml", text)
        .unwrap_or_else(|e| panic!("imported spec does not load:\n{e}"))
}

/// M11, h1, g1, J_theta, p at (θ, θ̇) with e = ė = 0, through the interpreter (derived once).
pub struct Quantities {
    model: flebot_codegen::Model,
    n_f: usize,
}

impl Quantities {
    pub fn new(spec: &flebot_model_spec::Spec) -> Self {
        let model = flebot_codegen::derive(spec, &Default::default()).expect("derive");
        Quantities {
            model,
            n_f: spec.n_f(),
        }
    }

    pub fn at(&self, theta: &[f64], theta_dot: &[f64]) -> Vec<(&'static str, Vec<f64>)> {
        let interp = flebot_codegen::Interpreter::new(&self.model);
        let z = vec![0.0; self.n_f];
        let vars =
            flebot_codegen::interp::var_values(&self.model, theta, &z, theta_dot, &z, &|_| None);
        [
            ("M", "mass_matrix", "M11"),
            ("h", "coriolis", "h1"),
            ("g", "gravity", "g1"),
            ("J", "jacobians", "J_theta"),
            ("p", "tip_position", "p"),
        ]
        .into_iter()
        .map(|(key, func, out)| {
            let vals = interp.program(func).unwrap().eval::<f64>(&vars).unwrap();
            let v = vals.into_iter().find(|v| v.name == out).unwrap();
            (key, v.data)
        })
        .collect()
    }
}

/// max |a − b| / max |b| (normwise relative).
pub fn rel(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let d = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let s = b.iter().map(|y| y.abs()).fold(1e-12, f64::max);
    d / s
}

pub fn flat(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(flat).collect(),
        Value::Number(n) => vec![n.as_f64().unwrap()],
        _ => panic!("not a number: {v}"),
    }
}

/// The spec against stored Pinocchio samples (`benches/peer/urdf/*.pinocchio.json`, made by
/// `benches/peer/pinocchio_peer.py`): the worst relative difference of M, h, g, J, p.
pub fn worst_against_reference(spec: &flebot_model_spec::Spec, reference: &str) -> f64 {
    let text = std::fs::read_to_string(fixture(reference)).unwrap();
    let json: Value = serde_json::from_str(&text).unwrap();
    let q = Quantities::new(spec);
    let mut worst: f64 = 0.0;
    for s in json["samples"].as_array().unwrap() {
        let ours = q.at(&flat(&s["q"]), &flat(&s["v"]));
        for (key, v) in ours {
            worst = worst.max(rel(&v, &flat(&s[key])));
        }
    }
    worst
}
