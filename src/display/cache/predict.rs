//! The coverage prediction: which pixels the points shown now still cover under the camera
//! one frame ahead, so that the holes about to open are sampled before they show.
//!
//! Owns the predicted-coverage flags ([`Coverage`]). Reads the z-buffer's depths only (a
//! shown point is taken back to the world from its pixel's centre and depth).
//!
//! Invariants: after [`predict`], a pixel's flag is set exactly when some pixel's point,
//! taken back to the world, projects onto it under the next camera; the flags count only
//! in the frame [`predict`] ran (a moving one; the priority and the choice read them only
//! then); the spare flag past the last pixel takes the marks that land nowhere and means
//! nothing.

use super::project::Projector;
use super::{BLOCK, CHUNK};
use crate::render::CameraRig;
use glam::Vec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};

/// Per pixel: covered by a point shown now under the predicted camera, and a spare flag
/// past the last pixel for the points that land nowhere.
pub(super) struct Coverage(Vec<AtomicBool>);

impl Coverage {
    /// Flags for `n` pixels (and the spare), none set.
    pub(super) fn new(n: usize) -> Self {
        Coverage((0..=n).map(|_| AtomicBool::new(false)).collect())
    }

    /// Whether pixel `k` is covered (as of the last [`predict`]).
    #[inline]
    pub(super) fn covered(&self, k: usize) -> bool {
        self.0[k].load(Ordering::Relaxed)
    }

    /// The pixels' flags (not the spare), to be read as plain flags through the exclusive
    /// borrow ([`AtomicBool::get_mut`]): atomic loads do not vectorise.
    #[inline]
    pub(super) fn pixels_mut(&mut self) -> &mut [AtomicBool] {
        let n = self.0.len() - 1;
        &mut self.0[..n]
    }
}

/// Marks in `coverage` the pixels that the points shown now (the `w`-wide depth plane
/// `depth`, seen from `rig`) cover under `next` (the camera one frame ahead): the others
/// are holes about to open. Each shown point is taken back to the world from its pixel's
/// centre and depth, so the pass reads the z-buffer in order instead of every point
/// (projecting all points again cost as much as the projection itself). Points hidden now
/// are left out: where they would show, a hole is predicted and sampled, which costs a
/// sample but shows nothing wrong.
pub(super) fn predict(
    depth: &[f32],
    coverage: &mut Coverage,
    w: usize,
    rig: &CameraRig,
    next: &CameraRig,
) {
    let h = depth.len() / w;
    // Cleared through the exclusive borrow, as plain flags: a fill of memory.
    coverage
        .0
        .par_chunks_mut(CHUNK)
        .for_each(|c| c.iter_mut().for_each(|a| *a.get_mut() = false));
    let ahead = Projector::new(next);
    let aspect = w as f32 / h as f32;
    let (sx, sy) = (
        2.0 * rig.tan_half * aspect / w as f32,
        2.0 * rig.tan_half / h as f32,
    );
    // Pixel (x, y) at depth z is the point `eye + z (base_y + a_x right)`, so each of
    // its coordinates under `next` (dotted with a vector v of `ahead`) is
    // `e.v + z (base_y.v + a_x right.v)`: three numbers per vector and row.
    let shift = rig.eye - next.eye;
    let v = [
        Vec3::from(ahead.forward),
        Vec3::from(ahead.right),
        Vec3::from(ahead.up),
    ];
    let (e, r) = (v.map(|v| shift.dot(v)), v.map(|v| rig.right.dot(v)));
    // Rows in parallel: marks from different rows may land on one pixel, so the marks
    // are atomic (plain stores on x86; nothing is read back until the pass is over).
    // Empty pixels have an infinite depth and land nowhere (NaN or behind), and the
    // marks that land nowhere go to the spare flag past the last pixel: a branch on
    // them mispredicted at every hole's edge.
    let covered = &coverage.0[..];
    let spare = w * h;
    depth.par_chunks(w).enumerate().for_each(|(y, row)| {
        let b = rig.tan_half - (y as f32 + 0.5) * sy;
        let base = rig.forward + b * rig.up;
        let base = v.map(|v| base.dot(v));
        let mut ks = [0u32; BLOCK];
        for (c, zs) in row.chunks(BLOCK).enumerate() {
            for (i, (k, &z)) in ks.iter_mut().zip(zs).enumerate() {
                let a = ((c * BLOCK + i) as f32 + 0.5) * sx - rig.tan_half * aspect;
                let [d, right, up] = [0, 1, 2].map(|j| e[j] + z * (base[j] + a * r[j]));
                *k = ahead.pixel_at(d, right, up);
            }
            for &k in &ks[..zs.len()] {
                covered[(k as usize).min(spare)].store(true, Ordering::Relaxed);
            }
        }
    });
}
