//! A one-slot mailbox between two real-time threads: the writer overwrites, the reader takes the
//! newest copy. A sequence lock: neither side ever blocks or allocates, a reader that overlaps a
//! write retries (writes are a few hundred bytes, so a retry is rare and short), and a writer is
//! never held up by a slow reader. Hand-written because it sits between the two arms' 1 kHz
//! threads, where a lock could make one arm's cycle wait on the other's.

use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicU64, Ordering, fence};

/// The slot: `T` is plain data (`Copy`), written whole by one thread at a time.
pub struct Mailbox<T: Copy> {
    /// Even: the value is stable; odd: a write is under way. 0: never written.
    seq: AtomicU64,
    value: UnsafeCell<T>,
}

// SAFETY: every access to `value` is ordered by `seq` (see `post` and `take_newer`); `T: Copy`
// holds no references or drop glue, and `post` has one writer at a time (its `&self` callers
// must keep to that: here, each mailbox has one writing thread).
unsafe impl<T: Copy + Send> Sync for Mailbox<T> {}

impl<T: Copy> Mailbox<T> {
    /// An empty mailbox; `initial` is returned by nothing until the first `post`.
    pub fn new(initial: T) -> Self {
        Self { seq: AtomicU64::new(0), value: UnsafeCell::new(initial) }
    }

    /// Replaces the value. One writing thread per mailbox.
    pub fn post(&self, v: T) {
        let s = self.seq.load(Ordering::Relaxed);
        self.seq.store(s + 1, Ordering::Relaxed);
        fence(Ordering::Release);
        // SAFETY: the single writer; readers that overlap see an odd or changed `seq` and retry.
        unsafe { std::ptr::write_volatile(self.value.get(), v) };
        self.seq.store(s + 2, Ordering::Release);
    }

    /// The value if one was posted after the version `seen` (0 for any); returns it with its
    /// version. Never blocks: a read torn by a concurrent write is retried.
    pub fn take_newer(&self, seen: u64) -> Option<(T, u64)> {
        loop {
            let s1 = self.seq.load(Ordering::Acquire);
            if s1 == 0 || s1 == seen {
                return None;
            }
            if s1 & 1 == 1 {
                std::hint::spin_loop();
                continue;
            }
            // SAFETY: a copy that may be torn by a concurrent write; it is used only if `seq`
            // shows no write began or ended during it.
            let v = unsafe { std::ptr::read_volatile(self.value.get()) };
            fence(Ordering::Acquire);
            if self.seq.load(Ordering::Relaxed) == s1 {
                return Some((v, s1));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn the_reader_sees_whole_values_only() {
        let m = Arc::new(Mailbox::new([0u64; 64]));
        assert!(m.take_newer(0).is_none(), "nothing posted yet");
        let w = {
            let m = m.clone();
            std::thread::spawn(move || {
                for i in 1..=200_000u64 {
                    m.post([i; 64]);
                }
            })
        };
        let (mut seen, mut last) = (0, 0);
        while last < 200_000 {
            if let Some((v, s)) = m.take_newer(seen) {
                assert!(v.iter().all(|x| *x == v[0]), "a torn value: {:?}", &v[..4]);
                assert!(v[0] >= last, "values go forward");
                (seen, last) = (s, v[0]);
            }
        }
        w.join().unwrap();
        assert!(m.take_newer(seen).is_none(), "nothing newer than the last seen");
    }
}
