//! Image error metrics.
use super::Image;
use serde::Serialize;

/// The difference between a test image and a reference.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// Root mean squared difference over all pixels and channels.
    pub rmse: f64,
    /// Relative MSE: `mean(d^2 / (ref^2 + 1e-2))` over all pixels and channels.
    pub rel_mse: f64,
    /// Per channel, mean(test) / mean(ref) (1 = same overall brightness).
    pub mean_ratio: [f64; 3],
}

/// Why `img` cannot be a reference, if it cannot: a NaN, infinite or negative channel
/// (radiance is finite and never negative; the metrics would be NaN or meaningless), or
/// every pixel black (a relative error against nothing). The sentence names the first bad
/// pixel (column, row).
pub fn check_reference(img: &Image) -> Result<(), String> {
    let at = |i: usize| (i % img.width.max(1) as usize, i / img.width.max(1) as usize);
    if let Some(i) = img.pixels.iter().position(|p| !p.is_finite()) {
        return Err(format!(
            "pixel {:?} is {} : a reference must be finite",
            at(i),
            img.pixels[i]
        ));
    }
    if let Some(i) = img.pixels.iter().position(|p| p.min_element() < 0.0) {
        return Err(format!(
            "pixel {:?} is {}: a reference has no negative channel",
            at(i),
            img.pixels[i]
        ));
    }
    if img.pixels.iter().all(|p| p.max_element() == 0.0) {
        return Err("every pixel is black: there is nothing to measure an error against".into());
    }
    Ok(())
}

/// Compares `test` against `reference`; `None` when the sizes differ.
pub fn compare(reference: &Image, test: &Image) -> Option<Comparison> {
    compare_where(reference, test, |_| true)
}

/// [`compare`] over the pixels `keep(index)` selects (row-major index); `None` when the sizes
/// differ or no pixel is kept.
pub fn compare_where(
    reference: &Image,
    test: &Image,
    keep: impl Fn(usize) -> bool,
) -> Option<Comparison> {
    if (reference.width, reference.height) != (test.width, test.height) {
        return None;
    }
    let mut se = 0.0f64;
    let mut rel = 0.0f64;
    let mut sum_ref = [0.0f64; 3];
    let mut sum_test = [0.0f64; 3];
    let mut kept = 0usize;
    for (i, (r, t)) in reference.pixels.iter().zip(&test.pixels).enumerate() {
        if !keep(i) {
            continue;
        }
        kept += 1;
        for c in 0..3 {
            let (rv, tv) = (r[c] as f64, t[c] as f64);
            let d = tv - rv;
            se += d * d;
            rel += d * d / (rv * rv + 1e-2);
            sum_ref[c] += rv;
            sum_test[c] += tv;
        }
    }
    if kept == 0 {
        return None;
    }
    let n = (kept * 3) as f64;
    let ratio = |c: usize| {
        if sum_ref[c] > 0.0 {
            sum_test[c] / sum_ref[c]
        } else {
            f64::NAN
        }
    };
    Some(Comparison {
        rmse: (se / n).sqrt(),
        rel_mse: rel / n,
        mean_ratio: [ratio(0), ratio(1), ratio(2)],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Rgb;

    #[test]
    fn known_differences() {
        let mut a = Image::new(2, 1);
        a.pixels = vec![Rgb::splat(1.0), Rgb::splat(0.0)];
        let mut b = a.clone();
        let same = compare(&a, &b).unwrap();
        assert_eq!(same.rmse, 0.0);
        assert_eq!(same.rel_mse, 0.0);
        b.pixels[0] = Rgb::splat(2.0);
        let c = compare(&a, &b).unwrap();
        // One of two pixels is off by 1 in all channels: MSE 0.5.
        assert!((c.rmse - 0.5f64.sqrt()).abs() < 1e-12);
        assert!((c.rel_mse - 0.5 / 1.01).abs() < 1e-12);
        assert!((c.mean_ratio[0] - 2.0).abs() < 1e-12);
        assert!(compare(&a, &Image::new(1, 2)).is_none());
        // Only the second pixel: no difference there.
        let d = compare_where(&a, &b, |i| i == 1).unwrap();
        assert_eq!(d.rmse, 0.0);
        assert!(compare_where(&a, &b, |_| false).is_none());
    }

    #[test]
    fn references_must_be_finite_non_negative_and_not_black() {
        let mut a = Image::new(3, 2);
        assert!(check_reference(&a).unwrap_err().contains("black"));
        a.set(1, 0, Rgb::splat(0.5));
        assert_eq!(check_reference(&a), Ok(()));
        for (bad, word) in [
            (f32::NAN, "finite"),
            (f32::INFINITY, "finite"),
            (-1e-3, "negative"),
        ] {
            let mut b = a.clone();
            b.set(2, 1, Rgb::new(0.1, bad, 0.1));
            let e = check_reference(&b).unwrap_err();
            assert!(e.contains(word) && e.contains("(2, 1)"), "{e}");
        }
    }
}
