//! `console_summary.json`: who connected, what was refused, what the video and the pen did, and
//! the latencies the issue sets targets for.

use avatar_core::histogram::Histogram;
use avatar_core::summary::Summary;
use serde::{Deserialize, Serialize};

use crate::session::Refused;

/// Latency percentiles, ms.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Latency {
    pub p50: f64,
    pub p95: f64,
    pub p99: f64,
    pub max: f64,
    pub count: u64,
}

impl Latency {
    /// From a histogram of nanoseconds.
    pub fn of(h: &Histogram) -> Self {
        let ms = |p: f64| h.percentile_us(p) * 1e-3;
        Self { p50: ms(0.5), p95: ms(0.95), p99: ms(0.99), max: h.summary().max * 1e-3, count: h.count() }
    }
}

/// `console_summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConsoleSummary {
    pub ended: String,
    pub mode: String,
    /// The page's address and port.
    pub listen: String,
    /// Pages that connected, and the most at once.
    pub pages_connected: u64,
    pub pages_at_once: usize,
    /// Input refused, by reason, and connections turned away.
    pub refused: Refused,
    /// Pen samples from the driving page, published on `console/pen`, and those the transport
    /// refused.
    pub pen_samples: u64,
    pub pen_send_failures: u64,
    pub camera_keys: u64,
    /// Whether the operator finished the drawing from the page.
    pub finished_by_operator: bool,
    /// Keyframes asked of the camera (a page joined, or its receiver sent a PLI or FIR).
    pub keyframe_requests: u64,
    /// Access units read from `camera/video`, those missed, and those sent to pages (summed over
    /// the pages).
    pub video_frames_in: u64,
    pub video_frames_missed: u64,
    pub video_frames_sent: u64,
    /// A pointer event on the page to the first pen target tablet-io published from it.
    pub pen_to_target_ms: Latency,
    /// Its parts: the pointer event to the console's publication on `console/pen` (the browser and
    /// the WebSocket), and that to the pen target (shared memory and tablet-io's 5 ms step).
    pub pen_to_console_ms: Latency,
    pub console_to_target_ms: Latency,
    /// The first part's parts: the event to the page's send of it (the page's main thread), the
    /// send to its arrival (the WebSocket, the console's web thread), the arrival to the
    /// publication (the channel between the console's two sides).
    pub pen_event_to_send_ms: Latency,
    pub pen_send_to_arrival_ms: Latency,
    pub pen_arrival_to_publish_ms: Latency,
    /// A frame's render start to the page presenting it (`[camera] stamp_frame_number` on; the
    /// browser on this host).
    pub glass_to_glass_ms: Latency,
    /// rt-control's feedback published to the page drawing it in a plot (the browser on this host).
    pub feedback_to_plot_ms: Latency,
    /// The last `getStats()` inbound video figures of each page, by connection number.
    pub receiver: serde_json::Map<String, serde_json::Value>,
    /// Pages whose browser took the playout-delay extension (`console.playout_delay_ms`) in its
    /// answer: their frames are shown within that delay.
    pub pages_with_playout_delay: u64,
}

impl Summary for ConsoleSummary {
    const FILE: &'static str = "console_summary.json";
}
