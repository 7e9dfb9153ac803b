//! Threads in the background of an interactive display: the lowest scheduling priority,
//! and yield points that give a waiting display thread its core back within about
//! [`YIELD_EVERY`].
//!
//! Priority alone is not enough on Linux. The display's pool (rayon) has its idle workers
//! call `sched_yield` a few dozen times before they sleep, and a yield lets the scheduler
//! run a `SCHED_IDLE` thread; that thread then keeps the core until the next tick (4 ms at
//! the 250 Hz this machine's kernel runs), since a yielding thread that becomes ready again
//! is no wakeup that would preempt it. Meanwhile the display's next parallel pass goes
//! without that worker. So a background thread calls [`point`] in its loops, and every
//! [`YIELD_EVERY`] of work it yields the core to whoever waits (a call that returns at
//! once when nobody does).
//!
//! Invariant: [`point`] does nothing on a thread that has not called [`enter`], beyond a
//! thread-local countdown, so the solver's loops cost the same in `solve`, `render` and a
//! foreground solver.

use std::cell::Cell;
use std::panic::Location;
use std::time::{Duration, Instant};

/// The longest a background thread runs between two yields. The display's render-cache
/// probe along the Cornell walk (two display threads, two busy `SCHED_IDLE` threads beside
/// it) took 10.4/14.9 ms a frame (first 60 frames / the rest) with threads that never
/// yield, 9.5/13.2 with a yield every 200 us, 9.4/12.4 every 50 us, and 9.0/11.7 with
/// nothing beside it.
pub const YIELD_EVERY: Duration = Duration::from_micros(50);

/// The most calls of [`point`] between two readings of the clock.
const MAX_STRIDE: u32 = 1 << 16;

/// Per thread: calls left until the clock is read, the count between readings (adapted
/// so that the clock is read a few times per [`YIELD_EVERY`] whatever a loop's step
/// costs), the yield point counted, the last reading and the last yield (`None` outside
/// the background).
struct Yielder {
    left: Cell<u32>,
    stride: Cell<u32>,
    site: Cell<Option<&'static Location<'static>>>,
    last_read: Cell<Option<Instant>>,
    last_yield: Cell<Option<Instant>>,
}

thread_local! {
    static YIELDER: Yielder = const {
        Yielder {
            left: Cell::new(0),
            stride: Cell::new(1),
            site: Cell::new(None),
            last_read: Cell::new(None),
            last_yield: Cell::new(None),
        }
    };
}

/// Moves the calling thread into the background: the lowest scheduling priority, and
/// [`point`] yields on it from now on.
pub fn enter() {
    lower_priority();
    YIELDER.with(|y| {
        let now = Instant::now();
        y.last_read.set(Some(now));
        y.last_yield.set(Some(now));
        y.stride.set(1);
        y.left.set(1);
    });
}

/// A yield point: on a background thread, yields the core once [`YIELD_EVERY`] has passed
/// since the last yield. Cheap enough for a loop's every step (a countdown; the clock is
/// read every few microseconds). Each call site keeps its own pace: the stride starts
/// again when the points reached come from another site.
#[inline]
#[track_caller]
pub fn point() {
    let site = Location::caller();
    YIELDER.with(|y| {
        let Some(read) = y.last_read.get() else {
            return;
        };
        let left = y.left.get();
        // The countdown is the site's: a loop of cheap steps raises the stride, and the
        // next loop, of costly steps, would otherwise go that many steps without a look at
        // the clock (20 ms after a loop of form factors along the Cornell solve).
        if left > 1 && y.site.get().is_some_and(|s| std::ptr::eq(s, site)) {
            y.left.set(left - 1);
        } else {
            y.check(site, read);
        }
    });
}

impl Yielder {
    #[cold]
    fn check(&self, site: &'static Location<'static>, read: Instant) {
        if !self.site.get().is_some_and(|s| std::ptr::eq(s, site)) {
            self.site.set(Some(site));
            self.stride.set(1);
        }
        let now = Instant::now();
        let yielded = self.last_yield.get().unwrap_or(read);
        let stride = next_stride(self.stride.get(), now - read);
        self.stride.set(stride);
        self.left.set(stride);
        if now - yielded >= YIELD_EVERY {
            std::thread::yield_now();
            let after = Instant::now();
            self.last_yield.set(Some(after));
            self.last_read.set(Some(after));
        } else {
            self.last_read.set(Some(now));
        }
    }
}

/// The calls between two readings of the clock, after `gap` passed over the last `stride`
/// calls: aims at a few readings per [`YIELD_EVERY`], so that a loop of 50 ns steps reads
/// the clock every hundred or so, and one of 20 us steps at every step.
fn next_stride(stride: u32, gap: Duration) -> u32 {
    if gap < YIELD_EVERY / 8 {
        (stride * 2).min(MAX_STRIDE)
    } else if gap > YIELD_EVERY / 2 {
        (stride / 2).max(1)
    } else {
        stride
    }
}

/// Puts the calling thread at the lowest scheduling priority: `SCHED_IDLE` on Linux, which
/// runs only on a core no other thread wants, else nice 19. Nice 19 alone did not keep the
/// solver off the display's cores: Linux's scheduler (EEVDF) lets a running thread finish
/// its time slice before a waking thread of higher priority takes its core, so each of the
/// display's parallel passes waited for the solver's slice to end on one of the two cores.
/// Along the Cornell walk (640x480, `--frame-ms 16`, two rounds side by side) the first 60
/// frames took a median of 18.5-20.2 ms at nice 19 and 15.3-17.1 ms at `SCHED_IDLE`; the
/// solver then converges 1.6-1.8 times as many frames later, as it no longer takes time
/// from the display. Failing costs only the display's rate, so it is reported, not fatal.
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

    /// Runs `f` on a fresh thread, with the given last yield (background) or none.
    fn on_thread(last_yield: Option<Instant>, f: impl FnOnce() + Send + 'static) {
        std::thread::spawn(move || {
            YIELDER.with(|y| {
                y.last_read.set(last_yield);
                y.last_yield.set(last_yield);
                y.left.set(0);
            });
            f();
        })
        .join()
        .unwrap();
    }

    #[test]
    fn points_outside_the_background_never_read_the_clock() {
        on_thread(None, || {
            for _ in 0..1000 {
                point();
            }
            YIELDER.with(|y| {
                assert!(y.last_read.get().is_none());
                assert!(y.site.get().is_none());
            });
        });
    }

    #[test]
    fn a_point_yields_once_the_interval_has_passed_and_not_before() {
        let long_ago = Instant::now() - 2 * YIELD_EVERY;
        on_thread(Some(long_ago), move || {
            point();
            let y = YIELDER.with(|y| y.last_yield.get()).unwrap();
            assert!(y > long_ago, "no yield after twice the interval");
        });
        // A last yield in the future: whatever the machine's delays, none is due.
        let later = Instant::now() + Duration::from_secs(3600);
        on_thread(Some(later), move || {
            for _ in 0..100_000 {
                point();
            }
            assert_eq!(YIELDER.with(|y| y.last_yield.get()), Some(later));
        });
    }

    #[test]
    fn a_new_site_reads_the_clock_at_its_first_point() {
        on_thread(Some(Instant::now()), || {
            // Cheap steps: the stride grows well past one.
            for _ in 0..100_000 {
                point();
            }
            assert!(YIELDER.with(|y| y.stride.get()) > 1);
            let long_ago = Instant::now() - 2 * YIELD_EVERY;
            YIELDER.with(|y| y.last_yield.set(Some(long_ago)));
            point();
            let y = YIELDER.with(|y| y.last_yield.get()).unwrap();
            assert!(
                y > long_ago,
                "a costly loop after a cheap one waited out the stride"
            );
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
        // Steps longer than half the interval: back down to every step.
        for _ in 0..40 {
            s = next_stride(s, YIELD_EVERY);
        }
        assert_eq!(s, 1);
        // In between it holds.
        assert_eq!(next_stride(64, YIELD_EVERY / 4), 64);
    }
}
