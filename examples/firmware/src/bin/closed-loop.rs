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
//!   to 1e-12 V, and exits with status 1 on any difference or missing line.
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
    }

    fn options() -> Result<Options, String> {
        let mut o = Options {
            laws: Law::ALL.to_vec(),
            ticks: experiment::TICKS,
            record: None,
            check: None,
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
                "--check" => o.check = Some(value()?.into()),
                _ => return Err(format!("unknown argument {a}")),
            }
        }
        Ok(o)
    }

    /// Prints the lines, keeps the commands, and writes the replay file.
    struct Host {
        law: Law,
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
            let _ = writeln!(self.out, "{line}");
            self.commands.insert((self.law.name(), s.k), s.command);
            if let Some(r) = &mut self.replay {
                r.extend_from_slice(&encode(&s.measurement, &s.reference));
            }
        }
    }

    pub fn main() -> Result<(), String> {
        let o = options()?;
        let mut commands = BTreeMap::new();
        for &law in &o.laws {
            let mut host = Host {
                law,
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
                    "{}: no command for tick {} of the {} law (the host has {} ticks)",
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
