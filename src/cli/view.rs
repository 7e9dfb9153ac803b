//! `radcast view`: the walkthrough window (minifb; built with `--features window`).
//!
//! The window is only a keyboard and a framebuffer around the display session of
//! [`radcast::display`]: each frame reads the keys, moves a fly camera by the frame's wall time,
//! runs the render cache and shows its image (or one of its stages). Everything it records
//! uses the formats `stream` reads: camera paths (`t ex ey ez tx ty tz`) and PNG frames.

use super::output::Outputs;
use super::session::{finish, Records};
use anyhow::{anyhow, Context, Result};
use glam::Vec3;
use minifb::{Key, KeyRepeat, ScaleMode, Window, WindowOptions};
use radcast::display::cache::Stage;
use radcast::display::{self, DisplayOptions};
use radcast::imaging::{encode_srgb8, write_atomic, write_image, Image};
use radcast::render::CameraRig;
use radcast::scene::camera_path::{CameraPath, Key as PathKey};
use radcast::scene::{Camera, Scene};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Settings of the window.
pub struct ViewArgs {
    /// The display session's settings.
    pub display: DisplayOptions,
    /// Directory of screenshots, camera paths and recorded frames.
    pub out: PathBuf,
    /// Save the frames shown while recording.
    pub record: bool,
    /// Quit after this many frames.
    pub frames: Option<u32>,
    /// Per-frame statistics file (.csv or .json).
    pub stats: Option<PathBuf>,
}

const HELP: &str = "radcast view keys:
  W / S        forward / back          A / D      strafe left / right
  arrows       turn and look up/down   R / F      rise / sink
  Shift        four times faster
  1 2 3 4      show the final image / raw points / after the depth cull / the priority image
  P            screenshot (PNG in the output directory)
  Space        start / stop recording the camera path (with --record, the frames too)
  H            this help               Esc        quit";

/// A camera flown by the keyboard: position, heading and pitch about the scene's up.
struct Fly {
    eye: Vec3,
    up: Vec3,
    /// Heading 0, and a quarter turn to its right, both horizontal.
    e1: Vec3,
    e2: Vec3,
    yaw: f32,
    pitch: f32,
    /// Distance to the target (kept, so the camera's target stays meaningful).
    dist: f32,
    /// Units per second at normal speed.
    speed: f32,
}

impl Fly {
    fn new(cam: &Camera) -> Self {
        let up = cam.up.normalize();
        let f = (cam.target - cam.eye).normalize();
        let flat = f - f.dot(up) * up;
        let e1 = if flat.length() > 1e-4 {
            flat.normalize()
        } else {
            up.any_orthonormal_vector()
        };
        let dist = (cam.target - cam.eye).length();
        Fly {
            eye: cam.eye,
            up,
            e1,
            e2: e1.cross(up),
            yaw: 0.0,
            pitch: f.dot(up).clamp(-1.0, 1.0).asin(),
            dist,
            speed: 0.5 * dist,
        }
    }

    fn forward(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        cp * (cy * self.e1 + sy * self.e2) + sp * self.up
    }

    /// Moves by the keys held for `dt` seconds.
    fn update(&mut self, window: &Window, dt: f32) {
        let down = |k| window.is_key_down(k);
        let fast = if down(Key::LeftShift) || down(Key::RightShift) {
            4.0
        } else {
            1.0
        };
        let turn = 1.2 * dt;
        let axis = |plus, minus| (down(plus) as i32 - down(minus) as i32) as f32;
        self.yaw += turn * axis(Key::Right, Key::Left);
        self.pitch = (self.pitch + turn * axis(Key::Up, Key::Down)).clamp(-1.5, 1.5);
        let f = self.forward();
        let right = f.cross(self.up).normalize_or_zero();
        let step = self.speed * fast * dt;
        self.eye += step
            * (f * axis(Key::W, Key::S)
                + right * axis(Key::D, Key::A)
                + self.up * axis(Key::R, Key::F));
    }

    fn camera(&self, base: &Camera) -> Camera {
        let mut cam = base.clone();
        cam.eye = self.eye;
        cam.target = self.eye + self.dist * self.forward();
        cam
    }
}

/// A recording in progress.
struct Take {
    index: u32,
    start: Instant,
    keys: Vec<PathKey>,
    frames: u32,
}

/// Opens the window and runs until Esc, the window closing, or `--frames`.
pub fn run(scene: &Scene, source: display::Source, a: ViewArgs) -> Result<()> {
    let (w, h) = a.display.size;
    Outputs::default()
        .dir("--out", Some(&a.out))
        .file("--stats", a.stats.as_deref())
        .check()?;
    let mut records = Records::open(a.stats.as_deref())?;
    let mut window = Window::new(
        "radcast",
        w as usize,
        h as usize,
        WindowOptions {
            resize: true,
            scale_mode: ScaleMode::AspectRatioStretch,
            ..WindowOptions::default()
        },
    )
    .map_err(|e| {
        anyhow!("opening the window: {e} (is a display set? `radcast stream` needs none)")
    })?;
    // The display thread sleeps to 60 frames per second at most, leaving the rest of its
    // core to the solver.
    window.set_target_fps(60);
    eprintln!("{HELP}");
    let exposure = scene.camera.exposure;
    let mut fly = Fly::new(&scene.camera);
    let mut buf = vec![0u32; (w * h) as usize];
    let start = Instant::now();
    let mut last = start;
    let mut last_title = start;
    let mut prev_cam = fly.camera(&scene.camera);
    let mut stage = Stage::Final;
    let (mut shots, mut takes) = (0u32, 0u32);
    let mut take: Option<Take> = None;
    let (stats, ended) = display::run_from(scene, source, &a.display, |d| {
        let mut f = 0u32;
        while window.is_open() && !window.is_key_down(Key::Escape) && a.frames.is_none_or(|n| f < n)
        {
            let now = Instant::now();
            if !d.ready()? {
                // Keep the window alive while the first solver iteration runs.
                window.set_title("radcast - solving the first iteration...");
                window.update();
                std::thread::sleep(std::time::Duration::from_millis(15));
                last = now;
                continue;
            }
            // Long stalls (a minimised or dragged window) must not fling the camera.
            let dt = (now - last).as_secs_f32().min(0.1);
            last = now;
            let mut shoot = false;
            for k in window.get_keys_pressed(KeyRepeat::No) {
                match k {
                    Key::Key1 => stage = Stage::Final,
                    Key::Key2 => stage = Stage::Raw,
                    Key::Key3 => stage = Stage::Culled,
                    Key::Key4 => stage = Stage::Priority,
                    Key::H => eprintln!("{HELP}"),
                    Key::P => shoot = true,
                    Key::Space => match take.take() {
                        Some(t) => save_take(&a.out, &t)?,
                        None => {
                            takes += 1;
                            eprintln!("view: recording take {takes}");
                            take = Some(Take {
                                index: takes,
                                start: now,
                                keys: Vec::new(),
                                frames: 0,
                            });
                        }
                    },
                    _ => {}
                }
            }
            fly.update(&window, dt);
            let cam = fly.camera(&scene.camera);
            // The camera one frame ahead, extrapolated from this frame's motion.
            let mut next_cam = cam.clone();
            next_cam.eye += cam.eye - prev_cam.eye;
            next_cam.target += cam.target - prev_cam.target;
            prev_cam = cam.clone();
            let rig = CameraRig::new(&cam, w, h);
            let next = CameraRig::new(&next_cam, w, h);
            d.cache().stages = stage != Stage::Final;
            let r = d.frame(&rig, &next, (now - start).as_secs_f32())?.clone();
            records.push(&r)?;
            let px = d.shown(stage);
            for (o, p) in buf.iter_mut().zip(px) {
                let [r, g, b] = encode_srgb8(*p * exposure);
                *o = (r as u32) << 16 | (g as u32) << 8 | b as u32;
            }
            window
                .update_with_buffer(&buf, w as usize, h as usize)
                .map_err(|e| anyhow!("showing a frame: {e}"))?;
            // Copied only for a screenshot or a recorded frame.
            let image = || Image {
                width: w,
                height: h,
                pixels: px.to_vec(),
            };
            if shoot {
                shots += 1;
                let p = a.out.join(format!("screenshot-{shots:03}.png"));
                write_image(&image(), &p, exposure)?;
                eprintln!("view: saved {}", p.display());
            }
            if let Some(t) = take.as_mut() {
                let time = (now - t.start).as_secs_f32();
                if t.keys.last().is_none_or(|k| time > k.t) {
                    t.keys.push(PathKey {
                        t: time,
                        eye: cam.eye,
                        target: cam.target,
                    });
                }
                if a.record {
                    let p = take_dir(&a.out, t.index).join(format!("frame-{:05}.png", t.frames));
                    write_image(&image(), &p, exposure)?;
                }
                t.frames += 1;
            }
            if (now - last_title).as_secs_f32() > 0.25 || f == 0 {
                last_title = now;
                let recent = d.recent();
                let n = recent.len().max(1);
                let ms = recent.map(|r| r.display_ms).sum::<f64>() / n as f64;
                window.set_title(&format!(
                    "radcast - {ms:.1} ms/frame ({:.0} fps) - fresh {:.0}% - epoch {}{}{}",
                    1e3 / ms.max(1e-3),
                    100.0 * r.cache.fresh,
                    r.cache.epoch,
                    match stage {
                        Stage::Final => "",
                        Stage::Raw => " - raw points",
                        Stage::Culled => " - after the depth cull",
                        Stage::Priority => " - priority",
                    },
                    if take.is_some() { " - REC" } else { "" },
                ));
            }
            f += 1;
        }
        if let Some(t) = take.take() {
            save_take(&a.out, &t)?;
        }
        for w in d.solver_warnings() {
            eprintln!("radcast: warning: {w}");
        }
        anyhow::Ok((d.stats().clone(), d.solver_outcome()))
    })?;
    finish("view", &a.display, &stats, ended, records)
}

fn take_dir(out: &Path, index: u32) -> PathBuf {
    out.join(format!("take-{index:03}"))
}

/// Writes a take's camera path (`stream --camera-path` reads it back).
fn save_take(out: &Path, t: &Take) -> Result<()> {
    let p = out.join(format!("path-{:03}.txt", t.index));
    // A take stopped before its first frame has no keys: nothing to save.
    let path = match CameraPath::new(t.keys.clone()) {
        Ok(path) => path,
        Err(e) => {
            eprintln!("view: take {}: {e}: nothing saved", t.index);
            return Ok(());
        }
    };
    let text = path.to_text("radcast view camera path");
    write_atomic(&p, |f| f.write_all(text.as_bytes()))
        .with_context(|| format!("writing {}", p.display()))?;
    eprintln!(
        "view: saved {} ({} keyframes{})",
        p.display(),
        t.keys.len(),
        if t.frames > 0 && take_dir(out, t.index).is_dir() {
            format!(", frames in {}", take_dir(out, t.index).display())
        } else {
            String::new()
        }
    );
    Ok(())
}
