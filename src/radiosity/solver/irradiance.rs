//! The two shapes irradiance takes in the solver: [`Linear`], a linear function over an
//! element's (u, v), and [`Directional`], a first-order function of direction inside a
//! cluster. Gathering builds them; the push hands them down.
//!
//! Invariants: a `Linear`'s slopes are per unit of the element's normalised (u, v), each in
//! `[-1/2, 1/2]`, so restricting to a child rescales them and the child's function is the
//! parent's over the child's rectangle (its mean over the parent is unchanged); clusters use
//! a `Linear`'s side-0 mean only. A `Directional` is evaluated clamped at zero.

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
