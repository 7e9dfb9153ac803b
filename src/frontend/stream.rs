//! `radcast stream`: the render-cache streamer without a window.
//!
//! Two threads and two pools: the solver thread iterates and publishes snapshots into a
//! [`SnapshotSlot`] (latest wins; neither side waits for the other), using the global rayon
//! pool; the display thread (this one) runs the render cache frame by frame and shades its
//! samples on a pool of its own, so that on a 2-core machine one core keeps the display's
//! rate while the other solves (`--display-threads`, `--threads` for the solver). With
//! `--deterministic` the solver instead takes one step per frame on this thread, so that
//! fixed seeds and budgets give the same frames every time.
//!
//! Frames go to a PNG sequence or, with `--out -`, to stdout as raw 8-bit RGB (for
//! `ffmpeg -f rawvideo -pix_fmt rgb24 -s WxH -r FPS -i - out.mp4`). The camera follows a
//! keyframed path (`--camera-path`: lines `t ex ey ez tx ty tz`, interpolated by
//! Catmull-Rom) on a virtual clock of `--fps`, or stays at the scene's camera.

use crate::accel::Accel;
use crate::imaging::{self, write_image, Image};
use crate::radiosity::{Snapshot, SnapshotSlot, Solver, SolverParams};
use crate::render::full::{FullParams, Shader};
use crate::render::CameraRig;
use crate::rendercache::{FrameStats, RenderCache, Stage};
use crate::scene::{Camera, Scene};
use anyhow::{bail, Context, Result};
use glam::Vec3;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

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

/// Settings of a stream.
pub struct StreamArgs<'a> {
    /// Frames to write.
    pub frames: u32,
    /// A directory for PNG frames, or `-` for raw RGB24 on stdout.
    pub out: &'a Path,
    /// Frame size.
    pub size: (u32, u32),
    /// Frames per second of the virtual clock.
    pub fps: f32,
    /// Camera path (`None`: the scene's camera).
    pub path: Option<Vec<Key>>,
    /// Samples a frame, as a fraction of the pixels.
    pub budget: f32,
    /// Solver in lockstep on the display thread (reproducible frames).
    pub deterministic: bool,
    /// Threads shading the display's samples.
    pub display_threads: usize,
    /// Per-frame statistics file (.csv or .json).
    pub stats: Option<PathBuf>,
    /// Seed of the render cache.
    pub seed: u64,
}

/// One frame's record.
#[derive(serde::Serialize)]
struct FrameRecord {
    frame: u32,
    time: f32,
    display_ms: f64,
    /// The camera differs from the previous frame's.
    camera_changed: bool,
    #[serde(flatten)]
    cache: FrameStats,
}

/// Prints the latency from each camera change to the frame where 95% of the pixels show
/// fresh points (the first frame after a change always shows it: every frame reprojects
/// with the current camera). Changes overtaken by the next change before that count as
/// not reached.
fn report_latency(records: &[FrameRecord]) {
    let mut done: Vec<(u32, f64)> = Vec::new();
    let mut pending: Option<(u32, f64)> = None;
    let mut overtaken = 0;
    for r in records {
        if r.camera_changed {
            if pending.is_some() {
                overtaken += 1;
            }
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
    let changes = done.len() + overtaken + pending.is_some() as usize;
    if changes == 0 {
        return;
    }
    done.sort_by(|a, b| a.1.total_cmp(&b.1));
    let median = done.get(done.len() / 2).copied();
    eprintln!(
        "stream: {changes} camera changes: first updated frame after 1 frame; 95% fresh reached after {} of them{}",
        done.len(),
        median.map_or(String::new(), |(f, ms)| format!(
            " (median {f} frames, {ms:.0} ms)"
        ))
    );
}

/// Runs the stream.
pub fn run(scene: &Scene, params: SolverParams, a: StreamArgs) -> Result<()> {
    let (w, h) = a.size;
    let to_stdout = a.out == Path::new("-");
    if !to_stdout {
        std::fs::create_dir_all(a.out).with_context(|| format!("creating {}", a.out.display()))?;
    }
    let accel = Accel::build(scene);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(a.display_threads.max(1))
        .build()
        .context("building the display pool")?;
    let budget = ((w * h) as f32 * a.budget).round().max(1.0) as usize;
    let mut cache = RenderCache::new(w, h, a.seed);
    let slot = Arc::new(SnapshotSlot::new());
    let stop = AtomicBool::new(false);
    let mut records = Vec::new();
    let mut stdout = std::io::stdout().lock();
    let cam_at = |f: u32| {
        let t = f as f32 / a.fps;
        let cam = match &a.path {
            Some(keys) => camera_at(keys, &scene.camera, t),
            None => scene.camera.clone(),
        };
        (t, CameraRig::new(&cam, w, h))
    };
    std::thread::scope(|sc| -> Result<()> {
        let mut solver = Solver::new(scene, params).context("the scene has no objects")?;
        let mut lockstep = None;
        if a.deterministic {
            lockstep = Some(solver);
        } else {
            let slot = Arc::clone(&slot);
            let stop = &stop;
            sc.spawn(move || loop {
                let finished = solver.step();
                slot.publish(Arc::new(solver.snapshot()));
                if finished || stop.load(Ordering::Relaxed) {
                    break;
                }
            });
        }
        let mut solved = false;
        let mut prev: Option<CameraRig> = None;
        for f in 0..a.frames {
            let t0 = Instant::now();
            if let Some(s) = lockstep.as_mut() {
                if !solved {
                    solved = s.step();
                    slot.publish(Arc::new(s.snapshot()));
                }
            }
            // The display waits only for the very first snapshot.
            let snapshot: Arc<Snapshot> = loop {
                if let Some(s) = slot.latest() {
                    break s;
                }
                std::thread::yield_now();
            };
            let (t, rig) = cam_at(f);
            let (_, next) = cam_at(f + 1);
            let moving = next != rig;
            let camera_changed = prev.is_some_and(|p| p != rig);
            prev = Some(rig);
            let shader = Shader::new(scene, &accel, &snapshot, FullParams::default());
            let st = pool.install(|| cache.frame(&rig, &next, &snapshot, &shader, budget, moving));
            let px = cache.image(Stage::Final);
            let display_ms = t0.elapsed().as_secs_f64() * 1e3;
            let img = Image::from_rows(w, px.chunks(w as usize).map(|r| r.to_vec()).collect());
            if to_stdout {
                let rgb = imaging::to_rgb8(&img, scene.camera.exposure);
                stdout
                    .write_all(rgb.as_raw())
                    .context("writing frames to stdout")?;
            } else {
                write_image(
                    &img,
                    &a.out.join(format!("frame-{f:05}.png")),
                    scene.camera.exposure,
                )?;
            }
            if f % 25 == 0 || f + 1 == a.frames {
                eprintln!(
                    "stream: frame {f:>5}/{}  {display_ms:6.1} ms  fresh {:5.1}%  epoch {}",
                    a.frames,
                    100.0 * st.fresh,
                    st.epoch
                );
            }
            records.push(FrameRecord {
                frame: f,
                time: t,
                display_ms,
                camera_changed,
                cache: st,
            });
        }
        stop.store(true, Ordering::Relaxed);
        Ok(())
    })?;
    let mut ms: Vec<f64> = records.iter().map(|r| r.display_ms).collect();
    ms.sort_by(f64::total_cmp);
    let q = |p: f64| ms[((ms.len() - 1) as f64 * p).round() as usize];
    if !ms.is_empty() {
        eprintln!(
            "stream: {} frames {w}x{h}, frame time median {:.1} ms, p95 {:.1}, p99 {:.1}",
            ms.len(),
            q(0.5),
            q(0.95),
            q(0.99)
        );
    }
    report_latency(&records);
    if let Some(p) = &a.stats {
        if p.extension().is_some_and(|e| e == "json") {
            std::fs::write(p, serde_json::to_string_pretty(&records)?)?;
        } else {
            let mut s = String::from(
                "frame,time,display_ms,camera_changed,points,projected,culled,filled,empty,requested,traced,fresh,recoloured,epoch\n",
            );
            for r in &records {
                let c = &r.cache;
                s += &format!(
                    "{},{},{:.3},{},{},{},{},{},{},{},{},{:.4},{},{}\n",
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
                    c.epoch
                );
            }
            std::fs::write(p, s).with_context(|| format!("writing {}", p.display()))?;
        }
    }
    Ok(())
}
