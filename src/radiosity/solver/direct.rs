//! The split of the solution into the emitters' direct light and the rest, for renderers
//! that compute the direct light themselves (see [`super::DirectLight`]).
//!
//! The direct part is what the links carry from the emitters' own emission: the gather and
//! push of [`Solver::iterate`] over the same links and coverage scales, with the emission as
//! the only radiosity. What is left of a leaf's reflected radiosity, `rho * (I - I_direct)`,
//! is the hierarchy's estimate of everything but one bounce from an emitter: interreflection
//! and the particles' caustics. Subtracting the hierarchy's own direct estimate (rather than
//! an exact one) leaves none of its errors behind: a missing shadow or a leak of direct light
//! is in both terms and cancels.
//!
//! Invariants: the result has one entry per node and side, finite and non-negative (the two
//! terms differ by the gather of `B - E >= 0`; rounding below zero is set to zero); it holds
//! no emission (renderers add the material's own exactly).

use super::irradiance::{Directional, Linear};
use super::Solver;
use crate::Rgb;

impl Solver<'_> {
    /// Per node and side, the reflected radiosity without the emitters' direct light.
    pub(super) fn reflected_indirect(&self) -> Vec<[Rgb; 2]> {
        let n = self.h.len();
        let zero2 = vec![[Rgb::ZERO; 2]; n];
        let zero3 = vec![[Rgb::ZERO; 3]; n];
        // The emission alone, pulled up the hierarchy as the gather reads radiosities.
        let (mut be, mut m, mut b1) = (zero2.clone(), zero3.clone(), zero3);
        self.pull(|_, o| self.emission[o], &mut be, &mut m, &mut b1);
        let (g, dg) = self.gather_from(&be, &b1);
        let (mut irr, mut dir_irr, mut direct) = (
            vec![Linear::ZERO; n],
            vec![Directional::ZERO; n],
            zero2.clone(),
        );
        self.push_down(&g, &dg, &mut irr, &mut dir_irr, &mut direct);
        let mut out = zero2;
        let (mut mo, mut b1o) = (m, b1);
        let leaf = |i: usize, o: usize| {
            let rho = self.rho[o];
            let (total, d, sc) = (self.leaf_irr[i], direct[i], self.cover_scale[i]);
            [0, 1].map(|s| {
                let r = rho * (total[s] - d[s] * sc[s]);
                if r.is_finite() {
                    r.max(Rgb::ZERO)
                } else {
                    Rgb::ZERO
                }
            })
        };
        self.pull(leaf, &mut out, &mut mo, &mut b1o);
        out
    }
}

#[cfg(test)]
mod tests {
    use crate::radiosity::{DirectLight, Quality, Solver};
    use crate::scene::fixtures;
    use crate::scene::ObjectId;

    /// In a furnace sphere (every point emits `E = pi le` and reflects rho) the direct
    /// irradiance is `E` everywhere, whatever the rest: what the split takes out of a leaf's
    /// irradiance must be that (the draft hierarchy's own form factors are within a few
    /// percent), and what it leaves near `rho^2 E / (1 - rho)`.
    #[test]
    fn a_furnace_splits_into_its_known_direct_and_indirect_parts() {
        let (le, rho) = (1.0f32, 0.5f32);
        let scene = fixtures::furnace_sphere(le, rho, 8);
        let mut p = Quality::Draft.params(&scene);
        p.direct = DirectLight::Render;
        let mut s = Solver::new(&scene, p).expect("objects");
        s.solve(|_| {});
        let r = s.reflected_indirect();
        let e = std::f32::consts::PI * le;
        let h = s.hierarchy();
        let mut n = 0;
        for l in h.leaves_under(h.object_node(ObjectId(0))) {
            // The inside of the sphere is its back side.
            let (irr, rest) = (s.irradiance(l)[1].x, r[l.index()][1].x);
            let direct = irr - rest / rho;
            assert!(
                (direct - e).abs() <= 0.03 * e,
                "direct {direct} against {e}"
            );
            let exact = rho * rho * e / (1.0 - rho);
            assert!(
                (rest - exact).abs() <= 0.08 * exact,
                "{rest} against {exact}"
            );
            n += 1;
        }
        assert!(n > 4);
    }
}
