//! The render cache under camera motion: each frame of a camera path against a direct final
//! render (`radcast render`) of the same pose.
//!
//! `cargo run --release --example path_error -- SCENE [WIDTH HEIGHT FRAMES BUDGET]`
//! (defaults 320 240 90 0.05).
//!
//! The scene is solved at default quality first (a converged solution, so that the error is
//! the cache's, not the solver's); the cache then warms up for 30 still frames at the
//! scene's camera, and the path turns the camera 20 degrees to the right while it moves a
//! fifth of the way to its target, over FRAMES frames, then holds still for 30 more. Prints
//! per frame (relMSE, fresh fraction) as CSV on stdout, and the mean and p95 relMSE of the
//! moving frames and of the still ones after it on stderr.
use radcast::display::cache::RenderCache;
use radcast::display::stats::Summary;
use radcast::display::Converged;
use radcast::imaging::{compare, Image};
use radcast::radiosity::Quality;
use radcast::render::full::{Final, FullParams};
use radcast::render::{CameraRig, Renderer};
use radcast::scene::Scene;
use std::path::Path;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scene = Scene::load(Path::new(
        args.first()
            .map_or("scenes/cornell-glass.toml", String::as_str),
    ))?;
    let num = |i: usize, d: f64| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let (w, h) = (num(1, 320.0) as u32, num(2, 240.0) as u32);
    let frames = num(3, 90.0) as u32;
    let budget = ((w * h) as f64 * num(4, 0.05)) as usize;
    let solved = Converged::solve(&scene, Quality::Default.params(&scene))?;
    let (snap, accel) = (&solved.snapshot, &solved.accel);
    let shader = solved.shader(&scene, radcast::display::session::shader_params());
    let base = scene.camera.clone();
    let pose = |u: f32| {
        let mut cam = base.clone();
        let d = base.target - base.eye;
        let up = base.up.normalize();
        let a = -20f32.to_radians() * u;
        let rot = glam::Quat::from_axis_angle(up, a);
        cam.eye = base.eye + 0.2 * u * d;
        cam.target = cam.eye + rot * (0.8 * d);
        CameraRig::new(&cam, w, h)
    };
    let mut cache = RenderCache::new(w, h, 1);
    let (warm, hold) = (30, 30);
    let total = warm + frames + hold;
    let u_at = |f: u32| (f.saturating_sub(warm) as f32 / frames as f32).min(1.0);
    let (mut moving, mut still) = (Vec::new(), Vec::new());
    println!("frame,moving,rel_mse,fresh");
    for f in 0..total {
        let rig = pose(u_at(f));
        let next = pose(u_at(f + 1));
        let st = cache.frame(&rig, &next, snap, &shader, budget, next != rig);
        if f < warm {
            continue;
        }
        let img = Image {
            width: w,
            height: h,
            pixels: cache.image().to_vec(),
        };
        let (want, _) = Final {
            snapshot: snap,
            params: FullParams::default(),
        }
        .render(&scene, accel, &rig);
        let e = compare(&want, &img)
            .ok_or_else(|| anyhow::anyhow!("sizes differ"))?
            .rel_mse;
        let is_moving = f < warm + frames;
        println!("{f},{},{e:.5},{:.4}", is_moving as u8, st.fresh);
        if is_moving {
            moving.push(e)
        } else {
            still.push(e)
        }
    }
    let summary =
        |v: &[f64]| Summary::of(v.iter().copied()).map_or((0.0, 0.0), |s| (s.mean, s.p95));
    let (m, p) = summary(&moving);
    let (ms, ps) = summary(&still);
    eprintln!("{w}x{h}, budget {budget} samples a frame: moving {} frames relMSE mean {m:.4} p95 {p:.4}; still {} frames after it mean {ms:.4} p95 {ps:.4}", moving.len(), still.len());
    Ok(())
}
