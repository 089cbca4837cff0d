//! The pose benchmarks' inputs (benches/pose_tick.rs, examples/pose_tick_once.rs): 64 seeded
//! states about a demonstration's start (±0.3 rad per joint, deflections of up to 2 mm, joint
//! rates of up to 0.5 rad/s), the reference the tip frame 1 cm and 10 mrad away, moving; and
//! the spec's settings with the spec's posture objective (as `flebot simulate` passes it).

use flebot_runtime::controller::{PoseReference, PoseSettings, Posture};
use flebot_runtime::{so3, Measurement, PoseModel};
use nalgebra::{Matrix3, SVector, Vector3};
use rand::{RngExt, SeedableRng};

pub const N_CASES: usize = 64;

/// The cases about `theta0`.
pub fn pose_cases<U: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    theta0: [f64; NR],
) -> Vec<(Measurement<NR, NF>, PoseReference)> {
    let model = U::default();
    let mut rng = rand::rngs::SmallRng::seed_from_u64(0x5EED);
    let theta0 = SVector::<f64, NR>::from(theta0);
    (0..N_CASES)
        .map(|_| {
            let theta = theta0 + SVector::from_fn(|_, _| rng.random_range(-0.3..0.3));
            let e = SVector::from_fn(|_, _| rng.random_range(-2e-3..2e-3));
            let theta_dot = SVector::from_fn(|_, _| rng.random_range(-0.5..0.5));
            let (mut p, mut r) = (SVector::<f64, 3>::zeros(), Matrix3::zeros());
            model.tip_frame(&theta, &e, &mut p, &mut r);
            let dp = Vector3::from_fn(|_, _| rng.random_range(-0.01..0.01));
            let dphi = Vector3::from_fn(|_, _| rng.random_range(-0.01..0.01));
            let reference = PoseReference {
                p: p + dp,
                p_dot: Vector3::new(0.05, -0.02, 0.03),
                p_ddot: Vector3::new(0.1, 0.2, -0.1),
                r: so3::exp(&dphi) * r,
                omega: Vector3::new(0.1, -0.05, 0.2),
                alpha: Vector3::new(0.2, 0.1, -0.3),
            };
            let m = Measurement {
                theta,
                e,
                theta_dot,
            };
            (m, reference)
        })
        .collect()
}

/// The spec's settings, with the spec's posture objective if it has one.
pub fn pose_settings<U: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    spec: &str,
) -> PoseSettings<NR> {
    let mut s = PoseSettings::spec::<U, NF>().expect("the spec's settings");
    let doc = flebot_model_spec::load("pose_tick", spec).expect("the shipped spec");
    s.posture = doc.controller.posture.as_ref().map(|p| Posture {
        theta: SVector::from_iterator(p.theta.iter().copied()),
        gain: p.gain,
    });
    s
}

/// The UR5's and the Panda's starting configurations (the Panda's experiment's start,
/// experiments/panda-flex-pose.toml).
pub const UR5_THETA0: [f64; 6] = [0.3, -1.1, 1.5, -1.8, -1.4, 0.5];
pub const PANDA_THETA0: [f64; 7] = [0.132, -0.3028, -0.113, -2.2027, 1.1755, 1.6321, 0.3107];
