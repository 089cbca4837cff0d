//! The controller, as `flebot simulate` builds it (`sim/src/run.rs`, `controller`): the
//! only module that names `flebot_runtime::controller` and `flebot_runtime::estimator`, so
//! that a change of the controller's API is a change here.

use flebot_runtime::controller::{
    Controller, FullLaw, Law as ControlLaw, PaperLaw, SettingsBuilder, DEFAULT_FULL_RADIUS,
};
use flebot_runtime::estimator::{parameter_name, EstimatorSettings, PayloadEstimator};
use flebot_runtime::nalgebra::SVector;
use flebot_runtime::{ArmModel, ControlModel};

pub use flebot_runtime::controller::{ControlError, Measurement, Reference};

use crate::{experiment, model_with_payload, Arm, Error, NF, NR};

/// `flebot simulate`'s default catch-up blend of the full law (`--catch-up 1`), s.
pub const CATCH_UP: f64 = 1.0;

/// What a refused tick's error says, without its values (for a firmware that links no float
/// formatting).
pub fn describe(e: &ControlError) -> &'static str {
    match e {
        ControlError::NonFinite { .. } => "a measurement or a reference is not finite",
        ControlError::OutOfRange { .. } => "a measurement is beyond its range",
        ControlError::NearSingular { .. } => "J_theta is near singular",
        ControlError::Model(_) => "a matrix of the fast subsystem is singular here",
        ControlError::NonFiniteCommand => "the command is not finite",
        ControlError::Design(_) => "the full law's design has no gain here",
        ControlError::Observer(_) => "the observer's filter has no gain here",
    }
}

/// Which law runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Law {
    /// The paper's composite law, eq (13) and eq (46)-(48): the generated tick.
    Paper,
    /// The full law (issue 13): the fast subsystem designed every tick on the true input
    /// channel, the catch-up blend, the online payload estimate.
    Full,
}

impl Law {
    pub const ALL: [Law; 2] = [Law::Paper, Law::Full];

    /// `paper` or `full` (as `flebot simulate --law`).
    pub fn name(self) -> &'static str {
        match self {
            Law::Paper => "paper",
            Law::Full => "full",
        }
    }

    pub fn from_name(name: &str) -> Option<Law> {
        Law::ALL.into_iter().find(|l| l.name() == name)
    }
}

/// The controller of one law, with the experiment's controller payload.
#[derive(Clone, Debug)]
pub struct Control {
    ctl: Controller<Arm, NR, NF>,
}

impl Control {
    /// The settings of `flebot simulate --law paper|full` with its defaults (the spec's Ts,
    /// poles and gains, eq (18) with the desired slow acceleration, physical-time gains; for
    /// the full law radius 0.90, a 1 s catch-up and the payload estimate), the divergence
    /// limit of the experiment as the largest admissible deflection.
    pub fn new(law: Law) -> Result<Control, Error> {
        let b = SettingsBuilder::<Arm, NR, NF>::default().ts(<Arm as ArmModel<NR, NF>>::TS);
        let b = match law {
            Law::Paper => b.law(ControlLaw::Paper(PaperLaw::new(
                <Arm as ControlModel<NR, NF>>::POLES,
            ))),
            Law::Full => b
                .law(ControlLaw::Full(FullLaw {
                    radius: DEFAULT_FULL_RADIUS,
                    ..FullLaw::default()
                }))
                .catch_up(CATCH_UP),
        };
        let settings = b
            .max_deflection(experiment::DIVERGENCE)
            .build()
            .map_err(|e| Error::Settings(e.setting()))?;
        let payload = experiment::PAYLOAD.map(|(_, _, controller)| controller);
        let mut ctl = Controller::with_model(model_with_payload(payload)?, settings);
        if let (Law::Full, Some((name, _, controller))) = (law, experiment::PAYLOAD) {
            let name = parameter_name::<Arm, NR, NF>(name).ok_or(Error::Settings("parameter"))?;
            let est = EstimatorSettings {
                initial: controller,
                ..EstimatorSettings::new(name, settings.ts)
            };
            let est = PayloadEstimator::new(ctl.model(), est)
                .map_err(|e| Error::Settings(e.setting()))?;
            ctl.set_estimator(Some(est));
        }
        Ok(Control { ctl })
    }

    /// Integrators set for a bumpless start at rest at (θ, e) held by `v_hold`.
    pub fn hold_at(
        &mut self,
        theta: &SVector<f64, NR>,
        e: &SVector<f64, NF>,
        v_hold: &SVector<f64, NR>,
    ) -> Result<(), Error> {
        self.ctl
            .hold_at(theta, e, v_hold)
            .map_err(|error| Error::Tick { k: 0, error })
    }

    /// A motion starts (the full law's catch-up blend takes the tip's offset at the next tick).
    pub fn begin_motion(&mut self) {
        self.ctl.begin_motion();
    }

    /// Tick `k` (`Controller::tick`): the command V_ref, V.
    #[inline(never)]
    pub fn tick(
        &mut self,
        k: usize,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
    ) -> Result<[f64; NR], Error> {
        match self.ctl.tick(m, r) {
            Ok(c) => Ok(c.v_ref.into()),
            Err(error) => Err(Error::Tick { k, error }),
        }
    }

    /// Tick `k` of the paper's law on its generated path alone (`Controller::tick_generated`:
    /// the input checks, the generated tick, the driver limit, conditional integration and
    /// the integrator bound), without the hand-written reference tick that `tick` hands over
    /// to where the generated tick cannot decide alone (a failed pivot, J_θ below the
    /// singularity threshold, a value not finite): there it is [`Error::Fallback`]. Under the
    /// default singularity policy the reference refuses those ticks too, with its own error
    /// (but for rounding at the edges of the tests: its σ̂ and pivots are computed otherwise).
    /// What a paper's-law firmware needs, without linking the full law and the reference.
    #[inline(never)]
    pub fn tick_generated(
        &mut self,
        k: usize,
        m: &Measurement<NR, NF>,
        r: &Reference<NR>,
    ) -> Result<[f64; NR], Error> {
        match self.ctl.tick_generated(m, r) {
            Ok(Some(c)) => Ok(c.v_ref.into()),
            Ok(None) => Err(Error::Fallback { k }),
            Err(error) => Err(Error::Tick { k, error }),
        }
    }
}
