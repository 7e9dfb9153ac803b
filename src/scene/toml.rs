//! Placeholder: the scene-loader work replaces this file.
use super::*;

/// Loads a TOML scene file.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let _ = path;
    todo!()
}
