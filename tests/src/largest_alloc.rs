//! [`LargestAlloc`]: the system allocator, keeping the largest single request, so a test
//! can show that a file reader never allocates by a size the file claims.
//!
//! ```no_run
//! #[global_allocator]
//! static ALLOC: floe_tests::LargestAlloc = floe_tests::LargestAlloc;
//! // ... read hostile files ...
//! assert!(floe_tests::largest_allocation() < 64 << 20);
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

static LARGEST: AtomicUsize = AtomicUsize::new(0);

/// The largest single allocation (or reallocation) made so far under [`LargestAlloc`].
pub fn largest_allocation() -> usize {
    LARGEST.load(Ordering::Relaxed)
}

/// Starts [`largest_allocation`] again from zero.
pub fn reset_largest_allocation() {
    LARGEST.store(0, Ordering::Relaxed);
}

/// Install with `#[global_allocator]` in a test binary.
pub struct LargestAlloc;

// SAFETY: every call is forwarded unchanged to the system allocator; only a maximum is kept.
unsafe impl GlobalAlloc for LargestAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: the caller's contract for `alloc` is the system allocator's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: as for `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` was allocated by the system allocator with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        // SAFETY: as for `dealloc`, and `new_size` is the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}
