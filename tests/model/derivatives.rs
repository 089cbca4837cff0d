//! (2) The symbolically differentiated quantities against dual-number derivatives of the
//! undifferentiated programs, evaluated by the interpreter on num-dual numbers (1e-12):
//! J_theta, J_e from Dual64 of `tip_position`; K22 from HyperDual64 of U; g1, g2 from Dual64
//! of V_g; the elastic force from Dual64 of U; and h (1e-9) against an independent
//! Lagrangian: M rebuilt from Dual64 Jacobians of `body_positions` plus the spec's rotor
//! inertias, dM/dq by HyperDual64, h_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) qd_j qd_k.
//!
//! Also: the working region of FLEBOT II is well conditioned (sigma_min(J_theta) bounded away
//! from 0), and the box first proposed for it is not.

use crate::common;

use common::{check, eps, flebot2, planar2, state, Ctx, Region};
use nalgebra::DMatrix;

const TOL: f64 = 1e-12;
const TOL_H: f64 = 1e-9;

/// [J_theta | J_e], column k = d tip / d q_k by one Dual64 evaluation of `tip_position`.
fn dual_jacobian(c: &Ctx, s: &common::State) -> DMatrix<f64> {
    let m = c.model.m;
    let mut j = DMatrix::zeros(m, c.n_q());
    for k in 0..c.n_q() {
        let out = c.run("tip_position", &c.dual_vars_q(s, k));
        j.set_column(k, &eps(&out["p"]).column(0));
    }
    j
}

fn kinematics_and_potentials(c: &'static Ctx, r: Region, test: &str) {
    let (n_r, n_f, n_q) = (c.n_r, c.n_f, c.n_q());
    check(test, state(&r), |w, s| {
        // Jacobians.
        let j = dual_jacobian(c, &s);
        w.close(
            "J_theta",
            &c.gen(&s, "jacobians", "J_theta"),
            &j.columns(0, n_r).into_owned(),
            TOL,
        )?;
        w.close(
            "J_e",
            &c.gen(&s, "jacobians", "J_e"),
            &j.columns(n_r, n_f).into_owned(),
            TOL,
        )?;

        // Gradients of U and V_g.
        let mut du = DMatrix::zeros(n_q, 1);
        let mut dv = DMatrix::zeros(n_q, 1);
        for k in 0..n_q {
            let out = c.run("potential", &c.dual_vars_q(&s, k));
            du[k] = out["U"].data[0].eps;
            dv[k] = out["V_g"].data[0].eps;
        }
        w.close(
            "g1",
            &c.gen(&s, "gravity", "g1"),
            &dv.rows(0, n_r).into_owned(),
            TOL,
        )?;
        w.close(
            "g2",
            &c.gen(&s, "gravity", "g2"),
            &dv.rows(n_r, n_f).into_owned(),
            TOL,
        )?;
        w.close(
            "u1 (dU/dtheta)",
            &c.gen(&s, "elastic_force", "u1"),
            &du.rows(0, n_r).into_owned(),
            TOL,
        )?;
        w.close(
            "u2 (dU/de)",
            &c.gen(&s, "elastic_force", "u2"),
            &du.rows(n_r, n_f).into_owned(),
            TOL,
        )?;

        // Hessian of U in e.
        let mut k22 = DMatrix::zeros(n_f, n_f);
        for i in 0..n_f {
            for jj in 0..n_f {
                let out = c.run("potential", &c.hyper_vars_q(&s, n_r + i, n_r + jj));
                k22[(i, jj)] = out["U"].data[0].eps1eps2;
            }
        }
        let k22_gen = c.gen(&s, "stiffness", "K22");
        w.close("K22", &k22_gen, &k22, TOL)?;
        let k = c.model.graph.as_const(c.model.k).expect("constant k");
        w.close(
            "K22_tilde",
            &c.gen(&s, "stiffness", "K22_tilde"),
            &(k22 / k),
            TOL,
        )?;
        Ok(())
    });
}

/// M and dM/dq_k of the lumped model, rebuilt from the body positions alone.
fn lagrangian_mass(c: &Ctx, s: &common::State) -> (DMatrix<f64>, Vec<DMatrix<f64>>) {
    let n = c.n_q();
    let m = c.model.m;
    let nb = c.spec.bodies.len();
    let masses: Vec<f64> = c.spec.bodies.iter().map(|b| c.constant(&b.mass)).collect();
    let rotors: Vec<f64> = c.spec.rotors.iter().map(|e| c.constant(e)).collect();
    // jac[b]: m x n; hess[b][k]: m x n with column j = d2 r_b / dq_j dq_k.
    let mut jac = vec![DMatrix::zeros(m, n); nb];
    let mut hess = vec![vec![DMatrix::zeros(m, n); n]; nb];
    for jj in 0..n {
        for kk in jj..n {
            let out = c.run("body_positions", &c.hyper_vars_q(s, jj, kk));
            let r = &out["r"]; // m x nb, one column per body
            for b in 0..nb {
                for a in 0..m {
                    let x = r.at(a, b);
                    if jj == kk {
                        jac[b][(a, jj)] = x.eps1;
                    }
                    hess[b][kk][(a, jj)] = x.eps1eps2;
                    hess[b][jj][(a, kk)] = x.eps1eps2;
                }
            }
        }
    }
    let mut mass = DMatrix::zeros(n, n);
    let mut dm = vec![DMatrix::zeros(n, n); n];
    for b in 0..nb {
        mass += masses[b] * jac[b].transpose() * &jac[b];
        for k in 0..n {
            let t = jac[b].transpose() * &hess[b][k];
            dm[k] += masses[b] * (&t + t.transpose());
        }
    }
    for (i, im) in rotors.iter().enumerate() {
        mass[(i, i)] += im;
    }
    (mass, dm)
}

fn coriolis_lagrangian(c: &'static Ctx, r: Region, test: &str) {
    let n = c.n_q();
    check(test, state(&r), |w, s| {
        let (mass, dm) = lagrangian_mass(c, &s);
        w.close("M (bodies) vs generated M", &c.gen_mass(&s), &mass, TOL)?;
        let qd = s.q_dot();
        let mut h = DMatrix::zeros(n, 1);
        for i in 0..n {
            let mut acc = 0.0;
            for j in 0..n {
                for k in 0..n {
                    acc += (dm[k][(i, j)] - 0.5 * dm[i][(j, k)]) * qd[j] * qd[k];
                }
            }
            h[i] = acc;
        }
        w.close("h", &c.gen_h(&s), &h, TOL_H)?;
        Ok(())
    });
}

#[test]
fn flebot2_kinematics_and_potentials_match_dual_numbers() {
    kinematics_and_potentials(flebot2(), common::flebot2_region(), "flebot2 derivatives");
}

#[test]
fn planar2_kinematics_and_potentials_match_dual_numbers() {
    kinematics_and_potentials(planar2(), common::planar2_region(), "planar2 derivatives");
}

#[test]
fn flebot2_coriolis_matches_lagrangian() {
    coriolis_lagrangian(flebot2(), common::flebot2_region(), "flebot2 h");
}

#[test]
fn planar2_coriolis_matches_lagrangian() {
    coriolis_lagrangian(planar2(), common::planar2_region(), "planar2 h");
}

/// Smallest singular value and condition number of J_theta over a grid of a region, at the
/// corners of the deflection box too.
fn conditioning(c: &Ctx, r: &Region) -> (f64, f64) {
    let mut smin = f64::INFINITY;
    let mut cond: f64 = 0.0;
    for s0 in common::grid(r, 9) {
        for sign in [-1.0, 0.0, 1.0] {
            let mut s = s0.clone();
            s.e = vec![sign * r.e_max; r.n_f];
            let j = c.gen(&s, "jacobians", "J_theta");
            let sv = j.singular_values();
            let (lo, hi) = (sv.min(), sv.max());
            smin = smin.min(lo);
            cond = cond.max(hi / lo);
        }
    }
    (smin, cond)
}

#[test]
fn working_region_is_well_conditioned() {
    let (smin, cond) = conditioning(flebot2(), &common::flebot2_region());
    println!("flebot2 region: sigma_min(J_theta) >= {smin:.4} m/rad, cond <= {cond:.1}");
    // Measured: sigma_min = 0.088 m/rad at theta2 = 0.9, theta3 = -1.5 with every e = -0.02 m
    // (r = 0.14 m at e = 0), largest condition number 11.5.
    assert!(
        smin >= 0.08 && cond <= 15.0,
        "sigma_min {smin}, cond {cond}"
    );
    // The box first proposed (theta2 in [0.5, 1.3], theta3 in [-1.8, -0.5]) contains the
    // shoulder singularity r = 0 (tip on the axis of joint 1).
    let (smin0, cond0) = conditioning(flebot2(), &common::flebot2_region_proposed());
    println!("proposed region: sigma_min(J_theta) >= {smin0:.4} m/rad, cond <= {cond0:.1}");
    assert!(
        smin0 < 0.05,
        "the proposed region was expected to reach the singularity"
    );
    let (smin2, cond2) = conditioning(planar2(), &common::planar2_region());
    println!("planar2 region: sigma_min(J_theta) >= {smin2:.4} m/rad, cond <= {cond2:.1}");
    assert!(
        smin2 >= 0.08 && cond2 <= 15.0,
        "sigma_min {smin2}, cond {cond2}"
    );
}
