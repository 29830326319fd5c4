//! Sensors of the lab setup: the camera tracker the assistance system reads, the motor encoders,
//! the microscope image the operator looks at, and the assistance display (paper IV-E2).

use std::f64::consts::PI;

use microassist_policies::ColourBand;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::non_negative;
use crate::{EnvError, Vec3};

/// The ground truth the sensors sample, copied from the simulator's tick report.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Truth {
    /// Simulated time, s.
    pub t_s: f64,
    /// Cell centre, µm.
    pub cell_centre_um: Vec3,
    /// Cell top `P_c^top`, µm.
    pub cell_top_um: Vec3,
    /// Cell radius, µm.
    pub cell_radius_um: f64,
    /// Polar-body angle θ ∈ [0, 2π) (docs/DESIGN.md, "Frames and units"), rad.
    pub polar_body_angle_rad: f64,
    /// Injection pipette tip `P_i`, µm.
    pub tip_um: Vec3,
    /// Holding pipette reference point `P_h`, µm.
    pub holding_um: Vec3,
}

/// Camera-tracker configuration (the `tracker` table of a task file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// σ of the tracked cell top in x and y, µm. 0.5 µm: sub-pixel template tracking at about
    /// 1 px precision with a 10× objective on a 6.5 µm-pixel camera (0.65 µm/px).
    pub noise_xy_um: f64,
    /// σ of the tracked cell top in z, µm. z comes from the sphere assumption and the focal
    /// plane, not from the image directly, so it is taken twice as noisy as x, y.
    pub noise_z_um: f64,
    /// σ of the tracked polar-body angle, degrees (a ~10 µm body on a 67 µm radius at 1 px).
    pub noise_angle_deg: f64,
    /// Frames of latency (docs/DESIGN.md, "Camera tracker": one frame at 25 Hz, i.e. 40 ms).
    pub latency_frames: usize,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            noise_xy_um: 0.5,
            noise_z_um: 1.0,
            noise_angle_deg: 1.0,
            latency_frames: 1,
        }
    }
}

impl TrackerConfig {
    /// Refuses negative or non-finite noise and more than 25 frames (1 s) of latency.
    pub fn validate(&self, file: &str) -> Result<(), EnvError> {
        non_negative(file, "tracker.noise_xy_um", self.noise_xy_um)?;
        non_negative(file, "tracker.noise_z_um", self.noise_z_um)?;
        non_negative(file, "tracker.noise_angle_deg", self.noise_angle_deg)?;
        if self.latency_frames > 25 {
            return Err(crate::error::invalid(
                file,
                "tracker.latency_frames",
                format!("at most 25 frames (1 s), got {}", self.latency_frames),
            ));
        }
        Ok(())
    }
}

/// One tracker output: what the assistance system knows about the cell.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TrackerReading {
    /// Time of the frame the reading was computed from, s.
    pub t_s: f64,
    /// Tracked `P_c^top`, µm.
    pub cell_top_um: Vec3,
    /// Tracked polar-body angle θ ∈ [0, 2π), rad.
    pub polar_body_angle_rad: f64,
}

/// The camera tracker: noisy `P_c^top` and θ at the control rate with a fixed frame latency.
#[derive(Clone, Debug)]
pub struct CameraTracker {
    cfg: TrackerConfig,
    rng: ChaCha8Rng,
    /// Ring of the last `latency_frames + 1` readings, newest last.
    frames: Vec<TrackerReading>,
}

impl CameraTracker {
    /// A tracker with its own noise stream.
    pub fn new(cfg: TrackerConfig, rng: ChaCha8Rng) -> Self {
        let cap = cfg.latency_frames + 1;
        Self {
            cfg,
            rng,
            frames: Vec::with_capacity(cap),
        }
    }

    /// Takes a frame of `truth` and returns the reading that is `latency_frames` old (the first
    /// frames repeat the oldest reading until the pipeline is full).
    pub fn observe(&mut self, truth: &Truth) -> TrackerReading {
        let n = |rng: &mut ChaCha8Rng, s: f64| -> f64 {
            let z: f64 = StandardNormal.sample(rng);
            z * s
        };
        let top = truth.cell_top_um
            + Vec3::new(
                n(&mut self.rng, self.cfg.noise_xy_um),
                n(&mut self.rng, self.cfg.noise_xy_um),
                n(&mut self.rng, self.cfg.noise_z_um),
            );
        let angle = (truth.polar_body_angle_rad
            + n(&mut self.rng, self.cfg.noise_angle_deg.to_radians()))
        .rem_euclid(2.0 * PI);
        let reading = TrackerReading {
            t_s: truth.t_s,
            cell_top_um: top,
            polar_body_angle_rad: angle,
        };
        if self.frames.len() == self.cfg.latency_frames + 1 {
            self.frames.remove(0);
        }
        self.frames.push(reading);
        self.frames[0]
    }
}

/// Motor encoders: the micromanipulators report `P_i` and `P_h` exactly (docs/DESIGN.md, "Motors").
#[derive(Clone, Copy, Debug, Default)]
pub struct Encoders;

impl Encoders {
    /// `(P_i, P_h)`, µm.
    pub fn read(&self, truth: &Truth) -> (Vec3, Vec3) {
        (truth.tip_um, truth.holding_um)
    }
}

/// The microscope image as a person sees it: x and y sharp, z only as unsigned defocus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Image {
    /// Time of the image, s.
    pub t_s: f64,
    /// Tip position in the image plane, µm.
    pub tip_xy_um: [f64; 2],
    /// Cell outline centre in the image plane, µm.
    pub cell_xy_um: [f64; 2],
    /// Cell outline radius, µm (sharp: the equator is in focus).
    pub cell_radius_um: f64,
    /// Blur of the tip: |z_tip − z_focus|, µm. The sign is not visible: blur looks the same
    /// above and below the focal plane.
    pub tip_defocus_um: f64,
    /// Polar body's image y relative to the cell outline centre, µm (`R cos θ`).
    pub polar_body_y_um: f64,
}

/// The microscope: focal plane fixed at the cell's equator at t = 0 (docs/DESIGN.md, "Frames and
/// units": θ = 0 is "in focus at the equator"), plus `focus_offset_um`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Microscope {
    /// z of the focal plane, µm.
    pub focus_z_um: f64,
}

impl Microscope {
    /// Focus on the equator of the cell whose centre is `centre` at t = 0.
    pub fn focused_on(centre: &Vec3) -> Self {
        Self {
            focus_z_um: centre.z,
        }
    }

    /// The image of `truth`. Nothing signed in z leaves this function.
    pub fn image(&self, truth: &Truth) -> Image {
        let r = truth.cell_radius_um;
        Image {
            t_s: truth.t_s,
            tip_xy_um: [truth.tip_um.x, truth.tip_um.y],
            cell_xy_um: [truth.cell_centre_um.x, truth.cell_centre_um.y],
            cell_radius_um: r,
            tip_defocus_um: (truth.tip_um.z - self.focus_z_um).abs(),
            polar_body_y_um: r * truth.polar_body_angle_rad.cos(),
        }
    }
}

/// What the assistance display shows, drawn on the 2-D microscope image (paper IV-E2,
/// docs/DESIGN.md, "Display"): `A(t)` as an arrow from the tip and `P_A(t)` as a point, both
/// projected on the image plane, the arrow coloured by the band of ‖d‖, the ideal trajectory points
/// with their d2 circles, the nearest highlighted. It carries no depth: a signed z is not drawn
/// anywhere on the image, so depth reaches the person only through defocus and the force.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Display {
    /// `A(t)` in the image plane (x, y), µm; `None` when nothing is shown.
    pub assistance_xy_um: Option<[f64; 2]>,
    /// `P_A(t)` in the image plane, µm.
    pub assistance_position_xy_um: Option<[f64; 2]>,
    /// Colour of the arrow by ‖d‖ (a 3-D distance, shown only as one of four colours).
    pub colour: Option<ColourBand>,
    /// The ideal trajectory points in the image plane, µm.
    pub ideal_points_xy_um: Vec<[f64; 2]>,
    /// Radius of the circle drawn around each ideal point (d2), µm.
    pub ideal_spread_um: Option<f64>,
    /// Index of the highlighted (nearest) ideal point.
    pub nearest: Option<usize>,
}

fn xy(v: &Vec3) -> [f64; 2] {
    [v.x, v.y]
}

impl Display {
    /// Draws the assistance for a tip at `tip_um`: `P_A(t)` (`None`: show nothing), its colour,
    /// the ideal points with their spread, the nearest highlighted. Everything passes through the
    /// image-plane projection; nothing of z is kept.
    pub fn draw(
        &mut self,
        tip_um: &Vec3,
        assistance_position_um: Option<Vec3>,
        colour: Option<ColourBand>,
        ideal_points_um: &[Vec3],
        ideal_spread_um: Option<f64>,
        nearest: Option<usize>,
    ) {
        self.assistance_position_xy_um = assistance_position_um.as_ref().map(xy);
        self.assistance_xy_um = assistance_position_um.map(|p| xy(&(p - tip_um)));
        self.colour = colour;
        self.ideal_points_xy_um.clear();
        self.ideal_points_xy_um
            .extend(ideal_points_um.iter().map(xy));
        self.ideal_spread_um = ideal_spread_um;
        self.nearest = nearest;
    }
}

/// Samples a standard normal (helper for the operator models).
pub(crate) fn gauss(rng: &mut impl Rng) -> f64 {
    StandardNormal.sample(rng)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn truth(t: f64, z: f64) -> Truth {
        Truth {
            t_s: t,
            cell_centre_um: Vec3::zeros(),
            cell_top_um: Vec3::new(0.0, 0.0, 67.3),
            cell_radius_um: 67.3,
            polar_body_angle_rad: 1.0,
            tip_um: Vec3::new(10.0, 0.0, z),
            holding_um: Vec3::new(-150.0, 0.0, 0.0),
        }
    }

    #[test]
    fn tracker_has_one_frame_of_latency() {
        let cfg = TrackerConfig {
            noise_xy_um: 0.0,
            noise_z_um: 0.0,
            noise_angle_deg: 0.0,
            latency_frames: 1,
        };
        let mut tr = CameraTracker::new(cfg, ChaCha8Rng::seed_from_u64(1));
        let a = tr.observe(&truth(0.0, 0.0));
        assert_eq!(a.t_s, 0.0);
        let b = tr.observe(&truth(0.04, 0.0));
        assert_eq!(b.t_s, 0.0, "the second reading is the first frame");
        let c = tr.observe(&truth(0.08, 0.0));
        assert_eq!(c.t_s, 0.04);
    }

    #[test]
    fn tracker_noise_has_the_configured_sigma() {
        let cfg = TrackerConfig::default();
        let mut tr = CameraTracker::new(cfg.clone(), ChaCha8Rng::seed_from_u64(2));
        let n = 4000;
        let (mut sx, mut sz) = (0.0, 0.0);
        for i in 0..n {
            let r = tr.observe(&truth(i as f64 * 0.04, 0.0));
            sx += (r.cell_top_um.x).powi(2);
            sz += (r.cell_top_um.z - 67.3).powi(2);
        }
        let (sx, sz) = ((sx / n as f64).sqrt(), (sz / n as f64).sqrt());
        assert!(
            (sx - cfg.noise_xy_um).abs() < 0.05 * cfg.noise_xy_um + 0.02,
            "{sx}"
        );
        assert!(
            (sz - cfg.noise_z_um).abs() < 0.05 * cfg.noise_z_um + 0.02,
            "{sz}"
        );
    }

    #[test]
    fn defocus_sign_is_invisible() {
        let m = Microscope::focused_on(&Vec3::zeros());
        let above = m.image(&truth(0.0, 40.0));
        let below = m.image(&truth(0.0, -40.0));
        assert_eq!(above, below, "the image must not tell above from below");
        assert_eq!(above.tip_defocus_um, 40.0);
    }

    #[test]
    fn the_display_carries_no_depth() {
        let tip = Vec3::new(10.0, -5.0, 80.0);
        let a = Vec3::new(-20.0, 12.0, 35.0);
        let ideal = [Vec3::new(30.0, 0.0, 72.0), Vec3::new(0.0, 20.0, 70.0)];
        let mut up = Display::default();
        up.draw(
            &tip,
            Some(tip + a),
            Some(ColourBand::Orange),
            &ideal,
            Some(30.0),
            Some(1),
        );
        // the same scene with A(t) pointing down instead of up: the same display
        let a_down = Vec3::new(a.x, a.y, -a.z);
        let mut down = Display::default();
        down.draw(
            &tip,
            Some(tip + a_down),
            Some(ColourBand::Orange),
            &ideal,
            Some(30.0),
            Some(1),
        );
        assert_eq!(up, down);
        assert_eq!(up.assistance_xy_um, Some([a.x, a.y]));
        // showing nothing clears the arrow and the point
        up.draw(&tip, None, None, &[], None, None);
        assert_eq!(up, Display::default());
    }

    #[test]
    fn tracker_config_refuses_nan() {
        let cfg = TrackerConfig {
            noise_xy_um: f64::NAN,
            ..TrackerConfig::default()
        };
        let e = cfg.validate("task.toml").unwrap_err().to_string();
        assert!(
            e.contains("task.toml") && e.contains("tracker.noise_xy_um"),
            "{e}"
        );
    }
}
