//! Starting, watching and stopping the stack's processes.
//!
//! Each child gets the run's id in `AVATAR_RUN_ID` (its iceoryx2 service prefix), prints one
//! line `<name> ready...` on stdout once its ports are open, and is reaped with `waitpid` (via
//! `Child::try_wait`/`wait`) however it ends. Children are stopped in the reverse order of their
//! start: SIGTERM, a grace period, then SIGKILL. What a killed child leaves registered with
//! iceoryx2 is removed with the dead-node cleanup.
//!
//! Children die with the supervisor: each is started with `PR_SET_PDEATHSIG` = SIGTERM (set
//! between fork and exec) and the supervisor's pid in `AVATAR_SUPERVISOR_PID`, which the child
//! checks once it runs (`avatar_core::lifecycle`). The death signal follows the *thread* that
//! forked, so children are only ever started from the main thread.

use std::io::{BufRead, BufReader};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use avatar_core::lifecycle::{PARENT_DEATH_SIGNAL, SUPERVISOR_PID_ENV};
use shm_types::services::RUN_ID_ENV;

/// Why a child could not be started.
#[derive(Debug)]
pub enum SpawnError {
    /// The executable is not there.
    NotFound {
        /// Its path.
        exe: PathBuf,
    },
    /// The OS refused to start it.
    Io {
        /// The child's name.
        name: String,
        /// The OS error.
        reason: String,
    },
    /// It exited before saying it was ready.
    ExitedBeforeReady {
        /// The child's name.
        name: String,
        /// How it ended.
        status: String,
    },
    /// It did not say it was ready in time.
    ReadyTimeout {
        /// The child's name.
        name: String,
        /// How long we waited.
        after: Duration,
    },
}

impl core::fmt::Display for SpawnError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::NotFound { exe } => {
                write!(f, "{} not found (build the workspace: cargo build --release --workspace)", exe.display())
            }
            Self::Io { name, reason } => write!(f, "cannot start {name}: {reason}"),
            Self::ExitedBeforeReady { name, status } => write!(f, "{name} {status} before it was ready"),
            Self::ReadyTimeout { name, after } => write!(f, "{name} was not ready after {:.1} s", after.as_secs_f64()),
        }
    }
}

impl std::error::Error for SpawnError {}

/// How a process ended, in words.
pub fn describe(status: &ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(0), _) => "exited normally".to_string(),
        (Some(c), _) => format!("exited with status {c}"),
        (None, Some(s)) => format!("was killed by signal {s} ({})", signal_name(s)),
        _ => "ended".to_string(),
    }
}

fn signal_name(s: i32) -> &'static str {
    match s {
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        libc::SIGINT => "SIGINT",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGABRT => "SIGABRT",
        _ => "signal",
    }
}

/// A binary next to this one (`target/<profile>/sim` beside `target/<profile>/avatar`).
pub fn sibling(name: &str) -> PathBuf {
    let me = std::env::current_exe().unwrap_or_else(|_| PathBuf::from("avatar"));
    me.parent().unwrap_or(Path::new(".")).join(name)
}

/// Removes what dead processes left in iceoryx2 (before a run: from earlier crashes; after: from
/// children that were killed) and says so when there was anything.
pub fn clean_dead_nodes(when: &str) {
    let (cleaned, failed) = shm_types::ipc::cleanup_dead_nodes();
    if cleaned > 0 {
        println!("avatar: {when}: removed what {cleaned} dead process(es) left in shared memory");
    }
    if failed > 0 {
        println!("avatar: {when}: {failed} dead process(es) could not be cleaned up (permissions?)");
    }
}

struct Running {
    name: String,
    exe: PathBuf,
    args: Vec<String>,
    env: Vec<(String, String)>,
    terminal: bool,
    child: Child,
    status: Option<ExitStatus>,
}

/// The children of one run, in start order.
pub struct Stack {
    run_id: String,
    children: Vec<Running>,
}

impl Stack {
    /// An empty stack for run `run_id`.
    pub fn new(run_id: &str) -> Self {
        Self { run_id: run_id.to_string(), children: Vec::new() }
    }

    /// Starts `exe` as `name` and waits until it prints its ready line. Its further output is
    /// forwarded, each line prefixed with `[name]`. With `terminal` the child reads this
    /// process's stdin (the keyboard); otherwise its stdin is empty.
    pub fn spawn(
        &mut self,
        name: &str,
        exe: &Path,
        args: &[String],
        terminal: bool,
        ready_timeout: Duration,
    ) -> Result<(), SpawnError> {
        self.spawn_with_env(name, exe, args, &[], terminal, ready_timeout)
    }

    /// [`Stack::spawn`] with variables added to the child's environment (kept for a restart):
    /// what must not show in `ps`, such as the console's session token.
    pub fn spawn_with_env(
        &mut self,
        name: &str,
        exe: &Path,
        args: &[String],
        env: &[(String, String)],
        terminal: bool,
        ready_timeout: Duration,
    ) -> Result<(), SpawnError> {
        let child = self.start(name, exe, args, env, terminal, ready_timeout)?;
        self.children.push(Running {
            name: name.to_string(),
            exe: exe.to_path_buf(),
            args: args.to_vec(),
            env: env.to_vec(),
            terminal,
            child,
            status: None,
        });
        Ok(())
    }

    /// Starts `name` again, with the executable and arguments it was first started with, once it
    /// has ended (and was reaped by [`Stack::poll`]); it keeps its place in the stop order.
    pub fn restart(&mut self, name: &str, ready_timeout: Duration) -> Result<(), SpawnError> {
        let i = self
            .children
            .iter()
            .position(|r| r.name == name && r.status.is_some())
            .ok_or_else(|| SpawnError::Io { name: name.to_string(), reason: "it is still running".into() })?;
        let r = &self.children[i];
        let (exe, args, env, terminal) = (r.exe.clone(), r.args.clone(), r.env.clone(), r.terminal);
        let child = self.start(name, &exe, &args, &env, terminal, ready_timeout)?;
        self.children[i].child = child;
        self.children[i].status = None;
        Ok(())
    }

    fn start(
        &mut self,
        name: &str,
        exe: &Path,
        args: &[String],
        env: &[(String, String)],
        terminal: bool,
        ready_timeout: Duration,
    ) -> Result<Child, SpawnError> {
        if !exe.is_file() {
            return Err(SpawnError::NotFound { exe: exe.to_path_buf() });
        }
        // SAFETY: gettid/getpid only read the caller's ids.
        if unsafe { libc::gettid() != libc::getpid() } {
            // The death signal would fire when this thread ends, not when the supervisor does.
            return Err(SpawnError::Io {
                name: name.to_string(),
                reason: "children are started from the main thread only".into(),
            });
        }
        let supervisor = std::process::id() as libc::pid_t;
        let mut command = Command::new(exe);
        // SAFETY: the closure runs in the forked child before exec and calls only the
        // async-signal-safe prctl and getppid; it allocates nothing.
        unsafe {
            command.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, PARENT_DEATH_SIGNAL as libc::c_ulong, 0, 0, 0) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The supervisor died between fork and prctl: no signal will come.
                if libc::getppid() != supervisor {
                    return Err(std::io::Error::from_raw_os_error(libc::ESRCH));
                }
                Ok(())
            })
        };
        let mut child = command
            .args(args)
            .envs(env.iter().map(|(k, v)| (k, v)))
            .env(RUN_ID_ENV, &self.run_id)
            .env(SUPERVISOR_PID_ENV, supervisor.to_string())
            .stdin(if terminal { Stdio::inherit() } else { Stdio::null() })
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|e| SpawnError::Io { name: name.to_string(), reason: e.to_string() })?;
        let stdout = child.stdout.take().expect("stdout is piped");
        let (tx, rx) = mpsc::channel();
        let prefix = name.to_string();
        std::thread::spawn(move || {
            let mut ready_sent = false;
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                println!("[{prefix}] {line}");
                if !ready_sent && line.starts_with(&format!("{prefix} ready")) {
                    let _ = tx.send(());
                    ready_sent = true;
                }
            }
        });
        let start = Instant::now();
        loop {
            if rx.recv_timeout(Duration::from_millis(20)).is_ok() {
                return Ok(child);
            }
            if let Ok(Some(status)) = child.try_wait() {
                return Err(SpawnError::ExitedBeforeReady { name: name.to_string(), status: describe(&status) });
            }
            if start.elapsed() > ready_timeout {
                let _ = child.kill();
                let _ = child.wait();
                return Err(SpawnError::ReadyTimeout { name: name.to_string(), after: ready_timeout });
            }
        }
    }

    /// The first child found to have ended since the last call, reaped, with how it ended.
    pub fn poll(&mut self) -> Option<(String, ExitStatus)> {
        for r in &mut self.children {
            if r.status.is_none()
                && let Ok(Some(status)) = r.child.try_wait()
            {
                r.status = Some(status);
                return Some((r.name.clone(), status));
            }
        }
        None
    }

    /// Stops every child still running, last started first: SIGTERM, up to `grace` to exit,
    /// then SIGKILL. Every child is reaped. Returns how each one that was running ended.
    pub fn stop_all(&mut self, grace: Duration) -> Vec<(String, ExitStatus)> {
        let mut ended = Vec::new();
        for r in self.children.iter_mut().rev() {
            if r.status.is_some() {
                continue;
            }
            // SAFETY: plain kill(2) on our own child's pid.
            unsafe { libc::kill(r.child.id() as libc::pid_t, libc::SIGTERM) };
            let deadline = Instant::now() + grace;
            let status = loop {
                match r.child.try_wait() {
                    Ok(Some(s)) => break s,
                    _ if Instant::now() >= deadline => {
                        let _ = r.child.kill();
                        break r.child.wait().unwrap_or_else(|_| ExitStatus::from_raw(libc::SIGKILL));
                    }
                    _ => std::thread::sleep(Duration::from_millis(5)),
                }
            };
            r.status = Some(status);
            ended.push((r.name.clone(), status));
        }
        ended
    }
}

impl Drop for Stack {
    fn drop(&mut self) {
        // Never leave a child behind, whatever path led here.
        self.stop_all(Duration::from_millis(500));
    }
}
