//! URDF names made the spec's identifiers, and the one scope they are given out in.

use std::collections::{HashMap, HashSet};

/// Rust keywords and the spec's function names: a name of the spec can be none of them.
const RESERVED: &[&str] = &[
    "as", "break", "const", "continue", "crate", "else", "enum", "extern", "false", "fn", "for",
    "if", "impl", "in", "let", "loop", "match", "mod", "move", "mut", "pub", "ref", "return",
    "self", "Self", "static", "struct", "super", "trait", "true", "type", "unsafe", "use", "where",
    "while", "async", "await", "dyn", "abstract", "become", "box", "do", "final", "macro",
    "override", "priv", "typeof", "unsized", "virtual", "yield", "try", "gen", "union", "sin",
    "cos", "tan", "sqrt", "exp", "ln", "pow", "powi", "base",
];

/// Longest identifier made of a URDF name, bytes: the names made from it (`o_`, `R_`,
/// `Omega_`, `_unalign`, a `_2` suffix, …) then stay within the spec's 64-byte limit
/// (`flebot_model_spec::limits::MAX_TOKEN_BYTES`); a longer name is cut (the URDF name is
/// kept in the spec's comments and sources, and the scope makes the cut names distinct).
pub const MAX_IDENTIFIER_BYTES: usize = 36;

/// A URDF name made an identifier of the spec: letters, digits and `_`, not starting with a
/// digit, not a keyword (a `_` is appended), at most [`MAX_IDENTIFIER_BYTES`].
pub fn identifier(raw: &str) -> String {
    let mut s: String = raw
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .take(MAX_IDENTIFIER_BYTES)
        .collect();
    if s.is_empty() || s == "_" {
        s = "unnamed".into();
    }
    if s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert_str(0, "n_");
    }
    if RESERVED.contains(&s.as_str()) {
        s.push('_');
    }
    s
}

/// The names given out so far (one scope: coordinates, parameters, frames and their `o_`,
/// `R_` definitions).
#[derive(Default)]
pub struct Namer {
    used: HashSet<String>,
    /// Per base, the first suffix not yet tried: names are only ever added, so a suffix
    /// found taken stays taken, and many names that sanitise alike cost linear time, not
    /// quadratic.
    next: HashMap<(String, bool), usize>,
}

impl Namer {
    /// `base`, or `base_2`, `base_3`, … when taken; with `frame`, also `o_<name>`, `R_<name>`.
    pub fn take(&mut self, base: &str, frame: bool) -> String {
        let free = |n: &str, used: &HashSet<String>| {
            !used.contains(n)
                && !(frame
                    && (used.contains(&format!("o_{n}")) || used.contains(&format!("R_{n}"))))
        };
        let mut name = base.to_string();
        if !free(&name, &self.used) {
            let key = (base.to_string(), frame);
            let mut k = self.next.get(&key).copied().unwrap_or(2);
            name = format!("{base}_{k}");
            while !free(&name, &self.used) {
                k += 1;
                name = format!("{base}_{k}");
            }
            self.next.insert(key, k + 1);
        }
        if frame {
            self.used.insert(format!("o_{name}"));
            self.used.insert(format!("R_{name}"));
        }
        self.used.insert(name.clone());
        name
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers_and_scope() {
        assert_eq!(
            identifier("base_link-base_fixed_joint"),
            "base_link_base_fixed_joint"
        );
        assert_eq!(identifier("1st"), "n_1st");
        assert_eq!(identifier("fn"), "fn_");
        assert_eq!(identifier(""), "unnamed");
        let mut n = Namer::default();
        assert_eq!(n.take("j1", true), "j1");
        assert_eq!(n.take("j1", false), "j1_2");
        assert_eq!(n.take("o_j1", false), "o_j1_2");
    }
}
