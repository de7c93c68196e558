//! The folders FMUs are extracted into, removed when the process ends in any
//! way: normally (the `TempDir`s), interrupted (the signal handler), or
//! killed (the next process removes the folders of processes that are gone).

use std::path::Path;
use std::sync::Once;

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
