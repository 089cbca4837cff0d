//! The full law's vibration design by general `DMatrix` algorithms that share none of
//! `flebot_runtime::fast`'s code: the exact ZOH by nalgebra's matrix exponential of the
//! augmented continuous system, the minimum-energy gain by a Kronecker-product solve of the
//! Stein equation. The oracle of `tests/control/full_law.rs` and of the benchmark
//! `full_law_dmatrix` (`benches/tick.rs`); `flebot eval` prints `poles_achieved_full` from it
//! too (`src/eval.rs` includes this file), so that figure checks the controller's own design.
//! Issue 29's observed law: its LQ gain by a Riccati recursion (`full_law_lq_gain`) and its
//! Kalman filter's error dynamics (`observer_error_dynamics`; `flebot eval`'s `poles_observer`).
#![allow(dead_code)]

use nalgebra::DMatrix;

/// The exact ZOH model `(A_d, B_d)` at `ts` of the fast subsystem `M22 χ̈1 + K22 χ1 = −M21 u`
/// on the true input channel (the full law's model, `flebot_runtime::fast`), computed
/// independently of it: nalgebra's matrix exponential of the augmented continuous system
/// `[[A, B], [0, 0]] ts`.
pub fn full_law_zoh(
    m22: &DMatrix<f64>,
    k22: &DMatrix<f64>,
    m21: &DMatrix<f64>,
    ts: f64,
) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let (nf, nr) = (m21.nrows(), m21.ncols());
    let m22i = m22.clone().try_inverse()?;
    let w = &m22i * k22;
    let b = -(&m22i * m21);
    let n = 2 * nf + nr;
    let mut aug = DMatrix::<f64>::zeros(n, n);
    for i in 0..nf {
        aug[(i, nf + i)] = 1.0;
        for j in 0..nf {
            aug[(nf + i, j)] = -w[(i, j)];
        }
        for j in 0..nr {
            aug[(nf + i, 2 * nf + j)] = b[(i, j)];
        }
    }
    if !aug.iter().all(|x| x.is_finite()) {
        return None;
    }
    let e = (aug * ts).exp();
    Some((
        e.view((0, 0), (2 * nf, 2 * nf)).into_owned(),
        e.view((0, 2 * nf), (2 * nf, nr)).into_owned(),
    ))
}

/// The full law's gain on `(A_d, B_d)` by a road of its own: the minimum-energy feedback of
/// the system scaled by `1/ρ` (`ρ² = radius`), from the Stein equation `X = F X Fᵀ + G`
/// (`F = (A_d/ρ)⁻¹`, `G = F B R⁻¹ Bᵀ Fᵀ`) solved as one linear system
/// `(I − F ⊗ F) vec X = vec G` (LU), then `K = (R + Bᵀ P B)⁻¹ Bᵀ P A`, `P = X⁻¹`,
/// `R = diag(Ω)²`.
pub fn full_law_gain(
    ad: &DMatrix<f64>,
    bd: &DMatrix<f64>,
    omega: &[f64],
    radius: f64,
) -> Option<DMatrix<f64>> {
    let n = ad.nrows();
    if n == 0 {
        return Some(DMatrix::zeros(bd.ncols(), 0));
    }
    let rho = radius.sqrt();
    let a = ad / rho;
    let b = bd / rho;
    let f = a.clone().try_inverse()?;
    let r = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
        omega.len(),
        omega.iter().map(|o| o * o),
    ));
    let ri = r.clone().try_inverse()?;
    let g = &f * &b * &ri * b.transpose() * f.transpose();
    let lhs = DMatrix::<f64>::identity(n * n, n * n) - f.kronecker(&f);
    let vec_g = DMatrix::from_column_slice(n * n, 1, g.as_slice());
    let vec_x = lhs.lu().solve(&vec_g)?;
    let x = DMatrix::from_column_slice(n, n, vec_x.as_slice());
    let p = x.try_inverse()?;
    let lhs = &r + b.transpose() * &p * &b;
    lhs.lu().solve(&(b.transpose() * &p * &a))
}

/// The LQ gain of the full law with state weights `q` (`2n_f × 2n_f`, on `[χ1; χ2]`) on
/// `(A_d, B_d)` scaled by `1/ρ` (`ρ² = radius`), `R = diag(Ω)²` (issue 29), by a road of its
/// own: DMatrix algebra, the Riccati recursion
/// `P ← ÂᵀPÂ − ÂᵀPB̂(R + B̂ᵀPB̂)⁻¹B̂ᵀPÂ + Q` (`Â = A_d/ρ`, `B̂ = B_d/ρ`) iterated from
/// `P = Q` to a fixed point (at most `max_steps`), then `K = (R + B̂ᵀPB̂)⁻¹B̂ᵀPÂ`; `None` when it
/// does not settle. The runtime's `flebot_runtime::fast::design_lq` solves the same equation
/// by Newton's method from the minimum-energy gain.
pub fn full_law_lq_gain(
    ad: &DMatrix<f64>,
    bd: &DMatrix<f64>,
    omega: &[f64],
    radius: f64,
    q: &DMatrix<f64>,
    max_steps: usize,
) -> Option<DMatrix<f64>> {
    let rho = radius.sqrt();
    let a = ad / rho;
    let b = bd / rho;
    let r = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
        omega.len(),
        omega.iter().map(|o| o * o),
    ));
    let gain = |p: &DMatrix<f64>| {
        (&r + b.transpose() * p * &b)
            .lu()
            .solve(&(b.transpose() * p * &a))
    };
    let mut p = q.clone();
    for _ in 0..max_steps {
        let k = gain(&p)?;
        let next = a.transpose() * &p * &a - a.transpose() * &p * &b * &k + q;
        let next = (&next + next.transpose()) * 0.5;
        let change = (&next - &p).amax();
        p = next;
        if !p.iter().all(|x| x.is_finite()) {
            return None;
        }
        if change <= 1e-15 * p.amax() {
            return gain(&p);
        }
    }
    None
}

/// The error dynamics `(I − K H) A_d` of the stationary Kalman filter of the fast state on
/// `(A_d, B_d)` (issue 29: `H = [0 I]`, the strain gauges read `χ2`; `Q = B_d σ_u² B_dᵀ`,
/// `R = σ_e² I`), by DMatrix algebra: the Riccati recursion
/// `P ← A (P − P Hᵀ (H P Hᵀ + R)⁻¹ H P) Aᵀ + Q` iterated from `P = Q` to a fixed point (a
/// step changing `P` by at most 1e-15 of its largest entry), `K = P Hᵀ (H P Hᵀ + R)⁻¹`. `flebot eval` prints its eigenvalues as `poles_observer`.
pub fn observer_error_dynamics(
    ad: &DMatrix<f64>,
    bd: &DMatrix<f64>,
    sigma_e: f64,
    sigma_u: f64,
) -> Result<DMatrix<f64>, &'static str> {
    let n = ad.nrows();
    let nf = n / 2;
    let mut h = DMatrix::<f64>::zeros(nf, n);
    for i in 0..nf {
        h[(i, nf + i)] = 1.0;
    }
    let r = DMatrix::<f64>::identity(nf, nf) * (sigma_e * sigma_e);
    let q = bd * bd.transpose() * (sigma_u * sigma_u);
    let gain = |p: &DMatrix<f64>| {
        (&h * p * h.transpose() + &r)
            .try_inverse()
            .map(|si| p * h.transpose() * si)
            .ok_or("the innovation covariance is singular")
    };
    let mut p = q.clone();
    for _ in 0..100_000 {
        let k = gain(&p)?;
        let post = &p - &k * &h * &p;
        let next = ad * &post * ad.transpose() + &q;
        let change = (&next - &p).amax();
        p = next;
        if !p.iter().all(|x| x.is_finite()) {
            return Err("the Riccati recursion diverged");
        }
        // To round-off: the error contracts by about the filter's slowest pole squared per
        // step (0.95 on FLEBOT II), so a looser stop leaves the fixed point 20× the last
        // change away, and two models equal to a few ulps then give poles that differ at 1e-12.
        if change <= 1e-15 * p.amax() {
            let k = gain(&p)?;
            let id = DMatrix::<f64>::identity(n, n);
            return Ok((id - k * &h) * ad);
        }
    }
    Err("the Riccati recursion did not settle")
}
