//! The paper's own results (Tables I–IV, six participants A–F, conditions (a), (b), (c)), printed
//! beside the simulated values in `report.md`, and the orderings and significance claims its text
//! makes (Sec. V-B), against which the report states its findings.

use super::Metric;
use microassist_envs::Condition;

/// The paper's participants, in table order.
pub const PARTICIPANTS: [&str; 6] = ["A", "B", "C", "D", "E", "F"];

/// One of the paper's tables: per participant, the values under (a), (b), (c), and the average
/// row as printed.
#[derive(Debug, Clone, Copy)]
pub struct PaperTable {
    /// The table's number as the report names it ("Table I").
    pub label: &'static str,
    /// Caption as in the paper.
    pub caption: &'static str,
    /// Rows in [`PARTICIPANTS`] order: (a), (b), (c).
    pub rows: [[f64; 3]; 6],
    /// The printed "Average" row.
    pub average: [f64; 3],
    /// Unit as printed ("s", "%", or "" for WWL).
    pub unit: &'static str,
}

/// Table I, task completion time (s).
pub const TABLE_I: PaperTable = PaperTable {
    label: "Table I",
    caption: "TABLE I TASK COMPLETION TIME",
    rows: [
        [71.5, 82.8, 42.4],
        [41.5, 45.3, 29.2],
        [33.4, 37.1, 19.2],
        [35.0, 38.7, 36.0],
        [27.0, 47.7, 24.4],
        [34.6, 48.6, 26.5],
    ],
    average: [40.5, 50.0, 29.6],
    unit: "s",
};

/// Table II, pipette–cell collision rate P_c (%).
pub const TABLE_II: PaperTable = PaperTable {
    label: "Table II",
    caption: "TABLE II PIPETTE-CELL COLLISION RATE",
    rows: [
        [29.8, 10.3, 2.28],
        [15.7, 9.91, 3.33],
        [15.3, 17.5, 5.82],
        [20.4, 20.0, 0.0],
        [11.1, 11.3, 7.33],
        [11.3, 29.0, 0.0],
    ],
    average: [17.3, 16.3, 3.13],
    unit: "%",
};

/// Table III, success rate of cell rotation P_s (%).
pub const TABLE_III: PaperTable = PaperTable {
    label: "Table III",
    caption: "TABLE III SUCCESS RATE OF CELL ROTATION",
    rows: [
        [42.6, 40.0, 52.3],
        [52.7, 63.7, 70.2],
        [55.1, 51.8, 69.5],
        [50.5, 43.9, 67.6],
        [64.9, 46.6, 58.7],
        [60.4, 53.1, 77.0],
    ],
    average: [54.4, 49.8, 65.9],
    unit: "%",
};

/// Table IV, weighted workload (WWL) in NASA-TLX — needs people; not simulated.
pub const TABLE_IV: PaperTable = PaperTable {
    label: "Table IV",
    caption: "TABLE IV WWL IN NASA-TLX",
    rows: [
        [55.0, 86.3, 50.3],
        [60.0, 40.3, 60.3],
        [23.3, 41.3, 26.0],
        [57.7, 46.7, 50.7],
        [48.0, 58.3, 46.7],
        [41.0, 64.7, 38.0],
    ],
    average: [47.5, 56.3, 45.3],
    unit: "",
};

impl PaperTable {
    /// The paper's value for `participant` under `condition`, if the paper has one.
    pub fn value(&self, participant: &str, condition: Condition) -> Option<f64> {
        let row = PARTICIPANTS.iter().position(|p| *p == participant)?;
        Some(self.rows[row][column(condition)?])
    }

    /// The paper's printed average under `condition`, if it has one.
    pub fn average(&self, condition: Condition) -> Option<f64> {
        Some(self.average[column(condition)?])
    }
}

fn column(condition: Condition) -> Option<usize> {
    match condition {
        Condition::A => Some(0),
        Condition::B => Some(1),
        Condition::C => Some(2),
        Condition::GmmOnly | Condition::CSafe | Condition::External => None,
    }
}

impl Metric {
    /// The paper's table of this metric (here, beside the tables, so that `metric.rs` needs
    /// nothing of this module).
    pub fn paper_table(self) -> Option<PaperTable> {
        match self {
            Metric::CompletionTime => Some(TABLE_I),
            Metric::CollisionRate => Some(TABLE_II),
            Metric::SuccessRate => Some(TABLE_III),
            _ => None,
        }
    }
}

/// A claim of the paper's Sec. V-B about one pair of conditions.
#[derive(Debug, Clone, Copy)]
pub struct PaperClaim {
    /// The metric the claim is about.
    pub metric: Metric,
    /// The condition the claim is about (always (c) in the paper).
    pub better: Condition,
    /// The condition it is compared with.
    pub than: Condition,
    /// Whether the paper reports the difference as significant (Steel–Dwass).
    pub significant: bool,
    /// The sentence, condensed.
    pub text: &'static str,
}

/// The paper's pairwise claims (Sec. V-B 1–3). "Better" is lower for time and P_c, higher for P_s.
pub const CLAIMS: [PaperClaim; 6] = [
    PaperClaim {
        metric: Metric::CompletionTime,
        better: Condition::C,
        than: Condition::A,
        significant: true,
        text: "(c) significantly reduced the task completion time compared to (a)",
    },
    PaperClaim {
        metric: Metric::CompletionTime,
        better: Condition::C,
        than: Condition::B,
        significant: true,
        text: "(c) significantly reduced the task completion time compared to (b)",
    },
    PaperClaim {
        metric: Metric::CollisionRate,
        better: Condition::C,
        than: Condition::A,
        significant: true,
        text: "the collision rate is significantly reduced in (c) compared to (a)",
    },
    PaperClaim {
        metric: Metric::CollisionRate,
        better: Condition::C,
        than: Condition::B,
        significant: true,
        text: "the collision rate is significantly reduced in (c) compared to (b)",
    },
    PaperClaim {
        metric: Metric::SuccessRate,
        better: Condition::C,
        than: Condition::B,
        significant: true,
        text: "(c) significantly increased the success rate compared to (b)",
    },
    PaperClaim {
        metric: Metric::SuccessRate,
        better: Condition::C,
        than: Condition::A,
        significant: false,
        text: "the success rate in (c) did not increase significantly compared to (a)",
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    /// The printed averages are the means of the participant rows (to the printed precision):
    /// the aggregation of docs/DESIGN.md, "Episodes, attempts, metrics" (per condition, the mean of
    /// the operator means).
    #[test]
    fn printed_averages_are_means_of_participant_rows() {
        for table in [TABLE_I, TABLE_II, TABLE_III, TABLE_IV] {
            for c in 0..3 {
                let mean: f64 = table.rows.iter().map(|r| r[c]).sum::<f64>() / 6.0;
                // Printed to 3 significant figures: within half a unit of the last printed digit
                // (0.05 for all of these tables, 0.005 for Table II's (c)).
                let tol = if table.average[c] < 10.0 {
                    0.006
                } else {
                    0.051
                };
                assert!(
                    (mean - table.average[c]).abs() <= tol,
                    "{} column {c}: mean {mean} vs printed {}",
                    table.caption,
                    table.average[c]
                );
            }
        }
    }
}
