//! Dimensional analysis: planted dimensional errors in the FLEBOT II spec make `load` fail (model
//! sections) or `units::check` warn (the printed transcription), at the right line and column.
//! Expected positions are computed from the edited text itself.

use crate::common;

use common::{
    edit_text, line_col, FLEBOT2_PATH, FLEBOT2_TOML, MINIMAL, PLANAR2_PATH, PLANAR2_TOML,
};
use flebot_model_spec::units::{self, parse_unit, Dim};
use flebot_model_spec::{load, Diagnostic, ErrorKind, Severity};

const FILE: &str = "dims.toml";

/// FLEBOT II with the first occurrence of `from` replaced by `to`. The model's definitions come
/// before the printed transcription, which repeats some of them: the first occurrence must be
/// the model's (before `[printed]`) unless `from` is unique.
fn edit(from: &str, to: &str) -> String {
    let first = FLEBOT2_TOML
        .find(from)
        .unwrap_or_else(|| panic!("{from:?} not in the spec"));
    let printed = FLEBOT2_TOML.find("\n[printed]").unwrap();
    assert!(
        FLEBOT2_TOML.matches(from).count() == 1 || first < printed,
        "ambiguous edit target {from:?}"
    );
    FLEBOT2_TOML.replacen(from, to, 1)
}

/// Byte offset of `needle` inside the first occurrence of `context` (see `edit`).
fn at(text: &str, context: &str, needle: &str) -> usize {
    let c = text
        .find(context)
        .unwrap_or_else(|| panic!("{context:?} not in the text"));
    c + context.find(needle).unwrap()
}

/// The dimension errors of a spec that must fail to load.
fn dimension_errors(text: &str) -> Vec<Diagnostic> {
    let e = match load(FILE, text) {
        Ok(_) => panic!("the spec with a dimensional error loaded"),
        Err(e) => e,
    };
    let errs: Vec<Diagnostic> = e
        .errors()
        .filter(|d| d.kind == ErrorKind::Dimension)
        .cloned()
        .collect();
    assert!(!errs.is_empty(), "no dimension error in:\n{e}");
    // Nothing but dimension errors: the edit is otherwise valid.
    assert_eq!(errs.len(), e.errors().count(), "{e}");
    errs
}

fn assert_at(d: &Diagnostic, text: &str, offset: usize, snippet: &str, message: &str) {
    let (line, column) = line_col(text, offset);
    assert_eq!(
        (d.line, d.column, d.snippet.as_str()),
        (line, column, snippet),
        "{d}"
    );
    assert_eq!(d.file, FILE);
    assert_eq!(d.kind, ErrorKind::Dimension);
    assert!(
        d.message.contains(message),
        "{:?} lacks {message:?}",
        d.message
    );
    // The rendering carries the position.
    assert!(d
        .to_string()
        .starts_with(&format!("{FILE}:{line}:{column}: error[dimension]")));
}

#[test]
fn real_specs_are_consistent() {
    let f = load(FLEBOT2_PATH, FLEBOT2_TOML).unwrap();
    let d = units::check(&f);
    // The model is consistent; the printed transcription has one inconsistent entry:
    // M22 row 2, col 1 prints mp * (C3 - D10), a number minus 1/m.
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0].severity, Severity::Warning);
    assert_eq!(d[0].kind, ErrorKind::Dimension);
    let offset = at(FLEBOT2_TOML, "['mp * (C3 - D10)', 'mp * (1 - D8)'", "D10");
    assert_eq!((d[0].line, d[0].column, d[0].snippet.as_str()), {
        let (l, c) = line_col(FLEBOT2_TOML, offset);
        (l, c, "D10")
    });
    assert!(
        d[0].message.contains("cannot subtract 1/m from 1"),
        "{}",
        d[0].message
    );
    let p = load(PLANAR2_PATH, PLANAR2_TOML).unwrap();
    assert!(units::check(&p).is_empty());
}

#[test]
fn inferred_dimensions_of_the_real_spec() {
    let f = load(FLEBOT2_PATH, FLEBOT2_TOML).unwrap();
    let a = units::analyse(&f);
    let def = |n: &str| a.definitions[n][0].dim.map(|d| d.to_string());
    assert_eq!(def("Kb2").as_deref(), Some("kg/s^2")); // N/m
    assert_eq!(def("Kd2").as_deref(), Some("kg*m^2/s^2")); // N*m
    assert_eq!(def("D10").as_deref(), Some("1/m"));
    assert_eq!(def("D8").as_deref(), Some("1"));
    assert_eq!(def("phi_z2").as_deref(), Some("1"));
    assert_eq!(def("reach").as_deref(), Some("m"));
    assert_eq!(
        a.parameters["Omega3"],
        Some(Dim::V.mul(Dim::S).div(Dim::RAD))
    );
    let pq = |n: &str| {
        a.printed_quantities[n]
            .iter()
            .map(|e| e.dim.map(|d| d.to_string()).unwrap_or_else(|| "?".into()))
            .collect::<Vec<_>>()
    };
    assert!(pq("M11").iter().all(|d| d == "kg*m^2"));
    assert_eq!(pq("g2")[..2], ["kg*m/s^2", "kg*m/s^2"]);
    assert_eq!(pq("R")[4], "1/m");
    // J_e31 reads the undefined D23: an unknown dimension fits anywhere (not an error), so the
    // entry S1 * (C2 - L3 * D23 * D10) is dimensionless.
    assert_eq!(pq("J_e")[8], "1");
    assert!(a.printed_quantities["J_e"][8].consistent());
    let m22_21 = &a.printed_quantities["M22"][4];
    assert!(!m22_21.consistent());
}

#[test]
fn length_plus_mass() {
    let t = edit("'L2 * C2 - ey2 * S2',", "'L2 * C2 + m3 - ey2 * S2',");
    let e = dimension_errors(&t);
    assert_eq!(e.len(), 1, "{e:?}");
    assert_at(
        &e[0],
        &t,
        at(&t, "'L2 * C2 + m3 - ey2 * S2'", "m3"),
        "m3",
        "cannot add kg to m",
    );
}

#[test]
fn sine_of_a_length() {
    let t = edit("S2 = 'sin(theta2)'", "S2 = 'sin(L2)'");
    let e = dimension_errors(&t);
    assert_eq!(e.len(), 1, "{e:?}");
    assert_at(
        &e[0],
        &t,
        at(&t, "S2 = 'sin(L2)'", "L2"),
        "L2",
        "sin of an argument of dimension m",
    );
}

#[test]
fn sqrt_of_an_odd_power() {
    let t = edit("Kc2 = 'G2J2 / L2'", "Kc2 = 'G2J2 / sqrt(pow(L2, 3))'");
    let e = dimension_errors(&t);
    assert_eq!(e.len(), 1, "{e:?}");
    assert_at(
        &e[0],
        &t,
        at(&t, "Kc2 = 'G2J2 / sqrt(pow(L2, 3))'", "pow(L2, 3)"),
        "pow(L2, 3)",
        "sqrt of m^3",
    );
}

#[test]
fn exp_of_a_time_in_a_multiline_energy() {
    let t = edit("elastic = '''0.5 * D12", "elastic = '''exp(g) * 0.5 * D12");
    let e = dimension_errors(&t);
    assert_eq!(e.len(), 1, "{e:?}");
    assert_at(
        &e[0],
        &t,
        at(&t, "exp(g) * 0.5", "g)"),
        "g",
        "exp of an argument of dimension m/s^2",
    );
}

#[test]
fn several_errors_are_all_reported() {
    let t = edit("S2 = 'sin(theta2)'", "S2 = 'sin(L2)'");
    let t = t.replacen("'L2 * C2 - ey2 * S2',", "'L2 * C2 + m3 - ey2 * S2',", 1);
    let e = dimension_errors(&t);
    assert_eq!(e.len(), 2, "{e:?}");
    let mut lines: Vec<usize> = e.iter().map(|d| d.line).collect();
    lines.sort();
    assert_eq!(
        lines,
        vec![
            line_col(&t, at(&t, "S2 = 'sin(L2)'", "L2")).0,
            line_col(&t, at(&t, "'L2 * C2 + m3 - ey2 * S2'", "m3")).0
        ]
    );
}

#[test]
fn slot_of_the_wrong_dimension() {
    // Gravity must be an acceleration.
    let t = edit(
        "gravity = ['g', '0', '0']",
        "gravity = ['g * L2', '0', '0']",
    );
    let e = dimension_errors(&t);
    assert_eq!(e.len(), 1, "{e:?}");
    assert_at(
        &e[0],
        &t,
        at(&t, "gravity = ['g * L2'", "g * L2"),
        "g * L2",
        "energy.gravity entry 0 (an acceleration) has dimension m^2/s^2, expected m/s^2",
    );
    // A body mass must be a mass.
    let t = edit("mass = 'm3'", "mass = 'm3 * L2'");
    let e = dimension_errors(&t);
    assert_at(
        &e[0],
        &t,
        at(&t, "mass = 'm3 * L2'", "m3 * L2"),
        "m3 * L2",
        "body `joint3` mass has dimension kg*m, expected kg",
    );
    // The scale factor k is a stiffness (N/m), not a torsional one (N*m).
    let t = edit("scale = 'D12'", "scale = 'Kd2'");
    let e = dimension_errors(&t);
    assert_at(
        &e[0],
        &t,
        at(&t, "scale = 'Kd2'", "Kd2"),
        "Kd2",
        "expected kg/s^2 (N/m)",
    );
}

#[test]
fn radian_exponents_are_tracked() {
    // The printed unit of Omega3, Vs/rad^2 (written as a product), disagrees with the
    // actuators' slot V*s/rad: a rad exponent of -2 against -1.
    let t = edit(
        "unit = \"V*s/rad\", source = \"Table II\", note",
        "unit = \"V*s/rad^2\", source = \"Table II\", note",
    );
    let e = dimension_errors(&t);
    assert_eq!(e.len(), 1, "{e:?}");
    assert_at(
        &e[0],
        &t,
        at(&t, "omega = ['Omega1', 'Omega2', 'Omega3']", "Omega3"),
        "Omega3",
        "actuators.omega entry 2 (volt per joint rate) has dimension",
    );
    // A plain ratio stands for an angle: theta + 0.5 and sin(2 * theta) are fine.
    let t = edit("S2 = 'sin(theta2)'", "S2 = 'sin(2 * theta2 + 0.5)'");
    assert!(load(FILE, &t).is_ok());
}

#[test]
fn unit_string_that_does_not_parse() {
    let t = edit(
        "unit = \"V*s/rad\", source = \"Table II\", note",
        "unit = \"Vs/rad\", source = \"Table II\", note",
    );
    let e = dimension_errors(&t);
    assert_eq!(e.len(), 1, "{e:?}");
    assert_at(
        &e[0],
        &t,
        at(&t, "unit = \"Vs/rad\", source", "Vs"),
        "Vs",
        "parameter `Omega3`: unknown unit `Vs`",
    );
    assert!(e[0].help.as_deref().unwrap_or("").contains("V*s/rad"));
}

#[test]
fn printed_errors_are_warnings() {
    // A planted error in the transcription does not stop the load; check reports it.
    let t = edit(
        "g2 = ['(m3 + mp) * S2 * g'",
        "g2 = ['(m3 + mp) * S2 * g + L2'",
    );
    let spec = load(FILE, &t).unwrap_or_else(|e| panic!("{e}"));
    let d = units::check(&spec);
    assert_eq!(d.len(), 2, "{d:?}");
    assert!(d.iter().all(|x| x.severity == Severity::Warning));
    let planted = d
        .iter()
        .find(|x| x.snippet == "L2")
        .expect("the planted warning");
    let (line, column) = line_col(&t, at(&t, "* S2 * g + L2'", "L2"));
    assert_eq!((planted.line, planted.column), (line, column));
    assert!(planted.message.contains("cannot add m to kg*m/s^2"));
}

#[test]
fn parameters_without_units_are_not_checked() {
    // MINIMAL with units on m and on a dimensionless c that the energy reads.
    let text = edit_text(
        MINIMAL,
        "m = 2\n",
        "m = { value = 2.0, unit = \"kg\" }\nc = { value = 3.0, unit = \"\" }\n",
    );
    let text = edit_text(&text, "pow(w, 2)'", "pow(w, 2) * c'");
    let s = load(FILE, &text).unwrap_or_else(|e| panic!("{e}"));
    assert!(units::check(&s).is_empty());
    // With a unit, L is checked: a mass plus a length.
    let t = text.replace("L = 1.0", "L = { value = 1.0, unit = \"kg\" }");
    let e = dimension_errors(&t);
    assert_at(
        &e[0],
        &t,
        at(&t, "tip = ['L * cos(q) + w']", "w"),
        "w",
        "cannot add m to kg",
    );
}

#[test]
fn unit_parser() {
    assert_eq!(parse_unit("N*m^2").unwrap(), Dim([3, 1, -2, 0, 0]));
    assert_eq!(parse_unit("V*s/rad").unwrap(), Dim([2, 1, -2, -1, -1]));
    assert_eq!(parse_unit("m/s^2").unwrap(), Dim([1, 0, -2, 0, 0]));
    assert_eq!(parse_unit("N*m/V").unwrap(), Dim([0, 0, 1, 1, 0]));
    assert_eq!(parse_unit("kg*m^2").unwrap(), Dim([2, 1, 0, 0, 0]));
    assert_eq!(parse_unit("1/s").unwrap(), Dim([0, 0, -1, 0, 0]));
    assert_eq!(parse_unit("s").unwrap(), Dim::S);
    assert_eq!(parse_unit("1").unwrap(), Dim::ONE);
    assert_eq!(parse_unit("").unwrap(), Dim::ONE);
    assert!(parse_unit("furlong").is_err());
}
