//! What `flebot check` tells about a spec beyond loading it: warnings from the derived model
//! at one configuration, through the IR interpreter. A redundant pose task's posture that is a
//! singular configuration of the tip frame (the posture term would pull the arm towards it),
//! and a deflection mode above the Nyquist frequency of the spec's Ts (the sampled law would
//! see it aliased). The configuration: the posture when there is one, θ = 0 otherwise, e = 0.

use nalgebra::DMatrix;

use crate::eval::pose::pick;
use crate::eval::{Kind, Quantity};

/// The warnings, each a line naming the spec's file.
pub fn warnings(spec: &flebot_model_spec::Spec, model: &flebot_codegen::Model) -> Vec<String> {
    let interp = flebot_codegen::Interpreter::new(model);
    let posture = spec
        .controller
        .posture
        .as_ref()
        .filter(|p| p.theta.len() == spec.n_r());
    let theta = posture.map_or(vec![0.0; spec.n_r()], |p| p.theta.clone());
    let zeros = vec![0.0; spec.n_f()];
    let vars = flebot_codegen::interp::var_values(
        model,
        &theta,
        &zeros,
        &vec![0.0; spec.n_r()],
        &zeros,
        &|_| None,
    );
    let matrix = |func, output| {
        let q: Quantity = pick(&interp, func, output, Kind::Matrix, &vars);
        (q.error.is_none() && q.data.len() == q.rows * q.cols && q.rows > 0)
            .then(|| DMatrix::from_row_slice(q.rows, q.cols, &q.data))
    };
    let name = &spec.source.name;
    let mut out = Vec::new();
    if posture.is_some() && spec.pose_task() {
        if let Some(j) = matrix("pose_jacobians", "J_theta") {
            let threshold = spec
                .controller
                .singularity_threshold
                .unwrap_or(flebot_runtime::controller::DEFAULT_SINGULARITY_THRESHOLD);
            let sv = j.singular_values();
            let smallest = sv.iter().copied().fold(f64::INFINITY, f64::min);
            if smallest < 10.0 * threshold {
                let rank = sv.iter().filter(|&&x| x >= 10.0 * threshold).count();
                out.push(format!(
                    "{name}: warning: the posture [controller] posture is a singular \
                     configuration of the tip frame (the pose Jacobian there has {rank} of 6 \
                     singular values above 10 x the singularity threshold {threshold:e}, the \
                     smallest {smallest:.2e}): the posture term pulls the arm towards it; pick a \
                     posture inside the working region"
                ));
            }
        }
    }
    let (Some(m22), Some(k22)) = (matrix("mass_matrix", "M22"), matrix("stiffness", "K22")) else {
        return out;
    };
    // ω² the eigenvalues of M22⁻¹K22 (both symmetric, M22 positive definite).
    let highest = m22
        .clone()
        .cholesky()
        .and_then(|c| c.solve(&k22).eigenvalues())
        .map(|w| w.iter().copied().fold(0.0f64, f64::max));
    let nyquist = 0.5 / spec.controller.ts;
    if let Some(w2) = highest.filter(|w2| w2.is_finite()) {
        let f = w2.max(0.0).sqrt() / (2.0 * std::f64::consts::PI);
        if f > nyquist {
            out.push(format!(
                "{name}: warning: the fastest deflection mode at {} (e = 0) is {f:.1} Hz, above the \
                 Nyquist frequency 1/(2 Ts) = {nyquist:.1} Hz of Ts = {} s: the sampled law sees \
                 it aliased; a shorter Ts (or stiffer links) puts it below",
                if posture.is_some() { "the posture" } else { "theta = 0" },
                spec.controller.ts
            ));
        }
    }
    out
}
