//! The full law's vibration design (issue 13): the fast subsystem on its true input channel,
//! discretised exactly, and a gain that achieves every pole it designs.
//!
//! **The model.** At `(θ, e = 0)` the deflection rows of the equations of motion, integrated
//! once, read `M22 χ̈1 + K22 χ1 = −M21 u` with `χ1 = ∫(e − ē) dt`, `χ2 = χ̇1 = e − ē` and `u`
//! the joints' fast velocity (the drivers turn `V_reff` into `θ̇ = V_reff / Ω` within their
//! 0.42 ms time constant). So `ẋ = A x + B u` with `x = [χ1; χ2]`,
//! `A = [[0, I], [−W, 0]]`, `W = M22⁻¹K22`, `B = [0; b]`, `b = −M22⁻¹M21`: three inputs
//! (all the joints have) acting on the `2 n_f` states through M21, not the `n_f` inputs the
//! paper's eq (46) designs for.
//!
//! **Exact zero-order hold** at `Ts` ([`zoh`]): with `C(t) = cos(√W t)`,
//! `S(t) = sin(√W t)/√W` and `S2(t) = ∫₀ᵗ S`, all power series in `W t²` (no square root, no
//! eigenvectors), `A_d = [[C, S], [−W S, C]]`, `B_d = [S2 b; S b]`, computed at
//! `t = Ts / 2^s` with `|W|∞ t² ≤ 1/8` and brought to `Ts` by the double-angle identities
//! `C(2t) = 2C² − I`, `S(2t) = 2SC`, `S2(2t) = S2 + S² + C S2`. The Euler model of eq (34)
//! (`G`, `H`) is its first-order truncation, too coarse here: FLEBOT II's modes reach
//! `ωTs ≈ 0.40` in the working region at 0.3 kg, 0.55 at 0.1 kg.
//!
//! **The gain** ([`design`]): the minimum-energy stabilising state feedback `u = −K x` of the
//! system scaled by `1/ρ` (`A_d/ρ`, `B_d/ρ`), the discrete LQR with `Q = 0` and
//! `R = diag(Ω)²` (the voltage it spends). Every eigenvalue `λ = e^{±jωTs}` of `A_d` gives
//! the scaled system an eigenvalue `λ/ρ` outside the unit circle, and the minimum-energy
//! feedback reflects each unstable eigenvalue into the circle (`ρ/λ̄`), so the closed loop
//! `A_d − B_d K` has exactly the eigenvalues `ρ² e^{±jω_i Ts}`: each mode keeps its frequency
//! and its radius becomes `r = ρ²`, the design's [`radius`](FullGains::radius). These are the
//! designed poles, achieved through the three real inputs wherever the pair is
//! controllable. Controllability is not guaranteed everywhere: for FLEBOT II a horizontal mode
//! shape can become orthogonal to the one column of M21 that drives it (e.g. near
//! θ = (·, 0.3, −1.8697) at 0.3 kg, far outside the working region). Near such a point the
//! gain grows without bound and rounding moves the poles, so the design refuses where the
//! Gramian's scaled margin falls below [`MIN_MARGIN`] ([`FastError::IllConditioned`], or
//! [`FastError::Uncontrollable`] where it is singular): over the working region the margin is
//! at least 0.15.
//!
//! The Riccati equation with `Q = 0` is linear in `X = P⁻¹`: the Stein equation
//! `X = F X Fᵀ + F B R⁻¹ Bᵀ Fᵀ` with `F = (A_d/ρ)⁻¹`, whose eigenvalues have modulus ρ. It is
//! solved by Smith's doubling, `X ← X + F X Fᵀ`, `F ← F²`, at most [`MAX_DOUBLINGS`] times
//! (each doubles the number of terms summed; ~10 for ρ² = 0.9): bounded work, no allocation,
//! no iteration whose count depends on the data beyond that bound. Then
//! `K = (ρ² R + B_dᵀ X⁻¹ B_d)⁻¹ B_dᵀ X⁻¹ A_d`.
//!
//! Everything is written on `n_f × n_f` blocks (nalgebra's fixed sizes: no `2 n_f` const
//! generic on stable Rust).

use nalgebra::{Cholesky, Const, SMatrix, SVector};

/// Smallest admissible margin of the Gramian: its smallest squared Cholesky pivot after
/// scaling by its diagonal, `D X D` with `D = diag(X)^-½` (1 for a diagonal X, 0 for a
/// singular one). Measured on FLEBOT II (3 589 configurations, θ2 ∈ [0.2, 1.6],
/// θ3 ∈ [−2.5, −0.05], 0.1–0.8 kg, and a scan towards a configuration where a horizontal mode
/// is not controllable): the worst distance of an achieved pole from its designed place grows
/// as the margin falls (1.9e-8 at a margin of 5e-8, 7e-5 at 5e-10, 3e-2 at 3e-12), while
/// the working region's smallest margin is 0.15. Below 1e-7 the design refuses.
pub const MIN_MARGIN: f64 = 1e-7;

/// Most Smith doublings (2^40 terms of the series: enough for any radius ρ² ≤ 1 − 1e-9).
pub const MAX_DOUBLINGS: usize = 40;
/// Most halvings of Ts for the power series of the ZOH (`|W|∞ Ts² ≤ 2^{2·60}/8`).
pub const MAX_HALVINGS: u32 = 60;
/// Terms of the power series in `W t²` (with `|W t²|∞ ≤ 1/8` the first omitted term is below
/// `8^-9 / 18! < 1e-24` of the sum).
const SERIES_TERMS: usize = 9;

/// Why the design has no gain at a configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FastError {
    /// An input (M22, K22, M21, Ts, Ω) is not finite.
    NonFinite,
    /// M22 is not positive definite (Cholesky failed).
    MassNotPositive,
    /// The sampling period is not finite and positive, or so long against the fastest mode
    /// that the ZOH series cannot be brought to it in [`MAX_HALVINGS`] halvings.
    SamplingTime { ts: f64 },
    /// The radius ρ² is not in (0, 1).
    Radius { value: f64 },
    /// The Stein series did not converge in [`MAX_DOUBLINGS`] doublings.
    NotConverged,
    /// The reachability Gramian is nearly singular (its smallest pivot, scaled by its
    /// diagonal, is `margin` < [`MIN_MARGIN`]): a mode the joints can hardly excite here; the
    /// gain would be huge and its poles not the designed ones.
    IllConditioned { margin: f64 },
    /// The reachability Gramian is not positive definite: a mode the joints cannot excite
    /// through M21 here (no finite gain places it).
    Uncontrollable,
    /// An LQ state weight ([`LqWeights`]) is negative or not finite.
    Weights { chi1: f64, chi2: f64 },
}

impl core::fmt::Display for FastError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            FastError::NonFinite => {
                write!(f, "a fast-subsystem term (M22, K22, M21) is not finite")
            }
            FastError::MassNotPositive => write!(f, "M22(theta, 0) is not positive definite"),
            FastError::SamplingTime { ts } => write!(
                f,
                "sampling period {ts} s: not finite and positive, or too long for the ZOH series"
            ),
            FastError::Radius { value } => {
                write!(f, "pole radius {value}: must be inside (0, 1)")
            }
            FastError::NotConverged => write!(
                f,
                "the Stein series of the design did not converge in {MAX_DOUBLINGS} doublings"
            ),
            FastError::IllConditioned { margin } => write!(
                f,
                "a deflection mode the joints can hardly excite here (Gramian margin {margin:.2e} \
                 < {MIN_MARGIN:e}): the gain would be huge"
            ),
            FastError::Weights { chi1, chi2 } => {
                write!(f, "LQ weights {chi1}, {chi2}: must be finite and >= 0")
            }
            FastError::Uncontrollable => write!(
                f,
                "a deflection mode the joints cannot excite through M21 here: no finite gain \
                 places it"
            ),
        }
    }
}

impl core::error::Error for FastError {}

/// A `2n × 2n` matrix as four `n × n` blocks `[[a, b], [c, d]]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blocks<const N: usize> {
    pub a: SMatrix<f64, N, N>,
    pub b: SMatrix<f64, N, N>,
    pub c: SMatrix<f64, N, N>,
    pub d: SMatrix<f64, N, N>,
}

/// A `2n × m` matrix as two `n × m` blocks `[top; bot]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tall<const N: usize, const M: usize> {
    pub top: SMatrix<f64, N, M>,
    pub bot: SMatrix<f64, N, M>,
}

impl<const N: usize> Blocks<N> {
    pub fn mul(&self, o: &Self) -> Self {
        Blocks {
            a: self.a * o.a + self.b * o.c,
            b: self.a * o.b + self.b * o.d,
            c: self.c * o.a + self.d * o.c,
            d: self.c * o.b + self.d * o.d,
        }
    }
    // `#[inline]`, like `is_finite`: with the LQ design as a second caller LLVM put both out
    // of line, 900 instructions more in the full law's tick (callgrind); `inline(always)`
    // instead made the Cortex-M7's full-law tick 700 instructions longer (examples/firmware).
    #[inline]
    pub fn mul_tall<const M: usize>(&self, t: &Tall<N, M>) -> Tall<N, M> {
        Tall {
            top: self.a * t.top + self.b * t.bot,
            bot: self.c * t.top + self.d * t.bot,
        }
    }
    pub fn transpose(&self) -> Self {
        Blocks {
            a: self.a.transpose(),
            b: self.c.transpose(),
            c: self.b.transpose(),
            d: self.d.transpose(),
        }
    }
    fn add(&self, o: &Self) -> Self {
        Blocks {
            a: self.a + o.a,
            b: self.b + o.b,
            c: self.c + o.c,
            d: self.d + o.d,
        }
    }
    fn scale(&self, s: f64) -> Self {
        Blocks {
            a: self.a * s,
            b: self.b * s,
            c: self.c * s,
            d: self.d * s,
        }
    }
    /// Largest |entry|.
    ///
    /// A NaN entry is skipped, as nalgebra's `amax` skips it (callers check finiteness
    /// apart). Written as a compare-and-select rather than four `amax` folds of `f64::max`
    /// (whose NaN rule costs three instructions an entry): the same value, and a tenth of
    /// the full law's tick was these folds in the Smith doubling (callgrind,
    /// `examples/tick_once full_law`).
    pub fn amax(&self) -> f64 {
        let mut m = 0.0f64;
        for block in [&self.a, &self.b, &self.c, &self.d] {
            for x in block.iter() {
                let a = x.abs();
                if a > m {
                    m = a;
                }
            }
        }
        m
    }
    /// Every entry finite.
    #[inline]
    pub fn is_finite(&self) -> bool {
        [&self.a, &self.b, &self.c, &self.d]
            .iter()
            .all(|m| m.iter().all(|x| x.is_finite()))
    }
    /// For a symmetric X: the smallest squared Cholesky pivot of `D X D`,
    /// `D = diag(X)^-½` (the leading block's, then its Schur complement's); `None` when a
    /// diagonal entry or a pivot is not positive.
    pub fn margin(&self) -> Option<f64> {
        let inv_sqrt = |m: &SMatrix<f64, N, N>| -> Option<SVector<f64, N>> {
            let d = m.diagonal();
            if d.iter().all(|x| *x > 0.0 && x.is_finite()) {
                Some(d.map(|x| 1.0 / libm::sqrt(x)))
            } else {
                None
            }
        };
        let (d1, d2) = (inv_sqrt(&self.a)?, inv_sqrt(&self.d)?);
        let scale = |m: &SMatrix<f64, N, N>, l: &SVector<f64, N>, r: &SVector<f64, N>| {
            SMatrix::<f64, N, N>::from_fn(|i, j| m[(i, j)] * l[i] * r[j])
        };
        let (a, b, c, d) = (
            scale(&self.a, &d1, &d1),
            scale(&self.b, &d1, &d2),
            scale(&self.c, &d2, &d1),
            scale(&self.d, &d2, &d2),
        );
        let l11 = Cholesky::<f64, Const<N>>::new(a)?;
        let schur = d - c * l11.solve(&b);
        let ls = Cholesky::<f64, Const<N>>::new((schur + schur.transpose()) * 0.5)?;
        let min_pivot =
            |l: &SMatrix<f64, N, N>| l.diagonal().iter().fold(f64::INFINITY, |m, x| m.min(x * x));
        Some(min_pivot(&l11.l()).min(min_pivot(&ls.l())))
    }
    /// Symmetrise (`(X + Xᵀ)/2`), against rounding drift.
    fn symmetrised(&self) -> Self {
        let off = (self.b + self.c.transpose()) * 0.5;
        Blocks {
            a: (self.a + self.a.transpose()) * 0.5,
            b: off,
            c: off.transpose(),
            d: (self.d + self.d.transpose()) * 0.5,
        }
    }
    /// `X⁻¹ T` for a symmetric positive definite `X` (this), by the Cholesky factors of its
    /// leading block and of its Schur complement; `None` when either is not positive.
    pub fn spd_solve<const M: usize>(&self, t: &Tall<N, M>) -> Option<Tall<N, M>> {
        let l11 = Cholesky::<f64, Const<N>>::new(self.a)?;
        let x11_inv_x12 = l11.solve(&self.b);
        let schur = self.d - self.c * x11_inv_x12;
        let ls = Cholesky::<f64, Const<N>>::new((schur + schur.transpose()) * 0.5)?;
        let y_top = l11.solve(&t.top);
        let bot = ls.solve(&(t.bot - self.c * y_top));
        let top = l11.solve(&(t.top - self.b * bot));
        Some(Tall { top, bot })
    }
}

impl<const N: usize, const M: usize> Tall<N, M> {
    /// `selfᵀ o` (`M × K`).
    pub fn tr_mul<const K: usize>(&self, o: &Tall<N, K>) -> SMatrix<f64, M, K> {
        self.top.transpose() * o.top + self.bot.transpose() * o.bot
    }
    /// `selfᵀ X` for a block matrix `X`: the two `M × N` blocks of the `M × 2N` row.
    pub fn tr_mul_blocks(&self, x: &Blocks<N>) -> (SMatrix<f64, M, N>, SMatrix<f64, M, N>) {
        (
            self.top.transpose() * x.a + self.bot.transpose() * x.c,
            self.top.transpose() * x.b + self.bot.transpose() * x.d,
        )
    }
}

/// The exact zero-order-hold model of the fast subsystem at one configuration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Zoh<const NR: usize, const NF: usize> {
    /// `A_d = exp(A Ts)`.
    pub ad: Blocks<NF>,
    /// `A_d⁻¹ = exp(−A Ts)`.
    pub ad_inv: Blocks<NF>,
    /// `B_d = ∫₀^Ts exp(A s) ds B`.
    pub bd: Tall<NF, NR>,
    /// `W = M22⁻¹ K22`.
    pub w: SMatrix<f64, NF, NF>,
    /// `S2(Ts) = ∫₀^Ts S`: with `C`, `S` (the blocks of `A_d`) the ZOH of a forcing held
    /// on the `χ2` row (`χ̇2 = … + w`: `[S2 w; S w]`; [`crate::observer`]).
    pub s2: SMatrix<f64, NF, NF>,
}

/// The exact ZOH discretisation at `ts` of `M22 χ̈1 + K22 χ1 = −M21 u` (the module doc).
pub fn zoh<const NR: usize, const NF: usize>(
    m22: &SMatrix<f64, NF, NF>,
    k22: &SMatrix<f64, NF, NF>,
    m21: &SMatrix<f64, NF, NR>,
    ts: f64,
) -> Result<Zoh<NR, NF>, FastError> {
    let finite = |s: &[f64]| s.iter().all(|x| x.is_finite());
    if !(finite(m22.as_slice()) && finite(k22.as_slice()) && finite(m21.as_slice())) {
        return Err(FastError::NonFinite);
    }
    if !(ts.is_finite() && ts > 0.0) {
        return Err(FastError::SamplingTime { ts });
    }
    let chol = Cholesky::<f64, Const<NF>>::new(*m22).ok_or(FastError::MassNotPositive)?;
    let w = chol.solve(k22);
    let b = -chol.solve(m21);
    if !(finite(w.as_slice()) && finite(b.as_slice())) {
        return Err(FastError::NonFinite);
    }
    // |W|∞ t² ≤ 1/8 at t = ts / 2^s.
    let norm = (0..NF)
        .map(|r| w.row(r).iter().map(|x| libm::fabs(*x)).sum::<f64>())
        .fold(0.0f64, f64::max);
    let mut s = 0u32;
    let mut t = ts;
    while norm * t * t > 0.125 {
        if s == MAX_HALVINGS {
            return Err(FastError::SamplingTime { ts });
        }
        s += 1;
        t *= 0.5;
    }
    let (mut c, mut sn, mut s2) = series(&w, t);
    let id = SMatrix::<f64, NF, NF>::identity();
    for _ in 0..s {
        let c2 = c * c * 2.0 - id;
        let sn2 = sn * c * 2.0;
        s2 = s2 + sn * sn + c * s2;
        c = c2;
        sn = sn2;
    }
    let ws = w * sn;
    Ok(Zoh {
        ad: Blocks {
            a: c,
            b: sn,
            c: -ws,
            d: c,
        },
        ad_inv: Blocks {
            a: c,
            b: -sn,
            c: ws,
            d: c,
        },
        bd: Tall {
            top: s2 * b,
            bot: sn * b,
        },
        w,
        s2,
    })
}

/// `C(t)`, `S(t)`, `S2(t)` by Horner in `Z = −W t²`:
/// `C = Σ Zᵏ/(2k)!`, `S = t Σ Zᵏ/(2k+1)!`, `S2 = t² Σ Zᵏ/(2k+2)!`.
#[allow(clippy::type_complexity)]
fn series<const N: usize>(
    w: &SMatrix<f64, N, N>,
    t: f64,
) -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
    let z = -w * (t * t);
    let id = SMatrix::<f64, N, N>::identity();
    // Horner: Σ_k Zᵏ / (2k + j)! = (1/j!)(I + Z/((j+1)(j+2)) (I + Z/((j+3)(j+4)) (…))).
    let horner = |j: usize| {
        let mut acc = id;
        for k in (1..SERIES_TERMS).rev() {
            let d = ((2 * k + j - 1) * (2 * k + j)) as f64;
            acc = id + z * acc / d;
        }
        let fact: f64 = (1..=j).map(|i| i as f64).product();
        acc / fact
    };
    (horner(0), horner(1) * t, horner(2) * (t * t))
}

/// The full law's gains at one configuration: `u = −(K1 χ1 + K2 χ2)` (joint velocities, rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FullGains<const NR: usize, const NF: usize> {
    pub k1: SMatrix<f64, NR, NF>,
    pub k2: SMatrix<f64, NR, NF>,
    /// The Gramian's margin ([`Blocks::margin`]; at least [`MIN_MARGIN`]).
    pub margin: f64,
    /// The radius ρ² of every designed pole.
    pub radius: f64,
    /// Smith doublings used.
    pub doublings: usize,
}

/// The minimum-energy gain that places every pole of the ZOH model at `radius` times its
/// open-loop position (the module doc), spending the voltage `Ω u` (`omega`: the drivers'
/// back-emf coefficients).
pub fn design<const NR: usize, const NF: usize>(
    z: &Zoh<NR, NF>,
    radius: f64,
    omega: &SVector<f64, NR>,
) -> Result<FullGains<NR, NF>, FastError> {
    if !(radius > 0.0 && radius < 1.0) {
        return Err(FastError::Radius { value: radius });
    }
    if !omega.iter().all(|x| x.is_finite() && *x > 0.0) {
        return Err(FastError::NonFinite);
    }
    let rho = libm::sqrt(radius);
    // F = (A_d/ρ)⁻¹ = ρ A_d⁻¹; F B = A_d⁻¹ B_d (the ρ's cancel).
    let mut f = z.ad_inv.scale(rho);
    let v = z.ad_inv.mul_tall(&z.bd);
    let r_inv = SMatrix::<f64, NR, NR>::from_diagonal(&omega.map(|o| 1.0 / (o * o)));
    let vr = Tall {
        top: v.top * r_inv,
        bot: v.bot * r_inv,
    };
    let mut x = Blocks {
        a: vr.top * v.top.transpose(),
        b: vr.top * v.bot.transpose(),
        c: vr.bot * v.top.transpose(),
        d: vr.bot * v.bot.transpose(),
    };
    let mut doublings = 0;
    loop {
        let fx = f.mul(&x);
        let inc = fx.mul(&f.transpose());
        x = x.add(&inc).symmetrised();
        doublings += 1;
        let small = inc.amax() <= 1e-17 * x.amax();
        // (`amax` skips NaN: check every entry.)
        if !x.is_finite() {
            return Err(FastError::NonFinite);
        }
        if small {
            break;
        }
        if doublings == MAX_DOUBLINGS {
            return Err(FastError::NotConverged);
        }
        f = f.mul(&f);
    }
    let margin = x.margin().ok_or(FastError::Uncontrollable)?;
    if margin < MIN_MARGIN {
        return Err(FastError::IllConditioned { margin });
    }
    // K = (ρ² R + B_dᵀ X⁻¹ B_d)⁻¹ B_dᵀ X⁻¹ A_d.
    let y = x.spd_solve(&z.bd).ok_or(FastError::Uncontrollable)?;
    let r = SMatrix::<f64, NR, NR>::from_diagonal(&omega.map(|o| o * o));
    let n = r * radius + z.bd.tr_mul(&y);
    let (l1, l2) = y.tr_mul_blocks(&z.ad);
    let chol = Cholesky::<f64, Const<NR>>::new((n + n.transpose()) * 0.5)
        .ok_or(FastError::Uncontrollable)?;
    let k1 = chol.solve(&l1);
    let k2 = chol.solve(&l2);
    if !(k1.iter().chain(k2.iter()).all(|x| x.is_finite())) {
        return Err(FastError::NonFinite);
    }
    Ok(FullGains {
        k1,
        k2,
        margin,
        radius,
        doublings,
    })
}

/// Most Newton steps of the LQ design ([`design_lq`]); each solves one Stein equation by at
/// most [`MAX_DOUBLINGS`] doublings.
pub const MAX_NEWTON: usize = 30;

/// The state weights of an LQ design of the fast subsystem ([`design_lq`]):
/// `Q = blockdiag(chi1 · K22, chi2 · M22)` on `x = [χ1; χ2]` against `R = diag(Ω)²`, V² per
/// kg m². With `chi1 = chi2 = q` the weighted quantity is twice the fast subsystem's energy,
/// `χ2ᵀM22χ2 + χ1ᵀK22χ1` (kinetic and elastic, of the integrated deflection rows): one knob,
/// independent of how the deflections are measured. Both 0: the minimum-energy design.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LqWeights {
    pub chi1: f64,
    pub chi2: f64,
}

impl LqWeights {
    /// Both weights finite and ≥ 0.
    pub fn is_valid(&self) -> bool {
        [self.chi1, self.chi2]
            .iter()
            .all(|w| w.is_finite() && *w >= 0.0)
    }
    /// Both weights 0 (the minimum-energy design).
    pub fn is_zero(&self) -> bool {
        self.chi1 == 0.0 && self.chi2 == 0.0
    }
}

/// `X = Σ_k (Fᵀ)^k C F^k`, the solution of the Stein equation `X = Fᵀ X F + C` for a
/// spectral radius of `F` below 1, by Smith's doubling (at most [`MAX_DOUBLINGS`]); with the
/// doublings used.
fn stein<const N: usize>(mut f: Blocks<N>, c: Blocks<N>) -> Result<(Blocks<N>, usize), FastError> {
    let mut x = c.symmetrised();
    let mut doublings = 0;
    loop {
        let inc = f.transpose().mul(&x).mul(&f);
        x = x.add(&inc).symmetrised();
        doublings += 1;
        if !x.is_finite() {
            return Err(FastError::NonFinite);
        }
        if inc.amax() <= 1e-17 * x.amax() {
            return Ok((x, doublings));
        }
        if doublings == MAX_DOUBLINGS {
            return Err(FastError::NotConverged);
        }
        f = f.mul(&f);
    }
}

/// The LQ gain of the fast subsystem with the state weights `w` ([`LqWeights`]) on the system
/// scaled by `1/ρ` (`ρ² = radius`), `R = diag(Ω)²`: the stabilising solution `P` of
/// `P = ÂᵀPÂ − ÂᵀPB̂(R + B̂ᵀPB̂)⁻¹B̂ᵀPÂ + Q` (`Â = A_d/ρ`, `B̂ = B_d/ρ`) and
/// `K = (ρ²R + B_dᵀPB_d)⁻¹B_dᵀPA_d`. Every closed-loop pole of `A_d − B_d K` lies inside
/// the circle of radius `ρ`; as `Q → 0` they tend to [`design`]'s `ρ² e^{±jωTs}`.
///
/// Solved by Newton's method on the Riccati equation (Hewer's iteration): from the
/// minimum-energy gain [`design`] (stabilising for the scaled system: its scaled poles have
/// modulus ρ), each step solves the Stein equation of the scaled closed loop,
/// `P = Â_cᵀ P Â_c + Q + KᵀRK` ([`MAX_DOUBLINGS`] doublings at most), and takes the gain of
/// that `P`; the iterates stay stabilising and `P` decreases monotonically to the stabilising
/// solution, quadratically near it. At most [`MAX_NEWTON`] steps, until the gain changes by
/// less than 1e-12 of its size: bounded work, no allocation. With both weights 0 the result is
/// [`design`]'s, bit for bit. `doublings` counts every doubling (the minimum-energy design's
/// and the Newton steps').
pub fn design_lq<const NR: usize, const NF: usize>(
    z: &Zoh<NR, NF>,
    radius: f64,
    omega: &SVector<f64, NR>,
    w: &LqWeights,
    k22: &SMatrix<f64, NF, NF>,
    m22: &SMatrix<f64, NF, NF>,
) -> Result<FullGains<NR, NF>, FastError> {
    if !w.is_valid() {
        return Err(FastError::Weights {
            chi1: w.chi1,
            chi2: w.chi2,
        });
    }
    let mut g = design(z, radius, omega)?;
    if !(k22.iter().chain(m22.iter()).all(|x| x.is_finite())) {
        return Err(FastError::NonFinite);
    }
    if w.is_zero() {
        return Ok(g);
    }
    let inv_rho = 1.0 / libm::sqrt(radius);
    let r = SMatrix::<f64, NR, NR>::from_diagonal(&omega.map(|o| o * o));
    let q1 = (k22 + k22.transpose()) * (0.5 * w.chi1);
    let q2 = (m22 + m22.transpose()) * (0.5 * w.chi2);
    let (bt, bb) = (&z.bd.top, &z.bd.bot);
    for _ in 0..MAX_NEWTON {
        let (k1, k2) = (g.k1, g.k2);
        let ac = Blocks {
            a: z.ad.a - bt * k1,
            b: z.ad.b - bt * k2,
            c: z.ad.c - bb * k1,
            d: z.ad.d - bb * k2,
        }
        .scale(inv_rho);
        let (rk1, rk2) = (r * k1, r * k2);
        let c = Blocks {
            a: q1 + k1.transpose() * rk1,
            b: k1.transpose() * rk2,
            c: k2.transpose() * rk1,
            d: q2 + k2.transpose() * rk2,
        };
        let (p, used) = stein(ac, c)?;
        g.doublings += used;
        // K = (ρ²R + B_dᵀ P B_d)⁻¹ B_dᵀ P A_d.
        let pb = p.mul_tall(&z.bd);
        let n = r * radius + z.bd.tr_mul(&pb);
        let (l1, l2) = pb.tr_mul_blocks(&z.ad);
        let chol = Cholesky::<f64, Const<NR>>::new((n + n.transpose()) * 0.5)
            .ok_or(FastError::Uncontrollable)?;
        let (n1, n2) = (chol.solve(&l1), chol.solve(&l2));
        if !(n1.iter().chain(n2.iter()).all(|x| x.is_finite())) {
            return Err(FastError::NonFinite);
        }
        let change = (n1 - k1).amax().max((n2 - k2).amax());
        let size = n1.amax().max(n2.amax());
        g.k1 = n1;
        g.k2 = n2;
        if change <= 1e-12 * size {
            return Ok(g);
        }
    }
    Err(FastError::NotConverged)
}
