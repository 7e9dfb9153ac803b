//! radcast's own scene format: TOML with a camera, named materials and analytic objects.
//!
//! Units are arbitrary but must be consistent; coordinates are right-handed; colours are
//! linear RGB. Every key below is all there is: an unknown key, a wrong type or an impossible
//! value is a [`SceneError`] naming the file and the line (never a silent default).
//!
//! ```toml
//! [camera]                              # required
//! eye    = [278.0, 273.0, -800.0]
//! target = [278.0, 273.0, 0.0]          # must differ from eye
//! up     = [0.0, 1.0, 0.0]              # not parallel to target - eye
//! vfov   = 39.3                         # vertical field of view, degrees, in (0, 180)
//! width  = 512                          # pixels, integers > 0
//! height = 512
//! # image x axis (to the right) = normalize(cross(forward, up)); row 0 is the top row
//!
//! [materials.white]
//! diffuse = [0.73, 0.73, 0.73]          # Lambertian reflectance, default 0
//! [materials.lamp]
//! diffuse  = [0.78, 0.78, 0.78]
//! emission = [17.0, 12.0, 4.0]          # emitted radiance, front side only, default 0
//! emission_two_sided = false            # emit from both sides, default false
//! [materials.mirror]
//! specular  = [0.95, 0.95, 0.95]        # specular reflectance, no Fresnel, default 0
//! roughness = 0.0                       # GGX alpha of specular and transmission, in [0, 1], default 0
//! [materials.glass]
//! transmission = [1.0, 1.0, 1.0]        # dielectric lobe (Fresnel reflection + refraction), default 0
//! ior = 1.5                             # index of refraction of the inside, >= 1, default 1.5
//! # per channel: diffuse + specular + transmission <= 1
//!
//! [[objects]]
//! shape = "quad"       # parallelogram origin + s*u + t*v, s,t in [0,1]; normal = normalize(u x v)
//! origin = [0.0, 0.0, 0.0]
//! u = [556.0, 0.0, 0.0]
//! v = [0.0, 0.0, 559.2]
//! material = "white"
//! name = "floor"       # optional, unique when given
//!
//! [[objects]]
//! shape = "polygon"    # planar, convex, counter-clockwise seen from the front
//! vertices = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]   # more than 4: split in a fan
//! material = "white"
//!
//! [[objects]]
//! shape = "sphere"     # normal outward
//! center = [0.0, 0.0, 0.0]
//! radius = 1.0
//! material = "glass"
//!
//! [[objects]]
//! shape = "cylinder"   # open tube, normal outward
//! base = [0.0, 0.0, 0.0]
//! top = [0.0, 1.0, 0.0]
//! radius = 0.5
//! material = "white"
//!
//! [[objects]]
//! shape = "cone"       # open, normal outward; one radius may be 0
//! base = [0.0, 0.0, 0.0]
//! base_radius = 0.5
//! top = [0.0, 1.0, 0.0]
//! top_radius = 0.0
//! material = "white"
//!
//! [[objects]]
//! shape = "disc"       # a ring when inner_radius > 0; normal is the front
//! center = [0.0, 0.0, 0.0]
//! normal = [0.0, 1.0, 0.0]
//! radius = 1.0
//! inner_radius = 0.0   # default 0, must be < radius
//! material = "white"
//!
//! [[import]]                   # optional, repeatable: place another file's objects here
//! file = "soda.mgf"            # relative to this file; only .mgf for now
//! scale = 0.0254               # uniform scale > 0, default 1
//! rotate = [0.0, 90.0, 0.0]    # degrees about x, then y, then z (world axes), default 0
//! translate = [0.0, 0.0, 0.0]  # default 0; applied after scale and rotation
//! [import.materials]           # optional: imported material name -> this file's material
//! normal_glass = "glass"
//! ```
//!
//! Integers are accepted wherever a number is expected (`radius = 1`); `nan` and `inf` are
//! rejected. A file needs at least one object, of its own or imported.
//!
//! Where errors point: a bad value at the line of its key; a missing key at the line of its
//! table's header (line 1 for the missing `[camera]` table); an error that involves several
//! keys of a material (the reflectance sum) or of a shape (a zero-area quad) at the line of
//! the table header; polygon errors at the `vertices` key.

mod import;
mod objects;
mod table;
mod tree;

use crate::material::Material;
use crate::scene::{Camera, Scene, SceneError};
use crate::Rgb;
use std::collections::HashMap;
use std::path::Path;
use table::{Ctx, Tbl};

/// Reads and parses a TOML scene file. A file that cannot be read is an error at line 0
/// carrying the operating system's message.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| SceneError::new(path, 0, format!("cannot read the scene file: {e}")))?;
    parse(&text, path)
}

/// Parses the text of a TOML scene file. `path` names the file in errors and is the base for
/// relative `[[import]]` paths; it is not read.
pub fn parse(text: &str, path: &Path) -> Result<Scene, SceneError> {
    let cx = Ctx::new(path, text);
    let doc = tree::parse_document(text).map_err(|(message, span)| {
        let line = span.map_or(0, |s| cx.line_of(s.start));
        cx.err(line, format!("TOML syntax error: {message}"))
    })?;
    let root = Tbl::root(&cx, &doc);
    root.only(&["camera", "materials", "objects", "import"])?;

    let camera = match root.get("camera") {
        Some(f) => read_camera(&f.table("[camera]")?)?,
        None => {
            return Err(cx.err(
                1,
                "the [camera] table is missing: a TOML scene needs one \
                 (with eye, target, up, vfov, width, height)",
            ))
        }
    };

    let mut materials = Vec::new();
    let mut material_ids = HashMap::new();
    if let Some(f) = root.get("materials") {
        let table = f.table("[materials]")?;
        for entry in table.fields() {
            let m = entry.table(format!("[materials.{}]", entry.name()))?;
            material_ids.insert(entry.name().to_string(), materials.len());
            materials.push(read_material(entry.name(), &m)?);
        }
    }

    let mut objects = Vec::new();
    if let Some(f) = root.get("objects") {
        objects = objects::read_objects(&cx, &f, &material_ids)?;
    }

    let mut warnings = Vec::new();
    if let Some(f) = root.get("import") {
        import::read_imports(
            &cx,
            &f,
            &material_ids,
            &mut materials,
            &mut objects,
            &mut warnings,
        )?;
    }

    if objects.is_empty() {
        return Err(cx.err(
            1,
            "the scene has no objects: add [[objects]] or an [[import]]",
        ));
    }
    Ok(Scene {
        camera,
        materials,
        objects,
        warnings,
    })
}

fn read_camera(t: &Tbl) -> Result<Camera, SceneError> {
    t.only(&["eye", "target", "up", "vfov", "width", "height", "exposure"])?;
    let eye = t.req("eye")?.vec3()?;
    let target_f = t.req("target")?;
    let target = target_f.vec3()?;
    let up_f = t.req("up")?;
    let up = up_f.vec3()?;
    let vfov_f = t.req("vfov")?;
    let vfov = vfov_f.f32()?;
    let width = t.req("width")?.positive_u32()?;
    let height = t.req("height")?.positive_u32()?;
    let exposure = match t.get("exposure") {
        None => 1.0,
        Some(f) => {
            let e = f.f32()?;
            if e <= 0.0 {
                return Err(f.err(format!("must be > 0 (got {e})")));
            }
            e
        }
    };

    if !(vfov > 0.0 && vfov < 180.0) {
        return Err(vfov_f.err(format!(
            "must be a vertical field of view in degrees, strictly between 0 and 180 (got {vfov})"
        )));
    }
    let forward = target - eye;
    if forward.length() <= 1e-6 * eye.abs().max_element().max(1.0) || !forward.is_finite() {
        return Err(target_f.err("must differ from eye: the view direction is undefined"));
    }
    let forward = forward.normalize();
    let up_len = up.length();
    if !(up_len.is_finite() && up_len > 0.0) || forward.cross(up / up_len).length() < 1e-6 {
        return Err(up_f.err(format!(
            "must not be zero or parallel to the view direction target - eye = {forward}"
        )));
    }
    Ok(Camera {
        eye,
        target,
        up,
        vfov,
        width,
        height,
        exposure,
    })
}

const CHANNELS: [&str; 3] = ["red", "green", "blue"];
/// Reflectance bounds allow this much rounding (`0.3 + 0.7` written as decimals), as
/// [`Material::validate`] does.
const SLACK: f32 = 1e-6;

fn read_material(name: &str, t: &Tbl) -> Result<Material, SceneError> {
    t.only(&[
        "diffuse",
        "specular",
        "transmission",
        "roughness",
        "ior",
        "emission",
        "emission_two_sided",
    ])?;
    let rgb = |key: &str, max: Option<f32>| -> Result<Rgb, SceneError> {
        let Some(f) = t.get(key) else {
            return Ok(Rgb::ZERO);
        };
        let c = f.vec3()?;
        for (i, v) in c.to_array().into_iter().enumerate() {
            if v < 0.0 {
                return Err(f.err(format!(
                    "must be >= 0 in every channel ({} is {v})",
                    CHANNELS[i]
                )));
            }
            if let Some(max) = max {
                if v > max + SLACK {
                    return Err(f.err(format!(
                        "is a reflectance and must be <= 1 in every channel ({} is {v})",
                        CHANNELS[i]
                    )));
                }
            }
        }
        Ok(c)
    };
    let diffuse = rgb("diffuse", Some(1.0))?;
    let specular = rgb("specular", Some(1.0))?;
    let transmission = rgb("transmission", Some(1.0))?;
    let emission = rgb("emission", None)?;
    let roughness = match t.get("roughness") {
        None => 0.0,
        Some(f) => {
            let r = f.f32()?;
            if !(0.0..=1.0).contains(&r) {
                return Err(f.err(format!(
                    "must be a GGX alpha in [0, 1] (0 = perfectly smooth), got {r}"
                )));
            }
            r
        }
    };
    let ior = match t.get("ior") {
        None => DEFAULT_IOR,
        Some(f) => {
            let ior = f.f32()?;
            if ior < 1.0 {
                return Err(f.err(format!("must be an index of refraction >= 1 (got {ior})")));
            }
            ior
        }
    };
    let two_sided_emission = match t.get("emission_two_sided") {
        None => false,
        Some(f) => f.bool()?,
    };
    let sum = diffuse + specular + transmission;
    for (i, s) in sum.to_array().into_iter().enumerate() {
        if s > 1.0 + SLACK {
            return Err(t.err(format!(
                "{}: diffuse + specular + transmission is {s} in the {} channel; \
                 it must be <= 1 (a surface cannot reflect more than it receives)",
                t.what, CHANNELS[i]
            )));
        }
    }
    let m = Material {
        name: name.to_string(),
        diffuse,
        specular,
        transmission,
        roughness,
        ior,
        emission,
        two_sided_emission,
    };
    m.validate()
        .map_err(|e| t.err(format!("{}: {e}", t.what)))?;
    Ok(m)
}

/// The index of refraction of a material that does not give `ior`: common glass.
pub const DEFAULT_IOR: f32 = 1.5;
