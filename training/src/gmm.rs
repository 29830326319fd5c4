//! The spatial model: a Gaussian mixture (linfa-clustering) over standardised
//! `P_i(t) − P_c^top(0)` of the expert demonstrations (docs/DESIGN.md, "GMM"). Its de-standardised
//! means are the ideal trajectory points of eq. 1.
//!
//! ## Fit
//! EM from a k-means initialisation with scikit-learn's `GaussianMixture` settings (full
//! covariances, tolerance 1e-3 on the mean log-likelihood, `reg_covar` 1e-6, at most 100
//! iterations, one k-means run). linfa-clustering 0.8.1 comes from the workspace's vendored copy
//! (`vendor/linfa-clustering`; its PATCHES.md lists what differs from upstream), which makes
//! the fit several times faster; EM computes what upstream's does, up to rounding:
//! - `GmmParams::init_runs` sets how many k-means runs initialise EM. Upstream always uses
//!   `KMeans`'s default of 10 k-means++ restarts, which cost more than the EM iterations on
//!   these data; [`GmmConfig::init_runs`] is 1, as in scikit-learn.
//! - The E step and the covariance estimate loop over (sample, component) pairs on contiguous
//!   rows instead of building an n × 3 copy and difference per component, and each
//!   responsibility is exponentiated once per EM iteration instead of twice.
//! - [`GmmConfig::fit_scale`] loosens the k-means initialisation, whose own tolerance
//!   `GmmParams` does not expose.
//!
//! `cargo bench -p microassist-training --bench gmm_fit` times the fit on a 2000 × 3 workload
//! with these defaults and with linfa's stock settings, and prints each variant's mean
//! log-likelihood over ten seeds; `training/benches/gmm_fit_sklearn.py` fits scikit-learn's
//! `GaussianMixture` to the same data.
//!
//! linfa specifics handled here:
//! - linfa's own `n_runs` does not restart EM from a new initialisation (the second run continues
//!   from the first run's result), so each of our `n_runs` is a separate linfa fit with its own
//!   seeded RNG, and the best by mean log-likelihood wins.
//! - linfa has no public log-likelihood; [`mean_log_likelihood`] computes it (per sample, natural
//!   log, in the standardised space the mixture lives in).
//! - `GmmError::NotConverged` carries only a message: a run that does not converge is retried
//!   with twice the iteration budget ([`GmmConfig::retries`] times), then the next run's seed is
//!   tried; only when every run fails is the fit refused, with each run's reason.

use std::time::Instant;

use linfa::prelude::*;
use linfa_clustering::{GaussianMixtureModel, GmmError, GmmInitMethod};
use microassist_policies::{GmmModel, Standardisation};
use ndarray::{Array2, ArrayView2};
use rand_xoshiro::Xoshiro256Plus;
use rand_xoshiro::rand_core::SeedableRng as _;
use serde::{Deserialize, Serialize};

use crate::dataset::Demonstration;
use crate::error::{Result, TrainingError};

/// Smallest per-axis standard deviation used for standardisation, µm. A demonstration set that
/// never moves along an axis (std 0) would otherwise divide by zero; 1e-3 µm is far below the
/// motor resolution (~0.1 µm), so it only ever replaces a degenerate zero.
pub const MIN_STD_UM: f64 = 1e-3;

/// GMM fitting parameters (serde; unknown keys refused).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GmmConfig {
    /// Number of Gaussians (paper: 10).
    pub components: usize,
    /// Independent EM fits from different seeded initialisations; the best mean log-likelihood
    /// wins (scikit-learn's `n_init`; its default 1).
    pub n_runs: u64,
    /// EM iteration budget per run (scikit-learn's and linfa's default 100).
    pub max_iterations: u64,
    /// Convergence threshold on the change of the mean log-likelihood per sample between EM
    /// iterations (scikit-learn's and linfa's default 1e-3).
    pub tolerance: f64,
    /// Added to each covariance diagonal (standardised units², scikit-learn's `reg_covar` 1e-6):
    /// keeps a component over nearly collinear samples invertible.
    pub reg_covariance: f64,
    /// Retries of a run that did not converge, each doubling the iteration budget.
    pub retries: u32,
    /// The standardised data are divided by this before linfa sees them (covariances and
    /// `reg_covariance` scaled to match, undone afterwards). EM is equivariant under it; only
    /// linfa's k-means initialisation is affected: its convergence tolerance (1e-4, absolute, not
    /// settable through `GmmParams`) then counts as `fit_scale` times looser, so at 1e4 k-means
    /// stops after about one Lloyd step instead of converging in standardised units. EM then
    /// starts from a coarser split, needs fewer iterations than from a converged k-means and
    /// reaches as good a log-likelihood on trajectory data (the bench's `fit_scale_1` variant
    /// shows both).
    pub fit_scale: f64,
    /// Initialisation: `kmeans` (hard assignments of a k-means clustering) or `random`
    /// (random responsibilities).
    pub init: GmmInit,
    /// k-means runs (each a k-means++ seeding and Lloyd iterations, the lowest inertia kept) of
    /// the `kmeans` initialisation (scikit-learn's `GaussianMixture` uses 1; linfa's default 10).
    pub init_runs: usize,
}

/// How EM is initialised (linfa's `GmmInitMethod`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GmmInit {
    /// Responsibilities from a k-means clustering (hard assignment).
    Kmeans,
    /// Random responsibilities.
    Random,
}

impl Default for GmmConfig {
    fn default() -> Self {
        Self {
            components: 10,
            n_runs: 1,
            max_iterations: 100,
            tolerance: 1e-3,
            reg_covariance: 1e-6,
            retries: 2,
            fit_scale: 1e4,
            init: GmmInit::Kmeans,
            init_runs: 1,
        }
    }
}

impl GmmConfig {
    /// Refuses zero, negative or non-finite settings, naming the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field, message: &str| TrainingError::Config {
            field,
            message: message.to_owned(),
        };
        if self.components == 0 {
            return Err(bad("gmm.components", "must be at least 1"));
        }
        if self.n_runs == 0 {
            return Err(bad("gmm.n_runs", "must be at least 1"));
        }
        if self.max_iterations == 0 {
            return Err(bad("gmm.max_iterations", "must be at least 1"));
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(bad("gmm.tolerance", "must be positive and finite"));
        }
        if !(self.reg_covariance.is_finite() && self.reg_covariance > 0.0) {
            return Err(bad("gmm.reg_covariance", "must be positive and finite"));
        }
        if !(self.fit_scale.is_finite() && self.fit_scale > 0.0) {
            return Err(bad("gmm.fit_scale", "must be positive and finite"));
        }
        if self.init_runs == 0 {
            return Err(bad("gmm.init_runs", "must be at least 1"));
        }
        Ok(())
    }
}

/// A fitted mixture with what the report needs.
#[derive(Clone, Debug)]
pub struct GmmFit {
    /// The policies model file content.
    pub model: GmmModel,
    /// Mean log-likelihood per sample (natural log, standardised space) of the winning run.
    pub mean_log_likelihood: f64,
    /// The same in µm space: `mean_log_likelihood − Σ ln std` (log density per µm³).
    pub mean_log_likelihood_um: f64,
    /// Number of samples fit.
    pub samples: usize,
    /// Which run won (0-based) and how many runs converged.
    pub best_run: u64,
    /// Runs that converged (possibly after retries).
    pub converged_runs: u64,
    /// Wall time of the whole fit (all runs), ms.
    pub fit_ms: f64,
}

/// `P_i(t) − P_c^top(0)` of every sample of every demonstration (each relative to its own
/// demonstration's first cell top), as an `n × 3` array in µm.
pub fn relative_positions(demos: &[Demonstration]) -> Array2<f64> {
    let n: usize = demos.iter().map(Demonstration::len).sum();
    let mut x = Array2::zeros((n, 3));
    let mut r = 0;
    for d in demos {
        let Some(first) = d.samples.first() else {
            continue;
        };
        let c0 = first.cell_top_um;
        for s in &d.samples {
            let p = s.pipette_um - c0;
            for j in 0..3 {
                x[[r, j]] = p[j];
            }
            r += 1;
        }
    }
    x
}

/// Per-axis mean and (population) standard deviation, std floored at [`MIN_STD_UM`].
pub fn standardisation(x: ArrayView2<'_, f64>) -> Standardisation {
    let n = x.nrows().max(1) as f64;
    let mut mean = [0.0; 3];
    let mut std = [0.0; 3];
    for j in 0..3 {
        let col = x.column(j);
        let m = col.sum() / n;
        let v = col.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / n;
        mean[j] = m;
        std[j] = v.sqrt().max(MIN_STD_UM);
    }
    Standardisation { mean, std }
}

/// Fits the mixture to the demonstrations' `P_i − P_c^top(0)`. `seed` names the fit.
pub fn fit_gmm(demos: &[Demonstration], config: &GmmConfig, seed: u64) -> Result<GmmFit> {
    let x_um = relative_positions(demos);
    fit_gmm_points(x_um.view(), config, seed)
}

/// The GMM's input from `demos`: [`relative_positions`] of the first `cap` samples in recording
/// order (all of them when `cap` is `None` or larger; the paper fits on 2000, 80 s).
pub fn gmm_points(demos: &[Demonstration], cap: Option<usize>) -> Array2<f64> {
    let x = relative_positions(demos);
    match cap {
        Some(n) if n < x.nrows() => x.slice(ndarray::s![..n, ..]).to_owned(),
        _ => x,
    }
}

/// Fits the mixture to `n × 3` points in µm (already relative to `P_c^top(0)`).
pub fn fit_gmm_points(x_um: ArrayView2<'_, f64>, config: &GmmConfig, seed: u64) -> Result<GmmFit> {
    config.validate()?;
    let start = Instant::now();
    let n = x_um.nrows();
    if x_um.ncols() != 3 {
        return Err(TrainingError::Dataset(format!(
            "GMM input has {} columns, expected 3",
            x_um.ncols()
        )));
    }
    if n < 2 * config.components {
        return Err(TrainingError::Dataset(format!(
            "{n} samples cannot fit {} Gaussians (need at least {})",
            config.components,
            2 * config.components
        )));
    }
    if x_um.iter().any(|v| !v.is_finite()) {
        return Err(TrainingError::Dataset(
            "non-finite pipette position in the GMM input".into(),
        ));
    }
    let st = standardisation(x_um);
    // Row-major contiguous standardised copy: linfa's E step walks rows.
    let mut z = Array2::zeros((n, 3));
    for (i, row) in x_um.rows().into_iter().enumerate() {
        for j in 0..3 {
            z[[i, j]] = (row[j] - st.mean[j]) / st.std[j];
        }
    }
    let dataset = DatasetBase::from(&z / config.fit_scale);
    let reg = config.reg_covariance / (config.fit_scale * config.fit_scale);

    let mut best: Option<(f64, u64, Fitted)> = None;
    let mut failures: Vec<String> = Vec::new();
    let mut converged_runs = 0;
    for run in 0..config.n_runs {
        let run_seed = mix_seed(seed, run);
        let mut budget = config.max_iterations;
        let mut outcome = None;
        for attempt in 0..=config.retries {
            let params = GaussianMixtureModel::params_with_rng(
                config.components,
                Xoshiro256Plus::seed_from_u64(run_seed),
            )
            .n_runs(1)
            .max_n_iterations(budget)
            .tolerance(config.tolerance)
            .reg_covariance(reg)
            .init_method(match config.init {
                GmmInit::Kmeans => GmmInitMethod::KMeans,
                GmmInit::Random => GmmInitMethod::Random,
            })
            .init_runs(config.init_runs);
            match params.fit(&dataset) {
                Ok(m) => {
                    outcome = Some(m);
                    break;
                }
                Err(GmmError::NotConverged(msg)) => {
                    failures.push(format!(
                        "run {run} attempt {attempt}: not converged in {budget} iterations ({msg})"
                    ));
                    budget = budget.saturating_mul(2);
                }
                Err(e) => {
                    // Empty cluster, singular covariance, k-means failure: another
                    // initialisation may do; more iterations will not.
                    failures.push(format!("run {run}: {e}"));
                    break;
                }
            }
        }
        let Some(m) = outcome else { continue };
        converged_runs += 1;
        let m = Fitted::from_linfa(&m, config.fit_scale);
        let ll = mean_log_likelihood(&m, z.view())?;
        if best.as_ref().is_none_or(|(b, _, _)| ll > *b) {
            best = Some((ll, run, m));
        }
    }
    let Some((ll, best_run, m)) = best else {
        return Err(TrainingError::Gmm(format!(
            "no run of {} converged ({}); try more `gmm.n_runs`, a larger `gmm.max_iterations` \
             or fewer `gmm.components`",
            config.n_runs,
            failures.join("; ")
        )));
    };
    let model = to_model(&m, &st)?;
    let log_std_sum: f64 = st.std.iter().map(|s| s.ln()).sum();
    Ok(GmmFit {
        model,
        mean_log_likelihood: ll,
        mean_log_likelihood_um: ll - log_std_sum,
        samples: n,
        best_run,
        converged_runs,
        fit_ms: start.elapsed().as_secs_f64() * 1e3,
    })
}

/// splitmix64 of `seed + run`: independent, reproducible RNG seeds per run.
fn mix_seed(seed: u64, run: u64) -> u64 {
    let mut z = seed.wrapping_add(run.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A mixture in the standardised space (linfa's result with `fit_scale` undone).
#[derive(Clone, Debug)]
pub struct Fitted {
    /// Mixture weights.
    pub weights: Vec<f64>,
    /// Means, standardised.
    pub means: Vec<[f64; 3]>,
    /// Covariances, standardised units².
    pub covariances: Vec<[[f64; 3]; 3]>,
}

impl Fitted {
    fn from_linfa(m: &GaussianMixtureModel<f64>, scale: f64) -> Self {
        let k = m.weights().len();
        let mut means = Vec::with_capacity(k);
        let mut covariances = Vec::with_capacity(k);
        for c in 0..k {
            let mu: [f64; 3] = std::array::from_fn(|j| m.means()[[c, j]] * scale);
            let cov: [[f64; 3]; 3] = std::array::from_fn(|j| {
                std::array::from_fn(|l| m.covariances()[[c, j, l]] * scale * scale)
            });
            means.push(mu);
            covariances.push(cov);
        }
        Self {
            weights: m.weights().to_vec(),
            means,
            covariances,
        }
    }
}

fn to_model(m: &Fitted, st: &Standardisation) -> Result<GmmModel> {
    let means_um = m
        .means
        .iter()
        .map(|mu| std::array::from_fn(|j| mu[j] * st.std[j] + st.mean[j]))
        .collect();
    let model = GmmModel {
        means_um,
        weights: m.weights.clone(),
        covariances: m.covariances.clone(),
        standardisation: st.clone(),
    };
    model.validate()?;
    Ok(model)
}

/// Cholesky factor `L` (lower) of a 3 × 3 SPD matrix; `None` if not positive definite.
fn cholesky3(a: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let mut l = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let d = a[i][i] - s;
                if d.is_nan() || d <= 0.0 {
                    return None;
                }
                l[i][j] = d.sqrt();
            } else {
                l[i][j] = (a[i][j] - s) / l[j][j];
            }
        }
    }
    Some(l)
}

/// Mean over the rows of `z` (standardised, `n × 3`) of `ln Σ_k w_k N(z | µ_k, Σ_k)`.
pub fn mean_log_likelihood(m: &Fitted, z: ArrayView2<'_, f64>) -> Result<f64> {
    let k = m.weights.len();
    let mut comps = Vec::with_capacity(k);
    for c in 0..k {
        let l = cholesky3(&m.covariances[c]).ok_or_else(|| {
            TrainingError::Gmm(format!("component {c}: covariance not positive definite"))
        })?;
        let log_det_half = l[0][0].ln() + l[1][1].ln() + l[2][2].ln();
        let log_norm = m.weights[c].ln() - log_det_half - 1.5 * (2.0 * std::f64::consts::PI).ln();
        comps.push((l, m.means[c], log_norm));
    }
    let mut total = 0.0;
    let mut lp = vec![0.0; k];
    for row in z.rows() {
        for (c, (l, mu, log_norm)) in comps.iter().enumerate() {
            let d = [row[0] - mu[0], row[1] - mu[1], row[2] - mu[2]];
            // Forward substitution L y = d; the Mahalanobis distance is |y|².
            let y0 = d[0] / l[0][0];
            let y1 = (d[1] - l[1][0] * y0) / l[1][1];
            let y2 = (d[2] - l[2][0] * y0 - l[2][1] * y1) / l[2][2];
            lp[c] = log_norm - 0.5 * (y0 * y0 + y1 * y1 + y2 * y2);
        }
        let mx = lp.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        total += mx + lp.iter().map(|v| (v - mx).exp()).sum::<f64>().ln();
    }
    let ll = total / z.nrows().max(1) as f64;
    if !ll.is_finite() {
        return Err(TrainingError::Gmm("log-likelihood is not finite".into()));
    }
    Ok(ll)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng as _, SeedableRng as _};
    use rand_chacha::ChaCha8Rng;

    /// Test fixture: points around three well separated centres, µm.
    fn blobs(n: usize, seed: u64) -> Array2<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let centres = [[0.0, -50.0, 0.0], [10.0, 0.0, 5.0], [0.0, 50.0, -5.0]];
        let mut x = Array2::zeros((n, 3));
        for i in 0..n {
            let c = centres[i % 3];
            for j in 0..3 {
                x[[i, j]] = c[j] + rng.random_range(-2.0..2.0);
            }
        }
        x
    }

    #[test]
    fn log_likelihood_of_a_single_gaussian_matches_the_closed_form() {
        // One component fit to standard-normal-ish data: the mean ll of N(0, Σ̂) on its own
        // sample is −1.5 (1 + ln 2π) − ½ ln|Σ̂| exactly (the ML identity).
        let x = blobs(300, 1);
        let cfg = GmmConfig {
            components: 1,
            ..GmmConfig::default()
        };
        let fit = fit_gmm_points(x.view(), &cfg, 3).unwrap();
        let c = fit.model.covariances[0];
        let l = cholesky3(&c).unwrap();
        let log_det = 2.0 * (l[0][0] * l[1][1] * l[2][2]).ln();
        let expected = -1.5 * (1.0 + (2.0 * std::f64::consts::PI).ln()) - 0.5 * log_det;
        assert!(
            (fit.mean_log_likelihood - expected).abs() < 1e-4,
            "{} vs {expected}",
            fit.mean_log_likelihood
        );
    }

    #[test]
    fn means_are_de_standardised_and_runs_are_reproducible() {
        let x = blobs(600, 2);
        let cfg = GmmConfig {
            components: 3,
            n_runs: 2,
            ..GmmConfig::default()
        };
        let a = fit_gmm_points(x.view(), &cfg, 11).unwrap();
        let b = fit_gmm_points(x.view(), &cfg, 11).unwrap();
        assert_eq!(a.model, b.model);
        let mut ys: Vec<f64> = a.model.means_um.iter().map(|m| m[1]).collect();
        ys.sort_by(f64::total_cmp);
        for (y, want) in ys.iter().zip([-50.0, 0.0, 50.0]) {
            assert!((y - want).abs() < 1.0, "{ys:?}");
        }
        assert!((a.model.weights.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn too_few_samples_and_bad_config_are_refused() {
        let x = blobs(10, 3);
        let e = fit_gmm_points(x.view(), &GmmConfig::default(), 0).unwrap_err();
        assert!(e.to_string().contains("cannot fit 10 Gaussians"), "{e}");
        let cfg = GmmConfig {
            tolerance: f64::NAN,
            ..GmmConfig::default()
        };
        let e = fit_gmm_points(blobs(100, 3).view(), &cfg, 0).unwrap_err();
        assert!(e.to_string().contains("gmm.tolerance"), "{e}");
    }

    #[test]
    fn init_runs_reach_the_kmeans_initialisation() {
        // A trajectory-like cloud (strokes with a slow drift) for 10 Gaussians: one k-means run
        // and ten (the lowest inertia kept) start EM from different splits.
        let x = Array2::from_shape_fn((2000, 3), |(i, j)| {
            let t = i as f64 / 25.0;
            [
                5.0 * (0.7 * t).sin(),
                40.0 * (0.9 * t).sin(),
                2.0 * (0.45 * t).cos(),
            ][j]
        });
        let one = fit_gmm_points(x.view(), &GmmConfig::default(), 1).unwrap();
        let cfg = GmmConfig {
            init_runs: 10,
            ..GmmConfig::default()
        };
        let ten = fit_gmm_points(x.view(), &cfg, 1).unwrap();
        assert_ne!(one.model, ten.model);
        let cfg = GmmConfig {
            init_runs: 0,
            ..GmmConfig::default()
        };
        let e = fit_gmm_points(x.view(), &cfg, 1).unwrap_err();
        assert!(e.to_string().contains("gmm.init_runs"), "{e}");
    }

    #[test]
    fn not_converged_is_retried_then_refused_clearly() {
        let x = blobs(600, 4);
        // One iteration and no retries cannot converge from a random start.
        let cfg = GmmConfig {
            components: 3,
            max_iterations: 1,
            retries: 0,
            init: GmmInit::Random,
            ..GmmConfig::default()
        };
        let e = fit_gmm_points(x.view(), &cfg, 0).unwrap_err().to_string();
        assert!(
            e.contains("no run of 1 converged") && e.contains("not converged in 1"),
            "{e}"
        );
        // With retries the budget doubles (1, 2, 4, …, 512) until EM converges.
        let cfg = GmmConfig { retries: 9, ..cfg };
        fit_gmm_points(x.view(), &cfg, 0).unwrap();
    }
}
