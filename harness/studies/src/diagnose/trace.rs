//! Stage 4 of the loop, **trace**: every effect the scenario's units
//! declare ([`effects`]) fitted by re-simulating on top of the calibrated
//! (or declared) model, spread over `threads` workers; the sensor effects
//! (a gain, a delay bounded to a fraction of the dominant period) fitted on
//! the run without re-simulating. An effect whose signature kind the
//! record's evidence shows, and every effect when the calibration falls
//! short, is fitted jointly with the uncertain parameters from global
//! starts. The first effect chosen is the one the selection's rules
//! ([`select::by_aic`], [`select::pays`]) keep; while it leaves the held-out
//! error above the floor, a second is sought on top of it among the first
//! round's [`SECOND_ROUND`] next best.

use super::calibrate::Calibrated;
use super::condition::Conditioned;
use super::evaluate::{
    fit_settings, global_fit, parallel, refine_settings, sampled, settings_of, simulated_value, value_of, Context,
    Evaluator, Replay,
};
use super::evidence::RecordEvidence;
use super::{
    effects, error, fit, select, Candidate, DiagnoseError, FitParam, Options, Sensor, Setting, Timing, JOINT_REFITS,
    JOINT_ROUNDS, SECOND_ROUND,
};
use harness_master::RunResult;
use harness_system::scenario::StartValue;
use model_description::Signature;
use std::collections::BTreeMap;
use std::path::Path;

/// What the trace found.
pub struct Traced {
    /// Every candidate fitted, both rounds.
    pub candidates: Vec<Candidate>,
    /// The effects kept: the first that pays, and a second on top of it.
    pub chosen: Vec<Candidate>,
    pub notes: Vec<String>,
}

/// The trace stage: each declared effect, and the sensor effects of every
/// channel, fitted on top of the calibration's base.
pub fn trace(
    c: &Conditioned,
    cal: &Calibrated,
    evidence: &RecordEvidence,
    ev: &mut Evaluator,
    options: &Options,
    timing: &mut Timing,
) -> Result<Traced, DiagnoseError> {
    let cx = &cal.declared.cx;
    let replay = &c.replay_with_orbits();
    let mut notes = Vec::new();
    let jobs = jobs(c, cal, evidence)?;
    eprintln!("diagnose: tracing {} unit effects and the sensor effects of {} channels", jobs.len(), c.channels.len());
    let mut candidates =
        candidates_on(&c.scenario_path, replay, cx, &jobs, &cal.base_run, &cal.base, options, c.max_delay, &mut notes)?;
    timing.lap("trace", Some(candidates.iter().map(|c| c.simulations).sum()));
    let (aic_ref, held_ref) = cal.reference();
    let reference = if cal.fit.is_some() { "calibrated" } else { "declared" };
    let mut chosen: Vec<Candidate> = Vec::new();
    match select::by_aic(&candidates) {
        Some(b) if select::pays(&b, aic_ref, held_ref) => chosen.push(b),
        Some(b) => notes.push(format!(
            "best candidate {} on {} does not pay: AIC {:.1} against {:.1} {reference}, held-out {:.4} against {:.4}",
            b.effect, b.instance, b.aic, aic_ref, b.held_out_after, held_ref
        )),
        None => notes.push("no candidate could be fitted".into()),
    }
    if let Some(first) = chosen.first().cloned().filter(|f| !select::explained(f, &cal.floor)) {
        let base2 = Base {
            settings: first.settings.clone(),
            sensor: first.sensor,
            name: Some((first.effect.clone(), first.instance.clone())),
            k: first.k,
            uncertain: cal.base.uncertain.clone(),
        };
        let run2 = ev.run(&base2.settings)?;
        let mut next: Vec<&Candidate> = candidates
            .iter()
            .filter(|c| c.error_after.is_finite() && !(c.effect == first.effect && c.instance == first.instance))
            .collect();
        next.sort_by(|a, b| a.aic.total_cmp(&b.aic));
        let next: Vec<(String, String)> =
            next.iter().take(SECOND_ROUND).map(|c| (c.effect.clone(), c.instance.clone())).collect();
        // On top of the first effect, which already moved the uncertain
        // parameters where it was fitted jointly: no second global search.
        let jobs2: Vec<Job> = jobs
            .iter()
            .filter(|j| next.iter().any(|(e, i)| *e == j.effect.name && i == &j.instance))
            .map(|j| Job { global: false, ..j.clone() })
            .collect();
        eprintln!("diagnose: a second effect on top of {} on {}", first.effect, first.instance);
        let second =
            candidates_on(&c.scenario_path, replay, cx, &jobs2, &run2, &base2, options, c.max_delay, &mut notes)?;
        timing.lap("trace, a second effect", Some(second.iter().map(|c| c.simulations).sum::<usize>() + 1));
        match select::by_aic(&second) {
            Some(b) if select::pays(&b, first.aic, first.held_out_after) => {
                chosen.push(b);
                refine_jointly(ev, cx, &mut chosen, options.budget)?;
            }
            Some(b) => notes.push(format!("second effect {} on {} on top of {} does not pay: AIC {:.1} against {:.1}, held-out {:.4} against {:.4}", b.effect, b.instance, first.effect, b.aic, first.aic, b.held_out_after, first.held_out_after)),
            None => {}
        }
        candidates.extend(second);
    }
    Ok(Traced { candidates, chosen, notes })
}

/// One job per effect each instance's unit declares, its boxes made
/// absolute where they are relative to a simulated value; fitted jointly
/// from global starts where the record's evidence shows one of its
/// signature kinds, or where the calibration falls short.
fn jobs(c: &Conditioned, cal: &Calibrated, evidence: &RecordEvidence) -> Result<Vec<Job>, DiagnoseError> {
    let overrides = &c.replay.overrides;
    let found_kinds = evidence.kinds();
    let mut jobs = Vec::new();
    for inst in &c.plain.instances {
        for mut e in effects::declared(&inst.fmu)? {
            for p in &mut e.params {
                if let Some(of) = p.relative_to.take() {
                    let first = overrides.start.unwrap_or(c.plain.experiment.start) + c.plain.experiment.step;
                    let v = simulated_value(&c.scenario_path, overrides, &cal.base.settings, first, &inst.name, &of)?;
                    if !(v > 0.0 && v.is_finite()) {
                        return Err(DiagnoseError::Bad(format!(
                            "effect {} on {}: its box for '{}' is relative to {of} = {v}, which is not positive",
                            e.name, inst.name, p.name
                        )));
                    }
                    p.dim = fit::Dim { lo: p.dim.lo * v, hi: p.dim.hi * v, ..p.dim };
                }
            }
            let named = e.signatures.iter().any(|k| found_kinds.contains(k));
            jobs.push(Job { global: cal.short.is_some() || named, effect: e, instance: inst.name.clone() });
        }
    }
    Ok(jobs)
}

/// What a candidate is fitted on top of: the declared or calibrated model,
/// or the effect selected in the first round (its start values and sensor).
#[derive(Debug, Clone, Default)]
pub(super) struct Base {
    pub(super) settings: Vec<Setting>,
    pub(super) sensor: Option<Sensor>,
    /// The first effect's name and instance.
    pub(super) name: Option<(String, String)>,
    /// The parameters already fitted (uncertain ones and the first effect's).
    pub(super) k: usize,
    /// The calibrated uncertain parameters, refitted jointly with each effect.
    pub(super) uncertain: Vec<FitParam>,
}

/// A candidate from its run: `run` with `settings` (all of them, the base's
/// included) through `sensor`; the evidence is read in the residual of
/// `base_run`, the model it is added to.
#[allow(clippy::too_many_arguments)]
pub(super) fn candidate(
    cx: &Context,
    effect: &str,
    signatures: &[Signature],
    instance: &str,
    parameters: BTreeMap<String, f64>,
    k_own: usize,
    settings: Vec<Setting>,
    sensor: Option<Sensor>,
    run: &RunResult,
    base_run: &RunResult,
    base: &Base,
) -> Result<Candidate, DiagnoseError> {
    let (obj, sim) = cx.score(run, sensor)?;
    let errors = error::errors(&cx.channels, &cx.meas, &sim, &cx.split);
    let k = k_own.max(1) + base.k;
    // Evidence: on the channel with the largest residual (sensor: its channel).
    let (_, base_sim) = cx.score(base_run, base.sensor)?;
    let worst = sensor.filter(|_| effect.starts_with("sensor_")).map(|s| s.channel).unwrap_or_else(|| {
        (0..cx.channels.len()).fold(0, |w, c| {
            if error::nrmse(&cx.meas[c], &base_sim[c]) > error::nrmse(&cx.meas[w], &base_sim[w]) {
                c
            } else {
                w
            }
        })
    });
    let (text, score) = if effect.starts_with("sensor_") {
        effects::sensor_evidence(effect, &cx.at, &cx.meas[worst], &base_sim[worst])
    } else {
        effects::effect_evidence(signatures, &cx.at, &cx.meas[worst], &base_sim[worst])
    };
    Ok(Candidate {
        effect: effect.to_string(),
        instance: instance.to_string(),
        parameters,
        on_top_of: base.name.as_ref().map(|(e, i)| format!("{e} on {i}")),
        error_after: errors.total,
        held_out_after: errors.held_out,
        per_channel_after: errors.per_channel.clone(),
        aic: error::aic(obj, cx.n(), k),
        objective: obj,
        k,
        signatures: signatures.to_vec(),
        evidence: format!("{}: {text}", cx.channels[worst]),
        evidence_score: score,
        simulations: 0,
        seconds: 0.0,
        settings,
        sensor,
        errors,
        dims: Vec::new(),
    })
}

/// The sensor candidates of one channel, fitted on `base_run` without
/// re-simulating: a gain (least squares on the layer's centred signals) and
/// a delay in [0, `max_delay`]. On top of a first sensor effect only the
/// same channel's other sensor effect is tried.
pub(super) fn sensor_candidates(
    cx: &Context,
    base_run: &RunResult,
    base: &Base,
    c: usize,
    max_delay: f64,
) -> Result<Vec<Candidate>, DiagnoseError> {
    let s0 = match base.sensor {
        Some(s) if s.channel != c => return Ok(vec![]),
        Some(s) => s,
        None => Sensor::identity(c),
    };
    let taken = |e: &str| base.name.as_ref().is_some_and(|(n, _)| n == e);
    let name = &cx.channels[c];
    let fit = cx.split.fit.clone();
    let raw = sampled(base_run, &cx.channels, &cx.at, Some(Sensor { gain: 1.0, ..s0 }))?;
    let mut out = Vec::new();
    let make = |effect: &str, pname: &str, x: f64, s: Sensor| {
        candidate(
            cx,
            effect,
            &[],
            name,
            BTreeMap::from([(pname.to_string(), x)]),
            1,
            base.settings.clone(),
            Some(s),
            base_run,
            base_run,
            base,
        )
    };
    if !taken("sensor_gain") {
        let (m, y) = (&cx.meas[c][fit.clone()], &raw[c][fit.clone()]);
        let (mm, my) = (m.iter().sum::<f64>() / m.len() as f64, y.iter().sum::<f64>() / y.len() as f64);
        let yy: f64 = y.iter().map(|x| (x - my) * (x - my)).sum();
        let gain =
            if yy > 0.0 { (m.iter().zip(y).map(|(m, y)| (m - mm) * (y - my)).sum::<f64>() / yy).abs() } else { 1.0 };
        out.push(make("sensor_gain", "gain", gain, Sensor { gain, ..s0 })?);
    }
    if !taken("sensor_delay") && max_delay > 0.0 {
        // A dense scan (cheap, no simulation), then a bounded refinement.
        let score = |tau: f64| cx.score(base_run, Some(Sensor { tau, ..s0 })).map(|x| x.0).unwrap_or(f64::INFINITY);
        let n = 400;
        let (mut best, mut bt) = (f64::INFINITY, 0.0);
        for k in 0..=n {
            let tau = max_delay * k as f64 / n as f64;
            let v = score(tau);
            if v < best {
                best = v;
                bt = tau;
            }
        }
        let dt = max_delay / n as f64;
        let m =
            fit::minimize(&[fit::Dim::linear((bt - dt).max(0.0), (bt + dt).min(max_delay))], Some(&[bt]), 40, |x| {
                score(x[0])
            });
        let tau = m.x[0];
        out.push(make("sensor_delay", "tau", tau, Sensor { tau, ..s0 })?);
    }
    Ok(out)
}

/// One unit-effect job: the effect and the instance it is tried on, and
/// whether it is fitted jointly with the uncertain parameters from global
/// starts (the record's evidence names it, or the calibration alone did not
/// reach the record) or on top of the calibrated model.
#[derive(Clone)]
pub(super) struct Job {
    pub(super) effect: effects::Effect,
    pub(super) instance: String,
    pub(super) global: bool,
}

/// Fits an effect on top of `base`: its own parameters first (the uncertain
/// ones held at their calibrated values), then all of them jointly.
pub(super) fn run_job(
    ev: &mut Evaluator,
    cx: &Context,
    job: &Job,
    base_run: &RunResult,
    base: &Base,
    budget: usize,
) -> Result<Candidate, DiagnoseError> {
    let started = std::time::Instant::now();
    let mut fixed = base.settings.clone();
    fixed.extend(job.effect.switches.iter().map(|v| Setting {
        instance: job.instance.clone(),
        variable: v.to_string(),
        value: StartValue::Boolean(true),
    }));
    let own: Vec<FitParam> = job.effect.params.iter().map(|p| (job.instance.clone(), p.name.clone(), p.dim)).collect();
    let (mut x, mut sims) = (Vec::new(), 0);
    let joint = job.global && !own.is_empty();
    let fitted: Vec<FitParam> = if joint {
        // Jointly with the uncertain parameters (if any), from the calibrated
        // values and the middle of the effect's box, and from a spread of starts.
        let mut all = base.uncertain.clone();
        all.extend(own.iter().cloned());
        let start: Vec<f64> =
            all.iter().map(|(i, v, d)| value_of(&base.settings, i, v).unwrap_or_else(|| d.x(0.5))).collect();
        let (fx, _, n) = global_fit(ev, cx, &all, &fixed, base.sensor, &start, budget);
        x = fx;
        sims += n;
        all
    } else {
        if !own.is_empty() {
            let (fx, _, n) = fit_settings(ev, cx, &own, &fixed, base.sensor, None, budget * own.len());
            x = fx;
            sims += n;
        }
        own.clone()
    };
    let settings = settings_of(&fitted, &x, &fixed);
    let parameters = keyed(&fitted, &own, &settings);
    let run = ev.run(&settings)?;
    let mut c = candidate(
        cx,
        &job.effect.name,
        &job.effect.signatures,
        &job.instance,
        parameters,
        own.len(),
        settings,
        base.sensor,
        &run,
        base_run,
        base,
    )?;
    c.simulations = sims + 1;
    c.seconds = started.elapsed().as_secs_f64();
    c.dims = if joint { fitted } else { own };
    if joint && !base.uncertain.is_empty() {
        c.evidence = format!("{} (fitted jointly with the uncertain parameters from global starts)", c.evidence);
    } else if joint {
        c.evidence = format!("{} (fitted from global starts)", c.evidence);
    }
    eprintln!(
        "diagnose: {} on {}: {} simulations in {:.1} s, error {:.4} (held-out {:.4})",
        c.effect, c.instance, c.simulations, c.seconds, c.error_after, c.held_out_after
    );
    Ok(c)
}

/// A unit effect's candidate refitted jointly with the calibrated uncertain
/// parameters (Nelder-Mead from the two fits); its parameters then include
/// the uncertain ones as `inst.var`.
pub(super) fn refit_with_uncertain(
    ev: &mut Evaluator,
    cx: &Context,
    c: &Candidate,
    base_run: &RunResult,
    base: &Base,
    budget: usize,
) -> Result<Candidate, DiagnoseError> {
    let started = std::time::Instant::now();
    let own = c.dims.clone();
    let mut joint = base.uncertain.clone();
    joint.extend(own.iter().cloned());
    let start: Vec<f64> = joint.iter().map(|(i, v, d)| value_of(&c.settings, i, v).unwrap_or(d.lo)).collect();
    let (jx, _, n) = refine_settings(ev, cx, &joint, &c.settings, base.sensor, &start, budget * joint.len());
    let settings = settings_of(&joint, &jx, &c.settings);
    let parameters = keyed(&joint, &own, &settings);
    let run = ev.run(&settings)?;
    let mut r = candidate(
        cx,
        &c.effect,
        &c.signatures,
        &c.instance,
        parameters,
        own.len(),
        settings,
        base.sensor,
        &run,
        base_run,
        base,
    )?;
    r.simulations = c.simulations + n + 1;
    r.seconds = c.seconds + started.elapsed().as_secs_f64();
    r.dims = joint;
    r.evidence = format!("{} (refitted jointly with the uncertain parameters)", r.evidence);
    Ok(r)
}

/// Every candidate on top of `base`: the unit-effect jobs spread over
/// `threads` workers (each loads its own scenario), then the sensor effects
/// on `base_run`. A job that fails becomes a note.
#[allow(clippy::too_many_arguments)]
pub(super) fn candidates_on(
    scenario_path: &Path,
    replay: &Replay,
    cx: &Context,
    jobs: &[Job],
    base_run: &RunResult,
    base: &Base,
    options: &Options,
    max_delay: f64,
    notes: &mut Vec<String>,
) -> Result<Vec<Candidate>, DiagnoseError> {
    // The costliest first (their budget grows with their parameters), so
    // that no worker is left alone with a long fit at the end.
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by_key(|&k| {
        let dims = jobs[k].effect.params.len() + if jobs[k].global { base.uncertain.len() } else { 0 };
        std::cmp::Reverse(dims)
    });
    let mut results: Vec<Option<Result<Candidate, DiagnoseError>>> = (0..jobs.len()).map(|_| None).collect();
    let ran = parallel(scenario_path, replay, options.threads, jobs.len(), |ev, i| {
        run_job(ev, cx, &jobs[order[i]], base_run, base, options.budget)
    })?;
    for (i, r) in ran.into_iter().enumerate() {
        results[order[i]] = Some(r);
    }
    let mut out: Vec<Candidate> = Vec::new();
    for (k, r) in results.into_iter().flatten().enumerate() {
        match r {
            Ok(c) => out.push(c),
            Err(e) => notes.push(format!("{} on {}: {e}", jobs[k].effect.name, jobs[k].instance)),
        }
    }
    if !base.uncertain.is_empty() && !out.is_empty() {
        // The best by their own fit are refitted jointly with the uncertain parameters.
        // (Those fitted jointly already name the uncertain ones as `inst.var`.)
        let mut order: Vec<usize> =
            (0..out.len()).filter(|&i| !out[i].parameters.keys().any(|k| k.contains('.'))).collect();
        order.sort_by(|&a, &b| out[a].aic.total_cmp(&out[b].aic));
        let best: Vec<usize> = order.into_iter().take(JOINT_REFITS).collect();
        let joint = parallel(scenario_path, replay, options.threads, best.len(), |ev, j| {
            refit_with_uncertain(ev, cx, &out[best[j]], base_run, base, options.budget)
        })?;
        for (j, r) in joint.into_iter().enumerate() {
            match r {
                Ok(c) if c.objective < out[best[j]].objective => out[best[j]] = c,
                Ok(_) => {}
                Err(e) => {
                    notes.push(format!("joint refit of {} on {}: {e}", out[best[j]].effect, out[best[j]].instance))
                }
            }
        }
    }
    for c in 0..cx.channels.len() {
        out.extend(sensor_candidates(cx, base_run, base, c, max_delay)?);
    }
    Ok(out)
}

/// Two selected effects fitted one after the other: refits them together,
/// alternating the unit parameters (re-simulating, the sensor held) and the
/// sensor's parameter (on the run, no simulation), and keeps the result if
/// it fits better. The last candidate carries the joint fit.
pub(super) fn refine_jointly(
    ev: &mut Evaluator,
    cx: &Context,
    chosen: &mut [Candidate],
    budget: usize,
) -> Result<(), DiagnoseError> {
    let started = std::time::Instant::now();
    let last = chosen.last().expect("two effects").clone();
    let mut params: Vec<FitParam> = Vec::new();
    for c in chosen.iter().filter(|c| !c.effect.starts_with("sensor_")) {
        for d in &c.dims {
            if !params.iter().any(|p| p.0 == d.0 && p.1 == d.1) {
                params.push(d.clone());
            }
        }
    }
    let fixed = last.settings.clone();
    let mut x: Vec<f64> = params.iter().map(|(i, v, _)| value_of(&last.settings, i, v).expect("fitted")).collect();
    let mut sensor = last.sensor;
    let sensor_field = chosen.iter().find(|c| c.effect.starts_with("sensor_")).map(|c| c.effect.clone());
    let mut sims = 0;
    // Alternated while a round still lowers the objective by a thousandth
    // (a sensor's gain trades with a stiffness along a valley that one
    // round at a time descends slowly), at most JOINT_ROUNDS rounds.
    let mut previous = f64::INFINITY;
    for _ in 0..JOINT_ROUNDS {
        let mut value = f64::INFINITY;
        if !params.is_empty() {
            let (nx, v, n) = if params.len() <= 2 {
                fit_settings(ev, cx, &params, &fixed, sensor, Some(&x), budget)
            } else {
                refine_settings(ev, cx, &params, &fixed, sensor, &x, budget * params.len())
            };
            x = nx;
            value = v;
            sims += n;
        }
        if let (Some(field), Some(s0)) = (&sensor_field, sensor) {
            let run = ev.run(&settings_of(&params, &x, &fixed))?;
            sims += 1;
            let v0 = *s0.clone().field(field);
            let half = 0.5 * v0.abs() + 1e-12;
            let lo = if field == "sensor_delay" { (v0 - half).max(0.0) } else { v0 - half };
            let m = fit::minimize(&[fit::Dim::linear(lo, v0 + half)], Some(&[v0]), 40, |v| {
                let mut s = s0;
                *s.field(field) = v[0];
                cx.score(&run, Some(s)).map(|r| r.0).unwrap_or(f64::INFINITY)
            });
            let mut s = s0;
            *s.field(field) = m.x[0];
            sensor = Some(s);
            value = value.min(m.value);
        }
        if !(value < previous * (1.0 - 1e-3)) {
            break;
        }
        previous = value;
    }
    let settings = settings_of(&params, &x, &fixed);
    let run = ev.run(&settings)?;
    let (obj, _) = cx.score(&run, sensor)?;
    if obj >= last.objective {
        return Ok(());
    }
    let mut refined = candidate(
        cx,
        &last.effect,
        &last.signatures,
        &last.instance,
        BTreeMap::new(),
        0,
        settings,
        sensor,
        &run,
        &run,
        &Base::default(),
    )?;
    // Parameters back into each selected effect.
    for c in chosen.iter_mut() {
        for (name, value) in c.parameters.iter_mut() {
            let hit =
                params.iter().position(|(i, v, _)| (*i == c.instance && v == name) || *name == format!("{i}.{v}"));
            if let Some(k) = hit {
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
    refined.seconds = last_c.seconds + started.elapsed().as_secs_f64();
    refined.dims = last_c.dims.clone();
    *last_c = refined;
    Ok(())
}

/// The fitted values by name: an effect's own parameters by their variable,
/// the uncertain ones as `inst.var`.
fn keyed(fitted: &[FitParam], own: &[FitParam], settings: &[Setting]) -> BTreeMap<String, f64> {
    fitted
        .iter()
        .map(|(i, v, _)| {
            let key = if own.iter().any(|(oi, ov, _)| oi == i && ov == v) { v.clone() } else { format!("{i}.{v}") };
            (key, value_of(settings, i, v).expect("fitted"))
        })
        .collect()
}
