//! The specs shipped under `models/` that came from URDFs are what the importer writes today
//! (from `[model]` on: a shipped spec may open with comments added by hand, saying how it was
//! made), so a change of the importer shows up here. The import is called as
//! `flebot import-urdf` calls it, with the flags given in each case.

use crate::common::*;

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
    ("models/ur5.toml", "benches/peer/urdf/ur5.urdf", &[]),
    (
        "models/panda.toml",
        "benches/peer/urdf/panda.urdf",
        &["--lock", "panda_finger_joint1"],
    ),
    (
        "models/iiwa.toml",
        "benches/peer/urdf/iiwa.urdf",
        &["--name", "iiwa"],
    ),
    (
        "models/ur5_flex.toml",
        "benches/peer/urdf/ur5.urdf",
        &[
            "--flexible",
            "forearm_link=150",
            "--beam-rotation",
            "cayley",
            "--task",
            "pose",
            "--name",
            "ur5_flex",
        ],
    ),
    (
        "models/panda_flex.toml",
        "benches/peer/urdf/panda.urdf",
        &[
            "--lock",
            "panda_finger_joint1",
            "--flexible",
            "panda_link4=120",
            "--beam-rotation",
            "cayley",
            "--task",
            "pose",
            "--name",
            "panda_flex",
        ],
    ),
];

#[test]
fn shipped_imported_specs_are_the_importers_output() {
    for (spec, urdf, flags) in SHIPPED {
        let path = Path::new(ROOT).join(spec);
        let shipped = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            if std::env::var_os("FLEBOT_BLESS").is_none() {
                panic!("{spec}: {e}");
            }
            String::new()
        });
        if shipped.is_empty() {
            let name = urdf.strip_prefix("benches/peer/urdf/").unwrap();
            std::fs::write(&path, import_with(name, flags, |_| {}).unwrap()).unwrap();
            continue;
        }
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
