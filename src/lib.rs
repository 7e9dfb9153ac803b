//! radcast: global illumination including specular effects (Granier, Drettakis & Walter,
//! EGWR 2000), driven as a progressive render-cache streamer.
//!
//! The crate is layered so that each part receives finished parts from the one below and never
//! reaches back up:
//!
//! - [`geometry`]: analytic primitives (intersection, bounds, area, sampling, (u, v) maps).
//! - [`material`]: the BSDF lobes and the mixed diffuse/specular/transmissive model.
//! - [`scene`]: the scene description and its loaders (TOML, MGF).
//! - [`accel`]: the only user of obvhs; answers closest-hit and occlusion queries.
//! - [`lights`]: the emitters and the power distribution light is sampled from.
//! - [`sampling`]: seeded random numbers and warps.
//! - [`sched`]: the solver threads' lowered priority and yields behind an interactive display.
//! - [`radiosity`]: the HRC solver (hierarchy, links, shafts, gather, push-pull) and its
//!   snapshots; knows nothing of pixels.
//! - [`render`]: camera and the renderers behind one signature: the reference path tracer,
//!   the light tracer, the composite reference, the flat and the final render of a snapshot.
//! - [`imaging`]: float images, EXR/PNG I/O, error metrics.
//! - [`display`]: the render cache and the session that feeds it.
//! - [`solution`]: saved solutions (a snapshot in a versioned, checksummed file).
//!
//! The command line is the binary's (`src/cli/`): no module of the library names clap,
//! anyhow or minifb.
// No unsafe code but one measured exception, allowed where it stands: the render cache's
// prefetch hint (`display::cache::project::prefetch`).
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod accel;
pub mod display;
pub mod geometry;
pub mod imaging;
pub mod lights;
pub mod material;
pub mod radiosity;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod sched;
pub mod solution;

/// Linear RGB radiometric quantity (radiance, reflectance, power, ...).
pub type Rgb = glam::Vec3;

/// Rec. 709 luminance of a linear RGB value.
#[inline]
pub fn luminance(c: Rgb) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}
