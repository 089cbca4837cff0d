//! The figures of merit of a trial, from its time series.

use crate::series::Sample;

/// The figures of merit of a trial that reached its end.
#[derive(Clone, Debug, PartialEq)]
pub struct Metrics<const NR: usize, const NF: usize> {
    /// p_d(T) − p(T), mm.
    pub final_error_mm: [f64; NR],
    /// First time after which |p_d − p| is within the experiment's band until T (None: not
    /// within it at T).
    pub convergence_time_s: Option<f64>,
    /// RMS and max of |p_d − p| over [1 s, T], mm.
    pub rms_error_mm: f64,
    pub max_error_mm: f64,
    /// max |e_i − ē_i| over the trial, per deflection, mm.
    pub peak_deflection_mm: [f64; NF],
    /// max |e_i − ē_i| over [T + 0.5, T + 1.5], per deflection, mm (None: the run ends before
    /// T + 1.5, a hold under 1.5 s: the window is not measured).
    pub residual_vibration_mm: Option<[f64; NF]>,
    /// max |V_ref,i| per joint, V.
    pub max_vref_v: [f64; NR],
}

/// The window of the residual vibration, s after T: [T + 0.5, T + 1.5].
pub const RESIDUAL_WINDOW: (f64, f64) = (0.5, 1.5);

/// The metrics of `series` for a motion of `t_end` s and a convergence band of `band` m.
pub fn metrics<const NR: usize, const NF: usize>(
    series: &[Sample<NR, NF>],
    t_end: f64,
    band: f64,
) -> Metrics<NR, NF> {
    let tol = 1e-9;
    let k_end = series
        .iter()
        .position(|s| s.t >= t_end - tol)
        .unwrap_or(series.len() - 1);
    let err = |s: &Sample<NR, NF>| s.p_d - s.p;
    let fin = err(&series[k_end]) * 1e3;
    // Convergence: the last sample up to T outside the band; converged at the next one.
    let outside = series[..=k_end].iter().rposition(|s| err(s).norm() >= band);
    let convergence_time_s = match outside {
        None => Some(0.0),
        Some(i) if i == k_end => None,
        Some(i) => Some(series[i + 1].t),
    };
    let window: Vec<f64> = series[..=k_end]
        .iter()
        .filter(|s| s.t >= 1.0 - tol)
        .map(|s| err(s).norm())
        .collect();
    let (rms, max) = if window.is_empty() {
        (f64::NAN, f64::NAN)
    } else {
        (
            (window.iter().map(|x| x * x).sum::<f64>() / window.len() as f64).sqrt(),
            window.iter().fold(0.0f64, |m, x| m.max(*x)),
        )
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
    Metrics {
        final_error_mm: fin.into(),
        convergence_time_s,
        rms_error_mm: rms * 1e3,
        max_error_mm: max * 1e3,
        peak_deflection_mm: peak,
        residual_vibration_mm: series
            .last()
            .is_some_and(|s| s.t >= t_end + RESIDUAL_WINDOW.1 - tol)
            .then_some(residual),
        max_vref_v: vmax,
    }
}
