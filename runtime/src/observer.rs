//! An observer of the full law's fast state (issue 29): a Kalman filter on the exact ZOH model
//! of [`crate::fast`], scheduled with the configuration (the model of each tick), from the
//! strain gauges and the commanded fast joint motion.
//!
//! **The state** is the design's, `x = [χ1; χ2]` with `χ2 = e − ē` and `χ1` its integral
//! (`M22 χ̈1 + K22 χ1 = −M21 u`, [`crate::fast`]), plus, optionally, a deflection bias `d`
//! (random walk): what the strain gauges read beyond `χ2`, `y = e_meas − ē = χ2 + d + v`,
//! i.e. an error of the controller's `ē` (a stiffness or payload the model does not know, the
//! neglected dynamics of the slow motion). The law acts on `χ̂` only, so a lasting gap between
//! `e` and `ē` is estimated as `d̂` instead of being integrated by `χ1` into a joint motion
//! that the gross-motion law then fights. Without the bias state (`sigma_bias = 0`) a lasting
//! gap drives `χ̂` as it drives the present full law's `χ1`.
//!
//! **The model** of one tick, `x⁺ = A_d x + B_d u + [S2; S] f`, `d⁺ = d + w_d`: `A_d`, `B_d`
//! the exact ZOH at the tick's configuration, `u` the fast joint velocity commanded (the
//! vibration part of `V_ref` over Ω, after the driver limit), and optionally the known forcing
//! `f = −ē̇` that the definition `χ2 = e − ē` puts on the `χ2` row when `ē` moves (the
//! integrated deflection rows read `M22 χ̇2 + K22 χ1 = −M21 u − M22 ē̇`), held over the tick.
//!
//! **The noise**, from the experiment's sensor levels: measurement `v ~ N(0, σ_e² I)` (the
//! strain gauges); process `B_d w_u` with `w_u ~ N(0, σ_u² I)`, the fast joint velocity's
//! uncertainty per tick (the drivers' slip under load, the gross-motion corrections the model
//! does not carry), plus `σ_x² I` on `χ2` (unmodelled forcing); the bias walks by `σ_d` per
//! tick.
//!
//! **The filter** is the time-varying Kalman filter of that model, one Riccati step per tick
//! (`P⁻ = F P Fᵀ + Q`, `S = H P⁻ Hᵀ + σ_e² I`, `K = P⁻ Hᵀ S⁻¹`, `P = P⁻ − K S Kᵀ`, `H = [0 I I]`):
//! optimal for the scheduled model, bounded work (a fixed number of `n_f × n_f` products and
//! one Cholesky factorisation of `S`), no allocation, no iteration. [`steady_state`] gives the
//! stationary gain at one configuration (the filter's poles, `flebot eval`).
//!
//! Everything is on `n_f × n_f` blocks, as in [`crate::fast`] (no `3 n_f` const generic on
//! stable Rust).

use nalgebra::{Cholesky, Const, SMatrix, SVector};

use crate::fast::Zoh;

/// An `n_f × n_f` block.
type Block<const N: usize> = SMatrix<f64, N, N>;

/// The covariance of `[χ1; χ2; d]` as 3 × 3 blocks.
pub type Cov<const N: usize> = [[Block<N>; 3]; 3];

/// Settings of a [`FastObserver`] (checked by [`FastObserver::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObserverSettings {
    /// The strain gauges' noise, standard deviation, m (> 0): `R = σ_e² I`.
    pub sigma_e: f64,
    /// The fast joint velocity's uncertainty per tick, standard deviation, rad/s (≥ 0).
    pub sigma_u: f64,
    /// Unmodelled forcing on `χ2` per tick, standard deviation, m (≥ 0).
    pub sigma_x: f64,
    /// The deflection bias's random walk per tick, standard deviation, m (≥ 0; 0: no bias
    /// state).
    pub sigma_bias: f64,
    /// First standard deviations of `χ1` (m·s), `χ2` (m) and the bias (m) (≥ 0, finite; the
    /// bias's is ignored without a bias state).
    pub initial: [f64; 3],
    /// Feed the known forcing `−ē̇` into the prediction.
    pub forcing: bool,
}

impl ObserverSettings {
    /// The defaults for strain gauges of noise `sigma_e` (m): `σ_u` = 5e-3 rad/s (FLEBOT II's
    /// tachometer level), `σ_x` = 0, no bias state (on FLEBOT II it made the heavy, soft
    /// plants of the sweep fail at Ts/2 and the trial's deflection peaks larger: README), first
    /// deviations of 1e-4 m·s, 1e-4 m and 1e-3 m, the forcing on.
    pub fn new(sigma_e: f64) -> Self {
        ObserverSettings {
            sigma_e,
            sigma_u: 5e-3,
            sigma_x: 0.0,
            sigma_bias: 0.0,
            initial: [1e-4, 1e-4, 1e-3],
            forcing: true,
        }
    }

    fn validate(&self) -> Result<(), ObserverError> {
        let bad = |setting, value| Err(ObserverError::Setting { setting, value });
        if !(self.sigma_e.is_finite() && self.sigma_e > 0.0) {
            return bad("sigma_e", self.sigma_e);
        }
        for (setting, v) in [
            ("sigma_u", self.sigma_u),
            ("sigma_x", self.sigma_x),
            ("sigma_bias", self.sigma_bias),
            ("initial[0]", self.initial[0]),
            ("initial[1]", self.initial[1]),
            ("initial[2]", self.initial[2]),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(setting, v);
            }
        }
        Ok(())
    }

    /// Whether the bias state is on.
    pub fn bias(&self) -> bool {
        self.sigma_bias > 0.0
    }
}

/// Why the observer refused a step (its state is then untouched).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ObserverError {
    /// A setting out of its range.
    Setting { setting: &'static str, value: f64 },
    /// An input (the measurement, the model, the input, the forcing) is not finite.
    NonFinite { what: &'static str },
    /// The innovation covariance is not positive definite (a covariance went wrong).
    Innovation,
}

impl core::fmt::Display for ObserverError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            ObserverError::Setting { setting, value } => {
                write!(f, "observer setting {setting} = {value} is out of range")
            }
            ObserverError::NonFinite { what } => write!(f, "observer: {what} is not finite"),
            ObserverError::Innovation => write!(
                f,
                "observer: the innovation covariance is not positive definite"
            ),
        }
    }
}

impl core::error::Error for ObserverError {}

/// The estimate `[χ̂1; χ̂2; d̂]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FastEstimate<const NF: usize> {
    pub chi1: SVector<f64, NF>,
    pub chi2: SVector<f64, NF>,
    pub bias: SVector<f64, NF>,
}

impl<const NF: usize> FastEstimate<NF> {
    fn zeros() -> Self {
        FastEstimate {
            chi1: SVector::zeros(),
            chi2: SVector::zeros(),
            bias: SVector::zeros(),
        }
    }
    fn is_finite(&self) -> bool {
        self.chi1
            .iter()
            .chain(self.chi2.iter())
            .chain(self.bias.iter())
            .all(|x| x.is_finite())
    }
}

/// The time-varying Kalman filter of the fast state (the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FastObserver<const NF: usize> {
    settings: ObserverSettings,
    x: FastEstimate<NF>,
    p: Cov<NF>,
    /// The last innovation `y − (χ̂2⁻ + d̂⁻)`.
    innovation: SVector<f64, NF>,
    corrections: u64,
}

fn zero_cov<const N: usize>() -> Cov<N> {
    [[Block::<N>::zeros(); 3]; 3]
}

fn finite<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> bool {
    m.iter().all(|x| x.is_finite())
}

impl<const NF: usize> FastObserver<NF> {
    /// An observer starting at `x = 0` with the settings' first covariance.
    pub fn new(settings: ObserverSettings) -> Result<Self, ObserverError> {
        settings.validate()?;
        let mut o = FastObserver {
            settings,
            x: FastEstimate::zeros(),
            p: zero_cov(),
            innovation: SVector::zeros(),
            corrections: 0,
        };
        o.reset();
        Ok(o)
    }

    pub fn settings(&self) -> &ObserverSettings {
        &self.settings
    }

    /// Back to `x = 0` and the first covariance.
    pub fn reset(&mut self) {
        let s = &self.settings;
        let id = Block::<NF>::identity();
        self.x = FastEstimate::zeros();
        self.p = zero_cov();
        self.p[0][0] = id * (s.initial[0] * s.initial[0]);
        self.p[1][1] = id * (s.initial[1] * s.initial[1]);
        if s.bias() {
            self.p[2][2] = id * (s.initial[2] * s.initial[2]);
        }
        self.innovation = SVector::zeros();
        self.corrections = 0;
    }

    /// The current estimate (after [`correct`](Self::correct): the filtered one; after
    /// [`predict`](Self::predict): the prediction for the next tick).
    pub fn estimate(&self) -> &FastEstimate<NF> {
        &self.x
    }

    /// The covariance of the estimate, 3 × 3 blocks (`χ1`, `χ2`, bias).
    pub fn covariance(&self) -> &Cov<NF> {
        &self.p
    }

    /// The last innovation, m.
    pub fn innovation(&self) -> &SVector<f64, NF> {
        &self.innovation
    }

    /// Corrections since the start.
    pub fn corrections(&self) -> u64 {
        self.corrections
    }

    /// Replace `χ̂1` (the controller's integrator bound scales it back; the covariance is
    /// kept).
    pub fn set_chi1(&mut self, chi1: &SVector<f64, NF>) {
        if chi1.iter().all(|x| x.is_finite()) {
            self.x.chi1 = *chi1;
        }
    }

    /// The measurement update with `y = e_meas − ē` (m). On an error nothing changes.
    pub fn correct(&mut self, y: &SVector<f64, NF>) -> Result<(), ObserverError> {
        if !finite(y) {
            return Err(ObserverError::NonFinite {
                what: "e_meas - e_bar",
            });
        }
        let s = &self.settings;
        let p = &self.p;
        // P Hᵀ, block column i: P_i2 + P_id.
        let ph = [p[0][1] + p[0][2], p[1][1] + p[1][2], p[2][1] + p[2][2]];
        let sv = ph[1] + ph[2];
        let r = Block::<NF>::identity() * (s.sigma_e * s.sigma_e);
        let innov_cov = (sv + sv.transpose()) * 0.5 + r;
        let chol = Cholesky::<f64, Const<NF>>::new(innov_cov).ok_or(ObserverError::Innovation)?;
        let nu = y - (self.x.chi2 + self.x.bias);
        // K_i = (P Hᵀ)_i S⁻¹; S symmetric, so K_iᵀ = S⁻¹ (P Hᵀ)_iᵀ.
        let kt = ph.map(|b| chol.solve(&b.transpose()));
        let mut x = self.x;
        x.chi1 += kt[0].transpose() * nu;
        x.chi2 += kt[1].transpose() * nu;
        if s.bias() {
            x.bias += kt[2].transpose() * nu;
        }
        let mut np = *p;
        for i in 0..3 {
            for j in 0..3 {
                // P_ij − K_i S K_jᵀ = P_ij − (P Hᵀ)_i S⁻¹ (P Hᵀ)_jᵀ.
                np[i][j] -= ph[i] * kt[j];
            }
        }
        let np = symmetrised(&np);
        if !x.is_finite() || !np.iter().flatten().all(finite) {
            return Err(ObserverError::NonFinite {
                what: "the corrected estimate",
            });
        }
        self.x = x;
        self.p = np;
        self.innovation = nu;
        self.corrections = self.corrections.saturating_add(1);
        Ok(())
    }

    /// The time update to the next tick with this tick's model `z`, the fast input `u`
    /// (rad/s) and `ē̇` (m/s; used with the settings' `forcing`). On an error nothing changes.
    pub fn predict<const NR: usize>(
        &mut self,
        z: &Zoh<NR, NF>,
        u: &SVector<f64, NR>,
        e_bar_rate: &SVector<f64, NF>,
    ) -> Result<(), ObserverError> {
        if !(finite(u) && finite(e_bar_rate)) {
            return Err(ObserverError::NonFinite {
                what: "the fast input or e_bar_rate",
            });
        }
        let s = &self.settings;
        let a = &z.ad;
        let x = &self.x;
        let mut chi1 = a.a * x.chi1 + a.b * x.chi2 + z.bd.top * u;
        let mut chi2 = a.c * x.chi1 + a.d * x.chi2 + z.bd.bot * u;
        if s.forcing {
            chi1 -= z.s2 * e_bar_rate;
            chi2 -= a.b * e_bar_rate;
        }
        let p = &self.p;
        // F P Fᵀ with F = [[a, b, 0], [c, d, 0], [0, 0, I]].
        let f = [[a.a, a.b], [a.c, a.d]];
        // (F P) rows 0, 1; row 2 is P's.
        let mut fp = zero_cov::<NF>();
        for (i, fi) in f.iter().enumerate() {
            for (j, fpij) in fp[i].iter_mut().enumerate() {
                *fpij = fi[0] * p[0][j] + fi[1] * p[1][j];
            }
        }
        fp[2] = p[2];
        let mut np = zero_cov::<NF>();
        for i in 0..3 {
            for (j, fj) in f.iter().enumerate() {
                np[i][j] = fp[i][0] * fj[0].transpose() + fp[i][1] * fj[1].transpose();
            }
            np[i][2] = fp[i][2];
        }
        // Q: B_d σ_u² B_dᵀ on [χ1; χ2], σ_x² I on χ2, σ_d² I on the bias.
        let (bt, bb) = (&z.bd.top, &z.bd.bot);
        let su2 = s.sigma_u * s.sigma_u;
        np[0][0] += bt * bt.transpose() * su2;
        np[0][1] += bt * bb.transpose() * su2;
        np[1][0] += bb * bt.transpose() * su2;
        np[1][1] += bb * bb.transpose() * su2 + Block::<NF>::identity() * (s.sigma_x * s.sigma_x);
        if s.bias() {
            np[2][2] += Block::<NF>::identity() * (s.sigma_bias * s.sigma_bias);
        }
        let np = symmetrised(&np);
        let next = FastEstimate {
            chi1,
            chi2,
            bias: x.bias,
        };
        if !next.is_finite() || !np.iter().flatten().all(finite) {
            return Err(ObserverError::NonFinite {
                what: "the predicted estimate",
            });
        }
        self.x = next;
        self.p = np;
        Ok(())
    }
}

/// `(P + Pᵀ) / 2` blockwise.
fn symmetrised<const N: usize>(p: &Cov<N>) -> Cov<N> {
    let mut o = *p;
    for i in 0..3 {
        for j in 0..3 {
            o[i][j] = (p[i][j] + p[j][i].transpose()) * 0.5;
        }
    }
    o
}

/// The stationary filter at one configuration: the Kalman gain `K` (3 blocks: `χ1`, `χ2`,
/// bias rows) after the Riccati recursion on the fixed model `z` has settled (at most
/// `max_steps` steps, until the covariance changes by less than 1e-12 of its size), and the
/// steps taken; `None` when it did not settle or a step failed. The filter's error dynamics are
/// `(I − K H) F` (its poles: [`error_dynamics`]).
pub fn steady_state<const NR: usize, const NF: usize>(
    settings: ObserverSettings,
    z: &Zoh<NR, NF>,
    max_steps: usize,
) -> Option<([Block<NF>; 3], usize)> {
    let mut o = FastObserver::<NF>::new(settings).ok()?;
    let zero_u = SVector::<f64, NR>::zeros();
    let zero_f = SVector::<f64, NF>::zeros();
    let y = SVector::<f64, NF>::zeros();
    let amax = |p: &Cov<NF>| p.iter().flatten().fold(0.0f64, |m, b| m.max(b.amax()));
    let r = Block::<NF>::identity() * (settings.sigma_e * settings.sigma_e);
    let mut last = o.p;
    for step in 1..=max_steps {
        o.predict(z, &zero_u, &zero_f).ok()?;
        let prior = o.p;
        o.correct(&y).ok()?;
        let diff =
            o.p.iter()
                .flatten()
                .zip(last.iter().flatten())
                .fold(0.0f64, |m, (a, b)| m.max((a - b).amax()));
        last = o.p;
        if step > 1 && diff <= 1e-12 * amax(&o.p) {
            // The gain of this step, from its prior: K_i = (P⁻ Hᵀ)_i S⁻¹.
            let ph = [
                prior[0][1] + prior[0][2],
                prior[1][1] + prior[1][2],
                prior[2][1] + prior[2][2],
            ];
            let sv = ph[1] + ph[2];
            let chol = Cholesky::<f64, Const<NF>>::new((sv + sv.transpose()) * 0.5 + r)?;
            return Some((ph.map(|b| chol.solve(&b.transpose()).transpose()), step));
        }
    }
    None
}

/// The error dynamics `(I − K H) F` of the filter with gain `k` on the model `z`, as a dense
/// `3n_f × 3n_f` row-major array written into `out` (`out.len() ≥ 9 n_f²`; only the first
/// `2n_f` rows and columns without a bias state are meaningful, the bias rows then being
/// `[0 0 I]`).
pub fn error_dynamics<const NR: usize, const NF: usize>(
    z: &Zoh<NR, NF>,
    k: &[Block<NF>; 3],
    out: &mut [f64],
) -> bool {
    let n = 3 * NF;
    if out.len() < n * n {
        return false;
    }
    // F = [[a, b, 0], [c, d, 0], [0, 0, I]], H = [0, I, I].
    let id = Block::<NF>::identity();
    let zero = Block::<NF>::zeros();
    let f = [
        [z.ad.a, z.ad.b, zero],
        [z.ad.c, z.ad.d, zero],
        [zero, zero, id],
    ];
    // (I − K H) F = F − K (H F), H F = [c, d + 0, I]… rows of F: H F = F_1 + F_2.
    let hf = [f[1][0] + f[2][0], f[1][1] + f[2][1], f[1][2] + f[2][2]];
    for bi in 0..3 {
        for bj in 0..3 {
            let blk = f[bi][bj] - k[bi] * hf[bj];
            for r in 0..NF {
                for c in 0..NF {
                    out[(bi * NF + r) * n + bj * NF + c] = blk[(r, c)];
                }
            }
        }
    }
    true
}
