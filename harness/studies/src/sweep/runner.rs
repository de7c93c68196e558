//! Running a plan: each variant as a child process (`harness sweep DIR
//! --variant N`), `jobs` at a time, each with a timeout, into DIR/variants/NNNN/.
//! A variant's summary.json (written whole, then renamed) is the record that
//! it finished; a failure leaves error.json instead, and the rest go on.

use super::plan::{Plan, PlanError, Variant};
use super::WriteError;
use harness_master::{Master, MasterError};
use harness_results as results;
use harness_system::assignment::Assignment;
use harness_system::scenario::{Overrides, Scenario, ScenarioError};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

pub const SUMMARY: &str = "summary.json";
pub const ERROR: &str = "error.json";
pub const LOG: &str = "log.txt";

/// What a failed variant leaves (the Dask package writes the same).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorRecord {
    /// `failed` or `timeout`.
    pub status: String,
    pub error: String,
}

/// The summary of a finished variant, if there is a whole one.
pub fn read_summary(vdir: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(vdir.join(SUMMARY)).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    v.get("figures").filter(|f| f.is_array())?;
    Some(v)
}

pub fn read_error(vdir: &Path) -> Option<ErrorRecord> {
    serde_json::from_str(&std::fs::read_to_string(vdir.join(ERROR)).ok()?).ok()
}

pub fn write_error(vdir: &Path, status: &str, error: &str) -> Result<(), RunError> {
    let rec = ErrorRecord { status: status.into(), error: error.into() };
    let text = serde_json::to_string_pretty(&rec).map_err(RunError::Record)? + "\n";
    Ok(super::write_atomic(&vdir.join(ERROR), text.as_bytes())?)
}

/// Why a plan or a variant could not be run (the variant's own failure is
/// a [`VariantError`], recorded in its error.json).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error("{dir}: no variant {index} (the plan has {count})")]
    NoVariant { dir: PathBuf, index: usize, count: usize },
    #[error("{path}: cannot create: {source}")]
    Create { path: PathBuf, source: std::io::Error },
    #[error("{path}: cannot clear: {source}")]
    Clear { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Record(serde_json::Error),
    #[error(transparent)]
    Write(#[from] WriteError),
    #[error(transparent)]
    Variant(#[from] VariantError),
    /// The child process: its log, its start, waiting for it.
    #[error("{path}: {source}")]
    Log { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    LogHandle(std::io::Error),
    #[error("cannot start {exe}: {source}")]
    Start { exe: PathBuf, source: std::io::Error },
    #[error("variant {index}: waiting for the child: {source}")]
    Wait { index: usize, source: std::io::Error },
    /// What the child's error.json says (timed out, an exit status).
    #[error("{0}")]
    Child(String),
    #[error("variant {0} failed")]
    Failed(usize),
}

/// Why a variant failed in its process.
#[derive(Debug, thiserror::Error)]
pub enum VariantError {
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    #[error(transparent)]
    Master(#[from] MasterError),
    #[error("{path}: {source}")]
    Summary { path: PathBuf, source: std::io::Error },
}

/// Seconds as the error text gives them: whole seconds without a fraction.
pub fn seconds_text(s: f64) -> String {
    if s.fract() == 0.0 && s.abs() < 1e15 {
        format!("{}", s as i64)
    } else {
        format!("{s:?}")
    }
}

/// The overrides of variant `v`; with `fmus`, every FMU is taken from that
/// folder by its plan key (what the Dask workers received).
pub fn overrides(plan: &Plan, v: &Variant, fmus: Option<&Path>) -> Overrides {
    let local = |path: &str| -> String {
        match (fmus, plan.fmus.iter().find(|f| f.path == path)) {
            (Some(dir), Some(f)) => dir.join(&f.key).display().to_string(),
            _ => path.to_string(),
        }
    };
    let mut swap: Vec<String> = Vec::new();
    if fmus.is_some() {
        swap.extend(plan.instances.iter().map(|(i, p)| format!("{i}={}", local(p))));
    }
    for s in &v.swap {
        // The plan writes `inst=/absolute/FILE.fmu`.
        let a = Assignment::parse("--swap", "inst=FILE.fmu", s)
            .unwrap_or_else(|_| Assignment { target: s.clone(), value: String::new() });
        swap.push(format!("{}={}", a.target, local(&a.value)));
    }
    Overrides {
        set: plan.base.set.iter().chain(&v.set).cloned().collect(),
        swap,
        stop: plan.base.stop,
        step: plan.base.step,
        ..Default::default()
    }
}

/// One variant in this process: what the child runs. Writes summary.json, or
/// error.json with the message (also returned).
pub fn run_variant(dir: &Path, index: usize, fmus: Option<&Path>, scenario: Option<&Path>) -> Result<(), RunError> {
    let plan = Plan::read(dir)?;
    let v = plan.variants.get(index).ok_or_else(|| RunError::NoVariant {
        dir: dir.to_path_buf(),
        index,
        count: plan.variants.len(),
    })?;
    let vdir = dir.join(&v.dir);
    std::fs::create_dir_all(&vdir).map_err(|source| RunError::Create { path: vdir.clone(), source })?;
    let result = (|| -> Result<(), VariantError> {
        let o = overrides(&plan, v, fmus);
        let path = scenario.map_or(PathBuf::from(&plan.scenario), Path::to_path_buf);
        let s = Scenario::load(&path, &o)?;
        let mut master = Master::new(&s)?;
        let r = master.run(|_| {})?;
        let figures = results::figures(&s, &r);
        let tmp = vdir.join("summary.json.part");
        results::write_summary(&tmp, &s, &r, &figures, None)
            .map_err(|source| VariantError::Summary { path: tmp.clone(), source })?;
        let done = vdir.join(SUMMARY);
        std::fs::rename(&tmp, &done).map_err(|source| VariantError::Summary { path: done, source })
    })();
    if let Err(e) = &result {
        write_error(&vdir, "failed", &e.to_string())?;
    }
    Ok(result?)
}

/// What a run of the plan did.
#[derive(Debug, Default, Clone, Copy)]
pub struct Outcome {
    pub ran: usize,
    pub skipped: usize,
    pub failed: usize,
}

/// The variants without a whole summary.json, in plan order.
pub fn missing(dir: &Path, plan: &Plan) -> Vec<usize> {
    plan.variants.iter().filter(|v| read_summary(&dir.join(&v.dir)).is_none()).map(|v| v.index).collect()
}

/// Runs every variant that has not finished, `jobs` child processes at a time.
pub fn run_plan(dir: &Path, plan: &Plan, jobs: usize, exe: &Path, quiet: bool) -> Result<Outcome, RunError> {
    let todo = missing(dir, plan);
    let total = plan.variants.len();
    let skipped = total - todo.len();
    if skipped > 0 && !quiet {
        eprintln!("sweep: {skipped} of {total} variants already finished; running {}", todo.len());
    }
    for &k in &todo {
        let vdir = dir.join(&plan.variants[k].dir);
        if vdir.exists() {
            std::fs::remove_dir_all(&vdir).map_err(|source| RunError::Clear { path: vdir.clone(), source })?;
        }
        std::fs::create_dir_all(&vdir).map_err(|source| RunError::Create { path: vdir.clone(), source })?;
    }
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let failed = AtomicUsize::new(0);
    let first_error: Mutex<Option<String>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, todo.len().max(1)) {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(&index) = todo.get(k) else { break };
                let started = Instant::now();
                let status = match run_child(dir, plan, index, exe) {
                    Ok(()) => "ok".to_string(),
                    Err(e) => {
                        failed.fetch_add(1, Ordering::SeqCst);
                        let vdir = dir.join(&plan.variants[index].dir);
                        let rec = read_error(&vdir).map(|r| format!("{}: {}", r.status, r.error));
                        let text = rec.unwrap_or_else(|| e.to_string());
                        first_error.lock().expect("not poisoned").get_or_insert(text.clone());
                        text
                    }
                };
                let n = done.fetch_add(1, Ordering::SeqCst) + 1;
                if !quiet {
                    eprintln!(
                        "sweep: [{n}/{}] variant {index:04} {status} ({:.2} s)",
                        todo.len(),
                        started.elapsed().as_secs_f64()
                    );
                }
            });
        }
    });
    Ok(Outcome { ran: todo.len(), skipped, failed: failed.into_inner() })
}

/// Runs variant `index` as a child process, kills it after the plan's
/// timeout; on failure makes sure error.json says why.
fn run_child(dir: &Path, plan: &Plan, index: usize, exe: &Path) -> Result<(), RunError> {
    let vdir = dir.join(&plan.variants[index].dir);
    let log = std::fs::File::create(vdir.join(LOG)).map_err(|source| RunError::Log { path: vdir.join(LOG), source })?;
    let log2 = log.try_clone().map_err(RunError::LogHandle)?;
    let mut child = Command::new(exe)
        .arg("sweep")
        .arg(dir)
        .arg("--variant")
        .arg(index.to_string())
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(log2)
        .spawn()
        .map_err(|source| RunError::Start { exe: exe.to_path_buf(), source })?;
    let started = Instant::now();
    let limit = Duration::from_secs_f64(plan.timeout);
    let mut nap = Duration::from_millis(1);
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break status,
            Ok(None) => {}
            Err(source) => return Err(RunError::Wait { index, source }),
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            let text = format!("timed out after {} s", seconds_text(plan.timeout));
            write_error(&vdir, "timeout", &text)?;
            return Err(RunError::Child(text));
        }
        std::thread::sleep(nap);
        nap = (nap * 2).min(Duration::from_millis(20));
    };
    if status.success() && read_summary(&vdir).is_some() {
        return Ok(());
    }
    if read_error(&vdir).is_none() {
        let text = exit_text(status);
        write_error(&vdir, "failed", &text)?;
        return Err(RunError::Child(text));
    }
    Err(RunError::Failed(index))
}

/// "exit status N" or "killed by signal N" (the Dask package says the same).
fn exit_text(status: std::process::ExitStatus) -> String {
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        if let Some(sig) = status.signal() {
            return format!("killed by signal {sig}");
        }
    }
    match status.code() {
        Some(0) => "exited without writing summary.json".into(),
        Some(c) => format!("exit status {c}"),
        None => "ended without an exit status".into(),
    }
}
