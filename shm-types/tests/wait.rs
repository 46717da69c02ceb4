//! The readers' waits over real iceoryx2 services: they end when their timeout passes, also when
//! no writer will ever notify.

use std::sync::mpsc;
use std::time::Duration;

use shm_types::RobotState;
use shm_types::ipc::Ipc;
use shm_types::services::ROBOT_STATE;

fn run_id(tag: &str) -> String {
    format!("test-wait-{tag}-{}", std::process::id())
}

/// Runs `f` on a thread; `None` if it has not returned after `limit` (the thread is left behind).
fn within<T: Send + 'static>(limit: Duration, f: impl FnOnce() -> T + Send + 'static) -> Option<T> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(limit).ok()
}

#[test]
fn waits_of_less_than_a_microsecond_return_without_a_notification() {
    // iceoryx2 0.10 turns a timeout cut to 0 us into "no timeout"; Reader::wait must not.
    let done = within(Duration::from_secs(20), || {
        let ipc = Ipc::new(&run_id("sub-us"), "waiter").unwrap();
        let mut states = ipc.reader(&ROBOT_STATE).unwrap();
        for ns in [0, 1, 500, 999] {
            states.wait(Duration::from_nanos(ns));
        }
    });
    assert!(done.is_some(), "a sub-microsecond wait blocked waiting for a notification");
}

#[test]
fn wait_for_gives_up_at_its_timeout_when_nothing_comes() {
    let got = within(Duration::from_secs(20), || {
        let ipc = Ipc::new(&run_id("timeout"), "waiter").unwrap();
        let mut states = ipc.reader(&ROBOT_STATE).unwrap();
        // Many short waits: each ends on its timeout's last microseconds at some point.
        (0..200).map(|_| states.wait_for(Duration::from_micros(300), Duration::ZERO, |_| true)).find(Option::is_some)
    });
    let got: Option<Option<RobotState>> = got.expect("a wait_for with nothing to read did not return");
    assert!(got.is_none(), "read a state nobody wrote");
}
