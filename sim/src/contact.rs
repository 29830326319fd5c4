//! The zona's response to the needle: normal force from the needle's overlap with the undeformed
//! sphere, the contact's area and pressure, and its tangential (stick) stiffness. Both oocyte
//! models use it; the soft model measures the overlap on its mesh's terms (see `soft.rs`).
//!
//! ## Two compliances in series
//! The needle's overlap δ with the undeformed sphere is taken up by two deformations that carry
//! the same force F:
//! - **the zona shell bends** under the load. A thin spherical shell under a point load deflects
//!   linearly while the deflection is below its thickness (Reissner 1946, J. Math. Phys. 25:80;
//!   the form used for cells and capsules by Vella et al. 2012, J. R. Soc. Interface 9:448):
//!   `δ_s = F / k_s`, `k_s = 4 E h² / (R √(3(1 − ν²)))` ([`SimConfig::shell_stiffness`]). The
//!   zona (h ≈ 15 µm, R ≈ 67 µm) is thicker than "thin" (h/R ≈ 0.2) and the cytoplasm under it
//!   stiffens large deflections (the volume is conserved); the law is used for the belly's few µm
//!   and up to the puncture of a tip poke, and is an approximation there.
//! - **the zona is indented locally** where the glass presses it, and this is where the tip and
//!   the belly differ ([`ContactSite`]):
//!   - the **end face** (the pipette's opening, an annulus of outer radius `a_o` and inner `a_i`)
//!     is a flat punch: `δ_l = F / (2 E* a_o)` (Sneddon's flat punch; an annulus of
//!     `a_i/a_o = 0.75` is slightly softer than the solid punch used here). Its pressure is the
//!     mean over the annulus, `F / (π (a_o² − a_i²))`: the quantity a measured penetration force
//!     over a known pipette stands for (the punch's edge singularity is integrable).
//!   - the **side** (the tapered shaft, radius `r_n` where it touches) lies across the sphere: a
//!     Hertz contact of principal radii `R` (along the needle) and `(1/R + 1/r_n)⁻¹` (across),
//!     treated as a sphere of the equivalent radius `R_e = √(R' R'')` (Johnson 1985, *Contact
//!     Mechanics*, §4.2; the approximation loses accuracy as `R'/R''` grows, ≈ 12 here):
//!     `F = (4/3) E* √R_e δ_l^{3/2}`, contact radius `a = √(R_e δ_l)`, peak pressure
//!     `p₀ = 3F / (2π a²)`.
//!
//!   With `E* = E / (1 − ν²)` (glass is rigid beside the zona).
//!
//! The side contact spreads a belly touch of ~1 µN over ≈ 200 µm² (peak ≈ 6 kPa); the end face
//! puts the same force on 22 µm² (45 kPa). The zona is punctured when the contact pressure
//! exceeds [`SimConfig::zona_puncture_stress_pa`]: in practice only the end face reaches it.
//!
//! ## Tangential stiffness
//! A stuck contact shears elastically before it slides (Mindlin 1949): `k_t = 8 G* a` with
//! `G* = G / (2 − ν)`, `G = E / (2(1 + ν))` and `a` the contact radius (`a_o` on the end face).
//! It sets how far the needle moves before the friction reaches the Coulomb limit `μ F_n`
//! (`mobility.rs`).

use serde::{Deserialize, Serialize};

use crate::SimConfig;

/// Which part of the needle carries a contact, mechanically. (The tip/belly *class* of a
/// contact is the label of docs/DESIGN.md, "Physics", decided by [`SimConfig::tip_zone_um`]; a
/// contact on the shaft within the tip zone is a side contact classed as tip.)
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactSite {
    /// The pipette's end: its opening's glass annulus pressing like a flat punch.
    EndFace,
    /// The tapered shaft's side: a Hertz contact across the sphere.
    Side,
}

/// The mechanics of one contact at a given overlap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct ContactMechanics {
    pub site: ContactSite,
    /// Normal force, µN.
    pub force_un: f64,
    /// Tangent stiffness dF/dδ, µN/µm (0 at first touch of a side contact).
    pub stiffness_un_per_um: f64,
    /// Contact area, µm².
    pub area_um2: f64,
    /// Contact pressure (side: Hertz peak; end face: mean over the annulus), µN/µm² (= MPa).
    pub pressure_un_per_um2: f64,
    /// Tangential (Mindlin) stiffness of the stuck contact, µN/µm.
    pub tangential_stiffness_un_per_um: f64,
}

/// The contact law's constants, derived once from the config (µN, µm).
#[derive(Clone, Debug)]
pub(crate) struct ContactLaw {
    radius: f64,
    k_shell: f64,
    e_star: f64,
    g_star: f64,
    /// Axial length of the rounded end cap (one tip radius): contacts within it are on the end face.
    end_cap_um: f64,
    end_outer_radius: f64,
    end_area: f64,
    end_punch_stiffness: f64,
    taper_tan: f64,
    taper_cos: f64,
}

impl ContactLaw {
    pub(crate) fn new(config: &SimConfig) -> Self {
        let alpha = config.needle_taper_half_angle_deg.to_radians();
        let a_o = 0.5 * config.tip_diameter_um;
        let e_star = config.zona_reduced_modulus();
        ContactLaw {
            radius: config.radius_um(),
            k_shell: config.shell_stiffness(),
            e_star,
            g_star: config.zona_contact_shear_modulus(),
            end_cap_um: a_o,
            end_outer_radius: a_o,
            end_area: config.end_face_area_um2(),
            end_punch_stiffness: 2.0 * e_star * a_o,
            taper_tan: alpha.tan(),
            taper_cos: alpha.cos(),
        }
    }

    /// The needle's outer radius at `axial` µm behind its tip end (rounded cone), µm.
    pub(crate) fn needle_radius_at(&self, axial: f64) -> f64 {
        self.end_outer_radius / self.taper_cos + (axial - self.end_cap_um).max(0.0) * self.taper_tan
    }

    /// Which site carries a contact whose needle point lies `axial` µm behind the tip end.
    pub(crate) fn site(&self, axial: f64) -> ContactSite {
        if axial < self.end_cap_um {
            ContactSite::EndFace
        } else {
            ContactSite::Side
        }
    }

    /// The contact at overlap `depth` (µm, > 0) with the needle point `axial` µm behind the tip.
    pub(crate) fn evaluate(&self, depth: f64, axial: f64) -> ContactMechanics {
        let depth = depth.max(0.0);
        match self.site(axial) {
            ContactSite::EndFace => {
                let k = 1.0 / (1.0 / self.k_shell + 1.0 / self.end_punch_stiffness);
                let force = k * depth;
                ContactMechanics {
                    site: ContactSite::EndFace,
                    force_un: force,
                    stiffness_un_per_um: k,
                    area_um2: self.end_area,
                    pressure_un_per_um2: force / self.end_area,
                    tangential_stiffness_un_per_um: 8.0 * self.g_star * self.end_outer_radius,
                }
            }
            ContactSite::Side => {
                let r_n = self.needle_radius_at(axial);
                let r_across = 1.0 / (1.0 / self.radius + 1.0 / r_n);
                let r_e = (self.radius * r_across).sqrt();
                let c = 4.0 / 3.0 * self.e_star * r_e.sqrt();
                // δ = F/k_s + δ_l with F = c·x³, δ_l = x²: p(x) = (c/k_s)x³ + x² − δ = 0 is
                // convex and increasing for x ≥ 0, so Newton from x₀ = √δ (where p ≥ 0)
                // descends monotonically onto the root.
                let ratio = c / self.k_shell;
                let mut x = depth.sqrt();
                for _ in 0..30 {
                    let p = ratio * x * x * x + x * x - depth;
                    let dp = 3.0 * ratio * x * x + 2.0 * x;
                    if dp <= 0.0 {
                        break;
                    }
                    let step = p / dp;
                    x -= step;
                    if step.abs() <= 1e-13 * x.max(1e-6) {
                        break;
                    }
                }
                let x = x.max(0.0);
                let force = c * x * x * x;
                let stiffness = if x > 0.0 {
                    1.0 / (1.0 / self.k_shell + 2.0 / (3.0 * c * x))
                } else {
                    0.0
                };
                let a = x * r_e.sqrt();
                let area = std::f64::consts::PI * a * a;
                ContactMechanics {
                    site: ContactSite::Side,
                    force_un: force,
                    stiffness_un_per_um: stiffness,
                    area_um2: area,
                    pressure_un_per_um2: if area > 0.0 { 1.5 * force / area } else { 0.0 },
                    tangential_stiffness_un_per_um: 8.0 * self.g_star * a,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> ContactLaw {
        ContactLaw::new(&SimConfig::default())
    }

    /// The side law solves δ = F/k_s + δ_l exactly, its tangent stiffness is dF/dδ, and the
    /// figures the module docs quote hold (1 µN over ≈ 200 µm², peak ≈ 6 kPa).
    #[test]
    fn side_contact_is_shell_and_hertz_in_series() {
        let config = SimConfig::default();
        let l = law();
        let axial = 30.0;
        for depth in [0.2, 1.0, 3.0, 5.0, 12.0] {
            let m = l.evaluate(depth, axial);
            assert_eq!(m.site, ContactSite::Side);
            let r_n = l.needle_radius_at(axial);
            let r_e = (l.radius / (1.0 / l.radius + 1.0 / r_n)).sqrt();
            let c = 4.0 / 3.0 * config.zona_reduced_modulus() * r_e.sqrt();
            let local = (m.force_un / c).powf(2.0 / 3.0);
            let total = m.force_un / config.shell_stiffness() + local;
            assert!(
                (total - depth).abs() < 1e-9 * depth.max(1.0),
                "{depth}: {total}"
            );
            let h = 1e-6;
            let fd = (l.evaluate(depth + h, axial).force_un
                - l.evaluate(depth - h, axial).force_un)
                / (2.0 * h);
            assert!(
                (fd / m.stiffness_un_per_um - 1.0).abs() < 1e-4,
                "{fd} vs {m:?}"
            );
        }
        // Find the overlap that carries 1 µN and check area and pressure.
        let (mut lo, mut hi) = (0.0, 50.0);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if l.evaluate(mid, axial).force_un < 1.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let m = l.evaluate(lo, axial);
        println!("side, 1 µN: overlap {lo:.2} µm, {m:?}");
        assert!((150.0..260.0).contains(&m.area_um2), "{m:?}");
        let kpa = m.pressure_un_per_um2 * 1e3;
        assert!((4.0..8.0).contains(&kpa), "{kpa} kPa");
    }

    /// The end face: linear in the overlap, the pressure the mean over the 8/6 µm annulus, and
    /// the default puncture stress reached near 30 µm of overlap (≈ 2.2 µN).
    #[test]
    fn end_face_is_a_flat_punch_on_the_shell() {
        let config = SimConfig::default();
        let l = law();
        let m = l.evaluate(10.0, 0.0);
        assert_eq!(m.site, ContactSite::EndFace);
        let k = 1.0
            / (1.0 / config.shell_stiffness() + 1.0 / (2.0 * config.zona_reduced_modulus() * 4.0));
        assert!((m.force_un - 10.0 * k).abs() < 1e-12);
        assert!((m.area_um2 - std::f64::consts::PI * 7.0).abs() < 1e-9);
        let puncture_depth = config.zona_puncture_stress_pa * 1e-6 * m.area_um2 / k;
        println!(
            "end face: k = {k:.4} µN/µm, puncture at {puncture_depth:.1} µm overlap, {:.2} µN",
            puncture_depth * k
        );
        assert!((25.0..35.0).contains(&puncture_depth), "{puncture_depth}");
        // The same force on the side is spread: far below the puncture stress.
        let side = l.evaluate(20.0, 30.0);
        assert!(side.pressure_un_per_um2 < 0.2 * config.zona_puncture_stress_pa * 1e-6);
    }

    #[test]
    fn the_site_changes_at_the_end_cap() {
        let l = law();
        assert_eq!(l.site(3.9), ContactSite::EndFace);
        assert_eq!(l.site(4.0), ContactSite::Side);
        assert!(
            (l.needle_radius_at(30.0)
                - (4.0 / 4f64.to_radians().cos() + 26.0 * 4f64.to_radians().tan()))
            .abs()
                < 1e-12
        );
    }
}
