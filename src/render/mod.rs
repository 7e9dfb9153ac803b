//! Image synthesis: the camera and the reference path tracer.
//!
//! The reference path tracer is the project's ground truth: every whole-image error figure is
//! measured against its long runs.

mod camera;
pub mod reference;

pub use camera::CameraRig;
