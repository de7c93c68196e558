//! Memory per library load: every packaged unit's library loaded,
//! instantiated, initialized, stepped, freed and unloaded many times; the
//! heap in use (glibc's `mallinfo2`, which counts the libraries' allocations
//! too: they use the same malloc) must not grow with the cycles. Before the
//! fix each load lost the unit's description and tables (32-57 KB).
//!
//! `LEAK_CYCLES` sets the cycles per unit (default 1,000, a few seconds in
//! all). The growth is measured over the second half of the cycles: the
//! first ones fill the loader's and the allocator's caches once (about
//! 140 KB in all, however many cycles follow). This file holds one test, so
//! that no other test allocates meanwhile.

mod common;

use fmi_sys::fmi2 as sys;
use std::ffi::CString;
use std::io::Read;
use std::path::Path;

#[repr(C)]
#[derive(Default)]
struct Mallinfo2 {
    arena: usize,
    ordblks: usize,
    smblks: usize,
    hblks: usize,
    hblkhd: usize,
    usmblks: usize,
    fsmblks: usize,
    uordblks: usize,
    fordblks: usize,
    keepcost: usize,
}

extern "C" {
    fn mallinfo2() -> Mallinfo2;
    fn calloc(n: usize, size: usize) -> *mut std::ffi::c_void;
    fn free(p: *mut std::ffi::c_void);
}

/// Bytes in use on the heap: small blocks plus mmapped ones.
fn heap_in_use() -> usize {
    // SAFETY: a glibc function without arguments.
    let m = unsafe { mallinfo2() };
    m.uordblks + m.hblkhd
}

/// One load / instantiate / initialize / step / free / unload cycle.
fn cycle(lib: &Path, guid: &CString, resources: &CString, name: &CString) {
    // SAFETY: our own units' libraries.
    let b = unsafe { sys::Fmi2Binding::new(lib) }.expect("dlopen");
    let callbacks = sys::fmi2CallbackFunctions {
        logger: Some(sys::logger::callback_logger_handler),
        allocateMemory: Some(calloc),
        freeMemory: Some(free),
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    };
    unsafe {
        let c = (b.fmi2Instantiate.as_ref().unwrap())(
            name.as_ptr(),
            sys::fmi2Type_fmi2CoSimulation,
            guid.as_ptr(),
            resources.as_ptr(),
            &callbacks,
            0,
            0,
        );
        assert!(!c.is_null(), "fmi2Instantiate of {}", lib.display());
        assert_eq!((b.fmi2SetupExperiment.as_ref().unwrap())(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!((b.fmi2EnterInitializationMode.as_ref().unwrap())(c), 0);
        assert_eq!((b.fmi2ExitInitializationMode.as_ref().unwrap())(c), 0);
        assert_eq!((b.fmi2DoStep.as_ref().unwrap())(c, 0.0, 1e-3, 1), 0);
        let mut state: sys::fmi2FMUstate = std::ptr::null_mut();
        assert_eq!((b.fmi2GetFMUstate.as_ref().unwrap())(c, &mut state), 0);
        // Not freed on purpose: an instance frees its states.
        (b.fmi2FreeInstance.as_ref().unwrap())(c);
    }
    drop(b);
}

#[test]
fn loading_a_unit_many_times_does_not_grow_the_heap() {
    let cycles: usize = std::env::var("LEAK_CYCLES").ok().and_then(|v| v.parse().ok()).unwrap_or(1000).max(20);
    let dist = common::dist_dir();
    let mut units: Vec<_> = std::fs::read_dir(&dist)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "fmu"))
        .collect();
    units.sort();
    assert!(units.len() >= 9, "the packaged units in {}", dist.display());
    let dir = tempfile::tempdir().unwrap();
    let resources = CString::new(format!("file://{}", dir.path().display())).unwrap();
    let mut report = Vec::new();
    for fmu in &units {
        let described = harness_host::fmu::Described::read(fmu).unwrap();
        let id = described.model_identifier().to_string();
        let mut archive = zip::ZipArchive::new(std::fs::File::open(fmu).unwrap()).unwrap();
        let mut bytes = Vec::new();
        archive.by_name(&format!("binaries/linux64/{id}.so")).unwrap().read_to_end(&mut bytes).unwrap();
        let lib = dir.path().join(format!("{id}.so"));
        std::fs::write(&lib, bytes).unwrap();
        let guid = CString::new(described.description.guid.clone()).unwrap();
        let name = CString::new(format!("leak_{id}")).unwrap();
        // Warm-up: the loader's and fmi-sys's own one-time allocations.
        for _ in 0..3 {
            cycle(&lib, &guid, &resources, &name);
        }
        for _ in 0..cycles / 2 {
            cycle(&lib, &guid, &resources, &name);
        }
        let before = heap_in_use();
        let measured = cycles - cycles / 2;
        for _ in 0..measured {
            cycle(&lib, &guid, &resources, &name);
        }
        let after = heap_in_use();
        let per_cycle = after.saturating_sub(before) as f64 / measured as f64;
        report.push(format!("{id}: {per_cycle:.1} bytes per cycle (the last {measured} of {cycles})"));
        assert!(
            per_cycle < 64.0,
            "{id}: the heap grows by {per_cycle:.0} bytes per load/instantiate/free/unload cycle ({before} -> {after} bytes over the last {measured} of {cycles} cycles)"
        );
    }
    eprintln!("{}", report.join("\n"));
}
