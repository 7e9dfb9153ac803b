//! `[[objects]]`: the six analytic shapes.

use super::table::{vec3, Ctx, Field, Tbl};
use crate::geometry::{Cone, Cylinder, Disc, GeometryError, Polygon, Quad, Shape, Sphere};
use crate::scene::{MaterialId, Object, SceneError};
use std::collections::HashMap;

const SHAPES: [&str; 6] = ["quad", "polygon", "sphere", "cylinder", "cone", "disc"];
const COMMON: [&str; 3] = ["shape", "material", "name"];

/// Reads the `objects` array (of tables).
pub(super) fn read_objects(
    cx: &Ctx,
    field: &Field,
    material_ids: &HashMap<String, usize>,
) -> Result<Vec<Object>, SceneError> {
    let items = field.array("an array of tables ([[objects]])")?;
    let mut objects = Vec::new();
    let mut names: HashMap<&str, usize> = HashMap::new();
    for (i, item) in items.iter().enumerate() {
        let t = Tbl::new(
            cx,
            item,
            field.line_of(item),
            format!("[[objects]] #{}", i + 1),
        )?;
        let name = match t.get("name") {
            None => None,
            Some(f) => {
                let name = f.str()?;
                if let Some(first) = names.insert(name, f.line) {
                    return Err(f.err(format!(
                        "is \"{name}\", already the name of the object at line {first}: \
                         object names must be unique"
                    )));
                }
                Some(name)
            }
        };
        let shape_f = t.req("shape")?;
        let kind = shape_f.str()?;
        let what = match name {
            Some(n) => format!("{kind} \"{n}\" ([[objects]] #{})", i + 1),
            None => format!("{kind} ([[objects]] #{})", i + 1),
        };
        let t = t.with_what(what);
        let Some(keys) = shape_keys(kind) else {
            return Err(shape_f.err(format!(
                "is an unknown shape \"{kind}\": expected one of {}",
                SHAPES.join(", ")
            )));
        };
        let allowed: Vec<&str> = COMMON.iter().chain(keys).copied().collect();
        t.only(&allowed)?;

        let material_f = t.req("material")?;
        let material_name = material_f.str()?;
        let material = match material_ids.get(material_name) {
            Some(&id) => MaterialId(id as u32),
            None => {
                let mut known: Vec<&str> = material_ids.keys().map(String::as_str).collect();
                known.sort_unstable();
                let known = if known.is_empty() {
                    "the file defines no [materials.*]".to_string()
                } else {
                    format!("defined materials: {}", known.join(", "))
                };
                return Err(material_f.err(format!(
                    "names the unknown material \"{material_name}\" ({known})"
                )));
            }
        };
        // A polygon of more than 4 vertices becomes several objects (its pieces), which all
        // carry its name: names are unique per [[objects]] entry, not per piece.
        let name = name.map(str::to_string);
        for shape in read_shape(kind, &t)? {
            objects.push(Object {
                shape,
                material,
                name: name.clone(),
            });
        }
    }
    Ok(objects)
}

/// Where and how a constructor's [`GeometryError`] is reported.
///
/// The loader does not re-check geometry: the constructors do that (in f64, at any scale), and
/// this maps their answer to the key it is about. The key is the first word of the error's
/// `what` (after the shape's name: `"disc normal length"` -> `normal`), or, for a degenerate
/// shape, the key given in [`DEGENERATE`]. Anything else, or a key the table does not have,
/// is reported at the object's header with the constructor's own message.
fn geometry_err(kind: &str, t: &Tbl, e: GeometryError) -> SceneError {
    let at_header = |e: &GeometryError| match e {
        GeometryError::NotFinite(_) => t.err(format!(
            "{}: {e} (the shape is too large for 32-bit floats)",
            t.what
        )),
        _ => t.err(format!("{}: {e}", t.what)),
    };
    match &e {
        GeometryError::NotPositive { what, value } => match named_key(kind, t, what) {
            // A cone's radii may be 0 (one of them): the constructor only rejects negatives.
            Some((f, "")) if kind == "cone" => f.err(format!(
                "must be >= 0 (got {value}); at most one of base_radius and top_radius may be 0"
            )),
            Some((f, "")) => f.err(format!("must be > 0 (got {value})")),
            Some((f, rest)) => f.err(format!("must have {rest} > 0 (got {value})")),
            None => at_header(&e),
        },
        GeometryError::NotFinite(what) => match named_key(kind, t, what) {
            Some((f, "")) => f.err("must be a finite number"),
            Some((f, rest)) => f.err(format!("must have a finite {rest}")),
            None => at_header(&e),
        },
        GeometryError::Invalid(msg) => {
            // Messages phrased "<shape> <key> must ...": the rest completes "<key> in <object>".
            let field = msg
                .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .find_map(|word| t.get(word).filter(|_| is_key(kind, word)));
            match field {
                Some(f) => {
                    let prefix = format!("{kind} {} ", f.name());
                    match msg.strip_prefix(&prefix) {
                        Some(rest) => f.err(rest),
                        None => f.err(format!("is invalid: {msg}")),
                    }
                }
                None => at_header(&e),
            }
        }
        GeometryError::Degenerate("quad (zero area)") => t.err(format!(
            "{} has zero area: u and v must be non-zero and not parallel (and not negligible \
             next to origin at f32 precision)",
            t.what
        )),
        GeometryError::Degenerate(detail) => DEGENERATE
            .iter()
            .filter(|(phrase, _, _)| detail.contains(phrase))
            .find_map(|&(_, key, msg)| Some(t.get(key).filter(|_| is_key(kind, key))?.err(msg)))
            .unwrap_or_else(|| at_header(&e)),
        GeometryError::NonPlanar { .. } | GeometryError::NonConvex(_) => at_header(&e),
    }
}

/// Degenerate shapes the loader explains at a key: (phrase of the constructor's detail, key,
/// message completing "<key> in <object>").
const DEGENERATE: [(&str, &str, &str); 4] = [
    (
        "base == top",
        "top",
        "must differ from base: the axis has zero length (or is below the f32 resolution at \
         this position)",
    ),
    (
        "both radii",
        "top_radius",
        "and base_radius are both 0: at most one radius may be 0",
    ),
    (
        "inner radius ~ radius",
        "inner_radius",
        "is too close to radius: the ring is too thin to resolve (inner_radius must be clearly \
         below radius)",
    ),
    (
        "radius below f32 resolution",
        "radius",
        "is too small to resolve in f32 at this position (it must be more than a few ulps of \
         the coordinates)",
    ),
];

/// True when `key` is one of the shape keys of `kind`.
fn is_key(kind: &str, key: &str) -> bool {
    shape_keys(kind).is_some_and(|keys| keys.contains(&key))
}

/// The field a constructor's `what` (`"<shape> <key> [rest]"`) names, and the rest.
fn named_key<'a, 'w>(kind: &str, t: &Tbl<'a>, what: &'w str) -> Option<(Field<'a>, &'w str)> {
    let what = what.strip_prefix(kind).unwrap_or(what).trim_start();
    let (key, rest) = what.split_once(' ').unwrap_or((what, ""));
    if !is_key(kind, key) {
        return None;
    }
    Some((t.get(key)?, rest))
}

/// The keys of each shape (besides shape, material and name).
fn shape_keys(kind: &str) -> Option<&'static [&'static str]> {
    Some(match kind {
        "quad" => &["origin", "u", "v"],
        "polygon" => &["vertices"],
        "sphere" => &["center", "radius"],
        "cylinder" => &["base", "top", "radius"],
        "cone" => &["base", "base_radius", "top", "top_radius"],
        "disc" => &["center", "normal", "radius", "inner_radius"],
        _ => return None,
    })
}

fn read_shape(kind: &str, t: &Tbl) -> Result<Vec<Shape>, SceneError> {
    let vec3 = |key: &str| t.req(key)?.vec3();
    let f32 = |key: &str| t.req(key)?.f32();
    let err = |e| geometry_err(kind, t, e);
    let shape = match kind {
        "quad" => Shape::Quad(Quad::new(vec3("origin")?, vec3("u")?, vec3("v")?).map_err(err)?),
        "polygon" => return read_polygon(t),
        "sphere" => Shape::Sphere(Sphere::new(vec3("center")?, f32("radius")?).map_err(err)?),
        "cylinder" => Shape::Cylinder(
            Cylinder::new(vec3("base")?, vec3("top")?, f32("radius")?).map_err(err)?,
        ),
        "cone" => Shape::Cone(
            Cone::new(
                vec3("base")?,
                f32("base_radius")?,
                vec3("top")?,
                f32("top_radius")?,
            )
            .map_err(err)?,
        ),
        "disc" => {
            let inner_radius = match t.get("inner_radius") {
                None => 0.0,
                Some(f) => f.f32()?,
            };
            // The normal is normalised by the constructor (in f64, so any finite non-zero
            // vector works).
            Shape::Disc(
                Disc::new(
                    vec3("center")?,
                    vec3("normal")?,
                    f32("radius")?,
                    inner_radius,
                )
                .map_err(err)?,
            )
        }
        other => return Err(t.err(format!("unknown shape \"{other}\""))),
    };
    Ok(vec![shape])
}

fn read_polygon(t: &Tbl) -> Result<Vec<Shape>, SceneError> {
    let f = t.req("vertices")?;
    let items = f.array("an array of at least 3 points [[x, y, z], ...]")?;
    if items.len() < 3 {
        return Err(f.err(format!(
            "must have at least 3 vertices (got {})",
            items.len()
        )));
    }
    let mut vertices = Vec::with_capacity(items.len());
    for (i, item) in items.iter().enumerate() {
        let v = vec3(&item.node)
            .map_err(|e| f.err(format!("(vertex {}, line {}) {e}", i + 1, f.line_of(item))))?;
        vertices.push(v);
    }
    // Validated as a whole (planar, convex, non-zero area) and split into a fan of pieces of
    // at most 4 vertices by the geometry module; each piece becomes an object. Errors are
    // reported at the key; vertices are numbered from 1 as in the messages above, with the
    // line of the one to fix.
    let vertex = |i: usize| match items.get(i) {
        Some(item) => format!("vertex {} (line {})", i + 1, f.line_of(item)),
        None => format!("vertex {}", i + 1),
    };
    let pieces = Polygon::split_convex(&vertices).map_err(|e| {
        let why = match e {
            GeometryError::NonPlanar {
                vertex: i,
                distance,
            } => format!(
                "the polygon is not planar: {} is {distance} off the plane of the others \
                 (all vertices must lie in one plane)",
                vertex(i)
            ),
            GeometryError::NonConvex(i) => format!(
                "the polygon is not convex: its outline turns the other way at {} (vertices \
                 must go counter-clockwise round a convex outline, seen from the front)",
                vertex(i)
            ),
            GeometryError::Degenerate(_) => {
                format!("{e} (the vertices must span a non-zero area, with no vertex repeated)")
            }
            e => e.to_string(),
        };
        f.err(format!("do not form a valid polygon: {why}"))
    })?;
    if pieces.is_empty() {
        return Err(f.err("do not form a valid polygon: zero area"));
    }
    Ok(pieces.into_iter().map(Shape::Polygon).collect())
}
