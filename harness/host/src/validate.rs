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

use crate::archive;
use crate::fmu::{self, Fmu, StepResult, MANDATORY_FUNCTIONS, PLATFORM};
use model_description::{ModelDescription, ScalarVariable, VariableKind};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The environment variable that gives the probe child the FMU's path.
pub const PROBE_ENV: &str = "HARNESS_PROBE_FMU";
/// The start values the probe sets (`harness validate --set var=value`),
/// one `var=value` a line: the FMU state round trips then run with the
/// unit's options and effects on, not only its defaults.
pub const PROBE_SET_ENV: &str = "HARNESS_PROBE_SET";
/// The steps compared after an FMU state is restored.
const ROUND_TRIP_STEPS: usize = 20;
/// How long the probe may take before it is killed.
pub const PROBE_TIMEOUT: Duration = Duration::from_secs(60);
const MARK: &str = "HARNESS-PROBE ";
/// The platform folders FMI 2.0 names (x86 only: "32" is 32-bit x86, "64" 64-bit x86).
const PLATFORMS: &[&str] = &["win32", "win64", "linux32", "linux64", "darwin32", "darwin64"];
/// FMI 3.0's platform tuples `<arch>-<sys>` (FMI 3.0 section 2.5.1.4.1),
/// which FMI 2.0.4 (section 2.3) prescribes for every other platform.
const TUPLE_ARCHITECTURES: &[&str] = &["aarch32", "aarch64", "riscv32", "riscv64", "x86", "x86_64", "ppc32", "ppc64"];
const TUPLE_SYSTEMS: &[&str] = &["darwin", "linux", "windows"];

/// Whether `platform` names a platform folder: an FMI 2.0 name or an FMI 3.0 platform tuple.
fn known_platform(platform: &str) -> bool {
    PLATFORMS.contains(&platform)
        || platform
            .rsplit_once('-')
            .is_some_and(|(arch, sys)| TUPLE_ARCHITECTURES.contains(&arch) && TUPLE_SYSTEMS.contains(&sys))
}

/// The file format and machine of a platform folder's binary that the
/// harness reads without loading it: the Windows and Linux platforms other
/// than its own (linux64 is loaded by the probe). None for the others
/// (darwin: Mach-O is not read; 32-bit ARM, RISC-V and POWER: not checked).
fn foreign_machine(platform: &str) -> Option<(object::BinaryFormat, object::Architecture)> {
    use object::{Architecture as A, BinaryFormat as F};
    let (arch, sys) = match platform {
        "win32" => ("x86", "windows"),
        "win64" => ("x86_64", "windows"),
        "linux32" => ("x86", "linux"),
        other => other.rsplit_once('-')?,
    };
    let format = match sys {
        "windows" => F::Pe,
        "linux" => F::Elf,
        _ => return None,
    };
    let machine = match arch {
        "x86" => A::I386,
        "x86_64" if format == F::Pe => A::X86_64,
        "aarch64" => A::Aarch64,
        _ => return None,
    };
    Some((format, machine))
}

/// The running probe child (0 = none), for the signal handler.
static PROBE_CHILD: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);

/// Kills the running probe child, if any, and removes its folder (the
/// signal handler of [`crate::cleanup::install_signal_cleanup`] calls it).
pub fn kill_probe_child() {
    let pid = PROBE_CHILD.swap(0, std::sync::atomic::Ordering::SeqCst);
    if pid != 0 {
        // SAFETY: kill(2) with a pid this process started.
        unsafe { libc_kill(pid as i32, 9) };
        if let Some(dir) = PROBE_DIR.lock().unwrap_or_else(|e| e.into_inner()).take() {
            let _ = std::fs::remove_dir_all(dir);
        }
    }
}

static PROBE_DIR: std::sync::Mutex<Option<PathBuf>> = std::sync::Mutex::new(None);

extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Severity {
    Info,
    Warning,
    Error,
}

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
/// enumerations by number) before initialization.
pub fn validate_set(path: &Path, probe: Probe, set: &[String]) -> Report {
    let mut report = Report::new(path);
    if static_checks(path, &mut report) {
        run_probe(path, probe, set, &mut report);
    } else {
        report.push(Severity::Info, "probe", "dynamic probe skipped: the FMU cannot be loaded (see the errors above)");
    }
    report
}

// ---------------------------------------------------------------------------
// Static checks
// ---------------------------------------------------------------------------

/// Returns whether the probe can run (a description and a linux64 binary).
fn static_checks(path: &Path, r: &mut Report) -> bool {
    let mut archive = match archive::open_archive(path) {
        Ok(a) => a,
        Err(e) => {
            r.push(Severity::Error, "file", e.to_string());
            return false;
        }
    };
    let mut names = Vec::new();
    for i in 0..archive.len() {
        match archive.by_index(i) {
            Ok(entry) => match entry.name() {
                Ok(n) => names.push((n.to_string(), entry.is_dir())),
                Err(e) => r.push(Severity::Error, "zip", format!("entry #{i} has an unreadable name: {e}")),
            },
            Err(e) => r.push(Severity::Error, "zip", format!("entry #{i} cannot be read: {e}")),
        }
    }
    let mut layout_ok = true;
    if let Err(e) = archive::check_sizes(path, &mut archive) {
        r.push(Severity::Error, "zip", e.to_string());
        return false;
    }
    for (name, _) in &names {
        if let Some(problem) = archive::entry_path_problem(name) {
            r.push(Severity::Error, "zip", format!("entry \"{name}\" {problem}"));
            layout_ok = false;
        }
        if name.contains('\\') {
            r.push(
                Severity::Warning,
                "zip",
                format!("entry \"{name}\" uses backslashes; ZIP paths separate folders with '/'"),
            );
        }
    }
    if layout_ok {
        r.push(Severity::Info, "zip", format!("{} entries, all with relative paths inside the archive", names.len()));
    }

    let md = match archive::read_description(path, &mut archive) {
        Ok(md) => md,
        Err(e) => {
            r.push(Severity::Error, "description", e.to_string());
            return false;
        }
    };
    r.push(
        Severity::Info,
        "description",
        format!("modelDescription.xml at the root reads (model \"{}\")", md.model_name),
    );
    let violations = model_description::check(&md);
    for v in &violations {
        let severity = match v.severity {
            model_description::Severity::Error => Severity::Error,
            model_description::Severity::Warning => Severity::Warning,
        };
        r.push(severity, "rules", format!("{}: {}", v.subject, v.message));
    }
    if violations.is_empty() {
        r.push(Severity::Info, "rules", "the FMI 2.0 rule check finds nothing");
    }
    let Some(cs) = &md.co_simulation else {
        r.push(Severity::Error, "description", "no <CoSimulation> element: not a Co-Simulation FMU");
        return false;
    };
    let id = cs.model_identifier.clone();
    let blocking = fmu::blocking_problems(&md);
    for v in &blocking {
        r.push(Severity::Error, "harness", format!("the harness cannot run this FMU: {}: {}", v.subject, v.message));
    }
    let runnable = binary_checks(&names, &id, r);
    let folders: std::collections::BTreeSet<&str> =
        names.iter().filter_map(|(n, _)| n.strip_prefix("binaries/")?.split_once('/').map(|(p, _)| p)).collect();
    for platform in folders {
        let Some((format, machine)) = foreign_machine(platform) else { continue };
        let entry = format!("binaries/{platform}/{id}.{}", fmu::binary_extension(platform));
        if names.iter().any(|(n, dir)| *n == entry && !dir) {
            foreign_exports(&mut archive, &entry, platform, format, machine, r);
        }
    }
    runnable && layout_ok && blocking.is_empty()
}

/// A binary for another machine, read without loading it (the harness runs
/// on x86_64 Linux): it must be a shared library of the platform's file
/// format and machine (a PE DLL for Windows, an ELF shared object for Linux),
/// and its export table must name every mandatory FMI 2.0 function
/// ([`MANDATORY_FUNCTIONS`]), as an importer on that platform requires.
fn foreign_exports<R: std::io::Read + std::io::Seek>(
    archive: &mut zip::ZipArchive<R>,
    entry: &str,
    platform: &str,
    format: object::BinaryFormat,
    machine: object::Architecture,
    r: &mut Report,
) {
    use object::{Object, ObjectKind};
    let (kind, library) = match format {
        object::BinaryFormat::Pe => ("a Windows PE", "a DLL"),
        _ => ("an ELF", "a shared object"),
    };
    let mut bytes = Vec::new();
    if let Err(e) = archive
        .by_name(entry)
        .map_err(|e| e.to_string())
        .and_then(|mut f| std::io::Read::read_to_end(&mut f, &mut bytes).map_err(|e| e.to_string()))
    {
        r.push(Severity::Error, "binary", format!("{entry} cannot be read from the archive: {e}"));
        return;
    }
    let file = match object::File::parse(&*bytes) {
        Ok(f) if f.format() == format => f,
        Ok(other) => {
            r.push(Severity::Error, "binary", format!("{entry} is not {kind} file ({:?})", other.format()));
            return;
        }
        Err(e) => {
            r.push(Severity::Error, "binary", format!("{entry} is not {kind} file: {e}"));
            return;
        }
    };
    if file.architecture() != machine {
        r.push(
            Severity::Error,
            "binary",
            format!("{entry} is built for {:?}, not for {platform} ({machine:?})", file.architecture()),
        );
        return;
    }
    if file.kind() != ObjectKind::Dynamic {
        r.push(Severity::Error, "binary", format!("{entry} is not {library} ({:?})", file.kind()));
        return;
    }
    let exports = match file.exports() {
        Ok(e) => e,
        Err(e) => {
            r.push(Severity::Error, "binary", format!("{entry}: the export table cannot be read: {e}"));
            return;
        }
    };
    let names: std::collections::HashSet<&[u8]> = exports.iter().map(|e| e.name()).collect();
    let missing: Vec<&str> = MANDATORY_FUNCTIONS.iter().copied().filter(|f| !names.contains(f.as_bytes())).collect();
    if missing.is_empty() {
        r.push(
            Severity::Info,
            "binary",
            format!("{entry} exports all {} FMI 2.0 Co-Simulation functions", MANDATORY_FUNCTIONS.len()),
        );
    } else {
        r.push(
            Severity::Error,
            "binary",
            format!("{entry} does not export {} (an importer on {platform} cannot load it)", missing.join(", ")),
        );
    }
}

fn binary_checks(names: &[(String, bool)], id: &str, r: &mut Report) -> bool {
    // platform -> files directly in binaries/<platform>/
    let mut platforms: std::collections::BTreeMap<String, Vec<String>> = Default::default();
    for (name, is_dir) in names {
        let parts: Vec<&str> = name.trim_end_matches('/').split('/').collect();
        if parts.first() != Some(&"binaries") || parts.len() < 2 {
            continue;
        }
        let files = platforms.entry(parts[1].to_string()).or_default();
        if parts.len() == 3 && !is_dir {
            files.push(parts[2].to_string());
        }
    }
    if platforms.is_empty() {
        let sources = names.iter().any(|(n, _)| n.starts_with("sources/"));
        r.push(
            Severity::Error,
            "binary",
            if sources {
                "no binaries/ folder, only sources/: a source-code FMU, which the harness cannot run (compile it for linux64)".to_string()
            } else {
                "no binaries/ folder".to_string()
            },
        );
        return false;
    }
    for (platform, files) in &platforms {
        if !known_platform(platform) {
            r.push(
                Severity::Warning,
                "binary",
                format!(
                    "binaries/{platform} is not an FMI 2.0 platform folder ({}) nor an FMI 3.0 platform tuple (<arch>-<sys>: {} - {})",
                    PLATFORMS.join(", "),
                    TUPLE_ARCHITECTURES.join("|"),
                    TUPLE_SYSTEMS.join("|")
                ),
            );
            continue;
        }
        let expected = format!("{id}.{}", fmu::binary_extension(platform));
        if !files.contains(&expected) && platform != PLATFORM {
            r.push(
                Severity::Warning,
                "binary",
                format!(
                    "binaries/{platform} has no {expected} (it has: {})",
                    if files.is_empty() { "nothing".into() } else { files.join(", ") }
                ),
            );
        }
    }
    let list: Vec<&str> = platforms.keys().map(String::as_str).collect();
    match platforms.get(PLATFORM) {
        None => {
            r.push(
                Severity::Error,
                "binary",
                format!("no binaries/{PLATFORM} folder: binary for {} only", list.join(", ")),
            );
            false
        }
        Some(files) if !files.contains(&format!("{id}.so")) => {
            r.push(
                Severity::Error,
                "binary",
                format!(
                    "no binaries/{PLATFORM}/{id}.so (the CoSimulation modelIdentifier is \"{id}\"; binaries/{PLATFORM} has: {})",
                    if files.is_empty() { "nothing".into() } else { files.join(", ") }
                ),
            );
            false
        }
        Some(_) => {
            r.push(
                Severity::Info,
                "binary",
                format!("binaries/{PLATFORM}/{id}.so present (platforms: {})", list.join(", ")),
            );
            true
        }
    }
}

// ---------------------------------------------------------------------------
// The probe: parent side
// ---------------------------------------------------------------------------

#[derive(Serialize, Deserialize)]
enum Line {
    Step(String),
    Finding(Finding),
    Done,
}

fn signal_name(sig: i32) -> &'static str {
    match sig {
        4 => "SIGILL",
        6 => "SIGABRT",
        7 => "SIGBUS",
        8 => "SIGFPE",
        9 => "SIGKILL",
        11 => "SIGSEGV",
        15 => "SIGTERM",
        _ => "signal",
    }
}

fn run_probe(path: &Path, probe: Probe, set: &[String], r: &mut Report) {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let mut cmd = match probe {
        Probe::Skip => {
            r.push(Severity::Info, "probe", "dynamic probe skipped (not asked for)");
            return;
        }
        Probe::CurrentExe => {
            if std::env::var_os(PROBE_ENV).is_some() {
                r.push(Severity::Error, "probe", "not run: this process is itself a probe child");
                return;
            }
            let exe = match std::env::current_exe() {
                Ok(e) => e,
                Err(e) => {
                    r.push(Severity::Error, "probe", format!("not run: cannot find the current executable: {e}"));
                    return;
                }
            };
            if exe.file_stem().is_none_or(|s| s != "harness") {
                r.push(
                    Severity::Error,
                    "probe",
                    format!(
                        "not run: the current executable {} is not the harness binary (use validate_with and Probe::Command)",
                        exe.display()
                    ),
                );
                return;
            }
            let mut c = Command::new(exe);
            c.arg("probe").arg(&absolute);
            c
        }
        Probe::Command(c) => c,
    };
    // The child's temporary files go into a folder of our own, removed when
    // the child is done, whether it finished, crashed or was killed.
    let tmp = match tempfile::Builder::new().prefix("harness-probe-").tempdir() {
        Ok(d) => d,
        Err(e) => {
            r.push(Severity::Error, "probe", format!("cannot create a temporary directory for the probe: {e}"));
            return;
        }
    };
    *PROBE_DIR.lock().unwrap_or_else(|e| e.into_inner()) = Some(tmp.path().to_path_buf());
    cmd.env("TMPDIR", tmp.path());
    cmd.env(PROBE_ENV, &absolute)
        .env(PROBE_SET_ENV, set.join("\n"))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let mut child = match cmd.spawn() {
        Ok(c) => c,
        Err(e) => {
            r.push(Severity::Error, "probe", format!("cannot start the probe process {:?}: {e}", cmd.get_program()));
            return;
        }
    };
    PROBE_CHILD.store(child.id(), std::sync::atomic::Ordering::SeqCst);
    let stdout = child.stdout.take().expect("piped");
    let stderr = child.stderr.take().expect("piped");
    let out_thread = std::thread::spawn(move || {
        BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
            .filter_map(|l| l.strip_prefix(MARK).and_then(|j| serde_json::from_str::<Line>(j).ok()))
            .collect::<Vec<Line>>()
    });
    let err_thread = std::thread::spawn(move || {
        let mut tail: std::collections::VecDeque<String> = Default::default();
        for l in BufReader::new(stderr).lines().map_while(Result::ok) {
            if tail.len() == 12 {
                tail.pop_front();
            }
            tail.push_back(l);
        }
        tail.into_iter().collect::<Vec<_>>()
    });
    let started = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break Some(s),
            Ok(None) if started.elapsed() > PROBE_TIMEOUT => {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(10)),
            Err(e) => {
                r.push(Severity::Error, "probe", format!("cannot wait for the probe process: {e}"));
                let _ = child.kill();
                break None;
            }
        }
    };
    PROBE_CHILD.store(0, std::sync::atomic::Ordering::SeqCst);
    let lines = out_thread.join().unwrap_or_default();
    let stderr_tail = err_thread.join().unwrap_or_default();
    PROBE_DIR.lock().unwrap_or_else(|e| e.into_inner()).take();
    let tmp_path = tmp.path().to_path_buf();
    match tmp.close() {
        Ok(()) => {
            r.push(Severity::Info, "probe", format!("the probe's temporary folder {} is removed", tmp_path.display()))
        }
        Err(e) => r.push(
            Severity::Warning,
            "probe",
            format!("the probe's temporary folder {} could not be removed: {e}", tmp_path.display()),
        ),
    }
    let mut step = String::from("start");
    let mut done = false;
    for line in lines {
        match line {
            Line::Step(s) => step = s,
            Line::Finding(f) => r.findings.push(f),
            Line::Done => done = true,
        }
    }
    if done {
        return;
    }
    let tail = if stderr_tail.is_empty() {
        String::new()
    } else {
        format!("; its stderr ends with: {}", stderr_tail.join(" | "))
    };
    let what = match status {
        None => {
            format!("the probe did not finish within {} s (step \"{step}\"): the FMU hangs", PROBE_TIMEOUT.as_secs())
        }
        Some(s) => {
            use std::os::unix::process::ExitStatusExt;
            match s.signal() {
                Some(sig) => format!(
                    "the probe process was killed by {} ({sig}) in step \"{step}\": the FMU crashed",
                    signal_name(sig)
                ),
                None => format!("the probe process exited with {s} before finishing (step \"{step}\")"),
            }
        }
    };
    r.push(Severity::Error, "probe", format!("{what}{tail}"));
}

// ---------------------------------------------------------------------------
// The probe: child side
// ---------------------------------------------------------------------------

struct Out {
    check: String,
}

impl Out {
    fn line(&self, line: &Line) {
        let text = serde_json::to_string(line).unwrap_or_default();
        // Written straight to the stdout handle (not print!), flushed at once:
        // the parent keeps what came before a crash.
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{MARK}{text}");
        let _ = out.flush();
    }
    fn step(&mut self, name: &str) {
        self.check = format!("probe: {name}");
        self.line(&Line::Step(name.to_string()));
    }
    fn finding(&self, severity: Severity, message: impl Into<String>) {
        self.line(&Line::Finding(Finding { severity, check: self.check.clone(), message: message.into() }));
    }
    fn ok(&self, m: impl Into<String>) {
        self.finding(Severity::Info, m)
    }
    fn warn(&self, m: impl Into<String>) {
        self.finding(Severity::Warning, m)
    }
    fn error(&self, m: impl Into<String>) {
        self.finding(Severity::Error, m)
    }
}

/// The experiment the probe uses: DefaultExperiment's start, stop, tolerance
/// and step (else stop/100, else 1e-3).
fn experiment(md: &ModelDescription) -> (f64, Option<f64>, Option<f64>, f64) {
    let de = md.default_experiment.clone().unwrap_or_default();
    let start = de.start_time.unwrap_or(0.0);
    let stop = de.stop_time;
    let h = de
        .step_size
        .filter(|h| *h > 0.0)
        .or_else(|| stop.map(|s| (s - start) / 100.0).filter(|h| *h > 0.0))
        .unwrap_or(1e-3);
    (start, stop, de.tolerance, h)
}

/// A value of any type, for the start-value round trip.
#[derive(Debug, PartialEq)]
enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

fn start_value(v: &ScalarVariable) -> Option<Value> {
    match &v.kind {
        VariableKind::Real(x) => x.start.map(Value::Real),
        VariableKind::Integer(x) => x.start.map(Value::Integer),
        VariableKind::Enumeration(x) => x.start.map(Value::Integer),
        VariableKind::Boolean(x) => x.start.map(Value::Boolean),
        VariableKind::String(x) => x.start.clone().map(Value::String),
    }
}

fn set_value(inst: &mut fmu::Instance, vr: u32, value: &Value) -> Result<(), fmu::FmiError> {
    match value {
        Value::Real(x) => inst.set_real(&[vr], &[*x]),
        Value::Integer(x) => inst.set_integer(&[vr], &[*x]),
        Value::Boolean(x) => inst.set_boolean(&[vr], &[*x]),
        Value::String(x) => inst.set_string(&[vr], &[x.as_str()]),
    }
}

fn get_value(inst: &mut fmu::Instance, vr: u32, like: &Value) -> Result<Value, fmu::FmiError> {
    Ok(match like {
        Value::Real(_) => {
            let mut x = [0.0];
            inst.get_real(&[vr], &mut x)?;
            Value::Real(x[0])
        }
        Value::Integer(_) => {
            let mut x = [0];
            inst.get_integer(&[vr], &mut x)?;
            Value::Integer(x[0])
        }
        Value::Boolean(_) => {
            let mut x = [false];
            inst.get_boolean(&[vr], &mut x)?;
            Value::Boolean(x[0])
        }
        Value::String(_) => Value::String(inst.get_string(&[vr])?.pop().unwrap_or_default()),
    })
}

/// Reals of all Real variables (for the state round trip).
fn all_reals(inst: &mut fmu::Instance, vrs: &[u32]) -> Result<Vec<f64>, fmu::FmiError> {
    let mut v = vec![0.0; vrs.len()];
    inst.get_real(vrs, &mut v)?;
    Ok(v)
}

/// Two rows of values after a step: bit for bit (NaN equal to NaN); after a
/// serialized state, the Reals (the first `n_real`) to 1e-9 relative: the
/// bytes keep the integrator's next step size but not its history (a
/// TR-BDF2 Jacobian), which moves the last digits. Discrete values exactly.
fn same_row(a: &[f64], b: &[f64], n_real: usize, serialized: bool) -> bool {
    a.iter().zip(b).enumerate().all(|(i, (&x, &y))| {
        x.to_bits() == y.to_bits()
            || (x.is_nan() && y.is_nan())
            || (serialized && i < n_real && (x - y).abs() <= 1e-9 * x.abs().max(y.abs()) + 1e-12)
    })
}

/// The probe itself, run in the child process (`harness probe <fmu>`).
/// Writes its findings on stdout (see the module documentation).
pub fn probe_child(path: &Path) {
    fmu::install_logger();
    let mut out = Out { check: "probe".into() };
    probe_steps(path, &mut out);
    out.line(&Line::Done);
}

fn probe_steps(path: &Path, out: &mut Out) {
    out.step("load");
    let fmu = match Fmu::load(path) {
        Ok(f) => f,
        Err(e) => return out.error(e.to_string()),
    };
    out.ok(format!("binaries/{PLATFORM}/{}.so loads", fmu.model_identifier()));

    out.step("symbols");
    let missing = fmu.missing_functions(MANDATORY_FUNCTIONS);
    if missing.is_empty() {
        out.ok(format!(
            "all {} mandatory FMI 2.0 functions (common and Co-Simulation) are exported",
            MANDATORY_FUNCTIONS.len()
        ));
    } else {
        out.error(format!(
            "{} of the mandatory FMI 2.0 functions are not exported (the standard requires all, even unsupported ones returning fmi2Error): {}",
            missing.len(),
            missing.join(", ")
        ));
    }
    let (version, platform) = fmu.version_and_platform();
    match version.as_deref() {
        Some("2.0") => out.ok("fmi2GetVersion() = \"2.0\""),
        Some(v) => out.error(format!("fmi2GetVersion() = \"{v}\"; an FMI 2.0 binary returns \"2.0\"")),
        None => out.error("fmi2GetVersion is missing or returns NULL"),
    }
    match platform.as_deref() {
        Some("default") => out.ok("fmi2GetTypesPlatform() = \"default\""),
        Some(p) => out.error(format!("fmi2GetTypesPlatform() = \"{p}\"; the standard's types platform is \"default\"")),
        None => out.error("fmi2GetTypesPlatform is missing or returns NULL"),
    }

    let md = fmu.description.clone();
    let cs = md.co_simulation.clone().unwrap_or_default();
    let (start, stop, tolerance, h) = experiment(&md);

    out.step("wrong GUID");
    match fmu.instantiate_with_guid("probe_wrong_guid", false, "{00000000-0000-0000-0000-000000000000}-not-this-fmu") {
        Ok(inst) => {
            out.error("fmi2Instantiate accepted a wrong GUID: it must return NULL, so that a description of another build is not used with this binary");
            drop(inst);
        }
        Err(_) => out.ok("fmi2Instantiate with a wrong GUID returns NULL"),
    }

    out.step("doStep before initialization");
    match fmu.instantiate("probe_early_step", false) {
        Err(e) => return out.error(format!("fmi2Instantiate with the description's GUID failed: {e}")),
        Ok(mut inst) => match inst.do_step(start, h, true) {
            Ok(StepResult::Ok) => out.error(
                "fmi2DoStep returned fmi2OK on an instance that was never initialized; it must refuse (fmi2Error)",
            ),
            Ok(StepResult::Discard) => out.ok("fmi2DoStep before initialization is refused (fmi2Discard)"),
            Err(e) => out.ok(format!("fmi2DoStep before initialization is refused ({})", e.status)),
        },
    }

    out.step("start values");
    let mut inst = match fmu.instantiate("probe", false) {
        Ok(i) => i,
        Err(e) => return out.error(format!("fmi2Instantiate failed: {e}")),
    };
    if let Err(e) = inst.setup_experiment(tolerance, start, stop) {
        return out.error(e.to_string());
    }
    // --set: these values instead of the start values (set and read back alike).
    let asked = std::env::var(PROBE_SET_ENV).unwrap_or_default();
    let mut asked_values: Vec<(&ScalarVariable, Value)> = Vec::new();
    for item in asked.lines().map(str::trim).filter(|l| !l.is_empty()) {
        let Some((name, text)) = item.split_once('=') else {
            return out.error(format!("--set {item}: expected var=value"));
        };
        let Some(v) = md.variable(name.trim()) else {
            return out.error(format!("--set {item}: the FMU has no variable '{}'", name.trim()));
        };
        let text = text.trim();
        let value = match &v.kind {
            VariableKind::Real(_) => text.parse().map(Value::Real).ok(),
            VariableKind::Integer(_) | VariableKind::Enumeration(_) => text.parse().map(Value::Integer).ok(),
            VariableKind::Boolean(_) => text.parse().map(Value::Boolean).ok(),
            VariableKind::String(_) => Some(Value::String(text.to_string())),
        };
        let Some(value) = value else {
            return out.error(format!("--set {item}: '{text}' is not a value of {}", v.name));
        };
        asked_values.push((v, value));
    }
    let mut settable: Vec<(&ScalarVariable, Value)> = md
        .model_variables
        .variables
        .iter()
        .filter(|v| fmu::settable_before_init(v))
        .filter(|v| !asked_values.iter().any(|(a, _)| a.name == v.name))
        .filter_map(|v| start_value(v).map(|s| (v, s)))
        .collect();
    if !asked_values.is_empty() {
        out.ok(format!(
            "--set: {}",
            asked_values.iter().map(|(v, x)| format!("{} = {x:?}", v.name)).collect::<Vec<_>>().join(", ")
        ));
    }
    settable.extend(asked_values);
    let mut set_ok = Vec::new();
    for (v, value) in &settable {
        match set_value(&mut inst, v.value_reference, value) {
            Ok(()) => set_ok.push((*v, value)),
            Err(e) => out.error(format!("setting {} to its start value {value:?} failed: {e}", v.name)),
        }
    }
    if let Err(e) = inst.enter_initialization_mode() {
        return out.error(e.to_string());
    }
    let mut round_trips = 0;
    for (v, value) in &set_ok {
        match get_value(&mut inst, v.value_reference, value) {
            Ok(got) if got == **value => round_trips += 1,
            Ok(got) => out.error(format!("{} was set to {value:?} and reads back as {got:?}", v.name)),
            Err(e) => out.error(format!("reading {} back failed: {e}", v.name)),
        }
    }
    if round_trips == set_ok.len() && set_ok.len() == settable.len() {
        out.ok(format!("the start values of {} parameters and inputs set and read back unchanged", round_trips));
    }

    out.step("initialization and one step");
    if let Err(e) = inst.exit_initialization_mode() {
        return out.error(e.to_string());
    }
    match inst.do_step(start, h, false) {
        Ok(StepResult::Ok) => out.ok(format!("initialized, and fmi2DoStep(t = {start}, h = {h}) returns fmi2OK")),
        Ok(StepResult::Discard) => {
            return out.warn(format!("fmi2DoStep(t = {start}, h = {h}) was discarded: {}", inst.take_messages()))
        }
        Err(e) => return out.error(e.to_string()),
    }
    let reals: Vec<u32> = md
        .model_variables
        .variables
        .iter()
        .filter(|v| matches!(v.kind, VariableKind::Real(_)))
        .map(|v| v.value_reference)
        .collect();
    match all_reals(&mut inst, &reals) {
        Err(e) => out.error(format!("fmi2GetReal of all Real variables after the step failed: {e}")),
        Ok(values) => {
            let bad: Vec<String> = md
                .model_variables
                .variables
                .iter()
                .filter(|v| matches!(v.kind, VariableKind::Real(_)))
                .zip(&values)
                .filter(|(_, x)| !x.is_finite())
                .map(|(v, x)| format!("{} = {x}", v.name))
                .collect();
            if !bad.is_empty() {
                out.warn(format!("not finite after the first step: {}", bad.join(", ")));
            }
        }
    }

    out.step("FMU state");
    let t1 = start + h;
    let of = |f: fn(&VariableKind) -> bool| -> Vec<&ScalarVariable> {
        md.model_variables.variables.iter().filter(|v| f(&v.kind)).collect()
    };
    let int_vars = of(|k| matches!(k, VariableKind::Integer(_) | VariableKind::Enumeration(_)));
    let bool_vars = of(|k| matches!(k, VariableKind::Boolean(_)));
    let integers: Vec<u32> = int_vars.iter().map(|v| v.value_reference).collect();
    let booleans: Vec<u32> = bool_vars.iter().map(|v| v.value_reference).collect();
    let names: Vec<String> = of(|k| matches!(k, VariableKind::Real(_)))
        .iter()
        .chain(&int_vars)
        .chain(&bool_vars)
        .map(|v| v.name.clone())
        .collect();
    if cs.can_get_and_set_fmu_state == Some(true) {
        let result = (|| -> Result<(), String> {
            let mut state = inst.get_state().map_err(|e| e.to_string())?;
            // ROUND_TRIP_STEPS steps, every Real, Integer and Boolean after each.
            let steps = |inst: &mut fmu::Instance| -> Result<Vec<Vec<f64>>, String> {
                let mut rows = Vec::new();
                for k in 0..ROUND_TRIP_STEPS {
                    let t = t1 + k as f64 * h;
                    match inst.do_step(t, h, false).map_err(|e| e.to_string())? {
                        StepResult::Ok => {}
                        StepResult::Discard => return Err(format!("fmi2DoStep(t = {t}) was discarded")),
                    }
                    let mut row = all_reals(inst, &reals).map_err(|e| e.to_string())?;
                    let mut ints = vec![0; integers.len()];
                    inst.get_integer(&integers, &mut ints).map_err(|e| e.to_string())?;
                    let mut bools = vec![false; booleans.len()];
                    inst.get_boolean(&booleans, &mut bools).map_err(|e| e.to_string())?;
                    row.extend(ints.iter().map(|&i| i as f64));
                    row.extend(bools.iter().map(|&b| b as u8 as f64));
                    rows.push(row);
                }
                Ok(rows)
            };
            let compare = |a: &[Vec<f64>], b: &[Vec<f64>], serialized: bool| -> Option<String> {
                let differ = a.iter().zip(b).filter(|(x, y)| !same_row(x, y, reals.len(), serialized)).count();
                let (k, (x, y)) =
                    a.iter().zip(b).enumerate().find(|(_, (x, y))| !same_row(x, y, reals.len(), serialized))?;
                let i = x.iter().zip(y.iter()).position(|(p, q)| p.to_bits() != q.to_bits()).unwrap_or(0);
                Some(format!(
                    "{differ} of {ROUND_TRIP_STEPS} steps differ; first at step {k}: {}: {} then {}",
                    names.get(i).map_or("?", |n| n.as_str()),
                    x[i],
                    y[i]
                ))
            };
            let first = steps(&mut inst)?;
            inst.set_state(&state).map_err(|e| e.to_string())?;
            let again = steps(&mut inst)?;
            if let Some(d) = compare(&first, &again, false) {
                return Err(format!(
                    "the steps from a restored state give other values than the same steps before ({d})"
                ));
            }
            out.ok(format!(
                "fmi2GetFMUstate / fmi2SetFMUstate: {ROUND_TRIP_STEPS} steps from the restored state repeat the same values"
            ));
            if cs.can_serialize_fmu_state == Some(true) {
                let bytes = inst.serialize_state(&state).map_err(|e| e.to_string())?;
                let copy = inst.deserialize_state(&bytes).map_err(|e| e.to_string())?;
                inst.set_state(&copy).map_err(|e| e.to_string())?;
                let third = steps(&mut inst)?;
                if let Some(d) = compare(&first, &third, true) {
                    return Err(format!("the steps from a serialized and deserialized state give other values ({d})"));
                }
                out.ok(format!(
                    "serialized state ({} bytes) deserializes and repeats the same {ROUND_TRIP_STEPS} steps (discrete variables exactly, Reals to 1e-9)",
                    bytes.len()
                ));
            }
            inst.update_state(&mut state).map_err(|e| e.to_string())?;
            Ok(())
        })();
        if let Err(e) = result {
            out.error(e);
        }
    } else {
        out.ok("canGetAndSetFMUstate is not set: not probed");
    }

    out.step("terminate and reset");
    let result = (|| -> Result<(), fmu::FmiError> {
        inst.terminate()?;
        inst.reset()?;
        inst.setup_experiment(tolerance, start, stop)?;
        inst.enter_initialization_mode()?;
        inst.exit_initialization_mode()?;
        inst.do_step(start, h, false)?;
        inst.terminate()?;
        Ok(())
    })();
    match result {
        Ok(()) => out.ok("fmi2Terminate, fmi2Reset, a new initialization and step work"),
        Err(e) => out.error(e.to_string()),
    }
    drop(inst);

    out.step("free");
    out.ok(
        "fmi2FreeInstance works; freeing an instance twice is not probed: it is undefined behaviour in FMI 2.0 and could crash a third-party FMU",
    );
}
