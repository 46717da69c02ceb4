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
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

/// Whether each counted allocation prints where it came from ([`trace_from_env`]).
static TRACE: AtomicBool = AtomicBool::new(false);

/// The environment variable that makes a process print a backtrace for every allocation in its
/// counted cycles: `1` for every process, or one process's name (`AVATAR_ALLOC_TRACE=rt-control
/// avatar draw line`).
pub const TRACE_ENV: &str = "AVATAR_ALLOC_TRACE";

/// Reads [`TRACE_ENV`] once, at the start of process `name` (not in the allocator: reading the
/// environment allocates).
pub fn trace_from_env(name: &str) {
    let on = std::env::var(TRACE_ENV).is_ok_and(|v| v == "1" || v == name);
    TRACE.store(on, Ordering::Relaxed);
}

thread_local! {
    // Const-initialised: reading it never allocates, so the allocator may consult it.
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn counting() -> bool {
    COUNTING.try_with(Cell::get).unwrap_or(false)
}

/// With tracing on, prints the counted allocation's backtrace (the capture allocates: counting
/// is off meanwhile).
fn trace(layout: Layout) {
    if TRACE.load(Ordering::Relaxed) {
        COUNTING.with(|c| c.set(false));
        eprintln!("counted allocation of {} bytes:\n{}", layout.size(), std::backtrace::Backtrace::force_capture());
        COUNTING.with(|c| c.set(true));
    }
}

/// Forwards to the system allocator, counting allocations and reallocations while [`count`] runs.
pub struct CountingAllocator;

// SAFETY: every call is forwarded unchanged to the system allocator; only a counter is touched.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
            trace(layout);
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
            trace(layout);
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

/// Allocations of a process's own loop, cycle by cycle, counted while the process runs (the
/// process installs [`CountingAllocator`] as its global allocator): [`start`](Self::start) at the
/// top of each cycle, [`end`](Self::end) when its outputs are sent. A cycle left early (`continue`)
/// is ended by the next start. Only this thread is counted.
///
/// Sends go through [`transport`](Self::transport), which books what they allocate apart: iceoryx2
/// 0.10 allocates one small block in every `Publisher::loan_uninit` (the sample's shared state,
/// `ChunkMutSharedState::new`) and more when a new peer's connection is set up in `notify`; the
/// project cannot change that, and a test holds the rest of the cycle to zero.
#[derive(Debug, Default)]
pub struct CycleAllocations {
    before: Option<u64>,
    open_transport: u64,
    open_sends: u64,
    /// Allocations in the cycles counted, outside the transport's sends.
    pub allocations: u64,
    /// Allocations inside the transport's sends.
    pub transport: u64,
    /// The transport's sends made in the cycles counted (each [`CycleAllocations::transport`]
    /// call): what `transport` is held against, as the process itself counted them, whatever the
    /// load made it skip.
    pub sends: u64,
    /// Cycles counted.
    pub cycles: u64,
}

impl CycleAllocations {
    /// Starts counting a cycle (ending one still open).
    pub fn start(&mut self) {
        self.end();
        self.before = Some(ALLOCATIONS.load(Ordering::SeqCst));
        COUNTING.with(|c| c.set(true));
    }

    /// Runs a send of the transport, booking its allocations apart (nothing is counted outside a
    /// cycle).
    pub fn transport<R>(&mut self, send: impl FnOnce() -> R) -> R {
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        let r = send();
        if self.before.is_some() {
            self.open_transport += ALLOCATIONS.load(Ordering::SeqCst) - before;
            self.open_sends += 1;
        }
        r
    }

    /// Ends the open cycle, if any.
    pub fn end(&mut self) {
        if let Some(before) = self.before.take() {
            COUNTING.with(|c| c.set(false));
            let total = ALLOCATIONS.load(Ordering::SeqCst) - before;
            self.allocations += total - self.open_transport;
            self.transport += self.open_transport;
            self.sends += self.open_sends;
            (self.open_transport, self.open_sends) = (0, 0);
            self.cycles += 1;
        }
    }
}
