//! The training pipeline on demonstrations synthesised by the TEST FIXTURE in `common/` (not the
//! envs expert; `tests/expert.rs` runs the same checks on the expert's demonstrations): the LSTM
//! beats the naive baselines, stops when the operator stops, the GMM means lie on the
//! demonstrated path, the deploy kernel reproduces training's forward pass, the same seed trains
//! bit-identical model files, and the fused LSTM op matches burn's autodiff.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]
mod common;

use std::sync::OnceLock;

use microassist_policies::{LstmKernel, LstmKind, ModelSet};
use microassist_training::features::sequence;
use microassist_training::lstm::{LstmConfig, burn_rollout, composed_rollout};
use microassist_training::pipeline::{TrainConfig, TrainingReport, split, train_models};

fn config(seed: u64) -> TrainConfig {
    TrainConfig {
        seed,
        lstm: LstmConfig {
            max_epochs: 60,
            patience: 15,
            ..LstmConfig::default()
        },
        measure_reference_epoch: false,
        ..TrainConfig::default()
    }
}

fn trained() -> &'static (
    Vec<microassist_training::dataset::Demonstration>,
    ModelSet,
    TrainingReport,
) {
    static T: OnceLock<(
        Vec<microassist_training::dataset::Demonstration>,
        ModelSet,
        TrainingReport,
    )> = OnceLock::new();
    T.get_or_init(|| {
        let demos = common::fixture_set(8, 160, 5);
        let (m, r) = train_models(&demos, &config(5), &mut |_| {}).unwrap();
        (demos, m, r)
    })
}

#[test]
fn lstm_beats_naive_baselines_and_deploy_rollout_matches_validation() {
    let (_, _, r) = trained();
    let mean = |v: &[f64; 3]| v.iter().sum::<f64>() / 3.0;
    let lstm = mean(&r.lstm.val_mae_um);
    assert!(lstm < mean(&r.baselines.zero_step_mae_um), "{r:#?}");
    assert!(lstm < mean(&r.baselines.constant_velocity_mae_um), "{r:#?}");
    let deploy = mean(&r.lstm.deploy_rollout_mae_um);
    assert!(
        (deploy - lstm).abs() <= 0.2 * lstm,
        "deploy {deploy} vs validation {lstm}"
    );
    // Roughly 30 % of the samples held out, whole demonstrations.
    let share =
        r.demos.validation_steps as f64 / (r.demos.validation_steps + r.demos.train_steps) as f64;
    assert!((0.15..0.45).contains(&share), "{share}");
}

#[test]
fn zero_motion_in_gives_near_zero_step_out() {
    let (_, m, _) = trained();
    let mut k = LstmKernel::new(&m.lstm);
    k.reset();
    let mut worst = 0.0f32;
    for _ in 0..100 {
        let out = k.step(&[0.0; 6]);
        worst = worst.max(out.iter().map(|v| v * v).sum::<f32>().sqrt());
    }
    assert!(worst <= 0.5, "‖ΔP‖ = {worst} µm with the operator stopped");
}

#[test]
fn gmm_means_lie_on_the_demonstrated_trajectory() {
    let (demos, m, r) = trained();
    assert_eq!(m.gmm.means_um.len(), 10);
    assert!(r.gmm.mean_log_likelihood.is_finite());
    for mean in &m.gmm.means_um {
        let nearest = demos
            .iter()
            .flat_map(|d| {
                let c0 = d.samples[0].cell_top_um;
                d.samples.iter().map(move |s| s.pipette_um - c0)
            })
            .map(|p| {
                ((p.x - mean[0]).powi(2) + (p.y - mean[1]).powi(2) + (p.z - mean[2]).powi(2)).sqrt()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest <= 15.0,
            "mean {mean:?} is {nearest} µm from every sample"
        );
    }
}

#[test]
fn deploy_kernel_reproduces_burn_forward_step_by_step() {
    let (demos, m, r) = trained();
    let name = &r.demos.validation[0];
    let demo = demos.iter().find(|d| &d.name == name).unwrap();
    for (model, kind) in [
        (&m.lstm, LstmKind::Delta),
        (&m.lstm_absolute, LstmKind::Absolute),
    ] {
        let seq = sequence(demo, kind);
        // training's forward pass (the fused op) and burn's own composed ops
        for (what, burn) in [
            ("fused op", burn_rollout(model, &seq).unwrap()),
            ("composed burn ops", composed_rollout(model, &seq).unwrap()),
        ] {
            let mut k = LstmKernel::new(model);
            k.reset();
            let mut worst = 0.0f32;
            for (x, b) in seq.x.iter().zip(&burn) {
                let out = k.step(x);
                for j in 0..3 {
                    worst = worst.max((out[j] - b[j]).abs());
                }
            }
            assert!(
                worst <= 1e-4,
                "{kind:?}: kernel and {what} differ by {worst} µm"
            );
        }
    }
}

#[test]
fn same_seed_gives_bit_identical_model_files_and_corrupt_files_are_refused() {
    let demos = common::fixture_set(4, 120, 9);
    let mut cfg = config(3);
    cfg.lstm.max_epochs = 4;
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let mut bytes = Vec::new();
    for run in 0..2 {
        let (m, _) = train_models(&demos, &cfg, &mut |_| {}).unwrap();
        let d = dir.join(format!("run{run}"));
        m.save(&d).unwrap();
        bytes.push(
            ["gmm.json", "lstm.json", "lstm_absolute.json"]
                .map(|f| std::fs::read(d.join(f)).unwrap()),
        );
    }
    assert_eq!(bytes[0], bytes[1]);
    // A flipped digit in a weight is caught by the checksum.
    let p = dir.join("run0").join("lstm.json");
    let text = std::fs::read_to_string(&p).unwrap();
    let i = text.find("\"w_hh\"").unwrap() + 12;
    let mut b = text.into_bytes();
    b[i] = if b[i] == b'1' { b'2' } else { b'1' };
    std::fs::write(&p, b).unwrap();
    let e = ModelSet::load(&dir.join("run0")).unwrap_err().to_string();
    assert!(e.contains("lstm.json"), "{e}");
}

#[test]
fn split_holds_out_whole_demonstrations() {
    let demos = common::fixture_set(10, 100, 1);
    let (train, val) = split(&demos, 0.3, 4).unwrap();
    assert_eq!(val.len(), 3);
    assert_eq!(train.len() + val.len(), 10);
    assert!(train.iter().all(|i| !val.contains(i)));
    assert!(split(&demos[..1], 0.3, 4).is_err());
}

/// `forward_fed` with no step fed back is the plain forward pass; with every step fed back from
/// step 1 on, each step's pipette input is the previous output mapped back into input units.
#[test]
fn forward_fed_matches_forward_without_feedback_and_feeds_outputs_back() {
    use burn::tensor::{Device, Tensor, TensorData};
    use microassist_training::lstm::{Feedback, LstmNet};
    let device = Device::flex();
    let net = LstmNet::new(2, 8, 3, &device);
    let (t, b) = (5, 2);
    let xs: Vec<f32> = (0..t * b * 6)
        .map(|k| ((k * 37 % 11) as f32 - 5.0) / 5.0)
        .collect();
    let x = || Tensor::<3>::from_data(TensorData::new(xs.clone(), [t, b, 6]), &device);
    let norm = |m: f32, s: f32| microassist_policies::Norm {
        mean: vec![m; 6],
        std: vec![s; 6],
    };
    let (inorm, onorm) = (norm(0.5, 2.0), norm(-0.25, 4.0));
    let fb = Feedback::new(&inorm, &onorm, &device);
    let prev = || Tensor::<2>::zeros([b, 3], &device);
    let vec = |y: Tensor<3>| y.into_data().as_slice::<f32>().unwrap().to_vec();
    let (plain, _) = net.forward(x(), net.zero_state(b, &device));
    let (fed, _, _) = net.forward_fed(
        x(),
        &vec![0.0; t * b],
        &fb,
        net.zero_state(b, &device),
        prev(),
    );
    let (plain, fed) = (vec(plain), vec(fed));
    for (a, c) in plain.iter().zip(&fed) {
        assert!((a - c).abs() < 1e-6, "{a} vs {c}");
    }
    // All steps but the first fed back: rebuild the inputs by hand from the outputs, run plainly.
    let mut own = vec![1.0; t * b];
    own[..b].fill(0.0);
    let (y, _, _) = net.forward_fed(x(), &own, &fb, net.zero_state(b, &device), prev());
    let y = vec(y);
    let mut manual = xs.clone();
    for k in 1..t {
        for lane in 0..b {
            for j in 0..3 {
                let out = y[((k - 1) * b + lane) * 3 + j];
                let phys = out * onorm.std[j] + onorm.mean[j];
                manual[(k * b + lane) * 6 + 3 + j] = (phys - inorm.mean[3 + j]) / inorm.std[3 + j];
            }
        }
    }
    let (again, _) = net.forward(
        Tensor::<3>::from_data(TensorData::new(manual, [t, b, 6]), &device),
        net.zero_state(b, &device),
    );
    for (a, c) in vec(again).iter().zip(&y) {
        assert!((a - c).abs() < 1e-5, "{a} vs {c}");
    }
    assert_ne!(y, fed, "feeding back changed nothing");
}

/// The fused op (training's forward pass, with its hand-written BPTT) against burn's autodiff
/// through the composed ops: the same outputs, the same final state and the same gradient of every
/// parameter, with a carried-in state, a carried-in previous output and a mix of fed-back steps
/// (including the window's first step, fed from the carried output).
fn fused_matches_composed(
    (layers, hidden, t, b): (usize, usize, usize, usize),
    fed: bool,
    device: burn::tensor::Device,
) {
    use burn::tensor::{Tensor, TensorData};
    use microassist_training::lstm::{Carry, FeedMap, LstmNet};
    let net = LstmNet::new(layers, hidden, 11, &device);
    let xs = wave(t * b * 6, 37, 13);
    let (inorm, onorm) = (norm(0.5, 2.0), norm(-0.25, 4.0));
    let mut own = vec![0.0f32; t * b];
    for (k, o) in own.iter_mut().enumerate() {
        *o = f32::from(u8::from(fed && k % 3 != 1));
    }
    let carry0 = Carry {
        h: wave(layers * b * hidden, 7, 5),
        c: wave(layers * b * hidden, 11, 9),
        prev: wave(b * 3, 5, 7),
    };
    let weights = wave(t * b * 3, 29, 17);
    let w = || Tensor::<3>::from_data(TensorData::new(weights.clone(), [t, b, 3]), &device);

    // fused
    let mut carry = carry0.clone();
    let fused = net
        .forward_window(&xs, (t, b), &own, FeedMap::new(&inorm, &onorm), &mut carry)
        .unwrap();
    let fused_y = values(fused.clone());
    let g_fused = (fused * w()).sum().backward();

    // composed, from the same carried-in state and previous output
    let composed = ComposedWindow::run(&net, &xs, (t, b), &own, (&inorm, &onorm), &carry0, &device);
    let g_composed = (composed.y.clone() * w()).sum().backward();

    close(&fused_y, &values(composed.y), 1e-5, "outputs");
    let lane_block = |v: &[f32], l: usize| v[l * b * hidden..(l + 1) * b * hidden].to_vec();
    for (l, (h, c)) in composed.end.into_iter().enumerate() {
        close(&lane_block(&carry.h, l), &values(h), 1e-5, "final h");
        close(&lane_block(&carry.c, l), &values(c), 1e-5, "final c");
    }
    close(&carry.prev, &values(composed.last), 1e-5, "last output");
    gradients_match(&net, &g_fused, &g_composed);

    // the fed-back path carries gradient: without it the first layer's gradient differs
    if fed && t > 1 {
        let mut carry = carry0.clone();
        let plain = net
            .forward_window(&xs, (t, b), &[], FeedMap::new(&inorm, &onorm), &mut carry)
            .unwrap();
        let g_plain = (plain * w()).sum().backward();
        let w_ih = || net.layers[0].w_ih.val();
        let (a, c) = (grad(&g_plain, w_ih()), grad(&g_fused, w_ih()));
        assert!(
            a.iter().zip(&c).any(|(x, y)| (x - y).abs() > 1e-3),
            "feedback had no effect"
        );
    }
}

/// `n` values in [−½, ½) cycling with stride `a` modulo `m`: deterministic, varied test data.
fn wave(n: usize, a: usize, m: usize) -> Vec<f32> {
    (0..n)
        .map(|k| ((k * a % m) as f32 - m as f32 / 2.0) / m as f32)
        .collect()
}

/// A norm with the same mean and std on all six features.
fn norm(mean: f32, std: f32) -> microassist_policies::Norm {
    microassist_policies::Norm {
        mean: vec![mean; 6],
        std: vec![std; 6],
    }
}

/// A tensor's values.
fn values<const D: usize>(t: burn::tensor::Tensor<D>) -> Vec<f32> {
    t.into_data().as_slice::<f32>().unwrap().to_vec()
}

/// The gradient of `p` in `g`.
fn grad<const D: usize>(g: &burn::tensor::Gradients, p: burn::tensor::Tensor<D>) -> Vec<f32> {
    values(p.grad(g).unwrap())
}

/// `a` (fused) within `tol` of `c` (composed), relative to the largest |c|.
fn close(a: &[f32], c: &[f32], tol: f32, what: &str) {
    assert_eq!(a.len(), c.len(), "{what}");
    let scale = c.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-3);
    for (k, (x, y)) in a.iter().zip(c).enumerate() {
        assert!(
            (x - y).abs() <= tol * scale,
            "{what}[{k}]: fused {x} vs composed {y}"
        );
    }
}

/// One window through burn's composed ops (`LstmNet::forward_fed`) from a carried state.
struct ComposedWindow {
    /// Outputs `[t, b, 3]`.
    y: burn::tensor::Tensor<3>,
    /// Final `(h, c)` per layer.
    end: Vec<(burn::tensor::Tensor<2>, burn::tensor::Tensor<2>)>,
    /// The last output.
    last: burn::tensor::Tensor<2>,
}

impl ComposedWindow {
    fn run(
        net: &microassist_training::lstm::LstmNet,
        xs: &[f32],
        (t, b): (usize, usize),
        own: &[f32],
        (inorm, onorm): (&microassist_policies::Norm, &microassist_policies::Norm),
        carry: &microassist_training::lstm::Carry,
        device: &burn::tensor::Device,
    ) -> Self {
        use burn::tensor::{Tensor, TensorData};
        use microassist_training::lstm::Feedback;
        let hidden = net.hidden();
        let block = |v: &[f32], l: usize| {
            let lanes = v[l * b * hidden..(l + 1) * b * hidden].to_vec();
            Tensor::<2>::from_data(TensorData::new(lanes, [b, hidden]), device)
        };
        let state = (0..net.layers.len())
            .map(|l| (block(&carry.h, l), block(&carry.c, l)))
            .collect();
        let prev = Tensor::<2>::from_data(TensorData::new(carry.prev.clone(), [b, 3]), device);
        let x = Tensor::<3>::from_data(TensorData::new(xs.to_vec(), [t, b, 6]), device);
        let fb = Feedback::new(inorm, onorm, device);
        let (y, end, last) = net.forward_fed(x, own, &fb, state, prev);
        Self { y, end, last }
    }
}

/// Every parameter's gradient (each layer's `w_ih`, `w_hh`, bias, the head's `w`, `b`) agrees
/// between the fused op's backward pass and burn's autodiff.
fn gradients_match(
    net: &microassist_training::lstm::LstmNet,
    g_fused: &burn::tensor::Gradients,
    g_composed: &burn::tensor::Gradients,
) {
    fn agree<const D: usize>(
        what: &str,
        (fused, composed): (&burn::tensor::Gradients, &burn::tensor::Gradients),
        p: burn::tensor::Tensor<D>,
    ) {
        close(&grad(fused, p.clone()), &grad(composed, p), 1e-4, what);
    }
    let gs = (g_fused, g_composed);
    for (l, layer) in net.layers.iter().enumerate() {
        agree(&format!("layer {l} dw_ih"), gs, layer.w_ih.val());
        agree(&format!("layer {l} dw_hh"), gs, layer.w_hh.val());
        agree(&format!("layer {l} dbias"), gs, layer.bias.val());
    }
    agree("dhead_w", gs, net.head_w.val());
    agree("dhead_b", gs, net.head_b.val());
}

#[test]
fn fused_op_matches_burn_autodiff_through_the_composed_ops() {
    use burn::tensor::Device;
    let ad = || Device::flex().autodiff();
    // (layers, hidden, steps, lanes), steps fed back or not
    fused_matches_composed((2, 8, 7, 3), true, ad());
    fused_matches_composed((1, 5, 4, 1), true, ad());
    fused_matches_composed((3, 6, 3, 2), false, ad());
    fused_matches_composed((2, 17, 1, 2), true, ad());
    // burn's gradient checkpointing does not change the op (it keeps its own tape)
    let balanced = Device::flex().autodiff().gradient_checkpointing();
    fused_matches_composed((2, 8, 5, 2), true, balanced);
}

/// The fused op refuses what it cannot run, naming it: wrong parameter count, window or state
/// sizes, feedback marks other than 0 and 1, and shapes whose sizes overflow.
#[test]
fn fused_op_refuses_bad_shapes_and_marks() {
    use burn::tensor::Device;
    use microassist_training::lstm::{Carry, FeedMap, LstmNet};
    let net = LstmNet::new(1, 3, 1, &Device::flex());
    let feed = FeedMap {
        scale: [1.0; 3],
        offset: [0.0; 3],
    };
    let err = |x: &[f32], dims: (usize, usize), own: &[f32], carry: &mut Carry| {
        net.forward_window(x, dims, own, feed, carry)
            .unwrap_err()
            .to_string()
    };
    let mut ok = Carry::zero(1, 2, 3);
    assert!(
        net.forward_window(&[0.0; 24], (2, 2), &[0.0, 1.0, 1.0, 0.0], feed, &mut ok)
            .is_ok()
    );
    assert!(err(&[0.0; 23], (2, 2), &[], &mut Carry::zero(1, 2, 3)).contains("window of 23"));
    assert!(
        err(&[0.0; 24], (2, 2), &[0.5; 4], &mut Carry::zero(1, 2, 3)).contains("mark 0 is 0.5")
    );
    assert!(
        err(
            &[0.0; 24],
            (2, 2),
            &[f32::NAN; 4],
            &mut Carry::zero(1, 2, 3)
        )
        .contains("NaN")
    );
    assert!(err(&[0.0; 24], (2, 2), &[], &mut Carry::zero(1, 3, 3)).contains("carried state"));
    // a lane count whose buffer sizes wrap around usize is refused before anything is sized
    let huge = usize::MAX / 3 + 1;
    let mut tiny = Carry {
        h: vec![0.0],
        c: vec![0.0],
        prev: vec![0.0],
    };
    assert!(err(&[0.0; 2], (1, huge), &[], &mut tiny).contains("too large"));
    let other = LstmNet::new(2, 3, 1, &Device::flex());
    let e = other
        .forward_window(&[0.0; 24], (2, 2), &[], feed, &mut Carry::zero(1, 2, 3))
        .unwrap_err()
        .to_string();
    assert!(e.contains("carried state"), "{e}");
}

#[test]
fn feedback_training_is_seeded_and_its_setting_validated() {
    let demos = common::fixture_set(4, 80, 9);
    let cfg = TrainConfig {
        lstm: LstmConfig {
            max_epochs: 3,
            feedback: 0.5,
            ..LstmConfig::default()
        },
        ..config(9)
    };
    let a = train_models(&demos, &cfg, &mut |_| {}).unwrap().0;
    let b = train_models(&demos, &cfg, &mut |_| {}).unwrap().0;
    assert_eq!(a.lstm, b.lstm);
    let teacher = TrainConfig {
        lstm: LstmConfig {
            feedback: 0.0,
            ..cfg.lstm.clone()
        },
        ..cfg.clone()
    };
    let c = train_models(&demos, &teacher, &mut |_| {}).unwrap().0;
    assert_ne!(a.lstm, c.lstm, "feedback had no effect on training");
    for bad in [-0.1, 1.5, f64::NAN] {
        let cfg = LstmConfig {
            feedback: bad,
            ..LstmConfig::default()
        };
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("lstm.feedback"), "{e}");
    }
}

/// The GMM's data length: the first `cap` samples in recording order (the paper's 2000), all of
/// them without a cap or with a larger one.
#[test]
fn the_gmm_is_fitted_on_the_first_samples_up_to_its_data_length() {
    use microassist_training::gmm::{gmm_points, relative_positions};
    let demos = common::fixture_set(3, 40, 2);
    let all = relative_positions(&demos);
    assert_eq!(all.nrows(), 120);
    let capped = gmm_points(&demos, Some(50));
    assert_eq!(capped.nrows(), 50);
    assert_eq!(capped, all.slice(ndarray::s![..50, ..]));
    assert_eq!(gmm_points(&demos, Some(500)), all);
    assert_eq!(gmm_points(&demos, None), all);
}
