//! The pose law's tick with the posture objective (issue 26, DESIGN 3e) never touches the
//! heap: the flexible Panda (seven joints, the spec's posture) in closed loop with the plant
//! simulator along a 6-D path for 1 000 ticks, with failing ticks mixed in (a NaN, a
//! reference rotation that is not one, a deflection beyond its range), with the spec's
//! settings and with the damped step.

use std::hint::black_box;

use flebot_models::panda_flex::Model as P;
use flebot_runtime::controller::{
    PoseController, PoseReference, PoseSettings, Posture, SingularityPolicy,
};
use flebot_runtime::plant::{holding_voltage, static_deflection, Plant, PlantSettings, PlantState};
use flebot_runtime::so3;
use nalgebra::{Matrix3, SVector, Vector3};

use crate::common::count_allocs;

const TICKS: usize = 1_000;

/// (successful ticks, failed ticks).
fn run(settings: PoseSettings<7>) -> (usize, usize) {
    let model = P::default();
    let th0 = SVector::<f64, 7>::from([0.132, -0.3028, -0.113, -2.2027, 1.1755, 1.6321, 0.3107]);
    let e0 = static_deflection(&model, &th0, &SVector::zeros()).unwrap();
    let v = holding_voltage(&model, &th0, &e0).unwrap();
    let mut plant = Plant::<P, 7, 2>::new(
        PlantState::at_rest(th0, e0),
        PlantSettings::for_model::<P, 7, 2>(),
    )
    .unwrap();
    let mut ctl = PoseController::<P, 7, 2>::new(settings).unwrap();
    let (mut p0, mut r0) = (SVector::<f64, 3>::zeros(), Matrix3::zeros());
    model.tip_frame(&th0, &e0, &mut p0, &mut r0);
    let mut m = plant.measure();
    ctl.hold_at(&m, &v).unwrap();
    let (mut ok, mut failed) = (0, 0);
    let mut held = v;
    for k in 0..TICKS {
        let t = k as f64 * settings.ts;
        let w = 2.0 * std::f64::consts::PI / 4.0;
        let axis = Vector3::new(0.2, -0.1, 0.3);
        let d = Vector3::new(0.03, 0.0, 0.02);
        let mut r = PoseReference {
            p: p0 + d * (w * t).sin(),
            p_dot: d * (w * (w * t).cos()),
            p_ddot: d * (-w * w * (w * t).sin()),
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
        match ctl.tick(black_box(&mm), black_box(&r)) {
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
fn pose_ticks_with_a_posture_allocate_nothing() {
    let doc = flebot_model_spec::load(
        flebot_models::PANDA_FLEX_PATH,
        flebot_models::PANDA_FLEX_TOML,
    )
    .unwrap();
    let p = doc.controller.posture.expect("the spec's posture");
    let mut spec = PoseSettings::spec::<P, 2>().unwrap();
    spec.posture = Some(Posture {
        theta: SVector::from_iterator(p.theta.iter().copied()),
        gain: p.gain,
    });
    let mut damped = spec;
    damped.singularity = SingularityPolicy::DampedLeastSquares { damping: 1e-3 };
    damped.singularity_threshold = 0.05;
    for (name, s) in [("spec, posture", spec), ("damped, posture", damped)] {
        black_box(run(s));
        let ((ok, failed), allocs) = count_allocs(|| run(s));
        println!("[no-alloc] pose law, {name}: {ok} ticks, {failed} failed, {allocs} allocations");
        assert_eq!(allocs, 0, "{name}: {allocs} allocations");
        let faulty = (0..TICKS)
            .filter(|k| [13, 29, 61].contains(&(k % 97)))
            .count();
        assert_eq!(failed, faulty, "{name}");
        assert_eq!(ok + failed, TICKS);
    }
}
