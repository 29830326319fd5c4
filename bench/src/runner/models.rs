//! Step 2: the models the assisted conditions run — from a directory, seeded synthetic weights,
//! or trained here on expert demonstrations recorded for the run.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::str::FromStr;

use microassist_envs::DemoOptions;
use microassist_policies::{GMM_FILE, LSTM_ABSOLUTE_FILE, LSTM_FILE, ModelSet, synthetic_models};
use microassist_training::dataset::Demonstration;
use microassist_training::pipeline::{TrainConfig, TrainingReport, train_models};
use microassist_training::record::{RecordOptions, record_expert_set};

use super::{Progress, RunError};
use microassist_report::{GmmFigure, ModelSetProvenance};
use rayon::prelude::*;

use crate::scenario::{DemosSection, ModelSource, Scenario, training_seeds};
use microassist_envs::StartReading;

/// Models chosen on the command line instead of the scenario's `[models]` source.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ModelChoice {
    /// A models directory (gmm.json, lstm.json, lstm_absolute.json).
    Dir(PathBuf),
    /// Seeded untrained weights: tests the plumbing, never the assistance.
    Synthetic,
}

impl FromStr for ModelChoice {
    type Err = std::convert::Infallible;

    /// `synthetic`, or else a directory.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Ok(match s {
            "synthetic" => Self::Synthetic,
            dir => Self::Dir(PathBuf::from(dir)),
        })
    }
}

/// A model set and where it came from.
#[derive(Clone, Debug)]
pub struct LoadedModels {
    /// The seed it was trained (or drawn) with; `None` for a models directory.
    pub training_seed: Option<u64>,
    /// The models.
    pub set: ModelSet,
    /// When trained here: the expert demonstrations and the training report, kept beside the
    /// report (`demos/`, `models/training-report.json`) so the run can be redone step by step.
    pub trained: Option<(Vec<Demonstration>, TrainingReport)>,
}

impl LoadedModels {
    /// Fig. 6 data (the GMM means over the samples it was fitted on, the first
    /// `report.gmm.samples` in recording order): only for models trained here.
    pub fn gmm_figure(&self) -> Option<GmmFigure> {
        let (demos, report) = self.trained.as_ref()?;
        let g = &self.set.gmm;
        Some(GmmFigure {
            samples_um: demos
                .iter()
                .flat_map(|d| super::collect::relative_tip(&d.samples))
                .take(report.gmm.samples)
                .collect(),
            means_um: g.means_um.clone(),
            standardisation_mean: g.standardisation.mean,
            standardisation_std: g.standardisation.std,
        })
    }

    /// Each model's SHA-256 by file name, one definition for every source: the hash of the
    /// model value that a model file stores in its `sha256` field (checked when the file
    /// loads), so a report's hashes compare with `R/models/*.json` or the `--models DIR` files,
    /// and synthetic models (no file) have one too.
    pub fn value_hashes(&self) -> Result<BTreeMap<String, String>, RunError> {
        let hash = |r: Result<String, _>| r.map_err(|e| RunError::policy("hashing the models", e));
        Ok(BTreeMap::from([
            (GMM_FILE.to_string(), hash(self.set.gmm.sha256())?),
            (LSTM_FILE.to_string(), hash(self.set.lstm.sha256())?),
            (
                LSTM_ABSOLUTE_FILE.to_string(),
                hash(self.set.lstm_absolute.sha256())?,
            ),
        ]))
    }

    /// The set's entry in a report's provenance: its training seed and model hashes.
    pub fn provenance(&self) -> Result<ModelSetProvenance, RunError> {
        let mean = |v: &[f64; 3]| v.iter().sum::<f64>() / 3.0;
        Ok(ModelSetProvenance {
            training_seed: self.training_seed,
            models_sha256: self.value_hashes()?,
            offline: self.trained.as_ref().map(|(_, r)| {
                microassist_report::variance::OfflineCriteria {
                    lstm_val_mae_um: r.lstm.val_mae_mean_um,
                    lstm_deploy_mae_um: mean(&r.lstm.deploy_rollout_mae_um),
                    absolute_lstm_val_mae_um: r.absolute_lstm.val_mae_mean_um,
                    absolute_lstm_deploy_mae_um: mean(&r.absolute_lstm.deploy_rollout_mae_um),
                    gmm_mean_log_likelihood: r.gmm.mean_log_likelihood,
                    lstm_best_epoch: r.lstm.best_epoch,
                    absolute_lstm_best_epoch: r.absolute_lstm.best_epoch,
                }
            }),
        })
    }
}

/// The model sets `choice` names, or the scenario's `[models]` source: one set for a directory,
/// one per training seed otherwise (trained in parallel, each deterministic by its seed).
pub fn load_models(
    scenario: &Scenario,
    choice: Option<&ModelChoice>,
    progress: &dyn Progress,
) -> Result<Vec<LoadedModels>, RunError> {
    let source = match choice {
        Some(ModelChoice::Synthetic) => match scenario.model_source() {
            ModelSource::Synthetic { seeds } | ModelSource::Train { seeds, .. } => {
                ModelSource::Synthetic { seeds }
            }
            // The same derivation as the scenario's own synthetic/train sources.
            ModelSource::Dir(_) => ModelSource::Synthetic {
                seeds: training_seeds(scenario.spec.seed, 1),
            },
        },
        Some(ModelChoice::Dir(dir)) => ModelSource::Dir(dir.clone()),
        None => scenario.model_source(),
    };
    match source {
        ModelSource::Dir(dir) => {
            let set = ModelSet::load(&dir).map_err(|e| {
                RunError::policy(format!("loading models from {}", dir.display()), e)
            })?;
            Ok(vec![LoadedModels {
                training_seed: None,
                set,
                trained: None,
            }])
        }
        ModelSource::Synthetic { seeds } => {
            progress.warn(&format!(
                "synthetic (untrained) models, seeds {seeds:?}: the (b)/(c) results test the \
                 plumbing, not the assistance"
            ));
            Ok(seeds
                .into_iter()
                .map(|seed| LoadedModels {
                    training_seed: Some(seed),
                    set: synthetic_models(seed),
                    trained: None,
                })
                .collect())
        }
        ModelSource::Train {
            demonstrations,
            demos,
            start_reading,
            search_trials,
            seeds,
        } => {
            progress.begin(
                &format!(
                    "expert demonstrations and training of {} model sets",
                    seeds.len()
                ),
                seeds.len() as u64,
            );
            let sets = seeds
                .par_iter()
                .map(|&seed| {
                    let protocol = DemoProtocol {
                        demonstrations,
                        demos: &demos,
                        start_reading,
                    };
                    let set = train(&protocol, search_trials, seed);
                    progress.advance();
                    set
                })
                .collect::<Result<Vec<_>, _>>();
            progress.end();
            sets
        }
    }
}

/// The demonstrations a model set is trained on: how many (or until the data lengths), where
/// the expert starts, how start heights are read (docs/DESIGN.md, "Demonstrations").
#[derive(Clone, Copy, Debug)]
pub struct DemoProtocol<'a> {
    /// Exactly this many demonstrations; `None`: until `demos`' data lengths are reached.
    pub demonstrations: Option<u32>,
    /// Where the expert starts and the data lengths.
    pub demos: &'a DemosSection,
    /// How the paper's start heights are read for a start over the cell centre.
    pub start_reading: StartReading,
}

/// Records expert demonstrations as `protocol` says and trains the paper's models on them (the
/// pipeline of `microassist demo` + `microassist train`), seeded with `seed`: the GMM on the
/// first `gmm_samples` samples, the LSTMs with whole demonstrations held out for validation, the
/// share closest to `lstm_validation_samples` of the LSTMs' samples.
pub fn train(
    protocol: &DemoProtocol<'_>,
    search_trials: u32,
    seed: u64,
) -> Result<LoadedModels, RunError> {
    let demos = protocol.demos;
    let opts = RecordOptions {
        tasks: protocol.demonstrations.map(|n| n as usize),
        min_samples: demos.min_samples(),
        starts: demos.starts(protocol.start_reading),
        seed,
        demo: DemoOptions::default(),
    };
    let recorded = record_expert_set(&opts, &mut |_, _| {}).map_err(|e| {
        RunError::training(
            format!("recording the expert demonstrations (seed {seed})"),
            e,
        )
    })?;
    let config = TrainConfig {
        seed,
        val_fraction: demos.val_fraction(),
        gmm_samples: Some(demos.gmm_samples as usize),
        search_trials: search_trials as usize,
        measure_reference_epoch: false,
        ..TrainConfig::default()
    };
    let (set, report) = train_models(&recorded.demos, &config, &mut |_| {})
        .map_err(|e| RunError::training(format!("training the models (seed {seed})"), e))?;
    Ok(LoadedModels {
        training_seed: Some(seed),
        set,
        trained: Some((recorded.demos, report)),
    })
}
