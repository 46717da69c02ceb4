//! The operator console (issue 11) in a real browser: `avatar console` runs the whole stack in
//! realtime and serves the page; headless Chromium (tests::cdp) opens it with the session token
//! and once without it. The page with the token drives: its WebRTC video decodes, its plots
//! update, and a circle drawn on it with a pen (`Input.dispatchMouseEvent`, `pointerType: "pen"`)
//! is drawn by the robot within the drawing targets of `avatar draw`. The page without the token
//! watches: its pen is refused and counted, and nothing it does reaches the robot.

use std::f64::consts::TAU;
use std::time::Duration;

use serde_json::Value;
use tests::cdp::Browser;
use tests::{Draw, config, scratch};

const PAD_RECT: &str = "(() => { const r = document.getElementById('pad').getBoundingClientRect(); return [r.left, r.top, r.width, r.height]; })()";

fn rect(b: &mut Browser, tab: &tests::cdp::Tab) -> [f64; 4] {
    let v = b.eval(tab, PAD_RECT);
    let f = |i: usize| v[i].as_f64().unwrap();
    [f(0), f(1), f(2), f(3)]
}

#[test]
fn a_pen_circle_drawn_on_the_page_is_drawn_by_the_robot_while_the_page_shows_its_video_and_state() {
    let dir = scratch("console-live");
    let cfg = config(&dir, &[]);
    let out = dir.join("run");
    let (cfg_s, out_s) = (cfg.to_str().unwrap(), out.to_str().unwrap());
    let draw = Draw::start_command(
        "console",
        &["live", "--camera", "st", "--listen", "127.0.0.1:0", "--config", cfg_s, "--out", out_s],
        &dir,
    );
    let line = draw.wait_for("avatar: the operator's page: ");
    let url = line.split("page: ").nth(1).unwrap().trim().to_string();
    assert!(url.starts_with("http://127.0.0.1:") && url.contains("?token="), "{url}");

    let mut b = Browser::launch(&dir);
    let tab = b.open(&url);
    b.wait_for(
        &tab,
        "window.avatar && avatar.role === 'driver'",
        Duration::from_secs(30),
        "the page with the token drives",
    );
    let viewer = b.open(url.split("?token").next().unwrap());
    b.wait_for(
        &viewer,
        "window.avatar && avatar.role === 'viewer'",
        Duration::from_secs(30),
        "a page without it watches",
    );
    b.wait_for(
        &tab,
        "!!avatar.video && avatar.video.framesDecoded > 30",
        Duration::from_secs(60),
        "the camera's frames decode in the page",
    );
    b.wait_for(&tab, "avatar.plotUpdates > 30", Duration::from_secs(30), "the plots update");
    b.wait_for(
        &tab,
        "avatar.phase === 'teleoperation'",
        Duration::from_secs(150),
        "the robot calibrates the paper and is ready to draw",
    );

    // The page without the token tries to draw: refused.
    let [l, t, w, h] = rect(&mut b, &viewer);
    b.pen(&viewer, "mousePressed", l + 0.3 * w, t + 0.5 * h, 0.5, (0.0, 0.0));
    b.pen(&viewer, "mouseMoved", l + 0.4 * w, t + 0.5 * h, 0.5, (0.0, 0.0));
    b.pen(&viewer, "mouseReleased", l + 0.4 * w, t + 0.5 * h, 0.0, (0.0, 0.0));
    b.wait_for(&viewer, "avatar.refused.length > 0", Duration::from_secs(10), "the page without the token is refused");
    // It leaves (two pages rendering their plots at 60 Hz starve this machine's two cores).
    b.close(viewer);

    // The circle, at a person's pace: a quarter of the pad's height in radius, once round (and a
    // little more) in 5 s, some 9 cm/s on the paper; the pen where the circle is at the moment of
    // each event, one every 10 ms (a pen's rate).
    let [l, t, w, h] = rect(&mut b, &tab);
    let (cx, cy, r) = (l + 0.5 * w, t + 0.5 * h, 0.25 * h);
    let at = |a: f64| (cx + r * a.cos(), cy + r * a.sin());
    let (x0, y0) = at(0.0);
    // The pen comes into range over the start and hovers there a moment before it presses, as a
    // person's does (the arm moves there first: rt-control takes a target 7 cm from the last one
    // as a new start, after its stale time, with a handshake move).
    let hover = std::time::Instant::now();
    while hover.elapsed() < Duration::from_millis(1500) {
        b.pen(&tab, "mouseMoved", x0, y0, 0.0, (0.0, 0.0));
        std::thread::sleep(Duration::from_millis(10));
    }
    b.pen(&tab, "mousePressed", x0, y0, 0.6, (0.0, 0.0));
    let (start, round_s, turns) = (std::time::Instant::now(), 5.0, 1.05);
    let mut events = 0;
    let end = loop {
        let a = TAU * (start.elapsed().as_secs_f64() / round_s).min(turns);
        let (x, y) = at(a);
        b.pen(&tab, "mouseMoved", x, y, 0.6, (0.0, 0.0));
        events += 1;
        if a >= TAU * turns {
            break (x, y);
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    b.pen(&tab, "mouseReleased", end.0, end.1, 0.0, (0.0, 0.0));
    std::thread::sleep(Duration::from_secs(3));
    let seen = b.eval(&tab, "avatar.penSent");
    assert!(seen.as_u64().unwrap() >= events, "the page sent {seen} pen samples for {events} events");
    b.screenshot(&tab, &dir.join("console.png"));
    eprintln!("the page: {}", dir.join("console.png").display());
    b.eval(&tab, "(avatar.finish(), avatar.finish())");

    let (status, stdout, stderr) = draw.finish(Duration::from_secs(120));
    let m: Value = serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!(status.success(), "{stdout}\n{stderr}\nmetrics: {m}");
    assert_eq!(m["outcome"]["status"], "completed", "{m}");
    assert_eq!(m["arms_stopped"], serde_json::json!([]), "an arm was stopped: {m}");
    // The drawing targets `avatar draw` holds (tests/tests/draw.rs), in realtime.
    let f = |k: &str| m[k].as_f64().unwrap_or_else(|| panic!("metrics.json lacks {k}: {m}"));
    eprintln!(
        "console circle: tracking RMS {:.3} mm (max {:.3}), force RMS {:.3} N, ink coverage {:.3}, lag {} ms",
        f("tracking_rms_mm"),
        f("tracking_max_mm"),
        f("force_rms_n"),
        f("ink_coverage"),
        m["lag_ms"]
    );
    assert!(f("tracking_samples") > 1000.0, "the circle was drawn: {m}");
    assert!(f("tracking_rms_mm") < 1.0, "tracking RMS {} mm", f("tracking_rms_mm"));
    assert!(f("tracking_max_mm") < 3.0, "tracking max {} mm", f("tracking_max_mm"));
    // The recorded drawings' bound (draw.rs): a person's pen, in realtime on a shared machine.
    assert!(f("force_rms_n") < 0.35, "force RMS {} N", f("force_rms_n"));
    assert!(f("ink_coverage") > 0.9, "ink on {} of the operator's path", f("ink_coverage"));
    assert_eq!(m["ink_while_pen_up_ticks"], 0);

    let c = &m["console"];
    eprintln!("console summary: {c}");
    assert!(c["finished_by_operator"].as_bool().unwrap(), "{c}");
    assert_eq!(c["pages_connected"], 2, "{c}");
    assert!(c["refused"]["no_token"].as_u64().unwrap() >= 1, "the page without the token was refused: {c}");
    assert!(c["pen_samples"].as_u64().unwrap() >= events, "{c}");
    assert!(c["pen_to_target_ms"]["count"].as_u64().unwrap() > 100, "{c}");
    assert!(c["video_frames_sent"].as_u64().unwrap() > 100, "{c}");
    let rx = c["receiver"].as_object().unwrap();
    assert!(rx.values().all(|s| s["framesDecoded"].as_u64().unwrap_or(0) > 30), "every page decoded the video: {c}");
    // FlexFEC-03 is negotiated and its repair packets reach the browser (recovering lost ones is
    // bench/console_latency.sh's, under nftables loss).
    assert!(rx.values().all(|s| s["fecPacketsReceived"].as_u64().unwrap_or(0) > 0), "FEC reached every page: {c}");
    assert!(c["feedback_to_plot_ms"]["count"].as_u64().unwrap() > 100, "the page measured its plots: {c}");
    let tablet: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("tablet_io_summary.json")).unwrap()).unwrap();
    assert_eq!(tablet["page"]["samples"], c["pen_samples"], "tablet-io got every sample the console sent: {tablet}");
    assert_eq!(tablet["rejected"], 0, "{tablet}");
}
