//! The page and its WebSocket (axum on tokio).
//!
//! `GET /` is the page, `/console.js`, `/painter.js` (the worker that draws the plots and the
//! pad) and `/console.css` its assets (compiled into the binary);
//! `GET /ws?token=...` opens the page's WebSocket. On it the console says hello (the page's role
//! and what it needs to lay itself out), sends its WebRTC offer once ICE gathering is done, then
//! the state messages and any refusals; the page answers the offer and sends its pen samples,
//! keys, the finish, the questionnaire's answers (`--questionnaire`, checked and saved by
//! [`crate::questionnaire`]), and what it measured (frames shown, plot latencies, its receiver's
//! statistics). Every page has its own peer connection; all of them carry the same access units.

use std::collections::{HashMap, VecDeque};
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::mpsc::Sender;
use std::time::{Duration, Instant};

use axum::Router;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Query, State};
use axum::http::{StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use serde_json::{Value, json};
use shm_types::buttons::TOUCH;
use shm_types::{ConsolePen, TabletSample};
use tokio::sync::{broadcast, mpsc, watch};
use webrtc::media_stream::track_local::{TrackLocal, TrackLocalEvent};

use crate::protocol::{Clocks, FromPage, PageClock, parse};
use crate::session::{Refusal, Role};
use crate::video::{Peer, PeerEvent, VideoSettings};
use crate::{Shared, ToPages, ToRobot, VideoFrame};

const INDEX_HTML: &str = include_str!("../web/index.html");
const CONSOLE_JS: &str = include_str!("../web/console.js");
const PAINTER_JS: &str = include_str!("../web/painter.js");
const CONSOLE_CSS: &str = include_str!("../web/console.css");

/// Frames a page remembers having been sent, to match the numbers it reports seeing.
const SENT_RING: usize = 256;
/// A page is told why its input was refused at most this often.
const REFUSAL_NOTICE: Duration = Duration::from_secs(1);
/// Keys the planner's teleoperation knows (planner::teleop).
const CAMERA_KEYS: &str = "wsadrfqeikjl";

/// What every page's task needs.
#[derive(Clone)]
pub struct App {
    pub shared: Arc<Shared>,
    pub to_robot: Sender<ToRobot>,
    pub video: broadcast::Sender<Arc<VideoFrame>>,
    pub state: broadcast::Sender<Arc<ToPages>>,
    /// The driving page's number (pages watch it to learn their role changed).
    pub driver: watch::Sender<Option<u32>>,
    pub settings: VideoSettings,
    /// What the page is told in its hello (paper size, condition, source, ...).
    pub page_config: Arc<Value>,
    /// The questionnaire the page shows after the drawing, and where its answers go.
    pub questionnaire: Option<Arc<(crate::questionnaire::Questionnaire, std::path::PathBuf)>>,
}

/// The routes.
pub fn router(app: App) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/console.js", get(|| async { asset("text/javascript; charset=utf-8", CONSOLE_JS) }))
        .route("/painter.js", get(|| async { asset("text/javascript; charset=utf-8", PAINTER_JS) }))
        .route("/console.css", get(|| async { asset("text/css; charset=utf-8", CONSOLE_CSS) }))
        .route("/ws", get(open))
        .fallback(|| async {
            (StatusCode::NOT_FOUND, "not found: the console serves /, /console.js, /painter.js, /console.css and /ws")
        })
        .with_state(app)
}

fn asset(kind: &'static str, body: &'static str) -> Response {
    served(StatusCode::OK, kind, body)
}

/// A served text with its status: never cached, its type as given.
fn served(status: StatusCode, kind: &'static str, body: &'static str) -> Response {
    (
        status,
        [
            (header::CONTENT_TYPE, kind),
            (header::CACHE_CONTROL, "no-store"),
            (header::X_CONTENT_TYPE_OPTIONS, "nosniff"),
        ],
        body,
    )
        .into_response()
}

/// The page; on a non-loopback address only with the token, and otherwise a page that says so
/// (a WebSocket refused by status cannot tell its page why).
async fn index(Query(q): Query<HashMap<String, String>>, State(app): State<App>) -> Response {
    let ok = app.shared.sessions.lock().map(|mut s| s.may_load(q.get("token").map(String::as_str)));
    match ok {
        Ok(true) => asset("text/html; charset=utf-8", INDEX_HTML),
        Ok(false) => served(StatusCode::UNAUTHORIZED, "text/html; charset=utf-8", NEEDS_TOKEN_HTML),
        Err(_) => (StatusCode::INTERNAL_SERVER_ERROR, "the session state was poisoned").into_response(),
    }
}

/// What a browser without the token is shown on a console that needs it.
const NEEDS_TOKEN_HTML: &str = "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>Robot avatar: \
the session token is needed</title></head><body style=\"font: 16px system-ui, sans-serif; margin: 3rem; max-width: 40rem\">\
<h1 style=\"font-size: 1.3rem\">This console needs the session token</h1><p>It serves a network address, so only a \
browser with the session's token may open it. Open the whole address <code>avatar console</code> printed, the one \
ending in <code>?token=...</code>, or ask the person running the robot for it.</p></body></html>";

async fn open(ws: WebSocketUpgrade, Query(q): Query<HashMap<String, String>>, State(app): State<App>) -> Response {
    let admitted = match app.shared.sessions.lock() {
        Ok(mut s) => Ok(s.admit(q.get("token").map(String::as_str))),
        Err(_) => Err(()),
    };
    match admitted {
        Ok(Some((id, role))) => ws.on_upgrade(move |socket| async move {
            let driver = app.shared.sessions.lock().ok().and_then(|s| s.driver());
            app.driver.send_replace(driver);
            page(socket, app, id, role).await
        }),
        Ok(None) => {
            (StatusCode::UNAUTHORIZED, "this console needs the session token: open the URL avatar console printed")
                .into_response()
        }
        Err(_) => (StatusCode::INTERNAL_SERVER_ERROR, "the session state was poisoned").into_response(),
    }
}

async fn send(socket: &mut WebSocket, v: &Value) -> bool {
    socket.send(Message::Text(v.to_string().into())).await.is_ok()
}

/// One page, from its WebSocket's opening to its closing.
async fn page(mut socket: WebSocket, app: App, id: u32, role: Role) {
    let (events_tx, mut events) = mpsc::unbounded_channel();
    let hello = json!({"t": "hello", "client": id, "role": role.as_str(), "config": *app.page_config});
    if !send(&mut socket, &hello).await {
        return leave(&app, id, None).await;
    }
    // `console.udp_port` is one socket: the first page's; another page's video takes any port.
    let made = match Peer::new(app.settings, events_tx.clone()).await {
        Err(_) if app.settings.udp.port() != 0 => {
            let any = VideoSettings { udp: std::net::SocketAddr::new(app.settings.udp.ip(), 0), ..app.settings };
            Peer::new(any, events_tx.clone()).await
        }
        r => r,
    };
    let mut peer = match made {
        Ok(p) => p,
        Err(e) => {
            let _ = send(&mut socket, &json!({"t": "error", "why": format!("no video: {e}")})).await;
            eprintln!("console: page {id}: no video: {e}");
            return leave(&app, id, None).await;
        }
    };
    // The receiver's keyframe requests, from the track's events.
    let track = peer.track();
    let keyframes = events_tx.clone();
    let track_events = tokio::spawn(async move {
        while let Some(e) = track.poll().await {
            if matches!(e, TrackLocalEvent::OnRtcpPacket(_)) && keyframes.send(PeerEvent::KeyframeWanted).is_err() {
                break;
            }
        }
    });
    if let Err(e) = peer.offer().await {
        let _ = send(&mut socket, &json!({"t": "error", "why": e})).await;
    }
    let mut state = app.state.subscribe();
    let mut video = app.video.subscribe();
    let mut driver = app.driver.subscribe();
    let mut connected = false;
    let mut role = role;
    let mut sent: VecDeque<(u64, u64)> = VecDeque::with_capacity(SENT_RING);
    let mut last_sample: Option<TabletSample> = None;
    let mut last_refusal: Option<Instant> = None;
    let mut page_clock = PageClock::default();
    loop {
        tokio::select! {
            m = socket.recv() => {
                let Some(Ok(m)) = m else { break };
                let text = match m {
                    Message::Text(t) => t,
                    Message::Close(_) => break,
                    _ => continue,
                };
                let arrived_ns = shm_types::ipc::monotonic_ns();
                let msg = match parse(&text) {
                    Ok(m) => m,
                    Err(e) => {
                        if let Ok(mut s) = app.shared.sessions.lock() {
                            s.refused.malformed += 1;
                        }
                        let _ = send(&mut socket, &json!({"t": "error", "why": format!("malformed message {e}")})).await;
                        continue;
                    }
                };
                let drives =
                    matches!(msg, FromPage::Pen { .. } | FromPage::Finish | FromPage::Key { .. } | FromPage::Answers { .. });
                if drives {
                    let verdict = app.shared.sessions.lock().map(|mut s| s.may_drive(id)).unwrap_or(Err(Refusal::NoToken));
                    if let Err(why) = verdict {
                        if last_refusal.is_none_or(|t| t.elapsed() >= REFUSAL_NOTICE) {
                            last_refusal = Some(Instant::now());
                            let _ = send(&mut socket, &json!({"t": "refused", "why": why.as_str()})).await;
                        }
                        continue;
                    }
                }
                match msg {
                    FromPage::Pen { sent: sent_ms, s } => {
                        let clocks = Clocks::now();
                        page_clock.arrived(arrived_ns, sent_ms);
                        let sent_ns = clocks.page_to_mono_ns(sent_ms);
                        for p in s {
                            let sample = p.to_tablet(page_clock.to_mono_ns(p.1));
                            last_sample = Some(sample);
                            let pen = ConsolePen {
                                sample,
                                seq: p.0,
                                page_event_ns: clocks.page_to_mono_ns(p.1),
                                client: id,
                                ..Default::default()
                            };
                            let _ = app.to_robot.send(ToRobot::Pen { pen, sent_ns, arrived_ns });
                        }
                    }
                    FromPage::Finish => {
                        let mut sample = last_sample.unwrap_or_default();
                        sample.buttons &= !TOUCH;
                        sample.pressure = 0.0;
                        sample.time_ns = arrived_ns;
                        let pen = ConsolePen { sample, finished: 1, client: id, ..Default::default() };
                        let _ = app.to_robot.send(ToRobot::Pen { pen, sent_ns: 0, arrived_ns });
                    }
                    FromPage::Key { k } => match k.as_bytes() {
                        [b] if CAMERA_KEYS.as_bytes().contains(&b.to_ascii_lowercase()) => {
                            let _ = app.to_robot.send(ToRobot::Key { key: b.to_ascii_lowercase(), client: id });
                        }
                        _ => {
                            let _ = send(&mut socket, &json!({"t": "error", "why": format!("'{k}' is not a camera key ({CAMERA_KEYS})")})).await;
                        }
                    },
                    FromPage::Answer { sdp } => match serde_json::from_value(sdp) {
                        Ok(sdp) => {
                            match peer.answer(sdp).await {
                                Ok(playout_delay) => {
                                    if let Ok(mut w) = app.shared.web.lock() {
                                        w.pages_with_playout_delay += u64::from(playout_delay);
                                    }
                                }
                                Err(e) => {
                                    let _ = send(&mut socket, &json!({"t": "error", "why": e})).await;
                                }
                            }
                        }
                        Err(e) => {
                            let _ = send(&mut socket, &json!({"t": "error", "why": format!("the answer is not a session description: {e}")})).await;
                        }
                    },
                    FromPage::Frames { f } => {
                        let clocks = Clocks::now();
                        if let Ok(mut w) = app.shared.web.lock() {
                            for (n, shown_ms) in f {
                                let shown_ns = clocks.page_to_mono_ns(shown_ms);
                                if let Some(&(_, rendered_ns)) = sent.iter().find(|(k, _)| *k == n)
                                    && shown_ns >= rendered_ns
                                {
                                    w.glass_to_glass.record_ns(shown_ns - rendered_ns);
                                }
                            }
                        }
                    }
                    FromPage::Plot { ms } => {
                        if let Ok(mut w) = app.shared.web.lock() {
                            for v in ms.into_iter().filter(|v| v.is_finite() && (0.0..60_000.0).contains(v)) {
                                w.plot.record_ns((v * 1e6) as u64);
                            }
                        }
                    }
                    FromPage::Answers { a } => {
                        let reply = match app.questionnaire.as_deref() {
                            None => json!({"t": "error", "why": "this run has no questionnaire"}),
                            Some((q, dir)) => match q.check(&a).and_then(|ok| crate::questionnaire::save(dir, q, &ok, id)) {
                                Ok(_) => json!({"t": "answers_saved"}),
                                Err(why) => json!({"t": "error", "why": why}),
                            },
                        };
                        let _ = send(&mut socket, &reply).await;
                    }
                    FromPage::Stats { s } => {
                        if let Ok(mut w) = app.shared.web.lock() {
                            w.receiver.insert(id.to_string(), Value::Object(s));
                        }
                    }
                }
            }
            e = events.recv() => match e {
                Some(PeerEvent::Gathered) => {
                    if let Some(offer) = peer.local_description().await {
                        let _ = send(&mut socket, &json!({"t": "offer", "sdp": offer})).await;
                    }
                }
                Some(PeerEvent::Connected) => {
                    connected = true;
                    let _ = app.to_robot.send(ToRobot::Keyframe);
                }
                Some(PeerEvent::KeyframeWanted) if peer.keyframe_due() => {
                    let _ = app.to_robot.send(ToRobot::Keyframe);
                }
                Some(PeerEvent::KeyframeWanted) => {}
                Some(PeerEvent::Closed) => connected = false,
                None => {}
            },
            f = video.recv() => match f {
                Ok(frame) if connected => {
                    match peer.send(&frame).await {
                        Ok(true) => {
                            if sent.len() == SENT_RING {
                                sent.pop_front();
                            }
                            sent.push_back((frame.number, frame.rendered_ns));
                            if let Ok(mut w) = app.shared.web.lock() {
                                w.frames_sent += 1;
                            }
                        }
                        Ok(false) => {}
                        Err(e) => eprintln!("console: page {id}: {e}"),
                    }
                }
                Ok(_) => {}
                Err(broadcast::error::RecvError::Lagged(_)) => {
                    peer.restart_on_idr();
                    let _ = app.to_robot.send(ToRobot::Keyframe);
                }
                Err(broadcast::error::RecvError::Closed) => break,
            },
            s = state.recv() => match s {
                Ok(m) => {
                    if socket.send(Message::Text(m.text.as_str().into())).await.is_err() || m.last {
                        break;
                    }
                }
                Err(broadcast::error::RecvError::Lagged(_)) => {}
                Err(broadcast::error::RecvError::Closed) => break,
            },
            Ok(()) = driver.changed() => {
                let now = app.shared.sessions.lock().map(|s| s.role(id)).unwrap_or(Role::Viewer);
                if now != role {
                    role = now;
                    let _ = send(&mut socket, &json!({"t": "role", "role": role.as_str()})).await;
                }
            }
        }
    }
    track_events.abort();
    peer.close().await;
    leave(&app, id, last_sample).await;
}

/// Page `id` is gone: a driver's pen lifts at once (it was perhaps pressing), and the next
/// holder drives.
async fn leave(app: &App, id: u32, last_sample: Option<TabletSample>) {
    let (was_driver, next) = match app.shared.sessions.lock() {
        Ok(mut s) => {
            let was = s.driver() == Some(id);
            (was, s.leave(id))
        }
        Err(_) => (false, None),
    };
    if was_driver && let Some(mut sample) = last_sample {
        sample.buttons &= !TOUCH;
        sample.pressure = 0.0;
        let now = shm_types::ipc::monotonic_ns();
        sample.time_ns = now;
        let pen = ConsolePen { sample, client: id, left: 1, ..Default::default() };
        let _ = app.to_robot.send(ToRobot::Pen { pen, sent_ns: 0, arrived_ns: now });
    }
    if was_driver {
        app.driver.send_replace(next);
    }
}

/// Serves the page on `listener` until `stop` resolves.
pub async fn serve(
    listener: tokio::net::TcpListener,
    app: App,
    stop: impl std::future::Future<Output = ()> + Send + 'static,
) {
    if let Err(e) = axum::serve(listener, router(app)).with_graceful_shutdown(stop).await {
        eprintln!("console: the web server stopped: {e}");
    }
}

/// The page's URL for `listen` with `token`.
pub fn url(listen: SocketAddr, token: &str) -> String {
    format!("http://{listen}/?token={token}")
}
