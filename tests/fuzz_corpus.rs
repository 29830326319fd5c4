//! The fuzz target's corpus, replayed on the stable toolchain: every file under
//! `fuzz/corpus/decode_frame/` (the committed seeds and whatever `cargo +nightly fuzz run
//! decode_frame` added) and `fuzz/artifacts/decode_frame/` (crashes it found) goes through
//! [`decode_frame`] with the fuzz target's own check: no panic, and an accepted frame re-encodes
//! to the very same bytes.
//!
//! The seeds are defined here, one per frame kind and per way a frame can be refused, each with
//! the outcome it must have; the committed files must be exactly these bytes. After changing
//! the protocol, rewrite them with `MICROASSIST_WRITE_SEED_CORPUS=1 cargo test --release
//! --test fuzz_corpus` and commit the result.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the failure report

use std::path::{Path, PathBuf};

use microassist_hardware::ManipulatorCommand;
use microassist_hardware::protocol::*;
use nalgebra::Vector3;

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/corpus/decode_frame")
}

fn artifacts_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/artifacts/decode_frame")
}

fn encode(seq: u32, message: Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let f = Frame {
        seq,
        timestamp_us: 1_000_000 + u64::from(seq) * 1000,
        message,
    };
    let n = encode_frame(&f, &mut buf).unwrap();
    buf[..n].to_vec()
}

/// Rewrites the CRC after a deliberate edit, so the frame reaches the check after the CRC.
fn recrc(mut b: Vec<u8>) -> Vec<u8> {
    let body = b.len() - CRC_LEN;
    let crc = crc32fast::hash(&b[..body]);
    b[body..].copy_from_slice(&crc.to_le_bytes());
    b
}

fn info(speed: f64) -> ManipulatorInfo {
    ManipulatorInfo {
        axes: 3,
        max_speed_um_s: speed,
        travel_min_um: [-5000.0; 3],
        travel_max_um: [5000.0; 3],
    }
}

/// One valid frame of every kind and every mode of PipetteCommand, in kind order.
fn valid() -> Vec<(&'static str, Vec<u8>)> {
    let mut frames = handshake_frames();
    frames.extend(state_frames());
    frames.extend(pipette_command_frames());
    let bye = Message::Bye(Bye {
        reason: ByeReason::EmergencyStop,
    });
    frames.push(("bye", encode(1, bye)));
    frames
}

/// Hello, Welcome, Reject.
fn handshake_frames() -> Vec<(&'static str, Vec<u8>)> {
    let hello = Message::Hello(Hello {
        min_version: 1,
        max_version: 1,
    });
    let welcome = Message::Welcome(Welcome {
        version: 1,
        max_force_n: 1.4,
        workspace_min_mm: [-190.5, -133.5, -95.5],
        workspace_max_mm: [190.5, 133.5, 95.5],
        haptic_rate_hz: 1000.0,
        tracker_rate_hz: 25.0,
        manipulator_rate_hz: 50.0,
        injection: info(1000.0),
        holding: info(800.0),
        echo_timestamp_us: 42,
    });
    let reject = Message::Reject(Reject {
        code: RejectCode::Busy,
        min_version: 1,
        max_version: 1,
    });
    vec![
        ("hello", encode(0, hello)),
        ("welcome", encode(0, welcome)),
        ("reject-busy", encode(0, reject)),
    ]
}

/// The streams: HapticState, ForceCommand, TrackerState, ManipulatorState.
fn state_frames() -> Vec<(&'static str, Vec<u8>)> {
    let haptic = Message::HapticState(HapticState {
        position_mm: [1.0, -2.0, 3.5],
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        buttons: BUTTON_ARM,
        status: STATUS_ESTOP,
    });
    let force = Message::ForceCommand(ForceCommand {
        force_n: [0.1, -0.2, 0.8],
        flags: FORCE_ENABLE,
    });
    let tracker = Message::TrackerState(TrackerState {
        captured_us: 960_000,
        cell_top_um: [0.0, 0.0, 67.295],
    });
    let manipulator = Message::ManipulatorState(ManipulatorState {
        pipette: Pipette::Holding,
        flags: MANIP_MOVING,
        position_um: [-140.0, 0.0, 0.0],
    });
    vec![
        ("haptic-state", encode(7, haptic)),
        ("force-command", encode(9, force)),
        ("tracker-state", encode(3, tracker)),
        ("manipulator-state", encode(4, manipulator)),
    ]
}

/// PipetteCommand in each of its modes: stop, move to, velocity.
fn pipette_command_frames() -> Vec<(&'static str, Vec<u8>)> {
    let pc = |pipette, command| Message::PipetteCommand(PipetteCommand { pipette, command });
    let move_to = ManipulatorCommand::MoveTo {
        target_um: Vector3::new(40.0, 0.0, 217.3),
        speed_um_s: 500.0,
    };
    let velocity = ManipulatorCommand::Velocity {
        velocity_um_s: Vector3::new(0.0, -10.0, 0.0),
    };
    vec![
        (
            "pipette-stop",
            encode(5, pc(Pipette::Injection, ManipulatorCommand::Stop)),
        ),
        (
            "pipette-move-to",
            encode(6, pc(Pipette::Injection, move_to)),
        ),
        (
            "pipette-velocity",
            encode(8, pc(Pipette::Holding, velocity)),
        ),
    ]
}

/// Every seed: its file name, its bytes, and the outcome (`Ok(kind)` or the error's variant).
fn seeds() -> Vec<(String, Vec<u8>, Result<Kind, &'static str>)> {
    let ok = valid();
    let get = |name: &str| ok.iter().find(|(n, _)| *n == name).unwrap().1.clone();
    let haptic = get("haptic-state");
    let mut out: Vec<(String, Vec<u8>, Result<Kind, &'static str>)> = ok
        .iter()
        .map(|(n, b)| {
            let kind = decode_frame(b).unwrap().message.kind();
            (format!("ok-{n}"), b.clone(), Ok(kind))
        })
        .collect();
    let mut err = |name: &str, b: Vec<u8>, what: &'static str| {
        out.push((format!("err-{name}"), b, Err(what)));
    };
    err("empty", Vec::new(), "TooShort");
    err("header-only", haptic[..HEADER_LEN].to_vec(), "TooShort");
    err(
        "truncated",
        haptic[..haptic.len() / 2].to_vec(),
        "BadFrameLength",
    );
    err(
        "last-byte-cut",
        haptic[..haptic.len() - 1].to_vec(),
        "BadFrameLength",
    );
    let mut long = haptic.clone();
    long.push(0);
    err("one-byte-too-long", long, "BadFrameLength");
    let mut b = haptic.clone();
    b[0] = b'X';
    err("bad-magic", b, "BadMagic");
    let mut b = haptic.clone();
    b[4] = 2;
    err("version-2", b, "UnsupportedVersion");
    let mut b = haptic.clone();
    b[5] = 0;
    err("kind-0", b, "UnknownKind");
    let mut b = haptic.clone();
    b[5] = 10;
    err("kind-10", b, "UnknownKind");
    let mut b = haptic.clone();
    b[6] = 63;
    err("payload-length-field", b, "BadPayloadLength");
    let mut b = haptic.clone();
    b[30] ^= 0x40;
    err("bad-checksum", b, "BadChecksum");
    let mut b = haptic.clone();
    b[20..28].copy_from_slice(&f64::NAN.to_le_bytes());
    err("nan-position", recrc(b), "NonFinite");
    let mut b = get("force-command");
    b[20..28].copy_from_slice(&f64::INFINITY.to_le_bytes());
    err("infinite-force", recrc(b), "NonFinite");
    let mut b = get("force-command");
    b[HEADER_LEN + 28] = 1;
    err("force-reserved", recrc(b), "NonZeroReserved");
    let mut b = get("manipulator-state");
    b[HEADER_LEN] = 2;
    err("pipette-2", recrc(b), "BadEnum");
    let mut b = get("pipette-stop");
    b[HEADER_LEN + 1] = 3;
    err("pipette-mode-3", recrc(b), "BadEnum");
    let mut b = get("pipette-stop");
    b[HEADER_LEN + 8..HEADER_LEN + 16].copy_from_slice(&1.0f64.to_le_bytes());
    err("stop-with-target", recrc(b), "NonZeroReserved");
    let mut b = get("pipette-velocity");
    b[HEADER_LEN + 32..HEADER_LEN + 40].copy_from_slice(&(-0.0f64).to_le_bytes());
    err(
        "velocity-with-negative-zero-speed",
        recrc(b),
        "NonZeroReserved",
    );
    let mut b = get("reject-busy");
    b[HEADER_LEN] = 0;
    err("reject-code-0", recrc(b), "BadEnum");
    let mut b = get("bye");
    b[HEADER_LEN] = 3;
    err("bye-reason-3", recrc(b), "BadEnum");
    out
}

fn variant(e: &DecodeError) -> &'static str {
    match e {
        DecodeError::TooShort { .. } => "TooShort",
        DecodeError::BadMagic { .. } => "BadMagic",
        DecodeError::UnsupportedVersion { .. } => "UnsupportedVersion",
        DecodeError::UnknownKind { .. } => "UnknownKind",
        DecodeError::BadPayloadLength { .. } => "BadPayloadLength",
        DecodeError::BadFrameLength { .. } => "BadFrameLength",
        DecodeError::BadChecksum { .. } => "BadChecksum",
        DecodeError::NonFinite { .. } => "NonFinite",
        DecodeError::BadEnum { .. } => "BadEnum",
        DecodeError::NonZeroReserved { .. } => "NonZeroReserved",
    }
}

/// The fuzz target's property for one input.
fn replay(path: &Path, bytes: &[u8]) {
    if let Ok(frame) = decode_frame(bytes) {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(&frame, &mut buf).unwrap();
        assert_eq!(
            &buf[..n],
            bytes,
            "{}: decode → encode is not the identity",
            path.display()
        );
    }
}

#[test]
fn seed_corpus_files_are_the_defined_seeds_with_their_outcomes() {
    let dir = corpus_dir();
    let write = std::env::var_os("MICROASSIST_WRITE_SEED_CORPUS").is_some();
    if write {
        std::fs::create_dir_all(&dir).unwrap();
    }
    for (name, bytes, expected) in seeds() {
        let got = decode_frame(&bytes).map(|f| f.message.kind());
        assert_eq!(got.map_err(|e| variant(&e)), expected, "seed {name}");
        let path = dir.join(format!("seed-{name}"));
        if write {
            std::fs::write(&path, &bytes).unwrap();
        }
        let on_disk = std::fs::read(&path).unwrap_or_else(|e| {
            panic!(
                "{}: {e} (write the seeds with MICROASSIST_WRITE_SEED_CORPUS=1)",
                path.display()
            )
        });
        assert_eq!(
            on_disk,
            bytes,
            "{} differs from its definition",
            path.display()
        );
    }
}

#[test]
fn every_corpus_and_artifact_file_is_refused_or_round_trips() {
    let mut files = Vec::new();
    for dir in [corpus_dir(), artifacts_dir()] {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue; // no artifacts: the fuzzer never found a crash here
        };
        for e in entries {
            let p = e.unwrap().path();
            if p.is_file() {
                files.push(p);
            }
        }
    }
    files.sort();
    let seeds = seeds().len();
    assert!(
        files.len() >= seeds,
        "{} files under {}, expected at least the {seeds} seeds",
        files.len(),
        corpus_dir().display()
    );
    let mut accepted = 0;
    for p in &files {
        let bytes = std::fs::read(p).unwrap();
        replay(p, &bytes);
        accepted += usize::from(decode_frame(&bytes).is_ok());
    }
    // The seeds include one valid frame of every kind and every mode of PipetteCommand.
    assert!(accepted >= valid().len(), "{accepted} accepted");
}
