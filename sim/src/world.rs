//! The world: scene set-up, commands, the control tick and its report.

use nalgebra::UnitQuaternion;
use serde::{Deserialize, Serialize};

use crate::contact::ContactSite;
use crate::rigid::{ContactSample, RigidCell};
use crate::soft::SoftCell;
use crate::{OocyteModel, SimConfig, SimError, Vec3, swing_twist_x};

/// The scene at t = 0: the cell centre is at the origin, the holding pipette's mouth at
/// 9 o'clock on the cell surface, `(−R, 0, 0)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneInit {
    /// Polar body angle θ at the start, degrees (docs/DESIGN.md, "Frames and units": 0° at +y, 90°
    /// at +z, about +x).
    pub polar_body_angle_deg: f64,
    /// Injection pipette tip end at the start, µm, camera frame.
    pub tip_um: Vec3,
}

/// Absolute targets in the camera frame, reached at the end of this control tick (interpolated
/// linearly over the physics substeps).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Injection pipette tip end, µm.
    pub tip_um: Vec3,
    /// Holding pipette mouth centre, µm (starts at `(−R, 0, 0)`).
    pub holding_um: Vec3,
}

/// Which part of the injection pipette touched the cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ContactClass {
    /// The end of the needle: within `tip_zone_um` of the tip along the axis.
    Tip,
    /// The side of the needle behind the tip zone.
    Belly,
}

/// One contact class during one tick, merged over the physics substeps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Contact {
    /// Tip or belly.
    pub class: ContactClass,
    /// Peak normal force over the tick, N.
    pub normal_force_n: f64,
    /// Peak indentation depth over the tick, µm.
    pub indentation_um: f64,
    /// Contact point on the needle surface at the peak, µm.
    pub point_um: Vec3,
    /// Axial distance of that point behind the tip end, µm.
    pub distance_from_tip_um: f64,
    /// Which part of the needle carried it mechanically (end face or side), at the peak.
    pub site: ContactSite,
    /// Contact pressure at the peak, Pa: the mean over the end face's annulus, or the Hertz peak
    /// of a side contact (`contact.rs`).
    pub pressure_pa: f64,
    /// Contact area at the peak, µm².
    pub area_um2: f64,
    /// The needle's friction on the cell at the peak, N.
    pub tangential_force_n: f64,
    /// Whether the needle slid over the zona at the peak (false: it dragged the surface along).
    pub slipping: bool,
    /// Whether the holding seal slid at the peak (the cell turned in its hold).
    pub hold_slipping: bool,
}

/// Why a contact harmed the cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DamageCause {
    /// The contact pressure exceeded the zona's puncture stress: the glass went through it.
    Puncture,
    /// The overlap exceeded the dent limit: the cell was over-compressed, whatever the pressure.
    Dent,
}

/// One damage event: a crossing of a damage threshold from below, during one tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DamageEvent {
    /// What was exceeded.
    pub cause: DamageCause,
    /// The contact's class (tip or belly) when it happened.
    pub class: ContactClass,
    /// Which part of the needle carried it.
    pub site: ContactSite,
    /// Contact pressure at the crossing, Pa.
    pub pressure_pa: f64,
    /// Normal force at the crossing, N.
    pub normal_force_n: f64,
    /// Overlap depth at the crossing, µm.
    pub indentation_um: f64,
}

/// What the world reports after each control tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TickReport {
    /// Simulated time at the end of the tick, s.
    pub t_s: f64,
    /// Cell centre, µm.
    pub cell_centre_um: Vec3,
    /// Cell top `P_c^top` = centre + R·ẑ, µm.
    pub cell_top_um: Vec3,
    /// Orientation relative to the start.
    pub orientation: UnitQuaternion<f64>,
    /// Signed rotation about +x since the start (right-hand rule), unwrapped, rad.
    pub roll_x_rad: f64,
    /// Magnitude of the swing about axes ⟂ x since the start, rad.
    pub off_axis_rad: f64,
    /// Polar body angle θ ∈ [0, 2π), rad: 0 at +y, π/2 at +z.
    pub polar_body_angle_rad: f64,
    /// Polar body centre, µm (just under the zona, R − d_pb/2 from the cell centre).
    pub polar_body_um: Vec3,
    /// Injection pipette tip end, µm.
    pub tip_um: Vec3,
    /// Holding pipette mouth, µm.
    pub holding_um: Vec3,
    /// Contacts during this tick, at most one per class.
    pub contacts: Vec<Contact>,
    /// New damage events this tick (the length of `damage`).
    pub damage_events: u32,
    /// The damage events of this tick, with their causes.
    pub damage: Vec<DamageEvent>,
    /// Peak indentation depth over this tick, µm (0 without contact).
    pub max_indentation_um: f64,
    /// Peak contact pressure over this tick, Pa (0 without contact).
    pub peak_pressure_pa: f64,
}

impl TickReport {
    /// The contact of `class` this tick, if any.
    pub fn contact(&self, class: ContactClass) -> Option<&Contact> {
        self.contacts.iter().find(|c| c.class == class)
    }
}

#[derive(Clone, Debug)]
enum Engine {
    Rigid(RigidCell),
    Soft(SoftCell),
}

impl Engine {
    fn contact(&self, tip: &Vec3) -> Option<ContactSample> {
        match self {
            Engine::Rigid(cell) => cell.contact(tip),
            Engine::Soft(cell) => cell.contact(tip),
        }
    }

    fn step(&mut self, tip0: &Vec3, tip1: &Vec3, hold1: &Vec3, dt: f64) -> Option<ContactSample> {
        match self {
            Engine::Rigid(cell) => cell.step(tip0, tip1, hold1, dt),
            Engine::Soft(cell) => cell.step(tip0, tip1, hold1, dt),
        }
    }
}

/// The simulated scene: oocyte, polar body, holding pipette, injection pipette, medium.
#[derive(Clone, Debug)]
pub struct World {
    config: SimConfig,
    engine: Engine,
    report: TickReport,
    ticks: u64,
    polar_body_body_frame: Vec3,
    /// Whether the overlap is currently above the dent limit (a new event needs a crossing from
    /// below).
    over_dent: bool,
    /// Whether the contact pressure is currently above the puncture stress.
    over_puncture: bool,
}

fn check_finite(what: &'static str, fields: [&'static str; 3], v: &Vec3) -> Result<(), SimError> {
    for (i, field) in fields.into_iter().enumerate() {
        if !v[i].is_finite() {
            return Err(SimError::NonFinite {
                what,
                field,
                value: v[i],
            });
        }
    }
    Ok(())
}

const TIP: [&str; 3] = ["tip_um.x", "tip_um.y", "tip_um.z"];
const HOLDING: [&str; 3] = ["holding_um.x", "holding_um.y", "holding_um.z"];

impl World {
    /// Builds the scene. Refuses an invalid config (naming the field) or a non-finite start.
    pub fn new(config: SimConfig, init: &SceneInit) -> Result<Self, SimError> {
        config.validate()?;
        if !init.polar_body_angle_deg.is_finite() {
            return Err(SimError::NonFinite {
                what: "scene init",
                field: "polar_body_angle_deg",
                value: init.polar_body_angle_deg,
            });
        }
        check_finite("scene init", TIP, &init.tip_um)?;
        let engine = match config.model {
            OocyteModel::Rigid => Engine::Rigid(RigidCell::new(&config)),
            OocyteModel::Soft => Engine::Soft(SoftCell::new(&config, &init.tip_um)),
        };
        let theta = init.polar_body_angle_deg.to_radians();
        let r = config.radius_um();
        let holding = Vec3::new(-r, 0.0, 0.0);
        let mut world = World {
            polar_body_body_frame: Vec3::new(0.0, theta.cos(), theta.sin()),
            engine,
            report: TickReport {
                t_s: 0.0,
                cell_centre_um: Vec3::zeros(),
                cell_top_um: Vec3::new(0.0, 0.0, r),
                orientation: UnitQuaternion::identity(),
                roll_x_rad: 0.0,
                off_axis_rad: 0.0,
                polar_body_angle_rad: 0.0,
                polar_body_um: Vec3::zeros(),
                tip_um: init.tip_um,
                holding_um: holding,
                contacts: Vec::new(),
                damage_events: 0,
                damage: Vec::new(),
                max_indentation_um: 0.0,
                peak_pressure_pa: 0.0,
            },
            config,
            ticks: 0,
            over_dent: false,
            over_puncture: false,
        };
        world.refresh_pose();
        // A tip starting inside the cell is reported as a contact at t = 0.
        if let Some(c) = world.engine.contact(&init.tip_um) {
            world.report.contacts.push(merge_new(&c));
            world.report.max_indentation_um = c.indentation_um;
            world.report.peak_pressure_pa = c.pressure_un_per_um2 * 1e6;
            world.over_dent = c.indentation_um > world.config.damage_indentation_um;
            world.over_puncture =
                c.pressure_un_per_um2 * 1e6 > world.config.zona_puncture_stress_pa;
        }
        Ok(world)
    }

    /// The configuration the world was built with.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The report of the last tick (or of the initial state).
    pub fn report(&self) -> &TickReport {
        &self.report
    }

    /// The soft model's mesh: its particle positions in the camera frame, µm (162 for the default
    /// mesh; the dent under the needle shows in them). `None` for the rigid model.
    pub fn soft_surface_um(&self) -> Option<Vec<Vec3>> {
        match &self.engine {
            Engine::Rigid(_) => None,
            Engine::Soft(cell) => Some(cell.surface_points_um()),
        }
    }

    /// The soft model's surface triangles, indices into [`World::soft_surface_um`] (320 for the
    /// default mesh; fixed for the world's life). `None` for the rigid model.
    pub fn soft_surface_triangles(&self) -> Option<&[[u32; 3]]> {
        match &self.engine {
            Engine::Rigid(_) => None,
            Engine::Soft(cell) => Some(cell.surface_triangles()),
        }
    }

    /// The soft model's rapier steps so far (one per [`crate::MESH_DT_S`] of scene time while the
    /// needle is near the cell, none while the undented mesh rests). `None` for the rigid model.
    pub fn soft_mesh_steps(&self) -> Option<u64> {
        match &self.engine {
            Engine::Rigid(_) => None,
            Engine::Soft(cell) => Some(cell.mesh_steps()),
        }
    }

    /// Number of control ticks stepped so far.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// One control tick (1/control_hz s). A non-finite command is refused and the world is left
    /// unchanged.
    pub fn step(&mut self, cmd: &Command) -> Result<&TickReport, SimError> {
        check_finite("command", TIP, &cmd.tip_um)?;
        check_finite("command", HOLDING, &cmd.holding_um)?;
        let n = self.config.substeps;
        let dt = self.config.physics_dt_s();
        let (tip_start, hold_start) = (self.report.tip_um, self.report.holding_um);
        // Reuse the report's buffers: a tick allocates nothing once both classes have been seen
        // (and damage, which ends an attempt, is rare).
        let mut contacts = std::mem::take(&mut self.report.contacts);
        contacts.clear();
        let mut damage = std::mem::take(&mut self.report.damage);
        damage.clear();
        let mut max_indentation = 0.0_f64;
        let mut peak_pressure = 0.0_f64;
        let mut roll = self.report.roll_x_rad;
        let dent_limit = self.config.damage_indentation_um;
        let puncture_un_per_um2 = self.config.zona_puncture_stress_pa * 1e-6;
        let mut tip_prev = tip_start;
        for i in 1..=n {
            let s = f64::from(i) / f64::from(n);
            let tip = tip_start + (cmd.tip_um - tip_start) * s;
            let hold = hold_start + (cmd.holding_um - hold_start) * s;
            let sample = self.engine.step(&tip_prev, &tip, &hold, dt);
            tip_prev = tip;
            // Unwrap the twist against the previous substep (a substep turns far less than π).
            let (twist, _) = swing_twist_x(&self.orientation());
            roll = unwrap_near(twist, roll);
            let depth = sample.as_ref().map_or(0.0, |c| c.indentation_um);
            let pressure = sample.as_ref().map_or(0.0, |c| c.pressure_un_per_um2);
            if let Some(c) = &sample {
                if pressure > puncture_un_per_um2 && !self.over_puncture {
                    damage.push(damage_event(DamageCause::Puncture, c));
                }
                if depth > dent_limit && !self.over_dent {
                    damage.push(damage_event(DamageCause::Dent, c));
                }
            }
            self.over_puncture = pressure > puncture_un_per_um2;
            self.over_dent = depth > dent_limit;
            if let Some(c) = sample {
                max_indentation = max_indentation.max(c.indentation_um);
                peak_pressure = peak_pressure.max(c.pressure_un_per_um2 * 1e6);
                match contacts.iter_mut().find(|m| m.class == c.class) {
                    Some(m) => {
                        if c.indentation_um > m.indentation_um {
                            *m = merge_new(&c);
                        }
                    }
                    None => contacts.push(merge_new(&c)),
                }
            }
        }
        self.ticks += 1;
        self.report.t_s = self.ticks as f64 * self.config.control_dt_s();
        self.report.tip_um = cmd.tip_um;
        self.report.holding_um = cmd.holding_um;
        self.report.roll_x_rad = roll;
        self.report.contacts = contacts;
        self.report.damage_events = damage.len() as u32;
        self.report.damage = damage;
        self.report.max_indentation_um = max_indentation;
        self.report.peak_pressure_pa = peak_pressure;
        self.refresh_pose();
        Ok(&self.report)
    }

    fn orientation(&self) -> UnitQuaternion<f64> {
        match &self.engine {
            Engine::Rigid(cell) => cell.orientation,
            Engine::Soft(cell) => cell.orientation,
        }
    }

    fn centre(&self) -> Vec3 {
        match &self.engine {
            Engine::Rigid(cell) => cell.centre,
            Engine::Soft(cell) => cell.centre,
        }
    }

    /// Recomputes the pose-derived fields of the report from the engine state.
    fn refresh_pose(&mut self) {
        let q = self.orientation();
        let c = self.centre();
        let r = self.config.radius_um();
        let (_, swing) = swing_twist_x(&q);
        let dir = q * self.polar_body_body_frame;
        let theta = dir.z.atan2(dir.y).rem_euclid(std::f64::consts::TAU);
        self.report.cell_centre_um = c;
        self.report.cell_top_um = c + Vec3::new(0.0, 0.0, r);
        self.report.orientation = q;
        self.report.off_axis_rad = swing;
        // rem_euclid can return TAU itself for tiny negative inputs; keep θ in [0, 2π).
        self.report.polar_body_angle_rad = if theta >= std::f64::consts::TAU {
            0.0
        } else {
            theta
        };
        self.report.polar_body_um = c + dir * (r - 0.5 * self.config.polar_body_diameter_um);
    }
}

fn merge_new(c: &ContactSample) -> Contact {
    Contact {
        class: c.class,
        normal_force_n: c.normal_force_un * 1e-6,
        indentation_um: c.indentation_um,
        point_um: c.point_um,
        distance_from_tip_um: c.axial_from_tip_um,
        site: c.site,
        pressure_pa: c.pressure_un_per_um2 * 1e6,
        area_um2: c.area_um2,
        tangential_force_n: c.tangential_force_un * 1e-6,
        slipping: c.slipping,
        hold_slipping: c.hold_slipping,
    }
}

fn damage_event(cause: DamageCause, c: &ContactSample) -> DamageEvent {
    DamageEvent {
        cause,
        class: c.class,
        site: c.site,
        pressure_pa: c.pressure_un_per_um2 * 1e6,
        normal_force_n: c.normal_force_un * 1e-6,
        indentation_um: c.indentation_um,
    }
}

/// The angle equal to `angle` modulo 2π that is nearest to `reference`.
fn unwrap_near(angle: f64, reference: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    angle + ((reference - angle) / tau).round() * tau
}
