//! `harness run`: a scenario, an SSP system or one FMU, run by the master (or
//! by the in-process reference), with its results, figures and plots.

use crate::failure::{self, bad, Failure};
use anyhow::Context;
use clap::builder::TypedValueParser;
use harness_master::{Master, Observer, RunResult};
use harness_results as results;
use harness_system::scenario::{Algorithm, Overrides, Scenario};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Run a scenario (.toml), an SSP system (.ssp) or a single FMU (.fmu).
#[derive(clap::Args)]
pub struct Args {
    /// Scenario file, SSP 1.0 archive (ours or another tool's: docs/ssp.md),
    /// or an FMU to run alone with its DefaultExperiment.
    pub target: PathBuf,
    /// Folder for results.csv, results.units.csv, summary.json, the plots
    /// and report.html.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// The recorded signals' files: csv (results.csv), parquet
    /// (results.parquet, each column's unit in its field metadata), or
    /// csv,parquet. results.csv is written as the run goes either way (an
    /// interrupted run leaves it); without csv it is removed once
    /// results.parquet is written.
    #[arg(long, value_enum, value_name = "FORMATS", value_delimiter = ',', default_value = "csv")]
    pub format: Vec<Format>,
    /// Set a start value: inst.var=value (scenario) or var=value (FMU).
    #[arg(long = "set", value_name = "INST.VAR=VALUE")]
    pub set: Vec<String>,
    /// Replace an instance's FMU: inst=FILE.fmu.
    #[arg(long = "swap", value_name = "INST=FILE.fmu")]
    pub swap: Vec<String>,
    /// Stop time [s] (the harness checks the range: -1 is refused by it, not by the parser).
    #[arg(long, allow_negative_numbers = true)]
    pub stop: Option<f64>,
    /// Communication step [s].
    #[arg(long, allow_negative_numbers = true)]
    pub step: Option<f64>,
    /// Refuse (fixed step) or stop (adaptive) a run beyond N communication
    /// steps (default 2000000; also experiment.max_steps).
    #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = max_steps)]
    pub max_steps: Option<u64>,
    /// Master algorithm (default: the scenario's experiment.algorithm, else
    /// gauss-seidel); one-ode: every instance as Model Exchange, their
    /// states integrated together as one ODE.
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(Algorithm::NAMES).map(|s| s.parse::<Algorithm>().expect("one of the names")))]
    pub algorithm: Option<Algorithm>,
    /// Record these instead of the scenario's list: inst.var,... (a single
    /// FMU: its variable names). Repeatable; fmusim's --output-variable.
    /// A scenario's figures add the columns they are computed from.
    #[arg(
        long,
        visible_alias = "output-variable",
        value_name = "VARS",
        value_delimiter = ',',
        conflicts_with = "record_all"
    )]
    pub record: Option<Vec<String>>,
    /// Record a row every SECONDS of simulated time (a whole multiple of
    /// the step; adaptive: the first communication point after each
    /// multiple) instead of at every communication point; the start and
    /// the stop are always recorded (also experiment.output_interval).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub output_interval: Option<f64>,
    /// Inputs from a CSV table, by fmusim's rules: first column time,
    /// the others named by unconnected inputs (var, or inst.var in a
    /// scenario); continuous Reals interpolated linearly, discrete
    /// inputs step-wise.
    #[arg(long, value_name = "TABLE.csv")]
    pub input_file: Option<PathBuf>,
    /// Record every output of every instance.
    #[arg(long)]
    pub record_all: bool,
    /// A single FMU's interface: co-simulation or model-exchange (stepped
    /// by the harness's integrator). Default: Co-Simulation when the FMU
    /// has it, otherwise Model Exchange. A scenario gives `interface` per
    /// instance.
    #[arg(long, value_name = "KIND", value_parser = clap::builder::PossibleValuesParser::new(["co-simulation", "model-exchange"]).map(|s| harness_host::fmu::Interface::parse(&s).expect("one of the names")))]
    pub interface: Option<harness_host::fmu::Interface>,
    /// Run the in-process reference instead: the same Rust unit models
    /// composed into one ODE, without the FMI boundary.
    #[arg(long)]
    pub reference: bool,
}

/// A file format of the recorded signals (`run --format`).
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// results.csv
    Csv,
    /// results.parquet
    Parquet,
}

fn max_steps(text: &str) -> Result<u64, String> {
    match text.trim().parse::<i128>() {
        Ok(n) if n >= 1 && n <= u64::MAX as i128 => Ok(n as u64),
        Ok(n) if n < 1 => Err(format!("{n} steps: must be at least 1")),
        _ => Err(format!("'{text}' is not a whole number of steps (at least 1)")),
    }
}

pub fn main(a: Args) -> Result<(), Failure> {
    let overrides = Overrides {
        set: a.set,
        swap: a.swap,
        start: None,
        stop: a.stop,
        step: a.step,
        algorithm: a.algorithm,
        record: a.record,
        record_all: a.record_all,
        max_steps: a.max_steps,
        output_interval: a.output_interval,
        input_file: a.input_file,
        interface: a.interface,
    };
    run(&a.target, &a.out, &overrides, a.reference, &a.format).map(|_| ())
}

fn load(target: &Path, overrides: &Overrides) -> Result<Scenario, Failure> {
    if target.extension().is_some_and(|e| e == "fmu") {
        Scenario::single_fmu(target, overrides).map_err(bad)
    } else {
        Scenario::load(target, overrides).map_err(bad)
    }
}

fn simulate(s: &Scenario, csv: &Path, names: &[String]) -> Result<RunResult, Failure> {
    let mut master = Master::new(s).map_err(failure::of_master)?;
    // Its errors name the file.
    let stream = results::CsvStream::create(csv, names)?;
    let mut observer = Progressed { stream, started: Instant::now(), bar: None, last: 0.0, name: s.name.clone() };
    let result = master.run_observed(&mut observer);
    if let Some(b) = observer.bar.take() {
        b.finish_and_clear();
    }
    let mut result = result?;
    observer.stream.finish()?;
    // The run's time includes writing its last rows.
    result.wall_seconds = observer.started.elapsed().as_secs_f64();
    // The figures and plots read the rows back from the file.
    results::read_rows(csv, &mut result).with_context(|| format!("reading {} back", csv.display()))?;
    Ok(result)
}

/// The run's observer: the rows to results.csv, and a progress bar once the
/// run has taken over a second.
struct Progressed {
    stream: results::CsvStream,
    started: Instant,
    bar: Option<indicatif::ProgressBar>,
    /// The fraction last shown.
    last: f64,
    name: String,
}

impl Observer for Progressed {
    fn row(&mut self, t: f64, values: &[f64]) -> std::io::Result<()> {
        self.stream.row(t, values)
    }

    fn progress(&mut self, fraction: f64) {
        if fraction - self.last < 0.002 {
            return;
        }
        self.last = fraction;
        if self.bar.is_none() && self.started.elapsed().as_secs_f64() > 1.0 {
            let b = indicatif::ProgressBar::new(1000);
            b.set_style(
                indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {percent}% {elapsed} (eta {eta})")
                    .expect("valid template"),
            );
            b.set_message(self.name.clone());
            self.bar = Some(b);
        }
        if let Some(b) = &self.bar {
            b.set_position((fraction * 1000.0) as u64);
        }
    }
}

pub fn run(
    target: &Path,
    out: &Path,
    overrides: &Overrides,
    reference: bool,
    formats: &[Format],
) -> Result<(Scenario, RunResult), Failure> {
    let s = load(target, overrides)?;
    if reference && (s.inputs.is_some() || s.experiment.output_interval.is_some()) {
        return Err(bad(anyhow::anyhow!(
            "--reference runs the composed ODE without the master: it takes no --input-file and records at every step (no --output-interval)"
        )));
    }
    // An FMU the master cannot load leaves no results folder behind.
    if !reference {
        harness_master::load_fmus(&s).map_err(failure::of_master)?;
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let csv = out.join("results.csv");
    // One FMU alone: columns are the variables' names, as fmusim writes them.
    let prefix = format!("{}.", s.instances[0].name);
    let single = s.path.extension().is_some_and(|e| e == "fmu");
    let csv_name = |c: &String| if single { c.strip_prefix(&prefix).unwrap_or(c).to_string() } else { c.clone() };
    let columns: Vec<results::Column> =
        s.record.iter().map(|p| results::Column::of(&s, p, &csv_name(&p.name))).collect();
    let names: Vec<String> = columns.iter().map(|c| c.name.clone()).collect();
    let r = if reference {
        let r = harness_reference::run(&s).map_err(|e| Failure::Failed(e.into()))?;
        let mut named = r.clone();
        // The reference records the scenario's list, in its order (reference.rs).
        named.columns = names;
        results::write_csv(&csv, &named).with_context(|| format!("writing {}", csv.display()))?;
        r
    } else {
        simulate(&s, &csv, &names)?
    };
    let units = out.join("results.units.csv");
    results::write_units(&units, &columns)?;
    if formats.contains(&Format::Parquet) {
        results::write_parquet(&out.join("results.parquet"), &columns, &r).map_err(|e| anyhow::anyhow!(e))?;
        if !formats.contains(&Format::Csv) {
            std::fs::remove_file(&csv).with_context(|| format!("removing {}", csv.display()))?;
        }
    }
    let mut csv_result = r.clone();
    csv_result.columns = r.columns.iter().map(csv_name).collect();
    let figures = results::figures(&s, &r);
    results::write_summary(&out.join("summary.json"), &s, &r, &figures, Some(&columns))?;
    let plot_units: Vec<Option<String>> = columns.iter().map(|c| c.unit.clone()).collect();
    if let Err(e) = harness_results::plot::signals(&out.join("signals.png"), &s.name, &csv_result, &plot_units) {
        eprintln!("harness: no plot: {e}");
    }
    if let Err(e) = harness_results::plot::ledger(&out.join("ledger.png"), &format!("{}: energy per unit", s.name), &r)
    {
        eprintln!("harness: no ledger plot: {e}");
    }
    let html = out.join("report.html");
    let page = results::html::run_page(&results::html::RunReport {
        scenario: &s,
        result: &csv_result,
        figures: &figures,
        units: &plot_units,
    });
    results::html::write(&html, &page)?;
    print!("{}", results::report(&s, &r, &figures));
    println!("results in {}", out.display());
    println!("report in {}", html.display());
    Ok((s, r))
}
