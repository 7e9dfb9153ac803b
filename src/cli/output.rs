//! What the commands write, and how it fails: stdout through [`outln!`] (an error, never
//! a panic: a reader that went away ends the program quietly, see [`super::main`]), and
//! the output files checked before any work ([`Outputs`]). Files themselves are written
//! through `radcast::imaging::io`'s atomic writer: in place only once complete.

use anyhow::{bail, Context, Result};
use radcast::imaging::io::{check_writable, output_identity};
use std::io::Write;
use std::path::{Path, PathBuf};

/// `println!` that returns an error instead of panicking when stdout fails (a closed pipe,
/// a full disk); for functions returning `anyhow::Result`.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*).context("writing to stdout")?
    }};
}
pub(crate) use outln;

/// `print!` as [`outln!`].
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout().lock(), $($arg)*).context("writing to stdout")?
    }};
}
pub(crate) use out;

/// Flushes stdout, so that a failure at the end is an error too.
pub fn flush_stdout() -> Result<()> {
    std::io::stdout().flush().context("writing to stdout")
}

/// True when `e` comes from writing to a reader that went away: not a failure of radcast.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// The files and folders one command will write, and the files it reads, checked
/// together before any work: every output writable (its folder created), no two outputs
/// the same file (also through a symbolic link), no output one of the inputs.
#[derive(Default)]
pub struct Outputs<'a> {
    files: Vec<(&'a str, &'a Path)>,
    dirs: Vec<(&'a str, &'a Path)>,
    inputs: Vec<&'a Path>,
}

impl<'a> Outputs<'a> {
    /// An output file of `flag` (`None`: not asked for).
    pub fn file(mut self, flag: &'a str, p: Option<&'a Path>) -> Self {
        self.files.extend(p.map(|p| (flag, p)));
        self
    }

    /// An output folder of `flag`.
    pub fn dir(mut self, flag: &'a str, p: Option<&'a Path>) -> Self {
        self.dirs.extend(p.map(|p| (flag, p)));
        self
    }

    /// A file the command reads.
    pub fn input(mut self, p: &'a Path) -> Self {
        self.inputs.push(p);
        self
    }

    /// Checks them all (see the type's documentation).
    pub fn check(self) -> Result<()> {
        let mut seen: Vec<(&str, PathBuf)> = Vec::new();
        for &(flag, p) in &self.files {
            let id = output_identity(p);
            if let Some((other, _)) = seen.iter().find(|(_, q)| *q == id) {
                bail!(
                    "{flag} and {other} both name {}: each output needs a file of its own",
                    p.display()
                );
            }
            if self.inputs.iter().any(|i| output_identity(i) == id) {
                bail!(
                    "{flag} {} is also an input of this command: it would be overwritten",
                    p.display()
                );
            }
            check_writable(p).with_context(|| format!("{flag} {}: cannot write", p.display()))?;
            seen.push((flag, id));
        }
        for &(flag, d) in &self.dirs {
            std::fs::create_dir_all(d)
                .with_context(|| format!("{flag} {}: cannot create the folder", d.display()))?;
            check_writable(&d.join(".radcast-probe"))
                .with_context(|| format!("{flag} {}: cannot write in the folder", d.display()))?;
        }
        Ok(())
    }
}

/// Checks `--threads`-like counts: at least 1, and at most [`MAX_THREADS_PER_CORE`] a
/// core (more only wastes memory and start-up time: 10,000 threads took over a minute to
/// start); a larger count is clamped with a warning.
pub fn thread_count(flag: &str, n: usize) -> Result<usize> {
    if n == 0 {
        bail!("{flag} must be at least 1");
    }
    let cores = radcast::display::cores();
    let max = MAX_THREADS_PER_CORE * cores;
    if n > max {
        eprintln!(
            "radcast: warning: {flag} {n} is more than {MAX_THREADS_PER_CORE} a core on this machine ({cores} cores): using {max}"
        );
        return Ok(max);
    }
    Ok(n)
}

/// The most threads a core `--threads` and `--display-threads` give.
pub const MAX_THREADS_PER_CORE: usize = 8;
