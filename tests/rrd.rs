//! Rerun recordings: a short seeded episode under condition (c) is recorded, saved, decoded again
//! with rerun's own decoder, and what was logged is listed and checked (entities, their
//! archetypes, one time point per tick); the CLI refuses `--rrd` on an existing file.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test code

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

use microassist::recording::{Recording, RecordingError, TIMELINE};
use microassist_envs::{
    Condition, Detail, DeviceKind, TaskOutcome, TaskSpec, default_operators, find_operator,
    run_task,
};
use microassist_policies::{AssistParams, synthetic_models};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};

/// What the decoder found under one entity path of the recording store.
#[derive(Debug, Default)]
struct Logged {
    /// Component identifiers, e.g. `Arrows3D:vectors`.
    components: BTreeSet<String>,
    /// Distinct times on [`TIMELINE`], ns.
    times: BTreeSet<i64>,
    /// Rows on the timeline.
    rows: usize,
    /// Static rows (no time: geometry, sizes, colours).
    static_rows: usize,
}

/// Decodes `path`: the recording store's entities, and how many blueprint messages there were.
fn decode(path: &Path) -> (BTreeMap<String, Logged>, usize) {
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut entities: BTreeMap<String, Logged> = BTreeMap::new();
    let mut blueprint_msgs = 0;
    for msg in DecoderApp::decode_eager(file).unwrap() {
        let LogMsg::ArrowMsg(store, arrow) = msg.unwrap() else {
            continue;
        };
        if store.kind() != rerun::StoreKind::Recording {
            blueprint_msgs += 1;
            continue;
        }
        let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
        let e = entities.entry(chunk.entity_path().to_string()).or_default();
        if chunk.is_static() {
            e.static_rows += chunk.num_rows();
        } else {
            e.rows += chunk.num_rows();
        }
        for c in chunk.components_identifiers() {
            e.components.insert(c.to_string());
        }
        if let Some(col) = chunk.timelines().get(&TIMELINE.into()) {
            e.times.extend(col.times_raw().iter().copied());
        }
    }
    (entities, blueprint_msgs)
}

fn listing(entities: &BTreeMap<String, Logged>) -> String {
    entities
        .iter()
        .map(|(path, e)| {
            format!(
                "{path:<40} {:>4} rows {:>4} times {:>2} static  {}",
                e.rows,
                e.times.len(),
                e.static_rows,
                e.components.iter().cloned().collect::<Vec<_>>().join(", ")
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Entities (relative to the task prefix) every condition-(c) recording must have, each with a
/// component that says it is the right archetype.
const EXPECTED: &[(&str, &str)] = &[
    ("info", "TextDocument:text"),
    ("scene", "ViewCoordinates:xyz"),
    ("scene/cell", "Transform3D:quaternion"),
    ("scene/cell/zona", "Ellipsoids3D:half_sizes"),
    ("scene/polar_body", "Points3D:positions"),
    ("scene/injection_pipette", "Transform3D:translation"),
    ("scene/injection_pipette/glass", "Mesh3D:vertex_positions"),
    ("scene/holding_pipette", "Transform3D:translation"),
    ("scene/holding_pipette/glass", "Mesh3D:vertex_positions"),
    ("scene/tip_path", "LineStrips3D:strips"),
    ("scene/ideal_points", "Points3D:positions"),
    ("scene/ideal_points/d2", "Ellipsoids3D:half_sizes"),
    ("scene/assistance/arrow", "Arrows3D:vectors"),
    ("scene/assistance/position", "Points3D:positions"),
    ("timeline/alpha", "Scalars:scalars"),
    ("timeline/d_um", "Scalars:scalars"),
    ("timeline/force_n", "Scalars:scalars"),
    ("timeline/assistance_um", "Scalars:scalars"),
    ("timeline/roll_x_deg", "Scalars:scalars"),
    ("timeline/contact", "Scalars:scalars"),
    ("timeline/contact_force_n", "Scalars:scalars"),
    ("events", "TextLog:text"),
];

/// The expected entities that are missing (or lack their component) under `prefix`.
fn missing(entities: &BTreeMap<String, Logged>, prefix: &str) -> Vec<String> {
    EXPECTED
        .iter()
        .filter(|(path, component)| {
            entities
                .get(&format!("/{prefix}/{path}"))
                .is_none_or(|e| !e.components.contains(*component))
        })
        .map(|(path, component)| format!("{path} ({component})"))
        .collect()
}

fn short_task(condition: Condition) -> (TaskSpec, TaskOutcome) {
    let op = find_operator(&default_operators(), "A").unwrap();
    // From the cell top's height the novice touches the cell within a few seconds.
    let spec = TaskSpec {
        time_limit_s: 6.0,
        ..TaskSpec::new(op, condition.device(), 0.0, 5)
    };
    let models = synthetic_models(3);
    let mut ctl = condition
        .controller(Some(&models), &AssistParams::default())
        .unwrap();
    let out = run_task(&spec, ctl.as_deref_mut().map(|c| c as _), Detail::Scene).unwrap();
    (spec, out)
}

fn ns(t_s: f64) -> i64 {
    (t_s * 1e9).round() as i64
}

#[test]
fn a_recorded_episode_decodes_to_the_scene_the_display_and_the_timelines() {
    let (spec, out) = short_task(Condition::C);
    let ticks = out.scene.len();
    assert_eq!(ticks, 151, "t = 0 plus 6 s at 25 Hz");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode.rrd");
    let mut rec = Recording::new("rrd test").unwrap();
    let done = rec
        .record_task("episode", &spec, &out, &AssistParams::default())
        .unwrap();
    assert_eq!(done.ticks, ticks);
    assert_eq!(done.controller_steps, out.outputs.len());
    let bytes = rec.save(&path).unwrap();
    assert_eq!(bytes, std::fs::metadata(&path).unwrap().len());

    let (entities, blueprint_msgs) = decode(&path);
    println!(
        "{} bytes, {ticks} ticks, {} controller steps, {} events\n{}",
        bytes,
        out.outputs.len(),
        done.events,
        listing(&entities)
    );
    assert!(blueprint_msgs > 0, "the viewer layout is in the file");
    let gaps = missing(&entities, "episode");
    assert!(gaps.is_empty(), "not logged: {gaps:?}");

    // One time point per tick for the per-tick scene, at exactly the ticks' times.
    let tick_times: BTreeSet<i64> = out.scene.iter().map(|r| ns(r.t_s)).collect();
    assert_eq!(tick_times.len(), ticks);
    for path in [
        "scene/cell",
        "scene/polar_body",
        "scene/injection_pipette",
        "scene/holding_pipette",
        "timeline/roll_x_deg",
        "timeline/contact",
    ] {
        let e = &entities[&format!("/episode/{path}")];
        assert_eq!(e.times, tick_times, "{path}");
        assert_eq!(e.rows, ticks, "{path}");
    }
    // The display: one arrow, P_A and α per controller step (the step at each tick but the last).
    assert_eq!(out.outputs.len(), ticks - 1);
    let step_times: BTreeSet<i64> = out.scene[..ticks - 1].iter().map(|r| ns(r.t_s)).collect();
    for path in [
        "scene/assistance/arrow",
        "scene/assistance/position",
        "timeline/alpha",
        "timeline/d_um",
        "timeline/force_n",
    ] {
        let e = &entities[&format!("/episode/{path}")];
        assert_eq!(e.times, step_times, "{path}");
        assert_eq!(e.rows, ticks - 1, "{path}");
    }
    // The ideal points are logged when they or the nearest change, never more than per step.
    let ideal = &entities["/episode/scene/ideal_points"];
    assert!(ideal.rows >= 1 && ideal.rows < ticks);
    // Static geometry is static.
    for path in [
        "scene/cell/zona",
        "scene/injection_pipette/glass",
        "scene/tip_path",
        "info",
    ] {
        let e = &entities[&format!("/episode/{path}")];
        assert!(e.static_rows == 1 && e.rows == 0, "{path}");
    }
    // Contacts: the points appear exactly at the ticks with a contact.
    let contact_ticks: BTreeSet<i64> = out
        .scene
        .iter()
        .filter(|r| !r.contacts.is_empty())
        .map(|r| ns(r.t_s))
        .collect();
    assert!(
        !contact_ticks.is_empty(),
        "the seeded episode touches the cell"
    );
    let contacts = &entities["/episode/scene/contacts"];
    assert!(contact_ticks.is_subset(&contacts.times));
    assert!(contacts.components.contains("Points3D:positions"));
    // Events: at least a contact onset and the end of the task.
    assert!(entities["/episode/events"].rows >= 2);
}

#[test]
fn an_unassisted_episode_has_no_display_and_the_check_says_so() {
    let (spec, out) = short_task(Condition::A);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.rrd");
    let mut rec = Recording::new("rrd test (a)").unwrap();
    rec.record_task("tasks/a_A_0um_seed5", &spec, &out, &AssistParams::default())
        .unwrap();
    rec.save(&path).unwrap();
    let (entities, _) = decode(&path);
    let gaps = missing(&entities, "tasks/a_A_0um_seed5");
    // Condition (a) shows nothing: the check above would fail on exactly the display entities.
    assert!(gaps.contains(&"scene/assistance/arrow (Arrows3D:vectors)".to_string()));
    assert!(gaps.contains(&"timeline/alpha (Scalars:scalars)".to_string()));
    assert!(gaps.contains(&"scene/ideal_points (Points3D:positions)".to_string()));
    assert!(
        !gaps.iter().any(|g| g.starts_with("scene/cell")),
        "{gaps:?}"
    );
}

/// A recording of a short (c) task under `tasks/c` and a (b) task under `tasks/b`, not saved yet;
/// the (b) and (c) tasks as run.
fn two_tasks() -> (Recording, (TaskSpec, TaskOutcome), (TaskSpec, TaskOutcome)) {
    let (spec_c, out_c) = short_task(Condition::C);
    let (spec_b, out_b) = short_task(Condition::B);
    let mut rec = Recording::new("two tasks").unwrap();
    let p = AssistParams::default();
    rec.record_task("tasks/c", &spec_c, &out_c, &p).unwrap();
    rec.record_task("tasks/b", &spec_b, &out_b, &p).unwrap();
    (rec, (spec_b, out_b), (spec_c, out_c))
}

#[test]
fn several_tasks_live_under_their_own_prefixes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.rrd");
    let (mut rec, (spec_b, out_b), _) = two_tasks();
    // The same prefix twice is refused.
    assert!(matches!(
        rec.record_task("tasks/b", &spec_b, &out_b, &AssistParams::default()),
        Err(RecordingError::BadTask { .. })
    ));
    rec.save(&path).unwrap();
    let (entities, _) = decode(&path);
    assert!(missing(&entities, "tasks/c").is_empty());
    // (b) has an arrow and a force but no α, d or ideal points.
    assert!(entities.contains_key("/tasks/b/scene/assistance/arrow"));
    assert!(entities.contains_key("/tasks/b/timeline/force_n"));
    assert!(!entities.contains_key("/tasks/b/timeline/alpha"));
    assert!(!entities.contains_key("/tasks/b/scene/ideal_points"));
}

/// The blueprint's 3D views: (space origin, camera eye, camera target), in the file's order.
fn scene_views(path: &Path) -> Vec<(String, [f32; 3], [f32; 3])> {
    use rerun::external::re_sdk_types::ComponentIdentifier;
    use rerun::external::re_sdk_types::blueprint::components::ViewClass;
    use rerun::external::re_sdk_types::components::Position3D;
    let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
    let mut origins: BTreeMap<String, String> = BTreeMap::new();
    let mut eyes: BTreeMap<String, ([f32; 3], [f32; 3])> = BTreeMap::new();
    let ident = |s: &'static str| ComponentIdentifier::from(s);
    for msg in DecoderApp::decode_eager(file).unwrap() {
        let LogMsg::ArrowMsg(store, arrow) = msg.unwrap() else {
            continue;
        };
        if store.kind() != rerun::StoreKind::Blueprint {
            continue;
        }
        let chunk = Chunk::from_arrow_msg(&arrow).unwrap();
        let entity = chunk.entity_path().to_string();
        if let Some(view) = entity.strip_suffix("/EyeControls3D") {
            let first = |c: &'static str| -> [f32; 3] {
                let p: Vec<Position3D> = chunk
                    .iter_component::<Position3D>(ident(c))
                    .flat_map(|b| b.to_vec())
                    .collect();
                assert_eq!(p.len(), 1, "{entity} {c}");
                [p[0].x(), p[0].y(), p[0].z()]
            };
            let eye = first("EyeControls3D:position");
            let target = first("EyeControls3D:look_target");
            eyes.insert(view.to_string(), (eye, target));
        } else if entity.starts_with("/view/") && !entity.ends_with("/ViewContents") {
            let class: Vec<ViewClass> = chunk
                .iter_component::<ViewClass>(ident("ViewBlueprint:class_identifier"))
                .flat_map(|b| b.to_vec())
                .collect();
            if class.first().is_some_and(|c| c.0.as_str() == "3D") {
                let origin: Vec<rerun::external::re_sdk_types::blueprint::components::ViewOrigin> =
                    chunk
                        .iter_component(ident("ViewBlueprint:space_origin"))
                        .flat_map(|b| b.to_vec())
                        .collect();
                origins.insert(entity, origin[0].to_string());
            }
        }
    }
    origins
        .into_iter()
        .map(|(view, origin)| {
            let (eye, target) = eyes.get(&view).copied().unwrap_or_else(|| {
                panic!("3D view {view} ({origin}) has no camera");
            });
            (origin, eye, target)
        })
        .collect()
}

#[test]
fn each_scene_view_is_framed_on_its_cell() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two.rrd");
    let (rec, (_, out_b), (spec_c, out_c)) = two_tasks();
    rec.save(&path).unwrap();
    let mut views = scene_views(&path);
    views.sort_by(|a, b| a.0.cmp(&b.0));
    let origins: Vec<&str> = views.iter().map(|v| v.0.as_str()).collect();
    assert_eq!(origins, ["/tasks/b/scene", "/tasks/c/scene"]);
    let r = spec_c.sim.radius_um() as f32;
    for ((_, eye, target), out) in views.iter().zip([&out_b, &out_c]) {
        // Looks at the cell's centre at the start, from a few radii away: the cell fills a good
        // part of the view instead of the ~1 mm of pipette glass around it.
        let c = out.scene[0].cell_centre_um;
        let c = [c.x as f32, c.y as f32, c.z as f32];
        assert_eq!(*target, c);
        let dist = (0..3).map(|k| (eye[k] - c[k]).powi(2)).sum::<f32>().sqrt();
        assert!(
            (3.0 * r..10.0 * r).contains(&dist),
            "{dist} µm for a {r} µm cell"
        );
        assert!(eye[2] - c[2] > 0.5 * dist, "from the objective's side (+Z)");
    }
}

#[test]
fn an_outcome_without_a_scene_and_an_existing_file_are_refused() {
    let op = find_operator(&default_operators(), "A").unwrap();
    let spec = TaskSpec {
        time_limit_s: 1.0,
        ..TaskSpec::new(op, DeviceKind::Joystick, 150.0, 1)
    };
    let plain = run_task(&spec, None, Detail::Samples).unwrap();
    let mut rec = Recording::new("refusals").unwrap();
    let err = rec
        .record_task("episode", &spec, &plain, &AssistParams::default())
        .unwrap_err();
    assert!(err.to_string().contains("Detail::Scene"), "{err}");
    assert!(
        rec.record_task("bad prefix", &spec, &plain, &AssistParams::default())
            .is_err()
    );

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("taken.rrd");
    std::fs::write(&path, b"someone's data").unwrap();
    let err = rec.save(&path).unwrap_err();
    assert!(matches!(err, RecordingError::Exists { .. }), "{err}");
    assert_eq!(std::fs::read(&path).unwrap(), b"someone's data");
}

#[test]
fn the_cli_refuses_rrd_on_an_existing_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("taken.rrd");
    std::fs::write(&path, b"keep me").unwrap();
    let run = Command::new(env!("CARGO_BIN_EXE_microassist"))
        .args([
            "episode",
            "--operator",
            "A",
            "--initial-height-um",
            "150",
            "--time-limit-s",
            "1",
            "--rrd",
        ])
        .arg(&path)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "{stderr}");
    assert!(stderr.contains("exists"), "{stderr}");
    assert_eq!(std::fs::read(&path).unwrap(), b"keep me");

    // bench refuses before running anything (the output folder stays absent).
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/ci-regression.toml");
    let out = dir.path().join("report");
    let run = Command::new(env!("CARGO_BIN_EXE_microassist"))
        .args(["bench", "--quiet", "--models", "synthetic", "--scenario"])
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .arg("--rrd")
        .arg(&path)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "{stderr}");
    assert!(stderr.contains("exists"), "{stderr}");
    assert!(!out.exists());
    assert_eq!(std::fs::read(&path).unwrap(), b"keep me");
}

#[test]
fn the_cli_records_an_episode() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode.rrd");
    let run = Command::new(env!("CARGO_BIN_EXE_microassist"))
        .args([
            "episode",
            "--operator",
            "A",
            "--initial-height-um",
            "0",
            "--time-limit-s",
            "2",
            "--seed",
            "5",
            "--rrd",
        ])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let (entities, _) = decode(&path);
    let cell = &entities["/episode/scene/cell"];
    assert_eq!(cell.times.len(), 51, "t = 0 plus 2 s at 25 Hz");
}

/// One operator, conditions (a) and (c) with synthetic models, one start height, 6 s.
const TINY: &str = r#"
name = "tiny-rrd"
seed = 4
conditions = ["a", "c"]
operators = ["A"]

[tasks]
initial_heights_um = [0.0]
height_selection = "each"
repetitions = 1
time_limit_s = 6.0

[cell]
diameter_mean_um = 134.59
diameter_sd_um = 0.0

[assistance]
d1_um = 60.0
d2_um = 30.0
beta = 0.5
f_max_n = 0.8
d3_um = 10.0

[models]
source = "synthetic"
"#;

fn bench(dir: &Path, out: &str, extra: &[&str]) -> std::process::Output {
    let scenario = dir.join("tiny.toml");
    std::fs::write(&scenario, TINY).unwrap();
    Command::new(env!("CARGO_BIN_EXE_microassist"))
        .args(["bench", "--quiet", "--scenario"])
        .arg(&scenario)
        .arg("--out")
        .arg(dir.join(out))
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn bench_records_the_traced_tasks_and_refuses_unknown_ones() {
    let dir = tempfile::tempdir().unwrap();
    let rrd = dir.path().join("bench.rrd");
    let run = bench(dir.path(), "r1", &["--rrd", rrd.to_str().unwrap()]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let (entities, _) = decode(&rrd);
    let prefixes: BTreeSet<String> = entities
        .keys()
        .filter_map(|k| k.strip_prefix("/tasks/"))
        .filter_map(|k| k.split('/').next())
        .map(str::to_string)
        .collect();
    // Fig. 10: the first operator's task in each condition, and the expert on the same start.
    assert_eq!(prefixes.len(), 3, "{prefixes:?}");
    assert!(prefixes.iter().any(|p| p.starts_with("a_A_0um_seed")));
    assert!(prefixes.iter().any(|p| p.starts_with("c_A_0um_seed")));
    assert!(prefixes.iter().any(|p| p.starts_with("a_expert_0um_seed")));
    let c = prefixes.iter().find(|p| p.starts_with("c_")).unwrap();
    assert!(missing(&entities, &format!("tasks/{c}")).is_empty());

    // An index beyond the plan is refused before anything is written.
    let rrd2 = dir.path().join("bench2.rrd");
    let run = bench(
        dir.path(),
        "r2",
        &["--rrd", rrd2.to_str().unwrap(), "--rrd-tasks", "1,9"],
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success());
    assert!(stderr.contains("task 9 does not exist"), "{stderr}");
    assert!(!rrd2.exists());
    assert!(!dir.path().join("r2").exists());
}

/// A soft-model task's recording has the zona's deformed mesh at every tick (replayed from the
/// scene's commands, checked tick by tick against it); a scene the replay does not reproduce is
/// refused; a rigid task's recording has no mesh.
#[test]
fn a_soft_episode_records_the_deformed_zona_mesh() {
    let op = find_operator(&default_operators(), "A").unwrap();
    let mut spec = TaskSpec {
        time_limit_s: 15.0,
        ..TaskSpec::new(op, DeviceKind::Joystick, 0.0, 5)
    };
    spec.sim.model = microassist_sim::OocyteModel::Soft;
    let out = run_task(&spec, None, Detail::Scene).unwrap();
    assert!(
        out.scene.iter().any(|r| !r.contacts.is_empty()),
        "the task touches the cell"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("soft.rrd");
    let mut rec = Recording::new("rrd test (soft)").unwrap();
    rec.record_task("episode", &spec, &out, &AssistParams::default())
        .unwrap();
    rec.save(&path).unwrap();
    let (entities, _) = decode(&path);
    let mesh = &entities["/episode/scene/zona_mesh"];
    assert!(
        mesh.components.contains("Mesh3D:vertex_positions")
            && mesh.components.contains("Mesh3D:triangle_indices"),
        "{:?}",
        mesh.components
    );
    assert_eq!(mesh.static_rows, 1);
    assert_eq!(mesh.rows, out.scene.len() - 1);

    // A scene that is not this spec's outcome is refused, not drawn.
    let mut other = out.clone();
    if let Some(r) = other.scene.last_mut() {
        r.tip_um.z += 1.0;
    }
    let e = Recording::new("rrd test (soft, wrong scene)")
        .unwrap()
        .record_task("episode", &spec, &other, &AssistParams::default())
        .expect_err("a scene the replay does not reproduce");
    assert!(e.to_string().contains("soft mesh replay"), "{e}");

    let (spec, out) = short_task(Condition::A);
    let mut rec = Recording::new("rrd test (rigid)").unwrap();
    rec.record_task("episode", &spec, &out, &AssistParams::default())
        .unwrap();
    let rigid = dir.path().join("rigid.rrd");
    rec.save(&rigid).unwrap();
    assert!(!decode(&rigid).0.contains_key("/episode/scene/zona_mesh"));
}
