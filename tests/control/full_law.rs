//! The full law's vibration design (`flebot_runtime::fast`) against general DMatrix
//! implementations that share none of its code path: the ZOH by nalgebra's matrix
//! exponential of the augmented continuous system, the Stein equation by a Kronecker-product
//! linear solve, the closed-loop poles by a Schur decomposition. Over the working region of
//! experiments/flebot2-trials.toml and payloads 0.1–0.8 kg (the controller's model follows
//! its payload estimate), FLEBOT II and planar2.
//!
//! This file is long: the full law's three oracles (ZOH, gain, closed-loop tick) share the fast-
//! subsystem terms and the region's sampling of this file.

use flebot_runtime::fast::{design, zoh, FullGains, Zoh};
use flebot_runtime::{ArmModel, ControlModel};
use nalgebra::{Complex, DMatrix, SMatrix, SVector};
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};

type F2 = flebot_models::flebot2::Model;
type P2 = flebot_models::planar2::Model;

/// The radius the full law designs for by default.
const RADIUS: f64 = flebot_runtime::controller::DEFAULT_FULL_RADIUS;

struct Fast<const NR: usize, const NF: usize> {
    m22: SMatrix<f64, NF, NF>,
    k22: SMatrix<f64, NF, NF>,
    m21: SMatrix<f64, NF, NR>,
}

fn fast_terms<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    theta: &SVector<f64, NR>,
) -> Fast<NR, NF> {
    let mut t = flebot_runtime::ControlTerms::<NR, NF>::default();
    model
        .control_terms(theta, &SVector::zeros(), &SVector::zeros(), &mut t)
        .expect("control terms in the working region");
    Fast {
        m22: t.m22_0,
        k22: t.k22_0,
        m21: t.m21_0,
    }
}

fn dyn_of<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |r, c| m[(r, c)])
}

/// `(A_d, B_d)` by `exp([[A, B], [0, 0]] Ts)` (the oracle's independent road).
fn reference_zoh<const NR: usize, const NF: usize>(
    f: &Fast<NR, NF>,
    ts: f64,
) -> (DMatrix<f64>, DMatrix<f64>) {
    crate::full_law_oracle::full_law_zoh(&dyn_of(&f.m22), &dyn_of(&f.k22), &dyn_of(&f.m21), ts)
        .unwrap()
}

fn blocks_dyn<const NR: usize, const NF: usize>(z: &Zoh<NR, NF>) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut a = DMatrix::zeros(2 * NF, 2 * NF);
    let mut b = DMatrix::zeros(2 * NF, NR);
    for r in 0..NF {
        for c in 0..NF {
            a[(r, c)] = z.ad.a[(r, c)];
            a[(r, NF + c)] = z.ad.b[(r, c)];
            a[(NF + r, c)] = z.ad.c[(r, c)];
            a[(NF + r, NF + c)] = z.ad.d[(r, c)];
        }
        for c in 0..NR {
            b[(r, c)] = z.bd.top[(r, c)];
            b[(NF + r, c)] = z.bd.bot[(r, c)];
        }
    }
    (a, b)
}

fn gain_dyn<const NR: usize, const NF: usize>(g: &FullGains<NR, NF>) -> DMatrix<f64> {
    DMatrix::from_fn(NR, 2 * NF, |r, c| {
        if c < NF {
            g.k1[(r, c)]
        } else {
            g.k2[(r, c - NF)]
        }
    })
}

/// The minimum-energy gain by the Kronecker-product Stein solve (the oracle's road).
fn reference_gain(
    ad: &DMatrix<f64>,
    bd: &DMatrix<f64>,
    omega: &[f64],
    radius: f64,
) -> DMatrix<f64> {
    crate::full_law_oracle::full_law_gain(ad, bd, omega, radius).unwrap()
}

fn max_rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    let scale = b.amax();
    (a - b).amax() / scale
}

/// Every value of `got` within `tol` of a distinct value of `want` (greedy matching).
fn same_spectrum(got: &[Complex<f64>], want: &[Complex<f64>], tol: f64) -> Result<(), String> {
    let mut left: Vec<Complex<f64>> = want.to_vec();
    for z in got {
        let (i, d) = left
            .iter()
            .enumerate()
            .map(|(i, w)| (i, (z - w).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .ok_or("more achieved poles than designed")?;
        if d > tol {
            return Err(format!(
                "achieved pole {z} is {d:.3e} from every designed pole {want:?}"
            ));
        }
        left.remove(i);
    }
    Ok(())
}

/// The checks at one configuration; the worst relative errors (ZOH, gain) and the largest
/// achieved |z|.
fn check_at<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    theta: &SVector<f64, NR>,
    radius: f64,
) -> Result<(f64, f64, f64), String> {
    let ts = A::TS;
    let omega = A::DRIVERS.unwrap().omega;
    let f = fast_terms(model, theta);
    let z = zoh(&f.m22, &f.k22, &f.m21, ts).map_err(|e| e.to_string())?;
    let (ad, bd) = reference_zoh(&f, ts);
    let (ad_got, bd_got) = blocks_dyn(&z);
    let e_zoh = max_rel(&ad_got, &ad).max(max_rel(&bd_got, &bd));
    let g = design(&z, radius, &SVector::from(omega)).map_err(|e| e.to_string())?;
    let k = gain_dyn(&g);
    let k_ref = reference_gain(&ad, &bd, &omega, radius);
    let e_gain = max_rel(&k, &k_ref);
    // Achieved: eig(A_d − B_d K) on the reference ZOH; designed: radius × eig(A_d).
    let achieved = (&ad - &bd * &k).complex_eigenvalues();
    let designed: Vec<Complex<f64>> = ad
        .complex_eigenvalues()
        .iter()
        .map(|l| l * radius)
        .collect();
    same_spectrum(achieved.as_slice(), &designed, 1e-6)?;
    let zmax = achieved.iter().map(|l| l.norm()).fold(0.0, f64::max);
    Ok((e_zoh, e_gain, zmax))
}

fn region_strategy(region: &[(f64, f64)]) -> impl Strategy<Value = Vec<f64>> {
    region.iter().map(|&(lo, hi)| lo..=hi).collect::<Vec<_>>()
}

fn run_region<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    region: &[(f64, f64)],
    payload: Option<&str>,
    radii: std::ops::RangeInclusive<f64>,
) {
    let mut runner = TestRunner::new(Config {
        cases: 256,
        failure_persistence: None,
        ..Config::default()
    });
    let worst = std::cell::Cell::new((0.0f64, 0.0f64, 0.0f64));
    runner
        .run(
            &(region_strategy(region), 0.1f64..=0.8, radii),
            |(th, mp, radius)| {
                let mut model = A::default();
                if let Some(p) = payload {
                    model.set_param(p, mp).unwrap();
                }
                let theta = SVector::<f64, NR>::from_column_slice(&th);
                let (ez, eg, zmax) =
                    check_at(&model, &theta, radius).map_err(TestCaseError::fail)?;
                let w = worst.get();
                worst.set((w.0.max(ez), w.1.max(eg), w.2.max(zmax)));
                prop_assert!(ez < 1e-12, "ZOH differs from exp() by {ez:.3e} at {th:?}");
                prop_assert!(
                    eg < 1e-7,
                    "gain differs from the Kronecker solve by {eg:.3e} at {th:?}"
                );
                // The designed radius, to rounding; the bound at the default radius.
                prop_assert!(zmax <= radius + 1e-9, "achieved |z| = {zmax} at {th:?}");
                prop_assert!(
                    radius > 0.99 || zmax <= 0.99,
                    "achieved |z| = {zmax} at {th:?}"
                );
                Ok(())
            },
        )
        .unwrap();
    let w = worst.get();
    println!(
        "{}: worst ZOH error {:.2e}, gain error {:.2e}, largest achieved |z| {:.6}",
        A::NAME,
        w.0,
        w.1,
        w.2
    );
}

use proptest::test_runner::TestCaseError;

#[test]
fn flebot2_full_law_achieves_its_designed_poles_over_the_region() {
    let exp = &flebot::simulate::flebot2().experiment;
    let payload = exp.payload.as_ref().map(|p| p.parameter.as_str());
    run_region::<F2, 3, 4>(&exp.region.theta, payload, RADIUS..=RADIUS);
}

/// Every radius the settings accept, at random configurations of the region.
#[test]
fn flebot2_full_law_achieves_every_admissible_radius() {
    use flebot_runtime::controller::{MAX_FULL_RADIUS, MIN_FULL_RADIUS};
    let exp = &flebot::simulate::flebot2().experiment;
    let payload = exp.payload.as_ref().map(|p| p.parameter.as_str());
    run_region::<F2, 3, 4>(
        &exp.region.theta,
        payload,
        MIN_FULL_RADIUS..=MAX_FULL_RADIUS,
    );
}

/// Beyond the working region (the trials reach θ2 = 1.49 and θ3 = −0.27; the reviewer found
/// modes the joints cannot excite at e.g. θ = (·, 0.3, −1.8697)): a grid over
/// θ2 ∈ [0.2, 1.6] × θ3 ∈ [−2.5, −0.05] × payload {0.1, 0.3, 0.8} kg, and a scan towards that
/// uncontrollable point. Wherever the design gives a gain, the loop it closes has exactly the
/// designed poles (1e-6); elsewhere it refuses with a typed error (ill-conditioned or
/// uncontrollable), never a gain whose poles are not the designed ones.
#[test]
fn flebot2_full_law_refuses_or_places_beyond_the_region() {
    use flebot_runtime::fast::FastError;
    let mut points = Vec::new();
    for mp in [0.1, 0.3, 0.8] {
        for i in 0..=14 {
            for j in 0..=20 {
                let th = [0.0, 0.2 + 0.1 * i as f64, -2.5 + (2.45 / 20.0) * j as f64];
                points.push((th, mp));
            }
        }
        for d in [0.0, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2] {
            points.push(([0.0, 0.3, -1.8697026 + d], mp));
        }
    }
    let (mut placed, mut refused, mut min_margin) = (0, 0, f64::INFINITY);
    for (th, mp) in points {
        let mut model = F2::default();
        model.set_param("mp", mp).unwrap();
        let theta = SVector::<f64, 3>::from(th);
        let f = fast_terms(&model, &theta);
        let omega = SVector::from(<F2 as ArmModel<3, 4>>::DRIVERS.unwrap().omega);
        let ts = <F2 as ArmModel<3, 4>>::TS;
        let z = zoh(&f.m22, &f.k22, &f.m21, ts).unwrap();
        match design(&z, RADIUS, &omega) {
            Ok(g) => {
                min_margin = min_margin.min(g.margin);
                check_at(&model, &theta, RADIUS).unwrap_or_else(|e| {
                    panic!("at {th:?}, {mp} kg (margin {:.2e}): {e}", g.margin)
                });
                placed += 1;
            }
            Err(FastError::IllConditioned { .. } | FastError::Uncontrollable) => refused += 1,
            Err(e) => panic!("at {th:?}, {mp} kg: {e}"),
        }
    }
    println!(
        "beyond the region: {placed} placed (smallest margin {min_margin:.2e}), {refused} refused"
    );
    assert!(
        refused > 0,
        "the scan towards the uncontrollable point must reach a refusal"
    );
}

#[test]
fn planar2_full_law_achieves_its_designed_poles() {
    run_region::<P2, 2, 1>(&[(-1.0, 1.0), (0.3, 2.5)], None, RADIUS..=RADIUS);
}

// ---------------------------------------------------------------------------------------------
// The full law's tick against a DMatrix implementation of the same law
// ---------------------------------------------------------------------------------------------

use flebot_runtime::controller::{
    Controller, FullLaw, Measurement, Reference, SettingsBuilder, FULL_EBAR_RATE_FILTER,
};

/// The reference's state between ticks.
struct RefState {
    z: DMatrix<f64>,
    chi1: DMatrix<f64>,
    e_bar: Option<DMatrix<f64>>,
    rate: DMatrix<f64>,
    offset: Option<DMatrix<f64>>,
    t_blend: f64,
}

fn col(v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_column_slice(v.len(), 1, v)
}

/// One tick of the full law with DMatrix algebra from the generated model terms (no
/// saturation, regular J_θ, inactive integrator bound: the test stays where these hold and
/// checks that they do).
fn reference_tick(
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
    let load = dyn_of(&t.g2_0)
        + dyn_of(&t.m21_0) * &jinv * (&ra - dyn_of(&t.jdot_theta_dot))
        + dyn_of(&t.h2_0);
    let e_bar = -(dyn_of(&t.k22_0).lu().solve(&load).unwrap());
    let chi2 = col(m.e.as_slice()) - &e_bar;
    if let Some(prev) = &st.e_bar {
        let raw = (&e_bar - prev) / ts;
        st.rate = &st.rate + (raw - &st.rate) * (ts / (FULL_EBAR_RATE_FILTER + ts));
        let (mut jt, mut je) = (SMatrix::<f64, 3, 3>::zeros(), SMatrix::<f64, 3, 4>::zeros());
        model.jacobians(&m.theta, &m.e, &mut jt, &mut je);
        u -= dyn_of(&je) * &st.rate;
    }
    let om = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&omega));
    let v_refg = &om * &jinv * &u;
    let f = Fast::<3, 4> {
        m22: t.m22_0,
        k22: t.k22_0,
        m21: t.m21_0,
    };
    let (ad, bd) = reference_zoh(&f, ts);
    let k = reference_gain(&ad, &bd, &omega, RADIUS);
    let mut xs = DMatrix::zeros(8, 1);
    xs.view_mut((0, 0), (4, 1)).copy_from(&st.chi1);
    xs.view_mut((4, 0), (4, 1)).copy_from(&chi2);
    let uf = -(&k * &xs);
    let v_ref = v_refg + &om * &uf;
    st.chi1 = (&ad * &xs + &bd * &uf).rows(0, 4).into_owned();
    st.z = &st.z + err * ts;
    st.e_bar = Some(e_bar);
    st.t_blend = if x >= 1.0 {
        st.t_blend
    } else {
        st.t_blend + ts
    };
    v_ref
}

/// The FLEBOT II trial 1 in closed loop with the plant (5.5 s, through the whole catch-up
/// blend, with the default sensor noise): at every tick the controller's full-law command
/// equals the DMatrix statement of the same law fed the same measurements.
#[test]
fn full_law_tick_matches_a_dmatrix_implementation() {
    use flebot_runtime::plant::{holding_voltage, static_equilibrium, Plant, PlantSettings};
    let catch_up = 1.0;
    let settings = SettingsBuilder::<F2, 3, 4>::default()
        .full(|f| FullLaw {
            radius: RADIUS,
            ..f
        })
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
    let mut st = RefState {
        z: dyn_of(&ctl.state().z),
        chi1: DMatrix::zeros(4, 1),
        e_bar: None,
        rate: DMatrix::zeros(4, 1),
        offset: None,
        t_blend: 0.0,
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
        assert!(
            !got.saturated && !got.damped,
            "tick {k}: the reference assumes neither"
        );
        assert!(
            ctl.integral_voltage()
                .iter()
                .all(|v| *v < settings.integrator_limit),
            "tick {k}: the integrator bound must be inactive for the reference: {:?}",
            ctl.integral_voltage()
        );
        let want = reference_tick(&model, &mut st, &m, &r, catch_up);
        let scale = want.amax().max(1.0);
        let e = (0..3)
            .map(|i| (got.v_ref[i] - want[i]).abs())
            .fold(0.0, f64::max)
            / scale;
        worst = worst.max(e);
        assert!(e < 1e-9, "tick {k}: V_ref {:?} vs {want}", got.v_ref);
        plant.step(&got.v_ref).unwrap();
    }
    println!("full-law tick vs DMatrix: worst relative difference {worst:.2e} over {n} ticks");
}

// ---------------------------------------------------------------------------------------------
// The trials (issue 13's targets), with the default sensor noise
// ---------------------------------------------------------------------------------------------

/// The full law on the paper's trials with the experiment's default sensor noise: trial 1
/// inside the 5 mm band by 1.5 s and staying there until T, final errors per axis no larger
/// than the paper's trial 1; trial 2 final error ≤ 0.6 mm per axis; residual vibration small.
#[test]
fn full_law_meets_the_trial_targets_with_noise() {
    use flebot::simulate as sim;
    let setup = sim::flebot2();
    let opts = sim::Options {
        law: sim::Law::Full,
        noise: setup.noise(),
        ..sim::flebot2_options()
    };
    let trials = sim::run(&opts).unwrap();
    let paper = &setup.experiment.paper;
    let m1 = trials[0].metrics.as_ref().expect("trial 1 completes");
    let m2 = trials[1].metrics.as_ref().expect("trial 2 completes");
    println!("full law, noise: trial 1 {m1:?}\ntrial 2 {m2:?}");
    let conv = m1.convergence_time_s.expect("trial 1 converges");
    assert!(conv <= 1.5, "trial 1 enters the band at {conv} s");
    let p1 = paper[0].final_error_mm.as_ref().unwrap();
    for (axis, (got, paper)) in m1.final_error_mm.iter().zip(p1).enumerate() {
        assert!(
            got.abs() <= paper.abs(),
            "trial 1 axis {axis}: {got} mm vs the paper's {paper}"
        );
    }
    for (axis, got) in m2.final_error_mm.iter().enumerate() {
        assert!(got.abs() <= 0.6, "trial 2 axis {axis}: {got} mm");
    }
    for m in [m1, m2] {
        assert!(
            m.residual_vibration_mm
                .expect("a hold of 1.5 s")
                .iter()
                .all(|v| *v < 0.1),
            "{m:?}"
        );
    }
}

/// `flebot simulate` shows both laws beside the paper's figures by default; `--json` has
/// both under `laws` (and the paper law's under `trials`, as before); `--law` picks one;
/// bad full-law flags are usage errors naming the flag.
#[test]
fn cli_laws_side_by_side() {
    let exe = env!("CARGO_BIN_EXE_flebot");
    let run = |args: &[&str]| std::process::Command::new(exe).args(args).output().unwrap();
    let out = run(&["simulate", "--T", "2", "--hold", "0.5"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    for want in [
        "trial 1 paper law",
        "trial 1 full law",
        "trial 2 full law",
        "[+2.2 -0.5 +0.9]",
    ] {
        assert!(text.contains(want), "{want}: {text}");
    }
    let out = run(&["simulate", "--json", "--T", "2", "--hold", "0.5"]);
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["trials"], j["laws"]["paper"]["trials"]);
    assert_eq!(j["laws"]["full"]["trials"][1]["name"], "trial 2");
    assert_ne!(j["laws"]["full"]["trials"], j["laws"]["paper"]["trials"]);
    let out = run(&[
        "simulate", "--json", "--law", "full", "--T", "2", "--hold", "0.5",
    ]);
    let single: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(single["trials"], j["laws"]["full"]["trials"]);
    for (flag, v) in [
        ("--full-radius", "1.5"),
        ("--full-radius", "0"),
        ("--catch-up", "-1"),
    ] {
        let out = run(&["simulate", flag, v]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flag} {v}: {err}");
        assert!(
            out.stdout.is_empty() && err.contains(flag),
            "{flag} {v}: {err}"
        );
    }
}

/// `flebot eval --json` has the full law's achieved poles, all at the design radius.
#[test]
fn eval_reports_the_full_laws_poles() {
    let exe = env!("CARGO_BIN_EXE_flebot");
    let out = std::process::Command::new(exe)
        .args(["eval", "--theta", "0.3,1.0,-1.2", "--json"])
        .output()
        .unwrap();
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let poles = j["poles_achieved_full"]
        .as_array()
        .expect("poles_achieved_full");
    assert_eq!(poles.len(), 8);
    for p in poles {
        let (re, im) = (p[0].as_f64().unwrap(), p[1].as_f64().unwrap());
        assert!(((re * re + im * im).sqrt() - RADIUS).abs() < 1e-9, "{p}");
    }
}

/// Hostile input: any f64 (NaN, ±∞, huge, subnormal) in the measurements and the reference,
/// sequences of 40–80 ticks, the payload estimator on: the full law never panics, an `Ok`
/// command and the state after any tick are finite, and a failed tick changes nothing (the
/// integrators, the model's payload, the estimator, the held command, ē).
#[test]
fn full_law_survives_any_input() {
    use flebot_runtime::estimator::{EstimatorSettings, PayloadEstimator};
    let values = prop_oneof![
        60 => -2.0f64..2.0,
        1 => any::<f64>(),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(1e300),
    ];
    let small = prop_oneof![
        60 => -0.03f64..0.03,
        1 => any::<f64>(),
        1 => Just(f64::NAN),
        1 => Just(-1e300),
    ];
    let v3 = proptest::collection::vec(values, 3);
    let v4 = proptest::collection::vec(small, 4);
    let tick = (v3.clone(), v4, v3.clone(), v3.clone(), v3.clone(), v3);
    let mut runner = TestRunner::new(Config {
        cases: 128,
        failure_persistence: None,
        ..Config::default()
    });
    runner
        // Long enough for the estimator to pass its warm-up and update.
        .run(&proptest::collection::vec(tick, 40..80), |ticks| {
            let settings = SettingsBuilder::<F2, 3, 4>::default()
                .full(|f| FullLaw {
                    radius: RADIUS,
                    ..f
                })
                .catch_up(1.0)
                .build()
                .unwrap();
            let mut ctl = Controller::<F2, 3, 4>::new(settings);
            let est = EstimatorSettings::new("mp", settings.ts);
            ctl.set_estimator(Some(PayloadEstimator::new(ctl.model(), est).unwrap()));
            let mut ok = 0;
            for (th, e, td, p, pd, pdd) in ticks {
                let m = Measurement {
                    theta: SVector::from_column_slice(&th),
                    e: SVector::from_column_slice(&e),
                    theta_dot: SVector::from_column_slice(&td),
                };
                let r = Reference {
                    p: SVector::from_column_slice(&p),
                    p_dot: SVector::from_column_slice(&pd),
                    p_ddot: SVector::from_column_slice(&pdd),
                };
                let before = (
                    *ctl.state(),
                    ctl.model().param("mp"),
                    ctl.estimator().copied(),
                    *ctl.applied(),
                    *ctl.e_bar(),
                );
                let result = ctl.tick(&m, &r);
                if result.is_err() {
                    // On an error nothing changes: the state, the model's payload, the
                    // estimator, the held command, ē.
                    let after = (
                        *ctl.state(),
                        ctl.model().param("mp"),
                        ctl.estimator().copied(),
                        *ctl.applied(),
                        *ctl.e_bar(),
                    );
                    prop_assert!(
                        after.0 == before.0
                            && after.1 == before.1
                            && after.2 == before.2
                            && after.3 == before.3
                            && after.4 == before.4,
                        "a failed tick changed the controller: {result:?}"
                    );
                }
                if let Ok(c) = result {
                    ok += 1;
                    prop_assert!(
                        c.v_ref.iter().all(|x| x.is_finite()),
                        "{c:?} for {m:?} {r:?}"
                    );
                }
                let st = ctl.state();
                prop_assert!(st.z.iter().chain(st.chi1.iter()).all(|x| x.is_finite()));
                prop_assert!(ctl
                    .model()
                    .param("mp")
                    .is_some_and(|v| v.is_finite() && v > 0.0));
            }
            OK_TICKS.fetch_add(ok, std::sync::atomic::Ordering::Relaxed);
            Ok(())
        })
        .unwrap();
    let ok = OK_TICKS.load(std::sync::atomic::Ordering::Relaxed);
    println!("full law, hostile input: {ok} ticks returned Ok");
    assert!(
        ok > 100,
        "the strategy must reach the law, not only the input checks: {ok}"
    );
}

static OK_TICKS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

/// A rigid arm (no deflections: `flebot check` accepts it) through `flebot eval --spec`: no
/// fast subsystem, so the full law's poles are an empty list, not a panic (found by the issue
/// 16 peer work: nalgebra's LU of a 0 × 0 system panics).
#[test]
fn eval_of_a_rigid_arm_has_no_full_law_poles() {
    let exe = env!("CARGO_BIN_EXE_flebot");
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/models/planar2.toml"))
        .unwrap();
    let mut rigid = text.clone();
    for (from, to) in [
        ("deflections = [\"w\"]", "deflections = []"),
        ("'elbow[0] + L2 * c12 - w * s12'", "'elbow[0] + L2 * c12'"),
        ("'elbow[1] + L2 * s12 + w * c12'", "'elbow[1] + L2 * s12'"),
        ("elastic = '0.5 * kw * pow(w, 2)'", "elastic = '0'"),
        ("scale = 'kw'", "scale = '1'"),
        ("poles = [[0.9, 0.1]]", "poles = []"),
    ] {
        assert!(rigid.contains(from), "{from}");
        rigid = rigid.replacen(from, to, 1);
    }
    let path = std::env::temp_dir().join(format!("flebot-rigid-{}.toml", std::process::id()));
    std::fs::write(&path, rigid).unwrap();
    let out = std::process::Command::new(exe)
        .args([
            "eval",
            "--spec",
            path.to_str().unwrap(),
            "--theta",
            "0.1,0.2",
            "--json",
        ])
        .output()
        .unwrap();
    std::fs::remove_file(&path).ok();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["poles_achieved_full"], serde_json::json!([]));
    assert_eq!(j["M11"].as_array().map(|r| r.len()), Some(2));
}
