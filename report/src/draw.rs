//! Drawing the figures (the `figures` feature): plotters' SVG backend only (text stays `<text>`
//! elements, so no system font library is needed): box plots like the paper's Fig. 11, pipette
//! trajectories like Fig. 10 (as x–y, x–z and y–z projections), the GMM means over the training
//! data like Fig. 6, the LSTM-alone rollout of Fig. 8, and the sensitivity grid.

use microassist_training::rollout::{FIG8_MIN_ROLL_DEG, fig8_criterion_met};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::figures::{DrawnFigure, GmmFigure, Rollout, Trajectory};
use super::sensitivity::{self, SensitivityPoint, by_parameter};
use super::{BenchData, BoxFigure, Metric, ReportError, samples};
use crate::stats::BoxSummary;
use microassist_envs::Condition;

type PlotResult<T> = Result<T, Box<dyn std::error::Error>>;

/// Okabe–Ito colours (distinguishable with the common colour-vision deficiencies).
fn colour(condition: Option<Condition>) -> RGBColor {
    match condition {
        None => RGBColor(0, 0, 0),
        Some(Condition::A) => RGBColor(230, 159, 0),
        Some(Condition::B) => RGBColor(0, 114, 178),
        Some(Condition::C) => RGBColor(0, 158, 115),
        Some(Condition::GmmOnly) => RGBColor(204, 121, 167),
        // sky blue
        Some(Condition::CSafe) => RGBColor(86, 180, 233),
        // vermillion
        Some(Condition::External) => RGBColor(213, 94, 0),
    }
}

const FONT: &str = "sans-serif";

fn plot_error(file: &str) -> impl Fn(Box<dyn std::error::Error>) -> ReportError + '_ {
    move |e| ReportError::Plot {
        name: file.to_string(),
        message: e.to_string(),
    }
}

fn bad_data(file: &str, message: String) -> ReportError {
    ReportError::Plot {
        name: file.to_string(),
        message,
    }
}

fn all_finite(points: &[[f64; 3]]) -> bool {
    points.iter().flatten().all(|v| v.is_finite())
}

/// Draws every figure that has data.
pub(crate) fn draw_all(data: &BenchData) -> Result<Vec<DrawnFigure>, ReportError> {
    let mut out = Vec::new();
    for metric in Metric::ALL {
        let Some(fig) = metric.figure() else {
            continue;
        };
        let svg = box_plot(data, metric, &fig).map_err(plot_error(fig.file))?;
        out.push(DrawnFigure {
            file: fig.file,
            title: fig.title,
            caption: format!(
                "{}, per condition over all tasks, each averaged over the model sets it ran \
                 against (box: quartiles, line: median, ×: mean, whiskers: 1.5 IQR, circles: \
                 beyond).",
                fig.title
            ),
            svg,
        });
    }
    if !data.sensitivity.is_empty() {
        let file = sensitivity::FIGURE_FILE;
        let points = sensitivity::summarise(&data.sensitivity);
        let svg = sensitivity_figure(&points).map_err(plot_error(file))?;
        out.push(DrawnFigure {
            file,
            title: "Sensitivity of time, P_c and P_s to each parameter",
            // report.md's sensitivity section places and explains this figure.
            caption: String::new(),
            svg,
        });
    }
    let f = &data.figures;
    if !f.trajectories.is_empty() {
        let file = "fig10_trajectories.svg";
        for t in &f.trajectories {
            if t.points_um.is_empty()
                || !all_finite(&t.points_um)
                || !t.cell_diameter_um.is_finite()
                || t.cell_diameter_um <= 0.0
            {
                return Err(bad_data(
                    file,
                    format!("trajectory `{}` is empty or has non-finite values", t.label),
                ));
            }
        }
        let svg = trajectories(&f.trajectories).map_err(plot_error(file))?;
        out.push(DrawnFigure {
            file,
            title: "Fig. 10: pipette trajectories",
            caption: "Fig. 10: pipette tip trajectories relative to the cell top at the start \
                      (projections; grey: the cell at t = 0; ○ start, × end)."
                .into(),
            svg,
        });
    }
    if let Some(g) = &f.gmm {
        let file = "fig6_gmm.svg";
        if g.samples_um.is_empty()
            || g.means_um.is_empty()
            || !all_finite(&g.samples_um)
            || !all_finite(&g.means_um)
            || !g
                .standardisation_std
                .iter()
                .all(|s| s.is_finite() && *s > 0.0)
            || !g.standardisation_mean.iter().all(|m| m.is_finite())
        {
            return Err(bad_data(
                file,
                "GMM figure data is empty, non-finite, or has a standard deviation ≤ 0".into(),
            ));
        }
        let svg = gmm(g).map_err(plot_error(file))?;
        out.push(DrawnFigure {
            file,
            title: "Fig. 6: GMM means over the training data",
            caption: format!(
                "Fig. 6: input data for the GMM ({} samples, grey) and the means of its {} \
                 Gaussians (red), standardised P_i(t) − P_c^top(0).",
                g.samples_um.len(),
                g.means_um.len()
            ),
            svg,
        });
    }
    if let Some(r) = &f.lstm_rollout {
        let file = "fig8_lstm_rollout.svg";
        let n = r.t_s.len();
        if n == 0
            || r.tip_um.len() != n
            || r.roll_x_deg.len() != n
            || !all_finite(&r.tip_um)
            || !r.t_s.iter().chain(&r.roll_x_deg).all(|v| v.is_finite())
        {
            return Err(bad_data(
                file,
                format!(
                    "rollout needs equal, non-zero lengths and finite values (t_s {n}, tip_um {}, \
                     roll_x_deg {})",
                    r.tip_um.len(),
                    r.roll_x_deg.len()
                ),
            ));
        }
        let svg = rollout(r).map_err(plot_error(file))?;
        out.push(DrawnFigure {
            file,
            title: "Fig. 8: the LSTM alone driving the pipette",
            caption: rollout_caption(r),
            svg,
        });
    }
    Ok(out)
}

/// Fig. 8's caption, with what the rollout did: its largest |roll| and when, its final roll (a
/// return stroke with the belly still on the cell rolls it back), its contacts, and
/// whether it meets the training crate's Fig. 8 criterion ([`fig8_criterion_met`]).
fn rollout_caption(r: &Rollout) -> String {
    // Validated non-empty and finite by the caller.
    let (i, roll) = r
        .roll_x_deg
        .iter()
        .enumerate()
        .fold((0, 0.0f64), |(bi, b), (i, v)| {
            if v.abs() > b.abs() { (i, *v) } else { (bi, b) }
        });
    let drive = r.t_s[r.t_s.len() - 1] - r.t_s[0];
    let met = fig8_criterion_met(roll.abs(), r.tip_contacts);
    format!(
        "Fig. 8: pipette manipulation by the LSTM's real-time inference alone, from an expert \
         start at the cell top: tip position and the cell's roll about x. Over {drive:.1} s of \
         driving the cell rolled {roll:+.1}° at most ({:.1} s after the handover) and ended at \
         {:+.1}°, with {} tip-contact and {} belly-contact steps; the training tests' Fig. 8 \
         criterion (at least {FIG8_MIN_ROLL_DEG}° of roll, no tip contact) is {}.",
        r.t_s[i] - r.t_s[0],
        r.roll_x_deg[r.roll_x_deg.len() - 1],
        r.tip_contacts,
        r.belly_contacts,
        if met { "met" } else { "**not met**" }
    )
}

/// (lo, hi) of the values, padded by 5 % of the span (or ±1 when all are equal).
fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 1.0 };
    (lo - pad, hi + pad)
}

fn box_plot(data: &BenchData, metric: Metric, fig: &BoxFigure) -> PlotResult<String> {
    let (title, y_label, scale) = (fig.title, fig.y_label, metric.scale());
    let groups: Vec<Vec<f64>> = samples(data, metric)
        .into_iter()
        .map(|g| g.into_iter().map(|v| v * scale).collect())
        .collect();
    let names: Vec<String> = data
        .conditions
        .iter()
        .map(|c| format!("({})", c.name()))
        .collect();
    let k = groups.len();
    let (lo, hi) = if metric.is_rate() {
        (-2.0, 102.0) // rates: the whole 0–100 % scale, as in the paper's Fig. 11 (ii), (iii)
    } else {
        let (_, hi) = padded_range(groups.iter().flatten().copied());
        (0.0, hi)
    };
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (120 + 130 * k as u32, 420)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, (FONT, 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(-0.5..(k as f64 - 0.5), lo..hi)?;
        let label = |v: &f64| {
            let i = v.round();
            if (v - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < k {
                names[i as usize].clone()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(k.max(2))
            .x_label_formatter(&label)
            .y_desc(y_label)
            .x_desc("condition")
            .draw()?;
        for (i, (values, c)) in groups.iter().zip(&data.conditions).enumerate() {
            let Some(b) = BoxSummary::new(values) else {
                continue;
            };
            let x = i as f64;
            let col = colour(Some(*c));
            let w = 0.28;
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x - w, b.q1), (x + w, b.q3)],
                col.mix(0.25).filled(),
            )))?;
            chart.draw_series(std::iter::once(Rectangle::new(
                [(x - w, b.q1), (x + w, b.q3)],
                col.stroke_width(2),
            )))?;
            let lines = [
                vec![(x - w, b.median), (x + w, b.median)],
                vec![(x, b.q3), (x, b.whisker_high)],
                vec![(x, b.q1), (x, b.whisker_low)],
                vec![(x - w / 2.0, b.whisker_high), (x + w / 2.0, b.whisker_high)],
                vec![(x - w / 2.0, b.whisker_low), (x + w / 2.0, b.whisker_low)],
            ];
            chart.draw_series(
                lines
                    .into_iter()
                    .map(|l| PathElement::new(l, col.stroke_width(2))),
            )?;
            chart.draw_series(
                b.outliers
                    .iter()
                    .map(|&v| Circle::new((x, v), 3, col.stroke_width(1))),
            )?;
            chart.draw_series(std::iter::once(Cross::new(
                (x, b.mean),
                5,
                BLACK.stroke_width(2),
            )))?;
        }
        root.present()?;
    }
    Ok(svg)
}

/// The projections of Fig. 10: (name, horizontal axis, vertical axis).
const PROJECTIONS: [(&str, usize, usize); 3] = [("x–y", 0, 1), ("x–z", 0, 2), ("y–z", 1, 2)];
const AXIS: [&str; 3] = ["x", "y", "z"];

/// Square range (same span on both axes) around all trajectories and cells in a projection.
fn square_range(trajs: &[Trajectory], h: usize, v: usize) -> ((f64, f64), (f64, f64)) {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for t in trajs {
        let r = t.cell_diameter_um / 2.0;
        // The cell at t = 0: centre at −R below the top in z, at the origin in x and y.
        let centre = [0.0, 0.0, -r];
        xs.extend([centre[h] - r, centre[h] + r]);
        ys.extend([centre[v] - r, centre[v] + r]);
        xs.extend(t.points_um.iter().map(|p| p[h]));
        ys.extend(t.points_um.iter().map(|p| p[v]));
    }
    let (x0, x1) = padded_range(xs.into_iter());
    let (y0, y1) = padded_range(ys.into_iter());
    let span = (x1 - x0).max(y1 - y0);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    (
        (cx - span / 2.0, cx + span / 2.0),
        (cy - span / 2.0, cy + span / 2.0),
    )
}

fn trajectories(trajs: &[Trajectory]) -> PlotResult<String> {
    let n = trajs.len();
    let cell = 300u32;
    let mut svg = String::new();
    {
        let root =
            SVGBackend::with_string(&mut svg, (cell * n as u32, cell * 3 + 40)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            "Fig. 10: pipette tip trajectories (µm, relative to the cell top at t = 0)",
            (FONT, 18),
        )?;
        let panels = root.split_evenly((3, n));
        for (row, &(proj, h, v)) in PROJECTIONS.iter().enumerate() {
            let ((x0, x1), (y0, y1)) = square_range(trajs, h, v);
            for (col, t) in trajs.iter().enumerate() {
                let area = &panels[row * n + col];
                trajectory_panel(area, t, proj, h, v, (x0, x1), (y0, y1))?;
            }
        }
        root.present()?;
    }
    Ok(svg)
}

fn trajectory_panel(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    t: &Trajectory,
    proj: &str,
    h: usize,
    v: usize,
    xr: (f64, f64),
    yr: (f64, f64),
) -> PlotResult<()> {
    let mut chart = ChartBuilder::on(area)
        .caption(format!("{} — {proj}", t.label), (FONT, 13))
        .margin(6)
        .x_label_area_size(28)
        .y_label_area_size(40)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    chart
        .configure_mesh()
        .x_labels(4)
        .y_labels(4)
        .x_desc(format!("{} (µm)", AXIS[h]))
        .y_desc(format!("{} (µm)", AXIS[v]))
        .label_style((FONT, 10))
        .draw()?;
    let r = t.cell_diameter_um / 2.0;
    let centre = [0.0, 0.0, -r];
    let outline: Vec<(f64, f64)> = (0..=120)
        .map(|i| {
            let a = i as f64 / 120.0 * std::f64::consts::TAU;
            (centre[h] + r * a.cos(), centre[v] + r * a.sin())
        })
        .collect();
    chart.draw_series(std::iter::once(Polygon::new(
        outline.clone(),
        RGBColor(200, 200, 200).mix(0.35).filled(),
    )))?;
    chart.draw_series(LineSeries::new(outline, RGBColor(150, 150, 150)))?;
    let col = colour(t.condition);
    let pts: Vec<(f64, f64)> = t.points_um.iter().map(|p| (p[h], p[v])).collect();
    chart.draw_series(LineSeries::new(pts.iter().copied(), col.stroke_width(2)))?;
    if let (Some(&first), Some(&last)) = (pts.first(), pts.last()) {
        chart.draw_series(std::iter::once(Circle::new(first, 4, col.stroke_width(2))))?;
        chart.draw_series(std::iter::once(Cross::new(last, 4, col.stroke_width(2))))?;
    }
    Ok(())
}

fn gmm(g: &GmmFigure) -> PlotResult<String> {
    let std = |p: &[f64; 3]| -> [f64; 3] {
        [0, 1, 2].map(|a| (p[a] - g.standardisation_mean[a]) / g.standardisation_std[a])
    };
    let samples: Vec<[f64; 3]> = g.samples_um.iter().map(std).collect();
    let means: Vec<[f64; 3]> = g.means_um.iter().map(std).collect();
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1050, 390)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            "Fig. 6: input data for the GMM and the mean positions of each Gaussian (standardised)",
            (FONT, 17),
        )?;
        let panels = root.split_evenly((1, 3));
        for (area, &(proj, h, v)) in panels.iter().zip(PROJECTIONS.iter()) {
            let (x0, x1) = padded_range(samples.iter().chain(&means).map(|p| p[h]));
            let (y0, y1) = padded_range(samples.iter().chain(&means).map(|p| p[v]));
            let mut chart = ChartBuilder::on(area)
                .caption(proj, (FONT, 14))
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(40)
                .build_cartesian_2d(x0..x1, y0..y1)?;
            chart
                .configure_mesh()
                .x_desc(format!("{} (standardised)", AXIS[h]))
                .y_desc(format!("{} (standardised)", AXIS[v]))
                .label_style((FONT, 10))
                .draw()?;
            chart.draw_series(
                samples
                    .iter()
                    .map(|p| Circle::new((p[h], p[v]), 1, RGBColor(120, 120, 120).filled())),
            )?;
            chart.draw_series(
                means
                    .iter()
                    .map(|p| Circle::new((p[h], p[v]), 5, RGBColor(213, 94, 0).filled())),
            )?;
        }
        root.present()?;
    }
    Ok(svg)
}

fn rollout(r: &Rollout) -> PlotResult<String> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (760, 560)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            "Fig. 8: pipette manipulation by the LSTM's real-time inference alone",
            (FONT, 17),
        )?;
        let (top, bottom) = root.split_vertically(290);
        let (t0, t1) = padded_range(r.t_s.iter().copied());
        let (t0, t1) = (t0.max(0.0), t1);
        let (lo, hi) = padded_range(r.tip_um.iter().flatten().copied());
        let mut chart = ChartBuilder::on(&top)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(56)
            .build_cartesian_2d(t0..t1, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc("tip − P_c^top(0) (µm)")
            .draw()?;
        let axis_colours = [
            RGBColor(213, 94, 0),
            RGBColor(0, 114, 178),
            RGBColor(0, 158, 115),
        ];
        for (a, col) in axis_colours.iter().enumerate() {
            let col = *col;
            chart
                .draw_series(LineSeries::new(
                    r.t_s.iter().zip(&r.tip_um).map(|(&t, p)| (t, p[a])),
                    col.stroke_width(2),
                ))?
                .label(AXIS[a])
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], col.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((FONT, 12))
            .draw()?;
        let (lo, hi) = padded_range(r.roll_x_deg.iter().copied().chain([0.0]));
        let mut chart = ChartBuilder::on(&bottom)
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(56)
            .build_cartesian_2d(t0..t1, lo..hi)?;
        chart
            .configure_mesh()
            .x_desc("t (s)")
            .y_desc("cell roll about x (°)")
            .draw()?;
        chart.draw_series(LineSeries::new(
            r.t_s.iter().copied().zip(r.roll_x_deg.iter().copied()),
            BLACK.stroke_width(2),
        ))?;
        root.present()?;
    }
    Ok(svg)
}

/// `fig_sensitivity.svg`: a grid of panels, parameters × the paper's metrics.
fn sensitivity_figure(points: &[SensitivityPoint]) -> PlotResult<String> {
    let groups = by_parameter(points);
    let (rows, cols) = (groups.len(), Metric::PAPER.len());
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (330 * cols as u32, 250 * rows as u32 + 40))
            .into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            "Sensitivity of the verdicts: one parameter at a time",
            (FONT, 18),
        )?;
        let panels = root.split_evenly((rows, cols));
        for (r, (name, list)) in groups.iter().enumerate() {
            for (k, metric) in Metric::PAPER.into_iter().enumerate() {
                sensitivity_panel(&panels[r * cols + k], name, list, metric)?;
            }
        }
        root.present()?;
    }
    Ok(svg)
}

fn sensitivity_panel(
    area: &DrawingArea<SVGBackend<'_>, plotters::coord::Shift>,
    name: &str,
    list: &[&SensitivityPoint],
    metric: Metric,
) -> PlotResult<()> {
    let scale = metric.scale();
    let xs = list.iter().map(|p| p.value);
    let (x0, x1) = padded_range(xs);
    let (y0, y1) = if metric.is_rate() {
        (-2.0, 105.0)
    } else {
        let values = list
            .iter()
            .flat_map(|p| p.conditions.values().filter_map(|m| m.get(&metric)))
            .map(|v| v * scale);
        let (_, hi) = padded_range(values.chain([0.0]));
        (0.0, hi * 1.08)
    };
    let unit = list.first().map_or("", |p| p.unit.as_str());
    let mut chart = ChartBuilder::on(area)
        .caption(format!("{name}: {}", metric.short()), (FONT, 13))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(44)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_labels(5)
        .y_labels(5)
        .x_desc(if unit.is_empty() {
            name.to_string()
        } else {
            format!("{name} ({unit})")
        })
        .y_desc(format!("{} ({})", metric.short(), metric.unit()))
        .label_style((FONT, 10))
        .draw()?;
    if let Some(d) = list.iter().find(|p| p.is_default) {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(d.value, y0), (d.value, y1)],
            RGBColor(170, 170, 170).stroke_width(2),
        )))?;
    }
    for c in Condition::ALL {
        let pts: Vec<(f64, f64)> = list
            .iter()
            .filter_map(|p| Some((p.value, p.conditions.get(c.name())?.get(&metric)? * scale)))
            .collect();
        if pts.is_empty() {
            continue;
        }
        let col = colour(Some(c));
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), col.stroke_width(2)))?
            .label(format!("({c})"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], col.stroke_width(2)));
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, col.filled())))?;
    }
    let top = y1 - 0.04 * (y1 - y0);
    chart.draw_series(
        list.iter()
            .filter(|p| {
                p.paper_ordering.get(&metric) == Some(&true)
                    && p.ordering_resolved.get(&metric) == Some(&true)
            })
            .map(|p| TriangleMarker::new((p.value, top), 5, BLACK.filled())),
    )?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 10))
        .draw()?;
    Ok(())
}
