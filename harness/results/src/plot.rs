//! PNG plots of a run (plotters, bitmap backend, text through ab_glyph with a
//! system TrueType font), and the figure of panels every plot here is drawn
//! with: a grid of panels, one legend for the figure, tick labels with
//! engineering prefixes ([`TickFormat`]).

use harness_master::RunResult;
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

/// Fonts tried, in order; `make setup` installs fonts-dejavu-core.
const FONTS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// The legend every chart here draws: the series' labels in a framed,
/// half-transparent white box.
pub fn draw_legend<'a, DB, CT>(chart: &mut ChartContext<'a, DB, CT>, font_size: u32) -> Result<(), String>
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
        .draw()
        .map_err(|e| e.to_string())
}

pub fn register_font() -> Result<(), String> {
    static DONE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    DONE.get_or_init(|| {
        for f in FONTS {
            if let Ok(bytes) = std::fs::read(f) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                return plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                    .map_err(|_| format!("{f} is not a usable TrueType font"));
            }
        }
        Err(format!(
            "no TrueType font found for the plots (looked for {}); install fonts-dejavu-core",
            FONTS.join(", ")
        ))
    })
    .clone()
}

// ---------------------------------------------------------------------------
// Ticks and their labels.

/// The engineering prefixes, by power of ten.
const PREFIXES: &[(i32, &str)] = &[(-12, "p"), (-9, "n"), (-6, "µ"), (-3, "m"), (0, ""), (3, "k"), (6, "M"), (9, "G")];

/// The power of ten (a multiple of 3, -12 to 9) whose prefix writes numbers
/// of magnitude `m`: none from 0.1 to 1000 (0.25, 120), else the one that
/// leaves 1 to 1000 before it (50 m, 2 k).
fn prefix_exponent(m: f64) -> i32 {
    if !(m.is_finite() && m > 0.0) {
        return 0;
    }
    // A hair up, so that 1e-3 or 999.9999999999 falls where it reads.
    let m = m * (1.0 + 1e-9);
    if (0.1..1000.0).contains(&m) {
        return 0;
    }
    (3 * (m.log10() / 3.0).floor() as i32).clamp(-12, 9)
}

fn prefix(exponent: i32) -> &'static str {
    PREFIXES.iter().find(|(e, _)| *e == exponent).map_or("", |(_, p)| p)
}

/// The fewest decimals (at most 12) that write multiples of `step` exactly,
/// to a millionth of the step: 0 for 5, 1 for 0.5, 2 for 0.25.
fn decimals_of(step: f64) -> usize {
    let step = step.abs();
    if !(step.is_finite() && step > 0.0) {
        return 0;
    }
    (0..12)
        .find(|&d| {
            let x = step * 10f64.powi(d as i32);
            (x - x.round()).abs() <= 1e-6 * x.max(1.0)
        })
        .unwrap_or(12)
}

/// A unit as tick labels carry it: none for an empty one, `1` or `-`.
fn unit_of(unit: Option<&str>) -> String {
    match unit.map(str::trim) {
        None | Some("" | "1" | "-") => String::new(),
        Some(u) => u.to_string(),
    }
}

/// `v` over 10^`exponent` with `decimals` decimals, trailing zeros dropped,
/// then the prefix and the unit: "-0.2", "50 m", "1.5 k", "60 mm", "20 g"
/// (kilograms take the prefix on the gram).
fn engineering(v: f64, exponent: i32, decimals: usize, unit: &str) -> String {
    let x = v / 10f64.powi(exponent);
    let mut s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.truncate(s.trim_end_matches('0').trim_end_matches('.').len());
    }
    if s == "-0" {
        s = "0".into();
    }
    let unit = match unit.strip_prefix("kg") {
        Some(rest) if exponent != 0 && exponent + 3 <= 9 => format!("{}g{rest}", prefix(exponent + 3)),
        _ => format!("{}{unit}", prefix(exponent)),
    };
    if unit.is_empty() {
        s
    } else {
        format!("{s} {unit}")
    }
}

/// The labels of one linear axis's ticks: one prefix for the whole axis (the
/// one its largest tick reads with), as many decimals as the spacing needs,
/// the axis's unit if it has one (`60 mm`: never `60 m` of metres), and 0
/// for a tick within rounding of zero (-2.776e-17 from `lo + k * step`).
#[derive(Debug, Clone)]
pub struct TickFormat {
    exponent: i32,
    decimals: usize,
    /// Below this magnitude a tick is zero.
    zero: f64,
    unit: String,
}

impl TickFormat {
    /// The format of these ticks (evenly spaced, in any order).
    pub fn of(ticks: &[f64]) -> TickFormat {
        let mut sorted: Vec<f64> = ticks.iter().copied().filter(|t| t.is_finite()).collect();
        sorted.sort_by(f64::total_cmp);
        let largest = sorted.iter().fold(0.0f64, |m, t| m.max(t.abs()));
        let step = sorted.windows(2).map(|w| w[1] - w[0]).filter(|d| *d > 0.0).fold(f64::INFINITY, f64::min);
        let step = if step.is_finite() { step } else { largest };
        let zero = 1e-6 * step;
        // The prefix comes from the largest tick that is not a rounded zero.
        let exponent = prefix_exponent(largest.max(zero));
        let decimals = if step > 0.0 { decimals_of(step / 10f64.powi(exponent)) } else { 0 };
        TickFormat { exponent, decimals, zero, unit: String::new() }
    }
    /// The same with each label in `unit` (none: an empty one, `1` or `-`).
    pub fn in_unit(mut self, unit: Option<&str>) -> TickFormat {
        self.unit = unit_of(unit);
        self
    }
    pub fn text(&self, v: f64) -> String {
        if !v.is_finite() {
            return String::new();
        }
        if v.abs() <= self.zero {
            return "0".into();
        }
        engineering(v, self.exponent, self.decimals, &self.unit)
    }
}

/// The label of a logarithmic axis's tick: its own prefix, at most six
/// significant digits, the unit if any (1 µ, 20 m, 0.1, 5 k; 10 mV, 2 kJ).
pub fn log_tick_text(v: f64, unit: Option<&str>) -> String {
    if !(v.is_finite() && v > 0.0) {
        return String::new();
    }
    let e = prefix_exponent(v);
    engineering(v, e, decimals_of(v / 10f64.powi(e)).min(6), &unit_of(unit))
}

/// At most `max` (at least 2) round ticks in [lo, hi], 1, 2 or 5 times a
/// power of ten apart, each an integer times the spacing.
pub fn linear_ticks(lo: f64, hi: f64, max: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) {
        return Vec::new();
    }
    if hi <= lo {
        return vec![lo];
    }
    let max = max.max(2);
    let raw = (hi - lo) / max as f64;
    let mag = 10f64.powf(raw.log10().floor());
    for m in [1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0] {
        let step = m * mag;
        let (a, b) = ((lo / step - 1e-9).ceil(), (hi / step + 1e-9).floor());
        if b - a + 1.0 <= max as f64 {
            return (a as i64..=b as i64).map(|k| k as f64 * step).collect();
        }
    }
    vec![lo, hi]
}

/// Ticks of a logarithmic axis over [lo, hi]: whole decades (every second
/// or third when there are many, at most `max`), with 2 and 5 times a decade
/// between when they span fewer than three.
pub fn log_ticks(lo: f64, hi: f64, max: usize) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Vec::new();
    }
    let within = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
    let (a, b) = ((lo.log10() - 1e-9).ceil() as i32, (hi.log10() + 1e-9).floor() as i32);
    let decades = (b - a + 1).max(0) as usize;
    if decades >= 3 {
        let stride = decades.div_ceil(max.max(2)) as i32;
        return (a..=b).filter(|k| k.rem_euclid(stride) == 0).map(|k| 10f64.powi(k)).collect();
    }
    for mantissas in [&[1.0, 2.0, 5.0][..], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0][..]] {
        let t: Vec<f64> =
            (a - 1..=b).flat_map(|k| mantissas.iter().map(move |m| m * 10f64.powi(k))).filter(|v| within(*v)).collect();
        if t.len() >= 2 {
            return t;
        }
    }
    vec![lo, hi]
}

/// An axis with its ticks given: [`linear_ticks`] or [`log_ticks`] over a
/// linear or logarithmic range. (plotters' own `WithKeyPoints` keeps the f64
/// range's formatting marker, which rules out a right-hand axis.)
pub struct Ticked<R: Ranged<ValueType = f64>> {
    inner: R,
    ticks: Vec<f64>,
}

impl Ticked<RangedCoordf64> {
    pub fn linear(lo: f64, hi: f64, ticks: Vec<f64>) -> Self {
        Ticked { inner: (lo..hi).into(), ticks }
    }
}

impl Ticked<LogCoord<f64>> {
    pub fn log(lo: f64, hi: f64, ticks: Vec<f64>) -> Self {
        Ticked { inner: (lo..hi).log_scale().into(), ticks }
    }
}

impl<R: Ranged<ValueType = f64>> Ranged for Ticked<R> {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;
    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }
    fn key_points<Hint: KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }
    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
    fn axis_pixel_range(&self, limit: (i32, i32)) -> std::ops::Range<i32> {
        self.inner.axis_pixel_range(limit)
    }
}

// ---------------------------------------------------------------------------
// Figures of panels.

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
    /// The right-hand axis's description and range, for the lines marked
    /// `right` (a model a hundred times the measurement's size); None with
    /// such lines: their own range.
    pub right: Option<(String, Option<(f64, f64)>)>,
    /// A vertical dashed line at this x ([`Figure::mark_label`]).
    pub mark: Option<f64>,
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
        }
    }
}

/// The smallest and largest y of these lines (finite, and positive on a
/// logarithmic axis).
pub fn y_extent<'a>(lines: impl IntoIterator<Item = &'a Line>, log: bool) -> Option<(f64, f64)> {
    let (lo, hi) = lines
        .into_iter()
        .flat_map(|l| l.points.iter())
        .map(|p| p.1)
        .filter(|y| y.is_finite() && (!log || *y > 0.0))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| (a.min(y), b.max(y)));
    (lo <= hi).then_some((lo, hi))
}

/// A linear range with 5 % room either side (a flat line gets room of its
/// own size, or 1 about zero).
pub fn padded((lo, hi): (f64, f64)) -> (f64, f64) {
    let (lo, hi) = if hi - lo > 1e-12 * hi.abs().max(lo.abs()) && hi > lo {
        (lo, hi)
    } else {
        let h = if lo.abs() > 0.0 { 0.1 * lo.abs() } else { 1.0 };
        (lo - h, hi + h)
    };
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// The most points a line is drawn with (thinned by a stride: the picture is
/// the same).
const MAX_POINTS: usize = 4000;

/// Pixels of the title and of the legend strip.
const TITLE_HEIGHT: u32 = 36;
const LEGEND_HEIGHT: u32 = 28;

/// Draws the figure; panels without a point to draw stay blank.
pub fn figure(path: &Path, f: &Figure) -> Result<(), String> {
    register_font()?;
    if f.panels.is_empty() {
        return Ok(());
    }
    let rows = f.panels.len().div_ceil(f.columns);
    let legend = legend_entries(f);
    let top = TITLE_HEIGHT + if legend.is_empty() { 0 } else { LEGEND_HEIGHT };
    let (w, h) = f.panel_size;
    let size = (w * f.columns as u32, top + h * rows as u32);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (head, body) = root.split_vertically(top);
    let title_style = TextStyle::from(("sans-serif", 20).into_font()).pos(text_anchor(true));
    head.draw_text(&f.title, &title_style, (size.0 as i32 / 2, 10)).map_err(|e| e.to_string())?;
    draw_legend_strip(&head, &legend, size.0)?;
    // One width for the left axes and one for the right ones, so that the
    // panels of a column line up.
    let layouts: Vec<Layout> = f.panels.iter().filter_map(|p| layout(p, f)).collect();
    let described = |right: bool| {
        f.panels.iter().any(|p| {
            if right {
                p.right.as_ref().is_some_and(|r| !r.0.is_empty())
            } else {
                !p.y_label.is_empty()
            }
        })
    };
    let left = axis_width(&body, &layouts.iter().map(|l| &l.y).collect::<Vec<_>>(), described(false));
    let rights: Vec<&YAxis> = layouts.iter().filter_map(|l| l.right.as_ref().map(|r| &r.1)).collect();
    let right = if rights.is_empty() { 0 } else { axis_width(&body, &rights, described(true)) };
    let areas = body.split_evenly((rows, f.columns));
    for (k, (area, p)) in areas.iter().zip(&f.panels).enumerate() {
        let bottom_row = k + f.columns >= f.panels.len();
        draw_panel(area, p, f, bottom_row, (left, right))?;
    }
    root.present().map_err(|e| e.to_string())
}

fn text_anchor(centre: bool) -> plotters::style::text_anchor::Pos {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    Pos::new(if centre { HPos::Center } else { HPos::Left }, VPos::Top)
}

/// The legend: each label once, with its colour and width, then the mark's;
/// none when every panel has one line and no mark (signals.png).
fn legend_entries(f: &Figure) -> Vec<(String, RGBColor, u32, bool)> {
    let several = f.panels.iter().any(|p| p.lines.len() > 1);
    let marked = f.panels.iter().any(|p| p.mark.is_some());
    let mut out: Vec<(String, RGBColor, u32, bool)> = Vec::new();
    if several {
        for l in f.panels.iter().flat_map(|p| &p.lines) {
            if !out.iter().any(|e| e.0 == l.label) {
                out.push((l.label.clone(), l.colour, l.width, false));
            }
        }
    }
    if let (true, Some(label)) = (marked, &f.mark_label) {
        out.push((label.clone(), BLACK, 1, true));
    }
    out
}

pub fn draw_legend_strip(
    head: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    entries: &[(String, RGBColor, u32, bool)],
    width: u32,
) -> Result<(), String> {
    if entries.is_empty() {
        return Ok(());
    }
    let font = TextStyle::from(("sans-serif", 16).into_font());
    let sample = 28;
    let widths: Vec<i32> = entries
        .iter()
        .map(|e| head.estimate_text_size(&e.0, &font).map(|(w, _)| w as i32).unwrap_or(8 * e.0.len() as i32))
        .collect();
    let total: i32 = widths.iter().map(|w| sample + 8 + w + 24).sum::<i32>() - 24;
    let mut x = ((width as i32 - total) / 2).max(8);
    let y = TITLE_HEIGHT as i32 + LEGEND_HEIGHT as i32 / 2 - 2;
    for ((label, colour, stroke, dashed), w) in entries.iter().zip(widths) {
        let style = colour.stroke_width(*stroke + 1);
        if *dashed {
            for d in (0..sample).step_by(8) {
                head.draw(&PathElement::new(vec![(x + d, y), (x + d + 4, y)], style)).map_err(|e| e.to_string())?;
            }
        } else {
            head.draw(&PathElement::new(vec![(x, y), (x + sample, y)], style)).map_err(|e| e.to_string())?;
        }
        let anchor = {
            use plotters::style::text_anchor::{HPos, Pos, VPos};
            Pos::new(HPos::Left, VPos::Center)
        };
        head.draw_text(label, &font.pos(anchor), (x + sample + 8, y)).map_err(|e| e.to_string())?;
        x += sample + 8 + w + 24;
    }
    Ok(())
}

/// A line's points thinned to [`MAX_POINTS`], within the x range, drawable
/// on the axis (positive on a logarithmic one, raised to its floor there).
fn drawn(l: &Line, (x0, x1): (f64, f64), log_floor: Option<f64>) -> Vec<(f64, f64)> {
    let inside: Vec<(f64, f64)> = l
        .points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite() && *x >= x0 && *x <= x1)
        .filter(|(_, y)| log_floor.is_none() || *y > 0.0)
        .map(|(x, y)| (x, log_floor.map_or(y, |f| y.max(f))))
        .collect();
    let stride = inside.len().div_ceil(MAX_POINTS).max(1);
    inside.into_iter().step_by(stride).collect()
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// One y axis of a panel: its range and its ticks with their labels.
struct YAxis {
    lo: f64,
    hi: f64,
    ticks: Vec<(f64, String)>,
}

impl YAxis {
    fn linear((lo, hi): (f64, f64), max: usize, unit: Option<&str>) -> YAxis {
        let ticks = linear_ticks(lo, hi, max);
        let format = TickFormat::of(&ticks).in_unit(unit);
        YAxis { lo, hi, ticks: ticks.iter().map(|t| (*t, format.text(*t))).collect() }
    }
    fn log((lo, hi): (f64, f64), max: usize, unit: Option<&str>) -> YAxis {
        YAxis { lo, hi, ticks: log_ticks(lo, hi, max).into_iter().map(|t| (t, log_tick_text(t, unit))).collect() }
    }
    fn values(&self) -> Vec<f64> {
        self.ticks.iter().map(|t| t.0).collect()
    }
    /// The label of the tick at `v` (plotters asks for the ticks given).
    fn text(&self, v: f64) -> String {
        let near = self.ticks.iter().min_by(|a, b| (a.0 - v).abs().total_cmp(&(b.0 - v).abs()));
        near.map_or_else(String::new, |t| t.1.clone())
    }
}

/// What a panel draws: its x range, its y axes.
struct Layout {
    x: (f64, f64),
    y: YAxis,
    right: Option<(String, YAxis)>,
}

fn layout(p: &Panel, f: &Figure) -> Option<Layout> {
    let left = p.lines.iter().filter(|l| !l.right);
    let right: Vec<&Line> = p.lines.iter().filter(|l| l.right).collect();
    let x = p.x_range.or_else(|| {
        let (a, b) = p
            .lines
            .iter()
            .flat_map(|l| l.points.iter())
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (x, _)| (a.min(*x), b.max(*x)));
        (a < b).then_some((a, b))
    })?;
    let y = p.y_range.or_else(|| y_extent(left, f.log_y))?;
    let max = (f.panel_size.1 as usize / 45).clamp(3, 7);
    let unit = p.y_unit.as_deref();
    let y = if f.log_y {
        let hi = y.1 * 1.5;
        let lo = y.0.max(hi * 10f64.powf(-f.log_decades)).min(hi / 10.0);
        YAxis::log((lo, hi), max, unit)
    } else {
        YAxis::linear(if p.y_range.is_some() { y } else { padded(y) }, max, unit)
    };
    let right = if right.is_empty() || f.log_y {
        None
    } else {
        let (desc, range) = p.right.clone().unwrap_or_default();
        range
            .or_else(|| y_extent(right.iter().copied(), false).map(padded))
            .map(|r| (desc, YAxis::linear(r, max, unit)))
    };
    Some(Layout { x, y, right })
}

/// Pixels for a y axis's labels (the widest, and room for the ticks) and,
/// when `described`, its description.
fn axis_width(area: &Area, axes: &[&YAxis], described: bool) -> u32 {
    let font = TextStyle::from(("sans-serif", 12).into_font());
    let widest = axes
        .iter()
        .flat_map(|a| a.ticks.iter())
        .map(|t| area.estimate_text_size(&t.1, &font).map_or(7 * t.1.chars().count() as u32, |s| s.0))
        .max()
        .unwrap_or(0);
    widest + 14 + if described { 22 } else { 0 }
}

fn draw_panel(area: &Area, p: &Panel, f: &Figure, bottom_row: bool, widths: (u32, u32)) -> Result<(), String> {
    let Some(lay) = layout(p, f) else { return Ok(()) };
    let left: Vec<&Line> = p.lines.iter().filter(|l| !l.right || lay.right.is_none()).collect();
    let right: Vec<&Line> = p.lines.iter().filter(|l| l.right && lay.right.is_some()).collect();
    let (x0, x1) = lay.x;
    let x_ticks = linear_ticks(x0, x1, (f.panel_size.0 as usize / 95).clamp(3, 9));
    let x_format = TickFormat::of(&x_ticks).in_unit(p.x_unit.as_deref());
    let x_text = |v: &f64| x_format.text(*v);
    let x_desc = if bottom_row { p.x_label.as_str() } else { "" };
    let y_text = |v: &f64| lay.y.text(*v);
    let mut builder = ChartBuilder::on(area);
    builder
        .margin(6)
        // Room for a right-hand axis in every panel when one has it, so that
        // the panels of a column share their x axis's place.
        .margin_right(match (lay.right.is_some(), widths.1) {
            (true, _) => 6,
            (false, 0) => 16,
            (false, w) => 6 + w,
        })
        .caption(&p.caption, ("sans-serif", 16))
        .x_label_area_size(if x_desc.is_empty() { 24 } else { 42 })
        .y_label_area_size(widths.0);
    if lay.right.is_some() {
        builder.right_y_label_area_size(widths.1);
    }
    let x_coord = Ticked::linear(x0, x1, x_ticks);
    let (lo, hi) = (lay.y.lo, lay.y.hi);
    if f.log_y {
        let mut chart =
            builder.build_cartesian_2d(x_coord, Ticked::log(lo, hi, lay.y.values())).map_err(|e| e.to_string())?;
        return finish_in(&mut chart, p, (x0, x1), (lo, hi), &x_text, x_desc, &y_text, Some(lo), &left);
    }
    let mut chart =
        builder.build_cartesian_2d(x_coord, Ticked::linear(lo, hi, lay.y.values())).map_err(|e| e.to_string())?;
    let Some((desc, y2)) = &lay.right else {
        return finish_in(&mut chart, p, (x0, x1), (lo, hi), &x_text, x_desc, &y_text, None, &left);
    };
    let text2 = |v: &f64| y2.text(*v);
    let mut dual =
        chart.set_secondary_coord(Ticked::linear(x0, x1, Vec::new()), Ticked::linear(y2.lo, y2.hi, y2.values()));
    let colour = right[0].colour;
    dual.configure_secondary_axes()
        .y_desc(desc.as_str())
        .y_label_formatter(&text2)
        .label_style(("sans-serif", 12).into_font().color(&colour))
        .axis_desc_style(("sans-serif", 13).into_font().color(&colour))
        .draw()
        .map_err(|e| e.to_string())?;
    for l in &right {
        let style = l.colour.stroke_width(l.width);
        dual.draw_secondary_series(LineSeries::new(drawn(l, (x0, x1), None), style)).map_err(|e| e.to_string())?;
    }
    finish_in(&mut dual, p, (x0, x1), (lo, hi), &x_text, x_desc, &y_text, None, &left)
}

/// The mesh, the mark and the left-hand lines of a panel.
#[allow(clippy::too_many_arguments)]
fn finish_in<Y>(
    chart: &mut ChartContext<BitMapBackend, Cartesian2d<Ticked<RangedCoordf64>, Y>>,
    p: &Panel,
    (x0, x1): (f64, f64),
    (lo, hi): (f64, f64),
    x_text: &dyn Fn(&f64) -> String,
    x_desc: &str,
    y_text: &dyn Fn(&f64) -> String,
    log_floor: Option<f64>,
    lines: &[&Line],
) -> Result<(), String>
where
    Y: Ranged<ValueType = f64, FormatOption = DefaultFormatting>,
{
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(p.y_label.as_str())
        .x_label_formatter(x_text)
        .y_label_formatter(y_text)
        .bold_line_style(BLACK.mix(0.12))
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13))
        .draw()
        .map_err(|e| e.to_string())?;
    if let Some(m) = p.mark.filter(|m| *m > x0 && *m < x1) {
        chart
            .draw_series(DashedLineSeries::new(vec![(m, lo), (m, hi)], 6, 4, BLACK.stroke_width(1)))
            .map_err(|e| e.to_string())?;
    }
    for l in lines {
        let style = l.colour.stroke_width(l.width);
        chart.draw_series(LineSeries::new(drawn(l, (x0, x1), log_floor), style)).map_err(|e| e.to_string())?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// The plots of a run.

/// The most panels in signals.png.
const MAX_PANELS: usize = 12;

/// Recorded signals against time, one panel each (the first `MAX_PANELS`).
pub fn signals(path: &Path, title: &str, r: &RunResult) -> Result<(), String> {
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
pub fn ledger(path: &Path, title: &str, r: &RunResult) -> Result<(), String> {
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
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..n as f64, Ticked::log(lo, hi, log_ticks(lo, hi, 9)))
        .map_err(|e| e.to_string())?;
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
        .draw()
        .map_err(|e| e.to_string())?;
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
            .draw_series(bars)
            .map_err(|e| e.to_string())?
            .label(label)
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled()));
    }
    draw_legend(&mut chart, 13)?;
    root.present().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn labels(lo: f64, hi: f64, max: usize) -> Vec<String> {
        let t = linear_ticks(lo, hi, max);
        let f = TickFormat::of(&t);
        t.iter().map(|v| f.text(*v)).collect()
    }

    #[test]
    fn millivolts_read_with_the_milli_prefix() {
        assert_eq!(labels(1e-3, 3e-3, 5), ["1 m", "1.5 m", "2 m", "2.5 m", "3 m"]);
        assert_eq!(labels(0.0, 0.05, 6), ["0", "10 m", "20 m", "30 m", "40 m", "50 m"]);
    }

    #[test]
    fn a_range_about_zero_reads_without_a_prefix() {
        assert_eq!(labels(-0.25, 0.25, 5), ["-0.2", "-0.1", "0", "0.1", "0.2"]);
        assert_eq!(labels(-0.3, 0.3, 7), ["-0.3", "-0.2", "-0.1", "0", "0.1", "0.2", "0.3"]);
    }

    #[test]
    fn thousands_read_with_kilo() {
        assert_eq!(labels(0.0, 2000.0, 5), ["0", "0.5 k", "1 k", "1.5 k", "2 k"]);
        assert_eq!(labels(0.0, 500.0, 6), ["0", "100", "200", "300", "400", "500"]);
        assert_eq!(labels(0.0, 2e6, 3), ["0", "1 M", "2 M"]);
    }

    #[test]
    fn nanoseconds_read_with_nano() {
        assert_eq!(labels(1e-9, 1e-8, 5), ["2 n", "4 n", "6 n", "8 n", "10 n"]);
        assert_eq!(labels(0.0, 4e-6, 5), ["0", "1 µ", "2 µ", "3 µ", "4 µ"]);
        assert_eq!(labels(1e-12, 5e-12, 5), ["1 p", "2 p", "3 p", "4 p", "5 p"]);
    }

    #[test]
    fn a_unit_follows_the_prefix() {
        let t = linear_ticks(-0.02, 0.06, 5);
        let f = TickFormat::of(&t).in_unit(Some("m"));
        let text: Vec<String> = t.iter().map(|v| f.text(*v)).collect();
        assert_eq!(text, ["-20 mm", "0", "20 mm", "40 mm", "60 mm"]);
        let f = TickFormat::of(&[-0.2, 0.0, 0.2]).in_unit(Some("V"));
        assert_eq!(f.text(0.2), "0.2 V");
        // Kilograms take the prefix on the gram; `1` is no unit.
        assert_eq!(TickFormat::of(&[0.0, 0.05]).in_unit(Some("kg")).text(0.05), "50 g");
        assert_eq!(TickFormat::of(&[0.0, 0.5]).in_unit(Some("kg")).text(0.5), "0.5 kg");
        assert_eq!(TickFormat::of(&[0.0, 0.05]).in_unit(Some("1")).text(0.05), "50 m");
        assert_eq!(log_tick_text(1e-5, Some("V")), "10 µV");
        assert_eq!(log_tick_text(2e3, Some("J")), "2 kJ");
    }

    #[test]
    fn a_rounded_zero_reads_as_zero() {
        // lo + k * step across zero: the zero tick comes out as -2.776e-17.
        let (lo, step) = (-0.3, 0.1);
        let ticks: Vec<f64> = (0..7).map(|k| lo + k as f64 * step).collect();
        assert!(ticks[3] != 0.0 && ticks[3].abs() < 1e-16, "{}", ticks[3]);
        let f = TickFormat::of(&ticks);
        let text: Vec<String> = ticks.iter().map(|v| f.text(*v)).collect();
        assert_eq!(text, ["-0.3", "-0.2", "-0.1", "0", "0.1", "0.2", "0.3"]);
        assert_eq!(f.text(-2.776e-17), "0");
        // Nor does a tick printed with a fixed number of decimals become "-0".
        assert_eq!(TickFormat::of(&[-1.0, 0.0, 1.0]).text(-1e-9), "0");
    }

    #[test]
    fn no_label_is_in_exponent_notation() {
        for (lo, hi) in [(1e-3, 3e-3), (-0.25, 0.25), (0.0, 2000.0), (1e-9, 1e-8), (59.7, 64.1), (-7.3e-5, 2.1e-4)] {
            for max in 3..9 {
                let t = linear_ticks(lo, hi, max);
                assert!(t.len() >= 2 && t.len() <= max, "{lo}..{hi} by {max}: {t:?}");
                assert!(t.iter().all(|v| *v >= lo - 1e-12 * hi.abs() && *v <= hi + 1e-12 * hi.abs()), "{t:?}");
                for s in labels(lo, hi, max) {
                    assert!(!s.contains('e') && s.len() <= 9, "{lo}..{hi} by {max}: {s}");
                }
            }
        }
        assert_eq!(labels(59.7, 64.1, 5), ["60", "61", "62", "63", "64"]);
    }

    #[test]
    fn log_ticks_are_decades_with_their_prefixes() {
        let t = log_ticks(2e-7, 0.5, 8);
        let text: Vec<String> = t.iter().map(|v| log_tick_text(*v, None)).collect();
        assert_eq!(text, ["1 µ", "10 µ", "100 µ", "1 m", "10 m", "0.1"]);
        // Many decades: every second one.
        let t = log_ticks(1e-12, 1e3, 8);
        assert!(t.len() <= 8 && t.contains(&1.0), "{t:?}");
        // Fewer than three decades: 1, 2, 5 between.
        let text: Vec<String> = log_ticks(3e3, 6e4, 8).iter().map(|v| log_tick_text(*v, None)).collect();
        assert_eq!(text, ["5 k", "10 k", "20 k", "50 k"]);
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
        for (name, draw) in
            [("signals.png", signals as fn(&Path, &str, &RunResult) -> Result<(), String>), ("ledger.png", ledger)]
        {
            let path = dir.path().join(name);
            draw(&path, "run", &r).expect("drawn");
            assert!(std::fs::metadata(&path).expect("written").len() > 1000, "{name}");
            if std::env::var_os("DIAGNOSE_PLOTS_KEEP").is_some() {
                std::fs::copy(&path, std::env::temp_dir().join(format!("run_{name}"))).expect("copied");
            }
        }
    }

    fn sine(f: f64, a: f64, t0: f64, t1: f64) -> Vec<(f64, f64)> {
        (0..2000)
            .map(|k| t0 + (t1 - t0) * k as f64 / 1999.0)
            .map(|t| (t, a * (std::f64::consts::TAU * f * t).sin()))
            .collect()
    }

    #[test]
    fn a_figure_with_a_right_hand_axis_and_a_log_figure_are_written() {
        let dir = tempfile::tempdir().expect("temp dir");
        let mut p = Panel {
            caption: "a.v [V]".into(),
            x_label: "time".into(),
            x_unit: Some("s".into()),
            y_unit: Some("V".into()),
            lines: vec![
                Line::new("measured", sine(6.3, 3e-3, 0.0, 1.0), GREY, 3),
                Line::new("model before", sine(6.3, 0.25, 0.0, 1.0), RED, 1),
            ],
            right: Some(("model before [V]".into(), None)),
            mark: Some(0.5),
            ..Panel::default()
        };
        p.lines[1].right = true;
        let mut f = Figure::new("two scales", 2, vec![p.clone(), p]);
        f.mark_label = Some("held out from here".into());
        f.panel_size = (600, 260);
        let path = dir.path().join("lin.png");
        figure(&path, &f).expect("drawn");
        assert!(std::fs::metadata(&path).expect("written").len() > 1000);
        for p in &mut f.panels {
            p.lines.iter_mut().for_each(|l| l.right = false);
            p.x_range = Some((0.0, 20.0));
        }
        f.log_y = true;
        let path = dir.path().join("log.png");
        figure(&path, &f).expect("drawn");
        assert!(std::fs::metadata(&path).expect("written").len() > 1000);
    }
}
