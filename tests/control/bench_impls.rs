//! The implementations the benchmarks time (benches/common/mod.rs) compute the same thing as
//! the generated code, so that the benchmarks compare equal work: every tick implementation
//! gives the runtime controller's command and next state to 1e-9 (relative to max(1, |x|)),
//! and each general model function gives the generated one to its own method's accuracy.

use crate::bench as common;

use common::*;
use nalgebra::{DMatrix, SMatrix};

/// max |a − b| / max(1, |b|_∞).
fn rel<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) -> f64 {
    (a - b).amax() / b.amax().max(1.0)
}

fn rel_d(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    (a - b).amax() / b.amax().max(1.0)
}

fn check_out(what: &str, i: usize, got: &Out, want: &Out, worst: &mut f64) {
    let errs = [
        ("v_ref", rel(&got.v_ref, &want.v_ref)),
        ("v_refg", rel(&got.v_refg, &want.v_refg)),
        ("v_reff", rel(&got.v_reff, &want.v_reff)),
        ("e_bar", rel(&got.e_bar, &want.e_bar)),
        ("z", rel(&got.z, &want.z)),
        ("chi1", rel(&got.chi1, &want.chi1)),
        (
            "sigma",
            (got.sigma - want.sigma).abs() / want.sigma.max(1.0),
        ),
    ];
    for (name, e) in errs {
        *worst = worst.max(e);
        assert!(
            e <= 1e-9,
            "{what}, case {i}: {name} differs by {e:e}\n got  {got:?}\n want {want:?}"
        );
    }
    assert_eq!(got.saturated, want.saturated, "{what}, case {i}: saturated");
}

#[test]
fn tick_implementations_agree_with_generated() {
    let cases = cases(64, 0x5EED);
    let mut gen: Generated = Generated::new();
    let law = gen.law();
    let stat = Static { law };
    let dynm = Dynamic::new(&law);
    let mut interp = Interp::new(&law);
    let (mut ws, mut wd, mut wi) = (0.0f64, 0.0f64, 0.0f64);
    let mut vmax = 0.0f64;
    let mut saturated = 0;
    for (i, c) in cases.iter().enumerate() {
        let want = gen.out(c).expect("generated tick");
        vmax = vmax.max(want.v_ref.amax());
        saturated += want.saturated as usize;
        let s = stat.tick(c).expect("static tick");
        check_out("nalgebra_static", i, &s, &want, &mut ws);
        let d = dynm.tick(c).expect("dynamic tick").to_out();
        check_out("nalgebra_dynamic", i, &d, &want, &mut wd);
        let it = interp.tick(c).expect("interpreter tick").to_out();
        check_out("interpreter", i, &it, &want, &mut wi);
    }
    println!("worst relative differences to generated: static {ws:.2e}, dynamic {wd:.2e}, interpreter {wi:.2e} (|v_ref| up to {vmax:.3} V, {saturated} of {} ticks at the driver limit)", cases.len());
    // The commands are not trivially small: the vibration part matters.
    assert!(vmax > 0.1, "the cases exercise the law (|v_ref| ≤ {vmax})");
}

#[test]
fn general_model_functions_agree_with_generated() {
    let inertia = Inertia::flebot2();
    let gen: Generated = Generated::new();
    let dlaw = DynLaw::of(&gen.law());
    for (i, (th, e, td, ed)) in states(16, 0xF00D).iter().enumerate() {
        // Mass matrix: Σ m JᵀJ with central-difference body Jacobians.
        let mg = mass_matrix_general(&inertia, th, e);
        let mf = mass_full(&nalgebra::DVector::from_iterator(
            NQ,
            th.iter().chain(e.iter()).copied(),
        ));
        let err = rel_d(&mg, &mf);
        assert!(err < 1e-8, "mass_matrix, case {i}: {err:e}");

        // Coriolis: central-difference ∂M/∂q.
        let (mut h1, mut h2) = (V3::zeros(), V4::zeros());
        flebot_models::flebot2::Model::default().coriolis(th, e, td, ed, &mut h1, &mut h2);
        let hg = coriolis_general(th, e, td, ed);
        let hw = nalgebra::DVector::from_iterator(NQ, h1.iter().chain(h2.iter()).copied());
        let err = (&hg - &hw).amax() / hw.amax().max(1.0);
        assert!(err < 1e-7, "coriolis, case {i}: {err:e}");

        // Jacobians: central differences of tip_position.
        let (mut j, mut je) = (M33::zeros(), M34::zeros());
        flebot_models::flebot2::Model::default().jacobians(th, e, &mut j, &mut je);
        let jg = jacobians_fd(th, e);
        let mut jw = DMatrix::<f64>::zeros(NR, NQ);
        jw.view_mut((0, 0), (NR, NR)).copy_from(&j);
        jw.view_mut((0, NR), (NR, NF)).copy_from(&je);
        let err = rel_d(&jg, &jw);
        assert!(err < 1e-8, "jacobians, case {i}: {err:e}");

        // R: SVD pseudo-inverse (exact methods: 1e-9).
        let mut r = M34::zeros();
        flebot_models::flebot2::Model::default()
            .r_matrix(th, &mut r)
            .expect("r_matrix");
        let rd = r_matrix_svd_dynamic(th).expect("svd");
        let rw = DMatrix::from_column_slice(NR, NF, r.as_slice());
        assert!(rel_d(&rd, &rw) < 1e-9, "r_matrix dynamic, case {i}");
        let rs = r_matrix_svd_static(th).expect("svd");
        assert!(rel(&rs, &r) < 1e-9, "r_matrix static, case {i}");

        // Gains, eq (46).
        let (mut k1, mut k2) = (M44::zeros(), M44::zeros());
        flebot_models::flebot2::Model::default().gains(th, &mut k1, &mut k2);
        let (g1, g2) = gains_general(&dlaw, th);
        let w1 = DMatrix::from_column_slice(NF, NF, k1.as_slice());
        let w2 = DMatrix::from_column_slice(NF, NF, k2.as_slice());
        assert!(rel_d(&g1, &w1) < 1e-9, "gains K1, case {i}");
        assert!(rel_d(&g2, &w2) < 1e-9, "gains K2, case {i}");
    }
}
