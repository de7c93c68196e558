//! `harness diagnose`: the measured-data loop (docs/measured_data.md), six
//! stages, each a function with a typed result that the next one reads:
//!
//! 1. **Condition** ([`condition::condition`] -> [`condition::Conditioned`],
//!    then [`condition::Declared`]): the record's columns against the
//!    scenario ([`record`]), timestamps, the replay of the drive with its
//!    lead-in and its step by convergence, the start-up window skipped, the
//!    declared model on the compared window, and the noise floor (the
//!    drive's part included). Every channel passes a measurement layer: its
//!    sign and offset are fitted in closed form at every evaluation
//!    ([`layer`]).
//! 2. **Evidence** ([`evidence::read`] -> [`evidence::RecordEvidence`]):
//!    the model class the record shows before any fit (lines the drive
//!    does not hold, coherence), as signature kinds the units' effects
//!    declare.
//! 3. **Calibrate** ([`calibrate::calibrate`] -> [`calibrate::Calibrated`]):
//!    the uncertain parameters, globally in their boxes; a calibration that
//!    falls short is a `level` finding, not the end; identifiability.
//! 4. **Trace** ([`trace::trace`] -> [`trace::Traced`]): every declared
//!    effect and the sensor effects on top of the calibrated model, a
//!    second effect on top of the first.
//! 5. **Select** ([`select::select`] -> [`select::Selection`], no
//!    simulation): the verdict and the best model ("after", whatever the
//!    verdict); then its uncertainties, and its step checked for
//!    convergence ([`condition::Conditioned::converge_best`]).
//! 6. **Report** ([`report`]): report.json, report.md, calibrated.toml,
//!    DIR/<instance>_calibrated.fmu, the driving tables, the plots.
//!
//! [`diagnose`] runs them in order; the re-simulation they share is in
//! `evaluate`.

pub mod calibrate;
pub mod condition;
pub mod effects;
pub mod error;
mod evaluate;
pub mod evidence;
pub mod fit;
pub mod layer;
pub mod record;
pub mod report;
pub mod select;
pub mod trace;

use error::Errors;
pub use evaluate::sampled;
use evaluate::{uncertainty, Context, Evaluator};
use harness_system::scenario::{Scenario, ScenarioError, StartValue};
use model_description::Signature;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// How close to the noise floor counts as explained.
pub const FLOOR_FACTOR: f64 = 1.5;
/// An effect that leaves the held-out error above the floor is still found
/// when it divides the held-out error of the model it is added to (the
/// calibrated or the declared one) by at least this factor, and pays by AIC.
pub const FOUND_FACTOR: f64 = 5.0;
/// AIC improvement an effect must bring over what it is added to.
pub const AIC_MARGIN: f64 = 10.0;
/// How many of the first round's next best unit effects a second effect is
/// sought among (besides every sensor effect, which costs no simulation).
pub const SECOND_ROUND: usize = 4;
/// Nelder-Mead restarts at most after the calibration's local searches.
pub const CALIBRATION_RESTARTS: usize = 4;
/// How many unit effects, the best by their own fit, are refitted jointly
/// with the calibrated uncertain parameters.
pub const JOINT_REFITS: usize = 2;
/// A periodic drive whose periodic part holds less than this share of its
/// whole variance (its noise holds the rest) is replayed as that periodic part.
pub const DENOISE_BELOW: f64 = 0.99;
/// The most rounds of the alternating joint refit of two selected effects.
pub const JOINT_ROUNDS: usize = 6;
/// Samples over which the drive is faded in to measure the start-up transient.
pub const FADE_SAMPLES: usize = 5;
/// The longest lead-in, in periods of the drive (it is at most half the
/// record).
pub const LEAD_IN_PERIODS: f64 = 100.0;
/// A calibrated parameter this close to a bound (in the unit coordinate of
/// its box) is reported as at the bound.
pub const AT_BOUND: f64 = 1e-3;
/// The share of the noise floor that the replay's input interpolation may
/// cost at the dominant frequency (see `condition::replay_step`).
pub const STEP_LOSS_SHARE: f64 = 0.1;
/// The most the scenario's step is divided for the replay, by the
/// interpolation loss and then by convergence on the record's channels.
pub const MAX_CONVERGENCE_DIVISION: usize = 32;
/// A long record's calibration searches globally on a window of this many
/// periods of the dominant frequency, then finishes on the whole fit part
/// (`calibrate::search_window`, `calibrate::least_squares`)...
pub const WINDOW_PERIODS: f64 = 48.0;
/// ... when the fit part holds at least this many such windows.
pub const WINDOW_SHARE: f64 = 4.0;
/// How many times over the fit part a bounded run checks whether its
/// objective has passed what the minimiser needs (see [`Evaluator::objective`]).
pub const CHECKPOINTS: usize = 16;

#[derive(Debug, thiserror::Error)]
pub enum DiagnoseError {
    #[error(transparent)]
    Record(#[from] record::RecordError),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// An effect an FMU declares does not fit its variables.
    #[error(transparent)]
    Effect(#[from] effects::EffectError),
    #[error("{0}")]
    Bad(String),
    #[error("simulation failed: {0}")]
    Run(String),
    #[error("{0}")]
    Io(String),
    /// The worker threads (`--threads`) could not be started.
    #[error("cannot start the worker threads")]
    Workers(#[source] rayon::ThreadPoolBuildError),
}

/// Options of a diagnosis.
#[derive(Debug, Clone)]
pub struct Options {
    /// Extra or changed uncertain parameters: `inst.param=lo..hi`.
    pub uncertain: Vec<String>,
    /// The held-out fraction at the end of the record.
    pub held_out: f64,
    /// Worker threads for the candidates.
    pub threads: usize,
    /// Simulations per fitted dimension at most.
    pub budget: usize,
    /// The start-up window to skip [s]; None: none for a record that starts
    /// at rest, else from the model's own decay. Some(0): the record starts
    /// at rest, as the model does (its rates are integrated from rest).
    pub skip: Option<f64>,
    /// The largest sensor delay searched [s]; None: a tenth of the dominant period.
    pub max_delay: Option<f64>,
}

impl Default for Options {
    fn default() -> Self {
        Options { uncertain: Vec::new(), held_out: 0.3, threads: 2, budget: 30, skip: None, max_delay: None }
    }
}

/// What the loop concluded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    /// The declared model explains the record (within the noise floor).
    None,
    /// Re-identified uncertain parameters explain it.
    Parameter,
    /// One or two effects of the vocabulary explain it.
    Effect,
    /// Nothing in the vocabulary explains it; no fix is proposed.
    Unexplained,
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Verdict::None => "none",
            Verdict::Parameter => "parameter",
            Verdict::Effect => "effect",
            Verdict::Unexplained => "unexplained",
        })
    }
}

/// A start value the loop sets: instance, variable, value.
#[derive(Debug, Clone)]
pub struct Setting {
    pub instance: String,
    pub variable: String,
    pub value: StartValue,
}

/// A sensor effect on one channel: y = gain * y_sim(t - tau), before the
/// layer's sign and offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    pub channel: usize,
    pub tau: f64,
    pub gain: f64,
}

impl Sensor {
    pub fn identity(channel: usize) -> Sensor {
        Sensor { channel, tau: 0.0, gain: 1.0 }
    }

    /// The parameter a sensor effect fits: `tau` or `gain` (by parameter or
    /// by effect name).
    fn field(&mut self, name: &str) -> &mut f64 {
        match name {
            "tau" | "sensor_delay" => &mut self.tau,
            _ => &mut self.gain,
        }
    }
}

/// A fitted dimension: instance, variable, box.
type FitParam = (String, String, fit::Dim);

/// A candidate explanation after its fit.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Candidate {
    pub effect: String,
    pub instance: String,
    /// The effect's parameters (and, refitted with it, the uncertain ones as `inst.var`).
    pub parameters: BTreeMap<String, f64>,
    /// The first effect this one was fitted on top of (second round).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub on_top_of: Option<String>,
    /// Fit part, total.
    pub error_after: f64,
    pub held_out_after: f64,
    pub per_channel_after: BTreeMap<String, f64>,
    pub aic: f64,
    /// The fit part's mean nrmse^2 the AIC is computed from.
    #[serde(skip)]
    pub objective: f64,
    /// Parameters it brings (with what it was fitted on top of).
    pub k: usize,
    /// The evidence kinds its unit declares for it.
    pub signatures: Vec<Signature>,
    pub evidence: String,
    pub evidence_score: f64,
    pub simulations: usize,
    /// Wall time of its fit on its worker thread [s].
    pub seconds: f64,
    #[serde(skip)]
    pub settings: Vec<Setting>,
    #[serde(skip)]
    pub sensor: Option<Sensor>,
    #[serde(skip)]
    pub errors: Errors,
    /// The effect's own fitted dimensions (for a joint refit).
    #[serde(skip)]
    pub dims: Vec<FitParam>,
}

/// The best model the loop found ("after"), reported every time.
#[derive(Debug, Clone, Serialize)]
pub struct Best {
    /// `declared`, `calibrated`, or the effects, `effect on instance + ...`.
    pub model: String,
    pub parameters: BTreeMap<String, f64>,
    /// The model it is measured against, and that model's held-out error.
    pub reference: String,
    pub reference_held_out: f64,
    /// The share of the reference's held-out mean square above the noise
    /// floor that the best model explains (1: down to the floor).
    pub explained_share: f64,
    /// Its held-out error in noise floors (1: a perfect model).
    pub floors: f64,
    /// What the calibration found on the way (`at the bound of its box`, `at
    /// its physical limit`, `worse than the mean`).
    pub flags: Vec<String>,
}

/// A calibrated parameter's relative deviation above this: the record does
/// not pin it.
pub const UNPINNED: f64 = 1.0;
/// Two calibrated parameters correlated beyond this trade almost exactly:
/// the record pins a combination of them.
pub const TIED: f64 = 0.99;

/// Whether the record pins a calibrated parameter (report.json `identifiability`).
#[derive(Debug, Clone, Serialize)]
pub struct Identified {
    pub parameter: String,
    pub value: f64,
    /// Its standard deviation over its value (Gauss-Newton; None where the
    /// curvature is singular).
    pub relative_sigma: Option<f64>,
    /// False: fixed at its calibrated value while the effects are traced.
    pub pinned: bool,
    /// The parameters it trades with, and the correlation.
    pub trades_with: Vec<String>,
}

/// A selected explanation.
#[derive(Debug, Clone, Serialize)]
pub struct Selected {
    pub effect: String,
    pub instance: String,
    pub parameters: BTreeMap<String, f64>,
    pub uncertainty: BTreeMap<String, Option<f64>>,
}

/// What conditioning found and did (report.json `conditioning`).
#[derive(Debug, Clone, Serialize)]
pub struct Conditioning {
    pub timestamps: condition::Timestamps,
    /// The record's end when it stops before the scenario (the span diagnosed).
    pub stop: Option<f64>,
    /// The model's start when it starts before the record's first sample
    /// (the lead-in) [s].
    pub start: Option<f64>,
    /// How long before the record's first sample the model starts, on the
    /// drive's periodic part [s] (0: at the first sample).
    pub lead_in: f64,
    /// For a record in motion: the least share of a driving column's variance
    /// its periodic part holds, and the periods of its fundamental the record
    /// spans (a lead-in needs [`condition::PERIODIC_SHARE`] over
    /// [`condition::PERIODIC_MIN_PERIODS`]).
    pub periodic_share: Option<f64>,
    pub periodic_periods: Option<f64>,
    /// The start-up window skipped [s], and how it was chosen.
    pub skip: f64,
    pub skip_source: String,
    /// Dominant frequency of the record (of the drive when there is one) [Hz].
    pub dominant_frequency: f64,
    pub samples_per_period: f64,
    /// The largest sensor delay searched [s].
    pub max_delay: f64,
    /// Per driving column, how exactly the run replays it.
    pub replay: Vec<ReplayFigure>,
    /// The scenario's communication step and the replay's [s] (divided so
    /// that `input_interpolation_loss` stays within a tenth of the noise
    /// floor, at most [`condition::MAX_STEP_DIVISION`] times).
    pub step_scenario: f64,
    pub step: f64,
    /// The convergence check of the replay's step: per step tried, the
    /// run's difference from the run at half that step (mean over channels,
    /// of the spread); the step is halved while that is above a tenth of
    /// the noise floor, up to [`MAX_CONVERGENCE_DIVISION`] times the
    /// scenario's step.
    pub step_convergence: Vec<StepCheck>,
    /// Whether the drive is replayed as its periodic part (a noisy periodic drive).
    pub drive_denoised: bool,
    /// Per driving column, its noise standard deviation (in its unit).
    pub drive_noise_sigma: BTreeMap<String, f64>,
    /// The share of the amplitude at the dominant frequency that linear
    /// interpolation between communication points loses at `step`.
    pub input_interpolation_loss: f64,
    /// For a sub-harmonic answer on a lead-in: the start of each version of
    /// the orbit the model may start on [s] (empty otherwise).
    pub orbit_starts: Vec<f64>,
}

/// One check of the replay's step: the model run at `step` and at half of
/// it, and their difference (mean over channels of the rms difference over
/// the spread).
#[derive(Debug, Clone, Serialize)]
pub struct StepCheck {
    /// `declared` (before any fit) or `best` (the best model found).
    pub model: String,
    pub step: f64,
    pub difference: f64,
}

/// How exactly the replayed source reproduces its driving column, compared
/// at the record's samples after the mean the replay removes.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayFigure {
    pub column: String,
    /// Samples of the record per sample of the replayed table's grid.
    pub upsampling: usize,
    /// The mean removed from a rate or acceleration column.
    pub offset_removed: Option<f64>,
    /// nrmse of the replayed signal against the column.
    pub nrmse: f64,
    /// Amplitude at the dominant frequency, replayed / measured.
    pub amplitude_ratio: f64,
}

/// The calibration of the uncertain parameters (report.json `calibration`).
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    pub parameters: BTreeMap<String, f64>,
    pub bounds: BTreeMap<String, (f64, f64)>,
    /// Parameters that ended at a bound of their box.
    pub at_bound: Vec<String>,
    /// Those of them whose bound is the variable's own declared limit (its
    /// min or max, such as 0 for a damping), which no box can widen.
    pub at_physical_limit: Vec<String>,
    /// The fit part's error after calibration, and whether it is still worse
    /// than predicting each channel's mean (error >= 1).
    pub error: f64,
    pub held_out: f64,
    pub worse_than_mean: bool,
    /// Starting points of the global stage and local searches run.
    pub starts: usize,
    pub local_searches: usize,
    pub simulations: usize,
}

/// Where a diagnosis spent its time (report.json `timing`).
#[derive(Debug, Clone, Serialize, Default)]
pub struct Timing {
    /// The whole diagnosis [s].
    pub seconds: f64,
    /// One run of the model as declared over the whole record [s].
    pub one_run_seconds: f64,
    pub stages: Vec<StageTime>,
    #[serde(skip)]
    started: Option<std::time::Instant>,
}

/// One stage of the loop: its wall time, and the simulations it ran where
/// they are counted (each over the fit part or the whole record).
#[derive(Debug, Clone, Serialize)]
pub struct StageTime {
    pub stage: String,
    pub seconds: f64,
    pub simulations: Option<usize>,
}

impl Timing {
    fn start() -> Timing {
        Timing { started: Some(std::time::Instant::now()), ..Timing::default() }
    }
    /// Closes the stage that ran since the last one closed.
    fn lap(&mut self, stage: &str, simulations: Option<usize>) {
        let now = self.started.map_or(0.0, |s| s.elapsed().as_secs_f64());
        self.stages.push(StageTime { stage: stage.into(), seconds: now - self.seconds, simulations });
        self.seconds = now;
    }
}

/// The diagnosis (report.json).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub scenario: String,
    pub record: String,
    pub channels: Vec<String>,
    /// Driving columns and the instance each replaces.
    pub driving: BTreeMap<String, String>,
    pub conditioning: Conditioning,
    /// Noise floor (nrmse of a perfect model) on the fit part.
    pub noise_floor: f64,
    pub noise_floor_held_out: f64,
    /// The floor's parts (fit, held-out): the measured channels' own noise,
    /// and the drive's noise as the model answers it (added in quadrature).
    pub noise_floor_measured: (f64, f64),
    pub noise_floor_drive: (f64, f64),
    pub noise_sigma: BTreeMap<String, f64>,
    pub samples_fit: usize,
    pub samples_held_out: usize,
    pub error_before: Errors,
    /// The measurement layer of the declared model and of the result: per
    /// channel, its sign (-1: the channel's polarity is reversed) and offset.
    pub layer_before: BTreeMap<String, layer::ChannelLayer>,
    pub layer_after: BTreeMap<String, layer::ChannelLayer>,
    pub calibration: Option<Calibration>,
    /// The calibrated model as a candidate (None without uncertain parameters).
    pub parameters_fit: Option<Candidate>,
    pub candidates: Vec<Candidate>,
    pub verdict: Verdict,
    pub selected: Vec<Selected>,
    /// The best model found, whatever the verdict: "after".
    pub best: Best,
    pub error_after: Errors,
    /// What the record showed before any fit, and the calibration's finding.
    pub evidence: evidence::RecordEvidence,
    /// Which calibrated parameters the record pins, and which trade off.
    pub identifiability: Vec<Identified>,
    /// Findings that could be read two ways (a delay near half a period).
    pub ambiguous: Vec<String>,
    pub calibrated_scenario: String,
    /// The re-packaged FMUs (instance -> file) whose start values carry the
    /// selected parameters; calibrated.toml runs them.
    pub calibrated_fmus: BTreeMap<String, String>,
    pub notes: Vec<String>,
    pub timing: Timing,
    /// The start values that replay the record: (instance, variable, value as text).
    #[serde(skip)]
    pub replay_settings: Vec<(String, String, String)>,
    #[serde(skip)]
    pub settings: Vec<Setting>,
    #[serde(skip)]
    pub sensor: Option<Sensor>,
}

/// Parses `inst.param=lo..hi`.
pub fn parse_uncertain(text: &str) -> Result<(String, f64, f64), DiagnoseError> {
    let bad = || DiagnoseError::Bad(format!("--uncertain {text}: expected inst.param=lo..hi"));
    let (name, range) = text.split_once('=').ok_or_else(bad)?;
    let (lo, hi) = range.split_once("..").ok_or_else(bad)?;
    let (lo, hi): (f64, f64) = (lo.trim().parse().map_err(|_| bad())?, hi.trim().parse().map_err(|_| bad())?);
    if lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less) {
        return Err(DiagnoseError::Bad(format!("--uncertain {text}: bounds [{lo}, {hi}] are not increasing")));
    }
    Ok((name.trim().to_string(), lo, hi))
}

/// Runs the loop and writes DIR/report.json, DIR/report.md, DIR/calibrated.toml,
/// the plots and DIR/report.html.
pub fn diagnose(
    scenario_path: &Path,
    record_path: &Path,
    out: &Path,
    options: &Options,
) -> Result<Report, DiagnoseError> {
    let mut timing = Timing::start();
    check_seconds(options)?;
    // 1. Condition: the record and its replay; 2. the evidence, the model
    // class the record shows before any fit (a sub-harmonic answer also
    // sets the orbit's versions the model may start on); then the declared
    // model on the window after its start-up, and the noise floor.
    let mut c = condition::condition(scenario_path, record_path, out, options)?;
    let mut record_evidence =
        evidence::read(&c.times, c.drive.as_deref(), c.f_dom, &c.channels, &c.meas, &c.channel_floor);
    c.with_orbits(&record_evidence, options)?;
    let mut ev = Evaluator::load(scenario_path, &c.replay_with_orbits())?;
    let one_run = std::time::Instant::now();
    let before = ev.run(&[])?;
    timing.one_run_seconds = one_run.elapsed().as_secs_f64();
    let replay = c.replay_figures(&before)?;
    let declared = c.declared(&mut ev, before, options)?;
    let (df, dh) = c.drive_floor(&mut ev, &declared.cx, &[], &declared.run)?;
    let cx = &declared.cx;
    let floor = error::noise_floor(&cx.channels, &cx.meas, &cx.split).with_drive(df, dh);
    let mut notes = c.notes.clone();
    for f in &record_evidence.findings {
        notes.push(format!("evidence ({}): {}", f.signature.as_str(), f.text));
    }
    let declared_within = calibrate::within(&declared.errors, &floor);
    timing.lap("conditioning, the run as declared and its start-up", None);
    // The units' warnings about the trial values (a potential without a
    // wall, a step that failed) are kept from the terminal from here on.
    let quiet = harness_host::fmu::QuietFmus::new();
    let unshown_before = harness_host::fmu::QuietFmus::unshown();
    // 3. Calibrate the uncertain parameters.
    let params = calibrate::uncertain(&c.plain, options)?;
    let cal = calibrate::calibrate(&c, declared, floor, &mut ev, params, declared_within, options)?;
    notes.extend(cal.notes.iter().cloned());
    record_evidence.findings.extend(cal.short.iter().cloned());
    if let Some(k) = &cal.calibration {
        timing.lap("calibration", Some(k.simulations));
    }
    // 4. Trace the declared effects, unless the declared or calibrated model explains the record.
    let traced = if declared_within || select::calibration_explains(&cal) {
        None
    } else {
        Some(trace::trace(&c, &cal, &record_evidence, &mut ev, options, &mut timing)?)
    };
    if let Some(t) = &traced {
        notes.extend(t.notes.iter().cloned());
    }
    // 5. Select: the verdict and the best model, its uncertainties, and its
    // parameters refined where its run needs a finer step than the declared one's.
    let selection = select::select(declared_within, &cal, traced.as_ref(), c.f_dom);
    notes.extend(selection.notes.iter().cloned());
    let cx = &cal.declared.cx;
    let (mut selected, correlated) = with_uncertainty(&mut ev, cx, &selection.explanation, &c.plain);
    notes.extend(correlated);
    let mut best = selection.best.clone();
    if !best.is_declared() {
        let (refined, step_notes) = c.converge_best(&mut ev, cx, &mut best, &mut selected, options)?;
        notes.extend(step_notes);
        if let Some(refined) = refined {
            ev = refined;
        }
    }
    let after = if best.is_declared() { cal.declared.run.clone() } else { ev.run(&best.settings)? };
    let layer_after = cx.layer(&after, best.sensor)?;
    let (_, sim_after) = cx.score(&after, best.sensor)?;
    let error_after = error::errors(&c.channels, &cx.meas, &sim_after, &cx.split);
    for (channel, l) in &layer_after {
        if l.sign < 0.0 {
            notes.push(format!("{channel}: the polarity is reversed (the record holds minus the model's signal)"));
        }
    }
    timing.lap("selection, uncertainties and the final run", None);
    let summary = select::best(&best, &error_after, cal.declared.errors.held_out, &cal);
    drop(quiet);
    let unshown = harness_host::fmu::QuietFmus::unshown() - unshown_before;
    if unshown > 0 {
        eprintln!("diagnose: {unshown} warnings and errors of the units during the trial simulations were not shown");
    }
    // 6. Report.
    let (_, sim_before) = cx.score(&cal.declared.run, None)?;
    let mut candidates = traced.map(|t| t.candidates).unwrap_or_default();
    candidates.sort_by(|a, b| a.aic.total_cmp(&b.aic));
    let calibrated_fmus = repack_selected(&c.plain, &best.settings, &c.out)?;
    let report = Report {
        scenario: scenario_path.display().to_string(),
        record: record_path.display().to_string(),
        channels: c.channels.clone(),
        driving: c.driving.clone(),
        conditioning: conditioning(&c, cx, &cal.declared.skip_source, replay),
        noise_floor: cal.floor.fit,
        noise_floor_held_out: cal.floor.held_out,
        noise_floor_measured: (cal.floor.measured_fit, cal.floor.measured_held_out),
        noise_floor_drive: (cal.floor.drive_fit, cal.floor.drive_held_out),
        noise_sigma: cal.floor.sigma.clone(),
        samples_fit: cx.split.fit.len(),
        samples_held_out: cx.split.held.len(),
        error_before: cal.declared.errors.clone(),
        layer_before: cal.declared.layer.clone(),
        layer_after,
        calibration: cal.calibration.clone(),
        parameters_fit: cal.fit.clone(),
        candidates,
        verdict: selection.verdict,
        selected,
        best: summary,
        error_after,
        evidence: record_evidence,
        identifiability: cal.identifiability.clone(),
        ambiguous: selection.ambiguous.clone(),
        calibrated_scenario: c.out.join("calibrated.toml").display().to_string(),
        calibrated_fmus,
        notes,
        timing,
        replay_settings: c.replay_settings.clone(),
        settings: best.settings.clone(),
        sensor: best.sensor,
    };
    let tables = &c.replay.tables;
    report::write(&report, scenario_path, &c.out, tables, &c.channels)?;
    plots(&report, &c, cx, &sim_before, &sim_after);
    report::write_html(&c.out.join("report.html"), &report, &c.plain, &cx.at, &cx.meas, &sim_before, &sim_after)?;
    Ok(report)
}

/// `--skip` and `--max-delay`: finite seconds, 0 or more.
fn check_seconds(options: &Options) -> Result<(), DiagnoseError> {
    for (flag, v) in [("--skip", options.skip), ("--max-delay", options.max_delay)] {
        if let Some(v) = v {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(DiagnoseError::Bad(format!(
                    "{flag} {}: must be a finite number of seconds, 0 or more",
                    harness_system::scenario::secs(v)
                )));
            }
        }
    }
    Ok(())
}

/// What conditioning found and did (report.json `conditioning`), on the
/// compared window `cx` after the start-up chosen by `skip_source`.
fn conditioning(
    c: &condition::Conditioned,
    cx: &Context,
    skip_source: &str,
    replay: Vec<ReplayFigure>,
) -> Conditioning {
    Conditioning {
        timestamps: c.timestamps.clone(),
        stop: c.stop,
        start: c.replay.overrides.start,
        lead_in: c.lead_in,
        periodic_share: c.periodic_share,
        periodic_periods: c.periodic_periods,
        skip: cx.at[0] - c.times[0],
        skip_source: skip_source.to_string(),
        dominant_frequency: c.f_dom,
        samples_per_period: 1.0 / (c.f_dom * condition::cx_dt(&c.times)),
        max_delay: c.max_delay,
        replay,
        step_scenario: c.plain.experiment.step,
        step: c.step,
        step_convergence: c.convergence.clone(),
        drive_denoised: c.denoised,
        drive_noise_sigma: c.drive_sigma.clone(),
        input_interpolation_loss: condition::interpolation_loss(c.f_dom, c.step),
        orbit_starts: c.orbits.as_ref().map(|o| o.starts.clone()).unwrap_or_default(),
    }
}

/// measured_vs_simulated.png and residual_spectrum.png; a plot that cannot
/// be drawn is said and skipped.
fn plots(report: &Report, c: &condition::Conditioned, cx: &Context, sim_before: &[Vec<f64>], sim_after: &[Vec<f64>]) {
    if let Err(e) = report::plot(
        &c.out.join("measured_vs_simulated.png"),
        report,
        &c.plain,
        &cx.at,
        &cx.meas,
        sim_before,
        sim_after,
    ) {
        eprintln!("harness: no diagnose plot: {e}");
    }
    if let Err(e) = report::plot_spectra(
        &c.out.join("residual_spectrum.png"),
        report,
        &c.plain,
        &cx.at,
        &cx.meas,
        sim_before,
        sim_after,
    ) {
        eprintln!("harness: no residual spectrum plot: {e}");
    }
}

/// The selection with the uncertainty of each of its parameters
/// (Gauss-Newton at the selected values), and the notes on strongly
/// correlated pairs. Of a calibration, the parameters that moved from their
/// declared values are selected.
fn with_uncertainty(
    ev: &mut Evaluator,
    cx: &Context,
    e: &select::Explanation,
    plain: &Scenario,
) -> (Vec<Selected>, Vec<String>) {
    match e {
        select::Explanation::Nothing => (Vec::new(), Vec::new()),
        select::Explanation::Parameters(c) => {
            let (unc, notes) = uncertainty(ev, cx, c);
            let moved = |name: &String| {
                calibrate::declared_value(plain, name)
                    .is_none_or(|d| (c.parameters[name] - d).abs() > 1e-3 * d.abs().max(1e-12))
            };
            let selected = c
                .parameters
                .keys()
                .filter(|name| moved(name))
                .map(|name| {
                    let (instance, variable) = name.split_once('.').expect("inst.var");
                    Selected {
                        effect: format!("parameter:{name}"),
                        instance: instance.to_string(),
                        parameters: BTreeMap::from([(variable.to_string(), c.parameters[name])]),
                        uncertainty: BTreeMap::from([(variable.to_string(), unc.get(name).copied().flatten())]),
                    }
                })
                .collect();
            (selected, notes)
        }
        select::Explanation::Effects(chosen, all) => {
            let (unc, notes) = uncertainty(ev, cx, all);
            let selected = chosen
                .iter()
                .map(|c| Selected {
                    effect: c.effect.clone(),
                    instance: c.instance.clone(),
                    parameters: c.parameters.clone(),
                    uncertainty: c.parameters.keys().map(|k| (k.clone(), unc.get(k).copied().flatten())).collect(),
                })
                .collect();
            (selected, notes)
        }
    }
}

/// Writes DIR/<instance>_calibrated.fmu for each instance the selection sets:
/// its FMU with the selected values as start values.
fn repack_selected(
    plain: &Scenario,
    settings: &[Setting],
    out: &Path,
) -> Result<BTreeMap<String, String>, DiagnoseError> {
    let mut files = BTreeMap::new();
    for inst in &plain.instances {
        let values: Vec<(String, StartValue)> = settings
            .iter()
            .filter(|s| s.instance == inst.name)
            .map(|s| (s.variable.clone(), s.value.clone()))
            .collect();
        if values.is_empty() {
            continue;
        }
        let dst = out.join(format!("{}_calibrated.fmu", inst.name));
        harness_system::repack::with_start_values(&inst.fmu_path, &dst, &values).map_err(|e| {
            DiagnoseError::Io(format!("re-packaging {} for {}: {e}", inst.fmu_path.display(), inst.name))
        })?;
        files.insert(inst.name.clone(), dst.display().to_string());
    }
    Ok(files)
}

/// Where a diagnosis writes: the scenario's path made absolute.
pub fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}
