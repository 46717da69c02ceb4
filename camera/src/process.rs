//! The `camera` process as a task of `avatar_core::runtime`: every camera frame it renders the
//! cell from the camera arm's measured pose, encodes the frame as H.264 and publishes the frame
//! (`camera/image`), its access unit (`camera/video`) and a report (`camera/report`).
//!
//! - Lockstep: renders the state of every frame tick (a multiple of `planner.frame_ticks`) with
//!   the ink up to that tick, so the video is the same on every run; rt-control keeps the stack at
//!   most `camera.lockstep_lead_frames` frames ahead of it, so that no input is lost while it
//!   works.
//! - Realtime: wakes on its own absolute 30 Hz clock (the schedule from the first state's stamp)
//!   and renders the newest state; a frame that overruns skips the frames it overlapped (counted).
//!
//! The ink comes from the simulator (`sim/ink`) as the pixels inked since the last frame; the
//! process keeps its own copy of the canvas, which it starts from the simulator's newest whole
//! canvas (`sim/canvas`, about once a second) and mends from it after a gap, so a camera started
//! again mid-drawing shows everything drawn.

use std::time::{Duration, Instant};

use avatar_core::alloc_count::CycleAllocations;
use avatar_core::config::{Config, Mode};
use avatar_core::histogram::Histogram;
use avatar_core::row_major::to_row_major;
use avatar_core::runtime::{Cycle, Ended, Flow, Task};
use avatar_core::summary::{CameraSummary, MeanMinAcc, Percentiles};
use avatar_core::{rt, shutdown};
use nalgebra::Isometry3;
use shm_types::ipc::{BlobReader, BlobWriter, Ipc, Reader, Writer};
use shm_types::services::{CAMERA_REPORT, CANVAS, IMAGE, INK, KEYFRAME_REQUEST, ROBOT_STATE, VIDEO, VIDEO_MAX_BYTES};
use shm_types::{
    CAMERA_ARM, CameraReport, CanvasHeader, DRAWING_ARM, ImageHeader, InkDelta, KeyframeRequest, RobotState, Validate,
    ValidationError, VideoHeader,
};

use crate::raster::{Image, Intrinsics, Mipmap};
use crate::scene::Scene;
use crate::video::{Video, VideoConfig};

/// How long the robot side may stay silent before the camera ends.
const ROBOT_SILENT: Duration = Duration::from_secs(3);
/// Realtime: the camera wakes this long after a frame's tick boundary, ns.
const REALTIME_PHASE_NS: u64 = 1_000_000;

/// What a frame has to say (formatted by the runtime's log thread).
#[derive(Debug, Clone, Copy)]
pub enum Note {
    StateRejected { tick: u64, error: ValidationError },
    InkRejected { tick: u64, error: ValidationError },
    InkGap { tick: u64, missed: u64 },
    VideoTooLong { tick: u64, bytes: usize },
    InkRecovered { pixels: u64 },
    EncodeFailed { tick: u64 },
}

impl std::fmt::Display for Note {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Self::StateRejected { tick, error } => write!(f, "robot state of tick {tick} rejected: {error}"),
            Self::InkRejected { tick, error } => write!(f, "ink of tick {tick} rejected: {error}"),
            Self::InkGap { tick, missed } => {
                write!(f, "tick {tick}: {missed} inked pixels never arrived; the view lacks them")
            }
            Self::VideoTooLong { tick, bytes } => write!(
                f,
                "tick {tick}: an access unit of {bytes} bytes is longer than camera/video carries ({VIDEO_MAX_BYTES}); \
                 the frame is missing from the video"
            ),
            Self::InkRecovered { pixels } => {
                write!(f, "the canvas taken over from the simulator's snapshot: {pixels} inked pixels")
            }
            Self::EncodeFailed { tick } => write!(f, "tick {tick}: the H.264 encoder failed; the frame is missing"),
        }
    }
}

/// The simulator's ink, as the camera keeps it: the canvas and the inked pixels in order.
#[derive(Debug)]
pub struct InkCopy {
    /// 0 ink, 255 paper, with its mip levels for the renderer (its size is the canvas's).
    pub canvas: Mipmap,
    /// Every inked pixel, `row * width + col` (capacity for the whole canvas: never reallocates).
    pub inked: Vec<u32>,
    /// Pixels inked in the run so far as the deltas counted them (including any missed).
    pub expected: u64,
    /// Pixels missed (deltas lost) and not yet recovered from a snapshot.
    pub missed: u64,
    /// A snapshot of the whole canvas is wanted (at the start, and after a gap).
    pub needs_snapshot: bool,
    /// Snapshots taken over.
    pub snapshots: u64,
}

impl InkCopy {
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            canvas: Mipmap::new(width, height, 255),
            inked: Vec::with_capacity(width * height),
            expected: 0,
            missed: 0,
            needs_snapshot: true,
            snapshots: 0,
        }
    }

    /// Takes over the simulator's whole canvas (`sim/canvas`) if it is of this size and holds at
    /// least what the deltas so far told of; whether it did.
    pub fn load_snapshot(&mut self, h: &CanvasHeader, pixels: &[u8]) -> bool {
        let (cols, rows) = (self.canvas.width(), self.canvas.height());
        if h.width as usize != cols || h.height as usize != rows || pixels.len() != cols * rows {
            return false;
        }
        if h.inked < self.expected {
            return false;
        }
        self.canvas.load(pixels);
        self.inked.clear();
        self.inked.extend(pixels.iter().enumerate().filter(|(_, p)| **p == 0).map(|(i, _)| i as u32));
        self.expected = h.inked;
        self.missed = 0;
        self.needs_snapshot = false;
        self.snapshots += 1;
        true
    }

    /// Applies one delta; the number of pixels found missing before it.
    pub fn apply(&mut self, d: &InkDelta) -> u64 {
        let gap = d.first.saturating_sub(self.expected);
        self.missed += gap;
        if gap > 0 {
            self.needs_snapshot = true;
        }
        let cols = self.canvas.width();
        for &p in &d.pixels[..d.count as usize] {
            let (col, row) = (p as usize % cols, p as usize / cols);
            if self.canvas.at(0, col, row) != 0 {
                self.canvas.set(col, row, 0);
                self.inked.push(p);
            }
        }
        self.expected = self.expected.max(d.first + d.count as u64);
        gap
    }
}

/// The camera process.
pub struct CameraProcess {
    mode: Mode,
    scene: Scene,
    img: Image,
    ink: InkCopy,
    video: Video,
    t_w_paper: Isometry3<f64>,
    pixel_m: f64,
    _ipc: Ipc,
    states: Reader<RobotState>,
    deltas: Reader<InkDelta>,
    canvas_in: BlobReader<CanvasHeader>,
    reports: Writer<CameraReport>,
    video_out: BlobWriter<VideoHeader>,
    image_out: BlobWriter<ImageHeader>,
    /// A viewer of the console lost the picture: the next frame is an IDR.
    keyframe_requests: Reader<KeyframeRequest>,
    stamp_frame_number: bool,
    requested_keyframes: u64,
    period_ns: u64,
    frame_ticks: u64,
    render: Histogram,
    encode: Histogram,
    /// Lockstep: the next frame's tick. Realtime: also the clock's origin.
    next_frame: u64,
    clock: Option<u64>,
    /// The newest state, and the last tick any state arrived at (for silence).
    last: Option<RobotState>,
    last_heard: Instant,
    frames: u64,
    keyframes: u64,
    skipped_frames: u64,
    video_bytes: u64,
    video_missing: u64,
    invalid: u64,
    visible_sum: f64,
    visible_min: f64,
    visible_frames: u64,
    legible_px_per_mm: f64,
    sheet_share: MeanMinAcc,
    px_per_mm_tip: MeanMinAcc,
    px_per_mm_ink: MeanMinAcc,
    legible: MeanMinAcc,
}

impl CameraProcess {
    /// The scene (URDF and meshes read), the encoder and the ports, before anything real-time.
    pub fn new(cfg: &Config, mode: Mode, run_id: &str) -> Result<Self, String> {
        let [w, h] = cfg.scene.camera.resolution;
        let k = Intrinsics::from_fov(w, h, cfg.scene.camera.fov_deg);
        let paper = &cfg.scene.paper;
        let t_w_paper = paper.nominal.to_isometry() * cfg.sim.paper_error.to_isometry();
        let pixel_m = cfg.sim.canvas_pixel_m;
        let canvas = ((paper.size_m[0] / pixel_m).round() as usize, (paper.size_m[1] / pixel_m).round() as usize);
        let scene = Scene::new(cfg, k, t_w_paper, canvas)?;
        let period_ns = cfg.run.period_us * 1000;
        let frame_ticks = cfg.planner.frame_ticks;
        let fps = 1e9 / (frame_ticks * period_ns) as f64;
        let video = Video::new(VideoConfig {
            width: w,
            height: h,
            fps,
            bitrate_bps: cfg.camera.video_bitrate_kbps * 1000,
            idr_every: (cfg.camera.idr_interval_s * fps).floor().max(1.0) as u32,
        })?;
        let ipc = Ipc::new(run_id, "camera").map_err(|e| e.to_string())?;
        let port = |e: shm_types::ipc::IpcError| e.to_string();
        Ok(Self {
            mode,
            scene,
            img: Image::new(w, h),
            ink: InkCopy::new(canvas.0, canvas.1),
            video,
            t_w_paper,
            pixel_m,
            states: ipc.reader(&ROBOT_STATE).map_err(port)?,
            deltas: ipc.reader(&INK).map_err(port)?,
            canvas_in: ipc.blob_reader(&CANVAS).map_err(port)?,
            reports: ipc.writer(&CAMERA_REPORT).map_err(port)?,
            video_out: ipc.blob_writer(&VIDEO, VIDEO_MAX_BYTES).map_err(port)?,
            image_out: ipc.blob_writer(&IMAGE, 3 * w * h).map_err(port)?,
            keyframe_requests: ipc.reader(&KEYFRAME_REQUEST).map_err(port)?,
            stamp_frame_number: cfg.camera.stamp_frame_number,
            requested_keyframes: 0,
            _ipc: ipc,
            period_ns,
            frame_ticks,
            render: Histogram::new(100_000),
            encode: Histogram::new(100_000),
            next_frame: 0,
            clock: None,
            last: None,
            last_heard: Instant::now(),
            frames: 0,
            keyframes: 0,
            skipped_frames: 0,
            video_bytes: 0,
            video_missing: 0,
            invalid: 0,
            visible_sum: 0.0,
            visible_min: 1.0,
            visible_frames: 0,
            legible_px_per_mm: cfg.camera.legible_px_per_mm,
            sheet_share: MeanMinAcc::default(),
            px_per_mm_tip: MeanMinAcc::default(),
            px_per_mm_ink: MeanMinAcc::default(),
            legible: MeanMinAcc::default(),
        })
    }

    /// Applies every ink delta up to tick `upto`; in lockstep waits until the delta of `upto`
    /// itself (and those that follow it in the same tick) are in.
    fn take_ink(&mut self, upto: u64, cycle: &mut Cycle<'_, Note>) -> bool {
        if self.ink.needs_snapshot {
            let ink = &mut self.ink;
            if self.canvas_in.try_next(|h, pixels| ink.load_snapshot(h, pixels)) == Some(true) && !ink.inked.is_empty()
            {
                cycle.note(Note::InkRecovered { pixels: ink.inked.len() as u64 });
            }
        }
        loop {
            let d = match self.mode {
                Mode::Lockstep => {
                    self.deltas.wait_for_unless(ROBOT_SILENT, Duration::from_micros(50), |_| true, shutdown::requested)
                }
                Mode::Realtime => self.deltas.try_next(),
            };
            let Some(d) = d else { return self.mode == Mode::Realtime };
            if let Err(error) = d.validate() {
                self.invalid += 1;
                cycle.note(Note::InkRejected { tick: d.tick, error });
                continue;
            }
            let missed = self.ink.apply(&d);
            if missed > 0 {
                cycle.note(Note::InkGap { tick: d.tick, missed });
            }
            if d.tick >= upto && d.more == 0 {
                return true;
            }
        }
    }

    /// Renders, encodes and publishes the frame of tick `tick` from `state`.
    fn frame(&mut self, tick: u64, state: &RobotState, cycle: &mut Cycle<'_, Note>) {
        let t0 = rt::now_ns();
        let t_w_cam = self.scene.camera_pose(&state.arms[CAMERA_ARM].q);
        self.scene.render(&mut self.img, &state.arms[DRAWING_ARM].q, &t_w_cam, &self.ink.canvas);
        let t_cam_paper = t_w_cam.inverse() * self.t_w_paper;
        let tip_paper = self.t_w_paper.inverse() * self.scene.pen_tip_w();
        let m = crate::measure::measure(
            &self.img,
            self.scene.intrinsics(),
            &t_cam_paper,
            &self.ink.inked,
            self.ink.canvas.width(),
            self.pixel_m,
            4096,
            &tip_paper,
            self.legible_px_per_mm,
        );
        let visible = m.visible_ink_fraction;
        let (pen_tip, pen_tip_px, arm_px) = self.scene.pen_tip_view(&self.img, &t_w_cam);
        if self.stamp_frame_number {
            crate::stamp::write(&mut self.img.rgb, self.img.width, self.img.height, tick / self.frame_ticks);
        }
        let t1 = rt::now_ns();
        self.render.record_ns(t1 - t0);
        let t_w_cam_rm = to_row_major(&t_w_cam);
        let (w, h) = (self.img.width, self.img.height);
        let rgb = &self.img.rgb;
        let image_out = &mut self.image_out;
        let header = ImageHeader { tick, t_w_cam: t_w_cam_rm, width: w as u32, height: h as u32, ..Default::default() };
        // 2.7 MB a 720p frame: copied into shared memory only while someone subscribes (no
        // process of the stack does; the topic is an interface for one that would, such as a
        // vision node). A subscriber that connects gets the next frame.
        if image_out.subscriber_count() > 0 {
            let _ = cycle.send(|| image_out.send(header, rgb));
        }
        let (mut bytes, mut keyframe) = (0usize, false);
        let mut asked = false;
        while self.keyframe_requests.try_next().is_some() {
            asked = true;
        }
        if asked {
            self.requested_keyframes += 1;
            self.video.force_keyframe();
        }
        match self.video.encode(&self.img.rgb, tick * self.period_ns / 1_000_000) {
            Ok(au) => {
                bytes = au.annex_b.len();
                keyframe = au.keyframe;
                let header = VideoHeader {
                    tick,
                    rendered_ns: t0,
                    width: w as u32,
                    height: h as u32,
                    keyframe: keyframe as u32,
                    ..Default::default()
                };
                let video_out = &mut self.video_out;
                if cycle.send(|| video_out.send(header, au.annex_b)).is_err() {
                    self.video_missing += 1;
                    cycle.note(Note::VideoTooLong { tick, bytes });
                }
            }
            Err(_) => {
                self.video_missing += 1;
                cycle.note(Note::EncodeFailed { tick });
            }
        }
        let t2 = rt::now_ns();
        self.encode.record_ns(t2 - t1);
        self.frames += 1;
        self.keyframes += keyframe as u64;
        self.video_bytes += bytes as u64;
        self.visible_sum += visible;
        self.visible_min = self.visible_min.min(visible);
        self.visible_frames += 1;
        self.sheet_share.add(m.sheet_share);
        if m.px_per_mm_tip > 0.0 {
            self.px_per_mm_tip.add(m.px_per_mm_tip);
        }
        if m.px_per_mm_ink > 0.0 {
            self.px_per_mm_ink.add(m.px_per_mm_ink);
        }
        if !self.ink.inked.is_empty() {
            self.legible.add(m.legible_ink_fraction);
        }
        let report = CameraReport {
            tick,
            t_w_cam: t_w_cam_rm,
            visible_ink_fraction: visible,
            sheet_share: m.sheet_share,
            px_per_mm_tip: m.px_per_mm_tip,
            px_per_mm_ink: m.px_per_mm_ink,
            px_per_mm_ink_min: m.px_per_mm_ink_min,
            legible_ink_fraction: m.legible_ink_fraction,
            render_ns: t1 - t0,
            encode_ns: t2 - t1,
            video_bytes: bytes as u64,
            frames: self.frames,
            skipped_frames: self.skipped_frames,
            ink_gaps: self.ink.missed,
            keyframe: keyframe as u32,
            pen_tip: pen_tip as u32,
            pen_tip_px,
            arm_px,
            ..Default::default()
        };
        let reports = &mut self.reports;
        let _ = cycle.send(|| reports.send(report));
    }

    /// Lockstep: the state of the next frame tick (states queued before it are passed over).
    fn lockstep_state(&mut self, cycle: &mut Cycle<'_, Note>) -> Option<Result<RobotState, ()>> {
        let next = self.next_frame;
        let s = self.states.wait_for_unless(
            Duration::from_millis(100),
            Duration::from_micros(50),
            |s| s.tick >= next,
            shutdown::requested,
        );
        let Some(s) = s else {
            return (self.last_heard.elapsed() > ROBOT_SILENT).then_some(Err(()));
        };
        self.last_heard = Instant::now();
        if let Err(error) = s.validate() {
            self.invalid += 1;
            cycle.note(Note::StateRejected { tick: s.tick, error });
            return None;
        }
        Some(Ok(s))
    }
}

impl Task for CameraProcess {
    const NAME: &'static str = "camera";
    type Note = Note;
    type Summary = CameraSummary;

    fn ready_line(&self) -> String {
        let c = self.video.config();
        format!(
            "{} x {} at {:.1} Hz, H.264 constrained baseline {} kbit/s, an IDR every {} frames",
            c.width,
            c.height,
            c.fps,
            c.bitrate_bps / 1000,
            c.idr_every
        )
    }

    fn start(&mut self, _cycle: &mut Cycle<'_, Note>) {
        self.last_heard = Instant::now();
    }

    fn step(&mut self, cycle: &mut Cycle<'_, Note>) -> Flow {
        match (self.mode, self.clock) {
            (Mode::Lockstep, _) => {
                let s = match self.lockstep_state(cycle) {
                    Some(Ok(s)) => s,
                    Some(Err(())) => return Flow::Stop("the robot side went silent"),
                    None => return Flow::Continue,
                };
                if s.tick % self.frame_ticks != 0 {
                    // Joined between frames (a restart): the next frame tick.
                    self.next_frame = s.tick.div_ceil(self.frame_ticks) * self.frame_ticks;
                    return Flow::Continue;
                }
                if !self.take_ink(s.tick, cycle) {
                    return if shutdown::requested() {
                        Flow::Continue
                    } else {
                        Flow::Stop("the robot side went silent")
                    };
                }
                self.frame(s.tick, &s, cycle);
                self.next_frame = s.tick + self.frame_ticks;
                Flow::Continue
            }
            (Mode::Realtime, None) => {
                // The clock's origin from the first state.
                match self.states.wait_for_unless(
                    Duration::from_millis(100),
                    Duration::ZERO,
                    |_| true,
                    shutdown::requested,
                ) {
                    Some(s) => {
                        self.clock = Some(s.header.stamp_ns.saturating_sub(s.tick * self.period_ns));
                        self.next_frame = s.tick.div_ceil(self.frame_ticks) * self.frame_ticks;
                        self.last = Some(s);
                        self.last_heard = Instant::now();
                        Flow::Continue
                    }
                    None if self.last_heard.elapsed() > ROBOT_SILENT => Flow::Stop("the robot side went silent"),
                    None => Flow::Continue,
                }
            }
            (Mode::Realtime, Some(origin)) => {
                let period_ns = self.period_ns;
                let wake = |f: u64| origin + f * period_ns + REALTIME_PHASE_NS;
                rt::sleep_until_ns(wake(self.next_frame));
                if let Some(s) = self.states.latest() {
                    self.last = Some(s);
                    self.last_heard = Instant::now();
                } else if self.last_heard.elapsed() > ROBOT_SILENT {
                    return Flow::Stop("the robot side went silent");
                }
                let Some(s) = self.last else { return Flow::Continue };
                if let Err(error) = s.validate() {
                    self.invalid += 1;
                    cycle.note(Note::StateRejected { tick: s.tick, error });
                } else {
                    self.take_ink(u64::MAX, cycle);
                    let frame = self.next_frame;
                    self.frame(frame, &s, cycle);
                }
                // Overran into later frames: skip every frame boundary already past.
                let mut f = self.next_frame + self.frame_ticks;
                let now = rt::now_ns();
                while wake(f) < now {
                    f += self.frame_ticks;
                    self.skipped_frames += 1;
                }
                self.next_frame = f;
                Flow::Continue
            }
        }
    }

    fn stop(self, ended: Ended, allocations: &CycleAllocations) -> Result<CameraSummary, String> {
        let c = self.video.config();
        let seconds = self.frames as f64 / c.fps;
        Ok(CameraSummary {
            ended: ended.as_str().to_string(),
            width: c.width as u32,
            height: c.height as u32,
            frames: self.frames,
            keyframes: self.keyframes,
            requested_keyframes: self.requested_keyframes,
            skipped_frames: self.skipped_frames,
            video_missing_frames: self.video_missing,
            video_bytes: self.video_bytes,
            video_kbit_s: if seconds > 0.0 { self.video_bytes as f64 * 8.0 / seconds / 1000.0 } else { 0.0 },
            render_ms: Percentiles::scaled(self.render.summary(), 1e-3),
            encode_ms: Percentiles::scaled(self.encode.summary(), 1e-3),
            visible_ink_fraction_mean: if self.visible_frames > 0 {
                self.visible_sum / self.visible_frames as f64
            } else {
                1.0
            },
            visible_ink_fraction_min: self.visible_min,
            sheet_share: self.sheet_share.get(),
            px_per_mm_tip: self.px_per_mm_tip.get(),
            px_per_mm_ink: self.px_per_mm_ink.get(),
            legible_ink_fraction: self.legible.get(),
            ink_pixels: self.ink.inked.len() as u64,
            ink_pixels_missed: self.ink.missed,
            ink_snapshots: self.ink.snapshots,
            invalid_messages: self.invalid,
            cycle_allocations: allocations.allocations,
            transport_allocations: allocations.transport,
            transport_sends: allocations.sends,
            cycles_counted: allocations.cycles,
        })
    }

    fn done_line(s: &CameraSummary) -> String {
        format!(
            "{} frames ({} x {}), {}; render p50 {:.2} ms, p99 {:.2} ms; encode p50 {:.2} ms, p99 {:.2} ms; video \
             {:.0} kbit/s, {} IDR ({} asked for by viewers)",
            s.frames,
            s.width,
            s.height,
            s.ended,
            s.render_ms.p50,
            s.render_ms.p99,
            s.encode_ms.p50,
            s.encode_ms.p99,
            s.video_kbit_s,
            s.keyframes,
            s.requested_keyframes
        )
    }
}
