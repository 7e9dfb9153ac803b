//! The scene's emitters and the distribution light is sampled from: shared by next-event
//! estimation in the path tracer and, later, by particle emission.
//!
//! Emitters are diffuse area lights: an object whose material has `emission` L emits
//! radiance L from its front side (both sides with `two_sided_emission`), so its power is
//! `pi * L * area` per emitting side. Emitters are picked with probability proportional to
//! luminance power. Invariant: every emitter in the distribution has a positive, finite power;
//! emissive objects without one (which a validated scene does not have) are left out.

use crate::geometry::SurfacePoint;
use crate::scene::{ObjectId, Scene};
use crate::{luminance, Rgb};
use glam::Vec2;
use std::f64::consts::PI;

/// The emitters of a scene with their sampling distribution.
#[derive(Clone, Debug)]
pub struct Lights {
    objects: Vec<ObjectId>,
    /// Emitted power (RGB) of each entry of `objects`.
    power: Vec<Rgb>,
    cdf: Vec<f32>,
    /// Probability of picking each object (indexed by object id; 0 for non-emitters).
    pick_pdf: Vec<f32>,
}

/// A point sampled on an emitter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightSample {
    /// The emitter.
    pub object: ObjectId,
    /// The point, with its front normal.
    pub point: SurfacePoint,
    /// Probability density of this point with respect to area, over all emitters:
    /// `pick_pdf / area`.
    pub pdf_area: f32,
}

impl Lights {
    /// The emitters of `scene`.
    pub fn new(scene: &Scene) -> Self {
        let mut objects = Vec::new();
        let mut power = Vec::new();
        let mut weight = Vec::new();
        for id in scene.emitters() {
            let m = scene.material_of(id);
            let sides = if m.two_sided_emission { 2.0 } else { 1.0 };
            let area = scene.objects[id.0 as usize].shape.area() as f64;
            let w = luminance(m.emission) as f64 * area * PI * sides;
            if w.is_finite() && w > 0.0 {
                objects.push(id);
                power.push(m.emission * (area * PI * sides) as f32);
                weight.push(w);
            }
        }
        let total: f64 = weight.iter().sum();
        let mut cdf = Vec::with_capacity(objects.len());
        let mut pick_pdf = vec![0.0; scene.objects.len()];
        let mut acc = 0.0;
        for (i, &id) in objects.iter().enumerate() {
            acc += weight[i];
            cdf.push((acc / total) as f32);
            pick_pdf[id.0 as usize] = (weight[i] / total) as f32;
        }
        if let Some(last) = cdf.last_mut() {
            *last = 1.0;
        }
        Lights {
            objects,
            power,
            cdf,
            pick_pdf,
        }
    }

    /// True when the scene has no emitter.
    pub fn is_empty(&self) -> bool {
        self.objects.is_empty()
    }

    /// The emitters, in scene order.
    pub fn objects(&self) -> &[ObjectId] {
        &self.objects
    }

    /// Emitted power (RGB, all emitting sides) of each of [`Lights::objects`].
    pub fn powers(&self) -> &[Rgb] {
        &self.power
    }

    /// Picks an emitter with probability proportional to its power; `u` in `[0, 1)`.
    /// The scene must have an emitter.
    #[inline]
    pub fn pick(&self, u: f32) -> (ObjectId, f32) {
        let i = self
            .cdf
            .partition_point(|&c| c <= u)
            .min(self.objects.len() - 1);
        let id = self.objects[i];
        (id, self.pick_pdf[id.0 as usize])
    }

    /// The probability that [`Lights::pick`] returns `id`.
    #[inline]
    pub fn pick_pdf(&self, id: ObjectId) -> f32 {
        self.pick_pdf[id.0 as usize]
    }

    /// Picks an emitter and a point on it uniformly by area. The scene must have an emitter.
    #[inline]
    pub fn sample(&self, scene: &Scene, u_pick: f32, u_point: Vec2) -> LightSample {
        let (object, pick) = self.pick(u_pick);
        let shape = &scene.objects[object.0 as usize].shape;
        LightSample {
            object,
            point: shape.sample_uniform(u_point),
            pdf_area: pick / shape.area(),
        }
    }

    /// Area density of [`Lights::sample`] producing a point on `id`.
    #[inline]
    pub fn pdf_area(&self, scene: &Scene, id: ObjectId) -> f32 {
        self.pick_pdf(id) / scene.objects[id.0 as usize].shape.area()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::fixtures;

    #[test]
    fn picks_follow_power_and_skip_nothing_emissive() {
        let scene = fixtures::two_disc_lights(8);
        let lights = Lights::new(&scene);
        // Three discs, the plane does not emit.
        assert_eq!(lights.objects().len(), 3);
        let p: Vec<f32> = lights
            .objects()
            .iter()
            .map(|&id| lights.pick_pdf(id))
            .collect();
        assert!((p.iter().sum::<f32>() - 1.0).abs() < 1e-6);
        let w: Vec<f32> = lights.powers().iter().map(|&c| luminance(c)).collect();
        let total: f32 = w.iter().sum();
        let mut counts = [0u32; 3];
        let n = 100_000;
        for i in 0..n {
            let (id, _) = lights.pick((i as f32 + 0.5) / n as f32);
            counts[lights.objects().iter().position(|&o| o == id).unwrap()] += 1;
        }
        for k in 0..3 {
            assert!((p[k] - w[k] / total).abs() < 1e-5);
            assert!((counts[k] as f32 / n as f32 - p[k]).abs() < 1e-3);
        }
        // Power of a one-sided disc: pi L area.
        let expect = std::f32::consts::PI * 4.0 * std::f32::consts::PI * 0.3 * 0.3;
        assert!((lights.powers()[0].x / expect - 1.0).abs() < 1e-5);
    }
}
