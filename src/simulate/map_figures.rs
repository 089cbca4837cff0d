//! The robustness map's heat maps (plotters SVG): plant payload × stiffness error, one panel
//! per noise level (rows) and sampling period (columns, each with the laws side by side), for
//! the final error (log colour scale, mm) and for stability.

use plotters::prelude::*;

use flebot_sim::robustness::{PointResult, RobustnessMap};
use flebot_sim::Law;

/// The file of the final-error heat map.
pub const MAP_ERROR_FIGURE: &str = "robustness_final_error.svg";
/// The file of the stability heat map.
pub const MAP_STABILITY_FIGURE: &str = "robustness_stability.svg";

/// What a heat map shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapKind {
    /// The final error (max over both trials and the axes), log colour scale; unstable
    /// points grey with a cross.
    FinalError,
    /// Stable (both trials reached their end) or not.
    Stability,
}

/// Viridis, by linear interpolation between five of its colours; `u` in [0, 1].
fn viridis(u: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let u = if u.is_finite() {
        u.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = u * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

const UNSTABLE: RGBColor = RGBColor(150, 150, 150);
const STABLE: RGBColor = RGBColor(44, 160, 44);
const DIVERGED: RGBColor = RGBColor(214, 39, 40);

/// The colour scale's decades: log10 of the smallest and largest final error, mm, rounded
/// out to whole decades (at least one apart).
fn decades(map: &RobustnessMap) -> (f64, f64) {
    let vals: Vec<f64> = map
        .points
        .iter()
        .filter_map(|p| p.final_error_max_mm)
        .filter(|x| *x > 0.0 && x.is_finite())
        .map(f64::log10)
        .collect();
    if vals.is_empty() {
        return (-2.0, 1.0);
    }
    let lo = vals.iter().fold(f64::INFINITY, |m, x| m.min(*x)).floor();
    let hi = vals.iter().fold(f64::NEG_INFINITY, |m, x| m.max(*x)).ceil();
    (lo, if hi > lo { hi } else { lo + 1.0 })
}

fn cell_colour(kind: MapKind, p: &PointResult, (lo, hi): (f64, f64)) -> RGBColor {
    match (kind, p.final_error_max_mm) {
        (MapKind::Stability, _) if p.stable => STABLE,
        (MapKind::Stability, _) => DIVERGED,
        (MapKind::FinalError, Some(x)) if x > 0.0 => viridis((x.log10() - lo) / (hi - lo)),
        (MapKind::FinalError, Some(_)) => viridis(0.0),
        (MapKind::FinalError, None) => UNSTABLE,
    }
}

/// Axis labels at the cells' centres: payloads in kg, stiffness errors in %.
fn label(values: &[f64], x: &SegmentValue<i32>, percent: bool) -> String {
    let SegmentValue::CenterOf(i) = *x else {
        return String::new();
    };
    let Some(&v) = usize::try_from(i).ok().and_then(|i| values.get(i)) else {
        return String::new();
    };
    if percent {
        format!("{:+}", (v * 100.0).round())
    } else {
        format!("{v}")
    }
}

/// One panel: the payload × stiffness grid of `law` at noise `inz`, Ts `its`.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    map: &RobustnessMap,
    kind: MapKind,
    (law, inz, its): (Law, usize, usize),
    scale: (f64, f64),
) -> Result<(), String> {
    let a = &map.axes;
    let (np, ns) = (a.payload.len(), a.stiffness_error.len());
    let title = format!(
        "{}: noise x{}, Ts {} ms",
        law.name(),
        a.noise[inz],
        a.ts_factor[its] * map.ts_arm * 1e3
    );
    let (npi, nsi) = (np as i32, ns as i32);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 13))
        .margin(6)
        .x_label_area_size(34)
        .y_label_area_size(40)
        .build_cartesian_2d((0..npi).into_segmented(), (0..nsi).into_segmented())
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("plant payload [kg]")
        .y_desc("stiffness error [%]")
        .x_labels(np)
        .y_labels(ns)
        .x_label_formatter(&|x| label(&a.payload, x, false))
        .y_label_formatter(&|y| label(&a.stiffness_error, y, true))
        .label_style(("sans-serif", 10))
        .axis_desc_style(("sans-serif", 11))
        .draw()
        .map_err(|e| e.to_string())?;
    let mut cells = Vec::with_capacity(np * ns);
    let mut crosses = Vec::new();
    for is in 0..ns {
        for ip in 0..np {
            let p = map.at(law, ip, is, inz, its);
            let (x, y) = (ip as i32, is as i32);
            let c = cell_colour(kind, p, scale);
            cells.push(Rectangle::new(
                [
                    (SegmentValue::Exact(x), SegmentValue::Exact(y)),
                    (SegmentValue::Exact(x + 1), SegmentValue::Exact(y + 1)),
                ],
                c.filled(),
            ));
            if !p.stable {
                crosses.push((SegmentValue::CenterOf(x), SegmentValue::CenterOf(y)));
            }
        }
    }
    chart.draw_series(cells).map_err(|e| e.to_string())?;
    if kind == MapKind::FinalError {
        chart
            .draw_series(crosses.into_iter().map(|p| Cross::new(p, 4, BLACK)))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The colour bar of the final error (decades `lo`..`hi` of mm) or the stability legend.
fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    kind: MapKind,
    (lo, hi): (f64, f64),
) -> Result<(), String> {
    let text = |s: String, y: i32| Text::new(s, (8, y), ("sans-serif", 12).into_font());
    let e = |r: Result<(), DrawingAreaErrorKind<DB::ErrorType>>| r.map_err(|e| e.to_string());
    match kind {
        MapKind::Stability => {
            e(area.draw(&Rectangle::new([(8, 60), (28, 80)], STABLE.filled())))?;
            e(area.draw(&text("stable".into(), 90)))?;
            e(area.draw(&Rectangle::new([(8, 110), (28, 130)], DIVERGED.filled())))?;
            e(area.draw(&text("diverged or".into(), 140)))?;
            e(area.draw(&text("stopped".into(), 154)))?;
        }
        MapKind::FinalError => {
            let (top, bottom) = (60, 360);
            for k in 0..(bottom - top) {
                let u = 1.0 - k as f64 / (bottom - top) as f64;
                let c = viridis(u);
                e(area.draw(&Rectangle::new(
                    [(8, top + k), (28, top + k + 1)],
                    c.filled(),
                )))?;
            }
            let n = (hi - lo).round() as i32;
            for d in 0..=n {
                let y = bottom - (d * (bottom - top)) / n.max(1);
                let v = 10f64.powf(lo + f64::from(d));
                let s = format!("{v}");
                e(area.draw(&Text::new(s, (32, y - 6), ("sans-serif", 11).into_font())))?;
            }
            e(area.draw(&text("final error".into(), 20)))?;
            e(area.draw(&text("[mm] (log)".into(), 36)))?;
            e(area.draw(&Rectangle::new([(8, 380), (28, 400)], UNSTABLE.filled())))?;
            e(area.draw(&Cross::new((18, 390), 4, BLACK)))?;
            e(area.draw(&text("unstable".into(), 416)))?;
        }
    }
    Ok(())
}

/// The heat map of `kind` as SVG: rows the noise levels, columns the sampling periods with
/// the laws side by side.
pub fn map_figure(map: &RobustnessMap, kind: MapKind) -> Result<String, String> {
    let a = &map.axes;
    let (rows, cols) = (a.noise.len(), a.ts_factor.len() * map.laws.len());
    let (pw, ph) = (250u32, 210u32);
    let size = (cols as u32 * pw + 110, rows as u32 * ph + 40);
    let scale = decades(map);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let title = match kind {
            MapKind::FinalError => format!(
                "Robustness map: final error, max over {} and the axes of |p_d(T) - p(T)|",
                map.trials_named()
            ),
            MapKind::Stability => format!("Robustness map: stability ({})", map.all_reached()),
        };
        let root = root
            .titled(&title, ("sans-serif", 16))
            .map_err(|e| e.to_string())?;
        let (grid, bar) = root.split_horizontally(cols as u32 * pw);
        let panels = grid.split_evenly((rows, cols));
        for (k, area) in panels.iter().enumerate() {
            let (inz, c) = (k / cols, k % cols);
            let (its, il) = (c / map.laws.len(), c % map.laws.len());
            panel(area, map, kind, (map.laws[il], inz, its), scale)?;
        }
        legend(&bar, kind, scale)?;
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}
