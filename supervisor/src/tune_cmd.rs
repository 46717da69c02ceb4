//! `avatar tune`: reads the machine and the config's core plan and says what to change for a 1 kHz
//! loop, check by check, as libfranka's real-time setup guide ("Setting up the real-time kernel",
//! docs/installation_linux.rst) and the PREEMPT_RT documentation (kernel.org, "Real-time
//! preemption: HOWTO"; the Linux Foundation's RT wiki on isolation and IRQ affinity) ask. Nothing
//! is changed: every finding names the file it read and the setting to make.
//!
//! Exit status: 0 when nothing the user required is missing; 1 when `--require-rt` was given and
//! the kernel is not PREEMPT_RT, or a real-time core of the plan does not exist.

use std::collections::BTreeSet;
use std::fs;
use std::net::{IpAddr, Ipv4Addr};
use std::path::Path;

use avatar_core::config::{Config, ProcessConfig, RobotBackend};

/// `avatar tune`.
#[derive(Debug, clap::Args)]
pub struct TuneArgs {
    /// The configuration whose core plan is checked (default: config/avatar.toml).
    #[arg(long, value_name = "FILE")]
    config: Option<String>,
    /// Exit 1 unless the kernel is PREEMPT_RT and every real-time core of the plan exists.
    #[arg(long)]
    require_rt: bool,
}

/// How a finding weighs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Level {
    Ok,
    Note,
    Change,
    Missing,
}

impl Level {
    fn tag(self) -> &'static str {
        match self {
            Self::Ok => "ok     ",
            Self::Note => "note   ",
            Self::Change => "change ",
            Self::Missing => "MISSING",
        }
    }
}

/// One check's result: what was found, and what to do about it.
struct Finding {
    level: Level,
    what: String,
    fix: Option<String>,
}

#[derive(Default)]
struct Report {
    findings: Vec<Finding>,
}

impl Report {
    fn add(&mut self, level: Level, what: impl Into<String>, fix: Option<String>) {
        self.findings.push(Finding { level, what: what.into(), fix });
    }
    fn ok(&mut self, what: impl Into<String>) {
        self.add(Level::Ok, what, None);
    }
    fn note(&mut self, what: impl Into<String>) {
        self.add(Level::Note, what, None);
    }
    fn change(&mut self, what: impl Into<String>, fix: impl Into<String>) {
        self.add(Level::Change, what, Some(fix.into()));
    }
}

/// A process of the plan that runs SCHED_FIFO in realtime mode, by name.
struct RtProcess {
    name: &'static str,
    core: usize,
    priority: i32,
}

fn read(path: impl AsRef<Path>) -> Option<String> {
    fs::read_to_string(path).ok().map(|s| s.trim().to_string())
}

/// A kernel CPU list ("0-3,5", "domain,managed_irq,2-3" for isolcpus' flags) as core numbers.
pub fn parse_cpu_list(s: &str) -> BTreeSet<usize> {
    let mut out = BTreeSet::new();
    for part in s.split(',') {
        let part = part.trim();
        if let Some((a, b)) = part.split_once('-') {
            if let (Ok(a), Ok(b)) = (a.parse::<usize>(), b.parse::<usize>()) {
                out.extend(a..=b);
            }
        } else if let Ok(c) = part.parse::<usize>() {
            out.insert(c);
        }
    }
    out
}

/// The value of `key=` on the kernel command line, if given.
fn cmdline_value<'a>(cmdline: &'a str, key: &str) -> Option<&'a str> {
    cmdline.split_whitespace().find_map(|w| w.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
}

fn list(cores: &BTreeSet<usize>) -> String {
    cores.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(",")
}

/// Prints the findings; `Ok(false)` when a requirement of `--require-rt` is missing.
pub fn run(a: TuneArgs) -> Result<bool, String> {
    let config = crate::run_dir::config_path(a.config)?;
    let cfg = Config::load(&config).map_err(|e| e.to_string())?;
    let online = read("/sys/devices/system/cpu/online").map(|s| parse_cpu_list(&s)).unwrap_or_default();
    let mut r = Report::default();
    let mut required_missing: Vec<String> = Vec::new();

    // The plan: which processes run SCHED_FIFO, where.
    let plan: [(&'static str, &ProcessConfig); 6] = [
        ("sim", &cfg.sim.process),
        ("rt-control", &cfg.control.process),
        ("tablet-io", &cfg.tablet.process),
        ("planner", &cfg.planner.process),
        ("camera", &cfg.camera.process),
        ("console", &cfg.console.process),
    ];
    let mut rt: Vec<RtProcess> = Vec::new();
    for (name, p) in plan {
        match usize::try_from(p.core) {
            Ok(core) if !online.is_empty() && !online.contains(&core) => {
                let what = format!(
                    "{name} is pinned to core {core}, which this machine does not have (online: {})",
                    list(&online)
                );
                r.add(
                    Level::Missing,
                    what.clone(),
                    Some(format!(
                        "set {}.process.core in {} to one of {}",
                        section(name),
                        config.display(),
                        list(&online)
                    )),
                );
                if p.priority > 0 {
                    required_missing.push(what);
                }
            }
            Ok(core) if p.priority > 0 => rt.push(RtProcess { name, core, priority: p.priority }),
            Ok(_) => {}
            Err(_) if p.priority > 0 => r.change(
                format!("{name} runs SCHED_FIFO {} but is not pinned (core = -1)", p.priority),
                format!("give {}.process.core a core of its own", section(name)),
            ),
            Err(_) => {}
        }
    }
    let rt_cores: BTreeSet<usize> = rt.iter().map(|p| p.core).collect();
    println!("avatar tune: {} ({} cores online: {})", config.display(), online.len(), list(&online));
    for p in &rt {
        println!("  real-time: {} on core {} at SCHED_FIFO {}", p.name, p.core, p.priority);
    }
    let sim_used = cfg.arms.drawing.robot == RobotBackend::Sim || cfg.arms.camera.robot == RobotBackend::Sim;
    for (i, a) in rt.iter().enumerate() {
        for b in &rt[i + 1..] {
            if a.core == b.core {
                r.change(
                    format!("{} and {} share core {} at SCHED_FIFO", a.name, b.name, a.core),
                    "give each real-time process a core of its own".to_string(),
                );
            }
        }
    }
    for (name, p) in plan {
        if p.priority == 0
            && let Ok(core) = usize::try_from(p.core)
            && let Some(owner) = rt.iter().find(|q| q.core == core && (sim_used || q.name != "sim"))
        {
            let line =
                format!("{name} (SCHED_OTHER) shares core {core} with {} (SCHED_FIFO {})", owner.name, owner.priority);
            if owner.name == "rt-control" {
                r.change(line, format!("move {}.process.core off the torque loop's core", section(name)));
            } else {
                r.note(format!("{line}: it only runs when {} sleeps", owner.name));
            }
        }
    }

    // The kernel.
    let realtime = read("/sys/kernel/realtime").as_deref() == Some("1");
    let version = read("/proc/sys/kernel/version").unwrap_or_default();
    let release = read("/proc/sys/kernel/osrelease").unwrap_or_default();
    if realtime {
        r.ok(format!("PREEMPT_RT kernel ({release}, {version}; /sys/kernel/realtime = 1)"));
    } else {
        let what = format!(
            "kernel {release} is not PREEMPT_RT (uname -v: {version}; /sys/kernel/realtime {})",
            if Path::new("/sys/kernel/realtime").exists() { "is 0" } else { "is absent" }
        );
        r.add(
            Level::Missing,
            what.clone(),
            Some("install a PREEMPT_RT kernel (Debian 12: apt install linux-image-rt-amd64) and boot it; libfranka refuses a non-RT kernel unless realtime_config = Ignore".into()),
        );
        if a.require_rt {
            required_missing.push(what);
        }
    }
    if let Some(hv) = hypervisor() {
        r.add(
            Level::Note,
            format!("this is a virtual machine ({hv}): the host schedules its virtual CPUs, so wake-ups see millisecond spikes that no setting here removes; judge jitter only against cyclictest in the same run (avatar jitter)"),
            None,
        );
    }

    // Isolation on the kernel command line.
    let cmdline = read("/proc/cmdline").unwrap_or_default();
    for (key, why) in [
        ("isolcpus", "keeps the scheduler's other tasks off the real-time cores"),
        ("nohz_full", "stops the scheduler tick on a core that runs one task"),
        ("rcu_nocbs", "moves RCU callbacks off the real-time cores"),
    ] {
        let have = cmdline_value(&cmdline, key).map(parse_cpu_list).unwrap_or_default();
        let lacking: BTreeSet<usize> = rt_cores.difference(&have).copied().collect();
        if rt_cores.is_empty() {
            continue;
        }
        if lacking.is_empty() {
            r.ok(format!("{key}={} covers the real-time cores", list(&have)));
        } else {
            let mut want: BTreeSet<usize> = have.union(&rt_cores).copied().collect();
            // The kernel and everything else need a core: with every core real-time (the
            // simulator beside the torque loop on a small machine), isolate the loop's only.
            if !online.is_empty() && online.is_subset(&want) {
                want = rt.iter().filter(|p| p.name == "rt-control").map(|p| p.core).collect();
                if want.is_empty() || online.is_subset(&want) {
                    r.note(format!("{key}: every core of this machine runs a real-time process; none can be isolated and leave one for the kernel"));
                    continue;
                }
            }
            let kept: BTreeSet<usize> = lacking.difference(&want).copied().collect();
            let kept = if kept.is_empty() {
                String::new()
            } else {
                format!("; core(s) {} stay for the kernel, as every core runs a real-time process", list(&kept))
            };
            r.change(
                format!("{key} does not cover core(s) {} ({why}{kept})", list(&lacking)),
                format!("add {key}={} to the kernel command line (GRUB_CMDLINE_LINUX in /etc/default/grub, then update-grub)", list(&want)),
            );
        }
    }
    let isolated = read("/sys/devices/system/cpu/isolated").map(|s| parse_cpu_list(&s)).unwrap_or_default();
    for (name, p) in plan {
        if p.priority == 0
            && let Ok(core) = usize::try_from(p.core)
            && isolated.contains(&core)
        {
            r.change(
                format!("{name} (SCHED_OTHER) is pinned to isolated core {core}"),
                format!("pin {}.process.core to a housekeeping core", section(name)),
            );
        }
    }

    // SMT siblings of the real-time cores.
    for &c in &rt_cores {
        let sib = read(format!("/sys/devices/system/cpu/cpu{c}/topology/thread_siblings_list"))
            .map(|s| parse_cpu_list(&s))
            .unwrap_or_default();
        let others: BTreeSet<usize> = sib.iter().copied().filter(|&s| s != c).collect();
        if others.is_empty() {
            r.ok(format!("core {c} has no SMT sibling"));
        } else {
            r.change(
                format!("core {c} shares its execution units with SMT sibling(s) {}", list(&others)),
                format!(
                    "keep {} idle (isolate it too) or turn SMT off (nosmt on the kernel command line, or the BIOS)",
                    list(&others)
                ),
            );
        }
    }

    // CPU frequency governor and idle states.
    for &c in &rt_cores {
        match read(format!("/sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor")) {
            Some(g) if g == "performance" => r.ok(format!("core {c}: cpufreq governor performance")),
            Some(g) => r.change(
                format!("core {c}: cpufreq governor is {g}: the clock drops between cycles and the next one starts slow"),
                format!("echo performance > /sys/devices/system/cpu/cpu{c}/cpufreq/scaling_governor (cpupower frequency-set -g performance)"),
            ),
            None => r.note(format!("core {c}: no cpufreq (fixed frequency, or the hypervisor's)")),
        }
    }
    if Path::new("/dev/cpu_dma_latency").exists() {
        r.ok("/dev/cpu_dma_latency exists: the real-time processes hold it open at 0 (no deep idle states) while they run");
    } else {
        r.change(
            "/dev/cpu_dma_latency is absent: deep idle states add wake-up latency",
            "boot with processor.max_cstate=1 intel_idle.max_cstate=0, or enable PM QoS",
        );
    }

    // Real-time throttling.
    match read("/proc/sys/kernel/sched_rt_runtime_us").and_then(|s| s.parse::<i64>().ok()) {
        Some(-1) => r.ok("sched_rt_runtime_us = -1: SCHED_FIFO threads are not throttled (a thread that spins can now hang its core)"),
        Some(us) => r.note(format!(
            "sched_rt_runtime_us = {us}: SCHED_FIFO threads may use {:.0} % of each second; the stack's loops sleep between cycles, so this only stops a runaway thread",
            us as f64 / 1e4
        )),
        None => r.note("sched_rt_runtime_us unreadable"),
    }

    // Resource limits: memory locking and FIFO priority, for a user who is not root.
    let root = unsafe { libc::geteuid() } == 0;
    let memlock = rlimit(libc::RLIMIT_MEMLOCK);
    let rtprio = rlimit(libc::RLIMIT_RTPRIO);
    let max_prio = rt.iter().map(|p| p.priority).max().unwrap_or(0);
    if root {
        r.ok("running as root: mlockall and SCHED_FIFO are allowed whatever the limits");
    }
    match memlock {
        Some(u64::MAX) => r.ok("memlock limit unlimited"),
        Some(b) if root => r.note(format!("memlock limit {} KiB (root is not bound by it)", b / 1024)),
        Some(b) => r.change(
            format!("memlock limit {} KiB: mlockall of the real-time processes fails", b / 1024),
            "add '@realtime - memlock unlimited' to /etc/security/limits.conf and your user to the realtime group (libfranka's guide)",
        ),
        None => r.note("memlock limit unreadable"),
    }
    match rtprio {
        Some(_) if root => {}
        Some(p) if p == u64::MAX || p >= max_prio as u64 => {
            r.ok(format!("rtprio limit {p} allows SCHED_FIFO {max_prio}"))
        }
        Some(p) => r.change(
            format!("rtprio limit {p} is below the plan's SCHED_FIFO {max_prio}"),
            "add '@realtime - rtprio 99' to /etc/security/limits.conf (libfranka's guide)",
        ),
        None => {}
    }

    // The robots' network interfaces.
    for (arm, a) in [("drawing", &cfg.arms.drawing), ("camera", &cfg.arms.camera)] {
        if a.robot != RobotBackend::Fci {
            continue;
        }
        nic_checks(&mut r, arm, a.address.ip(), &rt_cores);
    }
    if cfg.arms.drawing.robot == RobotBackend::Sim && cfg.arms.camera.robot == RobotBackend::Sim {
        r.note("both arms are simulated (arms.*.robot = \"sim\"): no robot network interface to check");
    }

    for f in &r.findings {
        println!("{} {}", f.level.tag(), f.what);
        if let Some(fix) = &f.fix {
            println!("        -> {fix}");
        }
    }
    let changes = r.findings.iter().filter(|f| f.level >= Level::Change).count();
    println!("avatar tune: {} check(s), {} to change", r.findings.len(), changes);
    if !required_missing.is_empty() {
        eprintln!("avatar tune: required for real-time use and missing: {}", required_missing.join("; "));
        return Ok(false);
    }
    Ok(true)
}

fn section(process: &str) -> &'static str {
    match process {
        "sim" => "sim",
        "rt-control" => "control",
        "tablet-io" => "tablet",
        "planner" => "planner",
        "camera" => "camera",
        _ => "console",
    }
}

/// The hypervisor this runs under, if any: the CPU's hypervisor flag, then the hypervisor's own
/// name (CPUID leaf 0x40000000, "KVMKVMKVM" for KVM) or the firmware's.
fn hypervisor() -> Option<String> {
    let cpuinfo = fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let flagged = cpuinfo.lines().any(|l| l.starts_with("flags") && l.split_whitespace().any(|w| w == "hypervisor"));
    if !flagged {
        return None;
    }
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: CPUID exists on every x86-64 CPU; with the hypervisor flag set, leaf 0x40000000
        // holds the hypervisor's vendor signature.
        #[allow(unused_unsafe)]
        let r = unsafe { core::arch::x86_64::__cpuid(0x4000_0000) };
        let sig: Vec<u8> = [r.ebx, r.ecx, r.edx].iter().flat_map(|w| w.to_le_bytes()).collect();
        let sig = String::from_utf8_lossy(&sig).trim_matches(char::from(0)).to_string();
        let name = match sig.as_str() {
            "KVMKVMKVM" => "KVM".to_string(),
            "Microsoft Hv" => "Hyper-V".to_string(),
            "VMwareVMware" => "VMware".to_string(),
            "XenVMMXenVMM" => "Xen".to_string(),
            "TCGTCGTCGTCG" => "QEMU (TCG)".to_string(),
            s if !s.is_empty() && s.chars().all(|c| c.is_ascii_graphic() || c == ' ') => s.to_string(),
            _ => String::new(),
        };
        if !name.is_empty() {
            return Some(name);
        }
    }
    let vendor = read("/sys/class/dmi/id/sys_vendor").unwrap_or_default();
    let product = read("/sys/class/dmi/id/product_name").unwrap_or_default();
    let names = format!("{vendor} {product}").trim().to_string();
    Some(if names.is_empty() { "hypervisor flag set".into() } else { names })
}

fn rlimit(resource: libc::__rlimit_resource_t) -> Option<u64> {
    let mut l = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit writes only into `l`.
    (unsafe { libc::getrlimit(resource, &mut l) } == 0).then_some(l.rlim_cur)
}

/// The interface the kernel routes `ip` through (IPv4 routing table, longest prefix).
fn route_interface(ip: IpAddr) -> Option<String> {
    let IpAddr::V4(v4) = ip else { return None };
    if v4.is_loopback() {
        return Some("lo".into());
    }
    let table = fs::read_to_string("/proc/net/route").ok()?;
    let target = u32::from(v4);
    let mut best: Option<(u32, String)> = None;
    for line in table.lines().skip(1) {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() < 8 {
            continue;
        }
        // Destination and mask are little-endian hex of the network-order address.
        let (Ok(dest), Ok(mask)) = (u32::from_str_radix(f[1], 16), u32::from_str_radix(f[7], 16)) else { continue };
        let (dest, mask) =
            (u32::from(Ipv4Addr::from(dest.to_le_bytes())), u32::from(Ipv4Addr::from(mask.to_le_bytes())));
        if target & mask == dest && best.as_ref().is_none_or(|(m, _)| mask.count_ones() > m.count_ones()) {
            best = Some((mask, f[0].to_string()));
        }
    }
    best.map(|(_, i)| i)
}

fn nic_checks(r: &mut Report, arm: &str, ip: IpAddr, rt_cores: &BTreeSet<usize>) {
    let Some(iface) = route_interface(ip) else {
        r.change(format!("the {arm} arm's address {ip} has no route"), "connect the robot's network (a direct cable to the Control's LAN port) and give this interface an address in its subnet");
        return;
    };
    if iface == "lo" {
        r.note(format!("the {arm} arm ({ip}) is on loopback: the simulator's FCI endpoint, no interface interrupts"));
        return;
    }
    // Interrupts of the interface: its device's MSI vectors, or the lines /proc/interrupts names it on.
    let mut irqs: Vec<u32> = fs::read_dir(format!("/sys/class/net/{iface}/device/msi_irqs"))
        .map(|d| d.filter_map(|e| e.ok()?.file_name().to_str()?.parse().ok()).collect())
        .unwrap_or_default();
    if irqs.is_empty() {
        let table = fs::read_to_string("/proc/interrupts").unwrap_or_default();
        irqs = table
            .lines()
            .filter(|l| l.split_whitespace().any(|w| w == iface || w.starts_with(&format!("{iface}-"))))
            .filter_map(|l| l.split(':').next()?.trim().parse().ok())
            .collect();
    }
    irqs.sort_unstable();
    if irqs.is_empty() {
        r.note(format!("the {arm} arm's interface {iface}: no interrupts found (virtual interface?)"));
    }
    for irq in irqs {
        let aff = read(format!("/proc/irq/{irq}/smp_affinity_list")).map(|s| parse_cpu_list(&s)).unwrap_or_default();
        if !rt_cores.is_empty() && aff.is_subset(rt_cores) {
            r.ok(format!("{iface} IRQ {irq} is handled on core(s) {}, with the torque loop", list(&aff)));
        } else {
            r.change(
                format!("{iface} IRQ {irq} may run on core(s) {}: a state waits for whichever core takes it", list(&aff)),
                format!(
                    "echo {} > /proc/irq/{irq}/smp_affinity_list (and stop irqbalance); on PREEMPT_RT give its irq/{irq}-{iface} thread a priority above the loop's (chrt -f -p 90 PID)",
                    list(rt_cores)
                ),
            );
        }
    }
    match coalesce_rx_usecs(&iface) {
        Some(0) => r.ok(format!("{iface}: rx interrupt coalescing off (rx-usecs 0)")),
        Some(us) => r.change(
            format!("{iface}: rx interrupts coalesced for {us} us: each state waits that long"),
            format!("ethtool -C {iface} rx-usecs 0 (libfranka's guide: disable interrupt coalescing)"),
        ),
        None => r.note(format!("{iface}: the driver does not report interrupt coalescing")),
    }
}

/// `ethtool -c`'s rx-usecs, by the ETHTOOL_GCOALESCE ioctl (no ethtool binary needed).
fn coalesce_rx_usecs(iface: &str) -> Option<u32> {
    const SIOCETHTOOL: libc::c_ulong = 0x8946;
    const ETHTOOL_GCOALESCE: u32 = 0x0000_000e;
    // struct ethtool_coalesce: cmd then 22 u32 fields; rx_coalesce_usecs is the first of them.
    let mut coalesce = [0u32; 23];
    coalesce[0] = ETHTOOL_GCOALESCE;
    let mut ifr: libc::ifreq = unsafe { core::mem::zeroed() };
    let name = iface.as_bytes();
    if name.len() >= ifr.ifr_name.len() {
        return None;
    }
    for (d, s) in ifr.ifr_name.iter_mut().zip(name) {
        *d = *s as libc::c_char;
    }
    ifr.ifr_ifru.ifru_data = coalesce.as_mut_ptr().cast();
    // SAFETY: a datagram socket for the ioctl; the ioctl writes into `coalesce`, which outlives it.
    unsafe {
        let fd = libc::socket(libc::AF_INET, libc::SOCK_DGRAM, 0);
        if fd < 0 {
            return None;
        }
        let rc = libc::ioctl(fd, SIOCETHTOOL, &mut ifr);
        libc::close(fd);
        (rc == 0).then_some(coalesce[1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cpu_lists_read_as_the_kernel_writes_them() {
        assert_eq!(parse_cpu_list("0-3,5"), [0, 1, 2, 3, 5].into());
        assert_eq!(parse_cpu_list("domain,managed_irq,2-3"), [2, 3].into());
        assert_eq!(parse_cpu_list(""), BTreeSet::new());
        assert_eq!(cmdline_value("ro quiet isolcpus=1-3 nohz_full=2", "isolcpus"), Some("1-3"));
        assert_eq!(cmdline_value("ro quiet", "nohz_full"), None);
    }

    #[test]
    fn loopback_routes_through_lo() {
        assert_eq!(route_interface("127.0.0.2".parse().unwrap()).as_deref(), Some("lo"));
    }
}
