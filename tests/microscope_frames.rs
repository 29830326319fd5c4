//! The microscope frames shown in docs/DESIGN.md ("Microscope image"): the scene at the start of
//! a demonstration (tip 25 µm beside the cell in +x, polar body at θ = 30°) with the tip in the
//! focal plane and 150 µm above it, rendered by envs' `brightfield` and encoded as the LeRobot
//! export stores a frame. The files in docs/ must be these bytes;
//! `MICROASSIST_WRITE_DOCS=1 cargo test --release --test microscope_frames` writes them.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the failure report

use std::path::Path;

use microassist::lerobot::frame_png;
use microassist_envs::Vec3;
use microassist_envs::brightfield::{Scene, render};
use microassist_envs::sensors::Microscope;

fn frame(tip_z_um: f64) -> Vec<u8> {
    let r = 0.5 * 134.59;
    let scene = Scene {
        cell_centre_um: Vec3::zeros(),
        cell_radius_um: r,
        polar_body_angle_rad: 30f64.to_radians(),
        tip_um: Vec3::new(r + 25.0, 10.0, tip_z_um),
        holding_um: Vec3::new(-r, 0.0, 0.0),
    };
    frame_png(&render(&scene, &Microscope::focused_on(&Vec3::zeros()))).unwrap()
}

#[test]
fn the_docs_frames_are_the_renderers() {
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
    for (name, z) in [("microscope-z0.png", 0.0), ("microscope-z150.png", 150.0)] {
        let png = frame(z);
        let path = docs.join(name);
        if std::env::var_os("MICROASSIST_WRITE_DOCS").is_some() {
            std::fs::write(&path, &png).unwrap();
        }
        let on_disk = std::fs::read(&path).unwrap_or_default();
        assert!(
            on_disk == png,
            "{} differs from the renderer's frame; rewrite it with \
             MICROASSIST_WRITE_DOCS=1 cargo test --release --test microscope_frames",
            path.display()
        );
    }
    assert_ne!(frame(0.0), frame(150.0));
}
