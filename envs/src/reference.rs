//! The reference operators that judge the assistance by itself, without a novice's errors
//! (issue "the assistance, judged by itself first"): the *ideal follower*, which tracks the
//! assistance position `P_A(t)` (eq. 5) under a stated speed and bandwidth, and the *expert*
//! profile with the assistance on (an ordinary [`run_task`](crate::run_task) with the expert's
//! profile on the haptic device).
//!
//! The ideal follower has no perception, decisions, tremor or hand: each control tick it moves
//! the pipette toward the `P_A(t)` the controller gives for the current tip, through a
//! first-order lag of [`FOLLOWER_LAG_S`] and at most [`FOLLOWER_TOP_SPEED_UM_S`]; the attempts
//! are then the contact episodes (as in the direct env: no operator marks them). Under condition
//! (a) there is no `P_A(t)` to follow: the follower is *not applicable* there and reports say so
//! (the expert's unassisted runs stand in for "no assistance").

use microassist_policies::Controller;

use crate::episode::{Detail, Episode, TaskOutcome};
use crate::{EnvError, TaskSpec, Vec3};

/// The ideal follower's top speed, µm/s: the joystick's top speed in x, y (`JoystickConfig`,
/// 250 µm/s), so the follower is no faster than a condition-(a) operator may drive the pipette.
pub const FOLLOWER_TOP_SPEED_UM_S: f64 = 250.0;

/// The ideal follower's first-order lag, s: time constant 0.1 s, a bandwidth of
/// 1/(2π · 0.1 s) ≈ 1.6 Hz, that of a person's visual-manual tracking loop (the operator model's
/// display tracking is of this order), so the follower tracks as fast as an attentive person
/// could, never faster.
pub const FOLLOWER_LAG_S: f64 = 0.1;

/// Which reference operator a run is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Reference {
    /// Tracks `P_A(t)` ([`run_follower`]).
    IdealFollower,
    /// The expert profile with the condition's assistance on.
    Expert,
}

impl Reference {
    /// Both, in report order.
    pub const ALL: [Reference; 2] = [Self::IdealFollower, Self::Expert];

    /// `ideal_follower` or `expert`.
    pub fn name(self) -> &'static str {
        match self {
            Self::IdealFollower => "ideal_follower",
            Self::Expert => "expert",
        }
    }
}

/// One tick of the follower: from `tip` toward `target` through the lag, at most the top speed.
pub fn follower_step(tip: &Vec3, target: &Vec3, dt_s: f64) -> Vec3 {
    let gain = 1.0 - (-dt_s / FOLLOWER_LAG_S).exp();
    let mut step = (target - tip) * gain;
    let max = FOLLOWER_TOP_SPEED_UM_S * dt_s;
    let n = step.norm();
    if !n.is_finite() {
        return *tip;
    }
    if n > max {
        step *= max / n;
    }
    tip + step
}

/// Runs `spec` (its operator profile is not used; the device is the direct pipette command)
/// with the ideal follower tracking `controller`'s `P_A(t)` until completion or the time limit.
/// The metrics are a task's: P_c, P_s over the contact episodes, time, completion, the crossing
/// share and the out-of-distribution ticks.
pub fn run_follower(
    spec: &TaskSpec,
    controller: &mut dyn Controller,
    detail: Detail,
) -> Result<TaskOutcome, EnvError> {
    let mut ep = Episode::new(spec, false)?;
    if detail == Detail::Scene {
        ep.keep_scene();
    }
    let dt = 1.0 / spec.sim.control_hz;
    controller.reset(&ep.controller_input());
    ep.set_ideal_spread(controller.params().map(|p| p.d2_um));
    while !ep.ended() {
        let input = ep.controller_input();
        let out = controller.step(&input);
        let action = ep.present(out, controller.ideal_points_um(), true);
        let target = action.assistance_position_um.unwrap_or(input.pipette_um);
        let next = follower_step(&ep.report().tip_um, &target, dt);
        ep.step_direct(next)?;
    }
    let mut out = ep.finish();
    if detail == Detail::Scene {
        out.ideal_points_um = controller.ideal_points_um().to_vec();
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Condition, DeviceKind, default_operators, find_operator};
    use microassist_policies::model::{Dense, LstmLayer, Norm, Standardisation};
    use microassist_policies::{
        AssistParams, GmmLstm, GmmModel, LstmKind, LstmModel, synthetic_models,
    };

    /// A delta LSTM whose output is always `out` (zero weights, the output norm's mean): I(t),
    /// µm per tick.
    fn constant_lstm(out: [f32; 3]) -> LstmModel {
        let h = 4;
        LstmModel {
            kind: LstmKind::Delta,
            input_size: 6,
            hidden_size: h,
            output_size: 3,
            layers: (0..2)
                .map(|l| LstmLayer {
                    w_ih: vec![0.0; 4 * h * if l == 0 { 6 } else { h }],
                    w_hh: vec![0.0; 4 * h * h],
                    bias: vec![0.0; 4 * h],
                })
                .collect(),
            head: Dense {
                w: vec![0.0; 3 * h],
                b: vec![0.0; 3],
            },
            input_norm: Norm {
                mean: vec![0.0; 6],
                std: vec![100.0; 6],
            },
            output_norm: Norm {
                mean: out.to_vec(),
                std: vec![1.0; 3],
            },
        }
    }

    fn gmm(means: Vec<[f64; 3]>) -> GmmModel {
        let n = means.len();
        GmmModel {
            means_um: means,
            weights: vec![1.0 / n as f64; n],
            covariances: vec![[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]; n],
            standardisation: Standardisation {
                mean: [0.0, 0.0, 0.0],
                std: [1.0, 1.0, 1.0],
            },
        }
    }

    fn spec(height: f64, limit: f64) -> TaskSpec {
        let op = find_operator(&default_operators(), "expert").unwrap();
        TaskSpec {
            time_limit_s: limit,
            ..TaskSpec::new(op, DeviceKind::Haptic, height, 5)
        }
    }

    #[test]
    fn the_follower_is_speed_and_lag_limited() {
        let dt = 0.04;
        let tip = Vec3::zeros();
        let far = follower_step(&tip, &Vec3::new(1000.0, 0.0, 0.0), dt);
        assert!((far.norm() - FOLLOWER_TOP_SPEED_UM_S * dt).abs() < 1e-9);
        let near = follower_step(&tip, &Vec3::new(3.0, 0.0, 0.0), dt);
        let gain = 1.0 - (-dt / FOLLOWER_LAG_S).exp();
        assert!((near.x - 3.0 * gain).abs() < 1e-12);
        let nan = follower_step(&tip, &Vec3::repeat(f64::NAN), dt);
        assert_eq!(nan, tip);
    }

    /// Done-when (i): with the GMM's means along the approach from +150 µm (a straight descent
    /// from the start to the cell top, then along the top), the ideal follower under (c) never
    /// has its tip → `P_A` segment cross the cell outline plus margin.
    #[test]
    fn the_follower_under_c_never_crosses_with_means_along_the_approach() {
        let s = spec(150.0, 12.0);
        let r = s.sim.radius_um();
        let start = crate::episode::start_tip_um(&s.sim, 150.0, [0.0, 0.0]);
        // means relative to P_c^top(0) = (0, 0, r): from the start height down to the top, then
        // a stroke along y
        let mut means: Vec<[f64; 3]> = (0..=10)
            .map(|k| [0.0, 0.0, (start.z - r) * (1.0 - f64::from(k) / 10.0)])
            .collect();
        means.extend((1..=6).map(|k| [0.0, -8.0 * f64::from(k), -2.0]));
        // the network's step: down at 3 µm per tick (75 µm/s), as the expert's approach
        let lstm = constant_lstm([0.0, 0.0, -3.0]);
        let mut c = GmmLstm::new(gmm(means), lstm, AssistParams::default()).unwrap();
        let out = run_follower(&s, &mut c, Detail::Samples).unwrap();
        let m = &out.metrics;
        assert!(m.assisted_ticks > 200, "{m:?}");
        assert_eq!(m.crossing_share, 0.0, "{m:?}");
        // it did go all the way down to the cell (and pressed on it)
        let lowest = out
            .samples
            .iter()
            .map(|x| x.pipette_um.z)
            .fold(f64::MAX, f64::min);
        assert!(lowest < r + 5.0, "lowest tip {lowest} µm, cell top {r} µm");
    }

    /// Done-when (ii): a GMM whose only mean lies across the cell (on its top, seen from under
    /// it) gives a crossing share near 1 on the episode's own count (the tip held at the −150 µm
    /// start, 16 µm under the cell, for 1 s), a clear share when the follower chases it from
    /// −300 µm, and c_safe (beyond the paper) none on the follower's run.
    #[test]
    fn a_mean_across_the_cell_gives_a_crossing_share_near_one() {
        let lstm = synthetic_models(4).lstm;
        let across = || gmm(vec![[0.0, 0.0, 0.0]]);
        let s = spec(-150.0, 1.0);
        let mut c = GmmLstm::new(across(), lstm.clone(), AssistParams::default()).unwrap();
        let mut ep = Episode::new(&s, false).unwrap();
        let hold = ep.report().tip_um;
        c.reset(&ep.controller_input());
        while !ep.ended() {
            let out = c.step(&ep.controller_input());
            ep.present(out, &[], false);
            ep.step_direct(hold).unwrap();
        }
        let m = ep.finish().metrics;
        assert_eq!(m.assisted_ticks, 25);
        assert!(m.crossing_share >= 0.95, "{m:?}");

        let s = spec(-300.0, 4.0);
        let mut c = GmmLstm::new(across(), lstm.clone(), AssistParams::default()).unwrap();
        let m = run_follower(&s, &mut c, Detail::Samples).unwrap().metrics;
        assert!(m.crossing_share > 0.05, "{m:?}");
        let models = microassist_policies::ModelSet {
            gmm: across(),
            lstm,
            lstm_absolute: synthetic_models(4).lstm_absolute,
        };
        let mut safe = Condition::CSafe
            .controller(Some(&models), &AssistParams::default())
            .unwrap()
            .unwrap();
        let s = spec(-300.0, 8.0);
        let m = run_follower(&s, safe.as_mut(), Detail::Samples)
            .unwrap()
            .metrics;
        assert!(m.assisted_ticks == 200, "{m:?}");
        assert_eq!(m.crossing_share, 0.0, "{m:?}");
    }
}
