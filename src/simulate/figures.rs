//! Files: the time series as CSV, the figures as SVG (plotters), and `index.html` with them.
//!
//! This file is long: every CSV, SVG and HTML output of a run, one function per figure kind,
//! sharing the plot helpers.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::map_figures::{map_figure, MapKind, MAP_ERROR_FIGURE, MAP_STABILITY_FIGURE};
use flebot_sim::report::{
    ablations_table, sweep_controller, sweep_rows, sweep_table, trials_table, SweepRow,
};
use flebot_sim::robustness::{map_table, RobustnessMap};
use flebot_sim::run::Trial;
use flebot_sim::suite::Ablation;
use flebot_sim::{Options, Setup};

/// Write `contents` to `path` through a temporary file and a rename, never over what is not
/// a regular file ([`flebot_model_spec::output::write_atomic`]).
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), String> {
    flebot_model_spec::output::write_atomic(path, contents).map_err(|e| e.to_string())
}

/// The time series of a trial as CSV.
pub fn csv<const NR: usize, const NF: usize>(setup: &Setup, t: &Trial<NR, NF>) -> String {
    let axes = setup.axes();
    let mut out = String::from("t");
    for ax in &axes {
        let _ = write!(out, ",p_{ax}");
    }
    for ax in &axes {
        let _ = write!(out, ",p_d_{ax}");
    }
    for n in &setup.deflections {
        let _ = write!(out, ",e_{n}");
    }
    for n in &setup.deflections {
        let _ = write!(out, ",e_bar_{n}");
    }
    for what in ["theta", "theta_dot", "theta_ddot", "v_ref"] {
        for j in 1..=NR {
            let _ = write!(out, ",{what}_{j}");
        }
    }
    out.push('\n');
    for s in &t.series {
        let vals =
            s.p.iter()
                .chain(s.p_d.iter())
                .chain(s.e.iter())
                .chain(s.e_bar.iter())
                .chain(s.theta.iter())
                .chain(s.theta_dot.iter())
                .chain(s.theta_ddot.iter())
                .chain(s.v_ref.iter());
        csv_row(&mut out, s.t, vals);
    }
    out
}

/// One CSV row: the time, then the values in `e` notation.
pub(super) fn csv_row<'a>(out: &mut String, t: f64, vals: impl Iterator<Item = &'a f64>) {
    let _ = write!(out, "{t}");
    for v in vals {
        let _ = write!(out, ",{v:e}");
    }
    out.push('\n');
}

/// A line of a figure.
pub(super) struct Line {
    label: String,
    points: Vec<(f64, f64)>,
    /// The desired path / reference: dashed.
    dashed: bool,
}

fn bounds(lines: &[Line]) -> ((f64, f64), (f64, f64)) {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for l in lines {
        for &(x, y) in &l.points {
            if x.is_finite() && y.is_finite() {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    let pad = |a: f64, b: f64| {
        if !(a.is_finite() && b.is_finite()) {
            (0.0, 1.0)
        } else if b - a < 1e-12 {
            (a - 0.5 - a.abs() * 0.05, b + 0.5 + b.abs() * 0.05)
        } else {
            let m = 0.05 * (b - a);
            (a - m, b + m)
        }
    };
    ((x0, if x1 > x0 { x1 } else { x0 + 1.0 }), pad(y0, y1))
}

pub(super) fn figure(
    title: &str,
    x_label: &str,
    y_label: &str,
    lines: &[Line],
    equal: bool,
) -> Result<String, String> {
    use plotters::prelude::*;
    let mut svg = String::new();
    {
        let size = if equal { (520, 520) } else { (640, 420) };
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let ((mut x0, mut x1), (mut y0, mut y1)) = bounds(lines);
        if equal {
            // Same scale on both axes for the traces.
            let (xs, ys) = (x1 - x0, y1 - y0);
            let s = xs.max(ys);
            let (xc, yc) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
            x0 = xc - s / 2.0;
            x1 = xc + s / 2.0;
            y0 = yc - s / 2.0;
            y1 = yc + s / 2.0;
        }
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| e.to_string())?;
        // (Seven for a seven-joint arm's voltages; the first three as before.)
        let colors = [
            RGBColor(31, 119, 180),
            RGBColor(214, 39, 40),
            RGBColor(44, 160, 44),
            RGBColor(255, 127, 14),
            RGBColor(148, 103, 189),
            RGBColor(140, 86, 75),
            RGBColor(227, 119, 194),
        ];
        for (i, l) in lines.iter().enumerate() {
            let color = if l.dashed {
                RGBColor(90, 90, 90)
            } else {
                colors[i % colors.len()]
            };
            let style = ShapeStyle {
                color: color.to_rgba(),
                filled: false,
                stroke_width: if l.dashed { 1 } else { 2 },
            };
            let pts = l.points.clone();
            if l.dashed {
                chart
                    .draw_series(DashedLineSeries::new(pts, 3, 4, style))
                    .map_err(|e| e.to_string())?
                    .label(l.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            } else {
                chart
                    .draw_series(LineSeries::new(pts, style))
                    .map_err(|e| e.to_string())?
                    .label(l.label.as_str())
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

/// The sweep's two series (controller at `believed` kg, told the truth): per payload, trial
/// 1's rms error (None: unstable).
type SweepSeries = [(String, Vec<(f64, Option<f64>)>); 2];

fn sweep_series<const NR: usize, const NF: usize>(
    believed: f64,
    rows: &[SweepRow<'_, NR, NF>],
) -> SweepSeries {
    // Per series: (payload, Some(rms) | None: unstable).
    [false, true].map(|told| {
        let label = if told {
            "controller told the truth".to_string()
        } else {
            format!("controller believes {believed:.2} kg")
        };
        let pts: Vec<(f64, Option<f64>)> = rows
            .iter()
            .filter_map(|(m, fixed, t)| {
                let a = if told { t } else { fixed };
                let trial = a.as_ref()?.trials.first()?;
                Some((
                    *m,
                    trial
                        .metrics
                        .as_ref()
                        .map(|x| x.rms_error_mm)
                        .filter(|x| x.is_finite() && *x > 0.0),
                ))
            })
            .collect();
        (label, pts)
    })
}

/// The file of the payload sweep's figure in `--out`.
pub const SWEEP_FIGURE: &str = "payload_sweep.svg";

/// The sweep figure's y axis (log): its range, with room below the smallest value for the
/// legend and above the largest for the unstable markers, and its labels.
fn sweep_y_axis(series: &SweepSeries) -> (f64, f64, Vec<f64>) {
    let finite: Vec<f64> = series
        .iter()
        .flat_map(|(_, p)| p.iter().filter_map(|x| x.1))
        .collect();
    let (lo, hi) = if finite.is_empty() {
        (1.0, 100.0)
    } else {
        (
            finite.iter().copied().fold(f64::INFINITY, f64::min),
            finite.iter().copied().fold(0.0, f64::max),
        )
    };
    // Room below the smallest value for the legend, and above the largest for the unstable
    // markers.
    let (y0, y1) = (lo / 6.0, (hi * 6.0).max(lo * 20.0));
    // Labels at 1, 2, 5 times the powers of ten in range.
    let keys: Vec<f64> = (-3..=5)
        .flat_map(|k| [1.0, 2.0, 5.0].map(|f| f * 10f64.powi(k)))
        .filter(|y| (y0..=y1).contains(y))
        .collect();
    (y0, y1, keys)
}

/// The payload sweep as an SVG: trial 1's rms tracking error over [1 s, T] (mm, log scale)
/// against the plant's payload, one series with the controller at
/// the experiment's sweep controller payload and one with the controller told the truth; a run whose
/// trial 1 diverged or stopped is a cross at the top edge (and a gap in its line). None when
/// `ablations` has no sweep.
pub fn sweep_figure<const NR: usize, const NF: usize>(
    setup: &Setup,
    ablations: &[Ablation<NR, NF>],
) -> Result<Option<String>, String> {
    use plotters::prelude::*;
    let rows = sweep_rows(ablations);
    if rows.is_empty() {
        return Ok(None);
    }
    let series = sweep_series(sweep_controller(setup), &rows);
    let (y0, y1, keys) = sweep_y_axis(&series);
    let x0 = rows[0].0 - 0.03;
    let x1 = rows[rows.len() - 1].0 + 0.03;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 460)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Payload sweep: trial 1 rms tracking error vs the plant's payload",
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale().with_key_points(keys))
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("plant payload mp [kg]")
            .y_desc("rms |p_d - p| over [1 s, T] [mm] (log)")
            .x_label_formatter(&|x| format!("{x:.2}"))
            .y_label_formatter(&|y| {
                let s = format!("{y:.3}");
                s.trim_end_matches('0').trim_end_matches('.').to_string()
            })
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| e.to_string())?;
        let colors = [RGBColor(214, 39, 40), RGBColor(31, 119, 180)];
        for (i, (label, pts)) in series.iter().enumerate() {
            let color = colors[i];
            let style = ShapeStyle {
                color: color.to_rgba(),
                filled: false,
                stroke_width: 2,
            };
            // Lines through consecutive stable runs only: an unstable run is a gap.
            let mut segments: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
            for &(m, r) in pts {
                match r {
                    Some(r) => segments.last_mut().expect("a segment").push((m, r)),
                    None => segments.push(Vec::new()),
                }
            }
            for seg in segments.iter().filter(|s| s.len() > 1) {
                chart
                    .draw_series(LineSeries::new(seg.clone(), style))
                    .map_err(|e| e.to_string())?;
            }
            chart
                .draw_series(
                    pts.iter()
                        .filter_map(|&(m, r)| r.map(|r| Circle::new((m, r), 3, style.filled()))),
                )
                .map_err(|e| e.to_string())?
                .label(label.as_str())
                .legend(move |(x, y)| {
                    EmptyElement::at((x, y))
                        + PathElement::new(vec![(0, 0), (20, 0)], style)
                        + Circle::new((10, 0), 3, style.filled())
                });
            // Unstable runs: crosses near the top edge (the two series a little apart).
            let y_mark = y1 / if i == 0 { 1.35 } else { 1.9 };
            let unstable: Vec<(f64, f64)> = pts
                .iter()
                .filter(|(_, r)| r.is_none())
                .map(|&(m, _)| (m, y_mark))
                .collect();
            if !unstable.is_empty() {
                chart
                    .draw_series(unstable.iter().map(|&p| Cross::new(p, 5, style)))
                    .map_err(|e| e.to_string())?
                    .label(format!("{label}: trial 1 diverged or stopped (top edge)"))
                    .legend(move |(x, y)| Cross::new((x + 10, y), 5, style));
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(Some(svg))
}

pub(super) fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

/// (file name, caption) of a figure written.
pub(super) struct Fig {
    pub(super) file: String,
    pub(super) caption: String,
}

/// A figure of a trial before it is drawn.
struct Plot {
    /// Its kind ([`flebot_model_spec::experiment::FIGURES`]) and index within the kind.
    what: &'static str,
    i: usize,
    stem: String,
    title: String,
    x_label: String,
    y_label: String,
    lines: Vec<Line>,
    /// Same scale on both axes (the traces).
    equal: bool,
}

pub(super) fn line(label: &str, points: Vec<(f64, f64)>, dashed: bool) -> Line {
    Line {
        label: label.into(),
        points,
        dashed,
    }
}

/// The deflections (e and ē), in the experiment's figure order.
fn deflection_plots<const NR: usize, const NF: usize>(
    setup: &Setup,
    t: &Trial<NR, NF>,
) -> Vec<Plot> {
    let names = &setup.deflections;
    let order: Vec<(usize, String)> = if setup.experiment.deflection_figures.is_empty() {
        (0..NF).map(|c| (c, String::new())).collect()
    } else {
        let pos = |n: &String| names.iter().position(|x| x == n);
        let figs = &setup.experiment.deflection_figures;
        figs.iter()
            .filter_map(|(n, what)| pos(n).map(|c| (c, format!("{what} "))))
            .collect()
    };
    let s = &t.series;
    order
        .into_iter()
        .enumerate()
        .map(|(i, (c, what))| Plot {
            what: "deflection",
            i,
            stem: format!("deflection_{}", names[c]),
            title: format!("{}: {what}deflection {}", t.name, names[c]),
            x_label: "t [s]".into(),
            y_label: format!("{} [mm]", names[c]),
            lines: vec![
                line("e", s.iter().map(|x| (x.t, x.e[c] * 1e3)).collect(), false),
                line(
                    "e_bar",
                    s.iter().map(|x| (x.t, x.e_bar[c] * 1e3)).collect(),
                    true,
                ),
            ],
            equal: false,
        })
        .collect()
}

/// Tracking (p and p_d) and tracking errors per axis, joint accelerations, and the traces of
/// the tip in each plane of two axes.
fn motion_plots<const NR: usize, const NF: usize>(setup: &Setup, t: &Trial<NR, NF>) -> Vec<Plot> {
    let axes = setup.axes();
    let s = &t.series;
    let mut plots = Vec::new();
    let plot = |what, i, stem: String, title: String, x: String, y: String, lines, equal| Plot {
        what,
        i,
        stem,
        title: format!("{}: {title}", t.name),
        x_label: x,
        y_label: y,
        lines,
        equal,
    };
    for (i, ax) in axes.iter().enumerate() {
        let lines = vec![
            line("p", s.iter().map(|x| (x.t, x.p[i] * 1e2)).collect(), false),
            line(
                "p_d",
                s.iter().map(|x| (x.t, x.p_d[i] * 1e2)).collect(),
                true,
            ),
        ];
        let (title, y) = (format!("tracking in {ax}"), format!("p_{ax} [cm]"));
        plots.push(plot(
            "tracking",
            i,
            format!("tracking_{ax}"),
            title,
            "t [s]".into(),
            y,
            lines,
            false,
        ));
    }
    for (i, ax) in axes.iter().enumerate() {
        let pts = s.iter().map(|x| (x.t, (x.p_d[i] - x.p[i]) * 1e3)).collect();
        let (title, y) = (
            format!("tracking error in {ax}"),
            format!("p_d{ax} - p_{ax} [mm]"),
        );
        let lines = vec![line("p_d - p", pts, false)];
        plots.push(plot(
            "error",
            i,
            format!("error_{ax}"),
            title,
            "t [s]".into(),
            y,
            lines,
            false,
        ));
    }
    for j in 0..NR {
        let pts = s.iter().map(|x| (x.t, x.theta_ddot[j])).collect();
        let lines = vec![line("theta_ddot (finite difference)", pts, false)];
        let (title, y) = (
            format!("acceleration of joint {}", j + 1),
            format!("theta{}_ddot [rad/s^2]", j + 1),
        );
        plots.push(plot(
            "accel",
            j,
            format!("accel_joint{}", j + 1),
            title,
            "t [s]".into(),
            y,
            lines,
            false,
        ));
    }
    let pairs = (0..NR).flat_map(|a| (a + 1..NR).map(move |b| (a, b)));
    for (i, (a, b)) in pairs.enumerate() {
        let title = format!("trace of the tip in the {}-{} plane", axes[a], axes[b]);
        let lines = vec![
            line(
                "p",
                s.iter().map(|x| (x.p[a] * 1e2, x.p[b] * 1e2)).collect(),
                false,
            ),
            line(
                "p_d",
                s.iter().map(|x| (x.p_d[a] * 1e2, x.p_d[b] * 1e2)).collect(),
                true,
            ),
        ];
        let (x, y) = (format!("p_{} [cm]", axes[a]), format!("p_{} [cm]", axes[b]));
        plots.push(plot(
            "trace",
            i,
            format!("trace_{}{}", axes[a], axes[b]),
            title,
            x,
            y,
            lines,
            true,
        ));
    }
    plots
}

/// Draw and write the figures of trial `index`, captioned with the paper's figure numbers.
fn trial_figures<const NR: usize, const NF: usize>(
    setup: &Setup,
    dir: &Path,
    t: &Trial<NR, NF>,
    index: usize,
) -> Result<Vec<Fig>, String> {
    let tag = format!("trial{}", index + 1);
    let paper = setup.experiment.paper.get(index);
    let mut figs = Vec::new();
    let mut plots = deflection_plots(setup, t);
    plots.extend(motion_plots(setup, t));
    for p in plots {
        let svg = figure(&p.title, &p.x_label, &p.y_label, &p.lines, p.equal)?;
        let file = format!("{tag}_{}.svg", p.stem);
        write_atomic(&dir.join(&file), svg.as_bytes())?;
        let caption = match paper.and_then(|x| x.figure(p.what, p.i)) {
            Some(n) => format!("{} (cf. the paper's Fig. {n})", p.title),
            None => p.title,
        };
        figs.push(Fig { file, caption });
    }
    Ok(figs)
}

/// The HTML sections of the trials, writing their CSV and figures.
fn trial_sections<const NR: usize, const NF: usize>(
    setup: &Setup,
    dir: &Path,
    trials: &[Trial<NR, NF>],
    written: &mut Vec<PathBuf>,
) -> Result<String, String> {
    let mut sections = String::new();
    for (i, t) in trials.iter().enumerate() {
        if t.series.is_empty() {
            continue;
        }
        let file = format!("trial{}.csv", i + 1);
        let path = dir.join(&file);
        write_atomic(&path, csv(setup, t).as_bytes())?;
        written.push(path);
        let figs = trial_figures(setup, dir, t, i)?;
        written.extend(figs.iter().map(|f| dir.join(&f.file)));
        sections.push_str(&trial_section(&t.name, &file, &figs));
    }
    Ok(sections)
}

/// A trial's section of `index.html`: its name, its CSV's link and its figures.
pub(super) fn trial_section(name: &str, csv_file: &str, figs: &[Fig]) -> String {
    let mut html = String::new();
    let _ = writeln!(
        html,
        "<h2>{}</h2>\n<p>Time series: <a href=\"{csv_file}\">{csv_file}</a></p>\n<div class=\"figs\">",
        html_escape(name)
    );
    for f in figs {
        let _ = writeln!(
            html,
            "<figure><img src=\"{}\" alt=\"{}\"><figcaption>{}</figcaption></figure>",
            f.file,
            html_escape(&f.caption),
            html_escape(&f.caption)
        );
    }
    html.push_str("</div>\n");
    html
}

/// The start of `index.html`: its style, the experiment's name, the run's description (when
/// given) and the results table.
pub(super) fn page_head(name: &str, describe: Option<&str>, table: &str) -> String {
    let name = html_escape(name);
    let describe = describe.map_or(String::new(), |d| format!("<p>{}</p>\n", html_escape(d)));
    format!(
        "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>{name} simulation</title>\n\
         <style>body{{font-family:sans-serif;margin:2em}} pre{{background:#f6f6f6;padding:1em;overflow-x:auto}} \
         .figs{{display:flex;flex-wrap:wrap;gap:8px}} figure{{margin:0;width:640px}} img{{width:640px}} \
         figcaption{{font-size:0.85em;color:#444}}</style></head><body>\n\
         <h1>{name} closed-loop simulation</h1>\n{describe}<h2>Results</h2>\n<pre>{}</pre>\n",
        html_escape(table)
    )
}

/// Write per-trial CSV, the SVG figures and `index.html` into `dir`.
pub fn write_outputs<const NR: usize, const NF: usize>(
    setup: &Setup,
    dir: &Path,
    opts: &Options,
    trials: &[Trial<NR, NF>],
    ablations: &[Ablation<NR, NF>],
) -> Result<Vec<PathBuf>, String> {
    write_outputs_with_map(setup, dir, opts, trials, ablations, None)
}

/// The robustness map's section of `index.html`, its two heat maps written into `dir`.
pub(super) fn map_section(
    setup: &Setup,
    dir: &Path,
    map: &RobustnessMap,
    written: &mut Vec<PathBuf>,
) -> Result<String, String> {
    let mut html = String::from("<h2>Robustness map</h2>\n");
    let _ = writeln!(html, "<pre>{}</pre>", html_escape(&map_table(setup, map)));
    for (file, kind, caption) in [
        (
            MAP_ERROR_FIGURE,
            MapKind::FinalError,
            format!(
                "Final error (max over {} and the axes of |p_d(T) - p(T)|, mm, log colour \
                 scale) over the plant's payload and stiffness error; grey with a cross: a \
                 trial diverged or stopped",
                map.trials_named()
            ),
        ),
        (
            MAP_STABILITY_FIGURE,
            MapKind::Stability,
            format!("Stability: {} (green) or not (red)", map.all_reached()),
        ),
    ] {
        let path = dir.join(file);
        write_atomic(&path, map_figure(map, kind)?.as_bytes())?;
        written.push(path);
        let _ = writeln!(
            html,
            "<figure style=\"width:100%\"><img src=\"{file}\" alt=\"{c}\" \
             style=\"max-width:100%;width:auto\"><figcaption>{c}</figcaption></figure>",
            c = html_escape(&caption)
        );
    }
    Ok(html)
}

/// [`write_outputs`] with the robustness map's section and heat maps when `map` is given.
pub fn write_outputs_with_map<const NR: usize, const NF: usize>(
    setup: &Setup,
    dir: &Path,
    opts: &Options,
    trials: &[Trial<NR, NF>],
    ablations: &[Ablation<NR, NF>],
    map: Option<&RobustnessMap>,
) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut written = Vec::new();
    let sections = trial_sections(setup, dir, trials, &mut written)?;
    let mut html = page_head(
        &setup.experiment.name,
        Some(&opts.describe(setup)),
        &trials_table(setup, opts, trials),
    );
    if !ablations.is_empty() {
        let _ = write!(
            html,
            "<h2>Ablations</h2>\n<pre>{}</pre>\n",
            html_escape(&ablations_table(ablations))
        );
    }
    if let Some(svg) = sweep_figure(setup, ablations)? {
        let path = dir.join(SWEEP_FIGURE);
        write_atomic(&path, svg.as_bytes())?;
        written.push(path);
        let caption = format!(
            "Trial 1's rms tracking error over [1 s, T] against the plant's payload: the \
             controller believing {:.2} kg, and told the truth; a cross \
             at the top edge is a run whose trial 1 diverged or stopped",
            sweep_controller(setup)
        );
        let _ = write!(
            html,
            "<h2>Payload sweep</h2>\n<div class=\"figs\"><figure style=\"width:720px\">\
             <img src=\"{SWEEP_FIGURE}\" alt=\"{c}\" style=\"width:720px\">\
             <figcaption>{c}</figcaption></figure></div>\n<pre>{}</pre>\n",
            html_escape(&sweep_table(setup, ablations)),
            c = html_escape(&caption)
        );
    }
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
