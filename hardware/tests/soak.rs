//! A soak of 10⁵ control ticks (40 × 10⁵ device periods, 66 min of loop time) on a
//! virtual clock: 0 overruns, 0 allocations inside the loop, the force never above the clamp.
//!
//! The allocation count uses policies' counting global allocator, which counts per thread: the
//! count is taken on the thread that runs the loop and only around the loop (setup, the
//! controller's construction and the statistics report may allocate). Virtual time moves only
//! at sleeps, so "0 overruns" here means the schedule never slips by construction of the loop
//! (no period is started late by the loop's own bookkeeping); real-time overruns and jitter are
//! what `microassist run` reports on a real clock.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test code: a panic is the failure report

mod common;

use microassist_hardware::kinematic::{KinematicRig, StylusScript};
use microassist_hardware::{RtLoop, VirtualClock};
use microassist_policies::alloc_count::{CountingAlloc, allocations, is_counting};
use microassist_policies::{AssistParams, Vec3};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

#[test]
fn soak_100k_ticks_no_overrun_no_allocation_force_within_clamp() {
    let mut cfg = common::fast_config();
    // The rig's ceiling at 0.6 N and the controller's f_max at it (the loop refuses an f_max
    // above the ceiling): saturated forces sit at the clamp, which is what the test checks.
    cfg.limits.force_clamp_n = 0.6;
    let script = StylusScript::Strokes {
        centre_mm: Vec3::zeros(),
        amplitude_mm: 10.0,
        period_s: 2.0,
    };
    let rig = KinematicRig::new(script, cfg.timing.device_hz);
    let dir = tempfile::tempdir().unwrap();
    let log = microassist_hardware::session_log::SessionLog::create(
        &dir.path().join("soak.csv"),
        &cfg.session,
        cfg.timing.control_hz,
        "soak test",
    )
    .unwrap();
    let mut l = RtLoop::new(
        &cfg,
        VirtualClock::new(),
        rig,
        common::controller_c_with(AssistParams {
            f_max_n: 0.6,
            ..AssistParams::default()
        }),
        Some(log),
    )
    .unwrap();
    // Warm-up outside the count: the first tick arms and fills every Option.
    l.run_ticks(10);
    let wall = std::time::Instant::now();
    let allocs_before = allocations();
    let mut max_force = 0.0f64;
    let mut nonzero = 0u64;
    for _ in 0..100_000 {
        l.run_ticks(1);
        let f = l.rig().haptic.max_force_seen_n;
        max_force = max_force.max(f);
        if l.rig().haptic.last_force_n.norm() > 0.0 {
            nonzero += 1;
        }
    }
    let allocs = allocations() - allocs_before;
    let elapsed = wall.elapsed();
    let s = l.stats();
    println!(
        "soak: ticks {} device periods {} overruns {} allocations {} max force {:.6} N \
         (clamp {} N), ticks with force {} , faults {:?}, wall {:.2} s ({:.2} µs/tick)",
        s.ticks,
        s.device_periods,
        s.overruns,
        allocs,
        max_force,
        cfg.limits.force_clamp_n,
        nonzero,
        s.faults,
        elapsed.as_secs_f64(),
        elapsed.as_secs_f64() * 1e6 / 100_000.0
    );
    assert_eq!(s.ticks, 100_010);
    assert_eq!(s.overruns, 0);
    assert_eq!(allocs, 0, "allocations inside the loop");
    assert!(max_force <= cfg.limits.force_clamp_n, "{max_force}");
    assert!(
        max_force > cfg.limits.force_clamp_n - 1e-9,
        "the clamp was reached: {max_force}"
    );
    assert!(s.faults.is_empty(), "{:?}", s.faults);
    // The soak must exercise the force path, not a disarmed loop.
    assert!(nonzero > 50_000, "{nonzero}");
    assert_eq!(s.log_rows, 100_010);
    // The counter does count: an allocation on this thread is seen.
    assert!(is_counting(), "the counting allocator is not installed");
}
