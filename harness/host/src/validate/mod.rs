//! `harness validate`: is an FMU a correct FMI 2.0 Co-Simulation FMU that
//! the harness can run?
//!
//! Static checks, in this process, without loading the binary:
//! - the file is a ZIP archive; no entry has an absolute path or a `..`
//!   component (and backslashes are reported);
//! - `modelDescription.xml` is at the root and reads; the FMI 2.0 rule check
//!   of `model-description` (every violation, with its severity);
//! - it is a Co-Simulation FMU; `binaries/<platform>/<modelIdentifier>.<ext>`
//!   for each platform folder (unknown platform names reported), and
//!   `binaries/linux64/<id>.so` present; a platform folder is an FMI 2.0 name
//!   or, as FMI 2.0.4 has it for every other platform, an FMI 3.0 platform
//!   tuple (`aarch64-linux`); a binary for another machine (`win64`, `win32`,
//!   `<arch>-windows`, `<arch>-linux` but `x86_64-linux`) must be a shared
//!   library of that machine (PE DLL or ELF) whose export table names every
//!   mandatory FMI 2.0 function (read from the file, not loaded).
//!
//! Dynamic checks, in a child process (the "probe"): loading the binary,
//! the exported symbols (all mandatory FMI 2.0 common and Co-Simulation
//! functions, missing ones listed; fmi2GetVersion and fmi2GetTypesPlatform),
//! then on fresh instances: a wrong GUID must give NULL; fmi2DoStep before
//! initialization must be refused; the start values of parameters and
//! inputs set and read back (in Initialization Mode) must round-trip;
//! initialization and one DefaultExperiment step must work; if
//! canGetAndSetFMUstate, a step from a restored state must repeat the same
//! values (and from a serialized and deserialized one if
//! canSerializeFMUstate); terminate, reset, and a new initialization and
//! step must work. Freeing an instance twice is NOT probed: it is undefined
//! behaviour in FMI 2.0 and could crash a third-party FMU.
//!
//! Why a child process: a bad FMU can crash (SIGSEGV, abort) or hang inside
//! any call, and `dlopen` runs its initializers. The child is the current
//! executable with the hidden subcommand `harness probe <fmu>` (which calls
//! [`probe_child`]); it writes one line per finding on stdout, prefixed by
//! `HARNESS-PROBE ` and JSON-encoded, so findings made before a crash are
//! kept. The parent waits at most [`PROBE_TIMEOUT`], reports a crash with
//! its signal, the step it happened in and the end of the child's stderr.
//! Tests (whose executable is not `harness`) pass their own command with
//! [`validate_with`] and [`Probe::Command`]; the child finds the FMU's path
//! in the environment variable [`PROBE_ENV`] as well.

//!
//! The module's files: `statics.rs` (the static checks), `parent.rs` (the
//! probe's parent side: the child process, its timeout and its crash),
//! `child.rs` (the probe itself, a function per step).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

mod child;
mod parent;
mod statics;
mod statics3;

pub use child::probe_child;
/// A finding's severity: [`Severity::Info`] for a check passed.
pub use model_description::Severity;
pub use parent::kill_probe_child;

/// The environment variable that gives the probe child the FMU's path.
pub const PROBE_ENV: &str = "HARNESS_PROBE_FMU";
/// The start values the probe sets (`harness validate --set var=value`),
/// one `var=value` a line: the FMU state round trips then run with the
/// unit's options and effects on, not only its defaults.
pub const PROBE_SET_ENV: &str = "HARNESS_PROBE_SET";
/// How long the probe may take before it is killed.
pub const PROBE_TIMEOUT: Duration = Duration::from_secs(60);
/// What starts each line of the probe child's findings on its stdout.
const MARK: &str = "HARNESS-PROBE ";

/// One finding: its severity, the check it comes from (`file`, `zip`,
/// `description`, `rules`, `binary`, `probe: <step>`...), and what was found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Finding {
    pub severity: Severity,
    pub check: String,
    pub message: String,
}

#[derive(Debug, Clone)]
pub struct Report {
    pub path: PathBuf,
    pub findings: Vec<Finding>,
}

impl Report {
    fn new(path: &Path) -> Self {
        Report { path: path.to_path_buf(), findings: Vec::new() }
    }

    fn push(&mut self, severity: Severity, check: &str, message: impl Into<String>) {
        self.findings.push(Finding { severity, check: check.to_string(), message: message.into() });
    }

    /// No finding of severity Error.
    pub fn ok(&self) -> bool {
        self.errors().next().is_none()
    }

    pub fn errors(&self) -> impl Iterator<Item = &Finding> {
        self.findings.iter().filter(|f| f.severity == Severity::Error)
    }

    pub fn warnings(&self) -> impl Iterator<Item = &Finding> {
        self.findings.iter().filter(|f| f.severity == Severity::Warning)
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "validate {}", self.path.display())?;
        for x in &self.findings {
            let level = match x.severity {
                Severity::Info => "ok",
                Severity::Warning => "warning",
                Severity::Error => "ERROR",
            };
            writeln!(f, "  {level:<8}[{}] {}", x.check, x.message)?;
        }
        let (e, w) = (self.errors().count(), self.warnings().count());
        writeln!(f, "{}: {e} error(s), {w} warning(s)", if e == 0 { "valid" } else { "NOT valid" })
    }
}

/// How the dynamic probe is run.
pub enum Probe {
    /// The current executable with `probe <fmu>` (the `harness` binary's
    /// hidden subcommand). Refused if the current executable is not `harness`.
    CurrentExe,
    /// This command, with [`PROBE_ENV`] set to the FMU's absolute path; it
    /// must call [`probe_child`] with that path (tests use their own binary).
    Command(Command),
    /// No dynamic probe (reported as skipped).
    Skip,
}

pub fn validate_with(path: &Path, probe: Probe) -> Report {
    validate_set(path, probe, &[])
}

/// Like [`validate_with`], the probe setting these start values (`var=value`,
/// read by [`crate::assignment`] and [`crate::value::resolve`]: enumeration
/// and mode-switch items by name or by number) before initialization.
pub fn validate_set(path: &Path, probe: Probe, set: &[String]) -> Report {
    let mut report = Report::new(path);
    match statics::static_checks(path, &mut report) {
        Ok(()) => parent::run_probe(path, probe, set, &mut report),
        Err(why) => report.push(Severity::Info, "probe", why),
    }
    report
}

/// A line of the probe child's stdout, after [`MARK`]: JSON.
#[derive(Serialize, Deserialize)]
enum Line {
    Step(String),
    Finding(Finding),
    Done,
}
