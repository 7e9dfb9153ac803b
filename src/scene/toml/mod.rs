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
//! material = "white"  # (the pieces of a split polygon are objects that share its name)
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
//! strict = false               # default false: true makes unknown entities and the cases
//!                              # the MGF reader tolerates errors (see scene::mgf)
//! [import.materials]           # optional: imported material name -> this file's material
//! normal_glass = "glass"
//! ```
//!
//! Integers are accepted wherever a number is expected (`radius = 1`); `nan` and `inf` are
//! rejected. A file needs at least one object, of its own or imported.
//!
//! Where errors point: a bad value at the line of its key; a missing key at the line of its
//! table's header (line 1 for the missing `[camera]` table); an error that involves several
//! keys of a material (the reflectance sum) or of a shape (a zero-area quad, a flat cone) at
//! the line of the table header; polygon errors at the `vertices` key (naming the vertex and
//! its line). The rules themselves are those of `Material::validate`, the shape constructors
//! and `check_image_size`: the loader only places their errors.

mod import;
mod objects;
mod table;
mod tree;

use crate::material::{Material, MaterialError};
use crate::scene::mgf::MgfOptions;
use crate::scene::{Camera, Scene, SceneError};
use crate::Rgb;
use std::collections::HashMap;
use std::path::Path;
use table::{Ctx, Tbl};

/// Reads and parses a TOML scene file. A file that cannot be read is an error at line 0
/// carrying the operating system's message.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    load_with(path, &MgfOptions::default())
}

/// [`load`] with the options of the MGF files it imports (an import's own `strict = true`
/// also applies).
pub fn load_with(path: &Path, options: &MgfOptions) -> Result<Scene, SceneError> {
    let bytes = crate::imaging::io::read_capped(path, crate::imaging::io::MAX_INPUT_BYTES)
        .map_err(|e| SceneError::new(path, 0, format!("cannot read the scene file: {e}")))?;
    let text = String::from_utf8(bytes)
        .map_err(|e| SceneError::new(path, 0, format!("the scene file is not UTF-8: {e}")))?;
    parse_with(&text, path, options)
}

/// Parses the text of a TOML scene file. `path` names the file in errors and is the base for
/// relative `[[import]]` paths; it is not read.
pub fn parse(text: &str, path: &Path) -> Result<Scene, SceneError> {
    parse_with(text, path, &MgfOptions::default())
}

/// [`parse`] with the options of the MGF files it imports.
pub fn parse_with(text: &str, path: &Path, options: &MgfOptions) -> Result<Scene, SceneError> {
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
            options,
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

/// A camera as the `[camera]` table of a TOML scene, ready to paste into one (numbers in
/// Rust's shortest round-trip form, so reading the block gives back the same camera).
pub fn camera_block(c: &Camera) -> String {
    let v = |v: glam::Vec3| format!("[{:?}, {:?}, {:?}]", v.x, v.y, v.z);
    format!(
        "[camera]\neye = {}\ntarget = {}\nup = {}\nvfov = {:?}\nwidth = {}\nheight = {}\nexposure = {:?}\n",
        v(c.eye),
        v(c.target),
        v(c.up),
        c.vfov,
        c.width,
        c.height,
        c.exposure
    )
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
    let width_f = t.req("width")?;
    let width = width_f.positive_u32()?;
    let height_f = t.req("height")?;
    let height = height_f.positive_u32()?;
    // The limits are `check_image_size`'s; the error is at `height` when the height alone is
    // too large, else at `width`.
    if let Err(e) = crate::scene::check_image_size(width, height) {
        let f = if crate::scene::check_image_size(1, height).is_err() {
            &height_f
        } else {
            &width_f
        };
        return Err(f.err(format!("is too large: {e}")));
    }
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
    // The rules are `Material::validate`'s. Each given key is first validated alone (in a
    // material that has the defaults otherwise), so that an error about one field is reported
    // at its key; what is left (the lobe sum) involves several keys and is reported at the
    // table header. The materials are validated unnamed: the messages name the table instead.
    let header_err = |e: MaterialError| t.err(format!("{}: {e}", t.what));
    let mut defaults = Material::diffuse("", Rgb::ZERO).map_err(header_err)?;
    defaults.ior = DEFAULT_IOR;
    let mut m = defaults.clone();
    let check_alone = |f: &table::Field, alone: Material| {
        alone
            .validate()
            .map_err(|e| f.err_unprefixed(format!("{}: {e}", t.what)))
    };
    type Slot<T> = fn(&mut Material) -> &mut T;
    let colors: [(&str, Slot<Rgb>); 4] = [
        ("diffuse", |m| &mut m.diffuse),
        ("specular", |m| &mut m.specular),
        ("transmission", |m| &mut m.transmission),
        ("emission", |m| &mut m.emission),
    ];
    for (key, slot) in colors {
        if let Some(f) = t.get(key) {
            let c = f.vec3()?;
            let mut alone = defaults.clone();
            *slot(&mut alone) = c;
            check_alone(&f, alone)?;
            *slot(&mut m) = c;
        }
    }
    let numbers: [(&str, Slot<f32>); 2] =
        [("roughness", |m| &mut m.roughness), ("ior", |m| &mut m.ior)];
    for (key, slot) in numbers {
        if let Some(f) = t.get(key) {
            let x = f.f32()?;
            let mut alone = defaults.clone();
            *slot(&mut alone) = x;
            check_alone(&f, alone)?;
            *slot(&mut m) = x;
        }
    }
    if let Some(f) = t.get("emission_two_sided") {
        m.two_sided_emission = f.bool()?;
    }
    m.validate().map_err(header_err)?;
    m.name = name.to_string();
    Ok(m)
}

/// The index of refraction of a material that does not give `ior`: common glass.
pub const DEFAULT_IOR: f32 = 1.5;
