//! `[[import]]`: objects and materials of another file (MGF), placed with a similarity.

use super::table::{Ctx, Field, Tbl};
use super::tree::Node;
use crate::material::Material;
use crate::scene::SceneError;
use crate::scene::{mgf, MaterialId, Object, Similarity};
use glam::Quat;
use std::collections::HashMap;

/// Reads the `import` array and appends each imported file's materials, objects and warnings.
/// An import is read strictly when `options` asks for it or its own `strict = true` does.
pub(super) fn read_imports(
    cx: &Ctx,
    options: &mgf::MgfOptions,
    field: &Field,
    material_ids: &HashMap<String, usize>,
    materials: &mut Vec<Material>,
    objects: &mut Vec<Object>,
    warnings: &mut Vec<String>,
) -> Result<(), SceneError> {
    let items = field.array("an array of tables ([[import]])")?;
    for (i, item) in items.iter().enumerate() {
        let t = Tbl::new(
            cx,
            item,
            field.line_of(item),
            format!("[[import]] #{}", i + 1),
        )?;
        t.only(&[
            "file",
            "scale",
            "rotate",
            "translate",
            "materials",
            "exclude_materials",
            "strict",
        ])?;
        let file_f = t.req("file")?;
        let file = file_f.str()?;
        let is_mgf = std::path::Path::new(file)
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("mgf"));
        if !is_mgf {
            return Err(file_f.err(format!(
                "is \"{file}\": only MGF files (.mgf) can be imported"
            )));
        }
        let path = match cx.file.parent() {
            Some(dir) => dir.join(file),
            None => file.into(),
        };

        let scale = match t.get("scale") {
            None => 1.0,
            Some(f) => {
                let s = f.f32()?;
                if s <= 0.0 {
                    return Err(f.err(format!("must be > 0 (got {s})")));
                }
                s
            }
        };
        let rotation = match t.get("rotate") {
            None => Quat::IDENTITY,
            Some(f) => {
                let r = f.vec3()?;
                // About x first, then y, then z (fixed world axes).
                Quat::from_rotation_z(r.z.to_radians())
                    * Quat::from_rotation_y(r.y.to_radians())
                    * Quat::from_rotation_x(r.x.to_radians())
            }
        };
        let translation = match t.get("translate") {
            None => glam::Vec3::ZERO,
            Some(f) => f.vec3()?,
        };

        // Overrides: imported material name -> (material id in this file, line).
        let mut overrides: HashMap<&str, (usize, usize)> = HashMap::new();
        if let Some(f) = t.get("materials") {
            let table = f.table(format!("[import.materials] of {}", t.what))?;
            for entry in table.fields() {
                let ours = entry.str()?;
                let Some(&id) = material_ids.get(ours) else {
                    return Err(entry.err(format!(
                        "names \"{ours}\", which is not a material of this file \
                         (define it as [materials.{ours}])"
                    )));
                };
                overrides.insert(entry.name(), (id, entry.line));
            }
        }

        // Materials whose objects are dropped (e.g. lights the wrapper replaces).
        let mut excluded: HashMap<&str, usize> = HashMap::new();
        if let Some(f) = t.get("exclude_materials") {
            for (index, item) in f.array("an array of material names")?.iter().enumerate() {
                let line = f.line_of(item);
                match &item.node {
                    Node::Str(s) => {
                        if overrides.contains_key(s.as_str()) {
                            return Err(f.err_at(
                                line,
                                format!("names \"{s}\", which [import.materials] also overrides"),
                            ));
                        }
                        excluded.insert(s.as_str(), line);
                    }
                    other => {
                        return Err(f.err_at(
                            line,
                            format!(
                                "must be an array of material names: element {} is {}",
                                index + 1,
                                other.type_name()
                            ),
                        ))
                    }
                }
            }
        }

        let xf = Similarity {
            scale,
            rotation,
            translation,
        };
        let strict = match t.get("strict") {
            None => false,
            Some(f) => f.bool()?,
        };
        let options = mgf::MgfOptions {
            strict: options.strict || strict,
        };
        let (imported, _) = mgf::load_objects_with(&path, &xf, &options)?;

        // Imported material index -> this scene's id; None for excluded materials.
        let mut remap: Vec<Option<MaterialId>> = Vec::with_capacity(imported.materials.len());
        let mut seen = std::collections::HashSet::new();
        for m in imported.materials {
            if excluded.contains_key(m.name.as_str()) {
                seen.insert(m.name.clone());
                remap.push(None);
                continue;
            }
            match overrides.get(m.name.as_str()) {
                Some(&(id, _)) => {
                    seen.insert(m.name.clone());
                    remap.push(Some(MaterialId(id as u32)));
                }
                None => {
                    remap.push(Some(MaterialId(materials.len() as u32)));
                    materials.push(m);
                }
            }
        }
        let mut unused: Vec<(&str, usize)> = overrides
            .iter()
            .map(|(name, &(_, line))| (*name, line))
            .chain(excluded.iter().map(|(name, &line)| (*name, line)))
            .filter(|(name, _)| !seen.contains(*name))
            .collect();
        unused.sort_by_key(|&(_, line)| line);
        for (name, line) in unused {
            warnings.push(format!(
                "{}:{line}: {} has no material \"{name}\" to override or exclude",
                cx.file.display(),
                path.display()
            ));
        }
        for mut o in imported.objects {
            let slot = remap.get(o.material.0 as usize).ok_or_else(|| {
                file_f.err(format!(
                    "imports an object with material index {} out of range (a bug in the \
                     importer)",
                    o.material.0
                ))
            })?;
            if let Some(id) = *slot {
                o.material = id;
                objects.push(o);
            }
        }
        warnings.extend(imported.warnings);
    }
    Ok(())
}
