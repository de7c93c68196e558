//! The plots of a run: its recorded signals (signals.png) and its energy
//! ledger (ledger.png).

use super::ticks::{log_tick_text, log_ticks, TickFormat};
use super::{draw_legend, figure, register_font, Figure, Line, Panel, PlotError, Ticked, BLUE, GREEN, MAGENTA, RED};
use harness_master::RunResult;
use plotters::prelude::*;
use std::path::Path;

/// The most panels in signals.png.
const MAX_PANELS: usize = 12;
/// The most lines in one panel.
const MAX_LINES: usize = 4;
/// Signals of one unit share a panel when their peaks are within this ratio.
const SHARE_RATIO: f64 = 20.0;
/// A run of at least this many periods of a signal is long: its panel gets
/// a window of its last periods beside it, and a spectrum.
const LONG_PERIODS: usize = 40;
/// Periods in the window.
const WINDOW_PERIODS: f64 = 5.0;

const COLOURS: [(RGBColor, &str); 4] = [(BLUE, "blue"), (RED, "red"), (GREEN, "green"), (MAGENTA, "magenta")];

/// What a unit measures, for the y axis's description.
pub(crate) fn quantity(unit: &str) -> &'static str {
    match unit {
        "m" => "position",
        "m/s" => "velocity",
        "m/s2" => "acceleration",
        "rad" => "angle",
        "rad/s" => "angular velocity",
        "N" => "force",
        "N.m" | "N*m" | "Nm" => "torque",
        "V" => "voltage",
        "A" => "current",
        "C" => "charge",
        "J" => "energy",
        "W" => "power",
        "Ohm" => "resistance",
        "F" => "capacitance",
        "s" => "time",
        "Hz" => "frequency",
        _ => "",
    }
}

/// The recorded columns that share a panel: one unit, peaks within
/// [`SHARE_RATIO`], at most [`MAX_LINES`]; panels in the order of their
/// first column; at most [`MAX_PANELS`].
fn panels_of(r: &RunResult, units: &[Option<String>]) -> Vec<(String, Vec<usize>)> {
    let mut panels = groups_of(r, units);
    panels.truncate(MAX_PANELS);
    panels
}

/// The groups of [`panels_of`], all of them (report.html draws each).
pub(crate) fn groups_of(r: &RunResult, units: &[Option<String>]) -> Vec<(String, Vec<usize>)> {
    let peaks: Vec<f64> = (0..r.columns.len())
        .map(|k| r.rows.iter().map(|row| row[k].abs()).filter(|v| v.is_finite()).fold(0.0f64, f64::max))
        .collect();
    let mut by_unit: Vec<(String, Vec<usize>)> = Vec::new();
    for k in 0..r.columns.len() {
        let u = units.get(k).cloned().flatten().unwrap_or_default();
        match by_unit.iter_mut().find(|(x, _)| *x == u) {
            Some((_, ks)) => ks.push(k),
            None => by_unit.push((u, vec![k])),
        }
    }
    let mut panels: Vec<(String, Vec<usize>)> = Vec::new();
    for (unit, mut ks) in by_unit {
        ks.sort_by(|&a, &b| peaks[b].total_cmp(&peaks[a]));
        let mut current: Vec<usize> = Vec::new();
        for k in ks {
            // The panel's first line is its largest.
            let fits =
                current.first().is_some_and(|&top| current.len() < MAX_LINES && peaks[k] * SHARE_RATIO >= peaks[top]);
            if !current.is_empty() && !fits {
                panels.push((unit.clone(), std::mem::take(&mut current)));
            }
            current.push(k);
        }
        if !current.is_empty() {
            panels.push((unit, current));
        }
    }
    for (_, ks) in &mut panels {
        ks.sort_unstable();
    }
    panels.sort_by_key(|(_, ks)| ks[0]);
    panels
}

/// The period of a signal that repeats, from its upward crossings of its
/// mean: the median interval, when there are at least [`LONG_PERIODS`] and
/// they are regular (spread under a third of the median); none otherwise.
pub fn long_period(times: &[f64], y: &[f64]) -> Option<f64> {
    let n = y.len();
    if n < 4 * LONG_PERIODS {
        return None;
    }
    let mean = y.iter().sum::<f64>() / n as f64;
    let scale = y.iter().map(|v| (v - mean).abs()).fold(0.0f64, f64::max);
    if !(scale > 0.0) {
        return None;
    }
    // Crossings with a little hysteresis, so that noise at the mean does not count.
    let band = 0.05 * scale;
    let mut below = y[0] - mean < -band;
    let mut ups = Vec::new();
    for k in 1..n {
        let d = y[k] - mean;
        if below && d > band {
            ups.push(times[k]);
            below = false;
        } else if d < -band {
            below = true;
        }
    }
    if ups.len() < LONG_PERIODS + 1 {
        return None;
    }
    let mut gaps: Vec<f64> = ups.windows(2).map(|w| w[1] - w[0]).collect();
    gaps.sort_by(f64::total_cmp);
    let median = gaps[gaps.len() / 2];
    let (q1, q3) = (gaps[gaps.len() / 4], gaps[3 * gaps.len() / 4]);
    (median > 0.0 && q3 - q1 < median / 3.0).then_some(median)
}

/// Recorded signals against time (signals.png), grouped: the signals of one
/// unit whose sizes compare share a panel (at most [`MAX_LINES`]), its axis
/// titled with the quantity and its ticks in the unit (`20 µJ`). `units`
/// holds each column's unit. When a signal repeats for [`LONG_PERIODS`] or
/// more periods, each panel gets a second column with its last
/// [`WINDOW_PERIODS`] periods, and `spectrum.png` is written beside it with
/// the amplitude spectra of those panels over the run's second half.
pub fn signals(path: &Path, title: &str, r: &RunResult, units: &[Option<String>]) -> Result<(), PlotError> {
    let groups = panels_of(r, units);
    let series = |k: usize| -> Vec<(f64, f64)> { r.times.iter().zip(&r.rows).map(|(t, row)| (*t, row[k])).collect() };
    let column = |k: usize| -> Vec<f64> { r.rows.iter().map(|row| row[k]).collect() };
    let periods: Vec<Option<f64>> = groups
        .iter()
        .map(|(_, ks)| ks.iter().filter_map(|&k| long_period(&r.times, &column(k))).reduce(f64::max))
        .collect();
    let long = periods.iter().any(Option::is_some);
    let panel = |(unit, ks): &(String, Vec<usize>), x_range: Option<(f64, f64)>, caption_suffix: &str| {
        let names: Vec<String> = ks
            .iter()
            .enumerate()
            .map(|(j, &k)| {
                if ks.len() > 1 {
                    format!("{} ({})", r.columns[k], COLOURS[j % COLOURS.len()].1)
                } else {
                    r.columns[k].clone()
                }
            })
            .collect();
        let q = quantity(unit);
        Panel {
            caption: format!("{}{caption_suffix}", names.join(", ")),
            x_label: "time".into(),
            x_unit: Some("s".into()),
            y_label: match (q.is_empty(), unit.is_empty()) {
                (false, _) => format!("{q} [{unit}]"),
                (true, false) => format!("[{unit}]"),
                (true, true) => String::new(),
            },
            y_unit: (!unit.is_empty()).then(|| unit.clone()),
            lines: ks
                .iter()
                .enumerate()
                .map(|(j, &k)| Line::new(r.columns[k].clone(), series(k), COLOURS[j % COLOURS.len()].0, 1))
                .collect(),
            x_range,
            ..Panel::default()
        }
    };
    let end = r.times.last().copied().unwrap_or(0.0);
    let start = r.times.first().copied().unwrap_or(0.0);
    let mut list: Vec<Panel> = Vec::new();
    for (g, period) in groups.iter().zip(&periods) {
        list.push(panel(g, None, ""));
        if long {
            let width = period.map_or(0.1 * (end - start), |t| WINDOW_PERIODS * t);
            let from = (end - width).max(start);
            let suffix = match period {
                Some(t) => format!(
                    ": the last {WINDOW_PERIODS} periods ({})",
                    TickFormat::of(&[*t]).in_unit(Some("s")).text(*t)
                ),
                None => ": the last tenth".to_string(),
            };
            list.push(panel(g, Some((from, end)), &suffix));
        }
    }
    let mut fig = Figure::new(title, if long { 2 } else { 1 }, list);
    fig.legend = false;
    if long {
        fig.panel_size = (700, 220);
    }
    figure(path, &fig)?;
    if long {
        let half: Vec<usize> = (0..r.times.len()).filter(|&i| r.times[i] >= start + 0.5 * (end - start)).collect();
        let at: Vec<f64> = half.iter().map(|&i| r.times[i]).collect();
        let mut spectra: Vec<Panel> = Vec::new();
        for ((unit, ks), period) in groups.iter().zip(&periods) {
            // Up to the tenth harmonic of the panel's period.
            let Some(period) = period else { continue };
            let lines = ks
                .iter()
                .enumerate()
                .map(|(j, &k)| {
                    let y: Vec<f64> = half.iter().map(|&i| r.rows[i][k]).collect();
                    Line::new(r.columns[k].clone(), crate::signal::spectrum(&at, &y), COLOURS[j % COLOURS.len()].0, 1)
                })
                .collect();
            spectra.push(Panel {
                caption: ks.iter().map(|&k| r.columns[k].clone()).collect::<Vec<_>>().join(", "),
                x_label: "frequency".into(),
                x_unit: Some("Hz".into()),
                y_label: if unit.is_empty() { "amplitude".into() } else { format!("amplitude [{unit}]") },
                y_unit: (!unit.is_empty()).then(|| unit.clone()),
                lines,
                x_range: Some((0.0, 10.0 / period)),
                ..Panel::default()
            });
        }
        let mut fig = Figure::new(
            format!("{title}: amplitude spectra over the run's second half, to the tenth harmonic"),
            1,
            spectra,
        );
        fig.log_y = true;
        fig.log_decades = 5.0;
        fig.legend = true;
        figure(&path.with_file_name("spectrum.png"), &fig)?;
    }
    Ok(())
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

    fn result(columns: &[&str], times: &[f64], f: impl Fn(f64) -> Vec<f64>) -> RunResult {
        RunResult {
            columns: columns.iter().map(|c| c.to_string()).collect(),
            rows: times.iter().map(|&t| f(t)).collect(),
            times: times.to_vec(),
            ..RunResult::default()
        }
    }

    #[test]
    fn signals_of_one_unit_and_size_share_a_panel() {
        let times: Vec<f64> = (0..200).map(|k| k as f64 * 1e-3).collect();
        let r = result(&["a.v", "a.x", "b.v", "c.v_small", "a.e", "a.on"], &times, |t| {
            vec![5.0 * t.sin(), 0.1 * t, 2.0 * t.cos(), 0.01 * t.sin(), 300.0 * t, 1.0]
        });
        let u = |s: &str| Some(s.to_string());
        let panels = panels_of(&r, &[u("V"), u("m"), u("V"), u("V"), u("J"), None]);
        let got: Vec<(&str, Vec<usize>)> = panels.iter().map(|(u, ks)| (u.as_str(), ks.clone())).collect();
        // a.v and b.v (5 V, 2 V) share one; the 10 mV one is 500 times smaller.
        assert_eq!(got, vec![("V", vec![0, 2]), ("m", vec![1]), ("V", vec![3]), ("J", vec![4]), ("", vec![5])]);
    }

    #[test]
    fn a_long_periodic_signal_is_told_from_a_transient() {
        // A 64 s record at 64 Hz of 6.3 Hz (the issue's), with noise at the
        // mean's crossings not counted twice: the period within a sample.
        let times: Vec<f64> = (0..64 * 64).map(|k| k as f64 / 64.0).collect();
        let y: Vec<f64> = times.iter().map(|&t| (2.0 * std::f64::consts::PI * 6.3 * t).sin() + 0.3).collect();
        let p = long_period(&times, &y).expect("periodic");
        assert!((p - 1.0 / 6.3).abs() <= 1.0 / 64.0, "{p}");
        // A decaying bump and a ramp: no period.
        let bump: Vec<f64> = times.iter().map(|&t| (-t).exp() * (3.0 * t).sin()).collect();
        assert_eq!(long_period(&times, &bump), None);
        assert_eq!(long_period(&times, &times), None);
        // 30 periods: not long.
        let short: Vec<f64> = times.iter().map(|&t| (2.0 * std::f64::consts::PI * 30.0 / 64.0 * t).sin()).collect();
        assert_eq!(long_period(&times, &short), None);
    }

    #[test]
    fn a_long_periodic_run_gets_windows_and_a_spectrum() {
        let dir = tempfile::tempdir().expect("temp dir");
        let times: Vec<f64> = (0..64 * 64).map(|k| k as f64 / 64.0).collect();
        let r = result(&["beam.v", "road.y"], &times, |t| {
            vec![
                0.25 * (2.0 * std::f64::consts::PI * 6.3 * t).sin(),
                1e-3 * (2.0 * std::f64::consts::PI * 6.3 * t).cos(),
            ]
        });
        let path = dir.path().join("signals.png");
        signals(&path, "run", &r, &[Some("V".into()), Some("m".into())]).expect("drawn");
        let spectrum = dir.path().join("spectrum.png");
        assert!(std::fs::metadata(&spectrum).expect("spectrum written").len() > 1000);
        // Two columns: the overview and the window (700 px each).
        let png = std::fs::read(&path).expect("read");
        let width = u32::from_be_bytes([png[16], png[17], png[18], png[19]]);
        assert_eq!(width, 1400);
    }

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
        for (name, draw) in [
            ("signals.png", signals as fn(&Path, &str, &RunResult, &[Option<String>]) -> Result<(), PlotError>),
            ("ledger.png", |p: &Path, t: &str, r: &RunResult, _: &[Option<String>]| ledger(p, t, r)),
        ] {
            let path = dir.path().join(name);
            draw(&path, "run", &r, &[Some("V".into()), Some("m".into())]).expect("drawn");
            assert!(std::fs::metadata(&path).expect("written").len() > 1000, "{name}");
            if std::env::var_os("DIAGNOSE_PLOTS_KEEP").is_some() {
                std::fs::copy(&path, std::env::temp_dir().join(format!("run_{name}"))).expect("copied");
            }
        }
    }
}
