//! `[[objects]]`: the six analytic shapes.

use super::table::{vec3, Ctx, Field, Tbl};
use crate::geometry::{Cone, Cylinder, Disc, GeometryError, Polygon, Quad, Shape, Sphere};
use crate::scene::{MaterialId, Object, SceneError};
use glam::Vec3;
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
        let keys: &[&str] = match kind {
            "quad" => &["origin", "u", "v"],
            "polygon" => &["vertices"],
            "sphere" => &["center", "radius"],
            "cylinder" => &["base", "top", "radius"],
            "cone" => &["base", "base_radius", "top", "top_radius"],
            "disc" => &["center", "normal", "radius", "inner_radius"],
            _ => {
                return Err(shape_f.err(format!(
                    "is an unknown shape \"{kind}\": expected one of {}",
                    SHAPES.join(", ")
                )))
            }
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

/// A constructor's error for an object whose parameters were checked one by one: what is
/// left involves several keys, so it is reported at the object's header.
fn geometry_err(t: &Tbl, e: GeometryError) -> SceneError {
    t.err(format!("{}: {e}", t.what))
}

fn positive(f: &Field) -> Result<f32, SceneError> {
    let r = f.f32()?;
    if r > 0.0 {
        Ok(r)
    } else {
        Err(f.err(format!("must be > 0 (got {r})")))
    }
}

fn non_negative(f: &Field) -> Result<f32, SceneError> {
    let r = f.f32()?;
    if r >= 0.0 {
        Ok(r)
    } else {
        Err(f.err(format!("must be >= 0 (got {r})")))
    }
}

/// The end points of an axis: `top` must differ from `base`.
fn axis(t: &Tbl) -> Result<(Vec3, Vec3), SceneError> {
    let base = t.req("base")?.vec3()?;
    let top_f = t.req("top")?;
    let top = top_f.vec3()?;
    if (top - base).length() <= 0.0 {
        return Err(top_f.err("must differ from base: the axis has zero length"));
    }
    Ok((base, top))
}

fn read_shape(kind: &str, t: &Tbl) -> Result<Vec<Shape>, SceneError> {
    let shape = match kind {
        "quad" => {
            let origin = t.req("origin")?.vec3()?;
            let u = t.req("u")?.vec3()?;
            let v = t.req("v")?.vec3()?;
            if u.cross(v).length() <= 1e-6 * u.length() * v.length() || u.cross(v) == Vec3::ZERO {
                return Err(t.err(format!(
                    "{} has zero area: u and v must be non-zero and not parallel",
                    t.what
                )));
            }
            Shape::Quad(Quad::new(origin, u, v).map_err(|e| geometry_err(t, e))?)
        }
        "polygon" => return read_polygon(t),
        "sphere" => {
            let center = t.req("center")?.vec3()?;
            let radius = positive(&t.req("radius")?)?;
            Shape::Sphere(Sphere::new(center, radius).map_err(|e| geometry_err(t, e))?)
        }
        "cylinder" => {
            let (base, top) = axis(t)?;
            let radius = positive(&t.req("radius")?)?;
            Shape::Cylinder(Cylinder::new(base, top, radius).map_err(|e| geometry_err(t, e))?)
        }
        "cone" => {
            let (base, top) = axis(t)?;
            let base_radius = non_negative(&t.req("base_radius")?)?;
            let top_f = t.req("top_radius")?;
            let top_radius = non_negative(&top_f)?;
            if base_radius == 0.0 && top_radius == 0.0 {
                return Err(top_f.err("and base_radius are both 0: at most one radius may be 0"));
            }
            Shape::Cone(
                Cone::new(base, base_radius, top, top_radius).map_err(|e| geometry_err(t, e))?,
            )
        }
        "disc" => {
            let center = t.req("center")?.vec3()?;
            let normal_f = t.req("normal")?;
            let normal = normal_f.vec3()?;
            if normal.length() <= 0.0 {
                return Err(normal_f.err("must be a non-zero vector"));
            }
            let radius = positive(&t.req("radius")?)?;
            let inner_radius = match t.get("inner_radius") {
                None => 0.0,
                Some(f) => {
                    let r = non_negative(&f)?;
                    if r >= radius {
                        return Err(f.err(format!("must be < radius = {radius} (got {r})")));
                    }
                    r
                }
            };
            Shape::Disc(
                Disc::new(center, normal.normalize(), radius, inner_radius)
                    .map_err(|e| geometry_err(t, e))?,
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
    // at most 4 vertices by the geometry module; each piece becomes an object.
    let pieces = Polygon::split_convex(&vertices).map_err(|e| {
        let numbering = match e {
            GeometryError::NonPlanar { .. } | GeometryError::NonConvex(_) => {
                " (vertices are numbered from 0)"
            }
            _ => "",
        };
        f.err(format!("do not form a valid polygon: {e}{numbering}"))
    })?;
    if pieces.is_empty() {
        return Err(f.err("do not form a valid polygon: zero area"));
    }
    Ok(pieces.into_iter().map(Shape::Polygon).collect())
}
