//! The soft oocyte model: rapier 0.36's soft body (`SoftBodyBuilder::sphere`) for the zona's
//! deformation under the needle, carried by the cell's overdamped rigid motion.
//!
//! ## Split: a floating frame
//! The held cell moves in two ways on very different time scales. Its **rigid motion** (the roll
//! about x that a belly stroke drives, the small shift of the hold) is overdamped: in Stokes flow
//! it is set by the balance of forces and torques at every instant. Its **deformation** (the dent
//! the needle presses into the zona) is local and elastic. This model gives each to the tool that
//! suits it:
//! - rapier steps the soft body in the **cell's own frame** (origin at the cell centre, axes
//!   turning with the cell). The particles within `holding_seal_radius_um` (the end face's mean
//!   radius, 32 µm) of 9 o'clock are pinned: the suction holds the zona to the pipette's mouth
//!   and end face (7 particles at the default size). The needle is a kinematic rapier body (a
//!   round cone, the same shape as the rigid model's) placed at every rapier step at its
//!   commanded pose seen from that frame (see "Cost" for the cadence). It presses the mesh in; the mesh's elasticity spreads and
//!   relaxes the dent.
//! - the rigid motion `u = (v, ω)` is solved without inertia by backward Euler from the rigid
//!   model's mobility law (medium drag, hold spring, face tilt, seal roll damper; the same solve,
//!   `mobility.rs`, that the rigid model calls; `rigid.rs` has the physics).
//!
//! What each side decides about the needle contact:
//! - **the mesh** decides *whether* the needle touches the cell (some deformed surface triangle
//!   within the skin plus [`TOUCH_MARGIN_UM`] of the needle, by parry's triangle–round-cone contact
//!   query), *where* the tangential force acts (the nearest touching point on the deformed surface)
//!   and on which particles its reaction lands (barycentric shares of every touching triangle);
//! - **the zona's force law** (`contact.rs`: shell bending in series with the end-face or side
//!   indentation) is defined, as in the rigid model, on the needle's overlap δ with the
//!   undeformed sphere; δ, the normal and the
//!   tip/belly class come from that overlap. A probe measured δ on the mesh instead (the needle's
//!   reach below the sphere at the touching triangles): on deep pokes the 8 µm needle slips between
//!   vertices 20 µm apart, the touching triangle jumps from the end to the shaft, and the depth
//!   flickered across the 30 µm damage threshold (4–16 damage events for one 45 µm poke at
//!   40–200 Hz material, against 1 for the rigid model). The mesh is too coarse to be the
//!   indentation gauge; it is fine as the touch gauge.
//!
//! The needle's rapier collider has **zero friction** (combine rule `Min`): rapier's Coulomb
//! friction sticks, with no viscous slip, and its normal impulse scales with the arbitrary particle
//! mass. The tangential force is the rigid model's Coulomb law (elastic stick, slip at
//! `μ · F_n`), solved implicitly in the rigid-motion step; its reaction is applied to the touching
//! particles as a rapier particle force, so the zona also shears under the needle.
//!
//! ## Why rapier does not integrate the roll
//! A probe let rapier integrate everything: the cell on a hub with a revolute joint about x and a
//! seal motor, the needle's Coulomb friction rolling it. Outcomes agreed with the rigid model;
//! the roll did not (−0.75…−0.82 rad against the rigid model's −0.594 on the 50 µm belly stroke).
//! Moving the regularised law onto the particles does not rescue it: an explicit viscous force
//! `c_t · v_slip` on a particle of mass m is stable and delivers its full impulse only if
//! `m ≫ c_t · dt` (4.4e-6 kg at dt = 2.5 ms; the mass unit is kg with µm, s, µN), and N such
//! particles make a shell whose roll inertia `(2/3)·N·m·R²` relaxes against the seal in
//! `τ ≈ 0.53·N·dt` = 0.21 s for the 162-particle sphere: a fifth of a 1 s stroke, which step
//! halving (the step-halving test) and the agreement would both see. The real cell relaxes in ≈ 1 ms
//! (m ≈ 1.3e-9 kg). The floating frame has no inertia to hide.
//!
//! ## Cost: the dent is quasi-static within a rapier step, and rests when the needle is away
//! The rigid motion and the contact are solved at every physics substep (2.5 ms by default); the
//! mesh is stepped by rapier once per [`MESH_DT_S`] (10 ms, 4 physics substeps at the defaults;
//! the divisor of `substeps` nearest it, so a rapier step starts on a control tick). The needle
//! is placed for that step where it will be halfway through it, seen from the frame the cell will
//! have then (its last rigid velocity carried on), so the touch gate below is checked at every
//! substep against a dent at most half a rapier step (≈ 0.3 µm at 60 µm/s) off the needle. While
//! no part of the needle is within [`REST_MARGIN_UM`] (plus its travel in one rapier step) of the
//! sphere and every particle is back within [`REST_TOLERANCE_UM`] of its rest position, rapier is
//! not stepped at all: the mesh's shape is then known (the sphere).
//!
//! Measured on the bench's scripted scene (a belly stroke and a tip poke, in contact most of the
//! time; `cargo bench -p microassist-sim`): rapier's constraint solve (edges, dihedrals, volume)
//! is ≈ 70 % of the cost. One rapier step per physics substep with rapier's defaults (4 solver
//! substeps, up to 4 impact substeps) ran at 1.4× real time; resting alone gave 2.7×; one rapier
//! step per 10 ms with those defaults 10×; with one solver substep and no impact substeps ≈ 28×.
//! One rapier step per control tick (40 ms) would be ≈ 35×, but the 162-particle shell does not
//! settle at that step: after a 20 µm poke the dent wobbled between 0.5 and 5 µm for 2 s, at
//! every material frequency tried (10–100 Hz, shape matching 10–30 Hz). At 10 ms it relaxes
//! (below 0.4 µm within 0.2 s, the behaviour test's bound being 1 µm).
//!
//! ## Constants (each with its reason)
//! - [`SUBDIVISIONS`] = 2: 162 particles, mean edge ≈ 20 µm at R = 67.3 µm (subdivision 3, 642
//!   particles, would cost ≈ 4× per rapier step; subdivision 1, 42 particles with 40 µm edges,
//!   is coarser than the needle's 8 µm tip by a factor 5).
//! - [`MESH_DT_S`] = 10 ms, [`RAPIER_SUBSTEPS`] = 1, rapier's impact-adaptive substeps off
//!   (`max_extra_substeps = 0`): see above. The impact substeps bound a particle's travel per
//!   substep by its radius (the 0.67 µm skin), so ordinary strokes triggered them; the
//!   quasi-static dent needs none, and the needle moves ≈ 0.6 µm per rapier step at 60 µm/s.
//! - [`MATERIAL_HZ`] = 25 Hz, [`MATERIAL_DAMPING_RATIO`] = 1, for every constraint family
//!   (edges, dihedrals, volume). rapier normalises the stiffness by each constraint's effective
//!   mass, so the frequency alone sets how fast a dent relaxes: 1/ω = 6.4 ms, under one 10 ms
//!   rapier step, so the dent follows the needle within a step (quasi-static). Measured at the
//!   10 ms step: 25 Hz with shape matching at 10 Hz left 0.1–0.4 µm of dent after a 20 µm poke
//!   and held 19.5–20 µm at its peak (overlap 19.7 µm); 50 Hz with shape matching at 10 Hz kept
//!   a 3.9 µm dimple for 2 s; 10 Hz let the dent creep.
//! - shape matching toward the sphere at [`SHAPE_MATCHING_HZ`] = 10 Hz: the zona is an elastic
//!   shell that springs back, but a shell of edges and dihedrals alone has a second equilibrium,
//!   the mirror-buckled dimple; the shape matching removes it (at 30 Hz and the 10 ms step the
//!   dent relaxed more slowly, 0.7 µm after 0.2 s). The roll hardly depends on it.
//! - [`DEFORMATION_DAMPING_PER_S`] = 5/s: the shear the needle's friction leaves in the mesh
//!   after a belly stroke is a soft global mode (against the shape matching); undamped it rang at
//!   ≈ 1.7 Hz with 2.3 → 1.2 µm of amplitude over 2.5 s, so the mesh never came to rest. The real
//!   zona in its medium is overdamped. At 5/s it settles below 0.05 µm within ≈ 1.4 s; rapier's
//!   per-particle `linear_damping` (20 or 100/s) or 30/s of deformation damping turned it into a
//!   creep that had not settled after 1.5 s. The poke's dent and the roll are unchanged by it
//!   (±0.5 µm, ±0.1 %).
//! - [`REST_TOLERANCE_UM`] = 0.05 µm: far below the touch margin (1 µm) and the skin (0.67 µm),
//!   so a resting mesh is the sphere to the gate's resolution.
//! - particle mass `k_shell / ω²` (5.4e-6 kg): an edge's stiffness `m·ω²` then equals the zona
//!   shell's point-load stiffness, so a tangential force F shears the surface by about F/k, as the rigid
//!   model's zona would yield. The mass enters nothing else (the rigid motion has no inertia,
//!   rapier's softness is mass-normalised).
//! - particle radius (the surface collider's skin): the mean sag of the flat facets below the
//!   sphere, computed from the mesh (0.67 µm), so the collision surface's mean radius is R.
//!   rapier's default (half the mean edge, 10 µm) would start contacts 10 µm outside the cell.
//! - [`LENGTH_UNIT`] = 10: rapier's tolerances are tuned for objects of about one length unit;
//!   here the touching features (8 µm needle, 20 µm edges) are ≈ 10 µm (slop 0.05 µm).
//!
//! ## Versus the rigid model
//! Both share the force law (normal force, pressure, area and tip/belly class from the overlap
//! with the undeformed sphere, `contact.rs`) and the mobility law (`mobility.rs`), so they differ
//! only where the mesh decides:
//! the touch (a facet sits up to ≈ 1 µm inside the sphere, its skin 0.67 µm outside, so contact
//! starts and ends at slightly different needle positions) and the friction's point of action
//! (on the deformed facet, not the sphere). Behaviour test 5 measures the difference and states
//! the tolerance.
//!
//! `PhysicsWorld` is not `Clone` (its pipelines are workspaces); `SoftCell`'s `Clone` copies
//! every state structure and gives the copy fresh pipelines, which rapier's snapshot contract
//! says continues bit-identically (a test checks it).

use std::fmt;

use nalgebra::UnitQuaternion;
use rapier3d::math::{Pose, Rotation, Vector as RVec};
use rapier3d::parry::query;
use rapier3d::parry::shape::{Cone, RoundCone, RoundShape, Triangle};
use rapier3d::prelude::{
    CCDSolver, CoefficientCombineRule, ColliderBuilder, CollisionPipeline, PhysicsPipeline,
    PhysicsWorld, RigidBodyBuilder, RigidBodyHandle, SoftBodyBuilder, SoftBodyHandle,
    SoftBodyMaterial, SpringCoefficients,
};

use crate::contact::ContactLaw;
use crate::mobility::{FrictionState, Mobility, MobilityContact, MobilityStep, StepInput};
use crate::needle::Needle;
use crate::rigid::ContactSample;
use crate::{SimConfig, Vec3};

/// Icosphere subdivisions of the soft cell (2 → 162 particles, 320 triangles).
pub const SUBDIVISIONS: usize = 2;
/// Natural frequency of every soft-body constraint family, Hz (see the module docs).
pub const MATERIAL_HZ: f64 = 25.0;
/// Natural frequency of the shape-matching pull toward the spherical rest shape, Hz (see the
/// module docs: it removes the mesh's mirror-buckled dimple).
pub const SHAPE_MATCHING_HZ: f64 = 10.0;
/// Damping ratio of every soft-body constraint family (critical: no ringing in a viscous medium).
pub const MATERIAL_DAMPING_RATIO: f64 = 1.0;
/// How far the needle may be from the mesh's skin and still count as touching it, µm: the dent
/// relaxes toward a retreating needle over a few physics steps, and without this allowance the
/// contact would flicker off for a step whenever the cell's quasi-static shift (≈ 0.13·δ under
/// the 1 N/m hold) lifts it off the still-recovering dent.
pub const TOUCH_MARGIN_UM: f64 = 1.0;
/// Target length of one rapier step, s (see the module docs): the physics substeps are grouped
/// into rapier steps of about this length.
pub const MESH_DT_S: f64 = 0.01;
/// rapier's `deformation_damping`: the rate at which the particles' velocities are pulled toward
/// the mesh's best-fit rigid motion, 1/s (see the module docs).
pub const DEFORMATION_DAMPING_PER_S: f64 = 5.0;
/// rapier's solver substeps per rapier step (`num_solver_iterations`; see the module docs).
pub const RAPIER_SUBSTEPS: usize = 1;
/// The mesh rests (rapier is not stepped) while the needle is farther than this from the
/// undeformed sphere, beyond its travel in one rapier step, µm. The touch gate reaches the skin
/// (0.67 µm) plus [`TOUCH_MARGIN_UM`] outside the sphere, and a facet sits up to ≈ 1 µm inside
/// it, so a needle within ≈ 2.7 µm can touch the mesh: 5 µm wakes rapier with about twice that.
pub const REST_MARGIN_UM: f64 = 5.0;
/// The mesh counts as undented when every particle is within this of its rest position, µm.
pub const REST_TOLERANCE_UM: f64 = 0.05;
/// rapier's `length_unit` for a scene in µm (see the module docs).
pub const LENGTH_UNIT: f32 = 10.0;

fn to_r(v: &Vec3) -> RVec {
    RVec::new(v.x as f32, v.y as f32, v.z as f32)
}

fn from_r(v: RVec) -> Vec3 {
    Vec3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

fn rot_to_r(q: &UnitQuaternion<f64>) -> Rotation {
    Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32).normalize()
}

/// A surface triangle touching the needle (cell frame).
#[derive(Clone, Copy, Debug)]
struct Touch {
    triangle: [u32; 3],
    /// Barycentric weights of the contact point on the triangle.
    weights: [f64; 3],
}

/// The needle contact (gated and placed by the deformed mesh), in the world frame.
#[derive(Clone, Debug)]
struct Patch {
    /// The needle's overlap with the undeformed sphere, µm (> 0).
    depth_um: f64,
    /// Unit normal from the needle toward the cell centre.
    normal: Vec3,
    /// Where the friction acts: the nearest touching point on the deformed surface, relative to
    /// the cell centre (world axes), µm.
    offset_um: Vec3,
    /// The needle surface point of the overlap, µm.
    needle_point_um: Vec3,
    /// Axial distance of the needle point behind the tip end, µm.
    axial_from_tip_um: f64,
    /// Every touching triangle (the friction's reaction is shared among them, ≥ 1).
    touches: Vec<Touch>,
}

/// The soft cell: rapier world in the cell frame plus the cell's rigid pose.
pub(crate) struct SoftCell {
    pub centre: Vec3,
    pub orientation: UnitQuaternion<f64>,
    radius: f64,
    tip_zone: f64,
    skin_um: f64,
    mobility: Mobility,
    law: ContactLaw,
    friction: FrictionState,
    needle: Needle,
    needle_shape: RoundCone,
    /// Offset from the needle's tip end to its rapier collider's centre (along +x), µm.
    needle_centre_offset_um: f64,
    /// Boxed: rapier's world is ≈ 7 KB, the rest of the cell a few hundred bytes.
    physics: Box<PhysicsWorld>,
    body: SoftBodyHandle,
    needle_body: RigidBodyHandle,
    triangles: Vec<[u32; 3]>,
    /// Friction reaction on the particles for the next rapier step (cell frame), µN.
    particle_forces: Vec<(u32, Vec3)>,
    /// The particles' rest positions (the undeformed sphere, cell frame), µm.
    rest_positions: Vec<Vec3>,
    /// Physics substeps per rapier step.
    mesh_every: u32,
    /// Physics substeps taken since the last rapier step.
    phase: u32,
    /// The cell's last rigid velocity `(v, ω)` (µm/s, rad/s), to place the needle for a rapier
    /// step in the frame the cell will have.
    last_velocity: (Vec3, Vec3),
    /// Whether the mesh is resting (undented, the needle far): rapier is not stepped.
    resting: bool,
    /// rapier steps taken (for the bench's cost figures).
    mesh_steps: u64,
}

impl Clone for SoftCell {
    /// rapier's `PhysicsWorld` is not `Clone` because its pipelines are workspaces; every piece of
    /// simulation state is, and rapier's snapshot contract (a restored world with fresh pipelines
    /// continues exactly) makes a clone step on bit-identically.
    fn clone(&self) -> Self {
        let p = &self.physics;
        SoftCell {
            centre: self.centre,
            orientation: self.orientation,
            radius: self.radius,
            tip_zone: self.tip_zone,
            skin_um: self.skin_um,
            mobility: self.mobility.clone(),
            law: self.law.clone(),
            friction: self.friction,
            needle: self.needle.clone(),
            needle_shape: self.needle_shape,
            needle_centre_offset_um: self.needle_centre_offset_um,
            physics: Box::new(PhysicsWorld {
                gravity: p.gravity,
                integration_parameters: p.integration_parameters,
                physics_pipeline: PhysicsPipeline::new(),
                collision_pipeline: CollisionPipeline::new(),
                islands: p.islands.clone(),
                broad_phase: p.broad_phase.clone(),
                narrow_phase: p.narrow_phase.clone(),
                bodies: p.bodies.clone(),
                colliders: p.colliders.clone(),
                impulse_joints: p.impulse_joints.clone(),
                multibody_joints: p.multibody_joints.clone(),
                soft_bodies: p.soft_bodies.clone(),
                ccd_solver: CCDSolver::new(),
            }),
            body: self.body,
            needle_body: self.needle_body,
            triangles: self.triangles.clone(),
            particle_forces: self.particle_forces.clone(),
            rest_positions: self.rest_positions.clone(),
            mesh_every: self.mesh_every,
            phase: self.phase,
            last_velocity: self.last_velocity,
            resting: self.resting,
            mesh_steps: self.mesh_steps,
        }
    }
}

impl fmt::Debug for SoftCell {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("SoftCell")
            .field("centre", &self.centre)
            .field("orientation", &self.orientation)
            .field(
                "particles",
                &self.physics.soft_bodies[self.body].num_particles(),
            )
            .field("skin_um", &self.skin_um)
            .finish_non_exhaustive()
    }
}

/// Mean depth of the flat facets below the sphere of radius `r` (area-weighted, by a barycentric
/// quadrature on each triangle), µm.
fn mean_facet_sag(positions: &[Vec3], triangles: &[[u32; 3]], r: f64) -> f64 {
    const N: usize = 8;
    let (mut sum, mut area_sum) = (0.0, 0.0);
    for t in triangles {
        let [a, b, c] = t.map(|i| positions[i as usize]);
        let area = 0.5 * (b - a).cross(&(c - a)).norm();
        let (mut s, mut n) = (0.0, 0usize);
        for i in 0..=N {
            for j in 0..=(N - i) {
                let (u, v) = (i as f64 / N as f64, j as f64 / N as f64);
                s += r - (a + (b - a) * u + (c - a) * v).norm();
                n += 1;
            }
        }
        sum += area * s / n as f64;
        area_sum += area;
    }
    sum / area_sum
}

impl SoftCell {
    pub(crate) fn new(config: &SimConfig, tip: &Vec3) -> Self {
        let r = config.radius_um();
        let mobility = Mobility::new(config);
        let omega = std::f64::consts::TAU * MATERIAL_HZ;
        let particle_mass = config.shell_stiffness() / (omega * omega);
        let template = SoftBodyBuilder::sphere(RVec::ZERO, r as f32, SUBDIVISIONS);
        let positions: Vec<Vec3> = template.positions.iter().map(|p| from_r(*p)).collect();
        let triangles = template.surface.clone();
        let skin = mean_facet_sag(&positions, &triangles, r).max(0.0);
        let pole = Vec3::new(-r, 0.0, 0.0);
        let pinned: Vec<u32> = positions
            .iter()
            .enumerate()
            .filter(|(_, p)| (*p - pole).norm() <= config.holding_seal_radius_um)
            .map(|(i, _)| i as u32)
            .collect();
        let mut material = SoftBodyMaterial::uniform(SpringCoefficients::new(
            MATERIAL_HZ as f32,
            MATERIAL_DAMPING_RATIO as f32,
        ));
        material.deformation_damping = DEFORMATION_DAMPING_PER_S as f32;
        material.shape_matching_softness =
            SpringCoefficients::new(SHAPE_MATCHING_HZ as f32, MATERIAL_DAMPING_RATIO as f32);
        let builder = template
            .material(material)
            .particle_mass(particle_mass as f32)
            .particle_radius(skin as f32)
            .pinned_particles(pinned)
            .gravity_scale(0.0)
            .can_sleep(false)
            .shape_matching(true)
            .surface_collider(
                ColliderBuilder::ball(skin as f32)
                    .density(0.0)
                    .friction(0.0)
                    .friction_combine_rule(CoefficientCombineRule::Min),
            );

        let mesh_every = mesh_substeps(config.substeps, config.physics_dt_s());
        let mut physics = Box::new(PhysicsWorld::new());
        physics.gravity = RVec::ZERO;
        physics.integration_parameters.dt = (config.physics_dt_s() * f64::from(mesh_every)) as f32;
        physics.integration_parameters.length_unit = LENGTH_UNIT;
        physics.integration_parameters.num_solver_iterations = RAPIER_SUBSTEPS;
        physics
            .integration_parameters
            .soft_bodies
            .max_extra_substeps = 0;
        let body = physics.insert_soft_body(builder);

        // The needle: parry's cone has its apex on local +y; a rotation of +90° about z maps
        // local +y to world −x (the tip direction). Its centre lies one border radius plus half
        // the core length behind the tip end.
        let border = 0.5 * config.tip_diameter_um;
        let half_length = 0.5 * config.needle_length_um;
        let base_radius =
            config.needle_length_um * config.needle_taper_half_angle_deg.to_radians().tan();
        let needle_shape = RoundShape {
            inner_shape: Cone::new(half_length as f32, base_radius as f32),
            border_radius: border as f32,
        };
        let needle_collider =
            ColliderBuilder::round_cone(half_length as f32, base_radius as f32, border as f32)
                .friction(0.0)
                .friction_combine_rule(CoefficientCombineRule::Min);
        let mut cell = SoftCell {
            centre: Vec3::zeros(),
            orientation: UnitQuaternion::identity(),
            radius: r,
            tip_zone: config.tip_zone_um,
            skin_um: skin,
            mobility,
            law: ContactLaw::new(config),
            friction: FrictionState::default(),
            needle: Needle::new(config),
            needle_shape,
            needle_centre_offset_um: border + half_length,
            needle_body: RigidBodyHandle::invalid(),
            body,
            physics,
            triangles,
            particle_forces: Vec::new(),
            rest_positions: positions,
            mesh_every,
            phase: 0,
            last_velocity: (Vec3::zeros(), Vec3::zeros()),
            resting: false,
            mesh_steps: 0,
        };
        let pose = cell.needle_pose(tip);
        let (needle_body, _) = cell.physics.insert(
            RigidBodyBuilder::kinematic_position_based().pose(pose),
            needle_collider,
        );
        cell.needle_body = needle_body;
        cell
    }

    /// The soft body's particle positions in the camera frame, µm.
    pub(crate) fn surface_points_um(&self) -> Vec<Vec3> {
        self.physics.soft_bodies[self.body]
            .particle_positions()
            .map(|p| self.centre + self.orientation * from_r(p))
            .collect()
    }

    /// The surface triangles (indices into the particles).
    pub(crate) fn surface_triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// The needle's collider pose in the cell frame, for the tip end at `tip` (world).
    fn needle_pose(&self, tip: &Vec3) -> Pose {
        self.needle_pose_in(tip, &self.centre, &self.orientation)
    }

    /// The needle's collider pose in the frame of a cell at `centre`, `orientation`.
    fn needle_pose_in(&self, tip: &Vec3, centre: &Vec3, orientation: &UnitQuaternion<f64>) -> Pose {
        let centre_w = tip + Vec3::new(self.needle_centre_offset_um, 0.0, 0.0);
        let inv = orientation.inverse();
        let centre_b = inv * (centre_w - centre);
        let rot = rot_to_r(&inv) * Rotation::from_rotation_z(std::f32::consts::FRAC_PI_2);
        Pose::from_parts(to_r(&centre_b), rot)
    }

    /// The needle contact as it is now, with the tip end at `tip` (world): the depth, normal and
    /// class from the needle's overlap with the undeformed sphere (the contact law is defined on
    /// that overlap, as in the rigid model), gated by the mesh (some surface triangle touches the
    /// needle) and applied where the mesh touches.
    fn measure(&self, tip: &Vec3) -> Option<Patch> {
        let overlap = self
            .needle
            .query(tip, &self.centre, self.radius)
            .filter(|q| self.radius - q.signed_distance_um > 0.0)?;
        let sb = &self.physics.soft_bodies[self.body];
        let needle_pose = self.needle_pose(tip);
        let q = self.orientation;
        let gate = self.skin_um + TOUCH_MARGIN_UM;
        let mut touches = Vec::new();
        let mut nearest: Option<(f32, Vec3)> = None;
        for tri in &self.triangles {
            let [a, b, c] = tri.map(|i| from_r(sb.particle_position(i as usize)));
            let centroid = (a + b + c) / 3.0;
            let reach = [a, b, c]
                .iter()
                .map(|v| (v - centroid).norm())
                .fold(0.0, f64::max)
                + gate;
            // Cheap cull: the needle's distance from the centroid.
            let Some(nq) = self.needle.query(tip, &(self.centre + q * centroid), reach) else {
                continue;
            };
            if nq.signed_distance_um > reach {
                continue;
            }
            let shape = Triangle::new(to_r(&a), to_r(&b), to_r(&c));
            let Ok(Some(contact)) = query::contact(
                &needle_pose,
                &self.needle_shape,
                &Pose::IDENTITY,
                &shape,
                gate as f32,
            ) else {
                continue;
            };
            if f64::from(contact.dist) >= gate {
                continue;
            }
            let p = from_r(contact.point2);
            touches.push(Touch {
                triangle: *tri,
                weights: barycentric(&p, &a, &b, &c),
            });
            if nearest.is_none_or(|(d, _)| contact.dist < d) {
                nearest = Some((contact.dist, p));
            }
        }
        let (_, point_b) = nearest?;
        let depth = self.radius - overlap.signed_distance_um;
        Some(Patch {
            depth_um: depth,
            normal: overlap.normal,
            offset_um: q * point_b,
            needle_point_um: overlap.surface_point_um,
            axial_from_tip_um: overlap.axial_from_tip_um,
            touches,
        })
    }

    fn sample(&self, patch: &Patch, depth: f64, step: Option<&MobilityStep>) -> ContactSample {
        let mech = self.law.evaluate(depth, patch.axial_from_tip_um);
        ContactSample::new(
            self.tip_zone,
            depth,
            &mech,
            patch.needle_point_um,
            patch.axial_from_tip_um,
            step,
        )
    }

    /// The contact with the tip end at `tip` on the mesh as it is now (the initial report).
    pub(crate) fn contact(&self, tip: &Vec3) -> Option<ContactSample> {
        self.measure(tip).map(|p| self.sample(&p, p.depth_um, None))
    }

    /// One rapier step over the next `mesh_every` physics steps (of `dt` each, the needle moving by
    /// `tip1 − tip0` per step): the needle is placed where it will be halfway through them, seen
    /// from the frame the cell will have then (its last rigid velocity carried on). Skipped while
    /// the mesh rests: undented and the needle beyond [`REST_MARGIN_UM`] of the sphere.
    fn step_mesh(&mut self, tip0: &Vec3, tip1: &Vec3, dt: f64) {
        let k = f64::from(self.mesh_every);
        let half = 0.5 * k;
        let tip = tip0 + (tip1 - tip0) * half;
        let (v, w) = self.last_velocity;
        let centre = self.centre + v * (half * dt);
        let orientation = UnitQuaternion::from_scaled_axis(w * (half * dt)) * self.orientation;
        let pose = self.needle_pose_in(&tip, &centre, &orientation);
        let reach = REST_MARGIN_UM + (tip1 - tip0).norm() * k;
        let far = self
            .needle
            .query(&tip, &centre, self.radius + reach)
            .is_none_or(|q| q.signed_distance_um > self.radius + reach);
        if far && self.particle_forces.is_empty() {
            if !self.resting {
                let sb = &self.physics.soft_bodies[self.body];
                self.resting = sb
                    .particle_positions()
                    .zip(&self.rest_positions)
                    .all(|(p, r)| (from_r(p) - r).norm() < REST_TOLERANCE_UM);
            }
            if self.resting {
                if let Some(needle) = self.physics.bodies.get_mut(self.needle_body) {
                    needle.set_position(pose, false);
                }
                return;
            }
        }
        self.resting = false;
        if let Some(needle) = self.physics.bodies.get_mut(self.needle_body) {
            needle.set_next_kinematic_position(pose);
        }
        {
            let sb = &mut self.physics.soft_bodies[self.body];
            sb.reset_forces(false);
            for (i, f) in &self.particle_forces {
                sb.add_particle_force(*i as usize, to_r(f), false);
            }
        }
        self.physics.step();
        self.mesh_steps += 1;
    }

    /// rapier steps taken so far.
    pub(crate) fn mesh_steps(&self) -> u64 {
        self.mesh_steps
    }

    /// One physics step of length `dt`: the needle tip moves from `tip0` to `tip1` and the holding
    /// pipette mouth to `hold1`. A step that starts a group of `mesh_every` first steps the mesh
    /// with rapier (`step_mesh`); every step then measures the contact on the mesh as it
    /// is and solves the rigid motion with it. Returns the contact after the step.
    pub(crate) fn step(
        &mut self,
        tip0: &Vec3,
        tip1: &Vec3,
        hold1: &Vec3,
        dt: f64,
    ) -> Option<ContactSample> {
        if self.phase == 0 {
            self.step_mesh(tip0, tip1, dt);
        }
        self.phase = (self.phase + 1) % self.mesh_every;
        let patch = self.measure(tip1);

        let contact = patch.as_ref().map(|p| {
            let mech = self.law.evaluate(p.depth_um, p.axial_from_tip_um);
            MobilityContact {
                normal: p.normal,
                offset_um: p.offset_um,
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
                radius: self.radius,
                hold1,
                contact: contact.as_ref(),
                tip0,
                tip1,
                dt,
            },
        );
        // The friction the next rapier step applies to the mesh: this substep's, the group's
        // last (only the step that ends a group of `mesh_every` fills it; the others' would be
        // overwritten unread).
        if self.phase == 0 {
            self.particle_forces.clear();
        }
        if let Some(p) = patch.as_ref().filter(|_| self.phase == 0) {
            // The friction on the cell; its share on each touching particle (cell frame).
            let f_body = self.orientation.inverse() * u.friction_un;
            let share = 1.0 / p.touches.len() as f64;
            for t in &p.touches {
                for (k, &i) in t.triangle.iter().enumerate() {
                    self.particle_forces
                        .push((i, f_body * (share * t.weights[k])));
                }
            }
        }
        u.apply(&mut self.centre, &mut self.orientation, dt);
        self.last_velocity = (u.v, u.w);
        // The dent after the rigid motion (linearised along the normal, as the solve used it).
        let p = patch?;
        let depth = p.depth_um - p.normal.dot(&u.v) * dt;
        (depth > 0.0).then(|| self.sample(&p, depth, Some(&u)))
    }
}

/// Physics substeps per rapier step: the divisor of `substeps` whose rapier step is nearest
/// [`MESH_DT_S`] (so rapier steps start on control ticks).
fn mesh_substeps(substeps: u32, physics_dt: f64) -> u32 {
    (1..=substeps)
        .filter(|k| substeps.is_multiple_of(*k))
        .min_by(|a, b| {
            let da = (f64::from(*a) * physics_dt - MESH_DT_S).abs();
            let db = (f64::from(*b) * physics_dt - MESH_DT_S).abs();
            da.total_cmp(&db)
        })
        .unwrap_or(1)
}

/// Barycentric weights of `p` (on the triangle's plane) in triangle `a b c`, clamped to ≥ 0 and
/// normalised.
fn barycentric(p: &Vec3, a: &Vec3, b: &Vec3, c: &Vec3) -> [f64; 3] {
    let (v0, v1, v2) = (b - a, c - a, p - a);
    let (d00, d01, d11) = (v0.dot(&v0), v0.dot(&v1), v1.dot(&v1));
    let (d20, d21) = (v2.dot(&v0), v2.dot(&v1));
    let den = d00 * d11 - d01 * d01;
    if den.abs() < 1e-12 {
        return [1.0 / 3.0; 3];
    }
    let v = (d11 * d20 - d01 * d21) / den;
    let w = (d00 * d21 - d01 * d20) / den;
    let mut l = [(1.0 - v - w).max(0.0), v.max(0.0), w.max(0.0)];
    let s: f64 = l.iter().sum();
    if s <= 0.0 {
        return [1.0 / 3.0; 3];
    }
    for x in &mut l {
        *x /= s;
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The mesh figures the docs quote: 162 particles, mean edge ≈ 20 µm, skin (mean facet sag)
    /// 0.67 µm, and the particles the seal pins.
    const PINNED: usize = 7;

    #[test]
    fn mesh_constants_match_their_docs() {
        let config = SimConfig::default();
        let cell = SoftCell::new(&config, &Vec3::new(300.0, 0.0, 0.0));
        let sb = &cell.physics.soft_bodies[cell.body];
        let pinned = sb.particles().iter().filter(|p| p.is_pinned()).count();
        let edges = cell.triangles.len() * 3 / 2;
        let mean_edge = cell
            .triangles
            .iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
            .map(|(a, b)| {
                (sb.particle_position(a as usize) - sb.particle_position(b as usize)).length()
            })
            .sum::<f32>()
            / (2 * edges) as f32;
        println!(
            "particles {}, triangles {}, mean edge {mean_edge:.2} µm, skin {:.3} µm, pinned {pinned}",
            sb.num_particles(),
            cell.triangles.len(),
            cell.skin_um
        );
        assert_eq!(sb.num_particles(), 162);
        assert_eq!(cell.triangles.len(), 320);
        assert!((mean_edge - 20.1).abs() < 0.1, "{mean_edge}");
        assert!((cell.skin_um - 0.67).abs() < 0.01, "{}", cell.skin_um);
        assert_eq!(pinned, PINNED);
    }
}
