//! The BVH against a brute-force loop over every shape.
use glam::Vec3;
use radcast::accel::Accel;
use radcast::geometry::{Cone, Cylinder, Disc, Polygon, Quad, Ray, Shape, Sphere};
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
