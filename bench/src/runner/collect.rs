//! Step 4: the report's data from the plan and what ran.

use std::time::Instant;

use microassist_policies::schema::DemoSample;
use microassist_training::rollout::Rollout;

use super::plan::Plan;
use super::run::{FigureRuns, FinishedTask};
use super::{LoadedModels, RunError};
use microassist_report::{
    self as report, BenchData, Figures, Provenance, TaskRecord, Timing, Trajectory,
};

/// The report's data: one record per task, the figures' data, timing and provenance.
pub fn collect(
    plan: &Plan,
    models: &[LoadedModels],
    tasks: Vec<FinishedTask>,
    figures: FigureRuns,
    start: Instant,
) -> Result<BenchData, RunError> {
    let mut records = Vec::with_capacity(tasks.len());
    let mut trajectories = Vec::new();
    let mut simulated_s = figures.simulated_s;
    for done in tasks {
        let task = &plan.tasks[done.task];
        simulated_s += done.simulated_s;
        let mut record = TaskRecord::new(task, &done.metrics);
        record.training_seed = done
            .model_set
            .and_then(|s| models.get(s))
            .and_then(|m| m.training_seed);
        records.push(record);
        if let Some(samples) = done.samples {
            trajectories.push(Trajectory {
                label: format!("novice {} ({})", task.operator, task.condition),
                condition: Some(task.condition),
                cell_diameter_um: task.cell_diameter_um,
                points_um: relative_tip(&samples),
            });
        }
    }
    if let Some((task, samples)) = &figures.expert {
        trajectories.insert(
            0,
            Trajectory {
                label: "expert (a)".into(),
                condition: None,
                cell_diameter_um: task.cell_diameter_um,
                points_um: relative_tip(samples),
            },
        );
    }
    let scenario = &plan.scenario;
    let episodes = records.len() + figures.episodes;
    let model_sets = models
        .iter()
        .map(LoadedModels::provenance)
        .collect::<Result<Vec<_>, _>>()?;
    Ok(BenchData {
        conditions: scenario.spec.conditions.clone(),
        operators: scenario.spec.operators.clone(),
        tasks: records,
        sensitivity: Vec::new(),
        timing: Timing {
            episodes,
            wall_s: start.elapsed().as_secs_f64(),
            simulated_s,
        },
        provenance: Provenance {
            seed: scenario.spec.seed,
            scenario: scenario.spec.name.clone(),
            scenario_file: scenario.origin().to_string(),
            scenario_sha256: scenario.sha256(),
            assistance_sha256: scenario.spec.assistance.sha256(),
            oocyte_model: scenario.spec.cell.model,
            version: env!("CARGO_PKG_VERSION").to_string(),
            models_sha256: Provenance::first_set_hashes(&model_sets),
            model_sets,
            protocol: scenario.protocol(),
        },
        // Fig. 6 needs the training data (only when the models are trained here); report.md
        // states what is not drawn.
        figures: Figures {
            trajectories,
            gmm: models.first().and_then(LoadedModels::gmm_figure),
            lstm_rollout: figures.rollout.as_ref().map(fig8_data),
        },
        controller_alone: None,
        precision: None,
    })
}

/// `P_i(t) − P_c^top(0)` of each sample, µm.
pub fn relative_tip(samples: &[DemoSample]) -> Vec<[f64; 3]> {
    let Some(first) = samples.first() else {
        return Vec::new();
    };
    let top0 = first.cell_top_um;
    samples
        .iter()
        .map(|s| {
            let d = s.pipette_um - top0;
            [d.x, d.y, d.z]
        })
        .collect()
}

/// The report's Fig. 8 data: the steps the LSTM drove, time from the handover.
fn fig8_data(r: &Rollout) -> report::Rollout {
    let driven = r.driven();
    let t0 = driven.first().map_or(0.0, |s| s.t_s);
    report::Rollout {
        t_s: driven.iter().map(|s| s.t_s - t0).collect(),
        tip_um: driven.iter().map(|s| s.pipette_rel_um).collect(),
        roll_x_deg: driven.iter().map(|s| s.roll_deg).collect(),
        tip_contacts: r.tip_contacts,
        belly_contacts: r.belly_contacts,
    }
}
