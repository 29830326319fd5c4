//! Error types.

use std::path::PathBuf;

use crate::protocol::DecodeError;

/// A device or link error. `Copy` and allocation-free so the loop can pass it around on the hot
/// path; each maps to one named [`Fault`](crate::Fault).
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DeviceError {
    /// A frame's CRC-32 did not match its content.
    #[error("bridge frame with a bad checksum")]
    BadChecksum,
    /// A value from a device is NaN or infinite.
    #[error("non-finite value in {field}")]
    NonFinite {
        /// The field.
        field: &'static str,
    },
    /// A frame that is not valid protocol (other than a checksum or non-finite value).
    #[error("protocol error: {0}")]
    Protocol(DecodeError),
    /// The bridge said Bye, or the peer is gone (ICMP port unreachable on the socket).
    #[error("bridge disconnected: {why}")]
    Disconnected {
        /// What ended it.
        why: &'static str,
    },
    /// The bridge refused the session.
    #[error("bridge refused the session: {why}")]
    Rejected {
        /// Its reason.
        why: &'static str,
    },
    /// The handshake got no answer in time.
    #[error("no Welcome from the bridge within {timeout_ms} ms")]
    HandshakeTimeout {
        /// How long the client waited.
        timeout_ms: u64,
    },
    /// An operating-system error on the socket.
    #[error("socket error: {0:?}")]
    Io(std::io::ErrorKind),
    /// A device reported a fault of its own.
    #[error("device fault: {what}")]
    Device {
        /// Which device.
        what: &'static str,
    },
}

impl From<std::io::Error> for DeviceError {
    fn from(e: std::io::Error) -> Self {
        match e.kind() {
            std::io::ErrorKind::ConnectionRefused | std::io::ErrorKind::ConnectionReset => {
                Self::Disconnected {
                    why: "peer unreachable (connection refused)",
                }
            }
            k => Self::Io(k),
        }
    }
}

impl From<DecodeError> for DeviceError {
    fn from(e: DecodeError) -> Self {
        match e {
            DecodeError::BadChecksum { .. } => Self::BadChecksum,
            DecodeError::NonFinite { field, .. } => Self::NonFinite { field },
            other => Self::Protocol(other),
        }
    }
}

/// A configuration file or value was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// The file is not valid TOML of the expected shape (toml's message names line and column).
    #[error("{}: {source}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's error.
        source: Box<toml::de::Error>,
    },
    /// A value is out of range.
    #[error("{field}: {why}")]
    Invalid {
        /// The dotted key, e.g. `limits.force_clamp_n`.
        field: &'static str,
        /// What is wrong with it.
        why: String,
    },
    /// A value is out of range (with the file it came from).
    #[error("{}: {field}: {why}", path.display())]
    InvalidInFile {
        /// The file.
        path: PathBuf,
        /// The dotted key.
        field: &'static str,
        /// What is wrong with it.
        why: String,
    },
}

/// Errors of the crate's setup and teardown paths (never raised inside a tick: faults are).
#[derive(Debug, thiserror::Error)]
pub enum HardwareError {
    /// Configuration refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A device or link error outside the loop (connecting, closing).
    #[error(transparent)]
    Device(#[from] DeviceError),
    /// The session log could not be written.
    #[error("session log {}: {source}", path.display())]
    Log {
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        source: std::io::Error,
    },
    /// A setup step found the rig unusable (e.g. the device's force is below the clamp).
    #[error("{0}")]
    Setup(String),
    /// The controller's f_max is above the force this rig allows (`limits.force_clamp_n`, or
    /// the haptic device's own maximum where that is lower): refused before any motion, since
    /// the rig's ceiling would silently reshape every saturated force of eq. 6.
    #[error(
        "the assistance's f_max_n = {f_max_n} N exceeds what this rig allows ({ceiling_n} N: \
         limits.force_clamp_n, capped by the haptic device's maximum); lower f_max_n in the \
         assistance file or raise limits.force_clamp_n in hardware.toml"
    )]
    ForceAboveCeiling {
        /// The controller's f_max, N.
        f_max_n: f64,
        /// The rig's ceiling, N.
        ceiling_n: f64,
    },
}
