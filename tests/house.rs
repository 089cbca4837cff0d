//! The house rules of the tree, over every hand-written `.rs` file (generated code and golden
//! files, which are not hand-written, are left out):
//! - issue 10's "one function per job": no function is longer than `LIMIT` lines (parsed with
//!   syn; a function's length is the lines of its item, from its first attribute or doc line to
//!   its closing brace; `FLEBOT_FN_REPORT=N` prints the N longest);
//! - issue 27's layout: no file is longer than `FILE_LIMIT` lines without a line
//!   `This file is long: …` in its leading comments saying why, and no two modules of a crate
//!   import each other (nor any longer cycle of imports).

use std::path::{Path, PathBuf};
use syn::spanned::Spanned;
use syn::visit::Visit;

const LIMIT: usize = 120;

struct Lengths<'a> {
    file: &'a str,
    found: Vec<(usize, String)>,
}

impl Lengths<'_> {
    fn record(&mut self, name: &syn::Ident, span: proc_macro2::Span) {
        let lines = span.end().line + 1 - span.start().line;
        let at = format!("{}:{} {}", self.file, span.start().line, name);
        self.found.push((lines, at));
    }
}

impl<'ast> Visit<'ast> for Lengths<'_> {
    fn visit_item_fn(&mut self, f: &'ast syn::ItemFn) {
        self.record(&f.sig.ident, f.span());
        syn::visit::visit_item_fn(self, f);
    }
    fn visit_impl_item_fn(&mut self, f: &'ast syn::ImplItemFn) {
        self.record(&f.sig.ident, f.span());
        syn::visit::visit_impl_item_fn(self, f);
    }
    fn visit_trait_item_fn(&mut self, f: &'ast syn::TraitItemFn) {
        if f.default.is_some() {
            self.record(&f.sig.ident, f.span());
        }
        syn::visit::visit_trait_item_fn(self, f);
    }
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if path.is_dir() {
            // Build output, fuzzing state, and checked-in generated code (golden files).
            if !matches!(
                name.as_str(),
                "target" | "corpus" | "artifacts" | "golden" | ".git"
            ) {
                rust_files(&path, out);
            }
        } else if name.ends_with(".rs") {
            out.push(path);
        }
    }
}

#[test]
fn no_hand_written_function_is_longer_than_the_limit() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = hand_written(root);
    assert!(files.len() > 50, "found only {} files", files.len());
    let mut all = Vec::new();
    for path in &files {
        let text = std::fs::read_to_string(path).unwrap();
        let rel = path
            .strip_prefix(root)
            .unwrap()
            .to_string_lossy()
            .into_owned();
        let file = syn::parse_file(&text).unwrap_or_else(|e| panic!("{rel}: {e}"));
        let mut v = Lengths {
            file: &rel,
            found: Vec::new(),
        };
        v.visit_file(&file);
        all.extend(v.found);
    }
    all.sort_by(|a, b| b.0.cmp(&a.0).then_with(|| a.1.cmp(&b.1)));
    if let Some(n) = std::env::var("FLEBOT_FN_REPORT")
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
    {
        for (lines, at) in all.iter().take(n) {
            println!("{lines:5} {at}");
        }
    }
    let long: Vec<_> = all.iter().filter(|(l, _)| *l > LIMIT).collect();
    assert!(
        long.is_empty(),
        "{} functions are longer than {LIMIT} lines (longest first):\n{}",
        long.len(),
        long.iter()
            .map(|(l, at)| format!("{l:5} {at}"))
            .collect::<Vec<_>>()
            .join("\n")
    );
}

/// The hand-written `.rs` files of the tree (no build output, fuzzing state or golden files).
fn hand_written(root: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    rust_files(root, &mut files);
    files.sort();
    files
}

/// Where a file says why it is long: a line of its leading comments that starts with this.
const LONG_REASON: &str = "This file is long:";

/// Longest hand-written file without a reason at its top, lines.
const FILE_LIMIT: usize = 600;

#[test]
fn no_hand_written_file_is_long_without_a_reason_at_its_top() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut long = Vec::new();
    for path in hand_written(root) {
        let text = std::fs::read_to_string(&path).unwrap();
        let lines = text.lines().count();
        if lines <= FILE_LIMIT {
            continue;
        }
        let reason = text
            .lines()
            .take_while(|l| l.trim_start().starts_with("//") || l.trim().is_empty())
            .any(|l| {
                l.trim_start()
                    .trim_start_matches('/')
                    .trim_start_matches('!')
                    .trim_start()
                    .starts_with(LONG_REASON)
            });
        if !reason {
            let rel = path.strip_prefix(root).unwrap().display().to_string();
            long.push(format!("{lines:5} {rel}"));
        }
    }
    assert!(
        long.is_empty(),
        "files over {FILE_LIMIT} lines without a line `{LONG_REASON} …` in their leading \
         comments:\n{}",
        long.join("\n")
    );
}

/// The module of each source file of a crate (`src/a/b.rs` and `src/a/b/mod.rs` are `a::b`;
/// `lib.rs`, `main.rs` the root, ``).
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts.join("::")
}

/// `text` without its comments (line comments and doc comments; no block comments in this
/// tree) and string literals.
fn code_only(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let mut in_str = false;
        let mut prev = ' ';
        let mut kept = String::new();
        let chars: Vec<char> = line.chars().collect();
        let mut i = 0;
        while i < chars.len() {
            let c = chars[i];
            if !in_str && c == '/' && chars.get(i + 1) == Some(&'/') {
                break;
            }
            if c == '"' && prev != '\\' {
                in_str = !in_str;
            } else if !in_str {
                kept.push(c);
            }
            prev = c;
            i += 1;
        }
        out.push_str(&kept);
        out.push('\n');
    }
    out
}

/// Every module a crate's module names by a path (`crate::a::b::…`, `super::b::…`), to the
/// longest prefix that is a module of the crate: the imports between modules. An item reached
/// through a module's re-export (`crate::Item`, `super::Item`) is the surface of that module
/// and does not count; nor does a parent or a child.
fn module_imports(src: &Path) -> Vec<(String, String)> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    let modules: Vec<(String, PathBuf)> = files
        .iter()
        .map(|f| (module_of(src, f), f.clone()))
        .collect();
    let known: std::collections::BTreeSet<&str> = modules.iter().map(|(m, _)| m.as_str()).collect();
    let mut edges = Vec::new();
    for (m, f) in &modules {
        let code = code_only(&std::fs::read_to_string(f).unwrap());
        let parent = m.rsplit_once("::").map_or("", |(p, _)| p).to_string();
        for (anchor, base) in [("crate::", String::new()), ("super::", parent.clone())] {
            for (at, _) in code.match_indices(anchor) {
                let before = code[..at].chars().last().unwrap_or(' ');
                if before.is_alphanumeric() || before == '_' || before == ':' {
                    continue;
                }
                let rest = &code[at + anchor.len()..];
                // The path's segments; a last one that is called (`crate::derive(…)`) or
                // a macro is an item, not a module.
                let mut path: Vec<&str> = Vec::new();
                let mut rest = rest;
                loop {
                    let end = rest
                        .find(|c: char| !(c.is_alphanumeric() || c == '_'))
                        .unwrap_or(rest.len());
                    if end == 0 {
                        break;
                    }
                    path.push(&rest[..end]);
                    match rest[end..].strip_prefix("::") {
                        Some(r) => rest = r,
                        None => {
                            if rest[end..].starts_with(['(', '!']) {
                                path.pop();
                            }
                            break;
                        }
                    }
                }
                let mut target = None;
                for n in (1..=path.len()).rev() {
                    let mut t = base.clone();
                    for seg in &path[..n] {
                        if !t.is_empty() {
                            t.push_str("::");
                        }
                        t.push_str(seg);
                    }
                    if known.contains(t.as_str()) {
                        target = Some(t);
                        break;
                    }
                }
                let Some(t) = target else { continue };
                let related = t == *m
                    || m.starts_with(&format!("{t}::"))
                    || t.starts_with(&format!("{m}::"))
                    || (m.is_empty() || t.is_empty());
                if !related {
                    edges.push((m.clone(), t));
                }
            }
        }
    }
    edges.sort();
    edges.dedup();
    edges
}

#[test]
fn no_two_modules_import_each_other() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let crates = [
        "contract/src",
        "model-spec/src",
        "codegen/src",
        "runtime/src",
        "models/src",
        "audit/src",
        "sim/src",
        "src",
    ];
    let mut cycles = Vec::new();
    let mut n_edges = 0;
    for c in crates {
        let src = root.join(c);
        if !src.is_dir() {
            continue;
        }
        let edges = module_imports(&src);
        n_edges += edges.len();
        // Any cycle, not only pairs: a depth-first search over the import graph.
        let nodes: std::collections::BTreeSet<&str> = edges
            .iter()
            .flat_map(|(a, b)| [a.as_str(), b.as_str()])
            .collect();
        for start in &nodes {
            let mut stack = vec![(start.to_string(), vec![start.to_string()])];
            while let Some((at, path)) = stack.pop() {
                for (_, next) in edges.iter().filter(|(a, _)| *a == at) {
                    if next == start {
                        let mut cycle = path.clone();
                        cycle.push(next.clone());
                        // Each cycle once: from its smallest module.
                        if path.iter().all(|p| p.as_str() >= *start) {
                            cycles.push(format!("{c}: {}", cycle.join(" -> ")));
                        }
                    } else if !path.contains(next) && path.len() < 12 {
                        let mut p = path.clone();
                        p.push(next.clone());
                        stack.push((next.clone(), p));
                    }
                }
            }
        }
    }
    assert!(n_edges > 20, "found only {n_edges} imports between modules");
    assert!(
        cycles.is_empty(),
        "modules that import each other:\n{}",
        cycles.join("\n")
    );
}
