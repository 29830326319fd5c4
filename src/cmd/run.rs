//! `microassist run`: the real-time loop of `microassist-hardware` with controller (c) on the
//! simulated rig (`--backend sim`, default) or on a bridge process (`--backend bridge`), and the
//! loop's statistics at the end.
//!
//! The loop's thread asks for SCHED_FIFO and locked memory (`[realtime]` in `hardware.toml`);
//! the output says what the operating system granted. SIGINT (Ctrl-C) and SIGTERM end the run in
//! order: the force goes to zero, the pipettes stop, the session log is flushed and closed, and
//! the statistics so far are printed.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use microassist::scenario::load_assistance;
use microassist_envs::{default_operators, find_operator};
use microassist_hardware::bridge::BridgeRig;
use microassist_hardware::config::Scheduling;
use microassist_hardware::mock::{MockBridge, MockConfig};
use microassist_hardware::realtime::RealtimeStatus;
use microassist_hardware::session_log::SessionLog;
use microassist_hardware::{
    AcceleratedClock, Clock, HardwareConfig, LoopStats, RealClock, Rig, RtLoop, signals,
};
use microassist_policies::{AssistParams, Controller, GmmLstm, ModelSet, synthetic_models};
use serde::Serialize;

use crate::sim_backend::SimRig;

/// Which rig the loop drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Backend {
    /// The envs world with a scripted operator (no hardware).
    Sim,
    /// A bridge process speaking hardware/PROTOCOL.md over UDP.
    Bridge,
}

/// Arguments of `microassist run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Loop configuration (`hardware.toml`); default: the documented defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Rig to drive.
    #[arg(long, value_enum, default_value_t = Backend::Sim)]
    pub backend: Backend,
    /// Directory of trained models (gmm.json, lstm.json); default: untrained synthetic models.
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Assistance parameters (d1, d2, β, f_max, d3): a file with an `[assistance]` table, as
    /// `sweep` writes for its best and Pareto points, or a scenario file; default: the paper's
    /// values. Refused before any motion when its f_max is above the rig's
    /// `limits.force_clamp_n`.
    #[arg(long, value_name = "FILE")]
    pub assistance: Option<PathBuf>,
    /// Loop time to run, s.
    #[arg(long, default_value_t = 10.0)]
    pub duration: f64,
    /// Clock speed-up for the sim backend (1 = real time). The bridge always runs in real time.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Sim backend: operator profile (`expert`, `A`–`F`).
    #[arg(long, default_value = "A")]
    pub operator: String,
    /// Sim backend: initial tip height relative to the cell top, µm.
    #[arg(long, default_value_t = 150.0, allow_hyphen_values = true)]
    pub initial_height_um: f64,
    /// Sim backend: seed of the first task (later tasks take the next seeds).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Bridge backend: start microassist-hardware's mock bridge on 127.0.0.1 and connect to it
    /// (tries the whole bridge path, protocol and watchdogs included, without hardware).
    #[arg(long)]
    pub mock_bridge: bool,
    /// Write the session log here (CSV in the demonstration schema, plus a .json sidecar).
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Ask for neither SCHED_FIFO nor locked memory, whatever the config says: the loop at
    /// default priority, as an unprivileged user runs it.
    #[arg(long)]
    pub no_realtime: bool,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct Report {
    backend: &'static str,
    controller: &'static str,
    models: String,
    /// The assistance parameters the controller ran with, and where they came from.
    assistance: AssistanceUsed,
    clock: String,
    duration_s: f64,
    /// The run ended on SIGINT/SIGTERM before `duration_s` (force zeroed, log closed).
    stopped_by_signal: bool,
    realtime: RealtimeStatus,
    ticks: u64,
    overruns: u64,
    late_periods: u64,
    p99_jitter_us: u64,
    max_jitter_us: u64,
    watchdog_trips: u64,
    max_force_n: f64,
    faults: Vec<&'static str>,
    loop_stats: LoopStats,
    sim_tasks_started: Option<u64>,
    sim_tasks_completed: Option<u64>,
    /// Sim backend: largest distance between the loop's pipette command and the world's pipette
    /// (the envs operator moves the world's pipette; see src/sim_backend.rs), µm.
    sim_command_gap_um: Option<f64>,
    log: Option<String>,
    wall_s: f64,
}

/// The assistance parameters of a run: the values, their hash ([`AssistParams::sha256`], the
/// same a sweep's point and a report carry) and the file they came from.
#[derive(Debug, Serialize)]
struct AssistanceUsed {
    source: String,
    sha256: String,
    params: AssistParams,
}

/// `--assistance FILE` (validated, errors naming the file, line and key), or the paper's values.
fn assistance(path: &Option<PathBuf>) -> anyhow::Result<AssistanceUsed> {
    let (params, source) = match path {
        Some(p) => (load_assistance(p)?, p.display().to_string()),
        None => (
            AssistParams::default(),
            "the paper's values (default)".to_owned(),
        ),
    };
    Ok(AssistanceUsed {
        source,
        sha256: params.sha256(),
        params,
    })
}

/// Controller (c) over `models` (or synthetic ones) with `params`, and what the models are.
fn controller(
    models: &Option<PathBuf>,
    params: &AssistParams,
) -> anyhow::Result<(Box<dyn Controller>, String)> {
    let (set, what) = match models {
        Some(dir) => (
            ModelSet::load(dir)
                .with_context(|| format!("loading models from {}", dir.display()))?,
            dir.display().to_string(),
        ),
        None => (
            synthetic_models(0),
            "synthetic (untrained, seed 0: policies::synthetic_models; pass --models DIR for \
             trained ones)"
                .to_owned(),
        ),
    };
    let c = GmmLstm::new(set.gmm, set.lstm, params.clone()).context("building controller (c)")?;
    Ok((Box::new(c), what))
}

/// Runs `microassist run`: the config and arguments, the controller, the session log, the loop
/// on the chosen backend, and the report.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let mut cfg = load_config(&args)?;
    check_args(&args)?;
    let assistance = assistance(&args.assistance)?;
    let (c, models) = controller(&args.models, &assistance.params)?;
    let log = open_log(&args, &cfg, &models, &assistance)?;
    let duration = Duration::from_secs_f64(args.duration);
    let wall = std::time::Instant::now();
    let outcome = match args.backend {
        Backend::Sim => run_sim(&args, &cfg, c, log, duration)?,
        Backend::Bridge => run_bridge(&args, &mut cfg, c, log, duration)?,
    };
    let report = Report::new(
        &args,
        models,
        assistance,
        outcome,
        wall.elapsed().as_secs_f64(),
    );
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_text(&report);
    }
    Ok(())
}

/// `--config` (or the defaults), with what the arguments override: the session log's operator
/// of a simulated run, and `--no-realtime`.
fn load_config(args: &RunArgs) -> anyhow::Result<HardwareConfig> {
    let mut cfg = match &args.config {
        Some(p) => HardwareConfig::load(p)?,
        None => HardwareConfig::default(),
    };
    if args.backend == Backend::Sim {
        // The session log of a simulated run names its scripted operator (an `expert` run is a
        // synthetic demonstration); the seed goes into the provenance.
        cfg.session.operator = args.operator.clone();
    }
    if args.no_realtime {
        cfg.realtime.scheduling = Scheduling::Default;
        cfg.realtime.lock_memory = false;
    }
    Ok(cfg)
}

/// Refuses a duration or speed out of range and options the backend does not take.
fn check_args(args: &RunArgs) -> anyhow::Result<()> {
    if !(args.duration.is_finite() && args.duration > 0.0 && args.duration <= 86_400.0) {
        bail!("--duration: must be in (0, 86400] s, got {}", args.duration);
    }
    if !(args.speed.is_finite() && args.speed >= 1.0 && args.speed <= 1000.0) {
        bail!("--speed: must be in [1, 1000], got {}", args.speed);
    }
    if args.mock_bridge && args.backend != Backend::Bridge {
        bail!("--mock-bridge: only with --backend bridge");
    }
    if args.backend == Backend::Bridge && args.speed != 1.0 {
        bail!("--speed: the bridge backend runs on real devices, in real time only");
    }
    Ok(())
}

/// The session log of `--log`, its provenance naming the build, the backend and the models.
fn open_log(
    args: &RunArgs,
    cfg: &HardwareConfig,
    models: &str,
    assistance: &AssistanceUsed,
) -> anyhow::Result<Option<SessionLog>> {
    let Some(p) = &args.log else {
        return Ok(None);
    };
    let provenance = format!(
        "microassist {} run --backend {:?}; controller c; models {models}; assistance {} \
         (sha256 {}); sim seed {} (first task), initial height {} um",
        env!("CARGO_PKG_VERSION"),
        args.backend,
        assistance.source,
        assistance.sha256,
        args.seed,
        args.initial_height_um
    );
    Ok(Some(SessionLog::create(
        p,
        &cfg.session,
        cfg.timing.control_hz,
        &provenance,
    )?))
}

/// What a run on one backend hands to the report.
struct Outcome {
    stats: LoopStats,
    realtime: RealtimeStatus,
    /// `real` or `accelerated xN`.
    clock: String,
    /// Sim backend: tasks started and completed.
    sim_tasks: Option<(u64, u64)>,
    /// Sim backend: see [`Report::sim_command_gap_um`].
    sim_command_gap_um: Option<f64>,
}

/// The loop on the simulated rig, with `--operator` scripted, on a clock `--speed` times real
/// time.
fn run_sim(
    args: &RunArgs,
    cfg: &HardwareConfig,
    c: Box<dyn Controller>,
    log: Option<SessionLog>,
    duration: Duration,
) -> anyhow::Result<Outcome> {
    let profiles = default_operators();
    let op = find_operator(&profiles, &args.operator)
        .with_context(|| format!("--operator {}", args.operator))?;
    let rig = SimRig::new(
        op,
        args.initial_height_um,
        args.seed,
        cfg.timing.control_hz,
        cfg.timing.device_hz,
        cfg.mapping.um_per_mm,
    )?;
    let l = RtLoop::new(cfg, AcceleratedClock::new(args.speed), rig, c, log)?;
    let mut sim_tasks = None;
    let mut sim_command_gap_um = None;
    let (stats, realtime) = drive(l, duration, |l| {
        sim_tasks = Some(l.rig().tasks());
        sim_command_gap_um = Some(l.rig().max_command_gap_um());
    })?;
    let clock = if args.speed == 1.0 {
        "real".to_owned()
    } else {
        format!("accelerated x{}", args.speed)
    };
    Ok(Outcome {
        stats,
        realtime,
        clock,
        sim_tasks,
        sim_command_gap_um,
    })
}

/// The loop on a bridge in real time: the one at `bridge.address`, or with `--mock-bridge` a
/// mock started here (and `bridge.address` pointed at it).
fn run_bridge(
    args: &RunArgs,
    cfg: &mut HardwareConfig,
    c: Box<dyn Controller>,
    log: Option<SessionLog>,
    duration: Duration,
) -> anyhow::Result<Outcome> {
    let _mock = if args.mock_bridge {
        let m = MockBridge::spawn(MockConfig {
            haptic_hz: cfg.timing.device_hz,
            ..Default::default()
        })
        .context("starting the mock bridge")?;
        cfg.bridge.address = m.addr().to_string();
        Some(m)
    } else {
        None
    };
    let clock = RealClock::new();
    let rig = BridgeRig::connect(&cfg.bridge, &clock)
        .with_context(|| format!("connecting to the bridge at {}", cfg.bridge.address))?;
    let l = RtLoop::new(cfg, clock, rig, c, log)?;
    let (stats, realtime) = drive(l, duration, |_| {})?;
    Ok(Outcome {
        stats,
        realtime,
        clock: "real".to_owned(),
        sim_tasks: None,
        sim_command_gap_um: None,
    })
}

impl Report {
    fn new(
        args: &RunArgs,
        models: String,
        assistance: AssistanceUsed,
        outcome: Outcome,
        wall_s: f64,
    ) -> Self {
        let Outcome {
            stats,
            realtime,
            clock,
            sim_tasks,
            sim_command_gap_um,
        } = outcome;
        Self {
            backend: match args.backend {
                Backend::Sim => "sim",
                Backend::Bridge => "bridge",
            },
            controller: "c",
            models,
            assistance,
            clock,
            duration_s: args.duration,
            stopped_by_signal: stats.stopped,
            realtime,
            ticks: stats.ticks,
            overruns: stats.overruns,
            late_periods: stats.late_periods,
            p99_jitter_us: stats.p99_jitter_us,
            max_jitter_us: stats.max_jitter_us,
            watchdog_trips: stats.watchdog_trips,
            max_force_n: stats.max_force_n,
            faults: stats.faults.clone(),
            sim_tasks_started: sim_tasks.map(|t| t.0),
            sim_tasks_completed: sim_tasks.map(|t| t.1),
            sim_command_gap_um,
            log: args.log.as_ref().map(|p| p.display().to_string()),
            loop_stats: stats,
            wall_s,
        }
    }
}

fn print_text(report: &Report) {
    let l = &report.loop_stats;
    println!(
        "run: backend {} controller (c), models {}\n  assistance {} (sha256 {}): d1 {} µm, d2 {} \
         µm, β {}, f_max {} N, d3 {} µm\n  loop thread: {}\n  clock {}, {} s{}: \
         ticks {}, overruns {}, late periods {}, skipped periods {}\n  wake-up lateness \
         p50 {} p99 {} p99.9 {} max {} µs; work per period p99 {} max {} µs (tick max {} \
         µs, CPU max {} µs)\n  watchdog trips {}, max force {:.3} N, faults {:?}",
        report.backend,
        report.models,
        report.assistance.source,
        &report.assistance.sha256[..12],
        report.assistance.params.d1_um,
        report.assistance.params.d2_um,
        report.assistance.params.beta,
        report.assistance.params.f_max_n,
        report.assistance.params.d3_um,
        report.realtime.summary(),
        report.clock,
        report.duration_s,
        if report.stopped_by_signal {
            " (stopped by signal: force zeroed, log closed)"
        } else {
            ""
        },
        report.ticks,
        report.overruns,
        report.late_periods,
        l.skipped_periods,
        l.p50_jitter_us,
        l.p99_jitter_us,
        l.p999_jitter_us,
        l.max_jitter_us,
        l.p99_work_us,
        l.max_work_us,
        l.max_tick_work_us,
        l.max_work_cpu_us,
        report.watchdog_trips,
        report.max_force_n,
        report.faults
    );
}

/// Runs the built loop for `duration` on this thread: SIGINT/SIGTERM handlers, the real-time
/// requests of its `[realtime]` config (after the loop is built, so the memory lock covers it),
/// the run, `inspect` (for backend figures), and the shutdown that zeroes the force and closes
/// the log.
fn drive<C: Clock, R: Rig>(
    mut l: RtLoop<C, R>,
    duration: Duration,
    inspect: impl FnOnce(&RtLoop<C, R>),
) -> anyhow::Result<(LoopStats, RealtimeStatus)> {
    signals::stop_on_signals(&l.stop_handle()).context("installing the SIGINT/SIGTERM handlers")?;
    let rt = l.enter_realtime();
    l.run_for(duration);
    inspect(&l);
    let stats = l.shutdown()?;
    Ok((stats, rt))
}

#[cfg(test)]
mod tests {
    use super::*;
    use microassist_hardware::HardwareError;
    use microassist_policies::equations;

    use crate::sim_backend::tests::relaxed_config;
    use microassist_policies::{ControllerInput, Vec3};

    /// Not the paper's values in any key: f_max well below 0.8 N, d3 and the α ramp moved.
    const FILE: &str = "# a sweep's point\n[assistance]\nd1_um = 90.0\nd2_um = 20.0\nbeta = \
                        0.9\nf_max_n = 0.3\nd3_um = 25.0\n";

    fn write(text: &str) -> (tempfile::TempDir, PathBuf) {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("assistance.toml");
        std::fs::write(&p, text).unwrap();
        (d, p)
    }

    /// The loop on the sim backend for `secs` of accelerated time with controller (c) built
    /// from `file` (`None`: the paper's values); its largest force, N.
    fn max_force(file: Option<&PathBuf>, secs: u64) -> f64 {
        let cfg = relaxed_config();
        let used = assistance(&file.cloned()).unwrap();
        let (c, _) = controller(&None, &used.params).unwrap();
        let op = find_operator(&default_operators(), "A").unwrap();
        let rig = SimRig::new(op, 150.0, 3, 25.0, 250.0, cfg.mapping.um_per_mm).unwrap();
        let mut l = RtLoop::new(&cfg, AcceleratedClock::new(10.0), rig, c, None).unwrap();
        l.run_for(Duration::from_secs(secs));
        l.shutdown().unwrap().max_force_n
    }

    /// `run --assistance F` on the sim backend: the loop's force never exceeds F's f_max (0.3
    /// N), where the same run with the paper's values goes past it; and the controller blends
    /// with F's d1, d2, β and saturates at F's d3 (eqs. 3, 4, 6 by hand).
    #[test]
    fn the_loop_runs_the_assistance_file_it_is_given() {
        let (_d, path) = write(FILE);
        let used = assistance(&Some(path.clone())).unwrap();
        assert_eq!(
            used.params,
            AssistParams {
                d1_um: 90.0,
                d2_um: 20.0,
                beta: 0.9,
                f_max_n: 0.3,
                d3_um: 25.0
            }
        );
        assert_eq!(used.sha256, used.params.sha256());

        let with_file = max_force(Some(&path), 4);
        let paper = max_force(None, 4);
        assert!(with_file > 0.0 && with_file <= 0.3, "{with_file}");
        assert!(
            paper > 0.3,
            "the paper's f_max would reach past 0.3 N: {paper}"
        );

        // The blend: one step of (c) from the file, against eqs. 3, 4 and 6 with its values.
        let (mut c, _) = controller(&None, &used.params).unwrap();
        let first = ControllerInput {
            t_s: 0.0,
            cell_top_um: Vec3::new(0.0, 0.0, 67.5),
            pipette_um: Vec3::new(120.0, 0.0, 150.0),
            holding_um: Vec3::new(-200.0, 0.0, 0.0),
        };
        c.reset(&first);
        let next = ControllerInput {
            t_s: 0.04,
            pipette_um: Vec3::new(118.0, 0.0, 149.0),
            ..first
        };
        let out = c.step(&next);
        let d = out.d_um.unwrap();
        let alpha = out.alpha.unwrap();
        assert_eq!(alpha, equations::alpha(d.norm(), &used.params));
        assert_eq!(
            out.force_n,
            equations::force(&out.assistance_um, &used.params)
        );
        assert!(out.force_n.norm() <= 0.3);
    }

    /// An f_max above the rig's ceiling (`limits.force_clamp_n`) is refused when the loop is
    /// built, before any motion, naming both values.
    #[test]
    fn an_f_max_above_the_rigs_ceiling_is_refused() {
        let (_d, path) = write(&FILE.replace("f_max_n = 0.3", "f_max_n = 1.2"));
        let used = assistance(&Some(path)).unwrap();
        let (c, _) = controller(&None, &used.params).unwrap();
        let cfg = relaxed_config();
        let op = find_operator(&default_operators(), "A").unwrap();
        let rig = SimRig::new(op, 150.0, 3, 25.0, 250.0, cfg.mapping.um_per_mm).unwrap();
        let Err(e) = RtLoop::new(&cfg, AcceleratedClock::new(1.0), rig, c, None) else {
            panic!("an f_max of 1.2 N above the 1.0 N ceiling was accepted");
        };
        assert!(
            matches!(e, HardwareError::ForceAboveCeiling { f_max_n, ceiling_n }
                if f_max_n == 1.2 && ceiling_n == 1.0),
            "{e}"
        );
        assert!(e.to_string().contains("f_max_n = 1.2"), "{e}");
    }

    /// A bad file is refused with its file, line and key.
    #[test]
    fn a_bad_assistance_file_names_its_line_and_key() {
        let (_d, path) = write(&FILE.replace("beta = 0.9", "beta = -0.9"));
        let e = assistance(&Some(path.clone())).unwrap_err().to_string();
        assert!(
            e.contains(&format!("{}:5:", path.display())) && e.contains("assistance.beta"),
            "{e}"
        );
        let (_d, path) = write("[assistance]\nd1_um = 60.0\n");
        let e = assistance(&Some(path)).unwrap_err().to_string();
        assert!(e.contains("missing field"), "{e}");
    }
}
