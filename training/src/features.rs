//! Input/target sequences of the two LSTMs (contracts: `LstmKind`), the naive baselines, and
//! per-feature normalisation.
//!
//! Per demonstration, with t = 0 its first sample (the start of assistance):
//! - Delta (c): in `[P_c^top(t) − P_c^top(0), ΔP_i(t−1)]`, out `ΔP_i(t) = P_i(t+1) − P_i(t)`,
//!   `ΔP_i(−1) = 0`;
//! - Absolute (b): in `[P_c^top(t) − P_c^top(0), P_i(t) − P_c^top(0)]`, out `P_i(t+1) − P_c^top(0)`.
//!
//! A demonstration of n samples gives n − 1 steps.

use microassist_policies::{LstmKind, Norm};

use crate::dataset::Demonstration;

/// Smallest per-feature standard deviation used for normalisation, µm. An axis that varies by
/// less than this across the training set (e.g. the cell displacement of a rigid cell that barely
/// moves) carries no information; flooring its std at the tracker's noise level (~0.1 µm) keeps an
/// unseen motion at deployment from being amplified into a saturating input.
pub const MIN_FEATURE_STD_UM: f32 = 0.1;

/// One demonstration as LSTM steps, physical units (µm).
#[derive(Clone, Debug, PartialEq)]
pub struct Sequence {
    /// Inputs, one per step.
    pub x: Vec<[f32; 6]>,
    /// Targets, one per step.
    pub y: Vec<[f32; 3]>,
}

impl Sequence {
    /// Number of steps.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are no steps.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// The steps of one demonstration for a model kind.
pub fn sequence(demo: &Demonstration, kind: LstmKind) -> Sequence {
    let s = &demo.samples;
    let n = s.len().saturating_sub(1);
    let mut x = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    let Some(first) = s.first() else {
        return Sequence { x, y };
    };
    let c0 = first.cell_top_um;
    for t in 0..n {
        let c = s[t].cell_top_um - c0;
        let p = s[t].pipette_um;
        let next = s[t + 1].pipette_um;
        let (second, target) = match kind {
            LstmKind::Delta => {
                let prev = if t == 0 { p } else { s[t - 1].pipette_um };
                (p - prev, next - p)
            }
            LstmKind::Absolute => (p - c0, next - c0),
        };
        x.push([
            c.x as f32,
            c.y as f32,
            c.z as f32,
            second.x as f32,
            second.y as f32,
            second.z as f32,
        ]);
        y.push([target.x as f32, target.y as f32, target.z as f32]);
    }
    Sequence { x, y }
}

/// Mean and std (population, floored at [`MIN_FEATURE_STD_UM`]) of each feature over all rows.
pub fn norm_of<const N: usize>(rows: impl Iterator<Item = [f32; N]> + Clone) -> Norm {
    let mut sum = [0.0f64; N];
    let mut n = 0usize;
    for r in rows.clone() {
        for j in 0..N {
            sum[j] += f64::from(r[j]);
        }
        n += 1;
    }
    let n = n.max(1) as f64;
    let mean: Vec<f64> = sum.iter().map(|s| s / n).collect();
    let mut var = [0.0f64; N];
    for r in rows {
        for j in 0..N {
            let d = f64::from(r[j]) - mean[j];
            var[j] += d * d;
        }
    }
    Norm {
        mean: mean.iter().map(|&m| m as f32).collect(),
        std: var
            .iter()
            .map(|v| ((v / n).sqrt() as f32).max(MIN_FEATURE_STD_UM))
            .collect(),
    }
}

/// Mean absolute error per axis (µm per step) of predicting `ΔP_i(t) = 0` on delta sequences.
pub fn zero_step_mae(seqs: &[Sequence]) -> [f64; 3] {
    mae(seqs
        .iter()
        .flat_map(|s| s.y.iter().map(|y| [y[0], y[1], y[2]])))
}

/// Mean absolute error per axis (µm per step) of predicting `ΔP_i(t) = ΔP_i(t−1)` on delta
/// sequences (the previous step is the input's second half).
pub fn constant_velocity_mae(seqs: &[Sequence]) -> [f64; 3] {
    mae(seqs.iter().flat_map(|s| {
        s.x.iter()
            .zip(&s.y)
            .map(|(x, y)| [y[0] - x[3], y[1] - x[4], y[2] - x[5]])
    }))
}

fn mae(errors: impl Iterator<Item = [f32; 3]>) -> [f64; 3] {
    let mut sum = [0.0f64; 3];
    let mut n = 0usize;
    for e in errors {
        for j in 0..3 {
            sum[j] += f64::from(e[j].abs());
        }
        n += 1;
    }
    let n = n.max(1) as f64;
    [sum[0] / n, sum[1] / n, sum[2] / n]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Demonstration;
    use microassist_policies::schema::{DemoSample, DemoSidecar, SCHEMA_VERSION, Units};
    use nalgebra::Vector3;

    /// Fixture: pipette moving +1, +2, +3 µm in y; cell drifting +0.5 µm in z per sample.
    fn demo() -> Demonstration {
        let ys = [0.0, 1.0, 3.0, 6.0];
        Demonstration {
            name: "f".into(),
            sidecar: DemoSidecar {
                schema_version: SCHEMA_VERSION,
                rate_hz: 25.0,
                units: Units::default(),
                cell_diameter_um: 134.59,
                operator: "fixture".into(),
                device: "haptic".into(),
                seed: None,
                provenance: "test".into(),
            },
            samples: ys
                .iter()
                .enumerate()
                .map(|(k, &y)| DemoSample {
                    t_s: k as f64 * 0.04,
                    cell_top_um: Vector3::new(0.0, 0.0, 67.0 + 0.5 * k as f64),
                    pipette_um: Vector3::new(10.0, y, 70.0),
                    holding_um: Vector3::zeros(),
                    phase: None,
                    contact: None,
                    polar_body_angle_rad: None,
                })
                .collect(),
        }
    }

    #[test]
    fn delta_and_absolute_sequences_follow_the_contract() {
        let d = sequence(&demo(), LstmKind::Delta);
        assert_eq!(d.len(), 3);
        assert_eq!(d.x[0], [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]); // ΔP(−1) = 0
        assert_eq!(d.x[2], [0.0, 0.0, 1.0, 0.0, 2.0, 0.0]);
        assert_eq!(d.y[2], [0.0, 3.0, 0.0]);
        let a = sequence(&demo(), LstmKind::Absolute);
        assert_eq!(a.x[1], [0.0, 0.0, 0.5, 10.0, 1.0, 3.0]);
        assert_eq!(a.y[1], [10.0, 3.0, 3.0]);
        assert_eq!(zero_step_mae(std::slice::from_ref(&d)), [0.0, 2.0, 0.0]);
        assert_eq!(constant_velocity_mae(&[d]), [0.0, 1.0, 0.0]);
    }

    #[test]
    fn norm_floors_constant_features() {
        let n = norm_of([[1.0f32, 5.0], [3.0, 5.0]].into_iter());
        assert_eq!(n.mean, vec![2.0, 5.0]);
        assert_eq!(n.std, vec![1.0, MIN_FEATURE_STD_UM]);
    }
}
