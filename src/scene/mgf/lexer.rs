//! Splitting MGF text into entities: one entity per logical line.
//!
//! A backslash immediately before a newline joins the next physical line (it counts as a
//! space). A logical line whose first word starts with `#` is a comment. Words are separated by
//! any ASCII white space; nothing is quoted in MGF.

/// One entity: its keyword and arguments, and the (1-based) physical line it starts on.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Entity {
    /// First physical line of the entity (continued lines report where they began).
    pub line: usize,
    /// The keyword followed by the arguments; never empty.
    pub words: Vec<String>,
}

impl Entity {
    /// The keyword.
    pub fn keyword(&self) -> &str {
        &self.words[0]
    }

    /// The arguments after the keyword.
    pub fn args(&self) -> &[String] {
        &self.words[1..]
    }
}

/// Splits a whole file into entities, dropping blank lines and comments.
pub(super) fn tokenize(text: &str) -> Vec<Entity> {
    let mut out = Vec::new();
    let mut pending = String::new();
    let mut start_line = 0usize;
    let mut continuing = false;
    for (i, raw) in text.split('\n').enumerate() {
        // Tolerate DOS line ends: "\r\n" must not hide a continuation backslash.
        let line = raw.strip_suffix('\r').unwrap_or(raw);
        if !continuing {
            start_line = i + 1;
            pending.clear();
        }
        if let Some(body) = line.strip_suffix('\\') {
            pending.push_str(body);
            pending.push(' ');
            continuing = true;
            continue;
        }
        pending.push_str(line);
        continuing = false;
        push_entity(&mut out, &pending, start_line);
    }
    if continuing {
        // A backslash on the last line of the file: the entity simply ends there.
        push_entity(&mut out, &pending, start_line);
    }
    out
}

fn push_entity(out: &mut Vec<Entity>, text: &str, line: usize) {
    let words: Vec<String> = text.split_ascii_whitespace().map(str::to_owned).collect();
    match words.first() {
        None => {}
        // The spec wants a space after '#', but "#comment" is common in real files and can
        // only mean a comment.
        Some(w) if w.starts_with('#') => {}
        Some(_) => out.push(Entity { line, words }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn continuation_comments_and_line_numbers() {
        let text = "# c\n\nv a =\n\tp 1 2 \\\n 3\n#x \\\n still comment\nf a b c\r\n";
        let e = tokenize(text);
        assert_eq!(e.len(), 3);
        assert_eq!(e[0].line, 3);
        assert_eq!(e[0].words, ["v", "a", "="]);
        assert_eq!(e[1].line, 4);
        assert_eq!(e[1].words, ["p", "1", "2", "3"]);
        assert_eq!(e[2].line, 8);
        assert_eq!(e[2].words, ["f", "a", "b", "c"]);
    }

    #[test]
    fn trailing_backslash_at_eof() {
        let e = tokenize("sph a 1 \\");
        assert_eq!(e.len(), 1);
        assert_eq!(e[0].words, ["sph", "a", "1"]);
    }
}
