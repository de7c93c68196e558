//! One instance in the master: its inputs, outputs and observed values in
//! batches, input extrapolation and interpolation, and its saved states.

use crate::slave::Slave;
use crate::values::Batches;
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

/// One instance in the master, with its batched get/set lists.
pub(crate) struct Node<S: Slave = Instance> {
    pub(crate) name: String,
    pub(crate) inst: S,
    pub(crate) can_state: bool,
    pub(crate) can_interpolate: bool,
    /// Inputs, each with the signal slot it comes from.
    pub(crate) inputs: Batches,
    pub(crate) real_in: RealInputs,
    /// Outputs read by others, each with its signal slot.
    pub(crate) outputs: Batches,
    /// Observed values (recorded, bonds, ledgers), each with its observed slot.
    pub(crate) observed: Batches,
    /// Some output read by another instance depends directly on an input.
    pub(crate) feedthrough: bool,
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
            real_in: RealInputs::default(),
            outputs: Batches::default(),
            observed: Batches::default(),
            feedthrough: false,
            slopes_applied: false,
            saved: None,
            saved_prev_inputs: Vec::new(),
            in_loop: None,
            loop_saved: None,
        }
    }

    pub(crate) fn exchange_in(&mut self, sig: &Signals) -> Result<(), FmiError> {
        self.inputs.set_from(&mut self.inst, sig)
    }

    /// Input slopes from the previous communication point.
    pub(crate) fn extrapolate(&mut self, h_prev: f64) -> Result<(), FmiError> {
        self.slopes_applied = false;
        let real = &self.inputs.real;
        if real.vr.is_empty() || !self.can_interpolate || h_prev <= 0.0 {
            return Ok(());
        }
        self.slopes_applied = true;
        let r = &mut self.real_in;
        for i in 0..real.vr.len() {
            r.slope[i] = if r.continuous[i] { (real.buf[i] - r.prev[i]) / h_prev } else { 0.0 };
        }
        let orders = ORDERS_ONE.get(..real.vr.len());
        match orders {
            Some(o) => self.inst.set_real_input_derivatives(&real.vr, o, &r.slope),
            None => {
                let o = vec![1; real.vr.len()];
                self.inst.set_real_input_derivatives(&real.vr, &o, &r.slope)
            }
        }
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
        if !(extrapolate && self.can_interpolate) || self.inputs.real.vr.is_empty() {
            self.slopes_applied = false;
            return self.exchange_in(sig);
        }
        // Integers and Booleans: the newest values. Reals: see above.
        self.exchange_in(sig)?;
        let (real, r) = (&mut self.inputs.real, &mut self.real_in);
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
            real.buf[i] = value;
            r.slope[i] = slope;
        }
        self.inst.set_real(&real.vr, &real.buf)?;
        self.slopes_applied = true;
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

    pub(crate) fn remember_inputs(&mut self) {
        self.real_in.prev.copy_from_slice(&self.inputs.real.buf);
    }

    pub(crate) fn publish(&mut self, sig: &mut Signals) -> Result<(), FmiError> {
        self.outputs.get_into(&mut self.inst, sig)
    }

    pub(crate) fn observe(&mut self, obs: &mut [f64]) -> Result<(), FmiError> {
        self.observed.observe_into(&mut self.inst, obs)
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
        self.inst.set_state(s)
    }
}
