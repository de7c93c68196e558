//! Hosting one FMI 2.0 FMU, ours or anyone's, safely: the archive read
//! within limits ([`archive`]), the description checked, the binary loaded, and a safe
//! API over its C functions ([`fmu`]); what an archive holds ([`info`]);
//! the conformance probe ([`validate`]); the cleanup of extracted files
//! when the process is interrupted ([`cleanup`]); and what every layer above
//! sets on an FMU: start values and the rule that reads them ([`value`]),
//! and the `x=value` assignments of the command line ([`assignment`]).

pub mod archive;
pub mod assignment;
pub mod cleanup;
pub mod fmu;
pub mod info;
pub mod validate;
pub mod value;
