//! The metrics the report summarises, each with everything the report needs to print, test and
//! draw it: its key in `report.json` (for time, P_c, P_s and misses envs' `TaskMetrics` field of
//! that name), its title, unit and print scale, the paper table and figure it belongs to, and
//! which direction is better.
//!
//! Besides the paper's three, the report gives misses per task and P_c, P_s over the attempts that
//! touched the cell (contact attempts): eq. 7 divides by every attempt, misses included, so a
//! condition that misses more shows lower P_c and P_s without colliding or rotating any less per
//! contact.

use microassist_envs::TaskMetrics;
use serde::{Deserialize, Serialize};

/// A metric of the report. The serde name is the key used in `report.json` (and, for the paper's
/// three, the `TaskMetrics` field of the same name in `tasks.csv` and `episode --json`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum Metric {
    /// Task completion time, s (the time limit when not completed): the paper's Table I.
    #[serde(rename = "completion_time_s")]
    CompletionTime,
    /// P_c = N_c / N_t, pipette–cell collisions over all attempts (eq. 7): Table II.
    #[serde(rename = "collision_rate")]
    CollisionRate,
    /// P_s = N_s / N_t, successful rotations over all attempts (eq. 7): Table III.
    #[serde(rename = "success_rate")]
    SuccessRate,
    /// Misses per task: attempts that touched nothing (no paper table; eq. 7 counts them in N_t).
    #[serde(rename = "misses")]
    Misses,
    /// N_c over the attempts that touched the cell (N_t − misses), 0 without such attempts.
    #[serde(rename = "contact_collision_rate")]
    ContactCollisionRate,
    /// N_s over the attempts that touched the cell, 0 without such attempts.
    #[serde(rename = "contact_success_rate")]
    ContactSuccessRate,
}

/// A Fig. 11 box plot of one metric.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoxFigure {
    /// File name in the report folder.
    pub file: &'static str,
    /// Title as in the paper's figure.
    pub title: &'static str,
    /// Label of the value axis, with the printed unit.
    pub y_label: &'static str,
}

impl Metric {
    /// Every metric, in report order.
    pub const ALL: [Metric; 6] = [
        Metric::CompletionTime,
        Metric::CollisionRate,
        Metric::SuccessRate,
        Metric::Misses,
        Metric::ContactCollisionRate,
        Metric::ContactSuccessRate,
    ];

    /// The metrics the paper tabulates and tests (those with a [`Metric::paper_table`]).
    pub const PAPER: [Metric; 3] = [
        Metric::CompletionTime,
        Metric::CollisionRate,
        Metric::SuccessRate,
    ];

    /// The key in `report.json` and `tasks.csv` (the serde name).
    pub fn key(self) -> &'static str {
        match self {
            Metric::CompletionTime => "completion_time_s",
            Metric::CollisionRate => "collision_rate",
            Metric::SuccessRate => "success_rate",
            Metric::Misses => "misses",
            Metric::ContactCollisionRate => "contact_collision_rate",
            Metric::ContactSuccessRate => "contact_success_rate",
        }
    }

    /// The metric's name in prose ("task completion time").
    pub fn name(self) -> &'static str {
        match self {
            Metric::CompletionTime => "task completion time",
            Metric::CollisionRate => "pipette–cell collision rate P_c",
            Metric::SuccessRate => "success rate of cell rotation P_s",
            Metric::Misses => "misses per task",
            Metric::ContactCollisionRate => "collision rate over contact attempts",
            Metric::ContactSuccessRate => "success rate over contact attempts",
        }
    }

    /// A short label for table headers ("time", "P_c").
    pub fn short(self) -> &'static str {
        match self {
            Metric::CompletionTime => "time",
            Metric::CollisionRate => "P_c",
            Metric::SuccessRate => "P_s",
            Metric::Misses => "misses",
            Metric::ContactCollisionRate => "P_c (contact)",
            Metric::ContactSuccessRate => "P_s (contact)",
        }
    }

    /// The section title in `report.md`: the paper's table and the metric's name.
    pub fn title(self) -> String {
        match self.paper_table() {
            Some(t) => format!("{}: {}", t.label, self.name()),
            None => self.name().to_string(),
        }
    }

    /// The unit values are printed in (`s`, `%`).
    pub fn unit(self) -> &'static str {
        match self {
            Metric::CompletionTime => "s",
            Metric::Misses => "",
            _ => "%",
        }
    }

    /// Multiplier from the stored value to the printed unit (rates are stored as fractions).
    pub fn scale(self) -> f64 {
        match self {
            Metric::CompletionTime | Metric::Misses => 1.0,
            _ => 100.0,
        }
    }

    /// Whether the stored value is a fraction in [0, 1] (checked on every record).
    pub fn is_rate(self) -> bool {
        !matches!(self, Metric::CompletionTime | Metric::Misses)
    }

    /// Whether lower values are better (time, P_c) or higher (P_s).
    pub fn lower_is_better(self) -> bool {
        match self {
            Metric::CompletionTime
            | Metric::CollisionRate
            | Metric::Misses
            | Metric::ContactCollisionRate => true,
            Metric::SuccessRate | Metric::ContactSuccessRate => false,
        }
    }

    /// The metric's Fig. 11 box plot.
    pub fn figure(self) -> Option<BoxFigure> {
        match self {
            Metric::CompletionTime => Some(BoxFigure {
                file: "fig11_completion_time.svg",
                title: "Fig. 11 (i): task completion time",
                y_label: "task completion time (s)",
            }),
            Metric::CollisionRate => Some(BoxFigure {
                file: "fig11_collision_rate.svg",
                title: "Fig. 11 (ii): pipette-cell collision rate",
                y_label: "collision rate P_c (%)",
            }),
            Metric::SuccessRate => Some(BoxFigure {
                file: "fig11_success_rate.svg",
                title: "Fig. 11 (iii): success rate of cell rotation",
                y_label: "success rate P_s (%)",
            }),
            _ => None,
        }
    }

    /// The metric's value for one task.
    pub fn of(self, m: &TaskMetrics) -> f64 {
        let over_contacts = |n: u32| {
            if m.contact_attempts == 0 {
                0.0
            } else {
                f64::from(n) / f64::from(m.contact_attempts)
            }
        };
        match self {
            Metric::CompletionTime => m.completion_time_s,
            Metric::CollisionRate => m.collision_rate,
            Metric::SuccessRate => m.success_rate,
            Metric::Misses => f64::from(m.misses),
            Metric::ContactCollisionRate => over_contacts(m.collisions),
            Metric::ContactSuccessRate => over_contacts(m.successes),
        }
    }

    /// The metric whose [`Metric::key`] is `key`.
    pub fn from_key(key: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.key() == key)
    }
}

impl std::fmt::Display for Metric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `key` is the serde name, and the value `of` reads is the `TaskMetrics` field of that name.
    #[test]
    fn keys_are_serde_names_and_task_metrics_fields() {
        let m = TaskMetrics {
            completion_time_s: 31.5,
            attempts: 8,
            contact_attempts: 5,
            misses: 3,
            collisions: 2,
            successes: 3,
            collision_rate: 0.25,
            success_rate: 0.375,
            ..TaskMetrics::default()
        };
        assert_eq!(Metric::ContactCollisionRate.of(&m), 0.4);
        assert_eq!(Metric::ContactSuccessRate.of(&m), 0.6);
        let none = TaskMetrics::default();
        assert_eq!(Metric::ContactSuccessRate.of(&none), 0.0);
        let fields = serde_json::to_value(&m).unwrap_or_default();
        for metric in Metric::ALL {
            assert_eq!(
                serde_json::to_value(metric).ok(),
                Some(serde_json::Value::from(metric.key()))
            );
            assert_eq!(Metric::from_key(metric.key()), Some(metric));
            // Time, P_c, P_s and misses are TaskMetrics fields; the contact rates are derived.
            if let Some(field) = fields[metric.key()].as_f64() {
                assert_eq!(field, metric.of(&m), "{metric}");
            }
        }
    }
}
