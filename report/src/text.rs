//! The report's text primitives, below the sections that print numbers (report.md's tables, the
//! sensitivity section) and the checks that compare orderings: value formatting and the order of
//! the conditions.

use microassist_envs::Condition;

/// `v` to one decimal, with its unit when it has one.
pub(super) fn fmt_value(v: f64, unit: &str) -> String {
    if unit.is_empty() {
        format!("{v:.1}")
    } else {
        format!("{v:.1} {unit}")
    }
}

/// Decimals that print `v` with `figures` significant figures (none for zero or a non-finite
/// value, and none past the units digit).
pub(super) fn decimals_for(v: f64, figures: i32) -> usize {
    if v == 0.0 || !v.is_finite() {
        0
    } else {
        (figures - 1 - v.abs().log10().floor() as i32).max(0) as usize
    }
}

/// "c < a < b" (ascending), "=" between equal values.
pub(super) fn ordering(values: &[(Condition, f64)]) -> String {
    let mut v = values.to_vec();
    v.sort_by(|x, y| x.1.total_cmp(&y.1));
    let mut s = String::new();
    for (i, (c, value)) in v.iter().enumerate() {
        if i > 0 {
            s.push_str(if *value == v[i - 1].1 { " = " } else { " < " });
        }
        s.push_str(c.name());
    }
    s
}
