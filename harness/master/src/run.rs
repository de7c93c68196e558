//! The run: macro steps to the stop time, with rollback from checkpoints,
//! the adaptive step's energy control, and the recorded rows.

use crate::observer::{self, Observer};
use crate::{Checkpoint, Coupling, Master, MasterError, RunResult, Slave, CHECKPOINT_STEPS};
use harness_host::fmu::StepResult;
use harness_system::scenario::Algorithm;
use std::time::Instant;

impl<'s, S: Slave> Master<'s, S> {
    /// Back to the last checkpoint (every FMU's state, the signal table and
    /// the observed values saved there), then the steps taken since, again:
    /// restored to the same states and given the same inputs, the FMUs
    /// repeat them. The run is then where it was before the step that failed.
    fn roll_back(&mut self, checkpoint: &Checkpoint, coupling: Coupling) -> Result<(), MasterError> {
        for n in &mut self.nodes {
            n.restore()?;
        }
        self.sig.clone_from(&checkpoint.sig);
        self.obs.clone_from(&checkpoint.obs);
        for &(t, h, h_prev) in &checkpoint.since {
            self.note_step_start();
            self.apply_inputs(t)?;
            if self.step(t, h, h_prev, coupling)? == StepResult::Discard {
                let who = self.discarded_by.map_or("an instance".to_string(), |i| self.nodes[i].name.clone());
                return Err(MasterError::Coupling(format!(
                    "{who} returned fmi2Discard for the step from t = {t} s of {h} s when it was repeated from the state \
                     saved before it, though it had accepted that step: the FMU does not repeat a step from a restored state"
                )));
            }
            self.observe_after_step()?;
        }
        Ok(())
    }

    /// Runs to the stop time, the recorded rows kept in the result's
    /// `times` and `rows`. `progress` is called with the fraction done.
    pub fn run(&mut self, progress: impl FnMut(f64)) -> Result<RunResult, MasterError> {
        let mut kept = observer::Kept { times: Vec::new(), rows: Vec::new(), progress };
        let mut result = self.run_observed(&mut kept)?;
        result.times = kept.times;
        result.rows = kept.rows;
        Ok(result)
    }

    /// Runs to the stop time, each recorded row (time, values in the order
    /// of `columns`) handed to `observer` as it comes; the result's
    /// `times`/`rows` stay empty: results go to disk during the run.
    pub fn run_observed(&mut self, observer: &mut dyn Observer) -> Result<RunResult, MasterError> {
        let started = Instant::now();
        let s = self.scenario;
        let e = &s.experiment;
        let adaptive = e.algorithm == Algorithm::Adaptive;
        let coupling = Coupling::of(e.algorithm);
        let rollback = self.all_can_state();
        if adaptive && s.bonds.is_empty() {
            return Err(MasterError::Coupling(format!(
                "{}: the adaptive algorithm needs power bonds ([[bonds]]) to measure the energy defect",
                s.path.display()
            )));
        }
        let h_min = e.min_step.unwrap_or(e.step * 1e-3);
        let h_max = e.max_step.unwrap_or(e.step * 100.0);
        let mut result = RunResult {
            columns: s.record.iter().map(|p| p.name.clone()).collect(),
            order: self.gs_order.iter().map(|&i| self.nodes[i].name.clone()).collect(),
            ..Default::default()
        };
        let mut bond_energy = vec![(0.0, 0.0, 0.0); s.bonds.len()];
        let mut bond_defect_abs = vec![0.0; s.bonds.len()];
        self.observe()?;
        let mut row = Vec::new();
        let mut record_row = |m: &Master<S>, observer: &mut dyn Observer, t: f64| -> Result<(), MasterError> {
            let values = if m.record_in_order {
                &m.obs[..m.record_slots.len()]
            } else {
                row.clear();
                row.extend(m.record_slots.iter().map(|&k| m.obs[k]));
                &row[..]
            };
            observer.row(t, values).map_err(|source| MasterError::Results { t, source })
        };
        record_row(self, observer, e.start)?;
        let mut t = e.start;
        let mut h = e.step;
        let mut h_prev = 0.0;
        // Rollback (a discarded or, adaptive, a rejected step): the states
        // are saved at a checkpoint, before every step when adaptive (where
        // rejections are common), else every CHECKPOINT_STEPS steps, and the
        // steps since are repeated after the restore (`roll_back`). Saving
        // every FMU's state before each fixed step cost a tenth of the loop.
        let checkpoint_every = if adaptive { 1 } else { CHECKPOINT_STEPS };
        let mut checkpoint =
            Checkpoint { sig: self.sig.clone(), obs: self.obs.clone(), since: Vec::with_capacity(checkpoint_every) };
        let mut checkpointed = false;
        // The bonds' energies over the current step (reused: no allocation per step).
        let mut energies = Vec::with_capacity(s.bonds.len());
        let eps = 1e-12 * e.stop.abs().max(1.0);
        // Fixed steps land on the grid start + k step exactly (no accumulated
        // rounding, no sliver step at the end); after a discarded step the
        // grid intervals are crossed in the halved sub-steps from then on.
        let mut grid_k: u64 = 0;
        let mut retry_limit = f64::INFINITY;
        let mut output = OutputSchedule { start: e.start, stop: e.stop, interval: e.output_interval, next: 1, eps };
        let max_steps = e.max_steps();
        while t < e.stop - eps {
            if result.steps + result.rejected + result.retried >= max_steps {
                return Err(MasterError::Coupling(format!(
                    "{}: stopped at t = {t} s after {max_steps} steps, the limit (raise it with --max-steps N or experiment.max_steps)",
                    s.path.display()
                )));
            }
            let t_grid = (e.start + (grid_k + 1) as f64 * e.step).min(e.stop);
            let h_try = if adaptive { h.min(e.stop - t) } else { (t_grid - t).min(retry_limit) };
            if rollback && (!checkpointed || checkpoint.since.len() >= checkpoint_every) {
                self.save_all()?;
                checkpoint.sig.clone_from(&self.sig);
                checkpoint.obs.clone_from(&self.obs);
                checkpoint.since.clear();
                checkpointed = true;
            }
            self.note_step_start();
            self.apply_inputs(t)?;
            match self.step(t, h_try, h_prev, coupling)? {
                StepResult::Discard => {
                    if !rollback {
                        return Err(self.unretriable_discard(t, h_try));
                    }
                    if h_try / 2.0 < h_min {
                        return Err(MasterError::Coupling(format!(
                            "fmi2Discard at t = {t} s even with a step of {h_try} s (minimum {h_min} s)"
                        )));
                    }
                    self.roll_back(&checkpoint, coupling)?;
                    result.retried += 1;
                    h = h_try / 2.0;
                    retry_limit = h_try / 2.0;
                    continue;
                }
                StepResult::Ok => {}
            }
            self.observe_after_step()?;
            self.bond_energies(h_try, &mut energies);
            if adaptive {
                // The step's defect relative to the energy the bond carried
                // over it, but no less than the bond's mean power so far
                // times the step: where the power passes through zero the
                // defect is small in absolute terms, and a purely relative
                // measure would spend steps there for nothing.
                let err = energy_error(&energies, &bond_energy, t - e.start, h_try, e.energy_tolerance);
                if err > 1.0 && h_try > h_min && rollback {
                    self.roll_back(&checkpoint, coupling)?;
                    result.rejected += 1;
                    h = (h_try * (0.9 / err.sqrt()).max(0.2)).max(h_min);
                    continue;
                }
                let factor = if err > 0.0 { (0.9 / err.sqrt()).clamp(0.2, 2.0) } else { 2.0 };
                h = (h_try * factor).clamp(h_min, h_max);
            }
            for (k, &(ea, eb)) in energies.iter().enumerate() {
                bond_defect_abs[k] += (ea + eb).abs();
                bond_energy[k].0 += ea;
                bond_energy[k].1 += eb;
                bond_energy[k].2 += 0.5 * (ea.abs() + eb.abs());
            }
            let t_step = t;
            if !adaptive && t + h_try >= t_grid - eps {
                // The reduced step after a discard is kept: the FMU refused
                // the longer one, and asking again each interval costs steps.
                t = t_grid;
                grid_k += 1;
            } else {
                t += h_try;
            }
            if rollback {
                checkpoint.since.push((t_step, h_try, h_prev));
            }
            h_prev = h_try;
            result.steps += 1;
            // --output-interval: a row at each multiple of it (the first
            // communication point at or after it) and at the stop.
            if output.due(t) {
                record_row(self, observer, t)?;
            }
            observer.progress((t - e.start) / (e.stop - e.start));
        }
        for n in &mut self.nodes {
            n.inst.terminate()?;
        }
        result.bond_energy =
            s.bonds.iter().zip(bond_energy).map(|(b, (a, bb, c))| (b.name.clone(), a, bb, c)).collect();
        result.bond_defect_abs = bond_defect_abs;
        self.finish(&mut result);
        result.wall_seconds = started.elapsed().as_secs_f64();
        Ok(result)
    }

    /// The run's totals that the master kept: the ledgers and the loops.
    fn finish(&self, result: &mut RunResult) {
        result.ledger = self
            .ledger_slots
            .iter()
            .map(|l| {
                let sum = |v: &[usize]| v.iter().map(|&k| self.obs[k]).sum::<f64>();
                (l.name.clone(), sum(&l.injected), sum(&l.stored), sum(&l.dissipated))
            })
            .collect();
        result.loops = self.loops.iter().map(|l| l.name.clone()).collect();
        result.loop_solves = self.loop_solves;
        result.loop_iterations = self.loop_iterations;
        result.loop_max_iterations = self.loop_max_iterations;
        result.one_ode = self.one_ode.as_ref().map(|o| o.counts());
    }

    /// A discarded step that cannot be retried: some FMU cannot restore its state.
    fn unretriable_discard(&self, t: f64, h_try: f64) -> MasterError {
        let who = self.discarded_by.map_or("an instance".to_string(), |i| self.nodes[i].name.clone());
        let stateless: Vec<&str> = self.nodes.iter().filter(|n| !n.can_state).map(|n| n.name.as_str()).collect();
        MasterError::Coupling(format!(
            "{who} returned fmi2Discard for the step from t = {t} s of {h_try} s, and the step cannot be retried with a smaller one: \
             {} cannot restore {} state (canGetAndSetFMUstate is not \"true\"). Use a smaller experiment.step",
            stateless.join(", "),
            if stateless.len() == 1 { "its" } else { "their" }
        ))
    }
}

/// The adaptive step's error: the largest bond defect over the step,
/// relative to the energy the bond carried over it, but no less than the
/// bond's mean power so far times the step (where the power passes through
/// zero the defect is small in absolute terms, and a purely relative
/// measure would spend steps there for nothing), over the tolerance.
fn energy_error(energies: &[(f64, f64)], carried: &[(f64, f64, f64)], elapsed: f64, h: f64, tolerance: f64) -> f64 {
    let mut err: f64 = 0.0;
    for (k, &(ea, eb)) in energies.iter().enumerate() {
        let mean_power = if elapsed > 0.0 { carried[k].2 / elapsed } else { 0.0 };
        let scale = (0.5 * (ea.abs() + eb.abs())).max(h * mean_power);
        if scale > 0.0 {
            err = err.max((ea + eb).abs() / (tolerance * scale));
        }
    }
    err
}

/// `--output-interval`: a row at each multiple of it (the first
/// communication point at or after it) and at the stop; without it, a row
/// at every communication point.
struct OutputSchedule {
    start: f64,
    stop: f64,
    interval: Option<f64>,
    /// The next multiple of the interval to record at.
    next: u64,
    eps: f64,
}

impl OutputSchedule {
    fn due(&mut self, t: f64) -> bool {
        let Some(dt) = self.interval else { return true };
        let tol = 1e-9 * dt;
        let due = t >= self.start + self.next as f64 * dt - tol || t >= self.stop - self.eps;
        while self.start + self.next as f64 * dt <= t + tol {
            self.next += 1;
        }
        due
    }
}
