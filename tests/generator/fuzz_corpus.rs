//! Replays every checked-in fuzz input (`fuzz/corpus/<target>/*`, the minimised corpora and
//! the minimised crash inputs `crash-*`) through the same harness functions the cargo-fuzz
//! targets call (`fuzz/harness.rs`), on the stable toolchain, as part of
//! `cargo test --workspace`.
//!
//! A stack overflow (or any other abort) kills the whole process and a hang never returns,
//! so no input runs in the test's own process: each target's test re-invokes this test
//! executable as a child (`replay_child`, selected by the `FLEBOT_FUZZ_REPLAY_TARGET` and
//! `FLEBOT_FUZZ_REPLAY_FROM` environment variables), which replays the target's files in
//! order from a given index, each under `catch_unwind` in a fresh thread with an 8 MiB stack
//! (a main thread's, not a test thread's 2 MiB), and reports `BEGIN i` / `PANIC i msg` /
//! `END i` lines on stdout. The parent reads them as they come: a child that exits (an
//! abort) or is silent for longer than the per-input timeout (killed) in the middle of input
//! `i` marks `i` as crashed, with the child's exit status and the tail of its stderr, and a
//! new child carries on from `i + 1`. So one child replays the whole corpus when nothing
//! crashes, and every failing file is reported, whatever kind of failure it is.
//!
//! The test fails with the list of every failing file and its panic message (or the abort,
//! or the timeout). Per-input timeout: `FLEBOT_FUZZ_REPLAY_TIMEOUT` seconds (default 30).

use crate::harness;

use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

const TARGET_VAR: &str = "FLEBOT_FUZZ_REPLAY_TARGET";
const FROM_VAR: &str = "FLEBOT_FUZZ_REPLAY_FROM";
const MARK: &str = "@@flebot-fuzz-replay";

fn harness_fn(target: &str) -> fn(&[u8]) {
    match target {
        "spec_loader" => harness::spec_loader,
        "pipeline" => harness::pipeline,
        "tick_and_plant" => harness::tick_and_plant,
        _ => panic!("no fuzz target {target}"),
    }
}

/// The target's corpus files, sorted by name (the parent and the child agree on indices).
fn files(target: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus")
        .join(target);
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    v.sort();
    v
}

fn say(line: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{MARK} {line}");
    let _ = out.flush();
}

/// The child: replays the files of `$FLEBOT_FUZZ_REPLAY_TARGET` from `$FLEBOT_FUZZ_REPLAY_FROM`.
/// Without the variables (an ordinary test run) it does nothing.
#[test]
fn replay_child() {
    let Ok(target) = std::env::var(TARGET_VAR) else {
        return;
    };
    let from: usize = std::env::var(FROM_VAR)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    let run = harness_fn(&target);
    // The panic message of the current input, for the report (the default hook still prints
    // it, with the backtrace when RUST_BACKTRACE is set, to stderr).
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let msg = match info.payload().downcast_ref::<&str>() {
            Some(s) => s.to_string(),
            None => match info.payload().downcast_ref::<String>() {
                Some(s) => s.clone(),
                None => "<non-string panic payload>".into(),
            },
        };
        let loc = info
            .location()
            .map(|l| format!("{}:{}", l.file(), l.line()))
            .unwrap_or_default();
        LAST_PANIC.with(|p| *p.borrow_mut() = format!("{msg} (at {loc})"));
        default_hook(info);
    }));
    for (i, path) in files(&target).iter().enumerate().skip(from) {
        let data = std::fs::read(path).unwrap();
        say(&format!("BEGIN {i}"));
        // Also on stderr, so that the parent reports only this input's stderr on an abort.
        eprintln!("{MARK} BEGIN {i}");
        let r = std::thread::Builder::new()
            .stack_size(8 << 20)
            .spawn(move || {
                let r = std::panic::catch_unwind(|| run(&data));
                r.map_err(|_| LAST_PANIC.with(|p| p.borrow().clone()))
            })
            .unwrap()
            .join()
            .unwrap();
        if let Err(msg) = r {
            say(&format!("PANIC {i} {}", msg.replace('\n', "\\n")));
        }
        say(&format!("END {i}"));
    }
}

thread_local! {
    static LAST_PANIC: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
}

fn timeout() -> Duration {
    Duration::from_secs(
        std::env::var("FLEBOT_FUZZ_REPLAY_TIMEOUT")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(30),
    )
}

/// The parent: replays all of `target`'s files in children, returns the failures.
fn replay(target: &str) {
    let files = files(target);
    assert!(!files.is_empty(), "fuzz/corpus/{target} is empty");
    let exe = std::env::current_exe().unwrap();
    let mut failures: Vec<(PathBuf, String)> = Vec::new();
    let mut from = 0;
    let mut children = 0;
    while from < files.len() {
        children += 1;
        // The child test's name in this binary: its path without the crate's name.
        let child_test = concat!(module_path!(), "::replay_child");
        let child_test = child_test.split_once("::").map_or(child_test, |(_, t)| t);
        let mut child = Command::new(&exe)
            .args(["--exact", child_test, "--nocapture", "--test-threads=1"])
            .env(TARGET_VAR, target)
            .env(FROM_VAR, from.to_string())
            .env("RUST_BACKTRACE", "0")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (tx, rx) = mpsc::channel::<String>();
        let out = child.stdout.take().unwrap();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines() {
                let Ok(line) = line else { break };
                // Anywhere in the line: libtest's `test replay_child ... ` precedes the first.
                if let Some(at) = line.find(MARK) {
                    if tx.send(line[at + MARK.len()..].trim().to_string()).is_err() {
                        break;
                    }
                }
            }
        });
        let mut err_pipe = child.stderr.take().unwrap();
        let err_thread = std::thread::spawn(move || {
            let mut s = Vec::new();
            let _ = err_pipe.read_to_end(&mut s);
            String::from_utf8_lossy(&s).into_owned()
        });
        let mut current: Option<usize> = None;
        let mut died: Option<String> = None;
        loop {
            match rx.recv_timeout(timeout()) {
                Ok(line) => {
                    let mut it = line.splitn(3, ' ');
                    let (kind, i) = (it.next().unwrap_or(""), it.next().unwrap_or(""));
                    let i: usize = i.parse().unwrap_or(usize::MAX);
                    match kind {
                        "BEGIN" => current = Some(i),
                        "PANIC" => failures.push((
                            files[i].clone(),
                            format!("panicked: {}", it.next().unwrap_or("")),
                        )),
                        "END" => {
                            current = None;
                            from = i + 1;
                        }
                        _ => {}
                    }
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
                Err(mpsc::RecvTimeoutError::Timeout) => {
                    let _ = child.kill();
                    died = Some(format!("timed out (no result after {:?})", timeout()));
                    break;
                }
            }
        }
        let status = child.wait().unwrap();
        let stderr = err_thread.join().unwrap();
        if let Some(i) = current {
            let own = stderr
                .rfind(&format!("{MARK} BEGIN {i}\n"))
                .map_or(&stderr[..], |at| &stderr[at..]);
            let tail: Vec<&str> = own
                .lines()
                .skip(1)
                .filter(|l| !l.trim().is_empty())
                .collect();
            let tail = tail[tail.len().saturating_sub(3)..].join(" | ");
            let why = died.unwrap_or_else(|| format!("aborted ({status})"));
            failures.push((files[i].clone(), format!("{why}; stderr: {tail}")));
            from = i + 1;
        } else if from < files.len() {
            panic!(
                "the replay child for {target} stopped before file {from} without a crash \
                 ({status}); stderr:\n{stderr}"
            );
        }
    }
    eprintln!(
        "{target}: replayed {} files in {children} child process(es), {} failing",
        files.len(),
        failures.len()
    );
    if !failures.is_empty() {
        let list: Vec<String> = failures
            .iter()
            .map(|(p, m)| {
                format!(
                    "  {}: {m}",
                    p.strip_prefix(env!("CARGO_MANIFEST_DIR"))
                        .unwrap_or(p)
                        .display()
                )
            })
            .collect();
        panic!(
            "{} of {} fuzz/corpus/{target} inputs fail:\n{}",
            failures.len(),
            files.len(),
            list.join("\n")
        );
    }
}

#[test]
fn fuzz_corpus_spec_loader() {
    replay("spec_loader");
}

#[test]
fn fuzz_corpus_pipeline() {
    replay("pipeline");
}

#[test]
fn fuzz_corpus_tick_and_plant() {
    replay("tick_and_plant");
}
