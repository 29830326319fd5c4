//! `microassist latency`: step latency and allocations of each controller.
//!
//! Runs (a), (b), (c) and GMM-only for `--steps` control steps (default 10⁵) on a synthetic,
//! plausible 25 Hz stroke trajectory, timing every `step` call with `Instant` and counting heap
//! allocations on the stepping thread with the binary's global allocator,
//! [`CountingAlloc`](microassist_policies::alloc_count::CountingAlloc). Models come from
//! `--models DIR` or, without it, from `synthetic_models(--seed)` (the paper's shapes: 2 × 32
//! LSTMs, 10-component GMM; latency does not depend on what the weights have learnt). Each figure
//! includes the cost of reading the clock (printed in the text output).

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::Args;
use microassist_policies::alloc_count::{allocations, is_counting};
use microassist_policies::{
    AssistParams, Controller, ControllerInput, GmmLstm, GmmOnly, LstmAbsolute, ModelSet, NoAssist,
    Vec3, synthetic_models,
};
use serde::Serialize;

/// Arguments of `microassist latency`.
#[derive(Args, Debug)]
pub struct LatencyArgs {
    /// Directory of models (gmm.json, lstm.json, lstm_absolute.json); default: synthetic
    /// models of the paper's shapes.
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Control steps per controller.
    #[arg(long, default_value_t = 100_000)]
    pub steps: usize,
    /// Seed of the synthetic models (without --models).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object keyed a, b, c, gmm_only.
    #[arg(long)]
    pub json: bool,
}

/// One controller's figures.
#[derive(Debug, Serialize)]
pub struct Figures {
    /// Median step time, ns.
    pub p50_ns: u64,
    /// 99th-percentile step time, ns.
    pub p99_ns: u64,
    /// Slowest step, ns.
    pub max_ns: u64,
    /// Heap allocations per step over the whole run (0 is the requirement).
    pub allocations_per_step: f64,
}

/// The JSON object printed by `--json`.
#[derive(Debug, Serialize)]
pub struct LatencyReport {
    /// (a) no assistance.
    pub a: Figures,
    /// (b) LSTM-only absolute assistance.
    pub b: Figures,
    /// (c) GMM + LSTM assistance.
    pub c: Figures,
    /// GMM-only ablation.
    pub gmm_only: Figures,
}

/// Control rate of the paper's system (40 ms samples), Hz.
const CONTROL_HZ: f64 = 25.0;
/// Untimed steps before each measurement (caches, branch predictors, CPU clock).
const WARMUP_STEPS: usize = 2_000;

/// Runs the command.
pub fn run(args: LatencyArgs) -> anyhow::Result<()> {
    if args.steps == 0 {
        bail!("--steps must be at least 1");
    }
    if !is_counting() {
        bail!("allocations are not counted: the program's global allocator is not CountingAlloc");
    }
    let (models, source) = match &args.models {
        Some(dir) => (
            ModelSet::load(dir)
                .with_context(|| format!("loading models from {}", dir.display()))?,
            dir.display().to_string(),
        ),
        None => (
            synthetic_models(args.seed),
            format!("synthetic_models({})", args.seed),
        ),
    };
    let p = AssistParams::default();
    let mut a = NoAssist::new();
    let mut b = LstmAbsolute::new(models.lstm_absolute.clone(), p.clone())?;
    let mut c = GmmLstm::new(models.gmm.clone(), models.lstm.clone(), p.clone())?;
    let mut g = GmmOnly::new(models.gmm.clone(), p)?;
    let inputs: Vec<ControllerInput> = (0..args.steps.max(WARMUP_STEPS))
        .map(stroke_input)
        .collect();
    let mut times = Vec::with_capacity(args.steps);
    let report = LatencyReport {
        a: measure(&mut a, &inputs, args.steps, &mut times),
        b: measure(&mut b, &inputs, args.steps, &mut times),
        c: measure(&mut c, &inputs, args.steps, &mut times),
        gmm_only: measure(&mut g, &inputs, args.steps, &mut times),
    };
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "{} steps per controller, models: {source}, clock read ≈ {} ns (included)",
            args.steps,
            clock_overhead_ns()
        );
        println!(
            "{:<9} {:>9} {:>9} {:>9} {:>12}",
            "", "p50 ns", "p99 ns", "max ns", "allocs/step"
        );
        for (name, f) in [
            ("a", &report.a),
            ("b", &report.b),
            ("c", &report.c),
            ("gmm_only", &report.gmm_only),
        ] {
            println!(
                "{name:<9} {:>9} {:>9} {:>9} {:>12}",
                f.p50_ns, f.p99_ns, f.max_ns, f.allocations_per_step
            );
        }
    }
    Ok(())
}

/// Times `steps` steps of `ctrl` (after a warm-up) into `times` (preallocated, reused).
fn measure(
    ctrl: &mut dyn Controller,
    inputs: &[ControllerInput],
    steps: usize,
    times: &mut Vec<u64>,
) -> Figures {
    let Some(first) = inputs.first() else {
        return Figures {
            p50_ns: 0,
            p99_ns: 0,
            max_ns: 0,
            allocations_per_step: 0.0,
        };
    };
    ctrl.reset(first);
    for x in inputs.iter().take(WARMUP_STEPS) {
        black_box(ctrl.step(black_box(x)));
    }
    ctrl.reset(first);
    times.clear();
    let before = allocations();
    for x in inputs.iter().take(steps) {
        let t0 = Instant::now();
        black_box(ctrl.step(black_box(x)));
        // Saturates after 584 years; a step cannot take that long.
        times.push(u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX));
    }
    let allocs = allocations() - before;
    times.sort_unstable();
    let pct = |q: f64| {
        let rank = ((q * times.len() as f64).ceil() as usize).clamp(1, times.len());
        times[rank - 1]
    };
    Figures {
        p50_ns: pct(0.50),
        p99_ns: pct(0.99),
        max_ns: times.last().copied().unwrap_or(0),
        allocations_per_step: allocs as f64 / times.len() as f64,
    }
}

/// Median cost of one `Instant::now()` + `elapsed()` pair, ns.
fn clock_overhead_ns() -> u64 {
    let mut v: Vec<u64> = (0..1001)
        .map(|_| {
            let t0 = Instant::now();
            u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX)
        })
        .collect();
    v.sort_unstable();
    v[v.len() / 2]
}

/// A plausible session at 25 Hz, absolute camera frame (µm): the cell (R ≈ 67.3 µm, the 134.59 µm
/// diameter of docs/DESIGN.md, "Frames and units") centred at the origin with its top at z = 67.3;
/// the tip starts 150 µm above the top, descends over 4 s to 3 µm below it with x 20 µm past the
/// top (belly over the cell), then strokes along y (±35 µm, 3 s period); the cell top rolls a few
/// µm with each stroke, the holding pipette drifts by less than 1 µm, and a 9 Hz tremor of 0.3 µm
/// rides on the hand.
fn stroke_input(k: usize) -> ControllerInput {
    let t = k as f64 / CONTROL_HZ;
    let top = Vec3::new(0.0, 0.0, 67.3);
    let descend = (t / 4.0).min(1.0);
    // Minimum-jerk profile 10s³ − 15s⁴ + 6s⁵.
    let s = descend * descend * descend * (10.0 - 15.0 * descend + 6.0 * descend * descend);
    let z = top.z + 150.0 * (1.0 - s) - 3.0 * s;
    let stroke = if t > 4.0 {
        (2.0 * std::f64::consts::PI * (t - 4.0) / 3.0).sin()
    } else {
        0.0
    };
    let tremor = 0.3 * (2.0 * std::f64::consts::PI * 9.0 * t).sin();
    ControllerInput {
        t_s: t,
        cell_top_um: top + Vec3::new(0.0, 2.0 * stroke, -0.5 * stroke.abs()),
        pipette_um: Vec3::new(-20.0 + tremor, 35.0 * stroke + tremor, z),
        holding_um: Vec3::new(-140.0 + 0.5 * (0.1 * t).sin(), 0.0, 0.0),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_has_exactly_the_documented_keys() {
        let inputs: Vec<ControllerInput> = (0..WARMUP_STEPS).map(stroke_input).collect();
        let mut times = Vec::with_capacity(100);
        let f = || Figures {
            p50_ns: 1,
            p99_ns: 2,
            max_ns: 3,
            allocations_per_step: 0.0,
        };
        let report = LatencyReport {
            a: measure(&mut NoAssist::new(), &inputs, 100, &mut times),
            b: f(),
            c: f(),
            gmm_only: f(),
        };
        assert_eq!(times.len(), 100);
        assert!(report.a.p50_ns <= report.a.p99_ns && report.a.p99_ns <= report.a.max_ns);
        let v = serde_json::to_value(&report).unwrap();
        let obj = v.as_object().unwrap();
        let mut keys: Vec<&str> = obj.keys().map(String::as_str).collect();
        keys.sort_unstable();
        assert_eq!(keys, ["a", "b", "c", "gmm_only"]);
        let mut fields: Vec<&str> = obj["c"]
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        fields.sort_unstable();
        assert_eq!(
            fields,
            ["allocations_per_step", "max_ns", "p50_ns", "p99_ns"]
        );
    }

    #[test]
    fn stroke_trajectory_is_plausible() {
        let first = stroke_input(0);
        assert!((first.pipette_um.z - first.cell_top_um.z - 150.0).abs() < 1.0);
        for k in 0..2_000 {
            let x = stroke_input(k);
            assert!(x.is_finite());
            let rel = x.pipette_um - x.cell_top_um;
            assert!(
                rel.z > -10.0 && rel.z < 151.0 && rel.y.abs() < 40.0,
                "{k}: {rel:?}"
            );
            if k > 0 {
                let step = (x.pipette_um - stroke_input(k - 1).pipette_um).norm();
                assert!(step < 8.0, "{k}: a {step} µm step in 40 ms");
            }
        }
    }
}
