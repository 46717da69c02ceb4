//! `DrawingController::torque` allocates nothing: a counting global allocator over 5000 calls
//! in closed loop with the simulator, pen up and pen down (the only test in this binary, so no
//! other thread allocates while counting).

mod common;

use avatar_core::alloc_count::{CountingAllocator, count};
use common::Cell;
use rt_control::PenGoal;
use shm_types::TorqueCommand;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn torque_allocates_nothing_over_5000_calls() {
    let mut cell = Cell::new(true);
    let above = cell.pose_at(0.2, 0.15, 0.005);
    let on = cell.pose_at(0.2, 0.15, 0.0);
    let n = cell.normal();
    let mut calls = 0;
    let mut allocs = 0;
    for k in 0..5000 {
        let goal = if k < 1500 { PenGoal::at_rest(above, false, 0.0) } else { PenGoal::at_rest(on, true, 3.0) };
        let m = cell.measurement();
        let (out, a) = count(|| cell.ctl.torque(&m, &goal, &n));
        allocs += a;
        calls += 1;
        let cmd = TorqueCommand { tau_d: [out.tau, [0.0; 7]], enabled: [1, 0], ..Default::default() };
        cell.sim.step(Some(&cmd));
    }
    eprintln!("{allocs} allocations in {calls} calls of DrawingController::torque");
    assert_eq!(allocs, 0);
    assert_eq!(calls, 5000);
}
