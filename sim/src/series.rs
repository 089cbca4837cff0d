//! The time series a trial records: one sample per tick (what the metrics, the reports and
//! the figures read).

use nalgebra::SVector;

/// One sample of a trial (at a tick).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample<const NR: usize, const NF: usize> {
    pub t: f64,
    /// True tip position, m.
    pub p: SVector<f64, NR>,
    pub p_d: SVector<f64, NR>,
    /// True deflections, m.
    pub e: SVector<f64, NF>,
    /// The controller's ē of this tick, m.
    pub e_bar: SVector<f64, NF>,
    pub theta: SVector<f64, NR>,
    pub theta_dot: SVector<f64, NR>,
    /// Central finite difference of θ̇ over the ticks, rad/s².
    pub theta_ddot: SVector<f64, NR>,
    /// The command held over the next Ts, V.
    pub v_ref: SVector<f64, NR>,
}
