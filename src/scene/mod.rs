//! The scene description: camera, materials, objects; and its loaders.
//!
//! A [`Scene`] is plain, validated data. Loaders ([`toml`] for radcast's own format, [`mgf`]
//! for MGF 2.0) turn files into a `Scene` or a [`SceneError`] that names the file, the line
//! and what is wrong. Everything downstream (accelerator, solver, renderers) receives a
//! finished `Scene` and never parses anything.
//!
//! Invariants: every object's `material` indexes `materials`; every number is finite; the
//! camera has a positive image size, a field of view in `(0, 180)` degrees and a non-degenerate
//! frame (`eye != target`, `up` not parallel to the view direction); every object spans at
//! least [`MIN_STEPS`] steps of f32 at its coordinates (fewer than [`MIN_STEPS_WARN`] is a
//! warning: a scene far from the origin).

pub mod camera_path;
pub mod fixtures;
pub mod mgf;
mod ranges;
pub mod toml;

pub use ranges::MAX_EMITTED;

use crate::geometry::{Aabb, Shape};
use crate::material::Material;
use glam::Vec3;
use std::fmt;
use std::path::{Path, PathBuf};

/// Index of a material in [`Scene::materials`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct MaterialId(pub u32);

/// Index of an object in [`Scene::objects`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ObjectId(pub u32);

/// A pinhole camera.
#[derive(Clone, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: Vec3,
    /// A point the camera looks at.
    pub target: Vec3,
    /// Up hint.
    pub up: Vec3,
    /// Vertical field of view in degrees.
    pub vfov: f32,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Scale applied to radiance before display encoding (PNG, window); 1 by default.
    /// Scene key `exposure`; `--exposure` on the command line overrides it.
    pub exposure: f32,
}

/// One primitive with its material.
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    /// The geometry.
    pub shape: Shape,
    /// Index into [`Scene::materials`].
    pub material: MaterialId,
    /// Optional name (later features address objects by name).
    pub name: Option<String>,
}

/// A loaded scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The camera.
    pub camera: Camera,
    /// All materials; objects refer to them by [`MaterialId`].
    pub materials: Vec<Material>,
    /// All objects.
    pub objects: Vec<Object>,
    /// Non-fatal messages from loading (e.g. MGF entities the renderer cannot use).
    pub warnings: Vec<String>,
}

/// A similarity transform `x -> rotation * (scale * x) + translation`: the transforms an
/// imported file may be placed with (they keep spheres spheres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Similarity {
    /// Uniform scale, > 0.
    pub scale: f32,
    /// Rotation.
    pub rotation: glam::Quat,
    /// Translation.
    pub translation: Vec3,
}

impl Similarity {
    /// The identity.
    pub const IDENTITY: Similarity = Similarity {
        scale: 1.0,
        rotation: glam::Quat::IDENTITY,
        translation: Vec3::ZERO,
    };

    /// Applies the transform to a point.
    pub fn point(&self, p: Vec3) -> Vec3 {
        self.rotation * (p * self.scale) + self.translation
    }

    /// Applies the transform to a direction (not normalised).
    pub fn vector(&self, v: Vec3) -> Vec3 {
        self.rotation * (v * self.scale)
    }
}

/// Objects and materials read from an imported file (e.g. MGF), ready to be appended to a
/// scene: `objects[i].material` indexes `materials` of this struct.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Imported {
    /// Materials, by first use.
    pub materials: Vec<Material>,
    /// Objects.
    pub objects: Vec<Object>,
    /// Non-fatal messages (file and line included).
    pub warnings: Vec<String>,
}

/// A scene file error: where, and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    /// The file the error is in.
    pub file: PathBuf,
    /// 1-based line number (0 when the error is not tied to a line, e.g. a missing file).
    pub line: usize,
    /// What is wrong, as a sentence a user can act on.
    pub message: String,
}

impl SceneError {
    /// An error at `line` of `file`.
    pub fn new(file: impl Into<PathBuf>, line: usize, message: impl Into<String>) -> Self {
        SceneError {
            file: file.into(),
            line,
            message: message.into(),
        }
    }
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line > 0 {
            write!(f, "{}:{}: {}", self.file.display(), self.line, self.message)
        } else {
            write!(f, "{}: {}", self.file.display(), self.message)
        }
    }
}

impl std::error::Error for SceneError {}

/// The largest image radcast renders: 16384 pixels on a side and 2^28 pixels in all (about
/// 3 GiB of float RGB). Larger requests are almost always typos.
pub const MAX_IMAGE_SIDE: u32 = 16_384;
/// See [`MAX_IMAGE_SIDE`].
pub const MAX_IMAGE_PIXELS: u64 = 1 << 28;

/// Checks an image size against [`MAX_IMAGE_SIDE`] and [`MAX_IMAGE_PIXELS`]; the error is a
/// sentence for the user.
pub fn check_image_size(width: u32, height: u32) -> Result<(), String> {
    if width == 0 || height == 0 {
        return Err(format!(
            "image size must be at least 1x1 (got {width}x{height})"
        ));
    }
    if width > MAX_IMAGE_SIDE || height > MAX_IMAGE_SIDE {
        return Err(format!(
            "image size {width}x{height} exceeds the limit of {MAX_IMAGE_SIDE} pixels on a side"
        ));
    }
    if width as u64 * height as u64 > MAX_IMAGE_PIXELS {
        return Err(format!(
            "image size {width}x{height} exceeds the limit of {MAX_IMAGE_PIXELS} pixels"
        ));
    }
    Ok(())
}

/// Fewest f32 steps (at its largest coordinate) an object may span: below, its shape and
/// its elements cannot be represented.
pub const MIN_STEPS: f32 = 16.0;
/// Fewest f32 steps an object spans without a warning (1 part in 1024 of its size).
pub const MIN_STEPS_WARN: f32 = 1024.0;

impl Scene {
    /// Loads a scene file, choosing the loader by extension (`.toml`, `.mgf`).
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        Scene::load_with(path, &mgf::MgfOptions::default())
    }

    /// [`Scene::load`] with the options of the MGF reader (for an MGF file, and for the MGF
    /// files a TOML scene imports).
    pub fn load_with(path: &Path, options: &mgf::MgfOptions) -> Result<Scene, SceneError> {
        let ext = path.extension().and_then(|e| e.to_str());
        let scene = match ext.map(str::to_ascii_lowercase).as_deref() {
            Some("mgf") => mgf::load_scene_with(path, options)?.0,
            Some("toml") => toml::load_with(path, options)?,
            _ => {
                return Err(SceneError::new(
                    path,
                    0,
                    "unknown scene file type: expected a .toml or .mgf file",
                ))
            }
        };
        scene.checked(path)
    }

    /// True when `path` names an MGF file (by extension, in any case), which [`Scene::load`]
    /// reads with [`mgf::load_scene`].
    pub fn is_mgf(path: &Path) -> bool {
        path.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("mgf"))
    }

    /// This scene if it passes [`Scene::validate`], else an error naming `path`. The loaders
    /// report problems at their lines; this is the safety net that keeps the module
    /// invariants true whatever a loader missed. [`Scene::load`] applies it; code that calls
    /// a loader directly should too.
    pub fn checked(mut self, path: &Path) -> Result<Scene, SceneError> {
        self.validate()
            .map_err(|e| SceneError::new(path, 0, format!("invalid scene: {e}")))?;
        if let Some(w) = self.precision_warning() {
            self.warnings.push(format!("{}: {w}", path.display()));
        }
        Ok(self)
    }

    /// The object whose size is the fewest f32 steps at its position, as `(index, size,
    /// step)`: the size is the square root of its area, the step the spacing of f32 at its
    /// largest coordinate. `None` without objects of positive area.
    pub fn coarsest_object(&self) -> Option<(usize, f32, f32)> {
        let step = |x: f32| f32::from_bits(x.to_bits() + 1) - x;
        self.objects
            .iter()
            .enumerate()
            .filter_map(|(i, o)| {
                let size = o.shape.area().sqrt();
                let b = o.shape.bounds();
                let m = b.min.abs().max(b.max.abs()).max_element();
                (size > 0.0 && m.is_finite()).then(|| (i, size, step(m)))
            })
            .min_by(|a, b| (a.1 / a.2).total_cmp(&(b.1 / b.2)))
    }

    /// A warning when some object spans fewer than [`MIN_STEPS_WARN`] f32 steps at its
    /// position (a scene far from the origin: a Cornell box moved by 1e8 has steps of 8
    /// units, and renders visibly wrong); [`Scene::validate`] refuses fewer than
    /// [`MIN_STEPS`].
    pub fn precision_warning(&self) -> Option<String> {
        let (i, size, step) = self.coarsest_object()?;
        (size / step < MIN_STEPS_WARN).then(|| {
            format!(
                "object {i} ({}) is {size:.3e} across where f32 coordinates step by {step:.3e} ({:.0} steps; below {MIN_STEPS_WARN:.0} the solution and the images lose accuracy): move the scene nearer the origin",
                self.objects[i].shape.kind(),
                size / step
            )
        })
    }

    /// Checks the module invariants: material ids in range, a usable camera, valid
    /// materials, and every object at least [`MIN_STEPS`] f32 steps across at its
    /// position (shapes are otherwise valid by construction).
    pub fn validate(&self) -> Result<(), String> {
        for (i, o) in self.objects.iter().enumerate() {
            if o.material.0 as usize >= self.materials.len() {
                return Err(format!(
                    "object {i} refers to material {} of {}",
                    o.material.0,
                    self.materials.len()
                ));
            }
        }
        for m in &self.materials {
            m.validate().map_err(|e| e.to_string())?;
        }
        // Issue 29: light beyond the solver's f32 range is an error before solving.
        self.check_emission_range()?;
        let c = &self.camera;
        if !(c.eye.is_finite() && c.target.is_finite() && c.up.is_finite()) {
            return Err("camera eye, target and up must be finite".into());
        }
        let forward = c.target - c.eye;
        if forward.length_squared() == 0.0
            || forward.normalize().cross(c.up.normalize_or_zero()).length() < 1e-6
        {
            return Err("camera: eye equals target, or up is zero or parallel to the view".into());
        }
        if !(c.vfov > 0.0 && c.vfov < 180.0) {
            return Err(format!("camera vfov {} is outside (0, 180)", c.vfov));
        }
        if !(c.exposure.is_finite() && c.exposure > 0.0) {
            return Err(format!("camera exposure {} must be > 0", c.exposure));
        }
        if let Some((i, size, step)) = self.coarsest_object() {
            if size / step < MIN_STEPS {
                return Err(format!(
                    "object {i} ({}) is {size:.3e} across where f32 coordinates step by {step:.3e}: fewer than {MIN_STEPS:.0} steps cannot be resolved; move the scene nearer the origin",
                    self.objects[i].shape.kind()
                ));
            }
        }
        check_image_size(c.width, c.height)
    }

    /// The material of an object.
    pub fn material_of(&self, obj: ObjectId) -> &Material {
        &self.materials[self.objects[obj.0 as usize].material.0 as usize]
    }

    /// Bounds of all objects.
    pub fn bounds(&self) -> Aabb {
        self.objects
            .iter()
            .fold(Aabb::EMPTY, |b, o| b.union(o.shape.bounds()))
    }

    /// True when any object's material has a specular, glossy or transmissive lobe.
    pub fn has_non_diffuse(&self) -> bool {
        self.objects
            .iter()
            .any(|o| self.materials[o.material.0 as usize].is_non_diffuse())
    }

    /// Ids of the objects whose material emits.
    pub fn emitters(&self) -> Vec<ObjectId> {
        (0..self.objects.len() as u32)
            .map(ObjectId)
            .filter(|&id| self.material_of(id).is_emissive())
            .collect()
    }
}
