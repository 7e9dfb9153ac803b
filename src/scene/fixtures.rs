//! Small scenes built in code, with known answers: the one place tests, benches and examples
//! take their synthetic scenes from.
use super::{Camera, MaterialId, Object, Scene};
use crate::geometry::{Disc, Quad, Shape, Sphere};
use crate::material::Material;
use crate::Rgb;
use glam::Vec3;

fn camera(eye: Vec3, target: Vec3, vfov: f32, size: u32) -> Camera {
    Camera {
        eye,
        target,
        up: Vec3::Y,
        vfov,
        width: size,
        height: size,
        exposure: 1.0,
    }
}

/// A Lambertian material of reflectance `rho` emitting radiance `le` (front side only).
fn furnace_material(le: f32, rho: f32) -> Material {
    Material::new(
        "furnace",
        Rgb::splat(rho),
        Rgb::ZERO,
        Rgb::ZERO,
        0.0,
        1.0,
        Rgb::splat(le),
    )
    .expect("valid furnace material")
}

/// A closed unit sphere whose inside emits `le` (both sides) with Lambertian reflectance
/// `rho`, seen from its centre. Every pixel's radiance is `le / (1 - rho)`.
pub fn furnace_sphere(le: f32, rho: f32, size: u32) -> Scene {
    let mut m = furnace_material(le, rho);
    m.two_sided_emission = true;
    Scene {
        camera: camera(Vec3::ZERO, Vec3::Z, 90.0, size),
        materials: vec![m],
        objects: vec![Object {
            shape: Shape::Sphere(Sphere::new(Vec3::ZERO, 1.0).expect("valid sphere")),
            material: MaterialId(0),
            name: Some("furnace".into()),
        }],
        warnings: vec![],
    }
}

/// [`furnace_sphere`] with lossless objects inside: a smooth glass sphere (ior 1.5) and a
/// perfect mirror sphere (specular 1). A uniform radiance field stays uniform through lossless
/// smooth scatterers, so every pixel still sees `le / (1 - rho)`.
pub fn furnace_with_lossless_spheres(le: f32, rho: f32, size: u32) -> Scene {
    let mut s = furnace_sphere(le, rho, size);
    s.materials.push(
        Material::new("glass", Rgb::ZERO, Rgb::ZERO, Rgb::ONE, 0.0, 1.5, Rgb::ZERO)
            .expect("valid glass"),
    );
    s.materials
        .push(Material::mirror("mirror", Rgb::ONE).expect("valid mirror"));
    s.objects.push(Object {
        shape: Shape::Sphere(Sphere::new(Vec3::new(0.25, 0.0, 0.5), 0.2).expect("valid sphere")),
        material: MaterialId(1),
        name: Some("glass".into()),
    });
    s.objects.push(Object {
        shape: Shape::Sphere(Sphere::new(Vec3::new(-0.3, 0.1, 0.5), 0.2).expect("valid sphere")),
        material: MaterialId(2),
        name: Some("mirror".into()),
    });
    s
}

/// The light of [`mirror_under_light`]: half-width and height of the square, its radiance.
pub const MIRROR_LIGHT: (f32, f32, f32) = (0.1, 1.0, 100.0);
/// The ceiling of [`mirror_under_light`]: half-width and height.
pub const MIRROR_CEILING: (f32, f32) = (2.0, 2.0);

/// A black square light (half-width and height [`MIRROR_LIGHT`]) facing down at a perfect
/// horizontal mirror `y = 0` (specular 1, 20 x 20), under a black diffuse ceiling
/// ([`MIRROR_CEILING`]) facing down. The light cannot see the ceiling: all its light arrives
/// by the mirror, as if from the light's image in `y = -h` facing up, less the light's own
/// shadow (the segment from the image to a ceiling point crossing the real light).
pub fn mirror_under_light() -> Scene {
    let (a, h, le) = MIRROR_LIGHT;
    let (c, hc) = MIRROR_CEILING;
    let quad = |o: Vec3, u: Vec3, v: Vec3| Shape::Quad(Quad::new(o, u, v).expect("valid quad"));
    let mirror = Material::mirror("mirror", Rgb::ONE).expect("valid mirror");
    let light = Material::emitter("light", Rgb::splat(le)).expect("valid light");
    let ceiling = Material::diffuse("ceiling", Rgb::ZERO).expect("valid ceiling");
    // A horizontal square of half-width `r` at height `y`, centred on the y axis.
    let facing_down = |r: f32, y: f32| {
        quad(
            Vec3::new(-r, y, -r),
            Vec3::X * (2.0 * r),
            Vec3::Z * (2.0 * r),
        )
    };
    let object = |shape, m: u32, name: &str| Object {
        shape,
        material: MaterialId(m),
        name: Some(name.into()),
    };
    Scene {
        camera: camera(
            Vec3::new(0.0, 1.5, -6.0),
            Vec3::new(0.0, 1.0, 0.0),
            50.0,
            64,
        ),
        materials: vec![mirror, light, ceiling],
        objects: vec![
            // u x v = +y (up), -y (down).
            object(
                quad(Vec3::new(-10.0, 0.0, -10.0), Vec3::Z * 20.0, Vec3::X * 20.0),
                0,
                "mirror",
            ),
            object(facing_down(a, h), 1, "light"),
            object(facing_down(c, hc), 2, "ceiling"),
        ],
        warnings: vec![],
    }
}

/// Heights and radii of the lights of [`two_disc_lights`].
pub const TWO_DISC_LIGHTS: [(Vec3, f32, f32); 3] = [
    // (centre, radius, radiance): facing down.
    (Vec3::new(-0.6, 1.0, 0.0), 0.3, 4.0),
    (Vec3::new(0.8, 0.6, 0.3), 0.15, 20.0),
    // Facing up, away from the plane: one-sided, so it must contribute nothing.
    (Vec3::new(0.0, 1.5, -0.5), 0.2, 5.0),
];

/// A Lambertian plane `y = 0` (reflectance 0.5, 4 x 4) under three black disc lights of
/// different power, two facing it and one facing away, seen from above. The radiance of the
/// plane at `x` is `0.5 / pi * sum_lights L * integral(cos cos' / r^2 dA)`, which tests
/// compute by quadrature; nothing else in the scene reflects.
pub fn two_disc_lights(size: u32) -> Scene {
    let plane = Material::diffuse("plane", Rgb::splat(0.5)).expect("valid plane material");
    let mut materials = vec![plane];
    let mut objects = vec![Object {
        shape: Shape::Quad(
            Quad::new(Vec3::new(-2.0, 0.0, 2.0), Vec3::X * 4.0, Vec3::NEG_Z * 4.0)
                .expect("valid plane"),
        ),
        material: MaterialId(0),
        name: Some("plane".into()),
    }];
    for (i, &(c, r, le)) in TWO_DISC_LIGHTS.iter().enumerate() {
        let normal = if i < 2 { Vec3::NEG_Y } else { Vec3::Y };
        materials
            .push(Material::emitter(format!("light{i}"), Rgb::splat(le)).expect("valid light"));
        objects.push(Object {
            shape: Shape::Disc(Disc::new(c, normal, r, 0.0).expect("valid disc")),
            material: MaterialId(i as u32 + 1),
            name: Some(format!("light{i}")),
        });
    }
    Scene {
        camera: Camera {
            eye: Vec3::new(0.0, 3.0, -0.01),
            target: Vec3::ZERO,
            up: Vec3::Z,
            vfov: 50.0,
            width: size,
            height: size,
            exposure: 1.0,
        },
        materials,
        objects,
        warnings: vec![],
    }
}

/// A closed unit cube `[0,1]^3` of six quads facing inwards, every surface emitting `le`
/// with Lambertian reflectance `rho`. With `clutter`, 27 small spheres (emitting from their
/// outside) and 8 small two-sided quads (emitting from both sides) float inside, so that
/// clusters, occlusion and both sides of surfaces take part. Every surface that sees the
/// inside has radiosity `pi le / (1 - rho)` (radiance `le / (1 - rho)`).
pub fn furnace_box(le: f32, rho: f32, clutter: bool) -> Scene {
    let mut m = furnace_material(le, rho);
    let one_sided = m.clone();
    m.two_sided_emission = true;
    m.name = "furnace_two_sided".into();
    let quad = |o: Vec3, u: Vec3, v: Vec3| Shape::Quad(Quad::new(o, u, v).expect("valid quad"));
    let mut objects: Vec<Object> = cube_faces(Vec3::ZERO, 1.0)
        .into_iter()
        .map(|(o, u, v)| Object {
            shape: quad(o, u, v),
            material: MaterialId(0),
            name: None,
        })
        .collect();
    if clutter {
        for i in 0..27 {
            let c = Vec3::new((i % 3) as f32, ((i / 3) % 3) as f32, (i / 9) as f32) * 0.25
                + Vec3::splat(0.25);
            objects.push(Object {
                shape: Shape::Sphere(Sphere::new(c, 0.06).expect("valid sphere")),
                material: MaterialId(0),
                name: None,
            });
        }
        for i in 0..8 {
            let c = Vec3::new((i % 2) as f32, ((i / 2) % 2) as f32, (i / 4) as f32) * 0.25
                + Vec3::splat(0.375);
            let (u, v) = match i % 3 {
                0 => (Vec3::X, Vec3::Y),
                1 => (Vec3::Y, Vec3::Z),
                _ => (Vec3::Z, Vec3::X),
            };
            objects.push(Object {
                shape: quad(c - (u + v) * 0.04, u * 0.08, v * 0.08),
                material: MaterialId(1),
                name: None,
            });
        }
    }
    Scene {
        camera: camera(Vec3::splat(0.5), Vec3::new(0.5, 0.5, 1.0), 90.0, 32),
        materials: vec![one_sided, m],
        objects,
        warnings: vec![],
    }
}

/// The six faces `(origin, u, v)` of the axis-aligned cube at `lo` with side `s`, each with
/// its front (`u x v`) facing into the cube.
pub fn cube_faces(lo: Vec3, s: f32) -> [(Vec3, Vec3, Vec3); 6] {
    let (x, y, z) = (Vec3::X * s, Vec3::Y * s, Vec3::Z * s);
    [
        (lo, x, y),     // z = lo, front +z
        (lo + z, y, x), // z = hi, front -z
        (lo, z, x),     // y = lo, front +y
        (lo + y, x, z), // y = hi, front -y
        (lo, y, z),     // x = lo, front +x
        (lo + x, z, y), // x = hi, front -x
    ]
}

/// A closed room (cube of side 10, diffuse 0.6) lit by a ceiling quad, holding `n` random
/// diffuse spheres (seeded): the scene the solver's scaling is measured on. The spheres'
/// radius shrinks as `n^(-1/3)` so that they fill the same fraction of the room.
pub fn spheres_in_room(n: usize, seed: u64) -> Scene {
    let wall = Material::diffuse("wall", Rgb::splat(0.6)).expect("valid wall");
    let ball = Material::diffuse("ball", Rgb::new(0.7, 0.5, 0.3)).expect("valid ball");
    let light = Material::emitter("light", Rgb::splat(10.0)).expect("valid light");
    let mut objects: Vec<Object> = cube_faces(Vec3::ZERO, 10.0)
        .into_iter()
        .map(|(o, u, v)| Object {
            shape: Shape::Quad(Quad::new(o, u, v).expect("valid wall")),
            material: MaterialId(0),
            name: None,
        })
        .collect();
    // Facing down, just below the ceiling.
    objects.push(Object {
        shape: Shape::Quad(
            Quad::new(Vec3::new(4.0, 9.99, 4.0), Vec3::Z * 2.0, Vec3::X * 2.0)
                .expect("valid light"),
        ),
        material: MaterialId(2),
        name: Some("light".into()),
    });
    let mut rng = crate::sampling::Rng::new(seed, 0);
    let radius = 1.5 / (n.max(1) as f32).cbrt();
    for _ in 0..n {
        let c = Vec3::new(rng.next_f32(), rng.next_f32() * 0.9, rng.next_f32())
            * (10.0 - 2.0 * radius)
            + Vec3::splat(radius);
        objects.push(Object {
            shape: Shape::Sphere(Sphere::new(c, radius).expect("valid sphere")),
            material: MaterialId(1),
            name: None,
        });
    }
    Scene {
        camera: camera(
            Vec3::new(5.0, 5.0, 0.5),
            Vec3::new(5.0, 4.0, 10.0),
            70.0,
            64,
        ),
        materials: vec![wall, ball, light],
        objects,
        warnings: vec![],
    }
}
