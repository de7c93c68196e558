//! PNG plots of a run (plotters, bitmap backend, text through ab_glyph with a
//! system TrueType font), and the figure of panels every plot here is drawn
//! with: a grid of panels, one legend for the figure, tick labels with
//! engineering prefixes ([`TickFormat`]). By topic: [`ticks`] (the ticks
//! and their labels), `axes` (a panel's axes and layout), `figure` (the
//! figure of panels), `run` (a run's signals and ledger), `error` (why a
//! plot was not drawn).

mod axes;
mod error;
mod figure;
mod run;
pub mod ticks;

pub use axes::{padded, y_extent, Ticked};
pub use error::{FontError, PlotError};
pub use figure::{draw_legend_strip, figure, LegendEntry};
pub(crate) use run::{groups_of, quantity};
pub use run::{ledger, signals};
pub use ticks::{linear_ticks, log_tick_text, log_ticks, TickFormat};

use plotters::prelude::*;

/// Fonts tried, in order; `make setup` installs fonts-dejavu-core.
pub const FONTS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// The legend every chart here draws: the series' labels in a framed,
/// half-transparent white box.
pub fn draw_legend<'a, DB, CT>(chart: &mut ChartContext<'a, DB, CT>, font_size: u32) -> Result<(), PlotError>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", font_size))
        .draw()?;
    Ok(())
}

/// Registers the first of [`FONTS`] found as `sans-serif`, once per process
/// (the outcome is kept: a second call gives the first's).
pub fn register_font() -> Result<(), FontError> {
    static DONE: std::sync::OnceLock<Result<(), FontError>> = std::sync::OnceLock::new();
    DONE.get_or_init(|| {
        for f in FONTS {
            if let Ok(bytes) = std::fs::read(f) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                return plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                    .map_err(|_| FontError::Unusable { path: f });
            }
        }
        Err(FontError::NotFound { looked: FONTS })
    })
    .clone()
}

/// Colours the plots here share: the measurement grey, the model before
/// red, the model after blue, then green and magenta.
pub const GREY: RGBColor = RGBColor(128, 128, 128);
pub const RED: RGBColor = RGBColor(214, 39, 40);
pub const BLUE: RGBColor = RGBColor(31, 119, 180);
pub const GREEN: RGBColor = RGBColor(44, 160, 44);
pub const MAGENTA: RGBColor = RGBColor(200, 60, 200);

/// One line of a panel.
#[derive(Debug, Clone)]
pub struct Line {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub colour: RGBColor,
    /// Stroke width in pixels.
    pub width: u32,
    /// On the panel's right-hand axis ([`Panel::right`]).
    pub right: bool,
}

impl Line {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, colour: RGBColor, width: u32) -> Line {
        Line { label: label.into(), points, colour, width, right: false }
    }
}

/// One panel: a caption, axis descriptions, lines, optional fixed ranges.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    pub caption: String,
    /// Written under the panel's x axis (`time`); empty: none.
    pub x_label: String,
    /// The unit every x tick label carries (`s`: 20 ms, 0.5 s), if any.
    pub x_unit: Option<String>,
    pub y_label: String,
    /// The unit every y tick label carries (both axes'), if any.
    pub y_unit: Option<String>,
    pub lines: Vec<Line>,
    /// The x range drawn; None: the lines' own.
    pub x_range: Option<(f64, f64)>,
    /// The (left) y range drawn; None: the lines' own, padded.
    pub y_range: Option<(f64, f64)>,
    /// The right-hand axis, for the lines marked `right` (a model a hundred
    /// times the measurement's size).
    pub right: Option<RightAxis>,
    /// A vertical dashed line at this x ([`Figure::mark_label`]).
    pub mark: Option<f64>,
}

/// A panel's right-hand axis: its description, and its range (None: the
/// lines on it, padded).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RightAxis {
    pub label: String,
    pub range: Option<(f64, f64)>,
}

/// Panels in a grid, row by row, under a title and one legend.
#[derive(Debug, Clone)]
pub struct Figure {
    pub title: String,
    pub columns: usize,
    pub panels: Vec<Panel>,
    /// Logarithmic y axes (amplitude spectra): values at or below zero are
    /// dropped, and the range spans at most `log_decades` below its top.
    pub log_y: bool,
    pub log_decades: f64,
    /// The legend's text for the panels' marks.
    pub mark_label: Option<String>,
    /// Each panel's size in pixels.
    pub panel_size: (u32, u32),
    /// The legend strip under the title (when some panel has several
    /// lines); off where each panel's caption names its lines.
    pub legend: bool,
}

impl Figure {
    pub fn new(title: impl Into<String>, columns: usize, panels: Vec<Panel>) -> Figure {
        Figure {
            title: title.into(),
            columns: columns.max(1),
            panels,
            log_y: false,
            log_decades: 8.0,
            mark_label: None,
            panel_size: (1100, 220),
            legend: true,
        }
    }
}
