//! The specs shipped under `models/` that came from URDFs are what the importer writes today
//! (from `[model]` on: a shipped spec may open with comments added by hand, saying how it was
//! made), so a change of the importer shows up here. The import is called as
//! `flebot import-urdf` calls it, with the flags given in each case.

mod common;
use common::*;

use std::path::Path;

/// The text from the `[model]` line on.
fn body(text: &str) -> &str {
    &text[text.find("\n[model]\n").expect("a [model] section") + 1..]
}

/// (shipped spec, URDF, flags): the commands of the specs' opening comments.
pub const SHIPPED: &[(&str, &str, &[&str])] = &[
    ("models/arm6.toml", "benches/peer/urdf/arm6.urdf", &[]),
    (
        "models/arm3_flex.toml",
        "benches/peer/urdf/arm3.urdf",
        &["--flexible", "a2=20", "--name", "arm3_flex"],
    ),
];

#[test]
fn shipped_imported_specs_are_the_importers_output() {
    for (spec, urdf, flags) in SHIPPED {
        let shipped = std::fs::read_to_string(Path::new(ROOT).join(spec)).unwrap();
        let name = urdf.strip_prefix("benches/peer/urdf/").unwrap();
        let now = import_with(name, flags, |_| {}).unwrap();
        if std::env::var_os("FLEBOT_BLESS").is_some() && body(&shipped) != body(&now) {
            let head = &shipped[..shipped.find("\n[model]\n").unwrap() + 1];
            let text = if head.starts_with("# Written by `flebot import-urdf`") {
                now.clone()
            } else {
                format!("{head}{}", body(&now))
            };
            std::fs::write(Path::new(ROOT).join(spec), text).unwrap();
            continue;
        }
        assert_eq!(
            body(&shipped),
            body(&now),
            "{spec} differs from `flebot import-urdf {urdf} {}` (FLEBOT_BLESS=1 rewrites it)",
            flags.join(" ")
        );
    }
}
