//! A fork-join team for many tiny parallel maps in a row: the parallel
//! front's rounds (a handful of picks of about 10 us each, tens of
//! thousands of rounds a second).
//!
//! Why not rayon: between two rounds the caller works alone for 10 to 20
//! us (it commits the round's tets), long enough for rayon's idle workers
//! to go to sleep, and waking one costs about what a round of picks does
//! (benches/RESULTS.md, "Design figures"). The team's workers stay awake
//! (spinning, then yielding) for as long as the team lives, which is one
//! front.
//!
//! Results never depend on the team size: item `i` of a map is `f(i)`,
//! whichever thread ran it.

use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;

/// One map's work as the workers see it: the item function, type-erased.
/// Lives on the caller's stack for the duration of [`Team::map`].
struct Job<'a> {
    f: &'a (dyn Fn(usize) + Sync),
}

/// What the caller and the workers share.
#[derive(Default)]
struct Shared {
    /// The current map and its next item: round number (high 32 bits),
    /// item count (16 bits), next item (low 16 bits). A worker claims an
    /// item by compare-and-swap on the whole word, so a worker that wakes
    /// after its round is over can never claim an item of it.
    claim: AtomicU64,
    /// The current round's [`Job`] (valid while an item is claimed and
    /// not done).
    job: AtomicPtr<()>,
    /// Items of the current round finished.
    done: AtomicUsize,
    /// A worker's item panicked this round.
    panicked: AtomicBool,
    /// The team is being dropped.
    stop: AtomicBool,
}

const ITEM_BITS: u32 = 16;
const MAX_ITEMS: usize = (1 << ITEM_BITS) - 1;

fn unpack(c: u64) -> (u64, usize, usize) {
    (c >> 32, ((c >> ITEM_BITS) & MAX_ITEMS as u64) as usize, (c & MAX_ITEMS as u64) as usize)
}

fn pack(round: u64, n: usize, next: usize) -> u64 {
    (round << 32) | ((n as u64) << ITEM_BITS) | next as u64
}

impl Shared {
    /// Claims and runs items of the current round until none is left.
    /// True when it ran at least one.
    fn work(&self) -> bool {
        let mut ran = false;
        let mut c = self.claim.load(Ordering::Acquire);
        loop {
            let (round, n, next) = unpack(c);
            if next >= n {
                return ran;
            }
            match self.claim.compare_exchange_weak(c, pack(round, n, next + 1), Ordering::Acquire, Ordering::Acquire) {
                Ok(_) => {
                    // SAFETY: item `next` of this round is claimed and not
                    // done, and the caller of `map` does not return (so
                    // the job it points to lives) until every claimed item
                    // of the round is done. The acquire above pairs with
                    // the release that published the round, after `job`.
                    let job = unsafe { &*(self.job.load(Ordering::Relaxed) as *const Job<'_>) };
                    if catch_unwind(AssertUnwindSafe(|| (job.f)(next))).is_err() {
                        self.panicked.store(true, Ordering::Relaxed);
                    }
                    self.done.fetch_add(1, Ordering::Release);
                    ran = true;
                    c = self.claim.load(Ordering::Acquire);
                }
                Err(now) => c = now,
            }
        }
    }
}

/// A fork-join team: the calling thread and `workers` spinning threads of
/// a [`std::thread::scope`].
pub struct Team<'scope> {
    shared: &'scope Shared,
    round: u64,
    workers: usize,
}

impl<'scope> Team<'scope> {
    /// Runs `body` with a team of `workers` extra threads (0: the caller
    /// alone, no thread started).
    pub fn with<R>(workers: usize, body: impl FnOnce(&mut Team<'_>) -> R) -> R {
        let shared = Shared::default();
        std::thread::scope(|s| {
            for _ in 0..workers {
                let sh = &shared;
                s.spawn(move || {
                    let mut idle = 0u32;
                    while !sh.stop.load(Ordering::Relaxed) {
                        if sh.work() {
                            idle = 0;
                        } else if idle < 4096 {
                            idle += 1;
                            std::hint::spin_loop();
                        } else {
                            std::thread::yield_now();
                        }
                    }
                });
            }
            let mut team = Team { shared: &shared, round: 0, workers };
            // Stops the workers however `body` ends (a panic too), so the
            // scope can join them.
            struct Stop<'a>(&'a Shared);
            impl Drop for Stop<'_> {
                fn drop(&mut self) {
                    self.0.stop.store(true, Ordering::Relaxed);
                }
            }
            let _stop = Stop(&shared);
            body(&mut team)
        })
    }

    /// `[f(0), f(1), ..., f(n - 1)]`, the items spread over the team.
    pub fn map<T: Send>(&mut self, n: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
        if self.workers == 0 || n <= 1 || n > MAX_ITEMS {
            return (0..n).map(f).collect();
        }
        let slots: Vec<Mutex<Option<T>>> = (0..n).map(|_| Mutex::new(None)).collect();
        let item = |i: usize| {
            let v = f(i);
            *slots[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(v);
        };
        let job = Job { f: &item };
        self.round = (self.round + 1) & 0xffff_ffff;
        let sh = self.shared;
        sh.done.store(0, Ordering::Relaxed);
        sh.job.store(&job as *const Job<'_> as *mut (), Ordering::Relaxed);
        sh.claim.store(pack(self.round, n, 0), Ordering::Release);
        sh.work();
        while sh.done.load(Ordering::Acquire) < n {
            std::hint::spin_loop();
        }
        if sh.panicked.swap(false, Ordering::Relaxed) {
            resume_unwind(Box::new("a team worker's item panicked"));
        }
        slots.into_iter().map(|s| s.into_inner().unwrap_or_else(|e| e.into_inner()).expect("every item ran")).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_are_in_item_order_on_any_team_size() {
        for workers in [0, 1, 3] {
            Team::with(workers, |team| {
                for round in 0..2000usize {
                    let n = round % 9;
                    let v = team.map(n, |i| i * 1000 + round);
                    assert_eq!(v, (0..n).map(|i| i * 1000 + round).collect::<Vec<_>>(), "{workers} workers");
                }
            });
        }
    }

    #[test]
    fn a_panicking_item_reaches_the_caller_and_the_team_stops() {
        let r = std::panic::catch_unwind(|| {
            Team::with(2, |team| {
                team.map(8, |i| if i == 5 { panic!("item 5") } else { i });
            })
        });
        assert!(r.is_err());
    }
}
