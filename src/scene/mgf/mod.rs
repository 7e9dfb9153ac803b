//! MGF 2.0 (Materials and Geometry Format, Greg Ward, LBL) reader.
//!
//! Every entity of the specification is understood: `#`, `o`, `xf`, `i`, `ies`, `c`, `cxy`,
//! `cspec`, `cct`, `cmix`, `m`, `sides`, `rd`, `td`, `ed`, `rs`, `ts`, `ir`, `v`, `p`, `n`,
//! `f`, `fh`, `sph`, `cyl`, `cone`, `prism`, `ring`, `torus`. Entry points: [`load_scene`]
//! (a whole scene with a default camera, [`default_camera`]), [`load_objects`] (for TOML
//! `[[import]]`), [`load_with_stats`] and [`parse_str`] (text, for tests and fuzzing); the
//! `_with` forms take [`MgfOptions`] and return an [`MgfReport`] (counts and warnings).
//!
//! # Syntax
//!
//! One entity per line; a backslash before the newline continues it. A line whose first word
//! begins with `#` is a comment. Numbers are decimal floats; `nan`/`inf` are rejected.
//! Entities are executed in order, with the named contexts (colours, materials, vertices)
//! global across included files, as in the reference parser. A first word that is not an MGF
//! keyword is an unknown entity (see "Tolerance").
//!
//! # Geometry and transforms
//!
//! Units are metres unless scaled by `xf`. The transform stack follows the spec: each `xf`
//! argument acts on the geometry after the ones before it; an enclosed `xf` is applied before
//! its enclosing one; `xf` alone pops. `-a N` arrays replay the entities up to the matching
//! `xf` (or the included file) once per instance; `-i N` repeats the following arguments. The
//! `xf` given to [`load_objects`] is applied outermost. Vertices are transformed when a
//! geometric entity uses them, never when they are defined.
//!
//! - `sph`, `cyl`, `cone`, `ring` become radcast's analytic sphere, cylinder, cone and disc
//!   (a cone with equal radii becomes a cylinder). Negative radii (inward normals) give the
//!   same, outward-facing, shape; a warning is added only when the material emits or is a
//!   solid dielectric, where orientation matters. A cone with one zero radius and a negative
//!   other radius is accepted. Ring normals need not be unit length.
//! - `f`: faces the geometry module accepts as planar and convex
//!   ([`crate::geometry::Polygon::split_convex`], with its tolerances) become polygons of <= 4
//!   vertices sharing one plane (a face that is exactly a parallelogram in f32 becomes a
//!   quad); larger ones are fanned into convex quads and a triangle. Non-convex faces, faces
//!   with seams, non-planar faces and faces degenerate only at f32 precision (vertices that
//!   round to one point far from the origin) are ear-clipped into triangles in their Newell plane
//!   (about the centroid); a warning is added when a vertex is more than 1% of the face size
//!   off that plane.
//! - `fh`: holes are bridged into the outer contour, then ear-clipped.
//! - `prism`: both caps as faces plus one parallelogram per edge (outward unless the length is
//!   negative). `torus`: 16 truncated-cone bands around the tube (the spec's own reduction);
//!   the inner half therefore faces away from the axis (warned when orientation matters).
//! - Mirroring transforms reverse face vertex order so normals stay mirror images.
//! - Vertex normals (`n`) only matter for `ring` and `torus`; on faces they are ignored.
//! - Degenerate primitives (zero-area faces, zero radii, zero-length cylinders, primitives the
//!   geometry module rejects) are skipped with a `file:line` warning. `ies` luminaires are
//!   parsed and skipped with a warning (radcast has no goniometric lights).
//!
//! # Materials
//!
//! See [`color`] for colours: CIE chromaticities become linear RGB with Rec. 709 primaries and
//! an equal-energy white (MGF's neutral `x = y = 1/3` is RGB (1,1,1)), each value scaled so
//! that [`crate::luminance`] of the RGB equals the MGF photometric value.
//!
//! - `rd` -> `diffuse`.
//! - `td` (diffuse transmission) has no radcast lobe: it is **added to `diffuse`** (energy is
//!   kept, but it is reflected instead of transmitted), with a warning.
//! - `rs rho alpha` -> `specular`, with `roughness = alpha`. MGF's alpha is the RMS facet slope
//!   of a Gaussian (Ward/Beckmann) distribution; GGX's alpha has the same meaning for small
//!   slopes, so the value is kept, clamped to `[0, 1]` (with a warning above 1). `ts` has its
//!   own alpha; radcast has one roughness: when both differ, the larger lobe's wins (warned).
//! - `ts` -> `transmission`. A *solid dielectric* (`sides 1`, `ir n 0` with `n > 1`) gets
//!   `ior = n` and MGF's `rs` is folded into the dielectric weight (`transmission = ts + rs`,
//!   `specular = 0`) since radcast's dielectric lobe reflects by Fresnel itself. Otherwise
//!   (two-sided, as the spec prescribes for thin panes, or no `ir`) `ior = 1`: a thin
//!   pass-through surface, with `rs` as a separate specular lobe. An imaginary `ir` part
//!   (metal) is ignored: the reflection is in `rs`.
//! - `ed` (diffuse emittance, lm/m^2) -> `emission`, a radiance in **photometric units**:
//!   `luminance(emission) = ed / pi` (cd/m^2, i.e. K = 1 lm/W, not 683), so a surface emits
//!   `ed` lumens per m^2 of area. For soda.mgf's lamps (`ed 626.5`) that is about 200, and
//!   walls lit by them a few units: values that display directly with an exposure near 1.
//! - Sidedness: radcast's opaque lobes are two-sided, so `sides` changes nothing for them
//!   (one-sided surfaces are visible from behind; no warning, it rarely shows). Emission: a
//!   two-sided (default) emissive *planar* surface emits from both sides
//!   (`two_sided_emission`); curved surfaces (sphere, cylinder, cone) emit from the outside
//!   only, so that a convex emitter's output is its area times `ed`, as the spec says.
//! - If a channel of `diffuse + specular + transmission` exceeds 1 after conversion, the three
//!   are scaled down together and a warning names the material (once per definition).
//! - Materials keep their MGF names (the unnamed material is `"(unnamed)"`). A surface gets
//!   its material as it is when the surface is read: a material changed after use yields a
//!   second radcast material with the same name; identical redefinitions (common in files
//!   converted by rad2mgf) share one radcast material.
//!
//! # Errors
//!
//! A [`SceneError`] with file and line for: a wrong argument count, a non-number or non-finite
//! number, an out-of-range value, an undefined colour/material/vertex, a face with fewer than
//! three vertices, an unreadable include, an include cycle (the chain is printed), cone radii
//! of opposite signs, a ring or torus without a normal, and whatever the table below keeps as
//! an error.
//!
//! # Tolerance: the reader against the MGF parser library
//!
//! Real exports contain lines the parser library (mgflib 2.0: `parser.c`, `context.c`,
//! `xf.c`, `object.c`) accepts. Every check of this reader was compared with it. Where radcast would be stricter,
//! the entity is accepted with a warning (kind `tolerated`, or `unknown`) and the value below;
//! where it is as strict, the error stays. With [`MgfOptions::strict`] (`--strict`, or
//! `strict = true` in a TOML `[[import]]`) every tolerated case is an error again.
//!
//! | Input | mgflib | radcast |
//! |---|---|---|
//! | Unknown entity: any first word that is not an MGF keyword, e.g. a stray Radiance file name `/usr/.../table.rad`, or a point line that lost its `p` (`0 0 0`) | `mg_defuhand`: ignored, first one reported, all counted in `mg_nunknown` | **warn**: ignored; the first reported with file, line and keyword, all counted ([`MgfStats::unknown`], `info`). A vertex whose `p` line was lost keeps its default point (0, 0, 0) |
//! | `cxy x y` with y = 0 (x >= 0, x + y <= 1) | accepted (x, y >= 0, x + y <= 1) | **warn**: the neutral colour x = y = 1/3 (a y = 0 chromaticity has no luminance to scale by) |
//! | `cxy` with x < 0, y < 0 or x + y > 1 | error | error |
//! | `cspec` with fewer than two values, an empty range or one outside the visible | error (`c_sset` returns 0) | error |
//! | `cmix` with one weight and colour; names that are not `isname` words | error | accepted (radcast is more lenient) |
//! | `cmix` weights summing to <= 0; `cct` <= 0 K | error | error |
//! | A material component set while the colour has no physical chromaticity (a `cspec` or `cmix` with negative values and a positive sum) | converted without a check | **warn**: the neutral colour |
//! | `ir n k` with k < 0 | accepted (only n <= 0 is an error) | **warn**: k = 0 (k does not change radcast's material) |
//! | `ir` with n <= 0 | error | error |
//! | `xf` end with no open transform in the file | error (`MG_ECNTXT`) | error (an enclosing file's transform is never popped) |
//! | `xf -s s` with s < 0 | accepted: the scale's sign reverses vertex order | **warn**: the same, a reflection through the origin times abs(s), face vertex order reversed |
//! | `xf -s 0`, an unknown `xf` option, missing option values | error | error |
//! | `ies` with malformed arguments | discarded unread | **warn** (the luminaire is skipped in any case) |
//! | `rd`, `td`, `rs`, `ts` outside 0..=1; `ed` < 0; roughness < 0 | error | error |
//! | `sides` other than 1 or 2 | error | error |
//! | Wrong argument counts, non-numbers, undefined names, `c`/`m`/`v` forms, `fh` holes of fewer than 3 vertices | error | error |
//! | `f` with fewer than 3 vertices | left to the program (translators: error) | error |
//! | `cone` radii of opposite signs; `ring` with rmin < 0 or rmax < rmin; `ring`/`torus` without a normal; impossible `torus` radii | error | error |
//! | Degenerate primitives: zero radius, zero length, two zero cone radii, `ring` with rmin = rmax, zero `prism` length | error (`MG_EILL`) for cones, rings, prisms | **warn**: skipped (kind `degenerate`), as before |
//! | `o` end without an open object | error (`MG_ECNTXT`) | **warn** (kind `unbalanced`), as before |
//! | `xf` or `o` left open at the end of a file | closed by the caller | **warn** (kind `unbalanced`) |
//! | Non-finite numbers (`1e999`) | `atof` gives inf | error: no geometry or colour can be made of them |
//! | Lines of 4096 characters or more, more than 1023 words (`MG_MAXLINE`, `MG_MAXARGC` of version 2.0) | error | accepted |
//!
//! Warnings are grouped by kind ([`WarningSummary`]): each kind is counted, its first few
//! (one for unknown entities, as mgflib) are kept with file and line, and a last line gives
//! the count of the others.

pub mod color;
mod context;
mod geom;
mod interp;
mod lexer;
mod warn;
mod xform;

pub use warn::{WarningKind, WarningSummary};

use super::{Camera, Imported, Scene, SceneError, Similarity};
use glam::{DMat3, DVec3, Vec3};
use std::path::Path;

/// Counts of the entities read (after include and array expansion: an entity read three times
/// through `-a 3` counts three times).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct MgfStats {
    /// `f` entities.
    pub faces: usize,
    /// `fh` entities.
    pub faces_with_holes: usize,
    /// `sph` entities.
    pub spheres: usize,
    /// `cyl` entities.
    pub cylinders: usize,
    /// `cone` entities.
    pub cones: usize,
    /// `ring` entities.
    pub rings: usize,
    /// `torus` entities.
    pub tori: usize,
    /// `prism` entities.
    pub prisms: usize,
    /// `i` entities executed.
    pub includes: usize,
    /// `ies` entities (skipped).
    pub ies: usize,
    /// Unknown entities (ignored).
    pub unknown: usize,
    /// Degenerate primitives skipped.
    pub skipped: usize,
    /// radcast objects produced.
    pub primitives: usize,
}

/// How the reader treats what the MGF parser library would accept but radcast would not read
/// exactly (see "Tolerance" in the module doc).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MgfOptions {
    /// Unknown entities and every tolerated case are errors (with file and line) instead of
    /// warnings: the parser library with `mg_uhand = NULL`, and radcast's exact reading.
    pub strict: bool,
}

/// What a load found besides the geometry: the entity counts and the warnings by kind.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct MgfReport {
    /// Counts of the entities read.
    pub stats: MgfStats,
    /// The warnings, grouped by kind (also in the `warnings` of the scene or import, as the
    /// lines [`WarningSummary::lines`] gives).
    pub warnings: WarningSummary,
}

/// Loads an MGF file as a whole scene with a default camera (see [`default_camera`]).
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    load_scene_with(path, &MgfOptions::default()).map(|(s, _)| s)
}

/// [`load_scene`] with options, and the counts and warnings of the load.
pub fn load_scene_with(
    path: &Path,
    options: &MgfOptions,
) -> Result<(Scene, MgfReport), SceneError> {
    let (imported, report) = load_objects_with(path, &Similarity::IDENTITY, options)?;
    let camera = default_camera(&imported);
    let scene = Scene {
        camera,
        materials: imported.materials,
        objects: imported.objects,
        warnings: imported.warnings,
    };
    Ok((scene, report))
}

/// Reads the objects and materials of an MGF file, placed with `xf` (applied outermost).
pub fn load_objects(path: &Path, xf: &Similarity) -> Result<Imported, SceneError> {
    load_with_stats(path, xf).map(|(i, _)| i)
}

/// [`load_objects`] with the entity counts.
pub fn load_with_stats(path: &Path, xf: &Similarity) -> Result<(Imported, MgfStats), SceneError> {
    load_objects_with(path, xf, &MgfOptions::default()).map(|(i, r)| (i, r.stats))
}

/// [`load_objects`] with options, and the counts and warnings of the load.
pub fn load_objects_with(
    path: &Path,
    xf: &Similarity,
    options: &MgfOptions,
) -> Result<(Imported, MgfReport), SceneError> {
    let bytes = crate::imaging::io::read_capped(path, crate::imaging::io::MAX_INPUT_BYTES)
        .map_err(|e| SceneError::new(path, 0, format!("cannot read MGF file: {e}")))?;
    let text = String::from_utf8_lossy(&bytes);
    parse_str_with(&text, path, xf, options)
}

/// Parses MGF text as if it were the file `path` (includes resolve relative to its folder).
pub fn parse_str(text: &str, path: &Path, xf: &Similarity) -> Result<Imported, SceneError> {
    parse_str_with_stats(text, path, xf).map(|(i, _)| i)
}

/// [`parse_str`] with the entity counts.
pub fn parse_str_with_stats(
    text: &str,
    path: &Path,
    xf: &Similarity,
) -> Result<(Imported, MgfStats), SceneError> {
    parse_str_with(text, path, xf, &MgfOptions::default()).map(|(i, r)| (i, r.stats))
}

/// [`parse_str`] with options, and the counts and warnings of the load.
pub fn parse_str_with(
    text: &str,
    path: &Path,
    xf: &Similarity,
    options: &MgfOptions,
) -> Result<(Imported, MgfReport), SceneError> {
    let outer = similarity_to_xf(xf).ok_or_else(|| {
        SceneError::new(path, 0, "the placement transform must have a finite scale > 0 and finite rotation and translation")
    })?;
    let mut loader = interp::Loader::new(outer, *options);
    loader.run_text(text, path)?;
    let (imported, stats, warnings) = loader.finish();
    Ok((imported, MgfReport { stats, warnings }))
}

fn similarity_to_xf(s: &Similarity) -> Option<xform::Xf> {
    let ok =
        s.scale.is_finite() && s.scale > 0.0 && s.rotation.is_finite() && s.translation.is_finite();
    if !ok || s.rotation.length_squared() < 1e-12 {
        return None;
    }
    let r = DMat3::from_quat(s.rotation.as_dquat().normalize());
    let scale = s.scale as f64;
    Some(xform::Xf {
        m: r * scale,
        t: s.translation.as_dvec3(),
        scale,
    })
}

/// Eye height above the floor of an interior, in metres (MGF's unit).
const EYE_HEIGHT: f64 = 1.6;

/// The default camera of an MGF scene, which has none of its own.
///
/// - An **interior** gets a viewpoint inside it. A scene is an interior when it has emitters,
///   every emitter's centre lies inside the bounds (not within 1% of their extent of a side
///   across the up axis), and there is geometry around the viewpoint: rays from it along both
///   directions of the two horizontal axes and straight up all meet a surface. The up axis is
///   the axis along which the bounds are thinnest (MGF has no convention; a floor plan is wider
///   than it is tall). The viewpoint is the centre of the bounds across the up axis, at eye
///   height: 1.6 m (MGF units are metres) above the bottom of the bounds, at most half their height. It looks
///   along the longest horizontal axis (towards +), with a 60 degree vertical field of view.
/// - Anything else is seen from outside: looking along +z at the centre of the bounds from the
///   -z side, a little above the centre, with +y up, a 45 degree vertical field of view, far
///   enough back that the bounding sphere fits the view.
///
/// Both are 512 x 512 pixels with exposure 1.
pub fn default_camera(imported: &Imported) -> Camera {
    let (lo, hi) =
        imported
            .objects
            .iter()
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), o| {
                let b = o.shape.bounds();
                (lo.min(b.min), hi.max(b.max))
            });
    interior_camera(imported, lo.as_dvec3(), hi.as_dvec3())
        .unwrap_or_else(|| camera_for_bounds(lo.as_dvec3(), hi.as_dvec3()))
}

/// The interior viewpoint of [`default_camera`], or `None` when the scene is not an interior.
fn interior_camera(imported: &Imported, lo: DVec3, hi: DVec3) -> Option<Camera> {
    if !(lo.is_finite() && hi.is_finite() && lo.cmplt(hi).all()) {
        return None;
    }
    let ext = hi - lo;
    let up = (0..3).min_by(|&a, &b| ext[a].total_cmp(&ext[b]))?;
    let (h1, h2) = ((up + 1) % 3, (up + 2) % 3);
    let emissive = |o: &crate::scene::Object| {
        imported
            .materials
            .get(o.material.0 as usize)
            .is_some_and(|m| m.is_emissive())
    };
    let mut emitters = imported.objects.iter().filter(|o| emissive(o)).peekable();
    emitters.peek()?;
    for o in emitters {
        let c = o.shape.bounds().center().as_dvec3();
        for a in [h1, h2] {
            let margin = 0.01 * ext[a];
            if c[a] <= lo[a] + margin || c[a] >= hi[a] - margin {
                return None;
            }
        }
    }
    let mut eye = (lo + hi) * 0.5;
    eye[up] = lo[up] + EYE_HEIGHT.min(0.5 * ext[up]);
    let axis = |a: usize, sign: f64| {
        let mut d = DVec3::ZERO;
        d[a] = sign;
        d
    };
    let enclosed = [
        axis(h1, 1.0),
        axis(h1, -1.0),
        axis(h2, 1.0),
        axis(h2, -1.0),
        axis(up, 1.0),
    ]
    .iter()
    .all(|d| {
        let ray = crate::geometry::Ray::new(eye.as_vec3(), d.as_vec3());
        imported
            .objects
            .iter()
            .any(|o| o.shape.intersect_t(&ray, 0.0, f32::INFINITY).is_some())
    });
    if !enclosed {
        return None;
    }
    let long = if ext[h1] >= ext[h2] { h1 } else { h2 };
    let target = eye + axis(long, 0.5 * ext[long]);
    Some(Camera {
        eye: eye.as_vec3(),
        target: target.as_vec3(),
        up: axis(up, 1.0).as_vec3(),
        vfov: 60.0,
        width: 512,
        height: 512,
        exposure: 1.0,
    })
}

fn camera_for_bounds(lo: DVec3, hi: DVec3) -> Camera {
    let vfov = 45.0f64;
    let (centre, radius) = if lo.cmple(hi).all() && lo.is_finite() && hi.is_finite() {
        ((lo + hi) * 0.5, ((hi - lo).length() * 0.5).max(1e-3))
    } else {
        (DVec3::ZERO, 1.0)
    };
    let dist = radius / (vfov.to_radians() * 0.5).sin() * 1.05;
    let eye = centre + DVec3::new(0.0, 0.2, -1.0).normalize() * dist;
    Camera {
        eye: eye.as_vec3(),
        target: centre.as_vec3(),
        up: Vec3::Y,
        vfov: vfov as f32,
        width: 512,
        height: 512,
        exposure: 1.0,
    }
}

/// A finite decimal number.
fn parse_number(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("\"{s}\" is not a finite number")),
        Err(_) => Err(format!("\"{s}\" is not a number")),
    }
}

/// A decimal integer.
fn parse_int(s: &str) -> Result<i64, String> {
    s.parse::<i64>()
        .map_err(|_| format!("\"{s}\" is not an integer"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    fn parse(text: &str) -> Result<interp::Loader, SceneError> {
        let mut l = interp::Loader::new(xform::Xf::IDENTITY, MgfOptions::default());
        l.run_text(text, &PathBuf::from("/nonexistent/t.mgf"))?;
        Ok(l)
    }

    fn prims(text: &str) -> Vec<geom::Prim> {
        parse(text)
            .unwrap()
            .pending
            .into_iter()
            .map(|p| p.prim)
            .collect()
    }

    #[test]
    fn numbers() {
        assert_eq!(parse_number("1e-3"), Ok(1e-3));
        assert_eq!(parse_number(".5"), Ok(0.5));
        assert!(parse_number("nan").is_err());
        assert!(parse_number("inf").is_err());
        assert!(parse_number("1,5").is_err());
    }

    #[test]
    fn nested_xf_applies_inner_first() {
        let p = prims("v a =\np 1 0 0\nxf -t 10 0 0\nxf -rz 90\nsph a 1\nxf\nxf\n");
        match &p[0] {
            geom::Prim::Sphere { center, .. } => {
                assert!((*center - DVec3::new(10.0, 1.0, 0.0)).length() < 1e-9)
            }
            _ => panic!(),
        }
    }

    #[test]
    fn spec_ring_example() {
        // Section 2.2.2: the ring centre is (5,-10,0) with normal (0,0,-1).
        let p =
            prims("xf -t 5 0 0\nv v1 =\n\tp 0 10 0\n\tn 0 0 1\nxf -rx 180\nring v1 0 2\nxf\nxf\n");
        match &p[0] {
            geom::Prim::Disc { center, normal, .. } => {
                assert!(
                    (*center - DVec3::new(5.0, -10.0, 0.0)).length() < 1e-9,
                    "{center}"
                );
                assert!((*normal - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-9);
            }
            _ => panic!(),
        }
    }

    #[test]
    fn spec_array_example() {
        let p = prims("v v0 =\n\tp 0 0 0\nxf -a 3 -t 1 0 0 -a 4 -t 0 1 0 -a 5 -t 0 0 1 -i 1 -t 15 30 45\nsph v0 0.1\nxf\n");
        assert_eq!(p.len(), 60);
    }

    #[test]
    fn materials_snapshot_at_use() {
        let l = parse("m a =\nrd .5\nv x =\np 0 0 0\nsph x 1\nm a\nrd .25\nsph x 1\nsph x 2\n")
            .unwrap();
        assert_eq!(l.out_materials.len(), 2);
        assert!((l.out_materials[0].diffuse.x - 0.5).abs() < 1e-6);
        assert!((l.out_materials[1].diffuse.x - 0.25).abs() < 1e-6);
        assert_eq!(l.pending[1].material, l.pending[2].material);
    }

    /// The real files parse (without converting to shapes, so this needs no geometry code).
    #[test]
    fn shared_scenes_parse() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes-mgf");
        let mut files = vec![Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/soda/soda.mgf")];
        let mut stack = vec![root];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
                let p = e.path();
                if p.is_dir() {
                    stack.push(p);
                } else if p.extension().is_some_and(|x| x == "mgf") {
                    files.push(p);
                }
            }
        }
        for f in files.iter().filter(|f| f.exists()) {
            let text = std::fs::read_to_string(f).unwrap();
            let t = std::time::Instant::now();
            let mut l = interp::Loader::new(xform::Xf::IDENTITY, MgfOptions::default());
            let r = l.run_text(&text, f);
            eprintln!("parsed in {:.2} ms", t.elapsed().as_secs_f64() * 1e3);
            assert!(r.is_ok(), "{}: {:?}", f.display(), r.err());
            eprintln!(
                "{}: {} prims, {:?}, {} warnings",
                f.display(),
                l.pending.len(),
                l.stats,
                l.warnings.total()
            );
            for w in l.warnings.lines().iter().take(8) {
                eprintln!("   {w}");
            }
        }
    }

    #[test]
    fn default_camera_sees_bounds() {
        let c = camera_for_bounds(DVec3::splat(-1.0), DVec3::splat(1.0));
        assert!(c.eye.z < -1.0);
        assert_eq!(c.target, Vec3::ZERO);
    }
}
