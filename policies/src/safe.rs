//! `c_safe`, beyond the paper: condition (c) with `P_A(t)` kept off the cell. It is **not** the
//! paper's system and every report says so.
//!
//! Each step runs (c) ([`GmmLstm`], eqs. 1–6) and then looks at the straight segment from the tip
//! to (c)'s `P_A(t)`. Where that segment would cross the cell outline grown by
//! [`CROSSING_MARGIN_UM`] (the rule of [`equations::segment_crosses_cell`], judged on this
//! controller's estimate of the cell, grown by [`SAFE_GUARD_UM`] more), `P_A(t)` is replaced by the
//! point at distance `‖A(t)‖` along the route around the cell: the tangent from the tip to a
//! sphere [`SAFE_GUARD_UM`] + 1 µm outside the grown outline (towards the side of (c)'s `P_A`),
//! stopping at the tangent point; from a tip already within that sphere, a step outward and
//! around (45° between the outward normal and the way round), which never brings the tip nearer
//! the cell. `A(t)` becomes `P_A(t) − P_i(t)` and the force is eq. 6 of it, so it is bounded by
//! `f_max` as in (c); α, d, the nearest point and the colour are (c)'s.
//!
//! The cell: the holding pipette holds the oocyte at its equator (the sim's scene puts its mouth
//! at the centre's height), so at `reset` the radius is estimated as `P_c^top(0).z − P_h(0).z`
//! and each step the centre is `P_c^top(t) − R ẑ`. Without a finite, positive estimate the
//! controller gives (c)'s output unchanged. Allocation-free, never panics.

use crate::controller::{ControllerInput, ControllerOutput};
use crate::equations::{self, CROSSING_MARGIN_UM};
use crate::{AssistParams, Controller, GmmLstm, GmmModel, LstmModel, PolicyError, Vec3};

/// How much further out than the grown outline this controller keeps the segment, µm: the
/// tracked cell top and the encoders carry ~1 µm of noise (the tracker's z noise), so 3 σ.
pub const SAFE_GUARD_UM: f64 = 3.0;

/// The cell-aware variant of (c): condition `c_safe` (module docs).
pub struct GmmLstmSafe {
    inner: GmmLstm,
    radius_um: Option<f64>,
}

impl GmmLstmSafe {
    /// Validates the parameters and models as [`GmmLstm::new`] does.
    pub fn new(g: GmmModel, m: LstmModel, p: AssistParams) -> Result<Self, PolicyError> {
        Ok(Self {
            inner: GmmLstm::new(g, m, p)?,
            radius_um: None,
        })
    }

    /// The cell radius estimated at the last reset, µm.
    pub fn cell_radius_um(&self) -> Option<f64> {
        self.radius_um
    }
}

/// A unit vector perpendicular to `e1` in the plane of `e1` and `w` (towards `w`), falling back
/// to +x, then +y, where `w` is (nearly) along `e1`.
fn way_round(e1: &Vec3, w: &Vec3) -> Vec3 {
    for v in [*w, Vec3::x(), Vec3::y()] {
        let p = v - e1 * v.dot(e1);
        let n = equations::norm(&p);
        if n.is_finite() && n > 1e-9 * equations::norm(&v).max(1.0) {
            return p / n;
        }
    }
    Vec3::z()
}

/// `P_A` rerouted around the sphere (`centre`, `radius` = the cell estimate), or `None` where
/// the segment `tip → p_a` stays clear (or the tip is touching the cell).
pub(crate) fn reroute(tip: &Vec3, p_a: &Vec3, centre: &Vec3, radius: f64) -> Option<Vec3> {
    let m = CROSSING_MARGIN_UM;
    let guarded = radius + m + SAFE_GUARD_UM;
    let a = tip - centre;
    let r = equations::norm(&a);
    // a tip at the cell (within the outline + margin, less the guard): stroking or in contact
    if r.is_nan() || r < radius + m - SAFE_GUARD_UM {
        return None;
    }
    let d = p_a - tip;
    let len = equations::norm(&d);
    let deep = equations::norm(&(p_a - centre)) < radius + SAFE_GUARD_UM - m;
    let through = {
        let dd = d.dot(&d);
        let s = if dd > 0.0 { -a.dot(&d) / dd } else { 0.0 };
        s > 0.0 && s < 1.0 && equations::norm(&(a + d * s)) < guarded
    };
    if !(deep || through) || !len.is_finite() {
        return None;
    }
    let e1 = a / r;
    let e2 = way_round(&e1, &(p_a - centre));
    let route = guarded + 1.0;
    if r > route {
        let cos = route / r;
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        let touch = centre + (e1 * cos + e2 * sin) * route;
        let leg = touch - tip;
        let leg_len = equations::norm(&leg);
        if leg_len.is_nan() || leg_len <= 0.0 {
            return Some(*tip);
        }
        Some(tip + leg * (len.min(leg_len) / leg_len))
    } else {
        Some(tip + equations::unit(&(e1 + e2)) * len)
    }
}

impl Controller for GmmLstmSafe {
    fn name(&self) -> &'static str {
        "c_safe"
    }

    fn reset(&mut self, first: &ControllerInput) {
        self.inner.reset(first);
        let r = first.cell_top_um.z - first.holding_um.z;
        self.radius_um = (r.is_finite() && r > 0.0).then_some(r);
    }

    fn step(&mut self, input: &ControllerInput) -> ControllerOutput {
        let out = self.inner.step(input);
        let Some(radius) = self.radius_um else {
            return out;
        };
        if !out.faults.is_empty() || !input.is_finite() {
            return out;
        }
        let centre = input.cell_top_um - Vec3::new(0.0, 0.0, radius);
        let tip = input.pipette_um;
        match reroute(&tip, &out.assistance_position_um, &centre, radius) {
            Some(p_a) if p_a.iter().all(|c| c.is_finite()) => {
                let a = p_a - tip;
                let params = self.inner.params().cloned().unwrap_or_default();
                ControllerOutput {
                    assistance_um: a,
                    assistance_position_um: p_a,
                    force_n: equations::force(&a, &params),
                    ..out
                }
            }
            _ => out,
        }
    }

    fn ideal_points_um(&self) -> &[Vec3] {
        self.inner.ideal_points_um()
    }

    fn params(&self) -> Option<&AssistParams> {
        self.inner.params()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Standardisation;
    use crate::{ControllerInput, synthetic_models};

    /// One Gaussian at the cell top (`P_c^top(0)` + 0): from under the cell it lies across it.
    fn top_gmm() -> GmmModel {
        GmmModel {
            means_um: vec![[0.0, 0.0, 0.0]],
            weights: vec![1.0],
            covariances: vec![[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]],
            standardisation: Standardisation {
                mean: [0.0, 0.0, 0.0],
                std: [1.0, 1.0, 1.0],
            },
        }
    }

    /// Done-when (iii): for a GMM whose nearest mean lies across the cell, (c)'s segment from
    /// the tip to `P_A` crosses the cell outline + margin from most tips under and beside the
    /// cell, c_safe's from none; its force stays within f_max.
    #[test]
    fn c_safe_keeps_the_segment_off_the_cell_where_c_crosses_it() {
        let r = 67.3;
        let (top, hold) = (Vec3::new(0.0, 0.0, r), Vec3::new(-140.0, 0.0, 0.0));
        let lstm = synthetic_models(3).lstm;
        let p = AssistParams::default();
        let mut c = GmmLstm::new(top_gmm(), lstm.clone(), p.clone()).unwrap();
        let mut safe = GmmLstmSafe::new(top_gmm(), lstm, p.clone()).unwrap();
        let (mut judged, mut c_crossed) = (0, 0);
        for zi in 0..=12 {
            for xi in -8..=8 {
                for y in [-30.0, 0.0, 25.0] {
                    let tip = Vec3::new(f64::from(xi) * 15.0, y, -40.0 - f64::from(zi) * 12.0);
                    if tip.norm() < r + CROSSING_MARGIN_UM {
                        continue;
                    }
                    let first = ControllerInput {
                        t_s: 0.0,
                        cell_top_um: top,
                        pipette_um: tip,
                        holding_um: hold,
                    };
                    c.reset(&first);
                    safe.reset(&first);
                    assert_eq!(safe.cell_radius_um(), Some(r));
                    let oc = c.step(&first);
                    let os = safe.step(&first);
                    judged += 1;
                    let centre = Vec3::zeros();
                    let m = CROSSING_MARGIN_UM;
                    c_crossed += usize::from(equations::segment_crosses_cell(
                        &tip,
                        &oc.assistance_position_um,
                        &centre,
                        r,
                        m,
                    ));
                    assert!(
                        !equations::segment_crosses_cell(
                            &tip,
                            &os.assistance_position_um,
                            &centre,
                            r,
                            m
                        ),
                        "tip {tip:?}: P_A {:?}",
                        os.assistance_position_um
                    );
                    assert!(os.is_finite() && os.force_n.norm() <= p.f_max_n);
                    assert_eq!(os.nearest, oc.nearest);
                }
            }
        }
        assert!(
            c_crossed * 2 > judged,
            "(c) crossed from {c_crossed} of {judged} tips"
        );
    }

    #[test]
    fn c_safe_leaves_c_alone_where_the_segment_is_clear() {
        let r = 67.3;
        let lstm = synthetic_models(3).lstm;
        let p = AssistParams::default();
        let mut c = GmmLstm::new(top_gmm(), lstm.clone(), p.clone()).unwrap();
        let mut safe = GmmLstmSafe::new(top_gmm(), lstm, p).unwrap();
        let first = ControllerInput {
            t_s: 0.0,
            cell_top_um: Vec3::new(0.0, 0.0, r),
            pipette_um: Vec3::new(0.0, 10.0, r + 150.0),
            holding_um: Vec3::new(-140.0, 0.0, 0.0),
        };
        c.reset(&first);
        safe.reset(&first);
        assert_eq!(c.step(&first), safe.step(&first));
        // no usable radius (holding above the cell top): (c) unchanged
        let odd = ControllerInput {
            holding_um: Vec3::new(-140.0, 0.0, 500.0),
            pipette_um: Vec3::new(0.0, 0.0, -120.0),
            ..first
        };
        c.reset(&odd);
        safe.reset(&odd);
        assert_eq!(safe.cell_radius_um(), None);
        assert_eq!(c.step(&odd), safe.step(&odd));
    }
}
