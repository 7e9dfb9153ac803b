//! The MGF interpreter: contexts, transforms, includes, arrays, and the geometry entities.

use super::color::Color;
use super::context::{Component, MgfMaterial, Vertex};
use super::geom::{self, decompose_face, Prim, NONPLANAR_WARNING};
use super::lexer::{tokenize, Entity};
use super::xform::{Xf, XfSpec};
use super::{parse_int, parse_number, MgfStats};
use crate::material::Material;
use crate::scene::{Imported, MaterialId, Object, SceneError};
use glam::DVec3;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::rc::Rc;

/// Deepest nesting of includes and arrays.
const MAX_DEPTH: usize = 64;
/// Most entity executions (after include and array expansion) one load may do.
const MAX_WORK: u64 = 50_000_000;
/// Most primitives one load may produce.
const MAX_PRIMS: usize = 5_000_000;
/// Warnings of one kind kept before they are only counted.
const WARNINGS_PER_KIND: usize = 20;

/// Name of the unnamed material in radcast (cannot clash: MGF names begin with a letter).
pub(super) const UNNAMED_MATERIAL: &str = "(unnamed)";

struct FileData {
    path: PathBuf,
    entities: Vec<Entity>,
}

/// A named or unnamed context slot.
struct Contexts<T: Clone + Default> {
    named: HashMap<String, T>,
    current: Option<String>,
    unnamed: T,
}

impl<T: Clone + Default> Contexts<T> {
    fn new() -> Self {
        Contexts {
            named: HashMap::new(),
            current: None,
            unnamed: T::default(),
        }
    }

    fn get(&self) -> &T {
        match &self.current {
            Some(n) => self.named.get(n).unwrap_or(&self.unnamed),
            None => &self.unnamed,
        }
    }

    fn get_mut(&mut self) -> &mut T {
        match &self.current {
            Some(n) => self.named.entry(n.clone()).or_default(),
            None => &mut self.unnamed,
        }
    }

    /// The four forms `x`, `x id`, `x id =`, `x id = template`. `fresh` makes a new value
    /// (materials need a fresh identity for every definition).
    fn select(
        &mut self,
        args: &[String],
        what: &str,
        mut fresh: impl FnMut(T) -> T,
    ) -> Result<(), String> {
        match args {
            [] => {
                self.current = None;
                self.unnamed = fresh(T::default());
            }
            [id] => {
                if !self.named.contains_key(id) {
                    return Err(format!("undefined {what} \"{id}\""));
                }
                self.current = Some(id.clone());
            }
            [id, eq] if eq == "=" => {
                self.named.insert(id.clone(), fresh(T::default()));
                self.current = Some(id.clone());
            }
            [id, eq, template] if eq == "=" => {
                let t =
                    self.named.get(template).cloned().ok_or_else(|| {
                        format!("undefined {what} \"{template}\" used as a template")
                    })?;
                self.named.insert(id.clone(), fresh(t));
                self.current = Some(id.clone());
            }
            _ => return Err(format!("expected \"{what} [id [= [template]]]\"")),
        }
        Ok(())
    }
}

/// A material context with an identity that changes on every modification, so that a
/// surface gets the material as it was when the surface was read.
#[derive(Clone, Default)]
struct MatSlot {
    mat: MgfMaterial,
    id: u64,
}

/// One primitive waiting for conversion to a radcast shape.
pub(super) struct Pending {
    pub prim: Prim,
    pub material: u32,
    pub object: Option<Rc<str>>,
    pub file: usize,
    pub line: usize,
}

/// Warnings, capped per kind.
#[derive(Default)]
pub(super) struct Warnings {
    pub list: Vec<String>,
    counts: HashMap<&'static str, usize>,
}

impl Warnings {
    pub fn push(&mut self, kind: &'static str, msg: String) {
        let n = self.counts.entry(kind).or_insert(0);
        *n += 1;
        if *n <= WARNINGS_PER_KIND {
            self.list.push(msg);
        }
    }

    fn finish(&mut self) {
        let mut extra: Vec<_> = self
            .counts
            .iter()
            .filter(|(_, &n)| n > WARNINGS_PER_KIND)
            .collect();
        extra.sort();
        for (kind, n) in extra {
            self.list.push(format!(
                "... {} more \"{kind}\" warnings not shown",
                n - WARNINGS_PER_KIND
            ));
        }
    }
}

pub(super) struct Loader {
    files: HashMap<PathBuf, Rc<FileData>>,
    pub file_names: Vec<PathBuf>,
    chain: Vec<PathBuf>,
    xf: Vec<Xf>,
    objects: Vec<String>,
    object_name: Option<Rc<str>>,
    colors: Contexts<Color>,
    materials: Contexts<MatSlot>,
    vertices: Contexts<Vertex>,
    next_id: u64,
    cache: HashMap<(u64, bool), u32>,
    pub out_materials: Vec<Material>,
    pub pending: Vec<Pending>,
    pub warnings: Warnings,
    pub stats: MgfStats,
    work: u64,
    depth: usize,
    unknown_seen: HashMap<String, ()>,
    material_notes: std::collections::HashSet<(String, String)>,
}

type Res<T> = Result<T, SceneError>;

impl Loader {
    pub fn new(outer: Xf) -> Self {
        Loader {
            files: HashMap::new(),
            file_names: Vec::new(),
            chain: Vec::new(),
            xf: vec![outer],
            objects: Vec::new(),
            object_name: None,
            colors: Contexts::new(),
            materials: Contexts::new(),
            vertices: Contexts::new(),
            next_id: 1,
            cache: HashMap::new(),
            out_materials: Vec::new(),
            pending: Vec::new(),
            warnings: Warnings::default(),
            stats: MgfStats::default(),
            work: 0,
            depth: 0,
            unknown_seen: HashMap::new(),
            material_notes: Default::default(),
        }
    }

    /// Runs a top-level file given as text.
    pub fn run_text(&mut self, text: &str, path: &Path) -> Res<()> {
        let key = canonical(path);
        let data = Rc::new(FileData {
            path: path.to_path_buf(),
            entities: tokenize(text),
        });
        self.files.insert(key.clone(), data.clone());
        self.chain.push(key);
        self.run_file(&data)?;
        self.chain.pop();
        self.warnings.finish();
        Ok(())
    }

    fn run_file(&mut self, data: &Rc<FileData>) -> Res<()> {
        let xf_base = self.xf.len();
        let obj_base = self.objects.len();
        let fidx = self.file_names.len();
        self.file_names.push(data.path.clone());
        self.run(data, fidx, 0, data.entities.len(), xf_base)?;
        if self.xf.len() > xf_base {
            self.warnings.push(
                "unbalanced",
                format!(
                    "{}: {} xf context(s) left open at the end of the file; closed",
                    data.path.display(),
                    self.xf.len() - xf_base
                ),
            );
            self.xf.truncate(xf_base);
        }
        if self.objects.len() != obj_base {
            self.warnings.push(
                "unbalanced",
                format!(
                    "{}: object contexts (o) not balanced at the end of the file",
                    data.path.display()
                ),
            );
            self.objects.truncate(obj_base.min(self.objects.len()));
            self.update_object_name();
        }
        Ok(())
    }

    fn err(&self, data: &FileData, line: usize, msg: impl Into<String>) -> SceneError {
        SceneError::new(&data.path, line, msg)
    }

    fn charge(&mut self, data: &FileData, line: usize) -> Res<()> {
        self.work += 1;
        if self.work > MAX_WORK || self.pending.len() > MAX_PRIMS {
            return Err(self.err(data, line, "the file expands (through arrays and includes) to more entities than radcast accepts; check -a counts"));
        }
        Ok(())
    }

    /// Interprets `entities[start..end]` of a file. `xf_base` is the transform depth below
    /// which this file may not pop.
    fn run(
        &mut self,
        data: &Rc<FileData>,
        fidx: usize,
        start: usize,
        end: usize,
        xf_base: usize,
    ) -> Res<()> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            let line = data.entities.get(start).map_or(0, |e| e.line);
            return Err(self.err(
                data,
                line,
                format!("includes and arrays nest deeper than {MAX_DEPTH} levels"),
            ));
        }
        let mut i = start;
        while i < end {
            let e = &data.entities[i];
            self.charge(data, e.line)?;
            if e.keyword() == "xf" && !e.args().is_empty() {
                let spec = XfSpec::parse(e.args()).map_err(|m| self.err(data, e.line, m))?;
                let n = spec.instance_count();
                if n == 1 {
                    self.push_xf(spec.instance(0));
                    i += 1;
                    continue;
                }
                // An array: replay the entities up to the matching "xf" once per instance.
                let close = matching_end(&data.entities, i + 1, end);
                if close.is_none() {
                    self.warnings.push(
                        "unbalanced",
                        format!(
                            "{}:{}: array xf is not closed; it extends to the end of the file",
                            data.path.display(),
                            e.line
                        ),
                    );
                }
                let stop = close.unwrap_or(end);
                for k in 0..n {
                    self.charge(data, e.line)?;
                    self.push_xf(spec.instance(k));
                    let depth = self.xf.len();
                    self.run(data, fidx, i + 1, stop, depth)?;
                    self.xf.truncate(depth - 1);
                }
                i = stop + 1;
                continue;
            }
            if e.keyword() == "xf" {
                if self.xf.len() <= xf_base {
                    return Err(self.err(
                        data,
                        e.line,
                        "xf end without a matching xf in this file",
                    ));
                }
                self.xf.pop();
                i += 1;
                continue;
            }
            self.entity(data, fidx, e)?;
            i += 1;
        }
        self.depth -= 1;
        Ok(())
    }

    fn push_xf(&mut self, inner: Xf) {
        let parent = self.xf.last().copied().unwrap_or(Xf::IDENTITY);
        self.xf.push(inner.then(&parent));
    }

    fn top(&self) -> Xf {
        self.xf.last().copied().unwrap_or(Xf::IDENTITY)
    }

    fn update_object_name(&mut self) {
        self.object_name = if self.objects.is_empty() {
            None
        } else {
            Some(Rc::from(self.objects.join("/")))
        };
    }

    fn entity(&mut self, data: &Rc<FileData>, fidx: usize, e: &Entity) -> Res<()> {
        let args = e.args();
        let line = e.line;
        let bad = |m: String| SceneError::new(&data.path, line, m);
        let count = |n: usize| -> Res<()> {
            if args.len() == n {
                Ok(())
            } else {
                Err(bad(format!(
                    "\"{}\" takes {n} argument(s), got {}",
                    e.keyword(),
                    args.len()
                )))
            }
        };
        let num = |s: &String| parse_number(s).map_err(|m| bad(format!("{}: {m}", e.keyword())));
        match e.keyword() {
            "o" => match args {
                [] => {
                    if self.objects.pop().is_none() {
                        self.warnings.push(
                            "unbalanced",
                            format!(
                                "{}:{line}: \"o\" without an open object; ignored",
                                data.path.display()
                            ),
                        );
                    }
                    self.update_object_name();
                }
                [name] => {
                    self.objects.push(name.clone());
                    self.update_object_name();
                }
                _ => return Err(bad("\"o\" takes at most one name".into())),
            },
            "i" => {
                let Some(name) = args.first() else {
                    return Err(bad("\"i\" needs a file name".into()));
                };
                let spec = XfSpec::parse(&args[1..]).map_err(bad)?;
                self.include(data, line, name, &spec)?;
            }
            "ies" => {
                let Some(name) = args.first() else {
                    return Err(bad("\"ies\" needs a file name".into()));
                };
                let mut rest = &args[1..];
                if rest.first().map(String::as_str) == Some("-m") {
                    let m = rest
                        .get(1)
                        .ok_or_else(|| bad("ies -m needs a multiplier".into()))?;
                    num(m)?;
                    rest = &rest[2..];
                }
                XfSpec::parse(rest).map_err(bad)?;
                self.stats.ies += 1;
                self.warnings.push(
                    "ies",
                    format!("{}:{line}: IES luminaire \"{name}\" not loaded: radcast has no goniometric light sources", data.path.display()),
                );
            }
            "c" => self.colors.select(args, "colour", |c| c).map_err(bad)?,
            "cxy" => {
                count(2)?;
                let c = Color::from_xy(num(&args[0])?, num(&args[1])?).map_err(bad)?;
                *self.colors.get_mut() = c;
            }
            "cspec" => {
                if args.len() < 4 {
                    return Err(bad(
                        "\"cspec\" needs l_min l_max and at least two values".into()
                    ));
                }
                let v: Vec<f64> = args.iter().map(num).collect::<Res<_>>()?;
                let c = Color::from_spectrum(v[0], v[1], &v[2..]).map_err(bad)?;
                *self.colors.get_mut() = c;
            }
            "cct" => {
                count(1)?;
                let c = Color::blackbody(num(&args[0])?).map_err(bad)?;
                *self.colors.get_mut() = c;
            }
            "cmix" => {
                if args.is_empty() || !args.len().is_multiple_of(2) {
                    return Err(bad("\"cmix\" takes pairs of weight and colour name".into()));
                }
                let mut parts = Vec::new();
                for pair in args.chunks(2) {
                    let w = num(&pair[0])?;
                    let c = *self
                        .colors
                        .named
                        .get(&pair[1])
                        .ok_or_else(|| bad(format!("undefined colour \"{}\"", pair[1])))?;
                    parts.push((w, c));
                }
                let c = Color::mix(&parts).map_err(bad)?;
                *self.colors.get_mut() = c;
            }
            "m" => {
                let id = &mut self.next_id;
                let fresh = |mut s: MatSlot| {
                    *id += 1;
                    s.id = *id;
                    s
                };
                self.materials
                    .select(args, "material", fresh)
                    .map_err(bad)?;
            }
            "sides" => {
                count(1)?;
                let n = parse_int(&args[0]).map_err(bad)?;
                if n != 1 && n != 2 {
                    return Err(bad(format!("sides must be 1 or 2, got {n}")));
                }
                self.edit_material(|m| m.sides = n as u8);
            }
            "rd" | "td" | "ed" => {
                count(1)?;
                let v = num(&args[0])?;
                let max = if e.keyword() == "ed" {
                    f64::INFINITY
                } else {
                    1.0
                };
                if !(0.0..=max).contains(&v) {
                    return Err(bad(format!(
                        "{} {v} is out of range 0..={max}",
                        e.keyword()
                    )));
                }
                let comp = self.component(v).map_err(bad)?;
                let kw = e.keyword().to_owned();
                self.edit_material(|m| match kw.as_str() {
                    "rd" => m.rd = comp,
                    "td" => m.td = comp,
                    _ => m.ed = comp,
                });
            }
            "rs" | "ts" => {
                count(2)?;
                let v = num(&args[0])?;
                let a = num(&args[1])?;
                if !(0.0..=1.0).contains(&v) {
                    return Err(bad(format!("{} {v} is out of range 0..=1", e.keyword())));
                }
                if a < 0.0 {
                    return Err(bad(format!("{} roughness {a} must be >= 0", e.keyword())));
                }
                let comp = self.component(v).map_err(bad)?;
                let refl = e.keyword() == "rs";
                self.edit_material(|m| {
                    if refl {
                        m.rs = comp;
                        m.rs_alpha = a;
                    } else {
                        m.ts = comp;
                        m.ts_alpha = a;
                    }
                });
            }
            "ir" => {
                count(2)?;
                let (re, im) = (num(&args[0])?, num(&args[1])?);
                if re <= 0.0 || im < 0.0 {
                    return Err(bad(format!(
                        "ir {re} {im}: need n_real > 0 and n_imag >= 0"
                    )));
                }
                self.edit_material(|m| m.ir = (re, im));
            }
            "v" => self.vertices.select(args, "vertex", |v| v).map_err(bad)?,
            "p" | "n" => {
                count(3)?;
                let v = DVec3::new(num(&args[0])?, num(&args[1])?, num(&args[2])?);
                if e.keyword() == "p" {
                    self.vertices.get_mut().p = v;
                } else {
                    self.vertices.get_mut().n = v;
                }
            }
            "f" => {
                self.stats.faces += 1;
                if args.len() < 3 {
                    return Err(bad(format!(
                        "a face needs at least three vertices, got {}",
                        args.len()
                    )));
                }
                let outer = self.world_points(args).map_err(bad)?;
                self.face(data, fidx, line, outer, Vec::new());
            }
            "fh" => {
                self.stats.faces_with_holes += 1;
                let mut contours = args.split(|a| a == "-");
                let outer_names = contours.next().unwrap_or(&[]);
                if outer_names.len() < 3 {
                    return Err(bad(
                        "a face needs at least three vertices in its outer contour".into(),
                    ));
                }
                let outer = self.world_points(outer_names).map_err(bad)?;
                let mut holes = Vec::new();
                for h in contours {
                    if h.len() < 3 {
                        return Err(bad(
                            "every hole of an fh face needs at least three vertices".into(),
                        ));
                    }
                    holes.push(self.world_points(h).map_err(bad)?);
                }
                self.face(data, fidx, line, outer, holes);
            }
            "sph" => {
                self.stats.spheres += 1;
                count(2)?;
                let v = self.vertex(&args[0]).map_err(bad)?;
                let r = num(&args[1])?;
                if r == 0.0 {
                    self.skip(data, line, "sphere with zero radius");
                    return Ok(());
                }
                if r < 0.0 {
                    self.inward(data, line, "sphere");
                }
                let xf = self.top();
                self.emit(
                    fidx,
                    line,
                    Prim::Sphere {
                        center: xf.point(v.p),
                        radius: r.abs() * xf.scale,
                    },
                );
            }
            "cyl" => {
                self.stats.cylinders += 1;
                count(3)?;
                let a = self.vertex(&args[0]).map_err(bad)?;
                let r = num(&args[1])?;
                let b = self.vertex(&args[2]).map_err(bad)?;
                if r == 0.0 || a.p == b.p {
                    self.skip(data, line, "cylinder with zero radius or zero length");
                    return Ok(());
                }
                if r < 0.0 {
                    self.inward(data, line, "cylinder");
                }
                let xf = self.top();
                self.emit(
                    fidx,
                    line,
                    Prim::Cylinder {
                        base: xf.point(a.p),
                        top: xf.point(b.p),
                        radius: r.abs() * xf.scale,
                    },
                );
            }
            "cone" => {
                self.stats.cones += 1;
                count(4)?;
                let a = self.vertex(&args[0]).map_err(bad)?;
                let r0 = num(&args[1])?;
                let b = self.vertex(&args[2]).map_err(bad)?;
                let r1 = num(&args[3])?;
                if r0 * r1 < 0.0 {
                    return Err(bad(format!("cone radii {r0} and {r1} have opposite signs")));
                }
                if (r0 == 0.0 && r1 == 0.0) || a.p == b.p {
                    self.skip(data, line, "cone with two zero radii or zero length");
                    return Ok(());
                }
                if r0 < 0.0 || r1 < 0.0 {
                    self.inward(data, line, "cone");
                }
                let xf = self.top();
                let (base, top, s) = (xf.point(a.p), xf.point(b.p), xf.scale);
                let prim = if r0 == r1 {
                    Prim::Cylinder {
                        base,
                        top,
                        radius: r0.abs() * s,
                    }
                } else {
                    Prim::Cone {
                        base,
                        r0: r0.abs() * s,
                        top,
                        r1: r1.abs() * s,
                    }
                };
                self.emit(fidx, line, prim);
            }
            "ring" => {
                self.stats.rings += 1;
                count(3)?;
                let v = self.vertex(&args[0]).map_err(bad)?;
                let (rmin, rmax) = (num(&args[1])?, num(&args[2])?);
                if rmin < 0.0 || rmax < rmin {
                    return Err(bad(format!(
                        "ring radii {rmin} {rmax}: need 0 <= rmin < rmax"
                    )));
                }
                if v.n == DVec3::ZERO {
                    return Err(bad(format!(
                        "ring centre \"{}\" has no normal (n)",
                        args[0]
                    )));
                }
                if rmax == rmin {
                    self.skip(data, line, "ring with equal radii");
                    return Ok(());
                }
                let xf = self.top();
                let normal = xf.vector(v.n).normalize();
                self.emit(
                    fidx,
                    line,
                    Prim::Disc {
                        center: xf.point(v.p),
                        normal,
                        radius: rmax * xf.scale,
                        inner: rmin * xf.scale,
                    },
                );
            }
            "torus" => {
                self.stats.tori += 1;
                count(3)?;
                let v = self.vertex(&args[0]).map_err(bad)?;
                let (rmin, rmax) = (num(&args[1])?, num(&args[2])?);
                if rmin * rmax < 0.0 || rmax == 0.0 || rmax.abs() <= rmin.abs() {
                    return Err(bad(format!(
                        "torus radii {rmin} {rmax}: need |rmin| < |rmax| with equal signs"
                    )));
                }
                if v.n == DVec3::ZERO {
                    return Err(bad(format!(
                        "torus centre \"{}\" has no normal (n)",
                        args[0]
                    )));
                }
                if rmax < 0.0 {
                    self.inward(data, line, "torus");
                }
                // The inner half of a torus faces its axis; radcast cones face away from it.
                if self.current_material().orientation_matters() {
                    self.warnings.push(
                        "inward",
                        format!(
                            "{}:{line}: the inner half of a torus is made of outward-facing cones",
                            data.path.display()
                        ),
                    );
                }
                let xf = self.top();
                let n = xf.vector(v.n).normalize();
                let (a, b) = (rmin.abs() * xf.scale, rmax.abs() * xf.scale);
                for p in geom::torus_bands(xf.point(v.p), n, (a + b) / 2.0, (b - a) / 2.0) {
                    self.emit(fidx, line, p);
                }
            }
            "prism" => {
                self.stats.prisms += 1;
                if args.len() < 4 {
                    return Err(bad(
                        "a prism needs at least three vertices and a length".into()
                    ));
                }
                let len = num(&args[args.len() - 1])?;
                let base = self.world_points(&args[..args.len() - 1]).map_err(bad)?;
                let n = geom::newell(&base);
                if len == 0.0 || n.length() <= 0.0 || n.is_nan() {
                    self.skip(data, line, "prism with zero length or a zero-area base");
                    return Ok(());
                }
                let d = -n.normalize() * len * self.top().scale;
                let top: Vec<DVec3> = base.iter().rev().map(|p| *p + d).collect();
                self.face(data, fidx, line, base.clone(), Vec::new());
                self.face(data, fidx, line, top, Vec::new());
                for p in geom::prism_sides(&base, d) {
                    self.emit(fidx, line, p);
                }
            }
            kw => {
                if !kw.chars().all(|c| c.is_ascii_graphic())
                    || !kw.starts_with(|c: char| c.is_ascii_alphabetic())
                {
                    return Err(bad(format!("\"{kw}\" is not an MGF entity")));
                }
                self.stats.unknown += 1;
                if self.unknown_seen.insert(kw.to_owned(), ()).is_none() {
                    self.warnings.push(
                        "unknown",
                        format!(
                            "{}:{line}: unknown entity \"{kw}\" ignored (and any later ones)",
                            data.path.display()
                        ),
                    );
                }
            }
        }
        Ok(())
    }

    fn include(&mut self, data: &Rc<FileData>, line: usize, name: &str, spec: &XfSpec) -> Res<()> {
        let dir = data.path.parent().unwrap_or(Path::new(""));
        // Drop "./" components so messages show tidy paths.
        let path: PathBuf = dir
            .join(name)
            .components()
            .filter(|c| !matches!(c, std::path::Component::CurDir))
            .collect();
        let key = canonical(&path);
        if let Some(pos) = self.chain.iter().position(|p| *p == key) {
            let mut names: Vec<String> = self.chain[pos..]
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            names.push(key.display().to_string());
            return Err(self.err(data, line, format!("include cycle: {}", names.join(" -> "))));
        }
        let file = match self.files.get(&key) {
            Some(f) => f.clone(),
            None => {
                let bytes = std::fs::read(&path).map_err(|e| {
                    self.err(
                        data,
                        line,
                        format!("cannot read included file {}: {e}", path.display()),
                    )
                })?;
                let text = String::from_utf8_lossy(&bytes);
                let f = Rc::new(FileData {
                    path: path.clone(),
                    entities: tokenize(&text),
                });
                self.files.insert(key.clone(), f.clone());
                f
            }
        };
        self.stats.includes += 1;
        self.chain.push(key);
        for k in 0..spec.instance_count() {
            self.charge(data, line)?;
            self.push_xf(spec.instance(k));
            let depth = self.xf.len();
            self.depth += 1;
            if self.depth > MAX_DEPTH {
                return Err(self.err(
                    data,
                    line,
                    format!("includes and arrays nest deeper than {MAX_DEPTH} levels"),
                ));
            }
            self.run_file(&file)?;
            self.depth -= 1;
            self.xf.truncate(depth - 1);
        }
        self.chain.pop();
        Ok(())
    }

    /// A material component with the current colour, which must be physical.
    fn component(&self, value: f64) -> Result<Component, String> {
        let color = *self.colors.get();
        if !color.is_physical() {
            return Err("the current colour has no physical chromaticity (a complementary spectrum?) and cannot colour a material".into());
        }
        Ok(Component { value, color })
    }

    fn vertex(&self, name: &str) -> Result<Vertex, String> {
        self.vertices
            .named
            .get(name)
            .copied()
            .ok_or_else(|| format!("undefined vertex \"{name}\""))
    }

    /// Transformed positions of named vertices, reversed under a mirroring transform so the
    /// right-hand-rule normal stays the mirror image of the original one.
    fn world_points(&self, names: &[String]) -> Result<Vec<DVec3>, String> {
        let xf = self.top();
        let mut pts = names
            .iter()
            .map(|n| self.vertex(n).map(|v| xf.point(v.p)))
            .collect::<Result<Vec<_>, _>>()?;
        if xf.mirrors() {
            pts.reverse();
        }
        Ok(pts)
    }

    fn face(
        &mut self,
        data: &FileData,
        fidx: usize,
        line: usize,
        outer: Vec<DVec3>,
        holes: Vec<Vec<DVec3>>,
    ) {
        match decompose_face(&outer, &holes) {
            Err(reason) => self.skip(data, line, &format!("face: {reason}")),
            Ok(out) => {
                if out.triangulated && out.nonplanarity > NONPLANAR_WARNING {
                    self.warnings.push(
                        "nonplanar",
                        format!("{}:{line}: face is not planar (a vertex is {:.1}% of its size off its plane); triangulated", data.path.display(), out.nonplanarity * 100.0),
                    );
                }
                if out.dropped_holes > 0 {
                    self.warnings.push("hole", format!("{}:{line}: {} hole(s) could not be joined to the face and were dropped", data.path.display(), out.dropped_holes));
                }
                for p in out.pieces {
                    self.emit(fidx, line, p);
                }
            }
        }
    }

    fn skip(&mut self, data: &FileData, line: usize, what: &str) {
        self.stats.skipped += 1;
        self.warnings.push(
            "degenerate",
            format!("{}:{line}: degenerate {what}; skipped", data.path.display()),
        );
    }

    fn inward(&mut self, data: &FileData, line: usize, what: &str) {
        if self.current_material().orientation_matters() {
            self.warnings.push(
                "inward",
                format!("{}:{line}: inward-facing {what} (negative radius) with an emissive or solid-dielectric material: radcast's {what} faces outward", data.path.display()),
            );
        }
    }

    fn current_material(&self) -> &MgfMaterial {
        &self.materials.get().mat
    }

    fn edit_material(&mut self, f: impl FnOnce(&mut MgfMaterial)) {
        self.next_id += 1;
        let id = self.next_id;
        let slot = self.materials.get_mut();
        f(&mut slot.mat);
        slot.id = id;
    }

    fn emit(&mut self, file: usize, line: usize, prim: Prim) {
        let slot = self.materials.get();
        let planar = prim.is_planar() && slot.mat.emits_two_sided();
        let key = (slot.id, planar);
        let material = match self.cache.get(&key) {
            Some(&m) => m,
            None => {
                let name = self
                    .materials
                    .current
                    .clone()
                    .unwrap_or_else(|| UNNAMED_MATERIAL.to_owned());
                let (mat, notes) = match slot.mat.to_material(&name, planar) {
                    Ok(x) => x,
                    Err(e) => {
                        // Unreachable by construction (values are checked when read); fall
                        // back to black rather than abort.
                        self.warnings
                            .push("material", format!("material \"{name}\": {e}; using black"));
                        (
                            Material {
                                name: name.clone(),
                                ..black()
                            },
                            Vec::new(),
                        )
                    }
                };
                let path = self
                    .file_names
                    .get(file)
                    .map(|p| p.display().to_string())
                    .unwrap_or_default();
                for n in notes {
                    // Files often redefine a material identically: say it once per name.
                    if self.material_notes.insert((name.clone(), n.clone())) {
                        self.warnings.push(
                            "material",
                            format!("{path}:{line}: material \"{name}\": {n}"),
                        );
                    }
                }
                // Converted files often redefine a material with the same values: share it.
                let same = self.out_materials.iter().position(|m| *m == mat);
                let id = match same {
                    Some(k) => k as u32,
                    None => {
                        self.out_materials.push(mat);
                        (self.out_materials.len() - 1) as u32
                    }
                };
                self.cache.insert(key, id);
                id
            }
        };
        self.pending.push(Pending {
            prim,
            material,
            object: self.object_name.clone(),
            file,
            line,
        });
    }

    /// Converts the pending primitives into radcast objects (skipping, with a warning, any the
    /// geometry module rejects).
    pub fn finish(mut self) -> (Imported, MgfStats) {
        let mut objects = Vec::with_capacity(self.pending.len());
        for p in std::mem::take(&mut self.pending) {
            match p.prim.to_shapes() {
                Ok(shapes) => {
                    for shape in shapes {
                        objects.push(Object {
                            shape,
                            material: MaterialId(p.material),
                            name: p.object.as_deref().map(str::to_owned),
                        });
                    }
                }
                Err(e) => {
                    self.stats.skipped += 1;
                    let path = self
                        .file_names
                        .get(p.file)
                        .map(|f| f.display().to_string())
                        .unwrap_or_default();
                    self.warnings.push(
                        "degenerate",
                        format!(
                            "{path}:{}: {} rejected ({e}); skipped",
                            p.line,
                            kind(&p.prim)
                        ),
                    );
                }
            }
        }
        self.stats.primitives = objects.len();
        let imported = Imported {
            materials: self.out_materials,
            objects,
            warnings: self.warnings.list,
        };
        (imported, self.stats)
    }
}

fn kind(p: &Prim) -> &'static str {
    match p {
        Prim::Quad { .. } | Prim::Polygon(_) | Prim::Piece { .. } => "face piece",
        Prim::Sphere { .. } => "sphere",
        Prim::Cylinder { .. } => "cylinder",
        Prim::Cone { .. } => "cone",
        Prim::Disc { .. } => "ring",
    }
}

fn black() -> Material {
    Material {
        name: String::new(),
        diffuse: crate::Rgb::ZERO,
        specular: crate::Rgb::ZERO,
        transmission: crate::Rgb::ZERO,
        roughness: 0.0,
        ior: 1.0,
        emission: crate::Rgb::ZERO,
        two_sided_emission: false,
    }
}

/// The entity index of the "xf" closing the one just before `from`, or None.
fn matching_end(entities: &[Entity], from: usize, end: usize) -> Option<usize> {
    let mut depth = 0usize;
    for (k, e) in entities.iter().enumerate().take(end).skip(from) {
        if e.keyword() == "xf" {
            if e.args().is_empty() {
                if depth == 0 {
                    return Some(k);
                }
                depth -= 1;
            } else {
                depth += 1;
            }
        }
    }
    None
}

fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}
