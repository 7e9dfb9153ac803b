//! The HRC solver against known answers: analytic form factors, furnaces, energy balance,
//! visibility bookkeeping, snapshots.
use glam::{Vec2, Vec3};
use radcast::geometry::{Disc, Quad, Shape};
use radcast::material::Material;
use radcast::radiosity::formfactor::analytic;
use radcast::radiosity::hierarchy::Kind;
use radcast::radiosity::transfer::Quadrature;
use radcast::radiosity::{DirectLight, Quality, SnapshotSlot, Solver, SolverParams};
use radcast::scene::{fixtures, Camera, MaterialId, Object, ObjectId, Scene};
use radcast::Rgb;
use std::f32::consts::PI;
use std::sync::Arc;

fn fine(eps: f32, min_area: f32) -> SolverParams {
    SolverParams {
        eps,
        min_area,
        // No splits below the minimum area and one batch of visibility rays: the known
        // answers below hold fixed settings (the tests of the shadow floor and of the
        // adaptive rays set their own).
        guard_area: min_area,
        shadow: 0.1,
        quadrature: Quadrature {
            element: 4,
            cluster: 2,
        },
        visibility_rays: 16,
        visibility_max_rays: 16,
        visibility_tolerance: 0.05,
        tolerance: 1e-6,
        max_iterations: 400,
        multigrid_levels: 2,
        misfit: 0.01,
        phi_ct: 2e-6,
        particle_passes: 4,
        uneven_split: true,
        smoothing: 0,
        seed: 7,
        direct: DirectLight::Auto,
        memory_limit: radcast::radiosity::solver::DEFAULT_MEMORY_LIMIT,
    }
}

fn camera() -> Camera {
    Camera {
        eye: Vec3::new(0.0, 0.0, 5.0),
        target: Vec3::ZERO,
        up: Vec3::Y,
        vfov: 40.0,
        width: 16,
        height: 16,
        exposure: 1.0,
    }
}

/// A scene of a black receiver (object 0) and a source emitting radiosity 1 from its front
/// (object 1); nothing reflects, so the receiver's irradiance is the form factor.
fn pair(receiver: Shape, source: Shape) -> Scene {
    let black = Material::diffuse("black", Rgb::ZERO).unwrap();
    let light = Material::emitter("light", Rgb::splat(1.0 / PI)).unwrap();
    Scene {
        camera: camera(),
        materials: vec![black, light],
        objects: vec![
            Object {
                shape: receiver,
                material: MaterialId(0),
                name: None,
            },
            Object {
                shape: source,
                material: MaterialId(1),
                name: None,
            },
        ],
        warnings: vec![],
    }
}

fn form_factor_of(scene: &Scene, params: SolverParams) -> f64 {
    let mut s = Solver::new(scene, params).unwrap();
    s.solve(|_| {});
    s.hierarchy().validate(scene).unwrap();
    let i = s.mean_irradiance(ObjectId(0));
    // The receiver faces the source with its front.
    assert!(i[1].max_element() < 1e-6, "back side lit: {i:?}");
    i[0].x as f64
}

fn assert_close(got: f64, want: f64, rel: f64, what: &str) {
    let err = (got - want).abs() / want;
    assert!(
        err <= rel,
        "{what}: got {got}, want {want} (error {err:.2e})"
    );
}

#[test]
fn parallel_coaxial_squares() {
    for d in [0.25f32, 1.0, 3.0] {
        let r = Shape::Quad(Quad::new(Vec3::ZERO, Vec3::X, Vec3::Y).unwrap());
        let s = Shape::Quad(Quad::new(Vec3::new(0.0, 0.0, d), Vec3::Y, Vec3::X).unwrap());
        let f = form_factor_of(&pair(r, s), fine(1e-5, 1e-4));
        assert_close(
            f,
            analytic::parallel_rectangles(1.0, 1.0, d as f64),
            0.01,
            &format!("squares at {d}"),
        );
    }
}

#[test]
fn perpendicular_rectangles_sharing_an_edge() {
    for (w, l, h) in [(1.0f32, 1.0f32, 1.0f32), (2.0, 0.5, 1.5)] {
        // Receiver [0,w]x[0,l] in z = 0 facing +z; source [0,w] x {0} x [0,h] facing +y.
        let r = Shape::Quad(Quad::new(Vec3::ZERO, Vec3::X * w, Vec3::Y * l).unwrap());
        let s = Shape::Quad(Quad::new(Vec3::ZERO, Vec3::Z * h, Vec3::X * w).unwrap());
        let f = form_factor_of(&pair(r, s), fine(1e-5, 1e-4));
        let want = analytic::perpendicular_rectangles(h as f64, l as f64, w as f64);
        assert_close(f, want, 0.01, &format!("rectangles {w} {l} {h}"));
    }
}

#[test]
fn coaxial_discs() {
    for (r1, r2, d) in [(1.0f32, 1.0f32, 1.0f32), (0.5, 1.0, 0.5)] {
        let r = Shape::Disc(Disc::new(Vec3::ZERO, Vec3::Z, r1, 0.0).unwrap());
        let s = Shape::Disc(Disc::new(Vec3::new(0.0, 0.0, d), Vec3::NEG_Z, r2, 0.0).unwrap());
        let f = form_factor_of(&pair(r, s), fine(1e-5, 1e-4));
        let want = analytic::coaxial_discs(r1 as f64, r2 as f64, d as f64);
        assert_close(f, want, 0.01, &format!("discs {r1} {r2} {d}"));
    }
}

/// Solves a furnace; returns the worst relative error over the leaf sides that see the
/// inside, the relative energy imbalance `|emitted - absorbed| / emitted`, and the stats.
fn furnace(
    scene: &Scene,
    rho: f32,
    params: SolverParams,
) -> (f32, f64, radcast::radiosity::SolveStats) {
    let mut s = Solver::new(scene, params).unwrap();
    s.solve(|_| {});
    s.hierarchy().validate(scene).unwrap();
    let want = PI / (1.0 - rho);
    let h = s.hierarchy();
    let mut worst = 0.0f32;
    for (i, node) in h.nodes().iter().enumerate() {
        let Kind::Element { object, .. } = node.kind else {
            continue;
        };
        if !node.is_leaf() {
            continue;
        }
        let mat = &scene.materials[scene.objects[object.0 as usize].material.0 as usize];
        let b = s.radiosity(radcast::radiosity::NodeId(i as u32));
        // Walls and spheres see the inside with their front; two-sided quads with both.
        let sides: &[usize] = if mat.two_sided_emission {
            &[0, 1]
        } else {
            &[0]
        };
        for &side in sides {
            worst = worst.max((b[side].x - want).abs() / want);
        }
    }
    let st = s.stats().clone();
    let e = st.energy;
    ((worst), (e.emitted - e.absorbed).abs() / e.emitted, st)
}

#[test]
fn furnace_box_of_quads() {
    // Every element within 0.5% for rho 0.5 and 0.9; energy within 0.1% at rho 0.5 (at rho
    // 0.9 the imbalance of these settings is 0.17%: multiple bounces amplify form factor
    // errors by 1 / (1 - rho)).
    for (rho, energy_tol) in [(0.5, 1e-3), (0.9, 2.5e-3)] {
        let scene = fixtures::furnace_box(1.0, rho, false);
        let (worst, energy, st) = furnace(&scene, rho, fine(1e-4, 1e-3));
        assert!(worst <= 0.005, "worst leaf error {worst:.2e} (rho {rho})");
        assert!(
            energy <= energy_tol,
            "energy imbalance {energy:.2e} (rho {rho})"
        );
        // Nothing occludes anything in an empty box: not a single visibility ray.
        assert_eq!(st.visibility_rays, 0);
        assert!(st.visibility_rays_saved > 0);
    }
}

/// The target for a cluttered furnace (27 spheres and 8 two-sided quads a few radii
/// apart, so that clusters, shafts and visibility all take part): every leaf within 0.5% of
/// E/(1 - rho), energy within 0.1%, at fine settings. What remains at these settings is
/// visibility noise (4,096 rays a link; at 2,048 rays the worst leaf is 0.6-0.7% off).
fn clutter_target(rho: f32) {
    let scene = fixtures::furnace_box(1.0, rho, true);
    let params = SolverParams {
        visibility_rays: 4096,
        misfit: 0.003,
        ..fine(5e-4, 5e-4)
    };
    let (worst, energy, st) = furnace(&scene, rho, params);
    eprintln!(
        "rho {rho}: worst leaf {worst:.2e}, energy {energy:.2e}, {} links",
        st.links.total
    );
    assert!(worst <= 0.005, "worst leaf error {worst:.2e} (rho {rho})");
    assert!(energy <= 1e-3, "energy imbalance {energy:.2e} (rho {rho})");
}

/// Measured: worst leaf 0.42%, energy 2.6e-4 (162 k links); about a minute.
#[test]
fn furnace_box_with_clutter_meets_the_target_at_rho_half() {
    clutter_target(0.5);
}

/// Measured: worst leaf 0.48%, energy 5.4e-4 (344 k links: the bounces at rho 0.9 refine
/// twice as many). The suite's slowest test, about two minutes.
#[test]
fn furnace_box_with_clutter_meets_the_target_at_rho_0_9() {
    clutter_target(0.9);
}

#[test]
fn furnace_box_with_clutter_exercises_clusters_and_visibility() {
    let scene = fixtures::furnace_box(1.0, 0.5, true);
    // Coarse: links between clusters survive (at fine settings every cluster end among
    // this clutter is partly blocked, and such links are split down to surfaces).
    let (_, _, st) = furnace(&scene, 0.5, fine(4e-3, 4e-3));
    assert!(st.links.cluster_surface > 0, "{:?}", st.links);
    let params = SolverParams {
        visibility_rays: 64,
        ..fine(1e-3, 1e-3)
    };
    let (worst, energy, st) = furnace(&scene, 0.5, params);
    assert!(st.visibility_rays > 0);
    assert!(st.links.partially_visible > 0 && st.links.fully_visible > 0);
    // What the solver achieves today with 64 rays a link: 2.6% (visibility noise) and 2e-4
    // (the tests above hold the target). Biased visibility (a kernel-weighted ratio
    // at one ray per point, or clipped estimates) made the small objects 10-15% dark or the
    // furnace 2% bright, and full-turn rings on the spheres with no edge check left their
    // poles 3-5% dark: these bounds catch that coming back.
    assert!(worst < 0.04, "worst leaf error {worst:.2e}");
    assert!(energy < 0.002, "energy imbalance {energy:.2e}");
}

#[test]
fn snapshot_lookup_matches_the_leaves_and_crosses_threads() {
    let scene = fixtures::furnace_box(1.0, 0.5, true);
    let mut s = Solver::new(&scene, Quality::Draft.params(&scene)).unwrap();
    let slot = Arc::new(SnapshotSlot::new());
    let reader = {
        let slot = Arc::clone(&slot);
        std::thread::spawn(move || {
            let mut last = 0;
            for _ in 0..10_000 {
                if let Some(snap) = slot.latest() {
                    assert!(snap.epoch() >= last, "epochs never go back");
                    last = snap.epoch();
                }
                std::thread::yield_now();
            }
            last
        })
    };
    let mut epochs = Vec::new();
    s.solve(|_| {});
    for _ in 0..3 {
        let snap = Arc::new(s.snapshot());
        epochs.push(snap.epoch());
        slot.publish(snap);
        s.iterate(s.params().eps);
    }
    assert_eq!(epochs, vec![1, 2, 3]);
    reader.join().unwrap();
    let snap = s.snapshot();
    for o in 0..scene.objects.len() as u32 {
        for k in 0..20 {
            let uv = Vec2::new((k as f32 * 0.618).fract(), (k as f32 * 0.382 + 0.1).fract());
            let b = s.leaf_radiosity(ObjectId(o), uv);
            for (side, bs) in b.iter().enumerate() {
                let l = snap.radiance(ObjectId(o), side, uv);
                assert!((l - *bs / PI).abs().max_element() <= 1e-6 * (1.0 + l.max_element()));
            }
        }
    }
}

#[test]
fn solving_is_deterministic() {
    let scene = fixtures::furnace_box(1.0, 0.5, true);
    let run = || {
        let mut s = Solver::new(&scene, Quality::Draft.params(&scene)).unwrap();
        s.solve(|_| {});
        let snap = s.snapshot();
        (0..scene.objects.len() as u32)
            .map(|o| snap.radiance(ObjectId(o), 0, Vec2::new(0.3, 0.7)))
            .collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

#[test]
fn every_bundled_scene_solves_to_a_finite_flat_image() {
    use radcast::accel::Accel;
    use radcast::render::flat::Flat;
    use radcast::render::{CameraRig, Renderer};
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let scene = Scene::load(&path).unwrap();
        let mut s = Solver::new(&scene, Quality::Draft.params(&scene)).unwrap();
        let st = s.solve(|_| {}).clone();
        assert!(st.converged, "{}: not converged", path.display());
        let e = st.energy;
        assert!(e.emitted.is_finite() && e.absorbed.is_finite() && e.escaped.is_finite());
        assert!(
            e.escaped >= -1e-3 * e.emitted,
            "{}: light created: {e:?}",
            path.display()
        );
        let snap = s.snapshot();
        let img = Flat {
            snapshot: &snap,
            strata: 1,
        }
        .render(
            &scene,
            &Accel::build(&scene),
            &CameraRig::new(&scene.camera, 24, 16),
        )
        .0;
        assert!(img.is_finite(), "{}", path.display());
        assert!(img.mean().max_element() > 0.0, "{}: black", path.display());
        n += 1;
    }
    assert!(n >= 4, "found only {n} scenes");
}

fn object(shape: Shape, material: u32) -> Object {
    Object {
        shape,
        material: MaterialId(material),
        name: None,
    }
}

fn quad(o: Vec3, u: Vec3, v: Vec3) -> Shape {
    Shape::Quad(Quad::new(o, u, v).unwrap())
}

/// A black 20 x 20 floor (object 0) under a 0.5 x 0.5 light at height 6 (object 1) and a
/// 0.6 x 0.6 black square at height 1 over the origin (object 2): its umbra on the floor is
/// the square of side 0.5 about the origin, where the irradiance is exactly 0. The room's
/// size, not the light, used to set the element size: 0.625 wide, larger than the umbra.
fn small_shadow() -> Scene {
    let black = Material::diffuse("black", Rgb::ZERO).unwrap();
    let light = Material::emitter("light", Rgb::splat(10.0)).unwrap();
    Scene {
        camera: camera(),
        materials: vec![black, light],
        objects: vec![
            object(
                quad(Vec3::new(-10.0, 0.0, -10.0), Vec3::Z * 20.0, Vec3::X * 20.0),
                0,
            ),
            object(
                quad(Vec3::new(-0.25, 6.0, -0.25), Vec3::X * 0.5, Vec3::Z * 0.5),
                1,
            ),
            object(
                quad(Vec3::new(-0.3, 1.0, -0.3), Vec3::Z * 0.6, Vec3::X * 0.6),
                0,
            ),
        ],
        warnings: vec![],
    }
}

/// The floor's leaf irradiance (front) at world point `(x, 0, z)`.
fn floor_irradiance(s: &Solver, x: f32, z: f32) -> f32 {
    // The floor's (u, v) run along z and x from (-10, -10).
    let uv = Vec2::new((z + 10.0) / 20.0, (x + 10.0) / 20.0);
    let leaf = s.hierarchy().leaf_at(ObjectId(0), uv);
    s.irradiance(leaf)[0].x
}

#[test]
fn a_small_blocker_in_a_large_room_casts_its_umbra_at_the_default_preset() {
    let scene = small_shadow();
    let params = Quality::Default.params(&scene);
    let mut s = Solver::new(&scene, params).unwrap();
    s.solve(|_| {});
    let lit = floor_irradiance(&s, 2.0, 0.0);
    assert!(lit > 0.0);
    // Inside the umbra, a quarter of its width from its centre (the leaves at the centre
    // touch the element boundaries at 0), and just outside the penumbra.
    for (x, z) in [(0.1, 0.1), (-0.1, 0.1), (0.1, -0.1), (-0.1, -0.1)] {
        let dark = floor_irradiance(&s, x, z);
        assert!(
            dark < 0.05 * lit,
            "umbra at ({x}, {z}): {dark} against {lit} in the open"
        );
    }
    for (x, z) in [(0.45, 0.0), (0.0, -0.45)] {
        let open = floor_irradiance(&s, x, z);
        assert!(
            open > 0.8 * lit,
            "outside the penumbra at ({x}, {z}): {open} against {lit}"
        );
    }
    assert_eq!(s.stats().guard_bound, 0, "the guard should not bind here");
    // Leaves below the preset's minimum area exist, and only near the shadow.
    let h = s.hierarchy();
    let small: Vec<_> = h
        .leaves_under(h.object_node(ObjectId(0)))
        .into_iter()
        .filter(|&l| h.node(l).area < params.min_area)
        .collect();
    assert!(!small.is_empty());
    for l in small {
        let c = h.node(l).bounds.center();
        assert!(
            c.x.abs() < 1.5 && c.z.abs() < 1.5,
            "a small leaf far from the shadow at {c}"
        );
    }
}

#[test]
fn the_guard_floor_stops_shadow_refinement_and_says_so() {
    let scene = small_shadow();
    let base = Quality::Default.params(&scene);
    let params = SolverParams {
        guard_area: base.min_area * 0.5,
        ..base
    };
    let mut s = Solver::new(&scene, params).unwrap();
    s.solve(|_| {});
    assert!(s.stats().guard_bound > 0, "{:?}", s.stats().guard_bound);
    let h = s.hierarchy();
    for l in h.leaves_under(h.object_node(ObjectId(0))) {
        assert!(h.node(l).area >= params.guard_area);
    }
}

/// Two 3 x 2 x 2 rooms side by side (x in [-3, 0] and [0, 3]), a 0.1-thick wall between
/// them without a door, the floor, the ceiling and the front and back walls each one quad
/// under or through the wall, as modellers build rooms; a light on room A's ceiling.
/// Known answer: room B receives no light at all.
fn sealed_rooms() -> Scene {
    let grey = Material::diffuse("grey", Rgb::splat(0.5)).unwrap();
    let light = Material::emitter("light", Rgb::splat(5.0)).unwrap();
    let (x, y, z) = (Vec3::X, Vec3::Y, Vec3::Z);
    let lo = Vec3::new(-3.0, 0.0, 0.0);
    let mut objects = vec![
        // Floor, ceiling, back (z = 0) and front (z = 2), facing in, through both rooms.
        object(quad(lo, z * 2.0, x * 6.0), 0),
        object(quad(lo + y * 2.0, x * 6.0, z * 2.0), 0),
        object(quad(lo, x * 6.0, y * 2.0), 0),
        object(quad(lo + z * 2.0, y * 2.0, x * 6.0), 0),
        // The end walls.
        object(quad(lo, y * 2.0, z * 2.0), 0),
        object(quad(Vec3::new(3.0, 0.0, 0.0), z * 2.0, y * 2.0), 0),
        // The shared wall's two faces, facing each room.
        object(quad(Vec3::new(-0.05, 0.0, 0.0), z * 2.0, y * 2.0), 0),
        object(quad(Vec3::new(0.05, 0.0, 0.0), y * 2.0, z * 2.0), 0),
    ];
    // The light, facing down just below room A's ceiling.
    objects.push(object(
        quad(Vec3::new(-2.0, 1.99, 0.7), z * 0.6, x * 0.6),
        1,
    ));
    Scene {
        camera: camera(),
        materials: vec![grey, light],
        objects,
        warnings: vec![],
    }
}

#[test]
fn no_light_leaks_under_a_wall_into_a_sealed_room() {
    let scene = sealed_rooms();
    let mut s = Solver::new(&scene, Quality::Default.params(&scene)).unwrap();
    s.solve(|_| {});
    let h = s.hierarchy();
    let (mut lit_a, mut area_a, mut worst_b) = (0.0f64, 0.0f64, 0.0f32);
    for i in 0..8 {
        for l in h.leaves_under(h.object_node(ObjectId(i))) {
            let n = h.node(l);
            let b = s.radiosity(l)[0].x;
            if n.bounds.max.x <= -0.05 {
                lit_a += (b * n.area) as f64;
                area_a += n.area as f64;
            } else if n.bounds.min.x >= 0.05 {
                worst_b = worst_b.max(b);
            }
        }
    }
    let mean_a = (lit_a / area_a) as f32;
    assert!(mean_a > 0.0);
    assert!(
        worst_b < 0.01 * mean_a,
        "room B's brightest leaf {worst_b} against room A's mean {mean_a}"
    );
}

/// The accuracy suite's cluttered furnace (40 spheres and 25 boxes, every surface diffuse 0.5
/// emitting 1) at the default preset, adaptive visibility and all: every leaf's radiosity
/// must be `2 pi`. Measured: the leaves' area-weighted mean error 0.41%, 99th percentile
/// 2.5%, energy 0.41%; with one batch of rays and the old floor (the fixed count) 0.96%,
/// 3.9% and 1.5%, which these bounds catch. (The final render smooths the leaves: its
/// worst pixel is 2.2% off.)
#[test]
fn the_suites_cluttered_furnace_holds_at_the_default_preset() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes/accuracy/furnace-clutter.toml");
    let scene = Scene::load(&path).unwrap();
    let mut s = Solver::new(&scene, Quality::Default.params(&scene)).unwrap();
    s.solve(|_| {});
    let want = 2.0 * PI;
    let h = s.hierarchy();
    let mut errs: Vec<(f32, f32)> = Vec::new();
    for (i, node) in h.nodes().iter().enumerate() {
        if node.is_cluster() || !node.is_leaf() {
            continue;
        }
        let b = s.radiosity(radcast::radiosity::NodeId(i as u32))[0].x;
        errs.push(((b - want).abs() / want, node.area));
    }
    errs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f32 = errs.iter().map(|e| e.1).sum();
    let mean: f32 = errs.iter().map(|e| e.0 * e.1).sum::<f32>() / total;
    let mut acc = 0.0;
    let p99 = errs
        .iter()
        .find(|e| {
            acc += e.1;
            acc >= 0.99 * total
        })
        .map_or(0.0, |e| e.0);
    let e = s.stats().energy;
    let energy = (e.emitted - e.absorbed).abs() / e.emitted;
    eprintln!(
        "furnace-clutter default: leaf error mean {mean:.2e}, p99 {p99:.2e}, worst {:.2e}; energy {energy:.2e}",
        errs.last().map_or(0.0, |e| e.0)
    );
    assert!(p99 <= 0.03, "p99 leaf error {p99:.2e}");
    assert!(mean <= 0.006, "mean leaf error {mean:.2e}");
    assert!(energy <= 0.007, "energy imbalance {energy:.2e}");
}
