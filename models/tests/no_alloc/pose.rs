//! The pose law's tick (issue 26, `PoseController`) never touches the heap: the flexible UR5
//! in closed loop with the plant simulator along a 6-D path for 2 000 ticks, with failing
//! ticks mixed in (a NaN, a reference rotation that is not one, a deflection beyond its
//! range), with the spec's settings (the generated pose tick deciding) and with the damped
//! step and a catch-up blend (the reference path deciding below the threshold), through
//! the reference path alone (`tick_reference`), and learning the payload (its last link's
//! mass).

use std::hint::black_box;

use flebot_models::ur5_flex::Model as U;
use flebot_runtime::controller::{PoseController, PoseReference, PoseSettings, SingularityPolicy};
use flebot_runtime::estimator::{EstimatorSettings, PayloadEstimator};
use flebot_runtime::plant::{holding_voltage, static_deflection, Plant, PlantSettings, PlantState};
use flebot_runtime::so3;
use nalgebra::{Matrix3, SVector, Vector3};

use crate::common::count_allocs;

const TICKS: usize = 2_000;

/// (successful ticks, failed ticks), by the reference path alone if `reference`, learning the
/// payload if `learn`.
fn run(settings: PoseSettings<6>, reference: bool, learn: bool) -> (usize, usize) {
    let model = U::default();
    let th0 = SVector::<f64, 6>::from([0.3, -1.1, 1.5, -1.8, -1.4, 0.5]);
    let e0 = static_deflection(&model, &th0, &SVector::zeros()).unwrap();
    let v = holding_voltage(&model, &th0, &e0).unwrap();
    let mut plant = Plant::<U, 6, 2>::new(
        PlantState::at_rest(th0, e0),
        PlantSettings::for_model::<U, 6, 2>(),
    )
    .unwrap();
    let mut ctl = PoseController::<U, 6, 2>::new(settings).unwrap();
    if learn {
        let est = EstimatorSettings::new("wrist_3_link_m", settings.ts);
        ctl.set_estimator(Some(PayloadEstimator::new(ctl.model(), est).unwrap()));
    }
    let (mut p0, mut r0) = (SVector::<f64, 3>::zeros(), Matrix3::zeros());
    model.tip_frame(&th0, &e0, &mut p0, &mut r0);
    let mut m = plant.measure();
    ctl.hold_at(&m, &v).unwrap();
    let (mut ok, mut failed) = (0, 0);
    // The drivers hold the last command through a failed tick.
    let mut held = v;
    for k in 0..TICKS {
        let t = k as f64 * settings.ts;
        let w = 2.0 * std::f64::consts::PI / 4.0;
        let axis = Vector3::new(0.2, -0.1, 0.3);
        let mut r = PoseReference {
            p: p0 + Vector3::new(0.03 * (w * t).sin(), 0.0, 0.02 * (w * t).sin()),
            p_dot: Vector3::new(0.03 * w * (w * t).cos(), 0.0, 0.02 * w * (w * t).cos()),
            p_ddot: Vector3::new(
                -0.03 * w * w * (w * t).sin(),
                0.0,
                -0.02 * w * w * (w * t).sin(),
            ),
            r: so3::exp(&(axis * (w * t).sin())) * r0,
            omega: axis * (w * (w * t).cos()),
            alpha: axis * (-w * w * (w * t).sin()),
        };
        let mut mm = m;
        match k % 97 {
            13 => r.alpha[2] = f64::NAN,
            29 => r.r *= 1.001,
            61 => mm.e[1] = 1.0,
            _ => {}
        }
        let c = if reference {
            ctl.tick_reference(black_box(&mm), black_box(&r))
        } else {
            ctl.tick(black_box(&mm), black_box(&r))
        };
        match c {
            Ok(c) => {
                ok += 1;
                held = c.v_ref;
            }
            Err(e) => {
                failed += 1;
                black_box(e);
            }
        }
        plant.step(&held).unwrap();
        m = plant.measure();
    }
    (ok, failed)
}

#[test]
fn pose_ticks_allocate_nothing() {
    let spec = PoseSettings::spec::<U, 2>().unwrap();
    let mut damped = spec;
    damped.singularity = SingularityPolicy::DampedLeastSquares { damping: 1e-3 };
    damped.singularity_threshold = 0.05;
    damped.catch_up = 0.5;
    for (name, s, reference, learn) in [
        ("spec", spec, false, false),
        ("damped, catch-up", damped, false, false),
        ("spec, the reference path", spec, true, false),
        ("spec, learning the payload", spec, false, true),
    ] {
        black_box(run(s, reference, learn));
        let ((ok, failed), allocs) = count_allocs(|| run(s, reference, learn));
        println!("[no-alloc] pose law, {name}: {ok} ticks, {failed} failed, {allocs} allocations");
        assert_eq!(allocs, 0, "{name}: {allocs} allocations");
        // Only the faulty ticks failed.
        let faulty = (0..TICKS)
            .filter(|k| [13, 29, 61].contains(&(k % 97)))
            .count();
        assert_eq!(failed, faulty, "{name}");
        assert_eq!(ok + failed, TICKS);
    }
}
