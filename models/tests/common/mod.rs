//! A counting global allocator for the no-allocation tests: only allocations made by the
//! measuring thread inside a measured region are counted, and measured regions are
//! serialised, so the test harness's other threads cannot disturb the count.
//! Each test binary that uses it declares `mod common;` and so installs it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

pub struct Counting;

/// alloc + alloc_zeroed + realloc calls made while a thread was tracking.
pub static ALLOCS: AtomicUsize = AtomicUsize::new(0);
/// One measured region at a time (tests run on several threads).
static SERIAL: Mutex<()> = Mutex::new(());

thread_local! {
    // `const` initialiser and no destructor: reading it never allocates.
    static TRACKING: Cell<bool> = const { Cell::new(false) };
}

#[inline]
fn note() {
    if TRACKING.try_with(Cell::get).unwrap_or(false) {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
    }
}

#[allow(
    unsafe_code,
    reason = "a counting GlobalAlloc must implement an unsafe trait; it only forwards to System"
)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Stops tracking even when the measured closure panics.
struct StopTracking;
impl Drop for StopTracking {
    fn drop(&mut self) {
        TRACKING.with(|t| t.set(false));
    }
}

/// Run `f` and return how many allocations this thread made during it.
pub fn count_allocs<R>(f: impl FnOnce() -> R) -> (R, usize) {
    let _serial = SERIAL.lock().unwrap_or_else(PoisonError::into_inner);
    let before = ALLOCS.load(Ordering::SeqCst);
    let r = {
        let _stop = StopTracking;
        TRACKING.with(|t| t.set(true));
        f()
    };
    let after = ALLOCS.load(Ordering::SeqCst);
    (r, after - before)
}
