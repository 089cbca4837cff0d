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
    if let Some(why) = not_urdf(text) {
        return Err(malformed(why));
    }
    let robot = urdf_rs::read_from_string(text).map_err(|e| {
        // The reader's message names no element, attribute or line: a scan of the numbers
        // does, when one of them is what it stumbled on.
        malformed(bad_number(text).unwrap_or_else(|| e.to_string()))
    })?;
    // The reader takes `inf`, `nan` and `1e999` for numbers: the kinematics and the inertias
    // must be finite (found by the fuzz target urdf_import: an infinite rpy of a fixed joint
    // off the chain made a branch's centre of mass NaN).
    if let Some(why) = non_finite_number(text) {
        return Err(malformed(why));
    }
    Ok(Urdf {
        name: name.to_string(),
        robot,
        text: text.to_string(),
    })
}

/// The root element's name and the text's first bytes after it, skipping the XML
/// declaration, comments, processing instructions and the doctype.
fn root_element(text: &str) -> Option<(&str, usize)> {
    let mut rest = text.trim_start_matches('\u{feff}');
    let base = text.len() - rest.len();
    loop {
        rest = rest.trim_start();
        if let Some(r) = rest.strip_prefix("<!--") {
            rest = &r[r.find("-->")? + 3..];
        } else if rest.starts_with("<?") || rest.starts_with("<!") {
            rest = &rest[rest.find('>')? + 1..];
        } else if let Some(r) = rest.strip_prefix('<') {
            let end = r
                .find(|c: char| c.is_whitespace() || c == '>' || c == '/')
                .unwrap_or(r.len());
            return Some((&r[..end], base + (text.len() - base - r.len())));
        } else {
            return None;
        }
    }
}

/// Why the text is not a URDF the reader can take, when its root says so: an unexpanded
/// xacro file, or another XML document.
fn not_urdf(text: &str) -> Option<String> {
    // Expanded URDFs keep the namespace declaration: only its elements mark a xacro file.
    let xacro = text.contains("<xacro:");
    match root_element(text) {
        None if text.trim().is_empty() => {
            Some("the file is empty: a URDF is a <robot> element".into())
        }
        None => Some("no XML element: a URDF is a <robot> element".into()),
        Some(("robot", _)) if xacro => Some(
            "an unexpanded xacro file (it has <xacro:...> elements): expand it \
             first, `xacro FILE.urdf.xacro > FILE.urdf`, and import that"
                .into(),
        ),
        Some(("robot", _)) => None,
        Some((root, at)) => Some(format!(
            "line {}: the root element is <{root}>, not <robot>: not a URDF{}",
            line_at(text, at),
            if root == "sdf" {
                " (an SDF file: convert it to URDF first)"
            } else if root.starts_with("xacro") {
                " (a xacro file: expand it first, `xacro FILE > FILE.urdf`)"
            } else {
                ""
            }
        )),
    }
}

fn line_at(text: &str, byte: usize) -> usize {
    text[..byte.min(text.len())].matches('\n').count() + 1
}

/// The numeric attributes of the elements the import reads: element, attribute, how many
/// numbers.
const NUMBERS: &[(&str, &str, usize)] = &[
    ("origin", "xyz", 3),
    ("origin", "rpy", 3),
    ("axis", "xyz", 3),
    ("mass", "value", 1),
    ("inertia", "ixx", 1),
    ("inertia", "ixy", 1),
    ("inertia", "ixz", 1),
    ("inertia", "iyy", 1),
    ("inertia", "iyz", 1),
    ("inertia", "izz", 1),
    ("limit", "lower", 1),
    ("limit", "upper", 1),
    ("limit", "effort", 1),
    ("limit", "velocity", 1),
    ("mimic", "multiplier", 1),
    ("mimic", "offset", 1),
    ("dynamics", "damping", 1),
    ("dynamics", "friction", 1),
    ("box", "size", 3),
    ("cylinder", "radius", 1),
    ("cylinder", "length", 1),
    ("sphere", "radius", 1),
    ("mesh", "scale", 3),
    ("color", "rgba", 4),
];

/// The first numeric attribute (of [`NUMBERS`]) that does not hold its numbers, with its
/// line, element and attribute: `line 12: <origin xyz="0 0">: expected 3 numbers, found 2`.
fn bad_number(text: &str) -> Option<String> {
    let mut from = 0;
    while let Some(k) = text[from..].find('<') {
        let start = from + k;
        from = start + 1;
        let rest = &text[start + 1..];
        let name_end = rest
            .find(|c: char| c.is_whitespace() || c == '>' || c == '/')
            .unwrap_or(rest.len());
        let element = &rest[..name_end];
        if !NUMBERS.iter().any(|(e, _, _)| *e == element) {
            continue;
        }
        let tag = &rest[..rest.find('>').unwrap_or(rest.len())];
        for &(e, attr, n) in NUMBERS.iter().filter(|(e, _, _)| *e == element) {
            let Some(value) = attribute(tag, attr) else {
                continue;
            };
            let parts: Vec<&str> = value.split_whitespace().collect();
            let where_ = format!("line {}: <{e} {attr}=\"{value}\">", line_at(text, start));
            if parts.len() != n {
                return Some(format!(
                    "{where_}: expected {n} number{}, found {}",
                    if n == 1 { "" } else { "s" },
                    parts.len()
                ));
            }
            if let Some(p) = parts.iter().find(|p| p.parse::<f64>().is_err()) {
                return Some(format!("{where_}: `{p}` is not a number"));
            }
        }
    }
    None
}

/// The elements whose numbers must be finite (a limit may be infinite: the import treats it as
/// none).
const FINITE: &[&str] = &["origin", "axis", "mass", "inertia", "mimic"];

/// The first number of an element of [`FINITE`] that is not finite, with its line, element and
/// attribute: `line 12: <origin rpy="0 inf 0">: `inf` is not a finite number`.
fn non_finite_number(text: &str) -> Option<String> {
    let mut from = 0;
    while let Some(k) = text[from..].find('<') {
        let start = from + k;
        from = start + 1;
        let rest = &text[start + 1..];
        let Some(&element) = FINITE.iter().find(|e| {
            rest.strip_prefix(**e)
                .is_some_and(|r| r.starts_with(|c: char| c.is_whitespace() || c == '/' || c == '>'))
        }) else {
            continue;
        };
        let tag = &rest[..rest.find('>').unwrap_or(rest.len())];
        for &(_, attr, _) in NUMBERS.iter().filter(|(e, _, _)| *e == element) {
            let Some(value) = attribute(tag, attr) else {
                continue;
            };
            let bad = value
                .split_whitespace()
                .find(|p| p.parse::<f64>().is_ok_and(|x| !x.is_finite()));
            if let Some(p) = bad {
                return Some(format!(
                    "line {}: <{element} {attr}=\"{value}\">: `{p}` is not a finite number",
                    line_at(text, start)
                ));
            }
        }
    }
    None
}

/// The value of `name="…"` (or `'…'`) in a start tag's text.
fn attribute<'t>(tag: &'t str, name: &str) -> Option<&'t str> {
    let mut from = 0;
    while let Some(k) = tag[from..].find(name) {
        let at = from + k;
        from = at + name.len();
        let before_ok = tag[..at].ends_with(|c: char| c.is_whitespace());
        let after = tag[from..].trim_start();
        let Some(after) = after.strip_prefix('=') else {
            continue;
        };
        let after = after.trim_start();
        let Some(q) = after.chars().next().filter(|c| *c == '"' || *c == '\'') else {
            continue;
        };
        if !before_ok {
            continue;
        }
        let body = &after[1..];
        return body.find(q).map(|e| &body[..e]);
    }
    None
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
