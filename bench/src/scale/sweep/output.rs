//! A sweep's folder: `sweep.json` (every point with its objectives; the history a next TPE round
//! starts from), `sweep.csv` (one row a point), `pareto.json` (the non-dominated points and those
//! that dominate the paper's parameters, with the differences), `fig_pareto.svg` (collision rate
//! against task time, colour by success rate, the paper point marked) and `sweep.md`.
//!
//! Dominance is on the three means: a point dominates another when its collision rate and task
//! time are no higher and its success rate no lower, one of them strictly. Whether a difference
//! is larger than the noise is read from the intervals: sweep.md says when the dominating
//! point's interval and the paper point's are disjoint.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::OpenOptions;
use std::io::Write as _;
use std::path::{Path, PathBuf};

#[cfg(feature = "figures")]
use plotters::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Evaluated, OBJECTIVES, Sweep};
use microassist_report::{Metric, WrittenFile};

/// `format` of sweep.json.
pub const SWEEP_FORMAT: &str = "microassist-sweep";
/// Version of sweep.json's layout.
pub const SWEEP_VERSION: u32 = 1;

/// `sweep.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepJson {
    /// [`SWEEP_FORMAT`].
    pub format: String,
    /// [`SWEEP_VERSION`].
    pub format_version: u32,
    /// The sweep's name.
    pub name: String,
    /// SHA-256 of the sweep file.
    pub sweep_sha256: String,
    /// SHA-256 of the scenario.
    pub scenario_sha256: String,
    /// The condition the objectives are measured in.
    pub condition: String,
    /// The swept parameters, in the order of each point's values.
    pub parameters: Vec<String>,
    /// Rounds evaluated so far.
    pub rounds_done: u32,
    /// Every point, in index order.
    pub points: Vec<Evaluated>,
}

/// A point of the front or one that dominates the paper's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrontPoint {
    /// Point index.
    pub point: usize,
    /// Parameter → value.
    pub parameters: BTreeMap<String, f64>,
    /// Metric → mean.
    pub means: BTreeMap<Metric, f64>,
    /// Whether it dominates the paper's point.
    pub dominates_paper: bool,
    /// Metric → mean minus the paper point's mean.
    pub minus_paper: BTreeMap<Metric, f64>,
    /// Metrics whose 95 % interval is disjoint from the paper point's.
    pub beyond_interval: Vec<Metric>,
}

/// `pareto.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParetoJson {
    /// Objectives and their direction (`min`/`max`).
    pub objectives: BTreeMap<Metric, String>,
    /// The paper point (index 0).
    pub paper: FrontPoint,
    /// The non-dominated points, by task time.
    pub front: Vec<FrontPoint>,
    /// Parameter → metric → Spearman rank correlation over all points (how strongly the
    /// objective moves with the parameter inside the swept range).
    pub spearman: BTreeMap<String, BTreeMap<Metric, f64>>,
}

fn mean(e: &Evaluated, m: Metric) -> f64 {
    e.metrics.get(&m).map_or(f64::NAN, |s| s.mean)
}

/// Whether `a` dominates `b` on the three means.
pub fn dominates(a: &Evaluated, b: &Evaluated) -> bool {
    let mut strict = false;
    for m in OBJECTIVES {
        let (x, y) = (mean(a, m), mean(b, m));
        let better = if m.lower_is_better() { x < y } else { x > y };
        let worse = if m.lower_is_better() { x > y } else { x < y };
        if worse || x.is_nan() || y.is_nan() {
            return false;
        }
        strict |= better;
    }
    strict
}

/// The non-dominated points, by task time.
pub fn front(points: &[Evaluated]) -> Vec<&Evaluated> {
    let mut f: Vec<&Evaluated> = points
        .iter()
        .filter(|p| !points.iter().any(|q| dominates(q, p)))
        .collect();
    f.sort_by(|a, b| mean(a, Metric::CompletionTime).total_cmp(&mean(b, Metric::CompletionTime)));
    f
}

fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        for &k in &idx[i..=j] {
            r[k] = (i + j) as f64 / 2.0;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation (ties averaged); NaN when either side is constant.
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    let (rx, ry) = (ranks(x), ranks(y));
    let n = rx.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in rx.iter().zip(&ry) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
        syy += (b - my) * (b - my);
    }
    sxy / (sxx * syy).sqrt()
}

fn front_point(sweep: &Sweep, e: &Evaluated, paper: &Evaluated) -> FrontPoint {
    let disjoint = |m: Metric| match (e.metrics.get(&m), paper.metrics.get(&m)) {
        (Some(a), Some(b)) => a.ci95.high < b.ci95.low || a.ci95.low > b.ci95.high,
        _ => false,
    };
    FrontPoint {
        point: e.point.index,
        parameters: sweep
            .parameters
            .iter()
            .zip(&e.point.values)
            .map(|(p, v)| (p.key.clone(), *v))
            .collect(),
        means: OBJECTIVES.iter().map(|&m| (m, mean(e, m))).collect(),
        dominates_paper: dominates(e, paper),
        minus_paper: OBJECTIVES
            .iter()
            .map(|&m| (m, mean(e, m) - mean(paper, m)))
            .collect(),
        beyond_interval: OBJECTIVES.into_iter().filter(|&m| disjoint(m)).collect(),
    }
}

/// The Pareto summary of `points` (index 0 must be the paper point).
pub fn pareto(sweep: &Sweep, points: &[Evaluated]) -> Option<ParetoJson> {
    let paper = points.iter().find(|p| p.point.index == 0)?;
    let spearman = sweep
        .parameters
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let x: Vec<f64> = points.iter().map(|e| e.point.values[k]).collect();
            let by_metric = OBJECTIVES
                .iter()
                .map(|&m| {
                    let y: Vec<f64> = points.iter().map(|e| mean(e, m)).collect();
                    (m, spearman(&x, &y))
                })
                .collect();
            (p.key.clone(), by_metric)
        })
        .collect();
    Some(ParetoJson {
        objectives: OBJECTIVES
            .iter()
            .map(|&m| {
                let d = if m.lower_is_better() { "min" } else { "max" };
                (m, d.to_string())
            })
            .collect(),
        paper: front_point(sweep, paper, paper),
        front: front(points)
            .into_iter()
            .map(|e| front_point(sweep, e, paper))
            .collect(),
        spearman,
    })
}

/// `sweep.csv`: one row a point: its values, runs, each objective's mean and interval, the
/// weighted objective, whether it is on the front and whether it dominates the paper's point.
pub fn csv(sweep: &Sweep, points: &[Evaluated]) -> String {
    let paper = points.iter().find(|p| p.point.index == 0);
    let fr: Vec<usize> = front(points).iter().map(|e| e.point.index).collect();
    let mut s = String::from("point,round");
    for p in &sweep.parameters {
        s.push(',');
        s.push_str(&p.key);
    }
    s.push_str(",runs");
    for m in OBJECTIVES {
        let _ = write!(s, ",{k},{k}_low,{k}_high", k = m.key());
    }
    s.push_str(",objective,pareto,dominates_paper\n");
    for e in points {
        let _ = write!(s, "{},{}", e.point.index, e.point.round);
        for v in &e.point.values {
            let _ = write!(s, ",{v}");
        }
        let _ = write!(s, ",{}", e.runs);
        for m in OBJECTIVES {
            match e.metrics.get(&m) {
                Some(x) => {
                    let _ = write!(s, ",{},{},{}", x.mean, x.ci95.low, x.ci95.high);
                }
                None => s.push_str(",,,"),
            }
        }
        let dom = paper.is_some_and(|p| dominates(e, p));
        let _ = writeln!(
            s,
            ",{},{},{}",
            e.objective,
            fr.contains(&e.point.index),
            dom
        );
    }
    s
}

fn fmt_metric(m: Metric, v: f64) -> String {
    if m.is_rate() {
        format!("{:.1} %", 100.0 * v)
    } else {
        format!("{v:.1} s")
    }
}

fn fmt_delta(m: Metric, v: f64) -> String {
    if m.is_rate() {
        format!("{:+.1} pp", 100.0 * v)
    } else {
        format!("{v:+.1} s")
    }
}

/// `sweep.md`.
pub fn markdown(sweep: &Sweep, points: &[Evaluated], p: &ParetoJson) -> String {
    let mut s = String::new();
    md_header(&mut s, sweep, points);
    md_dominating(&mut s, points, p);
    md_front(&mut s, points, p);
    s
}

/// The sweep's setup and its parameters.
fn md_header(s: &mut String, sweep: &Sweep, points: &[Evaluated]) {
    let runs: usize = points.iter().map(|e| e.runs).sum();
    let _ = writeln!(s, "# Sweep {}\n", sweep.spec.name);
    let _ = writeln!(
        s,
        "Scenario `{}` (SHA-256 `{}`), condition ({}), {} operators; search `{}` with seed {}, \
         {} points (point 0: the scenario's own parameters), {} runs in all. Objectives: \
         collision rate and task completion time (lower is better), success rate (higher is \
         better), each the mean over operators (then model sets) as `report.json` computes it, \
         with its 95 % interval.\n",
        sweep.scenario.origin(),
        sweep.scenario.sha256(),
        sweep.conditions[0],
        sweep.scenario.spec.operators.len(),
        match sweep.spec.search.method {
            super::Method::Grid => "grid",
            super::Method::Random => "random",
            super::Method::Tpe => "tpe",
        },
        sweep.spec.seed,
        points.len(),
        runs
    );
    let _ = writeln!(s, "Swept parameters:\n");
    for q in &sweep.parameters {
        let _ = writeln!(
            s,
            "- `{}`: {} – {}{} (the paper point: {})",
            q.key,
            q.range.low,
            q.range.high,
            if q.range.log { ", log scale" } else { "" },
            match q.target {
                super::Target::Assist(_) => format!("{}", q.base),
                super::Target::Task(_) => format!(
                    "each operator's own draw; listed as the population's centre {}",
                    q.base
                ),
            }
        );
    }
}

/// The paper point and the points that dominate it, with the differences.
fn md_dominating(s: &mut String, points: &[Evaluated], p: &ParetoJson) {
    let paper = &p.paper;
    let _ = writeln!(
        s,
        "\nThe paper point: collision rate {}, task time {}, success rate {}.\n",
        fmt_metric(Metric::CollisionRate, paper.means[&Metric::CollisionRate]),
        fmt_metric(Metric::CompletionTime, paper.means[&Metric::CompletionTime]),
        fmt_metric(Metric::SuccessRate, paper.means[&Metric::SuccessRate]),
    );
    let dominating: Vec<&FrontPoint> = p.front.iter().filter(|f| f.dominates_paper).collect();
    let all_dominating = points
        .iter()
        .filter(|e| {
            points
                .iter()
                .find(|q| q.point.index == 0)
                .is_some_and(|q| dominates(e, q))
        })
        .count();
    if all_dominating == 0 {
        let _ = writeln!(
            s,
            "**No point dominates the paper's parameters** (none is at least as good in all \
             three objectives and better in one).\n"
        );
    } else {
        let _ = writeln!(
            s,
            "**{all_dominating} point(s) dominate the paper's parameters**, {} of them on the \
             Pareto front:\n",
            dominating.len()
        );
        let _ = writeln!(
            s,
            "| point | parameters | collision rate | task time | success rate | beyond the 95 % intervals |\n|---|---|---|---|---|---|"
        );
        for f in &dominating {
            let params: Vec<String> = f
                .parameters
                .iter()
                .map(|(k, v)| format!("{k} = {v:.3}"))
                .collect();
            let cell = |m: Metric| {
                format!(
                    "{} ({})",
                    fmt_metric(m, f.means[&m]),
                    fmt_delta(m, f.minus_paper[&m])
                )
            };
            let beyond: Vec<&str> = f.beyond_interval.iter().map(|m| m.key()).collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} |",
                f.point,
                params.join(", "),
                cell(Metric::CollisionRate),
                cell(Metric::CompletionTime),
                cell(Metric::SuccessRate),
                if beyond.is_empty() {
                    "none: within the noise".to_string()
                } else {
                    beyond.join(", ")
                }
            );
        }
        s.push('\n');
    }
}

/// The front and the parameters' rank correlations.
fn md_front(s: &mut String, points: &[Evaluated], p: &ParetoJson) {
    let _ = writeln!(
        s,
        "## Pareto front ({} points)\n\n| point | parameters | collision rate | task time | success rate |\n|---|---|---|---|---|",
        p.front.len()
    );
    for f in &p.front {
        let params: Vec<String> = f
            .parameters
            .iter()
            .map(|(k, v)| format!("{k} = {v:.3}"))
            .collect();
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            f.point,
            params.join(", "),
            fmt_metric(Metric::CollisionRate, f.means[&Metric::CollisionRate]),
            fmt_metric(Metric::CompletionTime, f.means[&Metric::CompletionTime]),
            fmt_metric(Metric::SuccessRate, f.means[&Metric::SuccessRate]),
        );
    }
    let _ = writeln!(
        s,
        "\n## Sensitivity\n\nSpearman rank correlation of each parameter with each objective over \
         all {} points (±1: the objective moves monotonically with the parameter in the swept \
         range; near 0: no monotone effect).\n\n| parameter | collision rate | task time | success rate |\n|---|---:|---:|---:|",
        points.len()
    );
    for (k, by) in &p.spearman {
        let _ = writeln!(
            s,
            "| `{k}` | {:+.2} | {:+.2} | {:+.2} |",
            by[&Metric::CollisionRate],
            by[&Metric::CompletionTime],
            by[&Metric::SuccessRate]
        );
    }
    if !cfg!(feature = "figures") {
        let _ = writeln!(
            s,
            "\nThe Pareto figure was not drawn (this build has no `figures` feature). Every \
             point is in `sweep.csv`."
        );
        return;
    }
    let _ = writeln!(
        s,
        "\n![Pareto figure](fig_pareto.svg)\n\nCollision rate against task time, one dot a point, \
         its colour the success rate (dark blue 0 % → yellow 100 %); ringed: the Pareto front; \
         the red cross: the paper's parameters. Every point is in `sweep.csv`."
    );
}

/// Success rate → colour, from dark blue (0) to yellow (1) through teal (viridis' ends and
/// middle).
#[cfg(feature = "figures")]
fn shade(v: f64) -> RGBColor {
    let stops = [
        (68.0, 1.0, 84.0),
        (33.0, 145.0, 140.0),
        (253.0, 231.0, 37.0),
    ];
    let t = v.clamp(0.0, 1.0) * 2.0;
    let (a, b, u) = if t < 1.0 {
        (stops[0], stops[1], t)
    } else {
        (stops[1], stops[2], t - 1.0)
    };
    let mix = |x: f64, y: f64| (x + u * (y - x)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// `fig_pareto.svg`.
#[cfg(feature = "figures")]
pub fn figure(points: &[Evaluated]) -> Result<String, Box<dyn std::error::Error>> {
    let xy: Vec<(f64, f64, f64, usize)> = points
        .iter()
        .map(|e| {
            (
                mean(e, Metric::CompletionTime),
                100.0 * mean(e, Metric::CollisionRate),
                mean(e, Metric::SuccessRate),
                e.point.index,
            )
        })
        .filter(|(x, y, _, _)| x.is_finite() && y.is_finite())
        .collect();
    let fr: Vec<usize> = front(points).iter().map(|e| e.point.index).collect();
    let range = |v: Vec<f64>| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let pad = if hi > lo { 0.08 * (hi - lo) } else { 1.0 };
        (lo - pad, hi + pad)
    };
    let (x0, x1) = range(xy.iter().map(|p| p.0).collect());
    let (y0, y1) = range(xy.iter().map(|p| p.1).collect());
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (720, 520)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Sweep: collision rate vs task time (colour: success rate)",
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .x_desc("task completion time (s)")
            .y_desc("pipette–cell collision rate (%)")
            .draw()?;
        chart.draw_series(
            xy.iter()
                .map(|&(x, y, s, _)| Circle::new((x, y), 5, shade(s).filled())),
        )?;
        chart.draw_series(
            xy.iter()
                .filter(|p| fr.contains(&p.3))
                .map(|&(x, y, _, _)| Circle::new((x, y), 8, BLACK.stroke_width(1))),
        )?;
        if let Some(&(x, y, _, _)) = xy.iter().find(|p| p.3 == 0) {
            chart.draw_series(std::iter::once(Cross::new((x, y), 9, RED.stroke_width(3))))?;
            chart.draw_series(std::iter::once(Text::new(
                "paper",
                (x, y),
                ("sans-serif", 14).into_font().color(&RED),
            )))?;
        }
        root.present()?;
    }
    Ok(svg)
}

/// Writes the sweep's folder (must not exist or be empty).
pub fn write_sweep(
    out: &Path,
    sweep: &Sweep,
    points: &[Evaluated],
    rounds_done: u32,
) -> Result<Vec<WrittenFile>, std::io::Error> {
    let p = pareto(sweep, points)
        .ok_or_else(|| std::io::Error::other("the sweep has no paper point (point 0)"))?;
    let json = SweepJson {
        format: SWEEP_FORMAT.into(),
        format_version: SWEEP_VERSION,
        name: sweep.spec.name.clone(),
        sweep_sha256: crate::scale::sha256_hex(&sweep.source),
        scenario_sha256: sweep.scenario.sha256(),
        condition: sweep.conditions[0].name().to_string(),
        parameters: sweep.parameters.iter().map(|q| q.key.clone()).collect(),
        rounds_done,
        points: points.to_vec(),
    };
    #[cfg(feature = "figures")]
    let fig =
        Some(figure(points).map_err(|e| std::io::Error::other(format!("fig_pareto.svg: {e}")))?);
    #[cfg(not(feature = "figures"))]
    let fig: Option<String> = None;
    let assistance = assistance_files(sweep, points, &p)?;
    let mut files: Vec<(String, String, String)> = vec![
        (
            "sweep.json",
            serde_json::to_string_pretty(&json).map_err(std::io::Error::other)? + "\n",
            "every point and its objectives (the history a next round starts from)",
        ),
        ("sweep.csv", csv(sweep, points), "one row a point"),
        (
            "pareto.json",
            serde_json::to_string_pretty(&p).map_err(std::io::Error::other)? + "\n",
            "the Pareto front, the paper point, the parameters' rank correlations",
        ),
        (
            "sweep.md",
            markdown(sweep, points, &p),
            "what dominates the paper's parameters",
        ),
    ]
    .into_iter()
    .map(|(n, t, w)| (n.to_string(), t, w.to_string()))
    .collect();
    if let Some(fig) = fig {
        files.insert(
            3,
            (
                "fig_pareto.svg".into(),
                fig,
                "collision rate vs task time".into(),
            ),
        );
    }
    files.extend(assistance);
    if microassist_core::output::is_occupied(out)? {
        return Err(std::io::Error::other(microassist_core::output::refusal(
            out,
        )));
    }
    std::fs::create_dir_all(out.join(ASSISTANCE_DIR))?;
    let mut written = Vec::new();
    for (name, text, what) in files {
        let path: PathBuf = out.join(name);
        let mut f = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)?;
        f.write_all(text.as_bytes())?;
        written.push(WrittenFile { path, what });
    }
    Ok(written)
}

/// The folder of a sweep's output that holds one assistance file per Pareto point.
pub const ASSISTANCE_DIR: &str = "assistance";

/// The file of the point with the lowest weighted objective.
pub const BEST_ASSISTANCE_FILE: &str = "assistance-best.toml";

/// The deployable assistance files ([`crate::scenario::assistance_toml`]) of the best point
/// (lowest weighted objective) and of every Pareto point (`assistance/point-N.toml`): what
/// `microassist run --assistance`, the Python envs' `assistance=` and a scenario's
/// `[assistance]` table take, each naming its point, the sweep and the scenario by hash.
fn assistance_files(
    sweep: &Sweep,
    points: &[Evaluated],
    p: &ParetoJson,
) -> Result<Vec<(String, String, String)>, std::io::Error> {
    let text = |e: &Evaluated, what: &str| -> Result<String, std::io::Error> {
        let params = sweep
            .assist_params(&e.point.values)
            .map_err(std::io::Error::other)?;
        let mut header = format!(
            "{what}: point {} of sweep `{}` (sweep file sha256 {}, scenario sha256 {}), \
             condition {}; objective {:.6}.\nmicroassist run --assistance FILE; Python: \
             gymnasium.make(..., assistance=\"FILE\").",
            e.point.index,
            sweep.spec.name,
            crate::scale::sha256_hex(&sweep.source),
            sweep.scenario.sha256(),
            sweep.conditions[0].name(),
            e.objective,
        );
        let other: Vec<String> = sweep
            .parameters
            .iter()
            .zip(&e.point.values)
            .filter(|(q, _)| !matches!(q.target, super::Target::Assist(_)))
            .map(|(q, v)| format!("{} = {v}", q.key))
            .collect();
        if !other.is_empty() {
            header.push_str(&format!(
                "\nThe point also set {} (the simulated operator, not the rig): not in this file.",
                other.join(", ")
            ));
        }
        Ok(crate::scenario::assistance_toml(&params, &header))
    };
    let mut files = Vec::new();
    if let Some(best) = points
        .iter()
        .filter(|e| e.objective.is_finite())
        .min_by(|a, b| a.objective.total_cmp(&b.objective))
    {
        files.push((
            BEST_ASSISTANCE_FILE.to_string(),
            text(best, "the best point (lowest weighted objective)")?,
            format!(
                "the best point's assistance parameters (point {}): `microassist run \
                 --assistance`",
                best.point.index
            ),
        ));
    }
    for f in &p.front {
        let Some(e) = points.iter().find(|e| e.point.index == f.point) else {
            continue;
        };
        files.push((
            format!("{ASSISTANCE_DIR}/point-{}.toml", f.point),
            text(e, "a Pareto point")?,
            format!("Pareto point {}'s assistance parameters", f.point),
        ));
    }
    Ok(files)
}

/// Why a sweep folder's `sweep.json` cannot be continued from; each variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum SweepJsonError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not valid JSON of a sweep.
    #[error("{}: {source}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The JSON error.
        source: serde_json::Error,
    },
    /// Another format or version.
    #[error("{}: not a sweep.json of version {SWEEP_VERSION}", path.display())]
    Version {
        /// The file.
        path: PathBuf,
    },
}

/// Reads a sweep folder's `sweep.json` (a history to continue from).
pub fn read_sweep_json(dir: &Path) -> Result<SweepJson, SweepJsonError> {
    let path = dir.join("sweep.json");
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(source) => return Err(SweepJsonError::Read { path, source }),
    };
    let json: SweepJson = match serde_json::from_str(&text) {
        Ok(json) => json,
        Err(source) => return Err(SweepJsonError::Parse { path, source }),
    };
    if json.format != SWEEP_FORMAT || json.format_version != SWEEP_VERSION {
        return Err(SweepJsonError::Version { path });
    }
    Ok(json)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scale::sweep::Point;
    use microassist_report::{Interval, MetricSummary};

    fn point(index: usize, collision: f64, time: f64, success: f64) -> Evaluated {
        let s = |mean: f64| MetricSummary {
            mean,
            ci95: Interval {
                low: mean,
                high: mean,
            },
            median: mean,
            per_operator: BTreeMap::new(),
            per_seed: BTreeMap::new(),
        };
        Evaluated {
            point: Point {
                index,
                round: 0,
                values: vec![index as f64],
            },
            runs: 1,
            metrics: BTreeMap::from([
                (Metric::CollisionRate, s(collision)),
                (Metric::CompletionTime, s(time)),
                (Metric::SuccessRate, s(success)),
            ]),
            objective: 0.0,
        }
    }

    #[test]
    fn dominance_needs_no_worse_objective_and_one_better() {
        let paper = point(0, 0.2, 30.0, 0.5);
        assert!(dominates(&point(1, 0.1, 30.0, 0.5), &paper));
        assert!(dominates(&point(2, 0.2, 30.0, 0.6), &paper));
        assert!(!dominates(&point(3, 0.2, 30.0, 0.5), &paper), "equal");
        assert!(!dominates(&point(4, 0.1, 31.0, 0.9), &paper), "slower");
        let pts = vec![paper, point(1, 0.1, 30.0, 0.5), point(5, 0.3, 10.0, 0.4)];
        let f: Vec<usize> = front(&pts).iter().map(|e| e.point.index).collect();
        assert_eq!(f, vec![5, 1]);
    }

    #[test]
    fn spearman_of_monotone_and_reversed_and_tied_data() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert!((spearman(&x, &[10.0, 20.0, 30.0, 40.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&x, &[4.0, 3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        // Ties averaged: ranks of y are 0.5, 0.5, 2, 3; r = 0.9486832980505138 (scipy).
        assert!((spearman(&x, &[1.0, 1.0, 2.0, 3.0]) - 0.948_683_298_050_513_8).abs() < 1e-12);
    }
}
