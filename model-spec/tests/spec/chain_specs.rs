//! The `[chain]` section and bodies on frames: what the loader builds, and what it refuses.
//! Each bad case edits the chain-written FLEBOT II spec and checks the error's kind and message
//! and that it points at the offending text.

use crate::common;

use common::{edit_text, FLEBOT2_CHAIN_TOML};
use flebot_model_spec::{load, ErrorKind, FrameKind, Severity, SpecError};

fn edit(from: &str, to: &str) -> String {
    edit_text(FLEBOT2_CHAIN_TOML, from, to)
}

fn load_err(text: &str) -> SpecError {
    match load("chain.toml", text) {
        Ok(_) => panic!("the bad spec loaded without error"),
        Err(e) => e,
    }
}

/// The spec fails; one of its errors has this kind, contains `message`, and its snippet starts
/// the text at `needle`'s first occurrence in the edited text.
fn refused(text: &str, kind: ErrorKind, message: &str, needle: &str) {
    let err = load_err(text);
    let offset = text
        .find(needle)
        .unwrap_or_else(|| panic!("test bug: {needle:?} not in the text"));
    let hit = err
        .errors()
        .find(|d| d.kind == kind && d.message.contains(message));
    let d = hit.unwrap_or_else(|| panic!("no {kind:?} error containing {message:?}:\n{err}"));
    assert_eq!(d.severity, Severity::Error);
    assert_eq!(
        d.span.start, offset,
        "the error points elsewhere: {d}\n(expected the text at {needle:?})"
    );
}

#[test]
fn chain_spec_loads_with_its_frames() {
    let spec = load("flebot2_chain.toml", FLEBOT2_CHAIN_TOML).unwrap_or_else(|e| panic!("{e}"));
    assert!(spec.warnings.is_empty(), "{:?}", spec.warnings);
    let chain = spec.chain.as_ref().expect("a chain");
    let names: Vec<&str> = chain.frames.iter().map(|f| f.name.as_str()).collect();
    // Parents before children, whatever the file order (theta3 is written before link2).
    assert_eq!(names, ["theta1", "theta2", "link2", "theta3", "link3"]);
    assert_eq!(chain.tip, "link3");
    assert!(chain.first_order && spec.first_order_kinematics);
    assert!(
        matches!(chain.frames[0].kind, FrameKind::Revolute { axis } if axis == [1.0, 0.0, 0.0])
    );
    // Every frame is two definitions; the tip reads the tip frame's origin.
    for f in &names {
        assert!(spec.definition(&format!("o_{f}")).is_some(), "o_{f}");
        assert!(spec.definition(&format!("R_{f}")).is_some(), "R_{f}");
    }
    assert_eq!(spec.m(), 3);
    assert_eq!(spec.bodies[0].frame.as_deref(), Some("link3"));
}

#[test]
fn unknown_parent() {
    let t = edit("parent = \"link2\"", "parent = \"link9\"");
    refused(
        &t,
        ErrorKind::UnknownSymbol,
        "has parent `link9`, which is not a frame of the chain",
        "[[chain.joints]]\nname = \"theta3\"",
    );
}

#[test]
fn a_loop_of_parents() {
    let t = edit(
        "name = \"theta2\"\nparent = \"theta1\"",
        "name = \"theta2\"\nparent = \"link3\"",
    );
    let err = load_err(&t);
    assert!(
        err.errors()
            .any(|d| d.kind == ErrorKind::CyclicDefinition
                && d.message.contains("is its own ancestor")),
        "{err}"
    );
}

#[test]
fn joint_that_is_not_a_coordinate() {
    let t = edit(
        "name = \"theta3\"\nparent = \"link2\"",
        "name = \"theta9\"\nparent = \"link2\"",
    );
    refused(
        &t,
        ErrorKind::UnknownSymbol,
        "`theta9` is not in coordinates.joints",
        "[[chain.joints]]\nname = \"theta9\"",
    );
}

#[test]
fn deflection_owned_twice() {
    let t = edit(
        "deflections = { y = \"ey3\", z = \"ez3\" }",
        "deflections = { y = \"ey2\", z = \"ez3\" }",
    );
    refused(
        &t,
        ErrorKind::DuplicateName,
        "coordinate `ey2` is owned by two chain elements",
        "\"ey2\", z = \"ez3\"",
    );
}

#[test]
fn axis_without_direction() {
    let t = edit("axis = [1, 0, 0]", "axis = [0, 0, 0]");
    refused(&t, ErrorKind::Shape, "has no direction", "[0, 0, 0]");
}

#[test]
fn revolute_only() {
    let t = edit(
        "name = \"theta2\"\nparent = \"theta1\"",
        "name = \"theta2\"\ntype = \"prismatic\"\nparent = \"theta1\"",
    );
    refused(
        &t,
        ErrorKind::WrongType,
        "has type `prismatic`; chain joints are revolute",
        "\"prismatic\"",
    );
}

#[test]
fn unknown_tip_frame() {
    let t = edit("tip = \"link3\"", "tip = \"hand\"");
    refused(&t, ErrorKind::UnknownSymbol, "chain.tip `hand`", "\"hand\"");
}

#[test]
fn body_on_an_unknown_frame() {
    let t = edit("frame = \"link2\"", "frame = \"link7\"");
    refused(
        &t,
        ErrorKind::UnknownSymbol,
        "frame `link7` is not a frame of the chain",
        "\"link7\"",
    );
}

#[test]
fn inertia_needs_a_frame() {
    let t = edit(
        "frame = \"link2\"\n",
        "position = ['L2', '0', '0']\ninertia = [['1', '0', '0'], ['0', '1', '0'], ['0', '0', '1']]\n",
    );
    refused(
        &t,
        ErrorKind::Shape,
        "has an inertia tensor but no frame",
        "[['1', '0', '0']",
    );
}

#[test]
fn inertia_is_three_by_three_of_kg_m2() {
    let t = edit(
        "frame = \"link2\"\n",
        "frame = \"link2\"\ninertia = [['m3', '0', '0'], ['0', 'm3', '0']]\n",
    );
    refused(&t, ErrorKind::Shape, "has 2 rows, expected 3", "[['m3'");
    let t = edit(
        "frame = \"link2\"\n",
        "frame = \"link2\"\ninertia = [['m3', '0', '0'], ['0', 'm3', '0'], ['0', '0', 'm3']]\n",
    );
    refused(
        &t,
        ErrorKind::Dimension,
        "body `joint3` inertia entry 0 (kg*m^2) has dimension kg",
        "m3', '0', '0'], ['0', 'm3'",
    );
}

#[test]
fn a_name_the_chain_defines() {
    let t = edit("S1 = 'sin(theta1)'", "S1 = 'sin(theta1)'\no_link2 = '1'");
    let err = load_err(&t);
    assert!(
        err.errors()
            .any(|d| d.kind == ErrorKind::DuplicateName && d.message.contains("o_link2")),
        "{err}"
    );
}

#[test]
fn origin_must_be_constant_lengths() {
    let t = edit(
        "name = \"theta2\"\nparent = \"theta1\"",
        "name = \"theta2\"\nparent = \"theta1\"\norigin = { xyz = ['ey2', '0', '0'] }",
    );
    refused(
        &t,
        ErrorKind::NotConstant,
        "origin.xyz must be constant",
        "ey2', '0', '0'",
    );
    let t = edit(
        "name = \"theta2\"\nparent = \"theta1\"",
        "name = \"theta2\"\nparent = \"theta1\"\norigin = { xyz = ['m3', '0', '0'] }",
    );
    refused(
        &t,
        ErrorKind::Dimension,
        "origin.xyz entry 0 (a length) has dimension kg",
        "m3', '0', '0'",
    );
}

#[test]
fn beam_rotation_words() {
    let t = edit(
        "rotation = ['0', 'phi_y3', 'phi_z3']",
        "rotation = \"clamped\"",
    );
    refused(
        &t,
        ErrorKind::WrongType,
        "must be \"free\" or three expressions",
        "\"clamped\"",
    );
}

#[test]
fn deflection_order_words() {
    let t = edit("deflection_order = 1", "deflection_order = 2");
    refused(
        &t,
        ErrorKind::WrongType,
        "deflection_order must be 1",
        "2\n",
    );
}

#[test]
fn free_beams_give_the_elastic_energy() {
    // Without [energy] elastic, beams with `ei` give the cantilever energy; without `ei` the
    // deflections store none and the spec says what is missing.
    let t = edit(
        "rotation = ['0', 'phi_y3', 'phi_z3']",
        "rotation = \"free\"\nei = { y = 'E3I3', z = 'E3I3' }",
    );
    let spec = load("free.toml", &t).unwrap_or_else(|e| panic!("{e}"));
    let chain = spec.chain.unwrap();
    let FrameKind::Beam(b) = &chain.frames[4].kind else {
        panic!("link3 is a beam")
    };
    assert!(b.ei_y.is_some() && b.ei_z.is_some());
    let e0 = t.find("elastic = ").unwrap();
    let e1 = e0 + t[e0..].find("\ngravity").unwrap();
    let without = format!("{}{}", &t[..e0], &t[e1 + 1..]);
    let spec = load("free.toml", &without).unwrap_or_else(|e| panic!("{e}"));
    // The energy names the beam's coordinates only.
    let mut names = Vec::new();
    spec.elastic.names(&mut names);
    let mut coords: Vec<&str> = names
        .iter()
        .map(|(n, _, _)| n.as_str())
        .filter(|n| ["ey2", "ez2", "ey3", "ez3"].contains(n))
        .collect();
    coords.sort();
    coords.dedup();
    assert_eq!(coords, ["ey3", "ez3"]);
}

#[test]
fn at_most_256_frames() {
    let mut extra = String::new();
    for i in 0..300 {
        let parent = if i == 0 {
            "link3".to_string()
        } else {
            format!("f{}", i - 1)
        };
        extra.push_str(&format!(
            "\n[[chain.fixed]]\nname = \"f{i}\"\nparent = \"{parent}\"\n"
        ));
    }
    let t = edit(
        "\n[[bodies]]\nname = \"payload\"",
        &format!("{extra}\n[[bodies]]\nname = \"payload\""),
    );
    let err = load_err(&t);
    assert!(
        err.errors()
            .any(|d| d.kind == ErrorKind::Limit && d.message.contains("more than 256 frames")),
        "{err}"
    );
}

#[test]
fn inertia_tensor_symmetric_and_positive() {
    let base = edit(
        "m3   = { value = 1.5,   unit = \"kg\",   source = \"Table I\" }",
        "m3   = { value = 1.5,   unit = \"kg\",   source = \"Table I\" }\nIa = { value = 0.02, unit = \"kg*m^2\" }\nIb = { value = 0.001, unit = \"kg*m^2\" }",
    );
    let with = |tensor: &str| {
        edit_text(
            &base,
            "frame = \"link2\"\n",
            &format!("frame = \"link2\"\ninertia = {tensor}\n"),
        )
    };
    // A valid tensor loads.
    load(
        "ok.toml",
        &with("[['Ia', 'Ib', '0'], ['Ib', 'Ia', '0'], ['0', '0', 'Ia']]"),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    refused(
        &with("[['Ia', 'Ib', '0'], ['0', 'Ia', '0'], ['0', '0', 'Ia']]"),
        ErrorKind::Physical,
        "the inertia tensor of body `joint3` is not symmetric",
        "Ia', 'Ib', '0'], ['0'",
    );
    refused(
        &with("[['Ia', '0', '0'], ['0', '-Ia', '0'], ['0', '0', 'Ia']]"),
        ErrorKind::Physical,
        "is not positive semi-definite",
        "Ia', '0', '0'], ['0', '-Ia'",
    );
}
