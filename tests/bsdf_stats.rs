//! Statistical tests of the material sampling routines (pbrt-style).
//!
//! - Chi-square goodness of fit of `Material::sample` against `Material::pdf`: directions are
//!   binned over `(cos θ, φ)` on the whole sphere, the expected count of every bin is the
//!   numerically integrated pdf, bins with expected count < 5 are pooled, and each test must
//!   pass at significance 0.01 with a Sidak correction over all the tests.
//! - The integral of the pdf over the sphere (≤ 1, ≈ 1 where nothing is lost).
//! - White-furnace albedos.
use glam::{Vec2, Vec3};
use radcast::material::{Material, TransportMode};
use radcast::sampling::Rng;
use radcast::Rgb;
use rayon::prelude::*;
use std::f64::consts::PI;

const THETA_BINS: usize = 10;
const PHI_BINS: usize = 20;
const SAMPLES: usize = 1_000_000;
const SIGNIFICANCE: f64 = 0.01;

fn mat(d: f32, s: f32, t: f32, roughness: f32, ior: f32) -> Material {
    Material::new(
        "m",
        Rgb::splat(d),
        Rgb::splat(s),
        Rgb::splat(t),
        roughness,
        ior,
        Rgb::ZERO,
    )
    .unwrap()
}

/// `wo` at the given cosine with +z (negative: below), in the x-z plane tilted a little
/// off it so that no symmetry of the histogram is assumed.
fn wo_at(cos_theta: f32) -> Vec3 {
    let s = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    Vec3::new(s * 0.9f32.cos(), s * 0.9f32.sin(), cos_theta)
}

fn dir(c: f64, phi: f64) -> Vec3 {
    let s = (1.0 - c * c).max(0.0).sqrt();
    Vec3::new((s * phi.cos()) as f32, (s * phi.sin()) as f32, c as f32)
}

/// Adaptive Simpson quadrature of `f` over `[a, b]`.
fn adaptive_simpson(f: &dyn Fn(f64) -> f64, a: f64, b: f64, eps: f64, depth: u32) -> f64 {
    // The textbook recursion: passing the three known values avoids re-evaluating f.
    #[allow(clippy::too_many_arguments)]
    fn rec(
        f: &dyn Fn(f64) -> f64,
        a: f64,
        b: f64,
        fa: f64,
        fm: f64,
        fb: f64,
        whole: f64,
        eps: f64,
        depth: u32,
    ) -> f64 {
        let m = 0.5 * (a + b);
        let (lm, rm) = (0.5 * (a + m), 0.5 * (m + b));
        let (flm, frm) = (f(lm), f(rm));
        let left = (m - a) / 6.0 * (fa + 4.0 * flm + fm);
        let right = (b - m) / 6.0 * (fm + 4.0 * frm + fb);
        let delta = left + right - whole;
        if depth == 0 || delta.abs() <= 15.0 * eps {
            return left + right + delta / 15.0;
        }
        rec(f, a, m, fa, flm, fm, left, eps / 2.0, depth - 1)
            + rec(f, m, b, fm, frm, fb, right, eps / 2.0, depth - 1)
    }
    // Start from a fixed subdivision so that narrow peaks are not stepped over.
    let pieces = 8;
    let h = (b - a) / pieces as f64;
    (0..pieces)
        .map(|k| {
            let (x0, x1) = (a + k as f64 * h, a + (k + 1) as f64 * h);
            let (f0, fm, f1) = (f(x0), f(0.5 * (x0 + x1)), f(x1));
            let whole = h / 6.0 * (f0 + 4.0 * fm + f1);
            rec(f, x0, x1, f0, fm, f1, whole, eps / pieces as f64, depth)
        })
        .sum()
}

/// Integral of `pdf` over each `(cos θ, φ)` bin. The polar integral is done in θ
/// (`d cos θ = sin θ dθ`), which resolves peaks at the poles much better than `cos θ`.
fn expected_fractions(pdf: &(dyn Fn(Vec3) -> f64 + Sync)) -> Vec<f64> {
    (0..THETA_BINS * PHI_BINS)
        .into_par_iter()
        .map(|k| {
            let (i, j) = (k / PHI_BINS, k % PHI_BINS);
            let c0 = -1.0 + 2.0 * i as f64 / THETA_BINS as f64;
            let c1 = -1.0 + 2.0 * (i + 1) as f64 / THETA_BINS as f64;
            let (t0, t1) = (c1.acos(), c0.acos());
            let p0 = 2.0 * PI * j as f64 / PHI_BINS as f64;
            let p1 = 2.0 * PI * (j + 1) as f64 / PHI_BINS as f64;
            let inner = |phi: f64| {
                let g = |t: f64| pdf(dir(t.cos(), phi)) * t.sin();
                adaptive_simpson(&g, t0, t1, 1e-7, 14)
            };
            adaptive_simpson(&inner, p0, p1, 1e-6, 10)
        })
        .collect()
}

fn bin_of(w: Vec3) -> usize {
    let c = (w.z as f64).clamp(-1.0, 1.0);
    let i = (((c + 1.0) / 2.0 * THETA_BINS as f64) as usize).min(THETA_BINS - 1);
    let mut phi = (w.y as f64).atan2(w.x as f64);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    let j = ((phi / (2.0 * PI) * PHI_BINS as f64) as usize).min(PHI_BINS - 1);
    i * PHI_BINS + j
}

/// `ln Γ(x)` (Lanczos, g = 7, n = 9).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (k, c) in C.iter().enumerate().skip(1) {
        a += c / (x + k as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Regularised upper incomplete gamma `Q(a, x)`.
fn gamma_q(a: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let front = (-x + a * x.ln() - ln_gamma(a)).exp();
    if x < a + 1.0 {
        // Series for P(a, x).
        let (mut sum, mut term, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..10_000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * front
    } else {
        // Continued fraction for Q(a, x) (modified Lentz).
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        front * h
    }
}

/// p-value of the chi-square test of `observed` against `expected` counts, pooling bins
/// with expected count < 5 (pbrt's rule). A count in a bin of expected 0 fails outright.
fn chi2_p_value(observed: &[u64], expected: &[f64]) -> (f64, usize) {
    let mut cells: Vec<(f64, f64)> = observed
        .iter()
        .zip(expected)
        .map(|(&o, &e)| (o as f64, e))
        .collect();
    cells.sort_by(|a, b| a.1.total_cmp(&b.1));
    let (mut pooled_o, mut pooled_e) = (0.0, 0.0);
    let (mut chsq, mut dof) = (0.0, 0usize);
    for &(o, e) in &cells {
        if e <= 0.0 {
            if o > 0.0 {
                return (0.0, 0);
            }
        } else if e < 5.0 || (pooled_e > 0.0 && pooled_e < 5.0) {
            pooled_o += o;
            pooled_e += e;
        } else {
            chsq += (o - e) * (o - e) / e;
            dof += 1;
        }
    }
    if pooled_e > 0.0 || pooled_o > 0.0 {
        chsq += (pooled_o - pooled_e) * (pooled_o - pooled_e) / pooled_e.max(1e-300);
        dof += 1;
    }
    if dof <= 1 {
        return (1.0, dof);
    }
    let dof = dof - 1;
    (gamma_q(dof as f64 / 2.0, chsq / 2.0), dof)
}

struct Case {
    name: String,
    material: Material,
    wo: Vec3,
}

fn chi2_cases() -> Vec<Case> {
    let mut cases = Vec::new();
    let mut add = |name: String, material: Material, cos_o: f32| {
        cases.push(Case {
            name: format!("{name}, cos wo {cos_o}"),
            material,
            wo: wo_at(cos_o),
        })
    };
    for cos_o in [0.8, -0.3] {
        add("lambert".into(), mat(1.0, 0.0, 0.0, 0.0, 1.0), cos_o);
    }
    for alpha in [0.05, 0.2, 0.5, 1.0] {
        for cos_o in [1.0, 0.7, 0.25, -0.5] {
            add(
                format!("ggx alpha {alpha}"),
                mat(0.0, 1.0, 0.0, alpha, 1.0),
                cos_o,
            );
        }
    }
    for alpha in [0.1, 0.5] {
        for cos_o in [0.9, 0.4, -0.9, -0.4] {
            add(
                format!("rough dielectric ior 1.5 alpha {alpha}"),
                mat(0.0, 0.0, 1.0, alpha, 1.5),
                cos_o,
            );
        }
    }
    for cos_o in [0.6, -0.8] {
        add(
            "diffuse 0.5 + ggx 0.5 alpha 0.15".into(),
            mat(0.5, 0.5, 0.0, 0.15, 1.0),
            cos_o,
        );
        add(
            "diffuse 0.2 + ggx 0.3 alpha 0.4 + glass 0.5 alpha 0.3".into(),
            mat(0.2, 0.3, 0.5, 0.3, 1.33),
            cos_o,
        );
        // A smooth lobe mixed in: its delta samples are not binned and its selection
        // probability is missing from the pdf's integral.
        add(
            "diffuse 0.6 + mirror 0.4".into(),
            mat(0.6, 0.4, 0.0, 0.0, 1.0),
            cos_o,
        );
    }
    cases
}

#[test]
fn chi_square_sampling_matches_pdf() {
    let cases = chi2_cases();
    // Sidak correction: the family of tests fails with probability SIGNIFICANCE.
    let threshold = 1.0 - (1.0 - SIGNIFICANCE).powf(1.0 / cases.len() as f64);
    let n = Vec3::Z;
    let results: Vec<(String, f64, usize, f64)> = cases
        .par_iter()
        .enumerate()
        .map(|(k, case)| {
            let m = &case.material;
            let mut rng = Rng::new(2024, k as u64);
            let mut observed = vec![0u64; THETA_BINS * PHI_BINS];
            for _ in 0..SAMPLES {
                let s = m.sample(
                    n,
                    case.wo,
                    rng.next_f32(),
                    rng.next_vec2(),
                    TransportMode::Radiance,
                );
                if let Some(s) = s.filter(|s| !s.delta) {
                    observed[bin_of(s.wi)] += 1;
                }
            }
            let pdf = |wi: Vec3| m.pdf(n, case.wo, wi) as f64;
            let fractions = expected_fractions(&pdf);
            let integral: f64 = fractions.iter().sum();
            let expected: Vec<f64> = fractions.iter().map(|f| f * SAMPLES as f64).collect();
            let (p, dof) = chi2_p_value(&observed, &expected);
            (case.name.clone(), p, dof, integral)
        })
        .collect();
    let mut failures = Vec::new();
    for (name, p, dof, integral) in &results {
        println!("chi2 {name:60} p = {p:.4}  dof = {dof:3}  pdf integral = {integral:.5}");
        if *p < threshold {
            failures.push(format!("{name}: p = {p} < {threshold}"));
        }
        if *integral > 1.0 + 1e-3 {
            failures.push(format!("{name}: pdf integrates to {integral} > 1"));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn pdf_integrates_to_one_where_nothing_is_lost() {
    let n = Vec3::Z;
    let lambert = mat(0.8, 0.0, 0.0, 0.0, 1.0);
    for cos_o in [0.9f32, 0.2, -0.7] {
        let wo = wo_at(cos_o);
        let i: f64 = expected_fractions(&|wi| lambert.pdf(n, wo, wi) as f64)
            .iter()
            .sum();
        assert!((i - 1.0).abs() < 1e-3, "lambert: {i}");
    }
    // Rough glass from outside: only the samples whose reflection goes below the surface or
    // whose refraction comes back out are lost (a few per cent at alpha 0.5).
    for (alpha, loss) in [(0.1f32, 0.005), (0.5, 0.05)] {
        let glass = mat(0.0, 0.0, 1.0, alpha, 1.5);
        for cos_o in [0.9f32, 0.5] {
            let wo = wo_at(cos_o);
            let i: f64 = expected_fractions(&|wi| glass.pdf(n, wo, wi) as f64)
                .iter()
                .sum();
            println!("rough glass alpha {alpha} cos {cos_o}: pdf integral {i:.5}");
            assert!(
                i <= 1.0 + 1e-3 && i > 1.0 - loss,
                "glass alpha {alpha}: {i}"
            );
        }
    }
}

/// Mean weight of `count` samples and its standard error (red channel).
fn furnace(m: &Material, wo: Vec3, count: usize, seed: u64, non_diffuse: bool) -> (f64, f64) {
    let mut rng = Rng::new(seed, 7);
    let (mut sum, mut sum2) = (0.0f64, 0.0f64);
    for _ in 0..count {
        let (ul, u): (f32, Vec2) = (rng.next_f32(), rng.next_vec2());
        let s = if non_diffuse {
            m.sample_non_diffuse(Vec3::Z, wo, ul, u, TransportMode::Importance)
        } else {
            m.sample(Vec3::Z, wo, ul, u, TransportMode::Importance)
        };
        if let Some(s) = s {
            let w = s.weight.x as f64;
            sum += w;
            sum2 += w * w;
        }
    }
    let mean = sum / count as f64;
    let var = (sum2 / count as f64 - mean * mean).max(0.0);
    (mean, (var / count as f64).sqrt())
}

#[test]
fn white_furnace() {
    let count = 400_000;
    let cosines = [1.0f32, 0.7, 0.3, 0.05, -0.6];
    let check = |name: &str, m: &Material, lo: f64, hi: f64| {
        for (k, &c) in cosines.iter().enumerate() {
            // Near grazing even a smooth-ish microfacet surface masks a few per cent away.
            let lo = if c.abs() < 0.1 { lo.min(0.9) } else { lo };
            let (a, se) = furnace(m, wo_at(c), count, k as u64, false);
            println!("furnace {name:40} cos {c:5}: albedo {a:.5} ± {se:.5}");
            assert!(
                a <= hi + 4.0 * se && a >= lo - 4.0 * se,
                "{name} cos {c}: {a} not in [{lo}, {hi}]"
            );
        }
    };
    check(
        "lambert 1",
        &mat(1.0, 0.0, 0.0, 0.0, 1.0),
        1.0 - 1e-5,
        1.0 + 1e-5,
    );
    check(
        "mirror 0.9",
        &mat(0.0, 0.9, 0.0, 0.0, 1.0),
        0.9 - 1e-6,
        0.9 + 1e-6,
    );
    check(
        "smooth glass 1.5",
        &mat(0.0, 0.0, 1.0, 0.0, 1.5),
        1.0 - 1e-6,
        1.0 + 1e-6,
    );
    check(
        "smooth glass 0.7",
        &mat(0.0, 0.0, 0.7, 0.0, 1.5),
        0.7 - 1e-6,
        0.7 + 1e-6,
    );
    check(
        "thin glass ior 1",
        &mat(0.0, 0.0, 0.9, 0.4, 1.0),
        0.9 - 1e-6,
        0.9 + 1e-6,
    );
    check("ggx alpha 0.01", &mat(0.0, 1.0, 0.0, 0.01, 1.0), 0.99, 1.0);
    check("ggx alpha 0.3", &mat(0.0, 1.0, 0.0, 0.3, 1.0), 0.7, 1.0);
    check("ggx alpha 1", &mat(0.0, 1.0, 0.0, 1.0, 1.0), 0.2, 1.0);
    check(
        "rough glass alpha 0.01",
        &mat(0.0, 0.0, 1.0, 0.01, 1.5),
        0.98,
        1.0,
    );
    check(
        "rough glass alpha 0.3",
        &mat(0.0, 0.0, 1.0, 0.3, 1.5),
        0.6,
        1.0,
    );
    check(
        "rough glass alpha 1",
        &mat(0.0, 0.0, 1.0, 1.0, 1.5),
        0.2,
        1.0,
    );
    check(
        "mixed 0.4 + ggx 0.6 alpha 0.2",
        &mat(0.4, 0.6, 0.0, 0.2, 1.0),
        0.9,
        1.0,
    );
    check(
        "mixed 0.2 + ggx 0.3 + glass 0.5",
        &mat(0.2, 0.3, 0.5, 0.2, 1.5),
        0.85,
        1.0,
    );
    // The non-diffuse part of a mixed material carries exactly the non-diffuse lobes.
    let m = mat(0.5, 0.2, 0.3, 0.0, 1.5);
    for c in cosines {
        let (a, _) = furnace(&m, wo_at(c), 10_000, 3, true);
        assert!((a - 0.5).abs() < 1e-5, "non-diffuse part: {a}");
    }
}
