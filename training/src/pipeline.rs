//! Demonstrations → GMM + (c) LSTM + (b) absolute LSTM → a [`ModelSet`] and a
//! [`TrainingReport`] (`training-report.json`).

use std::time::Instant;

use microassist_policies::schema::SAMPLE_RATE_HZ;
use microassist_policies::{LstmKernel, LstmKind, LstmModel, MODEL_FILE_VERSION, ModelSet};
use rand::SeedableRng as _;
use rand::seq::SliceRandom as _;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::dataset::Demonstration;
use crate::error::{Result, TrainingError};
use crate::features::{Sequence, constant_velocity_mae, sequence, zero_step_mae};
use crate::gmm::{GmmConfig, GmmFit, fit_gmm_points, gmm_points};
use crate::lstm::{LstmConfig, TrainedLstm, reference_epoch, train_lstm};
use crate::search::{Trial, search};

/// The reference epoch workload timed for the report and by `benches/lstm_epoch.rs`: 1470 steps
/// (the paper's training samples), windows of 50, stride 1 (1421 windows), batch 64.
pub const REFERENCE_STEPS: usize = 1470;
/// Window of the reference workload, steps.
pub const REFERENCE_WINDOW: usize = 50;
/// Batch of the reference workload, windows.
pub const REFERENCE_BATCH: usize = 64;

/// Everything `train` can be told (serde; unknown keys refused).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainConfig {
    /// Names the whole training run: split, initialisations, search.
    pub seed: u64,
    /// Fraction of the samples held out as whole demonstrations for validation (paper: 630 of
    /// 2100 = 0.3).
    pub val_fraction: f64,
    /// GMM settings.
    pub gmm: GmmConfig,
    /// Fit the GMM on the first this many samples of the demonstrations, in their order (the
    /// paper: 2000, 80 s); `None` or more than there are: all of them.
    pub gmm_samples: Option<usize>,
    /// LSTM settings of both models when `search_trials` is 0 (the paper's 2 × 32), otherwise the
    /// epoch budget and patience of every trial.
    pub lstm: LstmConfig,
    /// TPE trials per LSTM (0 = no search).
    pub search_trials: usize,
    /// Measure the reference epoch workload for the report (`lstm.epoch_ms`).
    pub measure_reference_epoch: bool,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            val_fraction: 0.3,
            gmm: GmmConfig::default(),
            gmm_samples: None,
            lstm: LstmConfig::default(),
            search_trials: 0,
            measure_reference_epoch: true,
        }
    }
}

/// The training report (`MODELS/training-report.json`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainingReport {
    /// Program and model-file versions.
    pub versions: Versions,
    /// The seed of the run.
    pub seed: u64,
    /// The demonstrations and the split.
    pub demos: DemoSummary,
    /// The spatial model.
    pub gmm: GmmReport,
    /// The (c) delta LSTM.
    pub lstm: LstmReport,
    /// The (b) absolute LSTM.
    pub absolute_lstm: LstmReport,
    /// Naive predictors of `ΔP_i(t)` on the validation demonstrations.
    pub baselines: Baselines,
    /// Epochs each LSTM ran.
    pub epochs: Epochs,
    /// Hyperparameter search trials (empty without `--search`).
    pub search: SearchReport,
    /// SHA-256 of each model's canonical content.
    pub model_sha256: ModelHashes,
    /// Wall time of the whole run, s.
    pub wall_s: f64,
}

/// Versions that produced a report.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Versions {
    /// `microassist-training` crate version.
    pub training: String,
    /// Model file format version.
    pub model_file: u32,
}

/// Demonstrations and split.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DemoSummary {
    /// Demonstrations loaded.
    pub count: usize,
    /// Samples loaded.
    pub samples: usize,
    /// Names of the training demonstrations.
    pub train: Vec<String>,
    /// Names of the validation demonstrations.
    pub validation: Vec<String>,
    /// LSTM steps (samples − 1 per demonstration) for training.
    pub train_steps: usize,
    /// LSTM steps for validation.
    pub validation_steps: usize,
}

/// GMM part of the report.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GmmReport {
    /// Components.
    pub components: usize,
    /// Mean log-likelihood per sample, standardised space (nats).
    pub mean_log_likelihood: f64,
    /// The same in µm space (log density per µm³).
    pub mean_log_likelihood_um: f64,
    /// Samples fit.
    pub samples: usize,
    /// Runs tried and converged.
    pub n_runs: u64,
    /// Converged runs.
    pub converged_runs: u64,
    /// Wall time of the fit, ms.
    pub fit_ms: f64,
}

/// One LSTM's part of the report.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LstmReport {
    /// Layers.
    pub layers: usize,
    /// Hidden units.
    pub hidden: usize,
    /// Learning rate.
    pub learning_rate: f64,
    /// Truncated-BPTT window, steps.
    pub window: usize,
    /// Share of training steps fed the net's own previous output (`lstm.feedback`; 0 for (b)).
    pub feedback: f64,
    /// Validation MAE per axis (x, y, z), µm per step, at the best epoch.
    pub val_mae_um: [f64; 3],
    /// Mean over the axes.
    pub val_mae_mean_um: f64,
    /// The exported model run by the deploy kernel (`LstmKernel`) over each validation
    /// demonstration from zero state, one step at a time: MAE per axis, µm per step.
    pub deploy_rollout_mae_um: [f64; 3],
    /// Best epoch (1-based).
    pub best_epoch: usize,
    /// Mean wall time of one training epoch of this run, ms.
    pub train_epoch_ms: f64,
    /// Wall time of one epoch of the reference workload ([`Self::epoch_workload`]), ms: the
    /// median of 5 epochs after a warm-up ([`crate::lstm::reference_epoch`]); absent when not
    /// measured.
    pub epoch_ms: Option<f64>,
    /// The reference workload.
    pub epoch_workload: Option<EpochWorkload>,
    /// Validation MAE (mean over axes, µm) after each epoch.
    pub val_curve_um: Vec<f64>,
}

/// The reference epoch workload.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct EpochWorkload {
    /// Windows per epoch.
    pub windows: usize,
    /// Window length, steps.
    pub length: usize,
    /// Windows per Adam step.
    pub batch: usize,
    /// Steps of the sequence the windows are cut from.
    pub steps: usize,
}

/// Naive predictors.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Baselines {
    /// Predict `ΔP_i(t) = 0`: MAE per axis, µm per step.
    pub zero_step_mae_um: [f64; 3],
    /// Predict `ΔP_i(t) = ΔP_i(t−1)`: MAE per axis, µm per step.
    pub constant_velocity_mae_um: [f64; 3],
}

/// Epochs per model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Epochs {
    /// (c).
    pub lstm: usize,
    /// (b).
    pub absolute_lstm: usize,
}

/// Search trials per model.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SearchReport {
    /// Trials per model (0 = off).
    pub trials_per_model: usize,
    /// (c) trials.
    pub lstm: Vec<Trial>,
    /// (b) trials.
    pub absolute_lstm: Vec<Trial>,
}

/// Model hashes.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ModelHashes {
    /// `gmm.json` content.
    pub gmm: String,
    /// `lstm.json` content.
    pub lstm: String,
    /// `lstm_absolute.json` content.
    pub lstm_absolute: String,
}

/// What happened, for a progress display.
#[derive(Clone, Debug)]
pub enum Event<'a> {
    /// A stage starts (`"gmm"`, `"lstm"`, `"absolute_lstm"`, `"reference_epoch"`).
    Stage(&'static str),
    /// An LSTM epoch ended: `(model, epoch, max_epochs, val_mae_mean_um)`.
    Epoch(&'static str, usize, usize, f64),
    /// A search trial ended.
    Trial(&'static str, usize, usize, &'a Trial),
}

/// The split: whole demonstrations, about `val_fraction` of the samples held out.
pub fn split(
    demos: &[Demonstration],
    val_fraction: f64,
    seed: u64,
) -> Result<(Vec<usize>, Vec<usize>)> {
    if !(val_fraction.is_finite() && val_fraction > 0.0 && val_fraction < 1.0) {
        return Err(TrainingError::Config {
            field: "val_fraction",
            message: format!("must be in (0, 1), got {val_fraction}"),
        });
    }
    if demos.len() < 2 {
        return Err(TrainingError::Dataset(format!(
            "{} demonstration(s): whole demonstrations are held out for validation, so at least \
             2 are needed",
            demos.len()
        )));
    }
    let total: usize = demos.iter().map(Demonstration::len).sum();
    let mut order: Vec<usize> = (0..demos.len()).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed ^ SPLIT_SALT));
    let target = val_fraction * total as f64;
    let mut val = Vec::new();
    let mut held = 0usize;
    // Add demonstrations while that brings the held-out share closer to the target.
    for &i in &order {
        if val.len() + 1 >= demos.len() {
            break;
        }
        let n = demos[i].len();
        if val.is_empty() || ((held + n) as f64 - target).abs() < (held as f64 - target).abs() {
            val.push(i);
            held += n;
        }
    }
    let mut train: Vec<usize> = order.iter().copied().filter(|i| !val.contains(i)).collect();
    train.sort_unstable();
    val.sort_unstable();
    Ok((train, val))
}

/// Mixed into the seed for the split, so the split and the initialisations draw independently.
const SPLIT_SALT: u64 = 0x5eed_5911;

/// Trains everything. `progress` sees each stage and epoch.
pub fn train_models(
    demos: &[Demonstration],
    config: &TrainConfig,
    progress: &mut dyn FnMut(Event<'_>),
) -> Result<(ModelSet, TrainingReport)> {
    let start = Instant::now();
    config.gmm.validate()?;
    config.lstm.validate()?;
    check_rate_and_length(demos)?;
    let (train_idx, val_idx) = split(demos, config.val_fraction, config.seed)?;
    let seqs = |kind, idx: &[usize]| -> Vec<Sequence> {
        idx.iter().map(|&i| sequence(&demos[i], kind)).collect()
    };

    progress(Event::Stage("gmm"));
    let gmm = fit_gmm_points(
        gmm_points(demos, config.gmm_samples).view(),
        &config.gmm,
        config.seed,
    )?;

    let mut lstm = |name, kind, seed_offset| {
        progress(Event::Stage(name));
        let (train, val) = (seqs(kind, &train_idx), seqs(kind, &val_idx));
        train_one_lstm(name, kind, (&train, &val), config, seed_offset, progress)
    };
    let c = lstm("lstm", LstmKind::Delta, 1)?;
    let b = lstm("absolute_lstm", LstmKind::Absolute, 2)?;

    let delta_val = seqs(LstmKind::Delta, &val_idx);
    let baselines = Baselines {
        zero_step_mae_um: zero_step_mae(&delta_val),
        constant_velocity_mae_um: constant_velocity_mae(&delta_val),
    };

    let reference = if config.measure_reference_epoch {
        progress(Event::Stage("reference_epoch"));
        // The reference workload cut from the demonstrations end to end (training ones first;
        // validation ones only to reach its 1470 steps: it is a speed benchmark, not training).
        let all: Vec<usize> = train_idx.iter().chain(&val_idx).copied().collect();
        measure_reference_epoch(seqs(LstmKind::Delta, &all), &config.lstm, config.seed)?
    } else {
        None
    };

    let gmm_report = GmmReport::new(&config.gmm, &gmm);
    let (lstm_report, absolute_report) = (c.report(reference.as_ref()), b.report(None));
    let epochs = Epochs {
        lstm: c.trained.epochs,
        absolute_lstm: b.trained.epochs,
    };
    let search = SearchReport {
        trials_per_model: config.search_trials,
        lstm: c.trials,
        absolute_lstm: b.trials,
    };
    let models = ModelSet {
        gmm: gmm.model,
        lstm: c.trained.model,
        lstm_absolute: b.trained.model,
    };
    models.validate()?;
    let report = TrainingReport {
        versions: Versions {
            training: env!("CARGO_PKG_VERSION").to_owned(),
            model_file: MODEL_FILE_VERSION,
        },
        seed: config.seed,
        demos: DemoSummary::new(demos, &train_idx, &val_idx),
        gmm: gmm_report,
        lstm: lstm_report,
        absolute_lstm: absolute_report,
        baselines,
        epochs,
        search,
        model_sha256: ModelHashes {
            gmm: models.gmm.sha256()?,
            lstm: models.lstm.sha256()?,
            lstm_absolute: models.lstm_absolute.sha256()?,
        },
        wall_s: start.elapsed().as_secs_f64(),
    };
    Ok((models, report))
}

/// Refuses a demonstration not at the models' 25 Hz or too short to train on, naming it.
fn check_rate_and_length(demos: &[Demonstration]) -> Result<()> {
    for d in demos {
        if (d.sidecar.rate_hz - SAMPLE_RATE_HZ).abs() > 1e-9 {
            return Err(TrainingError::Dataset(format!(
                "{}: recorded at {} Hz; the models step at {SAMPLE_RATE_HZ} Hz",
                d.name, d.sidecar.rate_hz
            )));
        }
        if d.len() < 3 {
            return Err(TrainingError::Dataset(format!(
                "{}: {} samples; a demonstration needs at least 3",
                d.name,
                d.len()
            )));
        }
    }
    Ok(())
}

/// One LSTM as trained by [`train_models`], with what its report needs.
struct LstmRun {
    trained: TrainedLstm,
    /// The settings it was trained with (the search's best, or the configured ones).
    config: LstmConfig,
    /// [`deploy_rollout_mae`] on the validation sequences.
    deploy_mae_um: [f64; 3],
    /// The search's trials (empty without a search).
    trials: Vec<Trial>,
}

/// Trains the `kind` LSTM on `(train, val)`: by TPE search when `config.search_trials > 0`,
/// otherwise with `config.lstm`, from seed `config.seed + seed_offset`.
fn train_one_lstm(
    name: &'static str,
    kind: LstmKind,
    (train, val): (&[Sequence], &[Sequence]),
    config: &TrainConfig,
    seed_offset: u64,
    progress: &mut dyn FnMut(Event<'_>),
) -> Result<LstmRun> {
    let seed = config.seed.wrapping_add(seed_offset);
    // Scheduled sampling (`lstm.feedback`) is for the (c) net, which drives the pipette alone
    // in Fig. 8; (b)'s input at deployment is always the measured position, so it keeps
    // teacher forcing (and the baseline is not changed by a setting meant for (c)).
    let base = match kind {
        LstmKind::Delta => config.lstm.clone(),
        LstmKind::Absolute => LstmConfig {
            feedback: 0.0,
            ..config.lstm.clone()
        },
    };
    let (trained, used, trials) = if config.search_trials > 0 {
        search(
            kind,
            train,
            val,
            &base,
            config.search_trials,
            seed,
            &mut |t, n, trial| progress(Event::Trial(name, t, n, trial)),
        )?
    } else {
        let m = train_lstm(kind, train, val, &base, seed, &mut |e, n, v| {
            progress(Event::Epoch(name, e, n, v));
        })?;
        (m, base, Vec::new())
    };
    let deploy_mae_um = deploy_rollout_mae(&trained.model, val);
    Ok(LstmRun {
        trained,
        config: used,
        deploy_mae_um,
        trials,
    })
}

impl LstmRun {
    /// Its part of the report; `reference` is the reference epoch measurement, reported with
    /// the (c) model only.
    fn report(&self, reference: Option<&(f64, EpochWorkload)>) -> LstmReport {
        let (cfg, t) = (&self.config, &self.trained);
        LstmReport {
            layers: cfg.layers,
            hidden: cfg.hidden,
            learning_rate: cfg.learning_rate,
            window: cfg.window,
            feedback: cfg.feedback,
            val_mae_um: t.val_mae_um,
            val_mae_mean_um: t.val_mae_um.iter().sum::<f64>() / 3.0,
            deploy_rollout_mae_um: self.deploy_mae_um,
            best_epoch: t.best_epoch,
            train_epoch_ms: t.epoch_ms,
            epoch_ms: reference.map(|r| r.0),
            epoch_workload: reference.map(|r| r.1.clone()),
            val_curve_um: t.val_curve_um.clone(),
        }
    }
}

/// Times the reference epoch on the first [`REFERENCE_STEPS`] steps of `seqs` joined end to
/// end; `None` when they hold less than one window.
fn measure_reference_epoch(
    seqs: Vec<Sequence>,
    lstm: &LstmConfig,
    seed: u64,
) -> Result<Option<(f64, EpochWorkload)>> {
    let mut joined = Sequence {
        x: Vec::new(),
        y: Vec::new(),
    };
    for s in seqs {
        joined.x.extend(s.x);
        joined.y.extend(s.y);
    }
    joined.x.truncate(REFERENCE_STEPS);
    joined.y.truncate(REFERENCE_STEPS);
    if joined.len() < REFERENCE_WINDOW {
        return Ok(None);
    }
    let (windows, ms) = reference_epoch(
        &joined,
        lstm.layers,
        lstm.hidden,
        REFERENCE_WINDOW,
        REFERENCE_BATCH,
        seed,
    )?;
    Ok(Some((
        ms,
        EpochWorkload {
            windows,
            length: REFERENCE_WINDOW,
            batch: REFERENCE_BATCH,
            steps: joined.len(),
        },
    )))
}

impl DemoSummary {
    fn new(demos: &[Demonstration], train: &[usize], val: &[usize]) -> Self {
        let names = |idx: &[usize]| idx.iter().map(|&i| demos[i].name.clone()).collect();
        let steps = |idx: &[usize]| idx.iter().map(|&i| demos[i].len() - 1).sum();
        Self {
            count: demos.len(),
            samples: demos.iter().map(Demonstration::len).sum(),
            train: names(train),
            validation: names(val),
            train_steps: steps(train),
            validation_steps: steps(val),
        }
    }
}

impl GmmReport {
    fn new(config: &GmmConfig, gmm: &GmmFit) -> Self {
        Self {
            components: config.components,
            mean_log_likelihood: gmm.mean_log_likelihood,
            mean_log_likelihood_um: gmm.mean_log_likelihood_um,
            samples: gmm.samples,
            n_runs: config.n_runs,
            converged_runs: gmm.converged_runs,
            fit_ms: gmm.fit_ms,
        }
    }
}

/// The exported model in the deploy kernel, over each sequence from zero state one step at a
/// time: MAE per axis, µm per step.
pub fn deploy_rollout_mae(model: &LstmModel, seqs: &[Sequence]) -> [f64; 3] {
    let mut kernel = LstmKernel::new(model);
    let mut sum = [0.0f64; 3];
    let mut n = 0usize;
    for s in seqs {
        kernel.reset();
        for (x, y) in s.x.iter().zip(&s.y) {
            let out = kernel.step(x);
            for j in 0..3 {
                sum[j] += f64::from((out[j] - y[j]).abs());
            }
            n += 1;
        }
    }
    let n = n.max(1) as f64;
    [sum[0] / n, sum[1] / n, sum[2] / n]
}
