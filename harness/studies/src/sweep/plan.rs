//! The plan: every variant of a sweep, with its index and its overrides,
//! written to DIR/plan.json before anything runs. The local runner, the Dask
//! package (python/harvest_sweep) and the collector all read it.

use super::design::{self, Kind, Levels, Range};
use harness_system::scenario::{Overrides, Scenario};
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

    pub fn read(dir: &Path) -> Result<Plan, String> {
        let path = dir.join(PLAN_FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
        let plan: Plan = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        if plan.version != 1 {
            return Err(format!("{}: plan version {} (this harness reads 1)", path.display(), plan.version));
        }
        Ok(plan)
    }

    pub fn write(&self, dir: &Path) -> Result<(), String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
        let path = dir.join(PLAN_FILE);
        let text = serde_json::to_string_pretty(self).map_err(|e| e.to_string())? + "\n";
        super::write_atomic(&path, text.as_bytes())
    }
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

/// Reads the scenario (every name resolved), checks each axis against the
/// FMUs' model descriptions, and lists the variants.
pub fn make(req: &Request) -> Result<Plan, String> {
    let scenario_abs =
        std::fs::canonicalize(&req.scenario).map_err(|e| format!("{}: cannot read: {e}", req.scenario.display()))?;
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
            let abs = std::fs::canonicalize(f).map_err(|e| format!("--swap {}={f}: {e}", a.name))?;
            if !abs.is_file() {
                return Err(format!("--swap {}={f}: not a file", a.name));
            }
            abs_list.push(abs.display().to_string());
        }
        swap_abs.push(abs_list);
    }
    let kind = match (req.design, req.samples) {
        (None, None) | (Some(Kind::Grid), None) => Kind::Grid,
        (None, Some(_)) => Kind::Lhs,
        (Some(Kind::Grid), Some(_)) => return Err("--samples is for --design lhs or mc, not grid".into()),
        (Some(k), Some(_)) => k,
        (Some(k), None) => {
            let name = if k == Kind::Lhs { "lhs" } else { "mc" };
            return Err(format!("--design {name} needs --samples N"));
        }
    };
    if req.samples == Some(0) {
        return Err("--samples must be at least 1".into());
    }
    if kind == Kind::Grid {
        if let Some(r) = ranges.iter().find(|r| r.n.is_none()) {
            return Err(format!("--vary {}: a grid needs the number of points, {}=lo..hi:n", r.name, r.name));
        }
    } else if ranges.is_empty() {
        return Err("--samples needs at least one --vary inst.param=lo..hi to sample".into());
    }
    let mut names: Vec<&str> = ranges.iter().map(|r| r.name.as_str()).collect();
    names.extend(levels.iter().map(|l| l.name.as_str()));
    for (k, n) in names.iter().enumerate() {
        if names[..k].contains(n) || req.base.set.iter().any(|s| s.split_once('=').is_some_and(|(l, _)| l.trim() == *n))
        {
            return Err(format!("{n} is on two axes (or an axis and --set)"));
        }
    }
    if !(req.timeout > 0.0) {
        return Err(format!("--timeout {}: must be a positive number of seconds", req.timeout));
    }

    // The scenario with the base overrides: every name in it resolved.
    let overrides =
        Overrides { set: req.base.set.clone(), stop: req.base.stop, step: req.base.step, ..Default::default() };
    let s = Scenario::load(&scenario_abs, &overrides).map_err(|e| e.to_string())?;
    let check = |name: &str, real: bool, flag: &str| -> Result<(), String> {
        let (inst, var) = name.split_once('.').expect("checked by the parser");
        let i = s.instances.iter().find(|x| x.name == inst).ok_or_else(|| {
            let known: Vec<&str> = s.instances.iter().map(|x| x.name.as_str()).collect();
            format!("{flag} {name}: {}: no instance '{inst}' (instances: {})", req.scenario.display(), known.join(", "))
        })?;
        let v = i
            .fmu
            .variable(var)
            .ok_or_else(|| format!("{flag} {name}: {inst} ({}) has no variable '{var}'", i.fmu_path.display()))?;
        if !matches!(v.causality, Causality::Parameter | Causality::Input) {
            return Err(format!(
                "{flag} {name}: '{var}' is a {:?} variable; only parameters and inputs take start values",
                v.causality
            ));
        }
        if real && v.kind.base_type() != BaseType::Real {
            return Err(format!(
                "{flag} {name}: '{var}' is {:?}; a range is for a Real (use --levels for other types)",
                v.kind.base_type()
            ));
        }
        Ok(())
    };
    for r in &ranges {
        check(&r.name, true, "--vary")?;
    }
    for l in &levels {
        check(&l.name, false, if l.name.ends_with(".seed") { "--seeds/--levels" } else { "--levels" })?;
    }
    for a in &swaps {
        if !s.instances.iter().any(|x| x.name == a.name) {
            let known: Vec<&str> = s.instances.iter().map(|x| x.name.as_str()).collect();
            return Err(format!("--swap {}=...: no instance '{}' (instances: {})", a.name, a.name, known.join(", ")));
        }
    }
    let instances: Vec<(String, String)> = s
        .instances
        .iter()
        .map(|i| {
            let p = std::fs::canonicalize(&i.fmu_path).unwrap_or_else(|_| i.fmu_path.clone());
            (i.name.clone(), p.display().to_string())
        })
        .collect();
    drop(s);

    // Axes: the ranges, the levels, the swaps; in that order, as given.
    let mut axes: Vec<Axis> =
        ranges.iter().map(|r| Axis { column: r.name.clone(), kind: "range".into(), scale: Some(r.scale) }).collect();
    axes.extend(levels.iter().map(|l| Axis { column: l.name.clone(), kind: "levels".into(), scale: None }));
    axes.extend(swaps.iter().map(|a| Axis { column: format!("swap:{}", a.name), kind: "swap".into(), scale: None }));
    let discrete: Vec<&Levels> = levels.iter().chain(&swaps).collect();

    // The continuous part: grid points, or samples of the unit cube mapped.
    let continuous: Vec<Vec<f64>> = match kind {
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
            unit.into_iter().map(|u| u.iter().zip(&ranges).map(|(u, r)| design::at(r, *u)).collect()).collect()
        }
    };
    let combos = design::product(&discrete.iter().map(|l| l.values.len()).collect::<Vec<_>>());
    let total = continuous.len() * combos.len();
    if total > 1_000_000 {
        return Err(format!("the design has {total} variants; at most 1000000"));
    }
    let mut variants = Vec::with_capacity(total);
    for c in &continuous {
        for ks in &combos {
            let index = variants.len();
            let mut set: Vec<String> =
                ranges.iter().zip(c).map(|(r, x)| format!("{}={}", r.name, real_text(*x))).collect();
            let mut swap = Vec::new();
            let mut inputs: Vec<Input> = c.iter().map(|x| Input::Number(*x)).collect();
            for (j, (l, &k)) in discrete.iter().zip(ks).enumerate() {
                let value = &l.values[k];
                if l.swap {
                    swap.push(format!("{}={}", l.name, swap_abs[j - levels.len()][k]));
                } else {
                    set.push(format!("{}={value}", l.name));
                }
                inputs.push(Input::Text(value.clone()));
            }
            variants.push(Variant { index, dir: variant_dir(index), set, swap, inputs });
        }
    }
    // The FMU files: the instances' and the swaps', each once, with unique keys.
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
        axes,
        fmus,
        variants,
        pareto: req.pareto.clone(),
        timeout: req.timeout,
    })
}

pub fn variant_dir(index: usize) -> String {
    format!("variants/{index:04}")
}
