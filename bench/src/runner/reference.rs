//! The reference operators ("The controller alone"): the ideal follower of `P_A(t)` and the
//! expert with the assistance on, in every condition of the scenario, from every start height,
//! against every model set, `controller_alone_repetitions` times. Their tasks are their own
//! (seeds from their own domain, mean-sized cells), so the novices' tasks and results are what
//! they were without them.

use rayon::prelude::*;

use microassist_envs::{
    Condition, Detail, DeviceKind, FOLLOWER_LAG_S, FOLLOWER_TOP_SPEED_UM_S, Reference, TaskSpec,
    find_operator, run_follower, run_task,
};
use microassist_policies::Controller;
use microassist_policies::equations::CROSSING_MARGIN_UM;
use microassist_report::{ControllerAlone, ReferenceRecord};

use super::plan::Plan;
use super::{LoadedModels, Progress, RunError};
use crate::scenario::derive_seed;

/// Domain of the reference operators' task seeds.
pub const REFERENCE_SEED_DOMAIN: &str = "microassist/reference-seed/v1/";

/// One reference run.
#[derive(Clone, Debug)]
struct RefRun {
    reference: Reference,
    condition: Condition,
    height_um: f64,
    seed: u64,
    model_set: Option<usize>,
}

/// The runs: per reference, condition, start height (index `h`), repetition `k` and model set;
/// the seed is `derive_seed(REFERENCE_SEED_DOMAIN, "{seed}/{h}/{k}")`, the same in every
/// condition and for both references (common random numbers).
fn reference_runs(plan: &Plan, model_sets: usize, with_expert: bool) -> Vec<RefRun> {
    let s = &plan.scenario.spec;
    let conditions = reference_conditions(&s.conditions);
    let mut out = Vec::new();
    for reference in Reference::ALL {
        if reference == Reference::Expert && !with_expert {
            continue;
        }
        for &condition in &conditions {
            if reference == Reference::IdealFollower && !condition.needs_models() {
                continue; // nothing to follow under (a)
            }
            let sets: Vec<Option<usize>> = if condition.needs_models() {
                (0..model_sets).map(Some).collect()
            } else {
                vec![None]
            };
            for (h, &height_um) in s.tasks.initial_heights_um.iter().enumerate() {
                for k in 0..s.controller_alone_repetitions {
                    let seed = derive_seed(REFERENCE_SEED_DOMAIN, &format!("{}/{h}/{k}", s.seed));
                    for &model_set in &sets {
                        out.push(RefRun {
                            reference,
                            condition,
                            height_um,
                            seed,
                            model_set,
                        });
                    }
                }
            }
        }
    }
    out
}

/// The conditions the reference operators run under: the scenario's, and the cell-aware
/// `c_safe` (beyond the paper) wherever the scenario has the paper's (c) but not `c_safe`, so
/// that every report shows the route around the cell beside the paper's guidance. The novices'
/// tasks do not change.
pub fn reference_conditions(scenario: &[Condition]) -> Vec<Condition> {
    let mut out = scenario.to_vec();
    if out.contains(&Condition::C) && !out.contains(&Condition::CSafe) {
        out.push(Condition::CSafe);
    }
    out
}

/// Runs the reference operators (`None` when the scenario turns them off). Without an `expert`
/// profile only the ideal follower runs (a warning says so).
pub fn run_reference(
    plan: &Plan,
    models: &[LoadedModels],
    progress: &dyn Progress,
) -> Result<Option<ControllerAlone>, RunError> {
    let s = &plan.scenario.spec;
    if !s.controller_alone {
        return Ok(None);
    }
    let expert = find_operator(&plan.profiles, "expert").ok();
    if expert.is_none() {
        progress.warn("the operator profiles have no `expert`: the controller-alone section has the ideal follower only");
    }
    let operator = expert
        .clone()
        .or_else(|| plan.profiles.first().cloned())
        .ok_or_else(|| RunError::Refused("no operator profiles".into()))?;
    let runs = reference_runs(plan, models.len(), expert.is_some());
    let params = &s.assistance;
    progress.begin("reference operators", runs.len() as u64);
    let results: Vec<Result<ReferenceRecord, RunError>> = runs
        .par_iter()
        .map(|run| {
            let context = || {
                format!(
                    "reference {} under ({}) from {:+} µm",
                    run.reference.name(),
                    run.condition,
                    run.height_um
                )
            };
            let device = match run.reference {
                Reference::IdealFollower => DeviceKind::Haptic,
                Reference::Expert => run.condition.device(),
            };
            let h = s
                .tasks
                .start_reading
                .height_above_top_um(run.height_um, s.cell.diameter_mean_um);
            let mut spec = TaskSpec {
                initial_offset_xy_um: s.tasks.initial_offset_xy_um,
                time_limit_s: s.tasks.time_limit_s,
                ..TaskSpec::new(operator.clone(), device, h, run.seed)
            };
            spec.sim.cell_diameter_um = s.cell.diameter_mean_um;
            spec.sim.model = s.cell.model;
            let set = run.model_set.and_then(|i| models.get(i));
            let mut controller = run
                .condition
                .controller(set.map(|m| &m.set), params)
                .map_err(|e| RunError::env(context(), e))?;
            let c = controller.as_deref_mut().map(|c| c as &mut dyn Controller);
            let outcome = match (run.reference, c) {
                (Reference::IdealFollower, Some(c)) => run_follower(&spec, c, Detail::Samples),
                (Reference::IdealFollower, None) => {
                    return Err(RunError::Refused(format!(
                        "{}: no controller to follow",
                        context()
                    )));
                }
                (Reference::Expert, c) => run_task(&spec, c, Detail::Samples),
            }
            .map_err(|e| RunError::env(context(), e))?;
            progress.advance();
            Ok(ReferenceRecord {
                reference: run.reference.name().to_string(),
                condition: run.condition,
                initial_height_um: run.height_um,
                seed: run.seed,
                training_seed: set.and_then(|m| m.training_seed),
                metrics: outcome.metrics,
            })
        })
        .collect();
    progress.end();
    Ok(Some(ControllerAlone {
        repetitions: s.controller_alone_repetitions,
        follower_top_speed_um_s: FOLLOWER_TOP_SPEED_UM_S,
        follower_lag_s: FOLLOWER_LAG_S,
        crossing_margin_um: CROSSING_MARGIN_UM,
        records: results.into_iter().collect::<Result<_, _>>()?,
    }))
}
