//! The plots of a run: its recorded signals (signals.png) and its energy
//! ledger (ledger.png).

use super::ticks::{log_tick_text, log_ticks};
use super::{draw_legend, figure, register_font, Figure, Line, Panel, PlotError, Ticked, BLUE, GREEN, RED};
use harness_master::RunResult;
use plotters::prelude::*;
use std::path::Path;

/// The most panels in signals.png.
const MAX_PANELS: usize = 12;

/// Recorded signals against time, one panel each (the first `MAX_PANELS`).
pub fn signals(path: &Path, title: &str, r: &RunResult) -> Result<(), PlotError> {
    let list: Vec<Panel> = r
        .columns
        .iter()
        .enumerate()
        .take(MAX_PANELS)
        .map(|(k, name)| Panel {
            caption: name.clone(),
            x_label: "time".into(),
            x_unit: Some("s".into()),
            lines: vec![Line::new(
                name.clone(),
                r.times.iter().zip(&r.rows).map(|(t, row)| (*t, row[k])).collect(),
                BLUE,
                1,
            )],
            ..Panel::default()
        })
        .collect();
    figure(path, &Figure::new(title, 1, list))
}

/// The energy ledger per instance: injected, stored, dissipated [J], on a
/// logarithmic axis (a suspension's hundreds of joules beside a harvester's
/// microjoules).
pub fn ledger(path: &Path, title: &str, r: &RunResult) -> Result<(), PlotError> {
    register_font()?;
    if r.ledger.is_empty() {
        return Ok(());
    }
    let values: Vec<f64> =
        r.ledger.iter().flat_map(|(_, i, s, d)| [i.abs(), s.abs(), d.abs()]).filter(|v| *v > 0.0).collect();
    if values.is_empty() {
        return Ok(());
    }
    let hi = values.iter().copied().fold(0.0f64, f64::max) * 5.0;
    let lo = (values.iter().copied().fold(f64::INFINITY, f64::min) / 5.0).max(hi * 1e-16);
    let n = r.ledger.len();
    let root = BitMapBackend::new(path, (1000, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..n as f64, Ticked::log(lo, hi, log_ticks(lo, hi, 9)))?;
    let names: Vec<String> = r.ledger.iter().map(|l| l.0.clone()).collect();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(2 * n + 1)
        .x_label_formatter(&|x| {
            let k = (x - 0.5).round();
            if (x - 0.5 - k).abs() < 1e-6 && k >= 0.0 {
                names.get(k as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc("energy")
        .y_label_formatter(&|v| log_tick_text(*v, Some("J")))
        .bold_line_style(BLACK.mix(0.12))
        .label_style(("sans-serif", 13))
        .draw()?;
    let colours = [BLUE, GREEN, RED];
    let labels = ["injected", "stored", "dissipated"];
    for (j, (&colour, label)) in colours.iter().zip(labels).enumerate() {
        let bars: Vec<Rectangle<(f64, f64)>> = r
            .ledger
            .iter()
            .enumerate()
            .map(|(i, (_, inj, sto, dis))| {
                let v = [inj, sto, dis][j].abs().max(lo);
                let x0 = i as f64 + 0.15 + 0.23 * j as f64;
                Rectangle::new([(x0, lo), (x0 + 0.22, v)], colour.filled())
            })
            .collect();
        chart
            .draw_series(bars)?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled()));
    }
    draw_legend(&mut chart, 13)?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signals_and_ledger_are_written() {
        let dir = tempfile::tempdir().expect("temp dir");
        let times: Vec<f64> = (0..5000).map(|k| k as f64 * 1e-3).collect();
        let r = RunResult {
            columns: vec!["beam.v".into(), "beam.x".into()],
            rows: times.iter().map(|t| vec![0.25 * (40.0 * t).sin(), 2e-6 * (40.0 * t).cos()]).collect(),
            times,
            ledger: vec![("beam".into(), 3.2e-4, 1.1e-6, 2.9e-4), ("shaker".into(), 150.0, 2.0, 120.0)],
            ..RunResult::default()
        };
        for (name, draw) in
            [("signals.png", signals as fn(&Path, &str, &RunResult) -> Result<(), PlotError>), ("ledger.png", ledger)]
        {
            let path = dir.path().join(name);
            draw(&path, "run", &r).expect("drawn");
            assert!(std::fs::metadata(&path).expect("written").len() > 1000, "{name}");
            if std::env::var_os("DIAGNOSE_PLOTS_KEEP").is_some() {
                std::fs::copy(&path, std::env::temp_dir().join(format!("run_{name}"))).expect("copied");
            }
        }
    }
}
