//! The system description: what to couple and how, read from a scenario
//! file ([`scenario`]) or an SSP archive ([`ssp`]), with the overrides of
//! the command line and an input table ([`input_table`]); and an FMU
//! repacked with other start values ([`repack`]); `inst.var` names
//! ([`var_name`]) and the command line's `x=value` ([`assignment`], the
//! parser of harness-host, whose `validate --set` probe reads them too).
//! This layer reads FMU descriptions; it never loads a binary.

pub use harness_host::assignment;

pub mod input_table;
pub mod repack;
pub mod scenario;
pub mod ssp;
pub mod var_name;
