//! The physical checks of docs/DESIGN.md, "Physics" for the rigid (default) model and the soft
//! model (and their agreement), and the contact mechanics the
//! outcomes rest on (roll against normal force and suction, tip against belly damage).

mod common;

use common::*;
use microassist_sim::{
    Command, ContactClass, ContactSite, DamageCause, MESH_DT_S, OocyteModel, SceneInit, SimConfig,
    SimError, TickReport, TrajectoryDigest, Vec3, World,
};

const S_UM: f64 = 50.0;
const DEPTH_UM: f64 = 5.0;

fn stroke_reports(config: &SimConfig, dz: f64) -> Vec<TickReport> {
    let targets = belly_stroke(config, S_UM, DEPTH_UM, 1.0, dz);
    run(
        config.clone(),
        90.0,
        belly_start(config, S_UM, DEPTH_UM, dz),
        &targets,
    )
}

/// The roll a belly stroke would give if every tick with a sticking belly contact turned the cell
/// without slip at its contact point: Σ −Δy / (R − δ/2) over those ticks (the lever of the
/// friction, which acts at the middle of the overlap).
fn no_slip_roll(config: &SimConfig, reports: &[TickReport]) -> f64 {
    let r = config.radius_um();
    reports
        .windows(2)
        .filter_map(|w| {
            let c = w[1].contact(ContactClass::Belly)?;
            (!c.slipping).then(|| -(w[1].tip_um.y - w[0].tip_um.y) / (r - 0.5 * c.indentation_um))
        })
        .sum()
}

/// A belly stroke of length s along +y at the cell top rolls the cell about x
/// (negatively, by the right-hand rule: the top surface is dragged toward +y) by the fraction
/// of s/R the contact laws produce: at 5 µm of overlap the needle's friction beats the hold's
/// (`mobility.rs`), the contact sticks and the cell rolls without slip wherever the needle
/// touches it. The fixed-height stroke over the curved top is lighter at its ends, so the
/// fraction is the part of the stroke in sticking contact (measured 0.89 of s/R). Off-axis
/// rotation stays under 10 % of the roll.
#[test]
fn belly_stroke_rolls_the_cell_without_slip_where_it_grips() {
    let config = SimConfig::default();
    let reports = stroke_reports(&config, 0.0);
    let last = reports.last().unwrap();
    let r = config.radius_um();
    let expected = no_slip_roll(&config, &reports);
    let fraction = last.roll_x_rad / (-S_UM / r);
    println!(
        "roll {:.4} rad, no-slip roll over the sticking ticks {:.4} rad, fraction of s/R = {:.4}, \
         off-axis {:.4} rad",
        last.roll_x_rad, expected, fraction, last.off_axis_rad
    );
    assert!(
        last.roll_x_rad < 0.0,
        "a +y stroke over the top must roll negatively about x"
    );
    assert!(
        (last.roll_x_rad / expected - 1.0).abs() < 0.05,
        "roll {} vs {}",
        last.roll_x_rad,
        expected
    );
    assert!((0.75..=1.0).contains(&fraction), "{fraction}");
    let max_off = reports.iter().map(|r| r.off_axis_rad).fold(0.0, f64::max);
    println!("max off-axis during the stroke {max_off:.4} rad");
    assert!(
        max_off < 0.1 * last.roll_x_rad.abs(),
        "off-axis {max_off} vs roll {}",
        last.roll_x_rad
    );
    // The polar body started at the top (θ = 90°) and turned with the cell toward +y.
    let theta = last.polar_body_angle_rad;
    assert!(
        (theta - (90f64.to_radians() + last.roll_x_rad)).abs() < 0.02,
        "θ = {theta}"
    );
}

/// A short stroke (10 µm along +y over the top, 0.5 s) at a fixed overlap `depth_um`, the
/// needle following the sphere's curvature: returns (mean normal force during the stroke, N;
/// |roll| per µm of stroke, rad/µm).
fn short_stroke(config: &SimConfig, depth_um: f64) -> (f64, f64) {
    let r = config.radius_um();
    let axial = BELLY_AXIAL_UM;
    let lift = needle_radius_at(config, axial);
    let s = 10.0;
    let z_at = |y: f64| (r * r - y * y).sqrt() - depth_um + lift;
    let dt = 1.0 / config.control_hz;
    let mut targets = Vec::new();
    let start = Vec3::new(-axial, -0.5 * s, z_at(-0.5 * s) + 20.0);
    for i in 1..=10 {
        let u = f64::from(i) / 10.0;
        targets.push(Vec3::new(
            -axial,
            -0.5 * s,
            z_at(-0.5 * s) + 20.0 * (1.0 - u),
        ));
    }
    let n_lowered = targets.len();
    let n = (0.5 / dt).round() as usize;
    for i in 1..=n {
        let y = -0.5 * s + s * i as f64 / n as f64;
        targets.push(Vec3::new(-axial, y, z_at(y)));
    }
    let reports = run(config.clone(), 90.0, start, &targets);
    let stroke = &reports[n_lowered..];
    let roll = stroke[stroke.len() - 1].roll_x_rad - reports[n_lowered - 1].roll_x_rad;
    let forces: Vec<f64> = stroke
        .iter()
        .filter_map(|r| r.contact(ContactClass::Belly))
        .map(|c| c.normal_force_n)
        .collect();
    assert_eq!(
        forces.len(),
        stroke.len(),
        "the stroke lost contact at {depth_um} µm"
    );
    (
        forces.iter().sum::<f64>() / forces.len() as f64,
        roll.abs() / s,
    )
}

/// Roll emerges from the friction balance: a belly stroke's roll per µm rises with the normal
/// force, from nearly nothing (the needle slides over a cell its seal holds) to the no-slip
/// limit 1/(R − δ/2) once μF_n·R beats the seal's μ(ΔPπr_i² + F_n)·r_i (threshold ≈ 0.11 µN at
/// the defaults), and no further.
#[test]
fn roll_per_um_of_stroke_rises_with_normal_force_up_to_the_no_slip_limit() {
    let config = SimConfig::default();
    let r = config.radius_um();
    let mut last = (0.0, 0.0);
    let mut rows = Vec::new();
    for depth in [0.3, 0.6, 1.0, 1.5, 2.0, 3.0, 5.0, 8.0] {
        let (force, per_um) = short_stroke(&config, depth);
        let limit = 1.0 / (r - 0.5 * depth);
        println!(
            "overlap {depth:4.1} µm: F_n {:.3} µN, roll {:.5} rad/µm = {:.3} of the no-slip limit",
            force * 1e6,
            per_um,
            per_um / limit
        );
        assert!(
            force > last.0,
            "the normal force must grow with the overlap"
        );
        assert!(
            per_um >= last.1 - 0.02 * limit,
            "roll per µm fell from {} to {per_um} at {depth} µm",
            last.1
        );
        assert!(
            per_um <= 1.02 * limit,
            "{per_um} beyond the no-slip limit {limit}"
        );
        rows.push((depth, per_um / limit));
        last = (force, per_um);
    }
    assert!(rows[0].1 < 0.1, "a 0.3 µm touch should slide: {rows:?}");
    assert!(
        rows[rows.len() - 1].1 > 0.95,
        "an 8 µm press should grip: {rows:?}"
    );
}

/// The hold's resistance to roll is its suction: twenty times the suction holds the cell against
/// the 3 µm stroke that rolls it at the default; the stroke's speed does not matter (Coulomb
/// friction on both glass contacts, the medium's drag negligible).
#[test]
fn suction_sets_the_press_needed_to_roll_and_speed_does_not() {
    let base = SimConfig::default();
    let r = base.radius_um();
    let limit = 1.0 / (r - 1.5);
    let (_, free) = short_stroke(&base, 3.0);
    let strong = SimConfig {
        holding_suction_pa: 20.0 * base.holding_suction_pa,
        ..base.clone()
    };
    let (_, held) = short_stroke(&strong, 3.0);
    println!(
        "3 µm stroke: roll per µm {:.3} of the limit at 1 kPa, {:.3} at 20 kPa",
        free / limit,
        held / limit
    );
    assert!(free > 0.9 * limit && held < 0.1 * limit, "{free} {held}");
    let roll = |stroke_s: f64| {
        let targets = belly_stroke(&base, S_UM, DEPTH_UM, stroke_s, 0.0);
        run(
            base.clone(),
            90.0,
            belly_start(&base, S_UM, DEPTH_UM, 0.0),
            &targets,
        )
        .last()
        .unwrap()
        .roll_x_rad
    };
    let (slow, fast) = (roll(2.0), roll(0.25));
    println!("50 µm stroke: over 2 s {slow:.4} rad, over 0.25 s {fast:.4} rad");
    assert!((fast / slow - 1.0).abs() < 0.03, "{fast} vs {slow}");
}

/// A poke at 3 o'clock is a tip contact on the end face that indents and, once
/// its pressure on the 22 µm² annulus passes the zona's puncture stress, punctures it (one
/// event); going on past the dent limit adds a dent. A shallow poke indents without damage.
#[test]
fn tip_poke_registers_tip_contact_and_punctures() {
    let config = SimConfig::default();
    let (start, targets) = tip_poke(&config, 45.0);
    let reports = run(config.clone(), 90.0, start, &targets);
    let tip: Vec<_> = reports
        .iter()
        .filter_map(|r| r.contact(ContactClass::Tip))
        .collect();
    assert!(!tip.is_empty(), "no tip contact");
    assert!(
        reports
            .iter()
            .all(|r| r.contact(ContactClass::Belly).is_none()),
        "a poke is not a belly contact"
    );
    assert!(
        tip.iter().all(|c| c.site == ContactSite::EndFace),
        "{tip:?}"
    );
    let depth = reports
        .iter()
        .map(|r| r.max_indentation_um)
        .fold(0.0, f64::max);
    let events: Vec<_> = reports.iter().flat_map(|r| r.damage.iter()).collect();
    let force = tip.iter().map(|c| c.normal_force_n).fold(0.0, f64::max);
    println!("poke: peak indentation {depth:.2} µm, peak force {force:.3e} N, damage {events:?}");
    assert!(depth > config.damage_indentation_um, "indentation {depth}");
    // The default puncture stress is met at ≈ 30 µm on the end face, next to the dent limit:
    // both happen, in either order.
    let mut causes: Vec<_> = events.iter().map(|e| e.cause).collect();
    causes.sort_by_key(|c| *c as u8);
    assert_eq!(causes, [DamageCause::Puncture, DamageCause::Dent]);
    let puncture = events
        .iter()
        .find(|e| e.cause == DamageCause::Puncture)
        .unwrap();
    assert!(puncture.pressure_pa > config.zona_puncture_stress_pa);
    assert_eq!(
        (puncture.class, puncture.site),
        (ContactClass::Tip, ContactSite::EndFace)
    );
    // At the puncture the force is the stress over the end face (to the step's resolution).
    let expected = config.zona_puncture_stress_pa * config.end_face_area_um2() * 1e-12;
    assert!(
        (puncture.normal_force_n / expected - 1.0).abs() < 0.05,
        "{puncture:?} vs {expected}"
    );
    assert_eq!(
        reports.iter().map(|r| r.damage_events).sum::<u32>(),
        2,
        "one crossing of each threshold is one event"
    );
    // A shallow poke indents without damage.
    let (start, targets) = tip_poke(&config, 10.0);
    let reports = run(config, 90.0, start, &targets);
    assert!(reports.iter().any(|r| {
        r.contact(ContactClass::Tip)
            .is_some_and(|c| c.indentation_um > 0.0)
    }));
    assert_eq!(reports.iter().map(|r| r.damage_events).sum::<u32>(), 0);
}

/// Tip and belly differ in mechanics: a belly pressed as deep as the poke that punctured spreads
/// its force over a side contact more than twenty times wider (measured 536 against 22 µm²), never reaches the puncture
/// stress, and harms the cell only by denting it past the dent limit.
#[test]
fn a_deep_belly_press_dents_but_does_not_puncture() {
    let config = SimConfig::default();
    let r = config.radius_um();
    let lift = needle_radius_at(&config, BELLY_AXIAL_UM);
    let start = Vec3::new(-BELLY_AXIAL_UM, 0.0, r + lift + 20.0);
    let targets: Vec<Vec3> = (1..=50)
        .map(|i| {
            Vec3::new(
                -BELLY_AXIAL_UM,
                0.0,
                r + lift + 20.0 - 60.0 * f64::from(i) / 50.0,
            )
        })
        .collect();
    let reports = run(config.clone(), 90.0, start, &targets);
    let events: Vec<_> = reports.iter().flat_map(|r| r.damage.iter()).collect();
    let peak = reports
        .iter()
        .map(|r| r.peak_pressure_pa)
        .fold(0.0, f64::max);
    let belly = reports
        .iter()
        .filter_map(|r| r.contact(ContactClass::Belly))
        .fold(None::<&microassist_sim::Contact>, |m, c| match m {
            Some(m) if m.indentation_um >= c.indentation_um => Some(m),
            _ => Some(c),
        })
        .unwrap();
    println!(
        "belly press: overlap {:.1} µm, force {:.2} µN, area {:.0} µm², peak pressure {:.1} kPa, \
         damage {events:?}",
        belly.indentation_um,
        belly.normal_force_n * 1e6,
        belly.area_um2,
        peak * 1e-3
    );
    assert!(
        reports
            .iter()
            .all(|r| r.contact(ContactClass::Tip).is_none())
    );
    assert_eq!(belly.site, ContactSite::Side);
    assert!(
        belly.area_um2 > 20.0 * config.end_face_area_um2(),
        "{belly:?}"
    );
    assert!(peak < 0.2 * config.zona_puncture_stress_pa, "{peak}");
    let causes: Vec<_> = events.iter().map(|e| e.cause).collect();
    assert_eq!(causes, [DamageCause::Dent]);
}

/// A belly stroke at the top is a belly contact only, without damage.
#[test]
fn belly_stroke_is_belly_contact_without_damage() {
    let config = SimConfig::default();
    let reports = stroke_reports(&config, 0.0);
    assert!(
        reports
            .iter()
            .any(|r| r.contact(ContactClass::Belly).is_some())
    );
    assert!(
        reports
            .iter()
            .all(|r| r.contact(ContactClass::Tip).is_none())
    );
    assert_eq!(reports.iter().map(|r| r.damage_events).sum::<u32>(), 0);
    let depth = reports
        .iter()
        .map(|r| r.max_indentation_um)
        .fold(0.0, f64::max);
    assert!(
        depth > 0.5 * DEPTH_UM && depth < 1.5 * DEPTH_UM,
        "belly indentation {depth}"
    );
    for c in reports
        .iter()
        .filter_map(|r| r.contact(ContactClass::Belly))
    {
        assert!(c.distance_from_tip_um > config.tip_zone_um);
    }
}

/// The same stroke 300 µm above or below the cell touches nothing.
#[test]
fn strokes_300_um_above_or_below_touch_nothing() {
    let config = SimConfig::default();
    for dz in [300.0, -300.0] {
        let reports = stroke_reports(&config, dz);
        assert!(reports.iter().all(|r| r.contacts.is_empty()), "dz = {dz}");
        let last = reports.last().unwrap();
        assert_eq!(last.roll_x_rad, 0.0);
        assert_eq!(last.cell_centre_um, Vec3::zeros());
    }
}

/// Moving the holding pipette moves the cell with it.
#[test]
fn moving_the_holding_pipette_moves_the_cell() {
    let config = SimConfig::default();
    let r = config.radius_um();
    let mut world = World::new(
        config,
        &SceneInit {
            polar_body_angle_deg: 45.0,
            tip_um: Vec3::new(400.0, 0.0, 0.0),
        },
    )
    .unwrap();
    let h0 = world.report().holding_um;
    assert_eq!(h0, Vec3::new(-r, 0.0, 0.0));
    let shift = Vec3::new(20.0, -30.0, 15.0);
    for i in 1..=25 {
        let holding_um = h0 + shift * (f64::from(i) / 25.0);
        world
            .step(&Command {
                tip_um: Vec3::new(400.0, 0.0, 0.0),
                holding_um,
            })
            .unwrap();
    }
    for _ in 0..5 {
        world
            .step(&Command {
                tip_um: Vec3::new(400.0, 0.0, 0.0),
                holding_um: h0 + shift,
            })
            .unwrap();
    }
    let rep = world.report();
    assert!(
        (rep.cell_centre_um - shift).norm() < 0.5,
        "centre {:?}",
        rep.cell_centre_um
    );
    assert!((rep.cell_top_um - (shift + Vec3::new(0.0, 0.0, r))).norm() < 0.5);
    assert!(rep.off_axis_rad < 1e-3 && rep.roll_x_rad.abs() < 1e-6);
}

/// Halving the physics step changes a stroke's roll by less than 5 %.
#[test]
fn halving_the_physics_step_barely_changes_the_roll() {
    let base = SimConfig::default();
    let mut rolls = Vec::new();
    for substeps in [base.substeps / 2, base.substeps, base.substeps * 2] {
        let config = SimConfig {
            substeps,
            ..base.clone()
        };
        rolls.push(stroke_reports(&config, 0.0).last().unwrap().roll_x_rad);
    }
    let change_default = (rolls[2] - rolls[1]).abs() / rolls[2].abs();
    let change_coarse = (rolls[1] - rolls[0]).abs() / rolls[1].abs();
    println!(
        "roll at {} / {} / {} substeps: {:.6} / {:.6} / {:.6} rad; change on halving the default step {:.4} %",
        base.substeps / 2,
        base.substeps,
        base.substeps * 2,
        rolls[0],
        rolls[1],
        rolls[2],
        100.0 * change_default
    );
    assert!(change_default < 0.05, "{change_default}");
    assert!(change_coarse < 0.05, "{change_coarse}");
}

fn golden_scene() -> String {
    golden_scene_of(SimConfig::default())
}

/// The golden scene (the 50 µm belly stroke, then a 45 µm tip poke) on `config`'s model.
fn golden_scene_of(config: SimConfig) -> String {
    let mut digest = TrajectoryDigest::new();
    let stroke = belly_stroke(&config, S_UM, DEPTH_UM, 1.0, 0.0);
    for r in run(
        config.clone(),
        120.0,
        belly_start(&config, S_UM, DEPTH_UM, 0.0),
        &stroke,
    ) {
        digest.push(&r);
    }
    let (start, poke) = tip_poke(&config, 45.0);
    for r in run(config, 200.0, start, &poke) {
        digest.push(&r);
    }
    digest.hex()
}

/// The stored digest of `golden_scene` (x86_64 Linux; recompute with
/// `cargo test --release -p microassist-sim golden -- --nocapture` after an intended change).
/// Last re-recorded when the contact laws became the sourced ones of `contact.rs` and
/// `mobility.rs` (shell + local indentation, Coulomb stick/slip at the needle and the hold,
/// damage by pressure or depth with its cause) and the report gained their fields.
const GOLDEN: &str = "ef349442c6253bb41f8326bbbf0138a965d991e07c8ea835de34a8bf30787436";

/// A fixed scripted scene gives a stored golden digest, equal when run twice and in
/// parallel threads.
#[test]
fn golden_digest_is_reproducible_across_runs_and_threads() {
    let first = golden_scene();
    println!("golden digest {first}");
    assert_eq!(first, golden_scene());
    let threads: Vec<_> = (0..4).map(|_| std::thread::spawn(golden_scene)).collect();
    for t in threads {
        assert_eq!(t.join().unwrap(), first);
    }
    assert_eq!(first, GOLDEN, "the scene's trajectory changed");
}

#[test]
fn bad_configs_are_refused_naming_the_field() {
    let init = SceneInit {
        polar_body_angle_deg: 90.0,
        tip_um: Vec3::new(300.0, 0.0, 0.0),
    };
    let cases: Vec<(&str, SimConfig)> = vec![
        (
            "cell_diameter_um",
            SimConfig {
                cell_diameter_um: 0.0,
                ..Default::default()
            },
        ),
        (
            "cell_diameter_um",
            SimConfig {
                cell_diameter_um: f64::NAN,
                ..Default::default()
            },
        ),
        (
            "control_hz",
            SimConfig {
                control_hz: -25.0,
                ..Default::default()
            },
        ),
        (
            "substeps",
            SimConfig {
                substeps: 0,
                ..Default::default()
            },
        ),
        (
            "viscosity_pa_s",
            SimConfig {
                viscosity_pa_s: 0.0,
                ..Default::default()
            },
        ),
        (
            "viscosity_pa_s",
            SimConfig {
                viscosity_pa_s: f64::INFINITY,
                ..Default::default()
            },
        ),
        (
            "zona_elastic_modulus_pa",
            SimConfig {
                zona_elastic_modulus_pa: -1.0,
                ..Default::default()
            },
        ),
        (
            "zona_poisson_ratio",
            SimConfig {
                zona_poisson_ratio: 0.6,
                ..Default::default()
            },
        ),
        (
            "zona_thickness_um",
            SimConfig {
                zona_thickness_um: 80.0,
                ..Default::default()
            },
        ),
        (
            "holding_suction_pa",
            SimConfig {
                holding_suction_pa: f64::NAN,
                ..Default::default()
            },
        ),
        (
            "tip_inner_diameter_um",
            SimConfig {
                tip_inner_diameter_um: 8.0,
                ..Default::default()
            },
        ),
        (
            "tip_zone_um",
            SimConfig {
                tip_zone_um: 0.0,
                ..Default::default()
            },
        ),
        (
            "tip_diameter_um",
            SimConfig {
                tip_diameter_um: f64::NAN,
                ..Default::default()
            },
        ),
    ];
    for (field, config) in cases {
        match World::new(config, &init) {
            Err(SimError::InvalidConfig { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: expected InvalidConfig, got {other:?}"),
        }
    }
}

#[test]
fn a_non_finite_command_is_refused_and_leaves_the_world_unchanged() {
    let config = SimConfig::default();
    let stroke = belly_stroke(&config, S_UM, DEPTH_UM, 1.0, 0.0);
    let mut world = World::new(
        config.clone(),
        &SceneInit {
            polar_body_angle_deg: 90.0,
            tip_um: belly_start(&config, S_UM, DEPTH_UM, 0.0),
        },
    )
    .unwrap();
    let holding_um = world.report().holding_um;
    for &tip_um in &stroke[..15] {
        world.step(&Command { tip_um, holding_um }).unwrap();
    }
    let before = world.report().clone();
    let bad = Command {
        tip_um: Vec3::new(0.0, f64::NAN, 0.0),
        holding_um,
    };
    assert!(matches!(
        world.step(&bad),
        Err(SimError::NonFinite {
            field: "tip_um.y",
            ..
        })
    ));
    let bad = Command {
        tip_um: stroke[15],
        holding_um: Vec3::new(f64::INFINITY, 0.0, 0.0),
    };
    assert!(matches!(
        world.step(&bad),
        Err(SimError::NonFinite {
            field: "holding_um.x",
            ..
        })
    ));
    assert_eq!(world.report(), &before);
    // And it goes on exactly as an untouched world would.
    let mut twin = World::new(
        config.clone(),
        &SceneInit {
            polar_body_angle_deg: 90.0,
            tip_um: belly_start(&config, S_UM, DEPTH_UM, 0.0),
        },
    )
    .unwrap();
    for &tip_um in &stroke[..16] {
        twin.step(&Command { tip_um, holding_um }).unwrap();
    }
    world
        .step(&Command {
            tip_um: stroke[15],
            holding_um,
        })
        .unwrap();
    assert_eq!(world.report(), twin.report());
}

#[test]
fn config_round_trips_through_json_and_refuses_unknown_keys() {
    let config = SimConfig {
        model: OocyteModel::Soft,
        cell_diameter_um: 120.0,
        ..Default::default()
    };
    let text = serde_json::to_string(&config).unwrap();
    assert!(text.contains("\"model\":\"soft\""));
    let back: SimConfig = serde_json::from_str(&text).unwrap();
    assert_eq!(back, config);
    assert!(serde_json::from_str::<SimConfig>("{\"cell_diameter\": 1.0}").is_err());
    let partial: SimConfig = serde_json::from_str("{\"cell_diameter_um\": 150.0}").unwrap();
    assert_eq!(partial.control_hz, 25.0);
}

/// What a scripted scene did, for comparing the two models.
#[derive(Debug)]
struct Outcome {
    roll_x_rad: f64,
    max_off_axis_rad: f64,
    tip_ticks: usize,
    belly_ticks: usize,
    max_indentation_um: f64,
    damage_events: u32,
}

fn outcome(reports: &[TickReport]) -> Outcome {
    let Some(last) = reports.last() else {
        panic!("a scripted scene with no ticks");
    };
    Outcome {
        roll_x_rad: last.roll_x_rad,
        max_off_axis_rad: reports.iter().map(|r| r.off_axis_rad).fold(0.0, f64::max),
        tip_ticks: reports
            .iter()
            .filter(|r| r.contact(ContactClass::Tip).is_some())
            .count(),
        belly_ticks: reports
            .iter()
            .filter(|r| r.contact(ContactClass::Belly).is_some())
            .count(),
        max_indentation_um: reports
            .iter()
            .map(|r| r.max_indentation_um)
            .fold(0.0, f64::max),
        damage_events: reports.iter().map(|r| r.damage_events).sum(),
    }
}

fn with_model(model: OocyteModel) -> SimConfig {
    SimConfig {
        model,
        ..Default::default()
    }
}

/// Tolerance on the soft model's roll relative to the rigid model's, on the 50 µm belly stroke.
/// Both models share the zona's force law and the cell's mobility law; they differ where the
/// soft body's mesh decides: when the needle touches (a facet of the 20 µm-edged mesh sits up to
/// ≈ 1 µm inside the sphere and its skin 0.67 µm outside, against a 3.6 µm peak overlap, so the
/// fixed-height stroke gains or loses a little contact at its ends) and where the friction acts
/// (on the deformed facet). Measured: +2.7 % (−0.6406 vs −0.6238 rad). 5 % leaves room for those
/// effects on other stroke geometries while still failing if the soft model's friction, hold or
/// touch gate changed the roll (a dent that lags the needle drops the contact and rolled
/// −0.13 rad in an earlier probe).
const SOFT_ROLL_TOLERANCE: f64 = 0.05;

/// The default and soft-body models agree on the outcome of the same scripted
/// strokes (contact class, damage yes/no) and on the x rotation within `SOFT_ROLL_TOLERANCE`.
#[test]
fn rigid_and_soft_models_agree_on_scripted_strokes() {
    let rigid = with_model(OocyteModel::Rigid);
    let soft = with_model(OocyteModel::Soft);
    let both =
        |f: &dyn Fn(&SimConfig) -> Vec<TickReport>| (outcome(&f(&rigid)), outcome(&f(&soft)));

    // The belly stroke at the top: belly contact only, no damage, the same roll.
    let (r, s) = both(&|c| stroke_reports(c, 0.0));
    println!("belly stroke: rigid {r:?}\n              soft  {s:?}");
    for o in [&r, &s] {
        assert!(o.belly_ticks > 0 && o.tip_ticks == 0, "{o:?}");
        assert_eq!(o.damage_events, 0, "{o:?}");
        assert!(o.max_off_axis_rad < 0.1 * o.roll_x_rad.abs(), "{o:?}");
    }
    let rel = s.roll_x_rad / r.roll_x_rad - 1.0;
    println!(
        "roll: rigid {:.4} rad, soft {:.4} rad, difference {:+.2} % (tolerance {} %)",
        r.roll_x_rad,
        s.roll_x_rad,
        100.0 * rel,
        100.0 * SOFT_ROLL_TOLERANCE
    );
    assert!(rel.abs() < SOFT_ROLL_TOLERANCE, "{rel}");
    assert!((s.belly_ticks as f64 / r.belly_ticks as f64 - 1.0).abs() < 0.2);

    // A deep poke at 3 o'clock: tip contact only, a puncture and a dent; a shallow one: none.
    for (depth, damage) in [(45.0, 2), (10.0, 0)] {
        let (r, s) = both(&|c| {
            let (start, targets) = tip_poke(c, depth);
            run(c.clone(), 90.0, start, &targets)
        });
        println!("{depth} µm poke: rigid {r:?}\n              soft  {s:?}");
        for o in [&r, &s] {
            assert!(o.tip_ticks > 0 && o.belly_ticks == 0, "{o:?}");
            assert_eq!(o.damage_events, damage, "{o:?}");
        }
        assert!((s.max_indentation_um - r.max_indentation_um).abs() < 1.0);
    }

    // The same stroke 300 µm above touches nothing in either model.
    let (r, s) = both(&|c| stroke_reports(c, 300.0));
    for o in [&r, &s] {
        assert_eq!(o.tip_ticks + o.belly_ticks, 0, "{o:?}");
        assert_eq!(o.roll_x_rad, 0.0);
    }
}

/// Halving the physics step changes the soft model's stroke roll by less
/// than 5 % (the soft body's dent relaxes within a step and the rigid motion has no inertia).
#[test]
fn soft_model_roll_barely_changes_when_the_step_is_halved() {
    let base = with_model(OocyteModel::Soft);
    let mut rolls = Vec::new();
    for substeps in [base.substeps, base.substeps * 2] {
        let config = SimConfig {
            substeps,
            ..base.clone()
        };
        rolls.push(stroke_reports(&config, 0.0).last().unwrap().roll_x_rad);
    }
    let change = (rolls[1] - rolls[0]).abs() / rolls[1].abs();
    println!(
        "soft roll at {} / {} substeps: {:.6} / {:.6} rad, change {:.3} %",
        base.substeps,
        base.substeps * 2,
        rolls[0],
        rolls[1],
        100.0 * change
    );
    assert!(change < 0.05, "{change}");
}

fn soft_golden_scene() -> String {
    golden_scene_of(with_model(OocyteModel::Soft))
}

/// The stored digest of the golden scene on the soft model (x86_64 Linux; recompute with
/// `cargo test --release -p microassist-sim golden -- --nocapture` after an intended change).
/// rapier is built with `enhanced-determinism`; the digest covers every report field, so it moves
/// with the mesh's cadence, material or touch gate as well as with the shared laws.
const GOLDEN_SOFT: &str = "9a8a5a575e4fe96d6db8ac161d4b9029b18e909662961b7b27ea9b0dec844d76";

/// The golden scene on the soft model gives a stored digest, equal when run twice
/// and in parallel threads.
#[test]
fn soft_golden_digest_is_reproducible_across_runs_and_threads() {
    let first = soft_golden_scene();
    println!("soft golden digest {first}");
    assert_eq!(first, soft_golden_scene());
    let threads: Vec<_> = (0..2)
        .map(|_| std::thread::spawn(soft_golden_scene))
        .collect();
    for t in threads {
        assert_eq!(t.join().unwrap(), first);
    }
    assert_eq!(first, GOLDEN_SOFT, "the soft scene's trajectory changed");
}

/// A cloned soft world (rapier state copied, pipelines fresh) steps on exactly as the original.
#[test]
fn a_cloned_soft_world_continues_identically() {
    let config = with_model(OocyteModel::Soft);
    let stroke = belly_stroke(&config, S_UM, DEPTH_UM, 1.0, 0.0);
    let mut world = World::new(
        config.clone(),
        &SceneInit {
            polar_body_angle_deg: 90.0,
            tip_um: belly_start(&config, S_UM, DEPTH_UM, 0.0),
        },
    )
    .unwrap();
    let holding_um = world.report().holding_um;
    for &tip_um in &stroke[..14] {
        world.step(&Command { tip_um, holding_um }).unwrap();
    }
    let mut twin = world.clone();
    for &tip_um in &stroke[14..20] {
        let a = world.step(&Command { tip_um, holding_um }).unwrap().clone();
        let b = twin.step(&Command { tip_um, holding_um }).unwrap().clone();
        assert_eq!(a, b);
    }
    assert!(world.report().contact(ContactClass::Belly).is_some());
}

#[test]
fn worlds_can_move_between_threads() {
    fn send_sync<T: Send + Sync + Clone>() {}
    send_sync::<World>();
    send_sync::<TickReport>();
}

/// The tip zone decides the class: the same stroke with the cell top 5 µm behind the tip end is
/// a tip contact, and with it 30 µm behind, a belly contact.
#[test]
fn the_tip_zone_separates_tip_from_belly() {
    let config = SimConfig::default();
    let r = config.radius_um();
    let run_at = |axial: f64| {
        let z = r - 3.0 + needle_radius_at(&config, axial);
        let targets: Vec<Vec3> = (1..=20)
            .map(|i| Vec3::new(-axial, -10.0 + f64::from(i), z))
            .collect();
        run(
            config.clone(),
            90.0,
            Vec3::new(-axial, -10.0, z + 20.0),
            &targets,
        )
    };
    let near = run_at(5.0);
    assert!(near.iter().any(|r| r.contact(ContactClass::Tip).is_some()));
    assert!(
        near.iter()
            .all(|r| r.contact(ContactClass::Belly).is_none())
    );
    let far = run_at(30.0);
    assert!(far.iter().any(|r| r.contact(ContactClass::Belly).is_some()));
    assert!(far.iter().all(|r| r.contact(ContactClass::Tip).is_none()));
}

/// The soft body really is dented: at the peak of a 20 µm poke at 3 o'clock the mesh's deepest
/// particle sits within 3 µm of the needle's overlap below the undeformed sphere (measured
/// 20.0 µm against 19.7 µm), the far side of the cell is not dented, and once the needle has
/// left the dent has relaxed (measured −0.03 µm 0.2 s later; a mirror-buckled or wobbling dimple,
/// 2–5 µm, is what this catches).
#[test]
fn the_soft_mesh_is_dented_by_a_poke_and_recovers() {
    let config = with_model(OocyteModel::Soft);
    let r = config.radius_um();
    let (start, targets) = tip_poke(&config, 20.0);
    let mut world = world_at(&config, start);
    let holding_um = world.report().holding_um;
    let dents = |world: &World| -> (f64, f64) {
        let c = world.report().cell_centre_um;
        let mesh = world.soft_surface_um().unwrap();
        // Deepest dent on the needle's side (x > 0) and on the far side.
        let depth = |keep: &dyn Fn(&Vec3) -> bool| {
            mesh.iter()
                .filter(|p| keep(&(*p - c)))
                .map(|p| r - (p - c).norm())
                .fold(f64::MIN, f64::max)
        };
        (depth(&|d| d.x > 0.5 * r), depth(&|d| d.x < 0.0))
    };
    let n_in = 25;
    for &tip_um in &targets[..n_in] {
        world.step(&Command { tip_um, holding_um }).unwrap();
    }
    let overlap = world.report().max_indentation_um;
    let (near, far) = dents(&world);
    println!("peak: overlap {overlap:.2} µm, mesh dent {near:.2} µm, far side {far:.2} µm");
    assert!(overlap > 15.0, "{overlap}");
    assert!(
        (near - overlap).abs() < 3.0,
        "dent {near} vs overlap {overlap}"
    );
    assert!(far < 1.0, "{far}");
    for &tip_um in &targets[n_in..] {
        world.step(&Command { tip_um, holding_um }).unwrap();
    }
    for _ in 0..5 {
        world
            .step(&Command {
                tip_um: start,
                holding_um,
            })
            .unwrap();
    }
    let (near, _) = dents(&world);
    println!("after the poke: mesh dent {near:.2} µm");
    assert!(near < 1.0, "{near}");
    assert!(
        World::new(
            SimConfig::default(),
            &SceneInit {
                polar_body_angle_deg: 90.0,
                tip_um: start
            }
        )
        .unwrap()
        .soft_surface_um()
        .is_none()
    );
}

/// The soft mesh rests while the needle is away: a stroke 300 µm above the cell takes no rapier
/// step, the belly stroke takes one per `MESH_DT_S` of scene time while the needle is near (the
/// approach from 20 µm above starts beyond the rest margin), and once the needle has gone and the
/// dent has relaxed the mesh rests again.
#[test]
fn the_soft_mesh_rests_while_the_needle_is_away() {
    let config = with_model(OocyteModel::Soft);
    let ticks_per_step = (MESH_DT_S * config.control_hz * f64::from(config.substeps)).round();
    let steps_per_tick = f64::from(config.substeps) / ticks_per_step;
    let world_after = |dz: f64, extra: usize| {
        let targets = belly_stroke(&config, S_UM, DEPTH_UM, 1.0, dz);
        let start = belly_start(&config, S_UM, DEPTH_UM, dz);
        let mut world = world_at(&config, start);
        let holding_um = world.report().holding_um;
        for &tip_um in &targets {
            world.step(&Command { tip_um, holding_um }).unwrap();
        }
        let end = *targets.last().unwrap();
        let away = end + Vec3::new(0.0, 0.0, 100.0);
        let after_stroke = world.soft_mesh_steps().unwrap();
        for _ in 0..extra {
            world
                .step(&Command {
                    tip_um: away,
                    holding_um,
                })
                .unwrap();
        }
        (
            targets.len(),
            after_stroke,
            world.soft_mesh_steps().unwrap(),
        )
    };
    let (_, far, far_after) = world_after(300.0, 0);
    assert_eq!((far, far_after), (0, 0));
    let (ticks, near, later) = world_after(0.0, 60);
    println!(
        "belly stroke: {near} rapier steps in {ticks} ticks ({steps_per_tick} per tick when \
         near); {} more in the 60 ticks after it",
        later - near
    );
    assert!(near > 0 && (near as f64) <= steps_per_tick * ticks as f64);
    assert!(near as f64 > 0.5 * steps_per_tick * ticks as f64);
    // Relaxing takes a few rapier steps, then none (60 ticks would be 240 steps).
    let (_, _, much_later) = world_after(0.0, 120);
    assert!(
        later > near && much_later == later,
        "{near} {later} {much_later}"
    );
}
