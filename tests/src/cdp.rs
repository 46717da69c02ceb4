//! Headless Chromium driven over the DevTools protocol: the console's page as a person's browser
//! shows it (its WebRTC video decoding, its plots, pen input through `Input.dispatchMouseEvent`).
//!
//! One WebSocket to the browser in flattened-session mode: [`Browser::open`] makes a tab and
//! attaches to it, and every command of that tab carries its session id. Events are read past
//! and dropped (the tests ask the page for what they need with [`Tab::eval`]).

use std::io::ErrorKind;
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tungstenite::{Message, WebSocket};

/// The flags that work on this kind of machine (REFERENCE.md section 12): without the mDNS one,
/// Chromium offers only `.local` candidates and a non-browser peer never connects.
pub const FLAGS: [&str; 5] = [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--autoplay-policy=no-user-gesture-required",
    "--disable-features=WebRtcHideLocalIpsWithMdns",
];

/// A headless Chromium with its DevTools socket.
pub struct Browser {
    child: Child,
    ws: WebSocket<TcpStream>,
    next_id: u64,
    _profile: PathBuf,
}

/// One tab of a [`Browser`].
pub struct Tab {
    session: String,
    target: String,
}

/// The browser: `AVATAR_CHROMIUM`, or `chromium` on the PATH (tools/setup.sh installs it).
pub fn chromium() -> PathBuf {
    if let Some(p) = std::env::var_os("AVATAR_CHROMIUM") {
        return PathBuf::from(p);
    }
    for dir in std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default()) {
        for name in ["chromium", "chromium-browser"] {
            let p = dir.join(name);
            if p.is_file() {
                return p;
            }
        }
    }
    panic!("no chromium on the PATH: run tools/setup.sh (it installs Debian's chromium), or set AVATAR_CHROMIUM");
}

impl Browser {
    /// Starts Chromium with a fresh profile in `dir`.
    pub fn launch(dir: &Path) -> Browser {
        let profile = dir.join("chromium-profile");
        std::fs::create_dir_all(&profile).unwrap();
        let child = Command::new(chromium())
            .args(FLAGS)
            .args([
                "--remote-debugging-port=0",
                &format!("--user-data-dir={}", profile.display()),
                "--no-first-run",
                "--no-default-browser-check",
                "--window-size=1400,1100",
                "about:blank",
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromium starts");
        // Chromium writes its port and browser path into the profile once it listens.
        let port_file = profile.join("DevToolsActivePort");
        let t0 = Instant::now();
        let (port, path) = loop {
            if let Ok(text) = std::fs::read_to_string(&port_file) {
                let mut lines = text.lines();
                if let (Some(port), Some(path)) = (lines.next(), lines.next()) {
                    break (port.to_string(), path.to_string());
                }
            }
            assert!(t0.elapsed() < Duration::from_secs(30), "chromium did not open its DevTools port");
            std::thread::sleep(Duration::from_millis(50));
        };
        let stream = TcpStream::connect(format!("127.0.0.1:{port}")).unwrap();
        let (ws, _) = tungstenite::client(format!("ws://127.0.0.1:{port}{path}"), stream).expect("DevTools handshake");
        ws.get_ref().set_read_timeout(Some(Duration::from_millis(200))).unwrap();
        Browser { child, ws, next_id: 1, _profile: profile }
    }

    /// Sends `method` (to the tab's session, if given) without waiting for its result (which
    /// [`Self::call`] later reads past); its id.
    pub fn send(&mut self, tab: Option<&Tab>, method: &str, params: Value) -> Result<u64, String> {
        let id = self.next_id;
        self.next_id += 1;
        let mut msg = json!({"id": id, "method": method, "params": params});
        if let Some(t) = tab {
            msg["sessionId"] = json!(t.session);
        }
        self.ws.send(Message::Text(msg.to_string().into())).map_err(|e| format!("{method}: {e}"))?;
        Ok(id)
    }

    /// Sends `method` (to the tab's session, if given) and waits for its result.
    pub fn call(&mut self, tab: Option<&Tab>, method: &str, params: Value) -> Result<Value, String> {
        let id = self.send(tab, method, params)?;
        let t0 = Instant::now();
        loop {
            if t0.elapsed() > Duration::from_secs(30) {
                return Err(format!("{method}: no answer in 30 s"));
            }
            match self.ws.read() {
                Ok(Message::Text(t)) => {
                    let v: Value = serde_json::from_str(&t).map_err(|e| e.to_string())?;
                    if v["id"] == json!(id) {
                        if let Some(e) = v.get("error") {
                            return Err(format!("{method}: {e}"));
                        }
                        return Ok(v["result"].clone());
                    }
                }
                Ok(_) => {}
                Err(tungstenite::Error::Io(e)) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(e) => return Err(format!("{method}: {e}")),
            }
        }
    }

    /// A new tab at `url`.
    pub fn open(&mut self, url: &str) -> Tab {
        let target =
            self.call(None, "Target.createTarget", json!({"url": url, "newWindow": true})).unwrap()["targetId"]
                .as_str()
                .unwrap()
                .to_string();
        let session = self
            .call(None, "Target.attachToTarget", json!({"targetId": target, "flatten": true}))
            .unwrap()["sessionId"]
            .as_str()
            .unwrap()
            .to_string();
        Tab { session, target }
    }

    /// Closes a tab (its page goes away as if its person closed it).
    pub fn close(&mut self, tab: Tab) {
        let _ = self.call(None, "Target.closeTarget", json!({"targetId": tab.target}));
    }

    /// `expression`'s value in the tab (promises awaited).
    pub fn eval(&mut self, tab: &Tab, expression: &str) -> Value {
        self.try_eval(tab, expression).unwrap_or_else(|e| panic!("{expression}: {e}"))
    }

    /// `expression`'s value, or the DevTools error (say, no execution context while the page
    /// navigates) or the exception it threw.
    fn try_eval(&mut self, tab: &Tab, expression: &str) -> Result<Value, String> {
        let r = self.call(
            Some(tab),
            "Runtime.evaluate",
            json!({"expression": expression, "returnByValue": true, "awaitPromise": true}),
        )?;
        if let Some(e) = r.get("exceptionDetails") {
            return Err(format!("threw: {e}"));
        }
        Ok(r["result"]["value"].clone())
    }

    /// Waits until `expression` is true in the tab; panics with `what` and the page's
    /// `window.avatar` after `timeout`.
    pub fn wait_for(&mut self, tab: &Tab, expression: &str, timeout: Duration, what: &str) {
        let t0 = Instant::now();
        while t0.elapsed() < timeout {
            match self.try_eval(tab, expression) {
                Ok(Value::Bool(true)) => return,
                Ok(_) => {}
                // The page is between documents (it reloads itself into a session's next run):
                // there is no context to evaluate in until the new one has loaded.
                Err(e) if e.to_lowercase().contains("execution context") => {}
                Err(e) => panic!("{expression}: {e}"),
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        let page = self.eval(tab, "JSON.stringify(window.avatar)");
        panic!("{what}: not within {timeout:?} ({expression}); the page: {page}");
    }

    /// A pen event at CSS pixel (x, y), taken now: `kind` is mousePressed, mouseMoved or
    /// mouseReleased. Its time is the moment of this call (the DevTools `timestamp`), as a
    /// digitiser stamps its reports, however long the page then takes to get it. Moves are not
    /// waited for (a pen reports at its own rate whatever the page is doing); a press and a
    /// release are.
    pub fn pen(&mut self, tab: &Tab, kind: &str, x: f64, y: f64, force: f64, tilt: (f64, f64)) {
        let pressed = kind != "mouseReleased" && force > 0.0;
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64();
        let send: fn(&mut Self, Option<&Tab>, &str, Value) -> Result<(), String> = if kind == "mouseMoved" {
            |b, t, m, p| b.send(t, m, p).map(|_| ())
        } else {
            |b, t, m, p| b.call(t, m, p).map(|_| ())
        };
        send(
            self,
            Some(tab),
            "Input.dispatchMouseEvent",
            json!({
                "type": kind, "x": x, "y": y, "button": if kind == "mouseMoved" && !pressed { "none" } else { "left" },
                "buttons": if pressed { 1 } else { 0 }, "clickCount": if kind == "mouseMoved" { 0 } else { 1 },
                "pointerType": "pen", "force": force, "tiltX": tilt.0, "tiltY": tilt.1, "timestamp": now,
            }),
        )
        .unwrap();
    }

    /// A PNG of what the tab shows, written to `path`.
    pub fn screenshot(&mut self, tab: &Tab, path: &Path) {
        use base64::Engine;
        let r = self.call(Some(tab), "Page.captureScreenshot", json!({"format": "png"})).unwrap();
        let png = base64::engine::general_purpose::STANDARD.decode(r["data"].as_str().unwrap()).unwrap();
        std::fs::write(path, png).unwrap();
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
