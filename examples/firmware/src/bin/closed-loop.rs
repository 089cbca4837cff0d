//! Trial 1 in closed loop for the paper's law and the full law, controller and plant on one
//! processor, every command printed ([`flebot_firmware::wire`]).
//!
//! On the microcontroller (`--target thumbv7em-none-eabihf`, run by `qemu.sh`) it prints to the
//! host over semihosting and exits with status 0, or 1 after an error. On the host the same
//! loop runs on the same libm path and, besides printing,
//!
//! - `--record DIR` writes `DIR/<law>.bin`, the controller's start and every tick's
//!   measurement and reference, for the `controller` binary to replay;
//! - `--check FILE` compares the command lines of FILE (the emulator's output) with its own,
//!   to 1e-12 V, and exits with status 1 on any difference or missing line;
//! - `--cost FILE [--icount-shift S] [--clock-mhz F]` runs nothing: it reads the `calibration`,
//!   `cost` and `stack` lines of a `controller` or `paper-tick` run under
//!   `QEMU_ICOUNT=S` (default 7) and prints per law the instructions per tick (SysTick counts
//!   · 40 ns / 2^S ns, less the empty interval's), their time at F MHz (default 480) at one
//!   instruction a cycle as a share of Ts, and the stack; with `--max-share P` it exits with
//!   status 1 when a law's longest tick takes more than P % of Ts there.
//!
//! Options (host): `--law paper|full|both` (default both), `--ticks N` (default the whole
//! trial: (T + hold) / Ts).
#![cfg_attr(target_os = "none", no_std, no_main)]

use flebot_firmware::closed_loop::{self, Observer, Step};
use flebot_firmware::law::Law;
use flebot_firmware::wire::{CommandLine, SummaryLine};
use flebot_firmware::{experiment, Error};

#[cfg(target_os = "none")]
mod mcu {
    use super::*;
    use semihosting::{eprintln, println};

    struct Print(Law);

    impl Observer for Print {
        fn step(&mut self, s: &Step) {
            println!(
                "{}",
                CommandLine {
                    law: self.0,
                    k: s.k,
                    command: &s.command
                }
            );
        }
    }

    fn run() -> Result<(), Error> {
        for law in Law::ALL {
            let summary = closed_loop::run(law, experiment::TICKS, &mut Print(law))?;
            println!(
                "{}",
                SummaryLine {
                    law,
                    summary: &summary
                }
            );
        }
        Ok(())
    }

    #[cortex_m_rt::entry]
    fn main() -> ! {
        let code = match run() {
            Ok(()) => 0,
            Err(e) => {
                eprintln!("error: {e}");
                1
            }
        };
        semihosting::process::exit(code)
    }
}

#[cfg(not(target_os = "none"))]
fn main() -> std::process::ExitCode {
    match host::main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(not(target_os = "none"))]
mod host {
    use std::collections::BTreeMap;
    use std::io::Write as _;
    use std::path::PathBuf;

    use super::*;
    use flebot_firmware::closed_loop::Hold;
    use flebot_firmware::wire::{encode, encode_header, parse_command};
    use flebot_firmware::NR;

    /// The emulator's commands must equal the host's to this, V.
    const TOLERANCE: f64 = 1e-12;

    struct Options {
        laws: Vec<Law>,
        ticks: usize,
        record: Option<PathBuf>,
        check: Option<PathBuf>,
        cost: Option<PathBuf>,
        shift: u32,
        clock_mhz: f64,
        max_share: Option<f64>,
    }

    fn options() -> Result<Options, String> {
        let mut o = Options {
            laws: Law::ALL.to_vec(),
            ticks: experiment::TICKS,
            record: None,
            check: None,
            cost: None,
            shift: 7,
            clock_mhz: 480.0,
            max_share: None,
        };
        let mut args = std::env::args().skip(1);
        while let Some(a) = args.next() {
            let mut value = || args.next().ok_or(format!("{a} needs a value"));
            match a.as_str() {
                "--law" => {
                    let v = value()?;
                    o.laws = match v.as_str() {
                        "both" => Law::ALL.to_vec(),
                        name => vec![Law::from_name(name)
                            .ok_or(format!("--law {name}: paper, full or both"))?],
                    };
                }
                "--ticks" => {
                    let v = value()?;
                    o.ticks = v
                        .parse()
                        .ok()
                        .filter(|n| (1..=experiment::TICKS).contains(n))
                        .ok_or(format!("--ticks {v}: 1 to {}", experiment::TICKS))?;
                }
                "--record" => o.record = Some(value()?.into()),
                "--cost" => o.cost = Some(value()?.into()),
                "--icount-shift" => {
                    let v = value()?;
                    o.shift = v
                        .parse()
                        .ok()
                        .filter(|s| (0..=10).contains(s))
                        .ok_or(format!("--icount-shift {v}: 0 to 10"))?;
                }
                "--max-share" => {
                    let v = value()?;
                    o.max_share = Some(
                        v.parse()
                            .ok()
                            .filter(|p: &f64| *p > 0.0 && *p <= 100.0)
                            .ok_or(format!("--max-share {v}: a percentage in (0, 100]"))?,
                    );
                }
                "--clock-mhz" => {
                    let v = value()?;
                    o.clock_mhz = v
                        .parse()
                        .ok()
                        .filter(|f: &f64| f.is_finite() && *f > 0.0)
                        .ok_or(format!("--clock-mhz {v}: a frequency > 0"))?;
                }
                "--check" => o.check = Some(value()?.into()),
                _ => return Err(format!("unknown argument {a}")),
            }
        }
        Ok(o)
    }

    /// Prints the lines, keeps the commands, and writes the replay file.
    struct Host {
        law: Law,
        /// Print the command lines (not with `--check`, which prints its verdict).
        print: bool,
        out: std::io::StdoutLock<'static>,
        commands: BTreeMap<(&'static str, usize), [f64; NR]>,
        replay: Option<Vec<u8>>,
    }

    impl Observer for Host {
        fn start(&mut self, hold: &Hold) {
            if let Some(r) = &mut self.replay {
                r.extend_from_slice(&encode_header(hold));
            }
        }
        fn step(&mut self, s: &Step) {
            let line = CommandLine {
                law: self.law,
                k: s.k,
                command: &s.command,
            };
            if self.print {
                let _ = writeln!(self.out, "{line}");
            }
            self.commands.insert((self.law.name(), s.k), s.command);
            if let Some(r) = &mut self.replay {
                r.extend_from_slice(&encode(&s.measurement, &s.reference));
            }
        }
    }

    pub fn main() -> Result<(), String> {
        let o = options()?;
        if let Some(file) = &o.cost {
            return super::cost::report(file, o.shift, o.clock_mhz, o.max_share);
        }
        let mut commands = BTreeMap::new();
        for &law in &o.laws {
            let mut host = Host {
                law,
                print: o.check.is_none(),
                out: std::io::stdout().lock(),
                commands: BTreeMap::new(),
                replay: o.record.as_ref().map(|_| Vec::new()),
            };
            let summary =
                closed_loop::run(law, o.ticks, &mut host).map_err(|e: Error| e.to_string())?;
            let _ = writeln!(
                host.out,
                "{}",
                SummaryLine {
                    law,
                    summary: &summary
                }
            );
            if let (Some(dir), Some(bytes)) = (&o.record, &host.replay) {
                std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
                let path = dir.join(format!("{}.bin", law.name()));
                std::fs::write(&path, bytes).map_err(|e| format!("{}: {e}", path.display()))?;
            }
            commands.append(&mut host.commands);
        }
        match &o.check {
            Some(file) => check(file, &commands),
            None => Ok(()),
        }
    }

    /// The command lines of `file` against the host's: the same ticks, every command within
    /// [`TOLERANCE`].
    fn check(
        file: &std::path::Path,
        host: &BTreeMap<(&'static str, usize), [f64; NR]>,
    ) -> Result<(), String> {
        let text = std::fs::read_to_string(file).map_err(|e| format!("{}: {e}", file.display()))?;
        let mut theirs = BTreeMap::new();
        for line in text.lines() {
            if let Some((law, k, v)) = parse_command(line) {
                if theirs.insert((law.name(), k), v).is_some() {
                    return Err(format!(
                        "{}: tick {k} of {} twice",
                        file.display(),
                        law.name()
                    ));
                }
            }
        }
        let (mut worst, mut identical, mut n) = (0.0f64, 0usize, 0usize);
        for (key, ours) in host {
            let Some(v) = theirs.remove(key) else {
                return Err(format!(
                    "{}: no command for tick {} of the {} law (the host ran {} ticks in all)",
                    file.display(),
                    key.1,
                    key.0,
                    host.len()
                ));
            };
            for (a, b) in ours.iter().zip(v) {
                let d = (a - b).abs();
                if !(d <= TOLERANCE) {
                    return Err(format!(
                        "{}: tick {} of the {} law: {b:e} V against the host's {a:e} V \
                         (difference {d:e} > {TOLERANCE:e})",
                        file.display(),
                        key.1,
                        key.0
                    ));
                }
                worst = worst.max(d);
                identical += usize::from(a.to_bits() == b.to_bits());
                n += 1;
            }
        }
        if let Some(((law, k), _)) = theirs.into_iter().next() {
            return Err(format!(
                "{}: tick {k} of the {law} law, which the host did not run",
                file.display()
            ));
        }
        eprintln!(
            "{}: {n} commands equal the host's (largest difference {worst:e} V, tolerance \
             {TOLERANCE:e}; {identical} of {n} bit for bit)",
            file.display()
        );
        Ok(())
    }
}

/// The cost lines of a `controller` or `paper-tick` run, summarised.
#[cfg(not(target_os = "none"))]
mod cost {
    use std::path::Path;

    use flebot_firmware::experiment::TS;

    /// SysTick's clock on QEMU's MPS2 boards (the core clock, `SYSCLK_FRQ`): 25 MHz, 40 ns.
    const SYSTICK_NS: f64 = 40.0;

    #[derive(Default)]
    struct Law {
        counts: Vec<u64>,
        tick_stack: usize,
        stack: Option<[usize; 3]>,
    }

    fn entry<'a>(laws: &'a mut Vec<(String, Law)>, name: &str) -> &'a mut Law {
        let i = match laws.iter().position(|(n, _)| n == name) {
            Some(i) => i,
            None => {
                laws.push((name.to_string(), Law::default()));
                laws.len() - 1
            }
        };
        &mut laws[i].1
    }

    fn numbers<T: std::str::FromStr>(it: std::str::SplitAsciiWhitespace<'_>) -> Option<Vec<T>> {
        it.map(|x| x.parse().ok()).collect()
    }

    pub fn report(
        file: &Path,
        shift: u32,
        clock_mhz: f64,
        max_share: Option<f64>,
    ) -> Result<(), String> {
        let text = std::fs::read_to_string(file).map_err(|e| format!("{}: {e}", file.display()))?;
        let bad = |line: &str| format!("{}: malformed line `{line}`", file.display());
        let (mut calibration, mut control) = (None, None);
        // In the order of the file.
        let mut laws: Vec<(String, Law)> = Vec::new();
        for line in text.lines() {
            let mut it = line.split_ascii_whitespace();
            match it.next() {
                Some("calibration") => {
                    let v: Vec<u64> = numbers(it).filter(|v| v.len() == 3).ok_or(bad(line))?;
                    calibration = Some((v[0], v[1], v[2]));
                }
                Some("size") => {
                    let v: Vec<String> = it.map(String::from).collect();
                    if v.len() == 2 && v[0] == "control" {
                        control = v[1].parse::<usize>().ok();
                    }
                }
                Some("cost") => {
                    let law = it.next().ok_or(bad(line))?;
                    let v: Vec<u64> = numbers(it).filter(|v| v.len() == 3).ok_or(bad(line))?;
                    let l = entry(&mut laws, law);
                    l.counts.push(v[1]);
                    l.tick_stack = l.tick_stack.max(v[2] as usize);
                }
                Some("stack") => {
                    let law = it.next().ok_or(bad(line))?;
                    let v: Vec<usize> = numbers(it).filter(|v| v.len() == 3).ok_or(bad(line))?;
                    entry(&mut laws, law).stack = Some([v[0], v[1], v[2]]);
                }
                _ => {}
            }
        }
        let (empty, delay, n) =
            calibration.ok_or(format!("{}: no calibration line", file.display()))?;
        let per_instruction = f64::from(1u32 << shift) / SYSTICK_NS;
        let instructions =
            |c: u64| (c.saturating_sub(empty) as f64 / per_instruction).round() as u64;
        println!(
            "{}: -icount shift={shift}: {per_instruction} SysTick counts an instruction; an empty \
             interval {empty} counts (subtracted); cortex_m::asm::delay({n}): {} instructions \
             measured, {} executed in its loop ({} turns of subs, bne)",
            file.display(),
            instructions(delay),
            2 * (n + 1),
            n + 1
        );
        if let Some(c) = control {
            println!("the controller's state (size_of::<Control>()): {c} bytes");
        }
        println!(
            "| law | ticks | instructions per tick, min / median / max | max at {clock_mhz} MHz, \
             1 instruction a cycle | of Ts | stack of a tick | stack in all |"
        );
        println!("|---|---:|---:|---:|---:|---:|---:|");
        let mut over = Vec::new();
        for (name, l) in &laws {
            let mut v: Vec<u64> = l.counts.iter().map(|&c| instructions(c)).collect();
            v.sort_unstable();
            let (Some(&min), Some(&max)) = (v.first(), v.last()) else {
                continue;
            };
            let median = v[v.len() / 2];
            let us = max as f64 / clock_mhz;
            let all = l.stack.map_or("?".to_string(), |[depth, tick, io]| {
                format!("{} B", depth + tick.max(io))
            });
            let share = 100.0 * us * 1e-6 / TS;
            println!(
                "| {name} | {} | {min} / {median} / {max} | {us:.1} µs | {share:.2} % | {} B | {all} |",
                v.len(),
                l.tick_stack
            );
            if max_share.is_some_and(|p| !(share <= p)) {
                over.push(format!("{name} ({share:.2} %)"));
            }
        }
        if laws.is_empty() {
            return Err(format!("{}: no cost lines", file.display()));
        }
        match (max_share, over.is_empty()) {
            (Some(p), false) => Err(format!(
                "a tick takes more than {p} % of Ts at {clock_mhz} MHz: {}",
                over.join(", ")
            )),
            _ => Ok(()),
        }
    }
}
