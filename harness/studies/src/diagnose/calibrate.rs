//! Stage 3 of the loop, **calibrate**: the scenario's uncertain parameters
//! (and `--uncertain` ones) fitted globally within their boxes. A
//! calibration that is still worse than the mean, or that ends at a bound
//! of its box, is a finding (a `level` signature) that sends every effect
//! to the joint global fit of the trace; it does not end the loop. A bound
//! that is the variable's own declared min or max is its physical limit.
//! The parameters the record does not pin (a relative deviation above
//! [`UNPINNED`], or the looser of a pair correlated beyond [`TIED`]) are
//! fixed for the trace.

use super::condition::{Conditioned, Declared};
use super::error::{self, NoiseFloor};
use super::evaluate::{parallel, restarted, settings_of, uncertainty_with_correlations, Context, Evaluator, Replay};
use super::evidence::Finding;
use super::trace::{candidate, Base};
use super::{
    fit, Calibration, Candidate, DiagnoseError, FitParam, Identified, Options, AT_BOUND, FLOOR_FACTOR, TIED, UNPINNED,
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
    let (mut x, _, starts, locals, mut sims) =
        global_calibration(&c.scenario_path, replay, &declared.cx, &params, &start, options)?;
    // The calibrated model's own start-up may be longer than the declared one's.
    if options.skip.is_none() && declared.skip_source == super::condition::SKIP_BY_DECAY {
        let run = ev.run(&settings_of(&params, &x, &[]))?;
        let (s, converged) = c.startup_of(ev, &run, &settings_of(&params, &x, &[]))?;
        sims += 2;
        let skip = declared.skip;
        if s > 1.2 * skip + c.timestamps.dt {
            notes.push(format!("the calibrated model's start-up lasts {s:.3} s (the declared one's {skip:.3} s): recalibrated after it{}", if converged { "" } else { "; it does not fall below the noise within half the record" }));
            declared = declared.moved(c.window(s, options), s)?;
            // Globally again, from the first calibration's optimum and the
            // same spread of starts: the first one was fitted to a window
            // that held the calibrated model's own start-up, which pulls
            // weakly identified pairs (a modal mass and its damping) far
            // along their valley; a local refinement stays in it.
            let (rx, _, _, _, n) = global_calibration(&c.scenario_path, replay, &declared.cx, &params, &x, options)?;
            x = rx;
            sims += n;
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
/// best while that still lowers the objective. Returns the best x,
/// its objective, and (starts, local searches, simulations).
pub(super) fn global_calibration(
    scenario_path: &Path,
    replay: &Replay,
    cx: &Context,
    params: &[FitParam],
    start: &[f64],
    options: &Options,
) -> Result<(Vec<f64>, f64, usize, usize, usize), DiagnoseError> {
    let k = params.len();
    let dims: Vec<fit::Dim> = params.iter().map(|p| p.2).collect();
    let score = |ev: &mut Evaluator, x: &[f64], bound: f64| {
        ev.objective(&settings_of(params, x, &[]), cx, None, bound).unwrap_or(f64::INFINITY)
    };
    if k <= 2 {
        let mut ev = Evaluator::load(scenario_path, replay)?;
        let m = fit::minimize_bounded(&dims, Some(start), options.budget * k.max(1), |x, b| score(&mut ev, x, b));
        return Ok((m.x, m.value, 1, 1, m.evaluations));
    }
    let mut points: Vec<Vec<f64>> = vec![start.to_vec()];
    points.extend(
        fit::latin_hypercube(k, 10 * k, 1).into_iter().map(|u| dims.iter().zip(&u).map(|(d, &u)| d.x(u)).collect()),
    );
    let values = parallel(scenario_path, replay, options.threads, points.len(), |ev, i| {
        Ok(score(ev, &points[i], f64::INFINITY))
    })?;
    let mut ranked: Vec<(f64, usize)> =
        values.iter().enumerate().map(|(i, v)| (*v.as_ref().unwrap_or(&f64::INFINITY), i)).collect();
    ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
    let best: Vec<usize> = ranked.iter().take(4).map(|r| r.1).collect();
    let local = parallel(scenario_path, replay, options.threads, best.len(), |ev, j| {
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
    let mut ev = Evaluator::load(scenario_path, replay)?;
    let (m, n, restarts) = restarted(&dims, m, options.budget * k, |x, b| score(&mut ev, x, b));
    sims += n;
    let locals = best.len() + restarts;
    Ok((m.x, m.value, points.len(), locals, sims))
}
