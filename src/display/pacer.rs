//! The pacer: fits each frame's sample count to a frame-time target, as the Render Cache's
//! asynchronous tracer delivers what fits between two frames.
//!
//! Invariants: a paced budget stays between [`Pacer::floor`] ([`MIN_BUDGET_SHARE`] of the
//! budget) and the budget; without a target, or until a frame with samples has been
//! measured, it is the whole budget; a non-finite time changes nothing.

use super::session::{DisplayOptions, FrameRecord};
use super::stats::median;

/// The least share of the budget a paced frame shades: the cache must keep filling (and a
/// still view converging) when the passes alone exceed the target.
pub const MIN_BUDGET_SHARE: f64 = 0.2;

/// Fits each frame's sample count to a time target: the count is the time left by the other
/// passes over the cost of a sample, both running means of the frames before.
#[derive(Clone, Debug)]
pub struct Pacer {
    max: usize,
    target_ms: Option<f64>,
    /// Running means (ms): the frame without its shading, and the shading per sample.
    passes: Option<f64>,
    per_sample: Option<f64>,
}

impl Pacer {
    /// Weight of the newest frame in the running means: a few frames' memory, so that a
    /// frame slowed by the machine moves the count a little, and a change of scene content
    /// (caustics coming into view) within about five frames.
    const NEWEST: f64 = 0.3;

    /// A pacer shading at most `max` samples a frame, aiming at `target_ms` if given.
    pub fn new(max: usize, target_ms: Option<f64>) -> Self {
        Pacer {
            max,
            target_ms,
            passes: None,
            per_sample: None,
        }
    }

    /// The pacer of a display session with these settings (none aims with `deterministic`).
    pub fn of_session(opts: &DisplayOptions) -> Self {
        let (w, h) = opts.size;
        Pacer::new(
            ((w * h) as f32 * opts.budget).round().max(1.0) as usize,
            opts.frame_ms.filter(|_| !opts.deterministic),
        )
    }

    /// What the pacer takes as a frame's fixed cost: its time less its shading.
    pub(crate) fn unshaded(display_ms: f64, shade_ms: f64) -> f64 {
        (display_ms - shade_ms).max(0.0)
    }

    /// The fewest samples a paced frame shades ([`MIN_BUDGET_SHARE`] of the budget).
    pub fn floor(&self) -> usize {
        (self.max as f64 * MIN_BUDGET_SHARE).ceil() as usize
    }

    /// The samples for the next frame: the whole budget without a target, or until a frame
    /// with samples has been measured.
    pub fn budget(&self) -> usize {
        let (Some(target), Some(passes), Some(cost)) =
            (self.target_ms, self.passes, self.per_sample)
        else {
            return self.max;
        };
        let fits = (target - passes) / cost.max(1e-9);
        fits.clamp(self.floor() as f64, self.max as f64) as usize
    }

    /// Takes in a frame: its display time, the part spent shading, and the samples shaded.
    pub fn update(&mut self, display_ms: f64, shade_ms: f64, traced: usize) {
        if !(display_ms.is_finite() && shade_ms.is_finite()) {
            return;
        }
        let mean =
            |old: Option<f64>, new: f64| Some(old.map_or(new, |o| o + Self::NEWEST * (new - o)));
        self.passes = mean(self.passes, Self::unshaded(display_ms, shade_ms));
        if traced > 0 {
            self.per_sample = mean(self.per_sample, shade_ms / traced as f64);
        }
    }
}

/// How a paced session went, for its summary: the samples the frames shaded and the time
/// their other passes took (medians), and, when most frames shaded the floor, that the
/// target was out of reach, and whether the other passes alone were over it. `None`
/// without a target.
pub fn pacing(records: &[FrameRecord], pacer: &Pacer) -> Option<String> {
    let samples = median(records.iter().map(|r| r.cache.requested as f64).collect())?;
    let passes = median(
        records
            .iter()
            .map(|r| Pacer::unshaded(r.display_ms, r.cache.ms.shade))
            .collect(),
    )?;
    let floor = pacer.floor();
    let at_floor = records
        .iter()
        .filter(|r| r.cache.requested <= floor)
        .count();
    let f = PacingFigures {
        samples,
        passes,
        at_floor,
        frames: records.len(),
    };
    pacing_of(&f, pacer)
}

/// What [`pacing`] reads from a session's records, as a running summary keeps it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PacingFigures {
    /// The median of the samples the frames requested.
    pub samples: f64,
    /// The median time (ms) of a frame's passes other than its shading.
    pub passes: f64,
    /// The frames that requested the pacer's floor or fewer.
    pub at_floor: usize,
    /// The frames.
    pub frames: usize,
}

/// [`pacing`] from its figures.
pub fn pacing_of(f: &PacingFigures, pacer: &Pacer) -> Option<String> {
    let target = pacer.target_ms?;
    let PacingFigures {
        samples,
        passes,
        at_floor,
        frames,
    } = *f;
    let floor = pacer.floor();
    let mut line = format!(
        "paced to {} ms: {samples:.0} sample{} a frame (median; {floor} to {}), {passes:.1} ms a frame without its shading",
        // The option is read as an f32: printed as one, 0.1 reads 0.1.
        target as f32,
        if samples == 1.0 { "" } else { "s" },
        pacer.max
    );
    // With a floor at the budget the pacer has no choice, and a frame at it says nothing.
    if floor < pacer.max && 2 * at_floor > frames {
        let why = if passes >= target {
            "the other passes alone take longer than the target"
        } else {
            "the other passes and the fewest samples take longer than the target"
        };
        line += &format!(
            "; {at_floor} of {frames} frames at the fewest samples: {why} at this size on this machine (a smaller image or a longer --frame-ms leaves room for samples)"
        );
    }
    Some(line)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::display::cache::FrameStats;

    /// Feeds `pacer` frames whose passes take `passes` ms and whose samples `cost` ms each,
    /// as the display would, and returns the budgets it chose.
    fn feed(pacer: &mut Pacer, passes: f64, cost: f64, frames: usize) -> Vec<usize> {
        (0..frames)
            .map(|_| {
                let n = pacer.budget();
                let shade = n as f64 * cost;
                pacer.update(passes + shade, shade, n);
                n
            })
            .collect()
    }

    #[test]
    fn the_pacer_fits_the_samples_to_the_time_left() {
        // 8 ms of passes and 1 us a sample leave 8,000 samples in a 16 ms frame.
        let mut p = Pacer::new(15_000, Some(16.0));
        let budgets = feed(&mut p, 8.0, 0.001, 20);
        assert_eq!(budgets[0], 15_000, "the first frame has nothing to go by");
        let last = *budgets.last().unwrap();
        assert!((7_990..=8_010).contains(&last), "{budgets:?}");
        // Samples turning twice as dear (caustics in view): the count follows, halving
        // within a few frames.
        let budgets = feed(&mut p, 8.0, 0.002, 20);
        assert_eq!(budgets[0], last, "{budgets:?}");
        assert!(budgets[5] < 4_600, "{budgets:?}");
        let last = *budgets.last().unwrap();
        assert!((3_990..=4_030).contains(&last), "{budgets:?}");
    }

    #[test]
    fn the_pacer_keeps_between_its_floor_and_the_budget() {
        // Passes alone over the target: the floor, a fifth of the budget.
        let mut p = Pacer::new(15_000, Some(16.0));
        let budgets = feed(&mut p, 30.0, 0.001, 10);
        assert_eq!(*budgets.last().unwrap(), 3_000);
        // Cheap frames: never above the budget.
        let mut p = Pacer::new(15_000, Some(16.0));
        assert!(feed(&mut p, 1.0, 1e-6, 10).iter().all(|&n| n == 15_000));
        // No target: always the budget, whatever the frames cost.
        let mut p = Pacer::new(15_000, None);
        assert!(feed(&mut p, 30.0, 0.01, 10).iter().all(|&n| n == 15_000));
    }

    /// A frame that shaded `samples` in `shade` of its `display` ms.
    fn paced_frame(display: f64, shade: f64, samples: usize) -> FrameRecord {
        let mut cache = FrameStats {
            requested: samples,
            traced: samples,
            ..Default::default()
        };
        cache.ms.shade = shade;
        FrameRecord {
            frame: 0,
            time: 0.0,
            display_ms: display,
            camera_changed: false,
            solving: true,
            cache,
        }
    }

    #[test]
    fn the_summary_says_when_the_target_leaves_the_samples_no_room() {
        let pacer = Pacer::new(15_000, Some(16.0));
        assert_eq!(pacer.floor(), 3_000);
        // Passes of 18-20 ms: the floor in 3 frames of 4 (the upper median of 18, 19, 20, 20).
        let slow: Vec<_> = [(21.0, 2.0, 3_000), (22.0, 2.0, 3_000), (20.0, 2.0, 3_000)]
            .into_iter()
            .chain([(30.0, 10.0, 15_000)])
            .map(|(d, s, n)| paced_frame(d, s, n))
            .collect();
        let line = pacing(&slow, &pacer).unwrap();
        assert!(
            line.starts_with(
                "paced to 16 ms: 3000 samples a frame (median; 3000 to 15000), 20.0 ms"
            ),
            "{line}"
        );
        assert!(
            line.contains("3 of 4 frames at the fewest samples"),
            "{line}"
        );
        assert!(
            line.contains("the other passes alone take longer"),
            "{line}"
        );
        // Passes of 14 ms and the floor's samples 4 ms more: over the target together.
        let both: Vec<_> = (0..4).map(|_| paced_frame(18.0, 4.0, 3_000)).collect();
        let line = pacing(&both, &pacer).unwrap();
        assert!(
            line.contains("the other passes and the fewest samples take longer"),
            "{line}"
        );
        // A floor at the budget leaves the pacer no choice: nothing to say of it.
        let tiny = Pacer::new(1, Some(16.0));
        let line = pacing(&[paced_frame(30.0, 0.1, 1)], &tiny).unwrap();
        assert!(
            line.contains("1 sample a frame") && !line.contains("fewest"),
            "{line}"
        );
        // Room to spare: no such clause.
        let fast: Vec<_> = (0..4).map(|_| paced_frame(15.0, 7.0, 8_000)).collect();
        let line = pacing(&fast, &pacer).unwrap();
        assert!(
            line.contains("8000 samples a frame") && line.contains("8.0 ms"),
            "{line}"
        );
        assert!(!line.contains("fewest"), "{line}");
        // Without a target, or without frames: nothing to say.
        assert_eq!(pacing(&fast, &Pacer::new(15_000, None)), None);
        assert_eq!(pacing(&[], &pacer), None);
    }

    #[test]
    fn the_pacer_survives_frames_without_samples_or_with_broken_times() {
        let mut p = Pacer::new(1_000, Some(16.0));
        p.update(10.0, 0.0, 0);
        // No sample measured yet: the whole budget.
        assert_eq!(p.budget(), 1_000);
        p.update(f64::NAN, 1.0, 10);
        p.update(f64::INFINITY, 1.0, 10);
        assert_eq!(p.budget(), 1_000);
        p.update(12.0, 2.0, 1_000);
        // 10 ms of passes, 2 us a sample: 3,000 fit, capped at the budget.
        assert_eq!(p.budget(), 1_000);
        p.update(16.5, 0.5, 1_000);
        assert!(p.budget() >= 200 && p.budget() <= 1_000);
    }
}
