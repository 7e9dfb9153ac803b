//! The range of a scene's light: emission and emitted power checked before anything solves.
//!
//! The solver and the renderers compute in `f32`. Radiosities in a closed scene exceed the
//! emitted radiosity by up to `1 / (1 - rho)` (a thousand at rho 0.999), gathers and pushes
//! add up the contributions of many links and elements, and the thresholds are fractions of
//! the total emitted power; an emission near `f32::MAX` (3.4e38) overflowed to infinity there
//! and came out as a black image reported as success. So the emitted radiosity of every
//! emitter (`pi` times its radiance, per channel) and the scene's total emitted power (summed
//! in `f64`) must stay below [`MAX_EMITTED`], five orders of magnitude under `f32::MAX`:
//! room for that gain and those sums, and still far above any physical light in any unit
//! (the Sun emits 3.8e26 W).
//!
//! Invariant: a scene that passes [`Scene::check_emission_range`] has a finite total emitted
//! power of at most [`MAX_EMITTED`], and every emitter's area is finite.

use super::Scene;
use crate::luminance;

/// The largest emitted radiosity (W/m^2, per channel) and total emitted power (W, luminance)
/// a scene may have.
pub const MAX_EMITTED: f64 = 1e33;

impl Scene {
    /// The total emitted power (luminance W, both sides of two-sided emitters), summed in
    /// `f64`; infinite or NaN when an emitter's radiance or area is.
    pub fn emitted_power(&self) -> f64 {
        self.objects
            .iter()
            .map(|o| {
                let m = &self.materials[o.material.0 as usize];
                let sides = if m.two_sided_emission { 2.0 } else { 1.0 };
                let e = luminance(m.emission) as f64 * std::f64::consts::PI;
                if e == 0.0 {
                    0.0
                } else {
                    e * sides * o.shape.area() as f64
                }
            })
            .sum()
    }

    /// Checks that the emission stays within the range the solver computes in (see the
    /// module documentation): every emitting material's radiosity per channel, and the total
    /// emitted power, finite and at most [`MAX_EMITTED`]. The error names the material or
    /// the total and the limit.
    pub fn check_emission_range(&self) -> Result<(), String> {
        for m in &self.materials {
            let e = m.emission.max_element() as f64 * std::f64::consts::PI;
            if !e.is_finite() || e > MAX_EMITTED {
                return Err(format!(
                    "material \"{}\": emission {:.3e} (radiosity {e:.3e} W/m^2) exceeds the \
                     solver's range ({MAX_EMITTED:.0e} W/m^2): scale the scene's light down",
                    m.name,
                    m.emission.max_element()
                ));
            }
        }
        for o in &self.objects {
            let m = &self.materials[o.material.0 as usize];
            if m.emission.max_element() > 0.0 && !o.shape.area().is_finite() {
                return Err(format!(
                    "an emitter of material \"{}\" has an area too large for f32",
                    m.name
                ));
            }
        }
        let total = self.emitted_power();
        if !total.is_finite() || total > MAX_EMITTED {
            return Err(format!(
                "the scene emits {total:.3e} W in all, beyond the solver's range \
                 ({MAX_EMITTED:.0e} W): scale the scene's light down"
            ));
        }
        Ok(())
    }
}
