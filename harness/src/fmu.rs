//! Loading FMI 2.0 Co-Simulation FMUs (ours or another tool's) and a safe
//! Rust API over their C functions.
//!
//! [`Fmu::load`] unzips the FMU into a temporary directory, reads and checks
//! `modelDescription.xml`, and `dlopen`s `binaries/linux64/<modelIdentifier>.so`
//! through fmi-sys's [`Fmi2Binding`]. [`Fmu::instantiate`] gives an
//! [`Instance`], whose methods call the FMU's functions and turn their status
//! into `Result`s. The library and the extracted files live as long as the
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

use std::collections::VecDeque;
use std::ffi::{c_void, CStr, CString};
use std::fmt;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, Once};

use fmi_sys::fmi2 as sys;
use fmi_sys::fmi2::Fmi2Binding;
use model_description::{Causality, ModelDescription, ScalarVariable, Severity, Violation};

/// The platform folder this harness loads binaries from.
pub const PLATFORM: &str = "linux64";

/// The functions every FMI 2.0 FMU must export (section 2.1.x: common
/// functions and functions for Co-Simulation). `harness validate` reports
/// any that is missing.
pub const MANDATORY_FUNCTIONS: &[&str] = &[
    // Common to ME and CS.
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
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
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    // Co-Simulation.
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

/// The functions [`Fmu::load`] requires: those the harness calls on every
/// FMU. Functions for optional capabilities are required only when the
/// description claims the capability (see [`Fmu::load`]).
pub const REQUIRED_FUNCTIONS: &[&str] = &[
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
    "fmi2DoStep",
];

// ---------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------

/// Why an FMU could not be loaded. Every variant names the FMU file.
#[derive(Debug, thiserror::Error)]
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
    #[error("{path}: no binaries/{PLATFORM}/{identifier}.so: {found}")]
    NoBinary { path: PathBuf, identifier: String, found: String },
    #[error("{path}: cannot load {}: {reason}", .library.display())]
    Dlopen { path: PathBuf, library: PathBuf, reason: String },
    #[error("{path}: binaries/{PLATFORM}/{identifier}.so does not export {}", .missing.join(", "))]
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
        " (it is a Model Exchange FMU; the harness runs Co-Simulation FMUs only)"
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
#[error("{instance}: {function} returned {status}: {message}")]
pub struct FmiError {
    pub instance: String,
    pub function: &'static str,
    pub status: Status,
    pub message: String,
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
// The logger
// ---------------------------------------------------------------------------

/// How many messages are kept per instance for [`FmiError::message`].
const KEPT_MESSAGES: usize = 6;

/// The log of one instance: its last warning, error and discard messages.
/// The FMU's logger callback finds it through the `componentEnvironment`
/// the instance was created with, not by the instance's name, which other
/// instances (on other threads) may share.
struct InstanceLog {
    name: String,
    kept: Mutex<VecDeque<String>>,
}

impl InstanceLog {
    fn new(name: &str) -> Arc<InstanceLog> {
        Arc::new(InstanceLog { name: name.to_string(), kept: Mutex::new(VecDeque::new()) })
    }

    fn keep(&self, message: String) {
        let mut kept = self.kept.lock().unwrap_or_else(|e| e.into_inner());
        if kept.len() == KEPT_MESSAGES {
            kept.pop_front();
        }
        kept.push_back(message);
    }

    /// Takes (and clears) the kept messages, joined by "; ".
    fn take(&self) -> String {
        let mut kept = self.kept.lock().unwrap_or_else(|e| e.into_inner());
        kept.drain(..).collect::<Vec<_>>().join("; ")
    }
}

/// What the printing of FMU messages shares across instances.
struct Printing {
    /// Live [`QuietFmus`] guards: FMU warnings and errors are kept, not printed.
    quiet: AtomicUsize,
    /// FMU messages kept but not printed while quiet.
    unshown: AtomicU64,
}

static PRINTING: Printing = Printing { quiet: AtomicUsize::new(0), unshown: AtomicU64::new(0) };

/// While one lives, FMU warnings and errors are not printed; they are still
/// kept for [`FmiError::message`]. The diagnosis holds one over its trial
/// simulations, whose parameter values it chose itself: hundreds of runs
/// each repeat the units' warnings about them.
pub struct QuietFmus(());

impl QuietFmus {
    pub fn new() -> QuietFmus {
        PRINTING.quiet.fetch_add(1, Ordering::Relaxed);
        QuietFmus(())
    }

    /// FMU messages not printed so far (while any guard lived).
    pub fn unshown() -> u64 {
        PRINTING.unshown.load(Ordering::Relaxed)
    }
}

impl Default for QuietFmus {
    fn default() -> Self {
        QuietFmus::new()
    }
}

impl Drop for QuietFmus {
    fn drop(&mut self) {
        PRINTING.quiet.fetch_sub(1, Ordering::Relaxed);
    }
}

/// Prints the harness's own warnings and errors (the `log` crate's records)
/// to stderr, prefixed by their target (an instance's name, where they are
/// about one). Info and below are not printed.
struct StderrLogger;

impl log::Log for StderrLogger {
    fn enabled(&self, metadata: &log::Metadata) -> bool {
        metadata.level() <= log::Level::Warn
    }

    fn log(&self, record: &log::Record) {
        if self.enabled(record.metadata()) {
            let label = if record.level() == log::Level::Error { "error" } else { "warning" };
            eprintln!("{}: {label}: {}", record.target(), record.args());
        }
    }

    fn flush(&self) {}
}

/// Installs [`StderrLogger`] for the `log` crate, unless a logger is
/// installed already (a later call, or an embedding program's own logger,
/// changes nothing). FMU messages do not go through it: they reach
/// [`harness_fmu_message`] directly.
pub fn install_logger() {
    static LOGGER: StderrLogger = StderrLogger;
    if log::set_logger(&LOGGER).is_ok() {
        log::set_max_level(log::LevelFilter::Warn);
    }
}

extern "C" {
    /// csrc/fmu_logger.c: formats the message, then calls [`harness_fmu_message`].
    fn harness_fmu_logger(
        environment: sys::fmi2ComponentEnvironment,
        instance_name: sys::fmi2String,
        status: sys::fmi2Status,
        category: sys::fmi2String,
        message: sys::fmi2String,
        ...
    );
}

/// One formatted FMU message (from csrc/fmu_logger.c). Info messages
/// (fmi2OK) are dropped; warnings, errors and discard reasons are kept in
/// the instance's log and printed to stderr, prefixed by the instance's name,
/// unless a [`QuietFmus`] lives.
#[no_mangle]
extern "C" fn harness_fmu_message(
    environment: sys::fmi2ComponentEnvironment,
    instance_name: sys::fmi2String,
    status: sys::fmi2Status,
    _category: sys::fmi2String,
    message: sys::fmi2String,
) {
    // Nothing may unwind into the FMU's C code.
    let _ = std::panic::catch_unwind(|| {
        let label = match Status::from_raw(status) {
            Status::Ok => return,
            Status::Warning => "warning",
            Status::Discard => "discard",
            Status::Error => "error",
            Status::Fatal => "fatal",
            Status::Pending => "pending",
        };
        let text = |p: sys::fmi2String| {
            // SAFETY: the logger's strings are NUL-terminated (or NULL).
            (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned())
        };
        let message = text(message).unwrap_or_default();
        // SAFETY: the environment is the `InstanceLog` the instance was created
        // with (`Arc::as_ptr`), alive until after fmi2FreeInstance (see `Core`).
        let log = (!environment.is_null()).then(|| unsafe { &*(environment as *const InstanceLog) });
        let name = match log {
            Some(log) => log.name.clone(),
            None => text(instance_name).unwrap_or_else(|| "(unnamed instance)".into()),
        };
        if let Some(log) = log {
            // Errors as they are; the others labelled.
            log.keep(if label == "error" { message.clone() } else { format!("{label}: {message}") });
        }
        if PRINTING.quiet.load(Ordering::Relaxed) > 0 {
            PRINTING.unshown.fetch_add(1, Ordering::Relaxed);
        } else if label != "discard" {
            eprintln!("{name}: {label}: {message}");
        }
    });
}

// ---------------------------------------------------------------------------
// The FMU
// ---------------------------------------------------------------------------

/// What the library, its instances and their states share.
struct Shared {
    /// Declared before `dir`: the library is unloaded before its file is removed.
    binding: Fmi2Binding,
    dir: tempfile::TempDir,
}

/// A loaded FMU: its description and its library. Instances keep the library
/// and the extracted files alive after the `Fmu` is dropped.
pub struct Fmu {
    /// The .fmu file.
    pub path: PathBuf,
    pub description: ModelDescription,
    /// Rule-check violations that do not prevent running the FMU (both
    /// severities: errors of the standard the harness can live with, e.g.
    /// undeclared units or missing InitialUnknowns, and warnings).
    pub warnings: Vec<Violation>,
    shared: Arc<Shared>,
}

impl fmt::Debug for Fmu {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Fmu")
            .field("path", &self.path)
            .field("model", &self.description.model_name)
            .field("dir", &self.shared.dir.path())
            .finish()
    }
}

/// The most bytes the entries of an FMU may extract to, all together
/// (1 GiB; the environment variable `HARNESS_MAX_EXTRACTED_BYTES` sets
/// another). A ZIP bomb is refused before anything is written.
pub const MAX_EXTRACTED_BYTES: u64 = 1 << 30;
/// The most bytes `modelDescription.xml` may have (64 MiB; the largest
/// description of the Modelica Association's cross-check FMUs is under 20 MB).
pub const MAX_DESCRIPTION_BYTES: u64 = 64 << 20;
/// The highest ratio of an entry's extracted size to its compressed size,
/// for entries over [`RATIO_FROM_BYTES`]: deflate reaches about 1030:1 on
/// zeros, binaries and descriptions stay under 30:1.
pub const MAX_RATIO: u64 = 200;
/// Entries up to this size are not held to [`MAX_RATIO`] (1 MiB).
pub const RATIO_FROM_BYTES: u64 = 1 << 20;

/// The limit on the extracted size in force.
pub fn max_extracted_bytes() -> u64 {
    std::env::var("HARNESS_MAX_EXTRACTED_BYTES").ok().and_then(|v| v.trim().parse().ok()).unwrap_or(MAX_EXTRACTED_BYTES)
}

/// Why an entry's path is refused: absolute (`/x`, `\\x`, `C:`), or with a
/// `..` component. The same rule for `info`, `run` and `validate`.
pub fn entry_path_problem(name: &str) -> Option<&'static str> {
    let b = name.as_bytes();
    if name.starts_with('/') || name.starts_with('\\') || (b.len() >= 2 && b[1] == b':') {
        return Some("has an absolute path; FMU paths are relative to the archive root");
    }
    if name.split(['/', '\\']).any(|c| c == "..") {
        return Some("has a \"..\" component; it would be extracted outside the FMU folder");
    }
    None
}

/// Checks the sizes the archive declares, without extracting anything: no
/// entry over the ratio, the description under its cap, the total under
/// [`max_extracted_bytes`]. The extraction then holds every entry to its
/// declared size (a header that lies is caught while copying).
pub(crate) fn check_sizes<R: std::io::Read + std::io::Seek>(
    path: &Path,
    archive: &mut zip::ZipArchive<R>,
) -> Result<(), LoadError> {
    let limit = max_extracted_bytes();
    let mut total: u64 = 0;
    for i in 0..archive.len() {
        let Ok(entry) = archive.by_index_raw(i) else { continue };
        let name = entry.name().map(|n| n.to_string()).unwrap_or_else(|_| format!("#{i}"));
        let size = entry.size();
        let packed = entry.compressed_size().max(1);
        if size > RATIO_FROM_BYTES && size / packed > MAX_RATIO {
            return Err(LoadError::TooLarge {
                path: path.to_path_buf(),
                reason: format!(
                    "entry \"{name}\" extracts to {size} bytes from {packed}, a ratio of {}:1 (the limit is {MAX_RATIO}:1 for entries over {RATIO_FROM_BYTES} bytes): a ZIP bomb?",
                    size / packed
                ),
            });
        }
        if name == "modelDescription.xml" && size > MAX_DESCRIPTION_BYTES {
            return Err(LoadError::TooLarge {
                path: path.to_path_buf(),
                reason: format!("modelDescription.xml has {size} bytes; the limit is {MAX_DESCRIPTION_BYTES} bytes"),
            });
        }
        total = total.saturating_add(size);
        if total > limit {
            return Err(LoadError::TooLarge {
                path: path.to_path_buf(),
                reason: format!(
                    "the entries extract to more than {limit} bytes (at \"{name}\"); set HARNESS_MAX_EXTRACTED_BYTES to allow more"
                ),
            });
        }
    }
    Ok(())
}

/// Copies an entry into `out`, at most its declared size: more is refused
/// (a header that understates the size).
pub(crate) fn copy_bounded(
    entry: &mut zip::read::ZipFile<'_, impl std::io::Read>,
    out: &mut impl std::io::Write,
) -> Result<u64, String> {
    let declared = entry.size();
    let n = std::io::copy(&mut entry.take(declared.saturating_add(1)), out).map_err(|e| e.to_string())?;
    if n > declared {
        return Err(format!("is larger than its declared uncompressed size ({declared} bytes)"));
    }
    Ok(n)
}

/// Reads the whole entry `name` of an archive (at most `max` bytes), or None if there is none.
fn read_entry<R: std::io::Read + std::io::Seek>(
    archive: &mut zip::ZipArchive<R>,
    name: &str,
    max: u64,
) -> Option<Result<Vec<u8>, String>> {
    let mut file = archive.by_name(name).ok()?;
    if file.size() > max {
        return Some(Err(format!("it has {} bytes; the limit is {max} bytes", file.size())));
    }
    let mut bytes = Vec::new();
    Some(copy_bounded(&mut file, &mut bytes).map(|_| bytes))
}

/// The sizes and the entry paths of an archive, before anything is read.
pub(crate) fn check_entries<R: std::io::Read + std::io::Seek>(
    path: &Path,
    archive: &mut zip::ZipArchive<R>,
) -> Result<(), LoadError> {
    check_sizes(path, archive)?;
    for i in 0..archive.len() {
        let Ok(entry) = archive.by_index_raw(i) else { continue };
        let Ok(name) = entry.name() else { continue };
        if let Some(problem) = entry_path_problem(&name) {
            return Err(LoadError::BadEntry {
                path: path.to_path_buf(),
                entry: name.to_string(),
                reason: problem.into(),
            });
        }
    }
    Ok(())
}

/// An FMU's description, read from the archive alone: nothing is extracted
/// to disk and no binary is loaded, so none of the FMU's code runs
/// (`harness info`).
#[derive(Debug, Clone)]
pub struct Described {
    pub path: PathBuf,
    pub description: ModelDescription,
    /// The rule check's findings (as [`Fmu::warnings`]).
    pub warnings: Vec<Violation>,
}

impl Described {
    /// Reads and checks `modelDescription.xml` (the same limits and entry
    /// checks as [`Fmu::load`]).
    pub fn read(path: &Path) -> Result<Described, LoadError> {
        let mut archive = open_archive(path)?;
        check_entries(path, &mut archive)?;
        let description = read_description(path, &mut archive)?;
        let warnings = model_description::check(&description);
        Ok(Described { path: path.to_path_buf(), description, warnings })
    }

    /// The CoSimulation modelIdentifier.
    pub fn model_identifier(&self) -> &str {
        self.description.co_simulation.as_ref().map_or("", |cs| cs.model_identifier.as_str())
    }
}

/// The name prefix of the folders `Fmu::load` extracts into: the process
/// id in it tells whose a folder is, so that folders of a process that died
/// (an FMU crashed it, it was killed) are found and removed.
pub fn temp_prefix(pid: u32) -> String {
    format!("harness-fmu-{pid}-")
}

/// Removes the extraction folders of `pid` in the temporary directory.
pub fn remove_temp_dirs_of(pid: u32) -> usize {
    let prefix = temp_prefix(pid);
    let mut removed = 0;
    if let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) {
        for e in entries.flatten() {
            if e.file_name().to_str().is_some_and(|n| n.starts_with(&prefix))
                && std::fs::remove_dir_all(e.path()).is_ok()
            {
                removed += 1;
            }
        }
    }
    removed
}

/// Once per process: removes the extraction folders of harness processes
/// that no longer run (their FMU crashed them, or they were killed with
/// SIGKILL, where no handler runs).
pub fn remove_stale_temp_dirs() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) else { return };
        for e in entries.flatten() {
            let name = e.file_name();
            let Some(rest) = name.to_str().and_then(|n| n.strip_prefix("harness-fmu-")) else { continue };
            let Some(pid) = rest.split('-').next().and_then(|p| p.parse::<u32>().ok()) else { continue };
            if pid != std::process::id() && !Path::new(&format!("/proc/{pid}")).exists() {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    });
}

/// On Ctrl-C (SIGINT), SIGTERM or SIGHUP: removes this process's
/// extraction folders, kills a running probe child, and exits with 130.
/// The handler runs on its own thread, so it works while an FMU hangs in a
/// call. Installed once; later calls do nothing.
pub fn install_signal_cleanup() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            crate::validate::kill_probe_child();
            remove_temp_dirs_of(std::process::id());
            eprintln!("harness: interrupted; temporary files removed");
            std::process::exit(130);
        });
    });
}

/// Opens an FMU file as a ZIP archive.
pub(crate) fn open_archive(path: &Path) -> Result<zip::ZipArchive<std::fs::File>, LoadError> {
    let file = match std::fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(LoadError::MissingFile { path: path.to_path_buf() })
        }
        Err(e) => return Err(LoadError::Unreadable { path: path.to_path_buf(), reason: e.to_string() }),
    };
    if file.metadata().is_ok_and(|m| m.is_dir()) {
        return Err(LoadError::Unreadable {
            path: path.to_path_buf(),
            reason: "it is a directory, not an .fmu file".into(),
        });
    }
    zip::ZipArchive::new(file).map_err(|e| LoadError::NotZip { path: path.to_path_buf(), reason: e.to_string() })
}

/// Reads `modelDescription.xml` from the root of an archive (with a hint if
/// it is elsewhere, e.g. the FMU was zipped with its enclosing folder).
pub(crate) fn read_description<R: std::io::Read + std::io::Seek>(
    path: &Path,
    archive: &mut zip::ZipArchive<R>,
) -> Result<ModelDescription, LoadError> {
    let bytes = match read_entry(archive, "modelDescription.xml", MAX_DESCRIPTION_BYTES) {
        Some(Ok(b)) => b,
        Some(Err(e)) => {
            return Err(LoadError::Extract {
                path: path.to_path_buf(),
                entry: "modelDescription.xml".into(),
                reason: e,
            })
        }
        None => {
            let elsewhere: Vec<String> = archive
                .file_names()
                .filter_map(|n| n.ok().map(|n| n.to_string()))
                .filter(|n| n.ends_with("modelDescription.xml") || n.eq_ignore_ascii_case("modelDescription.xml"))
                .collect();
            let hint = match elsewhere.first() {
                Some(n) => format!(
                    " (there is \"{n}\"; it must be exactly \"modelDescription.xml\" at the root: zip the FMU's contents, not its folder)"
                ),
                None => String::new(),
            };
            return Err(LoadError::NoDescription { path: path.to_path_buf(), hint });
        }
    };
    let text = String::from_utf8(bytes)
        .map_err(|e| LoadError::Description { path: path.to_path_buf(), message: format!("not UTF-8: {e}") })?;
    model_description::from_str(&text)
        .map_err(|e| LoadError::Description { path: path.to_path_buf(), message: e.to_string() })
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
    if let Some(cs) = &md.co_simulation {
        let id = &cs.model_identifier;
        let c_ident = id.chars().next().is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
            && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        if !c_ident {
            err(
                "CoSimulation",
                format!("modelIdentifier=\"{id}\" is not a C identifier, so it cannot name the binary"),
            );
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
fn describe_binaries(dir: &Path, identifier: &str) -> String {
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
            "the FMU has no binaries folder, only sources/ (a source-code FMU: compile it for linux64 first)".into()
        } else {
            "the FMU has no binaries folder".into()
        };
    }
    match platforms.iter().find(|(p, _)| p == PLATFORM) {
        Some((_, files)) => format!(
            "binaries/{PLATFORM} has {} (the CoSimulation modelIdentifier is \"{identifier}\")",
            if files.is_empty() { "no files".to_string() } else { files.join(", ") }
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

/// Extracts every entry of the archive under `dir`, refusing entries that
/// would land outside it (absolute paths, `..`).
fn extract(path: &Path, archive: &mut zip::ZipArchive<std::fs::File>, dir: &Path) -> Result<(), LoadError> {
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).map_err(|e| LoadError::Extract {
            path: path.to_path_buf(),
            entry: format!("#{i}"),
            reason: e.to_string(),
        })?;
        let name = entry.name().map(|n| n.to_string()).unwrap_or_else(|_| format!("#{i}"));
        let fail = |reason: String| LoadError::Extract { path: path.to_path_buf(), entry: name.clone(), reason };
        if let Some(problem) = entry_path_problem(&name) {
            return Err(LoadError::BadEntry { path: path.to_path_buf(), entry: name, reason: problem.into() });
        }
        let Some(relative) = entry.enclosed_name() else {
            return Err(fail("the path is absolute or leaves the archive with \"..\"".into()));
        };
        let target = dir.join(relative);
        if entry.is_dir() {
            std::fs::create_dir_all(&target).map_err(|e| fail(e.to_string()))?;
            continue;
        }
        if entry.is_symlink() {
            // Not needed by any FMU, and a link could point anywhere: skip it.
            log::warn!(target: "harness", "{}: skipping symbolic link \"{name}\"", path.display());
            continue;
        }
        if let Some(parent) = target.parent() {
            std::fs::create_dir_all(parent).map_err(|e| fail(e.to_string()))?;
        }
        let mut out = std::fs::File::create(&target).map_err(|e| fail(e.to_string()))?;
        copy_bounded(&mut entry, &mut out).map_err(fail)?;
    }
    Ok(())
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
    /// ([`REQUIRED_FUNCTIONS`]) and those of the capabilities the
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
        let p = || path.to_path_buf();
        let mut archive = open_archive(path)?;
        check_entries(path, &mut archive)?;
        let description = read_description(path, &mut archive)?;
        let Some(cs) = &description.co_simulation else {
            return Err(LoadError::NotCoSimulation { path: p(), model_exchange: description.model_exchange.is_some() });
        };
        let blocking = blocking_problems(&description);
        if !blocking.is_empty() {
            return Err(LoadError::Rules { path: p(), errors: blocking });
        }
        let warnings = model_description::check(&description);
        let identifier = cs.model_identifier.clone();

        remove_stale_temp_dirs();
        let dir = tempfile::Builder::new().prefix(&temp_prefix(std::process::id())).tempdir().map_err(|e| {
            LoadError::Extract {
                path: p(),
                entry: "(all)".into(),
                reason: format!("cannot create a temporary directory: {e}"),
            }
        })?;
        extract(path, &mut archive, dir.path())?;

        let library = dir.path().join("binaries").join(PLATFORM).join(format!("{identifier}.so"));
        if !library.is_file() {
            return Err(LoadError::NoBinary {
                path: p(),
                found: describe_binaries(dir.path(), &identifier),
                identifier,
            });
        }
        // SAFETY: loading a library runs its initializers; an FMU is trusted
        // code by nature (`harness validate` probes an FMU in a child process).
        let binding = unsafe { Fmi2Binding::new(&library) }.map_err(|e| LoadError::Dlopen {
            path: p(),
            library: library.clone(),
            reason: e.to_string(),
        })?;

        let flag = |v: Option<bool>| v.unwrap_or(false);
        let mut needed: Vec<&str> = REQUIRED_FUNCTIONS.to_vec();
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
        Ok(Fmu { path: p(), description, warnings, shared: Arc::new(Shared { binding, dir }) })
    }

    /// The description part (what `harness info` shows).
    pub fn described(&self) -> Described {
        Described { path: self.path.clone(), description: self.description.clone(), warnings: self.warnings.clone() }
    }

    /// The extracted library (`binaries/linux64/<modelIdentifier>.so`), loaded
    /// as long as this `Fmu` or one of its instances lives: opened again
    /// (dlopen of the same file), it is the same library, with the same
    /// statics (`harness/tests/allocations.rs` reads a counter in it).
    pub fn library_path(&self) -> PathBuf {
        self.shared.dir.path().join("binaries").join(PLATFORM).join(format!("{}.so", self.model_identifier()))
    }

    /// The CoSimulation modelIdentifier (the binary's name).
    pub fn model_identifier(&self) -> &str {
        self.description.co_simulation.as_ref().map_or("", |cs| cs.model_identifier.as_str())
    }

    /// Where the FMU was extracted.
    pub fn unzip_dir(&self) -> &Path {
        self.shared.dir.path()
    }

    /// The FMI functions of the list that the binary does not export.
    pub fn missing_functions(&self, names: &[&str]) -> Vec<String> {
        names.iter().filter(|f| !has_function(&self.shared.binding, f)).map(|f| f.to_string()).collect()
    }

    /// `fmi2GetVersion()` and `fmi2GetTypesPlatform()` of the binary (None where not exported or NULL).
    pub fn version_and_platform(&self) -> (Option<String>, Option<String>) {
        let b = &self.shared.binding;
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
        file_uri(&self.shared.dir.path().join("resources"))
    }

    /// The variable with this name.
    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.description.variable(name)
    }

    /// Creates a Co-Simulation instance with the description's GUID.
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
        let Ok(f) = &self.shared.binding.fmi2Instantiate else {
            return Err(fail("the FMU does not export fmi2Instantiate".into()));
        };
        // SAFETY: valid NUL-terminated strings and callbacks, all kept alive
        // in the instance for as long as the FMU may use them.
        let component = unsafe {
            f(
                name_c.as_ptr(),
                sys::fmi2Type_fmi2CoSimulation,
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
            shared: self.shared.clone(),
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

// ---------------------------------------------------------------------------
// Instances
// ---------------------------------------------------------------------------

/// The component and what must outlive it; freed (fmi2FreeInstance) when the
/// instance and all its states are dropped.
struct Core {
    shared: Arc<Shared>,
    component: sys::fmi2Component,
    name: String,
    _name_c: CString,
    _guid_c: CString,
    _resources_c: CString,
    _callbacks: Box<sys::fmi2CallbackFunctions>,
    /// The callbacks' componentEnvironment: dropped after fmi2FreeInstance.
    log: Arc<InstanceLog>,
}

// SAFETY: the component is used by one Instance (and its states, which are
// used with it), from one thread at a time, as FMI 2.0 allows.
unsafe impl Send for Core {}
unsafe impl Sync for Core {}

impl Drop for Core {
    fn drop(&mut self) {
        if let Ok(f) = &self.shared.binding.fmi2FreeInstance {
            // SAFETY: the component came from fmi2Instantiate and is freed once.
            unsafe { f(self.component) };
        }
    }
}

/// An FMU instance. Dropping it calls fmi2FreeInstance (once its
/// [`FmuState`]s are dropped too: they keep it alive).
pub struct Instance {
    component: sys::fmi2Component,
    core: Arc<Core>,
    /// Reused buffer for fmi2Boolean arrays.
    bools: Vec<sys::fmi2Boolean>,
    warnings_logged: u32,
}

// SAFETY: FMI allows calling one instance from one thread at a time; `&mut self` ensures that.
unsafe impl Send for Instance {}

/// An FMU state from `fmi2GetFMUstate`, freed with `fmi2FreeFMUstate` on drop.
/// It keeps its instance's component alive. Drop it on the thread that uses
/// the instance (or while the instance is idle).
pub struct FmuState {
    ptr: sys::fmi2FMUstate,
    core: Arc<Core>,
}

// SAFETY: see Instance; the state is only used together with its instance.
unsafe impl Send for FmuState {}

impl Drop for FmuState {
    fn drop(&mut self) {
        if self.ptr.is_null() {
            return;
        }
        if let Ok(f) = &self.core.shared.binding.fmi2FreeFMUstate {
            // SAFETY: a state of this component, freed once.
            unsafe { f(self.core.component, &mut self.ptr) };
        }
    }
}

impl fmt::Debug for FmuState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "FmuState({} @ {:p})", self.core.name, self.ptr)
    }
}

impl fmt::Debug for Instance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Instance({})", self.core.name)
    }
}

/// Calls an FMI function of the binding, or returns the "not exported" error.
macro_rules! call {
    ($self:ident, $f:ident ( $($arg:expr),* )) => {{
        match &$self.core.shared.binding.$f {
            // SAFETY: arguments as the standard asks; checked by the callers.
            Ok(f) => unsafe { f($($arg),*) },
            Err(_) => return Err($self.harness_error(stringify!($f), "the FMU does not export this function".into())),
        }
    }};
}

/// How many fmi2Warning statuses are logged per instance before going quiet.
const LOGGED_WARNINGS: u32 = 10;

impl Instance {
    pub fn name(&self) -> &str {
        &self.core.name
    }

    /// Takes the messages the instance logged since the last error (warnings,
    /// errors, discard reasons), joined by "; ".
    pub fn take_messages(&self) -> String {
        self.core.log.take()
    }

    #[inline]
    fn check(&mut self, function: &'static str, status: sys::fmi2Status) -> Result<(), FmiError> {
        if status == sys::fmi2Status_fmi2OK {
            Ok(())
        } else {
            self.not_ok(function, status)
        }
    }

    #[cold]
    #[inline(never)]
    fn not_ok(&mut self, function: &'static str, status: sys::fmi2Status) -> Result<(), FmiError> {
        match Status::from_raw(status) {
            Status::Ok => Ok(()),
            Status::Warning => {
                self.warning(function);
                Ok(())
            }
            s => Err(self.error(function, s)),
        }
    }

    #[cold]
    fn warning(&mut self, function: &'static str) {
        self.warnings_logged += 1;
        if self.warnings_logged <= LOGGED_WARNINGS {
            let more = if self.warnings_logged == LOGGED_WARNINGS {
                " (further fmi2Warning statuses are not reported)"
            } else {
                ""
            };
            log::warn!(target: &self.core.name, "{function} returned fmi2Warning{more}");
        }
    }

    #[cold]
    fn error(&self, function: &'static str, status: Status) -> FmiError {
        let mut message = self.core.log.take();
        if status == Status::Pending && message.is_empty() {
            message = "asynchronous steps (fmi2Pending) are not supported by the harness".into();
        }
        FmiError { instance: self.core.name.clone(), function, status, message }
    }

    #[cold]
    fn harness_error(&self, function: &'static str, message: String) -> FmiError {
        FmiError { instance: self.core.name.clone(), function, status: Status::Error, message }
    }

    #[inline]
    fn same_len(&self, function: &'static str, a: usize, b: usize) -> Result<(), FmiError> {
        if a == b {
            Ok(())
        } else {
            Err(self.harness_error(function, format!("called with {a} value references and {b} values")))
        }
    }

    pub fn setup_experiment(&mut self, tolerance: Option<f64>, start: f64, stop: Option<f64>) -> Result<(), FmiError> {
        let c = self.component;
        let s = call!(
            self,
            fmi2SetupExperiment(
                c,
                tolerance.is_some() as sys::fmi2Boolean,
                tolerance.unwrap_or(0.0),
                start,
                stop.is_some() as sys::fmi2Boolean,
                stop.unwrap_or(0.0)
            )
        );
        self.check("fmi2SetupExperiment", s)
    }

    pub fn enter_initialization_mode(&mut self) -> Result<(), FmiError> {
        let c = self.component;
        let s = call!(self, fmi2EnterInitializationMode(c));
        self.check("fmi2EnterInitializationMode", s)
    }

    pub fn exit_initialization_mode(&mut self) -> Result<(), FmiError> {
        let c = self.component;
        let s = call!(self, fmi2ExitInitializationMode(c));
        self.check("fmi2ExitInitializationMode", s)
    }

    /// fmi2SetDebugLogging; `categories` empty means all.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Result<(), FmiError> {
        let owned: Vec<CString> =
            categories.iter().map(|c| CString::new(*c)).collect::<Result<_, _>>().map_err(|_| {
                self.harness_error("fmi2SetDebugLogging", "a category name contains a NUL character".into())
            })?;
        let ptrs: Vec<sys::fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        let c = self.component;
        let s = call!(self, fmi2SetDebugLogging(c, on as sys::fmi2Boolean, ptrs.len(), ptrs.as_ptr()));
        self.check("fmi2SetDebugLogging", s)
    }

    #[inline]
    pub fn get_real(&mut self, vr: &[u32], out: &mut [f64]) -> Result<(), FmiError> {
        self.same_len("fmi2GetReal", vr.len(), out.len())?;
        let c = self.component;
        let s = call!(self, fmi2GetReal(c, vr.as_ptr(), vr.len(), out.as_mut_ptr()));
        self.check("fmi2GetReal", s)
    }

    #[inline]
    pub fn set_real(&mut self, vr: &[u32], values: &[f64]) -> Result<(), FmiError> {
        self.same_len("fmi2SetReal", vr.len(), values.len())?;
        let c = self.component;
        let s = call!(self, fmi2SetReal(c, vr.as_ptr(), vr.len(), values.as_ptr()));
        self.check("fmi2SetReal", s)
    }

    #[inline]
    pub fn get_integer(&mut self, vr: &[u32], out: &mut [i32]) -> Result<(), FmiError> {
        self.same_len("fmi2GetInteger", vr.len(), out.len())?;
        let c = self.component;
        let s = call!(self, fmi2GetInteger(c, vr.as_ptr(), vr.len(), out.as_mut_ptr()));
        self.check("fmi2GetInteger", s)
    }

    #[inline]
    pub fn set_integer(&mut self, vr: &[u32], values: &[i32]) -> Result<(), FmiError> {
        self.same_len("fmi2SetInteger", vr.len(), values.len())?;
        let c = self.component;
        let s = call!(self, fmi2SetInteger(c, vr.as_ptr(), vr.len(), values.as_ptr()));
        self.check("fmi2SetInteger", s)
    }

    pub fn get_boolean(&mut self, vr: &[u32], out: &mut [bool]) -> Result<(), FmiError> {
        self.same_len("fmi2GetBoolean", vr.len(), out.len())?;
        self.bools.clear();
        self.bools.resize(vr.len(), 0);
        let (c, p) = (self.component, self.bools.as_mut_ptr());
        let s = call!(self, fmi2GetBoolean(c, vr.as_ptr(), vr.len(), p));
        self.check("fmi2GetBoolean", s)?;
        for (o, &b) in out.iter_mut().zip(&self.bools) {
            *o = b != 0;
        }
        Ok(())
    }

    pub fn set_boolean(&mut self, vr: &[u32], values: &[bool]) -> Result<(), FmiError> {
        self.same_len("fmi2SetBoolean", vr.len(), values.len())?;
        self.bools.clear();
        self.bools.extend(values.iter().map(|&b| b as sys::fmi2Boolean));
        let (c, p) = (self.component, self.bools.as_ptr());
        let s = call!(self, fmi2SetBoolean(c, vr.as_ptr(), vr.len(), p));
        self.check("fmi2SetBoolean", s)
    }

    /// fmi2GetString; the strings are copied (the FMU's pointers are only
    /// valid until its next call). A NULL string reads as "".
    pub fn get_string(&mut self, vr: &[u32]) -> Result<Vec<String>, FmiError> {
        let mut ptrs: Vec<sys::fmi2String> = vec![std::ptr::null(); vr.len()];
        let c = self.component;
        let s = call!(self, fmi2GetString(c, vr.as_ptr(), vr.len(), ptrs.as_mut_ptr()));
        self.check("fmi2GetString", s)?;
        Ok(ptrs
            .iter()
            .map(|&p| {
                if p.is_null() {
                    String::new()
                } else {
                    // SAFETY: the FMU returns NUL-terminated strings, valid until its next call.
                    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                }
            })
            .collect())
    }

    pub fn set_string(&mut self, vr: &[u32], values: &[&str]) -> Result<(), FmiError> {
        self.same_len("fmi2SetString", vr.len(), values.len())?;
        let owned: Vec<CString> = values
            .iter()
            .map(|v| CString::new(*v))
            .collect::<Result<_, _>>()
            .map_err(|_| self.harness_error("fmi2SetString", "a value contains a NUL character".into()))?;
        let ptrs: Vec<sys::fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        let c = self.component;
        let s = call!(self, fmi2SetString(c, vr.as_ptr(), vr.len(), ptrs.as_ptr()));
        self.check("fmi2SetString", s)
    }

    #[inline]
    pub fn set_real_input_derivatives(&mut self, vr: &[u32], order: &[i32], values: &[f64]) -> Result<(), FmiError> {
        self.same_len("fmi2SetRealInputDerivatives", vr.len(), order.len())?;
        self.same_len("fmi2SetRealInputDerivatives", vr.len(), values.len())?;
        let c = self.component;
        let s = call!(self, fmi2SetRealInputDerivatives(c, vr.as_ptr(), vr.len(), order.as_ptr(), values.as_ptr()));
        self.check("fmi2SetRealInputDerivatives", s)
    }

    #[inline]
    pub fn get_real_output_derivatives(&mut self, vr: &[u32], order: &[i32], out: &mut [f64]) -> Result<(), FmiError> {
        self.same_len("fmi2GetRealOutputDerivatives", vr.len(), order.len())?;
        self.same_len("fmi2GetRealOutputDerivatives", vr.len(), out.len())?;
        let c = self.component;
        let s = call!(self, fmi2GetRealOutputDerivatives(c, vr.as_ptr(), vr.len(), order.as_ptr(), out.as_mut_ptr()));
        self.check("fmi2GetRealOutputDerivatives", s)
    }

    /// fmi2DoStep. OK and Warning (logged) give `StepResult::Ok`, Discard
    /// gives `StepResult::Discard`; Error, Fatal and Pending are errors.
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64, no_set_prior: bool) -> Result<StepResult, FmiError> {
        let c = self.component;
        let s = call!(self, fmi2DoStep(c, t, h, no_set_prior as sys::fmi2Boolean));
        if s == sys::fmi2Status_fmi2OK {
            return Ok(StepResult::Ok);
        }
        if s == sys::fmi2Status_fmi2Discard {
            return Ok(StepResult::Discard);
        }
        self.not_ok("fmi2DoStep", s).map(|_| StepResult::Ok)
    }

    /// fmi2GetRealStatus(fmi2LastSuccessfulTime): after a discarded step, the
    /// time up to which the FMU did integrate.
    pub fn last_successful_time(&mut self) -> Result<f64, FmiError> {
        let mut t = 0.0;
        let c = self.component;
        let s = call!(self, fmi2GetRealStatus(c, sys::fmi2StatusKind_fmi2LastSuccessfulTime, &mut t));
        self.check("fmi2GetRealStatus", s)?;
        Ok(t)
    }

    /// fmi2GetFMUstate into a new state.
    pub fn get_state(&mut self) -> Result<FmuState, FmiError> {
        let mut ptr: sys::fmi2FMUstate = std::ptr::null_mut();
        let c = self.component;
        let s = call!(self, fmi2GetFMUstate(c, &mut ptr));
        // Owned from here on, so that it is freed even if the status is not OK.
        let state = FmuState { ptr, core: self.core.clone() };
        self.check("fmi2GetFMUstate", s)?;
        if state.ptr.is_null() {
            return Err(self.harness_error("fmi2GetFMUstate", "returned OK but no state (NULL)".into()));
        }
        Ok(state)
    }

    fn check_owner(&self, function: &'static str, state: &FmuState) -> Result<(), FmiError> {
        if Arc::ptr_eq(&state.core, &self.core) {
            Ok(())
        } else {
            Err(self.harness_error(function, format!("the state belongs to instance \"{}\"", state.core.name)))
        }
    }

    pub fn set_state(&mut self, state: &FmuState) -> Result<(), FmiError> {
        self.check_owner("fmi2SetFMUstate", state)?;
        let c = self.component;
        let s = call!(self, fmi2SetFMUstate(c, state.ptr));
        self.check("fmi2SetFMUstate", s)
    }

    /// fmi2GetFMUstate into an existing state (the FMU reuses its memory).
    pub fn update_state(&mut self, state: &mut FmuState) -> Result<(), FmiError> {
        self.check_owner("fmi2GetFMUstate", state)?;
        let c = self.component;
        let s = call!(self, fmi2GetFMUstate(c, &mut state.ptr));
        self.check("fmi2GetFMUstate", s)
    }

    pub fn serialize_state(&mut self, state: &FmuState) -> Result<Vec<u8>, FmiError> {
        self.check_owner("fmi2SerializeFMUstate", state)?;
        let c = self.component;
        let mut size = 0usize;
        let s = call!(self, fmi2SerializedFMUstateSize(c, state.ptr, &mut size));
        self.check("fmi2SerializedFMUstateSize", s)?;
        let mut bytes = vec![0u8; size];
        let s = call!(self, fmi2SerializeFMUstate(c, state.ptr, bytes.as_mut_ptr() as *mut sys::fmi2Byte, size));
        self.check("fmi2SerializeFMUstate", s)?;
        Ok(bytes)
    }

    pub fn deserialize_state(&mut self, bytes: &[u8]) -> Result<FmuState, FmiError> {
        let mut ptr: sys::fmi2FMUstate = std::ptr::null_mut();
        let c = self.component;
        let s = call!(self, fmi2DeSerializeFMUstate(c, bytes.as_ptr() as *const sys::fmi2Byte, bytes.len(), &mut ptr));
        let state = FmuState { ptr, core: self.core.clone() };
        self.check("fmi2DeSerializeFMUstate", s)?;
        if state.ptr.is_null() {
            return Err(self.harness_error("fmi2DeSerializeFMUstate", "returned OK but no state (NULL)".into()));
        }
        Ok(state)
    }

    pub fn terminate(&mut self) -> Result<(), FmiError> {
        let c = self.component;
        let s = call!(self, fmi2Terminate(c));
        self.check("fmi2Terminate", s)
    }

    pub fn reset(&mut self) -> Result<(), FmiError> {
        let c = self.component;
        let s = call!(self, fmi2Reset(c));
        self.check("fmi2Reset", s)
    }
}

/// Whether a variable can be set before initialization (a non-constant
/// parameter, or an input): what `harness validate` round-trips.
pub fn settable_before_init(v: &ScalarVariable) -> bool {
    match v.causality {
        Causality::Parameter => v.variability() != model_description::Variability::Constant,
        Causality::Input => true,
        _ => false,
    }
}
