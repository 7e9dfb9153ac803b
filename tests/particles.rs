//! Particles along links (issue 4): known answers for the light that non-diffuse surfaces
//! send on, and the bookkeeping that must count nothing twice and lose nothing.

use glam::{Vec2, Vec3};
use radcast::radiosity::{Quality, Solver, SolverParams};
use radcast::scene::{fixtures, ObjectId, Scene};
use radcast::{luminance, Rgb};

fn solve(scene: &Scene, params: SolverParams) -> Solver<'_> {
    let mut s = Solver::new(scene, params).expect("scene has objects");
    s.solve(|_| {});
    s
}

/// Irradiance at the ceiling point `(x, h_c, z)` of [`fixtures::mirror_under_light`] from
/// the light's mirror image, by a midpoint rule over the image (`n x n` cells), with the real
/// light's shadow.
fn image_irradiance(x: f32, z: f32, n: usize) -> f64 {
    let (a, h, le) = fixtures::MIRROR_LIGHT;
    let (_, hc) = fixtures::MIRROR_CEILING;
    let c = Vec3::new(x, hc, z).as_dvec3();
    let (a, h) = (a as f64, h as f64);
    let cell = 2.0 * a / n as f64;
    // Where the segment from the image (y = -h) to the ceiling crosses the light's plane.
    let t = 2.0 * h / (hc as f64 + h);
    let mut e = 0.0;
    for j in 0..n {
        for i in 0..n {
            let v = glam::DVec3::new(
                -a + (i as f64 + 0.5) * cell,
                -h,
                -a + (j as f64 + 0.5) * cell,
            );
            let d = c - v;
            let p = v + d * t;
            if p.x.abs() <= a && p.z.abs() <= a {
                continue;
            }
            let d2 = d.length_squared();
            let cos = d.y / d2.sqrt();
            e += le as f64 * cos * cos / d2 * cell * cell;
        }
    }
    e
}

/// The ceiling's irradiance over a 4 x 4 grid of cells against the light's mirror image
/// (shadow included), within 3%. Measured: worst cell 1.6%.
#[test]
fn a_mirror_images_a_light_onto_the_ceiling() {
    let scene = fixtures::mirror_under_light();
    // About 200 k particles a pass (the light's whole power reaches the mirror).
    let params = SolverParams {
        phi_ct: 5e-6,
        ..Quality::Default.params(&scene)
    };
    let s = solve(&scene, params);
    assert!(s.stats().particles.is_some_and(|p| p.power_stored > 0.0));
    let ceiling = ObjectId(2);
    let shape = &scene.objects[2].shape;
    let h = s.hierarchy();
    let (c, hc) = fixtures::MIRROR_CEILING;
    let cells = 4;
    let k = 8;
    let size = 2.0 * c / cells as f32;
    let mut worst = 0.0f64;
    for cj in 0..cells {
        for ci in 0..cells {
            let (mut got, mut want) = (0.0f64, 0.0f64);
            for j in 0..k {
                for i in 0..k {
                    let x = -c + (ci as f32 + (i as f32 + 0.5) / k as f32) * size;
                    let z = -c + (cj as f32 + (j as f32 + 0.5) / k as f32) * size;
                    let uv = shape.uv_of(Vec3::new(x, hc, z));
                    let leaf = h.leaf_at(ceiling, uv);
                    got += s.irradiance(leaf)[0].x as f64;
                    want += image_irradiance(x, z, 48);
                }
            }
            let err = got / want - 1.0;
            worst = worst.max(err.abs());
        }
    }
    eprintln!("worst {:.2}%", 100.0 * worst);
    assert!(worst < 0.03, "worst cell {:.2}% off", 100.0 * worst);
}

/// A furnace (the inside of a sphere emitting E, reflectance rho) holding a lossless smooth
/// glass sphere and a perfect mirror sphere: a uniform radiance field stays uniform through
/// them, so every leaf of the furnace still has B = E / (1 - rho), and no power may be lost
/// or created on the way through the particles.
///
/// Measured at default quality: mean -0.53%, worst leaf 3.6% (the visibility of the links
/// the spheres block, and placed particles spread evenly over their element). The mean
/// does not come from visibility noise: with the error of every link's rays ten times
/// tighter (64x the rays) it is -0.55%; one fixed batch of 8 rays a link gave -0.2%, an
/// error that happened to cancel part of it. Without particles: mean -7.2%, worst -17%.
#[test]
fn lossless_specular_spheres_leave_a_furnace_uniform() {
    let rho = 0.5;
    let scene = fixtures::furnace_with_lossless_spheres(1.0, rho, 16);
    let params = Quality::Default.params(&scene);
    let s = solve(&scene, params);
    assert!(s.stats().particles.is_some_and(|p| p.power_stored > 0.0));
    let h = s.hierarchy();
    // Radiosity (W/m^2), pi times the radiance.
    let want = std::f32::consts::PI / (1.0 - rho);
    let mut worst = 0.0f32;
    let mut mean = (0.0f64, 0.0f64);
    for leaf in h.leaves_under(h.object_node(ObjectId(0))) {
        let b = s.radiosity(leaf)[1].x; // the inside
        worst = worst.max((b / want - 1.0).abs());
        let a = h.node(leaf).area as f64;
        mean.0 += b as f64 * a;
        mean.1 += a;
    }
    let mean = mean.0 / mean.1 / want as f64 - 1.0;
    eprintln!(
        "worst leaf {:.2}%, mean {:+.3}%",
        100.0 * worst,
        100.0 * mean
    );
    assert!(worst < 0.05, "worst leaf {:.2}% off", 100.0 * worst);
    assert!(mean.abs() < 0.007, "mean {:.3}% off", 100.0 * mean);
}

/// The caustic region of `scenes/cornell-glass.toml`: the floor disc under the glass sphere
/// (centre (170, 95, 190), radius 95) where the light refracted through it lands, centred on
/// the line from the light's centre through the sphere's centre.
const CAUSTIC: (Vec2, f32) = (Vec2::new(147.0, 171.0), 95.0);

/// Points of the caustic disc on a stratified `k x k` grid (those inside the disc).
fn caustic_points(k: usize) -> Vec<Vec3> {
    let (c, r) = CAUSTIC;
    let mut out = Vec::new();
    for j in 0..k {
        for i in 0..k {
            let x = -r + 2.0 * r * (i as f32 + 0.5) / k as f32;
            let z = -r + 2.0 * r * (j as f32 + 0.5) / k as f32;
            if x * x + z * z <= r * r {
                out.push(Vec3::new(c.x + x, 0.0, c.y + z));
            }
        }
    }
    out
}

/// Power (luminance W) that reaches the caustic disc through specular or transmissive
/// surfaces, by the reference path tracer: at points of the disc, cosine-sampled directions
/// whose first hit is non-diffuse carry the radiance the path tracer finds along them.
fn caustic_power_reference(scene: &Scene, paths_per_point: u32) -> f64 {
    use radcast::accel::Accel;
    use radcast::geometry::{offset_origin, Ray};
    use radcast::render::reference::{ReferenceParams, ReferenceStats, Tracer};
    use radcast::sampling::{cosine_hemisphere, frame, Rng};
    use rayon::prelude::*;
    let accel = Accel::build(scene);
    let tracer = Tracer::new(scene, &accel, ReferenceParams::default());
    let pts = caustic_points(64);
    let sum: f64 = pts
        .par_iter()
        .enumerate()
        .map(|(i, &p)| {
            let mut rng = Rng::new(11, i as u64);
            let mut st = ReferenceStats::default();
            let (t, b) = frame(Vec3::Y);
            let mut acc = 0.0f64;
            for _ in 0..paths_per_point {
                let l = cosine_hemisphere(rng.next_vec2());
                let d = t * l.x + b * l.y + Vec3::Y * l.z;
                let ray = Ray::new(offset_origin(p, 1e-3, Vec3::Y, d), d);
                let Some(h) = accel.intersect(&ray, f32::INFINITY) else {
                    continue;
                };
                if scene.material_of(h.object).is_non_diffuse() {
                    acc += luminance(tracer.radiance(ray, &mut rng, &mut st)) as f64;
                }
            }
            acc / paths_per_point as f64
        })
        .sum();
    let (_, r) = CAUSTIC;
    // E = pi * mean radiance under cosine sampling; power = mean E * area.
    std::f64::consts::PI * sum / pts.len() as f64 * (std::f64::consts::PI * (r * r) as f64)
}

/// The same power in the solution: the floor's particle irradiance over the disc.
fn caustic_power_solver(scene: &Scene, s: &Solver) -> f64 {
    let floor = ObjectId(1);
    let shape = &scene.objects[1].shape;
    let side = if shape.at_uv(Vec2::splat(0.5)).normal.y > 0.0 {
        0
    } else {
        1
    };
    let h = s.hierarchy();
    let pts = caustic_points(128);
    let sum: f64 = pts
        .iter()
        .map(|&p| {
            let leaf = h.leaf_at(floor, shape.uv_of(p));
            luminance(s.particle_irradiance(leaf)[side]) as f64
        })
        .sum();
    let (_, r) = CAUSTIC;
    sum / pts.len() as f64 * (std::f64::consts::PI * (r * r) as f64)
}

/// The power the glass sphere (and the mirror sphere) send onto the caustic disc, against
/// the reference path tracer, within 5%. Measured: -1.4% at default quality (19.6 kW
/// against 19.9 kW); particles and links agree on the power reaching the spheres to 0.4%.
#[test]
fn the_glass_sphere_caustic_carries_the_path_tracers_power() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/cornell-glass.toml");
    let scene = Scene::load(std::path::Path::new(path)).expect("bundled scene loads");
    let s = solve(&scene, Quality::Default.params(&scene));
    let got = caustic_power_solver(&scene, &s);
    // 512 paths at each of 3,200 points: the path tracer is within about 0.5% of its
    // 1,024-path value (20.0 kW).
    let want = caustic_power_reference(&scene, 512);
    let err = got / want - 1.0;
    eprintln!(
        "caustic power: solver {got:.1} W, path tracer {want:.1} W ({:+.2}%)",
        100.0 * err
    );
    assert!(err.abs() < 0.05, "caustic power {:+.2}% off", 100.0 * err);
    // What the links bring to the spheres, the particles carry on.
    let st = s.stats().particles.expect("glass is non-diffuse");
    let balance = st.power_arriving / st.power_arriving_links - 1.0;
    eprintln!(
        "particles {:.1} W, links {:.1} W",
        st.power_arriving, st.power_arriving_links
    );
    assert!(
        balance.abs() < 0.01,
        "particles carry {:+.2}% of the links' power",
        100.0 * balance
    );
}

/// The largest non-diffuse albedo of a scene's materials (exact for smooth lobes).
fn max_albedo(scene: &Scene) -> f64 {
    scene
        .materials
        .iter()
        .map(|m| m.non_diffuse_albedo_bound().max_element() as f64)
        .fold(0.0, f64::max)
}

/// The power particles deposit (where they end, escape included) never exceeds what arrives
/// at the non-diffuse receivers times their albedo.
#[test]
fn particles_never_deposit_more_than_the_specular_albedo_lets_through() {
    let ring = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/ring.toml");
    let scenes = [
        Scene::load(std::path::Path::new(ring)).expect("bundled scene loads"),
        fixtures::mirror_under_light(),
        fixtures::furnace_with_lossless_spheres(1.0, 0.5, 16),
    ];
    for scene in &scenes {
        let s = solve(scene, Quality::Draft.params(scene));
        let st = s
            .stats()
            .particles
            .expect("the scene has non-diffuse objects");
        let albedo = max_albedo(scene);
        eprintln!(
            "ended {:.4} W, arriving {:.4} W (links {:.4} W), albedo {albedo}",
            st.power_ended, st.power_arriving, st.power_arriving_links
        );
        assert!(st.power_arriving > 0.0 && st.power_ended > 0.0);
        assert!(st.power_ended <= albedo * st.power_arriving * (1.0 + 1e-4));
        assert_eq!(st.capped, 0);
    }
}

/// A scene without non-diffuse surfaces shoots nothing and spends nothing on particles.
#[test]
fn a_diffuse_scene_pays_nothing_for_particles() {
    let scene = fixtures::furnace_box(1.0, 0.5, false);
    let s = solve(&scene, Quality::Draft.params(&scene));
    assert!(s.stats().particles.is_none());
    assert_eq!(s.stats().time.particles, 0.0);
}

/// Same seed, same result, whatever the thread count.
#[test]
fn particles_are_deterministic_across_thread_counts() {
    let scene = fixtures::furnace_with_lossless_spheres(1.0, 0.5, 16);
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        pool.install(|| {
            let s = solve(&scene, Quality::Draft.params(&scene));
            let h = s.hierarchy();
            let b: Vec<[Rgb; 2]> = (0..h.len())
                .map(|i| s.radiosity(radcast::radiosity::NodeId(i as u32)))
                .collect();
            (b, s.stats().particles.map(|p| (p.held, p.stored)))
        })
    };
    let (a, b) = (run(1), run(2));
    assert!(a.1.is_some_and(|(held, _)| held > 0));
    assert_eq!(a, b);
}
