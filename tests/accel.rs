//! The BVH against a brute-force loop over every shape.
use glam::Vec3;
use radcast::accel::Accel;
use radcast::geometry::{offset_origin, Cone, Cylinder, Disc, Polygon, Quad, Ray, Shape, Sphere};
use radcast::sampling::{uniform_sphere, Rng};

fn v(r: &mut Rng, scale: f32) -> Vec3 {
    (Vec3::new(r.next_f32(), r.next_f32(), r.next_f32()) * 2.0 - Vec3::ONE) * scale
}

/// A random mix of all six shapes inside `[-scale, scale]^3`.
fn random_shapes(r: &mut Rng, n: usize, scale: f32) -> Vec<Shape> {
    let size = scale * 0.1;
    let mut out = Vec::new();
    while out.len() < n {
        let c = v(r, scale);
        let s = match out.len() % 6 {
            0 => Quad::new(c, v(r, size), v(r, size)).map(Shape::Quad),
            1 => {
                let (a, b) = (v(r, size), v(r, size));
                Polygon::new(&[c, c + a, c + a + b * 0.7]).map(Shape::Polygon)
            }
            2 => Sphere::new(c, size * (0.2 + r.next_f32())).map(Shape::Sphere),
            3 => Cylinder::new(c, c + v(r, size), size * 0.3).map(Shape::Cylinder),
            4 => {
                Cone::new(c, size * 0.5, c + v(r, size), size * 0.1 * r.next_f32()).map(Shape::Cone)
            }
            _ => Disc::new(
                c,
                uniform_sphere(r.next_vec2()),
                size,
                size * 0.5 * r.next_f32(),
            )
            .map(Shape::Disc),
        };
        if let Ok(s) = s {
            out.push(s);
        }
    }
    out
}

#[test]
fn closest_hit_and_occlusion_match_brute_force() {
    for (seed, &scale) in [1e-3f32, 1.0, 1e4].iter().enumerate() {
        let mut r = Rng::new(seed as u64, 0);
        let accel = Accel::from_shapes(random_shapes(&mut r, 300, scale));
        let (mut hits, mut agree_t) = (0, 0);
        for _ in 0..20_000 {
            let o = v(&mut r, scale * 1.5);
            let ray = Ray::new(o, uniform_sphere(r.next_vec2()));
            let tmax = if r.next_f32() < 0.3 {
                scale * r.next_f32()
            } else {
                f32::INFINITY
            };
            let a = accel.intersect(&ray, tmax);
            let b = accel.intersect_brute(&ray, tmax);
            match (a, b) {
                (None, None) => {}
                (Some(a), Some(b)) => {
                    hits += 1;
                    // Equal t from two different shapes can legitimately differ in id.
                    assert!(
                        (a.hit.t - b.hit.t).abs() <= 1e-5 * a.hit.t.max(scale),
                        "{a:?} vs {b:?}"
                    );
                    if a.object == b.object {
                        agree_t += 1;
                    }
                }
                (a, b) => panic!("scale {scale}: bvh {a:?} vs brute {b:?} for {ray:?} tmax {tmax}"),
            }
            assert_eq!(
                accel.occluded_ray(&ray, tmax),
                b.is_some(),
                "occlusion for {ray:?}"
            );
        }
        assert!(hits > 1000, "too few hits to mean anything: {hits}");
        assert!(agree_t as f64 > 0.999 * hits as f64);
    }
}

#[test]
fn empty_scene_hits_nothing() {
    let accel = Accel::from_shapes(vec![]);
    let ray = Ray::new(Vec3::ZERO, Vec3::X);
    assert!(accel.intersect(&ray, f32::INFINITY).is_none());
    assert!(!accel.occluded_ray(&ray, f32::INFINITY));
}

/// Millimetre shapes near the origin inside a scene 1e4 across: rays spawned on the small
/// shapes must find their small neighbours (obvhs culls nodes closer than an absolute 1e-4
/// along the ray unless the accelerator compensates).
#[test]
fn small_details_in_a_large_scene_match_brute_force() {
    let mut r = Rng::new(11, 0);
    let mut shapes = random_shapes(&mut r, 200, 1e-2);
    // Walls of a room 2e4 across.
    let big = 1e4;
    for (o, u, v) in [
        (
            Vec3::new(-big, -big, -big),
            Vec3::X * 2.0 * big,
            Vec3::Z * 2.0 * big,
        ),
        (
            Vec3::new(-big, big, -big),
            Vec3::Z * 2.0 * big,
            Vec3::X * 2.0 * big,
        ),
        (
            Vec3::new(-big, -big, big),
            Vec3::X * 2.0 * big,
            Vec3::Y * 2.0 * big,
        ),
    ] {
        shapes.push(Shape::Quad(Quad::new(o, u, v).unwrap()));
    }
    let accel = Accel::from_shapes(shapes.clone());
    let mut hits = 0;
    for _ in 0..20_000 {
        let s = &shapes[(r.next_u32() % 200) as usize];
        let p = s.sample_uniform(r.next_vec2());
        let dir = uniform_sphere(r.next_vec2());
        let ray = Ray::new(offset_origin(p.point, p.error, p.normal, dir), dir);
        let a = accel.intersect(&ray, f32::INFINITY);
        let b = accel.intersect_brute(&ray, f32::INFINITY);
        match (a, b) {
            (Some(a), Some(b)) => {
                assert!(
                    (a.hit.t - b.hit.t).abs() <= 1e-5 * a.hit.t,
                    "{a:?} vs {b:?}"
                );
                if b.hit.t < 1e-2 {
                    hits += 1;
                }
            }
            (None, None) => {}
            (a, b) => panic!("bvh {a:?} vs brute {b:?} for {ray:?}"),
        }
        // The segment query against the brute-force answer for a point on another shape.
        let q = shapes[(r.next_u32() % 200) as usize].sample_uniform(r.next_vec2());
        let d = q.point - ray.origin;
        let len = d.length();
        if len > 0.0 {
            let seg = Ray::new(ray.origin, d / len);
            let blocked_brute = accel.intersect_brute(&seg, len * (1.0 - 1e-4)).is_some();
            assert_eq!(accel.occluded_ray(&seg, len * (1.0 - 1e-4)), blocked_brute);
        }
    }
    assert!(hits > 1000, "too few short hits to mean anything: {hits}");
}
