//! The generated tick (`ControlModel::control_tick`, through `Controller::tick`) against the
//! hand-written reference tick (`Controller::tick_reference`, nalgebra on the generated model
//! terms), to 1e-12 relative (to the magnitude of the terms each quantity is summed from, see
//! `Scales`; the worst is about 1e-15), over the working region and every setting: the defaults, the
//! commanded slow acceleration, ē by gravity only, the paper's gain law, overridden Ts and
//! poles, a driver limit (saturation and conditional integration), the damped least-squares
//! policy with a random singularity threshold, the vibration law off, and a small integrator
//! limit (the bound scaling both integrators), and K_P, K_I with off-diagonal entries. Where
//! the generated path hands over to the
//! reference (below the singularity threshold, a failed pivot, a non-finite value), `tick`
//! must still equal `tick_reference` exactly; the generated path must decide at least 80 % of
//! the cases of every fixed variant (60 % of the random settings, whose singularity
//! thresholds reach 0.2 m/rad), so that this test cannot pass by always falling back. Then
//! settings changed after `build`, and hostile magnitudes (the same decisions, values to 1e-9).
//!
//! (`tests/control/controller_tick.rs` checks `tick` against a third implementation on `DMatrix`es
//! written from the paper's equations.)
//!
//! This file is long: one property (the generated tick equals the hand-written one) over every
//! setting, with the scales and tallies it shares; a file per setting would repeat them.

use crate::ctl;

use std::cell::Cell;

use ctl::{check, Arm, Inputs, Region, Worst};
use flebot_models::{flebot2, planar2};
use flebot_runtime::controller::{
    eq46_coefficients, Command, Controller, Ebar, GainLaw, Law, PaperLaw, Settings,
    SettingsBuilder, SingularityPolicy, SlowAcceleration,
};
use flebot_runtime::ControlModel;
use nalgebra::{Const, DimMin, SMatrix, SVector};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

const TOL: f64 = 1e-12;

/// Normwise relative difference of two vectors: |a − b|∞ / max(|a|∞, |b|∞) (0 when both are 0).
fn rel<const N: usize>(a: &SVector<f64, N>, b: &SVector<f64, N>) -> f64 {
    let s = a.amax().max(b.amax());
    if s == 0.0 {
        0.0
    } else {
        (a - b).amax() / s
    }
}

fn rel1(a: f64, b: f64) -> f64 {
    rel(&SVector::<f64, 1>::new(a), &SVector::<f64, 1>::new(b))
}

#[derive(Default)]
struct Tally {
    cases: Cell<usize>,
    generated: Cell<usize>,
}

fn compare<A, const NR: usize, const NF: usize>(
    settings: Settings<NR, NF>,
    x: &Inputs,
    w: &Worst,
    tag: &str,
    tally: &Tally,
) -> Result<(), TestCaseError>
where
    A: ControlModel<NR, NF>,
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    let (m, r) = (x.measurement::<NR, NF>(), x.reference::<NR>());
    let mut reference = Controller::<A, NR, NF>::new(settings);
    reference.set_state(x.state());
    let mut generated = reference.clone();
    let mut fallback = reference.clone();
    let want = reference.tick_reference(&m, &r);
    let got = fallback.tick(&m, &r);
    tally.cases.set(tally.cases.get() + 1);
    let gen = generated
        .tick_generated(&m, &r)
        .map_err(|e| TestCaseError::fail(format!("{tag}: input check failed: {e}")))?;
    let Some(cmd) = gen else {
        // The reference decides: `tick` is the reference, exactly.
        prop_assert_eq!(got, want, "{}: fallback differs from the reference", tag);
        prop_assert_eq!(fallback.state(), reference.state());
        return Ok(());
    };
    tally.generated.set(tally.generated.get() + 1);
    prop_assert_eq!(
        got,
        Ok(cmd),
        "{}: tick differs from its generated path",
        tag
    );
    let want: Command<NR> = match want {
        Ok(c) => c,
        Err(e) => {
            return Err(TestCaseError::fail(format!(
                "{tag}: generated tick gave {cmd:?} where the reference fails: {e}"
            )))
        }
    };
    prop_assert_eq!(cmd.saturated, want.saturated, "{}: saturated", tag);
    prop_assert_eq!(cmd.damped, want.damped, "{}: damped", tag);
    let (gs, rs) = (generated.state(), reference.state());
    let sc = Scales::of::<A, NR, NF>(&settings, &m, &r, &x.state(), reference.e_bar());
    let d = |a: &[f64], b: &[f64], scale: f64| {
        let diff = a
            .iter()
            .zip(b)
            .fold(0.0f64, |acc, (p, q)| acc.max((p - q).abs()));
        if diff == 0.0 {
            0.0
        } else {
            diff / scale
        }
    };
    let (vg, vr) = (generated.integral_voltage(), reference.integral_voltage());
    let errs = [
        (
            "v_ref",
            d(
                cmd.v_ref.as_slice(),
                want.v_ref.as_slice(),
                sc.v_refg.max(sc.v_reff),
            ),
        ),
        (
            "v_refg",
            d(cmd.v_refg.as_slice(), want.v_refg.as_slice(), sc.v_refg),
        ),
        (
            "v_reff",
            d(cmd.v_reff.as_slice(), want.v_reff.as_slice(), sc.v_reff),
        ),
        ("sigma", rel1(cmd.sigma, want.sigma)),
        ("z", d(gs.z.as_slice(), rs.z.as_slice(), sc.z)),
        ("chi1", d(gs.chi1.as_slice(), rs.chi1.as_slice(), sc.chi1)),
        (
            "e_bar",
            d(
                generated.e_bar().as_slice(),
                reference.e_bar().as_slice(),
                sc.e_bar,
            ),
        ),
        ("integral voltage z", d(&vg[..1], &vr[..1], sc.vz)),
        ("integral voltage chi1", d(&vg[1..], &vr[1..], sc.vchi)),
    ];
    for (what, e) in errs {
        w.record(&format!("{tag} {what}"), e);
        prop_assert!(e <= TOL, "{}: {} differs by {:.3e} relative", tag, what, e);
    }
    Ok(())
}

/// The scale of each compared quantity: the magnitude of the terms it is computed from, the
/// usual forward-error bound of a sum of products `|Σ a_i b_i|` ≤ `Σ |a_i| |b_i|` (an
/// evaluation in another order differs by a few ε times that, however much the terms cancel:
/// ē = −K22⁻¹(g2 + M21 θ̈̄ + h2) is a small difference of large terms when the arm accelerates,
/// and K1χ1 + K2χ2 when χ1 and χ2 nearly balance). Each scale is at least the quantity itself.
struct Scales {
    v_refg: f64,
    v_reff: f64,
    e_bar: f64,
    z: f64,
    chi1: f64,
    vz: f64,
    vchi: f64,
}

impl Scales {
    fn of<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
        s: &Settings<NR, NF>,
        m: &flebot_runtime::controller::Measurement<NR, NF>,
        r: &flebot_runtime::controller::Reference<NR>,
        st: &flebot_runtime::controller::State<NR, NF>,
        e_bar: &SVector<f64, NF>,
    ) -> Scales
    where
        Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
    {
        let model = A::default();
        let mut t = flebot_runtime::ControlTerms::<NR, NF>::default();
        if model
            .control_terms(&m.theta, &m.e, &m.theta_dot, &mut t)
            .is_err()
        {
            return Scales {
                v_refg: 1.0,
                v_reff: 1.0,
                e_bar: 1.0,
                z: 1.0,
                chi1: 1.0,
                vz: 1.0,
                vchi: 1.0,
            };
        }
        let jinv = abs_d(&t.j_theta.try_inverse().unwrap_or_else(SMatrix::zeros));
        let omega = nalgebra::DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(
            s.omega.as_slice(),
        ));
        let pinv = abs_d(&t.m21_pinv);
        let col = |v: &[f64]| nalgebra::DVector::from_iterator(v.len(), v.iter().map(|x| x.abs()));
        let err = col((r.p - t.p).as_slice());
        let (kp, ki) = (abs_d(&s.kp), abs_d(&s.ki));
        let u = col(r.p_dot.as_slice()) + &kp * &err + &ki * col(st.z.as_slice());
        let v_refg = (&omega * &jinv * u).amax();
        // ē's terms.
        let k22inv = abs_d(&t.k22_0.try_inverse().unwrap_or_else(SMatrix::zeros));
        let jtd = col((t.j_theta * m.theta_dot).as_slice());
        let accel = col(r.p_ddot.as_slice())
            + col(t.jdot_theta_dot.as_slice())
            + &kp * (col(r.p_dot.as_slice()) + jtd)
            + &ki * &err;
        let m21 = abs_d(&t.m21_0);
        let load = col(t.g2_0.as_slice()) + &m21 * (&jinv * accel) + col(t.h2_0.as_slice());
        let e_bar_s = (&k22inv * load).amax().max(e_bar.amax());
        let chi2 = m.e.amax() + e_bar_s;
        // K1 = diag(c1) M22 − κ K22, K2 = diag(c2) M22 (eq 46), with any gain law.
        let kappa = 1.0f64.max(1.0 / model.scale());
        let (m22, k22) = (abs_d(&t.m22_0), abs_d(&t.k22_0));
        let (mut c1, mut c2) = (
            nalgebra::DMatrix::zeros(NF, NF),
            nalgebra::DMatrix::zeros(NF, NF),
        );
        // The PI law alone has no poles: its vibration terms are 0.
        let poles = match s.law {
            Law::Paper(p) => p.poles,
            _ => [[1.0, 0.0]; NF],
        };
        for (i, pole) in poles.iter().enumerate() {
            let (a, b) = eq46_coefficients(*pole, s.ts);
            (c1[(i, i)], c2[(i, i)]) = (a.abs(), b.abs());
        }
        let k1 = &c1 * &m22 + &k22 * kappa;
        let k2 = &c2 * &m22;
        let chi1_new = st.chi1.amax() + s.ts * chi2;
        let ones = nalgebra::DVector::from_element(NF, 1.0);
        let p = &omega * &pinv;
        let v_reff = (&p * (&k1 * col(st.chi1.as_slice()) + &k2 * &ones * chi2)).amax();
        let vz = (&omega
            * &jinv
            * &ki
            * nalgebra::DVector::from_element(NR, st.z.amax() + s.ts * err.amax()))
        .amax();
        let vchi = (&p * &k1 * &ones * chi1_new).amax();
        let floor = |x: f64| if x > 0.0 { x } else { f64::MIN_POSITIVE };
        Scales {
            v_refg: floor(v_refg),
            v_reff: floor(v_reff),
            e_bar: floor(e_bar_s),
            z: floor(st.z.amax() + s.ts * err.amax()),
            chi1: floor(chi1_new),
            vz: floor(vz),
            vchi: floor(vchi),
        }
    }
}

/// |m| entrywise, on the heap.
fn abs_d<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> nalgebra::DMatrix<f64> {
    nalgebra::DMatrix::from_iterator(R, C, m.iter().map(|x| x.abs()))
}

/// Variant settings beyond the fixed ones.
#[derive(Clone, Debug)]
struct Variant {
    ts: f64,
    poles: Vec<(f64, f64)>,
    paper: bool,
    gravity: bool,
    commanded: bool,
    limit: Option<f64>,
    dls: Option<(f64, f64)>,
    vibration: bool,
    integrator_limit: Option<f64>,
    /// K_P, K_I with off-diagonal entries: diagonals in [2, 20], off-diagonals small enough
    /// for diagonal dominance (so positive definite), not symmetric in their draw order.
    gains: Option<(Vec<f64>, Vec<f64>)>,
}

fn variant(nf: usize) -> impl Strategy<Value = Variant> {
    (
        (
            0.002..0.02f64,
            proptest::collection::vec((-0.9..0.97f64, 0.0..1.0f64), nf),
            any::<bool>(),
            any::<bool>(),
            any::<bool>(),
        ),
        (
            proptest::option::of(0.05..20.0f64),
            proptest::option::of((0.005..0.05f64, 1e-4..0.2f64)),
            prop::bool::weighted(0.8),
            proptest::option::of(0.01..2.0f64),
            proptest::option::of((
                proptest::collection::vec(-1.0..1.0f64, 9),
                proptest::collection::vec(-1.0..1.0f64, 9),
            )),
        ),
    )
        .prop_map(
            |(
                (ts, poles, paper, gravity, commanded),
                (limit, dls, vibration, integrator_limit, gains),
            )| {
                Variant {
                    ts,
                    poles,
                    paper,
                    gravity,
                    commanded,
                    limit,
                    dls,
                    vibration,
                    integrator_limit,
                    gains,
                }
            },
        )
}

fn build<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    v: &Variant,
) -> Settings<NR, NF> {
    let mut pairs = [[0.0; 2]; NF];
    for (d, &(a, f)) in pairs.iter_mut().zip(&v.poles) {
        let bmax = (0.99f64 * 0.99 - a * a).max(0.0).sqrt();
        *d = [a, f * bmax];
    }
    let law = Law::Paper(PaperLaw {
        poles: pairs,
        gains: if v.paper {
            GainLaw::Paper
        } else {
            GainLaw::Physical
        },
        ebar: match (v.gravity, v.commanded) {
            (true, _) => Ebar::Gravity,
            (false, true) => Ebar::Eq18(SlowAcceleration::Commanded),
            (false, false) => Ebar::Eq18(SlowAcceleration::Desired),
        },
    });
    let mut b = SettingsBuilder::<A, NR, NF>::default()
        .ts(v.ts)
        .law(if v.vibration { law } else { Law::Pi });
    if let Some(l) = v.limit {
        b = b.voltage_limit(l);
    }
    if let Some((damping, threshold)) = v.dls {
        b = b
            .singularity_policy(SingularityPolicy::DampedLeastSquares { damping })
            .singularity_threshold(threshold);
    }
    if let Some(l) = v.integrator_limit {
        b = b.integrator_limit(l);
    }
    if let Some((a, c)) = &v.gains {
        let spd = |u: &[f64]| {
            SMatrix::<f64, NR, NR>::from_fn(|i, j| {
                let d = |k: usize| 11.0 + 9.0 * u[k * NR + k];
                if i == j {
                    d(i)
                } else {
                    let (lo, hi) = (i.min(j), i.max(j));
                    0.9 * d(lo).min(d(hi)) * u[lo * NR + hi] / NR as f64
                }
            })
        };
        b = b.kp(spd(a)).ki(spd(c));
    }
    b.build().expect("valid settings")
}

fn property<A, const NR: usize, const NF: usize>(arm: &'static Arm, region: &Region, name: &str)
where
    A: ControlModel<NR, NF>,
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    let fixed = |b: SettingsBuilder<A, NR, NF>| b.build().expect("valid settings");
    let variants: [(&str, Settings<NR, NF>); 5] = [
        ("default", fixed(SettingsBuilder::default())),
        (
            "commanded",
            fixed(SettingsBuilder::default().paper(|p| PaperLaw {
                ebar: Ebar::Eq18(SlowAcceleration::Commanded),
                ..p
            })),
        ),
        (
            "gravity e_bar",
            fixed(SettingsBuilder::default().paper(|p| PaperLaw {
                ebar: Ebar::Gravity,
                ..p
            })),
        ),
        (
            "paper gains",
            fixed(SettingsBuilder::default().paper(|p| PaperLaw {
                gains: GainLaw::Paper,
                ..p
            })),
        ),
        (
            "vibration off",
            fixed(SettingsBuilder::default().law(Law::Pi)),
        ),
    ];
    let tallies: Vec<Tally> = variants.iter().map(|_| Tally::default()).collect();
    check(name, ctl::inputs(arm, region), |w, x| {
        for ((tag, s), t) in variants.iter().zip(&tallies) {
            compare::<A, NR, NF>(*s, &x, w, tag, t)?;
        }
        // Integrators well inside the bound (the region's reach it for χ1).
        let mut small = x.clone();
        small
            .z
            .iter_mut()
            .chain(small.chi1.iter_mut())
            .for_each(|v| *v *= 1e-3);
        compare::<A, NR, NF>(variants[0].1, &small, w, "small integrators", &tallies[0])
    });
    for ((tag, _), t) in variants.iter().zip(&tallies) {
        println!(
            "[{name}] {tag}: generated path {} of {}",
            t.generated.get(),
            t.cases.get()
        );
        assert!(
            t.generated.get() * 10 >= t.cases.get() * 8,
            "{name} {tag}: the generated path decided only {} of {} cases",
            t.generated.get(),
            t.cases.get()
        );
    }
    let t = Tally::default();
    let name_v = format!("{name} random settings");
    check(
        &name_v,
        (ctl::inputs(arm, region), variant(NF)),
        |w, (x, v)| compare::<A, NR, NF>(build::<A, NR, NF>(&v), &x, w, "random settings", &t),
    );
    println!(
        "[{name_v}] generated path {} of {}",
        t.generated.get(),
        t.cases.get()
    );
    assert!(t.generated.get() * 10 >= t.cases.get() * 6);

    // The fields of `Settings` are public: a change after `build` (here Ts) must reach both
    // paths (a review found the spec's folded tick still used after such a change).
    let t = Tally::default();
    let name_m = format!("{name} settings changed after build");
    let mut changed = SettingsBuilder::<A, NR, NF>::default()
        .build()
        .expect("valid");
    changed.ts *= 2.0;
    let mut changed_cmd = SettingsBuilder::<A, NR, NF>::default()
        .paper(|p| PaperLaw {
            ebar: Ebar::Eq18(SlowAcceleration::Commanded),
            ..p
        })
        .build()
        .expect("valid");
    changed_cmd.ts *= 2.0;
    check(&name_m, ctl::inputs(arm, region), |w, x| {
        compare::<A, NR, NF>(changed, &x, w, "Ts changed", &t)?;
        compare::<A, NR, NF>(changed_cmd, &x, w, "Ts changed, commanded", &t)
    });
    assert!(t.generated.get() * 10 >= t.cases.get() * 8);
}

#[test]
fn flebot2_generated_tick_equals_reference_tick() {
    property::<flebot2::Model, 3, 4>(ctl::flebot2(), &ctl::flebot2_region(), "flebot2");
}

#[test]
fn flebot2_folded_generated_tick_equals_reference_tick() {
    property::<flebot_models::flebot2_folded::Model, 3, 4>(
        ctl::flebot2(),
        &ctl::flebot2_region(),
        "flebot2_folded",
    );
}

#[test]
fn planar2_generated_tick_equals_reference_tick() {
    property::<planar2::Model, 2, 1>(ctl::planar2(), &ctl::planar2_region(), "planar2");
}

/// Hostile magnitudes (after a review found σ̂ = ∞ accepted: det J_θ overflowing while its
/// adjugate did not): deflections, integrator states and references from 0 to 1e300, with no
/// range limits on the measurements, six settings. `tick` must decide as `tick_reference` does
/// (the same `Ok`/`Err` kind, the same flags) and, where both command, agree to 1e-9 of the
/// largest entry (the 1e-12 accuracy above is for the working region; here the values overflow
/// and lose digits in both). At least a fifth of the cases must be decided by the generated
/// path.
/// The settings the hostile-magnitude test runs: the spec's and five variants, with no
/// measurement range (so that every magnitude reaches the law).
fn hostile_variants() -> [(&'static str, Settings<3, 4>); 6] {
    type M = flebot2::Model;
    let b = || {
        SettingsBuilder::<M, 3, 4>::default()
            .max_deflection(f64::INFINITY)
            .max_joint_rate(f64::INFINITY)
    };
    [
        ("spec", b().build().unwrap()),
        (
            "paper",
            b().paper(|p| PaperLaw {
                gains: GainLaw::Paper,
                ..p
            })
            .build()
            .unwrap(),
        ),
        ("vibration off", b().law(Law::Pi).build().unwrap()),
        (
            "threshold 0",
            b().singularity_threshold(0.0).build().unwrap(),
        ),
        (
            "damped",
            b().singularity_policy(SingularityPolicy::DampedLeastSquares { damping: 0.01 })
                .build()
                .unwrap(),
        ),
        (
            "no limit",
            b().voltage_limit(f64::INFINITY).build().unwrap(),
        ),
    ]
}

/// The generated and the reference tick (each command with its controller after the tick)
/// agree: the same flags, and every value to 1e-9 of the larger magnitude.
fn same_commands(
    tag: &str,
    (x, a): (&Command<3>, &Controller<flebot2::Model, 3, 4>),
    (y, b): (&Command<3>, &Controller<flebot2::Model, 3, 4>),
) -> Result<(), TestCaseError> {
    prop_assert_eq!(x.saturated, y.saturated, "{}: saturated", tag);
    prop_assert_eq!(x.damped, y.damped, "{}: damped", tag);
    let close = |p: &[f64], q: &[f64]| {
        let sc = p.iter().chain(q).fold(0.0f64, |m, v| m.max(v.abs()));
        p.iter()
            .zip(q)
            .all(|(u, v)| u == v || (u - v).abs() <= 1e-9 * sc)
    };
    for (what, p, q) in [
        ("v_ref", x.v_ref.as_slice(), y.v_ref.as_slice()),
        ("v_refg", x.v_refg.as_slice(), y.v_refg.as_slice()),
        ("v_reff", x.v_reff.as_slice(), y.v_reff.as_slice()),
        ("z", a.state().z.as_slice(), b.state().z.as_slice()),
        ("chi1", a.state().chi1.as_slice(), b.state().chi1.as_slice()),
        ("e_bar", a.e_bar().as_slice(), b.e_bar().as_slice()),
        ("sigma", &[x.sigma][..], &[y.sigma][..]),
        (
            "integral voltage",
            &a.integral_voltage()[..],
            &b.integral_voltage()[..],
        ),
    ] {
        prop_assert!(close(p, q), "{}: {} {:?} vs {:?}", tag, what, p, q);
    }
    Ok(())
}

#[test]
fn hostile_magnitudes_decide_as_the_reference() {
    type M = flebot2::Model;
    let variants = hostile_variants();
    let mag = || {
        prop_oneof![
            Just(0.0),
            Just(1e-3),
            Just(0.05),
            Just(1.0),
            Just(1e10),
            Just(1e100),
            Just(1e110),
            Just(1e200),
            Just(1e300)
        ]
    };
    let unit = |n: usize| proptest::collection::vec(-1.0..1.0f64, n);
    let strategy = (
        (proptest::collection::vec(-3.0..3.0f64, 3), unit(4), mag()),
        (unit(3), unit(4), mag()),
        (unit(9), unit(3)),
    );
    let decided = Cell::new(0usize);
    let total = Cell::new(0usize);
    check(
        "flebot2 hostile magnitudes",
        strategy,
        |_w, ((theta, e, me), (z, chi1, mz), (r, td))| {
            let m = flebot_runtime::controller::Measurement::<3, 4> {
                theta: SVector::from_column_slice(&theta),
                e: SVector::from_iterator(e.iter().map(|x| x * me)),
                theta_dot: SVector::from_column_slice(&td),
            };
            let rf = flebot_runtime::controller::Reference::<3> {
                p: SVector::from_column_slice(&r[0..3]),
                p_dot: SVector::from_iterator(r[3..6].iter().map(|x| 0.1 * x)),
                p_ddot: SVector::from_iterator(r[6..9].iter().map(|x| 0.1 * x)),
            };
            let st = flebot_runtime::controller::State::<3, 4> {
                z: SVector::from_iterator(z.iter().map(|x| x * mz)),
                chi1: SVector::from_iterator(chi1.iter().map(|x| 1e-3 * x * mz)),
            };
            for (tag, s) in &variants {
                let mut c0 = Controller::<M, 3, 4>::new(*s);
                c0.set_state(st);
                let (mut a, mut b, mut g) = (c0.clone(), c0.clone(), c0.clone());
                let got = a.tick(&m, &rf);
                let want = b.tick_reference(&m, &rf);
                total.set(total.get() + 1);
                if matches!(g.tick_generated(&m, &rf), Ok(Some(_))) {
                    decided.set(decided.get() + 1);
                }
                match (&got, &want) {
                    (Ok(x), Ok(y)) => same_commands(tag, (x, &a), (y, &b))?,
                    (Err(x), Err(y)) => prop_assert_eq!(
                        std::mem::discriminant(x),
                        std::mem::discriminant(y),
                        "{}: {:?} vs {:?}",
                        tag,
                        x,
                        y
                    ),
                    _ => {
                        return Err(TestCaseError::fail(format!(
                            "{tag}: tick {got:?} but reference {want:?}"
                        )))
                    }
                }
            }
            Ok(())
        },
    );
    println!(
        "generated path decided {} of {}",
        decided.get(),
        total.get()
    );
    assert!(decided.get() * 5 >= total.get());
}
