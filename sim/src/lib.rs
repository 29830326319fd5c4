//! # microassist-sim
//!
//! The simulated microscope scene of oocyte rotation (docs/DESIGN.md, "Physics"): an oocyte held by
//! suction on a holding pipette at 9 o'clock, a polar body on its surface, and a tapered glass
//! injection pipette (tip pointing to −x) that touches it, in an overdamped culture medium.
//! Every control tick (25 Hz) the world takes absolute targets for the injection pipette tip and
//! the holding pipette and reports the cell's pose, its rotation about x and off it, the polar
//! body angle θ, every contact classified as **tip** or **belly** with its normal force and
//! measured indentation depth, and damage events.
//!
//! Frames and units: camera frame (+x toward the injection pipette at 3 o'clock, +y image up,
//! +z toward the objective), µm, s, N. `roll_x` follows the right-hand rule about +x: a belly
//! stroke toward +y over the cell top drags the top surface toward +y, which is a **negative**
//! roll (ω = −v/R·x̂), and the polar body angle θ decreases by the same amount.
//!
//! ```
//! use microassist_sim::{Command, SceneInit, SimConfig, Vec3, World};
//! let config = SimConfig::default();
//! let r = config.radius_um();
//! let init = SceneInit { polar_body_angle_deg: 90.0, tip_um: Vec3::new(-30.0, -20.0, r + 20.0) };
//! let mut world = World::new(config, &init)?;
//! let holding_um = world.report().holding_um;
//! // Lower the belly onto the top, then stroke along +y: the cell rolls about x (negatively).
//! for i in 0..10 {
//!     let z = r + 20.0 - 2.4 * f64::from(i + 1);
//!     world.step(&Command { tip_um: Vec3::new(-30.0, -20.0, z), holding_um })?;
//! }
//! for i in 0..25 {
//!     let y = -20.0 + 40.0 * f64::from(i + 1) / 25.0;
//!     world.step(&Command { tip_um: Vec3::new(-30.0, y, r - 4.0), holding_um })?;
//! }
//! assert!(world.report().roll_x_rad < -0.2);
//! # Ok::<(), microassist_sim::SimError>(())
//! ```
//!
//! ## Contact mechanics (`contact.rs`, `mobility.rs`; sources in [`SimConfig`]'s field docs)
//! - **Normal force**: the needle's overlap δ with the undeformed sphere is shared by the zona
//!   shell's bending (Reissner's point-load stiffness `4Eh²/(R√(3(1−ν²)))`, 0.134 N/m at
//!   E = 15 kPa, h = 15 µm) and the local indentation under the glass: a flat punch on the
//!   **end face** (the pipette's opening, an 8/6 µm annulus of 22 µm²), a Hertz contact on the
//!   **side** (the tapered shaft across the sphere). A 1 µN belly touch spreads over ≈ 250 µm²
//!   (peak 6 kPa); the same force on the end face is 45 kPa.
//! - **Damage** carries its cause ([`DamageCause`]): a **puncture** when the contact pressure
//!   passes the zona's puncture stress (100 kPa: the default pipette breaks through at ≈ 2.2 µN,
//!   ≈ 30 µm of overlap; a belly stays at a few kPa), a **dent** when the overlap passes
//!   `damage_indentation_um` (30 µm) whatever the pressure.
//! - **Roll** emerges from friction: the needle's Coulomb friction (μ = 0.1, elastic stick of
//!   Mindlin stiffness, slip at μ·F_n) drags the zona against the holding pipette's rim, which
//!   the suction (1 kPa over the 25 µm mouth: 0.49 µN) and the cell's push load; the rim resists
//!   with at most μ·N·r_i. The medium's drag hardly counts. A belly stroke along +y at the top
//!   rolls the cell (negatively, right-hand rule) once `F_n > ΔPπr_i³/(R − r_i)` ≈ 0.11 µN
//!   (≈ 2 µm of belly overlap): above it the contact sticks and the cell rolls without slip at
//!   the contact point (roll per µm of stroke 1/(R − δ/2)); below it the needle slides over a
//!   cell that only twists in its seal. The 50 µm stroke of the behaviour tests at 5 µm of
//!   overlap rolls 0.84·s/R (−0.624 rad; the fixed-height stroke is lighter at its ends over
//!   the curved top), independent of the stroke's speed.
//!
//! ## Models
//! - [`OocyteModel::Rigid`] (default): a rigid sphere with compliant penalty contact in Stokes
//!   flow, integrated without inertia by backward Euler (see `rigid.rs` for the equations;
//!   the mobility solve, `mobility.rs`, is shared with the soft model).
//!   Contacts are found with parry3d (rapier's geometry) against a rounded cone.
//! - [`OocyteModel::Soft`]: rapier 0.36's soft body (`SoftBodyBuilder::sphere`, 162 particles)
//!   stepped in the cell's own frame every 10 ms ([`MESH_DT_S`]; not at all while the needle is
//!   away and the mesh undented) with the ring at 9 o'clock pinned by the seal and the needle
//!   a kinematic rapier body pressing a dent into it; the cell's rigid motion is the same
//!   overdamped mobility solve as the rigid model's. The deformed mesh decides whether the needle
//!   touches and where the friction acts (its reaction shears the mesh); the normal force is the
//!   same contact law on the overlap with the undeformed sphere. It agrees with the rigid model
//!   on contact class, damage and roll (within the stated 5 % on the 50 µm belly stroke) at a few
//!   tens of times real time in contact, more when the needle is away, against more than 1000×
//!   for the rigid model (`cargo bench -p microassist-sim` prints both). `soft.rs` has the design, its constants with reasons,
//!   and the probes that shaped it. [`World::soft_surface_um`] gives the mesh (camera frame)
//!   for drawing or checking the dent.
//!
//! ## Config keys ([`SimConfig`], serde, unknown keys refused)
//! `cell_diameter_um`, `model` (`"rigid"`/`"soft"`), `control_hz`, `substeps`,
//! `viscosity_pa_s`, `zona_elastic_modulus_pa`, `zona_poisson_ratio`, `zona_thickness_um`,
//! `zona_puncture_stress_pa`, `damage_indentation_um`, `friction_coefficient`,
//! `holding_suction_pa`, `holding_inner_diameter_um`, `holding_axial_stiffness_n_per_m`,
//! `holding_lateral_stiffness_n_per_m`, `holding_seal_radius_um`, `tip_diameter_um`,
//! `tip_inner_diameter_um`, `needle_taper_half_angle_deg`, `needle_length_um`, `tip_zone_um`,
//! `polar_body_diameter_um`. Each field's doc gives its unit and its source or range. The soft
//! model adds no keys: its mesh resolution, material frequency and seal ring are documented
//! constants in `soft.rs`.

mod config;
mod contact;
mod digest;
mod error;
mod mobility;
mod needle;
pub mod path;
mod rigid;
mod soft;
mod world;

pub use config::{OocyteModel, SimConfig};
pub use contact::ContactSite;
pub use digest::TrajectoryDigest;
pub use error::SimError;
pub use mobility::HOLD_STICK_WINDUP_RAD;
pub use soft::MESH_DT_S;
pub use world::{
    Command, Contact, ContactClass, DamageCause, DamageEvent, SceneInit, TickReport, World,
};

/// A 3-D vector in µm (camera frame): the project's vocabulary across crates.
pub use microassist_core::Vec3;

/// Swing–twist decomposition of `q` about +x: `(twist, swing)`, rad. `twist` is the signed
/// rotation about +x in (−π, π] (right-hand rule); `swing` the magnitude in [0, π] of the
/// remaining rotation about an axis ⟂ x, with `q = swing · twist`.
pub fn swing_twist_x(q: &nalgebra::UnitQuaternion<f64>) -> (f64, f64) {
    let (w, x) = (q.w, q.i);
    let norm = (w * w + x * x).sqrt();
    if norm < 1e-12 {
        // A half-turn about an axis ⟂ x: the twist is undefined; call it zero.
        return (0.0, std::f64::consts::PI);
    }
    let mut twist = 2.0 * x.atan2(w);
    // Map to (−π, π] (q and −q are the same rotation).
    let pi = std::f64::consts::PI;
    if twist > pi {
        twist -= 2.0 * pi;
    } else if twist <= -pi {
        twist += 2.0 * pi;
    }
    // The swing quaternion q·twist⁻¹ has scalar part norm (|w_s| = sqrt(w² + x²)).
    let swing = 2.0 * norm.min(1.0).acos();
    (twist, swing)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Vector3};

    #[test]
    fn swing_twist_recovers_a_composed_rotation() {
        let twist = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.7);
        let swing = UnitQuaternion::from_axis_angle(
            &nalgebra::Unit::new_normalize(Vector3::new(0.0, 1.0, 2.0)),
            0.2,
        );
        let (t, s) = swing_twist_x(&(swing * twist));
        assert!((t - 0.7).abs() < 1e-12, "{t}");
        assert!((s - 0.2).abs() < 1e-12, "{s}");
        let (t, s) = swing_twist_x(&UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -3.0));
        assert!((t + 3.0).abs() < 1e-12 && s.abs() < 1e-7, "{t} {s}");
    }

    #[test]
    fn right_hand_rule_about_x_turns_y_into_z() {
        let q = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        let v = q * Vector3::y();
        assert!((v - Vector3::z()).norm() < 1e-12);
        assert!((swing_twist_x(&q).0 - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }
}
