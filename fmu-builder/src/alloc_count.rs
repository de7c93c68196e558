//! The allocation counter of a unit's library. A cdylib has its own copy of
//! std and of the global allocator, so the host's allocator cannot see what
//! the FMU allocates: `export_fmu!` makes [`Counting`] the library's global
//! allocator, which counts every allocation and reallocation (one relaxed
//! atomic add each; the stepping loop makes none), and exports the count as
//! `fmu_builder_allocations`. `harness/tests/allocations.rs` reads it from
//! the FMUs in dist/ as shipped, to prove that their stepping loops
//! allocate nothing. Only the exporting library has it: a program that
//! links a unit as a Rust library (the harness's in-process reference) keeps
//! its own allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};

static COUNT: AtomicU64 = AtomicU64::new(0);

/// The system allocator, counting.
pub struct Counting;

// SAFETY: every call is forwarded to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        COUNT.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        COUNT.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        COUNT.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// Allocations and reallocations since the library was loaded.
pub fn count() -> u64 {
    COUNT.load(Ordering::Relaxed)
}
