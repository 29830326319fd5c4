//! The bridge wire protocol, version 1: fixed-layout little-endian frames over UDP with a
//! version handshake, per-stream sequence numbers, sender timestamps and a CRC-32.
//!
//! `hardware/PROTOCOL.md` is the normative description a lab reads to write a bridge; this module
//! is its reference implementation. Encoding writes into a caller's buffer and decoding reads a
//! borrowed slice: neither allocates, and [`decode_frame`] returns an error (never panics) on any
//! input, which `tests/frames.rs` (proptest) and `fuzz/fuzz_targets/decode_frame.rs` check.
//!
//! Layout of every frame (offsets in bytes):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic `b"MABR"` |
//! | 4 | 1 | protocol version (`1`) |
//! | 5 | 1 | message kind ([`Kind`]) |
//! | 6 | 2 | payload length `N` (u16), fixed per kind |
//! | 8 | 4 | sequence number (u32), per sender and stream, wrapping |
//! | 12 | 8 | sender timestamp, µs of the sender's monotonic clock (u64) |
//! | 20 | N | payload |
//! | 20 + N | 4 | CRC-32 (IEEE 802.3, as zlib / `crc32fast`) of bytes `0 .. 20 + N` |

use nalgebra::Vector3;

use crate::command::ManipulatorCommand;

/// Frame magic, ASCII "MABR" (microassist bridge).
pub const MAGIC: [u8; 4] = *b"MABR";
/// The protocol version this build speaks.
pub const PROTOCOL_VERSION: u8 = 1;
/// Header length in bytes (magic, version, kind, length, sequence, timestamp).
pub const HEADER_LEN: usize = 20;
/// Trailer length in bytes (the CRC-32).
pub const CRC_LEN: usize = 4;
/// Largest frame of version 1 (the Welcome message), rounded up; receive buffers use this size.
pub const MAX_FRAME_LEN: usize = 256;
/// Default UDP port of a bridge (unassigned by IANA in the dynamic range).
pub const DEFAULT_PORT: u16 = 47_800;

/// Stylus button bit: the operator asks to (re-)arm the assistance (rising edge).
pub const BUTTON_ARM: u32 = 1 << 0;
/// Haptic status bit: the hardware emergency stop is pressed.
pub const STATUS_ESTOP: u32 = 1 << 0;
/// Haptic status bit: the device reports a fault of its own (amplifier, encoder, overheating).
pub const STATUS_DEVICE_FAULT: u32 = 1 << 1;
/// Force command flag: the force is meant to be applied (clear = the bridge must output zero).
pub const FORCE_ENABLE: u32 = 1 << 0;
/// Manipulator state flag: the axes are moving.
pub const MANIP_MOVING: u8 = 1 << 0;
/// Manipulator state flag: the controller reports a fault (limit switch, stall).
pub const MANIP_FAULT: u8 = 1 << 1;

/// Message kinds (the byte at offset 5).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// Client → bridge: open a session.
    Hello = 1,
    /// Bridge → client: session accepted, with the devices' capabilities.
    Welcome = 2,
    /// Bridge → client: session refused.
    Reject = 3,
    /// Bridge → client, at the haptic rate: stylus pose, buttons, status.
    HapticState = 4,
    /// Client → bridge, at the haptic rate: the force to display.
    ForceCommand = 5,
    /// Bridge → client, at the camera rate: the cell top `P_c^top`.
    TrackerState = 6,
    /// Bridge → client, at the manipulator rate: one pipette's position.
    ManipulatorState = 7,
    /// Client → bridge: move, velocity or stop for one pipette.
    PipetteCommand = 8,
    /// Either direction: the session ends.
    Bye = 9,
}

impl Kind {
    /// The kind of a wire byte.
    pub fn from_u8(b: u8) -> Option<Self> {
        Some(match b {
            1 => Self::Hello,
            2 => Self::Welcome,
            3 => Self::Reject,
            4 => Self::HapticState,
            5 => Self::ForceCommand,
            6 => Self::TrackerState,
            7 => Self::ManipulatorState,
            8 => Self::PipetteCommand,
            9 => Self::Bye,
            _ => return None,
        })
    }

    /// The fixed payload length of this kind, bytes.
    pub fn payload_len(self) -> usize {
        match self {
            Self::Hello => 4,
            Self::Welcome => 4 + 8 + 24 + 24 + 8 + 8 + 8 + 2 * MANIPULATOR_INFO_LEN + 8,
            Self::Reject => 4,
            Self::HapticState => 24 + 32 + 4 + 4,
            Self::ForceCommand => 24 + 4 + 4,
            Self::TrackerState => 8 + 24,
            Self::ManipulatorState => 8 + 24,
            Self::PipetteCommand => 8 + 24 + 8,
            Self::Bye => 4,
        }
    }
}

const MANIPULATOR_INFO_LEN: usize = 8 + 8 + 24 + 24;

/// PipetteCommand mode byte: stop all axes now (decelerate at the controller's maximum).
const MODE_STOP: u8 = 0;
/// PipetteCommand mode byte: move to `value` (µm) at no more than `speed_um_s`.
const MODE_MOVE_TO: u8 = 1;
/// PipetteCommand mode byte: move at velocity `value` (µm/s) until the next command.
const MODE_VELOCITY: u8 = 2;

/// Which pipette a manipulator message is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Pipette {
    /// The injection pipette (comes from 3 o'clock, +x), `P_i`.
    Injection = 0,
    /// The holding pipette (at 9 o'clock, −x), `P_h`.
    Holding = 1,
}

/// Client → bridge: open a session, offering a range of protocol versions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hello {
    /// Lowest version the client speaks.
    pub min_version: u8,
    /// Highest version the client speaks.
    pub max_version: u8,
}

/// One manipulator's capabilities, in the Welcome message.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ManipulatorInfo {
    /// Number of motorised axes (3 for x, y, z).
    pub axes: u8,
    /// Highest speed the controller accepts, µm/s.
    pub max_speed_um_s: f64,
    /// Travel limits in the camera frame, µm (lower corner).
    pub travel_min_um: [f64; 3],
    /// Travel limits in the camera frame, µm (upper corner).
    pub travel_max_um: [f64; 3],
}

/// Bridge → client: session accepted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Welcome {
    /// The version chosen for this session.
    pub version: u8,
    /// Largest continuous force the haptic device can display, N.
    pub max_force_n: f64,
    /// Stylus workspace, mm, in camera-frame axes (lower corner).
    pub workspace_min_mm: [f64; 3],
    /// Stylus workspace, mm, in camera-frame axes (upper corner).
    pub workspace_max_mm: [f64; 3],
    /// Rate of HapticState messages, Hz.
    pub haptic_rate_hz: f64,
    /// Rate of TrackerState messages, Hz.
    pub tracker_rate_hz: f64,
    /// Rate of ManipulatorState messages per pipette, Hz.
    pub manipulator_rate_hz: f64,
    /// The injection pipette's manipulator.
    pub injection: ManipulatorInfo,
    /// The holding pipette's manipulator.
    pub holding: ManipulatorInfo,
    /// The Hello's timestamp, echoed, so the client can estimate the clock offset.
    pub echo_timestamp_us: u64,
}

/// Why a bridge refused a session.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum RejectCode {
    /// No common protocol version.
    Version = 1,
    /// Another client holds the session.
    Busy = 2,
    /// The devices are not ready (not homed, SDK failed to open).
    NotReady = 3,
}

/// Bridge → client: session refused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reject {
    /// Why.
    pub code: RejectCode,
    /// Lowest version the bridge speaks.
    pub min_version: u8,
    /// Highest version the bridge speaks.
    pub max_version: u8,
}

/// Bridge → client: the stylus.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HapticState {
    /// Stylus tip position, mm, camera-frame axes (the bridge applies the device→camera rotation).
    pub position_mm: [f64; 3],
    /// Stylus orientation as a unit quaternion `[w, x, y, z]`, camera-frame axes.
    pub orientation_wxyz: [f64; 4],
    /// Button bits ([`BUTTON_ARM`], others free for the lab).
    pub buttons: u32,
    /// Status bits ([`STATUS_ESTOP`], [`STATUS_DEVICE_FAULT`]).
    pub status: u32,
}

/// Client → bridge: the force on the operator's hand.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceCommand {
    /// Force, N, camera-frame axes.
    pub force_n: [f64; 3],
    /// Flags ([`FORCE_ENABLE`]).
    pub flags: u32,
}

/// Bridge → client: the tracked cell top. The bridge backend turns it into a
/// [`TrackerSample`](crate::device::TrackerSample) stamped on the loop's clock.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerState {
    /// When the camera frame was exposed, µs of the bridge's clock (≤ the header timestamp).
    pub captured_us: u64,
    /// `P_c^top`, µm, camera frame.
    pub cell_top_um: [f64; 3],
}

/// Bridge → client: one pipette's position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ManipulatorState {
    /// Which pipette.
    pub pipette: Pipette,
    /// Flags ([`MANIP_MOVING`], [`MANIP_FAULT`]).
    pub flags: u8,
    /// Tip position, µm, camera frame.
    pub position_um: [f64; 3],
}

/// Client → bridge: a [`ManipulatorCommand`] for one pipette. On the wire it is a mode byte
/// (0 stop, 1 move to, 2 velocity), a vector and a speed; fields a mode does not use are zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PipetteCommand {
    /// Which pipette.
    pub pipette: Pipette,
    /// What to do.
    pub command: ManipulatorCommand,
}

/// Why a session ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum ByeReason {
    /// Orderly shutdown.
    Shutdown = 0,
    /// The sender detected a fault.
    Fault = 1,
    /// The emergency stop.
    EmergencyStop = 2,
}

/// Either direction: the session ends; the bridge zeroes the force and stops the pipettes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bye {
    /// Why.
    pub reason: ByeReason,
}

/// A message body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Message {
    /// See [`Hello`].
    Hello(Hello),
    /// See [`Welcome`].
    Welcome(Welcome),
    /// See [`Reject`].
    Reject(Reject),
    /// See [`HapticState`].
    HapticState(HapticState),
    /// See [`ForceCommand`].
    ForceCommand(ForceCommand),
    /// See [`TrackerState`].
    TrackerState(TrackerState),
    /// See [`ManipulatorState`].
    ManipulatorState(ManipulatorState),
    /// See [`PipetteCommand`].
    PipetteCommand(PipetteCommand),
    /// See [`Bye`].
    Bye(Bye),
}

impl Message {
    /// The wire kind of this message.
    pub fn kind(&self) -> Kind {
        match self {
            Self::Hello(_) => Kind::Hello,
            Self::Welcome(_) => Kind::Welcome,
            Self::Reject(_) => Kind::Reject,
            Self::HapticState(_) => Kind::HapticState,
            Self::ForceCommand(_) => Kind::ForceCommand,
            Self::TrackerState(_) => Kind::TrackerState,
            Self::ManipulatorState(_) => Kind::ManipulatorState,
            Self::PipetteCommand(_) => Kind::PipetteCommand,
            Self::Bye(_) => Kind::Bye,
        }
    }
}

/// One frame: header fields plus a message.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    /// Sequence number in the sender's stream for this kind (and pipette).
    pub seq: u32,
    /// Sender's monotonic clock at sending, µs.
    pub timestamp_us: u64,
    /// The body.
    pub message: Message,
}

/// Why bytes are not a valid frame. Every variant names what was wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Fewer bytes than a header and a CRC.
    #[error("frame too short: {len} bytes, need at least {}", HEADER_LEN + CRC_LEN)]
    TooShort {
        /// Bytes received.
        len: usize,
    },
    /// The first four bytes are not `MABR`.
    #[error("bad magic {found:02x?}, expected \"MABR\"")]
    BadMagic {
        /// The bytes found.
        found: [u8; 4],
    },
    /// A version this build does not decode.
    #[error("protocol version {found}, this build speaks {PROTOCOL_VERSION}")]
    UnsupportedVersion {
        /// The version byte.
        found: u8,
    },
    /// An unknown kind byte.
    #[error("unknown message kind {found}")]
    UnknownKind {
        /// The kind byte.
        found: u8,
    },
    /// The payload length field does not match the kind's fixed length.
    #[error("{kind:?}: payload length field {found}, expected {expected}")]
    BadPayloadLength {
        /// The kind.
        kind: Kind,
        /// The length field.
        found: usize,
        /// The kind's fixed length.
        expected: usize,
    },
    /// The datagram's size does not match header + payload + CRC.
    #[error("frame length {found} bytes, header says {expected}")]
    BadFrameLength {
        /// Bytes received.
        found: usize,
        /// Bytes the header implies.
        expected: usize,
    },
    /// The CRC-32 does not match.
    #[error("bad checksum: frame says {stored:#010x}, content hashes to {computed:#010x}")]
    BadChecksum {
        /// The trailer.
        stored: u32,
        /// CRC-32 of the content.
        computed: u32,
    },
    /// A floating-point field is NaN or infinite.
    #[error("{kind:?}.{field} is not finite")]
    NonFinite {
        /// The kind.
        kind: Kind,
        /// The field.
        field: &'static str,
    },
    /// An enumerated byte has no meaning.
    #[error("{kind:?}.{field}: invalid value {value}")]
    BadEnum {
        /// The kind.
        kind: Kind,
        /// The field.
        field: &'static str,
        /// The byte.
        value: u8,
    },
    /// A reserved field is not zero (a newer sender, or corruption the CRC missed).
    #[error("{kind:?}: reserved bytes are not zero")]
    NonZeroReserved {
        /// The kind.
        kind: Kind,
    },
}

/// The caller's buffer cannot hold the frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("buffer of {len} bytes cannot hold a {needed}-byte frame")]
pub struct BufferTooSmall {
    /// The buffer's length.
    pub len: usize,
    /// The frame's length.
    pub needed: usize,
}

/// The encoded length of a frame of this kind, bytes.
pub fn frame_len(kind: Kind) -> usize {
    HEADER_LEN + kind.payload_len() + CRC_LEN
}

/// Encodes `frame` into the start of `buf` and returns its length. Values are written as given
/// (also non-finite ones: the decoder, not the encoder, is the boundary), so tests can inject
/// faults through this very encoder.
pub fn encode_frame(frame: &Frame, buf: &mut [u8]) -> Result<usize, BufferTooSmall> {
    let kind = frame.message.kind();
    let n = frame_len(kind);
    if buf.len() < n {
        return Err(BufferTooSmall {
            len: buf.len(),
            needed: n,
        });
    }
    let buf = &mut buf[..n];
    buf.fill(0);
    let mut w = Writer { buf, pos: 0 };
    w.bytes(&MAGIC);
    w.u8(PROTOCOL_VERSION);
    w.u8(kind as u8);
    w.u16(kind.payload_len() as u16);
    w.u32(frame.seq);
    w.u64(frame.timestamp_us);
    match &frame.message {
        Message::Hello(m) => {
            w.u8(m.min_version);
            w.u8(m.max_version);
            w.skip(2);
        }
        Message::Welcome(m) => {
            w.u8(m.version);
            w.skip(3);
            w.f64(m.max_force_n);
            w.f64s(&m.workspace_min_mm);
            w.f64s(&m.workspace_max_mm);
            w.f64(m.haptic_rate_hz);
            w.f64(m.tracker_rate_hz);
            w.f64(m.manipulator_rate_hz);
            for info in [&m.injection, &m.holding] {
                w.u8(info.axes);
                w.skip(7);
                w.f64(info.max_speed_um_s);
                w.f64s(&info.travel_min_um);
                w.f64s(&info.travel_max_um);
            }
            w.u64(m.echo_timestamp_us);
        }
        Message::Reject(m) => {
            w.u8(m.code as u8);
            w.u8(m.min_version);
            w.u8(m.max_version);
            w.skip(1);
        }
        Message::HapticState(m) => {
            w.f64s(&m.position_mm);
            w.f64s(&m.orientation_wxyz);
            w.u32(m.buttons);
            w.u32(m.status);
        }
        Message::ForceCommand(m) => {
            w.f64s(&m.force_n);
            w.u32(m.flags);
            w.skip(4);
        }
        Message::TrackerState(m) => {
            w.u64(m.captured_us);
            w.f64s(&m.cell_top_um);
        }
        Message::ManipulatorState(m) => {
            w.u8(m.pipette as u8);
            w.u8(m.flags);
            w.skip(6);
            w.f64s(&m.position_um);
        }
        Message::PipetteCommand(m) => {
            let (mode, value, speed_um_s) = match m.command {
                ManipulatorCommand::Stop => (MODE_STOP, Vector3::zeros(), 0.0),
                ManipulatorCommand::MoveTo {
                    target_um,
                    speed_um_s,
                } => (MODE_MOVE_TO, target_um, speed_um_s),
                ManipulatorCommand::Velocity { velocity_um_s } => {
                    (MODE_VELOCITY, velocity_um_s, 0.0)
                }
            };
            w.u8(m.pipette as u8);
            w.u8(mode);
            w.skip(6);
            w.f64s(value.as_slice());
            w.f64(speed_um_s);
        }
        Message::Bye(m) => {
            w.u8(m.reason as u8);
            w.skip(3);
        }
    }
    let body = n - CRC_LEN;
    let crc = crc32fast::hash(&w.buf[..body]);
    w.u32(crc);
    Ok(n)
}

/// Decodes one frame. Checks, in order: length, magic, version, kind, payload length, datagram
/// length, CRC-32, reserved bytes, enumerations, finiteness of every float. Never panics.
pub fn decode_frame(bytes: &[u8]) -> Result<Frame, DecodeError> {
    let mut r = Reader { buf: bytes, pos: 0 };
    let kind = r.header()?;
    check_length_and_crc(bytes, kind)?;
    let seq = r.u32();
    let timestamp_us = r.u64();
    let message = match kind {
        Kind::Hello => Message::Hello(r.hello()?),
        Kind::Welcome => Message::Welcome(r.welcome()?),
        Kind::Reject => Message::Reject(r.reject()?),
        Kind::HapticState => Message::HapticState(r.haptic_state()?),
        Kind::ForceCommand => Message::ForceCommand(r.force_command()?),
        Kind::TrackerState => Message::TrackerState(r.tracker_state()?),
        Kind::ManipulatorState => Message::ManipulatorState(r.manipulator_state()?),
        Kind::PipetteCommand => Message::PipetteCommand(r.pipette_command()?),
        Kind::Bye => Message::Bye(r.bye()?),
    };
    Ok(Frame {
        seq,
        timestamp_us,
        message,
    })
}

/// The datagram's length against the kind's, then the CRC-32 over everything before it.
fn check_length_and_crc(bytes: &[u8], kind: Kind) -> Result<(), DecodeError> {
    let expected = frame_len(kind);
    if bytes.len() != expected {
        return Err(DecodeError::BadFrameLength {
            found: bytes.len(),
            expected,
        });
    }
    let body = expected - CRC_LEN;
    let stored = u32::from_le_bytes([
        bytes[body],
        bytes[body + 1],
        bytes[body + 2],
        bytes[body + 3],
    ]);
    let computed = crc32fast::hash(&bytes[..body]);
    if stored != computed {
        return Err(DecodeError::BadChecksum { stored, computed });
    }
    Ok(())
}

/// An unused float field: +0.0 exactly (all bits zero, as the encoder writes it; `-0.0` is not).
fn unused(x: f64) -> bool {
    x.to_bits() == 0
}

/// A write cursor over a buffer whose length the caller checked.
struct Writer<'a> {
    buf: &'a mut [u8],
    pos: usize,
}

impl Writer<'_> {
    fn bytes(&mut self, b: &[u8]) {
        self.buf[self.pos..self.pos + b.len()].copy_from_slice(b);
        self.pos += b.len();
    }
    fn skip(&mut self, n: usize) {
        self.pos += n;
    }
    fn u8(&mut self, v: u8) {
        self.bytes(&[v]);
    }
    fn u16(&mut self, v: u16) {
        self.bytes(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        for x in v {
            self.f64(*x);
        }
    }
}

/// A read cursor over a slice whose length `decode_frame` checked against the kind, so the reads
/// below stay in bounds; `get` keeps them panic-free even if that check were wrong.
struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        if let Some(src) = self.buf.get(self.pos..self.pos + N) {
            out.copy_from_slice(src);
        }
        self.pos += N;
        out
    }
    fn array4(&mut self) -> [u8; 4] {
        self.take::<4>()
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn finite(&mut self, kind: Kind, field: &'static str) -> Result<f64, DecodeError> {
        let v = f64::from_le_bytes(self.take());
        if v.is_finite() {
            Ok(v)
        } else {
            Err(DecodeError::NonFinite { kind, field })
        }
    }
    fn finite3(&mut self, kind: Kind, field: &'static str) -> Result<[f64; 3], DecodeError> {
        Ok([
            self.finite(kind, field)?,
            self.finite(kind, field)?,
            self.finite(kind, field)?,
        ])
    }
    fn reserved(&mut self, n: usize, kind: Kind) -> Result<(), DecodeError> {
        let ok = self
            .buf
            .get(self.pos..self.pos + n)
            .is_some_and(|b| b.iter().all(|&x| x == 0));
        self.pos += n;
        if ok {
            Ok(())
        } else {
            Err(DecodeError::NonZeroReserved { kind })
        }
    }
    /// An enumerated byte, `meaning` giving its value (`None`: the byte has no meaning, a
    /// [`DecodeError::BadEnum`]).
    fn enumerated<T>(
        &mut self,
        kind: Kind,
        field: &'static str,
        meaning: impl FnOnce(u8) -> Option<T>,
    ) -> Result<T, DecodeError> {
        let value = self.u8();
        meaning(value).ok_or(DecodeError::BadEnum { kind, field, value })
    }
    fn pipette(&mut self, kind: Kind) -> Result<Pipette, DecodeError> {
        self.enumerated(kind, "pipette", |b| match b {
            0 => Some(Pipette::Injection),
            1 => Some(Pipette::Holding),
            _ => None,
        })
    }
    fn manipulator_info(
        &mut self,
        kind: Kind,
        field: &'static str,
    ) -> Result<ManipulatorInfo, DecodeError> {
        let axes = self.u8();
        self.reserved(7, kind)?;
        Ok(ManipulatorInfo {
            axes,
            max_speed_um_s: self.finite(kind, field)?,
            travel_min_um: self.finite3(kind, field)?,
            travel_max_um: self.finite3(kind, field)?,
        })
    }

    /// The header up to the payload length, for a datagram of `len` bytes: minimum length,
    /// magic, version, kind, and the payload length the kind fixes. Leaves the reader at the
    /// sequence number.
    fn header(&mut self) -> Result<Kind, DecodeError> {
        let len = self.buf.len();
        if len < HEADER_LEN + CRC_LEN {
            return Err(DecodeError::TooShort { len });
        }
        let magic = self.array4();
        if magic != MAGIC {
            return Err(DecodeError::BadMagic { found: magic });
        }
        let version = self.u8();
        if version != PROTOCOL_VERSION {
            return Err(DecodeError::UnsupportedVersion { found: version });
        }
        let kind_byte = self.u8();
        let kind = Kind::from_u8(kind_byte).ok_or(DecodeError::UnknownKind { found: kind_byte })?;
        let len_field = self.u16() as usize;
        if len_field != kind.payload_len() {
            return Err(DecodeError::BadPayloadLength {
                kind,
                found: len_field,
                expected: kind.payload_len(),
            });
        }
        Ok(kind)
    }

    // One reader per message kind, each the payload layout of PROTOCOL.md in order.

    fn hello(&mut self) -> Result<Hello, DecodeError> {
        let min_version = self.u8();
        let max_version = self.u8();
        self.reserved(2, Kind::Hello)?;
        Ok(Hello {
            min_version,
            max_version,
        })
    }

    fn welcome(&mut self) -> Result<Welcome, DecodeError> {
        let kind = Kind::Welcome;
        let version = self.u8();
        self.reserved(3, kind)?;
        Ok(Welcome {
            version,
            max_force_n: self.finite(kind, "max_force_n")?,
            workspace_min_mm: self.finite3(kind, "workspace_min_mm")?,
            workspace_max_mm: self.finite3(kind, "workspace_max_mm")?,
            haptic_rate_hz: self.finite(kind, "haptic_rate_hz")?,
            tracker_rate_hz: self.finite(kind, "tracker_rate_hz")?,
            manipulator_rate_hz: self.finite(kind, "manipulator_rate_hz")?,
            injection: self.manipulator_info(kind, "injection")?,
            holding: self.manipulator_info(kind, "holding")?,
            echo_timestamp_us: self.u64(),
        })
    }

    fn reject(&mut self) -> Result<Reject, DecodeError> {
        let kind = Kind::Reject;
        let code = self.enumerated(kind, "code", |b| match b {
            1 => Some(RejectCode::Version),
            2 => Some(RejectCode::Busy),
            3 => Some(RejectCode::NotReady),
            _ => None,
        })?;
        let min_version = self.u8();
        let max_version = self.u8();
        self.reserved(1, kind)?;
        Ok(Reject {
            code,
            min_version,
            max_version,
        })
    }

    fn haptic_state(&mut self) -> Result<HapticState, DecodeError> {
        let kind = Kind::HapticState;
        let position_mm = self.finite3(kind, "position_mm")?;
        let mut orientation_wxyz = [0.0; 4];
        for q in &mut orientation_wxyz {
            *q = self.finite(kind, "orientation_wxyz")?;
        }
        Ok(HapticState {
            position_mm,
            orientation_wxyz,
            buttons: self.u32(),
            status: self.u32(),
        })
    }

    fn force_command(&mut self) -> Result<ForceCommand, DecodeError> {
        let kind = Kind::ForceCommand;
        let force_n = self.finite3(kind, "force_n")?;
        let flags = self.u32();
        self.reserved(4, kind)?;
        Ok(ForceCommand { force_n, flags })
    }

    fn tracker_state(&mut self) -> Result<TrackerState, DecodeError> {
        Ok(TrackerState {
            captured_us: self.u64(),
            cell_top_um: self.finite3(Kind::TrackerState, "cell_top_um")?,
        })
    }

    fn manipulator_state(&mut self) -> Result<ManipulatorState, DecodeError> {
        let kind = Kind::ManipulatorState;
        let pipette = self.pipette(kind)?;
        let flags = self.u8();
        self.reserved(6, kind)?;
        Ok(ManipulatorState {
            pipette,
            flags,
            position_um: self.finite3(kind, "position_um")?,
        })
    }

    fn pipette_command(&mut self) -> Result<PipetteCommand, DecodeError> {
        let kind = Kind::PipetteCommand;
        let pipette = self.pipette(kind)?;
        let mode = self.u8();
        self.reserved(6, kind)?;
        let value = Vector3::from(self.finite3(kind, "value")?);
        let speed_um_s = self.finite(kind, "speed_um_s")?;
        // Fields the mode does not use must be zero, like reserved bytes: one meaning per
        // frame, so a decoded command re-encodes to the very same bytes.
        let command = match mode {
            MODE_STOP if value.iter().all(|&x| unused(x)) && unused(speed_um_s) => {
                ManipulatorCommand::Stop
            }
            MODE_MOVE_TO => ManipulatorCommand::MoveTo {
                target_um: value,
                speed_um_s,
            },
            MODE_VELOCITY if unused(speed_um_s) => ManipulatorCommand::Velocity {
                velocity_um_s: value,
            },
            MODE_STOP | MODE_VELOCITY => return Err(DecodeError::NonZeroReserved { kind }),
            value => {
                return Err(DecodeError::BadEnum {
                    kind,
                    field: "mode",
                    value,
                });
            }
        };
        Ok(PipetteCommand { pipette, command })
    }

    fn bye(&mut self) -> Result<Bye, DecodeError> {
        let kind = Kind::Bye;
        let reason = self.enumerated(kind, "reason", |b| match b {
            0 => Some(ByeReason::Shutdown),
            1 => Some(ByeReason::Fault),
            2 => Some(ByeReason::EmergencyStop),
            _ => None,
        })?;
        self.reserved(3, kind)?;
        Ok(Bye { reason })
    }
}

/// Serial-number comparison (RFC 1982) of wrapping u32 sequence numbers: how far `new` is ahead
/// of `last` (negative: behind, i.e. reordered; zero: a duplicate).
pub fn seq_delta(new: u32, last: u32) -> i64 {
    i64::from(new.wrapping_sub(last) as i32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn haptic() -> Frame {
        Frame {
            seq: 7,
            timestamp_us: 123_456,
            message: Message::HapticState(HapticState {
                position_mm: [1.0, -2.0, 3.5],
                orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
                buttons: BUTTON_ARM,
                status: 0,
            }),
        }
    }

    #[test]
    fn every_kind_fits_the_receive_buffer() {
        for b in 1..=9u8 {
            let k = Kind::from_u8(b).unwrap();
            assert!(frame_len(k) <= MAX_FRAME_LEN, "{k:?}");
        }
        assert_eq!(Kind::from_u8(0), None);
        assert_eq!(Kind::from_u8(10), None);
    }

    #[test]
    fn haptic_state_layout_is_the_documented_one() {
        // PROTOCOL.md: HapticState = 20-byte header + 64-byte payload + 4-byte CRC.
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&haptic(), &mut buf).unwrap();
        assert_eq!(n, 88);
        assert_eq!(&buf[0..4], b"MABR");
        assert_eq!(buf[4], 1);
        assert_eq!(buf[5], 4);
        assert_eq!(u16::from_le_bytes([buf[6], buf[7]]), 64);
        assert_eq!(u32::from_le_bytes(buf[8..12].try_into().unwrap()), 7);
        assert_eq!(f64::from_le_bytes(buf[20..28].try_into().unwrap()), 1.0);
        let crc = crc32fast::hash(&buf[..84]);
        assert_eq!(u32::from_le_bytes(buf[84..88].try_into().unwrap()), crc);
        assert_eq!(decode_frame(&buf[..n]).unwrap(), haptic());
    }

    #[test]
    fn corrupt_byte_is_a_checksum_error_and_nan_is_named() {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&haptic(), &mut buf).unwrap();
        let mut bad = buf;
        bad[30] ^= 0x40;
        assert!(matches!(
            decode_frame(&bad[..n]),
            Err(DecodeError::BadChecksum { .. })
        ));
        let mut f = haptic();
        if let Message::HapticState(h) = &mut f.message {
            h.position_mm[1] = f64::NAN;
        }
        let n = encode_frame(&f, &mut buf).unwrap();
        assert_eq!(
            decode_frame(&buf[..n]),
            Err(DecodeError::NonFinite {
                kind: Kind::HapticState,
                field: "position_mm"
            })
        );
        assert_eq!(
            decode_frame(&buf[..n - 1]),
            Err(DecodeError::BadFrameLength {
                found: n - 1,
                expected: n
            })
        );
    }

    #[test]
    fn crc_is_the_documented_crc32() {
        // PROTOCOL.md's check value (CRC-32/ISO-HDLC, as zlib).
        assert_eq!(crc32fast::hash(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn sequence_arithmetic_wraps() {
        assert_eq!(seq_delta(5, 4), 1);
        assert_eq!(seq_delta(4, 4), 0);
        assert_eq!(seq_delta(3, 4), -1);
        assert_eq!(seq_delta(0, u32::MAX), 1);
        assert_eq!(seq_delta(u32::MAX, 0), -1);
    }
}
