//! TEST FIXTURE, not the expert: demonstrations synthesised in test code so the training crate can
//! be tested before (and independently of) the envs expert operator. Each one is a sequence of
//! minimum-jerk belly strokes along ±y at the cell top with pauses between them, a small z
//! settling and a cell top that rolls slightly with each stroke, sampled at 25 Hz.
#![allow(dead_code, missing_docs, clippy::unwrap_used)]

use microassist_policies::schema::{
    DemoSample, DemoSidecar, SAMPLE_RATE_HZ, SCHEMA_VERSION, Units,
};
use microassist_training::dataset::Demonstration;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

pub fn fixture_demo(index: usize, samples: usize, seed: u64) -> Demonstration {
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(1000).wrapping_add(index as u64));
    let top = Vector3::new(0.0, 0.0, 67.295);
    let stroke_s = rng.random_range(0.9..1.3);
    let pause_s = rng.random_range(0.3..0.6);
    let amp = rng.random_range(30.0..45.0);
    let z0 = rng.random_range(-20.0..20.0);
    let mut out = Vec::with_capacity(samples);
    for k in 0..samples {
        let t = k as f64 / SAMPLE_RATE_HZ;
        let cycle = stroke_s + pause_s;
        let n = (t / cycle).floor();
        let phase = t - n * cycle;
        let dir = if (n as i64) % 2 == 0 { 1.0 } else { -1.0 };
        let base = if (n as i64) % 2 == 0 {
            -amp / 2.0
        } else {
            amp / 2.0
        };
        let y = base + dir * amp * min_jerk(phase / stroke_s);
        let z = z0 * (-t / 0.8).exp() - 2.0;
        let tremor = Vector3::new(
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
            rng.random_range(-0.05..0.05),
        );
        let cell = top + Vector3::new(0.0, 0.02 * y, 0.0);
        out.push(DemoSample {
            t_s: t,
            cell_top_um: cell,
            pipette_um: top + Vector3::new(30.0, y, z) + tremor,
            holding_um: Vector3::new(-120.0, 0.0, 0.0),
            phase: None,
            contact: None,
            polar_body_angle_rad: None,
        });
    }
    Demonstration {
        name: format!("fixture_{index:03}"),
        sidecar: DemoSidecar {
            schema_version: SCHEMA_VERSION,
            rate_hz: SAMPLE_RATE_HZ,
            units: Units::default(),
            cell_diameter_um: 134.59,
            operator: "test-fixture".into(),
            device: "haptic".into(),
            seed: Some(seed),
            provenance: "training/tests/common: synthetic fixture, not the expert".into(),
        },
        samples: out,
    }
}

pub fn fixture_set(demos: usize, samples: usize, seed: u64) -> Vec<Demonstration> {
    (0..demos).map(|i| fixture_demo(i, samples, seed)).collect()
}
