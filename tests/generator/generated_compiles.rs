//! Generated modules compile, without a warning, in a crate that is not flebot's: a scratch
//! crate (under `target/scratch/`, its build cached between runs) that depends on
//! `flebot-runtime` only, as a user's does, with `#![deny(warnings)]`. Each case is a spec the
//! loader accepts; the scratch program runs what each case claims.
//!
//! Cases: a spec without `[actuators]` (the model functions work; the controller and the plant
//! refuse it with `NoDrivers`); and specs whose coordinate names are the names generated code
//! uses itself (`p`, `r`, `u`, `theta`, `e`, `Model`, `N_R`, `t_1`, `s_q1`, …) or pairs that
//! once collided (`theta` beside `in_theta`, `q1` beside `q1_dot`): each must compile, and
//! every generated function must equal the interpreter bit for bit (the scratch program
//! prints the bits of every output; this test compares them).

use crate::state_functions;

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The planar spec with its `[actuators]` section removed, as model `noact`.
fn spec_without_actuators() -> String {
    let text = flebot_models::PLANAR2_TOML;
    let a = text.find("[actuators]").unwrap();
    let b = a + text[a..].find("\n\n").unwrap();
    let mut t = text[..a].to_string() + &text[b + 2..];
    t = t.replacen("name = \"planar2\"", "name = \"noact\"", 1);
    assert!(!t.contains("[actuators]"));
    t
}

const MAIN: &str = r#"#![deny(warnings)]
use flebot_runtime::controller::{Controller, SettingsError};
use flebot_runtime::nalgebra::{Vector1, Vector2};
use flebot_runtime::plant::{Plant, PlantError, PlantSettings, PlantState};
use flebot_runtime::ArmModel;

pub mod noact {
    include!("noact.rs");
}

fn main() {
    type A = noact::Model;
    assert!(A::DRIVERS.is_none());
    assert!(noact::PSI.is_empty() && noact::OMEGA.is_empty());
    let mut p = Vector2::zeros();
    A::default().tip_position(&Vector2::new(0.1, 0.2), &Vector1::new(0.0), &mut p);
    assert!(p.iter().all(|x| x.is_finite()) && p.norm() > 0.1);
    assert!(matches!(Controller::<A, 2, 1>::from_spec(), Err(SettingsError::NoDrivers)));
    let at_rest = PlantState::at_rest(Vector2::new(0.1, 0.2), Vector1::new(0.0));
    assert!(matches!(
        Plant::<A, 2, 1>::new(at_rest, PlantSettings::for_model::<A, 2, 1>()),
        Err(PlantError::NoDrivers)
    ));
    let mut off = PlantSettings::for_model::<A, 2, 1>();
    off.drivers = false;
    assert!(Plant::<A, 2, 1>::new(at_rest, off).is_ok(), "a plant without drivers runs unforced");
    println!("noact: ok");
}
"#;

/// A planar two-link arm (one flexible link) with the coordinate names `j1`, `j2`, `f`.
const TEMPLATE: &str = r#"
[model]
name = "NAME"
[coordinates]
joints = ["J1", "J2"]
deflections = ["F"]
[parameters]
L1 = { value = 0.4, unit = "m" }
L2 = { value = 0.6, unit = "m" }
kf = { value = 300.0, unit = "N/m" }
m2 = { value = 2.0, unit = "kg" }
mp = { value = 0.5, unit = "kg" }
g = { value = 9.81, unit = "m/s^2" }
Jr1 = { value = 0.1, unit = "kg*m^2" }
Jr2 = { value = 0.05, unit = "kg*m^2" }
K1 = { value = 50.0, unit = "N*m/V" }
K2 = { value = 20.0, unit = "N*m/V" }
W = { value = 2.0, unit = "V*s/rad" }
[definitions]
elbow = ['L1 * cos(J1)', 'L1 * sin(J1)']
[kinematics]
tip = ['elbow[0] + L2 * cos(J1 + J2) - F * sin(J1 + J2)', 'elbow[1] + L2 * sin(J1 + J2) + F * cos(J1 + J2)']
[[bodies]]
name = "motor2"
mass = 'm2'
position = ['elbow[0]', 'elbow[1]']
[[bodies]]
name = "payload"
mass = 'mp'
position = ['tip[0]', 'tip[1]']
[rotors]
inertia = ['Jr1', 'Jr2']
[energy]
elastic = '0.5 * kf * pow(F, 2)'
gravity = ['0', '-g']
[actuators]
psi = ['K1', 'K2']
omega = ['W', 'W']
[controller]
Ts = { value = 0.005, unit = "s" }
scale = 'kf'
poles = [[0.9, 0.1]]
KP = [5.0, 5.0]
KI = [10.0, 10.0]
"#;

/// (model name, joint 1, joint 2, deflection): names generated code uses, and pairs that
/// collided before locals were prefixed.
const NAME_CASES: [(&str, &str, &str, &str); 6] = [
    ("names_outputs", "p", "r", "u"),
    ("names_items", "Model", "N_R", "theta"),
    ("names_prefixed", "in_theta", "e", "o"),
    ("names_rates", "q1", "q1_dot", "t_1"),
    ("names_trig", "s_q1", "c_q1", "q_s_q1"),
    ("names_args", "theta_dot", "e_dot", "j_theta"),
];

fn name_case_spec(case: &(&str, &str, &str, &str)) -> String {
    // Placeholders are replaced longest first so that J1 is not a prefix problem.
    TEMPLATE
        .replace("NAME", case.0)
        .replace("J1", case.1)
        .replace("J2", case.2)
        .replace("F", case.3)
}

/// The states at which the scratch program evaluates every function.
const STATES: [[f64; 6]; 3] = [
    [0.3, -0.7, 0.01, 0.5, -1.2, 0.3],
    [-1.1, 1.9, -0.02, -0.4, 0.8, -0.6],
    [2.5, 0.2, 0.005, 1.5, 0.0, 0.1],
];

/// A scratch-program function that prints `<model> <function> <output> <bits…>` lines for
/// every generated function at every state.
fn dump_fn(model: &str) -> String {
    format!(
        r#"
fn dump_{model}() {{
    use {model} as m;
    use flebot_runtime::nalgebra::{{SMatrix, Vector1, Vector2}};
    fn z<const R: usize, const C: usize>() -> SMatrix<f64, R, C> {{ SMatrix::zeros() }}
    fn show<const R: usize, const C: usize>(f: &str, o: &str, x: &SMatrix<f64, R, C>) {{
        let bits: Vec<String> = x.as_slice().iter().map(|v| format!("{{:016x}}", v.to_bits())).collect();
        println!("{model} {{f}} {{o}} {{}}", bits.join(" "));
    }}
    macro_rules! d {{
        ($f:ident ($($a:expr),*) => $($o:ident),+) => {{{{
            $(let mut $o = z();)+
            let r = m::Model::default().$f($($a,)* $(&mut $o),+);
            if format!("{{r:?}}").starts_with("Err") {{ println!("{model} {{}} err", stringify!($f)); }}
            else {{ $(show(stringify!($f), stringify!($o), &$o);)+ }}
        }}}};
    }}
    for s in {states:?} {{
        let (th, e, thd, ed) = (&Vector2::new(s[0], s[1]), &Vector1::new(s[2]), &Vector2::new(s[3], s[4]), &Vector1::new(s[5]));
{calls}    }}
}}
"#,
        states = STATES,
        calls = state_functions::dump_calls(),
    )
}

/// What the interpreter gives for the same lines (outputs column-major, like nalgebra).
fn expected_lines(model: &str, spec_text: &str) -> Vec<String> {
    let spec = flebot_model_spec::load(model, spec_text).unwrap_or_else(|e| panic!("{e}"));
    let derived = flebot_codegen::derive(&spec, &Default::default()).unwrap();
    let ip = flebot_codegen::Interpreter::new(&derived);
    let order: Vec<&str> = state_functions::of_the_state()
        .iter()
        .map(|f| f.name)
        .collect();
    let mut lines = Vec::new();
    for s in STATES {
        let vars = flebot_codegen::interp::var_values(
            &derived,
            &s[0..2],
            &s[2..3],
            &s[3..5],
            &s[5..6],
            &|_| None,
        );
        for &f in &order {
            match ip.program(f).unwrap().eval::<f64>(&vars) {
                Err(_) => lines.push(format!("{model} {f} err")),
                Ok(vals) => {
                    for v in vals {
                        let bits: Vec<String> = (0..v.cols)
                            .flat_map(|c| (0..v.rows).map(move |r| (r, c)))
                            .map(|(r, c)| format!("{:016x}", v.at(r, c).to_bits()))
                            .collect();
                        lines.push(format!(
                            "{model} {f} {} {}",
                            v.name.to_lowercase(),
                            bits.join(" ")
                        ));
                    }
                }
            }
        }
    }
    lines
}

fn write_crate(dir: &Path) {
    std::fs::create_dir_all(dir.join("src")).unwrap();
    let manifest = format!(
        "[package]\nname = \"generated-compiles\"\nversion = \"0.0.0\"\nedition = \"2021\"\npublish = false\n\n\
         [dependencies]\nflebot-runtime = {{ path = {:?} }}\n\n[workspace]\n\n\
         # No debug information: nothing reads it, and it costs build time.\n\
         [profile.dev]\ndebug = false\n",
        root().join("runtime").display().to_string()
    );
    std::fs::write(dir.join("Cargo.toml"), manifest).unwrap();
    // The workspace's lock file pins the same (cached) versions.
    std::fs::copy(root().join("Cargo.lock"), dir.join("Cargo.lock")).unwrap();
    let mut main = MAIN.replace("    println!(\"noact: ok\");\n", "");
    let mut calls = String::new();
    for case in &NAME_CASES {
        let name = case.0;
        main.push_str(&format!(
            "pub mod {name} {{\n    include!(\"{name}.rs\");\n}}\n"
        ));
        main.push_str(&dump_fn(name));
        calls.push_str(&format!("    dump_{name}();\n"));
    }
    main = main.replacen("fn main() {\n", &format!("fn main() {{\n{calls}"), 1);
    std::fs::write(dir.join("src/main.rs"), main).unwrap();
    let mut specs = vec![("noact".to_string(), spec_without_actuators())];
    specs.extend(
        NAME_CASES
            .iter()
            .map(|c| (c.0.to_string(), name_case_spec(c))),
    );
    for (name, text) in specs {
        let spec = flebot_model_spec::load(&name, &text).unwrap_or_else(|e| panic!("{e}"));
        let code = flebot_codegen::generate(&spec, &format!("{name}.toml"))
            .unwrap()
            .code;
        flebot_codegen::write_if_changed(&dir.join(format!("src/{name}.rs")), &code).unwrap();
    }
}

#[test]
fn generated_modules_compile_without_warnings_in_a_user_crate() {
    let dir = root().join("target/scratch/generated-compiles");
    write_crate(&dir);
    let out = Command::new(env!("CARGO"))
        .args(["run", "--offline", "--quiet"])
        .current_dir(&dir)
        // One target directory for the scratch crates of this binary: their dependencies
        // (the runtime, nalgebra, …) build once.
        .env("CARGO_TARGET_DIR", root().join("target/scratch/target"))
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .output()
        .expect("cargo runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "scratch crate failed:\n{stderr}");
    assert!(!stderr.contains("warning"), "warnings:\n{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let got: Vec<&str> = stdout.lines().collect();
    let mut want = Vec::new();
    for case in &NAME_CASES {
        want.extend(expected_lines(case.0, &name_case_spec(case)));
    }
    assert_eq!(
        got.len(),
        want.len(),
        "lines printed by the scratch program"
    );
    for (g, w) in got.iter().zip(&want) {
        assert_eq!(g, w, "generated code differs from the interpreter");
    }
}
