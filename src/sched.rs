//! Scheduling of the solver's threads behind an interactive display: the lowest scheduling
//! priority, and yield points that give a waiting display thread its core back within about
//! [`YIELD_EVERY`].
//!
//! Priority alone is not enough on Linux. The display's pool (rayon) has its idle workers
//! call `sched_yield` a few dozen times before they sleep, and a yield lets the scheduler
//! run a `SCHED_IDLE` thread; that thread then keeps the core until the next scheduler tick
//! (several milliseconds), since a yielding thread that becomes ready again
//! is no wakeup that would preempt it. Meanwhile the display's next parallel pass goes
//! without that worker. So a background thread calls [`yield_point`] in its loops, and
//! every [`YIELD_EVERY`] of work it yields the core to whoever waits (a call that returns
//! at once when nobody does).
//!
//! Invariant: on a thread that has not called [`enter`], [`yield_point`] reads one
//! thread-local and returns; it never changes what its caller computes (its cost in a
//! foreground solve is measured in `docs/performance.md`).
//! Entering is for good: a thread, or a pool broadcast into, stays in the background.

use std::cell::Cell;
use std::panic::Location;
use std::time::{Duration, Instant};

/// The longest a background thread runs between two yields: short enough that a frame of
/// the display beside busy background threads takes about what it takes alone, chosen by
/// the measurements in `docs/performance.md`.
pub const YIELD_EVERY: Duration = Duration::from_micros(50);

/// The most calls of [`yield_point`] between two readings of the clock.
const MAX_STRIDE: u32 = 1 << 16;

/// A background thread's clock: its last reading and its last yield.
#[derive(Clone, Copy)]
struct Clock {
    read: Instant,
    yielded: Instant,
}

/// Per thread: the calls left until the clock is read, the count between readings (one per
/// thread, adapted so that the clock is read a few times per [`YIELD_EVERY`] whatever a
/// loop's step costs, and back to 1 whenever the calls come from another site), the site
/// counted, and the clock (`None` outside the background).
struct Yielder {
    left: Cell<u32>,
    stride: Cell<u32>,
    site: Cell<Option<&'static Location<'static>>>,
    clock: Cell<Option<Clock>>,
}

thread_local! {
    static YIELDER: Yielder = const {
        Yielder {
            left: Cell::new(0),
            stride: Cell::new(1),
            site: Cell::new(None),
            clock: Cell::new(None),
        }
    };
}

/// Moves the calling thread into the background for good: the lowest scheduling priority,
/// and [`yield_point`] yields on it from now on.
pub fn enter() {
    lower_priority();
    let now = Instant::now();
    YIELDER.with(|y| {
        y.clock.set(Some(Clock {
            read: now,
            yielded: now,
        }));
        y.stride.set(1);
        y.left.set(1);
    });
}

/// A yield point: on a background thread, yields the core once [`YIELD_EVERY`] has passed
/// since the last yield. Cheap enough for a loop's every step: a countdown, with the clock
/// read every few microseconds of the loop's work. A call from another site than the last restarts
/// the countdown at 1, so that a loop of costly steps after one of cheap steps does not go
/// the cheap loop's stride without a look at the clock (the solver's form factors follow
/// the refinement's cheap decisions).
#[inline]
#[track_caller]
pub fn yield_point() {
    let site = Location::caller();
    YIELDER.with(|y| {
        let Some(clock) = y.clock.get() else {
            return;
        };
        let left = y.left.get();
        if left > 1 && y.site.get().is_some_and(|s| std::ptr::eq(s, site)) {
            y.left.set(left - 1);
        } else {
            y.check(site, clock);
        }
    });
}

impl Yielder {
    #[cold]
    fn check(&self, site: &'static Location<'static>, clock: Clock) {
        if !self.site.get().is_some_and(|s| std::ptr::eq(s, site)) {
            self.site.set(Some(site));
            self.stride.set(1);
        }
        let now = Instant::now();
        let stride = next_stride(self.stride.get(), now.saturating_duration_since(clock.read));
        self.stride.set(stride);
        self.left.set(stride);
        self.clock.set(Some(
            if now.saturating_duration_since(clock.yielded) >= YIELD_EVERY {
                std::thread::yield_now();
                let after = Instant::now();
                Clock {
                    read: after,
                    yielded: after,
                }
            } else {
                Clock { read: now, ..clock }
            },
        ));
    }
}

/// The calls between two readings of the clock, after `gap` passed over the last `stride`
/// calls: aims at a reading every few microseconds, so that a loop of 50 ns steps reads the clock
/// every hundred or so, and one of 20 us steps at every step. Steps turning costlier at one
/// site (links with blockers after links without) rescale it at once from the gap, not by
/// halves, which would go on for a geometric series of gaps.
fn next_stride(stride: u32, gap: Duration) -> u32 {
    if gap < YIELD_EVERY / 8 {
        (stride * 2).min(MAX_STRIDE)
    } else if gap > YIELD_EVERY / 2 {
        let scaled = stride as u128 * (YIELD_EVERY / 4).as_nanos() / gap.as_nanos();
        (scaled as u32).max(1)
    } else {
        stride
    }
}

/// Puts the calling thread at the lowest scheduling priority: `SCHED_IDLE` on Linux, which
/// runs only on a core no other thread wants, else nice 19. Nice 19 alone did not keep the
/// solver off the display's cores: Linux's scheduler (EEVDF) lets a running thread finish
/// its time slice before a waking thread of higher priority takes its core, so each of the
/// display's parallel passes waited for the solver's slice to end on a core. `SCHED_IDLE`
/// made the frames beside a running solver markedly faster, and the solver converge more
/// frames later, as it no longer takes time from the display (`docs/performance.md`).
/// Failing costs only the display's rate, so it is reported, not fatal.
fn lower_priority() {
    #[cfg(target_os = "linux")]
    {
        use thread_priority::unix::{
            set_thread_priority_and_policy, thread_native_id, NormalThreadSchedulePolicy,
            ThreadSchedulePolicy,
        };
        let idle = ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Idle);
        let id = thread_native_id();
        if set_thread_priority_and_policy(id, thread_priority::ThreadPriority::Min, idle).is_ok() {
            return;
        }
    }
    use thread_priority::{set_current_thread_priority, ThreadPriority};
    if let Err(e) = set_current_thread_priority(ThreadPriority::Min) {
        eprintln!("radcast: the solver runs at normal priority ({e:?})");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `f` on a fresh thread, in the background with the given last yield (without
    /// touching the scheduling priority), or outside it.
    fn on_thread(last_yield: Option<Instant>, f: impl FnOnce() + Send + 'static) {
        std::thread::spawn(move || {
            YIELDER.with(|y| {
                y.clock.set(last_yield.map(|t| Clock {
                    read: Instant::now(),
                    yielded: t,
                }));
            });
            f();
        })
        .join()
        .unwrap();
    }

    fn last_yield() -> Instant {
        YIELDER.with(|y| y.clock.get()).unwrap().yielded
    }

    #[test]
    fn points_outside_the_background_never_read_the_clock() {
        on_thread(None, || {
            for _ in 0..1000 {
                yield_point();
            }
            YIELDER.with(|y| {
                assert!(y.clock.get().is_none());
                assert!(y.site.get().is_none());
            });
        });
    }

    #[test]
    fn a_point_yields_once_the_interval_has_passed_and_not_before() {
        let long_ago = Instant::now() - 2 * YIELD_EVERY;
        on_thread(Some(long_ago), move || {
            yield_point();
            assert!(last_yield() > long_ago, "no yield after twice the interval");
        });
        // A last yield in the future: whatever the machine's delays, none is due.
        let later = Instant::now() + Duration::from_secs(3600);
        on_thread(Some(later), move || {
            for _ in 0..100_000 {
                yield_point();
            }
            assert_eq!(last_yield(), later);
        });
    }

    #[test]
    fn a_new_site_reads_the_clock_at_its_first_point() {
        on_thread(Some(Instant::now()), || {
            yield_point();
            // As after a loop of cheap steps: a long countdown left at the last site.
            YIELDER.with(|y| {
                y.stride.set(4096);
                y.left.set(4096);
            });
            let long_ago = Instant::now() - 2 * YIELD_EVERY;
            YIELDER.with(|y| {
                let c = y.clock.get().unwrap();
                y.clock.set(Some(Clock {
                    yielded: long_ago,
                    ..c
                }));
            });
            yield_point();
            assert!(
                last_yield() > long_ago,
                "a costly loop after a cheap one waited out the stride"
            );
            assert!(YIELDER.with(|y| y.stride.get()) <= 2);
        });
    }

    #[test]
    fn the_stride_follows_the_cost_of_a_step() {
        // Steps far shorter than the interval: the stride doubles up to its cap.
        let mut s = 1;
        for _ in 0..40 {
            s = next_stride(s, YIELD_EVERY / 100);
        }
        assert_eq!(s, MAX_STRIDE);
        // Steps turning a hundred times dearer: rescaled in one reading to a reading per
        // quarter interval, not halved for seven.
        let s = next_stride(1024, YIELD_EVERY * 2);
        assert_eq!(s, 128);
        assert_eq!(next_stride(4, YIELD_EVERY * 100), 1);
        // In between it holds.
        assert_eq!(next_stride(64, YIELD_EVERY / 4), 64);
    }
}
