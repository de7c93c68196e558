//! `harness`: run scenarios and FMUs, compare designs, inspect and validate FMUs.

use anyhow::Context;
use clap::{Parser, Subcommand};
use harness::master::{Master, RunResult};
use harness::results;
use harness::scenario::{Algorithm, Overrides, Scenario};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Parser)]
#[command(name = "harness", about = "Co-simulation master for FMI 2.0 Co-Simulation FMUs", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario (.toml), an SSP system (.ssp) or a single FMU (.fmu).
    Run {
        /// Scenario file, SSP 1.0 archive (ours or another tool's: docs/ssp.md),
        /// or an FMU to run alone with its DefaultExperiment.
        target: PathBuf,
        /// Folder for results.csv, results.units.csv, summary.json and the plots.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// The recorded signals' files: csv (results.csv), parquet
        /// (results.parquet, each column's unit in its field metadata), or
        /// csv,parquet. results.csv is written as the run goes either way (an
        /// interrupted run leaves it); without csv it is removed once
        /// results.parquet is written.
        #[arg(long, value_enum, value_name = "FORMATS", value_delimiter = ',', default_value = "csv")]
        format: Vec<Format>,
        /// Set a start value: inst.var=value (scenario) or var=value (FMU).
        #[arg(long = "set", value_name = "INST.VAR=VALUE")]
        set: Vec<String>,
        /// Replace an instance's FMU: inst=FILE.fmu.
        #[arg(long = "swap", value_name = "INST=FILE.fmu")]
        swap: Vec<String>,
        /// Stop time [s] (the harness checks the range: -1 is refused by it, not by the parser).
        #[arg(long, allow_negative_numbers = true)]
        stop: Option<f64>,
        /// Communication step [s].
        #[arg(long, allow_negative_numbers = true)]
        step: Option<f64>,
        /// Refuse (fixed step) or stop (adaptive) a run beyond N communication
        /// steps (default 2000000; also experiment.max_steps).
        #[arg(long, value_name = "N", allow_negative_numbers = true, value_parser = max_steps)]
        max_steps: Option<u64>,
        /// Master algorithm (default: the scenario's experiment.algorithm, else gauss-seidel).
        #[arg(long, value_enum)]
        algorithm: Option<Algorithm>,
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
        record: Option<Vec<String>>,
        /// Record a row every SECONDS of simulated time (a whole multiple of
        /// the step; adaptive: the first communication point after each
        /// multiple) instead of at every communication point; the start and
        /// the stop are always recorded (also experiment.output_interval).
        #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
        output_interval: Option<f64>,
        /// Inputs from a CSV table, by fmusim's rules: first column time,
        /// the others named by unconnected inputs (var, or inst.var in a
        /// scenario); continuous Reals interpolated linearly, discrete
        /// inputs step-wise.
        #[arg(long, value_name = "TABLE.csv")]
        input_file: Option<PathBuf>,
        /// Record every output of every instance.
        #[arg(long)]
        record_all: bool,
        /// Run the in-process reference instead: the same Rust unit models
        /// composed into one ODE, without the FMI boundary.
        #[arg(long)]
        reference: bool,
    },
    /// Run a scenario and variants of it, and set their figures side by side.
    Compare {
        /// The base scenario (.toml).
        scenario: PathBuf,
        /// NAME:inst=FILE.fmu[,inst.var=value]... (an instance swapped, or
        /// re-parameterised), or NAME:scenario=FILE.toml[,inst.var=value]...
        /// (another design of the same system)
        #[arg(long = "variant", required = true)]
        variants: Vec<String>,
        /// Folder for each variant's run, compare.json and compare.txt.
        #[arg(long, default_value = "out/compare")]
        out: PathBuf,
        /// Each run's signal files, as `run --format`: csv, parquet or csv,parquet.
        #[arg(long, value_enum, value_name = "FORMATS", value_delimiter = ',', default_value = "csv")]
        format: Vec<Format>,
    },
    /// The measured-data loop: replay a record through a scenario, trace the
    /// residual to an effect, and report the error before and after.
    Diagnose {
        /// The scenario whose model is diagnosed (.toml).
        scenario: PathBuf,
        /// The measured record (CSV: time, then instance.variable columns).
        #[arg(long)]
        measured: PathBuf,
        /// Folder for report.json, report.md, calibrated.toml and the plot.
        #[arg(long, default_value = "out/diagnose")]
        out: PathBuf,
        /// Also re-identify this parameter within bounds: inst.param=lo..hi.
        #[arg(long = "uncertain", value_name = "INST.PARAM=LO..HI")]
        uncertain: Vec<String>,
        /// Worker threads for fitting the candidate effects (at least 1).
        #[arg(long, value_name = "N", default_value_t = 2, value_parser = threads, allow_negative_numbers = true)]
        threads: usize,
        /// Skip this start-up window [s]; 0 says the record starts at rest, as
        /// the model does (default: nothing for a record that starts at rest,
        /// else as long as the model's own transient stays above the noise).
        #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
        skip: Option<f64>,
        /// Search sensor delays up to this [s] (default: a tenth of the
        /// record's dominant period).
        #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
        max_delay: Option<f64>,
    },
    /// A design study: a grid, Latin hypercube or Monte Carlo samples, road
    /// seeds and FMU swaps, run in parallel (child processes), collected into
    /// one table (CSV, Parquet), plots and a Pareto front (docs/sweeps.md).
    Sweep(harness::sweep::SweepArgs),
    /// Write a scenario as an SSP 1.0 archive (SystemStructure.ssd, the FMUs,
    /// the parameter connections resolved) that libcosim, Ecos and fmpy run
    /// (docs/ssp.md).
    ExportSsp {
        /// The scenario to export (SCENARIO.toml).
        scenario: PathBuf,
        /// The archive to write (SYSTEM.ssp).
        #[arg(long)]
        out: PathBuf,
    },
    /// Variables, units and capabilities of an FMU.
    Info {
        /// The FMU (.fmu).
        fmu: PathBuf,
    },
    /// The FMI 2.0 rule check, the archive layout, the exported symbols, and a
    /// dynamic probe of the state machine.
    Validate {
        /// The FMU (.fmu).
        fmu: PathBuf,
        /// Set a start value before the probe's initialization: var=value
        /// (enumerations by number). The FMU state round trips then run with
        /// the unit's options and effects on.
        #[arg(long = "set", value_name = "VAR=VALUE")]
        set: Vec<String>,
    },
    /// Write a copy of one of this project's FMUs whose parameters start at
    /// other values (a calibrated FMU, for any FMI tool).
    Repack {
        /// One of this project's FMUs (.fmu).
        fmu: PathBuf,
        /// var=value (enumerations by item name)
        #[arg(long = "set", value_name = "VAR=VALUE", required = true)]
        set: Vec<String>,
        /// The FMU to write.
        #[arg(long)]
        out: PathBuf,
    },
    #[command(hide = true)]
    Probe { fmu: PathBuf },
}

/// A file format of the recorded signals (`run --format`).
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Format {
    /// results.csv
    Csv,
    /// results.parquet
    Parquet,
}

/// Bad input (exit 2) or a failed simulation (exit 1).
enum Failure {
    BadInput(anyhow::Error),
    Failed(anyhow::Error),
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure::Failed(e.into())
    }
}

fn bad(e: impl Into<anyhow::Error>) -> Failure {
    Failure::BadInput(e.into())
}

/// `--threads N`: a whole number of at least 1.
fn threads(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        Ok(_) => Err("must be at least 1 (the candidates are fitted on N worker threads)".into()),
        Err(_) => Err(format!("'{text}' is not a whole number of threads (at least 1)")),
    }
}

/// `--max-steps N`: a whole number of at least 1.
fn max_steps(text: &str) -> Result<u64, String> {
    match text.trim().parse::<i128>() {
        Ok(n) if n >= 1 && n <= u64::MAX as i128 => Ok(n as u64),
        Ok(n) if n < 1 => Err(format!("{n} steps: must be at least 1")),
        _ => Err(format!("'{text}' is not a whole number of steps (at least 1)")),
    }
}

fn main() {
    harness::fmu::install_logger();
    let cli = Cli::parse();
    if !matches!(cli.command, Command::Probe { .. }) {
        // A probe child is killed by its parent, which removes its folder.
        harness::fmu::install_signal_cleanup();
    }
    let result = match cli.command {
        Command::Run {
            target,
            out,
            format,
            set,
            swap,
            stop,
            step,
            max_steps,
            algorithm,
            record,
            record_all,
            output_interval,
            input_file,
            reference,
        } => {
            let overrides = Overrides {
                set,
                swap,
                start: None,
                stop,
                step,
                algorithm,
                record,
                record_all,
                max_steps,
                output_interval,
                input_file,
            };
            run(&target, &out, &overrides, reference, &format).map(|_| ())
        }
        Command::Compare { scenario, variants, out, format } => compare(&scenario, &variants, &out, &format),
        Command::Diagnose { scenario, measured, out, uncertain, threads, skip, max_delay } => {
            let options = harness::diagnose::Options { uncertain, threads, skip, max_delay, ..Default::default() };
            match harness::diagnose::diagnose(&scenario, &measured, &out, &options) {
                Ok(r) => {
                    print!("{}", harness::diagnose::report::markdown(&r));
                    println!("report in {}", out.join("report.json").display());
                    Ok(())
                }
                Err(e @ harness::diagnose::DiagnoseError::Run(_)) => Err(Failure::Failed(e.into())),
                Err(e) => Err(bad(e)),
            }
        }
        Command::Sweep(args) => harness::sweep::main(&args).map_err(|e| match e {
            harness::sweep::Error::BadInput(e) => bad(anyhow::anyhow!(e)),
            harness::sweep::Error::Failed(e) => Failure::Failed(anyhow::anyhow!(e)),
        }),
        Command::ExportSsp { scenario, out } => export_ssp(&scenario, &out),
        Command::Info { fmu } => {
            harness::fmu::Described::read(&fmu).map_err(bad).map(|f| print!("{}", harness::info::info(&f)))
        }
        Command::Validate { fmu, set } => {
            let report = harness::validate::validate_set(&fmu, harness::validate::Probe::CurrentExe, &set);
            print!("{report}");
            if report.ok() {
                Ok(())
            } else {
                Err(Failure::Failed(anyhow::anyhow!("{} does not validate", fmu.display())))
            }
        }
        Command::Repack { fmu, set, out } => repack(&fmu, &set, &out),
        Command::Probe { fmu } => harness::validate::probe_child(&fmu).map_err(Failure::Failed),
    };
    match result {
        Ok(()) => {}
        Err(Failure::BadInput(e)) => {
            eprintln!("harness: {e:#}");
            std::process::exit(2);
        }
        Err(Failure::Failed(e)) => {
            eprintln!("harness: {e:#}");
            std::process::exit(1);
        }
    }
}

/// `export-ssp`: the scenario as it is loaded, written as an SSP archive.
fn export_ssp(scenario: &Path, out: &Path) -> Result<(), Failure> {
    if scenario.extension().is_some_and(|e| e.eq_ignore_ascii_case("ssp")) {
        return Err(bad(anyhow::anyhow!("{}: export-ssp takes a scenario .toml", scenario.display())));
    }
    let s = Scenario::load(scenario, &Overrides::default()).map_err(bad)?;
    let e = harness::ssp::export(&s, out).map_err(|e| Failure::Failed(anyhow::anyhow!(e)))?;
    println!(
        "{}: {} components, {} connections, {} parameter values, FMUs {}",
        out.display(),
        e.components,
        e.connections,
        e.parameters,
        e.fmus.join(", ")
    );
    Ok(())
}

fn load(target: &Path, overrides: &Overrides) -> Result<Scenario, Failure> {
    if target.extension().is_some_and(|e| e == "fmu") {
        Scenario::single_fmu(target, overrides).map_err(bad)
    } else {
        Scenario::load(target, overrides).map_err(bad)
    }
}

/// Runs with a progress bar that appears when the run takes over a second,
/// writing the recorded rows to `csv` as they come (columns named `names`).
fn simulate(s: &Scenario, csv: &Path, names: &[String]) -> Result<RunResult, Failure> {
    let mut master = Master::new(s)?;
    // Its errors name the file.
    let mut stream = results::CsvStream::create(csv, names)?;
    let started = Instant::now();
    let mut bar: Option<indicatif::ProgressBar> = None;
    let mut last = 0.0;
    let mut sink = |t: f64, row: &[f64]| stream.row(t, row);
    let result = master.run_to(
        |fraction| {
            if fraction - last < 0.002 {
                return;
            }
            last = fraction;
            if bar.is_none() && started.elapsed().as_secs_f64() > 1.0 {
                let b = indicatif::ProgressBar::new(1000);
                b.set_style(
                    indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {percent}% {elapsed} (eta {eta})")
                        .expect("valid template"),
                );
                b.set_message(s.name.clone());
                bar = Some(b);
            }
            if let Some(b) = &bar {
                b.set_position((fraction * 1000.0) as u64);
            }
        },
        Some(&mut sink),
    );
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let mut result = result?;
    stream.finish()?;
    // The run's time includes writing its last rows.
    result.wall_seconds = started.elapsed().as_secs_f64();
    // The figures and plots read the rows back from the file.
    results::read_rows(csv, &mut result).with_context(|| format!("reading {} back", csv.display()))?;
    Ok(result)
}

fn run(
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
        let r = harness::reference::run(&s).map_err(|e| Failure::Failed(anyhow::anyhow!(e)))?;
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
    if let Err(e) = harness::plot::signals(&out.join("signals.png"), &s.name, &csv_result) {
        eprintln!("harness: no plot: {e}");
    }
    if let Err(e) = harness::plot::ledger(&out.join("ledger.png"), &format!("{}: energy per unit", s.name), &r) {
        eprintln!("harness: no ledger plot: {e}");
    }
    print!("{}", results::report(&s, &r, &figures));
    println!("results in {}", out.display());
    Ok((s, r))
}

/// Start values given as var=value, resolved against the FMU's description
/// the way a scenario resolves them, then a calibrated copy.
fn repack(fmu: &Path, set: &[String], out: &Path) -> Result<(), Failure> {
    let overrides = Overrides { set: set.to_vec(), ..Default::default() };
    let s = Scenario::single_fmu(fmu, &overrides).map_err(bad)?;
    let starts: Vec<(String, harness::scenario::StartValue)> = s.instances[0]
        .starts
        .iter()
        .map(|(p, v)| (p.name.split_once('.').map_or(p.name.clone(), |(_, n)| n.to_string()), v.clone()))
        .collect();
    harness::repack::with_start_values(fmu, out, &starts).map_err(|e| bad(anyhow::anyhow!(e)))?;
    println!("wrote {}", out.display());
    Ok(())
}

fn compare(scenario: &Path, variants: &[String], out: &Path, formats: &[Format]) -> Result<(), Failure> {
    let mut rows: Vec<(String, Vec<results::FigureValue>)> = Vec::new();
    let (base, r) = run(scenario, &out.join("base"), &Overrides::default(), false, formats)?;
    rows.push(("base".into(), results::figures(&base, &r)));
    let usage = "expected NAME:inst=FILE.fmu[,inst.var=value]... or NAME:scenario=FILE.toml[,inst.var=value]...";
    for v in variants {
        let (name, spec) = v.split_once(':').ok_or_else(|| bad(anyhow::anyhow!("--variant {v}: {usage}")))?;
        let mut o = Overrides::default();
        // A variant may be another scenario file: another design whose wiring
        // differs (a stack in parallel instead of in series, a beam instead).
        let mut target = scenario.to_path_buf();
        for part in spec.split(',') {
            let (lhs, rhs) =
                part.split_once('=').ok_or_else(|| bad(anyhow::anyhow!("--variant {v}: '{part}': {usage}")))?;
            if lhs == "scenario" {
                target = PathBuf::from(rhs);
            } else if lhs.contains('.') {
                o.set.push(part.to_string());
            } else if rhs.ends_with(".fmu") {
                o.swap.push(part.to_string());
            } else {
                return Err(bad(anyhow::anyhow!("--variant {v}: '{part}': {usage}")));
            }
        }
        let (s, r) = run(&target, &out.join(name), &o, false, formats)?;
        rows.push((name.to_string(), results::figures(&s, &r)));
    }
    // Side by side, figures matched by name (a variant scenario may report
    // figures the base does not, and lack some of its).
    let mut names: Vec<(String, String)> = Vec::new();
    for (_, figs) in &rows {
        for f in figs {
            if !names.iter().any(|(n, _)| n == &f.name) {
                names.push((f.name.clone(), f.unit.clone()));
            }
        }
    }
    let mut table = format!("{:<48}", "figure");
    for (name, _) in &rows {
        table.push_str(&format!(" {name:>14}"));
    }
    table.push('\n');
    for (figure, unit) in &names {
        table.push_str(&format!("{:<48}", format!("{figure} [{unit}]")));
        for (_, figs) in &rows {
            match figs.iter().find(|f| &f.name == figure) {
                Some(f) => table.push_str(&format!(" {:>14.6e}", f.value)),
                None => table.push_str(&format!(" {:>14}", "-")),
            }
        }
        table.push('\n');
    }
    print!("{table}");
    let json: serde_json::Value = rows
        .iter()
        .map(|(n, f)| (n.clone(), serde_json::to_value(f).expect("serializable")))
        .collect::<serde_json::Map<_, _>>()
        .into();
    std::fs::write(out.join("compare.json"), serde_json::to_string_pretty(&json)? + "\n")?;
    std::fs::write(out.join("compare.txt"), &table)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::Cli;
    use clap::CommandFactory;

    /// Every option and argument of every subcommand says what it is for in
    /// `--help` (hidden ones, for the harness's own child processes, aside).
    #[test]
    fn every_option_has_help_text() {
        let mut missing = Vec::new();
        let cli = Cli::command();
        for sub in cli.get_subcommands().filter(|s| !s.is_hide_set()) {
            for arg in sub.get_arguments().filter(|a| !a.is_hide_set()) {
                let id = arg.get_id().as_str();
                if id == "help" || id == "version" {
                    continue;
                }
                if arg.get_help().is_none_or(|h| h.to_string().trim().is_empty()) {
                    missing.push(format!("harness {} {}", sub.get_name(), arg.get_long().unwrap_or(id)));
                }
            }
        }
        assert!(missing.is_empty(), "options without help text: {missing:?}");
        // And the fmusim spellings are there.
        let run = cli.find_subcommand("run").unwrap();
        let longs: Vec<String> = run
            .get_arguments()
            .flat_map(|a| a.get_long().into_iter().chain(a.get_visible_aliases().into_iter().flatten()))
            .map(str::to_string)
            .collect();
        for name in ["output-interval", "input-file", "output-variable", "stop", "step"] {
            assert!(longs.iter().any(|l| l == name), "harness run has no --{name}");
        }
    }
}
