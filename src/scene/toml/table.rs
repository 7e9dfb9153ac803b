//! Typed, line-aware access to the tables of a parsed document.
//!
//! Every accessor turns a wrong value into a [`SceneError`] at the line of that value, phrased
//! as "`<key>` in `<table>` must be ...", so the loader itself never formats type errors.

use super::tree::{Item, Key, Node};
use crate::scene::SceneError;
use glam::Vec3;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// The file being read: its name (for errors) and where its lines start.
pub(crate) struct Ctx {
    pub file: PathBuf,
    line_starts: Vec<usize>,
}

impl Ctx {
    pub fn new(file: &Path, text: &str) -> Self {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Ctx {
            file: file.to_path_buf(),
            line_starts,
        }
    }

    /// The 1-based line of a byte offset.
    pub fn line_of(&self, offset: usize) -> usize {
        self.line_starts.partition_point(|&s| s <= offset)
    }

    /// The 1-based line of a span, or `fallback` without one.
    pub fn line(&self, span: &Option<Range<usize>>, fallback: usize) -> usize {
        span.as_ref().map_or(fallback, |s| self.line_of(s.start))
    }

    /// An error at `line`.
    pub fn err(&self, line: usize, message: impl Into<String>) -> SceneError {
        SceneError::new(&self.file, line, message)
    }
}

/// A TOML table being read: remembers which keys were used.
pub(crate) struct Tbl<'a> {
    cx: &'a Ctx,
    entries: &'a [(Key, Item)],
    /// Line of the table header (or of the key naming an implicit table).
    pub line: usize,
    /// How messages name this table, e.g. `[camera]`, `material "white"`.
    pub what: String,
}

impl<'a> Tbl<'a> {
    /// Views `item` as a table; `line` is used when the table has no header of its own.
    pub fn new(
        cx: &'a Ctx,
        item: &'a Item,
        line: usize,
        what: impl Into<String>,
    ) -> Result<Self, SceneError> {
        let what = what.into();
        let line = cx.line(&item.span, line);
        match &item.node {
            Node::Table(entries) => Ok(Tbl {
                cx,
                entries,
                line,
                what,
            }),
            other => Err(cx.err(
                line,
                format!("{what} must be a table, found {}", other.type_name()),
            )),
        }
    }

    /// The root table of the document.
    pub fn root(cx: &'a Ctx, entries: &'a [(Key, Item)]) -> Self {
        Tbl {
            cx,
            entries,
            line: 1,
            what: "the scene file".into(),
        }
    }

    /// The same table, named differently in messages.
    pub fn with_what(self, what: impl Into<String>) -> Self {
        Tbl {
            what: what.into(),
            ..self
        }
    }

    /// All entries, in file order.
    pub fn fields(&self) -> impl Iterator<Item = Field<'a>> + '_ {
        self.entries
            .iter()
            .map(move |(key, item)| self.field(key, item))
    }

    fn field(&self, key: &'a Key, item: &'a Item) -> Field<'a> {
        let line = self.cx.line(&key.span, self.line);
        Field {
            cx: self.cx,
            key,
            item,
            line,
            what: self.what.clone(),
        }
    }

    /// The entry `name`, if present.
    pub fn get(&self, name: &str) -> Option<Field<'a>> {
        self.entries
            .iter()
            .find(|(k, _)| k.name == name)
            .map(|(k, i)| self.field(k, i))
    }

    /// The entry `name`; an error at the table's header when missing.
    pub fn req(&self, name: &str) -> Result<Field<'a>, SceneError> {
        self.get(name).ok_or_else(|| {
            self.cx.err(
                self.line,
                format!("{} is missing the required key \"{name}\"", self.what),
            )
        })
    }

    /// Rejects any key not in `allowed`.
    pub fn only(&self, allowed: &[&str]) -> Result<(), SceneError> {
        for (key, _) in self.entries {
            if !allowed.contains(&key.name.as_str()) {
                return Err(self.cx.err(
                    self.cx.line(&key.span, self.line),
                    format!(
                        "unknown key \"{}\" in {}: expected one of {}",
                        key.name,
                        self.what,
                        allowed.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    /// An error at the table's header line.
    pub fn err(&self, message: impl Into<String>) -> SceneError {
        self.cx.err(self.line, message)
    }
}

/// One `key = value` of a table.
pub(crate) struct Field<'a> {
    cx: &'a Ctx,
    key: &'a Key,
    /// The value.
    pub item: &'a Item,
    /// Line of the key.
    pub line: usize,
    what: String,
}

impl<'a> Field<'a> {
    /// The key.
    pub fn name(&self) -> &'a str {
        &self.key.name
    }

    /// An error at the key's line, prefixed with "`key` in `table`".
    pub fn err(&self, message: impl std::fmt::Display) -> SceneError {
        self.err_at(self.line, message)
    }

    /// An error at the line `line` (of an element of this value), prefixed like [`Field::err`].
    pub fn err_at(&self, line: usize, message: impl std::fmt::Display) -> SceneError {
        self.cx.err(
            line,
            format!("{} in {} {message}", self.key.name, self.what),
        )
    }

    /// An error at the key's line whose message is complete as it is (no prefix).
    pub fn err_unprefixed(&self, message: impl Into<String>) -> SceneError {
        self.cx.err(self.line, message)
    }

    fn wrong_type(&self, expected: &str, found: &Node) -> SceneError {
        self.err(format!("must be {expected}, found {}", found.type_name()))
    }

    /// Views the value as a table.
    pub fn table(&self, what: impl Into<String>) -> Result<Tbl<'a>, SceneError> {
        match &self.item.node {
            Node::Table(_) => Tbl::new(self.cx, self.item, self.line, what),
            other => Err(self.wrong_type("a table", other)),
        }
    }

    /// The value as a string.
    pub fn str(&self) -> Result<&'a str, SceneError> {
        match &self.item.node {
            Node::Str(s) => Ok(s),
            other => Err(self.wrong_type("a string", other)),
        }
    }

    /// The value as a boolean.
    pub fn bool(&self) -> Result<bool, SceneError> {
        match &self.item.node {
            Node::Bool(b) => Ok(*b),
            other => Err(self.wrong_type("true or false", other)),
        }
    }

    /// The value as a positive integer that fits `u32`.
    pub fn positive_u32(&self) -> Result<u32, SceneError> {
        match &self.item.node {
            Node::Int(i) if *i > 0 && *i <= i64::from(u32::MAX) => Ok(*i as u32),
            Node::Int(i) => Err(self.err(format!("must be a positive integer (got {i})"))),
            other => Err(self.wrong_type("a positive integer", other)),
        }
    }

    /// The value as a finite number (integers accepted).
    pub fn f32(&self) -> Result<f32, SceneError> {
        number(&self.item.node).map_err(|e| self.err(e))
    }

    /// The value as an array of items.
    pub fn array(&self, expected: &str) -> Result<&'a [Item], SceneError> {
        match &self.item.node {
            Node::Array(items) => Ok(items),
            other => Err(self.wrong_type(expected, other)),
        }
    }

    /// The value as `[x, y, z]` of finite numbers.
    pub fn vec3(&self) -> Result<Vec3, SceneError> {
        vec3(&self.item.node).map_err(|e| self.err(e))
    }

    /// Line of an element of this (array) value.
    pub fn line_of(&self, item: &Item) -> usize {
        self.cx.line(&item.span, self.line)
    }
}

/// A finite number that fits `f32`, from an integer or a float; the error completes the
/// sentence "`key` in `table` ...".
fn number(node: &Node) -> Result<f32, String> {
    let v = match node {
        Node::Int(i) => *i as f64,
        Node::Float(f) => *f,
        other => return Err(format!("must be a number, found {}", other.type_name())),
    };
    if !v.is_finite() {
        return Err(format!("must be a finite number (got {v})"));
    }
    if v.abs() > f64::from(f32::MAX) {
        return Err(format!("is out of range for 32-bit floats (got {v:e})"));
    }
    Ok(v as f32)
}

/// `[x, y, z]` of finite numbers; the error completes "`key` in `table` ...".
pub(crate) fn vec3(node: &Node) -> Result<Vec3, String> {
    const EXPECTED: &str = "must be an array of 3 numbers [x, y, z]";
    let Node::Array(items) = node else {
        return Err(format!("{EXPECTED}, found {}", node.type_name()));
    };
    if items.len() != 3 {
        return Err(format!("{EXPECTED}, found {} elements", items.len()));
    }
    let mut out = [0.0f32; 3];
    for (o, item) in out.iter_mut().zip(items) {
        *o = number(&item.node).map_err(|e| format!("{EXPECTED}: an element {e}"))?;
    }
    Ok(Vec3::from_array(out))
}
