//! Real-time set-up of a process (core pinning, SCHED_FIFO, locked memory, a prefaulted stack,
//! `/dev/cpu_dma_latency` held at 0) and absolute-time waits on CLOCK_MONOTONIC.
//!
//! Each step is tried on its own; where the machine does not permit it, the process runs anyway
//! and [`RtReport`] says, once, what it could not get.

use std::fs::File;
use std::io::Write;

/// What a process asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RtRequest {
    /// Core to pin to; `None` leaves the affinity alone.
    pub core: Option<usize>,
    /// SCHED_FIFO priority (1..=99); `None` keeps SCHED_OTHER.
    pub fifo_priority: Option<i32>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE) and prefault this many bytes of stack.
    pub lock_memory: bool,
    /// Hold `/dev/cpu_dma_latency` at 0 for the life of the returned guard.
    pub dma_latency_zero: bool,
}

impl RtRequest {
    /// Nothing at all: an ordinary process.
    pub const NONE: RtRequest =
        RtRequest { core: None, fifo_priority: None, lock_memory: false, dma_latency_zero: false };
}

/// What was obtained. Keep it alive: it holds `/dev/cpu_dma_latency` open.
#[derive(Debug)]
pub struct RtReport {
    /// Pinned to this core.
    pub core: Option<usize>,
    /// Running SCHED_FIFO at this priority.
    pub fifo_priority: Option<i32>,
    /// Memory is locked.
    pub memory_locked: bool,
    /// The DMA latency request is held.
    pub dma_latency_held: bool,
    /// One line per request that was refused, naming it and why.
    pub refused: Vec<String>,
    _dma: Option<File>,
}

impl RtReport {
    /// A one-line description for the process's start-up message.
    pub fn describe(&self) -> String {
        let mut s = format!(
            "core {}, {}, memory {}, dma latency {}",
            self.core.map_or("any".to_string(), |c| c.to_string()),
            self.fifo_priority.map_or("SCHED_OTHER".to_string(), |p| format!("SCHED_FIFO {p}")),
            if self.memory_locked { "locked" } else { "not locked" },
            if self.dma_latency_held { "held at 0" } else { "not held" },
        );
        if !self.refused.is_empty() {
            s.push_str("; not permitted here: ");
            s.push_str(&self.refused.join("; "));
        }
        s
    }
}

const STACK_PREFAULT_BYTES: usize = 256 * 1024;

#[inline(never)]
fn prefault_stack() {
    let mut buf = [0u8; STACK_PREFAULT_BYTES];
    // Touch every page so it is resident before the loop starts.
    for i in (0..buf.len()).step_by(4096) {
        unsafe { core::ptr::write_volatile(&mut buf[i], 1) };
    }
    core::hint::black_box(&buf);
}

fn errno() -> String {
    std::io::Error::last_os_error().to_string()
}

/// Applies `req` to the calling thread/process.
pub fn apply(req: &RtRequest) -> RtReport {
    let mut r = RtReport {
        core: None,
        fifo_priority: None,
        memory_locked: false,
        dma_latency_held: false,
        refused: Vec::new(),
        _dma: None,
    };
    if let Some(core) = req.core {
        let ids = core_affinity::get_core_ids().unwrap_or_default();
        match ids.iter().find(|c| c.id == core) {
            Some(id) if core_affinity::set_for_current(*id) => r.core = Some(core),
            Some(_) => r.refused.push(format!("pinning to core {core}: {}", errno())),
            None => r.refused.push(format!("pinning to core {core}: no such core (this machine has {})", ids.len())),
        }
    }
    if req.lock_memory {
        // SAFETY: plain syscall with constant flags.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0 {
            r.memory_locked = true;
        } else {
            r.refused.push(format!("mlockall: {}", errno()));
        }
        prefault_stack();
    }
    if let Some(prio) = req.fifo_priority {
        let param = libc::sched_param { sched_priority: prio };
        // SAFETY: the parameter lives for the call; pid 0 is the calling thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
            r.fifo_priority = Some(prio);
        } else {
            r.refused.push(format!("SCHED_FIFO priority {prio}: {}", errno()));
        }
    }
    if req.dma_latency_zero {
        match File::options().write(true).open("/dev/cpu_dma_latency") {
            Ok(mut f) => match f.write_all(&0i32.to_ne_bytes()) {
                Ok(()) => {
                    r.dma_latency_held = true;
                    r._dma = Some(f);
                }
                Err(e) => r.refused.push(format!("/dev/cpu_dma_latency: {e}")),
            },
            Err(e) => r.refused.push(format!("/dev/cpu_dma_latency: {e}")),
        }
    }
    r
}

/// CLOCK_MONOTONIC now, ns.
#[inline]
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: writes only into `ts`.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (absolute, so periods do not drift),
/// retrying on signals. Returns at once if the deadline has passed.
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` outlives the call; no remaining-time output is needed with TIMER_ABSTIME.
        let rc =
            unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, core::ptr::null_mut()) };
        if rc != libc::EINTR || crate::shutdown::requested() {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_requested_nothing_refused() {
        let r = apply(&RtRequest::NONE);
        assert!(r.refused.is_empty());
        assert!(r.describe().contains("SCHED_OTHER"));
    }

    #[test]
    fn a_missing_core_is_refused_by_name() {
        let r = apply(&RtRequest { core: Some(4096), ..RtRequest::NONE });
        assert_eq!(r.core, None);
        assert!(r.refused[0].contains("core 4096"), "{:?}", r.refused);
    }

    #[test]
    fn absolute_sleep_never_returns_early() {
        let t0 = now_ns();
        sleep_until_ns(t0 + 2_000_000);
        assert!(now_ns() >= t0 + 2_000_000);
    }
}
