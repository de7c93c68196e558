//! The replay's communication step by convergence: the model run at a
//! step and at half of it, the step halved while they differ by more than a
//! tenth of the noise floor; for the declared model ([`Conditioned`]'s
//! `converge_declared`) and for the best model found
//! ([`Conditioned::converge_best`]).

use super::Conditioned;
use crate::diagnose::evaluate::{refine_settings, sampled, settings_of, value_of, Context, Evaluator, Replay};
use crate::diagnose::select::BestModel;
use crate::diagnose::{
    error, DiagnoseError, Options, Selected, Sensor, Setting, StepCheck, MAX_CONVERGENCE_DIVISION, STEP_LOSS_SHARE,
};
use harness_system::scenario::Overrides;

impl Conditioned {
    /// The step by convergence on the record's own channels: the run at h
    /// against the run at h/2, halved until they differ by at most a tenth
    /// of the noise floor (a unit that switches, a stick-slip, needs a step
    /// that its drive's frequency alone does not tell).
    pub(super) fn converge_declared(&mut self) -> Result<(), DiagnoseError> {
        if self.driving.is_empty() {
            return Ok(());
        }
        let sampled_run = |o: &Overrides| -> Result<Vec<Vec<f64>>, DiagnoseError> {
            let r = Evaluator::load(&self.scenario_path, &Replay { overrides: o.clone(), orbits: None })?.run(&[])?;
            sampled(&r, &self.channels, &self.times, None)
        };
        let mut coarse = sampled_run(&self.replay.overrides)?;
        let mut checks = Vec::new();
        while self.step_division < MAX_CONVERGENCE_DIVISION {
            let fine_tables = self.plan.tables(0.5 * self.step, "_half_step")?;
            let fine = sampled_run(&fine_tables.overrides)?;
            let diff = step_difference(&coarse, &fine, &self.meas);
            checks.push(StepCheck { model: "declared".into(), step: self.step, difference: diff });
            if !(diff > STEP_LOSS_SHARE * self.floor_estimate) {
                break;
            }
            self.step *= 0.5;
            self.step_division *= 2;
            coarse = fine;
            self.replay = self.plan.tables(self.step, "")?;
        }
        if let Some(StepCheck { step: h, difference: d, .. }) = checks.last().filter(|_| checks.len() > 1) {
            self.notes.push(format!(
                "the replay's step was halved until the record's channels converged: at {h:.3e} s the run differs from the one at half that step by {:.3} % of the spread, against a tenth of the noise floor, {:.3} %",
                100.0 * d,
                100.0 * STEP_LOSS_SHARE * self.floor_estimate
            ));
        }
        self.convergence = checks;
        Ok(())
    }

    /// A model (its start values and sensor) run at the replay's step and at
    /// half of it: their difference on the window `cx`, and the finer
    /// replay's tables. The best model gets this check, since the declared
    /// model's step may be too coarse for an effect (a stick-slip).
    pub(in crate::diagnose) fn half_step_difference(
        &self,
        ev: &mut Evaluator,
        cx: &Context,
        settings: &[Setting],
        sensor: Option<Sensor>,
    ) -> Result<f64, DiagnoseError> {
        let fine_tables = self.plan.tables(0.5 * self.step, "_half_step")?;
        let a = sampled(&ev.run(settings)?, &self.channels, &cx.at, sensor)?;
        let b = sampled(
            &Evaluator::load(
                &self.scenario_path,
                &Replay { overrides: fine_tables.overrides, orbits: self.orbits.clone() },
            )?
            .run(settings)?,
            &self.channels,
            &cx.at,
            sensor,
        )?;
        Ok(step_difference(&a, &b, &cx.meas))
    }

    /// The best model at a step converged for it: the declared model's step
    /// may be too coarse for an effect (a stick-slip), so the best model is
    /// run at h and h/2 as well; while they differ by more than a tenth of
    /// the floor the step is halved (at most three times more) and its
    /// parameters refined there. Returns the evaluator at the new step
    /// when the step changed, and the notes; `best` and `selected` carry the refined values.
    pub(in crate::diagnose) fn converge_best(
        &mut self,
        ev: &mut Evaluator,
        cx: &Context,
        best: &mut BestModel,
        selected: &mut [Selected],
        options: &Options,
    ) -> Result<(Option<Evaluator>, Vec<String>), DiagnoseError> {
        let mut notes = Vec::new();
        if self.driving.is_empty() {
            return Ok((None, notes));
        }
        let mut refined: Option<Evaluator> = None;
        for _ in 0..3 {
            if self.step_division >= MAX_CONVERGENCE_DIVISION {
                break;
            }
            let ev = refined.as_mut().unwrap_or(&mut *ev);
            let diff = self.half_step_difference(ev, cx, &best.settings, best.sensor)?;
            self.convergence.push(StepCheck { model: "best".into(), step: self.step, difference: diff });
            if !(diff > STEP_LOSS_SHARE * self.floor_estimate) {
                break;
            }
            self.halve_step()?;
            let mut fine = Evaluator::load(&self.scenario_path, &self.replay_with_orbits())?;
            if !best.dims.is_empty() {
                let dims = &best.dims;
                let x0: Vec<f64> =
                    dims.iter().map(|(i, v, d)| value_of(&best.settings, i, v).unwrap_or_else(|| d.x(0.5))).collect();
                let (x, _, _) =
                    refine_settings(&mut fine, cx, dims, &best.settings, best.sensor, &x0, options.budget * dims.len());
                best.settings = settings_of(dims, &x, &best.settings);
                for ((i, v, _), x) in dims.iter().zip(&x) {
                    for key in [v.clone(), format!("{i}.{v}")] {
                        if let Some(p) = best.parameters.get_mut(&key) {
                            *p = *x;
                        }
                        for sel in selected.iter_mut() {
                            let own = sel.instance == *i && key == *v || key.contains('.');
                            if let Some(p) = sel.parameters.get_mut(&key).filter(|_| own) {
                                *p = *x;
                            }
                        }
                    }
                }
            }
            notes.push(format!(
                "the best model's run at {:.3e} s differed from the one at half that step by {:.3} % of the spread (above a tenth of the noise floor): its parameters were refined at {:.3e} s",
                2.0 * self.step,
                100.0 * diff,
                self.step
            ));
            refined = Some(fine);
        }
        Ok((refined, notes))
    }

    /// Halves the replay's step: its tables rewritten at the new step.
    pub(in crate::diagnose) fn halve_step(&mut self) -> Result<(), DiagnoseError> {
        self.step *= 0.5;
        self.step_division *= 2;
        self.replay = self.plan.tables(self.step, "")?;
        Ok(())
    }
}

/// How far two runs of the channels (at a step and at half of it) are
/// apart: the mean over channels of their rms difference over the
/// measured channel's spread.
fn step_difference(a: &[Vec<f64>], b: &[Vec<f64>], meas: &[Vec<f64>]) -> f64 {
    a.iter()
        .zip(b)
        .zip(meas)
        .map(|((a, b), m)| {
            let rms = (a.iter().zip(b).map(|(a, b)| (a - b) * (a - b)).sum::<f64>() / a.len().max(1) as f64).sqrt();
            rms / error::spread(m).max(1e-300)
        })
        .sum::<f64>()
        / a.len().max(1) as f64
}
