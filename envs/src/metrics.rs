//! Per-task metrics (paper eq. 7 and docs/DESIGN.md, "Episodes, attempts, metrics") and their
//! aggregation as in the paper's tables.

use serde::{Deserialize, Serialize};

use crate::attempts::{Attempt, AttemptClass};

/// The metrics of one task. Field names are exactly the keys of `microassist episode --json`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TaskMetrics {
    /// Time to bring the polar body within tolerance of 12/6 o'clock, s; the time limit if the
    /// task was not completed.
    pub completion_time_s: f64,
    /// Whether the polar body reached the target within the time limit.
    pub completed: bool,
    /// N_t: attempts.
    pub attempts: u32,
    /// N_s: successful attempts.
    pub successes: u32,
    /// N_c: collision attempts.
    pub collisions: u32,
    /// Attempts without contact (not counted for recorded sessions).
    pub misses: u32,
    /// Attempts that touched the cell (successes and collisions: `attempts − misses`).
    #[serde(default)]
    pub contact_attempts: u32,
    /// P_c = N_c / N_t (0 when N_t = 0), eq. 7.
    pub collision_rate: f64,
    /// P_s = N_s / N_t (0 when N_t = 0), eq. 7.
    pub success_rate: f64,
    /// Length of the pipette tip's path, µm.
    pub path_length_um: f64,
    /// Deepest indentation of the cell by the pipette, µm.
    pub peak_indentation_um: f64,
    /// Mean pipette–cell normal contact force over the ticks in contact, N (0 without contact).
    pub mean_force_n: f64,
    /// Largest pipette–cell normal contact force, N.
    pub peak_force_n: f64,
    /// Workload proxy: the operator's corrective sub-movements per minute of task time (the
    /// paper's NASA-TLX needs people; this counts what the model had to do).
    pub workload_proxy: f64,
    /// Control ticks on which the assistance network's inputs lay outside the demonstrations'
    /// range (`microassist_policies::InputRange`: each input within ±4 σ of its training mean);
    /// 0 without a network (condition (a), GMM-only).
    #[serde(default)]
    pub out_of_distribution_ticks: u32,
    /// Control ticks on which an assistance output was presented (0 without assistance): the
    /// denominator of [`Self::crossing_share`].
    #[serde(default)]
    pub assisted_ticks: u32,
    /// Share of the assisted ticks on which the straight segment from the tip to `P_A(t)`
    /// crossed the cell outline plus `microassist_policies::equations::CROSSING_MARGIN_UM`
    /// (10 µm; the rule of `segment_crosses_cell`, on the true cell); 0 without assistance.
    #[serde(default)]
    pub crossing_share: f64,
    /// Collision attempts whose first contact came in the operator's initial pause (phase
    /// `start`); this and the next three are 0 without a scripted operator (no phase).
    #[serde(default)]
    pub collisions_in_pause: u32,
    /// … on the way to the cell (phases `retract` (clearing in +x), `probe_z`, `to_height`,
    /// `advance`, `lower`).
    #[serde(default)]
    pub collisions_in_approach: u32,
    /// … during a stroke (phase `stroke`).
    #[serde(default)]
    pub collisions_in_stroke: u32,
    /// … leaving the cell after a stroke (phases `lift`, `return`, `done`).
    #[serde(default)]
    pub collisions_in_retract: u32,
}

/// Where a collision happened, from the operator's phase label at its first contact.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CollisionPhase {
    /// The initial pause.
    Pause,
    /// Getting to the cell and onto it.
    Approach,
    /// Stroking.
    Stroke,
    /// Leaving the cell after a stroke.
    Retract,
}

impl CollisionPhase {
    /// The phase of a scripted operator's phase label (`operator::script::Phase::label`).
    pub fn of_label(label: &str) -> Option<Self> {
        Some(match label {
            "start" => Self::Pause,
            "retract" | "probe_z" | "to_height" | "advance" | "lower" => Self::Approach,
            "stroke" => Self::Stroke,
            "lift" | "return" | "done" => Self::Retract,
            _ => return None,
        })
    }
}

impl TaskMetrics {
    /// Counts each collision attempt in `attempts` under the phase of the first sample in
    /// contact during it (`samples`' phase labels; none without a scripted operator).
    pub fn set_collision_phases(
        &mut self,
        attempts: &[Attempt],
        samples: &[microassist_policies::schema::DemoSample],
    ) {
        use microassist_policies::schema::ContactLabel;
        let (mut p, mut a, mut s, mut r) = (0, 0, 0, 0);
        for at in attempts
            .iter()
            .filter(|x| x.class == AttemptClass::Collision)
        {
            let phase = samples
                .iter()
                .filter(|x| x.t_s >= at.start_s - 1e-9 && x.t_s <= at.end_s + 1e-9)
                .find(|x| x.contact.is_some_and(|c| c != ContactLabel::None))
                .or_else(|| samples.iter().find(|x| x.t_s >= at.start_s - 1e-9))
                .and_then(|x| x.phase.as_deref())
                .and_then(CollisionPhase::of_label);
            match phase {
                Some(CollisionPhase::Pause) => p += 1,
                Some(CollisionPhase::Approach) => a += 1,
                Some(CollisionPhase::Stroke) => s += 1,
                Some(CollisionPhase::Retract) => r += 1,
                None => {}
            }
        }
        self.collisions_in_pause = p;
        self.collisions_in_approach = a;
        self.collisions_in_stroke = s;
        self.collisions_in_retract = r;
    }
}

/// Accumulates [`TaskMetrics`] tick by tick.
#[derive(Clone, Debug, Default)]
pub struct MetricsAccumulator {
    path_um: f64,
    peak_ind: f64,
    force_sum: f64,
    force_ticks: u32,
    peak_force: f64,
    ood_ticks: u32,
    assisted_ticks: u32,
    crossing_ticks: u32,
}

impl MetricsAccumulator {
    /// Adds one tick: the tip's step (µm), the tick's peak indentation (µm) and peak normal
    /// contact force (N, `None` without contact).
    pub fn tick(&mut self, step_um: f64, indentation_um: f64, force_n: Option<f64>) {
        self.path_um += step_um;
        self.peak_ind = self.peak_ind.max(indentation_um);
        if let Some(f) = force_n {
            self.force_sum += f;
            self.force_ticks += 1;
            self.peak_force = self.peak_force.max(f);
        }
    }

    /// Counts one tick with an assistance output, and whether its tip → `P_A` segment crossed
    /// the cell (outline plus margin).
    pub fn assisted_tick(&mut self, crossing: bool) {
        self.assisted_ticks += 1;
        self.crossing_ticks += u32::from(crossing);
    }

    /// Counts one control tick whose network inputs were out of distribution.
    pub fn out_of_distribution_tick(&mut self) {
        self.ood_ticks += 1;
    }

    /// Final metrics from the attempts, the completion state and the operator's sub-movements.
    pub fn finish(
        &self,
        attempts: &[Attempt],
        completed: bool,
        time_s: f64,
        submovements: u32,
    ) -> TaskMetrics {
        let count = |c| attempts.iter().filter(|a| a.class == c).count() as u32;
        let n = attempts.len() as u32;
        let (s, c, m) = (
            count(AttemptClass::Success),
            count(AttemptClass::Collision),
            count(AttemptClass::Miss),
        );
        let rate = |k: u32| {
            if n == 0 {
                0.0
            } else {
                f64::from(k) / f64::from(n)
            }
        };
        TaskMetrics {
            completion_time_s: time_s,
            completed,
            attempts: n,
            successes: s,
            collisions: c,
            misses: m,
            contact_attempts: n - m,
            collision_rate: rate(c),
            success_rate: rate(s),
            path_length_um: self.path_um,
            peak_indentation_um: self.peak_ind,
            mean_force_n: if self.force_ticks == 0 {
                0.0
            } else {
                self.force_sum / f64::from(self.force_ticks)
            },
            peak_force_n: self.peak_force,
            workload_proxy: if time_s > 0.0 {
                f64::from(submovements) * 60.0 / time_s
            } else {
                0.0
            },
            out_of_distribution_ticks: self.ood_ticks,
            assisted_ticks: self.assisted_ticks,
            crossing_share: if self.assisted_ticks == 0 {
                0.0
            } else {
                f64::from(self.crossing_ticks) / f64::from(self.assisted_ticks)
            },
            ..TaskMetrics::default()
        }
    }
}

/// Means of the metrics over a group of tasks (paper Tables I–III: per operator, the mean over
/// that operator's tasks; per condition, the mean of the operator means).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MetricsSummary {
    /// Tasks (or operators) averaged.
    pub n: usize,
    /// Tasks that hit the time limit (summed, not averaged).
    pub not_completed: usize,
    /// Mean completion time, s.
    pub completion_time_s: f64,
    /// Mean P_c.
    pub collision_rate: f64,
    /// Mean P_s.
    pub success_rate: f64,
    /// Mean attempts per task.
    pub attempts: f64,
    /// Mean path length, µm.
    pub path_length_um: f64,
    /// Mean peak indentation, µm.
    pub peak_indentation_um: f64,
    /// Mean of the mean contact force, N.
    pub mean_force_n: f64,
    /// Mean peak force, N.
    pub peak_force_n: f64,
    /// Mean workload proxy.
    pub workload_proxy: f64,
    /// Mean attempts that touched the cell per task.
    #[serde(default)]
    pub contact_attempts: f64,
    /// Mean out-of-distribution ticks per task.
    #[serde(default)]
    pub out_of_distribution_ticks: f64,
}

impl MetricsSummary {
    /// Mean over tasks.
    pub fn of_tasks<'a>(tasks: impl IntoIterator<Item = &'a TaskMetrics>) -> Self {
        let mut s = Self::default();
        for t in tasks {
            s.n += 1;
            s.not_completed += usize::from(!t.completed);
            s.completion_time_s += t.completion_time_s;
            s.collision_rate += t.collision_rate;
            s.success_rate += t.success_rate;
            s.attempts += f64::from(t.attempts);
            s.path_length_um += t.path_length_um;
            s.peak_indentation_um += t.peak_indentation_um;
            s.mean_force_n += t.mean_force_n;
            s.peak_force_n += t.peak_force_n;
            s.workload_proxy += t.workload_proxy;
            s.contact_attempts += f64::from(t.contact_attempts);
            s.out_of_distribution_ticks += f64::from(t.out_of_distribution_ticks);
        }
        s.scale()
    }

    /// Mean of summaries (per condition: the mean of the operator means).
    pub fn of_summaries<'a>(groups: impl IntoIterator<Item = &'a MetricsSummary>) -> Self {
        let mut s = Self::default();
        for g in groups {
            s.n += 1;
            s.not_completed += g.not_completed;
            s.completion_time_s += g.completion_time_s;
            s.collision_rate += g.collision_rate;
            s.success_rate += g.success_rate;
            s.attempts += g.attempts;
            s.path_length_um += g.path_length_um;
            s.peak_indentation_um += g.peak_indentation_um;
            s.mean_force_n += g.mean_force_n;
            s.peak_force_n += g.peak_force_n;
            s.workload_proxy += g.workload_proxy;
            s.contact_attempts += g.contact_attempts;
            s.out_of_distribution_ticks += g.out_of_distribution_ticks;
        }
        s.scale()
    }

    fn scale(mut self) -> Self {
        if self.n > 0 {
            let k = 1.0 / self.n as f64;
            self.completion_time_s *= k;
            self.collision_rate *= k;
            self.success_rate *= k;
            self.attempts *= k;
            self.path_length_um *= k;
            self.peak_indentation_um *= k;
            self.mean_force_n *= k;
            self.peak_force_n *= k;
            self.workload_proxy *= k;
            self.contact_attempts *= k;
            self.out_of_distribution_ticks *= k;
        }
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn attempt(class: AttemptClass) -> Attempt {
        Attempt {
            start_s: 0.0,
            end_s: 1.0,
            class,
            planned: true,
            roll_x_rad: 0.0,
            off_axis_rad: 0.0,
            belly_contact: false,
            tip_contact: false,
            damage_events: 0,
            peak_indentation_um: 0.0,
        }
    }

    #[test]
    fn rates_follow_eq_7() {
        let a = [
            attempt(AttemptClass::Success),
            attempt(AttemptClass::Success),
            attempt(AttemptClass::Collision),
            attempt(AttemptClass::Miss),
        ];
        let mut acc = MetricsAccumulator::default();
        acc.tick(3.0, 2.0, Some(1e-6));
        acc.tick(4.0, 5.0, Some(3e-6));
        acc.tick(1.0, 0.0, None);
        acc.out_of_distribution_tick();
        acc.out_of_distribution_tick();
        let m = acc.finish(&a, true, 30.0, 15);
        assert_eq!(m.out_of_distribution_ticks, 2);
        assert_eq!(
            (m.attempts, m.successes, m.collisions, m.misses),
            (4, 2, 1, 1)
        );
        assert_eq!(m.contact_attempts, 3, "attempts that touched the cell");
        assert_eq!(m.success_rate, 0.5);
        assert_eq!(m.collision_rate, 0.25);
        assert_eq!(m.path_length_um, 8.0);
        assert_eq!(m.peak_indentation_um, 5.0);
        assert!((m.mean_force_n - 2e-6).abs() < 1e-18);
        assert_eq!(m.peak_force_n, 3e-6);
        assert_eq!(m.workload_proxy, 30.0);
        let none = MetricsAccumulator::default().finish(&[], false, 120.0, 0);
        assert_eq!((none.collision_rate, none.success_rate), (0.0, 0.0));
    }

    #[test]
    fn condition_mean_is_the_mean_of_operator_means() {
        let t = |time: f64| TaskMetrics {
            completion_time_s: time,
            completed: true,
            ..Default::default()
        };
        let op_a = MetricsSummary::of_tasks(&[t(10.0), t(20.0), t(30.0)]);
        let op_b = MetricsSummary::of_tasks(&[t(40.0)]);
        assert_eq!(op_a.completion_time_s, 20.0);
        let c = MetricsSummary::of_summaries(&[op_a, op_b]);
        assert_eq!(c.completion_time_s, 30.0, "not the task mean 25");
        assert_eq!(c.n, 2);
    }

    #[test]
    fn json_names_are_the_episode_keys() {
        let v = serde_json::to_value(TaskMetrics::default()).unwrap();
        for k in [
            "completion_time_s",
            "completed",
            "attempts",
            "successes",
            "collisions",
            "misses",
            "contact_attempts",
            "collision_rate",
            "success_rate",
            "path_length_um",
            "peak_indentation_um",
            "mean_force_n",
            "peak_force_n",
            "workload_proxy",
            "out_of_distribution_ticks",
        ] {
            assert!(v.get(k).is_some(), "{k}");
        }
    }
}
