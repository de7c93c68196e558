//! The outputs of a diagnosis: DIR/report.json, DIR/report.md
//! ([`markdown`]), DIR/calibrated.toml ([`calibrated_toml`]: the scenario
//! replaying the record's driving columns, with each instance the selection
//! sets on its re-packaged FMU, whose start values carry the selected
//! parameters), the plots ([`plot`], [`plot_spectra`]): measured against
//! simulated before and after, and the residual's spectrum, and
//! DIR/report.html ([`write_html`]): all of it on one page, zoomable.

mod calibrated;
mod html;
mod markdown;
mod plots;

pub(in crate::diagnose) use calibrated::calibrated_toml;
pub use markdown::markdown;
pub use plots::{
    channel_units, own_axis, plot, plot_spectra, spectra_figure, time_figure, windows, Traces, Window, WINDOW_PERIODS,
};

use super::condition::DrivingTable;
use super::{DiagnoseError, Report};
use harness_system::scenario::StartValue;
use std::path::Path;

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

/// Writes report.html: the verdict, the errors, the candidates, and the
/// record with the models before and after, whole, in windows and as
/// spectra ([`html::page`]).
pub fn write_html(
    path: &Path,
    r: &Report,
    s: &harness_system::scenario::Scenario,
    at: &[f64],
    meas: &[Vec<f64>],
    before: &[Vec<f64>],
    after: &[Vec<f64>],
) -> Result<(), DiagnoseError> {
    harness_results::html::write(path, &html::page(r, s, at, meas, before, after))
        .map_err(|e| DiagnoseError::Io(e.to_string()))
}

/// Writes report.json, report.md and calibrated.toml.
pub(in crate::diagnose) fn write(
    r: &Report,
    scenario: &Path,
    out: &Path,
    tables: &[DrivingTable],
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
