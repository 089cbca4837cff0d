//! FLEBOT II's generated controller on a microcontroller: a Cortex-M7
//! (`thumbv7em-none-eabihf`, double-precision FPU), run under QEMU's `mps2-an500`.
//!
//! This library is `no_std` and builds for the microcontroller and for the host alike, so that
//! the host can run the very same loop on the same (libm) path and compare the commands:
//!
//! - [`law`]: the controller, built as `flebot simulate` builds it for the paper's law and for
//!   the full law; the only place that names the controller's API.
//! - [`closed_loop`]: trial 1 of the experiment with the plant simulated on the same
//!   processor (generated forward dynamics, ROS34PW2), as `flebot simulate` runs it.
//! - [`wire`]: the lines the firmware prints (every command as the bits of its `f64`s) and the
//!   records the controller binary replays (a tick's measurement and reference).
//! - [`mcu`] (on the microcontroller only): the cycle timer around a tick and the stack scan.
//!
//! The binaries: `closed-loop` (controller and plant, both laws) and `controller` (the
//! controller alone, fed recorded measurements over semihosting, linked into the budget of
//! 64 KiB of flash and 16 KiB of RAM); on the host, `closed-loop` also records those
//! measurements and compares the emulator's output with its own.
#![no_std]
#![deny(unsafe_code)]

#[cfg(not(target_os = "none"))]
extern crate std;

pub mod closed_loop;
pub mod law;
#[cfg(target_os = "none")]
pub mod mcu;
pub mod wire;

/// The experiment, tabulated by `build.rs` from `experiments/flebot2-trials.toml`.
pub mod experiment {
    include!(concat!(env!("OUT_DIR"), "/experiment.rs"));
}

/// The arm: FLEBOT II's generated module, `flebot_models::flebot2` (`models/flebot2.toml`).
pub use flebot_models::flebot2 as arm;
pub type Arm = arm::Model;
pub const NR: usize = arm::N_R;
pub const NF: usize = arm::N_F;

// The experiment's task space is the arm's.
const _: () = assert!(experiment::DIM == NR);

/// The `main` of a binary that runs on the microcontroller only, built for the host.
#[cfg(not(target_os = "none"))]
pub fn microcontroller_only() -> ! {
    std::eprintln!(
        "this binary runs on the microcontroller: build it with --target thumbv7em-none-eabihf \
         and run it with qemu.sh"
    );
    std::process::exit(2)
}

/// Why a run stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Error {
    /// The experiment was tabulated for another arm or another Ts than the one linked.
    Experiment(&'static str),
    /// A controller or estimator setting was refused (the setting's name).
    Settings(&'static str),
    /// The payload parameter was refused by the model.
    Param(flebot_runtime::ParamError),
    /// The plant refused a setting or a step.
    Plant(flebot_runtime::plant::PlantError),
    /// The controller refused tick `k`.
    Tick { k: usize, error: law::ControlError },
    /// The generated tick could not decide tick `k` alone, and the reference tick it would
    /// hand over to is not linked ([`law::Control::tick_generated`]).
    Fallback { k: usize },
    /// A deflection beyond the experiment's divergence limit after tick `k`.
    Diverged { k: usize, index: usize },
    /// A replay record is malformed.
    Record,
}

impl core::fmt::Display for Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Error::Experiment(what) => write!(f, "experiment: {what}"),
            Error::Settings(s) => write!(f, "controller setting `{s}` refused"),
            Error::Param(e) => write!(f, "payload: {e}"),
            Error::Plant(e) => write!(f, "plant: {e}"),
            Error::Tick { k, error } => write!(f, "tick {k}: {error}"),
            Error::Fallback { k } => write!(f, "tick {k}: {}", self.what()),
            Error::Diverged { k, index } => {
                write!(
                    f,
                    "tick {k}: deflection e[{index}] beyond the divergence limit"
                )
            }
            Error::Record => write!(f, "a replay record is malformed"),
        }
    }
}

impl Error {
    /// What went wrong, without the values: for a firmware that links no float formatting.
    pub fn what(&self) -> &'static str {
        match self {
            Error::Experiment(what) => what,
            Error::Settings(_) => "a controller setting was refused",
            Error::Param(_) => "the payload parameter was refused",
            Error::Plant(_) => "the plant refused a setting or a step",
            Error::Tick { error, .. } => law::describe(error),
            Error::Fallback { .. } => {
                "the generated tick cannot decide alone, and the reference tick is not linked"
            }
            Error::Diverged { .. } => "a deflection beyond the divergence limit",
            Error::Record => "a replay record is malformed",
        }
    }

    /// The tick it happened at, if any.
    pub fn tick(&self) -> Option<usize> {
        match *self {
            Error::Tick { k, .. } | Error::Fallback { k } | Error::Diverged { k, .. } => Some(k),
            _ => None,
        }
    }
}

/// The arm's model with the experiment's payload parameter set to `payload` (as
/// `flebot simulate` sets the plant's and the controller's).
pub fn model_with_payload(payload: Option<f64>) -> Result<Arm, Error> {
    let mut m = Arm::default();
    if let (Some((name, _, _)), Some(v)) = (experiment::PAYLOAD, payload) {
        m.set_param(name, v).map_err(Error::Param)?;
    }
    Ok(m)
}

/// Refuses an experiment tabulated for another arm or sampling period.
pub fn check_experiment() -> Result<(), Error> {
    use flebot_runtime::ArmModel;
    if experiment::ARM != <Arm as ArmModel<NR, NF>>::NAME {
        return Err(Error::Experiment(
            "it is for another arm than the one linked",
        ));
    }
    if experiment::TS != <Arm as ArmModel<NR, NF>>::TS {
        return Err(Error::Experiment(
            "it was tabulated at another Ts than the arm's",
        ));
    }
    Ok(())
}
