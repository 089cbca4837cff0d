//! The generated tick (`ArmModel::control_tick`, through `Controller::tick`) against the
//! hand-written reference tick (`Controller::tick_reference`, nalgebra on the generated model
//! terms), to 1e-12 relative, over the working region and every setting: the defaults, the
//! commanded slow acceleration, ē by gravity only, the paper's gain law, overridden Ts and
//! poles, a driver limit (saturation and conditional integration), the damped least-squares
//! policy with a random singularity threshold, the vibration law off, and a small integrator
//! limit (the bound scaling both integrators). Where the generated path hands over to the
//! reference (below the singularity threshold, a failed pivot, a non-finite value), `tick`
//! must still equal `tick_reference` exactly; the generated path must decide at least 80 % of
//! the cases of every variant, so that this test cannot pass by always falling back.
//!
//! (`tests/controller_tick.rs` checks `tick` against a third implementation on `DMatrix`es
//! written from the paper's equations.)

#[path = "common/ctl.rs"]
mod ctl;

use std::cell::Cell;

use ctl::{check, Arm, Inputs, Region, Worst};
use flebot_models::{flebot2, planar2};
use flebot_runtime::controller::{
    Command, Controller, Ebar, GainLaw, Settings, SettingsBuilder, SingularityPolicy,
    SlowAcceleration,
};
use flebot_runtime::ArmModel;
use nalgebra::{Const, DimMin, SVector};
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
    A: ArmModel<NR, NF>,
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
    let errs = [
        ("v_ref", rel(&cmd.v_ref, &want.v_ref)),
        ("v_refg", rel(&cmd.v_refg, &want.v_refg)),
        ("v_reff", rel(&cmd.v_reff, &want.v_reff)),
        ("sigma", rel1(cmd.sigma, want.sigma)),
        ("z", rel(&gs.z, &rs.z)),
        ("chi1", rel(&gs.chi1, &rs.chi1)),
        ("e_bar", rel(generated.e_bar(), reference.e_bar())),
        (
            "integral voltage z",
            rel1(
                generated.integral_voltage()[0],
                reference.integral_voltage()[0],
            ),
        ),
        (
            "integral voltage chi1",
            rel1(
                generated.integral_voltage()[1],
                reference.integral_voltage()[1],
            ),
        ),
    ];
    for (what, e) in errs {
        w.record(&format!("{tag} {what}"), e);
        prop_assert!(e <= TOL, "{}: {} differs by {:.3e} relative", tag, what, e);
    }
    Ok(())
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
        ),
    )
        .prop_map(
            |(
                (ts, poles, paper, gravity, commanded),
                (limit, dls, vibration, integrator_limit),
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
                }
            },
        )
}

fn build<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(v: &Variant) -> Settings<NR, NF> {
    let mut pairs = [[0.0; 2]; NF];
    for (d, &(a, f)) in pairs.iter_mut().zip(&v.poles) {
        let bmax = (0.99f64 * 0.99 - a * a).max(0.0).sqrt();
        *d = [a, f * bmax];
    }
    let mut b = SettingsBuilder::<A, NR, NF>::default()
        .ts(v.ts)
        .pole_pairs(pairs)
        .gain_law(if v.paper {
            GainLaw::Paper
        } else {
            GainLaw::Physical
        })
        .ebar(if v.gravity { Ebar::Gravity } else { Ebar::Eq18 })
        .slow_acceleration(if v.commanded {
            SlowAcceleration::Commanded
        } else {
            SlowAcceleration::Desired
        })
        .vibration(v.vibration);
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
    b.build().expect("valid settings")
}

fn property<A, const NR: usize, const NF: usize>(arm: &'static Arm, region: &Region, name: &str)
where
    A: ArmModel<NR, NF>,
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    let fixed = |b: SettingsBuilder<A, NR, NF>| b.build().expect("valid settings");
    let variants: [(&str, Settings<NR, NF>); 5] = [
        ("default", fixed(SettingsBuilder::default())),
        (
            "commanded",
            fixed(SettingsBuilder::default().slow_acceleration(SlowAcceleration::Commanded)),
        ),
        (
            "gravity e_bar",
            fixed(SettingsBuilder::default().ebar(Ebar::Gravity)),
        ),
        (
            "paper gains",
            fixed(SettingsBuilder::default().gain_law(GainLaw::Paper)),
        ),
        (
            "vibration off",
            fixed(SettingsBuilder::default().vibration(false)),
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
