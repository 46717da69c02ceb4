//! The operator console's latencies and its video under packet loss (issue 11's targets), on the
//! real stack with headless Chromium: `bench/console_latency.sh` runs it (as root: nftables drops
//! the video's packets on loopback).
//!
//! ```text
//! cargo bench -p tests --bench console -- [SECONDS=20] [LOSSES=0,1,3,5] [FEC=on,off] [SIZE=1280x720] [PLAYOUT=0,0]
//! ```
//! For each FEC setting and loss: `avatar console live --mode realtime` at SIZE (1280 x 720) with
//! the frame number stamped into every frame, `console.playout_delay_ms` = [PLAYOUT] (`none`:
//! `[]`), the shipped cores and priorities (the stack alone on the machine, as a user runs it),
//! the loss applied to every UDP packet the console sends
//! (`nft ... numgen random mod 100 < LOSS drop`, so media, RTX, FEC and RTCP alike), the page
//! opened, a circle drawn with the pen for SECONDS, the drawing finished; then what the page and
//! the console measured:
//! - glass to glass: a frame's render start (the camera's clock) to the page presenting it
//!   (`requestVideoFrameCallback`'s `presentationTime`, the frame found by its stamped number),
//! - freezes: the longest time between two presented frames, the gaps over 200 ms, and Chromium's
//!   `freezeCount` and `framesDropped`,
//! - packets: dropped on the wire (nftables' counter), lost as the receiver counts them at the end
//!   (`packetsLost`: neither recovered by FEC nor retransmitted), FEC packets received,
//!   retransmissions received, NACKs sent,
//! - pen to robot: a pointer event to the first pen target tablet-io published from it, and its
//!   parts (the page's thread, the WebSocket, the console, tablet-io),
//! - feedback to plot: rt-control's feedback published to the page drawing it.
//!
//! The rows go to stdout as a table and to `target/console-bench.json`.

use std::f64::consts::TAU;
use std::process::Command;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tests::cdp::{Browser, Tab};
use tests::{Draw, config_as_shipped, root, scratch};

/// The UDP port of the video's ICE candidate, so that nftables can drop what leaves it.
const UDP_PORT: u16 = 50_555;
const TABLE: &str = "avatar_console_bench";

fn nft(args: &str) -> String {
    let o = Command::new("nft")
        .args(args.split_whitespace())
        .output()
        .expect("nft runs (bench/console_latency.sh installs nftables)");
    assert!(o.status.success(), "nft {args}: {}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Drops `loss` % of the UDP packets the console sends from its video port.
fn lossy(loss: u32) {
    let _ = Command::new("nft").args(["delete", "table", "inet", TABLE]).output();
    nft(&format!("add table inet {TABLE}"));
    nft(&format!("add chain inet {TABLE} out {{ type filter hook output priority 0 ; }}"));
    nft(&format!("add rule inet {TABLE} out udp sport {UDP_PORT} numgen random mod 100 < {loss} counter drop"));
}

/// Packets the rule dropped, and the table removed.
fn dropped() -> u64 {
    let text = nft(&format!("list chain inet {TABLE} out"));
    let _ = Command::new("nft").args(["delete", "table", "inet", TABLE]).output();
    text.split_whitespace()
        .collect::<Vec<_>>()
        .windows(2)
        .find(|w| w[0] == "packets")
        .and_then(|w| w[1].parse().ok())
        .unwrap_or(0)
}

fn pad(b: &mut Browser, tab: &Tab) -> [f64; 4] {
    let v = b.eval(
        tab,
        "(() => { const r = document.getElementById('pad').getBoundingClientRect(); return [r.left, r.top, r.width, r.height]; })()",
    );
    [0, 1, 2, 3].map(|i| v[i].as_f64().unwrap())
}

fn run(fec: bool, loss: u32, seconds: f64, (width, height): (u32, u32), playout: &str) -> Value {
    let dir = scratch(&format!("bench-console-{}-{loss}", if fec { "fec" } else { "nofec" }));
    let cfg = config_as_shipped(
        &dir,
        &[
            ("playout_delay_ms = [0, 0]", &format!("playout_delay_ms = {playout}")),
            ("resolution = [320, 180]", &format!("resolution = [{width}, {height}]")),
            ("stamp_frame_number = false", "stamp_frame_number = true"),
            ("udp_port = 0 ", &format!("udp_port = {UDP_PORT} ")),
            ("fec = true ", if fec { "fec = true " } else { "fec = false " }),
        ],
    );
    let out = dir.join("run");
    lossy(loss);
    let draw = Draw::start_command(
        "console",
        &[
            "live",
            "--camera",
            "st",
            "--listen",
            "127.0.0.1:0",
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &dir,
    );
    let line = draw.wait_for("avatar: the operator's page: ");
    let url = line.split("page: ").nth(1).unwrap().trim().to_string();
    let mut b = Browser::launch(&dir);
    let tab = b.open(&url);
    b.wait_for(&tab, "!!window.avatar && avatar.phase === 'teleoperation'", Duration::from_secs(180), "ready to draw");
    let [l, t, _, h] = pad(&mut b, &tab);
    let w = pad(&mut b, &tab)[2];
    let (cx, cy, r) = (l + 0.5 * w, t + 0.5 * h, 0.25 * h);
    let at = |a: f64| (cx + r * a.cos(), cy + r * a.sin());
    let hover = Instant::now();
    while hover.elapsed() < Duration::from_millis(1500) {
        b.pen(&tab, "mouseMoved", at(0.0).0, at(0.0).1, 0.0, (0.0, 0.0));
        std::thread::sleep(Duration::from_millis(10));
    }
    b.pen(&tab, "mousePressed", at(0.0).0, at(0.0).1, 0.6, (0.0, 0.0));
    let start = Instant::now();
    let mut p = at(0.0);
    while start.elapsed().as_secs_f64() < seconds {
        p = at(TAU * start.elapsed().as_secs_f64() / 5.0);
        b.pen(&tab, "mouseMoved", p.0, p.1, 0.6, (0.0, 0.0));
        std::thread::sleep(Duration::from_millis(10));
    }
    b.pen(&tab, "mouseReleased", p.0, p.1, 0.0, (0.0, 0.0));
    std::thread::sleep(Duration::from_secs(2));
    let page: Value = serde_json::from_str(b.eval(&tab, "JSON.stringify(window.avatar)").as_str().unwrap()).unwrap();
    b.eval(&tab, "(avatar.finish(), avatar.finish())");
    let (status, _, stderr) = draw.finish(Duration::from_secs(120));
    let wire = dropped();
    let c: Value = serde_json::from_str(&std::fs::read_to_string(out.join("console_summary.json")).unwrap()).unwrap();
    let m: Value = serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!(status.success(), "{stderr}\n{m}");
    let cam: Value = serde_json::from_str(&std::fs::read_to_string(out.join("camera_summary.json")).unwrap()).unwrap();
    let v = &page["video"];
    let jitter_buffer_ms =
        v["jitterBufferDelay"].as_f64().zip(v["jitterBufferEmittedCount"].as_f64()).map(|(d, n)| 1e3 * d / n.max(1.0));
    json!({
        "fec": fec, "loss_percent": loss,
        "glass_to_glass_ms": c["glass_to_glass_ms"],
        "pen_to_target_ms": c["pen_to_target_ms"],
        "pen_to_console_ms": c["pen_to_console_ms"],
        "console_to_target_ms": c["console_to_target_ms"],
        "pen_event_to_send_ms": c["pen_event_to_send_ms"],
        "pen_send_to_arrival_ms": c["pen_send_to_arrival_ms"],
        "pen_arrival_to_publish_ms": c["pen_arrival_to_publish_ms"],
        "feedback_to_plot_ms": c["feedback_to_plot_ms"],
        "longest_frame_gap_ms": page["longestFrameGapMs"],
        "frame_gaps_over_200ms": page["framesGapsOver200ms"],
        "freeze_count": v["freezeCount"], "total_freezes_s": v["totalFreezesDuration"],
        "frames_decoded": v["framesDecoded"], "frames_dropped": v["framesDropped"],
        "packets_received": v["packetsReceived"], "packets_dropped_on_the_wire": wire, "packets_lost": v["packetsLost"],
        "fec_packets_received": v["fecPacketsReceived"], "fec_packets_discarded": v["fecPacketsDiscarded"],
        "retransmitted_packets_received": v["retransmittedPacketsReceived"], "nack_count": v["nackCount"],
        "pli_count": v["pliCount"], "pages_with_playout_delay": c["pages_with_playout_delay"],
        // A page that connected again (its WebSocket closed, or its video never came: the page's
        // own retry after 10 s) shows the gap of the reconnection.
        "pages_connected": c["pages_connected"], "video_retries": page["videoRetries"], "page_errors": page["errors"],
        "page_closes": page["closes"], "longest_frame_gap_ended_at_ms": page["longestFrameGapEndedAtMs"],
        "tracking_rms_mm": m["tracking_rms_mm"], "ink_coverage": m["ink_coverage"],
        // Where glass to glass goes: the camera's render and encode, the frames it had to skip
        // (behind its 30 Hz clock), the browser's jitter buffer per frame.
        "size": [width, height], "playout_delay_ms": playout,
        "camera_render_ms": cam["render_ms"], "camera_encode_ms": cam["encode_ms"],
        "camera_frames": cam["frames"], "camera_skipped_frames": cam["skipped_frames"],
        "jitter_buffer_ms": jitter_buffer_ms,
    })
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let seconds: f64 = args.first().map_or(20.0, |s| s.parse().expect("SECONDS"));
    let losses: Vec<u32> =
        args.get(1).map_or("0,1,3,5", String::as_str).split(',').map(|s| s.parse().expect("LOSSES")).collect();
    let fecs: Vec<bool> = args.get(2).map_or("on,off", String::as_str).split(',').map(|s| s == "on").collect();
    let size = args
        .get(3)
        .map_or(Some((1280, 720)), |s| s.split_once('x').and_then(|(w, h)| Some((w.parse().ok()?, h.parse().ok()?))))
        .expect("SIZE is WIDTHxHEIGHT, say 640x360");
    let playout = match args.get(4).map_or("0,0", String::as_str) {
        "none" => "[]".to_string(),
        p => format!("[{p}]"),
    };
    let mut rows = Vec::new();
    for &fec in &fecs {
        for &loss in &losses {
            let row = run(fec, loss, seconds, size, &playout);
            eprintln!("{row}");
            rows.push(row);
        }
    }
    let f = |v: &Value| v.as_f64().map_or("-".into(), |x| format!("{x:.1}"));
    println!(
        "fec loss | glass-to-glass p50 p95 ms | longest gap ms, gaps>200ms, freezes | wire drops, lost, FEC rx, RTX rx, NACKs | pen->robot p50 p99 | fb->plot p95"
    );
    for r in &rows {
        println!(
            "{:3} {:3}% | {:>6} {:>6} | {:>6} {:>3} {:>3} | {:>5} {:>5} {:>5} {:>5} {:>5} | {:>5} {:>5} | {:>5}",
            if r["fec"].as_bool().unwrap() { "on" } else { "off" },
            r["loss_percent"],
            f(&r["glass_to_glass_ms"]["p50"]),
            f(&r["glass_to_glass_ms"]["p95"]),
            f(&r["longest_frame_gap_ms"]),
            r["frame_gaps_over_200ms"],
            r["freeze_count"],
            r["packets_dropped_on_the_wire"],
            r["packets_lost"],
            r["fec_packets_received"],
            r["retransmitted_packets_received"],
            r["nack_count"],
            f(&r["pen_to_target_ms"]["p50"]),
            f(&r["pen_to_target_ms"]["p99"]),
            f(&r["feedback_to_plot_ms"]["p95"]),
        );
    }
    let path = root().join("target/console-bench.json");
    std::fs::write(&path, serde_json::to_string_pretty(&rows).unwrap()).unwrap();
    println!("rows in {}", path.display());
}
