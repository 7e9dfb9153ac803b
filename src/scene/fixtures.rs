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

/// A closed unit sphere whose inside emits `le` (both sides) with Lambertian reflectance
/// `rho`, seen from its centre. Every pixel's radiance is `le / (1 - rho)`.
pub fn furnace_sphere(le: f32, rho: f32, size: u32) -> Scene {
    let mut m = Material::new(
        "furnace",
        Rgb::splat(rho),
        Rgb::ZERO,
        Rgb::ZERO,
        0.0,
        1.0,
        Rgb::splat(le),
    )
    .expect("valid furnace material");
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
    s.materials.push(
        Material::new(
            "mirror",
            Rgb::ZERO,
            Rgb::ONE,
            Rgb::ZERO,
            0.0,
            1.0,
            Rgb::ZERO,
        )
        .expect("valid mirror"),
    );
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
        materials.push(
            Material::new(
                format!("light{i}"),
                Rgb::ZERO,
                Rgb::ZERO,
                Rgb::ZERO,
                0.0,
                1.0,
                Rgb::splat(le),
            )
            .expect("valid light"),
        );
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
