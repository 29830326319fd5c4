//! The paper's force and display rules applied to an assistance vector that something other
//! than the paper's controllers chose ([`AssistRules`]), and a [`Controller`] that asks a policy
//! for that vector each tick ([`ExternalController`]) — how an RL agent in the assistance env
//! and a bring-your-own policy in the benchmark reach the operator exactly as (b)/(c) do.
//!
//! Given `A(t)` (µm) at the controller input of the tick: the force is eq. 6, `F = f(A)` with the
//! scenario's `f_max`, `d3`; the display shows `P_A = P_i + A` (eq. 5); with a GMM the ideal
//! points are eq. 1 at this tick, the nearest one is highlighted and the colour is the band of
//! `‖d‖` to it (the GMM-only controller computes these, so they are the same numbers (c) shows).
//! Without a GMM nothing but `P_A` is drawn (as for (b)). A non-finite `A` gives the fault output
//! (no force, nothing displayed beyond `P_A = P_i`).

use microassist_policies::{
    AssistParams, Controller, ControllerInput, ControllerOutput, Faults, GmmModel, GmmOnly,
    equations,
};

use crate::{EnvError, Vec3};

/// What a policy choosing `A(t)` sees each tick: the controllers' input, and, with a GMM, the
/// ideal points of eq. 1 at this tick and the index of the one nearest the pipette.
#[derive(Clone, Copy, Debug)]
pub struct PolicyInput<'a> {
    /// The controllers' input (tracked cell top, encoder pipette and holding positions, µm).
    pub input: &'a ControllerInput,
    /// The ideal points `S_i^ideal(t)`, µm (empty without a GMM).
    pub ideal_points_um: &'a [Vec3],
    /// Index of the ideal point nearest `P_i`, if any.
    pub nearest: Option<usize>,
}

/// The paper's force and display rules for an externally chosen `A(t)` (module docs).
pub struct AssistRules {
    params: AssistParams,
    gmm: Option<GmmOnly>,
    /// The GMM's output for the current tick (eq. 1, d, nearest, colour), from [`Self::observe`].
    gmm_out: Option<ControllerOutput>,
}

impl AssistRules {
    /// Rules with `params`; `gmm` adds the ideal points, the nearest point and the colour band.
    pub fn new(params: AssistParams, gmm: Option<GmmModel>) -> Result<Self, EnvError> {
        params
            .validate()
            .map_err(|e| crate::error::invalid("<assistance>", "assistance", e.to_string()))?;
        let gmm = match gmm {
            Some(g) => Some(GmmOnly::new(g, params.clone())?),
            None => None,
        };
        Ok(Self {
            params,
            gmm,
            gmm_out: None,
        })
    }

    /// The parameters (`f_max`, `d3` of eq. 6; d2 is the displayed spread).
    pub fn params(&self) -> &AssistParams {
        &self.params
    }

    /// Start of assistance (t = 0).
    pub fn reset(&mut self, first: &ControllerInput) {
        if let Some(g) = self.gmm.as_mut() {
            g.reset(first);
        }
        self.gmm_out = None;
    }

    /// Computes this tick's ideal points and nearest point from `input`; call once per tick,
    /// before [`Self::apply`].
    pub fn observe<'a>(&'a mut self, input: &'a ControllerInput) -> PolicyInput<'a> {
        self.gmm_out = self.gmm.as_mut().map(|g| g.step(input));
        PolicyInput {
            input,
            ideal_points_um: self.ideal_points_um(),
            nearest: self.gmm_out.and_then(|o| o.nearest),
        }
    }

    /// The ideal points of the current tick (empty without a GMM).
    pub fn ideal_points_um(&self) -> &[Vec3] {
        self.gmm.as_ref().map_or(&[], |g| g.ideal_points_um())
    }

    /// The output for assistance vector `a_um` at `input` (the tick [`Self::observe`] saw).
    pub fn apply(&self, input: &ControllerInput, a_um: &Vec3) -> ControllerOutput {
        if !a_um.iter().all(|v| v.is_finite()) || !input.is_finite() {
            return ControllerOutput::idle(input.pipette_um, Faults::NON_FINITE_INPUT);
        }
        let g = self.gmm_out.filter(|o| o.faults.is_empty());
        ControllerOutput {
            assistance_um: *a_um,
            assistance_position_um: input.pipette_um + a_um, // eq. 5
            force_n: equations::force(a_um, &self.params),   // eq. 6
            faults: Faults::NONE,
            alpha: None,
            d_um: g.and_then(|o| o.d_um),
            nearest: g.and_then(|o| o.nearest),
            colour: g.and_then(|o| o.colour),
            inputs_out_of_range: false,
        }
    }

    /// The output for a force chosen directly, N: clamped to `f_max` (a non-finite force is no
    /// force); the display shows the `A` that eq. 6 maps onto it in its linear range,
    /// `A = F d3 / f_max`, with the GMM's nearest point and colour.
    pub fn apply_force(&self, input: &ControllerInput, force_n: &Vec3) -> ControllerOutput {
        if !force_n.iter().all(|v| v.is_finite()) {
            return ControllerOutput::idle(input.pipette_um, Faults::NON_FINITE_INPUT);
        }
        let f_max = self.params.f_max_n;
        let f = equations::clamp_norm(*force_n, f_max);
        let out = self.apply(input, &(f * (self.params.d3_um / f_max)));
        if !out.faults.is_empty() {
            // A faulty input: the idle output, no force.
            return out;
        }
        ControllerOutput { force_n: f, ..out }
    }
}

/// A controller whose `A(t)` comes from a policy (a closure) under [`AssistRules`]: the
/// condition [`crate::Condition::External`] of a benchmark. The policy is called once per tick,
/// after `reset` once per task; what it returns goes through the paper's force and display rules.
pub struct ExternalController<P> {
    rules: AssistRules,
    policy: P,
}

impl<P: FnMut(&PolicyInput<'_>) -> Vec3 + Send> ExternalController<P> {
    /// A controller with `rules` asking `policy` for `A(t)`, µm.
    pub fn new(rules: AssistRules, policy: P) -> Self {
        Self { rules, policy }
    }
}

impl<P: FnMut(&PolicyInput<'_>) -> Vec3 + Send> Controller for ExternalController<P> {
    fn name(&self) -> &'static str {
        "external"
    }

    fn reset(&mut self, first: &ControllerInput) {
        self.rules.reset(first);
    }

    fn step(&mut self, input: &ControllerInput) -> ControllerOutput {
        let seen = self.rules.observe(input);
        let a = (self.policy)(&seen);
        self.rules.apply(input, &a)
    }

    fn ideal_points_um(&self) -> &[Vec3] {
        self.rules.ideal_points_um()
    }

    fn params(&self) -> Option<&AssistParams> {
        Some(self.rules.params())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Condition, Detail, TaskSpec, default_operators, find_operator, run_task};
    use microassist_policies::synthetic_models;

    /// A policy that returns what (c)'s own controller computes reproduces (c)'s episode bit for
    /// bit: the rules are the controller's eqs. 5, 6, colour and ideal points.
    #[test]
    fn external_controller_returning_cs_vector_reproduces_condition_c() {
        let models = synthetic_models(3);
        let op = find_operator(&default_operators(), "D").unwrap();
        let spec = TaskSpec {
            time_limit_s: 6.0,
            ..TaskSpec::new(op, Condition::C.device(), 150.0, 5)
        };
        let params = AssistParams::default();
        let mut c = Condition::C
            .controller(Some(&models), &params)
            .unwrap()
            .unwrap();
        let reference = run_task(&spec, Some(c.as_mut()), Detail::Samples).unwrap();
        let mut inner = Condition::C
            .controller(Some(&models), &params)
            .unwrap()
            .unwrap();
        let mut started = false;
        let rules = AssistRules::new(params.clone(), Some(models.gmm.clone())).unwrap();
        let mut ext = ExternalController::new(rules, move |p: &PolicyInput<'_>| {
            if !started {
                inner.reset(p.input);
                started = true;
            }
            inner.step(p.input).assistance_um
        });
        let out = run_task(&spec, Some(&mut ext), Detail::Samples).unwrap();
        assert_eq!(out.samples, reference.samples);
        let mut m = out.metrics.clone();
        // the external controller has no network to be out of its range
        m.out_of_distribution_ticks = reference.metrics.out_of_distribution_ticks;
        assert_eq!(m, reference.metrics);
        for (a, b) in out.outputs.iter().zip(&reference.outputs) {
            assert_eq!(a.force_n, b.force_n);
            assert_eq!(a.colour, b.colour);
            assert_eq!(a.nearest, b.nearest);
        }
    }

    #[test]
    fn rules_bound_the_force_and_refuse_non_finite_vectors() {
        let rules = AssistRules::new(AssistParams::default(), None).unwrap();
        let input = ControllerInput {
            t_s: 0.0,
            cell_top_um: Vec3::new(0.0, 0.0, 60.0),
            pipette_um: Vec3::new(40.0, 0.0, 200.0),
            holding_um: Vec3::new(-140.0, 0.0, 0.0),
        };
        let o = rules.apply(&input, &Vec3::new(1e6, -1e6, 0.0));
        assert!(o.force_n.norm() <= 0.8);
        assert!((o.force_n.norm() - 0.8).abs() < 1e-12);
        assert_eq!(o.colour, None, "no GMM, no colour");
        let o = rules.apply(&input, &Vec3::new(f64::NAN, 0.0, 0.0));
        assert_eq!(o.force_n, Vec3::zeros());
        assert!(!o.faults.is_empty());
        let o = rules.apply_force(&input, &Vec3::new(3.0, 0.0, 0.0));
        assert_eq!(o.force_n, Vec3::new(0.8, 0.0, 0.0));
        assert_eq!(o.assistance_um, Vec3::new(10.0, 0.0, 0.0));
        // A force beside a non-finite input is no force.
        let bad = ControllerInput {
            pipette_um: Vec3::new(f64::NAN, 0.0, 0.0),
            ..input
        };
        let o = rules.apply_force(&bad, &Vec3::new(0.5, 0.0, 0.0));
        assert_eq!(o.force_n, Vec3::zeros());
        assert!(!o.faults.is_empty());
    }
}
