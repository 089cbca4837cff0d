//! The derivation's and emission's budget (`flebot_codegen::budget`, issue 30 class 1): a
//! valid chain of any size within the loader's limits goes through load, check (derive) and
//! codegen (derive and emit), and either finishes or ends in the typed budget error, within
//! 60 s and 4 GB, never an abort. On the main of before the budget, a chain of 16 joints each
//! with a beam took 62 s and 5.4 GB in `flebot codegen`, one of 64 joints and two beams 51 s
//! and 6.4 GB, a Lagrangian chain of 16 joints more than 100 s and 8 GB.
//!
//! The random chains: `cargo test -p flebot-codegen --release --test generator budget -- --ignored`
//! runs 24 of them (a few minutes); CI runs four and the fixed cases.

use std::time::{Duration, Instant};

use flebot_codegen::budget::{self, Budget, BudgetError, Limit};
use flebot_codegen::{Config, Error};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};

/// A serial chain of `n` revolute joints (random origins, rotations and axes), `beams` of
/// them followed by a beam with two deflections, a body with a full inertia tensor on every
/// frame, rotors, gravity; `dynamics` the `chain.dynamics` key when given.
fn chain(rng: &mut SmallRng, n: usize, beams: usize, dynamics: Option<&str>) -> String {
    let mut u = |a: f64, b: f64| rng.random_range(a..b);
    let (mut joints, mut defl, mut frames) = (Vec::new(), Vec::new(), Vec::new());
    let (mut ch, mut bodies) = (String::new(), String::new());
    let mut parent = "base".to_string();
    for k in 1..=n {
        let xyz = format!(
            "['{:.3} * m_', '{:.3} * m_', '{:.3} * m_']",
            u(-0.3, 0.3),
            u(-0.3, 0.3),
            u(-0.3, 0.3)
        );
        let rpy = format!(
            "['{:.3}', '{:.3}', '{:.3}']",
            u(-3.0, 3.0),
            u(-1.5, 1.5),
            u(-3.0, 3.0)
        );
        let axis = ["[0, 0, 1]", "[1, 0, 0]", "[0, -1, 0]"][(u(0.0, 3.0) as usize).min(2)];
        let name = format!("j{k}");
        ch += &format!(
            "[[chain.joints]]\nname = \"{name}\"\nparent = \"{parent}\"\norigin = {{ xyz = {xyz}, rpy = {rpy} }}\naxis = {axis}\n\n"
        );
        joints.push(name.clone());
        frames.push(name.clone());
        parent = name;
        if k <= beams {
            let b = format!("b{k}");
            ch += &format!(
                "[[chain.beams]]\nname = \"{b}\"\nparent = \"{parent}\"\nlength = '0.3 * m_'\ndeflections = {{ y = \"{b}_y\", z = \"{b}_z\" }}\nrotation = \"free\"\nei = {{ y = '{:.1} * Nm2', z = '{:.1} * Nm2' }}\n\n",
                u(5.0, 50.0),
                u(5.0, 50.0)
            );
            defl.push(format!("{b}_y"));
            defl.push(format!("{b}_z"));
            frames.push(b.clone());
            parent = b;
        }
    }
    for (i, f) in frames.iter().enumerate() {
        let (a, b, c) = (u(0.01, 0.05), u(0.01, 0.05), u(0.01, 0.05));
        bodies += &format!(
            "[[bodies]]\nname = \"body{i}\"\nmass = '{:.3} * kg_'\nframe = \"{f}\"\nposition = ['{:.3} * m_', '{:.3} * m_', '{:.3} * m_']\ninertia = [['{a:.4} * kgm2', '0.001 * kgm2', '0 * kgm2'], ['0.001 * kgm2', '{b:.4} * kgm2', '0 * kgm2'], ['0 * kgm2', '0 * kgm2', '{c:.4} * kgm2']]\n\n",
            u(0.2, 3.0),
            u(-0.2, 0.2),
            u(-0.2, 0.2),
            u(-0.2, 0.2)
        );
    }
    ch += &format!(
        "[[chain.fixed]]\nname = \"tool\"\nparent = \"{parent}\"\norigin = {{ xyz = ['0.1 * m_', '0.02 * m_', '0.03 * m_'] }}\n\n"
    );
    let q = |v: &[String]| {
        v.iter()
            .map(|s| format!("\"{s}\""))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let dynamics = dynamics.map_or(String::new(), |d| format!("dynamics = \"{d}\"\n"));
    format!(
        "[model]\nname = \"budget\"\n[coordinates]\njoints = [{}]\ndeflections = [{}]\n[parameters]\nm_ = {{ value = 1.0, unit = \"m\" }}\nNpm = {{ value = 1.0, unit = \"N/m\" }}\nkg_ = {{ value = 1.0, unit = \"kg\" }}\nkgm2 = {{ value = 1.0, unit = \"kg*m^2\" }}\nNm2 = {{ value = 1.0, unit = \"N*m^2\" }}\nms2 = {{ value = 1.0, unit = \"m/s^2\" }}\n[chain]\ntip = \"tool\"\nbeam_rotation = \"cayley\"\n{dynamics}\n{ch}{bodies}[rotors]\ninertia = [{}]\n[energy]\ngravity = ['0 * ms2', '0 * ms2', '-9.81 * ms2']\n[controller]\nTs = {{ value = 0.01, unit = \"s\" }}\nscale = 'Npm'\npoles = [{}]\nKP = [1.0, 1.0, 1.0]\nKI = [1.0, 1.0, 1.0]\n",
        q(&joints),
        q(&defl),
        vec!["'0.01 * kgm2'"; joints.len()].join(", "),
        vec!["[0.9, 0.1]"; defl.len()].join(", "),
    )
}

/// The process's peak resident memory so far, bytes (Linux; `None` elsewhere).
fn peak_rss() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

const MAX_SECONDS: u64 = 60;
const MAX_BYTES: u64 = 4 << 30;

/// How a chain fared: finished (the op count emitted), or the budget's limit.
#[derive(Debug)]
enum Outcome {
    Finished(usize),
    Budget(Limit),
}

/// Load, check (derive) and codegen (derive and emit) one spec: each stage finishes or ends
/// in the typed budget error, within the time and memory limits; any other error fails.
fn through_pipeline(what: &str, text: &str) -> Outcome {
    let t0 = Instant::now();
    let spec = flebot_model_spec::load("budget.toml", text)
        .unwrap_or_else(|e| panic!("{what}: does not load: {e}\n{text}"));
    let checked = budget::derive(&spec, &Default::default(), Budget::default());
    let outcome = match checked {
        Err(budget::Failure::Budget(e)) => Outcome::Budget(e.limit),
        Err(budget::Failure::Derive(e)) => panic!("{what}: check fails: {e}"),
        Ok(_) => match Config::new().generate(&spec, "budget.toml") {
            Ok(g) => Outcome::Finished(g.op_counts.values().map(|c| c.total()).sum()),
            Err(Error::Budget(e)) => Outcome::Budget(e.limit),
            Err(e) => panic!("{what}: codegen fails: {e}"),
        },
    };
    let took = t0.elapsed();
    assert!(
        took < Duration::from_secs(MAX_SECONDS),
        "{what}: {took:?} ({outcome:?}), the limit is {MAX_SECONDS} s"
    );
    if let Some(peak) = peak_rss() {
        assert!(
            peak < MAX_BYTES,
            "{what}: peak memory {} MB ({outcome:?}), the limit is {} MB",
            peak >> 20,
            MAX_BYTES >> 20
        );
    }
    match &outcome {
        Outcome::Finished(ops) => eprintln!("{what}: {ops} ops emitted in {took:.1?}"),
        Outcome::Budget(limit) => eprintln!("{what}: budget ({limit:?}) in {took:.1?}"),
    }
    outcome
}

/// `count` random chains of 8 to 64 joints, a random number of them with beams.
fn random_chains(count: usize, seed: u64) {
    let mut rng = SmallRng::seed_from_u64(seed);
    for i in 0..count {
        let n = rng.random_range(8..=64usize);
        let beams = rng.random_range(0..=n.min(12));
        let text = chain(&mut rng, n, beams, None);
        through_pipeline(
            &format!("random chain {i} ({n} joints, {beams} beams)"),
            &text,
        );
    }
}

#[test]
fn random_chains_finish_or_end_in_the_budget_error() {
    random_chains(4, 30);
}

#[test]
#[ignore = "minutes: 24 random chains; cargo test -p flebot-codegen --release --test generator budget -- --ignored"]
fn more_random_chains_finish_or_end_in_the_budget_error() {
    random_chains(24, 31);
}

#[test]
fn a_chain_of_many_beams_ends_in_the_emission_budget() {
    // 16 joints each with a beam: before the budget, 62 s and 5.4 GB in `flebot codegen`.
    let text = chain(&mut SmallRng::seed_from_u64(1), 16, 16, None);
    assert!(matches!(
        through_pipeline("16 joints, 16 beams", &text),
        Outcome::Budget(Limit::EmittedOps)
    ));
}

#[test]
fn the_longest_lagrangian_chain_ends_in_the_derivation_budget() {
    // 64 joints on the Lagrangian path (the slowest to give up: its work grows fastest):
    // before the budget, a chain of 20 took 17 s to check, one of 16 more than 100 s and 8 GB
    // to generate, and `check` of 64 joints ran past 300 s.
    let text = chain(&mut SmallRng::seed_from_u64(2), 64, 0, Some("lagrange"));
    assert!(matches!(
        through_pipeline("64 joints, lagrange", &text),
        Outcome::Budget(Limit::Work | Limit::Nodes)
    ));
}

#[test]
fn every_limit_ends_in_its_typed_error_naming_what_to_do() {
    let text = chain(&mut SmallRng::seed_from_u64(3), 8, 2, None);
    let spec = flebot_model_spec::load("small.toml", &text).unwrap();
    let within = |b: Budget| budget::derive(&spec, &Default::default(), b);
    assert!(within(Budget::default()).is_ok());
    for (limit, b) in [
        (
            Limit::Nodes,
            Budget {
                max_nodes: 500,
                ..Budget::default()
            },
        ),
        (
            Limit::Work,
            Budget {
                max_work: 5_000,
                ..Budget::default()
            },
        ),
    ] {
        let Err(budget::Failure::Budget(e)) = within(b) else {
            panic!("{limit:?}: not the budget error");
        };
        assert_eq!(e.limit, limit);
        let text = e.to_string();
        for part in [
            "8 joints",
            "4 deflections",
            "recursive dynamics",
            "Config::budget",
        ] {
            assert!(text.contains(part), "{limit:?}: `{part}` not in: {text}");
        }
    }
    // Emission: the module's operations against the limit, before any is written.
    let model = within(Budget::default()).unwrap();
    let small = Budget {
        max_emitted_ops: 10,
        ..Budget::default()
    };
    let e: BudgetError = budget::check_emission(&spec, &model, small).unwrap_err();
    assert_eq!(e.limit, Limit::EmittedOps);
    assert!(e.used > 10, "{e}");
    let g = Config::new().budget(small).generate(&spec, "small.toml");
    assert!(matches!(g, Err(Error::Budget(ref b)) if b.limit == Limit::EmittedOps));
    // And a generous one lets it through.
    assert!(Config::new()
        .budget(Budget::unlimited())
        .generate(&spec, "small.toml")
        .is_ok());
}

#[test]
fn the_loader_refuses_more_coordinates_than_its_limit() {
    let max = flebot_model_spec::limits::MAX_COORDINATES;
    let text = chain(&mut SmallRng::seed_from_u64(4), max / 2, max / 4 + 1, None);
    let err = flebot_model_spec::load("big.toml", &text).unwrap_err();
    let d = err.first();
    assert_eq!(d.kind, flebot_model_spec::ErrorKind::Limit, "{err}");
    assert!(
        d.message.contains(&format!("at most {max} coordinates")),
        "{err}"
    );
}
