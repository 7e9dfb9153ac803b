//! The named contexts (material, vertex) and the MGF -> radcast material mapping.

use super::color::{rgb_unit_luminance, Color};
use crate::material::Material;
use crate::Rgb;
use glam::DVec3;

/// A vertex context: position and (possibly zero) normal, untransformed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Vertex {
    pub p: DVec3,
    pub n: DVec3,
}

/// One reflectance-like component: its value and the colour current when it was set.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Component {
    pub value: f64,
    pub color: Color,
}

impl Component {
    fn rgb(&self) -> Rgb {
        rgb_unit_luminance(self.color) * self.value as f32
    }
}

/// An MGF material context, as written (nothing converted yet).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct MgfMaterial {
    pub sides: u8,
    pub rd: Component,
    pub td: Component,
    pub ed: Component,
    pub rs: Component,
    pub rs_alpha: f64,
    pub ts: Component,
    pub ts_alpha: f64,
    pub ir: (f64, f64),
}

impl Default for MgfMaterial {
    /// The spec's default: a two-sided black absorber in vacuum.
    fn default() -> Self {
        MgfMaterial {
            sides: 2,
            rd: Component::default(),
            td: Component::default(),
            ed: Component::default(),
            rs: Component::default(),
            rs_alpha: 0.0,
            ts: Component::default(),
            ts_alpha: 0.0,
            ir: (1.0, 0.0),
        }
    }
}

impl MgfMaterial {
    /// True when the material acts as a solid dielectric (one-sided, real ior > 1, transmits).
    pub fn is_solid_dielectric(&self) -> bool {
        self.sides == 1 && self.ts.value > 0.0 && self.ir.0 > 1.0 && self.ir.1 == 0.0
    }

    /// True when the orientation of a surface changes how it looks in radcast: it emits (from
    /// the front only) or it is a solid dielectric (front = outside).
    pub fn orientation_matters(&self) -> bool {
        self.ed.value > 0.0 || self.is_solid_dielectric()
    }

    /// True when emission of planar surfaces is two-sided (see the module doc).
    pub fn emits_two_sided(&self) -> bool {
        self.sides == 2 && self.ed.value > 0.0
    }

    /// The radcast material; `planar` says whether it goes on a planar primitive (only then may
    /// emission be two-sided). Returns messages for everything that was approximated.
    pub fn to_material(&self, name: &str, planar: bool) -> Result<(Material, Vec<String>), String> {
        let mut notes = Vec::new();
        let mut diffuse = self.rd.rgb();
        if self.td.value > 0.0 {
            // radcast has no diffuse transmission lobe; keep the energy as diffuse reflection.
            diffuse += self.td.rgb();
            notes.push(format!(
                "diffuse transmittance td {} has no radcast lobe; added to the diffuse reflectance",
                self.td.value
            ));
        }
        let solid = self.is_solid_dielectric();
        if self.sides == 2 && self.ts.value > 0.0 && self.ir.0 > 1.0 {
            notes.push(format!(
                "two-sided transmitting material with ir {}: treated as thin glass (ior 1) as the \
                 spec prescribes; make it 'sides 1' for a solid dielectric",
                self.ir.0
            ));
        }
        let (specular, transmission, ior) = if solid {
            // radcast's dielectric lobe already has Fresnel reflection: MGF's rs (the normal
            // incidence reflectance of the interface) is folded into its weight.
            (Rgb::ZERO, self.ts.rgb() + self.rs.rgb(), self.ir.0 as f32)
        } else {
            (self.rs.rgb(), self.ts.rgb(), 1.0)
        };
        let mut roughness = match (self.rs.value > 0.0, self.ts.value > 0.0) {
            (true, true) if self.rs_alpha != self.ts_alpha => {
                let a = if self.rs.value >= self.ts.value {
                    self.rs_alpha
                } else {
                    self.ts_alpha
                };
                notes.push(format!(
                    "rs roughness {} and ts roughness {} differ; radcast has one roughness, using {a}",
                    self.rs_alpha, self.ts_alpha
                ));
                a
            }
            (true, _) => self.rs_alpha,
            (false, true) => self.ts_alpha,
            (false, false) => 0.0,
        };
        if roughness > 1.0 {
            notes.push(format!("roughness {roughness} clamped to 1"));
            roughness = 1.0;
        }
        let mut d = diffuse;
        let mut s = specular;
        let mut t = transmission;
        let sum = (d + s + t).max_element();
        if sum > 1.0 + 1e-4 {
            // Saturated colours can push one RGB channel above 1 even when the photometric
            // values sum to <= 1: scale the whole material down, keeping its hue.
            let k = (1.0 / sum) * (1.0 - 1e-6);
            d *= k;
            s *= k;
            t *= k;
            notes.push(format!(
                "reflectance + transmittance reaches {sum:.4} in one RGB channel; scaled by {k:.4}"
            ));
        } else if sum > 1.0 {
            // Rounding only: no warning.
            let k = 1.0 / sum;
            d *= k;
            s *= k;
            t *= k;
        }
        let emission = self.ed.rgb() / std::f32::consts::PI;
        let mut m = Material::new(name, d, s, t, roughness as f32, ior, emission)
            .map_err(|e| e.to_string())?;
        m.two_sided_emission = planar && self.emits_two_sided();
        Ok((m, notes))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grey_diffuse_and_emission() {
        let mut m = MgfMaterial::default();
        m.rd.value = 0.5;
        m.ed.value = std::f64::consts::PI * 10.0;
        let (mat, notes) = m.to_material("x", false).unwrap();
        assert!(notes.is_empty());
        assert!((mat.diffuse - Rgb::splat(0.5)).abs().max_element() < 1e-5);
        assert!((mat.emission - Rgb::splat(10.0)).abs().max_element() < 1e-4);
        assert!(!mat.two_sided_emission);
        assert!(m.to_material("x", true).unwrap().0.two_sided_emission);
    }

    #[test]
    fn saturated_colour_is_scaled() {
        let m = MgfMaterial {
            rd: Component {
                value: 0.9,
                color: Color::from_xy(0.15, 0.06).unwrap(),
            },
            ..MgfMaterial::default()
        };
        let (mat, notes) = m.to_material("blue", false).unwrap();
        assert_eq!(notes.len(), 1);
        assert!(mat.diffuse.max_element() <= 1.0);
    }

    #[test]
    fn solid_glass_folds_reflection() {
        let mut m = MgfMaterial {
            sides: 1,
            ir: (1.5, 0.0),
            ..MgfMaterial::default()
        };
        m.rs.value = 0.04;
        m.ts.value = 0.9;
        let (mat, _) = m.to_material("g", false).unwrap();
        assert_eq!(mat.ior, 1.5);
        assert_eq!(mat.specular, Rgb::ZERO);
        assert!((mat.transmission - Rgb::splat(0.94)).abs().max_element() < 1e-5);
        m.sides = 2;
        let (mat, notes) = m.to_material("g", false).unwrap();
        assert_eq!(mat.ior, 1.0);
        assert_eq!(notes.len(), 1);
    }
}
