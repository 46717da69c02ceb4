//! A dependency-free micro-benchmark harness for `harness = false` bench targets: per-call
//! time as the median over batches, with the spread, on a pinned core. Reported figures are
//! medians, never means, so a hypervisor's scheduling spikes do not move them.

use std::hint::black_box;
use std::time::Instant;

/// One measured operation.
#[derive(Debug, Clone, Copy)]
pub struct Measurement {
    /// Median time per call over the batches, ns.
    pub median_ns: f64,
    /// 10th percentile of the batch times per call, ns.
    pub p10_ns: f64,
    /// 90th percentile of the batch times per call, ns.
    pub p90_ns: f64,
    /// Calls per batch.
    pub calls_per_batch: u64,
    /// Batches.
    pub batches: usize,
}

/// Runs `f` in `batches` batches of enough calls to last about `batch_ms` each (after a warm-up)
/// and returns the per-call statistics.
pub fn measure<R>(batches: usize, batch_ms: f64, mut f: impl FnMut() -> R) -> Measurement {
    // Warm-up and calibration.
    let mut n: u64 = 1;
    loop {
        let t = Instant::now();
        for _ in 0..n {
            black_box(f());
        }
        let el = t.elapsed().as_secs_f64() * 1e3;
        if el > batch_ms / 4.0 {
            n = ((n as f64) * batch_ms / el).ceil() as u64;
            break;
        }
        n *= 2;
    }
    let mut per_call: Vec<f64> = (0..batches)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..n {
                black_box(f());
            }
            t.elapsed().as_nanos() as f64 / n as f64
        })
        .collect();
    per_call.sort_by(f64::total_cmp);
    let at = |p: f64| per_call[((per_call.len() - 1) as f64 * p).round() as usize];
    Measurement { median_ns: at(0.5), p10_ns: at(0.1), p90_ns: at(0.9), calls_per_batch: n, batches }
}

/// Pins the benchmark to `core` if it exists (steadier numbers); silently does nothing otherwise.
pub fn pin(core: usize) {
    if let Some(id) = core_affinity::get_core_ids().unwrap_or_default().into_iter().find(|c| c.id == core) {
        core_affinity::set_for_current(id);
    }
}

/// Prints one result line: `name  median  (p10..p90)  [target]`.
pub fn report(name: &str, m: &Measurement, target_ns: Option<f64>) {
    let verdict = match target_ns {
        Some(t) if m.median_ns <= t => format!("target {:.0} ns: met", t),
        Some(t) => format!("target {:.0} ns: MISSED", t),
        None => String::new(),
    };
    println!(
        "{name:<44} median {:>9.1} ns  (p10 {:>9.1}, p90 {:>9.1}; {} x {} calls)  {verdict}",
        m.median_ns, m.p10_ns, m.p90_ns, m.batches, m.calls_per_batch
    );
}

/// A line naming the machine, for the README's Performance section.
pub fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease").unwrap_or_default();
    format!("{cpu}, {} cores, Linux {}", std::thread::available_parallelism().map_or(0, |n| n.get()), kernel.trim())
}
