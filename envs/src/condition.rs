//! The paper's experimental conditions and the controller each one runs.

use microassist_policies::{
    AssistParams, Controller, GmmLstm, GmmLstmSafe, GmmOnly, LstmAbsolute, ModelSet,
};
use std::fmt;
use std::str::FromStr;
use std::sync::{Arc, Mutex, PoisonError, RwLock};

use serde::{Deserialize, Serialize};

use crate::{DeviceKind, EnvError};

/// An experimental condition (paper V-A, plus the excluded GMM-only ablation and, beyond the
/// paper, the cell-aware `c_safe`): which device the person holds and which assistance runs.
/// Spelled `a`, `b`, `c`, `gmm_only`, `c_safe` in scenario files, reports and on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Condition {
    /// (a) the conventional joystick, no assistance.
    A,
    /// (b) LSTM-only absolute assistance on the haptic device.
    B,
    /// (c) GMM + LSTM spatiotemporal assistance on the haptic device (the paper's system).
    C,
    /// GMM-only assistance (eq. 3 with α = 1, A = βG) on the haptic device, which the paper
    /// tried and excluded.
    GmmOnly,
    /// Beyond the paper, **not** the paper's system: (c) with `P_A(t)` replaced by the point
    /// along the route around the cell wherever the straight segment from the tip to (c)'s
    /// `P_A(t)` would cross the cell outline plus `CROSSING_MARGIN_UM`
    /// (`microassist_policies::GmmLstmSafe`), on the haptic device.
    #[cfg_attr(feature = "clap", value(name = "c_safe"))]
    CSafe,
    /// An assistance policy the caller supplies (a Python function through the `microassist`
    /// package, or any [`ExternalFactory`]) on the haptic device, run against each model set
    /// like (b)/(c); its controllers come from the factory installed by [`with_external`].
    /// Not offered on the command line (nothing there supplies a policy).
    #[cfg_attr(feature = "clap", value(skip))]
    External,
}

/// Builds the controller of condition [`Condition::External`] for one task from the task's
/// model set (if the run has models) and the scenario's assistance parameters.
pub type ExternalFactory =
    dyn Fn(Option<&ModelSet>, &AssistParams) -> Result<Box<dyn Controller>, EnvError> + Send + Sync;

/// The factory [`Condition::controller`] uses for [`Condition::External`] while a
/// [`with_external`] call runs. A process-wide slot rather than an argument: the runner, its
/// sensitivity runs and the batch runner all build controllers from the condition alone, so an
/// external policy reaches every one of them without a second code path.
static EXTERNAL: RwLock<Option<Arc<ExternalFactory>>> = RwLock::new(None);
/// Held for the whole of a [`with_external`] call, so two callers cannot swap each other's
/// factory mid-run (they run one after the other).
static EXTERNAL_SCOPE: Mutex<()> = Mutex::new(());

/// Runs `run` with `factory` building the controllers of [`Condition::External`]; the slot is
/// emptied again afterwards (also when `run` panics). Concurrent calls run one after the other.
pub fn with_external<R>(factory: Arc<ExternalFactory>, run: impl FnOnce() -> R) -> R {
    struct Clear;
    impl Drop for Clear {
        fn drop(&mut self) {
            *EXTERNAL.write().unwrap_or_else(PoisonError::into_inner) = None;
        }
    }
    let _scope = EXTERNAL_SCOPE
        .lock()
        .unwrap_or_else(PoisonError::into_inner);
    *EXTERNAL.write().unwrap_or_else(PoisonError::into_inner) = Some(factory);
    let _clear = Clear;
    run()
}

impl Condition {
    /// All conditions, in report order.
    pub const ALL: [Condition; 6] = [
        Self::A,
        Self::B,
        Self::C,
        Self::GmmOnly,
        Self::CSafe,
        Self::External,
    ];

    /// The name used in files, reports and on the command line: `a`, `b`, `c`, `gmm_only`,
    /// `c_safe`, `external`.
    pub fn name(self) -> &'static str {
        match self {
            Self::A => "a",
            Self::B => "b",
            Self::C => "c",
            Self::GmmOnly => "gmm_only",
            Self::CSafe => "c_safe",
            Self::External => "external",
        }
    }

    /// Parses a name as written by [`Condition::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The device of the condition in the paper: the joystick for (a), the haptic device else.
    pub fn device(self) -> DeviceKind {
        if self == Self::A {
            DeviceKind::Joystick
        } else {
            DeviceKind::Haptic
        }
    }

    /// Whether the condition is beyond the paper (not one the paper ran or tried): `c_safe`, and
    /// a caller's `external` policy. Reports mark these.
    pub fn beyond_paper(self) -> bool {
        matches!(self, Self::CSafe | Self::External)
    }

    /// Whether the condition needs trained models.
    pub fn needs_models(self) -> bool {
        self != Self::A
    }

    /// Builds the condition's controller (`None` for (a)) from `models` with `params`.
    pub fn controller(
        self,
        models: Option<&ModelSet>,
        params: &AssistParams,
    ) -> Result<Option<Box<dyn Controller>>, EnvError> {
        let needs = || {
            models.ok_or_else(|| {
                crate::error::invalid(
                    "<command line>",
                    "models",
                    format!("condition {self} needs --models DIR"),
                )
            })
        };
        let p = params.clone();
        Ok(Some(match self {
            Self::A => return Ok(None),
            Self::External => {
                let factory = EXTERNAL
                    .read()
                    .unwrap_or_else(PoisonError::into_inner)
                    .clone()
                    .ok_or_else(|| {
                        crate::error::invalid(
                            "<condition>",
                            "condition",
                            "condition external needs a policy from the caller \
                             (microassist.bench in Python)",
                        )
                    })?;
                factory(models, params)?
            }
            Self::B => Box::new(LstmAbsolute::new(needs()?.lstm_absolute.clone(), p)?),
            Self::C => {
                let m = needs()?;
                Box::new(GmmLstm::new(m.gmm.clone(), m.lstm.clone(), p)?)
            }
            Self::GmmOnly => Box::new(GmmOnly::new(needs()?.gmm.clone(), p)?),
            Self::CSafe => {
                let m = needs()?;
                Box::new(GmmLstmSafe::new(m.gmm.clone(), m.lstm.clone(), p)?)
            }
        }))
    }
}

impl fmt::Display for Condition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Condition {
    type Err = EnvError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_name(s).ok_or_else(|| {
            crate::error::invalid(
                "<condition>",
                "condition",
                format!("`{s}` is not a condition (a, b, c, gmm_only, c_safe, external)"),
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Detail, TaskSpec, default_operators, find_operator, run_task};
    use microassist_policies::synthetic_models;

    #[test]
    fn every_condition_builds_and_runs_a_short_task() {
        let models = synthetic_models(1);
        let op = find_operator(&default_operators(), "C").unwrap();
        for c in [
            Condition::A,
            Condition::B,
            Condition::C,
            Condition::GmmOnly,
            Condition::CSafe,
        ] {
            assert_eq!(Condition::from_name(c.name()), Some(c));
            assert_eq!(c.to_string().parse::<Condition>().ok(), Some(c));
            let mut ctl = c
                .controller(Some(&models), &AssistParams::default())
                .unwrap();
            let spec = TaskSpec {
                time_limit_s: 4.0,
                ..TaskSpec::new(op.clone(), c.device(), 150.0, 2)
            };
            let out = run_task(
                &spec,
                ctl.as_deref_mut().map(|b| b as &mut dyn Controller),
                Detail::Samples,
            )
            .unwrap();
            assert_eq!(out.samples.len(), 101, "t = 0 plus 100 ticks");
            assert_eq!(out.outputs.len(), if c == Condition::A { 0 } else { 100 });
            assert!(out.outputs.iter().all(|o| o.force_n.norm() <= 0.8 + 1e-12));
        }
        assert!(
            Condition::B
                .controller(None, &AssistParams::default())
                .is_err()
        );
    }
}
