//! `harness validate`: the rule check, the archive, the symbols and a probe
//! of the state machine in a child process (`harness probe`).

use crate::failure::Failure;
use harness_host::validate;
use std::path::PathBuf;

/// The FMI 2.0 rule check, the archive layout, the exported symbols, and a
/// dynamic probe of the state machine.
#[derive(clap::Args)]
pub struct Args {
    /// The FMU (.fmu).
    pub fmu: PathBuf,
    /// Set a start value before the probe's initialization: var=value
    /// (enumeration and mode-switch items by name or by number). The FMU
    /// state round trips then run with the unit's options and effects on.
    #[arg(long = "set", value_name = "VAR=VALUE")]
    pub set: Vec<String>,
}

pub fn main(a: Args) -> Result<(), Failure> {
    let report = validate::validate_set(&a.fmu, validate::Probe::CurrentExe, &a.set);
    print!("{report}");
    if report.ok() {
        Ok(())
    } else {
        Err(Failure::Failed(anyhow::anyhow!("{} does not validate", a.fmu.display())))
    }
}

/// `harness probe FMU` (hidden): the probe itself, in the child process.
#[derive(clap::Args)]
pub struct ProbeArgs {
    /// The FMU to probe.
    pub fmu: PathBuf,
}

pub fn probe(a: ProbeArgs) -> Result<(), Failure> {
    validate::probe_child(&a.fmu);
    Ok(())
}
