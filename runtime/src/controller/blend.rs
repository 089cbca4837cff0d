//! The catch-up blend ([`Settings::catch_up`](super::Settings::catch_up)): the reference a law
//! tracks starts where the arm is and blends onto the path with a quintic, so that the
//! catch-up is a motion the law is asked to make.

use nalgebra::SVector;

use super::Reference;

/// The catch-up blend's state: the offset `p₀ − p_d(0)` and the time since it was taken.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Blend<const NR: usize> {
    /// The next tick takes the offset (after [`Controller::begin_motion`]).
    pending: bool,
    offset: SVector<f64, NR>,
    /// Time since the offset was taken, s.
    t: f64,
}

impl<const NR: usize> Blend<NR> {
    pub(super) fn new() -> Self {
        Blend {
            pending: true,
            offset: SVector::zeros(),
            t: 0.0,
        }
    }

    /// The blended reference at this tick and the blend's next state (`p`: the tip now;
    /// `duration`: `T_b` > 0).
    pub(super) fn apply(
        &self,
        r: &Reference<NR>,
        p: &SVector<f64, NR>,
        duration: f64,
        ts: f64,
    ) -> (Reference<NR>, Blend<NR>) {
        let (offset, t) = if self.pending {
            (p - r.p, 0.0)
        } else {
            (self.offset, self.t)
        };
        let x = t / duration;
        // β = 1 − (10x³ − 15x⁴ + 6x⁵) on [0, 1], 0 after.
        let (b, db, ddb) = if x >= 1.0 {
            (0.0, 0.0, 0.0)
        } else {
            let x2 = x * x;
            (
                1.0 - x2 * x * (10.0 - 15.0 * x + 6.0 * x2),
                -30.0 * x2 * (1.0 - 2.0 * x + x2) / duration,
                -60.0 * x * (1.0 - 3.0 * x + 2.0 * x2) / (duration * duration),
            )
        };
        (
            Reference {
                p: r.p + offset * b,
                p_dot: r.p_dot + offset * db,
                p_ddot: r.p_ddot + offset * ddb,
            },
            Blend {
                pending: false,
                offset,
                t: if x >= 1.0 { t } else { t + ts },
            },
        )
    }
}
