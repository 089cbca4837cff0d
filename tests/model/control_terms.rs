//! The controller quantities at (theta, e = 0) against general nalgebra algorithms.
//!
//! - (5) R (eq 56) and M21+ (eq 48) against the SVD pseudo-inverse of M21(theta, 0), 1e-10;
//! - (6) the eigenvalues of G - H [K1 K2] (eq 34-35, 46) are the spec's poles a_i ± b_i j,
//!   1e-8, in physical time and in the paper-literal variant (K22~), for both specs;
//! - (7) the gravity-only ē solves K22(theta, 0) ē = -g2(theta, 0), 1e-12.

use crate::common;

use common::{check, flebot2, planar2, rigid_state, Ctx, Region};
use nalgebra::{Complex, DMatrix};
use proptest::test_runner::TestCaseError;

const TOL_PINV: f64 = 1e-10;
const TOL_POLES: f64 = 1e-8;
const TOL_EBAR: f64 = 1e-12;

fn pseudo_inverse(c: &'static Ctx, r: Region, test: &str) {
    check(test, rigid_state(&r), |w, s| {
        let m21 = c.gen(&s, "mass_matrix", "M21");
        let m22 = c.gen(&s, "mass_matrix", "M22");
        let sv = m21.clone().singular_values();
        w.record("condition number of M21(theta, 0)", sv.max() / sv.min());
        let pinv = m21
            .clone()
            .pseudo_inverse(1e-14)
            .map_err(|e| TestCaseError::fail(e.to_string()))?;
        w.close(
            "M21_pinv",
            &c.gen(&s, "m21_pinv", "M21_pinv"),
            &pinv,
            TOL_PINV,
        )?;
        w.close("R", &c.gen(&s, "r_matrix", "R"), &(&pinv * &m22), TOL_PINV)?;
        Ok(())
    });
}

/// The designed poles of a spec, a ± b j per deflection.
fn designed(c: &Ctx) -> Vec<Complex<f64>> {
    c.spec
        .controller
        .poles
        .iter()
        .flat_map(|p| [Complex::new(p.re, p.im), Complex::new(p.re, -p.im)])
        .collect()
}

/// Match every expected pole to the nearest computed eigenvalue not yet used; the worst
/// distance relative to max(1, |expected|).
fn match_poles(expected: &[Complex<f64>], got: &[Complex<f64>]) -> f64 {
    assert_eq!(expected.len(), got.len());
    let mut used = vec![false; got.len()];
    let mut worst: f64 = 0.0;
    for x in expected {
        let (i, d) = got
            .iter()
            .enumerate()
            .filter(|(i, _)| !used[*i])
            .map(|(i, y)| (i, (y - x).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("as many eigenvalues as poles");
        used[i] = true;
        worst = worst.max(d / x.norm().max(1.0));
    }
    worst
}

fn closed_loop(c: &'static Ctx, r: Region, test: &str) {
    let nf = c.n_f;
    let expected = designed(c);
    assert_eq!(expected.len(), 2 * nf);
    check(test, rigid_state(&r), |w, s| {
        for (fast, gains) in [
            ("fast_subsystem", "gains"),
            ("fast_subsystem_paper", "gains_paper"),
        ] {
            let g = c.gen(&s, fast, "G");
            let h = c.gen(&s, fast, "H");
            let mut k = DMatrix::zeros(nf, 2 * nf);
            k.columns_mut(0, nf).copy_from(&c.gen(&s, gains, "K1"));
            k.columns_mut(nf, nf).copy_from(&c.gen(&s, gains, "K2"));
            let a = &g - &h * &k;
            let ev: Vec<Complex<f64>> = a.complex_eigenvalues().iter().copied().collect();
            let err = match_poles(&expected, &ev);
            w.record(&format!("poles of G - HK ({fast}, {gains})"), err);
            if err.is_nan() || err > TOL_POLES {
                return Err(TestCaseError::fail(format!(
                    "{fast}/{gains}: eigenvalues {ev:?} vs designed {expected:?} (error {err:e})"
                )));
            }
        }
        Ok(())
    });
}

fn e_bar(c: &'static Ctx, r: Region, test: &str) {
    check(test, rigid_state(&r), |w, s| {
        let eb = c.gen(&s, "e_bar_gravity", "e_bar");
        let k22 = c.gen(&s, "stiffness", "K22");
        let g2 = c.gen(&s, "gravity", "g2");
        let lhs = &k22 * &eb;
        let want = -&g2;
        // Scale: the larger of |g2| and the largest |K22_ij ē_j| sum (what can cancel).
        let terms = k22.abs() * eb.abs();
        let sc = common::scale(&g2).max(common::scale(&terms)).max(1.0);
        let err = common::scale(&(&lhs - &want)) / sc;
        w.record("K22 ē + g2", err);
        w.record("|ē|_inf (m)", common::scale(&eb));
        if err.is_nan() || err > TOL_EBAR {
            return Err(TestCaseError::fail(format!(
                "K22 ē = {lhs} but -g2 = {want} (relative error {err:e})"
            )));
        }
        Ok(())
    });
}

#[test]
fn flebot2_r_and_m21_pinv_match_svd_pseudo_inverse() {
    pseudo_inverse(flebot2(), common::flebot2_region(), "flebot2 M21+");
}

#[test]
fn planar2_r_and_m21_pinv_match_svd_pseudo_inverse() {
    pseudo_inverse(planar2(), common::planar2_region(), "planar2 M21+");
}

#[test]
fn flebot2_closed_loop_poles_are_the_designed_ones() {
    closed_loop(flebot2(), common::flebot2_region(), "flebot2 poles");
}

#[test]
fn planar2_closed_loop_poles_are_the_designed_ones() {
    closed_loop(planar2(), common::planar2_region(), "planar2 poles");
}

#[test]
fn flebot2_e_bar_gravity_balances_gravity() {
    e_bar(flebot2(), common::flebot2_region(), "flebot2 ē");
}

#[test]
fn planar2_e_bar_gravity_balances_gravity() {
    e_bar(planar2(), common::planar2_region(), "planar2 ē");
}
