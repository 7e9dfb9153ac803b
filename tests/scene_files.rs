//! The TOML scene loader: the format example, every bad-input case (exact line and message),
//! and the bundled scenes under `scenes/`.

use radcast::geometry::Shape;
use radcast::scene::{toml, Scene, SceneError};
use std::path::{Path, PathBuf};

fn manifest(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// A valid camera (lines 1-7) and material `white` (lines 8-9) to put objects after.
const HEAD: &str = "\
[camera]
eye = [0, 0, 5]
target = [0, 0, 0]
up = [0, 1, 0]
vfov = 45
width = 4
height = 3
[materials.white]
diffuse = [0.5, 0.5, 0.5]
";

const SPHERE: &str = "\
[[objects]]
shape = \"sphere\"
center = [0, 0, 0]
radius = 1
material = \"white\"
";

fn parse(text: &str) -> Result<Scene, SceneError> {
    toml::parse(text, Path::new("bad.toml"))
}

/// The 1-based line of the first occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str) -> usize {
    let at = text
        .find(needle)
        .unwrap_or_else(|| panic!("{needle:?} not in the text"));
    text[..at].matches('\n').count() + 1
}

/// Parses `text`, expects an error at the line of `at` whose message contains `phrase`.
#[track_caller]
fn expect_err(text: &str, at: &str, phrase: &str) -> SceneError {
    let e = match parse(text) {
        Ok(_) => panic!("loaded, expected an error containing {phrase:?}:\n{text}"),
        Err(e) => e,
    };
    assert_eq!(e.file, Path::new("bad.toml"));
    assert_eq!(e.line, line_of(text, at), "wrong line for {e}\n{text}");
    assert!(
        e.message.contains(phrase),
        "message {:?} lacks {phrase:?}",
        e.message
    );
    e
}

/// HEAD with `line` replaced by `with` (the replacement must exist).
fn head_with(line: &str, with: &str) -> String {
    assert!(HEAD.contains(line));
    HEAD.replacen(line, with, 1)
}

// ---------------------------------------------------------------- good files

#[test]
fn format_example_loads_with_all_shapes_materials_and_camera() {
    let s = toml::load(&manifest("tests/fixtures/format-example.toml")).unwrap();
    let c = &s.camera;
    assert_eq!(c.eye, glam::Vec3::new(278.0, 273.0, -800.0));
    assert_eq!(c.target, glam::Vec3::new(278.0, 273.0, 0.0));
    assert_eq!(c.up, glam::Vec3::Y);
    assert_eq!((c.vfov, c.width, c.height), (39.3, 512, 512));

    let names: Vec<&str> = s.materials.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["white", "lamp", "mirror", "glossy", "glass"]);
    let m = |n: &str| s.materials.iter().find(|m| m.name == n).unwrap();
    assert_eq!(m("white").diffuse, glam::Vec3::splat(0.73));
    assert_eq!(m("white").ior, toml::DEFAULT_IOR);
    assert_eq!(m("lamp").emission, glam::Vec3::new(17.0, 12.0, 4.0));
    assert!(!m("lamp").two_sided_emission);
    assert_eq!(m("mirror").specular, glam::Vec3::splat(0.95));
    assert_eq!(m("mirror").roughness, 0.0);
    assert_eq!(m("glossy").roughness, 0.08);
    assert_eq!(m("glass").transmission, glam::Vec3::ONE);
    assert_eq!(m("glass").ior, 1.5);
    assert_eq!(m("glass").diffuse, glam::Vec3::ZERO);

    let kinds: Vec<&str> = s.objects.iter().map(|o| o.shape.kind()).collect();
    assert_eq!(
        kinds,
        ["quad", "polygon", "sphere", "cylinder", "cone", "disc"]
    );
    assert_eq!(s.objects[0].name.as_deref(), Some("floor"));
    assert!(s.objects[1..].iter().all(|o| o.name.is_none()));
    let mat_of = |i: usize| s.materials[s.objects[i].material.0 as usize].name.as_str();
    assert_eq!(mat_of(0), "white");
    assert_eq!(mat_of(2), "glass");
    assert!((s.objects[0].shape.area() - 556.0 * 559.2).abs() < 1.0);
    assert!((s.objects[2].shape.area() - 4.0 * std::f32::consts::PI).abs() < 1e-3);
    assert!(s.warnings.is_empty());
    assert_eq!(
        s.emitters().len(),
        0,
        "the lamp material is defined but unused"
    );
}

#[test]
fn integers_are_accepted_for_floats() {
    let s = parse(&format!("{HEAD}{SPHERE}")).unwrap();
    assert_eq!(s.camera.eye, glam::Vec3::new(0.0, 0.0, 5.0));
    assert_eq!(s.camera.vfov, 45.0);
    let Shape::Sphere(_) = &s.objects[0].shape else {
        panic!("not a sphere")
    };
    assert!((s.objects[0].shape.area() - 4.0 * std::f32::consts::PI).abs() < 1e-4);
}

#[test]
fn polygon_with_six_vertices_is_split_into_pieces() {
    // A regular hexagon of side 1 in the z = 0 plane, counter-clockwise seen from +z.
    let text = format!(
        "{HEAD}[[objects]]\nshape = \"polygon\"\nname = \"hex\"\nmaterial = \"white\"\n\
         vertices = [[1, 0, 0], [0.5, 0.8660254, 0], [-0.5, 0.8660254, 0], [-1, 0, 0], \
         [-0.5, -0.8660254, 0], [0.5, -0.8660254, 0]]\n"
    );
    let s = parse(&text).unwrap();
    assert!(
        s.objects.len() >= 2,
        "split into {} pieces",
        s.objects.len()
    );
    assert!(s.objects.iter().all(|o| o.shape.kind() == "polygon"));
    assert!(s.objects.iter().all(|o| o.name.as_deref() == Some("hex")));
    assert!(s.objects.iter().all(|o| o.material.0 == 0));
    let area: f32 = s.objects.iter().map(|o| o.shape.area()).sum();
    assert!((area - 1.5 * 3f32.sqrt()).abs() < 1e-4, "area {area}");
    for o in &s.objects {
        let p = o.shape.at_uv(glam::Vec2::splat(0.5));
        assert!(p.normal.z > 0.99, "front normal kept: {}", p.normal);
    }
}

#[test]
fn material_keys_and_defaults() {
    let text = "[camera]\neye = [0, 0, 5]\ntarget = [0, 0, 0]\nup = [0, 1, 0]\nvfov = 45\n\
                width = 4\nheight = 3\n[materials.hot]\ndiffuse = [0.5, 0.5, 0.5]\n\
                emission = [1, 1, 1]\nemission_two_sided = true\n\
                [materials.plain]\n\
                [[objects]]\nshape = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"hot\"\n";
    let s = parse(text).unwrap();
    assert!(s.materials[0].two_sided_emission);
    assert_eq!(s.materials[0].emission, glam::Vec3::ONE);
    let plain = &s.materials[1];
    assert_eq!(
        plain.diffuse + plain.specular + plain.transmission + plain.emission,
        glam::Vec3::ZERO
    );
    assert_eq!(
        (plain.roughness, plain.ior, plain.two_sided_emission),
        (0.0, 1.5, false)
    );
}

#[test]
fn inline_tables_and_dotted_keys_are_plain_toml() {
    let text = "camera = { eye = [0, 0, 5], target = [0, 0, 0], up = [0, 1, 0], vfov = 45, \
                width = 4, height = 3 }\nmaterials.white.diffuse = [0.5, 0.5, 0.5]\n\
                objects = [{ shape = \"disc\", center = [0, 0, 0], normal = [0, 0, 1], \
                radius = 2, inner_radius = 1, material = \"white\" }]\n";
    let s = parse(text).unwrap();
    assert_eq!(s.objects.len(), 1);
    assert!((s.objects[0].shape.area() - 3.0 * std::f32::consts::PI).abs() < 1e-4);
}

// ---------------------------------------------------------------- bad files

#[test]
fn syntax_error() {
    let text = head_with("vfov = 45", "vfov = = 45");
    let e = expect_err(
        &format!("{text}{SPHERE}"),
        "vfov = = 45",
        "TOML syntax error",
    );
    assert!(
        e.to_string().starts_with("bad.toml:5: TOML syntax error"),
        "{e}"
    );
}

#[test]
fn unknown_top_level_key() {
    let text = format!("lights = 3\n{HEAD}{SPHERE}");
    expect_err(&text, "lights", "unknown key \"lights\" in the scene file: expected one of camera, materials, objects, import");
}

#[test]
fn unknown_shape() {
    let text = format!("{HEAD}[[objects]]\nshape = \"box\"\nmaterial = \"white\"\n");
    expect_err(
        &text,
        "shape = \"box\"",
        "unknown shape \"box\": expected one of quad, polygon, sphere, cylinder, cone, disc",
    );
}

#[test]
fn unknown_key_in_object() {
    let text = format!("{HEAD}{SPHERE}radus = 2\n");
    expect_err(&text, "radus", "unknown key \"radus\" in sphere ([[objects]] #1): expected one of shape, material, name, center, radius");
}

#[test]
fn unknown_key_in_material() {
    let text = format!("{HEAD}difuse = [0.1, 0.1, 0.1]\n{SPHERE}");
    expect_err(
        &text,
        "difuse",
        "unknown key \"difuse\" in [materials.white]: expected one of diffuse,",
    );
}

#[test]
fn unknown_key_in_camera() {
    let text = format!("{}{SPHERE}", head_with("vfov = 45", "fov = 45\nvfov = 45"));
    expect_err(&text, "fov = 45", "unknown key \"fov\" in [camera]");
}

#[test]
fn missing_material() {
    let text = format!("{HEAD}{}", SPHERE.replace("\"white\"", "\"steel\""));
    expect_err(
        &text,
        "material = \"steel\"",
        "unknown material \"steel\" (defined materials: white)",
    );
}

#[test]
fn object_without_material_key() {
    let text = format!("{HEAD}{}", SPHERE.replace("material = \"white\"\n", ""));
    expect_err(
        &text,
        "[[objects]]",
        "is missing the required key \"material\"",
    );
}

#[test]
fn missing_required_key() {
    let text = format!("{HEAD}{}", SPHERE.replace("radius = 1\n", ""));
    expect_err(
        &text,
        "[[objects]]",
        "sphere ([[objects]] #1) is missing the required key \"radius\"",
    );
    let text = format!("{}{SPHERE}", head_with("vfov = 45\n", ""));
    expect_err(
        &text,
        "[camera]",
        "[camera] is missing the required key \"vfov\"",
    );
    let text = format!("{HEAD}[[objects]]\nmaterial = \"white\"\n");
    expect_err(&text, "[[objects]]", "missing the required key \"shape\"");
}

#[test]
fn wrong_type() {
    let text = format!("{HEAD}{}", SPHERE.replace("radius = 1", "radius = \"1\""));
    expect_err(
        &text,
        "radius",
        "radius in sphere ([[objects]] #1) must be a number, found a string",
    );
    let text = format!("{}{SPHERE}", head_with("eye = [0, 0, 5]", "eye = [0, 5]"));
    expect_err(
        &text,
        "eye",
        "eye in [camera] must be an array of 3 numbers [x, y, z], found 2 elements",
    );
    let text = format!("{}{SPHERE}", head_with("width = 4", "width = 4.5"));
    expect_err(&text, "width", "must be a positive integer, found a float");
    let text = format!(
        "{}{SPHERE}",
        head_with("diffuse = [0.5, 0.5, 0.5]", "diffuse = 0.5")
    );
    expect_err(&text, "diffuse", "must be an array of 3 numbers");
    let text = format!(
        "{HEAD}{}",
        SPHERE.replace("material = \"white\"", "material = 3")
    );
    expect_err(&text, "material = 3", "must be a string, found an integer");
    let text = format!("{HEAD}[objects]\nshape = \"sphere\"\n");
    expect_err(
        &text,
        "[objects]",
        "must be an array of tables ([[objects]]), found a table",
    );
}

#[test]
fn negative_or_zero_radius() {
    let text = format!("{HEAD}{}", SPHERE.replace("radius = 1", "radius = -1"));
    expect_err(&text, "radius", "must be > 0 (got -1)");
    let text = format!("{HEAD}{}", SPHERE.replace("radius = 1", "radius = 0.0"));
    expect_err(&text, "radius", "must be > 0 (got 0)");
    let text = format!(
        "{HEAD}[[objects]]\nshape = \"cylinder\"\nbase = [0, 0, 0]\ntop = [0, 1, 0]\n\
         radius = -0.5\nmaterial = \"white\"\n"
    );
    expect_err(&text, "radius", "must be > 0 (got -0.5)");
    let text = format!(
        "{HEAD}[[objects]]\nshape = \"cone\"\nbase = [0, 0, 0]\nbase_radius = 0\n\
         top = [0, 1, 0]\ntop_radius = 0\nmaterial = \"white\"\n"
    );
    expect_err(&text, "top_radius", "at most one radius may be 0");
    let text = format!(
        "{HEAD}[[objects]]\nshape = \"disc\"\ncenter = [0, 0, 0]\nnormal = [0, 1, 0]\n\
         radius = 1\ninner_radius = 1\nmaterial = \"white\"\n"
    );
    expect_err(&text, "inner_radius", "must be in [0, radius = 1) (got 1)");
}

/// `[[objects]]` #1 of `shape` with the lines `keys`, after HEAD.
fn object(shape: &str, keys: &str) -> String {
    format!("{HEAD}[[objects]]\nshape = \"{shape}\"\nmaterial = \"white\"\n{keys}")
}

#[test]
fn huge_and_tiny_but_valid_shapes_load() {
    // Edges whose f32 length overflows (|u|^2 = 1e40): the constructor works in f64.
    let s = parse(&object(
        "quad",
        "origin = [0, 0, 0]\nu = [1e20, 0, 0]\nv = [0, 1, 0]\n",
    ))
    .unwrap();
    assert!((s.objects[0].shape.area() / 1e20 - 1.0).abs() < 1e-6);
    let s = parse(&object(
        "quad",
        "origin = [0, 0, 0]\nu = [1e20, 1e20, 0]\nv = [0, 0, 1]\n",
    ))
    .unwrap();
    assert!((s.objects[0].shape.area() / (2f32.sqrt() * 1e20) - 1.0).abs() < 1e-6);
    // Disc normals too long or too short to normalise in f32.
    for (normal, expect) in [
        (
            "[1e20, 1e20, 0]",
            glam::Vec3::new(1.0, 1.0, 0.0).normalize(),
        ),
        ("[1e-23, 0, 0]", glam::Vec3::X),
    ] {
        let text = object(
            "disc",
            &format!("center = [0, 0, 0]\nnormal = {normal}\nradius = 1\n"),
        );
        let s = parse(&text).unwrap_or_else(|e| panic!("{e}"));
        let n = s.objects[0].shape.at_uv(glam::Vec2::splat(0.5)).normal;
        assert!((n - expect).length() < 1e-6, "{normal}: {n}");
    }
    // A cylinder whose axis is too long for f32 lengths.
    let text = object(
        "cylinder",
        "base = [0, 0, 0]\ntop = [1e20, 1e20, 0]\nradius = 1e16\n",
    );
    parse(&text).unwrap_or_else(|e| panic!("{e}"));
}

/// Each constructor error is reported at the key it is about, or at the object's header.
#[test]
fn geometry_errors_point_at_their_key() {
    let cases: [(&str, &str, &str, &str); 14] = [
        // (shape, keys, where, phrase)
        (
            "sphere",
            "center = [1e6, 0, 0]\nradius = 1e-6\n",
            "radius",
            "radius in sphere ([[objects]] #1) is too small to resolve in f32",
        ),
        (
            "cylinder",
            "base = [1, 2, 3]\ntop = [1, 2, 3]\nradius = 1\n",
            "top",
            "top in cylinder ([[objects]] #1) must differ from base",
        ),
        (
            "cylinder",
            "base = [0, 0, 0]\ntop = [0, 1, 0]\nradius = 0\n",
            "radius",
            "must be > 0 (got 0)",
        ),
        (
            "cone",
            "base = [0, 0, 0]\nbase_radius = -1\ntop = [0, 1, 0]\ntop_radius = 1\n",
            "base_radius",
            "base_radius in cone ([[objects]] #1) must be >= 0 (got -1)",
        ),
        (
            "cone",
            "base = [0, 0, 0]\nbase_radius = 1\ntop = [0, 1, 0]\ntop_radius = -2\n",
            "top_radius",
            "top_radius in cone ([[objects]] #1) must be >= 0 (got -2)",
        ),
        (
            "cone",
            "base = [0, 0, 0]\nbase_radius = 1\ntop = [0, 0, 0]\ntop_radius = 0\n",
            "top =",
            "must differ from base",
        ),
        (
            "cone",
            "base = [0, 0, 0]\nbase_radius = 1\ntop = [0, 1e-7, 0]\ntop_radius = 1\n",
            "[[objects]]",
            "cone ([[objects]] #1): degenerate cone (flat: use a disc)",
        ),
        (
            "disc",
            "center = [0, 0, 0]\nnormal = [0, 0, 0]\nradius = 1\n",
            "normal",
            "normal in disc ([[objects]] #1) must have length > 0 (got 0)",
        ),
        (
            "disc",
            "center = [0, 0, 0]\nnormal = [0, 0, 1]\nradius = -1\n",
            "radius",
            "radius in disc ([[objects]] #1) must be > 0 (got -1)",
        ),
        (
            "disc",
            "center = [0, 0, 0]\nnormal = [0, 0, 1]\nradius = 1\ninner_radius = -0.5\n",
            "inner_radius",
            "inner_radius in disc ([[objects]] #1) must be in [0, radius = 1) (got -0.5)",
        ),
        (
            "disc",
            "center = [0, 0, 0]\nnormal = [0, 0, 1]\nradius = 1\ninner_radius = 0.9999999\n",
            "inner_radius",
            "is too close to radius",
        ),
        (
            "disc",
            "center = [1e6, 0, 0]\nnormal = [0, 0, 1]\nradius = 1e-6\n",
            "radius",
            "is too small to resolve in f32",
        ),
        (
            "quad",
            "origin = [0, 0, 0]\nu = [0, 0, 0]\nv = [0, 1, 0]\n",
            "[[objects]]",
            "quad ([[objects]] #1) has zero area",
        ),
        (
            "quad",
            "origin = [0, 0, 0]\nu = [1e20, 0, 0]\nv = [0, 1e20, 0]\n",
            "[[objects]]",
            "too large for 32-bit floats",
        ),
    ];
    for (shape, keys, at, phrase) in cases {
        expect_err(&object(shape, keys), at, phrase);
    }
}

#[test]
fn polygon_errors_name_the_vertex_and_its_line() {
    let text = object(
        "polygon",
        "vertices = [\n  [0, 0, 0],\n  [1, 0, 0],\n  [1, 1, 0],\n  [0.5, 0.1, 0],\n  [0, 1, 0],\n]\n",
    );
    let line = line_of(&text, "[0.5, 0.1, 0]");
    expect_err(
        &text,
        "vertices",
        &format!("not convex: its outline turns the other way at vertex 4 (line {line})"),
    );
    let text = object(
        "polygon",
        "vertices = [[0, 0, 0], [1, 0, 0], [1, 1, 0.5], [0, 1, 0]]\n",
    );
    expect_err(&text, "vertices", "not planar: vertex");
    let text = object(
        "polygon",
        "vertices = [[0, 0, 0], [1, 0, 0], [1, 0, 0], [0, 1, 0]]\n",
    );
    expect_err(&text, "vertices", "zero area");
}

#[test]
fn pieces_of_a_named_polygon_share_its_name_without_clashing() {
    let hexagon = "vertices = [[1, 0, 0], [0.5, 0.8660254, 0], [-0.5, 0.8660254, 0], \
                   [-1, 0, 0], [-0.5, -0.8660254, 0], [0.5, -0.8660254, 0]]\n";
    let text = format!(
        "{}name = \"hex\"\n{SPHERE}name = \"ball\"\n",
        object("polygon", hexagon)
    );
    let s = parse(&text).unwrap_or_else(|e| panic!("{e}"));
    let hex = s
        .objects
        .iter()
        .filter(|o| o.name.as_deref() == Some("hex"))
        .count();
    assert!(hex >= 2, "{hex} pieces named hex");
    assert_eq!(s.objects.len(), hex + 1);
    // The name is still unique per [[objects]] entry.
    let text = format!(
        "{}name = \"hex\"\n{SPHERE}name = \"hex\"\n",
        object("polygon", hexagon)
    );
    let first = line_of(&text, "name = \"hex\"");
    let e = parse(&text).unwrap_err();
    assert_eq!(e.line, text.lines().count(), "{e}");
    assert!(
        e.message
            .contains(&format!("already the name of the object at line {first}")),
        "{e}"
    );
}

#[test]
fn image_too_large() {
    let text = format!("{}{SPHERE}", head_with("width = 4", "width = 100000"));
    expect_err(
        &text,
        "width",
        "width in [camera] is too large: image size 100000x3 exceeds the limit",
    );
    let text = format!("{}{SPHERE}", head_with("height = 3", "height = 100000"));
    expect_err(&text, "height", "image size 4x100000 exceeds the limit");
    let text = format!(
        "{}{SPHERE}",
        head_with("width = 4", "width = 16384").replace("height = 3", "height = 16384")
    );
    assert!(parse(&text).is_ok());
}

#[test]
fn nan_and_inf() {
    let text = format!("{HEAD}{}", SPHERE.replace("radius = 1", "radius = nan"));
    expect_err(&text, "radius", "must be a finite number (got NaN)");
    let text = format!(
        "{HEAD}{}",
        SPHERE.replace("center = [0, 0, 0]", "center = [0, -inf, 0]")
    );
    expect_err(&text, "center", "must be a finite number (got -inf)");
    let text = format!(
        "{}{SPHERE}",
        head_with("diffuse = [0.5, 0.5, 0.5]", "diffuse = [0.5, inf, 0.5]")
    );
    expect_err(&text, "diffuse", "finite");
    let text = format!("{HEAD}{}", SPHERE.replace("radius = 1", "radius = 1e300"));
    expect_err(&text, "radius", "out of range");
}

#[test]
fn zero_area_quad() {
    let text = format!(
        "{HEAD}[[objects]]\nshape = \"quad\"\norigin = [0, 0, 0]\nu = [1, 0, 0]\n\
         v = [2, 0, 0]\nmaterial = \"white\"\n"
    );
    expect_err(
        &text,
        "[[objects]]",
        "quad ([[objects]] #1) has zero area: u and v must be non-zero and not parallel",
    );
}

#[test]
fn zero_area_polygon() {
    let text = format!(
        "{HEAD}[[objects]]\nshape = \"polygon\"\nmaterial = \"white\"\n\
         vertices = [[0, 0, 0], [1, 1, 1], [2, 2, 2]]\n"
    );
    expect_err(&text, "vertices", "zero area");
    let text = format!(
        "{HEAD}[[objects]]\nshape = \"polygon\"\nmaterial = \"white\"\n\
         vertices = [[0, 0, 0], [1, 1, 1]]\n"
    );
    expect_err(&text, "vertices", "must have at least 3 vertices (got 2)");
}

#[test]
fn non_planar_polygon() {
    // The measured Cornell red wall: one vertex ~3 units off the plane of the others.
    let text = format!(
        "{HEAD}[[objects]]\nshape = \"polygon\"\nmaterial = \"white\"\n\
         vertices = [[552.8, 0, 0], [549.6, 0, 559.2], [556, 548.8, 559.2], [556, 548.8, 0]]\n"
    );
    expect_err(&text, "vertices", "not planar");
}

#[test]
fn non_convex_polygon() {
    let text = format!(
        "{HEAD}[[objects]]\nshape = \"polygon\"\nmaterial = \"white\"\n\
         vertices = [[0, 0, 0], [2, 0, 0], [0.5, 0.5, 0], [0, 2, 0]]\n"
    );
    expect_err(&text, "vertices", "not convex");
    // Multi-line vertex lists: the error is at the key.
    let text = format!(
        "{HEAD}[[objects]]\nshape = \"polygon\"\nmaterial = \"white\"\n\
         vertices = [\n  [0, 0, 0],\n  [1, 0, 0],\n  [1, 1, 0],\n  [0.5, 0.1, 0],\n  [0, 1, 0],\n]\n"
    );
    expect_err(&text, "vertices", "not convex");
}

#[test]
fn reflectance_sum_above_one() {
    let text = format!(
        "{}{SPHERE}",
        head_with(
            "diffuse = [0.5, 0.5, 0.5]",
            "diffuse = [0.5, 0.5, 0.5]\nspecular = [0.2, 0.6, 0.2]"
        )
    );
    expect_err(
        &text,
        "[materials.white]",
        "[materials.white]: diffuse + specular + transmission = 1.1 in the green channel exceeds 1",
    );
    let text = format!(
        "{}{SPHERE}",
        head_with("diffuse = [0.5, 0.5, 0.5]", "diffuse = [0.5, 1.5, 0.5]")
    );
    expect_err(
        &text,
        "diffuse",
        "[materials.white]: diffuse = 1.5 in the green channel is outside [0, 1]",
    );
    let text = format!(
        "{}{SPHERE}",
        head_with("diffuse = [0.5, 0.5, 0.5]", "emission = [1, -1, 1]")
    );
    expect_err(
        &text,
        "emission",
        "[materials.white]: emission = -1 in the green channel is negative",
    );
}

#[test]
fn sums_of_one_written_as_decimals_are_accepted() {
    let text = format!(
        "{}{SPHERE}",
        head_with(
            "diffuse = [0.5, 0.5, 0.5]",
            "diffuse = [0.3, 0.1, 0.7]\nspecular = [0.7, 0.9, 0.3]"
        )
    );
    assert!(parse(&text).is_ok());
}

#[test]
fn roughness_outside_unit_interval() {
    for r in ["1.5", "-0.1"] {
        let text = format!(
            "{}{SPHERE}",
            head_with(
                "diffuse = [0.5, 0.5, 0.5]",
                &format!("specular = [0.5, 0.5, 0.5]\nroughness = {r}")
            )
        );
        expect_err(
            &text,
            "roughness",
            &format!("[materials.white]: roughness = {r} is outside [0, 1]"),
        );
    }
}

#[test]
fn ior_below_one() {
    let text = format!(
        "{}{SPHERE}",
        head_with(
            "diffuse = [0.5, 0.5, 0.5]",
            "transmission = [1, 1, 1]\nior = 0.9"
        )
    );
    expect_err(&text, "ior", "[materials.white]: ior = 0.9 is below 1");
}

#[test]
fn zero_image_size() {
    let text = format!("{}{SPHERE}", head_with("width = 4", "width = 0"));
    expect_err(
        &text,
        "width",
        "width in [camera] must be a positive integer (got 0)",
    );
    let text = format!("{}{SPHERE}", head_with("height = 3", "height = -3"));
    expect_err(&text, "height", "must be a positive integer (got -3)");
}

#[test]
fn eye_equals_target() {
    let text = format!(
        "{}{SPHERE}",
        head_with("target = [0, 0, 0]", "target = [0, 0, 5]")
    );
    expect_err(&text, "target", "target in [camera] must differ from eye");
}

#[test]
fn up_parallel_to_view_direction() {
    let text = format!("{}{SPHERE}", head_with("up = [0, 1, 0]", "up = [0, 0, -2]"));
    expect_err(
        &text,
        "up =",
        "must not be zero or parallel to the view direction",
    );
    let text = format!("{}{SPHERE}", head_with("up = [0, 1, 0]", "up = [0, 0, 0]"));
    expect_err(&text, "up =", "must not be zero or parallel");
}

#[test]
fn vfov_outside_open_interval() {
    for v in ["0", "180", "-10", "200.5"] {
        let text = format!("{}{SPHERE}", head_with("vfov = 45", &format!("vfov = {v}")));
        expect_err(&text, "vfov", "strictly between 0 and 180");
    }
}

#[test]
fn missing_camera() {
    let text = format!("{}{SPHERE}", &HEAD[line_start(HEAD, 8)..]);
    let e = parse(&text).unwrap_err();
    assert_eq!(e.line, 1);
    assert!(e.message.contains("the [camera] table is missing"), "{e}");
}

fn line_start(text: &str, line: usize) -> usize {
    text.match_indices('\n')
        .nth(line - 2)
        .map_or(0, |(i, _)| i + 1)
}

#[test]
fn duplicate_object_name() {
    let named = SPHERE.replace("radius = 1\n", "radius = 1\nname = \"ball\"\n");
    let text = format!(
        "{HEAD}{named}{}",
        named.replace("center = [0, 0, 0]", "center = [3, 0, 0]")
    );
    let first = line_of(&text, "name = \"ball\"");
    let e = parse(&text).unwrap_err();
    let second = first
        + 1
        + text[line_start(&text, first + 1)..]
            .lines()
            .position(|l| l.contains("ball"))
            .unwrap();
    assert_eq!(e.line, second, "{e}");
    assert!(
        e.message.contains(&format!(
            "is \"ball\", already the name of the object at line {first}"
        )),
        "{e}"
    );
}

#[test]
fn no_objects() {
    let e = parse(HEAD).unwrap_err();
    assert_eq!(e.line, 1);
    assert!(e.message.contains("the scene has no objects"), "{e}");
}

#[test]
fn missing_file() {
    let path = manifest("tests/fixtures/does-not-exist.toml");
    let e = toml::load(&path).unwrap_err();
    assert_eq!(e.line, 0);
    assert_eq!(e.file, path);
    let os = std::fs::read_to_string(&path).unwrap_err().to_string();
    assert!(e.message.contains(&os), "{e}");
    assert_eq!(e.to_string(), format!("{}: {}", path.display(), e.message));
    // Through the dispatching entry point too.
    assert_eq!(Scene::load(&path).unwrap_err().line, 0);
}

#[test]
fn error_display_is_file_line_message() {
    let e = toml::load(&manifest("tests/fixtures/bad-shape.toml")).unwrap_err();
    assert_eq!(e.line, 12);
    let shown = e.to_string();
    let path = manifest("tests/fixtures/bad-shape.toml");
    assert_eq!(shown, format!("{}:12: {}", path.display(), e.message));
    assert!(e.message.contains("unknown shape \"box\""));
}

#[test]
fn import_of_a_non_mgf_file() {
    let text = format!("{HEAD}[[import]]\nfile = \"model.obj\"\n");
    expect_err(
        &text,
        "file =",
        "is \"model.obj\": only MGF files (.mgf) can be imported",
    );
}

#[test]
fn import_override_to_an_unknown_material() {
    let text = format!(
        "{HEAD}[[import]]\nfile = \"model.mgf\"\n[import.materials]\nglass = \"blue_glass\"\n"
    );
    expect_err(
        &text,
        "glass =",
        "names \"blue_glass\", which is not a material of this file",
    );
}

#[test]
fn import_with_bad_keys() {
    let text = format!("{HEAD}[[import]]\nfile = \"model.mgf\"\nscale = 0\n");
    expect_err(&text, "scale", "must be > 0 (got 0)");
    let text = format!("{HEAD}[[import]]\nfile = \"model.mgf\"\nrotation = [0, 90, 0]\n");
    expect_err(
        &text,
        "rotation",
        "unknown key \"rotation\" in [[import]] #1",
    );
    let text = format!("{HEAD}[[import]]\nscale = 2\n");
    expect_err(
        &text,
        "[[import]]",
        "[[import]] #1 is missing the required key \"file\"",
    );
}

#[test]
fn fixture_files_of_bad_input() {
    for (file, line, phrase) in [
        ("bad-shape.toml", 12, "unknown shape \"box\""),
        ("bad-syntax.toml", 3, "TOML syntax error"),
        ("bad-no-camera.toml", 1, "the [camera] table is missing"),
    ] {
        let e = toml::load(&manifest(&format!("tests/fixtures/{file}"))).unwrap_err();
        assert_eq!(e.line, line, "{e}");
        assert!(e.message.contains(phrase), "{e}");
    }
}

// ---------------------------------------------------------------- bundled scenes

fn bundled() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(manifest("scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    v
}

#[test]
fn every_bundled_scene_loads_without_warnings() {
    let scenes = bundled();
    assert!(scenes.len() >= 4, "{scenes:?}");
    for path in scenes {
        let s = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
        assert!(
            s.warnings.is_empty(),
            "{}: {:?}",
            path.display(),
            s.warnings
        );
        assert!(!s.emitters().is_empty(), "{} has no light", path.display());
    }
}

/// Every wall, the light and the floor faces into the box; every block face points out of its
/// block.
#[test]
fn cornell_faces_point_the_right_way() {
    for file in ["scenes/cornell.toml", "scenes/cornell-glass.toml"] {
        let s = Scene::load(&manifest(file)).unwrap();
        let inside = glam::Vec3::new(278.0, 274.4, 279.6);
        for o in &s.objects {
            let name = o.name.as_deref().unwrap_or("");
            let p = o.shape.at_uv(glam::Vec2::splat(0.5));
            let dot = if let Some(block) = name.strip_prefix("short-block") {
                let _ = block;
                p.normal.dot(p.point - glam::Vec3::new(185.0, 82.5, 169.0))
            } else if name.starts_with("tall-block") {
                p.normal
                    .dot(p.point - glam::Vec3::new(368.5, 165.0, 351.25))
            } else if o.shape.kind() == "sphere" {
                continue;
            } else {
                p.normal.dot(inside - p.point)
            };
            assert!(
                dot > 0.0,
                "{file}: {name} faces the wrong way (normal {})",
                p.normal
            );
        }
    }
}

// ---------------------------------------------------------------- imports (MGF reader)

#[test]
fn import_places_mgf_objects_and_overrides_materials() {
    let s = toml::load(&manifest("tests/fixtures/import-one-face.toml")).unwrap();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    assert_eq!(s.objects.len(), 1);
    let o = &s.objects[0];
    assert!(o.shape.is_planar());
    assert_eq!(s.materials[o.material.0 as usize].name, "red");
    assert_eq!(
        s.materials.len(),
        1,
        "the overridden material is not appended"
    );
    assert!(
        (o.shape.area() - 4.0).abs() < 1e-4,
        "scaled by 2: {}",
        o.shape.area()
    );
    let p = o.shape.at_uv(glam::Vec2::splat(0.5));
    assert!(
        (p.point - glam::Vec3::new(10.0, 1.0, -1.0)).length() < 1e-4,
        "{}",
        p.point
    );
    assert!((p.normal - glam::Vec3::X).length() < 1e-4, "{}", p.normal);
}

#[test]
fn import_without_overrides_appends_the_imported_materials() {
    let text = format!("{HEAD}[[import]]\nfile = \"one-face.mgf\"\n");
    let s = toml::parse(&text, &manifest("tests/fixtures/inline.toml")).unwrap();
    assert_eq!(s.materials.len(), 2);
    let m = &s.materials[s.objects[0].material.0 as usize];
    assert_eq!(m.name, "paint");
    assert!(
        (m.diffuse - glam::Vec3::splat(0.5)).length() < 1e-3,
        "{}",
        m.diffuse
    );
    assert!((s.objects[0].shape.area() - 1.0).abs() < 1e-5);
}

#[test]
fn import_override_of_a_material_the_file_lacks_warns() {
    let text = format!(
        "{HEAD}[[import]]\nfile = \"one-face.mgf\"\n[import.materials]\nvarnish = \"white\"\n"
    );
    let s = toml::parse(&text, &manifest("tests/fixtures/inline.toml")).unwrap();
    assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
    assert!(
        s.warnings[0].contains("has no material \"varnish\""),
        "{:?}",
        s.warnings
    );
    assert!(s.warnings[0].contains(&format!(":{}:", line_of(&text, "varnish"))));
}

#[test]
fn import_errors_keep_their_own_file() {
    let text = format!("{HEAD}[[import]]\nfile = \"missing.mgf\"\n");
    let e = toml::parse(&text, &manifest("tests/fixtures/inline.toml")).unwrap_err();
    assert_eq!(e.file, manifest("tests/fixtures/missing.mgf"), "{e}");
    let bad = "v a =\n\tp 0 0 nan\n";
    let dir = std::env::temp_dir().join(format!("radcast-scene-files-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("bad.mgf"), bad).unwrap();
    let text = format!("{HEAD}[[import]]\nfile = \"bad.mgf\"\n");
    let e = toml::parse(&text, &dir.join("wrapper.toml")).unwrap_err();
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(e.file, dir.join("bad.mgf"), "{e}");
    assert_eq!(e.line, 2, "{e}");
}

#[test]
fn import_rotates_about_x_then_y_then_z() {
    // The face's +z normal: about x by 90 degrees gives -y, which y leaves alone; y first
    // would give +x instead.
    let text = format!("{HEAD}[[import]]\nfile = \"one-face.mgf\"\nrotate = [90, 90, 0]\n");
    let s = toml::parse(&text, &manifest("tests/fixtures/inline.toml")).unwrap();
    let n = s.objects[0].shape.at_uv(glam::Vec2::splat(0.5)).normal;
    assert!((n - glam::Vec3::NEG_Y).length() < 1e-4, "{n}");
}

// ---------------------------------------------------------------- robustness

/// Every single-line mutation of the format example (line deleted, value replaced by a wrong
/// one) gives a scene or an error inside the file, never a panic.
#[test]
fn mutations_never_panic_and_errors_point_into_the_file() {
    let text = std::fs::read_to_string(manifest("tests/fixtures/format-example.toml")).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let values = [
        "nan",
        "-inf",
        "-1",
        "0",
        "1e39",
        "\"x\"",
        "[]",
        "[1, 2]",
        "[1, 2, 3, 4]",
        "true",
        "{}",
        "[[1, 2, 3]]",
        "1979-05-27",
        "= 1",
    ];
    let mut variants = Vec::new();
    for i in 0..lines.len() {
        let mut v = lines.clone();
        v.remove(i);
        variants.push(v.join("\n"));
        if let Some(eq) = lines[i].find('=') {
            for value in values {
                let mut v = lines.clone();
                let line = format!("{} {value}", &lines[i][..=eq]);
                v[i] = &line;
                variants.push(v.join("\n"));
            }
        }
    }
    let n_lines = lines.len();
    for v in variants {
        let result = std::panic::catch_unwind(|| parse(&v));
        match result {
            Err(_) => panic!("panicked on:\n{v}"),
            Ok(Err(e)) => assert!(e.line >= 1 && e.line <= n_lines, "{e}\n{v}"),
            Ok(Ok(_)) => {}
        }
    }
}

#[test]
fn import_can_exclude_materials_with_their_objects() {
    let text = format!(
        "{HEAD}[[objects]]\nshape = \"sphere\"\ncenter = [0, 0, 0]\nradius = 1\nmaterial = \"white\"\n\
         [[import]]\nfile = \"one-face.mgf\"\nexclude_materials = [\"paint\"]\n"
    );
    let s = toml::parse(&text, &manifest("tests/fixtures/inline.toml")).unwrap();
    assert_eq!(s.objects.len(), 1, "the imported face is dropped");
    assert_eq!(s.materials.len(), 1, "and its material is not appended");
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);

    let text =
        format!("{HEAD}[[import]]\nfile = \"one-face.mgf\"\nexclude_materials = [\"varnish\"]\n");
    let s = toml::parse(&text, &manifest("tests/fixtures/inline.toml")).unwrap();
    assert!(
        s.warnings[0].contains("has no material \"varnish\""),
        "{:?}",
        s.warnings
    );

    let text = format!(
        "{HEAD}[[import]]\nfile = \"one-face.mgf\"\nexclude_materials = [\"paint\"]\n\
         [import.materials]\npaint = \"white\"\n"
    );
    let e = toml::parse(&text, &manifest("tests/fixtures/inline.toml")).unwrap_err();
    assert!(e.message.contains("also overrides"), "{e}");
    assert_eq!(e.line, line_of(&text, "exclude_materials"));
    // Elements are reported at their own line.
    let text = format!(
        "{HEAD}[[import]]\nfile = \"one-face.mgf\"\nexclude_materials = [\n  \"paint\",\n  3,\n]\n"
    );
    let e = toml::parse(&text, &manifest("tests/fixtures/inline.toml")).unwrap_err();
    assert_eq!(e.line, line_of(&text, "  3,"), "{e}");
    assert!(
        e.message
            .contains("must be an array of material names: element 2 is an integer"),
        "{e}"
    );
    let text = format!(
        "{HEAD}[[import]]\nfile = \"one-face.mgf\"\nexclude_materials = [\n  \"paint\",\n]\n\
         [import.materials]\npaint = \"white\"\n"
    );
    let e = toml::parse(&text, &manifest("tests/fixtures/inline.toml")).unwrap_err();
    assert_eq!(e.line, line_of(&text, "  \"paint\","), "{e}");
}

#[test]
fn camera_exposure_is_optional_and_positive() {
    let s = toml::parse(&format!("{HEAD}{SPHERE}"), &manifest("inline.toml")).unwrap();
    assert_eq!(s.camera.exposure, 1.0);
    let text = format!("{HEAD}{SPHERE}").replace("height = 3\n", "height = 3\nexposure = 0.25\n");
    let s = toml::parse(&text, &manifest("inline.toml")).unwrap();
    assert_eq!(s.camera.exposure, 0.25);
    let text = format!("{HEAD}{SPHERE}").replace("height = 3\n", "height = 3\nexposure = 0\n");
    let e = toml::parse(&text, &manifest("inline.toml")).unwrap_err();
    assert_eq!(e.line, line_of(&text, "exposure"));
    assert!(e.message.contains("must be > 0"), "{e}");
}

#[test]
fn every_loaded_scene_satisfies_the_scene_invariants() {
    for entry in std::fs::read_dir(manifest("scenes")).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            Scene::load(&p).unwrap().validate().unwrap();
        }
    }
    // A short but valid up vector passes the loader and validate alike.
    let text = format!("{HEAD}{SPHERE}").replace("up = [0, 1, 0]", "up = [0, 1e-7, 0]");
    toml::parse(&text, &manifest("inline.toml"))
        .unwrap()
        .validate()
        .unwrap();
    let mut s = toml::parse(&format!("{HEAD}{SPHERE}"), &manifest("inline.toml")).unwrap();
    s.objects[0].material = radcast::scene::MaterialId(7);
    assert!(s.validate().unwrap_err().contains("material 7"));
}
