//! The `sim` process as a task of `avatar_core::runtime`: the simulated cell with its ports, its
//! clock (lockstep: advance when the tick's command arrives; realtime: an absolute CLOCK_MONOTONIC
//! period, catching up after a stall of its own) and what it counts.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use avatar_core::alloc_count::CycleAllocations;
use avatar_core::config::{Config, Mode};
use avatar_core::histogram::Histogram;
use avatar_core::record_batch::Digest;
use avatar_core::runtime::{Cycle, Ended, Flow, Task};
use avatar_core::summary::{ArmSummary, CanvasFile, Published, SimSummary};
use avatar_core::{rt, shutdown};
use shm_types::ipc::{BlobWriter, Ipc, Reader, Writer};
use shm_types::services::{CANVAS, CANVAS_EVERY_TICKS, INK, ROBOT_STATE, SIM_TRUTH, TORQUE_COMMAND};
use shm_types::{CanvasHeader, INK_DELTA_MAX, InkDelta, RobotMode, RobotState, SimTruth, StopReason, TorqueCommand};

use crate::fci_endpoint::{self, FciArm};
use crate::{ArmInput, Simulator};

/// With an external controller: once it has answered, a controller silent this long (wall
/// time; in lockstep this long after the lockstep timeout) whose command publisher is gone has
/// ended, and so does the run, in order; so has one silent for `lifecycle::PEER_DEAD`, even if its
/// publisher is still registered (`avatar_core::lifecycle::peer_gone`).
const CONTROLLER_SILENT: Duration = Duration::from_secs(3);

/// What the simulator says while it runs (written by the event log's thread).
#[derive(Debug, Clone, Copy)]
pub enum Note {
    /// Lockstep: no command for tick `tick` within `waited_ms`.
    NoCommand { tick: u64, waited_ms: u64 },
    /// The controller fell silent for good.
    ControllerGone { tick: u64, silent_s: f64 },
    /// An arm served over FCI: a client, a motion, a reflex.
    Fci(fci_endpoint::Event),
}

impl std::fmt::Display for Note {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Self::NoCommand { tick, waited_ms } => write!(
                f,
                "tick {tick}: no command within {waited_ms} ms; the arms re-use the last one and count it lost until the controller answers"
            ),
            Self::ControllerGone { tick, silent_s } => {
                write!(f, "tick {tick}: the controller is gone (silent for {silent_s:.1} s); ending the run")
            }
            Self::Fci(e) => write!(f, "{e}"),
        }
    }
}

/// The simulator as a task of the runtime: the cell, its ports, its clock and what it counts.
pub struct Sim {
    sim: Simulator,
    mode: Mode,
    external_controller: bool,
    out: PathBuf,
    /// Stop after this many ticks (`--duration-s`).
    max_ticks: Option<u64>,
    period_ns: u64,
    timeout: Duration,
    silent_limit: Duration,
    ipc: Ipc,
    state_out: Writer<RobotState>,
    truth_out: Writer<SimTruth>,
    /// The ink since the last camera frame, every `frame_ticks` ticks (a message kept here, 8 kB,
    /// rather than built on the stack each time).
    ink_out: Writer<InkDelta>,
    ink_msg: Box<InkDelta>,
    /// The whole canvas every `CANVAS_EVERY_TICKS`, for a camera that starts late.
    canvas_out: BlobWriter<CanvasHeader>,
    frame_ticks: u64,
    commands: Reader<TorqueCommand>,
    log: Digest,
    /// The arms served over FCI (`sim --fci`); the others take `robot/command`.
    fci: Vec<FciArm>,
    /// When the last state went out on shared memory, and the answers' round trips.
    state_sent_ns: u64,
    ipc_round_trip: Histogram,
    ipc_late: u64,
    compute: Histogram,
    wakeup: Histogram,
    rejected: u64,
    starved: bool,
    waiting_for_first: bool,
    last_command: Option<Instant>,
    caught_up_ticks: u64,
    /// The realtime clock's origin, and the wall clock's, set at the start.
    t0: u64,
    wall0: Instant,
}

impl Sim {
    /// The cell and its ports, before anything real-time.
    /// `max_ticks`: stop after this many ticks; `external_controller`: a controller process answers
    /// every state (without one the arms stay braked); `fci`: the arms (index, address) served
    /// over FCI instead, with `urdf` as the robot model (realtime only: the robot is the clock).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        mut sim: Simulator,
        cfg: &Config,
        mode: Mode,
        run_id: &str,
        out: &Path,
        duration_s: Option<f64>,
        external_controller: bool,
        fci: &[(usize, SocketAddr)],
        urdf: &str,
    ) -> Result<Self, String> {
        if !fci.is_empty() && mode != Mode::Realtime {
            return Err("sim --fci runs in realtime only (--mode realtime): over FCI the robot's 1 kHz clock paces the client, there is no lockstep".into());
        }
        let fci = fci
            .iter()
            .map(|&(i, addr)| FciArm::bind(i, ["drawing", "camera"][i], addr, urdf))
            .collect::<Result<Vec<_>, _>>()?;
        for a in &fci {
            sim.arms_mut()[a.index].without_client_conditioning();
        }
        let period_ns = cfg.run.period_us * 1000;
        let timeout = Duration::from_millis(cfg.run.lockstep_timeout_ms);
        let ipc = Ipc::new(run_id, "sim").map_err(|e| e.to_string())?;
        let port = |e: shm_types::ipc::IpcError| e.to_string();
        let canvas_bytes = sim_canvas_bytes(&sim);
        Ok(Self {
            sim,
            mode,
            external_controller,
            out: out.to_path_buf(),
            max_ticks: duration_s.map(|d| (d * 1e9 / period_ns as f64).round() as u64),
            period_ns,
            timeout,
            silent_limit: if mode == Mode::Lockstep { timeout + CONTROLLER_SILENT } else { CONTROLLER_SILENT },
            state_out: ipc.writer(&ROBOT_STATE).map_err(port)?,
            truth_out: ipc.writer(&SIM_TRUTH).map_err(port)?,
            ink_out: ipc.writer(&INK).map_err(port)?,
            canvas_out: ipc.blob_writer(&CANVAS, canvas_bytes).map_err(port)?,
            ink_msg: Box::default(),
            frame_ticks: cfg.planner.frame_ticks,
            commands: ipc.reader(&TORQUE_COMMAND).map_err(port)?,
            ipc,
            log: Digest::default(),
            fci,
            state_sent_ns: 0,
            ipc_round_trip: Histogram::new(100_000),
            ipc_late: 0,
            compute: Histogram::new(10_000),
            wakeup: Histogram::new(10_000),
            rejected: 0,
            starved: false,
            waiting_for_first: external_controller && mode == Mode::Lockstep,
            last_command: None,
            caught_up_ticks: 0,
            t0: 0,
            wall0: Instant::now(),
        })
    }

    /// Publishes the current state and truth, and at a camera frame tick the ink since the last.
    fn publish(&mut self, cycle: &mut Cycle<'_, Note>) {
        let s = self.sim.robot_state();
        let (state_out, truth_out, truth) = (&mut self.state_out, &mut self.truth_out, self.sim.truth());
        self.state_sent_ns = rt::now_ns();
        let _ = cycle.send(|| state_out.send(s));
        let _ = cycle.send(|| truth_out.send(truth));
        // What the run's log must hold (header aside: the transport stamps it as it sends).
        self.log.add_message(&s);
        if s.tick.is_multiple_of(self.frame_ticks) {
            self.publish_ink(s.tick, cycle);
        }
        if s.tick.is_multiple_of(CANVAS_EVERY_TICKS) {
            let c = self.sim.canvas();
            let (width, height) = c.size();
            let header = CanvasHeader {
                tick: s.tick,
                inked: c.inked_pixels(),
                width: width as u32,
                height: height as u32,
                ..Default::default()
            };
            let out = &mut self.canvas_out;
            let _ = cycle.send(|| out.send(header, c.pixels()));
        }
    }

    /// The pixels inked since the last frame tick, in as many [`InkDelta`]s as they fill (at
    /// least one).
    fn publish_ink(&mut self, tick: u64, cycle: &mut Cycle<'_, Note>) {
        let (width, height) = self.sim.canvas().size();
        let (msg, out) = (&mut *self.ink_msg, &mut self.ink_out);
        self.sim.canvas_mut().take_fresh(|first, fresh| {
            let mut chunks = fresh.chunks(INK_DELTA_MAX).peekable();
            let mut first = first;
            loop {
                let chunk = chunks.next().unwrap_or(&[]);
                msg.tick = tick;
                msg.first = first;
                msg.width = width as u32;
                msg.height = height as u32;
                msg.count = chunk.len() as u32;
                msg.pixels[..chunk.len()].copy_from_slice(chunk);
                msg.more = chunks.peek().is_some() as u32;
                let _ = cycle.send(|| out.send(*msg));
                first += chunk.len() as u64;
                if msg.more == 0 {
                    break;
                }
            }
        });
    }
}

/// The canvas's size in bytes (one a pixel).
fn sim_canvas_bytes(sim: &Simulator) -> usize {
    let (w, h) = sim.canvas().size();
    w * h
}

/// Non-finite torques are the robot's to handle (it stops the arm with a reason); a malformed
/// `enabled` flag makes the message meaningless: refused and counted.
fn usable(c: &TorqueCommand, rejected: &mut u64) -> bool {
    if c.enabled.iter().any(|e| *e > 1) {
        *rejected += 1;
        return false;
    }
    true
}

impl Task for Sim {
    const NAME: &'static str = "sim";
    type Note = Note;
    type Summary = SimSummary;

    fn ready_line(&self) -> String {
        let mut line =
            format!("services under {}", self.ipc.service_name(&ROBOT_STATE).trim_end_matches(ROBOT_STATE.name));
        for a in &self.fci {
            line += &format!("; the {} arm on FCI at {}", a.name, a.local_addr());
        }
        line
    }

    fn start(&mut self, cycle: &mut Cycle<'_, Note>) {
        self.wall0 = Instant::now();
        self.publish(cycle);
        self.t0 = rt::now_ns();
    }

    /// One tick: the command that answers the last state (waited for in lockstep, due by the tick
    /// boundary in realtime), the physics, the next state.
    fn step(&mut self, cycle: &mut Cycle<'_, Note>) -> Flow {
        if self.max_ticks.is_some_and(|t| self.sim.tick() >= t) {
            return Flow::Stop("the run's duration is over");
        }
        let k = self.sim.tick();
        let (period_ns, external) = (self.period_ns, self.external_controller);
        let period = Duration::from_nanos(period_ns);
        let rejected = &mut self.rejected;
        let cmd = match self.mode {
            Mode::Lockstep if external => {
                let wait = if self.waiting_for_first {
                    Duration::from_millis(50)
                } else if self.starved {
                    period
                } else {
                    self.timeout
                };
                let c = self.commands.wait_for_unless(
                    wait,
                    Duration::from_micros(50),
                    |c| c.tick == k && usable(c, rejected),
                    shutdown::requested,
                );
                if self.waiting_for_first {
                    if c.is_none() {
                        // A controller that connects now must still receive state 0.
                        self.state_out.update_connections();
                        return Flow::Continue;
                    }
                    self.waiting_for_first = false;
                }
                // Braked arms (a session ended) re-use and count nothing: nothing to report.
                let in_session = self.sim.arms().iter().any(|a| a.mode() == RobotMode::Move);
                if c.is_none() && !self.starved && !shutdown::requested() && in_session {
                    cycle.note(Note::NoCommand { tick: k, waited_ms: wait.as_millis() as u64 });
                }
                self.starved = c.is_none();
                c
            }
            Mode::Lockstep => None,
            Mode::Realtime => {
                let deadline = self.t0 + (k + 1) * period_ns;
                let now = rt::now_ns();
                for a in &mut self.fci {
                    a.poll(&mut self.sim.arms_mut()[a.index], k, |e| cycle.note(Note::Fci(e)));
                }
                // Someone answers each state (a controller on shared memory, a client on FCI):
                // after a stall of the simulator each caught-up state still gets its period.
                let answered = external || self.fci.iter().any(FciArm::awaiting);
                if now < deadline || !answered {
                    // An arm on FCI: the answer to its state k, due by the same boundary.
                    let until = Instant::now() + Duration::from_nanos(deadline.saturating_sub(now));
                    for a in &mut self.fci {
                        a.receive_until(until);
                    }
                    rt::sleep_until_ns(deadline);
                    self.wakeup.record_ns(rt::now_ns().saturating_sub(deadline));
                    // The answer to state k had to arrive before this tick boundary.
                    let mut c = None;
                    while let Some(m) = self.commands.try_next() {
                        if m.tick == k && usable(&m, rejected) {
                            self.ipc_round_trip.record_ns(m.header.stamp_ns.saturating_sub(self.state_sent_ns));
                            c = Some(m);
                        } else if m.tick < k {
                            self.ipc_late += 1;
                        }
                    }
                    c
                } else {
                    // Behind schedule: this process was held up past the boundary (this VM's
                    // hypervisor takes the CPU for milliseconds; a real robot never stalls). The
                    // missed ticks are caught up back to back so that simulated time stays on
                    // the wall clock, but each state still gives the controller up to a period
                    // to answer, as a robot on its own 1 kHz would: otherwise every caught-up
                    // tick would count lost and a 20 ms stall of the simulator would stop the
                    // arm for a fault that is not the controller's.
                    self.wakeup.record_ns(now - deadline);
                    self.caught_up_ticks += 1;
                    let until = Instant::now() + period;
                    for a in &mut self.fci {
                        a.receive_until(until);
                    }
                    let c = if external {
                        self.commands.wait_for_unless(
                            period,
                            Duration::ZERO,
                            |c| c.tick == k && usable(c, rejected),
                            shutdown::requested,
                        )
                    } else {
                        None
                    };
                    if let Some(m) = &c {
                        self.ipc_round_trip.record_ns(m.header.stamp_ns.saturating_sub(self.state_sent_ns));
                    }
                    c
                }
            }
        };
        if shutdown::requested() {
            // A wait cut short by SIGTERM is not a lost command.
            return Flow::Continue;
        }
        if cmd.is_some() {
            self.last_command = Some(Instant::now());
        } else if external
            && let Some(silent) = self.last_command.map(|t| t.elapsed())
            && avatar_core::lifecycle::peer_gone(silent, self.silent_limit, self.commands.publisher_count())
        {
            cycle.note(Note::ControllerGone { tick: k, silent_s: silent.as_secs_f64() });
            return Flow::Stop("the controller is gone");
        }
        let start = rt::now_ns();
        let mut inputs = ArmInput::from_command(cmd.as_ref());
        let arms = self.sim.arms_mut();
        for a in &mut self.fci {
            let i = a.index;
            inputs[i] = a.input(&mut arms[i]);
        }
        self.sim.step_each(inputs);
        let tick = self.sim.tick();
        for a in &mut self.fci {
            let arm = &self.sim.arms()[a.index];
            a.after_step(arm);
            a.publish(arm, tick);
        }
        self.publish(cycle);
        self.compute.record_ns(rt::now_ns() - start);
        Flow::Continue
    }

    fn stop(self, _ended: Ended, allocations: &CycleAllocations) -> Result<SimSummary, String> {
        let wall_s = self.wall0.elapsed().as_secs_f64();
        let png = self.out.join("ink.png");
        self.sim.canvas().write_png(&png).map_err(|e| format!("writing {}: {e}", png.display()))?;
        let arms = self
            .sim
            .arms()
            .iter()
            .zip(["drawing", "camera"])
            .enumerate()
            .map(|(i, (a, name))| {
                let s = a.state();
                let served = self.fci.iter().find(|f| f.index == i);
                ArmSummary {
                    arm: name.into(),
                    mode: a.mode().as_str().into(),
                    stop_reason: StopReason::from_u32(s.stop_reason).map_or("unknown", |r| r.as_str()).into(),
                    lost_commands: s.lost_commands,
                    success_rate: s.control_command_success_rate,
                    transport: if served.is_some() { "fci" } else { "iceoryx2" }.into(),
                    commands_on_time: a.contract().on_time_total,
                    commands_late: served.map_or(self.ipc_late, |f| f.status().commands_late),
                    round_trip_us: served.map_or(&self.ipc_round_trip, |f| f.round_trip()).summary().into(),
                }
            })
            .collect();
        let (width, height) = self.sim.canvas().size();
        Ok(SimSummary {
            mode: self.mode,
            ticks: self.sim.tick(),
            wall_time_s: wall_s,
            arms,
            inked_pixels: self.sim.canvas().inked_pixels(),
            canvas: CanvasFile { file: "ink.png".into(), width, height, pixel_m: self.sim.canvas().pixel_m() },
            rejected_commands: self.rejected,
            states_published: Published {
                record: "RobotState".into(),
                record_bytes: size_of::<RobotState>(),
                count: self.log.count(),
                digest: self.log.hex(),
            },
            tick_compute_us: self.compute.summary().into(),
            wakeup_latency_us: self.wakeup.summary().into(),
            caught_up_ticks: self.caught_up_ticks,
            tick_allocations: allocations.allocations,
            transport_allocations: allocations.transport,
            transport_sends: allocations.sends,
            ticks_counted: allocations.cycles,
        })
    }

    fn done_line(s: &SimSummary) -> String {
        format!("{} ticks in {:.2} s wall, {} pixels inked", s.ticks, s.wall_time_s, s.inked_pixels)
    }
}
