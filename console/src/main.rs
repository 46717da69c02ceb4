//! `console`: the operator's web page (what it serves and says: the `console` library).
//!
//! ```text
//! console [--config FILE] [--run-id ID] [--out DIR] [--mode lockstep|realtime] [--listen ADDR:PORT]
//!         [--camera au|st|te] [--source TEXT] [--reference PNG] [--questionnaire FILE] [--session]
//! ```
//! The session token comes from `AVATAR_CONSOLE_TOKEN` (the supervisor's), or is made here and
//! printed with the page's URL. At the end it writes `console_summary.json` into `--out`.

use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use avatar_core::cli::ProcessArgs;
use avatar_core::config::Config;
use avatar_core::token::TOKEN_ENV;
use avatar_core::{runtime, shutdown, token};
use clap::Parser;
use console::bridge::{Bridge, WebSide, WebStats};
use console::session::Sessions;
use console::video::VideoSettings;
use console::web::{App, serve, url};
use console::{Shared, ToPages, VideoFrame};
use serde_json::json;
use shm_types::CameraCondition;
use tokio::sync::{broadcast, watch};

/// The operator's web page: the camera's video, the robot's state, the drawing input, and
/// drawing from the browser.
#[derive(Debug, clap::Parser)]
#[command(version)]
struct Options {
    #[command(flatten)]
    common: ProcessArgs,
    /// Where console_summary.json goes.
    #[arg(long, value_name = "DIR", default_value = ".")]
    out: PathBuf,
    /// The page's address and port (default: `console.listen` of the config). Anything but a
    /// loopback address needs the session token for every connection.
    #[arg(long, value_name = "ADDR:PORT")]
    listen: Option<SocketAddr>,
    /// The camera condition of the run (the page offers the camera keys for te).
    #[arg(long, value_name = "COND", default_value = "au", value_parser = avatar_core::cli::camera())]
    camera: CameraCondition,
    /// What the stack draws, as the page shows it ("the page", a shape, a recording's name).
    #[arg(long, value_name = "TEXT", default_value = "the page")]
    source: String,
    /// The reference drawing the person copies, shown faintly on the drawing pad (an 8-bit
    /// grayscale PNG of the paper, as `tablet-io --reference-png` writes it).
    #[arg(long, value_name = "PNG")]
    reference: Option<PathBuf>,
    /// A questionnaire the page shows once the drawing is finished (`console::questionnaire`);
    /// the answers go to --out as questionnaire.json.
    #[arg(long, value_name = "FILE")]
    questionnaire: Option<PathBuf>,
    /// More drawings follow on this URL (`avatar study human`): once this run has ended, the page
    /// waits for the next console and reloads itself into it.
    #[arg(long)]
    session: bool,
}

fn main() -> ExitCode {
    runtime::main("console", run)
}

fn run() -> Result<(), String> {
    let Options { common, out, listen, camera, source, reference, questionnaire, session } = Options::parse();
    let run_id = common.run_id.ok_or("--run-id ID (or AVATAR_RUN_ID) is required")?;
    let cfg = Config::load(&common.config).map_err(|e| e.to_string())?;
    let mode = common.mode.unwrap_or(cfg.run.mode);
    let questionnaire = questionnaire.map(|p| console::questionnaire::Questionnaire::load(&p)).transpose()?;
    let reference = match &reference {
        Some(p) => {
            let bytes = std::fs::read(p).map_err(|e| format!("--reference {}: {e}", p.display()))?;
            if !bytes.starts_with(b"\x89PNG") {
                return Err(format!("--reference {}: not a PNG", p.display()));
            }
            use base64::Engine as _;
            Some(format!("data:image/png;base64,{}", base64::engine::general_purpose::STANDARD.encode(bytes)))
        }
        None => None,
    };
    let listen = match listen {
        Some(a) => a,
        None => cfg.console.listen.parse().map_err(|e| format!("console.listen '{}': {e}", cfg.console.listen))?,
    };
    std::fs::create_dir_all(&out).map_err(|e| format!("cannot create --out {}: {e}", out.display()))?;
    let (token, token_given) = match std::env::var(TOKEN_ENV) {
        Ok(t) if !t.is_empty() => (t, true),
        _ => (token::new()?, false),
    };
    let token_required = !listen.ip().is_loopback();
    if token_required {
        eprintln!(
            "console: warning: serving {listen} without TLS: the page, its token and the video's keys cross the network \
             in the clear; put the console behind an HTTPS proxy, or reach it over a VPN or an SSH tunnel"
        );
    }
    // The socket first: a port in use stops the start here, by name.
    let tcp = std::net::TcpListener::bind(listen).map_err(|e| {
        format!("cannot serve the page on {listen}: {e} (another console? choose one with --listen ADDR:PORT)")
    })?;
    tcp.set_nonblocking(true).map_err(|e| format!("{listen}: {e}"))?;
    let listen = tcp.local_addr().map_err(|e| format!("{listen}: {e}"))?;
    shutdown::install();

    let shared = Arc::new(Shared {
        sessions: Mutex::new(Sessions::new(token.clone(), token_required)),
        web: Mutex::new(WebStats::default()),
    });
    let (to_robot, from_web) = std::sync::mpsc::channel();
    let (video_tx, _) = broadcast::channel::<Arc<VideoFrame>>(16);
    let (state_tx, _) = broadcast::channel::<Arc<ToPages>>(64);
    let [w, h] = cfg.scene.camera.resolution;
    let page_config = json!({
        "paper_m": cfg.scene.paper.size_m,
        "camera": camera.as_str(),
        "source": source,
        "mode": format!("{mode:?}").to_lowercase(),
        "frame": [w, h],
        "frame_stamp": cfg.camera.stamp_frame_number,
        "state_rate_hz": cfg.console.state_rate_hz,
        "fec": cfg.console.fec,
        "camera_keys": "wsadrfqeikjl",
        "reference": reference,
        "questionnaire": questionnaire,
        "run": run_id,
        "session": session,
    });
    let app = App {
        shared: Arc::clone(&shared),
        to_robot,
        video: video_tx.clone(),
        state: state_tx.clone(),
        driver: watch::Sender::new(None),
        settings: VideoSettings {
            udp: SocketAddr::new(listen.ip(), cfg.console.udp_port),
            fec: cfg.console.fec,
            fec_media_packets: cfg.console.fec_media_packets,
            fec_repair_packets: cfg.console.fec_repair_packets,
            playout_delay: cfg.console.playout_delay_10ms(),
        },
        page_config: Arc::new(page_config),
        questionnaire: questionnaire.map(|q| Arc::new((q, out.clone()))),
    };
    let bridge =
        Bridge::new(&cfg, mode, &run_id, listen.to_string(), WebSide { from_web, video_tx, state_tx, shared })?;

    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let web = std::thread::Builder::new()
        .name("console-web".into())
        .spawn(move || -> Result<(), String> {
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .thread_name("console-tokio")
                .enable_all()
                .build()
                .map_err(|e| format!("the web side's runtime: {e}"))?;
            rt.block_on(async move {
                let listener = tokio::net::TcpListener::from_std(tcp).map_err(|e| format!("{listen}: {e}"))?;
                serve(listener, app, async move {
                    let _ = stop_rx.await;
                })
                .await;
                Ok::<(), String>(())
            })?;
            rt.shutdown_timeout(Duration::from_millis(500));
            Ok(())
        })
        .map_err(|e| format!("cannot start the web side: {e}"))?;
    if !token_given {
        println!("console: the page is at {}", url(listen, &token));
    }
    let result = runtime::run(bridge, &run_id, mode, &cfg.console.process.rt_request(mode), Some(&out));
    let _ = stop_tx.send(());
    match web.join() {
        Ok(Err(e)) => eprintln!("console: {e}"),
        Err(_) => eprintln!("console: the web side panicked"),
        Ok(Ok(())) => {}
    }
    result.map(|_| ())
}
