//! The world's configuration: every physical constant, with its unit and its source or reason.

use serde::{Deserialize, Serialize};

use crate::SimError;

/// Which oocyte model the world steps.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OocyteModel {
    /// Rigid sphere with compliant (penalty) contact, overdamped (Stokes) dynamics. Fast; default.
    #[default]
    Rigid,
    /// rapier 0.36 soft body (`SoftBodyBuilder::sphere`) for the zona's deformation, carried by
    /// the same overdamped rigid motion. The mesh decides the touch; tens of times slower.
    Soft,
}

impl OocyteModel {
    /// The serde / CLI name.
    pub fn name(self) -> &'static str {
        match self {
            OocyteModel::Rigid => "rigid",
            OocyteModel::Soft => "soft",
        }
    }
}

/// Configuration of the simulated scene. `Default` holds the values of docs/DESIGN.md, "Physics";
/// every field is documented with its unit and where its value comes from. Internally the sim works
/// in µm, s and µN (so a stiffness in N/m is numerically µN/µm).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Oocyte diameter including the zona pellucida, µm. Mature porcine oocytes: 134.59 ± 11.87 µm
    /// (docs/DESIGN.md, "Frames and units", from the paper's specimens; swine oocytes from antral
    /// follicles, Turk. J. Vet. Anim. Sci. 40(1)).
    pub cell_diameter_um: f64,
    /// Which oocyte model to step.
    pub model: OocyteModel,
    /// Control (command and report) rate, Hz. The paper samples every 40 ms.
    pub control_hz: f64,
    /// Physics substeps per control tick. 16 (400 Hz physics, 2.5 ms): the solver is implicit and
    /// the scene quasi-static, so halving the step changes a 50 µm stroke's roll by ≈ 0.01 %
    /// (the step-halving test, limit 5 %); the step is set by resolving contact onset (≤ 0.2 µm of tip
    /// travel per substep at 80 µm/s) while keeping the rigid model above 1000× real time.
    pub substeps: u32,
    /// Dynamic viscosity of the medium, Pa·s. Culture medium at 37 °C ≈ 0.78 mPa·s
    /// (Bacabac et al. 2005, J. Biomech. 38:159–167; water at 37 °C is 0.69 mPa·s). Sets the Stokes
    /// drag 6πηR (translation) and 8πηR³ (rotation).
    pub viscosity_pa_s: f64,
    /// Young's modulus of the zona pellucida, Pa. Mammalian measurements: mouse MII
    /// 8.3 ± 5.2 kPa by micro tactile sensor (Murayama et al. 2006; GV oocytes 22.8 kPa,
    /// pronuclear 22.3 kPa), mammalian (bovine) 22 ± 5 kPa by AFM indentation (Papi et al. 2009,
    /// Appl. Phys. Lett. 94:153902; Boccaccio et al. 2012, J. R. Soc. Interface 9:2871 fit
    /// hyperelastic laws to bovine data). A porcine zona has been characterised (Boccaccio et al.,
    /// "A hybrid characterization framework to determine the visco-hyperelastic properties of a
    /// porcine zona pellucida", Interface Focus), but its values were not obtained here. A human
    /// zona during ICSI holding was fitted with C10 = 0.336 ± 0.065 kPa (a 2026 conference
    /// abstract), i.e. a neo-Hookean E ≈ 6·C10 ≈ 2 kPa, well below this value. Not checked against
    /// the primary source: mouse 17.9 kPa with a membrane model (Sun et al. 2003, IEEE Trans.
    /// NanoBiosci. 2:279–286) and human ≈ 10 kPa by micropipette aspiration (Khalilian et al.
    /// 2010, J. R. Soc. Interface 7:687–694). Range ≈ 2–30 kPa; 15 kPa is taken from the middle of
    /// the unfertilised mouse and bovine values. Sets the shell stiffness and the local (Hertz / punch) indentation.
    pub zona_elastic_modulus_pa: f64,
    /// Poisson ratio of the zona (dimensionless, 0 < ν ≤ 0.5). A hydrated glycoprotein gel loaded
    /// over a fraction of a second is nearly incompressible; 0.5 (the value said to be used by
    /// Sun et al. 2003 and Khalilian et al. 2010; not checked against the primary source).
    pub zona_poisson_ratio: f64,
    /// Thickness of the zona pellucida, µm. Human IVF oocytes 13–16 µm; mouse ≈ 6–8 µm; a porcine
    /// value was not found (the ≈ 12–20 µm often quoted for in-vitro matured porcine oocytes is
    /// not checked against a primary source); 15 µm taken.
    pub zona_thickness_um: f64,
    /// Contact pressure that punctures the zona, Pa (the contact pressure of `contact.rs`: the
    /// mean over the end face's annulus, the Hertz peak on the side). Microinjection of mouse
    /// oocytes with ICSI-sized pipettes records force–deformation curves rising to a few µN at
    /// deformations of tens of µm before the zona is penetrated (Sun et al. 2003, not checked
    /// against the primary source; Khalilian et al. 2013, Adv. Biosci. Biotechnol. 4(5),
    /// doi:10.4236/abb.2013.45089, model the penetration force of human oocytes, values not read
    /// here); the penetration force is ≈ 1–10 µN across species, pipettes and speeds. No direct
    /// source gives a puncture stress, porcine or other: 100 kPa puts the default 8/6 µm pipette's penetration at ≈ 2.2 µN and ≈ 30 µm of
    /// overlap (a tip poke), the depth at which a conventional (non-piezo) injection pipette is
    /// seen to break through the zona. A belly contact spreads its force and stays at a few kPa.
    pub zona_puncture_stress_pa: f64,
    /// Overlap depth past which a contact counts as a dent damage event (over-compression of the
    /// cell whatever the pressure), µm. The zona deforms by tens of µm before it is penetrated
    /// (refs above); 30 µm is at the low end of that range, about a fifth of the diameter, where
    /// an embryologist would already call the cell harmed.
    pub damage_indentation_um: f64,
    /// Coulomb friction coefficient between glass and the zona in medium (dimensionless), for
    /// both glass contacts: the injection pipette and the holding pipette's rim. No measurement
    /// for the zona exists; hydrated gels on glass give 10⁻³–0.3 depending on adhesion and
    /// sliding speed (Gong 2006, Soft Matter 2:544–552; the range is not checked against the
    /// primary text). 0.1 is taken. With one coefficient for
    /// both contacts, the normal force at which a belly stroke starts to roll the held cell does
    /// not depend on it (see `mobility.rs`); it caps the tangential force at μ·F_n.
    pub friction_coefficient: f64,
    /// Suction pressure of the holding pipette, Pa. Operators set it just strong enough that the
    /// cell does not drift and lower it to let the cell turn; micropipette aspiration of oocytes
    /// applies 0.1–3 kPa (Khalilian et al. 2010; not checked against the primary source). 1 kPa is
    /// taken. It presses the zona on the
    /// pipette's rim with `ΔP·π·r_i²` (0.49 µN), whose friction resists the roll.
    pub holding_suction_pa: f64,
    /// Inner diameter of the holding pipette at its mouth, µm (oocyte holding pipettes: inner
    /// Ø ≈ 15–30 µm, outer Ø ≈ 80–120 µm, not checked against a primary source; one mouse design
    /// narrows the mouth to 20 µm; 25 µm for a 135 µm oocyte). The rim circle at this
    /// radius is where the held zona meets the glass: the lever of the hold's friction.
    pub holding_inner_diameter_um: f64,
    /// Stiffness of the suction hold along the pipette axis (x), N/m: the cell pressed against the
    /// pipette's end face. Stiffer than the zona contact, so a poke indents rather than pushes.
    pub holding_axial_stiffness_n_per_m: f64,
    /// Stiffness of the suction hold across the pipette axis (y, z), N/m: a lateral push of 1 µN
    /// displaces the cell by 1 µm ("displaced slightly by contact").
    pub holding_lateral_stiffness_n_per_m: f64,
    /// Mean radius of the holding pipette's end-face annulus, µm (inner Ø ≈ 25 µm, outer
    /// Ø ≈ 100 µm for a 135 µm oocyte). The face resists tilting (swing about y, z) with stiffness
    /// axial_stiffness · r² / 2 (a uniform elastic ring).
    pub holding_seal_radius_um: f64,
    /// Outer diameter of the injection pipette at its tip, µm (ICSI pipettes: ≈ 7–8 µm outer).
    /// The needle is a cone rounded by half this diameter.
    pub tip_diameter_um: f64,
    /// Inner diameter of the injection pipette's opening, µm (ICSI pipettes: ≈ 5–6 µm inside a
    /// 7–8 µm tip; Yavas et al. 2001, J. Assist. Reprod. Genet. 18:426, compare pipettes of 5–7
    /// and 3–5 µm inner diameter). The end face that presses the zona is the glass annulus between the two.
    pub tip_inner_diameter_um: f64,
    /// Half-angle of the needle's taper behind the tip, degrees (pulled glass, a few degrees).
    pub needle_taper_half_angle_deg: f64,
    /// Modelled length of the needle behind its tip, µm (longer than the cell so the shaft never
    /// ends inside the scene).
    pub needle_length_um: f64,
    /// Length of the tip zone measured along the needle axis from the very end, µm: a contact
    /// whose point lies within it is a tip contact; behind it, a belly contact. Of the order of
    /// the tip diameter (docs/DESIGN.md, "Physics"); 10 µm.
    pub tip_zone_um: f64,
    /// Diameter of the first polar body, µm (porcine: ≈ 10–15 µm). It is reported (position and
    /// angle) but is not a collider.
    pub polar_body_diameter_um: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            cell_diameter_um: 134.59,
            model: OocyteModel::Rigid,
            control_hz: 25.0,
            substeps: 16,
            viscosity_pa_s: 0.78e-3,
            zona_elastic_modulus_pa: 15.0e3,
            zona_poisson_ratio: 0.5,
            zona_thickness_um: 15.0,
            zona_puncture_stress_pa: 1.0e5,
            damage_indentation_um: 30.0,
            friction_coefficient: 0.1,
            holding_suction_pa: 1000.0,
            holding_inner_diameter_um: 25.0,
            holding_axial_stiffness_n_per_m: 5.0,
            holding_lateral_stiffness_n_per_m: 1.0,
            holding_seal_radius_um: 32.0,
            tip_diameter_um: 8.0,
            tip_inner_diameter_um: 6.0,
            needle_taper_half_angle_deg: 4.0,
            needle_length_um: 1000.0,
            tip_zone_um: 10.0,
            polar_body_diameter_um: 12.0,
        }
    }
}

/// [`microassist_core::check::positive`], as this crate's error.
fn positive(field: &'static str, v: f64) -> Result<(), SimError> {
    microassist_core::check::positive(field, v)
        .map(drop)
        .map_err(|e| SimError::InvalidConfig {
            field,
            reason: e.reason,
        })
}

fn within(field: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), SimError> {
    positive(field, v)?;
    if v <= lo || v >= hi {
        return Err(SimError::InvalidConfig {
            field,
            reason: format!("must lie strictly between {lo} and {hi}, got {v}"),
        });
    }
    Ok(())
}

impl SimConfig {
    /// Refuses zero, negative, non-finite or out-of-range values, naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        within("cell_diameter_um", self.cell_diameter_um, 1.0, 10_000.0)?;
        within("control_hz", self.control_hz, 0.0, 100_000.0)?;
        if self.substeps == 0 || self.substeps > 100_000 {
            return Err(SimError::InvalidConfig {
                field: "substeps",
                reason: format!("must be in 1..=100000, got {}", self.substeps),
            });
        }
        positive("viscosity_pa_s", self.viscosity_pa_s)?;
        positive("zona_elastic_modulus_pa", self.zona_elastic_modulus_pa)?;
        positive("zona_poisson_ratio", self.zona_poisson_ratio)?;
        if self.zona_poisson_ratio > 0.5 {
            return Err(SimError::InvalidConfig {
                field: "zona_poisson_ratio",
                reason: format!("must be at most 0.5, got {}", self.zona_poisson_ratio),
            });
        }
        within(
            "zona_thickness_um",
            self.zona_thickness_um,
            0.0,
            self.radius_um(),
        )?;
        positive("zona_puncture_stress_pa", self.zona_puncture_stress_pa)?;
        positive("damage_indentation_um", self.damage_indentation_um)?;
        positive("friction_coefficient", self.friction_coefficient)?;
        positive("holding_suction_pa", self.holding_suction_pa)?;
        within(
            "holding_inner_diameter_um",
            self.holding_inner_diameter_um,
            0.0,
            self.cell_diameter_um,
        )?;
        positive(
            "holding_axial_stiffness_n_per_m",
            self.holding_axial_stiffness_n_per_m,
        )?;
        positive(
            "holding_lateral_stiffness_n_per_m",
            self.holding_lateral_stiffness_n_per_m,
        )?;
        positive("holding_seal_radius_um", self.holding_seal_radius_um)?;
        if self.holding_seal_radius_um >= self.radius_um() {
            return Err(SimError::InvalidConfig {
                field: "holding_seal_radius_um",
                reason: format!(
                    "must be smaller than the cell radius {} µm, got {}",
                    self.radius_um(),
                    self.holding_seal_radius_um
                ),
            });
        }
        positive("tip_diameter_um", self.tip_diameter_um)?;
        within(
            "tip_inner_diameter_um",
            self.tip_inner_diameter_um,
            0.0,
            self.tip_diameter_um,
        )?;
        within(
            "needle_taper_half_angle_deg",
            self.needle_taper_half_angle_deg,
            0.0,
            45.0,
        )?;
        positive("needle_length_um", self.needle_length_um)?;
        if self.needle_length_um <= self.cell_diameter_um {
            return Err(SimError::InvalidConfig {
                field: "needle_length_um",
                reason: format!(
                    "must exceed the cell diameter {} µm, got {}",
                    self.cell_diameter_um, self.needle_length_um
                ),
            });
        }
        positive("tip_zone_um", self.tip_zone_um)?;
        positive("polar_body_diameter_um", self.polar_body_diameter_um)?;
        Ok(())
    }

    /// Cell radius R, µm.
    pub fn radius_um(&self) -> f64 {
        0.5 * self.cell_diameter_um
    }

    /// Control period, s.
    pub fn control_dt_s(&self) -> f64 {
        1.0 / self.control_hz
    }

    /// Physics step, s.
    pub fn physics_dt_s(&self) -> f64 {
        self.control_dt_s() / f64::from(self.substeps)
    }

    /// Translational Stokes drag 6πηR, µN·s/µm.
    pub fn translational_drag(&self) -> f64 {
        6.0 * std::f64::consts::PI * self.viscosity_pa_s * 1e-6 * self.radius_um()
    }

    /// Rotational Stokes drag 8πηR³, µN·µm·s.
    pub fn rotational_drag(&self) -> f64 {
        8.0 * std::f64::consts::PI * self.viscosity_pa_s * 1e-6 * self.radius_um().powi(3)
    }

    /// Reduced modulus of the zona against rigid glass, `E* = E / (1 − ν²)`, µN/µm² (= MPa).
    pub fn zona_reduced_modulus(&self) -> f64 {
        self.zona_elastic_modulus_pa * 1e-6 / (1.0 - self.zona_poisson_ratio.powi(2))
    }

    /// Mindlin's contact shear modulus against rigid glass, `G* = G / (2 − ν)` with
    /// `G = E / (2(1 + ν))`, µN/µm².
    pub fn zona_contact_shear_modulus(&self) -> f64 {
        let nu = self.zona_poisson_ratio;
        self.zona_elastic_modulus_pa * 1e-6 / (2.0 * (1.0 + nu)) / (2.0 - nu)
    }

    /// Point-load stiffness of the zona shell, `4 E h² / (R √(3(1 − ν²)))`, µN/µm (= N/m)
    /// (Reissner; see `contact.rs`).
    pub fn shell_stiffness(&self) -> f64 {
        let nu = self.zona_poisson_ratio;
        4.0 * self.zona_elastic_modulus_pa * 1e-6 * self.zona_thickness_um.powi(2)
            / (self.radius_um() * (3.0 * (1.0 - nu * nu)).sqrt())
    }

    /// Area of the injection pipette's end face (the glass annulus around its opening), µm².
    pub fn end_face_area_um2(&self) -> f64 {
        0.25 * std::f64::consts::PI
            * (self.tip_diameter_um.powi(2) - self.tip_inner_diameter_um.powi(2))
    }

    /// The force with which the suction presses the zona on the holding pipette's rim,
    /// `ΔP · π r_i²`, µN.
    pub fn holding_suction_force_un(&self) -> f64 {
        self.holding_suction_pa
            * 1e-6
            * std::f64::consts::PI
            * (0.5 * self.holding_inner_diameter_um).powi(2)
    }

    /// Tilt (swing) stiffness of the holding pipette's end face, µN·µm/rad.
    pub fn holding_tilt_stiffness(&self) -> f64 {
        0.5 * self.holding_axial_stiffness_n_per_m * self.holding_seal_radius_um.powi(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_constants_match_hand_computation() {
        let c = SimConfig::default();
        let r = 67.295;
        // 6πηR with η = 0.78e-3 Pa·s = 0.78e-9 µN·s/µm²: ≈ 9.894e-7 µN·s/µm.
        assert!((c.translational_drag() - 6.0 * std::f64::consts::PI * 0.78e-9 * r).abs() < 1e-18);
        assert!((c.translational_drag() - 9.894e-7).abs() < 1e-9);
        // 8πηR³ ≈ 5.98e-3 µN·µm·s.
        assert!(
            (c.rotational_drag() - 8.0 * std::f64::consts::PI * 0.78e-9 * r.powi(3)).abs() < 1e-15
        );
        // E* = 15 kPa / 0.75 = 0.02 MPa; G* = 15 kPa / 3 / 1.5 = 3.33 kPa.
        assert!((c.zona_reduced_modulus() - 0.02).abs() < 1e-15);
        assert!((c.zona_contact_shear_modulus() - 0.015 / 4.5).abs() < 1e-15);
        // Reissner: 4 · 0.015 · 15² / (67.295 · 1.5) = 0.1337 µN/µm.
        assert!((c.shell_stiffness() - 13.5 / (r * 1.5)).abs() < 1e-12);
        assert!((c.shell_stiffness() - 0.1337).abs() < 1e-4);
        // End face: π (4² − 3²) = 22.0 µm²; suction on the rim: 1e-3 µN/µm² · π · 12.5² = 0.49 µN.
        assert!((c.end_face_area_um2() - 7.0 * std::f64::consts::PI).abs() < 1e-12);
        assert!(
            (c.holding_suction_force_un() - 1e-3 * std::f64::consts::PI * 156.25).abs() < 1e-12
        );
        // Tilt stiffness of the end face: 5 µN/µm · (32 µm)² / 2 = 2560 µN·µm/rad.
        assert!((c.holding_tilt_stiffness() - 2560.0).abs() < 1e-9);
        assert!((c.physics_dt_s() - 0.0025).abs() < 1e-15);
    }

    #[test]
    fn defaults_validate_and_toml_keys_round_trip() {
        SimConfig::default().validate().unwrap();
        let c = SimConfig {
            substeps: 7,
            model: OocyteModel::Rigid,
            ..Default::default()
        };
        let text = serde_json::to_string(&c).unwrap();
        assert_eq!(serde_json::from_str::<SimConfig>(&text).unwrap(), c);
    }
}
