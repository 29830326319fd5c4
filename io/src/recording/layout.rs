//! The viewer layout a recording carries (rerun's "blueprint"): one tab per task, the 3D scene on
//! the left with its camera framed on the cell and the pipette tips, the timelines, events and
//! the task's description on the right.
//!
//! Written here rather than with `rerun::blueprint::Blueprint` because the Rust SDK's
//! `Spatial3DView` (0.36) has no setter for its camera (`EyeControls3D`, which the Python SDK
//! sets through `eye_controls=`): without it the viewer frames the bounding box of everything in
//! the view, i.e. ~1 mm of pipette glass around a 135 µm cell. This module logs the same blueprint
//! archetypes, at the same entity paths (`container/<id>`, `view/<id>`, `view/<id>/ViewContents`,
//! `view/<id>/EyeControls3D`, `viewport`), as the SDK's own blueprint writer does. The ids are
//! derived from the task prefixes, so the same tasks get the same layout every run.

use rerun::external::re_log_types::{BlueprintActivationCommand, LogMsg};
use rerun::external::re_sdk_types::blueprint::archetypes::{
    ContainerBlueprint, EyeControls3D, ViewBlueprint, ViewContents, ViewportBlueprint,
};
use rerun::external::re_sdk_types::blueprint::components::{
    ColumnShare, ContainerKind, IncludedContent, QueryExpression, RootContainer, RowShare,
    ViewClass,
};
use rerun::external::re_sdk_types::components::Name;
use rerun::external::re_sdk_types::datatypes::{Float32, Uuid};
use rerun::{RecordingStream, RecordingStreamBuilder};
use sha2::{Digest as _, Sha256};

use super::{APPLICATION_ID, RecordingError};

/// Where a task's 3D view looks from and at, in its `P/scene` frame (µm).
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// The eye.
    pub eye_um: [f32; 3],
    /// The point it looks at (and orbits around in the viewer).
    pub target_um: [f32; 3],
}

/// Up on the screen: the microscope image's 12 o'clock (+Y).
const EYE_UP: [f32; 3] = [0.0, 1.0, 0.0];

/// Direction from the cell to the eye: mostly along +Z (the objective's side, as the microscope
/// sees the dish), tilted right and up so that the dent and the needle's height read in 3D.
const EYE_DIRECTION: [f32; 3] = [0.30, 0.40, 1.0];
/// Distance of the eye from the cell's centre, in cell radii: the viewer's default vertical
/// field of view then spans about ±2.2 radii around the cell, enough for the holding pipette's
/// mouth on one side and the needle's start (150–300 µm from the cell) in the frame.
const EYE_DISTANCE_RADII: f32 = 5.5;

impl Camera {
    /// Framed on a cell of `radius_um` centred at `centre_um`.
    pub fn on_cell(centre_um: [f32; 3], radius_um: f32) -> Self {
        let [x, y, z] = EYE_DIRECTION;
        let n = (x * x + y * y + z * z).sqrt();
        let d = EYE_DISTANCE_RADII * radius_um / n;
        Self {
            eye_um: [
                centre_um[0] + d * x,
                centre_um[1] + d * y,
                centre_um[2] + d * z,
            ],
            target_um: centre_um,
        }
    }
}

/// A task as the layout needs it.
#[derive(Clone, Debug)]
pub(super) struct TaskView {
    pub prefix: String,
    pub camera: Camera,
}

/// A container or view of the layout, with its blueprint entity path.
enum Node {
    Container {
        id: Uuid,
        kind: ContainerKind,
        name: Option<String>,
        shares: Shares,
        children: Vec<Node>,
    },
    View {
        id: Uuid,
        class: &'static str,
        name: String,
        origin: String,
        camera: Option<Camera>,
    },
}

enum Shares {
    None,
    Columns(Vec<f32>),
    Rows(Vec<f32>),
}

/// A stable id: the first 16 bytes of SHA-256 of `key`, marked as an RFC 4122 version-8 UUID.
fn id(key: &str) -> Uuid {
    let digest = Sha256::digest(key.as_bytes());
    let mut bytes = [0u8; 16];
    bytes.copy_from_slice(&digest[..16]);
    bytes[6] = (bytes[6] & 0x0f) | 0x80;
    bytes[8] = (bytes[8] & 0x3f) | 0x80;
    Uuid { bytes }
}

impl Node {
    fn path(&self) -> String {
        match self {
            Node::Container { id, .. } => format!("container/{id}"),
            Node::View { id, .. } => format!("view/{id}"),
        }
    }

    fn log(&self, bp: &RecordingStream) -> Result<(), RecordingError> {
        match self {
            Node::Container {
                kind,
                name,
                shares,
                children,
                ..
            } => {
                for child in children {
                    child.log(bp)?;
                }
                let mut arch = ContainerBlueprint::new(*kind).with_contents(
                    children
                        .iter()
                        .map(|c| IncludedContent(c.path().as_str().into())),
                );
                if let Some(name) = name {
                    arch = arch.with_display_name(Name(name.as_str().into()));
                }
                match shares {
                    Shares::None => {}
                    Shares::Columns(s) => {
                        arch = arch.with_col_shares(s.iter().map(|&v| ColumnShare(Float32(v))));
                    }
                    Shares::Rows(s) => {
                        arch = arch.with_row_shares(s.iter().map(|&v| RowShare(Float32(v))));
                    }
                }
                bp.log(self.path(), &arch)?;
            }
            Node::View {
                class,
                name,
                origin,
                camera,
                ..
            } => {
                let path = self.path();
                bp.log(
                    format!("{path}/ViewContents"),
                    &ViewContents::new([QueryExpression("$origin/**".into())]),
                )?;
                bp.log(
                    path.as_str(),
                    &ViewBlueprint::new(ViewClass((*class).into()))
                        .with_display_name(Name(name.as_str().into()))
                        .with_space_origin(origin.as_str()),
                )?;
                if let Some(c) = camera {
                    bp.log(
                        format!("{path}/EyeControls3D"),
                        &EyeControls3D::new()
                            .with_position(c.eye_um)
                            .with_look_target(c.target_um)
                            .with_eye_up(EYE_UP),
                    )?;
                }
            }
        }
        Ok(())
    }
}

/// A view of the entities under `origin` (an entity path without its leading `/`).
fn view(class: &'static str, name: String, origin: String, camera: Option<Camera>) -> Node {
    Node::View {
        id: id(&format!("view {origin}")),
        class,
        name,
        // As the SDK writes an origin: the entity path's display form.
        origin: format!("/{origin}"),
        camera,
    }
}

/// One tab per task (sorted by prefix, so that tasks recorded by parallel workers get the same
/// tabs every run).
fn tree(tasks: &[TaskView]) -> Node {
    let mut tasks = tasks.to_vec();
    tasks.sort_by(|a, b| a.prefix.cmp(&b.prefix));
    let tabs = tasks
        .into_iter()
        .map(|t| {
            let p = t.prefix;
            let name = p.rsplit('/').next().unwrap_or(&p).to_string();
            let right = Node::Container {
                id: id(&format!("right {p}")),
                kind: ContainerKind::Vertical,
                name: None,
                shares: Shares::Rows(vec![0.55, 0.3, 0.15]),
                children: vec![
                    view(
                        "TimeSeries",
                        format!("{name}: timelines"),
                        format!("{p}/timeline"),
                        None,
                    ),
                    view(
                        "TextLog",
                        format!("{name}: events"),
                        format!("{p}/events"),
                        None,
                    ),
                    view(
                        "TextDocument",
                        format!("{name}: task"),
                        format!("{p}/info"),
                        None,
                    ),
                ],
            };
            Node::Container {
                id: id(&format!("tab {p}")),
                kind: ContainerKind::Horizontal,
                name: Some(name.clone()),
                shares: Shares::Columns(vec![0.6, 0.4]),
                children: vec![
                    view(
                        "3D",
                        format!("{name}: scene"),
                        format!("{p}/scene"),
                        Some(t.camera),
                    ),
                    right,
                ],
            }
        })
        .collect();
    Node::Container {
        id: id("root"),
        kind: ContainerKind::Tabs,
        name: None,
        shares: Shares::None,
        children: tabs,
    }
}

/// Sends the layout of `tasks` through `rec`, to be activated (and made the default) once the
/// viewer has it all.
pub(super) fn send(rec: &RecordingStream, tasks: &[TaskView]) -> Result<(), RecordingError> {
    let (bp, storage) = RecordingStreamBuilder::new(APPLICATION_ID)
        .blueprint()
        .memory()?;
    // The viewer reads blueprint data on this timeline.
    bp.set_time_sequence("blueprint", 0);
    let root = tree(tasks);
    root.log(&bp)?;
    let Node::Container { id: root_id, .. } = root else {
        unreachable!("tree() returns the tabs container")
    };
    bp.log(
        "viewport",
        &ViewportBlueprint::new().with_root_container(RootContainer(root_id)),
    )?;
    let msgs: Vec<LogMsg> = storage.take();
    let Some(first) = msgs.first() else {
        return Ok(());
    };
    let activation = BlueprintActivationCommand {
        blueprint_id: first.store_id().clone(),
        make_active: true,
        make_default: true,
    };
    rec.send_blueprint(msgs, activation);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_stable_uuids() {
        // As the viewer parses the ids in blueprint paths: 8-4-4-4-12 lowercase hex.
        let a = id("view tasks/c_A_150um_seed7/scene").to_string();
        assert_eq!(a, id("view tasks/c_A_150um_seed7/scene").to_string());
        assert_ne!(a, id("view tasks/c_A_150um_seed8/scene").to_string());
        let parts: Vec<usize> = a.split('-').map(str::len).collect();
        assert_eq!(parts, [8, 4, 4, 4, 12]);
        assert_eq!(&a[14..15], "8", "version 8");
    }

    #[test]
    fn the_camera_looks_at_the_cell_from_the_objective_side() {
        let c = Camera::on_cell([1.0, 2.0, 3.0], 67.5);
        assert_eq!(c.target_um, [1.0, 2.0, 3.0]);
        let d: Vec<f32> = (0..3).map(|k| c.eye_um[k] - c.target_um[k]).collect();
        let dist = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        assert!((dist - EYE_DISTANCE_RADII * 67.5).abs() < 1e-3, "{dist}");
        assert!(
            d[2] > d[0].abs() && d[2] > d[1].abs(),
            "mostly along +Z: {d:?}"
        );
    }
}
