//! Reading a URDF: bounded in size and nesting before any recursive reader sees it, parsed by
//! `urdf-rs`, and kept with its text so that errors can name the line of an element.

use std::path::Path;

use crate::{At, UrdfError};

/// Largest URDF file read, bytes (checked before it is read to the end).
pub const MAX_URDF_BYTES: u64 = 16 << 20;

/// Deepest element nesting read (a URDF needs 4 or 5): the XML readers behind `urdf-rs`
/// recurse per level, and 200 000 nested elements overflow the stack.
pub const MAX_XML_DEPTH: usize = 64;

/// A parsed URDF, its name in messages, and its text.
#[derive(Clone, Debug)]
pub struct Urdf {
    pub name: String,
    pub robot: urdf_rs::Robot,
    text: String,
}

impl Urdf {
    /// A URDF made from a `Robot` already in memory (no text: errors name no lines).
    pub fn from_robot(name: &str, robot: urdf_rs::Robot) -> Urdf {
        Urdf {
            name: name.to_string(),
            robot,
            text: String::new(),
        }
    }

    /// The 1-based line of the start tag `<kind name="name"`, when the text has it.
    pub fn line_of(&self, kind: &str, name: &str) -> Option<usize> {
        let open = format!("<{kind}");
        let mut from = 0;
        while let Some(k) = self.text[from..].find(&open) {
            let start = from + k;
            let after = start + open.len();
            from = after;
            if !self.text[after..].starts_with(|c: char| c.is_whitespace()) {
                continue;
            }
            let end = self.text[after..]
                .find('>')
                .map_or(self.text.len(), |e| after + e);
            let tag = &self.text[after..end];
            if tag.contains(&format!("name=\"{name}\"")) || tag.contains(&format!("name='{name}'"))
            {
                return Some(self.text[..start].matches('\n').count() + 1);
            }
        }
        None
    }

    /// Where the element `<kind name="name">` is, for an error; `what` describes it
    /// (`joint `j2``).
    pub(crate) fn at(&self, path: &str, kind: &str, name: &str) -> At {
        At {
            path: path.to_string(),
            line: self.line_of(kind, name),
            element: format!("{kind} `{name}`"),
        }
    }
}

/// Read and parse a URDF file (at most [`MAX_URDF_BYTES`]).
pub fn read(path: &Path) -> Result<Urdf, UrdfError> {
    use std::io::Read;
    let name = path.display().to_string();
    let fail = |message: String| UrdfError::Read {
        path: name.clone(),
        message,
    };
    let f = std::fs::File::open(path).map_err(|e| fail(e.to_string()))?;
    let mut bytes = Vec::new();
    f.take(MAX_URDF_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| fail(e.to_string()))?;
    if bytes.len() as u64 > MAX_URDF_BYTES {
        return Err(fail(format!("larger than {} MiB", MAX_URDF_BYTES >> 20)));
    }
    let text = String::from_utf8(bytes).map_err(|e| fail(format!("not UTF-8: {e}")))?;
    parse(&name, &text)
}

/// Parse a URDF document; `name` names it in messages.
pub fn parse(name: &str, text: &str) -> Result<Urdf, UrdfError> {
    let malformed = |message: String| UrdfError::Malformed {
        path: name.to_string(),
        message,
    };
    if let Some(at) = too_deep(text, MAX_XML_DEPTH) {
        return Err(malformed(format!(
            "elements nested deeper than {MAX_XML_DEPTH} levels (at byte {at})"
        )));
    }
    let robot = urdf_rs::read_from_string(text).map_err(|e| malformed(e.to_string()))?;
    Ok(Urdf {
        name: name.to_string(),
        robot,
        text: text.to_string(),
    })
}

/// The byte offset where element nesting first exceeds `max`, if it does. A scan of the
/// tags only (comments, CDATA, declarations and processing instructions skipped, quoted
/// attribute values respected), run before any recursive reader sees the text; malformed
/// XML is left to the reader to report.
fn too_deep(text: &str, max: usize) -> Option<usize> {
    let b = text.as_bytes();
    let (mut i, mut depth) = (0, 0usize);
    let skip_to = |from: usize, end: &str| {
        text[from..]
            .find(end)
            .map_or(b.len(), |k| from + k + end.len())
    };
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &text[i..];
        if rest.starts_with("<!--") {
            i = skip_to(i + 4, "-->");
        } else if rest.starts_with("<![CDATA[") {
            i = skip_to(i + 9, "]]>");
        } else if rest.starts_with("<?") || rest.starts_with("<!") {
            i = skip_to(i + 2, ">");
        } else if rest.starts_with("</") {
            depth = depth.saturating_sub(1);
            i = skip_to(i + 2, ">");
        } else {
            // An opening tag: find its end outside quotes; `/>` closes it at once.
            let mut j = i + 1;
            let mut quote = None;
            while j < b.len() {
                match (quote, b[j]) {
                    (None, q @ (b'"' | b'\'')) => quote = Some(q),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            if !(j > i + 1 && b[j - 1] == b'/') {
                depth += 1;
                if depth > max {
                    return Some(i);
                }
            }
            i = j + 1;
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_of_elements() {
        let text = "<robot name=\"r\">\n  <link name=\"a\"/>\n  <link name=\"b\"/>\n  <joint name=\"j\" \
                    type=\"fixed\">\n    <parent link=\"a\"/>\n    <child link=\"b\"/>\n  </joint>\n</robot>\n";
        let u = parse("t.urdf", text).unwrap();
        assert_eq!(u.line_of("link", "b"), Some(3));
        assert_eq!(u.line_of("joint", "j"), Some(4));
        assert_eq!(u.line_of("joint", "a"), None);
    }

    #[test]
    fn nesting_is_bounded() {
        let deep = format!("<robot>{}{}</robot>", "<a>".repeat(100), "</a>".repeat(100));
        assert!(matches!(
            parse("d", &deep),
            Err(UrdfError::Malformed { .. })
        ));
    }
}
