//! The overdamped mobility law both oocyte models share: one backward-Euler step of the cell's
//! rigid motion `u = (v, ω)` without inertia, `D u = f(x + u·dt, u)`, linearised once into a 6×6
//! SPD system (µN, µm, s), with the two glass contacts' Coulomb friction resolved by a return
//! mapping (stick trial, slip at the Coulomb limit).
//!
//! Terms (`rigid.rs` has the physics and the reasons):
//! - medium drag `ζ_t` on v and `ζ_r` on ω;
//! - the holding spring between the cell's anchor (9 o'clock) and the pipette mouth at its
//!   end-of-step position, implicit in the cell's motion, and the end face's tilt spring about
//!   y and z;
//! - the **hold's resistance to roll** about its axis x: Coulomb friction of the zona on the
//!   pipette's rim. The rim circle (radius `r_i`, the inner radius) carries the suction load
//!   `ΔP·π r_i²` plus whatever the cell pushes onto the pipette (the hold spring's axial push and
//!   lateral load), so it resists a roll with up to `T_h = μ · N_h · r_i`. Before it slides the
//!   seal twists elastically ([`HOLD_STICK_WINDUP_RAD`]);
//! - with a needle contact: the normal force `F_n(δ(u))`, `δ(u) = δ − n·v·dt`, linearised with
//!   the contact law's tangent stiffness (`contact.rs`), and the **needle's friction**: a stuck
//!   contact shears elastically (Mindlin stiffness `k_t`) until its force reaches `μ·F_n`, then
//!   slides with `μ·F_n` against the slip.
//!
//! ## What the roll is
//! A belly stroke at the top drags the cell's surface with the needle's friction, lever ≈ R,
//! against the hold's friction, lever `r_i`; the medium's drag (8πηR³ω, ~0.01 µN·µm at the
//! stroke's roll rate) hardly counts. Two Coulomb contacts in series: whichever reaches its limit
//! first slides. With `F_lat ≈ F_n` (the hold carries the needle's push), the needle sticks and the
//! cell rolls with it when `μ F_n R > μ (ΔP π r_i² + F_n) r_i`, i.e. above
//! `F_n* = ΔP π r_i³ / (R − r_i)` (0.11 µN at the defaults, about 1.8 µm of belly overlap); below
//! it the needle slides over a cell that only twists elastically in its seal. μ cancels (one
//! coefficient for both glass contacts). Nothing sets the rolled fraction but this balance and
//! the contact's geometry: rolling without slip at the contact point (≈ R − δ/2 from the axis)
//! turns the cell by the stroke's length in contact divided by that lever.
//!
//! The rigid model places the friction at the middle of the overlap with the sphere, the soft
//! model on the deformed mesh; both hand that point in as [`MobilityContact::offset_um`].

use std::ops::AddAssign;

use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector6};

use crate::{SimConfig, Vec3};

/// Elastic twist of the holding seal about x when its friction reaches the suction-only limit,
/// rad (0.2°). The zona's twist in the seal before it slides is not measured; this regularises
/// the stick with a finite stiffness `κ_h = μ ΔP π r_i³ / windup`, small beside the 5° a success
/// needs, so the roll is decided by which contact slides, not by the windup.
pub const HOLD_STICK_WINDUP_RAD: f64 = 0.2 * std::f64::consts::PI / 180.0;

/// Iterations of the return mapping per step (each a 6×6 Cholesky solve); see
/// [`SLIP_TOLERANCE`].
const MODE_ITERATIONS: usize = 12;

/// How far a sliding contact's force may exceed its Coulomb limit when the return mapping stops
/// (relative).
const SLIP_TOLERANCE: f64 = 1e-3;

/// The mobility law's constants, derived once from the config, in µN, µm, s.
#[derive(Clone, Debug)]
pub(crate) struct Mobility {
    /// Translational Stokes drag `6πηR`, µN·s/µm.
    zeta_t: f64,
    /// Rotational Stokes drag `8πηR³`, µN·µm·s.
    zeta_r: f64,
    /// Coulomb friction coefficient (glass–zona, both contacts).
    mu: f64,
    /// Holding spring (axial along x, lateral along y and z), µN/µm.
    k_hold: Matrix3<f64>,
    /// End-face tilt stiffness, µN·µm/rad.
    k_tilt: f64,
    /// Suction load on the rim, µN.
    suction_un: f64,
    /// Rim radius (the holding pipette's inner radius), µm.
    rim_radius_um: f64,
    /// Stick stiffness of the seal's twist about x, µN·µm/rad.
    hold_twist_stiffness: f64,
}

/// The needle contact as the mobility solve sees it (world axes).
#[derive(Clone, Copy, Debug)]
pub(crate) struct MobilityContact {
    /// Unit normal from the needle toward the cell centre.
    pub normal: Vec3,
    /// Where the friction acts, relative to the cell centre, µm.
    pub offset_um: Vec3,
    /// Normal force at the start of the step, µN.
    pub force_un: f64,
    /// Tangent stiffness dF_n/dδ, µN/µm.
    pub stiffness_un_per_um: f64,
    /// Tangential (Mindlin) stiffness of the stuck contact, µN/µm.
    pub tangential_stiffness_un_per_um: f64,
}

/// What one [`Mobility::step`] is given: the cell's pose at the start of the step, the holding
/// pipette mouth at its end, the needle contact (if any) and the tip's motion over the step.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StepInput<'a> {
    /// The cell centre, µm.
    pub centre: &'a Vec3,
    /// The cell's orientation.
    pub orientation: &'a UnitQuaternion<f64>,
    /// The cell's radius, µm.
    pub radius: f64,
    /// The holding pipette mouth at the end of the step, µm.
    pub hold1: &'a Vec3,
    /// The needle contact, if the needle touches the cell.
    pub contact: Option<&'a MobilityContact>,
    /// The needle tip at the start of the step, µm.
    pub tip0: &'a Vec3,
    /// The needle tip at the end of the step, µm.
    pub tip1: &'a Vec3,
    /// The step's length, s.
    pub dt: f64,
}

/// The friction contacts' elastic state, carried from step to step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct FrictionState {
    /// Elastic tangential shear of the stuck needle contact (world axes), µm.
    pub needle_shear_um: Vec3,
    /// Elastic twist of the holding seal about x, rad.
    pub hold_twist_rad: f64,
}

/// One step's solution.
#[derive(Clone, Copy, Debug)]
pub(crate) struct MobilityStep {
    /// Translational velocity, µm/s.
    pub v: Vec3,
    /// Angular velocity, rad/s.
    pub w: Vec3,
    /// The friction the needle exerts on the cell at the contact point, µN (zero without contact).
    pub friction_un: Vec3,
    /// Whether the needle contact slid this step.
    pub needle_slipping: bool,
    /// Whether the holding seal slid this step.
    pub hold_slipping: bool,
}

impl MobilityStep {
    /// Moves the cell by this step over `dt`: the centre by `v·dt`, the orientation by the
    /// rotation vector `ω·dt` (applied in the world frame, then renormalised).
    pub(crate) fn apply(&self, centre: &mut Vec3, orientation: &mut UnitQuaternion<f64>, dt: f64) {
        *centre += self.v * dt;
        *orientation = UnitQuaternion::from_scaled_axis(self.w * dt) * *orientation;
        orientation.renormalize();
    }
}

fn skew(r: &Vec3) -> Matrix3<f64> {
    Matrix3::new(0.0, -r.z, r.y, r.z, 0.0, -r.x, -r.y, r.x, 0.0)
}

/// `G = [I | −[r]×]`: maps `u = (v, ω)` to the velocity of the material point at offset `r`.
fn point_jacobian(r: &Vec3) -> nalgebra::Matrix3x6<f64> {
    let mut g = nalgebra::Matrix3x6::zeros();
    g.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&Matrix3::identity());
    g.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(r)));
    g
}

fn solve(a: &Matrix6<f64>, b: &Vector6<f64>) -> Vector6<f64> {
    match a.cholesky() {
        Some(ch) => ch.solve(b),
        // A is SPD by construction (drag on the diagonal plus PSD terms); LU is a fallback for
        // pathological round-off only.
        None => a.lu().solve(b).unwrap_or_else(Vector6::zeros),
    }
}

/// One return-mapping update of a contact's secant scale `s` (1: stuck) from the force it
/// carries, `force` (≥ 0), and its Coulomb limit: a contact over its limit is scaled onto it, a
/// sliding one under it is scaled back up (at most to 1, the stick law). Returns whether `s`
/// changed by more than the tolerance.
fn secant_update(s: &mut f64, force: f64, limit: f64) -> bool {
    let target = if force > limit * (1.0 + SLIP_TOLERANCE) {
        *s * limit / force
    } else if *s < 1.0 && force < limit * (1.0 - SLIP_TOLERANCE) {
        if force > 0.0 {
            (*s * limit / force).min(1.0)
        } else {
            1.0
        }
    } else {
        return false;
    };
    *s = target;
    true
}

impl Mobility {
    pub(crate) fn new(config: &SimConfig) -> Self {
        let k_ax = config.holding_axial_stiffness_n_per_m;
        let k_lat = config.holding_lateral_stiffness_n_per_m;
        let suction = config.holding_suction_force_un();
        let rim = 0.5 * config.holding_inner_diameter_um;
        Mobility {
            zeta_t: config.translational_drag(),
            zeta_r: config.rotational_drag(),
            mu: config.friction_coefficient,
            k_hold: Matrix3::from_diagonal(&Vec3::new(k_ax, k_lat, k_lat)),
            k_tilt: config.holding_tilt_stiffness(),
            suction_un: suction,
            rim_radius_um: rim,
            hold_twist_stiffness: config.friction_coefficient * suction * rim
                / HOLD_STICK_WINDUP_RAD,
        }
    }

    /// One backward-Euler step of length `dt` for the cell at `centre` with `orientation` and
    /// radius `radius` (µm): the holding pipette mouth is at `hold1` at the end of the step, and
    /// the needle tip moves from `tip0` to `tip1` over it (its velocity drives the friction).
    /// `state` carries the friction contacts' elastic shear and twist; it is updated.
    pub(crate) fn step(&self, state: &mut FrictionState, input: StepInput<'_>) -> MobilityStep {
        let StepInput {
            centre,
            orientation,
            radius,
            hold1,
            contact,
            tip0,
            tip1,
            dt,
        } = input;
        let m = self;
        let mut a = Matrix6::<f64>::zeros();
        let mut b = Vector6::<f64>::zeros();
        // Medium drag.
        for i in 0..3 {
            a[(i, i)] += m.zeta_t;
            a[(i + 3, i + 3)] += m.zeta_r;
        }
        // Holding pipette: spring between the anchor point and the mouth (implicit in the cell's
        // motion; the mouth is at its end-of-step position).
        let r_a = orientation * Vec3::new(-radius, 0.0, 0.0);
        let g_a = point_jacobian(&r_a);
        let stretch = centre + r_a - hold1;
        let hold_force = -(m.k_hold * stretch);
        a += (g_a.transpose() * m.k_hold * g_a) * dt;
        b += g_a.transpose() * hold_force;
        // Face tilt spring about y and z (the pipette axis is x): torque k·(e × x̂), e = body x.
        let x_axis = Vec3::x();
        let e = orientation * x_axis;
        let tilt_torque = e.cross(&x_axis) * m.k_tilt;
        let perp = Matrix3::identity() - x_axis * x_axis.transpose();
        a.fixed_view_mut::<3, 3>(3, 3)
            .add_assign(&(perp * (m.k_tilt * dt)));
        b.fixed_rows_mut::<3>(3).add_assign(&tilt_torque);
        // The rim's load: suction plus the cell's push into the pipette and sideways on it
        // (from the hold spring at the start of the step).
        let rim_load = m.suction_un
            + hold_force.x.max(0.0)
            + (hold_force.y * hold_force.y + hold_force.z * hold_force.z).sqrt();
        let hold_limit = m.mu * rim_load * m.rim_radius_um;
        let kappa = m.hold_twist_stiffness;

        // The needle's normal spring and the friction's kinematics.
        let needle = contact.map(|p| {
            let n = p.normal;
            let nn = n * n.transpose();
            let k_n = p.stiffness_un_per_um;
            a.fixed_view_mut::<3, 3>(0, 0)
                .add_assign(&(nn * (k_n * dt)));
            b.fixed_rows_mut::<3>(0).add_assign(&(n * p.force_un));
            let g_p = point_jacobian(&p.offset_um);
            let tangent = Matrix3::identity() - nn;
            let v_needle = (tip1 - tip0) / dt;
            let shear0 = tangent * state.needle_shear_um;
            (p, g_p, tangent, v_needle, shear0)
        });
        if needle.is_none() {
            state.needle_shear_um = Vec3::zeros();
        }

        // Return mapping with secant stiffnesses: each contact starts from its stick trial;
        // one that would exceed its Coulomb limit keeps its stick law with the stiffness scaled
        // down until its force sits at the limit (the radial return, kept implicit so the
        // cell's roll stays resisted while both contacts slide).
        let (mut s_needle, mut s_hold) = (1.0_f64, 1.0_f64);
        let mut u = Vector6::zeros();
        let mut friction = Vec3::zeros();
        for _ in 0..MODE_ITERATIONS {
            let (mut a_i, mut b_i) = (a, b);
            a_i[(3, 3)] += s_hold * kappa * dt;
            b_i[3] -= s_hold * kappa * state.hold_twist_rad;
            if let Some((p, g_p, tangent, v_needle, shear0)) = &needle {
                let k = s_needle * p.tangential_stiffness_un_per_um;
                let gt = g_p.transpose() * tangent;
                a_i += (gt * g_p) * (k * dt);
                b_i += gt * ((shear0 + v_needle * dt) * k);
            }
            u = solve(&a_i, &b_i);
            let mut changed = false;
            let torque = -s_hold * kappa * (state.hold_twist_rad + u[3] * dt);
            changed |= secant_update(&mut s_hold, torque.abs(), hold_limit);
            if let Some((p, g_p, tangent, v_needle, shear0)) = &needle {
                let v = Vec3::new(u[0], u[1], u[2]);
                let f_n_end = (p.force_un - p.stiffness_un_per_um * p.normal.dot(&v) * dt).max(0.0);
                let cap = m.mu * f_n_end;
                friction = (shear0 + tangent * (v_needle - g_p * u) * dt)
                    * (s_needle * p.tangential_stiffness_un_per_um);
                changed |= secant_update(&mut s_needle, friction.norm(), cap);
            }
            if !changed {
                break;
            }
        }
        // Commit the elastic state: what each contact carries is its elastic shear or twist.
        let hold_slipping = s_hold < 1.0;
        let needle_slipping = needle.is_some() && s_needle < 1.0;
        state.hold_twist_rad = s_hold * (state.hold_twist_rad + u[3] * dt);
        if let Some((p, ..)) = &needle {
            let k_t = p.tangential_stiffness_un_per_um;
            state.needle_shear_um = if k_t > 0.0 {
                friction / k_t
            } else {
                Vec3::zeros()
            };
        }
        MobilityStep {
            v: Vec3::new(u[0], u[1], u[2]),
            w: Vec3::new(u[3], u[4], u[5]),
            friction_un: friction,
            needle_slipping,
            hold_slipping,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::ContactLaw;

    /// A contact pressing down on the cell top at overlap `depth` (a belly 30 µm behind the tip).
    fn contact_on_top(config: &SimConfig, depth: f64) -> MobilityContact {
        let m = ContactLaw::new(config).evaluate(depth, 30.0);
        let normal = Vec3::new(0.0, 0.0, -1.0);
        MobilityContact {
            normal,
            offset_um: -normal * (config.radius_um() - 0.5 * depth),
            force_un: m.force_un,
            stiffness_un_per_um: m.stiffness_un_per_um,
            tangential_stiffness_un_per_um: m.tangential_stiffness_un_per_um,
        }
    }

    #[test]
    fn a_cell_at_rest_in_its_hold_stays_put() {
        let config = SimConfig::default();
        let (r, dt) = (config.radius_um(), config.physics_dt_s());
        let m = Mobility::new(&config);
        let hold = Vec3::new(-r, 0.0, 0.0);
        let tip = Vec3::new(300.0, 0.0, 0.0);
        let mut state = FrictionState::default();
        let s = m.step(
            &mut state,
            StepInput {
                centre: &Vec3::zeros(),
                orientation: &UnitQuaternion::identity(),
                radius: r,
                hold1: &hold,
                contact: None,
                tip0: &tip,
                tip1: &tip,
                dt,
            },
        );
        assert_eq!(
            (s.v, s.w, s.friction_un),
            (Vec3::zeros(), Vec3::zeros(), Vec3::zeros())
        );
        assert!(!s.needle_slipping && !s.hold_slipping);
        assert_eq!(state, FrictionState::default());
    }

    /// Steps a held cell under a contact of fixed overlap at the top while the needle moves
    /// along +y at 50 µm/s for 0.5 s (the cell settles on its hold springs); returns the last step and the roll rate's share of the
    /// no-slip rate v / (R − δ/2).
    fn hold_and_stroke(config: &SimConfig, depth: f64) -> (MobilityStep, f64) {
        let (r, dt) = (config.radius_um(), config.physics_dt_s());
        let m = Mobility::new(config);
        let hold = Vec3::new(-r, 0.0, 0.0);
        let c = contact_on_top(config, depth);
        let mut state = FrictionState::default();
        let (mut centre, mut q) = (Vec3::zeros(), UnitQuaternion::identity());
        let v = 50.0;
        let mut last = None;
        for i in 0..200 {
            let tip0 = Vec3::new(-30.0, v * dt * f64::from(i), r);
            let tip1 = tip0 + Vec3::new(0.0, v * dt, 0.0);
            let s = m.step(
                &mut state,
                StepInput {
                    centre: &centre,
                    orientation: &q,
                    radius: r,
                    hold1: &hold,
                    contact: Some(&c),
                    tip0: &tip0,
                    tip1: &tip1,
                    dt,
                },
            );
            // The overlap is held fixed; the cell moves (its hold stretches) and turns.
            s.apply(&mut centre, &mut q, dt);
            last = Some(s);
        }
        let s = last.unwrap();
        (s, -s.w.x * (r - 0.5 * depth) / v)
    }

    /// A light touch (below the rolling threshold F_n*) slides: the needle slips with |F_t| at
    /// μ·F_n and the cell, held by its seal, stops turning; a firm one sticks and the seal slides:
    /// the contact point moves with the needle.
    #[test]
    fn a_light_touch_slides_and_a_firm_one_rolls_the_cell() {
        let config = SimConfig::default();
        let (light, share) = hold_and_stroke(&config, 0.5);
        println!("0.5 µm: {light:?}, roll rate share {share:.4}");
        assert!(light.needle_slipping && !light.hold_slipping);
        // The overlap is held and the cell has settled: the normal force is the law's at 0.5 µm.
        let f_n = contact_on_top(&config, 0.5).force_un;
        let ratio = light.friction_un.norm() / (config.friction_coefficient * f_n);
        assert!((ratio - 1.0).abs() < 0.02, "{ratio}");
        assert!(share.abs() < 0.01, "{share}");
        let (firm, share) = hold_and_stroke(&config, 4.0);
        println!("4 µm: {firm:?}, roll rate share {share:.4}");
        assert!(!firm.needle_slipping && firm.hold_slipping);
        assert!(firm.friction_un.y > 0.0 && firm.w.x < 0.0, "{firm:?}");
        assert!((share - 1.0).abs() < 0.01, "{share}");
        // Stronger suction holds the cell against the same firm touch.
        let strong = SimConfig {
            holding_suction_pa: 20.0 * config.holding_suction_pa,
            ..config
        };
        let (held, share) = hold_and_stroke(&strong, 4.0);
        assert!(
            held.needle_slipping && !held.hold_slipping && share.abs() < 0.01,
            "{held:?}"
        );
    }
}
