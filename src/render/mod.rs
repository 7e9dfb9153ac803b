//! Image synthesis: the camera, the reference path tracer, the light tracer, the flat
//! radiosity render.
//!
//! The reference path tracer is the project's ground truth for whole images; the light
//! tracer ([`lighttrace`]) is the ground truth of flat renders (diffuse reflection at the
//! first hit, caustics included, which a path tracer finds only by chance).

mod camera;
pub mod flat;
pub mod full;
pub mod lighttrace;
pub mod reference;

pub use camera::CameraRig;
