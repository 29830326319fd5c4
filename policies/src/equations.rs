//! The paper's equations 1–6 as free functions: each controller is a thin composition of these,
//! and each is tested on hand-computed cases.
//!
//! All functions are total: they never panic and never allocate. Norms are computed without
//! overflow or underflow (scaled by the largest component), so `‖A‖` of `A = (1e300, 1e300, 0)` is
//! `1.41e300`, not `inf`, and the unit vector of a subnormal vector is still a unit vector.

use crate::{AssistParams, ColourBand, Vec3};

/// α inside the ideal-trajectory distribution (`‖d‖ ≤ d2`), eq. 4. Paper IV-D: 0.2 rather than 0
/// "retains the guiding component ... for ensuring spatial assistance".
pub const ALPHA_MIN: f64 = 0.2;
/// α far from the ideal trajectory (`‖d‖ ≥ d1`), eq. 4: pure guidance.
pub const ALPHA_MAX: f64 = 1.0;

/// Components with magnitude in this range are squared without overflow or loss to subnormals,
/// so the plain formula is exact to rounding there (and identical to nalgebra's `norm`).
const PLAIN_MIN: f64 = 1e-150;
const PLAIN_MAX: f64 = 1e150;

/// Euclidean norm without overflow or underflow. `NaN` if any component is NaN, `inf` if any is
/// infinite (and none NaN).
pub fn norm(v: &Vec3) -> f64 {
    if v.iter().any(|c| c.is_nan()) {
        return f64::NAN;
    }
    let s = max_abs(v);
    if s == 0.0 || s.is_infinite() {
        return s;
    }
    if (PLAIN_MIN..=PLAIN_MAX).contains(&s) {
        return (v.x * v.x + v.y * v.y + v.z * v.z).sqrt();
    }
    let u = v / s;
    s * (u.x * u.x + u.y * u.y + u.z * u.z).sqrt()
}

/// `v / ‖v‖` without overflow or underflow; zero for the zero vector, NaN components for a
/// non-finite `v`.
pub fn unit(v: &Vec3) -> Vec3 {
    if !v.iter().all(|c| c.is_finite()) {
        return Vec3::repeat(f64::NAN);
    }
    let s = max_abs(v);
    if s == 0.0 {
        return Vec3::zeros();
    }
    let u = if (PLAIN_MIN..=PLAIN_MAX).contains(&s) {
        *v
    } else {
        v / s
    };
    u / (u.x * u.x + u.y * u.y + u.z * u.z).sqrt()
}

fn max_abs(v: &Vec3) -> f64 {
    v.x.abs().max(v.y.abs()).max(v.z.abs())
}

/// Eq. 1 for one Gaussian: the ideal point `P_k^mean + P_c^top(0) + ΔP_h(t)`, µm.
pub fn ideal_point(mean_um: &Vec3, cell_top0_um: &Vec3, holding_displacement_um: &Vec3) -> Vec3 {
    mean_um + cell_top0_um + holding_displacement_um
}

/// Index of the point nearest to `p` (the first of equals), or `None` for an empty set or when no
/// distance is defined (NaN). Compares overflow-free norms, so it is right for 1e200 µm too.
pub fn nearest(points: &[Vec3], p: &Vec3) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (k, q) in points.iter().enumerate() {
        let dist = norm(&(q - p));
        if dist.is_nan() {
            continue;
        }
        if best.is_none_or(|(_, b)| dist < b) {
            best = Some((k, dist));
        }
    }
    best.map(|(k, _)| k)
}

/// Eq. 4: the blending weight α from `‖d‖` (µm). 1.0 at and beyond d1, 0.2 at and inside d2,
/// the paper's linear formula between (continuous at both ends). Always in [0.2, 1] for a
/// non-NaN `‖d‖`; NaN for NaN.
pub fn alpha(norm_d_um: f64, p: &AssistParams) -> f64 {
    if norm_d_um.is_nan() {
        return f64::NAN;
    }
    if norm_d_um >= p.d1_um {
        ALPHA_MAX
    } else if norm_d_um <= p.d2_um {
        ALPHA_MIN
    } else {
        let span = p.d1_um - p.d2_um;
        // The paper's form: 0.8‖d‖/(d1−d2) + (0.2 d1 − d2)/(d1−d2). The clamp only absorbs
        // rounding at the ends.
        (0.8 * norm_d_um / span + (0.2 * p.d1_um - p.d2_um) / span).clamp(ALPHA_MIN, ALPHA_MAX)
    }
}

/// Eq. 3: `A = α β G + (1 − α) I`, µm.
pub fn blend(alpha: f64, beta: f64, guidance_um: &Vec3, inference_um: &Vec3) -> Vec3 {
    guidance_um * (alpha * beta) + inference_um * (1.0 - alpha)
}

/// Eq. 6: the assistance force (N) from `A` (µm): `(f_max/d3) A` below d3, `f_max A/‖A‖` at and
/// above (the paper's `f_max sgn A`, read as the unit vector: continuous at `‖A‖ = d3` and
/// bounded by f_max; docs/DESIGN.md, "Two typos in the paper"). The result's `norm()` never exceeds
/// `f_max`, whatever rounding does; a non-finite `A` gives zero force.
pub fn force(a_um: &Vec3, p: &AssistParams) -> Vec3 {
    if !a_um.iter().all(|c| c.is_finite()) {
        return Vec3::zeros();
    }
    let n = norm(a_um);
    let f = if n < p.d3_um {
        a_um * (p.f_max_n / p.d3_um)
    } else {
        unit(a_um) * p.f_max_n
    };
    clamp_norm(f, p.f_max_n)
}

/// Scales `v` so that its (plain) `norm()` is at most `max`: the one force clamp of every layer
/// (eq. 6's last ulp, the device's limit in envs, the rig's ceiling in the hardware loop).
///
/// A finite norm scales by `max/‖v‖` and, where rounding leaves the result one ulp above `max`
/// (0.6000000000000001 N happens), shaves it. A huge finite vector whose norm overflows (1e300
/// N) is scaled through its largest component instead of to zero or infinity. A vector with a
/// NaN or infinite component comes back non-finite, for the caller to refuse.
pub fn clamp_norm(v: Vec3, max: f64) -> Vec3 {
    let n = v.norm();
    if n.is_finite() {
        if n <= max {
            return v;
        }
        let mut f = v * (max / n);
        if f.norm() > max {
            f *= 1.0 - 4.0 * f64::EPSILON;
        }
        return shave(f, max);
    }
    let m = v.amax();
    if m == 0.0 || !m.is_finite() || v.iter().any(|c| !c.is_finite()) {
        return v;
    }
    let unit = v / m;
    shave(unit * (max / unit.norm()), max)
}

/// `f` shaved by an ulp at a time until its norm is at most `max` (at most 8 times; one is the
/// most a scaled vector has needed).
fn shave(mut f: Vec3, max: f64) -> Vec3 {
    for _ in 0..8 {
        if f.norm() <= max {
            break;
        }
        f *= 1.0 - f64::EPSILON;
    }
    f
}

/// Colour band of the displayed `A(t)` by `‖d‖` (paper IV-E2): red at and beyond d1, orange down
/// to `(d1 + d2)/2` (exclusive), sage green down to d2 (exclusive), green at and inside d2.
///
/// The paper writes the orange / sage-green boundary as `(d1 − d2)/2`, which for its own
/// parameters (15 µm < d2 = 30 µm) would leave sage green empty; the midpoint `(d1 + d2)/2`
/// (45 µm) is the reading that gives four bands (docs/DESIGN.md, "Two typos in the paper").
pub fn colour(norm_d_um: f64, p: &AssistParams) -> ColourBand {
    if norm_d_um >= p.d1_um {
        ColourBand::Red
    } else if norm_d_um > 0.5 * (p.d1_um + p.d2_um) {
        ColourBand::Orange
    } else if norm_d_um > p.d2_um {
        ColourBand::SageGreen
    } else {
        ColourBand::Green
    }
}

/// The margin around the cell outline within which a straight segment from the tip to `P_A(t)`
/// counts as crossing the cell, µm: the needle's rounded end (4 µm, half the 8 µm tip) plus three
/// standard deviations of the tracker's z noise (1 µm), rounded up to 10 µm — a segment passing
/// nearer than this would bring the tip onto the zona on its way — and well inside d2 (30 µm),
/// so the ideal points on the cell top are not themselves "across" the cell.
pub const CROSSING_MARGIN_UM: f64 = 10.0;

/// Whether the straight segment `from → to` (the tip to `P_A(t)`) crosses a cell of `radius_um`
/// at `centre_um` grown by `margin_um`. Judged only while `from` lies outside the grown outline
/// (a tip at or inside it is touching the cell: a stroke or a collision, which the attempts count);
/// then the segment crosses when it passes through the grown outline and out again (its point
/// nearest the centre lies strictly between its ends and nearer than `radius + margin`) or
/// when it ends more than `margin` inside the cell itself. A segment that merely ends on the
/// cell, coming from outside (the approach to a stroke on the cell top), does not cross.
/// False for any non-finite input. Allocation-free, never panics.
pub fn segment_crosses_cell(
    from: &Vec3,
    to: &Vec3,
    centre_um: &Vec3,
    radius_um: f64,
    margin_um: f64,
) -> bool {
    let finite = |v: &Vec3| v.iter().all(|c| c.is_finite());
    let all_finite = finite(from)
        && finite(to)
        && finite(centre_um)
        && radius_um.is_finite()
        && margin_um.is_finite();
    if !all_finite {
        return false;
    }
    let grown = radius_um + margin_um;
    let a = from - centre_um;
    if norm(&a) < grown {
        return false;
    }
    if norm(&(to - centre_um)) < radius_um - margin_um {
        return true;
    }
    let d = to - from;
    let dd = d.dot(&d);
    if dd.is_nan() || dd <= 0.0 || dd.is_infinite() {
        return false;
    }
    let s = -a.dot(&d) / dd;
    s > 0.0 && s < 1.0 && norm(&(a + d * s)) < grown
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p() -> AssistParams {
        AssistParams::default()
    }

    fn close(a: &Vec3, b: &Vec3, tol: f64) -> bool {
        (a - b).amax() <= tol
    }

    #[test]
    fn paper_defaults() {
        let p = p();
        assert_eq!(
            (p.d1_um, p.d2_um, p.beta, p.f_max_n, p.d3_um),
            (60.0, 30.0, 0.5, 0.8, 10.0)
        );
    }

    #[test]
    fn eq1_ideal_point_follows_the_holding_pipette() {
        // P_k^mean = (−20, 5, −3) µm relative to P_c^top(0) = (1, 2, 67); holding pipette moved
        // by (−4, 0.5, 1) µm since t = 0 → (−23, 7.5, 65).
        let s = ideal_point(
            &Vec3::new(-20.0, 5.0, -3.0),
            &Vec3::new(1.0, 2.0, 67.0),
            &Vec3::new(-4.0, 0.5, 1.0),
        );
        assert_eq!(s, Vec3::new(-23.0, 7.5, 65.0));
    }

    #[test]
    fn eq4_alpha_ends_and_between() {
        let p = p();
        assert_eq!(alpha(60.0, &p), 1.0);
        assert_eq!(alpha(1e300, &p), 1.0);
        assert_eq!(alpha(f64::INFINITY, &p), 1.0);
        assert_eq!(alpha(30.0, &p), 0.2);
        assert_eq!(alpha(0.0, &p), 0.2);
        assert_eq!(alpha(10.0, &p), 0.2);
        // 0.8·45/30 + (12 − 30)/30 = 1.2 − 0.6 = 0.6; 0.8·40/30 − 0.6 = 0.4667.
        assert!((alpha(45.0, &p) - 0.6).abs() < 1e-12);
        assert!((alpha(40.0, &p) - (0.8 * 40.0 / 30.0 - 0.6)).abs() < 1e-12);
        // Continuous at both ends and linear between.
        assert!((alpha(60.0 - 1e-9, &p) - 1.0).abs() < 1e-9);
        assert!((alpha(30.0 + 1e-9, &p) - 0.2).abs() < 1e-9);
        let slope = (alpha(50.0, &p) - alpha(35.0, &p)) / 15.0;
        assert!((slope - 0.8 / 30.0).abs() < 1e-12);
        assert!(alpha(f64::NAN, &p).is_nan());
    }

    #[test]
    fn eq3_blend_by_hand() {
        // α = 0.6, β = 0.5, G = (10, 0, −4), I = (1, 2, 3):
        // A = 0.3·G + 0.4·I = (3, 0, −1.2) + (0.4, 0.8, 1.2) = (3.4, 0.8, 0).
        let a = blend(
            0.6,
            0.5,
            &Vec3::new(10.0, 0.0, -4.0),
            &Vec3::new(1.0, 2.0, 3.0),
        );
        assert!(close(&a, &Vec3::new(3.4, 0.8, 0.0), 1e-12));
    }

    #[test]
    fn eq6_force_below_at_and_above_d3() {
        let p = p();
        // ‖A‖ = 5 < 10: F = 0.08 N/µm · A.
        let f = force(&Vec3::new(3.0, 4.0, 0.0), &p);
        assert!(close(&f, &Vec3::new(0.24, 0.32, 0.0), 1e-15));
        // ‖A‖ = 50 ≥ 10: F = 0.8 · A/‖A‖.
        let f = force(&Vec3::new(0.0, 30.0, -40.0), &p);
        assert!(close(&f, &Vec3::new(0.0, 0.48, -0.64), 1e-15));
        // At d3 exactly: the saturated branch, magnitude f_max.
        let f = force(&Vec3::new(0.0, 0.0, 10.0), &p);
        assert!(close(&f, &Vec3::new(0.0, 0.0, 0.8), 1e-15));
        // Continuous at d3.
        let below = force(&Vec3::new(0.0, 0.0, 10.0 - 1e-9), &p);
        assert!(close(&below, &f, 1e-9));
        assert_eq!(force(&Vec3::zeros(), &p), Vec3::zeros());
    }

    #[test]
    fn eq6_extremes_stay_bounded() {
        let p = p();
        let f = force(&Vec3::new(1e300, 1e300, -1e300), &p);
        assert!((f.norm() - 0.8).abs() < 1e-12 && f.norm() <= 0.8);
        assert!(close(
            &f,
            &(Vec3::new(1.0, 1.0, -1.0) * (0.8 / 3f64.sqrt())),
            1e-12
        ));
        let tiny = Vec3::new(5e-324, 0.0, 0.0);
        assert!(force(&tiny, &p).norm() <= 0.8);
        assert_eq!(force(&Vec3::new(f64::NAN, 0.0, 0.0), &p), Vec3::zeros());
        assert_eq!(
            force(&Vec3::new(f64::INFINITY, 0.0, 0.0), &p),
            Vec3::zeros()
        );
    }

    #[test]
    fn norm_and_unit_without_overflow() {
        assert_eq!(norm(&Vec3::new(3.0, 4.0, 0.0)), 5.0);
        assert!((norm(&Vec3::new(3e300, 4e300, 0.0)) / 5e300 - 1.0).abs() < 1e-15);
        assert!((norm(&Vec3::new(3e-320, 4e-320, 0.0)) / 5e-320 - 1.0).abs() < 1e-3);
        assert!((unit(&Vec3::new(3e-320, 4e-320, 0.0)) - Vec3::new(0.6, 0.8, 0.0)).norm() < 1e-3);
        assert!((unit(&Vec3::new(0.0, 1e308, 1e308)).norm() - 1.0).abs() < 1e-15);
        assert!(norm(&Vec3::new(f64::NAN, f64::INFINITY, 0.0)).is_nan());
        assert_eq!(norm(&Vec3::new(1.0, f64::NEG_INFINITY, 0.0)), f64::INFINITY);
    }

    #[test]
    fn nearest_point_first_of_equals() {
        let pts = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(10.0, 0.0, 0.0),
            Vec3::new(-10.0, 0.0, 0.0),
        ];
        assert_eq!(nearest(&pts, &Vec3::new(8.0, 1.0, 0.0)), Some(1));
        assert_eq!(nearest(&pts, &Vec3::new(-5.0, 0.0, 0.0)), Some(0));
        // Squared distances would overflow here; the scaled norms still order them.
        let far = [Vec3::new(-1e300, 0.0, 0.0), Vec3::new(1e300, 1e299, 0.0)];
        assert_eq!(nearest(&far, &Vec3::new(1e300, 0.0, 0.0)), Some(1));
        assert_eq!(nearest(&[], &Vec3::zeros()), None);
    }

    #[test]
    fn colour_bands_with_midpoint_boundary() {
        let p = p();
        assert_eq!(colour(60.0, &p), ColourBand::Red);
        assert_eq!(colour(1e9, &p), ColourBand::Red);
        assert_eq!(colour(59.9, &p), ColourBand::Orange);
        assert_eq!(colour(45.1, &p), ColourBand::Orange);
        // (d1 + d2)/2 = 45 µm belongs to sage green (paper: d2 < ‖d‖ ≤ boundary).
        assert_eq!(colour(45.0, &p), ColourBand::SageGreen);
        assert_eq!(colour(30.1, &p), ColourBand::SageGreen);
        assert_eq!(colour(30.0, &p), ColourBand::Green);
        assert_eq!(colour(0.0, &p), ColourBand::Green);
        // The paper's literal (d1 − d2)/2 = 15 µm would make 20 µm sage green; it is green here.
        assert_eq!(colour(20.0, &p), ColourBand::Green);
    }

    #[test]
    fn clamp_norm_never_exceeds_the_bound() {
        // The case the soak found, and a sweep of awkward magnitudes.
        for (i, max) in [0.6, 0.8, 1.0, 0.1, 1.4].into_iter().enumerate() {
            for k in 0..1000 {
                let a = (k as f64 * 0.37 + i as f64).sin() * 3.0;
                let v = Vec3::new(a, 1.0 - a, 0.3 * a + 0.01);
                assert!(clamp_norm(v, max).norm() <= max);
            }
        }
        let v = Vec3::new(0.1, 0.2, 0.0);
        assert_eq!(clamp_norm(v, 1.0), v);
        // Huge finite vectors keep their direction instead of overflowing the norm.
        let h = clamp_norm(Vec3::new(f64::MAX, -f64::MAX, 0.0), 1.0);
        assert!(h.norm() <= 1.0 && h.norm() > 1.0 - 1e-12, "{h:?}");
        assert!((h.x + h.y).abs() < 1e-12 && h.x > 0.0, "{h:?}");
        // Non-finite vectors come back non-finite, for the caller to refuse.
        assert!(!clamp_norm(Vec3::new(f64::NAN, 0.0, 1.0), 1.0).x.is_finite());
        assert!(
            !clamp_norm(Vec3::new(f64::INFINITY, 0.0, 1.0), 1.0)
                .x
                .is_finite()
        );
    }

    #[test]
    fn segment_crossing_through_ending_on_and_touching() {
        let c = Vec3::zeros();
        let (r, m) = (67.0, 10.0);
        // From under the cell to over it: through.
        let below = Vec3::new(0.0, 0.0, -90.0);
        assert!(segment_crosses_cell(
            &below,
            &Vec3::new(0.0, 0.0, 90.0),
            &c,
            r,
            m
        ));
        // Ending deep inside the cell.
        assert!(segment_crosses_cell(
            &below,
            &Vec3::new(0.0, 0.0, -20.0),
            &c,
            r,
            m
        ));
        // Ending on the cell top from above: the approach to a stroke, not a crossing.
        let above = Vec3::new(0.0, 20.0, 120.0);
        assert!(!segment_crosses_cell(
            &above,
            &Vec3::new(0.0, 0.0, 66.0),
            &c,
            r,
            m
        ));
        // Passing beside the cell within the margin: crossing; beyond it: not.
        let side = |y: f64| (Vec3::new(-120.0, y, 0.0), Vec3::new(120.0, y, 0.0));
        let (f, t) = side(72.0);
        assert!(segment_crosses_cell(&f, &t, &c, r, m));
        let (f, t) = side(80.0);
        assert!(!segment_crosses_cell(&f, &t, &c, r, m));
        // A tip touching the cell is not judged.
        let touching = Vec3::new(0.0, 0.0, 70.0);
        assert!(!segment_crosses_cell(
            &touching,
            &Vec3::new(0.0, 0.0, -90.0),
            &c,
            r,
            m
        ));
        // Non-finite: false, no panic.
        assert!(!segment_crosses_cell(
            &Vec3::repeat(f64::NAN),
            &below,
            &c,
            r,
            m
        ));
        assert!(!segment_crosses_cell(&below, &below, &c, r, m));
    }
}
