//! `harness sweep`: design studies. A design (grid, Latin hypercube, Monte
//! Carlo; levels, road seeds, FMU swaps) is written as a plan (DIR/plan.json),
//! each variant runs as a child process into DIR/variants/NNNN/, and one
//! collector builds the table (CSV, Parquet), the plots and the Pareto front
//! from the variants' records in plan order. See docs/sweeps.md.

pub mod design;
pub mod parquet_out;
pub mod plan;
pub mod plot;
pub mod runner;
pub mod table;

use std::path::{Path, PathBuf};

/// What `harness sweep` is asked to do (the command line parses into it).
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// A scenario (.toml) to sweep, or the folder of a plan already written
    /// (runs what is missing, then collects).
    pub target: PathBuf,
    /// A Real over a range: inst.param=lo..hi:n (a grid of n points), with
    /// :log for even spacing in the logarithm; with --samples, lo..hi[:log].
    pub vary: Vec<String>,
    /// Discrete levels: inst.var=a,b,c (as --set takes them: numbers,
    /// enumeration items) or inst.var=a..b (whole numbers).
    pub levels: Vec<String>,
    /// Road seeds 1..N as an axis (road.seed), or inst.var=N for another instance.
    pub seeds: Option<String>,
    /// Replace an instance's FMU: inst=FILE.fmu. The files given for one
    /// instance are the levels of an axis; one file is a fixed swap.
    pub swap: Vec<String>,
    /// A start value for every variant: inst.var=value.
    pub set: Vec<String>,
    /// Sample the --vary ranges instead of a grid: N points (crossed with the
    /// discrete axes).
    pub samples: Option<usize>,
    /// grid (default without --samples), lhs (default with) or mc.
    pub design: Option<design::Kind>,
    /// Seed of the Latin hypercube / Monte Carlo samples (ChaCha20).
    pub seed: u64,
    /// Stop time [s] of every variant (the harness checks the range).
    pub stop: Option<f64>,
    /// Communication step [s] of every variant.
    pub step: Option<f64>,
    /// Variants run at once (default: the number of cores).
    pub jobs: Option<usize>,
    /// Seconds a variant may take before it is killed (recorded as timeout).
    pub timeout: f64,
    /// Folder for the plan, the variants' runs, table.csv, table.parquet and the plots.
    pub out: PathBuf,
    /// Two figures for the Pareto front, each with the direction that is
    /// better: max:NAME,min:NAME (figure names as in the scenario, or table columns).
    pub pareto: Option<String>,
    /// Write the plan (OUT/plan.json) and stop: for the Dask runner.
    pub plan_only: bool,
    /// Only build the table and plots of the plan folder TARGET from what has run.
    pub collect: bool,
    /// Run variant N of the plan folder TARGET in this process (what each child does).
    pub variant: Option<usize>,
    /// With --variant: take every FMU from this folder by its plan key.
    pub fmus: Option<PathBuf>,
    /// With --variant: read the scenario from this copy.
    pub scenario_file: Option<PathBuf>,
    /// Print less (no line per variant).
    pub quiet: bool,
}

/// Bad input (exit 2) or a failure of the sweep itself (exit 1).
#[derive(Debug)]
pub enum Error {
    BadInput(String),
    Failed(String),
}

impl std::fmt::Display for Error {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Error::BadInput(e) | Error::Failed(e) => f.write_str(e),
        }
    }
}

/// Writes whole or not at all: a temporary file beside, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), String> {
    let tmp = path.with_extension(format!(
        "{}.part",
        path.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_default()
    ));
    std::fs::write(&tmp, bytes).map_err(|e| format!("{}: cannot write: {e}", tmp.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

pub fn main(a: &Options) -> Result<(), Error> {
    if let Some(index) = a.variant {
        return runner::run_variant(&a.target, index, a.fmus.as_deref(), a.scenario_file.as_deref())
            .map_err(Error::Failed);
    }
    if let Some(p) = &a.pareto {
        pareto_syntax(p).map_err(Error::BadInput)?;
    }
    let jobs = match a.jobs {
        Some(0) => return Err(Error::BadInput("--jobs must be at least 1".into())),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let (dir, mut plan) = if a.target.is_dir() {
        let designed = !(a.vary.is_empty() && a.levels.is_empty() && a.seeds.is_none() && a.swap.is_empty())
            || a.samples.is_some()
            || !a.set.is_empty()
            || a.stop.is_some()
            || a.step.is_some();
        if designed {
            return Err(Error::BadInput(format!(
                "{} is a plan folder: the design is in its plan.json (give the scenario to design a new sweep)",
                a.target.display()
            )));
        }
        (a.target.clone(), plan::Plan::read(&a.target).map_err(Error::BadInput)?)
    } else {
        if a.collect {
            return Err(Error::BadInput(format!("--collect takes a plan folder; {} is not one", a.target.display())));
        }
        let req = plan::Request {
            scenario: a.target.clone(),
            vary: a.vary.clone(),
            levels: a.levels.clone(),
            seeds: a.seeds.clone(),
            swap: a.swap.clone(),
            base: plan::Base { set: a.set.clone(), stop: a.stop, step: a.step },
            samples: a.samples,
            design: a.design,
            seed: a.seed,
            pareto: a.pareto.clone(),
            timeout: a.timeout,
        };
        let p = plan::make(&req).map_err(Error::BadInput)?;
        if let Ok(old) = plan::Plan::read(&a.out) {
            if !old.same_design(&p) {
                return Err(Error::BadInput(format!(
                    "{} holds another sweep's plan; give another --out, or delete the folder",
                    a.out.join(plan::PLAN_FILE).display()
                )));
            }
        }
        p.write(&a.out).map_err(Error::Failed)?;
        if !a.quiet {
            eprintln!("sweep: {} variants, plan in {}", p.variants.len(), a.out.join(plan::PLAN_FILE).display());
        }
        (a.out.clone(), p)
    };
    if a.pareto.is_some() {
        plan.pareto = a.pareto.clone();
    }
    if a.plan_only {
        return Ok(());
    }
    if !a.collect {
        let exe = std::env::current_exe().map_err(|e| Error::Failed(format!("cannot find this program: {e}")))?;
        let o = runner::run_plan(&dir, &plan, jobs, &exe, a.quiet).map_err(Error::Failed)?;
        if !a.quiet {
            eprintln!("sweep: ran {} variants ({} failed), {} had finished before", o.ran, o.failed, o.skipped);
        }
    }
    let t = collect_and_write(&dir, &plan)?;
    print!("{}", report(&dir, &t));
    Ok(())
}

/// `max:NAME,min:NAME` as text (the names are checked against the table).
pub fn pareto_syntax(text: &str) -> Result<Vec<(bool, String)>, String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 2 {
        return Err(format!("--pareto {text}: expected two figures, max:NAME,min:NAME"));
    }
    parts
        .iter()
        .map(|p| {
            let (dir, name) = p
                .split_once(':')
                .ok_or_else(|| format!("--pareto {text}: '{p}' needs its direction, max:NAME or min:NAME"))?;
            match dir.trim() {
                "max" => Ok((true, name.trim().to_string())),
                "min" => Ok((false, name.trim().to_string())),
                d => Err(format!("--pareto {text}: '{d}' is not max or min")),
            }
        })
        .collect()
}

/// A Pareto objective: a table column and whether more is better.
pub fn parse_pareto(text: &str, t: &table::Table) -> Result<[(usize, bool); 2], String> {
    let mut out = [(0, true); 2];
    for (k, (more, name)) in pareto_syntax(text)?.into_iter().enumerate() {
        let c = t
            .column(name.trim())
            .filter(|&c| matches!(t.columns[c].role, table::Role::Figure | table::Role::Ledger | table::Role::Input));
        let c = c.ok_or_else(|| {
            let known: Vec<&str> = t
                .columns
                .iter()
                .filter(|c| matches!(c.role, table::Role::Figure | table::Role::Ledger))
                .map(|c| c.key.as_str())
                .collect();
            format!("--pareto {text}: no figure '{name}' in the table (figures: {})", known.join(", "))
        })?;
        out[k] = (c, more);
    }
    Ok(out)
}

/// The rows (indices into t.rows) on the Pareto front: finished, both values
/// finite, and no other row at least as good in both and better in one.
pub fn pareto_front(t: &table::Table, obj: [(usize, bool); 2]) -> Vec<usize> {
    let value = |k: usize, (c, more): (usize, bool)| -> Option<f64> {
        let row = &t.rows[k];
        if row[1] != table::Cell::Text("ok".into()) {
            return None;
        }
        let x = row[c].number().filter(|x| x.is_finite())?;
        Some(if more { x } else { -x })
    };
    let pts: Vec<(usize, f64, f64)> =
        (0..t.rows.len()).filter_map(|k| Some((k, value(k, obj[0])?, value(k, obj[1])?))).collect();
    pts.iter()
        .filter(|(_, a, b)| !pts.iter().any(|(_, c, d)| c >= a && d >= b && (c > a || d > b)))
        .map(|p| p.0)
        .collect()
}

/// DIR/table.csv, table.parquet, plots/, and with a Pareto request pareto.csv
/// and plots/pareto.png. Every file is written whole (rename).
pub fn collect_and_write(dir: &Path, plan: &plan::Plan) -> Result<table::Table, Error> {
    let t = table::collect(dir, plan);
    write_atomic(&dir.join("table.csv"), &table::csv_bytes(&t).map_err(Error::Failed)?).map_err(Error::Failed)?;
    write_atomic(&dir.join("table.parquet"), &parquet_out::bytes(&t).map_err(Error::Failed)?).map_err(Error::Failed)?;
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots).map_err(|e| Error::Failed(format!("{}: {e}", plots.display())))?;
    let log: Vec<String> =
        plan.ranges.iter().filter(|r| r.scale == design::Scale::Log).map(|r| r.name.clone()).collect();
    if let Err(e) = plot::figures_against_inputs(&plots, &t, &log) {
        eprintln!("harness: no sweep plots: {e}");
    }
    if let Some(p) = &plan.pareto {
        let obj = parse_pareto(p, &t).map_err(Error::BadInput)?;
        let front = pareto_front(&t, obj);
        let sub = table::subset(&t, &front);
        write_atomic(&dir.join("pareto.csv"), &table::csv_bytes(&sub).map_err(Error::Failed)?)
            .map_err(Error::Failed)?;
        let title = format!(
            "Pareto front: {} {}, {} {}",
            if obj[0].1 { "max" } else { "min" },
            t.columns[obj[0].0].name,
            if obj[1].1 { "max" } else { "min" },
            t.columns[obj[1].0].name
        );
        if let Err(e) = plot::pareto(&plots.join("pareto.png"), &t, obj[0].0, obj[1].0, &front, &title) {
            eprintln!("harness: no Pareto plot: {e}");
        }
    }
    Ok(t)
}

fn report(dir: &Path, t: &table::Table) -> String {
    let mut s = format!(
        "sweep: {} variants: {} ok, {} failed, {} timed out, {} missing\n",
        t.rows.len(),
        t.count("ok"),
        t.count("failed"),
        t.count("timeout"),
        t.count("missing")
    );
    for r in t.rows.iter().filter(|r| r[1] != table::Cell::Text("ok".into())).take(10) {
        let index = r[0].number().unwrap_or(-1.0) as i64;
        s.push_str(&format!("  variant {index:04} {}: {}\n", r[1].text(), r[r.len() - 1].text()));
    }
    s.push_str(&format!("table in {} (and table.parquet, plots/)\n", dir.join("table.csv").display()));
    s
}
