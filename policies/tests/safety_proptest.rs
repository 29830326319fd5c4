//! Whatever the inputs — NaN, ±inf, subnormals, 1e30, f64::MAX — every controller's output is
//! finite, `‖F‖ ≤ f_max`, and α ∈ [0.2, 1].

#![allow(clippy::unwrap_used)] // test helpers outside #[test] fns build known-good models

use microassist_policies::{
    AssistParams, Controller, ControllerInput, Faults, GmmLstm, GmmLstmSafe, GmmOnly, LstmAbsolute,
    NoAssist, Vec3, synthetic_models,
};
use proptest::prelude::*;

fn coord() -> impl Strategy<Value = f64> {
    prop_oneof![
        // Plausible workspace coordinates dominate, so the LSTMs and bands are exercised…
        6 => -400.0..400.0f64,
        // …and every kind of hostile value appears often.
        1 => proptest::num::f64::ANY,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e30),
        1 => Just(-1e30),
        1 => Just(f64::MAX),
        1 => Just(5e-324),
        1 => Just(-f64::MIN_POSITIVE / 4.0),
    ]
}

fn vec3() -> impl Strategy<Value = Vec3> {
    (coord(), coord(), coord()).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

fn input() -> impl Strategy<Value = ControllerInput> {
    (vec3(), vec3(), vec3()).prop_map(|(cell_top_um, pipette_um, holding_um)| ControllerInput {
        t_s: 0.0,
        cell_top_um,
        pipette_um,
        holding_um,
    })
}

/// Mostly a finite start (so the controllers run), sometimes a hostile one.
fn first_input() -> impl Strategy<Value = ControllerInput> {
    prop_oneof![
        4 => (-200.0..200.0f64, -200.0..200.0f64, -200.0..200.0f64).prop_map(|(x, y, z)| {
            ControllerInput {
                t_s: 0.0,
                cell_top_um: Vec3::new(0.0, 0.0, 67.0),
                pipette_um: Vec3::new(x, y, z),
                holding_um: Vec3::new(-140.0, 0.0, 0.0),
            }
        }),
        1 => input(),
    ]
}

fn controllers(p: &AssistParams) -> Vec<Box<dyn Controller>> {
    let m = synthetic_models(9);
    vec![
        Box::new(NoAssist::new()),
        Box::new(LstmAbsolute::new(m.lstm_absolute, p.clone()).unwrap()),
        Box::new(GmmLstm::new(m.gmm.clone(), m.lstm.clone(), p.clone()).unwrap()),
        Box::new(GmmOnly::new(m.gmm.clone(), p.clone()).unwrap()),
        Box::new(GmmLstmSafe::new(m.gmm, m.lstm, p.clone()).unwrap()),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn force_is_finite_and_bounded(first in first_input(), seq in prop::collection::vec(input(), 1..24)) {
        let p = AssistParams::default();
        for mut c in controllers(&p) {
            c.reset(&first);
            for x in std::iter::once(&first).chain(&seq) {
                let o = c.step(x);
                let f = o.force_n;
                prop_assert!(f.iter().all(|v| v.is_finite()), "{}: F = {f:?} for {x:?}", c.name());
                prop_assert!(f.norm() <= p.f_max_n, "{}: ‖F‖ = {} for {x:?}", c.name(), f.norm());
                prop_assert!(o.is_finite(), "{}: non-finite output {o:?}", c.name());
                if let Some(a) = o.alpha {
                    prop_assert!((0.2..=1.0).contains(&a), "{}: α = {a}", c.name());
                }
                if !x.is_finite() {
                    prop_assert!(o.faults.contains(Faults::NON_FINITE_INPUT));
                    prop_assert_eq!(f, Vec3::zeros());
                }
                if !o.faults.is_empty() {
                    prop_assert_eq!(f, Vec3::zeros());
                    prop_assert_eq!(o.assistance_um, Vec3::zeros());
                }
                if let Some(k) = o.nearest {
                    prop_assert!(k < c.ideal_points_um().len());
                }
            }
        }
    }

    #[test]
    fn force_law_alone_is_bounded(a in vec3(), f_max in 1e-6..1e3f64, d3 in 1e-6..1e3f64) {
        let p = AssistParams { f_max_n: f_max, d3_um: d3, ..AssistParams::default() };
        let f = microassist_policies::equations::force(&a, &p);
        prop_assert!(f.iter().all(|v| v.is_finite()));
        prop_assert!(f.norm() <= f_max, "‖F‖ = {} > {f_max}", f.norm());
    }

    #[test]
    fn alpha_is_in_range(d in coord()) {
        let a = microassist_policies::equations::alpha(d.abs(), &AssistParams::default());
        prop_assert!(d.is_nan() || (0.2..=1.0).contains(&a));
    }
}
