//! The fuzz targets' logic, as plain functions with no libFuzzer dependency, so that the
//! fuzz targets (`fuzz/fuzz_targets/*.rs`, nightly, cargo-fuzz) and the stable replay test
//! (`tests/fuzz_corpus.rs`) run exactly the same code on an input.
//!
//! Every function must return normally for every input: a panic, an abort (stack overflow),
//! a hang or an out-of-memory is a bug in the crate under test. The functions themselves
//! `assert!` the properties the fuzzing checks (finite outputs when `Ok`).
#![allow(dead_code)]

use flebot_models::flebot2::Model as F2;
use flebot_runtime::controller::{Controller, Measurement, Reference};
use flebot_runtime::plant::{
    holding_voltage, static_deflection, static_equilibrium, Integrator, Plant, PlantSettings,
    PlantState,
};
use nalgebra::SVector;
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};
use std::hash::{Hash, Hasher};

/// Inputs of `pipeline` whose spec text is longer than this are skipped (bounded work).
pub const MAX_SPEC_LEN: usize = 64 * 1024;

/// The specs `pipeline`'s edit modes start from.
pub const BASES: [&str; 3] = [
    flebot_models::FLEBOT2_TOML,
    flebot_models::PLANAR2_TOML,
    flebot_models::FLEBOT2_CHAIN_TOML,
];

// ---------------------------------------------------------------------------------------
// (a) spec_loader

/// Bytes → text (lossy UTF-8) → `load` and, when it loads, the unit check.
pub fn spec_loader(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    if let Ok(spec) = flebot_model_spec::load("fuzz.toml", &text) {
        let _ = flebot_model_spec::units::check(&spec);
    }
}

// ---------------------------------------------------------------------------------------
// (b) pipeline

/// The spec text an input of `pipeline` stands for.
///
/// The first byte chooses the mode:
/// - `b'R'` (or any byte that is none of the three below): the rest is the spec text itself;
/// - `b'F'`: the FLEBOT II spec edited by the rest; `b'P'`: the planar spec edited by the rest;
///   `b'C'`: the chain-written FLEBOT II spec edited by the rest.
///
/// In the edit modes the rest is text (lossy UTF-8), one edit a line:
/// `N=TEXT` replaces line N (0-based, modulo the line count) by TEXT, `N+TEXT` inserts TEXT
/// before line N, `N-` deletes line N, and `N*K=A|B|C|D|E…` replaces line N by A, B repeated
/// K times, C, D repeated K times, E… (the parts between `|` alternate: once, K times; with
/// no `|` the whole TEXT is repeated; K ≤ 100 000): long or deeply nested expressions from
/// a short input. Other lines are ignored. So most inputs are near-valid specs and the
/// fuzzer reaches the derivation and the emission.
pub fn pipeline_text(data: &[u8]) -> String {
    let (mode, rest) = match data.split_first() {
        Some((m, r)) => (*m, r),
        None => return String::new(),
    };
    let base = match mode {
        b'F' => BASES[0],
        b'P' => BASES[1],
        b'C' => BASES[2],
        _ => return String::from_utf8_lossy(rest).into_owned(),
    };
    let mut lines: Vec<String> = base.lines().map(str::to_owned).collect();
    let edits = String::from_utf8_lossy(rest);
    for edit in edits.lines() {
        let digits = edit.bytes().take_while(u8::is_ascii_digit).count();
        if digits == 0 || digits > 6 {
            continue;
        }
        let n: usize = edit[..digits].parse().unwrap_or(0);
        let op = &edit[digits..];
        if lines.is_empty() {
            lines.push(String::new());
        }
        let i = n % lines.len();
        if let Some(t) = op.strip_prefix('=') {
            lines[i] = t.to_owned();
        } else if let Some(t) = op.strip_prefix('+') {
            lines.insert(i, t.to_owned());
        } else if op.starts_with('-') {
            lines.remove(i);
        } else if let Some(t) = op.strip_prefix('*') {
            let kd = t.bytes().take_while(u8::is_ascii_digit).count();
            if kd == 0 || kd > 6 || !t[kd..].starts_with('=') {
                continue;
            }
            let k: usize = t[..kd].parse::<usize>().unwrap_or(0).min(100_000);
            let parts: Vec<&str> = t[kd + 1..].split('|').collect();
            let len: usize = parts
                .iter()
                .enumerate()
                .map(|(j, p)| {
                    if j % 2 == 1 {
                        p.len().saturating_mul(k)
                    } else {
                        p.len()
                    }
                })
                .fold(0, usize::saturating_add);
            if len > MAX_SPEC_LEN {
                continue;
            }
            let mut line = String::with_capacity(len);
            for (j, p) in parts.iter().enumerate() {
                if j % 2 == 1 || parts.len() == 1 {
                    for _ in 0..k {
                        line.push_str(p);
                    }
                } else {
                    line.push_str(p);
                }
            }
            lines[i] = line;
        }
        if lines.iter().map(|l| l.len() + 1).sum::<usize>() > MAX_SPEC_LEN {
            break;
        }
    }
    let mut s = lines.join("\n");
    s.push('\n');
    s
}

/// The evaluation states' generator: `rand`'s `SmallRng`, seeded by a hash of the input (so
/// that an input always gives the same states).
fn states_rng(data: &[u8]) -> SmallRng {
    let mut h = std::hash::DefaultHasher::new();
    data.hash(&mut h);
    SmallRng::seed_from_u64(h.finish())
}

/// Accepted spec → derive → interpreter (every program at a few states) → emission.
pub fn pipeline(data: &[u8]) {
    let text = pipeline_text(data);
    if text.len() > MAX_SPEC_LEN {
        return;
    }
    // Debugging aid: FLEBOT_FUZZ_EXPLAIN=1 tells on stderr how far the input got;
    // FLEBOT_FUZZ_EXPLAIN=text prints the spec text the input stands for, and stops.
    let explain = std::env::var_os("FLEBOT_FUZZ_EXPLAIN");
    if explain.as_deref() == Some(std::ffi::OsStr::new("text")) {
        print!("{text}");
        return;
    }
    let explain = explain.is_some();
    let spec = match flebot_model_spec::load("fuzz.toml", &text) {
        Ok(s) => s,
        Err(e) => {
            if explain {
                eprintln!("load: {e}");
            }
            return;
        }
    };
    let _ = flebot_model_spec::units::check(&spec);
    let model = match flebot_codegen::derive(&spec, &Default::default()) {
        Ok(m) => m,
        Err(e) => {
            if explain {
                eprintln!("derive: {e}");
            }
            return;
        }
    };
    let interp = flebot_codegen::Interpreter::new(&model);
    let (nr, nf) = (model.n_r, model.n_f);
    let mut g = states_rng(data);
    // States: the origin, two pseudo-random ones near the working range, one large, one
    // with non-finite values.
    let mut states: Vec<[Vec<f64>; 4]> = Vec::new();
    let z = |n| vec![0.0; n];
    states.push([z(nr), z(nf), z(nr), z(nf)]);
    for scale in [
        (3.2, 0.02, 2.0, 0.2),
        (3.2, 0.02, 2.0, 0.2),
        (1e6, 10.0, 1e6, 1e3),
    ] {
        states.push([
            (0..nr)
                .map(|_| g.random_range(-scale.0..=scale.0))
                .collect(),
            (0..nf)
                .map(|_| g.random_range(-scale.1..=scale.1))
                .collect(),
            (0..nr)
                .map(|_| g.random_range(-scale.2..=scale.2))
                .collect(),
            (0..nf)
                .map(|_| g.random_range(-scale.3..=scale.3))
                .collect(),
        ]);
    }
    let weird = [f64::NAN, f64::INFINITY, -f64::INFINITY, 1e308, -0.0, 5e-324];
    let mut pick = || weird[g.random_range(0..weird.len())];
    states.push([
        (0..nr).map(|_| pick()).collect(),
        (0..nf).map(|_| pick()).collect(),
        (0..nr).map(|_| pick()).collect(),
        (0..nf).map(|_| pick()).collect(),
    ]);
    for [th, e, thd, ed] in &states {
        let vars = flebot_codegen::interp::var_values(&model, th, e, thd, ed, &|_| None);
        for p in &interp.programs {
            let _ = p.eval::<f64>(&vars);
        }
    }
    // The emission of the same derived model (what `generate` does after its derivation).
    let g = flebot_codegen::Config::new()
        .emit(&model, "fuzz.toml")
        .map(|(code, _)| code);
    if explain {
        eprintln!(
            "derived ({} programs); generate: {}",
            interp.programs.len(),
            match &g {
                Ok(code) => format!("ok, {} bytes", code.len()),
                Err(e) => format!("{e}"),
            }
        );
    }
}

// ---------------------------------------------------------------------------------------
// (c) tick_and_plant

/// Reads f64s from the input: a tag byte, then either a raw f64 (8 bytes, any bit pattern:
/// NaN, infinities, huge) or a scaled i16 (2 bytes) so that most values are moderate.
/// Past the end of the input every value is 0.
struct F64s<'a>(&'a [u8]);
impl F64s<'_> {
    fn byte(&mut self) -> u8 {
        match self.0.split_first() {
            Some((b, r)) => {
                self.0 = r;
                *b
            }
            None => 0,
        }
    }
    fn f64(&mut self) -> f64 {
        let tag = self.byte();
        if tag & 7 == 7 {
            let mut b = [0u8; 8];
            for x in b.iter_mut() {
                *x = self.byte();
            }
            f64::from_le_bytes(b)
        } else {
            let v = i16::from_le_bytes([self.byte(), self.byte()]) as f64 / 32768.0;
            // Scales 1e-3 .. 1e3.
            v * [1e-3, 1e-2, 1e-1, 1.0, 1e1, 1e2, 1e3][(tag & 7) as usize]
        }
    }
    fn vec<const N: usize>(&mut self) -> SVector<f64, N> {
        SVector::from_fn(|_, _| self.f64())
    }
}

fn finite<const N: usize>(v: &SVector<f64, N>) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The controller of `tick_and_plant`: bit 7 of `flags` picks the full law (its own design
/// every tick, the catch-up blend) instead of the paper's (no byte more read: the corpus
/// decodes as before).
fn controller(flags: u8) -> Controller<F2, 3, 4> {
    if flags & 128 != 0 {
        let settings = flebot_runtime::controller::SettingsBuilder::<F2, 3, 4>::default()
            .law(flebot_runtime::controller::Law::Full(
                flebot_runtime::controller::FullLaw::default(),
            ))
            .catch_up(1.0)
            .build()
            .expect("the full law's settings build");
        Controller::<F2, 3, 4>::new(settings)
    } else {
        Controller::<F2, 3, 4>::from_spec().expect("the spec's settings build")
    }
}

/// Controller ticks and plant steps of FLEBOT II at states and commands from the input.
pub fn tick_and_plant(data: &[u8]) {
    let mut r = F64s(data);
    let flags = r.byte();

    // The controller: a few ticks.
    let mut c = controller(flags);
    let ticks = 1 + (flags & 3) as usize;
    for _ in 0..ticks {
        let m = Measurement::<3, 4> {
            theta: r.vec(),
            e: r.vec(),
            theta_dot: r.vec(),
        };
        let rf = Reference::<3> {
            p: r.vec(),
            p_dot: r.vec(),
            p_ddot: r.vec(),
        };
        if let Ok(cmd) = c.tick(&m, &rf) {
            assert!(
                finite(&cmd.v_ref) && finite(&cmd.v_refg) && finite(&cmd.v_reff),
                "tick returned Ok with a non-finite command {cmd:?} for {m:?}, {rf:?}"
            );
            assert!(!cmd.sigma.is_nan(), "sigma is NaN: {cmd:?}");
        }
        let st = c.state();
        assert!(
            finite(&st.z) && finite(&st.chi1),
            "controller state non-finite after a tick: {st:?}"
        );
    }
    if flags & 4 != 0 {
        let (th, e, v) = (r.vec::<3>(), r.vec::<4>(), r.vec::<3>());
        if c.hold_at(&th, &e, &v).is_ok() {
            let st = c.state();
            assert!(finite(&st.z) && finite(&st.chi1), "hold_at: {st:?}");
        }
    }

    // The plant at an arbitrary state.
    let state = PlantState::<3, 4> {
        theta: r.vec(),
        e: r.vec(),
        theta_dot: r.vec(),
        e_dot: r.vec(),
    };
    let mut settings = PlantSettings::for_model::<F2, 3, 4>();
    // Steps per Ts 1 to 4; RK4 or ROS34PW2 by the lowest bit of theta[0] (no byte more read:
    // the corpus decodes as before).
    let steps = 1 + (flags >> 3 & 3) as usize;
    settings.integrator = if state.theta[0].to_bits() & 1 == 0 {
        Integrator::Rk4 { substeps: steps }
    } else {
        Integrator::RosenbrockW { steps }
    };
    settings.drivers = flags & 32 == 0;
    if flags & 64 != 0 {
        settings.damping_ratio = r.f64();
        settings.gauge_filter = r.f64();
        settings.ts = r.f64();
        settings.noise.theta = r.f64();
        settings.noise.e = r.f64();
        settings.noise.theta_dot = r.f64();
    }
    if let Ok(mut plant) = Plant::<F2, 3, 4>::new(state, settings) {
        let _ = plant.energy();
        let _ = plant.time_scales();
        let steps = 1 + (r.byte() & 7) as usize;
        for _ in 0..steps {
            let v = r.vec::<3>();
            match plant.step(&v) {
                Ok(()) => assert!(
                    plant.state().is_finite(),
                    "step returned Ok with a non-finite state {:?}",
                    plant.state()
                ),
                Err(_) => break,
            }
            let m = plant.measure();
            let _ = c.tick(
                &m,
                &Reference {
                    p: plant.tip(),
                    p_dot: SVector::zeros(),
                    p_ddot: SVector::zeros(),
                },
            );
        }
    }

    // The static solvers at arbitrary points.
    if flags & 128 != 0 {
        let (th, e) = (r.vec::<3>(), r.vec::<4>());
        if let Ok(e) = static_deflection(&F2::default(), &th, &e) {
            assert!(finite(&e), "static_deflection Ok non-finite: {e}");
            if let Ok(v) = holding_voltage(&F2::default(), &th, &e) {
                assert!(finite(&v), "holding_voltage Ok non-finite: {v}");
            }
        }
        let (p, guess) = (r.vec::<3>(), r.vec::<3>());
        if let Ok(s) = static_equilibrium(&F2::default(), &p, &guess) {
            assert!(s.is_finite(), "static_equilibrium Ok non-finite: {s:?}");
            let mut tip = SVector::<f64, 3>::zeros();
            F2::default().tip_position(&s.theta, &s.e, &mut tip);
            assert!(finite(&tip));
        }
    }
}
