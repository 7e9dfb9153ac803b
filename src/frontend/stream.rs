//! `radcast stream`: the render-cache streamer without a window (threads and pools: see
//! [`super::display`]), and the camera paths it follows and `view` records.
//!
//! Frames go to a PNG sequence or, with `--out -`, to stdout as raw 8-bit RGB (for
//! `ffmpeg -f rawvideo -pix_fmt rgb24 -s WxH -r FPS -i - out.mp4`) or as YUV4MPEG2
//! (`--format y4m`, 4:4:4, which ffmpeg and most players read with no options). The
//! camera follows a keyframed path (`--camera-path`: lines `t ex ey ez tx ty tz`,
//! interpolated by Catmull-Rom) on a virtual clock of `--fps`, or stays at the scene's
//! camera.

use super::display::{self, DisplayOptions};
use crate::imaging::{encode_srgb8, write_image, Image};
use crate::radiosity::SolverParams;
use crate::render::CameraRig;
use crate::scene::{Camera, Scene};
use crate::Rgb;
use anyhow::{bail, Context, Result};
use glam::Vec3;
use std::io::Write;
use std::path::{Path, PathBuf};

/// One keyframe of a camera path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Key {
    /// Time (s).
    pub t: f32,
    /// Eye position.
    pub eye: Vec3,
    /// Point looked at.
    pub target: Vec3,
}

/// Reads a camera path: one keyframe per line, `t ex ey ez tx ty tz` (whitespace or commas),
/// `#` comments; times strictly increasing.
pub fn read_path(path: &Path) -> Result<Vec<Key>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut keys: Vec<Key> = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let v: Vec<f32> = line
            .split(|c: char| c == ',' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .map(|s| s.parse::<f32>())
            .collect::<Result<_, _>>()
            .map_err(|e| anyhow::anyhow!("{}:{}: {e}", path.display(), n + 1))?;
        if v.len() != 7 || v.iter().any(|x| !x.is_finite()) {
            bail!(
                "{}:{}: a keyframe is 7 finite numbers: t ex ey ez tx ty tz",
                path.display(),
                n + 1
            );
        }
        let k = Key {
            t: v[0],
            eye: Vec3::new(v[1], v[2], v[3]),
            target: Vec3::new(v[4], v[5], v[6]),
        };
        if (k.eye - k.target).length() <= 0.0 {
            bail!("{}:{}: eye and target coincide", path.display(), n + 1);
        }
        if keys.last().is_some_and(|p| k.t <= p.t) {
            bail!("{}:{}: times must increase", path.display(), n + 1);
        }
        keys.push(k);
    }
    if keys.is_empty() {
        bail!("{}: no keyframes", path.display());
    }
    Ok(keys)
}

/// The camera at time `t`: Catmull-Rom through the keyframes (clamped at the ends).
pub fn camera_at(keys: &[Key], base: &Camera, t: f32) -> Camera {
    let mut cam = base.clone();
    let last = keys.len() - 1;
    let i = keys
        .partition_point(|k| k.t <= t)
        .saturating_sub(1)
        .min(last);
    let (a, b) = (keys[i], keys[(i + 1).min(last)]);
    let u = if b.t > a.t {
        ((t - a.t) / (b.t - a.t)).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let p0 = keys[i.saturating_sub(1)];
    let p3 = keys[(i + 2).min(last)];
    let cr = |p0: Vec3, p1: Vec3, p2: Vec3, p3: Vec3| {
        let (u2, u3) = (u * u, u * u * u);
        0.5 * ((2.0 * p1)
            + (p2 - p0) * u
            + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * u2
            + (3.0 * p1 - p0 - 3.0 * p2 + p3) * u3)
    };
    cam.eye = cr(p0.eye, a.eye, b.eye, p3.eye);
    cam.target = cr(p0.target, a.target, b.target, p3.target);
    if (cam.eye - cam.target).length() <= 1e-6 {
        cam.target = cam.eye + (b.target - b.eye);
    }
    cam
}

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
    pub path: Option<Vec<Key>>,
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
pub fn run(scene: &Scene, params: SolverParams, a: StreamArgs) -> Result<()> {
    let (w, h) = a.display.size;
    let to_stdout = a.out == Path::new("-");
    if !to_stdout {
        std::fs::create_dir_all(a.out).with_context(|| format!("creating {}", a.out.display()))?;
    }
    display::check_stats_path(&a.stats)?;
    let exposure = scene.camera.exposure;
    let cam_at = |f: u32| {
        let t = f as f32 / a.fps;
        let cam = match &a.path {
            Some(keys) => camera_at(keys, &scene.camera, t),
            None => scene.camera.clone(),
        };
        (t, CameraRig::new(&cam, w, h))
    };
    let records = display::run(scene, params, &a.display, |d| {
        let mut stdout = std::io::stdout().lock();
        let mut bytes = Vec::new();
        if to_stdout && a.format == Format::Y4m {
            let fps = (a.fps * 1000.0).round() as u32;
            bytes.extend(format!("YUV4MPEG2 W{w} H{h} F{fps}:1000 Ip A1:1 C444\n").bytes());
        }
        for f in 0..a.frames {
            let (t, rig) = cam_at(f);
            let (_, next) = cam_at(f + 1);
            let r = d.frame(&rig, &next, t).clone();
            if to_stdout {
                match a.format {
                    Format::Rgb24 => {
                        bytes.extend(d.image().iter().flat_map(|p| encode_srgb8(*p * exposure)))
                    }
                    Format::Y4m => push_y4m(d.image(), exposure, &mut bytes),
                }
                stdout
                    .write_all(&bytes)
                    .context("writing frames to stdout")?;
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
        Ok(d.records().to_vec())
    })?;
    display::finish("stream", &a.display, &records, a.stats.as_deref())
}
