//! Reading and writing EXR and PNG files.
use super::{srgb_decode, srgb_encode, Image};
use crate::Rgb;
use std::path::Path;

/// An image file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    /// The extension is neither `.exr` nor `.png`.
    #[error("{0}: unsupported image type (expected .exr or .png)")]
    UnsupportedType(String),
    /// The image holds NaN or infinite values; they are never written.
    #[error("{0}: refusing to write an image with NaN or infinite pixels")]
    NotFinite(String),
    /// The codec or the file system failed.
    #[error("{path}: {source}")]
    Codec {
        /// The file.
        path: String,
        /// What failed.
        source: image::ImageError,
    },
}

enum Kind {
    Exr,
    Png,
}

fn kind(path: &Path) -> Result<Kind, ImageError> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
    {
        Some(e) if e == "exr" => Ok(Kind::Exr),
        Some(e) if e == "png" => Ok(Kind::Png),
        _ => Err(ImageError::UnsupportedType(path.display().to_string())),
    }
}

/// Checks that `path` names an image type radcast writes, before any work is spent on it.
pub fn check_output_path(path: &Path) -> Result<(), ImageError> {
    kind(path).map(|_| ())
}

/// Writes `img` to `path`; `.png` files are scaled by `exposure` and sRGB-encoded.
pub fn write_image(img: &Image, path: &Path, exposure: f32) -> Result<(), ImageError> {
    let name = || path.display().to_string();
    let k = kind(path)?;
    if !img.is_finite() {
        return Err(ImageError::NotFinite(name()));
    }
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| ImageError::Codec {
            path: name(),
            source: image::ImageError::IoError(e),
        })?;
    }
    let res = match k {
        Kind::Exr => {
            let buf: Vec<f32> = img.pixels.iter().flat_map(|p| p.to_array()).collect();
            image::Rgb32FImage::from_raw(img.width, img.height, buf)
                .expect("buffer length is width * height * 3 by construction")
                .save_with_format(path, image::ImageFormat::OpenExr)
        }
        Kind::Png => to_rgb8(img, exposure).save_with_format(path, image::ImageFormat::Png),
    };
    res.map_err(|source| ImageError::Codec {
        path: name(),
        source,
    })
}

/// The 8-bit sRGB version of `img` after scaling by `exposure`.
pub fn to_rgb8(img: &Image, exposure: f32) -> image::RgbImage {
    let mut buf = Vec::with_capacity(img.pixels.len() * 3);
    for p in &img.pixels {
        buf.extend(encode_srgb8(*p * exposure));
    }
    image::RgbImage::from_raw(img.width, img.height, buf)
        .expect("buffer length is width * height * 3 by construction")
}

/// Entries of the sRGB encoding table, over linear [0, 1].
const SRGB_STEPS: usize = 1 << 16;

/// A linear colour as 8-bit sRGB: every 8-bit output (PNG files, streamed frames, the
/// window) goes through this one table, which stands in for a `powf` per channel (a third
/// of a 640x480 frame's conversion time went there). Its step of 1/65535 moves a channel
/// by at most 0.03 of a code value from the exact encoding. Negative and NaN channels read
/// as 0, those above 1 as 255.
#[inline]
pub fn encode_srgb8(c: crate::Rgb) -> [u8; 3] {
    static TABLE: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    let t = TABLE.get_or_init(|| {
        (0..SRGB_STEPS)
            .map(|i| {
                let x = i as f32 / (SRGB_STEPS - 1) as f32;
                (srgb_encode(x) * 255.0 + 0.5) as u8
            })
            .collect()
    });
    let at = |x: f32| {
        // `as usize` saturates, and NaN becomes 0.
        t[((x * (SRGB_STEPS - 1) as f32 + 0.5) as usize).min(SRGB_STEPS - 1)]
    };
    [at(c.x), at(c.y), at(c.z)]
}

/// Reads an EXR (linear) or PNG (sRGB, decoded to linear) file.
pub fn read_image(path: &Path) -> Result<Image, ImageError> {
    let name = || path.display().to_string();
    let k = kind(path)?;
    let dynimg = image::open(path).map_err(|source| ImageError::Codec {
        path: name(),
        source,
    })?;
    let (width, height) = (dynimg.width(), dynimg.height());
    let pixels = match k {
        Kind::Exr => dynimg
            .to_rgb32f()
            .pixels()
            .map(|p| Rgb::new(p.0[0], p.0[1], p.0[2]))
            .collect(),
        Kind::Png => dynimg
            .to_rgb8()
            .pixels()
            .map(|p| Rgb::from_array(p.0.map(|c| srgb_decode(c as f32 / 255.0))))
            .collect(),
    };
    Ok(Image {
        width,
        height,
        pixels,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient() -> Image {
        let mut img = Image::new(7, 5);
        for y in 0..5 {
            for x in 0..7 {
                img.set(
                    x,
                    y,
                    Rgb::new(x as f32 * 0.1, y as f32 * 0.2, 0.05 + (x * y) as f32 * 0.3),
                );
            }
        }
        img
    }

    #[test]
    fn exr_round_trips_exactly() {
        let dir = std::env::temp_dir().join(format!("radcast-io-{}", std::process::id()));
        let p = dir.join("g.exr");
        let img = gradient();
        write_image(&img, &p, 1.0).unwrap();
        let back = read_image(&p).unwrap();
        assert_eq!(img, back);
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn png_round_trips_within_quantisation() {
        let dir = std::env::temp_dir().join(format!("radcast-io-png-{}", std::process::id()));
        let p = dir.join("g.png");
        let img = gradient();
        write_image(&img, &p, 1.0).unwrap();
        let back = read_image(&p).unwrap();
        for (a, b) in img.pixels.iter().zip(&back.pixels) {
            let a = a.min(Rgb::ONE);
            // 8-bit sRGB steps are at most ~1.5% of the value above black.
            assert!(
                (a - *b).abs().max_element() <= 0.01 + 0.02 * a.max_element(),
                "{a} vs {b}"
            );
        }
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn refuses_nan_and_unknown_types() {
        let mut img = gradient();
        img.set(1, 1, Rgb::new(f32::NAN, 0.0, 0.0));
        let p = std::env::temp_dir().join("radcast-never-written.exr");
        assert!(matches!(
            write_image(&img, &p, 1.0),
            Err(ImageError::NotFinite(_))
        ));
        assert!(!p.exists());
        let q = std::env::temp_dir().join("x.bmp");
        assert!(matches!(
            write_image(&gradient(), &q, 1.0),
            Err(ImageError::UnsupportedType(_))
        ));
    }
}
