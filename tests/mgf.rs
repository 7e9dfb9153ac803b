//! MGF reader: counts, areas and power of the Soda Shoppe against an independent scan,
//! transform semantics on small files, colour conversion, error reporting, and a fuzz test.

use glam::{Vec2, Vec3};
use proptest::prelude::*;
use radcast::scene::mgf::{self, color::Color, MgfStats};
use radcast::scene::{Imported, SceneError, Similarity};
use radcast::{luminance, Rgb};
use std::path::{Path, PathBuf};
use std::time::Instant;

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
    let scene = radcast::scene::Scene::load(&path).unwrap();
    assert!(!scene.bounds().contains(scene.camera.eye));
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
    let mut stack = vec![root];
    let mut n = 0;
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "mgf") {
                let r = mgf::load_with_stats(&p, &Similarity::IDENTITY);
                let (i, stats) = r.unwrap_or_else(|e| panic!("{e}"));
                eprintln!("{}: {} objects {stats:?}", p.display(), i.objects.len());
                n += 1;
            }
        }
    }
    assert!(n >= 10);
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
        ("# comment\n\\\n\u{1}\n", 2, "not an MGF entity"),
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
