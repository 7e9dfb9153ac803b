//! Projection: every point into the z-buffer.
//!
//! Owns the projection's keys ([`Keys`], scratch kept between frames) and the branch-free
//! [`Projector`] that the insertion and the coverage prediction use too. Reads the points'
//! positions and looks; writes each point's pixel and every plane of the z-buffer. Holds the
//! crate's one `unsafe`, the prefetch hint ([`prefetch`]).
//!
//! Invariants: afterwards each pixel shows the nearest point that projects onto it (exact
//! depth ties go to the lower index), whatever the pool's size, or none (index
//! [`NONE`], infinite depth); a shown pixel's tag and colour are its point's as of this
//! frame; every point's `pix` is the pixel it fell on, or [`NONE`] off the image.

use super::point::{tag_of, Look, Positions};
use super::{Tick, ZBuffer, BLOCK, CHUNK, NONE};
use crate::render::CameraRig;
use glam::Vec2;
use rayon::prelude::*;

/// The projection's per-pixel minima of (depth bits, point index), kept between frames to
/// reuse their allocations: one per half of the points when the scatter runs on two
/// threads.
#[derive(Default)]
pub(super) struct Keys {
    first: Vec<u64>,
    second: Vec<u64>,
}

/// [`CameraRig::project`] with its constants folded and the pixel index computed: the
/// per-point passes project up to 1.25 points per pixel each frame. Its arithmetic is
/// scalar and branch-free, so that loops over arrays of coordinates run four points to a
/// vector register.
#[derive(Clone, Copy)]
pub(super) struct Projector {
    pub(super) eye: [f32; 3],
    pub(super) forward: [f32; 3],
    /// `right` and `up` scaled to pixels at unit depth.
    pub(super) right: [f32; 3],
    pub(super) up: [f32; 3],
    half: [f32; 2],
    size: [f32; 2],
    width: u32,
}

impl Projector {
    #[inline]
    pub(super) fn new(rig: &CameraRig) -> Self {
        // [`floor_small`] holds to 2^22; the scene loader caps sides at 16,384.
        debug_assert!(rig.width < 1 << 22 && rig.height < 1 << 22);
        let size = Vec2::new(rig.width as f32, rig.height as f32);
        let half = 0.5 * size;
        let aspect = size.x / size.y;
        Projector {
            eye: rig.eye.to_array(),
            forward: rig.forward.to_array(),
            right: (rig.right * (half.x / (rig.tan_half * aspect))).to_array(),
            up: (rig.up * (half.y / rig.tan_half)).to_array(),
            half: half.to_array(),
            size: size.to_array(),
            width: rig.width,
        }
    }

    /// The pixel (row-major index) (x, y, z) projects to, or [`NONE`] (behind the eye, off
    /// the image, or NaN), and its depth along the view axis.
    #[inline(always)]
    pub(super) fn project(&self, x: f32, y: f32, z: f32) -> (u32, f32) {
        let (e, f, r, u) = (self.eye, self.forward, self.right, self.up);
        let (dx, dy, dz) = (x - e[0], y - e[1], z - e[2]);
        let depth = dx * f[0] + dy * f[1] + dz * f[2];
        let right = dx * r[0] + dy * r[1] + dz * r[2];
        let up = dx * u[0] + dy * u[1] + dz * u[2];
        (self.pixel_at(depth, right, up), depth)
    }

    /// The pixel of the point whose offset from the eye has these dot products with
    /// `forward`, `right` and `up`, or [`NONE`].
    #[inline(always)]
    pub(super) fn pixel_at(&self, depth: f32, right: f32, up: f32) -> u32 {
        let iz = 1.0 / depth;
        let sx = self.half[0] + right * iz;
        let sy = self.half[1] - up * iz;
        // NaN fails every comparison, so it lands nowhere.
        let inside =
            (depth > 0.0) & (sx >= 0.0) & (sy >= 0.0) & (sx < self.size[0]) & (sy < self.size[1]);
        // Off the image the index is discarded.
        let k = floor_small(sy)
            .wrapping_mul(self.width)
            .wrapping_add(floor_small(sx));
        if inside {
            k
        } else {
            NONE
        }
    }
}

/// Asks the processor to bring the cache line of `items[i]` in, ahead of a read, when `i`
/// is in bounds; nothing else. The projection reads the points and the keys at random, and
/// out-of-order execution alone kept too few of those misses in flight: a hint [`AHEAD`]
/// pixels ahead roughly halved the gather along the Cornell walk, where a safe rewrite (the
/// gather's loads in a loop of their own) gained less (`docs/performance.md`).
#[inline(always)]
fn prefetch<T>(items: &[T], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(item) = items.get(i) {
        // SAFETY: a prefetch is only a hint: it never faults, changes no memory the program
        // sees, and the pointer is that of an element. It is `unsafe` only as an intrinsic
        // of the SSE feature, which every x86-64 processor has.
        #[allow(unsafe_code)]
        unsafe {
            std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(
                (item as *const T).cast(),
            );
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (items, i);
}

/// How far ahead (pixels or points) the projection's random reads are hinted ([`prefetch`]).
const AHEAD: usize = 24;

/// `v` rounded down, for `v` in [0, 2^22) (at an integer it may be one less, never below
/// 0; any other `v` gives some number). The sum `(v - 0.5) + 1.5 * 2^23` lies in
/// [2^23, 2^24), where the floats are the integers, so the addition rounds `v - 0.5` to the
/// nearest integer, and the bits past those of 1.5 * 2^23 hold it: two additions, where the
/// saturating casts cost a fifth of the projection.
#[inline(always)]
fn floor_small(v: f32) -> u32 {
    ((v - 0.5) + 12_582_912.0)
        .to_bits()
        .wrapping_sub(0x4b40_0000)
}

/// Projects every point into the z-buffer `zb` (exact depth ties go to the lower index) and
/// notes in `pix` the pixel it fell on; returns the pixels covered and whether any shows a
/// point whose colour is from an older snapshot than `tick`'s.
///
/// Points are projected in blocks of [`BLOCK`] (vectorised), then scattered. The scatter
/// is branch-free: each pixel keeps the minimum of (depth bits, index) as one integer
/// (positive floats order as their bits), and a point off the image goes to a spare
/// entry past the last pixel, so the scattered loads do not wait on each other behind
/// mispredicted branches. On a pool of two or more threads the points are split in
/// halves, each scattered into keys of its own; the gather then takes the smaller key of
/// the two (a minimum: the same whichever half ran first) and the winner's colour, age and
/// view dependence, in parallel over pixels.
pub(super) fn project(
    pos: &Positions,
    look: &[Look],
    pix: &mut [u32],
    zb: &mut ZBuffer,
    keys: &mut Keys,
    rig: &CameraRig,
    tick: Tick,
) -> (usize, bool) {
    let n = zb.point.len();
    let proj = Projector::new(rig);
    let scatter = |keys: &mut Vec<u64>, first: usize, pix: &mut [u32]| {
        keys.clear();
        keys.resize(n + 1, u64::MAX);
        // A slice, so that the stores leave its pointer and length in registers.
        let keys = &mut keys[..];
        let (xs, ys, zs) = (&pos.xs[first..], &pos.ys[first..], &pos.zs[first..]);
        let (mut ks, mut ds) = ([0u32; BLOCK], [0u32; BLOCK]);
        for (b, px) in pix.chunks_mut(BLOCK).enumerate() {
            let at = b * BLOCK;
            let m = px.len();
            for ((k, d), ((x, y), z)) in ks[..m].iter_mut().zip(&mut ds[..m]).zip(
                xs[at..at + m]
                    .iter()
                    .zip(&ys[at..at + m])
                    .zip(&zs[at..at + m]),
            ) {
                let (p, z) = proj.project(*x, *y, *z);
                *k = p;
                *d = z.to_bits();
            }
            // A point off the image ([`NONE`], above every pixel) goes to the spare entry.
            let slot_of = |k: u32| (k as usize).min(n);
            for (j, (out, (&k, &d))) in px.iter_mut().zip(ks.iter().zip(&ds)).enumerate() {
                if j + AHEAD < m {
                    prefetch(keys, slot_of(ks[j + AHEAD]));
                }
                *out = k;
                let slot = slot_of(k);
                let key = (d as u64) << 32 | (first + at + j) as u64;
                keys[slot] = keys[slot].min(key);
            }
        }
    };
    let len = pix.len();
    let split = rayon::current_num_threads() > 1;
    let half = if split { len / 2 } else { len };
    let (pix_a, pix_b) = pix.split_at_mut(half);
    let (zkey, zkey2) = (&mut keys.first, &mut keys.second);
    if split {
        rayon::join(|| scatter(zkey, 0, pix_a), || scatter(zkey2, half, pix_b));
    } else {
        scatter(zkey, 0, pix_a);
        zkey2.clear();
    }
    let (second, now, stamp) = (&zkey2[..], tick.now, tick.stamp);
    let (covered, stale) = zb
        .point
        .par_chunks_mut(CHUNK)
        .zip(zb.tag.par_chunks_mut(CHUNK))
        .zip(zb.color.par_chunks_mut(CHUNK))
        .zip(zb.depth.par_chunks_mut(CHUNK))
        .zip(zkey[..n].par_chunks(CHUNK))
        .enumerate()
        .map(|(c, ((((out, tags), colors), depth), keys))| {
            let (mut covered, mut stale) = (0, 0);
            // The smaller of pixel j's keys from the two halves.
            let merged = |j: usize| {
                let a = keys[j];
                second.get(c * CHUNK + j).map_or(a, |&b| a.min(b))
            };
            let pixels = out.iter_mut().zip(tags).zip(colors).zip(depth);
            for (j, (((o, tag), color), z)) in pixels.enumerate() {
                if j + AHEAD < keys.len() {
                    // An empty pixel's key names no point, and hints nothing.
                    prefetch(look, merged(j + AHEAD) as u32 as usize);
                }
                let key = merged(j);
                if key == u64::MAX {
                    *o = NONE;
                    *z = f32::INFINITY;
                } else {
                    covered += 1;
                    let i = key as u32 as usize;
                    let l = look[i];
                    stale += (l.stamp() != stamp) as usize;
                    *o = i as u32;
                    *tag = tag_of(l.age(now), l.vd());
                    *color = l.color;
                    *z = f32::from_bits((key >> 32) as u32);
                }
            }
            (covered, stale)
        })
        .reduce(|| (0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    (covered, stale > 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;
    use crate::scene::Camera;
    use glam::Vec3;

    #[test]
    fn floor_small_rounds_down_over_the_image_range() {
        let mut rng = Rng::new(7, 0);
        for _ in 0..100_000 {
            let v = rng.next_f32() * 4096.0;
            let f = floor_small(v);
            if v.fract() == 0.0 {
                assert!(f == v as u32 || f + 1 == v as u32, "{v} -> {f}");
            } else {
                assert_eq!(f, v as u32, "{v}");
            }
        }
        assert_eq!(floor_small(0.0), 0);
        assert_eq!(floor_small(0.25), 0);
        assert_eq!(floor_small(639.999), 639);
    }

    /// The branch-free projection lands every point on the pixel of the camera's own
    /// projection, and nothing behind the eye, off the image or NaN lands anywhere.
    #[test]
    fn the_projector_agrees_with_the_camera() {
        let cam = Camera {
            eye: Vec3::new(0.5, 1.0, -3.0),
            target: Vec3::new(0.2, 0.8, 1.0),
            up: Vec3::Y,
            vfov: 50.0,
            width: 64,
            height: 48,
            exposure: 1.0,
        };
        let rig = CameraRig::new(&cam, 64, 48);
        let proj = Projector::new(&rig);
        let mut rng = Rng::new(3, 1);
        let mut landed = 0;
        for _ in 0..20_000 {
            let p = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 8.0
                - Vec3::new(4.0, 4.0, 4.0);
            let (k, z) = proj.project(p.x, p.y, p.z);
            let want = rig.project(p).and_then(|(s, z)| {
                let inside = s.x >= 0.0 && s.y >= 0.0 && s.x < 64.0 && s.y < 48.0;
                inside.then_some((s.y as u32 * 64 + s.x as u32, z))
            });
            match want {
                Some((kk, zz)) => {
                    assert_eq!(k, kk, "{p}");
                    assert!((z - zz).abs() <= 1e-5 * zz.abs().max(1.0));
                    landed += 1;
                }
                None => assert_eq!(k, NONE, "{p}"),
            }
        }
        assert!(landed > 1000, "{landed}");
        for p in [
            Vec3::NAN,
            Vec3::INFINITY,
            cam.eye,
            cam.eye - (cam.target - cam.eye),
        ] {
            assert_eq!(proj.project(p.x, p.y, p.z).0, NONE, "{p}");
        }
    }
}
