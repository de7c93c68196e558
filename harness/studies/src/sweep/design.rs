//! The design of a sweep: axes (ranges, levels, swaps), a full grid over them,
//! or Latin hypercube / Monte Carlo samples of the ranges crossed with the
//! discrete axes. Random numbers are ChaCha20 from the seed (rand_chacha,
//! pinned), drawn in a fixed order, so a seed gives the same design anywhere.

use harness_system::assignment::{Assignment, AssignmentError};
use harness_system::var_name::VarName;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha20Rng;

/// How a range is spaced (and sampled): evenly, or evenly in the logarithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scale {
    Linear,
    Log,
}

/// `--vary inst.param=lo..hi[:n][:log]`: a Real parameter over [lo, hi].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Range {
    pub name: String,
    pub lo: f64,
    pub hi: f64,
    /// Grid points (a grid needs it; samples ignore it).
    pub n: Option<usize>,
    pub scale: Scale,
}

/// A discrete axis: `--levels inst.var=a,b,c` (values as `--set` takes them),
/// `--seeds`, or the files of `--swap inst=FILE.fmu` given for one instance.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Levels {
    /// `inst.var`, or `inst` for a swap.
    pub name: String,
    pub values: Vec<String>,
    /// The levels are FMU files for instance `name`.
    pub swap: bool,
}

/// Grid, Latin hypercube or Monte Carlo.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    Grid,
    Lhs,
    Mc,
}

impl Kind {
    /// The names plan.json and the command line give them.
    pub const NAMES: [&str; 3] = ["grid", "lhs", "mc"];
}

/// A name that is none of [`Kind::NAMES`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("'{0}' is not a design (one of {names})", names = Kind::NAMES.join(", "))]
pub struct UnknownDesign(pub String);

impl std::str::FromStr for Kind {
    type Err = UnknownDesign;
    fn from_str(s: &str) -> Result<Kind, UnknownDesign> {
        match s {
            "grid" => Ok(Kind::Grid),
            "lhs" => Ok(Kind::Lhs),
            "mc" => Ok(Kind::Mc),
            _ => Err(UnknownDesign(s.to_string())),
        }
    }
}

/// An axis of the command line that does not read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// No `=`.
    #[error(transparent)]
    Assignment(#[from] AssignmentError),
    #[error("{flag} {text}: {problem}")]
    Bad { flag: &'static str, text: String, problem: Problem },
}

/// What is wrong with an axis.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Problem {
    #[error("expected {0}")]
    Expected(&'static str),
    #[error("'{name}' is not of the form inst.var ({usage})")]
    NotVarName { name: String, usage: &'static str },
    #[error("{what} '{part}' is not a finite number")]
    NotFinite { what: &'static str, part: String },
    #[error("'{0}' is neither a number of points (at least 1) nor log/lin")]
    Points(String),
    #[error("the bounds {lo}..{hi} are not increasing")]
    NotIncreasing { lo: f64, hi: f64 },
    #[error("a range needs at least 2 points (or lo == hi with :1)")]
    TooFewPoints,
    #[error("a log range needs lo > 0 (got {0})")]
    LogNotPositive(f64),
    #[error("'{0}' is not an increasing range of whole numbers")]
    WholeRange(String),
    #[error("an empty level")]
    EmptyLevel,
    #[error("'{0}' is not of the form inst.var")]
    SeedName(String),
    #[error("'{0}' is not a number of seeds (1 or more)")]
    Seeds(String),
}

fn bad(flag: &'static str, text: &str, problem: Problem) -> DesignError {
    DesignError::Bad { flag, text: text.to_string(), problem }
}

/// `inst.var=value`: the name (checked, as written) and the value's text.
fn split_name(flag: &'static str, text: &str, usage: &'static str) -> Result<(String, String), DesignError> {
    let a = Assignment::parse(flag, usage, text)?;
    match VarName::parse(&a.target) {
        Some(_) => Ok((a.target, a.value)),
        None => Err(bad(flag, text, Problem::NotVarName { name: a.target, usage })),
    }
}

fn number(flag: &'static str, text: &str, what: &'static str, part: &str) -> Result<f64, DesignError> {
    match part.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(bad(flag, text, Problem::NotFinite { what, part: part.to_string() })),
    }
}

/// Parses `inst.param=lo..hi[:n][:log|:lin]`.
pub fn parse_range(text: &str) -> Result<Range, DesignError> {
    let flag = "--vary";
    let usage = "inst.param=lo..hi[:n][:log]";
    let (name, rhs) = split_name(flag, text, usage)?;
    let mut parts = rhs.split(':');
    let bounds = parts.next().unwrap_or_default();
    let (lo, hi) = bounds.split_once("..").ok_or_else(|| bad(flag, text, Problem::Expected(usage)))?;
    let (lo, hi) = (number(flag, text, "lower bound", lo)?, number(flag, text, "upper bound", hi)?);
    let mut n = None;
    let mut scale = Scale::Linear;
    for p in parts {
        match p.trim() {
            "log" => scale = Scale::Log,
            "lin" | "linear" => scale = Scale::Linear,
            q => match q.parse::<usize>() {
                Ok(k) if k >= 1 => n = Some(k),
                _ => return Err(bad(flag, text, Problem::Points(q.to_string()))),
            },
        }
    }
    if !(lo < hi || (lo == hi && n == Some(1))) {
        return Err(bad(flag, text, Problem::NotIncreasing { lo, hi }));
    }
    if n.is_some_and(|k| k < 2) && lo != hi {
        return Err(bad(flag, text, Problem::TooFewPoints));
    }
    if scale == Scale::Log && !(lo > 0.0) {
        return Err(bad(flag, text, Problem::LogNotPositive(lo)));
    }
    Ok(Range { name, lo, hi, n, scale })
}

/// Parses `inst.var=a,b,c` or `inst.var=a..b` (whole numbers a to b inclusive).
pub fn parse_levels(text: &str) -> Result<Levels, DesignError> {
    let flag = "--levels";
    let usage = "inst.var=a,b,c or inst.var=a..b (whole numbers)";
    let (name, rhs) = split_name(flag, text, usage)?;
    let values: Vec<String> = match rhs.split_once("..") {
        Some((a, b)) if !rhs.contains(',') => {
            let (a, b) = match (a.trim().parse::<i64>(), b.trim().parse::<i64>()) {
                (Ok(a), Ok(b)) if a <= b && b - a < 1_000_000 => (a, b),
                _ => return Err(bad(flag, text, Problem::WholeRange(rhs.clone()))),
            };
            (a..=b).map(|k| k.to_string()).collect()
        }
        _ => rhs.split(',').map(|s| s.trim().to_string()).collect(),
    };
    if values.iter().any(|v| v.is_empty()) {
        return Err(bad(flag, text, Problem::EmptyLevel));
    }
    Ok(Levels { name, values, swap: false })
}

/// `--seeds N` (road.seed = 1..N) or `--seeds inst.var=N`.
pub fn parse_seeds(text: &str) -> Result<Levels, DesignError> {
    let flag = "--seeds";
    let (name, count) = match Assignment::parse(flag, "N|inst.var=N", text) {
        Ok(a) => (a.target, a.value),
        Err(_) => ("road.seed".to_string(), text.trim().to_string()),
    };
    if VarName::parse(&name).is_none() {
        return Err(bad(flag, text, Problem::SeedName(name)));
    }
    match count.parse::<i64>() {
        Ok(n) if (1..=1_000_000).contains(&n) => {
            Ok(Levels { name, values: (1..=n).map(|k| k.to_string()).collect(), swap: false })
        }
        _ => Err(bad(flag, text, Problem::Seeds(count))),
    }
}

/// `--swap inst=FILE.fmu`, several: one axis per instance, its files in order.
pub fn parse_swaps(swaps: &[String]) -> Result<Vec<Levels>, DesignError> {
    let (flag, usage) = ("--swap", "inst=FILE.fmu");
    let mut axes: Vec<Levels> = Vec::new();
    for s in swaps {
        let Assignment { target: inst, value: file } = Assignment::parse(flag, usage, s)?;
        if inst.is_empty() || inst.contains('.') || file.is_empty() {
            return Err(bad(flag, s, Problem::Expected(usage)));
        }
        match axes.iter_mut().find(|a| a.name == inst) {
            Some(a) => a.values.push(file),
            None => axes.push(Levels { name: inst, values: vec![file], swap: true }),
        }
    }
    Ok(axes)
}

/// The points of a grid axis, the ends exact.
pub fn grid_points(r: &Range) -> Vec<f64> {
    let n = r.n.unwrap_or(1);
    if n == 1 {
        return vec![r.lo];
    }
    (0..n)
        .map(|k| {
            if k == 0 {
                r.lo
            } else if k == n - 1 {
                r.hi
            } else {
                at(r, k as f64 / (n - 1) as f64)
            }
        })
        .collect()
}

/// The value at fraction u in [0, 1] of the range, on its scale.
pub fn at(r: &Range, u: f64) -> f64 {
    match r.scale {
        Scale::Linear => r.lo + u * (r.hi - r.lo),
        Scale::Log => (r.lo.ln() + u * (r.hi.ln() - r.lo.ln())).exp(),
    }
}

/// A uniform number in [0, 1): the top 53 bits of the next u64, as the road unit draws them.
fn uniform(rng: &mut ChaCha20Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A whole number in 0..k (k >= 1), by rejection: exactly uniform.
fn below(rng: &mut ChaCha20Rng, k: u64) -> u64 {
    let zone = u64::MAX - u64::MAX % k;
    loop {
        let x = rng.next_u64();
        if x < zone {
            return x % k;
        }
    }
}

/// Latin hypercube on the unit cube: n points in d dimensions, each
/// dimension's n strata [k/n, (k+1)/n) hit exactly once. Per dimension, a
/// Fisher-Yates permutation, then one uniform offset per point.
pub fn latin_hypercube(n: usize, d: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha20Rng::seed_from_u64(seed);
    let mut points = vec![vec![0.0; d]; n];
    for j in 0..d {
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let k = below(&mut rng, i as u64 + 1) as usize;
            perm.swap(i, k);
        }
        for (i, p) in points.iter_mut().enumerate() {
            p[j] = (perm[i] as f64 + uniform(&mut rng)) / n as f64;
        }
    }
    points
}

/// Monte Carlo on the unit cube: n independent uniform points, point by point.
pub fn monte_carlo(n: usize, d: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = ChaCha20Rng::seed_from_u64(seed);
    (0..n).map(|_| (0..d).map(|_| uniform(&mut rng)).collect()).collect()
}

/// Every combination of the axes' level indices, the first axis slowest.
pub fn product(sizes: &[usize]) -> Vec<Vec<usize>> {
    let mut out = vec![vec![]];
    for &s in sizes {
        out = out.into_iter().flat_map(|prefix| (0..s).map(move |k| [prefix.clone(), vec![k]].concat())).collect();
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_parse_and_refuse() {
        let r = parse_range("a.b=1..100:3:log").unwrap();
        assert_eq!((r.lo, r.hi, r.n, r.scale), (1.0, 100.0, Some(3), Scale::Log));
        let p = grid_points(&r);
        assert_eq!(p[0], 1.0);
        assert!((p[1] - 10.0).abs() < 1e-12, "{p:?}");
        assert_eq!(p[2], 100.0);
        assert_eq!(grid_points(&parse_range("a.b=0..1:5").unwrap()), vec![0.0, 0.25, 0.5, 0.75, 1.0]);
        for bad in ["a.b=1..0:3", "a.b=0..1:x", "a.b=0..1:1", "a.b=0..10:3:log", "ab=0..1:2", "a.b=0:1", "a.b=0..nan"] {
            assert!(parse_range(bad).is_err(), "{bad} accepted");
        }
    }

    #[test]
    fn levels_and_swaps() {
        assert_eq!(parse_levels("road.iso_class=2..4").unwrap().values, ["2", "3", "4"]);
        assert_eq!(parse_levels("s.mount=series,parallel").unwrap().values, ["series", "parallel"]);
        assert_eq!(parse_seeds("3").unwrap().name, "road.seed");
        assert_eq!(parse_seeds("r.seed=2").unwrap().values, ["1", "2"]);
        let axes = parse_swaps(&["a=x.fmu".into(), "b=y.fmu".into(), "a=z.fmu".into()]).unwrap();
        assert_eq!(axes.len(), 2);
        assert_eq!(axes[0].values, ["x.fmu", "z.fmu"]);
        assert!(parse_levels("a.b=1,,2").is_err());
        assert!(parse_seeds("0").is_err());
    }

    #[test]
    fn lhs_hits_each_stratum_once() {
        for (n, d, seed) in [(10, 3, 1), (64, 2, 7), (1, 4, 3)] {
            let pts = latin_hypercube(n, d, seed);
            assert_eq!(pts.len(), n);
            for j in 0..d {
                let mut hit = vec![0; n];
                for p in &pts {
                    assert!((0.0..1.0).contains(&p[j]));
                    hit[(p[j] * n as f64).floor() as usize] += 1;
                }
                assert!(hit.iter().all(|&h| h == 1), "dimension {j}: {hit:?}");
            }
        }
        assert_eq!(latin_hypercube(8, 2, 5), latin_hypercube(8, 2, 5));
        assert_ne!(latin_hypercube(8, 2, 5), latin_hypercube(8, 2, 6));
    }

    #[test]
    fn monte_carlo_is_seeded_and_not_stratified_by_construction() {
        let a = monte_carlo(200, 2, 11);
        assert_eq!(a, monte_carlo(200, 2, 11));
        assert!(a.iter().flatten().all(|u| (0.0..1.0).contains(u)));
        let mean = a.iter().map(|p| p[0]).sum::<f64>() / 200.0;
        assert!((mean - 0.5).abs() < 0.07, "{mean}");
    }

    #[test]
    fn product_first_axis_slowest() {
        assert_eq!(product(&[2, 3]), vec![vec![0, 0], vec![0, 1], vec![0, 2], vec![1, 0], vec![1, 1], vec![1, 2]]);
        assert_eq!(product(&[]), vec![Vec::<usize>::new()]);
    }
}
