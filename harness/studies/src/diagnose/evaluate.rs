//! Re-simulation for the stages that fit: the scenario loaded once per
//! worker ([`Evaluator`]), the compared window ([`Context`]), runs stopped
//! early once their objective passes what a minimiser needs
//! ([`RunningBound`]), the fits of start values, the workers, and the
//! parameters' uncertainty.

use super::error::{self, Split};
use super::{fit, layer, Candidate, DiagnoseError, FitParam, Sensor, Setting, CALIBRATION_RESTARTS, CHECKPOINTS};
use harness_master::{Master, RunResult};
use harness_system::scenario::{Overrides, Port, Scenario, StartValue};
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::{Mutex, PoisonError};

/// The replay a scenario is loaded with: its overrides, and the versions
/// of a periodic orbit the model may start on.
#[derive(Clone, Default)]
pub struct Replay {
    pub overrides: Overrides,
    pub orbits: Option<Orbits>,
}

/// The versions of an orbit that repeats every q drive periods (a
/// sub-harmonic answer): the model starts at rest on the drive's periodic
/// part at each of these times, half a drive period apart, and each run
/// keeps the version that fits the record best (on `judge`, the whole
/// record). Half a period of a drive with odd symmetry mirrors the start (the
/// other well of a symmetric double well); q periods give the other phases.
#[derive(Clone)]
pub struct Orbits {
    pub starts: Vec<f64>,
    pub(super) judge: std::sync::Arc<Context>,
}

/// One scenario loaded for re-simulation, with its original start values.
pub struct Evaluator {
    pub scenario: Scenario,
    pub(super) original: Vec<Vec<(Port, StartValue)>>,
    orbits: Option<Orbits>,
}

impl Evaluator {
    pub fn load(path: &Path, replay: &Replay) -> Result<Evaluator, DiagnoseError> {
        let scenario = Scenario::load(path, &replay.overrides)?;
        // An FMU that cannot be loaded is the input's fault, as when the
        // scenario named it, not a failed simulation.
        harness_master::load_fmus(&scenario).map_err(|e| DiagnoseError::Bad(e.to_string()))?;
        let original = scenario.instances.iter().map(|i| i.starts.clone()).collect();
        Ok(Evaluator { scenario, original, orbits: replay.orbits.clone() })
    }

    /// The start times of the orbit's versions (the scenario's start alone
    /// without versions).
    fn starts(&self) -> Vec<f64> {
        match &self.orbits {
            Some(o) => o.starts.clone(),
            None => vec![self.scenario.experiment.start],
        }
    }

    /// Runs with these start values on top of the scenario's; with orbit
    /// versions, the version that fits the record best.
    pub fn run(&mut self, settings: &[Setting]) -> Result<RunResult, DiagnoseError> {
        let Some(orbits) = self.orbits.clone() else { return self.run_from(settings, None) };
        let mut best: Option<(f64, RunResult)> = None;
        for start in &orbits.starts {
            let r = self.run_from(settings, Some(*start))?;
            let v = orbits.judge.score(&r, None).map(|x| x.0).unwrap_or(f64::INFINITY);
            if best.as_ref().is_none_or(|b| v < b.0) {
                best = Some((v, r));
            }
        }
        Ok(best.expect("one version at least").1)
    }

    /// Runs from the first version (the longest lead-in), as a run without
    /// versions does: what the start-up window is measured on.
    pub(super) fn run_first(&mut self, settings: &[Setting]) -> Result<RunResult, DiagnoseError> {
        let first = self.orbits.as_ref().map(|o| o.starts[0]);
        self.run_from(settings, first)
    }

    /// Runs from `start` (the scenario's without one).
    fn run_from(&mut self, settings: &[Setting], start: Option<f64>) -> Result<RunResult, DiagnoseError> {
        self.set(settings)?;
        let own = self.scenario.experiment.start;
        if let Some(s) = start {
            self.scenario.experiment.start = s;
        }
        let r = Master::new(&self.scenario)
            .map_err(|e| DiagnoseError::Run(e.to_string()))
            .and_then(|mut m| m.run(|_| {}).map_err(|e| DiagnoseError::Run(e.to_string())));
        self.scenario.experiment.start = own;
        r
    }

    /// Runs with these start values up to the end of the fit part only
    /// (`cx.fit_stop`): what the fit part's objective and residuals read.
    /// The rows up to there are those of the whole run, since nothing
    /// before a time depends on the stop; the held-out part, a third of
    /// the record by default, is not simulated.
    pub(super) fn run_fit_part(&mut self, settings: &[Setting], cx: &Context) -> Result<RunResult, DiagnoseError> {
        self.run_fit_part_bounded(settings, cx, None, f64::INFINITY).map(|r| r.expect("no bound"))
    }

    /// The objective of the fit part ([`Context::score`]) for a minimiser
    /// that needs it exactly only where it is at most `bound` (see
    /// [`fit::minimize`]): the run stops as soon as the fit part's samples
    /// simulated so far prove the objective above the bound, and that
    /// lower bound is returned instead ([`RunningBound`]).
    pub(super) fn objective(
        &mut self,
        settings: &[Setting],
        cx: &Context,
        sensor: Option<Sensor>,
        bound: f64,
    ) -> Result<f64, DiagnoseError> {
        match self.run_fit_part_bounded(settings, cx, sensor, bound)? {
            Ok(r) => cx.score(&r, sensor).map(|x| x.0),
            Err(lower) => Ok(lower),
        }
    }

    /// The fit part's run, or (Err) the lower bound of its objective that
    /// passed `bound` when the run was stopped there. With orbit versions,
    /// the version with the lowest objective, each bounded by the best so far.
    pub(super) fn run_fit_part_bounded(
        &mut self,
        settings: &[Setting],
        cx: &Context,
        sensor: Option<Sensor>,
        bound: f64,
    ) -> Result<Result<RunResult, f64>, DiagnoseError> {
        let starts = self.starts();
        if starts.len() == 1 {
            return self.run_fit_part_from(settings, cx, sensor, bound);
        }
        let own = self.scenario.experiment.start;
        let (mut best, mut lowest): (Option<(f64, RunResult)>, f64) = (None, f64::INFINITY);
        for start in starts {
            self.scenario.experiment.start = start;
            let limit = best.as_ref().map_or(bound, |b| b.0.min(bound));
            let r = self.run_fit_part_from(settings, cx, sensor, limit);
            self.scenario.experiment.start = own;
            match r? {
                Ok(run) => {
                    let v = cx.score(&run, sensor).map(|x| x.0).unwrap_or(f64::INFINITY);
                    if best.as_ref().is_none_or(|b| v < b.0) {
                        best = Some((v, run));
                    }
                }
                Err(lower) => lowest = lowest.min(lower),
            }
        }
        Ok(match best {
            Some((v, run)) if v <= bound || !bound.is_finite() => Ok(run),
            Some((v, _)) => Err(v.min(lowest)),
            None => Err(lowest),
        })
    }

    fn run_fit_part_from(
        &mut self,
        settings: &[Setting],
        cx: &Context,
        sensor: Option<Sensor>,
        bound: f64,
    ) -> Result<Result<RunResult, f64>, DiagnoseError> {
        self.set(settings)?;
        let full_stop = self.scenario.experiment.stop;
        let e = &self.scenario.experiment;
        // The longest interval between two rows (the adaptive algorithm's
        // longest step; master.rs's default is 100 steps).
        let step = match e.algorithm {
            harness_system::scenario::Algorithm::Adaptive => e.max_step.unwrap_or(100.0 * e.step),
            _ => e.step,
        }
        .max(e.output_interval.unwrap_or(0.0));
        // Two rows past the last fit sample: the cubic of `error::sample`
        // reads two samples either side.
        self.scenario.experiment.stop = (cx.at[cx.split.fit.end - 1] + 3.0 * step).min(full_stop);
        let mut partial = RunResult {
            columns: self.scenario.record.iter().map(|p| p.name.clone()).collect(),
            ..RunResult::default()
        };
        let columns = cx
            .columns_of(&partial.columns)
            .ok_or_else(|| DiagnoseError::Run(format!("the run does not record all of {}", cx.channels.join(", "))))?;
        let mut by_column: Vec<Vec<f64>> = vec![Vec::new(); partial.columns.len()];
        let mut checkpoints = cx.checkpoints.iter().copied().filter(|_| bound.is_finite()).peekable();
        let mut running = RunningBound::new(cx);
        let mut passed = None;
        let result = {
            let mut sink = |t: f64, row: &[f64]| -> std::io::Result<()> {
                partial.times.push(t);
                for (column, v) in by_column.iter_mut().zip(row) {
                    column.push(*v);
                }
                if checkpoints.next_if(|&c| t >= c).is_some() {
                    let lower = running.update(cx, &partial.times, &by_column, &columns, sensor);
                    if lower > bound {
                        passed = Some(lower);
                        return Err(std::io::Error::other("the objective passed the bound"));
                    }
                }
                Ok(())
            };
            Master::new(&self.scenario).and_then(|mut m| m.run_observed(&mut sink))
        };
        self.scenario.experiment.stop = full_stop;
        match (result, passed) {
            (_, Some(lower)) => Ok(Err(lower)),
            (Ok(r), None) => {
                // The rows of a run that went to its end, from its columns.
                let rows = (0..partial.times.len()).map(|k| by_column.iter().map(|c| c[k]).collect()).collect();
                Ok(Ok(RunResult { columns: partial.columns, times: partial.times, rows, ..r }))
            }
            (Err(e), None) => Err(DiagnoseError::Run(e.to_string())),
        }
    }

    /// The scenario's start values, and these on top.
    pub(super) fn set(&mut self, settings: &[Setting]) -> Result<(), DiagnoseError> {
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
            let v = inst
                .fmu
                .variable(&s.variable)
                .ok_or_else(|| DiagnoseError::Bad(format!("{} has no variable '{}'", s.instance, s.variable)))?;
            let port = Port {
                instance: i,
                name: format!("{}.{}", s.instance, s.variable),
                vr: v.value_reference,
                ty: v.kind.base_type(),
                causality: v.causality,
            };
            inst.starts.retain(|(p, _)| p.name != port.name);
            inst.starts.push((port, s.value.clone()));
        }
        Ok(())
    }
}

/// The simulated channels at the record's times, through a sensor effect
/// (before the layer's sign and offset).
pub fn sampled(
    r: &RunResult,
    channels: &[String],
    at: &[f64],
    sensor: Option<Sensor>,
) -> Result<Vec<Vec<f64>>, DiagnoseError> {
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
                    error::sample(&r.times, &v, &shifted).into_iter().map(|y| s.gain * y).collect()
                }
                _ => error::sample(&r.times, &v, at),
            })
        })
        .collect()
}

/// The compared samples: channels, times after the start-up window, the
/// measured values, the split into fit and held-out parts.
pub(super) struct Context {
    pub(super) channels: Vec<String>,
    pub(super) at: Vec<f64>,
    pub(super) meas: Vec<Vec<f64>>,
    pub(super) split: Split,
    /// Whether the layer fits an offset (a record in motion).
    pub(super) with_offset: bool,
    /// Each channel's nrmse denominator on the fit part, and its mean there.
    pub(super) scale: Vec<f64>,
    pub(super) mean: Vec<f64>,
    /// The times at which a bounded run ([`Evaluator::objective`]) updates
    /// its lower bound: [`CHECKPOINTS`] evenly over the fit part.
    pub(super) checkpoints: Vec<f64>,
}

impl Context {
    pub(super) fn new(
        channels: &[String],
        times: &[f64],
        meas: &[Vec<f64>],
        from: usize,
        held_out: f64,
        with_offset: bool,
    ) -> Context {
        let at = times[from..].to_vec();
        let meas: Vec<Vec<f64>> = meas.iter().map(|m| m[from..].to_vec()).collect();
        let split = Split::new(at.len(), held_out);
        let scale = meas.iter().map(|m| error::nrmse_scale(&m[split.fit.clone()])).collect();
        let mean = meas.iter().map(|m| m[split.fit.clone()].iter().sum::<f64>() / split.fit.len() as f64).collect();
        let (first, last) = (at[0], at[split.fit.end - 1]);
        let checkpoints = (1..CHECKPOINTS).map(|k| first + (last - first) * k as f64 / CHECKPOINTS as f64).collect();
        Context { channels: channels.to_vec(), at, meas, split, with_offset, scale, mean, checkpoints }
    }
    /// The first `m` samples of the fit part, all of them fitted: what a
    /// search on a window of a long record scores (the layer fitted on
    /// the window alone; nothing held out).
    pub(super) fn head(&self, m: usize) -> Context {
        let m = m.clamp(1, self.split.fit.len());
        let split = Split { fit: 0..m, held: m..m };
        let meas: Vec<Vec<f64>> = self.meas.iter().map(|c| c[..m].to_vec()).collect();
        let scale = meas.iter().map(|c| error::nrmse_scale(c)).collect();
        let mean = meas.iter().map(|c| c.iter().sum::<f64>() / m as f64).collect();
        let (first, last) = (self.at[0], self.at[m - 1]);
        let checkpoints = (1..CHECKPOINTS).map(|k| first + (last - first) * k as f64 / CHECKPOINTS as f64).collect();
        Context {
            channels: self.channels.clone(),
            at: self.at[..m].to_vec(),
            meas,
            split,
            with_offset: self.with_offset,
            scale,
            mean,
            checkpoints,
        }
    }
    pub(super) fn n(&self) -> usize {
        self.split.fit.len() * self.channels.len()
    }
    /// The column of each channel among the run's recorded columns.
    pub(super) fn columns_of(&self, columns: &[String]) -> Option<Vec<usize>> {
        self.channels.iter().map(|c| columns.iter().position(|x| x == c)).collect()
    }
    /// The objective and the simulated channels through the sensor effect
    /// and the fitted layer.
    pub(super) fn score(&self, r: &RunResult, sensor: Option<Sensor>) -> Result<(f64, Vec<Vec<f64>>), DiagnoseError> {
        let raw = sampled(r, &self.channels, &self.at, sensor)?;
        let (sim, _) = layer::fit(&self.meas, &raw, &self.split, self.with_offset);
        Ok((error::objective(&self.meas, &sim, &self.split), sim))
    }
    /// The residuals of the fit part scaled so that their mean square is
    /// the objective (the channels' mean nrmse^2): (meas - sim) / d_c, d_c
    /// the channel's nrmse denominator.
    pub(super) fn residuals(&self, r: &RunResult, sensor: Option<Sensor>) -> Result<Vec<f64>, DiagnoseError> {
        let (_, sim) = self.score(r, sensor)?;
        let fit = self.split.fit.clone();
        let mut out = Vec::with_capacity(self.n());
        for (m, s) in self.meas.iter().zip(&sim) {
            let (m, s) = (&m[fit.clone()], &s[fit.clone()]);
            let scale = 1.0 / error::nrmse_scale(m);
            out.extend(m.iter().zip(s).map(|(m, s)| (m - s) * scale));
        }
        Ok(out)
    }
    /// The layer the run gets, per channel name.
    pub(super) fn layer(
        &self,
        r: &RunResult,
        sensor: Option<Sensor>,
    ) -> Result<BTreeMap<String, layer::ChannelLayer>, DiagnoseError> {
        let raw = sampled(r, &self.channels, &self.at, sensor)?;
        let (_, l) = layer::fit(&self.meas, &raw, &self.split, self.with_offset);
        Ok(self.channels.iter().cloned().zip(l).collect())
    }
}

/// A lower bound of a run's objective from the part of it simulated so
/// far, kept up to date as the run goes ([`Evaluator::objective`]). Over the
/// fit samples it covers (two rows before its end, for the interpolation's
/// stencil, so that they are sampled as the whole run would be), each
/// channel's least sum of squares over every sign and offset of the layer,
/// from running sums, less a bound on their rounding; normalised as the
/// objective is. The whole run's layer is one of those signs and offsets,
/// and the samples not yet simulated only add to its sum of squares.
pub(super) struct RunningBound {
    /// The next fit sample not yet summed.
    pub(super) next: usize,
    pub(super) sums: Vec<Sums>,
}

/// Sums over a channel's samples, measured m and simulated y, both less
/// the same shift (the measured mean with an offset in the layer, else 0;
/// centred sums do not depend on it, and it keeps them small).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Sums {
    pub(super) n: f64,
    pub(super) m: f64,
    pub(super) y: f64,
    pub(super) mm: f64,
    pub(super) yy: f64,
    pub(super) my: f64,
}

impl RunningBound {
    pub(super) fn new(cx: &Context) -> RunningBound {
        RunningBound { next: cx.split.fit.start, sums: vec![Sums::default(); cx.channels.len()] }
    }

    /// Adds the fit samples the run (`times`, one vector per recorded
    /// column, `columns[c]` channel c's) now covers; returns the bound, or
    /// infinity when a value is not finite (the objective is then infinite).
    pub(super) fn update(
        &mut self,
        cx: &Context,
        times: &[f64],
        values: &[Vec<f64>],
        columns: &[usize],
        sensor: Option<Sensor>,
    ) -> f64 {
        let n = times.len();
        if n < 4 {
            return 0.0;
        }
        let fit = cx.split.fit.clone();
        let end = self.next + cx.at[self.next..fit.end].partition_point(|&t| t <= times[n - 3]);
        if end > self.next {
            for (c, sums) in self.sums.iter_mut().enumerate() {
                let shift = if cx.with_offset { cx.mean[c] } else { 0.0 };
                let mut at = cx.at[self.next..end].to_vec();
                let mut gain = 1.0;
                if let Some(s) = sensor.filter(|s| s.channel == c) {
                    at.iter_mut().for_each(|t| *t -= s.tau);
                    gain = s.gain;
                }
                let y = error::sample(times, &values[columns[c]], &at);
                for (m, y) in cx.meas[c][self.next..end].iter().zip(y) {
                    if !y.is_finite() {
                        return f64::INFINITY;
                    }
                    let (m, y) = (m - shift, gain * y - shift);
                    sums.n += 1.0;
                    sums.m += m;
                    sums.y += y;
                    sums.mm += m * m;
                    sums.yy += y * y;
                    sums.my += m * y;
                }
            }
            self.next = end;
        }
        let total: f64 = self
            .sums
            .iter()
            .enumerate()
            .map(|(c, s)| {
                if s.n == 0.0 {
                    return 0.0;
                }
                let (smm, syy, smy) = if cx.with_offset {
                    (s.mm - s.m * s.m / s.n, s.yy - s.y * s.y / s.n, s.my - s.m * s.y / s.n)
                } else {
                    (s.mm, s.yy, s.my)
                };
                // The sums' rounding, at most about 2 n eps of each sum of
                // squares per term: a bound that is never above the truth.
                let rounding = 8.0 * s.n * f64::EPSILON * (s.mm + s.yy);
                let least = (smm + syy - 2.0 * smy.abs() - rounding).max(0.0);
                least / (fit.len() as f64 * cx.scale[c] * cx.scale[c])
            })
            .sum();
        total / cx.channels.len() as f64
    }
}

pub(super) fn settings_of(params: &[FitParam], x: &[f64], fixed: &[Setting]) -> Vec<Setting> {
    let mut s: Vec<Setting> = fixed
        .iter()
        .filter(|f| !params.iter().any(|(i, v, _)| *i == f.instance && *v == f.variable))
        .cloned()
        .collect();
    for ((inst, var, _), &v) in params.iter().zip(x) {
        s.push(Setting { instance: inst.clone(), variable: var.clone(), value: StartValue::Real(v) });
    }
    s
}

pub(super) fn value_of(settings: &[Setting], inst: &str, var: &str) -> Option<f64> {
    settings.iter().find(|s| s.instance == inst && s.variable == var).and_then(|s| {
        if let StartValue::Real(x) = s.value {
            Some(x)
        } else {
            None
        }
    })
}

/// Fits start values `params` (Real, bounded) on top of `fixed` by
/// re-simulating, scored through `sensor` and the layer: a grid, then Brent
/// or Nelder-Mead ([`fit::minimize`]).
pub(super) fn fit_settings(
    ev: &mut Evaluator,
    cx: &Context,
    params: &[FitParam],
    fixed: &[Setting],
    sensor: Option<Sensor>,
    start: Option<&[f64]>,
    budget: usize,
) -> (Vec<f64>, f64, usize) {
    let dims: Vec<fit::Dim> = params.iter().map(|p| p.2).collect();
    let m = fit::minimize_bounded(&dims, start, budget, |x, bound| {
        ev.objective(&settings_of(params, x, fixed), cx, sensor, bound).unwrap_or(f64::INFINITY)
    });
    (m.x, m.value, m.evaluations)
}

/// A local joint refinement of `params` from `start` (Nelder-Mead, edges a
/// twentieth of each box).
pub(super) fn refine_settings(
    ev: &mut Evaluator,
    cx: &Context,
    params: &[FitParam],
    fixed: &[Setting],
    sensor: Option<Sensor>,
    start: &[f64],
    budget: usize,
) -> (Vec<f64>, f64, usize) {
    let dims: Vec<fit::Dim> = params.iter().map(|p| p.2).collect();
    let m = fit::refine_bounded(&dims, start, 0.05, budget, |x, bound| {
        ev.objective(&settings_of(params, x, fixed), cx, sensor, bound).unwrap_or(f64::INFINITY)
    });
    (m.x, m.value, m.evaluations)
}

/// A global fit of `params` on top of `fixed`, serially on one evaluator:
/// a Latin hypercube of 10 points per parameter and `start`, each scored
/// only as exactly as the fourth best so far needs, then Nelder-Mead from
/// the best four and restarted from its best while that still helps
/// ([`CALIBRATION_RESTARTS`]). Returns (x, objective, simulations).
pub(super) fn global_fit(
    ev: &mut Evaluator,
    cx: &Context,
    params: &[FitParam],
    fixed: &[Setting],
    sensor: Option<Sensor>,
    start: &[f64],
    budget: usize,
) -> (Vec<f64>, f64, usize) {
    let k = params.len();
    let dims: Vec<fit::Dim> = params.iter().map(|p| p.2).collect();
    let mut score = |x: &[f64], bound: f64| {
        ev.objective(&settings_of(params, x, fixed), cx, sensor, bound).unwrap_or(f64::INFINITY)
    };
    let mut points: Vec<Vec<f64>> = vec![start.to_vec()];
    points.extend(
        fit::latin_hypercube(k, 10 * k, 7).into_iter().map(|u| dims.iter().zip(&u).map(|(d, &u)| d.x(u)).collect()),
    );
    let mut ranked: Vec<(f64, usize)> = Vec::new();
    for (i, p) in points.iter().enumerate() {
        let bound = if ranked.len() >= 4 { ranked[3].0 } else { f64::INFINITY };
        let v = score(p, bound);
        ranked.push((v, i));
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let mut sims = points.len();
    let mut best: Option<fit::Minimum> = None;
    for &(_, i) in ranked.iter().take(4) {
        let m = fit::refine_bounded(&dims, &points[i], 0.1, budget * k, &mut score);
        sims += m.evaluations;
        if best.as_ref().is_none_or(|b| m.value < b.value) {
            best = Some(m);
        }
    }
    let (m, n, _) = restarted(&dims, best.expect("four starts"), budget * k, &mut score);
    (m.x, m.value, sims + n)
}

/// Nelder-Mead restarted from the best of `m` with a fresh simplex, while
/// that still lowers the objective by a thousandth, at most
/// [`CALIBRATION_RESTARTS`] times: a simplex that collapsed along a valley
/// starts over. Returns the best, the evaluations and the restarts run.
pub(super) fn restarted(
    dims: &[fit::Dim],
    mut m: fit::Minimum,
    budget: usize,
    mut f: impl FnMut(&[f64], f64) -> f64,
) -> (fit::Minimum, usize, usize) {
    let (mut evaluations, mut restarts) = (0, 0);
    for _ in 0..CALIBRATION_RESTARTS {
        let r = fit::refine_bounded(dims, &m.x, 0.1, budget, &mut f);
        evaluations += r.evaluations;
        restarts += 1;
        let better = r.value < m.value * (1.0 - 1e-3);
        if r.value < m.value {
            m = r;
        }
        if !better {
            break;
        }
    }
    (m, evaluations, restarts)
}

/// Runs `n` tasks on `threads` workers (a rayon pool of their own, not the
/// global one), each with its own loaded scenario; results in task order.
/// The tasks are handed out in their order (first in, first out), a worker
/// taking the next when it is free; a worker runs one task at a time on its
/// scenario, and each task's run sets every start value it needs, so that
/// the results do not depend on which worker ran which.
pub(super) fn parallel<T: Send>(
    scenario_path: &Path,
    replay: &Replay,
    threads: usize,
    n: usize,
    task: impl Fn(&mut Evaluator, usize) -> Result<T, DiagnoseError> + Sync,
) -> Result<Vec<Result<T, DiagnoseError>>, DiagnoseError> {
    Workers::load(scenario_path, replay, threads.max(1).min(n.max(1)))?.map(n, task)
}

/// A pool of workers, each with its scenario loaded, kept for several
/// rounds of tasks ([`Workers::map`]): a search that runs a few tasks at a
/// time (the columns of a Jacobian) loads the scenario once, not per round.
pub(super) struct Workers {
    pool: rayon::ThreadPool,
    evaluators: Vec<Mutex<Evaluator>>,
}

impl Workers {
    pub(super) fn load(scenario_path: &Path, replay: &Replay, threads: usize) -> Result<Workers, DiagnoseError> {
        let pool =
            rayon::ThreadPoolBuilder::new().num_threads(threads.max(1)).build().map_err(DiagnoseError::Workers)?;
        // Each worker's scenario, loaded on it, at the worker's index.
        let evaluators = pool
            .broadcast(|_| Evaluator::load(scenario_path, replay).map(Mutex::new))
            .into_iter()
            .collect::<Result<Vec<Mutex<Evaluator>>, DiagnoseError>>()?;
        Ok(Workers { pool, evaluators })
    }

    /// Runs `n` tasks as [`parallel`] does; results in task order.
    pub(super) fn map<T: Send>(
        &self,
        n: usize,
        task: impl Fn(&mut Evaluator, usize) -> Result<T, DiagnoseError> + Sync,
    ) -> Result<Vec<Result<T, DiagnoseError>>, DiagnoseError> {
        let results: Vec<Mutex<Option<Result<T, DiagnoseError>>>> = (0..n).map(|_| Mutex::new(None)).collect();
        // Neither lock is taken by two tasks at once (a worker's scenario by its
        // own tasks, one after the other; a result by its task): a task that
        // panicked left nothing another one reads.
        self.pool.scope_fifo(|scope| {
            for (k, result) in results.iter().enumerate() {
                let (evaluators, task) = (&self.evaluators, &task);
                scope.spawn_fifo(move |_| {
                    let worker = rayon::current_thread_index().expect("a task runs on the pool");
                    let r = task(&mut lock(&evaluators[worker]), k);
                    *lock(result) = Some(r);
                });
            }
        });
        Ok(results
            .into_iter()
            .map(|r| r.into_inner().unwrap_or_else(PoisonError::into_inner).expect("every task ran"))
            .collect())
    }
}

fn lock<U>(m: &Mutex<U>) -> std::sync::MutexGuard<'_, U> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Correlations beyond this are reported: the record pins a combination of
/// the two parameters, not each.
pub const STRONG_CORRELATION: f64 = 0.95;

/// The standard deviation of each fitted parameter (Gauss-Newton): the
/// Jacobian J of the scaled residuals e (f = |e|^2 / n, the objective) by
/// central differences of 5 %, cov = f (J^T J)^-1 with f the residuals'
/// mean square. The full matrix matters: one parameter's curvature at a
/// time misses a linear trade between two parameters. The deviations are
/// local, and from the noise alone: a bias that moves a weakly identified
/// pair along its valley (the far-off harvester's modal mass and damping,
/// docs/measured_data.md) is not in them. Returns the deviations
/// (None for all where J^T J is singular: some combination is not pinned at
/// all) and a note per strongly correlated pair.
pub(super) fn uncertainty(
    ev: &mut Evaluator,
    cx: &Context,
    c: &Candidate,
) -> (BTreeMap<String, Option<f64>>, Vec<String>) {
    let (sigma, _, notes) = uncertainty_with_correlations(ev, cx, c);
    (sigma, notes)
}

/// [`uncertainty`], and the pairs correlated beyond [`STRONG_CORRELATION`]
/// with their coefficient.
#[allow(clippy::type_complexity)]
pub(super) fn uncertainty_with_correlations(
    ev: &mut Evaluator,
    cx: &Context,
    c: &Candidate,
) -> (BTreeMap<String, Option<f64>>, Vec<(String, String, f64)>, Vec<String>) {
    let names: Vec<&String> = c.parameters.keys().collect();
    let x0: Vec<f64> = c.parameters.values().copied().collect();
    let k = names.len();
    let none = || names.iter().map(|n| (n.to_string(), None)).collect::<BTreeMap<_, _>>();
    let mut pairs = Vec::new();
    // The candidate's run, for its sensor's parameters (no simulation each).
    let run = match c.sensor {
        Some(_) => match ev.run(&c.settings) {
            Ok(r) => Some(r),
            Err(_) => return (none(), pairs, vec![]),
        },
        None => None,
    };
    // The scaled residuals with parameter i moved by d.
    let mut at = |i: usize, d: f64| -> Option<Vec<f64>> {
        let name = names[i];
        let value = x0[i] + d;
        if let (Some(run), Some(mut sensor), true) = (&run, c.sensor, matches!(name.as_str(), "tau" | "gain")) {
            *sensor.field(name) = value;
            cx.residuals(run, Some(sensor)).ok()
        } else {
            let mut st = c.settings.clone();
            for s in &mut st {
                if &s.variable == name || *name == format!("{}.{}", s.instance, s.variable) {
                    s.value = StartValue::Real(value);
                }
            }
            ev.run_fit_part(&st, cx).and_then(|r| cx.residuals(&r, c.sensor)).ok()
        }
    };
    let mut columns = Vec::with_capacity(k);
    for (i, x) in x0.iter().enumerate() {
        let h = if *x != 0.0 { 0.05 * x.abs() } else { 1e-6 };
        let (Some(ep), Some(em)) = (at(i, h), at(i, -h)) else { return (none(), pairs, vec![]) };
        columns.push(nalgebra::DVector::from_iterator(ep.len(), ep.iter().zip(&em).map(|(p, m)| (p - m) / (2.0 * h))));
    }
    let jac = nalgebra::DMatrix::from_columns(&columns);
    let Some(chol) = nalgebra::Cholesky::new(jac.transpose() * &jac) else { return (none(), pairs, vec![]) };
    let cov = chol.inverse() * c.objective;
    let sigma: Vec<f64> = (0..k).map(|i| cov[(i, i)].max(0.0).sqrt()).collect();
    let mut notes = Vec::new();
    for i in 0..k {
        for j in i + 1..k {
            let rho = cov[(i, j)] / (sigma[i] * sigma[j]).max(1e-300);
            if rho.abs() > STRONG_CORRELATION {
                pairs.push((names[i].to_string(), names[j].to_string(), rho));
                notes.push(format!(
                    "{} and {} are correlated ({rho:+.3}): the record pins a combination of the two rather than each ({} ± {:.0} %, {} ± {:.0} %)",
                    names[i],
                    names[j],
                    names[i],
                    100.0 * sigma[i] / x0[i].abs().max(1e-300),
                    names[j],
                    100.0 * sigma[j] / x0[j].abs().max(1e-300)
                ));
            }
        }
    }
    (names.iter().zip(&sigma).map(|(n, s)| (n.to_string(), Some(*s))).collect(), pairs, notes)
}

/// The value of `instance.variable` (a calculated parameter, say) in the
/// scenario with `settings`, read at its first communication point `first`.
pub(super) fn simulated_value(
    scenario_path: &Path,
    overrides: &Overrides,
    settings: &[Setting],
    first: f64,
    instance: &str,
    variable: &str,
) -> Result<f64, DiagnoseError> {
    let name = format!("{instance}.{variable}");
    let o = Overrides { record: Some(vec![name.clone()]), stop: Some(first), ..overrides.clone() };
    let run = Evaluator::load(scenario_path, &Replay { overrides: o, orbits: None })?.run(settings)?;
    run.column(&name)
        .and_then(|c| c.first().copied())
        .ok_or_else(|| DiagnoseError::Run(format!("{name} was not recorded")))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A record (noise, an offset, a reversed polarity) and a run that
    /// misses it (gain, phase), the run on a grid four times finer.
    fn record_and_run() -> (Vec<String>, Vec<f64>, Vec<Vec<f64>>, RunResult) {
        let channels = vec!["a.x".to_string(), "a.y".to_string()];
        let times: Vec<f64> = (0..400).map(|k| k as f64 * 0.01).collect();
        let noise = |k: usize| ((k * 7919 % 101) as f64 / 101.0 - 0.5) * 0.05;
        let meas = vec![
            times.iter().enumerate().map(|(k, t)| 0.3 - (5.0 * t).sin() + noise(k)).collect(),
            times.iter().enumerate().map(|(k, t)| (3.0 * t).cos() * (1.0 + 0.1 * t) + noise(k + 13)).collect(),
        ];
        let sim_times: Vec<f64> = (0..1600).map(|k| k as f64 * 0.0025).collect();
        let rows = sim_times.iter().map(|t| vec![0.8 * (5.0 * t + 0.1).sin(), (3.0 * t - 0.05).cos()]).collect();
        let run = RunResult { columns: channels.clone(), times: sim_times, rows, ..RunResult::default() };
        (channels, times, meas, run)
    }

    #[test]
    fn the_lower_bound_of_a_partial_run_never_exceeds_its_objective() {
        let (channels, times, meas, run) = record_and_run();
        let by_column: Vec<Vec<f64>> = (0..2).map(|c| run.rows.iter().map(|r| r[c]).collect()).collect();
        for (with_offset, sensor) in
            [(true, None), (false, None), (true, Some(Sensor { channel: 1, tau: 0.013, gain: 1.1 }))]
        {
            let cx = Context::new(&channels, &times, &meas, 20, 0.3, with_offset);
            let (objective, _) = cx.score(&run, sensor).expect("scored");
            let mut running = RunningBound::new(&cx);
            let mut last = 0.0;
            for n in (4..run.times.len()).step_by(37).chain([run.times.len()]) {
                let cols: Vec<Vec<f64>> = by_column.iter().map(|c| c[..n].to_vec()).collect();
                let lower = running.update(&cx, &run.times[..n], &cols, &[0, 1], sensor);
                assert!(lower <= objective, "{n} rows: {lower} above the objective {objective}");
                assert!(lower >= last, "{n} rows: {lower} fell from {last}");
                last = lower;
            }
            // Over the whole fit part the least squares is the layer's own
            // fit, less the rounding allowance.
            assert!((last / objective - 1.0).abs() < 1e-6, "offset {with_offset}: {last} against {objective}");
            assert!(objective > 0.01, "{objective}");
        }
    }
}
