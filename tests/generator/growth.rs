//! How the model compiler's cost grows with the size of the arm: synthetic specs of a planar
//! chain of n flexible links (n = 1..6), loaded with `flebot_model_spec::load` and run through
//! `flebot_codegen::generate`; the codegen time, the generated op counts, and the release compile time
//! of each generated module (in a throw-away cargo project under `target/growth/`), with
//! log-log slopes.
//!
//! The chain: joints q1..qn, link i of rigid length L_i with a lumped tip deflection w_i
//! perpendicular to it; absolute angles a_i = q1 + … + q_i; the end of link i
//! `r_i = r_{i-1} + L_i (cos a_i, sin a_i) + w_i (−sin a_i, cos a_i)`; point masses at the end
//! of every link (joints 2..n and the tip: joint 1 sits at the origin and adds nothing);
//! `U = ½ Σ k_i w_i²`; gravity along −y; rotor inertias, drivers, controller settings.
//! The controller needs a tip of dimension n_r = n, while a planar chain's tip is 2-D: the tip
//! is `[x, y, L_3 a_3, …, L_n a_n]` (absolute link angles beyond the first two, as arc
//! lengths so that every entry is in metres), and for n = 1 just `[x]`.
//!
//! `cargo test --release --test generator -- --ignored --nocapture growth::` prints the table (minutes:
//! it compiles six generated modules in release mode). The quick test checks that the small
//! chains load and generate.
#![allow(clippy::type_complexity)]

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The chain's `[parameters]`: per link a length, a stiffness, a mass, a rotor inertia and
/// the drivers' Ψ and Ω, each link a little smaller than the one before; then gravity.
fn chain_parameters(s: &mut String, n: usize) {
    writeln!(s, "[parameters]").unwrap();
    for i in 1..=n {
        let f = (i - 1) as f64;
        writeln!(
            s,
            "L{i} = {{ value = {:?}, unit = \"m\", source = \"synthetic\" }}",
            0.5 * 0.9f64.powf(f)
        )
        .unwrap();
        writeln!(
            s,
            "k{i} = {{ value = {:?}, unit = \"N/m\", source = \"synthetic\" }}",
            2000.0 * 0.8f64.powf(f)
        )
        .unwrap();
        writeln!(
            s,
            "m{i} = {{ value = {:?}, unit = \"kg\", source = \"synthetic\" }}",
            1.5 * 0.8f64.powf(f)
        )
        .unwrap();
        writeln!(
            s,
            "J{i} = {{ value = {:?}, unit = \"kg*m^2\", source = \"synthetic\" }}",
            0.2 * 0.8f64.powf(f)
        )
        .unwrap();
        writeln!(
            s,
            "P{i} = {{ value = 100.0, unit = \"N*m/V\", source = \"synthetic\" }}"
        )
        .unwrap();
        writeln!(
            s,
            "W{i} = {{ value = 2.0, unit = \"V*s/rad\", source = \"synthetic\" }}"
        )
        .unwrap();
    }
    writeln!(
        s,
        "g = {{ value = 9.81, unit = \"m/s^2\", source = \"standard gravity\" }}\n"
    )
    .unwrap();
}

/// The chain's `[definitions]`: cumulative angles and the ends of the links.
fn chain_definitions(s: &mut String, n: usize) {
    writeln!(s, "[definitions]").unwrap();
    for i in 1..=n {
        let sum: Vec<String> = (1..=i).map(|j| format!("q{j}")).collect();
        writeln!(s, "a{i} = '{}'", sum.join(" + ")).unwrap();
        writeln!(s, "c{i} = 'cos(a{i})'").unwrap();
        writeln!(s, "s{i} = 'sin(a{i})'").unwrap();
        let (px, py) = if i == 1 {
            (String::new(), String::new())
        } else {
            (format!("r{}[0] + ", i - 1), format!("r{}[1] + ", i - 1))
        };
        writeln!(
            s,
            "r{i} = ['{px}L{i} * c{i} - w{i} * s{i}', '{py}L{i} * s{i} + w{i} * c{i}']"
        )
        .unwrap();
    }
}

/// The TOML text of the n-link chain.
pub fn chain_spec(n: usize) -> String {
    assert!(n >= 1);
    let q: Vec<String> = (1..=n).map(|i| format!("\"q{i}\"")).collect();
    let w: Vec<String> = (1..=n).map(|i| format!("\"w{i}\"")).collect();
    let mut s = String::new();
    writeln!(
        s,
        "[model]\nname = \"chain{n}\"\ntitle = \"Synthetic planar chain of {n} flexible links\"\n"
    )
    .unwrap();
    writeln!(
        s,
        "[coordinates]\njoints = [{}]\ndeflections = [{}]\n",
        q.join(", "),
        w.join(", ")
    )
    .unwrap();
    chain_parameters(&mut s, n);
    chain_definitions(&mut s, n);
    // The loader wants the tip, every body position and gravity in one space of dimension
    // n_r: [x, y] for n = 2; [x, y, L_3 a_3, ..] for n > 2 with the bodies at [x, y, 0, ..];
    // for n = 1 only the vertical coordinate (a planar arm is not expressible).
    let (tip, pos, grav): (Vec<String>, Box<dyn Fn(usize) -> Vec<String>>, Vec<String>) = if n == 1
    {
        (
            vec!["'r1[1]'".into()],
            Box::new(|i| vec![format!("'r{i}[1]'")]),
            vec!["'-g'".into()],
        )
    } else {
        let mut tip = vec![format!("'r{n}[0]'"), format!("'r{n}[1]'")];
        let mut grav = vec!["'0'".to_string(), "'-g'".to_string()];
        for i in 3..=n {
            tip.push(format!("'L{i} * a{i}'"));
            grav.push("'0'".into());
        }
        (
            tip,
            Box::new(move |i| {
                let mut p = vec![format!("'r{i}[0]'"), format!("'r{i}[1]'")];
                p.resize(n, "'0'".into());
                p
            }),
            grav,
        )
    };
    writeln!(s, "\n[kinematics]\ntip = [{}]\n", tip.join(", ")).unwrap();
    for i in 1..=n {
        writeln!(
            s,
            "[[bodies]]\nname = \"mass{i}\"\nmass = 'm{i}'\nposition = [{}]\n",
            pos(i).join(", ")
        )
        .unwrap();
    }
    let list = |p: &str| -> String {
        (1..=n)
            .map(|i| format!("'{p}{i}'"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    writeln!(s, "[rotors]\ninertia = [{}]\n", list("J")).unwrap();
    let energy: Vec<String> = (1..=n).map(|i| format!("k{i} * pow(w{i}, 2)")).collect();
    writeln!(
        s,
        "[energy]\nelastic = '0.5 * ({})'\ngravity = [{}]\n",
        energy.join(" + "),
        grav.join(", ")
    )
    .unwrap();
    writeln!(
        s,
        "[actuators]\npsi = [{}]\nomega = [{}]\n",
        list("P"),
        list("W")
    )
    .unwrap();
    let rep = |x: &str| vec![x; n].join(", ");
    writeln!(
        s,
        "[controller]\nTs = {{ value = 0.005, unit = \"s\", source = \"synthetic\" }}\nscale = 'k{n}'\n\
         poles = [{}]\nKP = [{}]\nKI = [{}]",
        rep("[0.9, 0.1]"),
        rep("5.0"),
        rep("10.0")
    )
    .unwrap();
    s
}

/// Emission for a stand-alone module: no runtime trait; the stub crate is its own runtime
/// (`crate::math`, `crate::Singular`, `crate::ParamError`, … re-exported from flebot-runtime).
fn emit_config() -> flebot_codegen::Config {
    let mut c = flebot_codegen::Config::new();
    c.runtime_path("crate").model_trait(false);
    c
}

#[derive(Clone, Debug)]
struct Row {
    name: String,
    n: usize,
    /// The spec's deflections (n for the synthetic chains).
    n_f: usize,
    load: Duration,
    codegen: Duration,
    graph_nodes: usize,
    ops_total: usize,
    ops_control_terms: usize,
    ops_coriolis: usize,
    ops_mass_matrix: usize,
    code_bytes: usize,
    compile: Option<Duration>,
}

fn generate(name: &str, n: usize, text: &str) -> (Row, String) {
    let t0 = Instant::now();
    let spec =
        flebot_model_spec::load(name, text).unwrap_or_else(|e| panic!("{name}: {e}\n{text}"));
    let load = t0.elapsed();
    let g = emit_config()
        .generate(&spec, &format!("<synthetic {name}>"))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let ops = |f: &str| g.op_counts.get(f).map(|c| c.total()).unwrap_or(0);
    let row = Row {
        name: name.to_string(),
        n,
        n_f: spec.n_f(),
        load,
        codegen: g.elapsed,
        graph_nodes: g.graph_nodes,
        ops_total: g.op_counts.values().map(|c| c.total()).sum(),
        ops_control_terms: ops("control_terms"),
        ops_coriolis: ops("coriolis"),
        ops_mass_matrix: ops("mass_matrix"),
        code_bytes: g.code.len(),
        compile: None,
    };
    (row, g.code)
}

#[test]
fn small_chains_load_and_generate() {
    for n in 1..=3 {
        let (row, code) = generate(&format!("chain{n}"), n, &chain_spec(n));
        assert!(row.ops_total > 0 && code.contains("pub fn control_terms"));
    }
}

// ---------------------------------------------------------------------------------------------
// Compiling a generated module
// ---------------------------------------------------------------------------------------------

const STUB_LIB: &str = r#"//! Stand-alone build of one generated module (benchmark of the release compile time).
#![allow(clippy::all, unused)]
pub use flebot_runtime::{math, nalgebra, ControlInput, ControlOutput, ParamError, ParamInfo, Singular};
pub mod model { include!("model.rs"); }
"#;

fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Write a cargo project for `code` (with `#[inline]` removed so that every function is
/// compiled in this crate; `#[inline]` functions of an rlib are only code-generated where
/// they are used).
fn write_project(dir: &Path, crate_name: &str, code: &str) {
    std::fs::create_dir_all(dir.join("src")).unwrap();
    let manifest = format!(
        "[package]\nname = \"{crate_name}\"\nversion = \"0.0.0\"\nedition = \"2021\"\npublish = false\n\n\
         [dependencies]\nflebot-runtime = {{ path = {runtime:?} }}\n\n\
         [workspace]\n",
        runtime = workspace_root().join("runtime").display().to_string()
    );
    std::fs::write(dir.join("Cargo.toml"), manifest).unwrap();
    // The workspace's lock file pins the same (cached) versions.
    let lock = workspace_root().join("Cargo.lock");
    if lock.exists() && !dir.join("Cargo.lock").exists() {
        std::fs::copy(&lock, dir.join("Cargo.lock")).unwrap();
    }
    std::fs::write(dir.join("src/lib.rs"), STUB_LIB).unwrap();
    let code = code.replace("#[inline]\n", "");
    std::fs::write(dir.join("src/model.rs"), code).unwrap();
}

/// `cargo build --release --offline` in `dir`, timed.
fn cargo_build(dir: &Path, target: &Path) -> Duration {
    let t0 = Instant::now();
    let out = Command::new(env!("CARGO"))
        .args(["build", "--release", "--offline", "--quiet"])
        .current_dir(dir)
        .env("CARGO_TARGET_DIR", target)
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .output()
        .expect("cargo runs");
    let t = t0.elapsed();
    assert!(
        out.status.success(),
        "cargo build in {}: {}",
        dir.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    t
}

/// Least-squares slope of log y against log x.
fn slope(xs: &[f64], ys: &[f64]) -> f64 {
    let lx: Vec<f64> = xs.iter().map(|x| x.ln()).collect();
    let ly: Vec<f64> = ys.iter().map(|y| y.ln()).collect();
    let n = lx.len() as f64;
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

/// Least-squares fits of y against n: (log-log slope b with its residual RMS,
/// log-linear rate c with its residual RMS): y ≈ a n^b against y ≈ a e^(c n).
fn fits(ns: &[f64], ys: &[f64]) -> (f64, f64, f64, f64) {
    let fit = |xs: &[f64]| {
        let ly: Vec<f64> = ys.iter().map(|y| y.ln()).collect();
        let n = xs.len() as f64;
        let (mx, my) = (xs.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
        let sxy: f64 = xs.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
        let sxx: f64 = xs.iter().map(|a| (a - mx) * (a - mx)).sum();
        let b = sxy / sxx;
        let rms = (xs
            .iter()
            .zip(&ly)
            .map(|(x, y)| (y - (my + b * (x - mx))).powi(2))
            .sum::<f64>()
            / n)
            .sqrt();
        (b, rms)
    };
    let lx: Vec<f64> = ns.iter().map(|x| x.ln()).collect();
    let (b, rb) = fit(&lx);
    let (c, rc) = fit(ns);
    (b, rb, c, rc)
}

/// Generate every spec (best of 3 for the codegen time: a shared machine): the rows and the
/// generated modules.
fn measure_codegen(all: &[(String, usize, String)]) -> (Vec<Row>, Vec<String>) {
    let (mut rows, mut codes) = (Vec::new(), Vec::new());
    for (name, n, text) in all {
        // Best of 3 for the codegen time (a shared machine).
        let mut best: Option<(Row, String)> = None;
        for _ in 0..3 {
            let (row, code) = generate(name, *n, text);
            if best.as_ref().is_none_or(|b| row.codegen < b.0.codegen) {
                best = Some((row, code));
            }
        }
        let (row, code) = best.unwrap();
        eprintln!(
            "{name}: codegen {:.3} s, {} ops",
            row.codegen.as_secs_f64(),
            row.ops_total
        );
        rows.push(row);
        codes.push(code);
    }

    (rows, codes)
}

/// Compile each generated module in release mode from scratch; returns the fixed cost of a
/// build (the stub crate alone, best of 3).
fn measure_compile(base: &Path, target: &Path, rows: &mut [Row], codes: &[String]) -> Duration {
    // Warm-up: nalgebra and the stub alone, so that each timed build compiles only the
    // generated module.
    let warm = base.join("warmup");
    write_project(&warm, "growth_warmup", "");
    let t = cargo_build(&warm, target);
    eprintln!("warm-up build (nalgebra): {:.1} s", t.as_secs_f64());
    // Clean a crate's own artefacts so that its build is from scratch, then build.
    let timed = |dir: &Path, crate_name: &str| {
        let _ = Command::new(env!("CARGO"))
            .args(["clean", "--release", "--offline", "-p", crate_name])
            .current_dir(dir)
            .env("CARGO_TARGET_DIR", target)
            .output();
        cargo_build(dir, target)
    };
    // The fixed cost of a build (cargo, rustc start-up, the stub, linking nalgebra's
    // metadata): the stub crate without a generated module, best of 3.
    let overhead = (0..3).map(|_| timed(&warm, "growth_warmup")).min().unwrap();
    eprintln!("fixed cost of a build: {:.2} s", overhead.as_secs_f64());
    for (row, code) in rows.iter_mut().zip(codes) {
        let dir = base.join(&row.name);
        let crate_name = format!("growth_{}", row.name);
        write_project(&dir, &crate_name, code);
        let t = timed(&dir, &crate_name);
        eprintln!("{}: release compile {:.2} s", row.name, t.as_secs_f64());
        row.compile = Some(t);
    }
    overhead
}

/// The growth table proper, one row per spec.
fn rows_table(rows: &[Row], overhead: Duration) -> String {
    let mut table = String::new();
    writeln!(
        table,
        "| spec | n_r = n_f (real arms: n_r / n_f) | load ms | codegen ms | IR nodes | ops total | control_terms | coriolis | mass_matrix | code KiB | release compile s | net of fixed cost s |"
    )
    .unwrap();
    writeln!(table, "|---|---|---|---|---|---|---|---|---|---|---|---|").unwrap();
    for r in rows {
        writeln!(
            table,
            "| {} | {}{} | {:.2} | {:.1} | {} | {} | {} | {} | {} | {:.0} | {} | {} |",
            r.name,
            r.n,
            if r.name.starts_with("chain") {
                String::new()
            } else {
                format!(" / {}", r.n_f)
            },
            r.load.as_secs_f64() * 1e3,
            r.codegen.as_secs_f64() * 1e3,
            r.graph_nodes,
            r.ops_total,
            r.ops_control_terms,
            r.ops_coriolis,
            r.ops_mass_matrix,
            r.code_bytes as f64 / 1024.0,
            r.compile
                .map(|t| format!("{:.2}", t.as_secs_f64()))
                .unwrap_or_else(|| "-".into()),
            r.compile
                .map(|t| format!("{:.2}", t.saturating_sub(overhead).as_secs_f64()))
                .unwrap_or_else(|| "-".into())
        )
        .unwrap();
    }
    writeln!(
        table,
        "\nFixed cost of a release build (the stub crate alone, best of 3): {:.2} s.",
        overhead.as_secs_f64()
    )
    .unwrap();
    table
}

/// Slopes and fits of each quantity over the chains.
fn fitted_table(rows: &[Row], overhead: Duration, max_n: usize) -> String {
    let chain: Vec<&Row> = rows
        .iter()
        .filter(|r| r.name.starts_with("chain"))
        .collect();
    let mut fitted = String::new();
    let series: Vec<(&str, Box<dyn Fn(&Row) -> f64>)> = vec![
        ("codegen time", Box::new(|r: &Row| r.codegen.as_secs_f64())),
        ("IR nodes", Box::new(|r: &Row| r.graph_nodes as f64)),
        ("ops total", Box::new(|r: &Row| r.ops_total as f64)),
        (
            "ops control_terms",
            Box::new(|r: &Row| r.ops_control_terms as f64),
        ),
        ("ops coriolis", Box::new(|r: &Row| r.ops_coriolis as f64)),
        (
            "ops mass_matrix",
            Box::new(|r: &Row| r.ops_mass_matrix as f64),
        ),
        ("code size", Box::new(|r: &Row| r.code_bytes as f64)),
        (
            "release compile",
            Box::new(|r: &Row| r.compile.map_or(f64::NAN, |t| t.as_secs_f64())),
        ),
        (
            "release compile, net",
            Box::new(move |r: &Row| {
                r.compile
                    .map_or(f64::NAN, |t| t.saturating_sub(overhead).as_secs_f64())
            }),
        ),
    ];
    writeln!(
        fitted,
        "| quantity | log-log slope, all n | slope n = 3..{max_n} | local slopes n-1 → n | fit y≈a·n^b: b (rms of ln) | fit y≈a·e^(c·n): c (rms of ln) |"
    )
    .unwrap();
    writeln!(fitted, "|---|---|---|---|---|---|").unwrap();
    for (what, f) in &series {
        let ns: Vec<f64> = chain.iter().map(|r| r.n as f64).collect();
        let ys: Vec<f64> = chain.iter().map(|r| f(r)).collect();
        if ys.iter().any(|y| !y.is_finite() || *y <= 0.0) || ns.len() < 3 {
            continue;
        }
        let all_slope = slope(&ns, &ys);
        let tail = slope(&ns[2..], &ys[2..]);
        let local: Vec<String> = (1..ns.len())
            .map(|i| format!("{:.1}", slope(&ns[i - 1..=i], &ys[i - 1..=i])))
            .collect();
        let (b, rb, c, rc) = fits(&ns, &ys);
        writeln!(
            fitted,
            "| {what} | {all_slope:.2} | {tail:.2} | {} | {b:.2} ({rb:.3}) | {c:.2} ({rc:.3}) |",
            local.join(", ")
        )
        .unwrap();
    }
    fitted
}

#[test]
#[ignore = "minutes: compiles six generated modules in release mode; run with --release -- --ignored --nocapture"]
fn growth_table() {
    let max_n: usize = std::env::var("GROWTH_MAX_N")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(6);
    let compile = std::env::var("GROWTH_NO_COMPILE").is_err();
    let base = workspace_root().join("target/growth");
    let target = base.join("target");

    // The shipped arms, for reference: FLEBOT II by hand and as a chain, the 6-joint arm
    // imported from a URDF (rigid, full inertia tensors).
    let mut all = Vec::new();
    for name in ["flebot2", "flebot2_chain", "arm6"] {
        let path = workspace_root().join(format!("models/{name}.toml"));
        let text = std::fs::read_to_string(path).unwrap();
        let n_r = flebot_model_spec::load(name, &text).unwrap().n_r();
        all.push((name.to_string(), n_r, text));
    }
    for n in 1..=max_n {
        all.push((format!("chain{n}"), n, chain_spec(n)));
    }
    let (mut rows, codes) = measure_codegen(&all);
    let overhead = if compile {
        measure_compile(&base, &target, &mut rows, &codes)
    } else {
        Duration::ZERO
    };
    let table = rows_table(&rows, overhead);
    let fitted = fitted_table(&rows, overhead, max_n);
    println!("\n{table}\n{fitted}");
    std::fs::create_dir_all(&base).unwrap();
    std::fs::write(base.join("table.md"), format!("{table}\n{fitted}")).unwrap();
}

/// Write the chain specs to `target/growth/chainN.toml` (n = 1..GROWTH_MAX_N, default 6), for
/// `flebot codegen --stats --spec target/growth/chain8.toml` and the like:
/// `cargo test --release --test generator -- --ignored write_chain_specs`.
#[test]
#[ignore]
fn write_chain_specs() {
    let max_n: usize = std::env::var("GROWTH_MAX_N")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(6);
    let dir = workspace_root().join("target/growth");
    std::fs::create_dir_all(&dir).unwrap();
    for n in 1..=max_n {
        std::fs::write(dir.join(format!("chain{n}.toml")), chain_spec(n)).unwrap();
    }
}
