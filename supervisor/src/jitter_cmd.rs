//! `avatar jitter`: the wake-up latency of the stack's 1 kHz loop beside cyclictest's, on the same
//! core, in one run (so that both see the same machine: on a hypervisor the host's spikes come and
//! go, and only a ratio within one run means anything).
//!
//! 1. `cyclictest -m -p PRIO -i 1000 -a CORE -t 1 -h 10000` for the duration: SCHED_FIFO, 1 ms
//!    absolute-time loop, memory locked, `/dev/cpu_dma_latency` at 0, a 1 us histogram;
//! 2. the simulator (on the other core) and rt-control (on CORE, at its configured priority) in
//!    realtime for the same duration: rt-control sleeps until each state arrives, as libfranka's
//!    callback does, and records how long after the robot sent it the loop woke;
//!
//! optionally under `stress-ng` load on every core for both. Prints p50, p99, p99.9 and max of
//! both and their ratios, and writes `jitter.json` and an OSADL-style histogram (`latency.svg`,
//! `latency.png`) into the run folder.

use std::os::unix::process::CommandExt as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use avatar_core::config::Config;
use avatar_core::shutdown;
use avatar_core::summary::{RtControlSummary, SimSummary, Summary};

use crate::children::{Stack, clean_dead_nodes, describe, sibling};

/// `avatar jitter`.
#[derive(Debug, clap::Args)]
pub struct JitterArgs {
    /// The stack's configuration (default: config/avatar.toml); its control.process.priority is
    /// the priority of both loops.
    #[arg(long, value_name = "FILE")]
    config: Option<String>,
    /// Seconds of each measurement (cyclictest, then the stack).
    #[arg(long, value_name = "S", default_value_t = 20.0, value_parser = avatar_core::cli::seconds)]
    seconds: f64,
    /// The core both loops run on (default: control.process.core of the config); the simulator
    /// runs on another.
    #[arg(long, value_name = "N")]
    core: Option<usize>,
    /// Load every core with stress-ng (CPU, memory and I/O workers) during both measurements.
    #[arg(long)]
    load: bool,
    /// The folder for jitter.json and the histogram (default: runs/jitter-<time>).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Write into --out even if it holds files.
    #[arg(long)]
    force: bool,
}

/// Latency statistics, us.
#[derive(Debug, Clone, Copy)]
struct Stats {
    p50: f64,
    p99: f64,
    p999: f64,
    max: f64,
    samples: u64,
}

impl Stats {
    fn json(&self) -> serde_json::Value {
        serde_json::json!({ "p50": self.p50, "p99": self.p99, "p999": self.p999, "max": self.max, "samples": self.samples })
    }
}

/// Percentiles of `(bin upper edge us, count)` bins, ascending; `max` is exact when known.
fn stats(bins: &[(f64, u64)], max: f64) -> Stats {
    let total: u64 = bins.iter().map(|b| b.1).sum();
    let pct = |p: f64| {
        let target = ((total as f64) * p).ceil().max(1.0) as u64;
        let mut seen = 0;
        for &(edge, n) in bins {
            seen += n;
            if seen >= target {
                return edge.min(max);
            }
        }
        max
    };
    Stats { p50: pct(0.5), p99: pct(0.99), p999: pct(0.999), max, samples: total }
}

/// cyclictest's `-h` output: `(us + 1, count)` bins (a bin counts latencies of `us` up to
/// `us + 1`), the overflows (at the maximum), and the maximum.
fn parse_cyclictest(text: &str) -> Result<(Vec<(f64, u64)>, f64), String> {
    let mut bins = Vec::new();
    let (mut overflows, mut max) = (0u64, None::<f64>);
    for line in text.lines() {
        if let Some(rest) = line.strip_prefix("# Histogram Overflows:") {
            overflows = rest.split_whitespace().filter_map(|w| w.parse::<u64>().ok()).sum();
        } else if let Some(rest) = line.strip_prefix("# Max Latencies:") {
            max = rest.split_whitespace().filter_map(|w| w.parse::<f64>().ok()).reduce(f64::max);
        } else if !line.starts_with('#') {
            let mut f = line.split_whitespace();
            if let (Some(Ok(us)), Some(Ok(n))) = (f.next().map(str::parse::<u64>), f.next().map(str::parse::<u64>))
                && n > 0
            {
                bins.push(((us + 1) as f64, n));
            }
        }
    }
    let max = max.ok_or("cyclictest printed no '# Max Latencies' line (is it rt-tests' cyclictest?)")?;
    if overflows > 0 {
        bins.push((max, overflows));
    }
    if bins.is_empty() {
        return Err("cyclictest recorded no samples".into());
    }
    Ok((bins, max))
}

/// Plot bins `(lower, upper, samples)` from `(upper edge us, samples)` bins: merged to whole
/// microseconds as cyclictest's are (so that counts per bin compare where the finer bins are),
/// each at least 1 us wide; the overflow (beyond the histogram's range, counted at the maximum)
/// as a 1 us spike at the maximum.
/// `one_percent_above_us`: above it the bins are 1 % wide (the stack's histogram), else 1 us.
fn plot_bins(bins: &[(f64, u64)], range_us: f64, one_percent_above_us: Option<f64>) -> Vec<(f64, f64, u64)> {
    let mut out: Vec<(f64, f64, u64)> = Vec::with_capacity(bins.len());
    let mut prev_upper = 0.0_f64;
    for &(edge, n) in bins {
        let e = edge.ceil();
        match out.last_mut() {
            Some(last) if last.1 == e => last.2 += n,
            _ => {
                let width = match one_percent_above_us {
                    Some(above) if edge > above && edge <= range_us => (e * (1.0 - 1.0 / 1.01)).max(1.0),
                    _ => 1.0,
                };
                out.push(((e - width).max(prev_upper).min(e - 1.0).max(0.0), e, n));
            }
        }
        prev_upper = e;
    }
    out
}

fn installed(tool: &str) -> bool {
    std::env::var_os("PATH").is_some_and(|p| std::env::split_paths(&p).any(|d| d.join(tool).is_file()))
}

/// A child killed (with its workers) when dropped: the load ends whatever way the run does.
struct Load(Option<Child>);

impl Drop for Load {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            // SAFETY: signals the process group stress-ng leads (its workers are in it).
            unsafe { libc::kill(-(c.id() as libc::pid_t), libc::SIGTERM) };
            let _ = c.wait();
        }
    }
}

pub fn run(a: JitterArgs) -> Result<(), String> {
    let config = crate::run_dir::config_path(a.config)?;
    let cfg = Config::load(&config).map_err(|e| e.to_string())?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let core = match a.core {
        Some(c) => c,
        None => usize::try_from(cfg.control.process.core)
            .map_err(|_| "control.process.core is -1 (not pinned): give --core N, the core to measure".to_string())?,
    };
    if core >= cores {
        return Err(format!("--core {core}: this machine has cores 0..={}", cores - 1));
    }
    if cores < 2 {
        return Err("the simulator needs a core apart from the measured one: this machine has one".into());
    }
    let other = if core == 0 { 1 } else { 0 };
    let priority = if cfg.control.process.priority > 0 { cfg.control.process.priority } else { 80 };
    if !installed("cyclictest") {
        return Err("cyclictest is not installed: bash tools/setup.sh installs it (Debian's rt-tests)".into());
    }
    if a.load && !installed("stress-ng") {
        return Err("--load needs stress-ng: bash tools/setup.sh installs it".into());
    }
    let stamp = format!("jitter-{}", crate::run_cmd::run_stamp());
    let out = crate::run_dir::create(Path::new("runs"), &stamp, a.out.as_deref(), a.force)?;
    let loop_dir = out.join("loop");
    std::fs::create_dir_all(&loop_dir).map_err(|e| format!("{}: {e}", loop_dir.display()))?;
    let run_config = out.join("avatar.toml");
    crate::study_cmd::write_config(&config, None, false, &run_config, |t| {
        crate::study_cmd::set(t, &["sim", "process", "core"], toml::Value::Integer(other as i64));
        crate::study_cmd::set(t, &["control", "process", "core"], toml::Value::Integer(core as i64));
        crate::study_cmd::set(t, &["control", "process", "priority"], toml::Value::Integer(priority as i64));
        // Both arms simulated over shared memory: the loop measured is the stack's own path.
        if let Some(arms) = t.get_mut("arms").and_then(|a| a.as_table_mut()) {
            for arm in ["drawing", "camera"] {
                crate::study_cmd::set(arms, &[arm, "robot"], toml::Value::String("sim".into()));
            }
        }
    })?;
    shutdown::install();
    let secs = a.seconds;
    println!(
        "avatar jitter: core {core}, SCHED_FIFO {priority}, {secs} s each{}; results in {}",
        if a.load { ", under stress-ng load" } else { "" },
        out.display()
    );
    let _load = if a.load {
        let child = Command::new("stress-ng")
            .args(["--cpu", "0", "--vm", "1", "--vm-bytes", "256M", "--io", "1", "--quiet"])
            .args(["--timeout", &format!("{}s", (2.0 * secs + 30.0).ceil())])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            // Its workers' complaints about being stopped are not the measurement's.
            .stderr(Stdio::null())
            .process_group(0)
            .spawn()
            .map_err(|e| format!("starting stress-ng: {e}"))?;
        std::thread::sleep(Duration::from_millis(500));
        Load(Some(child))
    } else {
        Load(None)
    };

    // 1. cyclictest.
    println!("avatar jitter: 1/2 cyclictest on core {core}");
    let ct = Command::new("cyclictest")
        .args(["-m", "-p", &priority.to_string(), "-i", "1000", "-a", &core.to_string(), "-t", "1"])
        .args(["-D", &format!("{}", secs.ceil() as u64), "-q", "-h", "10000"])
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("starting cyclictest: {e}"))?;
    let ct_text = String::from_utf8_lossy(&ct.stdout).into_owned();
    std::fs::write(out.join("cyclictest.txt"), &ct_text).map_err(|e| format!("writing cyclictest.txt: {e}"))?;
    if shutdown::requested() {
        return Err(format!("interrupted during cyclictest; its output is in {}", out.display()));
    }
    if !ct.status.success() {
        return Err(format!(
            "cyclictest {}: {}",
            describe(&ct.status),
            String::from_utf8_lossy(&ct.stderr).lines().last().unwrap_or("(no message)")
        ));
    }
    let (ct_bins, ct_max) = parse_cyclictest(&ct_text)?;
    let ct_stats = stats(&ct_bins, ct_max);

    // 2. the stack's loop.
    println!("avatar jitter: 2/2 the stack's 1 kHz loop: rt-control on core {core}, the simulator on core {other}");
    let run_id = crate::run_dir::run_id(&stamp);
    clean_dead_nodes("before the run");
    let mut stack = Stack::new(&run_id);
    let common = |extra: &[&str]| -> Vec<String> {
        let mut v: Vec<String> = ["--config", &run_config.display().to_string(), "--mode", "realtime"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        v.extend(["--out".to_string(), loop_dir.display().to_string()]);
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let sim_args = common(&["--duration-s", &format!("{secs}")]);
    stack.spawn("sim", &sibling("sim"), &sim_args, false, Duration::from_secs(10)).map_err(|e| e.to_string())?;
    stack
        .spawn("rt-control", &sibling("rt-control"), &common(&[]), false, Duration::from_secs(10))
        .map_err(|e| e.to_string())?;
    let result = loop {
        if shutdown::requested() {
            stack.stop_all(Duration::from_millis(800));
            break Err(format!("interrupted; what was measured is in {}", out.display()));
        }
        if let Some((name, status)) = stack.poll() {
            stack.stop_all(Duration::from_millis(800));
            if name == "sim" && status.success() {
                break Ok(());
            }
            break Err(format!("{name} {} (its log lines are above)", describe(&status)));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    clean_dead_nodes("after the run");
    result?;
    let rt = RtControlSummary::read(&loop_dir).map_err(|e| e.to_string())?;
    let sim = SimSummary::read(&loop_dir).map_err(|e| e.to_string())?;
    if rt.wakeup_histogram_us.is_empty() {
        return Err(format!("rt-control recorded no wake-ups ({} ticks): see {}", rt.ticks, loop_dir.display()));
    }
    let loop_stats = stats(&rt.wakeup_histogram_us, rt.wakeup_latency_us.max);
    let lost: u64 = sim.arms.iter().map(|a| a.lost_commands).sum();

    let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { f64::NAN };
    let ratios = [
        ratio(loop_stats.p50, ct_stats.p50),
        ratio(loop_stats.p99, ct_stats.p99),
        ratio(loop_stats.p999, ct_stats.p999),
        ratio(loop_stats.max, ct_stats.max),
    ];
    println!("                         p50 us    p99 us  p99.9 us    max us    samples");
    for (name, s) in [("cyclictest", ct_stats), ("rt-control loop", loop_stats)] {
        println!("  {name:<20} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>10}", s.p50, s.p99, s.p999, s.max, s.samples);
    }
    println!(
        "  {:<20} {:>9.2} {:>9.2} {:>9.2} {:>9.2}",
        "ratio loop/cyclic", ratios[0], ratios[1], ratios[2], ratios[3]
    );
    println!(
        "  the loop's cycle compute p50 {:.1} us, p99 {:.1} us; {} commands lost of {} ticks",
        rt.cycle_compute_us.p50, rt.cycle_compute_us.p99, lost, sim.ticks
    );
    let machine = crate::study_cmd::machine();
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default().trim().to_string();
    let report = serde_json::json!({
        "machine": machine,
        "kernel": kernel,
        "preempt_rt": std::fs::read_to_string("/sys/kernel/realtime").is_ok_and(|s| s.trim() == "1"),
        "core": core,
        "priority": priority,
        "seconds": secs,
        "load": a.load,
        "cyclictest_us": ct_stats.json(),
        "loop_us": loop_stats.json(),
        "ratio_loop_to_cyclictest": { "p50": ratios[0], "p99": ratios[1], "p999": ratios[2], "max": ratios[3] },
        "loop_cycle_compute_us": rt.cycle_compute_us,
        "commands_lost": lost,
        "ticks": sim.ticks,
    });
    let text = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())? + "\n";
    std::fs::write(out.join("jitter.json"), text).map_err(|e| format!("writing jitter.json: {e}"))?;
    let fig = study::figures::LatencyHistogram {
        title: "Wake-up latency, 1 kHz".into(),
        subtitle: format!(
            "{machine}; kernel {kernel}; core {core}, SCHED_FIFO {priority}; {secs} s each{}",
            if a.load { ", stress-ng load" } else { ", idle" }
        ),
        series: vec![
            study::figures::LatencySeries {
                label: format!(
                    "cyclictest: p50 {:.0}, p99 {:.0}, p99.9 {:.0}, max {:.0} \u{b5}s",
                    ct_stats.p50, ct_stats.p99, ct_stats.p999, ct_stats.max
                ),
                bins: plot_bins(&ct_bins, 10_000.0, None),
                colour: "#0072b2",
            },
            study::figures::LatencySeries {
                label: format!(
                    "rt-control loop: p50 {:.0}, p99 {:.0}, p99.9 {:.0}, max {:.0} \u{b5}s",
                    loop_stats.p50, loop_stats.p99, loop_stats.p999, loop_stats.max
                ),
                bins: plot_bins(&rt.wakeup_histogram_us, 10_000.0, Some(100.0)),
                colour: "#d55e00",
            },
        ],
    };
    let svg = study::figures::latency_histogram_svg(&fig);
    std::fs::write(out.join("latency.svg"), &svg).map_err(|e| format!("writing latency.svg: {e}"))?;
    let png = study::figures::svg_to_png(&svg, 2.0).map_err(|e| e.to_string())?;
    std::fs::write(out.join("latency.png"), png).map_err(|e| format!("writing latency.png: {e}"))?;
    println!("avatar jitter: {} (jitter.json, latency.svg, latency.png)", out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cyclictest_histograms_read_with_overflows_and_max() {
        let text = "# /dev/cpu_dma_latency set to 0us\n000000 000000\n000001 000090\n000002 000009\n\
                    000003 000000\n# Total: 000000100\n# Min Latencies: 00001\n# Avg Latencies: 00001\n\
                    # Max Latencies: 12000\n# Histogram Overflows: 00001\n";
        let (bins, max) = parse_cyclictest(text).unwrap();
        assert_eq!(bins, vec![(2.0, 90), (3.0, 9), (12000.0, 1)]);
        let s = stats(&bins, max);
        assert_eq!((s.p50, s.p99, s.max, s.samples), (2.0, 3.0, 12000.0, 100));
        assert_eq!(s.p999, 12000.0);
        assert_eq!(
            plot_bins(&[(0.1, 1), (0.9, 2), (1.0, 1), (1.5, 4), (50.0, 1), (15000.0, 2)], 10_000.0, Some(100.0)),
            vec![(0.0, 1.0, 4), (1.0, 2.0, 4), (49.0, 50.0, 1), (14999.0, 15000.0, 2)]
        );
        assert!(parse_cyclictest("000001 000001\n").is_err(), "no max line: not cyclictest's output");
    }
}
