//! Camera paths: keyframes of a walk through a scene, which `stream --camera-path` follows and
//! `view` records.
//!
//! The file format is one keyframe a line, `t ex ey ez tx ty tz` (time in seconds, the eye,
//! the point looked at; whitespace or commas between the numbers), with `#` comments:
//!
//! ```text
//! # radcast view camera path: t ex ey ez tx ty tz
//! 0   278 273 -800   278 273 0
//! 2.5 300 273 -600   278 273 0
//! ```
//!
//! Invariants of a [`CameraPath`]: at least one key, times strictly increasing, every number
//! finite, the eye never on its target. Between keys the camera follows a Catmull-Rom spline
//! (clamped at the ends). Read errors are [`SceneError`]s with the file and the line.

use super::{Camera, SceneError};
use glam::Vec3;
use std::fmt::Write as _;
use std::path::Path;

/// One keyframe of a camera path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Key {
    /// Time (s).
    pub t: f32,
    /// Eye position.
    pub eye: Vec3,
    /// Point looked at.
    pub target: Vec3,
}

/// A checked camera path (see the module docs for its invariants).
#[derive(Clone, Debug)]
pub struct CameraPath {
    keys: Vec<Key>,
    /// The file the keys were read from and each key's line, for errors found later (a
    /// key that looks along the scene camera's up axis); `None` for keys made in code.
    source: Option<(std::path::PathBuf, Vec<usize>)>,
}

/// Two paths are equal when their keys are (wherever they were read from).
impl PartialEq for CameraPath {
    fn eq(&self, other: &Self) -> bool {
        self.keys == other.keys
    }
}

impl CameraPath {
    /// A path through `keys`, checked as a file's keys are; the error is a sentence that
    /// names the first bad key (counted from 1).
    pub fn new(keys: Vec<Key>) -> Result<Self, String> {
        if keys.is_empty() {
            return Err("no keyframes".into());
        }
        for (i, k) in keys.iter().enumerate() {
            check_key(k, i.checked_sub(1).map(|j| &keys[j]))
                .map_err(|e| format!("key {}: {e}", i + 1))?;
        }
        Ok(CameraPath { keys, source: None })
    }

    /// Reads a camera path file (format in the module docs).
    pub fn read(path: &Path) -> Result<Self, SceneError> {
        let bytes = crate::imaging::io::read_capped(path, crate::imaging::io::MAX_INPUT_BYTES)
            .map_err(|e| SceneError::new(path, 0, format!("cannot read the camera path: {e}")))?;
        let text = String::from_utf8(bytes)
            .map_err(|e| SceneError::new(path, 0, format!("the camera path is not UTF-8: {e}")))?;
        Self::parse(&text, path)
    }

    /// Parses the text of a camera path file; `path` names it in errors.
    pub fn parse(text: &str, path: &Path) -> Result<Self, SceneError> {
        let mut keys: Vec<Key> = Vec::new();
        let mut lines = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let err = |m: String| SceneError::new(path, n + 1, m);
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            let v: Vec<f32> = line
                .split(|c: char| c == ',' || c.is_whitespace())
                .filter(|s| !s.is_empty())
                .map(|s| s.parse::<f32>())
                .collect::<Result<_, _>>()
                .map_err(|e| err(e.to_string()))?;
            if v.len() != 7 || v.iter().any(|x| !x.is_finite()) {
                return Err(err(
                    "a keyframe is 7 finite numbers: t ex ey ez tx ty tz".into()
                ));
            }
            let k = Key {
                t: v[0],
                eye: Vec3::new(v[1], v[2], v[3]),
                target: Vec3::new(v[4], v[5], v[6]),
            };
            check_key(&k, keys.last()).map_err(err)?;
            keys.push(k);
            lines.push(n + 1);
        }
        if keys.is_empty() {
            return Err(SceneError::new(path, 0, "no keyframes"));
        }
        Ok(CameraPath {
            keys,
            source: Some((path.to_path_buf(), lines)),
        })
    }

    /// Checks every key against the camera the path moves (`base`, whose `up` it keeps):
    /// a key that looks along the up axis has no horizon to orient its image by, as the
    /// same camera in a scene file is refused. The error names the key's file and line
    /// (for a path made in code, key `k` counted from 1 as line `k`).
    pub fn check_against(&self, base: &Camera) -> Result<(), SceneError> {
        let up = base.up.normalize_or_zero();
        for (i, k) in self.keys.iter().enumerate() {
            let forward = (k.target - k.eye).normalize_or_zero();
            if forward.cross(up).length() < 1e-6 {
                let (file, line) = match &self.source {
                    Some((f, lines)) => (f.clone(), lines.get(i).copied().unwrap_or(0)),
                    None => (std::path::PathBuf::from("camera path"), i + 1),
                };
                return Err(SceneError::new(
                    file,
                    line,
                    format!(
                        "the keyframe looks along the camera's up axis {:?}: its image has no up direction (move the target off the vertical)",
                        base.up.to_array()
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The keyframes, in time order.
    pub fn keys(&self) -> &[Key] {
        &self.keys
    }

    /// The path as the text of a camera path file, which [`CameraPath::parse`] reads back.
    pub fn to_text(&self, title: &str) -> String {
        let mut s = format!("# {title}: t ex ey ez tx ty tz\n");
        for k in &self.keys {
            let _ = writeln!(
                s,
                "{} {} {} {} {} {} {}",
                k.t, k.eye.x, k.eye.y, k.eye.z, k.target.x, k.target.y, k.target.z
            );
        }
        s
    }

    /// The camera at time `t`: `base` (its lens and image settings) moved along the path by
    /// Catmull-Rom through the keyframes, clamped at the ends.
    pub fn camera_at(&self, base: &Camera, t: f32) -> Camera {
        let keys = &self.keys;
        let mut cam = base.clone();
        let last = keys.len() - 1;
        let i = keys
            .partition_point(|k| k.t <= t)
            .saturating_sub(1)
            .min(last);
        let (a, b) = (keys[i], keys[(i + 1).min(last)]);
        let u = if b.t > a.t {
            ((t - a.t) / (b.t - a.t)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let p0 = keys[i.saturating_sub(1)];
        let p3 = keys[(i + 2).min(last)];
        let cr = |p0: Vec3, p1: Vec3, p2: Vec3, p3: Vec3| {
            let (u2, u3) = (u * u, u * u * u);
            0.5 * ((2.0 * p1)
                + (p2 - p0) * u
                + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * u2
                + (3.0 * p1 - p0 - 3.0 * p2 + p3) * u3)
        };
        cam.eye = cr(p0.eye, a.eye, b.eye, p3.eye);
        cam.target = cr(p0.target, a.target, b.target, p3.target);
        if (cam.eye - cam.target).length() <= 1e-6 {
            cam.target = cam.eye + (b.target - b.eye);
        }
        cam
    }
}

/// Checks one key against the key before it.
fn check_key(k: &Key, prev: Option<&Key>) -> Result<(), String> {
    if !(k.t.is_finite() && k.eye.is_finite() && k.target.is_finite()) {
        return Err("a keyframe's numbers must be finite".into());
    }
    if (k.eye - k.target).length() <= 0.0 {
        return Err("eye and target coincide".into());
    }
    if prev.is_some_and(|p| k.t <= p.t) {
        return Err("times must increase".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(t: f32, x: f32) -> Key {
        Key {
            t,
            eye: Vec3::new(x, 0.0, 0.0),
            target: Vec3::new(x, 0.0, 1.0),
        }
    }

    #[test]
    fn text_round_trips() {
        let p = CameraPath::new(vec![key(0.0, 0.0), key(1.5, 2.25), key(3.0, -1.0)]).unwrap();
        let back = CameraPath::parse(&p.to_text("test"), Path::new("t.txt")).unwrap();
        assert_eq!(back, p);
    }

    #[test]
    fn errors_name_the_line() {
        let e = CameraPath::parse("# c\n0 0 0 0 0 0 1\n0 0 0 0 0 0 1\n", Path::new("p.txt"))
            .unwrap_err();
        assert_eq!((e.line, e.message.as_str()), (3, "times must increase"));
        let e = CameraPath::parse("\n1 2 3\n", Path::new("p.txt")).unwrap_err();
        assert_eq!(e.line, 2);
        let e = CameraPath::parse("0 1 1 1 1 1 1\n", Path::new("p.txt")).unwrap_err();
        assert!(e.to_string().starts_with("p.txt:1: eye and target"), "{e}");
        let e = CameraPath::parse("# nothing\n", Path::new("p.txt")).unwrap_err();
        assert_eq!(e.line, 0);
        assert!(CameraPath::new(vec![key(1.0, 0.0), key(1.0, 1.0)]).is_err());
    }

    #[test]
    fn a_key_looking_along_up_is_an_error_at_its_line() {
        let base = Camera {
            eye: Vec3::ZERO,
            target: Vec3::Z,
            up: Vec3::Y,
            vfov: 40.0,
            width: 8,
            height: 8,
            exposure: 1.0,
        };
        let text = "# walk\n0 0 0 0 0 0 1\n\n1 0 0 0 0 -5 0\n";
        let p = CameraPath::parse(text, Path::new("p.txt")).unwrap();
        let e = p.check_against(&base).unwrap_err();
        assert_eq!((e.line, e.file.as_path()), (4, Path::new("p.txt")), "{e}");
        assert!(e.message.contains("up axis"), "{e}");
        // The same keys with a camera whose up is Z: the second key is fine, the first not.
        let e = p
            .check_against(&Camera {
                up: Vec3::Z,
                ..base.clone()
            })
            .unwrap_err();
        assert_eq!(e.line, 2);
        let ok = CameraPath::parse("0 0 0 0 0 0 1\n1 0 0 0 1 0 1\n", Path::new("p.txt")).unwrap();
        assert!(ok.check_against(&base).is_ok());
    }

    #[test]
    fn the_spline_passes_through_its_keys_and_clamps() {
        let p = CameraPath::new(vec![key(0.0, 0.0), key(1.0, 4.0), key(2.0, 2.0)]).unwrap();
        let base = Camera {
            eye: Vec3::ZERO,
            target: Vec3::Z,
            up: Vec3::Y,
            vfov: 40.0,
            width: 8,
            height: 8,
            exposure: 1.0,
        };
        for (t, x) in [(-1.0, 0.0), (0.0, 0.0), (1.0, 4.0), (2.0, 2.0), (9.0, 2.0)] {
            assert!((p.camera_at(&base, t).eye.x - x).abs() < 1e-5, "t {t}");
        }
    }
}
