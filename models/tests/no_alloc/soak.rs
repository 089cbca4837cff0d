//! Hostile input: the integrator bound of the controller (`runtime/src/controller/mod.rs`, module
//! doc step 6) under absurd references, and a long soak of the closed loop.
//!
//! - `absurd_reference_stays_bounded_and_recovers` (fast, not ignored): 10^5 ticks of an
//!   absurd reference on a kinematic plant, then a sane one.
//! - `soak` (ignored; about 5 min in release on a 2-core machine):
//!   `cargo test --release -p flebot-models --test no_alloc -- --ignored --nocapture soak::`.
//!   At least 10^6 ticks and 10^4 s of the simulated arm (the plant with its default
//!   substeps) under random references in and out of the workspace, noise bursts, NaN/inf
//!   injections into measurements and references and sensor dropouts, with the checks listed
//!   at [`soak`].
//!
//! This file is long: one soak (faults of eight kinds against the closed loop for 10⁴ s): its
//! fault models and its tally belong together.

use std::hint::black_box;
use std::time::Instant;

use flebot_models::flebot2::Model as F2;
use flebot_runtime::controller::{
    Controller, Measurement, Reference, Settings, SettingsBuilder, SingularityPolicy,
};
use flebot_runtime::plant::{
    holding_voltage, static_equilibrium, Noise, Plant, PlantSettings, PlantState,
};
use flebot_runtime::ArmModel;
use nalgebra::{SMatrix, SVector};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

use crate::common;
use crate::trials;
use common::count_allocs;

type V3 = SVector<f64, 3>;
type V4 = SVector<f64, 4>;

/// Trial 1's start point (section 6 of the paper), m: the home of every segment.
fn home() -> V3 {
    trials::start_tip()
}

fn omega() -> V3 {
    V3::from(F2::DRIVERS.expect("flebot2 has drivers").omega)
}

/// The voltage `|Ω J_θ⁻¹ K_I z|_∞` that `z` stands for at `(θ, e)`, computed here from the
/// model (independently of the controller).
fn z_voltage(s: &Settings<3, 4>, theta: &V3, e: &V4, z: &V3) -> f64 {
    let (mut jt, mut je) = (SMatrix::<f64, 3, 3>::zeros(), SMatrix::<f64, 3, 4>::zeros());
    F2::default().jacobians(theta, e, &mut jt, &mut je);
    let y = s.ki * z;
    let sigma = jt.try_inverse().map_or(0.0, |ji| 1.0 / ji.norm());
    let q = match (jt.try_inverse(), s.singularity) {
        (Some(ji), _) if sigma >= s.singularity_threshold => ji * y,
        // The damped least-squares step, J_θᵀ (J_θ J_θᵀ + λ² I)⁻¹ y.
        (_, SingularityPolicy::DampedLeastSquares { damping }) => {
            let a = jt * jt.transpose() + SMatrix::<f64, 3, 3>::identity() * (damping * damping);
            jt.transpose() * (a.try_inverse().expect("damped") * y)
        }
        _ => panic!("singular J_theta"),
    };
    omega().component_mul(&q).amax()
}

/// 10^5 ticks of an absurd reference, a target 10^6 m away whose feed-forward cancels its
/// error (`ṗ_d = −K_P (p_d − p)`: the law sees small, unsaturated commands while z integrates
/// 10^6 m per second), then the home reference. On a kinematic plant (ideal velocity servos,
/// `θ̇ = Ω⁻¹ V_ref`, eq (12), the deflections at their gravity sag). Before the integrator
/// bound, z wound up to about 7.8e3 m·s in one tick, the drivers then stayed saturated, where
/// z is frozen, for ever, and the arm never came back.
#[test]
fn absurd_reference_stays_bounded_and_recovers() {
    // The damped least-squares step at singular configurations: the arm runs into them
    // under the fault, and this plant has no gravity to take it out again.
    let s = soak_settings();
    // The documented default: half the spec's 10 V driver limit.
    let limit = 0.5 * F2::VOLTAGE_LIMIT.unwrap();
    assert_eq!(s.integrator_limit, limit);
    let mut c = Controller::<F2, 3, 4>::new(s);
    let st = static_equilibrium(&F2::default(), &home(), &trials::start_guess()).unwrap();
    let v_hold = holding_voltage(&F2::default(), &st.theta, &st.e).unwrap();
    c.hold_at(&st.theta, &st.e, &v_hold).unwrap();
    let ts = s.ts;
    let om = omega();
    let mut theta = st.theta;
    let mut theta_dot = V3::zeros();
    let sane = Reference {
        p: home(),
        p_dot: V3::zeros(),
        p_ddot: V3::zeros(),
    };
    const FAULT: usize = 100_000;
    const AFTER: usize = 20 * 128; // 20 s
    let (mut worst, mut recovered_at, mut errors) = (0.0f64, None, 0usize);
    for k in 0..FAULT + AFTER {
        let mut e = V4::zeros();
        F2::default()
            .e_bar_gravity(&theta, &mut e)
            .expect("regular");
        let m = Measurement {
            theta,
            e,
            theta_dot,
        };
        let mut p = V3::zeros();
        F2::default().tip_position(&theta, &e, &mut p);
        let r = if k < FAULT {
            let p_d = V3::new(1e6, -1e6, 1e6);
            Reference {
                p: p_d,
                p_dot: -(s.kp * (p_d - p)),
                p_ddot: V3::zeros(),
            }
        } else {
            sane
        };
        let ok = match c.tick(&m, &r) {
            Ok(cmd) => {
                assert!(cmd.v_ref.iter().all(|x| x.is_finite()), "tick {k}");
                theta_dot = cmd.v_ref.component_div(&om);
                true
            }
            Err(_) => {
                errors += 1;
                theta_dot = V3::zeros();
                false
            }
        };
        let st = c.state();
        assert!(
            st.z.iter().chain(st.chi1.iter()).all(|x| x.is_finite()),
            "tick {k}: {st:?}"
        );
        if ok {
            // At the configuration of the tick that set it (a failed tick leaves the state).
            let v = z_voltage(&s, &theta, &e, &st.z);
            worst = worst.max(v / limit);
            assert!(
                v <= limit * (1.0 + 1e-9),
                "tick {k}: z stands for {v} V > {limit} V"
            );
        }
        theta += theta_dot * ts;
        if k >= FAULT && recovered_at.is_none() {
            F2::default().tip_position(&theta, &e, &mut p);
            if (home() - p).norm() < 1e-3 {
                recovered_at = Some((k - FAULT) as f64 * ts);
            }
        }
    }
    let mut p = V3::zeros();
    let mut e = V4::zeros();
    F2::default().e_bar_gravity(&theta, &mut e).unwrap();
    F2::default().tip_position(&theta, &e, &mut p);
    println!(
        "[absurd reference] worst |V_z| / L = {worst:.3}, {errors} tick errors, back within 1 mm after {recovered_at:?} s, final error {:.2e} m",
        (home() - p).norm()
    );
    let t = recovered_at.expect("the arm never came back within 1 mm of the sane reference");
    assert!(t < 15.0, "{t} s");
    assert!((home() - p).norm() < 1e-3);
}

// ---------------------------------------------------------------------------------------------
// The soak
// ---------------------------------------------------------------------------------------------

/// Segments of the soak, each from the home equilibrium with a fresh plant and controller.
const SEGMENTS: usize = 13;
/// Ticks per segment: 13 × 100 000 = 1.3e6 ticks = 10 156 s at Ts = 7.8125 ms.
const SEGMENT_TICKS: usize = 100_000;
/// The tip must be back within this of a sane reference …, m
const RECOVERY_BAND: f64 = 5e-3;
/// … within this long after the fault ends, s.
const RECOVERY_TIME: f64 = 20.0;
/// The plant's default sensor noise (as `flebot simulate --noise`).
const NOISE: Noise = Noise {
    theta: 3e-5,
    e: 2e-5,
    theta_dot: 5e-3,
};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Fault {
    /// p_d with components of ±1e300 .. ±1e308 m.
    AbsurdReference,
    /// A target 1.1 to 3 m from the shoulder (the arm reaches 0.94 m).
    OutOfReach,
    /// A far target whose feed-forward cancels its error.
    CancellingFeedForward,
    /// NaN or ±inf in a random measurement channel, on about half the ticks.
    NonFiniteMeasurement,
    /// NaN or ±inf in a random reference channel, on about half the ticks.
    NonFiniteReference,
    /// The sensors freeze at their last reading.
    FrozenSensors,
    /// The sensors read zero.
    ZeroSensors,
    /// Sensor noise 100 times the default.
    NoiseBurst,
}

const FAULTS: [Fault; 8] = [
    Fault::AbsurdReference,
    Fault::OutOfReach,
    Fault::CancellingFeedForward,
    Fault::NonFiniteMeasurement,
    Fault::NonFiniteReference,
    Fault::FrozenSensors,
    Fault::ZeroSensors,
    Fault::NoiseBurst,
];

#[derive(Clone, Copy, Debug, Default)]
struct Tally {
    ticks: usize,
    sim_s: f64,
    counts: common::TickCounts,
    faults: [usize; 8],
    /// Faults after which the tip came back within the band in time.
    recovered: usize,
    /// Faults after which it did not (each one a failure).
    not_recovered: usize,
    /// Longest recovery, s.
    worst_recovery: f64,
    /// Plant failures (a step that failed: a non-finite state): each one a failure.
    plant_failures: usize,
    /// Ticks with a deflection beyond the controller's `max_deflection` (0.1 m; the
    /// controller refuses such a measurement, `OutOfRange`, and the drivers get 0 V) during
    /// a fault or the recovery from it (the hostile reference or the blind controller drove
    /// the arm there: counted, not a failure) …
    excursions_fault: usize,
    /// … and in normal operation, after a recovery (each one a failure).
    excursions_sane: usize,
    /// Largest |e|_∞ over the run, m.
    max_e: f64,
    /// Ok commands that were not finite (each one a failure).
    bad_commands: usize,
    /// Ticks after which z or χ1 was not finite or beyond the bound (each one a failure).
    bad_states: usize,
    /// Largest |V_z| / L and |V_χ| / L over the run.
    worst_z: f64,
    worst_chi: f64,
    /// Largest |z|_∞ and |χ1|_∞, m·s.
    max_z: f64,
    max_chi: f64,
    first_failure: Option<(usize, usize, &'static str)>,
}

impl Tally {
    fn fail(&mut self, seg: usize, k: usize, what: &'static str) {
        if self.first_failure.is_none() {
            self.first_failure = Some((seg, k, what));
        }
    }
    fn add(&mut self, o: &Tally) {
        macro_rules! sum { ($($f:ident),*) => { $( self.$f += o.$f; )* } }
        sum!(
            ticks,
            sim_s,
            recovered,
            not_recovered,
            plant_failures,
            excursions_fault,
            excursions_sane,
            bad_commands,
            bad_states
        );
        self.counts.add(&o.counts);
        for i in 0..8 {
            self.faults[i] += o.faults[i];
        }
        self.worst_recovery = self.worst_recovery.max(o.worst_recovery);
        self.worst_z = self.worst_z.max(o.worst_z);
        self.worst_chi = self.worst_chi.max(o.worst_chi);
        self.max_z = self.max_z.max(o.max_z);
        self.max_chi = self.max_chi.max(o.max_chi);
        self.max_e = self.max_e.max(o.max_e);
        if self.first_failure.is_none() {
            self.first_failure = o.first_failure;
        }
    }
}

/// The quintic rest-to-rest move from `a` to `b` over `dur` s, at `t` s into it.
fn quintic(a: &V3, b: &V3, t: f64, dur: f64) -> Reference<3> {
    let u = (t / dur).clamp(0.0, 1.0);
    let (s, sd, sdd) = if t >= dur {
        (1.0, 0.0, 0.0)
    } else {
        (
            10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5),
            (30.0 * u * u - 60.0 * u.powi(3) + 30.0 * u.powi(4)) / dur,
            (60.0 * u - 180.0 * u * u + 120.0 * u.powi(3)) / (dur * dur),
        )
    };
    let d = b - a;
    Reference {
        p: a + d * s,
        p_dot: d * sd,
        p_ddot: d * sdd,
    }
}

fn sym(rng: &mut SmallRng) -> f64 {
    2.0 * rng.random::<f64>() - 1.0
}

fn non_finite(rng: &mut SmallRng) -> f64 {
    match rng.random_range(0..3u32) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        _ => f64::NEG_INFINITY,
    }
}

/// What a segment is doing.
#[derive(Clone, Copy, Debug)]
enum Phase {
    /// A sane move to `to` (quintic over `dur`, then held until `end`).
    Move {
        from: V3,
        to: V3,
        t0: f64,
        dur: f64,
        end: f64,
    },
    /// A fault until `end`.
    Fault {
        kind: Fault,
        end: f64,
        target: V3,
        frozen: Measurement<3, 4>,
    },
    /// After a fault that ended at `since`: a sane move back from where the tip was then,
    /// `from`, to `at` (quintic over `dur`, then held), as any supervisor would command it
    /// (a step back to `at` would saturate the drivers, and a saturated command leaves the
    /// vibrations undamped: that is the reference's fault, not the controller's).
    Recover {
        from: V3,
        at: V3,
        since: f64,
        dur: f64,
    },
}

fn soak_settings() -> Settings<3, 4> {
    SettingsBuilder::<F2, 3, 4>::default()
        .singularity_policy(SingularityPolicy::DampedLeastSquares { damping: 0.02 })
        .build()
        .unwrap()
}

/// The phase after this tick's check: a new sane move or a fault when a move ends, the
/// recovery when a fault ends, the end of a recovery (counted) when the tip is back.
#[allow(clippy::too_many_arguments)]
fn next_phase(
    phase: &mut Phase,
    rng: &mut SmallRng,
    out: &mut Tally,
    (seg, k, t): (usize, usize, f64),
    tip: V3,
    rate: f64,
    last_m: Measurement<3, 4>,
) {
    match *phase {
        Phase::Move { to, end, .. } if t >= end => {
            // A fault one time in two, else another sane move.
            if rng.random::<f64>() < 0.5 {
                let kind = FAULTS[rng.random_range(0..8usize)];
                // Reference faults that drive the arm hard last 0.05 .. 0.5 s, sensor
                // faults 0.05 .. 2 s.
                let longest = match kind {
                    Fault::AbsurdReference | Fault::OutOfReach | Fault::CancellingFeedForward => {
                        0.5
                    }
                    _ => 2.0,
                };
                let dur = 0.05 + (longest - 0.05) * rng.random::<f64>();
                let dir = V3::new(sym(rng), sym(rng), sym(rng));
                let dir = if dir.norm() > 1e-3 {
                    dir.normalize()
                } else {
                    V3::x()
                };
                let target = dir * (1.1 + 1.9 * rng.random::<f64>());
                out.faults[FAULTS.iter().position(|f| *f == kind).unwrap()] += 1;
                let _ = to;
                *phase = Phase::Fault {
                    kind,
                    end: t + dur,
                    target,
                    frozen: last_m,
                };
            } else {
                let to = home() + V3::new(0.08 * sym(rng), 0.08 * sym(rng), 0.08 * sym(rng));
                let dur = 1.5 + 2.5 * rng.random::<f64>();
                *phase = Phase::Move {
                    from: to_of(phase),
                    to,
                    t0: t,
                    dur,
                    end: t + dur + 1.0 + 2.0 * rng.random::<f64>(),
                };
            }
        }
        Phase::Fault { end, .. } if t >= end => {
            // The sane reference: back to the home point, at rest.
            *phase = recover_from(tip, t);
        }
        Phase::Recover { at, since, .. } => {
            if (at - tip).norm() < RECOVERY_BAND && rate < 0.05 {
                out.recovered += 1;
                out.worst_recovery = out.worst_recovery.max(t - since);
                *phase = Phase::Move {
                    from: at,
                    to: at,
                    t0: t,
                    dur: 1.0,
                    end: t + 1.0,
                };
            } else if t - since > RECOVERY_TIME {
                out.not_recovered += 1;
                out.worst_recovery = out.worst_recovery.max(t - since);
                out.fail(seg, k, "no recovery");
                *phase = Phase::Move {
                    from: at,
                    to: at,
                    t0: t,
                    dur: 1.0,
                    end: t + 1.0,
                };
            }
        }
        _ => {}
    }
}

/// This tick's measurement and reference: the plant's and the phase's, or the fault's.
fn tick_inputs(
    phase: &Phase,
    rng: &mut SmallRng,
    mut m: Measurement<3, 4>,
    t: f64,
    tip: V3,
    kp: &SMatrix<f64, 3, 3>,
) -> (Measurement<3, 4>, Reference<3>) {
    let mut r;
    match *phase {
        Phase::Move {
            from, to, t0, dur, ..
        } => r = quintic(&from, &to, t - t0, dur),
        Phase::Recover {
            from,
            at,
            since,
            dur,
        } => r = quintic(&from, &at, t - since, dur),
        Phase::Fault {
            kind,
            target,
            frozen,
            ..
        } => {
            r = Reference {
                p: home(),
                p_dot: V3::zeros(),
                p_ddot: V3::zeros(),
            };
            match kind {
                Fault::AbsurdReference => {
                    for x in r.p.iter_mut() {
                        *x = sym(rng).signum() * 10f64.powf(300.0 + 8.0 * rng.random::<f64>());
                    }
                }
                Fault::OutOfReach => r.p = target,
                Fault::CancellingFeedForward => {
                    r.p = target * 1e6;
                    r.p_dot = -(kp * (r.p - tip));
                }
                Fault::NonFiniteMeasurement => {
                    if rng.random::<f64>() < 0.5 {
                        let x = non_finite(rng);
                        match rng.random_range(0..3u32) {
                            0 => m.theta[rng.random_range(0..3usize)] = x,
                            1 => m.e[rng.random_range(0..4usize)] = x,
                            _ => m.theta_dot[rng.random_range(0..3usize)] = x,
                        }
                    }
                }
                Fault::NonFiniteReference => {
                    if rng.random::<f64>() < 0.5 {
                        let x = non_finite(rng);
                        let i = rng.random_range(0..3usize);
                        match rng.random_range(0..3u32) {
                            0 => r.p[i] = x,
                            1 => r.p_dot[i] = x,
                            _ => r.p_ddot[i] = x,
                        }
                    }
                }
                Fault::FrozenSensors => m = frozen,
                Fault::ZeroSensors => {
                    m = Measurement {
                        theta: V3::zeros(),
                        e: V4::zeros(),
                        theta_dot: V3::zeros(),
                    }
                }
                Fault::NoiseBurst => {
                    m.theta.iter_mut().for_each(|x| {
                        *x += 100.0 * NOISE.theta * rng.sample::<f64, _>(StandardNormal)
                    });
                    m.e.iter_mut()
                        .for_each(|x| *x += 100.0 * NOISE.e * rng.sample::<f64, _>(StandardNormal));
                    m.theta_dot.iter_mut().for_each(|x| {
                        *x += 100.0 * NOISE.theta_dot * rng.sample::<f64, _>(StandardNormal)
                    });
                }
            }
        }
    }
    (m, r)
}

/// The tick (on an error the drivers get 0 V: they stop the joints), tallied, and the
/// integrators checked: finite and within the bound after every tick. Returns the voltages.
fn tick_and_check(
    ctl: &mut Controller<F2, 3, 4>,
    m: &Measurement<3, 4>,
    r: &Reference<3>,
    out: &mut Tally,
    (seg, k): (usize, usize),
) -> V3 {
    let limit = ctl.settings().integrator_limit;
    let result = black_box(ctl.tick(black_box(m), black_box(r)));
    out.counts.record(&result);
    let v = match result {
        Ok(cmd) => {
            if !cmd
                .v_ref
                .iter()
                .chain(cmd.v_refg.iter())
                .chain(cmd.v_reff.iter())
                .all(|x| x.is_finite())
            {
                out.bad_commands += 1;
                out.fail(seg, k, "non-finite Ok command");
                V3::zeros()
            } else {
                cmd.v_ref
            }
        }
        Err(_) => V3::zeros(),
    };
    // The integrators: finite and within the bound after every tick.
    let s = ctl.state();
    let [vz, vc] = ctl.integral_voltage();
    let finite = s.z.iter().chain(s.chi1.iter()).all(|x| x.is_finite());
    if !finite || !(vz <= limit * (1.0 + 1e-12)) || !(vc <= limit * (1.0 + 1e-12)) {
        out.bad_states += 1;
        out.fail(seg, k, "integrator not finite or beyond the bound");
    }
    out.worst_z = out.worst_z.max(vz / limit);
    out.worst_chi = out.worst_chi.max(vc / limit);
    out.max_z = out.max_z.max(s.z.amax());
    out.max_chi = out.max_chi.max(s.chi1.amax());
    v
}

/// One segment: `SEGMENT_TICKS` ticks of the controller closing the loop around the plant.
fn segment(seg: usize, settings: Settings<3, 4>, st0: PlantState<3, 4>, v_hold: V3) -> Tally {
    let mut out = Tally::default();
    let ts = settings.ts;
    let mut rng = SmallRng::seed_from_u64(0x50AC_0000 + seg as u64);
    let plant_settings = PlantSettings {
        noise: NOISE,
        seed: 1000 + seg as u64,
        ..PlantSettings::for_model::<F2, 3, 4>()
    };
    let mut plant = Plant::<F2, 3, 4>::new(st0, plant_settings).expect("plant");
    let mut ctl = Controller::<F2, 3, 4>::new(settings);
    ctl.hold_at(&st0.theta, &st0.e, &v_hold).expect("hold");
    let mut phase = Phase::Move {
        from: home(),
        to: home(),
        t0: 0.0,
        dur: 1.0,
        end: 2.0,
    };
    let mut last_m = plant.measure();
    for k in 0..SEGMENT_TICKS {
        let t = k as f64 * ts;
        let tip = plant.tip();
        next_phase(
            &mut phase,
            &mut rng,
            &mut out,
            (seg, k, t),
            tip,
            plant.state().theta_dot.amax(),
            last_m,
        );
        let (m, r) = tick_inputs(&phase, &mut rng, plant.measure(), t, tip, &settings.kp);
        last_m = m;
        let v = tick_and_check(&mut ctl, &m, &r, &mut out, (seg, k));
        // The plant.
        if plant.step(&v).is_err() {
            out.plant_failures += 1;
            out.fail(seg, k, "plant diverged");
            // Start again from home (counted as a failure above).
            plant.set_state(st0);
            ctl.hold_at(&st0.theta, &st0.e, &v_hold).expect("hold");
            phase = recover_from(home(), t);
        }
        let e_max = plant.state().e.amax();
        out.max_e = out.max_e.max(e_max);
        if e_max > settings.max_deflection {
            match phase {
                // The fault threw the arm there, or it is still ringing from it.
                Phase::Fault { .. } | Phase::Recover { .. } => out.excursions_fault += 1,
                Phase::Move { .. } => {
                    out.excursions_sane += 1;
                    out.fail(
                        seg,
                        k,
                        "deflection beyond max_deflection in normal operation",
                    );
                }
            }
        }
        out.ticks += 1;
    }
    out.sim_s = plant.time();
    out
}

/// How fast the supervisor brings the tip back after a fault, m/s.
const RECOVERY_SPEED: f64 = 0.1;

/// The recovery move after a fault ended at `t` with the tip at `tip`: a quintic back home
/// at about [`RECOVERY_SPEED`], 1 to 10 s long.
fn recover_from(tip: V3, t: f64) -> Phase {
    let from = if tip.iter().all(|x| x.is_finite()) {
        tip
    } else {
        home()
    };
    Phase::Recover {
        from,
        at: home(),
        since: t,
        dur: ((from - home()).norm() / RECOVERY_SPEED).clamp(1.0, 10.0),
    }
}

fn to_of(p: &Phase) -> V3 {
    match *p {
        Phase::Move { to, .. } => to,
        Phase::Recover { at, .. } => at,
        Phase::Fault { .. } => home(),
    }
}

/// The soak. Checks: no allocation during the ticks (and plant steps), no panic, every Ok
/// command finite, z and χ1 finite and within the bound after every tick
/// (`Controller::integral_voltage` ≤ `integrator_limit`), after every fault the tip back
/// within 5 mm of the home reference, at rest, within 20 s, and the plant never diverging
/// (a finite state, deflections within 0.1 m). The controller runs the spec's settings with
/// the damped least-squares step at singular configurations (σ̂ < 0.01 m/rad: the faults
/// throw the arm into them, where the `Error` policy would leave it, and the plant, stuck).
#[test]
#[ignore = "soak: about 5 minutes in release; cargo test --release -p flebot-models --test no_alloc -- --ignored --nocapture soak::"]
fn soak() {
    let settings = soak_settings();
    let st0 = static_equilibrium(&F2::default(), &home(), &trials::start_guess()).unwrap();
    let v_hold = holding_voltage(&F2::default(), &st0.theta, &st0.e).unwrap();
    let mut total = Tally::default();
    let mut allocs = 0usize;
    let start = Instant::now();
    for seg in 0..SEGMENTS {
        let t0 = Instant::now();
        let (tally, n) = count_allocs(|| segment(seg, settings, st0, v_hold));
        println!(
            "[soak] segment {seg}: {} ticks, {:.0} s simulated, {:.1} s wall, {n} allocations, faults {:?}, recovered {} / not {}, worst recovery {:.2} s, plant failures {}, |e| excursions {} in faults / {} sane, worst |V_z|/L {:.3e}, |V_chi|/L {:.3e}, first failure {:?}",
            tally.ticks, tally.sim_s, t0.elapsed().as_secs_f64(), tally.faults, tally.recovered,
            tally.not_recovered, tally.worst_recovery, tally.plant_failures, tally.excursions_fault, tally.excursions_sane, tally.worst_z,
            tally.worst_chi, tally.first_failure
        );
        allocs += n;
        total.add(&tally);
    }
    let wall = start.elapsed().as_secs_f64();
    let t = &total;
    println!("[soak] {} ticks, {:.0} s simulated in {wall:.1} s wall: {:.0} ticks/s, {:.1} simulated s per wall s", t.ticks, t.sim_s, t.ticks as f64 / wall, t.sim_s / wall);
    println!(
        "[soak] faults injected: {} ({:?} by kind {:?})",
        t.faults.iter().sum::<usize>(),
        t.faults,
        FAULTS
    );
    println!(
        "[soak] ticks: {} ok ({} saturated, {} damped), errors: non-finite input {}, out of range {}, near singular {}, model {}, non-finite command {}",
        t.counts.ok, t.counts.saturated, t.counts.damped, t.counts.non_finite, t.counts.out_of_range, t.counts.near_singular, t.counts.model, t.counts.non_finite_command
    );
    println!(
        "[soak] recovered {} / not {}, worst recovery {:.2} s; plant failures {}; bad commands {}, bad integrator states {}",
        t.recovered, t.not_recovered, t.worst_recovery, t.plant_failures, t.bad_commands, t.bad_states
    );
    println!(
        "[soak] ticks with |e| > max_deflection: {} during faults and recoveries, {} in normal operation; max |e| {:.3} m",
        t.excursions_fault, t.excursions_sane, t.max_e
    );
    println!(
        "[soak] worst integrator voltage / bound ({} V): z {:.4e}, chi1 {:.4e}; max |z| {:.4} m·s, max |chi1| {:.3e} m·s; {allocs} allocations",
        settings.integrator_limit, t.worst_z, t.worst_chi, t.max_z, t.max_chi
    );
    assert_eq!(allocs, 0, "allocations during the ticks");
    assert!(
        t.ticks >= 1_000_000 && t.sim_s >= 1e4,
        "{} ticks, {} s",
        t.ticks,
        t.sim_s
    );
    assert_eq!(t.bad_commands, 0, "first failure {:?}", t.first_failure);
    assert_eq!(t.bad_states, 0, "first failure {:?}", t.first_failure);
    assert_eq!(t.plant_failures, 0, "first failure {:?}", t.first_failure);
    assert_eq!(t.not_recovered, 0, "first failure {:?}", t.first_failure);
    assert_eq!(t.excursions_sane, 0, "first failure {:?}", t.first_failure);
    assert!(t.faults.iter().all(|n| *n > 0), "{:?}", t.faults);
}
