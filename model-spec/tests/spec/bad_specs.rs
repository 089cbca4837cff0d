//! Bad specs: each case edits the FLEBOT II spec (or writes a small one) and checks the error's
//! kind, message, line, column and offending text. Expected positions are computed from the
//! edited text itself (the byte offset of the offending text, converted to line and column), so
//! they stay exact without hard-coded numbers.
//!
//! This file is long: a table of bad specs, one case each with its expected located error.

use crate::common;

use common::{
    edit_text, line_col, FLEBOT2_PATH, FLEBOT2_TOML, MINIMAL, PLANAR2_PATH, PLANAR2_TOML,
};
use flebot_model_spec::{load, Diagnostic, ErrorKind, Severity, SpecError};
use rand::rngs::SmallRng;
use rand::{RngExt, SeedableRng};

const FILE: &str = "bad.toml";

/// FLEBOT II with the one occurrence of `from` (it must be unique) replaced by `to`.
fn edit(from: &str, to: &str) -> String {
    edit_text(FLEBOT2_TOML, from, to)
}

/// Byte offset of the first `needle` inside the one occurrence of `context` in `text`.
fn at(text: &str, context: &str, needle: &str) -> usize {
    assert_eq!(
        text.matches(context).count(),
        1,
        "the context {context:?} must occur exactly once"
    );
    let c = text.find(context).unwrap();
    c + context
        .find(needle)
        .unwrap_or_else(|| panic!("{needle:?} not in {context:?}"))
}

fn load_err(text: &str) -> SpecError {
    match load(FILE, text) {
        Ok(_) => panic!("the bad spec loaded without error"),
        Err(e) => e,
    }
}

/// Check one diagnostic against the expectation.
fn assert_diag(
    d: &Diagnostic,
    text: &str,
    kind: ErrorKind,
    message: &str,
    offset: usize,
    snippet: &str,
    all: &SpecError,
) {
    let (line, column) = line_col(text, offset);
    assert_eq!(
        (d.kind, d.line, d.column, d.snippet.as_str()),
        (kind, line, column, snippet),
        "kind/line/column/snippet differ; all diagnostics:\n{all}"
    );
    assert!(
        d.message.contains(message),
        "message {:?} does not contain {message:?}; all diagnostics:\n{all}",
        d.message
    );
    assert_eq!(d.file, FILE);
    assert_eq!(d.severity, Severity::Error);
    assert_eq!(d.span.start, offset);
    // The expected snippet really is the text at the expected place.
    assert!(
        text[offset..].starts_with(snippet),
        "test bug: {snippet:?} is not at the offset"
    );
    assert_eq!(d.source_line, text.lines().nth(line - 1).unwrap());
    // Rendering works and shows the location.
    let shown = d.to_string();
    assert!(shown.starts_with(&format!("{FILE}:{line}:{column}: error[{}]", kind.code())));
}

/// The spec must fail with exactly one error, as described.
fn check(text: &str, kind: ErrorKind, message: &str, offset: usize, snippet: &str) -> Diagnostic {
    let err = load_err(text);
    assert_eq!(
        err.errors().count(),
        1,
        "expected exactly one error, found:\n{err}"
    );
    let d = err.first().clone();
    assert_diag(&d, text, kind, message, offset, snippet, &err);
    d
}

/// The spec must fail, and its first error must be as described (consequential errors may
/// follow).
fn check_first(
    text: &str,
    kind: ErrorKind,
    message: &str,
    offset: usize,
    snippet: &str,
) -> (Diagnostic, SpecError) {
    let err = load_err(text);
    let d = err.first().clone();
    assert_diag(&d, text, kind, message, offset, snippet, &err);
    (d, err)
}

fn help(d: &Diagnostic) -> &str {
    d.help.as_deref().unwrap_or("")
}

// ---- the real specs --------------------------------------------------------------------------

#[test]
fn real_specs_load() {
    let f = load(FLEBOT2_PATH, FLEBOT2_TOML).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((f.n_r(), f.n_f(), f.m()), (3, 4, 3));
    let p = load(PLANAR2_PATH, PLANAR2_TOML).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((p.n_r(), p.n_f(), p.m()), (2, 1, 2));
    assert!(p.warnings.is_empty(), "{:?}", p.warnings);
}

#[test]
fn flebot2_only_warning_is_d23_in_printed_j_e() {
    let f = load(FLEBOT2_PATH, FLEBOT2_TOML).unwrap();
    assert_eq!(f.warnings.len(), 1, "{:?}", f.warnings);
    let w = &f.warnings[0];
    let offset = at(FLEBOT2_TOML, "['S1 * (C2 - L3 * D23 * D10)'", "D23");
    let (line, column) = line_col(FLEBOT2_TOML, offset);
    assert_eq!(w.severity, Severity::Warning);
    assert_eq!(w.kind, ErrorKind::UnknownSymbol);
    assert_eq!(
        (w.line, w.column, w.snippet.as_str()),
        (line, column, "D23")
    );
    assert!(w.message.contains("unknown symbol `D23`"), "{}", w.message);
    assert_eq!(w.file, FLEBOT2_PATH);
    // That line is inside J_e of [printed.quantities].
    let je = FLEBOT2_TOML.find("\nJ_e = [").unwrap();
    let m11 = FLEBOT2_TOML.find("\nM11 = [").unwrap();
    assert!(je < offset && offset < m11);
    let printed = f.printed.as_ref().unwrap();
    assert_eq!(printed.undefined.len(), 1);
    assert_eq!(printed.undefined[0].0, "D23");
    assert_eq!(printed.undefined[0].1.start, offset);
}

// ---- TOML level ------------------------------------------------------------------------------

#[test]
fn toml_syntax_unterminated_string() {
    let t = edit("name = \"flebot2\"\n", "name = \"flebot2\n");
    // The parser stops at the end of the line, where the closing quote is missing.
    let off = at(&t, "name = \"flebot2\n", "\n");
    check(
        &t,
        ErrorKind::TomlSyntax,
        "TOML: invalid basic string",
        off,
        "",
    );
}

#[test]
fn toml_syntax_unclosed_array() {
    let t = edit("KP = [8.0, 8.0, 4.0]\n", "KP = [8.0, 8.0, 4.0\n");
    // The array goes on to the next line, where `KI` is not a comma.
    let off = at(&t, "\nKI = [", "KI");
    check(&t, ErrorKind::TomlSyntax, "missing comma", off, "");
}

#[test]
fn toml_duplicate_key() {
    let t = edit("\nlateral = ", "\nreach = '1'\nlateral = ");
    let off = at(&t, "reach = '1'", "reach");
    check(&t, ErrorKind::TomlSyntax, "duplicate key", off, "reach");
}

#[test]
fn missing_controller_ts() {
    let ts = FLEBOT2_TOML
        .lines()
        .find(|l| l.starts_with("Ts = "))
        .unwrap();
    let t = edit(&format!("{ts}\n"), "");
    let off = at(&t, "\n[controller]\n", "controller");
    check(
        &t,
        ErrorKind::MissingKey,
        "missing key `Ts` in [controller]",
        off,
        "controller",
    );
}

#[test]
fn missing_model_name() {
    let t = edit("name = \"flebot2\"\n", "");
    let off = at(&t, "[model]", "model");
    check(
        &t,
        ErrorKind::MissingKey,
        "missing key `name` in [model]",
        off,
        "model",
    );
}

#[test]
fn missing_parameter_value() {
    let t = edit(
        "G3J3 = { value = 10.18, unit",
        "G3J3 = { valeu = 10.18, unit",
    );
    let (d, err) = check_first(
        &t,
        ErrorKind::UnknownKey,
        "unknown key `valeu` in parameter `G3J3`",
        at(&t, "G3J3 = { valeu", "valeu"),
        "valeu",
    );
    assert!(help(&d).contains("value, unit, source"), "{d}");
    // And the value is reported missing, at the parameter's name.
    let missing = err.errors().nth(1).expect("a second error");
    assert_diag(
        missing,
        &t,
        ErrorKind::MissingKey,
        "missing key `value` in parameter `G3J3`",
        at(&t, "G3J3 = { valeu", "G3J3"),
        "G3J3",
        &err,
    );
}

#[test]
fn unknown_key_typo_in_model() {
    let t = edit("\ntitle = \"FLEBOT II", "\ntitel = \"FLEBOT II");
    let d = check(
        &t,
        ErrorKind::UnknownKey,
        "unknown key `titel` in [model]",
        at(&t, "titel = ", "titel"),
        "titel",
    );
    assert!(help(&d).contains("name, title, reference"), "{d}");
}

#[test]
fn unknown_key_typo_in_controller() {
    let t = edit(
        "KI = [16.0, 16.0, 8.0]\n",
        "KI = [16.0, 16.0, 8.0]\nvoltage_limt = 12.0\n",
    );
    let d = check(
        &t,
        ErrorKind::UnknownKey,
        "unknown key `voltage_limt` in [controller]",
        at(&t, "voltage_limt = 12.0", "voltage_limt"),
        "voltage_limt",
    );
    assert!(help(&d).contains("voltage_limit"), "{d}");
}

#[test]
fn unknown_top_level_section() {
    let t = edit("\n[rotors]\n", "\n[rotor]\n");
    let d = check(
        &t,
        ErrorKind::UnknownKey,
        "unknown key `rotor` in the spec",
        at(&t, "[rotor]", "rotor"),
        "rotor",
    );
    assert!(help(&d).contains("rotors"), "{d}");
}

#[test]
fn wrong_type_gain_is_a_string() {
    let t = edit("KP = [8.0, 8.0, 4.0]", "KP = \"8.0\"");
    check(
        &t,
        ErrorKind::WrongType,
        "controller.KP must be an array, found string",
        at(&t, "KP = \"8.0\"", "\"8.0\""),
        "\"8.0\"",
    );
}

#[test]
fn wrong_type_mass_is_a_boolean() {
    let t = edit("mass = 'mp'", "mass = true");
    check(
        &t,
        ErrorKind::WrongType,
        "body `payload` mass must be an expression string, found boolean",
        at(&t, "mass = true", "true"),
        "true",
    );
}

#[test]
fn wrong_type_parameter_is_a_string() {
    let t = edit(
        "g = { value = 9.8062, unit = \"m/s^2\", source = \"Appendix (under g2)\" }",
        "g = \"9.8062\"",
    );
    check(
        &t,
        ErrorKind::WrongType,
        "parameter `g` must be a number or a table",
        at(&t, "g = \"9.8062\"", "\"9.8062\""),
        "\"9.8062\"",
    );
}

#[test]
fn wrong_type_coordinate_name_is_a_number() {
    // One error only: the joint still counts, so the vectors of three are not reported too long.
    let t = edit(
        "joints = [\"theta1\", \"theta2\", \"theta3\"]",
        "joints = [\"theta1\", 2, \"theta3\"]",
    );
    check(
        &t,
        ErrorKind::WrongType,
        "a name in coordinates.joints must be a string, found integer",
        at(&t, "\"theta1\", 2,", "2"),
        "2",
    );
}

// ---- expression syntax -----------------------------------------------------------------------

#[test]
fn expr_doubled_operator() {
    let t = edit("'L2 * C2 - ey2 * S2'", "'L2 * * C2 - ey2 * S2'");
    let d = check(
        &t,
        ErrorKind::UnsupportedOperator,
        "definition `r3` entry 0: unsupported unary operator `*`",
        at(&t, "'L2 * * C2", "* C2"),
        "*",
    );
    assert!(help(&d).contains("unary minus"), "{d}");
}

#[test]
fn expr_unclosed_parenthesis_at_start() {
    // The unclosed `(` is the first character of the expression.
    let t = edit("reach = 'L2 * S2", "reach = '(L2 * S2");
    let d = check(
        &t,
        ErrorKind::ExprSyntax,
        "definition `reach`: expression syntax: unclosed `(`",
        at(&t, "reach = '(L2", "(L2"),
        "(",
    );
    assert!(help(&d).contains("`)`"), "{d}");
}

#[test]
fn expr_unclosed_parenthesis_inside() {
    let t = edit("scale = 'D12'", "scale = 'D12 * (D11 - 1'");
    check(
        &t,
        ErrorKind::ExprSyntax,
        "controller.scale: expression syntax: unclosed `(`",
        at(&t, "scale = 'D12 * (D11", "(D11"),
        "(",
    );
}

#[test]
fn expr_unmatched_closing_parenthesis() {
    let t = edit("reach = 'L2 * S2", "reach = 'L2) * S2");
    check(
        &t,
        ErrorKind::ExprSyntax,
        "expression syntax: unmatched `)`",
        at(&t, "reach = 'L2)", ")"),
        ")",
    );
}

#[test]
fn expr_mismatched_bracket() {
    let t = edit("scale = 'D12'", "scale = '(D12]'");
    check(
        &t,
        ErrorKind::ExprSyntax,
        "expression syntax: unmatched `]`",
        at(&t, "scale = '(D12]'", "]"),
        "]",
    );
}

#[test]
fn expr_stray_character_after_non_ascii() {
    // Columns count characters: `é` is two bytes but one column.
    let t = edit("scale = 'D12'", "scale = 'é + D12 ° 2'");
    check(
        &t,
        ErrorKind::ExprSyntax,
        "expression syntax: unexpected character `°`",
        at(&t, "scale = 'é + D12 °", "°"),
        "°",
    );
}

#[test]
fn expr_two_operands_without_operator() {
    let t = edit("scale = 'D12'", "scale = 'D12 D11'");
    check(
        &t,
        ErrorKind::ExprSyntax,
        "controller.scale: expression syntax: unexpected token",
        at(&t, "scale = 'D12 D11'", "D11"),
        "D11",
    );
}

#[test]
fn expr_trailing_operator_points_at_end() {
    let t = edit("scale = 'D12'", "scale = 'D12 *'");
    // The end of the input: just after the last character, on the closing quote.
    check(
        &t,
        ErrorKind::ExprSyntax,
        "unexpected end of input",
        at(&t, "scale = 'D12 *'", "*'") + 1,
        "'",
    );
}

#[test]
fn expr_empty() {
    let t = edit("scale = 'D12'", "scale = ''");
    check(
        &t,
        ErrorKind::ExprSyntax,
        "controller.scale: empty expression",
        at(&t, "scale = ''", "''"),
        "''",
    );
}

#[test]
fn expr_in_multiline_literal_string() {
    // `'''` followed by a newline: the newline is not part of the string, positions still map.
    let t = edit("elastic = '''0.5 * D12 *", "elastic = '''\n0.5 * D12 ^");
    check(
        &t,
        ErrorKind::UnsupportedOperator,
        "energy.elastic: unsupported operator `^`",
        at(&t, "\n0.5 * D12 ^", "^"),
        "^",
    );
}

#[test]
fn expr_in_basic_string_with_escape_points_at_string() {
    // Offsets inside a string with escapes do not map to the file: the whole string is shown.
    let t = edit("scale = 'D12'", "scale = \"D1\\u0032 ^ 2\"");
    check(
        &t,
        ErrorKind::UnsupportedOperator,
        "unsupported operator `^`",
        at(&t, "scale = \"D1", "\""),
        "\"D1\\u0032 ^ 2\"",
    );
}

#[test]
fn expr_in_basic_string_without_escape_is_exact() {
    let t = edit("scale = 'D12'", "scale = \"D12 ^ 2\"");
    check(
        &t,
        ErrorKind::UnsupportedOperator,
        "unsupported operator `^`",
        at(&t, "scale = \"D12 ^", "^"),
        "^",
    );
}

#[test]
fn expr_position_with_crlf_line_endings() {
    let crlf = FLEBOT2_TOML.replace('\n', "\r\n");
    let t = edit_text(&crlf, "scale = 'D12'", "scale = 'D12 + sinh(D11)'");
    check(
        &t,
        ErrorKind::UnsupportedFunction,
        "unsupported function `sinh`",
        at(&t, "scale = 'D12 + sinh", "sinh"),
        "sinh",
    );
}

// ---- names -----------------------------------------------------------------------------------

#[test]
fn unknown_symbol_with_suggestion() {
    let t = edit(
        "psi = ['Psi1', 'Psi2', 'Psi3']",
        "psi = ['Psi1', 'Psi2', 'Psy3']",
    );
    let d = check(
        &t,
        ErrorKind::UnknownSymbol,
        "unknown symbol `Psy3`",
        at(&t, "'Psy3'", "Psy3"),
        "Psy3",
    );
    assert_eq!(d.help.as_deref(), Some("did you mean `Psi3`?"));
}

#[test]
fn unknown_symbol_in_definition() {
    let t = edit(
        "D10 = 'Ke2 / Kd2'\nD11 = 'Kb2 - pow(Ke2, 2) / Kd2'\nD12 = 'Kb3 - pow(Ke3, 2) / Kd3'\n# Deflection",
        "D10 = 'Ke2 / Kd2'\nD11 = 'Kb2 - pow(Ke2, 2) / Kd22'\nD12 = 'Kb3 - pow(Ke3, 2) / Kd3'\n# Deflection",
    );
    let d = check(
        &t,
        ErrorKind::UnknownSymbol,
        "unknown symbol `Kd22`",
        at(&t, "/ Kd22'", "Kd22"),
        "Kd22",
    );
    assert_eq!(d.help.as_deref(), Some("did you mean `Kd2`?"));
}

#[test]
fn duplicate_name_parameter_and_definition() {
    let t = edit("\nreach = ", "\nL3 = 'L2'\nreach = ");
    let first = at(&t, "\nL3   = { value = 0.44", "L3");
    let (l, c) = line_col(&t, first);
    check(
        &t,
        ErrorKind::DuplicateName,
        &format!("duplicate name `L3` (first defined at line {l}, column {c})"),
        at(&t, "\nL3 = 'L2'", "L3"),
        "L3",
    );
}

#[test]
fn duplicate_name_parameter_and_coordinate() {
    let t = edit("\ng = { value = 9.8062", "\ntheta2 = { value = 9.8062");
    let first = at(&t, "\"theta2\", \"theta3\"]", "\"theta2\"");
    let (l, c) = line_col(&t, first);
    check(
        &t,
        ErrorKind::DuplicateName,
        &format!("duplicate name `theta2` (first defined at line {l}, column {c})"),
        at(&t, "\ntheta2 = { value", "theta2"),
        "theta2",
    );
}

#[test]
fn definition_named_tip() {
    let t = edit("\nreach = ", "\ntip = 'L2'\nreach = ");
    check(
        &t,
        ErrorKind::DuplicateName,
        "`tip` is the name of kinematics.tip",
        at(&t, "\ntip = 'L2'", "tip"),
        "tip",
    );
}

#[test]
fn printed_definition_shadows_parameter() {
    let t = edit(
        "[printed.definitions]\nS1 = ",
        "[printed.definitions]\nL2 = '0.5'\nS1 = ",
    );
    check(
        &t,
        ErrorKind::DuplicateName,
        "printed definition `L2` shadows a parameter or coordinate",
        at(&t, "\nL2 = '0.5'", "L2"),
        "L2",
    );
}

#[test]
fn invalid_identifier_as_coordinate_name() {
    // One error only: the rejected name still counts as a joint.
    let t = edit("\"theta2\", \"theta3\"]", "\"2theta\", \"theta3\"]");
    check(
        &t,
        ErrorKind::InvalidName,
        "`2theta` is not a valid name",
        at(&t, "\"2theta\"", "\"2theta\""),
        "\"2theta\"",
    );
}

#[test]
fn invalid_model_name() {
    let t = edit("name = \"flebot2\"", "name = \"flebot-2\"");
    check(
        &t,
        ErrorKind::InvalidName,
        "model.name `flebot-2` is not an identifier",
        at(&t, "name = \"flebot-2\"", "\"flebot-2\""),
        "\"flebot-2\"",
    );
}

#[test]
fn parameter_named_like_a_function() {
    let t = edit("\n# Gravity\n", "\n# Gravity\nsin = { value = 1.0 }\n");
    check(
        &t,
        ErrorKind::InvalidName,
        "`sin` is reserved (a function name)",
        at(&t, "\nsin = { value = 1.0 }", "sin"),
        "sin",
    );
}

#[test]
fn definition_named_pow() {
    let t = edit("\nreach = ", "\npow = 'L2'\nreach = ");
    check(
        &t,
        ErrorKind::InvalidName,
        "`pow` is reserved (a function name)",
        at(&t, "\npow = 'L2'", "pow"),
        "pow",
    );
}

#[test]
fn parameter_named_like_a_rust_keyword() {
    // Expressions are parsed as Rust: before this check `use` loaded as a parameter name and
    // every expression reading it failed with "expected an expression".
    let t = edit("\n# Gravity\n", "\n# Gravity\nuse = { value = 1.0 }\n");
    check(
        &t,
        ErrorKind::InvalidName,
        "`use` is reserved (a Rust keyword)",
        at(&t, "\nuse = { value = 1.0 }", "use"),
        "use",
    );
}

#[test]
fn model_named_like_a_rust_keyword() {
    let t = edit("name = \"flebot2\"", "name = \"match\"");
    check(
        &t,
        ErrorKind::InvalidName,
        "model.name `match` is not an identifier or is a Rust keyword",
        at(&t, "name = \"match\"", "\"match\""),
        "\"match\"",
    );
}

// ---- cycles ----------------------------------------------------------------------------------

#[test]
fn cyclic_definitions_two() {
    let t = edit(
        "\nreach = ",
        "\ncyc_a = 'cyc_b + 1'\ncyc_b = '2 * cyc_a'\nreach = ",
    );
    check(
        &t,
        ErrorKind::CyclicDefinition,
        "cyclic definition: cyc_a -> cyc_b -> cyc_a",
        at(&t, "\ncyc_a = ", "cyc_a"),
        "cyc_a",
    );
}

#[test]
fn cyclic_definitions_three_through_existing_names() {
    // reach -> lateral -> sway -> reach (reach and lateral are read by the tip).
    let lateral = FLEBOT2_TOML
        .lines()
        .find(|l| l.starts_with("lateral = "))
        .unwrap();
    let t = edit(lateral, "lateral = 'sway'\nsway = '2 * reach'");
    let t = edit_text(&t, "reach = 'L2 * S2 +", "reach = 'lateral + L2 * S2 +");
    check(
        &t,
        ErrorKind::CyclicDefinition,
        "cyclic definition: reach -> lateral -> sway -> reach",
        at(&t, "\nreach = ", "reach"),
        "reach",
    );
}

#[test]
fn cyclic_definition_self() {
    let t = edit("\nreach = ", "\nselfref = '1 + selfref'\nreach = ");
    check(
        &t,
        ErrorKind::CyclicDefinition,
        "cyclic definition: selfref -> selfref",
        at(&t, "\nselfref = ", "selfref"),
        "selfref",
    );
}

// ---- shapes ----------------------------------------------------------------------------------

#[test]
fn tip_with_two_entries() {
    // A tip of another dimension than the joints is a model (the functions are generated) but
    // not a controller: a warning says so. The 3-vectors that depend on it are then errors.
    let t = edit("  'S1 * reach + C1 * lateral',\n", "");
    let err = load_err(&t);
    assert!(err.errors().any(|e| e
        .message
        .contains("body `payload` position has 3 entries, expected 2")));
    let w = err
        .diagnostics
        .iter()
        .find(|d| d.severity == Severity::Warning && d.kind == ErrorKind::Shape)
        .unwrap_or_else(|| panic!("no tip-dimension warning:\n{err}"));
    assert!(
        w.message
            .contains("the tip has 2 coordinates and there are 3 joints"),
        "{w}"
    );
    assert!(help(w).contains("as many tip coordinates as joints"), "{w}");
}

#[test]
fn body_position_length() {
    let t = edit(
        "position = ['r3[0]', 'r3[1]', 'r3[2]']",
        "position = ['r3[0]', 'r3[1]']",
    );
    check(
        &t,
        ErrorKind::Shape,
        "body `joint3` position has 2 entries, expected 3 (the dimension of the tip)",
        at(&t, "position = ['r3[0]', 'r3[1]']", "["),
        "['r3[0]', 'r3[1]']",
    );
}

#[test]
fn rotor_count() {
    let t = edit(
        "inertia = ['Im1', 'Im2', 'Im3']",
        "inertia = ['Im1', 'Im2']",
    );
    check(
        &t,
        ErrorKind::Shape,
        "rotors.inertia has 2 entries, expected 3 (one per joint)",
        at(&t, "inertia = ['Im1', 'Im2']", "["),
        "['Im1', 'Im2']",
    );
}

#[test]
fn pole_count() {
    let t = edit(
        "poles = [[0.826, 0.398], [0.826, 0.398], [0.913, 0.163], [0.913, 0.163]]",
        "poles = [[0.826, 0.398], [0.913, 0.163]]",
    );
    let d = check(
        &t,
        ErrorKind::Shape,
        "controller.poles has 2 pairs, expected 4 (one per deflection)",
        at(&t, "poles = [[0.826, 0.398], [0.913", "[["),
        "[[0.826, 0.398], [0.913, 0.163]]",
    );
    assert!(help(&d).contains("[re, im]"), "{d}");
}

#[test]
fn ragged_matrix_in_printed_quantities() {
    let t = edit("  ['0', 'D12', '0', '0'],\n", "  ['0', 'D12', '0'],\n");
    check(
        &t,
        ErrorKind::Shape,
        "printed `K22` row 2 has 3 entries, row 1 has 4",
        at(&t, "  ['0', 'D12', '0'],\n", "["),
        "['0', 'D12', '0']",
    );
}

#[test]
fn matrix_as_definition() {
    let t = edit("\nreach = ", "\nmat = [['1', '0'], ['0', '1']]\nreach = ");
    let d = check(
        &t,
        ErrorKind::Shape,
        "definition `mat` is a matrix",
        at(&t, "mat = [[", "[["),
        "[['1', '0'], ['0', '1']]",
    );
    assert!(help(&d).contains("[printed.quantities]"), "{d}");
}

#[test]
fn vector_used_as_scalar() {
    let lateral = FLEBOT2_TOML
        .lines()
        .find(|l| l.starts_with("lateral = "))
        .unwrap();
    assert!(lateral.ends_with(" + ez3'"));
    let bad = format!("{} + r3'", &lateral[..lateral.len() - " + ez3'".len()]);
    let t = edit(lateral, &bad);
    let d = check(
        &t,
        ErrorKind::Shape,
        "`r3` is a vector of 3 entries, used as a scalar",
        at(&t, &bad, "r3'"),
        "r3",
    );
    assert_eq!(d.help.as_deref(), Some("write r3[i] with 0 <= i < 3"));
}

#[test]
fn tip_used_as_scalar() {
    let t = edit(
        "['tip[0]', 'tip[1]', 'tip[2]']",
        "['tip[0]', 'tip', 'tip[2]']",
    );
    check(
        &t,
        ErrorKind::Shape,
        "`tip` is a vector of 3 entries, used as a scalar",
        at(&t, "'tip', 'tip[2]'", "tip"),
        "tip",
    );
}

#[test]
fn index_out_of_range() {
    let t = edit("'r3[0]', 'r3[1]', 'r3[2]'", "'r3[0]', 'r3[1]', 'r3[3]'");
    check(
        &t,
        ErrorKind::Shape,
        "index 3 is out of range for `r3`, a vector of 3 entries",
        at(&t, "'r3[3]'", "r3"),
        "r3",
    );
}

#[test]
fn indexing_a_scalar() {
    let t = edit("mass = 'mp'", "mass = 'mp[0]'");
    check(
        &t,
        ErrorKind::Shape,
        "`mp` is a scalar and cannot be indexed",
        at(&t, "mass = 'mp[0]'", "mp["),
        "mp",
    );
}

#[test]
fn index_not_a_literal() {
    let t = edit("'r3[0]', 'r3[1]', 'r3[2]'", "'r3[0]', 'r3[1]', 'r3[g]'");
    check(
        &t,
        ErrorKind::ExprSyntax,
        "an index must be an integer literal",
        at(&t, "'r3[g]'", "g"),
        "g",
    );
}

// ---- functions and operators -----------------------------------------------------------------

#[test]
fn unsupported_function_sinh() {
    let t = edit("scale = 'D12'", "scale = 'sinh(D12)'");
    let d = check(
        &t,
        ErrorKind::UnsupportedFunction,
        "controller.scale: unsupported function `sinh`",
        at(&t, "scale = 'sinh", "sinh"),
        "sinh",
    );
    assert!(
        help(&d).contains("sin, cos, tan, sqrt, exp, ln, pow(x, n)"),
        "{d}"
    );
}

#[test]
fn wrong_arity_sin() {
    let t = edit(
        "\nreach = ",
        "\nbad_arity = 'sin(theta1, theta2)'\nreach = ",
    );
    check(
        &t,
        ErrorKind::UnsupportedFunction,
        "`sin` takes 1 argument, found 2",
        at(&t, "'sin(theta1, theta2)'", "sin"),
        "sin(theta1, theta2)",
    );
}

#[test]
fn wrong_arity_pow() {
    let t = edit("scale = 'D12'", "scale = 'pow(D12)'");
    check(
        &t,
        ErrorKind::UnsupportedFunction,
        "`pow` takes 2 arguments (x, n), found 1",
        at(&t, "scale = 'pow(D12)'", "pow"),
        "pow(D12)",
    );
}

#[test]
fn method_call() {
    let t = edit("scale = 'D12'", "scale = 'D12.sqrt()'");
    check(
        &t,
        ErrorKind::UnsupportedFunction,
        "method calls are not part of the grammar (`.sqrt()`)",
        at(&t, "scale = 'D12.sqrt()'", "sqrt"),
        "sqrt",
    );
}

#[test]
fn caret_operator() {
    let t = edit("scale = 'D12'", "scale = 'D12 ^ 2'");
    let d = check(
        &t,
        ErrorKind::UnsupportedOperator,
        "controller.scale: unsupported operator `^`",
        at(&t, "scale = 'D12 ^ 2'", "^"),
        "^",
    );
    assert!(help(&d).contains("pow(x, n)"), "{d}");
}

#[test]
fn modulo_operator() {
    let t = edit("scale = 'D12'", "scale = 'D12 % 2'");
    check(
        &t,
        ErrorKind::UnsupportedOperator,
        "unsupported operator `%`",
        at(&t, "scale = 'D12 % 2'", "%"),
        "%",
    );
}

#[test]
fn non_integer_pow_exponent() {
    let t = edit("scale = 'D12'", "scale = 'pow(D12, 0.5)'");
    let d = check(
        &t,
        ErrorKind::ExprSyntax,
        "the exponent of pow(x, n) must be an integer literal",
        at(&t, "scale = 'pow(D12, 0.5)'", "0.5"),
        "0.5",
    );
    assert!(help(&d).contains("sqrt"), "{d}");
}

// ---- numbers ---------------------------------------------------------------------------------

#[test]
fn non_finite_nan_parameter() {
    let t = edit("L2   = { value = 0.50,", "L2   = { value = nan,");
    check(
        &t,
        ErrorKind::NonFinite,
        "parameter `L2` value is not a finite number",
        at(&t, "L2   = { value = nan", "nan"),
        "nan",
    );
}

#[test]
fn non_finite_inf_ts() {
    let t = edit("Ts = { value = 0.0078125,", "Ts = { value = inf,");
    check(
        &t,
        ErrorKind::NonFinite,
        "controller.Ts is not a finite number",
        at(&t, "Ts = { value = inf", "inf"),
        "inf",
    );
}

#[test]
fn non_finite_gain_entry() {
    let t = edit("KI = [16.0, 16.0, 8.0]", "KI = [16.0, -inf, 8.0]");
    check(
        &t,
        ErrorKind::NonFinite,
        "controller.KI entry 1 is not a finite number",
        at(&t, "KI = [16.0, -inf", "-inf"),
        "-inf",
    );
}

#[test]
fn non_finite_expression_literal() {
    let t = edit("scale = 'D12'", "scale = 'D12 * 1e999'");
    check(
        &t,
        ErrorKind::NonFinite,
        "number literal `1e999` is not a finite f64",
        at(&t, "scale = 'D12 * 1e999'", "1e999"),
        "1e999",
    );
}

#[test]
fn non_finite_toml_float_overflow() {
    let t = edit("m3   = { value = 1.5,", "m3   = { value = 1e999,");
    check(
        &t,
        ErrorKind::NonFinite,
        "parameter `m3` value is not a finite number",
        at(&t, "m3   = { value = 1e999", "1e999"),
        "1e999",
    );
}

// ---- constancy and settings ------------------------------------------------------------------

#[test]
fn mass_depends_on_a_coordinate() {
    let t = edit("mass = 'm3'", "mass = 'm3 * C2'");
    let d = check(
        &t,
        ErrorKind::NotConstant,
        "body `joint3` mass must be constant but depends on a coordinate",
        at(&t, "mass = 'm3 * C2'", "m3"),
        "m3 * C2",
    );
    assert!(help(&d).contains("parameters"), "{d}");
}

#[test]
fn gravity_depends_on_a_deflection() {
    let t = edit("gravity = ['g', '0', '0']", "gravity = ['g', '0', 'ey2']");
    check(
        &t,
        ErrorKind::NotConstant,
        "energy.gravity must be constant but depends on a coordinate",
        at(&t, "gravity = ['g', '0', 'ey2']", "ey2"),
        "ey2",
    );
}

#[test]
fn pole_outside_unit_circle() {
    let t = edit("[0.913, 0.163]]", "[0.99, 0.5]]");
    let d = check(
        &t,
        ErrorKind::BadSetting,
        "controller.poles[3] = 0.99 +- 0.5j has modulus 1.109",
        at(&t, "[0.99, 0.5]]", "["),
        "[0.99, 0.5]",
    );
    assert!(help(&d).contains("|z| < 1"), "{d}");
}

#[test]
fn pole_on_unit_circle() {
    let t = edit("[0.826, 0.398], [0.913", "[1.0, 0.0], [0.913");
    check(
        &t,
        ErrorKind::BadSetting,
        "controller.poles[1] = 1 +- 0j has modulus 1.000000",
        at(&t, "[1.0, 0.0]", "["),
        "[1.0, 0.0]",
    );
}

#[test]
fn ts_zero() {
    let t = edit("Ts = { value = 0.0078125,", "Ts = { value = 0.0,");
    check(
        &t,
        ErrorKind::BadSetting,
        "controller.Ts = 0: the sampling period must be > 0 s",
        at(&t, "Ts = { value = 0.0,", "0.0"),
        "0.0",
    );
}

#[test]
fn ts_negative_plain_number() {
    let ts = FLEBOT2_TOML
        .lines()
        .find(|l| l.starts_with("Ts = "))
        .unwrap();
    let t = edit(ts, "Ts = -0.001");
    check(
        &t,
        ErrorKind::BadSetting,
        "controller.Ts = -0.001: the sampling period must be > 0 s",
        at(&t, "Ts = -0.001", "-0.001"),
        "-0.001",
    );
}

#[test]
fn negative_kp_entry() {
    let t = edit("KP = [8.0, 8.0, 4.0]", "KP = [8.0, -8.0, 4.0]");
    check(
        &t,
        ErrorKind::BadSetting,
        "controller.KP[1] = -8: the gain must be positive definite",
        at(&t, "KP = [8.0, -8.0", "-8.0"),
        "-8.0",
    );
}

#[test]
fn zero_voltage_limit() {
    let t = edit("voltage_limit = 10.0\n", "voltage_limit = 0\n");
    check(
        &t,
        ErrorKind::BadSetting,
        "controller.voltage_limit = 0 must be > 0",
        at(&t, "voltage_limit = 0", "0"),
        "0",
    );
}

// ---- small self-contained specs --------------------------------------------------------------

#[test]
fn minimal_spec_loads() {
    let s = load(FILE, MINIMAL).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((s.n_r(), s.n_f(), s.m()), (1, 1, 1));
    assert!(s.warnings.is_empty());
}

#[test]
fn minimal_missing_section() {
    let t = edit_text(
        MINIMAL,
        "[energy]\nelastic = '0.5 * k * pow(w, 2)'\ngravity = ['0']\n",
        "",
    );
    // A missing top-level table has no place of its own: the start of the file.
    check(
        &t,
        ErrorKind::MissingKey,
        "missing key `energy` in the spec",
        0,
        "",
    );
}

#[test]
fn minimal_empty_joints() {
    let t = edit_text(MINIMAL, "joints = [\"q\"]", "joints = []");
    check_first(
        &t,
        ErrorKind::Shape,
        "coordinates.joints is empty",
        at(&t, "joints = []", "[]"),
        "[]",
    );
}

#[test]
fn minimal_rigid_arm_loads_and_poles_must_match() {
    // A rigid arm: no deflections, so `elastic` and `scale` may be left out ...
    let rigid = edit_text(
        &edit_text(
            &edit_text(MINIMAL, "deflections = [\"w\"]", "deflections = []"),
            "elastic = '0.5 * k * pow(w, 2)'\n",
            "",
        ),
        "scale = 'k'\n",
        "",
    );
    let t = edit_text(&rigid, "L * cos(q) + w", "L * cos(q)");
    let ok = edit_text(&t, "poles = [[0.5, 0.5]]", "poles = []");
    let s = load(FILE, &ok).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((s.n_r(), s.n_f()), (1, 0));
    // ... but the poles must still be one pair per deflection: none.
    check_first(
        &t,
        ErrorKind::Shape,
        "controller.poles has 1 pairs, expected 0 (one per deflection)",
        at(&t, "poles = [[0.5, 0.5]]", "[[0.5, 0.5]]"),
        "[[0.5, 0.5]]",
    );
}

#[test]
fn minimal_bodies_not_an_array() {
    let t = edit_text(
        MINIMAL,
        "[[bodies]]\nname = \"tip_mass\"",
        "[bodies]\nname = \"tip_mass\"",
    );
    check(
        &t,
        ErrorKind::WrongType,
        "[[bodies]] must be an array, found table",
        at(&t, "[bodies]\n", "["),
        "[bodies]",
    );
}

// ---- no input panics -------------------------------------------------------------------------

/// Text that tends to break parsers: delimiters, quotes, escapes, line ends, non-ASCII.
const PIECES: [&str; 32] = [
    "'",
    "\"",
    "'''",
    "\"\"\"",
    "[",
    "]",
    "[[",
    "]]",
    "(",
    ")",
    "{",
    "}",
    "=",
    ",",
    ".",
    "\n",
    "\r\n",
    "\\",
    "#",
    "^",
    "*",
    "-",
    "1e999",
    "nan",
    "é",
    "°",
    "\u{feff}",
    "tip",
    "pow(",
    "[[bodies]]\n",
    "99999999999999999999",
    "\t",
];

/// The invariants of every diagnostic: its line, column and snippet match its span.
fn diagnostics_consistent(text: &str, diags: &[Diagnostic]) -> Result<(), String> {
    for d in diags {
        let span = d.span;
        if span.start > span.end
            || span.end > text.len()
            || !text.is_char_boundary(span.start)
            || !text.is_char_boundary(span.end)
        {
            return Err(format!("bad span {span:?} in {d}"));
        }
        if (d.line, d.column) != line_col(text, span.start) {
            return Err(format!("line/column do not match the span in {d}"));
        }
        let snippet = text[span.start..span.end].lines().next().unwrap_or("");
        if d.snippet != snippet {
            return Err(format!(
                "snippet {:?} is not the text under the span in {d}",
                d.snippet
            ));
        }
        let _ = d.to_string();
    }
    Ok(())
}

/// Delete, duplicate or replace a random range of characters of `text`.
fn mutate(rng: &mut SmallRng, text: &mut String) {
    // Char boundaries (and the end) of the current text: every edit keeps valid UTF-8.
    let bounds: Vec<usize> = text
        .char_indices()
        .map(|(i, _)| i)
        .chain([text.len()])
        .collect();
    let i = rng.random_range(0..bounds.len());
    let len = if rng.random_range(0..4) == 0 {
        rng.random_range(0..200)
    } else {
        rng.random_range(0..6)
    };
    let (a, b) = (bounds[i], bounds[(i + len).min(bounds.len() - 1)]);
    match rng.random_range(0..3) {
        0 => text.replace_range(a..b, ""),
        1 => {
            let dup = text[a..b].to_string();
            text.insert_str(b, &dup);
        }
        _ => {
            let with = if rng.random_range(0..2) == 0 {
                PIECES[rng.random_range(0..PIECES.len())].to_string()
            } else {
                // A random piece of the original spec (empty when not on char boundaries).
                let src = FLEBOT2_TOML;
                let s = rng.random_range(0..src.len());
                let e = (s + rng.random_range(0..30)).min(src.len());
                src.get(s..e).unwrap_or("").to_string()
            };
            text.replace_range(a..b, &with);
        }
    }
}

#[test]
fn mutations_never_panic() {
    let mut rng = SmallRng::seed_from_u64(0x9E37_79B9_7F4A_7C15);
    let mut failures = Vec::new();
    let mut rejected = 0;
    let cases = 600;
    for case in 0..cases {
        let mut text = FLEBOT2_TOML.to_string();
        for _ in 0..1 + rng.random_range(0..3) {
            mutate(&mut rng, &mut text);
        }
        let outcome = std::panic::catch_unwind(|| match load(FILE, &text) {
            Ok(spec) => diagnostics_consistent(&text, &spec.warnings).map(|()| false),
            Err(e) => {
                if e.errors().next().is_none() {
                    return Err("a failed load without an error".to_string());
                }
                let _ = e.to_string();
                diagnostics_consistent(&text, &e.diagnostics).map(|()| true)
            }
        });
        match outcome {
            Ok(Ok(failed)) => rejected += usize::from(failed),
            Ok(Err(why)) => failures.push(format!("case {case}: {why}\n--- text:\n{text}")),
            Err(_) => failures.push(format!("case {case}: load panicked\n--- text:\n{text}")),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {cases} mutations failed; the first:\n{}",
        failures.len(),
        failures[0]
    );
    // Most mutations do break the spec: the test exercises the error paths.
    assert!(
        rejected > cases / 2,
        "only {rejected} of {cases} mutations were rejected"
    );
}
