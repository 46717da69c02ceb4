//! A counting global allocator for the tests that prove a real-time path allocates nothing
//! (STYLE.md rule 4). A test binary installs it and counts what a closure allocates:
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: avatar_core::alloc_count::CountingAllocator = avatar_core::alloc_count::CountingAllocator;
//!
//! let (_, allocations) = avatar_core::alloc_count::count(|| controller.step());
//! assert_eq!(allocations, 0);
//! ```
//!
//! Only the thread that calls [`count`] is counted: the test harness's own threads may allocate
//! meanwhile without spoiling the figure.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

thread_local! {
    // Const-initialised: reading it never allocates, so the allocator may consult it.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn counting() -> bool {
    COUNTING.try_with(Cell::get).unwrap_or(false)
}

/// Forwards to the system allocator, counting allocations and reallocations while [`count`] runs.
pub struct CountingAllocator;

// SAFETY: every call is forwarded unchanged to the system allocator; only a counter is touched.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` and returns its result with the number of allocations it made on this thread.
/// Counts nothing unless [`CountingAllocator`] is the global allocator.
pub fn count<R>(f: impl FnOnce() -> R) -> (R, u64) {
    // Other threads never add to the counter, so the difference is this thread's.
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    COUNTING.with(|c| c.set(true));
    let r = f();
    COUNTING.with(|c| c.set(false));
    (r, ALLOCATIONS.load(Ordering::SeqCst) - before)
}
