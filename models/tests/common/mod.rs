//! Allocation counting for the no-allocation tests, by `allocation-counter` (a dev-dependency
//! of this crate: linking it installs its counting global allocator in every test binary).
//! It counts only the allocations of the calling thread inside a measured region, so the test
//! harness's other threads cannot disturb a count; a reallocation counts as an allocation.
//! Each test binary that uses it declares `mod common;`.

/// Run `f` and return how many allocations this thread made during it.
pub fn count_allocs<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let mut out = None;
    let info = allocation_counter::measure(|| out = Some(f()));
    let n = usize::try_from(info.count_total).unwrap_or(usize::MAX);
    (out.expect("the measured closure ran"), n)
}
