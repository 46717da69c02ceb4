//! Book-keeping of the command stream (libfranka's `control_command_success_rate` and the
//! "communication constraints violation" after too many lost commands in a row).

/// Counts commands that arrived in time and those that did not.
#[derive(Debug, Clone)]
pub struct CommandContract {
    window: [bool; 100],
    next: usize,
    filled: usize,
    ok_in_window: u32,
    /// Lost since the session started.
    pub lost_total: u64,
    /// Received in time since the session started.
    pub on_time_total: u64,
    /// Lost in a row, up to now.
    pub consecutive: u32,
}

impl Default for CommandContract {
    fn default() -> Self {
        Self {
            window: [false; 100],
            next: 0,
            filled: 0,
            ok_in_window: 0,
            lost_total: 0,
            on_time_total: 0,
            consecutive: 0,
        }
    }
}

impl CommandContract {
    /// Records one tick: `true` if its command arrived in time.
    pub fn record(&mut self, on_time: bool) {
        if self.filled == self.window.len() {
            if self.window[self.next] {
                self.ok_in_window -= 1;
            }
        } else {
            self.filled += 1;
        }
        self.window[self.next] = on_time;
        self.ok_in_window += on_time as u32;
        self.next = (self.next + 1) % self.window.len();
        if on_time {
            self.on_time_total += 1;
            self.consecutive = 0;
        } else {
            self.lost_total += 1;
            self.consecutive += 1;
        }
    }

    /// Share of the last 100 commands received in time (1 before any).
    pub fn success_rate(&self) -> f64 {
        if self.filled == 0 { 1.0 } else { self.ok_in_window as f64 / self.filled as f64 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_of_one_hundred() {
        let mut c = CommandContract::default();
        assert_eq!(c.success_rate(), 1.0);
        for i in 0..150 {
            c.record(i % 10 != 0);
        }
        assert_eq!(c.lost_total, 15);
        assert!((c.success_rate() - 0.9).abs() < 1e-12);
        for _ in 0..3 {
            c.record(false);
        }
        assert_eq!(c.consecutive, 3);
        c.record(true);
        assert_eq!(c.consecutive, 0);
    }
}
