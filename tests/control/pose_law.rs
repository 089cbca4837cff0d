//! The pose law (issue 26; `flebot_runtime::controller::PoseController`) on the UR5 with its
//! forearm flexible (`models/ur5_flex.toml`: six joints, two deflections, modes of 4.4-5.6
//! Hz with the joints clamped) tracking a 6-D path (a translation and a rotation of 31°,
//! each along a quintic), with sensor noise, in closed loop with the plant simulator:
//! - every tick against the `DMatrix` oracle (`tests/oracles/pose_law.rs`), which carries its
//!   own state and shares no code with the controller, to 1e-9 of the command's scale: the
//!   controller's `tick` (the generated pose tick where it decides) driving the plant, and a
//!   second controller's `tick_reference` (the reference path) on the same measurements;
//! - the targets: within 0.5 mm and 1 mrad of the path's end on every axis at the end
//!   of the motion, within 5 mm and 10 mrad along it after the first second, the deflection's
//!   departure from ē under 0.05 mm from 0.5 s to 1.5 s after the motion;
//! - once more from a start off the path (2 cm, 0.1 rad), through the catch-up blend on SO(3);
//! - the typed errors: a reference rotation that is not one, a NaN, and the state untouched.

use flebot_runtime::controller::{PoseController, PoseError, PoseReference, PoseSettings};
use flebot_runtime::plant::{holding_voltage, static_deflection, Noise, Plant, PlantSettings};
use flebot_runtime::so3;
use nalgebra::{DMatrix, DVector, Matrix3, SVector, Vector3};

use crate::pose_oracle::{reference_of, terms_of, OracleSettings, PoseOracle};

type U = flebot_models::ur5_flex::Model;
const NR: usize = 6;
const NF: usize = 2;

/// The motion's length, s, and the hold after it, s.
const T: f64 = 3.0;
const HOLD: f64 = 1.5;

/// The start: a configuration of the UR5's working region away from its singularities.
fn theta0() -> SVector<f64, NR> {
    SVector::from([0.3, -1.1, 1.5, -1.8, -1.4, 0.5])
}

/// The path from the pose `(p0, r0)`: `p0 + s Δp`, `exp(s Δφ) r0`, s the quintic over T.
fn path(t: f64, p0: &Vector3<f64>, r0: &Matrix3<f64>) -> PoseReference {
    let dp = Vector3::new(0.10, -0.08, 0.06);
    let dphi = Vector3::new(0.3, -0.2, 0.4);
    let u = (t / T).clamp(0.0, 1.0);
    let moving = t < T;
    let s = 10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5);
    let (sd, sdd) = match moving {
        true => (
            (30.0 * u.powi(2) - 60.0 * u.powi(3) + 30.0 * u.powi(4)) / T,
            (60.0 * u - 180.0 * u.powi(2) + 120.0 * u.powi(3)) / (T * T),
        ),
        false => (0.0, 0.0),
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

fn frame(
    model: &U,
    theta: &SVector<f64, NR>,
    e: &SVector<f64, NF>,
) -> (Vector3<f64>, Matrix3<f64>) {
    let (mut p, mut r) = (SVector::<f64, 3>::zeros(), Matrix3::zeros());
    model.tip_frame(theta, e, &mut p, &mut r);
    (p, r)
}

/// What one closed-loop run measured.
struct Run {
    /// The worst difference from the oracle, relative to the command's scale.
    oracle: f64,
    /// The error at the end of the motion per axis: mm (x, y, z), then mrad.
    final_err: [f64; 6],
    /// The largest position (mm) and orientation (mrad) errors from 1 s to T.
    max_p: f64,
    max_o: f64,
    /// max |e − ē| per deflection from T + 0.5 s to T + 1.5 s, mm.
    residual: [f64; NF],
    /// The larger of the position (mm) and orientation (mrad) errors' norms at the end of the
    /// hold.
    hold_err: f64,
}

/// The closed loop from rest at `theta0` (static equilibrium, bumpless), the path starting
/// `offset` away from the tip (position, rotation vector), with or without a catch-up blend.
fn run(offset: (Vector3<f64>, Vector3<f64>), catch_up: f64) -> Run {
    let model = U::default();
    let th0 = theta0();
    let e0 = static_deflection(&model, &th0, &SVector::zeros()).expect("static deflection");
    let v_hold = holding_voltage(&model, &th0, &e0).expect("holding voltage");
    let mut ps = PlantSettings::for_model::<U, NR, NF>();
    ps.noise = Noise {
        theta: 3e-5,
        e: 2e-5,
        theta_dot: 5e-3,
    };
    let start = flebot_runtime::plant::PlantState::at_rest(th0, e0);
    let mut plant = Plant::<U, NR, NF>::new(start, ps).expect("plant");
    let mut s = PoseSettings::spec::<U, NF>().expect("the spec's settings");
    s.catch_up = catch_up;

    let mut ctl = PoseController::<U, NR, NF>::new(s).expect("controller");
    assert!(ctl.has_generated(), "ur5_flex has a generated pose tick");
    let (p_tip, r_tip) = frame(&model, &th0, &e0);
    let p0 = p_tip + offset.0;
    let r0 = so3::exp(&offset.1) * r_tip;
    let m0 = plant.measure();
    ctl.hold_at(&m0, &v_hold).expect("hold");
    let mut refc = ctl.clone();
    let mut oracle = PoseOracle::new(
        OracleSettings {
            ts: s.ts,
            kp: s.kp.into(),
            ki: s.ki.into(),
            omega: s.omega.iter().copied().collect(),
            radius: s.radius,
            catch_up,
            voltage_limit: s.voltage_limit,
            integrator_limit: s.integrator_limit,
            ebar_filter: flebot_runtime::controller::FULL_EBAR_RATE_FILTER,
            weights: vec![1.0; NR],
            posture: None,
        },
        NF,
    );
    oracle.z = DVector::from_column_slice(ctl.state().z.as_slice());
    let mut out = Run {
        oracle: 0.0,
        final_err: [0.0; 6],
        max_p: 0.0,
        max_o: 0.0,
        residual: [0.0; NF],
        hold_err: 0.0,
    };
    let ticks = ((T + HOLD) / s.ts).round() as usize;
    let mut m = m0;
    for k in 0..ticks {
        let t = k as f64 * s.ts;
        let r = path(t, &p0, &r0);
        let c = ctl.tick(&m, &r).unwrap_or_else(|e| panic!("t = {t}: {e}"));
        let o = oracle
            .tick(
                &terms_of(&model, &m),
                &reference_of(&r),
                &DVector::from_column_slice(m.theta.as_slice()),
                &DVector::from_column_slice(m.e.as_slice()),
            )
            .expect("oracle");
        // The generated path (`tick`) and the reference path (`tick_reference`, a second
        // controller on the same measurements) against the oracle.
        let cr = refc
            .tick_reference(&m, &r)
            .unwrap_or_else(|e| panic!("t = {t}: the reference path: {e}"));
        for c in [&c, &cr] {
            out.oracle = out.oracle.max(departure(c, &o));
        }
        // The true tip against the path (not the blended reference).
        plant.step(&c.v_ref).expect("plant step");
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
        if k + 1 == ticks {
            out.hold_err = ep.norm().max(eo.norm());
        }
    }
    out
}

/// A command's departure from the oracle's: the voltages relative to the command's scale
/// (at least 1 V), the task error relative to a millimetre (a milliradian).
pub(crate) fn departure<const N: usize>(
    c: &flebot_runtime::controller::PoseCommand<N>,
    o: &crate::pose_oracle::OracleCommand,
) -> f64 {
    let scale = c.v_ref.amax().max(1.0);
    let d = |a: &[f64], b: &DVector<f64>| (DVector::from_column_slice(a) - b).amax();
    (d(c.v_ref.as_slice(), &o.v_ref) / scale)
        .max(d(c.v_refg.as_slice(), &o.v_refg) / scale)
        .max(d(c.v_reff.as_slice(), &o.v_reff) / scale)
        .max(d(c.error.as_slice(), &o.error) / c.error.amax().max(1e-3))
}

fn report(name: &str, r: &Run) {
    eprintln!(
        "{name}: oracle {:.1e}; final error [{:.3}, {:.3}, {:.3}] mm, [{:.3}, {:.3}, {:.3}] mrad; max after 1 s {:.2} mm, {:.2} mrad; residual {:.4?} mm; after the hold {:.3} mm/mrad",
        r.oracle, r.final_err[0], r.final_err[1], r.final_err[2], r.final_err[3], r.final_err[4],
        r.final_err[5], r.max_p, r.max_o, r.residual, r.hold_err
    );
}

fn check_targets(name: &str, r: &Run) {
    assert!(
        r.oracle < 1e-9,
        "{name}: the controller departs from its oracle by {:e}",
        r.oracle
    );
    for i in 0..3 {
        assert!(
            r.final_err[i].abs() < 0.5,
            "{name}: final error {:?}",
            r.final_err
        );
        assert!(
            r.final_err[3 + i].abs() < 1.0,
            "{name}: final error {:?}",
            r.final_err
        );
    }
    assert!(r.max_p < 5.0, "{name}: {} mm after 1 s", r.max_p);
    assert!(r.max_o < 10.0, "{name}: {} mrad after 1 s", r.max_o);
    for x in r.residual {
        assert!(x < 0.05, "{name}: residual vibration {:?} mm", r.residual);
    }
}

#[test]
fn ur5_flex_tracks_a_6d_path_with_noise_as_its_oracle_does() {
    let r = run((Vector3::zeros(), Vector3::zeros()), 0.0);
    report("ur5_flex on the path", &r);
    check_targets("ur5_flex on the path", &r);
}

#[test]
fn ur5_flex_catches_up_on_so3_from_off_the_path() {
    let r = run(
        (Vector3::new(0.02, 0.0, -0.01), Vector3::new(0.0, 0.1, 0.05)),
        1.0,
    );
    report("ur5_flex from off the path, catch-up 1 s", &r);
    check_targets("ur5_flex from off the path", &r);
}

#[test]
fn bad_references_are_typed_errors_and_leave_the_state() {
    let model = U::default();
    let th0 = theta0();
    let e0 = static_deflection(&model, &th0, &SVector::zeros()).unwrap();
    let s = PoseSettings::spec::<U, NF>().unwrap();
    let mut ctl = PoseController::<U, NR, NF>::new(s).unwrap();
    let m = flebot_runtime::Measurement {
        theta: th0,
        e: e0,
        theta_dot: SVector::zeros(),
    };
    let (p, r) = frame(&model, &th0, &e0);
    let good = PoseReference::at_rest(p, r);
    let before = *ctl.state();
    let mut bad = good;
    bad.r = r * 1.01;
    assert!(matches!(
        ctl.tick(&m, &bad),
        Err(PoseError::NotARotation { .. })
    ));
    bad = good;
    bad.omega[1] = f64::NAN;
    let e = ctl.tick(&m, &bad).unwrap_err();
    assert!(e.to_string().contains("reference.omega[1]"), "{e}");
    let mut mm = m;
    mm.e[0] = 1.0;
    assert!(matches!(
        ctl.tick(&mm, &good),
        Err(PoseError::OutOfRange { .. })
    ));
    assert_eq!(*ctl.state(), before);
    // At the pose, at rest: no error, a finite command.
    let c = ctl.tick(&m, &good).unwrap();
    assert!(c.error.amax() < 1e-12 && c.v_ref.iter().all(|v| v.is_finite()));
    // A settings error names the setting.
    let mut s2 = s;
    s2.kp[4] = -1.0;
    let e = PoseController::<U, NR, NF>::new(s2).unwrap_err();
    assert_eq!(e.setting(), "K_P");
}

/// The full law's vibration poles on the flexible UR5 (issue 26's "the closed-loop vibration
/// poles the full law achieves equal its designed ones"): at 24 random configurations of the
/// working region about the start (±0.6 rad per joint, e = 0), the runtime's gain (the
/// controller's own `fast::design` on its `fast::zoh`) closed on the oracle's ZOH model (a
/// matrix exponential) has the poles `ρ² e^{±jω_i Ts}`, `ω_i²` the eigenvalues of
/// `M22⁻¹K22`: six inputs place both modes' poles exactly.
#[test]
fn ur5_flex_vibration_poles_are_the_designed_ones() {
    use rand::{RngExt, SeedableRng};
    let model = U::default();
    let s = PoseSettings::spec::<U, NF>().unwrap();
    let mut rng = rand::rngs::SmallRng::seed_from_u64(26);
    let mut worst = 0.0f64;
    for _ in 0..24 {
        let theta = theta0() + SVector::<f64, NR>::from_fn(|_, _| rng.random_range(-0.6..0.6));
        let m = flebot_runtime::Measurement {
            theta,
            e: SVector::zeros(),
            theta_dot: SVector::zeros(),
        };
        let t = flebot_runtime::controller::pose::PoseTerms::at(&model, &m);
        let z = flebot_runtime::fast::zoh(&t.m22_0, &t.k22_0, &t.m21_0, s.ts).unwrap();
        let g = flebot_runtime::fast::design(&z, s.radius, &s.omega).unwrap();
        let o = terms_of(&model, &m);
        let (ad, bd) = crate::full_law_oracle::full_law_zoh(&o.m22, &o.k22, &o.m21, s.ts).unwrap();
        let mut k = DMatrix::zeros(NR, 2 * NF);
        k.view_mut((0, 0), (NR, NF))
            .copy_from(&DMatrix::from_column_slice(NR, NF, g.k1.as_slice()));
        k.view_mut((0, NF), (NR, NF))
            .copy_from(&DMatrix::from_column_slice(NR, NF, g.k2.as_slice()));
        let closed = &ad - &bd * k;
        let mut achieved: Vec<_> = closed.complex_eigenvalues().iter().copied().collect();
        let w = o.m22.clone().try_inverse().unwrap() * &o.k22;
        let mut designed = Vec::new();
        for l in w.complex_eigenvalues().iter() {
            let om = l.re.sqrt();
            for sign in [1.0, -1.0] {
                designed.push(nalgebra::Complex::from_polar(s.radius, sign * om * s.ts));
            }
        }
        let key = |c: &nalgebra::Complex<f64>| (c.im.atan2(c.re) * 1e9).round() as i64;
        achieved.sort_by_key(key);
        designed.sort_by_key(key);
        for (a, d) in achieved.iter().zip(&designed) {
            worst = worst.max((a - d).norm());
        }
    }
    eprintln!("ur5_flex: vibration poles achieved vs designed, worst {worst:.1e}");
    assert!(worst < 1e-9, "{worst:e}");
}
