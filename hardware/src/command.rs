//! The command a manipulator takes: its own module because the device traits
//! ([`crate::device`]) send it and the bridge protocol ([`crate::protocol`]) encodes it, and the
//! protocol's decode errors are part of the device errors ([`crate::error`]).

use nalgebra::Vector3;

/// A command to a manipulator.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ManipulatorCommand {
    /// Stop all axes now.
    Stop,
    /// Move to a position, µm, at no more than `speed_um_s`.
    MoveTo {
        /// Target, µm, camera frame.
        target_um: Vector3<f64>,
        /// Speed bound, µm/s.
        speed_um_s: f64,
    },
    /// Move at a velocity, µm/s, until the next command.
    Velocity {
        /// Velocity, µm/s, camera frame.
        velocity_um_s: Vector3<f64>,
    },
}
