//! Physics invariants of the mass matrix.
//!
//! - (3) The generated M = [[M11, M12], [M21, M22]] is symmetric (1e-12 relative), positive
//!   definite (Cholesky succeeds, smallest eigenvalue > 0), and M21 == M12ᵀ exactly.
//! - (4) Mdot - 2C is skew-symmetric, with Mdot the Dual64 derivative of the interpreted mass
//!   matrix along q_dot and C_ij = sum_k Γ_ijk q_dot_k from the Christoffel symbols of dM/dq
//!   (Dual64, one coordinate at a time); and C q_dot equals the generated h (1e-12).

use crate::common;

use common::{check, eps, flebot2, planar2, state, Ctx, Region};
use nalgebra::DMatrix;
use proptest::test_runner::TestCaseError;

const TOL: f64 = 1e-12;

fn spd(c: &'static Ctx, r: Region, test: &str) {
    check(test, state(&r), |w, s| {
        let o = c.generated(&s).remove("mass_matrix").unwrap().unwrap();
        if o["M21"] != o["M12"].transpose() {
            return Err(TestCaseError::fail(format!(
                "M21 != M12ᵀ exactly:\n{}\n{}",
                o["M21"],
                o["M12"].transpose()
            )));
        }
        let m = Ctx::mass(&o);
        w.close("M - Mᵀ", &m.transpose(), &m, TOL)?;
        if m.clone().cholesky().is_none() {
            return Err(TestCaseError::fail(format!("Cholesky of M fails:\n{m}")));
        }
        let ev = m.clone().symmetric_eigen().eigenvalues;
        let (lo, hi) = (ev.min(), ev.max());
        w.record("1 / smallest eigenvalue of M", 1.0 / lo);
        w.record("condition number of M", hi / lo);
        if lo.is_nan() || lo <= 0.0 {
            return Err(TestCaseError::fail(format!("smallest eigenvalue {lo}")));
        }
        Ok(())
    });
}

/// dM/dq_k (k = 0..n) and Mdot along q_dot, by Dual64 on the interpreted `mass_matrix`.
fn mass_derivatives(c: &Ctx, s: &common::State) -> (Vec<DMatrix<f64>>, DMatrix<f64>) {
    let n = c.n_q();
    let full = |vars: &[num_dual::Dual64]| -> DMatrix<f64> {
        let out = c.run("mass_matrix", vars);
        let o = ["M11", "M12", "M21", "M22"]
            .iter()
            .map(|k| (k.to_string(), eps(&out[*k])))
            .collect();
        Ctx::mass(&o)
    };
    let dm: Vec<DMatrix<f64>> = (0..n).map(|k| full(&c.dual_vars_q(s, k))).collect();
    let mdot = full(&c.dual_vars(s, &s.q_dot(), &vec![0.0; n]));
    (dm, mdot)
}

fn skew(c: &'static Ctx, r: Region, test: &str) {
    let n = c.n_q();
    check(test, state(&r), |w, s| {
        let (dm, mdot) = mass_derivatives(c, &s);
        let qd = s.q_dot();
        // Γ_ijk = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i), C_ij = sum_k Γ_ijk qd_k.
        let mut cm = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                cm[(i, j)] = (0..n)
                    .map(|k| 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * qd[k])
                    .sum();
            }
        }
        let nmat: DMatrix<f64> = &mdot - &cm * 2.0;
        // N + Nᵀ = 0, relative to the scale of N.
        w.close("Mdot - 2C skew", &(-nmat.transpose()), &nmat, TOL)?;
        let qdv = DMatrix::from_column_slice(n, 1, &qd);
        w.close("C qd vs generated h", &(&cm * &qdv), &c.gen_h(&s), TOL)?;
        Ok(())
    });
}

#[test]
fn flebot2_mass_matrix_is_symmetric_positive_definite() {
    spd(flebot2(), common::flebot2_region(), "flebot2 M");
}

#[test]
fn planar2_mass_matrix_is_symmetric_positive_definite() {
    spd(planar2(), common::planar2_region(), "planar2 M");
}

#[test]
fn flebot2_mdot_minus_2c_is_skew() {
    skew(flebot2(), common::flebot2_region(), "flebot2 Mdot - 2C");
}

#[test]
fn planar2_mdot_minus_2c_is_skew() {
    skew(planar2(), common::planar2_region(), "planar2 Mdot - 2C");
}
