//! `//` comments in generated code. `prettyplease` formats a syntax tree, and a syntax tree has
//! no comments; so emission writes a marker where a comment belongs: [`comment`], a statement
//! (or an item) `__flebot_comment!("text");` on a line of its own, which [`render`] turns into
//! `// text` at the same indentation, or [`trailing`], `__flebot_comment_end!("text");` after a
//! statement, which [`render`] turns into ` // text` at the end of the line before it (the
//! `// M22(3,2)` of an output entry). A marker that [`render`] did not replace names a macro
//! that does not exist: the module does not compile, so a comment is never lost silently.

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

/// The name of the marker macro (no spec name gives a local, a field or an item of this name:
/// those are prefixed or are the spec's own names, which cannot start with two underscores and
/// `flebot_comment` at once by accident of this module).
pub const MARKER: &str = "__flebot_comment";

/// The name of the trailing marker's macro ([`MARKER`] with `_end`).
pub const TRAILING_MARKER: &str = "__flebot_comment_end";

/// The marker of a `// text` line: a statement where statements go, an item where items go.
/// The text is kept to one printable line (control characters, a newline included, are
/// written as escapes, so that a comment cannot end early and inject code).
pub fn comment(text: &str) -> TokenStream {
    let text = one_line(text);
    let m = format_ident!("{}", MARKER);
    quote!(#m!(#text);)
}

/// The marker of a ` // text` at the end of the line before it (after the statement that
/// precedes it in the token stream); one printable line, as [`comment`].
pub fn trailing(text: &str) -> TokenStream {
    let text = one_line(text);
    let m = format_ident!("{}", TRAILING_MARKER);
    quote!(#m!(#text);)
}

/// `s` with its control characters escaped: one line of printable text.
pub fn one_line(s: &str) -> String {
    s.chars()
        .flat_map(|c| {
            if c.is_control() {
                c.escape_default().collect::<Vec<_>>()
            } else {
                vec![c]
            }
        })
        .collect()
}

/// The formatted text with each marker replaced by its comment (every other line as it was):
/// a [`comment`] by a line of its own, a [`trailing`] marker by ` // text` at the end of the
/// line before. A marker is one line, or, when `prettyplease` breaks a long one, the lines from
/// `__flebot_comment!(` to `);`.
pub fn render(formatted: &str) -> String {
    let mut out = String::with_capacity(formatted.len());
    let mut lines = formatted.split_inclusive('\n');
    while let Some(line) = lines.next() {
        let trimmed = line.trim_start();
        if !trimmed.starts_with(MARKER) {
            out.push_str(line);
            continue;
        }
        let indent = &line[..line.len() - trimmed.len()];
        let mut marker = trimmed.trim_end().to_string();
        let mut raw = line.to_string();
        while !marker.ends_with(';') {
            let Some(next) = lines.next() else { break };
            marker.push_str(next.trim());
            raw.push_str(next);
        }
        let trailing = marker_text(&marker, TRAILING_MARKER);
        match (trailing, marker_text(&marker, MARKER)) {
            (Some(text), _) if out.ends_with('\n') => {
                out.pop();
                out.push_str(" // ");
                out.push_str(&text);
                out.push('\n');
            }
            (None, Some(text)) => {
                out.push_str(indent);
                out.push_str("// ");
                out.push_str(&text);
                out.push('\n');
            }
            _ => out.push_str(&raw),
        }
    }
    out
}

/// The text of a marker statement `NAME!("text");` (its lines joined) of the macro `name`, or
/// `None` for anything else.
fn marker_text(marker: &str, name: &str) -> Option<String> {
    let args = marker
        .strip_prefix(name)?
        .trim_start()
        .strip_prefix('!')?
        .trim_start()
        .strip_prefix('(')?
        .strip_suffix(';')?
        .trim_end()
        .strip_suffix(')')?;
    let lit: syn::LitStr = syn::parse_str(args.trim()).ok()?;
    Some(lit.value())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn format(tokens: TokenStream) -> String {
        let file: syn::File = syn::parse2(tokens).unwrap();
        render(&prettyplease::unparse(&file))
    }

    #[test]
    fn markers_become_comments_in_statements_and_items() {
        let a = comment("D10 (flebot2.toml:74)");
        let b = comment("an item");
        let text = format(quote! {
            #b
            fn f(x: f64) -> f64 {
                #a
                let d_D10 = x * 2.0;
                d_D10
            }
        });
        assert_eq!(
            text,
            "// an item\nfn f(x: f64) -> f64 {\n    // D10 (flebot2.toml:74)\n    let d_D10 = x * 2.0;\n    d_D10\n}\n"
        );
    }

    #[test]
    fn long_and_hostile_texts_stay_one_comment_line() {
        let long = "x".repeat(300);
        let hostile = "a\nlet injected = 1; \"quoted\" \\ back";
        let (a, b) = (comment(&long), comment(hostile));
        let text = format(quote! {
            fn f() {
                #a
                #b
                let y = 1.0;
            }
        });
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[1], format!("    // {long}"));
        assert_eq!(
            lines[2], "    // a\\nlet injected = 1; \"quoted\" \\ back",
            "{text}"
        );
        assert!(!text.contains(MARKER), "{text}");
        assert_eq!(lines.len(), 5, "{text}");
    }

    #[test]
    fn trailing_markers_end_the_line_before() {
        let (a, b) = (trailing("M22(3,2)"), trailing("x\ny"));
        let text = format(quote! {
            fn f(m: &mut [f64; 2]) {
                m[0] = 1.0;
                #a
                m[1] = 2.0;
                #b
            }
        });
        assert_eq!(
            text,
            "fn f(m: &mut [f64; 2]) {\n    m[0] = 1.0; // M22(3,2)\n    m[1] = 2.0; // x\\ny\n}\n"
        );
    }

    #[test]
    fn other_lines_are_untouched() {
        let src = "let s = \"__flebot_comment!(\\\"x\\\");\";\n__flebot_comment!(x);\n";
        assert_eq!(render(src), src);
    }
}
