//! Precision targets instead of fixed sample sizes: a scenario's `[precision]` table and the
//! sequential rule that adds rounds of paired tasks until every paired difference is as precise
//! as asked, or a cap is reached.
//!
//! ```toml
//! [precision]
//! collision_rate_pp = 3.0   # half-width of every paired difference's 95 % interval, P_c, pp
//! success_rate_pp = 3.0     # the same for P_s, pp
//! completion_time_s = 2.0   # the same for the task completion time, s
//! round_tasks = 5           # tasks per operator and condition added each round
//! max_tasks = 20            # the cap: tasks per operator and condition
//! ```
//!
//! The run starts with `[tasks] repetitions` tasks per operator and condition (slots 0..r); after
//! each round it computes every paired difference of `report::paired` from the records so far
//! and, while any half-width is above its target and fewer than `max_tasks` tasks ran, runs
//! slots r..r + round_tasks (capped at `max_tasks`) in every condition. A slot's task is the one
//! a fixed-size scenario with that many repetitions would run (the seeds are keyed by slot), so
//! a sequential run is a fixed-size run of the length it stopped at. Stopping when the interval
//! is narrow enough does not bias the difference much here, because the rule looks at the
//! interval's width, not at its position (the mean does not enter the stopping rule), but the
//! interval's coverage is only approximately its nominal 95 % after a data-dependent stop.
//!
//! The rule needs `height_selection = "random"` (a slot is then one task; with `each` a slot's
//! height is its position, so rounds would not be balanced) and `paired_conditions = true`
//! (without shared tasks there is no paired difference to judge).

use std::ops::Range;

use microassist_core::BadValue;
use microassist_envs::Condition;
use microassist_report::paired::{self, PrecisionReport, PrecisionTargets};
use microassist_report::{BenchData, TaskRecord};
use serde::{Deserialize, Serialize};

use crate::scenario::{HeightSelection, TasksSection};

/// Largest `max_tasks`: 1000 tasks per operator and condition is hours of simulation per
/// condition on the 2-core reference machine, so more is a typo.
pub const MAX_TASKS_PER_OPERATOR: u32 = 1000;

/// The `[precision]` table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrecisionSection {
    /// Half-width target of every paired difference of P_c, percentage points.
    pub collision_rate_pp: f64,
    /// Half-width target of every paired difference of P_s, percentage points.
    pub success_rate_pp: f64,
    /// Half-width target of every paired difference of the completion time, s.
    pub completion_time_s: f64,
    /// Tasks per operator and condition added each round (≥ 1).
    pub round_tasks: u32,
    /// The cap: tasks per operator and condition (≥ `tasks.repetitions`, ≤
    /// [`MAX_TASKS_PER_OPERATOR`]).
    pub max_tasks: u32,
}

impl PrecisionSection {
    /// The half-width targets.
    pub fn targets(&self) -> PrecisionTargets {
        PrecisionTargets {
            collision_rate_pp: self.collision_rate_pp,
            success_rate_pp: self.success_rate_pp,
            completion_time_s: self.completion_time_s,
        }
    }

    /// Checks the table against the scenario's `[tasks]`; the error names `precision.<key>`.
    pub fn validate(&self, tasks: &TasksSection) -> Result<(), BadValue> {
        for (key, v) in [
            ("precision.collision_rate_pp", self.collision_rate_pp),
            ("precision.success_rate_pp", self.success_rate_pp),
            ("precision.completion_time_s", self.completion_time_s),
        ] {
            microassist_core::check::positive(key, v)?;
        }
        if self.round_tasks == 0 {
            return Err(BadValue::new("precision.round_tasks", "is 0, must be ≥ 1"));
        }
        if self.max_tasks < tasks.repetitions || self.max_tasks > MAX_TASKS_PER_OPERATOR {
            return Err(BadValue::new(
                "precision.max_tasks",
                format!(
                    "is {}, must be within tasks.repetitions ({}) – {MAX_TASKS_PER_OPERATOR}",
                    self.max_tasks, tasks.repetitions
                ),
            ));
        }
        if tasks.height_selection != HeightSelection::Random {
            return Err(BadValue::new(
                "precision",
                "needs `tasks.height_selection = \"random\"` (rounds add tasks one slot at a \
                 time)",
            ));
        }
        if !tasks.paired_conditions {
            return Err(BadValue::new(
                "precision",
                "needs `tasks.paired_conditions = true` (the targets are on paired differences)",
            ));
        }
        Ok(())
    }
}

/// The sequential rule (module docs): runs slots `0..initial`, then rounds of `round_tasks` slots
/// through `run_slots` (which returns the records of every condition's tasks in those slots)
/// until every paired difference of `conditions` meets its target or `max_tasks` is reached.
/// Returns every record, in round order, and how it ended.
pub fn run_rounds<E>(
    section: &PrecisionSection,
    initial: u32,
    conditions: &[Condition],
    operators: &[String],
    mut run_slots: impl FnMut(Range<u32>) -> Result<Vec<TaskRecord>, E>,
) -> Result<(Vec<TaskRecord>, PrecisionReport), E> {
    let targets = section.targets();
    let mut records = run_slots(0..initial)?;
    let (mut per, mut rounds) = (initial, 1u32);
    loop {
        let data = BenchData {
            conditions: conditions.to_vec(),
            operators: operators.to_vec(),
            tasks: records,
            ..BenchData::default()
        };
        let unmet = paired::unmet(&paired::summarise(&data), &targets);
        records = data.tasks;
        let met = unmet.is_empty();
        if met || per >= section.max_tasks {
            let report = PrecisionReport {
                targets,
                initial_tasks: initial,
                round_tasks: section.round_tasks,
                max_tasks: section.max_tasks,
                rounds,
                tasks_per_operator: per,
                met,
                stopped: if met { "target met" } else { "cap reached" }.to_string(),
                unmet,
            };
            return Ok((records, report));
        }
        let next = (per + section.round_tasks).min(section.max_tasks);
        records.extend(run_slots(per..next)?);
        per = next;
        rounds += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use microassist_envs::TaskMetrics;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use std::convert::Infallible;

    fn section(max_tasks: u32) -> PrecisionSection {
        PrecisionSection {
            collision_rate_pp: 3.0,
            success_rate_pp: 3.0,
            completion_time_s: 2.0,
            round_tasks: 5,
            max_tasks,
        }
    }

    /// Synthetic outcomes: conditions (a) and (c), six operators, one model set; per task a
    /// shared part and condition noise of sd `noise_s` on the time, rates constant apart from a
    /// small noise (so only the time decides). Each slot's draws come from its own seed, so a
    /// round's tasks do not depend on the round size.
    fn generator(
        noise_s: f64,
        calls: &mut Vec<Range<u32>>,
    ) -> impl FnMut(Range<u32>) -> Result<Vec<TaskRecord>, Infallible> + '_ {
        move |slots: Range<u32>| {
            calls.push(slots.clone());
            let mut out = Vec::new();
            for (oi, o) in ["A", "B", "C", "D", "E", "F"].iter().enumerate() {
                for slot in slots.clone() {
                    let seed = 1000 * oi as u64 + u64::from(slot);
                    let mut rng = ChaCha8Rng::seed_from_u64(seed);
                    let shared = 40.0 + 10.0 * rng.random::<f64>();
                    for (c, shift, set) in
                        [(Condition::A, 0.0, None), (Condition::C, -5.0, Some(9))]
                    {
                        let noise = noise_s * (rng.random::<f64>() - 0.5) * 12f64.sqrt();
                        out.push(TaskRecord {
                            condition: c,
                            operator: o.to_string(),
                            initial_height_um: 0.0,
                            seed,
                            cell_diameter_um: 134.59,
                            training_seed: set,
                            metrics: TaskMetrics {
                                completion_time_s: shared + shift + noise,
                                collision_rate: 0.2 + 0.001 * rng.random::<f64>(),
                                success_rate: 0.5 + 0.001 * rng.random::<f64>(),
                                ..TaskMetrics::default()
                            },
                        });
                    }
                }
            }
            Ok(out)
        }
    }

    /// Moderate noise: the first round's interval is too wide, later rounds narrow it, and the
    /// run stops as soon as the time target is met, before the cap.
    #[test]
    fn stops_at_the_target() {
        let mut calls = Vec::new();
        let ops: Vec<String> = ["A", "B", "C", "D", "E", "F"].map(String::from).to_vec();
        let (records, report) = run_rounds(
            &section(200),
            5,
            &[Condition::A, Condition::C],
            &ops,
            generator(15.0, &mut calls),
        )
        .unwrap();
        assert!(report.met, "{report:?}");
        assert_eq!(report.stopped, "target met");
        assert!(
            report.rounds > 1 && report.tasks_per_operator < 200,
            "{report:?}"
        );
        assert_eq!(records.len() as u32, 6 * 2 * report.tasks_per_operator);
        assert_eq!(calls.len() as u32, report.rounds);
        assert_eq!(calls[0], 0..5);
        assert_eq!(calls[1], 5..10);
        // One round fewer would not have met it: the rule stopped at the first round that did.
        let data = BenchData {
            conditions: vec![Condition::A, Condition::C],
            operators: ops.clone(),
            tasks: records
                .iter()
                .filter(|t| (t.seed % 1000) < u64::from(report.tasks_per_operator - 5))
                .cloned()
                .collect(),
            ..BenchData::default()
        };
        let before = paired::unmet(&paired::summarise(&data), &section(200).targets());
        assert!(!before.is_empty());
    }

    /// Noise too large for the cap: the run stops at the cap and names what is unmet.
    #[test]
    fn stops_at_the_cap() {
        let mut calls = Vec::new();
        let ops: Vec<String> = ["A", "B", "C", "D", "E", "F"].map(String::from).to_vec();
        let (records, report) = run_rounds(
            &section(12),
            5,
            &[Condition::A, Condition::C],
            &ops,
            generator(80.0, &mut calls),
        )
        .unwrap();
        assert!(!report.met);
        assert_eq!(report.stopped, "cap reached");
        assert_eq!((report.rounds, report.tasks_per_operator), (3, 12));
        assert_eq!(calls, vec![0..5, 5..10, 10..12]);
        assert_eq!(records.len(), 6 * 2 * 12);
        assert_eq!(report.unmet.len(), 1);
        assert_eq!(report.unmet[0].difference, "c-a");
        assert!(report.unmet[0].half_width > 2.0);
    }
}
