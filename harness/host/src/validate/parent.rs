//! The probe's parent side: the child process (the current executable's
//! `probe` subcommand, or a test's command), its findings read from its
//! stdout, its timeout, and its crash reported with the signal, the step and
//! the end of its stderr.

use super::{Finding, Line, Probe, Report, Severity, MARK, PROBE_ENV, PROBE_SET_ENV, PROBE_TIMEOUT};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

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

/// The command that runs the probe, or None (reported) when none runs.
fn probe_command(probe: Probe, absolute: &Path, r: &mut Report) -> Option<Command> {
    match probe {
        Probe::Skip => {
            r.push(Severity::Info, "probe", "dynamic probe skipped (not asked for)");
            None
        }
        Probe::CurrentExe => {
            if std::env::var_os(PROBE_ENV).is_some() {
                r.push(Severity::Error, "probe", "not run: this process is itself a probe child");
                return None;
            }
            let exe = match std::env::current_exe() {
                Ok(e) => e,
                Err(e) => {
                    r.push(Severity::Error, "probe", format!("not run: cannot find the current executable: {e}"));
                    return None;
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
                return None;
            }
            let mut c = Command::new(exe);
            c.arg("probe").arg(absolute);
            Some(c)
        }
        Probe::Command(c) => Some(c),
    }
}

/// Runs the probe in a child process and adds its findings to `r`; `set`
/// holds the `validate --set` texts, passed on as they are.
pub(super) fn run_probe(path: &Path, probe: Probe, set: &[String], r: &mut Report) {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    let Some(mut cmd) = probe_command(probe, &absolute, r) else { return };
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
    let (out_thread, err_thread) = read_output(&mut child);
    let status = wait(&mut child, r);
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
    report_lines(lines, status, &stderr_tail, r);
}

/// Threads reading the child's stdout (its findings) and the last 12 lines
/// of its stderr.
fn read_output(child: &mut Child) -> (JoinHandle<Vec<Line>>, JoinHandle<Vec<String>>) {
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
    (out_thread, err_thread)
}

/// Waits for the child at most [`PROBE_TIMEOUT`]; None if it was killed.
fn wait(child: &mut Child, r: &mut Report) -> Option<ExitStatus> {
    let started = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(s)) => return Some(s),
            Ok(None) if started.elapsed() > PROBE_TIMEOUT => {
                let _ = child.kill();
                let _ = child.wait();
                return None;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(10)),
            Err(e) => {
                r.push(Severity::Error, "probe", format!("cannot wait for the probe process: {e}"));
                let _ = child.kill();
                return None;
            }
        }
    }
}

/// The child's findings; if it did not finish, why, in the step it was in.
fn report_lines(lines: Vec<Line>, status: Option<ExitStatus>, stderr_tail: &[String], r: &mut Report) {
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
    r.findings.push(Finding { severity: Severity::Error, check: "probe".into(), message: format!("{what}{tail}") });
}
