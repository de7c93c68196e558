//! Loading FMI 2.0 FMUs (ours or another tool's), as Co-Simulation or as
//! Model Exchange, and a safe Rust API over their C functions.
//!
//! [`Fmu::load`] unzips the FMU into a temporary directory, reads and checks
//! `modelDescription.xml`, and `dlopen`s `binaries/linux64/<modelIdentifier>.so`
//! through fmi-sys's [`Fmi2Binding`] ([`Fmu::load_as`] chooses the
//! [`Interface`]: the modelIdentifier, the functions required and the
//! fmuType given to fmi2Instantiate are the interface's). [`Fmu::instantiate`] gives an
//! [`Instance`], whose methods call the FMU's functions and turn their status
//! into `Result`s. The Model Exchange functions (`set_time`,
//! `get_derivatives`, `new_discrete_states`, ...) are methods of the same
//! `Instance`; the integration over a communication step is the master's
//! (harness-master's `integrating.rs`). The library and the extracted files live as long as the
//! last `Fmu`, `Instance` or `FmuState` that uses them (shared through `Arc`).
//!
//! Messages: each instance gets the logger callback of csrc/fmu_logger.c,
//! with its own log as `componentEnvironment`. The log keeps the instance's
//! last messages (for [`FmiError::message`]); warnings and errors are also
//! printed to stderr, prefixed by the instance's name (see [`QuietFmus`]).
//!
//! Cost on the hot path: a call such as `get_real` or `do_step` is one
//! indirect call and a status comparison; no allocation, no lock. Only when a
//! call fails is the error built (one lock to take the instance's messages).

use std::ffi::{c_void, CStr, CString};
use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

use fmi_sys::fmi2 as sys;
use fmi_sys::fmi2::Fmi2Binding;
use model_description::{CoSimulation, ModelDescription, ScalarVariable, Severity, Violation};

mod instance;
mod instance3;
mod log;
pub mod view3;

use crate::archive::{check_entries, extract, open_archive, read_description_text};
use crate::cleanup::{remove_stale_temp_dirs, temp_prefix};
use instance::Core;
pub use instance::{settable_before_init, EventInfo, FmuState, Instance};
use instance3::{has_function3, Shared3};
pub use instance3::{FmuState3, Instance3};
use log::{harness_fmu_logger, InstanceLog};
pub use log::{install_logger, QuietFmus};

/// The platform folder this harness loads FMI 2.0 binaries from.
pub const PLATFORM: &str = "linux64";
/// The platform folder (FMI 3.0's platform tuple) it loads FMI 3.0 binaries from.
pub const PLATFORM3: &str = "x86_64-linux";

/// The FMI 3.0 functions `Instance3` calls on every FMU, of either kind but
/// for its fmi3Instantiate*.
const CALLED_COMMON_FMI3_FUNCTIONS: &[&str] = &[
    "fmi3FreeInstance",
    "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode",
    "fmi3Terminate",
    "fmi3GetFloat64",
    "fmi3SetFloat64",
    "fmi3GetInt32",
    "fmi3SetInt32",
    "fmi3GetBoolean",
    "fmi3SetBoolean",
    "fmi3GetString",
    "fmi3SetString",
];

/// The FMI 3.0 functions [`Fmu::load_as`] requires of an FMU of this kind
/// (fmi3Get/SetInt64 too when the FMU has Int64 or Enumeration variables,
/// the FMU state functions when it claims canGetAndSetFMUState).
pub fn required_fmi3_functions(interface: Interface) -> Vec<&'static str> {
    let kind: &[&str] = match interface {
        Interface::CoSimulation => &["fmi3InstantiateCoSimulation", "fmi3DoStep"],
        Interface::ModelExchange => &[
            "fmi3InstantiateModelExchange",
            "fmi3EnterEventMode",
            "fmi3UpdateDiscreteStates",
            "fmi3EnterContinuousTimeMode",
            "fmi3CompletedIntegratorStep",
            "fmi3SetTime",
            "fmi3SetContinuousStates",
            "fmi3GetContinuousStateDerivatives",
            "fmi3GetEventIndicators",
            "fmi3GetContinuousStates",
            "fmi3GetNominalsOfContinuousStates",
        ],
    };
    [CALLED_COMMON_FMI3_FUNCTIONS, kind].concat()
}

/// The FMI version of an archive's description.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FmiVersion {
    V2,
    V3,
}

impl FmiVersion {
    /// Of a list of FMI function names (fmi2... or fmi3...).
    fn of_missing(names: &[String]) -> FmiVersion {
        if names.iter().any(|n| n.starts_with("fmi3")) {
            FmiVersion::V3
        } else {
            FmiVersion::V2
        }
    }

    /// Of the view's `fmiVersion` ("2.0", "3.0", ...).
    pub fn of(md: &ModelDescription) -> FmiVersion {
        if md.fmi_version.starts_with('3') {
            FmiVersion::V3
        } else {
            FmiVersion::V2
        }
    }

    /// The platform folder the harness loads binaries from.
    pub fn platform(self) -> &'static str {
        match self {
            FmiVersion::V2 => PLATFORM,
            FmiVersion::V3 => PLATFORM3,
        }
    }
}

/// A description read from an archive: the harness's view of it (an FMI
/// 3.0 one through [`view3::view`]), its findings, and the Int64 value
/// references of an FMI 3.0 one.
struct Read {
    description: ModelDescription,
    warnings: Vec<Violation>,
    int64: Vec<u32>,
}

/// Reads `modelDescription.xml` of either version.
fn read_any<R: std::io::Read + std::io::Seek>(
    path: &Path,
    archive: &mut zip::ZipArchive<R>,
) -> Result<Read, LoadError> {
    let text = read_description_text(path, archive)?;
    let bad = |message: String| LoadError::Description { path: path.to_path_buf(), message };
    match model_description::fmi3::fmi_version(&text) {
        Some(v) if v.starts_with("3.") || v == "3" => {
            let md = model_description::fmi3::from_str(&text).map_err(|e| bad(e.to_string()))?;
            let view = view3::view(&md);
            Ok(Read { description: view.description, warnings: view.notes, int64: view.int64 })
        }
        _ => {
            let description = model_description::from_str(&text).map_err(|e| bad(e.to_string()))?;
            let warnings = model_description::check(&description);
            Ok(Read { description, warnings, int64: Vec::new() })
        }
    }
}

/// The functions common to Model Exchange and Co-Simulation (FMI 2.0 section
/// 2.1) that the harness calls on every FMU it loads.
const CALLED_COMMON_FUNCTIONS: &[&str] = &[
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
];

/// The common functions the harness calls only for a capability the
/// description claims (FMU state, serialization, directional derivatives).
const CAPABILITY_FUNCTIONS: &[&str] = &[
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
];

/// The functions for Co-Simulation (section 4.2).
const CO_SIMULATION_FUNCTIONS: &[&str] = &[
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// The functions for Model Exchange (section 3.2); the harness's integration
/// (harness-master's `integrating.rs`) calls every one of them.
const MODEL_EXCHANGE_FUNCTIONS: &[&str] = &[
    "fmi2EnterEventMode",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetEventIndicators",
    "fmi2GetContinuousStates",
    "fmi2GetNominalsOfContinuousStates",
];

/// Every function FMI 2.0 makes mandatory for an FMU of this kind: the common
/// functions and those of the kind. `harness validate` reports any that is
/// missing.
pub fn mandatory_functions(interface: Interface) -> Vec<&'static str> {
    let kind = match interface {
        Interface::CoSimulation => CO_SIMULATION_FUNCTIONS,
        Interface::ModelExchange => MODEL_EXCHANGE_FUNCTIONS,
    };
    [&["fmi2GetTypesPlatform", "fmi2GetVersion"], CALLED_COMMON_FUNCTIONS, CAPABILITY_FUNCTIONS, kind].concat()
}

/// The functions [`Fmu::load`] and [`Fmu::load_as`] require of an FMU of this
/// kind: those the harness calls on every FMU. Functions for optional
/// capabilities are required only when the description claims the
/// capability (see [`Fmu::load`]).
pub fn required_functions(interface: Interface) -> Vec<&'static str> {
    let kind = match interface {
        Interface::CoSimulation => &["fmi2DoStep"][..],
        Interface::ModelExchange => MODEL_EXCHANGE_FUNCTIONS,
    };
    [CALLED_COMMON_FUNCTIONS, kind].concat()
}

/// The kind of an FMU's interface (FMI 2.0 section 3 and 4): which element
/// of the description, which modelIdentifier, which functions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Interface {
    CoSimulation,
    ModelExchange,
}

impl Interface {
    /// The scenario's `interface = "..."` and the command line's `--interface`.
    pub fn parse(text: &str) -> Option<Interface> {
        match text {
            "co-simulation" => Some(Interface::CoSimulation),
            "model-exchange" => Some(Interface::ModelExchange),
            _ => None,
        }
    }

    /// How a scenario writes it (`co-simulation`, `model-exchange`).
    pub fn key(self) -> &'static str {
        match self {
            Interface::CoSimulation => "co-simulation",
            Interface::ModelExchange => "model-exchange",
        }
    }

    /// The description's element (`CoSimulation`, `ModelExchange`).
    pub fn element(self) -> &'static str {
        match self {
            Interface::CoSimulation => "CoSimulation",
            Interface::ModelExchange => "ModelExchange",
        }
    }

    /// The kinds a description holds, Co-Simulation first.
    pub fn all_in(md: &ModelDescription) -> Vec<Interface> {
        let mut v = Vec::new();
        if md.co_simulation.is_some() {
            v.push(Interface::CoSimulation);
        }
        if md.model_exchange.is_some() {
            v.push(Interface::ModelExchange);
        }
        v
    }

    /// What a scenario runs without an `interface` key: Co-Simulation when
    /// the archive has it, otherwise Model Exchange when it has that.
    pub fn default_for(md: &ModelDescription) -> Interface {
        Interface::all_in(md).first().copied().unwrap_or(Interface::CoSimulation)
    }

    /// The modelIdentifier of this interface in the description ("" if absent).
    pub fn model_identifier(self, md: &ModelDescription) -> &str {
        match self {
            Interface::CoSimulation => md.co_simulation.as_ref().map_or("", |c| c.model_identifier.as_str()),
            Interface::ModelExchange => md.model_exchange.as_ref().map_or("", |m| m.model_identifier.as_str()),
        }
    }
}

impl fmt::Display for Interface {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Interface::CoSimulation => "Co-Simulation",
            Interface::ModelExchange => "Model Exchange",
        })
    }
}

// ---------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------

/// Why an FMU could not be loaded. Every variant names the FMU file.
#[derive(Debug, Clone, thiserror::Error)]
pub enum LoadError {
    #[error("{path}: no such file")]
    MissingFile { path: PathBuf },
    #[error("{path}: cannot read the file: {reason}")]
    Unreadable { path: PathBuf, reason: String },
    #[error("{path}: not a ZIP archive (an FMU is a ZIP file): {reason}")]
    NotZip { path: PathBuf, reason: String },
    #[error("{path}: cannot extract entry \"{entry}\": {reason}")]
    Extract { path: PathBuf, entry: String, reason: String },
    #[error("{path}: no modelDescription.xml at the root of the archive{hint}")]
    NoDescription { path: PathBuf, hint: String },
    #[error("{path}: unreadable modelDescription.xml: {message}")]
    Description { path: PathBuf, message: String },
    #[error("{path}: not a Co-Simulation FMU: modelDescription.xml has no <CoSimulation> element{}", model_exchange_note(.model_exchange))]
    NotCoSimulation { path: PathBuf, model_exchange: bool },
    /// Model Exchange asked for (a scenario's `interface = "model-exchange"`,
    /// `--interface model-exchange`), and the description has no `<ModelExchange>`.
    #[error("{path}: not a Model Exchange FMU: modelDescription.xml has no <ModelExchange> element{}", if *.co_simulation { " (it is a Co-Simulation FMU: leave out interface = \"model-exchange\")" } else { "" })]
    NotModelExchange { path: PathBuf, co_simulation: bool },
    /// Neither kind: nothing the harness could run.
    #[error("{path}: modelDescription.xml (fmiVersion=\"{version}\") has neither <CoSimulation> nor <ModelExchange>: no interface to run")]
    NoInterface { path: PathBuf, version: String },
    #[error("{path}: no binaries/{platform}/{identifier}.so: {found}")]
    NoBinary { path: PathBuf, platform: &'static str, identifier: String, found: String },
    #[error("{path}: cannot load {}: {reason}", .library.display())]
    Dlopen { path: PathBuf, library: PathBuf, reason: String },
    #[error("{path}: binaries/{}/{identifier}.so does not export {}", FmiVersion::of_missing(.missing).platform(), .missing.join(", "))]
    MissingSymbols { path: PathBuf, identifier: String, missing: Vec<String> },
    #[error("{path}: modelDescription.xml breaks rules the harness relies on:{}", list_violations(.errors))]
    Rules { path: PathBuf, errors: Vec<Violation> },
    #[error("{path}: entry \"{entry}\" {reason}")]
    BadEntry { path: PathBuf, entry: String, reason: String },
    #[error("{path}: refused, over the archive limits: {reason}")]
    TooLarge { path: PathBuf, reason: String },
}

fn model_exchange_note(model_exchange: &bool) -> &'static str {
    if *model_exchange {
        " (it is a Model Exchange FMU: load it as Model Exchange, interface = \"model-exchange\" in a scenario, --interface model-exchange for `harness run`)"
    } else {
        ""
    }
}

fn list_violations(v: &[Violation]) -> String {
    v.iter().map(|v| format!("\n  {v}")).collect()
}

/// The status of an FMI call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    Ok,
    Warning,
    Discard,
    Error,
    Fatal,
    Pending,
}

impl Status {
    /// The status of a raw `fmi2Status`; values outside the standard's count as Fatal.
    pub fn from_raw(s: sys::fmi2Status) -> Status {
        match s {
            sys::fmi2Status_fmi2OK => Status::Ok,
            sys::fmi2Status_fmi2Warning => Status::Warning,
            sys::fmi2Status_fmi2Discard => Status::Discard,
            sys::fmi2Status_fmi2Error => Status::Error,
            sys::fmi2Status_fmi2Pending => Status::Pending,
            _ => Status::Fatal,
        }
    }
}

impl fmt::Display for Status {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Status::Ok => "fmi2OK",
            Status::Warning => "fmi2Warning",
            Status::Discard => "fmi2Discard",
            Status::Error => "fmi2Error",
            Status::Fatal => "fmi2Fatal",
            Status::Pending => "fmi2Pending",
        })
    }
}

/// A failed FMI call: which instance, which function, what status, and what
/// the instance logged just before (its last messages, or "").
/// Errors found by the harness itself before calling (e.g. slices of
/// different lengths, a missing optional function) have status `Error` and
/// say so in `message`.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{instance}: {function} returned {}: {message}", status_text(.function, *.status))]
pub struct FmiError {
    pub instance: String,
    pub function: &'static str,
    pub status: Status,
    pub message: String,
}

/// The status as the function's FMI version names it (fmi2Error, fmi3Error).
fn status_text(function: &str, status: Status) -> String {
    let text = status.to_string();
    if function.starts_with("fmi3") {
        text.replacen("fmi2", "fmi3", 1)
    } else {
        text
    }
}

/// The result of a `fmi2DoStep` that did not fail.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepResult {
    /// fmi2OK or fmi2Warning: the step was done.
    Ok,
    /// fmi2Discard: the FMU could not do the whole step (see
    /// [`Instance::last_successful_time`] and [`Instance::take_messages`]).
    Discard,
}

// ---------------------------------------------------------------------------
// The FMU
// ---------------------------------------------------------------------------

/// What the library, its instances and their states share.
pub(crate) struct Shared {
    /// Declared before `dir`: the library is unloaded before its file is removed.
    pub(crate) binding: Fmi2Binding,
    pub(crate) dir: tempfile::TempDir,
}

/// A loaded FMU: its description and its library. Instances keep the library
/// and the extracted files alive after the `Fmu` is dropped.
pub struct Fmu {
    /// The .fmu file.
    pub path: PathBuf,
    pub description: ModelDescription,
    /// The interface it was loaded as (its binary, and the fmuType of its instances).
    pub interface: Interface,
    /// Rule-check violations that do not prevent running the FMU (both
    /// severities: errors of the standard the harness can live with, e.g.
    /// undeclared units or missing InitialUnknowns, and warnings).
    pub warnings: Vec<Violation>,
    lib: Lib,
}

/// The loaded library, of the FMU's version.
enum Lib {
    V2(Arc<Shared>),
    V3(Arc<Shared3>),
}

impl fmt::Debug for Fmu {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Fmu")
            .field("path", &self.path)
            .field("model", &self.description.model_name)
            .field("dir", &self.unzip_dir())
            .finish()
    }
}

/// An FMU's description, read from the archive alone: nothing is extracted
/// to disk and no binary is loaded, so none of the FMU's code runs
/// (`harness info`, and a scenario's instances). The binary is loaded when
/// [`Described::loaded`] is first called, once for all clones.
#[derive(Debug, Clone)]
pub struct Described {
    pub path: PathBuf,
    pub description: ModelDescription,
    /// The interface [`Described::loaded`] loads: [`Interface::default_for`]
    /// the description, or the one [`Described::with_interface`] chose.
    pub interface: Interface,
    /// The archive's platform folders under `binaries/` (FMI 2.0 names such
    /// as `linux64`, FMI 3.0 tuples such as `x86_64-linux`), each with its
    /// file names, sorted; read from the archive's entry list.
    pub binaries: Vec<(String, Vec<String>)>,
    /// The rule check's findings (as [`Fmu::warnings`]).
    pub warnings: Vec<Violation>,
    loaded: Arc<OnceLock<Result<Fmu, LoadError>>>,
}

impl Described {
    /// Reads and checks `modelDescription.xml` (the same limits and entry
    /// checks as [`Fmu::load`]).
    pub fn read(path: &Path) -> Result<Described, LoadError> {
        let mut archive = open_archive(path)?;
        check_entries(path, &mut archive)?;
        let Read { description, warnings, .. } = read_any(path, &mut archive)?;
        let interface = Interface::default_for(&description);
        let binaries = binaries_in(&archive);
        Ok(Described { path: path.to_path_buf(), description, warnings, interface, binaries, loaded: Arc::default() })
    }

    /// Like [`Described::read`], also refusing what [`Fmu::load_as`] refuses
    /// before it extracts the archive: a description without the element of
    /// its interface (`<CoSimulation>`, or `<ModelExchange>` for an FMU that
    /// has only that), and the rules the harness relies on.
    pub fn read_runnable(path: &Path) -> Result<Described, LoadError> {
        let described = Described::read(path)?;
        runnable(path, &described.description, described.interface)?;
        Ok(described)
    }

    /// The same FMU to be loaded as `interface`; refused (naming the file
    /// and the element it lacks) when the description has no such element.
    pub fn with_interface(self, interface: Interface) -> Result<Described, LoadError> {
        runnable(&self.path, &self.description, interface)?;
        if interface == self.interface {
            return Ok(self);
        }
        Ok(Described { interface, loaded: Arc::default(), ..self })
    }

    /// The FMU with its binary loaded ([`Fmu::load_as`] its interface): extracted and
    /// `dlopen`ed at the first call, the same `Fmu` (or error) after.
    pub fn loaded(&self) -> Result<&Fmu, LoadError> {
        self.loaded.get_or_init(|| Fmu::load_as(&self.path, self.interface)).as_ref().map_err(Clone::clone)
    }

    /// The variable with this name.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.description.variable(name)
    }

    /// The modelIdentifier of the interface it loads.
    pub fn model_identifier(&self) -> &str {
        self.interface.model_identifier(&self.description)
    }

    /// The capabilities the master relies on, of the interface it loads
    /// (see [`capabilities`]).
    pub fn capabilities(&self) -> CoSimulation {
        capabilities(&self.description, self.interface)
    }
}

/// The platform folders under `binaries/` of an archive and their files.
fn binaries_in<R: std::io::Read + std::io::Seek>(archive: &zip::ZipArchive<R>) -> Vec<(String, Vec<String>)> {
    let mut out: std::collections::BTreeMap<String, Vec<String>> = Default::default();
    for name in archive.file_names().flatten() {
        let Some(rest) = name.strip_prefix("binaries/") else { continue };
        let mut parts = rest.splitn(2, '/');
        let (Some(platform), file) = (parts.next(), parts.next()) else { continue };
        if platform.is_empty() {
            continue;
        }
        let files = out.entry(platform.to_string()).or_default();
        if let Some(f) = file.filter(|f| !f.is_empty() && !f.ends_with('/')) {
            files.push(f.to_string());
        }
    }
    out.into_iter()
        .map(|(p, mut f)| {
            f.sort();
            (p, f)
        })
        .collect()
}

/// What the master needs to know of an instance's capabilities, as the
/// `<CoSimulation>` element says them: that element for Co-Simulation. For
/// Model Exchange, the harness's integration is the stepping: it handles
/// any step size; it holds the inputs over a step (no input
/// interpolation); and the FMU's state is not saved (the FMI 2.0
/// ModelExchange element's canGetAndSetFMUstate is not read by
/// model-description's `ModelExchange` type yet), so a rollback or an
/// algebraic loop through it is refused by the master with that said.
pub fn capabilities(md: &ModelDescription, interface: Interface) -> CoSimulation {
    match interface {
        Interface::CoSimulation => md.co_simulation.clone().unwrap_or_default(),
        Interface::ModelExchange => CoSimulation {
            model_identifier: Interface::ModelExchange.model_identifier(md).to_string(),
            can_handle_variable_communication_step_size: Some(true),
            ..CoSimulation::default()
        },
    }
}

/// Whether the harness can run the description as `interface`: it has the
/// element, and breaks none of the rules the harness relies on.
fn runnable(path: &Path, description: &ModelDescription, interface: Interface) -> Result<(), LoadError> {
    let p = || path.to_path_buf();
    match interface {
        _ if description.co_simulation.is_none() && description.model_exchange.is_none() => {
            return Err(LoadError::NoInterface { path: p(), version: description.fmi_version.clone() })
        }
        Interface::CoSimulation if description.co_simulation.is_none() => {
            return Err(LoadError::NotCoSimulation { path: p(), model_exchange: description.model_exchange.is_some() })
        }
        Interface::ModelExchange if description.model_exchange.is_none() => {
            return Err(LoadError::NotModelExchange { path: p(), co_simulation: description.co_simulation.is_some() })
        }
        _ => {}
    }
    let blocking = blocking_problems(description);
    if !blocking.is_empty() {
        return Err(LoadError::Rules { path: p(), errors: blocking });
    }
    Ok(())
}

/// Problems of a description that the harness cannot work around (the rest
/// of the rule check is reported as warnings): variable names must be
/// unique and non-empty (variables are addressed by name), ModelStructure
/// indices must point to variables (the master orders units with them), the
/// CoSimulation modelIdentifier must name the binary.
pub(crate) fn blocking_problems(md: &ModelDescription) -> Vec<Violation> {
    let mut out = Vec::new();
    let mut err = |subject: &str, message: String| {
        out.push(Violation { severity: Severity::Error, subject: subject.to_string(), message })
    };
    let identifiers = [
        ("CoSimulation", md.co_simulation.as_ref().map(|c| &c.model_identifier)),
        ("ModelExchange", md.model_exchange.as_ref().map(|m| &m.model_identifier)),
    ];
    for (element, id) in identifiers {
        let Some(id) = id else { continue };
        let c_ident = id.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !c_ident {
            err(element, format!("modelIdentifier=\"{id}\" is not a C identifier, so it cannot name the binary"));
        }
    }
    let vars = &md.model_variables.variables;
    let mut seen = std::collections::HashMap::new();
    for (i, v) in vars.iter().enumerate() {
        if v.name.is_empty() {
            err(
                &format!("ScalarVariable {}", i + 1),
                "has an empty name; the harness addresses variables by name".into(),
            );
        } else if let Some(first) = seen.insert(v.name.as_str(), i + 1) {
            err(
                &v.name,
                format!(
                    "ScalarVariables {first} and {} have the same name; the harness addresses variables by name",
                    i + 1
                ),
            );
        }
    }
    let n = vars.len() as u32;
    let structure = &md.model_structure;
    for (list, unknowns) in [
        ("ModelStructure/Outputs", &structure.outputs),
        ("ModelStructure/Derivatives", &structure.derivatives),
        ("ModelStructure/InitialUnknowns", &structure.initial_unknowns),
    ] {
        for u in unknowns.iter().flat_map(|l| &l.unknowns) {
            if u.index == 0 || u.index > n {
                err(list, format!("Unknown index=\"{}\" is not a ScalarVariable index (valid: 1..={n})", u.index));
            }
            for &d in u.dependencies.iter().flatten() {
                if d == 0 || d > n {
                    err(
                        list,
                        format!(
                            "Unknown index=\"{}\": dependency {d} is not a ScalarVariable index (valid: 1..={n})",
                            u.index
                        ),
                    );
                }
            }
        }
    }
    out
}

/// The binary file name of each platform folder (FMI 2.0 names and FMI 3.0 platform tuples).
pub(crate) fn binary_extension(platform: &str) -> &'static str {
    if platform.starts_with("win") || platform.ends_with("-windows") {
        "dll"
    } else if platform.starts_with("darwin") || platform.ends_with("-darwin") {
        "dylib"
    } else {
        "so"
    }
}

/// What the FMU has instead of binaries/linux64/<id>.so, for the error.
fn describe_binaries(dir: &Path, identifier: &str, interface: Interface, platform: &str) -> String {
    let binaries = dir.join("binaries");
    let mut platforms: Vec<(String, Vec<String>)> = Vec::new();
    if let Ok(entries) = std::fs::read_dir(&binaries) {
        for e in entries.flatten() {
            if e.path().is_dir() {
                let mut files: Vec<String> = std::fs::read_dir(e.path())
                    .map(|r| r.flatten().map(|f| f.file_name().to_string_lossy().into_owned()).collect())
                    .unwrap_or_default();
                files.sort();
                platforms.push((e.file_name().to_string_lossy().into_owned(), files));
            }
        }
    }
    platforms.sort();
    let sources = dir.join("sources").is_dir();
    if platforms.is_empty() {
        return if sources {
            format!(
                "the FMU has no binaries folder, only sources/ (a source-code FMU: compile it for {platform} first)"
            )
        } else {
            "the FMU has no binaries folder".into()
        };
    }
    match platforms.iter().find(|(p, _)| p == platform) {
        Some((_, files)) => format!(
            "binaries/{platform} has {} (the {} modelIdentifier is \"{identifier}\")",
            if files.is_empty() { "no files".to_string() } else { files.join(", ") },
            interface.element()
        ),
        None => {
            let list: Vec<String> = platforms
                .iter()
                .map(|(p, files)| if files.is_empty() { p.clone() } else { format!("{p} ({})", files.join(", ")) })
                .collect();
            let only = if platforms.len() == 1 { " only" } else { "" };
            format!("binary for {}{only}", list.join(", "))
        }
    }
}

/// Whether the binding has the function `name` (any FMI 2.0 function name).
fn has_function(b: &Fmi2Binding, name: &str) -> bool {
    macro_rules! present {
        ($($f:ident),* $(,)?) => {
            match name {
                $(stringify!($f) => b.$f.is_ok(),)*
                _ => false,
            }
        };
    }
    present!(
        fmi2GetTypesPlatform,
        fmi2GetVersion,
        fmi2SetDebugLogging,
        fmi2Instantiate,
        fmi2FreeInstance,
        fmi2SetupExperiment,
        fmi2EnterInitializationMode,
        fmi2ExitInitializationMode,
        fmi2Terminate,
        fmi2Reset,
        fmi2GetReal,
        fmi2GetInteger,
        fmi2GetBoolean,
        fmi2GetString,
        fmi2SetReal,
        fmi2SetInteger,
        fmi2SetBoolean,
        fmi2SetString,
        fmi2GetFMUstate,
        fmi2SetFMUstate,
        fmi2FreeFMUstate,
        fmi2SerializedFMUstateSize,
        fmi2SerializeFMUstate,
        fmi2DeSerializeFMUstate,
        fmi2GetDirectionalDerivative,
        fmi2EnterEventMode,
        fmi2NewDiscreteStates,
        fmi2EnterContinuousTimeMode,
        fmi2CompletedIntegratorStep,
        fmi2SetTime,
        fmi2SetContinuousStates,
        fmi2GetDerivatives,
        fmi2GetEventIndicators,
        fmi2GetContinuousStates,
        fmi2GetNominalsOfContinuousStates,
        fmi2SetRealInputDerivatives,
        fmi2GetRealOutputDerivatives,
        fmi2DoStep,
        fmi2CancelStep,
        fmi2GetStatus,
        fmi2GetRealStatus,
        fmi2GetIntegerStatus,
        fmi2GetBooleanStatus,
        fmi2GetStringStatus,
    )
}

impl Fmu {
    /// Loads an FMU: unzips it into a temporary directory, reads and checks
    /// the description, loads `binaries/linux64/<modelIdentifier>.so` and
    /// checks that it exports the functions the harness calls
    /// ([`required_functions`]) and those of the capabilities the
    /// description claims (canGetAndSetFMUstate: get/set/free FMU state;
    /// canSerializeFMUstate: the three serialization functions;
    /// canInterpolateInputs: fmi2SetRealInputDerivatives;
    /// maxOutputDerivativeOrder > 0: fmi2GetRealOutputDerivatives).
    ///
    /// The rule check of `model-description` is lenient here, for FMUs of
    /// other tools: only problems the harness cannot work around (see
    /// [`LoadError::Rules`]) refuse the FMU; all violations are kept in
    /// `warnings`. `harness validate` reports them all.
    pub fn load(path: &Path) -> Result<Fmu, LoadError> {
        Fmu::load_as(path, Interface::CoSimulation)
    }

    /// Loads an FMU as `interface`: as [`Fmu::load`] does for
    /// Co-Simulation; for Model Exchange, the binary named by the
    /// `<ModelExchange>` modelIdentifier, which must export
    /// [`required_functions`].
    pub fn load_as(path: &Path, interface: Interface) -> Result<Fmu, LoadError> {
        let p = || path.to_path_buf();
        let mut archive = open_archive(path)?;
        check_entries(path, &mut archive)?;
        let Read { description, warnings, int64 } = read_any(path, &mut archive)?;
        runnable(path, &description, interface)?;
        let cs = capabilities(&description, interface);
        let identifier = cs.model_identifier.clone();
        let version = FmiVersion::of(&description);

        remove_stale_temp_dirs();
        let dir = tempfile::Builder::new().prefix(&temp_prefix(std::process::id())).tempdir().map_err(|e| {
            LoadError::Extract {
                path: p(),
                entry: "(all)".into(),
                reason: format!("cannot create a temporary directory: {e}"),
            }
        })?;
        extract(path, &mut archive, dir.path())?;

        let platform = version.platform();
        let library = dir.path().join("binaries").join(platform).join(format!("{identifier}.so"));
        if !library.is_file() {
            return Err(LoadError::NoBinary {
                path: p(),
                platform,
                found: describe_binaries(dir.path(), &identifier, interface, platform),
                identifier,
            });
        }
        if version == FmiVersion::V3 {
            return Fmu::load3(path, (description, warnings, int64), dir, &library, &cs, interface);
        }
        // SAFETY: loading a library runs its initializers; an FMU is trusted
        // code by nature (`harness validate` probes an FMU in a child process).
        let binding = unsafe { Fmi2Binding::new(&library) }.map_err(|e| LoadError::Dlopen {
            path: p(),
            library: library.clone(),
            reason: e.to_string(),
        })?;

        let flag = |v: Option<bool>| v.unwrap_or(false);
        let mut needed = required_functions(interface);
        if flag(cs.can_get_and_set_fmu_state) {
            needed.extend(["fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate"]);
        }
        if flag(cs.can_serialize_fmu_state) {
            needed.extend(["fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate"]);
        }
        if flag(cs.can_interpolate_inputs) {
            needed.push("fmi2SetRealInputDerivatives");
        }
        if cs.max_output_derivative_order.unwrap_or(0) > 0 {
            needed.push("fmi2GetRealOutputDerivatives");
        }
        let missing: Vec<String> =
            needed.iter().filter(|f| !has_function(&binding, f)).map(|f| f.to_string()).collect();
        if !missing.is_empty() {
            return Err(LoadError::MissingSymbols { path: p(), identifier, missing });
        }
        Ok(Fmu { path: p(), description, interface, warnings, lib: Lib::V2(Arc::new(Shared { binding, dir })) })
    }

    /// The FMI 3.0 part of [`Fmu::load_as`].
    fn load3(
        path: &Path,
        (description, warnings, int64): (ModelDescription, Vec<Violation>, Vec<u32>),
        dir: tempfile::TempDir,
        library: &Path,
        cs: &CoSimulation,
        interface: Interface,
    ) -> Result<Fmu, LoadError> {
        let p = || path.to_path_buf();
        // SAFETY: as for FMI 2.0: loading runs the library's initializers.
        let binding = unsafe { fmi_sys::fmi3::Fmi3Binding::new(library) }.map_err(|e| LoadError::Dlopen {
            path: p(),
            library: library.to_path_buf(),
            reason: e.to_string(),
        })?;
        let mut needed = required_fmi3_functions(interface);
        if !int64.is_empty() {
            needed.extend(["fmi3GetInt64", "fmi3SetInt64"]);
        }
        if cs.can_get_and_set_fmu_state.unwrap_or(false) {
            needed.extend(["fmi3GetFMUState", "fmi3SetFMUState", "fmi3FreeFMUState"]);
        }
        let missing: Vec<String> =
            needed.iter().filter(|f| !has_function3(&binding, f)).map(|f| f.to_string()).collect();
        if !missing.is_empty() {
            return Err(LoadError::MissingSymbols { path: p(), identifier: cs.model_identifier.clone(), missing });
        }
        Ok(Fmu { path: p(), description, interface, warnings, lib: Lib::V3(Arc::new(Shared3 { binding, dir, int64 })) })
    }

    /// The FMI version of the FMU (of its binary's functions).
    pub fn fmi_version(&self) -> FmiVersion {
        match self.lib {
            Lib::V2(_) => FmiVersion::V2,
            Lib::V3(_) => FmiVersion::V3,
        }
    }

    /// Creates an FMI 3.0 instance of the interface it was loaded as
    /// (fmi3InstantiateCoSimulation or fmi3InstantiateModelExchange, with the
    /// instantiationToken); an FMI 2.0 FMU is refused.
    pub fn instantiate3(&self, instance_name: &str, logging_on: bool) -> Result<Instance3, FmiError> {
        let Lib::V3(shared) = &self.lib else {
            return Err(FmiError {
                instance: instance_name.to_string(),
                function: "fmi3InstantiateCoSimulation",
                status: Status::Error,
                message: "an FMI 2.0 FMU: use instantiate".into(),
            });
        };
        let mut resources = self.unzip_dir().join("resources").display().to_string();
        resources.push(std::path::MAIN_SEPARATOR);
        let me = self.interface == Interface::ModelExchange;
        instance3::instantiate(shared, instance_name, &self.description.guid, &resources, logging_on, me)
    }

    /// The description part (what `harness info` shows).
    pub fn described(&self) -> Described {
        Described {
            path: self.path.clone(),
            description: self.description.clone(),
            warnings: self.warnings.clone(),
            interface: self.interface,
            binaries: Vec::new(),
            loaded: Arc::default(),
        }
    }

    /// The extracted library (`binaries/linux64/<modelIdentifier>.so`), loaded
    /// as long as this `Fmu` or one of its instances lives: opened again
    /// (dlopen of the same file), it is the same library, with the same
    /// statics (`harness/tests/allocations.rs` reads a counter in it).
    pub fn library_path(&self) -> PathBuf {
        self.unzip_dir()
            .join("binaries")
            .join(self.fmi_version().platform())
            .join(format!("{}.so", self.model_identifier()))
    }

    /// The modelIdentifier of the interface it was loaded as (the binary's name).
    pub fn model_identifier(&self) -> &str {
        self.interface.model_identifier(&self.description)
    }

    /// Where the FMU was extracted.
    pub fn unzip_dir(&self) -> &Path {
        match &self.lib {
            Lib::V2(s) => s.dir.path(),
            Lib::V3(s) => s.dir.path(),
        }
    }

    /// The FMI functions of the list that the binary does not export.
    pub fn missing_functions(&self, names: &[&str]) -> Vec<String> {
        let present = |f: &str| match &self.lib {
            Lib::V2(s) => has_function(&s.binding, f),
            Lib::V3(s) => has_function3(&s.binding, f),
        };
        names.iter().filter(|f| !present(f)).map(|f| f.to_string()).collect()
    }

    /// `fmi2GetVersion()` and `fmi2GetTypesPlatform()` of the binary (None where not exported or NULL).
    pub fn version_and_platform(&self) -> (Option<String>, Option<String>) {
        let b = match &self.lib {
            Lib::V2(s) => &s.binding,
            Lib::V3(s) => {
                // SAFETY: fmi3GetVersion has no arguments and returns a static string.
                let version = s.binding.fmi3GetVersion.as_ref().ok().map(|f| unsafe { f() });
                let version = version
                    .filter(|p| !p.is_null())
                    .map(|p| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned());
                return (version, None);
            }
        };
        let text = |p: *const std::os::raw::c_char| {
            // SAFETY: the standard makes these static NUL-terminated strings.
            (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
        };
        // SAFETY: functions of the loaded library, without arguments.
        let version = b.fmi2GetVersion.as_ref().ok().and_then(|f| text(unsafe { f() }));
        let platform = b.fmi2GetTypesPlatform.as_ref().ok().and_then(|f| text(unsafe { f() }));
        (version, platform)
    }

    /// The URI of the extracted `resources` folder (absolute, `file:///...`;
    /// the folder may not exist).
    pub fn resource_uri(&self) -> String {
        file_uri(&self.unzip_dir().join("resources"))
    }

    /// The variable with this name.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.description.variable(name)
    }

    /// Creates an instance of the interface it was loaded as (fmuType
    /// fmi2CoSimulation or fmi2ModelExchange) with the description's GUID.
    pub fn instantiate(&self, instance_name: &str, logging_on: bool) -> Result<Instance, FmiError> {
        self.instantiate_with_guid(instance_name, logging_on, &self.description.guid)
    }

    /// Like [`Fmu::instantiate`] with another GUID (`harness validate` checks
    /// that a wrong one is refused).
    pub fn instantiate_with_guid(
        &self,
        instance_name: &str,
        logging_on: bool,
        guid: &str,
    ) -> Result<Instance, FmiError> {
        let fail = |message: String| FmiError {
            instance: instance_name.to_string(),
            function: "fmi2Instantiate",
            status: Status::Error,
            message,
        };
        let c_string =
            |s: &str, what: &str| CString::new(s).map_err(|_| fail(format!("the {what} contains a NUL character")));
        let name_c = c_string(instance_name, "instance name")?;
        let guid_c = c_string(guid, "GUID")?;
        let resources_c = c_string(&self.resource_uri(), "resource URI")?;
        let log = InstanceLog::new(instance_name);
        let callbacks = Box::new(sys::fmi2CallbackFunctions {
            logger: Some(harness_fmu_logger),
            allocateMemory: Some(calloc),
            freeMemory: Some(free),
            stepFinished: None,
            componentEnvironment: Arc::as_ptr(&log) as sys::fmi2ComponentEnvironment,
        });
        let Lib::V2(shared) = &self.lib else {
            return Err(fail("an FMI 3.0 FMU: use instantiate3".into()));
        };
        let Ok(f) = &shared.binding.fmi2Instantiate else {
            return Err(fail("the FMU does not export fmi2Instantiate".into()));
        };
        // SAFETY: valid NUL-terminated strings and callbacks, all kept alive
        // in the instance for as long as the FMU may use them.
        let component = unsafe {
            f(
                name_c.as_ptr(),
                match self.interface {
                    Interface::CoSimulation => sys::fmi2Type_fmi2CoSimulation,
                    Interface::ModelExchange => sys::fmi2Type_fmi2ModelExchange,
                },
                guid_c.as_ptr(),
                resources_c.as_ptr(),
                &*callbacks,
                0,
                logging_on as sys::fmi2Boolean,
            )
        };
        if component.is_null() {
            let logged = log.take();
            let message = if logged.is_empty() {
                "fmi2Instantiate returned NULL and logged no reason".to_string()
            } else {
                logged
            };
            return Err(FmiError { status: Status::Error, ..fail(message) });
        }
        let core = Arc::new(Core {
            shared: shared.clone(),
            component,
            name: instance_name.to_string(),
            _name_c: name_c,
            _guid_c: guid_c,
            _resources_c: resources_c,
            _callbacks: callbacks,
            log,
        });
        Ok(Instance { component, core, bools: Vec::new(), warnings_logged: 0 })
    }
}

extern "C" {
    fn calloc(nobj: usize, size: usize) -> *mut c_void;
    fn free(obj: *mut c_void);
}

/// `file:///...` of an absolute path, percent-encoding what a URI path may not contain.
fn file_uri(path: &Path) -> String {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut uri = String::from("file://");
    for &b in absolute.to_string_lossy().as_bytes() {
        if b.is_ascii_alphanumeric() || b"/-._~!$&'()*+,;=:@".contains(&b) {
            uri.push(b as char);
        } else {
            uri.push_str(&format!("%{b:02X}"));
        }
    }
    uri
}
