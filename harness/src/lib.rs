//! The co-simulation master: loads FMI 2.0 Co-Simulation FMUs, ours or
//! anyone's, and couples them along a scenario's connections.

pub mod diagnose;
pub mod fmu;
pub mod info;
pub mod input_table;
pub mod master;
pub mod number_text;
pub mod plot;
pub mod reference;
pub mod repack;
pub mod results;
pub mod scenario;
pub mod ssp;
pub mod sweep;
pub mod validate;
pub mod weighting;
