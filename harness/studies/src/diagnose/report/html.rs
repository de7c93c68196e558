//! The diagnosis's report.html: the verdict, the errors before and after,
//! the selected explanation, the candidates, and the plots of
//! measured_vs_simulated.png and residual_spectrum.png made zoomable: the
//! whole record per channel, its before/after windows, the spectra of the
//! signals and of the residuals.

use super::plots::{spectra_figure, time_figure, Traces};
use crate::diagnose::{Report, Verdict};
use harness_results::html::{self, Axis, Block, Cell, Page, Plot, Section, Series, Table, TableColumn};
use harness_results::plot::{Figure, Panel};
use harness_system::scenario::Scenario;

fn hex(c: plotters::style::RGBColor) -> String {
    format!("#{:02x}{:02x}{:02x}", c.0, c.1, c.2)
}

/// A panel of the PNG figures as a zoomable plot: its lines within its x
/// range, on its axes.
fn plot_of(p: &Panel, f: &Figure) -> Plot {
    let unit = p.y_unit.clone().unwrap_or_default();
    let inside = |x: f64| p.x_range.is_none_or(|(a, b)| x >= a && x <= b);
    let traces = p
        .lines
        .iter()
        .map(|l| {
            let pts: Vec<(f64, f64)> = l.points.iter().copied().filter(|q| inside(q.0)).collect();
            let mut s = Series::line(&l.label, &unit, &hex(l.colour), pts.iter().map(|q| q.1).collect());
            s.right = l.right;
            // The PNG's pixels in CSS pixels, 1.5 for 1: a line drawn wider
            // than those over it stays so (spectra_figure).
            s.width = 0.75 + 0.75 * f64::from(l.width);
            (pts.iter().map(|q| q.0).collect(), s)
        })
        .collect();
    let mut y = Axis::new(if p.y_label.is_empty() { "value" } else { &p.y_label }, &unit);
    y.log = f.log_y;
    let mut plot = Plot::overlay(&p.caption, Axis::new(&p.x_label, p.x_unit.clone().unwrap_or_default()), y, traces);
    if let Some(r) = &p.right {
        let mut a = Axis::new(&r.label, &unit);
        a.log = f.log_y;
        plot.y2 = Some(a);
    }
    plot.mark = p.mark.map(|m| (m, f.mark_label.clone().unwrap_or_default()));
    plot
}

fn tone(v: Verdict) -> &'static str {
    match v {
        Verdict::None => "good",
        Verdict::Parameter | Verdict::Effect => "warn",
        Verdict::Unexplained => "bad",
    }
}

fn verdict_text(r: &Report) -> String {
    let what = match r.verdict {
        Verdict::None => "the declared model explains the record within its noise floor".to_string(),
        Verdict::Parameter => "re-identified uncertain parameters explain the record".to_string(),
        Verdict::Effect => {
            let sel: Vec<String> = r.selected.iter().map(|s| format!("{} on {}", s.effect, s.instance)).collect();
            format!("an effect of the vocabulary explains the record: {}", sel.join(" + "))
        }
        Verdict::Unexplained => "nothing in the vocabulary explains the record; no fix is proposed".to_string(),
    };
    format!(
        "Verdict: {} — {what}. Held-out nrmse {:.4} before, {:.4} after (noise floor {:.4}); the best model, {}, explains {:.1} % of the misfit above the floor.",
        r.verdict,
        r.error_before.held_out,
        r.error_after.held_out,
        r.noise_floor_held_out,
        r.best.model,
        100.0 * r.best.explained_share
    )
}

fn errors_table(r: &Report) -> Table {
    let rows = r
        .channels
        .iter()
        .map(|c| {
            let g = |m: &std::collections::BTreeMap<String, f64>| Cell::opt(m.get(c).copied());
            vec![
                Cell::text(c),
                g(&r.error_before.per_channel),
                g(&r.error_after.per_channel),
                g(&r.error_before.per_channel_held_out),
                g(&r.error_after.per_channel_held_out),
                g(&r.noise_sigma),
            ]
        })
        .chain(std::iter::once(vec![
            Cell::text("mean over channels"),
            Cell::num(r.error_before.total),
            Cell::num(r.error_after.total),
            Cell::num(r.error_before.held_out),
            Cell::num(r.error_after.held_out),
            Cell::Empty,
        ]))
        .collect();
    Table {
        caption: format!(
            "nrmse of each channel, on the fit part ({} samples) and the held-out part ({} samples); the noise floor (a perfect model's nrmse) is {:.4} on the fit part and {:.4} held out.",
            r.samples_fit, r.samples_held_out, r.noise_floor, r.noise_floor_held_out
        ),
        columns: vec![
            TableColumn::new("channel", ""),
            TableColumn::new("fit, before", ""),
            TableColumn::new("fit, after", ""),
            TableColumn::new("held out, before", ""),
            TableColumn::new("held out, after", ""),
            TableColumn::new("noise sigma", ""),
        ],
        rows,
        ..Table::default()
    }
}

fn selected_table(r: &Report) -> Option<Table> {
    let rows: Vec<Vec<Cell>> = r
        .selected
        .iter()
        .flat_map(|s| {
            s.parameters.iter().map(move |(k, v)| {
                vec![
                    Cell::text(&s.effect),
                    Cell::text(&s.instance),
                    Cell::text(k),
                    Cell::num(*v),
                    Cell::opt(s.uncertainty.get(k).copied().flatten()),
                ]
            })
        })
        .collect();
    (!rows.is_empty()).then(|| Table {
        caption: "The selected explanation's parameters, with the standard uncertainty of each (Gauss-Newton at the selected values).".into(),
        columns: ["effect", "instance", "parameter", "value", "uncertainty"].iter().map(|c| TableColumn::new(*c, "")).collect(),
        rows,
        ..Table::default()
    })
}

fn candidates_table(r: &Report) -> Table {
    let chosen = |e: &str, i: &str| r.selected.iter().any(|s| s.effect == e && s.instance == i);
    let mut marked = Vec::new();
    let rows = r
        .candidates
        .iter()
        .enumerate()
        .map(|(k, c)| {
            if chosen(&c.effect, &c.instance) {
                marked.push(k);
            }
            let params: Vec<String> = c.parameters.iter().map(|(k, v)| format!("{k} = {v:.4e}")).collect();
            vec![
                Cell::text(&c.effect),
                Cell::text(&c.instance),
                Cell::text(c.on_top_of.clone().unwrap_or_default()),
                Cell::text(params.join(", ")),
                Cell::num(c.k as f64),
                Cell::num(c.error_after),
                Cell::num(c.held_out_after),
                Cell::num(c.aic),
                Cell::text(&c.evidence),
                Cell::num(c.evidence_score),
                Cell::num(c.simulations as f64),
                Cell::num(c.seconds),
            ]
        })
        .collect();
    Table {
        caption: "Every candidate effect fitted, best AIC first: its parameters, the nrmse it leaves on the fit and held-out parts, and what the record's evidence said of it.".into(),
        columns: vec![
            TableColumn::new("effect", ""),
            TableColumn::new("instance", ""),
            TableColumn::new("on top of", ""),
            TableColumn::new("parameters", ""),
            TableColumn::new("k", ""),
            TableColumn::new("fit nrmse", ""),
            TableColumn::new("held-out nrmse", ""),
            TableColumn::new("AIC", ""),
            TableColumn::new("evidence", ""),
            TableColumn::new("evidence score", ""),
            TableColumn::new("simulations", ""),
            TableColumn::new("fit time", "s"),
        ],
        rows,
        sortable: true,
        marked,
        marked_label: "selected".into(),
    }
}

/// The page; `at`, `meas`, `before` and `after` as the PNG plots take them.
pub fn page(r: &Report, s: &Scenario, at: &[f64], meas: &[Vec<f64>], before: &[Vec<f64>], after: &[Vec<f64>]) -> Page {
    let t = Traces::of(r, s, at, meas, before, after);
    let mut sections = Vec::new();
    let mut v = Section::new("Verdict");
    v.push(Block::Callout { text: verdict_text(r), tone: tone(r.verdict).into() });
    v.push(Block::Table(errors_table(r)));
    if let Some(sel) = selected_table(r) {
        v.push(Block::Table(sel));
    }
    for n in r.notes.iter().chain(&r.ambiguous) {
        v.push(Block::Text { text: n.clone() });
    }
    sections.push(v);

    // The whole record per channel, zoomable; then the windows.
    let mut whole = Section::new("Measured and simulated, the whole record");
    whole.push(Block::Text {
        text: "The measured record (grey), the declared model before (red) and the best model after (blue), through the measurement layer. Drag to zoom in time (every plot follows), double-click to zoom out.".into(),
    });
    for (c, (name, unit)) in t.channels.iter().enumerate() {
        let unit = unit.clone().unwrap_or_default();
        let series = vec![
            {
                let mut m = Series::line("measured", &unit, html::GREY, meas[c].clone());
                m.width = 2.5;
                m
            },
            Series::line("model before", &unit, html::RED, before[c].clone()),
            Series::line("model after", &unit, html::BLUE, after[c].clone()),
        ];
        let mut p = Plot::lines(name, Axis::new("time", "s"), Axis::new(name, &unit), at, series);
        p.group = "time".into();
        p.mark = at.get(r.samples_fit).map(|m| (*m, "held out from here".to_string()));
        whole.push(Block::Plot(p));
    }
    sections.push(whole);

    let time = time_figure(&t);
    if time.columns > 1 {
        let mut w = Section::new("Before and after, in windows");
        w.push(Block::Text {
            text: format!(
                "{} periods of the dominant frequency ({:.4} Hz) at the start of the fit part and of the held-out part, and at its end; a model far out of the measured's scale is on the right-hand axis.",
                super::WINDOW_PERIODS,
                r.conditioning.dominant_frequency
            ),
        });
        for row in time.panels.chunks(time.columns) {
            w.push(Block::Grid { plots: row.iter().map(|p| plot_of(p, &time)).collect() });
        }
        sections.push(w);
    }

    let spectra = spectra_figure(&t);
    let mut sp = Section::new("Spectra");
    sp.push(Block::Text {
        text: "Amplitude spectra of the measured, the model before and after (left), and of the residual measured - model (right), on logarithmic axes; the dashed line is the dominant frequency.".into(),
    });
    for row in spectra.panels.chunks(spectra.columns) {
        w_grid(&mut sp, row, &spectra);
    }
    sections.push(sp);

    let mut cands = Section::new("Candidates");
    if r.candidates.is_empty() {
        cands.push(Block::Text { text: "No candidate effect was fitted.".into() });
    } else {
        cands.push(Block::Table(candidates_table(r)));
    }
    sections.push(cands);

    let mut facts = vec![
        ("scenario".to_string(), r.scenario.clone()),
        ("record".to_string(), r.record.clone()),
        ("channels".to_string(), r.channels.join(", ")),
        ("dominant frequency".to_string(), format!("{:.4} Hz", r.conditioning.dominant_frequency)),
        ("skipped start-up".to_string(), format!("{:.4} s ({})", r.conditioning.skip, r.conditioning.skip_source)),
        ("calibrated scenario".to_string(), r.calibrated_scenario.clone()),
    ];
    if !r.driving.is_empty() {
        facts.insert(
            3,
            ("driving".to_string(), r.driving.iter().map(|(k, v)| format!("{k} → {v}")).collect::<Vec<_>>().join(", ")),
        );
    }
    let name = std::path::Path::new(&r.scenario).file_name().map_or(r.scenario.clone(), |n| n.to_string_lossy().into());
    Page { title: format!("{name}: diagnosis"), subtitle: format!("The measured-data loop on {}: replay, calibration, candidate effects and the verdict (docs/measured_data.md).", r.record), facts, sections }
}

fn w_grid(sec: &mut Section, row: &[Panel], f: &Figure) {
    sec.push(Block::Grid { plots: row.iter().map(|p| plot_of(p, f)).collect() });
}
