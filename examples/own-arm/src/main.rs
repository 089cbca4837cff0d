//! A two-link arm with two flexible links, from its spec `arm.toml` to a closed loop: the
//! generated model, flebot's composite controller and its plant simulator. The tip moves
//! 0.3 m along a straight line in 2 s (a minimum-jerk profile) and holds for 1 s.

use flebot_runtime::controller::{Controller, Reference};
use flebot_runtime::nalgebra::Vector2;
use flebot_runtime::plant::{holding_voltage, static_equilibrium, Plant, PlantSettings};

pub mod arm {
    flebot_runtime::include_model!("twoflex");
}

type Arm = arm::Model;
const NR: usize = arm::N_R;
const NF: usize = arm::N_F;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (start, goal) = (Vector2::new(0.60, 0.30), Vector2::new(0.40, 0.52));
    let (t_move, t_hold) = (2.0, 1.0);

    // At rest in static equilibrium with the tip at `start` (elbow up), the integrators set
    // to hold it there.
    // The model value carries the spec's run-time parameters (none here: see README
    // "Run-time parameters"); the plant and the controller each hold their own.
    let model = Arm::default();
    let rest = static_equilibrium(&model, &start, &Vector2::new(-0.2, 1.6))?;
    let v_hold = holding_voltage(&model, &rest.theta, &rest.e)?;
    let mut plant = Plant::with_model(model, rest, PlantSettings::for_model::<Arm, NR, NF>())?;
    let mut ctl = Controller::<Arm, NR, NF>::from_spec()?;
    ctl.hold_at(&rest.theta, &rest.e, &v_hold)?;

    let steps = ((t_move + t_hold) / arm::TS).round() as usize;
    let (mut max_err, mut max_defl) = (0.0f64, 0.0f64);
    for k in 0..steps {
        let t = k as f64 * arm::TS;
        // Minimum-jerk s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its derivatives, τ = t / t_move.
        let tau = (t / t_move).min(1.0);
        let s = tau.powi(3) * (10.0 - 15.0 * tau + 6.0 * tau * tau);
        let ds = if tau < 1.0 {
            30.0 * tau * tau * (1.0 - tau).powi(2) / t_move
        } else {
            0.0
        };
        let dds = if tau < 1.0 {
            60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / t_move.powi(2)
        } else {
            0.0
        };
        let r = Reference {
            p: start + (goal - start) * s,
            p_dot: (goal - start) * ds,
            p_ddot: (goal - start) * dds,
        };
        let cmd = ctl.tick(&plant.measure(), &r)?;
        plant.step(&cmd.v_ref)?;
        max_err = max_err.max((r.p - plant.tip()).norm());
        max_defl = max_defl.max(plant.state().e.amax());
    }
    let final_err = (goal - plant.tip()).norm();
    println!(
        "{}: {steps} ticks at {:.0} Hz, final tip error {:.3} mm, max tracking error {:.2} mm, max |e| {:.2} mm",
        arm::NAME,
        1.0 / arm::TS,
        final_err * 1e3,
        max_err * 1e3,
        max_defl * 1e3
    );
    if final_err.is_nan() || final_err >= 2e-3 {
        return Err(format!(
            "the arm did not reach the goal: {:.3} mm off",
            final_err * 1e3
        )
        .into());
    }
    Ok(())
}
