//! What `stream` and `view` do around the library's display session: the statistics path
//! checked before any work, and the summary and records written after.

use anyhow::{ensure, Context, Result};
use radcast::display::stats::{summary, write_records};
use radcast::display::{DisplayOptions, FrameRecord};
use std::path::Path;

/// A path for statistics, checked before any work is spent.
pub fn check_stats_path(p: Option<&Path>) -> Result<()> {
    if let Some(dir) = p
        .and_then(Path::parent)
        .filter(|d| !d.as_os_str().is_empty())
    {
        ensure!(dir.is_dir(), "{}: no such directory", dir.display());
    }
    Ok(())
}

/// Prints the summary of a session (`who` names the command, `opts` its settings) and
/// writes the records to `stats` (.json, else CSV).
pub fn finish(
    who: &str,
    opts: &DisplayOptions,
    records: &[FrameRecord],
    stats: Option<&Path>,
) -> Result<()> {
    for line in summary(who, opts, records) {
        eprintln!("{line}");
    }
    if let Some(p) = stats {
        write_records(records, p).with_context(|| format!("writing {}", p.display()))?;
    }
    Ok(())
}
