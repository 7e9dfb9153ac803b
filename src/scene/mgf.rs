//! Placeholder: the MGF work replaces this file (it may become a folder `mgf/`).
use super::*;

/// Loads an MGF file as a whole scene with a default camera.
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    let _ = path;
    todo!()
}

/// Reads the objects and materials of an MGF file, placed with `xf`.
pub fn load_objects(path: &Path, xf: &Similarity) -> Result<Imported, SceneError> {
    let _ = (path, xf);
    todo!()
}
