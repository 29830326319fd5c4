//! The person's body and senses on the haptic channel: how the hand holds the stylus, how a
//! force on it is felt, and how fast the person closes a loop on what they feel or see.
//!
//! None of these values is picked per operator. The literature gives ranges, not one value, so
//! each modelled person's values are drawn once from the distributions below, seeded by the
//! operator's name ([`HumanTraits::of`]): a name always names the same person, and six novices
//! are six draws from one population. Where a value depends on experience (co-contraction) the
//! distribution is the one for the operator's [`Skill`].
//!
//! | quantity | distribution | unit | source | checked |
//! |---|---|---|---|---|
//! | relaxed hand stiffness on a stylus | log-uniform [150, 500] | N/m | pen-hold / stylus grip identification: Israr, Choi & Tan, IROS 2006; Fu & Çavuşoğlu, IEEE TSMC-B 42(6):1633–1644, 2012 (Phantom Premium 1.5a, 15 subjects, 1–3 N grip, frequency-domain force-to-position models); arm endpoint 100–800 N/m: Mussa-Ivaldi, Hogan & Bizzi, J. Neurosci. 5(10), 1985; Tsuji et al., Biol. Cybern. 72, 1995 | Israr et al. and Fu & Çavuşoğlu: papers and setting confirmed, their impedance values not checked against the primary source (Israr et al. identify the hand under vibrotactile stimulation, not a quasi-static stiffness); Mussa-Ivaldi et al.: title confirmed, the 100–800 N/m not checked; Tsuji et al.: not checked. One whole-arm fit on a HapticMaster handle gives 135 N/m (Sci. Rep. 5:18004, 2015, an example trial) |
//! | relaxed hand damping | uniform [2, 8] | N·s/m | Hajian & Howe, J. Biomech. Eng. 119, 1997 (finger 1.5–4, rising with force); Dolan, Friedman & Nagurka, IEEE Trans. Syst. Man Cybern. 23(3):698–709, 1993 (arm endpoint stiffness, damping and mass; joint damping related to both joint stiffness and inertia); Tsuji et al. 1995 (arm 5–20) | Hajian & Howe: paper confirmed (authors, title, journal), values not checked against the primary source; Dolan et al.: confirmed (authors and venue corrected), values not checked; Tsuji et al.: not checked. The whole-arm example fit above gives 6.45 N·s/m |
//! | hand + finger mass moving with the stylus | uniform [0.10, 0.25] | kg | Fu & Çavuşoğlu 2012; Hajian & Howe 1997 (finger alone 5–15 g) | not checked against the primary sources; the whole-arm example fit above gives 0.55 kg, above this range (it moves the arm, not the hand alone) |
//! | stiffness gain at full co-contraction | uniform [2, 4] | × | Gomi & Osu, J. Neurosci. 18(21):8965–8978, 1998; Burdet et al., Nature 414:446–449, 2001 | papers confirmed: co-contraction changes the size and shape of the hand stiffness ellipse, and people learn to raise impedance selectively against instability; the factor 2–4 is not stated in their abstracts and is not checked against the primary sources |
//! | habitual co-contraction, novice | uniform [0.3, 0.8] | fraction of full | co-contraction is high early in learning and falls with practice: Osu et al., J. Neurophysiol. 88:991–1004, 2002; Thoroughman & Shadmehr, J. Neurosci. 19(19):8573–8588, 1999 | confirmed that co-activation falls with practice (Thoroughman & Shadmehr: force-field reaching over one session, not years of expertise); the fractions themselves are a modelling choice, not values from these papers |
//! | habitual co-contraction, expert | uniform [0.0, 0.3] | fraction of full | same sources | as above |
//! | force detection threshold on a held stylus | uniform [0.03, 0.08] | N | order 0.05 N at rest, higher during movement: Baud-Bovy & Gatti, EuroHaptics 2010; low-frequency pen-hold thresholds: Israr, Choi & Tan 2006 | Baud-Bovy & Gatti: not found, not checked against the primary source; Israr et al.: paper confirmed (thresholds of sinusoidal vibration on a stylus, in force and acceleration), values not checked |
//! | force direction: σ of the perceived direction | uniform [15, 33] | degrees | discrimination thresholds 18.4° (haptic with congruent vision), 25.6° (haptic alone), 31.9° (incongruent vision): Barbagli, Salisbury, Ho, Spence & Tan, ACM TAP 3(2), 2006; Tan et al., Haptics-e 4(1), 2006; psychophysical methods: Jones & Tan, IEEE ToH 6(3):268–284, 2013 | Barbagli et al.: confirmed (the three thresholds are from its abstract); these are discrimination thresholds, used here as σ without converting for the threshold criterion; Tan et al.: not found, not checked; Jones & Tan: confirmed, a review of psychophysical methods, not a source of direction thresholds |
//! | force magnitude Weber fraction | uniform [0.07, 0.15] | — | Jones, Exp. Brain Res. 75, 1989; Pang, Tan & Durlach, Percept. Psychophys. 49(6), 1991 (thumb–forefinger squeeze, 2.5–10 N: JND ≈ 7 %); Allin, Matsuoka & Klatzky, HAPTICS 2002, pp. 299–302 (index finger: JND ≈ 10 %) | Allin et al.: confirmed; Pang et al.: abstract confirmed, listed by a journal-article index (the volume and issue are not shown there and not checked); Jones 1989: not found at that venue, not checked. A secondary summary gives 7–10 % above 0.5 N and 15–27 % below 0.5 N (Sci. Rep. 12, 2022, s41598-022-12010-0), so forces under 0.5 N may have a fraction above this range |
//! | voluntary reaction to a force on the hand | uniform [0.11, 0.17] | s | voluntary responses to a hand perturbation 100–150 ms: Evarts, Science 179, 1973; Lee & Tatton, Can. J. Neurol. Sci. 2, 1975 | Evarts and Lee & Tatton: not found, not checked against the primary sources; a review confirms voluntary reactions to a sudden limb displacement after more than 100 ms, long-latency reflexes at 50–100 ms (Kurtzer, Front. Integr. Neurosci. 8:99, 2015) |
//! | crossover frequency of manual tracking | uniform [2, 5] | rad/s | McRuer & Jex, IEEE THFE 8(3), 1967 (compensatory tracking, 2–6 rad/s) | paper confirmed (quasi-linear pilot models); the 2–6 rad/s not checked against the primary source |
//!
//! "Confirmed" above means the cited work was found with those authors and venue, and any value
//! named as confirmed appears in its abstract or index page; "not checked" means the value, or
//! the work itself, could not be read.
//!
//! How the traits act (see `devices::HapticStylus` and `operator::script`): the hand is a
//! spring–damper–mass between the person's reference and the stylus, stiffened by co-contraction;
//! the person feels the device's force after their reaction time, with direction and magnitude
//! noise, and only above the detection threshold; a person who feels a guidance force lets it lead
//! by adopting the hand's deflection into their reference with the time constant of their
//! tracking loop, 1/crossover (Abbink, Mulder & Boer, Cogn. Tech. Work 14(1):19–28, 2012:
//! operators "give way" to a haptic shared-control force or resist it; resisting is co-contraction
//! here; the review is confirmed, this reading of it not checked against the primary source); and
//! the felt direction informs their plan, above all the depth the image cannot show.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::EnvError;
use crate::devices::HandImpedance;
use crate::error::in_range;

/// Whether the operator knows the expert strategy's fine points (see [`crate::OperatorProfile`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Skill {
    /// Knows the strategy and the cell's response: the demonstrator.
    Expert,
    /// No prior micromanipulation experience (the paper's participants).
    Novice,
}

/// A closed range `[lo, hi]` a trait is drawn from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Range {
    const fn new(lo: f64, hi: f64) -> Self {
        Self { lo, hi }
    }

    fn uniform(self, rng: &mut impl Rng) -> f64 {
        self.lo + (self.hi - self.lo) * rng.random::<f64>()
    }

    fn log_uniform(self, rng: &mut impl Rng) -> f64 {
        (self.lo.ln() + (self.hi.ln() - self.lo.ln()) * rng.random::<f64>()).exp()
    }

    /// Whether `v` lies in the range.
    pub fn contains(self, v: f64) -> bool {
        (self.lo..=self.hi).contains(&v)
    }
}

/// The population distributions of the table in the module docs.
pub mod population {
    use super::Range;

    /// Relaxed hand stiffness on the stylus, N/m (log-uniform).
    pub const STIFFNESS_N_PER_M: Range = Range::new(150.0, 500.0);
    /// Relaxed hand damping, N·s/m.
    pub const DAMPING_NS_PER_M: Range = Range::new(2.0, 8.0);
    /// Hand and finger mass moving with the stylus, kg.
    pub const MASS_KG: Range = Range::new(0.10, 0.25);
    /// Stiffness multiplier at full co-contraction.
    pub const COCONTRACTION_GAIN: Range = Range::new(2.0, 4.0);
    /// Habitual co-contraction of a novice, fraction of full.
    pub const COCONTRACTION_NOVICE: Range = Range::new(0.3, 0.8);
    /// Habitual co-contraction of an expert, fraction of full.
    pub const COCONTRACTION_EXPERT: Range = Range::new(0.0, 0.3);
    /// Force detection threshold on a held stylus, N.
    pub const DETECTION_N: Range = Range::new(0.03, 0.08);
    /// σ of the perceived force direction, degrees.
    pub const DIRECTION_SD_DEG: Range = Range::new(15.0, 33.0);
    /// Weber fraction of force magnitude.
    pub const MAGNITUDE_WEBER: Range = Range::new(0.07, 0.15);
    /// Voluntary reaction time to a force on the hand, s.
    pub const HAPTIC_REACTION_S: Range = Range::new(0.11, 0.17);
    /// Crossover frequency of the person's manual tracking loop, rad/s.
    pub const CROSSOVER_RAD_S: Range = Range::new(2.0, 5.0);
}

/// Hand mechanics on the stylus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandMechanics {
    /// Stiffness toward the person's reference with relaxed muscles, N/m.
    pub stiffness_relaxed_n_per_m: f64,
    /// Damping with relaxed muscles, N·s/m.
    pub damping_relaxed_ns_per_m: f64,
    /// Hand and finger mass moving with the stylus, kg.
    pub mass_kg: f64,
    /// Stiffness multiplier at full co-contraction.
    pub cocontraction_gain: f64,
    /// The person's habitual co-contraction while holding a force-displaying stylus, [0, 1].
    pub cocontraction: f64,
}

impl HandMechanics {
    /// The hand's impedance at its habitual co-contraction: stiffness scaled by
    /// `1 + (gain − 1)·c`, damping by its square root (co-contraction raises damping roughly with
    /// the square root of stiffness, i.e. at a constant damping ratio: Tsuji et al. 1995;
    /// Perreault, Kirsch & Crago, Exp. Brain Res. 141, 2001; neither checked against the primary
    /// source).
    pub fn impedance(&self) -> HandImpedance {
        let s = 1.0 + (self.cocontraction_gain - 1.0) * self.cocontraction;
        HandImpedance {
            stiffness_n_per_m: self.stiffness_relaxed_n_per_m * s,
            damping_ns_per_m: self.damping_relaxed_ns_per_m * s.sqrt(),
            mass_kg: self.mass_kg,
        }
    }
}

/// How a force on the hand is perceived.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceSense {
    /// Smallest force magnitude the person notices, N.
    pub detection_threshold_n: f64,
    /// σ of the perceived direction (angle from the true direction), rad.
    pub direction_sd_rad: f64,
    /// Weber fraction of the perceived magnitude.
    pub magnitude_weber: f64,
    /// Delay between a force and the person's first response to it, s.
    pub reaction_s: f64,
}

/// One modelled person's traits on the haptic channel (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HumanTraits {
    /// Hand mechanics on the stylus.
    pub hand: HandMechanics,
    /// Force perception.
    pub force: ForceSense,
    /// Crossover frequency of the person's manual tracking loop, rad/s: how fast they close a
    /// loop on a felt deflection (letting a force lead) or on a displayed target.
    pub crossover_rad_s: f64,
}

/// 64-bit FNV-1a of `s`: a stable, platform-independent seed from an operator's name.
fn name_seed(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

impl HumanTraits {
    /// The traits of the person called `name` with `skill`: one draw from the population
    /// distributions, seeded by the name.
    pub fn of(name: &str, skill: Skill) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(name_seed(name));
        Self::draw(skill, &mut rng)
    }

    /// One draw from the population distributions.
    pub fn draw(skill: Skill, rng: &mut impl Rng) -> Self {
        use population as p;
        let cocontraction = match skill {
            Skill::Novice => p::COCONTRACTION_NOVICE,
            Skill::Expert => p::COCONTRACTION_EXPERT,
        };
        let hand = HandMechanics {
            stiffness_relaxed_n_per_m: p::STIFFNESS_N_PER_M.log_uniform(rng),
            damping_relaxed_ns_per_m: p::DAMPING_NS_PER_M.uniform(rng),
            mass_kg: p::MASS_KG.uniform(rng),
            cocontraction_gain: p::COCONTRACTION_GAIN.uniform(rng),
            cocontraction: cocontraction.uniform(rng),
        };
        let force = ForceSense {
            detection_threshold_n: p::DETECTION_N.uniform(rng),
            direction_sd_rad: p::DIRECTION_SD_DEG.uniform(rng).to_radians(),
            magnitude_weber: p::MAGNITUDE_WEBER.uniform(rng),
            reaction_s: p::HAPTIC_REACTION_S.uniform(rng),
        };
        Self {
            hand,
            force,
            crossover_rad_s: p::CROSSOVER_RAD_S.uniform(rng),
        }
    }
}

/// Values a lab pins for one operator instead of the population draw (the `haptic` table of an
/// operator profile; every key optional, an absent key keeps the drawn value). Ranges accepted
/// are wide bounds of physical plausibility, not the population ranges.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HapticOverrides {
    /// Relaxed hand stiffness, N/m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hand_stiffness_n_per_m: Option<f64>,
    /// Relaxed hand damping, N·s/m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hand_damping_ns_per_m: Option<f64>,
    /// Hand and finger mass on the stylus, kg.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hand_mass_kg: Option<f64>,
    /// Stiffness multiplier at full co-contraction.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cocontraction_gain: Option<f64>,
    /// Habitual co-contraction, [0, 1].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cocontraction: Option<f64>,
    /// Force detection threshold, N.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force_detection_n: Option<f64>,
    /// σ of the perceived force direction, degrees.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force_direction_sd_deg: Option<f64>,
    /// Weber fraction of force magnitude.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub force_weber: Option<f64>,
    /// Reaction time to a force on the hand, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub haptic_reaction_s: Option<f64>,
    /// Crossover frequency of the tracking loop, rad/s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crossover_rad_s: Option<f64>,
}

impl HapticOverrides {
    /// Refuses a non-finite or implausible value, naming `file` and `operator[<name>].haptic.<key>`.
    pub fn validate(&self, file: &str, name: &str) -> Result<(), EnvError> {
        let checks = [
            (
                "hand_stiffness_n_per_m",
                self.hand_stiffness_n_per_m,
                10.0,
                5000.0,
            ),
            (
                "hand_damping_ns_per_m",
                self.hand_damping_ns_per_m,
                0.1,
                100.0,
            ),
            ("hand_mass_kg", self.hand_mass_kg, 0.01, 2.0),
            ("cocontraction_gain", self.cocontraction_gain, 1.0, 10.0),
            ("cocontraction", self.cocontraction, 0.0, 1.0),
            ("force_detection_n", self.force_detection_n, 0.0, 5.0),
            (
                "force_direction_sd_deg",
                self.force_direction_sd_deg,
                0.0,
                90.0,
            ),
            ("force_weber", self.force_weber, 0.0, 1.0),
            ("haptic_reaction_s", self.haptic_reaction_s, 0.05, 1.0),
            ("crossover_rad_s", self.crossover_rad_s, 0.1, 20.0),
        ];
        for (key, v, lo, hi) in checks {
            if let Some(v) = v {
                in_range(file, &format!("operator[{name}].haptic.{key}"), v, lo, hi)?;
            }
        }
        Ok(())
    }

    /// `traits` with the pinned values put in.
    pub fn apply(&self, mut t: HumanTraits) -> HumanTraits {
        let set = |slot: &mut f64, v: Option<f64>| {
            if let Some(v) = v {
                *slot = v;
            }
        };
        set(
            &mut t.hand.stiffness_relaxed_n_per_m,
            self.hand_stiffness_n_per_m,
        );
        set(
            &mut t.hand.damping_relaxed_ns_per_m,
            self.hand_damping_ns_per_m,
        );
        set(&mut t.hand.mass_kg, self.hand_mass_kg);
        set(&mut t.hand.cocontraction_gain, self.cocontraction_gain);
        set(&mut t.hand.cocontraction, self.cocontraction);
        set(&mut t.force.detection_threshold_n, self.force_detection_n);
        set(
            &mut t.force.direction_sd_rad,
            self.force_direction_sd_deg.map(f64::to_radians),
        );
        set(&mut t.force.magnitude_weber, self.force_weber);
        set(&mut t.force.reaction_s, self.haptic_reaction_s);
        set(&mut t.crossover_rad_s, self.crossover_rad_s);
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_name_always_names_the_same_person_and_names_differ() {
        let a = HumanTraits::of("A", Skill::Novice);
        assert_eq!(a, HumanTraits::of("A", Skill::Novice));
        assert_ne!(a, HumanTraits::of("B", Skill::Novice));
        // the seed is FNV-1a: pinned so that a change of hash (and so of every person) is seen
        assert_eq!(name_seed(""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(name_seed("a"), 0xaf63_dc4c_8601_ec8c);
    }

    #[test]
    fn every_draw_lies_in_its_documented_range() {
        use population as p;
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for skill in [Skill::Novice, Skill::Expert] {
            for _ in 0..500 {
                let t = HumanTraits::draw(skill, &mut rng);
                assert!(p::STIFFNESS_N_PER_M.contains(t.hand.stiffness_relaxed_n_per_m));
                assert!(p::DAMPING_NS_PER_M.contains(t.hand.damping_relaxed_ns_per_m));
                assert!(p::MASS_KG.contains(t.hand.mass_kg));
                assert!(p::COCONTRACTION_GAIN.contains(t.hand.cocontraction_gain));
                let c = match skill {
                    Skill::Novice => p::COCONTRACTION_NOVICE,
                    Skill::Expert => p::COCONTRACTION_EXPERT,
                };
                assert!(c.contains(t.hand.cocontraction));
                assert!(p::DETECTION_N.contains(t.force.detection_threshold_n));
                let deg = t.force.direction_sd_rad.to_degrees();
                let r = p::DIRECTION_SD_DEG;
                assert!(deg >= r.lo - 1e-9 && deg <= r.hi + 1e-9, "{deg}");
                assert!(p::MAGNITUDE_WEBER.contains(t.force.magnitude_weber));
                assert!(p::HAPTIC_REACTION_S.contains(t.force.reaction_s));
                assert!(p::CROSSOVER_RAD_S.contains(t.crossover_rad_s));
            }
        }
    }

    #[test]
    fn co_contraction_stiffens_the_hand_between_relaxed_and_the_gain() {
        let mut h = HumanTraits::of("C", Skill::Novice).hand;
        h.cocontraction = 0.0;
        let relaxed = h.impedance();
        assert_eq!(relaxed.stiffness_n_per_m, h.stiffness_relaxed_n_per_m);
        h.cocontraction = 1.0;
        let full = h.impedance();
        assert!(
            (full.stiffness_n_per_m - h.stiffness_relaxed_n_per_m * h.cocontraction_gain).abs()
                < 1e-9
        );
        assert!(
            (full.damping_ns_per_m - h.damping_relaxed_ns_per_m * h.cocontraction_gain.sqrt())
                .abs()
                < 1e-9
        );
        assert_eq!(full.mass_kg, relaxed.mass_kg);
    }

    #[test]
    fn pinned_values_replace_the_draw_and_bad_ones_are_refused() {
        let drawn = HumanTraits::of("D", Skill::Novice);
        let o = HapticOverrides {
            cocontraction: Some(0.0),
            force_direction_sd_deg: Some(20.0),
            ..HapticOverrides::default()
        };
        let t = o.apply(drawn);
        assert_eq!(t.hand.cocontraction, 0.0);
        assert!((t.force.direction_sd_rad - 20f64.to_radians()).abs() < 1e-15);
        assert_eq!(
            t.hand.stiffness_relaxed_n_per_m,
            drawn.hand.stiffness_relaxed_n_per_m
        );
        assert_eq!(HapticOverrides::default().apply(drawn), drawn);
        let bad = HapticOverrides {
            force_weber: Some(f64::NAN),
            ..HapticOverrides::default()
        };
        let e = bad.validate("ops.toml", "D").unwrap_err().to_string();
        assert!(
            e.contains("ops.toml") && e.contains("operator[D].haptic.force_weber"),
            "{e}"
        );
    }

    #[test]
    fn novices_co_contract_more_than_experts_on_average() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mean = |s: Skill, rng: &mut ChaCha8Rng| {
            (0..400)
                .map(|_| HumanTraits::draw(s, rng).hand.cocontraction)
                .sum::<f64>()
                / 400.0
        };
        let (n, e) = (mean(Skill::Novice, &mut rng), mean(Skill::Expert, &mut rng));
        assert!(
            (n - 0.55).abs() < 0.03 && (e - 0.15).abs() < 0.03,
            "{n} {e}"
        );
    }
}
