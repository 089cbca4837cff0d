//! The little rigid-body geometry an import needs: URDF's rpy, rotations about an axis, poses,
//! and rigid bodies (mass, centre of mass, inertia) moved into another frame and composed.

/// A 3×3 matrix, rows first.
pub type M3 = [[f64; 3]; 3];
pub type V3 = [f64; 3];

pub const IDENTITY: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// R = Rz(yaw) Ry(pitch) Rx(roll).
pub fn rpy_matrix(rpy: V3) -> M3 {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
}

/// The roll, pitch, yaw of a rotation matrix (the inverse of [`rpy_matrix`]).
pub fn matrix_rpy(r: &M3) -> V3 {
    let cp = r[2][1].hypot(r[2][2]);
    let pitch = (-r[2][0]).atan2(cp);
    if cp > 1e-9 {
        [r[2][1].atan2(r[2][2]), pitch, r[1][0].atan2(r[0][0])]
    } else {
        // Gimbal lock: only roll - yaw (or roll + yaw) is defined; take roll = 0.
        [0.0, pitch, (-r[0][1]).atan2(r[1][1])]
    }
}

/// The rotation by `angle` about the unit vector `u` (Rodrigues).
pub fn axis_angle(u: V3, angle: f64) -> M3 {
    let (s, c) = angle.sin_cos();
    let t = 1.0 - c;
    let [x, y, z] = u;
    [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]
}

pub fn matmul(a: &M3, b: &M3) -> M3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    out
}

pub fn transpose(a: &M3) -> M3 {
    let mut out = [[0.0; 3]; 3];
    for (i, row) in out.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = a[j][i];
        }
    }
    out
}

pub fn apply(a: &M3, v: V3) -> V3 {
    [0, 1, 2].map(|i| (0..3).map(|k| a[i][k] * v[k]).sum())
}

/// `v` normalised, or `None` when it has no direction.
pub fn unit(v: V3) -> Option<V3> {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    if n > 1e-12 && n.is_finite() {
        return Some(v.map(|x| x / n));
    }
    // Beyond the range where the squares are exact enough (1e200 overflows, 1e-300
    // underflows): scaled by the largest entry first.
    let big = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if !(big > 0.0 && big.is_finite()) {
        return None;
    }
    let s = v.map(|x| x / big);
    let n = s.iter().map(|x| x * x).sum::<f64>().sqrt();
    Some(s.map(|x| x / n))
}

/// The eigenvalues of a symmetric 3×3 matrix, ascending (the trigonometric closed form, on
/// the matrix scaled by its largest entry so that no square overflows or underflows).
pub fn symmetric_eigenvalues(a: &M3) -> V3 {
    let s = a.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
    if !(s > 0.0 && s.is_finite()) {
        return [s * 0.0; 3];
    }
    let scaled = a.map(|r| r.map(|x| x / s));
    scaled_eigenvalues(&scaled).map(|x| x * s)
}

fn scaled_eigenvalues(a: &M3) -> V3 {
    let p1 = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    let q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    if p1 == 0.0 {
        let mut d = [a[0][0], a[1][1], a[2][2]];
        d.sort_by(f64::total_cmp);
        return d;
    }
    let p2 = (a[0][0] - q).powi(2) + (a[1][1] - q).powi(2) + (a[2][2] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    let b: M3 = [0, 1, 2].map(|i| [0, 1, 2].map(|j| (a[i][j] - if i == j { q } else { 0.0 }) / p));
    let det = b[0][0] * (b[1][1] * b[2][2] - b[1][2] * b[2][1])
        - b[0][1] * (b[1][0] * b[2][2] - b[1][2] * b[2][0])
        + b[0][2] * (b[1][0] * b[2][1] - b[1][1] * b[2][0]);
    let phi = (det / 2.0).clamp(-1.0, 1.0).acos() / 3.0;
    let hi = q + 2.0 * p * phi.cos();
    let lo = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    [lo, 3.0 * q - hi - lo, hi]
}

/// A frame's pose in another: x_parent = r · x_child + p.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub r: M3,
    pub p: V3,
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        r: IDENTITY,
        p: [0.0; 3],
    };

    /// URDF's `<origin xyz rpy>`.
    pub fn origin(xyz: V3, rpy: V3) -> Pose {
        Pose {
            r: rpy_matrix(rpy),
            p: xyz,
        }
    }

    /// `self · other` (other's frame expressed through self's).
    pub fn then(&self, other: &Pose) -> Pose {
        let q = apply(&self.r, other.p);
        Pose {
            r: matmul(&self.r, &other.r),
            p: [self.p[0] + q[0], self.p[1] + q[1], self.p[2] + q[2]],
        }
    }
}

/// A rigid body: its mass, its centre of mass and its inertia tensor about the centre of mass
/// (both in the axes of the frame it is given in).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertial {
    pub mass: f64,
    pub com: V3,
    pub inertia: M3,
}

impl Inertial {
    /// The same body in the frame in which `pose` is given: c' = p + R c, I' = R I Rᵀ.
    pub fn moved(&self, pose: &Pose) -> Inertial {
        let c = apply(&pose.r, self.com);
        Inertial {
            mass: self.mass,
            com: [c[0] + pose.p[0], c[1] + pose.p[1], c[2] + pose.p[2]],
            inertia: matmul(&matmul(&pose.r, &self.inertia), &transpose(&pose.r)),
        }
    }

    /// Bodies rigidly joined, all given in one frame: m = Σ m_k, c = Σ m_k c_k / m and
    /// I = Σ I_k + m_k (|d_k|² 1 − d_k d_kᵀ) with d_k = c_k − c (the parallel-axis theorem:
    /// exact, so the composite has the same mass, first and second moments as the parts).
    /// `None` when the total mass is not positive.
    pub fn compose(parts: &[Inertial]) -> Option<Inertial> {
        let mass: f64 = parts.iter().map(|b| b.mass).sum();
        if !(mass > 0.0) {
            return None;
        }
        let com = [0, 1, 2].map(|i| parts.iter().map(|b| b.mass * b.com[i]).sum::<f64>() / mass);
        let mut inertia = [[0.0; 3]; 3];
        for b in parts {
            let d = [0, 1, 2].map(|i| b.com[i] - com[i]);
            let dd: f64 = d.iter().map(|x| x * x).sum();
            for (i, row) in inertia.iter_mut().enumerate() {
                for (j, x) in row.iter_mut().enumerate() {
                    let delta = if i == j { 1.0 } else { 0.0 };
                    *x += b.inertia[i][j] + b.mass * (dd * delta - d[i] * d[j]);
                }
            }
        }
        Some(Inertial { mass, com, inertia })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &M3, b: &M3) -> bool {
        a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .all(|(x, y)| (x - y).abs() < 1e-14)
    }

    #[test]
    fn rpy_round_trip_and_axis_angle() {
        let rpy = [0.3, -0.4, 1.1];
        assert!(close(
            &rpy_matrix(matrix_rpy(&rpy_matrix(rpy))),
            &rpy_matrix(rpy)
        ));
        // A rotation about z by a is rpy (0, 0, a).
        assert!(close(
            &axis_angle([0.0, 0.0, 1.0], 0.7),
            &rpy_matrix([0.0, 0.0, 0.7])
        ));
        let u = unit([1.0, -2.0, 2.0]).unwrap();
        assert!(close(
            &matmul(&axis_angle(u, 0.4), &axis_angle(u, -0.4)),
            &IDENTITY
        ));
    }

    #[test]
    fn eigenvalues_of_a_rotated_diagonal() {
        let r = rpy_matrix([0.3, -0.7, 1.1]);
        let d = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 4.0]];
        let a = matmul(&matmul(&r, &d), &transpose(&r));
        let e = symmetric_eigenvalues(&a);
        for (x, want) in e.iter().zip([1.0, 2.0, 4.0]) {
            assert!((x - want).abs() < 1e-12, "{e:?}");
        }
    }

    #[test]
    fn composition_keeps_the_moments() {
        // Two point masses 1 kg at ±1 m on x: 2 kg at 0, Iyy = Izz = 2, Ixx = 0.
        let p = |x: f64| Inertial {
            mass: 1.0,
            com: [x, 0.0, 0.0],
            inertia: [[0.0; 3]; 3],
        };
        let c = Inertial::compose(&[p(1.0), p(-1.0)]).unwrap();
        assert_eq!(c.mass, 2.0);
        assert_eq!(c.com, [0.0; 3]);
        assert_eq!(
            c.inertia,
            [[0.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.0]]
        );
        assert!(Inertial::compose(&[]).is_none());
    }
}
