//! report.html: one self-contained page per `run`, `compare`, `sweep` and
//! `diagnose`, that works offline. The page is a small typed model
//! ([`Page`]: sections of text, tables and plots) written once as JSON into
//! the page, drawn by the page's own script (page.js) with uPlot, whose
//! minified JavaScript, CSS and MIT licence are inlined (build.rs finds the
//! version pinned in report/package.json). No file or address outside the
//! page is loaded.
//!
//! Long series are thinned for the browser ([`Plot::lines`]): the samples
//! are cut into buckets of consecutive samples, shared by every series of
//! the plot, and each bucket kept as its lowest and highest value per
//! series, so a signal of many periods per pixel is drawn as its band; the
//! plot says so beneath it.

mod run;
pub use run::{compare_page, run_page, RunReport};

use serde::Serialize;
use std::path::Path;

/// The most x values of one plot: 2 per bucket of the envelope. A screen
/// is 2000 pixels wide; the rest is for zooming in (ten times, about).
pub const MAX_POINTS: usize = 20_000;

/// Significant digits of the plotted values (the files beside the page
/// keep every digit).
const Y_DIGITS: usize = 6;
const X_DIGITS: usize = 10;

/// Colours of the series, in order (the PNG plots' blue, red, green,
/// magenta, then more).
pub const PALETTE: [&str; 8] = ["#1f77b4", "#d62728", "#2ca02c", "#c83cc8", "#ff7f0e", "#17becf", "#8c564b", "#7f7f7f"];
/// The measured record's grey, the model before red and after blue (the
/// diagnosis's PNG colours).
pub const GREY: &str = "#808080";
pub const RED: &str = "#d62728";
pub const BLUE: &str = "#1f77b4";

/// A page: its title, a line under it, facts as `name: value`, the sections.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Page {
    pub title: String,
    pub subtitle: String,
    pub facts: Vec<(String, String)>,
    pub sections: Vec<Section>,
}

#[derive(Debug, Clone, Serialize, Default)]
pub struct Section {
    pub title: String,
    pub blocks: Vec<Block>,
}

impl Section {
    pub fn new(title: impl Into<String>) -> Section {
        Section { title: title.into(), blocks: Vec::new() }
    }

    pub fn push(&mut self, b: Block) -> &mut Section {
        self.blocks.push(b);
        self
    }
}

#[derive(Debug, Clone, Serialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Block {
    /// A paragraph of plain text.
    Text {
        text: String,
    },
    /// A text set off: `tone` good, bad, warn or plain.
    Callout {
        text: String,
        tone: String,
    },
    Table(Table),
    Plot(Plot),
    /// Plots side by side, two to a row on a wide screen.
    Grid {
        plots: Vec<Plot>,
    },
}

/// A table; a click on a header sorts by that column when `sortable`.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Table {
    pub caption: String,
    pub columns: Vec<TableColumn>,
    pub rows: Vec<Vec<Cell>>,
    pub sortable: bool,
    /// Rows to highlight (indices into rows), e.g. the Pareto front.
    pub marked: Vec<usize>,
    /// What a marked row is, for the legend under the table.
    pub marked_label: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct TableColumn {
    pub name: String,
    pub unit: String,
}

impl TableColumn {
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> TableColumn {
        TableColumn { name: name.into(), unit: unit.into() }
    }
}

/// A cell: a number is written with its shortest text, shown with four
/// significant digits and its whole value in its tooltip; a text as it is.
/// A tone colours the cell (a figure's class, a status).
#[derive(Debug, Clone, Serialize, PartialEq)]
#[serde(untagged)]
pub enum Cell {
    Num(f64),
    Text(String),
    Toned { text: String, tone: String },
    Empty,
}

impl Cell {
    pub fn num(x: f64) -> Cell {
        Cell::Num(x)
    }
    pub fn text(t: impl Into<String>) -> Cell {
        Cell::Text(t.into())
    }
    pub fn opt(x: Option<f64>) -> Cell {
        x.map_or(Cell::Empty, Cell::Num)
    }
}

/// An axis: its title, its unit (shown in the title, with engineering
/// prefixes on the ticks), logarithmic or not.
#[derive(Debug, Clone, Serialize, Default)]
pub struct Axis {
    pub label: String,
    pub unit: String,
    pub log: bool,
}

impl Axis {
    pub fn new(label: impl Into<String>, unit: impl Into<String>) -> Axis {
        Axis { label: label.into(), unit: unit.into(), log: false }
    }
}

/// A series of a plot: its values at the plot's x (None: no value there).
#[derive(Debug, Clone, Serialize)]
pub struct Series {
    pub name: String,
    pub unit: String,
    pub colour: String,
    /// Points only (a scatter), not joined.
    pub points: bool,
    /// Line width in CSS pixels.
    pub width: f64,
    /// On the right-hand axis.
    pub right: bool,
    pub values: Vec<Option<f64>>,
}

impl Series {
    pub fn line(name: impl Into<String>, unit: impl Into<String>, colour: &str, values: Vec<f64>) -> Series {
        Series {
            name: name.into(),
            unit: unit.into(),
            colour: colour.into(),
            points: false,
            width: 1.5,
            right: false,
            values: values.into_iter().map(Some).collect(),
        }
    }
}

/// A plot: x values shared by its series, ascending (uPlot's data model).
#[derive(Debug, Clone, Serialize, Default)]
pub struct Plot {
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    /// The right-hand axis, for series with `right`.
    pub y2: Option<Axis>,
    pub xs: Vec<f64>,
    pub series: Vec<Series>,
    /// Said under the plot (how it was thinned).
    pub note: String,
    /// A vertical line at this x, and what it marks.
    pub mark: Option<(f64, String)>,
    /// Plots of one group zoom together in x (time plots of one run).
    pub group: String,
    /// Height in CSS pixels.
    pub height: u32,
}

/// Rounds to `digits` significant digits (the shortest text of the result
/// is short); non-finite values are none.
fn round(x: f64, digits: usize) -> Option<f64> {
    if !x.is_finite() {
        return None;
    }
    if x == 0.0 {
        return Some(0.0);
    }
    format!("{:.*e}", digits - 1, x).parse().ok()
}

impl Plot {
    /// Lines over shared x, thinned to [`MAX_POINTS`] x values by the
    /// min/max envelope of buckets of consecutive samples (the same buckets
    /// for every series), and the note saying so.
    pub fn lines(title: impl Into<String>, x: Axis, y: Axis, xs: &[f64], series: Vec<Series>) -> Plot {
        let n = xs.len();
        let bucket = n.div_ceil(MAX_POINTS / 2).max(1);
        let (xs_out, series, note) = if bucket <= 2 {
            let xs = xs.iter().map(|&v| round(v, X_DIGITS).unwrap_or(f64::NAN)).collect();
            let series = series
                .into_iter()
                .map(|s| Series { values: s.values.iter().map(|v| v.and_then(|v| round(v, Y_DIGITS))).collect(), ..s })
                .collect();
            (xs, series, String::new())
        } else {
            let chunks: Vec<std::ops::Range<usize>> = (0..n).step_by(bucket).map(|a| a..(a + bucket).min(n)).collect();
            let mut xo = Vec::with_capacity(2 * chunks.len());
            for c in &chunks {
                xo.push(round(xs[c.start], X_DIGITS).unwrap_or(f64::NAN));
                xo.push(round(xs[c.end - 1], X_DIGITS).unwrap_or(f64::NAN));
            }
            let series = series
                .into_iter()
                .map(|s| {
                    let mut v = Vec::with_capacity(xo.len());
                    for c in &chunks {
                        let inside = c.clone().filter_map(|k| s.values.get(k).copied().flatten().map(|y| (k, y)));
                        let inside: Vec<(usize, f64)> = inside.filter(|(_, y)| y.is_finite()).collect();
                        let lo = inside.iter().min_by(|a, b| a.1.total_cmp(&b.1)).copied();
                        let hi = inside.iter().max_by(|a, b| a.1.total_cmp(&b.1)).copied();
                        match (lo, hi) {
                            (Some(lo), Some(hi)) => {
                                let (first, second) = if lo.0 <= hi.0 { (lo.1, hi.1) } else { (hi.1, lo.1) };
                                v.push(round(first, Y_DIGITS));
                                v.push(round(second, Y_DIGITS));
                            }
                            _ => v.extend([None, None]),
                        }
                    }
                    Series { values: v, ..s }
                })
                .collect();
            let note = format!(
                "Thinned for the browser: {n} samples drawn as the lowest and highest value of each of {} buckets of {bucket} samples; the result files hold every sample.",
                chunks.len()
            );
            (xo, series, note)
        };
        Plot { title: title.into(), x, y, xs: xs_out, series, note, height: 260, ..Plot::default() }
    }

    /// Series of their own x each (runs of different steps overlaid): each
    /// thinned as [`Plot::lines`] on its own, then set on the union of
    /// their x, a series none where it has no sample (the line is drawn
    /// across).
    pub fn overlay(title: impl Into<String>, x: Axis, y: Axis, traces: Vec<(Vec<f64>, Series)>) -> Plot {
        let thinned: Vec<Plot> =
            traces.into_iter().map(|(xs, s)| Plot::lines("", x.clone(), y.clone(), &xs, vec![s])).collect();
        let mut all: Vec<f64> = thinned.iter().flat_map(|p| p.xs.iter().copied()).filter(|v| v.is_finite()).collect();
        all.sort_by(f64::total_cmp);
        all.dedup();
        let mut series = Vec::new();
        let mut notes = Vec::new();
        for p in thinned {
            let s = p.series.into_iter().next().expect("one series each");
            let mut values = vec![None; all.len()];
            for (x, v) in p.xs.iter().zip(&s.values) {
                if let Ok(k) = all.binary_search_by(|a| a.total_cmp(x)) {
                    // Two samples at one x (a bucket's ends): the later wins.
                    values[k] = *v;
                }
            }
            if !p.note.is_empty() {
                notes.push(format!("{}: {}", s.name, p.note));
            }
            series.push(Series { values, ..s });
        }
        Plot { title: title.into(), x, y, xs: all, series, note: notes.join(" "), height: 260, ..Plot::default() }
    }

    /// A scatter of (x, y) points per series: an x value per point, in
    /// order (points of one x, as a grid sweep's, stay apart), each series
    /// a value at its own points only (a joined series is drawn across).
    pub fn scatter(title: impl Into<String>, x: Axis, y: Axis, sets: Vec<(Series, Vec<(f64, f64)>)>) -> Plot {
        let mut all: Vec<(f64, usize, f64)> = sets
            .iter()
            .enumerate()
            .flat_map(|(k, (_, p))| p.iter().map(move |&(x, y)| (x, k, y)))
            .filter(|p| p.0.is_finite())
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0));
        let xs = all.iter().map(|p| p.0).collect();
        let series = sets
            .into_iter()
            .enumerate()
            .map(|(k, (s, _))| {
                let values =
                    all.iter().map(|&(_, j, y)| if j == k && y.is_finite() { Some(y) } else { None }).collect();
                Series { values, ..s }
            })
            .collect();
        Plot { title: title.into(), x, y, xs, series, height: 360, ..Plot::default() }
    }
}

/// The page's text: the model as JSON inside it, the script and styles
/// inlined. `<` in the JSON is written `\u003c`, so no text in it can end
/// the script element.
pub fn render(page: &Page) -> String {
    let json = serde_json::to_string(page).expect("the model serializes").replace('<', "\\u003c");
    let esc = |t: &str| t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
    let licence = include_str!(env!("UPLOT_LICENSE")).replace("*/", "* /");
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <meta name=\"generator\" content=\"harness {version}, uPlot {uplot}\">\n\
         <title>{title}</title>\n<style>\n{uplot_css}\n</style>\n<style>\n{page_css}\n</style>\n</head>\n\
         <body data-status=\"loading\">\n<main id=\"page\"><noscript>This report draws its plots with JavaScript.</noscript></main>\n\
         <script type=\"application/json\" id=\"model\">{json}</script>\n\
         <script>\n/* uPlot {uplot}, inlined from the npm package uplot (harness/results/report/package.json).\n{licence}*/\n{uplot_js}\n</script>\n\
         <script>\n{page_js}\n</script>\n</body>\n</html>\n",
        version = env!("CARGO_PKG_VERSION"),
        uplot = env!("UPLOT_VERSION"),
        title = esc(&page.title),
        uplot_css = include_str!(env!("UPLOT_CSS")),
        page_css = include_str!("page.css"),
        uplot_js = include_str!(env!("UPLOT_JS")),
        page_js = include_str!("page.js"),
    )
}

/// Writes the page to `path`; the error names the file.
pub fn write(path: &Path, page: &Page) -> std::io::Result<()> {
    std::fs::write(path, render(page))
        .map_err(|e| std::io::Error::new(e.kind(), format!("writing {}: {e}", path.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_long_series_is_its_envelope_and_keeps_its_extremes() {
        // 10^6 samples of a 50 Hz sine over 10 s plus a spike: every bucket
        // holds many periods, so the envelope is the band +-1, and the
        // spike survives.
        let n = 1_000_000;
        let xs: Vec<f64> = (0..n).map(|k| k as f64 * 1e-5).collect();
        let mut y: Vec<f64> = xs.iter().map(|t| (2.0 * std::f64::consts::PI * 50.0 * t).sin()).collect();
        y[123_457] = 7.5;
        let p = Plot::lines("", Axis::default(), Axis::default(), &xs, vec![Series::line("s", "V", BLUE, y)]);
        assert!(p.xs.len() <= MAX_POINTS, "{}", p.xs.len());
        assert_eq!(p.xs.len(), p.series[0].values.len());
        let v: Vec<f64> = p.series[0].values.iter().map(|v| v.unwrap()).collect();
        assert_eq!(v.iter().copied().fold(f64::MIN, f64::max), 7.5);
        assert!((v.iter().copied().fold(f64::MAX, f64::min) + 1.0).abs() < 1e-3);
        assert!(p.xs.windows(2).all(|w| w[0] <= w[1]));
        assert!(p.note.contains("1000000 samples"), "{}", p.note);
        // A short one is kept whole, without a note.
        let q = Plot::lines(
            "",
            Axis::default(),
            Axis::default(),
            &[0.0, 1.0],
            vec![Series::line("s", "", BLUE, vec![1.0, 2.0])],
        );
        assert_eq!(q.xs, [0.0, 1.0]);
        assert!(q.note.is_empty());
    }

    #[test]
    fn the_page_is_self_contained_and_no_text_ends_its_script() {
        let mut s = Section::new("a </script><script>alert(1)</script> section");
        s.push(Block::Text { text: "x < y & z".into() });
        let page = Page { title: "t <b>".into(), sections: vec![s], ..Page::default() };
        let html = render(&page);
        assert_eq!(html.matches("</script>").count(), 3, "the model's text cannot close a script");
        assert!(html.contains("<title>t &lt;b&gt;</title>"));
        assert!(!html.contains(" src=") && !html.contains("<link"), "nothing is loaded from outside");
        assert!(html.contains("Permission is hereby granted"), "uPlot's licence is inlined");
        // The model reads back.
        let at = html.find("id=\"model\">").unwrap() + "id=\"model\">".len();
        let end = at + html[at..].find("</script>").unwrap();
        let v: serde_json::Value = serde_json::from_str(&html[at..end]).unwrap();
        assert_eq!(v["sections"][0]["title"], "a </script><script>alert(1)</script> section");
    }

    #[test]
    fn overlaid_runs_keep_their_own_samples() {
        let a = (vec![0.0, 1.0, 2.0], Series::line("a", "m", BLUE, vec![1.0, 2.0, 3.0]));
        let b = (vec![0.0, 0.5, 2.0], Series::line("b", "m", RED, vec![5.0, 6.0, 7.0]));
        let p = Plot::overlay("", Axis::default(), Axis::default(), vec![a, b]);
        assert_eq!(p.xs, [0.0, 0.5, 1.0, 2.0]);
        assert_eq!(p.series[0].values, [Some(1.0), None, Some(2.0), Some(3.0)]);
        assert_eq!(p.series[1].values, [Some(5.0), Some(6.0), None, Some(7.0)]);
    }

    #[test]
    fn a_scatter_keeps_points_of_one_x_apart() {
        let mut a = Series::line("a", "", BLUE, Vec::new());
        a.points = true;
        let b = Series::line("front", "", RED, Vec::new());
        let p = Plot::scatter(
            "",
            Axis::default(),
            Axis::default(),
            vec![(a, vec![(1.0, 2.0), (0.0, 1.0), (1.0, 3.0)]), (b, vec![(1.0, 3.0)])],
        );
        assert_eq!(p.xs, [0.0, 1.0, 1.0, 1.0]);
        assert_eq!(p.series[0].values, [Some(1.0), Some(2.0), Some(3.0), None]);
        assert_eq!(p.series[1].values, [None, None, None, Some(3.0)]);
    }
}
