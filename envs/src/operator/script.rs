//! The scripted operator: a person at the microscope running the rotation strategy with the
//! perception, timing and motor limits of one [`OperatorProfile`] and the haptic traits of one
//! [`HumanTraits`] draw.
//!
//! The person acts in discrete sub-movements (Woodworth 1899; Meyer et al., Psychol. Rev. 95,
//! 1988): look, wait a reaction (and decision) time, plan a minimum-jerk movement from what was
//! seen to a goal, execute it open-loop with signal-dependent endpoint noise and tremor, look
//! again. What they perceive is a [`Percept`]: the [`Image`] (x, y sharp; z only as unsigned
//! defocus), the 2-D assistance [`Display`] when one is shown, and what the hand feels on a
//! force-displaying stylus ([`HandFeel`]); nothing else of the simulator's state, and nothing of
//! which condition is being run. The same code runs whatever cues exist.
//!
//! Strategy (docs/DESIGN.md, "Scripted operators": the expert's, as the paper describes it): find
//! out whether the tip is above or below the focal plane, go to the cell top's height plus a
//! clearance, move over the cell with the tip past the top, then repeat *lower onto the cell →
//! stroke along y (rolls the cell about x) → lift → return* until the polar body is seen at 12 or 6
//! o'clock. One stroke cycle (lower → lift) is one attempt.
//!
//! Cues, in every phase:
//! - **Depth side.** The person leaves the cell's outline in +x (the cell could be in the way of
//!   any z move) and probes z: the change of blur against the z displacement they know the tip
//!   made — their own command (efference copy), the force they let lead, and the hand's deflection
//!   under the force, which they feel (proprioception) — tells the side. A felt force's direction
//!   is not taken as a sign of the side by itself: that would need knowing how the assistance
//!   computes its force (toward the cell top or anywhere else), which a person at the rig is not
//!   given and an assistance may not honour. Every height read from the blur discounts the
//!   deflection the person feels, so a force that pushes the hand does not read as a wrong side.
//! - **Force as a push.** The device's force acts on the stylus through the hand's mechanics
//!   (`devices::HapticStylus`). A person who feels it while executing a plan lets it lead
//!   ("giving way": Abbink, Mulder & Boer 2012) by adopting the hand's deflection into their
//!   reference at the rate of their tracking loop, and counts that displacement as their own in
//!   the height they track. While they have no plan that a force could help with — the first
//!   look-and-decide pause — and while they move clear of the cell's outline before any z move,
//!   they hold the tip where their plan puts it instead (see `hold_phase`).
//! - **Display.** The person tracks the displayed assistance position P_A(t) in the image plane
//!   (a first-order loop at their crossover frequency, McRuer & Jex 1967). The display has no depth.

use std::collections::VecDeque;
use std::f64::consts::PI;

use rand_chacha::ChaCha8Rng;

use crate::Vec3;
use crate::motor::{MinJerk, Tremor, fitts_time_s};
use crate::operator::human::{ForceSense, HumanTraits};
use crate::operator::profile::{OperatorProfile, Skill};
use crate::sensors::{Display, Image, gauss};

/// Target width used in Fitts' law for every sub-movement, µm: the belly must land within about
/// ±5 µm of where it is aimed.
const FITTS_WIDTH_UM: f64 = 10.0;
/// Clearance of the tip beyond the cell outline in +x before the person changes height with the
/// cell possibly in the way, µm: twice the needle's 8 µm tip diameter, so the whole rounded tip is
/// visibly off the outline in the image (the person sees x, y sharply) whatever its height.
const RETRACT_CLEARANCE_UM: f64 = 16.0;
/// Shortest stroke a person bothers to make, µm.
const MIN_STROKE_UM: f64 = 12.0;
/// Polar body within this angle of 12/6 o'clock (as perceived) and the person stops, rad (7°:
/// inside the task's ±10° with a margin a person keeps).
const DONE_ANGLE_RAD: f64 = 7.0 * PI / 180.0;
/// A change of the perceived remaining angle smaller than this is "the cell did not turn", rad.
const ROLL_SEEN_RAD: f64 = 3.0 * PI / 180.0;
/// A cell displacement in the image larger than this during a stroke is "I pushed it", µm.
const PUSH_SEEN_UM: f64 = 3.0;
/// z sub-movements end when the estimate is within this of the goal, µm.
const Z_TOLERANCE_UM: f64 = 4.0;
/// The hand is back where the person holds it when its felt offset is within this, µm at the
/// pipette (0.4 mm at the stylus at 5 µm/mm): half the 4 µm z tolerance the person works to
/// (`Z_TOLERANCE_UM`), so a retract that waits for it starts within the ~11 µm gap of the closest
/// start under the cell (−150 µm) with a wide margin. A modelling choice, not a measured
/// proprioceptive threshold.
const HOLD_SETTLED_UM: f64 = 2.0;
/// How long, in time constants of the person's correction loop (1/ω_c, the crossover frequency
/// of [`HumanTraits`]), the person at the end of the first pause waits for a hand the force
/// pushed off to come back within [`HOLD_SETTLED_UM`] before setting off anyway. The hold is a
/// first-order loop at ω_c (McRuer & Jex 1967, as in `take_cues`): three time constants undo 95 %
/// (1 − e⁻³) of a displacement it can undo — a steady force's 10–17 µm to well within
/// [`HOLD_SETTLED_UM`] (e⁻³·40 µm = 2 µm) — so an offset still there after them is not the hand's
/// lag but one the force keeps up (a force that follows the push-back, or one that shakes the
/// stylus: the hand–assistance loop ringing at a few hertz), and looking again buys nothing. A
/// person does not stand at the rig indefinitely for a stylus that will not come to rest: they
/// set off, still holding the height they saw clear through the retract (`hold_phase`). A
/// modelling choice (the 95 % of a first-order step), not a measured waiting time.
const HOLD_WAIT_TIME_CONSTANTS: f64 = 3.0;
/// Time for a careful look at the image, s, charged per look beyond the first.
const LOOK_S: f64 = 0.1;

/// Whether in `phase` the person holds the tip on their plan against a force on the hand (closing
/// their proprioceptive loop on the felt deflection, pushing back) rather than letting the force
/// lead.
///
/// - `Start`, the first look-and-decide pause: the person has no plan yet, so there is nothing
///   a force could be helping them do; someone holding a stylus still while they look and
///   decide holds position against a load (a postural hold, stiffened by co-contraction and
///   corrected by a voluntary response once the displacement is felt: Gribble, Mullin, Cothros &
///   Mattar, J. Neurophysiol. 89:2396–2405, 2003, co-contraction rises where position must be
///   held precisely; Abbink, Mulder & Boer 2012, resisting a haptic shared-control force rather
///   than giving way; neither checked against the primary source for this reading). Yielding
///   here let a force carry a novice at −150 µm up into the cell's underside before their first
///   move.
/// - `Retract`, leaving the cell's outline in +x: the person retracts *because* a z move could
///   hit the cell before they know which side it is on. Letting a force move them in z during
///   that move defeats its purpose and drags the needle across the zona if it presses on the
///   cell (a belly contact turned into a tip contact); a person keeps the height at which they
///   saw the tip clear until it is beside the outline, and sets off only once a hand the force
///   pushed off is back there (within [`HOLD_SETTLED_UM`], checked at the end of `Start`) or
///   once the hold has had [`HOLD_WAIT_TIME_CONSTANTS`] of their correction loop to bring it
///   back and has not (the force keeps it off: waiting longer changes nothing).
pub(crate) fn hold_phase(phase: Phase) -> bool {
    matches!(phase, Phase::Start | Phase::Retract)
}

/// What the hand feels on a force-displaying stylus at one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HandFeel {
    /// Force the device applies to the stylus, N.
    pub force_n: Vec3,
    /// Where the stylus is relative to the person's reference (the hand position they intend),
    /// expressed at the pipette, µm: how far the force and the hand's own dynamics pushed the hand
    /// off its intent. Sensed by proprioception.
    pub deflection_um: Vec3,
}

/// What the operator perceives at one tick.
#[derive(Clone, Copy, Debug)]
pub struct Percept<'a> {
    /// The microscope image.
    pub image: &'a Image,
    /// The assistance display, when one is shown.
    pub display: Option<&'a Display>,
    /// The hand on a force-displaying device (`None` on a device without force output).
    pub hand: Option<HandFeel>,
}

/// A force as the person perceives it: after their reaction time, above their detection
/// threshold, with direction and magnitude noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeltForce {
    /// Perceived direction (unit vector).
    pub direction: Vec3,
    /// Perceived magnitude, N.
    pub magnitude_n: f64,
}

/// The person's sense of the force on the hand.
#[derive(Clone, Debug, Default)]
struct ForceFeeling {
    /// Forces of the last reaction time, oldest first, with their times.
    history: VecDeque<(f64, Vec3)>,
    /// Perceptual noise, held for one reaction time (one "look" of the hand): a perpendicular
    /// perturbation of the direction (σ per axis) and a relative magnitude error.
    noise_dir: Vec3,
    noise_mag: f64,
    noise_until_s: f64,
    felt: Option<FeltForce>,
}

impl ForceFeeling {
    /// Takes the force at `t` (`None`: no force-displaying device) and updates what is felt.
    fn update(&mut self, t: f64, force: Option<Vec3>, sense: &ForceSense, rng: &mut ChaCha8Rng) {
        let Some(f) = force.filter(|f| f.iter().all(|v| v.is_finite())) else {
            self.felt = None;
            return;
        };
        self.history.push_back((t, f));
        let seen_at = t - sense.reaction_s;
        while self.history.len() > 1 && self.history[1].0 <= seen_at + 1e-12 {
            self.history.pop_front();
        }
        let delayed = match self.history.front() {
            Some(&(t0, f0)) if t0 <= seen_at + 1e-12 => f0,
            _ => {
                self.felt = None;
                return;
            }
        };
        if t >= self.noise_until_s {
            let s = sense.direction_sd_rad;
            self.noise_dir = Vec3::new(gauss(rng), gauss(rng), gauss(rng)) * s;
            self.noise_mag = sense.magnitude_weber * gauss(rng);
            self.noise_until_s = t + sense.reaction_s;
        }
        let m = delayed.norm();
        let perceived = m * (1.0 + self.noise_mag);
        if m.is_nan() || m <= 0.0 || perceived < sense.detection_threshold_n {
            self.felt = None;
            return;
        }
        let u = delayed / m;
        let perp = self.noise_dir - u * self.noise_dir.dot(&u);
        let d = u + perp;
        let n = d.norm();
        self.felt = (n > 1e-9).then(|| FeltForce {
            direction: d / n,
            magnitude_n: perceived,
        });
    }
}

/// Phase of the strategy (also the `phase` label of recorded samples).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Before the first action.
    Start,
    /// Moving the tip clear of the cell in +x.
    Retract,
    /// z probe to tell above from below.
    ProbeZ,
    /// Going to the cell top's height + clearance.
    ToHeight,
    /// Moving over the cell at that height.
    Advance,
    /// Lowering the belly onto the cell (attempt starts).
    Lower,
    /// Stroking along y.
    Stroke,
    /// Lifting off (attempt ends with it).
    Lift,
    /// Returning in y for the next stroke.
    Return,
    /// The person believes the polar body is at 12/6 o'clock.
    Done,
}

impl Phase {
    /// Label written to demonstrations.
    pub fn label(self) -> &'static str {
        match self {
            Phase::Start => "start",
            Phase::Retract => "retract",
            Phase::ProbeZ => "probe_z",
            Phase::ToHeight => "to_height",
            Phase::Advance => "advance",
            Phase::Lower => "lower",
            Phase::Stroke => "stroke",
            Phase::Lift => "lift",
            Phase::Return => "return",
            Phase::Done => "done",
        }
    }
}

/// One planned sub-movement: a displacement profile (from zero) and when it may start.
#[derive(Clone, Copy, Debug)]
struct Move {
    jerk: MinJerk,
}

/// The scripted person.
#[derive(Clone, Debug)]
pub struct ScriptedOperator {
    p: OperatorProfile,
    traits: HumanTraits,
    rng: ChaCha8Rng,
    tremor: Tremor,
    phase: Phase,
    mv: Option<Move>,
    /// Displacement executed by earlier moves (the anchor of the current one), µm.
    anchor_um: Vec3,
    /// Displacement taken from the cues since the last plan (the force let lead, the display
    /// tracked), µm.
    follow_um: Vec3,
    /// The displacement the person knows they made since the start: intended sub-movements
    /// (efference copy, not the noisy executed ones) and what they took from the cues, µm.
    known_um: Vec3,
    /// `known_um.z` at the last look at the blur, µm.
    look_z_um: f64,
    /// What the hand feels.
    feel: ForceFeeling,
    /// The hand's deflection off the reference as last felt (proprioception), µm; zero on a
    /// device without force output.
    defl_um: Vec3,
    /// What the person pushed back against the force while holding, committed into the anchor
    /// at a plan, µm: the tip's offset from where the plans alone put it is this, plus what was
    /// taken since the last plan, plus the hand's deflection.
    held_um: Vec3,
    /// Whether the first look (at t = 0) has been taken.
    looked: bool,
    /// Until when, s, the person at the end of the first pause waits for a hand the force pushed
    /// off to come back (set at the first such wait; see [`HOLD_WAIT_TIME_CONSTANTS`]).
    hold_wait_until_s: Option<f64>,
    /// Whether the person has settled which side of the focal plane the tip is on; the side
    /// they first settled on and when.
    side_known: bool,
    side_first: Option<(f64, f64)>,
    /// Earliest time of the next decision, s.
    next_decision_s: f64,
    /// Time of the previous tick, s.
    last_tick_s: f64,
    // --- beliefs ---
    /// Side of the focal plane the person believes the tip is on (+1 above, −1 below).
    side: f64,
    /// Estimated tip height relative to the cell top, µm, and its variance.
    z_est: f64,
    z_var: f64,
    /// This task's systematic blur misjudgement, µm, and the correction learned from outcomes.
    bias_um: f64,
    z_learned_um: f64,
    /// Last perceived defocus, µm, and the probe size, µm.
    last_defocus: f64,
    probe_um: f64,
    /// Stroke direction along y (+1 / −1) and the estimated roll gain (fraction of s/R).
    dir: f64,
    roll_gain: f64,
    /// Remaining angle to 12/6 o'clock perceived before the current cycle, rad.
    phi_before: f64,
    /// Cell outline position before the current stroke, µm.
    cell_before: [f64; 2],
    /// Planned stroke length, µm, and this cycle's belly offset.
    stroke_um: f64,
    offset_um: f64,
    /// Cell outline radius as last seen, µm.
    radius_um: f64,
    attempt_open: bool,
    submovements: u32,
    sign_flips: u32,
}

impl ScriptedOperator {
    /// A person with profile `p`, whose perception and motor noise come from `rng`.
    pub fn new(p: OperatorProfile, mut rng: ChaCha8Rng) -> Self {
        let tremor = Tremor::new(p.tremor_rms_mm, &mut rng);
        let bias_um = p.defocus_bias_sd_um * gauss(&mut rng);
        let roll_gain = p.roll_gain_prior;
        let traits = p.traits();
        Self {
            p,
            traits,
            rng,
            tremor,
            phase: Phase::Start,
            mv: None,
            anchor_um: Vec3::zeros(),
            follow_um: Vec3::zeros(),
            known_um: Vec3::zeros(),
            look_z_um: 0.0,
            feel: ForceFeeling::default(),
            defl_um: Vec3::zeros(),
            held_um: Vec3::zeros(),
            looked: false,
            hold_wait_until_s: None,
            side_known: false,
            side_first: None,
            next_decision_s: 0.0,
            last_tick_s: 0.0,
            side: 1.0,
            z_est: 0.0,
            z_var: 1e6,
            bias_um,
            z_learned_um: 0.0,
            last_defocus: 0.0,
            probe_um: 0.0,
            dir: 1.0,
            roll_gain,
            phi_before: 0.0,
            cell_before: [0.0; 2],
            stroke_um: 0.0,
            offset_um: 0.0,
            radius_um: 1.0,
            attempt_open: false,
            submovements: 0,
            sign_flips: 0,
        }
    }

    /// The profile.
    pub fn profile(&self) -> &OperatorProfile {
        &self.p
    }

    /// The person's haptic traits.
    pub fn traits(&self) -> &HumanTraits {
        &self.traits
    }

    /// The side of the focal plane the person believes the tip is on (+1 above, −1 below), once
    /// they have settled it.
    pub fn side_belief(&self) -> Option<f64> {
        self.side_known.then_some(self.side)
    }

    /// The side the person first settled on and when, s (later looks may reverse it).
    pub fn first_side(&self) -> Option<(f64, f64)> {
        self.side_first
    }

    /// The force as the person feels it now, if they feel one.
    pub fn felt_force(&self) -> Option<FeltForce> {
        self.feel.felt
    }

    /// Current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Whether a stroke cycle (an attempt, lower → lift) is under way.
    pub fn attempt_open(&self) -> bool {
        self.attempt_open
    }

    /// Sub-movements planned so far (the workload proxy counts them).
    pub fn submovements(&self) -> u32 {
        self.submovements
    }

    /// Times the person found their above/below belief wrong and reversed it.
    pub fn side_reversals(&self) -> u32 {
        self.sign_flips
    }

    /// Intended pipette displacement since the episode start at time `t`, µm (plan + what was
    /// taken from the cues). Tremor is separate ([`Self::tremor_mm`]): it acts on the hand.
    pub fn intent_um(&self, t: f64) -> Vec3 {
        let m = self.mv.map_or(Vec3::zeros(), |m| m.jerk.position(t));
        self.anchor_um + m + self.follow_um
    }

    /// Hand tremor at `t`, mm.
    pub fn tremor_mm(&self, t: f64) -> Vec3 {
        self.tremor.at(t)
    }

    /// Mean hand tremor over `[t0, t1]`, mm.
    pub fn tremor_mean_mm(&self, t0: f64, t1: f64) -> Vec3 {
        self.tremor.mean_over(t0, t1)
    }

    fn sigma_defocus(&self, d: f64) -> f64 {
        (self.p.defocus_noise_um + self.p.defocus_weber * d)
            / f64::from(self.p.looks_per_estimate).sqrt()
    }

    fn see_defocus(&mut self, d: f64) -> f64 {
        let s = self.sigma_defocus(d);
        (d + self.bias_um + s * gauss(&mut self.rng)).max(0.0)
    }

    fn see(&mut self, v: f64) -> f64 {
        v + self.p.image_noise_um * gauss(&mut self.rng)
    }

    /// Perceived remaining angle of the polar body to 12 or 6 o'clock, rad: the image shows its
    /// y = R cos θ sharply, which fixes |θ − target| but not on which hemisphere it sits.
    fn see_phi(&mut self, img: &Image) -> f64 {
        let y = self.see(img.polar_body_y_um);
        (y.abs() / img.cell_radius_um).clamp(0.0, 1.0).acos()
    }

    /// z estimate from one (averaged) look at the blur with the believed side, µm.
    fn z_from_look(&mut self, img: &Image) -> (f64, f64) {
        let d = self.see_defocus(img.tip_defocus_um);
        self.last_defocus = d;
        let s = self.sigma_defocus(d);
        (
            self.side * d - img.cell_radius_um + self.z_learned_um - self.unplanned_z_um(),
            s * s,
        )
    }

    /// The part of the tip's height the person knows of that is not in `z_est` (which holds the
    /// height of their plan, committed at each [`Self::plan`]), µm: what they took from the cues
    /// since the last plan, and the hand's deflection under the force, which they feel
    /// (proprioception; efference copy for the rest). A height read from the blur is the tip's;
    /// subtracting this puts it on `z_est`'s footing, so a hand pushed off its intent by the
    /// force is not mistaken for a wrong estimate or a wrong side (with a compliant hand, 0.8 N
    /// deflects the tip ~17 µm).
    fn unplanned_z_um(&self) -> f64 {
        self.follow_um.z + self.defl_um.z
    }

    /// Fuses a look into the z estimate (1-D Kalman update).
    fn fuse_z(&mut self, img: &Image) {
        let (z, r) = self.z_from_look(img);
        let kalman = self.z_var / (self.z_var + r);
        let k = kalman.max(self.p.look_weight);
        self.z_est += k * (z - self.z_est);
        self.z_var = ((1.0 - k) * self.z_var).max(if k > kalman { r } else { 0.0 });
    }

    /// Plans a sub-movement of `delta` starting at `t`; returns its end time.
    fn plan(&mut self, t: f64, delta: Vec3, joystick_speed: Vec3) -> f64 {
        // commit the running move and what was taken from the cues into the anchor; the person
        // knows how far the cues moved them in z (they let it happen), as for planned moves below
        self.anchor_um = self.intent_um(t);
        self.z_est += self.follow_um.z;
        if hold_phase(self.phase) {
            self.held_um += self.follow_um;
        }
        self.follow_um = Vec3::zeros();
        let d = delta.norm();
        if d < 1e-6 {
            self.mv = None;
            return t;
        }
        // signal-dependent endpoint noise (Harris & Wolpert 1998), per axis
        let k = self.p.motor_noise_frac;
        let noisy = Vec3::new(
            delta.x + k * delta.x.abs() * gauss(&mut self.rng),
            delta.y + k * delta.y.abs() * gauss(&mut self.rng),
            delta.z + k * delta.z.abs() * gauss(&mut self.rng),
        );
        // the z belief follows the intended, not the executed, displacement (efference copy)
        self.z_est += delta.z;
        self.known_um += delta;
        self.z_var += (k * delta.z).powi(2);
        let fitts = fitts_time_s(
            self.p.fitts_a_s,
            self.p.fitts_b_s_per_bit,
            d,
            FITTS_WIDTH_UM,
        );
        // peak speed of a minimum-jerk move is 1.875 D/T; keep every axis within the speed the
        // person uses
        let mut t_speed: f64 = 0.0;
        for i in 0..3 {
            let v = joystick_speed[i] * self.p.speed_fraction;
            t_speed = t_speed.max(1.875 * noisy[i].abs() / v);
        }
        let dur = fitts.max(t_speed).max(0.08);
        self.mv = Some(Move {
            jerk: MinJerk {
                from: Vec3::zeros(),
                to: noisy,
                t0_s: t,
                duration_s: dur,
            },
        });
        self.submovements += 1;
        t + dur
    }

    /// One look at the tip's blur: remembered with the z displacement of the tip the person knew
    /// of then (what they made and let happen, and the hand's felt deflection).
    fn look_at_blur(&mut self, img: &Image) -> f64 {
        let d = self.see_defocus(img.tip_defocus_um);
        self.last_defocus = d;
        self.look_z_um = self.known_tip_z_um();
        d
    }

    /// How far the tip is off where the plans alone put it, as the person knows it (their
    /// push-back, what they took from the cues, the felt deflection), µm; used while holding.
    fn off_plan_um(&self) -> Vec3 {
        self.held_um + self.follow_um + self.defl_um
    }

    /// The tip's z displacement since the start as the person knows it, µm.
    fn known_tip_z_um(&self) -> f64 {
        self.known_um.z + self.defl_um.z
    }

    /// The person settles the side and the height it implies.
    fn settle_side(&mut self, t: f64, side: f64, defocus_seen_um: f64, radius_um: f64) {
        self.side = side;
        self.side_known = true;
        self.side_first.get_or_insert((side, t));
        self.z_est = side * defocus_seen_um - radius_um - self.unplanned_z_um();
        let s = self.sigma_defocus(defocus_seen_um);
        self.z_var = s * s;
    }

    fn pause(&self, decision: bool) -> f64 {
        self.p.visual_reaction_s
            + if decision { self.p.decision_s } else { 0.0 }
            + LOOK_S * f64::from(self.p.looks_per_estimate.saturating_sub(1))
    }

    /// One control tick of the person. `speed` is the device's top speed per axis, µm/s (the
    /// joystick's rate limit; infinite on a position-control stylus, where Fitts' law alone sets
    /// the movement time).
    pub fn tick(&mut self, t: f64, percept: &Percept<'_>, speed: Vec3) {
        let dt = (t - self.last_tick_s).max(0.0);
        self.last_tick_s = t;
        self.take_cues(t, dt, percept, &speed);
        if t < self.next_decision_s {
            return;
        }
        if let Some(m) = self.mv
            && !m.jerk.done(t)
        {
            return;
        }
        let img = percept.image;
        let end = self.decide(t, img, speed);
        self.next_decision_s = end;
    }

    /// The continuous part of the person's behaviour: feeling the force, letting it lead, and
    /// tracking the displayed assistance position in the image plane.
    fn take_cues(&mut self, t: f64, dt: f64, percept: &Percept<'_>, speed: &Vec3) {
        let sense = self.traits.force;
        self.feel
            .update(t, percept.hand.map(|h| h.force_n), &sense, &mut self.rng);
        if let Some(d) = percept
            .hand
            .map(|h| h.deflection_um)
            .filter(|d| d.iter().all(|v| v.is_finite()))
        {
            self.defl_um = d;
        } else {
            self.defl_um = Vec3::zeros();
        }
        // first-order loops at the person's crossover frequency
        let k = (self.traits.crossover_rad_s * dt).min(1.0);
        let hold = hold_phase(self.phase);
        let mut taken = Vec3::zeros();
        if self.feel.felt.is_some() && percept.hand.is_some() {
            taken += if hold {
                // hold the tip where the plans alone put it: push back what moved it off
                -self.off_plan_um() * k
            } else {
                // give way: adopt the deflection into the reference
                self.defl_um * k
            };
        }
        if !hold
            && t >= self.p.visual_reaction_s
            && let Some(a) = percept.display.and_then(|d| d.assistance_xy_um)
            && a.iter().all(|v| v.is_finite())
        {
            let mut step = Vec3::new(a[0], a[1], 0.0) * k;
            let cap = speed.x.min(speed.y) * self.p.speed_fraction * dt;
            let n = step.norm();
            if n > cap {
                step *= cap / n;
            }
            taken += step;
        }
        self.follow_um += taken;
        self.known_um += taken;
    }

    /// The decisions that settle the depth side and the working height (phases `Start`,
    /// `Retract`, `ProbeZ`, `ToHeight`); see the module docs.
    fn decide_depth(
        &mut self,
        t: f64,
        img: &Image,
        tip: [f64; 2],
        cell: [f64; 2],
        speed: Vec3,
    ) -> f64 {
        let r = img.cell_radius_um;
        match self.phase {
            Phase::Start => {
                if !self.looked {
                    // the first look: take in the scene and decide, then act on what is seen
                    // and felt by then
                    self.looked = true;
                    return t + self.pause(true);
                }
                // a hand the force pushed off is brought back before the retract starts: the
                // start was clear of the cell, a pushed-off one may press on it (a person does
                // not set off along the zona with the needle pressed onto it). They wait for it
                // for as long as their hold can bring it back, not for ever: an offset the force
                // keeps up does not go away by looking again
                if self.feel.felt.is_some() && self.off_plan_um().norm() > HOLD_SETTLED_UM {
                    let wait = HOLD_WAIT_TIME_CONSTANTS / self.traits.crossover_rad_s;
                    let until = *self.hold_wait_until_s.get_or_insert(t + wait);
                    if t < until {
                        return t + LOOK_S;
                    }
                }
                self.look_at_blur(img);
                // the side is not known yet and the cell may be in the way of a z move: leave
                // its outline first (a tip already beside the outline needs no retraction)
                self.phase = Phase::Retract;
                let goal_x = cell[0] + r + RETRACT_CLEARANCE_UM;
                let dx = (goal_x - tip[0]).max(0.0);
                self.plan(t, Vec3::new(dx, cell[1] - tip[1], 0.0), speed)
            }
            Phase::Retract => {
                // beside the outline: the blur now, then a z probe against it
                self.look_at_blur(img);
                let t1 = t + self.pause(false);
                self.phase = Phase::ProbeZ;
                self.probe_um = 3.0 * self.p.defocus_jnd_um;
                self.plan(t1, Vec3::new(0.0, 0.0, self.probe_um), speed)
            }
            Phase::ProbeZ => {
                let before = self.last_defocus;
                // what the person knows the tip moved in z since that look: their probe, the
                // force they let lead and the change of the hand's deflection they felt
                let moved = self.known_tip_z_um() - self.look_z_um;
                let after = self.look_at_blur(img);
                let change = after - before;
                let t1 = t + self.pause(false);
                let side = (change.abs() >= self.p.defocus_jnd_um
                    && moved.abs() >= self.p.defocus_jnd_um)
                    // blur grew while moving up (or shrank while moving down) → above
                    .then(|| change.signum() * moved.signum());
                let Some(side) = side else {
                    // inconclusive: probe again, larger, in the same direction
                    self.probe_um *= 2.0;
                    return self.plan(t1, Vec3::new(0.0, 0.0, self.probe_um), speed);
                };
                self.settle_side(t, side, after, r);
                self.phase = Phase::ToHeight;
                let goal = self.p.approach_clearance_um;
                self.plan(t1, Vec3::new(0.0, 0.0, goal - self.z_est), speed)
            }
            Phase::ToHeight => {
                let predicted = self.z_est;
                self.fuse_z(img);
                let t1 = t + self.pause(false);
                // a look that contradicts the belief badly means the side was wrong; the look is
                // the tip's height, the belief the plan's: the person discounts what they know
                // moved the tip off the plan (the cues taken, the hand's felt deflection)
                let (z_look, var) = (
                    self.side * self.last_defocus - r - self.unplanned_z_um(),
                    self.sigma_defocus(self.last_defocus).powi(2),
                );
                if (z_look - predicted).abs()
                    > 4.0 * (var + self.z_var).sqrt() + 2.0 * Z_TOLERANCE_UM
                {
                    self.side = -self.side;
                    self.sign_flips += 1;
                    self.z_est = self.side * self.last_defocus - r - self.unplanned_z_um();
                    self.z_var = var;
                }
                let goal = self.p.approach_clearance_um;
                if (self.z_est - goal).abs() > Z_TOLERANCE_UM.max(self.z_var.sqrt()) {
                    return self.plan(t1, Vec3::new(0.0, 0.0, goal - self.z_est), speed);
                }
                self.phase = Phase::Advance;
                self.begin_cycle(img);
                let goal_y = cell[1] - self.dir * 0.5 * self.stroke_um;
                let goal_x = cell[0] - self.offset_um;
                let t1 = t + self.pause(true);
                self.plan(t1, Vec3::new(goal_x - tip[0], goal_y - tip[1], 0.0), speed)
            }
            _ => t,
        }
    }

    /// The strategy's decision at the end of a sub-movement; returns when the next decision is due.
    fn decide(&mut self, t: f64, img: &Image, speed: Vec3) -> f64 {
        let r = img.cell_radius_um;
        self.radius_um = r;
        let tip = [self.see(img.tip_xy_um[0]), self.see(img.tip_xy_um[1])];
        let cell = [self.see(img.cell_xy_um[0]), self.see(img.cell_xy_um[1])];
        match self.phase {
            Phase::Start | Phase::Retract | Phase::ProbeZ | Phase::ToHeight => {
                self.decide_depth(t, img, tip, cell, speed)
            }
            Phase::Advance | Phase::Return => {
                if self.phase == Phase::Return && self.phi_before < DONE_ANGLE_RAD {
                    self.phase = Phase::Done;
                    return t + self.pause(true);
                }
                self.fuse_z(img);
                self.phase = Phase::Lower;
                self.attempt_open = true;
                self.cell_before = cell;
                let t1 = t + self.pause(true);
                let goal = -self.p.press_depth_um;
                self.plan(t1, Vec3::new(0.0, 0.0, goal - self.z_est), speed)
            }
            Phase::Lower => {
                self.phase = Phase::Stroke;
                let t1 = t + self.pause(false);
                self.plan(t1, Vec3::new(0.0, self.dir * self.stroke_um, 0.0), speed)
            }
            Phase::Stroke => {
                self.phase = Phase::Lift;
                let t1 = t + self.pause(false) * 0.5;
                self.plan(t1, Vec3::new(0.0, 0.0, self.p.lift_um), speed)
            }
            Phase::Lift => {
                self.attempt_open = false;
                // judge the stroke from the image
                let phi = self.see_phi(img);
                let turned = self.phi_before - phi;
                let pushed = ((cell[0] - self.cell_before[0]).powi(2)
                    + (cell[1] - self.cell_before[1]).powi(2))
                .sqrt()
                    > PUSH_SEEN_UM;
                if turned.abs() < ROLL_SEEN_RAD {
                    if pushed {
                        // pushed without turning: too deep → raise the working height
                        self.z_est -= self.p.z_correction_um;
                        self.z_learned_um -= self.p.z_correction_um;
                    } else {
                        // nothing happened: too high → go deeper next time
                        self.z_est += self.p.z_correction_um;
                        self.z_learned_um += self.p.z_correction_um;
                    }
                } else {
                    if turned < 0.0 {
                        // the polar body went away from the target: reverse the stroke
                        self.dir = -self.dir;
                    }
                    // learn the roll per stroke length (fraction of s/R), slowly
                    let observed = turned.abs() * r / self.stroke_um.max(1.0);
                    let w = if self.p.skill == Skill::Expert {
                        0.2
                    } else {
                        0.5
                    };
                    self.roll_gain = ((1.0 - w) * self.roll_gain + w * observed).clamp(0.2, 1.5);
                }
                self.phi_before = phi;
                self.phase = Phase::Return;
                self.plan_stroke_length();
                self.draw_offset();
                let goal_y = cell[1] - self.dir * 0.5 * self.stroke_um;
                let goal_x = cell[0] - self.offset_um;
                let t1 = t + self.pause(true);
                self.plan(t1, Vec3::new(goal_x - tip[0], goal_y - tip[1], 0.0), speed)
            }
            Phase::Done => {
                let phi = self.see_phi(img);
                if phi < DONE_ANGLE_RAD + ROLL_SEEN_RAD {
                    return t + self.pause(false);
                }
                // it is not there after all: continue stroking
                self.phi_before = phi;
                self.plan_stroke_length();
                self.phase = Phase::Return;
                let goal_y = cell[1] - self.dir * 0.5 * self.stroke_um;
                let goal_x = cell[0] - self.offset_um;
                let t1 = t + self.pause(true);
                self.plan(t1, Vec3::new(goal_x - tip[0], goal_y - tip[1], 0.0), speed)
            }
        }
    }

    fn begin_cycle(&mut self, img: &Image) {
        let phi = self.see_phi(img);
        self.phi_before = phi;
        // assume the polar body is on the near (upper) hemisphere: to bring y = R cos θ toward
        // +R the top must move +y (θ decreases), toward −R it must move −y
        let y = self.see(img.polar_body_y_um);
        self.dir = if y >= 0.0 { 1.0 } else { -1.0 };
        self.plan_stroke_length();
        self.draw_offset();
    }

    fn plan_stroke_length(&mut self) {
        // roll ≈ gain · s / R  ⇒  s = φ R / gain (R: the outline radius, seen sharply)
        let s = self.phi_before * self.radius_um / self.roll_gain;
        self.stroke_um = s.clamp(MIN_STROKE_UM, self.p.stroke_max_um);
    }

    fn draw_offset(&mut self) {
        let o = self.p.belly_offset_um + self.p.belly_offset_sd_um * gauss(&mut self.rng);
        self.offset_um = o.max(0.0);
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use rand::SeedableRng;

    use super::*;
    use crate::operator::{default_operators, find_operator};

    const R: f64 = 67.3;

    fn profile(name: &str) -> OperatorProfile {
        find_operator(&default_operators(), name).unwrap()
    }

    /// What the person perceives at one tick of [`run`].
    struct Scene {
        /// Constant force on the stylus, N (`None`: a device without force output).
        force: Option<Vec3>,
        /// Deflection of the stylus from the person's reference, µm.
        deflection: Vec3,
        /// Displayed assistance in the image plane, µm.
        display_xy: Option<[f64; 2]>,
        /// `Some(d)`: the blur is always `d` (useless as a depth cue); `None`: `|z_tip − z_focus|`.
        blur: Option<f64>,
    }

    /// A person on an ideal position-control device (the pipette goes where their intent says)
    /// whose tip starts 150 µm over the top of a cell centred at the origin (focal plane z = 0).
    fn run(p: OperatorProfile, scene: &Scene, secs: f64, seed: u64) -> ScriptedOperator {
        let mut op = ScriptedOperator::new(p, ChaCha8Rng::seed_from_u64(seed));
        let start = Vec3::new(0.0, 0.0, R + 150.0);
        let display = scene.display_xy.map(|a| Display {
            assistance_xy_um: Some(a),
            ..Display::default()
        });
        let ticks = (secs / 0.04).round() as usize;
        for k in 0..ticks {
            let t = k as f64 * 0.04;
            let tip = start + op.intent_um(t);
            let image = Image {
                t_s: t,
                tip_xy_um: [tip.x, tip.y],
                cell_xy_um: [0.0, 0.0],
                cell_radius_um: R,
                tip_defocus_um: scene.blur.unwrap_or(tip.z.abs()),
                polar_body_y_um: 30.0,
            };
            let percept = Percept {
                image: &image,
                display: display.as_ref(),
                hand: scene.force.map(|f| HandFeel {
                    force_n: f,
                    deflection_um: scene.deflection,
                }),
            };
            op.tick(t, &percept, Vec3::repeat(f64::INFINITY));
        }
        op
    }

    fn scene(force: Option<Vec3>, blur: Option<f64>) -> Scene {
        Scene {
            force,
            deflection: Vec3::zeros(),
            display_xy: None,
            blur,
        }
    }

    /// The side each of the six novices settled and when: `None` if any did not within `secs`.
    /// `blur: Some(d)` also makes the person see it exactly (no perception noise), so the blur
    /// gives them nothing at all, not even noise to misread.
    fn resolved(force: Option<Vec3>, blur: Option<f64>, secs: f64) -> Option<Vec<(f64, f64)>> {
        ["A", "B", "C", "D", "E", "F"]
            .iter()
            .map(|n| {
                let mut p = profile(n);
                if blur.is_some() {
                    p.defocus_noise_um = 0.0;
                    p.defocus_weber = 0.0;
                    p.defocus_bias_sd_um = 0.0;
                }
                run(p, &scene(force, blur), secs, 4).first_side()
            })
            .collect()
    }

    #[test]
    fn a_felt_force_alone_does_not_settle_the_side_and_does_not_mislead_the_probe() {
        let down = Vec3::new(0.1, 0.0, -0.8);
        // the blur never changes: defocus is useless, the display is off; a force whose
        // direction the person could read as "toward the cell top" settles nothing — that
        // reading needs knowing how the assistance builds its force
        let useless = Some(2.0 * R);
        assert_eq!(resolved(Some(down), useless, 20.0), None);
        assert_eq!(resolved(None, useless, 20.0), None);
        // with the blur informative, the probe settles it, and which way the force points has
        // no say in what the person concludes or when (the force moves nothing here: no
        // deflection)
        let up = Vec3::new(0.1, 0.0, 0.8);
        let with_down = resolved(Some(down), None, 30.0).expect("the probe resolves it");
        let with_up = resolved(Some(up), None, 30.0).expect("the probe resolves it");
        assert_eq!(with_down, with_up);
    }

    /// The tip's z (µm from the start) at every tick of a person on an ideal device whose hand a
    /// constant force deflects by `deflection` µm, with the phase of that tick.
    fn held_tip_z(name: &str, deflection: Vec3, secs: f64) -> Vec<(f64, Phase, f64)> {
        let mut op = ScriptedOperator::new(profile(name), ChaCha8Rng::seed_from_u64(2));
        let start = Vec3::new(0.0, 0.0, R + 150.0);
        let mut out = Vec::new();
        for k in 0..(secs / 0.04).round() as usize {
            let t = k as f64 * 0.04;
            let tip = start + op.intent_um(t) + deflection;
            let image = Image {
                t_s: t,
                tip_xy_um: [tip.x, tip.y],
                cell_xy_um: [0.0, 0.0],
                cell_radius_um: R,
                tip_defocus_um: tip.z.abs(),
                polar_body_y_um: 30.0,
            };
            let percept = Percept {
                image: &image,
                display: None,
                hand: Some(HandFeel {
                    force_n: deflection.normalize() * 0.8,
                    deflection_um: deflection,
                }),
            };
            op.tick(t, &percept, Vec3::repeat(250.0));
            out.push((t, op.phase(), tip.z - start.z));
        }
        out
    }

    #[test]
    fn during_the_first_pause_the_person_holds_the_tip_against_the_force() {
        // a force pushing the hand 10 µm up, felt after the reaction time: the person pushes back
        // (old behaviour: they adopted it at their crossover rate and drifted ~50 µm up during
        // a novice's 1.6 s pause)
        let up = Vec3::new(0.0, 0.0, 10.0);
        for name in ["A", "B", "C", "D", "E", "F", "expert"] {
            let run = held_tip_z(name, up, 3.0);
            let start: Vec<_> = run.iter().filter(|s| s.1 == Phase::Start).collect();
            assert!(start.len() > 5, "{name}");
            let worst = start.iter().map(|s| s.2.abs()).fold(0.0, f64::max);
            assert!(worst <= 10.0 + 1e-9, "{name}: the tip went {worst} µm off");
            // from the reaction time on, the deflection is undone at the crossover rate
            let tr = profile(name).traits();
            let end = start.last().unwrap();
            let bound = 10.0 * (-tr.crossover_rad_s * (end.0 - tr.force.reaction_s - 0.08)).exp();
            assert!(
                end.2 > -1e-9 && end.2 < bound + 0.1,
                "{name}: {} µm off at {} s (bound {bound})",
                end.2,
                end.0
            );
        }
    }

    #[test]
    fn the_retract_keeps_the_height_the_person_saw_clear() {
        // the +x retract (the cell may be in the way of any z move) starts only once the hand
        // is back where the person holds it, and a force on the hand does not move the tip in z
        // during it: it stays at the start height the person saw clear (old behaviour: the
        // person let the force lead and pressed the needle onto the cell while dragging it
        // along x)
        for dir in [1.0, -1.0] {
            let f = Vec3::new(0.0, 0.0, 10.0 * dir);
            for name in ["A", "B", "C", "D", "E", "F", "expert"] {
                let run = held_tip_z(name, f, 6.0);
                let retract: Vec<_> = run.iter().filter(|s| s.1 == Phase::Retract).collect();
                assert!(retract.len() > 3, "{name}");
                for s in &retract {
                    assert!(
                        s.2.abs() <= HOLD_SETTLED_UM + 1e-9,
                        "{name}: {} µm at {} s",
                        s.2,
                        s.0
                    );
                }
            }
        }
    }

    /// The phase at every tick of a person on an ideal device whose hand the scene pushes:
    /// `push(t, intent)` gives the force on the stylus (N) and the hand's deflection off the
    /// person's reference (µm) from the time (s) and the person's intent (µm from the start).
    fn phases_pushed(
        name: &str,
        secs: f64,
        push: impl Fn(f64, Vec3) -> (Vec3, Vec3),
    ) -> Vec<(f64, Phase)> {
        let mut op = ScriptedOperator::new(profile(name), ChaCha8Rng::seed_from_u64(2));
        let start = Vec3::new(0.0, 0.0, R + 150.0);
        let mut out = Vec::new();
        for k in 0..(secs / 0.04).round() as usize {
            let t = k as f64 * 0.04;
            let (force_n, deflection_um) = push(t, op.intent_um(t));
            let tip = start + op.intent_um(t) + deflection_um;
            let image = Image {
                t_s: t,
                tip_xy_um: [tip.x, tip.y],
                cell_xy_um: [0.0, 0.0],
                cell_radius_um: R,
                tip_defocus_um: tip.z.abs(),
                polar_body_y_um: 30.0,
            };
            let percept = Percept {
                image: &image,
                display: None,
                hand: Some(HandFeel {
                    force_n,
                    deflection_um,
                }),
            };
            op.tick(t, &percept, Vec3::repeat(250.0));
            out.push((t, op.phase()));
        }
        out
    }

    #[test]
    fn a_force_that_keeps_the_hand_off_does_not_keep_the_person_at_the_start() {
        // Two forces the hold cannot undo. "pinned": the force holds the tip 10 µm down whatever
        // the person does (the deflection grows with their push-back). "shaking": the stylus
        // rings ±20 µm in y at 2.8 Hz (the hand–assistance loop traced in (c) from the 0 µm
        // start, where the tip starts 1 µm over the cell). The person waits for the hand to
        // come back for three time constants of their correction loop, then sets off (old
        // behaviour: they waited for the offset to vanish and never left the start)
        let pinned = |_t: f64, intent: Vec3| {
            let d = Vec3::new(0.0, 0.0, -10.0);
            (Vec3::new(0.0, 0.0, -0.8), d - intent)
        };
        let shaking = |t: f64, _intent: Vec3| {
            let s = (2.0 * PI * 2.8 * t).sin();
            (Vec3::new(0.0, 0.7 * s, 0.0), Vec3::new(0.0, 20.0 * s, 0.0))
        };
        for name in ["A", "B", "C", "D", "E", "F", "expert"] {
            let op = ScriptedOperator::new(profile(name), ChaCha8Rng::seed_from_u64(2));
            let ready = op.pause(true);
            let wait = HOLD_WAIT_TIME_CONSTANTS / op.traits().crossover_rad_s;
            // decisions fall on 40 ms ticks: the wait starts up to a tick after the pause, the
            // last look is up to a look and a tick after its end
            let latest = ready + wait + LOOK_S + 0.08 + 1e-9;
            for (what, run) in [
                ("pinned", phases_pushed(name, latest + 1.0, pinned)),
                ("shaking", phases_pushed(name, latest + 1.0, shaking)),
            ] {
                let left = run.iter().find(|s| s.1 != Phase::Start).map(|s| s.0);
                let left = left.unwrap_or_else(|| panic!("{name} {what}: never left the start"));
                assert!(
                    left <= latest,
                    "{name} {what}: left at {left} s, by {latest} s due"
                );
                assert_eq!(
                    run.iter().find(|s| s.1 != Phase::Start).map(|s| s.1),
                    Some(Phase::Retract),
                    "{name} {what}"
                );
                if what == "pinned" {
                    // the offset never shrinks: they gave the hold its whole time first
                    assert!(left >= ready + wait - 1e-9, "{name}: left at {left} s");
                }
            }
        }
    }

    #[test]
    fn a_felt_deflection_is_not_read_as_a_wrong_side() {
        // the expert, side known (above), going to the working height; the force pushes the
        // hand 17 µm (0.8 N on the expert's compliant hand) and the blur shows the tip there.
        // The person feels their hand moved and discounts it: no reversal (old behaviour: the
        // look "contradicted" the belief by 17 µm and the side flipped)
        for dz in [17.0, -17.0] {
            let mut p = profile("expert");
            p.defocus_noise_um = 0.0;
            p.defocus_weber = 0.0;
            p.defocus_bias_sd_um = 0.0;
            let mut op = ScriptedOperator::new(p, ChaCha8Rng::seed_from_u64(5));
            op.phase = Phase::ToHeight;
            op.side = 1.0;
            op.side_known = true;
            op.looked = true;
            op.z_est = 40.0;
            op.z_var = 1.0;
            op.last_tick_s = 1.0;
            let tip_z_over_top = op.z_est + dz;
            let image = Image {
                t_s: 1.0,
                tip_xy_um: [R + 20.0, 0.0],
                cell_xy_um: [0.0, 0.0],
                cell_radius_um: R,
                tip_defocus_um: R + tip_z_over_top,
                polar_body_y_um: 30.0,
            };
            let percept = Percept {
                image: &image,
                display: None,
                hand: Some(HandFeel {
                    force_n: Vec3::new(0.0, 0.0, 0.8 * dz.signum()),
                    deflection_um: Vec3::new(0.0, 0.0, dz),
                }),
            };
            op.tick(1.0, &percept, Vec3::repeat(250.0));
            assert_eq!(op.side_reversals(), 0, "{dz}");
            assert_eq!(op.side_belief(), Some(1.0));
            // the plan's height is the tip's minus the deflection, and the plan goes from there
            // to the working height
            assert!(
                (op.z_est - op.p.approach_clearance_um).abs() < 1e-9,
                "{}",
                op.z_est
            );
        }
    }

    /// Operator C who never decides (only the continuous part acts) while executing a plan (a
    /// phase where they follow the cues), and a still image.
    fn continuous_only() -> (ScriptedOperator, Image) {
        let mut op = ScriptedOperator::new(profile("C"), ChaCha8Rng::seed_from_u64(1));
        op.next_decision_s = f64::INFINITY;
        op.phase = Phase::Advance;
        let image = Image {
            t_s: 0.0,
            tip_xy_um: [0.0, 0.0],
            cell_xy_um: [0.0, 0.0],
            cell_radius_um: R,
            tip_defocus_um: 2.0 * R,
            polar_body_y_um: 30.0,
        };
        (op, image)
    }

    #[test]
    fn a_force_the_person_lets_lead_enters_their_height_estimate() {
        let s = Scene {
            force: Some(Vec3::new(0.0, 0.0, -0.8)),
            deflection: Vec3::new(0.0, 0.0, -10.0),
            display_xy: None,
            blur: Some(2.0 * R),
        };
        let (mut op, image) = continuous_only();
        for k in 0..50 {
            let percept = Percept {
                image: &image,
                display: None,
                hand: s.force.map(|f| HandFeel {
                    force_n: f,
                    deflection_um: s.deflection,
                }),
            };
            op.tick(f64::from(k) * 0.04, &percept, Vec3::repeat(f64::INFINITY));
        }
        let led = op.intent_um(2.0).z;
        // a constant 10 µm deflection adopted at ω_c for ~2 s minus the reaction time
        let w = op.traits().crossover_rad_s;
        let expect = -10.0 * w * (2.0 - op.traits().force.reaction_s);
        assert!(
            (led - expect).abs() < 0.1 * expect.abs() + 1.0,
            "{led} vs {expect}"
        );
        assert_eq!(op.known_um.z, led, "the person knows they let it lead");
        op.z_est = 100.0;
        op.plan(2.0, Vec3::zeros(), Vec3::repeat(250.0));
        assert!((op.z_est - (100.0 + led)).abs() < 1e-9);
    }

    #[test]
    fn the_display_is_tracked_in_the_image_plane_only() {
        let s = Scene {
            force: None,
            deflection: Vec3::zeros(),
            display_xy: Some([-30.0, 10.0]),
            blur: Some(2.0 * R),
        };
        let (mut op, image) = continuous_only();
        let display = Display {
            assistance_xy_um: s.display_xy,
            ..Display::default()
        };
        for k in 0..50 {
            let percept = Percept {
                image: &image,
                display: Some(&display),
                hand: None,
            };
            op.tick(
                f64::from(k) * 0.04,
                &percept,
                Vec3::new(250.0, 250.0, 200.0),
            );
        }
        let v = op.intent_um(2.0);
        assert!(v.x < -20.0 && v.y > 5.0, "{v:?}");
        assert_eq!(v.z, 0.0, "the display carries no depth");
    }

    /// The operator's code sees cues, never which condition is being run: none of its files
    /// names the condition type or a controller.
    #[test]
    fn operator_code_never_names_a_condition_or_a_controller() {
        let files = [
            ("mod.rs", include_str!("mod.rs")),
            ("profile.rs", include_str!("profile.rs")),
            ("human.rs", include_str!("human.rs")),
            ("script.rs", include_str!("script.rs")),
        ];
        let needles = [
            concat!("Condi", "tion"),
            concat!("Contr", "oller"),
            concat!("Lstm", "Absolute"),
            concat!("Gmm", "Lstm"),
            concat!("Gmm", "Only"),
        ];
        for (name, text) in files {
            for n in needles {
                assert!(!text.contains(n), "{name} names {n}");
            }
        }
    }
}
