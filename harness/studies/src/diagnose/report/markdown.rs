//! report.md: the diagnosis as text, section by section.

use crate::diagnose::Report;
use std::fmt::Write as _;

/// report.md (also what `harness diagnose` prints).
pub fn markdown(r: &Report) -> String {
    let mut s = String::new();
    verdict(&mut s, r);
    best(&mut s, r);
    evidence(&mut s, r);
    record(&mut s, r);
    replay(&mut s, r);
    layer_and_errors(&mut s, r);
    calibration(&mut s, r);
    identifiability(&mut s, r);
    candidates(&mut s, r);
    fmus_and_notes(&mut s, r);
    timing(&mut s, r);
    s
}

/// The title, the verdict and the selected explanations with their uncertainties.
fn verdict(s: &mut String, r: &Report) {
    let _ = writeln!(s, "# Diagnosis of {} against {}\n", r.scenario, r.record);
    let _ = writeln!(s, "**Verdict: {}**\n", r.verdict);
    for sel in &r.selected {
        let params: Vec<String> = sel
            .parameters
            .iter()
            .map(|(k, v)| match sel.uncertainty.get(k).copied().flatten() {
                Some(u) => format!("{k} = {v:.4e} ± {u:.2e}"),
                None => format!("{k} = {v:.4e}"),
            })
            .collect();
        let _ = writeln!(s, "- selected: `{}` on {}: {}", sel.effect, sel.instance, params.join(", "));
    }
}

/// The best model found ("after") against the model it improves on.
fn best(s: &mut String, r: &Report) {
    let b = &r.best;
    let _ = writeln!(
        s,
        "\nBest model found (\"after\"): **{}**, held-out error {:.4} against {:.4} {}: {:.1} % of that model's misfit above the noise floor explained, {:.2} noise floors left.{}{}",
        b.model,
        r.error_after.held_out,
        b.reference_held_out,
        b.reference,
        100.0 * b.explained_share,
        b.floors,
        if b.parameters.is_empty() {
            String::new()
        } else {
            format!(" Parameters: {}.", b.parameters.iter().map(|(k, v)| format!("{k} = {v:.4e}")).collect::<Vec<_>>().join(", "))
        },
        if b.flags.is_empty() { String::new() } else { format!(" Flags: {}.", b.flags.join("; ")) }
    );
}

/// What the record showed before any fit.
fn evidence(s: &mut String, r: &Report) {
    if !r.evidence.findings.is_empty() || !r.evidence.coherence.is_empty() {
        let _ = writeln!(s, "\nEvidence read from the record before any fit:");
        for f in &r.evidence.findings {
            let _ = writeln!(s, "- `{}`: {}", f.signature.as_str(), f.text);
        }
        for (ch, coh) in &r.evidence.coherence {
            let _ = writeln!(s, "- {ch}: coherence with the drive {coh:.3}");
        }
    }
}

/// The channels, the driving columns and what conditioning found of the record.
fn record(s: &mut String, r: &Report) {
    let _ = writeln!(
        s,
        "\nChannels: {}. Driving: {}.",
        r.channels.join(", "),
        r.driving.iter().map(|(c, i)| format!("{c} replaces {i}")).collect::<Vec<_>>().join(", ")
    );
    let c = &r.conditioning;
    let _ = writeln!(
        s,
        "Record: {:.1} samples/s ({}), dominant frequency {:.3} Hz ({:.1} samples per period); lead-in {:.3} s{}; start-up window skipped: {:.3} s ({}); sensor delays searched up to {:.3e} s.",
        c.timestamps.sample_rate,
        c.timestamps.note,
        c.dominant_frequency,
        c.samples_per_period,
        c.lead_in,
        match (c.periodic_share, c.periodic_periods) {
            (Some(s), Some(n)) => format!(
                " (the drive's periodic part holds {:.2} % of it over {n:.1} periods; a lead-in needs {:.0} % over {:.0})",
                100.0 * s,
                100.0 * crate::diagnose::condition::PERIODIC_SHARE,
                crate::diagnose::condition::PERIODIC_MIN_PERIODS
            ),
            _ => " (the record starts at rest)".to_string(),
        },
        c.skip,
        c.skip_source,
        c.max_delay
    );
}

/// How exactly the run replays the driving columns, and the replay's step.
fn replay(s: &mut String, r: &Report) {
    let c = &r.conditioning;
    for p in &c.replay {
        let _ = writeln!(s, "Replay of {}: nrmse {:.2e}, amplitude at the dominant frequency {:.4} of the measured ({}x band-limited{}).", p.column, p.nrmse, p.amplitude_ratio, p.upsampling, p.offset_removed.map_or(String::new(), |o| format!(", mean {o:.3e} removed")));
    }
    if !c.replay.is_empty() {
        let _ = writeln!(
            s,
            "Replay step {:.3e} s (the scenario's {:.3e} s): the input interpolated between communication points loses {:.3} % of its amplitude at the dominant frequency.",
            c.step,
            c.step_scenario,
            100.0 * c.input_interpolation_loss
        );
        for k in &c.step_convergence {
            let _ = writeln!(
                s,
                "Step {:.3e} s against half of it, the {} model: the channels differ by {:.4} % of their spread.",
                k.step,
                k.model,
                100.0 * k.difference
            );
        }
    }
}

/// The measurement layer, the samples and the noise floor, the errors before and after.
fn layer_and_errors(s: &mut String, r: &Report) {
    let polarity: Vec<String> = r
        .layer_after
        .iter()
        .map(|(ch, l)| {
            format!("{ch}: {} offset {:.3e}", if l.sign < 0.0 { "reversed," } else { "as recorded," }, l.offset)
        })
        .collect();
    let _ = writeln!(s, "Measurement layer: {}.\n", polarity.join("; "));
    let _ = writeln!(
        s,
        "Samples: {} fitted, {} held out. Noise floor (nrmse of a perfect model): {:.4} fit, {:.4} held-out (the channels' own noise {:.4} / {:.4}, the drive's noise through the model {:.4} / {:.4}).\n",
        r.samples_fit,
        r.samples_held_out,
        r.noise_floor,
        r.noise_floor_held_out,
        r.noise_floor_measured.0,
        r.noise_floor_measured.1,
        r.noise_floor_drive.0,
        r.noise_floor_drive.1
    );
    let _ = writeln!(s, "| | fit part | held out |\n|---|---|---|");
    let _ = writeln!(s, "| error before | {:.4} | {:.4} |", r.error_before.total, r.error_before.held_out);
    let _ = writeln!(s, "| error after | {:.4} | {:.4} |\n", r.error_after.total, r.error_after.held_out);
}

/// The calibration of the uncertain parameters.
fn calibration(s: &mut String, r: &Report) {
    if let Some(c) = &r.calibration {
        let _ = writeln!(
            s,
            "Calibration ({} starts, {} local searches, {} simulations): {} -> error {:.4}, held-out {:.4}{}{}{}\n",
            c.starts,
            c.local_searches,
            c.simulations,
            c.parameters.iter().map(|(k, v)| format!("{k} = {v:.4e}")).collect::<Vec<_>>().join(", "),
            c.error,
            c.held_out,
            if c.at_bound.is_empty() { String::new() } else { format!("; at a bound: {}", c.at_bound.join(", ")) },
            if c.at_physical_limit.is_empty() {
                String::new()
            } else {
                format!(" (at its physical limit: {})", c.at_physical_limit.join(", "))
            },
            if c.worse_than_mean { "; still worse than the mean" } else { "" }
        );
    }
}

/// Which calibrated parameters the record pins.
fn identifiability(s: &mut String, r: &Report) {
    if !r.identifiability.is_empty() {
        let _ = writeln!(
            s,
            "| parameter | calibrated | relative deviation | pinned | trades with |\n|---|---|---|---|---|"
        );
        for p in &r.identifiability {
            let _ = writeln!(
                s,
                "| {} | {:.4e} | {} | {} | {} |",
                p.parameter,
                p.value,
                p.relative_sigma.map_or("-".to_string(), |x| format!("{:.1} %", 100.0 * x)),
                if p.pinned { "yes" } else { "no: fixed for the trace" },
                p.trades_with.join(", ")
            );
        }
        let _ = writeln!(s);
    }
}

/// The ambiguous findings and the candidates' table.
fn candidates(s: &mut String, r: &Report) {
    for a in &r.ambiguous {
        let _ = writeln!(s, "Ambiguous: {a}\n");
    }
    if !r.candidates.is_empty() {
        let _ = writeln!(
            s,
            "| candidate | on | on top of | parameters | error after | held out | AIC | simulations | seconds | evidence |\n|---|---|---|---|---|---|---|---|---|---|"
        );
        for c in &r.candidates {
            let params: Vec<String> = c.parameters.iter().map(|(k, v)| format!("{k} = {v:.3e}")).collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {:.4} | {:.4} | {:.1} | {} | {:.1} | {} |",
                c.effect,
                c.instance,
                c.on_top_of.as_deref().unwrap_or("-"),
                params.join(", "),
                c.error_after,
                c.held_out_after,
                c.aic,
                c.simulations,
                c.seconds,
                c.evidence
            );
        }
    }
}

/// The re-packaged FMUs and the notes.
fn fmus_and_notes(s: &mut String, r: &Report) {
    for (inst, f) in &r.calibrated_fmus {
        let _ = writeln!(s, "\nRe-packaged FMU of {inst} with the selected start values: {f}");
    }
    for n in &r.notes {
        let _ = writeln!(s, "\n- {n}");
    }
}

/// Where the diagnosis spent its time.
fn timing(s: &mut String, r: &Report) {
    let t = &r.timing;
    let _ = writeln!(
        s,
        "\nTime: {:.1} s in all; one run of the model as declared takes {:.2} s.\n\n| stage | seconds | simulations |\n|---|---|---|",
        t.seconds, t.one_run_seconds
    );
    for st in &t.stages {
        let sims = st.simulations.map_or("-".to_string(), |n| n.to_string());
        let _ = writeln!(s, "| {} | {:.1} | {sims} |", st.stage, st.seconds);
    }
}
