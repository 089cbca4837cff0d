//! The pose law learns the payload as the point law does (`PoseController::set_estimator`,
//! issue 26): the flexible UR5 (`flebot_models::ur5_flex`, its last link's mass
//! `wrist_3_link_m` a run-time parameter) carrying 2 kg more than its controller believes, in
//! closed loop with the plant simulator along a 6-D path. The estimate reaches the plant's
//! mass, the controller's model follows it, and a tick that fails after the estimator was fed
//! leaves the estimator and the model as they were.

use flebot_models::ur5_flex::Model as U;
use flebot_runtime::controller::{PoseController, PoseError, PoseReference, PoseSettings};
use flebot_runtime::estimator::{EstimatorSettings, PayloadEstimator};
use flebot_runtime::plant::{holding_voltage, static_deflection, Plant, PlantSettings, PlantState};
use flebot_runtime::{so3, ArmModel, Measurement};
use nalgebra::{Matrix3, SVector, Vector3};

const PARAM: &str = "wrist_3_link_m";

/// A slow circle of the tip and a rocking of its orientation about the start at `t`.
fn reference(p0: &SVector<f64, 3>, r0: &Matrix3<f64>, t: f64) -> PoseReference {
    let w = 2.0 * std::f64::consts::PI / 2.0;
    let axis = Vector3::new(0.2, -0.1, 0.3);
    let (s, c) = (w * t).sin_cos();
    PoseReference {
        p: p0 + Vector3::new(0.04 * s, 0.04 * (1.0 - c), 0.02 * s),
        p_dot: Vector3::new(0.04 * w * c, 0.04 * w * s, 0.02 * w * c),
        p_ddot: Vector3::new(-0.04 * w * w * s, 0.04 * w * w * c, -0.02 * w * w * s),
        r: so3::exp(&(axis * s)) * r0,
        omega: axis * (w * c),
        alpha: axis * (-w * w * s),
    }
}

#[test]
fn the_pose_law_learns_the_payload_and_a_failed_tick_undoes_it() {
    let believed = U::default().param(PARAM).expect("a run-time parameter");
    let truth = believed + 2.0;
    let mut heavy = U::default();
    heavy.set_param(PARAM, truth).unwrap();
    let th0 = SVector::<f64, 6>::from([0.3, -1.1, 1.5, -1.8, -1.4, 0.5]);
    let e0 = static_deflection(&heavy, &th0, &SVector::zeros()).unwrap();
    let v = holding_voltage(&heavy, &th0, &e0).unwrap();
    let settings = PoseSettings::spec::<U, 2>().unwrap();
    let mut plant = Plant::with_model(
        heavy,
        PlantState::at_rest(th0, e0),
        PlantSettings::for_model::<U, 6, 2>(),
    )
    .unwrap();
    let mut ctl = PoseController::<U, 6, 2>::new(settings).unwrap();
    let est = EstimatorSettings {
        initial: believed,
        ..EstimatorSettings::new(PARAM, settings.ts)
    };
    ctl.set_estimator(Some(PayloadEstimator::new(ctl.model(), est).unwrap()));
    let (mut p0, mut r0) = (SVector::<f64, 3>::zeros(), Matrix3::zeros());
    U::default().tip_frame(&th0, &e0, &mut p0, &mut r0);
    ctl.hold_at(&plant.measure(), &v).unwrap();
    let ticks = (4.0 / settings.ts) as usize;
    for k in 0..ticks {
        let c = ctl
            .tick(
                &plant.measure(),
                &reference(&p0, &r0, k as f64 * settings.ts),
            )
            .unwrap_or_else(|e| panic!("tick {k}: {e}"));
        plant.step(&c.v_ref).unwrap();
    }
    let estimate = ctl.estimator().expect("learning").estimate();
    let model = ctl.model().param(PARAM).unwrap();
    println!("[pose payload] {PARAM}: believed {believed}, plant {truth}, estimate {estimate}");
    assert!(
        (estimate - truth).abs() < 0.01 * truth,
        "estimate {estimate} kg for a plant of {truth} kg"
    );
    assert_eq!(
        model, estimate,
        "the controller's model carries the estimate"
    );

    // A tick that passes the input checks, feeds the estimator, then fails (the wrist
    // singular, θ5 = 0: joints 4 and 6 on one axis): nothing it learnt stays.
    let (before_est, before_model) = (*ctl.estimator().unwrap(), ctl.model().param(PARAM));
    let before_state = *ctl.state();
    let mut m: Measurement<6, 2> = plant.measure();
    m.theta[4] = 0.0;
    let r = reference(&p0, &r0, ticks as f64 * settings.ts);
    match ctl.tick(&m, &r) {
        Err(PoseError::NearSingular { .. }) => {}
        other => panic!("expected a near-singular error, got {other:?}"),
    }
    assert_eq!(*ctl.estimator().unwrap(), before_est);
    assert_eq!(ctl.model().param(PARAM), before_model);
    assert_eq!(*ctl.state(), before_state);
    // And the estimator was fed by that tick before the law failed: without the undo, a
    // second controller fed the same sample keeps a different estimator.
    let mut probe = before_est;
    let _ = probe.update(ctl.model(), &m, ctl.applied());
    assert_ne!(
        probe, before_est,
        "the failing tick's sample moves an estimator"
    );
}
