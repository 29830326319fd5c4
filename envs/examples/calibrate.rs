//! Prints condition-(a) figures per operator (the calibration procedure's step 2):
//! `cargo run --release -p microassist-envs --example calibrate [reps] [base_seed] [operators.toml]`
//! (default: 5 repetitions, seeds from 1000, the embedded `envs/operators.toml`; a file
//! given here is read at run time, so a profile can be tried without rebuilding).

use microassist_envs::{
    DeviceKind, MetricsSummary, START_HEIGHTS_UM, TaskMetrics, default_operators, load_operators,
    protocol_specs, run_batch_unassisted,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let reps: u32 = args.get(1).map_or(Ok(5), |s| s.parse())?;
    let base: u64 = args.get(2).map_or(Ok(1000), |s| s.parse())?;
    let ops = match args.get(3) {
        Some(path) => load_operators(std::path::Path::new(path))?,
        None => default_operators(),
    };
    let t0 = std::time::Instant::now();
    let specs = protocol_specs(&ops, DeviceKind::Joystick, reps, base);
    let results = run_batch_unassisted(&specs);
    let wall = t0.elapsed().as_secs_f64();
    let mut novice_means = Vec::new();
    let per = START_HEIGHTS_UM.len() * reps as usize;
    for (i, op) in ops.iter().enumerate() {
        let tasks: Vec<TaskMetrics> = results[i * per..(i + 1) * per]
            .iter()
            .filter_map(|r| r.as_ref().ok())
            .map(|o| o.metrics.clone())
            .collect();
        let s = MetricsSummary::of_tasks(&tasks);
        let by_h: Vec<String> = START_HEIGHTS_UM
            .iter()
            .enumerate()
            .map(|(k, h)| {
                let t =
                    MetricsSummary::of_tasks(&tasks[k * reps as usize..(k + 1) * reps as usize]);
                format!("{h:+}:{:.1}", t.completion_time_s)
            })
            .collect();
        let misses: f64 = tasks
            .iter()
            .map(|t| {
                if t.attempts > 0 {
                    f64::from(t.misses) / f64::from(t.attempts)
                } else {
                    0.0
                }
            })
            .sum::<f64>()
            / tasks.len() as f64;
        println!(
            "{:>6}: time {:5.1} s  P_c {:5.1} %  P_s {:5.1} %  miss {:5.1} %  attempts {:4.1} (touching {:4.1})  not completed {}  peak ind {:4.1}  [{}]",
            op.name,
            s.completion_time_s,
            100.0 * s.collision_rate,
            100.0 * s.success_rate,
            100.0 * misses,
            s.attempts,
            s.contact_attempts,
            s.not_completed,
            s.peak_indentation_um,
            by_h.join(" ")
        );
        if op.name != "expert" {
            novice_means.push(s);
        }
    }
    let c = MetricsSummary::of_summaries(&novice_means);
    println!(
        "novices: time {:.1} s (40.5)  P_c {:.1} % (17.3)  P_s {:.1} % (54.4)  | {} tasks in {:.2} s = {:.1} episodes/s",
        c.completion_time_s,
        100.0 * c.collision_rate,
        100.0 * c.success_rate,
        specs.len(),
        wall,
        specs.len() as f64 / wall
    );
    for r in &results {
        if let Err(e) = r {
            println!("error: {e}");
        }
    }
    Ok(())
}
