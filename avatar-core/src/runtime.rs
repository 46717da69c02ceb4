//! The process runtime: what every process of the stack does around its loop, written once.
//!
//! In the spirit of copper-rs tasks and ros2_control's controller lifecycle, a process is a
//! [`Task`]: made with its ports before anything real-time happens, then [`Task::step`]ped by
//! [`run`] once per cycle, then [`Task::stop`]ped into its typed [`Summary`]. [`run`] owns the rest:
//! the shutdown signals between cycles, the real-time set-up (pinning, SCHED_FIFO, mlockall, the
//! DMA latency) after the ports exist, the ready and done lines, the [`EventLog`] a cycle talks
//! through (its writer thread made before the set-up, so it keeps the ordinary scheduling), the
//! whole cycle's allocation count, and the summary written whole into `--out`.
//!
//! A task paces itself in `step` (the torque loop waits for the robot's state, as libfranka's
//! control callback does; lockstep tasks wait for the simulator's tick): the runtime never sleeps
//! between steps. Sends go through [`Cycle::send`], which books the transport's own allocations
//! apart (`crate::alloc_count::CycleAllocations`).

use std::fmt::Display;
use std::io::Write;
use std::path::Path;
use std::process::ExitCode;

use crate::alloc_count::CycleAllocations;
use crate::config::Mode;
use crate::event_log::{self, EventLog};
use crate::rt::{self, RtRequest};
use crate::shutdown;
use crate::summary::Summary;

/// What a cycle tells the runtime.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Step again.
    Continue,
    /// End the loop, for this reason (as the process prints it: "the robot side went silent").
    Stop(&'static str),
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ended {
    /// SIGINT or SIGTERM.
    Shutdown,
    /// The task stopped, with its reason.
    Stopped(&'static str),
}

impl Ended {
    /// As the process prints it.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Shutdown => "shutdown requested",
            Self::Stopped(reason) => reason,
        }
    }
}

/// What a cycle has at hand besides the task itself: its event log and its sends.
pub struct Cycle<'a, N: Display + Send + 'static> {
    log: &'a mut EventLog<N>,
    allocations: &'a mut CycleAllocations,
}

impl<N: Display + Send + 'static> Cycle<'_, N> {
    /// Says something: no formatting, no I/O here (the log's thread writes it).
    pub fn note(&mut self, note: N) {
        self.log.push(note);
    }

    /// Runs a send of the transport (`|| writer.send(value)`), its allocations booked apart.
    pub fn send<R>(&mut self, send: impl FnOnce() -> R) -> R {
        self.allocations.transport(send)
    }
}

/// A process of the stack.
pub trait Task: Sized {
    /// Its name: the prefix of its lines and its log thread's name.
    const NAME: &'static str;
    /// What a cycle has to say.
    type Note: Display + Send + 'static;
    /// What it reports at the end.
    type Summary: Summary;

    /// What its ready line says after `<name> ready: run <id> mode <mode>, ` and before the
    /// real-time set-up's description.
    fn ready_line(&self) -> String;

    /// After the real-time set-up and the ready line, before the first step (the simulator
    /// publishes its first state and starts its clock here).
    fn start(&mut self, cycle: &mut Cycle<'_, Self::Note>) {
        let _ = cycle;
    }

    /// One cycle: wait for the input (the task paces itself), compute, send through `cycle`.
    fn step(&mut self, cycle: &mut Cycle<'_, Self::Note>) -> Flow;

    /// After the loop (outside it: may block briefly, print, allocate, write files): end what the
    /// task runs and build the summary. `allocations` counts the loop's cycles. An error (a file
    /// that cannot be written) names what failed.
    fn stop(self, ended: Ended, allocations: &CycleAllocations) -> Result<Self::Summary, String>;

    /// Its done line, after `process done: `.
    fn done_line(summary: &Self::Summary) -> String;
}

/// Cycles before the allocation count starts (the first connections are made on them).
pub const WARMUP_CYCLES: u64 = 100;

/// Runs `task`: real-time set-up as `rt_request` asks, its loop until it stops or a shutdown
/// signal arrives, its summary written into `out` (if there is one). Call [`shutdown::install`] before the task's
/// ports exist (so that a signal during the set-up is not lost).
pub fn run<T: Task>(
    mut task: T,
    run_id: &str,
    mode: Mode,
    rt_request: &RtRequest,
    out: Option<&Path>,
) -> Result<T::Summary, String> {
    let mut log = EventLog::spawn(T::NAME, event_log::DEFAULT_CAPACITY);
    let report = rt::apply(rt_request);
    say(format_args!("{} ready: run {run_id} mode {mode:?}, {}, {}", T::NAME, task.ready_line(), report.describe()));
    let _ = std::io::stdout().flush();
    let mut allocations = CycleAllocations::default();
    task.start(&mut Cycle { log: &mut log, allocations: &mut allocations });
    let mut cycles: u64 = 0;
    let ended = loop {
        if shutdown::requested() {
            break Ended::Shutdown;
        }
        if cycles >= WARMUP_CYCLES {
            allocations.start();
        }
        let flow = task.step(&mut Cycle { log: &mut log, allocations: &mut allocations });
        allocations.end();
        cycles += 1;
        if let Flow::Stop(reason) = flow {
            break Ended::Stopped(reason);
        }
    };
    log.finish();
    let summary = task.stop(ended, &allocations)?;
    if let Some(out) = out {
        summary.write(out).map_err(|e| format!("writing {e}"))?;
    }
    say(format_args!("{} done: {}", T::NAME, T::done_line(&summary)));
    Ok(summary)
}

/// A line on stdout, where the supervisor reads the ready and done lines. A supervisor killed
/// with SIGKILL leaves a broken pipe: the line is lost, not the process (`println!` would panic
/// after the summary is written, with a backtrace in the run's output).
fn say(line: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout().lock(), "{line}");
}

/// A process's `main`: exits at once if its supervisor is gone, runs `body`, and turns an error
/// into its message on stderr (`name: message`) and exit status 2.
pub fn main(name: &str, body: impl FnOnce() -> Result<(), String>) -> ExitCode {
    crate::lifecycle::exit_if_orphaned(name);
    crate::alloc_count::trace_from_env(name);
    match body() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: {e}");
            ExitCode::from(2)
        }
    }
}
