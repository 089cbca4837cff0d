//! The pose law (issue 26; docs/DESIGN.md 3e) on `DMatrix`es by roads of its own, the oracle
//! of `tests/control/pose_law.rs`: the orientation error from nalgebra's quaternion of the
//! rotation (Shepperd's method, then `2 atan2(|v|, w)`), not from the trace and the skew part;
//! the right Jacobian of SO(3) by its power series; the exponential by nalgebra's
//! `Rotation3`; the task inverse by an SVD pseudo-inverse of `J W^(-1/2)`, and a redundant
//! arm's posture term with the projector `I − J⁺J` formed as a matrix; ē by LU; the full
//! law's design by a matrix exponential and a Kronecker-product Stein solve
//! (`full_law.rs`). It carries its own state (the integrators, the previous ē, the filtered
//! ē̇, the catch-up blend) and is fed the same measurements as the controller.

use nalgebra::{DMatrix, DVector, Matrix3, Rotation3, UnitQuaternion, Vector3};

use crate::full_law_oracle::{full_law_gain, full_law_zoh};

/// What the oracle reads of the model at a tick (the generated `pose_terms`, checked on their
/// own in `codegen/tests/generator/pose.rs`).
pub struct OracleTerms {
    pub p: Vector3<f64>,
    pub r: Matrix3<f64>,
    pub j: DMatrix<f64>,
    pub j_e: DMatrix<f64>,
    pub m21: DMatrix<f64>,
    pub m22: DMatrix<f64>,
    pub k22: DMatrix<f64>,
    pub g2: DVector<f64>,
    pub h2: DVector<f64>,
    pub bias: DVector<f64>,
}

/// The reference of one tick (as the controller's `PoseReference`).
#[derive(Clone, Copy)]
pub struct OracleReference {
    pub p: Vector3<f64>,
    pub p_dot: Vector3<f64>,
    pub p_ddot: Vector3<f64>,
    pub r: Matrix3<f64>,
    pub omega: Vector3<f64>,
    pub alpha: Vector3<f64>,
}

/// The settings the oracle shares with the controller.
pub struct OracleSettings {
    pub ts: f64,
    pub kp: [f64; 6],
    pub ki: [f64; 6],
    pub omega: Vec<f64>,
    pub radius: f64,
    pub catch_up: f64,
    pub voltage_limit: f64,
    pub integrator_limit: f64,
    /// The time constant of the low-pass on ē̇, s.
    pub ebar_filter: f64,
    /// The joint weights W of the task inverse.
    pub weights: Vec<f64>,
    /// The posture objective (θ_0, k_0) of a redundant arm.
    pub posture: Option<(Vec<f64>, f64)>,
}

/// The oracle's state between ticks.
pub struct PoseOracle {
    pub s: OracleSettings,
    pub z: DVector<f64>,
    pub chi1: DVector<f64>,
    e_bar: Option<DVector<f64>>,
    e_bar_rate: DVector<f64>,
    /// (position offset, rotation vector φ₀, time since) once the blend started.
    blend: Option<(Vector3<f64>, Vector3<f64>, f64)>,
}

/// What one oracle tick gives.
pub struct OracleCommand {
    pub v_ref: DVector<f64>,
    pub v_refg: DVector<f64>,
    pub v_reff: DVector<f64>,
    /// `[p_r − p; log(R_r Rᵀ)]`.
    pub error: DVector<f64>,
}

/// The oracle's inputs from the runtime's types (data only: no code of the law is shared):
/// the generated `pose_terms` at a measured state, as heap matrices.
pub fn terms_of<A, const NR: usize, const NF: usize>(
    model: &A,
    m: &flebot_runtime::Measurement<NR, NF>,
) -> OracleTerms
where
    A: flebot_runtime::PoseModel<NR, NF>,
{
    let t = flebot_runtime::controller::pose::PoseTerms::at(model, m);
    let d = |x: &[f64], r: usize, c: usize| DMatrix::from_column_slice(r, c, x);
    OracleTerms {
        p: t.p,
        r: t.r,
        j: d(t.j_theta.as_slice(), 6, NR),
        j_e: d(t.j_e.as_slice(), 6, NF),
        m21: d(t.m21_0.as_slice(), NF, NR),
        m22: d(t.m22_0.as_slice(), NF, NF),
        k22: d(t.k22_0.as_slice(), NF, NF),
        g2: DVector::from_column_slice(t.g2_0.as_slice()),
        h2: DVector::from_column_slice(t.h2_0.as_slice()),
        bias: DVector::from_column_slice(t.bias.as_slice()),
    }
}

/// The oracle's reference from the runtime's.
pub fn reference_of(r: &flebot_runtime::controller::PoseReference) -> OracleReference {
    OracleReference {
        p: r.p,
        p_dot: r.p_dot,
        p_ddot: r.p_ddot,
        r: r.r,
        omega: r.omega,
        alpha: r.alpha,
    }
}

/// The oracle's settings from the runtime's (its weights and posture included).
pub fn settings_of<const NR: usize>(
    s: &flebot_runtime::controller::PoseSettings<NR>,
) -> OracleSettings {
    OracleSettings {
        ts: s.ts,
        kp: s.kp.into(),
        ki: s.ki.into(),
        omega: s.omega.iter().copied().collect(),
        radius: s.radius,
        catch_up: s.catch_up,
        voltage_limit: s.voltage_limit,
        integrator_limit: s.integrator_limit,
        ebar_filter: flebot_runtime::controller::FULL_EBAR_RATE_FILTER,
        weights: s.weights.iter().copied().collect(),
        posture: s
            .posture
            .map(|p| (p.theta.iter().copied().collect(), p.gain)),
    }
}

/// The rotation vector of `r` from its unit quaternion: `2 atan2(|v|, w) v / |v|`.
pub fn log_quaternion(r: &Matrix3<f64>) -> Vector3<f64> {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(*r));
    let (w, v) = (q.w, q.imag());
    let (w, v) = if w < 0.0 { (-w, -v) } else { (w, v) };
    let n = v.norm();
    if n == 0.0 {
        return Vector3::zeros();
    }
    v * (2.0 * n.atan2(w) / n)
}

/// `J_r(φ) = Σ_k (−[φ]×)^k / (k+1)!`, 40 terms.
pub fn right_jacobian_series(phi: &Vector3<f64>) -> Matrix3<f64> {
    let k = -phi.cross_matrix();
    let mut term = Matrix3::identity();
    let mut sum = Matrix3::identity();
    for n in 1..40 {
        term = term * k / (n as f64 + 1.0);
        sum += term;
    }
    sum
}

fn exp_rotation(phi: &Vector3<f64>) -> Matrix3<f64> {
    *Rotation3::new(*phi).matrix()
}

fn stack(a: &Vector3<f64>, b: &Vector3<f64>) -> DVector<f64> {
    DVector::from_iterator(6, a.iter().chain(b.iter()).copied())
}

impl PoseOracle {
    pub fn new(s: OracleSettings, n_f: usize) -> Self {
        PoseOracle {
            s,
            z: DVector::zeros(6),
            chi1: DVector::zeros(n_f),
            e_bar: None,
            e_bar_rate: DVector::zeros(n_f),
            blend: None,
        }
    }

    /// The blended reference (the catch-up on SO(3): `R_r = exp(β φ₀) R_d`).
    fn blended(&mut self, r: &OracleReference, t: &OracleTerms) -> OracleReference {
        if self.s.catch_up <= 0.0 {
            return *r;
        }
        let (off, phi0, tau) = *self
            .blend
            .get_or_insert_with(|| (t.p - r.p, log_quaternion(&(t.r * r.r.transpose())), 0.0));
        let tb = self.s.catch_up;
        let x = tau / tb;
        let (b, db, ddb) = if x >= 1.0 {
            (0.0, 0.0, 0.0)
        } else {
            (
                1.0 - 10.0 * x.powi(3) + 15.0 * x.powi(4) - 6.0 * x.powi(5),
                (-30.0 * x.powi(2) + 60.0 * x.powi(3) - 30.0 * x.powi(4)) / tb,
                (-60.0 * x + 180.0 * x.powi(2) - 120.0 * x.powi(3)) / (tb * tb),
            )
        };
        let q = exp_rotation(&(phi0 * b));
        OracleReference {
            p: r.p + off * b,
            p_dot: r.p_dot + off * db,
            p_ddot: r.p_ddot + off * ddb,
            r: q * r.r,
            omega: phi0 * db + q * r.omega,
            alpha: phi0 * ddb + (phi0 * db).cross(&(q * r.omega)) + q * r.alpha,
        }
    }

    /// One tick; `None` where a matrix has no inverse. `theta` and `e` are the measured joint
    /// angles and deflections.
    pub fn tick(
        &mut self,
        t: &OracleTerms,
        r: &OracleReference,
        theta: &DVector<f64>,
        e: &DVector<f64>,
    ) -> Option<OracleCommand> {
        let r = self.blended(r, t);
        let s = &self.s;
        let e_rot = r.r * t.r.transpose();
        let phi = log_quaternion(&e_rot);
        let jr = right_jacobian_series(&phi);
        let error = stack(&(r.p - t.p), &phi);
        let kp = DVector::from_column_slice(&s.kp);
        let ki = DVector::from_column_slice(&s.ki);
        let pi = kp.component_mul(&error) + ki.component_mul(&self.z);
        let pi_o = Vector3::new(pi[3], pi[4], pi[5]);
        let lin = r.p_dot + Vector3::new(pi[0], pi[1], pi[2]);
        let ang = e_rot.transpose() * r.omega + jr * pi_o;
        let mut u = stack(&lin, &ang);
        // J⁺ = W^(-1/2) (J W^(-1/2))⁺ by the SVD.
        let n_r = t.j.ncols();
        let w_half = DMatrix::from_diagonal(&DVector::from_iterator(
            n_r,
            s.weights.iter().map(|w| 1.0 / w.sqrt()),
        ));
        let jp = &w_half * (&t.j * &w_half).pseudo_inverse(1e-300).ok()?;
        // The posture's motion in the null space: (I − J⁺J) k_0 W⁻¹ (θ_0 − θ).
        let null_motion = match &s.posture {
            None => DVector::zeros(n_r),
            Some((theta0, k0)) => {
                let projector = DMatrix::identity(n_r, n_r) - &jp * &t.j;
                let w_inv = &w_half * &w_half;
                projector * w_inv * (DVector::from_column_slice(theta0) - theta) * *k0
            }
        };
        // ē of eq (18) along the desired motion.
        let acc = stack(&r.p_ddot, &r.alpha) - &t.bias;
        let qdd = &jp * acc;
        let load = &t.g2 + &t.m21 * qdd + &t.h2;
        let e_bar = -t.k22.clone().lu().solve(&load)?;
        // The full law on the exact ZOH model.
        let (ad, bd) = full_law_zoh(&t.m22, &t.k22, &t.m21, s.ts)?;
        let k = full_law_gain(&ad, &bd, &s.omega, s.radius)?;
        let n_f = e.len();
        let chi2 = e - &e_bar;
        let x = DVector::from_iterator(2 * n_f, self.chi1.iter().chain(chi2.iter()).copied());
        let u_f = -(&k * &x);
        let chi1_next = (ad.rows(0, n_f) * &x) + bd.rows(0, n_f) * &u_f;
        if let Some(prev) = &self.e_bar {
            let raw = (&e_bar - prev) / s.ts;
            let a = s.ts / (s.ebar_filter + s.ts);
            self.e_bar_rate = &self.e_bar_rate + (raw - &self.e_bar_rate) * a;
        }
        u -= &t.j_e * &self.e_bar_rate;
        let omega = DVector::from_column_slice(&s.omega);
        let v_refg = omega.component_mul(&(&jp * u + null_motion));
        let v_reff = omega.component_mul(&u_f);
        let mut v_ref = &v_refg + &v_reff;
        let saturated = v_ref.iter().any(|v| v.abs() > s.voltage_limit);
        v_ref.apply(|v| *v = v.clamp(-s.voltage_limit, s.voltage_limit));
        {
            // Conditional integration: a saturated tick holds both integrators.
            let (mut z, mut chi1) = match saturated {
                true => (self.z.clone(), self.chi1.clone()),
                false => (&self.z + &error * s.ts, chi1_next),
            };
            // The integrator bound: the voltages the states stand for, scaled back.
            let mut w = ki.component_mul(&z);
            let wo = jr * Vector3::new(w[3], w[4], w[5]);
            w.rows_mut(3, 3).copy_from(&wo);
            let vz = omega.component_mul(&(&jp * w)).amax();
            if vz > s.integrator_limit {
                z *= s.integrator_limit / vz;
            }
            let k1 = k.columns(0, n_f).into_owned();
            let vc = omega.component_mul(&(k1 * &chi1)).amax();
            if vc > s.integrator_limit {
                chi1 *= s.integrator_limit / vc;
            }
            self.z = z;
            self.chi1 = chi1;
        }
        self.e_bar = Some(e_bar);
        if let Some(b) = self.blend.as_mut() {
            if b.2 < s.catch_up {
                b.2 += s.ts;
            }
        }
        Some(OracleCommand {
            v_ref,
            v_refg,
            v_reff,
            error,
        })
    }
}
