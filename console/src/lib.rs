//! console: the operator's web page (DESIGN.md, the `console` process).
//!
//! The person drawing through the robot is somewhere else, with a laptop and perhaps a pen
//! tablet, and nothing installed: the console serves them one page (every asset from this
//! binary, no CDN) with
//! - the camera's live video over WebRTC ([`video`]: H.264 from the camera process, SRTP/UDP,
//!   NACK/RTX, FlexFEC-03, a keyframe on PLI),
//! - rt-control's feedback as scrolling plots (contact, normal force and the full wrench, the pen
//!   pose desired and measured, the tank energy, the phase) over the page's WebSocket,
//! - the drawing input: where the pen is (hovering or pressing, pressure as size) and the strokes
//!   so far, on a surface of the paper's aspect ratio,
//! - and the drawing itself: the page's Pointer Events (a pen's pressure, altitude and azimuth,
//!   coalesced events at its full rate) go to tablet-io as `--source console` samples, checked
//!   and transformed as every other source's; the camera keys of condition `te` go to the planner.
//!
//! Who may draw is [`session`]'s: the session token, one driver at a time. [`bridge`] is the
//! shared-memory side (the process's real-time-free runtime task), [`web`] the HTTP and WebSocket
//! side on tokio; [`protocol`] is what the page and the console say to each other.

pub mod bridge;
pub mod protocol;
pub mod questionnaire;
pub mod session;
pub mod summary;
pub mod video;
pub mod web;

use std::sync::Mutex;

use bytes::Bytes;
use shm_types::ConsolePen;

/// What the web side asks the shared-memory side to send.
#[derive(Debug, Clone, Copy)]
pub enum ToRobot {
    /// A pen sample of the driving page, for tablet-io, with the page's send of its message and
    /// that message's arrival here (CLOCK_MONOTONIC ns, the send through the page's clock), for
    /// the latency's parts.
    Pen { pen: ConsolePen, sent_ns: u64, arrived_ns: u64 },
    /// A camera key of the driving page, for the planner.
    Key { key: u8, client: u32 },
    /// A page lost the picture or just joined: the camera's next frame is an IDR.
    Keyframe,
}

/// One access unit of the camera, as it goes to the pages.
#[derive(Debug, Clone)]
pub struct VideoFrame {
    /// The frame's number (its tick / frame ticks: what the camera stamps).
    pub number: u64,
    /// When the camera began rendering it, CLOCK_MONOTONIC ns.
    pub rendered_ns: u64,
    pub keyframe: bool,
    /// The Annex B access unit.
    pub data: Bytes,
}

/// A message for every page, as text; the last one the pages get says the console ends.
#[derive(Debug, Clone)]
pub struct ToPages {
    pub text: String,
    pub last: bool,
}

/// What both sides share: the session and the web side's counts.
#[derive(Debug)]
pub struct Shared {
    pub sessions: Mutex<session::Sessions>,
    pub web: Mutex<bridge::WebStats>,
}
