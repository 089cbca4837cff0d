//! What the sensors give at one tick: the one signal type the controller, the payload
//! estimator and the plant simulator share (so that none of them imports another for it).

use nalgebra::SVector;

/// The measurements of one tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement<const NR: usize, const NF: usize> {
    /// Joint angles (encoders), rad.
    pub theta: SVector<f64, NR>,
    /// Deflections (strain gauges), m.
    pub e: SVector<f64, NF>,
    /// Joint rates (tachometers), rad/s.
    pub theta_dot: SVector<f64, NR>,
}
