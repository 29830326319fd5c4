//! Operator profiles: the parameters of one modelled person (`envs/operators.toml`).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::EnvError;
use crate::error::{in_range, invalid, non_negative, positive};
pub use crate::operator::human::Skill;
use crate::operator::human::{HapticOverrides, HumanTraits};

/// The embedded default profiles (the expert and novices A–F).
pub const DEFAULT_OPERATORS_TOML: &str = include_str!("../../operators.toml");

/// Name used in errors for the embedded file.
const EMBEDDED: &str = "envs/operators.toml (embedded)";

/// One modelled person. Every field is required in the file (no silent defaults); units are in
/// the names. Sources and calibration: see `envs/operators.toml` and the crate docs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OperatorProfile {
    /// `expert`, `A` … `F`, or a lab's own label.
    pub name: String,
    /// Expert or novice.
    pub skill: Skill,
    // ---- timing ----
    /// Visual reaction time before each corrective sub-movement, s (simple visual RT
    /// 0.20–0.25 s: Welford, *Reaction Times*, 1980; Luce, *Response Times*, 1986).
    pub visual_reaction_s: f64,
    /// Extra deliberation before each new stroke, s (choice/decision time; calibrated).
    pub decision_s: f64,
    /// Fitts' law intercept, s.
    pub fitts_a_s: f64,
    /// Fitts' law slope, s/bit (0.1–0.25 s/bit for rate-controlled devices, MacKenzie 1992).
    pub fitts_b_s_per_bit: f64,
    /// Fraction of the manipulator's top speed (`devices::MANIPULATOR_TOP_SPEED_UM_S`, the
    /// pipette's top speed on either device) this person is willing to move the pipette at (0, 1].
    pub speed_fraction: f64,
    // ---- perception ----
    /// σ of the perceived tip defocus at zero defocus, µm.
    pub defocus_noise_um: f64,
    /// Weber fraction of defocus perception: σ grows by this × |defocus|.
    pub defocus_weber: f64,
    /// Smallest defocus change this person notices, µm (a z probe smaller than this is
    /// inconclusive and repeated larger).
    pub defocus_jnd_um: f64,
    /// σ of perceived x, y positions in the image, µm (sharp: ~1 px).
    pub image_noise_um: f64,
    /// Looks averaged into one z estimate (a careful person looks longer).
    pub looks_per_estimate: u32,
    /// σ of this person's systematic misjudgement of the blur in one task, µm (a persistent
    /// error of where "sharp" is, drawn once per task; it does not average out over looks).
    pub defocus_bias_sd_um: f64,
    /// Weight a fresh look at the blur gets against the height the person has been tracking,
    /// [0, 1]: 0 = optimal fusion of all looks (a 1-D Kalman filter, the expert), 1 = judges the
    /// height afresh from each look.
    pub look_weight: f64,
    // ---- motor ----
    /// Signal-dependent endpoint noise: σ = this × movement length (Harris & Wolpert, Nature
    /// 394, 1998; Schmidt et al., Psychol. Rev. 86, 1979).
    pub motor_noise_frac: f64,
    /// Physiological tremor RMS of the hand, mm (8–12 Hz band).
    pub tremor_rms_mm: f64,
    // ---- strategy ----
    /// How deep the person means to press the belly below the cell top, µm.
    pub press_depth_um: f64,
    /// Height correction after a miss (down) or a collision (up), µm.
    pub z_correction_um: f64,
    /// Longest stroke the person makes, µm.
    pub stroke_max_um: f64,
    /// Lift after each stroke, µm.
    pub lift_um: f64,
    /// Where the person puts the tip past the cell top along −x, mean, µm: the expert keeps the
    /// tip well beyond the tip zone so the belly touches; a novice has only been told to touch
    /// with the side of the pipette.
    pub belly_offset_um: f64,
    /// Trial-to-trial σ of that placement, µm.
    pub belly_offset_sd_um: f64,
    /// Clearance above the believed cell-top height when moving over the cell, µm.
    pub approach_clearance_um: f64,
    /// The person's prior for the roll per stroke length, as a fraction of s/R (an expert knows
    /// it; a novice learns it from the first strokes).
    pub roll_gain_prior: f64,
    // ---- haptic channel ----
    /// Values pinned instead of this person's draw from the population (`operator::human`); an
    /// absent table or key keeps the draw, which is seeded by `name`.
    #[serde(default, skip_serializing_if = "is_default")]
    pub haptic: HapticOverrides,
}

fn is_default(o: &HapticOverrides) -> bool {
    *o == HapticOverrides::default()
}

/// The file's top level: `[[operator]]` tables.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct OperatorsFile {
    operator: Vec<OperatorProfile>,
}

impl OperatorProfile {
    /// Refuses non-finite, negative or out-of-range values, naming the file and
    /// `operator[<name>].<field>`.
    pub fn validate(&self, file: &str) -> Result<(), EnvError> {
        let f = |field: &str| format!("operator[{}].{field}", self.name);
        if self.name.trim().is_empty() {
            return Err(invalid(file, "operator.name", "must not be empty"));
        }
        in_range(
            file,
            &f("visual_reaction_s"),
            self.visual_reaction_s,
            0.05,
            2.0,
        )?;
        in_range(file, &f("decision_s"), self.decision_s, 0.0, 10.0)?;
        non_negative(file, &f("fitts_a_s"), self.fitts_a_s)?;
        positive(file, &f("fitts_b_s_per_bit"), self.fitts_b_s_per_bit)?;
        in_range(file, &f("speed_fraction"), self.speed_fraction, 0.05, 1.0)?;
        non_negative(file, &f("defocus_noise_um"), self.defocus_noise_um)?;
        in_range(file, &f("defocus_weber"), self.defocus_weber, 0.0, 1.0)?;
        positive(file, &f("defocus_jnd_um"), self.defocus_jnd_um)?;
        non_negative(file, &f("image_noise_um"), self.image_noise_um)?;
        if self.looks_per_estimate == 0 || self.looks_per_estimate > 50 {
            return Err(invalid(file, &f("looks_per_estimate"), "must be in 1..=50"));
        }
        non_negative(file, &f("defocus_bias_sd_um"), self.defocus_bias_sd_um)?;
        in_range(file, &f("look_weight"), self.look_weight, 0.0, 1.0)?;
        in_range(
            file,
            &f("motor_noise_frac"),
            self.motor_noise_frac,
            0.0,
            0.5,
        )?;
        in_range(file, &f("tremor_rms_mm"), self.tremor_rms_mm, 0.0, 2.0)?;
        in_range(file, &f("press_depth_um"), self.press_depth_um, 0.0, 40.0)?;
        positive(file, &f("z_correction_um"), self.z_correction_um)?;
        in_range(file, &f("stroke_max_um"), self.stroke_max_um, 5.0, 200.0)?;
        positive(file, &f("lift_um"), self.lift_um)?;
        in_range(file, &f("belly_offset_um"), self.belly_offset_um, 0.0, 60.0)?;
        non_negative(file, &f("belly_offset_sd_um"), self.belly_offset_sd_um)?;
        positive(
            file,
            &f("approach_clearance_um"),
            self.approach_clearance_um,
        )?;
        in_range(file, &f("roll_gain_prior"), self.roll_gain_prior, 0.05, 2.0)?;
        self.haptic.validate(file, &self.name)?;
        Ok(())
    }

    /// This person's haptic traits: the population draw seeded by the name, with any pinned
    /// values put in.
    pub fn traits(&self) -> HumanTraits {
        self.haptic.apply(HumanTraits::of(&self.name, self.skill))
    }
}

/// Parses and validates an operators file's text; `file` names it in errors.
pub fn parse_operators(text: &str, file: &str) -> Result<Vec<OperatorProfile>, EnvError> {
    let parsed: OperatorsFile = toml::from_str(text).map_err(|e| EnvError::Parse {
        file: file.to_owned(),
        message: e.to_string(),
    })?;
    if parsed.operator.is_empty() {
        return Err(invalid(file, "operator", "the file defines no operator"));
    }
    for (i, p) in parsed.operator.iter().enumerate() {
        p.validate(file)?;
        if parsed.operator[..i].iter().any(|q| q.name == p.name) {
            return Err(invalid(
                file,
                &format!("operator[{}].name", p.name),
                "defined twice",
            ));
        }
    }
    Ok(parsed.operator)
}

/// Loads `envs/operators.toml`-style profiles; errors name the file and the field.
pub fn load_operators(path: &Path) -> Result<Vec<OperatorProfile>, EnvError> {
    let text = std::fs::read_to_string(path).map_err(|source| EnvError::Io {
        path: path.to_owned(),
        source,
    })?;
    parse_operators(&text, &path.display().to_string())
}

/// The embedded default profiles (`envs/operators.toml`): `expert`, `A` … `F`.
pub fn default_operators() -> Vec<OperatorProfile> {
    // The embedded file is checked by a unit test; should it ever fail to parse, an empty list
    // makes `find_operator` report the name as unknown rather than panicking.
    parse_operators(DEFAULT_OPERATORS_TOML, EMBEDDED).unwrap_or_default()
}

/// The profile called `name` in `profiles`.
pub fn find_operator(
    profiles: &[OperatorProfile],
    name: &str,
) -> Result<OperatorProfile, EnvError> {
    profiles
        .iter()
        .find(|p| p.name == name)
        .cloned()
        .ok_or_else(|| EnvError::UnknownOperator(name.to_owned()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_profiles_parse_and_name_expert_and_six_novices() {
        let p = parse_operators(DEFAULT_OPERATORS_TOML, EMBEDDED).unwrap();
        let names: Vec<_> = p.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["expert", "A", "B", "C", "D", "E", "F"]);
        assert_eq!(p[0].skill, Skill::Expert);
        assert!(p[1..].iter().all(|p| p.skill == Skill::Novice));
        assert_eq!(default_operators(), p);
    }

    fn one_profile() -> String {
        let start = DEFAULT_OPERATORS_TOML.find("[[operator]]").unwrap();
        let rest = &DEFAULT_OPERATORS_TOML[start + 1..];
        let end = rest.find("[[operator]]").map(|e| e + start + 1).unwrap();
        DEFAULT_OPERATORS_TOML[start..end].to_owned()
    }

    #[test]
    fn unknown_key_is_refused_naming_file_and_key() {
        let text = one_profile().replace("lift_um", "lift_height_um");
        let e = parse_operators(&text, "ops.toml").unwrap_err().to_string();
        assert!(
            e.contains("ops.toml") && e.contains("lift_height_um"),
            "{e}"
        );
    }

    #[test]
    fn missing_field_is_refused_naming_file_and_field() {
        let text: String = one_profile()
            .lines()
            .filter(|l| !l.starts_with("tremor_rms_mm"))
            .map(|l| format!("{l}\n"))
            .collect();
        let e = parse_operators(&text, "ops.toml").unwrap_err().to_string();
        assert!(e.contains("ops.toml") && e.contains("tremor_rms_mm"), "{e}");
    }

    #[test]
    fn non_finite_value_is_refused_naming_file_and_field() {
        let text: String = one_profile()
            .lines()
            .map(|l| {
                if l.starts_with("defocus_noise_um") {
                    "defocus_noise_um = nan".to_owned()
                } else {
                    l.to_owned()
                }
            })
            .map(|l| format!("{l}\n"))
            .collect();
        let e = parse_operators(&text, "ops.toml").unwrap_err().to_string();
        assert!(
            e.contains("ops.toml") && e.contains("operator[expert].defocus_noise_um"),
            "{e}"
        );
        let inf = text.replace("defocus_noise_um = nan", "defocus_noise_um = inf");
        let e = parse_operators(&inf, "ops.toml").unwrap_err().to_string();
        assert!(e.contains("defocus_noise_um"), "{e}");
    }

    #[test]
    fn load_operators_names_a_missing_file() {
        let e = load_operators(Path::new("/nonexistent/ops.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/ops.toml"), "{e}");
    }
}
