//! The allocation counter of a unit's library, built with the feature
//! `count-allocations` (`fmu-pack --count-allocations`, for the test that
//! proves a stepping loop allocates nothing: `harness/tests/allocations.rs`,
//! run by `make test`). A cdylib has its own copy of std and of the global
//! allocator, so the host's allocator cannot see what the FMU allocates:
//! this one counts every allocation and reallocation of the library, and the
//! library exports the count as `fmu_builder_allocations` (see
//! `export_fmu!`). The FMUs in dist/ are built without it.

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

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Allocations and reallocations since the library was loaded.
pub fn count() -> u64 {
    COUNT.load(Ordering::Relaxed)
}
