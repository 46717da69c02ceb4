//! `DrawingController::torque` allocates nothing: a counting global allocator over 5000 calls
//! in closed loop with the simulator, pen up and pen down (the only test in this binary, so no
//! other thread allocates while counting).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use common::Cell;
use rt_control::PenGoal;
use shm_types::TorqueCommand;

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCS: AtomicU64 = AtomicU64::new(0);

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn torque_allocates_nothing_over_5000_calls() {
    let mut cell = Cell::new(true);
    let above = cell.pose_at(0.2, 0.15, 0.005);
    let on = cell.pose_at(0.2, 0.15, 0.0);
    let n = cell.normal();
    let mut calls = 0;
    for k in 0..5000 {
        let goal = if k < 1500 { PenGoal::at_rest(above, false, 0.0) } else { PenGoal::at_rest(on, true, 3.0) };
        let m = cell.measurement();
        COUNTING.store(true, Ordering::SeqCst);
        let out = cell.ctl.torque(&m, &goal, &n);
        COUNTING.store(false, Ordering::SeqCst);
        calls += 1;
        let cmd = TorqueCommand { tau_d: [out.tau, [0.0; 7]], enabled: [1, 0], ..Default::default() };
        cell.sim.step(Some(&cmd));
    }
    let allocs = ALLOCS.load(Ordering::SeqCst);
    eprintln!("{allocs} allocations in {calls} calls of DrawingController::torque");
    assert_eq!(allocs, 0);
    assert_eq!(calls, 5000);
}
