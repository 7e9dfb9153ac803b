//! MGF reader: counts, areas and power of the Soda Shoppe against an independent scan,
//! transform semantics on small files, colour conversion, error reporting, and a fuzz test.

use glam::{Vec2, Vec3};
use proptest::prelude::*;
use radcast::scene::mgf::{self, color::Color, MgfStats};
use radcast::scene::{Imported, SceneError, Similarity};
use radcast::{luminance, Rgb};
use std::path::{Path, PathBuf};
use std::time::Instant;

mod support;
use support::Scratch;

fn manifest() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn soda_path() -> PathBuf {
    manifest().join("scenes/soda/soda.mgf")
}

fn fixture(name: &str) -> PathBuf {
    manifest().join("tests/fixtures/mgf").join(name)
}

fn parse(text: &str) -> Result<Imported, SceneError> {
    mgf::parse_str(text, Path::new("/virtual/test.mgf"), &Similarity::IDENTITY)
}

fn close(a: Vec3, b: Vec3, tol: f32) -> bool {
    (a - b).abs().max_element() <= tol
}

fn centre(i: &Imported, k: usize) -> Vec3 {
    i.objects[k].shape.bounds().center()
}

fn front_normal(i: &Imported, k: usize) -> Vec3 {
    i.objects[k].shape.at_uv(Vec2::splat(0.5)).normal
}

// ---------------------------------------------------------------------------------------------
// An independent, deliberately simple reading of soda.mgf: it only knows what that file uses
// (one global "xf -s", v/p, m with ed, and the five geometric entities).

struct Scan {
    counts: [usize; 5],
    area: f64,
    power: f64,
}

fn scan(text: &str) -> Scan {
    use std::collections::HashMap;
    let joined = text.replace("\\\n", " ");
    let mut verts: HashMap<String, [f64; 3]> = HashMap::new();
    let mut emittance: HashMap<String, f64> = HashMap::new();
    let (mut cur_v, mut cur_m) = (String::new(), String::new());
    let mut scale = 1.0f64;
    let mut out = Scan {
        counts: [0; 5],
        area: 0.0,
        power: 0.0,
    };
    for line in joined.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        if w.is_empty() || w[0].starts_with('#') {
            continue;
        }
        let num = |s: &str| s.parse::<f64>().unwrap();
        let dist = |a: [f64; 3], b: [f64; 3]| {
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
        };
        let mut area = 0.0;
        match w[0] {
            "xf" if w.len() == 3 && w[1] == "-s" => scale = num(w[2]),
            "v" => {
                cur_v = w[1].to_string();
                if w.len() > 2 {
                    verts.insert(cur_v.clone(), [0.0; 3]);
                }
            }
            "p" => {
                verts.insert(cur_v.clone(), [num(w[1]), num(w[2]), num(w[3])]);
            }
            "m" => {
                cur_m = w.get(1).unwrap_or(&"").to_string();
                if w.len() > 2 {
                    emittance.insert(cur_m.clone(), 0.0);
                }
            }
            "ed" => {
                emittance.insert(cur_m.clone(), num(w[1]));
            }
            "f" => {
                out.counts[0] += 1;
                let p: Vec<[f64; 3]> = w[1..].iter().map(|n| verts[*n]).collect();
                let mut n = [0.0f64; 3];
                for k in 0..p.len() {
                    let (a, b) = (p[k], p[(k + 1) % p.len()]);
                    n[0] += a[1] * b[2] - a[2] * b[1];
                    n[1] += a[2] * b[0] - a[0] * b[2];
                    n[2] += a[0] * b[1] - a[1] * b[0];
                }
                area = 0.5 * (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            }
            "sph" => {
                out.counts[1] += 1;
                area = 4.0 * std::f64::consts::PI * num(w[2]).powi(2);
            }
            "cyl" => {
                out.counts[2] += 1;
                area =
                    2.0 * std::f64::consts::PI * num(w[2]).abs() * dist(verts[w[1]], verts[w[3]]);
            }
            "cone" => {
                out.counts[3] += 1;
                let (r0, r1) = (num(w[2]).abs(), num(w[4]).abs());
                let h = dist(verts[w[1]], verts[w[3]]);
                area = std::f64::consts::PI * (r0 + r1) * (h * h + (r0 - r1).powi(2)).sqrt();
            }
            "ring" => {
                out.counts[4] += 1;
                area = std::f64::consts::PI * (num(w[3]).powi(2) - num(w[2]).powi(2));
            }
            _ => {}
        }
        let area = area * scale * scale;
        out.area += area;
        // Every emitter in soda.mgf is a sphere: it emits ed lumens per m^2, outside only.
        out.power += area * emittance.get(&cur_m).copied().unwrap_or(0.0);
    }
    out
}

#[test]
fn soda_counts_area_and_power() {
    let path = soda_path();
    let t = Instant::now();
    let (imported, stats) = mgf::load_with_stats(&path, &Similarity::IDENTITY).unwrap();
    eprintln!(
        "soda.mgf: loaded in {:.1} ms, {} objects, {} materials",
        t.elapsed().as_secs_f64() * 1e3,
        imported.objects.len(),
        imported.materials.len()
    );
    let s = scan(&std::fs::read_to_string(&path).unwrap());
    assert_eq!(s.counts, [331, 274, 575, 461, 70]);
    assert_eq!(
        [
            stats.faces,
            stats.spheres,
            stats.cylinders,
            stats.cones,
            stats.rings
        ],
        s.counts
    );
    assert_eq!(
        (
            stats.tori,
            stats.prisms,
            stats.faces_with_holes,
            stats.skipped
        ),
        (0, 0, 0, 0)
    );
    let area: f64 = imported.objects.iter().map(|o| o.shape.area() as f64).sum();
    assert!(
        (area - s.area).abs() <= 1e-4 * s.area,
        "area {area} vs scan {}",
        s.area
    );
    let power: f64 = imported
        .objects
        .iter()
        .map(|o| {
            let m = &imported.materials[o.material.0 as usize];
            let sides = if m.two_sided_emission { 2.0 } else { 1.0 };
            o.shape.area() as f64 * std::f64::consts::PI * luminance(m.emission) as f64 * sides
        })
        .sum();
    assert!(s.power > 0.0);
    assert!(
        (power - s.power).abs() <= 1e-4 * s.power,
        "power {power} vs scan {}",
        s.power
    );
    // The five lamp spheres are the only emitters.
    let emitters = imported
        .objects
        .iter()
        .filter(|o| imported.materials[o.material.0 as usize].is_emissive())
        .count();
    assert_eq!(emitters, 5);
    // The shop is an interior: the default camera stands inside it.
    let scene = radcast::scene::Scene::load(&path).unwrap();
    assert!(
        scene.bounds().contains(scene.camera.eye),
        "{:?}",
        scene.camera
    );
}

#[test]
fn load_times() {
    // Run with --release --nocapture to measure.
    {
        let path = soda_path();
        let t = Instant::now();
        let n = mgf::load_objects(&path, &Similarity::IDENTITY)
            .unwrap()
            .objects
            .len();
        eprintln!(
            "{}: {n} objects in {:.2} ms",
            path.display(),
            t.elapsed().as_secs_f64() * 1e3
        );
    }
}

/// The counts `info` prints for every MGF file of `../shared/scenes-mgf` (after array and
/// include expansion: `examp1.mgf` has 23 `f` lines, 19 of them in an `-a 2` array and 4 in an
/// `-a 15` one): [f, sph, cyl, cone, ring, torus, prism, i, unknown].
const SHARED_COUNTS: &[(&str, [usize; 9])] = &[
    ("mgflib-examp1/examp1.mgf", [98, 0, 2, 0, 0, 0, 4, 0, 0]),
    ("renderpark-etc/Materials/custommats.mgf", [0; 9]),
    ("renderpark-etc/Materials/dupont.mgf", [0; 9]),
    ("renderpark-etc/Materials/illums.mgf", [0; 9]),
    ("renderpark-etc/Materials/macbeth.mgf", [0; 9]),
    ("renderpark-etc/Materials/munsell.mgf", [0; 9]),
    ("renderpark-etc/Materials/objects.mgf", [0; 9]),
    ("renderpark-etc/Materials/realobj.mgf", [0; 9]),
    (
        "renderpark-etc/Materials/test.mgf",
        [2, 0, 0, 0, 0, 0, 0, 5, 0],
    ),
    ("renderpark-etc/corridor.mgf", [67, 1, 2, 0, 0, 1, 0, 0, 0]),
    ("renderpark-etc/cube.mgf", [66, 0, 0, 0, 0, 0, 0, 0, 0]),
    ("renderpark-etc/examp1.mgf", [98, 0, 2, 0, 0, 0, 4, 0, 0]),
    (
        "renderpark-etc/floor_gloss.mgf",
        [8, 1, 0, 0, 0, 0, 0, 0, 0],
    ),
    (
        "renderpark-etc/office2/office2.mgf",
        [422, 0, 0, 0, 0, 0, 0, 0, 0],
    ),
    (
        "renderpark-etc/office3/office.mgf",
        [319, 77, 114, 16, 13, 0, 0, 0, 0],
    ),
    ("soda/soda.mgf", [331, 274, 575, 461, 70, 0, 0, 0, 0]),
];

#[test]
fn every_shared_mgf_loads() {
    let root = manifest().join("../shared/scenes-mgf");
    if !root.is_dir() {
        eprintln!(
            "skipping: {} not found (CI keeps it beside the checkout)",
            root.display()
        );
        return;
    }
    let mut stack = vec![root.clone()];
    let mut n = 0;
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "mgf") {
                let r = mgf::load_with_stats(&p, &Similarity::IDENTITY);
                let (i, s) = r.unwrap_or_else(|e| panic!("{e}"));
                eprintln!("{}: {} objects {s:?}", p.display(), i.objects.len());
                let rel = p
                    .strip_prefix(&root)
                    .unwrap()
                    .to_string_lossy()
                    .replace('\\', "/");
                let want = SHARED_COUNTS
                    .iter()
                    .find(|(f, _)| *f == rel)
                    .unwrap_or_else(|| panic!("{rel}: add its counts to SHARED_COUNTS"))
                    .1;
                let got = [
                    s.faces,
                    s.spheres,
                    s.cylinders,
                    s.cones,
                    s.rings,
                    s.tori,
                    s.prisms,
                    s.includes,
                    s.unknown,
                ];
                assert_eq!(got, want, "{rel}");
                n += 1;
            }
        }
    }
    assert_eq!(n, SHARED_COUNTS.len());
}

// ---------------------------------------------------------------------------------------------
// Transforms.

const V: &str = "v a =\n p 1 2 3\nv o =\n p 0 0 0\n";

fn sphere_centre(xf: &str) -> Vec3 {
    let i = parse(&format!("{V}xf {xf}\nsph a 0.5\nxf\n")).unwrap();
    assert_eq!(i.objects.len(), 1);
    centre(&i, 0)
}

#[test]
fn transform_each_option() {
    let t = 1e-5;
    assert!(close(
        sphere_centre("-t 1 0 -1"),
        Vec3::new(2.0, 2.0, 2.0),
        t
    ));
    assert!(close(sphere_centre("-rx 90"), Vec3::new(1.0, -3.0, 2.0), t));
    assert!(close(sphere_centre("-ry 90"), Vec3::new(3.0, 2.0, -1.0), t));
    assert!(close(sphere_centre("-rz 90"), Vec3::new(-2.0, 1.0, 3.0), t));
    assert!(close(sphere_centre("-s 2"), Vec3::new(2.0, 4.0, 6.0), t));
    assert!(close(sphere_centre("-mx"), Vec3::new(-1.0, 2.0, 3.0), t));
    assert!(close(sphere_centre("-my"), Vec3::new(1.0, -2.0, 3.0), t));
    assert!(close(sphere_centre("-mz"), Vec3::new(1.0, 2.0, -3.0), t));
    // Left to right: translate, then rotate about the origin.
    assert!(close(
        sphere_centre("-t 1 0 0 -rz 90"),
        Vec3::new(-2.0, 2.0, 3.0),
        t
    ));
    // -i repeats.
    assert!(close(
        sphere_centre("-i 3 -t 1 0 0"),
        Vec3::new(4.0, 2.0, 3.0),
        t
    ));
    // Scale scales radii too.
    let i = parse(&format!("{V}xf -s 2\nsph a 0.5\nxf\n")).unwrap();
    assert!((i.objects[0].shape.bounds().extent().x - 2.0).abs() < 1e-5);
}

#[test]
fn nested_xf_and_outer_similarity() {
    // Inner transforms apply first; the placement transform applies last.
    let text = format!("{V}xf -t 10 0 0\nxf -rz 90\nsph a 0.5\nxf\nxf\n");
    let i = parse(&text).unwrap();
    assert!(close(centre(&i, 0), Vec3::new(8.0, 1.0, 3.0), 1e-5));
    let outer = Similarity {
        scale: 2.0,
        rotation: glam::Quat::IDENTITY,
        translation: Vec3::new(0.0, 0.0, 1.0),
    };
    let i = mgf::parse_str(&text, Path::new("/v/t.mgf"), &outer).unwrap();
    assert!(close(centre(&i, 0), Vec3::new(16.0, 2.0, 7.0), 1e-4));
}

#[test]
fn arrays() {
    let i = parse(&format!(
        "{V}xf -a 3 -t 1 0 0 -a 2 -t 0 0 1\nsph o 0.1\nxf\n"
    ))
    .unwrap();
    let mut c: Vec<[i32; 3]> = (0..i.objects.len())
        .map(|k| centre(&i, k).round().as_ivec3().to_array())
        .collect();
    c.sort();
    assert_eq!(
        c,
        [
            [0, 0, 0],
            [0, 0, 1],
            [1, 0, 0],
            [1, 0, 1],
            [2, 0, 0],
            [2, 0, 1]
        ]
    );
    // The spec's ring of six spheres.
    let i = parse("v s =\n p 1 0 0\nxf -a 6 -rz 60\nsph s .05\nxf\n").unwrap();
    assert_eq!(i.objects.len(), 6);
    assert!(close(centre(&i, 3), Vec3::new(-1.0, 0.0, 0.0), 1e-5));
}

#[test]
fn mirror_keeps_face_normals_mirrored() {
    let f = "v a =\n p 0 0 1\nv b =\n p 1 0 1\nv c =\n p 0 1 1\n";
    let i = parse(&format!("{f}f a b c\n")).unwrap();
    assert!(close(front_normal(&i, 0), Vec3::Z, 1e-5));
    let i = parse(&format!("{f}xf -mz\nf a b c\nxf\n")).unwrap();
    assert!(close(front_normal(&i, 0), -Vec3::Z, 1e-5));
    let i = parse(&format!("{f}xf -mx\nf a b c\nxf\n")).unwrap();
    assert!(close(front_normal(&i, 0), Vec3::Z, 1e-5));
}

/// A negative `xf -s` is a point reflection (times |s|): a face's front turns as the
/// reflected normal does, so the reader must reverse its vertex order (the reflection has a
/// negative determinant) or the face would keep facing +z.
#[test]
fn negative_scale_turns_face_normals_as_a_point_reflection() {
    let f = "v a =\n p 0 0 1\nv b =\n p 1 0 1\nv c =\n p 0 1 1\n";
    let i = parse(&format!("{f}xf -s -2\nf a b c\nxf\n")).unwrap();
    assert!(close(front_normal(&i, 0), -Vec3::Z, 1e-5));
    assert!((i.objects[0].shape.area() - 2.0).abs() < 1e-5);
    assert!(i
        .warnings
        .iter()
        .any(|w| w.contains("negative transform scale")));
}

#[test]
fn ring_example_from_the_spec() {
    let i = parse("xf -t 5 0 0\nv v1 =\n\tp 0 10 0\n\tn 0 0 1\nxf -rx 180\nring v1 0 2\nxf\nxf\n")
        .unwrap();
    assert!(close(centre(&i, 0), Vec3::new(5.0, -10.0, 0.0), 1e-5));
    assert!(close(front_normal(&i, 0), -Vec3::Z, 1e-5));
}

#[test]
fn include_with_transform() {
    let (i, stats) =
        mgf::load_with_stats(&fixture("include_main.mgf"), &Similarity::IDENTITY).unwrap();
    assert_eq!(stats.includes, 2);
    assert_eq!(i.objects.len(), 2);
    assert!(close(centre(&i, 0), Vec3::new(1.0, 0.0, 0.0), 1e-5));
    assert!(close(centre(&i, 1), Vec3::new(0.0, 1.0, 5.0), 1e-5));
}

#[test]
fn every_entity_fixture() {
    let (i, stats) =
        mgf::load_with_stats(&fixture("all_entities.mgf"), &Similarity::IDENTITY).unwrap();
    assert_eq!(
        (
            stats.faces,
            stats.faces_with_holes,
            stats.prisms,
            stats.spheres,
            stats.cylinders,
            stats.cones,
            stats.rings,
            stats.tori,
            stats.ies
        ),
        (1, 1, 1, 3, 1, 1, 1, 1, 1)
    );
    assert!(i
        .warnings
        .iter()
        .any(|w| w.contains("nothing.ies") && w.contains("all_entities.mgf:")));
    assert!(i.warnings.iter().any(|w| w.contains("td")));
    // fh area: unit square minus the triangle hole (area 0.125).
    let fh_area: f32 = i
        .objects
        .iter()
        .filter(|o| o.shape.is_planar())
        .map(|o| o.shape.area())
        .sum();
    assert!(fh_area > 1.8);
    let glass = i.materials.iter().find(|m| m.name == "glass").unwrap();
    assert_eq!(glass.ior, 1.5);
    let lamp = i.materials.iter().filter(|m| m.name == "lamp").count();
    assert_eq!(
        lamp, 2,
        "a planar two-sided variant of the lamp for the ring, and one for the torus"
    );
}

// ---------------------------------------------------------------------------------------------
// Colours.

fn diffuse_of(colour: &str) -> Rgb {
    let i = parse(&format!("m x =\n c\n {colour}\n rd 0.5\n{V}sph a 1\n")).unwrap();
    i.materials[0].diffuse
}

#[test]
fn colour_conversions() {
    let grey = diffuse_of("cxy 0.333333 0.333333");
    assert!(close(grey, Rgb::splat(0.5), 1e-3), "{grey}");
    let flat = diffuse_of("cspec 380 780 1 1 1 1 1 1 1 1 1");
    assert!(close(flat, Rgb::splat(0.5), 0.01), "{flat}");
    let default = diffuse_of("");
    assert!(close(default, Rgb::splat(0.5), 1e-5), "{default}");
    // Luminance is the MGF value, whatever the hue.
    let warm = diffuse_of("cct 2856");
    assert!((luminance(warm) - 0.5).abs() < 1e-4);
    assert!(warm.x > warm.y && warm.y > warm.z, "{warm}");
    let (x, y) = Color::blackbody(2856.0).unwrap().chromaticity().unwrap();
    assert!(
        (x - 0.4476).abs() < 3e-3 && (y - 0.4074).abs() < 3e-3,
        "({x}, {y})"
    );
    // The emission convention: luminance(emission) = ed / pi.
    let i = parse(&format!("m l =\n ed 100\n{V}sph a 1\n")).unwrap();
    assert!((luminance(i.materials[0].emission) - 100.0 / std::f32::consts::PI).abs() < 1e-3);
}

// ---------------------------------------------------------------------------------------------
// Errors.

#[test]
fn errors_name_file_and_line() {
    let cases: &[(&str, usize, &str)] = &[
        ("v a =\n p 1 2\n", 2, "argument"),
        ("v a =\n p 1 x 3\n", 2, "not a number"),
        ("v a =\n p 1 nan 3\n", 2, "finite"),
        ("v a =\n p 1 inf 3\n", 2, "finite"),
        ("v a =\n p 0 0 0\nsph b 1\n", 3, "undefined vertex"),
        ("m nope\n", 1, "undefined material"),
        ("c nope\n", 1, "undefined colour"),
        ("c x = nope\n", 1, "undefined colour"),
        ("v a =\nv b =\n\nf a b\n", 4, "three vertices"),
        ("xf -t 1 2\n", 1, "-t"),
        ("xf -q\n", 1, "unknown transform"),
        ("xf\n", 1, "matching"),
        ("cxy 0.9 0.9\n", 1, "impossible"),
        ("rd 1.5\n", 1, "range"),
        ("sides 3\n", 1, "sides"),
        (
            "v a =\n p 0 0 0\nv b =\n p 0 0 1\ncone a 1 b -1\n",
            5,
            "opposite",
        ),
        ("v a =\n p 0 0 0\nring a 0 1\n", 3, "normal"),
        ("v a =\n p 0 0 0\n n 0 0 1\nring a 2 1\n", 4, "radii"),
        ("v a =\n p 0 0 \\\n 0 0\n", 2, "argument"),
        ("cmix 1 nope\n", 1, "undefined colour"),
        ("i\n", 1, "file name"),
        ("xf -a 0\n", 1, "count"),
        ("m a =\n ir -1 0\n", 2, "ir"),
    ];
    for (text, line, what) in cases {
        let e = parse(text).expect_err(text);
        assert_eq!(e.file, PathBuf::from("/virtual/test.mgf"), "{text:?}");
        assert_eq!(e.line, *line, "{text:?}: {e}");
        assert!(e.message.contains(what), "{text:?}: {e}");
    }
}

#[test]
fn include_errors() {
    let e = mgf::load_objects(&fixture("missing_include.mgf"), &Similarity::IDENTITY).unwrap_err();
    assert!(
        e.file.ends_with("missing_include.mgf") && e.line == 2,
        "{e}"
    );
    assert!(e.message.contains("no_such_file.mgf"), "{e}");
    let e = mgf::load_objects(&fixture("cycle_a.mgf"), &Similarity::IDENTITY).unwrap_err();
    assert!(e.file.ends_with("cycle_b.mgf") && e.line == 4, "{e}");
    assert!(
        e.message.contains("cycle_a.mgf -> ") && e.message.contains("cycle_b.mgf -> "),
        "{e}"
    );
    let e = mgf::load_objects(&fixture("does_not_exist.mgf"), &Similarity::IDENTITY).unwrap_err();
    assert_eq!(e.line, 0);
}

#[test]
fn degenerate_primitives_are_skipped_with_a_warning() {
    let text = format!("{V}v b =\n p 1 2 3\nsph a 0\ncyl a 1 b\nf a b o\nsph o 1\n");
    let (i, stats) =
        mgf::parse_str_with_stats(&text, Path::new("/v/d.mgf"), &Similarity::IDENTITY).unwrap();
    // sph a 0 (line 7), cyl a 1 b with a == b (line 8), f a b o with a == b (line 9).
    assert_eq!(stats.skipped, 3);
    assert_eq!(i.objects.len(), 1);
    assert!(
        i.warnings.iter().any(|w| w.contains("/v/d.mgf:7")),
        "{:?}",
        i.warnings
    );
    // Unknown entities are ignored with a warning.
    let i = parse("frobnicate 1 2 3\n").unwrap();
    assert!(i.warnings[0].contains("frobnicate"));
}

// ---------------------------------------------------------------------------------------------
// Fuzzing: random entity streams never panic.

const KEYWORDS: &[&str] = &[
    "#", "o", "xf", "i", "ies", "c", "cxy", "cspec", "cct", "cmix", "m", "sides", "rd", "td", "ed",
    "rs", "ts", "ir", "v", "p", "n", "f", "fh", "sph", "cyl", "cone", "prism", "ring", "torus",
    "=", "-",
];

fn token() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => (-3.0f64..3.0).prop_map(|x| format!("{x:.2}")),
        2 => (0i32..4).prop_map(|n| n.to_string()),
        3 => prop::sample::select(vec!["a", "b", "c", "d", "x", "=", "-", "-t", "-a", "-rx", "-s", "-mx", "-i", "1e400", "nan", "\\"]).prop_map(String::from),
        1 => "[ -~]{0,4}",
    ]
}

fn entity() -> impl Strategy<Value = String> {
    (
        prop::sample::select(KEYWORDS),
        prop::collection::vec(token(), 0..6),
    )
        .prop_map(|(k, a)| format!("{k} {}", a.join(" ")))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]
    #[test]
    fn random_entity_streams_do_not_panic(
        prefix in prop::bool::ANY,
        lines in prop::collection::vec(entity(), 0..40),
    ) {
        // Half of the cases start with a few valid vertices so geometry entities get further.
        let head = if prefix { "v a =\np 0 0 0\nn 0 0 1\nv b =\np 1 0 0\nv c =\np 0 1 0\nv d =\np 1 1 1\n" } else { "" };
        let text = format!("{head}{}", lines.join("\n"));
        let _ = parse(&text);
    }
}

#[test]
fn stats_default_is_zero() {
    assert_eq!(MgfStats::default().primitives, 0);
}

/// Faces that are valid in f64 but degenerate once rounded to f32 (two vertices that become
/// one far from the origin) are triangulated, not dropped.
#[test]
fn faces_degenerate_only_in_f32_still_load() {
    // A 2 x 2 square at 1e4 with an extra vertex 3e-4 from a corner: in f32 at 1e4 (ulp
    // about 1e-3) the two round to one point.
    let text = "\
v a =\n\tp 10000 10000 10000\n\
v b =\n\tp 10002 10000 10000\n\
v c =\n\tp 10002 10002 10000\n\
v d =\n\tp 10000 10002 10000\n\
v e =\n\tp 10000 10000.0003 10000\n\
f a b c d e\n";
    let i = parse(text).unwrap();
    let area: f32 = i.objects.iter().map(|o| o.shape.area()).sum();
    assert!(!i.objects.is_empty(), "{:?}", i.warnings);
    assert!(
        (area - 4.0).abs() < 0.01,
        "area {area}, warnings {:?}",
        i.warnings
    );
}

#[test]
fn upper_case_extension_loads_everywhere() {
    let dir = std::env::temp_dir().join(format!("radcast-mgf-ext-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("FACE.MGF");
    std::fs::copy(fixture("../one-face.mgf"), &p).unwrap();
    let s = radcast::scene::Scene::load(&p).unwrap();
    assert_eq!(s.objects.len(), 1);
    std::fs::remove_dir_all(&dir).ok();
}

// ---------------------------------------------------------------------------------------------
// Tolerance: what the MGF parser library accepts loads, with a warning, unless strict.

fn strict() -> mgf::MgfOptions {
    mgf::MgfOptions { strict: true }
}

fn load_tolerated(
    name: &str,
    options: &mgf::MgfOptions,
) -> Result<(Imported, mgf::MgfReport), SceneError> {
    mgf::load_objects_with(
        &fixture(&format!("tolerated/{name}")),
        &Similarity::IDENTITY,
        options,
    )
}

/// Each tolerated case: its fixture, the line the warning (and the strict error) points at,
/// a phrase of the warning, and a check of the geometry and materials it yields.
#[allow(clippy::type_complexity)]
const TOLERATED: &[(&str, usize, &str, fn(&Imported))] = &[
    (
        "stray_line.mgf",
        5,
        "unknown entity \"/usr/people/someone/models/table.rad\"",
        |i| {
            assert_eq!(i.objects.len(), 1);
            assert_eq!(i.objects[0].name.as_deref(), Some("table"));
            assert!(close(centre(i, 0), Vec3::new(0.5, 0.5, 0.0), 1e-6));
        },
    ),
    ("lost_p.mgf", 4, "unknown entity \"1\"", |i| {
        // Not (1, 1, 0): the stray line is not taken as the point.
        assert_eq!(i.objects.len(), 1);
        let b = i.objects[0].shape.bounds();
        assert!(close(b.min, Vec3::ZERO, 1e-4) && close(b.max, Vec3::new(2.0, 2.0, 0.0), 1e-4));
        assert!((i.objects[0].shape.area() - 2.0).abs() < 1e-5);
    }),
    ("cxy_y0.mgf", 3, "neutral colour", |i| {
        // rd 0.5 of the neutral colour: grey 0.5.
        assert!(
            close(i.materials[0].diffuse, Vec3::splat(0.5), 1e-5),
            "{:?}",
            i.materials[0]
        );
    }),
    ("ir_negative.mgf", 4, "using 0", |i| {
        assert_eq!(i.materials[0].ior, 1.5);
    }),
    (
        "negative_scale.mgf",
        4,
        "reflection through the origin",
        |i| {
            assert!(close(centre(i, 0), Vec3::new(-2.0, -4.0, -6.0), 1e-5));
            assert!((i.objects[0].shape.area() - 4.0 * std::f32::consts::PI).abs() < 1e-4);
        },
    ),
    ("ies_malformed.mgf", 2, "ies: -m needs a multiplier", |i| {
        assert_eq!(i.objects.len(), 1);
    }),
    ("complementary_colour.mgf", 6, "neutral colour", |i| {
        assert!(
            close(i.materials[0].diffuse, Vec3::splat(0.5), 1e-5),
            "{:?}",
            i.materials[0]
        );
    }),
];

#[test]
fn tolerated_cases_load_with_their_warning_and_geometry() {
    for (name, line, phrase, check) in TOLERATED {
        let (i, report) = load_tolerated(name, &mgf::MgfOptions::default())
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let place = format!("tolerated/{name}:{line}: ");
        let w = i
            .warnings
            .iter()
            .find(|w| w.contains(&place))
            .unwrap_or_else(|| panic!("{name}: no warning at {place}: {:?}", i.warnings));
        assert!(w.contains(phrase), "{name}: {w}");
        assert!(report.warnings.total() >= 1);
        check(&i);
    }
}

#[test]
fn strict_makes_every_tolerated_case_an_error() {
    for (name, line, _, _) in TOLERATED {
        let e = load_tolerated(name, &strict()).expect_err(name);
        assert!(e.file.ends_with(format!("tolerated/{name}")), "{name}: {e}");
        assert_eq!(e.line, *line, "{name}: {e}");
        assert!(e.message.contains("strict"), "{name}: {e}");
    }
    // Exactly what strict mode does not change: the files that load without a tolerance.
    assert!(mgf::load_objects_with(&soda_path(), &Similarity::IDENTITY, &strict()).is_ok());
}

#[test]
fn unknown_entities_are_reported_once_and_all_counted() {
    let text = "frob 1\n0 0 0\n\\\n\u{1}\u{7f}\n/x/y.rad\nv a =\n p 0 0 0\nsph a 1\n";
    let (i, report) = mgf::parse_str_with(
        text,
        Path::new("/virtual/u.mgf"),
        &Similarity::IDENTITY,
        &mgf::MgfOptions::default(),
    )
    .unwrap();
    assert_eq!(i.objects.len(), 1);
    assert_eq!(report.stats.unknown, 4);
    assert_eq!(report.warnings.count("unknown"), 4);
    let unknown: Vec<&String> = i
        .warnings
        .iter()
        .filter(|w| w.contains("unknown"))
        .collect();
    assert_eq!(unknown.len(), 2, "{unknown:?}");
    assert!(
        unknown[0].starts_with("/virtual/u.mgf:1: unknown entity \"frob\""),
        "{}",
        unknown[0]
    );
    assert!(unknown[1].contains("3 more \"unknown\"") && unknown[1].contains("4 in all"));
    let e = mgf::parse_str_with(
        text,
        Path::new("/virtual/u.mgf"),
        &Similarity::IDENTITY,
        &strict(),
    )
    .unwrap_err();
    assert_eq!(
        (e.line, e.message.contains("\"frob\" is not an MGF entity")),
        (1, true),
        "{e}"
    );
    // A non-printable keyword is shown escaped.
    let e = mgf::parse_str_with(
        "\u{1}\n",
        Path::new("/v.mgf"),
        &Similarity::IDENTITY,
        &strict(),
    )
    .unwrap_err();
    assert!(e.message.contains("\\u{1}"), "{e}");
}

#[test]
fn warnings_are_grouped_by_kind_with_counts() {
    // Nine degenerate spheres: five shown with file and line, one line for the other four.
    let mut text = String::from("v a =\n p 0 0 0\n");
    for _ in 0..9 {
        text.push_str("sph a 0\n");
    }
    let (i, report) = mgf::parse_str_with(
        &text,
        Path::new("/v/g.mgf"),
        &Similarity::IDENTITY,
        &mgf::MgfOptions::default(),
    )
    .unwrap();
    assert_eq!(report.warnings.count("degenerate"), 9);
    assert_eq!(report.warnings.counts(), "degenerate 9");
    assert_eq!(i.warnings.len(), 6, "{:?}", i.warnings);
    assert!(
        i.warnings[0].starts_with("/v/g.mgf:3: "),
        "{}",
        i.warnings[0]
    );
    assert!(
        i.warnings[5].contains("4 more \"degenerate\""),
        "{}",
        i.warnings[5]
    );
}

#[test]
fn toml_import_strict_option() {
    let dir = Scratch::new("toml-import-strict");
    std::fs::copy(
        fixture("tolerated/stray_line.mgf"),
        dir.join("stray_line.mgf"),
    )
    .unwrap();
    let scene = |strict: &str| {
        format!(
            "[camera]\neye = [0.0, 0.0, -5.0]\ntarget = [0.0, 0.0, 0.0]\nup = [0.0, 1.0, 0.0]\n\
             vfov = 40.0\nwidth = 8\nheight = 8\n\n[[import]]\nfile = \"stray_line.mgf\"\n{strict}"
        )
    };
    let path = dir.join("s.toml");
    std::fs::write(&path, scene("")).unwrap();
    let s = radcast::scene::Scene::load(&path).unwrap();
    assert_eq!(s.objects.len(), 1);
    assert!(s
        .warnings
        .iter()
        .any(|w| w.contains("stray_line.mgf:5: unknown entity")));
    // The command line's strictness reaches the imports.
    let e = radcast::scene::Scene::load_with(&path, &strict()).unwrap_err();
    assert!(e.file.ends_with("stray_line.mgf") && e.line == 5, "{e}");
    std::fs::write(&path, scene("strict = true\n")).unwrap();
    let e = radcast::scene::Scene::load(&path).unwrap_err();
    assert!(e.file.ends_with("stray_line.mgf") && e.line == 5, "{e}");
    std::fs::write(&path, scene("strict = 1\n")).unwrap();
    let e = radcast::scene::Scene::load(&path).unwrap_err();
    assert!(e.file.ends_with("s.toml") && e.line == 11, "{e}");
}

// ---------------------------------------------------------------------------------------------
// Default cameras.

#[test]
fn interior_gets_a_camera_inside_at_eye_height() {
    let s = radcast::scene::Scene::load(&fixture("interior_room.mgf")).unwrap();
    let c = &s.camera;
    assert!(close(c.eye, Vec3::new(3.0, 2.0, 1.6), 1e-5), "{c:?}");
    assert_eq!(c.up, Vec3::Z);
    let d = (c.target - c.eye).normalize();
    assert!(close(d, Vec3::X, 1e-6), "{c:?}");
    assert!(s.bounds().contains(c.eye));

    let s = radcast::scene::Scene::load(&fixture("exterior_lamp.mgf")).unwrap();
    assert!(!s.bounds().contains(s.camera.eye), "{:?}", s.camera);
}

#[test]
fn camera_block_reads_back_as_the_same_camera() {
    for f in ["interior_room.mgf", "exterior_lamp.mgf"] {
        let s = radcast::scene::Scene::load(&fixture(f)).unwrap();
        let block = radcast::scene::toml::camera_block(&s.camera);
        let text = format!(
            "{block}\n[materials.w]\ndiffuse = [0.5, 0.5, 0.5]\n\n[[objects]]\nshape = \"sphere\"\n\
             center = [0.0, 0.0, 0.0]\nradius = 1.0\nmaterial = \"w\"\n"
        );
        let t = radcast::scene::toml::parse(&text, Path::new("/v/c.toml"))
            .unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(t.camera, s.camera, "{block}");
    }
}

// ---------------------------------------------------------------------------------------------
// Mutation fuzzing of every shipped MGF file: no panic, and every error names a file and a
// line. Seeded, and bounded in time: each file gets a share of a fixed budget.

/// xorshift64*: a seeded generator, enough to pick mutations.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One mutation of `text`: truncation, deleted lines, flipped bytes or duplicated lines.
fn mutate(text: &[u8], rng: &mut Rng) -> Vec<u8> {
    let lines: Vec<&[u8]> = text.split_inclusive(|&b| b == b'\n').collect();
    match rng.below(4) {
        0 => text[..rng.below(text.len() + 1)].to_vec(),
        1 => {
            let mut out = Vec::with_capacity(text.len());
            let k = 1 + rng.below(3);
            let drop: Vec<usize> = (0..k).map(|_| rng.below(lines.len())).collect();
            for (i, l) in lines.iter().enumerate() {
                if !drop.contains(&i) {
                    out.extend_from_slice(l);
                }
            }
            out
        }
        2 => {
            let mut out = text.to_vec();
            for _ in 0..1 + rng.below(8) {
                if out.is_empty() {
                    break;
                }
                let i = rng.below(out.len());
                out[i] ^= 1 << rng.below(8);
            }
            out
        }
        _ => {
            let mut out = Vec::with_capacity(text.len() + 256);
            let k = rng.below(lines.len());
            for (i, l) in lines.iter().enumerate() {
                out.extend_from_slice(l);
                if i == k {
                    for _ in 0..1 + rng.below(3) {
                        out.extend_from_slice(l);
                    }
                }
            }
            out
        }
    }
}

fn shipped_mgf_files() -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut stack = vec![
        manifest().join("scenes"),
        manifest().join("tests/fixtures"),
        manifest().join("../shared/scenes-mgf"),
    ];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("mgf")) {
                files.push(p);
            }
        }
    }
    files.sort();
    files
}

#[test]
fn mutated_shipped_files_never_panic_and_errors_have_file_and_line() {
    let files = shipped_mgf_files();
    assert!(files.len() >= 10, "{files:?}");
    // A few seconds in all in the dev profile, shared evenly; at least 3 mutations a file.
    let budget = std::time::Duration::from_secs_f64(4.0 / files.len() as f64);
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let (mut runs, mut errors) = (0usize, 0usize);
    for f in &files {
        let text = std::fs::read(f).unwrap();
        let t = Instant::now();
        let mut n = 0;
        while n < 3 || t.elapsed() < budget {
            let m = mutate(&text, &mut rng);
            let m = String::from_utf8_lossy(&m);
            for options in [mgf::MgfOptions::default(), strict()] {
                let r = std::panic::catch_unwind(|| {
                    mgf::parse_str_with(&m, f, &Similarity::IDENTITY, &options)
                });
                let r =
                    r.unwrap_or_else(|_| panic!("panic on a mutation of {}:\n{m}", f.display()));
                if let Err(e) = r {
                    errors += 1;
                    assert!(!e.file.as_os_str().is_empty(), "{e}");
                    assert!(e.line > 0, "an error without a line: {e}");
                }
            }
            n += 1;
        }
        runs += n;
    }
    eprintln!("{runs} mutations of {} files, {errors} errors", files.len());
}
