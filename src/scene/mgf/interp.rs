//! The MGF interpreter: contexts, transforms, includes, arrays, and the geometry entities.
//!
//! [`Loader::run`] walks a file's entities, handling `xf` (pushes, pops, array replays)
//! itself; every other entity goes through `Loader::entity`, a short dispatch to one handler
//! per kind of entity. Handlers get an `At` (file, line, words) for their errors and warnings.
//! What the parser library accepts but radcast would not read exactly goes through
//! `Loader::tolerate`: a warning of kind `tolerated` and the documented value, or an error in
//! strict mode (the table is in the module doc of [`super`]).
//!
//! Invariants: the transform stack never drops below the depth a file started at (an
//! unmatched `xf` end is an error, it never pops an enclosing file's transform); every warning
//! and error names the file and the line of the entity it is about.

use super::color::Color;
use super::context::{Component, MgfMaterial, Vertex};
use super::geom::{self, decompose_face, Prim, NONPLANAR_WARNING};
use super::lexer::{tokenize, Entity};
use super::warn::WarningSummary;
use super::xform::{Xf, XfSpec};
use super::{parse_int, parse_number, MgfOptions, MgfStats};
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
/// Most instances nested `xf -a` arrays may make together (the product of their counts,
/// checked before an array is expanded).
const MAX_INSTANCES: u64 = 1_000_000;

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
    pub warnings: WarningSummary,
    options: MgfOptions,
    pub stats: MgfStats,
    work: u64,
    depth: usize,
    /// The product of the counts of the arrays being expanded around the current entity.
    instances: u64,
    material_notes: std::collections::HashSet<(String, String)>,
}

type Res<T> = Result<T, SceneError>;

impl Loader {
    pub fn new(outer: Xf, options: MgfOptions) -> Self {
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
            warnings: WarningSummary::default(),
            options,
            stats: MgfStats::default(),
            work: 0,
            depth: 0,
            instances: 1,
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
            let at = At { data, fidx, e };
            if e.keyword() == "xf" && !e.args().is_empty() {
                let spec = self.xf_spec(&at, e.args())?;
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
                // Bounded before it is expanded: the instances of this array and those
                // around it, and the entities they would replay.
                let outer = self.instances;
                let total = outer.saturating_mul(n);
                if total > MAX_INSTANCES {
                    return Err(self.err(
                        data,
                        e.line,
                        format!("xf arrays make {total} instances here (the product of the -a counts); radcast accepts at most {MAX_INSTANCES}"),
                    ));
                }
                let replayed = n.saturating_mul(stop.saturating_sub(i) as u64);
                if self.work.saturating_add(replayed.saturating_mul(outer)) > MAX_WORK {
                    return Err(self.err(
                        data,
                        e.line,
                        format!("xf array of {n} instances over {} entities expands to more entities than radcast accepts ({MAX_WORK}); check -a counts", stop.saturating_sub(i + 1)),
                    ));
                }
                self.instances = total;
                for k in 0..n {
                    self.charge(data, e.line)?;
                    self.push_xf(spec.instance(k));
                    let depth = self.xf.len();
                    self.run(data, fidx, i + 1, stop, depth)?;
                    self.xf.truncate(depth - 1);
                }
                self.instances = outer;
                i = stop + 1;
                continue;
            }
            if e.keyword() == "xf" {
                if self.xf.len() <= xf_base {
                    // As strict as the parser library (MG_ECNTXT, "unmatched context close");
                    // a transform of an enclosing file is never popped.
                    return Err(at.bad("xf end without a matching xf in this file"));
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

    /// Executes one entity (every keyword but `xf`, which [`Loader::run`] handles): a short
    /// dispatch to one function per kind of entity.
    fn entity(&mut self, data: &Rc<FileData>, fidx: usize, e: &Entity) -> Res<()> {
        let at = At { data, fidx, e };
        match e.keyword() {
            "o" => self.object(&at),
            "i" => self.include_entity(&at),
            "ies" => self.ies(&at),
            "c" => self
                .colors
                .select(e.args(), "colour", |c| c)
                .map_err(|m| at.bad(m)),
            "cxy" => self.cxy(&at),
            "cspec" => self.cspec(&at),
            "cct" => self.cct(&at),
            "cmix" => self.cmix(&at),
            "m" => self.material(&at),
            "sides" => self.sides(&at),
            "rd" | "td" | "ed" => self.diffuse_component(&at),
            "rs" | "ts" => self.specular_component(&at),
            "ir" => self.ir(&at),
            "v" => self
                .vertices
                .select(e.args(), "vertex", |v| v)
                .map_err(|m| at.bad(m)),
            "p" | "n" => self.point_or_normal(&at),
            "f" => self.face_entity(&at),
            "fh" => self.face_with_holes(&at),
            "sph" => self.sphere(&at),
            "cyl" => self.cylinder(&at),
            "cone" => self.cone(&at),
            "ring" => self.ring(&at),
            "torus" => self.torus(&at),
            "prism" => self.prism(&at),
            _ => self.unknown(&at),
        }
    }

    /// A check where radcast would be stricter than the parser library: an error in strict
    /// mode, else a warning of kind `tolerated` and the caller goes on with its documented
    /// value.
    fn tolerate(&mut self, kind: &str, at: &At, msg: String) -> Res<()> {
        if self.options.strict {
            return Err(at.bad(format!("{msg} (an error in strict mode)")));
        }
        self.warnings.push(kind, format!("{}: {msg}", at.place()));
        Ok(())
    }

    /// An entity that is not MGF: ignored with one warning and counted, as the parser
    /// library's `mg_defuhand` does; an error in strict mode (its `mg_uhand = NULL`).
    fn unknown(&mut self, at: &At) -> Res<()> {
        // Keywords come from arbitrary bytes: show them escaped and bounded.
        let mut kw: String = at.e.keyword().chars().take(40).collect();
        if kw.len() < at.e.keyword().len() {
            kw.push_str("...");
        }
        let kw = kw.escape_debug().to_string();
        if self.options.strict {
            return Err(at.bad(format!(
                "\"{kw}\" is not an MGF entity (unknown entities are errors in strict mode)"
            )));
        }
        self.stats.unknown += 1;
        self.warnings.push(
            "unknown",
            format!(
                "{}: unknown entity \"{kw}\" ignored, as the MGF parser library does",
                at.place()
            ),
        );
        Ok(())
    }

    fn object(&mut self, at: &At) -> Res<()> {
        match at.args() {
            [] => {
                if self.objects.pop().is_none() {
                    self.warnings.push(
                        "unbalanced",
                        format!("{}: \"o\" without an open object; ignored", at.place()),
                    );
                }
            }
            [name] => self.objects.push(name.clone()),
            _ => return Err(at.bad("\"o\" takes at most one name")),
        }
        self.update_object_name();
        Ok(())
    }

    fn include_entity(&mut self, at: &At) -> Res<()> {
        let args = at.args();
        let Some(name) = args.first() else {
            return Err(at.bad("\"i\" needs a file name"));
        };
        let spec = self.xf_spec(at, &args[1..])?;
        self.include(at.data, at.line(), name, &spec)
    }

    /// Transform arguments; a negative `-s` (which the parser library accepts, reversing vertex
    /// order) is tolerated as a point reflection through the origin times `|s|`.
    fn xf_spec(&mut self, at: &At, args: &[String]) -> Res<XfSpec> {
        let spec = XfSpec::parse(args).map_err(|m| at.bad(m))?;
        if spec.negative_scale {
            self.tolerate(
                "negative scale",
                at,
                "negative transform scale -s: applied as a reflection through the origin \
                 times |s|"
                    .into(),
            )?;
        }
        Ok(spec)
    }

    fn ies(&mut self, at: &At) -> Res<()> {
        let args = at.args();
        let name = args.first().map_or("", String::as_str);
        // The parser library discards `ies` without looking at its arguments: a malformed one
        // is only an error in strict mode.
        if let Err(m) = check_ies_args(args) {
            self.tolerate("ies arguments", at, format!("ies: {m}"))?;
        }
        self.stats.ies += 1;
        self.warnings.push(
            "ies",
            format!(
                "{}: IES luminaire \"{name}\" not loaded: radcast has no goniometric light \
                 sources",
                at.place()
            ),
        );
        Ok(())
    }

    fn cxy(&mut self, at: &At) -> Res<()> {
        at.count(2)?;
        let (x, y) = (at.num(0)?, at.num(1)?);
        let c = match Color::from_xy(x, y) {
            Ok(c) => c,
            // The parser library's check: x >= 0, y >= 0, x + y <= 1. Inside it, only a y of
            // (nearly) 0 has no colour: there is nothing to divide by.
            Err(_) if x >= 0.0 && y >= 0.0 && x + y <= 1.0 + 1e-9 => {
                self.tolerate(
                    "chromaticity y = 0",
                    at,
                    format!(
                        "chromaticity ({x}, {y}) has no luminance to scale by (y = 0); using \
                         the neutral colour (1/3, 1/3)"
                    ),
                )?;
                Color::default()
            }
            Err(m) => return Err(at.bad(m)),
        };
        *self.colors.get_mut() = c;
        Ok(())
    }

    fn cspec(&mut self, at: &At) -> Res<()> {
        let args = at.args();
        if args.len() < 4 {
            return Err(at.bad("\"cspec\" needs l_min l_max and at least two values"));
        }
        let v: Vec<f64> = (0..args.len()).map(|k| at.num(k)).collect::<Res<_>>()?;
        let c = Color::from_spectrum(v[0], v[1], &v[2..]).map_err(|m| at.bad(m))?;
        *self.colors.get_mut() = c;
        Ok(())
    }

    fn cct(&mut self, at: &At) -> Res<()> {
        at.count(1)?;
        let c = Color::blackbody(at.num(0)?).map_err(|m| at.bad(m))?;
        *self.colors.get_mut() = c;
        Ok(())
    }

    fn cmix(&mut self, at: &At) -> Res<()> {
        let args = at.args();
        if args.is_empty() || !args.len().is_multiple_of(2) {
            return Err(at.bad("\"cmix\" takes pairs of weight and colour name"));
        }
        let mut parts = Vec::new();
        for (k, pair) in args.chunks(2).enumerate() {
            let w = at.num(2 * k)?;
            let c = *self
                .colors
                .named
                .get(&pair[1])
                .ok_or_else(|| at.bad(format!("undefined colour \"{}\"", pair[1])))?;
            parts.push((w, c));
        }
        let c = Color::mix(&parts).map_err(|m| at.bad(m))?;
        *self.colors.get_mut() = c;
        Ok(())
    }

    fn material(&mut self, at: &At) -> Res<()> {
        let id = &mut self.next_id;
        let fresh = |mut s: MatSlot| {
            *id += 1;
            s.id = *id;
            s
        };
        self.materials
            .select(at.args(), "material", fresh)
            .map_err(|m| at.bad(m))
    }

    fn sides(&mut self, at: &At) -> Res<()> {
        at.count(1)?;
        let n = parse_int(&at.args()[0]).map_err(|m| at.bad(m))?;
        if n != 1 && n != 2 {
            return Err(at.bad(format!("sides must be 1 or 2, got {n}")));
        }
        self.edit_material(|m| m.sides = n as u8);
        Ok(())
    }

    /// `rd`, `td`, `ed`.
    fn diffuse_component(&mut self, at: &At) -> Res<()> {
        at.count(1)?;
        let v = at.num(0)?;
        let kw = at.e.keyword();
        let max = if kw == "ed" { f64::INFINITY } else { 1.0 };
        if !(0.0..=max).contains(&v) {
            return Err(at.bad(format!("{kw} {v} is out of range 0..={max}")));
        }
        let comp = self.component(at, v)?;
        let kw = kw.to_owned();
        self.edit_material(|m| match kw.as_str() {
            "rd" => m.rd = comp,
            "td" => m.td = comp,
            _ => m.ed = comp,
        });
        Ok(())
    }

    /// `rs`, `ts`.
    fn specular_component(&mut self, at: &At) -> Res<()> {
        at.count(2)?;
        let (v, a) = (at.num(0)?, at.num(1)?);
        let kw = at.e.keyword();
        if !(0.0..=1.0).contains(&v) {
            return Err(at.bad(format!("{kw} {v} is out of range 0..=1")));
        }
        if a < 0.0 {
            return Err(at.bad(format!("{kw} roughness {a} must be >= 0")));
        }
        let comp = self.component(at, v)?;
        let refl = kw == "rs";
        self.edit_material(|m| {
            if refl {
                m.rs = comp;
                m.rs_alpha = a;
            } else {
                m.ts = comp;
                m.ts_alpha = a;
            }
        });
        Ok(())
    }

    fn ir(&mut self, at: &At) -> Res<()> {
        at.count(2)?;
        let (re, mut im) = (at.num(0)?, at.num(1)?);
        if re <= 0.0 {
            return Err(at.bad(format!("ir {re} {im}: need n_real > 0")));
        }
        if im < 0.0 {
            // The parser library only checks n_real; the imaginary part does not change
            // radcast's material (the metal's reflection is in rs), so 0 loses nothing.
            self.tolerate(
                "negative ir k",
                at,
                format!("ir imaginary part {im} is negative; using 0"),
            )?;
            im = 0.0;
        }
        self.edit_material(|m| m.ir = (re, im));
        Ok(())
    }

    fn point_or_normal(&mut self, at: &At) -> Res<()> {
        at.count(3)?;
        let v = DVec3::new(at.num(0)?, at.num(1)?, at.num(2)?);
        if at.e.keyword() == "p" {
            self.vertices.get_mut().p = v;
        } else {
            self.vertices.get_mut().n = v;
        }
        Ok(())
    }

    fn face_entity(&mut self, at: &At) -> Res<()> {
        self.stats.faces += 1;
        let args = at.args();
        if args.len() < 3 {
            return Err(at.bad(format!(
                "a face needs at least three vertices, got {}",
                args.len()
            )));
        }
        let outer = self.world_points(args).map_err(|m| at.bad(m))?;
        self.face(at.data, at.fidx, at.line(), outer, Vec::new());
        Ok(())
    }

    fn face_with_holes(&mut self, at: &At) -> Res<()> {
        self.stats.faces_with_holes += 1;
        let mut contours = at.args().split(|a| a == "-");
        let outer_names = contours.next().unwrap_or(&[]);
        if outer_names.len() < 3 {
            return Err(at.bad("a face needs at least three vertices in its outer contour"));
        }
        let outer = self.world_points(outer_names).map_err(|m| at.bad(m))?;
        let mut holes = Vec::new();
        for h in contours {
            if h.len() < 3 {
                return Err(at.bad("every hole of an fh face needs at least three vertices"));
            }
            holes.push(self.world_points(h).map_err(|m| at.bad(m))?);
        }
        self.face(at.data, at.fidx, at.line(), outer, holes);
        Ok(())
    }

    fn sphere(&mut self, at: &At) -> Res<()> {
        self.stats.spheres += 1;
        at.count(2)?;
        let v = self.vertex(&at.args()[0]).map_err(|m| at.bad(m))?;
        let r = at.num(1)?;
        if r == 0.0 {
            self.skip(at.data, at.line(), "sphere with zero radius");
            return Ok(());
        }
        if r < 0.0 {
            self.inward(at.data, at.line(), "sphere");
        }
        let xf = self.top();
        let prim = Prim::Sphere {
            center: xf.point(v.p),
            radius: r.abs() * xf.scale,
        };
        self.emit(at.fidx, at.line(), prim);
        Ok(())
    }

    fn cylinder(&mut self, at: &At) -> Res<()> {
        self.stats.cylinders += 1;
        at.count(3)?;
        let a = self.vertex(&at.args()[0]).map_err(|m| at.bad(m))?;
        let r = at.num(1)?;
        let b = self.vertex(&at.args()[2]).map_err(|m| at.bad(m))?;
        if r == 0.0 || a.p == b.p {
            self.skip(
                at.data,
                at.line(),
                "cylinder with zero radius or zero length",
            );
            return Ok(());
        }
        if r < 0.0 {
            self.inward(at.data, at.line(), "cylinder");
        }
        let xf = self.top();
        let prim = Prim::Cylinder {
            base: xf.point(a.p),
            top: xf.point(b.p),
            radius: r.abs() * xf.scale,
        };
        self.emit(at.fidx, at.line(), prim);
        Ok(())
    }

    fn cone(&mut self, at: &At) -> Res<()> {
        self.stats.cones += 1;
        at.count(4)?;
        let a = self.vertex(&at.args()[0]).map_err(|m| at.bad(m))?;
        let r0 = at.num(1)?;
        let b = self.vertex(&at.args()[2]).map_err(|m| at.bad(m))?;
        let r1 = at.num(3)?;
        if r0 * r1 < 0.0 {
            return Err(at.bad(format!("cone radii {r0} and {r1} have opposite signs")));
        }
        if (r0 == 0.0 && r1 == 0.0) || a.p == b.p {
            self.skip(
                at.data,
                at.line(),
                "cone with two zero radii or zero length",
            );
            return Ok(());
        }
        if r0 < 0.0 || r1 < 0.0 {
            self.inward(at.data, at.line(), "cone");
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
        self.emit(at.fidx, at.line(), prim);
        Ok(())
    }

    fn ring(&mut self, at: &At) -> Res<()> {
        self.stats.rings += 1;
        at.count(3)?;
        let v = self.vertex(&at.args()[0]).map_err(|m| at.bad(m))?;
        let (rmin, rmax) = (at.num(1)?, at.num(2)?);
        if rmin < 0.0 || rmax < rmin {
            return Err(at.bad(format!("ring radii {rmin} {rmax}: need 0 <= rmin < rmax")));
        }
        if v.n == DVec3::ZERO {
            return Err(at.bad(format!(
                "ring centre \"{}\" has no normal (n)",
                at.args()[0]
            )));
        }
        if rmax == rmin {
            self.skip(at.data, at.line(), "ring with equal radii");
            return Ok(());
        }
        let xf = self.top();
        let prim = Prim::Disc {
            center: xf.point(v.p),
            normal: xf.vector(v.n).normalize(),
            radius: rmax * xf.scale,
            inner: rmin * xf.scale,
        };
        self.emit(at.fidx, at.line(), prim);
        Ok(())
    }

    fn torus(&mut self, at: &At) -> Res<()> {
        self.stats.tori += 1;
        at.count(3)?;
        let v = self.vertex(&at.args()[0]).map_err(|m| at.bad(m))?;
        let (rmin, rmax) = (at.num(1)?, at.num(2)?);
        if rmin * rmax < 0.0 || rmax == 0.0 || rmax.abs() <= rmin.abs() {
            return Err(at.bad(format!(
                "torus radii {rmin} {rmax}: need |rmin| < |rmax| with equal signs"
            )));
        }
        if v.n == DVec3::ZERO {
            return Err(at.bad(format!(
                "torus centre \"{}\" has no normal (n)",
                at.args()[0]
            )));
        }
        if rmax < 0.0 {
            self.inward(at.data, at.line(), "torus");
        }
        // The inner half of a torus faces its axis; radcast cones face away from it.
        if self.current_material().orientation_matters() {
            self.warnings.push(
                "inward",
                format!(
                    "{}: the inner half of a torus is made of outward-facing cones",
                    at.place()
                ),
            );
        }
        let xf = self.top();
        let n = xf.vector(v.n).normalize();
        let (a, b) = (rmin.abs() * xf.scale, rmax.abs() * xf.scale);
        for p in geom::torus_bands(xf.point(v.p), n, (a + b) / 2.0, (b - a) / 2.0) {
            self.emit(at.fidx, at.line(), p);
        }
        Ok(())
    }

    fn prism(&mut self, at: &At) -> Res<()> {
        self.stats.prisms += 1;
        let args = at.args();
        if args.len() < 4 {
            return Err(at.bad("a prism needs at least three vertices and a length"));
        }
        let len = at.num(args.len() - 1)?;
        let base = self
            .world_points(&args[..args.len() - 1])
            .map_err(|m| at.bad(m))?;
        let n = geom::newell(&base);
        if len == 0.0 || n.length() <= 0.0 || n.is_nan() {
            self.skip(
                at.data,
                at.line(),
                "prism with zero length or a zero-area base",
            );
            return Ok(());
        }
        let d = -n.normalize() * len * self.top().scale;
        let top: Vec<DVec3> = base.iter().rev().map(|p| *p + d).collect();
        self.face(at.data, at.fidx, at.line(), base.clone(), Vec::new());
        self.face(at.data, at.fidx, at.line(), top, Vec::new());
        for p in geom::prism_sides(&base, d) {
            self.emit(at.fidx, at.line(), p);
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
                let cap = crate::imaging::io::MAX_INPUT_BYTES;
                let bytes = crate::imaging::io::read_capped(&path, cap).map_err(|e| {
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

    /// A material component with the current colour. A colour without a physical
    /// chromaticity (a complementary spectrum with negative values, which the parser library
    /// converts without a check) is tolerated as the neutral colour.
    fn component(&mut self, at: &At, value: f64) -> Res<Component> {
        let mut color = *self.colors.get();
        if !color.is_physical() {
            self.tolerate(
                "unphysical colour",
                at,
                "the current colour has no physical chromaticity (a complementary \
                 spectrum?); the neutral colour is used"
                    .into(),
            )?;
            color = Color::default();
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
    pub fn finish(mut self) -> (Imported, MgfStats, WarningSummary) {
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
            warnings: self.warnings.lines(),
        };
        (imported, self.stats, self.warnings)
    }
}

/// Where an entity is, for its handler: the file, the file's index and the entity.
struct At<'a> {
    data: &'a Rc<FileData>,
    fidx: usize,
    e: &'a Entity,
}

impl At<'_> {
    fn line(&self) -> usize {
        self.e.line
    }

    fn args(&self) -> &[String] {
        self.e.args()
    }

    /// `file:line`, the prefix of warnings.
    fn place(&self) -> String {
        format!("{}:{}", self.data.path.display(), self.e.line)
    }

    fn bad(&self, msg: impl Into<String>) -> SceneError {
        SceneError::new(&self.data.path, self.e.line, msg)
    }

    /// Checks the argument count.
    fn count(&self, n: usize) -> Res<()> {
        let got = self.args().len();
        if got == n {
            Ok(())
        } else {
            Err(self.bad(format!(
                "\"{}\" takes {n} argument(s), got {got}",
                self.e.keyword()
            )))
        }
    }

    /// Argument `k` as a finite number.
    fn num(&self, k: usize) -> Res<f64> {
        let s = self.args().get(k).map_or("", String::as_str);
        parse_number(s).map_err(|m| self.bad(format!("{}: {m}", self.e.keyword())))
    }
}

/// The arguments of `ies`: a file name, an optional `-m multiplier`, a transform.
fn check_ies_args(args: &[String]) -> Result<(), String> {
    if args.is_empty() {
        return Err("\"ies\" needs a file name".into());
    }
    let mut rest = &args[1..];
    if rest.first().map(String::as_str) == Some("-m") {
        let m = rest.get(1).ok_or("-m needs a multiplier")?;
        parse_number(m)?;
        rest = &rest[2..];
    }
    XfSpec::parse(rest).map(|_| ())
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
