//! `//` comments in generated code. `prettyplease` formats a syntax tree, and a syntax tree has
//! no comments; so emission writes a marker where a comment belongs, [`comment`]: a statement
//! (or an item) `__flebot_comment!("text");` on a line of its own, and [`render`] turns every
//! marker line of the formatted text into `// text` at the same indentation. A marker that
//! [`render`] did not replace names a macro that does not exist: the module does not compile,
//! so a comment is never lost silently.

use proc_macro2::TokenStream;
use quote::{format_ident, quote};

/// The name of the marker macro (no spec name gives a local, a field or an item of this name:
/// those are prefixed or are the spec's own names, which cannot start with two underscores and
/// `flebot_comment` at once by accident of this module).
pub const MARKER: &str = "__flebot_comment";

/// The marker of a `// text` line: a statement where statements go, an item where items go.
/// The text is kept to one printable line (control characters, a newline included, are
/// written as escapes, so that a comment cannot end early and inject code).
pub fn comment(text: &str) -> TokenStream {
    let text = one_line(text);
    let m = format_ident!("{}", MARKER);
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

/// The formatted text with each marker replaced by its comment line (every other line as it
/// was). A marker is one line, or, when `prettyplease` breaks a long one, the lines from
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
        match marker_text(&marker) {
            Some(text) => {
                out.push_str(indent);
                out.push_str("// ");
                out.push_str(&text);
                out.push('\n');
            }
            None => out.push_str(&raw),
        }
    }
    out
}

/// The text of a marker statement `__flebot_comment!("text");` (its lines joined), or `None`
/// for anything else.
fn marker_text(marker: &str) -> Option<String> {
    let args = marker
        .strip_prefix(MARKER)?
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
    fn other_lines_are_untouched() {
        let src = "let s = \"__flebot_comment!(\\\"x\\\");\";\n__flebot_comment!(x);\n";
        assert_eq!(render(src), src);
    }
}
