//! The controller alone, as it would run beside the drives: every tick it reads a measurement
//! and a reference and writes the command; here they come from a replay file over
//! semihosting (`closed-loop --record DIR` on the host writes `DIR/<law>.bin`: the
//! controller's start, then every tick's measurement and reference) and the commands go to the
//! host's standard output. Both laws, through `Controller::tick` (the generated tick with the
//! hand-written reference behind it, the full law, the payload estimator): linked into the
//! emulator's memory (`link/board/memory.x`).
//!
//! `qemu.sh controller DIR LAW...`: for each law the command lines
//! ([`flebot_firmware::wire::CommandLine`]) and `cost <law> <k> <counts> <stack>` per tick
//! ([`flebot_firmware::mcu::replay`]), after one `calibration` line
//! ([`flebot_firmware::mcu::start_timer`]).
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {
    flebot_firmware::microcontroller_only()
}

#[cfg(target_os = "none")]
#[cortex_m_rt::entry]
fn main() -> ! {
    flebot_firmware::mcu::replay_main::<false>()
}
