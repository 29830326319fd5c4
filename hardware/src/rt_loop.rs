//! The real-time loop: device periods at `timing.device_hz`, a control tick every
//! `device_hz / control_hz` periods, a deadline monitor, a watchdog, limits independent of the
//! controller, an e-stop, an orderly stop, the session log, and a shutdown that always zeroes
//! the force.
//!
//! One device period, in order:
//! 1. wait for the period's scheduled start (sleep; under SCHED_FIFO, spin the last
//!    `timing.spin_us`); record
//!    the wake-up lateness (jitter) and the gap since the previous period's start (a gap above
//!    `watchdog.max_loop_stall_ms` latches `loop_stall`);
//! 2. `rig.pump(now)` (receive / advance the world), read the stylus, check the e-stop;
//! 3. on a control tick: read tracker and manipulators, arm if asked, call the controller, map the
//!    stylus to a limited pipette target, write the log row;
//! 4. watchdog (freshness by arrival, judged at this period; sample age; link errors);
//! 5. force: tick target → clamp → hold/ramp between ticks → enable ramp → rate limit → clamp →
//!    device;
//! 6. deadline: if the period ended after the next period's start, count an *overrun* when it
//!    computed for longer than a period (its thread's CPU time: the code is too slow for
//!    `device_hz`) and a *late period* otherwise (it woke late, or was preempted by another
//!    thread or, on a virtual machine, the hypervisor); either way skip to the first period
//!    still ahead (no burst of late periods).
//!
//! Any fault latches, zeroes the force at once (no rate limit on the way to zero), stops both
//! pipettes, and disarms; only [`RtLoop::arm`] (or the stylus' arm button) clears it, and only if
//! the condition is gone.
//!
//! The limits hold whatever the controller returns: the clamp comes first, so neither the
//! interpolation between ticks nor the enable ramp ever sees more than the clamp, and the force
//! sent is bounded by `clamp × enable gain` and changes by at most the rate limit per period
//! (`tests/limits_prop.rs` checks both for arbitrary controller outputs).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use microassist_policies::equations::clamp_norm;
use microassist_policies::{Controller, ControllerInput};
use nalgebra::Vector3;

use crate::clock::Clock;
use crate::config::{ForceInterpolation, HardwareConfig};
use crate::device::{
    HapticCapabilities, ManipulatorCommand, ManipulatorSample, Rig, Stamp, StylusSample,
    TrackerSample,
};
use crate::error::HardwareError;
use crate::fault::{Fault, FaultSet};
use crate::protocol::BUTTON_ARM;
use crate::realtime::{self, RealtimeStatus};
use crate::session_log::{LogPhase, SessionLog};
use crate::stats::{DurationHistogram, LoopStats};

/// A software emergency stop, shareable with other threads (a UI button, a Ctrl-C handler).
/// Pressing it latches [`Fault::EmergencyStop`] within one device period; re-arming is refused
/// while it stays pressed.
#[derive(Clone, Debug, Default)]
pub struct EstopHandle(Arc<AtomicBool>);

impl EstopHandle {
    /// Press.
    pub fn press(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
    /// Release (the fault stays latched until a re-arm).
    pub fn release(&self) {
        self.0.store(false, Ordering::SeqCst);
    }
    /// Whether it is pressed.
    pub fn is_pressed(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
}

/// A stop request shareable with other threads and signal handlers ([`crate::signals`]):
/// [`RtLoop::run_for`] and [`RtLoop::run_ticks`] return within one device period once it is
/// set, and the caller shuts the loop down. Unlike the e-stop it is no fault: the run ends.
#[derive(Clone, Debug, Default)]
pub struct StopHandle(Arc<AtomicBool>);

impl StopHandle {
    /// Ask the loop to stop.
    pub fn stop(&self) {
        self.0.store(true, Ordering::SeqCst);
    }
    /// Whether a stop was asked.
    pub fn is_stopped(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }
    /// The flag itself, for signal handlers.
    pub(crate) fn flag(&self) -> Arc<AtomicBool> {
        self.0.clone()
    }
}

/// Freshness watch of one stream, by arrival time. Silence is judged only at the periods the
/// loop runs: a sample that arrived while the loop itself was late (queued in a socket, or
/// produced by an in-process backend at the next pump) is fresh when the loop looks, and the
/// loop's lateness is the deadline monitor's and `loop_stall`'s business, not the device's.
#[derive(Clone, Copy, Debug)]
struct Freshness {
    allowed_ns: u64,
    last_seq: Option<u64>,
    last_arrival_ns: Option<u64>,
    /// Largest silence seen at a period (now − newest arrival), ns: how much of `allowed_ns`
    /// the run used.
    max_silence_ns: u64,
}

impl Freshness {
    fn new(rate_hz: f64, periods: f64) -> Self {
        Self {
            allowed_ns: (periods / rate_hz * 1e9).round() as u64,
            last_seq: None,
            last_arrival_ns: None,
            max_silence_ns: 0,
        }
    }

    /// Records a sample; true if it is fresh (sequence number advanced).
    fn observe(&mut self, stamp: &Stamp) -> bool {
        if self.last_seq.is_some_and(|l| stamp.seq <= l) {
            return false;
        }
        self.last_seq = Some(stamp.seq);
        self.last_arrival_ns = Some(ns(stamp.arrival));
        true
    }

    fn violated(&self, now_ns: u64, start_ns: u64, startup_ns: u64) -> bool {
        match self.last_arrival_ns {
            Some(a) => now_ns.saturating_sub(a) > self.allowed_ns,
            None => now_ns.saturating_sub(start_ns) > startup_ns,
        }
    }

    fn record_silence(&mut self, now_ns: u64) {
        if let Some(a) = self.last_arrival_ns {
            self.max_silence_ns = self.max_silence_ns.max(now_ns.saturating_sub(a));
        }
    }
}

fn ns(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

fn finite3(v: &Vector3<f64>) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The loop. Build it with [`RtLoop::new`], drive it with [`RtLoop::run_ticks`],
/// [`RtLoop::run_for`] or [`RtLoop::step_period`], end it with [`RtLoop::shutdown`] (dropping it
/// also zeroes the force, best effort).
pub struct RtLoop<C: Clock, R: Rig> {
    cfg: HardwareConfig,
    clock: C,
    rig: R,
    controller: Box<dyn Controller>,
    log: Option<SessionLog>,
    estop: EstopHandle,
    stop: StopHandle,
    caps: HapticCapabilities,
    clamp_n: f64,

    period_ns: u64,
    tick_period_ns: u64,
    periods_per_tick: u64,
    spin: Duration,
    start_ns: Option<u64>,
    last_wake_ns: Option<u64>,
    max_stall_ns: u64,
    k: u64,
    next_tick_k: u64,
    last_output_ns: u64,

    armed_at_ns: Option<u64>,
    arm_requested: bool,
    auto_armed: bool,
    last_buttons: u32,
    faults: FaultSet,
    stopped: bool,

    w_device: Freshness,
    w_tracker: Freshness,
    w_injection: Freshness,
    w_holding: Freshness,
    max_age_ns: u64,
    startup_ns: u64,
    link_window_start_ns: u64,
    link_window_base: u64,

    stylus: Option<StylusSample>,
    injection: Option<ManipulatorSample>,
    holding: Option<ManipulatorSample>,
    cell: Option<TrackerSample>,

    force_prev: Vector3<f64>,
    force_tick: Vector3<f64>,
    force_tick_ns: u64,
    force_out: Vector3<f64>,

    anchor_stylus_mm: Vector3<f64>,
    cell_top0_um: Vector3<f64>,
    pipette_anchor_um: Vector3<f64>,
    pipette_cmd_um: Vector3<f64>,

    stats: LoopStats,
    jitter: DurationHistogram,
    work: DurationHistogram,
    log_failed: bool,
    closed: bool,
}

impl<C: Clock, R: Rig> RtLoop<C, R> {
    /// Validates `cfg` against the rig's capabilities and prepares every buffer the loop uses.
    pub fn new(
        cfg: &HardwareConfig,
        clock: C,
        mut rig: R,
        controller: Box<dyn Controller>,
        log: Option<SessionLog>,
    ) -> Result<Self, HardwareError> {
        cfg.validate()?;
        let caps = rig.haptic().capabilities();
        if !(caps.max_force_n.is_finite() && caps.max_force_n > 0.0) {
            return Err(HardwareError::Setup(format!(
                "haptic device reports max_force_n = {}, expected a finite value > 0",
                caps.max_force_n
            )));
        }
        let tracker_hz = rig.tracker().rate_hz();
        let inj_hz = rig.injection().capabilities().rate_hz;
        let hold_hz = rig.holding().capabilities().rate_hz;
        for (what, hz) in [
            ("haptic rate_hz", caps.rate_hz),
            ("tracker rate_hz", tracker_hz),
            ("injection manipulator rate_hz", inj_hz),
            ("holding manipulator rate_hz", hold_hz),
        ] {
            if !(hz.is_finite() && hz > 0.0) {
                return Err(HardwareError::Setup(format!(
                    "{what} = {hz}, expected a finite value > 0"
                )));
            }
        }
        let ceiling_n = cfg.limits.force_clamp_n.min(caps.max_force_n);
        if let Some(p) = controller.params()
            && p.f_max_n > ceiling_n
        {
            return Err(HardwareError::ForceAboveCeiling {
                f_max_n: p.f_max_n,
                ceiling_n,
            });
        }
        let w = &cfg.watchdog;
        let period_ns = (1e9 / cfg.timing.device_hz).round() as u64;
        let periods_per_tick = cfg.periods_per_tick();
        // The last guard clamps to the controller's own f_max where it reports one (eq. 6's
        // limit): interpolating and rate-limiting between two forces within f_max can round an
        // ulp past it.
        let clamp_n = controller
            .params()
            .map_or(ceiling_n, |p| p.f_max_n.min(ceiling_n));
        Ok(Self {
            clamp_n,
            caps,
            period_ns,
            tick_period_ns: period_ns * periods_per_tick,
            periods_per_tick,
            // No spin until SCHED_FIFO is granted (`enter_realtime`).
            spin: Duration::ZERO,
            start_ns: None,
            last_wake_ns: None,
            max_stall_ns: (w.max_loop_stall_ms * 1e6).round() as u64,
            k: 0,
            next_tick_k: 0,
            last_output_ns: 0,
            armed_at_ns: None,
            arm_requested: false,
            auto_armed: false,
            last_buttons: 0,
            faults: FaultSet::EMPTY,
            stopped: false,
            // The device stream is watched at the rate the device delivers, not the loop's rate.
            w_device: Freshness::new(caps.rate_hz, w.device_periods),
            w_tracker: Freshness::new(tracker_hz, w.tracker_periods),
            w_injection: Freshness::new(inj_hz, w.manipulator_periods),
            w_holding: Freshness::new(hold_hz, w.manipulator_periods),
            max_age_ns: (w.max_sample_age_ms * 1e6).round() as u64,
            startup_ns: (w.startup_timeout_ms * 1e6).round() as u64,
            link_window_start_ns: 0,
            link_window_base: 0,
            stylus: None,
            injection: None,
            holding: None,
            cell: None,
            force_prev: Vector3::zeros(),
            force_tick: Vector3::zeros(),
            force_tick_ns: 0,
            force_out: Vector3::zeros(),
            anchor_stylus_mm: Vector3::zeros(),
            cell_top0_um: Vector3::zeros(),
            pipette_anchor_um: Vector3::zeros(),
            pipette_cmd_um: Vector3::zeros(),
            stats: LoopStats::default(),
            jitter: DurationHistogram::default(),
            work: DurationHistogram::default(),
            log_failed: false,
            closed: false,
            cfg: cfg.clone(),
            clock,
            rig,
            controller,
            log,
            estop: EstopHandle::default(),
            stop: StopHandle::default(),
        })
    }

    /// The software e-stop of this loop.
    pub fn estop_handle(&self) -> EstopHandle {
        self.estop.clone()
    }

    /// Asks the operating system for the real-time treatment `realtime` of the config
    /// ([`realtime::enter`]) for the calling thread, which must be the one that runs the loop,
    /// and enables the spin tail of `timing.spin_us` if SCHED_FIFO was granted. At default
    /// priority the loop only sleeps: a spinning time-sharing thread uses up the scheduler's
    /// credit for sleepers and is then woken later and preempted more (`microassist run`
    /// measured p99 wake-up lateness 2.4 ms with a 200 µs spin against 0.3–0.5 ms without, on
    /// a loaded 2-core machine).
    pub fn enter_realtime(&mut self) -> RealtimeStatus {
        let st = realtime::enter(&self.cfg.realtime);
        self.spin = if st.realtime_granted {
            Duration::from_secs_f64(self.cfg.timing.spin_us * 1e-6)
        } else {
            Duration::ZERO
        };
        st
    }

    /// The stop request of this loop (Ctrl-C: [`crate::signals::stop_on_signals`]).
    pub fn stop_handle(&self) -> StopHandle {
        self.stop.clone()
    }

    /// Ask to (re-)arm at the next control tick: clears latched faults if their conditions are
    /// gone, resets the controller (t = 0), anchors the stylus mapping, and ramps the force in.
    pub fn arm(&mut self) {
        self.arm_requested = true;
    }

    /// Whether the assistance is armed (force enabled).
    pub fn is_armed(&self) -> bool {
        self.armed_at_ns.is_some()
    }

    /// Latched faults.
    pub fn faults(&self) -> FaultSet {
        self.faults
    }

    /// The last force sent to the device, N.
    pub fn last_force(&self) -> Vector3<f64> {
        self.force_out
    }

    /// The haptic device's capabilities as read at construction.
    pub fn haptic_capabilities(&self) -> HapticCapabilities {
        self.caps
    }

    /// The rig (for tests and backends).
    pub fn rig(&self) -> &R {
        &self.rig
    }

    /// The rig, mutably (fault injection in tests, operator scripts).
    pub fn rig_mut(&mut self) -> &mut R {
        &mut self.rig
    }

    /// The clock.
    pub fn clock(&self) -> &C {
        &self.clock
    }

    /// Statistics so far (quantiles computed now; allocates the fault-name list).
    pub fn stats(&self) -> LoopStats {
        let mut s = self.stats.clone();
        s.p50_jitter_us = self.jitter.quantile_us(0.5);
        s.p99_jitter_us = self.jitter.quantile_us(0.99);
        s.p999_jitter_us = self.jitter.quantile_us(0.999);
        s.max_jitter_us = self.jitter.max_us();
        s.p99_work_us = self.work.quantile_us(0.99);
        s.max_work_us = self.work.max_us();
        s.max_device_silence_us = self.w_device.max_silence_ns / 1_000;
        s.max_tracker_silence_us = self.w_tracker.max_silence_ns / 1_000;
        s.max_manipulator_silence_us = self
            .w_injection
            .max_silence_ns
            .max(self.w_holding.max_silence_ns)
            / 1_000;
        s.stopped = self.stop.is_stopped();
        s.active = self.faults;
        s.faults = s.seen.names();
        s
    }

    /// When the loop armed (loop clock), if it is armed.
    pub fn armed_since(&self) -> Option<Duration> {
        self.armed_at_ns.map(Duration::from_nanos)
    }

    /// Runs until `n` more control ticks have run, or a stop is asked.
    pub fn run_ticks(&mut self, n: u64) {
        let target = self.stats.ticks + n;
        while self.stats.ticks < target && !self.stop.is_stopped() {
            self.step_period();
        }
    }

    /// Runs for `d` of loop-clock time, or until a stop is asked.
    pub fn run_for(&mut self, d: Duration) {
        let end = ns(self.clock.now()).saturating_add(ns(d));
        while ns(self.clock.now()) < end && !self.stop.is_stopped() {
            self.step_period();
        }
    }

    fn sched_ns(&self, k: u64) -> u64 {
        self.start_ns.unwrap_or(0) + k * self.period_ns
    }

    /// Waits for the next scheduled period and runs it.
    pub fn step_period(&mut self) {
        if self.start_ns.is_none() {
            let now = ns(self.clock.now());
            self.start_ns = Some(now);
            self.link_window_start_ns = now;
            self.last_output_ns = now;
        }
        let sched = self.sched_ns(self.k);
        self.clock
            .wait_until(Duration::from_nanos(sched), self.spin);
        let wake = ns(self.clock.now());
        self.jitter.record(wake.saturating_sub(sched) / 1_000);
        let tick = self.k >= self.next_tick_k;
        let cpu0 = self.clock.thread_cpu_time();
        self.period(wake);
        self.stats.device_periods += 1;
        let end = ns(self.clock.now());
        let wall = end.saturating_sub(wake);
        // What the period computed: its CPU time where the clock measures it, else its wall
        // time (the virtual clock moves only by modelled work).
        let computed = match (cpu0, self.clock.thread_cpu_time()) {
            (Some(a), Some(b)) => ns(b.saturating_sub(a)),
            _ => wall,
        };
        self.work.record(wall / 1_000);
        self.stats.max_work_cpu_us = self.stats.max_work_cpu_us.max(computed / 1_000);
        if tick {
            self.stats.max_tick_work_us = self.stats.max_tick_work_us.max(wall / 1_000);
        }
        let next = self.sched_ns(self.k + 1);
        if end > next {
            // It computed for more than a period: the code is too slow for `device_hz`.
            // Otherwise it fit, but started late or was preempted: the scheduler's doing.
            if computed > self.period_ns {
                self.stats.overruns += 1;
            } else {
                self.stats.late_periods += 1;
            }
            // Skip every period whose start has passed; the next one runs on time.
            let start = self.start_ns.unwrap_or(0);
            let k_next = (end - start) / self.period_ns + 1;
            self.stats.skipped_periods += k_next - (self.k + 1);
            self.k = k_next;
        } else {
            self.k += 1;
        }
    }

    fn period(&mut self, now: u64) {
        let now_d = Duration::from_nanos(now);
        if let Some(prev) = self.last_wake_ns {
            let gap = now.saturating_sub(prev);
            self.stats.max_period_gap_us = self.stats.max_period_gap_us.max(gap / 1_000);
            if gap > self.max_stall_ns {
                self.latch(Fault::LoopStall, now);
            }
        }
        self.last_wake_ns = Some(now);
        if let Err(e) = self.rig.pump(now_d) {
            self.latch(e.into(), now);
        }
        if self.estop.is_pressed() {
            self.latch(Fault::EmergencyStop, now);
        }
        match self.rig.haptic().stylus(now_d) {
            Ok(Some(s)) => self.accept_stylus(s, now),
            Ok(None) => {}
            Err(e) => self.latch(e.into(), now),
        }
        // Every period, so the tick always uses the freshest sample that arrived.
        self.read_inputs(now);
        if self.k >= self.next_tick_k {
            let tick_index = self.k / self.periods_per_tick;
            self.stats.skipped_ticks += tick_index - self.next_tick_k / self.periods_per_tick;
            self.next_tick_k = (tick_index + 1) * self.periods_per_tick;
            self.tick(now);
        }
        self.watchdog(now);
        self.output_force(now);
    }

    fn accept_stylus(&mut self, s: StylusSample, now: u64) {
        let q = s.orientation.quaternion();
        if !finite3(&s.position_mm) || !q.coords.iter().all(|x| x.is_finite()) {
            self.latch(Fault::NonFiniteData, now);
            return;
        }
        if self.w_device.observe(&s.stamp) {
            if s.buttons & BUTTON_ARM != 0 && self.last_buttons & BUTTON_ARM == 0 {
                self.arm_requested = true;
            }
            self.last_buttons = s.buttons;
            self.stylus = Some(s);
        }
        if s.estop {
            self.latch(Fault::EmergencyStop, now);
        }
        if s.device_fault {
            self.latch(Fault::DeviceError, now);
        }
    }

    fn read_inputs(&mut self, now: u64) {
        let now_d = Duration::from_nanos(now);
        match self.rig.tracker().latest(now_d) {
            Ok(Some(t)) => {
                if !finite3(&t.cell_top_um) {
                    self.latch(Fault::NonFiniteData, now);
                } else if self.w_tracker.observe(&t.stamp) {
                    self.cell = Some(t);
                }
            }
            Ok(None) => {}
            Err(e) => self.latch(e.into(), now),
        }
        for injection in [true, false] {
            let r = if injection {
                self.rig.injection().position(now_d)
            } else {
                self.rig.holding().position(now_d)
            };
            match r {
                Ok(Some(m)) => {
                    if !finite3(&m.position_um) {
                        self.latch(Fault::NonFiniteData, now);
                        continue;
                    }
                    if m.fault {
                        self.latch(Fault::DeviceError, now);
                    }
                    let (w, slot) = if injection {
                        (&mut self.w_injection, &mut self.injection)
                    } else {
                        (&mut self.w_holding, &mut self.holding)
                    };
                    if w.observe(&m.stamp) {
                        *slot = Some(m);
                    }
                }
                Ok(None) => {}
                Err(e) => self.latch(e.into(), now),
            }
        }
    }

    fn tick(&mut self, now: u64) {
        // The age bound applies where samples are used: at the tick, before the controller.
        if self.stale(now) {
            self.latch(Fault::StaleSample, now);
        }
        let ready = self.stylus.is_some()
            && self.cell.is_some()
            && self.injection.is_some()
            && self.holding.is_some();
        let auto = self.cfg.timing.auto_arm && !self.auto_armed && ready && self.faults.is_empty();
        if self.arm_requested || auto {
            self.arm_requested = false;
            self.auto_armed = true;
            self.try_arm(now);
        }
        if let (Some(armed_at), Some(s), Some(c), Some(i), Some(h)) = (
            self.armed_at_ns,
            self.stylus,
            self.cell,
            self.injection,
            self.holding,
        ) {
            let input = ControllerInput {
                t_s: (now - armed_at) as f64 * 1e-9,
                cell_top_um: c.cell_top_um,
                pipette_um: i.position_um,
                holding_um: h.position_um,
            };
            let out = self.controller.step(&input);
            if !out.is_finite() {
                self.latch(Fault::ControllerNonFinite, now);
            } else if !out.faults.is_empty() {
                self.latch(Fault::ControllerFault, now);
            } else {
                self.force_prev = self.interpolated_force(now);
                // Clamped here, first: interpolation and the enable ramp only ever scale or mix
                // forces within the clamp, whatever the controller asked.
                self.force_tick = clamp_norm(out.force_n, self.clamp_n);
                self.force_tick_ns = now;
                self.command_pipette(&s, now);
            }
        }
        if let (Some(c), Some(i), Some(h)) = (self.cell, self.injection, self.holding) {
            self.write_log(now, &c, &i, &h);
        }
        self.stats.ticks += 1;
    }

    fn try_arm(&mut self, now: u64) {
        if self.estop.is_pressed() || self.stylus.is_some_and(|s| s.estop) {
            self.latch(Fault::EmergencyStop, now);
            return;
        }
        let (Some(s), Some(c), Some(i), Some(h)) =
            (self.stylus, self.cell, self.injection, self.holding)
        else {
            return; // nothing to arm on yet; faults stay latched
        };
        let mut pending = self.watchdog_violations(now);
        if self.stale(now) {
            pending.insert(Fault::StaleSample);
        }
        if !pending.is_empty() {
            for f in pending.iter() {
                self.latch(f, now);
            }
            return;
        }
        self.faults.clear();
        self.armed_at_ns = Some(now);
        self.stopped = false;
        self.anchor_stylus_mm = s.position_mm;
        self.pipette_anchor_um = i.position_um;
        self.pipette_cmd_um = i.position_um;
        self.cell_top0_um = c.cell_top_um;
        self.force_prev = Vector3::zeros();
        self.force_tick = Vector3::zeros();
        self.force_tick_ns = now;
        self.controller.reset(&ControllerInput {
            t_s: 0.0,
            cell_top_um: c.cell_top_um,
            pipette_um: i.position_um,
            holding_um: h.position_um,
        });
        self.stats.arms += 1;
    }

    fn command_pipette(&mut self, s: &StylusSample, now: u64) {
        let l = &self.cfg.limits;
        let desired = self.pipette_anchor_um
            + (s.position_mm - self.anchor_stylus_mm) * self.cfg.mapping.um_per_mm;
        let max_step = l.max_pipette_speed_um_s * self.tick_period_ns as f64 * 1e-9;
        let step = clamp_norm(desired - self.pipette_cmd_um, max_step);
        if (desired - self.pipette_cmd_um).norm() > max_step {
            self.stats.speed_limited_ticks += 1;
        }
        let mut target = self.pipette_cmd_um + step;
        let mut clamped = false;
        for a in 0..3 {
            let lo = self.cell_top0_um[a] - l.workspace_half_extent_um[a];
            let hi = self.cell_top0_um[a] + l.workspace_half_extent_um[a];
            if target[a] < lo || target[a] > hi {
                clamped = true;
                target[a] = target[a].clamp(lo, hi);
            }
        }
        if clamped {
            self.stats.workspace_clamps += 1;
        }
        self.pipette_cmd_um = target;
        let cmd = ManipulatorCommand::MoveTo {
            target_um: target,
            speed_um_s: l.max_pipette_speed_um_s,
        };
        if let Err(e) = self
            .rig
            .injection()
            .command(&cmd, Duration::from_nanos(now))
        {
            self.latch(e.into(), now);
        }
    }

    fn watchdog_violations(&self, now: u64) -> FaultSet {
        let start = self.start_ns.unwrap_or(now);
        let mut v = FaultSet::EMPTY;
        if self.w_device.violated(now, start, self.startup_ns) {
            v.insert(Fault::DeviceTimeout);
        }
        if self.w_tracker.violated(now, start, self.startup_ns) {
            v.insert(Fault::TrackerTimeout);
        }
        if self.w_injection.violated(now, start, self.startup_ns)
            || self.w_holding.violated(now, start, self.startup_ns)
        {
            v.insert(Fault::ManipulatorTimeout);
        }
        v
    }

    /// Whether any sample the tick uses is older (or, with a broken clock sync, newer) than
    /// `watchdog.max_sample_age_ms`.
    fn stale(&self, now: u64) -> bool {
        let old = |stamp: Option<Stamp>| {
            stamp.is_some_and(|st| {
                let cap = ns(st.captured_at);
                now.saturating_sub(cap) > self.max_age_ns
                    || cap.saturating_sub(now) > self.max_age_ns
            })
        };
        old(self.cell.map(|c| c.stamp))
            || old(self.stylus.map(|s| s.stamp))
            || old(self.injection.map(|m| m.stamp))
            || old(self.holding.map(|m| m.stamp))
    }

    fn watchdog(&mut self, now: u64) {
        let v = self.watchdog_violations(now);
        for f in v.iter() {
            self.latch(f, now);
        }
        for w in [
            &mut self.w_device,
            &mut self.w_tracker,
            &mut self.w_injection,
            &mut self.w_holding,
        ] {
            w.record_silence(now);
        }
        let link = self.rig.link();
        self.stats.set_link(link);
        if now.saturating_sub(self.link_window_start_ns) >= 1_000_000_000 {
            self.link_window_start_ns = now;
            self.link_window_base = link.total();
        }
        let in_window = link.total().saturating_sub(self.link_window_base);
        if in_window > u64::from(self.cfg.watchdog.max_link_errors_per_s) {
            self.latch(Fault::LinkDegraded, now);
        }
    }

    fn interpolated_force(&self, now: u64) -> Vector3<f64> {
        match self.cfg.timing.force_interpolation {
            ForceInterpolation::Hold => self.force_tick,
            ForceInterpolation::Ramp => {
                let a = (now.saturating_sub(self.force_tick_ns) as f64
                    / self.tick_period_ns as f64)
                    .clamp(0.0, 1.0);
                self.force_prev + (self.force_tick - self.force_prev) * a
            }
        }
    }

    fn output_force(&mut self, now: u64) {
        let enabled = self.armed_at_ns.is_some() && self.faults.is_empty();
        let mut f = Vector3::zeros();
        if let (true, Some(armed_at)) = (enabled, self.armed_at_ns) {
            let l = &self.cfg.limits;
            let gain = ((now - armed_at) as f64 * 1e-9 / l.enable_ramp_s).clamp(0.0, 1.0);
            let target = self.interpolated_force(now) * gain;
            let dt = (now.saturating_sub(self.last_output_ns)).min(self.tick_period_ns);
            let max_delta = l.force_rate_n_per_s * dt as f64 * 1e-9;
            f = clamp_norm(
                self.force_out + clamp_norm(target - self.force_out, max_delta),
                self.clamp_n,
            );
            if !finite3(&f) {
                f = Vector3::zeros();
                self.latch(Fault::ControllerNonFinite, now);
            }
        }
        let enabled = enabled && self.faults.is_empty();
        if !enabled {
            f = Vector3::zeros();
        }
        self.send_force(f, enabled, now);
    }

    fn send_force(&mut self, f: Vector3<f64>, enable: bool, now: u64) {
        self.force_out = f;
        self.last_output_ns = now;
        self.stats.max_force_n = self.stats.max_force_n.max(f.norm());
        if let Err(e) = self
            .rig
            .haptic()
            .command_force(&f, enable, Duration::from_nanos(now))
        {
            self.force_out = Vector3::zeros();
            let fault: Fault = e.into();
            if self.faults.insert(fault) {
                self.count_latch(fault);
            }
            self.armed_at_ns = None;
        }
    }

    fn count_latch(&mut self, f: Fault) {
        self.stats.fault_latches += 1;
        if f.is_watchdog() {
            self.stats.watchdog_trips += 1;
        }
        self.stats.seen.insert(f);
    }

    /// Latches `f`: zero force now, stop both pipettes, disarm.
    fn latch(&mut self, f: Fault, now: u64) {
        if self.faults.insert(f) {
            self.count_latch(f);
        }
        self.armed_at_ns = None;
        self.arm_requested = false;
        if self.force_out != Vector3::zeros() || !self.stopped {
            self.send_force(Vector3::zeros(), false, now);
        }
        if !self.stopped {
            self.stopped = true;
            let now_d = Duration::from_nanos(now);
            // Errors here are already faults of their own kind; the bridge's side zeroes and
            // stops on silence too (PROTOCOL.md), so a failed stop is not left unhandled.
            let _ = self.rig.injection().stop(now_d);
            let _ = self.rig.holding().stop(now_d);
        }
    }

    fn write_log(
        &mut self,
        now: u64,
        c: &TrackerSample,
        i: &ManipulatorSample,
        h: &ManipulatorSample,
    ) {
        if self.log_failed {
            return;
        }
        let phase = if !self.faults.is_empty() {
            LogPhase::Fault
        } else if self.armed_at_ns.is_some() {
            LogPhase::Armed
        } else {
            LogPhase::Disarmed
        };
        let t_s = now.saturating_sub(self.start_ns.unwrap_or(0)) as f64 * 1e-9;
        if let Some(log) = &mut self.log {
            if log
                .write_row(t_s, &c.cell_top_um, &i.position_um, &h.position_um, phase)
                .is_err()
            {
                // Logging never stops the loop: the data is lost, the hand is not at risk.
                self.log_failed = true;
            } else {
                self.stats.log_rows += 1;
            }
        }
    }

    fn close_inner(&mut self) -> Result<(), HardwareError> {
        if self.closed {
            return Ok(());
        }
        self.closed = true;
        let now = ns(self.clock.now());
        let now_d = Duration::from_nanos(now);
        self.armed_at_ns = None;
        self.force_out = Vector3::zeros();
        // Zero force first, whatever else fails.
        let zero = self
            .rig
            .haptic()
            .command_force(&Vector3::zeros(), false, now_d);
        let a = self.rig.injection().stop(now_d);
        let b = self.rig.holding().stop(now_d);
        let c = self.rig.close(now_d);
        zero.and(a).and(b).and(c)?;
        Ok(())
    }

    /// Clean shutdown: zero force, stop both pipettes, close the rig, finish the log. Returns the
    /// final statistics.
    pub fn shutdown(mut self) -> Result<LoopStats, HardwareError> {
        let r = self.close_inner();
        let stats = self.stats();
        if let Some(log) = self.log.take() {
            log.finish()?;
        }
        r?;
        Ok(stats)
    }
}

impl<C: Clock, R: Rig> Drop for RtLoop<C, R> {
    fn drop(&mut self) {
        // Best effort on every path out (early return, panic unwinding): zero the force.
        let _ = self.close_inner();
    }
}
