//! The forward dynamics of the recursive path by the articulated-body algorithm
//! (Featherstone, *Rigid Body Dynamics Algorithms*, §7.3), unrolled into the IR: one pass
//! from the base out for the links' velocities and velocity-product accelerations, one in
//! for the articulated inertias `Iᴬ` and bias forces `pᴬ`, one out for the accelerations,
//! gravity as the base's acceleration `−gravity`. A link of k coordinates (a revolute joint
//! k = 1, a beam up to 3) has a k×k pivot block `D = Sᵀ Iᴬ S + diag(armature)`: the rotors
//! and the integrator's shift are joint-space armature, so `M + diag(shift)` is factorised
//! exactly as it is by the LDLᵀ of the whole matrix, in the order from the tip to the base
//! (the `D`s are the pivots of that factorisation, Featherstone §6.5).

use super::{Force, Inertia, Link, Motion, Tree, V3};
use crate::error::DeriveError;
use crate::ir::{Graph, Id};
use crate::linalg::{ldlt_solve_relative, Guard, Mat};
use crate::spatial::{scale3, Articulated};

/// What the articulated-body recursion needs beside the inputs: the chain, the gravity
/// vector and the rotors' inertias (armature of the first coordinates).
pub struct ForwardInputs {
    pub(super) tree: Tree,
    pub(super) gravity: V3,
    pub(super) rotors: Vec<Id>,
}

/// The name the pivots' guards carry (the matrix whose factorisation they are).
pub const PIVOTS: &str = "M(q) + diag(shift)";

/// One link's pivot block, solved: `U = Iᴬ S` by columns, `D⁻¹ u` and the rows of `D⁻¹ Uᵀ`.
struct Solved {
    u: Vec<Force>,
    dinv_u: Vec<Id>,
    w: Vec<Force>,
}

fn scale_force(g: &mut Graph, f: &Force, s: Id) -> Force {
    Force {
        n: scale3(g, s, f.n),
        f: scale3(g, s, f.f),
    }
}

impl ForwardInputs {
    /// `q̈ = (M(q) + diag(shift))⁻¹ (tau − h(q, q̇) − g(q))` by the articulated-body
    /// algorithm, `tau = f − ∂U/∂q`; with the links' constant rotations apart and merged
    /// into the joints' (as the other recursions), the cheaper kept. The pivots' guards are
    /// in the order they are computed, from the tip to the base (a pivot that vanishes
    /// makes every one after it NaN: the first failing names it).
    pub fn articulated(
        &self,
        g: &mut Graph,
        tau: &[Id],
        shift: &[Id],
    ) -> Result<(Vec<Id>, Vec<Guard>), DeriveError> {
        let armature: Vec<Id> = shift
            .iter()
            .enumerate()
            .map(|(i, &s)| match self.rotors.get(i) {
                Some(&r) => g.add(r, s),
                None => s,
            })
            .collect();
        let mut best: Option<(usize, Vec<Id>, Vec<Guard>)> = None;
        for merged in [false, true] {
            let (qdd, guards) = self.tree.aba(g, tau, &armature, self.gravity, merged)?;
            let roots: Vec<Id> = qdd
                .iter()
                .copied()
                .chain(guards.iter().map(|x| x.node))
                .collect();
            let cost = g.op_count(&roots).total();
            if best.as_ref().is_none_or(|b| cost < b.0) {
                best = Some((cost, qdd, guards));
            }
        }
        let Some((_, qdd, guards)) = best else {
            unreachable!("two variants were tried")
        };
        Ok((qdd, guards))
    }
}

impl Tree {
    /// The three passes; `armature[k]` is added to coordinate k's diagonal.
    fn aba(
        &self,
        g: &mut Graph,
        tau: &[Id],
        armature: &[Id],
        gravity: V3,
        merged: bool,
    ) -> Result<(Vec<Id>, Vec<Guard>), DeriveError> {
        let n = self.links.len();
        // Out: velocities, the velocity-product accelerations c = c_J + v × v_J, Iᴬ = I and
        // pᴬ = v ×* I v.
        let (v, _) = self.velocities(g, merged);
        let mut c = Vec::with_capacity(n);
        let mut ia = Vec::with_capacity(n);
        let mut pa = Vec::with_capacity(n);
        for (i, link) in self.links.iter().enumerate() {
            let vj = self.joint_velocity(g, link);
            let vxj = v[i].cross(g, vj);
            c.push(link.c_j.add(g, vxj));
            ia.push(Articulated::rigid(g, &link.inertia));
            let iv = link.inertia.mul(g, &v[i]);
            pa.push(v[i].cross_force(g, iv));
        }
        // In: each link's pivot block, then its articulated inertia and bias force handed
        // to its parent, `Iᵃ = Iᴬ − U D⁻¹ Uᵀ`, `pᵃ = pᴬ + Iᵃ c + U D⁻¹ u`.
        let mut solved: Vec<Option<Solved>> = (0..n).map(|_| None).collect();
        let mut guards = Vec::new();
        for i in (0..n).rev() {
            let link = &self.links[i];
            let s = solve_block(g, link, &ia[i], &pa[i], tau, armature, &mut guards)?;
            if let Some(p) = link.parent {
                let mut iaa = ia[i];
                for (u, w) in s.u.iter().zip(&s.w) {
                    iaa = iaa.sub_outer(g, u, w);
                }
                let ic = iaa.mul(g, &c[i]);
                let mut pp = pa[i].add(g, ic);
                for (u, &x) in s.u.iter().zip(&s.dinv_u) {
                    let t = scale_force(g, u, x);
                    pp = pp.add(g, t);
                }
                let steps = self.steps(i, merged);
                let up = iaa.up(g, steps);
                ia[p] = ia[p].add(g, up);
                let up = pp.up(g, steps);
                pa[p] = pa[p].add(g, up);
            }
            solved[i] = Some(s);
        }
        // Out: `a' = X a_parent + c`, `q̈ = D⁻¹ u − D⁻¹ Uᵀ a'`, `a = a' + S q̈`; the base
        // accelerates at −gravity.
        let z = g.zero();
        let a0 = Motion {
            w: [z; 3],
            v: crate::spatial::neg3(g, gravity),
        };
        let mut acc: Vec<Motion> = Vec::with_capacity(n);
        let mut qdd = vec![z; tau.len()];
        for (i, link) in self.links.iter().enumerate() {
            let ap = link.parent.map_or(a0, |p| acc[p]);
            let a = ap.down(g, self.steps(i, merged)).add(g, c[i]);
            let Some(s) = &solved[i] else {
                unreachable!("every link is solved on the way in")
            };
            let mut ai = a;
            for ((w, &x), (col, &k)) in
                s.w.iter()
                    .zip(&s.dinv_u)
                    .zip(link.s.iter().zip(&link.coords))
            {
                let wa = w.power(g, &a);
                qdd[k] = g.sub(x, wa);
                let t = col.scale(g, qdd[k]);
                ai = ai.add(g, t);
            }
            acc.push(ai);
        }
        Ok((qdd, guards))
    }
}

/// A link's pivot block `D = Sᵀ Iᴬ S + diag(armature)` and `u = tau − Sᵀ pᴬ`, solved for
/// `D⁻¹ u` and `D⁻¹ Uᵀ` by one LDLᵀ; each pivot guarded relative to the link's own
/// `Sᵀ I S + armature` (a lower bound of the exact pivot), named by its coordinate.
fn solve_block(
    g: &mut Graph,
    link: &Link,
    ia: &Articulated,
    pa: &Force,
    tau: &[Id],
    armature: &[Id],
    guards: &mut Vec<Guard>,
) -> Result<Solved, DeriveError> {
    let k = link.s.len();
    let u: Vec<Force> = link.s.iter().map(|s| ia.mul(g, s)).collect();
    let own: Inertia = link.inertia;
    let mut d = Mat::zeros(g, k, k);
    let mut reference = Vec::with_capacity(k);
    let mut rhs = Mat::zeros(g, k, 7);
    for (a, (sa, &ka)) in link.s.iter().zip(&link.coords).enumerate() {
        for (b, ub) in u.iter().enumerate() {
            let mut x = ub.power(g, sa);
            if a == b {
                x = g.add(x, armature[ka]);
            }
            d.set(a, b, x);
        }
        let is = own.mul(g, sa);
        let r = is.power(g, sa);
        reference.push(g.add(r, armature[ka]));
        let sp = pa.power(g, sa);
        rhs.set(a, 0, g.sub(tau[ka], sp));
        let cols = u[a].n.iter().chain(&u[a].f);
        for (j, &x) in cols.enumerate() {
            rhs.set(a, 1 + j, x);
        }
    }
    let mut local = Vec::new();
    let x = ldlt_solve_relative(g, &d, &rhs, Some(&reference), PIVOTS, &mut local)
        .map_err(DeriveError)?;
    for mut gd in local {
        gd.pivot = link.coords[gd.pivot - 1] + 1;
        guards.push(gd);
    }
    let dinv_u = (0..k).map(|a| x.at(a, 0)).collect();
    let w = (0..k)
        .map(|a| Force {
            n: [x.at(a, 1), x.at(a, 2), x.at(a, 3)],
            f: [x.at(a, 4), x.at(a, 5), x.at(a, 6)],
        })
        .collect();
    Ok(Solved { u, dinv_u, w })
}
