//! What the trial-2 peak of `|e − ē|` is (issue 29): the deflection's departure from the
//! quasi-static ē of eq (18) set beside its first-order prediction from the model alone, for
//! each law, on FLEBOT II's trials without noise:
//!
//! ```text
//! cargo run --release --example peak_anatomy [-- paper|full|observed [LQ_CHI1 LQ_CHI2]]
//! ```
//!
//! (`observed` alone: the simulator's default LQ weights; `observed 0 0`: the minimum-energy
//! gain.)
//!
//! Along the trial's own motion (the recorded θ and the controller's ē, ē̈ by central second
//! differences of ē over the ticks), the deflection rows `M22 ë + K22 e + M21 θ̈ + g2 + h2 = 0`
//! and eq (18)'s `K22 ē = −(g2 + h2 + M21 θ̈̄)` give, to first order in the slow/fast ratio:
//! - with the joints on the slow motion (`θ̈ = θ̈̄`): `e − ē ≈ −K22⁻¹ M22 ē̈` ("joints");
//! - with the tip on the desired path (`θ̈ = J_θ⁻¹(p̈_d − J̇θ̇ − J_e ë)`):
//!   `e − ē ≈ −K22⁻¹ (M22 − M21 J_θ⁻¹ J_e) ē̈` ("tip"), the deflection that exact tracking of
//!   the path implies, whatever the controller;
//! - with the tip's own motion (`θ̈ = J_θ⁻¹(p̈ − J̇θ̇ − J_e ë)`, `p̈` by second differences of the
//!   true tip): `e − ē ≈ K22⁻¹ (M21 J_θ⁻¹ (p̈_d − p̈) − (M22 − M21 J_θ⁻¹ J_e) ē̈)` ("accel"): the
//!   departure the tip's acceleration error makes.
//!
//! Prints, per trial and deflection, the largest `|e − ē|` and when, the largest of each
//! prediction, and the rms of the difference between the measured departure and each
//! prediction over the motion (how much of the departure is the quasi-static response, not a
//! vibration).

use flebot::simulate::{self as sim, Law};
use flebot_runtime::ControlModel;
use nalgebra::{SMatrix, SVector};

type F2 = flebot_models::flebot2::Model;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let law = match args.first().map(String::as_str) {
        Some("paper") => Law::Paper,
        Some("full") => Law::Full,
        None | Some("observed") => Law::Observed,
        Some(other) => {
            eprintln!("unknown law {other}: paper, full or observed");
            std::process::exit(2);
        }
    };
    // The observed law's LQ weights: the simulator's default unless given.
    let lq = match (args.get(1), args.get(2)) {
        (Some(a), Some(b)) => [a.parse().expect("LQ_CHI1"), b.parse().expect("LQ_CHI2")],
        _ => sim::flebot2_options().lq,
    };
    let opts = sim::Options {
        law,
        lq,
        record: true,
        ..sim::flebot2_options()
    };
    let trials = sim::run(&opts).expect("the trials run");
    let model = F2::default();
    let names = &sim::flebot2().deflections;
    println!("law {} (LQ weights {lq:?}), no noise", law.name());
    for tr in &trials {
        let s = &tr.series;
        let dt = s[1].t - s[0].t;
        let mut peak = [(0.0f64, 0.0f64); 4];
        let (mut joints, mut tip, mut acc) = ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
        let (mut res_j, mut res_t, mut res_a, mut count) =
            ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4], 0usize);
        // Skip the first ticks (ē's rate filter and the start) and the last sample.
        for k in 2..s.len().saturating_sub(2) {
            let x = &s[k];
            let e_bar_dd = (s[k + 1].e_bar - x.e_bar * 2.0 + s[k - 1].e_bar) / (dt * dt);
            let mut t = flebot_runtime::ControlTerms::<3, 4>::default();
            <F2 as ControlModel<3, 4>>::control_terms(
                &model,
                &x.theta,
                &SVector::zeros(),
                &SVector::zeros(),
                &mut t,
            )
            .expect("the model at the trial's configuration");
            let (mut jt, mut je) = (SMatrix::<f64, 3, 3>::zeros(), SMatrix::<f64, 3, 4>::zeros());
            model.jacobians(&x.theta, &SVector::zeros(), &mut jt, &mut je);
            let k22 = t.k22_0.lu();
            let m_tip = t.m22_0 - t.m21_0 * jt.lu().solve(&je).expect("J_theta regular");
            let pj = -k22.solve(&(t.m22_0 * e_bar_dd)).expect("K22 regular");
            let pt = -k22.solve(&(m_tip * e_bar_dd)).expect("K22 regular");
            let p_dd = (s[k + 1].p - x.p * 2.0 + s[k - 1].p) / (dt * dt);
            let pd_dd = (s[k + 1].p_d - x.p_d * 2.0 + s[k - 1].p_d) / (dt * dt);
            let jt_lu = jt.lu();
            let pa = k22
                .solve(
                    &(t.m21_0 * jt_lu.solve(&(pd_dd - p_dd)).expect("J_theta regular")
                        - m_tip * e_bar_dd),
                )
                .expect("K22 regular");
            let d = x.e - x.e_bar;
            let moving = x.t >= 0.05 && x.t <= tr.t_motion;
            for i in 0..4 {
                if d[i].abs() > peak[i].0 {
                    peak[i] = (d[i].abs(), x.t);
                }
                if moving {
                    joints[i] = joints[i].max(pj[i].abs());
                    tip[i] = tip[i].max(pt[i].abs());
                    acc[i] = acc[i].max(pa[i].abs());
                    res_j[i] += (d[i] - pj[i]).powi(2);
                    res_t[i] += (d[i] - pt[i]).powi(2);
                    res_a[i] += (d[i] - pa[i]).powi(2);
                }
            }
            if moving {
                count += 1;
            }
        }
        let m = tr.metrics.as_ref();
        println!(
            "{}: rms / max tracking error over [1 s, T] {:.2} / {:.2} mm",
            tr.name,
            m.map_or(f64::NAN, |m| m.rms_error_mm),
            m.map_or(f64::NAN, |m| m.max_error_mm)
        );
        println!(
            "  {:>5} {:>16} {:>10} {:>10} {:>10} {:>13} {:>11} {:>13}",
            "defl",
            "peak |e-e_bar|",
            "max joints",
            "max tip",
            "max accel",
            "rms(d-joints)",
            "rms(d-tip)",
            "rms(d-accel)"
        );
        for i in 0..4 {
            let n = count.max(1) as f64;
            println!(
                "  {:>5} {:>9.3} @{:>5.2}s {:>10.3} {:>10.3} {:>10.3} {:>13.3} {:>11.3} {:>13.3}",
                names[i],
                peak[i].0 * 1e3,
                peak[i].1,
                joints[i] * 1e3,
                tip[i] * 1e3,
                acc[i] * 1e3,
                (res_j[i] / n).sqrt() * 1e3,
                (res_t[i] / n).sqrt() * 1e3,
                (res_a[i] / n).sqrt() * 1e3
            );
        }
    }
}
