//! `cargo bench -p microassist-sim`: control ticks per second and real-time factor of a scripted
//! scene (belly strokes and tip pokes) for both oocyte models. Prints, never asserts.

#![allow(missing_docs)] // criterion_main! generates an undocumented `main`

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use microassist_sim::{Command, OocyteModel, SceneInit, SimConfig, SimError, Vec3, World};

/// A scripted scene: a belly stroke then a tip poke, repeated to fill `seconds` of scene time;
/// contact during most of it (the expensive case).
fn scene(config: &SimConfig) -> (Vec3, Vec<Vec3>) {
    let stroke = common::belly_stroke(config, 50.0, 5.0, 1.0, 0.0);
    let (poke_start, poke) = common::tip_poke(config, 20.0);
    let start = common::belly_start(config, 50.0, 5.0, 0.0);
    let mut targets = stroke.clone();
    // Travel from the end of the stroke to the poke start, poke, travel back.
    let travel = |from: Vec3, to: Vec3, out: &mut Vec<Vec3>| {
        for i in 1..=10 {
            out.push(from + (to - from) * (f64::from(i) / 10.0));
        }
    };
    let end = *targets.last().unwrap_or(&start);
    travel(end, poke_start, &mut targets);
    targets.extend(poke.iter().copied());
    travel(poke_start, start, &mut targets);
    (start, targets)
}

/// Runs the scene; returns the final roll and the soft model's rapier steps (0 for the rigid).
fn run_scene(config: &SimConfig, start: Vec3, targets: &[Vec3]) -> Result<(f64, u64), SimError> {
    let mut world = World::new(
        config.clone(),
        &SceneInit {
            polar_body_angle_deg: 90.0,
            tip_um: start,
        },
    )?;
    let holding_um = world.report().holding_um;
    for &tip_um in targets {
        world.step(&Command { tip_um, holding_um })?;
    }
    Ok((
        world.report().roll_x_rad,
        world.soft_mesh_steps().unwrap_or(0),
    ))
}

/// This thread's CPU time so far, s (Linux: `/proc/thread-self/schedstat`, run time in ns), so
/// that the real-time factor can be given per CPU-second as well as per wall second: the
/// machine's cores are shared, and wall time counts the time other processes had the core.
fn thread_cpu_s() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = stat.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}

fn summary(model: OocyteModel) {
    let config = SimConfig {
        model,
        ..SimConfig::default()
    };
    let (start, targets) = scene(&config);
    let mesh_steps = match run_scene(&config, start, &targets) {
        Ok((_, n)) => n,
        Err(e) => {
            println!("{:<6} unavailable: {e}", model.name());
            return;
        }
    };
    // Enough repetitions for ≈ 60 s of scene time for the rigid model and ≈ 20 s for the soft
    // model (rapier's 162-particle soft body).
    let scene_s = targets.len() as f64 / config.control_hz;
    let reps = match model {
        OocyteModel::Rigid => (60.0 / scene_s).ceil() as usize,
        OocyteModel::Soft => (20.0 / scene_s).ceil() as usize,
    };
    let (t0, cpu0) = (Instant::now(), thread_cpu_s());
    for _ in 0..reps {
        black_box(run_scene(&config, start, &targets).ok());
    }
    let wall = t0.elapsed().as_secs_f64();
    let per_cpu = match (cpu0, thread_cpu_s()) {
        (Some(a), Some(b)) if b > a => format!("{:.1}×", scene_s * reps as f64 / (b - a)),
        _ => "n/a".to_string(),
    };
    let ticks = (reps * targets.len()) as f64;
    println!(
        "{:<6} {} substeps/tick, {:.2} rapier steps/tick: {:.0} control ticks/s, {:.2} µs/tick \
         ({:.2} µs/physics step), real-time factor {:.1}× per wall second, {per_cpu} per CPU \
         second ({:.1} s of scene in {:.3} s wall)",
        model.name(),
        config.substeps,
        mesh_steps as f64 / targets.len() as f64,
        ticks / wall,
        1e6 * wall / ticks,
        1e6 * wall / (ticks * f64::from(config.substeps)),
        scene_s * reps as f64 / wall,
        scene_s * reps as f64,
        wall
    );
}

fn bench(c: &mut Criterion) {
    println!("== microassist-sim: control ticks per second and real-time factor ==");
    summary(OocyteModel::Rigid);
    summary(OocyteModel::Soft);
    for model in [OocyteModel::Rigid, OocyteModel::Soft] {
        let config = SimConfig {
            model,
            ..SimConfig::default()
        };
        let (start, targets) = scene(&config);
        c.bench_function(
            &format!("{} scripted scene (stroke + poke)", model.name()),
            |b| b.iter(|| black_box(run_scene(&config, start, &targets).ok())),
        );
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
