//! The two Gymnasium-style envs: [`AssistEnv`] (the scripted operator and device belong to the
//! env; the action is what the assistance system presents) and [`DirectEnv`] (the action is the
//! pipette command itself, for policies that drive the pipette, e.g. the LSTM alone in the
//! paper's Fig. 8).
//!
//! Observation (both): `[t_s, P_c^top x, y, z (tracked), P_i x, y, z, P_h x, y, z]`, µm and s —
//! what the lab's assistance system sees. Reward (both): −Δt per tick (time is the cost),
//! −1 per attempt classified a collision at that tick, +10 when the task completes.

use microassist_policies::ColourBand;

use crate::agent_envs::{next_spec, tick_reward};
use crate::contract::{BoxSpace, Env, Info, ResetOptions, Step};
use crate::episode::{AssistAction, Episode};
use crate::spec::TaskSpec;
use crate::{EnvError, Vec3};

/// Positions the envs accept and report lie within ±this of the cell's start centre, µm.
pub const WORKSPACE_HALF_UM: f64 = 3000.0;
/// Largest force an assistance action may ask for, N (the haptic device's continuous force).
pub const MAX_ACTION_FORCE_N: f64 = crate::devices::phantom_premium_15hf::CONTINUOUS_FORCE_N;

/// Positions in an observation lie within ±this of the cell's start centre, µm: the workspace
/// plus 2 mm, so a tracked position just outside it still reads.
pub const POSITION_BOUND_UM: f64 = WORKSPACE_HALF_UM + 2000.0;

fn observation_space(time_limit_s: f64) -> BoxSpace {
    let w = POSITION_BOUND_UM;
    BoxSpace::new(&[
        ("t_s", 0.0, time_limit_s + 1.0),
        ("cell_top_x_um", -w, w),
        ("cell_top_y_um", -w, w),
        ("cell_top_z_um", -w, w),
        ("pipette_x_um", -w, w),
        ("pipette_y_um", -w, w),
        ("pipette_z_um", -w, w),
        ("holding_x_um", -w, w),
        ("holding_y_um", -w, w),
        ("holding_z_um", -w, w),
    ])
}

/// Shared lifecycle of both envs.
struct Core {
    spec: TaskSpec,
    episode: Option<Episode>,
    obs_space: BoxSpace,
    next_seed: u64,
    with_operator: bool,
}

impl Core {
    fn new(spec: TaskSpec, with_operator: bool) -> Result<Self, EnvError> {
        spec.validate("<env task>")?;
        Ok(Self {
            obs_space: observation_space(spec.time_limit_s),
            next_seed: spec.seed,
            spec,
            episode: None,
            with_operator,
        })
    }

    fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&ResetOptions>,
    ) -> Result<(Vec<f64>, Info), EnvError> {
        let spec = next_spec(&self.spec, &mut self.next_seed, seed, options);
        let ep = Episode::new(&spec, self.with_operator)?;
        let obs = ep.observation();
        let info = ep.info();
        self.episode = Some(ep);
        Ok((obs, info))
    }

    fn episode(&mut self) -> Result<&mut Episode, EnvError> {
        match self.episode.as_mut() {
            None => Err(EnvError::NotReset),
            Some(e) if e.ended() => Err(EnvError::EpisodeOver),
            Some(e) => Ok(e),
        }
    }

    fn finish_step(&mut self, collisions: u32) -> Result<Step, EnvError> {
        let ep = self.episode.as_ref().ok_or(EnvError::NotReset)?;
        let reward = tick_reward(ep, collisions);
        let mut obs = ep.observation();
        // keep the observation inside its space even if a policy pushed the pipette out
        for (v, (lo, hi)) in obs
            .iter_mut()
            .zip(self.obs_space.low.iter().zip(&self.obs_space.high))
        {
            *v = v.clamp(*lo, *hi);
        }
        Ok(Step {
            obs,
            reward,
            terminated: ep.completed,
            truncated: ep.truncated,
            info: ep.info(),
        })
    }
}

/// The assistance env: the scripted operator (from the task's profile) on its device.
pub struct AssistEnv {
    core: Core,
    act_space: BoxSpace,
}

impl AssistEnv {
    /// An env running `spec`'s operator and device; `reset` picks the seed.
    pub fn new(spec: TaskSpec) -> Result<Self, EnvError> {
        let f = MAX_ACTION_FORCE_N;
        let w = WORKSPACE_HALF_UM;
        Ok(Self {
            core: Core::new(spec, true)?,
            act_space: BoxSpace::new(&[
                ("force_x_n", -f, f),
                ("force_y_n", -f, f),
                ("force_z_n", -f, f),
                ("show_display", 0.0, 1.0),
                ("assistance_position_x_um", -w, w),
                ("assistance_position_y_um", -w, w),
                ("assistance_position_z_um", -w, w),
                ("colour", 0.0, 3.0),
            ]),
        })
    }

    /// Ends the current episode and returns its outcome (metrics, samples, attempts); `None`
    /// before the first reset. The env needs a `reset` afterwards.
    pub fn take_outcome(&mut self) -> Option<crate::TaskOutcome> {
        self.core.episode.take().map(Episode::finish)
    }
}

impl Env for AssistEnv {
    type Action = AssistAction;

    fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&ResetOptions>,
    ) -> Result<(Vec<f64>, Info), EnvError> {
        self.core.reset(seed, options)
    }

    fn step(&mut self, action: &AssistAction) -> Result<Step, EnvError> {
        let finite = action.force_n.iter().all(|v| v.is_finite())
            && action
                .assistance_position_um
                .is_none_or(|p| p.iter().all(|v| v.is_finite()));
        if !finite {
            return Err(EnvError::BadAction(
                "non-finite force or assistance position".into(),
            ));
        }
        let ep = self.core.episode()?;
        ep.set_display(action, &[], None);
        let c = ep.step_operator(action)?;
        self.core.finish_step(c)
    }

    fn observation_space(&self) -> &BoxSpace {
        &self.core.obs_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.act_space
    }

    fn action_from_flat(&self, a: &[f64]) -> Result<AssistAction, EnvError> {
        if !self.act_space.contains(a) {
            return Err(EnvError::BadAction(format!(
                "outside the action space: {a:?}"
            )));
        }
        let colour = match a[7].round() as i64 {
            0 => ColourBand::Red,
            1 => ColourBand::Orange,
            2 => ColourBand::SageGreen,
            _ => ColourBand::Green,
        };
        let show = a[3] >= 0.5;
        Ok(AssistAction {
            force_n: Vec3::new(a[0], a[1], a[2]),
            assistance_position_um: show.then(|| Vec3::new(a[4], a[5], a[6])),
            colour: show.then_some(colour),
        })
    }
}

/// The direct env: the action is the absolute pipette-tip target, µm; no operator.
pub struct DirectEnv {
    core: Core,
    act_space: BoxSpace,
}

impl DirectEnv {
    /// An env for `spec`'s world and start (its operator and device are unused).
    pub fn new(spec: TaskSpec) -> Result<Self, EnvError> {
        let w = WORKSPACE_HALF_UM;
        Ok(Self {
            core: Core::new(spec, false)?,
            act_space: BoxSpace::new(&[
                ("pipette_x_um", -w, w),
                ("pipette_y_um", -w, w),
                ("pipette_z_um", -w, w),
            ]),
        })
    }

    /// What the driving policy sees now (the same as the last observation, typed).
    pub fn controller_input(&self) -> Result<microassist_policies::ControllerInput, EnvError> {
        self.core
            .episode
            .as_ref()
            .map(|e| e.controller_input())
            .ok_or(EnvError::NotReset)
    }

    /// Samples recorded so far in this episode.
    pub fn samples(&self) -> &[microassist_policies::schema::DemoSample] {
        self.core
            .episode
            .as_ref()
            .map_or(&[], |e| e.samples.as_slice())
    }
}

impl Env for DirectEnv {
    type Action = Vec3;

    fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&ResetOptions>,
    ) -> Result<(Vec<f64>, Info), EnvError> {
        self.core.reset(seed, options)
    }

    fn step(&mut self, target: &Vec3) -> Result<Step, EnvError> {
        if !self.act_space.contains(target.as_slice()) {
            return Err(EnvError::BadAction(format!(
                "pipette target outside the workspace: {target:?}"
            )));
        }
        let ep = self.core.episode()?;
        let c = ep.step_direct(*target)?;
        self.core.finish_step(c)
    }

    fn observation_space(&self) -> &BoxSpace {
        &self.core.obs_space
    }

    fn action_space(&self) -> &BoxSpace {
        &self.act_space
    }

    fn action_from_flat(&self, a: &[f64]) -> Result<Vec3, EnvError> {
        if !self.act_space.contains(a) {
            return Err(EnvError::BadAction(format!(
                "outside the action space: {a:?}"
            )));
        }
        Ok(Vec3::new(a[0], a[1], a[2]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DeviceKind;
    use crate::contract::check_env;
    use crate::operator::{default_operators, find_operator};

    fn spec(name: &str, device: DeviceKind) -> TaskSpec {
        let op = find_operator(&default_operators(), name).unwrap();
        TaskSpec {
            time_limit_s: 6.0,
            ..TaskSpec::new(op, device, 150.0, 7)
        }
    }

    #[test]
    fn check_env_passes_on_the_assist_env_with_each_device() {
        for d in [DeviceKind::Joystick, DeviceKind::Haptic] {
            check_env(|| AssistEnv::new(spec("B", d)).unwrap(), 11, 200).unwrap();
        }
    }

    #[test]
    fn check_env_passes_on_the_direct_env() {
        check_env(
            || DirectEnv::new(spec("expert", DeviceKind::Joystick)).unwrap(),
            5,
            60,
        )
        .unwrap();
    }

    #[test]
    fn assist_env_truncates_at_the_time_limit() {
        let mut env = AssistEnv::new(TaskSpec {
            time_limit_s: 1.0,
            ..spec("A", DeviceKind::Joystick)
        })
        .unwrap();
        env.reset(Some(1), None).unwrap();
        let mut n = 0;
        loop {
            let s = env.step(&AssistAction::default()).unwrap();
            n += 1;
            if s.truncated || s.terminated {
                assert!(s.truncated);
                break;
            }
        }
        assert_eq!(n, 25);
        assert!(matches!(
            env.step(&AssistAction::default()),
            Err(EnvError::EpisodeOver)
        ));
    }
}
