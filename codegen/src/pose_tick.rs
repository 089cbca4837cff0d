//! The pose law's generated tick (issue 26; docs/DESIGN.md 3e), `pose_tick`: the part of the
//! runtime's `PoseController::tick` that is straight-line algebra on fixed sizes, from the
//! model terms (the outputs of `pose_terms`, read from `y`) to the commands. The runtime
//! keeps what branches or iterates: the input checks, the catch-up blend, the SO(3) log map
//! and `J_r(φ)` (passed in: both branch near the identity and a half turn), the full law's
//! design (Smith doubling, passed in as its gains and ZOH blocks), the singularity test,
//! the driver limit, the conditional integration and the bound's decision.
//!
//! - `A = J W⁻¹ Jᵀ` by LDLᵀ (its pivots guarded), `A⁻¹` from it, `σ̂ = ‖A⁻¹‖_F^(−½)`,
//!   `J⁺ y = W⁻¹ Jᵀ (A⁻¹ y)` for each vector it maps;
//! - `err = [p_r − p; φ]`, `u = [ṗ_r + K_P,p e_p + K_I,p z_p; Eᵀω_r + J_r(K_P,o φ + K_I,o z_o)]`;
//! - ē of eq (18): `K22 ē = −(g2 + eq18·(M21 J⁺(ẍ − J̇q̇) + h2))`, `ẍ = [p̈_r; α_r]
//!   + commanded·(K_P([ṗ_r; ω_r] − J θ̇) + K_I err)` (LDLᵀ), and its filtered rate;
//! - `θ̇_g = J⁺(u − J_e ē̇)`, `V_refg = Ω ∘ θ̇_g` (six joints at most: no posture term);
//! - `χ2 = e − ē`, `u_f = −(K1 χ1 + K2 χ2)`, `χ1' = A_d,11 χ1 + A_d,12 χ2 + B_d,1 u_f`,
//!   `V_reff = Ω ∘ u_f`;
//! - the integrator bound's voltages, by linearity (as `control_tick`'s).

use crate::ir::{Graph, Id};
use crate::linalg::{ldlt_solve, Guard, Mat};

/// Most joints for which the pose tick is generated (docs/DESIGN.md 3e: where it pays). Six:
/// on the flexible Panda (seven joints, a posture) it saved 6.7 % of the tick's instructions
/// but grew the module by 113 kB to 664 kB, past the 600 kB build budget of a flexible 7-joint
/// arm (issue 25); with a square J there is no posture term in it either.
pub const MAX_POSE_TICK_JOINTS: usize = 6;

/// The pose tick's arguments, read from `y` (every setting an argument).
struct Args {
    p: Mat,
    jt: Mat,
    je: Mat,
    m21: Mat,
    k22: Mat,
    g2: Mat,
    h2: Mat,
    bias: Mat,
    p_r: Mat,
    pd_r: Mat,
    pdd_r: Mat,
    w_r: Mat,
    a_r: Mat,
    w_e: Mat,
    phi: Mat,
    jr: Mat,
    z: Mat,
    chi1: Mat,
    e_bar_prev: Mat,
    rate_prev: Mat,
    rate_on: Id,
    rate_gain: Id,
    k1: Mat,
    k2: Mat,
    ad_a: Mat,
    ad_b: Mat,
    bd_top: Mat,
    kp: Mat,
    ki: Mat,
    omega: Mat,
    inv_w: Mat,
    ts: Id,
    eq18: Id,
    commanded: Id,
}

/// The fields of the pose tick's input argument as IR variables: `mat(g, field, rows, cols)`
/// and `scalar(g, field)` (the derivation's `arg_mat` and `arg_scalar` of `y`).
pub(crate) struct Fields<'a> {
    pub mat: &'a dyn Fn(&mut Graph, &str, usize, usize) -> Mat,
    pub scalar: &'a dyn Fn(&mut Graph, &str) -> Id,
}

impl Args {
    fn new(g: &mut Graph, n_r: usize, n_f: usize, y: &Fields<'_>) -> Args {
        let m = |g: &mut Graph, f: &str, r: usize, c: usize| (y.mat)(g, f, r, c);
        let s = |g: &mut Graph, f: &str| (y.scalar)(g, f);
        Args {
            p: m(g, "p", 3, 1),
            jt: m(g, "j_theta", 6, n_r),
            je: m(g, "j_e", 6, n_f),
            m21: m(g, "m21_0", n_f, n_r),
            k22: m(g, "k22_0", n_f, n_f),
            g2: m(g, "g2_0", n_f, 1),
            h2: m(g, "h2_0", n_f, 1),
            bias: m(g, "bias", 6, 1),
            p_r: m(g, "p_r", 3, 1),
            pd_r: m(g, "p_dot_r", 3, 1),
            pdd_r: m(g, "p_ddot_r", 3, 1),
            w_r: m(g, "omega_r", 3, 1),
            a_r: m(g, "alpha_r", 3, 1),
            w_e: m(g, "omega_e", 3, 1),
            phi: m(g, "phi", 3, 1),
            jr: m(g, "jr", 3, 3),
            z: m(g, "z", 6, 1),
            chi1: m(g, "chi1", n_f, 1),
            e_bar_prev: m(g, "e_bar_prev", n_f, 1),
            rate_prev: m(g, "e_bar_rate_prev", n_f, 1),
            rate_on: s(g, "rate_on"),
            rate_gain: s(g, "rate_gain"),
            k1: m(g, "k1", n_r, n_f),
            k2: m(g, "k2", n_r, n_f),
            ad_a: m(g, "ad_a", n_f, n_f),
            ad_b: m(g, "ad_b", n_f, n_f),
            bd_top: m(g, "bd_top", n_f, n_r),
            kp: m(g, "kp", 6, 1),
            ki: m(g, "ki", 6, 1),
            omega: m(g, "omega", n_r, 1),
            inv_w: m(g, "inv_weights", n_r, 1),
            ts: s(g, "ts"),
            eq18: s(g, "eq18"),
            commanded: s(g, "commanded"),
        }
    }
}

/// `[a; b]` of two 3-vectors.
fn stack(a: &Mat, b: &Mat) -> Mat {
    Mat::vstack(a, b)
}

/// `y ↦ J⁺ y = W⁻¹Jᵀ (J W⁻¹ Jᵀ)⁻¹ y`: `W⁻¹Jᵀ` and the inverse `(J W⁻¹ Jᵀ)⁻¹` (symmetric,
/// from its LDLᵀ: `L⁻ᵀ D⁻¹ L⁻¹`), applied to each vector rather than multiplied out (fewer
/// operations for the four vectors a tick maps).
struct PseudoInverse {
    wjt: Mat,
    inv: Mat,
}

impl PseudoInverse {
    fn apply(&self, g: &mut Graph, y: &Mat) -> Mat {
        let w = self.inv.mul(g, y);
        self.wjt.mul(g, &w)
    }
}

/// The inverse of a symmetric positive definite A from its LDLᵀ (pivots guarded):
/// `X = L⁻¹` (unit lower triangular), `(A⁻¹)_ij = Σ_k X_ki X_kj / d_k`, each entry once.
fn symmetric_inverse(
    g: &mut Graph,
    a: &Mat,
    name: &str,
    guards: &mut Vec<Guard>,
) -> Result<Mat, String> {
    let n = a.rows;
    let (l, inv_d) = crate::linalg::ldlt_factor(g, a, None, name, guards)?;
    let (zero, one) = (g.zero(), g.constant(1.0));
    // X = L⁻¹, row-major: X_jj = 1, X_ij = −Σ_{k=j}^{i−1} L_ik X_kj.
    let mut x = vec![zero; n * n];
    for j in 0..n {
        x[j * n + j] = one;
        for i in j + 1..n {
            let mut s = g.zero();
            for k in j..i {
                let t = g.mul(l[i * n + k], x[k * n + j]);
                s = g.sub(s, t);
            }
            x[i * n + j] = s;
        }
    }
    let mut inv = Mat::zeros(g, n, n);
    for i in 0..n {
        for j in i..n {
            let mut s = g.zero();
            for k in j..n {
                let t = g.mul(x[k * n + i], x[k * n + j]);
                let t = g.mul(t, inv_d[k]);
                s = g.add(s, t);
            }
            inv.set(i, j, s);
            inv.set(j, i, s);
        }
    }
    Ok(inv)
}

/// `J⁺` and `σ̂ = ‖(J W⁻¹ Jᵀ)⁻¹‖_F^(−½)`.
fn pseudo_inverse(
    g: &mut Graph,
    a: &Args,
    guards: &mut Vec<Guard>,
) -> Result<(PseudoInverse, Id), String> {
    let n_r = a.jt.cols;
    let mut wjt = a.jt.transpose();
    for r in 0..n_r {
        for c in 0..6 {
            let v = g.mul(a.inv_w.at(r, 0), wjt.at(r, c));
            wjt.set(r, c, v);
        }
    }
    let jwj = a.jt.mul(g, &wjt);
    let inv = symmetric_inverse(g, &jwj, "J W^-1 J^T", guards)?;
    let mut sq = g.zero();
    for i in 0..6 {
        for j in i..6 {
            let x = inv.at(i, j);
            let x2 = g.mul(x, x);
            // An entry off the diagonal counts twice.
            let x2 = if i == j { x2 } else { g.add(x2, x2) };
            sq = g.add(sq, x2);
        }
    }
    let norm = g.sqrt(sq);
    let root = g.sqrt(norm);
    let one = g.constant(1.0);
    let sigma = g.div(one, root);
    Ok((PseudoInverse { wjt, inv }, sigma))
}

/// The pose tick's outputs (in the table's order), its pivots and its named sections.
pub(crate) type PoseTick = (Vec<Mat>, Vec<Guard>, Vec<(&'static str, Vec<Id>)>);

/// The pose tick: its outputs in the table's order, its pivots and its sections.
pub(crate) fn pose_tick(
    g: &mut Graph,
    theta: &[Id],
    e: &[Id],
    theta_dot: &[Id],
    y: &Fields<'_>,
) -> Result<PoseTick, String> {
    let (n_r, n_f) = (theta.len(), e.len());
    let a = Args::new(g, n_r, n_f, y);
    let mut guards = Vec::new();
    let (pinv, sigma) = pseudo_inverse(g, &a, &mut guards)?;
    // The gross-motion twist on SO(3).
    let e_p = a.p_r.sub(g, &a.p);
    let err = stack(&e_p, &a.phi);
    let pi = a.kp.hadamard(g, &err);
    let ki_z = a.ki.hadamard(g, &a.z);
    let pi = pi.add(g, &ki_z);
    let lin = a.pd_r.add(g, &pi.block(0, 3, 0, 1));
    let jr_pi = a.jr.mul(g, &pi.block(3, 6, 0, 1));
    let ang = a.w_e.add(g, &jr_pi);
    let u = stack(&lin, &ang);
    // ē of eq (18) and its rate.
    let qd = Mat::col(theta_dot.to_vec());
    let twist = a.jt.mul(g, &qd);
    let v_r = stack(&a.pd_r, &a.w_r).sub(g, &twist);
    let kp_v = a.kp.hadamard(g, &v_r);
    let ki_err = a.ki.hadamard(g, &err);
    let extra = kp_v.add(g, &ki_err).scale(g, a.commanded);
    let acc = stack(&a.pdd_r, &a.a_r).add(g, &extra).sub(g, &a.bias);
    let qdd = pinv.apply(g, &acc);
    let motion = a.m21.mul(g, &qdd).add(g, &a.h2).scale(g, a.eq18);
    let load = a.g2.add(g, &motion);
    let e_bar = ldlt_solve(g, &a.k22, &load, "K22(theta, 0)", &mut guards)?.neg(g);
    let one = g.constant(1.0);
    let inv_ts = g.div(one, a.ts);
    let raw = e_bar.sub(g, &a.e_bar_prev).scale(g, inv_ts);
    let step = raw.sub(g, &a.rate_prev).scale(g, a.rate_gain);
    let rate = a.rate_prev.add(g, &step).scale(g, a.rate_on);
    // The gross-motion command.
    let je_rate = a.je.mul(g, &rate);
    let u = u.sub(g, &je_rate);
    let qd_cmd = pinv.apply(g, &u);
    let v_refg = a.omega.hadamard(g, &qd_cmd);
    // The full law's vibration command and χ1's next value.
    let chi2 = Mat::col(e.to_vec()).sub(g, &e_bar);
    let k1_chi1 = a.k1.mul(g, &a.chi1);
    let k2_chi2 = a.k2.mul(g, &chi2);
    let u_f = k1_chi1.add(g, &k2_chi2).neg(g);
    let (ad_chi1, ad_chi2) = (a.ad_a.mul(g, &a.chi1), a.ad_b.mul(g, &chi2));
    let bd_u = a.bd_top.mul(g, &u_f);
    let chi1_next = ad_chi1.add(g, &ad_chi2).add(g, &bd_u);
    let v_reff = a.omega.hadamard(g, &u_f);
    // The integrator bound's voltages.
    let z_volt = |g: &mut Graph, d: &Mat| {
        let w = a.ki.hadamard(g, d);
        let o = a.jr.mul(g, &w.block(3, 6, 0, 1));
        let w = stack(&w.block(0, 3, 0, 1), &o);
        let q = pinv.apply(g, &w);
        a.omega.hadamard(g, &q)
    };
    let vz_held = z_volt(g, &a.z);
    let err_ts = err.scale(g, a.ts);
    let vz_step = z_volt(g, &err_ts);
    let vchi_held = a.omega.hadamard(g, &k1_chi1);
    let dchi = chi1_next.sub(g, &a.chi1);
    let k1_dchi = a.k1.mul(g, &dchi);
    let vchi_step = a.omega.hadamard(g, &k1_dchi);
    let sec = |label: &'static str, mats: &[&Mat]| {
        let roots = mats.iter().flat_map(|m| m.data.iter().copied()).collect();
        (label, roots)
    };
    let sections = vec![
        sec("(J W⁻¹ Jᵀ)⁻¹ by LDLᵀ", &[&pinv.inv]),
        sec("σ̂ = ‖(J W⁻¹ Jᵀ)⁻¹‖_F^(−½)", &[&Mat::col(vec![sigma])]),
        sec(
            "ē of eq (18): K22(θ, 0) ē = −(g2 + M21 θ̈̄ + h2), LDLᵀ",
            &[&e_bar],
        ),
        sec("V_refg = Ω ∘ J⁺ (u − J_e ē̇)", &[&v_refg]),
        sec("V_reff = Ω ∘ u_f, u_f = −(K1 χ1 + K2 χ2)", &[&v_reff]),
    ];
    let outputs = vec![
        v_refg,
        v_reff,
        err,
        chi1_next,
        e_bar,
        rate,
        Mat::col(vec![sigma]),
        vz_held,
        vz_step,
        vchi_held,
        vchi_step,
    ];
    Ok((outputs, guards, sections))
}
