//! The axes of a panel: the y axes' ranges and ticks ([`YAxis`]), a
//! panel's layout, and the plotters coordinate with the ticks given
//! ([`Ticked`]).

use super::ticks::{linear_ticks, log_tick_text, log_ticks, TickFormat};
use super::{Figure, Line, Panel, RightAxis};
use plotters::coord::ranged1d::{DefaultFormatting, KeyPointHint, Ranged};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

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

pub(super) type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// A tick of an axis: where it is, and its label.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Tick {
    pub(super) value: f64,
    pub(super) label: String,
}

/// One y axis of a panel: its range and its ticks with their labels.
pub(super) struct YAxis {
    pub(super) lo: f64,
    pub(super) hi: f64,
    ticks: Vec<Tick>,
}

impl YAxis {
    fn linear((lo, hi): (f64, f64), max: usize, unit: Option<&str>) -> YAxis {
        let ticks = linear_ticks(lo, hi, max);
        let format = TickFormat::of(&ticks).in_unit(unit);
        YAxis { lo, hi, ticks: ticks.iter().map(|t| Tick { value: *t, label: format.text(*t) }).collect() }
    }
    fn log((lo, hi): (f64, f64), max: usize, unit: Option<&str>) -> YAxis {
        let ticks = log_ticks(lo, hi, max).into_iter().map(|t| Tick { value: t, label: log_tick_text(t, unit) });
        YAxis { lo, hi, ticks: ticks.collect() }
    }
    pub(super) fn values(&self) -> Vec<f64> {
        self.ticks.iter().map(|t| t.value).collect()
    }
    /// The label of the tick at `v` (plotters asks for the ticks given).
    pub(super) fn text(&self, v: f64) -> String {
        let near = self.ticks.iter().min_by(|a, b| (a.value - v).abs().total_cmp(&(b.value - v).abs()));
        near.map_or_else(String::new, |t| t.label.clone())
    }
}

/// A panel's right-hand axis as drawn: its description and its axis.
pub(super) struct RightLayout {
    pub(super) label: String,
    pub(super) axis: YAxis,
}

/// What a panel draws: its x range, its y axes.
pub(super) struct Layout {
    pub(super) x: (f64, f64),
    pub(super) y: YAxis,
    pub(super) right: Option<RightLayout>,
}

pub(super) fn layout(p: &Panel, f: &Figure) -> Option<Layout> {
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
        let RightAxis { label, range } = p.right.clone().unwrap_or_default();
        range
            .or_else(|| y_extent(right.iter().copied(), false).map(padded))
            .map(|r| RightLayout { label, axis: YAxis::linear(r, max, unit) })
    };
    Some(Layout { x, y, right })
}

/// Pixels for a y axis's labels (the widest, and room for the ticks) and,
/// when `described`, its description.
pub(super) fn axis_width(area: &Area, axes: &[&YAxis], described: bool) -> u32 {
    let font = TextStyle::from(("sans-serif", 12).into_font());
    let widest = axes
        .iter()
        .flat_map(|a| a.ticks.iter())
        .map(|t| area.estimate_text_size(&t.label, &font).map_or(7 * t.label.chars().count() as u32, |s| s.0))
        .max()
        .unwrap_or(0);
    widest + 14 + if described { 22 } else { 0 }
}
