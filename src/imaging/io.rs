//! Reading and writing files: EXR and PNG images, and the two helpers every file radcast
//! reads or writes goes through.
//!
//! - [`AtomicFile`] and [`write_atomic`]: a file is written to a temporary file beside it,
//!   flushed and synced, and renamed into place only when every write succeeded, so that a
//!   failed write (a full disk, `ulimit -f`) is an error and leaves the old file as it was.
//!   A path that names something other than a regular file (`/dev/stdout`, a pipe, a
//!   device) is written in place, as the stream it is.
//! - [`read_capped`]: input files are read only when they are regular files and at most
//!   [`MAX_INPUT_BYTES`] long, so that `/dev/zero` or a runaway file is an error, not an
//!   allocation failure.
use super::{srgb_decode, srgb_encode, Image};
use crate::Rgb;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// The largest input file radcast reads (scene, MGF include, camera path, image): 256 MiB.
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// Reads the file at `path` if it is a regular file (after symbolic links) of at most
/// `cap` bytes. The error says which rule failed; callers add the file's name.
pub fn read_capped(path: &Path, cap: u64) -> io::Result<Vec<u8>> {
    use std::io::Read;
    let f = File::open(path)?;
    let meta = f.metadata()?;
    if !meta.is_file() {
        return Err(io::Error::new(
            io::ErrorKind::InvalidInput,
            "not a regular file",
        ));
    }
    let too_big = || {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("larger than the limit of {} MiB", cap >> 20),
        )
    };
    if meta.len() > cap {
        return Err(too_big());
    }
    // The file may grow while it is read: never more than the cap.
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    f.take(cap + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap {
        return Err(too_big());
    }
    Ok(bytes)
}

/// A file being written: a temporary file beside its path (a dot file named after it),
/// renamed onto the path by [`AtomicFile::commit`]; dropped uncommitted, the temporary
/// file is removed and the path is untouched. A path that exists and is not a regular
/// file (after symbolic links) is opened and written in place instead.
pub struct AtomicFile {
    out: Option<BufWriter<File>>,
    /// The temporary file and the path it becomes (`None` when written in place).
    rename: Option<(PathBuf, PathBuf)>,
    /// Bytes written so far, and the most the process may write to one file.
    written: u64,
    limit: Option<u64>,
}

/// The process's file size limit (`ulimit -f`), read from `/proc/self/limits` (Linux; `None`
/// elsewhere or when unlimited). A write past it would end the process with SIGXFSZ, which
/// safe Rust cannot ignore, leaving the temporary file behind: [`AtomicFile`] fails the
/// write with `FileTooLarge` before it gets there.
fn file_size_limit() -> Option<u64> {
    static LIMIT: std::sync::OnceLock<Option<u64>> = std::sync::OnceLock::new();
    *LIMIT.get_or_init(|| {
        let text = std::fs::read_to_string("/proc/self/limits").ok()?;
        let line = text.lines().find(|l| l.starts_with("Max file size"))?;
        line.split_whitespace().nth(3)?.parse().ok()
    })
}

impl AtomicFile {
    /// Starts writing `path` (its folder must exist). A symbolic link is followed: the
    /// file it names is replaced, the link kept.
    pub fn create(path: &Path) -> io::Result<Self> {
        let path = &resolve_links(path)?;
        let target = match std::fs::canonicalize(path) {
            Ok(t) => {
                if !std::fs::metadata(&t)?.is_file() {
                    // A device, a pipe: a stream, written in place.
                    let f = std::fs::OpenOptions::new().write(true).open(&t)?;
                    return Ok(AtomicFile {
                        out: Some(BufWriter::new(f)),
                        rename: None,
                        written: 0,
                        limit: None,
                    });
                }
                t
            }
            Err(e) if e.kind() == io::ErrorKind::NotFound => path.to_path_buf(),
            Err(e) => return Err(e),
        };
        let name = target
            .file_name()
            .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path names no file"))?;
        let dir = target.parent().unwrap_or(Path::new(""));
        static SERIAL: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
        let serial = SERIAL.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let mut tmp_name = std::ffi::OsString::from(".");
        tmp_name.push(name);
        tmp_name.push(format!(".radcast-{}-{serial}.tmp", std::process::id()));
        let tmp = dir.join(tmp_name);
        let f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        // The new file keeps the old one's permissions.
        if let Ok(m) = std::fs::metadata(&target) {
            let _ = f.set_permissions(m.permissions());
        }
        Ok(AtomicFile {
            out: Some(BufWriter::new(f)),
            rename: Some((tmp, target)),
            written: 0,
            limit: file_size_limit(),
        })
    }

    /// Counts `n` more bytes against the file size limit.
    fn charge(&mut self, n: usize) -> io::Result<()> {
        let total = self.written.saturating_add(n as u64);
        if let Some(limit) = self.limit.filter(|&l| total > l) {
            return Err(io::Error::new(
                io::ErrorKind::FileTooLarge,
                format!("File too large: over the file size limit (ulimit -f) of {limit} bytes"),
            ));
        }
        self.written = total;
        Ok(())
    }

    /// The writer; only [`AtomicFile::commit`], which consumes `self`, takes it.
    fn out(&mut self) -> io::Result<&mut BufWriter<File>> {
        self.out
            .as_mut()
            .ok_or_else(|| io::Error::other("the file was committed"))
    }

    /// Flushes, syncs and renames the file into place; on any error the temporary file is
    /// removed and the old file is left as it was.
    pub fn commit(mut self) -> io::Result<()> {
        let out = self
            .out
            .take()
            .ok_or_else(|| io::Error::other("committed twice"))?;
        let file = out.into_inner().map_err(|e| e.into_error())?;
        match self.rename.take() {
            Some((tmp, target)) => {
                let done = file.sync_all().and_then(|()| {
                    drop(file);
                    std::fs::rename(&tmp, &target)
                });
                if done.is_err() {
                    let _ = std::fs::remove_file(&tmp);
                }
                done
            }
            None => Ok(()),
        }
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.charge(buf.len())?;
        let n = self.out()?.write(buf)?;
        // Only what was taken counts.
        self.written -= (buf.len() - n) as u64;
        Ok(n)
    }
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.charge(buf.len())?;
        self.out()?.write_all(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.out()?.flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if let Some((tmp, _)) = self.rename.take() {
            // Uncommitted: the write failed or was abandoned.
            drop(self.out.take());
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// Writes `path` through `write` as an [`AtomicFile`]: the path holds the new contents
/// only if every write and the commit succeeded, else the old file is left as it was.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut AtomicFile) -> io::Result<()>,
) -> io::Result<()> {
    let mut f = AtomicFile::create(path)?;
    write(&mut f)?;
    f.commit()
}

/// Checks before any work that a file can be written at `path`: its folder exists or can
/// be created, a file can be made in it, and the path is not a folder.
pub fn check_writable(path: &Path) -> io::Result<()> {
    if path.is_dir() {
        return Err(io::Error::new(io::ErrorKind::IsADirectory, "is a folder"));
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    if std::fs::metadata(path).is_ok_and(|m| !m.is_file()) {
        // A device or a pipe: opened for writing when the output is written.
        return std::fs::OpenOptions::new().write(true).open(path).map(drop);
    }
    // A trial file beside it, removed at once (dropped uncommitted).
    AtomicFile::create(path).map(drop)
}

/// `path` with its symbolic links followed, also to a file that does not exist yet (a
/// dangling link names the file a write creates).
pub fn resolve_links(path: &Path) -> io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let to = std::fs::read_link(&p)?;
                p = match p.parent() {
                    Some(dir) if to.is_relative() => dir.join(to),
                    _ => to,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(io::Error::other("too many levels of symbolic links"))
}

/// The file a write to `path` ends up in, to compare outputs: the canonical path of an
/// existing file, else the canonical folder joined with the file name (symbolic links
/// followed, dangling ones too).
pub fn output_identity(path: &Path) -> PathBuf {
    let resolved = resolve_links(path).unwrap_or_else(|_| path.to_path_buf());
    let path = resolved.as_path();
    if let Ok(p) = std::fs::canonicalize(path) {
        return p;
    }
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty());
    let dir = dir
        .map_or_else(|| std::fs::canonicalize("."), std::fs::canonicalize)
        .unwrap_or_else(|_| dir.unwrap_or(Path::new(".")).to_path_buf());
    match path.file_name() {
        Some(n) => dir.join(n),
        None => path.to_path_buf(),
    }
}

/// An image file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The extension is neither `.exr` nor `.png`.
    #[error("{0}: unsupported image type (expected .exr or .png)")]
    UnsupportedType(String),
    /// The image holds NaN or infinite values; they are never written.
    #[error("{0}: refusing to write an image with NaN or infinite pixels")]
    NotFinite(String),
    /// The file could not be written (a full disk, a missing folder): nothing was
    /// replaced.
    #[error("writing {path}: {error}")]
    Write {
        /// The file.
        path: String,
        /// The operating system's error (in the message, not a `source`: said once).
        error: io::Error,
    },
    /// The file could not be read, or is not one radcast reads (not a regular file, too
    /// large).
    #[error("reading {path}: {error}")]
    Read {
        /// The file.
        path: String,
        /// The operating system's error, or the limit broken.
        error: io::Error,
    },
    /// The codec failed.
    #[error("{path}: {error}")]
    Codec {
        /// The file.
        path: String,
        /// What failed (in the message, not a `source`: said once).
        error: image::ImageError,
    },
}

enum Kind {
    Exr,
    Png,
}

fn kind(path: &Path) -> Result<Kind, ImageError> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
    {
        Some(e) if e == "exr" => Ok(Kind::Exr),
        Some(e) if e == "png" => Ok(Kind::Png),
        _ => Err(ImageError::UnsupportedType(path.display().to_string())),
    }
}

/// Checks that `path` names an image type radcast writes and that it can be written
/// ([`check_writable`]), before any work is spent on it.
pub fn check_output_path(path: &Path) -> Result<(), ImageError> {
    kind(path)?;
    check_writable(path).map_err(|error| ImageError::Write {
        path: path.display().to_string(),
        error,
    })
}

/// Writes `img` to `path`; `.png` files are scaled by `exposure` and sRGB-encoded.
pub fn write_image(img: &Image, path: &Path, exposure: f32) -> Result<(), ImageError> {
    let name = || path.display().to_string();
    let k = kind(path)?;
    if !img.is_finite() {
        return Err(ImageError::NotFinite(name()));
    }
    let write_err = |error| ImageError::Write {
        path: name(),
        error,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(write_err)?;
    }
    // Encoded in memory (EXR's encoder seeks), then written as one atomic file.
    let mut bytes = io::Cursor::new(Vec::new());
    let res = match k {
        Kind::Exr => {
            let buf: Vec<f32> = img.pixels.iter().flat_map(|p| p.to_array()).collect();
            image::Rgb32FImage::from_raw(img.width, img.height, buf)
                .expect("buffer length is width * height * 3 by construction")
                .write_to(&mut bytes, image::ImageFormat::OpenExr)
        }
        Kind::Png => to_rgb8(img, exposure).write_to(&mut bytes, image::ImageFormat::Png),
    };
    res.map_err(|error| ImageError::Codec {
        path: name(),
        error,
    })?;
    write_atomic(path, |f| f.write_all(bytes.get_ref())).map_err(write_err)
}

/// Writes an 8-bit RGB image (a plot) to `path` as PNG, atomically ([`write_atomic`]).
pub fn write_png8(img: &image::RgbImage, path: &Path) -> Result<(), ImageError> {
    let name = || path.display().to_string();
    let mut bytes = io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png)
        .map_err(|error| ImageError::Codec {
            path: name(),
            error,
        })?;
    write_atomic(path, |f| f.write_all(bytes.get_ref())).map_err(|error| ImageError::Write {
        path: name(),
        error,
    })
}

/// The 8-bit sRGB version of `img` after scaling by `exposure`.
pub fn to_rgb8(img: &Image, exposure: f32) -> image::RgbImage {
    let mut buf = Vec::with_capacity(img.pixels.len() * 3);
    for p in &img.pixels {
        buf.extend(encode_srgb8(*p * exposure));
    }
    image::RgbImage::from_raw(img.width, img.height, buf)
        .expect("buffer length is width * height * 3 by construction")
}

/// Entries of the sRGB encoding table, over linear [0, 1].
const SRGB_STEPS: usize = 1 << 16;

/// A linear colour as 8-bit sRGB: every 8-bit output (PNG files, streamed frames, the
/// window) goes through this one table, which stands in for a `powf` per channel (a third
/// of a 640x480 frame's conversion time went there). Its step of 1/65535 moves a channel
/// by at most 0.03 of a code value from the exact encoding. Negative and NaN channels read
/// as 0, those above 1 as 255.
#[inline]
pub fn encode_srgb8(c: crate::Rgb) -> [u8; 3] {
    static TABLE: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    let t = TABLE.get_or_init(|| {
        (0..SRGB_STEPS)
            .map(|i| {
                let x = i as f32 / (SRGB_STEPS - 1) as f32;
                (srgb_encode(x) * 255.0 + 0.5) as u8
            })
            .collect()
    });
    let at = |x: f32| {
        // `as usize` saturates, and NaN becomes 0.
        t[((x * (SRGB_STEPS - 1) as f32 + 0.5) as usize).min(SRGB_STEPS - 1)]
    };
    [at(c.x), at(c.y), at(c.z)]
}

/// Reads an EXR (linear) or PNG (sRGB, decoded to linear) file.
pub fn read_image(path: &Path) -> Result<Image, ImageError> {
    let name = || path.display().to_string();
    let k = kind(path)?;
    let bytes = read_capped(path, MAX_INPUT_BYTES).map_err(|error| ImageError::Read {
        path: name(),
        error,
    })?;
    let format = match k {
        Kind::Exr => image::ImageFormat::OpenExr,
        Kind::Png => image::ImageFormat::Png,
    };
    let dynimg =
        image::load_from_memory_with_format(&bytes, format).map_err(|error| ImageError::Codec {
            path: name(),
            error,
        })?;
    let (width, height) = (dynimg.width(), dynimg.height());
    let pixels = match k {
        Kind::Exr => dynimg
            .to_rgb32f()
            .pixels()
            .map(|p| Rgb::new(p.0[0], p.0[1], p.0[2]))
            .collect(),
        Kind::Png => dynimg
            .to_rgb8()
            .pixels()
            .map(|p| Rgb::from_array(p.0.map(|c| srgb_decode(c as f32 / 255.0))))
            .collect(),
    };
    Ok(Image {
        width,
        height,
        pixels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient() -> Image {
        let mut img = Image::new(7, 5);
        for y in 0..5 {
            for x in 0..7 {
                img.set(
                    x,
                    y,
                    Rgb::new(x as f32 * 0.1, y as f32 * 0.2, 0.05 + (x * y) as f32 * 0.3),
                );
            }
        }
        img
    }

    #[test]
    fn exr_round_trips_exactly() {
        let dir = std::env::temp_dir().join(format!("radcast-io-{}", std::process::id()));
        let p = dir.join("g.exr");
        let img = gradient();
        write_image(&img, &p, 1.0).unwrap();
        let back = read_image(&p).unwrap();
        assert_eq!(img, back);
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn png_round_trips_within_quantisation() {
        let dir = std::env::temp_dir().join(format!("radcast-io-png-{}", std::process::id()));
        let p = dir.join("g.png");
        let img = gradient();
        write_image(&img, &p, 1.0).unwrap();
        let back = read_image(&p).unwrap();
        for (a, b) in img.pixels.iter().zip(&back.pixels) {
            let a = a.min(Rgb::ONE);
            // 8-bit sRGB steps are at most ~1.5% of the value above black.
            assert!(
                (a - *b).abs().max_element() <= 0.01 + 0.02 * a.max_element(),
                "{a} vs {b}"
            );
        }
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn a_failed_write_leaves_the_old_file_and_no_temporary() {
        let dir = std::env::temp_dir().join(format!("radcast-io-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("f.txt");
        std::fs::write(&p, "old").unwrap();
        let e = write_atomic(&p, |f| {
            f.write_all(b"new, half")?;
            Err(io::Error::other("the disk is full"))
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "the disk is full");
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        // Abandoned (dropped uncommitted): the same.
        let mut f = AtomicFile::create(&p).unwrap();
        f.write_all(b"new").unwrap();
        drop(f);
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        let names = |d: &Path| std::fs::read_dir(d).unwrap().count();
        assert_eq!(names(&dir), 1, "no temporary file left");
        // Committed: the new contents, through a symbolic link kept as a link.
        let link = dir.join("link.txt");
        std::os::unix::fs::symlink("f.txt", &link).unwrap();
        write_atomic(&link, |f| f.write_all(b"new")).unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new");
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(output_identity(&link), output_identity(&p));
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn inputs_are_regular_files_under_the_cap() {
        let dir = std::env::temp_dir().join(format!("radcast-io-cap-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("f.txt");
        std::fs::write(&p, "0123456789").unwrap();
        assert_eq!(read_capped(&p, 10).unwrap(), b"0123456789");
        let e = read_capped(&p, 9).unwrap_err();
        assert!(e.to_string().contains("larger than the limit"), "{e}");
        let e = read_capped(Path::new("/dev/zero"), MAX_INPUT_BYTES).unwrap_err();
        assert_eq!(e.to_string(), "not a regular file");
        assert!(read_capped(&dir, MAX_INPUT_BYTES).is_err());
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn refuses_nan_and_unknown_types() {
        let mut img = gradient();
        img.set(1, 1, Rgb::new(f32::NAN, 0.0, 0.0));
        let p = std::env::temp_dir().join("radcast-never-written.exr");
        assert!(matches!(
            write_image(&img, &p, 1.0),
            Err(ImageError::NotFinite(_))
        ));
        assert!(!p.exists());
        let q = std::env::temp_dir().join("x.bmp");
        assert!(matches!(
            write_image(&gradient(), &q, 1.0),
            Err(ImageError::UnsupportedType(_))
        ));
    }
}
