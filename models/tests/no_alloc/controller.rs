//! The controller's tick never touches the heap: a counting global allocator sees zero
//! `alloc`/`alloc_zeroed`/`realloc` calls over 10 000 ticks of the FLEBOT II controller along
//! a moving reference (a crude kinematic plant closes the loop: the drivers as ideal velocity
//! servos, θ̇ = Ω⁻¹ V_ref, eq (12), and the deflections oscillating about the controller's ē),
//! with ticks that fail (non-finite and out-of-range inputs, a singular arm) mixed in, and
//! under every settings variant (paper gains, gravity-only ē, overridden Ts and poles, a
//! driver limit, the damped least-squares fallback at a singular configuration).
//!
//! Only allocations made by the measuring thread inside a measured region are counted, and
//! measured regions are serialised, so the harness's other threads cannot disturb the count.

use std::hint::black_box;

use flebot_models::flebot2::Model as F2;
use flebot_runtime::controller::{
    Controller, Ebar, FullLaw, GainLaw, Law, Measurement, ObservedLaw, PaperLaw, Reference,
    Settings, SettingsBuilder, SingularityPolicy, DEFAULT_FULL_RADIUS,
};
use flebot_runtime::estimator::{EstimatorSettings, PayloadEstimator};
use flebot_runtime::fast::LqWeights;
use flebot_runtime::ArmModel;
use nalgebra::SVector;

use crate::common;
use common::count_allocs;

#[test]
fn the_counter_counts() {
    let (_, n) = count_allocs(|| black_box(Box::new(black_box(42u64))));
    assert_eq!(n, 1, "one Box is one allocation");
    let (_, n) = count_allocs(|| {
        let mut v: Vec<u8> = Vec::with_capacity(black_box(4));
        v.extend_from_slice(black_box(&[1u8; 64]));
        black_box(v)
    });
    assert!(n >= 2, "an allocation and a reallocation, counted {n}");
    let (_, n) = count_allocs(|| black_box(1u64 + black_box(2)));
    assert_eq!(n, 0);
    // A region counts only its own allocations, not those before it on the same thread.
    let kept = black_box(vec![0u8; 16]);
    let (_, n) = count_allocs(|| black_box(kept.len()));
    assert_eq!(n, 0);
}

const TICKS: usize = 10_000;

/// What a run saw.
#[derive(Debug, Default, Clone, Copy)]
struct Outcome {
    counts: common::TickCounts,
    /// Largest tracking error |p_d − p|_∞ over the last half of the run, m.
    late_error: f64,
}

/// 10 000 ticks along a moving reference (with `learn`, the payload estimator on): a circle of radius `r` about the tip's start,
/// period 4 s, on a crude kinematic plant. Every `fault_every`-th tick carries a bad input.
fn run(
    settings: Settings<3, 4>,
    theta0: [f64; 3],
    radius: f64,
    fault_every: usize,
    learn: bool,
    senses: bool,
) -> Outcome {
    let mut c = Controller::<F2, 3, 4>::new(settings);
    if learn {
        // The online payload estimate runs every tick too.
        let est = EstimatorSettings::new("mp", settings.ts);
        c.set_estimator(Some(
            PayloadEstimator::new(c.model(), est).expect("estimator"),
        ));
    }
    if senses {
        // issue 29: the stiffness scale beside the payload (the observed law's observer
        // comes with its settings).
        use flebot_runtime::stiffness::{StiffnessEstimator, StiffnessSettings};
        c.set_stiffness_estimator(Some(
            StiffnessEstimator::new(StiffnessSettings::default()).expect("stiffness"),
        ));
    }
    let ts = settings.ts;
    let omega = SVector::<f64, 3>::from(F2::DRIVERS.expect("flebot2 has drivers").omega);
    let mut theta = SVector::<f64, 3>::from(theta0);
    let mut theta_dot = SVector::<f64, 3>::zeros();
    let mut p0 = SVector::<f64, 3>::zeros();
    F2::default().tip_position(&theta, &SVector::zeros(), &mut p0);
    let mut out = Outcome::default();
    let w = 2.0 * std::f64::consts::PI / 4.0;
    let mut p = SVector::<f64, 3>::zeros();
    for k in 0..TICKS {
        let t = k as f64 * ts;
        let (s, co) = (libm::sin(w * t), libm::cos(w * t));
        let reference = Reference {
            p: p0 + SVector::<f64, 3>::new(s, 1.0 - co, 0.5 * s) * radius,
            p_dot: SVector::<f64, 3>::new(co, s, 0.5 * co) * (radius * w),
            p_ddot: SVector::<f64, 3>::new(-s, co, -0.5 * s) * (radius * w * w),
        };
        // The deflection oscillates about the last ē (a lightly damped structure); at the
        // start the arm hangs in its static sag under gravity.
        let mut base = *c.e_bar();
        if k == 0 {
            F2::default()
                .e_bar_gravity(&theta, &mut base)
                .expect("regular start");
        }
        let e = base + SVector::<f64, 4>::new(1.0, -0.5, 0.7, 0.3) * (2e-4 * libm::sin(40.0 * t));
        let mut m = Measurement {
            theta,
            e,
            theta_dot,
        };
        let mut r = reference;
        let faulty = fault_every > 0 && k % fault_every == fault_every - 1;
        let kind = if faulty { (k / fault_every) % 6 } else { 6 };
        if faulty {
            match kind {
                0 => m.theta[k % 3] = f64::NAN,
                1 => m.e[k % 4] = f64::INFINITY,
                2 => m.theta_dot[k % 3] = 1e3,
                3 => r.p_ddot[k % 3] = f64::NEG_INFINITY,
                4 => m.e[k % 4] = -0.5,
                // Straight and undeflected arm: J_θ(θ, 0) singular. (With the arm's gravity
                // sag, ey2 ≈ −1.5 cm, J_θ(θ, e) at θ3 = 0 is not: σ̂ ≈ 3e-3 m/rad there.)
                _ => {
                    m.theta[2] = 0.0;
                    m.e = SVector::zeros();
                }
            }
        }
        // The singular reading goes to a copy of the controller (a copy: no allocation):
        // under the damped policy it is a valid reading that the integrators would take in,
        // and this crude plant has no structural dynamics to work a jump of χ1 off again.
        let mut probe = c.clone();
        let ticked = if kind == 5 { &mut probe } else { &mut c };
        let result = black_box(ticked.tick(black_box(&m), black_box(&r)));
        out.counts.record(&result);
        // Ideal velocity servo, eq (12): θ̇ = Ω⁻¹ V_ref. A command computed from a faulty
        // reading is not applied (the drivers hold the last one).
        if let (Ok(cmd), false) = (result, faulty) {
            theta_dot = cmd.v_ref.component_div(&omega);
        }
        theta += theta_dot * ts;
        if k >= TICKS / 2 {
            // The tip the controller sees: p(θ, e) at the new θ.
            F2::default().tip_position(&theta, &e, &mut p);
            out.late_error = out.late_error.max((reference.p - p).amax());
        }
    }
    out
}

fn builder() -> SettingsBuilder<F2, 3, 4> {
    SettingsBuilder::default()
}

/// The laws and settings the no-allocation test runs: name, settings, the motion's radius, a
/// fault every that many ticks (0: none).
fn variants() -> Vec<(&'static str, Settings<3, 4>, f64, usize)> {
    let mut v = vec![
        ("spec settings", builder().build().unwrap(), 0.03, 0),
        (
            "spec settings, with faults",
            builder().build().unwrap(),
            0.03,
            97,
        ),
        (
            "paper gains, gravity-only e_bar",
            builder()
                .paper(|p| PaperLaw {
                    gains: GainLaw::Paper,
                    ebar: Ebar::Gravity,
                    ..p
                })
                .build()
                .unwrap(),
            0.03,
            101,
        ),
        (
            "overridden Ts and poles",
            builder()
                .ts(0.005)
                .paper(|p| PaperLaw {
                    poles: [[0.8, 0.2], [0.8, 0.2], [0.9, 0.1], [0.9, 0.1]],
                    ..p
                })
                .build()
                .unwrap(),
            0.03,
            89,
        ),
        (
            "driver limit",
            builder().voltage_limit(0.3).build().unwrap(),
            0.03,
            0,
        ),
        (
            "damped least squares",
            builder()
                .singularity_policy(SingularityPolicy::DampedLeastSquares { damping: 0.02 })
                .build()
                .unwrap(),
            0.03,
            53,
        ),
        (
            "full law",
            builder()
                .full(|f| FullLaw {
                    radius: DEFAULT_FULL_RADIUS,
                    ..f
                })
                .catch_up(1.0)
                .build()
                .unwrap(),
            0.03,
            0,
        ),
        (
            "full law, with faults",
            builder()
                .full(|f| FullLaw {
                    radius: DEFAULT_FULL_RADIUS,
                    ..f
                })
                .catch_up(1.0)
                .build()
                .unwrap(),
            0.03,
            97,
        ),
        (
            "vibration law off",
            builder().law(Law::Pi).build().unwrap(),
            0.03,
            0,
        ),
    ];
    v.extend(observed_variants());
    v
}

/// The observed law's variants (issue 29): with its minimum-energy gain and with its LQ gain,
/// without and with faults.
fn observed_variants() -> Vec<(&'static str, Settings<3, 4>, f64, usize)> {
    vec![
        (
            "full law, observed",
            builder()
                .law(Law::Observed(ObservedLaw {
                    radius: DEFAULT_FULL_RADIUS,
                    lq: LqWeights {
                        chi1: 0.0,
                        chi2: 0.0,
                    },
                    ..ObservedLaw::default()
                }))
                .catch_up(1.0)
                .build()
                .unwrap(),
            0.03,
            0,
        ),
        (
            "full law, observed, with faults",
            builder()
                .law(Law::Observed(ObservedLaw {
                    radius: DEFAULT_FULL_RADIUS,
                    lq: LqWeights {
                        chi1: 0.0,
                        chi2: 0.0,
                    },
                    ..ObservedLaw::default()
                }))
                .catch_up(1.0)
                .build()
                .unwrap(),
            0.03,
            97,
        ),
        (
            "full law, observed, LQ",
            builder()
                .law(Law::Observed(ObservedLaw::default()))
                .catch_up(1.0)
                .build()
                .unwrap(),
            0.03,
            0,
        ),
        (
            "full law, observed, LQ, with faults",
            builder()
                .law(Law::Observed(ObservedLaw::default()))
                .catch_up(1.0)
                .build()
                .unwrap(),
            0.03,
            97,
        ),
    ]
}

#[test]
fn ten_thousand_ticks_allocate_nothing() {
    let theta0 = [0.2, 1.0, -1.1];
    for (name, settings, radius, faults) in variants() {
        // Warm up outside the measured region (nothing lazy may be left for the count).
        let learn = name.starts_with("full law");
        let senses = name.contains("observed");
        black_box(run(settings, theta0, radius, faults, learn, senses));
        let (out, allocs) = count_allocs(|| run(settings, theta0, radius, faults, learn, senses));
        println!("[no-alloc] {name}: {out:?}, {allocs} allocations in {TICKS} ticks");
        assert_eq!(allocs, 0, "{name}: {allocs} allocations in {TICKS} ticks");
        let c = &out.counts;
        let total = c.ok + c.errors();
        assert_eq!(total, TICKS);
        assert_eq!(c.model + c.non_finite_command, 0, "{name}: {out:?}");
        if let Some(faulty) = TICKS.checked_div(faults) {
            // Every fault kind occurred, and only the faulty ticks failed (the singular arm
            // too, unless the damped step takes it).
            assert!(c.non_finite > 0 && c.out_of_range > 0, "{name}: {out:?}");
            let failed = c.non_finite + c.out_of_range + c.near_singular;
            if let SingularityPolicy::Error = settings.singularity {
                assert!(c.near_singular > 0, "{name}: {out:?}");
                assert_eq!(failed, faulty, "{name}: {out:?}");
            } else {
                assert_eq!(c.near_singular, 0, "{name}: {out:?}");
                assert!(c.damped > 0, "{name}: {out:?}");
                assert!(failed < faulty, "{name}: {out:?}");
            }
        } else {
            assert_eq!(c.ok, TICKS, "{name}: {out:?}");
        }
        if name == "driver limit" {
            assert!(c.saturated > 0, "{name}: {out:?}");
        } else {
            // The loop tracks: the run exercised the controller, not a diverging plant.
            assert!(out.late_error < 0.01, "{name}: {out:?}");
        }
    }
}
