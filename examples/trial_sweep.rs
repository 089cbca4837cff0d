//! Wall time of a sweep of N paper trials (N/2 runs of trials 1 and 2, `flebot::simulate::run`
//! with the default options and the plant payload stepped over 0.1–0.8 kg, the controller
//! keeping 0.3 kg), on every core (one thread per core, `std::thread::scope`):
//!
//! ```text
//! cargo run --release --example trial_sweep -- 1000
//! ```
//!
//! Prints the trials run, the threads, the wall time and the trials per second.

use std::time::Instant;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    let runs = n.div_ceil(2);
    let threads = std::thread::available_parallelism().map_or(1, |p| p.get());
    let t0 = Instant::now();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let stable = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if k >= runs {
                    break;
                }
                let opts = flebot::simulate::Options {
                    plant_payload: 0.1 + 0.7 * (k % 15) as f64 / 14.0,
                    ..flebot::simulate::flebot2_options()
                };
                if let Ok(trials) = flebot::simulate::run(&opts) {
                    let ok = trials.iter().filter(|t| t.stable).count();
                    stable.fetch_add(ok, std::sync::atomic::Ordering::Relaxed);
                }
            });
        }
    });
    let wall = t0.elapsed().as_secs_f64();
    println!(
        "{} trials ({} stable) on {threads} threads in {wall:.2} s wall: {:.0} trials/s",
        2 * runs,
        stable.into_inner(),
        2.0 * runs as f64 / wall
    );
}
