//! # microassist-core
//!
//! The vocabulary every microassist crate shares, so that no crate defines it again:
//!
//! - [`Vec3`]: the project's 3-D vector (µm for positions, N for forces), camera frame
//!   (docs/DESIGN.md, "Frames and units").
//! - [`check`]: the checks a configured number must pass at a boundary (file, scenario, device
//!   config) — finite, positive, non-negative, within a range — each returning a [`BadValue`]
//!   that names the field, so each crate wraps it into its own error with the file.
//! - [`output`]: the rule every writer of an output folder follows (refused when it exists and
//!   is not empty, so nothing already written is lost).
//!
//! ```
//! use microassist_core::check;
//! assert!(check::positive("d1_um", 60.0).is_ok());
//! let e = check::in_range("beta", f64::NAN, 0.0, 1.0).unwrap_err();
//! assert_eq!(e.field, "beta");
//! assert_eq!(e.to_string(), "`beta` must be finite and within [0, 1], got NaN");
//! ```

pub mod output;

/// The project's 3-D vector: µm for positions and displacements, N for forces, camera frame.
pub type Vec3 = nalgebra::Vector3<f64>;

/// A configured value that failed its check: which field, and the rule it broke.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("`{field}` {reason}")]
pub struct BadValue {
    /// The field (dotted key path where the caller has one).
    pub field: String,
    /// What is wrong, with the value, e.g. `must be finite and > 0, got -1`.
    pub reason: String,
}

impl BadValue {
    /// A failed check of `field`.
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            reason: reason.into(),
        }
    }
}

/// The checks of a configured number. Each passes the value through on success.
pub mod check {
    use super::BadValue;

    /// Refuses NaN and ±∞.
    pub fn finite(field: &str, v: f64) -> Result<f64, BadValue> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(BadValue::new(field, format!("must be finite, got {v}")))
        }
    }

    /// Refuses a non-finite value or one ≤ 0.
    pub fn positive(field: &str, v: f64) -> Result<f64, BadValue> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(BadValue::new(
                field,
                format!("must be finite and > 0, got {v}"),
            ))
        }
    }

    /// Refuses a non-finite value or one < 0.
    pub fn non_negative(field: &str, v: f64) -> Result<f64, BadValue> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(BadValue::new(
                field,
                format!("must be finite and ≥ 0, got {v}"),
            ))
        }
    }

    /// Refuses a non-finite value or one outside `[lo, hi]`.
    pub fn in_range(field: &str, v: f64, lo: f64, hi: f64) -> Result<f64, BadValue> {
        if v.is_finite() && (lo..=hi).contains(&v) {
            Ok(v)
        } else {
            Err(BadValue::new(
                field,
                format!("must be finite and within [{lo}, {hi}], got {v}"),
            ))
        }
    }

    /// Refuses a vector with a non-finite component; the field names the component.
    pub fn finite3(field: &str, v: &super::Vec3) -> Result<(), BadValue> {
        for (axis, x) in ["x", "y", "z"].iter().zip(v.iter()) {
            if !x.is_finite() {
                return Err(BadValue::new(
                    format!("{field}.{axis}"),
                    format!("must be finite, got {x}"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::check::*;
    use super::*;

    #[test]
    fn each_check_passes_its_domain_and_refuses_the_rest() {
        assert_eq!(finite("f", -3.0), Ok(-3.0));
        assert!(finite("f", f64::INFINITY).is_err());
        assert_eq!(positive("p", 1e-12), Ok(1e-12));
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(positive("p", bad).is_err(), "{bad}");
        }
        assert_eq!(non_negative("n", 0.0), Ok(0.0));
        assert!(non_negative("n", -1e-300).is_err());
        assert_eq!(in_range("r", 1.0, 1.0, 2.0), Ok(1.0));
        assert_eq!(in_range("r", 2.0, 1.0, 2.0), Ok(2.0));
        assert!(in_range("r", 2.000_001, 1.0, 2.0).is_err());
        assert!(in_range("r", f64::NAN, f64::NEG_INFINITY, f64::INFINITY).is_err());
    }

    #[test]
    fn errors_name_the_field_and_the_value() {
        let e = positive("tasks.time_limit_s", -2.0).unwrap_err();
        assert_eq!(e.field, "tasks.time_limit_s");
        assert_eq!(
            e.to_string(),
            "`tasks.time_limit_s` must be finite and > 0, got -2"
        );
        let e = finite3("tip_um", &Vec3::new(0.0, f64::NAN, 0.0)).unwrap_err();
        assert_eq!(e.field, "tip_um.y");
    }
}
