//! The golden modules of `tests/golden/` (see `tests/golden.rs`) compile, without a warning,
//! in a crate that names the runtime as a user's crate does (`::flebot_runtime`, the default
//! runtime path: here a dev-dependency of this crate that is the contract, `flebot-contract`,
//! under the runtime's name, since generated code needs nothing else of the runtime), and each computes what the interpreter
//! computes from its spec, bit for bit: the checked-in text is code that works, not only text
//! that matches. (A separate test target from `golden.rs`, so that golden files which no longer
//! compile can still be re-blessed.)

#![deny(warnings)]

// The golden modules name the default runtime path, `::flebot_runtime`: here the contract
// under that name, since generated code needs nothing else of the runtime.
extern crate flebot_contract as flebot_runtime;

use std::path::Path;

use flebot_codegen::{derive, interp, Interpreter, Options};
use flebot_runtime::nalgebra::{SMatrix, SVector};
use flebot_runtime::ArmModel;

mod planar2 {
    include!("golden/planar2.rs");
}
mod twoflex {
    include!("golden/twoflex.rs");
}
mod flebot2 {
    include!("golden/flebot2.rs");
}

/// (module, spec): the modules included above.
const MODULES: [(&str, &str); 3] = [
    ("planar2", "models/planar2.toml"),
    ("twoflex", "examples/own-arm/arm.toml"),
    ("flebot2", "models/flebot2.toml"),
];

/// The interpreter of the spec, derived as `Config::new()` derives it (the spec's run-time
/// parameters symbolic), and the spec's parameter values.
fn interpreter(spec: &str) -> (flebot_codegen::Model, Interpreter, flebot_model_spec::Spec) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let text = std::fs::read_to_string(root.join(spec)).unwrap();
    let spec = flebot_model_spec::load(spec, &text).unwrap();
    let symbolic = spec
        .parameters
        .iter()
        .filter(|p| p.runtime)
        .map(|p| p.name.clone())
        .collect();
    let model = derive(&spec, &Options { symbolic }).unwrap();
    let int = Interpreter::new(&model);
    (model, int, spec)
}

/// The state of the check: every coordinate away from 0, so that no term vanishes.
fn state<const N: usize>(base: f64) -> SVector<f64, N> {
    SVector::from_fn(|i, _| base + 0.1 * i as f64)
}

/// The generated `tip_position` and `mass_matrix` of `A` against the interpreter's.
fn check<A: ArmModel<R, F>, const R: usize, const F: usize>(name: &str, spec: &str) {
    let (model, int, loaded) = interpreter(spec);
    let (theta, e) = (state::<R>(0.3), state::<F>(0.01));
    let vars = interp::var_values(
        &model,
        theta.as_slice(),
        e.as_slice(),
        &[],
        &[],
        &|p: &str| {
            loaded
                .parameters
                .iter()
                .find(|q| q.name == p)
                .map(|q| q.value)
        },
    );
    let run = |f: &str| int.program(f).unwrap().eval::<f64>(&vars).unwrap();
    let arm = A::default();
    let mut p = SVector::<f64, R>::zeros();
    arm.tip_position(&theta, &e, &mut p);
    let want = &run("tip_position")[0];
    assert_eq!(want.name, "p");
    for (i, x) in p.iter().enumerate() {
        assert_eq!(x.to_bits(), want.at(i, 0).to_bits(), "{name}: p[{i}]");
    }
    let mut m11 = SMatrix::<f64, R, R>::zeros();
    let mut m12 = SMatrix::<f64, R, F>::zeros();
    let mut m21 = SMatrix::<f64, F, R>::zeros();
    let mut m22 = SMatrix::<f64, F, F>::zeros();
    arm.mass_matrix(&theta, &e, &mut m11, &mut m12, &mut m21, &mut m22);
    let got: [&[f64]; 4] = [
        m11.as_slice(),
        m12.as_slice(),
        m21.as_slice(),
        m22.as_slice(),
    ];
    for (want, got) in run("mass_matrix").iter().zip(got) {
        // The interpreter's values are row-major, nalgebra's storage column-major.
        for r in 0..want.rows {
            for c in 0..want.cols {
                let g = got[c * want.rows + r];
                assert_eq!(
                    g.to_bits(),
                    want.at(r, c).to_bits(),
                    "{name}: {}({r},{c})",
                    want.name
                );
            }
        }
    }
}

#[test]
fn golden_modules_compile_and_agree_with_the_interpreter() {
    assert_eq!(planar2::NAME, MODULES[0].0);
    assert_eq!(twoflex::NAME, MODULES[1].0);
    assert_eq!(flebot2::NAME, MODULES[2].0);
    check::<planar2::Model, 2, 1>(MODULES[0].0, MODULES[0].1);
    check::<twoflex::Model, 2, 2>(MODULES[1].0, MODULES[1].1);
    check::<flebot2::Model, 3, 4>(MODULES[2].0, MODULES[2].1);
}

/// Every golden file is included above.
#[test]
fn every_golden_file_is_compiled() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let mut files: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    files.sort();
    let mut listed: Vec<String> = MODULES.iter().map(|(n, _)| format!("{n}.rs")).collect();
    listed.sort();
    assert_eq!(
        files, listed,
        "golden files vs the modules golden_compiled.rs includes"
    );
}
