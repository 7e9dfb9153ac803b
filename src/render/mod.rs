//! Image synthesis: the camera, the reference path tracer, the light tracer, the composite
//! reference, the flat radiosity render and the final render.
//!
//! The reference path tracer is the project's ground truth for whole images; the light
//! tracer ([`lighttrace`]) is the ground truth of flat renders (diffuse reflection at the
//! first hit, caustics included, which a path tracer finds only by chance).

mod camera;
pub mod composite;
pub mod flat;
pub mod full;
pub mod lighttrace;
pub mod reference;

pub use camera::CameraRig;

use crate::accel::Accel;
use crate::imaging::Image;
use crate::scene::Scene;

/// The one signature of every whole-image renderer: a scene, its accelerator and a camera rig
/// in; an image and what the renderer counted out. The implementing value holds the
/// renderer's settings (and, for the renderers of a radiosity solution, the snapshot shown):
/// [`reference::ReferenceParams`], [`lighttrace::LightTraceParams`],
/// [`composite::Composite`], [`flat::Flat`] and [`full::Final`]. Every renderer runs its rows
/// on the current rayon pool and, for fixed settings, gives the same image whatever the
/// pool's size.
pub trait Renderer {
    /// What the renderer counts while it works.
    type Stats;

    /// Renders `scene` (whose accelerator is `accel`) seen through `rig`.
    fn render(&self, scene: &Scene, accel: &Accel, rig: &CameraRig) -> (Image, Self::Stats);
}
