//! `harness`: run scenarios and FMUs, compare designs, diagnose records,
//! sweep designs, and inspect, validate and repack FMUs. Each subcommand is
//! a module of `commands`; the exit code is 0, 1 (a run failed) or 2 (bad
//! input).

mod commands;
mod failure;

use clap::{Parser, Subcommand};
use commands::*;

#[derive(Parser)]
#[command(name = "harness", about = "Co-simulation master for FMI 2.0 Co-Simulation FMUs", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario (.toml), an SSP system (.ssp) or a single FMU (.fmu).
    Run(run::Args),
    /// Run a scenario and variants of it, and set their figures side by side.
    Compare(compare::Args),
    /// The measured-data loop: replay a record through a scenario, trace the
    /// residual to an effect, and report the error before and after.
    Diagnose(diagnose::Args),
    /// A design study: a grid, Latin hypercube or Monte Carlo samples, road
    /// seeds and FMU swaps, run in parallel (child processes), collected into
    /// one table (CSV, Parquet), plots and a Pareto front (docs/sweeps.md).
    Sweep(sweep::SweepArgs),
    /// Write a scenario as an SSP 1.0 archive (SystemStructure.ssd, the FMUs,
    /// the parameter connections resolved) that libcosim, Ecos and fmpy run
    /// (docs/ssp.md).
    ExportSsp(export_ssp::Args),
    /// Variables, units and capabilities of an FMU.
    Info(info::Args),
    /// The FMI 2.0 rule check, the archive layout, the exported symbols, and a
    /// dynamic probe of the state machine.
    Validate(validate::Args),
    /// Write a copy of one of this project's FMUs whose parameters start at
    /// other values (a calibrated FMU, for any FMI tool).
    Repack(repack::Args),
    #[command(hide = true)]
    Probe(validate::ProbeArgs),
}

fn main() {
    harness_host::fmu::install_logger();
    let cli = Cli::parse();
    if !matches!(cli.command, Command::Probe(_)) {
        // A probe child is killed by its parent, which removes its folder.
        harness_host::cleanup::install_signal_cleanup();
    }
    let result = match cli.command {
        Command::Run(a) => run::main(a),
        Command::Compare(a) => compare::main(a),
        Command::Diagnose(a) => diagnose::main(a),
        Command::Sweep(a) => sweep::main(a),
        Command::ExportSsp(a) => export_ssp::main(a),
        Command::Info(a) => info::main(a),
        Command::Validate(a) => validate::main(a),
        Command::Repack(a) => repack::main(a),
        Command::Probe(a) => validate::probe(a),
    };
    if let Err(failure) = result {
        eprintln!("harness: {}", failure.message());
        std::process::exit(failure.code());
    }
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
