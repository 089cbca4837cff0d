//! The online payload estimate (`flebot_runtime::estimator`) on FLEBOT II: a plant with a true
//! payload the estimator does not know, driven by a smooth joint-space motion (the holding
//! voltage plus a joint-velocity servo on a slow motion: no Cartesian law, which would need
//! the vibration law), with and without the experiment's sensor noise; bad data; zero
//! allocations per update; the regressor against finite differences of the model in the
//! parameter.
//!
//! This file is long: the estimator's properties share one simulated arm (`Sim`) and its
//! settling; split by property they would each rebuild it.

use crate::common;
use crate::trials;

use flebot_models::flebot2;
use flebot_runtime::controller::Measurement;
use flebot_runtime::estimator::{
    payload_rows, EstimatorError, EstimatorSettings, EstimatorSettingsError, EstimatorSignal,
    PayloadEstimator, RowInput,
};
use flebot_runtime::plant::{holding_voltage, static_equilibrium, Noise, Plant, PlantSettings};
use flebot_runtime::ArmModel;
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;

type A = flebot2::Model;
type V3 = SVector<f64, 3>;
type V4 = SVector<f64, 4>;
type M33 = SMatrix<f64, 3, 3>;

/// The experiment's payload parameter, as the model's `&'static str`.
fn payload_parameter() -> &'static str {
    let name = &trials::flebot2_trials()
        .payload
        .as_ref()
        .expect("the experiment names its payload")
        .parameter;
    A::PARAM_INFO
        .iter()
        .find(|p| p.name == name.as_str())
        .expect("the payload is a run-time parameter of the arm")
        .name
}

fn noise() -> Noise {
    let n = trials::flebot2_trials()
        .noise
        .as_ref()
        .expect("the experiment gives noise levels");
    Noise {
        theta: n.theta,
        e: n.e,
        theta_dot: n.theta_dot,
    }
}

fn with_payload(mp: f64) -> A {
    let mut m = A::default();
    m.set_param(payload_parameter(), mp).unwrap();
    m
}

fn settings() -> EstimatorSettings<4> {
    EstimatorSettings::new(payload_parameter(), A::TS)
}

/// The slow joint-space motion about `theta0`: `θ_d = θ0 + a (1 − cos ω t)` per joint.
fn motion(theta0: &V3, t: f64) -> (V3, V3) {
    let a = [0.25, 0.12, 0.2];
    let w = [1.3, 1.9, 2.6];
    let th = V3::from_fn(|i, _| theta0[i] + a[i] * (1.0 - (w[i] * t).cos()));
    let thd = V3::from_fn(|i, _| a[i] * w[i] * (w[i] * t).sin());
    (th, thd)
}

/// The simulated arm under the joint-space motion: the plant carries the true payload.
struct Sim<M = A> {
    plant: Plant<M, 3, 4>,
    theta0: V3,
    v_hold: V3,
    /// The command held since the last sample.
    held: V3,
    k: usize,
    /// Whether the arm follows the motion (or holds still at the start).
    moving: bool,
}

impl Sim {
    fn new(payload: f64, noisy: bool) -> Sim {
        Sim::of(with_payload(payload), noisy)
    }
}

impl<M: ArmModel<3, 4>> Sim<M> {
    /// The plant of `truth` at the experiment's start, holding still there.
    fn of(truth: M, noisy: bool) -> Sim<M> {
        let start =
            static_equilibrium(&truth, &trials::start_tip(), &trials::start_guess()).unwrap();
        let v_hold = holding_voltage(&truth, &start.theta, &start.e).unwrap();
        let mut ps = PlantSettings::for_model::<M, 3, 4>();
        if noisy {
            ps.noise = noise();
        }
        Sim {
            plant: Plant::with_model(truth, start, ps).unwrap(),
            theta0: start.theta,
            v_hold,
            held: v_hold,
            k: 0,
            moving: true,
        }
    }

    fn measure(&mut self) -> Measurement<3, 4> {
        self.plant.measure()
    }

    /// The command from the measurement `m` of this tick, held for one period.
    fn advance(&mut self, m: &Measurement<3, 4>) {
        let omega = A::DRIVERS.unwrap().omega;
        let (th_d, thd_d) = if self.moving {
            motion(&self.theta0, self.k as f64 * A::TS)
        } else {
            (self.theta0, V3::zeros())
        };
        self.held = V3::from_fn(|i, _| {
            self.v_hold[i] + omega[i] * (thd_d[i] + 5.0 * (th_d[i] - m.theta[i]))
        });
        self.plant.step(&self.held).unwrap();
        self.k += 1;
    }

    /// `ticks` ticks feeding `est`; panics on an estimator error.
    fn feed(&mut self, est: &mut PayloadEstimator<3, 4>, belief: &M, ticks: usize) -> Vec<f64> {
        let (out, refused) = self.feed_counting(est, belief, ticks);
        assert_eq!(refused, 0, "the estimator refused good data");
        out
    }

    /// [`Sim::feed`], counting the samples the estimator refused as implausible instead.
    fn feed_counting(
        &mut self,
        est: &mut PayloadEstimator<3, 4>,
        belief: &M,
        ticks: usize,
    ) -> (Vec<f64>, usize) {
        let mut out = Vec::with_capacity(ticks);
        let mut refused = 0;
        for _ in 0..ticks {
            let m = self.measure();
            match est.update(belief, &m, &self.held) {
                Ok(_) => {}
                Err(EstimatorError::Implausible { .. }) => refused += 1,
                Err(e) => panic!("{e}"),
            }
            self.advance(&m);
            out.push(est.estimate());
        }
        (out, refused)
    }
}

fn ticks(seconds: f64) -> usize {
    (seconds / A::TS).round() as usize
}

/// One run: the plant carries `payload` (kg), the estimator starts from its settings'
/// `initial`; returns the estimate after every tick (index k: time (k + 1) Ts).
fn run(payload: f64, noisy: bool, s: EstimatorSettings<4>, seconds: f64) -> Vec<f64> {
    let belief = with_payload(s.initial);
    let mut est = PayloadEstimator::new(&belief, s).unwrap();
    Sim::new(payload, noisy).feed(&mut est, &belief, ticks(seconds))
}

/// Relative error of the estimate at `t` seconds.
fn error_at(trace: &[f64], payload: f64, t: f64) -> f64 {
    let k = ((t / A::TS).round() as usize).min(trace.len()) - 1;
    (trace[k] - payload) / payload
}

/// The report of one configuration: the error at 1, 2, 3 and 5 s and the worst in [5, 6] s
/// per payload and noise setting; returns the cases beyond 5 % in [5, 6] s.
fn report(label: &str, s: EstimatorSettings<4>) -> Vec<(f64, bool, f64)> {
    let mut failures = Vec::new();
    println!("{label}");
    println!("payload  noise   error at 1 s     2 s      3 s      5 s   worst in [5, 6] s");
    for noisy in [false, true] {
        for payload in [0.1, 0.45, 0.8] {
            let trace = run(payload, noisy, s, 6.0);
            let errs: Vec<f64> = [1.0, 2.0, 3.0, 5.0]
                .iter()
                .map(|&t| error_at(&trace, payload, t))
                .collect();
            let worst = trace[ticks(5.0) - 1..]
                .iter()
                .map(|m| ((m - payload) / payload).abs())
                .fold(0.0f64, f64::max);
            println!(
                "{payload:5.2} kg  {:5}  {:+7.2} % {:+7.2} % {:+7.2} % {:+7.2} %  {:6.2} %",
                noisy,
                errs[0] * 100.0,
                errs[1] * 100.0,
                errs[2] * 100.0,
                errs[3] * 100.0,
                worst * 100.0
            );
            if !(worst <= 0.05) {
                failures.push((payload, noisy, worst));
            }
        }
    }
    failures
}

#[test]
fn estimate_reaches_the_true_payload_within_5_percent_in_5_s() {
    let failures = report("joint rows (the default)", settings());
    assert!(failures.is_empty(), "beyond 5 % after 5 s: {failures:?}");
}

#[test]
fn with_the_deflection_rows() {
    for (label, we, wj) in [
        (
            "deflection rows alone (deflection_weight = 1, joint_weight = 0)",
            1.0,
            0.0,
        ),
        ("deflection and joint rows (both weights 1)", 1.0, 1.0),
    ] {
        let mut s = settings();
        s.deflection_weight = we;
        s.joint_weight = wj;
        let failures = report(label, s);
        assert!(
            failures.is_empty(),
            "{label}: beyond 5 % after 5 s: {failures:?}"
        );
    }
}

#[test]
fn at_rest_gravity_alone_identifies_the_payload() {
    // No motion: the regressor is the gravity term alone (the payload's weight projected on
    // the joints), and it suffices.
    for payload in [0.1, 0.8] {
        let s = settings();
        let belief = with_payload(s.initial);
        let mut est = PayloadEstimator::new(&belief, s).unwrap();
        let mut sim = Sim::new(payload, true);
        sim.moving = false;
        let trace = sim.feed(&mut est, &belief, ticks(3.0));
        let errs: Vec<String> = [0.5, 1.0, 2.0, 3.0]
            .iter()
            .map(|&t| format!("{:+.2} %", error_at(&trace, payload, t) * 100.0))
            .collect();
        println!(
            "at rest, {payload} kg, noise: error at 0.5, 1, 2, 3 s: {}",
            errs.join(", ")
        );
        assert!(error_at(&trace, payload, 3.0).abs() <= 0.05);
    }
}

#[test]
fn a_stiffness_error_biases_the_estimate_but_is_never_refused() {
    // The estimator's model has the spec's stiffness, the plant's links are 20 % stiffer or
    // softer (FLEBOT II with every stiffness a run-time parameter): ∂U/∂e is then wrong in
    // every deflection row, which biases the estimate. Measured here: the bias, and that
    // the plausibility gates keep accepting such data (a gate that refused a mis-modelled arm
    // would freeze the estimate).
    type B = flebot_models::flebot2_all::Model;
    for (label, we, wj) in [("deflection rows", 1.0, 0.0), ("joint rows", 0.0, 1.0)] {
        for factor in [0.8, 1.2] {
            for payload in [0.1, 0.8] {
                let mut truth = B::default();
                truth.set_param("mp", payload).unwrap();
                for k in ["E2I2", "E3I3", "G2J2", "G3J3"] {
                    let v = truth.param(k).unwrap();
                    truth.set_param(k, v * factor).unwrap();
                }
                let mut s = settings();
                s.deflection_weight = we;
                s.joint_weight = wj;
                let mut belief = B::default();
                belief.set_param("mp", s.initial).unwrap();
                let mut est = PayloadEstimator::new(&belief, s).unwrap();
                let mut sim = Sim::of(truth, true);
                let trace = sim.feed(&mut est, &belief, ticks(5.0));
                let err = error_at(&trace, payload, 5.0);
                println!(
                    "{label}, stiffness x {factor}, {payload} kg: error at 5 s {:+.1} %",
                    err * 100.0
                );
                assert!(est.estimate().is_finite() && est.updates() > 0);
            }
        }
    }
}

type Edit = fn(&mut EstimatorSettings<4>);

#[test]
fn bad_settings_are_refused_naming_the_setting() {
    let m = A::default();
    assert!(PayloadEstimator::new(&m, settings()).is_ok());
    let cases: [(&str, Edit); 26] = [
        ("deflection_weight", |s| s.deflection_weight = -1.0),
        ("deflection_weight", |s| {
            s.deflection_weight = 0.0;
            s.joint_weight = 0.0;
        }),
        ("max_regressor", |s| s.max_regressor = 0.0),
        ("outlier", |s| s.outlier = f64::NAN),
        ("ts", |s| s.ts = 0.0),
        ("ts", |s| s.ts = f64::NAN),
        ("min", |s| s.min = 0.0),
        ("min", |s| s.min = f64::NEG_INFINITY),
        ("max", |s| s.max = s.min),
        ("max", |s| s.max = f64::INFINITY),
        ("initial", |s| s.initial = 2.0 * s.max),
        ("initial", |s| s.initial = f64::NAN),
        ("forgetting", |s| s.forgetting = 0.0),
        ("forgetting", |s| s.forgetting = 1.01),
        ("bandwidth", |s| s.bandwidth = 0.0),
        ("bandwidth", |s| s.bandwidth = 2.0 / s.ts),
        ("p_min", |s| s.p_min = -1.0),
        ("p_max", |s| s.p_max = s.p_min / 2.0),
        ("p_max", |s| s.p_max = f64::INFINITY),
        ("p_initial", |s| s.p_initial = 2.0 * s.p_max),
        ("min_excitation", |s| s.min_excitation = -1.0),
        ("joint_weight", |s| s.joint_weight = f64::NAN),
        ("damping", |s| s.damping[2] = -0.5),
        ("max_deflection", |s| s.max_deflection = 0.0),
        ("max_joint_rate", |s| s.max_joint_rate = f64::NAN),
        ("max_voltage", |s| s.max_voltage = -1.0),
    ];
    for (name, edit) in cases {
        let mut s = settings();
        edit(&mut s);
        let err = PayloadEstimator::new(&m, s).unwrap_err();
        assert_eq!(err.setting(), name, "{err}");
        assert!(err.to_string().contains(name), "{err}");
    }
    // A folded parameter (FLEBOT II's m3) is not a run-time parameter.
    let mut s = settings();
    s.parameter = "m3";
    let err = PayloadEstimator::new(&m, s).unwrap_err();
    assert_eq!(err, EstimatorSettingsError::UnknownParameter { name: "m3" });
    assert_eq!(err.setting(), "parameter");
    assert_eq!(
        flebot_runtime::estimator::parameter_name::<A, 3, 4>("mp"),
        Some("mp")
    );
    assert_eq!(
        flebot_runtime::estimator::parameter_name::<A, 3, 4>("m3"),
        None
    );
}

/// A settled estimator (2 s of good data on a 0.45 kg plant) and its simulation.
fn settled(s: EstimatorSettings<4>) -> (Sim, PayloadEstimator<3, 4>, A) {
    let belief = with_payload(s.initial);
    let mut est = PayloadEstimator::new(&belief, s).unwrap();
    let mut sim = Sim::new(0.45, true);
    sim.feed(&mut est, &belief, ticks(2.0));
    (sim, est, belief)
}

#[test]
fn non_finite_inputs_leave_the_estimate_untouched() {
    let (mut sim, mut est, belief) = settled(settings());
    let good = sim.measure();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        for (signal, n) in [
            (EstimatorSignal::Theta, 3),
            (EstimatorSignal::E, 4),
            (EstimatorSignal::ThetaDot, 3),
            (EstimatorSignal::VRef, 3),
        ] {
            for index in 0..n {
                let (mut m, mut v) = (good, sim.held);
                match signal {
                    EstimatorSignal::Theta => m.theta[index] = bad,
                    EstimatorSignal::E => m.e[index] = bad,
                    EstimatorSignal::ThetaDot => m.theta_dot[index] = bad,
                    EstimatorSignal::VRef => v[index] = bad,
                }
                let before = (est.estimate(), est.covariance());
                let r = est.update(&belief, &m, &v);
                assert_eq!(r, Err(EstimatorError::NonFinite { signal, index }));
                assert_eq!((est.estimate(), est.covariance()), before);
                assert!(!est.updated());
            }
        }
    }
    // Out of the configured ranges: refused the same way.
    let mut s = settings();
    s.max_deflection = 0.05;
    let (mut sim, mut est, belief) = settled(s);
    let mut m = sim.measure();
    m.e[1] = 0.2;
    let before = (est.estimate(), est.covariance());
    let r = est.update(&belief, &m, &sim.held);
    assert!(
        matches!(
            r,
            Err(EstimatorError::OutOfRange {
                signal: EstimatorSignal::E,
                index: 1,
                ..
            })
        ),
        "{r:?}"
    );
    assert_eq!((est.estimate(), est.covariance()), before);
}

#[test]
fn absurd_data_keep_the_estimate_bounded_and_it_recovers() {
    let s = settings();
    let (mut sim, mut est, belief) = settled(s);
    let mut rng = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = || {
        // xorshift: a fixed stream of absurd magnitudes and signs.
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        let sign = if rng & 1 == 0 { 1.0 } else { -1.0 };
        sign * 10f64.powi((rng >> 8) as i32 % 13)
    };
    for _ in 0..ticks(1.0) {
        let mut m = sim.measure();
        let mut v = sim.held;
        m.theta[0] += next();
        m.e[(next().abs() as usize) % 4] = next() * 1e-3;
        m.theta_dot[2] = next();
        v[1] = next();
        let r = est.update(&belief, &m, &v);
        assert!(
            matches!(
                r,
                Ok(_)
                    | Err(EstimatorError::NonFiniteRegression | EstimatorError::Implausible { .. })
            ),
            "{r:?}"
        );
        let (x, p) = (est.estimate(), est.covariance());
        assert!(x >= s.min && x <= s.max, "estimate {x}");
        assert!(p >= s.p_min && p <= s.p_max, "covariance {p}");
        let m = sim.measure();
        sim.advance(&m);
    }
    println!(
        "after 1 s of garbage: estimate {:.4} kg, P {:.3e}, {} updates",
        est.estimate(),
        est.covariance(),
        est.updates()
    );
    // Back to good data: only the samples whose difference window still holds garbage are
    // refused, and the estimate is within 5 % again after 3 s.
    let (trace, refused) = sim.feed_counting(&mut est, &belief, ticks(3.0));
    assert!(refused <= 2, "{refused} good samples refused");
    let last = *trace.last().unwrap();
    assert!(((last - 0.45) / 0.45).abs() <= 0.05, "estimate {last} kg");
}

#[test]
fn without_excitation_nothing_moves_and_the_covariance_does_not_wind_up() {
    let mut s = settings();
    s.min_excitation = 1e30;
    s.forgetting = 0.9;
    let belief = with_payload(s.initial);
    let mut est = PayloadEstimator::new(&belief, s).unwrap();
    let trace = Sim::new(0.8, true).feed(&mut est, &belief, ticks(3.0));
    assert!(trace.iter().all(|&x| x == s.initial));
    assert_eq!(est.updates(), 0);
    assert_eq!(est.covariance(), s.p_initial);
    // Excited, with strong forgetting: the covariance stays inside its bounds throughout.
    let mut s = settings();
    s.forgetting = 0.9;
    s.p_min = 1e-4;
    let belief = with_payload(s.initial);
    let mut est = PayloadEstimator::new(&belief, s).unwrap();
    let mut sim = Sim::new(0.8, true);
    for _ in 0..ticks(3.0) {
        sim.feed(&mut est, &belief, 1);
        let p = est.covariance();
        assert!(p >= s.p_min && p <= s.p_max, "covariance {p}");
    }
    assert!(est.updates() > 0);
}

#[test]
fn an_update_allocates_nothing() {
    let (mut sim, mut est, belief) = settled(settings());
    let ms: Vec<_> = (0..256)
        .map(|_| {
            let m = sim.measure();
            let v = sim.held;
            sim.advance(&m);
            (m, v)
        })
        .collect();
    let (n_ok, allocs) = common::count_allocs(|| {
        ms.iter()
            .filter(|(m, v)| est.update(&belief, m, v).is_ok())
            .count()
    });
    assert_eq!(n_ok, ms.len());
    assert_eq!(allocs, 0, "{allocs} allocations in {} updates", ms.len());
    assert!(est.updated());
}

#[test]
fn reset_restarts_the_estimate() {
    let s = settings();
    let (_, mut est, _) = settled(s);
    assert!(est.updates() > 0 && est.covariance() < s.p_initial);
    est.reset(0.7);
    assert_eq!(est.estimate(), 0.7);
    assert_eq!(est.covariance(), s.p_initial);
    assert_eq!(est.updates(), 0);
    est.reset(1e9);
    assert_eq!(est.estimate(), s.max);
    est.reset(f64::NAN);
    assert_eq!(est.estimate(), s.initial);
}

#[test]
fn cost_of_an_update_against_control_terms() {
    let (mut sim, est, belief) = settled(settings());
    let ms: Vec<_> = (0..512)
        .map(|_| {
            let m = sim.measure();
            let v = sim.held;
            sim.advance(&m);
            (m, v)
        })
        .collect();
    // Interleaved batches, the fastest of each kind (the machine is shared).
    let (mut update_ns, mut terms_ns) = (f64::INFINITY, f64::INFINITY);
    let mut acc = 0.0;
    let mut terms = flebot_runtime::ControlTerms::<3, 4>::default();
    for _ in 0..15 {
        // Each batch from the same state (the samples are one continuous stretch).
        let mut e = est;
        let t = std::time::Instant::now();
        for (m, v) in &ms {
            acc += e.update(&belief, m, v).unwrap();
        }
        update_ns = update_ns.min(t.elapsed().as_nanos() as f64 / ms.len() as f64);
        let t = std::time::Instant::now();
        for (m, _) in &ms {
            flebot_runtime::ControlModel::control_terms(
                &belief,
                &m.theta,
                &m.e,
                &m.theta_dot,
                &mut terms,
            )
            .unwrap();
            acc += std::hint::black_box(&terms).p[0];
        }
        terms_ns = terms_ns.min(t.elapsed().as_nanos() as f64 / ms.len() as f64);
    }
    println!(
        "update {update_ns:.0} ns, control_terms {terms_ns:.0} ns: {:.2} control_terms per update ({acc:.1})",
        update_ns / terms_ns
    );
    assert!(acc.is_finite());
    // A real-time budget: at most 1 % of the sampling period.
    assert!(
        update_ns < 0.01 * A::TS * 1e9,
        "an update takes {update_ns:.0} ns"
    );
}

/// `f(m) = M(m) q̈ + h(m) + g(m)` of the deflection and joint rows, straight from the model.
fn f_rows(mp: f64, x: &RowInput<3, 4>) -> (V4, V3) {
    let m = with_payload(mp);
    let (mut m11, mut m12, mut m21, mut m22) = (
        M33::zeros(),
        SMatrix::<f64, 3, 4>::zeros(),
        SMatrix::<f64, 4, 3>::zeros(),
        SMatrix::<f64, 4, 4>::zeros(),
    );
    m.mass_matrix(&x.theta, &x.e, &mut m11, &mut m12, &mut m21, &mut m22);
    let (mut h1, mut h2, mut g1, mut g2) = (V3::zeros(), V4::zeros(), V3::zeros(), V4::zeros());
    m.coriolis(&x.theta, &x.e, &x.theta_dot, &x.e_dot, &mut h1, &mut h2);
    m.gravity(&x.theta, &x.e, &mut g1, &mut g2);
    (
        m21 * x.theta_ddot + m22 * x.e_ddot + h2 + g2,
        m11 * x.theta_ddot + m12 * x.e_ddot + h1 + g1,
    )
}

fn state() -> impl Strategy<Value = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>)> {
    let region = &trials::flebot2_trials().region;
    let th: Vec<_> = region.theta.iter().map(|&(lo, hi)| lo..hi).collect();
    (
        th,
        prop::collection::vec(-0.02..0.02f64, 4),
        prop::collection::vec(-2.0..2.0f64, 3),
        prop::collection::vec(-0.2..0.2f64, 4),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// The regressor is the derivative of the model in the parameter (central finite
    /// differences at a random payload), and the regression holds exactly along the model's
    /// own dynamics: with the accelerations of the forward dynamics at a true payload, a
    /// random torque and damping, `y = m φ`.
    #[test]
    fn regressor_matches_the_model(
        (th, e, thd, ed) in state(),
        acc in prop::collection::vec(-20.0..20.0f64, 7),
        tau in prop::collection::vec(-50.0..50.0f64, 3),
        m0 in 0.05..4.0f64,
        d in 0.0..5.0f64,
    ) {
        let mut x = RowInput {
            theta: V3::from_column_slice(&th),
            e: V4::from_column_slice(&e),
            theta_dot: V3::from_column_slice(&thd),
            e_dot: V4::from_column_slice(&ed),
            theta_ddot: V3::from_column_slice(&acc[..3]),
            e_ddot: V4::from_column_slice(&acc[3..]),
            tau: V3::from_column_slice(&tau),
        };
        let s = settings();
        let damping = [d; 4];
        let rows = payload_rows(&A::default(), s.parameter, (s.min, s.max), &damping, &x).unwrap();
        let h = 1e-3;
        let (fp_e, fp_j) = f_rows(m0 + h, &x);
        let (fm_e, fm_j) = f_rows(m0 - h, &x);
        let fd_e = (fp_e - fm_e) / (2.0 * h);
        let fd_j = (fp_j - fm_j) / (2.0 * h);
        let scale = 1.0 + rows.phi_e.amax().max(rows.phi_j.amax());
        prop_assert!((rows.phi_e - fd_e).amax() <= 1e-8 * scale, "{} vs {}", rows.phi_e, fd_e);
        prop_assert!((rows.phi_j - fd_j).amax() <= 1e-8 * scale, "{} vs {}", rows.phi_j, fd_j);

        // Along the dynamics of the model carrying m0.
        let truth = with_payload(m0);
        let f_e = -x.e_dot * d;
        let (mut a, mut b) = (V3::zeros(), V4::zeros());
        truth
            .forward_dynamics(&x.theta, &x.e, &x.theta_dot, &x.e_dot, &x.tau, &f_e,
                &V3::zeros(), &V4::zeros(), &mut a, &mut b)
            .unwrap();
        x.theta_ddot = a;
        x.e_ddot = b;
        let rows = payload_rows(&A::default(), s.parameter, (s.min, s.max), &damping, &x).unwrap();
        let scale_e = 1.0 + rows.y_e.amax();
        let scale_j = 1.0 + rows.y_j.amax();
        prop_assert!((rows.phi_e * m0 - rows.y_e).amax() <= 1e-9 * scale_e,
            "deflection rows: {} vs {}", rows.phi_e * m0, rows.y_e);
        prop_assert!((rows.phi_j * m0 - rows.y_j).amax() <= 1e-9 * scale_j,
            "joint rows: {} vs {}", rows.phi_j * m0, rows.y_j);
    }
}
