//! calibrated.toml: the scenario as the diagnosis calibrated it.

use super::{io, value};
use crate::diagnose::condition::DrivingTable;
use crate::diagnose::DiagnoseError;
use crate::diagnose::Report;
use std::fmt::Write as _;
use std::path::Path;

/// The calibrated scenario's text: the original with absolute FMU paths, the
/// driving instances on their `table` files, the selected start values, and
/// the measured channels recorded.
pub(in crate::diagnose) fn calibrated_toml(
    report: &Report,
    scenario: &Path,
    tables: &[DrivingTable],
    channels: &[String],
) -> Result<String, DiagnoseError> {
    let text = std::fs::read_to_string(scenario).map_err(|e| io(scenario, e))?;
    let mut doc: toml::Table = toml::from_str(&text).map_err(|e| io(scenario, e))?;
    let dir = scenario.parent().unwrap_or(Path::new(".")).to_path_buf();
    let instances =
        doc.get_mut("instances").and_then(|v| v.as_table_mut()).ok_or_else(|| io(scenario, "no [instances]"))?;
    for (name, inst) in instances.iter_mut() {
        let t = inst.as_table_mut().ok_or_else(|| io(scenario, format!("instances.{name} is not a table")))?;
        match report.calibrated_fmus.get(name.as_str()) {
            Some(f) => {
                t.insert("fmu".into(), toml::Value::String(f.clone()));
            }
            None => {
                if let Some(f) = t.get("fmu").and_then(|v| v.as_str()) {
                    let abs = crate::diagnose::absolute(&dir.join(f));
                    t.insert("fmu".into(), toml::Value::String(abs.display().to_string()));
                }
            }
        }
        if !t.contains_key("parameters") {
            t.insert("parameters".into(), toml::Value::Table(toml::Table::new()));
        }
        let params = t
            .get_mut("parameters")
            .and_then(|v| v.as_table_mut())
            .ok_or_else(|| io(scenario, format!("instances.{name}.parameters is not a table")))?;
        for DrivingTable { instance: inst, variable: file, path: table, .. } in tables {
            if inst == name {
                // The replay's start values, as the FMU declares them.
                let replay = report.replay_settings.iter().filter(|(i, _, _)| i == inst);
                for (_, var, text) in replay {
                    params.insert(var.clone(), replay_value(text));
                }
                params.insert(file.clone(), toml::Value::String(table.display().to_string()));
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
    if let Some(e) = doc.get_mut("experiment").and_then(|v| v.as_table_mut()) {
        if let Some(stop) = report.conditioning.stop {
            e.insert("stop".into(), toml::Value::Float(stop));
        }
        // The replay's step, where convergence or the input interpolation
        // divided the scenario's.
        let c = &report.conditioning;
        if (c.step - c.step_scenario).abs() > 1e-12 * c.step_scenario {
            e.insert("step".into(), toml::Value::Float(c.step));
        }
        // The lead-in: the replayed table starts before the record.
        if let Some(start) = report.conditioning.start {
            e.insert("start".into(), toml::Value::Float(start));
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
        let _ = writeln!(
            head,
            "# {}.{} = {} (a start value of {})",
            s.instance,
            s.variable,
            value(&s.value),
            report.calibrated_fmus.get(&s.instance).map_or("?", |f| f.as_str())
        );
    }
    if let Some(s) = report.sensor {
        let _ = writeln!(
            head,
            "# The selected effect is in the measurement layer, not in an FMU: channel {} is measured as {} * y(t - {}); this file runs the model without it.",
            report.channels[s.channel], s.gain, s.tau
        );
    }
    let body = toml::to_string(&doc).map_err(|e| io(scenario, e))?;
    Ok(head + &body)
}

/// A replay start value as TOML: a number where it reads as one, else text
/// (an enumeration item by name).
fn replay_value(text: &str) -> toml::Value {
    match text.parse::<f64>() {
        Ok(x) => toml::Value::Float(x),
        Err(_) => toml::Value::String(text.to_string()),
    }
}
