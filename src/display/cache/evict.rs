//! Eviction: the points reaching [`MAX_AGE`] leave the store.
//!
//! Owns nothing; takes the whole point store, since it moves points down over the slots
//! of those that leave.
//!
//! Invariants: afterwards every point's age is below [`MAX_AGE`]; the survivors keep their
//! order (the projection's scattered writes stay as coherent as they were); the birth index
//! is exact again whenever points moved (every list rebuilt, no stale entry), and otherwise
//! the tick the clock now reuses has an empty list and a zero count.

use super::point::Points;
use super::MAX_AGE;

/// Drops the points reaching [`MAX_AGE`] on the clock at tick `now`: those born on the tick
/// whose slot the clock now reuses. A frame where none expires (the counts say so) costs
/// nothing but emptying the tick's list of births.
pub(super) fn evict(points: &mut Points, now: u32) {
    let slot = (now % MAX_AGE) as usize;
    let ages = &mut points.ages;
    // The tick's list held the points born `MAX_AGE` ticks ago: they leave now, or were
    // reborn since.
    ages.births[slot].clear();
    if ages.born_count[slot] == 0 {
        return;
    }
    ages.born_count[slot] = 0;
    let Points {
        pos,
        look,
        hit,
        pix,
        ages,
    } = points;
    let mut kept = 0;
    for i in 0..pos.xs.len() {
        if look[i].age(now) >= MAX_AGE {
            continue;
        }
        if kept != i {
            pos.xs[kept] = pos.xs[i];
            pos.ys[kept] = pos.ys[i];
            pos.zs[kept] = pos.zs[i];
            look[kept] = look[i];
            hit[kept] = hit[i];
            pix[kept] = pix[i];
        }
        kept += 1;
    }
    pos.xs.truncate(kept);
    pos.ys.truncate(kept);
    pos.zs.truncate(kept);
    look.truncate(kept);
    hit.truncate(kept);
    pix.truncate(kept);
    // The points moved: list them again.
    for b in &mut ages.births {
        b.clear();
    }
    for (i, l) in look.iter().enumerate() {
        ages.births[(l.born(now) % MAX_AGE) as usize].push(i as u32);
    }
}
