//! The pose law's posture objective (issue 26, DESIGN 3e) on the Panda with its forearm
//! flexible (`models/panda_flex.toml`: seven joints for the six task coordinates, two
//! deflections): `θ̇_g = J⁺ u + (I − J⁺J) k_0 W⁻¹ (θ_0 − θ)` with the spec's posture, in
//! closed loop with the plant simulator and sensor noise:
//! - every tick against the `DMatrix` oracle (`tests/oracles/pose_law.rs`: an SVD
//!   pseudo-inverse and the projector formed as a matrix), to 1e-9 of the command's scale,
//!   with the targets along a 6-D path;
//! - the posture holds the self-motion, which without it drifts under gravity;
//! - the posture's command moves no task coordinate (`J Ω⁻¹ ΔV = 0`) and decreases the
//!   distance to the posture;
//! - bad posture settings are typed errors, and a posture on six joints is refused.

use flebot_runtime::controller::{
    PoseController, PoseReference, PoseSettings, Posture, SettingsError,
};
use flebot_runtime::plant::{holding_voltage, static_deflection, Noise, Plant, PlantSettings};
use flebot_runtime::{so3, Measurement};
use nalgebra::{DVector, Matrix3, SMatrix, SVector, Vector3};

use crate::pose_oracle::{reference_of, settings_of, terms_of, PoseOracle};

type P = flebot_models::panda_flex::Model;
const NR: usize = 7;
const NF: usize = 2;

const T: f64 = 4.0;
const HOLD: f64 = 1.5;

/// The start of experiments/panda-flex-pose.toml: the point of the self-motion where the
/// spec's posture holds the arm (its guess).
fn theta0() -> SVector<f64, NR> {
    SVector::from([0.132, -0.3028, -0.113, -2.2027, 1.1755, 1.6321, 0.3107])
}

/// The spec's settings with its posture (`[controller] posture`, `posture_gain`).
fn settings(posture: bool) -> PoseSettings<NR> {
    let spec = flebot_model_spec::load(
        flebot_models::PANDA_FLEX_PATH,
        flebot_models::PANDA_FLEX_TOML,
    )
    .unwrap();
    let p = spec.controller.posture.expect("the spec's posture");
    let mut s = PoseSettings::spec::<P, NF>().unwrap();
    if posture {
        s.posture = Some(Posture {
            theta: SVector::from_iterator(p.theta.iter().copied()),
            gain: p.gain,
        });
    }
    s
}

/// `p0 + s Δp`, `exp(s Δφ) r0`, s the quintic over T.
fn path(t: f64, p0: &Vector3<f64>, r0: &Matrix3<f64>) -> PoseReference {
    let dp = Vector3::new(0.06, -0.05, 0.04);
    let dphi = Vector3::new(0.3, -0.2, 0.4);
    let u = (t / T).clamp(0.0, 1.0);
    let s = 10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5);
    let (sd, sdd) = if t < T {
        (
            (30.0 * u.powi(2) - 60.0 * u.powi(3) + 30.0 * u.powi(4)) / T,
            (60.0 * u - 180.0 * u.powi(2) + 120.0 * u.powi(3)) / (T * T),
        )
    } else {
        (0.0, 0.0)
    };
    PoseReference {
        p: p0 + dp * s,
        p_dot: dp * sd,
        p_ddot: dp * sdd,
        r: so3::exp(&(dphi * s)) * r0,
        omega: dphi * sd,
        alpha: dphi * sdd,
    }
}

fn frame(model: &P, th: &SVector<f64, NR>, e: &SVector<f64, NF>) -> (Vector3<f64>, Matrix3<f64>) {
    let (mut p, mut r) = (SVector::<f64, 3>::zeros(), Matrix3::zeros());
    model.tip_frame(th, e, &mut p, &mut r);
    (p, r)
}

struct Run {
    oracle: f64,
    /// At the end of the motion: mm (x, y, z), then mrad.
    final_err: [f64; 6],
    max_p: f64,
    max_o: f64,
    residual: [f64; NF],
    /// `|(I − J⁺J)(θ_0 − θ)|_∞` at the end (e = 0, unit weights), rad: how far the
    /// self-motion is from where the posture holds it.
    posture_residual_end: f64,
}

/// The closed loop from rest at `theta0` (bumpless), on the path, with or without the
/// posture; the oracle alongside when `check` is set.
fn run(posture: bool, check: bool) -> Run {
    let model = P::default();
    let th0 = theta0();
    let e0 = static_deflection(&model, &th0, &SVector::zeros()).unwrap();
    let v_hold = holding_voltage(&model, &th0, &e0).unwrap();
    let mut ps = PlantSettings::for_model::<P, NR, NF>();
    ps.noise = Noise {
        theta: 3e-5,
        e: 2e-5,
        theta_dot: 5e-3,
    };
    let start = flebot_runtime::plant::PlantState::at_rest(th0, e0);
    let mut plant = Plant::<P, NR, NF>::new(start, ps).unwrap();
    let s = settings(posture);
    let mut ctl = PoseController::<P, NR, NF>::new(s).unwrap();
    let (p0, r0) = frame(&model, &th0, &e0);
    let m0 = plant.measure();
    ctl.hold_at(&m0, &v_hold).unwrap();
    // (Seven joints: past the generated tick's size limit, the reference path's law.)
    assert!(
        !ctl.has_generated(),
        "panda_flex has no generated pose tick"
    );
    let mut refc = ctl.clone();
    let mut oracle = PoseOracle::new(settings_of(&s), NF);
    oracle.z = DVector::from_column_slice(ctl.state().z.as_slice());
    let mut out = Run {
        oracle: 0.0,
        final_err: [0.0; 6],
        max_p: 0.0,
        max_o: 0.0,
        residual: [0.0; NF],
        posture_residual_end: 0.0,
    };
    let ticks = ((T + HOLD) / s.ts).round() as usize;
    let mut m = m0;
    for k in 0..ticks {
        let t = k as f64 * s.ts;
        let r = path(t, &p0, &r0);
        let c = ctl.tick(&m, &r).unwrap_or_else(|e| panic!("t = {t}: {e}"));
        if check {
            let o = oracle
                .tick(
                    &terms_of(&model, &m),
                    &reference_of(&r),
                    &DVector::from_column_slice(m.theta.as_slice()),
                    &DVector::from_column_slice(m.e.as_slice()),
                )
                .expect("oracle");
            let cr = refc
                .tick_reference(&m, &r)
                .unwrap_or_else(|e| panic!("t = {t}: the reference path: {e}"));
            for c in [&c, &cr] {
                out.oracle = out.oracle.max(crate::pose_law::departure(c, &o));
            }
        }
        plant.step(&c.v_ref).unwrap();
        let st = *plant.state();
        let (p, rt) = frame(&model, &st.theta, &st.e);
        let tn = t + s.ts;
        let rd = path(tn, &p0, &r0);
        let ep = (rd.p - p) * 1e3;
        let eo = so3::log(&(rd.r * rt.transpose())) * 1e3;
        if (1.0 - 1e-9..=T + 1e-9).contains(&tn) {
            out.max_p = out.max_p.max(ep.norm());
            out.max_o = out.max_o.max(eo.norm());
        }
        if (tn - T).abs() < 0.5 * s.ts {
            for i in 0..3 {
                out.final_err[i] = ep[i];
                out.final_err[3 + i] = eo[i];
            }
        }
        if (T + 0.5 - 1e-9..=T + 1.5 + 1e-9).contains(&tn) {
            for i in 0..NF {
                out.residual[i] = out.residual[i].max((st.e[i] - ctl.e_bar()[i]).abs() * 1e3);
            }
        }
        m = plant.measure();
    }
    out.posture_residual_end = posture_residual(&model, &plant.state().theta);
    out
}

/// `|(I − J⁺J)(θ_0 − θ)|_∞` at `theta`, the spec's θ_0, e = 0, unit weights.
fn posture_residual(model: &P, theta: &SVector<f64, NR>) -> f64 {
    let theta_0 = settings(true).posture.unwrap().theta;
    let (mut j, mut je) = (
        SMatrix::<f64, 6, NR>::zeros(),
        SMatrix::<f64, 6, NF>::zeros(),
    );
    model.pose_jacobians(theta, &SVector::zeros(), &mut j, &mut je);
    let jp = j.transpose() * (j * j.transpose()).try_inverse().unwrap();
    let y = theta_0 - theta;
    (y - jp * (j * y)).amax()
}

#[test]
fn panda_flex_tracks_a_6d_path_with_a_posture_and_noise_as_its_oracle_does() {
    let r = run(true, true);
    eprintln!(
        "panda_flex with its posture: oracle {:.1e}; final {:.3?} mm/mrad; max after 1 s {:.2} mm, {:.2} mrad; residual {:.4?} mm",
        r.oracle, r.final_err, r.max_p, r.max_o, r.residual
    );
    assert!(
        r.oracle < 1e-9,
        "the controller departs from its oracle by {:e}",
        r.oracle
    );
    for i in 0..3 {
        assert!(r.final_err[i].abs() < 0.5, "final {:?}", r.final_err);
        assert!(r.final_err[3 + i].abs() < 1.0, "final {:?}", r.final_err);
    }
    assert!(
        r.max_p < 5.0 && r.max_o < 10.0,
        "{} mm, {} mrad",
        r.max_p,
        r.max_o
    );
    assert!(r.residual.iter().all(|x| *x < 0.05), "{:?}", r.residual);
}

/// Without the posture the law takes the weighted minimum-velocity solution, and nothing
/// holds the self-motion against gravity: the elbow drifts while the tip tracks. With it the
/// self-motion ends where the posture holds it, `(I − J⁺J)(θ_0 − θ) ≈ 0` (the run starts
/// there).
#[test]
fn the_posture_holds_the_self_motion_that_drifts_without_it() {
    let (with, without) = (run(true, false), run(false, false));
    eprintln!(
        "panda_flex: (I - J+J)(theta_0 - theta) at the end {:.2e} rad with the posture, {:.2e} rad without; final {:.3?} / {:.3?}",
        with.posture_residual_end, without.posture_residual_end, with.final_err, without.final_err
    );
    assert!(
        with.posture_residual_end < 0.01,
        "{}",
        with.posture_residual_end
    );
    assert!(
        without.posture_residual_end > 10.0 * with.posture_residual_end,
        "with {} rad, without {} rad",
        with.posture_residual_end,
        without.posture_residual_end
    );
}

/// At random configurations the posture's part of the command moves no task coordinate,
/// `J Ω⁻¹ (V_g − V_g,none) = 0` (it lies in the null space), and is not zero away from the
/// posture; it turns the joints towards the posture, `(θ_0 − θ)ᵀ Ω⁻¹ ΔV ≥ 0`.
#[test]
fn the_posture_command_lies_in_the_null_space_and_points_to_the_posture() {
    use rand::{RngExt, SeedableRng};
    let model = P::default();
    let (sp, sn) = (settings(true), settings(false));
    let theta_0 = sp.posture.unwrap().theta;
    let mut rng = rand::rngs::SmallRng::seed_from_u64(7);
    let mut worst = 0.0f64;
    for _ in 0..32 {
        let theta = theta0() + SVector::<f64, NR>::from_fn(|_, _| rng.random_range(-0.4..0.4));
        let m = Measurement {
            theta,
            e: SVector::zeros(),
            theta_dot: SVector::zeros(),
        };
        let (p, r) = frame(&model, &theta, &m.e);
        let reference = PoseReference::at_rest(p, r);
        let mut a = PoseController::<P, NR, NF>::new(sp).unwrap();
        let mut b = PoseController::<P, NR, NF>::new(sn).unwrap();
        let (ca, cb) = (
            a.tick(&m, &reference).unwrap(),
            b.tick(&m, &reference).unwrap(),
        );
        let dq = (ca.v_refg - cb.v_refg).component_div(&sp.omega);
        let (mut j, mut je) = (
            SMatrix::<f64, 6, NR>::zeros(),
            SMatrix::<f64, 6, NF>::zeros(),
        );
        model.pose_jacobians(&theta, &m.e, &mut j, &mut je);
        assert!(dq.amax() > 1e-3, "no posture motion at {theta}");
        worst = worst.max((j * dq).amax() / (j.amax() * dq.amax()));
        assert!(
            (theta_0 - theta).dot(&dq) >= 0.0,
            "away from the posture at {theta}"
        );
    }
    assert!(worst < 1e-12, "J dq / |J||dq| = {worst:e}");
}

#[test]
fn bad_posture_settings_are_typed_errors() {
    let mut s = settings(true);
    s.posture.as_mut().unwrap().theta[3] = f64::NAN;
    let e = PoseController::<P, NR, NF>::new(s).unwrap_err();
    assert!(matches!(e, SettingsError::Posture { joint: 3, .. }), "{e}");
    assert_eq!(e.setting(), "posture");
    let mut s = settings(true);
    s.posture.as_mut().unwrap().gain = -1.0;
    let e = PoseController::<P, NR, NF>::new(s).unwrap_err();
    assert!(matches!(e, SettingsError::PostureGain { .. }), "{e}");
    assert!(e.to_string().contains(">= 0"), "{e}");
    s.posture.as_mut().unwrap().gain = f64::INFINITY;
    assert!(PoseController::<P, NR, NF>::new(s).is_err());
    // A zero gain is the minimum-velocity solution, and allowed.
    s.posture.as_mut().unwrap().gain = 0.0;
    assert!(PoseController::<P, NR, NF>::new(s).is_ok());
    // Six joints for six task coordinates: no spare joint, so a posture is refused.
    type U = flebot_models::ur5_flex::Model;
    let mut s6 = PoseSettings::spec::<U, 2>().unwrap();
    s6.posture = Some(Posture {
        theta: SVector::from([0.3, -1.1, 1.5, -1.8, -1.4, 0.5]),
        gain: 2.0,
    });
    let e = PoseController::<U, 6, 2>::new(s6).unwrap_err();
    assert!(
        matches!(e, SettingsError::PostureWithoutSpareJoint { joints: 6 }),
        "{e}"
    );
    assert!(e.to_string().contains("no spare joint"), "{e}");
}
