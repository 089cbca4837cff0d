//! Allocation counting for the no-allocation tests, by `allocation-counter` (a dev-dependency
//! of this crate: linking it installs its counting global allocator in every test binary).
//! It counts only the allocations of the calling thread inside a measured region, so the test
//! harness's other threads cannot disturb a count; a reallocation counts as an allocation.
//! Each test binary of this crate declares it in its `main.rs`.

/// Run `f` and return how many allocations this thread made during it.
pub fn count_allocs<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let mut out = None;
    let info = allocation_counter::measure(|| out = Some(f()));
    let n = usize::try_from(info.count_total).unwrap_or(usize::MAX);
    (out.expect("the measured closure ran"), n)
}

use flebot_runtime::controller::{Command, ControlError};

/// What a run of controller ticks gave: each outcome counted once.
#[derive(Clone, Copy, Debug, Default)]
#[allow(dead_code)] // Not every test binary that declares `mod common;` ticks a controller.
pub struct TickCounts {
    pub ok: usize,
    pub saturated: usize,
    pub damped: usize,
    pub non_finite: usize,
    pub out_of_range: usize,
    pub near_singular: usize,
    pub model: usize,
    pub non_finite_command: usize,
}

#[allow(dead_code)]
impl TickCounts {
    /// Count one tick's result.
    pub fn record<const NR: usize>(&mut self, r: &Result<Command<NR>, ControlError>) {
        match r {
            Ok(cmd) => {
                self.ok += 1;
                self.saturated += usize::from(cmd.saturated);
                self.damped += usize::from(cmd.damped);
            }
            Err(ControlError::NonFinite { .. }) => self.non_finite += 1,
            Err(ControlError::OutOfRange { .. }) => self.out_of_range += 1,
            Err(ControlError::NearSingular { .. }) => self.near_singular += 1,
            Err(ControlError::Model(_))
            | Err(ControlError::Design(_))
            | Err(ControlError::Observer(_)) => self.model += 1,
            Err(ControlError::NonFiniteCommand) => self.non_finite_command += 1,
        }
    }
    /// The errors of every kind.
    pub fn errors(&self) -> usize {
        self.non_finite
            + self.out_of_range
            + self.near_singular
            + self.model
            + self.non_finite_command
    }
    /// Add another run's counts.
    pub fn add(&mut self, o: &TickCounts) {
        self.ok += o.ok;
        self.saturated += o.saturated;
        self.damped += o.damped;
        self.non_finite += o.non_finite;
        self.out_of_range += o.out_of_range;
        self.near_singular += o.near_singular;
        self.model += o.model;
        self.non_finite_command += o.non_finite_command;
    }
}
