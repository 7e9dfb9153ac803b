//! Small scenes built in code, with known answers: the one place tests, benches and examples
//! take their synthetic scenes from.
use super::{Camera, MaterialId, Object, Scene};
use crate::geometry::{Shape, Sphere};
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
