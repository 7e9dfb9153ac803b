//! The warnings of one MGF load, grouped by kind: every warning is counted, the first few of
//! each kind are kept with their file and line, and the rest are only counted.
//!
//! Invariants: kinds appear in the order of their first warning; `count >= first.len()`;
//! `first.len() <= shown(kind)`.

/// Warnings of one kind kept with their text; the others of that kind are counted only.
pub const SHOWN_PER_KIND: usize = 5;

/// How many warnings of `kind` are kept. Unknown entities are reported once, as the parser
/// library's `mg_defuhand` does ("prints an error message on the first unknown entity and
/// keeps a count from then on").
fn shown(kind: &str) -> usize {
    if kind == "unknown" {
        1
    } else {
        SHOWN_PER_KIND
    }
}

/// One kind of warning: how many there were and the first few (each `file:line: message`).
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct WarningKind {
    /// Short name of the kind (`unknown`, `negative scale`, `chromaticity y = 0`, `nonplanar`, `degenerate`, ...).
    pub kind: String,
    /// Every warning of this kind.
    pub count: usize,
    /// The first few, in the order they were found.
    pub first: Vec<String>,
}

/// The warnings of one load (see the module doc).
#[derive(Clone, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct WarningSummary {
    /// One entry per kind, in the order of their first warning.
    pub kinds: Vec<WarningKind>,
}

impl WarningSummary {
    /// Counts a warning and keeps its text if it is among the first few of its kind.
    pub fn push(&mut self, kind: &str, msg: String) {
        let i = match self.kinds.iter().position(|k| k.kind == kind) {
            Some(i) => i,
            None => {
                self.kinds.push(WarningKind {
                    kind: kind.to_owned(),
                    ..WarningKind::default()
                });
                self.kinds.len() - 1
            }
        };
        let k = &mut self.kinds[i];
        k.count += 1;
        // An array (`xf -a`) replays its entities: one bad line would fill the kept slots
        // with the same text. Count every instance, show each place once.
        if k.first.len() < shown(kind) && !k.first.contains(&msg) {
            k.first.push(msg);
        }
    }

    /// All warnings, of every kind.
    pub fn total(&self) -> usize {
        self.kinds.iter().map(|k| k.count).sum()
    }

    /// The warnings of one kind (0 if there were none).
    pub fn count(&self, kind: &str) -> usize {
        self.kinds
            .iter()
            .find(|k| k.kind == kind)
            .map_or(0, |k| k.count)
    }

    /// The counts by kind, e.g. `nonplanar 12, unknown 3` (empty when there are none).
    pub fn counts(&self) -> String {
        self.kinds
            .iter()
            .map(|k| format!("{} {}", k.kind, k.count))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The warnings as lines for a user: per kind, the first few, then one line with the count
    /// of the others.
    pub fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        for k in &self.kinds {
            out.extend(k.first.iter().cloned());
            let more = k.count - k.first.len();
            if more > 0 {
                let hint = if k.kind == "unknown" {
                    "; strict mode (--strict, or strict = true in [[import]]) makes them errors"
                } else {
                    ""
                };
                out.push(format!(
                    "... and {more} more \"{}\" warning(s), {} in all{hint}",
                    k.kind, k.count
                ));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grouped_counted_and_capped() {
        let mut w = WarningSummary::default();
        for i in 0..8 {
            w.push("nonplanar", format!("f:{i}: n"));
        }
        w.push("unknown", "f:1: u".into());
        w.push("unknown", "f:2: u".into());
        assert_eq!(w.total(), 10);
        assert_eq!(w.count("unknown"), 2);
        assert_eq!(w.counts(), "nonplanar 8, unknown 2");
        let lines = w.lines();
        assert_eq!(lines.len(), SHOWN_PER_KIND + 1 + 1 + 1);
        assert_eq!(lines[0], "f:0: n");
        assert!(lines[SHOWN_PER_KIND].contains("3 more \"nonplanar\""));
        assert_eq!(lines[SHOWN_PER_KIND + 1], "f:1: u");
        assert!(lines[SHOWN_PER_KIND + 2].contains("1 more \"unknown\""));
    }
}
