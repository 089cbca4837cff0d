//! Random well-formed specs: generated code = interpreter, compiled in a user's crate.
//!
//! Each case is a random arm (1 to 4 joints, 0 to 4 deflections, every one of the 20
//! combinations once per 20 cases): links with random lengths along cumulative joint angles
//! and random trigonometric directions, deflections owned by random links that bend them,
//! a body at the end of every link (the last one the payload at the tip), rotor inertias,
//! an elastic energy with diagonal, cross and quartic terms, gravity, definitions (a scalar
//! and a vector) read by the kinematics, drivers and a controller section with random poles.
//! Every name (coordinates, parameters, definitions) is drawn from a pool of names that
//! generated code uses itself, Rust's own names and keywords with a suffix (the loader refuses
//! keywords), and names that once collided (class 4 of issue 12).
//!
//! All cases go into one scratch crate (`target/scratch/random-specs/`, built once and cached
//! while the generated code does not change) that depends on `flebot-runtime` only, with
//! `#![deny(warnings)]`. Its program prints the bits of every output of every generated
//! function at random states, and this test compares them with the interpreter on the same
//! derived model: bit for bit. The program also builds each arm's controller and plant from
//! the spec and runs a short closed loop (any `Ok` or `Err`, but no panic and finite commands).
//!
//! Cases: `FLEBOT_RANDOM_SPECS` (default 20), seed `FLEBOT_RANDOM_SPECS_SEED` (default fixed,
//! so that CI replays the same arms and the scratch build stays cached).
//!
//! This file is long: the random arm's generator, the scratch crate it writes and the comparison
//! are one test; the generator is most of it.

use crate::state_functions;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, RngAlgorithm, TestRng, TestRunner};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Names a spec may use that generated code also uses, Rust keywords and pairs that collided
/// before generated locals were prefixed.
const NAME_POOL: &[&str] = &[
    "p",
    "r",
    "u",
    "v",
    "e",
    "g",
    "m",
    "x",
    "theta",
    "in_theta",
    "theta_dot",
    "e_dot",
    "q1",
    "q1_dot",
    "t_1",
    "t_2",
    "s_q1",
    "c_q1",
    "q_s_q1",
    "Model",
    "N_R",
    "N_F",
    "Self_",
    "self_",
    "type_",
    "fn_",
    "r_",
    "mod_",
    "use_",
    "j_theta",
    "k22",
    "m11",
    "out",
    "data",
    "f64",
    "nalgebra",
    "core",
    "std",
    "RT",
    "Ok",
    "Err",
    "None",
    "Some",
    "_",
    "_x",
    "K1",
    "PSI",
    "OMEGA",
    "TS",
];

/// Draws from proptest strategies with a deterministic generator (no hand-written RNG).
struct Draw {
    runner: TestRunner,
}

impl Draw {
    fn new(seed: u64) -> Draw {
        let mut bytes = [0u8; 32];
        bytes[..8].copy_from_slice(&seed.to_le_bytes());
        let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &bytes);
        Draw {
            runner: TestRunner::new_with_rng(Config::default(), rng),
        }
    }
    fn pick<S: Strategy>(&mut self, s: S) -> S::Value {
        s.new_tree(&mut self.runner).expect("strategy").current()
    }
    fn f(&mut self, lo: f64, hi: f64) -> f64 {
        // Rounded to 4 significant digits: readable specs, exact TOML round trip.
        let x = self.pick(lo..hi);
        format!("{x:.4e}").parse().unwrap()
    }
    fn coin(&mut self) -> bool {
        self.pick(any::<bool>())
    }
    fn index(&mut self, n: usize) -> usize {
        self.pick(0..n)
    }
}

/// A fresh name: from the pool while it lasts (each at most once per spec), else `name_N`.
struct Names {
    used: Vec<String>,
}

impl Names {
    fn fresh(&mut self, d: &mut Draw, fallback: &str) -> String {
        for _ in 0..4 {
            let n = NAME_POOL[d.index(NAME_POOL.len())];
            // `_` alone is not a name the loader takes as a coordinate (it is not an
            // identifier Rust accepts as a value either): keep it out.
            if n != "_" && !self.used.iter().any(|u| u == n) {
                self.used.push(n.to_string());
                return n.to_string();
            }
        }
        let n = format!("{fallback}_{}", self.used.len());
        self.used.push(n.clone());
        n
    }
}

/// One random arm: (model name, n_r, n_f, spec text).
struct Arm {
    name: String,
    n_r: usize,
    n_f: usize,
    text: String,
}

/// The drawing state of one random arm: the generator, the names taken, the parameter table.
struct Gen<'a> {
    d: &'a mut Draw,
    names: Names,
    params: String,
}

impl Gen<'_> {
    fn name(&mut self, fallback: &str) -> String {
        self.names.fresh(self.d, fallback)
    }
    /// A fresh parameter of a random value in [lo, hi): its name.
    fn param(&mut self, lo: f64, hi: f64, unit: &str) -> String {
        let n = self.names.fresh(self.d, "P");
        let v = self.d.f(lo, hi);
        writeln!(self.params, "{n} = {{ value = {v:e}, unit = \"{unit}\" }}").unwrap();
        n
    }
    fn params(&mut self, k: usize, lo: f64, hi: f64, unit: &str) -> Vec<String> {
        (0..k).map(|_| self.param(lo, hi, unit)).collect()
    }
}

/// The parameters of a random arm, by role.
struct ArmParams {
    lengths: Vec<String>,
    masses: Vec<String>,
    stiff: Vec<String>,
    rotors: Vec<String>,
    psi: Vec<String>,
    omega: Vec<String>,
    grav: String,
    cross: Option<String>,
    quartic: Option<String>,
}

/// The links of a random arm: definitions (cumulative angles and the first link as a vector
/// definition), each link's components (rigid part `base`, and with the bends), each
/// deflection's bend terms, and the links' ends.
struct Links {
    defs: String,
    base: Vec<Vec<String>>,
    bend: Vec<Vec<String>>,
    ends: Vec<Vec<String>>,
    owner: Vec<usize>,
}

fn quoted(v: &[String]) -> String {
    v.iter()
        .map(|c| format!("'{c}'"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn random_links(g: &mut Gen, joints: &[String], defl: &[String], lengths: &[String]) -> Links {
    let (n_r, n_f, dim) = (joints.len(), defl.len(), joints.len());
    // Cumulative angles, as definitions (scalars), and a vector definition: the first link.
    let mut defs = String::new();
    let mut angle = Vec::new();
    for i in 0..n_r {
        let a = g.name("a");
        let sum = joints[..=i].join(" + ");
        let offset = if g.d.coin() {
            format!(" + {}", g.d.f(-0.5, 0.5))
        } else {
            String::new()
        };
        writeln!(defs, "{a} = '{sum}{offset}'").unwrap();
        angle.push(a);
    }
    // A direction component of link i along axis k: a product of one or two trig factors.
    let trig = |d: &mut Draw, i: usize| -> String {
        let f1 = if d.coin() { "cos" } else { "sin" };
        let mut t = format!("{f1}({})", angle[i]);
        if d.coin() {
            let j = d.index(n_r);
            let f2 = if d.coin() { "cos" } else { "sin" };
            t = format!("{t} * {f2}({})", joints[j]);
        }
        t
    };
    // Each deflection bends a random link (perpendicular-ish: another trig direction).
    let owner: Vec<usize> = (0..n_f).map(|_| g.d.index(n_r)).collect();
    let mut link: Vec<Vec<String>> = Vec::new();
    let mut base: Vec<Vec<String>> = Vec::new();
    let mut bend: Vec<Vec<String>> = vec![Vec::new(); n_f];
    for (i, len) in lengths.iter().enumerate() {
        let mut comps = Vec::new();
        let mut bases = Vec::new();
        for _ in 0..dim {
            let b = format!("{len} * {}", trig(g.d, i));
            let mut c = b.clone();
            for (m, _) in owner.iter().enumerate().filter(|(_, o)| **o == i) {
                let sign = if g.d.coin() { "+" } else { "-" };
                let w = format!("{sign} {} * {}", defl[m], trig(g.d, i));
                c = format!("{c} {w}");
                bend[m].push(w);
            }
            comps.push(c);
            bases.push(b);
        }
        link.push(comps);
        base.push(bases);
    }
    let first = g.name("link");
    writeln!(defs, "{first} = [{}]", quoted(&link[0])).unwrap();
    // Ends of the links: sums of the link vectors (the first through the vector definition).
    let ends: Vec<Vec<String>> = (0..n_r)
        .map(|i| {
            (0..dim)
                .map(|k| {
                    let mut s = format!("{first}[{k}]");
                    for l in link.iter().take(i + 1).skip(1) {
                        s = format!("{s} + {}", l[k]);
                    }
                    s
                })
                .collect()
        })
        .collect();
    Links {
        defs,
        base,
        bend,
        ends,
        owner,
    }
}

/// The `[[bodies]]`: one at each link's end (the last at the tip), and a lumped mass in the
/// middle of each bent link, moved by its own deflection (without it an arm with more
/// deflections than body coordinates has a singular M22).
fn random_bodies(g: &mut Gen, l: &Links, masses: &[String]) -> String {
    let (n_r, n_f, dim) = (l.ends.len(), l.bend.len(), l.ends.len());
    let mut bodies = String::new();
    for (i, mass) in masses.iter().enumerate().take(n_r) {
        let pos = if i == n_r - 1 {
            (0..dim).map(|k| format!("tip[{k}]")).collect::<Vec<_>>()
        } else {
            l.ends[i].clone()
        };
        writeln!(
            bodies,
            "[[bodies]]\nname = \"body{i}\"\nmass = '{}'\nposition = [{}]",
            mass,
            quoted(&pos)
        )
        .unwrap();
    }
    let mid_masses = g.params(n_f, 0.05, 0.5, "kg");
    for (m, mid_mass) in mid_masses.iter().enumerate().take(n_f) {
        let i = l.owner[m];
        let pos: Vec<String> = (0..dim)
            .map(|k| {
                let start = if i == 0 {
                    "0".to_string()
                } else {
                    format!("({})", l.ends[i - 1][k])
                };
                format!("{start} + 0.5 * {} {}", l.base[i][k], l.bend[m][k])
            })
            .collect();
        writeln!(
            bodies,
            "[[bodies]]\nname = \"bend{m}\"\nmass = '{}'\nposition = [{}]",
            mid_mass,
            quoted(&pos)
        )
        .unwrap();
    }
    bodies
}

fn random_arm(d: &mut Draw, case: usize) -> Arm {
    let n_r = 1 + case % 4;
    let n_f = (case / 4) % 5;
    let mut g = Gen {
        d,
        names: Names { used: Vec::new() },
        params: String::new(),
    };
    // The model name names the scratch program's module: snake case.
    let tag: String = g
        .name("m")
        .to_lowercase()
        .chars()
        .filter(char::is_ascii_alphanumeric)
        .collect();
    let name = format!("arm{case}_{tag}");
    let joints: Vec<String> = (0..n_r).map(|_| g.name("q")).collect();
    let defl: Vec<String> = (0..n_f).map(|_| g.name("w")).collect();
    let p = ArmParams {
        lengths: g.params(n_r, 0.2, 0.8, "m"),
        masses: g.params(n_r, 0.2, 3.0, "kg"),
        stiff: g.params(n_f, 50.0, 500.0, "N/m"),
        rotors: g.params(n_r, 0.01, 0.2, "kg*m^2"),
        psi: g.params(n_r, 10.0, 100.0, "N*m/V"),
        omega: g.params(n_r, 1.0, 4.0, "V*s/rad"),
        grav: g.param(5.0, 12.0, "m/s^2"),
        cross: (n_f >= 2).then(|| g.param(1.0, 20.0, "N/m")),
        quartic: None,
    };
    let p = ArmParams {
        quartic: (n_f >= 1 && g.d.coin()).then(|| g.param(1e3, 1e4, "N/m^3")),
        ..p
    };
    let links = random_links(&mut g, &joints, &defl, &p.lengths);
    let bodies = random_bodies(&mut g, &links, &p.masses);
    let text = spec_text(&mut g, &name, &joints, &defl, &p, &links, &bodies);
    Arm {
        name,
        n_r,
        n_f,
        text,
    }
}

/// The spec text of a random arm from its parts (draws the controller's settings).
fn spec_text(
    g: &mut Gen,
    name: &str,
    joints: &[String],
    defl: &[String],
    p: &ArmParams,
    links: &Links,
    bodies: &str,
) -> String {
    let (n_r, n_f, dim) = (joints.len(), defl.len(), joints.len());
    let tip = &links.ends[n_r - 1];
    let mut elastic: Vec<String> = (0..n_f)
        .map(|m| format!("0.5 * {} * pow({}, 2)", p.stiff[m], defl[m]))
        .collect();
    if let Some(kc) = &p.cross {
        elastic.push(format!("0.5 * {kc} * {} * {}", defl[0], defl[1]));
    }
    if let Some(k4) = &p.quartic {
        elastic.push(format!("0.25 * {k4} * pow({}, 4)", defl[0]));
    }
    let gravity: Vec<String> = (0..dim)
        .map(|k| {
            if k + 1 == dim.min(3) {
                format!("-{}", p.grav)
            } else {
                "0".into()
            }
        })
        .collect();
    let d = &mut *g.d;
    let poles: Vec<String> = (0..n_f)
        .map(|_| format!("[{}, {}]", d.f(0.6, 0.9), d.f(0.0, 0.2)))
        .collect();
    let kp: Vec<String> = (0..n_r).map(|_| format!("{}", d.f(2.0, 20.0))).collect();
    let ki: Vec<String> = (0..n_r).map(|_| format!("{}", d.f(0.0, 30.0))).collect();
    let list = |v: &[String]| {
        v.iter()
            .map(|s| format!("\"{s}\""))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut text = String::new();
    writeln!(text, "[model]\nname = \"{name}\"\n").unwrap();
    writeln!(
        text,
        "[coordinates]\njoints = [{}]\ndeflections = [{}]\n",
        list(joints),
        list(defl)
    )
    .unwrap();
    writeln!(text, "[parameters]\n{}", g.params).unwrap();
    writeln!(text, "[definitions]\n{}", links.defs).unwrap();
    writeln!(text, "[kinematics]\ntip = [{}]\n", quoted(tip)).unwrap();
    writeln!(text, "{bodies}").unwrap();
    writeln!(text, "[rotors]\ninertia = [{}]\n", quoted(&p.rotors)).unwrap();
    writeln!(text, "[energy]").unwrap();
    if !elastic.is_empty() {
        writeln!(text, "elastic = '{}'", elastic.join(" + ")).unwrap();
    }
    writeln!(text, "gravity = [{}]\n", quoted(&gravity)).unwrap();
    writeln!(
        text,
        "[actuators]\npsi = [{}]\nomega = [{}]\n",
        quoted(&p.psi),
        quoted(&p.omega)
    )
    .unwrap();
    writeln!(text, "[controller]\nTs = {{ value = 0.005, unit = \"s\" }}").unwrap();
    if n_f > 0 {
        writeln!(text, "scale = '{}'", p.stiff[0]).unwrap();
    }
    writeln!(
        text,
        "poles = [{}]\nKP = [{}]\nKI = [{}]",
        poles.join(", "),
        kp.join(", "),
        ki.join(", ")
    )
    .unwrap();
    text
}

/// Random states (θ, e, θ̇, ė) at which every function is evaluated.
fn states(d: &mut Draw, arm: &Arm) -> Vec<Vec<f64>> {
    (0..3)
        .map(|_| {
            let mut s = Vec::new();
            for _ in 0..arm.n_r {
                s.push(d.f(-3.0, 3.0));
            }
            for _ in 0..arm.n_f {
                s.push(d.f(-0.02, 0.02));
            }
            for _ in 0..arm.n_r {
                s.push(d.f(-2.0, 2.0));
            }
            for _ in 0..arm.n_f {
                s.push(d.f(-0.5, 0.5));
            }
            s
        })
        .collect()
}

/// The scratch program's part for one arm: dump every function at every state, then a short
/// closed loop through the runtime.
fn dump_fn(arm: &Arm, states: &[Vec<f64>]) -> String {
    let (name, nr, nf) = (&arm.name, arm.n_r, arm.n_f);
    format!(
        r#"
pub mod {name} {{
    include!("{name}.rs");
}}

fn dump_{name}() {{
    use {name} as m;
    use flebot_runtime::nalgebra::{{SMatrix, SVector}};
    use flebot_runtime::controller::{{Controller, Measurement, Reference}};
    use flebot_runtime::plant::{{Plant, PlantSettings, PlantState}};
    fn z<const R: usize, const C: usize>() -> SMatrix<f64, R, C> {{ SMatrix::zeros() }}
    fn show<const R: usize, const C: usize>(f: &str, o: &str, x: &SMatrix<f64, R, C>) {{
        let bits: Vec<String> = x.as_slice().iter().map(|v| format!("{{:016x}}", v.to_bits())).collect();
        println!("{name} {{f}} {{o}} {{}}", bits.join(" "));
    }}
    macro_rules! d {{
        ($f:ident ($($a:expr),*) => $($o:ident),+) => {{{{
            $(let mut $o = z();)+
            let r = m::Model::default().$f($($a,)* $(&mut $o),+);
            if format!("{{r:?}}").starts_with("Err") {{ println!("{name} {{}} err", stringify!($f)); }}
            else {{ $(show(stringify!($f), stringify!($o), &$o);)+ }}
        }}}};
    }}
    let states: [[f64; {len}]; {count}] = {states:?};
    for s in &states {{
        let th = &SVector::<f64, {nr}>::from_column_slice(&s[0..{nr}]);
        let e = &SVector::<f64, {nf}>::from_column_slice(&s[{nr}..{nr} + {nf}]);
        let thd = &SVector::<f64, {nr}>::from_column_slice(&s[{nr} + {nf}..2 * {nr} + {nf}]);
        let ed = &SVector::<f64, {nf}>::from_column_slice(&s[2 * {nr} + {nf}..]);
{FUNCTIONS}    }}
    // A short closed loop from the first state at rest: no panic, finite commands.
    let s = &states[0];
    let th0 = SVector::<f64, {nr}>::from_column_slice(&s[0..{nr}]);
    let mut tip = SVector::<f64, {nr}>::zeros();
    m::Model::default().tip_position(&th0, &SVector::zeros(), &mut tip);
    let (mut ok, mut err) = (0, 0);
    if let Ok(mut c) = Controller::<m::Model, {nr}, {nf}>::from_spec() {{
        if let Ok(mut plant) = Plant::<m::Model, {nr}, {nf}>::new(
            PlantState::at_rest(th0, SVector::zeros()),
            PlantSettings::for_model::<m::Model, {nr}, {nf}>(),
        ) {{
            for _ in 0..50 {{
                let x = plant.state();
                let meas = Measurement {{ theta: x.theta, e: x.e, theta_dot: x.theta_dot }};
                let r = Reference {{ p: tip, p_dot: SVector::zeros(), p_ddot: SVector::zeros() }};
                let v = match c.tick(&meas, &r) {{
                    Ok(cmd) => {{
                        assert!(cmd.v_ref.iter().all(|x| x.is_finite()), "{name}: non-finite command");
                        ok += 1;
                        cmd.v_ref
                    }}
                    Err(_) => {{ err += 1; SVector::zeros() }}
                }};
                if plant.step(&v).is_err() {{ break; }}
            }}
        }}
    }}
    eprintln!("{name}: closed loop {{ok}} ok, {{err}} errors");
}}
"#,
        FUNCTIONS = state_functions::dump_calls(),
        len = 2 * nr + 2 * nf,
        count = states.len(),
    )
}

/// What the interpreter gives for the same lines (outputs column-major, like nalgebra).
fn expected_lines(arm: &Arm, states: &[Vec<f64>]) -> Vec<String> {
    let spec = flebot_model_spec::load(&arm.name, &arm.text)
        .unwrap_or_else(|e| panic!("random spec {} refused:\n{e}\n{}", arm.name, arm.text));
    let derived = flebot_codegen::derive(&spec, &Default::default())
        .unwrap_or_else(|e| panic!("{}: {e}", arm.name));
    let ip = flebot_codegen::Interpreter::new(&derived);
    let (nr, nf) = (arm.n_r, arm.n_f);
    let mut lines = Vec::new();
    for s in states {
        let vars = flebot_codegen::interp::var_values(
            &derived,
            &s[0..nr],
            &s[nr..nr + nf],
            &s[nr + nf..2 * nr + nf],
            &s[2 * nr + nf..],
            &|_| None,
        );
        for f in state_functions::of_the_state().iter().map(|f| f.name) {
            match ip.program(f).unwrap().eval::<f64>(&vars) {
                Err(_) => lines.push(format!("{} {f} err", arm.name)),
                Ok(vals) => {
                    for v in vals {
                        let bits: Vec<String> = (0..v.cols)
                            .flat_map(|c| (0..v.rows).map(move |r| (r, c)))
                            .map(|(r, c)| format!("{:016x}", v.at(r, c).to_bits()))
                            .collect();
                        lines.push(format!(
                            "{} {f} {} {}",
                            arm.name,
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

fn write_crate(dir: &Path, arms: &[(Arm, Vec<Vec<f64>>)]) {
    std::fs::create_dir_all(dir.join("src")).unwrap();
    std::fs::create_dir_all(dir.join("specs")).unwrap();
    let manifest = format!(
        "[package]\nname = \"random-specs\"\nversion = \"0.0.0\"\nedition = \"2021\"\npublish = false\n\n\
         [dependencies]\nflebot-runtime = {{ path = {:?} }}\n\n[workspace]\n\n\
         # No debug information: nothing reads it, and it costs build time.\n\
         [profile.dev]\ndebug = false\n",
        root().join("runtime").display().to_string()
    );
    flebot_codegen::write_if_changed(&dir.join("Cargo.toml"), &manifest).unwrap();
    let lock = std::fs::read_to_string(root().join("Cargo.lock")).unwrap();
    flebot_codegen::write_if_changed(&dir.join("Cargo.lock"), &lock).unwrap();
    let mut main = String::from("#![deny(warnings)]\n");
    let mut calls = String::new();
    for (arm, st) in arms {
        main.push_str(&dump_fn(arm, st));
        calls.push_str(&format!("    dump_{}();\n", arm.name));
        let spec = flebot_model_spec::load(&arm.name, &arm.text)
            .unwrap_or_else(|e| panic!("random spec {} refused:\n{e}\n{}", arm.name, arm.text));
        let code = flebot_codegen::generate(&spec, &format!("{}.toml", arm.name))
            .unwrap_or_else(|e| panic!("{}: {e}\n{}", arm.name, arm.text))
            .code;
        flebot_codegen::write_if_changed(&dir.join(format!("src/{}.rs", arm.name)), &code).unwrap();
        flebot_codegen::write_if_changed(&dir.join(format!("specs/{}.toml", arm.name)), &arm.text)
            .unwrap();
    }
    main.push_str(&format!("\nfn main() {{\n{calls}}}\n"));
    flebot_codegen::write_if_changed(&dir.join("src/main.rs"), &main).unwrap();
}

#[test]
fn random_specs_generated_code_equals_interpreter() {
    let cases: usize = std::env::var("FLEBOT_RANDOM_SPECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let seed: u64 = std::env::var("FLEBOT_RANDOM_SPECS_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x5EED_F1EB);
    let mut d = Draw::new(seed);
    let arms: Vec<(Arm, Vec<Vec<f64>>)> = (0..cases)
        .map(|i| {
            let arm = random_arm(&mut d, i);
            let st = states(&mut d, &arm);
            (arm, st)
        })
        .collect();
    let dir = root().join("target/scratch/random-specs");
    write_crate(&dir, &arms);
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
    assert!(
        out.status.success(),
        "scratch crate failed (specs in {}):\n{stderr}",
        dir.join("specs").display()
    );
    assert!(!stderr.contains("warning"), "warnings:\n{stderr}");
    println!("{stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let got: Vec<&str> = stdout.lines().collect();
    let want: Vec<String> = arms
        .iter()
        .flat_map(|(arm, st)| expected_lines(arm, st))
        .collect();
    assert_eq!(
        got.len(),
        want.len(),
        "lines printed by the scratch program"
    );
    for (g, w) in got.iter().zip(&want) {
        assert_eq!(g, w, "generated code differs from the interpreter");
    }
    // Every combination of joints and deflections was exercised.
    if cases >= 20 {
        for nr in 1..=4 {
            for nf in 0..=4 {
                assert!(arms.iter().any(|(a, _)| a.n_r == nr && a.n_f == nf));
            }
        }
    }
}
