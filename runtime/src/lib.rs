//! Generated, allocation-free model functions of the FLEBOT II arm (and of the planar
//! two-link example spec), behind one trait, [`ArmModel`]. `build.rs` compiles the specs in
//! `model-spec/` into `OUT_DIR`; this crate `include!`s them. With the default `std` feature
//! off it is `#![no_std]` and uses `libm`.
//!
//! Nothing here is written by hand for a particular arm: the modules [`flebot2`] and
//! [`planar2`] are generated.
#![cfg_attr(not(feature = "std"), no_std)]

use nalgebra::{SMatrix, SVector};

pub mod controller;
pub mod data;
pub mod math;
pub mod plant;

/// A factorisation in a generated function met a non-positive pivot: the matrix is singular
/// at this configuration (or an input was not finite).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Singular {
    /// Which matrix, e.g. "M22(theta, 0)".
    pub matrix: &'static str,
    /// 1-based pivot of its LDLᵀ factorisation.
    pub pivot: usize,
}

impl core::fmt::Display for Singular {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "{} is singular here (LDLᵀ pivot {} not positive)",
            self.matrix, self.pivot
        )
    }
}

/// Everything one controller tick reads, filled by one generated straight-line function
/// ([`ArmModel::control_terms`]) so that shared subexpressions are computed once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlTerms<const NR: usize, const NF: usize> {
    /// Tip position p(theta, e).
    pub p: SVector<f64, NR>,
    /// J_theta(theta, e).
    pub j_theta: SMatrix<f64, NR, NR>,
    /// M21+(theta, 0), eq (48).
    pub m21_pinv: SMatrix<f64, NR, NF>,
    /// K1 of eq (46), physical time (K22).
    pub k1: SMatrix<f64, NF, NF>,
    /// K1 of eq (46) as printed (K22~).
    pub k1_paper: SMatrix<f64, NF, NF>,
    /// K2 of eq (46).
    pub k2: SMatrix<f64, NF, NF>,
    /// M21(theta, 0).
    pub m21_0: SMatrix<f64, NF, NR>,
    /// M22(theta, 0).
    pub m22_0: SMatrix<f64, NF, NF>,
    /// K22(theta, 0).
    pub k22_0: SMatrix<f64, NF, NF>,
    /// g2(theta, 0).
    pub g2_0: SVector<f64, NF>,
    /// h2(theta, theta_dot, 0, 0).
    pub h2_0: SVector<f64, NF>,
    /// Jdot_theta(theta, 0) theta_dot.
    pub jdot_theta_dot: SVector<f64, NR>,
}

impl<const NR: usize, const NF: usize> Default for ControlTerms<NR, NF> {
    fn default() -> Self {
        ControlTerms {
            p: SVector::zeros(),
            j_theta: SMatrix::zeros(),
            m21_pinv: SMatrix::zeros(),
            k1: SMatrix::zeros(),
            k1_paper: SMatrix::zeros(),
            k2: SMatrix::zeros(),
            m21_0: SMatrix::zeros(),
            m22_0: SMatrix::zeros(),
            k22_0: SMatrix::zeros(),
            g2_0: SVector::zeros(),
            h2_0: SVector::zeros(),
            jdot_theta_dot: SVector::zeros(),
        }
    }
}

/// A generated arm model with `NR` joints and `NF` deflections (tip dimension `NR`).
/// Every function writes into caller-provided fixed-size buffers: no allocation.
pub trait ArmModel<const NR: usize, const NF: usize> {
    const NAME: &'static str;
    /// Sampling period, s.
    const TS: f64;
    /// Scale factor k of eq (14).
    const K: f64;
    /// Closed-loop poles [a, b] per deflection (a ± b j).
    const POLES: [[f64; 2]; NF];
    const KP: [f64; NR];
    const KI: [f64; NR];
    const PSI: [f64; NR];
    const OMEGA: [f64; NR];
    const VOLTAGE_LIMIT: Option<f64>;
    const SINGULARITY_THRESHOLD: Option<f64>;

    fn tip_position(theta: &SVector<f64, NR>, e: &SVector<f64, NF>, p: &mut SVector<f64, NR>);
    fn jacobians(
        theta: &SVector<f64, NR>,
        e: &SVector<f64, NF>,
        j_theta: &mut SMatrix<f64, NR, NR>,
        j_e: &mut SMatrix<f64, NR, NF>,
    );
    fn mass_matrix(
        theta: &SVector<f64, NR>,
        e: &SVector<f64, NF>,
        m11: &mut SMatrix<f64, NR, NR>,
        m12: &mut SMatrix<f64, NR, NF>,
        m21: &mut SMatrix<f64, NF, NR>,
        m22: &mut SMatrix<f64, NF, NF>,
    );
    fn stiffness(
        theta: &SVector<f64, NR>,
        e: &SVector<f64, NF>,
        k22: &mut SMatrix<f64, NF, NF>,
        k22_tilde: &mut SMatrix<f64, NF, NF>,
    );
    fn gravity(
        theta: &SVector<f64, NR>,
        e: &SVector<f64, NF>,
        g1: &mut SVector<f64, NR>,
        g2: &mut SVector<f64, NF>,
    );
    fn coriolis(
        theta: &SVector<f64, NR>,
        e: &SVector<f64, NF>,
        theta_dot: &SVector<f64, NR>,
        e_dot: &SVector<f64, NF>,
        h1: &mut SVector<f64, NR>,
        h2: &mut SVector<f64, NF>,
    );
    fn elastic_force(
        theta: &SVector<f64, NR>,
        e: &SVector<f64, NF>,
        u1: &mut SVector<f64, NR>,
        u2: &mut SVector<f64, NF>,
    );
    /// (elastic energy U, gravitational potential V_g).
    fn potential(theta: &SVector<f64, NR>, e: &SVector<f64, NF>) -> (f64, f64);
    fn m21_pinv(theta: &SVector<f64, NR>, out: &mut SMatrix<f64, NR, NF>) -> Result<(), Singular>;
    fn r_matrix(theta: &SVector<f64, NR>, out: &mut SMatrix<f64, NR, NF>) -> Result<(), Singular>;
    fn gains(
        theta: &SVector<f64, NR>,
        k1: &mut SMatrix<f64, NF, NF>,
        k2: &mut SMatrix<f64, NF, NF>,
    );
    fn gains_paper(
        theta: &SVector<f64, NR>,
        k1: &mut SMatrix<f64, NF, NF>,
        k2: &mut SMatrix<f64, NF, NF>,
    );
    fn e_bar_gravity(theta: &SVector<f64, NR>, out: &mut SVector<f64, NF>) -> Result<(), Singular>;
    /// All the terms of one controller tick (see [`ControlTerms`]).
    fn control_terms(
        theta: &SVector<f64, NR>,
        e: &SVector<f64, NF>,
        theta_dot: &SVector<f64, NR>,
        out: &mut ControlTerms<NR, NF>,
    ) -> Result<(), Singular>;
}

/// FLEBOT II, generated from `model-spec/flebot2.toml`.
pub mod flebot2 {
    include!(concat!(env!("OUT_DIR"), "/flebot2.rs"));
}

/// The planar two-link arm with one flexible link, generated from `model-spec/planar2.toml`.
pub mod planar2 {
    include!(concat!(env!("OUT_DIR"), "/planar2.rs"));
}

/// FLEBOT II with a 0.45 kg payload (`mp = 0.45` substituted into `model-spec/flebot2.toml`):
/// a plant model for payload-mismatch runs (the parameters are folded into the code).
pub mod flebot2_mp045 {
    include!(concat!(env!("OUT_DIR"), "/flebot2_mp045.rs"));
}

/// FLEBOT II with a 0.60 kg payload (`mp = 0.6` substituted into `model-spec/flebot2.toml`).
pub mod flebot2_mp060 {
    include!(concat!(env!("OUT_DIR"), "/flebot2_mp060.rs"));
}
