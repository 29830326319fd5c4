//! A synthetic brightfield frame of the scene as the objective sees it: a top view along the
//! optical axis (−z) of the cell (zona and ooplasm), its polar body, the holding pipette and the
//! injection pipette, each blurred by its own distance from the focal plane. The operator model
//! reads depth only as the tip's unsigned defocus `|z_tip − z_focus|` ([`crate::sensors::Image`],
//! docs/DESIGN.md, "Microscope image"); this frame draws that blur, with the focal plane of
//! [`Microscope`] (the cell's equator at t = 0).
//!
//! Optics (a dry 10× objective, the tracker's, [`crate::sensors::TrackerConfig`]): numerical
//! aperture [`NA`], light [`WAVELENGTH_UM`], medium index [`MEDIUM_INDEX`]. Every object is a
//! thin absorber (brightfield's weak-absorption picture: absorbances add, so each object can be
//! blurred on its own and the layers summed). An object at defocus Δz is blurred by a Gaussian of
//! σ(Δz) = √(σ_d² + (½·tan α·max(0, |Δz| − DOF/2))²): σ_d the diffraction limit
//! ([`diffraction_sigma_um`]), α the half-angle of the objective's cone in the medium
//! (sin α = NA / n), DOF the depth of field ([`depth_of_field_um`]); ½·tan α·|Δz| is the σ of a
//! uniform disc of the geometric blur circle's radius tan α·|Δz|. The pipettes lie along x in
//! one plane (the sim's needle is horizontal, `sim`'s `needle.rs`), so each is at one depth.
//!
//! Deterministic: no noise, the same scene gives the same bytes.

use crate::Vec3;
use crate::sensors::Microscope;

/// Frame side, pixels (square): small enough for a policy's image encoder, large enough that the
/// 8 µm tip spans about 2.7 px.
pub const FRAME_PX: usize = 96;
/// Field of view across the frame, µm (3 µm/px): the cell (Ø 134.59 µm), the holding pipette's
/// mouth at −R with its 100 µm outer diameter, and the tip's start 25 µm beyond the outline in +x
/// (docs/DESIGN.md, "Demonstrations") all inside, centred on the cell at t = 0 (the origin).
pub const FIELD_UM: f64 = 288.0;
/// Numerical aperture of the objective: a 10× dry achromat (the common 10×/0.25 of inverted
/// micromanipulation microscopes; the tracker's 10× objective, `TrackerConfig`).
pub const NA: f64 = 0.25;
/// Wavelength of the illumination, µm (green, the middle of a halogen lamp's visible band).
pub const WAVELENGTH_UM: f64 = 0.55;
/// Refractive index of the medium around the cell (water-based culture medium).
pub const MEDIUM_INDEX: f64 = 1.33;
/// Camera pixel, µm, and the objective's magnification (the tracker's 6.5 µm pixel at 10×).
pub const CAMERA_PIXEL_UM: f64 = 6.5;
/// Magnification of the objective.
pub const MAGNIFICATION: f64 = 10.0;
/// Zona pellucida thickness drawn, µm (the sim's `zona_thickness_um` default).
pub const ZONA_UM: f64 = 15.0;
/// Polar body diameter, µm (the sim's `polar_body_diameter_um` default).
pub const POLAR_BODY_DIAMETER_UM: f64 = 12.0;
/// Injection pipette outer diameter at the tip, µm, and its taper half-angle, degrees (the sim's
/// `tip_diameter_um` and `needle_taper_half_angle_deg` defaults).
pub const TIP_DIAMETER_UM: f64 = 8.0;
/// Taper half-angle of the injection pipette behind its tip, degrees.
pub const TAPER_HALF_ANGLE_DEG: f64 = 4.0;
/// Holding pipette inner and outer diameters at the mouth, µm (the sim's
/// `holding_inner_diameter_um` 25 µm; outer Ø ≈ 100 µm, its `holding_seal_radius_um` note).
pub const HOLDING_INNER_DIAMETER_UM: f64 = 25.0;
/// Holding pipette outer diameter, µm.
pub const HOLDING_OUTER_DIAMETER_UM: f64 = 100.0;
/// Background brightness (0..1): the lit field below saturation, as an exposure is set.
pub const BACKGROUND: f64 = 0.85;

/// Absorbances (fraction of light removed) of each object, chosen to look like a porcine oocyte
/// in brightfield: a dark, lipid-rich ooplasm, a paler zona, glass walls darker than their lumen.
const OOPLASM_ABS: f64 = 0.45;
const ZONA_ABS: f64 = 0.2;
const POLAR_BODY_ABS: f64 = 0.4;
const NEEDLE_ABS: f64 = 0.55;
const HOLDING_WALL_ABS: f64 = 0.35;
const HOLDING_LUMEN_ABS: f64 = 0.05;

/// Depth of field of the objective, µm: λ·n/NA² + n·e/(M·NA) (the wave-optical term plus the
/// camera pixel's term; n = 1, the air between a dry objective and the dish). ≈ 11.4 µm.
pub fn depth_of_field_um() -> f64 {
    WAVELENGTH_UM / (NA * NA) + CAMERA_PIXEL_UM / (MAGNIFICATION * NA)
}

/// σ of the in-focus point spread, µm (0.21·λ/NA, the Gaussian fit of the Airy disc).
pub fn diffraction_sigma_um() -> f64 {
    0.21 * WAVELENGTH_UM / NA
}

/// σ of the Gaussian blur of an object at `defocus_um` from the focal plane, µm (module docs).
/// Even in the defocus: blur looks the same above and below focus.
pub fn blur_sigma_um(defocus_um: f64) -> f64 {
    let sin_a = NA / MEDIUM_INDEX;
    let tan_a = sin_a / (1.0 - sin_a * sin_a).sqrt();
    let out = (defocus_um.abs() - 0.5 * depth_of_field_um()).max(0.0);
    let geometric = 0.5 * tan_a * out;
    (diffraction_sigma_um().powi(2) + geometric * geometric).sqrt()
}

/// What the frame shows, in the camera frame (docs/DESIGN.md, "Frames and units"), µm and rad.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scene {
    /// Cell centre, µm.
    pub cell_centre_um: Vec3,
    /// Cell radius, µm.
    pub cell_radius_um: f64,
    /// Polar-body angle θ about +x from +y, rad.
    pub polar_body_angle_rad: f64,
    /// Injection pipette tip `P_i`, µm.
    pub tip_um: Vec3,
    /// Holding pipette reference point `P_h` (its mouth), µm.
    pub holding_um: Vec3,
}

/// One layer: an absorbance map at one depth.
struct Layer {
    absorbance: Vec<f64>,
    defocus_um: f64,
}

/// Pixel centre `(col, row)` → camera-frame `(x, y)`, µm: +x to the right, +y up (row 0 at the
/// top), the frame centred on x = y = 0.
fn pixel_xy(col: usize, row: usize) -> (f64, f64) {
    let px = FIELD_UM / FRAME_PX as f64;
    let half = 0.5 * FIELD_UM;
    (
        -half + (col as f64 + 0.5) * px,
        half - (row as f64 + 0.5) * px,
    )
}

/// Coverage of a pixel by a region whose signed distance (negative inside) at the pixel centre
/// is `d_um`: a one-pixel linear ramp across the edge (anti-aliasing).
fn coverage(d_um: f64) -> f64 {
    let px = FIELD_UM / FRAME_PX as f64;
    (0.5 - d_um / px).clamp(0.0, 1.0)
}

fn layer(defocus_um: f64, f: impl Fn(f64, f64) -> f64) -> Layer {
    let mut absorbance = vec![0.0; FRAME_PX * FRAME_PX];
    for row in 0..FRAME_PX {
        for col in 0..FRAME_PX {
            let (x, y) = pixel_xy(col, row);
            absorbance[row * FRAME_PX + col] = f(x, y);
        }
    }
    Layer {
        absorbance,
        defocus_um,
    }
}

/// Separable Gaussian blur of `img` (FRAME_PX²) by `sigma_px`, edges clamped.
fn blur(img: &mut [f64], sigma_px: f64) {
    if sigma_px < 1e-3 {
        return;
    }
    let radius = (3.0 * sigma_px).ceil() as isize;
    let kernel: Vec<f64> = (-radius..=radius)
        .map(|k| (-0.5 * (k as f64 / sigma_px).powi(2)).exp())
        .collect();
    let norm: f64 = kernel.iter().sum();
    let n = FRAME_PX as isize;
    let mut tmp = vec![0.0; img.len()];
    for pass in 0..2 {
        let src: &[f64] = if pass == 0 { img } else { &tmp };
        let mut out = vec![0.0; src.len()];
        for r in 0..n {
            for c in 0..n {
                let mut acc = 0.0;
                for (i, w) in kernel.iter().enumerate() {
                    let k = i as isize - radius;
                    let (rr, cc) = if pass == 0 {
                        (r, (c + k).clamp(0, n - 1))
                    } else {
                        ((r + k).clamp(0, n - 1), c)
                    };
                    acc += w * src[(rr * n + cc) as usize];
                }
                out[(r * n + c) as usize] = acc / norm;
            }
        }
        if pass == 0 {
            tmp = out;
        } else {
            img.copy_from_slice(&out);
        }
    }
}

/// The frame of `scene` under `microscope`: FRAME_PX × FRAME_PX grey levels, row-major from the
/// top-left (+y up, +x right), 0 black … 255 white.
pub fn render(scene: &Scene, microscope: &Microscope) -> Vec<u8> {
    let focus = microscope.focus_z_um;
    let c = scene.cell_centre_um;
    let r = scene.cell_radius_um;
    let theta = scene.polar_body_angle_rad;
    let pb = Vec3::new(c.x, c.y + r * theta.cos(), c.z + r * theta.sin());
    let pb_r = 0.5 * POLAR_BODY_DIAMETER_UM;
    let t = scene.tip_um;
    let h = scene.holding_um;
    let tan_taper = TAPER_HALF_ANGLE_DEG.to_radians().tan();
    let tip_r = 0.5 * TIP_DIAMETER_UM;
    let (h_in, h_out) = (
        0.5 * HOLDING_INNER_DIAMETER_UM,
        0.5 * HOLDING_OUTER_DIAMETER_UM,
    );
    let layers = [
        // the cell: its outline (the equator) in the focal plane at t = 0
        layer(c.z - focus, |x, y| {
            let d = ((x - c.x).powi(2) + (y - c.y).powi(2)).sqrt();
            ZONA_ABS * coverage(d - r) + (OOPLASM_ABS - ZONA_ABS) * coverage(d - (r - ZONA_UM))
        }),
        // the polar body, out of focus by R·sin θ
        layer(pb.z - focus, |x, y| {
            let d = ((x - pb.x).powi(2) + (y - pb.y).powi(2)).sqrt();
            POLAR_BODY_ABS * coverage(d - pb_r)
        }),
        // the holding pipette: a tube along −x from its mouth at P_h
        layer(h.z - focus, |x, y| {
            let behind = x - h.x; // < 0 behind the mouth
            let dy = (y - h.y).abs();
            let inside_tube = coverage(behind);
            inside_tube
                * (HOLDING_WALL_ABS * coverage(dy - h_out)
                    + (HOLDING_LUMEN_ABS - HOLDING_WALL_ABS) * coverage(dy - h_in))
        }),
        // the injection pipette: a cone along +x from its rounded tip at P_i
        layer(t.z - focus, |x, y| {
            let s = (x - t.x).max(0.0);
            let radius = tip_r + s * tan_taper;
            let d = if x >= t.x {
                (y - t.y).abs() - radius
            } else {
                ((x - t.x).powi(2) + (y - t.y).powi(2)).sqrt() - tip_r
            };
            NEEDLE_ABS * coverage(d)
        }),
    ];
    let px = FIELD_UM / FRAME_PX as f64;
    let mut total = vec![0.0; FRAME_PX * FRAME_PX];
    for mut l in layers {
        blur(&mut l.absorbance, blur_sigma_um(l.defocus_um) / px);
        for (t, a) in total.iter_mut().zip(&l.absorbance) {
            *t += a;
        }
    }
    total
        .iter()
        .map(|a| (255.0 * BACKGROUND * (1.0 - a.min(0.95))).round() as u8)
        .collect()
}

/// Gradient energy of `frame` in the square of half-side `half_px` around pixel `(col, row)`:
/// Σ (∂x I)² + (∂y I)² by central differences — the focus measure of autofocus (Tenengrad
/// without the threshold). Larger is sharper.
pub fn gradient_energy(frame: &[u8], col: usize, row: usize, half_px: usize) -> f64 {
    let n = FRAME_PX;
    let at = |c: usize, r: usize| f64::from(frame[r * n + c]);
    let mut e = 0.0;
    for r in row.saturating_sub(half_px).max(1)..(row + half_px + 1).min(n - 1) {
        for c in col.saturating_sub(half_px).max(1)..(col + half_px + 1).min(n - 1) {
            let gx = 0.5 * (at(c + 1, r) - at(c - 1, r));
            let gy = 0.5 * (at(c, r + 1) - at(c, r - 1));
            e += gx * gx + gy * gy;
        }
    }
    e
}

/// The pixel `(col, row)` that holds camera-frame `(x, y)`, µm (clamped into the frame).
pub fn pixel_of(x_um: f64, y_um: f64) -> (usize, usize) {
    let px = FIELD_UM / FRAME_PX as f64;
    let half = 0.5 * FIELD_UM;
    let col = ((x_um + half) / px)
        .floor()
        .clamp(0.0, (FRAME_PX - 1) as f64) as usize;
    let row = ((half - y_um) / px)
        .floor()
        .clamp(0.0, (FRAME_PX - 1) as f64) as usize;
    (col, row)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(tip_z: f64) -> Scene {
        let r = 67.295;
        Scene {
            cell_centre_um: Vec3::zeros(),
            cell_radius_um: r,
            polar_body_angle_rad: 0.0,
            // beside the cell and clear of it: the window around the tip holds the needle only
            tip_um: Vec3::new(r + 25.0, 60.0, tip_z),
            holding_um: Vec3::new(-r, 0.0, 0.0),
        }
    }

    #[test]
    fn the_tips_sharpness_falls_with_its_distance_from_the_focal_plane_and_not_its_sign() {
        let m = Microscope::focused_on(&Vec3::zeros());
        let (col, row) = pixel_of(67.295 + 25.0, 60.0);
        let energy = |z: f64| gradient_energy(&render(&scene(z), &m), col, row, 6);
        let depths = [0.0, 25.0, 50.0, 100.0, 150.0, 300.0];
        let e: Vec<f64> = depths.iter().map(|&z| energy(z)).collect();
        for k in 1..e.len() {
            assert!(
                e[k] < e[k - 1],
                "gradient energy at |Δz| = {} µm ({}) is not below {} µm's ({})",
                depths[k],
                e[k],
                depths[k - 1],
                e[k - 1]
            );
        }
        assert!(e[0] > 4.0 * e[3], "in focus {} vs 100 µm {}", e[0], e[3]);
        for &z in &depths {
            assert_eq!(
                render(&scene(z), &m),
                render(&scene(-z), &m),
                "blur differs above and below focus at {z} µm"
            );
        }
    }

    #[test]
    fn blur_sigma_is_flat_inside_the_depth_of_field_then_grows() {
        let dof = depth_of_field_um();
        assert!((11.0..12.0).contains(&dof), "{dof}");
        let s0 = blur_sigma_um(0.0);
        assert_eq!(s0, blur_sigma_um(0.49 * dof));
        assert!(blur_sigma_um(0.6 * dof) > s0);
        // 150 µm out: σ ≈ ½·0.191·144 ≈ 13.8 µm, 4.6 px
        assert!((13.0..14.5).contains(&blur_sigma_um(150.0)));
    }

    #[test]
    fn the_frame_is_deterministic_and_shows_the_objects_where_they_are() {
        let m = Microscope::focused_on(&Vec3::zeros());
        let s = scene(0.0);
        let f = render(&s, &m);
        assert_eq!(f.len(), FRAME_PX * FRAME_PX);
        assert_eq!(f, render(&s, &m));
        let at = |x: f64, y: f64| {
            let (c, r) = pixel_of(x, y);
            f[r * FRAME_PX + c]
        };
        let bg = at(100.0, -120.0);
        assert_eq!(bg, (255.0 * BACKGROUND).round() as u8);
        assert!(u16::from(at(0.0, -20.0)) < u16::from(bg) * 2 / 3, "ooplasm");
        assert!(at(140.0, 60.0) < bg, "needle shaft");
        assert!(at(-120.0, 40.0) < bg, "holding pipette wall");
        // polar body at 12 o'clock on the outline (θ = 0), darker than the zona beside it
        assert!(at(0.0, 64.0) < at(20.0, 62.0));
    }
}
