//! `radcast stream`: the render-cache streamer without a window (threads and pools: see
//! [`radcast::display::session`]).
//!
//! Frames go to a PNG sequence or, with `--out -`, to stdout as raw 8-bit RGB (for
//! `ffmpeg -f rawvideo -pix_fmt rgb24 -s WxH -r FPS -i - out.mp4`) or as YUV4MPEG2
//! (`--format y4m`, 4:4:4, which ffmpeg and most players read with no options). The
//! camera follows a keyframed path (`--camera-path`, [`radcast::scene::camera_path`]) on a
//! virtual clock of `--fps`, or stays at the scene's
//! camera.

use super::output::Outputs;
use super::session::{finish, Records};
use anyhow::{Context, Result};
use radcast::display::{self, DisplayOptions};
use radcast::imaging::{encode_srgb8, write_image, Image};
use radcast::render::CameraRig;
use radcast::scene::camera_path::CameraPath;
use radcast::scene::Scene;
use radcast::Rgb;
use std::io::Write;
use std::path::{Path, PathBuf};

/// How frames on stdout are encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Raw 8-bit sRGB, row-major, no header.
    Rgb24,
    /// YUV4MPEG2, 4:4:4, BT.601 full range.
    Y4m,
}

/// Settings of a stream.
pub struct StreamArgs<'a> {
    /// Frames to write.
    pub frames: u32,
    /// A directory for PNG frames, or `-` for frames on stdout.
    pub out: &'a Path,
    /// Encoding of frames on stdout.
    pub format: Format,
    /// Frames per second of the virtual clock.
    pub fps: f32,
    /// Camera path (`None`: the scene's camera).
    pub path: Option<CameraPath>,
    /// The display session's settings.
    pub display: DisplayOptions,
    /// Per-frame statistics file (.csv or .json).
    pub stats: Option<PathBuf>,
}

/// Appends one frame as YUV4MPEG2 planes (Y, then Cb, then Cr; BT.601, full range).
fn push_y4m(px: &[Rgb], exposure: f32, out: &mut Vec<u8>) {
    out.extend_from_slice(b"FRAME\n");
    let n = px.len();
    let start = out.len();
    out.resize(start + 3 * n, 0);
    let (y, rest) = out[start..].split_at_mut(n);
    let (cb, cr) = rest.split_at_mut(n);
    for (k, p) in px.iter().enumerate() {
        let [r, g, b] = encode_srgb8(*p * exposure).map(|c| c as f32);
        let yy = 0.299 * r + 0.587 * g + 0.114 * b;
        y[k] = (yy + 0.5) as u8;
        cb[k] = (128.0 + 0.564 * (b - yy) + 0.5).clamp(0.0, 255.0) as u8;
        cr[k] = (128.0 + 0.713 * (r - yy) + 0.5).clamp(0.0, 255.0) as u8;
    }
}

/// Runs the stream.
pub fn run(scene: &Scene, source: display::Source, a: StreamArgs) -> Result<()> {
    let (w, h) = a.display.size;
    let to_stdout = a.out == Path::new("-");
    Outputs::default()
        .dir("--out", (!to_stdout).then_some(a.out))
        .file("--stats", a.stats.as_deref())
        .check()?;
    let mut records = Records::open(a.stats.as_deref())?;
    let exposure = scene.camera.exposure;
    let cam_at = |f: u32| {
        let t = f as f32 / a.fps;
        let cam = match &a.path {
            Some(path) => path.camera_at(&scene.camera, t),
            None => scene.camera.clone(),
        };
        (t, CameraRig::new(&cam, w, h))
    };
    let (stats, ended) = display::run_from(scene, source, &a.display, |d| {
        let mut stdout = std::io::stdout().lock();
        let mut bytes = Vec::new();
        if to_stdout && a.format == Format::Y4m {
            let fps = (a.fps * 1000.0).round() as u32;
            bytes.extend(format!("YUV4MPEG2 W{w} H{h} F{fps}:1000 Ip A1:1 C444\n").bytes());
        }
        for f in 0..a.frames {
            let (t, rig) = cam_at(f);
            let (_, next) = cam_at(f + 1);
            let r = d.frame(&rig, &next, t)?.clone();
            records.push(&r)?;
            if to_stdout {
                match a.format {
                    Format::Rgb24 => {
                        bytes.extend(d.image().iter().flat_map(|p| encode_srgb8(*p * exposure)))
                    }
                    Format::Y4m => push_y4m(d.image(), exposure, &mut bytes),
                }
                match stdout.write_all(&bytes) {
                    // The reader has gone (`| head -c`): the stream ends here, normally.
                    Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {
                        eprintln!("stream: stdout closed after {f} frames: stopping");
                        break;
                    }
                    r => r.context("writing frames to stdout")?,
                }
                bytes.clear();
            } else {
                let img = Image {
                    width: w,
                    height: h,
                    pixels: d.image().to_vec(),
                };
                write_image(&img, &a.out.join(format!("frame-{f:05}.png")), exposure)?;
            }
            if f % 25 == 0 || f + 1 == a.frames {
                eprintln!(
                    "stream: frame {f:>5}/{}  {:6.1} ms  fresh {:5.1}%  epoch {}",
                    a.frames,
                    r.display_ms,
                    100.0 * r.cache.fresh,
                    r.cache.epoch
                );
            }
        }
        if to_stdout {
            match stdout.flush() {
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => {}
                r => r.context("writing frames to stdout")?,
            }
        }
        for w in d.solver_warnings() {
            eprintln!("radcast: warning: {w}");
        }
        anyhow::Ok((d.stats().clone(), d.solver_outcome()))
    })?;
    finish("stream", &a.display, &stats, ended, records)
}
