//! The plant simulator: energy conservation of the unforced, undamped plant (and its drift
//! shrinking with the step), dissipation with the drivers on, the static equilibrium staying
//! put (open loop with the holding voltage, and closed loop with the controller holding its
//! start point), the RK4 step inside its stability region, the payload variants, the sensor
//! noise.

use flebot_models::flebot2;
use flebot_runtime::controller::{Controller, Reference, State};
use flebot_runtime::plant::{
    energy, holding_voltage, static_deflection, static_equilibrium, Integrator, Noise, Plant,
    PlantSettings, PlantState, DEFAULT_SUBSTEPS,
};
use flebot_runtime::ArmModel;
use nalgebra::{DMatrix, SMatrix, SVector};

use crate::trials;

type V3 = SVector<f64, 3>;
type V4 = SVector<f64, 4>;

/// Trial 1's start point of the paper, m.
fn p0() -> V3 {
    trials::start_tip()
}

/// The elbow branch with θ3 < 0 (the working region's).
fn guess() -> V3 {
    trials::start_guess()
}

fn start<A: ArmModel<3, 4>>() -> PlantState<3, 4> {
    start_of(&A::default())
}

fn start_of<A: ArmModel<3, 4>>(model: &A) -> PlantState<3, 4> {
    static_equilibrium(model, &p0(), &guess()).expect("static equilibrium")
}

/// FLEBOT II with payload `mp` (its run-time parameter).
fn with_payload(mp: f64) -> flebot2::Model {
    let mut m = flebot2::Model::default();
    m.set_param("mp", mp).unwrap();
    m
}

#[test]
fn static_equilibrium_is_one() {
    let s = start::<flebot2::Model>();
    let mut p = V3::zeros();
    flebot2::Model::default().tip_position(&s.theta, &s.e, &mut p);
    assert!((p - p0()).norm() < 1e-12, "tip {p} vs {}", p0());
    let (mut u1, mut u2) = (V3::zeros(), V4::zeros());
    flebot2::Model::default().elastic_force(&s.theta, &s.e, &mut u1, &mut u2);
    let (mut g1, mut g2) = (V3::zeros(), V4::zeros());
    flebot2::Model::default().gravity(&s.theta, &s.e, &mut g1, &mut g2);
    assert!((u2 + g2).norm() < 1e-9, "u2 + g2 = {}", u2 + g2);
    // Working region of the paper's elbow branch (theta3 < 0).
    assert!(
        s.theta[2] < -0.5 && s.theta[2] > -1.8,
        "theta = {}",
        s.theta
    );
    // A second Newton solve from the answer changes nothing.
    let e = static_deflection(&flebot2::Model::default(), &s.theta, &V4::zeros()).unwrap();
    assert!((e - s.e).norm() < 1e-14);
    println!(
        "trial-1 start: theta = {:?}, e = {:?} mm",
        s.theta.as_slice(),
        (s.e * 1e3).as_slice()
    );
}

/// Relative drift of T + U + V_g over `secs` of the free, undamped plant, with `substeps` per
/// Ts, relative to the initial kinetic energy.
fn drift(substeps: usize, secs: f64) -> f64 {
    let mut s = start::<flebot2::Model>();
    s.theta_dot = V3::new(0.4, -0.3, 0.5);
    s.e_dot = V4::new(0.02, -0.03, 0.025, 0.015);
    let settings = PlantSettings {
        integrator: Integrator::Rk4 { substeps },
        damping_ratio: 0.0,
        drivers: false,
        ..PlantSettings::for_model::<flebot2::Model, 3, 4>()
    };
    let mut plant = Plant::<flebot2::Model, 3, 4>::new(s, settings).unwrap();
    assert_eq!(plant.damping(), &V4::zeros());
    let e0 = plant.energy();
    let scale = e0.kinetic;
    let ticks = (secs / flebot2::TS).round() as usize;
    let mut worst = 0.0f64;
    for _ in 0..ticks {
        plant.step(&V3::new(1.0, -1.0, 1.0)).unwrap(); // drivers off: V_ref has no effect
        worst = worst.max((plant.energy().total() - e0.total()).abs());
    }
    worst / scale
}

#[test]
fn unforced_undamped_plant_conserves_energy() {
    // At Ts/16 and Ts/32, and at the default substep and half of it.
    let d16 = drift(16, 5.0);
    let d32 = drift(32, 5.0);
    let n = DEFAULT_SUBSTEPS;
    let dn = drift(n, 5.0);
    let d2n = drift(2 * n, 5.0);
    println!(
        "relative energy drift over 5 s: {d16:.3e} at Ts/16, {d32:.3e} at Ts/32, {dn:.3e} at Ts/{n} (default), {d2n:.3e} at Ts/{}",
        2 * n
    );
    assert!(d16 < 1e-6, "drift {d16}");
    assert!(
        d32 < d16 / 8.0,
        "drift must shrink like h^4: {d16} -> {d32}"
    );
    // At Ts/64 and below the drift is at the round-off floor (about 1e-11): it no longer
    // shrinks like h^4, which the Ts/16 -> Ts/32 pair above checks.
    assert!(dn < 1e-9, "drift at the default substep {dn}");
    assert!(d2n < 1e-9, "drift at half the default substep {d2n}");
}

#[test]
fn drivers_dissipate_and_deflections_settle() {
    // V_ref = 0: tau = -Psi Omega theta_dot; with the structural damping, dE/dt <= 0.
    let mut s = start::<flebot2::Model>();
    s.e += V4::new(0.004, -0.003, 0.003, 0.005);
    let mut plant =
        Plant::<flebot2::Model, 3, 4>::new(s, PlantSettings::for_model::<flebot2::Model, 3, 4>())
            .unwrap();
    let mut last = plant.energy().total();
    let ticks = (20.0 / flebot2::TS) as usize;
    for _ in 0..ticks {
        plant.step(&V3::zeros()).unwrap();
        let now = plant.energy().total();
        assert!(now <= last + 1e-9, "energy rose: {last} -> {now}");
        last = now;
    }
    // The vibration is gone: e is at the static deflection of wherever the (slowly sagging)
    // joints are.
    let st = plant.state();
    let e_star = static_deflection(&flebot2::Model::default(), &st.theta, &st.e).unwrap();
    let gap = (st.e - e_star).amax();
    println!(
        "after 20 s at V_ref = 0: |e - e*| = {:.3e} m, |theta_dot| = {:.3e} rad/s, sag {:?} rad",
        gap,
        st.theta_dot.norm(),
        (st.theta - s.theta).as_slice()
    );
    assert!(gap < 5e-5, "residual vibration {gap} m");
    assert!(st.e_dot.amax() < 2e-3);
}

#[test]
fn holding_voltage_keeps_the_equilibrium() {
    let s = start::<flebot2::Model>();
    let v = holding_voltage(&flebot2::Model::default(), &s.theta, &s.e).unwrap();
    let mut plant =
        Plant::<flebot2::Model, 3, 4>::new(s, PlantSettings::for_model::<flebot2::Model, 3, 4>())
            .unwrap();
    for _ in 0..256 {
        plant.step(&v).unwrap();
    }
    let st = plant.state();
    println!("holding voltage {:?} V", v.as_slice());
    assert!((st.theta - s.theta).amax() < 1e-10);
    assert!((st.e - s.e).amax() < 1e-10);
}

#[test]
fn controller_holds_the_start_point() {
    // The composite controller with p_d = p0, its integrator warm-started at the holding
    // voltage (z = K_I^-1 J_theta Omega^-1 V_hold, chi1 = 0): an equilibrium of the closed loop,
    // so e stays put.
    type A = flebot2::Model;
    let s = start::<A>();
    let mut plant = Plant::<A, 3, 4>::new(s, PlantSettings::for_model::<A, 3, 4>()).unwrap();
    let mut ctl = Controller::<A, 3, 4>::from_spec().unwrap();
    let v = holding_voltage(&A::default(), &s.theta, &s.e).unwrap();
    let (mut jt, mut je) = (SMatrix::<f64, 3, 3>::zeros(), SMatrix::<f64, 3, 4>::zeros());
    A::default().jacobians(&s.theta, &s.e, &mut jt, &mut je);
    let omega = A::DRIVERS.unwrap().omega;
    let qd = V3::from_fn(|i, _| v[i] / omega[i]);
    let z = V3::from_fn(|i, _| (jt * qd)[i] / flebot2::KI[i]);
    ctl.set_state(State {
        z,
        chi1: V4::zeros(),
    });
    let r = Reference {
        p: p0(),
        p_dot: V3::zeros(),
        p_ddot: V3::zeros(),
    };
    let (mut de, mut dp) = (0.0f64, 0.0f64);
    for _ in 0..256 {
        let m = plant.measure();
        let cmd = ctl.tick(&m, &r).unwrap();
        plant.step(&cmd.v_ref).unwrap();
        de = de.max((plant.state().e - s.e).amax());
        dp = dp.max((plant.tip() - p0()).amax());
    }
    println!("closed-loop hold over 2 s: max |e - e0| = {de:.3e} m, max |p - p0| = {dp:.3e} m");
    assert!(de < 1e-8, "e moved by {de} m");
    assert!(dp < 1e-8, "p moved by {dp} m");
    // Cold integrator (z = 0): gravity makes the arm sag by about a millimetre until the
    // integrator takes over; it comes back.
    plant.set_state(s);
    ctl.reset();
    let mut sag = 0.0f64;
    for _ in 0..(20.0 / A::TS) as usize {
        let m = plant.measure();
        let cmd = ctl.tick(&m, &r).unwrap();
        plant.step(&cmd.v_ref).unwrap();
        sag = sag.max((plant.tip() - p0()).norm());
    }
    let back = (plant.tip() - p0()).norm();
    println!(
        "cold integrator: largest sag {:.3} mm, after 20 s {:.2e} mm",
        sag * 1e3,
        back * 1e3
    );
    assert!(
        sag > 5e-4 && back < 1e-3 * sag,
        "sag {sag} m, left {back} m"
    );
}

/// Numerical linearisation of the plant's state derivative at `s`, V_ref fixed.
fn linearise<A: ArmModel<3, 4>>(
    plant: &Plant<A, 3, 4>,
    s: &PlantState<3, 4>,
    v: &V3,
) -> DMatrix<f64> {
    let pack = |s: &PlantState<3, 4>| -> Vec<f64> {
        s.theta
            .iter()
            .chain(s.e.iter())
            .chain(s.theta_dot.iter())
            .chain(s.e_dot.iter())
            .copied()
            .collect()
    };
    let unpack = |x: &[f64]| PlantState::<3, 4> {
        theta: V3::from_column_slice(&x[0..3]),
        e: V4::from_column_slice(&x[3..7]),
        theta_dot: V3::from_column_slice(&x[7..10]),
        e_dot: V4::from_column_slice(&x[10..14]),
    };
    let f = |x: &[f64]| -> Vec<f64> {
        let s = unpack(x);
        let (a, b) = plant.acceleration(&s, v).unwrap();
        let d = PlantState {
            theta: s.theta_dot,
            e: s.e_dot,
            theta_dot: a,
            e_dot: b,
        };
        pack(&d)
    };
    let x0 = pack(s);
    let mut j = DMatrix::zeros(14, 14);
    for c in 0..14 {
        let h = 1e-6 * (1.0 + x0[c].abs());
        let (mut xp, mut xm) = (x0.clone(), x0.clone());
        xp[c] += h;
        xm[c] -= h;
        let (fp, fm) = (f(&xp), f(&xm));
        for r in 0..14 {
            j[(r, c)] = (fp[r] - fm[r]) / (2.0 * h);
        }
    }
    j
}

fn check_step<A: ArmModel<3, 4>>(model: A, label: &str) {
    let s = start_of(&model);
    let v = holding_voltage(&model, &s.theta, &s.e).unwrap();
    // RK4 at its default step (the default integrator is ROS34PW2: see plant_integrator.rs).
    let settings = PlantSettings {
        integrator: Integrator::Rk4 {
            substeps: DEFAULT_SUBSTEPS,
        },
        ..PlantSettings::for_model::<A, 3, 4>()
    };
    let plant = Plant::with_model(model, s, settings).unwrap();
    let ts = plant.time_scales().unwrap();
    let h = ts.substep;
    let eig = linearise(&plant, &s, &v).complex_eigenvalues();
    let (mut worst_gain, mut worst_lh) = (0.0f64, 0.0f64);
    let mut fastest = 0.0f64;
    let mut modes = Vec::new();
    for l in eig.iter() {
        let z = *l * h;
        // RK4 amplification factor 1 + z + z^2/2 + z^3/6 + z^4/24.
        let r = nalgebra::Complex::new(1.0, 0.0)
            + z
            + z * z / 2.0
            + z * z * z / 6.0
            + z * z * z * z / 24.0;
        worst_gain = worst_gain.max(r.norm());
        worst_lh = worst_lh.max(z.norm());
        if l.im.abs() > 1e-6 {
            fastest = fastest.max(l.norm());
            if l.im > 0.0 {
                modes.push((l.norm(), -l.re / l.norm()));
            }
        }
    }
    println!(
        "{label}: h = {:.4} ms; driver tau (locked) {:?} ms, (free) {:?} ms; sqrt(K_ii/M_ii) {:?} rad/s; \
         max h/tau = {:.3}, max omega h = {:.4}; linearised: max |lambda h| = {:.3}, fastest oscillatory |lambda| = {:.1} rad/s, \
         max |R_RK4(lambda h)| = {:.6}",
        h * 1e3,
        (ts.driver_tau * 1e3).as_slice(),
        (ts.driver_tau_free * 1e3).as_slice(),
        ts.mode_omega.as_slice(),
        ts.driver_lambda_h(),
        ts.mode_omega_h(),
        worst_lh,
        fastest,
        worst_gain
    );
    modes.sort_by(|a, b| a.0.total_cmp(&b.0));
    println!("{label}: oscillatory modes (omega rad/s, damping ratio): {modes:.4?}");
    // Well inside RK4's stability region: |lambda h| below 2.0 (the real-axis boundary is
    // 2.785) and every amplification factor at most 1.
    assert!(worst_lh < 2.0, "{label}: |lambda h| = {worst_lh}");
    assert!(
        worst_gain <= 1.0 + 1e-9,
        "{label}: RK4 amplification {worst_gain}"
    );
    assert!(ts.mode_omega_h() < 0.1);
}

#[test]
fn rk4_step_is_well_inside_the_stability_region() {
    // Over the payloads of the trials' sweep (0.10 to 0.80 kg).
    let payload = trials::flebot2_trials()
        .payload
        .as_ref()
        .expect("[payload]");
    for &mp in &payload.sweep {
        check_step(with_payload(mp), &format!("mp = {mp:.2}"));
    }
}

#[test]
fn the_payload_parameter_changes_only_the_payload() {
    let s = start::<flebot2::Model>();
    let mut p = V3::zeros();
    flebot2::Model::default().tip_position(&s.theta, &s.e, &mut p);
    let pot = |m: &flebot2::Model| flebot_runtime::ArmModel::potential(m, &s.theta, &s.e);
    let (u, vg) = pot(&flebot2::Model::default());
    for (du, dvg, dm) in [
        {
            let (u2, vg2) = pot(&with_payload(0.45));
            (u2 - u, vg2 - vg, 0.15)
        },
        {
            let (u2, vg2) = pot(&with_payload(0.6));
            (u2 - u, vg2 - vg, 0.30)
        },
    ] {
        assert_eq!(du, 0.0);
        let expect = -9.8062 * dm * p[0];
        assert!((dvg - expect).abs() < 1e-12, "{dvg} vs {expect}");
    }
    // A heavier payload sags more.
    let e3 = static_deflection(&flebot2::Model::default(), &s.theta, &V4::zeros()).unwrap();
    let e6 = static_deflection(&with_payload(0.6), &s.theta, &V4::zeros()).unwrap();
    assert!(e6.norm() > e3.norm());
    // Kinetic energy: the extra payload adds 1/2 dm |p_dot|^2.
    let mut st = s;
    st.theta_dot = V3::new(0.3, -0.2, 0.1);
    st.e_dot = V4::new(0.01, 0.0, -0.01, 0.02);
    let (mut jt, mut je) = (SMatrix::<f64, 3, 3>::zeros(), SMatrix::<f64, 3, 4>::zeros());
    flebot2::Model::default().jacobians(&st.theta, &st.e, &mut jt, &mut je);
    let pd = jt * st.theta_dot + je * st.e_dot;
    let dk =
        energy(&with_payload(0.6), &st).kinetic - energy(&flebot2::Model::default(), &st).kinetic;
    assert!((dk - 0.5 * 0.3 * pd.norm_squared()).abs() < 1e-12);
}

#[test]
fn sensor_noise_is_seeded_and_has_the_asked_deviation() {
    // The same seed gives the same measurements; another seed others.
    let s = start::<flebot2::Model>();
    let noisy = |seed| PlantSettings {
        noise: Noise {
            theta: 1e-4,
            e: 2e-5,
            theta_dot: 1e-2,
        },
        seed,
        ..PlantSettings::for_model::<flebot2::Model, 3, 4>()
    };
    let mut a = Plant::<flebot2::Model, 3, 4>::new(s, noisy(7)).unwrap();
    let mut b = Plant::<flebot2::Model, 3, 4>::new(s, noisy(7)).unwrap();
    let mut c = Plant::<flebot2::Model, 3, 4>::new(s, noisy(8)).unwrap();
    for _ in 0..100 {
        let (ma, mb, mc) = (a.measure(), b.measure(), c.measure());
        assert_eq!(
            (ma.theta, ma.e, ma.theta_dot),
            (mb.theta, mb.e, mb.theta_dot)
        );
        assert_ne!(ma.e, mc.e);
    }

    // Sensor noise of the plant has the asked standard deviation; the gauge low-pass
    // smooths a step of e.
    let mut plant = Plant::<flebot2::Model, 3, 4>::new(s, noisy(3)).unwrap();
    let (mut se, mut st) = (0.0, 0.0);
    let k = 20_000;
    for _ in 0..k {
        let m = plant.measure();
        se += (m.e - s.e).norm_squared();
        st += (m.theta - s.theta).norm_squared();
    }
    let (sd_e, sd_t) = ((se / (4 * k) as f64).sqrt(), (st / (3 * k) as f64).sqrt());
    assert!((sd_e / 2e-5 - 1.0).abs() < 0.03, "{sd_e}");
    assert!((sd_t / 1e-4 - 1.0).abs() < 0.03, "{sd_t}");
    // And the deviations are normal: about 68.3 % within one standard deviation.
    let mut within = 0usize;
    for _ in 0..k {
        let m = plant.measure();
        within += (m.e - s.e).iter().filter(|x| x.abs() < 2e-5).count();
    }
    let share = within as f64 / (4 * k) as f64;
    assert!((share - 0.6827).abs() < 0.01, "{share}");
}

#[test]
fn gauge_low_pass_lags_the_true_deflection() {
    // A released deflection (5 mm off equilibrium) rings at about 20-45 rad/s; a 50 ms
    // low-pass on the gauges attenuates that ring, an unfiltered gauge reads e exactly.
    let mut s = start::<flebot2::Model>();
    s.e[1] += 0.005;
    let v = holding_voltage(&flebot2::Model::default(), &s.theta, &s.e).unwrap();
    let base = PlantSettings::for_model::<flebot2::Model, 3, 4>();
    let mut raw = Plant::<flebot2::Model, 3, 4>::new(s, base).unwrap();
    let mut filt = Plant::<flebot2::Model, 3, 4>::new(
        s,
        PlantSettings {
            gauge_filter: 0.05,
            ..base
        },
    )
    .unwrap();
    assert_eq!(filt.measure().e, s.e);
    let (mut swing_raw, mut swing_filt) = (0.0f64, 0.0f64);
    let e_star = static_deflection(&flebot2::Model::default(), &s.theta, &s.e).unwrap();
    for k in 0..128 {
        raw.step(&v).unwrap();
        filt.step(&v).unwrap();
        assert_eq!(
            raw.state(),
            filt.state(),
            "the filter does not touch the dynamics"
        );
        assert_eq!(raw.measure().e, raw.state().e);
        if k >= 32 {
            swing_raw = swing_raw.max((raw.measure().e[1] - e_star[1]).abs());
            swing_filt = swing_filt.max((filt.measure().e[1] - e_star[1]).abs());
        }
    }
    println!("ring of ey3 after 0.25 s: raw {swing_raw:.3e} m, filtered {swing_filt:.3e} m");
    assert!(swing_filt < 0.5 * swing_raw);
}
