//! Stage 3 of the loop, **calibrate**: the scenario's uncertain parameters
//! (and `--uncertain` ones) fitted globally within their boxes. A
//! calibration that is still worse than the mean, or that ends at a bound
//! of its box, is a finding (a `level` signature) that sends every effect
//! to the joint global fit of the trace; it does not end the loop. A bound
//! that is the variable's own declared min or max is its physical limit.
//! The parameters the record does not pin (a relative deviation above
//! [`UNPINNED`], or the looser of a pair correlated beyond [`TIED`]) are
//! fixed for the trace.

use super::condition::{Conditioned, Declared, DrivingTable};
use super::error::{self, NoiseFloor};
use super::evaluate::{
    parallel, restarted, settings_of, uncertainty_with_correlations, Context, Evaluator, Replay, Workers,
};
use super::evidence::Finding;
use super::record;
use super::trace::{candidate, Base};
use super::{
    fit, Calibration, Candidate, DiagnoseError, FitParam, Identified, Options, AT_BOUND, FLOOR_FACTOR, TIED, UNPINNED,
    WINDOW_PERIODS, WINDOW_SHARE,
};
use harness_master::RunResult;
use harness_system::scenario::{Scenario, StartValue};
use model_description::{Causality, Signature, VariableKind};
use std::collections::BTreeMap;
use std::path::Path;

/// What the calibration hands on.
pub struct Calibrated {
    /// The compared window and the declared model on it (moved when the
    /// calibrated model's start-up is longer than the declared one's).
    pub declared: Declared,
    /// The noise floor, its drive part as the calibrated model answers it.
    pub floor: NoiseFloor,
    /// The uncertain parameters and their boxes.
    pub params: Vec<FitParam>,
    /// None without uncertain parameters, or when the declared model is
    /// already within the floor.
    pub calibration: Option<Calibration>,
    /// The calibrated model as a candidate.
    pub fit: Option<Candidate>,
    /// The calibration does not reach the record (worse than the mean, or
    /// at a bound of its box and not within the floor): its finding.
    pub short: Option<Finding>,
    pub identifiability: Vec<Identified>,
    /// What the trace fits on top of, and its run.
    pub(super) base: Base,
    pub base_run: RunResult,
    pub notes: Vec<String>,
}

impl Calibrated {
    /// No calibration: the declared model is the base.
    pub(super) fn none(declared: Declared, floor: NoiseFloor, params: Vec<FitParam>) -> Calibrated {
        let base_run = declared.run.clone();
        Calibrated {
            declared,
            floor,
            params,
            calibration: None,
            fit: None,
            short: None,
            identifiability: Vec::new(),
            base: Base::default(),
            base_run,
            notes: Vec::new(),
        }
    }

    /// The model the trace's effects must pay against: (its AIC, its
    /// held-out error), the calibrated one's where there is one.
    pub fn reference(&self) -> (f64, f64) {
        match &self.fit {
            Some(c) => (c.aic, c.errors.held_out),
            None => (self.declared.aic, self.declared.errors.held_out),
        }
    }
}

/// Both parts of an error within [`FLOOR_FACTOR`] x the floor.
pub fn within(e: &error::Errors, floor: &NoiseFloor) -> bool {
    e.total <= FLOOR_FACTOR * floor.fit && e.held_out <= FLOOR_FACTOR * floor.held_out
}

/// The uncertain parameters: the scenario's, with `--uncertain inst.param=lo..hi`
/// on top (each a Real parameter of the scenario).
pub fn uncertain(plain: &Scenario, options: &Options) -> Result<Vec<FitParam>, DiagnoseError> {
    let mut uncertain: Vec<(String, f64, f64)> =
        plain.uncertain.iter().map(|(p, lo, hi)| (p.name.clone(), *lo, *hi)).collect();
    for u in &options.uncertain {
        let (name, lo, hi) = super::parse_uncertain(u)?;
        let (inst, var) = name
            .split_once('.')
            .ok_or_else(|| DiagnoseError::Bad(format!("--uncertain {u}: expected inst.param=lo..hi")))?;
        let ok = plain
            .instances
            .iter()
            .find(|i| i.name == inst)
            .and_then(|i| i.fmu.variable(var))
            .is_some_and(|v| v.causality == Causality::Parameter && matches!(v.kind, VariableKind::Real(_)));
        if !ok {
            return Err(DiagnoseError::Bad(format!("--uncertain {u}: {name} is not a Real parameter of the scenario")));
        }
        uncertain.retain(|x| x.0 != name);
        uncertain.push((name, lo, hi));
    }
    Ok(uncertain
        .iter()
        .map(|(n, lo, hi)| {
            let (i, v) = n.split_once('.').expect("checked");
            (i.to_string(), v.to_string(), fit::Dim::new(*lo, *hi))
        })
        .collect())
}

/// The calibration stage: `params` fitted from their declared values
/// (`ev` replays the record), unless `skip` (the declared model is within
/// the floor already) or there are none.
pub fn calibrate(
    c: &Conditioned,
    declared: Declared,
    floor: NoiseFloor,
    ev: &mut Evaluator,
    params: Vec<FitParam>,
    skip: bool,
    options: &Options,
) -> Result<Calibrated, DiagnoseError> {
    if skip || params.is_empty() {
        return Ok(Calibrated::none(declared, floor, params));
    }
    let mut declared = declared;
    let mut notes = Vec::new();
    let name = |(i, v, _): &FitParam| format!("{i}.{v}");
    let start: Vec<f64> = params
        .iter()
        .map(|p| declared_value(&c.plain, &name(p)).unwrap_or(0.5 * (p.2.lo + p.2.hi)).clamp(p.2.lo, p.2.hi))
        .collect();
    eprintln!("diagnose: calibrating {} uncertain parameters", params.len());
    let replay = &c.replay_with_orbits();
    let window = search_window(c, replay, &declared.cx)?;
    if let Some(w) = &window {
        let (first, last) = (w.cx.at[0], w.cx.at[w.cx.at.len() - 1]);
        notes.push(format!(
            "the calibration's global search scored a window of the fit part, {first:.3}-{last:.3} s ({WINDOW_PERIODS} periods of the dominant frequency), and went down to the bottom of its valley by least squares on the whole fit part"
        ));
    }
    let (mut x, _, starts, mut locals, mut sims) =
        global_calibration(&c.scenario_path, replay, &declared.cx, window.as_ref(), &params, &start, options)?;
    // The calibrated model's own start-up may be longer than the declared
    // one's. A long record's calibration measures it on the window's
    // optimum, then goes down to the bottom of the valley by least squares
    // on the whole fit part after that start-up, and measures it once more
    // on the result (a longer one moves the fit part and the least squares
    // runs again from there).
    let by_decay = options.skip.is_none() && declared.skip_source == super::condition::SKIP_BY_DECAY;
    for round in 0..if window.is_some() { 2 } else { 1 } {
        let mut moved = false;
        if by_decay {
            let run = ev.run(&settings_of(&params, &x, &[]))?;
            let (s, converged) = c.startup_of(ev, &run, &settings_of(&params, &x, &[]))?;
            sims += 2;
            let skip = declared.skip;
            if s > 1.2 * skip + c.timestamps.dt {
                notes.push(format!("the calibrated model's start-up lasts {s:.3} s (the declared one's {skip:.3} s): recalibrated after it{}", if converged { "" } else { "; it does not fall below the noise within half the record" }));
                declared = declared.moved(c.window(s, options), s)?;
                moved = true;
                if window.is_none() {
                    // Globally again, from the first calibration's optimum
                    // and the same spread of starts: the first one was fitted
                    // to a window that held the calibrated model's own
                    // start-up, which pulls weakly identified pairs (a modal
                    // mass and its damping) far along their valley; a
                    // Nelder-Mead refinement stays in it.
                    let (rx, _, _, _, n) =
                        global_calibration(&c.scenario_path, replay, &declared.cx, None, &params, &x, options)?;
                    x = rx;
                    sims += n;
                }
            }
        }
        if window.is_some() && (round == 0 || moved) {
            let (rx, _, n) = least_squares(&c.scenario_path, replay, &declared.cx, &params, &x, options.threads)?;
            x = rx;
            sims += n;
            locals += 1;
        }
        if !moved && round > 0 {
            break;
        }
    }
    let cx = &declared.cx;
    let st = settings_of(&params, &x, &[]);
    let run = ev.run(&st)?;
    // The drive's noise as the calibrated model answers it.
    let (cf, ch) = c.drive_floor(ev, cx, &st, &run)?;
    let floor = error::noise_floor(&cx.channels, &cx.meas, &cx.split).with_drive(cf, ch);
    sims += 1;
    let values: BTreeMap<String, f64> = params.iter().zip(&x).map(|(p, v)| (name(p), *v)).collect();
    let mut fitted = candidate(
        cx,
        "parameter",
        &[],
        "",
        values.clone(),
        params.len(),
        st.clone(),
        None,
        &run,
        &declared.run,
        &Base::default(),
    )?;
    fitted.simulations = sims + 1;
    fitted.evidence = "calibrated within the declared bounds".into();
    fitted.dims = params.clone();
    let at_bound: Vec<String> = params
        .iter()
        .zip(&x)
        .filter(|((_, _, d), x)| d.u(**x) < AT_BOUND || d.u(**x) > 1.0 - AT_BOUND)
        .map(|(p, _)| name(p))
        .collect();
    let at_physical_limit: Vec<String> = params
        .iter()
        .zip(&x)
        .filter(|((i, v, d), x)| {
            let limits = physical_limits(&c.plain, i, v);
            (d.u(**x) < AT_BOUND && limits.0.is_some_and(|m| d.lo - m <= PHYSICAL_LIMIT_SHARE * (d.hi - m)))
                || (d.u(**x) > 1.0 - AT_BOUND
                    && limits.1.is_some_and(|m| m - d.hi <= PHYSICAL_LIMIT_SHARE * (m - d.lo)))
        })
        .map(|(p, _)| name(p))
        .collect();
    let worse_than_mean = fitted.errors.total >= 1.0;
    let calibration = Calibration {
        parameters: values,
        bounds: params.iter().map(|p| (name(p), (p.2.lo, p.2.hi))).collect(),
        at_bound: at_bound.clone(),
        at_physical_limit: at_physical_limit.clone(),
        error: fitted.errors.total,
        held_out: fitted.errors.held_out,
        worse_than_mean,
        starts,
        local_searches: locals,
        simulations: sims + 1,
    };
    // A calibration that does not reach the record directs the next
    // step; it does not end the loop.
    let box_bound: Vec<String> = at_bound.iter().filter(|p| !at_physical_limit.contains(p)).cloned().collect();
    if !at_physical_limit.is_empty() {
        notes.push(format!(
            "{} ended at its physical limit (the variable's declared min or max): kept there, no box can go beyond it",
            at_physical_limit.join(", ")
        ));
    }
    let mut short = None;
    if worse_than_mean || (!box_bound.is_empty() && !within(&fitted.errors, &floor)) {
        let what = if worse_than_mean {
            format!("the calibrated model is still worse than each channel's mean (error {:.3})", fitted.errors.total)
        } else {
            format!("the calibration ended at a bound of its box ({})", box_bound.join(", "))
        };
        notes.push(format!("{what}: no parameter value in the box reaches the record, so every effect is traced jointly with the uncertain parameters from global starts"));
        short = Some(Finding {
            signature: Signature::Level,
            channel: c.channels.join(", "),
            strength: fitted.errors.total.min(1.0),
            text: format!("{what}: the response's level or shape lies outside what the declared box can make"),
        });
    }
    // Identifiability: which calibrated parameters the record pins. One
    // it does not pin, or the less pinned of a pair that trades almost
    // exactly, is fixed at its calibrated value for the trace.
    let (identifiability, fixed, pin_notes) =
        if short.is_none() { identifiability(ev, cx, &fitted) } else { (Vec::new(), Vec::new(), Vec::new()) };
    notes.extend(pin_notes);
    let mut traced = params.clone();
    traced.retain(|p| !fixed.contains(&name(p)));
    Ok(Calibrated {
        declared,
        floor,
        calibration: Some(calibration),
        short,
        identifiability,
        base: Base { settings: st, k: params.len(), uncertain: traced, ..Base::default() },
        base_run: run,
        fit: Some(fitted),
        params,
        notes,
    })
}

/// Which of a calibrated model's parameters the record pins: per parameter
/// its relative deviation and the parameters it trades with; the names of
/// those to fix for the trace; the note that names the fixed ones.
fn identifiability(ev: &mut Evaluator, cx: &Context, c: &Candidate) -> (Vec<Identified>, Vec<String>, Vec<String>) {
    let (sig, pairs, _) = uncertainty_with_correlations(ev, cx, c);
    let rel = |n: &str| sig.get(n).copied().flatten().map(|s| s / c.parameters[n].abs().max(1e-300));
    let mut fixed: Vec<String> = Vec::new();
    for n in c.parameters.keys() {
        if rel(n).is_none_or(|r| r > UNPINNED) {
            fixed.push(n.clone());
        }
    }
    for (a, b, rho) in &pairs {
        if rho.abs() > TIED && !fixed.contains(a) && !fixed.contains(b) {
            let looser = if rel(a).unwrap_or(f64::INFINITY) >= rel(b).unwrap_or(f64::INFINITY) { a } else { b };
            fixed.push(looser.clone());
        }
    }
    let identified = c
        .parameters
        .iter()
        .map(|(n, x)| Identified {
            parameter: n.clone(),
            value: *x,
            relative_sigma: rel(n),
            pinned: !fixed.contains(n),
            trades_with: pairs
                .iter()
                .filter_map(|(a, b, rho)| {
                    (a == n)
                        .then(|| format!("{b} ({rho:+.3})"))
                        .or_else(|| (b == n).then(|| format!("{a} ({rho:+.3})")))
                })
                .collect(),
        })
        .collect();
    let mut out = Vec::new();
    if !fixed.is_empty() {
        out.push(format!(
            "the record does not pin {} (a relative deviation above {UNPINNED}, or a trade with another parameter beyond {TIED}): fixed at the calibrated value while the effects are traced",
            fixed.join(", ")
        ));
    }
    (identified, fixed, out)
}

/// A bound of a box this close to the variable's declared limit (as a share
/// of the box's distance from that limit) is the physical limit itself.
pub const PHYSICAL_LIMIT_SHARE: f64 = 0.01;

/// The declared min and max of a Real variable of an instance.
pub(super) fn physical_limits(s: &Scenario, instance: &str, variable: &str) -> (Option<f64>, Option<f64>) {
    let v = s.instances.iter().find(|x| x.name == instance).and_then(|i| i.fmu.variable(variable));
    match v.map(|v| &v.kind) {
        Some(VariableKind::Real(r)) => (r.min, r.max),
        _ => (None, None),
    }
}

/// The declared value of a Real parameter: the scenario's start, else the FMU's.
pub(super) fn declared_value(s: &Scenario, name: &str) -> Option<f64> {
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

/// Global calibration of `params` from `start`: with one or two parameters
/// the grid of [`fit::minimize`] covers the box; with more, a Latin
/// hypercube of 10 points per parameter (and the start) is scored in
/// parallel, Nelder-Mead runs from the best four, and is restarted from the
/// best while that still lowers the objective. With a `window` (a long
/// record, [`search_window`]) all of that scores the window (and the
/// objective returned is the window's); [`calibrate`] then finishes the
/// best point on the whole fit part by [`least_squares`]. Returns the best
/// x, its objective, and (starts, local searches, simulations).
pub(super) fn global_calibration(
    scenario_path: &Path,
    replay: &Replay,
    cx: &Context,
    window: Option<&Window>,
    params: &[FitParam],
    start: &[f64],
    options: &Options,
) -> Result<(Vec<f64>, f64, usize, usize, usize), DiagnoseError> {
    let k = params.len();
    let dims: Vec<fit::Dim> = params.iter().map(|p| p.2).collect();
    if k <= 2 {
        let score = |ev: &mut Evaluator, x: &[f64], bound: f64| {
            ev.objective(&settings_of(params, x, &[]), cx, None, bound).unwrap_or(f64::INFINITY)
        };
        let mut ev = Evaluator::load(scenario_path, replay)?;
        let m = fit::minimize_bounded(&dims, Some(start), options.budget * k.max(1), |x, b| score(&mut ev, x, b));
        return Ok((m.x, m.value, 1, 1, m.evaluations));
    }
    // What the global search scores: the window, or the whole fit part.
    let (search_replay, search_cx) = match window {
        Some(w) => (&w.replay, &w.cx),
        None => (replay, cx),
    };
    let score = |ev: &mut Evaluator, x: &[f64], bound: f64| {
        ev.objective(&settings_of(params, x, &[]), search_cx, None, bound).unwrap_or(f64::INFINITY)
    };
    let mut points: Vec<Vec<f64>> = vec![start.to_vec()];
    points.extend(
        fit::latin_hypercube(k, 10 * k, 1).into_iter().map(|u| dims.iter().zip(&u).map(|(d, &u)| d.x(u)).collect()),
    );
    let values = parallel(scenario_path, search_replay, options.threads, points.len(), |ev, i| {
        Ok(score(ev, &points[i], f64::INFINITY))
    })?;
    let mut ranked: Vec<(f64, usize)> =
        values.iter().enumerate().map(|(i, v)| (*v.as_ref().unwrap_or(&f64::INFINITY), i)).collect();
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
    let best: Vec<usize> = ranked.iter().take(4).map(|r| r.1).collect();
    let local = parallel(scenario_path, search_replay, options.threads, best.len(), |ev, j| {
        let m = fit::refine_bounded(&dims, &points[best[j]], 0.1, options.budget * k, |x, b| score(ev, x, b));
        Ok(m)
    })?;
    let mut sims = points.len();
    let mut out: Option<fit::Minimum> = None;
    for m in local.into_iter().flatten() {
        sims += m.evaluations;
        if out.as_ref().is_none_or(|o| m.value < o.value) {
            out = Some(m);
        }
    }
    let m = out.ok_or_else(|| DiagnoseError::Run("no local search of the calibration finished".into()))?;
    let mut ev = Evaluator::load(scenario_path, search_replay)?;
    let (m, n, restarts) = restarted(&dims, m, options.budget * k, |x, b| score(&mut ev, x, b));
    sims += n;
    Ok((m.x, m.value, points.len(), best.len() + restarts, sims))
}

/// The window a long record's global search scores ([`search_window`]):
/// its replay (the driving tables cut after it) and its samples.
pub(super) struct Window {
    pub(super) replay: Replay,
    pub(super) cx: Context,
}

/// Table rows kept after a window's last run time: the road's spline is
/// clamped at the table's end, and that clamp's error decays by about 0.27
/// per row ([`super::record::pad`]), to below the rounding in 64 rows.
pub const WINDOW_TABLE_ROWS: usize = 64;

/// The window of a long record that the calibration's global search
/// scores: the first [`WINDOW_PERIODS`] periods of the dominant frequency
/// of the fit part, when the fit part holds at least [`WINDOW_SHARE`] such
/// windows (a stationary record says over a window what it says over all
/// of it, but for the noise: the window finds the valley, the whole fit
/// part its bottom). None for a shorter record, and for a run that keeps
/// the best of several orbit versions (their judge is the whole record).
/// The window's runs are the whole record's runs up to its end: the driving
/// tables are cut [`WINDOW_TABLE_ROWS`] rows after it (OUT/driving_<instance>_window.csv),
/// so that a unit that reads its table at the start of each run reads only
/// that much.
pub(super) fn search_window(c: &Conditioned, replay: &Replay, cx: &Context) -> Result<Option<Window>, DiagnoseError> {
    if replay.orbits.is_some() || !(c.f_dom > 0.0) {
        return Ok(None);
    }
    let period = 1.0 / c.f_dom;
    let first = cx.at[0];
    let span = cx.at[cx.split.fit.end - 1] - first;
    if span < WINDOW_SHARE * WINDOW_PERIODS * period {
        return Ok(None);
    }
    let m = cx.at[..cx.split.fit.end].iter().take_while(|t| **t <= first + WINDOW_PERIODS * period).count();
    let head = cx.head(m);
    // The run stops a few steps after the window's last sample (see
    // `Evaluator::run_fit_part`); the tables reach a drive period past it.
    let stop = head.at[m - 1] + period;
    let mut overrides = replay.overrides.clone();
    overrides.stop = Some(stop);
    for DrivingTable { instance, variable: file, path, rows } in &c.replay.tables {
        let cut = c.out.join(format!("driving_{instance}_window.csv"));
        record::write_table(&cut, head_of(rows, stop, WINDOW_TABLE_ROWS))
            .map_err(|e| DiagnoseError::Io(format!("writing {}: {e}", cut.display())))?;
        let from = format!("{instance}.{file}={}", path.display());
        let to = format!("{instance}.{file}={}", cut.display());
        let mut swapped = false;
        for s in overrides.set.iter_mut().filter(|s| **s == from) {
            s.clone_from(&to);
            swapped = true;
        }
        if !swapped {
            return Err(DiagnoseError::Run(format!("the replay does not set {instance}.{file} to {}", path.display())));
        }
    }
    Ok(Some(Window { replay: Replay { overrides, orbits: None }, cx: head }))
}

/// The rows of a (time, y) table up to time `stop`, and `after` rows more.
pub(super) fn head_of(rows: &[(f64, f64)], stop: f64, after: usize) -> &[(f64, f64)] {
    let through = rows.partition_point(|(t, _)| *t <= stop);
    &rows[..(through + after).min(rows.len())]
}

/// [`fit::least_squares`] on the scaled residuals of the whole fit part
/// ([`Context::residuals`]: their mean square is the objective) from `x0`,
/// each batch of points (a Jacobian's columns, two damped steps) run in
/// parallel on `threads` workers loaded once. Returns (x, objective,
/// simulations).
pub(super) fn least_squares(
    scenario_path: &Path,
    replay: &Replay,
    cx: &Context,
    params: &[FitParam],
    x0: &[f64],
    threads: usize,
) -> Result<(Vec<f64>, f64, usize), DiagnoseError> {
    let dims: Vec<fit::Dim> = params.iter().map(|p| p.2).collect();
    let workers = Workers::load(scenario_path, replay, threads.clamp(1, dims.len()))?;
    let mut failed = None;
    let m = fit::least_squares(&dims, x0, |points| {
        let runs = workers.map(points.len(), |ev, i| {
            let run = ev.run_fit_part(&settings_of(params, &points[i], &[]), cx)?;
            cx.residuals(&run, None)
        });
        match runs {
            Ok(runs) => runs.into_iter().map(Result::ok).collect(),
            Err(e) => {
                failed.get_or_insert(e);
                vec![None; points.len()]
            }
        }
    });
    match failed {
        Some(e) => Err(e),
        None => Ok((m.x, m.value, m.evaluations)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diagnose::record;

    /// A window's table is the record's table up to the window's stop and
    /// [`WINDOW_TABLE_ROWS`]-many rows more, each row as the whole table's
    /// file has it; the unit's spline through it then differs from the
    /// whole table's only by the clamp at its end, which 64 rows bring
    /// below the rounding.
    #[test]
    fn a_window_s_table_is_the_head_of_the_record_s() {
        let dir = tempfile::tempdir().expect("temp dir");
        let (from, to) = (dir.path().join("driving_road.csv"), dir.path().join("driving_road_window.csv"));
        let rows: Vec<(f64, f64)> = (0..2000).map(|k| (k as f64 * 1e-3 - 4e-3, (k as f64 * 0.01).sin())).collect();
        record::write_table(&from, &rows).expect("written");
        record::write_table(&to, head_of(&rows, 0.5, WINDOW_TABLE_ROWS)).expect("written");
        let (whole, cut) = (std::fs::read_to_string(&from).unwrap(), std::fs::read_to_string(&to).unwrap());
        let whole: Vec<&str> = whole.lines().collect();
        let cut: Vec<&str> = cut.lines().collect();
        // The header, the 505 rows up to t = 0.5 (from -0.004), 64 more.
        assert_eq!(cut.len(), 1 + 505 + WINDOW_TABLE_ROWS, "{} rows", cut.len());
        assert_eq!(cut[..], whole[..cut.len()]);
        let last: f64 = cut[cut.len() - 1].split(',').next().unwrap().parse().unwrap();
        assert!((last - (0.5 + WINDOW_TABLE_ROWS as f64 * 1e-3)).abs() < 1e-9, "{last}");
        // Near the end the head is the whole table.
        assert_eq!(head_of(&rows, 1.99, WINDOW_TABLE_ROWS).len(), rows.len());
    }
}
