//! The paper's law alone, on its generated path (`Controller::tick_generated`, without the
//! hand-written reference tick, the full law and the payload estimator: see
//! [`flebot_firmware::law::Control::tick_generated`]), linked into the budget of issue 28,
//! 64 KiB of flash and 16 KiB of RAM (`link/budget/memory.x`): a build that does not fit
//! fails to link. Replays like the `controller` binary: `qemu.sh paper-tick DIR paper`.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!(
        "this binary runs on the microcontroller: build it with --target thumbv7em-none-eabihf \
         and run it with qemu.sh"
    );
    std::process::exit(2);
}

#[cfg(target_os = "none")]
#[cortex_m_rt::entry]
fn main() -> ! {
    use flebot_firmware::law::{Control, Law};
    use flebot_firmware::mcu::{self, Failure};
    mcu::exit((|| {
        let timer = mcu::start_timer()?;
        mcu::for_each_law(|dir, law| {
            if law != Law::Paper {
                return Err(Failure::Usage("this binary has the paper's law only"));
            }
            let new = || Control::new(Law::Paper);
            mcu::replay(&timer, dir, law, new, |c, k, m, r| {
                c.tick_generated(k, m, r)
            })
        })
    })())
}
