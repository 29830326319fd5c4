//! One episode: the world, the sensors, the scripted operator on their device and, optionally,
//! an assistance controller, ticked from the start to completion or the time limit
//! ([`run_task`]); the gym envs drive the same `Episode`.

use microassist_policies::schema::{ContactLabel, DemoSample};
use microassist_policies::{ColourBand, Controller, ControllerInput, ControllerOutput};
use microassist_sim::{Command, ContactClass, SceneInit, SimConfig, TickReport, World};

use crate::attempts::{Attempt, AttemptTracker};
use crate::contract::Info;
use crate::devices::{DeviceKind, HapticStylus, Joystick, MANIPULATOR_TOP_SPEED_UM_S, Manipulator};
use crate::metrics::{MetricsAccumulator, TaskMetrics};
use crate::operator::{HandFeel, Percept, ScriptedOperator};
use crate::sensors::{CameraTracker, Display, Encoders, Microscope, TrackerReading, Truth};
use crate::spec::{TaskSpec, angle_to_target_rad, polar_body_start_deg, rng_for, stream};
use crate::{EnvError, Vec3};

/// Clearance of every start from the cell, µm: the needle's surface at least this far from the
/// zona. A start height is the tip's height over the cell top (0 µm: the tip level with the top);
/// where that would put the needle nearer the cell than this (0 µm, whose rounded 8 µm tip
/// would otherwise dip ~4 µm into the top, and −150 µm under a cell larger than ~146 µm), the
/// tip is moved away from the cell along z until it is this far clear. 1 µm: just over a pixel
/// at 10× (0.65 µm/px), so "level with the top, not touching" as a person sets it.
pub const START_CLEARANCE_UM: f64 = 1.0;

/// The distance from the cell (a sphere of the configured radius at the origin) to the surface
/// of the needle whose tip end is at `tip_um`, µm (negative: overlapping). The needle is the
/// sim's: a cone of half-angle `needle_taper_half_angle_deg` along +x from the tip, rounded by
/// half the tip diameter.
pub fn needle_gap_um(sim: &SimConfig, tip_um: &Vec3) -> f64 {
    let b = 0.5 * sim.tip_diameter_um;
    let (sin, cos) = sim.needle_taper_half_angle_deg.to_radians().sin_cos();
    // the core cone's apex one border radius behind the tip end, axis +x
    let apex = tip_um + Vec3::new(b, 0.0, 0.0);
    let v = -apex; // from the apex to the cell centre
    let s = v.x;
    let rho = (v.y * v.y + v.z * v.z).sqrt();
    let along = s * cos + rho * sin;
    let core = if along < 0.0 {
        v.norm()
    } else {
        rho * cos - s * sin
    };
    core - b - sim.radius_um()
}

/// Where the tip starts for a start `height_um` over the cell top and an offset `xy_um` from the
/// cell centre (cell centre at the origin): at `(x, y, R + height)`, moved along z away from the
/// cell (up for heights ≥ 0, down below) until the needle is [`START_CLEARANCE_UM`] clear.
pub fn start_tip_um(sim: &SimConfig, height_um: f64, xy_um: [f64; 2]) -> Vec3 {
    let r = sim.radius_um();
    let at = |z: f64| Vec3::new(xy_um[0], xy_um[1], z);
    let z0 = r + height_um;
    if needle_gap_um(sim, &at(z0)) >= START_CLEARANCE_UM {
        return at(z0);
    }
    // bisect between z0 and a height certainly clear (beyond the cell by its diameter)
    let dir = if height_um >= 0.0 { 1.0 } else { -1.0 };
    let (mut near, mut far) = (z0, z0 + dir * (2.0 * r + sim.tip_diameter_um + 10.0));
    for _ in 0..60 {
        let mid = 0.5 * (near + far);
        if needle_gap_um(sim, &at(mid)) >= START_CLEARANCE_UM {
            far = mid;
        } else {
            near = mid;
        }
    }
    at(far)
}

/// Everything a task produced.
#[derive(Clone, Debug)]
pub struct TaskOutcome {
    /// The metrics.
    pub metrics: TaskMetrics,
    /// One sample per tick (tracked `P_c^top`, encoder `P_i`, `P_h`, phase, contact), from t = 0.
    pub samples: Vec<DemoSample>,
    /// The classified attempts.
    pub attempts: Vec<Attempt>,
    /// Controller output per tick (conditions (b), (c), gmm_only), aligned with `samples`.
    pub outputs: Vec<ControllerOutput>,
    /// Polar-body angle at the start, degrees.
    pub polar_body_start_deg: f64,
    /// Times the operator found their above/below belief wrong.
    pub side_reversals: u32,
    /// The world's full report per tick from t = 0 (cell pose, polar body, both pipettes,
    /// contacts), aligned with `samples`; filled only with [`Detail::Scene`], else empty.
    pub scene: Vec<TickReport>,
    /// The controller's ideal trajectory points at the end of the task, µm (empty for (a) and
    /// controllers without them); filled only with [`Detail::Scene`].
    pub ideal_points_um: Vec<Vec3>,
}

/// What the assistance system hands the operator each tick (the assistance env's action).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct AssistAction {
    /// Force on the hand, N (haptic device only; clamped to the device limit).
    pub force_n: Vec3,
    /// Displayed assistance position `P_A`, if any.
    pub assistance_position_um: Option<Vec3>,
    /// Displayed colour, if any.
    pub colour: Option<ColourBand>,
}

impl AssistAction {
    /// The action of a controller's output.
    pub fn from_output(o: &ControllerOutput) -> Self {
        Self {
            force_n: o.force_n,
            assistance_position_um: Some(o.assistance_position_um),
            colour: o.colour,
        }
    }
}

enum Hand {
    Joystick(Joystick),
    /// The stylus and the manipulator that carries the pipette where it points.
    Haptic(HapticStylus, Manipulator),
}

/// The running task: world, sensors, operator and device, attempts and metrics. Both envs and
/// [`run_task`] drive it.
pub(crate) struct Episode {
    pub(crate) spec: TaskSpec,
    world: World,
    tracker: CameraTracker,
    encoders: Encoders,
    microscope: Microscope,
    operator: Option<ScriptedOperator>,
    hand: Option<Hand>,
    attempts: AttemptTracker,
    acc: MetricsAccumulator,
    pub(crate) samples: Vec<DemoSample>,
    pub(crate) outputs: Vec<ControllerOutput>,
    reading: TrackerReading,
    start_tip: Vec3,
    pub(crate) completed: bool,
    pub(crate) truncated: bool,
    theta0_deg: f64,
    display: Display,
    /// What the hand felt at the end of the last tick (haptic stylus only).
    feel: Option<HandFeel>,
    /// Radius of the circle the display draws around each ideal point (the controller's d2), µm.
    ideal_spread_um: Option<f64>,
    direct_target: Vec3,
    /// Per-tick world reports, kept only when recording (see [`Detail::Scene`]).
    scene: Option<Vec<TickReport>>,
}

fn truth_of(r: &TickReport, radius: f64) -> Truth {
    Truth {
        t_s: r.t_s,
        cell_centre_um: r.cell_centre_um,
        cell_top_um: r.cell_top_um,
        cell_radius_um: radius,
        polar_body_angle_rad: r.polar_body_angle_rad,
        tip_um: r.tip_um,
        holding_um: r.holding_um,
    }
}

fn contact_label(r: &TickReport) -> ContactLabel {
    if r.contact(ContactClass::Tip).is_some() {
        ContactLabel::Tip
    } else if r.contact(ContactClass::Belly).is_some() {
        ContactLabel::Belly
    } else {
        ContactLabel::None
    }
}

impl Episode {
    /// Builds the task's world and people. `with_operator`: false for the direct env (a policy
    /// drives the pipette).
    pub(crate) fn new(spec: &TaskSpec, with_operator: bool) -> Result<Self, EnvError> {
        spec.validate("<task>")?;
        let r = spec.sim.radius_um();
        let theta0 = polar_body_start_deg(spec.seed);
        let tip = start_tip_um(&spec.sim, spec.initial_height_um, spec.initial_offset_xy_um);
        let world = World::new(
            spec.sim.clone(),
            &SceneInit {
                polar_body_angle_deg: theta0,
                tip_um: tip,
            },
        )?;
        let report = world.report().clone();
        let truth = truth_of(&report, r);
        let mut tracker = CameraTracker::new(
            spec.env.tracker.clone(),
            rng_for(spec.seed, stream::TRACKER),
        );
        let reading = tracker.observe(&truth);
        let (operator, hand) = if with_operator {
            let op =
                ScriptedOperator::new(spec.operator.clone(), rng_for(spec.seed, stream::OPERATOR));
            (Some(op), Some(hand_for(spec, tip)))
        } else {
            (None, None)
        };
        let attempts = AttemptTracker::new(spec.env.attempts.clone(), with_operator, &report);
        let cap = (spec.time_limit_s * spec.sim.control_hz).ceil() as usize + 1;
        let mut ep = Self {
            spec: spec.clone(),
            microscope: Microscope::focused_on(&report.cell_centre_um),
            world,
            tracker,
            encoders: Encoders,
            operator,
            hand,
            attempts,
            acc: MetricsAccumulator::default(),
            samples: Vec::with_capacity(cap),
            outputs: Vec::new(),
            reading,
            start_tip: tip,
            completed: false,
            truncated: false,
            theta0_deg: theta0,
            display: Display::default(),
            feel: None,
            ideal_spread_um: None,
            direct_target: tip,
            scene: None,
        };
        ep.record_sample();
        Ok(ep)
    }

    fn record_sample(&mut self) {
        let r = self.world.report();
        if let Some(scene) = self.scene.as_mut() {
            scene.push(r.clone());
        }
        let truth = truth_of(r, self.spec.sim.radius_um());
        let (p_i, p_h) = self.encoders.read(&truth);
        let phase = self.operator.as_ref().map(|o| o.phase().label().to_owned());
        self.samples.push(DemoSample {
            t_s: r.t_s,
            cell_top_um: self.reading.cell_top_um,
            pipette_um: p_i,
            holding_um: p_h,
            phase,
            contact: Some(contact_label(r)),
            polar_body_angle_rad: Some(self.reading.polar_body_angle_rad),
        });
    }

    /// What the lab's assistance system sees now.
    pub(crate) fn controller_input(&self) -> ControllerInput {
        let r = self.world.report();
        let truth = truth_of(r, self.spec.sim.radius_um());
        let (p_i, p_h) = self.encoders.read(&truth);
        ControllerInput {
            t_s: r.t_s,
            cell_top_um: self.reading.cell_top_um,
            pipette_um: p_i,
            holding_um: p_h,
        }
    }

    /// The observation vector: `[t_s, P_c^top (tracked) xyz, P_i xyz, P_h xyz]`.
    pub(crate) fn observation(&self) -> Vec<f64> {
        let i = self.controller_input();
        vec![
            i.t_s,
            i.cell_top_um.x,
            i.cell_top_um.y,
            i.cell_top_um.z,
            i.pipette_um.x,
            i.pipette_um.y,
            i.pipette_um.z,
            i.holding_um.x,
            i.holding_um.y,
            i.holding_um.z,
        ]
    }

    pub(crate) fn info(&self) -> Info {
        let a = self.attempts.attempts();
        let count = |c| a.iter().filter(|x| x.class == c).count() as u32;
        Info {
            polar_body_angle_rad: self.world.report().polar_body_angle_rad,
            attempts: a.len() as u32,
            successes: count(crate::AttemptClass::Success),
            collisions: count(crate::AttemptClass::Collision),
            misses: count(crate::AttemptClass::Miss),
            completed: self.completed,
        }
    }

    pub(crate) fn ended(&self) -> bool {
        self.completed || self.truncated
    }

    /// Draws the display from an assistance action and the controller's ideal points (with the
    /// spread [`Self::ideal_spread_um`]), the nearest highlighted.
    pub(crate) fn set_display(
        &mut self,
        action: &AssistAction,
        ideal: &[Vec3],
        nearest: Option<usize>,
    ) {
        let p_i = self.world.report().tip_um;
        self.display.draw(
            &p_i,
            action.assistance_position_um,
            action.colour,
            ideal,
            self.ideal_spread_um,
            nearest,
        );
    }

    /// One tick with the scripted operator on the device; `action` is what the assistance system
    /// presents. Returns (closed collisions this tick).
    pub(crate) fn step_operator(&mut self, action: &AssistAction) -> Result<u32, EnvError> {
        let dt = 1.0 / self.spec.sim.control_hz;
        let r = self.world.report();
        let t0 = r.t_s;
        let truth = truth_of(r, self.spec.sim.radius_um());
        let image = self.microscope.image(&truth);
        let shows = action.assistance_position_um.is_some();
        let (Some(op), Some(hand)) = (self.operator.as_mut(), self.hand.as_mut()) else {
            return Err(EnvError::BadAction(
                "this env has no operator; use the direct env's step".into(),
            ));
        };
        let percept = Percept {
            image: &image,
            display: if shows { Some(&self.display) } else { None },
            hand: self.feel,
        };
        let tip = match hand {
            Hand::Joystick(j) => {
                op.tick(t0, &percept, j.config().max_speed());
                let v = (op.intent_um(t0 + dt) - op.intent_um(t0)) / dt;
                let tremor = op.tremor_mean_mm(t0, t0 + dt) / j.config().half_travel_mm;
                let d = j.deflection_for(&v) + tremor;
                j.update(d, dt)
            }
            Hand::Haptic(h, m) => {
                // position control: Fitts' law sets the movement time, and the manipulator's top
                // speed, which the person sees the pipette keep to, bounds it
                op.tick(t0, &percept, Vec3::repeat(MANIPULATOR_TOP_SPEED_UM_S));
                let scale = h.config().um_per_mm;
                let op = &*op;
                let reference = |t| op.intent_um(t) / scale + op.tremor_mm(t);
                let target = h.update(t0, dt, &action.force_n, reference);
                self.feel = Some(HandFeel {
                    force_n: h.applied_force_n(&action.force_n),
                    deflection_um: h.deflection_um(&reference(t0 + dt)),
                });
                m.follow(&target, dt)
            }
        };
        let open = op.attempt_open();
        self.advance(tip, open)
    }

    /// An episode whose device an agent drives (the operator env): `spec`'s device with the hand
    /// of `spec`'s operator profile on it (its impedance is what the assistance force pushes
    /// against); no scripted operator, attempts are contact episodes.
    pub(crate) fn new_agent_operated(spec: &TaskSpec) -> Result<Self, EnvError> {
        let mut ep = Self::new(spec, false)?;
        ep.hand = Some(hand_for(spec, ep.start_tip));
        Ok(ep)
    }

    /// One tick where an agent commands the device: the joystick's deflection (each axis in
    /// [−1, 1], dimensionless) or, on the haptic device, the position the hand holds the stylus
    /// toward, mm from the stylus origin (the hand's reference; the device's `force_n` pushes
    /// the stylus off it). Returns the collisions closed this tick.
    pub(crate) fn step_device(&mut self, command: &Vec3, force_n: &Vec3) -> Result<u32, EnvError> {
        let dt = 1.0 / self.spec.sim.control_hz;
        let t0 = self.world.report().t_s;
        let tip = match self.hand.as_mut() {
            Some(Hand::Joystick(j)) => j.update(*command, dt),
            Some(Hand::Haptic(h, m)) => {
                let target = h.update(t0, dt, force_n, |_| *command);
                self.feel = Some(HandFeel {
                    force_n: h.applied_force_n(force_n),
                    deflection_um: h.deflection_um(command),
                });
                m.follow(&target, dt)
            }
            None => {
                return Err(EnvError::BadAction(
                    "this env has no device; use the direct env's step".into(),
                ));
            }
        };
        self.advance(tip, false)
    }

    /// The tracker's latest reading (what the lab's camera reports, one frame late).
    pub(crate) fn reading(&self) -> &TrackerReading {
        &self.reading
    }

    /// The world's report of the last tick (ground truth; for rewards and rendering).
    /// The microscope frame of this tick (envs' [`crate::brightfield`]): the true scene under
    /// this episode's focal plane, as the person at the microscope sees it.
    pub(crate) fn microscope_frame(&self) -> Vec<u8> {
        let r = self.world.report();
        let scene = crate::brightfield::Scene {
            cell_centre_um: r.cell_centre_um,
            cell_radius_um: self.spec.sim.radius_um(),
            polar_body_angle_rad: r.polar_body_angle_rad,
            tip_um: r.tip_um,
            holding_um: r.holding_um,
        };
        crate::brightfield::render(&scene, &self.microscope)
    }

    pub(crate) fn report(&self) -> &TickReport {
        self.world.report()
    }

    /// The assistance display as last drawn.
    pub(crate) fn display(&self) -> &Display {
        &self.display
    }

    /// What the hand felt at the end of the last tick (haptic device only).
    pub(crate) fn feel(&self) -> Option<HandFeel> {
        self.feel
    }

    /// Sets the radius the display draws around each ideal point, µm (the controller's d2).
    pub(crate) fn set_ideal_spread(&mut self, spread_um: Option<f64>) {
        self.ideal_spread_um = spread_um;
    }

    /// Counts one tick whose assistance network saw inputs outside its training range.
    pub(crate) fn count_out_of_distribution(&mut self) {
        self.acc.out_of_distribution_tick();
    }

    /// Keeps the world's report of every tick from now on (the outcome's `scene`, as with
    /// [`Detail::Scene`]); call right after [`Self::new`].
    pub(crate) fn keep_scene(&mut self) {
        let mut scene = Vec::with_capacity(self.samples.capacity());
        scene.push(self.world.report().clone());
        self.scene = Some(scene);
    }

    /// Presents this tick's assistance output: counts a tick whose inputs were outside the
    /// network's range, keeps the output when `keep` (the outcome's `outputs`), draws the
    /// display with the controller's ideal points; returns what the operator gets.
    pub(crate) fn present(
        &mut self,
        out: ControllerOutput,
        ideal: &[Vec3],
        keep: bool,
    ) -> AssistAction {
        if out.inputs_out_of_range {
            self.acc.out_of_distribution_tick();
        }
        let r = self.world.report();
        self.acc
            .assisted_tick(microassist_policies::equations::segment_crosses_cell(
                &r.tip_um,
                &out.assistance_position_um,
                &r.cell_centre_um,
                self.spec.sim.radius_um(),
                microassist_policies::equations::CROSSING_MARGIN_UM,
            ));
        if keep {
            self.outputs.push(out);
        }
        let action = AssistAction::from_output(&out);
        self.set_display(&action, ideal, out.nearest);
        action
    }

    /// The metrics the episode would finish with now ([`Self::finish`]'s, without ending it).
    pub(crate) fn metrics_now(&self) -> TaskMetrics {
        let t = self.world.report().t_s;
        let time = if self.completed {
            t
        } else {
            self.spec.time_limit_s.max(t)
        };
        let subs = self.operator.as_ref().map_or(0, |o| o.submovements());
        let attempts = self.attempts.clone().finish();
        let mut m = self.acc.finish(&attempts, self.completed, time, subs);
        m.set_collision_phases(&attempts, &self.samples);
        m
    }

    /// One tick where the pipette target is given directly (the direct env).
    pub(crate) fn step_direct(&mut self, target: Vec3) -> Result<u32, EnvError> {
        self.direct_target = target;
        self.advance(target, false)
    }

    fn advance(&mut self, tip: Vec3, open: bool) -> Result<u32, EnvError> {
        let holding = self.world.report().holding_um;
        let before = self.world.report().tip_um;
        let report = self
            .world
            .step(&Command {
                tip_um: tip,
                holding_um: holding,
            })?
            .clone();
        let truth = truth_of(&report, self.spec.sim.radius_um());
        self.reading = self.tracker.observe(&truth);
        let force = report
            .contacts
            .iter()
            .map(|c| c.normal_force_n)
            .fold(None, |m: Option<f64>, f| Some(m.map_or(f, |m| m.max(f))));
        self.acc.tick(
            (report.tip_um - before).norm(),
            report.max_indentation_um,
            force,
        );
        let closed = self.attempts.push(&report, open);
        let collisions = closed
            .iter()
            .filter(|a| a.class == crate::AttemptClass::Collision)
            .count() as u32;
        if angle_to_target_rad(report.polar_body_angle_rad)
            <= self.spec.env.target_tolerance_deg.to_radians()
        {
            self.completed = true;
        } else if report.t_s >= self.spec.time_limit_s - 1e-9 {
            self.truncated = true;
        }
        self.record_sample();
        Ok(collisions)
    }

    /// Closes the episode into its outcome.
    pub(crate) fn finish(self) -> TaskOutcome {
        let metrics = self.metrics_now();
        let reversals = self.operator.as_ref().map_or(0, |o| o.side_reversals());
        let attempts = self.attempts.finish();
        let _ = self.direct_target;
        TaskOutcome {
            metrics,
            samples: self.samples,
            attempts,
            outputs: self.outputs,
            polar_body_start_deg: self.theta0_deg,
            side_reversals: reversals,
            scene: self.scene.unwrap_or_default(),
            ideal_points_um: Vec::new(),
        }
    }
}

/// How much of a run a [`TaskOutcome`] keeps besides the metrics, attempts and samples.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Detail {
    /// Metrics, attempts, one sample and one controller output per tick.
    #[default]
    Samples,
    /// Also the world's report of every tick ([`TaskOutcome::scene`]) and the controller's ideal
    /// points ([`TaskOutcome::ideal_points_um`]), for recordings and plots. The task itself is the
    /// same: same spec, same metrics.
    Scene,
}

/// Runs one task to completion or its time limit. `controller` `None` is condition (a) (no
/// assistance: nothing displayed, no force); `Some` drives the display and the force on the hand
/// (conditions (b), (c), gmm_only) — normally with [`DeviceKind::Haptic`]. `detail` says what the
/// outcome keeps.
pub fn run_task(
    spec: &TaskSpec,
    mut controller: Option<&mut dyn Controller>,
    detail: Detail,
) -> Result<TaskOutcome, EnvError> {
    let record = detail == Detail::Scene;
    let mut ep = Episode::new(spec, true)?;
    if record {
        ep.keep_scene();
    }
    if let Some(c) = controller.as_deref_mut() {
        c.reset(&ep.controller_input());
        ep.ideal_spread_um = c.params().map(|p| p.d2_um);
    }
    while !ep.ended() {
        let action = match controller.as_deref_mut() {
            Some(c) => {
                let out = c.step(&ep.controller_input());
                ep.present(out, c.ideal_points_um(), true)
            }
            None => AssistAction::default(),
        };
        ep.step_operator(&action)?;
    }
    let ideal = match (record, controller) {
        (true, Some(c)) => c.ideal_points_um().to_vec(),
        _ => Vec::new(),
    };
    let mut out = ep.finish();
    out.ideal_points_um = ideal;
    Ok(out)
}

/// `spec`'s device at `tip` with the hand of `spec`'s operator profile on it (the stylus yields
/// with the profile's arm impedance).
fn hand_for(spec: &TaskSpec, tip: Vec3) -> Hand {
    match spec.device {
        DeviceKind::Joystick => Hand::Joystick(Joystick::new(spec.env.joystick.clone(), tip)),
        DeviceKind::Haptic => Hand::Haptic(
            HapticStylus::new(
                spec.env.haptic.clone(),
                spec.operator.traits().hand.impedance(),
                tip,
            ),
            Manipulator::new(tip),
        ),
    }
}
