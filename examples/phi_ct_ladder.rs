//! The paper's Fig. 3: solve a scene at a ladder of particle powers `phi_ct` and measure the
//! flat render of each against a flat reference (`radcast reference --flat`).
//!
//! `cargo run --release --example phi_ct_ladder -- SCENE REF.exr OUT_DIR [--uneven off]
//! [--disc X,Z,R] PHI...`
//!
//! Prints a markdown table (phi_ct, particles held and shot, solve time and its particle
//! part, leaves, relMSE, RMSE; with `--disc`, also the relMSE over the pixels whose first
//! hit is a diffuse surface within distance R of the vertical axis through (X, Z): the
//! caustic) and writes `OUT_DIR/flat-PHI.png` per rung.
use radcast::accel::Accel;
use radcast::imaging::{compare, read_image, write_image};
use radcast::radiosity::{Quality, Solver};
use radcast::render::flat::Flat;
use radcast::render::{CameraRig, Renderer};
use radcast::scene::Scene;
use std::path::{Path, PathBuf};
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut uneven = true;
    if let Some(i) = args.iter().position(|a| a == "--uneven") {
        uneven = args.get(i + 1).map(String::as_str) != Some("off");
        args.drain(i..(i + 2).min(args.len()));
    }
    let mut disc: Option<(f32, f32, f32)> = None;
    if let Some(i) = args.iter().position(|a| a == "--disc") {
        let v: Vec<f32> = args
            .get(i + 1)
            .map(|s| s.split(',').filter_map(|x| x.parse().ok()).collect())
            .unwrap_or_default();
        anyhow::ensure!(v.len() == 3, "--disc takes X,Z,R");
        disc = Some((v[0], v[1], v[2]));
        args.drain(i..i + 2);
    }
    let [scene_path, ref_path, out_dir, phis @ ..] = args.as_slice() else {
        anyhow::bail!("usage: phi_ct_ladder SCENE REF.exr OUT_DIR [--uneven off] PHI...");
    };
    let scene = Scene::load(Path::new(scene_path))?;
    let reference = read_image(Path::new(ref_path))?;
    let out = PathBuf::from(out_dir);
    std::fs::create_dir_all(&out)?;
    let accel = Accel::build(&scene);
    let rig = CameraRig::new(&scene.camera, reference.width, reference.height);
    // Pixels of the region: first hit diffuse and inside the disc.
    let mask: Vec<bool> = (0..reference.height)
        .flat_map(|y| (0..reference.width).map(move |x| (x, y)))
        .map(|(x, y)| {
            let Some((cx, cz, r)) = disc else {
                return false;
            };
            let ray = rig.ray(glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5));
            accel.intersect(&ray, f32::INFINITY).is_some_and(|h| {
                let p = h.hit.point;
                !scene.material_of(h.object).is_non_diffuse()
                    && (p.x - cx).powi(2) + (p.z - cz).powi(2) < r * r
            })
        })
        .collect();
    let region_rel_mse = |img: &radcast::imaging::Image| {
        let (mut sum, mut n) = (0.0f64, 0usize);
        for y in 0..img.height {
            for x in 0..img.width {
                if mask[(y * img.width + x) as usize] {
                    let (a, b) = (img.get(x, y), reference.get(x, y));
                    for k in 0..3 {
                        let d = (a[k] - b[k]) as f64;
                        sum += d * d / ((b[k] as f64).powi(2) + 1e-2);
                    }
                    n += 3;
                }
            }
        }
        sum / n.max(1) as f64
    };
    println!("| phi_ct | particles held | shot | solve s | particles s (shoot / place) | leaves | relMSE | RMSE | region relMSE |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for phi in phis {
        let phi: f32 = phi.parse()?;
        let mut params = Quality::Default.params(&scene);
        params.phi_ct = phi;
        params.uneven_split = uneven;
        let t = Instant::now();
        let mut solver = Solver::new(&scene, params).ok_or(anyhow::anyhow!("no objects"))?;
        solver.solve(|_| {});
        let secs = t.elapsed().as_secs_f64();
        let snap = solver.snapshot();
        let img = Flat {
            snapshot: &snap,
            strata: 2,
        }
        .render(&scene, &accel, &rig)
        .0;
        write_image(
            &img,
            &out.join(format!("flat-{phi:e}.png")),
            scene.camera.exposure,
        )?;
        let c = compare(&reference, &img).ok_or(anyhow::anyhow!("image sizes differ"))?;
        let st = solver.stats();
        let p = st.particles.unwrap_or_default();
        println!(
            "| {phi:e} | {} | {} | {secs:.2} | {:.2} ({:.2} / {:.2}) | {} | {:.3e} | {:.3e} | {:.3e} |",
            p.held,
            p.emitted_surface_surface + p.emitted_cluster_surface + p.emitted_cluster_cluster,
            p.time,
            p.time_shoot,
            p.time_place,
            st.leaves,
            c.rel_mse,
            c.rmse,
            region_rel_mse(&img),
        );
    }
    Ok(())
}
