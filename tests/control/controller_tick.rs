//! The composite controller (`flebot_runtime::controller`) against implementations that share none
//! of its code:
//! 1. one tick against a reference written from eq (13), (18), (46)-(48) on `DMatrix`es with
//!    the interpreter's non-fused programs (`tests/oracles/tick.rs`), to 1e-9 relative, for the
//!    default settings, ē by gravity only, the paper's gain law, overridden Ts/poles (the
//!    runtime gain formula), and a driver limit with the damped least-squares policy;
//! 2. the generated gains against numeric pole placement by the block companion transform of
//!    eq (30)-(45), to 1e-8 relative;
//! 3. settings validation: every rejected setting gives its exact error and setting name;
//! 4. saturation and anti-windup;
//! 5. singular J_θ: the typed error, and the damped least-squares fallback;
//! 6. non-finite and out-of-range measurements;
//! 7. no panic and no non-finite output for any f64 input;
//! 9. planar2 (the controller is generic): 1 and 7.
//!
//! (8, allocation, is `models/tests/no_alloc/controller.rs`.) Run with `--nocapture` to see
//! the worst errors.
//!
//! This file is long: the controller's numbered properties (see the list above) share the
//! reference tick's runner and tallies of this file.

use crate::ctl;

use std::cell::Cell;

use ctl::{check, Arm, Inputs, RefOutcome, RefSettings, RefTick, Region, Worst};
use flebot_models::{flebot2, planar2};
use flebot_runtime::controller::{
    Command, ControlError, Controller, Ebar, GainLaw, Law, PaperLaw, Settings, SettingsBuilder,
    SettingsError, Signal, SingularityPolicy, SlowAcceleration, State,
    DEFAULT_SINGULARITY_THRESHOLD,
};
use flebot_runtime::{ArmModel, ControlModel};
use nalgebra::{Complex, Const, DMatrix, DVector, DimMin, SMatrix, SVector};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

type F2 = flebot2::Model;
type P2 = planar2::Model;
type F2Builder = SettingsBuilder<F2, 3, 4>;

/// Command and next state against the reference.
const TOL_TICK: f64 = 1e-9;
/// Generated gains against numeric pole placement.
const TOL_GAINS: f64 = 1e-8;
/// Block companion structure of G_c.
const TOL_COMPANION: f64 = 1e-9;

// ---------------------------------------------------------------------------------------------
// 1. One tick against the reference
// ---------------------------------------------------------------------------------------------

fn dv<const N: usize>(v: &SVector<f64, N>) -> DMatrix<f64> {
    DMatrix::from_iterator(N, 1, v.iter().copied())
}
fn col(v: &DVector<f64>) -> DMatrix<f64> {
    DMatrix::from_column_slice(v.len(), 1, v.as_slice())
}
fn col_s(v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_column_slice(v.len(), 1, v)
}

/// Counts of the outcomes of a property.
#[derive(Default)]
struct Tally {
    ok: Cell<usize>,
    err: Cell<usize>,
    saturated: Cell<usize>,
    damped: Cell<usize>,
}

impl Tally {
    fn bump(c: &Cell<usize>) {
        c.set(c.get() + 1);
    }
    fn print(&self, test: &str) {
        println!(
            "[{test}] ok {}, err {}, saturated {}, damped {}",
            self.ok.get(),
            self.err.get(),
            self.saturated.get(),
            self.damped.get()
        );
    }
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / b.abs()
    }
}

/// [`compare_tick`] where both the reference and the controller computed a command.
#[allow(clippy::too_many_arguments)]
fn compare_ok<A, const NR: usize, const NF: usize>(
    r: &RefTick,
    cmd: &Command<NR>,
    c: &Controller<A, NR, NF>,
    x: &Inputs,
    rs: &RefSettings,
    w: &Worst,
    tag: &str,
    tally: &Tally,
) -> Result<(), TestCaseError>
where
    A: ControlModel<NR, NF>,
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    let s0: State<NR, NF> = x.state();
    Tally::bump(&tally.ok);
    if cmd.saturated {
        Tally::bump(&tally.saturated);
    }
    if cmd.damped {
        Tally::bump(&tally.damped);
    }
    let sig = rel(cmd.sigma, r.sigma);
    w.record(&format!("{tag} sigma"), sig);
    prop_assert!(sig <= TOL_TICK, "{tag}: σ̂ {} vs {}", cmd.sigma, r.sigma);
    prop_assert_eq!(cmd.saturated, r.saturated, "{}: saturated", tag);
    prop_assert_eq!(cmd.damped, r.damped, "{}: damped", tag);
    // σ̂ = 1/‖J_θ⁻¹‖_F bounds σ_min (by SVD): σ̂ ≤ σ_min ≤ √n_r σ̂ (away from the
    // singularity, where both are more than rounding).
    let (lo, hi) = (
        r.sigma_min / cmd.sigma,
        r.sigma_min / (cmd.sigma * (NR as f64).sqrt()),
    );
    prop_assert!(
        r.damped || (lo >= 1.0 - 1e-12 && hi <= 1.0 + 1e-12),
        "{tag}: σ̂ = {} vs σ_min = {}",
        cmd.sigma,
        r.sigma_min
    );
    // v_reff and ē relative to the size of the terms they are sums of (so that a
    // cancellation among the terms cannot fail an exact computation); the plain
    // relative errors are recorded too.
    let n_g = ctl::inf_norm(&col(&r.v_refg));
    let n_f = r.v_reff_terms;
    w.close(
        &format!("{tag} v_refg"),
        &dv(&cmd.v_refg),
        &col(&r.v_refg),
        TOL_TICK,
    )?;
    w.close_scaled(
        &format!("{tag} v_reff"),
        &dv(&cmd.v_reff),
        &col(&r.v_reff),
        n_f,
        TOL_TICK,
    )?;
    let plain = ctl::err_over(
        &dv(&cmd.v_reff),
        &col(&r.v_reff),
        ctl::inf_norm(&col(&r.v_reff)),
    );
    w.record(&format!("{tag} v_reff (plain relative)"), plain);
    // v_ref is a sum: its error is relative to the size of its terms (or of the limit
    // when clamped).
    let s_ref = if r.saturated {
        rs.voltage_limit.min(n_g.max(n_f))
    } else {
        n_g.max(n_f)
    };
    w.close_scaled(
        &format!("{tag} v_ref"),
        &dv(&cmd.v_ref),
        &col(&r.v_ref),
        s_ref,
        TOL_TICK,
    )?;
    w.close_scaled(
        &format!("{tag} e_bar"),
        &dv(c.e_bar()),
        &col(&r.e_bar),
        r.e_bar_terms,
        TOL_TICK,
    )?;
    let plain = ctl::err_over(
        &dv(c.e_bar()),
        &col(&r.e_bar),
        ctl::inf_norm(&col(&r.e_bar)),
    );
    w.record(&format!("{tag} e_bar (plain relative)"), plain);
    // The next state: z + Ts (p_d − p) and χ1 + Ts χ2, relative to their terms.
    let err = &col_s(&x.p_d) - &col(&r.p);
    let s_z = ctl::inf_norm(&col_s(&x.z)).max(rs.ts * ctl::inf_norm(&err));
    let s_c = ctl::inf_norm(&col_s(&x.chi1)).max(rs.ts * ctl::inf_norm(&col(&r.chi2)));
    w.close_scaled(
        &format!("{tag} state.z"),
        &dv(&c.state().z),
        &col(&r.z),
        s_z,
        TOL_TICK,
    )?;
    w.close_scaled(
        &format!("{tag} state.chi1"),
        &dv(&c.state().chi1),
        &col(&r.chi1),
        s_c,
        TOL_TICK,
    )?;
    // Saturated: the integrators hold, unless the integrator bound (step 6) scaled a
    // held state that lies beyond it (the reference says so; compared just above).
    let bounded = r.z != col_s(&x.z) || r.chi1 != col_s(&x.chi1);
    if r.saturated && !bounded {
        prop_assert_eq!(*c.state(), s0, "{}: the state moved while saturated", tag);
    }
    Ok(())
}

/// Tick a fresh controller from the inputs' prior state and compare everything with the
/// reference: v_ref, v_refg, v_reff, σ̂, the flags, ē, and the next state.
fn compare_tick<A, const NR: usize, const NF: usize>(
    arm: &Arm,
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
    let rs = RefSettings::of(&settings);
    let want = arm.reference_tick(&rs, x);
    let mut c = Controller::<A, NR, NF>::new(settings);
    let s0: State<NR, NF> = x.state();
    c.set_state(s0);
    let got = c.tick(&x.measurement(), &x.reference());
    match (want, got) {
        (
            RefOutcome::NearSingular { sigma },
            Err(ControlError::NearSingular {
                sigma: s,
                threshold,
            }),
        ) => {
            Tally::bump(&tally.err);
            prop_assert_eq!(threshold, rs.threshold);
            prop_assert!(
                s < threshold,
                "{tag}: σ̂ = {s} reported but not below {threshold}"
            );
            let e = if sigma == 0.0 { s } else { rel(s, sigma) };
            w.record(&format!("{tag} sigma (near singular)"), e);
            prop_assert!(e <= 1e-6, "{tag}: σ̂ {s} vs reference {sigma}");
            prop_assert_eq!(*c.state(), s0, "{}: state changed by a failed tick", tag);
            Ok(())
        }
        (RefOutcome::Ok(r), Ok(cmd)) => compare_ok(&r, &cmd, &c, x, &rs, w, tag, tally),
        (want, got) => {
            // Only acceptable on the threshold itself (the two σ̂ differ by rounding).
            let sigma = match &want {
                RefOutcome::Ok(r) => r.sigma,
                RefOutcome::NearSingular { sigma } => *sigma,
            };
            if (sigma - rs.threshold).abs() <= 1e-9 * rs.threshold {
                return Err(TestCaseError::reject("σ̂ on the threshold"));
            }
            Err(TestCaseError::fail(format!(
                "{tag}: outcomes differ:\n reference {want:?}\n controller {got:?}"
            )))
        }
    }
}

/// A random override of Ts, the poles, the gain law and ē.
#[derive(Clone, Debug)]
struct Override {
    ts: f64,
    /// (a, fraction of the largest admissible |b|)
    poles: Vec<(f64, f64)>,
    paper: bool,
    gravity: bool,
}

fn override_strategy(nf: usize) -> impl Strategy<Value = Override> {
    (
        0.002..0.02f64,
        proptest::collection::vec((-0.9..0.97f64, 0.0..1.0f64), nf),
        any::<bool>(),
        any::<bool>(),
    )
        .prop_map(|(ts, poles, paper, gravity)| Override {
            ts,
            poles,
            paper,
            gravity,
        })
}

fn pole_pairs<const NF: usize>(o: &Override) -> [[f64; 2]; NF] {
    let mut p = [[0.0; 2]; NF];
    for (d, &(a, f)) in p.iter_mut().zip(&o.poles) {
        // |a ± bj| ≤ 0.99
        let bmax = (0.99f64 * 0.99 - a * a).max(0.0).sqrt();
        *d = [a, f * bmax];
    }
    p
}

fn apply<A: ControlModel<NR, NF>, const NR: usize, const NF: usize>(
    b: SettingsBuilder<A, NR, NF>,
    o: &Override,
) -> SettingsBuilder<A, NR, NF> {
    b.ts(o.ts).paper(|_| PaperLaw {
        poles: pole_pairs::<NF>(o),
        gains: if o.paper {
            GainLaw::Paper
        } else {
            GainLaw::Physical
        },
        ebar: if o.gravity {
            Ebar::Gravity
        } else {
            Ebar::default()
        },
    })
}

fn property_1<A, const NR: usize, const NF: usize>(arm: &'static Arm, region: &Region, name: &str)
where
    A: ControlModel<NR, NF>,
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    // The reference reads Ω and k from the spec; the generated module must agree.
    assert_eq!(
        arm.omega.as_slice(),
        &A::DRIVERS.expect("the model has drivers").omega[..],
        "Ω of the spec vs the module"
    );
    assert!(
        (arm.k - A::default().scale()).abs() <= 1e-12 * A::default().scale(),
        "k of the spec vs the module"
    );

    let tally = Tally::default();
    let fixed = |b: SettingsBuilder<A, NR, NF>| b.build().expect("valid settings");
    let variants: [(&str, Settings<NR, NF>); 5] = [
        ("default", fixed(SettingsBuilder::default())),
        (
            "commanded slow acceleration",
            fixed(SettingsBuilder::default().paper(|p| PaperLaw {
                ebar: Ebar::Eq18(SlowAcceleration::Commanded),
                ..p
            })),
        ),
        (
            "gravity-only e_bar",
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
            "paper gains, gravity-only e_bar",
            fixed(SettingsBuilder::default().paper(|p| PaperLaw {
                gains: GainLaw::Paper,
                ebar: Ebar::Gravity,
                ..p
            })),
        ),
    ];
    let w = check(name, ctl::inputs(arm, region), |w, x| {
        for (tag, s) in &variants {
            compare_tick::<A, NR, NF>(arm, *s, &x, w, tag, &tally)?;
        }
        Ok(())
    });
    tally.print(name);
    assert!(
        tally.ok.get() >= 5 * ctl::CASES as usize * 9 / 10,
        "too few regular cases"
    );
    assert!(w.get("default v_reff").is_some());

    // Overridden Ts and poles: the runtime gain formula (with either gain law and ē).
    let tally = Tally::default();
    let name_o = format!("{name} overridden Ts/poles");
    check(
        &name_o,
        (ctl::inputs(arm, region), override_strategy(NF)),
        |w, (x, o)| {
            let s = apply(SettingsBuilder::<A, NR, NF>::default(), &o)
                .build()
                .expect("valid override");
            compare_tick::<A, NR, NF>(arm, s, &x, w, "overridden Ts/poles", &tally)
        },
    );
    tally.print(&name_o);

    // A driver limit, the damped least-squares policy, and the vibration law on or off.
    let tally = Tally::default();
    let name_l = format!("{name} limit/DLS/vibration");
    check(
        &name_l,
        (
            ctl::inputs(arm, region),
            0.05..20.0f64,
            0.005..0.05f64,
            any::<bool>(),
            1e-4..0.2f64,
        ),
        |w, (x, limit, damping, vib, threshold)| {
            let b = SettingsBuilder::<A, NR, NF>::default()
                .voltage_limit(limit)
                .singularity_policy(SingularityPolicy::DampedLeastSquares { damping })
                .singularity_threshold(threshold);
            let b = if vib { b } else { b.law(Law::Pi) };
            let s = b.build().expect("valid settings");
            compare_tick::<A, NR, NF>(arm, s, &x, w, "limit/DLS/vibration", &tally)
        },
    );
    tally.print(&name_l);
    assert!(tally.saturated.get() > 0 && tally.saturated.get() < tally.ok.get());
    assert!(tally.damped.get() > 0 && tally.damped.get() < tally.ok.get());
}

#[test]
fn flebot2_tick_matches_reference() {
    property_1::<F2, 3, 4>(
        ctl::flebot2(),
        &ctl::flebot2_region(),
        "flebot2 tick vs reference",
    );
}

#[test]
fn planar2_tick_matches_reference() {
    property_1::<P2, 2, 1>(
        ctl::planar2(),
        &ctl::planar2_region(),
        "planar2 tick vs reference",
    );
}

/// The reference itself: at rest on its quasi-static deflection with the tip on the path,
/// nothing is commanded (V_reff = 0 when χ = 0, eq (24), and V_refg = 0 without error).
#[test]
fn reference_is_quiet_on_the_equilibrium() {
    let arm = ctl::flebot2();
    let theta = vec![0.3, 1.0, -1.0];
    let e_bar = -arm.at0("stiffness", &theta)["K22"]
        .clone()
        .lu()
        .solve(&arm.at0("gravity", &theta)["g2"])
        .expect("K22 regular");
    let e: Vec<f64> = e_bar.iter().copied().collect();
    let p = arm.tip(&theta, &e);
    let x = Inputs {
        theta: theta.clone(),
        e,
        theta_dot: vec![0.0; 3],
        p_d: p.iter().copied().collect(),
        p_d_dot: vec![0.0; 3],
        p_d_ddot: vec![0.0; 3],
        z: vec![0.0; 3],
        chi1: vec![0.0; 4],
    };
    let s = F2Builder::default().build().unwrap();
    let RefOutcome::Ok(r) = arm.reference_tick(&RefSettings::of(&s), &x) else {
        panic!("regular configuration")
    };
    assert!(ctl::inf_norm(&col(&r.v_ref)) < 1e-9, "{}", r.v_ref);
    let mut c = Controller::<F2, 3, 4>::new(s);
    let cmd = c.tick(&x.measurement(), &x.reference()).unwrap();
    assert!(cmd.v_ref.amax() < 1e-9, "{}", cmd.v_ref);
}

// ---------------------------------------------------------------------------------------------
// 2. Gains against numeric pole placement
// ---------------------------------------------------------------------------------------------

/// T_c of eq (31)-(33) computed numerically: T_c1 = [0 I][H GH]⁻¹, T_c = [T_c1; T_c1 G].
fn companion_transform(g: &DMatrix<f64>, h: &DMatrix<f64>) -> DMatrix<f64> {
    let n = h.ncols();
    let mut c = DMatrix::<f64>::zeros(2 * n, 2 * n);
    c.view_mut((0, 0), (2 * n, n)).copy_from(h);
    c.view_mut((0, n), (2 * n, n)).copy_from(&(g * h));
    let ci = c.try_inverse().expect("[H GH] is invertible");
    let mut sel = DMatrix::<f64>::zeros(n, 2 * n);
    sel.view_mut((0, n), (n, n)).fill_with_identity();
    let tc1: DMatrix<f64> = sel * ci;
    let mut tc = DMatrix::<f64>::zeros(2 * n, 2 * n);
    tc.view_mut((0, 0), (n, 2 * n)).copy_from(&tc1);
    let tc2: DMatrix<f64> = &tc1 * g;
    tc.view_mut((n, 0), (n, 2 * n)).copy_from(&tc2);
    tc
}

/// Match two multisets of complex numbers greedily; the largest distance.
fn match_eigs(mut got: Vec<Complex<f64>>, want: &[Complex<f64>]) -> f64 {
    let mut worst = 0.0f64;
    for w in want {
        let (i, d) = got
            .iter()
            .enumerate()
            .map(|(i, g)| (i, (g - w).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("as many eigenvalues as poles");
        worst = worst.max(d);
        got.swap_remove(i);
    }
    worst
}

#[test]
fn gains_match_numeric_pole_placement() {
    let arm = ctl::flebot2();
    let n = arm.n_f;
    let region = ctl::flebot2_region();
    let theta: Vec<_> = region.theta.iter().map(|&(a, b)| a..=b).collect();
    let poles = F2::POLES;
    let prod = DMatrix::from_diagonal(&DVector::from_iterator(
        n,
        poles.iter().map(|p| p[0] * p[0] + p[1] * p[1]),
    ));
    let sum = DMatrix::from_diagonal(&DVector::from_iterator(n, poles.iter().map(|p| 2.0 * p[0])));
    let designed: Vec<Complex<f64>> = poles
        .iter()
        .flat_map(|p| [Complex::new(p[0], p[1]), Complex::new(p[0], -p[1])])
        .collect();
    check("gains vs pole placement", theta, |w, theta| {
        let th = SVector::<f64, 3>::from_column_slice(&theta);
        for (tag, fast, paper) in [
            ("physical", "fast_subsystem", false),
            ("paper", "fast_subsystem_paper", true),
        ] {
            let o = arm
                .eval(fast, &theta, &[0.0; 4], &[0.0; 3], &[0.0; 4])
                .map_err(TestCaseError::fail)?;
            let (g, h) = (&o["G"], &o["H"]);
            let tc = companion_transform(g, h);
            let tci = tc.clone().try_inverse().expect("T_c is invertible");
            let gc = &tc * g * &tci;
            let hc = &tc * h;

            // G_c = [[0, I], [G_c1, G_c2]] and H_c = [0; I], eq (38)-(39).
            let mut upper = DMatrix::<f64>::zeros(n, 2 * n);
            upper.view_mut((0, n), (n, n)).fill_with_identity();
            let mut hc_want = DMatrix::<f64>::zeros(2 * n, n);
            hc_want.view_mut((n, 0), (n, n)).fill_with_identity();
            let s_gc = ctl::inf_norm(&gc).max(1.0);
            w.close_scaled(
                &format!("{tag} G_c upper block rows = [0 I]"),
                &gc.rows(0, n).into_owned(),
                &upper,
                s_gc,
                TOL_COMPANION,
            )?;
            w.close_scaled(
                &format!("{tag} H_c = [0; I]"),
                &hc,
                &hc_want,
                1.0,
                TOL_COMPANION,
            )?;
            let gc1 = gc.view((n, 0), (n, n)).into_owned();
            let gc2 = gc.view((n, n), (n, n)).into_owned();

            // Eq (40): G_c1 = −I − K22 M22⁻¹ Ts², G_c2 = 2I (K̃22 for the paper's variant).
            let mass = arm.at0("mass_matrix", &theta);
            let stiff =
                arm.at0("stiffness", &theta)[if paper { "K22_tilde" } else { "K22" }].clone();
            let m22i = mass["M22"].clone().try_inverse().expect("M22 regular");
            let ts = F2::TS;
            let eye = DMatrix::<f64>::identity(n, n);
            let gc1_40 = -&eye - &stiff * &m22i * (ts * ts);
            w.close_scaled(
                &format!("{tag} G_c1 vs eq (40)"),
                &gc1,
                &gc1_40,
                s_gc,
                TOL_COMPANION,
            )?;
            w.close_scaled(
                &format!("{tag} G_c2 vs eq (40)"),
                &gc2,
                &(&eye * 2.0),
                s_gc,
                TOL_COMPANION,
            )?;

            // Eq (44)-(45).
            let kc1 = &gc1 + &prod;
            let kc2 = &gc2 - &sum;
            let mut kc = DMatrix::<f64>::zeros(n, 2 * n);
            kc.view_mut((0, 0), (n, n)).copy_from(&kc1);
            kc.view_mut((0, n), (n, n)).copy_from(&kc2);
            let k = &kc * &tc;

            let (mut k1, mut k2) = (SMatrix::<f64, 4, 4>::zeros(), SMatrix::<f64, 4, 4>::zeros());
            if paper {
                flebot2::Model::default().gains_paper(&th, &mut k1, &mut k2);
            } else {
                flebot2::Model::default().gains(&th, &mut k1, &mut k2);
            }
            let (k1, k2) = (ctl::to_d(&k1), ctl::to_d(&k2));
            w.close(
                &format!("{tag} K1"),
                &k.columns(0, n).into_owned(),
                &k1,
                TOL_GAINS,
            )?;
            w.close(
                &format!("{tag} K2"),
                &k.columns(n, n).into_owned(),
                &k2,
                TOL_GAINS,
            )?;

            // The design: eig(G − H K) are the poles.
            let mut kgen = DMatrix::<f64>::zeros(n, 2 * n);
            kgen.view_mut((0, 0), (n, n)).copy_from(&k1);
            kgen.view_mut((0, n), (n, n)).copy_from(&k2);
            let cl = g - h * &kgen;
            let eig = cl.complex_eigenvalues();
            let d = match_eigs(eig.iter().copied().collect(), &designed);
            w.record(&format!("{tag} |eig(G − H K) − poles|"), d);
            prop_assert!(d <= 1e-6, "{tag}: eig(G − H K) {eig} vs poles {designed:?}");
        }
        Ok(())
    });
}

// ---------------------------------------------------------------------------------------------
// 3. Settings validation
// ---------------------------------------------------------------------------------------------

fn assert_rejects(b: F2Builder, want: SettingsError, setting: &str) {
    assert_refused(b.build(), want, setting);
}

/// The builder's (or a pole list's) error is `want`, naming `setting`.
fn assert_refused<T: std::fmt::Debug>(
    r: Result<T, SettingsError>,
    want: SettingsError,
    setting: &str,
) {
    let e = r.expect_err("must be rejected");
    // NaN fields compare unequal: compare the variants' texts for those.
    let same = e == want || format!("{e:?}") == format!("{want:?}");
    assert!(same, "got {e:?}, want {want:?}");
    assert_eq!(e.setting(), setting, "{e:?}");
    assert!(!e.to_string().is_empty());
}

#[test]
fn settings_validation_sampling_time() {
    use SettingsError as E;
    let b = F2Builder::default;
    assert!(b().build().is_ok(), "the spec's settings are valid");
    // Ts.
    for ts in [
        0.0,
        -0.0,
        -7.8125e-3,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ] {
        assert_rejects(b().ts(ts), E::SamplingTime { value: ts }, "Ts");
    }
    assert!(b().ts(1e-3).build().is_ok());
}

#[test]
fn settings_validation_pole_pairs() {
    use SettingsError as E;
    let b = F2Builder::default;
    // A pole outside or on the unit circle (index of the first pole of the pair).
    let spec = F2::POLES;
    for (k, bad) in [
        (0, [1.2, 0.0]),
        (1, [0.6, 0.9]),
        (2, [1.0, 0.0]),
        (3, [0.0, 1.0]),
        (1, [-1.0, 0.0]),
        (3, [0.0, -1.5]),
    ] {
        let mut p = spec;
        p[k] = bad;
        assert_rejects(
            b().paper(|x| PaperLaw { poles: p, ..x }),
            E::PoleOutsideUnitCircle {
                index: 2 * k,
                re: bad[0],
                im: bad[1],
            },
            "poles",
        );
    }
    let mut p = spec;
    p[2] = [f64::NAN, 0.1];
    assert_rejects(
        b().paper(|x| PaperLaw { poles: p, ..x }),
        E::PoleNotFinite { index: 4 },
        "poles",
    );
    let mut p = spec;
    p[1] = [0.5, f64::INFINITY];
    assert_rejects(
        b().paper(|x| PaperLaw { poles: p, ..x }),
        E::PoleNotFinite { index: 2 },
        "poles",
    );
}

/// The settings with the paper's poles given as a list (checked for conjugacy first).
fn listed(l: &[(f64, f64)]) -> Result<Settings<3, 4>, SettingsError> {
    let poles = PaperLaw::<4>::pairs(l)?;
    F2Builder::default()
        .paper(|p| PaperLaw { poles, ..p })
        .build()
}

/// The paper's poles of validated settings.
fn poles_of(s: &Settings<3, 4>) -> [[f64; 2]; 4] {
    match s.law {
        Law::Paper(p) => p.poles,
        _ => panic!("the paper's law"),
    }
}

/// The spec's poles as a list of conjugates, each pair in either order.
fn pole_list(p: &[[f64; 2]; 4], flip: bool) -> Vec<(f64, f64)> {
    p.iter()
        .flat_map(|[a, b]| {
            let s = if flip { -1.0 } else { 1.0 };
            [(*a, s * b), (*a, -s * b)]
        })
        .collect()
}

#[test]
fn settings_validation_pole_lists() {
    use SettingsError as E;
    let spec = F2::POLES;
    // As a list: conjugate pairs in either order build and give the same pairs.
    let list = pole_list;
    for flip in [false, true] {
        let s = listed(&list(&spec, flip)).expect("conjugate pairs");
        assert_eq!(poles_of(&s), spec);
    }
    // Not conjugate: equal imaginary parts, different real parts, or a pole paired with a
    // pole of another pair.
    let mut l = list(&spec, false);
    l[1] = (l[1].0, -l[1].1);
    assert_refused(listed(&l), E::PolesNotConjugate { index: 0 }, "poles");
    let mut l = list(&spec, false);
    l[5].0 += 0.01;
    assert_refused(listed(&l), E::PolesNotConjugate { index: 4 }, "poles");
    let mut l = list(&spec, false);
    l.swap(3, 4);
    assert_refused(listed(&l), E::PolesNotConjugate { index: 2 }, "poles");
    // A conjugate pair outside the unit circle, given as a list.
    let mut l = list(&spec, false);
    l[6] = (0.9, 0.9);
    l[7] = (0.9, -0.9);
    assert_refused(
        listed(&l),
        E::PoleOutsideUnitCircle {
            index: 6,
            re: 0.9,
            im: 0.9,
        },
        "poles",
    );
    let mut l = list(&spec, false);
    l[3] = (f64::NAN, 0.0);
    assert_refused(listed(&l), E::PoleNotFinite { index: 3 }, "poles");
    // Wrong pole count.
    for len in [0, 1, 4, 6, 7, 9, 16] {
        let l: Vec<(f64, f64)> = list(&spec, false).into_iter().cycle().take(len).collect();
        assert_refused(
            listed(&l),
            E::PoleCount {
                expected: 8,
                found: len,
            },
            "poles",
        );
    }
}

#[test]
fn settings_validation_gains() {
    use SettingsError as E;
    let b = F2Builder::default;
    // K_P, K_I.
    let mut kp = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::from(F2::KP));
    kp[(0, 1)] = 0.5;
    assert_rejects(b().kp(kp), E::GainNotSymmetric { gain: "K_P" }, "K_P");
    let mut ki = SMatrix::<f64, 3, 3>::from_diagonal(&SVector::from(F2::KI));
    ki[(2, 0)] = -1.0;
    assert_rejects(b().ki(ki), E::GainNotSymmetric { gain: "K_I" }, "K_I");
    let kp_sym = SMatrix::<f64, 3, 3>::new(8.0, 1.0, 0.0, 1.0, 8.0, 0.0, 0.0, 0.0, 4.0);
    assert!(
        b().kp(kp_sym).build().is_ok(),
        "a symmetric positive definite K_P"
    );
    for ki in [
        SMatrix::<f64, 3, 3>::from_diagonal(&SVector::from([16.0, -1.0, 8.0])),
        SMatrix::<f64, 3, 3>::from_diagonal(&SVector::from([16.0, 0.0, 8.0])),
        SMatrix::<f64, 3, 3>::zeros(),
        SMatrix::<f64, 3, 3>::new(1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        SMatrix::<f64, 3, 3>::from_diagonal(&SVector::from([16.0, f64::NAN, 8.0])),
        -SMatrix::<f64, 3, 3>::identity(),
    ] {
        assert_rejects(
            b().ki(ki),
            E::GainNotPositiveDefinite { gain: "K_I" },
            "K_I",
        );
    }
    assert_rejects(
        b().kp(SMatrix::from_diagonal(&SVector::from([8.0, 8.0, -4.0]))),
        E::GainNotPositiveDefinite { gain: "K_P" },
        "K_P",
    );
}

#[test]
fn settings_validation_limits_and_ranges() {
    use SettingsError as E;
    let b = F2Builder::default;
    // Voltage limit.
    for v in [0.0, -1.0, f64::NAN, f64::NEG_INFINITY] {
        assert_rejects(
            b().voltage_limit(v),
            E::VoltageLimit { value: v },
            "voltage_limit",
        );
    }
    assert!(b().voltage_limit(f64::INFINITY).build().is_ok(), "no limit");
    assert!(b().voltage_limit(1e-6).build().is_ok());

    // Singularity threshold.
    for s in [-1e-3, -f64::MIN_POSITIVE, f64::NAN, f64::INFINITY] {
        assert_rejects(
            b().singularity_threshold(s),
            E::SingularityThreshold { value: s },
            "singularity_threshold",
        );
    }
    assert!(b().singularity_threshold(0.0).build().is_ok());
    // The spec's threshold, or the default when the spec gives none.
    assert_eq!(
        b().build().unwrap().singularity_threshold,
        flebot2::SINGULARITY_THRESHOLD.unwrap_or(DEFAULT_SINGULARITY_THRESHOLD)
    );

    // Damping of the damped least-squares step.
    for d in [0.0, -0.01, f64::NAN, f64::INFINITY] {
        assert_rejects(
            b().singularity_policy(SingularityPolicy::DampedLeastSquares { damping: d }),
            E::Damping { value: d },
            "damping",
        );
    }
    assert!(b()
        .singularity_policy(SingularityPolicy::DampedLeastSquares { damping: 0.01 })
        .build()
        .is_ok());

    // Measurement ranges.
    assert_rejects(
        b().max_deflection(0.0),
        E::Range {
            setting: "max_deflection",
            value: 0.0,
        },
        "max_deflection",
    );
    assert_rejects(
        b().max_joint_rate(-1.0),
        E::Range {
            setting: "max_joint_rate",
            value: -1.0,
        },
        "max_joint_rate",
    );

    // The first invalid setting in the order of `build` is the one reported.
    assert_rejects(
        b().ts(-1.0).voltage_limit(-1.0),
        E::SamplingTime { value: -1.0 },
        "Ts",
    );
}

// ---------------------------------------------------------------------------------------------
// 4. Saturation and anti-windup
// ---------------------------------------------------------------------------------------------

/// A regular state with a prior integrator state and a 5 cm error.
fn held_inputs() -> Inputs {
    let arm = ctl::flebot2();
    let theta = vec![0.2, 1.0, -1.1];
    let e = vec![0.004, -0.003, 0.002, 0.001];
    let p = arm.tip(&theta, &e);
    Inputs {
        p_d: vec![p[0] + 0.03, p[1] - 0.03, p[2] + 0.025],
        theta,
        e,
        theta_dot: vec![0.3, -0.2, 0.5],
        p_d_dot: vec![0.05, 0.02, -0.03],
        p_d_ddot: vec![0.2, -0.1, 0.3],
        z: vec![0.01, -0.02, 0.005],
        chi1: vec![1e-4, -2e-4, 3e-4, -1e-4],
    }
}

#[test]
fn saturation_clamps_and_holds_the_integrators() {
    let x = held_inputs();
    let (m, r) = (x.measurement::<3, 4>(), x.reference::<3>());
    let s0: State<3, 4> = x.state();

    // No driver limit (the spec's 10 V would clamp this command too).
    let mut free = Controller::<F2, 3, 4>::new(
        SettingsBuilder::<F2, 3, 4>::default()
            .voltage_limit(f64::INFINITY)
            .integrator_limit(1e9)
            .build()
            .unwrap(),
    );
    free.set_state(s0);
    let c_free = free.tick(&m, &r).unwrap();
    assert!(!c_free.saturated);
    assert_ne!(free.state().z, s0.z, "without a limit z integrates");
    assert_ne!(
        free.state().chi1,
        s0.chi1,
        "without a limit chi1 integrates"
    );
    let raw = c_free.v_refg + c_free.v_reff;
    assert_eq!(c_free.v_ref, raw);

    // A limit between the smallest and the largest channel: some clamp, some do not.
    let mut mags: Vec<f64> = raw.iter().map(|v| v.abs()).collect();
    mags.sort_by(f64::total_cmp);
    println!("[saturation] |V_ref| per channel, sorted: {mags:?}");
    for limit in [0.5 * (mags[0] + mags[1]), 0.5 * (mags[1] + mags[2]), 1e-3] {
        let s = F2Builder::default()
            .voltage_limit(limit)
            .integrator_limit(1e9)
            .build()
            .unwrap();
        let mut c = Controller::<F2, 3, 4>::new(s);
        c.set_state(s0);
        let cmd = c.tick(&m, &r).unwrap();
        assert!(cmd.saturated, "limit {limit}");
        assert_eq!(
            *c.state(),
            s0,
            "the integrators hold while saturated (limit {limit})"
        );
        // The parts are the unclamped ones; each channel is clamped or passed through.
        assert_eq!(cmd.v_refg, c_free.v_refg);
        assert_eq!(cmd.v_reff, c_free.v_reff);
        for i in 0..3 {
            if raw[i].abs() > limit {
                assert_eq!(cmd.v_ref[i], limit.copysign(raw[i]), "channel {i} clamped");
            } else {
                assert_eq!(cmd.v_ref[i], raw[i], "channel {i} passed");
            }
            assert!(cmd.v_ref[i].abs() <= limit);
        }
    }

    // A limit above every channel: not saturated, the same as no limit.
    let s = F2Builder::default()
        .voltage_limit(2.0 * mags[2])
        .integrator_limit(1e9)
        .build()
        .unwrap();
    let mut c = Controller::<F2, 3, 4>::new(s);
    c.set_state(s0);
    let cmd = c.tick(&m, &r).unwrap();
    assert!(!cmd.saturated);
    assert_eq!(cmd, c_free);
    assert_eq!(c.state(), free.state());
}

#[test]
fn held_error_with_saturation_does_not_wind_up() {
    let x = held_inputs();
    let (m, r) = (x.measurement::<3, 4>(), x.reference::<3>());
    let s0: State<3, 4> = x.state();
    let ts = F2::TS;
    let arm = ctl::flebot2();
    let err = &col_s(&x.p_d) - &col(&arm.tip(&x.theta, &x.e));

    // Conditional integration on its own: the integrator bound (step 6) out of the way.
    let limited = F2Builder::default()
        .voltage_limit(0.05)
        .integrator_limit(1e9)
        .build()
        .unwrap();
    let mut c = Controller::<F2, 3, 4>::new(limited);
    c.set_state(s0);
    // No driver limit (the spec's 10 V would clamp this command too).
    let mut free = Controller::<F2, 3, 4>::new(
        SettingsBuilder::<F2, 3, 4>::default()
            .voltage_limit(f64::INFINITY)
            .integrator_limit(1e9)
            .build()
            .unwrap(),
    );
    free.set_state(s0);
    const N: usize = 2000;
    let mut last = None;
    for k in 0..N {
        let cmd = c.tick(&m, &r).unwrap();
        assert!(cmd.saturated, "tick {k}");
        assert_eq!(
            *c.state(),
            s0,
            "tick {k}: the integrators moved while saturated"
        );
        if let Some(prev) = last {
            assert_eq!(cmd, prev, "tick {k}: the command drifts");
        }
        last = Some(cmd);
        free.tick(&m, &r).unwrap();
    }
    // Without the limit, z grows by Ts (p_d − p) per tick: it would have wound up.
    let dz = dv(&(free.state().z - s0.z));
    let want = &err * (N as f64 * ts);
    let e = ctl::err_over(&dz, &want, ctl::inf_norm(&want));
    println!("[anti-windup] |z_N − z_0 − N Ts (p_d − p)| / |N Ts (p_d − p)| = {e:.3e}");
    assert!(e < 1e-9, "unlimited z: {dz} vs {want}");
    assert!(
        ctl::inf_norm(&dz) > 0.4,
        "the free controller winds up: {dz}"
    );

    // The error removed: the next tick is the one of a controller that never saw the held
    // error (nothing was stored while saturated).
    let mut on_path = x.clone();
    on_path.p_d = arm.tip(&x.theta, &x.e).iter().copied().collect();
    on_path.p_d_dot = vec![0.0; 3];
    let mut fresh = Controller::<F2, 3, 4>::new(limited);
    fresh.set_state(s0);
    let a = c.tick(&m, &on_path.reference()).unwrap();
    let b = fresh.tick(&m, &on_path.reference()).unwrap();
    assert_eq!(a, b);
    assert_eq!(c.state(), fresh.state());
}

// ---------------------------------------------------------------------------------------------
// 5. Singular J_θ
// ---------------------------------------------------------------------------------------------

fn sigma_min(j: &DMatrix<f64>) -> f64 {
    j.singular_values().min()
}

/// θ2 in [0.5, 1.3] such that the tip is on the axis of joint 1 (θ1 = 0, e = 0: p_y = 0),
/// for the given θ3, by bisection on the interpreter's tip.
fn on_axis_theta2(theta3: f64) -> f64 {
    let arm = ctl::flebot2();
    let y = |t2: f64| arm.tip(&[0.0, t2, theta3], &[0.0; 4])[1];
    let (mut a, mut b) = (0.5, 1.3);
    assert!(y(a) * y(b) < 0.0, "bracket");
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if y(a) * y(m) <= 0.0 {
            b = m;
        } else {
            a = m;
        }
    }
    0.5 * (a + b)
}

fn singular_configurations() -> Vec<(&'static str, Vec<f64>)> {
    vec![
        ("straight arm θ3 = 0", vec![0.3, 1.0, 0.0]),
        (
            "tip on the joint-1 axis, θ3 = −1.8",
            vec![0.3, on_axis_theta2(-1.8), -1.8],
        ),
        (
            "tip on the joint-1 axis, θ3 = −1.5",
            vec![-0.4, on_axis_theta2(-1.5), -1.5],
        ),
    ]
}

#[test]
fn near_singular_is_an_error_or_a_damped_step() {
    let arm = ctl::flebot2();
    for (what, theta) in singular_configurations() {
        let e = vec![0.0; 4];
        let j = arm.j_theta(&theta, &e);
        let smin = sigma_min(&j);
        println!("[singular] {what}: θ = {theta:?}, σ_min(J_θ) = {smin:.3e}");
        assert!(smin < 1e-10, "{what}: σ_min = {smin}");
        let p = arm.tip(&theta, &e);
        let x = Inputs {
            theta: theta.clone(),
            e: e.clone(),
            theta_dot: vec![0.1, -0.2, 0.3],
            p_d: vec![p[0] + 0.01, p[1] - 0.02, p[2] + 0.015],
            p_d_dot: vec![0.02, 0.01, -0.03],
            p_d_ddot: vec![0.1, 0.2, -0.1],
            z: vec![0.01, 0.02, -0.01],
            chi1: vec![1e-4, 0.0, -1e-4, 2e-4],
        };
        let (m, r) = (x.measurement::<3, 4>(), x.reference::<3>());
        let s0: State<3, 4> = x.state();

        // Default policy: a typed error, the state untouched.
        let mut c = Controller::<F2, 3, 4>::from_spec().unwrap();
        c.set_state(s0);
        match c.tick(&m, &r) {
            Err(ControlError::NearSingular { sigma, threshold }) => {
                assert_eq!(
                    threshold,
                    flebot2::SINGULARITY_THRESHOLD.unwrap_or(DEFAULT_SINGULARITY_THRESHOLD)
                );
                assert!(sigma < 1e-9, "{what}: σ̂ = {sigma}");
            }
            other => panic!("{what}: {other:?}"),
        }
        assert_eq!(*c.state(), s0, "{what}: state");
        assert_eq!(*c.e_bar(), SVector::<f64, 4>::zeros(), "{what}: e_bar");

        // Damped least squares: succeeds, flagged, finite, and equal to
        // Ω Jᵀ (J Jᵀ + λ² I)⁻¹ u computed here.
        for damping in [0.005, 0.02, 0.1] {
            let policy = SingularityPolicy::DampedLeastSquares { damping };
            // The vibration law off: V_ref = Ω Jᵀ (J Jᵀ + λ² I)⁻¹ u.
            let s = F2Builder::default()
                .singularity_policy(policy)
                .law(Law::Pi)
                .build()
                .unwrap();
            let mut c = Controller::<F2, 3, 4>::new(s);
            c.set_state(s0);
            let cmd = c.tick(&m, &r).unwrap_or_else(|e| panic!("{what}: {e}"));
            assert!(cmd.damped && !cmd.saturated);
            assert!(cmd.v_ref.iter().all(|v| v.is_finite()));
            let kp = DMatrix::from_diagonal(&DVector::from_column_slice(&F2::KP));
            let ki = DMatrix::from_diagonal(&DVector::from_column_slice(&F2::KI));
            let u = col_s(&x.p_d_dot) + kp * (col_s(&x.p_d) - col(&p)) + ki * col_s(&x.z);
            let lam = DMatrix::<f64>::identity(3, 3) * (damping * damping);
            let y = (&j * j.transpose() + lam).try_inverse().expect("regular") * &u;
            let want = DMatrix::from_diagonal(&arm.omega) * j.transpose() * y;
            let got = dv(&cmd.v_ref);
            let err = ctl::err_over(&got, &want, ctl::inf_norm(&want));
            println!("[singular] {what}, λ = {damping}: DLS command rel. error {err:.3e}");
            assert!(err <= TOL_TICK, "{what}: {got} vs {want}");
            assert_eq!(cmd.v_reff, SVector::<f64, 3>::zeros());
            assert_eq!(c.state().chi1, s0.chi1);

            // With the vibration law (θ̈̄ by the same damped step): the full reference.
            let s = F2Builder::default()
                .singularity_policy(policy)
                .build()
                .unwrap();
            let w = Worst::default();
            let tally = Tally::default();
            compare_tick::<F2, 3, 4>(arm, s, &x, &w, what, &tally).unwrap();
            assert_eq!(tally.damped.get(), 1);
            w.print(&format!("singular, λ = {damping}"));
        }
    }
}

#[test]
fn away_from_the_singularity_the_damped_policy_takes_the_regular_step() {
    let arm = ctl::flebot2();
    let theta = vec![0.3, 1.0, -1.0];
    let x = Inputs {
        theta: theta.clone(),
        e: vec![0.0; 4],
        theta_dot: vec![0.0; 3],
        p_d: arm
            .tip(&theta, &[0.0; 4])
            .iter()
            .map(|p| p + 0.01)
            .collect(),
        p_d_dot: vec![0.0; 3],
        p_d_ddot: vec![0.0; 3],
        z: vec![0.0; 3],
        chi1: vec![0.0; 4],
    };
    let s = F2Builder::default()
        .singularity_policy(SingularityPolicy::DampedLeastSquares { damping: 0.02 })
        .build()
        .unwrap();
    let cmd = Controller::<F2, 3, 4>::new(s)
        .tick(&x.measurement(), &x.reference())
        .unwrap();
    assert!(!cmd.damped);
    let plain = Controller::<F2, 3, 4>::from_spec()
        .unwrap()
        .tick(&x.measurement(), &x.reference())
        .unwrap();
    assert_eq!(cmd, plain);
    // And a threshold above this σ̂ makes the same configuration an error.
    let s = F2Builder::default()
        .singularity_threshold(1.5 * cmd.sigma)
        .build()
        .unwrap();
    match Controller::<F2, 3, 4>::new(s).tick(&x.measurement(), &x.reference()) {
        Err(ControlError::NearSingular { sigma, threshold }) => {
            assert_eq!(sigma, cmd.sigma);
            assert_eq!(threshold, 1.5 * cmd.sigma);
        }
        other => panic!("{other:?}"),
    }
}

// ---------------------------------------------------------------------------------------------
// 6. Non-finite and out-of-range inputs
// ---------------------------------------------------------------------------------------------

/// Out of range: |e_i| > max_deflection (0.03), |θ̇_i| > max_joint_rate (5) are typed errors
/// that leave the state, and the limits themselves are admissible.
fn out_of_range_is_a_typed_error(c: &mut Controller<F2, 3, 4>, x: &Inputs) {
    let (state, e_bar) = (*c.state(), *c.e_bar());
    for index in 0..4 {
        for value in [0.0300001, -0.035, 0.5, 1e300] {
            let mut y = x.clone();
            y.e[index] = value;
            assert_eq!(
                c.tick(&y.measurement(), &y.reference()),
                Err(ControlError::OutOfRange {
                    signal: Signal::E,
                    index,
                    value,
                    limit: 0.03
                })
            );
            assert_eq!(*c.state(), state);
            assert_eq!(*c.e_bar(), e_bar);
        }
        let mut y = x.clone();
        y.e[index] = -0.03;
        let mut probe = c.clone();
        assert!(
            probe.tick(&y.measurement(), &y.reference()).is_ok(),
            "|e| = limit is admissible"
        );
    }
    for index in 0..3 {
        for value in [5.000001, -6.0, 1e10] {
            let mut y = x.clone();
            y.theta_dot[index] = value;
            assert_eq!(
                c.tick(&y.measurement(), &y.reference()),
                Err(ControlError::OutOfRange {
                    signal: Signal::ThetaDot,
                    index,
                    value,
                    limit: 5.0
                })
            );
            assert_eq!(*c.state(), state);
        }
    }
}

#[test]
fn bad_inputs_are_typed_errors_and_leave_the_state() {
    let x = held_inputs();
    let s0: State<3, 4> = x.state();
    let settings = F2Builder::default()
        .max_deflection(0.03)
        .max_joint_rate(5.0)
        .build()
        .unwrap();
    let mut c = Controller::<F2, 3, 4>::new(settings);
    c.set_state(s0);
    // One good tick first (so that ē and the state are non-trivial), then remember.
    c.tick(&x.measurement(), &x.reference()).unwrap();
    let state = *c.state();
    let e_bar = *c.e_bar();
    assert_ne!(e_bar, SVector::<f64, 4>::zeros());
    let mut twin = c.clone();
    let good = twin.tick(&x.measurement(), &x.reference()).unwrap();
    let mut checked = 0;

    type Field = fn(&mut Inputs) -> &mut Vec<f64>;
    let fields: [(Signal, Field); 6] = [
        (Signal::Theta, |x| &mut x.theta),
        (Signal::E, |x| &mut x.e),
        (Signal::ThetaDot, |x| &mut x.theta_dot),
        (Signal::P, |x| &mut x.p_d),
        (Signal::PDot, |x| &mut x.p_d_dot),
        (Signal::PDdot, |x| &mut x.p_d_ddot),
    ];
    for (signal, field) in fields {
        let n = field(&mut x.clone()).len();
        for index in 0..n {
            for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -f64::NAN] {
                let mut y = x.clone();
                field(&mut y)[index] = bad;
                let r = c.tick(&y.measurement(), &y.reference());
                assert_eq!(
                    r,
                    Err(ControlError::NonFinite { signal, index }),
                    "{}[{index}] = {bad}",
                    signal.name()
                );
                assert_eq!(*c.state(), state);
                assert_eq!(*c.e_bar(), e_bar);
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 4 * (3 + 4 + 3 + 3 + 3 + 3));
    // Several bad entries: the first in the order θ, e, θ̇, p_d, ṗ_d, p̈_d, then by index.
    let mut y = x.clone();
    y.p_d_ddot[0] = f64::NAN;
    y.e[3] = f64::INFINITY;
    y.e[1] = f64::NAN;
    assert_eq!(
        c.tick(&y.measurement(), &y.reference()),
        Err(ControlError::NonFinite {
            signal: Signal::E,
            index: 1
        })
    );

    out_of_range_is_a_typed_error(&mut c, &x);
    // The default limit on e is 0.1 m.
    let mut d = Controller::<F2, 3, 4>::from_spec().unwrap();
    let mut y = x.clone();
    y.e[2] = 0.11;
    assert_eq!(
        d.tick(&y.measurement(), &y.reference()),
        Err(ControlError::OutOfRange {
            signal: Signal::E,
            index: 2,
            value: 0.11,
            limit: 0.1
        })
    );

    // After all these failures the controller behaves as its untouched twin.
    let after = c.tick(&x.measurement(), &x.reference()).unwrap();
    assert_eq!(after, good);
    assert_eq!(c.state(), twin.state());
}

// ---------------------------------------------------------------------------------------------
// 7. Any f64 input: Ok with a finite command, or Err; never a panic
// ---------------------------------------------------------------------------------------------

#[derive(Clone, Debug)]
struct Raw {
    theta: Vec<f64>,
    e: Vec<f64>,
    theta_dot: Vec<f64>,
    p: Vec<f64>,
    p_dot: Vec<f64>,
    p_ddot: Vec<f64>,
}

fn raw(nr: usize, nf: usize, x: impl Strategy<Value = f64> + Clone) -> impl Strategy<Value = Raw> {
    let v = |n| proptest::collection::vec(x.clone(), n);
    (v(nr), v(nf), v(nr), v(nr), v(nr), v(nr)).prop_map(
        |(theta, e, theta_dot, p, p_dot, p_ddot)| Raw {
            theta,
            e,
            theta_dot,
            p,
            p_dot,
            p_ddot,
        },
    )
}

/// Each entry: mostly plausible, sometimes any f64 at all (NaN, ±inf, subnormal, huge).
fn mixed(plausible: f64) -> BoxedStrategy<f64> {
    prop_oneof![
        6 => -plausible..=plausible,
        1 => prop::num::f64::ANY,
        1 => prop::num::f64::NORMAL,
        1 => Just(0.0),
    ]
    .boxed()
}

fn check_any_tick<A, const NR: usize, const NF: usize>(
    c: &mut Controller<A, NR, NF>,
    x: &Raw,
    tally: &Tally,
) -> Result<(), TestCaseError>
where
    A: ControlModel<NR, NF>,
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    let m = flebot_runtime::controller::Measurement::<NR, NF> {
        theta: ctl::sv(&x.theta),
        e: ctl::sv(&x.e),
        theta_dot: ctl::sv(&x.theta_dot),
    };
    let r = flebot_runtime::controller::Reference::<NR> {
        p: ctl::sv(&x.p),
        p_dot: ctl::sv(&x.p_dot),
        p_ddot: ctl::sv(&x.p_ddot),
    };
    let before = *c.state();
    let limit = c.settings().voltage_limit;
    match c.tick(&m, &r) {
        Ok(Command {
            v_ref,
            v_refg,
            v_reff,
            sigma,
            saturated,
            ..
        }) => {
            Tally::bump(&tally.ok);
            if saturated {
                Tally::bump(&tally.saturated);
            }
            prop_assert!(
                v_ref
                    .iter()
                    .chain(&v_refg)
                    .chain(&v_reff)
                    .all(|v| v.is_finite()),
                "non-finite command {v_ref} {v_refg} {v_reff}"
            );
            prop_assert!(sigma.is_finite() && sigma >= 0.0, "σ̂ = {sigma}");
            prop_assert!(v_ref.iter().all(|v| v.abs() <= limit));
            let s = c.state();
            prop_assert!(
                s.z.iter().chain(&s.chi1).all(|v| v.is_finite()),
                "non-finite state {s:?}"
            );
            prop_assert!(c.e_bar().iter().all(|v| v.is_finite()));
        }
        Err(_) => {
            Tally::bump(&tally.err);
            prop_assert_eq!(*c.state(), before, "a failed tick changed the state");
        }
    }
    Ok(())
}

fn property_7<A, const NR: usize, const NF: usize>(name: &str, plausible_theta: f64)
where
    A: ControlModel<NR, NF>,
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    // Every entry from the whole f64 range.
    let tally = Tally::default();
    let any_f64 = prop::num::f64::ANY;
    check(&format!("{name}: ANY"), raw(NR, NF, any_f64), |_, x| {
        let mut c = Controller::<A, NR, NF>::from_spec().unwrap();
        check_any_tick(&mut c, &x, &tally)
    });
    tally.print(&format!("{name}: ANY"));

    // Mixed: plausible entries with any-f64 entries among them, under several settings, as
    // sequences of ticks on one controller (so the state carries over).
    let tally = Tally::default();
    let ticks = proptest::collection::vec(
        (
            raw(NR, NF, mixed(plausible_theta)),
            raw(NR, NF, mixed(0.03)),
            raw(NR, NF, mixed(3.0)),
        )
            .prop_map(|(a, b, c)| Raw {
                theta: a.theta,
                e: b.e,
                theta_dot: c.theta_dot,
                p: a.p,
                p_dot: b.p_dot,
                p_ddot: c.p_ddot,
            }),
        1..8,
    );
    let policy = prop_oneof![
        Just(SingularityPolicy::Error),
        (1e-4..1.0f64).prop_map(|damping| SingularityPolicy::DampedLeastSquares { damping }),
    ];
    let settings = (
        policy,
        prop_oneof![Just(f64::INFINITY), 0.01..50.0f64],
        any::<bool>(),
        any::<bool>(),
        prop_oneof![Just(None), (1e-4..0.05f64).prop_map(Some)],
    );
    check(
        &format!("{name}: mixed"),
        (ticks, settings),
        |_, (ticks, (policy, limit, paper, gravity, ts))| {
            let mut b = SettingsBuilder::<A, NR, NF>::default()
                .singularity_policy(policy)
                .voltage_limit(limit)
                .paper(|p| PaperLaw {
                    gains: if paper {
                        GainLaw::Paper
                    } else {
                        GainLaw::Physical
                    },
                    ebar: if gravity {
                        Ebar::Gravity
                    } else {
                        Ebar::default()
                    },
                    ..p
                });
            if let Some(ts) = ts {
                b = b.ts(ts);
            }
            let mut c = Controller::<A, NR, NF>::new(b.build().unwrap());
            for x in &ticks {
                check_any_tick(&mut c, x, &tally)?;
            }
            Ok(())
        },
    );
    tally.print(&format!("{name}: mixed"));
    assert!(
        tally.ok.get() >= 50,
        "the mixed strategy reaches the Ok path too rarely"
    );
    assert!(
        tally.err.get() >= 50,
        "the mixed strategy reaches the Err path too rarely"
    );
}

#[test]
fn flebot2_any_input_never_panics_nor_emits_non_finite() {
    property_7::<F2, 3, 4>("flebot2 any f64", 2.0);
}

#[test]
fn planar2_any_input_never_panics_nor_emits_non_finite() {
    property_7::<P2, 2, 1>("planar2 any f64", 3.0);
}

/// Extreme but finite inputs that make the arithmetic overflow come back as an error.
#[test]
fn overflowing_arithmetic_is_an_error() {
    let x = held_inputs();
    let mut c = Controller::<F2, 3, 4>::from_spec().unwrap();
    let s0 = *c.state();
    for (k, v) in [(0, 1e308), (1, -1e308), (2, f64::MAX)] {
        let mut y = x.clone();
        y.p_d_ddot[k] = v;
        assert_eq!(
            c.tick(&y.measurement(), &y.reference()),
            Err(ControlError::NonFiniteCommand)
        );
        let mut y = x.clone();
        y.p_d[k] = v;
        assert_eq!(
            c.tick(&y.measurement(), &y.reference()),
            Err(ControlError::NonFiniteCommand)
        );
        assert_eq!(*c.state(), s0);
    }
}
