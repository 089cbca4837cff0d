//! The specs shipped under `models/` that came from URDFs are what the importer writes today
//! (from `[model]` on: a shipped spec may open with comments added by hand, saying how it was
//! made), so a change of the importer shows up here. The import is called as
//! `flebot import-urdf` calls it, with the flags given in each case.

use std::path::Path;

use flebot_urdf::{parse_flexible, parse_lock, ImportOptions};

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

/// The text from the `[model]` line on.
fn body(text: &str) -> &str {
    &text[text.find("\n[model]\n").expect("a [model] section") + 1..]
}

/// `flebot import-urdf URDF FLAGS` through the library: the spec's text.
fn import(urdf: &str, flags: &[&str]) -> String {
    let mut opts = ImportOptions::new(urdf);
    let mut it = flags.iter();
    while let Some(f) = it.next() {
        let v = it.next().expect("a flag's value");
        match *f {
            "--flexible" => opts.flexible.push(parse_flexible(v).unwrap()),
            "--lock" => opts.lock.push(parse_lock(v).unwrap()),
            "--name" => opts.name = Some(v.to_string()),
            "--tip" => opts.tip = Some(v.to_string()),
            other => panic!("flag {other} not handled here"),
        }
    }
    let u = flebot_urdf::read(&Path::new(ROOT).join(urdf)).unwrap();
    flebot_urdf::import(&u, &opts).unwrap().to_toml()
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
        let now = import(urdf, flags);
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
