//! A mock bridge server on loopback (127.0.0.1 only) for tests and dry runs: it speaks the
//! protocol of PROTOCOL.md the way a real bridge must — handshake, streams at the advertised
//! rates, its own force watchdog, zero force and stop on Bye — over kinematic devices, and it
//! injects faults on request (drops, duplicates, reordering, stale or silent tracker, NaN, bad
//! checksum, e-stop, Bye, vanishing).
//!
//! It runs on its own thread and may allocate; the client side is what the loop's allocation
//! budget is about.

use std::net::{SocketAddr, UdpSocket};
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::device::{ManipulatorCommand, PHANTOM_PREMIUM_1_5_HALF_WORKSPACE_MM};
use crate::protocol::{
    self, Bye, ByeReason, ForceCommand, Frame, HapticState, Hello, MAX_FRAME_LEN, ManipulatorInfo,
    ManipulatorState, Message, PROTOCOL_VERSION, Pipette, PipetteCommand, Reject, RejectCode,
    TrackerState, Welcome,
};

/// The mock manipulators' top speed, µm/s (the Welcome announces it and a MoveTo is held to
/// it): 1 mm/s, a motorised micromanipulator's usual range.
const MAX_SPEED_UM_S: f64 = 1000.0;

/// Fault injection switches; set through [`MockBridge::faults`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MockFaults {
    /// Drop the next this-many HapticState packets (a burst of loss).
    pub drop_haptic_burst: u32,
    /// Drop every n-th HapticState packet (sustained loss); 0 = off.
    pub drop_haptic_every: u32,
    /// Send every HapticState packet twice.
    pub duplicate_haptic: bool,
    /// Swap each pair of HapticState packets (reordering).
    pub reorder_haptic: bool,
    /// Stuck bridge: keep resending the last HapticState (same sequence number).
    pub repeat_last_haptic: bool,
    /// Tracker samples are this much older than their send time, µs.
    pub tracker_age_us: u64,
    /// Stop sending tracker samples.
    pub tracker_silent: bool,
    /// Put a NaN into the stylus position.
    pub nan_stylus: bool,
    /// Corrupt one byte of the next HapticState after its CRC was computed.
    pub corrupt_next_haptic: bool,
    /// The device's e-stop button.
    pub estop: bool,
    /// Send Bye(Shutdown) once, then stop streaming.
    pub send_bye: bool,
    /// Vanish: close the socket without a word (process crash, cable pulled).
    pub vanish: bool,
}

/// What the mock saw from the client.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MockObserved {
    /// Last force command (N) as received, and its enable flag.
    pub last_force_n: [f64; 3],
    /// Enable flag of the last force command.
    pub last_enable: bool,
    /// Force the mock's device actually outputs (zero when disabled or after its watchdog).
    pub output_force_n: [f64; 3],
    /// Force commands received.
    pub force_commands: u64,
    /// Largest force norm received, N.
    pub max_force_n: f64,
    /// Manipulator commands received.
    pub manipulator_commands: u64,
    /// Stop commands received.
    pub stops: u64,
    /// Times the mock's own force watchdog zeroed the output.
    pub bridge_watchdog_trips: u64,
    /// A Bye from the client arrived.
    pub client_bye: bool,
    /// Injection pipette position, µm.
    pub injection_um: [f64; 3],
}

/// Rates and devices of the mock.
#[derive(Clone, Debug)]
pub struct MockConfig {
    /// HapticState rate, Hz.
    pub haptic_hz: f64,
    /// TrackerState rate, Hz.
    pub tracker_hz: f64,
    /// ManipulatorState rate, Hz.
    pub manipulator_hz: f64,
    /// Largest device force, N.
    pub max_force_n: f64,
    /// Stylus stroke amplitude along y, mm (sinusoid of period 2 s).
    pub stroke_mm: f64,
    /// Cell top, µm.
    pub cell_top_um: [f64; 3],
    /// Injection pipette start, µm.
    pub injection_um: [f64; 3],
    /// Holding pipette, µm.
    pub holding_um: [f64; 3],
    /// The mock's force watchdog: zero output if no ForceCommand for this long, ms.
    pub force_timeout_ms: f64,
    /// Answer every Hello with Reject(Busy), as a bridge serving another client would.
    pub reject: bool,
}

impl Default for MockConfig {
    fn default() -> Self {
        Self {
            haptic_hz: 1000.0,
            tracker_hz: 25.0,
            manipulator_hz: 50.0,
            max_force_n: 1.4,
            stroke_mm: 10.0,
            cell_top_um: [0.0, 0.0, 67.295],
            injection_um: [40.0, 0.0, 217.295],
            holding_um: [-140.0, 0.0, 0.0],
            force_timeout_ms: 50.0,
            reject: false,
        }
    }
}

#[derive(Debug, Default)]
struct Shared {
    faults: MockFaults,
    observed: MockObserved,
}

/// A running mock bridge. Dropping it stops the thread.
#[derive(Debug)]
pub struct MockBridge {
    addr: SocketAddr,
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

fn lock(m: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    // A panic on the mock thread must not hide its last observations from the test.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

impl MockBridge {
    /// Binds 127.0.0.1 on an ephemeral port and starts serving.
    pub fn spawn(cfg: MockConfig) -> std::io::Result<Self> {
        let sock = UdpSocket::bind("127.0.0.1:0")?;
        sock.set_read_timeout(Some(Duration::from_micros(200)))?;
        let addr = sock.local_addr()?;
        let shared = Arc::new(Mutex::new(Shared::default()));
        let stop = Arc::new(AtomicBool::new(false));
        let (s2, st2) = (shared.clone(), stop.clone());
        let thread = std::thread::Builder::new()
            .name("mock-bridge".into())
            .spawn(move || serve(sock, cfg, s2, st2))?;
        Ok(Self {
            addr,
            shared,
            stop,
            thread: Some(thread),
        })
    }

    /// The address to put in `bridge.address`.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Changes the fault switches.
    pub fn faults(&self, f: impl FnOnce(&mut MockFaults)) {
        f(&mut lock(&self.shared).faults);
    }

    /// What the mock has seen so far.
    pub fn observed(&self) -> MockObserved {
        lock(&self.shared).observed.clone()
    }
}

impl Drop for MockBridge {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The injection pipette's motion: straight to its target at no more than its speed.
struct Kin {
    pos: [f64; 3],
    target: [f64; 3],
    speed: f64,
}

impl Kin {
    fn step(&mut self, dt: f64) {
        let d: [f64; 3] = std::array::from_fn(|i| self.target[i] - self.pos[i]);
        let n = d.iter().map(|x| x * x).sum::<f64>().sqrt();
        let max = self.speed * dt;
        let s = if n > max && n > 0.0 { max / n } else { 1.0 };
        for (p, di) in self.pos.iter_mut().zip(&d) {
            *p += di * s;
        }
    }
}

/// When a stream's next sample is due, s since the mock's epoch.
#[derive(Default)]
struct Schedule {
    next_s: f64,
}

impl Schedule {
    fn is_due(&self, t: f64) -> bool {
        t >= self.next_s
    }

    /// Whether a sample is due at `t`; if so, the next one is due a period later (or a period
    /// from `t` after a stall: no bursts to catch up).
    fn take(&mut self, t: f64, rate_hz: f64) -> bool {
        if !self.is_due(t) {
            return false;
        }
        self.next_s += 1.0 / rate_hz;
        if self.next_s < t {
            self.next_s = t + 1.0 / rate_hz;
        }
        true
    }
}

/// Returns the stream's sequence number and advances it (wrapping).
fn next_seq(seq: &mut u32) -> u32 {
    let s = *seq;
    *seq = s.wrapping_add(1);
    s
}

/// The HapticState stream, with what its faults need: the packet held back for reordering and
/// the last one sent, which a stuck bridge resends.
#[derive(Default)]
struct HapticStream {
    seq: u32,
    schedule: Schedule,
    /// Packets due so far (sent, dropped or repeated), for `drop_haptic_every`.
    count: u64,
    held: Option<Vec<u8>>,
    last: Option<Vec<u8>>,
}

/// The serving thread's state: the session, where each stream stands and the injection
/// pipette. [`serve`] runs its steps once per pass.
struct Server {
    sock: UdpSocket,
    cfg: MockConfig,
    shared: Arc<Mutex<Shared>>,
    epoch: Instant,
    out: [u8; MAX_FRAME_LEN],
    /// The address the session's Hello came from; `None` between sessions.
    client: Option<SocketAddr>,
    /// The streams run; a Bye (either way) stops them until the next Welcome.
    streaming: bool,
    /// When the last ForceCommand (or the session's Hello) arrived, s since `epoch`.
    last_force_at: f64,
    /// When the injection pipette was last stepped, s since `epoch`.
    last_step: f64,
    injection: Kin,
    haptic: HapticStream,
    tracker: Schedule,
    tracker_seq: u32,
    manipulators: Schedule,
    /// Per pipette: injection, holding.
    manipulator_seq: [u32; 2],
}

fn serve(sock: UdpSocket, cfg: MockConfig, shared: Arc<Mutex<Shared>>, stop: Arc<AtomicBool>) {
    let mut server = Server::new(sock, cfg, shared);
    while !stop.load(Ordering::SeqCst) {
        // Whatever is there (the read timeout paces this loop at ≤ 200 µs).
        server.receive();
        let Some(to) = server.client else { continue };
        let t = server.seconds();
        server.step_injection(t);
        let faults = server.exchange(t);
        if faults.vanish {
            return; // drops the socket: the client's sends get ICMP port unreachable
        }
        if faults.send_bye {
            server.send_bye(to);
        }
        if server.streaming {
            server.send_due(t, to, &faults);
        }
    }
}

impl Server {
    fn new(sock: UdpSocket, cfg: MockConfig, shared: Arc<Mutex<Shared>>) -> Self {
        let injection = Kin {
            pos: cfg.injection_um,
            target: cfg.injection_um,
            speed: 0.0,
        };
        Self {
            sock,
            cfg,
            shared,
            epoch: Instant::now(),
            out: [0u8; MAX_FRAME_LEN],
            client: None,
            streaming: true,
            last_force_at: 0.0,
            last_step: 0.0,
            injection,
            haptic: HapticStream::default(),
            tracker: Schedule::default(),
            tracker_seq: 0,
            manipulators: Schedule::default(),
            manipulator_seq: [0; 2],
        }
    }

    /// Time since the epoch, s.
    fn seconds(&self) -> f64 {
        self.epoch.elapsed().as_secs_f64()
    }

    /// Time since the epoch, µs (the frames' timestamps).
    fn micros(&self) -> u64 {
        u64::try_from(self.epoch.elapsed().as_micros()).unwrap_or(u64::MAX)
    }

    /// Encodes a frame into the send buffer and sends it; a failure loses this one datagram.
    fn send(&mut self, seq: u32, timestamp_us: u64, message: Message, to: SocketAddr) {
        let frame = Frame {
            seq,
            timestamp_us,
            message,
        };
        if let Ok(n) = protocol::encode_frame(&frame, &mut self.out) {
            let _ = self.sock.send_to(&self.out[..n], to);
        }
    }

    /// Takes in one datagram, if one arrives within the read timeout. Undecodable datagrams
    /// and commands from anyone but the client are ignored.
    fn receive(&mut self) {
        let mut buf = [0u8; MAX_FRAME_LEN + 1];
        let Ok((n, from)) = self.sock.recv_from(&mut buf) else {
            return;
        };
        let Ok(frame) = protocol::decode_frame(&buf[..n]) else {
            return;
        };
        let from_client = self.client == Some(from);
        match frame.message {
            Message::Hello(h) => self.on_hello(&h, frame.timestamp_us, from),
            Message::ForceCommand(fc) if from_client => self.on_force_command(&fc),
            Message::PipetteCommand(pc) if from_client => self.on_pipette_command(&pc),
            Message::Bye(_) if from_client => self.on_bye(),
            _ => {}
        }
    }

    fn on_hello(&mut self, hello: &Hello, echo_timestamp_us: u64, from: SocketAddr) {
        let now_us = self.micros();
        // One client per session (PROTOCOL.md): a Hello from another address while a session
        // is live is refused as busy; a resend from the client's own address gets the Welcome
        // again.
        let busy = self.cfg.reject || self.client.is_some_and(|c| c != from);
        let version_ok =
            hello.min_version <= PROTOCOL_VERSION && PROTOCOL_VERSION <= hello.max_version;
        let reply = if version_ok && !busy {
            self.client = Some(from);
            self.streaming = true;
            Message::Welcome(welcome(&self.cfg, echo_timestamp_us))
        } else {
            Message::Reject(Reject {
                code: if busy {
                    RejectCode::Busy
                } else {
                    RejectCode::Version
                },
                min_version: PROTOCOL_VERSION,
                max_version: PROTOCOL_VERSION,
            })
        };
        self.send(0, now_us, reply, from);
        if self.client == Some(from) {
            self.last_force_at = self.seconds();
        }
    }

    fn on_force_command(&mut self, fc: &ForceCommand) {
        let mut s = lock(&self.shared);
        let o = &mut s.observed;
        o.last_force_n = fc.force_n;
        o.last_enable = fc.flags & protocol::FORCE_ENABLE != 0;
        o.output_force_n = if o.last_enable { fc.force_n } else { [0.0; 3] };
        o.force_commands += 1;
        let norm = fc.force_n.iter().map(|x| x * x).sum::<f64>().sqrt();
        o.max_force_n = o.max_force_n.max(norm);
        self.last_force_at = self.seconds();
    }

    /// Only the injection pipette moves; the holding pipette stays where the config puts it.
    fn on_pipette_command(&mut self, pc: &PipetteCommand) {
        let mut s = lock(&self.shared);
        s.observed.manipulator_commands += 1;
        let injection = pc.pipette == Pipette::Injection;
        match pc.command {
            ManipulatorCommand::MoveTo {
                target_um,
                speed_um_s,
            } if injection => {
                self.injection.target = target_um.into();
                self.injection.speed = speed_um_s.min(MAX_SPEED_UM_S);
            }
            ManipulatorCommand::Stop => {
                s.observed.stops += 1;
                if injection {
                    self.injection.target = self.injection.pos;
                }
            }
            _ => {}
        }
    }

    fn on_bye(&mut self) {
        let mut s = lock(&self.shared);
        s.observed.client_bye = true;
        s.observed.output_force_n = [0.0; 3];
        self.injection.target = self.injection.pos;
        self.streaming = false;
        // The session is over: the next Hello, from any address, may open one.
        self.client = None;
    }

    fn step_injection(&mut self, t: f64) {
        self.injection.step(t - self.last_step);
        self.last_step = t;
    }

    /// Runs the bridge's own force watchdog and publishes the pipette's position to
    /// [`MockObserved`]; returns the fault switches for this pass and consumes the one-shot ones
    /// (a corrupt packet, one packet of a drop burst when one is due, the Bye).
    fn exchange(&mut self, t: f64) -> MockFaults {
        let mut s = lock(&self.shared);
        // The bridge's own watchdog (PROTOCOL.md: required of every bridge).
        if t - self.last_force_at > self.cfg.force_timeout_ms * 1e-3
            && s.observed.output_force_n != [0.0; 3]
        {
            s.observed.output_force_n = [0.0; 3];
            s.observed.bridge_watchdog_trips += 1;
        }
        s.observed.injection_um = self.injection.pos;
        let f = s.faults.clone();
        s.faults.corrupt_next_haptic = false;
        if s.faults.drop_haptic_burst > 0 && self.haptic.schedule.is_due(t) {
            s.faults.drop_haptic_burst -= 1;
        }
        if f.send_bye {
            s.faults.send_bye = false;
        }
        f
    }

    fn send_bye(&mut self, to: SocketAddr) {
        let bye = Message::Bye(Bye {
            reason: ByeReason::Shutdown,
        });
        let now_us = self.micros();
        self.send(0, now_us, bye, to);
        self.streaming = false;
    }

    /// Sends the samples due at `t`: stylus, tracker, both manipulators.
    fn send_due(&mut self, t: f64, to: SocketAddr, faults: &MockFaults) {
        if self.haptic.schedule.take(t, self.cfg.haptic_hz)
            && self.send_haptic(t, to, faults).is_break()
        {
            return; // the other streams go out on the next pass, ≤ 200 µs later
        }
        if !faults.tracker_silent && self.tracker.take(t, self.cfg.tracker_hz) {
            self.send_tracker(to, faults);
        }
        if self.manipulators.take(t, self.cfg.manipulator_hz) {
            self.send_manipulators(to);
        }
    }

    /// Sends one HapticState with the faults applied (repeat, NaN, e-stop, corruption, drops,
    /// reordering, duplicates). Breaks when no new packet was made: a stuck bridge's resend,
    /// or a frame that did not encode.
    fn send_haptic(&mut self, t: f64, to: SocketAddr, faults: &MockFaults) -> ControlFlow<()> {
        self.haptic.count += 1;
        if faults.repeat_last_haptic {
            if let Some(p) = &self.haptic.last {
                let _ = self.sock.send_to(p, to);
            }
            return ControlFlow::Break(());
        }
        let frame = Frame {
            seq: next_seq(&mut self.haptic.seq),
            timestamp_us: self.micros(),
            message: Message::HapticState(stylus(&self.cfg, t, faults)),
        };
        let Ok(n) = protocol::encode_frame(&frame, &mut self.out) else {
            return ControlFlow::Break(());
        };
        if faults.corrupt_next_haptic {
            self.out[30] ^= 0x5a;
        }
        let pkt = self.out[..n].to_vec();
        let dropped = faults.drop_haptic_burst > 0
            || (faults.drop_haptic_every > 0
                && self
                    .haptic
                    .count
                    .is_multiple_of(u64::from(faults.drop_haptic_every)));
        if !dropped {
            self.deliver_haptic(&pkt, to, faults);
        }
        self.haptic.last = Some(pkt);
        ControlFlow::Continue(())
    }

    /// Sends a HapticState packet that was not dropped: held back and swapped with the next one
    /// (reordering), or sent after any held one, twice if duplicating.
    fn deliver_haptic(&mut self, pkt: &[u8], to: SocketAddr, faults: &MockFaults) {
        if faults.reorder_haptic {
            match self.haptic.held.take() {
                None => self.haptic.held = Some(pkt.to_vec()),
                Some(prev) => {
                    let _ = self.sock.send_to(pkt, to);
                    let _ = self.sock.send_to(&prev, to);
                }
            }
        } else {
            if let Some(prev) = self.haptic.held.take() {
                let _ = self.sock.send_to(&prev, to);
            }
            let _ = self.sock.send_to(pkt, to);
            if faults.duplicate_haptic {
                let _ = self.sock.send_to(pkt, to);
            }
        }
    }

    fn send_tracker(&mut self, to: SocketAddr, faults: &MockFaults) {
        let now_us = self.micros();
        // One camera frame of latency, plus the injected extra age.
        let frame_us = (1e6 / self.cfg.tracker_hz) as u64;
        let tracker = Message::TrackerState(TrackerState {
            captured_us: now_us.saturating_sub(frame_us + faults.tracker_age_us),
            cell_top_um: self.cfg.cell_top_um,
        });
        let seq = next_seq(&mut self.tracker_seq);
        self.send(seq, now_us, tracker, to);
    }

    fn send_manipulators(&mut self, to: SocketAddr) {
        let pipettes = [
            (Pipette::Injection, self.injection.pos),
            (Pipette::Holding, self.cfg.holding_um),
        ];
        for (i, (pipette, position_um)) in pipettes.into_iter().enumerate() {
            let seq = next_seq(&mut self.manipulator_seq[i]);
            let state = Message::ManipulatorState(ManipulatorState {
                pipette,
                flags: 0,
                position_um,
            });
            let now_us = self.micros();
            self.send(seq, now_us, state, to);
        }
    }
}

/// The mock's Welcome: its rates and force, a Phantom Premium 1.5's workspace, and two
/// 3-axis manipulators of ±5 mm travel at up to 1 mm/s.
fn welcome(cfg: &MockConfig, echo_timestamp_us: u64) -> Welcome {
    let info = |speed| ManipulatorInfo {
        axes: 3,
        max_speed_um_s: speed,
        travel_min_um: [-5000.0; 3],
        travel_max_um: [5000.0; 3],
    };
    Welcome {
        version: PROTOCOL_VERSION,
        max_force_n: cfg.max_force_n,
        workspace_min_mm: PHANTOM_PREMIUM_1_5_HALF_WORKSPACE_MM.map(|h| -h),
        workspace_max_mm: PHANTOM_PREMIUM_1_5_HALF_WORKSPACE_MM,
        haptic_rate_hz: cfg.haptic_hz,
        tracker_rate_hz: cfg.tracker_hz,
        manipulator_rate_hz: cfg.manipulator_hz,
        injection: info(MAX_SPEED_UM_S),
        holding: info(MAX_SPEED_UM_S),
        echo_timestamp_us,
    }
}

/// The stylus at `t`: a stroke along y (period 2 s), with the NaN and e-stop faults.
fn stylus(cfg: &MockConfig, t: f64, faults: &MockFaults) -> HapticState {
    let y = cfg.stroke_mm * (std::f64::consts::PI * t).sin();
    let mut position_mm = [0.0, y, 0.0];
    if faults.nan_stylus {
        position_mm[0] = f64::NAN;
    }
    HapticState {
        position_mm,
        orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        buttons: 0,
        status: if faults.estop {
            protocol::STATUS_ESTOP
        } else {
            0
        },
    }
}
