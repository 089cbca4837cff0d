//! Rotations for pose tasks (issue 26; docs/DESIGN.md 3e): the exponential and logarithm of
//! SO(3) and its right Jacobian, smooth at the identity (series there) and defined on every
//! rotation (the logarithm near a half turn from the symmetric part). No allocation, no
//! panic: every function returns finite values for finite inputs.
//!
//! Conventions: `exp(φ)` turns by `|φ|` about `φ/|φ|` (Rodrigues); `log(R)` is the rotation
//! vector with `exp(log R) = R` and `|log R| ≤ π`; the right Jacobian `J_r(φ)` is
//! `exp(φ + δ) ≈ exp(φ) exp(J_r(φ) δ)`, with `J_r(φ) φ = φ` and `J_r(φ) = exp(φ)ᵀ J_l(φ)`,
//! `J_l(φ) = J_r(φ)ᵀ` the left Jacobian (`d/dt exp(φ) = [J_l(φ) φ̇]× exp(φ)`).

use nalgebra::{Matrix3, Vector3};

/// Below this angle (rad) the closed forms give way to their series.
const SMALL: f64 = 1e-3;

/// `[v]×`, the cross-product matrix: `[v]× w = v × w`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v[2], v[1], v[2], 0.0, -v[0], -v[1], v[0], 0.0)
}

/// `vee((R − Rᵀ)/2)`: `sin θ` times the axis for a rotation.
pub fn vee_skew(r: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        0.5 * (r[(2, 1)] - r[(1, 2)]),
        0.5 * (r[(0, 2)] - r[(2, 0)]),
        0.5 * (r[(1, 0)] - r[(0, 1)]),
    )
}

/// `sin θ / θ` and `(1 − cos θ) / θ²` at `θ² = t`.
fn sinc_cosc(t: f64) -> (f64, f64) {
    let th = libm::sqrt(t);
    if th < SMALL {
        (
            1.0 - t / 6.0 + t * t / 120.0,
            0.5 - t / 24.0 + t * t / 720.0,
        )
    } else {
        let h = libm::sin(0.5 * th);
        (libm::sin(th) / th, 2.0 * h * h / t)
    }
}

/// `exp(φ) = I + (sin θ/θ)[φ]× + ((1 − cos θ)/θ²)[φ]×²`, θ = |φ|.
pub fn exp(phi: &Vector3<f64>) -> Matrix3<f64> {
    let (a, b) = sinc_cosc(phi.norm_squared());
    let k = skew(phi);
    Matrix3::identity() + k * a + k * k * b
}

/// The rotation vector of `r` (`exp(log r) = r`, `|log r| ≤ π`): `θ/sin θ · vee((R − Rᵀ)/2)`
/// with `θ = atan2(|vee|, (tr R − 1)/2)` away from a half turn (a series at the identity), the
/// axis from the symmetric part `(R + Rᵀ)/2 − cos θ I = (1 − cos θ) a aᵀ` near one (where the
/// skew part vanishes), its sign from the skew part. For a matrix that is not quite a rotation
/// (rounding) it is the log of a nearby rotation.
pub fn log(r: &Matrix3<f64>) -> Vector3<f64> {
    let c = (0.5 * (r.trace() - 1.0)).clamp(-1.0, 1.0);
    let v = vee_skew(r);
    let s = v.norm();
    let theta = libm::atan2(s, c);
    if c > -0.9 {
        let f = if theta < SMALL {
            let t = theta * theta;
            1.0 + t / 6.0 + 7.0 * t * t / 360.0
        } else {
            theta / s
        };
        return v * f;
    }
    // Near a half turn: the largest diagonal entry of the symmetric part gives the axis.
    let one_c = 1.0 - c;
    let b = (r + r.transpose()) * 0.5 - Matrix3::identity() * c;
    let mut i = 0;
    for k in 1..3 {
        if b[(k, k)] > b[(i, i)] {
            i = k;
        }
    }
    let ai = libm::sqrt((b[(i, i)] / one_c).max(0.0));
    if !(ai > 0.0) {
        return Vector3::zeros();
    }
    let mut a = Vector3::zeros();
    for k in 0..3 {
        a[k] = if k == i { ai } else { b[(i, k)] / (one_c * ai) };
    }
    let a = a / a.norm();
    let sign = if a.dot(&v) < 0.0 { -1.0 } else { 1.0 };
    a * (sign * theta)
}

/// The right Jacobian `J_r(φ) = I − ((1 − cos θ)/θ²)[φ]× + ((θ − sin θ)/θ³)[φ]×²`.
pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
    let t = phi.norm_squared();
    let th = libm::sqrt(t);
    let (b, c) = if th < 10.0 * SMALL {
        (
            0.5 - t / 24.0 + t * t / 720.0,
            1.0 / 6.0 - t / 120.0 + t * t / 5040.0,
        )
    } else {
        let h = libm::sin(0.5 * th);
        (2.0 * h * h / t, (th - libm::sin(th)) / (t * th))
    };
    let k = skew(phi);
    Matrix3::identity() - k * b + k * k * c
}

/// How far `r` is from a rotation: `max |RᵀR − I|` and `|det R − 1|`, the larger (NaN for a
/// matrix that is not finite).
pub fn rotation_defect(r: &Matrix3<f64>) -> f64 {
    let g = r.transpose() * r - Matrix3::identity();
    let d = libm::fabs(r.determinant() - 1.0);
    if !r.iter().all(|x| x.is_finite()) {
        return f64::NAN;
    }
    g.iter().fold(d, |m, x| m.max(libm::fabs(*x)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
        (a - b).amax()
    }

    #[test]
    fn log_inverts_exp_everywhere() {
        // Angles from 0 through the series' edge to a half turn, about skew axes.
        let axis = Vector3::new(0.3, -0.5, 0.81).normalize();
        for th in [
            0.0,
            1e-9,
            1e-4,
            9e-4,
            1.1e-3,
            0.3,
            1.0,
            2.0,
            2.6,
            2.7,
            3.0,
            3.1,
            core::f64::consts::PI - 1e-9,
        ] {
            let phi = axis * th;
            let r = exp(&phi);
            assert!(rotation_defect(&r) < 1e-15, "θ = {th}");
            let back = log(&r);
            assert!((back - phi).amax() < 1e-12, "θ = {th}: {back} vs {phi}");
        }
        // At a half turn either sign is the rotation.
        let r = exp(&(axis * core::f64::consts::PI));
        let back = log(&r);
        assert!(close(&exp(&back), &r) < 1e-14);
    }

    #[test]
    fn right_jacobian_is_the_derivative_of_exp() {
        // exp(φ + h δ) ≈ exp(φ) exp(h J_r(φ) δ): compare the body-frame derivative.
        for phi in [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1e-4, -2e-4, 5e-5),
            Vector3::new(0.4, -0.2, 1.1),
            Vector3::new(-2.0, 1.0, 0.5),
        ] {
            let jr = right_jacobian(&phi);
            let r = exp(&phi);
            let h = 1e-6;
            for k in 0..3 {
                let mut d = Vector3::zeros();
                d[k] = h;
                let rp = exp(&(phi + d));
                let rm = exp(&(phi - d));
                let w = vee_skew(&(r.transpose() * (rp - rm))) / (2.0 * h);
                let col = jr.column(k);
                assert!(
                    (w - col).amax() < 1e-8,
                    "φ = {phi}, column {k}: {w} vs {col}"
                );
            }
            assert!((jr * phi - phi).amax() < 1e-15);
        }
    }
}
