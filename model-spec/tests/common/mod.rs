//! What the spec tests share: the shipped specs, a small self-contained spec, and positions
//! computed independently of the loader.
#![allow(dead_code)]

// The specs flebot ships (they live in the `flebot-models` crate).
pub const FLEBOT2_TOML: &str = include_str!("../../../models/flebot2.toml");
pub const FLEBOT2_PATH: &str = "models/flebot2.toml";
pub const PLANAR2_TOML: &str = include_str!("../../../models/planar2.toml");
pub const PLANAR2_PATH: &str = "models/planar2.toml";
pub const FLEBOT2_CHAIN_TOML: &str = include_str!("../../../models/flebot2_chain.toml");

/// A one-joint, one-deflection arm with every required section.
pub const MINIMAL: &str = r#"[model]
name = "mini"

[coordinates]
joints = ["q"]
deflections = ["w"]

[parameters]
L = 1.0
k = { value = 10.0, unit = "N/m" }
m = 2

[kinematics]
tip = ['L * cos(q) + w']

[[bodies]]
name = "tip_mass"
mass = 'm'
position = ['tip[0]']

[energy]
elastic = '0.5 * k * pow(w, 2)'
gravity = ['0']

[controller]
Ts = 0.01
scale = 'k'
poles = [[0.5, 0.5]]
KP = [1]
KI = [2]
"#;

/// 1-based line and column (in characters) of a byte offset, computed independently of the
/// loader.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, text[line_start..offset].chars().count() + 1)
}

/// `text` with the one occurrence of `from` (it must be unique) replaced by `to`.
pub fn edit_text(text: &str, from: &str, to: &str) -> String {
    assert_eq!(
        text.matches(from).count(),
        1,
        "the edit target {from:?} must occur exactly once"
    );
    text.replacen(from, to, 1)
}
