//! `harness sweep`: design studies. A design (grid, Latin hypercube, Monte
//! Carlo; levels, road seeds, FMU swaps) is written as a plan (DIR/plan.json),
//! each variant runs as a child process into DIR/variants/NNNN/, and one
//! collector builds the table (CSV, Parquet), the plots and the Pareto front
//! from the variants' records in plan order. See docs/sweeps.md.

pub mod design;
pub mod html;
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

/// Bad input (exit 2) or a failure of the sweep itself (exit 1), and what
/// went wrong.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    BadInput(Box<SweepError>),
    #[error(transparent)]
    Failed(Box<SweepError>),
}

impl Error {
    fn bad(e: impl Into<SweepError>) -> Error {
        Error::BadInput(Box::new(e.into()))
    }
    fn failed(e: impl Into<SweepError>) -> Error {
        Error::Failed(Box::new(e.into()))
    }
}

/// What went wrong in a sweep.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    #[error(transparent)]
    Plan(#[from] plan::PlanError),
    #[error(transparent)]
    Pareto(#[from] ParetoError),
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error(transparent)]
    Run(#[from] runner::RunError),
    #[error(transparent)]
    Table(#[from] table::TableError),
    #[error("--jobs must be at least 1")]
    NoJobs,
    #[error("{0} is a plan folder: the design is in its plan.json (give the scenario to design a new sweep)")]
    PlanFolder(PathBuf),
    #[error("--collect takes a plan folder; {0} is not one")]
    NotAPlanFolder(PathBuf),
    #[error("{0} holds another sweep's plan; give another --out, or delete the folder")]
    OtherPlan(PathBuf),
    #[error("cannot find this program: {0}")]
    NoProgram(#[source] std::io::Error),
    #[error("{path}: {source}")]
    Plots { path: PathBuf, source: std::io::Error },
}

/// A file that could not be written.
#[derive(Debug, thiserror::Error)]
#[error("{path}: cannot write: {source}")]
pub struct WriteError {
    pub path: PathBuf,
    pub source: std::io::Error,
}

/// Writes whole or not at all: a temporary file beside, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    let tmp = path.with_extension(format!(
        "{}.part",
        path.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_default()
    ));
    std::fs::write(&tmp, bytes).map_err(|source| WriteError { path: tmp.clone(), source })?;
    std::fs::rename(&tmp, path).map_err(|source| WriteError { path: path.to_path_buf(), source })
}

pub fn main(a: &Options) -> Result<(), Error> {
    if let Some(index) = a.variant {
        return runner::run_variant(&a.target, index, a.fmus.as_deref(), a.scenario_file.as_deref())
            .map_err(Error::failed);
    }
    if let Some(p) = &a.pareto {
        pareto_syntax(p).map_err(Error::bad)?;
    }
    let jobs = match a.jobs {
        Some(0) => return Err(Error::bad(SweepError::NoJobs)),
        Some(n) => n,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let (dir, mut plan) =
        if a.target.is_dir() { (a.target.clone(), plan_of_folder(a)?) } else { (a.out.clone(), new_plan(a)?) };
    if a.pareto.is_some() {
        plan.pareto = a.pareto.clone();
    }
    if a.plan_only {
        return Ok(());
    }
    if !a.collect {
        let exe = std::env::current_exe().map_err(|e| Error::failed(SweepError::NoProgram(e)))?;
        let o = runner::run_plan(&dir, &plan, jobs, &exe, a.quiet).map_err(Error::failed)?;
        if !a.quiet {
            eprintln!("sweep: ran {} variants ({} failed), {} had finished before", o.ran, o.failed, o.skipped);
        }
    }
    let t = collect_and_write(&dir, &plan)?;
    print!("{}", report(&dir, &t));
    Ok(())
}

/// The plan of the folder `a.target`, which no design option may change.
fn plan_of_folder(a: &Options) -> Result<plan::Plan, Error> {
    let designed = !(a.vary.is_empty() && a.levels.is_empty() && a.seeds.is_none() && a.swap.is_empty())
        || a.samples.is_some()
        || !a.set.is_empty()
        || a.stop.is_some()
        || a.step.is_some();
    if designed {
        return Err(Error::bad(SweepError::PlanFolder(a.target.clone())));
    }
    plan::Plan::read(&a.target).map_err(Error::bad)
}

/// A new plan of the scenario `a.target`, written to `a.out` (unless the
/// same plan is there: a rerun resumes it).
fn new_plan(a: &Options) -> Result<plan::Plan, Error> {
    if a.collect {
        return Err(Error::bad(SweepError::NotAPlanFolder(a.target.clone())));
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
    let p = plan::make(&req).map_err(Error::bad)?;
    if let Ok(old) = plan::Plan::read(&a.out) {
        if !old.same_design(&p) {
            return Err(Error::bad(SweepError::OtherPlan(a.out.join(plan::PLAN_FILE))));
        }
    }
    p.write(&a.out).map_err(Error::failed)?;
    if !a.quiet {
        eprintln!("sweep: {} variants, plan in {}", p.variants.len(), a.out.join(plan::PLAN_FILE).display());
    }
    Ok(p)
}

/// A `--pareto` that does not read, or names no figure of the table.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ParetoError {
    #[error("--pareto {0}: expected two figures, max:NAME,min:NAME")]
    NotTwo(String),
    #[error("--pareto {text}: '{part}' needs its direction, max:NAME or min:NAME")]
    NoDirection { text: String, part: String },
    #[error("--pareto {text}: '{direction}' is not max or min")]
    Direction { text: String, direction: String },
    #[error("--pareto {text}: no figure '{name}' in the table (figures: {known})")]
    NoFigure { text: String, name: String, known: String },
}

/// `max:NAME,min:NAME` as text (the names are checked against the table).
pub fn pareto_syntax(text: &str) -> Result<Vec<(bool, String)>, ParetoError> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 2 {
        return Err(ParetoError::NotTwo(text.to_string()));
    }
    parts
        .iter()
        .map(|p| {
            let (dir, name) = p
                .split_once(':')
                .ok_or_else(|| ParetoError::NoDirection { text: text.to_string(), part: p.to_string() })?;
            match dir.trim() {
                "max" => Ok((true, name.trim().to_string())),
                "min" => Ok((false, name.trim().to_string())),
                d => Err(ParetoError::Direction { text: text.to_string(), direction: d.to_string() }),
            }
        })
        .collect()
}

/// A Pareto objective: a table column and whether more is better.
pub fn parse_pareto(text: &str, t: &table::Table) -> Result<[(usize, bool); 2], ParetoError> {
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
                .map(|c| c.name.as_str())
                .collect();
            ParetoError::NoFigure { text: text.to_string(), name: name.clone(), known: known.join(", ") }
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

/// DIR/table.csv, table.parquet, plots/, report.html, and with a Pareto
/// request pareto.csv and plots/pareto.png. Every file is written whole (rename).
pub fn collect_and_write(dir: &Path, plan: &plan::Plan) -> Result<table::Table, Error> {
    let t = table::collect(dir, plan);
    write_atomic(&dir.join("table.csv"), &table::csv_bytes(&t).map_err(Error::failed)?).map_err(Error::failed)?;
    write_atomic(&dir.join("table.units.csv"), &table::units_csv_bytes(&t).map_err(Error::failed)?)
        .map_err(Error::failed)?;
    write_atomic(&dir.join("table.parquet"), &parquet_out::bytes(&t).map_err(Error::failed)?).map_err(Error::failed)?;
    let plots = dir.join("plots");
    std::fs::create_dir_all(&plots)
        .map_err(|source| Error::failed(SweepError::Plots { path: plots.clone(), source }))?;
    let log: Vec<String> =
        plan.ranges.iter().filter(|r| r.scale == design::Scale::Log).map(|r| r.name.clone()).collect();
    if let Err(e) = plot::figures_against_inputs(&plots, &t, &log) {
        eprintln!("harness: no sweep plots: {e}");
    }
    let mut pareto = None;
    if let Some(p) = &plan.pareto {
        let obj = parse_pareto(p, &t).map_err(Error::bad)?;
        let front = pareto_front(&t, obj);
        let sub = table::subset(&t, &front);
        write_atomic(&dir.join("pareto.csv"), &table::csv_bytes(&sub).map_err(Error::failed)?)
            .map_err(Error::failed)?;
        let title = format!(
            "Pareto front: {} {}, {} {}",
            if obj[0].1 { "max" } else { "min" },
            t.columns[obj[0].0].label(),
            if obj[1].1 { "max" } else { "min" },
            t.columns[obj[1].0].label()
        );
        if let Err(e) = plot::pareto(&plots.join("pareto.png"), &t, obj[0].0, obj[1].0, &front, &title) {
            eprintln!("harness: no Pareto plot: {e}");
        }
        pareto = Some((front, obj));
    }
    let page = html::page(&t, plan, pareto.as_ref().map(|(f, o)| (f.as_slice(), *o)));
    write_atomic(&dir.join("report.html"), harness_results::html::render(&page).as_bytes()).map_err(Error::failed)?;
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
    s.push_str(&format!("report in {}\n", dir.join("report.html").display()));
    s
}
