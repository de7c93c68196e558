//! `harness info`: what an FMU declares, read without loading its binary.

use crate::failure::{bad, Failure};
use std::path::PathBuf;

/// Variables, units and capabilities of an FMU.
#[derive(clap::Args)]
pub struct Args {
    /// The FMU (.fmu).
    pub fmu: PathBuf,
}

pub fn main(a: Args) -> Result<(), Failure> {
    let fmu = harness_host::fmu::Described::read(&a.fmu).map_err(bad)?;
    print!("{}", harness_host::info::info(&fmu));
    Ok(())
}
