//! Model files: the GMM and LSTM weights with their normalisation, in a versioned, checksummed
//! JSON envelope (this crate owns the format; `microassist-training` writes it).
//!
//! ```json
//! {
//!   "format": "microassist-lstm",
//!   "version": 1,
//!   "sha256": "<hex sha256 of the bytes of the model value, exactly as they appear in the file>",
//!   "model": {"kind":"Delta","input_size":6,...}
//! }
//! ```
//!
//! Loading refuses another format or version, a truncated or corrupt file, a checksum mismatch,
//! unknown fields, shapes that do not match and non-finite values; every error names the file.
//! Saving the same model gives the same bytes (fields in declaration order, shortest round-trip
//! float formatting), written to a temporary file and renamed into place.

use std::fs;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::value::RawValue;
use sha2::{Digest, Sha256};

use crate::PolicyError;

/// Envelope version written and read by this build. Bump on any incompatible change of the
/// envelope or of a model struct.
pub const MODEL_FILE_VERSION: u32 = 1;
/// `format` of a GMM file.
pub const GMM_FORMAT: &str = "microassist-gmm";
/// `format` of an LSTM file.
pub const LSTM_FORMAT: &str = "microassist-lstm";

/// File name of the GMM (a [`GmmModel`]) in a models directory.
pub const GMM_FILE: &str = "gmm.json";
/// File name of the delta LSTM (kind [`LstmKind::Delta`], condition (c)) in a models directory.
pub const LSTM_FILE: &str = "lstm.json";
/// File name of the absolute LSTM (kind [`LstmKind::Absolute`], condition (b)).
pub const LSTM_ABSOLUTE_FILE: &str = "lstm_absolute.json";

/// Input features of both LSTM kinds (cell displacement + pipette step or position)
/// (docs/DESIGN.md, "LSTMs").
pub const LSTM_INPUT_SIZE: usize = 6;
/// Output features of both LSTM kinds (a 3-D pipette step or position).
pub const LSTM_OUTPUT_SIZE: usize = 3;

const IN_MEMORY: &str = "in-memory model";

/// Per-axis standardisation of `P_i − P_c^top(0)` used when the GMM was fit: `z = (x − mean)/std`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Standardisation {
    /// Mean per axis, µm.
    pub mean: [f64; 3],
    /// Standard deviation per axis, µm (> 0).
    pub std: [f64; 3],
}

/// The spatial model: a Gaussian mixture over `P_i − P_c^top(0)` of expert demonstrations.
/// Its means are the ideal trajectory points of eq. 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GmmModel {
    /// Component means `P_k^mean`, de-standardised, relative to `P_c^top(0)`, µm.
    pub means_um: Vec<[f64; 3]>,
    /// Mixture weights (≥ 0, summing to 1).
    pub weights: Vec<f64>,
    /// Component covariances in standardised space (symmetric positive definite).
    pub covariances: Vec<[[f64; 3]; 3]>,
    /// The standardisation the mixture was fit in.
    pub standardisation: Standardisation,
}

/// Which of the two LSTMs of docs/DESIGN.md, "LSTMs" a model is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum LstmKind {
    /// Condition (c): in `[P_c^top(t)−P_c^top(0), ΔP_i(t−1)]`, out `ΔP_i(t)`.
    Delta,
    /// Condition (b): in `[P_c^top(t)−P_c^top(0), P_i(t)−P_c^top(0)]`, out `P_i(t+1)−P_c^top(0)`.
    Absolute,
}

/// One LSTM layer in PyTorch layout, gate order i, f, g, o.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LstmLayer {
    /// Input weights `[4H × in]`, row-major (`in` = input size for layer 0, H above).
    pub w_ih: Vec<f32>,
    /// Recurrent weights `[4H × H]`, row-major.
    pub w_hh: Vec<f32>,
    /// Bias `[4H]` (PyTorch's `b_ih + b_hh`).
    pub bias: Vec<f32>,
}

/// A dense (linear) layer `y = W x + b`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dense {
    /// Weights `[out × in]`, row-major.
    pub w: Vec<f32>,
    /// Bias `[out]`.
    pub b: Vec<f32>,
}

/// Per-feature normalisation. Inputs: `x_norm = (x − mean)/std`; outputs:
/// `y_phys = y_net · std + mean`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Norm {
    /// Mean per feature, physical units (µm).
    pub mean: Vec<f32>,
    /// Standard deviation per feature, physical units (µm, > 0).
    pub std: Vec<f32>,
}

/// The temporal model: a stacked LSTM with a linear head and input/output normalisation.
/// `c' = f⊙c + i⊙g`, `h' = o⊙tanh(c')`; `i, f, o = σ(·)`, `g = tanh(·)`; the state starts at zero.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LstmModel {
    /// Which LSTM this is.
    pub kind: LstmKind,
    /// Input features (6 for both kinds).
    pub input_size: usize,
    /// Hidden units per layer (the paper: 32).
    pub hidden_size: usize,
    /// Output features (3 for both kinds).
    pub output_size: usize,
    /// The layers, bottom first (the paper: 2).
    pub layers: Vec<LstmLayer>,
    /// Linear map from the top layer's h to the output, `[output_size × hidden_size]`.
    pub head: Dense,
    /// Normalisation of the inputs.
    pub input_norm: Norm,
    /// Normalisation of the outputs.
    pub output_norm: Norm,
}

fn invalid(origin: &str, field: impl Into<String>, reason: impl Into<String>) -> PolicyError {
    PolicyError::InvalidModel {
        origin: origin.to_owned(),
        field: field.into(),
        reason: reason.into(),
    }
}

fn check_len<T>(origin: &str, field: &str, v: &[T], expected: usize) -> Result<(), PolicyError> {
    if v.len() == expected {
        Ok(())
    } else {
        Err(invalid(
            origin,
            field,
            format!("has {} values, expected {expected}", v.len()),
        ))
    }
}

fn check_finite_f32(origin: &str, field: &str, v: &[f32]) -> Result<(), PolicyError> {
    match v.iter().position(|x| !x.is_finite()) {
        None => Ok(()),
        Some(i) => Err(invalid(
            origin,
            format!("{field}[{i}]"),
            format!("is {}, must be finite", v[i]),
        )),
    }
}

fn check_std_f32(origin: &str, field: &str, v: &[f32]) -> Result<(), PolicyError> {
    check_finite_f32(origin, field, v)?;
    match v.iter().position(|x| *x <= 0.0) {
        None => Ok(()),
        Some(i) => Err(invalid(
            origin,
            format!("{field}[{i}]"),
            format!("is {}, a standard deviation must be > 0", v[i]),
        )),
    }
}

impl GmmModel {
    /// Number of components.
    pub fn len(&self) -> usize {
        self.means_um.len()
    }

    /// Whether the mixture has no components (never true for a validated model).
    pub fn is_empty(&self) -> bool {
        self.means_um.is_empty()
    }

    /// Checks shapes and values: at least one component, matching lengths, finite values,
    /// weights ≥ 0 summing to 1 (± 1e-6), positive standard deviations, symmetric positive
    /// definite covariances.
    pub fn validate(&self) -> Result<(), PolicyError> {
        self.validate_from(IN_MEMORY)
    }

    fn validate_from(&self, origin: &str) -> Result<(), PolicyError> {
        let k = self.means_um.len();
        if k == 0 {
            return Err(invalid(
                origin,
                "means_um",
                "is empty, need at least one component",
            ));
        }
        check_len(origin, "weights", &self.weights, k)?;
        check_len(origin, "covariances", &self.covariances, k)?;
        for (i, m) in self.means_um.iter().enumerate() {
            if let Some(a) = m.iter().position(|x| !x.is_finite()) {
                return Err(invalid(
                    origin,
                    format!("means_um[{i}][{a}]"),
                    "must be finite",
                ));
            }
        }
        for (i, w) in self.weights.iter().enumerate() {
            if !w.is_finite() || *w < 0.0 {
                return Err(invalid(
                    origin,
                    format!("weights[{i}]"),
                    format!("is {w}, must be finite and ≥ 0"),
                ));
            }
        }
        let sum: f64 = self.weights.iter().sum();
        if (sum - 1.0).abs() > 1e-6 {
            return Err(invalid(
                origin,
                "weights",
                format!("sum to {sum}, must sum to 1"),
            ));
        }
        for (a, (m, s)) in self
            .standardisation
            .mean
            .iter()
            .zip(&self.standardisation.std)
            .enumerate()
        {
            if !m.is_finite() {
                return Err(invalid(
                    origin,
                    format!("standardisation.mean[{a}]"),
                    "must be finite",
                ));
            }
            if !s.is_finite() || *s <= 0.0 {
                return Err(invalid(
                    origin,
                    format!("standardisation.std[{a}]"),
                    format!("is {s}, must be finite and > 0"),
                ));
            }
        }
        for (i, c) in self.covariances.iter().enumerate() {
            let field = format!("covariances[{i}]");
            if c.iter().flatten().any(|x| !x.is_finite()) {
                return Err(invalid(origin, field, "must be finite"));
            }
            let m = nalgebra::Matrix3::from_fn(|r, col| c[r][col]);
            if (m - m.transpose()).amax() > 1e-9 * (1.0 + m.amax()) {
                return Err(invalid(origin, field, "is not symmetric"));
            }
            if m.cholesky().is_none() {
                return Err(invalid(origin, field, "is not positive definite"));
            }
        }
        Ok(())
    }

    /// The means as vectors, µm relative to `P_c^top(0)`.
    pub fn means(&self) -> impl Iterator<Item = crate::Vec3> + '_ {
        self.means_um
            .iter()
            .map(|m| crate::Vec3::new(m[0], m[1], m[2]))
    }

    /// sha256 (hex) of the model as it is stored in a file's `model` value; for reports.
    pub fn sha256(&self) -> Result<String, PolicyError> {
        Ok(hex::encode(Sha256::digest(
            model_text(self, IN_MEMORY)?.as_bytes(),
        )))
    }

    /// Writes the model to `path` in the versioned envelope (validates first).
    pub fn save(&self, path: &Path) -> Result<(), PolicyError> {
        self.validate_from(&path.display().to_string())?;
        save_envelope(self, GMM_FORMAT, path)
    }

    /// Reads and validates a model written by [`GmmModel::save`].
    pub fn load(path: &Path) -> Result<Self, PolicyError> {
        let model: Self = load_envelope(GMM_FORMAT, path)?;
        model.validate_from(&path.display().to_string())?;
        Ok(model)
    }
}

impl LstmModel {
    /// Number of layers.
    pub fn num_layers(&self) -> usize {
        self.layers.len()
    }

    /// Checks shapes and values: sizes as the kind requires (6 in, 3 out), at least one layer
    /// and one hidden unit, every weight vector of its `[rows × cols]` length, all finite,
    /// standard deviations > 0.
    pub fn validate(&self) -> Result<(), PolicyError> {
        self.validate_from(IN_MEMORY)
    }

    fn validate_from(&self, origin: &str) -> Result<(), PolicyError> {
        if self.input_size != LSTM_INPUT_SIZE {
            return Err(invalid(
                origin,
                "input_size",
                format!(
                    "is {}, a {:?} LSTM has {LSTM_INPUT_SIZE} inputs",
                    self.input_size, self.kind
                ),
            ));
        }
        if self.output_size != LSTM_OUTPUT_SIZE {
            return Err(invalid(
                origin,
                "output_size",
                format!(
                    "is {}, a {:?} LSTM has {LSTM_OUTPUT_SIZE} outputs",
                    self.output_size, self.kind
                ),
            ));
        }
        let h = self.hidden_size;
        if h == 0 {
            return Err(invalid(origin, "hidden_size", "is 0"));
        }
        // Refuse absurd sizes before multiplying them (a corrupt file must not overflow).
        if h > 1 << 16 {
            return Err(invalid(
                origin,
                "hidden_size",
                format!("is {h}, more than 65536"),
            ));
        }
        if self.layers.is_empty() {
            return Err(invalid(
                origin,
                "layers",
                "is empty, need at least one layer",
            ));
        }
        for (l, layer) in self.layers.iter().enumerate() {
            let inp = if l == 0 { self.input_size } else { h };
            let name = |f: &str| format!("layers[{l}].{f}");
            check_len(origin, &name("w_ih"), &layer.w_ih, 4 * h * inp)?;
            check_len(origin, &name("w_hh"), &layer.w_hh, 4 * h * h)?;
            check_len(origin, &name("bias"), &layer.bias, 4 * h)?;
            check_finite_f32(origin, &name("w_ih"), &layer.w_ih)?;
            check_finite_f32(origin, &name("w_hh"), &layer.w_hh)?;
            check_finite_f32(origin, &name("bias"), &layer.bias)?;
        }
        check_len(origin, "head.w", &self.head.w, self.output_size * h)?;
        check_len(origin, "head.b", &self.head.b, self.output_size)?;
        check_finite_f32(origin, "head.w", &self.head.w)?;
        check_finite_f32(origin, "head.b", &self.head.b)?;
        check_len(
            origin,
            "input_norm.mean",
            &self.input_norm.mean,
            self.input_size,
        )?;
        check_len(
            origin,
            "input_norm.std",
            &self.input_norm.std,
            self.input_size,
        )?;
        check_len(
            origin,
            "output_norm.mean",
            &self.output_norm.mean,
            self.output_size,
        )?;
        check_len(
            origin,
            "output_norm.std",
            &self.output_norm.std,
            self.output_size,
        )?;
        check_finite_f32(origin, "input_norm.mean", &self.input_norm.mean)?;
        check_finite_f32(origin, "output_norm.mean", &self.output_norm.mean)?;
        check_std_f32(origin, "input_norm.std", &self.input_norm.std)?;
        check_std_f32(origin, "output_norm.std", &self.output_norm.std)?;
        Ok(())
    }

    /// sha256 (hex) of the model as it is stored in a file's `model` value; for reports.
    pub fn sha256(&self) -> Result<String, PolicyError> {
        Ok(hex::encode(Sha256::digest(
            model_text(self, IN_MEMORY)?.as_bytes(),
        )))
    }

    /// Writes the model to `path` in the versioned envelope (validates first).
    pub fn save(&self, path: &Path) -> Result<(), PolicyError> {
        self.validate_from(&path.display().to_string())?;
        save_envelope(self, LSTM_FORMAT, path)
    }

    /// Reads and validates a model written by [`LstmModel::save`].
    pub fn load(path: &Path) -> Result<Self, PolicyError> {
        let model: Self = load_envelope(LSTM_FORMAT, path)?;
        model.validate_from(&path.display().to_string())?;
        Ok(model)
    }
}

/// The three models of a models directory ([`GMM_FILE`], [`LSTM_FILE`], [`LSTM_ABSOLUTE_FILE`]).
#[derive(Clone, Debug, PartialEq)]
pub struct ModelSet {
    /// The spatial model (eq. 1).
    pub gmm: GmmModel,
    /// The delta LSTM of condition (c) (kind [`LstmKind::Delta`]).
    pub lstm: LstmModel,
    /// The absolute LSTM of condition (b) (kind [`LstmKind::Absolute`]).
    pub lstm_absolute: LstmModel,
}

impl ModelSet {
    /// Loads and validates the three files of `dir`, checking each LSTM's kind.
    pub fn load(dir: &Path) -> Result<Self, PolicyError> {
        let gmm = GmmModel::load(&dir.join(GMM_FILE))?;
        let lstm_path = dir.join(LSTM_FILE);
        let lstm = LstmModel::load(&lstm_path)?;
        check_kind(&lstm, LstmKind::Delta, &lstm_path)?;
        let abs_path = dir.join(LSTM_ABSOLUTE_FILE);
        let lstm_absolute = LstmModel::load(&abs_path)?;
        check_kind(&lstm_absolute, LstmKind::Absolute, &abs_path)?;
        Ok(Self {
            gmm,
            lstm,
            lstm_absolute,
        })
    }

    /// Writes the three files into `dir` (created if missing), checking each LSTM's kind.
    pub fn save(&self, dir: &Path) -> Result<(), PolicyError> {
        check_kind(&self.lstm, LstmKind::Delta, &dir.join(LSTM_FILE))?;
        check_kind(
            &self.lstm_absolute,
            LstmKind::Absolute,
            &dir.join(LSTM_ABSOLUTE_FILE),
        )?;
        fs::create_dir_all(dir).map_err(|source| PolicyError::Io {
            path: dir.to_owned(),
            source,
        })?;
        self.gmm.save(&dir.join(GMM_FILE))?;
        self.lstm.save(&dir.join(LSTM_FILE))?;
        self.lstm_absolute.save(&dir.join(LSTM_ABSOLUTE_FILE))
    }

    /// Validates the three models (and the LSTM kinds).
    pub fn validate(&self) -> Result<(), PolicyError> {
        self.gmm.validate()?;
        self.lstm.validate()?;
        self.lstm_absolute.validate()?;
        check_kind(&self.lstm, LstmKind::Delta, Path::new(IN_MEMORY))?;
        check_kind(
            &self.lstm_absolute,
            LstmKind::Absolute,
            Path::new(IN_MEMORY),
        )
    }
}

fn check_kind(m: &LstmModel, expected: LstmKind, path: &Path) -> Result<(), PolicyError> {
    if m.kind == expected {
        Ok(())
    } else {
        Err(PolicyError::WrongKind {
            origin: path.display().to_string(),
            found: m.kind,
            expected,
            needed: if expected == LstmKind::Delta {
                LSTM_FILE
            } else {
                LSTM_ABSOLUTE_FILE
            },
        })
    }
}

/// The model's JSON text as stored in (and hashed for) the envelope.
fn model_text<T: Serialize>(model: &T, origin: &str) -> Result<String, PolicyError> {
    serde_json::to_string(model).map_err(|e| invalid(origin, "model", e.to_string()))
}

#[derive(Serialize)]
struct EnvelopeOut<'a> {
    format: &'a str,
    version: u32,
    sha256: &'a str,
    model: &'a RawValue,
}

/// Just enough to refuse another format or version before looking at the rest.
#[derive(Deserialize)]
struct Header {
    format: String,
    version: u64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EnvelopeIn<'a> {
    #[serde(rename = "format")]
    _format: String,
    #[serde(rename = "version")]
    _version: u64,
    sha256: String,
    #[serde(borrow)]
    model: &'a RawValue,
}

#[derive(Deserialize)]
struct TypedEnvelope<T> {
    model: T,
}

fn save_envelope<T: Serialize>(model: &T, format: &str, path: &Path) -> Result<(), PolicyError> {
    let origin = path.display().to_string();
    let text = model_text(model, &origin)?;
    let sha = hex::encode(Sha256::digest(text.as_bytes()));
    let raw = RawValue::from_string(text).map_err(|e| invalid(&origin, "model", e.to_string()))?;
    let env = EnvelopeOut {
        format,
        version: MODEL_FILE_VERSION,
        sha256: &sha,
        model: &raw,
    };
    let mut out =
        serde_json::to_string_pretty(&env).map_err(|e| invalid(&origin, "model", e.to_string()))?;
    out.push('\n');
    let tmp = tmp_path(path);
    let io = |source| PolicyError::Io {
        path: path.to_owned(),
        source,
    };
    fs::write(&tmp, out.as_bytes()).map_err(io)?;
    fs::rename(&tmp, path).map_err(io)
}

fn tmp_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

fn load_envelope<T: for<'de> Deserialize<'de>>(
    format: &'static str,
    path: &Path,
) -> Result<T, PolicyError> {
    let bytes = fs::read(path).map_err(|source| PolicyError::Io {
        path: path.to_owned(),
        source,
    })?;
    let parse = |source| PolicyError::Parse {
        path: path.to_owned(),
        source,
    };
    let header: Header = serde_json::from_slice(&bytes).map_err(parse)?;
    if header.format != format {
        return Err(PolicyError::Format {
            path: path.to_owned(),
            found: header.format,
            expected: format,
        });
    }
    if header.version != u64::from(MODEL_FILE_VERSION) {
        return Err(PolicyError::Version {
            path: path.to_owned(),
            found: header.version,
            expected: MODEL_FILE_VERSION,
        });
    }
    let env: EnvelopeIn<'_> = serde_json::from_slice(&bytes).map_err(parse)?;
    let computed = hex::encode(Sha256::digest(env.model.get().as_bytes()));
    if !computed.eq_ignore_ascii_case(&env.sha256) {
        return Err(PolicyError::Checksum {
            path: path.to_owned(),
            stored: env.sha256,
            computed,
        });
    }
    // Parse the whole file again, typed, so that an error's line and column are the file's.
    let typed: TypedEnvelope<T> = serde_json::from_slice(&bytes).map_err(parse)?;
    Ok(typed.model)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic_models;

    #[test]
    fn round_trip_is_exact_and_bytes_are_stable() {
        let models = synthetic_models(3);
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        models.save(d).unwrap();
        let back = ModelSet::load(d).unwrap();
        assert_eq!(back, models);
        let bytes = fs::read(d.join(LSTM_FILE)).unwrap();
        back.save(d).unwrap();
        assert_eq!(
            fs::read(d.join(LSTM_FILE)).unwrap(),
            bytes,
            "same model → same bytes"
        );
        // The stored checksum is the model's own digest.
        let text = String::from_utf8(bytes).unwrap();
        assert!(text.contains(&models.lstm.sha256().unwrap()));
        assert!(text.starts_with("{\n  \"format\": \"microassist-lstm\",\n  \"version\": 1,"));
        assert!(!d.join("lstm.json.tmp").exists());
    }

    #[test]
    fn wrong_version_and_format_are_refused_by_name() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        let path = d.join(GMM_FILE);
        synthetic_models(1).gmm.save(&path).unwrap();
        let text = fs::read_to_string(&path).unwrap();
        fs::write(&path, text.replace("\"version\": 1", "\"version\": 2")).unwrap();
        let err = GmmModel::load(&path).unwrap_err();
        assert!(
            matches!(err, PolicyError::Version { found: 2, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("gmm.json"), "{err}");
        // An LSTM file where a GMM is expected.
        let lstm_path = d.join(LSTM_FILE);
        synthetic_models(1).lstm.save(&lstm_path).unwrap();
        let err = GmmModel::load(&lstm_path).unwrap_err();
        assert!(matches!(err, PolicyError::Format { .. }), "{err}");
        assert!(err.to_string().contains("lstm.json"));
    }

    #[test]
    fn truncated_file_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        let path = d.join(LSTM_FILE);
        synthetic_models(1).lstm.save(&path).unwrap();
        let bytes = fs::read(&path).unwrap();
        for cut in [0, 10, bytes.len() / 2, bytes.len() - 3] {
            fs::write(&path, &bytes[..cut]).unwrap();
            let err = LstmModel::load(&path).unwrap_err();
            assert!(matches!(err, PolicyError::Parse { .. }), "cut {cut}: {err}");
            assert!(err.to_string().contains("lstm.json"));
        }
        let err = LstmModel::load(&d.join("missing.json")).unwrap_err();
        assert!(matches!(err, PolicyError::Io { .. }) && err.to_string().contains("missing.json"));
    }

    #[test]
    fn flipped_byte_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        let path = d.join(LSTM_FILE);
        synthetic_models(1).lstm.save(&path).unwrap();
        let bytes = fs::read(&path).unwrap();
        // Flip one digit inside the weights: still valid JSON, the checksum catches it.
        let text = String::from_utf8(bytes.clone()).unwrap();
        let at = text.find("\"w_hh\":[").unwrap() + 12;
        let mut flipped = bytes.clone();
        flipped[at] = if flipped[at] == b'3' { b'4' } else { b'3' };
        fs::write(&path, &flipped).unwrap();
        let err = LstmModel::load(&path).unwrap_err();
        assert!(matches!(err, PolicyError::Checksum { .. }), "{err}");
        assert!(err.to_string().contains("lstm.json"));
        // A flipped bit anywhere is refused one way or another, never loaded.
        for at in (0..bytes.len()).step_by(bytes.len() / 97) {
            let mut b = bytes.clone();
            b[at] ^= 0x04;
            fs::write(&path, &b).unwrap();
            assert!(LstmModel::load(&path).is_err(), "flip at byte {at} loaded");
        }
    }

    #[test]
    fn shape_mismatch_is_refused_with_the_field() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        let path = d.join(LSTM_FILE);
        let mut m = synthetic_models(1).lstm;
        m.layers[1].w_hh.pop();
        // Bypass save's validation to write a correctly checksummed file with a bad shape.
        save_envelope(&m, LSTM_FORMAT, &path).unwrap();
        let err = LstmModel::load(&path).unwrap_err().to_string();
        assert!(
            err.contains("lstm.json") && err.contains("layers[1].w_hh"),
            "{err}"
        );
        assert!(err.contains("4095") && err.contains("4096"), "{err}");
        let mut g = synthetic_models(1).gmm;
        g.weights.push(0.0);
        let gpath = d.join(GMM_FILE);
        save_envelope(&g, GMM_FORMAT, &gpath).unwrap();
        let err = GmmModel::load(&gpath).unwrap_err().to_string();
        assert!(err.contains("gmm.json") && err.contains("weights"), "{err}");
        // And save refuses it outright.
        assert!(m.save(&path).is_err());
    }

    #[test]
    fn out_of_range_weight_in_a_well_formed_file_is_refused() {
        // 1e39 is valid JSON but overflows f32: refused by name, checksum notwithstanding.
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        let path = d.join(LSTM_FILE);
        let m = synthetic_models(1).lstm;
        let mut v = serde_json::to_value(&m).unwrap();
        v["head"]["b"][1] = serde_json::json!(1e39);
        let text = serde_json::to_string(&v).unwrap();
        let sha = hex::encode(Sha256::digest(text.as_bytes()));
        let file = format!(
            "{{\"format\":\"{LSTM_FORMAT}\",\"version\":1,\"sha256\":\"{sha}\",\"model\":{text}}}"
        );
        fs::write(&path, &file).unwrap();
        // serde_json refuses it while parsing, with the line and column of the file (not of
        // the model value inside it).
        let err = LstmModel::load(&path).unwrap_err();
        assert!(matches!(err, PolicyError::Parse { .. }), "{err}");
        let err = err.to_string();
        assert!(
            err.contains("lstm.json") && err.contains("out of range"),
            "{err}"
        );
        let col: usize = err.rsplit("column ").next().unwrap().parse().unwrap();
        assert!(col > file.find(&text).unwrap(), "{err}");
    }

    #[test]
    fn validate_refuses_bad_values() {
        let base = synthetic_models(2);
        let mut m = base.lstm.clone();
        m.layers[0].w_ih[5] = f32::NAN;
        assert!(
            m.validate()
                .unwrap_err()
                .to_string()
                .contains("layers[0].w_ih[5]")
        );
        let mut m = base.lstm.clone();
        m.output_norm.std[2] = 0.0;
        assert!(
            m.validate()
                .unwrap_err()
                .to_string()
                .contains("output_norm.std[2]")
        );
        let mut m = base.lstm.clone();
        m.input_size = 5;
        assert!(m.validate().unwrap_err().to_string().contains("input_size"));
        let mut g = base.gmm.clone();
        g.covariances[3][0][0] = -1.0;
        assert!(
            g.validate()
                .unwrap_err()
                .to_string()
                .contains("covariances[3]")
        );
        let mut g = base.gmm.clone();
        g.covariances[1][0][1] = 0.5;
        assert!(g.validate().unwrap_err().to_string().contains("symmetric"));
        let mut g = base.gmm.clone();
        g.weights[0] = 0.5;
        assert!(g.validate().unwrap_err().to_string().contains("sum"));
        let mut g = base.gmm;
        g.standardisation.std[1] = 0.0;
        assert!(
            g.validate()
                .unwrap_err()
                .to_string()
                .contains("standardisation.std[1]")
        );
    }

    #[test]
    fn models_dir_checks_kinds() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        let mut models = synthetic_models(4);
        std::mem::swap(&mut models.lstm, &mut models.lstm_absolute);
        assert!(matches!(models.save(d), Err(PolicyError::WrongKind { .. })));
        std::mem::swap(&mut models.lstm, &mut models.lstm_absolute);
        models.save(d).unwrap();
        // Put the absolute model where the delta one belongs.
        fs::copy(d.join(LSTM_ABSOLUTE_FILE), d.join(LSTM_FILE)).unwrap();
        let err = ModelSet::load(d).unwrap_err();
        assert!(matches!(err, PolicyError::WrongKind { .. }), "{err}");
        assert!(err.to_string().contains("lstm.json"));
    }

    #[test]
    fn synthetic_models_are_seeded_and_valid() {
        let a = synthetic_models(11);
        a.validate().unwrap();
        assert_eq!(a, synthetic_models(11));
        assert_ne!(a, synthetic_models(12));
        assert_eq!(a.gmm.len(), 10);
        assert_eq!((a.lstm.num_layers(), a.lstm.hidden_size), (2, 32));
        assert_eq!(a.lstm.kind, LstmKind::Delta);
        assert_eq!(a.lstm_absolute.kind, LstmKind::Absolute);
    }
}
