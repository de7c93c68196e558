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
//! in [`signal`]; the replay's tables at a step in `replay`, the step by
//! convergence in `step`, the model's start-up in `startup`.

mod replay;
mod signal;
mod startup;
mod step;
pub use replay::ReplayPlan;
pub(super) use replay::{DrivingTable, ReplayTables};
pub use signal::*;
pub(super) use startup::cx_dt;
use startup::{starts_at_rest, startup, still};

use super::error::{self, Errors};
use super::evaluate::{sampled, Context, Evaluator, Orbits, Replay};
use super::evidence::RecordEvidence;
use super::layer::ChannelLayer;
use super::record;
use super::DENOISE_BELOW;
use super::{
    effects, DiagnoseError, Options, ReplayFigure, Setting, StepCheck, FADE_SAMPLES, LEAD_IN_PERIODS, STEP_LOSS_SHARE,
};
use harness_master::RunResult;
use harness_system::scenario::{Overrides, Scenario};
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

/// Reads the record against the scenario and sets up its replay (no fit):
/// the record read (`Read`), its compared columns (`Columns`), the lead-in
/// (`LeadIn`), the replay's step, the replay's tables; then the step by
/// convergence.
pub fn condition(
    scenario_path: &Path,
    record_path: &Path,
    out: &Path,
    options: &Options,
) -> Result<Conditioned, DiagnoseError> {
    let read = Read::of(scenario_path, record_path, out)?;
    let mut notes = Vec::new();
    if read.timestamps.regularized || read.timestamps.jitter > 1e-6 {
        notes.push(read.timestamps.note.clone());
    }
    let (roles, plain, times, w) = (&read.roles, &read.plain, &read.times, read.roles.window.clone());
    let mut recorded = roles.measured.clone();
    recorded.extend(roles.driving.iter().map(|d| d.column.clone()));
    let mut overrides = Overrides { record: Some(recorded), stop: roles.stop, ..Overrides::default() };
    if let Some(stop) = roles.stop {
        notes.push(format!(
            "the record ends at {stop} s, before the scenario's stop {} s: diagnosed over the record's own span",
            plain.experiment.stop
        ));
    }
    let columns = Columns::of(&read, options);
    let dt = read.timestamps.dt;
    let lead = LeadIn::of(&read, &columns, &mut notes);
    if lead.samples > 0 {
        overrides.start = Some(times[w.start] - lead.seconds);
    }
    let f_dom = columns.f_dom;
    let channel_floor: Vec<f64> =
        columns.meas.iter().zip(&columns.sigma).map(|(m, s)| s / error::spread(m).max(1e-300)).collect();
    let floor_estimate = channel_floor.iter().sum::<f64>() / columns.meas.len().max(1) as f64;
    let (step, step_division) = step_of(plain, !roles.driving.is_empty(), f_dom, floor_estimate, &mut notes);
    let mut driving = BTreeMap::new();
    for d in &roles.driving {
        driving.insert(d.column.clone(), d.instance.clone());
        for a in &d.also {
            notes.push(format!("{a} is a driving column of {} not used ({} is)", d.instance, d.column));
        }
    }
    // The drive's own noise, per driving column (errors in variables).
    let first_row = lead.first_row;
    let drive_sigma: Vec<f64> =
        lead.uniforms.iter().map(|u| error::noise_sigma(&u[first_row.min(u.len())..])).collect();
    let span = times[w.end - 1] - times[w.start];
    let plan = ReplayPlan {
        driving: roles.driving.clone(),
        base: overrides,
        scenario_step: plain.experiment.step,
        first_time: times[0],
        record_start: times[w.start],
        window_start: w.start,
        dt,
        uniforms: lead.uniforms,
        first_row,
        lead_samples: lead.samples,
        denoised: lead.denoised,
        periodic: lead.periodic.clone(),
        at_rest: columns.at_rest,
        drive_sigma: drive_sigma.clone(),
        out: read.out.clone(),
    };
    let replay = plan.tables(step, "")?;
    let max_delay = options.max_delay.unwrap_or(effects::MAX_DELAY_PERIODS / f_dom);
    let replay_settings = roles
        .driving
        .iter()
        .flat_map(|d| d.replay.set.iter().map(|x| (d.instance.clone(), x.variable.clone(), x.value.clone())))
        .collect();
    let drive_sigma = roles.driving.iter().map(|d| d.column.clone()).zip(drive_sigma).collect();
    let mut c = Conditioned {
        scenario_path: scenario_path.to_path_buf(),
        out: read.out,
        channels: columns.channels,
        times: columns.times,
        meas: columns.meas,
        sigma: columns.sigma,
        channel_floor,
        floor_estimate,
        drive: columns.drive,
        driving_columns: columns.driving_columns,
        f_dom,
        at_rest: columns.at_rest,
        timestamps: read.timestamps,
        stop: read.roles.stop,
        driving,
        replay_settings,
        periodic_share: lead.share,
        periodic_periods: lead.periodic.first().map(|p| span * p.frequency),
        lead_in: lead.seconds,
        denoised: lead.denoised,
        drive_sigma,
        ramp: columns.ramp,
        max_delay,
        plain: read.plain,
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

/// The replay's communication step, and the scenario's divided by: the
/// unit driven by the replay sees its input interpolated linearly between
/// communication points, which loses amplitude; a loss the calibration
/// would take into the parameters is kept within a tenth of the noise floor
/// (`floor_estimate`). Without a drive, the scenario's.
fn step_of(plain: &Scenario, driven: bool, f_dom: f64, floor_estimate: f64, notes: &mut Vec<String>) -> (f64, usize) {
    let interpolation_budget = STEP_LOSS_SHARE * floor_estimate;
    let (step, step_division) = if !driven {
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
    (step, step_division)
}

/// The record read and classed against the scenario, its timestamps put
/// back on their grid; the output folder made.
struct Read {
    rec: record::Record,
    plain: Scenario,
    roles: record::Roles,
    /// The output folder, absolute.
    out: PathBuf,
    times: Vec<f64>,
    timestamps: Timestamps,
}

impl Read {
    fn of(scenario_path: &Path, record_path: &Path, out: &Path) -> Result<Read, DiagnoseError> {
        let rec = record::read(record_path)?;
        let plain = Scenario::load(scenario_path, &Overrides::default())?;
        let roles = record::classify(&rec, &plain)?;
        std::fs::create_dir_all(out).map_err(|e| DiagnoseError::Io(format!("creating {}: {e}", out.display())))?;
        let out = std::fs::canonicalize(out).map_err(|e| DiagnoseError::Io(format!("{}: {e}", out.display())))?;
        let (times, timestamps) = signal::timestamps(&rec.times);
        Ok(Read { rec, plain, roles, out, times, timestamps })
    }
}

/// The compared columns over the record's window, their noise, the drive,
/// its dominant frequency, and whether the record starts at rest.
struct Columns {
    channels: Vec<String>,
    times: Vec<f64>,
    meas: Vec<Vec<f64>>,
    sigma: Vec<f64>,
    driving_columns: Vec<Vec<f64>>,
    drive: Option<Vec<f64>>,
    f_dom: f64,
    at_rest: bool,
    /// The fade-in's length [s].
    ramp: f64,
}

impl Columns {
    fn of(read: &Read, options: &Options) -> Columns {
        let (rec, roles, times, timestamps) = (&read.rec, &read.roles, &read.times, &read.timestamps);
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
        let ramp = times[w.start + FADE_SAMPLES] - times[w.start];
        Columns { channels, times: all_times, meas: all_meas, sigma, driving_columns, drive, f_dom, at_rest, ramp }
    }
}

/// The lead-in of a record in motion under a periodic drive: the model
/// starts on the drive's periodic part before the record's first sample.
struct LeadIn {
    /// Each driving column on the record's uniform grid, and the row of the
    /// window's start there.
    uniforms: Vec<Vec<f64>>,
    first_row: usize,
    /// Each driving column's periodic part (none for a record at rest).
    periodic: Vec<Periodic>,
    /// The least share of a driving column's variance above its noise that
    /// its periodic part holds.
    share: Option<f64>,
    /// The lead-in's samples and seconds (0 without one).
    samples: usize,
    seconds: f64,
    /// Whether the drive is replayed as its periodic part.
    denoised: bool,
}

impl LeadIn {
    fn of(read: &Read, columns: &Columns, notes: &mut Vec<String>) -> LeadIn {
        let (rec, roles, times, timestamps) = (&read.rec, &read.roles, &read.times, &read.timestamps);
        let (w, dt, f_dom) = (roles.window.clone(), timestamps.dt, columns.f_dom);
        let uniforms: Vec<Vec<f64>> = roles
            .driving
            .iter()
            .map(|d| {
                let column = rec.column(&d.column).expect("classified");
                if timestamps.regularized || timestamps.jitter <= 1e-6 {
                    column.to_vec()
                } else {
                    signal::uniform(times, column, dt)
                }
            })
            .collect();
        // A record in motion under a periodic drive gets a lead-in: the model
        // starts on the drive's periodic part before the record's first sample.
        let first_row =
            (((times[w.start] - times[0]) / dt).round() as usize).min(uniforms.first().map_or(0, |u| u.len()));
        let periodic: Vec<Periodic> = if columns.at_rest {
            Vec::new()
        } else {
            uniforms.iter().map(|u| Periodic::of(times[w.start], dt, &u[first_row..], f_dom)).collect()
        };
        // Of the variance above each drive's noise: a noisy accelerometer on a
        // sine dwell is as periodic as its noise lets it be.
        let share = periodic
            .iter()
            .zip(&uniforms)
            .map(|(p, u)| {
                let u = &u[first_row..];
                share_above_noise(p.share, u, error::noise_sigma(u))
            })
            .reduce(f64::min);
        let span = times[w.end - 1] - times[w.start];
        let samples = match share {
            Some(share) if share >= PERIODIC_SHARE && span * periodic[0].frequency >= PERIODIC_MIN_PERIODS => {
                ((0.5 * span).min(LEAD_IN_PERIODS / periodic[0].frequency) / dt).round() as usize
            }
            _ => 0,
        };
        let seconds = samples as f64 * dt;
        // A periodic drive whose noise holds a noticeable share of its variance
        // is replayed as its periodic part (errors in variables: a model driven
        // by a noisy accelerometer answers its noise, and a calibration then
        // fits the noise's filtering rather than the plant).
        let raw_share = periodic.iter().map(|p| p.share).reduce(f64::min).unwrap_or(1.0);
        let denoised = samples > 0 && raw_share < DENOISE_BELOW;
        if denoised {
            notes.push(format!(
                "the drive is replayed as its periodic part over the whole record: its noise holds {:.1} % of its variance, which the model would answer and a calibration would fit",
                100.0 * (1.0 - raw_share)
            ));
        }
        if samples > 0 {
            notes.push(format!(
                "the drive is periodic ({:.4} Hz; its fundamental and harmonics hold {:.2} % of its variance): the model starts {seconds:.3} s before the record, on that periodic part",
                periodic[0].frequency,
                100.0 * share.unwrap_or(0.0)
            ));
        }
        LeadIn { uniforms, first_row, periodic, share, samples, seconds, denoised }
    }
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

impl Conditioned {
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
