//! The controller interface and the four controllers: (a) [`NoAssist`], (b) [`LstmAbsolute`],
//! (c) [`GmmLstm`] and the ablation [`GmmOnly`].
//!
//! Lifecycle: `new` (validates models and parameters, preallocates) → `reset(first)` at the
//! start of assistance (t = 0) → `step(input)` once per control tick. `step` allocates nothing
//! and never panics.
//!
//! Faults. A non-finite input, or a non-finite value anywhere inside a step (an LSTM that blew
//! up, a sum that overflowed), gives a *fault output*: zero `A` and zero force, `P_A = P_i` (the
//! last finite `P_i` if this one is not finite, the origin if there never was one), no α, d,
//! nearest point or colour, and a fault flag; the LSTM state is zeroed. After a non-finite input
//! the pipette history is dropped too, so the next finite step uses `ΔP_i(t−1) = 0`, as at t = 0.
//! `P_c^top(0)` and `P_h(0)` are kept. A `step` before any `reset` with a finite first input gives
//! the fault output with [`Faults::NOT_RESET`].

use microassist_core::{BadValue, check};
use serde::{Deserialize, Serialize};

use crate::equations::{self, ALPHA_MAX};
use crate::model::LSTM_INPUT_SIZE;
use crate::{GmmModel, LstmKernel, LstmKind, LstmModel, PolicyError, Vec3};

/// What a controller sees each tick (absolute camera-frame positions, µm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerInput {
    /// Time since the start of assistance, s (carried for logs; the controllers are tick-based).
    pub t_s: f64,
    /// Cell top `P_c^top(t)`, µm (camera tracker).
    pub cell_top_um: Vec3,
    /// Injection pipette tip `P_i(t)`, µm (encoders).
    pub pipette_um: Vec3,
    /// Holding pipette `P_h(t)`, µm (encoders).
    pub holding_um: Vec3,
}

impl ControllerInput {
    /// Whether every position is finite (the time is not used by any controller).
    pub fn is_finite(&self) -> bool {
        self.cell_top_um.iter().all(|x| x.is_finite())
            && self.pipette_um.iter().all(|x| x.is_finite())
            && self.holding_um.iter().all(|x| x.is_finite())
    }
}

/// Colour band of the displayed `A(t)` by `‖d‖` (paper IV-E2; see [`equations::colour`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ColourBand {
    /// `‖d‖ ≥ d1`: far from the ideal trajectory.
    Red,
    /// `(d1 + d2)/2 < ‖d‖ < d1`.
    Orange,
    /// `d2 < ‖d‖ ≤ (d1 + d2)/2`.
    SageGreen,
    /// `‖d‖ ≤ d2`: inside the ideal-trajectory distribution.
    Green,
}

/// Fault flags of one step (a bit set).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Faults(pub u8);

impl Faults {
    /// No fault.
    pub const NONE: Self = Self(0);
    /// An input position was NaN or infinite.
    pub const NON_FINITE_INPUT: Self = Self(1);
    /// A value computed inside the step was NaN or infinite (LSTM state, overflow).
    pub const NON_FINITE_INTERNAL: Self = Self(2);
    /// `step` was called before a `reset` with a finite first input.
    pub const NOT_RESET: Self = Self(4);

    /// Whether no flag is set.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Whether every flag of `other` is set.
    pub fn contains(self, other: Self) -> bool {
        self.0 & other.0 == other.0
    }

    /// Sets the flags of `other`.
    pub fn insert(&mut self, other: Self) {
        self.0 |= other.0;
    }
}

impl std::ops::BitOr for Faults {
    type Output = Self;
    fn bitor(self, rhs: Self) -> Self {
        Self(self.0 | rhs.0)
    }
}

/// What a controller gives each tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerOutput {
    /// Assistance vector `A(t)`, µm.
    pub assistance_um: Vec3,
    /// Assistance position `P_A(t) = P_i(t) + A(t)` (eq. 5), µm.
    pub assistance_position_um: Vec3,
    /// Assistance force `F(t)` (eq. 6), N: finite, `‖F‖ ≤ f_max`, always.
    pub force_n: Vec3,
    /// What went wrong, if anything (then `A` and `F` are zero).
    pub faults: Faults,
    /// Blending weight α (eq. 4); absent where the controller has none.
    pub alpha: Option<f64>,
    /// `d(t)`: from the tip to the nearest ideal point, µm; absent where the controller has none.
    pub d_um: Option<Vec3>,
    /// Index of the nearest ideal point (into [`Controller::ideal_points_um`]).
    pub nearest: Option<usize>,
    /// Colour band of `A(t)` by `‖d‖`.
    pub colour: Option<ColourBand>,
    /// Whether the network's input at this step lay outside the region its training
    /// demonstrations covered ([`InputRange`]); false where the controller has no network.
    pub inputs_out_of_range: bool,
}

impl ControllerOutput {
    /// No assistance at `P_A = pipette`, with `faults`.
    pub fn idle(pipette_um: Vec3, faults: Faults) -> Self {
        Self {
            assistance_um: Vec3::zeros(),
            assistance_position_um: pipette_um,
            force_n: Vec3::zeros(),
            faults,
            alpha: None,
            d_um: None,
            nearest: None,
            colour: None,
            inputs_out_of_range: false,
        }
    }

    /// Whether every value present is finite.
    pub fn is_finite(&self) -> bool {
        let v = |x: &Vec3| x.iter().all(|c| c.is_finite());
        v(&self.assistance_um)
            && v(&self.assistance_position_um)
            && v(&self.force_n)
            && self.alpha.is_none_or(f64::is_finite)
            && self.d_um.as_ref().is_none_or(v)
    }
}

/// An assistance controller (docs/DESIGN.md, "The paper's model").
pub trait Controller: Send {
    /// `"a"`, `"b"`, `"c"` or `"gmm_only"`.
    fn name(&self) -> &'static str;
    /// Start of assistance (t = 0): stores `P_c^top(0)`, `P_h(0)`, zeroes the LSTM state, sets
    /// `ΔP_i(−1) = 0`.
    fn reset(&mut self, first: &ControllerInput);
    /// One control tick. Allocates nothing, never panics, never returns a non-finite value.
    fn step(&mut self, input: &ControllerInput) -> ControllerOutput;
    /// The current ideal points `S_i^ideal(t)` (eq. 1), µm, for the display; empty where the
    /// controller has none or before `reset`.
    fn ideal_points_um(&self) -> &[Vec3] {
        &[]
    }
    /// The assistance parameters, where the controller has them (the display draws d2 spheres).
    fn params(&self) -> Option<&AssistParams> {
        None
    }
}

/// The assistance parameters `d1, d2, β, f_max, d3` (eqs. 3, 4, 6 and the colours); also a
/// scenario file's `[assistance]` table, where every key is required and unknown keys are
/// refused. Default: the paper's values for condition (c).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AssistParams {
    /// α = 1 (pure guidance) at and beyond this `‖d‖`, µm; red beyond it. Paper: 60 µm.
    pub d1_um: f64,
    /// α = 0.2 at and inside this `‖d‖`, µm: the radius of an ideal-point distribution; green
    /// inside. Paper: 30 µm.
    pub d2_um: f64,
    /// Scale of the guidance vector in eq. 3 (dimensionless). Paper: 0.5.
    pub beta: f64,
    /// Maximum force magnitude of eq. 6, N. Paper: 0.8 N.
    pub f_max_n: f64,
    /// `‖A‖` at which the force saturates (eq. 6), µm. Paper: 10 µm.
    pub d3_um: f64,
}

impl Default for AssistParams {
    /// Paper, section V-A, condition (c).
    fn default() -> Self {
        Self {
            d1_um: 60.0,
            d2_um: 30.0,
            beta: 0.5,
            f_max_n: 0.8,
            d3_um: 10.0,
        }
    }
}

impl AssistParams {
    /// SHA-256 (hex) of the parameters' canonical JSON (`{"d1_um":…,"d2_um":…,"beta":…,
    /// "f_max_n":…,"d3_um":…}`, shortest round-trip floats): the name under which a sweep's
    /// point, the assistance file it writes, a report and a hardware run refer to the same
    /// parameters, whatever the file's layout or comments.
    pub fn sha256(&self) -> String {
        use sha2::{Digest, Sha256};
        // Serialising five f64 fields cannot fail; an empty text would still hash.
        let json = serde_json::to_string(self).unwrap_or_default();
        hex::encode(Sha256::digest(json.as_bytes()))
    }

    /// All finite and positive, `d2 < d1`; the error names the field.
    pub fn validate(&self) -> Result<(), PolicyError> {
        check::positive("d1_um", self.d1_um)?;
        check::positive("d2_um", self.d2_um)?;
        check::positive("beta", self.beta)?;
        check::positive("f_max_n", self.f_max_n)?;
        check::positive("d3_um", self.d3_um)?;
        if self.d2_um >= self.d1_um {
            return Err(BadValue::new(
                "d2_um",
                format!("must be < d1_um ({}), got {}", self.d1_um, self.d2_um),
            )
            .into());
        }
        Ok(())
    }
}

/// What every controller keeps between steps.
#[derive(Clone, Debug, Default)]
struct Track {
    /// `P_c^top(0)`, `P_h(0)`; `None` until a reset with a finite input.
    origin: Option<(Vec3, Vec3)>,
    /// `P_i(t−1)`; `None` at the start and after a non-finite input (then `ΔP_i(t−1) = 0`).
    prev_pipette: Option<Vec3>,
    /// The last finite `P_i`, for `P_A` of a fault output.
    last_finite_pipette: Vec3,
}

impl Track {
    fn reset(&mut self, first: &ControllerInput) {
        if first.is_finite() {
            self.origin = Some((first.cell_top_um, first.holding_um));
            self.prev_pipette = Some(first.pipette_um);
            self.last_finite_pipette = first.pipette_um;
        } else {
            *self = Self::default();
        }
    }

    /// The checks at the top of every step: `Err(fault output)` or
    /// `Ok((P_c^top(0), P_h(0), ΔP_i(t−1)))`. The fault output is returned by value: no heap on
    /// the hot path.
    #[allow(clippy::result_large_err)]
    fn begin(&mut self, input: &ControllerInput) -> Result<(Vec3, Vec3, Vec3), ControllerOutput> {
        if !input.is_finite() {
            self.prev_pipette = None;
            let mut faults = Faults::NON_FINITE_INPUT;
            if self.origin.is_none() {
                faults.insert(Faults::NOT_RESET);
            }
            return Err(ControllerOutput::idle(self.last_finite_pipette, faults));
        }
        self.last_finite_pipette = input.pipette_um;
        let Some((top0, hold0)) = self.origin else {
            return Err(ControllerOutput::idle(input.pipette_um, Faults::NOT_RESET));
        };
        let step = match self.prev_pipette {
            Some(prev) => input.pipette_um - prev,
            None => Vec3::zeros(),
        };
        self.prev_pipette = Some(input.pipette_um);
        Ok((top0, hold0, step))
    }
}

/// How far from the training mean, in training standard deviations, a network input may lie and
/// still count as inside the demonstrations' range. The model files carry each input's mean and
/// σ over the demonstrations (the input normalisation), not their extremes: ±4 σ holds at least
/// 94 % of any distribution (Chebyshev) and all of a uniform or Gaussian demonstration feature
/// in practice (a uniform one spans ±1.7 σ), so an input beyond it is one the network has not
/// seen, not the tail of one it has.
pub const IN_RANGE_SIGMAS: f32 = 4.0;

/// The region of a network's input space its training demonstrations covered: per input
/// `mean ± IN_RANGE_SIGMAS · σ` of the model's input normalisation. Checked on the raw input the
/// controller hands the network at every step: six comparisons, no allocation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputRange {
    lo: [f32; LSTM_INPUT_SIZE],
    hi: [f32; LSTM_INPUT_SIZE],
}

impl InputRange {
    /// The range of `m`'s training inputs (a validated model has six inputs; a shorter
    /// normalisation leaves the missing inputs unbounded).
    pub fn of(m: &LstmModel) -> Self {
        let mut lo = [f32::NEG_INFINITY; LSTM_INPUT_SIZE];
        let mut hi = [f32::INFINITY; LSTM_INPUT_SIZE];
        for (i, (mean, sd)) in m.input_norm.mean.iter().zip(&m.input_norm.std).enumerate() {
            if i < LSTM_INPUT_SIZE {
                lo[i] = mean - IN_RANGE_SIGMAS * sd;
                hi[i] = mean + IN_RANGE_SIGMAS * sd;
            }
        }
        Self { lo, hi }
    }

    /// Whether `x` lies outside the range in any input (a NaN counts as outside).
    pub fn outside(&self, x: &[f32; LSTM_INPUT_SIZE]) -> bool {
        let mut out = false;
        for ((v, lo), hi) in x.iter().zip(&self.lo).zip(&self.hi) {
            out |= !(v >= lo && v <= hi);
        }
        out
    }
}

fn to_f32(v: &Vec3) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn internal_fault(pipette_um: Vec3) -> ControllerOutput {
    ControllerOutput::idle(pipette_um, Faults::NON_FINITE_INTERNAL)
}

/// Condition (a): the conventional system, no assistance (zero `A` and force, `P_A = P_i`).
#[derive(Clone, Debug, Default)]
pub struct NoAssist {
    last_finite_pipette: Vec3,
}

impl NoAssist {
    /// The (stateless) no-assistance controller.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Controller for NoAssist {
    fn name(&self) -> &'static str {
        "a"
    }

    fn reset(&mut self, first: &ControllerInput) {
        if first.is_finite() {
            self.last_finite_pipette = first.pipette_um;
        }
    }

    /// Never [`Faults::NOT_RESET`]: there is nothing to reset. A non-finite input is flagged.
    fn step(&mut self, input: &ControllerInput) -> ControllerOutput {
        if input.is_finite() {
            self.last_finite_pipette = input.pipette_um;
            ControllerOutput::idle(input.pipette_um, Faults::NONE)
        } else {
            ControllerOutput::idle(self.last_finite_pipette, Faults::NON_FINITE_INPUT)
        }
    }
}

/// Condition (b), the paper's baseline: `A_b = P̂_i(t+1) − P_i(t)` from the absolute-position
/// LSTM, force by eq. 6; no α, d, nearest point or colour.
pub struct LstmAbsolute {
    kernel: LstmKernel,
    range: InputRange,
    params: AssistParams,
    track: Track,
}

impl LstmAbsolute {
    /// Validates the parameters and the model (which must be of kind [`LstmKind::Absolute`]).
    pub fn new(m: LstmModel, p: AssistParams) -> Result<Self, PolicyError> {
        p.validate()?;
        m.validate()?;
        require_kind(&m, LstmKind::Absolute, "LstmAbsolute (condition b)")?;
        Ok(Self {
            kernel: LstmKernel::new(&m),
            range: InputRange::of(&m),
            params: p,
            track: Track::default(),
        })
    }
}

impl Controller for LstmAbsolute {
    fn name(&self) -> &'static str {
        "b"
    }

    fn reset(&mut self, first: &ControllerInput) {
        self.track.reset(first);
        self.kernel.reset();
    }

    fn step(&mut self, input: &ControllerInput) -> ControllerOutput {
        let (top0, _hold0, _step) = match self.track.begin(input) {
            Ok(v) => v,
            Err(out) => {
                self.kernel.reset();
                return out;
            }
        };
        let cell = to_f32(&(input.cell_top_um - top0));
        let rel_pipette = input.pipette_um - top0;
        let pip = to_f32(&rel_pipette);
        let x = [cell[0], cell[1], cell[2], pip[0], pip[1], pip[2]];
        let outside = self.range.outside(&x);
        let y = self.kernel.step(&x);
        let next_rel = match y {
            [a, b, c] => Vec3::new(f64::from(*a), f64::from(*b), f64::from(*c)),
            _ => Vec3::repeat(f64::NAN),
        };
        // A_b = (P̂_i(t+1) − P_c^top(0)) − (P_i(t) − P_c^top(0)): no cancellation through P_c^top(0).
        let a = next_rel - rel_pipette;
        let out = ControllerOutput {
            assistance_um: a,
            assistance_position_um: input.pipette_um + a,
            force_n: equations::force(&a, &self.params),
            faults: Faults::NONE,
            alpha: None,
            d_um: None,
            nearest: None,
            colour: None,
            inputs_out_of_range: outside,
        };
        if out.is_finite() && self.kernel.state_is_finite() {
            out
        } else {
            self.kernel.reset();
            ControllerOutput {
                inputs_out_of_range: outside,
                ..internal_fault(input.pipette_um)
            }
        }
    }

    fn params(&self) -> Option<&AssistParams> {
        Some(&self.params)
    }
}

fn require_kind(
    m: &LstmModel,
    expected: LstmKind,
    needed: &'static str,
) -> Result<(), PolicyError> {
    if m.kind == expected {
        Ok(())
    } else {
        Err(PolicyError::WrongKind {
            origin: "in-memory model".to_owned(),
            found: m.kind,
            expected,
            needed,
        })
    }
}

/// Magnitudes whose squares neither overflow nor reach the subnormals: there `equations::norm`
/// uses the plain formula (its own range, 1e-150 … 1e150, contains this one), which the fast
/// nearest-point search relies on; a test checks the two searches agree.
const PLAIN_RANGE: std::ops::RangeInclusive<f64> = 1e-140..=1e140;

/// The GMM half shared by (c) and GMM-only: eq. 1 and the nearest-point search.
struct IdealPoints {
    means: Vec<Vec3>,
    points: Vec<Vec3>,
    valid: bool,
}

impl IdealPoints {
    fn new(g: &GmmModel) -> Self {
        let means: Vec<Vec3> = g.means().collect();
        let points = means.clone();
        Self {
            means,
            points,
            valid: false,
        }
    }

    /// Eq. 1 in place, then the nearest point to `pipette`: `(index, d)`.
    ///
    /// One branch-free pass computes each point, whether all are finite, and the nearest by the
    /// plain distance `sqrt(dx² + dy² + dz²)`. Where every component of every `q − p` is 0 or
    /// within [`PLAIN_RANGE`] that is exactly what [`equations::norm`] computes, so the index is
    /// the one [`equations::nearest`] gives (first of equals); otherwise (huge, tiny or non-finite
    /// differences) this falls back to [`equations::nearest`] itself.
    fn update(&mut self, top0: &Vec3, hold_disp: &Vec3, pipette: &Vec3) -> Option<(usize, Vec3)> {
        let mut finite = true;
        let mut plain = true;
        let mut best = (0, f64::INFINITY);
        for (k, (p, m)) in self.points.iter_mut().zip(&self.means).enumerate() {
            *p = equations::ideal_point(m, top0, hold_disp);
            finite &= p.x.is_finite() & p.y.is_finite() & p.z.is_finite();
            let v = *p - pipette;
            let s = v.x.abs().max(v.y.abs()).max(v.z.abs());
            plain &= (s == 0.0) | (PLAIN_RANGE.contains(&s));
            let dist = (v.x * v.x + v.y * v.y + v.z * v.z).sqrt();
            if dist < best.1 {
                best = (k, dist);
            }
        }
        self.valid = finite;
        let k = if plain && best.1.is_finite() {
            best.0
        } else {
            equations::nearest(&self.points, pipette)?
        };
        let d = self.points.get(k)? - pipette;
        Some((k, d))
    }

    fn shown(&self) -> &[Vec3] {
        if self.valid { &self.points } else { &[] }
    }
}

/// Condition (c), the paper's system: GMM guidance blended with the delta LSTM (eqs. 1–6).
pub struct GmmLstm {
    ideal: IdealPoints,
    kernel: LstmKernel,
    range: InputRange,
    params: AssistParams,
    track: Track,
}

impl GmmLstm {
    /// Validates the parameters and models (the LSTM must be of kind [`LstmKind::Delta`]).
    pub fn new(g: GmmModel, m: LstmModel, p: AssistParams) -> Result<Self, PolicyError> {
        p.validate()?;
        g.validate()?;
        m.validate()?;
        require_kind(&m, LstmKind::Delta, "GmmLstm (condition c)")?;
        Ok(Self {
            ideal: IdealPoints::new(&g),
            kernel: LstmKernel::new(&m),
            range: InputRange::of(&m),
            params: p,
            track: Track::default(),
        })
    }
}

impl Controller for GmmLstm {
    fn name(&self) -> &'static str {
        "c"
    }

    fn reset(&mut self, first: &ControllerInput) {
        self.track.reset(first);
        self.kernel.reset();
        self.ideal.valid = false;
    }

    fn step(&mut self, input: &ControllerInput) -> ControllerOutput {
        let (top0, hold0, step) = match self.track.begin(input) {
            Ok(v) => v,
            Err(out) => {
                self.kernel.reset();
                self.ideal.valid = false;
                return out;
            }
        };
        // I(t): the LSTM's ΔP_i(t) from [P_c^top(t) − P_c^top(0), ΔP_i(t−1)].
        let cell = to_f32(&(input.cell_top_um - top0));
        let st = to_f32(&step);
        let x = [cell[0], cell[1], cell[2], st[0], st[1], st[2]];
        let outside = self.range.outside(&x);
        let inference = match self.kernel.step(&x) {
            [a, b, c] => Vec3::new(f64::from(*a), f64::from(*b), f64::from(*c)),
            _ => Vec3::repeat(f64::NAN),
        };
        let out = gmm_output(
            &mut self.ideal,
            &self.params,
            input,
            &top0,
            &hold0,
            &step,
            |alpha, g| equations::blend(alpha, self.params.beta, g, &inference),
        );
        match out {
            Some(out) if self.kernel.state_is_finite() => ControllerOutput {
                inputs_out_of_range: outside,
                ..out
            },
            _ => {
                self.kernel.reset();
                self.ideal.valid = false;
                ControllerOutput {
                    inputs_out_of_range: outside,
                    ..internal_fault(input.pipette_um)
                }
            }
        }
    }

    fn ideal_points_um(&self) -> &[Vec3] {
        self.ideal.shown()
    }

    fn params(&self) -> Option<&AssistParams> {
        Some(&self.params)
    }
}

/// Eqs. 1, 2, 4, the given blend (eq. 3), 5, 6 and the colour; `None` on a non-finite value.
fn gmm_output(
    ideal: &mut IdealPoints,
    p: &AssistParams,
    input: &ControllerInput,
    top0: &Vec3,
    hold0: &Vec3,
    step: &Vec3,
    blend: impl FnOnce(f64, &Vec3) -> Vec3,
) -> Option<ControllerOutput> {
    let hold_disp = input.holding_um - hold0;
    let (k, d) = ideal.update(top0, &hold_disp, &input.pipette_um)?;
    let g = d + step; // eq. 2
    let nd = equations::norm(&d);
    let alpha = equations::alpha(nd, p); // eq. 4
    let a = blend(alpha, &g); // eq. 3
    let out = ControllerOutput {
        assistance_um: a,
        assistance_position_um: input.pipette_um + a, // eq. 5
        force_n: equations::force(&a, p),             // eq. 6
        faults: Faults::NONE,
        alpha: Some(alpha),
        d_um: Some(d),
        nearest: Some(k),
        colour: Some(equations::colour(nd, p)),
        inputs_out_of_range: false,
    };
    (out.is_finite() && ideal.valid && nd.is_finite()).then_some(out)
}

/// The ablation the paper excluded: eq. 3 with α = 1, i.e. `A = β G`; colours by `‖d‖`.
pub struct GmmOnly {
    ideal: IdealPoints,
    params: AssistParams,
    track: Track,
}

impl GmmOnly {
    /// Validates the parameters and the model.
    pub fn new(g: GmmModel, p: AssistParams) -> Result<Self, PolicyError> {
        p.validate()?;
        g.validate()?;
        Ok(Self {
            ideal: IdealPoints::new(&g),
            params: p,
            track: Track::default(),
        })
    }
}

impl Controller for GmmOnly {
    fn name(&self) -> &'static str {
        "gmm_only"
    }

    fn reset(&mut self, first: &ControllerInput) {
        self.track.reset(first);
        self.ideal.valid = false;
    }

    fn step(&mut self, input: &ControllerInput) -> ControllerOutput {
        let (top0, hold0, step) = match self.track.begin(input) {
            Ok(v) => v,
            Err(out) => {
                self.ideal.valid = false;
                return out;
            }
        };
        let beta = self.params.beta;
        let out = gmm_output(
            &mut self.ideal,
            &self.params,
            input,
            &top0,
            &hold0,
            &step,
            |_, g| g * beta,
        );
        match out {
            Some(mut out) => {
                out.alpha = Some(ALPHA_MAX);
                out
            }
            None => {
                self.ideal.valid = false;
                internal_fault(input.pipette_um)
            }
        }
    }

    fn ideal_points_um(&self) -> &[Vec3] {
        self.ideal.shown()
    }

    fn params(&self) -> Option<&AssistParams> {
        Some(&self.params)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_range_is_mean_plus_minus_four_sigma_and_nan_is_outside() {
        let m = crate::synthetic_models(1).lstm;
        let r = InputRange::of(&m);
        let mean: [f32; 6] = std::array::from_fn(|i| m.input_norm.mean[i]);
        assert!(!r.outside(&mean));
        for i in 0..6 {
            let sd = m.input_norm.std[i];
            let mut x = mean;
            x[i] = mean[i] + 3.9 * sd;
            assert!(!r.outside(&x), "{i}");
            x[i] = mean[i] - 4.1 * sd;
            assert!(r.outside(&x), "{i}");
            x[i] = f32::NAN;
            assert!(r.outside(&x), "{i}");
        }
    }

    #[test]
    fn controllers_flag_steps_whose_network_inputs_left_the_training_range() {
        let models = crate::synthetic_models(1);
        let top = Vec3::new(0.0, 0.0, 67.0);
        let at = |cell: Vec3, p: Vec3| ControllerInput {
            t_s: 0.0,
            cell_top_um: cell,
            pipette_um: p,
            holding_um: Vec3::new(-150.0, 0.0, 0.0),
        };
        let mean = |m: &LstmModel, k: usize| {
            let n = &m.input_norm.mean;
            Vec3::new(f64::from(n[k]), f64::from(n[k + 1]), f64::from(n[k + 2]))
        };
        // (b) sees P_c^top(t) − P_c^top(0) and P_i − P_c^top(0): inside at the training means,
        // outside 300 µm above them
        let mb = &models.lstm_absolute;
        let (cell, rel) = (top + mean(mb, 0), top + mean(mb, 3));
        let mut b = LstmAbsolute::new(mb.clone(), AssistParams::default())
            .unwrap_or_else(|e| panic!("{e}"));
        b.reset(&at(top, rel));
        assert!(!b.step(&at(cell, rel)).inputs_out_of_range);
        let far = rel + Vec3::new(0.0, 0.0, 300.0);
        assert!(b.step(&at(cell, far)).inputs_out_of_range);
        // (c) sees the step ΔP_i: the mean step is inside, a 300 µm jump in one tick is not
        let mc = &models.lstm;
        let (cell, step) = (top + mean(mc, 0), mean(mc, 3));
        let mut c = GmmLstm::new(models.gmm.clone(), mc.clone(), AssistParams::default())
            .unwrap_or_else(|e| panic!("{e}"));
        c.reset(&at(top, top));
        assert!(!c.step(&at(cell, top + step)).inputs_out_of_range);
        let jump = top + step + Vec3::new(0.0, 0.0, 300.0);
        assert!(c.step(&at(cell, jump)).inputs_out_of_range);
        // no network, no flag
        assert!(!NoAssist::new().step(&at(cell, far)).inputs_out_of_range);
    }

    #[test]
    fn fault_flags_compose() {
        let mut f = Faults::default();
        assert!(f.is_empty() && f.contains(Faults::NONE));
        f.insert(Faults::NON_FINITE_INPUT);
        assert!(f.contains(Faults::NON_FINITE_INPUT) && !f.contains(Faults::NOT_RESET));
        let g = f | Faults::NOT_RESET;
        assert!(g.contains(Faults::NON_FINITE_INPUT | Faults::NOT_RESET));
        assert!(!g.contains(Faults::NON_FINITE_INTERNAL));
        assert_eq!(g, Faults(5));
    }

    #[test]
    fn fast_nearest_is_equations_nearest() {
        let mut state = 0x9E37_79B9_u32;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            f64::from(state) / f64::from(u32::MAX) * 2.0 - 1.0
        };
        let tie = Vec3::new(1.0, 2.0, 3.0);
        for scale in [1.0, 60.0, 1e-139, 1e-145, 1e-300, 1e139, 1e145, 1e300] {
            for trial in 0..200 {
                let mut means: Vec<Vec3> = (0..10)
                    .map(|_| Vec3::new(next(), next(), next()) * scale)
                    .collect();
                if trial % 4 == 0 {
                    // Equal distances: the first of equals wins in both.
                    means[3] = tie * scale;
                    means[7] = tie * scale;
                }
                let mut ideal = IdealPoints {
                    points: means.clone(),
                    means,
                    valid: false,
                };
                let top0 = Vec3::new(next(), next(), next()) * scale;
                let hold = Vec3::new(next(), next(), next()) * scale * 0.1;
                let pipette = if trial % 4 == 0 {
                    top0 + hold // equidistant from the two equal points
                } else {
                    Vec3::new(next(), next(), next()) * scale
                };
                let got = ideal.update(&top0, &hold, &pipette);
                let k = equations::nearest(&ideal.points, &pipette);
                assert_eq!(got.map(|(k, _)| k), k, "scale {scale}, trial {trial}");
                if let (Some((k, d)), true) = (got, ideal.valid) {
                    assert_eq!(d, ideal.points[k] - pipette);
                }
            }
        }
        let mut ideal = IdealPoints {
            points: vec![Vec3::zeros(); 2],
            means: vec![Vec3::zeros(), Vec3::new(f64::NAN, 0.0, 0.0)],
            valid: true,
        };
        assert_eq!(
            ideal
                .update(&Vec3::zeros(), &Vec3::zeros(), &Vec3::zeros())
                .map(|r| r.0),
            Some(0)
        );
        assert!(!ideal.valid);
        let nan = Vec3::repeat(f64::NAN);
        assert_eq!(ideal.update(&Vec3::zeros(), &Vec3::zeros(), &nan), None);
        let mut empty = IdealPoints {
            points: vec![],
            means: vec![],
            valid: false,
        };
        assert_eq!(
            empty.update(&Vec3::zeros(), &Vec3::zeros(), &Vec3::zeros()),
            None
        );
    }

    #[test]
    fn params_round_trip_and_validate() {
        let p = AssistParams::default();
        p.validate().unwrap();
        let s = serde_json::to_string(&p).unwrap();
        assert_eq!(serde_json::from_str::<AssistParams>(&s).unwrap(), p);
        for bad in [
            AssistParams {
                d1_um: f64::INFINITY,
                ..p.clone()
            },
            AssistParams {
                d2_um: -1.0,
                ..p.clone()
            },
            AssistParams {
                d3_um: 0.0,
                ..p.clone()
            },
            AssistParams {
                d2_um: 70.0,
                ..p.clone()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
