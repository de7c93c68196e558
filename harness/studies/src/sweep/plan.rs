//! The plan: every variant of a sweep, with its index and its overrides,
//! written to DIR/plan.json before anything runs. The local runner, the Dask
//! package (python/harvest_sweep) and the collector all read it.

use super::design::{self, DesignError, Kind, Levels, Range};
use super::WriteError;
use harness_system::assignment::Assignment;
use harness_system::scenario::{Overrides, Scenario, ScenarioError};
use harness_system::var_name::VarName;
use model_description::{BaseType, Causality};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const PLAN_FILE: &str = "plan.json";

/// Overrides applied to every variant.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Base {
    pub set: Vec<String>,
    pub stop: Option<f64>,
    pub step: Option<f64>,
}

/// One design axis as the table shows it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Axis {
    /// The table's column: `inst.var`, or `swap:inst` for an FMU swap.
    pub column: String,
    /// `range` (--vary), `levels` (--levels, --seeds) or `swap`.
    pub kind: String,
    /// Ranges: spacing (`linear` or `log`); the plots use a log axis for `log`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale: Option<design::Scale>,
    /// The swept variable's unit in its FMU's model description (a Real's
    /// `unit`, as the values are given); empty for none, a swap, a level of
    /// an Integer or an enumeration. Into table.units.csv and the page.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub unit: String,
}

/// An input of a variant: a number or a text (an enumeration item, a file).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Input {
    Number(f64),
    Text(String),
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    pub index: usize,
    /// Relative to the plan's folder: variants/NNNN.
    pub dir: String,
    /// `inst.var=value`, after the base's.
    pub set: Vec<String>,
    /// `inst=/absolute/FILE.fmu`.
    pub swap: Vec<String>,
    /// One per axis, in the axes' order.
    pub inputs: Vec<Input>,
}

/// An FMU the plan uses (the scenario's instances and the swaps): what the
/// Dask package ships to each worker once. `key` is a unique file name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FmuFile {
    pub key: String,
    pub path: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub version: u32,
    /// Absolute path of the scenario file.
    pub scenario: String,
    /// The scenario's instances and their FMUs (absolute), before any swap.
    pub instances: Vec<(String, String)>,
    pub base: Base,
    pub design: Kind,
    pub samples: Option<usize>,
    pub seed: u64,
    pub ranges: Vec<Range>,
    pub levels: Vec<Levels>,
    pub axes: Vec<Axis>,
    pub fmus: Vec<FmuFile>,
    pub variants: Vec<Variant>,
    /// The collector's defaults: Pareto figures (`max:NAME,min:NAME`).
    pub pareto: Option<String>,
    /// Seconds a variant may run before it is killed and recorded as timed out.
    pub timeout: f64,
}

impl Plan {
    /// The same variants (what resuming needs), whatever the collector's options.
    pub fn same_design(&self, other: &Plan) -> bool {
        self.scenario == other.scenario
            && self.base == other.base
            && self.variants == other.variants
            && self.axes == other.axes
    }

    pub fn read(dir: &Path) -> Result<Plan, PlanError> {
        let path = dir.join(PLAN_FILE);
        let text = std::fs::read_to_string(&path).map_err(|source| PlanError::Read { path: path.clone(), source })?;
        let plan: Plan =
            serde_json::from_str(&text).map_err(|source| PlanError::Json { path: path.clone(), source })?;
        if plan.version != 1 {
            return Err(PlanError::Version { path, version: plan.version });
        }
        Ok(plan)
    }

    pub fn write(&self, dir: &Path) -> Result<(), PlanError> {
        std::fs::create_dir_all(dir).map_err(|source| PlanError::Create { path: dir.to_path_buf(), source })?;
        let path = dir.join(PLAN_FILE);
        let text = serde_json::to_string_pretty(self).map_err(PlanError::Serialize)? + "\n";
        Ok(super::write_atomic(&path, text.as_bytes())?)
    }
}

/// Why a plan could not be read, written or made.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// plan.json, or the scenario.
    #[error("{path}: cannot read: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: {source}")]
    Json { path: PathBuf, source: serde_json::Error },
    #[error("{path}: plan version {version} (this harness reads 1)")]
    Version { path: PathBuf, version: u32 },
    #[error("{path}: cannot create: {source}")]
    Create { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Serialize(serde_json::Error),
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error(transparent)]
    Design(#[from] DesignError),
    #[error("--swap {instance}={file}: {source}")]
    SwapFile { instance: String, file: String, source: std::io::Error },
    #[error("--swap {instance}={file}: not a file")]
    SwapNotAFile { instance: String, file: String },
    #[error("--samples is for --design lhs or mc, not grid")]
    SamplesOnGrid,
    #[error("--design {0} needs --samples N")]
    NoSamples(&'static str),
    #[error("--samples must be at least 1")]
    ZeroSamples,
    #[error("--vary {0}: a grid needs the number of points, {0}=lo..hi:n")]
    GridPoints(String),
    #[error("--samples needs at least one --vary inst.param=lo..hi to sample")]
    NothingToSample,
    #[error("{0} is on two axes (or an axis and --set)")]
    TwoAxes(String),
    #[error("--timeout {0}: must be a positive number of seconds")]
    Timeout(f64),
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error("{flag} {name}: {problem}")]
    Axis { flag: &'static str, name: String, problem: AxisProblem },
    #[error("--swap {0}=...: no instance '{0}' (instances: {1})")]
    SwapInstance(String, String),
    #[error("the design has {0} variants; at most 1000000")]
    TooMany(usize),
}

/// Why an axis names no variable a variant can set.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum AxisProblem {
    #[error("{scenario}: no instance '{instance}' (instances: {known})")]
    NoInstance { scenario: PathBuf, instance: String, known: String },
    #[error("{instance} ({fmu}) has no variable '{variable}'")]
    NoVariable { instance: String, fmu: PathBuf, variable: String },
    #[error("'{variable}' is a {causality:?} variable; only parameters and inputs take start values")]
    NotSettable { variable: String, causality: Causality },
    #[error("'{variable}' is {ty:?}; a range is for a Real (use --levels for other types)")]
    NotReal { variable: String, ty: BaseType },
}

/// What the command line asks for.
#[derive(Debug, Clone, Default)]
pub struct Request {
    pub scenario: PathBuf,
    pub vary: Vec<String>,
    pub levels: Vec<String>,
    pub seeds: Option<String>,
    pub swap: Vec<String>,
    pub base: Base,
    pub samples: Option<usize>,
    pub design: Option<Kind>,
    pub seed: u64,
    pub pareto: Option<String>,
    pub timeout: f64,
}

/// Shortest text that reads back as the same f64 (`{:?}` keeps a `.0` or an
/// exponent, so `--set` reads it as a Real).
pub fn real_text(x: f64) -> String {
    format!("{x:?}")
}

/// The axes of a request: ranges, levels (and seeds), swaps (the files as
/// typed, and absolute).
struct Axes {
    ranges: Vec<Range>,
    levels: Vec<Levels>,
    swaps: Vec<Levels>,
    swap_abs: Vec<Vec<String>>,
}

impl Axes {
    fn of(req: &Request) -> Result<Axes, PlanError> {
        let ranges: Vec<Range> = req.vary.iter().map(|v| design::parse_range(v)).collect::<Result<_, _>>()?;
        let mut levels: Vec<Levels> = req.levels.iter().map(|v| design::parse_levels(v)).collect::<Result<_, _>>()?;
        if let Some(s) = &req.seeds {
            levels.push(design::parse_seeds(s)?);
        }
        let swaps = design::parse_swaps(&req.swap)?;
        // The files as typed (the table's inputs) and absolute (the runs').
        let mut swap_abs: Vec<Vec<String>> = Vec::new();
        for a in &swaps {
            let mut abs_list = Vec::new();
            for f in &a.values {
                let abs = std::fs::canonicalize(f).map_err(|source| PlanError::SwapFile {
                    instance: a.name.clone(),
                    file: f.clone(),
                    source,
                })?;
                if !abs.is_file() {
                    return Err(PlanError::SwapNotAFile { instance: a.name.clone(), file: f.clone() });
                }
                abs_list.push(abs.display().to_string());
            }
            swap_abs.push(abs_list);
        }
        Ok(Axes { ranges, levels, swaps, swap_abs })
    }

    /// The axes as the table shows them: the ranges, the levels, the swaps;
    /// in that order, as given.
    /// The table's axes; `units` the unit of each swept variable that has one.
    fn table_axes(&self, units: &[(String, String)]) -> Vec<Axis> {
        let unit = |name: &str| units.iter().find(|(n, _)| n == name).map(|(_, u)| u.clone()).unwrap_or_default();
        let mut axes: Vec<Axis> = self
            .ranges
            .iter()
            .map(|r| Axis { column: r.name.clone(), kind: "range".into(), scale: Some(r.scale), unit: unit(&r.name) })
            .collect();
        axes.extend(self.levels.iter().map(|l| Axis {
            column: l.name.clone(),
            kind: "levels".into(),
            scale: None,
            unit: unit(&l.name),
        }));
        axes.extend(self.swaps.iter().map(|a| Axis {
            column: format!("swap:{}", a.name),
            kind: "swap".into(),
            scale: None,
            unit: String::new(),
        }));
        axes
    }
}

/// Grid, Latin hypercube or Monte Carlo, from --design and --samples.
fn design_kind(req: &Request, ranges: &[Range]) -> Result<Kind, PlanError> {
    let kind = match (req.design, req.samples) {
        (None, None) | (Some(Kind::Grid), None) => Kind::Grid,
        (None, Some(_)) => Kind::Lhs,
        (Some(Kind::Grid), Some(_)) => return Err(PlanError::SamplesOnGrid),
        (Some(k), Some(_)) => k,
        (Some(k), None) => return Err(PlanError::NoSamples(if k == Kind::Lhs { "lhs" } else { "mc" })),
    };
    if req.samples == Some(0) {
        return Err(PlanError::ZeroSamples);
    }
    if kind == Kind::Grid {
        if let Some(r) = ranges.iter().find(|r| r.n.is_none()) {
            return Err(PlanError::GridPoints(r.name.clone()));
        }
    } else if ranges.is_empty() {
        return Err(PlanError::NothingToSample);
    }
    Ok(kind)
}

/// Each name on one axis at most, and not also in --set.
fn check_names(req: &Request, axes: &Axes) -> Result<(), PlanError> {
    let mut names: Vec<&str> = axes.ranges.iter().map(|r| r.name.as_str()).collect();
    names.extend(axes.levels.iter().map(|l| l.name.as_str()));
    let set = |n: &str| {
        req.base.set.iter().any(|s| Assignment::parse("--set", "inst.var=value", s).is_ok_and(|a| a.target == n))
    };
    for (k, n) in names.iter().enumerate() {
        if names[..k].contains(n) || set(n) {
            return Err(PlanError::TwoAxes(n.to_string()));
        }
    }
    Ok(())
}

/// Axis `name` (`inst.var`, checked by the parser) is a parameter or input
/// of the scenario `s`; a Real if `real`. Returns its unit (empty for none).
fn check_axis(req: &Request, s: &Scenario, name: &str, real: bool, flag: &'static str) -> Result<String, PlanError> {
    let VarName { instance: inst, variable: var } = VarName::parse(name).expect("checked by the parser");
    let axis = |problem| PlanError::Axis { flag, name: name.to_string(), problem };
    let i = s.instances.iter().find(|x| x.name == inst).ok_or_else(|| {
        let known: Vec<&str> = s.instances.iter().map(|x| x.name.as_str()).collect();
        axis(AxisProblem::NoInstance {
            scenario: req.scenario.clone(),
            instance: inst.clone(),
            known: known.join(", "),
        })
    })?;
    let Some(v) = i.fmu.variable(&var) else {
        return Err(axis(AxisProblem::NoVariable { instance: inst, fmu: i.fmu_path.clone(), variable: var }));
    };
    if !matches!(v.causality, Causality::Parameter | Causality::Input) {
        return Err(axis(AxisProblem::NotSettable { variable: var, causality: v.causality }));
    }
    if real && v.kind.base_type() != BaseType::Real {
        return Err(axis(AxisProblem::NotReal { variable: var, ty: v.kind.base_type() }));
    }
    Ok(i.fmu.description.real_unit(&var).unwrap_or_default().to_string())
}

/// An instance and its FMU (absolute), or an axis and its unit.
type Pairs = Vec<(String, String)>;

/// Reads the scenario with the base overrides (every name in it resolved),
/// checks each axis against it, and returns its instances and their FMUs
/// (absolute), and each axis's unit.
fn check_scenario(req: &Request, scenario: &Path, axes: &Axes) -> Result<(Pairs, Pairs), PlanError> {
    let overrides =
        Overrides { set: req.base.set.clone(), stop: req.base.stop, step: req.base.step, ..Default::default() };
    let s = Scenario::load(scenario, &overrides)?;
    let mut units = Vec::new();
    for r in &axes.ranges {
        units.push((r.name.clone(), check_axis(req, &s, &r.name, true, "--vary")?));
    }
    for l in &axes.levels {
        let flag = if l.name.ends_with(".seed") { "--seeds/--levels" } else { "--levels" };
        units.push((l.name.clone(), check_axis(req, &s, &l.name, false, flag)?));
    }
    for a in &axes.swaps {
        if !s.instances.iter().any(|x| x.name == a.name) {
            let known: Vec<&str> = s.instances.iter().map(|x| x.name.as_str()).collect();
            return Err(PlanError::SwapInstance(a.name.clone(), known.join(", ")));
        }
    }
    let instances = s
        .instances
        .iter()
        .map(|i| {
            let p = std::fs::canonicalize(&i.fmu_path).unwrap_or_else(|_| i.fmu_path.clone());
            (i.name.clone(), p.display().to_string())
        })
        .collect();
    Ok((instances, units))
}

/// The continuous part of the design: grid points, or samples of the unit
/// cube mapped onto the ranges.
fn continuous(req: &Request, kind: Kind, ranges: &[Range]) -> Vec<Vec<f64>> {
    match kind {
        Kind::Grid => {
            let points: Vec<Vec<f64>> = ranges.iter().map(design::grid_points).collect();
            design::product(&points.iter().map(Vec::len).collect::<Vec<_>>())
                .into_iter()
                .map(|ks| ks.iter().enumerate().map(|(j, &k)| points[j][k]).collect())
                .collect()
        }
        Kind::Lhs | Kind::Mc => {
            let n = req.samples.expect("checked");
            let unit = if kind == Kind::Lhs {
                design::latin_hypercube(n, ranges.len(), req.seed)
            } else {
                design::monte_carlo(n, ranges.len(), req.seed)
            };
            unit.into_iter().map(|u| u.iter().zip(ranges).map(|(u, r)| design::at(r, *u)).collect()).collect()
        }
    }
}

/// Every variant: each point of the continuous part crossed with every
/// combination of the discrete axes' levels.
fn variants(axes: &Axes, continuous: &[Vec<f64>]) -> Result<Vec<Variant>, PlanError> {
    let discrete: Vec<&Levels> = axes.levels.iter().chain(&axes.swaps).collect();
    let combos = design::product(&discrete.iter().map(|l| l.values.len()).collect::<Vec<_>>());
    let total = continuous.len() * combos.len();
    if total > 1_000_000 {
        return Err(PlanError::TooMany(total));
    }
    let mut variants = Vec::with_capacity(total);
    for c in continuous {
        for ks in &combos {
            let index = variants.len();
            let mut set: Vec<String> =
                axes.ranges.iter().zip(c).map(|(r, x)| format!("{}={}", r.name, real_text(*x))).collect();
            let mut swap = Vec::new();
            let mut inputs: Vec<Input> = c.iter().map(|x| Input::Number(*x)).collect();
            for (j, (l, &k)) in discrete.iter().zip(ks).enumerate() {
                let value = &l.values[k];
                if l.swap {
                    swap.push(format!("{}={}", l.name, axes.swap_abs[j - axes.levels.len()][k]));
                } else {
                    set.push(format!("{}={value}", l.name));
                }
                inputs.push(Input::Text(value.clone()));
            }
            variants.push(Variant { index, dir: variant_dir(index), set, swap, inputs });
        }
    }
    Ok(variants)
}

/// The FMU files: the instances' and the swaps', each once, with unique keys.
fn fmu_files(instances: &[(String, String)], swap_abs: &[Vec<String>]) -> Vec<FmuFile> {
    let mut fmus: Vec<FmuFile> = Vec::new();
    for path in instances.iter().map(|(_, p)| p.clone()).chain(swap_abs.iter().flatten().cloned()) {
        if fmus.iter().any(|f| f.path == path) {
            continue;
        }
        let stem = Path::new(&path).file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or("unit.fmu".into());
        let mut key = stem.clone();
        let mut k = 1;
        while fmus.iter().any(|f| f.key == key) {
            key = format!("{k}-{stem}");
            k += 1;
        }
        fmus.push(FmuFile { key, path });
    }
    fmus
}

/// Reads the scenario (every name resolved), checks each axis against the
/// FMUs' model descriptions, and lists the variants.
pub fn make(req: &Request) -> Result<Plan, PlanError> {
    let scenario_abs = std::fs::canonicalize(&req.scenario)
        .map_err(|source| PlanError::Read { path: req.scenario.clone(), source })?;
    let axes = Axes::of(req)?;
    let kind = design_kind(req, &axes.ranges)?;
    check_names(req, &axes)?;
    if !(req.timeout > 0.0) {
        return Err(PlanError::Timeout(req.timeout));
    }
    let (instances, units) = check_scenario(req, &scenario_abs, &axes)?;
    let variants = variants(&axes, &continuous(req, kind, &axes.ranges))?;
    let fmus = fmu_files(&instances, &axes.swap_abs);
    let table_axes = axes.table_axes(&units);
    let Axes { ranges, levels, swaps, .. } = axes;
    Ok(Plan {
        version: 1,
        scenario: scenario_abs.display().to_string(),
        instances,
        base: req.base.clone(),
        design: kind,
        samples: req.samples,
        seed: req.seed,
        ranges,
        levels: levels.into_iter().chain(swaps).collect(),
        axes: table_axes,
        fmus,
        variants,
        pareto: req.pareto.clone(),
        timeout: req.timeout,
    })
}

pub fn variant_dir(index: usize) -> String {
    format!("variants/{index:04}")
}
