//! The outputs of a diagnosis: DIR/report.json, DIR/report.md
//! ([`markdown`]), DIR/calibrated.toml ([`calibrated_toml`]: the scenario
//! replaying the record's driving columns, with each instance the selection
//! sets on its re-packaged FMU, whose start values carry the selected
//! parameters) and the plots ([`plot`], [`plot_spectra`]): measured against
//! simulated before and after, and the residual's spectrum.

mod calibrated;
mod markdown;
mod plots;

pub use calibrated::calibrated_toml;
pub use markdown::markdown;
pub use plots::{
    channel_units, own_axis, plot, plot_spectra, spectra_figure, time_figure, windows, Traces, Window, WINDOW_PERIODS,
};

use super::{DiagnoseError, Report};
use harness_system::scenario::StartValue;
use std::path::{Path, PathBuf};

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

/// Writes report.json, report.md and calibrated.toml.
pub fn write(
    r: &Report,
    scenario: &Path,
    out: &Path,
    tables: &[(String, String, PathBuf)],
    channels: &[String],
) -> Result<(), DiagnoseError> {
    let json = serde_json::to_string_pretty(r).map_err(|e| io(out, e))? + "\n";
    let p = out.join("report.json");
    std::fs::write(&p, json).map_err(|e| io(&p, e))?;
    let p = out.join("report.md");
    std::fs::write(&p, markdown(r)).map_err(|e| io(&p, e))?;
    let p = out.join("calibrated.toml");
    std::fs::write(&p, calibrated_toml(r, scenario, tables, channels)?).map_err(|e| io(&p, e))?;
    Ok(())
}
