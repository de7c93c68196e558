//! SSP 1.0 (System Structure and Parameterization): a scenario written as an
//! `.ssp` archive that libcosim, Ecos and fmpy read (`harness export-ssp`),
//! and an `.ssp` archive of another tool read as a scenario (`harness run
//! SYSTEM.ssp`). docs/ssp.md gives the layout and what each tool does with it.
//!
//! The archive holds `SystemStructure.ssd` (one `System`: a `Component` per
//! instance with its connectors and an inline `ParameterSet` named
//! [`PARAMETER_SET`], the connections, the `DefaultExperiment` with the step
//! in the OSP annotation libcosim and Ecos read), the FMUs under `resources/`,
//! and [`SIDE_FILE`]: what SSP has no place for (bonds, figures, record,
//! ledger roles, the algorithm, the parameter connections as written).
//! Parameter connections are resolved by the master's own initialization
//! (harness_master's `Master::parameter_values`, which the caller passes
//! in) and written as the receiving parameters' values, since the tools do
//! not run a calculated parameter into another unit's parameter.
//!
//! The module's files: `export.rs` (the writer), `ssd.rs` (the SSD as typed
//! structs, read with quick-xml's serde), `import.rs` (an archive read as a
//! scenario).

mod export;
mod import;
mod ssd;

pub use export::{export, ExportError, Exported};
pub use import::load;

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The system structure file every SSP archive has at its root.
pub const SSD: &str = "SystemStructure.ssd";
/// The parameter set every component's binding is named (Ecos initializes
/// with a set by name; libcosim takes the first).
pub const PARAMETER_SET: &str = "initialValues";
/// What SSP cannot carry, as TOML in the scenario's own keys (docs/ssp.md).
pub const SIDE_FILE: &str = "resources/org.vehicle-harvesting/scenario.toml";
/// The annotation type of the root `<ssd:Annotations>` entry naming [`SIDE_FILE`].
pub const ANNOTATION_TYPE: &str = model_description::HARVEST_TOOL;

/// The scenario keys SSP has no place for, written beside the SSD.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SideFile {
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// The scenario's `[experiment]` as written, but for start, stop and
    /// step (the SSD's DefaultExperiment and OSP annotation carry those):
    /// read back through the scenario's own `ExperimentFile`, so its keys and
    /// their defaults are defined once.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub experiment: toml::Table,
    /// As written in the scenario; their values at export are in the SSD's
    /// bindings, and `harness run` applies them again.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub parameter_connections: Vec<String>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub record: Vec<String>,
    #[serde(default)]
    pub record_all: bool,
    /// Per instance, the ledger roles the scenario gives (the units' own
    /// roles are in their model descriptions).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub ledger: BTreeMap<String, toml::Value>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub bonds: Vec<toml::Value>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub figures: Vec<toml::Value>,
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub uncertain: BTreeMap<String, toml::Value>,
}

/// The folder an SSP archive is extracted to, kept while its scenario lives.
pub type Extracted = std::sync::Arc<tempfile::TempDir>;
