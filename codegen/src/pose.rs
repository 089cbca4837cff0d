//! A pose task's quantities (issue 26; docs/DESIGN.md 3e): the chain's tip frame as the task,
//! its origin p and rotation R at (θ, e), its pose Jacobians `[J_v; J_ω]` (the twist of the
//! frame in the base frame, `ω` with `[ω]× = Ṙ Rᵀ`: not the derivative of any coordinates)
//! and its twist acceleration at q̈ = 0 with e = 0, ė = 0 (the `J̇ q̇` of eq (18)'s slow
//! motion).
//!
//! On the recursive path the rotation terms come from the links' spatial frames
//! (`recursive.rs`, `Tree::tip_rotation`); otherwise from the loader's definition `R_<tip>` of
//! the tip frame, differentiated here: column k of J_ω is `vee(∂R/∂q_k Rᵀ)`. The two agree
//! on every spec both apply to (`codegen/tests/generator/pose.rs`).

use std::collections::HashMap;

use crate::diff::Differentiator;
use crate::ir::{Graph, Id};
use crate::linalg::Mat;

/// The pose task's quantities of one spec.
#[derive(Clone, Debug)]
pub(crate) struct Pose {
    /// The tip frame's origin (3) and rotation (3 × 3, its axes as columns) at (θ, e).
    pub p: Mat,
    pub r: Mat,
    /// `[J_v; J_ω]` of the joints (6 × n_r) and of the deflections (6 × n_f) at (θ, e).
    pub j_theta: Mat,
    pub j_e: Mat,
    /// `[a; α]` of the tip frame at q̈ = 0, e = 0, ė = 0 (6 × 1).
    pub bias: Mat,
}

/// The angular rows of a rotation's Jacobian in the base frame (the spatial angular
/// velocity): column k is `vee(∂R/∂q_k Rᵀ)`, since `[ω]× = Ṙ Rᵀ` (R row-major, 9 ids).
pub(crate) fn spatial_angular_jacobian(
    g: &mut Graph,
    r: &[Id],
    diffs: &mut [Differentiator],
) -> Mat {
    let rm = Mat::new(3, 3, r.to_vec());
    let rt = rm.transpose();
    let n_q = diffs.len();
    let mut j = Mat::zeros(g, 3, n_q);
    for (k, d) in diffs.iter_mut().enumerate() {
        let dr: Vec<Id> = r.iter().map(|&x| d.diff(g, x)).collect();
        let w = Mat::new(3, 3, dr).mul(g, &rt);
        j.set(0, k, w.at(2, 1));
        j.set(1, k, w.at(0, 2));
        j.set(2, k, w.at(1, 0));
    }
    j
}

/// `J̇_ω θ̇` at e = 0 from the angular rows of the joints' Jacobian (ė = 0, q̈ = 0):
/// `Σ_k ∂(J_ω θ̇)/∂θ_k θ̇_k`, then e = 0 (`e_zero`).
pub(crate) fn angular_bias<S: std::hash::BuildHasher>(
    g: &mut Graph,
    j_w_theta: &Mat,
    theta_dot: &[Id],
    theta_diffs: &mut [Differentiator],
    e_zero: &HashMap<u32, Id, S>,
) -> Vec<Id> {
    let w = j_w_theta.mul(g, &Mat::col(theta_dot.to_vec()));
    let mut out = Vec::with_capacity(3);
    for i in 0..3 {
        let mut acc = g.zero();
        for (dk, &td) in theta_diffs.iter_mut().zip(theta_dot) {
            let d = dk.diff(g, w.data[i]);
            let p = g.mul(d, td);
            acc = g.add(acc, p);
        }
        out.push(acc);
    }
    g.substitute(&out, e_zero)
}

/// The pose quantities from the tip's origin, rotation (row-major) and the rows of their
/// Jacobians (`j_v`, `j_w`: 3 × n_q each, q = [θ | e]), and the linear and angular bias
/// accelerations (3 each, at e = 0, ė = 0).
pub(crate) fn assemble(
    p: &[Id],
    r: &[Id],
    j_v: &Mat,
    j_w: &Mat,
    n_r: usize,
    bias_v: &[Id],
    bias_w: &[Id],
) -> Pose {
    let n_q = j_v.cols;
    let j = Mat::vstack(j_v, j_w);
    let mut bias = bias_v.to_vec();
    bias.extend_from_slice(bias_w);
    Pose {
        p: Mat::col(p.to_vec()),
        r: Mat::new(3, 3, r.to_vec()),
        j_theta: j.block(0, 6, 0, n_r),
        j_e: j.block(0, 6, n_r, n_q),
        bias: Mat::col(bias),
    }
}
