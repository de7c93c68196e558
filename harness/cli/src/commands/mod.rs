//! One module per subcommand: its arguments (clap) and its `main`.

pub mod compare;
pub mod diagnose;
pub mod export_ssp;
pub mod info;
pub mod repack;
pub mod run;
pub mod sweep;
pub mod validate;
