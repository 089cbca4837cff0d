//! Issue 10's "one function per job": no hand-written function in the repository is longer than
//! `LIMIT` lines. Every tracked `.rs` file is parsed with syn (generated code and golden files,
//! which are not hand-written, are left out); a function's length is the lines of its item, from
//! its first attribute or doc line to its closing brace. `FLEBOT_FN_REPORT=N` prints the N longest.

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
    let mut files = Vec::new();
    rust_files(root, &mut files);
    files.sort();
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
