//! MGF colours (CIE 1931 chromaticities, spectra, black bodies, mixtures) and their conversion
//! to radcast's linear RGB.
//!
//! An MGF colour only gives a *chromaticity*: the magnitude comes from the entity that uses it
//! (`rd .5` is a photometric reflectance of 0.5). So a colour is kept as CIE (x, y), and every
//! spectral form is reduced to (x, y) when it is read: `cspec` and `cct` are integrated against
//! the colour-matching functions, and `cmix` adds the mixed colours' XYZ with the weights as
//! luminances (which is exactly what mixing their spectra normalised to equal luminance does).
//!
//! RGB: Rec. 709 / sRGB primaries with an **equal-energy white** (x = y = 1/3, MGF's neutral),
//! no chromatic adaptation: MGF's default colour becomes RGB (1, 1, 1). Out-of-gamut colours are
//! clipped at zero per channel. [`rgb_unit_luminance`] scales the result so that
//! [`crate::luminance`] of it is 1; callers multiply by the MGF value.
//!
//! Colour-matching functions: the multi-lobe Gaussian fit of the CIE 1931 2-degree observer by
//! Wyman, Sloan and Shirley (JCGT 2013), each function rescaled so that its integral equals
//! that of y-bar, which makes a flat spectrum exactly (1/3, 1/3).

use crate::Rgb;
use glam::{DMat3, DVec3};
use std::sync::OnceLock;

/// An MGF colour: CIE 1931 XYZ scaled to Y = 1 when its luminance is positive.
///
/// Spectra with negative values (components for complementary mixing, e.g. the CIE daylight
/// basis functions) may have no valid chromaticity on their own; they are kept as they are and
/// only rejected when a material uses them ([`Color::is_physical`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Color {
    xyz: DVec3,
}

impl Default for Color {
    /// Equal-energy white, MGF's neutral colour.
    fn default() -> Self {
        Color { xyz: DVec3::ONE }
    }
}

/// Wavelength range used for integration, nm.
const LAMBDA_MIN: f64 = 360.0;
const LAMBDA_MAX: f64 = 830.0;

impl Color {
    /// A colour from `cxy`. The spec asks for x, y > 0 and x + y < 1; like the reference
    /// parser, the boundary (x = 0, x + y = 1) is accepted as real files use it.
    pub fn from_xy(x: f64, y: f64) -> Result<Color, String> {
        if x >= 0.0 && y > 1e-6 && x + y <= 1.0 + 1e-9 {
            let z = (1.0 - x - y).max(0.0);
            Ok(Color {
                xyz: DVec3::new(x / y, 1.0, z / y),
            })
        } else {
            Err(format!(
                "chromaticity ({x}, {y}) is impossible: need x >= 0, y > 0, x + y <= 1"
            ))
        }
    }

    fn from_xyz(c: DVec3) -> Result<Color, String> {
        if !c.is_finite() {
            return Err("the colour is not finite".into());
        }
        Ok(Color {
            xyz: if c.y > 0.0 { c / c.y } else { c },
        })
    }

    /// The CIE (x, y) chromaticity, if the colour is physical.
    pub fn chromaticity(&self) -> Option<(f64, f64)> {
        let c = self.xyz;
        let sum = c.x + c.y + c.z;
        (self.is_physical() && sum > 0.0).then(|| (c.x / sum, c.y / sum))
    }

    /// True when the colour has positive luminance and non-negative X and Z.
    pub fn is_physical(&self) -> bool {
        self.xyz.y > 0.0 && self.xyz.x >= 0.0 && self.xyz.z >= 0.0
    }

    /// The colour of a relative spectrum sampled evenly from `lmin` to `lmax` nm (`cspec`),
    /// zero outside that range.
    pub fn from_spectrum(lmin: f64, lmax: f64, samples: &[f64]) -> Result<Color, String> {
        if samples.len() < 2 {
            return Err("cspec needs at least two spectral values".into());
        }
        if lmin.is_nan() || lmax.is_nan() || lmin <= 0.0 || lmax <= lmin {
            return Err(format!(
                "cspec range {lmin}..{lmax} nm is empty or negative"
            ));
        }
        let step = (lmax - lmin) / (samples.len() - 1) as f64;
        let value = |l: f64| -> f64 {
            let u = (l - lmin) / step;
            let i = (u.floor().max(0.0) as usize).min(samples.len() - 2);
            let f = (u - i as f64).clamp(0.0, 1.0);
            samples[i] * (1.0 - f) + samples[i + 1] * f
        };
        let a = lmin.max(LAMBDA_MIN);
        let b = lmax.min(LAMBDA_MAX);
        if a >= b {
            return Err(format!(
                "cspec range {lmin}..{lmax} nm lies outside the visible range"
            ));
        }
        // At least 1 nm resolution and 4 points per sample interval.
        let h = (step / 4.0).min(1.0);
        Color::from_xyz(integrate(a, b, h, value))
    }

    /// The colour of a black body at `kelvin` (`cct`).
    pub fn blackbody(kelvin: f64) -> Result<Color, String> {
        if kelvin.is_nan() || kelvin <= 0.0 {
            return Err(format!("cct {kelvin}: the temperature must be > 0 K"));
        }
        // Planck's law in log space, normalised by its maximum over the visible range, so
        // that neither very hot nor very cold temperatures overflow.
        const C2: f64 = 1.438_776_9e7; // second radiation constant, nm K
        let log_b = |l: f64| {
            let a = C2 / (l * kelvin);
            let log_expm1 = if a > 30.0 { a } else { a.exp_m1().ln() };
            -5.0 * l.ln() - log_expm1
        };
        let reference = (0..=470)
            .map(|i| log_b(LAMBDA_MIN + i as f64))
            .fold(f64::MIN, f64::max);
        let c = Color::from_xyz(integrate(LAMBDA_MIN, LAMBDA_MAX, 1.0, |l| {
            (log_b(l) - reference).exp()
        }))?;
        if c.is_physical() {
            Ok(c)
        } else {
            Err(format!("cct {kelvin}: too cold to have a visible colour"))
        }
    }

    /// `cmix`: the sum of colours weighted by their relative luminance.
    pub fn mix(parts: &[(f64, Color)]) -> Result<Color, String> {
        let total: f64 = parts.iter().map(|(w, _)| w).sum();
        if total.is_nan() || total <= 0.0 {
            return Err("cmix weights must sum to a positive number".into());
        }
        let xyz = parts
            .iter()
            .fold(DVec3::ZERO, |acc, (w, c)| acc + c.xyz * *w);
        Color::from_xyz(xyz)
    }
}

/// Trapezoid integral of `f(l) * cmf(l)` over `[a, b]` with steps of at most `h`.
fn integrate(a: f64, b: f64, h: f64, f: impl Fn(f64) -> f64) -> DVec3 {
    let n = ((b - a) / h).ceil().clamp(1.0, 1e6) as usize;
    let dl = (b - a) / n as f64;
    let mut sum = DVec3::ZERO;
    for i in 0..=n {
        let l = a + dl * i as f64;
        let w = if i == 0 || i == n { 0.5 } else { 1.0 };
        sum += cmf(l) * (f(l) * w * dl);
    }
    sum
}

fn lobe(l: f64, mu: f64, s1: f64, s2: f64) -> f64 {
    let t = (l - mu) / if l < mu { s1 } else { s2 };
    (-0.5 * t * t).exp()
}

fn cmf_raw(l: f64) -> DVec3 {
    DVec3::new(
        1.056 * lobe(l, 599.8, 37.9, 31.0) + 0.362 * lobe(l, 442.0, 16.0, 26.7)
            - 0.065 * lobe(l, 501.1, 20.4, 26.2),
        0.821 * lobe(l, 568.8, 46.9, 40.5) + 0.286 * lobe(l, 530.9, 16.3, 31.1),
        1.217 * lobe(l, 437.0, 11.8, 36.0) + 0.681 * lobe(l, 459.0, 26.0, 13.8),
    )
}

/// Colour-matching functions, rescaled so that a flat spectrum is equal-energy white.
fn cmf(l: f64) -> DVec3 {
    static NORM: OnceLock<DVec3> = OnceLock::new();
    let norm = NORM.get_or_init(|| {
        let n = 4700;
        let dl = (LAMBDA_MAX - LAMBDA_MIN) / n as f64;
        let s = (0..=n).fold(DVec3::ZERO, |acc, i| {
            acc + cmf_raw(LAMBDA_MIN + dl * i as f64)
        });
        DVec3::new(s.y / s.x, 1.0, s.y / s.z)
    });
    cmf_raw(l) * *norm
}

/// XYZ -> linear RGB for Rec. 709 primaries and an equal-energy white point.
fn xyz_to_rgb() -> &'static DMat3 {
    static M: OnceLock<DMat3> = OnceLock::new();
    M.get_or_init(|| {
        let prim = |x: f64, y: f64| DVec3::new(x / y, 1.0, (1.0 - x - y) / y);
        let p = DMat3::from_cols(prim(0.64, 0.33), prim(0.30, 0.60), prim(0.15, 0.06));
        // Scale the primaries so that RGB (1,1,1) is the white point XYZ (1,1,1).
        let s = p.inverse() * DVec3::ONE;
        let rgb_to_xyz = p * DMat3::from_diagonal(s);
        rgb_to_xyz.inverse()
    })
}

/// Linear RGB of a colour, clipped to be non-negative and scaled so that `crate::luminance`
/// of it is 1. A non-physical colour gives grey (materials reject those when they are read).
pub fn rgb_unit_luminance(c: Color) -> Rgb {
    if !c.is_physical() {
        return Rgb::ONE;
    }
    let rgb = (*xyz_to_rgb() * c.xyz).max(DVec3::ZERO).as_vec3();
    let y = crate::luminance(rgb);
    if y > 1e-12 && y.is_finite() {
        rgb / y
    } else {
        // Unreachable for physical colours (some channel is always positive).
        Rgb::ONE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neutral_is_grey() {
        let g = rgb_unit_luminance(Color::default());
        assert!((g - Rgb::ONE).abs().max_element() < 1e-5, "{g}");
        let flat = Color::from_spectrum(380.0, 780.0, &[1.0; 41])
            .unwrap()
            .chromaticity()
            .unwrap();
        assert!(
            (flat.0 - 1.0 / 3.0).abs() < 2e-3 && (flat.1 - 1.0 / 3.0).abs() < 2e-3,
            "{flat:?}"
        );
    }

    #[test]
    fn planckian_locus() {
        // Illuminant A (2856 K) is (0.4476, 0.4074); 6504 K is about (0.3135, 0.3236).
        let a = Color::blackbody(2856.0).unwrap().chromaticity().unwrap();
        assert!(
            (a.0 - 0.4476).abs() < 3e-3 && (a.1 - 0.4074).abs() < 3e-3,
            "{a:?}"
        );
        let d = Color::blackbody(6504.0).unwrap().chromaticity().unwrap();
        assert!(
            (d.0 - 0.3135).abs() < 3e-3 && (d.1 - 0.3236).abs() < 3e-3,
            "{d:?}"
        );
        assert!(Color::blackbody(100.0).is_ok());
        let _ = Color::blackbody(1e-3);
        assert!(Color::blackbody(1e9).is_ok());
    }

    #[test]
    fn mixing_primaries_gives_white() {
        // The spec's example: nominal CRT primaries mixed by luminance give white.
        let r = Color::from_xy(0.64, 0.33).unwrap();
        let g = Color::from_xy(0.29, 0.60).unwrap();
        let b = Color::from_xy(0.15, 0.06).unwrap();
        let w = Color::mix(&[(0.265, r), (0.670, g), (0.065, b)])
            .unwrap()
            .chromaticity()
            .unwrap();
        assert!(
            (w.0 - 1.0 / 3.0).abs() < 0.01 && (w.1 - 1.0 / 3.0).abs() < 0.01,
            "{w:?}"
        );
    }
}
