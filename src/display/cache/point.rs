//! The point store: the cache's shaded points, as a structure of arrays, and the index of
//! their births.
//!
//! A point is its position ([`Positions`], one array per axis, so that the projection runs
//! in vector registers), a 16-byte [`Look`] of colour, birth, stamp and view dependence, its
//! first hit (36 bytes, which only recolouring reads) and the pixel it fell on in this
//! frame's projection. Passes take the arrays they use, not the store: the projection reads
//! positions and looks and writes only `pix`, recolouring writes looks and the birth index
//! and reads first hits; eviction and insertion, which move or replace whole points, alone
//! take all of [`Points`].
//!
//! A point's age is the frames since its birth on the cache's clock
//! ([`super::RenderCache::now`]), so aging costs no pass; [`Ages`] counts the points born in
//! each of the last [`MAX_AGE`] ticks and lists their slots, so that eviction scans the
//! points only in a frame where some expire and insertion finds the oldest without a scan.
//!
//! Invariants: the arrays have one length (at most the cache's capacity); every age is below
//! [`MAX_AGE`] after eviction; `Ages::born_count[t % MAX_AGE]` is the number of points born
//! on tick `t`; every point is listed under its tick in `Ages::births` (entries whose point
//! was reborn or moved back since may linger, and are dropped when found).

use super::MAX_AGE;
use crate::render::full::FirstHit;
use crate::Rgb;

/// The points' coordinates, one array per axis.
pub(super) struct Positions {
    pub(super) xs: Vec<f32>,
    pub(super) ys: Vec<f32>,
    pub(super) zs: Vec<f32>,
}

/// The points born on each clock tick, by tick modulo [`MAX_AGE`].
pub(super) struct Ages {
    /// Points born on each tick.
    pub(super) born_count: [usize; MAX_AGE as usize],
    /// The slots of the points born on each tick, so that insertion
    /// ([`super::insert::place`]) finds the oldest points without a pass over all of them.
    /// An entry is stale once its point is reborn or moved back by recolouring (the point's
    /// birth then differs from the tick); a tick's list is emptied as the clock reuses it,
    /// the lists searched for victims drop their stale entries, and all are rebuilt when
    /// eviction moves the points. At most a list entry per sample and per point moved back
    /// in the last [`MAX_AGE`] frames; a scan of all points in their place was a quarter of
    /// the insertion along the Cornell walk (`docs/performance.md`).
    pub(super) births: Vec<Vec<u32>>,
}

/// The points, a structure of arrays of one length.
pub(super) struct Points {
    pub(super) pos: Positions,
    /// Per point: colour, birth and view dependence, together: the projection's gather
    /// reads them for each pixel's winner, at random, and one cache line serves all three.
    pub(super) look: Vec<Look>,
    /// Per point: its first hit, which only recolouring reads.
    pub(super) hit: Vec<FirstHit>,
    /// Per point: the pixel it fell on in this frame's projection ([`super::NONE`]: off
    /// screen, or placed this frame and not yet splatted).
    pub(super) pix: Vec<u32>,
    pub(super) ages: Ages,
}

impl Points {
    /// An empty store for `capacity` points, allocated at once: growing the arrays during
    /// one frame would copy them all.
    pub(super) fn with_capacity(capacity: usize) -> Self {
        Points {
            pos: Positions {
                xs: Vec::with_capacity(capacity),
                ys: Vec::with_capacity(capacity),
                zs: Vec::with_capacity(capacity),
            },
            look: Vec::with_capacity(capacity),
            hit: Vec::with_capacity(capacity),
            pix: Vec::with_capacity(capacity),
            ages: Ages {
                born_count: [0; MAX_AGE as usize],
                births: vec![Vec::new(); MAX_AGE as usize],
            },
        }
    }

    /// Points held.
    #[inline]
    pub(super) fn len(&self) -> usize {
        self.pos.xs.len()
    }
}

/// What the per-pixel passes need of a point (kept apart from its first hit, which they
/// would otherwise stream through for one byte), in 16 bytes: the projection's gather
/// reads one at random per pixel, and at 20 bytes a quarter of them straddled two cache
/// lines.
#[derive(Clone, Copy, Debug)]
pub(super) struct Look {
    pub(super) color: Rgb,
    /// The clock tick of its birth ([`super::RenderCache::now`]) modulo 2^16, which names it
    /// as ages stay below [`MAX_AGE`]; recolouring may move it back.
    pub(super) born: u16,
    /// Bit 15: the colour depends on the view; bits 0-14: the low bits of the epoch of
    /// the snapshot its colour is from (looked up or traced; [`stamp_of`]).
    tag: u16,
}

/// The top bit of a 16-bit tag ([`Look`]'s and [`super::ZBuffer::tag`]'s entries): the
/// point's colour depends on the view; the other 15 bits hold a number ([`tagged`]).
pub(super) const VIEW_DEPENDENT: u16 = 1 << 15;
const _: () = assert!(std::mem::size_of::<Look>() == 16);

/// `bits` (below 2^15) with the view-dependent bit set when `vd`.
#[inline(always)]
fn tagged(bits: u16, vd: bool) -> u16 {
    debug_assert!(bits & VIEW_DEPENDENT == 0);
    bits | if vd { VIEW_DEPENDENT } else { 0 }
}

/// The number a tag holds, without its view-dependent bit.
#[inline(always)]
pub(super) fn untagged(tag: u16) -> u16 {
    tag & !VIEW_DEPENDENT
}

/// Whether a tag's view-dependent bit is set.
#[inline(always)]
pub(super) fn is_view_dependent(tag: u16) -> bool {
    tag & VIEW_DEPENDENT != 0
}

/// The stamp of the snapshot of `epoch`, as points keep it.
#[inline]
pub(super) fn stamp_of(epoch: u64) -> u16 {
    untagged(epoch as u16)
}

/// A shown point's entry in [`super::ZBuffer::tag`]: its age (below [`MAX_AGE`]) and
/// whether it is view dependent.
#[inline(always)]
pub(super) fn tag_of(age: u32, vd: bool) -> u16 {
    debug_assert!(age < MAX_AGE);
    tagged(age as u16, vd)
}

impl Look {
    #[inline]
    pub(super) fn new(color: Rgb, born: u32, stamp: u16, vd: bool) -> Self {
        Look {
            color,
            born: born as u16,
            tag: tagged(stamp, vd),
        }
    }

    /// Frames since its birth, on the clock at tick `now`.
    #[inline(always)]
    pub(super) fn age(&self, now: u32) -> u32 {
        u32::from((now as u16).wrapping_sub(self.born))
    }

    /// The clock tick of its birth, on the clock at tick `now`.
    #[inline]
    pub(super) fn born(&self, now: u32) -> u32 {
        now - self.age(now)
    }

    #[inline]
    pub(super) fn set_born(&mut self, tick: u32) {
        self.born = tick as u16;
    }

    #[inline(always)]
    pub(super) fn stamp(&self) -> u16 {
        untagged(self.tag)
    }

    #[inline]
    pub(super) fn set_stamp(&mut self, stamp: u16) {
        self.tag = tagged(stamp, self.vd());
    }

    #[inline(always)]
    pub(super) fn vd(&self) -> bool {
        is_view_dependent(self.tag)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point's 16-bit birth gives its age and full tick across the wrap of its low bits,
    /// and its stamp and view dependence share a word without touching each other.
    #[test]
    fn a_points_birth_and_stamp_survive_their_bits_wrapping() {
        for born in [MAX_AGE, 65_530, 65_535, 65_536, 131_071, u32::MAX - MAX_AGE] {
            for age in [0, 1, 7, MAX_AGE / 2, MAX_AGE - 1] {
                let now = born + age;
                let mut l = Look::new(Rgb::ONE, born, stamp_of(0x1_fffe), true);
                assert_eq!(l.age(now), age, "born {born}, now {now}");
                assert_eq!(l.born(now), born);
                l.set_born(now - MAX_AGE / 2);
                assert_eq!(l.age(now), MAX_AGE / 2);
                assert!(l.vd());
                assert_eq!(l.stamp(), 0x7ffe);
                l.set_stamp(stamp_of(3));
                assert_eq!((l.stamp(), l.vd()), (3, true));
            }
        }
        let l = Look::new(Rgb::ONE, 5, stamp_of(u64::MAX), false);
        assert_eq!((l.stamp(), l.vd()), (0x7fff, false));
    }
}
