//! The outputs of a diagnosis: DIR/report.json, DIR/report.md,
//! DIR/calibrated.toml (the scenario replaying the record's driving columns,
//! with each instance the selection sets on its re-packaged FMU, whose start
//! values carry the selected parameters) and the plots: measured against
//! simulated before and after, and the residual's spectrum.

use super::{DiagnoseError, Report};
use crate::scenario::StartValue;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Channels in the before/after plot (two panels each).
const MAX_CHANNELS_PLOTTED: usize = 6;

fn io(what: &Path, e: impl std::fmt::Display) -> DiagnoseError {
    DiagnoseError::Io(format!("{}: {e}", what.display()))
}

fn value(v: &StartValue) -> toml::Value {
    match v {
        StartValue::Real(x) => toml::Value::Float(*x),
        StartValue::Integer(i) => toml::Value::Integer(*i as i64),
        StartValue::Boolean(b) => toml::Value::Boolean(*b),
        StartValue::String(s) => toml::Value::String(s.clone()),
    }
}

/// The calibrated scenario's text: the original with absolute FMU paths, the
/// driving instances on their `table` files, the selected start values, and
/// the measured channels recorded.
pub fn calibrated_toml(report: &Report, scenario: &Path, tables: &[(String, PathBuf)], channels: &[String]) -> Result<String, DiagnoseError> {
    let text = std::fs::read_to_string(scenario).map_err(|e| io(scenario, e))?;
    let mut doc: toml::Table = toml::from_str(&text).map_err(|e| io(scenario, e))?;
    let dir = scenario.parent().unwrap_or(Path::new(".")).to_path_buf();
    let instances = doc.get_mut("instances").and_then(|v| v.as_table_mut()).ok_or_else(|| io(scenario, "no [instances]"))?;
    for (name, inst) in instances.iter_mut() {
        let t = inst.as_table_mut().ok_or_else(|| io(scenario, format!("instances.{name} is not a table")))?;
        match report.calibrated_fmus.get(name.as_str()) {
            Some(f) => {
                t.insert("fmu".into(), toml::Value::String(f.clone()));
            }
            None => {
                if let Some(f) = t.get("fmu").and_then(|v| v.as_str()) {
                    let abs = super::absolute(&dir.join(f));
                    t.insert("fmu".into(), toml::Value::String(abs.display().to_string()));
                }
            }
        }
        if !t.contains_key("parameters") {
            t.insert("parameters".into(), toml::Value::Table(toml::Table::new()));
        }
        let params = t.get_mut("parameters").and_then(|v| v.as_table_mut()).ok_or_else(|| io(scenario, format!("instances.{name}.parameters is not a table")))?;
        for (inst, table) in tables {
            if inst == name {
                params.insert("profile".into(), toml::Value::String("table".into()));
                params.insert("table_file".into(), toml::Value::String(table.display().to_string()));
                params.insert("delay".into(), toml::Value::Float(0.0));
            }
        }
        // The selected values are the re-packaged FMU's start values: a
        // scenario value for the same parameter would hide them.
        for s in &report.settings {
            if &s.instance == name {
                params.remove(&s.variable);
            }
        }
    }
    let record_all = doc.get("record_all").and_then(|v| v.as_bool()).unwrap_or(false);
    if !record_all {
        let rec = doc.entry("record").or_insert_with(|| toml::Value::Array(vec![]));
        if let Some(a) = rec.as_array_mut() {
            for c in channels {
                if !a.iter().any(|v| v.as_str() == Some(c)) {
                    a.push(toml::Value::String(c.clone()));
                }
            }
        }
    }
    let mut head = format!(
        "# Calibrated by `harness diagnose` from {} against {}.\n# Verdict: {}; error before {:.4} (held-out {:.4}), after {:.4} (held-out {:.4}).\n",
        scenario.display(),
        report.record,
        report.verdict,
        report.error_before.total,
        report.error_before.held_out,
        report.error_after.total,
        report.error_after.held_out
    );
    for s in &report.settings {
        let _ = writeln!(head, "# {}.{} = {} (a start value of {})", s.instance, s.variable, value(&s.value), report.calibrated_fmus.get(&s.instance).map_or("?", |f| f.as_str()));
    }
    if let Some(s) = report.sensor {
        let _ = writeln!(
            head,
            "# The selected effect is in the measurement layer, not in an FMU: channel {} is measured as {} * y(t - {}) + {}; this file runs the model without it.",
            report.channels[s.channel], s.gain, s.tau, s.offset
        );
    }
    let body = toml::to_string(&doc).map_err(|e| io(scenario, e))?;
    Ok(head + &body)
}

pub fn markdown(r: &Report) -> String {
    let mut s = String::new();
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
    let _ = writeln!(s, "\nChannels: {}. Driving: {}.", r.channels.join(", "), r.driving.iter().map(|(c, i)| format!("{c} replaces {i}")).collect::<Vec<_>>().join(", "));
    let _ = writeln!(s, "Samples: {} fitted, {} held out. Noise floor (nrmse of a perfect model): {:.4} fit, {:.4} held-out.\n", r.samples_fit, r.samples_held_out, r.noise_floor, r.noise_floor_held_out);
    let _ = writeln!(s, "| | fit part | held out |\n|---|---|---|");
    let _ = writeln!(s, "| error before | {:.4} | {:.4} |", r.error_before.total, r.error_before.held_out);
    let _ = writeln!(s, "| error after | {:.4} | {:.4} |\n", r.error_after.total, r.error_after.held_out);
    if let Some(p) = &r.parameters_fit {
        let _ = writeln!(s, "Uncertain parameters re-identified: {} -> error {:.4}, held-out {:.4}\n", p.parameters.iter().map(|(k, v)| format!("{k} = {v:.4e}")).collect::<Vec<_>>().join(", "), p.error_after, p.held_out_after);
    }
    if !r.candidates.is_empty() {
        let _ = writeln!(s, "| candidate | on | parameters | error after | held out | AIC | evidence |\n|---|---|---|---|---|---|---|");
        for c in &r.candidates {
            let params: Vec<String> = c.parameters.iter().map(|(k, v)| format!("{k} = {v:.3e}")).collect();
            let _ = writeln!(s, "| {} | {} | {} | {:.4} | {:.4} | {:.1} | {} |", c.effect, c.instance, params.join(", "), c.error_after, c.held_out_after, c.aic, c.evidence);
        }
    }
    for (inst, f) in &r.calibrated_fmus {
        let _ = writeln!(s, "\nRe-packaged FMU of {inst} with the selected start values: {f}");
    }
    for n in &r.notes {
        let _ = writeln!(s, "\n- {n}");
    }
    s
}

/// Writes report.json, report.md and calibrated.toml.
pub fn write(r: &Report, scenario: &Path, out: &Path, tables: &[(String, PathBuf)], channels: &[String]) -> Result<(), DiagnoseError> {
    let json = serde_json::to_string_pretty(r).map_err(|e| io(out, e))? + "\n";
    let p = out.join("report.json");
    std::fs::write(&p, json).map_err(|e| io(&p, e))?;
    let p = out.join("report.md");
    std::fs::write(&p, markdown(r)).map_err(|e| io(&p, e))?;
    let p = out.join("calibrated.toml");
    std::fs::write(&p, calibrated_toml(r, scenario, tables, channels)?).map_err(|e| io(&p, e))?;
    Ok(())
}

/// Per channel, one panel with the measured signal, the simulation before and
/// after, and one with the residuals before and after; a dashed line where
/// the held-out part begins.
pub fn plot(path: &Path, r: &Report, at: &[f64], meas: &[Vec<f64>], before: &[Vec<f64>], after: &[Vec<f64>]) -> Result<(), String> {
    let line = |y: &[f64]| -> Vec<(f64, f64)> { at.iter().copied().zip(y.iter().copied()).collect() };
    let residual = |sim: &[f64], c: usize| -> Vec<f64> { meas[c].iter().zip(sim).map(|(m, s)| m - s).collect() };
    let mut panels = Vec::new();
    for (c, name) in r.channels.iter().enumerate().take(MAX_CHANNELS_PLOTTED) {
        panels.push(crate::plot::Panel {
            caption: name.clone(),
            lines: vec![("measured".into(), line(&meas[c])), ("simulated before".into(), line(&before[c])), ("simulated after".into(), line(&after[c]))],
        });
        panels.push(crate::plot::Panel {
            caption: format!("{name}: residual (measured - simulated)"),
            lines: vec![("before".into(), line(&residual(&before[c], c))), ("after".into(), line(&residual(&after[c], c)))],
        });
    }
    let held = at.get(r.samples_fit).copied();
    let axes = crate::plot::Axes { x_label: "time [s]", log_y: false, mark: held.map(|t| (t, "held out from here")) };
    crate::plot::panels(path, &format!("{}: verdict {}", r.scenario, r.verdict), &panels, &axes)
}

/// The residual's amplitude spectrum before and after, one panel per channel.
pub fn plot_spectra(path: &Path, r: &Report, at: &[f64], meas: &[Vec<f64>], before: &[Vec<f64>], after: &[Vec<f64>]) -> Result<(), String> {
    let residual = |sim: &[f64], c: usize| -> Vec<f64> { meas[c].iter().zip(sim).map(|(m, s)| m - s).collect() };
    let panels: Vec<crate::plot::Panel> = (0..r.channels.len())
        .map(|c| crate::plot::Panel {
            caption: format!("{}: residual amplitude spectrum", r.channels[c]),
            lines: vec![
                ("measured".to_string(), super::effects::spectrum(at, &meas[c])),
                ("residual before".to_string(), super::effects::spectrum(at, &residual(&before[c], c))),
                ("residual after".to_string(), super::effects::spectrum(at, &residual(&after[c], c))),
            ],
        })
        .collect();
    let axes = crate::plot::Axes { x_label: "frequency [Hz]", log_y: true, mark: None };
    crate::plot::panels(path, &format!("{}: verdict {}", r.scenario, r.verdict), &panels, &axes)
}
