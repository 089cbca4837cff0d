//! Trial 1 of the experiment in closed loop, as `flebot simulate` runs it
//! (`sim/src/run.rs`): the plant (the same generated model, its forward dynamics
//! integrated by ROS34PW2 at Ts/8, exact sensors) starts at rest in static equilibrium with the
//! tip at the experiment's start point, the controller's integrators hold it there, and every
//! tick the controller reads the plant's measurement and the tabulated reference, and the
//! plant holds the command for one Ts.

use flebot_runtime::nalgebra::SVector;
use flebot_runtime::plant::{holding_voltage_with, static_equilibrium_with, Plant, PlantSettings};

use crate::experiment::{self, PATH};
use crate::law::{Control, Law, Measurement, Reference};
use crate::{check_experiment, model_with_payload, Arm, Error, NF, NR};

/// One tick of the loop: what the controller read and what it commanded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    pub k: usize,
    pub measurement: Measurement<NR, NF>,
    pub reference: Reference<NR>,
    /// V_ref, V.
    pub command: [f64; NR],
}

/// Where the controller starts: at rest at (θ, e), its integrators holding the arm there with
/// `v_hold` ([`Control::hold_at`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hold {
    pub theta: SVector<f64, NR>,
    pub e: SVector<f64, NF>,
    pub v_hold: SVector<f64, NR>,
}

/// What a run reports as it goes.
pub trait Observer {
    /// Before the first tick.
    fn start(&mut self, _hold: &Hold) {}
    /// After every tick.
    fn step(&mut self, step: &Step);
}

/// What a run gives, in `flebot simulate`'s terms.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    pub ticks: usize,
    /// p_d(T) − p(T), m (None when the run stopped before T).
    pub error_at_t: Option<[f64; NR]>,
    /// Largest |V_ref| per joint, V.
    pub max_command: [f64; NR],
}

/// The reference of tick `k` (the tabulated desired path at k·Ts).
pub fn reference(k: usize) -> Reference<NR> {
    let [p, p_dot, p_ddot] = PATH[k.min(experiment::TICKS)];
    Reference {
        p: SVector::from(p),
        p_dot: SVector::from(p_dot),
        p_ddot: SVector::from(p_ddot),
    }
}

/// Runs `ticks` ticks (at most the trial's, [`experiment::TICKS`]) of `law`.
pub fn run(law: Law, ticks: usize, observer: &mut impl Observer) -> Result<Summary, Error> {
    check_experiment()?;
    let ticks = ticks.min(experiment::TICKS);
    let model = model_with_payload(experiment::PAYLOAD.map(|(_, plant, _)| plant))?;
    let start = static_equilibrium_with(
        &model,
        0.0,
        &SVector::from(experiment::START_TIP),
        &SVector::from(experiment::START_GUESS),
    )
    .map_err(Error::Plant)?;
    let mut plant = Plant::with_model(model, start, PlantSettings::for_model::<Arm, NR, NF>())
        .map_err(Error::Plant)?;
    let mut control = Control::new(law)?;
    let v =
        holding_voltage_with(plant.model(), 0.0, &start.theta, &start.e).map_err(Error::Plant)?;
    control.hold_at(&start.theta, &start.e, &v)?;
    observer.start(&Hold {
        theta: start.theta,
        e: start.e,
        v_hold: v,
    });
    plant.set_time(0.0);
    control.begin_motion();
    let k_t = experiment::TICKS_TO_T;
    let mut summary = Summary {
        ticks: 0,
        error_at_t: None,
        max_command: [0.0; NR],
    };
    for k in 0..ticks {
        let reference = reference(k);
        let measurement = plant.measure();
        let command = control.tick(k, &measurement, &reference)?;
        observer.step(&Step {
            k,
            measurement,
            reference,
            command,
        });
        for (m, v) in summary.max_command.iter_mut().zip(command) {
            *m = m.max(v.abs());
        }
        plant.step(&SVector::from(command)).map_err(Error::Plant)?;
        summary.ticks = k + 1;
        if k + 1 == k_t {
            summary.error_at_t = Some((reference_p(k_t) - plant.tip()).into());
        }
        if let Some(index) = plant
            .state()
            .e
            .iter()
            .position(|x| x.abs() > experiment::DIVERGENCE)
        {
            return Err(Error::Diverged { k, index });
        }
    }
    Ok(summary)
}

fn reference_p(k: usize) -> SVector<f64, NR> {
    reference(k).p
}
