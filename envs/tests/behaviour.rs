//! Behaviour tests of the envs: the env contract, the expert and the condition-(a) calibration,
//! file validation, starts, cues rather than conditions, and determinism.
#![allow(clippy::unwrap_used)] // tests may unwrap (STYLE.md); helpers here are test code

use std::path::{Path, PathBuf};

use microassist_envs::{
    AssistEnv, DemoOptions, Detail, DeviceKind, DirectEnv, EnvError, MetricsSummary,
    START_HEIGHTS_UM, TaskMetrics, TaskSpec, check_env, default_operators, find_operator,
    load_operators, protocol_specs, record_expert_demo, run_batch_unassisted, run_task,
};

/// The paper's condition (a) averages over the six novices (Tables I–III).
const PAPER_TIME_S: f64 = 40.5;
const PAPER_COLLISION: f64 = 0.173;
const PAPER_SUCCESS: f64 = 0.544;
/// Calibration band: each average within ±25 % of the paper's.
const BAND: f64 = 0.25;

fn spec(name: &str, device: DeviceKind, h: f64, seed: u64) -> TaskSpec {
    TaskSpec::new(
        find_operator(&default_operators(), name).unwrap(),
        device,
        h,
        seed,
    )
}

#[test]
fn env_checker_passes_on_every_env() {
    for name in ["expert", "A", "E"] {
        for d in [DeviceKind::Joystick, DeviceKind::Haptic] {
            let s = TaskSpec {
                time_limit_s: 8.0,
                ..spec(name, d, -150.0, 3)
            };
            check_env(|| AssistEnv::new(s.clone()).unwrap(), 21, 200).unwrap();
        }
    }
    let s = TaskSpec {
        time_limit_s: 4.0,
        ..spec("expert", DeviceKind::Joystick, 0.0, 3)
    };
    check_env(|| DirectEnv::new(s.clone()).unwrap(), 4, 100).unwrap();
}

fn summary(results: &[TaskMetrics]) -> MetricsSummary {
    MetricsSummary::of_tasks(results)
}

/// The 150 condition-(a) tasks of the calibration (six novices × five heights × five reps) and
/// 25 of the expert, seeds 1000 + k (the calibration procedure's step 2).
fn condition_a() -> (Vec<(String, Vec<TaskMetrics>)>, Vec<TaskMetrics>) {
    let ops = default_operators();
    let specs = protocol_specs(&ops, DeviceKind::Joystick, 5, 1000);
    let out = run_batch_unassisted(&specs);
    let mut per_op: Vec<(String, Vec<TaskMetrics>)> = Vec::new();
    for (s, r) in specs.iter().zip(out) {
        let m = r.unwrap().metrics;
        match per_op.iter_mut().find(|(n, _)| *n == s.operator.name) {
            Some((_, v)) => v.push(m),
            None => per_op.push((s.operator.name.clone(), vec![m])),
        }
    }
    let expert = per_op.remove(0);
    assert_eq!(expert.0, "expert");
    (per_op, expert.1)
}

#[test]
fn expert_succeeds_and_novices_match_the_paper_on_condition_a() {
    let (novices, expert) = condition_a();
    assert_eq!(novices.len(), 6);
    // the expert completes from all five heights, P_c ≤ 5 %, P_s ≥ 85 %, faster than every novice
    let e = summary(&expert);
    for (k, h) in START_HEIGHTS_UM.iter().enumerate() {
        assert!(
            expert[k * 5..(k + 1) * 5].iter().all(|m| m.completed),
            "expert failed from {h} µm"
        );
    }
    assert!(e.collision_rate <= 0.05, "expert P_c {}", e.collision_rate);
    assert!(e.success_rate >= 0.85, "expert P_s {}", e.success_rate);
    let sums: Vec<(String, MetricsSummary)> = novices
        .iter()
        .map(|(n, v)| (n.clone(), summary(v)))
        .collect();
    for (n, s) in &sums {
        assert!(
            e.completion_time_s < s.completion_time_s,
            "expert {} s not faster than {n} {} s",
            e.completion_time_s,
            s.completion_time_s
        );
    }
    // the novices' condition-(a) averages within ±25 % of the paper's
    let avg = MetricsSummary::of_summaries(sums.iter().map(|(_, s)| s));
    let within = |v: f64, paper: f64| (v - paper).abs() <= BAND * paper;
    assert!(
        within(avg.completion_time_s, PAPER_TIME_S),
        "time {} vs {PAPER_TIME_S}",
        avg.completion_time_s
    );
    assert!(
        within(avg.collision_rate, PAPER_COLLISION),
        "P_c {} vs {PAPER_COLLISION}",
        avg.collision_rate
    );
    assert!(
        within(avg.success_rate, PAPER_SUCCESS),
        "P_s {} vs {PAPER_SUCCESS}",
        avg.success_rate
    );
    // … and ±300 µm starts take them longer than starts at the cell top's height
    let mean_at = |idx: &[usize]| {
        let v: Vec<f64> = novices
            .iter()
            .flat_map(|(_, t)| {
                idx.iter()
                    .flat_map(move |&k| t[k * 5..(k + 1) * 5].iter().map(|m| m.completion_time_s))
            })
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    let (at_top, far) = (mean_at(&[0]), mean_at(&[3, 4]));
    assert!(
        far > at_top,
        "±300 µm {far} s not longer than 0 µm {at_top} s"
    );
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn expert_block() -> String {
    let all =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/operators.toml")).unwrap();
    let start = all.find("[[operator]]").unwrap();
    let end = all[start + 1..].find("[[operator]]").unwrap() + start + 1;
    all[start..end].to_owned()
}

fn assert_names(e: EnvError, file: &str, field: &str) {
    let msg = e.to_string();
    assert!(
        msg.contains(file) && msg.contains(field),
        "{msg} does not name {file} and {field}"
    );
}

#[test]
fn bad_operator_files_are_refused_naming_file_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let block = expert_block();
    let unknown = write(
        tmp.path(),
        "unknown.toml",
        &format!("{block}\nfavourite_colour = 3\n"),
    );
    assert_names(
        load_operators(&unknown).unwrap_err(),
        "unknown.toml",
        "favourite_colour",
    );
    let missing: String = block
        .lines()
        .filter(|l| !l.starts_with("press_depth_um"))
        .map(|l| format!("{l}\n"))
        .collect();
    let missing = write(tmp.path(), "missing.toml", &missing);
    assert_names(
        load_operators(&missing).unwrap_err(),
        "missing.toml",
        "press_depth_um",
    );
    let nan = write(
        tmp.path(),
        "nan.toml",
        &block.replace("lift_um = 15.0", "lift_um = nan"),
    );
    assert_names(
        load_operators(&nan).unwrap_err(),
        "nan.toml",
        "operator[expert].lift_um",
    );
    let inf = write(
        tmp.path(),
        "inf.toml",
        &block.replace("tremor_rms_mm = 0.03", "tremor_rms_mm = inf"),
    );
    assert_names(
        load_operators(&inf).unwrap_err(),
        "inf.toml",
        "operator[expert].tremor_rms_mm",
    );
}

#[test]
fn bad_task_files_are_refused_naming_file_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let block = expert_block().replace("[[operator]]", "[operator]");
    let good = format!("device = \"joystick\"\ninitial_height_um = 150.0\nseed = 3\n{block}");
    let ok = write(tmp.path(), "task.toml", &good);
    assert_eq!(TaskSpec::load(&ok).unwrap().initial_height_um, 150.0);
    let unknown = write(
        tmp.path(),
        "task_unknown.toml",
        &format!("start_height = 1.0\n{good}"),
    );
    assert_names(
        TaskSpec::load(&unknown).unwrap_err(),
        "task_unknown.toml",
        "start_height",
    );
    let missing = write(
        tmp.path(),
        "task_missing.toml",
        &good.replace("seed = 3\n", ""),
    );
    assert_names(
        TaskSpec::load(&missing).unwrap_err(),
        "task_missing.toml",
        "seed",
    );
    let nan = write(
        tmp.path(),
        "task_nan.toml",
        &good.replace("initial_height_um = 150.0", "initial_height_um = nan"),
    );
    assert_names(
        TaskSpec::load(&nan).unwrap_err(),
        "task_nan.toml",
        "initial_height_um",
    );
    let env = write(
        tmp.path(),
        "task_env.toml",
        &format!("{good}\n[env.tracker]\nnoise_xy_um = -inf\n"),
    );
    assert_names(
        TaskSpec::load(&env).unwrap_err(),
        "task_env.toml",
        "tracker.noise_xy_um",
    );
}

#[test]
fn batch_is_identical_for_one_and_two_threads_and_across_runs() {
    let ops: Vec<_> = default_operators()
        .into_iter()
        .filter(|p| ["expert", "B", "F"].contains(&p.name.as_str()))
        .collect();
    let specs: Vec<TaskSpec> = protocol_specs(&ops, DeviceKind::Joystick, 1, 77)
        .into_iter()
        .map(|s| TaskSpec {
            time_limit_s: 30.0,
            ..s
        })
        .collect();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| run_batch_unassisted(&specs))
            .into_iter()
            .map(|r| {
                let o = r.unwrap();
                (serde_json::to_string(&o.metrics).unwrap(), o.samples)
            })
            .collect::<Vec<_>>()
    };
    let one = run(1);
    let two = run(2);
    assert_eq!(one, two);
    assert_eq!(one, run(2));
}

#[test]
fn expert_demo_starts_in_the_working_region_and_follows_the_schema() {
    // below the cell top's height: the tip starts beside the cell, outside it
    let demo = record_expert_demo(
        9,
        &DemoOptions {
            initial_height_um: -20.0,
            ..DemoOptions::default()
        },
    )
    .unwrap();
    let first = &demo.samples[0];
    let r = microassist_sim::SimConfig::default().radius_um();
    assert!((first.pipette_um.z - (r - 20.0)).abs() < 1e-9);
    assert!((first.pipette_um.x - (r + microassist_envs::DEMO_START_CLEARANCE_UM)).abs() < 1e-9);
    assert!(
        first.pipette_um.norm() > r + 20.0,
        "starts clear of the cell"
    );
    assert!(demo.metrics.completed);
    let first_contact = demo.samples.iter().find_map(|s| {
        s.contact
            .filter(|c| *c != microassist_policies::schema::ContactLabel::None)
    });
    assert_eq!(
        first_contact,
        Some(microassist_policies::schema::ContactLabel::Belly),
        "the expert's first contact is the belly on the cell top"
    );
    for w in demo.samples.windows(2) {
        assert!((w[1].t_s - w[0].t_s - 0.04).abs() < 1e-9, "25 Hz samples");
    }
    assert!(
        demo.samples
            .iter()
            .all(|s| s.phase.is_some() && s.contact.is_some())
    );
    let bad = record_expert_demo(
        9,
        &DemoOptions {
            initial_height_um: 40.0,
            ..DemoOptions::default()
        },
    );
    assert!(bad.is_err());
}

/// A demonstration over the cell centre starts where a task from that height does (x–y at the
/// centre, any height: beside the cell's ±30 µm band does not apply), and a start height read
/// from the cell centre is D/2 lower relative to the top.
#[test]
fn a_demo_over_the_centre_starts_like_a_task_and_readings_convert() {
    use microassist_envs::{DemoSite, StartReading};
    let over = DemoOptions {
        initial_height_um: 150.0,
        site: DemoSite::OverCentre,
        ..DemoOptions::default()
    };
    let demo = record_expert_demo(9, &over).unwrap();
    let r = microassist_sim::SimConfig::default().radius_um();
    let first = demo.samples[0].pipette_um;
    assert!(first.x.abs() < 1e-9 && first.y.abs() < 1e-9, "{first:?}");
    assert!((first.z - (r + 150.0)).abs() < 1e-9, "{first:?}");
    let beside_only = DemoOptions {
        initial_height_um: 150.0,
        ..DemoOptions::default()
    };
    assert!(record_expert_demo(9, &beside_only).is_err());
    let nan = DemoOptions {
        initial_height_um: f64::NAN,
        site: DemoSite::OverCentre,
        ..DemoOptions::default()
    };
    assert!(record_expert_demo(9, &nan).is_err());
    assert_eq!(
        StartReading::CellTop.height_above_top_um(-150.0, 130.0),
        -150.0
    );
    assert_eq!(
        StartReading::CellCentre.height_above_top_um(-150.0, 130.0),
        -215.0
    );
    assert_eq!(
        StartReading::CellCentre.height_above_top_um(0.0, 130.0),
        -65.0
    );
    assert_eq!(
        (
            StartReading::CellTop.name(),
            StartReading::CellCentre.name()
        ),
        ("cell_top", "cell_centre")
    );
}

#[test]
fn same_seed_same_episode_different_seed_different_episode() {
    let a = run_task(
        &spec("D", DeviceKind::Joystick, 300.0, 5),
        None,
        Detail::Samples,
    )
    .unwrap();
    let b = run_task(
        &spec("D", DeviceKind::Joystick, 300.0, 5),
        None,
        Detail::Samples,
    )
    .unwrap();
    let c = run_task(
        &spec("D", DeviceKind::Joystick, 300.0, 6),
        None,
        Detail::Samples,
    )
    .unwrap();
    assert_eq!(a.samples, b.samples);
    assert_eq!(a.metrics, b.metrics);
    assert_ne!(a.samples, c.samples);
}

/// Recording a task keeps the world's report of every tick without changing the task.
#[test]
fn a_recorded_task_is_the_same_task_with_its_scene_kept() {
    let s = TaskSpec {
        time_limit_s: 20.0,
        ..spec("C", DeviceKind::Joystick, -150.0, 4)
    };
    let plain = run_task(&s, None, Detail::Samples).unwrap();
    let rec = run_task(&s, None, Detail::Scene).unwrap();
    assert_eq!(plain.samples, rec.samples);
    assert_eq!(plain.metrics, rec.metrics);
    assert!(plain.scene.is_empty());
    assert_eq!(rec.scene.len(), rec.samples.len());
    for (frame, sample) in rec.scene.iter().zip(&rec.samples) {
        assert_eq!(frame.t_s, sample.t_s);
        assert_eq!(frame.tip_um, sample.pipette_um, "encoders are exact");
    }
    assert!(
        rec.ideal_points_um.is_empty(),
        "condition (a) has no ideal points"
    );
}

/// Golden digest of one episode (rapier's snapshot-test style): any change to the operator
/// model, the sensors, the devices or the simulator that alters this episode changes it. Update
/// it deliberately (and re-check the calibration) when such a change is intended.
#[test]
fn golden_digest_of_operator_b_from_150_um_seed_3() {
    use sha2::{Digest, Sha256};
    let out = run_task(
        &spec("B", DeviceKind::Joystick, 150.0, 3),
        None,
        Detail::Samples,
    )
    .unwrap();
    let mut h = Sha256::new();
    for s in &out.samples {
        for v in [
            s.t_s,
            s.cell_top_um.x,
            s.cell_top_um.y,
            s.cell_top_um.z,
            s.pipette_um.x,
            s.pipette_um.y,
            s.pipette_um.z,
        ] {
            h.update(v.to_le_bytes());
        }
    }
    let hex: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(hex, GOLDEN, "episode digest changed");
}

/// Last changed with the operator model's cue-driven strategy (starts clear of the cell, the
/// first look before the first move, the 16 µm retract clearance) and the recalibrated
/// decision times, on the sim's contact laws of the same tree.
const GOLDEN: &str = "9b1682ecdf4b8ae9f83f6d790e80e5f9add9e6fc9e6e0a8e598e74a96d3805da";

/// A controller that always shows and pushes the same thing, whatever it is called.
struct Fixed {
    name: &'static str,
}

impl microassist_policies::Controller for Fixed {
    fn name(&self) -> &'static str {
        self.name
    }
    fn reset(&mut self, _first: &microassist_policies::ControllerInput) {}
    fn step(
        &mut self,
        input: &microassist_policies::ControllerInput,
    ) -> microassist_policies::ControllerOutput {
        let a = microassist_envs::Vec3::new(-8.0, 4.0, -10.0);
        microassist_policies::ControllerOutput {
            assistance_um: a,
            assistance_position_um: input.pipette_um + a,
            force_n: a * 0.08,
            colour: Some(microassist_policies::ColourBand::Orange),
            ..microassist_policies::ControllerOutput::idle(
                input.pipette_um,
                microassist_policies::Faults::NONE,
            )
        }
    }
}

/// The operator sees cues, not conditions: the same profile, device and cues give the same
/// actions whatever the assistance is called.
#[test]
fn no_operator_code_branches_on_the_condition() {
    let s = TaskSpec {
        time_limit_s: 25.0,
        ..spec("C", DeviceKind::Haptic, 150.0, 8)
    };
    let runs: Vec<_> = ["b", "c", "gmm_only", "a"]
        .into_iter()
        .map(|name| {
            let mut c = Fixed { name };
            run_task(&s, Some(&mut c), Detail::Samples).unwrap()
        })
        .collect();
    for r in &runs[1..] {
        assert_eq!(r.samples, runs[0].samples);
        assert_eq!(r.metrics, runs[0].metrics);
    }
    // … and the cues do act: without them the same person does something else
    let bare = run_task(&s, None, Detail::Samples).unwrap();
    assert_ne!(bare.samples, runs[0].samples);
}

/// A controller that pushes the hand straight up with 0.8 N and shows nothing.
struct PushUp;

impl microassist_policies::Controller for PushUp {
    fn name(&self) -> &'static str {
        "push_up"
    }
    fn reset(&mut self, _first: &microassist_policies::ControllerInput) {}
    fn step(
        &mut self,
        input: &microassist_policies::ControllerInput,
    ) -> microassist_policies::ControllerOutput {
        microassist_policies::ControllerOutput {
            force_n: microassist_envs::Vec3::new(0.0, 0.0, 0.8),
            ..microassist_policies::ControllerOutput::idle(
                input.pipette_um,
                microassist_policies::Faults::NONE,
            )
        }
    }
}

/// Novice B (and others) under the cell (−150 µm) with a force pushing the hand up toward it:
/// the force pushes the hand into the cell before anyone could react (the hand's mechanics, within
/// the reaction time), but the person holds against it while they look and decide, brings the
/// hand back before the +x retract, and the retract does not touch the cell (old behaviour: they
/// let the force lead before they had a plan, drifted up into the cell's underside and dragged
/// the needle across it on the retract).
#[test]
fn a_force_toward_the_cell_does_not_carry_the_needle_into_it_before_the_first_plan() {
    use microassist_policies::schema::ContactLabel;
    for name in ["B", "A", "E", "expert"] {
        for seed in [1, 2, 3] {
            let s = TaskSpec {
                time_limit_s: 15.0,
                ..spec(name, DeviceKind::Haptic, -150.0, seed)
            };
            let out = run_task(&s, Some(&mut PushUp), Detail::Samples).unwrap();
            let in_phase = |p: &str| -> Vec<_> {
                out.samples
                    .iter()
                    .filter(|x| x.phase.as_deref() == Some(p))
                    .collect()
            };
            let (start, retract) = (in_phase("start"), in_phase("retract"));
            assert!(start.len() > 5 && retract.len() > 5, "{name} seed {seed}");
            for x in start.last().into_iter().chain(&retract) {
                assert_eq!(
                    x.contact,
                    Some(ContactLabel::None),
                    "{name} seed {seed} at {} s ({:?})",
                    x.t_s,
                    x.phase
                );
            }
        }
    }
}

/// On the haptic device the pipette is carried by the rig's manipulator: it never moves faster
/// than the manipulator's top speed, whoever holds the stylus and whatever force acts on it (old
/// behaviour: position control had no speed limit, Fitts' law alone set the movement time).
#[test]
fn the_pipette_under_the_haptic_device_never_exceeds_the_manipulator_top_speed() {
    use microassist_envs::devices::MANIPULATOR_TOP_SPEED_UM_S;
    let mut fastest: f64 = 0.0;
    for name in ["expert", "E"] {
        for h in [300.0, -300.0, 150.0] {
            let s = spec(name, DeviceKind::Haptic, h, 11);
            for assisted in [false, true] {
                let mut c = Fixed { name: "c" };
                let out = if assisted {
                    run_task(&s, Some(&mut c), Detail::Samples).unwrap()
                } else {
                    run_task(&s, None, Detail::Samples).unwrap()
                };
                for w in out.samples.windows(2) {
                    let dt = w[1].t_s - w[0].t_s;
                    let v = (w[1].pipette_um - w[0].pipette_um).norm() / dt;
                    fastest = fastest.max(v);
                    assert!(
                        v <= MANIPULATOR_TOP_SPEED_UM_S * (1.0 + 1e-9),
                        "{name} from {h} µm: {v} µm/s at {} s",
                        w[1].t_s
                    );
                }
            }
        }
    }
    // the limit binds: the expert moves at the manipulator's top speed on a long move
    assert!(fastest > 0.9 * MANIPULATOR_TOP_SPEED_UM_S, "{fastest}");
}

/// Every start is outside the cell with the stated clearance: the paper's heights, and 0 µm with
/// the tip level with the cell top, not in it — for cells across the porcine size range.
#[test]
fn every_start_is_outside_the_cell_with_its_clearance() {
    use microassist_envs::episode::{START_CLEARANCE_UM, needle_gap_um, start_tip_um};
    use microassist_sim::{SceneInit, SimConfig, World};
    for diameter in [110.0, 134.59, 150.0, 170.0] {
        let sim = SimConfig {
            cell_diameter_um: diameter,
            ..SimConfig::default()
        };
        for h in START_HEIGHTS_UM {
            let tip = start_tip_um(&sim, h, [0.0, 0.0]);
            let gap = needle_gap_um(&sim, &tip);
            assert!(
                gap >= START_CLEARANCE_UM - 1e-6,
                "Ø {diameter}, {h} µm: gap {gap}"
            );
            let world = World::new(
                sim.clone(),
                &SceneInit {
                    polar_body_angle_deg: 60.0,
                    tip_um: tip,
                },
            )
            .unwrap();
            assert!(world.report().contacts.is_empty(), "Ø {diameter}, {h} µm");
            if h == 0.0 {
                // level with the top: exactly the clearance, and the sim agrees on the geometry —
                // 1.5 µm lower and the needle touches
                assert!((gap - START_CLEARANCE_UM).abs() < 1e-6, "{gap}");
                let lower = tip - microassist_envs::Vec3::new(0.0, 0.0, START_CLEARANCE_UM + 0.5);
                let touching = World::new(
                    sim.clone(),
                    &SceneInit {
                        polar_body_angle_deg: 60.0,
                        tip_um: lower,
                    },
                )
                .unwrap();
                assert!(!touching.report().contacts.is_empty(), "Ø {diameter}");
            }
        }
    }
}
