//! The render cache alone along a camera path: the time of each of its phases per frame,
//! with a converged solution and no solver beside it, so that two builds (or two settings)
//! compare on the cache's own work.
//!
//! `cargo run --release --example walk_phases -- [SCENE PATH] [--threads N] [--budget B]
//! [--frames F] [--size WxH]` (defaults: cornell-glass along `cornell-walk.txt`, 2 threads,
//! 0.01 of the pixels a frame, 300 frames, 640x480; the path is read at 30 frames a second).
//!
//! Prints, for the first and the second half of the frames, the median and the mean of each
//! phase (ms): project (with recolouring and eviction), cull, priority (with the budget's
//! choice), shade, insert, fill, and their total. Runs on a machine shared with others
//! vary by tens of percent from one half-hour to the next: compare builds side by side,
//! alternating, and take the unchanged phases as the yardstick.
use anyhow::{bail, Context, Result};
use radcast::display::cache::RenderCache;
use radcast::display::stats::Summary;
use radcast::display::Converged;
use radcast::radiosity::Quality;
use radcast::render::CameraRig;
use radcast::scene::camera_path::CameraPath;
use radcast::scene::Scene;
use std::path::PathBuf;

const PHASES: [&str; 7] = [
    "project", "cull", "priority", "shade", "insert", "fill", "total",
];

fn main() -> Result<()> {
    let mut pos = Vec::new();
    let (mut threads, mut budget, mut frames, mut size) = (2usize, 0.01f32, 300u32, (640, 480));
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().with_context(|| format!("{a} needs a value"));
        match a.as_str() {
            "--threads" => threads = value()?.parse()?,
            "--budget" => budget = value()?.parse()?,
            "--frames" => frames = value()?.parse()?,
            "--size" => {
                let v = value()?;
                let (w, h) = v.split_once('x').context("--size is WxH")?;
                size = (w.parse()?, h.parse()?);
            }
            _ if a.starts_with("--") => bail!("unknown option {a}"),
            _ => pos.push(PathBuf::from(a)),
        }
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let scene_path = pos
        .first()
        .cloned()
        .unwrap_or_else(|| root.join("scenes/cornell-glass.toml"));
    let path = pos
        .get(1)
        .cloned()
        .unwrap_or_else(|| root.join("scenes/paths/cornell-walk.txt"));
    let scene = Scene::load(&scene_path)?;
    let keys = CameraPath::read(&path)?;
    if frames < 2 || !(budget > 0.0 && budget <= 1.0) {
        bail!("--frames must be at least 2 and --budget in (0, 1]");
    }
    if !(1..=16_384).contains(&size.0) || !(1..=16_384).contains(&size.1) {
        bail!("--size must be 1x1 to 16384x16384");
    }
    let solved = Converged::solve(&scene, Quality::Default.params(&scene))?;
    let (snap, shader) = (
        &solved.snapshot,
        solved.shader(&scene, radcast::display::session::shader_params()),
    );
    let (w, h) = size;
    let rig_at = |f: u32| CameraRig::new(&keys.camera_at(&scene.camera, f as f32 / 30.0), w, h);
    let samples = (((w * h) as f32 * budget) as usize).max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    // Per half of the frames, per phase: the frame's times.
    let mut ms: [Vec<Vec<f64>>; 2] = std::array::from_fn(|_| vec![Vec::new(); PHASES.len()]);
    pool.install(|| {
        let mut cache = RenderCache::new(w, h, 1);
        for f in 0..frames {
            let st = cache.frame(&rig_at(f), &rig_at(f + 1), snap, &shader, samples, true);
            let m = st.ms;
            let v = [m.project, m.cull, m.priority, m.shade, m.insert, m.fill];
            let half = &mut ms[(f >= frames / 2) as usize];
            for (i, t) in v.iter().enumerate() {
                half[i].push(*t);
            }
            half[PHASES.len() - 1].push(v.iter().sum());
        }
    });
    println!(
        "{} along {}, {w}x{h}, {samples} samples a frame, {threads} threads; median / mean ms",
        scene_path.display(),
        path.display()
    );
    for (k, half) in ms.iter_mut().enumerate() {
        let (from, to) = if k == 0 {
            (0, frames / 2)
        } else {
            (frames / 2, frames)
        };
        let cells: Vec<String> = half
            .iter_mut()
            .zip(PHASES)
            .map(|(v, name)| {
                let s = Summary::of(v.iter().copied()).expect("at least one frame a half");
                format!("{name} {:.2}/{:.2}", s.median, s.mean)
            })
            .collect();
        println!("frames {from}-{to}: {}", cells.join("  "));
    }
    Ok(())
}
