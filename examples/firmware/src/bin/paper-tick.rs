//! The paper's law alone, on its generated path (`Controller::tick_generated`, without the
//! hand-written reference tick, the full law and the payload estimator: see
//! [`flebot_firmware::law::Control::tick_generated`]), linked into the budget of issue 28,
//! 64 KiB of flash and 16 KiB of RAM (`link/budget/memory.x`): a build that does not fit
//! fails to link. Replays like the `controller` binary: `qemu.sh paper-tick DIR paper`.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {
    flebot_firmware::microcontroller_only()
}

#[cfg(target_os = "none")]
#[cortex_m_rt::entry]
fn main() -> ! {
    flebot_firmware::mcu::replay_main::<true>()
}
