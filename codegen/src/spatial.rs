//! Spatial (6-D motion and force) algebra over the IR, written out entry by entry so that the
//! graph's folding removes every structural zero and unit (a joint axis along z picks one
//! row, a URDF frame turned by ±π/2 is a signed permutation, a zero offset drops its cross
//! products) and hash-consing shares what two outputs compute alike.
//!
//! Conventions (Featherstone's, in the habits of RobCoGen's generated code):
//! - a frame B is given relative to a frame A by [`Step`]s: `Rot(R)` turns the axes
//!   (`v_A = R v_B`, same origin), `Trans(p)` moves the origin to `p` (A's coordinates, same
//!   axes); a link's transform is a short list of them, applied one at a time, so that a
//!   constant part and a joint rotation are never multiplied out into a dense matrix of
//!   sums;
//! - a motion vector is `(ω, v)` with `v` the velocity of the point at the frame's origin, a
//!   force `(n, f)` with `n` the moment about the origin, both in the frame's coordinates;
//! - a rigid-body inertia is `(m, h, Ī)` about the frame's origin in its coordinates:
//!   `h = m c` (c the centre of mass), `Ī` the rotational inertia about the origin
//!   (symmetric, six entries).
//!
//! This file is long: the spatial types (motions, forces, rigid and articulated inertias)
//! and the elementary steps they cross are one algebra, read together.

use crate::ir::{Graph, Id};

/// A 3-vector of IR nodes.
pub type V3 = [Id; 3];
/// A 3×3 matrix of IR nodes, row-major.
pub type M3 = [Id; 9];

/// Entries of a rotation matrix within this of 0 or ±1 are taken as exactly that when the
/// matrix is constant: a URDF's `rpy = 1.5707963267948966` gives `cos = 6.1e-17`, the
/// round-off of π/2, not a direction (keeping it would make every signed permutation dense).
pub const SNAP: f64 = 1e-14;

pub fn zero3(g: &mut Graph) -> V3 {
    let z = g.zero();
    [z; 3]
}

pub fn add3(g: &mut Graph, a: V3, b: V3) -> V3 {
    [g.add(a[0], b[0]), g.add(a[1], b[1]), g.add(a[2], b[2])]
}

pub fn sub3(g: &mut Graph, a: V3, b: V3) -> V3 {
    [g.sub(a[0], b[0]), g.sub(a[1], b[1]), g.sub(a[2], b[2])]
}

pub fn scale3(g: &mut Graph, s: Id, a: V3) -> V3 {
    [g.mul(s, a[0]), g.mul(s, a[1]), g.mul(s, a[2])]
}

pub fn neg3(g: &mut Graph, a: V3) -> V3 {
    [g.neg(a[0]), g.neg(a[1]), g.neg(a[2])]
}

/// Σ a_k b_k, skipping the products that fold to zero.
pub fn dot(g: &mut Graph, a: &[Id], b: &[Id]) -> Id {
    let mut acc = g.zero();
    for (&x, &y) in a.iter().zip(b) {
        let p = g.mul(x, y);
        acc = g.add(acc, p);
    }
    acc
}

/// a × b.
pub fn cross(g: &mut Graph, a: V3, b: V3) -> V3 {
    let c = |g: &mut Graph, i: usize, j: usize| {
        let l = g.mul(a[i], b[j]);
        let r = g.mul(a[j], b[i]);
        g.sub(l, r)
    };
    [c(g, 1, 2), c(g, 2, 0), c(g, 0, 1)]
}

/// R v.
pub fn mul_mv(g: &mut Graph, r: &M3, v: V3) -> V3 {
    let row = |g: &mut Graph, i: usize| dot(g, &r[3 * i..3 * i + 3], &v);
    [row(g, 0), row(g, 1), row(g, 2)]
}

/// Rᵀ v.
pub fn mul_mtv(g: &mut Graph, r: &M3, v: V3) -> V3 {
    let col = |g: &mut Graph, j: usize| dot(g, &[r[j], r[3 + j], r[6 + j]], &v);
    [col(g, 0), col(g, 1), col(g, 2)]
}

/// A B.
pub fn mul_mm(g: &mut Graph, a: &M3, b: &M3) -> M3 {
    let mut out = [g.zero(); 9];
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = dot(g, &a[3 * i..3 * i + 3], &[b[j], b[3 + j], b[6 + j]]);
        }
    }
    out
}

pub fn identity3(g: &mut Graph) -> M3 {
    let (z, o) = (g.zero(), g.one());
    [o, z, z, z, o, z, z, z, o]
}

/// The rotation by `q` about z given its cosine and sine: `[[c, −s, 0], [s, c, 0], [0, 0, 1]]`.
pub fn rot_z(g: &mut Graph, c: Id, s: Id) -> M3 {
    let (z, o) = (g.zero(), g.one());
    let ns = g.neg(s);
    [c, ns, z, s, c, z, z, z, o]
}

/// A constant rotation as nodes, its entries within [`SNAP`] of 0 or ±1 made exact.
pub fn constant_rotation(g: &mut Graph, r: &[f64; 9]) -> M3 {
    let mut out = [g.zero(); 9];
    for (o, &x) in out.iter_mut().zip(r) {
        let snapped = if x.abs() < SNAP {
            0.0
        } else if (x.abs() - 1.0).abs() < SNAP {
            x.signum()
        } else {
            x
        };
        *o = g.constant(snapped);
    }
    out
}

/// A symmetric 3×3 matrix by its six entries `[xx, xy, xz, yy, yz, zz]`.
pub type Sym3 = [Id; 6];

/// The index into [`Sym3`] of entry (i, j).
pub const fn sym_index(i: usize, j: usize) -> usize {
    let (a, b) = if i <= j { (i, j) } else { (j, i) };
    match (a, b) {
        (0, 0) => 0,
        (0, 1) => 1,
        (0, 2) => 2,
        (1, 1) => 3,
        (1, 2) => 4,
        _ => 5,
    }
}

/// S v for a symmetric S.
pub fn sym_mul(g: &mut Graph, s: &Sym3, v: V3) -> V3 {
    let row = |g: &mut Graph, i: usize| {
        let r = [s[sym_index(i, 0)], s[sym_index(i, 1)], s[sym_index(i, 2)]];
        dot(g, &r, &v)
    };
    [row(g, 0), row(g, 1), row(g, 2)]
}

/// R S Rᵀ for a symmetric S (its upper triangle).
pub fn sym_congruence(g: &mut Graph, r: &M3, s: &Sym3) -> Sym3 {
    // A = R S, then (A Rᵀ)_jk = A_j · R_k for j ≤ k.
    let mut a = [g.zero(); 9];
    for i in 0..3 {
        for j in 0..3 {
            let col = [s[sym_index(0, j)], s[sym_index(1, j)], s[sym_index(2, j)]];
            a[3 * i + j] = dot(g, &r[3 * i..3 * i + 3], &col);
        }
    }
    let mut out = [g.zero(); 6];
    for j in 0..3 {
        for k in j..3 {
            out[sym_index(j, k)] = dot(g, &a[3 * j..3 * j + 3], &r[3 * k..3 * k + 3]);
        }
    }
    out
}

/// One elementary step from a frame A to a frame B.
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    /// B's axes are A's turned by R: `v_A = R v_B`; same origin.
    Rot(M3),
    /// B's origin is at `p` (A's coordinates); same axes.
    Trans(V3),
}

/// A motion vector `(ω, v)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    pub w: V3,
    pub v: V3,
}

/// A force vector `(n, f)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Force {
    pub n: V3,
    pub f: V3,
}

impl Motion {
    pub fn zero(g: &mut Graph) -> Motion {
        let z = zero3(g);
        Motion { w: z, v: z }
    }
    pub fn add(self, g: &mut Graph, o: Motion) -> Motion {
        Motion {
            w: add3(g, self.w, o.w),
            v: add3(g, self.v, o.v),
        }
    }
    pub fn scale(self, g: &mut Graph, s: Id) -> Motion {
        Motion {
            w: scale3(g, s, self.w),
            v: scale3(g, s, self.v),
        }
    }
    /// From A's coordinates to B's across one step.
    pub fn to_child(self, g: &mut Graph, step: &Step) -> Motion {
        match step {
            Step::Rot(r) => Motion {
                w: mul_mtv(g, r, self.w),
                v: mul_mtv(g, r, self.v),
            },
            Step::Trans(p) => {
                let pw = cross(g, *p, self.w);
                Motion {
                    w: self.w,
                    v: sub3(g, self.v, pw),
                }
            }
        }
    }
    /// From B's coordinates to A's across one step.
    pub fn to_parent(self, g: &mut Graph, step: &Step) -> Motion {
        match step {
            Step::Rot(r) => Motion {
                w: mul_mv(g, r, self.w),
                v: mul_mv(g, r, self.v),
            },
            Step::Trans(p) => {
                let pw = cross(g, *p, self.w);
                Motion {
                    w: self.w,
                    v: add3(g, self.v, pw),
                }
            }
        }
    }
    /// From a parent's coordinates to a child's across `steps` (parent to child order).
    pub fn down(self, g: &mut Graph, steps: &[Step]) -> Motion {
        steps.iter().fold(self, |m, s| m.to_child(g, s))
    }
    /// The spatial cross product `self × m` (motion on motion).
    pub fn cross(self, g: &mut Graph, m: Motion) -> Motion {
        let ww = cross(g, self.w, m.w);
        let wv = cross(g, self.w, m.v);
        let vw = cross(g, self.v, m.w);
        Motion {
            w: ww,
            v: add3(g, wv, vw),
        }
    }
    /// The spatial cross product `self ×* f` (motion on force).
    pub fn cross_force(self, g: &mut Graph, f: Force) -> Force {
        let wn = cross(g, self.w, f.n);
        let vf = cross(g, self.v, f.f);
        Force {
            n: add3(g, wn, vf),
            f: cross(g, self.w, f.f),
        }
    }
    pub fn entries(&self) -> [Id; 6] {
        [
            self.w[0], self.w[1], self.w[2], self.v[0], self.v[1], self.v[2],
        ]
    }
}

impl Force {
    pub fn zero(g: &mut Graph) -> Force {
        let z = zero3(g);
        Force { n: z, f: z }
    }
    pub fn add(self, g: &mut Graph, o: Force) -> Force {
        Force {
            n: add3(g, self.n, o.n),
            f: add3(g, self.f, o.f),
        }
    }
    /// From B's coordinates to A's across one step.
    pub fn to_parent(self, g: &mut Graph, step: &Step) -> Force {
        match step {
            Step::Rot(r) => Force {
                n: mul_mv(g, r, self.n),
                f: mul_mv(g, r, self.f),
            },
            Step::Trans(p) => {
                let pf = cross(g, *p, self.f);
                Force {
                    n: add3(g, self.n, pf),
                    f: self.f,
                }
            }
        }
    }
    /// From a child's coordinates to its parent's across `steps` (parent to child order).
    pub fn up(self, g: &mut Graph, steps: &[Step]) -> Force {
        steps.iter().rev().fold(self, |f, s| f.to_parent(g, s))
    }
    /// The power `mᵀ f` of a motion on this force.
    pub fn power(&self, g: &mut Graph, m: &Motion) -> Id {
        let a = dot(g, &self.n, &m.w);
        let b = dot(g, &self.f, &m.v);
        g.add(a, b)
    }
}

/// A rigid-body inertia `(m, h = m c, Ī about the origin)` in a frame's coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Inertia {
    pub m: Id,
    pub h: V3,
    pub i: Sym3,
}

impl Inertia {
    pub fn zero(g: &mut Graph) -> Inertia {
        let z = g.zero();
        Inertia {
            m: z,
            h: [z; 3],
            i: [z; 6],
        }
    }

    /// A body of mass `m`, centre of mass `c` and rotational inertia `i_c` about it (both in
    /// this frame's coordinates): `Ī = I_c + m (|c|² 1 − c cᵀ)`.
    pub fn body(g: &mut Graph, m: Id, c: V3, i_c: Sym3) -> Inertia {
        let h = scale3(g, m, c);
        let mut i = i_c;
        for j in 0..3 {
            for k in j..3 {
                // m (|c|² δ_jk − c_j c_k) = Σ_{l ≠ j} h_l c_l on the diagonal, −h_j c_k off it.
                let t = if j == k {
                    let (a, b) = ((j + 1) % 3, (j + 2) % 3);
                    let x = g.mul(h[a], c[a]);
                    let y = g.mul(h[b], c[b]);
                    g.add(x, y)
                } else {
                    let x = g.mul(h[j], c[k]);
                    g.neg(x)
                };
                let s = sym_index(j, k);
                i[s] = g.add(i[s], t);
            }
        }
        Inertia { m, h, i }
    }

    pub fn add(self, g: &mut Graph, o: Inertia) -> Inertia {
        let mut i = self.i;
        for (a, b) in i.iter_mut().zip(o.i) {
            *a = g.add(*a, b);
        }
        Inertia {
            m: g.add(self.m, o.m),
            h: add3(g, self.h, o.h),
            i,
        }
    }

    /// The same inertia in A's coordinates, across one step from A to B.
    pub fn to_parent(self, g: &mut Graph, step: &Step) -> Inertia {
        match step {
            Step::Rot(r) => Inertia {
                m: self.m,
                h: mul_mv(g, r, self.h),
                i: sym_congruence(g, r, &self.i),
            },
            Step::Trans(p) => {
                // About the new origin: Ī − (p hᵀ + h pᵀ) + 2 (h·p) 1 − m (p pᵀ − |p|² 1), and
                // h + m p.
                let mp = scale3(g, self.m, *p);
                let mut i = self.i;
                for j in 0..3 {
                    for k in j..3 {
                        let s = sym_index(j, k);
                        let t = if j == k {
                            // 2 Σ_{l≠j} h_l p_l + m Σ_{l≠j} p_l² = Σ_{l≠j} (2 h_l + m p_l) p_l
                            let mut acc = g.zero();
                            for l in (0..3).filter(|&l| l != j) {
                                let two_h = g.add(self.h[l], self.h[l]);
                                let w = g.add(two_h, mp[l]);
                                let x = g.mul(w, p[l]);
                                acc = g.add(acc, x);
                            }
                            acc
                        } else {
                            // −(p_j h_k + h_j p_k + m p_j p_k) = −(p_j (h_k + m p_k) + h_j p_k)
                            let hk = g.add(self.h[k], mp[k]);
                            let x = g.mul(p[j], hk);
                            let y = g.mul(self.h[j], p[k]);
                            let xy = g.add(x, y);
                            g.neg(xy)
                        };
                        i[s] = g.add(i[s], t);
                    }
                }
                Inertia {
                    m: self.m,
                    h: add3(g, self.h, mp),
                    i,
                }
            }
        }
    }

    /// The same inertia in a parent's coordinates across `steps` (parent to child order).
    pub fn up(self, g: &mut Graph, steps: &[Step]) -> Inertia {
        steps.iter().rev().fold(self, |x, s| x.to_parent(g, s))
    }

    /// `I m`: the momentum of a motion, `(Ī ω + h × v, m v − h × ω)`.
    pub fn mul(&self, g: &mut Graph, v: &Motion) -> Force {
        let iw = sym_mul(g, &self.i, v.w);
        let hv = cross(g, self.h, v.v);
        let mv = scale3(g, self.m, v.v);
        let hw = cross(g, self.h, v.w);
        Force {
            n: add3(g, iw, hv),
            f: sub3(g, mv, hw),
        }
    }
}

/// `[p]×`, the cross-product matrix of a 3-vector (`[p]× x = p × x`).
pub fn skew(g: &mut Graph, p: V3) -> M3 {
    let z = g.zero();
    let n = neg3(g, p);
    [z, n[2], p[1], p[2], z, n[0], n[1], p[0], z]
}

/// The full matrix of a symmetric one.
pub fn sym_full(s: &Sym3) -> M3 {
    let e = |i, j| s[sym_index(i, j)];
    [
        e(0, 0),
        e(0, 1),
        e(0, 2),
        e(1, 0),
        e(1, 1),
        e(1, 2),
        e(2, 0),
        e(2, 1),
        e(2, 2),
    ]
}

/// R M Rᵀ for a general M.
fn congruence(g: &mut Graph, r: &M3, m: &M3) -> M3 {
    let rm = mul_mm(g, r, m);
    let rt = [r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]];
    mul_mm(g, &rm, &rt)
}

/// An articulated-body inertia: a symmetric spatial matrix `[[A, B], [Bᵀ, C]]` taking a
/// motion `(ω, v)` to the force `(A ω + B v, Bᵀ ω + C v)`, in a frame's coordinates
/// (a rigid-body inertia `(m, h, Ī)` is `A = Ī`, `B = [h]×`, `C = m 1`; an articulated one
/// is not of that form, Featherstone, *Rigid Body Dynamics Algorithms*, §7.1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Articulated {
    pub a: Sym3,
    pub b: M3,
    pub c: Sym3,
}

impl Articulated {
    pub fn rigid(g: &mut Graph, i: &Inertia) -> Articulated {
        let z = g.zero();
        Articulated {
            a: i.i,
            b: skew(g, i.h),
            c: [i.m, z, z, i.m, z, i.m],
        }
    }

    pub fn add(self, g: &mut Graph, o: Articulated) -> Articulated {
        let mut out = self;
        for (x, y) in out.a.iter_mut().zip(o.a) {
            *x = g.add(*x, y);
        }
        for (x, y) in out.b.iter_mut().zip(o.b) {
            *x = g.add(*x, y);
        }
        for (x, y) in out.c.iter_mut().zip(o.c) {
            *x = g.add(*x, y);
        }
        out
    }

    /// The force of a motion.
    pub fn mul(&self, g: &mut Graph, m: &Motion) -> Force {
        let aw = sym_mul(g, &self.a, m.w);
        let bv = mul_mv(g, &self.b, m.v);
        let btw = mul_mtv(g, &self.b, m.w);
        let cv = sym_mul(g, &self.c, m.v);
        Force {
            n: add3(g, aw, bv),
            f: add3(g, btw, cv),
        }
    }

    /// `self − u wᵀ` for two force-shaped columns whose outer product is known to be
    /// symmetric in sum (the caller subtracts `U D⁻¹ Uᵀ` column by column).
    pub fn sub_outer(self, g: &mut Graph, u: &Force, w: &Force) -> Articulated {
        let mut out = self;
        for j in 0..3 {
            for k in j..3 {
                let s = sym_index(j, k);
                let x = g.mul(u.n[j], w.n[k]);
                out.a[s] = g.sub(out.a[s], x);
                let y = g.mul(u.f[j], w.f[k]);
                out.c[s] = g.sub(out.c[s], y);
            }
            for k in 0..3 {
                let x = g.mul(u.n[j], w.f[k]);
                out.b[3 * j + k] = g.sub(out.b[3 * j + k], x);
            }
        }
        out
    }

    /// The same inertia in A's coordinates, across one step from A to B: `X* I X`.
    pub fn to_parent(self, g: &mut Graph, step: &Step) -> Articulated {
        match step {
            Step::Rot(r) => Articulated {
                a: sym_congruence(g, r, &self.a),
                b: congruence(g, r, &self.b),
                c: sym_congruence(g, r, &self.c),
            },
            Step::Trans(p) => {
                // With P = [p]×: A' = A − (B P + (B P)ᵀ) − P C P, B' = B + P C, C' = C.
                let pm = skew(g, *p);
                let bp = mul_mm(g, &self.b, &pm);
                let pc = mul_mm(g, &pm, &sym_full(&self.c));
                let pcp = mul_mm(g, &pc, &pm);
                let mut a = self.a;
                for j in 0..3 {
                    for k in j..3 {
                        let s = sym_index(j, k);
                        let x = g.add(bp[3 * j + k], bp[3 * k + j]);
                        let x = g.add(x, pcp[3 * j + k]);
                        a[s] = g.sub(a[s], x);
                    }
                }
                let mut b = self.b;
                for (x, y) in b.iter_mut().zip(pc) {
                    *x = g.add(*x, y);
                }
                Articulated { a, b, c: self.c }
            }
        }
    }

    /// The same inertia in a parent's coordinates across `steps` (parent to child order).
    pub fn up(self, g: &mut Graph, steps: &[Step]) -> Articulated {
        steps.iter().rev().fold(self, |x, s| x.to_parent(g, s))
    }
}

/// The rotation taking z onto the unit vector `a` (about `z × a`; the identity for z and a
/// half turn about x for −z), as numbers.
pub fn z_onto(a: [f64; 3]) -> [f64; 9] {
    let c = a[2];
    if c > 1.0 - 1e-15 {
        return [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    }
    if c < -1.0 + 1e-15 {
        return [1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0];
    }
    // Axis k = z × a / |z × a| = (−a_y, a_x, 0)/s, angle with cos c and sin s.
    let s = (a[0] * a[0] + a[1] * a[1]).sqrt();
    let k = [-a[1] / s, a[0] / s, 0.0];
    let kx = [[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]];
    let mut r = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            let delta = if i == j { 1.0 } else { 0.0 };
            r[3 * i + j] = c * delta + s * kx[i][j] + (1.0 - c) * k[i] * k[j];
        }
    }
    r
}

/// `Rz(yaw) Ry(pitch) Rx(roll)` as numbers (URDF's roll-pitch-yaw).
pub fn rpy_matrix(rpy: [f64; 3]) -> [f64; 9] {
    let (sr, cr) = rpy[0].sin_cos();
    let (sp, cp) = rpy[1].sin_cos();
    let (sy, cy) = rpy[2].sin_cos();
    [
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    ]
}

/// A B of numbers.
pub fn mul_numbers(a: &[f64; 9], b: &[f64; 9]) -> [f64; 9] {
    let mut out = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = (0..3).map(|k| a[3 * i + k] * b[3 * k + j]).sum();
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn z_onto_maps_z_to_the_axis_and_is_orthonormal() {
        for a in [
            [0.0, 0.0, 1.0],
            [0.0, 0.0, -1.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.6, 0.8],
            [-0.48, 0.6, -0.64],
        ] {
            let r = z_onto(a);
            for i in 0..3 {
                assert!((r[3 * i + 2] - a[i]).abs() < 1e-15, "{a:?}");
            }
            let rtr = mul_numbers(&[r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]], &r);
            for (k, x) in rtr.iter().enumerate() {
                let want = if k % 4 == 0 { 1.0 } else { 0.0 };
                assert!((x - want).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn snapped_rotation_of_a_quarter_turn_is_a_signed_permutation() {
        let mut g = Graph::new();
        let r = constant_rotation(&mut g, &rpy_matrix([std::f64::consts::FRAC_PI_2, 0.0, 0.0]));
        let v: Vec<f64> = r.iter().map(|&id| g.as_const(id).unwrap()).collect();
        assert_eq!(v, [1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0]);
    }
}
