//! `harness diagnose`: the measured-data loop on a record.

use crate::failure::{bad, Failure};
use harness_studies::diagnose;
use std::path::PathBuf;

/// The measured-data loop: replay a record through a scenario, trace the
/// residual to an effect, and report the error before and after.
#[derive(clap::Args)]
pub struct Args {
    /// The scenario whose model is diagnosed (.toml).
    pub scenario: PathBuf,
    /// The measured record (CSV: time, then instance.variable columns).
    #[arg(long)]
    pub measured: PathBuf,
    /// Folder for report.json, report.md, report.html, calibrated.toml and the plots.
    #[arg(long, default_value = "out/diagnose")]
    pub out: PathBuf,
    /// Also re-identify this parameter within bounds: inst.param=lo..hi.
    #[arg(long = "uncertain", value_name = "INST.PARAM=LO..HI")]
    pub uncertain: Vec<String>,
    /// Worker threads for fitting the candidate effects (at least 1).
    #[arg(long, value_name = "N", default_value_t = 2, value_parser = threads, allow_negative_numbers = true)]
    pub threads: usize,
    /// Skip this start-up window [s]; 0 says the record starts at rest, as
    /// the model does (default: nothing for a record that starts at rest,
    /// else as long as the model's own transient stays above the noise).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub skip: Option<f64>,
    /// Search sensor delays up to this [s] (default: a tenth of the
    /// record's dominant period).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub max_delay: Option<f64>,
}

fn threads(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        Ok(_) => Err("must be at least 1 (the candidates are fitted on N worker threads)".into()),
        Err(_) => Err(format!("'{text}' is not a whole number of threads (at least 1)")),
    }
}

pub fn main(a: Args) -> Result<(), Failure> {
    let options = diagnose::Options {
        uncertain: a.uncertain,
        threads: a.threads,
        skip: a.skip,
        max_delay: a.max_delay,
        ..Default::default()
    };
    match diagnose::diagnose(&a.scenario, &a.measured, &a.out, &options) {
        Ok(r) => {
            print!("{}", diagnose::report::markdown(&r));
            println!("report in {} and {}", a.out.join("report.json").display(), a.out.join("report.html").display());
            Ok(())
        }
        Err(e @ diagnose::DiagnoseError::Run(_)) => Err(Failure::Failed(e.into())),
        Err(e) => Err(bad(e)),
    }
}
