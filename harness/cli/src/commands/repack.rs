//! `harness repack`: one of this project's FMUs with other start values.

use crate::failure::{bad, Failure};
use harness_system::repack;
use harness_system::scenario::{Overrides, Scenario};
use std::path::{Path, PathBuf};

/// Write a copy of one of this project's FMUs whose parameters start at
/// other values (a calibrated FMU, for any FMI tool). A file a String
/// parameter is set to (a road's table_file) is copied into the FMU's
/// resources/ and the parameter starts at its bare name.
#[derive(clap::Args)]
pub struct Args {
    /// One of this project's FMUs (.fmu).
    pub fmu: PathBuf,
    /// var=value (enumeration and mode-switch items by name or by number)
    #[arg(long = "set", value_name = "VAR=VALUE", required = true)]
    pub set: Vec<String>,
    /// The FMU to write.
    #[arg(long)]
    pub out: PathBuf,
}

pub fn main(a: Args) -> Result<(), Failure> {
    repack(&a.fmu, &a.set, &a.out)
}

fn repack(fmu: &Path, set: &[String], out: &Path) -> Result<(), Failure> {
    let overrides = Overrides { set: set.to_vec(), ..Default::default() };
    let s = Scenario::single_fmu(fmu, &overrides).map_err(bad)?;
    let inst = &s.instances[0];
    let mut starts: Vec<(String, harness_system::scenario::StartValue)> =
        inst.starts.iter().map(|(p, v)| (p.variable().to_string(), v.clone())).collect();
    // A file a String parameter names goes into the FMU's resources/.
    let files = repack::carried_files(inst, &mut starts).map_err(|e| bad(anyhow::anyhow!(e)))?;
    repack::with_start_values_and_files(fmu, out, &starts, &files).map_err(|e| bad(anyhow::anyhow!(e)))?;
    println!("wrote {}", out.display());
    Ok(())
}
