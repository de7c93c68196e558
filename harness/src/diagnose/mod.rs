//! `harness diagnose`: the measured-data loop of MEASURED_DATA.md.
//!
//! 1. The record ([`record`]) drives the scenario's sources (the road unit,
//!    replayed as a `table` profile) and is compared on its other columns.
//! 2. Run as declared: the error before ([`error`]) and the noise floor.
//!    `none` when both parts are within 1.5 x the noise floor.
//! 3. Re-identify the uncertain parameters (bounded grid + Nelder-Mead on the
//!    mean nrmse^2 of the fit part, [`fit`]): `parameter` when that alone
//!    brings both parts within 1.5 x the noise floor.
//! 4. Trace: each effect of the vocabulary ([`effects`]) whose unit is in the
//!    scenario is fitted by re-simulating (candidates spread over
//!    `threads` worker threads, each with its own loaded scenario); the sensor
//!    effects (delay, gain, offset, per channel) are fitted on the declared
//!    run's output without re-simulating. Evidence (the residual's
//!    signature: harmonics, switching with the sign of a rate, dead zones,
//!    polarity and steady deficits, phase lag, amplitude
//!    dependence, ripple) is reported beside each. Every candidate whose
//!    unit is in the scenario counts as plausible and is fitted: the
//!    evidence informs the reader, it does not prune, since a threshold on a
//!    weak signature could drop the right effect.
//! 5. Select the lowest AIC (n ln(SSR/n) + 2k on the fit part, SSR normalised
//!    per channel), if it beats the declared model by more than
//!    [`AIC_MARGIN`] and lowers the held-out error. While the held-out error
//!    is still above 1.5 x its noise floor, seek a second effect among the
//!    first round's [`SECOND_ROUND`] next best, each fitted again on top of
//!    the first, kept only if it pays the same way against the first.
//!    `effect` when the held-out error ends within 1.5 x the held-out noise
//!    floor; otherwise `unexplained`, and no fix is proposed. Two effects
//!    selected are refitted together.
//! 6. Write ([`report`]) report.json, report.md, calibrated.toml, one
//!    re-packaged FMU per instance the selection sets
//!    (DIR/<instance>_calibrated.fmu, its start values carry the selection:
//!    calibrated.toml runs them, and so can any FMI tool), the driving
//!    tables, measured_vs_simulated.png and residual_spectrum.png.

pub mod effects;
pub mod error;
pub mod fit;
pub mod record;
pub mod report;

use crate::master::{Master, RunResult};
use crate::scenario::{Overrides, Port, Scenario, ScenarioError, StartValue};
use error::{Errors, NoiseFloor, Split};
use model_description::{Causality, VariableKind};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// How close to the noise floor counts as explained.
pub const FLOOR_FACTOR: f64 = 1.5;
/// AIC improvement an effect must bring over what it is added to.
pub const AIC_MARGIN: f64 = 10.0;
/// How many of the first round's next best unit effects a second effect is
/// sought among (besides every sensor effect, which costs no simulation).
pub const SECOND_ROUND: usize = 4;

#[derive(Debug, thiserror::Error)]
pub enum DiagnoseError {
    #[error(transparent)]
    Record(#[from] record::RecordError),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("{0}")]
    Bad(String),
    #[error("simulation failed: {0}")]
    Run(String),
    #[error("{0}")]
    Io(String),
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
    /// Simulations per fit at most.
    pub budget: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options { uncertain: Vec::new(), held_out: 0.3, threads: 2, budget: 30 }
    }
}

/// A start value the loop sets: instance, variable, value.
#[derive(Debug, Clone)]
pub struct Setting {
    pub instance: String,
    pub variable: String,
    pub value: StartValue,
}

/// The measurement layer on one channel: y = gain * y_sim(t - tau) + offset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    pub channel: usize,
    pub tau: f64,
    pub gain: f64,
    pub offset: f64,
}

impl Sensor {
    pub fn identity(channel: usize) -> Sensor {
        Sensor { channel, tau: 0.0, gain: 1.0, offset: 0.0 }
    }

    /// The parameter a sensor effect fits: `tau`, `gain` or `offset` (by
    /// parameter or by effect name).
    fn field(&mut self, name: &str) -> &mut f64 {
        match name {
            "tau" | "sensor_delay" => &mut self.tau,
            "gain" | "sensor_gain" => &mut self.gain,
            _ => &mut self.offset,
        }
    }
}

/// A candidate explanation after its fit.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    pub effect: String,
    pub instance: String,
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
    /// Parameters it brings.
    pub k: usize,
    pub evidence: String,
    pub evidence_score: f64,
    pub simulations: usize,
    #[serde(skip)]
    pub settings: Vec<Setting>,
    #[serde(skip)]
    pub sensor: Option<Sensor>,
    #[serde(skip)]
    pub errors: Errors,
}

/// One scenario loaded for re-simulation, with its original start values.
pub struct Evaluator {
    pub scenario: Scenario,
    original: Vec<Vec<(Port, StartValue)>>,
}

impl Evaluator {
    pub fn load(path: &Path, overrides: &Overrides) -> Result<Evaluator, DiagnoseError> {
        let scenario = Scenario::load(path, overrides)?;
        let original = scenario.instances.iter().map(|i| i.starts.clone()).collect();
        Ok(Evaluator { scenario, original })
    }

    /// Runs with these start values on top of the scenario's.
    pub fn run(&mut self, settings: &[Setting]) -> Result<RunResult, DiagnoseError> {
        for (inst, orig) in self.scenario.instances.iter_mut().zip(&self.original) {
            inst.starts = orig.clone();
        }
        for s in settings {
            let i = self
                .scenario
                .instances
                .iter()
                .position(|x| x.name == s.instance)
                .ok_or_else(|| DiagnoseError::Bad(format!("no instance '{}'", s.instance)))?;
            let inst = &mut self.scenario.instances[i];
            let v = inst.fmu.variable(&s.variable).ok_or_else(|| DiagnoseError::Bad(format!("{} has no variable '{}'", s.instance, s.variable)))?;
            let port = Port { instance: i, name: format!("{}.{}", s.instance, s.variable), vr: v.value_reference, ty: v.kind.base_type(), causality: v.causality };
            inst.starts.retain(|(p, _)| p.name != port.name);
            inst.starts.push((port, s.value.clone()));
        }
        let mut m = Master::new(&self.scenario).map_err(|e| DiagnoseError::Run(e.to_string()))?;
        m.run(|_| {}).map_err(|e| DiagnoseError::Run(e.to_string()))
    }
}

/// The simulated channels at the record's times, through the measurement layer.
pub fn sampled(r: &RunResult, channels: &[String], at: &[f64], sensor: Option<Sensor>) -> Result<Vec<Vec<f64>>, DiagnoseError> {
    channels
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let v = r.column(name).ok_or_else(|| DiagnoseError::Run(format!("the run did not record {name}")))?;
            if v.iter().any(|x| !x.is_finite()) {
                return Err(DiagnoseError::Run(format!("{name} is not finite")));
            }
            Ok(match sensor {
                Some(s) if s.channel == c => {
                    let shifted: Vec<f64> = at.iter().map(|t| t - s.tau).collect();
                    error::sample(&r.times, &v, &shifted).into_iter().map(|y| s.gain * y + s.offset).collect()
                }
                _ => error::sample(&r.times, &v, at),
            })
        })
        .collect()
}

/// What the loop concluded.
#[derive(Debug, Clone, Serialize)]
pub struct Selected {
    pub effect: String,
    pub instance: String,
    pub parameters: BTreeMap<String, f64>,
    pub uncertainty: BTreeMap<String, Option<f64>>,
}

/// The diagnosis (report.json).
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub scenario: String,
    pub record: String,
    pub channels: Vec<String>,
    /// Driving columns and the instance each replaces.
    pub driving: BTreeMap<String, String>,
    /// Noise floor (nrmse of a perfect model) on the fit part.
    pub noise_floor: f64,
    pub noise_floor_held_out: f64,
    pub noise_sigma: BTreeMap<String, f64>,
    pub samples_fit: usize,
    pub samples_held_out: usize,
    pub error_before: Errors,
    /// The uncertain parameters re-identified (may be empty).
    pub parameters_fit: Option<Candidate>,
    pub candidates: Vec<Candidate>,
    pub verdict: String,
    pub selected: Vec<Selected>,
    pub error_after: Errors,
    pub calibrated_scenario: String,
    /// The re-packaged FMUs (instance -> file) whose start values carry the
    /// selected parameters; calibrated.toml runs them.
    pub calibrated_fmus: BTreeMap<String, String>,
    pub notes: Vec<String>,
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

/// The declared value of a Real parameter: the scenario's start, else the FMU's.
fn declared(s: &Scenario, name: &str) -> Option<f64> {
    let (inst, var) = name.split_once('.')?;
    let i = s.instances.iter().find(|x| x.name == inst)?;
    for (p, v) in &i.starts {
        if p.name == name {
            if let StartValue::Real(x) = v {
                return Some(*x);
            }
        }
    }
    match &i.fmu.variable(var)?.kind {
        VariableKind::Real(r) => r.start,
        _ => None,
    }
}

struct Context<'a> {
    channels: &'a [String],
    at: &'a [f64],
    meas: &'a [Vec<f64>],
    split: &'a Split,
}

impl Context<'_> {
    fn n(&self) -> usize {
        self.split.fit.len() * self.channels.len()
    }
    fn score(&self, r: &RunResult, sensor: Option<Sensor>) -> Result<(f64, Vec<Vec<f64>>), DiagnoseError> {
        let sim = sampled(r, self.channels, self.at, sensor)?;
        Ok((error::objective(self.meas, &sim, self.split), sim))
    }
}

/// What a candidate is fitted on top of: the declared model (empty), or the
/// effect selected in the first round (its start values and sensor).
#[derive(Debug, Clone, Default)]
struct Base {
    settings: Vec<Setting>,
    sensor: Option<Sensor>,
    /// The first effect's name and instance.
    name: Option<(String, String)>,
    /// The parameters the first effect brings (0 on the declared model).
    k: usize,
}

/// Fits start values `params` (Real, bounded) on top of `fixed` by
/// re-simulating, scored through the measurement layer `sensor`.
fn fit_settings(ev: &mut Evaluator, cx: &Context, params: &[(String, String, fit::Dim)], fixed: &[Setting], sensor: Option<Sensor>, start: Option<&[f64]>, budget: usize) -> (Vec<f64>, usize) {
    let make = |x: &[f64]| -> Vec<Setting> {
        let mut s = fixed.to_vec();
        for ((inst, var, _), &v) in params.iter().zip(x) {
            s.push(Setting { instance: inst.clone(), variable: var.clone(), value: StartValue::Real(v) });
        }
        s
    };
    let dims: Vec<fit::Dim> = params.iter().map(|p| p.2).collect();
    let m = fit::minimize(&dims, start, budget, |x| match ev.run(&make(x)).and_then(|r| cx.score(&r, sensor)) {
        Ok((v, _)) => v,
        Err(_) => f64::INFINITY,
    });
    (m.x, m.evaluations)
}

/// A candidate from its run: `run` with `settings` (all of them, the base's
/// included) through `sensor`; the evidence is read in the residual of
/// `base_run`, the model it is added to.
#[allow(clippy::too_many_arguments)]
fn candidate(
    cx: &Context,
    effect: &str,
    instance: &str,
    names: &[&str],
    x: &[f64],
    settings: Vec<Setting>,
    sensor: Option<Sensor>,
    run: &RunResult,
    base_run: &RunResult,
    base: &Base,
) -> Result<Candidate, DiagnoseError> {
    let (obj, sim) = cx.score(run, sensor)?;
    let errors = error::errors(cx.channels, cx.meas, &sim, cx.split);
    let k = x.len().max(1) + base.k;
    // Evidence: on the channel with the largest residual (sensor: its channel).
    let base_sim = sampled(base_run, cx.channels, cx.at, base.sensor)?;
    let worst = sensor.filter(|_| effect.starts_with("sensor_")).map(|s| s.channel).unwrap_or_else(|| {
        (0..cx.channels.len()).fold(0, |w, c| if error::nrmse(&cx.meas[c], &base_sim[c]) > error::nrmse(&cx.meas[w], &base_sim[w]) { c } else { w })
    });
    let (text, score) = effects::evidence(effect, cx.at, &cx.meas[worst], &base_sim[worst]);
    Ok(Candidate {
        effect: effect.to_string(),
        instance: instance.to_string(),
        parameters: names.iter().zip(x).map(|(n, v)| (n.to_string(), *v)).collect(),
        on_top_of: base.name.as_ref().map(|(e, i)| format!("{e} on {i}")),
        error_after: errors.total,
        held_out_after: errors.held_out,
        per_channel_after: errors.per_channel.clone(),
        aic: error::aic(obj, cx.n(), k),
        objective: obj,
        k,
        evidence: format!("{}: {text}", cx.channels[worst]),
        evidence_score: score,
        simulations: 0,
        settings,
        sensor,
        errors,
    })
}

/// The sensor candidates of one channel, fitted on `base_run` without
/// re-simulating. On top of a first sensor effect only the same channel's
/// other sensor effects are tried (the layer holds one channel).
fn sensor_candidates(cx: &Context, base_run: &RunResult, base: &Base, c: usize) -> Result<Vec<Candidate>, DiagnoseError> {
    let s0 = match base.sensor {
        Some(s) if s.channel != c => return Ok(vec![]),
        Some(s) => s,
        None => Sensor::identity(c),
    };
    let taken = |e: &str| base.name.as_ref().is_some_and(|(n, _)| n == e);
    let name = &cx.channels[c];
    let fit = cx.split.fit.clone();
    let raw = sampled(base_run, cx.channels, cx.at, Some(Sensor { gain: 1.0, offset: 0.0, ..s0 }))?;
    let now = sampled(base_run, cx.channels, cx.at, Some(s0))?;
    let mut out = Vec::new();
    let make = |effect: &str, names: &[&str], x: &[f64], s: Sensor| candidate(cx, effect, name, names, x, base.settings.clone(), Some(s), base_run, base_run, base);
    // Offset and gain: linear least squares, closed form.
    if !taken("sensor_offset") {
        let (m, s) = (&cx.meas[c][fit.clone()], &now[c][fit.clone()]);
        let offset = s0.offset + m.iter().zip(s).map(|(m, s)| m - s).sum::<f64>() / m.len() as f64;
        out.push(make("sensor_offset", &["offset"], &[offset], Sensor { offset, ..s0 })?);
    }
    if !taken("sensor_gain") {
        let (m, y) = (&cx.meas[c][fit.clone()], &raw[c][fit.clone()]);
        let yy: f64 = y.iter().map(|x| x * x).sum();
        let gain = if yy > 0.0 { m.iter().zip(y).map(|(m, y)| (m - s0.offset) * y).sum::<f64>() / yy } else { 1.0 };
        out.push(make("sensor_gain", &["gain"], &[gain], Sensor { gain, ..s0 })?);
    }
    if !taken("sensor_delay") {
        // A dense scan (cheap, no simulation; the objective is periodic in
        // tau on a harmonic signal), then a bounded refinement around the best.
        let span = cx.at[cx.at.len() - 1] - cx.at[0];
        let tmax = effects::MAX_DELAY_FRACTION * span;
        let score = |tau: f64| cx.score(base_run, Some(Sensor { tau, ..s0 })).map(|x| x.0).unwrap_or(f64::INFINITY);
        let n = 400;
        let (mut best, mut bt) = (f64::INFINITY, 0.0);
        for k in 0..=n {
            let tau = tmax * k as f64 / n as f64;
            let v = score(tau);
            if v < best {
                best = v;
                bt = tau;
            }
        }
        let dt = tmax / n as f64;
        let m = fit::minimize(&[fit::Dim { lo: (bt - dt).max(0.0), hi: bt + dt, log: false }], Some(&[bt]), 40, |x| score(x[0]));
        let tau = m.x[0];
        out.push(make("sensor_delay", &["tau"], &[tau], Sensor { tau, ..s0 })?);
    }
    Ok(out)
}

/// One unit-effect job: the effect and the instance it is tried on.
#[derive(Clone)]
struct Job {
    effect: effects::Effect,
    instance: String,
}

fn run_job(ev: &mut Evaluator, cx: &Context, job: &Job, base_run: &RunResult, base: &Base, budget: usize) -> Result<Candidate, DiagnoseError> {
    let mut fixed = base.settings.clone();
    fixed.extend(job.effect.switches.iter().map(|v| Setting { instance: job.instance.clone(), variable: v.to_string(), value: StartValue::Boolean(true) }));
    let params: Vec<(String, String, fit::Dim)> = job.effect.params.iter().map(|p| (job.instance.clone(), p.name.to_string(), p.dim)).collect();
    let (x, sims) = if params.is_empty() { (vec![], 0) } else { fit_settings(ev, cx, &params, &fixed, base.sensor, None, budget) };
    let mut settings = fixed;
    for ((inst, var, _), &v) in params.iter().zip(&x) {
        settings.push(Setting { instance: inst.clone(), variable: var.clone(), value: StartValue::Real(v) });
    }
    let names: Vec<&str> = job.effect.params.iter().map(|p| p.name).collect();
    let run = ev.run(&settings)?;
    let mut c = candidate(cx, job.effect.name, &job.instance, &names, &x, settings, base.sensor, &run, base_run, base)?;
    c.simulations = sims + 1;
    Ok(c)
}

/// Every candidate on top of `base`: the unit-effect jobs spread over
/// `threads` workers (each loads its own scenario), then the sensor effects
/// on `base_run`. A job that fails becomes a note.
#[allow(clippy::too_many_arguments)]
fn trace(
    scenario_path: &Path,
    overrides: &Overrides,
    cx: &Context,
    jobs: &[Job],
    sensor_channels: &[usize],
    base_run: &RunResult,
    base: &Base,
    options: &Options,
    notes: &mut Vec<String>,
) -> Result<Vec<Candidate>, DiagnoseError> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, Result<Candidate, DiagnoseError>)>> = Mutex::new(Vec::new());
    let threads = options.threads.max(1).min(jobs.len().max(1));
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| {
                let mut ev = match Evaluator::load(scenario_path, overrides) {
                    Ok(ev) => ev,
                    Err(e) => {
                        results.lock().expect("lock").push((usize::MAX, Err(e)));
                        return;
                    }
                };
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    if k >= jobs.len() {
                        break;
                    }
                    let r = run_job(&mut ev, cx, &jobs[k], base_run, base, options.budget);
                    results.lock().expect("lock").push((k, r));
                }
            });
        }
    });
    let mut results = results.into_inner().expect("lock");
    results.sort_by_key(|r| r.0);
    let mut out = Vec::new();
    for (k, r) in results {
        match r {
            Ok(c) => out.push(c),
            Err(e) if k == usize::MAX => return Err(e),
            Err(e) => notes.push(format!("{} on {}: {e}", jobs[k].effect.name, jobs[k].instance)),
        }
    }
    for &c in sensor_channels {
        out.extend(sensor_candidates(cx, base_run, base, c)?);
    }
    Ok(out)
}

/// Two selected effects fitted one after the other: refits them together,
/// alternating the unit parameters (re-simulating, the sensor held) and the
/// sensor's parameter (on the run, no simulation), and keeps the result if
/// it fits better. The last candidate carries the joint fit.
fn refine_jointly(ev: &mut Evaluator, cx: &Context, chosen: &mut [Candidate], budget: usize) -> Result<(), DiagnoseError> {
    let last = chosen.last().expect("two effects").clone();
    let defs = effects::unit_effects();
    let mut params: Vec<(String, String, fit::Dim)> = Vec::new();
    for c in chosen.iter().filter(|c| !c.effect.starts_with("sensor_")) {
        let def = defs.iter().find(|d| d.name == c.effect).expect("a unit effect of the vocabulary");
        params.extend(def.params.iter().map(|p| (c.instance.clone(), p.name.to_string(), p.dim)));
    }
    let value_of = |settings: &[Setting], inst: &str, var: &str| settings.iter().find(|s| s.instance == inst && s.variable == var).and_then(|s| if let StartValue::Real(x) = s.value { Some(x) } else { None });
    let fixed: Vec<Setting> = last.settings.iter().filter(|s| !params.iter().any(|(i, v, _)| *i == s.instance && *v == s.variable)).cloned().collect();
    let mut x: Vec<f64> = params.iter().map(|(i, v, _)| value_of(&last.settings, i, v).expect("fitted")).collect();
    let mut sensor = last.sensor;
    let settings_of = |x: &[f64]| -> Vec<Setting> {
        let mut s = fixed.clone();
        s.extend(params.iter().zip(x).map(|((i, v, _), &x)| Setting { instance: i.clone(), variable: v.clone(), value: StartValue::Real(x) }));
        s
    };
    let sensor_field = chosen.iter().find(|c| c.effect.starts_with("sensor_")).map(|c| c.effect.clone());
    let mut sims = 0;
    for _ in 0..2 {
        if !params.is_empty() {
            let (nx, n) = fit_settings(ev, cx, &params, &fixed, sensor, Some(&x), budget);
            x = nx;
            sims += n;
        }
        if let (Some(field), Some(s0)) = (&sensor_field, sensor) {
            let run = ev.run(&settings_of(&x))?;
            sims += 1;
            let v0 = *s0.clone().field(field);
            let half = 0.5 * v0.abs() + 1e-12;
            let lo = if field == "sensor_delay" { (v0 - half).max(0.0) } else { v0 - half };
            let m = fit::minimize(&[fit::Dim { lo, hi: v0 + half, log: false }], Some(&[v0]), 40, |v| {
                let mut s = s0;
                *s.field(field) = v[0];
                cx.score(&run, Some(s)).map(|r| r.0).unwrap_or(f64::INFINITY)
            });
            let mut s = s0;
            *s.field(field) = m.x[0];
            sensor = Some(s);
        }
    }
    let settings = settings_of(&x);
    let run = ev.run(&settings)?;
    let (obj, _) = cx.score(&run, sensor)?;
    if obj >= last.objective {
        return Ok(());
    }
    let mut refined = candidate(cx, &last.effect, &last.instance, &[], &[], settings, sensor, &run, &run, &Base::default())?;
    // Parameters back into each selected effect.
    for c in chosen.iter_mut() {
        for (name, value) in c.parameters.iter_mut() {
            if let Some(k) = params.iter().position(|(i, v, _)| *i == c.instance && v == name) {
                *value = x[k];
            } else if let Some(mut s) = sensor.filter(|_| c.effect.starts_with("sensor_")) {
                *value = *s.field(name);
            }
        }
    }
    let last_c = chosen.last_mut().expect("two effects");
    refined.parameters = last_c.parameters.clone();
    refined.on_top_of = last_c.on_top_of.clone();
    refined.k = last_c.k;
    refined.aic = error::aic(obj, cx.n(), refined.k);
    refined.objective = obj;
    refined.evidence = format!("{} (refitted jointly with the first effect)", last_c.evidence);
    refined.simulations = last_c.simulations + sims;
    *last_c = refined;
    Ok(())
}

/// The standard deviation of each fitted parameter from the curvature of the
/// objective (f = SSR/n): var = 2 f / (n f''), by central differences of 5 %.
fn uncertainty(ev: &mut Evaluator, cx: &Context, c: &Candidate) -> BTreeMap<String, Option<f64>> {
    let mut out = BTreeMap::new();
    let f0 = c.objective;
    // The candidate's run, for its sensor's parameters (no simulation each).
    let run = match c.sensor {
        Some(_) => match ev.run(&c.settings) {
            Ok(r) => Some(r),
            Err(_) => return out,
        },
        None => None,
    };
    for (name, &x) in &c.parameters {
        let h = if x != 0.0 { 0.05 * x.abs() } else { 1e-6 };
        let sensor_field = run.is_some() && matches!(name.as_str(), "tau" | "gain" | "offset");
        let mut at = |dx: f64| -> Option<f64> {
            if sensor_field {
                let mut s = c.sensor.expect("checked");
                *s.field(name) = x + dx;
                cx.score(run.as_ref().expect("checked"), Some(s)).ok().map(|v| v.0)
            } else {
                let mut st = c.settings.clone();
                for s in &mut st {
                    if &s.variable == name || *name == format!("{}.{}", s.instance, s.variable) {
                        s.value = StartValue::Real(x + dx);
                    }
                }
                ev.run(&st).and_then(|r| cx.score(&r, c.sensor)).ok().map(|v| v.0)
            }
        };
        let (fp, fm) = (at(h), at(-h));
        let sigma = match (fp, fm) {
            (Some(fp), Some(fm)) => {
                let d2 = (fp - 2.0 * f0 + fm) / (h * h);
                (d2 > 0.0).then(|| (2.0 * f0 / (cx.n() as f64 * d2)).sqrt())
            }
            _ => None,
        };
        out.insert(name.clone(), sigma);
    }
    out
}

/// Runs the loop and writes DIR/report.json, DIR/report.md, DIR/calibrated.toml.
pub fn diagnose(scenario_path: &Path, record_path: &Path, out: &Path, options: &Options) -> Result<Report, DiagnoseError> {
    let rec = record::read(record_path)?;
    let plain = Scenario::load(scenario_path, &Overrides::default())?;
    let roles = record::classify(&rec, &plain)?;
    std::fs::create_dir_all(out).map_err(|e| DiagnoseError::Io(format!("creating {}: {e}", out.display())))?;
    let out_abs = std::fs::canonicalize(out).map_err(|e| DiagnoseError::Io(format!("{}: {e}", out.display())))?;
    // The driving tables, and the overrides that replay them.
    let mut overrides = Overrides { record: Some(roles.measured.clone()), ..Overrides::default() };
    let mut driving = BTreeMap::new();
    let mut tables = Vec::new();
    for d in &roles.driving {
        let table = out_abs.join(format!("driving_{}.csv", d.instance));
        record::write_table(&table, &record::driving_table(&rec, d)).map_err(|e| DiagnoseError::Io(format!("writing {}: {e}", table.display())))?;
        overrides.set.push(format!("{}.profile=table", d.instance));
        overrides.set.push(format!("{}.table_file={}", d.instance, table.display()));
        overrides.set.push(format!("{}.delay=0", d.instance));
        driving.insert(d.column.clone(), d.instance.clone());
        tables.push((d.instance.clone(), table));
    }
    let channels = roles.measured.clone();
    let at: Vec<f64> = rec.times[roles.window.clone()].to_vec();
    let meas: Vec<Vec<f64>> = channels.iter().map(|c| rec.column(c).expect("classified")[roles.window.clone()].to_vec()).collect();
    let split = Split::new(at.len(), options.held_out);
    let floor: NoiseFloor = error::noise_floor(&channels, &meas, &split);
    let cx = Context { channels: &channels, at: &at, meas: &meas, split: &split };
    let mut ev = Evaluator::load(scenario_path, &overrides)?;
    let mut notes = Vec::new();
    if plain.instances.iter().any(|i| i.fmu.model_identifier() == "bldc_actuator") {
        notes.push("cogging_torque fits t_cog with cog_order at the unit's value".to_string());
    }
    for d in &roles.driving {
        if !d.column.ends_with(".y") {
            notes.push(format!("{} drives {} after integration from rest at the first sample", d.column, d.instance));
        }
        for a in &d.also {
            notes.push(format!("{a} is a driving column of {} not used ({} is)", d.instance, d.column));
        }
    }
    let before = ev.run(&[])?;
    let (obj_before, sim_before) = cx.score(&before, None)?;
    let error_before = error::errors(&channels, &meas, &sim_before, &split);
    let aic_before = error::aic(obj_before, cx.n(), 0);
    let within = |e: &Errors| e.total <= FLOOR_FACTOR * floor.fit && e.held_out <= FLOOR_FACTOR * floor.held_out;

    let mut verdict = String::new();
    let mut selected = Vec::new();
    let mut error_after = error_before.clone();
    let mut settings = Vec::new();
    let mut sensor = None;
    let mut parameters_fit = None;
    let mut candidates = Vec::new();
    if within(&error_before) {
        verdict = "none".into();
    }
    // The uncertain parameters.
    let mut uncertain: Vec<(String, f64, f64)> = plain.uncertain.iter().map(|(p, lo, hi)| (p.name.clone(), *lo, *hi)).collect();
    for u in &options.uncertain {
        let (name, lo, hi) = parse_uncertain(u)?;
        let (inst, var) = name.split_once('.').ok_or_else(|| DiagnoseError::Bad(format!("--uncertain {u}: expected inst.param=lo..hi")))?;
        let ok = plain.instances.iter().find(|i| i.name == inst).and_then(|i| i.fmu.variable(var)).is_some_and(|v| v.causality == Causality::Parameter && matches!(v.kind, VariableKind::Real(_)));
        if !ok {
            return Err(DiagnoseError::Bad(format!("--uncertain {u}: {name} is not a Real parameter of the scenario")));
        }
        uncertain.retain(|x| x.0 != name);
        uncertain.push((name, lo, hi));
    }
    if verdict.is_empty() && !uncertain.is_empty() {
        let params: Vec<(String, String, fit::Dim)> = uncertain
            .iter()
            .map(|(n, lo, hi)| {
                let (i, v) = n.split_once('.').expect("checked");
                (i.to_string(), v.to_string(), fit::Dim::new(*lo, *hi))
            })
            .collect();
        let start: Option<Vec<f64>> = uncertain.iter().map(|(n, lo, hi)| declared(&plain, n).map(|x| x.clamp(*lo, *hi))).collect();
        let (x, sims) = fit_settings(&mut ev, &cx, &params, &[], None, start.as_deref(), options.budget * uncertain.len().max(1));
        let st: Vec<Setting> = params.iter().zip(&x).map(|((i, v, _), &x)| Setting { instance: i.clone(), variable: v.clone(), value: StartValue::Real(x) }).collect();
        let names: Vec<&str> = uncertain.iter().map(|u| u.0.as_str()).collect();
        let run = ev.run(&st)?;
        let mut c = candidate(&cx, "parameter", "", &names, &x, st, None, &run, &before, &Base::default())?;
        c.simulations = sims + 1;
        c.evidence = "re-identified within the declared bounds".into();
        if within(&c.errors) && c.aic < aic_before - AIC_MARGIN {
            verdict = "parameter".into();
            let unc = uncertainty(&mut ev, &cx, &c);
            for ((name, value), s) in c.parameters.iter().zip(&c.settings) {
                let moved = declared(&plain, name).is_none_or(|d| (value - d).abs() > 1e-3 * d.abs().max(1e-12));
                if moved {
                    selected.push(Selected {
                        effect: format!("parameter:{name}"),
                        instance: s.instance.clone(),
                        parameters: BTreeMap::from([(s.variable.clone(), *value)]),
                        uncertainty: BTreeMap::from([(s.variable.clone(), unc.get(name).copied().flatten())]),
                    });
                }
            }
            error_after = c.errors.clone();
            settings = c.settings.clone();
        }
        parameters_fit = Some(c);
    }
    if verdict.is_empty() {
        // Trace: every effect of the vocabulary whose unit is in the scenario.
        let mut jobs = Vec::new();
        for e in effects::unit_effects() {
            for inst in &plain.instances {
                if inst.fmu.model_identifier() == e.unit {
                    jobs.push(Job { effect: e.clone(), instance: inst.name.clone() });
                }
            }
        }
        let all_channels: Vec<usize> = (0..channels.len()).collect();
        candidates = trace(scenario_path, &overrides, &cx, &jobs, &all_channels, &before, &Base::default(), options, &mut notes)?;
        // Select by AIC; an effect must pay against what it is added to: a
        // lower AIC by the margin and a lower held-out error.
        let pays = |c: &Candidate, aic: f64, held_out: f64| c.error_after.is_finite() && c.aic < aic - AIC_MARGIN && c.held_out_after < held_out;
        let by_aic = |cs: &[Candidate]| cs.iter().filter(|c| c.error_after.is_finite()).min_by(|a, b| a.aic.total_cmp(&b.aic)).cloned();
        let explained = |c: &Candidate| c.held_out_after <= FLOOR_FACTOR * floor.held_out;
        let mut chosen: Vec<Candidate> = Vec::new();
        match by_aic(&candidates) {
            Some(b) if pays(&b, aic_before, error_before.held_out) => chosen.push(b),
            Some(b) => notes.push(format!("best candidate {} on {} does not pay: AIC {:.1} against {:.1} declared, held-out {:.4} against {:.4}", b.effect, b.instance, b.aic, aic_before, b.held_out_after, error_before.held_out)),
            None => notes.push("no candidate could be fitted".into()),
        }
        // A second effect, only while the first leaves the held-out error
        // above the floor, tried among the next best of the first round, and
        // kept only if it pays again on held-out data.
        if let Some(first) = chosen.first().cloned().filter(|c| !explained(c)) {
            let base = Base { settings: first.settings.clone(), sensor: first.sensor, name: Some((first.effect.clone(), first.instance.clone())), k: first.k };
            let base_run = ev.run(&base.settings)?;
            let mut next: Vec<&Candidate> = candidates.iter().filter(|c| c.error_after.is_finite() && !(c.effect == first.effect && c.instance == first.instance)).collect();
            next.sort_by(|a, b| a.aic.total_cmp(&b.aic));
            let next: Vec<(String, String)> = next.iter().take(SECOND_ROUND).map(|c| (c.effect.clone(), c.instance.clone())).collect();
            let jobs2: Vec<Job> = jobs.iter().filter(|j| next.iter().any(|(e, i)| e == j.effect.name && i == &j.instance)).cloned().collect();
            // The sensor effects cost no simulation: all of them are tried.
            let second = trace(scenario_path, &overrides, &cx, &jobs2, &all_channels, &base_run, &base, options, &mut notes)?;
            match by_aic(&second) {
                Some(b) if pays(&b, first.aic, first.held_out_after) => {
                    chosen.push(b);
                    refine_jointly(&mut ev, &cx, &mut chosen, options.budget)?;
                }
                Some(b) => notes.push(format!("second effect {} on {} on top of {} does not pay: AIC {:.1} against {:.1}, held-out {:.4} against {:.4}", b.effect, b.instance, first.effect, b.aic, first.aic, b.held_out_after, first.held_out_after)),
                None => {}
            }
            candidates.extend(second);
        }
        match chosen.last() {
            Some(last) if explained(last) => {
                verdict = "effect".into();
                // The uncertainties of every selected parameter, at the final fit.
                let mut all = last.clone();
                for c in &chosen {
                    all.parameters.extend(c.parameters.clone());
                }
                let unc = uncertainty(&mut ev, &cx, &all);
                for c in &chosen {
                    let unc = c.parameters.keys().map(|k| (k.clone(), unc.get(k).copied().flatten())).collect();
                    selected.push(Selected { effect: c.effect.clone(), instance: c.instance.clone(), parameters: c.parameters.clone(), uncertainty: unc });
                }
                error_after = last.errors.clone();
                settings = last.settings.clone();
                sensor = last.sensor;
            }
            Some(last) => {
                verdict = "unexplained".into();
                notes.push(format!(
                    "best explanation {}: held-out error {:.4} against 1.5 x noise floor {:.4}; no fix is proposed",
                    chosen.iter().map(|c| format!("{} on {}", c.effect, c.instance)).collect::<Vec<_>>().join(" + "),
                    last.held_out_after,
                    FLOOR_FACTOR * floor.held_out
                ));
            }
            None => verdict = "unexplained".into(),
        }
    }
    candidates.sort_by(|a, b| a.aic.total_cmp(&b.aic));
    let calibrated = out_abs.join("calibrated.toml");
    let calibrated_fmus = repack_selected(&plain, &settings, &out_abs)?;
    let report = Report {
        scenario: scenario_path.display().to_string(),
        record: record_path.display().to_string(),
        channels: channels.clone(),
        driving,
        noise_floor: floor.fit,
        noise_floor_held_out: floor.held_out,
        noise_sigma: floor.sigma.clone(),
        samples_fit: split.fit.len(),
        samples_held_out: split.held.len(),
        error_before,
        parameters_fit,
        candidates,
        verdict,
        selected,
        error_after,
        calibrated_scenario: calibrated.display().to_string(),
        calibrated_fmus,
        notes,
        settings,
        sensor,
    };
    report::write(&report, scenario_path, &out_abs, &tables, &channels)?;
    let after = match (&report.settings.is_empty(), report.sensor) {
        (true, None) => before,
        _ => ev.run(&report.settings)?,
    };
    let sim_after = sampled(&after, &channels, &at, report.sensor)?;
    if let Err(e) = report::plot(&out_abs.join("measured_vs_simulated.png"), &report, &at, &meas, &sim_before, &sim_after) {
        eprintln!("harness: no diagnose plot: {e}");
    }
    if let Err(e) = report::plot_spectra(&out_abs.join("residual_spectrum.png"), &report, &at, &meas, &sim_before, &sim_after) {
        eprintln!("harness: no residual spectrum plot: {e}");
    }
    Ok(report)
}

/// Writes DIR/<instance>_calibrated.fmu for each instance the selection sets:
/// its FMU with the selected values as start values.
fn repack_selected(plain: &Scenario, settings: &[Setting], out: &Path) -> Result<BTreeMap<String, String>, DiagnoseError> {
    let mut files = BTreeMap::new();
    for inst in &plain.instances {
        let values: Vec<(String, StartValue)> = settings.iter().filter(|s| s.instance == inst.name).map(|s| (s.variable.clone(), s.value.clone())).collect();
        if values.is_empty() {
            continue;
        }
        let dst = out.join(format!("{}_calibrated.fmu", inst.name));
        crate::repack::with_start_values(&inst.fmu_path, &dst, &values).map_err(|e| DiagnoseError::Io(format!("re-packaging {} for {}: {e}", inst.fmu_path.display(), inst.name)))?;
        files.insert(inst.name.clone(), dst.display().to_string());
    }
    Ok(files)
}

/// Where a diagnosis writes: the scenario's path made absolute.
pub fn absolute(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}
