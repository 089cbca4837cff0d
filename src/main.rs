//! `flebot`: compile, inspect and check flexible-arm model specs.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use flebot::eval::{self, State};

#[derive(Parser)]
#[command(
    name = "flebot",
    version,
    about = "FLEBOT II model compiler, controller and simulator"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Print the model quantities at a configuration (radians, metres, SI).
    Eval {
        /// Joint angles theta, comma-separated (rad).
        #[arg(long, allow_hyphen_values = true)]
        theta: String,
        /// Deflections e, comma-separated (m); zeros when omitted.
        #[arg(long, allow_hyphen_values = true)]
        e: Option<String>,
        /// Joint rates (rad/s); zeros when omitted.
        #[arg(long = "theta-dot", allow_hyphen_values = true)]
        theta_dot: Option<String>,
        /// Deflection rates (m/s); zeros when omitted.
        #[arg(long = "e-dot", allow_hyphen_values = true)]
        e_dot: Option<String>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Evaluate this spec with the interpreter instead of the generated FLEBOT II code.
        #[arg(long)]
        spec: Option<PathBuf>,
    },
    /// Print the generated Rust for a spec (the embedded FLEBOT II spec by default).
    Codegen {
        #[arg(long)]
        spec: Option<PathBuf>,
        /// Print op counts and the generation time to stderr.
        #[arg(long)]
        stats: bool,
    },
    /// Validate a spec; exits non-zero with file:line:column diagnostics on errors.
    Check { file: PathBuf },
}

fn parse_list(flag: &str, s: Option<&str>, n: usize) -> Result<Vec<f64>, String> {
    let Some(s) = s else { return Ok(vec![0.0; n]) };
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != n {
        return Err(format!(
            "--{flag}: expected {n} comma-separated numbers, found {} in `{s}`",
            parts.len()
        ));
    }
    parts
        .iter()
        .enumerate()
        .map(|(i, p)| match p.parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            Ok(_) => Err(format!("--{flag}: entry {} (`{p}`) is not finite", i + 1)),
            Err(_) => Err(format!("--{flag}: entry {} (`{p}`) is not a number", i + 1)),
        })
        .collect()
}

fn load_spec(path: Option<&PathBuf>) -> Result<model_spec::Spec, String> {
    match path {
        Some(p) => model_spec::load_file(p).map_err(|e| e.to_string()),
        None => model_spec::load(model_spec::FLEBOT2_PATH, model_spec::FLEBOT2_TOML)
            .map_err(|e| e.to_string()),
    }
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.cmd {
        Cmd::Eval {
            theta,
            e,
            theta_dot,
            e_dot,
            json,
            spec,
        } => {
            let loaded = load_spec(spec.as_ref())?;
            let (n_r, n_f) = (loaded.n_r(), loaded.n_f());
            let state = State {
                theta: parse_list("theta", Some(&theta), n_r)?,
                e: parse_list("e", e.as_deref(), n_f)?,
                theta_dot: parse_list("theta-dot", theta_dot.as_deref(), n_r)?,
                e_dot: parse_list("e-dot", e_dot.as_deref(), n_f)?,
            };
            let qs = match spec {
                None => flebot::eval_generated!(runtime::flebot2, &state),
                Some(_) => eval::eval_interpreted(&loaded, &state)?,
            };
            for q in &qs {
                if let Some(err) = &q.error {
                    eprintln!("warning: {}: {err}", q.name);
                }
            }
            if json {
                println!("{}", eval::to_json(&qs));
            } else {
                print!("{}", eval::to_text(&qs));
            }
            Ok(())
        }
        Cmd::Codegen { spec, stats } => {
            let loaded = load_spec(spec.as_ref())?;
            let opts = codegen::EmitOptions {
                spec_path: spec
                    .map(|p| p.display().to_string())
                    .unwrap_or_else(|| model_spec::FLEBOT2_PATH.into()),
                ..Default::default()
            };
            let g = codegen::generate(&loaded, &opts).map_err(|e| e.to_string())?;
            print!("{}", g.code);
            if stats {
                let total: usize = g.op_counts.values().map(|c| c.total()).sum();
                for (name, c) in &g.op_counts {
                    eprintln!("{name:<22} {c}");
                }
                eprintln!(
                    "{}: {} functions, {total} ops, {} IR nodes, derived and emitted in {:.1} ms",
                    loaded.name,
                    g.op_counts.len(),
                    g.graph_nodes,
                    g.elapsed.as_secs_f64() * 1e3
                );
            }
            Ok(())
        }
        Cmd::Check { file } => match model_spec::load_file(&file) {
            Ok(spec) => {
                for w in &spec.warnings {
                    eprint!("{w}");
                }
                codegen::derive(&spec, &Default::default())
                    .map_err(|e| format!("{}: model: {e}", file.display()))?;
                println!(
                    "{}: ok ({} joints, {} deflections, {} parameters, {} definitions, {} warning{})",
                    file.display(),
                    spec.n_r(),
                    spec.n_f(),
                    spec.parameters.len(),
                    spec.definitions.len(),
                    spec.warnings.len(),
                    if spec.warnings.len() == 1 { "" } else { "s" }
                );
                Ok(())
            }
            Err(e) => Err(e.to_string()),
        },
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{e}");
            ExitCode::FAILURE
        }
    }
}
