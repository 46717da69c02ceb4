//! Children die with their supervisor.
//!
//! The supervisor starts each child with `PR_SET_PDEATHSIG` set to SIGTERM (between fork and
//! exec), so that when the supervisor dies, however it dies, every child gets SIGTERM and runs
//! its own orderly shutdown; and with the supervisor's pid in [`SUPERVISOR_PID_ENV`]. A supervisor
//! that died before the child's death signal was set leaves a child that no signal will reach:
//! [`exit_if_orphaned`], called near the top of each process's `main`, sets the death signal again
//! (for a child started by anything else that sets the variable) and then checks that the parent
//! is still the supervisor; otherwise the child exits at once. A process started without the
//! variable (by hand, by a test) is left alone.

/// The environment variable that carries the supervisor's pid to its children.
pub const SUPERVISOR_PID_ENV: &str = "AVATAR_SUPERVISOR_PID";

/// The signal a child gets when its supervisor dies.
pub const PARENT_DEATH_SIGNAL: i32 = libc::SIGTERM;

/// How long a peer may stay silent, however it looks, before a process takes it for gone: a
/// killed process's publisher stays registered with iceoryx2 until the dead-node cleanup, s.
pub const PEER_DEAD: std::time::Duration = std::time::Duration::from_secs(30);

/// Whether a peer that has been heard from before and is silent for `quiet` is gone: silent
/// longer than `silent_limit` with none of its publishers left (`publishers`), or longer than
/// [`PEER_DEAD`] whatever iceoryx2 says. A peer that is there but silent (a controller counted
/// lost, a starved process) is not gone before [`PEER_DEAD`].
pub fn peer_gone(quiet: std::time::Duration, silent_limit: std::time::Duration, publishers: usize) -> bool {
    quiet > PEER_DEAD || (quiet > silent_limit && publishers == 0)
}

/// Exits the process (status 2, saying why on stderr, as `name: ...`) if it was started by a
/// supervisor that is no longer its parent. Call it once, near the top of `main`, from the main
/// thread.
pub fn exit_if_orphaned(name: &str) {
    let Ok(value) = std::env::var(SUPERVISOR_PID_ENV) else { return };
    // SAFETY: prctl(PR_SET_PDEATHSIG) takes a signal number and touches no memory of ours.
    unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, PARENT_DEATH_SIGNAL as libc::c_ulong, 0, 0, 0) };
    // SAFETY: getppid cannot fail.
    let parent = unsafe { libc::getppid() };
    if let Err(e) = check_parent(&value, parent) {
        eprintln!("{name}: {e}; exiting");
        std::process::exit(2);
    }
}

/// `Ok` when `value` (the variable's text) is the pid `parent`; otherwise why not.
pub fn check_parent(value: &str, parent: i32) -> Result<(), String> {
    let supervisor: i32 = value
        .trim()
        .parse()
        .ok()
        .filter(|p| *p > 0)
        .ok_or_else(|| format!("{SUPERVISOR_PID_ENV}={value:?} is not a process id"))?;
    if supervisor == parent {
        Ok(())
    } else {
        Err(format!("its supervisor (pid {supervisor}) is gone: the parent is now pid {parent}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_silent_peer_is_gone_once_its_publishers_are_or_after_the_dead_time() {
        let s = |secs: u64| std::time::Duration::from_secs(secs);
        assert!(!peer_gone(s(2), s(3), 0));
        assert!(peer_gone(s(4), s(3), 0));
        assert!(!peer_gone(s(4), s(3), 1));
        assert!(!peer_gone(s(29), s(3), 1));
        assert!(peer_gone(s(31), s(3), 1));
    }

    #[test]
    fn the_parent_must_be_the_supervisor() {
        assert!(check_parent("1234", 1234).is_ok());
        let e = check_parent("1234", 1).unwrap_err();
        assert!(e.contains("1234") && e.contains("pid 1"), "{e}");
        for bad in ["", "abc", "-5", "0"] {
            let e = check_parent(bad, 1).unwrap_err();
            assert!(e.contains(SUPERVISOR_PID_ENV), "{e}");
        }
    }
}
