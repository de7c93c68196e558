//! One instance in the master: its inputs, outputs and observed values in
//! batches, input extrapolation and interpolation, and its saved states.

use crate::slave::Slave;
use crate::values::Batches;
use crate::values::Reads;
use crate::values::Signals;
use harness_host::fmu::FmiError;
use harness_host::fmu::Instance;

pub(crate) static ORDERS_ONE: [i32; 64] = [1; 64];

/// What the master keeps per Real input beside its batch: the value at the
/// previous communication point, the slope given for the current step, and
/// two facts fixed at construction.
#[derive(Debug, Default)]
pub(crate) struct RealInputs {
    pub(crate) prev: Vec<f64>,
    pub(crate) slope: Vec<f64>,
    /// Gauss-Seidel: the source of this input steps before this instance, so
    /// both ends of the step are known and the input is interpolated.
    pub(crate) src_before: Vec<bool>,
    /// The input and its source are continuous-time: only those are
    /// extrapolated or interpolated (a sampled, discrete signal jumps between
    /// samples, and a slope across a jump would be nonsense: a negative
    /// braking resistance, say).
    pub(crate) continuous: Vec<bool>,
}

/// What a step reads of an instance once it has stepped, in a scenario
/// without algebraic loops (with loops, and in the one ODE, it publishes its
/// outputs and the observed values are read apart, after the step).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum AfterStep {
    /// Its outputs and, in the same get, its observed values: nothing sets
    /// its inputs again before the step ends (no feedthrough).
    PublishObserve,
    /// Its outputs, which another instance reads before the feedthrough
    /// propagation publishes them again (with the observed values).
    Publish,
    /// Nothing: no instance reads its outputs before the feedthrough
    /// propagation publishes them again (with the observed values).
    Nothing,
}

/// One instance in the master, with its batched get/set lists.
pub(crate) struct Node<S: Slave = Instance> {
    pub(crate) name: String,
    pub(crate) inst: S,
    pub(crate) can_state: bool,
    pub(crate) can_interpolate: bool,
    /// Inputs, each with the signal slot it comes from; the buffers hold
    /// the values last set.
    pub(crate) inputs: Batches,
    /// The FMU holds the Real values of `inputs.real.buf`: none has been set
    /// otherwise since, and no state restored.
    pub(crate) inputs_known: bool,
    pub(crate) real_in: RealInputs,
    /// Outputs read by others, each with its signal slot, and observed
    /// values (recorded, bonds, ledgers), each with its observed slot.
    pub(crate) reads: Reads,
    /// Some output depends directly on an input (its feedthrough is
    /// propagated after each step).
    pub(crate) feedthrough: bool,
    /// What a step reads of it after it has stepped (no loops, not the one ODE).
    pub(crate) after_step: AfterStep,
    /// Whether `real_in.slope` was given to the FMU for the current step.
    pub(crate) slopes_applied: bool,
    /// State saved for a rollback (see [`Master::run_observed`]), with the inputs
    /// of the step before it (what the next step extrapolates from).
    pub(crate) saved: Option<S::State>,
    pub(crate) saved_prev_inputs: Vec<f64>,
    /// The algebraic loop this instance is in, if any.
    pub(crate) in_loop: Option<usize>,
    /// State saved around a loop's fixed-point sweeps (apart from `saved`,
    /// which holds the state at the start of the step for rollback).
    pub(crate) loop_saved: Option<S::State>,
}

impl<S: Slave> Node<S> {
    pub(crate) fn new(name: &str, inst: S, cs: &model_description::CoSimulation) -> Self {
        Node {
            name: name.to_string(),
            inst,
            can_state: cs.can_get_and_set_fmu_state.unwrap_or(false),
            can_interpolate: cs.can_interpolate_inputs.unwrap_or(false),
            inputs: Batches::default(),
            inputs_known: false,
            real_in: RealInputs::default(),
            reads: Reads::default(),
            feedthrough: false,
            after_step: AfterStep::Publish,
            slopes_applied: false,
            saved: None,
            saved_prev_inputs: Vec::new(),
            in_loop: None,
            loop_saved: None,
        }
    }

    /// Sets every input to its signal's value.
    pub(crate) fn exchange_in(&mut self, sig: &Signals) -> Result<(), FmiError> {
        self.inputs.set_from(&mut self.inst, sig)?;
        self.inputs_known = true;
        Ok(())
    }

    /// Whether this step gives the FMU input slopes: it can interpolate
    /// inputs, has Real ones, and the scenario extrapolates (`extrapolate`;
    /// Jacobi also needs a step before, `h_prev` > 0, to take a slope from).
    fn gives_slopes(&self, extrapolate: bool) -> bool {
        extrapolate && self.can_interpolate && !self.inputs.real.vr.is_empty()
    }

    /// The Real inputs now in `inputs.real.buf` to the FMU, unless it holds
    /// them already (bit for bit): only before fmi2SetRealInputDerivatives
    /// of the same inputs, which gives each its value, time and slope anew,
    /// so that the FMU is where the set would have left it.
    fn send_reals_before_slopes(&mut self, changed: bool) -> Result<(), FmiError> {
        if changed || !self.inputs_known {
            self.inputs.real.send(&mut self.inst)?;
            self.inputs_known = true;
        }
        Ok(())
    }

    fn set_slopes(&mut self) -> Result<(), FmiError> {
        let (real, r) = (&self.inputs.real, &self.real_in);
        match ORDERS_ONE.get(..real.vr.len()) {
            Some(o) => self.inst.set_real_input_derivatives(&real.vr, o, &r.slope),
            // More inputs than the constant table: a vector (not per step for
            // the bundled units, whose inputs are fewer).
            None => {
                let o = vec![1; real.vr.len()];
                self.inst.set_real_input_derivatives(&real.vr, &o, &r.slope)
            }
        }
    }

    /// Jacobi: the inputs at t; with `extrapolate`, where the FMU can
    /// interpolate, each Real input's slope from the previous communication
    /// point. A Real input the feedthrough propagation already set to its
    /// value at t is not set again (`send_reals_before_slopes`).
    pub(crate) fn exchange_in_jacobi(&mut self, sig: &Signals, h_prev: f64, extrapolate: bool) -> Result<(), FmiError> {
        self.slopes_applied = false;
        if !(self.gives_slopes(extrapolate) && h_prev > 0.0) {
            return self.exchange_in(sig);
        }
        let changed = self.inputs.real.load(&sig.reals);
        self.send_reals_before_slopes(changed)?;
        self.inputs.set_discrete_from(&mut self.inst, sig)?;
        let (real, r) = (&self.inputs.real, &mut self.real_in);
        for i in 0..real.vr.len() {
            r.slope[i] = if r.continuous[i] { (real.buf[i] - r.prev[i]) / h_prev } else { 0.0 };
        }
        self.slopes_applied = true;
        self.set_slopes()
    }

    /// Gauss-Seidel inputs: an input whose source has already stepped to t+h
    /// gets its value at t and the slope to its value at t+h (interpolation,
    /// where the FMU can interpolate inputs); the others are extrapolated as in
    /// Jacobi. Without interpolation, classic Gauss-Seidel: the newest value.
    pub(crate) fn exchange_in_gauss_seidel(
        &mut self,
        start: &Signals,
        sig: &Signals,
        h: f64,
        h_prev: f64,
        extrapolate: bool,
    ) -> Result<(), FmiError> {
        if !self.gives_slopes(extrapolate) {
            self.slopes_applied = false;
            return self.exchange_in(sig);
        }
        // Integers and Booleans: the newest values. Reals: see above. With
        // Integer or Boolean inputs, the Reals are first set to the newest
        // values too, as the FMU then sees them while it takes the discrete
        // ones (a unit may rebuild its step then).
        let discrete = self.inputs.has_discrete();
        if discrete {
            self.exchange_in(sig)?;
        }
        let (real, r) = (&mut self.inputs.real, &mut self.real_in);
        let mut changed = false;
        for i in 0..real.vr.len() {
            let s = real.slot[i];
            let (value, slope) = if !r.continuous[i] {
                (sig.reals[s], 0.0)
            } else if r.src_before[i] {
                (start.reals[s], (sig.reals[s] - start.reals[s]) / h)
            } else if h_prev > 0.0 {
                (sig.reals[s], (sig.reals[s] - r.prev[i]) / h_prev)
            } else {
                (sig.reals[s], 0.0)
            };
            changed |= value.to_bits() != real.buf[i].to_bits();
            real.buf[i] = value;
            r.slope[i] = slope;
        }
        self.send_reals_before_slopes(changed || discrete)?;
        self.slopes_applied = true;
        self.set_slopes()
    }

    pub(crate) fn remember_inputs(&mut self) {
        if self.real_in.prev.is_empty() {
            return;
        }
        self.real_in.prev.copy_from_slice(&self.inputs.real.buf);
    }

    /// Gets the outputs into the signal table.
    pub(crate) fn publish(&mut self, sig: &mut Signals) -> Result<(), FmiError> {
        self.reads.publish(&mut self.inst, sig, None)
    }

    /// Gets the outputs into the signal table and, in the same get, the
    /// observed values into `obs`.
    pub(crate) fn publish_observe(&mut self, sig: &mut Signals, obs: &mut [f64]) -> Result<(), FmiError> {
        self.reads.publish(&mut self.inst, sig, Some(obs))
    }

    pub(crate) fn observe(&mut self, obs: &mut [f64]) -> Result<(), FmiError> {
        self.reads.observe(&mut self.inst, obs)
    }

    pub(crate) fn save(&mut self) -> Result<(), FmiError> {
        self.saved_prev_inputs.clone_from(&self.real_in.prev);
        match self.saved.as_mut() {
            Some(s) => self.inst.update_state(s),
            None => {
                self.saved = Some(self.inst.get_state()?);
                Ok(())
            }
        }
    }

    pub(crate) fn restore(&mut self) -> Result<(), FmiError> {
        let s = self.saved.as_ref().expect("saved before restore");
        self.real_in.prev.clone_from(&self.saved_prev_inputs);
        // The restored FMU holds the inputs of the saved state.
        self.inputs_known = false;
        self.inst.set_state(s)
    }

    pub(crate) fn save_loop(&mut self) -> Result<(), FmiError> {
        match self.loop_saved.as_mut() {
            Some(s) => self.inst.update_state(s),
            None => {
                self.loop_saved = Some(self.inst.get_state()?);
                Ok(())
            }
        }
    }

    pub(crate) fn restore_loop(&mut self) -> Result<(), FmiError> {
        let s = self.loop_saved.as_ref().expect("saved before restore");
        self.inputs_known = false;
        self.inst.set_state(s)
    }
}
