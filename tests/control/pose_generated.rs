//! The generated pose tick (`PoseModel::pose_tick`, through `PoseController::tick`) against
//! the reference path (`PoseController::tick_reference`, the hand-written fixed-size law), on
//! the flexible UR5 (six joints, a square J; seven are past the size limit, so the Panda has
//! none), at random inputs about the demonstration's start
//! (±0.6 rad per joint, deflections up to 3 mm, joint rates up to 1 rad/s, the reference up
//! to 3 cm and 0.1 rad away and moving, random integrator states), three ticks per case so
//! that ē's rate and the blend's state carry over, under every setting the generated tick
//! reads: the spec's, the commanded slow acceleration, ē by gravity only, a catch-up blend,
//! a driver limit (saturation and conditional integration), a small integrator limit (the
//! bound scaling both integrators), and a random singularity threshold under both policies
//! (an error, or the damped step) about the cases' median σ̂, so that about half of them
//! fall below it and the fallback decides.
//!
//! Where the generated path decides, every output agrees to 1e-12 relative to the magnitude
//! of the terms it is summed from (for the vibration command, `Ω (|K1| |χ1| + |K2| (|e| + |ē|))`,
//! otherwise the output's own size); where it hands over
//! (σ̂ below the threshold, a failed pivot, a value not finite) `tick` equals `tick_reference`
//! exactly, errors included, at a case's first tick (later ticks carry the last generated
//! tick's state, equal to 1e-12: the same decision, the values to 1e-12). The generated path must decide at least 60 % of the cases of
//! every variant (20 % to 80 % with the threshold at the median), so that the test cannot
//! pass by always falling back.

use flebot_runtime::controller::{
    Ebar, PoseCommand, PoseController, PoseReference, PoseSettings, PoseState, SingularityPolicy,
    SlowAcceleration,
};
use flebot_runtime::{so3, Measurement, PoseModel};
use nalgebra::{Matrix3, SVector, Vector3};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};

const TOL: f64 = 1e-12;
const CASES: usize = 60;
const TICKS: usize = 3;

fn rel<const N: usize>(a: &SVector<f64, N>, b: &SVector<f64, N>, floor: f64) -> f64 {
    let s = a.amax().max(b.amax()).max(floor);
    if s == 0.0 {
        0.0
    } else {
        (a - b).amax() / s
    }
}

/// The setting variants, from the spec's.
fn variants<const NR: usize>(
    spec: PoseSettings<NR>,
    sigma_median: f64,
    rng: &mut SmallRng,
) -> Vec<(&'static str, PoseSettings<NR>)> {
    let mut v = vec![("spec", spec)];
    let mut s = spec;
    s.ebar = Ebar::Eq18(SlowAcceleration::Commanded);
    v.push(("commanded", s));
    s = spec;
    s.ebar = Ebar::Gravity;
    v.push(("gravity", s));
    s = spec;
    s.catch_up = 0.5;
    v.push(("catch-up", s));
    s = spec;
    s.voltage_limit = 3.0;
    s.integrator_limit = 1.0;
    v.push(("driver limit", s));
    s = spec;
    s.integrator_limit = 0.05;
    v.push(("integrator limit", s));
    s = spec;
    // About the median σ̂ of the cases: about half of them fall below it.
    s.singularity_threshold = sigma_median * rng.random_range(0.9..1.1);
    v.push(("threshold, error", s));
    s.singularity = SingularityPolicy::DampedLeastSquares { damping: 0.02 };
    v.push(("threshold, damped", s));
    if NR > 6 {
        s = spec;
        s.weights = SVector::from_fn(|_, _| rng.random_range(0.5..2.0));
        v.push(("weights", s));
    }
    v
}

/// One random case: a measurement, a reference, a state.
fn case<A: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    theta0: &SVector<f64, NR>,
    rng: &mut SmallRng,
) -> (Measurement<NR, NF>, PoseReference, PoseState<NF>) {
    let theta = theta0 + SVector::from_fn(|_, _| rng.random_range(-0.6..0.6));
    let e = SVector::from_fn(|_, _| rng.random_range(-3e-3..3e-3));
    let theta_dot = SVector::from_fn(|_, _| rng.random_range(-1.0..1.0));
    let (mut p, mut r) = (SVector::<f64, 3>::zeros(), Matrix3::zeros());
    model.tip_frame(&theta, &e, &mut p, &mut r);
    let v3 = |rng: &mut SmallRng, a: f64| Vector3::from_fn(|_, _| rng.random_range(-a..a));
    let reference = PoseReference {
        p: p + v3(rng, 0.03),
        p_dot: v3(rng, 0.2),
        p_ddot: v3(rng, 1.0),
        r: so3::exp(&v3(rng, 0.1)) * r,
        omega: v3(rng, 0.5),
        alpha: v3(rng, 2.0),
    };
    let state = PoseState {
        z: SVector::from_fn(|_, _| rng.random_range(-0.01..0.01)),
        chi1: SVector::from_fn(|_, _| rng.random_range(-1e-5..1e-5)),
    };
    let m = Measurement {
        theta,
        e,
        theta_dot,
    };
    (m, reference, state)
}

/// The worst relative difference of two commands that both decided, with the vibration
/// command's scale `v_scale`.
fn command_difference<const NR: usize>(
    a: &PoseCommand<NR>,
    b: &PoseCommand<NR>,
    v_scale: f64,
) -> f64 {
    assert_eq!(a.saturated, b.saturated);
    assert_eq!(a.damped, b.damped);
    let g = rel(&a.v_refg, &b.v_refg, 0.0);
    let f = rel(&a.v_reff, &b.v_reff, v_scale);
    let v = rel(&a.v_ref, &b.v_ref, a.v_refg.amax() + v_scale);
    let e = rel(&a.error, &b.error, 0.0);
    let s = rel(
        &SVector::<f64, 1>::new(a.sigma),
        &SVector::<f64, 1>::new(b.sigma),
        0.0,
    );
    g.max(f).max(v).max(e).max(s)
}

/// Every variant over `CASES` cases of `TICKS` ticks: the worst difference where the
/// generated path decided, and the share of ticks it decided per variant.
fn compare<A: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    name: &str,
    theta0: [f64; NR],
    spec: PoseSettings<NR>,
    seed: u64,
) {
    let model = A::default();
    let theta0 = SVector::from(theta0);
    let mut rng = SmallRng::seed_from_u64(seed);
    let median = sigma_median::<A, NR, NF>(&model, &theta0, spec, seed);
    for (variant, s) in variants(spec, median, &mut rng) {
        let (mut worst, mut decided, mut ticks) = (0.0f64, 0usize, 0usize);
        for _ in 0..CASES {
            let (mut m, mut r, state) = case::<A, NR, NF>(&model, &theta0, &mut rng);
            let mut gen = PoseController::<A, NR, NF>::new(s).expect("controller");
            assert!(gen.has_generated(), "{name}: a generated pose tick");
            gen.set_state(state);
            let mut refc = gen.clone();
            for k in 0..TICKS {
                ticks += 1;
                let took = gen.clone().tick_generated(&m, &r).ok().flatten().is_some();
                decided += took as usize;
                let (cg, cr) = (gen.tick(&m, &r), refc.tick_reference(&m, &r));
                match (&cg, &cr) {
                    // Where the generated path hands over at a case's first tick (the two
                    // controllers' states equal), `tick` is `tick_reference` to the bit.
                    _ if !took && k == 0 => {
                        assert_eq!(cg, cr, "{name}, {variant}: tick and tick_reference");
                        assert_eq!(gen.state(), refc.state(), "{name}, {variant}");
                        assert_eq!(gen.e_bar(), refc.e_bar(), "{name}, {variant}");
                    }
                    (Ok(a), Ok(b)) => {
                        let v_scale = vibration_scale(&model, &s, &m, &refc);
                        worst = worst.max(command_difference(a, b, v_scale));
                        let (zg, zr) = (gen.state(), refc.state());
                        worst = worst.max(rel(&zg.z, &zr.z, 0.0));
                        worst = worst.max(rel(&zg.chi1, &zr.chi1, 0.0));
                        worst = worst.max(rel(gen.e_bar(), refc.e_bar(), 0.0));
                        let iv =
                            |c: &PoseController<A, NR, NF>| SVector::from(c.integral_voltage());
                        worst = worst.max(rel(&iv(&gen), &iv(&refc), 0.0));
                    }
                    (Err(a), Err(b)) => assert_eq!(
                        std::mem::discriminant(a),
                        std::mem::discriminant(b),
                        "{name}, {variant}: {a} and {b}"
                    ),
                    _ => panic!("{name}, {variant}: {cg:?} and {cr:?}"),
                }
                // The next tick: the arm a step on, the reference too.
                m.theta += m.theta_dot * s.ts;
                r.p += r.p_dot * s.ts;
                r.r = so3::exp(&(r.omega * s.ts)) * r.r;
            }
        }
        let share = decided as f64 / ticks as f64;
        eprintln!("{name}, {variant}: generated decided {decided}/{ticks}, worst {worst:.1e}");
        assert!(worst < TOL, "{name}, {variant}: {worst:e}");
        if variant.starts_with("threshold") {
            // Both paths decide a good share: the fallback is exercised.
            assert!(
                (0.2..=0.8).contains(&share),
                "{name}, {variant}: generated decided {share}"
            );
        } else {
            assert!(share >= 0.6, "{name}, {variant}: generated decided {share}");
        }
    }
}

/// The median σ̂ of the cases' first ticks under `spec` (the reference path's).
fn sigma_median<A: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    theta0: &SVector<f64, NR>,
    spec: PoseSettings<NR>,
    seed: u64,
) -> f64 {
    let mut rng = SmallRng::seed_from_u64(seed ^ 0x5161);
    let mut sig: Vec<f64> = (0..CASES)
        .filter_map(|_| {
            let (m, r, _) = case::<A, NR, NF>(model, theta0, &mut rng);
            let mut c = PoseController::<A, NR, NF>::new(spec).ok()?;
            c.tick_reference(&m, &r).ok().map(|c| c.sigma)
        })
        .collect();
    sig.sort_by(f64::total_cmp);
    sig[sig.len() / 2]
}

/// `Ω (|K1| |χ1| + |K2| (|e| + |ē|))` of a tick: the magnitude of the terms the vibration
/// command is summed from (the gains of the controller's own design at this tick).
fn vibration_scale<A: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    s: &PoseSettings<NR>,
    m: &Measurement<NR, NF>,
    c: &PoseController<A, NR, NF>,
) -> f64 {
    let t = flebot_runtime::controller::pose::PoseTerms::at(model, m);
    let Ok(z) = flebot_runtime::fast::zoh(&t.m22_0, &t.k22_0, &t.m21_0, s.ts) else {
        return 0.0;
    };
    let Ok(g) = flebot_runtime::fast::design(&z, s.radius, &s.omega) else {
        return 0.0;
    };
    let k = |x: &nalgebra::SMatrix<f64, NR, NF>| x.abs().row_sum().amax();
    s.omega.amax() * (k(&g.k1) * c.state().chi1.amax() + k(&g.k2) * (m.e.amax() + c.e_bar().amax()))
}

#[test]
fn ur5_flex_generated_pose_tick_equals_the_reference_path() {
    type U = flebot_models::ur5_flex::Model;
    let s = PoseSettings::spec::<U, 2>().unwrap();
    compare::<U, 6, 2>("ur5_flex", [0.3, -1.1, 1.5, -1.8, -1.4, 0.5], s, 0x26A);
}

/// Seven joints are past the generated tick's size limit (`MAX_POSE_TICK_JOINTS`, six;
/// docs/DESIGN.md 3e): the Panda's module has none, and its ticks are the reference path's.
#[test]
fn panda_flex_has_no_generated_pose_tick() {
    type P = flebot_models::panda_flex::Model;
    let s = PoseSettings::spec::<P, 2>().unwrap();
    let ctl = PoseController::<P, 7, 2>::new(s).unwrap();
    assert!(!ctl.has_generated());
}

/// The orientation error at the identity (the reference at the tip's own rotation), near a
/// half turn, and hostile magnitudes (a reference or an integrator state at 1e300):
/// `tick` and `tick_reference` decide the same, to 1e-12 where both give a command, the same
/// error otherwise.
#[test]
fn ur5_flex_generated_pose_tick_at_the_identity_a_half_turn_and_hostile_magnitudes() {
    type U = flebot_models::ur5_flex::Model;
    let model = U::default();
    let s = PoseSettings::spec::<U, 2>().unwrap();
    let theta0 = SVector::from([0.3, -1.1, 1.5, -1.8, -1.4, 0.5]);
    let mut rng = SmallRng::seed_from_u64(0x26C);
    let (mut generated, mut worst) = (0, 0.0f64);
    for k in 0..40 {
        let (m, mut r, mut state) = case::<U, 6, 2>(&model, &theta0, &mut rng);
        let (mut p, mut rot) = (SVector::<f64, 3>::zeros(), Matrix3::zeros());
        model.tip_frame(&m.theta, &m.e, &mut p, &mut rot);
        let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
        match k % 5 {
            0 => r.r = rot,
            1 => r.r = so3::exp(&(axis * (std::f64::consts::PI - 1e-7))) * rot,
            2 => r.r = so3::exp(&(axis * std::f64::consts::PI)) * rot,
            3 => r.p[0] = 1e300,
            _ => state.z[4] = 1e300,
        }
        let mut gen = PoseController::<U, 6, 2>::new(s).unwrap();
        gen.set_state(state);
        let mut refc = gen.clone();
        let took = gen.clone().tick_generated(&m, &r).ok().flatten().is_some();
        generated += took as usize;
        match (gen.tick(&m, &r), refc.tick_reference(&m, &r)) {
            (Ok(a), Ok(b)) => {
                let v_scale = vibration_scale(&model, &s, &m, &refc);
                worst = worst.max(command_difference(&a, &b, v_scale));
                worst = worst.max(rel(&gen.state().z, &refc.state().z, 0.0));
            }
            (a, b) => assert_eq!(a, b, "case {k}"),
        }
    }
    eprintln!("ur5_flex, identity / half turn / hostile: generated decided {generated}/40, worst {worst:.1e}");
    assert!(worst < TOL, "{worst:e}");
    // The identity and the half turns are the generated path's (24 of the 40 cases).
    assert!(generated >= 24, "{generated}");
}
