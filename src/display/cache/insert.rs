//! Insertion: the frame's new points into the store and straight into the z-buffer.
//!
//! Owns the per-point flags of the points replaced in place this frame ([`Taken`], scratch
//! kept between frames). [`place`] writes the whole point store (it replaces and appends
//! points and keeps the birth index) and empties the pixels of the points it evicts
//! (depths and indices); [`splat`] reads the new points' positions and looks and writes
//! their pixels and every plane of the z-buffer where they land.
//!
//! Invariants: the store never holds more than the capacity (samples beyond it are
//! dropped); a sample from the current camera at a pixel that shows a point replaces that
//! point, the others take free capacity, then the oldest points (ties at the last age drawn
//! by a per-frame hash); no pixel shows a point that was replaced elsewhere; the birth
//! counts and lists include every new point under this tick.

use super::point::{tag_of, Look, Points, Positions};
use super::project::Projector;
use super::shade::Sample;
use super::{hash, Tick, ZBuffer, MAX_AGE, NONE};
use crate::render::CameraRig;
use crate::Rgb;

/// Per point: replaced in place this frame (not a candidate for eviction).
#[derive(Default)]
pub(super) struct Taken(Vec<bool>);

/// Stores new points (`fresh`, at most `capacity` in all) and returns their slots. A sample
/// shot from the current camera at a pixel that shows a point (the z-buffer's `shown`
/// plane) replaces that point: the sample is what the pixel sees now, and the point's slot,
/// which projected there, stays near the same pixels as the camera moves, so the
/// projection's scattered writes stay coherent (replacing the oldest points everywhere
/// scrambled the slot order, and the projection ran at half its speed). The other samples
/// take free capacity, then the oldest points (among points of one age, drawn by a
/// per-frame hash), which leave the z-buffer (`depth` and `shown`).
pub(super) fn place(
    points: &mut Points,
    depth: &mut [f32],
    shown: &mut [u32],
    taken: &mut Taken,
    fresh: Vec<Sample>,
    capacity: usize,
    tick: Tick,
) -> Vec<usize> {
    let (len, now) = (points.len(), tick.now);
    let mut slots = vec![usize::MAX; fresh.len()];
    let taken = &mut taken.0;
    taken.clear();
    taken.resize(len, false);
    let mut homeless = Vec::new();
    for (j, f) in fresh.iter().enumerate() {
        let at = shown[f.pix as usize];
        if !f.from_next && at != NONE {
            slots[j] = at as usize;
            taken[at as usize] = true;
        } else {
            homeless.push(j);
        }
    }
    let free = capacity.saturating_sub(len).min(homeless.len());
    let mut others: Vec<usize> = (len..len + free).collect();
    let over = homeless.len() - free;
    if over > 0 {
        // Ages are below MAX_AGE: count them to find the age `t` at which the `over`
        // oldest points end, then take every older point and as many of age `t` as wanted.
        // The counts of this frame's ages, less the points replaced in place.
        let born_count = &points.ages.born_count;
        let mut count: [usize; MAX_AGE as usize] =
            std::array::from_fn(|a| born_count[((now - a as u32) % MAX_AGE) as usize]);
        for &slot in &slots {
            if slot != usize::MAX {
                count[points.look[slot].age(now) as usize] -= 1;
            }
        }
        let (mut older, mut t) = (0, 0);
        for a in (0..MAX_AGE as usize).rev() {
            if older + count[a] >= over {
                t = a as u32;
                break;
            }
            older += count[a];
        }
        // The older points and those of age `t`, from the lists of their ticks (entries
        // whose point was reborn or moved back since are stale, and a point reborn, then
        // moved back to its first tick, is listed there twice); then all the older ones
        // and as many ties as are still wanted.
        let ties = over.saturating_sub(older);
        let (mut old, mut tied) = (Vec::new(), Vec::new());
        let (look, taken) = (&points.look, &*taken);
        for a in t..MAX_AGE {
            let born = now - a;
            let list = &mut points.ages.births[(born % MAX_AGE) as usize];
            // Stale entries go for good: a point never returns to a tick but by being
            // moved back, which lists it again.
            list.retain(|&i| look[i as usize].born == born as u16);
            let out = if a > t { &mut old } else { &mut tied };
            out.extend(list.iter().map(|&i| i as usize).filter(|&i| !taken[i]));
        }
        tied.sort_unstable();
        tied.dedup();
        // Which of the ties go is drawn by a per-frame hash: the slots of one frame's
        // samples run in pixel order, so the first in index order would take the top of
        // the image's points of that age first.
        if ties < tied.len() {
            let salt = tick.frame.wrapping_mul(0x9e37_79b9_7f4a_7c15);
            tied.select_nth_unstable_by_key(ties, |&i| hash(i as u64 ^ salt));
            tied.truncate(ties);
        }
        let mut victims = old;
        victims.extend(tied);
        victims.sort_unstable();
        victims.dedup();
        // The lists agree with the birth counts: as many victims as were wanted, each once.
        debug_assert_eq!(victims.len(), over);
        debug_assert!(victims.windows(2).all(|p| p[0] < p[1]));
        for i in victims {
            others.push(i);
            let k = points.pix[i];
            if k != NONE && shown[k as usize] == i as u32 {
                depth[k as usize] = f32::INFINITY;
                shown[k as usize] = NONE;
            }
        }
    }
    for (&j, slot) in homeless.iter().zip(others) {
        slots[j] = slot;
    }
    // Samples beyond the capacity (more than the cache holds) are dropped.
    let mut placed = Vec::with_capacity(fresh.len());
    let Points {
        pos,
        look,
        hit,
        pix,
        ages,
    } = points;
    for (slot, f) in slots.into_iter().zip(fresh) {
        if slot == usize::MAX {
            continue;
        }
        let h = f.hit;
        let new = Look::new(f.color, now, tick.stamp, h.view_dependent);
        if slot < pos.xs.len() {
            let old = look[slot].born(now);
            ages.born_count[(old % MAX_AGE) as usize] -= 1;
            (pos.xs[slot], pos.ys[slot], pos.zs[slot]) = h.point.into();
            look[slot] = new;
            hit[slot] = h;
            pix[slot] = NONE;
        } else {
            pos.xs.push(h.point.x);
            pos.ys.push(h.point.y);
            pos.zs.push(h.point.z);
            look.push(new);
            hit.push(h);
            pix.push(NONE);
        }
        ages.born_count[(now % MAX_AGE) as usize] += 1;
        ages.births[(now % MAX_AGE) as usize].push(slot as u32);
        placed.push(slot);
    }
    placed
}

/// Puts the points in `slots` (new samples) into the z-buffer `zb` where they land, and
/// notes their pixels in `pix`: each is a first hit from `rig`, so it is what that pixel
/// sees. Where the culled stage image is kept (`culled`), the point shows there too.
pub(super) fn splat(
    pos: &Positions,
    look: &[Look],
    pix: &mut [u32],
    zb: &mut ZBuffer,
    mut culled: Option<&mut [Rgb]>,
    rig: &CameraRig,
    slots: &[usize],
) {
    let proj = Projector::new(rig);
    for &i in slots {
        let (k, z) = proj.project(pos.xs[i], pos.ys[i], pos.zs[i]);
        if k == NONE {
            continue;
        }
        let k = k as usize;
        zb.depth[k] = z;
        zb.point[k] = i as u32;
        zb.tag[k] = tag_of(0, look[i].vd());
        zb.color[k] = look[i].color;
        pix[i] = k as u32;
        if let Some(culled) = culled.as_deref_mut() {
            culled[k] = look[i].color;
        }
    }
}
