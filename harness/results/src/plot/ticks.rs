//! Ticks and their labels: round ticks on linear and logarithmic axes, and
//! their text with engineering prefixes ([`TickFormat`], [`log_tick_text`]).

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
}
