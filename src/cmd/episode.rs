//! `microassist episode`: run one task and print its metrics.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;
use microassist::recording::{Recording, refuse_existing};
use microassist_envs::{
    Condition, Detail, DeviceKind, TaskSpec, default_operators, find_operator, load_operators,
    run_task,
};
use microassist_policies::{AssistParams, ModelSet};

use super::sim::ModelArg;

/// Arguments of `microassist episode`.
#[derive(Args, Debug)]
pub struct EpisodeArgs {
    /// Operator profile: `expert` or `A`–`F` (or a name from --operators).
    #[arg(long)]
    pub operator: String,
    /// Condition: `a` (joystick, no assistance), `b`, `c` or `gmm_only` (need --models).
    #[arg(long, value_enum, default_value_t = Condition::A)]
    pub condition: Condition,
    /// Initial tip height relative to the cell top, µm (the paper: 0, ±150, ±300).
    #[arg(long, allow_hyphen_values = true)]
    pub initial_height_um: f64,
    /// Seed naming the episode (polar-body start, noise, tremor).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Directory of trained models (gmm.json, lstm.json, lstm_absolute.json).
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Operator profiles file (default: the embedded envs/operators.toml).
    #[arg(long)]
    pub operators: Option<PathBuf>,
    /// Device override: `joystick` or `haptic` (default: the condition's device).
    #[arg(long, value_enum)]
    pub device: Option<DeviceKind>,
    /// Time limit, s.
    #[arg(long, default_value_t = 120.0)]
    pub time_limit_s: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Also write a rerun recording of the episode to FILE (must not exist): the 3D scene, the
    /// assistance display, timelines of α, ‖d‖, ‖F‖ and contact events, under `episode/`.
    /// View it with `pip install rerun-sdk==0.36.3` and `rerun FILE`.
    #[arg(long, value_name = "FILE")]
    pub rrd: Option<PathBuf>,
    /// Oocyte model (`soft`: rapier's soft body; its recording shows the deformed zona mesh).
    #[arg(long, value_enum, default_value = "rigid")]
    pub model: ModelArg,
}

/// Runs the command.
pub fn run(args: EpisodeArgs) -> anyhow::Result<()> {
    if let Some(path) = &args.rrd {
        refuse_existing(path)?;
    }
    let condition = args.condition;
    let profiles = match &args.operators {
        Some(p) => load_operators(p)?,
        None => default_operators(),
    };
    let operator = find_operator(&profiles, &args.operator)?;
    let device = args.device.unwrap_or(condition.device());
    let models = match (&args.models, condition.needs_models()) {
        (Some(dir), true) => Some(
            ModelSet::load(dir)
                .with_context(|| format!("loading models from {}", dir.display()))?,
        ),
        (None, true) => bail!("condition {condition} needs --models DIR (trained models)"),
        (_, false) => None,
    };
    let params = AssistParams::default();
    let mut controller = condition.controller(models.as_ref(), &params)?;
    let mut spec = TaskSpec {
        time_limit_s: args.time_limit_s,
        ..TaskSpec::new(operator, device, args.initial_height_um, args.seed)
    };
    spec.sim.model = args.model.into();
    spec.validate("<command line>")?;
    let detail = if args.rrd.is_some() {
        Detail::Scene
    } else {
        Detail::Samples
    };
    let out = run_task(&spec, controller.as_deref_mut().map(|c| c as _), detail)?;
    if let Some(path) = &args.rrd {
        let mut rec = Recording::new(&format!(
            "episode {} ({}) from {:+} µm, seed {}",
            args.operator,
            condition.name(),
            args.initial_height_um,
            args.seed
        ))?;
        rec.record_task("episode", &spec, &out, &params)?;
        let bytes = rec.save(path)?;
        eprintln!(
            "rerun recording: {} ({:.1} MB; view with `rerun {}`)",
            path.display(),
            bytes as f64 / 1e6,
            path.display()
        );
    }
    let m = &out.metrics;
    if args.json {
        let mut v = serde_json::to_value(m)?;
        if let Some(obj) = v.as_object_mut() {
            obj.insert("operator".into(), args.operator.clone().into());
            obj.insert("condition".into(), condition.name().into());
            obj.insert("device".into(), device.as_str().into());
            obj.insert("initial_height_um".into(), args.initial_height_um.into());
            obj.insert("seed".into(), args.seed.into());
            obj.insert(
                "polar_body_start_deg".into(),
                out.polar_body_start_deg.into(),
            );
        }
        println!("{}", serde_json::to_string(&v)?);
    } else {
        println!(
            "operator {} condition {} ({}) from {:+} µm, seed {}: polar body from {:.1}°",
            args.operator,
            condition.name(),
            device.as_str(),
            args.initial_height_um,
            args.seed,
            out.polar_body_start_deg
        );
        println!(
            "{} in {:.2} s; attempts {} (success {}, collision {}, miss {}); P_c {:.1} %, P_s {:.1} %; \
             peak indentation {:.1} µm; path {:.0} µm",
            if m.completed {
                "completed"
            } else {
                "NOT completed"
            },
            m.completion_time_s,
            m.attempts,
            m.successes,
            m.collisions,
            m.misses,
            100.0 * m.collision_rate,
            100.0 * m.success_rate,
            m.peak_indentation_um,
            m.path_length_um
        );
    }
    Ok(())
}
