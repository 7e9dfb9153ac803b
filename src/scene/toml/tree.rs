//! A TOML document as a tree that remembers where every key and value is.
//!
//! `toml` deserialises into any serde type; wrapping a value in `toml::Spanned` records its
//! byte range. `Spanned` itself fails on values the parser gives no range (implicit tables such
//! as `materials` in `[materials.white]`, dotted-key tables), so this module speaks the same
//! serde protocol directly and simply records "no span" for those: every key has a span, every
//! value except implicit tables has one.

use serde::de::{self, Deserialize, Deserializer, MapAccess, SeqAccess, Visitor};
use std::fmt;
use std::ops::Range;

// The serde protocol `toml` uses for `toml::Spanned` (serde_spanned's struct name and fields).
// A test (`spans_are_recorded`) fails if a `toml` upgrade changes it.
const SPANNED_NAME: &str = "$__serde_spanned_private_Spanned";
const SPANNED_START: &str = "$__serde_spanned_private_start";
const SPANNED_END: &str = "$__serde_spanned_private_end";
const SPANNED_VALUE: &str = "$__serde_spanned_private_value";
const SPANNED_FIELDS: &[&str] = &[SPANNED_START, SPANNED_END, SPANNED_VALUE];
// The map key `toml` uses to hand out date-times.
const DATETIME_PREFIX: &str = "$__toml_private_datetime";

/// A table key with its byte range.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Key {
    pub name: String,
    pub span: Option<Range<usize>>,
}

/// A value with its byte range (`None` for implicit tables).
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Item {
    pub node: Node,
    pub span: Option<Range<usize>>,
}

/// A TOML value whose children are [`Item`]s.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Node {
    Bool(bool),
    Int(i64),
    Float(f64),
    Str(String),
    Datetime,
    Array(Vec<Item>),
    Table(Vec<(Key, Item)>),
}

impl Node {
    /// "a number", "a string", ... for error messages.
    pub fn type_name(&self) -> &'static str {
        match self {
            Node::Bool(_) => "a boolean",
            Node::Int(_) => "an integer",
            Node::Float(_) => "a float",
            Node::Str(_) => "a string",
            Node::Datetime => "a date-time",
            Node::Array(_) => "an array",
            Node::Table(_) => "a table",
        }
    }
}

/// A syntax error: `toml`'s message and the byte range it points to.
pub(crate) type SyntaxError = (String, Option<Range<usize>>);

/// Parses a whole document.
pub(crate) fn parse_document(text: &str) -> Result<Vec<(Key, Item)>, SyntaxError> {
    match ::toml::from_str::<Node>(text) {
        Ok(Node::Table(entries)) => Ok(entries),
        Ok(_) => Err(("the document is not a table".into(), None)),
        Err(e) => Err((e.message().trim().to_string(), e.span())),
    }
}

impl<'de> Deserialize<'de> for Key {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_struct(SPANNED_NAME, SPANNED_FIELDS, KeyVisitor)
    }
}

struct KeyVisitor;

impl<'de> Visitor<'de> for KeyVisitor {
    type Value = Key;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a table key")
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<Key, E> {
        Ok(Key {
            name: v.to_string(),
            span: None,
        })
    }

    fn visit_string<E: de::Error>(self, v: String) -> Result<Key, E> {
        Ok(Key {
            name: v,
            span: None,
        })
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Key, A::Error> {
        let (start, end) = read_span_header(&mut map)?;
        let name: String = map.next_value()?;
        Ok(Key {
            name,
            span: Some(start..end),
        })
    }
}

/// Reads `start` and `end` of the spanned protocol and positions `map` at the value.
fn read_span_header<'de, A: MapAccess<'de>>(map: &mut A) -> Result<(usize, usize), A::Error> {
    let mut start = None;
    let mut end = None;
    while let Some(k) = map.next_key::<Key>()? {
        match k.name.as_str() {
            SPANNED_START => start = Some(map.next_value::<usize>()?),
            SPANNED_END => end = Some(map.next_value::<usize>()?),
            SPANNED_VALUE => {
                return match (start, end) {
                    (Some(s), Some(e)) => Ok((s, e)),
                    _ => Err(de::Error::custom("malformed span")),
                }
            }
            other => return Err(de::Error::custom(format!("unexpected span field {other}"))),
        }
    }
    Err(de::Error::custom("span without a value"))
}

impl<'de> Deserialize<'de> for Item {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_struct(SPANNED_NAME, SPANNED_FIELDS, ItemVisitor)
    }
}

/// Visits either the spanned protocol (a map whose first key is `SPANNED_START`) or, when the
/// parser has no span for the value, the plain value.
struct ItemVisitor;

fn plain(node: Node) -> Item {
    Item { node, span: None }
}

impl<'de> Visitor<'de> for ItemVisitor {
    type Value = Item;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a TOML value")
    }

    fn visit_bool<E: de::Error>(self, v: bool) -> Result<Item, E> {
        Ok(plain(Node::Bool(v)))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Item, E> {
        Ok(plain(Node::Int(v)))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Item, E> {
        NodeVisitor.visit_u64(v).map(plain)
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Item, E> {
        Ok(plain(Node::Float(v)))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Item, E> {
        Ok(plain(Node::Str(v.to_string())))
    }
    fn visit_string<E: de::Error>(self, v: String) -> Result<Item, E> {
        Ok(plain(Node::Str(v)))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Item, A::Error> {
        NodeVisitor.visit_seq(seq).map(plain)
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Item, A::Error> {
        let Some(first) = map.next_key::<Key>()? else {
            return Ok(plain(Node::Table(Vec::new())));
        };
        if first.name == SPANNED_START {
            let start: usize = map.next_value()?;
            let mut end = start;
            while let Some(k) = map.next_key::<Key>()? {
                match k.name.as_str() {
                    SPANNED_END => end = map.next_value()?,
                    SPANNED_VALUE => {
                        let node: Node = map.next_value()?;
                        return Ok(Item {
                            node,
                            span: Some(start..end),
                        });
                    }
                    other => {
                        return Err(de::Error::custom(format!("unexpected span field {other}")))
                    }
                }
            }
            Err(de::Error::custom("span without a value"))
        } else {
            read_table(first, map).map(plain)
        }
    }
}

/// Reads a table whose first key has already been taken from `map`.
fn read_table<'de, A: MapAccess<'de>>(first: Key, mut map: A) -> Result<Node, A::Error> {
    if first.name.starts_with(DATETIME_PREFIX) {
        let _: de::IgnoredAny = map.next_value()?;
        return Ok(Node::Datetime);
    }
    let mut entries = vec![(first, map.next_value::<Item>()?)];
    while let Some(k) = map.next_key::<Key>()? {
        let v: Item = map.next_value()?;
        entries.push((k, v));
    }
    Ok(Node::Table(entries))
}

impl<'de> Deserialize<'de> for Node {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(NodeVisitor)
    }
}

struct NodeVisitor;

impl<'de> Visitor<'de> for NodeVisitor {
    type Value = Node;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a TOML value")
    }

    fn visit_bool<E: de::Error>(self, v: bool) -> Result<Node, E> {
        Ok(Node::Bool(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Node, E> {
        Ok(Node::Int(v))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Node, E> {
        i64::try_from(v)
            .map(Node::Int)
            .map_err(|_| E::custom("integer out of range"))
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Node, E> {
        Ok(Node::Float(v))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Node, E> {
        Ok(Node::Str(v.to_string()))
    }
    fn visit_string<E: de::Error>(self, v: String) -> Result<Node, E> {
        Ok(Node::Str(v))
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Node, A::Error> {
        let mut items = Vec::new();
        while let Some(item) = seq.next_element::<Item>()? {
            items.push(item);
        }
        Ok(Node::Array(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Node, A::Error> {
        match map.next_key::<Key>()? {
            None => Ok(Node::Table(Vec::new())),
            Some(first) => read_table(first, map),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn find<'a>(t: &'a [(Key, Item)], name: &str) -> &'a (Key, Item) {
        t.iter().find(|(k, _)| k.name == name).unwrap()
    }

    #[test]
    fn spans_are_recorded() {
        let text = "a = 1\n[t]\nb = [1, 2.5]\n[m.x]\nc = \"s\"\nd = 1979-05-27\n";
        let doc = parse_document(text).unwrap();
        let (ka, ia) = find(&doc, "a");
        assert_eq!(&text[ka.span.clone().unwrap()], "a");
        assert_eq!(ia.node, Node::Int(1));
        assert_eq!(&text[ia.span.clone().unwrap()], "1");
        let (_, t) = find(&doc, "t");
        assert!(text[t.span.clone().unwrap()].starts_with("[t]\n"));
        let Node::Table(t) = &t.node else { panic!() };
        let (kb, ib) = find(t, "b");
        assert_eq!(&text[kb.span.clone().unwrap()], "b");
        let Node::Array(b) = &ib.node else { panic!() };
        assert_eq!(b[1].node, Node::Float(2.5));
        assert_eq!(&text[b[1].span.clone().unwrap()], "2.5");
        // `m` is implicit: no span, but its child has its header's.
        let (km, m) = find(&doc, "m");
        assert!(km.span.is_some());
        assert_eq!(m.span, None);
        let Node::Table(m) = &m.node else { panic!() };
        let (_, x) = find(m, "x");
        assert!(text[x.span.clone().unwrap()].starts_with("[m.x]\n"));
        let Node::Table(x) = &x.node else { panic!() };
        assert_eq!(find(x, "d").1.node, Node::Datetime);
    }

    #[test]
    fn dotted_keys_and_arrays_of_tables() {
        let text = "p.q = 1\n[[o]]\nr = 2\n[[o]]\nr = 3\n";
        let doc = parse_document(text).unwrap();
        let Node::Table(p) = &find(&doc, "p").1.node else {
            panic!()
        };
        assert_eq!(find(p, "q").1.node, Node::Int(1));
        let Node::Array(o) = &find(&doc, "o").1.node else {
            panic!()
        };
        assert!(text[o[1].span.clone().unwrap()].starts_with("[[o]]\nr = 3"));
        assert_eq!(o[1].span.clone().unwrap().start, 20);
    }

    #[test]
    fn syntax_error_has_span() {
        let (msg, span) = parse_document("a = 1\nb = = 2\n").unwrap_err();
        assert!(!msg.is_empty());
        assert!(span.unwrap().start >= 6);
    }
}
