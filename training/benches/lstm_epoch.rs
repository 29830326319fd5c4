//! The reference LSTM epoch (issue #5): 1470 steps, windows of 50 with stride 1 (1421 windows),
//! batch 64, Adam, L1, the 2 × 32 net through the fused LSTM op (one autodiff node per window,
//! own BPTT) on burn flex + autodiff. Prints ms per epoch; compare with PyTorch 2.15 on one thread
//! (~190 ms here), stock burn `Lstm` (~1.0 s) and the same net composed of burn's tensor ops
//! (also ~1.0 s, before the op).
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]
use criterion::{Criterion, criterion_group, criterion_main};
use microassist_training::features::Sequence;
use microassist_training::lstm::reference_epoch;

/// A deterministic 1470-step sequence shaped like the (c) model's data.
fn workload() -> Sequence {
    let n = 1470;
    let mut x = Vec::with_capacity(n);
    let mut y = Vec::with_capacity(n);
    for i in 0..n {
        let t = i as f32 / 25.0;
        let v = [
            0.3 * (0.7 * t).sin(),
            1.5 * (0.9 * t).cos(),
            0.2 * (0.45 * t).sin(),
        ];
        x.push([0.0, 0.02 * (0.9 * t).sin(), 0.0, v[0], v[1], v[2]]);
        y.push([v[0] * 1.01, v[1] * 0.99, v[2]]);
    }
    Sequence { x, y }
}

fn bench(c: &mut Criterion) {
    let seq = workload();
    let mut g = c.benchmark_group("lstm_reference_epoch");
    g.sample_size(10);
    g.bench_function("fused_2x32_1421x50_b64", |b| {
        b.iter_custom(|iters| {
            let mut total = std::time::Duration::ZERO;
            for _ in 0..iters {
                let (windows, ms) = reference_epoch(&seq, 2, 32, 50, 64, 1).unwrap();
                assert_eq!(windows, 1421);
                total += std::time::Duration::from_secs_f64(ms / 1e3);
            }
            total
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
