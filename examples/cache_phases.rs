//! Per-phase frame times of the render cache on a swinging camera, for profiling.
//! `cargo run --release --example cache_phases -- [SCENE] [W H THREADS FRAMES]`
use radcast::accel::Accel;
use radcast::radiosity::{Quality, Solver};
use radcast::render::full::{FullParams, Shader};
use radcast::render::CameraRig;
use radcast::rendercache::RenderCache;
use radcast::scene::Scene;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let scene = Scene::load(std::path::Path::new(&arg(0, "scenes/cornell-glass.toml")))?;
    let (w, h): (u32, u32) = (arg(1, "640").parse()?, arg(2, "480").parse()?);
    let threads: usize = arg(3, "1").parse()?;
    let frames: u32 = arg(4, "200").parse()?;
    let mut solver = Solver::new(&scene, Quality::Default.params(&scene)).ok_or("no objects")?;
    solver.solve(|_| {});
    let accel = Accel::build(&scene);
    let snap = solver.snapshot();
    let shader = Shader::new(&scene, &accel, &snap, FullParams::default());
    let rig_at = |f: u32| {
        let mut cam = scene.camera.clone();
        let a = 0.15 * (0.02 * f as f32).sin();
        let d = cam.target - cam.eye;
        cam.target = cam.eye
            + glam::Vec3::new(
                d.x * a.cos() - d.z * a.sin(),
                d.y,
                d.x * a.sin() + d.z * a.cos(),
            );
        CameraRig::new(&cam, w, h)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let budget = (w * h / 20) as usize;
    let mut cache = RenderCache::new(w, h, 1);
    let mut rows = Vec::new();
    pool.install(|| {
        for f in 0..frames {
            let t = std::time::Instant::now();
            let st = cache.frame(&rig_at(f), &rig_at(f + 1), &snap, &shader, budget, true);
            let ms = t.elapsed().as_secs_f64() * 1e3;
            if f >= 30 {
                rows.push((ms, st.ms));
            }
        }
    });
    let med = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    println!(
        "frame {:.2} project {:.2} cull {:.2} priority {:.2} shade {:.2} insert {:.2} fill {:.2}",
        med(rows.iter().map(|r| r.0).collect()),
        med(rows.iter().map(|r| r.1.project).collect()),
        med(rows.iter().map(|r| r.1.cull).collect()),
        med(rows.iter().map(|r| r.1.priority).collect()),
        med(rows.iter().map(|r| r.1.shade).collect()),
        med(rows.iter().map(|r| r.1.insert).collect()),
        med(rows.iter().map(|r| r.1.fill).collect()),
    );
    Ok(())
}
