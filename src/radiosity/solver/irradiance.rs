//! The two shapes irradiance takes in the solver: [`Linear`], a linear function over an
//! element's (u, v), and [`Directional`], a first-order function of direction inside a
//! cluster. Gathering builds them; the push hands them down.
//!
//! Invariants: a `Linear`'s slopes are per unit of the element's normalised (u, v), each in
//! `[-1/2, 1/2]`, so restricting to a child rescales them and the child's function is the
//! parent's over the child's rectangle (its mean over the parent is unchanged); clusters use
//! a `Linear`'s side-0 mean only. What gathering hands on is non-negative over its element
//! ([`Linear::limit_to_non_negative`]), and so over every leaf below it. A `Directional` is
//! evaluated clamped at zero.

use crate::radiosity::hierarchy::Split;
use crate::Rgb;
use glam::Vec3;

/// Irradiance over an element as a linear function of its normalised (u, v) (each in
/// `[-1/2, 1/2]`): mean and slopes, per side. Pushing it down hands every child the part of
/// the function over its own rectangle, so that light gathered at a coarse level still lands
/// where it belongs (a constant push misplaces it near corners and shadow edges, by several
/// percent in a furnace). Clusters use the mean of side 0 only.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Linear {
    pub(super) mean: [Rgb; 2],
    pub(super) du: [Rgb; 2],
    pub(super) dv: [Rgb; 2],
}

impl Linear {
    pub(super) const ZERO: Linear = Linear {
        mean: [Rgb::ZERO; 2],
        du: [Rgb::ZERO; 2],
        dv: [Rgb::ZERO; 2],
    };

    pub(super) fn add(&mut self, o: &Linear) {
        for s in 0..2 {
            self.mean[s] += o.mean[s];
            self.du[s] += o.du[s];
            self.dv[s] += o.dv[s];
        }
    }

    /// Limits the slopes so that the function is non-negative over the whole element: per
    /// side and channel, where `mean - (|du| + |dv|) / 2` (the value at the lowest corner)
    /// would fall below zero, both slopes are scaled down until it does not (a slope
    /// limiter, as finite-volume schemes use; the mean, and so the power, is unchanged). The
    /// slopes come from least-squares fits of the links' point form factors, extrapolated to
    /// the element's corners: next to a shadow edge or a source almost touching the receiver
    /// (a light 0.01 in front of a wall) the fit dips below zero at the far corner, and
    /// elements placed there later (placement subdivides below refinement's finest) showed
    /// that as negative radiance. A function non-negative over an element stays so over
    /// every child it is restricted to, and sums of such functions too, so limiting what
    /// each node gathers keeps every leaf's irradiance non-negative.
    pub(super) fn limit_to_non_negative(&mut self) {
        for s in 0..2 {
            for c in 0..3 {
                let m = self.mean[s][c];
                let reach = 0.5 * (self.du[s][c].abs() + self.dv[s][c].abs());
                if reach <= m * LIMIT_MARGIN {
                    continue;
                }
                let k = if m > 0.0 {
                    m * LIMIT_MARGIN / reach
                } else {
                    0.0
                };
                self.du[s][c] *= k;
                self.dv[s][c] *= k;
            }
        }
    }

    /// The part over child `k` of a split (see `Hierarchy::child_rects` for the order).
    pub(super) fn restrict(&self, split: Split, k: u32) -> Linear {
        let (cu, su, cv, sv) = match split {
            Split::U => (if k == 1 { 0.25 } else { -0.25 }, 0.5, 0.0, 1.0),
            Split::V => (0.0, 1.0, if k == 1 { 0.25 } else { -0.25 }, 0.5),
            Split::Both => (
                if k & 1 == 1 { 0.25 } else { -0.25 },
                0.5,
                if k & 2 == 2 { 0.25 } else { -0.25 },
                0.5,
            ),
            Split::None => (0.0, 1.0, 0.0, 1.0),
        };
        let mut out = Linear::ZERO;
        for s in 0..2 {
            out.mean[s] = self.mean[s] + self.du[s] * cu + self.dv[s] * cv;
            out.du[s] = self.du[s] * su;
            out.dv[s] = self.dv[s] * sv;
        }
        out
    }
}

/// The share of its mean a limited [`Linear`] may fall at its lowest corner: a little under
/// all of it, so that the rounding of restrictions down the hierarchy (a few ulps per level)
/// cannot take a leaf below zero.
const LIMIT_MARGIN: f32 = 1.0 - 1e-4;

/// Irradiance a cluster receives, as a function of a surface normal `n` inside it:
/// `max(0, a + b . n)`, the first-order (linear in direction) model of the light arriving from
/// every link of the cluster. A source seen in direction `w` with normal irradiance `E` gives
/// `a = E/4`, `b = E/2 w`: averaged over all orientations a surface receives `E/4`, Sillion's
/// isotropic factor, but the side facing the source gets more than the side facing away.
/// Without it, a sphere inside a cluster gets the same light on its lit and its dark side.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Directional {
    pub(super) a: Rgb,
    pub(super) b: [Rgb; 3],
}

impl Directional {
    pub(super) const ZERO: Directional = Directional {
        a: Rgb::ZERO,
        b: [Rgb::ZERO; 3],
    };

    pub(super) fn add(&mut self, o: &Directional) {
        self.a += o.a;
        for k in 0..3 {
            self.b[k] += o.b[k];
        }
    }

    /// Irradiance on a surface with unit normal `n`.
    pub(super) fn at(&self, n: Vec3) -> Rgb {
        (self.a + dot3(&self.b, n)).max(Rgb::ZERO)
    }
}

/// `v . d` for a vector of colours.
#[inline]
pub(super) fn dot3(v: &[Rgb; 3], d: Vec3) -> Rgb {
    v[0] * d.x + v[1] * d.y + v[2] * d.z
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::radiosity::hierarchy::Hierarchy;
    use glam::Vec2;

    /// The linear function `l` over `rect`, side `s`, evaluated at `uv`.
    fn eval(l: &Linear, s: usize, rect: [f32; 4], uv: Vec2) -> Rgb {
        let cu = (uv.x - 0.5 * (rect[0] + rect[1])) / (rect[1] - rect[0]);
        let cv = (uv.y - 0.5 * (rect[2] + rect[3])) / (rect[3] - rect[2]);
        l.mean[s] + l.du[s] * cu + l.dv[s] * cv
    }

    /// Child `k` of `restrict` is the child `k` of `Hierarchy::child_rects`: the restricted
    /// function equals the parent's everywhere over that child, and the children's means,
    /// weighted by area, give back the parent's.
    #[test]
    fn restrict_follows_the_hierarchys_child_order() {
        let l = Linear {
            mean: [Rgb::new(1.0, 2.0, 3.0), Rgb::new(0.5, 0.0, 0.25)],
            du: [Rgb::new(0.4, -0.2, 1.0), Rgb::new(0.0, 0.3, 0.0)],
            dv: [Rgb::new(-0.6, 0.1, 0.5), Rgb::new(0.2, 0.0, -0.1)],
        };
        let rect = [0.0, 1.0, 0.0, 1.0];
        for split in [Split::U, Split::V, Split::Both] {
            let rects = Hierarchy::child_rects(rect, split);
            let mut mean = [Rgb::ZERO; 2];
            for (k, r) in rects.iter().enumerate() {
                let c = l.restrict(split, k as u32);
                let w = (r[1] - r[0]) * (r[3] - r[2]);
                for (s, m) in mean.iter_mut().enumerate() {
                    *m += c.mean[s] * w;
                    for (fu, fv) in [(0.1, 0.2), (0.5, 0.5), (0.9, 0.7), (0.3, 0.95)] {
                        let uv = Vec2::new(r[0] + fu * (r[1] - r[0]), r[2] + fv * (r[3] - r[2]));
                        let (got, want) = (eval(&c, s, *r, uv), eval(&l, s, rect, uv));
                        assert!(
                            (got - want).abs().max_element() < 1e-6,
                            "{split:?} child {k} side {s} at {uv}: {got} vs {want}"
                        );
                    }
                }
            }
            for (m, want) in mean.iter().zip(&l.mean) {
                assert!((*m - *want).abs().max_element() < 1e-6, "{split:?}");
            }
        }
    }

    /// The limiter keeps every mean, leaves a function already non-negative alone, and
    /// scales the slopes of one that dips below zero until its lowest corner is at zero
    /// (within the margin), channel by channel; the restriction to any child stays so.
    #[test]
    fn limited_slopes_keep_the_mean_and_stay_non_negative() {
        let mut l = Linear {
            mean: [Rgb::new(1.0, 1.0, 0.0), Rgb::new(2.0, 0.0, 0.5)],
            du: [Rgb::new(0.4, 3.0, 1.0), Rgb::new(-1.0, 0.0, 0.0)],
            dv: [Rgb::new(0.2, -1.0, 0.0), Rgb::new(1.0, 0.0, 0.5)],
        };
        let before = l;
        l.limit_to_non_negative();
        assert_eq!(l.mean, before.mean);
        // Within reach already: untouched.
        assert_eq!((l.du[0].x, l.dv[0].x), (0.4, 0.2));
        assert_eq!((l.du[1].x, l.dv[1].x), (-1.0, 1.0));
        assert_eq!((l.du[1].z, l.dv[1].z), (0.0, 0.5));
        // Green side 0 reached -1 at a corner: scaled by 1 / 2, the sign of each slope kept.
        assert!((l.du[0].y - 1.5).abs() < 1e-3 && (l.dv[0].y + 0.5).abs() < 1e-3);
        // A zero mean cannot slope.
        assert_eq!((l.du[0].z, l.dv[0].z), (0.0, 0.0));
        let rect = [0.0, 1.0, 0.0, 1.0];
        for split in [Split::U, Split::V, Split::Both] {
            for k in 0..Hierarchy::child_rects(rect, split).len() as u32 {
                let c = l.restrict(split, k).restrict(Split::Both, 3);
                for s in 0..2 {
                    for (x, y) in [(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)] {
                        let v = c.mean[s] + c.du[s] * x + c.dv[s] * y;
                        assert!(v.min_element() >= 0.0, "{split:?} {k} side {s}: {v}");
                    }
                }
            }
        }
    }

    /// The directional model is clamped at zero and gives `a + b . n` elsewhere.
    #[test]
    fn directional_is_linear_in_the_normal_and_clamped() {
        let d = Directional {
            a: Rgb::splat(0.25),
            b: [Rgb::splat(0.5), Rgb::ZERO, Rgb::ZERO],
        };
        assert_eq!(d.at(Vec3::X), Rgb::splat(0.75));
        assert_eq!(d.at(Vec3::Y), Rgb::splat(0.25));
        assert_eq!(d.at(-Vec3::X), Rgb::ZERO);
    }
}
