//! Log-log line plots as PNG, with a built-in 3x5 pixel font (no font files, no display).
//!
//! Enough for the time/error curves of `radcast bench-error`: decade grid lines labelled
//! `1e-3`, series drawn as lines with square markers, a legend, axis titles.

use image::{Rgb as Px, RgbImage};

/// One series: a name, a colour and its points (x, y > 0; others are skipped).
pub struct Series<'a> {
    /// Legend text.
    pub name: &'a str,
    /// Line and marker colour.
    pub color: [u8; 3],
    /// Points.
    pub points: Vec<(f64, f64)>,
}

const W: u32 = 640;
const H: u32 = 440;
const LEFT: i32 = 70;
const RIGHT: i32 = 20;
const TOP: i32 = 40;
const BOTTOM: i32 = 50;
const SCALE: i32 = 2;

/// Draws the series on log-log axes and returns the image.
pub fn loglog(series: &[Series], title: &str, x_label: &str, y_label: &str) -> RgbImage {
    let mut img = RgbImage::from_pixel(W, H, Px([255, 255, 255]));
    let pts = series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|(x, y)| x.is_finite() && y.is_finite() && *x > 0.0 && *y > 0.0);
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in pts {
        x0 = x0.min(x.log10());
        x1 = x1.max(x.log10());
        y0 = y0.min(y.log10());
        y1 = y1.max(y.log10());
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let (x0, x1) = (x0.floor(), x1.ceil().max(x0.floor() + 1.0));
    let (y0, y1) = (y0.floor(), y1.ceil().max(y0.floor() + 1.0));
    let (pw, ph) = (W as i32 - LEFT - RIGHT, H as i32 - TOP - BOTTOM);
    let to_px = |x: f64, y: f64| -> (i32, i32) {
        let px = LEFT as f64 + (x.log10() - x0) / (x1 - x0) * pw as f64;
        let py = TOP as f64 + (1.0 - (y.log10() - y0) / (y1 - y0)) * ph as f64;
        (px.round() as i32, py.round() as i32)
    };
    let grey = Px([220, 220, 220]);
    let black = Px([0, 0, 0]);
    // Decade grid and labels.
    for d in (x0 as i32)..=(x1 as i32) {
        let (px, _) = to_px(10f64.powi(d), 1.0);
        line(&mut img, px, TOP, px, TOP + ph, grey);
        let label = format!("1e{d}");
        text(
            &mut img,
            px - text_width(&label) / 2,
            TOP + ph + 8,
            &label,
            black,
        );
    }
    for d in (y0 as i32)..=(y1 as i32) {
        let (_, py) = to_px(1.0, 10f64.powi(d));
        line(&mut img, LEFT, py, LEFT + pw, py, grey);
        let label = format!("1e{d}");
        text(
            &mut img,
            LEFT - 8 - text_width(&label),
            py - 5,
            &label,
            black,
        );
    }
    // Frame.
    line(&mut img, LEFT, TOP, LEFT + pw, TOP, black);
    line(&mut img, LEFT, TOP + ph, LEFT + pw, TOP + ph, black);
    line(&mut img, LEFT, TOP, LEFT, TOP + ph, black);
    line(&mut img, LEFT + pw, TOP, LEFT + pw, TOP + ph, black);
    // Series.
    for s in series {
        let c = Px(s.color);
        let mut prev: Option<(i32, i32)> = None;
        for &(x, y) in &s.points {
            if !(x.is_finite() && y.is_finite() && x > 0.0 && y > 0.0) {
                continue;
            }
            let p = to_px(x, y);
            if let Some(q) = prev {
                thick_line(&mut img, q.0, q.1, p.0, p.1, c);
            }
            for dy in -3..=3 {
                for dx in -3..=3 {
                    put(&mut img, p.0 + dx, p.1 + dy, c);
                }
            }
            prev = Some(p);
        }
    }
    // Legend, titles.
    for (k, s) in series.iter().enumerate() {
        let y = TOP + 10 + 16 * k as i32;
        let x = LEFT + pw - 10 - text_width(s.name) - 16;
        for dy in 0..8 {
            for dx in 0..8 {
                put(&mut img, x + dx, y + dy, Px(s.color));
            }
        }
        text(&mut img, x + 14, y - 1, s.name, black);
    }
    text(&mut img, LEFT, 6, title, black);
    text(
        &mut img,
        LEFT + pw / 2 - text_width(x_label) / 2,
        H as i32 - 20,
        x_label,
        black,
    );
    text(&mut img, 6, 6, y_label, black);
    img
}

fn put(img: &mut RgbImage, x: i32, y: i32, c: Px<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn line(img: &mut RgbImage, x0: i32, y0: i32, x1: i32, y1: i32, c: Px<u8>) {
    let n = (x1 - x0).abs().max((y1 - y0).abs()).max(1);
    for i in 0..=n {
        let t = i as f64 / n as f64;
        let x = x0 as f64 + (x1 - x0) as f64 * t;
        let y = y0 as f64 + (y1 - y0) as f64 * t;
        put(img, x.round() as i32, y.round() as i32, c);
    }
}

fn thick_line(img: &mut RgbImage, x0: i32, y0: i32, x1: i32, y1: i32, c: Px<u8>) {
    for d in -1..=1 {
        line(img, x0 + d, y0, x1 + d, y1, c);
        line(img, x0, y0 + d, x1, y1 + d, c);
    }
}

/// Width in pixels of `s` in the built-in font.
fn text_width(s: &str) -> i32 {
    s.chars().count() as i32 * 4 * SCALE
}

fn text(img: &mut RgbImage, x: i32, y: i32, s: &str, c: Px<u8>) {
    for (k, ch) in s.chars().enumerate() {
        let g = glyph(ch);
        for (row, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits & (0b100 >> col) != 0 {
                    for sy in 0..SCALE {
                        for sx in 0..SCALE {
                            put(
                                img,
                                x + (k as i32 * 4 + col) * SCALE + sx,
                                y + row as i32 * SCALE + sy,
                                c,
                            );
                        }
                    }
                }
            }
        }
    }
}

/// 3x5 glyphs, one row of 3 bits each (left bit first). Unknown characters are blank.
fn glyph(c: char) -> [u8; 5] {
    match c.to_ascii_lowercase() {
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 3, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 2, 2, 2],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        '.' => [0, 0, 0, 0, 2],
        '-' => [0, 0, 7, 0, 0],
        '+' => [0, 2, 7, 2, 0],
        '/' => [1, 1, 2, 4, 4],
        '(' => [1, 2, 2, 2, 1],
        ')' => [4, 2, 2, 2, 4],
        ',' => [0, 0, 0, 2, 4],
        ':' => [0, 2, 0, 2, 0],
        'a' => [2, 5, 7, 5, 5],
        'b' => [6, 5, 6, 5, 6],
        'c' => [3, 4, 4, 4, 3],
        'd' => [6, 5, 5, 5, 6],
        'e' => [7, 4, 6, 4, 7],
        'f' => [7, 4, 6, 4, 4],
        'g' => [3, 4, 5, 5, 3],
        'h' => [5, 5, 7, 5, 5],
        'i' => [7, 2, 2, 2, 7],
        'j' => [1, 1, 1, 5, 2],
        'k' => [5, 5, 6, 5, 5],
        'l' => [4, 4, 4, 4, 7],
        'm' => [5, 7, 7, 5, 5],
        'n' => [6, 5, 5, 5, 5],
        'o' => [2, 5, 5, 5, 2],
        'p' => [6, 5, 6, 4, 4],
        'q' => [2, 5, 5, 6, 3],
        'r' => [6, 5, 6, 5, 5],
        's' => [3, 4, 2, 1, 6],
        't' => [7, 2, 2, 2, 2],
        'u' => [5, 5, 5, 5, 7],
        'v' => [5, 5, 5, 5, 2],
        'w' => [5, 5, 7, 7, 5],
        'x' => [5, 5, 2, 5, 5],
        'y' => [5, 5, 2, 2, 2],
        'z' => [7, 1, 2, 4, 7],
        _ => [0; 5],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plot_draws_its_series_in_their_colours() {
        let s = [
            Series {
                name: "a",
                color: [200, 0, 0],
                points: vec![(0.1, 1e-2), (1.0, 1e-3), (10.0, 2e-4)],
            },
            Series {
                name: "b",
                color: [0, 0, 200],
                points: vec![(0.5, 0.0), (2.0, 5e-3)],
            },
        ];
        let img = loglog(&s, "t", "x", "y");
        let count = |c: [u8; 3]| img.pixels().filter(|p| p.0 == c).count();
        assert!(count([200, 0, 0]) > 100);
        assert!(count([0, 0, 200]) > 40);
    }
}
