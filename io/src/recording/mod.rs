//! Rerun recordings (`.rrd`) of tasks: the 3D scene, the assistance display and the timelines of
//! one or more episodes, for the rerun viewer (`pip install rerun-sdk==0.36.3`, `rerun FILE`).
//!
//! A [`Recording`] collects any number of tasks, each under its own entity prefix (e.g.
//! `episode` or `tasks/c_A_150um_seed7`), and is written once with [`Recording::save`], which
//! never overwrites a file. Each task needs the world's report per tick, i.e. an outcome of
//! [`microassist_envs::run_task`] with [`microassist_envs::Detail::Scene`]. Time is the `sim_time` timeline (simulated seconds
//! from the task's start; every task starts at 0 so conditions can be compared side by side).
//!
//! Under a task's prefix `P` (camera frame, µm; `P/scene` is X = right (3 o'clock), Y = up
//! (12 o'clock), Z = toward the objective, as in docs/DESIGN.md, "Frames and units"):
//!
//! | entity | what | when |
//! |---|---|---|
//! | `P/info` | operator, device, start height, seed, polar-body start, metrics (markdown) | static |
//! | `P/scene/cell` | pose of the cell (centre, orientation since the start) | every tick |
//! | `P/scene/cell/zona` | the cell as a wireframe sphere (rotates with the pose) | static |
//! | `P/scene/polar_body` | the polar body (sphere of its diameter) | every tick |
//! | `P/scene/zona_mesh` | soft model only: the deformed mesh of the zona (the dent under the needle) | every tick |
//! | `P/scene/injection_pipette` (+`/glass`) | needle pose at the tip; tapered mesh | every tick; static |
//! | `P/scene/holding_pipette` (+`/glass`) | holding pipette pose at its mouth; tube mesh | every tick; static |
//! | `P/scene/tip_path` | the tip's whole path (Fig. 10) | static |
//! | `P/scene/contacts` | contact points, red = tip, green = belly | ticks with contact |
//! | `P/scene/ideal_points` (+`/d2`) | `S_i^ideal(t)` (eq. 1), the nearest highlighted; their d2 spheres | when they or the nearest change |
//! | `P/scene/assistance/arrow` | `A(t)` from `P_i(t)`, coloured by its band | every controller step |
//! | `P/scene/assistance/position` | `P_A(t)` (eq. 5) | every controller step |
//! | `P/timeline/{alpha, d_um, force_n, assistance_um}` | α (eq. 4), ‖d‖, ‖F‖ (eq. 6), ‖A‖ | every controller step that has it |
//! | `P/timeline/{roll_x_deg, polar_body_deg, tip_height_um, indentation_um, contact_force_n, contact}` | world state; `contact` 0 none, 1 belly, 2 tip | every tick |
//! | `P/events` | contact onsets and ends, damage events, attempts and their class, the end | as they happen |
//!
//! ```no_run
//! use microassist_io::recording::Recording;
//! use microassist_envs::{Detail, TaskSpec, DeviceKind, default_operators, find_operator, run_task};
//! use microassist_policies::AssistParams;
//!
//! let op = find_operator(&default_operators(), "A")?;
//! let spec = TaskSpec::new(op, DeviceKind::Joystick, 150.0, 7);
//! let outcome = run_task(&spec, None, Detail::Scene)?;
//! let mut rec = Recording::new("one episode")?;
//! rec.record_task("episode", &spec, &outcome, &AssistParams::default())?;
//! rec.save(std::path::Path::new("episode.rrd"))?; // refused if the file exists
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::io::Write as _;
use std::path::{Path, PathBuf};

use microassist_envs::{AttemptClass, TaskOutcome, TaskSpec};
use microassist_policies::{AssistParams, ColourBand, ControllerOutput};
use microassist_sim::{
    Command, ContactClass, OocyteModel, SceneInit, SimConfig, TickReport, Vec3, World,
};
use rerun::external::re_build_info::CrateVersion;
use rerun::external::re_log_encoding::{Encoder, EncodingOptions};
use rerun::sink::MemorySinkStorage;
use rerun::{RecordingStream, RecordingStreamBuilder, TimeColumn};

mod layout;
use layout::{Camera, TaskView};

/// The timeline every task is logged on: simulated seconds since the task's start.
pub const TIMELINE: &str = "sim_time";

/// Application id the viewer groups the recordings under.
pub const APPLICATION_ID: &str = "microassist";

/// What can go wrong making or writing a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The output file exists already.
    #[error("{}: exists; a recording never overwrites a file, choose another name", path.display())]
    Exists {
        /// The file.
        path: PathBuf,
    },
    /// The output file could not be created or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// rerun refused to encode the recording.
    #[error("{}: encoding the recording: {message}", path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// rerun's message.
        message: String,
    },
    /// rerun refused a stream or a logged value.
    #[error("rerun: {0}")]
    Rerun(#[from] rerun::RecordingStreamError),
    /// rerun refused to serialise a column.
    #[error("rerun: {0}")]
    Serialize(#[from] rerun::SerializationError),
    /// The outcome cannot be recorded as given.
    #[error("task `{prefix}`: {reason}")]
    BadTask {
        /// The task's entity prefix.
        prefix: String,
        /// Why.
        reason: String,
    },
}

/// Refuses `path` if it exists (call before doing the work whose recording goes there, so that
/// nothing is computed for a file that would be refused; [`Recording::save`] checks again).
pub fn refuse_existing(path: &Path) -> Result<(), RecordingError> {
    if path.exists() {
        return Err(RecordingError::Exists {
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

/// What [`Recording::record_task`] logged for one task.
#[derive(Clone, Debug, PartialEq)]
pub struct RecordedTask {
    /// The task's entity prefix.
    pub prefix: String,
    /// Ticks of the scene (time points on [`TIMELINE`], t = 0 included).
    pub ticks: usize,
    /// Controller steps logged (arrow, `P_A`, α, ‖d‖, ‖F‖).
    pub controller_steps: usize,
    /// Text events logged.
    pub events: usize,
}

/// A recording being built in memory: tasks are added with [`Recording::record_task`] and the
/// whole is written with [`Recording::save`].
pub struct Recording {
    rec: RecordingStream,
    storage: MemorySinkStorage,
    tasks: Vec<TaskView>,
}

impl std::fmt::Debug for Recording {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recording")
            .field("tasks", &self.tasks)
            .finish_non_exhaustive()
    }
}

// Display colours (RGBA). Band colours as the paper's display names them (IV-E2); "sage green" is
// the usual #9CAF88.
const RED: [u8; 4] = [230, 40, 40, 255];
const ORANGE: [u8; 4] = [245, 150, 30, 255];
const SAGE_GREEN: [u8; 4] = [156, 175, 136, 255];
const GREEN: [u8; 4] = [40, 190, 60, 255];
/// `A(t)` of a controller without bands (condition (b)).
const NO_BAND: [u8; 4] = [210, 210, 210, 255];
const ZONA: [u8; 4] = [170, 190, 230, 255];
const ZONA_MESH: [u8; 4] = [150, 175, 235, 200];
const POLAR_BODY: [u8; 4] = [220, 60, 200, 255];
const GLASS: [u8; 4] = [180, 215, 235, 150];
const IDEAL: [u8; 4] = [70, 120, 255, 255];
const IDEAL_SPHERE: [u8; 4] = [70, 120, 255, 90];
const NEAREST: [u8; 4] = [255, 220, 0, 255];
const NEAREST_SPHERE: [u8; 4] = [255, 220, 0, 150];
const PATH: [u8; 4] = [255, 255, 255, 160];
const P_A: [u8; 4] = [255, 255, 255, 255];

// Display sizes, µm (what reads well next to a ≈ 135 µm cell; not physical quantities).
const IDEAL_POINT_RADIUS_UM: f32 = 2.5;
const NEAREST_POINT_RADIUS_UM: f32 = 4.0;
const P_A_RADIUS_UM: f32 = 3.0;
const ARROW_RADIUS_UM: f32 = 1.2;
const CONTACT_RADIUS_UM: f32 = 2.5;
const PATH_RADIUS_UM: f32 = 0.6;
/// Drawn length of the holding pipette behind its mouth, µm (the sim models only its mouth).
const HOLDING_DRAWN_LENGTH_UM: f64 = 400.0;
/// The holding pipette's wall, as fractions of the sim's mean seal radius: SimConfig documents
/// inner Ø ≈ 25 µm and outer Ø ≈ 100 µm around a mean radius of ≈ 31 µm (12.5/31.25, 50/31.25).
const HOLDING_INNER_FRACTION: f64 = 0.4;
const HOLDING_OUTER_FRACTION: f64 = 1.6;
/// Segments around the axis of the pipette meshes.
const MESH_SEGMENTS: usize = 24;

fn band_colour(band: Option<ColourBand>) -> [u8; 4] {
    match band {
        Some(ColourBand::Red) => RED,
        Some(ColourBand::Orange) => ORANGE,
        Some(ColourBand::SageGreen) => SAGE_GREEN,
        Some(ColourBand::Green) => GREEN,
        None => NO_BAND,
    }
}

fn band_name(band: Option<ColourBand>) -> &'static str {
    match band {
        Some(ColourBand::Red) => "red",
        Some(ColourBand::Orange) => "orange",
        Some(ColourBand::SageGreen) => "sage green",
        Some(ColourBand::Green) => "green",
        None => "no band",
    }
}

fn f32x3(v: &Vec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// A task's entity prefix from its condition, operator, start height and seed:
/// `tasks/<condition>_<operator>_<height>um_seed<seed>`, characters outside `[A-Za-z0-9_-]`
/// replaced by `_` (entity path parts need no escaping then).
pub fn task_prefix(condition: &str, operator: &str, initial_height_um: f64, seed: u64) -> String {
    let clean = |s: &str| -> String {
        s.chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '_' || c == '-' {
                    c
                } else {
                    '_'
                }
            })
            .collect()
    };
    format!(
        "tasks/{}_{}_{}um_seed{seed}",
        clean(condition),
        clean(operator),
        clean(&format!("{initial_height_um:.0}"))
    )
}

fn check_prefix(prefix: &str) -> Result<(), RecordingError> {
    let ok = !prefix.is_empty()
        && prefix.split('/').all(|part| {
            !part.is_empty()
                && part
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
        });
    if ok {
        Ok(())
    } else {
        Err(RecordingError::BadTask {
            prefix: prefix.to_string(),
            reason: "an entity prefix is `/`-separated non-empty parts of [A-Za-z0-9_.-]".into(),
        })
    }
}

impl Recording {
    /// An empty recording named `name` (shown by the viewer), held in memory until saved.
    pub fn new(name: &str) -> Result<Self, RecordingError> {
        let (rec, storage) = RecordingStreamBuilder::new(APPLICATION_ID)
            .recording_name(name)
            .memory()?;
        // Wall-clock time of logging says nothing about a simulation: only `sim_time`.
        rec.set_log_time_enabled(false);
        rec.set_log_tick_enabled(false);
        Ok(Self {
            rec,
            storage,
            tasks: Vec::new(),
        })
    }

    /// The underlying stream (to log more under other entity paths).
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    /// The prefixes of the tasks recorded so far.
    pub fn tasks(&self) -> impl ExactSizeIterator<Item = &str> {
        self.tasks.iter().map(|t| t.prefix.as_str())
    }

    /// Logs one task under `prefix` (see the module docs for what). `outcome` must come from
    /// [`microassist_envs::run_task`] with [`microassist_envs::Detail::Scene`] (its `scene` is needed); `params` give the d2
    /// spheres around the ideal points.
    pub fn record_task(
        &mut self,
        prefix: &str,
        spec: &TaskSpec,
        outcome: &TaskOutcome,
        params: &AssistParams,
    ) -> Result<RecordedTask, RecordingError> {
        self.check_task(prefix, outcome)?;
        let rec = &self.rec;
        let p = prefix;
        let scene = &outcome.scene;
        rec.reset_time();
        rec.log_static(format!("{p}/info"), &info_document(spec, outcome))?;
        rec.log_static(format!("{p}/scene"), &rerun::ViewCoordinates::RUB())?;
        static_scene(rec, p, &spec.sim, scene)?;
        moving_scene(rec, p, &spec.sim, scene)?;
        soft_mesh(rec, p, spec, outcome)?;
        let mut events = contacts(rec, p, scene)?;
        assistance(rec, p, outcome, params)?;
        attempt_events(&mut events, outcome);
        let events = log_events(rec, p, events)?;
        timelines(rec, p, outcome)?;
        rec.reset_time();

        let start = &scene[0];
        self.tasks.push(TaskView {
            prefix: prefix.to_string(),
            camera: Camera::on_cell(f32x3(&start.cell_centre_um), spec.sim.radius_um() as f32),
        });
        Ok(RecordedTask {
            prefix: prefix.to_string(),
            ticks: scene.len(),
            controller_steps: outcome.outputs.len(),
            events,
        })
    }

    /// Refuses a prefix that is malformed or recorded already, and an outcome without a scene
    /// or whose scene, samples and outputs do not belong together.
    fn check_task(&self, prefix: &str, outcome: &TaskOutcome) -> Result<(), RecordingError> {
        check_prefix(prefix)?;
        let bad = |reason: String| RecordingError::BadTask {
            prefix: prefix.to_string(),
            reason,
        };
        if self.tasks.iter().any(|t| t.prefix == prefix) {
            return Err(bad("recorded twice under the same prefix".into()));
        }
        let scene = &outcome.scene;
        if scene.is_empty() {
            return Err(bad(
                "the outcome has no scene: run the task with Detail::Scene".into(),
            ));
        }
        if scene.len() != outcome.samples.len() {
            return Err(bad(format!(
                "{} scene ticks but {} samples (not one outcome?)",
                scene.len(),
                outcome.samples.len()
            )));
        }
        if outcome.outputs.len() > scene.len() {
            return Err(bad(format!(
                "{} controller outputs for {} ticks",
                outcome.outputs.len(),
                scene.len()
            )));
        }
        Ok(())
    }

    /// Writes the recording (with a viewer layout: one tab per task, the 3D scene beside its
    /// timelines and events) to `path`, which must not exist; returns the bytes written. A file
    /// left half-written by an error is removed (it was created here).
    pub fn save(self, path: &Path) -> Result<u64, RecordingError> {
        layout::send(&self.rec, &self.tasks)?;
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(|source| {
                if source.kind() == std::io::ErrorKind::AlreadyExists {
                    RecordingError::Exists {
                        path: path.to_path_buf(),
                    }
                } else {
                    RecordingError::Io {
                        path: path.to_path_buf(),
                        source,
                    }
                }
            })?;
        let msgs = self.storage.take();
        let written = write_rrd(file, &msgs).map_err(|e| {
            // Ours: created above with create_new, so removing it loses nothing of anyone's.
            let _ = std::fs::remove_file(path);
            match e {
                WriteError::Io(source) => RecordingError::Io {
                    path: path.to_path_buf(),
                    source,
                },
                WriteError::Encode(message) => RecordingError::Encode {
                    path: path.to_path_buf(),
                    message,
                },
            }
        })?;
        Ok(written)
    }
}

enum WriteError {
    Io(std::io::Error),
    Encode(String),
}

fn write_rrd(file: std::fs::File, msgs: &[rerun::log::LogMsg]) -> Result<u64, WriteError> {
    let enc = |e: rerun::external::re_log_encoding::EncodeError| WriteError::Encode(e.to_string());
    let mut encoder = Encoder::new_eager(
        CrateVersion::LOCAL,
        EncodingOptions::PROTOBUF_COMPRESSED,
        std::io::BufWriter::new(file),
    )
    .map_err(enc)?;
    encoder.extend(msgs.iter().map(Ok)).map_err(enc)?;
    encoder.finish().map_err(enc)?;
    let mut out = encoder.into_inner().map_err(enc)?;
    out.flush().map_err(WriteError::Io)?;
    let file = out
        .into_inner()
        .map_err(|e| WriteError::Io(e.into_error()))?;
    file.sync_all().map_err(WriteError::Io)?;
    let len = file.metadata().map_err(WriteError::Io)?.len();
    Ok(len)
}

fn class_name(c: ContactClass) -> &'static str {
    match c {
        ContactClass::Tip => "tip",
        ContactClass::Belly => "belly",
    }
}

fn info_document(spec: &TaskSpec, outcome: &TaskOutcome) -> rerun::TextDocument {
    let m = &outcome.metrics;
    let text = format!(
        "# {operator} on the {device}, from {h:+.0} µm, seed {seed}\n\n\
         Polar body from {theta:.1}°; cell Ø {dia:.1} µm.\n\n\
         **{done}** in {time:.2} s; attempts {att} (success {s}, collision {c}, miss {mi}); \
         P_c {pc:.1} %, P_s {ps:.1} %; peak indentation {ind:.1} µm; path {path:.0} µm; \
         peak force {pf:.3} N.",
        operator = spec.operator.name,
        device = spec.device.as_str(),
        h = spec.initial_height_um,
        seed = spec.seed,
        theta = outcome.polar_body_start_deg,
        dia = spec.sim.cell_diameter_um,
        done = if m.completed {
            "completed"
        } else {
            "not completed"
        },
        time = m.completion_time_s,
        att = m.attempts,
        s = m.successes,
        c = m.collisions,
        mi = m.misses,
        pc = 100.0 * m.collision_rate,
        ps = 100.0 * m.success_rate,
        ind = m.peak_indentation_um,
        path = m.path_length_um,
        pf = m.peak_force_n,
    );
    rerun::TextDocument::new(text).with_media_type(rerun::MediaType::markdown())
}

/// Geometry that does not change: the zona (in the cell's frame), the pipettes' glass (in their
/// own frames), the tip's whole path.
fn static_scene(
    rec: &RecordingStream,
    p: &str,
    sim: &SimConfig,
    scene: &[TickReport],
) -> Result<(), RecordingError> {
    let r = sim.radius_um() as f32;
    rec.log_static(
        format!("{p}/scene/cell/zona"),
        &rerun::Ellipsoids3D::from_half_sizes([[r, r, r]])
            .with_colors([ZONA])
            .with_fill_mode(rerun::FillMode::MajorWireframe),
    )?;
    rec.log_static(
        format!("{p}/scene/injection_pipette/glass"),
        &revolved_mesh(&needle_profile(sim), GLASS),
    )?;
    rec.log_static(
        format!("{p}/scene/holding_pipette/glass"),
        &revolved_mesh(&holding_profile(sim), GLASS),
    )?;
    rec.log_static(
        format!("{p}/scene/tip_path"),
        &rerun::LineStrips3D::new([scene.iter().map(|r| f32x3(&r.tip_um)).collect::<Vec<_>>()])
            .with_radii([PATH_RADIUS_UM])
            .with_colors([PATH]),
    )?;
    Ok(())
}

/// Profile (x along the axis, radius) of the injection pipette as the sim shapes it: a cone of
/// the taper half-angle rounded by the tip radius (a hemisphere at the very end, x = 0 at the tip
/// end, the shaft along +x).
pub(crate) fn needle_profile(sim: &SimConfig) -> Vec<[f64; 2]> {
    let b = 0.5 * sim.tip_diameter_um;
    let tan = sim.needle_taper_half_angle_deg.to_radians().tan();
    let mut profile: Vec<[f64; 2]> = (0..=6)
        .map(|k| {
            let a = f64::from(k) / 6.0 * std::f64::consts::FRAC_PI_2;
            [b - b * a.cos(), b * a.sin()]
        })
        .collect();
    profile.push([sim.needle_length_um, b + (sim.needle_length_um - b) * tan]);
    profile
}

/// Profile of the holding pipette: a tube with its mouth at x = 0 and its body along −x.
pub(crate) fn holding_profile(sim: &SimConfig) -> Vec<[f64; 2]> {
    let r_in = HOLDING_INNER_FRACTION * sim.holding_seal_radius_um;
    let r_out = HOLDING_OUTER_FRACTION * sim.holding_seal_radius_um;
    vec![
        [-HOLDING_DRAWN_LENGTH_UM, r_out],
        [0.0, r_out],
        [0.0, r_in],
        [-HOLDING_DRAWN_LENGTH_UM, r_in],
    ]
}

/// A mesh of `profile` (x, radius) revolved about the x axis; every profile segment gets its own
/// rings so that its normals are its own (sharp edges stay sharp).
fn revolved_mesh(profile: &[[f64; 2]], colour: [u8; 4]) -> rerun::Mesh3D {
    let mut positions: Vec<[f32; 3]> = Vec::new();
    let mut normals: Vec<[f32; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::new();
    let n = MESH_SEGMENTS;
    for seg in profile.windows(2) {
        let ([x0, r0], [x1, r1]) = (seg[0], seg[1]);
        let (dx, dr) = (x1 - x0, r1 - r0);
        let len = dx.hypot(dr);
        if len <= 0.0 {
            continue;
        }
        // The profile's outward normal: the tangent turned by −90° in the (x, r) plane.
        let (nx, nr) = (-dr / len, dx / len);
        let base = positions.len() as u32;
        for (x, r) in [(x0, r0), (x1, r1)] {
            for k in 0..n {
                let phi = k as f64 / n as f64 * std::f64::consts::TAU;
                let (s, c) = phi.sin_cos();
                positions.push([x as f32, (r * c) as f32, (r * s) as f32]);
                normals.push([nx as f32, (nr * c) as f32, (nr * s) as f32]);
            }
        }
        for k in 0..n as u32 {
            let k1 = (k + 1) % n as u32;
            let (a, b, c, d) = (
                base + k,
                base + k1,
                base + n as u32 + k,
                base + n as u32 + k1,
            );
            triangles.push([a, c, b]);
            triangles.push([b, c, d]);
        }
    }
    rerun::Mesh3D::new(positions)
        .with_vertex_normals(normals)
        .with_triangle_indices(triangles)
        .with_albedo_factor(colour)
        .with_face_rendering(rerun::components::MeshFaceRendering::DoubleSided)
}

/// The display (paper IV-E2): `A(t)` as an arrow from the tip coloured by its band, `P_A(t)`, the
/// ideal points with their d2 spheres and the nearest highlighted.
fn assistance(
    rec: &RecordingStream,
    p: &str,
    outcome: &TaskOutcome,
    params: &AssistParams,
) -> Result<(), RecordingError> {
    let samples = &outcome.samples;
    let outputs = &outcome.outputs;
    // The controller's ideal points are known as they stood at its last step; eq. 1 moves them
    // with the holding pipette: S(t) = S(last) + P_h(t) − P_h(last).
    let last = outputs.len().checked_sub(1);
    display_columns(rec, p, outcome)?;
    let mut shown: Option<(Option<usize>, Vec3)> = None;
    for (k, o) in outputs.iter().enumerate() {
        let s = &samples[k];
        rec.set_duration_secs(TIMELINE, s.t_s);
        if let (Some(last), false) = (last, outcome.ideal_points_um.is_empty()) {
            let shift = s.holding_um - samples[last].holding_um;
            let changed = shown.as_ref().is_none_or(|(nearest, shifted)| {
                *nearest != o.nearest || (shifted - shift).norm() > 1e-9
            });
            if changed {
                let points: Vec<[f32; 3]> = outcome
                    .ideal_points_um
                    .iter()
                    .map(|q| f32x3(&(q + shift)))
                    .collect();
                let is_nearest = |i: usize| o.nearest == Some(i);
                rec.log(
                    format!("{p}/scene/ideal_points"),
                    &rerun::Points3D::new(points.iter().copied())
                        .with_radii((0..points.len()).map(|i| {
                            if is_nearest(i) {
                                NEAREST_POINT_RADIUS_UM
                            } else {
                                IDEAL_POINT_RADIUS_UM
                            }
                        }))
                        .with_colors(
                            (0..points.len()).map(|i| if is_nearest(i) { NEAREST } else { IDEAL }),
                        ),
                )?;
                let d2 = params.d2_um as f32;
                rec.log(
                    format!("{p}/scene/ideal_points/d2"),
                    &rerun::Ellipsoids3D::from_centers_and_half_sizes(
                        points.iter().copied(),
                        points.iter().map(|_| [d2, d2, d2]),
                    )
                    .with_colors((0..points.len()).map(|i| {
                        if is_nearest(i) {
                            NEAREST_SPHERE
                        } else {
                            IDEAL_SPHERE
                        }
                    }))
                    .with_fill_mode(rerun::FillMode::MajorWireframe),
                )?;
                shown = Some((o.nearest, shift));
            }
        }
    }
    Ok(())
}

/// `A(t)` from `P_i(t)` and `P_A(t)` at every controller step, as columns (one chunk each);
/// their sizes (and `P_A`'s colour) are static.
fn display_columns(
    rec: &RecordingStream,
    p: &str,
    outcome: &TaskOutcome,
) -> Result<(), RecordingError> {
    let outputs = &outcome.outputs;
    if outputs.is_empty() {
        return Ok(());
    }
    let steps = &outcome.samples[..outputs.len()];
    let time = || TimeColumn::new_duration_secs(TIMELINE, steps.iter().map(|s| s.t_s));
    rec.log_static(
        format!("{p}/scene/assistance/arrow"),
        &rerun::Arrows3D::update_fields().with_radii([ARROW_RADIUS_UM]),
    )?;
    rec.send_columns(
        format!("{p}/scene/assistance/arrow"),
        [time()],
        rerun::Arrows3D::update_fields()
            .with_vectors(outputs.iter().map(|o| f32x3(&o.assistance_um)))
            .with_origins(steps.iter().map(|s| f32x3(&s.pipette_um)))
            .with_colors(outputs.iter().map(|o| band_colour(o.colour)))
            .with_labels(outputs.iter().map(|o| match o.d_um {
                Some(d) => format!("{} ‖d‖ {:.0} µm", band_name(o.colour), d.norm()),
                None => format!("‖A‖ {:.1} µm", o.assistance_um.norm()),
            }))
            .columns_of_unit_batches()?,
    )?;
    rec.log_static(
        format!("{p}/scene/assistance/position"),
        &rerun::Points3D::update_fields()
            .with_radii([P_A_RADIUS_UM])
            .with_colors([P_A]),
    )?;
    rec.send_columns(
        format!("{p}/scene/assistance/position"),
        [time()],
        rerun::Points3D::update_fields()
            .with_positions(outputs.iter().map(|o| f32x3(&o.assistance_position_um)))
            .columns_of_unit_batches()?,
    )?;
    Ok(())
}

/// The cell's pose, the polar body and both pipettes' poses at every tick, as columns (one
/// chunk each; the polar body's size and colour are static).
fn moving_scene(
    rec: &RecordingStream,
    p: &str,
    sim: &SimConfig,
    scene: &[TickReport],
) -> Result<(), RecordingError> {
    let time = || TimeColumn::new_duration_secs(TIMELINE, scene.iter().map(|r| r.t_s));
    rec.send_columns(
        format!("{p}/scene/cell"),
        [time()],
        rerun::Transform3D::update_fields()
            .with_many_translation(scene.iter().map(|r| f32x3(&r.cell_centre_um)))
            .with_many_quaternion(scene.iter().map(|r| {
                let q = r.orientation.quaternion().coords;
                rerun::Quaternion::from_xyzw([q.x as f32, q.y as f32, q.z as f32, q.w as f32])
            }))
            .columns_of_unit_batches()?,
    )?;
    rec.log_static(
        format!("{p}/scene/polar_body"),
        &rerun::Points3D::update_fields()
            .with_radii([(0.5 * sim.polar_body_diameter_um) as f32])
            .with_colors([POLAR_BODY]),
    )?;
    rec.send_columns(
        format!("{p}/scene/polar_body"),
        [time()],
        rerun::Points3D::update_fields()
            .with_positions(scene.iter().map(|r| f32x3(&r.polar_body_um)))
            .columns_of_unit_batches()?,
    )?;
    for (name, at) in [
        (
            "injection_pipette",
            (|r| r.tip_um) as fn(&TickReport) -> Vec3,
        ),
        ("holding_pipette", |r| r.holding_um),
    ] {
        rec.send_columns(
            format!("{p}/scene/{name}"),
            [time()],
            rerun::Transform3D::update_fields()
                .with_many_translation(scene.iter().map(|r| f32x3(&at(r))))
                .columns_of_unit_batches()?,
        )?;
    }
    Ok(())
}

/// The soft model's deformed mesh, every tick (nothing for the rigid model). The outcome keeps
/// the world's reports, not its mesh, so the world is stepped again from the task's start with
/// the commands the scene records (each tick's tip and holding pipette targets). The world is
/// deterministic, so the replay is the episode: every replayed report must equal the scene's, or
/// the task is refused.
fn soft_mesh(
    rec: &RecordingStream,
    p: &str,
    spec: &TaskSpec,
    outcome: &TaskOutcome,
) -> Result<(), RecordingError> {
    if spec.sim.model != OocyteModel::Soft {
        return Ok(());
    }
    let scene = &outcome.scene;
    let Some(first) = scene.first() else {
        return Ok(());
    };
    // The replay did not reproduce the outcome's scene: the task is refused.
    let replay_error = |what: String| RecordingError::BadTask {
        prefix: p.to_string(),
        reason: format!("soft mesh replay: {what}"),
    };
    let mut world = World::new(
        spec.sim.clone(),
        &SceneInit {
            polar_body_angle_deg: outcome.polar_body_start_deg,
            tip_um: first.tip_um,
        },
    )
    .map_err(|e| replay_error(e.to_string()))?;
    if world.report() != first {
        return Err(replay_error("the start differs from the scene's".into()));
    }
    let entity = format!("{p}/scene/zona_mesh");
    let positions = |world: &World| -> Vec<[f32; 3]> {
        world
            .soft_surface_um()
            .unwrap_or_default()
            .iter()
            .map(f32x3)
            .collect()
    };
    let triangles = world.soft_surface_triangles().unwrap_or_default().to_vec();
    rec.log_static(
        entity.as_str(),
        &rerun::Mesh3D::new(positions(&world))
            .with_triangle_indices(triangles)
            .with_albedo_factor(ZONA_MESH)
            .with_face_rendering(rerun::components::MeshFaceRendering::DoubleSided),
    )?;
    for (i, r) in scene.iter().enumerate().skip(1) {
        let report = world
            .step(&Command {
                tip_um: r.tip_um,
                holding_um: r.holding_um,
            })
            .map_err(|e| replay_error(e.to_string()))?;
        if report != r {
            return Err(replay_error(format!(
                "tick {i} differs from the scene's (not this spec's outcome?)"
            )));
        }
        rec.set_duration_secs(TIMELINE, r.t_s);
        rec.log(
            entity.as_str(),
            &rerun::Mesh3D::update_fields().with_vertex_positions(positions(&world)),
        )?;
    }
    Ok(())
}

/// One line of a task's event log.
struct Event {
    t_s: f64,
    text: String,
    level: &'static str,
}

/// The attempts (at their end) and the task's end.
fn attempt_events(events: &mut Vec<Event>, outcome: &TaskOutcome) {
    for (i, a) in outcome.attempts.iter().enumerate() {
        let (class, level) = match a.class {
            AttemptClass::Success => ("success", rerun::TextLogLevel::INFO),
            AttemptClass::Collision => ("collision", rerun::TextLogLevel::WARN),
            AttemptClass::Miss => ("miss", rerun::TextLogLevel::DEBUG),
        };
        events.push(Event {
            t_s: a.end_s,
            level,
            text: format!(
                "attempt {} ({:.2}–{:.2} s): {class}; roll {:+.1}°, off-axis {:.1}°{}{}{}",
                i + 1,
                a.start_s,
                a.end_s,
                a.roll_x_rad.to_degrees(),
                a.off_axis_rad.to_degrees(),
                if a.tip_contact { ", tip contact" } else { "" },
                if a.belly_contact {
                    ", belly contact"
                } else {
                    ""
                },
                if a.damage_events > 0 { ", damage" } else { "" },
            ),
        });
    }
    if let Some(last) = outcome.scene.last() {
        let m = &outcome.metrics;
        events.push(Event {
            t_s: last.t_s,
            level: rerun::TextLogLevel::INFO,
            text: if m.completed {
                format!("task completed in {:.2} s", m.completion_time_s)
            } else {
                format!("time limit reached at {:.2} s: not completed", last.t_s)
            },
        });
    }
}

/// The contact points at every tick (cleared once contact ends), and the world's events: tip
/// and belly contact beginning and ending, damage.
fn contacts(
    rec: &RecordingStream,
    p: &str,
    scene: &[TickReport],
) -> Result<Vec<Event>, RecordingError> {
    let mut events = Vec::new();
    let mut had_contacts = false;
    // In contact at the tick before: tip, belly.
    let mut before = [false; 2];
    for r in scene {
        rec.set_duration_secs(TIMELINE, r.t_s);
        if r.contacts.is_empty() {
            if had_contacts {
                rec.log(format!("{p}/scene/contacts"), &rerun::Clear::flat())?;
            }
        } else {
            rec.log(format!("{p}/scene/contacts"), &contact_points(r))?;
        }
        had_contacts = !r.contacts.is_empty();
        contact_events(&mut events, r, &mut before);
        if r.damage_events > 0 {
            events.push(Event {
                t_s: r.t_s,
                text: format!(
                    "damage: {} event(s), indentation {:.1} µm",
                    r.damage_events, r.max_indentation_um
                ),
                level: rerun::TextLogLevel::ERROR,
            });
        }
    }
    Ok(events)
}

/// A tick's contact points, red = tip, green = belly, labelled with force and indentation.
fn contact_points(r: &TickReport) -> rerun::Points3D {
    rerun::Points3D::new(r.contacts.iter().map(|c| f32x3(&c.point_um)))
        .with_radii([CONTACT_RADIUS_UM])
        .with_colors(r.contacts.iter().map(|c| match c.class {
            ContactClass::Tip => RED,
            ContactClass::Belly => GREEN,
        }))
        .with_labels(r.contacts.iter().map(|c| {
            format!(
                "{} {:.2} µN, {:.1} µm",
                class_name(c.class),
                c.normal_force_n * 1e6,
                c.indentation_um
            )
        }))
}

/// The tip's and the belly's contact beginning or ending at tick `r`; `before` holds whether
/// each (tip, belly) was in contact at the tick before, and is moved on to `r`.
fn contact_events(events: &mut Vec<Event>, r: &TickReport, before: &mut [bool; 2]) {
    let classes = [
        (ContactClass::Tip, rerun::TextLogLevel::WARN),
        (ContactClass::Belly, rerun::TextLogLevel::INFO),
    ];
    for ((class, level), before) in classes.into_iter().zip(before) {
        let contact = r.contact(class);
        let now = contact.is_some();
        if now != *before {
            let text = match contact {
                Some(c) => format!(
                    "{} contact begins ({:.2} µN)",
                    class_name(class),
                    c.normal_force_n * 1e6
                ),
                None => format!("{} contact ends", class_name(class)),
            };
            events.push(Event {
                t_s: r.t_s,
                text,
                level,
            });
        }
        *before = now;
    }
}

/// Logs the events on `P/events` in time order (attempts are known only at their end, so they
/// come after the ticks they span; sorted, the chunk's time is too); returns how many.
fn log_events(
    rec: &RecordingStream,
    p: &str,
    mut events: Vec<Event>,
) -> Result<usize, RecordingError> {
    events.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    for e in &events {
        rec.set_duration_secs(TIMELINE, e.t_s);
        rec.log(
            format!("{p}/events"),
            &rerun::TextLog::new(e.text.as_str()).with_level(e.level),
        )?;
    }
    Ok(events.len())
}

fn send_scalars(
    rec: &RecordingStream,
    path: String,
    times: Vec<f64>,
    values: Vec<f64>,
) -> Result<(), RecordingError> {
    if times.is_empty() {
        return Ok(());
    }
    rec.send_columns(
        path,
        [TimeColumn::new_duration_secs(TIMELINE, times)],
        rerun::Scalars::new(values).columns_of_unit_batches()?,
    )?;
    Ok(())
}

/// A world-state series of the timelines.
type WorldSeries = fn(&TickReport) -> f64;
/// A controller-output series (absent where the controller has none).
type OutputSeries = fn(&ControllerOutput) -> Option<f64>;

/// Scalar timelines, sent as columns (one chunk per series).
fn timelines(rec: &RecordingStream, p: &str, outcome: &TaskOutcome) -> Result<(), RecordingError> {
    let scene = &outcome.scene;
    let times: Vec<f64> = scene.iter().map(|r| r.t_s).collect();
    let world: [(&str, WorldSeries); 6] = [
        ("roll_x_deg", |t| t.roll_x_rad.to_degrees()),
        ("polar_body_deg", |t| t.polar_body_angle_rad.to_degrees()),
        // Tip height over the cell top (what the defocused image hides the sign of).
        ("tip_height_um", |t| t.tip_um.z - t.cell_top_um.z),
        ("indentation_um", |t| t.max_indentation_um),
        ("contact_force_n", |t| {
            t.contacts
                .iter()
                .map(|c| c.normal_force_n)
                .fold(0.0, f64::max)
        }),
        ("contact", |t| {
            if t.contact(ContactClass::Tip).is_some() {
                2.0
            } else if t.contact(ContactClass::Belly).is_some() {
                1.0
            } else {
                0.0
            }
        }),
    ];
    for (name, f) in world {
        send_scalars(
            rec,
            format!("{p}/timeline/{name}"),
            times.clone(),
            scene.iter().map(f).collect(),
        )?;
    }
    let outputs = &outcome.outputs;
    let t_out = || times.iter().copied().take(outputs.len());
    let pick = |f: OutputSeries| -> (Vec<f64>, Vec<f64>) {
        t_out()
            .zip(outputs.iter())
            .filter_map(|(t, o)| f(o).map(|v| (t, v)))
            .unzip()
    };
    let series: [(&str, OutputSeries); 4] = [
        ("alpha", |o| o.alpha),
        ("d_um", |o| o.d_um.map(|d| d.norm())),
        ("force_n", |o| Some(o.force_n.norm())),
        ("assistance_um", |o| Some(o.assistance_um.norm())),
    ];
    for (name, f) in series {
        let (t, v) = pick(f);
        send_scalars(rec, format!("{p}/timeline/{name}"), t, v)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_prefixes_need_no_escaping() {
        assert_eq!(task_prefix("c", "A", -150.0, 7), "tasks/c_A_-150um_seed7");
        assert_eq!(
            task_prefix("gmm_only", "novice B+", 300.0, 1),
            "tasks/gmm_only_novice_B__300um_seed1"
        );
        assert!(check_prefix(&task_prefix("a", "x y/z", 0.0, 3)).is_ok());
        assert!(check_prefix("episode").is_ok());
        assert!(check_prefix("").is_err());
        assert!(check_prefix("a//b").is_err());
        assert!(check_prefix("a b").is_err());
    }

    #[test]
    fn the_needle_is_drawn_as_the_sim_shapes_it() {
        let sim = SimConfig::default();
        let p = needle_profile(&sim);
        // Pole at the tip end, full tip radius one radius behind it, the taper to the base.
        assert_eq!(p[0], [0.0, 0.0]);
        let b = 0.5 * sim.tip_diameter_um;
        assert!((p[6][0] - b).abs() < 1e-12 && (p[6][1] - b).abs() < 1e-12);
        let base = p[p.len() - 1];
        let expect =
            b + (sim.needle_length_um - b) * sim.needle_taper_half_angle_deg.to_radians().tan();
        assert!((base[0] - sim.needle_length_um).abs() < 1e-12);
        assert!((base[1] - expect).abs() < 1e-9, "{base:?} vs {expect}");
        // The holding pipette's mid-wall radius is the sim's seal radius.
        let h = holding_profile(&sim);
        assert!((0.5 * (h[1][1] + h[2][1]) - sim.holding_seal_radius_um).abs() < 1e-9);
    }

    #[test]
    fn revolved_meshes_have_one_ring_pair_per_segment() {
        let mesh = revolved_mesh(&[[0.0, 0.0], [1.0, 1.0], [2.0, 1.0]], GLASS);
        assert_eq!(mesh.num_vertices(), 2 * 2 * MESH_SEGMENTS);
        assert_eq!(mesh.num_triangles(), 2 * 2 * MESH_SEGMENTS);
    }
}
