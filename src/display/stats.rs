//! Statistics of a display session: the one quantile helper of the crate, the frame-time
//! summary, the latency from a camera change to a fresh image, and the per-frame records as
//! CSV or JSON.
//!
//! Quantiles are by nearest rank (the element at `round((n - 1) p)` of the sorted values),
//! so that a median or a p99 is always a value that was measured.

use super::pacer::{pacing, Pacer};
use super::session::{DisplayOptions, FrameRecord};
use std::path::Path;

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
pub fn summary(who: &str, opts: &DisplayOptions, records: &[FrameRecord]) -> Vec<String> {
    let (w, h) = opts.size;
    let mut lines = Vec::new();
    let mut report = |frames: Vec<&FrameRecord>, what: &str| {
        if let Some(s) = frame_times(frames.iter().copied()) {
            lines.push(format!(
                "{who}: {} {what}, frame time median {:.1} ms, p95 {:.1}, p99 {:.1}",
                frames.len(),
                s.median,
                s.p95,
                s.p99
            ));
        }
    };
    report(records.iter().collect(), &format!("frames {w}x{h}"));
    // The frames the solver ran beside, apart: the display's rate while it competes for
    // the cores (and, in a walk that starts with an empty cache, while the cache fills).
    let solving = records.iter().filter(|r| r.solving).collect();
    report(solving, "frames while the solver ran");
    if let Some(line) = pacing(records, &Pacer::of_session(opts)) {
        lines.push(format!("{who}: {line}"));
    }
    let (mut done, unreached) = latencies(records);
    let changes = done.len() + unreached;
    if changes > 0 {
        done.sort_by(|a, b| a.1.total_cmp(&b.1));
        let median = rank(done.len(), 0.5).map(|i| done[i]);
        lines.push(format!(
            "{who}: {changes} camera changes: first updated frame after 1 frame; 95% fresh reached after {} of them{}",
            done.len(),
            median.map_or(String::new(), |(f, ms)| format!(
                " (median {f} frame{}, {ms:.0} ms)",
                if f == 1 { "" } else { "s" }
            ))
        ));
    }
    lines
}

/// Writes the per-frame records to `p`: JSON when its extension is `.json`, else CSV.
pub fn write_records(records: &[FrameRecord], p: &Path) -> std::io::Result<()> {
    let text = if p.extension().is_some_and(|e| e == "json") {
        serde_json::to_string_pretty(records)?
    } else {
        records_csv(records)
    };
    std::fs::write(p, text)
}

/// The per-frame records as CSV, one header line and a line a frame.
fn records_csv(records: &[FrameRecord]) -> String {
    let mut s = String::from(
        "frame,time,display_ms,camera_changed,points,projected,culled,filled,empty,requested,traced,fresh,recoloured,epoch,solving,project_ms,cull_ms,priority_ms,shade_ms,insert_ms,fill_ms\n",
    );
    for r in records {
        let c = &r.cache;
        let m = &c.ms;
        s += &format!(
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
        );
    }
    s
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
}
