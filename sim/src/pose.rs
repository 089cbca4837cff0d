//! Pose tasks in closed loop (issue 26; docs/DESIGN.md 3e): an experiment whose path has an
//! orientation (the file's `[path.orientation]`, compiled into an [`OrientationPath`]) run by
//! the pose law ([`PoseController`]) on an arm whose generated model has a frame tip
//! ([`PoseModel`]), driving the plant simulator, trial after trial as [`crate::run_arm`] does
//! for a point task; the figures of merit per axis, the position's in mm and the
//! orientation's in mrad ([`PoseMetrics`]).
//!
//! The reference of a tick: the position path `p_d(t) = p(s(t))` with its derivatives, as a
//! point task's, and the orientation path at the same `s(t)`: between the knots `s_k` and
//! `s_(k+1)` the geodesic `R_d = R_k exp(σ φ_k)`, `φ_k = log(R_kᵀ R_(k+1))`,
//! `σ = (s − s_k)/(s_(k+1) − s_k)`, whose angular velocity in the base frame is
//! `ω_d = R_d φ_k σ̇ = R_k φ_k σ̇` (`exp(σφ)φ = φ`) and angular acceleration
//! `α_d = R_k φ_k σ̈`, `σ̇ = ṡ/Δs`, `σ̈ = s̈/Δs`: exactly the derivatives of the interpolation.
//! At a knot between two segments ω_d changes direction unless ṡ = 0 there, so a smooth
//! motion through several keyframes stops at them (a time law per segment is for later).

use flebot_model_spec::experiment::Orientation;
use flebot_runtime::controller::{PoseController, PoseReference, PoseSettings, Posture};
use flebot_runtime::plant::{
    holding_voltage_with, static_deflection_with, Plant, PlantError, PlantState,
};
use flebot_runtime::{so3, Measurement, PoseModel, Singular};
use nalgebra::{Cholesky, Const, Matrix3, Quaternion, SMatrix, SVector, UnitQuaternion, Vector3};

use crate::metrics::RESIDUAL_WINDOW;
use crate::options::{model_with_payload, payload_estimator};
use crate::{Law, Options, Setup};

/// An orientation path compiled: the keyframes' rotations, the knots, and per segment its
/// step `φ_k = log(R_kᵀ R_(k+1))` (in the frame of `R_k`).
#[derive(Clone, Debug, PartialEq)]
pub struct OrientationPath {
    keys: Vec<Matrix3<f64>>,
    at: Vec<f64>,
    steps: Vec<Vector3<f64>>,
}

/// The rotation of the unit quaternion `[w, x, y, z]`.
pub fn rotation_of_quaternion(q: [f64; 4]) -> Matrix3<f64> {
    UnitQuaternion::new_normalize(Quaternion::new(q[0], q[1], q[2], q[3]))
        .to_rotation_matrix()
        .into_inner()
}

impl OrientationPath {
    /// The loader's keyframes (unit quaternions) and knots (strictly increasing).
    pub fn new(o: &Orientation) -> Self {
        let keys: Vec<Matrix3<f64>> = o
            .keyframes
            .iter()
            .map(|q| rotation_of_quaternion(*q))
            .collect();
        let steps = keys
            .windows(2)
            .map(|w| so3::log(&(w[0].transpose() * w[1])))
            .collect();
        OrientationPath {
            keys,
            at: o.at.clone(),
            steps,
        }
    }

    /// `(R_d, ω_d, α_d)` at the path parameter `s` moving at `ṡ`, `s̈`: the geodesic between
    /// the knots around `s`, the first keyframe at rest before the first knot, the last after
    /// the last; a rotation of NaNs for an `s` that is not finite (which the controller
    /// refuses as a typed error).
    pub fn at(
        &self,
        s: f64,
        s_dot: f64,
        s_ddot: f64,
    ) -> (Matrix3<f64>, Vector3<f64>, Vector3<f64>) {
        let zero = Vector3::zeros();
        let n = self.keys.len();
        if !s.is_finite() || n == 0 {
            return (Matrix3::from_element(f64::NAN), zero, zero);
        }
        if n == 1 || s < self.at[0] {
            return (self.keys[0], zero, zero);
        }
        if s > self.at[n - 1] {
            return (self.keys[n - 1], zero, zero);
        }
        let k = self
            .at
            .partition_point(|x| *x <= s)
            .saturating_sub(1)
            .min(n - 2);
        let ds = self.at[k + 1] - self.at[k];
        let sigma = (s - self.at[k]) / ds;
        let phi = self.steps[k];
        let axis = self.keys[k] * phi;
        (
            self.keys[k] * so3::exp(&(phi * sigma)),
            axis * (s_dot / ds),
            axis * (s_ddot / ds),
        )
    }
}

/// The pose path at `t` for a motion of `t_motion` s as the pose law's reference (the
/// setup's path has three coordinates: [`Setup::new_pose`]).
pub fn pose_reference(setup: &Setup, t: f64, t_motion: f64) -> PoseReference {
    let d = setup.path.at(t, t_motion);
    let [s, s_dot, s_ddot] = setup.path.time_law(t, t_motion);
    let zero = Vector3::zeros();
    let (r, omega, alpha) = match &setup.orientation {
        Some(o) => o.at(s, s_dot, s_ddot),
        None => (Matrix3::identity(), zero, zero),
    };
    let v3 = |v: &[f64]| Vector3::from_iterator(v.iter().copied().chain([f64::NAN; 3]).take(3));
    PoseReference {
        p: v3(&d.p),
        p_dot: v3(&d.p_dot),
        p_ddot: v3(&d.p_ddot),
        r,
        omega,
        alpha,
    }
}

/// The start's orientation: `[start] orientation`, or the path's at s(0).
pub fn start_rotation(setup: &Setup) -> Matrix3<f64> {
    match setup.experiment.start.orientation {
        Some(q) => rotation_of_quaternion(q),
        None => pose_reference(setup, 0.0, setup.experiment.t_motion).r,
    }
}

/// The tip frame `(p, R)` at `(θ, e)`.
pub fn frame<A: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    theta: &SVector<f64, NR>,
    e: &SVector<f64, NF>,
) -> (Vector3<f64>, Matrix3<f64>) {
    let (mut p, mut r) = (SVector::<f64, 3>::zeros(), Matrix3::zeros());
    model.tip_frame(theta, e, &mut p, &mut r);
    (p, r)
}

/// The arm at rest in static equilibrium under gravity with its tip frame at `(p, R)`: Newton
/// on the pose error `[p − p(θ, e*); log(R R(θ, e*)ᵀ)]` from `theta_guess` (which selects the
/// inverse-kinematics branch; with more than six joints the step of least norm), `e*(θ)` the
/// static deflection of a plant with `stiffness_error`.
pub fn pose_equilibrium<A: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    model: &A,
    stiffness_error: f64,
    p: &Vector3<f64>,
    r: &Matrix3<f64>,
    theta_guess: &SVector<f64, NR>,
) -> Result<PlantState<NR, NF>, PlantError> {
    let mut theta = *theta_guess;
    let mut e = SVector::<f64, NF>::zeros();
    let mut residual = f64::INFINITY;
    for _ in 0..200 {
        e = static_deflection_with(model, stiffness_error, &theta, &e)?;
        let (tp, tr) = frame(model, &theta, &e);
        let mut err = SVector::<f64, 6>::zeros();
        err.fixed_rows_mut::<3>(0).copy_from(&(p - tp));
        err.fixed_rows_mut::<3>(3)
            .copy_from(&so3::log(&(r * tr.transpose())));
        residual = err.norm();
        if !residual.is_finite() {
            break;
        }
        if residual <= 1e-12 {
            return Ok(PlantState::at_rest(theta, e));
        }
        let (mut jt, mut je) = (
            SMatrix::<f64, 6, NR>::zeros(),
            SMatrix::<f64, 6, NF>::zeros(),
        );
        model.pose_jacobians(&theta, &e, &mut jt, &mut je);
        let Some(c) = Cholesky::<f64, Const<6>>::new(jt * jt.transpose()) else {
            return Err(PlantError::Singular(Singular {
                matrix: "J_theta J_theta^T (pose)",
                pivot: 0,
            }));
        };
        theta += jt.transpose() * c.solve(&err);
    }
    Err(PlantError::NoConvergence {
        what: "inverse kinematics of the pose at static equilibrium",
        residual,
    })
}

/// One sample of a pose trial (at a tick).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PoseSample<const NR: usize, const NF: usize> {
    pub t: f64,
    /// The true tip frame's origin and the path's, m.
    pub p: Vector3<f64>,
    pub p_d: Vector3<f64>,
    /// The orientation error `log(R_d Rᵀ)` of the true tip against the path, rad.
    pub phi: Vector3<f64>,
    pub e: SVector<f64, NF>,
    /// The controller's ē of this tick, m.
    pub e_bar: SVector<f64, NF>,
    pub theta: SVector<f64, NR>,
    /// The command held over the next Ts, V.
    pub v_ref: SVector<f64, NR>,
}

/// The figures of merit of a pose trial that reached its end: per axis, position in mm and
/// orientation in mrad.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseMetrics<const NR: usize, const NF: usize> {
    /// `p_d(T) − p(T)`, mm, and `log(R_d(T) R(T)ᵀ)`, mrad.
    pub final_error_mm: [f64; 3],
    pub final_error_mrad: [f64; 3],
    /// The tracking window: from the end of the catch-up (at least 1 s) to T, s.
    pub window_s: (f64, f64),
    /// Over the window, per axis: max |p_d − p|, mm, and max |log(R_d Rᵀ)|, mrad.
    pub max_error_mm: [f64; 3],
    pub max_error_mrad: [f64; 3],
    /// Over the window: the largest and the RMS norms of the two errors.
    pub max_error_norm_mm: f64,
    pub max_error_norm_mrad: f64,
    pub rms_error_mm: f64,
    pub rms_error_mrad: f64,
    /// max |e_i − ē_i| over the trial, per deflection, mm.
    pub peak_deflection_mm: [f64; NF],
    /// max |e_i − ē_i| over [T + 0.5, T + 1.5], mm (None: the run ends before T + 1.5).
    pub residual_vibration_mm: Option<[f64; NF]>,
    /// max |V_ref,i| per joint, V.
    pub max_vref_v: [f64; NR],
}

/// The metrics of a pose trial's `series`, for a motion of `t_end` s whose tracking window
/// starts at `window_start` s.
pub fn pose_metrics<const NR: usize, const NF: usize>(
    series: &[PoseSample<NR, NF>],
    t_end: f64,
    window_start: f64,
) -> PoseMetrics<NR, NF> {
    let tol = 1e-9;
    let k_end = series
        .iter()
        .position(|s| s.t >= t_end - tol)
        .unwrap_or(series.len().saturating_sub(1));
    let ep = |s: &PoseSample<NR, NF>| (s.p_d - s.p) * 1e3;
    let eo = |s: &PoseSample<NR, NF>| s.phi * 1e3;
    let end = series.get(k_end);
    let fin = |f: &dyn Fn(&PoseSample<NR, NF>) -> Vector3<f64>| -> [f64; 3] {
        end.map_or([f64::NAN; 3], |s| f(s).into())
    };
    let (mut max_mm, mut max_mrad) = ([0.0f64; 3], [0.0f64; 3]);
    let (mut nmm, mut nmrad, mut smm, mut smrad, mut count) = (0.0f64, 0.0f64, 0.0, 0.0, 0usize);
    let upto = series.get(..=k_end).unwrap_or(&[]);
    for s in upto.iter().filter(|s| s.t >= window_start - tol) {
        let (a, b) = (ep(s), eo(s));
        for i in 0..3 {
            max_mm[i] = max_mm[i].max(a[i].abs());
            max_mrad[i] = max_mrad[i].max(b[i].abs());
        }
        nmm = nmm.max(a.norm());
        nmrad = nmrad.max(b.norm());
        smm += a.norm_squared();
        smrad += b.norm_squared();
        count += 1;
    }
    let rms = |x: f64| {
        if count == 0 {
            f64::NAN
        } else {
            (x / count as f64).sqrt()
        }
    };
    let mut peak = [0.0f64; NF];
    let mut residual = [0.0f64; NF];
    let mut vmax = [0.0f64; NR];
    // The last sample carries no tick of its own.
    for s in series.iter().take(series.len().saturating_sub(1)) {
        for i in 0..NF {
            let d = (s.e[i] - s.e_bar[i]).abs() * 1e3;
            peak[i] = peak[i].max(d);
            if s.t >= t_end + RESIDUAL_WINDOW.0 - tol && s.t <= t_end + RESIDUAL_WINDOW.1 + tol {
                residual[i] = residual[i].max(d);
            }
        }
        for (m, v) in vmax.iter_mut().zip(s.v_ref.iter()) {
            *m = m.max(v.abs());
        }
    }
    PoseMetrics {
        final_error_mm: fin(&ep),
        final_error_mrad: fin(&eo),
        window_s: (window_start, t_end),
        max_error_mm: max_mm,
        max_error_mrad: max_mrad,
        max_error_norm_mm: if count == 0 { f64::NAN } else { nmm },
        max_error_norm_mrad: if count == 0 { f64::NAN } else { nmrad },
        rms_error_mm: rms(smm),
        rms_error_mrad: rms(smrad),
        peak_deflection_mm: peak,
        residual_vibration_mm: series
            .last()
            .is_some_and(|s| s.t >= t_end + RESIDUAL_WINDOW.1 - tol)
            .then_some(residual),
        max_vref_v: vmax,
    }
}

/// The outcome of one pose trial.
#[derive(Clone, Debug, PartialEq)]
pub struct PoseTrial<const NR: usize, const NF: usize> {
    pub name: String,
    pub t_motion: f64,
    pub stable: bool,
    /// (time, reason) of a divergence or controller error.
    pub failure: Option<(f64, String)>,
    /// The state it started from, and its tip frame (origin, m; rotation vector, rad).
    pub theta0: SVector<f64, NR>,
    pub e0: SVector<f64, NF>,
    pub p0: Vector3<f64>,
    pub r0: Vector3<f64>,
    /// None when the trial did not reach its end.
    pub metrics: Option<PoseMetrics<NR, NF>>,
    /// The controller's payload estimate at the trial's end, kg (when it learns one).
    pub payload_estimate: Option<f64>,
    /// Time series (when recorded).
    pub series: Vec<PoseSample<NR, NF>>,
}

/// The pose law of `opts` on the arm `A`: the spec's settings at the run's Ts, the full law's
/// radius (given at the arm's Ts: the same continuous-time decay at the run's), ē, the
/// catch-up blend, the experiment's divergence as the largest admissible deflection, the
/// setup's posture objective (the spec's, [`Setup::with_posture`]).
pub fn pose_controller<A: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    opts: &Options,
) -> Result<PoseController<A, NR, NF>, String> {
    let bad = |e: flebot_runtime::controller::SettingsError| {
        format!("pose controller settings: {} ({e})", e.setting())
    };
    let mut s = PoseSettings::spec::<A, NF>().map_err(bad)?;
    s.ts = opts.ts;
    s.radius = if opts.ts == A::TS {
        opts.full_radius
    } else {
        opts.full_radius.powf(opts.ts / A::TS)
    };
    s.ebar = opts.ebar;
    s.catch_up = opts.catch_up;
    s.max_deflection = setup.experiment.metrics.divergence;
    s.posture = match &setup.posture {
        None => None,
        Some(p) if p.theta.len() != NR => {
            return Err(format!(
                "the spec's controller.posture has {} entries, but the arm `{}` has {NR} joints",
                p.theta.len(),
                A::NAME
            ))
        }
        Some(p) => Some(Posture {
            theta: SVector::from_iterator(p.theta.iter().copied()),
            gain: p.gain,
        }),
    };
    let model = model_with_payload::<A, NR, NF>(setup, opts.controller_payload)
        .map_err(|e| format!("--controller-payload: {e}"))?;
    let mut ctl = PoseController::with_model(model, s).map_err(bad)?;
    // The full law's payload estimate, as a point task's (`estimate_payload`, `[payload]`).
    ctl.set_estimator(payload_estimator(setup, opts, s.ts, ctl.model())?);
    Ok(ctl)
}

/// The experiment's trials on the pose-task arm `A` with `opts` (the full law's options:
/// the pose law is the full law's, DESIGN 3e): trial 1 from rest in static equilibrium at the
/// start pose, each next one from the state (plant and controller) in which the previous one
/// ends.
pub fn run_pose_arm<A: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    opts: &Options,
) -> Result<Vec<PoseTrial<NR, NF>>, String> {
    if opts.law != Law::Full || !opts.vibration {
        return Err(format!(
            "the arm `{}` has a pose task: the pose law is the full law's (its vibration part \
             on the true input channel; the paper's law needs as many deflections as joints, \
             DESIGN 3e): --law full, with the vibration law",
            A::NAME
        ));
    }
    if setup.orientation.is_none() {
        return Err(format!(
            "{}: no orientation path (Setup::new_pose prepares a pose experiment)",
            setup.experiment.source.name
        ));
    }
    opts.validate::<A, NR, NF>(setup)?;
    setup.check_path_at_ticks(opts.t_motion, opts.ts)?;
    check_time_law_at_ticks(setup, opts)?;
    let model = model_with_payload::<A, NR, NF>(setup, opts.plant_payload)
        .map_err(|e| format!("--plant-payload: {e}"))?;
    let exp = &setup.experiment;
    let p_start = Vector3::from_iterator(exp.start.tip.iter().copied());
    let start = pose_equilibrium(
        &model,
        opts.stiffness_error,
        &p_start,
        &start_rotation(setup),
        &SVector::from_iterator(exp.start.guess.iter().copied()),
    )
    .map_err(|e| format!("trial 1 start (the start pose): {e}"))?;
    let settings = opts.plant_settings::<A, NR, NF>();
    let mut plant = Plant::with_model(model, start, settings).map_err(|e| e.to_string())?;
    let mut ctl = pose_controller::<A, NR, NF>(setup, opts)?;
    if !opts.cold_start {
        let v = holding_voltage_with(plant.model(), opts.stiffness_error, &start.theta, &start.e)
            .map_err(|e| e.to_string())?;
        let m = Measurement {
            theta: start.theta,
            e: start.e,
            theta_dot: SVector::zeros(),
        };
        ctl.hold_at(&m, &v)
            .map_err(|e| format!("trial 1 start: {e}"))?;
    }
    let mut trials: Vec<PoseTrial<NR, NF>> = Vec::with_capacity(exp.trials);
    for k in 1..=exp.trials {
        let name = format!("trial {k}");
        let failed = trials.iter().find(|t| !t.stable).map(|t| t.name.clone());
        trials.push(match failed {
            Some(f) => PoseTrial {
                name,
                t_motion: opts.t_motion,
                stable: false,
                failure: Some((0.0, format!("not run: {f} failed"))),
                theta0: SVector::from_element(f64::NAN),
                e0: SVector::from_element(f64::NAN),
                p0: Vector3::from_element(f64::NAN),
                r0: Vector3::from_element(f64::NAN),
                metrics: None,
                payload_estimate: None,
                series: Vec::new(),
            },
            None => run_pose_trial(setup, &name, &mut plant, &mut ctl, opts),
        });
    }
    Ok(trials)
}

/// s(t), ṡ, s̈ finite at every tick (a constant position path does not read s, so the
/// position's check does not see the time law).
fn check_time_law_at_ticks(setup: &Setup, opts: &Options) -> Result<(), String> {
    let n = (opts.t_motion / opts.ts).ceil() as usize;
    for k in 0..=n {
        let t = (k as f64 * opts.ts).min(opts.t_motion);
        let s = setup.path.time_law(t, opts.t_motion);
        if let Some(i) = s.iter().position(|x| !x.is_finite()) {
            return Err(format!(
                "{}: [path]: the time law's {} is {} at t = {t} s (tick {k} of a run at Ts = {} \
                 ms): the orientation path reads it",
                setup.experiment.source.name,
                ["s", "s_dot", "s_ddot"][i],
                s[i],
                opts.ts * 1e3
            ));
        }
    }
    Ok(())
}

fn run_pose_trial<A: PoseModel<NR, NF>, const NR: usize, const NF: usize>(
    setup: &Setup,
    name: &str,
    plant: &mut Plant<A, NR, NF>,
    ctl: &mut PoseController<A, NR, NF>,
    opts: &Options,
) -> PoseTrial<NR, NF> {
    let ts = opts.ts;
    let max_deflection = setup.experiment.metrics.divergence;
    let n_total = ((opts.t_motion + opts.hold) / ts).round() as usize;
    let start = *plant.state();
    plant.set_time(0.0);
    ctl.begin_motion();
    let mut series: Vec<PoseSample<NR, NF>> = Vec::with_capacity(n_total + 1);
    let mut failure = None;
    let (mut last_ebar, mut last_v) = (SVector::zeros(), SVector::zeros());
    for k in 0..=n_total {
        let t = k as f64 * ts;
        let r = pose_reference(setup, t, opts.t_motion);
        let st = *plant.state();
        let (p, rot) = frame(plant.model(), &st.theta, &st.e);
        let mut sample = PoseSample {
            t,
            p,
            p_d: r.p,
            phi: so3::log(&(r.r * rot.transpose())),
            e: st.e,
            e_bar: last_ebar,
            theta: st.theta,
            v_ref: last_v,
        };
        if k == n_total {
            series.push(sample);
            break;
        }
        let m = plant.measure();
        let cmd = match ctl.tick(&m, &r) {
            Ok(c) => c,
            Err(e) => {
                failure = Some((t, format!("controller: {e}")));
                break;
            }
        };
        (last_ebar, last_v) = (*ctl.e_bar(), cmd.v_ref);
        (sample.e_bar, sample.v_ref) = (last_ebar, last_v);
        series.push(sample);
        if let Err(e) = plant.step(&cmd.v_ref) {
            failure = Some((t + ts, format!("plant: {e}")));
            break;
        }
        let s = plant.state();
        if let Some(i) = s.e.iter().position(|x| x.abs() > max_deflection) {
            let why = format!(
                "deflection e[{i}] = {:.4} m beyond {max_deflection} m",
                s.e[i]
            );
            failure = Some((t + ts, why));
            break;
        }
    }
    let window_start = opts.catch_up.max(1.0).min(opts.t_motion);
    let metrics = failure
        .is_none()
        .then(|| pose_metrics(&series, opts.t_motion, window_start));
    let (p0, r0) = frame(plant.model(), &start.theta, &start.e);
    PoseTrial {
        name: name.into(),
        t_motion: opts.t_motion,
        stable: failure.is_none(),
        failure,
        theta0: start.theta,
        e0: start.e,
        p0,
        r0: so3::log(&r0),
        metrics,
        payload_estimate: ctl.estimator().map(|e| e.estimate()),
        series: if opts.record { series } else { Vec::new() },
    }
}
