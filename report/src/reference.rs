//! "The controller alone" (reference operators: the ideal follower and the expert with the
//! assistance on, per condition and start height) and the novices' results per start height,
//! with the collisions per phase: their `report.json` keys (`controller_alone`, `per_start`) and
//! their `report.md` sections.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use microassist_envs::{Condition, Reference, TaskMetrics};

use super::{BenchData, TaskRecord};
use crate::interval::{Interval, crossed_bootstrap, grand_mean, rng_for as interval_rng};

/// One run of a reference operator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReferenceRecord {
    /// `ideal_follower` or `expert`.
    pub reference: String,
    /// The condition it ran under.
    pub condition: Condition,
    /// Tip start height relative to the cell top, µm.
    pub initial_height_um: f64,
    /// Episode seed.
    pub seed: u64,
    /// The model set's training seed (`None` for (a)).
    pub training_seed: Option<u64>,
    /// What envs measured.
    pub metrics: TaskMetrics,
}

/// The reference runs of a bench (`BenchData::controller_alone`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ControllerAlone {
    /// Runs of each reference per condition, start height and model set.
    pub repetitions: u32,
    /// The ideal follower's top speed, µm/s.
    pub follower_top_speed_um_s: f64,
    /// The ideal follower's first-order lag, s.
    pub follower_lag_s: f64,
    /// The margin around the cell outline of the crossing share, µm.
    pub crossing_margin_um: f64,
    /// Every run.
    pub records: Vec<ReferenceRecord>,
}

/// One cell of the controller-alone or per-start tables: means over the runs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StartSummary {
    /// Runs averaged (tasks × model sets).
    pub runs: usize,
    /// Mean P_c.
    pub collision_rate: f64,
    /// Mean P_s.
    pub success_rate: f64,
    /// Mean completion time, s (the time limit for a task not completed).
    pub completion_time_s: f64,
    /// Share of runs completed.
    pub completed_share: f64,
    /// Mean share of assisted ticks whose tip → `P_A` segment crossed the cell outline + margin.
    pub crossing_share: f64,
    /// Mean out-of-distribution ticks per run.
    pub out_of_distribution_ticks: f64,
    /// Collisions (summed over the runs) by the phase of their first contact: `pause`,
    /// `approach`, `stroke`, `retract` (none without a scripted operator).
    pub collisions_by_phase: BTreeMap<String, u64>,
    /// Collisions summed over the runs.
    pub collisions: u64,
    /// 95 % intervals of `collision_rate`, `success_rate` and `completion_time_s` (keys as
    /// named): the crossed bootstrap of `interval` over the operators × model sets whose runs
    /// started here (the reference operators: one operator, so over the model sets), each cell
    /// an operator's mean over its runs against one set. Where an interval is given, its
    /// metric's mean above is the mean over those cells (operator means, as in the paper's
    /// tables), not over the runs. Absent where fewer than two cells ran.
    #[serde(default)]
    pub intervals: BTreeMap<String, Interval>,
}

/// Reads one metric of a run.
type MetricReader = fn(&TaskMetrics) -> f64;

impl StartSummary {
    /// Sets P_c, P_s and time to their grid means and records their intervals (the grid of
    /// [`start_intervals`]), so that each mean is the one its interval is about.
    fn set_intervals(&mut self, by_metric: BTreeMap<String, (f64, Interval)>) {
        for (name, (mean, interval)) in by_metric {
            match name.as_str() {
                "collision_rate" => self.collision_rate = mean,
                "success_rate" => self.success_rate = mean,
                "completion_time_s" => self.completion_time_s = mean,
                _ => continue,
            }
            self.intervals.insert(name, interval);
        }
    }
}

/// The metrics a start's intervals are given for, with their `TaskMetrics` reader.
const INTERVAL_METRICS: [(&str, MetricReader); 3] = [
    ("collision_rate", |m| m.collision_rate),
    ("success_rate", |m| m.success_rate),
    ("completion_time_s", |m| m.completion_time_s),
];

/// One run for a start's intervals: (operator, model set's training seed, metrics).
type IntervalRun<'a> = (&'a str, Option<u64>, &'a TaskMetrics);

/// The crossed-bootstrap intervals of a start's runs (`StartSummary::intervals`), resampled on
/// the stream `stream/metric`. The grid is every operator × every training seed the runs name;
/// an operator without runs against every seed is left out (a random height draw can give an
/// operator no task from a start).
fn start_intervals(runs: &[IntervalRun<'_>], stream: &str) -> BTreeMap<String, (f64, Interval)> {
    let mut operators: Vec<&str> = runs.iter().map(|r| r.0).collect();
    operators.sort_unstable();
    operators.dedup();
    let mut seeds: Vec<Option<u64>> = runs.iter().map(|r| r.1).collect();
    seeds.sort_unstable();
    seeds.dedup();
    let mut out = BTreeMap::new();
    for (name, read) in INTERVAL_METRICS {
        let cells: Vec<Vec<f64>> = operators
            .iter()
            .filter_map(|&o| {
                seeds
                    .iter()
                    .map(|&s| {
                        let v: Vec<f64> = runs
                            .iter()
                            .filter(|r| r.0 == o && r.1 == s)
                            .map(|r| read(r.2))
                            .collect();
                        crate::stats::mean(&v)
                    })
                    .collect::<Option<Vec<f64>>>()
            })
            .collect();
        if cells.len() * seeds.len() < 2 {
            continue;
        }
        if let (Some(m), Some(i)) = (
            grand_mean(&cells),
            crossed_bootstrap(&cells, &mut interval_rng(&format!("{stream}/{name}"))),
        ) {
            out.insert(name.to_string(), (m, i));
        }
    }
    out
}

impl StartSummary {
    fn of<'a>(metrics: impl Iterator<Item = &'a TaskMetrics>) -> Self {
        let mut s = Self::default();
        let mut phase = [0u64; 4];
        for m in metrics {
            s.runs += 1;
            s.collision_rate += m.collision_rate;
            s.success_rate += m.success_rate;
            s.completion_time_s += m.completion_time_s;
            s.completed_share += f64::from(u8::from(m.completed));
            s.crossing_share += m.crossing_share;
            s.out_of_distribution_ticks += f64::from(m.out_of_distribution_ticks);
            s.collisions += u64::from(m.collisions);
            for (p, v) in phase.iter_mut().zip([
                m.collisions_in_pause,
                m.collisions_in_approach,
                m.collisions_in_stroke,
                m.collisions_in_retract,
            ]) {
                *p += u64::from(v);
            }
        }
        if s.runs > 0 {
            let n = s.runs as f64;
            for v in [
                &mut s.collision_rate,
                &mut s.success_rate,
                &mut s.completion_time_s,
                &mut s.completed_share,
                &mut s.crossing_share,
                &mut s.out_of_distribution_ticks,
            ] {
                *v /= n;
            }
        }
        s.collisions_by_phase = ["pause", "approach", "stroke", "retract"]
            .into_iter()
            .map(String::from)
            .zip(phase)
            .collect();
        s
    }
}

/// `controller_alone` in `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControllerAloneJson {
    /// What the numbers are, in words.
    pub method: String,
    /// Runs of each reference per condition, start height and model set.
    pub repetitions: u32,
    /// The ideal follower's top speed, µm/s.
    pub follower_top_speed_um_s: f64,
    /// The ideal follower's first-order lag, s.
    pub follower_lag_s: f64,
    /// The crossing share's margin around the cell outline, µm.
    pub crossing_margin_um: f64,
    /// Reference → condition → start height (µm, as written) → summary; `null` where the
    /// reference does not apply (the ideal follower under (a): nothing to follow).
    pub results: BTreeMap<String, BTreeMap<String, BTreeMap<String, Option<StartSummary>>>>,
}

/// The method note of `controller_alone`.
pub const CONTROLLER_ALONE_METHOD: &str = "Reference operators beside the novices, on their own \
    tasks (their seeds and results are separate from the novices'; the cell is the scenario's \
    mean size): the ideal follower moves the pipette toward the controller's P_A(t) (eq. 5) \
    through a first-order lag at a capped speed, no perception, decisions or tremor, its attempts \
    the contact episodes; it is not applicable under (a), which has no P_A(t). The expert is the \
    expert profile with the condition's device and assistance (under (a): the joystick, \
    unassisted). crossing_share: the share of assisted ticks on which the straight segment from \
    the tip to P_A(t) crosses the true cell outline grown by crossing_margin_um, judged while the \
    tip is outside the grown outline (passing through it, or ending more than the margin inside \
    the cell).";

/// The height key of a start: `0`, `150`, `-150`.
pub fn height_key(h: f64) -> String {
    format!("{h}")
}

fn heights<'a>(hs: impl Iterator<Item = &'a f64>) -> Vec<f64> {
    let mut v: Vec<f64> = hs.copied().collect();
    v.sort_by(|a, b| b.total_cmp(a));
    v.dedup();
    v
}

/// `controller_alone` of `data` (`None`: the reference runs were not made).
pub fn summarise_controller_alone(data: &BenchData) -> Option<ControllerAloneJson> {
    let ca = data.controller_alone.as_ref()?;
    let hs = heights(ca.records.iter().map(|r| &r.initial_height_um));
    // the scenario's conditions, then any the reference runs added (`c_safe` beside (c))
    let mut conditions = data.conditions.clone();
    for r in &ca.records {
        if !conditions.contains(&r.condition) {
            conditions.push(r.condition);
        }
    }
    let mut results = BTreeMap::new();
    for reference in Reference::ALL {
        let mut by_c = BTreeMap::new();
        for &c in &conditions {
            let mut by_h = BTreeMap::new();
            for &h in &hs {
                let of: Vec<&ReferenceRecord> = ca
                    .records
                    .iter()
                    .filter(|r| {
                        r.reference == reference.name()
                            && r.condition == c
                            && r.initial_height_um == h
                    })
                    .collect();
                let cell = if reference == Reference::IdealFollower && !c.needs_models() {
                    None
                } else {
                    let mut summary = StartSummary::of(of.iter().map(|r| &r.metrics));
                    let runs: Vec<IntervalRun<'_>> = of
                        .iter()
                        .map(|r| (r.reference.as_str(), r.training_seed, &r.metrics))
                        .collect();
                    summary.set_intervals(start_intervals(
                        &runs,
                        &format!("controller_alone/{}/{}/{}", reference.name(), c.name(), h),
                    ));
                    Some(summary)
                };
                by_h.insert(height_key(h), cell);
            }
            by_c.insert(c.name().to_string(), by_h);
        }
        results.insert(reference.name().to_string(), by_c);
    }
    Some(ControllerAloneJson {
        method: CONTROLLER_ALONE_METHOD.into(),
        repetitions: ca.repetitions,
        follower_top_speed_um_s: ca.follower_top_speed_um_s,
        follower_lag_s: ca.follower_lag_s,
        crossing_margin_um: ca.crossing_margin_um,
        results,
    })
}

/// `per_start` in `report.json`: the novices' runs per condition and start height.
pub fn summarise_per_start(data: &BenchData) -> BTreeMap<String, BTreeMap<String, StartSummary>> {
    let hs = heights(data.tasks.iter().map(|t| &t.initial_height_um));
    data.conditions
        .iter()
        .map(|&c| {
            let by_h = hs
                .iter()
                .map(|&h| {
                    let of: Vec<&TaskRecord> = data
                        .tasks
                        .iter()
                        .filter(|t: &&TaskRecord| t.condition == c && t.initial_height_um == h)
                        .collect();
                    let mut summary = StartSummary::of(of.iter().map(|t| &t.metrics));
                    let runs: Vec<IntervalRun<'_>> = of
                        .iter()
                        .map(|t| (t.operator.as_str(), t.training_seed, &t.metrics))
                        .collect();
                    summary.set_intervals(start_intervals(
                        &runs,
                        &format!("per_start/{}/{}", c.name(), h),
                    ));
                    (height_key(h), summary)
                })
                .filter(|(_, s)| s.runs > 0)
                .collect();
            (c.name().to_string(), by_h)
        })
        .collect()
}

fn sorted_heights<T>(m: &BTreeMap<String, T>) -> Vec<(&String, &T)> {
    let mut v: Vec<_> = m.iter().collect();
    v.sort_by(|a, b| {
        let f = |s: &str| s.parse::<f64>().unwrap_or(0.0);
        f(b.0).total_cmp(&f(a.0))
    });
    v
}

/// `value unit [low, high]` of a start's mean and its interval (if it has one), `scale` × the
/// stored value.
fn with_interval(s: &StartSummary, key: &str, value: f64, scale: f64, unit: &str) -> String {
    match s.intervals.get(key) {
        Some(i) => format!(
            "{:.1}{unit} [{:.1}, {:.1}]",
            scale * value,
            scale * i.low,
            scale * i.high
        ),
        None => format!("{:.1}{unit}", scale * value),
    }
}

fn row(md: &mut String, lead: &str, s: &StartSummary, phases: bool) {
    let _ = write!(
        md,
        "| {lead} | {} | {} | {} | {} | {:.0} % | {:.1} % | {:.1} |",
        s.runs,
        with_interval(s, "collision_rate", s.collision_rate, 100.0, " %"),
        with_interval(s, "success_rate", s.success_rate, 100.0, " %"),
        with_interval(s, "completion_time_s", s.completion_time_s, 1.0, " s"),
        100.0 * s.completed_share,
        100.0 * s.crossing_share,
        s.out_of_distribution_ticks
    );
    if phases {
        let g = |k: &str| s.collisions_by_phase.get(k).copied().unwrap_or(0);
        let _ = write!(
            md,
            " {} | {} / {} / {} / {} |",
            s.collisions,
            g("pause"),
            g("approach"),
            g("stroke"),
            g("retract")
        );
    }
    md.push('\n');
}

const HEADER: &str = "| P_c | P_s | time | completed | crossing share | OOD ticks/run |";

/// The section "The controller alone".
pub(super) fn render_controller_alone(md: &mut String, json: Option<&ControllerAloneJson>) {
    let _ = writeln!(md, "## The controller alone\n");
    let Some(j) = json else {
        let _ = writeln!(
            md,
            "Not run: the scenario sets `controller_alone = false`, or the report was merged \
             from shards (reference runs are made by whole runs only).\n"
        );
        return;
    };
    let _ = writeln!(
        md,
        "Two reference operators ran beside the novices, on tasks of their own (the novices' \
         results above and below are unchanged by them), {} run{} of each per condition, start \
         height and model set, on mean-sized cells:\n\n\
         - the **ideal follower** moves the pipette toward the controller's P_A(t) (eq. 5) \
         through a first-order lag of {} s (≈ {:.1} Hz bandwidth, a person's visual tracking) at \
         most {} µm/s (the joystick's top speed): the controller's own guidance without human \
         error. Its attempts are the contact episodes. Under (a) there is no P_A(t) to follow: \
         **not applicable** (—); the expert's unassisted runs stand for (a);\n\
         - the **expert** profile with the condition's device and assistance on.\n\n\
         Wherever the scenario runs the paper's (c), both also run under `c_safe` — beyond the \
         paper and not its system: (c) with P_A(t) routed around the cell outline plus 10 µm — \
         so the cell-aware variant's guidance is judged beside the paper's; the novices do not \
         run it unless the scenario lists it.\n\n\
         Crossing share: the share of assisted ticks on which the straight segment from the tip \
         to P_A(t) crosses the cell outline plus a {} µm margin (the needle's 4 µm rounded end \
         plus 3 σ of the tracker's z noise), judged while the tip is outside that grown outline. \
         OOD ticks: ticks on which the network's inputs lay outside the training range (±4 σ). \
         Time counts the limit for a task not completed. P_c, P_s and time: the mean over the \
         model sets (each set's mean over its runs) with its 95 % bootstrap interval over the \
         sets in brackets; the other columns are over the runs.\n",
        j.repetitions,
        if j.repetitions == 1 { "" } else { "s" },
        j.follower_lag_s,
        1.0 / (2.0 * std::f64::consts::PI * j.follower_lag_s),
        j.follower_top_speed_um_s,
        j.crossing_margin_um
    );
    for (reference, by_c) in &j.results {
        let title = if reference == Reference::IdealFollower.name() {
            "Ideal follower"
        } else {
            "Expert"
        };
        let _ = writeln!(md, "### {title}\n");
        let _ = writeln!(
            md,
            "| condition | start (µm) | runs {HEADER}\n|---|---:|---:|---:|---:|---:|---:|---:|---:|"
        );
        for (c, by_h) in by_c {
            for (h, cell) in sorted_heights(by_h) {
                let lead = format!("({c}) | {h}");
                match cell {
                    Some(s) => row(md, &lead, s, false),
                    None => {
                        let _ = writeln!(md, "| {lead} | — | not applicable | | | | | |");
                    }
                }
            }
        }
        md.push('\n');
    }
}

/// The section "Results per start height" (novices).
pub(super) fn render_per_start(
    md: &mut String,
    per_start: &BTreeMap<String, BTreeMap<String, StartSummary>>,
    conditions: &[Condition],
) {
    let _ = writeln!(md, "## Results per start height (novices)\n");
    let _ = writeln!(
        md,
        "The paper's five starts (Fig. 10(i)): per condition, the novices' runs from each start \
         height (tasks × model sets). P_c, P_s and time: the mean over operators × model sets \
         (each cell an operator's mean from that start against one set; the paper's tables \
         average operator means too) with its 95 % crossed-bootstrap interval in brackets; an \
         operator with no task from a start (a random draw can give none) is left out of that \
         start's grid. The other columns are over the runs. Collisions by phase: counted at the \
         attempt's first contact, by the operator's phase then: initial pause / approach \
         (clearing, probing, going to height, advancing, lowering) / stroke / retract (lift, \
         return).\n"
    );
    for c in conditions {
        let Some(by_h) = per_start.get(c.name()) else {
            continue;
        };
        let _ = writeln!(md, "### ({c})\n");
        let _ = writeln!(
            md,
            "| start (µm) | runs {HEADER} collisions | pause / approach / stroke / retract |\n\
             |---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"
        );
        for (h, s) in sorted_heights(by_h) {
            row(md, h, s, true);
        }
        md.push('\n');
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn metrics(p_c: f64) -> TaskMetrics {
        TaskMetrics {
            collision_rate: p_c,
            success_rate: 1.0 - p_c,
            completion_time_s: 10.0 + 10.0 * p_c,
            ..TaskMetrics::default()
        }
    }

    /// A start's P_c is the mean over operators × model sets (an operator's runs against one set
    /// averaged first), its interval is about that mean, and an operator without runs against
    /// every set is left out of the grid.
    #[test]
    fn a_starts_mean_and_interval_are_over_the_operator_by_set_grid() {
        let (a0, a0b, a1, b0, b1, c0) = (
            metrics(0.0),
            metrics(1.0),
            metrics(0.5),
            metrics(0.2),
            metrics(0.4),
            metrics(0.9),
        );
        let runs: Vec<IntervalRun<'_>> = vec![
            ("A", Some(1), &a0),
            ("A", Some(1), &a0b),
            ("A", Some(2), &a1),
            ("B", Some(1), &b0),
            ("B", Some(2), &b1),
            // C ran against set 1 only: out of the grid
            ("C", Some(1), &c0),
        ];
        let mut s = StartSummary::of(runs.iter().map(|r| r.2));
        assert!(
            (s.collision_rate - 3.0 / 6.0).abs() < 1e-12,
            "the run mean first"
        );
        s.set_intervals(start_intervals(&runs, "test"));
        // cells: A = [0.5, 0.5], B = [0.2, 0.4]: grid mean 0.4
        assert!(
            (s.collision_rate - 0.4).abs() < 1e-12,
            "{}",
            s.collision_rate
        );
        assert!((s.success_rate - 0.6).abs() < 1e-12);
        assert!((s.completion_time_s - 14.0).abs() < 1e-12);
        let i = s.intervals["collision_rate"];
        assert!(
            i.low <= 0.4 && 0.4 <= i.high && i.low >= 0.2 && i.high <= 0.5,
            "{i:?}"
        );
        assert_eq!(s.runs, 6, "the run count stays");
        // one cell: no interval, the run mean stays
        let one: Vec<IntervalRun<'_>> = vec![("A", None, &a0), ("A", None, &a1)];
        let mut t = StartSummary::of(one.iter().map(|r| r.2));
        t.set_intervals(start_intervals(&one, "test"));
        assert!(t.intervals.is_empty());
        assert!((t.collision_rate - 0.25).abs() < 1e-12);
    }
}
