//! `harness sweep`: its command line, which becomes harness_studies's sweep
//! options.

use crate::failure::{bad, Failure};
use clap::builder::TypedValueParser;
use harness_studies::sweep::{self, design::Kind, Options};
use std::path::PathBuf;

/// The command line of `harness sweep`.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// A scenario (.toml) to sweep, or the folder of a plan already written
    /// (runs what is missing, then collects).
    pub target: PathBuf,
    /// A Real over a range: inst.param=lo..hi:n (a grid of n points), with
    /// :log for even spacing in the logarithm; with --samples, lo..hi[:log].
    #[arg(long = "vary", value_name = "INST.PARAM=LO..HI[:N][:log]")]
    pub vary: Vec<String>,
    /// Discrete levels: inst.var=a,b,c (as --set takes them: numbers,
    /// enumeration items) or inst.var=a..b (whole numbers).
    #[arg(long = "levels", value_name = "INST.VAR=A,B,...")]
    pub levels: Vec<String>,
    /// Road seeds 1..N as an axis (road.seed), or inst.var=N for another instance.
    #[arg(long, value_name = "N|INST.VAR=N")]
    pub seeds: Option<String>,
    /// Replace an instance's FMU: inst=FILE.fmu. The files given for one
    /// instance are the levels of an axis; one file is a fixed swap.
    #[arg(long = "swap", value_name = "INST=FILE.fmu")]
    pub swap: Vec<String>,
    /// A start value for every variant: inst.var=value.
    #[arg(long = "set", value_name = "INST.VAR=VALUE")]
    pub set: Vec<String>,
    /// Sample the --vary ranges instead of a grid: N points (crossed with the
    /// discrete axes).
    #[arg(long, value_name = "N")]
    pub samples: Option<usize>,
    /// grid (default without --samples), lhs (default with) or mc.
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(Kind::NAMES).map(|s| s.parse::<Kind>().expect("one of the names")))]
    pub design: Option<Kind>,
    /// Seed of the Latin hypercube / Monte Carlo samples (ChaCha20).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stop time [s] of every variant (the harness checks the range).
    #[arg(long, allow_negative_numbers = true)]
    pub stop: Option<f64>,
    /// Communication step [s] of every variant.
    #[arg(long, allow_negative_numbers = true)]
    pub step: Option<f64>,
    /// Variants run at once (default: the number of cores).
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Seconds a variant may take before it is killed (recorded as timeout).
    #[arg(long, default_value_t = 1800.0)]
    pub timeout: f64,
    /// Folder for the plan, the variants' runs, table.csv, table.parquet and the plots.
    #[arg(long, default_value = "out/sweep")]
    pub out: PathBuf,
    /// Two figures for the Pareto front, each with the direction that is
    /// better: max:NAME,min:NAME (figure names as in the scenario, or table columns).
    #[arg(long, value_name = "max:FIG_A,min:FIG_B")]
    pub pareto: Option<String>,
    /// Write the plan (OUT/plan.json) and stop: for the Dask runner.
    #[arg(long)]
    pub plan_only: bool,
    /// Only build the table and plots of the plan folder TARGET from what has run.
    #[arg(long)]
    pub collect: bool,
    /// Run variant N of the plan folder TARGET in this process (what each child does).
    #[arg(long, hide = true)]
    pub variant: Option<usize>,
    /// With --variant: take every FMU from this folder by its plan key.
    #[arg(long, hide = true, requires = "variant")]
    pub fmus: Option<PathBuf>,
    /// With --variant: read the scenario from this copy.
    #[arg(long, hide = true, requires = "variant")]
    pub scenario_file: Option<PathBuf>,
    /// Print less (no line per variant).
    #[arg(long)]
    pub quiet: bool,
}

impl From<SweepArgs> for Options {
    fn from(a: SweepArgs) -> Options {
        Options {
            target: a.target,
            vary: a.vary,
            levels: a.levels,
            seeds: a.seeds,
            swap: a.swap,
            set: a.set,
            samples: a.samples,
            design: a.design,
            seed: a.seed,
            stop: a.stop,
            step: a.step,
            jobs: a.jobs,
            timeout: a.timeout,
            out: a.out,
            pareto: a.pareto,
            plan_only: a.plan_only,
            collect: a.collect,
            variant: a.variant,
            fmus: a.fmus,
            scenario_file: a.scenario_file,
            quiet: a.quiet,
        }
    }
}

pub fn main(a: SweepArgs) -> Result<(), Failure> {
    // The errors' texts name their sources already: as messages, so that the
    // chain main prints ({:#}) does not repeat them.
    sweep::main(&a.into()).map_err(|e| match e {
        sweep::Error::BadInput(e) => bad(anyhow::Error::msg(e.to_string())),
        sweep::Error::Failed(e) => Failure::Failed(anyhow::Error::msg(e.to_string())),
    })
}
