//! `flebot simulate --experiment POSE.toml --out DIR` (issue 26): each pose trial's time series
//! as CSV, its figures as SVG and `index.html` with the pose table, as [`super::figures`]
//! writes a point task's. The figures: the tip's origin against the path per axis (cm), the
//! position error per axis (mm), the orientation error `log(R_d Rᵀ)` (mrad, its three
//! components in one figure), each deflection with the controller's ē (mm) and the voltages.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::figures::{
    csv_row, figure, line, map_section, page_head, trial_section, write_atomic, Fig, Line,
};
use flebot_sim::pose::PoseTrial;
use flebot_sim::robustness::RobustnessMap;
use flebot_sim::{pose_trials_table, Options, Setup};

/// The three axes of the tip frame's origin.
const AXES: [&str; 3] = ["x", "y", "z"];

/// The time series of a pose trial as CSV: t (s); the tip's origin `p_*` and the path's
/// `p_d_*` (m); the orientation error `phi_*` = log(R_d Rᵀ) (rad); the deflections `e_*` and
/// the controller's `e_bar_*` (m); the joints `theta_*` (rad) and the commands `v_ref_*` (V).
pub fn pose_csv<const NR: usize, const NF: usize>(setup: &Setup, t: &PoseTrial<NR, NF>) -> String {
    let mut out = String::from("t");
    for what in ["p", "p_d", "phi"] {
        for ax in AXES {
            let _ = write!(out, ",{what}_{ax}");
        }
    }
    for what in ["e", "e_bar"] {
        for n in &setup.deflections {
            let _ = write!(out, ",{what}_{n}");
        }
    }
    for what in ["theta", "v_ref"] {
        for j in 1..=NR {
            let _ = write!(out, ",{what}_{j}");
        }
    }
    out.push('\n');
    for s in &t.series {
        let vals =
            s.p.iter()
                .chain(s.p_d.iter())
                .chain(s.phi.iter())
                .chain(s.e.iter())
                .chain(s.e_bar.iter())
                .chain(s.theta.iter())
                .chain(s.v_ref.iter());
        csv_row(&mut out, s.t, vals);
    }
    out
}

/// A pose figure before it is drawn: (file stem, title, y label, lines).
type PosePlot = (String, String, String, Vec<Line>);

/// The figures of a pose trial.
fn pose_plots<const NR: usize, const NF: usize>(
    setup: &Setup,
    t: &PoseTrial<NR, NF>,
) -> Vec<PosePlot> {
    let s = &t.series;
    let series = |f: &dyn Fn(usize) -> f64| (0..s.len()).map(|k| (s[k].t, f(k))).collect();
    let mut plots: Vec<PosePlot> = Vec::new();
    for (i, ax) in AXES.iter().enumerate() {
        plots.push((
            format!("tracking_{ax}"),
            format!("tracking in {ax}"),
            format!("p_{ax} [cm]"),
            vec![
                line("p", series(&|k| s[k].p[i] * 1e2), false),
                line("p_d", series(&|k| s[k].p_d[i] * 1e2), true),
            ],
        ));
    }
    for (i, ax) in AXES.iter().enumerate() {
        plots.push((
            format!("error_{ax}"),
            format!("position error in {ax}"),
            format!("p_d{ax} - p_{ax} [mm]"),
            vec![line(
                "p_d - p",
                series(&|k| (s[k].p_d[i] - s[k].p[i]) * 1e3),
                false,
            )],
        ));
    }
    plots.push((
        "orientation_error".into(),
        "orientation error log(R_d R^T)".into(),
        "[mrad]".into(),
        AXES.iter()
            .enumerate()
            .map(|(i, ax)| line(ax, series(&|k| s[k].phi[i] * 1e3), false))
            .collect(),
    ));
    for (c, name) in setup.deflections.iter().enumerate().take(NF) {
        plots.push((
            format!("deflection_{name}"),
            format!("deflection {name}"),
            format!("{name} [mm]"),
            vec![
                line("e", series(&|k| s[k].e[c] * 1e3), false),
                line("e_bar", series(&|k| s[k].e_bar[c] * 1e3), true),
            ],
        ));
    }
    plots.push((
        "voltages".into(),
        "commands V_ref".into(),
        "[V]".into(),
        (0..NR)
            .map(|j| {
                let label = format!("joint {}", j + 1);
                line(&label, series(&|k| s[k].v_ref[j]), false)
            })
            .collect(),
    ));
    plots
}

/// The HTML sections of the pose trials, writing their CSV and figures.
fn pose_sections<const NR: usize, const NF: usize>(
    setup: &Setup,
    dir: &Path,
    trials: &[PoseTrial<NR, NF>],
    written: &mut Vec<PathBuf>,
) -> Result<String, String> {
    let mut sections = String::new();
    for (i, t) in trials.iter().enumerate() {
        if t.series.is_empty() {
            continue;
        }
        let file = format!("trial{}.csv", i + 1);
        let path = dir.join(&file);
        write_atomic(&path, pose_csv(setup, t).as_bytes())?;
        written.push(path);
        let mut figs = Vec::new();
        for (stem, title, y, lines) in pose_plots(setup, t) {
            let title = format!("{}: {title}", t.name);
            let svg = figure(&title, "t [s]", &y, &lines, false)?;
            let file = format!("trial{}_{stem}.svg", i + 1);
            write_atomic(&dir.join(&file), svg.as_bytes())?;
            written.push(dir.join(&file));
            figs.push(Fig {
                file,
                caption: title,
            });
        }
        sections.push_str(&trial_section(&t.name, &file, &figs));
    }
    Ok(sections)
}

/// Write per-trial CSV, the SVG figures and `index.html` (with the robustness map's section
/// when `map` is given) into `dir`; returns the files written.
pub fn write_pose_outputs<const NR: usize, const NF: usize>(
    setup: &Setup,
    dir: &Path,
    opts: &Options,
    trials: &[PoseTrial<NR, NF>],
    map: Option<&RobustnessMap>,
) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut written = Vec::new();
    let sections = pose_sections(setup, dir, trials, &mut written)?;
    let mut html = page_head(
        &setup.experiment.name,
        None,
        &pose_trials_table(setup, opts, trials),
    );
    if let Some(map) = map {
        html.push_str(&map_section(setup, dir, map, &mut written)?);
    }
    html.push_str(&sections);
    html.push_str("</body></html>\n");
    let index = dir.join("index.html");
    write_atomic(&index, html.as_bytes())?;
    written.push(index);
    Ok(written)
}
