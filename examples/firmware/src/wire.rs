//! What crosses between the firmware and the host: the command lines it prints and the
//! records the controller binary replays.
//!
//! A command line is `cmd <law> <k> <bits of V_ref[0]> … <bits of V_ref[NR-1]>`, each `f64`
//! as the 16 hex digits of its bits: exact, and without the float formatting code (which
//! would be most of the controller binary's flash). A record is one tick's measurement
//! (θ, e, θ̇) and reference (p, ṗ, p̈) as little-endian `f64`s.

use core::fmt;

use flebot_runtime::nalgebra::SVector;

use crate::closed_loop::{Hold, Summary};
use crate::law::{Law, Measurement, Reference};
use crate::{NF, NR};

/// One command line (its `Display` is the line, without the newline).
pub struct CommandLine<'a> {
    pub law: Law,
    pub k: usize,
    pub command: &'a [f64; NR],
}

impl fmt::Display for CommandLine<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "cmd {} {}", self.law.name(), self.k)?;
        for v in self.command {
            write!(f, " {:016x}", v.to_bits())?;
        }
        Ok(())
    }
}

/// Parses a command line; None for any other line.
pub fn parse_command(line: &str) -> Option<(Law, usize, [f64; NR])> {
    let mut it = line.split_ascii_whitespace();
    if it.next()? != "cmd" {
        return None;
    }
    let law = Law::from_name(it.next()?)?;
    let k = it.next()?.parse().ok()?;
    let mut v = [0.0; NR];
    for x in v.iter_mut() {
        *x = f64::from_bits(u64::from_str_radix(it.next()?, 16).ok()?);
    }
    it.next().is_none().then_some((law, k, v))
}

/// The summary line of a run: `summary <law>: <ticks> ticks, p_d(T) - p(T) = x, y, z mm,
/// max |V_ref| = a, b, c V` (for a person: the figures of `flebot simulate`'s table).
pub struct SummaryLine<'a> {
    pub law: Law,
    pub summary: &'a Summary,
}

impl fmt::Display for SummaryLine<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.summary;
        write!(f, "summary {}: {} ticks", self.law.name(), s.ticks)?;
        if let Some(e) = s.error_at_t {
            write!(f, ", p_d(T) - p(T) =")?;
            for (i, x) in e.iter().enumerate() {
                write!(f, "{}{:.2}", if i == 0 { " " } else { ", " }, x * 1e3)?;
            }
            write!(f, " mm")?;
        }
        write!(f, ", max |V_ref| =")?;
        for (i, x) in s.max_command.iter().enumerate() {
            write!(f, "{}{:.2}", if i == 0 { " " } else { ", " }, x)?;
        }
        write!(f, " V")
    }
}

/// `f64`s in a replay file's header: the controller's start (θ, e, v_hold).
pub const HEADER_VALUES: usize = NR + NF + NR;
/// Bytes of the header.
pub const HEADER_LEN: usize = 8 * HEADER_VALUES;

fn put<'a>(out: &mut [u8], values: impl Iterator<Item = &'a f64>) {
    for (chunk, v) in out.chunks_exact_mut(8).zip(values) {
        chunk.copy_from_slice(&v.to_le_bytes());
    }
}

fn get(bytes: &[u8], i: usize) -> f64 {
    let mut b = [0u8; 8];
    b.copy_from_slice(&bytes[8 * i..8 * i + 8]);
    f64::from_le_bytes(b)
}

/// The header of a replay file.
pub fn encode_header(h: &Hold) -> [u8; HEADER_LEN] {
    let mut out = [0u8; HEADER_LEN];
    put(
        &mut out,
        h.theta.iter().chain(h.e.iter()).chain(h.v_hold.iter()),
    );
    out
}

/// The start a replay file's header holds.
pub fn decode_header(bytes: &[u8; HEADER_LEN]) -> Hold {
    Hold {
        theta: SVector::from_fn(|i, _| get(bytes, i)),
        e: SVector::from_fn(|i, _| get(bytes, NR + i)),
        v_hold: SVector::from_fn(|i, _| get(bytes, NR + NF + i)),
    }
}

/// `f64`s in a record: θ, e, θ̇, p, ṗ, p̈.
pub const RECORD_VALUES: usize = 3 * NR + NF + 3 * NR;
/// Bytes of a record.
pub const RECORD_LEN: usize = 8 * RECORD_VALUES;

/// One tick's measurement and reference as a record.
pub fn encode(m: &Measurement<NR, NF>, r: &Reference<NR>) -> [u8; RECORD_LEN] {
    let mut out = [0u8; RECORD_LEN];
    let values = m
        .theta
        .iter()
        .chain(m.e.iter())
        .chain(m.theta_dot.iter())
        .chain(r.p.iter())
        .chain(r.p_dot.iter())
        .chain(r.p_ddot.iter());
    put(&mut out, values);
    out
}

/// The measurement and reference of a record.
pub fn decode(bytes: &[u8; RECORD_LEN]) -> (Measurement<NR, NF>, Reference<NR>) {
    let v = |i: usize| get(bytes, i);
    let joints = |first: usize| SVector::<f64, NR>::from_fn(|i, _| v(first + i));
    (
        Measurement {
            theta: joints(0),
            e: SVector::from_fn(|i, _| v(NR + i)),
            theta_dot: joints(NR + NF),
        },
        Reference {
            p: joints(2 * NR + NF),
            p_dot: joints(3 * NR + NF),
            p_ddot: joints(4 * NR + NF),
        },
    )
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::string::ToString;

    use super::*;

    fn values(first: f64) -> impl Iterator<Item = f64> {
        // Signs, zeros of both signs, subnormals, large and small magnitudes.
        let special = [-0.0, 0.0, 5e-324, -1.7976931348623157e308, 1e-300, -3.25];
        (0..).map(move |i| special.get(i).copied().unwrap_or(first * (i as f64 + 1.0)))
    }

    #[test]
    fn a_record_decodes_to_its_bits() {
        let mut v = values(0.1);
        let mut next = || v.next().unwrap_or(f64::NAN);
        let m = Measurement {
            theta: SVector::from_fn(|_, _| next()),
            e: SVector::from_fn(|_, _| next()),
            theta_dot: SVector::from_fn(|_, _| next()),
        };
        let r = Reference {
            p: SVector::from_fn(|_, _| next()),
            p_dot: SVector::from_fn(|_, _| next()),
            p_ddot: SVector::from_fn(|_, _| next()),
        };
        let (m2, r2) = decode(&encode(&m, &r));
        let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<std::vec::Vec<_>>();
        assert_eq!(bits(m.theta.as_slice()), bits(m2.theta.as_slice()));
        assert_eq!(bits(m.e.as_slice()), bits(m2.e.as_slice()));
        assert_eq!(bits(m.theta_dot.as_slice()), bits(m2.theta_dot.as_slice()));
        assert_eq!(bits(r.p.as_slice()), bits(r2.p.as_slice()));
        assert_eq!(bits(r.p_dot.as_slice()), bits(r2.p_dot.as_slice()));
        assert_eq!(bits(r.p_ddot.as_slice()), bits(r2.p_ddot.as_slice()));
    }

    #[test]
    fn a_header_decodes_to_its_start() {
        let mut v = values(-0.7);
        let mut next = || v.next().unwrap_or(f64::NAN);
        let h = Hold {
            theta: SVector::from_fn(|_, _| next()),
            e: SVector::from_fn(|_, _| next()),
            v_hold: SVector::from_fn(|_, _| next()),
        };
        let h2 = decode_header(&encode_header(&h));
        assert_eq!(h.theta.map(f64::to_bits), h2.theta.map(f64::to_bits));
        assert_eq!(h.e.map(f64::to_bits), h2.e.map(f64::to_bits));
        assert_eq!(h.v_hold.map(f64::to_bits), h2.v_hold.map(f64::to_bits));
    }

    #[test]
    fn a_command_line_parses_to_its_bits() {
        for law in Law::ALL {
            let mut v = values(1.3);
            let command: [f64; NR] = core::array::from_fn(|_| v.next().unwrap_or(f64::NAN));
            let line = CommandLine {
                law,
                k: 703,
                command: &command,
            }
            .to_string();
            let (l, k, c) = parse_command(&line).expect("parses");
            assert_eq!((l, k), (law, 703));
            assert_eq!(c.map(f64::to_bits), command.map(f64::to_bits), "{line}");
        }
    }

    #[test]
    fn other_lines_are_not_commands() {
        let good = CommandLine {
            law: Law::Paper,
            k: 1,
            command: &[1.0; NR],
        }
        .to_string();
        assert!(parse_command(&good).is_some());
        let fields: std::vec::Vec<&str> = good.split(' ').collect();
        let mut bad = std::vec![
            std::string::String::new(),
            "summary paper: 704 ticks".to_string(),
            "cost paper 1 5763 3240".to_string(),
            good.replacen("paper", "other", 1),
            good.replacen(" 1 ", " -1 ", 1),
            fields[..fields.len() - 1].join(" "),
            std::format!("{good} 3ff0000000000000"),
            good.replacen("3ff", "3fg", 1),
            std::format!("{good}0"),
        ];
        bad.push(good.replacen("cmd", "cmd2", 1));
        for line in &bad {
            assert_eq!(parse_command(line), None, "`{line}`");
        }
    }
}
