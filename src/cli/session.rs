//! What `stream` and `view` do around the library's display session: the records file
//! opened before any work and written frame by frame, and the summary at the end.

use anyhow::{Context, Result};
use radcast::display::stats::{summary, RecordsFile, SessionStats};
use radcast::display::{DisplayOptions, FrameRecord};
use std::path::Path;

/// The per-frame records file of `--stats`, open (as a temporary file beside it) before
/// any work is spent; `None` without `--stats`.
pub struct Records<'a> {
    file: Option<(RecordsFile, &'a Path)>,
}

impl<'a> Records<'a> {
    /// Opens the records file at `p`, if any.
    pub fn open(p: Option<&'a Path>) -> Result<Self> {
        let file = p
            .map(|p| {
                RecordsFile::create(p)
                    .map(|f| (f, p))
                    .with_context(|| format!("writing {}", p.display()))
            })
            .transpose()?;
        Ok(Records { file })
    }

    /// Appends a frame's record.
    pub fn push(&mut self, r: &FrameRecord) -> Result<()> {
        if let Some((f, p)) = self.file.as_mut() {
            f.push(r)
                .with_context(|| format!("writing {}", p.display()))?;
        }
        Ok(())
    }

    /// Completes the file and puts it in place.
    fn finish(self) -> Result<()> {
        if let Some((f, p)) = self.file {
            f.finish()
                .with_context(|| format!("writing {}", p.display()))?;
        }
        Ok(())
    }
}

/// Prints the summary of a session (`who` names the command, `opts` its settings, `ended`
/// how its solver ended: [`radcast::display::Display::solver_outcome`]) and puts the
/// records file in place.
pub fn finish(
    who: &str,
    opts: &DisplayOptions,
    stats: &SessionStats,
    ended: Option<bool>,
    records: Records,
) -> Result<()> {
    for line in summary(who, opts, stats) {
        eprintln!("{line}");
    }
    match ended {
        Some(true) => {}
        Some(false) => eprintln!(
            "radcast: warning: {who}: the solver stopped at its iteration cap without converging: the frames show an unconverged solution (raise --max-iterations)"
        ),
        None => eprintln!(
            "radcast: warning: {who}: the solver had not converged by the last frame: the frames show a solution still in progress"
        ),
    }
    records.finish()
}
