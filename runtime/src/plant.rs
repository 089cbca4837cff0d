//! The plant: a simulator of the arm that a generated model describes, for closing the loop
//! around a [`Controller`](crate::controller::Controller). Generic over any generated
//! [`ArmModel`]; no allocation, `no_std`-compatible.
//!
//! # Equations of motion
//!
//! `M(q) q̈ + h(q, q̇) + ∂(U + V_g)/∂q + D q̇ = [τ; 0]` with `q = [θ | e]`, where
//! - `M` is [`ArmModel::mass_matrix`] (blocks M11, M12, M21, M22),
//! - `h` is [`ArmModel::coriolis`],
//! - `∂U/∂q = [u1; u2]` is [`ArmModel::elastic_force`], `∂V_g/∂q = [g1; g2]` is
//!   [`ArmModel::gravity`],
//! - `τ = Ψ (V_ref − Ω θ̇)`, the velocity-reference motor drivers of eq (11) (`A::DRIVERS`:
//!   Ψ, Ω), `V_ref` held constant over each sampling period `Ts` (zero-order hold),
//! - `D = diag(0, d)` is a light structural damping on the deflections only:
//!   `d_i = 2 ζ √(K22_ii · M22_ii)` (a damping ratio ζ per deflection as if each were a single
//!   mass on a spring), with `K22` and `M22` evaluated at the initial configuration and
//!   **ζ = 0.01** by default ([`DEFAULT_DAMPING_RATIO`]).
//!
//! The accelerations come from the block Schur complement, with no matrix larger than
//! NR×NR or NF×NF: `M11 = L Lᵀ` (Cholesky), `S = M22 − M21 M11⁻¹ M12` (Cholesky),
//! `ë = S⁻¹ (r2 − M21 M11⁻¹ r1)`, `θ̈ = M11⁻¹ (r1 − M12 ë)`.
//!
//! # Integration
//!
//! Every integrator evaluates the model only through one private function, the shifted
//! forward dynamics `(M(q) + diag(shift))⁻¹ (f − h − g − ∂U/∂q)` (`Plant::dynamics`; `shift =
//! 0` is the plain forward dynamics). Two are selectable ([`Integrator`]):
//!
//! - **ROS34PW2** (the default, [`DEFAULT_ROSW_STEPS`] = 8 steps per `Ts`, `h ≈ 0.98 ms`; 4
//!   evaluations per step, 32 per `Ts`): the 4-stage, stiffly accurate Rosenbrock-W method of
//!   Rang & Angermann (BIT 45, 2005), of order 3 and L-stable with one W matrix per step (here
//!   each stage's own, see below: measured order 2–2.5 with the drivers on). The stiffest part of the FLEBOT II
//!   plant is not a deflection mode but the drivers' back-emf damping, linear in the velocity:
//!   the force is `F(q, q̇) − C q̇` with `C = diag(Ψ_i Ω_i, d_i)`, which puts a real eigenvalue
//!   near `−Ψ_i Ω_i / m_i` (time constant 0.42 ms against `Ts` = 7.8 ms; `m_i` the inertia a
//!   driver sees). The W matrix uses the Jacobian approximation `J = [[0, I], [0, −M⁻¹C]]`
//!   (the kinematics `q̇ = v` and the damping), so that stage `i`, at
//!   `Y_i = y + h Σ_{j<i} α_ij s_j = (Q_i, V_i)`, is **one** shifted call:
//!   `(M(Q_i) + γ h C) a_i = F(Q_i, V_i) − C w_i` with `w_i = V_i + h Σ_{j<i} γ_ij a_j`, and
//!   the position slope is `w_i + γ h a_i` (the identity block of `J`: the positions integrate
//!   the implicit velocity, which is what keeps the drivers' fast transient after each jump
//!   of the zero-order-held `V_ref` out of the positions; with the explicit `V_i` instead the
//!   tip errors are 25 times larger). `γ h Ψ Ω / m` is about 2 at this step, and the method is
//!   L-stable, so the step is bounded by the accuracy on the 3–8 Hz modes, not by the drivers.
//!   The W matrix is the stage's own `M(Q_i) + γ h C` (what the one shifted solve gives), not
//!   one matrix per step; with the drivers on, the measured order is about 2 to 2.5 from
//!   `Ts/4` on and lower at larger steps (order reduction at `h/τ` near 9); 3 with `C = 0`.
//! - **RK4**, classical and explicit, `substeps` per `Ts` (4 evaluations each; the former
//!   default was 64, [`DEFAULT_SUBSTEPS`]); stable while `h` stays below about 2.3 driver time
//!   constants (Ts/8), see [`Plant::time_scales`] (|λ h| < 2.78 on the real axis, < 2.83 on
//!   the imaginary one).
//!
//! Measured on FLEBOT II (`models/tests/runtime/integrator.rs`, `integrator_study`; reference RK4 at
//! `Ts/1024`; the forced run is 4 s open loop from a moving state under the holding voltage
//! plus a sine and a square wave per joint; the trials are `flebot simulate`'s 1 and 2 in
//! closed loop; energy drift: max |E − E0| / (E0 − E_eq) over 5 s, drivers off, ζ = 0, from a
//! deflected moving state; wall time on a shared 2-core machine, release):
//!
//! | method | calls/Ts | µs/Ts | forced end / max tip error, mm | trials 1, 2 end, mm | trials max, mm | energy drift |
//! |---|---|---|---|---|---|---|
//! | RK4 Ts/64 | 256 | 183 | 1.0e-8 / 1.8e-7 | 7.2e-8, 3.7e-7 | 1.3e-6 | 5.1e-12 |
//! | RK4 Ts/32 | 128 | 92 | 2.1e-7 / 3.4e-6 | 1.5e-6, 7.7e-6 | 2.8e-5 | 6.0e-11 |
//! | RK4 Ts/16 | 64 | 48 | 6.2e-6 / 7.3e-5 | 4.5e-5, 2.3e-4 | 8.3e-4 | 1.8e-9 |
//! | RK4 Ts/8 | 32 | 26 | 6.7e-4 / 2.8e-3 | 3.6e-3, 1.2e-2 | 5.5e-2 | 5.6e-8 |
//! | ROS34PW2 Ts/2 | 8 | 9 | 1.8e-2 / 2.4e-2 | 6.4e-3, 9.0e-3 | 8.6e-2 | 3.0e-3 |
//! | ROS34PW2 Ts/4 | 16 | 15 | 3.5e-3 / 5.3e-3 | 2.1e-3, 7.7e-3 | 3.6e-2 | 3.6e-4 |
//! | **ROS34PW2 Ts/8** | 32 | 28 | 6.1e-4 / 1.0e-3 | 1.9e-4, 7.3e-4 | 4.2e-3 | 4.5e-5 |
//!
//! The default keeps every tip error, end and maximum, below 0.01 mm with a margin (Ts/4
//! meets the end errors but not the maxima of the trials). RK4 at the same 32 calls is 10
//! times less accurate in closed loop (its step is at 2.3 driver time constants, at the
//! edge of its stability region); RK4 at Ts/16 is more accurate still, at twice the cost.
//! Unforced and undamped (`C = 0`), the W-method dissipates the elastic modes slightly
//! (order 3: the drift shrinks 8 times per halving of `h`); RK4 conserves energy to round-off
//! at Ts/64.
//!
//! # Sensors
//!
//! Encoders `θ`, strain gauges `e` and tachometers `θ̇`, each with optional additive Gaussian
//! noise of a given standard deviation (`rand`'s seeded `SmallRng` and `rand_distr`'s
//! `StandardNormal`, both without `std`), and the strain gauges with an optional first-order low-pass of time
//! constant `gauge_filter` (s), integrated exactly over each substep on the true deflection;
//! the noise is added when sampling, after the filter.
//!
//! # Initial states
//!
//! [`static_deflection`] solves `u2(θ, e) + g2(θ, e) = 0` for `e` by Newton with `K22` as the
//! Jacobian (exact for an elastic energy quadratic in `e` and a gravity potential linear in
//! `e`); [`static_equilibrium`] adds Newton on `p(θ, e*(θ)) = p_target` from a guess of `θ` (the
//! guess picks the inverse-kinematics branch); [`holding_voltage`] is the `V_ref` that holds
//! a configuration at rest, `Ψ⁻¹ (u1 + g1)`.
//!
//! This file is long: one type, the plant, with its integrators; its module doc keeps the
//! measurements behind the default integrator.

use nalgebra::{Cholesky, Const, DimMin, SMatrix, SVector};

use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

use crate::Measurement;
use crate::{math, ArmModel, Drivers, Singular};

/// Default RK4 substeps per sampling period (for [`Integrator::Rk4`]).
pub const DEFAULT_SUBSTEPS: usize = 64;
/// Default ROS34PW2 steps per sampling period (for [`Integrator::RosenbrockW`]).
pub const DEFAULT_ROSW_STEPS: usize = 8;
/// Most integration steps per sampling period any integrator accepts.
pub const MAX_STEPS: usize = 1 << 16;
/// Largest relative stiffness error of a plant ([`PlantSettings::stiffness_error`]).
pub const MAX_STIFFNESS_ERROR: f64 = 10.0;

/// The integrator of a [`Plant`] (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Integrator {
    /// Classical explicit RK4, `substeps` equal steps per `ts` (4 model evaluations each).
    Rk4 { substeps: usize },
    /// ROS34PW2, a 4-stage, stiffly accurate Rosenbrock-W method (order 3, L-stable with one W
    /// per step; each stage uses its own M here, see the module doc) that
    /// treats the linear damping `C q̇` (drivers' back-emf and structural damping) linearly
    /// implicitly; `steps` equal steps per `ts` (4 model evaluations each).
    RosenbrockW { steps: usize },
}

impl Integrator {
    /// The default: [`Integrator::RosenbrockW`] with [`DEFAULT_ROSW_STEPS`].
    pub const DEFAULT: Integrator = Integrator::RosenbrockW {
        steps: DEFAULT_ROSW_STEPS,
    };

    /// Integration steps per sampling period.
    pub fn steps(&self) -> usize {
        match *self {
            Integrator::Rk4 { substeps } => substeps,
            Integrator::RosenbrockW { steps } => steps,
        }
    }

    /// Model evaluations (calls of the shifted forward dynamics) per sampling period.
    pub fn calls_per_period(&self) -> usize {
        4 * self.steps()
    }

    /// The same method with `n` steps per sampling period.
    pub fn with_steps(&self, n: usize) -> Integrator {
        match *self {
            Integrator::Rk4 { .. } => Integrator::Rk4 { substeps: n },
            Integrator::RosenbrockW { .. } => Integrator::RosenbrockW { steps: n },
        }
    }
}

impl Default for Integrator {
    fn default() -> Self {
        Integrator::DEFAULT
    }
}

impl core::fmt::Display for Integrator {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Integrator::Rk4 { substeps } => write!(f, "RK4 h = Ts/{substeps}"),
            Integrator::RosenbrockW { steps } => write!(f, "ROS34PW2 h = Ts/{steps}"),
        }
    }
}
/// Default structural damping ratio ζ of every deflection.
pub const DEFAULT_DAMPING_RATIO: f64 = 0.01;

/// Why a plant operation failed.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlantError {
    /// A setting out of its range.
    Settings { setting: &'static str, value: f64 },
    /// The mass matrix (or `K22`, or `J_θ`) is not invertible here.
    Singular(Singular),
    /// The state or an acceleration became NaN or infinite at time `t`.
    NonFinite { t: f64 },
    /// A Newton iteration did not converge.
    NoConvergence { what: &'static str, residual: f64 },
    /// The model has no motor drivers (its spec has no `[actuators]`), and the operation
    /// needs them.
    NoDrivers,
}

impl core::fmt::Display for PlantError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            PlantError::Settings { setting, value } => {
                write!(f, "plant setting {setting} = {value} is out of range")
            }
            PlantError::Singular(s) => write!(f, "{s}"),
            PlantError::NonFinite { t } => write!(f, "the plant state is not finite at t = {t} s"),
            PlantError::NoConvergence { what, residual } => {
                write!(f, "{what} did not converge (residual {residual:.3e})")
            }
            PlantError::NoDrivers => write!(
                f,
                "the model has no motor drivers (its spec has no [actuators]): the plant needs Psi and Omega to turn V_ref into torque"
            ),
        }
    }
}

impl core::error::Error for PlantError {}

/// Standard deviations of the additive sensor noise (0: none).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct Noise {
    /// Encoders, rad.
    pub theta: f64,
    /// Strain gauges, m.
    pub e: f64,
    /// Tachometers, rad/s.
    pub theta_dot: f64,
}

/// Settings of a [`Plant`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantSettings {
    /// Zero-order-hold period of `V_ref` (the controller's sampling period), s.
    pub ts: f64,
    /// The integrator and its steps per `ts` (1 to [`MAX_STEPS`]).
    pub integrator: Integrator,
    /// Structural damping ratio ζ of each deflection (≥ 0; 0: undamped).
    pub damping_ratio: f64,
    /// Whether the motor drivers act (`τ = Ψ(V_ref − Ω θ̇)`); off: `τ = 0`.
    pub drivers: bool,
    pub noise: Noise,
    /// Time constant of the strain gauges' first-order low-pass, s (0: none).
    pub gauge_filter: f64,
    /// Seed of the noise generator.
    pub seed: u64,
    /// Relative error of the plant's stiffness against its model (0: the model's): every
    /// elastic force `∂U/∂q` of the plant is `(1 + stiffness_error) ∂U/∂q` of the model, so
    /// `U`, `K22`, the static sag (`1 / (1 + error)` for an elastic energy quadratic in `e`)
    /// and the mode frequencies (`√(1 + error)` with the joints held) follow; exact for any
    /// spec. In (−1, [`MAX_STIFFNESS_ERROR`]].
    pub stiffness_error: f64,
}

impl PlantSettings {
    /// The defaults for model `A`: `ts = A::TS`, [`Integrator::DEFAULT`] (ROS34PW2 at
    /// `Ts/8`), ζ = 0.01, drivers on, no noise, no gauge filter, seed 1.
    pub fn for_model<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>() -> Self {
        PlantSettings {
            ts: A::TS,
            integrator: Integrator::DEFAULT,
            damping_ratio: DEFAULT_DAMPING_RATIO,
            drivers: true,
            noise: Noise::default(),
            gauge_filter: 0.0,
            seed: 1,
            stiffness_error: 0.0,
        }
    }

    /// The factor `1 + stiffness_error` of every elastic force.
    pub fn stiffness_scale(&self) -> f64 {
        1.0 + self.stiffness_error
    }

    fn validate(&self) -> Result<(), PlantError> {
        let bad = |setting, value| Err(PlantError::Settings { setting, value });
        if !(self.ts.is_finite() && self.ts > 0.0) {
            return bad("ts", self.ts);
        }
        let n = self.integrator.steps();
        if !(1..=MAX_STEPS).contains(&n) {
            let name = match self.integrator {
                Integrator::Rk4 { .. } => "integrator.substeps",
                Integrator::RosenbrockW { .. } => "integrator.steps",
            };
            return bad(name, n as f64);
        }
        if !(self.damping_ratio.is_finite() && self.damping_ratio >= 0.0) {
            return bad("damping_ratio", self.damping_ratio);
        }
        if !(self.stiffness_error > -1.0 && self.stiffness_error <= MAX_STIFFNESS_ERROR) {
            return bad("stiffness_error", self.stiffness_error);
        }
        for (name, v) in [
            ("noise.theta", self.noise.theta),
            ("noise.e", self.noise.e),
            ("noise.theta_dot", self.noise.theta_dot),
            ("gauge_filter", self.gauge_filter),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, v);
            }
        }
        Ok(())
    }
}

/// The mechanical state `(θ, e, θ̇, ė)`. Also used for its time derivative
/// `(θ̇, ė, θ̈, ë)` inside the integrator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantState<const NR: usize, const NF: usize> {
    pub theta: SVector<f64, NR>,
    pub e: SVector<f64, NF>,
    pub theta_dot: SVector<f64, NR>,
    pub e_dot: SVector<f64, NF>,
}

impl<const NR: usize, const NF: usize> Default for PlantState<NR, NF> {
    fn default() -> Self {
        PlantState {
            theta: SVector::zeros(),
            e: SVector::zeros(),
            theta_dot: SVector::zeros(),
            e_dot: SVector::zeros(),
        }
    }
}

impl<const NR: usize, const NF: usize> PlantState<NR, NF> {
    /// At rest at `(θ, e)`.
    pub fn at_rest(theta: SVector<f64, NR>, e: SVector<f64, NF>) -> Self {
        PlantState {
            theta,
            e,
            ..Default::default()
        }
    }

    /// `self + h · d`.
    fn axpy(&self, h: f64, d: &Self) -> Self {
        PlantState {
            theta: self.theta + d.theta * h,
            e: self.e + d.e * h,
            theta_dot: self.theta_dot + d.theta_dot * h,
            e_dot: self.e_dot + d.e_dot * h,
        }
    }

    pub fn is_finite(&self) -> bool {
        self.theta
            .iter()
            .chain(self.e.iter())
            .chain(self.theta_dot.iter())
            .chain(self.e_dot.iter())
            .all(|x| x.is_finite())
    }
}

/// Kinetic, elastic and gravitational energy, J.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Energy {
    pub kinetic: f64,
    pub elastic: f64,
    pub gravity: f64,
}

impl Energy {
    /// `T + U + V_g`.
    pub fn total(&self) -> f64 {
        self.kinetic + self.elastic + self.gravity
    }
}

/// The time scales that bound the integration step (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TimeScales<const NR: usize, const NF: usize> {
    /// The integration step `h = ts / steps`, s.
    pub substep: f64,
    /// `M11_ii / (Ψ_i Ω_i)`, s: the driver time constant with the deflections locked.
    pub driver_tau: SVector<f64, NR>,
    /// `(M11 − M12 M22⁻¹ M21)_ii / (Ψ_i Ω_i)`, s: with the deflections free (shorter).
    pub driver_tau_free: SVector<f64, NR>,
    /// `√(K22_ii / M22_ii)`, rad/s.
    pub mode_omega: SVector<f64, NF>,
}

impl<const NR: usize, const NF: usize> TimeScales<NR, NF> {
    /// `h / min(driver_tau_free)`: the largest |λ h| of the driver poles.
    pub fn driver_lambda_h(&self) -> f64 {
        self.substep
            / self
                .driver_tau_free
                .iter()
                .fold(f64::INFINITY, |m, x| m.min(*x))
    }
    /// `h · max(mode_omega)`.
    pub fn mode_omega_h(&self) -> f64 {
        self.substep * self.mode_omega.iter().fold(0.0f64, |m, x| m.max(*x))
    }
}

/// ROS34PW2 (J. Rang, L. Angermann, BIT 45 (2005) 761–787), untransformed form: the
/// diagonal `γ`, the propagation table `α_ij`, the stage table `γ_ij` (j < i) and the weights
/// `b_i` (stiffly accurate: `b_i = α_4i + γ_4i`, `b_4 = γ`).
const ROSW_GAMMA: f64 = 0.435866521508459;
const ROSW_ALPHA: [[f64; 4]; 4] = [
    [0.0; 4],
    [0.871733043016918, 0.0, 0.0, 0.0],
    [0.8445706001536942, -0.11299064236484185, 0.0, 0.0],
    [0.0, 0.0, 1.0, 0.0],
];
const ROSW_GAMMA_IJ: [[f64; 4]; 4] = [
    [0.0; 4],
    [-0.871733043016918, 0.0, 0.0, 0.0],
    [-0.9033805701304408, 0.054180672388095326, 0.0, 0.0],
    [
        0.24212380706095346,
        -1.2232505839045147,
        0.5452602553351021,
        0.0,
    ],
];
const ROSW_B: [f64; 4] = [
    0.24212380706095346,
    -1.2232505839045147,
    1.545260255335102,
    0.435866521508459,
];

/// Scratch of one acceleration evaluation.
#[derive(Clone, Copy, Debug)]
struct Terms<const NR: usize, const NF: usize> {
    m11: SMatrix<f64, NR, NR>,
    m12: SMatrix<f64, NR, NF>,
    m21: SMatrix<f64, NF, NR>,
    m22: SMatrix<f64, NF, NF>,
}

fn mass<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    theta: &SVector<f64, NR>,
    e: &SVector<f64, NF>,
) -> Terms<NR, NF> {
    let mut t = Terms {
        m11: SMatrix::zeros(),
        m12: SMatrix::zeros(),
        m21: SMatrix::zeros(),
        m22: SMatrix::zeros(),
    };
    model.mass_matrix(theta, e, &mut t.m11, &mut t.m12, &mut t.m21, &mut t.m22);
    t
}

/// Solve `M [a; b] = [r1; r2]` by the Schur complement of M11.
fn solve_mass<const NR: usize, const NF: usize>(
    t: &Terms<NR, NF>,
    r1: &SVector<f64, NR>,
    r2: &SVector<f64, NF>,
) -> Result<(SVector<f64, NR>, SVector<f64, NF>), PlantError> {
    let c11 = Cholesky::<f64, Const<NR>>::new(t.m11).ok_or(PlantError::Singular(Singular {
        matrix: "M11(q)",
        pivot: 0,
    }))?;
    let x = c11.solve(&t.m12); // M11⁻¹ M12
    let y1 = c11.solve(r1); // M11⁻¹ r1
    let s = t.m22 - t.m21 * x;
    let cs = Cholesky::<f64, Const<NF>>::new(s).ok_or(PlantError::Singular(Singular {
        matrix: "M22 - M21 M11^-1 M12",
        pivot: 0,
    }))?;
    let b = cs.solve(&(r2 - t.m21 * y1));
    let a = y1 - x * b;
    Ok((a, b))
}

/// The simulated arm (Model: `A` and the settings; Data: the state, the held command, the
/// sensor filter and the noise generator).
#[derive(Clone, Debug)]
pub struct Plant<A, const NR: usize, const NF: usize> {
    settings: PlantSettings,
    state: PlantState<NR, NF>,
    t: f64,
    /// Diagonal of the structural damping on e, N·s/m.
    damping: SVector<f64, NF>,
    /// Output of the strain gauges' low-pass.
    drivers: Drivers<NR>,
    gauge: SVector<f64, NF>,
    rng: SmallRng,
    /// The plant's model of the arm with its run-time parameters (the true payload: a
    /// controller may believe another).
    model: A,
}

impl<A: ArmModel<NR, NF>, const NR: usize, const NF: usize> Plant<A, NR, NF> {
    /// A plant at `initial` (time 0). The structural damping is computed here from `M22` and
    /// `K22` at `initial`'s configuration.
    pub fn new(initial: PlantState<NR, NF>, settings: PlantSettings) -> Result<Self, PlantError> {
        Self::with_model(A::default(), initial, settings)
    }

    /// A plant of `model` (with its run-time parameters already set) at `initial`.
    pub fn with_model(
        model: A,
        initial: PlantState<NR, NF>,
        settings: PlantSettings,
    ) -> Result<Self, PlantError> {
        settings.validate()?;
        let drivers = match (A::DRIVERS, settings.drivers) {
            (Some(d), _) => d,
            (None, true) => return Err(PlantError::NoDrivers),
            (None, false) => Drivers {
                psi: [0.0; NR],
                omega: [0.0; NR],
            },
        };
        if !initial.is_finite() {
            return Err(PlantError::NonFinite { t: 0.0 });
        }
        let t = mass(&model, &initial.theta, &initial.e);
        let (mut k22, mut k22t) = (SMatrix::zeros(), SMatrix::zeros());
        model.stiffness(&initial.theta, &initial.e, &mut k22, &mut k22t);
        let mut damping = SVector::<f64, NF>::zeros();
        for i in 0..NF {
            let km = settings.stiffness_scale() * k22[(i, i)] * t.m22[(i, i)];
            damping[i] = 2.0 * settings.damping_ratio * math::sqrt(km.max(0.0));
        }
        Ok(Plant {
            settings,
            state: initial,
            t: 0.0,
            damping,
            drivers,
            gauge: initial.e,
            rng: SmallRng::seed_from_u64(settings.seed),
            model,
        })
    }

    /// The plant's model (and its run-time parameters).
    pub fn model(&self) -> &A {
        &self.model
    }

    /// Replace the plant's run-time parameters (checked; on an error nothing changes). The
    /// state and the structural damping are kept.
    pub fn set_params(&mut self, p: A::Params) -> Result<(), crate::ParamError> {
        self.model.set_params(p)
    }

    /// Set one run-time parameter of the plant's model by name (checked).
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), crate::ParamError> {
        self.model.set_param(name, value)
    }

    pub fn settings(&self) -> &PlantSettings {
        &self.settings
    }
    pub fn state(&self) -> &PlantState<NR, NF> {
        &self.state
    }
    /// Replace the state (the damping, the clock and the noise generator are kept; the gauge
    /// filter restarts at the new `e`).
    pub fn set_state(&mut self, s: PlantState<NR, NF>) {
        self.state = s;
        self.gauge = s.e;
    }
    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.t
    }
    pub fn set_time(&mut self, t: f64) {
        self.t = t;
    }
    /// Diagonal of D on e, N·s/m.
    pub fn damping(&self) -> &SVector<f64, NF> {
        &self.damping
    }
    pub fn set_damping(&mut self, d: SVector<f64, NF>) {
        self.damping = d;
    }
    /// The integration step `ts / steps`, s.
    pub fn substep(&self) -> f64 {
        self.settings.ts / self.settings.integrator.steps() as f64
    }

    /// Tip position `p(θ, e)` of the true state.
    pub fn tip(&self) -> SVector<f64, NR> {
        let mut p = SVector::zeros();
        self.model
            .tip_position(&self.state.theta, &self.state.e, &mut p);
        p
    }

    /// Energy of the true state (the elastic part scaled by the stiffness error).
    pub fn energy(&self) -> Energy {
        let mut e = energy(&self.model, &self.state);
        e.elastic *= self.settings.stiffness_scale();
        e
    }

    /// Driver torques `Ψ(V_ref − Ω θ̇)` (zero with the drivers off).
    pub fn torque(
        &self,
        theta_dot: &SVector<f64, NR>,
        v_ref: &SVector<f64, NR>,
    ) -> SVector<f64, NR> {
        if !self.settings.drivers {
            return SVector::zeros();
        }
        let mut tau = SVector::zeros();
        for i in 0..NR {
            tau[i] = self.drivers.psi[i] * (v_ref[i] - self.drivers.omega[i] * theta_dot[i]);
        }
        tau
    }

    /// The linear damping `C = diag(Ψ_i Ω_i (drivers on; 0 off), d_i)` of the velocity.
    fn damping_diag(&self) -> (SVector<f64, NR>, SVector<f64, NF>) {
        let mut c = SVector::zeros();
        if self.settings.drivers {
            for i in 0..NR {
                c[i] = self.drivers.psi[i] * self.drivers.omega[i];
            }
        }
        (c, self.damping)
    }

    /// `(M(q) + diag(shift))⁻¹ (f − h − g − (1 + ε) ∂U/∂q)`, `f = [f_theta; f_e]`, `ε` the
    /// stiffness error: the only evaluation of the model any integrator makes (`shift = 0`:
    /// the forward dynamics), one call of the generated [`ArmModel::forward_dynamics`] (which
    /// subtracts the model's `∂U/∂q`; with `ε ≠ 0` the rest, `ε ∂U/∂q` from
    /// [`ArmModel::elastic_force`], is taken from `f` first).
    pub fn dynamics(
        &self,
        s: &PlantState<NR, NF>,
        f_theta: &SVector<f64, NR>,
        f_e: &SVector<f64, NF>,
        shift_theta: &SVector<f64, NR>,
        shift_e: &SVector<f64, NF>,
    ) -> Result<(SVector<f64, NR>, SVector<f64, NF>), PlantError> {
        let (mut a, mut b) = (SVector::zeros(), SVector::zeros());
        let (mut f_theta, mut f_e) = (*f_theta, *f_e);
        let eps = self.settings.stiffness_error;
        if eps != 0.0 {
            let (mut u1, mut u2) = (SVector::zeros(), SVector::zeros());
            self.model.elastic_force(&s.theta, &s.e, &mut u1, &mut u2);
            f_theta -= u1 * eps;
            f_e -= u2 * eps;
        }
        self.model
            .forward_dynamics(
                &s.theta,
                &s.e,
                &s.theta_dot,
                &s.e_dot,
                &f_theta,
                &f_e,
                shift_theta,
                shift_e,
                &mut a,
                &mut b,
            )
            .map_err(PlantError::Singular)?;
        Ok((a, b))
    }

    /// [`Self::dynamics`] by hand from the separate generated model functions and a block
    /// Schur-complement solve with nalgebra (Cholesky of M11 + shift, then of the Schur
    /// complement): the reference the generated forward dynamics is tested against.
    pub fn dynamics_reference(
        &self,
        s: &PlantState<NR, NF>,
        f_theta: &SVector<f64, NR>,
        f_e: &SVector<f64, NF>,
        shift_theta: &SVector<f64, NR>,
        shift_e: &SVector<f64, NF>,
    ) -> Result<(SVector<f64, NR>, SVector<f64, NF>), PlantError> {
        let mut t = mass(&self.model, &s.theta, &s.e);
        for i in 0..NR {
            t.m11[(i, i)] += shift_theta[i];
        }
        for i in 0..NF {
            t.m22[(i, i)] += shift_e[i];
        }
        let (mut h1, mut h2) = (SVector::zeros(), SVector::zeros());
        self.model
            .coriolis(&s.theta, &s.e, &s.theta_dot, &s.e_dot, &mut h1, &mut h2);
        let (mut u1, mut u2) = (SVector::zeros(), SVector::zeros());
        self.model.elastic_force(&s.theta, &s.e, &mut u1, &mut u2);
        let k = self.settings.stiffness_scale();
        let (mut g1, mut g2) = (SVector::zeros(), SVector::zeros());
        self.model.gravity(&s.theta, &s.e, &mut g1, &mut g2);
        let r1 = f_theta - h1 - u1 * k - g1;
        let r2 = f_e - h2 - u2 * k - g2;
        solve_mass(&t, &r1, &r2)
    }

    /// `(θ̈, ë)` at state `s` under command `v_ref`.
    pub fn acceleration(
        &self,
        s: &PlantState<NR, NF>,
        v_ref: &SVector<f64, NR>,
    ) -> Result<(SVector<f64, NR>, SVector<f64, NF>), PlantError> {
        let f_e = -self.damping.component_mul(&s.e_dot);
        self.dynamics(
            s,
            &self.torque(&s.theta_dot, v_ref),
            &f_e,
            &SVector::zeros(),
            &SVector::zeros(),
        )
    }

    fn derivative(
        &self,
        s: &PlantState<NR, NF>,
        v_ref: &SVector<f64, NR>,
    ) -> Result<PlantState<NR, NF>, PlantError> {
        let (a, b) = self.acceleration(s, v_ref)?;
        Ok(PlantState {
            theta: s.theta_dot,
            e: s.e_dot,
            theta_dot: a,
            e_dot: b,
        })
    }

    /// One RK4 step of length `h` under `v_ref` (no time bookkeeping).
    fn rk4(&self, h: f64, v_ref: &SVector<f64, NR>) -> Result<PlantState<NR, NF>, PlantError> {
        let x = &self.state;
        let k1 = self.derivative(x, v_ref)?;
        let k2 = self.derivative(&x.axpy(0.5 * h, &k1), v_ref)?;
        let k3 = self.derivative(&x.axpy(0.5 * h, &k2), v_ref)?;
        let k4 = self.derivative(&x.axpy(h, &k3), v_ref)?;
        let mut next = x.axpy(h / 6.0, &k1);
        next = next.axpy(h / 3.0, &k2);
        next = next.axpy(h / 3.0, &k3);
        next = next.axpy(h / 6.0, &k4);
        Ok(next)
    }

    /// One ROS34PW2 step of length `h` under `v_ref` (no time bookkeeping); see the module
    /// doc. Stage `i`: `Y_i = y + h Σ_{j<i} α_ij s_j`, `s_i = (V_i, a_i)` with
    /// `(M(Q_i) + γ h C) a_i = F(Y_i) − C (V_i + h Σ_{j<i} γ_ij a_j)`: one shifted
    /// [`dynamics`](Self::dynamics) call; `y' = y + h Σ b_i s_i`.
    fn rosw(&self, h: f64, v_ref: &SVector<f64, NR>) -> Result<PlantState<NR, NF>, PlantError> {
        let x = &self.state;
        let (c_theta, c_e) = self.damping_diag();
        let (shift_theta, shift_e) = (c_theta * (ROSW_GAMMA * h), c_e * (ROSW_GAMMA * h));
        let mut k = [PlantState::<NR, NF>::default(); 4];
        for i in 0..4 {
            let mut y = *x;
            // w = V_i + h Σ_{j<i} γ_ij a_j: the velocity the damping acts on.
            let (mut w_theta, mut w_e) = (SVector::<f64, NR>::zeros(), SVector::<f64, NF>::zeros());
            for j in 0..i {
                if ROSW_ALPHA[i][j] != 0.0 {
                    y = y.axpy(h * ROSW_ALPHA[i][j], &k[j]);
                }
                w_theta += k[j].theta_dot * (h * ROSW_GAMMA_IJ[i][j]);
                w_e += k[j].e_dot * (h * ROSW_GAMMA_IJ[i][j]);
            }
            w_theta += y.theta_dot;
            w_e += y.e_dot;
            let f_e = -c_e.component_mul(&w_e);
            let (a, b) = self.dynamics(
                &y,
                &self.torque(&w_theta, v_ref),
                &f_e,
                &shift_theta,
                &shift_e,
            )?;
            // The position rows of J (q̇ = v, the identity block) make the positions integrate
            // the implicit stage velocity w + γ h a, not the explicit V_i.
            k[i] = PlantState {
                theta: w_theta + a * (ROSW_GAMMA * h),
                e: w_e + b * (ROSW_GAMMA * h),
                theta_dot: a,
                e_dot: b,
            };
        }
        let mut next = *x;
        for (ki, bi) in k.iter().zip(ROSW_B) {
            next = next.axpy(h * bi, ki);
        }
        Ok(next)
    }

    /// Advance one sampling period `ts` with `v_ref` held (zero-order hold), in the
    /// integrator's steps. On error the state is that of the last good step.
    pub fn step(&mut self, v_ref: &SVector<f64, NR>) -> Result<(), PlantError> {
        let n = self.settings.integrator.steps();
        let h = self.substep();
        let alpha = if self.settings.gauge_filter > 0.0 {
            1.0 - math::exp(-h / self.settings.gauge_filter)
        } else {
            1.0
        };
        let t0 = self.t;
        for k in 0..n {
            let next = match self.settings.integrator {
                Integrator::Rk4 { .. } => self.rk4(h, v_ref)?,
                Integrator::RosenbrockW { .. } => self.rosw(h, v_ref)?,
            };
            if !next.is_finite() {
                return Err(PlantError::NonFinite {
                    t: t0 + (k + 1) as f64 * h,
                });
            }
            self.state = next;
            if self.settings.gauge_filter > 0.0 {
                self.gauge += (next.e - self.gauge) * alpha;
            } else {
                self.gauge = next.e;
            }
            self.t = t0 + (k + 1) as f64 * h;
        }
        Ok(())
    }

    /// Sample the sensors: encoders, strain gauges (through their low-pass) and tachometers,
    /// each with its noise.
    pub fn measure(&mut self) -> Measurement<NR, NF> {
        let nz = self.settings.noise;
        let mut m = Measurement {
            theta: self.state.theta,
            e: self.gauge,
            theta_dot: self.state.theta_dot,
        };
        if nz.theta > 0.0 {
            m.theta
                .iter_mut()
                .for_each(|x| *x += nz.theta * self.rng.sample::<f64, _>(StandardNormal));
        }
        if nz.e > 0.0 {
            m.e.iter_mut()
                .for_each(|x| *x += nz.e * self.rng.sample::<f64, _>(StandardNormal));
        }
        if nz.theta_dot > 0.0 {
            m.theta_dot
                .iter_mut()
                .for_each(|x| *x += nz.theta_dot * self.rng.sample::<f64, _>(StandardNormal));
        }
        m
    }

    /// The time scales at the current configuration.
    pub fn time_scales(&self) -> Result<TimeScales<NR, NF>, PlantError> {
        let s = &self.state;
        let t = mass(&self.model, &s.theta, &s.e);
        let c22 = Cholesky::<f64, Const<NF>>::new(t.m22).ok_or(PlantError::Singular(Singular {
            matrix: "M22(q)",
            pivot: 0,
        }))?;
        let free = t.m11 - t.m12 * c22.solve(&t.m21);
        let (mut k22, mut k22t) = (SMatrix::zeros(), SMatrix::zeros());
        self.model.stiffness(&s.theta, &s.e, &mut k22, &mut k22t);
        let mut ts = TimeScales {
            substep: self.substep(),
            driver_tau: SVector::zeros(),
            driver_tau_free: SVector::zeros(),
            mode_omega: SVector::zeros(),
        };
        for i in 0..NR {
            let po = self.drivers.psi[i] * self.drivers.omega[i];
            ts.driver_tau[i] = t.m11[(i, i)] / po;
            ts.driver_tau_free[i] = free[(i, i)] / po;
        }
        for i in 0..NF {
            let k = self.settings.stiffness_scale() * k22[(i, i)];
            ts.mode_omega[i] = math::sqrt(k / t.m22[(i, i)]);
        }
        Ok(ts)
    }
}

/// `T + U + V_g` parts of a state of model `A`.
pub fn energy<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    s: &PlantState<NR, NF>,
) -> Energy {
    let t = mass(model, &s.theta, &s.e);
    let kinetic = 0.5
        * ((s.theta_dot.transpose() * t.m11 * s.theta_dot)[0]
            + 2.0 * (s.theta_dot.transpose() * t.m12 * s.e_dot)[0]
            + (s.e_dot.transpose() * t.m22 * s.e_dot)[0]);
    let (elastic, gravity) = model.potential(&s.theta, &s.e);
    Energy {
        kinetic,
        elastic,
        gravity,
    }
}

/// The static generalised forces at `(θ, e)`: `(k u1 + g1, k u2 + g2)` (elastic, scaled by
/// `k = 1 + stiffness error`, plus gravity).
fn static_forces<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    k: f64,
    theta: &SVector<f64, NR>,
    e: &SVector<f64, NF>,
) -> (SVector<f64, NR>, SVector<f64, NF>) {
    let (mut u1, mut u2) = (SVector::zeros(), SVector::zeros());
    model.elastic_force(theta, e, &mut u1, &mut u2);
    let (mut g1, mut g2) = (SVector::zeros(), SVector::zeros());
    model.gravity(theta, e, &mut g1, &mut g2);
    (u1 * k + g1, u2 * k + g2)
}

/// The static deflection at joint angles `θ`: `e` with `u2(θ, e) + g2(θ, e) = 0`, by Newton
/// with `K22(θ, e)` from `e_guess`.
pub fn static_deflection<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    theta: &SVector<f64, NR>,
    e_guess: &SVector<f64, NF>,
) -> Result<SVector<f64, NF>, PlantError> {
    static_deflection_with(model, 0.0, theta, e_guess)
}

/// [`static_deflection`] of a plant whose elastic forces are `(1 + stiffness_error)` times
/// the model's ([`PlantSettings::stiffness_error`]): `(1 + ε) u2 + g2 = 0`.
pub fn static_deflection_with<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    stiffness_error: f64,
    theta: &SVector<f64, NR>,
    e_guess: &SVector<f64, NF>,
) -> Result<SVector<f64, NF>, PlantError> {
    let k = stiffness_factor(stiffness_error)?;
    let mut e = *e_guess;
    let mut residual = f64::INFINITY;
    for _ in 0..50 {
        let (_, r) = static_forces(model, k, theta, &e);
        let (mut k22, mut k22t) = (SMatrix::zeros(), SMatrix::zeros());
        model.stiffness(theta, &e, &mut k22, &mut k22t);
        let Some(c) = Cholesky::<f64, Const<NF>>::new(k22 * k) else {
            return Err(PlantError::Singular(Singular {
                matrix: "K22(theta, e)",
                pivot: 0,
            }));
        };
        let de = c.solve(&r);
        e -= de;
        residual = de.norm();
        if !residual.is_finite() {
            break;
        }
        if residual <= 1e-14 * (1.0 + e.norm()) {
            return Ok(e);
        }
    }
    Err(PlantError::NoConvergence {
        what: "static deflection (u2 + g2 = 0)",
        residual,
    })
}

/// The factor `1 + ε` of a stiffness error `ε` (checked as [`PlantSettings`] does).
fn stiffness_factor(stiffness_error: f64) -> Result<f64, PlantError> {
    if !(stiffness_error > -1.0 && stiffness_error <= MAX_STIFFNESS_ERROR) {
        return Err(PlantError::Settings {
            setting: "stiffness_error",
            value: stiffness_error,
        });
    }
    Ok(1.0 + stiffness_error)
}

/// `V_ref` that holds the arm at rest at `(θ, e)`: `Ψ⁻¹ (u1 + g1)` (the drivers then give
/// exactly the static joint torque). [`PlantError::NoDrivers`] for a model without drivers.
pub fn holding_voltage<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    theta: &SVector<f64, NR>,
    e: &SVector<f64, NF>,
) -> Result<SVector<f64, NR>, PlantError> {
    holding_voltage_with(model, 0.0, theta, e)
}

/// [`holding_voltage`] of a plant with a stiffness error: `Ψ⁻¹ ((1 + ε) u1 + g1)`.
pub fn holding_voltage_with<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    stiffness_error: f64,
    theta: &SVector<f64, NR>,
    e: &SVector<f64, NF>,
) -> Result<SVector<f64, NR>, PlantError> {
    let k = stiffness_factor(stiffness_error)?;
    let drivers = A::DRIVERS.ok_or(PlantError::NoDrivers)?;
    let (mut v, _) = static_forces(model, k, theta, e);
    for i in 0..NR {
        v[i] /= drivers.psi[i];
    }
    Ok(v)
}

/// The arm at rest in static equilibrium under gravity with its tip at `p`: Newton on
/// `p(θ, e*(θ)) = p` from `theta_guess` (which selects the inverse-kinematics branch), with
/// `e*(θ)` from [`static_deflection`] and the step `J_θ(θ, e*)⁻¹ (p − p(θ, e*))`.
pub fn static_equilibrium<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    p: &SVector<f64, NR>,
    theta_guess: &SVector<f64, NR>,
) -> Result<PlantState<NR, NF>, PlantError>
where
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    static_equilibrium_with(model, 0.0, p, theta_guess)
}

/// [`static_equilibrium`] of a plant with a stiffness error (through
/// [`static_deflection_with`]).
pub fn static_equilibrium_with<A: ArmModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    stiffness_error: f64,
    p: &SVector<f64, NR>,
    theta_guess: &SVector<f64, NR>,
) -> Result<PlantState<NR, NF>, PlantError>
where
    Const<NR>: DimMin<Const<NR>, Output = Const<NR>>,
{
    let mut theta = *theta_guess;
    let mut e = SVector::<f64, NF>::zeros();
    let mut residual = f64::INFINITY;
    for _ in 0..100 {
        e = static_deflection_with(model, stiffness_error, &theta, &e)?;
        let mut tip = SVector::zeros();
        model.tip_position(&theta, &e, &mut tip);
        let r = p - tip;
        residual = r.norm();
        if !residual.is_finite() {
            break;
        }
        if residual <= 1e-13 {
            return Ok(PlantState::at_rest(theta, e));
        }
        let mut jt = SMatrix::<f64, NR, NR>::zeros();
        let mut je = SMatrix::<f64, NR, NF>::zeros();
        model.jacobians(&theta, &e, &mut jt, &mut je);
        let Some(step) = jt.try_inverse().map(|ji| ji * r) else {
            return Err(PlantError::Singular(Singular {
                matrix: "J_theta(theta, e)",
                pivot: 0,
            }));
        };
        theta += step;
    }
    Err(PlantError::NoConvergence {
        what: "inverse kinematics at static equilibrium",
        residual,
    })
}
