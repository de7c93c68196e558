//! Stage 1 of the loop, **condition**: the record read against the
//! scenario, and the replay that drives the model with it. Its columns are
//! classed (driving columns replay the sources that declare a replay, the
//! others are measured); timestamps are put back on their grid when they
//! jitter from printed digits; the record's own span is used when it is
//! shorter than the scenario; a record in motion under a periodic drive
//! gets a lead-in on the drive's periodic part (replayed as that periodic
//! part when its noise is large); the replay's communication step is chosen
//! by the interpolation loss and then by convergence on the record's own
//! channels. [`Conditioned::window`] then skips the model's own start-up
//! transient and gives the compared window, and [`Conditioned::drive_floor`]
//! the drive's part of the noise floor.
//!
//! The signal helpers (timestamps, band-limited drives, periodic parts) are
//! in [`signal`].

mod signal;
pub use signal::*;

use super::error::{self, Errors};
use super::evaluate::{refine_settings, sampled, settings_of, value_of, Context, Evaluator, Orbits, Replay};
use super::evidence::RecordEvidence;
use super::layer::ChannelLayer;
use super::record::{self, Driving};
use super::select::BestModel;
use super::DENOISE_BELOW;
use super::{
    effects, DiagnoseError, Options, ReplayFigure, Selected, Setting, StepCheck, FADE_SAMPLES, LEAD_IN_PERIODS,
    MAX_CONVERGENCE_DIVISION, STEP_LOSS_SHARE,
};
use harness_master::RunResult;
use harness_system::scenario::{Overrides, Scenario, StartValue};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What conditioning gives the later stages: the record's compared columns
/// over its window, their noise, the drive, and the replay at its step.
pub struct Conditioned {
    pub scenario_path: PathBuf,
    /// The scenario as written (no replay).
    pub plain: Scenario,
    /// Where the diagnosis writes (absolute).
    pub out: PathBuf,
    /// Measured channels, the record's times over its window and their values.
    pub channels: Vec<String>,
    pub times: Vec<f64>,
    pub meas: Vec<Vec<f64>>,
    /// Each channel's noise deviation, and over its spread.
    pub sigma: Vec<f64>,
    pub channel_floor: Vec<f64>,
    /// The mean of `channel_floor`: the floor before any run.
    pub floor_estimate: f64,
    /// The first driving column over the window (None without a drive).
    pub drive: Option<Vec<f64>>,
    /// Every driving column over the window, in the replay's order.
    pub driving_columns: Vec<Vec<f64>>,
    /// The dominant frequency (of the drive when there is one) [Hz].
    pub f_dom: f64,
    /// The record starts at rest, as the model does.
    pub at_rest: bool,
    pub timestamps: Timestamps,
    /// The record's end when it ends before the scenario.
    pub stop: Option<f64>,
    /// Driving columns and the instance each replaces.
    pub driving: BTreeMap<String, String>,
    /// The start values that replay the record: (instance, variable, value as text).
    pub replay_settings: Vec<(String, String, String)>,
    /// The least share of a driving column's variance above its noise that
    /// its periodic part holds, and the periods the record spans.
    pub periodic_share: Option<f64>,
    pub periodic_periods: Option<f64>,
    /// How long before the record the model starts [s].
    pub lead_in: f64,
    /// Whether the drive is replayed as its periodic part.
    pub denoised: bool,
    /// Per driving column, its noise deviation.
    pub drive_sigma: BTreeMap<String, f64>,
    /// The fade-in's length [s].
    pub ramp: f64,
    /// The largest sensor delay searched [s].
    pub max_delay: f64,
    /// The replay's plan, its step (and the scenario's step divided by), its
    /// tables at that step, and the convergence checks that chose it.
    pub plan: ReplayPlan,
    pub step: f64,
    pub step_division: usize,
    pub(super) replay: ReplayTables,
    pub convergence: Vec<StepCheck>,
    /// The versions of a sub-harmonic orbit the model may start on.
    pub orbits: Option<Orbits>,
    /// What conditioning did that the report says.
    pub notes: Vec<String>,
}

/// Reads the record against the scenario and sets up its replay (no fit).
pub fn condition(
    scenario_path: &Path,
    record_path: &Path,
    out: &Path,
    options: &Options,
) -> Result<Conditioned, DiagnoseError> {
    let rec = record::read(record_path)?;
    let plain = Scenario::load(scenario_path, &Overrides::default())?;
    let roles = record::classify(&rec, &plain)?;
    std::fs::create_dir_all(out).map_err(|e| DiagnoseError::Io(format!("creating {}: {e}", out.display())))?;
    let out_abs = std::fs::canonicalize(out).map_err(|e| DiagnoseError::Io(format!("{}: {e}", out.display())))?;
    let mut notes = Vec::new();
    let (times, timestamps) = signal::timestamps(&rec.times);
    if timestamps.regularized || timestamps.jitter > 1e-6 {
        notes.push(timestamps.note.clone());
    }
    let mut recorded = roles.measured.clone();
    recorded.extend(roles.driving.iter().map(|d| d.column.clone()));
    let mut overrides = Overrides { record: Some(recorded), stop: roles.stop, ..Overrides::default() };
    if let Some(stop) = roles.stop {
        notes.push(format!(
            "the record ends at {stop} s, before the scenario's stop {} s: diagnosed over the record's own span",
            plain.experiment.stop
        ));
    }
    let channels = roles.measured.clone();
    let w = roles.window.clone();
    let all_times: Vec<f64> = times[w.clone()].to_vec();
    let all_meas: Vec<Vec<f64>> =
        channels.iter().map(|c| rec.column(c).expect("classified")[w.clone()].to_vec()).collect();
    let sigma: Vec<f64> = all_meas.iter().map(|m| error::noise_sigma(m)).collect();
    let driving_columns: Vec<Vec<f64>> =
        roles.driving.iter().map(|d| rec.column(&d.column).expect("classified")[w.clone()].to_vec()).collect();
    let drive: Option<Vec<f64>> = driving_columns.first().cloned();
    let f_dom = effects::dominant_frequency(&all_times, drive.as_deref().unwrap_or(&all_meas[0]));
    // `--skip 0` says the record starts as the model does, at rest.
    let long_head = FADE_SAMPLES.max((1.0 / (8.0 * f_dom * timestamps.dt)).round() as usize);
    let drives_still = roles.driving.iter().all(|d| {
        let c = &rec.column(&d.column).expect("classified")[w.clone()];
        still(c, error::noise_sigma(c), FADE_SAMPLES, 0.05)
    });
    let at_rest = options.skip == Some(0.0) || starts_at_rest(&all_meas, &sigma, long_head, drives_still);
    let dt = timestamps.dt;
    let ramp = times[w.start + FADE_SAMPLES] - times[w.start];
    let uniforms: Vec<Vec<f64>> = roles
        .driving
        .iter()
        .map(|d| {
            let column = rec.column(&d.column).expect("classified");
            if timestamps.regularized || timestamps.jitter <= 1e-6 {
                column.to_vec()
            } else {
                signal::uniform(&times, column, dt)
            }
        })
        .collect();
    // A record in motion under a periodic drive gets a lead-in: the model
    // starts on the drive's periodic part before the record's first sample.
    let first_row = (((times[w.start] - times[0]) / dt).round() as usize).min(uniforms.first().map_or(0, |u| u.len()));
    let periodic: Vec<Periodic> = if at_rest {
        Vec::new()
    } else {
        uniforms.iter().map(|u| Periodic::of(times[w.start], dt, &u[first_row..], f_dom)).collect()
    };
    // Of the variance above each drive's noise: a noisy accelerometer on a
    // sine dwell is as periodic as its noise lets it be.
    let periodic_share = periodic
        .iter()
        .zip(&uniforms)
        .map(|(p, u)| {
            let u = &u[first_row..];
            share_above_noise(p.share, u, error::noise_sigma(u))
        })
        .reduce(f64::min);
    let span = times[w.end - 1] - times[w.start];
    let lead_samples = match periodic_share {
        Some(share) if share >= PERIODIC_SHARE && span * periodic[0].frequency >= PERIODIC_MIN_PERIODS => {
            ((0.5 * span).min(LEAD_IN_PERIODS / periodic[0].frequency) / dt).round() as usize
        }
        _ => 0,
    };
    let lead_in = lead_samples as f64 * dt;
    // A periodic drive whose noise holds a noticeable share of its variance
    // is replayed as its periodic part (errors in variables: a model driven
    // by a noisy accelerometer answers its noise, and a calibration then
    // fits the noise's filtering rather than the plant).
    let raw_share = periodic.iter().map(|p| p.share).reduce(f64::min).unwrap_or(1.0);
    let denoised = lead_samples > 0 && raw_share < DENOISE_BELOW;
    if denoised {
        notes.push(format!(
            "the drive is replayed as its periodic part over the whole record: its noise holds {:.1} % of its variance, which the model would answer and a calibration would fit",
            100.0 * (1.0 - raw_share)
        ));
    }
    if lead_samples > 0 {
        overrides.start = Some(times[w.start] - lead_in);
        notes.push(format!(
            "the drive is periodic ({:.4} Hz; its fundamental and harmonics hold {:.2} % of its variance): the model starts {lead_in:.3} s before the record, on that periodic part",
            periodic[0].frequency,
            100.0 * periodic_share.unwrap_or(0.0)
        ));
    }
    // The replay's communication step: the unit driven by the replay sees
    // its input interpolated linearly between communication points, which
    // loses amplitude; a loss the calibration would take into the
    // parameters is kept within a tenth of the noise floor.
    let channel_floor: Vec<f64> = all_meas.iter().zip(&sigma).map(|(m, s)| s / error::spread(m).max(1e-300)).collect();
    let floor_estimate = channel_floor.iter().sum::<f64>() / all_meas.len().max(1) as f64;
    let interpolation_budget = STEP_LOSS_SHARE * floor_estimate;
    let (step, step_division) = if roles.driving.is_empty() {
        (plain.experiment.step, 1)
    } else {
        replay_step(plain.experiment.step, f_dom, interpolation_budget)
    };
    if step_division > 1 {
        notes.push(format!(
            "the replay runs at a {step:.3e} s step, the scenario's {:.3e} s divided by {step_division}: at {f_dom:.3} Hz the input interpolated between communication points loses {:.2} % of its amplitude, against {:.2} % at the scenario's step (kept within a tenth of the noise floor, {:.2} %)",
            plain.experiment.step,
            100.0 * interpolation_loss(f_dom, step),
            100.0 * interpolation_loss(f_dom, plain.experiment.step),
            100.0 * floor_estimate,
        ));
    }
    let mut driving = BTreeMap::new();
    for d in &roles.driving {
        driving.insert(d.column.clone(), d.instance.clone());
        for a in &d.also {
            notes.push(format!("{a} is a driving column of {} not used ({} is)", d.instance, d.column));
        }
    }
    // The drive's own noise, per driving column (errors in variables).
    let drive_sigma: Vec<f64> = uniforms.iter().map(|u| error::noise_sigma(&u[first_row.min(u.len())..])).collect();
    let plan = ReplayPlan {
        driving: roles.driving.clone(),
        base: overrides,
        scenario_step: plain.experiment.step,
        first_time: times[0],
        record_start: times[w.start],
        window_start: w.start,
        dt,
        uniforms,
        first_row,
        lead_samples,
        denoised,
        periodic: periodic.clone(),
        at_rest,
        drive_sigma: drive_sigma.clone(),
        out: out_abs.clone(),
    };
    let replay = plan.tables(step, "")?;
    let max_delay = options.max_delay.unwrap_or(effects::MAX_DELAY_PERIODS / f_dom);
    let mut c = Conditioned {
        scenario_path: scenario_path.to_path_buf(),
        out: out_abs,
        channels,
        times: all_times,
        meas: all_meas,
        sigma,
        channel_floor,
        floor_estimate,
        drive,
        driving_columns,
        f_dom,
        at_rest,
        timestamps,
        stop: roles.stop,
        driving,
        replay_settings: roles
            .driving
            .iter()
            .flat_map(|d| d.replay.set.iter().map(|x| (d.instance.clone(), x.variable.clone(), x.value.clone())))
            .collect(),
        periodic_share,
        periodic_periods: periodic.first().map(|p| span * p.frequency),
        lead_in,
        denoised,
        drive_sigma: roles.driving.iter().map(|d| d.column.clone()).zip(drive_sigma).collect(),
        ramp,
        max_delay,
        plain,
        plan,
        step,
        step_division,
        replay,
        convergence: Vec::new(),
        orbits: None,
        notes,
    };
    c.converge_declared()?;
    Ok(c)
}

/// The skip's source when it is the model's own start-up transient.
pub const SKIP_BY_DECAY: &str = "the model's decay";

/// The compared window (after the start-up) and the declared model on it.
pub struct Declared {
    pub run: RunResult,
    pub(super) cx: Context,
    /// The start-up skipped [s], and how it was chosen.
    pub skip: f64,
    pub skip_source: String,
    pub errors: Errors,
    pub layer: BTreeMap<String, ChannelLayer>,
    pub aic: f64,
}

impl Declared {
    fn on(cx: Context, run: RunResult, skip: f64, skip_source: String) -> Result<Declared, DiagnoseError> {
        let (objective, sim) = cx.score(&run, None)?;
        let errors = error::errors(&cx.channels, &cx.meas, &sim, &cx.split);
        let layer = cx.layer(&run, None)?;
        let aic = error::aic(objective, cx.n(), 0);
        Ok(Declared { run, cx, skip, skip_source, errors, layer, aic })
    }

    /// The same declared run on another window (a longer start-up).
    pub(super) fn moved(self, cx: Context, skip: f64) -> Result<Declared, DiagnoseError> {
        Declared::on(cx, self.run, skip, self.skip_source)
    }
}

/// How the record is replayed at any communication step: the driving
/// columns on a uniform grid, the lead-in and the periodic parts, and the
/// overrides every replay shares.
pub struct ReplayPlan {
    driving: Vec<Driving>,
    base: Overrides,
    scenario_step: f64,
    /// The record's first time, and its window's first time and index.
    first_time: f64,
    record_start: f64,
    window_start: usize,
    dt: f64,
    /// Each driving column on the record's grid, and the row of the window's start.
    uniforms: Vec<Vec<f64>>,
    first_row: usize,
    lead_samples: usize,
    denoised: bool,
    periodic: Vec<Periodic>,
    at_rest: bool,
    drive_sigma: Vec<f64>,
    out: PathBuf,
}

impl ReplayPlan {
    /// The replay at a communication step: the driving tables (as recorded,
    /// faded in, and with a second draw of the drive's noise added) written
    /// as OUT/driving_<instance><suffix>.csv and the rest, and the overrides
    /// that run it.
    pub(super) fn tables(&self, step: f64, suffix: &str) -> Result<ReplayTables, DiagnoseError> {
        let (dt, lead_samples) = (self.dt, self.lead_samples);
        let mut o = self.base.clone();
        if (step - self.scenario_step).abs() > 1e-12 * self.scenario_step {
            o.step = Some(step);
        }
        let mut out = ReplayTables::default();
        let mut rng = NoiseSource::new(29);
        for (i, d) in self.driving.iter().enumerate() {
            let (t_start, uniform, fade) = if lead_samples > 0 && self.denoised {
                // The drive's periodic part over the lead-in and the record.
                let t = self.record_start - lead_samples as f64 * dt;
                let n = lead_samples + self.uniforms[i].len() - self.first_row;
                (t, (0..n).map(|k| self.periodic[i].at(t + k as f64 * dt)).collect(), FADE_SAMPLES)
            } else if lead_samples > 0 {
                let (t, u) = with_lead_in(
                    self.record_start,
                    dt,
                    &self.uniforms[i][self.first_row..],
                    &self.periodic[i],
                    lead_samples,
                );
                (t, u, FADE_SAMPLES)
            } else {
                (self.first_time, self.uniforms[i].clone(), self.window_start + FADE_SAMPLES)
            };
            let factor = upsampling(dt, step);
            let in_motion = !self.at_rest;
            let table = signal::drive(t_start, dt, &uniform, d.order, factor, None, in_motion);
            let write = |name: String, rows: &[(f64, f64)]| -> Result<PathBuf, DiagnoseError> {
                let p = self.out.join(name);
                record::write_table(&p, &record::pad(rows))
                    .map_err(|e| DiagnoseError::Io(format!("writing {}: {e}", p.display())))?;
                Ok(p)
            };
            let path = write(format!("driving_{}{suffix}.csv", d.instance), &table.rows)?;
            let faded = write(
                format!("driving_{}_faded_in{suffix}.csv", d.instance),
                &signal::drive(t_start, dt, &uniform, d.order, factor, Some(fade), in_motion).rows,
            )?;
            // Over the record only: the lead-in is the drive's periodic part,
            // and a double well picks its orbit there.
            let noisy_column: Vec<f64> = uniform
                .iter()
                .enumerate()
                .map(|(k, x)| if k < lead_samples { *x } else { x + self.drive_sigma[i] * rng.gauss() })
                .collect();
            let noisy = write(
                format!("driving_{}_second_noise{suffix}.csv", d.instance),
                &signal::drive(t_start, dt, &noisy_column, d.order, factor, None, in_motion).rows,
            )?;
            for s in &d.replay.set {
                o.set.push(format!("{}.{}={}", d.instance, s.variable, s.value));
            }
            o.set.push(format!("{}.{}={}", d.instance, d.replay.file, path.display()));
            let swap = |p: &Path| Setting {
                instance: d.instance.clone(),
                variable: d.replay.file.clone(),
                value: StartValue::String(p.display().to_string()),
            };
            out.faded.push(swap(&faded));
            out.noisy.push(swap(&noisy));
            out.tables.push((d.instance.clone(), d.replay.file.clone(), path));
            out.meta.push((d.column.clone(), table.offset_removed, table.upsampling));
        }
        out.overrides = o;
        Ok(out)
    }
}

impl Conditioned {
    /// The step by convergence on the record's own channels: the run at h
    /// against the run at h/2, halved until they differ by at most a tenth
    /// of the noise floor (a unit that switches, a stick-slip, needs a step
    /// that its drive's frequency alone does not tell).
    fn converge_declared(&mut self) -> Result<(), DiagnoseError> {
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
    pub(super) fn half_step_difference(
        &self,
        ev: &mut Evaluator,
        cx: &Context,
        settings: &[Setting],
        sensor: Option<super::Sensor>,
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
    pub(super) fn converge_best(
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
    pub(super) fn halve_step(&mut self) -> Result<(), DiagnoseError> {
        self.step *= 0.5;
        self.step_division *= 2;
        self.replay = self.plan.tables(self.step, "")?;
        Ok(())
    }

    /// How exactly the run replays each driving column.
    pub fn replay_figures(&self, run: &RunResult) -> Result<Vec<ReplayFigure>, DiagnoseError> {
        let mut out = Vec::new();
        for ((column, offset_removed, upsampling), measured) in self.replay.meta.iter().zip(&self.driving_columns) {
            let measured: Vec<f64> = measured.iter().map(|x| x - offset_removed.unwrap_or(0.0)).collect();
            let sim = sampled(run, std::slice::from_ref(column), &self.times, None)?.remove(0);
            let ratio = effects::amplitude_at(&self.times, &sim, self.f_dom)
                / effects::amplitude_at(&self.times, &measured, self.f_dom).max(1e-300);
            out.push(ReplayFigure {
                column: column.clone(),
                upsampling: *upsampling,
                offset_removed: *offset_removed,
                nrmse: error::nrmse(&measured, &sim),
                amplitude_ratio: ratio,
            });
        }
        Ok(out)
    }

    /// The model's start-up window after its start with these start values
    /// (`run` is its run with them): (skip, whether its transient falls
    /// below the noise within half the record).
    pub(super) fn startup_of(
        &self,
        ev: &mut Evaluator,
        run: &RunResult,
        settings: &[Setting],
    ) -> Result<(f64, bool), DiagnoseError> {
        if self.replay.faded.is_empty() {
            return Ok((0.0, true));
        }
        let mut s = settings.to_vec();
        s.extend(self.replay.faded.iter().cloned());
        // With orbit versions both from the first (the longest lead-in, where the fade is).
        let first = match self.orbits {
            Some(_) => Some(ev.run_first(settings)?),
            None => None,
        };
        let b = if first.is_some() { ev.run_first(&s)? } else { ev.run(&s)? };
        let a = first.as_ref().unwrap_or(run);
        startup(a, &b, &self.channels, self.times[0] - self.lead_in, &self.times, &self.sigma, self.ramp)
    }

    /// The replay that evaluators load: the tables at the current step, and
    /// the orbit's versions.
    pub fn replay_with_orbits(&self) -> Replay {
        Replay { overrides: self.replay.overrides.clone(), orbits: self.orbits.clone() }
    }

    /// Initial states for a response that repeats every q drive periods
    /// (evidence of a line at f0/q) on a lead-in: its 2q versions (two wells,
    /// q phases), each the model at rest on the drive's periodic part from a
    /// start half a drive period later than the one before. The lead-in is
    /// lengthened by 2q - 1 half periods so that the last version starts
    /// where the lead-in did; each run keeps the version that fits the
    /// record best.
    pub(super) fn with_orbits(&mut self, evidence: &RecordEvidence, options: &Options) -> Result<(), DiagnoseError> {
        let Some(q) = evidence.subharmonic_order() else { return Ok(()) };
        if self.plan.lead_samples == 0 || self.driving.is_empty() {
            return Ok(());
        }
        let half = 0.5 / self.plan.periodic[0].frequency;
        let versions = 2 * q;
        self.plan.lead_samples += ((versions - 1) as f64 * half / self.plan.dt).round() as usize;
        self.lead_in = self.plan.lead_samples as f64 * self.plan.dt;
        let first = self.plan.record_start - self.lead_in;
        self.plan.base.start = Some(first);
        self.replay = self.plan.tables(self.step, "")?;
        let judge = Context::new(&self.channels, &self.times, &self.meas, 0, options.held_out, !self.at_rest);
        let starts: Vec<f64> = (0..versions).map(|j| first + j as f64 * half).collect();
        self.notes.push(format!(
            "the response answers at f0/{q}: the model starts on each of the orbit's {versions} versions (at rest, {} s apart from {first:.4} s) and each run keeps the one that fits the record best",
            harness_system::scenario::secs(half)
        ));
        self.orbits = Some(Orbits { starts, judge: std::sync::Arc::new(judge) });
        Ok(())
    }

    /// The declared model (`run`, by `ev`) on the window after its
    /// start-up: `--skip`, none for a record at rest, else the time the
    /// model's own transient takes to fall below the noise.
    pub(super) fn declared(
        &mut self,
        ev: &mut Evaluator,
        run: RunResult,
        options: &Options,
    ) -> Result<Declared, DiagnoseError> {
        let (skip, skip_source) = match options.skip {
            Some(s) => (s, "--skip".to_string()),
            None if self.at_rest => (0.0, "none: the record starts at rest".to_string()),
            None => {
                let (s, converged) = self.startup_of(ev, &run, &[])?;
                if !converged {
                    self.notes.push(format!("the declared model's start-up transient does not fall below the noise within half the record: {s:.3} s skipped"));
                }
                (s, SKIP_BY_DECAY.to_string())
            }
        };
        Declared::on(self.window(skip, options), run, skip, skip_source)
    }

    /// The compared window after a start-up of `skip` seconds.
    pub(super) fn window(&self, skip: f64, options: &Options) -> Context {
        let from = self
            .times
            .iter()
            .position(|t| *t >= self.times[0] + skip - 1e-12)
            .unwrap_or(0)
            .min(self.times.len().saturating_sub(2 * record::MIN_SAMPLES));
        Context::new(&self.channels, &self.times, &self.meas, from, options.held_out, !self.at_rest)
    }

    /// The drive's part of the floor (fit, held-out): the model's answer to
    /// a second draw of the drive's noise, against its answer to the drive
    /// as recorded (`run`, with these start values).
    pub(super) fn drive_floor(
        &self,
        ev: &mut Evaluator,
        cx: &Context,
        settings: &[Setting],
        run: &RunResult,
    ) -> Result<(f64, f64), DiagnoseError> {
        if self.denoised || self.replay.noisy.is_empty() || self.drive_sigma.values().all(|s| *s == 0.0) {
            return Ok((0.0, 0.0));
        }
        let mut st = settings.to_vec();
        st.extend(self.replay.noisy.iter().cloned());
        let second = ev.run(&st)?;
        let a = sampled(run, &cx.channels, &cx.at, None)?;
        let b = sampled(&second, &cx.channels, &cx.at, None)?;
        let part = |r: &std::ops::Range<usize>| {
            (0..cx.channels.len())
                .map(|c| {
                    let rms =
                        (r.clone().map(|k| (a[c][k] - b[c][k]).powi(2)).sum::<f64>() / r.len().max(1) as f64).sqrt();
                    // Relative to the measured spread, or to the model's own
                    // where that is larger: a model too large answers the
                    // noise too largely, one too small (off its resonance)
                    // answers it largely against its own response; each
                    // can only overstate the share.
                    let own = error::nrmse_scale(&a[c][r.clone()]);
                    let measured = error::nrmse_scale(&cx.meas[c][r.clone()]);
                    rms / own.max(measured).max(1e-300)
                })
                .sum::<f64>()
                / cx.channels.len().max(1) as f64
        };
        Ok((part(&cx.split.fit), part(&cx.split.held)))
    }
}

/// The replay of the record at one communication step (see `diagnose`).
#[derive(Default)]
pub(super) struct ReplayTables {
    pub(super) overrides: Overrides,
    /// The driving tables faded in over their first samples, and with a
    /// second draw of the drive's noise added, as start values that swap
    /// them in.
    pub(super) faded: Vec<Setting>,
    pub(super) noisy: Vec<Setting>,
    pub(super) tables: Vec<(String, String, PathBuf)>,
    pub(super) meta: Vec<(String, Option<f64>, usize)>,
}

/// Gaussian numbers from a seed, for the second draw of a drive's noise.
pub(super) struct NoiseSource(rand_chacha::ChaCha8Rng);

impl NoiseSource {
    pub(super) fn new(seed: u64) -> NoiseSource {
        use rand::SeedableRng;
        NoiseSource(rand_chacha::ChaCha8Rng::seed_from_u64(seed))
    }
    /// A standard normal number (Box-Muller).
    pub(super) fn gauss(&mut self) -> f64 {
        use rand::RngExt;
        let u: f64 = self.0.random::<f64>().max(1e-300);
        let v: f64 = self.0.random::<f64>();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }
}

/// The start-up window: how long after the start the model's own transient
/// stays above the noise. The run `a` is the drive as recorded, `b` the same
/// drive faded in over `ramp`; after the ramp their difference is the
/// model's free decay. Returns (skip, converged).
pub(super) fn startup(
    a: &RunResult,
    b: &RunResult,
    channels: &[String],
    from: f64,
    times: &[f64],
    sigma: &[f64],
    ramp: f64,
) -> Result<(f64, bool), DiagnoseError> {
    // Over the lead-in too (from the model's start, at the record's interval).
    let dt = cx_dt(times);
    let lead = ((times[0] - from) / dt).round().max(0.0) as usize;
    let mut grid: Vec<f64> = (0..lead).map(|k| from + k as f64 * dt).collect();
    grid.extend_from_slice(times);
    let sa = sampled(a, channels, &grid, None)?;
    let sb = sampled(b, channels, &grid, None)?;
    let t0 = grid[0];
    let span = times[times.len() - 1] - times[0];
    let mut last = t0 + ramp;
    for c in 0..channels.len() {
        // The fade is a small kick; the real start-up transient starts at
        // about the size of the motion itself. Scaled so: the time the kick
        // takes to fall by the factor spread / tolerance.
        let tol = (0.5 * sigma[c]).max(1e-3 * error::spread(&sa[c]));
        // A difference that settles to a constant (an absolute velocity
        // integrated from a different start) is an offset, which the layer
        // takes: the transient is the difference from its settled value.
        let d: Vec<f64> = sa[c].iter().zip(&sb[c]).map(|(a, b)| a - b).collect();
        let mut tail: Vec<f64> = d[d.len() / 2..].to_vec();
        tail.sort_by(|a, b| a.total_cmp(b));
        let settled = tail[tail.len() / 2];
        let peak = d.iter().map(|x| (x - settled).abs()).fold(0.0, f64::max);
        let threshold = peak * tol / error::spread(&sa[c]).max(1e-300);
        for (k, t) in grid.iter().enumerate() {
            if *t > t0 + ramp && (d[k] - settled).abs() > threshold {
                last = last.max(*t);
            }
        }
    }
    // Skipped from the record's first sample (without a lead-in, from the
    // end of the fade).
    let skip = (last - times[0].max(t0 + ramp)).max(0.0);
    let cap = 0.5 * span;
    Ok((skip.min(cap), skip < cap && last < times[0] + span - 0.1 * span))
}

/// Over its first `n` samples `y` moves by no more than its noise (a range
/// of 6 noise deviations `sigma`) and `allowance` times its spread over the
/// record.
pub(super) fn still(y: &[f64], sigma: f64, n: usize, allowance: f64) -> bool {
    let head = &y[..n.min(y.len())];
    let (lo, hi) = head.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| (lo.min(*x), hi.max(*x)));
    hi - lo <= 6.0 * sigma + allowance * error::spread(y)
}

/// A record that starts at rest, as the model does. Every measured channel
/// is still over the first [`FADE_SAMPLES`] samples (within its noise and a
/// fifth of its spread: a channel that answers the drive at once, an
/// acceleration, moves a little from the first sample), and then either
/// stays still over `long_head` samples (an eighth of the dominant period,
/// where a steady motion sweeps at least 0.29 of its amplitude, from a peak,
/// more than a fifth of its spread, 0.14 of it; on a finely sampled record
/// five samples of a steady motion look still), or the drive itself is
/// still over the first samples (`drives_still`: within its noise and a
/// twentieth of its spread; the motion that follows is then the drive's
/// onset, as on a speed bump that starts at t = 0, not a motion under way,
/// where a sine drive moves by up to 0.18 of its spread in five samples even
/// at 250 samples per period).
pub(super) fn starts_at_rest(meas: &[Vec<f64>], sigma: &[f64], long_head: usize, drives_still: bool) -> bool {
    let short = meas.iter().zip(sigma).all(|(m, s)| still(m, *s, FADE_SAMPLES, 0.2));
    let long = meas.iter().zip(sigma).all(|(m, s)| still(m, *s, long_head, 0.2));
    short && (long || drives_still)
}

/// How far two runs of the channels (at a step and at half of it) are
/// apart: the mean over channels of their rms difference over the
/// measured channel's spread.
pub(super) fn step_difference(a: &[Vec<f64>], b: &[Vec<f64>], meas: &[Vec<f64>]) -> f64 {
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

/// The mean sampling interval of a window.
pub(super) fn cx_dt(t: &[f64]) -> f64 {
    (t[t.len() - 1] - t[0]) / (t.len() - 1) as f64
}
