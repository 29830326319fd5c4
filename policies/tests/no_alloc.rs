//! 10⁵ steps of (b) and (c) (and of GMM-only and no assistance) allocate nothing, counted by
//! [`alloc_count`](microassist_policies::alloc_count) as the test's global allocator. Counts are
//! per thread, so the test harness's own allocations on other threads cannot leak in.

use microassist_policies::alloc_count::{CountingAlloc, allocations, is_counting};
use microassist_policies::{
    AssistParams, Controller, ControllerInput, GmmLstm, GmmLstmSafe, GmmOnly, LstmAbsolute,
    NoAssist, Vec3, synthetic_models,
};

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

/// A plausible 25 Hz trajectory: the pipette descends toward the cell top and strokes along y;
/// every 997th sample is NaN, to exercise the fault path too.
fn trajectory(k: usize) -> ControllerInput {
    let t = k as f64 / 25.0;
    let mut x = ControllerInput {
        t_s: t,
        cell_top_um: Vec3::new(0.0, 0.3 * (0.5 * t).sin(), 67.3),
        pipette_um: Vec3::new(-20.0, 35.0 * (0.8 * t).sin(), 67.3 + 40.0 * (0.1 * t).cos()),
        holding_um: Vec3::new(-140.0, 0.0, 0.0),
    };
    if k % 997 == 996 {
        x.pipette_um.x = f64::NAN;
    }
    x
}

const STEPS: usize = 100_000;

#[test]
fn controllers_do_not_allocate_per_step() {
    let m = synthetic_models(1);
    let p = AssistParams::default();
    let mut all: Vec<Box<dyn Controller>> = vec![
        Box::new(NoAssist::new()),
        Box::new(LstmAbsolute::new(m.lstm_absolute, p.clone()).unwrap()),
        Box::new(GmmLstm::new(m.gmm.clone(), m.lstm.clone(), p.clone()).unwrap()),
        Box::new(GmmOnly::new(m.gmm.clone(), p.clone()).unwrap()),
        Box::new(GmmLstmSafe::new(m.gmm, m.lstm, p).unwrap()),
    ];
    let inputs: Vec<ControllerInput> = (0..STEPS).map(trajectory).collect();
    for c in &mut all {
        c.reset(&inputs[0]);
        let before = allocations();
        let mut checksum = 0.0;
        let mut faults = 0u32;
        for x in &inputs {
            let o = c.step(x);
            checksum += o.force_n.x + c.ideal_points_um().len() as f64;
            faults += u32::from(!o.faults.is_empty());
        }
        let after = allocations();
        c.reset(&inputs[0]);
        assert_eq!(
            after - before,
            0,
            "{}: {} allocations",
            c.name(),
            after - before
        );
        assert!(checksum.is_finite());
        assert_eq!(faults as usize, STEPS / 997, "{}", c.name());
    }
    // The counter does count: an allocation on this thread is seen.
    assert!(is_counting(), "the counting allocator is not installed");
}
