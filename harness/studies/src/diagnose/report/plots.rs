//! The plots of a diagnosis: measured_vs_simulated.png ([`time_figure`])
//! and residual_spectrum.png ([`spectra_figure`]).

use crate::diagnose::Report;
use harness_results::plot::{Figure, Line, Panel, PlotError, RightAxis};
use harness_system::scenario::Scenario;
use std::ops::Range;
use std::path::Path;

/// Channels in the plots (one row of panels each).
const MAX_CHANNELS_PLOTTED: usize = 6;

/// Each channel's unit: the one its variable (`instance.variable`) declares
/// in its FMU's model description, its own or its declared type's; None
/// where it declares none.
pub fn channel_units(s: &Scenario, channels: &[String]) -> Vec<Option<String>> {
    channels
        .iter()
        .map(|c| {
            s.instances
                .iter()
                .find_map(|i| {
                    let var = c.strip_prefix(i.name.as_str())?.strip_prefix('.')?;
                    harness_results::real_unit(&i.fmu.description, var)
                })
                .filter(|u| !u.trim().is_empty())
        })
        .collect()
}

/// What the two plots draw: the record's times, the measured channels and
/// the model before and after (through the measurement layer), the fit part
/// the first `fit` samples.
pub struct Traces<'a> {
    pub title: String,
    /// Each channel's name and unit.
    pub channels: Vec<(String, Option<String>)>,
    pub at: &'a [f64],
    pub fit: usize,
    pub dominant_frequency: f64,
    pub meas: &'a [Vec<f64>],
    pub before: &'a [Vec<f64>],
    pub after: &'a [Vec<f64>],
}

impl<'a> Traces<'a> {
    pub(super) fn of(
        r: &Report,
        s: &Scenario,
        at: &'a [f64],
        meas: &'a [Vec<f64>],
        before: &'a [Vec<f64>],
        after: &'a [Vec<f64>],
    ) -> Traces<'a> {
        let name = Path::new(&r.scenario).file_name().map_or(r.scenario.clone(), |n| n.to_string_lossy().into());
        Traces {
            title: format!(
                "{name}: verdict {}; held-out nrmse {:.3} before, {:.3} after",
                r.verdict, r.error_before.held_out, r.error_after.held_out
            ),
            channels: r.channels.iter().cloned().zip(channel_units(s, &r.channels)).collect(),
            at,
            fit: r.samples_fit,
            dominant_frequency: r.conditioning.dominant_frequency,
            meas,
            before,
            after,
        }
    }
}

/// Periods of the dominant frequency in each window of the time plot.
pub const WINDOW_PERIODS: f64 = 4.0;

/// A record shorter than this many windows is drawn whole.
const WHOLE_BELOW_WINDOWS: f64 = 6.0;

/// A stretch of the record the time plot draws: its samples and its span [s].
#[derive(Debug, Clone, PartialEq)]
pub struct Window {
    pub label: &'static str,
    pub samples: Range<usize>,
    pub span: (f64, f64),
}

/// The windows of the time plot: [`WINDOW_PERIODS`] periods of the dominant
/// frequency at the start of the fit part, at the start and at the end of
/// the held-out part (one window over the held-out part when it is shorter
/// than two); the whole record when it is shorter than
/// [`WHOLE_BELOW_WINDOWS`] windows or has no usable frequency.
pub fn windows(at: &[f64], fit: usize, dominant_frequency: f64) -> Vec<Window> {
    let n = at.len();
    if n == 0 {
        return Vec::new();
    }
    let whole = vec![Window { label: "whole record", samples: 0..n, span: (at[0], at[n - 1]) }];
    let w = WINDOW_PERIODS / dominant_frequency;
    if n < 2 || fit == 0 || fit >= n || !(w.is_finite() && w > 0.0) {
        return whole;
    }
    let (t0, th, te) = (at[0], at[fit], at[n - 1]);
    if te - t0 < WHOLE_BELOW_WINDOWS * w {
        return whole;
    }
    let window = |label, a: f64, b: f64| Window {
        label,
        samples: at.partition_point(|t| *t < a)..at.partition_point(|t| *t <= b),
        span: (a, b),
    };
    let mut out = vec![window("start of the fit part", t0, t0 + w)];
    if te - th >= 2.0 * w {
        out.push(window("start of the held-out part", th, th + w));
        out.push(window("end of the held-out part", te - w, te));
    } else {
        out.push(window("held-out part", th.min(te - w), te));
    }
    out
}

/// Whether a model's line goes on an axis of its own beside the measured
/// one: when drawing them on one would leave the measured a quarter of the
/// height or less, or the model a quarter of the measured's (a 0.25 V model
/// against a 3 mV measurement).
pub fn own_axis(measured: (f64, f64), model: (f64, f64)) -> bool {
    let m = measured.1 - measured.0;
    let both = measured.1.max(model.1) - measured.0.min(model.0);
    !(both <= 4.0 * m && model.1 - model.0 >= 0.25 * m)
}

fn caption(name: &str, unit: &Option<String>) -> String {
    match unit {
        Some(u) => format!("{name} [{u}]"),
        None => name.to_string(),
    }
}

/// The time plot's figure: a row per channel (the first
/// [`MAX_CHANNELS_PLOTTED`]), a panel per [`windows`] window, the
/// measured, the model before and after; the row on one y scale, a model
/// out of scale with the measured ([`own_axis`]) on the right-hand one.
pub fn time_figure(t: &Traces) -> Figure {
    let ws = windows(t.at, t.fit, t.dominant_frequency);
    let whole = ws.len() == 1;
    let mut panels = Vec::new();
    for (c, (name, unit)) in t.channels.iter().enumerate().take(MAX_CHANNELS_PLOTTED) {
        let lines_in = |w: &Window| -> [Line; 3] {
            let pts = |y: &[f64]| -> Vec<(f64, f64)> {
                let r = w.samples.start.min(y.len())..w.samples.end.min(y.len());
                t.at[r.clone()].iter().copied().zip(y[r].iter().copied()).collect()
            };
            [
                Line::new("measured", pts(&t.meas[c]), harness_results::plot::GREY, 3),
                Line::new("model before", pts(&t.before[c]), harness_results::plot::RED, 2),
                Line::new("model after", pts(&t.after[c]), harness_results::plot::BLUE, 2),
            ]
        };
        let rows: Vec<[Line; 3]> = ws.iter().map(lines_in).collect();
        let extent = |k: usize| harness_results::plot::y_extent(rows.iter().map(|r| &r[k]), false);
        let measured = extent(0);
        let right: Vec<bool> = (1..3)
            .map(|k| match (measured, extent(k)) {
                (Some(m), Some(e)) => own_axis(m, e),
                _ => false,
            })
            .collect();
        let left_range = harness_results::plot::y_extent(
            rows.iter().flat_map(|r| r.iter().enumerate().filter(|(k, _)| *k == 0 || !right[k - 1]).map(|(_, l)| l)),
            false,
        )
        .map(harness_results::plot::padded);
        let right_range = harness_results::plot::y_extent(
            rows.iter().flat_map(|r| r.iter().enumerate().filter(|(k, _)| *k > 0 && right[k - 1]).map(|(_, l)| l)),
            false,
        )
        .map(harness_results::plot::padded);
        let right_desc = match (right[0], right[1]) {
            (true, true) => "models",
            (true, false) => "model before",
            _ => "model after",
        };
        let left_desc = match (right[0], right[1]) {
            (false, false) => "",
            (true, true) => "measured",
            (true, false) => "measured, model after",
            (false, true) => "measured, model before",
        };
        for (w, mut lines) in ws.iter().zip(rows) {
            for (k, l) in lines.iter_mut().enumerate().skip(1) {
                l.right = right[k - 1];
            }
            panels.push(Panel {
                caption: if whole { caption(name, unit) } else { format!("{}: {}", caption(name, unit), w.label) },
                x_label: "time".into(),
                x_unit: Some("s".into()),
                y_label: left_desc.into(),
                y_unit: unit.clone(),
                lines: lines.into(),
                x_range: Some(w.span),
                y_range: left_range,
                right: right_range.map(|r| RightAxis { label: right_desc.to_string(), range: Some(r) }),
                // Where the held-out part begins, inside the window.
                mark: t.at.get(t.fit).copied().filter(|m| *m > w.span.0 && *m < w.span.1),
            });
        }
    }
    let mut f = Figure::new(&t.title, ws.len(), panels);
    f.panel_size = if whole { (1400, 260) } else { (520, 260) };
    f.mark_label = Some("held out from here".into());
    f
}

/// The spectra plot's frequencies: up to 8 times the dominant frequency
/// (a sub-harmonic and seven harmonics) and at least 100 bins (a transient
/// record's few periods), at most the Nyquist frequency.
const SPECTRUM_HARMONICS: f64 = 8.0;
const SPECTRUM_BINS: f64 = 100.0;

/// The spectra plot's figure: a row per channel, the amplitude spectra of
/// the measured, the model before and after on the left, of the residuals
/// (measured - model) before and after on the right, on one logarithmic
/// scale; a dashed line at the dominant frequency.
pub fn spectra_figure(t: &Traces) -> Figure {
    let spectrum = |y: &[f64]| crate::diagnose::effects::spectrum(t.at, y);
    let residual = |m: &[f64], s: &[f64]| -> Vec<f64> { m.iter().zip(s).map(|(m, s)| m - s).collect() };
    let n = t.at.len();
    let nyquist = if n > 1 { 0.5 * (n - 1) as f64 / (t.at[n - 1] - t.at[0]) } else { f64::NAN };
    let bins = if n > 1 { SPECTRUM_BINS / (t.at[n - 1] - t.at[0]) } else { f64::NAN };
    let f_max = (SPECTRUM_HARMONICS * t.dominant_frequency).max(bins).min(nyquist);
    let x_range = (f_max.is_finite() && f_max > 0.0).then_some((0.0, f_max));
    let mut panels = Vec::new();
    for (c, (name, unit)) in t.channels.iter().enumerate().take(MAX_CHANNELS_PLOTTED) {
        let model = |label: &str, y: Vec<(f64, f64)>, colour, width| Line::new(label, y, colour, width);
        // Each line is drawn wider than the ones drawn over it. Where two
        // spectra agree, the later hides the earlier: above a few tens of Hz
        // the residuals before and after are the record's noise alike
        // (at 100 Hz 0.08 % and 0.75 % apart on z_s and z_u of the record
        // tests/test_html_report.py diagnoses), and a
        // "model before" of the same width vanished under "model after"
        // there, as if it stopped partway across.
        let signals = vec![
            model("measured", spectrum(&t.meas[c]), harness_results::plot::GREY, 5),
            model("model before", spectrum(&t.before[c]), harness_results::plot::RED, 3),
            model("model after", spectrum(&t.after[c]), harness_results::plot::BLUE, 1),
        ];
        let residuals = vec![
            model("model before", spectrum(&residual(&t.meas[c], &t.before[c])), harness_results::plot::RED, 3),
            model("model after", spectrum(&residual(&t.meas[c], &t.after[c])), harness_results::plot::BLUE, 1),
        ];
        let shown = |l: &Line| Line {
            points: l.points.iter().copied().filter(|(f, _)| x_range.is_none_or(|(_, b)| *f <= b)).collect(),
            ..l.clone()
        };
        // Down to the record's own floor (the measured and the residuals
        // carry its noise: a third of their 5th percentile), at most
        // `log_decades` below the top: the models' clean spectra fall out
        // of sight there.
        let shown: Vec<Line> = signals.iter().chain(&residuals).map(shown).collect();
        let mut noisy: Vec<f64> = [&shown[0], &shown[3], &shown[4]]
            .iter()
            .flat_map(|l| l.points.iter().map(|p| p.1))
            .filter(|y| y.is_finite() && *y > 0.0)
            .collect();
        noisy.sort_by(f64::total_cmp);
        let floor = noisy.get(noisy.len() / 20).map(|y| y / 3.0);
        let range =
            harness_results::plot::y_extent(&shown, true).map(|(lo, hi)| (floor.unwrap_or(lo).min(hi / 10.0), hi));
        for (what, lines) in
            [("amplitude spectrum", signals), ("amplitude spectrum of the residual (measured - model)", residuals)]
        {
            panels.push(Panel {
                caption: format!("{}: {what}", caption(name, unit)),
                x_label: "frequency".into(),
                x_unit: Some("Hz".into()),
                y_label: "amplitude".into(),
                y_unit: unit.clone(),
                lines,
                x_range,
                y_range: range,
                mark: Some(t.dominant_frequency).filter(|f| f.is_finite() && *f > 0.0),
                ..Panel::default()
            });
        }
    }
    let mut f = Figure::new(&t.title, 2, panels);
    f.log_y = true;
    f.log_decades = 7.0;
    f.panel_size = (700, 260);
    // Three significant digits (of the rounded value: 99.996 is 100).
    let decimals = (2.0 - (t.dominant_frequency * (1.0 + 5e-4)).log10().floor()).clamp(0.0, 12.0) as usize;
    f.mark_label = Some(format!("dominant frequency ({:.decimals$} Hz)", t.dominant_frequency));
    f
}

/// measured_vs_simulated.png: per channel, a few periods at the start of the
/// fit part and at the start and end of the held-out part (the whole record
/// when short), the measured, the model before and after ([`time_figure`]).
pub fn plot(
    path: &Path,
    r: &Report,
    s: &Scenario,
    at: &[f64],
    meas: &[Vec<f64>],
    before: &[Vec<f64>],
    after: &[Vec<f64>],
) -> Result<(), PlotError> {
    harness_results::plot::figure(path, &time_figure(&Traces::of(r, s, at, meas, before, after)))
}

/// residual_spectrum.png: per channel, the amplitude spectra of the
/// measured, the model before and after, and of the residuals
/// ([`spectra_figure`]).
pub fn plot_spectra(
    path: &Path,
    r: &Report,
    s: &Scenario,
    at: &[f64],
    meas: &[Vec<f64>],
    before: &[Vec<f64>],
    after: &[Vec<f64>],
) -> Result<(), PlotError> {
    harness_results::plot::figure(path, &spectra_figure(&Traces::of(r, s, at, meas, before, after)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize, dt: f64) -> Vec<f64> {
        (0..n).map(|k| 10.0 + k as f64 * dt).collect()
    }

    #[test]
    fn a_long_record_gets_three_windows_of_four_periods() {
        // 64 s at 200 samples/s, 6.3 Hz, the last 30 % held out.
        let at = grid(12_800, 0.005);
        let fit = 8960;
        let ws = windows(&at, fit, 6.3);
        let labels: Vec<&str> = ws.iter().map(|w| w.label).collect();
        assert_eq!(labels, ["start of the fit part", "start of the held-out part", "end of the held-out part"]);
        let w = 4.0 / 6.3;
        for win in &ws {
            assert!((win.span.1 - win.span.0 - w).abs() < 1e-12, "{win:?}");
            let inside = &at[win.samples.clone()];
            assert!(inside.iter().all(|t| *t >= win.span.0 && *t <= win.span.1), "{win:?}");
            // Every sample of the span, and none outside it.
            assert!((inside.len() as f64 - w / 0.005).abs() <= 1.0, "{} samples", inside.len());
        }
        assert_eq!(ws[0].samples.start, 0);
        assert_eq!(ws[1].samples.start, fit);
        assert_eq!(ws[2].samples.end, at.len());
    }

    #[test]
    fn a_short_held_out_part_gets_one_window_and_a_short_record_is_whole() {
        let at = grid(2000, 0.01);
        // 20 s at 1.5 Hz: windows of 2.67 s; a held-out part of 5 s is one.
        let ws = windows(&at, 1500, 1.5);
        assert_eq!(ws.len(), 2);
        assert_eq!(ws[1].label, "held-out part");
        assert_eq!(ws[1].samples, 1500..2000);
        // Held out 2 s, less than a window: the last 2.67 s, across the split.
        let ws = windows(&at, 1800, 1.5);
        assert_eq!(ws[1].samples.start, at.partition_point(|t| *t < at[1999] - 4.0 / 1.5));
        assert!(ws[1].samples.start < 1800);
        assert_eq!(ws[1].samples.end, 2000);
        // 20 s at 0.25 Hz: five periods, drawn whole; so without a frequency.
        for f in [0.25, 0.0, f64::NAN] {
            let ws = windows(&at, 1500, f);
            assert_eq!(ws, [Window { label: "whole record", samples: 0..2000, span: (10.0, at[1999]) }]);
        }
        assert!(windows(&[], 0, 1.0).is_empty());
    }

    #[test]
    fn a_model_far_out_of_scale_gets_its_own_axis() {
        assert!(own_axis((-3e-3, 3e-3), (-0.25, 0.25)));
        assert!(own_axis((-0.25, 0.25), (-3e-3, 3e-3)));
        assert!(!own_axis((-3e-3, 3e-3), (-4e-3, 3.5e-3)));
        // A flat measurement.
        assert!(own_axis((1.0, 1.0), (0.0, 2.0)));
    }

    /// 64 s at 6.3 Hz of a 3 mV measurement with a sub-harmonic, a 0.25 V
    /// model before and a close one after.
    /// The times, the measured, the model before and after.
    type Case = (Vec<f64>, Vec<Vec<f64>>, Vec<Vec<f64>>, Vec<Vec<f64>>);

    fn case(n: usize, rate: f64) -> Case {
        let at: Vec<f64> = (0..n).map(|k| k as f64 / rate).collect();
        let w = 2.0 * std::f64::consts::PI * 6.3;
        // Uniform noise of +-1e-4 from a 64-bit LCG.
        let noise = |k: usize| {
            let x = (k as u64 + 1).wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let x = (x ^ (x >> 29)).wrapping_mul(0xbf58476d1ce4e5b9);
            ((x >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2e-4
        };
        let meas = vec![
            at.iter().enumerate().map(|(k, t)| 3e-3 * (w * t).sin() + 4e-4 * (0.5 * w * t).sin() + noise(k)).collect(),
            at.iter().enumerate().map(|(k, t)| 120.0 * (w * t + 0.3).cos() + 1e3 * noise(k)).collect(),
        ];
        let before = vec![
            at.iter().map(|t| 0.25 * (w * t - 0.4).sin()).collect(),
            at.iter().map(|t| 100.0 * (w * t).cos()).collect(),
        ];
        let after = vec![
            at.iter().map(|t| 2.9e-3 * (w * t + 0.02).sin()).collect(),
            at.iter().map(|t| 119.0 * (w * t + 0.31).cos()).collect(),
        ];
        (at, meas, before, after)
    }

    fn traces<'a>(at: &'a [f64], meas: &'a [Vec<f64>], before: &'a [Vec<f64>], after: &'a [Vec<f64>]) -> Traces<'a> {
        Traces {
            title: "harvester.toml: verdict parameter; held-out nrmse 41.2 before, 0.071 after".into(),
            channels: vec![("harvester.v_out".into(), Some("V".into())), ("shaker.a".into(), Some("m/s2".into()))],
            at,
            fit: at.len() * 7 / 10,
            dominant_frequency: 6.3,
            meas,
            before,
            after,
        }
    }

    #[test]
    fn the_time_plot_puts_an_out_of_scale_model_on_its_own_axis() {
        let (at, meas, before, after) = case(12_800, 200.0);
        let f = time_figure(&traces(&at, &meas, &before, &after));
        assert_eq!((f.columns, f.panels.len()), (3, 6));
        let p = &f.panels[0];
        assert_eq!(p.caption, "harvester.v_out [V]: start of the fit part");
        assert_eq!(p.y_label, "measured, model after");
        assert_eq!(p.y_unit.as_deref(), Some("V"));
        assert_eq!(f.panels[3].y_label, "");
        let right: Vec<bool> = p.lines.iter().map(|l| l.right).collect();
        assert_eq!(right, [false, true, false]);
        assert_eq!(p.right.as_ref().map(|r| r.label.as_str()), Some("model before"));
        let (lo, hi) = p.y_range.expect("shared range");
        assert!(lo > -5e-3 && hi < 5e-3, "{lo}..{hi}");
        // The row shares its scale; the second channel needs no second axis.
        assert!(f.panels[..3].iter().all(|q| q.y_range == p.y_range));
        assert!(f.panels[3].lines.iter().all(|l| !l.right) && f.panels[3].right.is_none());
        assert_eq!(f.panels[3].caption, "shaker.a [m/s2]: start of the fit part");
        // The held-out part begins at a window's edge: no mark.
        assert!(f.panels.iter().all(|p| p.mark.is_none()));
        // 3 s, 19 periods: drawn whole, the held-out part marked.
        let (at, meas, before, after) = case(300, 100.0);
        let f = time_figure(&traces(&at, &meas, &before, &after));
        assert_eq!((f.columns, f.panels.len()), (1, 2));
        assert_eq!(f.panels[0].caption, "harvester.v_out [V]");
        assert_eq!(f.panels[0].x_range, Some((0.0, 2.99)));
        assert_eq!(f.panels[1].mark, Some(at[210]));
    }

    #[test]
    fn the_spectra_reach_eight_harmonics_and_the_record_s_noise() {
        let (at, meas, before, after) = case(12_800, 200.0);
        let f = spectra_figure(&traces(&at, &meas, &before, &after));
        assert_eq!((f.columns, f.panels.len()), (2, 4));
        assert_eq!(f.mark_label.as_deref(), Some("dominant frequency (6.30 Hz)"));
        let mut t = traces(&at, &meas, &before, &after);
        t.dominant_frequency = 99.996;
        assert_eq!(spectra_figure(&t).mark_label.as_deref(), Some("dominant frequency (100 Hz)"));
        let p = &f.panels[0];
        assert_eq!(p.caption, "harvester.v_out [V]: amplitude spectrum");
        assert_eq!(p.x_range, Some((0.0, 8.0 * 6.3)));
        assert_eq!(p.mark, Some(6.3));
        // The floor is the noise's (about 1e-6 V a bin), not the clean
        // models' rounding; the top the model before's 0.25 V.
        let (lo, hi) = p.y_range.expect("shared range");
        assert!(lo > 1e-8 && lo < 1e-6, "{lo}");
        assert!((hi / 0.25 - 1.0).abs() < 0.1, "{hi}");
        assert_eq!(f.panels[1].y_range, p.y_range);
        // 3 s at 100 samples/s: 8 x 6.3 Hz is past the Nyquist frequency.
        let (at, meas, before, after) = case(300, 100.0);
        let mut t = traces(&at, &meas, &before, &after);
        let top = |t: &Traces| spectra_figure(t).panels[0].x_range.expect("range").1;
        assert!((top(&t) - 50.0).abs() < 1e-9, "{}", top(&t));
        // A transient's low dominant frequency: at least 100 bins (33 Hz).
        t.dominant_frequency = 0.667;
        assert!((top(&t) - 100.0 / 2.99).abs() < 1e-9, "{}", top(&t));
    }

    #[test]
    fn the_plots_write_pngs() {
        let dir = tempfile::tempdir().expect("temp dir");
        for (n, rate) in [(12_800, 200.0), (300, 100.0)] {
            let (at, meas, before, after) = case(n, rate);
            let t = traces(&at, &meas, &before, &after);
            for (name, f) in [("time.png", time_figure(&t)), ("spectra.png", spectra_figure(&t))] {
                let path = dir.path().join(format!("{n}_{name}"));
                harness_results::plot::figure(&path, &f).expect("drawn");
                let len = std::fs::metadata(&path).expect("written").len();
                assert!(len > 10_000, "{}: {len} bytes", path.display());
                if std::env::var_os("DIAGNOSE_PLOTS_KEEP").is_some() {
                    std::fs::copy(&path, std::env::temp_dir().join(format!("diagnose_{n}_{name}"))).expect("copied");
                }
            }
        }
    }
}
