//! `flebot`: compile, inspect and check flexible-arm model specs.
//!
//! This file is long: the command line (clap's argument types) and its dispatch; each
//! subcommand's work is in the library.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use flebot::eval::{self, State};
use flebot::simulate as sim;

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
        #[arg(long, allow_hyphen_values = true, required_unless_present = "random")]
        theta: Option<String>,
        /// A pose task's spec (--spec): the full law's vibration poles, achieved against
        /// designed, at N configurations drawn from the [region] of --experiment instead.
        #[arg(long, requires_all = ["experiment", "spec"], conflicts_with = "theta")]
        random: Option<usize>,
        /// The experiment whose [region] --random draws from.
        #[arg(long, requires = "random")]
        experiment: Option<PathBuf>,
        /// Seed of --random.
        #[arg(long, default_value_t = 1, requires = "random")]
        seed: u64,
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
        /// Set a parameter of the spec first (repeatable). A run-time parameter of the
        /// generated FLEBOT II model (`mp`) is set on it; any other one (folded into the
        /// generated code), and any with --spec, means evaluating through the interpreter
        /// with the spec's value replaced.
        #[arg(long = "param", value_name = "NAME=VALUE")]
        param: Vec<String>,
    },
    /// Print the generated Rust for a spec (the embedded FLEBOT II spec by default).
    Codegen {
        #[arg(long)]
        spec: Option<PathBuf>,
        /// Print op counts and the generation time to stderr.
        #[arg(long)]
        stats: bool,
        #[command(flatten)]
        budget: BudgetArgs,
    },
    /// Validate a spec; exits non-zero with file:line:column diagnostics on errors.
    Check {
        file: PathBuf,
        #[command(flatten)]
        budget: BudgetArgs,
    },
    /// Audit the paper's printed model (the spec's [printed] transcription) against the
    /// first-principles derivation, with dimensional analysis.
    Audit {
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Simulate the paper's trials 1 and 2 in closed loop (controller + plant) and print the
    /// figures of merit beside the paper's.
    Simulate(SimulateArgs),
    /// Write a spec (a [chain] with bodies, drivers and controller defaults) from a URDF:
    /// revolute, continuous and fixed joints; links made flexible with --flexible.
    ImportUrdf(ImportArgs),
    /// Write the rigid part (deflections locked at 0: a beam is a fixed joint) of a spec with
    /// a [chain] as a URDF.
    ExportUrdf {
        /// The spec (with a [chain] section).
        spec: PathBuf,
        /// Write here (atomically: complete or not at all) instead of standard output.
        #[arg(short = 'o', long = "output")]
        output: Option<PathBuf>,
    },
}

/// The derivation's and emission's budget (README "Limits and failure behaviour"): past a
/// limit, `check` and `codegen` end in a budget error naming the flag that raises it.
#[derive(clap::Args)]
struct BudgetArgs {
    /// Most units of work of the derivation (time; default 40000000).
    #[arg(long = "budget-work", value_name = "N")]
    work: Option<u64>,
    /// Most IR nodes of the derivation (memory; default 2000000).
    #[arg(long = "budget-nodes", value_name = "N")]
    nodes: Option<usize>,
    /// Most operations of the generated module (emission's time and memory; default 300000).
    #[arg(long = "budget-ops", value_name = "N")]
    ops: Option<usize>,
}

impl BudgetArgs {
    fn budget(&self) -> Result<flebot_codegen::budget::Budget, Fail> {
        let d = flebot_codegen::budget::Budget::default();
        let b = flebot_codegen::budget::Budget {
            max_work: self.work.unwrap_or(d.max_work),
            max_nodes: self.nodes.unwrap_or(d.max_nodes),
            max_emitted_ops: self.ops.unwrap_or(d.max_emitted_ops),
        };
        // A graph's node index is a u32.
        if b.max_nodes > u32::MAX as usize / 2 {
            return Err(Fail::Usage(format!(
                "--budget-nodes {}: at most {} (the IR's node index is 32 bits)",
                b.max_nodes,
                u32::MAX / 2
            )));
        }
        if b.max_work == 0 || b.max_nodes == 0 || b.max_emitted_ops == 0 {
            return Err(Fail::Usage(
                "--budget-work, --budget-nodes, --budget-ops: each at least 1".into(),
            ));
        }
        Ok(b)
    }
}

#[derive(clap::Args)]
struct ImportArgs {
    /// The URDF file.
    urdf: PathBuf,
    /// Make a link a beam from its origin to its child joint: LINK=EI[,EIz[,GJ]] (N*m^2,
    /// each > 0; EIz = EI when left out; a twist coordinate with GJ). Repeatable.
    #[arg(long, value_name = "LINK=EI[,EIz[,GJ]]", allow_hyphen_values = true)]
    flexible: Vec<String>,
    /// The link whose origin is the tip (default: the end of the longest chain: the link with
    /// the most free joints above it, then the most joints, then the first in the file).
    #[arg(long)]
    tip: Option<String>,
    /// Make a joint rigid at VALUE (rad, or m for a prismatic joint; 0 when left out): a
    /// gripper's fingers, a mimic joint. A mimic joint whose leader is locked is locked with
    /// it. Repeatable.
    #[arg(long, value_name = "JOINT[=VALUE]", allow_hyphen_values = true)]
    lock: Vec<String>,
    /// Gravity in the root link's frame, m/s^2.
    #[arg(long, default_value = "0,0,-9.81", allow_hyphen_values = true)]
    gravity: String,
    /// Rotor inertias, one per joint (kg*m^2, >= 0): a [rotors] section (URDF has none).
    #[arg(long, allow_hyphen_values = true)]
    armature: Option<String>,
    /// [model] name (default: the robot's name).
    #[arg(long)]
    name: Option<String>,
    /// How the --flexible links' beams turn: small-angle (I + [phi]x, the default) or cayley
    /// (proper rotations: `beam_rotation = "cayley"`, which the recursive dynamics need).
    #[arg(long, value_name = "small-angle|cayley")]
    beam_rotation: Option<String>,
    /// The task: position (the tip link's origin, the default) or pose (its frame: origin
    /// and rotation, `[chain] task = "pose"`, six gains per PI matrix).
    #[arg(long, value_name = "position|pose")]
    task: Option<String>,
    /// Write here (atomically: complete or not at all) instead of standard output.
    #[arg(short = 'o', long = "output")]
    output: Option<PathBuf>,
}

/// `flebot import-urdf`.
fn import_urdf(a: ImportArgs) -> Result<(), Fail> {
    use flebot_urdf as urdf;
    let usage = |e: urdf::UrdfError| Fail::Usage(e.to_string());
    let mut opts = urdf::ImportOptions::new(&a.urdf.display().to_string());
    opts.gravity = urdf::parse_gravity(&a.gravity).map_err(usage)?;
    opts.flexible = a
        .flexible
        .iter()
        .map(|f| urdf::parse_flexible(f))
        .collect::<Result<_, _>>()
        .map_err(usage)?;
    opts.armature = match &a.armature {
        Some(s) => Some(urdf::parse_numbers("--armature", s, None).map_err(usage)?),
        None => None,
    };
    opts.lock = a
        .lock
        .iter()
        .map(|l| urdf::parse_lock(l))
        .collect::<Result<_, _>>()
        .map_err(usage)?;
    opts.tip = a.tip;
    if let Some(r) = &a.beam_rotation {
        opts.cayley = urdf::parse_beam_rotation(r).map_err(usage)?;
    }
    if let Some(t) = &a.task {
        opts.pose = urdf::parse_task(t).map_err(usage)?;
    }
    opts.name = a.name;
    let imported = urdf::import(&urdf::read(&a.urdf).map_err(usage)?, &opts).map_err(usage)?;
    for n in &imported.notes {
        note(&format!("note: {n}\n"));
    }
    let text = imported.to_toml();
    match &a.output {
        Some(path) => urdf::write_atomic(path, &text).map_err(|e| Fail::Usage(e.to_string())),
        None => out(&text),
    }
}

/// `flebot export-urdf`.
fn export_urdf(spec: PathBuf, output: Option<PathBuf>) -> Result<(), Fail> {
    use flebot_urdf as urdf;
    let loaded = flebot_model_spec::load_file(&spec).map_err(|e| e.to_string())?;
    let text = urdf::export(&loaded).map_err(|e| Fail::Usage(e.to_string()))?;
    match &output {
        Some(path) => urdf::write_atomic(path, &text).map_err(|e| Fail::Usage(e.to_string())),
        None => out(&text),
    }
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// The experiment to run (default: the FLEBOT II trials, experiments/flebot2-trials.toml,
    /// embedded): its path, start point, timing, payload cases and reported figures. It names
    /// the embedded arm it runs on (flebot2, planar2, planar2_all, arm3_flex, or a pose task,
    /// ur5_flex or panda_flex: its path has an orientation and the pose law runs).
    #[arg(long)]
    experiment: Option<PathBuf>,
    /// Duration T of the motion, s (default: the experiment's).
    #[arg(long = "T", allow_negative_numbers = true)]
    t_motion: Option<f64>,
    /// Hold of p_d(T) after T, s (default: the experiment's).
    #[arg(long, allow_negative_numbers = true)]
    hold: Option<f64>,
    /// The PI law of eq (13) alone (no vibration law).
    #[arg(long)]
    no_vibration: bool,
    /// The control law: paper (eq 13 + eq 46-48), full (the vibration law on the true
    /// input channel, the catch-up blend and the payload estimate) or observed (the full law
    /// on a Kalman filter's estimate of its fast state, stiffness learnt beside the payload).
    /// Both (the default) runs paper and full side by side, all the three; --suite and --out
    /// use the first (paper).
    #[arg(long, value_enum, default_value = "both")]
    law: LawArg,
    /// The full law's pole radius rho^2, in (0, 1).
    #[arg(long, allow_negative_numbers = true)]
    full_radius: Option<f64>,
    /// The full law's catch-up blend time, s (0: none).
    #[arg(long, allow_negative_numbers = true)]
    catch_up: Option<f64>,
    /// The observed law's LQ state weights CHI1,CHI2 (Q = blockdiag(CHI1 K22, CHI2 M22)
    /// against the voltage; default 3e3,3e3; 0,0: the minimum-energy gain at --full-radius).
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    lq: Option<Vec<f64>>,
    /// The observed law's LQ design: every pole inside the circle of radius sqrt(R), R in
    /// (0, 1) (default 0.99).
    #[arg(long, allow_negative_numbers = true)]
    lq_radius: Option<f64>,
    /// The observed law's slow motion of e_bar and its rate: reference (the default: eq 18 at
    /// the reference's joint velocity, its rate from the model along the reference's motion)
    /// or measured (at the tachometers' rates, the rate a filtered difference, as the full law)
    #[arg(long, value_enum, default_value = "reference")]
    slow_motion: SlowMotionArg,
    /// The full law without its online payload estimate (the controller keeps its payload).
    #[arg(long)]
    no_payload_estimate: bool,
    /// Quasi-static deflection: eq18 (gravity, h2 and the desired path's acceleration), gravity
    /// (gravity only), or eq18-commanded (eq 18 with the slow acceleration the gross-motion law
    /// commands).
    #[arg(long, value_enum, default_value_t = EbarArg::Eq18)]
    ebar: EbarArg,
    /// Gain law of eq (46): physical (K22) or paper-literal (K22~ = K22/k).
    #[arg(long, value_enum, default_value_t = GainsArg::Physical)]
    gains: GainsArg,
    /// Payload of the simulated arm, kg (any value > 0: the experiment's payload parameter,
    /// `mp` for FLEBOT II; default: the experiment's).
    #[arg(long = "plant-payload", allow_negative_numbers = true)]
    plant_payload: Option<f64>,
    /// The payload the controller's model believes, kg (any value > 0; independent of the
    /// plant's; default: the experiment's).
    #[arg(long = "controller-payload", allow_negative_numbers = true)]
    controller_payload: Option<f64>,
    /// Sensor noise at the experiment's levels (standard deviations of the encoders, strain
    /// gauges and tachometers; its [noise] section).
    #[arg(long)]
    noise: bool,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Time constant of the strain gauges' first-order low-pass, ms (0: none).
    #[arg(
        long = "gauge-filter-ms",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    gauge_filter_ms: f64,
    /// The plant's integrator: rosw (ROS34PW2, linearly implicit in the damping; the default)
    /// or rk4 (the default when --substeps is given).
    #[arg(long, value_enum)]
    integrator: Option<IntegratorArg>,
    /// RK4 substeps of the plant per sampling period (selects rk4; default 64).
    #[arg(long)]
    substeps: Option<usize>,
    /// ROS34PW2 steps of the plant per sampling period (default 8).
    #[arg(long = "rosw-steps")]
    rosw_steps: Option<usize>,
    /// Start trial 1 with the controller's integrators at zero (default: holding the start).
    #[arg(long)]
    cold_start: bool,
    /// Run the ablations too (PI only, gravity-only e_bar, paper gains, T = 4..1 s, cold
    /// start, noise, half the RK4 step) and the experiment's payload sweep (the plant's
    /// payloads against a controller at the sweep's payload and one told the truth).
    #[arg(long)]
    suite: bool,
    /// Run the experiment's robustness map too (its [sweep]: plant payload x stiffness error
    /// x sensor noise x Ts, each point both trials, for the laws of --law), in parallel, with
    /// a progress bar on stderr.
    #[arg(long, conflicts_with_all = ["plant_payload", "noise"])]
    sweep: bool,
    /// Threads of the sweep (default: all cores; at most 256).
    #[arg(long, requires = "sweep")]
    jobs: Option<usize>,
    /// Most plant model evaluations the whole command may run (the trials, --suite and
    /// --sweep together, estimated before any runs): a run estimated beyond it is refused.
    /// FLEBOT II costs about 0.6-0.7 us per evaluation.
    #[arg(long = "max-work", value_name = "N", default_value_t = sim::work::MAX_WORK)]
    max_work: u64,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Print one JSON object {"trials": [...], "ablations": [...]} (and "sweep" with --sweep).
    #[arg(long)]
    json: bool,
    /// Write per-trial CSV time series, SVG figures and index.html into this directory.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum EbarArg {
    /// Eq (18) with the desired path's acceleration (default).
    Eq18,
    /// Gravity only.
    Gravity,
    /// Eq (18) with the slow acceleration the gross-motion law commands.
    #[value(name = "eq18-commanded")]
    Commanded,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum SlowMotionArg {
    /// Eq (18) at the reference's joint velocity, e_bar_dot from the model along the
    /// reference's motion (the default).
    Reference,
    /// Eq (18) at the tachometers' rates, e_bar_dot a filtered difference (the full law's).
    Measured,
}

#[derive(Clone, Copy, PartialEq, clap::ValueEnum)]
enum IntegratorArg {
    /// ROS34PW2, linearly implicit in the drivers' and structural damping.
    Rosw,
    /// Classical RK4.
    Rk4,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum LawArg {
    Both,
    Paper,
    Full,
    /// The full law with its senses (issue 29): observer of the fast state, stiffness learnt.
    Observed,
    /// The three side by side (paper, full, observed).
    All,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum GainsArg {
    Physical,
    Paper,
}

fn integrator(a: &SimulateArgs) -> Result<flebot_runtime::plant::Integrator, Fail> {
    use flebot_runtime::plant::{Integrator, DEFAULT_ROSW_STEPS, DEFAULT_SUBSTEPS};
    Ok(match (a.integrator, a.substeps, a.rosw_steps) {
        (Some(IntegratorArg::Rosw), Some(_), _) | (Some(IntegratorArg::Rk4), _, Some(_)) => {
            return Err(Fail::Usage(
                "--substeps is for --integrator rk4, --rosw-steps for --integrator rosw".into(),
            ))
        }
        (_, Some(_), Some(_)) => {
            return Err(Fail::Usage(
                "--substeps (rk4) and --rosw-steps (rosw) exclude each other".into(),
            ))
        }
        (Some(IntegratorArg::Rk4), n, None) | (None, n @ Some(_), None) => Integrator::Rk4 {
            substeps: n.unwrap_or(DEFAULT_SUBSTEPS),
        },
        (Some(IntegratorArg::Rosw) | None, None, n) => Integrator::RosenbrockW {
            steps: n.unwrap_or(DEFAULT_ROSW_STEPS),
        },
    })
}

/// The options of a run: the experiment's, with the flags given.
fn sim_options(a: &SimulateArgs, setup: &sim::Setup) -> Result<sim::Options, Fail> {
    use flebot_runtime::controller::{Ebar, GainLaw, SlowAcceleration};
    let base = sim::Options::for_setup(setup);
    let exp = &setup.experiment;
    if exp.payload.is_none() && (a.plant_payload.is_some() || a.controller_payload.is_some()) {
        return Err(Fail::Usage(format!(
            "--plant-payload, --controller-payload: the experiment {} has no [payload] section",
            exp.source.name
        )));
    }
    let noise = match (a.noise, setup.noise()) {
        (false, _) => None,
        (true, Some(n)) => Some(n),
        (true, None) => {
            return Err(Fail::Usage(format!(
                "--noise: the experiment {} has no [noise] levels",
                exp.source.name
            )))
        }
    };
    Ok(sim::Options {
        law: match a.law {
            LawArg::Paper | LawArg::Both | LawArg::All => sim::Law::Paper,
            LawArg::Full => sim::Law::Full,
            LawArg::Observed => sim::Law::Observed,
        },
        full_radius: a.full_radius.unwrap_or(base.full_radius),
        catch_up: a.catch_up.unwrap_or(base.catch_up),
        lq: match a.lq.as_deref() {
            None => base.lq,
            Some(&[chi1, chi2]) => [chi1, chi2],
            Some(w) => {
                return Err(Fail::Usage(format!(
                    "--lq: two weights CHI1,CHI2, got {}",
                    w.len()
                )))
            }
        },
        lq_radius: a.lq_radius.unwrap_or(base.lq_radius),
        slow_motion: match a.slow_motion {
            SlowMotionArg::Reference => flebot_runtime::controller::SlowMotion::Reference,
            SlowMotionArg::Measured => flebot_runtime::controller::SlowMotion::Measured,
        },
        estimate_payload: !a.no_payload_estimate,
        t_motion: a.t_motion.unwrap_or(base.t_motion),
        hold: a.hold.unwrap_or(base.hold),
        vibration: !a.no_vibration,
        ebar: match a.ebar {
            EbarArg::Eq18 => Ebar::Eq18(SlowAcceleration::Desired),
            EbarArg::Commanded => Ebar::Eq18(SlowAcceleration::Commanded),
            EbarArg::Gravity => Ebar::Gravity,
        },
        gains: match a.gains {
            GainsArg::Physical => GainLaw::Physical,
            GainsArg::Paper => GainLaw::Paper,
        },
        plant_payload: a.plant_payload.unwrap_or(base.plant_payload),
        controller_payload: a.controller_payload.unwrap_or(base.controller_payload),
        stiffness_error: base.stiffness_error,
        ts: base.ts,
        noise,
        gauge_filter: a.gauge_filter_ms * 1e-3,
        seed: a.seed,
        integrator: integrator(a)?,
        cold_start: a.cold_start,
        record: a.out.is_some(),
    })
}

/// `flebot simulate`: load the experiment, and run it on the embedded arm it names.
fn simulate(a: SimulateArgs) -> Result<(), Fail> {
    let exp = match &a.experiment {
        None => return simulate_arm::<sim::Flebot2, { sim::NR }, { sim::NF }>(&a, sim::flebot2()),
        Some(p) => flebot_model_spec::experiment::load_file(p).map_err(|e| e.to_string())?,
    };
    if POSE_ARMS.contains(&exp.arm.as_str()) {
        return simulate_pose_embedded(&a, exp);
    }
    simulate_embedded(&a, exp)
}

/// Run `exp` on the embedded pose-task arm it names (`flebot_models::pose_arms!`), and the
/// names of those arms.
macro_rules! simulate_pose_embedded {
    ($($arm:ident $path:ident $toml:ident),* $(,)?) => {
        /// The embedded arms with a pose task.
        const POSE_ARMS: &[&str] = &[$(flebot_models::$arm::NAME),*];

        fn simulate_pose_embedded(
            a: &SimulateArgs,
            exp: flebot_model_spec::experiment::Experiment,
        ) -> Result<(), Fail> {
            $(
                if exp.arm == flebot_models::$arm::NAME {
                    let spec =
                        flebot_model_spec::load(flebot_models::$path, flebot_models::$toml)
                            .map_err(|e| e.to_string())?;
                    let names = spec.deflections.into_iter().map(|c| c.name).collect();
                    type M = flebot_models::$arm::Model;
                    const NR: usize = flebot_models::$arm::N_R;
                    const NF: usize = flebot_models::$arm::N_F;
                    let setup = sim::Setup::new_pose::<M, NR, NF>(exp, names)?
                        .with_posture(spec.controller.posture);
                    return simulate_pose_arm::<M, NR, NF>(a, &setup);
                }
            )*
            Err(Fail::Input(format!("arm `{}` is not an embedded pose arm", exp.arm)))
        }
    };
}

flebot_models::pose_arms!(simulate_pose_embedded);

/// `--out DIR`, before the run rather than after it: the directory must exist (or be made)
/// and be writable.
fn check_out_dir(a: &SimulateArgs) -> Result<(), Fail> {
    let Some(dir) = &a.out else { return Ok(()) };
    std::fs::create_dir_all(dir)
        .map_err(|e| Fail::Usage(format!("--out {}: {e}", dir.display())))?;
    // A name of our own, created with O_EXCL: never a file (or a link) someone else made.
    let probe = dir.join(format!(".flebot-write-test-{}", std::process::id()));
    std::fs::File::create_new(&probe)
        .and_then(|_| std::fs::remove_file(&probe))
        .map_err(|e| Fail::Usage(format!("--out {}: cannot write there: {e}", dir.display())))
}

/// `flebot simulate` on a pose-task arm: the pose law (the full law's options) on the
/// experiment's trials, the errors per axis in mm and mrad.
fn simulate_pose_arm<A, const NR: usize, const NF: usize>(
    a: &SimulateArgs,
    setup: &sim::Setup,
) -> Result<(), Fail>
where
    A: flebot_runtime::PoseModel<NR, NF> + Send + Sync,
{
    let arm = &setup.experiment.arm;
    let refuse = |flag: &str, why: &str| {
        Err(Fail::Usage(format!(
            "{flag}: the arm `{arm}` has a pose task ({why}; DESIGN 3e)"
        )))
    };
    match a.law {
        LawArg::Both | LawArg::Full => {}
        _ => {
            return refuse(
                "--law",
                "the pose law is the full law's, the paper's law needs as many deflections as \
                 joints: --law full, the default here",
            )
        }
    }
    if a.no_vibration {
        return refuse("--no-vibration", "the pose law has no PI-only variant");
    }
    if a.suite {
        return refuse("--suite", "the suite's ablations are the point law's");
    }
    let opts = sim::Options {
        law: sim::Law::Full,
        ..sim_options(a, setup)?
    };
    opts.validate::<A, NR, NF>(setup).map_err(Fail::Usage)?;
    let most = sim::work::MAX_JOBS;
    if let Some(n) = a.jobs.filter(|n| !(1..=most).contains(n)) {
        return Err(Fail::Usage(format!(
            "--jobs {n}: between 1 and {most} threads (more than the machine's cores gain \
             nothing)"
        )));
    }
    let mut work = sim::Work::of(setup, &opts);
    if a.sweep {
        let axes = sim::robustness::axes(setup).map_err(Fail::Usage)?;
        for p in sim::robustness::grid(axes, &[sim::Law::Full]) {
            work = work.plus(sim::Work::of(setup, &sim::point_options(setup, &opts, &p)));
        }
    }
    work.check(a.max_work).map_err(Fail::Usage)?;
    check_out_dir(a)?;
    let trials = sim::run_pose_arm::<A, NR, NF>(setup, &opts)?;
    let map = if a.sweep {
        Some(sweep_with(a, setup, 1, &|done| {
            sim::sweep_pose_arm::<A, NR, NF>(setup, &opts, a.jobs, done)
        })?)
    } else {
        None
    };
    if let Some(dir) = &a.out {
        let files = sim::write_pose_outputs(setup, dir, &opts, &trials, map.as_ref())?;
        note(&format!(
            "wrote {} files to {}\n",
            files.len(),
            dir.display()
        ));
    }
    if a.json {
        let mut report = sim::pose_report_json(setup, &opts, &trials);
        if let (Some(m), Some(o)) = (&map, report.as_object_mut()) {
            o.insert("sweep".into(), sim::map_json(m));
        }
        return out(&format!("{report}\n"));
    }
    out(&sim::pose_trials_table(setup, &opts, &trials))?;
    if let Some(m) = &map {
        out(&format!("\n{}", sim::map_table(setup, m)))?;
    }
    Ok(())
}

/// Run `exp` on the embedded arm it names: the arms of `flebot_models::closed_loop_arms!`,
/// each with its module's name and sizes.
macro_rules! simulate_embedded {
    ($($arm:ident $path:ident $toml:ident),* $(,)?) => {
        fn simulate_embedded(
            a: &SimulateArgs,
            exp: flebot_model_spec::experiment::Experiment,
        ) -> Result<(), Fail> {
            $(
                if exp.arm == flebot_models::$arm::NAME {
                    let spec =
                        flebot_model_spec::load(flebot_models::$path, flebot_models::$toml)
                            .map_err(|e| e.to_string())?;
                    let names = spec.deflections.into_iter().map(|c| c.name).collect();
                    type M = flebot_models::$arm::Model;
                    const NR: usize = flebot_models::$arm::N_R;
                    const NF: usize = flebot_models::$arm::N_F;
                    let setup = sim::Setup::new::<M, NR, NF>(exp, names)?;
                    return simulate_arm::<M, NR, NF>(a, &setup);
                }
            )*
            let arms = [$(flebot_models::$arm::NAME),*]
                .iter()
                .chain(POSE_ARMS)
                .copied()
                .collect::<Vec<_>>()
                .join(", ");
            let (l, c) = exp.source.line_col(exp.arm_span.start);
            Err(Fail::Input(format!(
                "{}:{l}:{c}: arm `{}` is not an embedded arm ({arms}); a crate of its own runs \
                 its arm with flebot_sim::{} (README \"Your own arm\")",
                exp.source.name,
                exp.arm,
                if exp.path.orientation.is_some() { "run_pose_arm" } else { "run_arm" }
            )))
        }
    };
}

flebot_models::closed_loop_arms!(simulate_embedded);

fn simulate_arm<A, const NR: usize, const NF: usize>(
    a: &SimulateArgs,
    setup: &sim::Setup,
) -> Result<(), Fail>
where
    A: flebot_runtime::ControlModel<NR, NF> + Send + Sync,
    nalgebra::Const<NR>: nalgebra::DimMin<nalgebra::Const<NR>, Output = nalgebra::Const<NR>>,
{
    let opts = sim_options(a, setup)?;
    // Every law's options before anything runs (the full law's payload range is its own).
    for &law in laws(a) {
        let o = sim::Options {
            law,
            ..opts.clone()
        };
        o.validate::<A, NR, NF>(setup).map_err(Fail::Usage)?;
    }
    if a.sweep {
        // Before any run: the experiment has a map to run, on 1 to MAX_JOBS threads.
        sim::robustness::axes(setup).map_err(Fail::Usage)?;
        let most = sim::work::MAX_JOBS;
        if let Some(n) = a.jobs.filter(|n| !(1..=most).contains(n)) {
            return Err(Fail::Usage(format!(
                "--jobs {n}: between 1 and {most} threads (more than the machine's cores gain \
                 nothing)"
            )));
        }
    }
    work::<NR, NF>(a, setup, &opts)
        .check(a.max_work)
        .map_err(Fail::Usage)?;
    check_out_dir(a)?;
    let trials = sim::run_arm::<A, NR, NF>(setup, &opts)?;
    let mut runs = vec![(opts.clone(), trials.clone())];
    let others: &[sim::Law] = match a.law {
        LawArg::Both => &[sim::Law::Full],
        LawArg::All => &[sim::Law::Full, sim::Law::Observed],
        _ => &[],
    };
    for &law in others {
        let o = sim::Options {
            law,
            ..opts.clone()
        };
        let t = sim::run_arm::<A, NR, NF>(setup, &o)?;
        runs.push((o, t));
    }
    let ablations = if a.suite {
        sim::suite_arm::<A, NR, NF>(setup, &opts)?
    } else {
        Vec::new()
    };
    let map = if a.sweep {
        Some(sweep::<A, NR, NF>(a, setup, &opts)?)
    } else {
        None
    };
    if let Some(dir) = &a.out {
        let mut files =
            sim::write_outputs_with_map(setup, dir, &opts, &trials, &ablations, map.as_ref())?;
        // The second law's figures beside the first's, in a folder of their own.
        for (o, t) in runs.iter().skip(1) {
            let sub = dir.join(o.law.name());
            std::fs::create_dir_all(&sub)
                .map_err(|e| Fail::Usage(format!("--out {}: {e}", sub.display())))?;
            files.extend(sim::write_outputs(setup, &sub, o, t, &[])?);
        }
        note(&format!(
            "wrote {} files to {}\n",
            files.len(),
            dir.display()
        ));
    }
    if a.json {
        let mut report = sim::report_json(setup, &opts, &trials, &ablations);
        report["laws"] = sim::laws_json(setup, &runs);
        if let (Some(m), Some(o)) = (&map, report.as_object_mut()) {
            o.insert("sweep".into(), sim::map_json(m));
        }
        return out(&format!("{report}\n"));
    }
    if runs.len() > 1 {
        out(&sim::laws_table(setup, &runs))?;
    } else {
        out(&sim::trials_table(setup, &opts, &trials))?;
    }
    if !ablations.is_empty() {
        out(&format!("\n{}", sim::ablations_table(&ablations)))?;
    }
    let sweep = sim::sweep_table(setup, &ablations);
    if !sweep.is_empty() {
        out(&format!("\n{sweep}"))?;
    }
    if let Some(m) = &map {
        out(&format!("\n{}", sim::map_table(setup, m)))?;
    }
    Ok(())
}

/// The laws of `--law` (both by default).
fn laws(a: &SimulateArgs) -> &'static [sim::Law] {
    match a.law {
        LawArg::Both => &sim::Law::ALL,
        LawArg::All => &sim::Law::EVERY,
        LawArg::Paper => &[sim::Law::Paper],
        LawArg::Full => &[sim::Law::Full],
        LawArg::Observed => &[sim::Law::Observed],
    }
}

/// The work of the whole command, before any of it runs: the trials for each law of `--law`,
/// the suite's ablations, the sweep's points.
fn work<const NR: usize, const NF: usize>(
    a: &SimulateArgs,
    setup: &sim::Setup,
    opts: &sim::Options,
) -> sim::Work {
    let laws = laws(a);
    let mut w = sim::Work::of(setup, opts);
    w.runs *= laws.len();
    w.evaluations *= laws.len() as f64;
    if a.suite {
        let plan = sim::suite_plan::<NR, NF>(setup, opts);
        w = w.plus(sim::Work::sum(setup, plan.iter().map(|p| &p.options)));
    }
    if let (true, Ok(axes)) = (a.sweep, sim::robustness::axes(setup)) {
        for p in sim::robustness::grid(axes, laws) {
            w = w.plus(sim::Work::of(setup, &sim::point_options(setup, opts, &p)));
        }
    }
    w
}

/// `--sweep`: the robustness map around `opts`, with a progress bar on stderr when it is a
/// terminal (not with --quiet or --json) and the wall time after it (not with --quiet).
fn sweep<A, const NR: usize, const NF: usize>(
    a: &SimulateArgs,
    setup: &sim::Setup,
    opts: &sim::Options,
) -> Result<sim::RobustnessMap, Fail>
where
    A: flebot_runtime::ControlModel<NR, NF> + Send + Sync,
    nalgebra::Const<NR>: nalgebra::DimMin<nalgebra::Const<NR>, Output = nalgebra::Const<NR>>,
{
    let laws = laws(a);
    sweep_with(a, setup, laws.len(), &|done| {
        sim::sweep_arm::<A, NR, NF>(setup, opts, laws, a.jobs, done)
    })
}

/// What runs a robustness map, given the callback after each point.
type SweepRun<'a> = dyn Fn(&(dyn Fn() + Sync)) -> Result<sim::RobustnessMap, String> + 'a;

/// A robustness map of `laws` laws run by `run` (given the progress callback), with the
/// progress bar and the wall time of [`sweep`].
fn sweep_with(
    a: &SimulateArgs,
    setup: &sim::Setup,
    laws: usize,
    run: &SweepRun<'_>,
) -> Result<sim::RobustnessMap, Fail> {
    use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
    use std::io::IsTerminal;
    let axes = sim::robustness::axes(setup).map_err(Fail::Usage)?;
    let n = (axes.points() * laws) as u64;
    let bar = if a.quiet || a.json || !std::io::stderr().is_terminal() {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::with_draw_target(Some(n), ProgressDrawTarget::stderr());
        let style = ProgressStyle::with_template(
            "sweep {bar:40} {pos}/{len} points, {elapsed} (about {eta} left)",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar());
        b.set_style(style);
        b
    };
    let start = std::time::Instant::now();
    let map = run(&|| bar.inc(1));
    bar.finish_and_clear();
    let map = map.map_err(Fail::Usage)?;
    if !a.quiet {
        note(&format!(
            "swept {} points ({} runs of both trials) in {:.2} s on {} threads\n",
            axes.points(),
            map.points.len(),
            start.elapsed().as_secs_f64(),
            a.jobs.unwrap_or_else(rayon::current_num_threads)
        ));
    }
    Ok(map)
}

/// `flebot eval --spec POSE.toml --random N --experiment FILE`: the full law's vibration
/// poles at N configurations of the experiment's [region].
fn eval_random(
    spec: Option<&PathBuf>,
    experiment: &std::path::Path,
    n: usize,
    seed: u64,
    json: bool,
) -> Result<(), Fail> {
    const MOST: usize = 100_000;
    if !(1..=MOST).contains(&n) {
        return Err(Fail::Usage(format!(
            "--random {n}: between 1 and {MOST} configurations"
        )));
    }
    let loaded = load_spec(spec)?;
    if !loaded.pose_task() {
        return Err(Fail::Usage(format!(
            "--random: {} is not a pose task ([chain] task = \"pose\"); a point task's \
             poles are eval's at --theta",
            loaded.source.name
        )));
    }
    let exp = flebot_model_spec::experiment::load_file(experiment).map_err(|e| e.to_string())?;
    if exp.arm != loaded.name {
        let (l, c) = exp.source.line_col(exp.arm_span.start);
        return Err(Fail::Input(format!(
            "{}:{l}:{c}: the experiment is for the arm `{}`, but {} is `{}` ([model] name): \
             its region would be another arm's",
            exp.source.name, exp.arm, loaded.source.name, loaded.name
        )));
    }
    let samples = eval::pose::random_vibration_poles(&loaded, &exp.region.theta, n, seed)
        .map_err(|e| Fail::Input(format!("--experiment {}: {e}", experiment.display())))?;
    if json {
        out(&format!("{}\n", eval::pose::random_json(&samples, seed)))
    } else {
        out(&eval::pose::random_text(&samples, seed))
    }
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

fn load_spec(path: Option<&PathBuf>) -> Result<flebot_model_spec::Spec, String> {
    match path {
        Some(p) => flebot_model_spec::load_file(p).map_err(|e| e.to_string()),
        None => flebot_model_spec::load(flebot_models::FLEBOT2_PATH, flebot_models::FLEBOT2_TOML)
            .map_err(|e| e.to_string()),
    }
}

/// `flebot codegen`: the generated Rust on stdout; with `stats`, the op counts on stderr (in
/// both modes when the spec has run-time parameters).
fn codegen(spec: Option<PathBuf>, stats: bool, budget: &BudgetArgs) -> Result<(), Fail> {
    let budget = budget.budget()?;
    let loaded = load_spec(spec.as_ref())?;
    let origin = spec
        .map(|p| p.display().to_string())
        .unwrap_or_else(|| flebot_models::FLEBOT2_PATH.into());
    let g = flebot_codegen::Config::new()
        .budget(budget)
        .generate(&loaded, &origin)
        .map_err(|e| e.to_string())?;
    out(&g.code)?;
    if stats {
        let total: usize = g.op_counts.values().map(|c| c.total()).sum();
        let runtime: Vec<&str> = loaded
            .parameters
            .iter()
            .filter(|p| p.runtime)
            .map(|p| p.name.as_str())
            .collect();
        if runtime.is_empty() {
            for (name, c) in &g.op_counts {
                note(&format!("{name:<22} {c}\n"));
            }
        } else {
            // Both modes: the spec's run-time parameters, and every parameter folded.
            let folded = flebot_codegen::Config::new()
                .budget(budget)
                .runtime_parameters(&[])
                .generate(&loaded, &origin)
                .map_err(|e| e.to_string())?;
            note(&format!(
                "{:<22} {:>8} {:>8}  (run-time: {})\n",
                "function",
                "run-time",
                "folded",
                runtime.join(", ")
            ));
            for (name, c) in &g.op_counts {
                let f = folded
                    .op_counts
                    .get(name)
                    .map_or("-".to_string(), |f| f.total().to_string());
                note(&format!("{name:<22} {:>8} {f:>8}  {c}\n", c.total()));
            }
        }
        note(&format!(
            "{}: {} functions, {total} ops, {} IR nodes, derived and emitted in {:.1} ms\n",
            loaded.name,
            g.op_counts.len(),
            g.graph_nodes,
            g.elapsed.as_secs_f64() * 1e3
        ));
    }
    Ok(())
}

fn run(cli: Cli) -> Result<(), Fail> {
    match cli.cmd {
        Cmd::Eval {
            theta,
            e,
            theta_dot,
            e_dot,
            json,
            spec,
            param,
            random,
            experiment,
            seed,
        } => {
            if let (Some(n), Some(exp)) = (random, &experiment) {
                return eval_random(spec.as_ref(), exp, n, seed, json);
            }
            let theta = theta.unwrap_or_default();
            let mut params: Vec<(String, f64)> = Vec::new();
            for p in &param {
                let (name, value) = eval::parse_param(p).map_err(Fail::Usage)?;
                if params.iter().any(|(n, _)| *n == name) {
                    return Err(Fail::Usage(format!("--param {name}: given twice")));
                }
                params.push((name, value));
            }
            let mut loaded = load_spec(spec.as_ref())?;
            if let Some((name, _)) = params
                .iter()
                .find(|(n, _)| !loaded.parameters.iter().any(|p| p.name == *n))
            {
                return Err(Fail::Usage(eval::unknown_parameter(&loaded, name)));
            }
            let (n_r, n_f) = (loaded.n_r(), loaded.n_f());
            let state = State {
                theta: parse_list("theta", Some(&theta), n_r).map_err(Fail::Usage)?,
                e: parse_list("e", e.as_deref(), n_f).map_err(Fail::Usage)?,
                theta_dot: parse_list("theta-dot", theta_dot.as_deref(), n_r)
                    .map_err(Fail::Usage)?,
                e_dot: parse_list("e-dot", e_dot.as_deref(), n_f).map_err(Fail::Usage)?,
            };
            // The generated code when every parameter given is one of its run-time
            // parameters; else the interpreter on the spec with the values replaced.
            let generated = spec.is_none()
                && params.iter().all(|(n, _)| {
                    flebot_models::flebot2::PARAM_INFO
                        .iter()
                        .any(|i| i.name == n)
                });
            let qs = eval::require_finite(if generated {
                let mut model = flebot_models::flebot2::Model::default();
                for (name, value) in &params {
                    model
                        .set_param(name, *value)
                        .map_err(|e| Fail::Input(format!("--param {name}={value}: {e}")))?;
                }
                flebot::eval_generated!(flebot_models::flebot2, &state, model)
            } else {
                eval::set_spec_parameters(&mut loaded, &params).map_err(|e| match e {
                    eval::ParamIssue::Unknown(m) => Fail::Usage(m),
                    eval::ParamIssue::Refused(m) => Fail::Input(m),
                })?;
                if loaded.pose_task() {
                    eval::pose::eval_pose_interpreted(&loaded, &state)?
                } else {
                    eval::eval_interpreted(&loaded, &state)?
                }
            })?;
            for q in &qs {
                if let Some(err) = &q.error {
                    note(&format!("warning: {}: {err}\n", q.name));
                }
            }
            if json {
                out(&format!("{}\n", eval::to_json(&qs)))
            } else {
                out(&eval::to_text(&qs))
            }
        }
        Cmd::Codegen {
            spec,
            stats,
            budget,
        } => codegen(spec, stats, &budget),
        Cmd::Simulate(a) => simulate(a),
        Cmd::ImportUrdf(a) => import_urdf(a),
        Cmd::ExportUrdf { spec, output } => export_urdf(spec, output),
        Cmd::Audit { json } => out(&flebot::audit::run(json)?),
        Cmd::Check { file, budget } => check(&file, &budget),
    }
}

/// `flebot check`: the spec loads, its units agree, and its model derives within the budget.
fn check(file: &std::path::Path, budget: &BudgetArgs) -> Result<(), Fail> {
    let budget = budget.budget()?;
    match flebot_model_spec::load_file(file) {
        Ok(mut spec) => {
            spec.warnings.extend(flebot_model_spec::units::check(&spec));
            for w in &spec.warnings {
                note(&w.to_string());
            }
            let model = flebot_codegen::budget::derive(&spec, &Default::default(), budget)
                .map_err(|e| format!("{}: model: {e}", file.display()))?;
            let more = flebot::check::warnings(&spec, &model);
            for w in &more {
                note(&format!("{w}\n"));
            }
            let warnings = spec.warnings.len() + more.len();
            let path = match model.dynamics.path {
                flebot_model_spec::DynamicsPath::Recursive => "recursive",
                flebot_model_spec::DynamicsPath::Lagrange => "lagrange",
            };
            let task = match spec.chain.as_ref().filter(|_| spec.pose_task()) {
                Some(c) => format!(
                    "pose, m = 6 (the tip frame `{}`: its origin's 3 coordinates and its \
                     orientation's 3; the pose law)",
                    c.tip
                ),
                None => format!(
                    "position, m = {} (the tip's coordinates; {})",
                    spec.m(),
                    if spec.m() == spec.n_r() {
                        "the point law"
                    } else {
                        "no controller: the point law needs m = n_r"
                    }
                ),
            };
            // On the recursive path, how q̈ is computed (chain.forward_dynamics).
            let forward = match (
                model.dynamics.is_recursive(),
                flebot_codegen::recursive::forward_method(&spec),
            ) {
                (false, _) => "",
                (true, flebot_model_spec::ForwardMethod::Articulated) => {
                    "; forward dynamics by the articulated-body recursion"
                }
                (true, flebot_model_spec::ForwardMethod::Ldlt) => {
                    "; forward dynamics by the LDLᵀ of the recursive M"
                }
            };
            out(&format!(
                    "{}: ok ({} joints, {} deflections, {} parameters, {} definitions, {} warning{})\n{}: dynamics {path}: {}{forward}\n{}: task {task}\n",
                    file.display(),
                    spec.n_r(),
                    spec.n_f(),
                    spec.parameters.len(),
                    spec.definitions.len(),
                    warnings,
                    if warnings == 1 { "" } else { "s" },
                    file.display(),
                    model.dynamics.reason,
                    file.display(),
                ))
        }
        Err(e) => Err(e.to_string().into()),
    }
}

/// Write to standard output. A closed pipe (`flebot … | head -c1`) ends the program quietly
/// with status 0, as the reader asked for no more; any other failure (`> /dev/full`) is an
/// error that names it (status 1). Never a panic.
fn out(s: &str) -> Result<(), Fail> {
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    match o.write_all(s.as_bytes()).and_then(|()| o.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => std::process::exit(0),
        Err(e) => Err(Fail::Input(format!(
            "error: cannot write to standard output: {e}"
        ))),
    }
}

/// Write to standard error, ignoring failure (there is nowhere left to report it).
fn note(s: &str) {
    use std::io::Write;
    let _ = std::io::stderr().lock().write_all(s.as_bytes());
}

/// Why a command failed: bad input (a spec, a file, a write: status 1) or bad usage (a flag
/// out of its range: status 2, as clap gives for a malformed command line).
enum Fail {
    Input(String),
    Usage(String),
}

impl From<String> for Fail {
    fn from(e: String) -> Self {
        Fail::Input(e)
    }
}

/// The command line, or what to print instead: `--help` and `--version` on standard output
/// through [`out`] (so that `flebot --help > /dev/full` fails with status 1, and a closed pipe
/// ends quietly), a usage error on standard error with status 2.
fn parse() -> Result<Cli, ExitCode> {
    let e = match Cli::try_parse() {
        Ok(cli) => return Ok(cli),
        Err(e) => e,
    };
    let text = e.render().to_string();
    if e.use_stderr() {
        note(&text);
        return Err(ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(2)));
    }
    match out(&text) {
        Ok(()) => Err(ExitCode::SUCCESS),
        Err(Fail::Input(m) | Fail::Usage(m)) => {
            note(&format!("{m}\n"));
            Err(ExitCode::from(1))
        }
    }
}

fn main() -> ExitCode {
    let cli = match parse() {
        Ok(cli) => cli,
        Err(code) => return code,
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Fail::Input(e)) => {
            note(&format!("{e}\n"));
            ExitCode::from(1)
        }
        Err(Fail::Usage(e)) => {
            note(&format!("{e}\n"));
            ExitCode::from(2)
        }
    }
}
