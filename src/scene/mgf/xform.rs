//! MGF transforms: `-t -rx -ry -rz -s -mx -my -mz -i N -a N`.
//!
//! Every argument acts on the geometry *after* the arguments before it (`xf -t 1 0 0 -rz 90`
//! translates, then rotates about the origin). A transform is kept as `x -> m x + t` in f64; `m`
//! is `scale * (rotation or rotation with mirror)`, which is all MGF can express.
//!
//! Arrays: an argument list is a sequence of groups. The first group holds the arguments before
//! any `-i`/`-a`; `-i N` starts a group applied `N` times; `-a N` starts a group applied
//! `0, 1, ..., N-1` times, one instance each. Groups apply in the order written, so
//! `-a 3 -t 1 0 0 -a 4 -t 0 1 0` is a 3 x 4 grid.

use glam::{DMat3, DVec3};

/// Largest `-a` / `-i` count accepted: far beyond any real scene, small enough that a typo
/// cannot make the loader spin for hours.
pub(super) const MAX_REPEAT: u64 = 1_000_000;

/// A similarity (possibly mirrored) `x -> m x + t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Xf {
    /// Linear part: uniform scale times an orthogonal matrix.
    pub m: DMat3,
    /// Translation.
    pub t: DVec3,
    /// The uniform scale factor (> 0).
    pub scale: f64,
}

impl Xf {
    pub const IDENTITY: Xf = Xf {
        m: DMat3::IDENTITY,
        t: DVec3::ZERO,
        scale: 1.0,
    };

    /// `self` followed by `then`.
    pub fn then(&self, then: &Xf) -> Xf {
        Xf {
            m: then.m * self.m,
            t: then.m * self.t + then.t,
            scale: self.scale * then.scale,
        }
    }

    /// `self` applied `n` times (square-and-multiply: `-i` counts may be large).
    pub fn pow(&self, mut n: u64) -> Xf {
        let mut result = Xf::IDENTITY;
        let mut base = *self;
        while n > 0 {
            if n & 1 == 1 {
                result = result.then(&base);
            }
            base = base.then(&base);
            n >>= 1;
        }
        result
    }

    pub fn point(&self, p: DVec3) -> DVec3 {
        self.m * p + self.t
    }

    pub fn vector(&self, v: DVec3) -> DVec3 {
        self.m * v
    }

    /// True when the transform contains an odd number of mirrors: faces must then reverse
    /// their vertex order to keep the right-hand-rule normal the mirror image of the original.
    pub fn mirrors(&self) -> bool {
        self.m.determinant() < 0.0
    }
}

/// How often a group of arguments applies.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Repeat {
    /// Once (the leading group) or `-i N`: applied `N` times to every instance.
    Times(u64),
    /// `-a N`: instance `k` gets it applied `k` times.
    Array(u64),
}

/// A parsed transform argument list.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct XfSpec {
    groups: Vec<(Repeat, Xf)>,
    /// Some `-s` was negative: applied as a point reflection through the origin times `|s|`
    /// (the parser library multiplies the matrix by `s` as it is); the caller warns.
    pub negative_scale: bool,
}

impl XfSpec {
    /// Parses transform arguments; `Err` is a message for the user.
    pub fn parse(args: &[String]) -> Result<XfSpec, String> {
        let mut groups = vec![(Repeat::Times(1), Xf::IDENTITY)];
        let mut negative_scale = false;
        let mut i = 0;
        while i < args.len() {
            let flag = args[i].as_str();
            let nums = |count: usize| -> Result<Vec<f64>, String> {
                let vals = args
                    .get(i + 1..i + 1 + count)
                    .ok_or_else(|| format!("transform option {flag} needs {count} number(s)"))?;
                vals.iter().map(|s| super::parse_number(s)).collect()
            };
            let step = match flag {
                "-t" => {
                    let v = nums(3)?;
                    i += 4;
                    Xf {
                        m: DMat3::IDENTITY,
                        t: DVec3::new(v[0], v[1], v[2]),
                        scale: 1.0,
                    }
                }
                "-rx" | "-ry" | "-rz" => {
                    let a = nums(1)?[0].to_radians();
                    i += 2;
                    let m = match flag {
                        "-rx" => DMat3::from_rotation_x(a),
                        "-ry" => DMat3::from_rotation_y(a),
                        _ => DMat3::from_rotation_z(a),
                    };
                    Xf {
                        m,
                        t: DVec3::ZERO,
                        scale: 1.0,
                    }
                }
                "-s" => {
                    let s = nums(1)?[0];
                    i += 2;
                    if s == 0.0 {
                        return Err(format!("transform scale -s {s} must not be 0"));
                    }
                    negative_scale |= s < 0.0;
                    Xf {
                        m: DMat3::from_diagonal(DVec3::splat(s)),
                        t: DVec3::ZERO,
                        scale: s.abs(),
                    }
                }
                "-mx" | "-my" | "-mz" => {
                    i += 1;
                    let d = match flag {
                        "-mx" => DVec3::new(-1.0, 1.0, 1.0),
                        "-my" => DVec3::new(1.0, -1.0, 1.0),
                        _ => DVec3::new(1.0, 1.0, -1.0),
                    };
                    Xf {
                        m: DMat3::from_diagonal(d),
                        t: DVec3::ZERO,
                        scale: 1.0,
                    }
                }
                "-i" | "-a" => {
                    let s = args
                        .get(i + 1)
                        .ok_or_else(|| format!("transform option {flag} needs a count"))?;
                    let n = super::parse_int(s)?;
                    let min = if flag == "-a" { 1 } else { 0 };
                    if n < min || n as u64 > MAX_REPEAT {
                        return Err(format!(
                            "transform option {flag} {n}: the count must be in {min}..={MAX_REPEAT}"
                        ));
                    }
                    i += 2;
                    let r = if flag == "-a" {
                        Repeat::Array(n as u64)
                    } else {
                        Repeat::Times(n as u64)
                    };
                    groups.push((r, Xf::IDENTITY));
                    continue;
                }
                other => return Err(format!("unknown transform option \"{other}\"")),
            };
            if let Some(last) = groups.last_mut() {
                last.1 = last.1.then(&step);
            }
        }
        Ok(XfSpec {
            groups,
            negative_scale,
        })
    }

    /// Number of instances (product of the `-a` counts), saturating.
    pub fn instance_count(&self) -> u64 {
        self.groups.iter().fold(1u64, |acc, (r, _)| match r {
            Repeat::Array(n) => acc.saturating_mul(*n),
            Repeat::Times(_) => acc,
        })
    }

    /// The transform of instance `index` (in `0..instance_count()`); the first `-a` varies
    /// fastest.
    pub fn instance(&self, mut index: u64) -> Xf {
        let mut total = Xf::IDENTITY;
        for (r, xf) in &self.groups {
            let times = match r {
                Repeat::Times(n) => *n,
                Repeat::Array(n) => {
                    let k = index % n;
                    index /= n;
                    k
                }
            };
            total = total.then(&xf.pow(times));
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(s: &str) -> XfSpec {
        let args: Vec<String> = s.split_whitespace().map(String::from).collect();
        XfSpec::parse(&args).unwrap()
    }

    fn close(a: DVec3, b: DVec3) -> bool {
        (a - b).length() < 1e-9
    }

    #[test]
    fn order_is_left_to_right() {
        let x = spec("-t 1 0 0 -rz 90").instance(0);
        assert!(close(x.point(DVec3::ZERO), DVec3::new(0.0, 1.0, 0.0)));
        let x = spec("-rz 90 -t 1 0 0").instance(0);
        assert!(close(x.point(DVec3::ZERO), DVec3::new(1.0, 0.0, 0.0)));
        assert!(close(x.point(DVec3::X), DVec3::new(1.0, 1.0, 0.0)));
    }

    #[test]
    fn arrays_and_repeat() {
        let s = spec("-a 3 -t 1 0 0 -a 4 -t 0 1 0 -i 1 -t 15 30 45");
        assert_eq!(s.instance_count(), 12);
        assert!(close(
            s.instance(0).point(DVec3::ZERO),
            DVec3::new(15.0, 30.0, 45.0)
        ));
        assert!(close(
            s.instance(11).point(DVec3::ZERO),
            DVec3::new(17.0, 33.0, 45.0)
        ));
        let r = spec("-i 3 -t 1 0 0").instance(0);
        assert!(close(r.point(DVec3::ZERO), DVec3::new(3.0, 0.0, 0.0)));
        let m = spec("-mx -s 2");
        assert!(m.instance(0).mirrors());
        assert_eq!(m.instance(0).scale, 2.0);
    }

    #[test]
    fn bad_options() {
        for s in [
            "-t 1 2",
            "-q",
            "-s 0",
            "-a 0",
            "-a x",
            "-rx nan",
            "-a 2000000",
        ] {
            let args: Vec<String> = s.split_whitespace().map(String::from).collect();
            assert!(XfSpec::parse(&args).is_err(), "{s}");
        }
    }
}
