//! Statistics of a display session: the one quantile helper of the crate, the frame-time
//! summary, the latency from a camera change to a fresh image, and the per-frame records as
//! CSV or JSON.
//!
//! Quantiles are by nearest rank (the element at `round((n - 1) p)` of the sorted values),
//! so that a median or a p99 is always a value that was measured. A session of any length
//! is summarised in constant memory ([`SessionStats`], through [`Quantiles`]): exactly up
//! to [`EXACT_VALUES`] frames, beyond that from a histogram whose bins are 1% wide. The
//! per-frame records are not kept: [`RecordsFile`] writes each as it comes.

use super::pacer::{pacing_of, Pacer, PacingFigures};
use super::session::{DisplayOptions, FrameRecord};
use crate::imaging::io::AtomicFile;
use std::io::{self, Write};
use std::path::Path;

/// Values a [`Quantiles`] keeps exactly; beyond, it answers from its histogram.
pub const EXACT_VALUES: usize = 1 << 16;
/// Bins of the histogram per factor of 10: a ratio of 10^(1/230), 1.0% wide.
const BINS_PER_DECADE: f64 = 230.0;
/// The histogram's range: [1e-3, 1e7) (in ms, a microsecond to three hours), with a bin
/// below and one above.
const LOW: f64 = 1e-3;
const DECADES: f64 = 10.0;

/// Quantiles of a stream of values in bounded memory: exact (by nearest rank) while at
/// most [`EXACT_VALUES`] have come, then the nearest-rank value's histogram bin (1% wide:
/// the answer is within 0.5% of a measured value, clamped to the least and the greatest).
#[derive(Clone, Debug)]
pub struct Quantiles {
    exact: Vec<f64>,
    bins: Vec<u64>,
    count: u64,
    sum: f64,
    min: f64,
    max: f64,
}

impl Default for Quantiles {
    fn default() -> Self {
        Quantiles {
            exact: Vec::new(),
            bins: vec![0; (BINS_PER_DECADE * DECADES) as usize + 2],
            count: 0,
            sum: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }
}

impl Quantiles {
    fn bin(&self, v: f64) -> usize {
        if v.is_nan() || v < LOW {
            return 0;
        }
        let k = ((v / LOW).log10() * BINS_PER_DECADE) as usize + 1;
        k.min(self.bins.len() - 1)
    }

    /// Adds a value (NaN is counted in the lowest bin).
    pub fn push(&mut self, v: f64) {
        self.count += 1;
        self.sum += v;
        self.min = self.min.min(v);
        self.max = self.max.max(v);
        let b = self.bin(v);
        self.bins[b] += 1;
        if self.exact.len() < EXACT_VALUES && self.count as usize <= EXACT_VALUES {
            self.exact.push(v);
        } else {
            // Past the cap the exact values are no longer all there: free them.
            self.exact = Vec::new();
        }
    }

    /// The count of values.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// True while every value is kept, and quantiles are exact.
    pub fn is_exact(&self) -> bool {
        self.count as usize == self.exact.len()
    }

    /// The `p` quantile by nearest rank: exact while [`Quantiles::is_exact`], else the
    /// middle of that rank's histogram bin, clamped to the values seen. `None` when empty.
    pub fn quantile(&mut self, p: f64) -> Option<f64> {
        let r = rank(self.count as usize, p)? as u64;
        if self.is_exact() {
            self.exact.sort_by(f64::total_cmp);
            return Some(self.exact[r as usize]);
        }
        let mut seen = 0;
        let mut at = self.bins.len() - 1;
        for (k, &n) in self.bins.iter().enumerate() {
            seen += n;
            if seen > r {
                at = k;
                break;
            }
        }
        let mid = match at {
            0 => self.min,
            k if k == self.bins.len() - 1 => self.max,
            k => LOW * 10f64.powf((k as f64 - 0.5) / BINS_PER_DECADE),
        };
        Some(mid.clamp(self.min, self.max))
    }

    /// The summary (count, mean and quantiles); `None` when empty.
    pub fn summary(&mut self) -> Option<Summary> {
        Some(Summary {
            count: self.count as usize,
            mean: self.sum / self.count.max(1) as f64,
            median: self.quantile(0.5)?,
            p95: self.quantile(0.95)?,
            p99: self.quantile(0.99)?,
        })
    }
}

/// A display session's statistics, accumulated frame by frame in constant memory: what
/// [`summary`] prints.
#[derive(Clone, Debug)]
pub struct SessionStats {
    frames: u64,
    all: Quantiles,
    solving: Quantiles,
    samples: Quantiles,
    passes: Quantiles,
    at_floor: u64,
    floor: usize,
    pending: Option<(u32, f64)>,
    latency_frames: Quantiles,
    latency_ms: Quantiles,
    overtaken: u64,
}

impl SessionStats {
    /// Empty statistics for a session with `opts` (its pacer's floor).
    pub fn new(opts: &DisplayOptions) -> Self {
        SessionStats {
            frames: 0,
            all: Quantiles::default(),
            solving: Quantiles::default(),
            samples: Quantiles::default(),
            passes: Quantiles::default(),
            at_floor: 0,
            floor: Pacer::of_session(opts).floor(),
            pending: None,
            latency_frames: Quantiles::default(),
            latency_ms: Quantiles::default(),
            overtaken: 0,
        }
    }

    /// Takes in one frame's record.
    pub fn push(&mut self, r: &FrameRecord) {
        self.frames += 1;
        self.all.push(r.display_ms);
        if r.solving {
            self.solving.push(r.display_ms);
        }
        self.samples.push(r.cache.requested as f64);
        self.passes
            .push(Pacer::unshaded(r.display_ms, r.cache.ms.shade));
        self.at_floor += (r.cache.requested <= self.floor) as u64;
        // As [`latencies`].
        if r.camera_changed {
            self.overtaken += self.pending.is_some() as u64;
            self.pending = Some((r.frame, 0.0));
        }
        if let Some((f0, ms)) = self.pending.as_mut() {
            *ms += r.display_ms;
            if r.cache.fresh >= 0.95 {
                self.latency_frames.push(f64::from(r.frame - *f0 + 1));
                self.latency_ms.push(*ms);
                self.pending = None;
            }
        }
    }

    /// The frames taken in.
    pub fn frames(&self) -> u64 {
        self.frames
    }
}

/// The `p` quantile (`p` in `[0, 1]`) of `sorted` (ascending) by nearest rank; `None` when
/// there are no values.
pub fn nearest_rank(sorted: &[f64], p: f64) -> Option<f64> {
    rank(sorted.len(), p).map(|i| sorted[i])
}

/// The index of the `p` quantile among `len` sorted values by nearest rank, `round((len -
/// 1) p)`; `None` when `len` is 0. For sorted values of any kind.
pub fn rank(len: usize, p: f64) -> Option<usize> {
    let last = len.checked_sub(1)?;
    Some(((last as f64 * p.clamp(0.0, 1.0)).round() as usize).min(last))
}

/// The median of `v` by nearest rank (the upper one of an even count); `None` when empty.
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    nearest_rank(&v, 0.5)
}

/// The summary of a set of measurements.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    /// The count of values.
    pub count: usize,
    /// The arithmetic mean.
    pub mean: f64,
    /// Quantiles by nearest rank.
    pub median: f64,
    /// See [`Summary::median`].
    pub p95: f64,
    /// See [`Summary::median`].
    pub p99: f64,
}

impl Summary {
    /// The summary of `values`; `None` without any.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let mut v: Vec<f64> = values.into_iter().collect();
        v.sort_by(f64::total_cmp);
        let q = |p| nearest_rank(&v, p);
        Some(Summary {
            count: v.len(),
            mean: v.iter().sum::<f64>() / v.len().max(1) as f64,
            median: q(0.5)?,
            p95: q(0.95)?,
            p99: q(0.99)?,
        })
    }
}

/// The display times (ms) of `records`, summarised; `None` without frames.
pub fn frame_times<'a>(records: impl IntoIterator<Item = &'a FrameRecord>) -> Option<Summary> {
    Summary::of(records.into_iter().map(|r| r.display_ms))
}

/// Latency from each camera change to the frame where 95% of the pixels show fresh points,
/// in frames and ms (the first frame after a change always shows it: every frame
/// reprojects with the current camera); and the count of changes overtaken by the next
/// change, or by the end, before that.
pub fn latencies(records: &[FrameRecord]) -> (Vec<(u32, f64)>, usize) {
    let mut done = Vec::new();
    let mut pending: Option<(u32, f64)> = None;
    let mut overtaken = 0;
    for r in records {
        if r.camera_changed {
            overtaken += pending.is_some() as usize;
            pending = Some((r.frame, 0.0));
        }
        if let Some((f0, ms)) = pending.as_mut() {
            *ms += r.display_ms;
            if r.cache.fresh >= 0.95 {
                done.push((r.frame - *f0 + 1, *ms));
                pending = None;
            }
        }
    }
    (done, overtaken + pending.is_some() as usize)
}

/// The lines of a session's summary (`who` names the command, `opts` its settings): frame
/// times over all frames and over those the solver ran beside, the pacing, the latency.
/// Past [`EXACT_VALUES`] frames the quantiles come from 1% bins, and the lines say so.
pub fn summary(who: &str, opts: &DisplayOptions, stats: &SessionStats) -> Vec<String> {
    let mut st = stats.clone();
    let (w, h) = opts.size;
    let mut lines = Vec::new();
    let mut report = |q: &mut Quantiles, what: &str| {
        let exact = q.is_exact();
        if let Some(s) = q.summary() {
            lines.push(format!(
                "{who}: {} {what}, frame time median {:.1} ms, p95 {:.1}, p99 {:.1}{}",
                s.count,
                s.median,
                s.p95,
                s.p99,
                if exact { "" } else { " (to 1%: binned)" }
            ));
        }
    };
    report(&mut st.all, &format!("frames {w}x{h}"));
    // The frames the solver ran beside, apart: the display's rate while it competes for
    // the cores (and, in a walk that starts with an empty cache, while the cache fills).
    report(&mut st.solving, "frames while the solver ran");
    let figures = match (st.samples.quantile(0.5), st.passes.quantile(0.5)) {
        (Some(samples), Some(passes)) => Some(PacingFigures {
            samples,
            passes,
            at_floor: st.at_floor as usize,
            frames: st.frames as usize,
        }),
        _ => None,
    };
    if let Some(line) = figures.and_then(|f| pacing_of(&f, &Pacer::of_session(opts))) {
        lines.push(format!("{who}: {line}"));
    }
    let done = st.latency_ms.count();
    let unreached = st.overtaken + st.pending.is_some() as u64;
    let changes = done + unreached;
    if changes > 0 {
        // The medians of the frames and of the milliseconds, each apart (a running summary
        // keeps no pairs).
        let median = st
            .latency_frames
            .quantile(0.5)
            .zip(st.latency_ms.quantile(0.5));
        lines.push(format!(
            "{who}: {changes} camera changes: first updated frame after 1 frame; 95% fresh reached after {done} of them{}",
            median.map_or(String::new(), |(f, ms)| format!(
                " (median {f:.0} frame{}, {ms:.0} ms)",
                if f == 1.0 { "" } else { "s" }
            ))
        ));
    }
    lines
}

/// The per-frame records file, written as frames come (`.json`: a JSON array, one record
/// a line; else CSV with a header), through an [`AtomicFile`]: the path holds the records
/// only once [`RecordsFile::finish`] succeeded.
pub struct RecordsFile {
    file: AtomicFile,
    json: bool,
    rows: u64,
}

impl RecordsFile {
    /// Starts the records file at `p` (JSON when its extension is `.json`, else CSV).
    pub fn create(p: &Path) -> io::Result<Self> {
        let json = p.extension().is_some_and(|e| e == "json");
        let mut file = AtomicFile::create(p)?;
        file.write_all(if json { b"[" } else { CSV_HEADER.as_bytes() })?;
        Ok(RecordsFile {
            file,
            json,
            rows: 0,
        })
    }

    /// Appends one frame's record.
    pub fn push(&mut self, r: &FrameRecord) -> io::Result<()> {
        if self.json {
            let sep = if self.rows == 0 { "\n" } else { ",\n" };
            self.file.write_all(sep.as_bytes())?;
            serde_json::to_writer(&mut self.file, r)?;
        } else {
            self.file.write_all(csv_row(r).as_bytes())?;
        }
        self.rows += 1;
        Ok(())
    }

    /// Closes the records and puts the file in place.
    pub fn finish(mut self) -> io::Result<()> {
        if self.json {
            self.file.write_all(b"\n]\n")?;
        }
        self.file.commit()
    }
}

/// Writes the per-frame records to `p`: JSON when its extension is `.json`, else CSV.
pub fn write_records(records: &[FrameRecord], p: &Path) -> io::Result<()> {
    let mut f = RecordsFile::create(p)?;
    for r in records {
        f.push(r)?;
    }
    f.finish()
}

const CSV_HEADER: &str = "frame,time,display_ms,camera_changed,points,projected,culled,filled,empty,requested,traced,fresh,recoloured,epoch,solving,project_ms,cull_ms,priority_ms,shade_ms,insert_ms,fill_ms\n";

/// One record as a line of CSV.
fn csv_row(r: &FrameRecord) -> String {
    let c = &r.cache;
    let m = &c.ms;
    format!(
        "{},{},{:.3},{},{},{},{},{},{},{},{},{:.4},{},{},{},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}\n",
        r.frame,
        r.time,
        r.display_ms,
        r.camera_changed as u8,
        c.points,
        c.projected,
        c.culled,
        c.filled,
        c.empty,
        c.requested,
        c.traced,
        c.fresh,
        c.recoloured,
        c.epoch,
        r.solving as u8,
        m.project,
        m.cull,
        m.priority,
        m.shade,
        m.insert,
        m.fill
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_measured_values_by_nearest_rank() {
        assert_eq!(nearest_rank(&[], 0.5), None);
        assert_eq!(median(vec![3.0]), Some(3.0));
        // The upper median of an even count, as `v[len / 2]`.
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), Some(3.0));
        let v: Vec<f64> = (0..=100).map(f64::from).collect();
        let s = Summary::of(v.iter().rev().copied()).unwrap();
        assert_eq!((s.count, s.median, s.p95, s.p99), (101, 50.0, 95.0, 99.0));
        assert!((s.mean - 50.0).abs() < 1e-12);
        for n in 1..20usize {
            let v: Vec<f64> = (0..n).map(|i| i as f64).collect();
            assert_eq!(nearest_rank(&v, 0.5), Some(v[n / 2]), "n {n}");
        }
    }

    #[test]
    fn quantiles_are_exact_up_to_the_cap_then_within_a_bin() {
        let mut q = Quantiles::default();
        for i in (1..=1000).rev() {
            q.push(f64::from(i));
        }
        assert!(q.is_exact());
        let s = q.summary().unwrap();
        assert_eq!((s.median, s.p95, s.p99), (501.0, 950.0, 990.0));
        // Four times the cap, 0.5 ms to 2.5 ms: binned, within 1% of the exact rank.
        let n = 4 * EXACT_VALUES;
        let v = |i: usize| 0.5 + 2.0 * i as f64 / n as f64;
        let mut q = Quantiles::default();
        for i in 0..n {
            q.push(v((i * 7919) % n));
        }
        assert!(!q.is_exact());
        assert!(q.exact.capacity() == 0, "the exact values are freed");
        for p in [0.0, 0.5, 0.95, 0.99, 1.0] {
            let want = v(rank(n, p).unwrap());
            let got = q.quantile(p).unwrap();
            assert!((got / want - 1.0).abs() <= 0.01, "p {p}: {got} vs {want}");
        }
        let mut q = Quantiles::default();
        for _ in 0..EXACT_VALUES + 1 {
            q.push(0.0);
        }
        assert_eq!(
            q.quantile(0.5),
            Some(0.0),
            "below the histogram: the least value"
        );
    }
}
