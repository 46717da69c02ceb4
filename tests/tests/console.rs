//! The operator console (issue 11) in a real browser: `avatar console` runs the whole stack and
//! serves the page; headless Chromium (tests::cdp) opens it with the session token and without.
//! - Live, in realtime: the page with the token drives: its WebRTC video decodes, its plots
//!   update, and a circle drawn on it with a pen (`Input.dispatchMouseEvent`, `pointerType:
//!   "pen"`) is drawn by the robot within the drawing targets of `avatar draw`. The page without
//!   the token watches: its pen is refused and counted, and nothing it does reaches the robot.
//!   The page's connection then stalls with the pen pressed (the page stops sending, its socket
//!   open): the pen lifts within 150 ms and holds, and presses again once the page speaks. Then
//!   the page goes away with the pen pressed: the pen lifts within 150 ms and holds; a new page
//!   with the token drives again and finishes the drawing.
//! - A shape in lockstep with `--camera te`: the driving page's camera keys steer the camera, a
//!   second page with the token watches (its keys refused) until the first leaves, then drives.
//! - A shape served on a network address (a private one of this host's): the console warns
//!   that it serves without TLS; the page with the token drives and its video comes over that
//!   address; a browser without the token gets a page that says it needs it (401), and is counted.

use std::f64::consts::TAU;
use std::time::Duration;

use serde_json::{Value, json};
use shm_types::{ControllerFeedback, PenTarget};
use tests::cdp::Browser;
use tests::{Draw, config, log_records, scratch};

/// One stack at a time in this file: the live test runs in realtime, and a lockstep stack beside
/// it on two cores starves the page's renderer for over 100 ms at a time, which is a lost
/// connection (the pen lifts, by design).
static ONE_STACK: std::sync::Mutex<()> = std::sync::Mutex::new(());

const PAD_RECT: &str = "(() => { const r = document.getElementById('pad').getBoundingClientRect(); return [r.left, r.top, r.width, r.height]; })()";

fn rect(b: &mut Browser, tab: &tests::cdp::Tab) -> [f64; 4] {
    let v = b.eval(tab, PAD_RECT);
    let f = |i: usize| v[i].as_f64().unwrap();
    [f(0), f(1), f(2), f(3)]
}

/// `avatar console ARGS` on a free port of 127.0.0.1 with the test config, in a scratch folder
/// named by `tag`: the run, the page's URL (with its token), the folder and the run folder.
fn console(tag: &str, args: &[&str]) -> (Draw, String, std::path::PathBuf, std::path::PathBuf) {
    console_at(tag, args, "127.0.0.1")
}

/// [`console`] on a free port of `host`.
fn console_at(tag: &str, args: &[&str], host: &str) -> (Draw, String, std::path::PathBuf, std::path::PathBuf) {
    let dir = scratch(tag);
    // The frame numbers stamped, for the page's glass to glass (the bench's instrument, tested).
    let cfg = config(&dir, &[("stamp_frame_number = false", "stamp_frame_number = true")]);
    let out = dir.join("run");
    let listen = format!("{host}:0");
    let mut all = args.to_vec();
    all.extend(["--listen", &listen, "--config", cfg.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let draw = Draw::start_command("console", &all, &dir);
    let line = draw.wait_for("avatar: the operator's page: ");
    let url = line.split("page: ").nth(1).unwrap().trim().to_string();
    assert!(url.starts_with(&format!("http://{host}:")) && url.contains("?token="), "{url}");
    (draw, url, dir, out)
}

/// Waits for the page in `tab` to drive.
fn drives(b: &mut Browser, tab: &tests::cdp::Tab, what: &str) {
    b.wait_for(tab, "window.avatar && avatar.role === 'driver'", Duration::from_secs(30), what);
}

/// Waits (up to `limit`) for the page in `tab` to have decoded some of the camera's video.
fn decodes(b: &mut Browser, tab: &tests::cdp::Tab, limit: Duration, what: &str) {
    b.wait_for(tab, "!!avatar.video && avatar.video.framesDecoded > 30", limit, what);
}

#[test]
fn a_pen_circle_drawn_on_the_page_is_drawn_by_the_robot_and_a_lost_page_lifts_the_pen() {
    let _one = ONE_STACK.lock().unwrap_or_else(|e| e.into_inner());
    let (draw, url, dir, out) = console("console-live", &["live", "--camera", "st"]);
    let mut b = Browser::launch(&dir);
    let tab = b.open(&url);
    drives(&mut b, &tab, "the page with the token drives");
    let viewer = b.open(url.split("?token").next().unwrap());
    b.wait_for(
        &viewer,
        "window.avatar && avatar.role === 'viewer'",
        Duration::from_secs(30),
        "a page without it watches",
    );
    decodes(&mut b, &tab, Duration::from_secs(60), "the camera's frames decode in the page");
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
    loop {
        let a = TAU * (start.elapsed().as_secs_f64() / round_s).min(turns);
        let (x, y) = at(a);
        b.pen(&tab, "mouseMoved", x, y, 0.6, (0.0, 0.0));
        events += 1;
        if a >= TAU * turns {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    // The pen stays down at the circle's end until the arm has drawn it: the arm draws the
    // person's path behind the pen (the lookahead, the time the pen took to touch down, slowing
    // where its limits require; it never makes that up on paper: 0.5-2.4 s on this 2-core
    // machine), as the page shows. Closing the page at once would drop the part not yet drawn
    // (the stale rule), and the ink would measure that lag instead of the drawing. The page
    // repeats the still pen's sample meanwhile.
    let circle_end = b.eval(&tab, "pageNow()").as_f64().unwrap();
    b.wait_for(
        &tab,
        &format!("avatar.followedMs !== null && avatar.followedMs >= {circle_end}"),
        Duration::from_secs(15),
        "the arm reaches the circle's end (the person's time it follows)",
    );
    let seen = b.eval(&tab, "avatar.penSent");
    assert!(seen.as_u64().unwrap() >= events, "the page sent {seen} pen samples for {events} events");
    // Beside the video, what the picture shows the person: the drawing's resolution and its
    // legible share, live from the camera's frames.
    let view = b.eval(&tab, "avatar.view");
    let info = b.eval(&tab, "document.getElementById('video-info').textContent");
    let info = info.as_str().unwrap_or_default().to_string();
    assert!(view["px_per_mm_ink"].as_f64().is_some_and(|v| v > 0.0), "the page's view: {view}");
    assert!(
        info.contains("px/mm") && info.contains("legible") && info.contains("of the frame"),
        "beside the video: {info}"
    );
    b.screenshot(&tab, &dir.join("console.png"));
    eprintln!("the page: {}", dir.join("console.png").display());

    // The connection stalls with the pen pressed: the page sends nothing for a second, its socket
    // still open (a network that drops everything, a frozen laptop; here the page's script paused
    // in the debugger, which nothing on the page can tell apart from a stall). Nothing says the
    // page has gone: the pen must lift on its silence alone (tablet-io's `pen_stale_ms`), and
    // press again when the page speaks (the page repeats the still pen's sample).
    b.call(Some(&tab), "Debugger.enable", json!({})).unwrap();
    let stall_ns = shm_types::ipc::monotonic_ns();
    b.call(Some(&tab), "Debugger.pause", json!({})).unwrap();
    std::thread::sleep(Duration::from_secs(1));
    let resume_ns = shm_types::ipc::monotonic_ns();
    b.call(Some(&tab), "Debugger.resume", json!({})).unwrap();
    b.call(Some(&tab), "Debugger.disable", json!({})).unwrap();
    std::thread::sleep(Duration::from_secs(2));

    // The page goes away with the pen still pressed (its person's laptop closed): the pen lifts
    // and holds. Then a page with the token comes back, drives, and finishes the drawing.
    let lost_ns = shm_types::ipc::monotonic_ns();
    b.close(tab);
    std::thread::sleep(Duration::from_secs(2));
    let back_ns = shm_types::ipc::monotonic_ns();
    let tab = b.open(&url);
    drives(&mut b, &tab, "a new page drives again");
    b.eval(&tab, "(avatar.finish(), avatar.finish())");

    let (status, stdout, stderr) = draw.finish(Duration::from_secs(120));
    let m: Value = serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!(status.success(), "{stdout}\n{stderr}\nmetrics: {m}");
    assert_eq!(m["outcome"]["status"], "completed", "{m}");
    // The page showed the frames' own numbers: the stationary camera's resolution at the ink, as
    // the run's measures have it.
    let run_px = m["view"]["px_per_mm_ink"]["mean"].as_f64().unwrap();
    let page_px = view["px_per_mm_ink"].as_f64().unwrap();
    assert!((page_px - run_px).abs() <= 0.25 * run_px, "the page showed {page_px} px/mm, the run's frames {run_px}");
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
    // Looser than lockstep's 0.3 N (draw.rs): a person's pen in realtime on two shared cores, with
    // some hundreds of commands lost, measured 0.29-0.40 N over runs (a realtime shape at the same
    // speed: 0.23 N).
    assert!(f("force_rms_n") < 0.5, "force RMS {} N", f("force_rms_n"));
    assert!(f("ink_coverage") > 0.9, "ink on {} of the operator's path", f("ink_coverage"));
    assert_eq!(m["ink_while_pen_up_ticks"], 0);

    let c = &m["console"];
    eprintln!("console summary: {c}");
    assert!(c["finished_by_operator"].as_bool().unwrap(), "{c}");
    assert_eq!(c["pages_connected"], 3, "{c}");
    assert!(c["refused"]["no_token"].as_u64().unwrap() >= 1, "the page without the token was refused: {c}");
    assert!(c["pen_samples"].as_u64().unwrap() >= events, "{c}");
    assert!(c["pen_to_target_ms"]["count"].as_u64().unwrap() > 100, "{c}");
    assert!(c["video_frames_sent"].as_u64().unwrap() > 100, "{c}");
    let rx = c["receiver"].as_object().unwrap();
    assert!(rx.values().all(|s| s["framesDecoded"].as_u64().unwrap_or(0) > 30), "every page decoded the video: {c}");
    // FlexFEC-03 is negotiated and its repair packets reach the browser (recovering lost ones is
    // bench/console_latency.sh's, under nftables loss).
    assert!(rx.values().all(|s| s["fecPacketsReceived"].as_u64().unwrap_or(0) > 0), "FEC reached every page: {c}");
    // Every page that received video took the playout-delay extension (frames shown as soon as
    // decoded), and the pages read the frame numbers the camera stamps (through WebCodecs, the
    // bench's glass-to-glass instrument).
    assert!(c["pages_with_playout_delay"].as_u64().unwrap() >= rx.len() as u64, "{c}");
    assert!(c["glass_to_glass_ms"]["count"].as_u64().unwrap() > 30, "the page read the stamped frame numbers: {c}");
    assert!(c["feedback_to_plot_ms"]["count"].as_u64().unwrap() > 100, "the page measured its plots: {c}");
    let tablet: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("tablet_io_summary.json")).unwrap()).unwrap();
    assert_eq!(tablet["page"]["samples"], c["pen_samples"], "tablet-io got every sample the console sent: {tablet}");
    assert_eq!(tablet["rejected"], 0, "{tablet}");
    eprintln!("stale lifts (the page silent over 100 ms): {}", tablet["page"]["stale_lifts"]);
    let cam: Value = serde_json::from_str(&std::fs::read_to_string(out.join("camera_summary.json")).unwrap()).unwrap();
    assert!(cam["requested_keyframes"].as_u64().unwrap() >= 1, "a joining page asked for an IDR: {cam}");

    // The stalled page, then the lost one: each time tablet-io's first pen-up target and
    // rt-control's lifted goal within 150 ms, and the goal up until the page spoke again (the
    // stall) or a new page came (the lost page).
    let log = out.join("log.mcap");
    let targets = log_records::<PenTarget>(&log, "tablet/pen_target");
    let fb = log_records::<ControllerFeedback>(&log, "control/feedback");
    lifts_and_holds(&targets, &fb, stall_ns, resume_ns, "page stalled");
    let pressed_after =
        fb.iter().find(|f| f.header.stamp_ns > resume_ns && f.header.stamp_ns < lost_ns && f.force_d_n > 0.0);
    let pressed_after = pressed_after.expect("the pen pressed again once the page spoke");
    eprintln!(
        "page back: the goal pressed again {:.0} ms after the page resumed",
        (pressed_after.header.stamp_ns - resume_ns) as f64 * 1e-6
    );
    lifts_and_holds(&targets, &fb, lost_ns, back_ns, "page lost");
}

/// The pen after the page fell silent at `from_ns` (`what`): tablet-io's first pen-up target and
/// rt-control's lifted goal within 150 ms, and no press from then until `until_ns`.
fn lifts_and_holds(targets: &[PenTarget], fb: &[ControllerFeedback], from_ns: u64, until_ns: u64, what: &str) {
    let up = targets
        .iter()
        .find(|p| p.header.stamp_ns > from_ns && p.pen_down == 0)
        .unwrap_or_else(|| panic!("{what}: no pen-up target after it"));
    let lifted = fb
        .iter()
        .find(|f| f.header.stamp_ns > from_ns && f.force_d_n == 0.0)
        .unwrap_or_else(|| panic!("{what}: the goal never lifted"));
    let ms = |ns: u64| (ns - from_ns) as f64 * 1e-6;
    eprintln!(
        "{what}: pen-up target after {:.1} ms, the goal lifted after {:.1} ms",
        ms(up.header.stamp_ns),
        ms(lifted.header.stamp_ns)
    );
    assert!(ms(up.header.stamp_ns) <= 150.0 && ms(lifted.header.stamp_ns) <= 150.0, "{what}: lifted late");
    let pressed_again = fb
        .iter()
        .filter(|f| f.header.stamp_ns > lifted.header.stamp_ns && f.header.stamp_ns < until_ns)
        .find(|f| f.force_d_n > 0.0);
    assert!(pressed_again.is_none(), "{what}: the pen pressed again before the page was back: {pressed_again:?}");
}

#[test]
fn the_drivers_camera_keys_steer_the_camera_and_a_second_holder_drives_once_the_first_leaves() {
    let _one = ONE_STACK.lock().unwrap_or_else(|e| e.into_inner());
    let (draw, url, dir, out) = console("console-keys", &["circle", "--camera", "te", "--mode", "lockstep"]);
    let mut b = Browser::launch(&dir);
    let first = b.open(&url);
    drives(&mut b, &first, "the first page drives");
    let second = b.open(&url);
    b.wait_for(&second, "window.avatar && avatar.role === 'holder'", Duration::from_secs(30), "the second watches");
    b.wait_for(&first, "avatar.phase === 'teleoperation'", Duration::from_secs(120), "drawing");
    let key = |b: &mut Browser, tab: &tests::cdp::Tab, k: &str| {
        for kind in ["keyDown", "keyUp"] {
            b.call(Some(tab), "Input.dispatchKeyEvent", json!({"type": kind, "key": k, "text": k})).unwrap();
        }
    };
    // Up 6 cm from the first page, down 4 from the second (w s a d r f move the camera along
    // world x, y, z; 1 cm each).
    for _ in 0..6 {
        key(&mut b, &first, "r");
    }
    key(&mut b, &second, "f");
    b.wait_for(&second, "avatar.refused.length > 0", Duration::from_secs(10), "the holder's key is refused");
    b.close(first);
    b.wait_for(&second, "avatar.role === 'driver'", Duration::from_secs(10), "the holder drives once the driver left");
    for _ in 0..4 {
        key(&mut b, &second, "f");
    }
    let (status, stdout, stderr) = draw.finish(Duration::from_secs(180));
    let m: Value = serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!(status.success(), "{stdout}\n{stderr}\nmetrics: {m}");
    assert_eq!(m["camera"], "te");
    let c = &m["console"];
    assert_eq!(c["camera_keys"], 10, "{c}");
    assert!(c["refused"]["not_driver"].as_u64().unwrap() >= 1, "{c}");
    assert_eq!(c["pen_samples"], 0, "nobody drew on the pages: {c}");
    let p: Value = serde_json::from_str(&std::fs::read_to_string(out.join("planner_summary.json")).unwrap()).unwrap();
    assert_eq!(
        p["pressed_keys"].as_u64().unwrap() + p["refused_keys"].as_u64().unwrap(),
        10,
        "the planner took every key the pages sent: {p}"
    );
    let notes: Vec<&str> = stderr.lines().chain(stdout.lines()).filter(|l| l.contains("key")).collect();
    assert!(p["pressed_keys"].as_u64().unwrap() >= 8, "most stepped the camera: {p}\n{notes:?}");
}

/// A private network address of this host's own (on `lo`, with global scope: not a loopback
/// address to the console), so that a console here serves a network address (root, as CI runs;
/// removed on drop). Each test process has its own.
struct NetworkAddress {
    ip: String,
}

impl NetworkAddress {
    fn new() -> Self {
        let pid = std::process::id();
        let ip = format!("10.213.{}.{}", (pid / 250) % 250, pid % 250 + 2);
        let o = std::process::Command::new("ip")
            .args(["addr", "add", &format!("{ip}/32"), "dev", "lo"])
            .output()
            .expect("ip (iproute2) runs");
        let exists = String::from_utf8_lossy(&o.stderr).contains("File exists");
        assert!(
            o.status.success() || exists,
            "ip addr add {ip}/32 dev lo: {} (the test needs root)",
            String::from_utf8_lossy(&o.stderr)
        );
        Self { ip }
    }
}

impl Drop for NetworkAddress {
    fn drop(&mut self) {
        let _ =
            std::process::Command::new("ip").args(["addr", "del", &format!("{}/32", self.ip), "dev", "lo"]).output();
    }
}

/// The status line of `GET path` from `addr`.
fn http_status(addr: &str, path: &str) -> String {
    use std::io::{Read, Write};
    let mut s = std::net::TcpStream::connect(addr).unwrap();
    write!(s, "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n").unwrap();
    let mut text = String::new();
    let _ = s.read_to_string(&mut text);
    text.lines().next().unwrap_or_default().to_string()
}

#[test]
fn on_a_network_address_the_page_needs_the_token_and_the_console_warns_without_tls() {
    let _one = ONE_STACK.lock().unwrap_or_else(|e| e.into_inner());
    let net = NetworkAddress::new();
    let (draw, url, dir, out) =
        console_at("console-network", &["circle", "--camera", "st", "--mode", "lockstep"], &net.ip);
    let bare = url.split("?token").next().unwrap().to_string();
    let addr = bare.trim_start_matches("http://").trim_end_matches('/').to_string();
    assert!(http_status(&addr, "/").contains(" 401 "), "the page without the token");
    assert!(http_status(&addr, "/?token=wrong").contains(" 401 "), "the page with a wrong token");
    assert!(http_status(&addr, "/console.js").contains(" 200 "), "the assets hold no secret");

    let mut b = Browser::launch(&dir);
    let tab = b.open(&url);
    drives(&mut b, &tab, "the page with the token drives");
    let stranger = b.open(&bare);
    b.wait_for(
        &stranger,
        "!!document.body && document.body.innerText.includes('needs the session token') && !window.avatar",
        Duration::from_secs(30),
        "a browser without the token is told it needs it",
    );
    decodes(&mut b, &tab, Duration::from_secs(120), "the video over the network address decodes");
    let (status, stdout, stderr) = draw.finish(Duration::from_secs(240));
    let m: Value = serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert!(status.success(), "{stdout}\n{stderr}\nmetrics: {m}");
    let warning = stderr.lines().find(|l| l.contains("without TLS")).unwrap_or_default();
    assert!(warning.contains(&net.ip), "the console warns that it serves {} without TLS:\n{stderr}", net.ip);
    let c = &m["console"];
    assert_eq!(c["pages_connected"], 1, "only the page with the token connected: {c}");
    assert!(c["refused"]["connections"].as_u64().unwrap() >= 3, "the loads without the token were counted: {c}");
    assert!(c["video_frames_sent"].as_u64().unwrap() > 30, "{c}");
}
