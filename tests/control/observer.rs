//! The observed full law (issue 29): the Kalman filter of the fast state
//! (`flebot_runtime::observer`) and the stiffness scale (`flebot_runtime::stiffness`) against
//! DMatrix statements written here, in closed loop with the plant; the trial and robustness
//! targets it meets; hostile inputs.
//!
//! This file is long: the DMatrix statement of the observed tick (both slow motions of ē and
//! ē̇) sits beside the closed-loop tests that compare against it.

use flebot_runtime::controller::{
    Controller, Law, Measurement, ObservedLaw, Reference, SettingsBuilder, SlowMotion,
    DEFAULT_FULL_RADIUS, FULL_EBAR_RATE_FILTER,
};
use flebot_runtime::fast::{design, zoh, LqWeights};
use flebot_runtime::observer::{steady_state, FastObserver, ObserverError, ObserverSettings};
use flebot_runtime::stiffness::{StiffnessError, StiffnessEstimator, StiffnessSettings};
use flebot_runtime::{ArmModel, ControlModel, TipModel};
use nalgebra::{DMatrix, SMatrix, SVector};

type F2 = flebot_models::flebot2::Model;
const RADIUS: f64 = DEFAULT_FULL_RADIUS;
/// The observer's defaults ([`ObserverSettings::new`]).
const SIGMA_E: f64 = 2e-5;
const SIGMA_U: f64 = 5e-3;

fn dyn_of<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |r, c| m[(r, c)])
}

fn col(v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_column_slice(v.len(), 1, v)
}

/// H = [0 I] (the gauges read χ2) and R = σ_e² I.
fn kf_h_r() -> (DMatrix<f64>, DMatrix<f64>) {
    let mut h = DMatrix::zeros(4, 8);
    for i in 0..4 {
        h[(i, 4 + i)] = 1.0;
    }
    (h, DMatrix::identity(4, 4) * (SIGMA_E * SIGMA_E))
}

fn reference_zoh(t: &flebot_runtime::ControlTerms<3, 4>, ts: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    crate::full_law_oracle::full_law_zoh(
        &dyn_of(&t.m22_0),
        &dyn_of(&t.k22_0),
        &dyn_of(&t.m21_0),
        ts,
    )
    .unwrap()
}

/// The minimum-energy gain by the Kronecker road (`crate::full_law_oracle::full_law_gain`).
fn reference_gain(
    ad: &DMatrix<f64>,
    bd: &DMatrix<f64>,
    omega: &[f64; 3],
    radius: f64,
) -> DMatrix<f64> {
    crate::full_law_oracle::full_law_gain(ad, bd, omega, radius).unwrap()
}

/// The reference's state between ticks: the full law's, with the filter's estimate and
/// covariance.
struct RefState {
    z: DMatrix<f64>,
    x: DMatrix<f64>,
    p: DMatrix<f64>,
    e_bar: Option<DMatrix<f64>>,
    rate: DMatrix<f64>,
    offset: Option<DMatrix<f64>>,
    t_blend: f64,
    /// `SlowMotion::Reference`: ē and ē̇ along the reference; the previous tick's blended
    /// reference acceleration.
    along: bool,
    ra_prev: DMatrix<f64>,
}

/// ē of eq (18) at (θ, e, θ̇) for the reference acceleration `ra`, and θ̈̄ there.
fn ebar_at(
    model: &F2,
    theta: &DMatrix<f64>,
    e: &DMatrix<f64>,
    theta_dot: &DMatrix<f64>,
    ra: &DMatrix<f64>,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let sv3 = |m: &DMatrix<f64>| SVector::<f64, 3>::from_column_slice(m.as_slice());
    let mut t = flebot_runtime::ControlTerms::<3, 4>::default();
    <F2 as ControlModel<3, 4>>::control_terms(
        model,
        &sv3(theta),
        &SVector::<f64, 4>::from_column_slice(e.as_slice()),
        &sv3(theta_dot),
        &mut t,
    )
    .unwrap();
    let jinv = dyn_of(&t.j_theta).try_inverse().unwrap();
    let qdd = &jinv * (ra - dyn_of(&t.jdot_theta_dot));
    let load = dyn_of(&t.g2_0) + dyn_of(&t.m21_0) * &qdd + dyn_of(&t.h2_0);
    (-(dyn_of(&t.k22_0).lu().solve(&load).unwrap()), qdd)
}

/// One tick of the observed full law with DMatrix algebra (no saturation, regular J_θ,
/// inactive integrator bound, as the full law's reference in tests/full_law.rs).
fn reference_tick_observed(
    model: &F2,
    st: &mut RefState,
    m: &Measurement<3, 4>,
    r: &Reference<3>,
    catch_up: f64,
) -> DMatrix<f64> {
    let ts = <F2 as ArmModel<3, 4>>::TS;
    let omega = <F2 as ArmModel<3, 4>>::DRIVERS.unwrap().omega;
    let mut t = flebot_runtime::ControlTerms::<3, 4>::default();
    <F2 as ControlModel<3, 4>>::control_terms(model, &m.theta, &m.e, &m.theta_dot, &mut t).unwrap();
    let p = dyn_of(&t.p);
    let offset = st
        .offset
        .get_or_insert_with(|| &p - col(r.p.as_slice()))
        .clone();
    let x = st.t_blend / catch_up;
    let (b, db, ddb) = if x >= 1.0 {
        (0.0, 0.0, 0.0)
    } else {
        // β = 1 − s(x), s the quintic 10x³ − 15x⁴ + 6x⁵.
        let s = 10.0 * x.powi(3) - 15.0 * x.powi(4) + 6.0 * x.powi(5);
        let ds = (30.0 * x * x - 60.0 * x.powi(3) + 30.0 * x.powi(4)) / catch_up;
        let dds = (60.0 * x - 180.0 * x * x + 120.0 * x.powi(3)) / (catch_up * catch_up);
        (1.0 - s, -ds, -dds)
    };
    let rp = col(r.p.as_slice()) + &offset * b;
    let rv = col(r.p_dot.as_slice()) + &offset * db;
    let ra = col(r.p_ddot.as_slice()) + &offset * ddb;
    let kp = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(
        &<F2 as ControlModel<3, 4>>::KP,
    ));
    let ki = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(
        &<F2 as ControlModel<3, 4>>::KI,
    ));
    let err = &rp - &p;
    let mut u = &rv + &kp * &err + &ki * &st.z;
    let jinv = dyn_of(&t.j_theta).try_inverse().unwrap();
    let (mut jt, mut je) = (SMatrix::<f64, 3, 3>::zeros(), SMatrix::<f64, 3, 4>::zeros());
    model.jacobians(&m.theta, &m.e, &mut jt, &mut je);
    let je = dyn_of(&je);
    let (theta, e) = (col(m.theta.as_slice()), col(m.e.as_slice()));
    // SlowMotion::Reference: eq (18) at the reference's joint velocity, and h = 2 Ts ahead
    // along the reference's joint motion.
    let (e_bar, rate_along) = if st.along {
        let qd_r = &jinv * (&rv - &je * &st.rate);
        let (e_bar, qdd) = ebar_at(model, &theta, &e, &qd_r, &ra);
        let h = 2.0 * ts;
        let ra_ahead = &ra + (&ra - &st.ra_prev) * (h / ts);
        let theta1 = &theta + &qd_r * h + &qdd * (0.5 * h * h);
        let e1 = &e + &st.rate * h;
        let (e_ahead, _) = ebar_at(model, &theta1, &e1, &(&qd_r + &qdd * h), &ra_ahead);
        let rate = (&e_ahead - &e_bar) / h;
        (e_bar, Some(rate))
    } else {
        let load = dyn_of(&t.g2_0)
            + dyn_of(&t.m21_0) * &jinv * (&ra - dyn_of(&t.jdot_theta_dot))
            + dyn_of(&t.h2_0);
        (-(dyn_of(&t.k22_0).lu().solve(&load).unwrap()), None)
    };
    let chi2 = &e - &e_bar;
    // The observer's known forcing: ē̇ (measured), or the part of it the feed-forward does
    // not carry (reference).
    let mut forcing = DMatrix::zeros(4, 1);
    if let Some(prev) = &st.e_bar {
        match rate_along {
            None => {
                let raw = (&e_bar - prev) / ts;
                st.rate = &st.rate + (raw - &st.rate) * (ts / (FULL_EBAR_RATE_FILTER + ts));
                forcing = st.rate.clone();
            }
            Some(rate) => {
                st.rate = rate;
                let carried = dyn_of(&t.m22_0)
                    .lu()
                    .solve(&(dyn_of(&t.m21_0) * &jinv * &je * &st.rate))
                    .unwrap();
                forcing = &st.rate - carried;
            }
        }
        u -= &je * &st.rate;
    }
    let om = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&omega));
    let v_refg = &om * &jinv * &u;
    let (ad, bd) = reference_zoh(&t, ts);
    let k = reference_gain(&ad, &bd, &omega, RADIUS);
    // The Kalman filter: correct with y = e − ē, act on the estimate, predict.
    let (h, r) = kf_h_r();
    let s_inn = &h * &st.p * h.transpose() + &r;
    let gain = &st.p * h.transpose() * s_inn.clone().try_inverse().unwrap();
    st.x = &st.x + &gain * (&chi2 - &h * &st.x);
    st.p = &st.p - &gain * &s_inn * gain.transpose();
    let uf = -(&k * &st.x);
    let v_ref = v_refg + &om * &uf;
    // The forcing −ē̇ on the χ2 row: its ZOH is the input matrix of the input [0; I].
    let (_, bw) = crate::full_law_oracle::full_law_zoh(
        &dyn_of(&t.m22_0),
        &dyn_of(&t.k22_0),
        &(-dyn_of(&t.m22_0)),
        ts,
    )
    .unwrap();
    st.x = &ad * &st.x + &bd * &uf - bw * &forcing;
    st.p = &ad * &st.p * ad.transpose() + &bd * bd.transpose() * (SIGMA_U * SIGMA_U);
    st.z = &st.z + err * ts;
    st.e_bar = Some(e_bar);
    st.ra_prev = ra;
    st.t_blend = if x >= 1.0 {
        st.t_blend
    } else {
        st.t_blend + ts
    };
    v_ref
}

/// Trial 1 of FLEBOT II in closed loop with the plant and the default sensor noise (5.5 s,
/// through the catch-up blend): at every tick the observed full law's command equals the
/// DMatrix statement of the same law and filter fed the same measurements, with ē and ē̇ of
/// the measured slow motion (the full law's).
#[test]
fn observed_law_tick_matches_a_dmatrix_implementation() {
    observed_tick_against_dmatrix(SlowMotion::Measured);
}

/// As [`observed_law_tick_matches_a_dmatrix_implementation`], with ē and ē̇ along the
/// reference's motion (the observed law's default, issue 29).
#[test]
fn observed_law_along_the_reference_matches_a_dmatrix_implementation() {
    observed_tick_against_dmatrix(SlowMotion::Reference);
}

fn observed_tick_against_dmatrix(slow_motion: SlowMotion) {
    use flebot_runtime::plant::{holding_voltage, static_equilibrium, Plant, PlantSettings};
    let catch_up = 1.0;
    let settings = SettingsBuilder::<F2, 3, 4>::default()
        .law(Law::Observed(ObservedLaw {
            radius: RADIUS,
            lq: LqWeights {
                chi1: 0.0,
                chi2: 0.0,
            },
            observer: ObserverSettings::new(SIGMA_E),
            slow_motion,
            ..ObservedLaw::default()
        }))
        .catch_up(catch_up)
        .build()
        .unwrap();
    let mut ctl = Controller::<F2, 3, 4>::new(settings);
    let model = F2::default();
    let setup = flebot::simulate::flebot2();
    let exp = &setup.experiment;
    let start = static_equilibrium(
        &model,
        &SVector::from_column_slice(&exp.start.tip),
        &SVector::from_column_slice(&exp.start.guess),
    )
    .unwrap();
    let plant_settings = PlantSettings {
        noise: setup.noise().unwrap(),
        ..PlantSettings::for_model::<F2, 3, 4>()
    };
    let mut plant = Plant::with_model(model, start, plant_settings).unwrap();
    let v = holding_voltage(&model, &start.theta, &start.e).unwrap();
    ctl.hold_at(&start.theta, &start.e, &v).unwrap();
    let init = ObserverSettings::new(SIGMA_E).initial;
    let mut p0 = DMatrix::zeros(8, 8);
    for i in 0..4 {
        p0[(i, i)] = init[0] * init[0];
        p0[(4 + i, 4 + i)] = init[1] * init[1];
    }
    let mut st = RefState {
        z: dyn_of(&ctl.state().z),
        x: DMatrix::zeros(8, 1),
        p: p0,
        e_bar: None,
        rate: DMatrix::zeros(4, 1),
        offset: None,
        t_blend: 0.0,
        along: slow_motion == SlowMotion::Reference,
        ra_prev: DMatrix::zeros(3, 1),
    };
    let ts = <F2 as ArmModel<3, 4>>::TS;
    let n = ((exp.t_motion + exp.hold) / ts).round() as usize;
    let mut worst = 0.0f64;
    for k in 0..n {
        let t = k as f64 * ts;
        let d = setup.path.at(t, exp.t_motion);
        let r = Reference {
            p: SVector::from_column_slice(&d.p),
            p_dot: SVector::from_column_slice(&d.p_dot),
            p_ddot: SVector::from_column_slice(&d.p_ddot),
        };
        let m = plant.measure();
        let got = ctl.tick(&m, &r).expect("a tick of trial 1");
        assert!(!got.saturated && !got.damped, "tick {k}");
        assert!(
            ctl.integral_voltage()
                .iter()
                .all(|v| *v < settings.integrator_limit),
            "tick {k}: the integrator bound must be inactive for the reference"
        );
        let want = reference_tick_observed(&model, &mut st, &m, &r, catch_up);
        let scale = want.amax().max(1.0);
        let e = (0..3)
            .map(|i| (got.v_ref[i] - want[i]).abs())
            .fold(0.0, f64::max)
            / scale;
        worst = worst.max(e);
        assert!(e < 1e-9, "tick {k}: V_ref {:?} vs {want}", got.v_ref);
        // The controller's χ1 is the filter's prediction.
        let chi1 = dyn_of(&ctl.state().chi1);
        let dx = (&chi1 - st.x.rows(0, 4)).amax() / st.x.amax().max(1e-12);
        assert!(dx < 1e-6, "tick {k}: chi1 {chi1} vs {}", st.x.rows(0, 4));
        plant.step(&got.v_ref).unwrap();
    }
    println!(
        "observed full-law tick ({slow_motion:?}) vs DMatrix: worst relative difference \
         {worst:.2e} over {n} ticks"
    );
}

/// The stationary gain of the runtime's filter (`steady_state`) against a DMatrix Riccati
/// recursion, at configurations of the working region and payloads 0.1–0.8 kg; and the
/// filter's error dynamics are stable there.
#[test]
fn steady_state_filter_matches_a_dmatrix_riccati_recursion() {
    // A Halton sequence over the region (bases 2, 3, 5; 7 for the payload).
    let halton = |mut i: usize, b: usize| {
        let (mut f, mut r) = (1.0, 0.0);
        while i > 0 {
            f /= b as f64;
            r += f * (i % b) as f64;
            i /= b;
        }
        r
    };
    let setup = flebot::simulate::flebot2();
    let region = &setup.experiment.region.theta;
    let ts = <F2 as ArmModel<3, 4>>::TS;
    let (h, r) = kf_h_r();
    let mut worst = 0.0f64;
    for n in 1..=24 {
        let theta = SVector::<f64, 3>::from_fn(|i, _| {
            let (lo, hi) = region[i];
            lo + (hi - lo) * halton(n, [2, 3, 5][i])
        });
        let mut model = F2::default();
        <F2 as ArmModel<3, 4>>::set_param(&mut model, "mp", 0.1 + 0.7 * halton(n, 7)).unwrap();
        let mut t = flebot_runtime::ControlTerms::<3, 4>::default();
        <F2 as ControlModel<3, 4>>::control_terms(
            &model,
            &theta,
            &SVector::zeros(),
            &SVector::zeros(),
            &mut t,
        )
        .unwrap();
        let z = zoh(&t.m22_0, &t.k22_0, &t.m21_0, ts).unwrap();
        let (k, steps) =
            steady_state(ObserverSettings::new(SIGMA_E), &z, 100_000).expect("settles");
        let (ad, bd) = reference_zoh(&t, ts);
        let q = &bd * bd.transpose() * (SIGMA_U * SIGMA_U);
        let mut p = q.clone();
        for _ in 0..200_000 {
            let s = &h * &p * h.transpose() + &r;
            let post = &p - &p * h.transpose() * s.try_inverse().unwrap() * &h * &p;
            let next = &ad * &post * ad.transpose() + &q;
            let done = (&next - &p).amax() <= 1e-14 * p.amax();
            p = next;
            if done {
                break;
            }
        }
        let s = &h * &p * h.transpose() + &r;
        let want = &p * h.transpose() * s.try_inverse().unwrap();
        let got = DMatrix::from_fn(8, 4, |i, j| {
            if i < 4 {
                k[0][(i, j)]
            } else {
                k[1][(i - 4, j)]
            }
        });
        let d = (&got - &want).amax() / want.amax();
        worst = worst.max(d);
        assert!(
            d < 1e-6,
            "theta {theta:?}: gain differs by {d:.2e} ({steps} steps)\n{got}\n{want}"
        );
        let id = DMatrix::<f64>::identity(8, 8);
        let rho = ((id - &want * &h) * &ad)
            .complex_eigenvalues()
            .iter()
            .fold(0.0f64, |m, z| m.max(z.norm()));
        assert!(
            rho < 1.0,
            "the filter's error dynamics have spectral radius {rho}"
        );
    }
    println!("steady-state Kalman gain vs DMatrix: worst relative difference {worst:.2e}");
}

/// The observed law on the paper's trials with the default noise: every present full-law
/// target (into the 5 mm band by 1.5 s and staying there, trial 1 final errors per axis no
/// larger than the paper's, trial 2 ≤ 0.6 mm), the trial-2 peak of |e − ē| at most 0.1 mm,
/// the residual vibration at or below the paper law's on every deflection, and the stiffness
/// scale learnt (1 ± 1 %).
#[test]
fn observed_law_meets_the_full_laws_trial_targets_with_noise() {
    use flebot::simulate as sim;
    let setup = sim::flebot2();
    let opts = sim::Options {
        law: sim::Law::Observed,
        noise: setup.noise(),
        ..sim::flebot2_options()
    };
    let trials = sim::run(&opts).unwrap();
    let paper = &setup.experiment.paper;
    let m1 = trials[0].metrics.as_ref().expect("trial 1 completes");
    let m2 = trials[1].metrics.as_ref().expect("trial 2 completes");
    let conv = m1.convergence_time_s.expect("trial 1 converges");
    assert!(conv <= 1.5, "trial 1 enters the band at {conv} s");
    let p1 = paper[0].final_error_mm.as_ref().unwrap();
    for (axis, (got, paper)) in m1.final_error_mm.iter().zip(p1).enumerate() {
        assert!(
            got.abs() <= paper.abs(),
            "trial 1 axis {axis}: {got} mm vs {paper}"
        );
    }
    for (axis, got) in m2.final_error_mm.iter().enumerate() {
        assert!(got.abs() <= 0.6, "trial 2 axis {axis}: {got} mm");
    }
    // Issue 29's trial-2 peak of |e − ē| (the tip's acceleration error, docs/DESIGN.md 3d):
    // at most 0.1 mm on every deflection with ē and ē̇ along the reference (0.094 mm measured;
    // 0.389 mm with the measured slow motion).
    for (i, got) in m2.peak_deflection_mm.iter().enumerate() {
        assert!(
            *got <= 0.1,
            "trial 2 deflection {i}: peak {got} mm > 0.1 mm"
        );
    }
    // The residual vibration at or below the paper law's on every deflection, same noise
    // (the default LQ gain; the minimum-energy gain misses it on ez2).
    let paper_opts = sim::Options {
        law: sim::Law::Paper,
        ..opts.clone()
    };
    let paper_trials = sim::run(&paper_opts).unwrap();
    for (t, p) in trials.iter().zip(&paper_trials) {
        let got = t.metrics.as_ref().unwrap().residual_vibration_mm.unwrap();
        let want = p
            .metrics
            .as_ref()
            .expect("the paper law's trial completes")
            .residual_vibration_mm
            .unwrap();
        for i in 0..4 {
            assert!(
                got[i] <= want[i],
                "{} deflection {i}: residual {} mm vs the paper law's {}",
                t.name,
                got[i],
                want[i]
            );
        }
    }
    for t in &trials {
        let (s, identifiable) = t.stiffness_estimate.expect("the stiffness is learnt");
        assert!(
            identifiable && (s - 1.0).abs() < 0.01,
            "{}: scale {s}",
            t.name
        );
    }
}

/// A plant 20 % stiffer and 0.8 kg heavy than the controller believes (the full law's worst
/// corner of the robustness map, 201 mm): the observed law learns both and ends within 10 mm,
/// the scale within 5 % at the end of trial 1.
#[test]
fn observed_law_learns_a_stiffer_heavier_plant() {
    use flebot::simulate as sim;
    let setup = sim::flebot2();
    let opts = sim::Options {
        law: sim::Law::Observed,
        plant_payload: 0.8,
        stiffness_error: 0.2,
        ts: setup.ts * 0.5,
        noise: setup.noise(),
        ..sim::flebot2_options()
    };
    let trials = sim::run(&opts).unwrap();
    for t in &trials {
        let m = t.metrics.as_ref().expect("both trials complete");
        assert!(
            m.final_error_mm.iter().all(|x| x.abs() < 10.0),
            "{}: {m:?}",
            t.name
        );
    }
    let (s, identifiable) = trials[0].stiffness_estimate.unwrap();
    assert!(
        identifiable && (s / 1.2 - 1.0).abs() < 0.05,
        "scale {s}, want 1.2"
    );
    let m = trials[0].payload_estimate.unwrap();
    assert!((m / 0.8 - 1.0).abs() < 0.05, "payload {m}");
}

/// Bad settings and bad inputs are typed errors that change nothing; the controller with
/// the observer refuses a NaN measurement and keeps its state.
#[test]
fn observer_and_stiffness_refuse_bad_input() {
    for (bad, setting) in [
        (
            ObserverSettings {
                sigma_e: 0.0,
                ..ObserverSettings::new(SIGMA_E)
            },
            "sigma_e",
        ),
        (
            ObserverSettings {
                sigma_u: f64::NAN,
                ..ObserverSettings::new(SIGMA_E)
            },
            "sigma_u",
        ),
        (
            ObserverSettings {
                sigma_bias: -1.0,
                ..ObserverSettings::new(SIGMA_E)
            },
            "sigma_bias",
        ),
    ] {
        match FastObserver::<4>::new(bad) {
            Err(ObserverError::Setting { setting: s, .. }) => assert_eq!(s, setting),
            other => panic!("{setting}: {other:?}"),
        }
    }
    let mut o = FastObserver::<4>::new(ObserverSettings::new(SIGMA_E)).unwrap();
    let before = o;
    let y = SVector::<f64, 4>::new(1e-4, f64::NAN, 0.0, 0.0);
    assert!(matches!(
        o.correct(&y),
        Err(ObserverError::NonFinite { .. })
    ));
    assert_eq!(o, before);
    let mut t = flebot_runtime::ControlTerms::<3, 4>::default();
    <F2 as ControlModel<3, 4>>::control_terms(
        &F2::default(),
        &SVector::<f64, 3>::new(0.3, 1.0, -1.2),
        &SVector::zeros(),
        &SVector::zeros(),
        &mut t,
    )
    .unwrap();
    let z = zoh(&t.m22_0, &t.k22_0, &t.m21_0, <F2 as ArmModel<3, 4>>::TS).unwrap();
    let u = SVector::<f64, 3>::new(f64::INFINITY, 0.0, 0.0);
    assert!(matches!(
        o.predict(&z, &u, &SVector::zeros()),
        Err(ObserverError::NonFinite { .. })
    ));
    assert_eq!(o, before);
    for (bad, setting) in [
        (
            StiffnessSettings {
                min: 1.5,
                ..Default::default()
            },
            "min",
        ),
        (
            StiffnessSettings {
                max: 0.9,
                ..Default::default()
            },
            "max",
        ),
        (
            StiffnessSettings {
                initial: 3.0,
                ..Default::default()
            },
            "initial",
        ),
        (
            StiffnessSettings {
                forgetting: 0.0,
                ..Default::default()
            },
            "forgetting",
        ),
        (
            StiffnessSettings {
                deflection_weight: 0.0,
                joint_weight: 0.0,
                ..Default::default()
            },
            "deflection_weight",
        ),
    ] {
        match StiffnessEstimator::new(bad) {
            Err(StiffnessError::Setting { setting: s, .. }) => assert_eq!(s, setting),
            other => panic!("{setting}: {other:?}"),
        }
    }
    // And the design itself is the full law's.
    let _ = design(
        &z,
        RADIUS,
        &SVector::from(<F2 as ArmModel<3, 4>>::DRIVERS.unwrap().omega),
    )
    .unwrap();
}

/// The controller with the observer: a NaN strain gauge fails the tick and leaves its state
/// and the observer as they were.
#[test]
fn observed_controller_refuses_a_nan_and_keeps_its_state() {
    // The controller: a NaN strain gauge fails the tick and leaves state and observer as
    // they were.
    let settings = SettingsBuilder::<F2, 3, 4>::default()
        .law(Law::Observed(ObservedLaw {
            radius: RADIUS,
            lq: LqWeights {
                chi1: 0.0,
                chi2: 0.0,
            },
            observer: ObserverSettings::new(SIGMA_E),
            ..ObservedLaw::default()
        }))
        .build()
        .unwrap();
    let mut ctl = Controller::<F2, 3, 4>::new(settings);
    let theta = SVector::<f64, 3>::new(0.0, 1.2, -1.0);
    let mut p = SVector::zeros();
    <F2 as TipModel<3, 4>>::tip_position(&F2::default(), &theta, &SVector::zeros(), &mut p);
    let r = Reference {
        p,
        p_dot: SVector::zeros(),
        p_ddot: SVector::zeros(),
    };
    let good = Measurement {
        theta,
        e: SVector::zeros(),
        theta_dot: SVector::zeros(),
    };
    ctl.tick(&good, &r).unwrap();
    let (state, obs) = (*ctl.state(), *ctl.observer().unwrap());
    let bad = Measurement {
        e: SVector::<f64, 4>::new(0.0, f64::NAN, 0.0, 0.0),
        ..good
    };
    assert!(ctl.tick(&bad, &r).is_err());
    assert_eq!((*ctl.state(), *ctl.observer().unwrap()), (state, obs));
}
