//! The fast oocyte model: a rigid sphere in an overdamped (Stokes) medium, held by a compliant
//! suction hold and touched by the needle through a compliant penalty contact.
//!
//! At low Reynolds number the cell has no inertia worth the name (m/(6πηR) ≈ 1 ms, and the
//! contact relaxation ζ/k ≈ 10 µs is far shorter still), so this model drops inertia altogether:
//! each physics step solves the mobility problem `D u = f(x + u·dt, u)` for the generalised
//! velocity `u = (v, ω)` by backward Euler, linearised once (a 6×6 SPD solve). Backward Euler is
//! unconditionally stable for the stiff contact and hold springs, and in the quasi-static limit
//! that governs here its results do not depend on the step (behaviour test 6). There is no
//! inertia to scale, so no result can depend on one.
//!
//! Forces (µN, µm, s):
//! - medium: `−6πηR v`, `−8πηR³ ω`;
//! - holding pipette: an anisotropic spring between the cell's material point at 9 o'clock (on the
//!   x axis, so rotation about x leaves it in place) and the pipette mouth; a tilt spring of the
//!   end face resisting swing about y and z; Coulomb friction of the suction-loaded rim resisting
//!   roll about x;
//! - needle: the zona's normal force `F_n(δ)` along the contact normal (δ = the needle's overlap
//!   with the sphere; shell bending in series with the local end-face or side indentation,
//!   `contact.rs`), and Coulomb friction with elastic stick, at most `μ · F_n`, at the contact
//!   point (here the middle of the overlap with the sphere).
//!
//! The solve itself lives in `mobility.rs`, shared with the soft model's rigid motion.

use nalgebra::UnitQuaternion;

use crate::contact::{ContactLaw, ContactMechanics, ContactSite};
use crate::mobility::{FrictionState, Mobility, MobilityContact, MobilityStep, StepInput};
use crate::needle::Needle;
use crate::{ContactClass, SimConfig, Vec3};

/// What the needle contact did in one physics step (after the step).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ContactSample {
    pub class: ContactClass,
    pub site: ContactSite,
    pub normal_force_un: f64,
    pub indentation_um: f64,
    pub point_um: Vec3,
    pub axial_from_tip_um: f64,
    /// Contact pressure, µN/µm² (`contact.rs`).
    pub pressure_un_per_um2: f64,
    pub area_um2: f64,
    /// Magnitude of the needle's friction on the cell over the step, µN.
    pub tangential_force_un: f64,
    /// Whether the needle slid over the zona during the step.
    pub slipping: bool,
    /// Whether the holding seal slid during the step (the cell turned in its hold).
    pub hold_slipping: bool,
}

impl ContactSample {
    /// A sample from the contact law's mechanics at `depth` (the class from the tip zone), with
    /// the friction of `step` if one was taken.
    pub(crate) fn new(
        tip_zone: f64,
        depth: f64,
        mech: &ContactMechanics,
        point_um: Vec3,
        axial_from_tip_um: f64,
        step: Option<&MobilityStep>,
    ) -> Self {
        ContactSample {
            class: if axial_from_tip_um <= tip_zone {
                ContactClass::Tip
            } else {
                ContactClass::Belly
            },
            site: mech.site,
            normal_force_un: mech.force_un,
            indentation_um: depth,
            point_um,
            axial_from_tip_um,
            pressure_un_per_um2: mech.pressure_un_per_um2,
            area_um2: mech.area_um2,
            tangential_force_un: step.map_or(0.0, |s| s.friction_un.norm()),
            slipping: step.is_some_and(|s| s.needle_slipping),
            hold_slipping: step.is_some_and(|s| s.hold_slipping),
        }
    }
}

/// The rigid cell's state.
#[derive(Clone, Debug)]
pub(crate) struct RigidCell {
    pub centre: Vec3,
    pub orientation: UnitQuaternion<f64>,
    radius: f64,
    tip_zone: f64,
    mobility: Mobility,
    law: ContactLaw,
    friction: FrictionState,
    needle: Needle,
}

impl RigidCell {
    pub(crate) fn new(config: &SimConfig) -> Self {
        RigidCell {
            centre: Vec3::zeros(),
            orientation: UnitQuaternion::identity(),
            radius: config.radius_um(),
            tip_zone: config.tip_zone_um,
            mobility: Mobility::new(config),
            law: ContactLaw::new(config),
            friction: FrictionState::default(),
            needle: Needle::new(config),
        }
    }

    /// Contact of the needle (tip end at `tip`) with the cell in its current state, if any, with
    /// the friction of `step`.
    fn sample(&self, tip: &Vec3, step: Option<&MobilityStep>) -> Option<ContactSample> {
        let q = self.needle.query(tip, &self.centre, self.radius)?;
        let depth = self.radius - q.signed_distance_um;
        if depth <= 0.0 {
            return None;
        }
        let mech = self.law.evaluate(depth, q.axial_from_tip_um);
        Some(ContactSample::new(
            self.tip_zone,
            depth,
            &mech,
            q.surface_point_um,
            q.axial_from_tip_um,
            step,
        ))
    }

    /// Contact of the needle (tip end at `tip`) with the cell in its current state, if any.
    pub(crate) fn contact(&self, tip: &Vec3) -> Option<ContactSample> {
        self.sample(tip, None)
    }

    /// One physics step of length `dt`: the needle tip moves from `tip0` to `tip1` and the holding
    /// pipette mouth to `hold1` over the step. Returns the contact after the step.
    pub(crate) fn step(
        &mut self,
        tip0: &Vec3,
        tip1: &Vec3,
        hold1: &Vec3,
        dt: f64,
    ) -> Option<ContactSample> {
        let radius = self.radius;
        // Needle contact, with the needle at its end-of-step position; the friction acts at the
        // middle of the overlap.
        let contact = self
            .needle
            .query(tip1, &self.centre, radius)
            .filter(|q| radius - q.signed_distance_um > 0.0)
            .map(|q| {
                let depth = radius - q.signed_distance_um;
                let mech = self.law.evaluate(depth, q.axial_from_tip_um);
                MobilityContact {
                    normal: q.normal,
                    offset_um: -q.normal * (radius - 0.5 * depth),
                    force_un: mech.force_un,
                    stiffness_un_per_um: mech.stiffness_un_per_um,
                    tangential_stiffness_un_per_um: mech.tangential_stiffness_un_per_um,
                }
            });
        let u = self.mobility.step(
            &mut self.friction,
            StepInput {
                centre: &self.centre,
                orientation: &self.orientation,
                radius,
                hold1,
                contact: contact.as_ref(),
                tip0,
                tip1,
                dt,
            },
        );
        u.apply(&mut self.centre, &mut self.orientation, dt);
        self.sample(tip1, contact.is_some().then_some(&u))
    }
}
