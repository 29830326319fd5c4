//! Attempt segmentation and classification (docs/DESIGN.md, "Episodes, attempts, metrics").
//!
//! With an operator model, an attempt is one stroke cycle as the model marks it (lower → stroke →
//! lift); contacts the model did not plan (e.g. running into the cell while moving over it) form
//! their own attempts, one per contact episode. Without an operator model (a recorded session),
//! attempts are contact episodes — contacts separated by at least [`AttemptThresholds::gap_s`]
//! without contact — and misses are not counted. A contact that already exists at t = 0 (the
//! experimenter's placement of the pipette, before the operator acts) is not an attempt, nor is
//! a contact that outlasts the end of a marked attempt (it belongs to that attempt).

use microassist_sim::{ContactClass, TickReport, swing_twist_x};
use nalgebra::UnitQuaternion;
use serde::{Deserialize, Serialize};

use crate::EnvError;
use crate::error::{in_range, positive};

/// Classification thresholds: documented, configurable parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AttemptThresholds {
    /// A success needs |roll_x| over the attempt of at least this, degrees (5°: docs/DESIGN.md,
    /// "Episodes, attempts, metrics").
    pub min_roll_deg: f64,
    /// A success allows off-axis rotation up to this fraction of |roll_x| (30 %: docs/DESIGN.md,
    /// "Episodes, attempts, metrics").
    pub max_off_axis_fraction: f64,
    /// Contacts separated by at least this without contact are separate episodes, s (200 ms).
    pub gap_s: f64,
}

impl Default for AttemptThresholds {
    fn default() -> Self {
        Self {
            min_roll_deg: 5.0,
            max_off_axis_fraction: 0.3,
            gap_s: 0.2,
        }
    }
}

impl AttemptThresholds {
    /// Refuses non-finite or out-of-range thresholds.
    pub fn validate(&self, file: &str) -> Result<(), EnvError> {
        in_range(file, "attempts.min_roll_deg", self.min_roll_deg, 0.0, 180.0)?;
        in_range(
            file,
            "attempts.max_off_axis_fraction",
            self.max_off_axis_fraction,
            0.0,
            10.0,
        )?;
        positive(file, "attempts.gap_s", self.gap_s)
    }
}

/// How an attempt ended (exactly one per attempt).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AttemptClass {
    /// Belly contact only, |roll_x| ≥ min, off-axis ≤ fraction·|roll_x|, no damage.
    Success,
    /// Any contact that is not a success.
    Collision,
    /// No contact.
    Miss,
}

/// One classified attempt.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Attempt {
    /// Start, s.
    pub start_s: f64,
    /// End, s.
    pub end_s: f64,
    /// The class.
    pub class: AttemptClass,
    /// Whether the operator model planned it (false: an unplanned contact or a contact episode
    /// of a recorded session).
    pub planned: bool,
    /// Net signed roll about x over the attempt, rad.
    pub roll_x_rad: f64,
    /// Largest off-axis rotation during the attempt relative to its start, rad.
    pub off_axis_rad: f64,
    /// Any belly contact.
    pub belly_contact: bool,
    /// Any tip contact.
    pub tip_contact: bool,
    /// Damage events during the attempt.
    pub damage_events: u32,
    /// Peak indentation during the attempt, µm.
    pub peak_indentation_um: f64,
}

#[derive(Clone, Debug)]
struct Open {
    start_s: f64,
    planned: bool,
    q0: UnitQuaternion<f64>,
    roll0: f64,
    roll_now: f64,
    off_axis: f64,
    belly: bool,
    tip: bool,
    damage: u32,
    peak_ind: f64,
    last_contact_s: f64,
}

impl Open {
    fn new(t: f64, planned: bool, before: &TickReport) -> Self {
        Self {
            start_s: t,
            planned,
            q0: before.orientation,
            roll0: before.roll_x_rad,
            roll_now: before.roll_x_rad,
            off_axis: 0.0,
            belly: false,
            tip: false,
            damage: 0,
            peak_ind: 0.0,
            last_contact_s: t,
        }
    }

    fn absorb(&mut self, r: &TickReport) {
        let rel = r.orientation * self.q0.inverse();
        let (_, swing) = swing_twist_x(&rel);
        self.off_axis = self.off_axis.max(swing);
        self.roll_now = r.roll_x_rad;
        if r.contact(ContactClass::Belly).is_some() {
            self.belly = true;
        }
        if r.contact(ContactClass::Tip).is_some() {
            self.tip = true;
        }
        if !r.contacts.is_empty() {
            self.last_contact_s = r.t_s;
        }
        self.damage += r.damage_events;
        self.peak_ind = self.peak_ind.max(r.max_indentation_um);
    }

    fn close(self, end_s: f64, th: &AttemptThresholds) -> Attempt {
        let roll = self.roll_now - self.roll0;
        let class = if !self.belly && !self.tip {
            AttemptClass::Miss
        } else if self.belly
            && !self.tip
            && roll.abs() >= th.min_roll_deg.to_radians()
            && self.off_axis <= th.max_off_axis_fraction * roll.abs()
            && self.damage == 0
        {
            AttemptClass::Success
        } else {
            AttemptClass::Collision
        };
        Attempt {
            start_s: self.start_s,
            end_s,
            class,
            planned: self.planned,
            roll_x_rad: roll,
            off_axis_rad: self.off_axis,
            belly_contact: self.belly,
            tip_contact: self.tip,
            damage_events: self.damage,
            peak_indentation_um: self.peak_ind,
        }
    }
}

/// Segments a stream of tick reports into attempts.
#[derive(Clone, Debug)]
pub struct AttemptTracker {
    th: AttemptThresholds,
    /// Operator-marked attempts (true) or contact episodes only (false).
    marked: bool,
    planned: Option<Open>,
    unplanned: Option<Open>,
    /// Still inside a contact that is not a new attempt: the one that existed at t = 0, or one
    /// that outlasts the end of an operator-marked attempt.
    lingering: bool,
    done: Vec<Attempt>,
    prev: TickReport,
}

impl AttemptTracker {
    /// A tracker starting from the world's initial report. `marked`: attempts come from the
    /// operator model's marks (false for recorded sessions and policy-driven envs).
    pub fn new(th: AttemptThresholds, marked: bool, initial: &TickReport) -> Self {
        Self {
            th,
            marked,
            planned: None,
            unplanned: None,
            lingering: !initial.contacts.is_empty(),
            done: Vec::new(),
            prev: initial.clone(),
        }
    }

    /// Feeds the report of one tick and whether the operator's attempt is open during it.
    /// Returns the attempts that closed at this tick.
    pub fn push(&mut self, r: &TickReport, operator_open: bool) -> &[Attempt] {
        let n0 = self.done.len();
        let contact = !r.contacts.is_empty();
        if self.lingering && !contact {
            self.lingering = false;
        }
        // operator-marked attempts
        if self.marked {
            if operator_open && self.planned.is_none() {
                if let Some(u) = self.unplanned.take() {
                    self.done.push(u.close(self.prev.t_s, &self.th));
                }
                self.planned = Some(Open::new(self.prev.t_s, true, &self.prev));
            }
            if let Some(p) = &mut self.planned {
                p.absorb(r);
            }
            if !operator_open && let Some(p) = self.planned.take() {
                self.done.push(p.close(r.t_s, &self.th));
                // a contact that outlasts the operator's mark belongs to the closed attempt
                self.lingering = contact;
            }
        }
        let in_initial = self.lingering && contact;
        // contact episodes outside marked attempts
        let outside = self.planned.is_none() && !(self.marked && operator_open);
        if outside && !in_initial {
            if contact && self.unplanned.is_none() {
                self.unplanned = Some(Open::new(self.prev.t_s, false, &self.prev));
            }
            if let Some(u) = &mut self.unplanned {
                u.absorb(r);
                if !contact && r.t_s - u.last_contact_s >= self.th.gap_s - 1e-9 {
                    let end = u.last_contact_s;
                    if let Some(u) = self.unplanned.take() {
                        self.done.push(u.close(end, &self.th));
                    }
                }
            }
        }
        self.prev = r.clone();
        &self.done[n0..]
    }

    /// Closes whatever is open (end of the episode) and returns all attempts.
    pub fn finish(mut self) -> Vec<Attempt> {
        let t = self.prev.t_s;
        if let Some(p) = self.planned.take() {
            self.done.push(p.close(t, &self.th));
        }
        if let Some(u) = self.unplanned.take() {
            let end = u.last_contact_s;
            self.done.push(u.close(end, &self.th));
        }
        self.done
    }

    /// Attempts closed so far.
    pub fn attempts(&self) -> &[Attempt] {
        &self.done
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use microassist_sim::Contact;
    use nalgebra::Vector3;

    fn report(
        t: f64,
        roll_deg: f64,
        swing_deg: f64,
        contacts: &[ContactClass],
        damage: u32,
    ) -> TickReport {
        let twist = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll_deg.to_radians());
        let swing = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), swing_deg.to_radians());
        TickReport {
            t_s: t,
            cell_centre_um: Vector3::zeros(),
            cell_top_um: Vector3::new(0.0, 0.0, 67.0),
            orientation: swing * twist,
            roll_x_rad: roll_deg.to_radians(),
            off_axis_rad: swing_deg.to_radians(),
            polar_body_angle_rad: 0.0,
            polar_body_um: Vector3::zeros(),
            tip_um: Vector3::zeros(),
            holding_um: Vector3::zeros(),
            contacts: contacts
                .iter()
                .map(|&class| Contact {
                    class,
                    normal_force_n: 1e-6,
                    indentation_um: 5.0,
                    point_um: Vector3::zeros(),
                    distance_from_tip_um: 20.0,
                    site: microassist_sim::ContactSite::Side,
                    pressure_pa: 5e3,
                    area_um2: 200.0,
                    tangential_force_n: 0.0,
                    slipping: false,
                    hold_slipping: true,
                })
                .collect(),
            damage_events: damage,
            damage: Vec::new(),
            max_indentation_um: if contacts.is_empty() { 0.0 } else { 5.0 },
            peak_pressure_pa: if contacts.is_empty() { 0.0 } else { 5e3 },
        }
    }

    /// Runs one marked attempt over ticks 1..=10 with `f(i)` giving each report; the operator
    /// closes it at tick 11 (that tick still belongs to the attempt).
    fn one(f: impl Fn(usize) -> TickReport) -> Attempt {
        let mut tr = AttemptTracker::new(
            AttemptThresholds::default(),
            true,
            &report(0.0, 0.0, 0.0, &[], 0),
        );
        for i in 1..=10 {
            tr.push(&f(i), true);
        }
        tr.push(&f(11), false);
        let a = tr.finish();
        assert_eq!(a.len(), 1, "{a:?}");
        a[0].clone()
    }

    use ContactClass::{Belly, Tip};

    #[test]
    fn belly_stroke_with_roll_is_a_success() {
        let a = one(|i| report(i as f64 * 0.04, -(i as f64), 0.0, &[Belly], 0));
        assert_eq!(a.class, AttemptClass::Success);
        assert!(
            (a.roll_x_rad.to_degrees() + 11.0).abs() < 1e-9,
            "the closing tick counts"
        );
    }

    #[test]
    fn too_little_roll_is_a_collision() {
        let a = one(|i| report(i as f64 * 0.04, -0.4 * i as f64, 0.0, &[Belly], 0));
        assert_eq!(
            a.class,
            AttemptClass::Collision,
            "4° < 5°: pushing without x-rotation"
        );
    }

    #[test]
    fn tip_contact_off_axis_or_damage_is_a_collision() {
        let tip = one(|i| report(i as f64 * 0.04, -(i as f64), 0.0, &[Belly, Tip], 0));
        assert_eq!(tip.class, AttemptClass::Collision);
        let off = one(|i| report(i as f64 * 0.04, -(i as f64), 0.4 * i as f64, &[Belly], 0));
        assert_eq!(
            off.class,
            AttemptClass::Collision,
            "off-axis 4° > 30 % of 10°"
        );
        let ok = one(|i| report(i as f64 * 0.04, -(i as f64), 0.25 * i as f64, &[Belly], 0));
        assert_eq!(ok.class, AttemptClass::Success, "off-axis 2.5° ≤ 3°");
        let dmg = one(|i| {
            report(
                i as f64 * 0.04,
                -(i as f64),
                0.0,
                &[Belly],
                u32::from(i == 5),
            )
        });
        assert_eq!(dmg.class, AttemptClass::Collision);
    }

    #[test]
    fn no_contact_is_a_miss() {
        let a = one(|i| report(i as f64 * 0.04, 0.0, 0.0, &[], 0));
        assert_eq!(a.class, AttemptClass::Miss);
    }

    #[test]
    fn contact_episodes_split_on_a_200_ms_gap() {
        let mut tr = AttemptTracker::new(
            AttemptThresholds::default(),
            false,
            &report(0.0, 0.0, 0.0, &[], 0),
        );
        // contact 1..=3, gap of 4 ticks (160 ms) → same episode, contact 8..=9, gap ≥ 200 ms
        let pattern = [
            0, 1, 1, 1, 0, 0, 0, 0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0,
        ];
        for (i, &c) in pattern.iter().enumerate().skip(1) {
            let cs: &[ContactClass] = if c == 1 { &[Tip] } else { &[] };
            tr.push(&report(i as f64 * 0.04, 0.0, 0.0, cs, 0), false);
        }
        let a = tr.finish();
        assert_eq!(a.len(), 2, "{a:?}");
        assert!(
            a.iter()
                .all(|a| a.class == AttemptClass::Collision && !a.planned)
        );
    }

    #[test]
    fn the_initial_contact_is_not_an_attempt() {
        let start = report(0.0, 0.0, 0.0, &[Tip], 0);
        let mut tr = AttemptTracker::new(AttemptThresholds::default(), true, &start);
        tr.push(&report(0.04, 0.0, 0.0, &[Tip], 0), false);
        tr.push(&report(0.08, 0.0, 0.0, &[], 0), false);
        for i in 3..12 {
            tr.push(&report(i as f64 * 0.04, 0.0, 0.0, &[], 0), false);
        }
        assert!(tr.finish().is_empty());
    }

    #[test]
    fn unplanned_contact_outside_strokes_counts() {
        let mut tr = AttemptTracker::new(
            AttemptThresholds::default(),
            true,
            &report(0.0, 0.0, 0.0, &[], 0),
        );
        tr.push(&report(0.04, 0.0, 0.0, &[Tip], 0), false);
        for i in 2..10 {
            tr.push(&report(i as f64 * 0.04, 0.0, 0.0, &[], 0), false);
        }
        let a = tr.finish();
        assert_eq!(a.len(), 1);
        assert_eq!(a[0].class, AttemptClass::Collision);
        assert!(!a[0].planned);
    }

    #[test]
    fn thresholds_validate() {
        let t = AttemptThresholds {
            gap_s: f64::INFINITY,
            ..Default::default()
        };
        let e = t.validate("task.toml").unwrap_err().to_string();
        assert!(e.contains("attempts.gap_s"), "{e}");
    }
}
