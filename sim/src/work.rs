//! The work of a run, estimated before it starts (issue 30 class 4): every documented limit
//! (trials, T, hold, Ts, integrator steps, the sweep's points, the laws) is reasonable alone,
//! but they multiply (a sweep at its point limit × 16 trials × the longest T and hold is
//! about 100 days of CPU). The estimate counts the plant's model evaluations (calls of its
//! forward dynamics: 4 per integrator step), which dominate a run's cost; `flebot simulate`
//! refuses a run beyond [`MAX_WORK`] unless `--max-work` raises the limit.

use crate::{Options, Setup};

/// Most plant model evaluations a `flebot simulate` runs without `--max-work`: 4·10⁹, about
/// an hour of CPU for FLEBOT II at [`SECONDS_PER_EVALUATION`].
pub const MAX_WORK: u64 = 4_000_000_000;

/// Most threads of `--jobs` (more than the machine's cores gain nothing; each thread costs its
/// stack).
pub const MAX_JOBS: usize = 256;

/// The work of a run: how many runs of the experiment's trials, and their plant model
/// evaluations in all.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Work {
    pub runs: usize,
    pub evaluations: f64,
}

impl Work {
    /// The work of one run of the experiment's trials with `opts` ([`crate::run_arm`]).
    pub fn of(setup: &Setup, opts: &Options) -> Work {
        let ticks = ((opts.t_motion + opts.hold) / opts.ts).round().max(0.0);
        Work {
            runs: 1,
            evaluations: setup.experiment.trials as f64
                * ticks
                * opts.integrator.calls_per_period() as f64,
        }
    }

    /// This work and `other`'s.
    pub fn plus(self, other: Work) -> Work {
        Work {
            runs: self.runs + other.runs,
            evaluations: self.evaluations + other.evaluations,
        }
    }

    /// The work of the runs of `opts`, one after the other.
    pub fn sum<'a>(setup: &Setup, opts: impl IntoIterator<Item = &'a Options>) -> Work {
        opts.into_iter()
            .fold(Work::default(), |w, o| w.plus(Work::of(setup, o)))
    }

    /// Within `limit` (plant model evaluations), or the error naming the run, its size and
    /// what to do.
    pub fn check(self, limit: u64) -> Result<(), String> {
        if self.evaluations <= limit as f64 {
            return Ok(());
        }
        let seconds = self.evaluations * SECONDS_PER_EVALUATION;
        let cpu = if seconds < 3600.0 {
            format!("{:.1} CPU-minutes", seconds / 60.0)
        } else {
            format!("{:.1} CPU-hours", seconds / 3600.0)
        };
        Err(format!(
            "--max-work {limit}: this run is estimated at {:.2e} plant model evaluations ({} \
             runs of the experiment's trials; about {cpu} at FLEBOT II's {:.1} µs per \
             evaluation): raise the limit with --max-work N if that is meant, or make the run \
             smaller (--T, --hold, fewer trials or [sweep] points, one --law, fewer \
             --substeps or --rosw-steps, --sweep or --suite alone)",
            self.evaluations,
            self.runs,
            SECONDS_PER_EVALUATION * 1e6,
        ))
    }
}

/// CPU time of one plant model evaluation of FLEBOT II with its controller's share, for the
/// error's estimate of hours: measured 0.60 µs with the paper's law and 0.70 µs with the full
/// law (`flebot simulate --law full --T 100 --hold 100`: 1.64·10⁶ evaluations in 1.15 s of
/// user time, release build, README "Limits and failure behaviour"), rounded up.
pub const SECONDS_PER_EVALUATION: f64 = 0.8e-6;
