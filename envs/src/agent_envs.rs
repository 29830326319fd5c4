//! The two envs of the Python package's Gymnasium environments, typed: [`AssistanceEnv`] (the
//! agent is the assistance system; a scripted operator operates) and [`OperatorEnv`] (the agent
//! is the operator on a device; an assistance condition may run). Both drive the same
//! `Episode` as [`crate::run_task`], so metrics, attempts and rewards come from the benchmark's
//! own code.
//!
//! Rewards (both): −Δt per tick (0.04 s at 25 Hz: time is the cost), −1 per attempt classified
//! a collision at that tick, +10 when the task completes. [`OperatorEnv`] adds the roll progress
//! (the decrease of the polar body's angle to the nearest target this tick, rad) and −1 per
//! damage event of the cell. Termination: the polar body within the target tolerance;
//! truncation: the time limit.

use microassist_policies::{AssistParams, ColourBand, Controller, ControllerOutput, ModelSet};

use crate::assistance::AssistRules;
use crate::condition::Condition;
use crate::contract::{Info, ResetOptions};
use crate::devices::DeviceKind;
use crate::episode::{AssistAction, Episode, TaskOutcome};
use crate::metrics::TaskMetrics;
use crate::spec::{TaskSpec, angle_to_target_rad};
use crate::{EnvError, Vec3};

/// Reward on completing the task.
pub const REWARD_COMPLETE: f64 = 10.0;
/// Reward per attempt classified a collision.
pub const REWARD_COLLISION: f64 = -1.0;
/// Reward per damage event of the cell (operator env).
pub const REWARD_DAMAGE: f64 = -1.0;

/// The colour band as an index: 0 nothing shown, 1 red, 2 orange, 3 sage green, 4 green.
pub fn colour_index(c: Option<ColourBand>) -> u8 {
    match c {
        None => 0,
        Some(ColourBand::Red) => 1,
        Some(ColourBand::Orange) => 2,
        Some(ColourBand::SageGreen) => 3,
        Some(ColourBand::Green) => 4,
    }
}

/// What one step of either env returns besides its observation.
#[derive(Clone, Debug, PartialEq)]
pub struct Transition {
    /// Reward of the step (module docs).
    pub reward: f64,
    /// The polar body reached the target.
    pub terminated: bool,
    /// The time limit was reached.
    pub truncated: bool,
    /// Attempts so far.
    pub info: Info,
}

/// What the assistance env's agent chooses each tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AssistActionKind {
    /// The assistance vector `A(t)`, µm: eq. 6 makes the force, eq. 5 the displayed `P_A`.
    Vector,
    /// The force, N (clamped to `f_max`).
    Force,
}

/// The assistance env's observation: what the controllers get, and the ideal points with a GMM.
#[derive(Clone, Debug, PartialEq)]
pub struct AssistanceObs {
    /// Time, s.
    pub t_s: f64,
    /// Tracked cell top `P_c^top`, µm.
    pub cell_top_um: Vec3,
    /// Encoder pipette tip `P_i`, µm.
    pub pipette_um: Vec3,
    /// Encoder holding pipette `P_h`, µm.
    pub holding_um: Vec3,
    /// The ideal points (eq. 1) at this tick, µm; empty without a GMM.
    pub ideal_points_um: Vec<Vec3>,
    /// The ideal point nearest `P_i`, µm (`P_i` itself without a GMM).
    pub nearest_ideal_um: Vec3,
    /// `A(t)` of the reference condition at this tick, µm (zero without one): returning it as
    /// the action reproduces that condition.
    pub reference_assistance_um: Vec3,
}

/// The assistance env: a scripted operator on the condition's device; each tick the agent
/// returns `A(t)` (or the force), which [`AssistRules`] turn into the force on the hand and the
/// display. With a reference condition ((b), (c) or GMM-only), that condition's own controller
/// runs beside the agent on the same inputs: its `A(t)` is in the observation, and its network's
/// out-of-range ticks count into the metrics as in [`crate::run_task`].
pub struct AssistanceEnv {
    spec: TaskSpec,
    models: Option<ModelSet>,
    params: AssistParams,
    reference: Option<Condition>,
    kind: AssistActionKind,
    next_seed: u64,
    keep: bool,
    run: Option<AssistRun>,
}

struct AssistRun {
    episode: Episode,
    rules: AssistRules,
    reference: Option<Box<dyn Controller>>,
    /// The reference controller's output for the current tick.
    pending: Option<ControllerOutput>,
    last: Option<ControllerOutput>,
}

impl AssistanceEnv {
    /// An env running `spec`'s operator and device. `models`: the GMM draws the ideal points
    /// (unless the reference is (b), whose display has none); `reference`: a condition that
    /// needs models, run beside the agent.
    pub fn new(
        spec: TaskSpec,
        models: Option<ModelSet>,
        reference: Option<Condition>,
        params: AssistParams,
        kind: AssistActionKind,
    ) -> Result<Self, EnvError> {
        spec.validate("<env task>")?;
        if let Some(c) = reference {
            if !c.needs_models() || c == Condition::External {
                return Err(crate::error::invalid(
                    "<env>",
                    "condition",
                    format!("the reference condition must be b, c or gmm_only, not {c}"),
                ));
            }
            // build once to refuse missing or mismatched models here rather than at reset
            c.controller(models.as_ref(), &params)?;
        }
        AssistRules::new(params.clone(), None)?;
        Ok(Self {
            next_seed: spec.seed,
            spec,
            models,
            params,
            reference,
            kind,
            keep: false,
            run: None,
        })
    }

    /// The same env (task, models, reference, parameters, action) with its seed sequence
    /// starting at `seed`, and no episode: what [`Self::new`] would build with that seed, without
    /// checking and loading everything again (a vector env's members).
    pub fn with_seed(&self, seed: u64) -> Self {
        let mut spec = self.spec.clone();
        spec.seed = seed;
        Self {
            spec,
            models: self.models.clone(),
            params: self.params.clone(),
            reference: self.reference,
            kind: self.kind,
            next_seed: seed,
            keep: self.keep,
            run: None,
        }
    }

    /// Number of ideal points in the observation (the GMM's components; 0 without one).
    pub fn ideal_point_count(&self) -> usize {
        if self.uses_gmm() {
            self.models.as_ref().map_or(0, |m| m.gmm.means().count())
        } else {
            0
        }
    }

    fn uses_gmm(&self) -> bool {
        self.models.is_some() && self.reference != Some(Condition::B)
    }

    /// The task (its time limit, device, world).
    pub fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    /// The assistance parameters the env applies (the force and display rules).
    pub fn params(&self) -> &AssistParams {
        &self.params
    }

    /// What the agent chooses.
    pub fn action_kind(&self) -> AssistActionKind {
        self.kind
    }

    /// Starts an episode; `seed` `None` continues the env's own seed sequence.
    pub fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&ResetOptions>,
    ) -> Result<(AssistanceObs, Info), EnvError> {
        let spec = next_spec(&self.spec, &mut self.next_seed, seed, options);
        let mut episode = Episode::new(&spec, true)?;
        if self.keep {
            episode.keep_scene();
        }
        let gmm = if self.uses_gmm() {
            self.models.as_ref().map(|m| m.gmm.clone())
        } else {
            None
        };
        let mut rules = AssistRules::new(self.params.clone(), gmm)?;
        let first = episode.controller_input();
        rules.reset(&first);
        episode.set_ideal_spread(Some(self.params.d2_um));
        let mut reference = match self.reference {
            Some(c) => c.controller(self.models.as_ref(), &self.params)?,
            None => None,
        };
        if let Some(r) = reference.as_mut() {
            r.reset(&first);
        }
        let mut run = AssistRun {
            episode,
            rules,
            reference,
            pending: None,
            last: None,
        };
        run.look();
        let obs = run.observation();
        let info = run.episode.info();
        self.run = Some(run);
        Ok((obs, info))
    }

    /// One tick: `action` is `A(t)` in µm or the force in N (by [`AssistActionKind`]).
    pub fn step(&mut self, action: &Vec3) -> Result<(AssistanceObs, Transition), EnvError> {
        let kind = self.kind;
        let run = live(&mut self.run)?;
        let input = run.episode.controller_input();
        let out = match kind {
            AssistActionKind::Vector => run.rules.apply(&input, action),
            AssistActionKind::Force => run.rules.apply_force(&input, action),
        };
        // Out of the network's range: the reference's inputs (the rules have no network).
        if run.pending.take().is_some_and(|r| r.inputs_out_of_range) {
            run.episode.count_out_of_distribution();
        }
        let shown = run
            .episode
            .present(out, run.rules.ideal_points_um(), self.keep);
        run.last = Some(out);
        let collisions = run.episode.step_operator(&shown)?;
        if !run.episode.ended() {
            run.look();
        }
        let t = transition(&run.episode, collisions, 0.0);
        Ok((run.observation(), t))
    }

    /// The metrics the episode has now (its final metrics once it ended).
    pub fn metrics(&self) -> Result<TaskMetrics, EnvError> {
        metrics_of(&self.run)
    }

    /// Keep every tick's world report and assistance output of the episodes reset from now on,
    /// for [`Self::take_outcome`] (a recording).
    pub fn keep_scenes(&mut self, keep: bool) {
        self.keep = keep;
    }

    /// Ends the current episode into its task and outcome (with the scene and outputs when
    /// [`Self::keep_scenes`] was on at its reset); the env needs a reset afterwards.
    pub fn take_outcome(&mut self) -> Option<(TaskSpec, TaskOutcome)> {
        self.run.take().map(|r| r.into_outcome())
    }

    /// The force and displayed assistance of the last step (`None` before the first step).
    pub fn last_output(&self) -> Option<ControllerOutput> {
        self.run.as_ref().and_then(|r| r.last)
    }

    /// The ground truth of the last tick, for rendering.
    pub fn scene(&self) -> Option<&microassist_sim::TickReport> {
        self.run.as_ref().map(|r| r.episode().report())
    }
}

impl AssistRun {
    /// This tick's ideal points and the reference's output.
    fn look(&mut self) {
        let input = self.episode.controller_input();
        self.rules.observe(&input);
        self.pending = self.reference.as_mut().map(|r| r.step(&input));
    }

    fn observation(&self) -> AssistanceObs {
        let i = self.episode.controller_input();
        let ideal = self.rules.ideal_points_um().to_vec();
        let nearest = microassist_policies::equations::nearest(&ideal, &i.pipette_um)
            .and_then(|k| ideal.get(k).copied())
            .unwrap_or(i.pipette_um);
        AssistanceObs {
            t_s: i.t_s,
            cell_top_um: i.cell_top_um,
            pipette_um: i.pipette_um,
            holding_um: i.holding_um,
            ideal_points_um: ideal,
            nearest_ideal_um: nearest,
            reference_assistance_um: self.pending.map_or(Vec3::zeros(), |o| o.assistance_um),
        }
    }
}

/// The operator env's observation: what a person at the rig has.
#[derive(Clone, Debug, PartialEq)]
pub struct OperatorObs {
    /// Time, s.
    pub t_s: f64,
    /// The tracker's cell top, µm (one frame late, with noise).
    pub cell_top_um: Vec3,
    /// The tracker's polar-body angle θ, rad (0 at +y, π/2 at +z; targets 0 and π).
    pub polar_body_angle_rad: f64,
    /// The pipette tip (encoders), µm.
    pub pipette_um: Vec3,
    /// The holding pipette (encoders), µm.
    pub holding_um: Vec3,
    /// The display's `A(t)` in the image plane, µm (zero when nothing is shown).
    pub assistance_xy_um: [f64; 2],
    /// The display's nearest ideal point in the image plane, µm (the tip's x, y when none).
    pub nearest_ideal_xy_um: [f64; 2],
    /// The colour band shown ([`colour_index`]).
    pub colour: u8,
    /// The force the device applies to the hand, N (zero on the joystick).
    pub force_n: Vec3,
}

/// The operator env: the agent commands the device (module docs); `condition` (a) shows
/// nothing and pushes nothing, (b)/(c)/GMM-only run their controller on the agent's pipette.
pub struct OperatorEnv {
    spec: TaskSpec,
    models: Option<ModelSet>,
    params: AssistParams,
    condition: Condition,
    next_seed: u64,
    keep: bool,
    run: Option<OperatorRun>,
}

struct OperatorRun {
    episode: Episode,
    controller: Option<Box<dyn Controller>>,
    action: AssistAction,
}

impl OperatorEnv {
    /// `spec`'s device driven by the agent with `spec`'s operator's hand on it, under
    /// `condition`'s assistance (models needed for all but (a)).
    pub fn new(
        spec: TaskSpec,
        condition: Condition,
        models: Option<ModelSet>,
        params: AssistParams,
    ) -> Result<Self, EnvError> {
        spec.validate("<env task>")?;
        if condition == Condition::External {
            return Err(crate::error::invalid(
                "<env>",
                "condition",
                "the operator env runs a, b, c or gmm_only",
            ));
        }
        condition.controller(models.as_ref(), &params)?;
        Ok(Self {
            next_seed: spec.seed,
            spec,
            models,
            params,
            condition,
            keep: false,
            run: None,
        })
    }

    /// The task.
    pub fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    /// The assistance parameters the env's controller runs with.
    pub fn params(&self) -> &AssistParams {
        &self.params
    }

    /// The device the agent commands.
    pub fn device(&self) -> DeviceKind {
        self.spec.device
    }

    /// Starts an episode.
    pub fn reset(
        &mut self,
        seed: Option<u64>,
        options: Option<&ResetOptions>,
    ) -> Result<(OperatorObs, Info), EnvError> {
        let spec = next_spec(&self.spec, &mut self.next_seed, seed, options);
        let mut episode = Episode::new_agent_operated(&spec)?;
        if self.keep {
            episode.keep_scene();
        }
        let mut controller = self
            .condition
            .controller(self.models.as_ref(), &self.params)?;
        if let Some(c) = controller.as_mut() {
            c.reset(&episode.controller_input());
            episode.set_ideal_spread(c.params().map(|p| p.d2_um));
        }
        let mut run = OperatorRun {
            episode,
            controller,
            action: AssistAction::default(),
        };
        run.assist(self.keep);
        let obs = run.observation();
        let info = run.episode.info();
        self.run = Some(run);
        Ok((obs, info))
    }

    /// One tick with the device `command`: joystick deflection (each axis in [−1, 1]) or the
    /// hand's stylus reference position, mm.
    pub fn step(&mut self, command: &Vec3) -> Result<(OperatorObs, Transition), EnvError> {
        if !command.iter().all(|v| v.is_finite()) {
            return Err(EnvError::BadAction("non-finite device command".into()));
        }
        let keep = self.keep;
        let run = live(&mut self.run)?;
        let before = angle_to_target_rad(run.episode.report().polar_body_angle_rad);
        let collisions = run.episode.step_device(command, &run.action.force_n)?;
        let after = angle_to_target_rad(run.episode.report().polar_body_angle_rad);
        let damage = f64::from(run.episode.report().damage_events);
        if !run.episode.ended() {
            run.assist(keep);
        }
        let extra = (before - after) + REWARD_DAMAGE * damage;
        let t = transition(&run.episode, collisions, extra);
        Ok((run.observation(), t))
    }

    /// The metrics the episode has now (its final metrics once it ended).
    pub fn metrics(&self) -> Result<TaskMetrics, EnvError> {
        metrics_of(&self.run)
    }

    /// Keep every tick's world report and assistance output of the episodes reset from now on,
    /// for [`Self::take_outcome`] (a recording).
    pub fn keep_scenes(&mut self, keep: bool) {
        self.keep = keep;
    }

    /// Ends the current episode into its task and outcome (with the scene and outputs when
    /// [`Self::keep_scenes`] was on at its reset); the env needs a reset afterwards.
    pub fn take_outcome(&mut self) -> Option<(TaskSpec, TaskOutcome)> {
        self.run.take().map(|r| r.into_outcome())
    }

    /// The ground truth of the last tick, for rendering.
    pub fn scene(&self) -> Option<&microassist_sim::TickReport> {
        self.run.as_ref().map(|r| r.episode().report())
    }

    /// The microscope frame of the last tick ([`crate::brightfield::render`]: FRAME_PX² grey
    /// levels, row 0 at +y), or `None` before the first reset. Allocates: not for the control
    /// path.
    pub fn microscope_frame(&self) -> Option<Vec<u8>> {
        self.run.as_ref().map(|r| r.episode().microscope_frame())
    }
}

impl OperatorRun {
    /// The condition's controller on this tick's input: the display and the force of the next
    /// step.
    fn assist(&mut self, keep: bool) {
        let Some(c) = self.controller.as_mut() else {
            return;
        };
        let out = c.step(&self.episode.controller_input());
        self.action = self.episode.present(out, c.ideal_points_um(), keep);
    }

    fn observation(&self) -> OperatorObs {
        let r = self.episode.reading();
        let i = self.episode.controller_input();
        let d = self.episode.display();
        let shown = self.controller.is_some();
        let nearest = d
            .nearest
            .and_then(|k| d.ideal_points_xy_um.get(k).copied())
            .unwrap_or([i.pipette_um.x, i.pipette_um.y]);
        OperatorObs {
            t_s: i.t_s,
            cell_top_um: r.cell_top_um,
            polar_body_angle_rad: r.polar_body_angle_rad,
            pipette_um: i.pipette_um,
            holding_um: i.holding_um,
            assistance_xy_um: d.assistance_xy_um.filter(|_| shown).unwrap_or([0.0; 2]),
            nearest_ideal_xy_um: nearest,
            colour: if shown { colour_index(d.colour) } else { 0 },
            force_n: self.episode.feel().map_or(Vec3::zeros(), |f| f.force_n),
        }
    }
}

/// The spec of the next episode: `seed` or the env's sequence, with the reset's options (every
/// env's reset).
pub(crate) fn next_spec(
    base: &TaskSpec,
    next_seed: &mut u64,
    seed: Option<u64>,
    options: Option<&ResetOptions>,
) -> TaskSpec {
    let mut spec = base.clone();
    spec.seed = seed.unwrap_or(*next_seed);
    *next_seed = spec.seed.wrapping_add(1);
    if let Some(o) = options {
        if let Some(h) = o.initial_height_um {
            spec.initial_height_um = h;
        }
        if let Some(xy) = o.initial_offset_xy_um {
            spec.initial_offset_xy_um = xy;
        }
    }
    spec
}

fn live<R: HasEpisode>(run: &mut Option<R>) -> Result<&mut R, EnvError> {
    match run.as_mut() {
        None => Err(EnvError::NotReset),
        Some(r) if r.episode().ended() => Err(EnvError::EpisodeOver),
        Some(r) => Ok(r),
    }
}

fn metrics_of<R: HasEpisode>(run: &Option<R>) -> Result<TaskMetrics, EnvError> {
    Ok(run
        .as_ref()
        .ok_or(EnvError::NotReset)?
        .episode()
        .metrics_now())
}

trait HasEpisode {
    fn episode(&self) -> &Episode;
    fn into_outcome(self) -> (TaskSpec, TaskOutcome);
}

impl HasEpisode for AssistRun {
    fn episode(&self) -> &Episode {
        &self.episode
    }
    fn into_outcome(self) -> (TaskSpec, TaskOutcome) {
        let ideal = self.rules.ideal_points_um().to_vec();
        let spec = self.episode.spec.clone();
        let mut out = self.episode.finish();
        out.ideal_points_um = ideal;
        (spec, out)
    }
}

impl HasEpisode for OperatorRun {
    fn episode(&self) -> &Episode {
        &self.episode
    }
    fn into_outcome(self) -> (TaskSpec, TaskOutcome) {
        let ideal = self
            .controller
            .as_ref()
            .map_or(Vec::new(), |c| c.ideal_points_um().to_vec());
        let spec = self.episode.spec.clone();
        let mut out = self.episode.finish();
        out.ideal_points_um = ideal;
        (spec, out)
    }
}

/// Every env's reward of a tick of `ep` in which `collisions` attempts were classified
/// collisions: −Δt (time is the cost), [`REWARD_COLLISION`] per collision, [`REWARD_COMPLETE`]
/// when the task completed.
pub(crate) fn tick_reward(ep: &Episode, collisions: u32) -> f64 {
    let dt = 1.0 / ep.spec.sim.control_hz;
    let mut reward = -dt + REWARD_COLLISION * f64::from(collisions);
    if ep.completed {
        reward += REWARD_COMPLETE;
    }
    reward
}

fn transition(ep: &Episode, collisions: u32, extra: f64) -> Transition {
    Transition {
        reward: tick_reward(ep, collisions) + extra,
        terminated: ep.completed,
        truncated: ep.truncated,
        info: ep.info(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Detail, default_operators, find_operator, run_task};
    use microassist_policies::synthetic_models;

    fn spec(op: &str, c: Condition, limit: f64) -> TaskSpec {
        let op = find_operator(&default_operators(), op).unwrap();
        TaskSpec {
            time_limit_s: limit,
            ..TaskSpec::new(op, c.device(), -150.0, 9)
        }
    }

    /// Returning the reference's own `A(t)` each tick is condition (b) / (c) itself: same
    /// samples, same metrics (out-of-range ticks included) as `run_task`.
    #[test]
    fn assistance_env_returning_the_reference_vector_reproduces_run_task() {
        let models = synthetic_models(4);
        for c in [Condition::B, Condition::C, Condition::GmmOnly] {
            let s = spec("B", c, 5.0);
            let params = AssistParams::default();
            let mut ctl = c.controller(Some(&models), &params).unwrap().unwrap();
            let want = run_task(&s, Some(ctl.as_mut()), Detail::Samples).unwrap();
            let mut env = AssistanceEnv::new(
                s.clone(),
                Some(models.clone()),
                Some(c),
                params,
                AssistActionKind::Vector,
            )
            .unwrap();
            let (mut obs, _) = env.reset(Some(s.seed), None).unwrap();
            let mut n = 0;
            loop {
                let (o, t) = env.step(&obs.reference_assistance_um).unwrap();
                obs = o;
                n += 1;
                if t.terminated || t.truncated {
                    break;
                }
            }
            assert_eq!(n + 1, want.samples.len(), "{c}");
            assert_eq!(env.metrics().unwrap(), want.metrics, "{c}");
        }
    }

    /// A copy with another seed runs the episodes of an env built with that seed.
    #[test]
    fn an_env_with_another_seed_is_the_env_built_with_it() {
        let models = synthetic_models(2);
        let build = |seed: u64| {
            let s = TaskSpec {
                seed,
                ..spec("D", Condition::C, 2.0)
            };
            AssistanceEnv::new(
                s,
                Some(models.clone()),
                Some(Condition::C),
                AssistParams::default(),
                AssistActionKind::Vector,
            )
            .unwrap()
        };
        let run = |env: &mut AssistanceEnv| {
            let (mut obs, _) = env.reset(None, None).unwrap();
            let mut seen = vec![obs.clone()];
            loop {
                let (o, t) = env.step(&obs.reference_assistance_um).unwrap();
                obs = o;
                seen.push(obs.clone());
                if t.terminated || t.truncated {
                    break;
                }
            }
            (seen, env.metrics().unwrap())
        };
        let mut copy = build(1).with_seed(7);
        let mut built = build(7);
        let (a, b) = (run(&mut copy), run(&mut built));
        assert_eq!(a, b);
        assert_ne!(
            a.0[0],
            run(&mut build(1)).0[0],
            "another seed, another start"
        );
    }

    #[test]
    fn operator_env_runs_each_device_and_refuses_steps_out_of_order() {
        let models = synthetic_models(2);
        for c in [Condition::A, Condition::C] {
            let mut env = OperatorEnv::new(
                spec("C", c, 1.0),
                c,
                Some(models.clone()),
                AssistParams::default(),
            )
            .unwrap();
            assert!(matches!(env.step(&Vec3::zeros()), Err(EnvError::NotReset)));
            assert!(env.microscope_frame().is_none());
            let (o0, _) = env.reset(Some(3), None).unwrap();
            let frame0 = env.microscope_frame().unwrap();
            assert_eq!(frame0.len(), crate::brightfield::FRAME_PX.pow(2));
            let cmd = match env.device() {
                DeviceKind::Joystick => Vec3::new(0.0, 0.0, -1.0),
                DeviceKind::Haptic => Vec3::new(0.0, 0.0, -20.0),
            };
            let mut n = 0;
            let last = loop {
                let (o, t) = env.step(&cmd).unwrap();
                assert!(t.reward.is_finite());
                n += 1;
                if t.truncated || t.terminated {
                    break o;
                }
            };
            assert_eq!(n, 25, "1 s at 25 Hz");
            assert!(
                last.pipette_um.z < o0.pipette_um.z - 5.0,
                "{c}: the tip went down"
            );
            assert_eq!(last.colour == 0, c == Condition::A);
            assert_ne!(
                env.microscope_frame().unwrap(),
                frame0,
                "the tip moved in the frame"
            );
            assert!(matches!(env.step(&cmd), Err(EnvError::EpisodeOver)));
            let (again, _) = env.reset(Some(3), None).unwrap();
            assert_eq!(again, o0, "same seed, same start");
        }
    }
}
