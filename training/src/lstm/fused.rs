//! The fused LSTM op: the whole net (every layer and the head) over one window as a single node
//! of burn's autodiff graph, with a hand-written backward pass (BPTT).
//!
//! Composed of burn's own tensor ops, one window of the 2 × 32 net is about 1 500 graph nodes
//! (per step and layer: two matmuls, a sigmoid, a tanh, three narrows, the cell update), and
//! their bookkeeping, not the arithmetic, is what an epoch spends its time on (the `composed`
//! variant of `benches/lstm_epoch.rs` measures it). Here the forward pass runs on plain `f32`
//! buffers — one matrix product per layer and step for the input and one for the recurrence
//! (matrixmultiply's sgemm), the gate activations in place — and records what the backward pass
//! needs (gate activations, cell states, hidden states, the inputs as fed). The backward pass walks
//! the window in reverse, step by step through the head and the layers, and then forms every weight
//! gradient of a layer as one product over all steps (`dW_ih = Σ_t dG_tᵀ x_t`,
//! `dW_hh = Σ_t dG_tᵀ h_{t−1}`).
//!
//! The op takes the parameters as one flat tensor (the concatenation, in module order, of each
//! layer's `w_ih`, `w_hh`, `bias`, then the head's `w`, `b`; burn's `cat` routes the gradient back
//! to each parameter) and the window's inputs as data. It covers both training modes of
//! [`super::LstmNet`]: teacher forcing and scheduled sampling, where some steps' pipette inputs are
//! the net's own previous outputs and the gradient flows through them within the window, exactly
//! as [`super::LstmNet::forward_fed`] composes it. The activations are the deploy kernel's
//! ([`microassist_policies::sigmoid`], [`microassist_policies::tanh`]), so training's forward pass
//! and deployment differ only in the order of their sums (and sgemm's fused multiply-adds, on
//! CPUs that have them). The backward pass uses the exact functions' derivatives at the
//! approximated values (`σ(1 − σ)`, `1 − tanh²`), which differ from the approximation's own
//! derivative by ~1e-6. Tests check the forward pass and every gradient against burn's autodiff
//! through the composed ops, for 1–3 layers, one and several lanes, with and without feedback.

use std::cell::RefCell;
use std::sync::Arc;

use burn::backend::autodiff::checkpoint::base::Checkpointer;
use burn::backend::autodiff::checkpoint::strategy::{
    BalancedCheckpointing, CheckpointStrategy, NoCheckpointing,
};
use burn::backend::autodiff::grads::Gradients;
use burn::backend::autodiff::ops::{Backward, Ops, OpsKind};
use burn::backend::flex::FlexTensor;
use burn::backend::{Autodiff, DispatchKindConversion, Flex, GradientCheckpointingStrategy};
use burn::tensor::DispatchTensor;
use burn::tensor::{Tensor, TensorData};
use microassist_policies::{Isa, sigmoid, tanh};

use crate::error::{Result, TrainingError};

use super::{INPUT, OUTPUT};

/// Shape of the net and of one window.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims {
    /// Stacked layers.
    pub layers: usize,
    /// Hidden units per layer.
    pub hidden: usize,
    /// Steps in the window.
    pub steps: usize,
    /// Lanes (batch).
    pub lanes: usize,
}

impl Dims {
    fn input_of(&self, layer: usize) -> usize {
        if layer == 0 { INPUT } else { self.hidden }
    }

    /// Offsets of `(w_ih, w_hh, bias)` of each layer and of the head's `(w, b)` in the flat
    /// parameter vector, and its length.
    fn offsets(&self) -> (Vec<[usize; 3]>, [usize; 2], usize) {
        let g4 = 4 * self.hidden;
        let mut at = 0;
        let mut layers = Vec::with_capacity(self.layers);
        for l in 0..self.layers {
            let w_ih = at;
            let w_hh = w_ih + g4 * self.input_of(l);
            let bias = w_hh + g4 * self.hidden;
            at = bias + g4;
            layers.push([w_ih, w_hh, bias]);
        }
        let head = [at, at + OUTPUT * self.hidden];
        (layers, head, head[1] + OUTPUT)
    }

    /// Length of the flat parameter vector.
    pub fn params(&self) -> usize {
        self.offsets().2
    }
}

/// The map from an output (normalised) to the pipette half of the next input (normalised):
/// `x[3 + j] = y[j] · scale[j] + offset[j]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FeedMap {
    /// `output_std / input_std` per axis.
    pub scale: [f32; OUTPUT],
    /// `(output_mean − input_mean) / input_std` per axis.
    pub offset: [f32; OUTPUT],
}

/// The recurrent state carried from one window into the next (no gradient flows across).
#[derive(Clone, Debug, PartialEq)]
pub struct Carry {
    /// Hidden state `[layers, lanes, hidden]`.
    pub h: Vec<f32>,
    /// Cell state `[layers, lanes, hidden]`.
    pub c: Vec<f32>,
    /// The last output `[lanes, 3]` (normalised), fed back at the next window's first step.
    pub prev: Vec<f32>,
}

impl Carry {
    /// Zero state (the state at the start of assistance).
    pub fn zero(layers: usize, lanes: usize, hidden: usize) -> Self {
        Self {
            h: vec![0.0; layers * lanes * hidden],
            c: vec![0.0; layers * lanes * hidden],
            prev: vec![0.0; lanes * OUTPUT],
        }
    }
}

thread_local! {
    /// Buffers of finished tapes, reused by the next window: a window's tape is ~9 MB (2 × 32,
    /// 64 lanes × 50 steps), and allocating and zeroing fresh ones for every window was a
    /// noticeable share of an epoch (`benches/lstm_epoch.rs`).
    static POOL: RefCell<Vec<Vec<f32>>> = const { RefCell::new(Vec::new()) };
}

/// A buffer of length `n` from the pool (the smallest that holds `n`), or a new one. Its
/// contents are NOT zero: every caller overwrites every element before reading it (the
/// determinism test, which trains twice in one process, would see a stale read).
fn take(n: usize) -> Vec<f32> {
    let mut v = POOL
        .with(|p| {
            let mut p = p.borrow_mut();
            let best = p
                .iter()
                .enumerate()
                .filter(|(_, v)| v.capacity() >= n)
                .min_by_key(|(_, v)| v.capacity())
                .map(|(i, _)| i);
            best.map(|i| p.swap_remove(i))
        })
        .unwrap_or_default();
    v.resize(n, 0.0);
    v
}

/// Returns a buffer to the pool (kept small: a few tapes' worth).
fn give(v: Vec<f32>) {
    const KEEP: usize = 32;
    POOL.with(|p| {
        let mut p = p.borrow_mut();
        if p.len() < KEEP && v.capacity() > 0 {
            p.push(v);
        }
    });
}

/// What the forward pass records for the backward pass.
struct Tape {
    isa: Isa,
    dims: Dims,
    params: Vec<f32>,
    /// Which steps were fed back, `[steps, lanes]` (empty: none).
    own: Vec<f32>,
    feed: FeedMap,
    /// Layer-0 inputs as fed, `[steps, lanes, 6]`.
    x: Vec<f32>,
    /// Per layer: gate activations `(σ(i), σ(f), tanh(g), σ(o))`, `[steps, lanes, 4H]`.
    acts: Vec<Vec<f32>>,
    /// Per layer: hidden states `[steps + 1, lanes, H]`, row 0 the initial state.
    hs: Vec<Vec<f32>>,
    /// Per layer: cell states `[steps + 1, lanes, H]`, row 0 the initial state.
    cs: Vec<Vec<f32>>,
    /// Per layer: `tanh(c_t)`, `[steps, lanes, H]`.
    tcs: Vec<Vec<f32>>,
    /// Outputs `[steps, lanes, 3]`.
    y: Vec<f32>,
}

impl Drop for Tape {
    fn drop(&mut self) {
        give(std::mem::take(&mut self.x));
        give(std::mem::take(&mut self.y));
        for v in [&mut self.acts, &mut self.hs, &mut self.cs, &mut self.tcs] {
            for b in v.drain(..) {
                give(b);
            }
        }
    }
}

impl std::fmt::Debug for Tape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tape").field("dims", &self.dims).finish()
    }
}

/// `C[m×n] = op(A)·op(B) + beta·C`, all row-major; `op(A)` is `A [m×k]`, or `Aᵀ` when `ta`
/// (A stored `[k×m]`); likewise `op(B)` is `B [k×n]`, or `Bᵀ` when `tb` (B stored `[n×k]`).
#[allow(unsafe_code)]
fn gemm(
    (m, k, n): (usize, usize, usize),
    a: &[f32],
    ta: bool,
    b: &[f32],
    tb: bool,
    beta: f32,
    c: &mut [f32],
) {
    // The bounds the pointer walk below relies on (products checked: a wrapped product would
    // pass a plain comparison); they hold by construction, and a violation is a bug here, never a
    // data error ([`forward_window`] refuses shapes whose sizes overflow).
    let fits = |len: usize, r: usize, c: usize| r.checked_mul(c).is_some_and(|n| len >= n);
    assert!(fits(a.len(), m, k) && fits(b.len(), k, n) && fits(c.len(), m, n));
    let (rsa, csa) = if ta { (1, m) } else { (k, 1) };
    let (rsb, csb) = if tb { (1, k) } else { (n, 1) };
    let s = |v: usize| v as isize;
    // SAFETY: with the strides above, A's elements are read at row·rsa + col·csa < m·k for
    // row < m, col < k (either layout), B's below k·n, C's below m·n, and none of these products
    // wraps (checked above); the assert bounds all three slices by them, and `c` is borrowed
    // mutably, so it aliases neither input.
    unsafe {
        matrixmultiply::sgemm(
            m,
            k,
            n,
            1.0,
            a.as_ptr(),
            s(rsa),
            s(csa),
            b.as_ptr(),
            s(rsb),
            s(csb),
            beta,
            c.as_mut_ptr(),
            s(n),
            1,
        );
    }
}

/// Fills each row of `out` (`row.len()` wide) with `row`.
fn fill_rows(out: &mut [f32], row: &[f32]) {
    for dst in out.chunks_exact_mut(row.len()) {
        dst.copy_from_slice(row);
    }
}

/// The gate activations (in place, `gates` `[lanes, 4H]` in, `(σ(i), σ(f), tanh(g), σ(o))` out) and
/// the cell update `c = f c_prev + i g`, `tc = tanh(c)`, `h = o tc` of one layer and step. Written
/// as zipped iterators (no index checks) so that the unit loop vectorises.
#[inline(always)]
fn cell_forward_body(
    h: usize,
    gates: &mut [f32],
    c_prev: &[f32],
    c_next: &mut [f32],
    tc: &mut [f32],
    h_next: &mut [f32],
) {
    for ((((g, cp), cn), tc), hn) in gates
        .chunks_exact_mut(4 * h)
        .zip(c_prev.chunks_exact(h))
        .zip(c_next.chunks_exact_mut(h))
        .zip(tc.chunks_exact_mut(h))
        .zip(h_next.chunks_exact_mut(h))
    {
        let (gi, rest) = g.split_at_mut(h);
        let (gf, rest) = rest.split_at_mut(h);
        let (gg, go) = rest.split_at_mut(h);
        cell_units(
            [gi, &mut gf[..h], &mut gg[..h], &mut go[..h]],
            cp,
            [cn, tc, hn],
        );
    }
}

/// [`cell_forward`] for one lane: separate slices (so the compiler knows they do not overlap),
/// re-sliced to one length (so it drops the index checks), which lets the unit loop vectorise:
/// the four gates' pre-activations `[i, f, g, o]` in (their activations out), `c_prev`, and
/// `[c, tanh(c), h]` out.
#[inline(always)]
fn cell_units(gates: [&mut [f32]; 4], cp: &[f32], outs: [&mut [f32]; 3]) {
    let [gi, gf, gg, go] = gates;
    let [cn, tc, hn] = outs;
    let h = gi.len();
    let (gf, gg, go) = (&mut gf[..h], &mut gg[..h], &mut go[..h]);
    let (cp, cn, tc, hn) = (&cp[..h], &mut cn[..h], &mut tc[..h], &mut hn[..h]);
    for u in 0..h {
        let i = sigmoid(gi[u]);
        let f = sigmoid(gf[u]);
        let g = tanh(gg[u]);
        let o = sigmoid(go[u]);
        let c = f * cp[u] + i * g;
        let th = tanh(c);
        gi[u] = i;
        gf[u] = f;
        gg[u] = g;
        go[u] = o;
        cn[u] = c;
        tc[u] = th;
        hn[u] = o * th;
    }
}

/// The cell's backward step of one layer and step: from the hidden state's gradient
/// (`dh` from above plus the carried `dh_next`) and the carried cell gradient `dc_next`, the gates'
/// pre-activation gradient `dg` `[lanes, 4H]`; `dc_next` becomes the gradient of `c_{t−1}`.
#[inline(always)]
fn cell_backward_body(h: usize, ins: &BackwardIn<'_>, dc_next: &mut [f32], dg: &mut [f32]) {
    let BackwardIn {
        acts,
        tc,
        c_prev,
        dh,
        dh_next,
    } = *ins;
    for (((((a, d), tc), cp), (dh, dhn)), dcn) in acts
        .chunks_exact(4 * h)
        .zip(dg.chunks_exact_mut(4 * h))
        .zip(tc.chunks_exact(h))
        .zip(c_prev.chunks_exact(h))
        .zip(dh.chunks_exact(h).zip(dh_next.chunks_exact(h)))
        .zip(dc_next.chunks_exact_mut(h))
    {
        let (ai, rest) = a.split_at(h);
        let (af, rest) = rest.split_at(h);
        let (ag, ao) = rest.split_at(h);
        let (di, rest) = d.split_at_mut(h);
        let (df, rest) = rest.split_at_mut(h);
        let (dgg, dout) = rest.split_at_mut(h);
        cell_units_backward([ai, af, ag, ao, tc, cp, dh, dhn], dcn, [di, df, dgg, dout]);
    }
}

/// What [`cell_backward_body`] reads of one layer and step (all `[lanes, ·]`, row-major).
#[derive(Clone, Copy)]
struct BackwardIn<'a> {
    /// The gate activations `(σ(i), σ(f), tanh(g), σ(o))`, `[lanes, 4H]`.
    acts: &'a [f32],
    /// `tanh(c)`, `[lanes, H]`.
    tc: &'a [f32],
    /// `c_{t−1}`, `[lanes, H]`.
    c_prev: &'a [f32],
    /// The hidden state's gradient from above, `[lanes, H]`.
    dh: &'a [f32],
    /// The hidden state's gradient carried from step `t + 1`, `[lanes, H]`.
    dh_next: &'a [f32],
}

/// [`cell_backward`] for one lane, in separate slices for the same reason as [`cell_units`]:
/// `[σ(i), σ(f), tanh(g), σ(o), tanh(c), c_prev, dh, dh_next]` in, `dc_next` updated, the four gate
/// gradients out.
#[inline(always)]
fn cell_units_backward(ins: [&[f32]; 8], dcn: &mut [f32], outs: [&mut [f32]; 4]) {
    let [ai, af, ag, ao, tc, cp, dh, dhn] = ins;
    let [di, df, dgg, dout] = outs;
    let h = dcn.len();
    let (ai, af, ag, ao) = (&ai[..h], &af[..h], &ag[..h], &ao[..h]);
    let (tc, cp, dh, dhn) = (&tc[..h], &cp[..h], &dh[..h], &dhn[..h]);
    let (di, df, dgg, dout) = (&mut di[..h], &mut df[..h], &mut dgg[..h], &mut dout[..h]);
    for u in 0..h {
        let (i, f, g, o, th) = (ai[u], af[u], ag[u], ao[u], tc[u]);
        let dhv = dh[u] + dhn[u];
        let dc = dcn[u] + dhv * o * (1.0 - th * th);
        di[u] = dc * g * i * (1.0 - i);
        df[u] = dc * cp[u] * f * (1.0 - f);
        dgg[u] = dc * i * (1.0 - g * g);
        dout[u] = dhv * th * o * (1.0 - o);
        dcn[u] = dc * f;
    }
}

/// Defines `$name(isa, args…)`, which runs `$body` compiled for the vector build `isa`
/// ([`Isa`]: SSE2, AVX2 or AVX-512F, the widest this CPU runs; the same bits from each).
macro_rules! isa_builds {
    ($(#[$doc:meta])* fn $name:ident => $body:ident, $avx2:ident, $avx512:ident ($($arg:ident: $ty:ty),* $(,)?)) => {
        $(#[$doc])*
        #[allow(unsafe_code)] // calling #[target_feature] functions
        fn $name(isa: Isa, $($arg: $ty),*) {
            match isa {
                // SAFETY: each arm runs only when `is_x86_feature_detected!` reports its feature on
                // this CPU (checked here, whatever `isa` says: any `Isa` value is safe to pass),
                // the one precondition of calling a `#[target_feature]` function.
                #[cfg(target_arch = "x86_64")]
                Isa::Avx2 if std::arch::is_x86_feature_detected!("avx2") => unsafe {
                    $avx2($($arg),*)
                },
                #[cfg(target_arch = "x86_64")]
                Isa::Avx512 if std::arch::is_x86_feature_detected!("avx512f") => unsafe {
                    $avx512($($arg),*)
                },
                // the same code without the wider vectors (the same bits)
                _ => $body($($arg),*),
            }
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx2($($arg: $ty),*) {
            $body($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx512f")]
        fn $avx512($($arg: $ty),*) {
            $body($($arg),*)
        }
    };
}

isa_builds!(
    /// [`cell_forward_body`] in the build `isa`.
    fn cell_forward => cell_forward_body, cell_forward_avx2, cell_forward_avx512(
        h: usize,
        gates: &mut [f32],
        c_prev: &[f32],
        c_next: &mut [f32],
        tc: &mut [f32],
        h_next: &mut [f32],
    )
);

isa_builds!(
    /// [`cell_backward_body`] in the build `isa`.
    fn cell_backward => cell_backward_body, cell_backward_avx2, cell_backward_avx512(
        h: usize,
        ins: &BackwardIn<'_>,
        dc_next: &mut [f32],
        dg: &mut [f32],
    )
);

/// The head `y = b + W h` of each lane (`h` `[lanes, H]`, `W` `[3, H]`, `y` `[lanes, 3]`), as a
/// loop: a 3-wide product is too narrow to pay for sgemm's packing.
fn head_forward(top: &[f32], w: &[f32], bias: &[f32], y: &mut [f32]) {
    let h = w.len() / OUTPUT;
    for (hr, yr) in top.chunks_exact(h).zip(y.chunks_exact_mut(OUTPUT)) {
        for ((yo, wr), &b) in yr.iter_mut().zip(w.chunks_exact(h)).zip(bias) {
            *yo = b + hr.iter().zip(wr).map(|(a, c)| a * c).sum::<f32>();
        }
    }
}

/// The head's backward step into the top layer's `h`: `dh = dy W` per lane.
fn head_backward(dy: &[f32], w: &[f32], dh: &mut [f32]) {
    let h = w.len() / OUTPUT;
    for (dr, hr) in dy.chunks_exact(OUTPUT).zip(dh.chunks_exact_mut(h)) {
        hr.fill(0.0);
        for (&d, wr) in dr.iter().zip(w.chunks_exact(h)) {
            for (o, &c) in hr.iter_mut().zip(wr) {
                *o += d * c;
            }
        }
    }
}

/// The forward pass over one window; updates `carry` to the state after its last step.
fn forward(
    isa: Isa,
    dims: Dims,
    params: Vec<f32>,
    x: &[f32],
    own: Vec<f32>,
    feed: FeedMap,
    carry: &mut Carry,
) -> Tape {
    let Dims {
        layers,
        hidden: h,
        steps,
        lanes: b,
    } = dims;
    let g4 = 4 * h;
    let (offs, head, _) = dims.offsets();
    let mut tape = Tape {
        isa,
        dims,
        own,
        feed,
        // pooled buffers: every element is written below before it is read
        x: {
            let mut v = take(x.len());
            v.copy_from_slice(x);
            v
        },
        acts: (0..layers).map(|_| take(steps * b * g4)).collect(),
        hs: (0..layers).map(|_| take((steps + 1) * b * h)).collect(),
        cs: (0..layers).map(|_| take((steps + 1) * b * h)).collect(),
        tcs: (0..layers).map(|_| take(steps * b * h)).collect(),
        y: take(steps * b * OUTPUT),
        params: Vec::new(),
    };
    let bh = b * h;
    for l in 0..layers {
        tape.hs[l][..bh].copy_from_slice(&carry.h[l * bh..(l + 1) * bh]);
        tape.cs[l][..bh].copy_from_slice(&carry.c[l * bh..(l + 1) * bh]);
    }
    let p = &params;
    for t in 0..steps {
        // layer-0 input as fed: the pipette half of fed-back lanes is the previous output
        if !tape.own.is_empty() {
            for lane in 0..b {
                if tape.own[t * b + lane] > 0.0 {
                    let prev = if t == 0 {
                        &carry.prev[lane * OUTPUT..(lane + 1) * OUTPUT]
                    } else {
                        &tape.y[((t - 1) * b + lane) * OUTPUT..((t - 1) * b + lane + 1) * OUTPUT]
                    };
                    let xo = (t * b + lane) * INPUT + 3;
                    for (((x, &y), &s), &o) in tape.x[xo..xo + OUTPUT]
                        .iter_mut()
                        .zip(prev)
                        .zip(&feed.scale)
                        .zip(&feed.offset)
                    {
                        *x = y * s + o;
                    }
                }
            }
        }
        for l in 0..layers {
            let n_in = dims.input_of(l);
            let [w_ih, w_hh, bias] = offs[l];
            let (below, rest) = tape.hs.split_at_mut(l);
            let input: &[f32] = if l == 0 {
                &tape.x[t * b * INPUT..(t + 1) * b * INPUT]
            } else {
                &below[l - 1][(t + 1) * bh..(t + 2) * bh]
            };
            let hs = &mut rest[0];
            let gates = &mut tape.acts[l][t * b * g4..(t + 1) * b * g4];
            fill_rows(gates, &p[bias..bias + g4]);
            gemm((b, n_in, g4), input, false, &p[w_ih..], true, 1.0, gates);
            gemm(
                (b, h, g4),
                &hs[t * bh..(t + 1) * bh],
                false,
                &p[w_hh..],
                true,
                1.0,
                gates,
            );
            let h_next = &mut hs[(t + 1) * bh..(t + 2) * bh];
            let (c_prev_all, c_next_all) = tape.cs[l].split_at_mut((t + 1) * bh);
            let c_prev = &c_prev_all[t * bh..];
            let c_next = &mut c_next_all[..bh];
            let tc = &mut tape.tcs[l][t * bh..(t + 1) * bh];
            cell_forward(isa, h, gates, c_prev, c_next, tc, h_next);
        }
        let top = &tape.hs[layers - 1][(t + 1) * bh..(t + 2) * bh];
        let y = &mut tape.y[t * b * OUTPUT..(t + 1) * b * OUTPUT];
        head_forward(top, &p[head[0]..head[1]], &p[head[1]..head[1] + OUTPUT], y);
    }
    for l in 0..layers {
        carry.h[l * bh..(l + 1) * bh].copy_from_slice(&tape.hs[l][steps * bh..]);
        carry.c[l * bh..(l + 1) * bh].copy_from_slice(&tape.cs[l][steps * bh..]);
    }
    if steps > 0 {
        carry
            .prev
            .copy_from_slice(&tape.y[(steps - 1) * b * OUTPUT..]);
    }
    tape.params = params;
    tape
}

/// The backward pass: the gradient of the flat parameters given the outputs' gradient `dy`
/// (`[steps, lanes, 3]`).
fn backward(tape: &Tape, dy: &[f32]) -> Vec<f32> {
    let Dims {
        layers,
        hidden: h,
        steps,
        lanes: b,
    } = tape.dims;
    let g4 = 4 * h;
    let bh = b * h;
    let isa = tape.isa;
    let (offs, head, n_params) = tape.dims.offsets();
    let p = &tape.params;
    let mut grad = vec![0.0f32; n_params];
    // dG per layer, [steps, lanes, 4H]
    // pooled: every step's block is written by `cell_backward` before it is read
    let mut dg: Vec<Vec<f32>> = (0..layers).map(|_| take(steps * b * g4)).collect();
    // the outputs' total gradient (loss + fed-back path), [steps, lanes, 3]
    let mut dy_all = dy.to_vec();
    let mut dh_next: Vec<Vec<f32>> = (0..layers).map(|_| vec![0.0; bh]).collect();
    let mut dc_next: Vec<Vec<f32>> = (0..layers).map(|_| vec![0.0; bh]).collect();
    let mut dh = vec![0.0f32; bh];
    let mut d_in = vec![0.0f32; b * h.max(INPUT)];
    let fed = !tape.own.is_empty();
    for t in (0..steps).rev() {
        let dy_t = &dy_all[t * b * OUTPUT..(t + 1) * b * OUTPUT];
        // into the top layer's h: dy · W_head
        head_backward(dy_t, &p[head[0]..head[1]], &mut dh);
        for l in (0..layers).rev() {
            let n_in = tape.dims.input_of(l);
            let [w_ih, w_hh, _] = offs[l];
            let acts = &tape.acts[l][t * b * g4..(t + 1) * b * g4];
            let tc = &tape.tcs[l][t * bh..(t + 1) * bh];
            let c_prev = &tape.cs[l][t * bh..(t + 1) * bh];
            let dgt = &mut dg[l][t * b * g4..(t + 1) * b * g4];
            let dhn = &mut dh_next[l];
            let dcn = &mut dc_next[l];
            let ins = BackwardIn {
                acts,
                tc,
                c_prev,
                dh: &dh,
                dh_next: dhn,
            };
            cell_backward(isa, h, &ins, dcn, dgt);
            gemm((b, g4, h), dgt, false, &p[w_hh..], false, 0.0, dhn);
            if l > 0 {
                gemm((b, g4, n_in), dgt, false, &p[w_ih..], false, 0.0, &mut dh);
            } else if fed && t > 0 {
                // the pipette half of a fed-back step's input is the previous output
                gemm((b, g4, n_in), dgt, false, &p[w_ih..], false, 0.0, &mut d_in);
                let (before, _) = dy_all.split_at_mut(t * b * OUTPUT);
                let dy_prev = &mut before[(t - 1) * b * OUTPUT..];
                for lane in 0..b {
                    if tape.own[t * b + lane] > 0.0 {
                        for j in 0..OUTPUT {
                            dy_prev[lane * OUTPUT + j] +=
                                d_in[lane * INPUT + 3 + j] * tape.feed.scale[j];
                        }
                    }
                }
            }
        }
    }
    // weight gradients, one product over all steps per matrix
    let tb = steps * b;
    for l in 0..layers {
        let n_in = tape.dims.input_of(l);
        let [w_ih, w_hh, bias] = offs[l];
        let input: &[f32] = if l == 0 {
            &tape.x
        } else {
            &tape.hs[l - 1][bh..]
        };
        let (gw, rest) = grad[w_ih..].split_at_mut(g4 * n_in);
        gemm((g4, tb, n_in), &dg[l], true, input, false, 0.0, gw);
        let (gh, rest) = rest.split_at_mut(g4 * h);
        gemm((g4, tb, h), &dg[l], true, &tape.hs[l], false, 0.0, gh);
        let gb = &mut rest[..g4];
        debug_assert_eq!(bias, w_hh + g4 * h);
        for row in dg[l].chunks_exact(g4) {
            for (s, &v) in gb.iter_mut().zip(row) {
                *s += v;
            }
        }
    }
    let top = &tape.hs[layers - 1][bh..];
    let (gw, gb) = grad[head[0]..].split_at_mut(OUTPUT * h);
    gemm((OUTPUT, tb, h), &dy_all, true, top, false, 0.0, gw);
    for row in dy_all.chunks_exact(OUTPUT) {
        for (s, &v) in gb.iter_mut().zip(row) {
            *s += v;
        }
    }
    for v in dg {
        give(v);
    }
    grad
}

/// The backward step registered in burn's graph.
#[derive(Debug)]
struct FusedLstmBackward;

impl Backward<Flex, 1> for FusedLstmBackward {
    type State = Arc<Tape>;

    fn backward(self, ops: Ops<Self::State, 1>, grads: &mut Gradients, _: &mut Checkpointer) {
        let [parent] = ops.parents;
        let dy = grads.consume::<Flex>(&ops.node).to_contiguous();
        let Some(parent) = parent else { return };
        let Some(dy) = dy.as_slice::<f32>() else {
            // The op's output is f32, and burn's gradients take their tensor's dtype.
            panic!(
                "fused LSTM: the output gradient is not f32 ({:?})",
                dy.dtype()
            );
        };
        let g = backward(&ops.state, dy);
        let n = g.len();
        grads.register::<Flex>(parent.id, FlexTensor::from_data(TensorData::new(g, [n])));
    }
}

fn flex_vec(t: &FlexTensor) -> Result<Vec<f32>> {
    t.to_contiguous()
        .as_slice::<f32>()
        .map(<[f32]>::to_vec)
        .ok_or_else(|| TrainingError::Lstm(format!("parameters are {:?}, not f32", t.dtype())))
}

/// Runs the net whose flat parameters are `params` over one window `x` (`[steps, lanes, 6]`,
/// normalised, time-major) from `carry`, and leaves in `carry` the state after the window.
/// `own` (`[steps, lanes]`, or empty for none) marks the steps whose pipette input is the net's
/// previous output mapped by `feed`. Returns the outputs `[steps, lanes, 3]`, differentiable with
/// respect to `params` when it is tracked (autodiff flex) and plain on flex.
pub fn forward_window(
    params: Tensor<1>,
    dims: Dims,
    x: &[f32],
    own: &[f32],
    feed: FeedMap,
    carry: &mut Carry,
) -> Result<Tensor<3>> {
    let Dims {
        layers,
        hidden,
        steps,
        lanes,
    } = dims;
    let bad = |what: String| Err(TrainingError::Lstm(format!("fused LSTM: {what}")));
    if layers == 0 || hidden == 0 {
        return bad(format!("needs at least one layer and unit, got {dims:?}"));
    }
    // Every buffer and product the op forms is at most one of these two sizes; refusing shapes
    // where they overflow keeps every size computation below exact.
    let widest = hidden.max(INPUT);
    let product = |f: &[Option<usize>]| {
        f.iter()
            .try_fold(1usize, |acc, &v| v.and_then(|v| acc.checked_mul(v)))
    };
    let largest = product(&[
        steps.checked_add(1),
        Some(lanes),
        Some(4),
        Some(widest),
        Some(layers),
    ]);
    let params_bound = product(&[
        Some(4),
        Some(widest),
        widest
            .checked_mul(2)
            .and_then(|w| w.checked_add(1 + OUTPUT)),
        Some(layers),
    ]);
    if largest.is_none() || params_bound.is_none() {
        return bad(format!("{dims:?} is too large to address"));
    }
    if params.dims()[0] != dims.params() {
        return bad(format!(
            "{} parameters for {dims:?}, which needs {}",
            params.dims()[0],
            dims.params()
        ));
    }
    if x.len() != steps * lanes * INPUT || !(own.is_empty() || own.len() == steps * lanes) {
        return bad(format!(
            "window of {} inputs and {} feedback marks for {dims:?}",
            x.len(),
            own.len()
        ));
    }
    if let Some(k) = own.iter().position(|&o| o != 0.0 && o != 1.0) {
        return bad(format!(
            "feedback mark {k} is {}; marks are 0 (the demonstration's input) or 1 (the net's own \
             previous output)",
            own[k]
        ));
    }
    let state = layers * lanes * hidden;
    if carry.h.len() != state || carry.c.len() != state || carry.prev.len() != lanes * OUTPUT {
        return bad(format!("carried state does not fit {dims:?}"));
    }
    let own = if own.iter().any(|&o| o > 0.0) {
        own.to_vec()
    } else {
        Vec::new()
    };
    let shape = [steps, lanes, OUTPUT];
    match params.gradient_checkpointing_strategy() {
        None => {
            let flat = params
                .try_into_primitive::<Flex>()
                .map_err(|e| TrainingError::Lstm(format!("fused LSTM needs flex: {e:?}")))?;
            let mut tape = forward(Isa::detect(), dims, flex_vec(&flat)?, x, own, feed, carry);
            Ok(Tensor::from_primitive::<Flex>(FlexTensor::from_data(
                TensorData::new(std::mem::take(&mut tape.y), shape),
            )))
        }
        // The op keeps its own tape, so burn's checkpointing strategy changes nothing in it.
        Some(GradientCheckpointingStrategy::Disabled) => {
            tracked::<NoCheckpointing>(params, dims, x, own, feed, carry)
        }
        Some(GradientCheckpointingStrategy::Balanced) => {
            tracked::<BalancedCheckpointing>(params, dims, x, own, feed, carry)
        }
    }
}

/// [`forward_window`] on autodiff flex with checkpointing strategy `C`: records the op's node.
fn tracked<C>(
    params: Tensor<1>,
    dims: Dims,
    x: &[f32],
    own: Vec<f32>,
    feed: FeedMap,
    carry: &mut Carry,
) -> Result<Tensor<3>>
where
    C: CheckpointStrategy,
    DispatchTensor: DispatchKindConversion<Autodiff<Flex, C>>,
{
    let ad = params
        .try_into_primitive::<Autodiff<Flex, C>>()
        .map_err(|e| TrainingError::Lstm(format!("fused LSTM needs autodiff flex: {e:?}")))?;
    let tape = forward(
        Isa::detect(),
        dims,
        flex_vec(ad.primitive())?,
        x,
        own,
        feed,
        carry,
    );
    let out = FlexTensor::from_data(TensorData::new(
        tape.y.clone(),
        [dims.steps, dims.lanes, OUTPUT],
    ));
    let out = match FusedLstmBackward
        .prepare::<C>([ad.node()])
        .compute_bound()
        .stateful()
    {
        OpsKind::Tracked(prep) => prep.finish(Arc::new(tape), out),
        OpsKind::UnTracked(prep) => prep.finish(out),
    };
    Ok(Tensor::from_primitive::<Autodiff<Flex, C>>(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every build of the cell loops gives the same bits, forward and backward (hidden sizes that
    /// fill whole vectors and ones that leave a remainder).
    #[test]
    fn every_isa_build_gives_the_same_bits() {
        for hidden in [5, 16, 32, 37] {
            let dims = Dims {
                layers: 2,
                hidden,
                steps: 6,
                lanes: 3,
            };
            let wave = |n: usize, a: usize| -> Vec<f32> {
                (0..n).map(|k| ((k * a % 23) as f32 - 11.0) / 7.0).collect()
            };
            let params = wave(dims.params(), 7);
            let x = wave(dims.steps * dims.lanes * INPUT, 5);
            let own: Vec<f32> = (0..dims.steps * dims.lanes)
                .map(|k| f32::from(u8::from(k % 2 == 0)))
                .collect();
            let feed = FeedMap {
                scale: [0.5, 1.5, 2.0],
                offset: [0.1, -0.2, 0.0],
            };
            let dy = wave(dims.steps * dims.lanes * OUTPUT, 3);
            let run = |isa| {
                let mut carry = Carry::zero(2, dims.lanes, hidden);
                let tape = forward(isa, dims, params.clone(), &x, own.clone(), feed, &mut carry);
                let g = backward(&tape, &dy);
                let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                (bits(&tape.y), bits(&carry.h), bits(&carry.c), bits(&g))
            };
            let base = run(Isa::Baseline);
            assert!(base.3.iter().any(|&b| b != 0), "no gradient at all");
            for isa in Isa::available() {
                assert_eq!(run(isa), base, "{isa:?}, hidden {hidden}");
            }
        }
    }
}
