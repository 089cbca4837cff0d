//! `import` and `export` of the fixtures of benches/peer/urdf: each imports to a spec that
//! validates and reproduces Pinocchio's stored reference values (M, h, g, tip J and p at e = 0,
//! to 1e-10); a link made flexible changes nothing at e = 0; export → import gives the same M,
//! g, J, h, p.

use crate::common::*;

use flebot_urdf::{self as urdf, ImportOptions};

#[test]
fn fixtures_import_validate_and_match_pinocchio() {
    for (urdf_name, reference, armature) in [
        ("arm6.urdf", "arm6.pinocchio.json", None),
        ("arm3.urdf", "arm3.pinocchio.json", None),
        (
            "planar2.urdf",
            "planar2.pinocchio.json",
            Some(vec![0.2, 0.05]),
        ),
    ] {
        let text = import(urdf_name, |o| o.armature = armature.clone()).unwrap();
        let spec = load(&text);
        assert!(spec.chain.is_some());
        assert_eq!(spec.n_f(), 0);
        let bad: Vec<String> = flebot_model_spec::units::check(&spec)
            .iter()
            .map(|d| d.to_string())
            .collect();
        assert!(bad.is_empty(), "{urdf_name}: {bad:?}");
        let w = worst_against_reference(&spec, reference);
        assert!(w <= 1e-10, "{urdf_name}: differs from Pinocchio by {w:e}");
    }
}

#[test]
fn planar2_without_its_armature_does_not_match() {
    // The comparison can fail: planar2's reference has the rotor inertias on M's diagonal.
    let spec = load(&import("planar2.urdf", |_| {}).unwrap());
    let w = worst_against_reference(&spec, "planar2.pinocchio.json");
    assert!(
        w > 0.1,
        "planar2 without --armature is within {w:e} of the reference"
    );
}

#[test]
fn flexible_link_changes_nothing_at_zero_deflection() {
    let text = import("arm3.urdf", |o| {
        o.flexible = vec![urdf::parse_flexible("a2=20,30,15").unwrap()]
    })
    .unwrap();
    let spec = load(&text);
    assert_eq!(
        spec.deflections
            .iter()
            .map(|c| c.name.as_str())
            .collect::<Vec<_>>(),
        ["a2_y", "a2_z", "a2_twist"]
    );
    // The elastic energy is the beam's: K22 = diag(3 EIy/L³, 3 EIz/L³, GJ/L).
    let q = flebot_codegen::derive(&spec, &Default::default()).unwrap();
    let interp = flebot_codegen::Interpreter::new(&q);
    let vars = flebot_codegen::interp::var_values(
        &q,
        &[0.1, 0.2, 0.3],
        &[0.0; 3],
        &[0.0; 3],
        &[0.0; 3],
        &|_| None,
    );
    let k = interp
        .program("stiffness")
        .unwrap()
        .eval::<f64>(&vars)
        .unwrap();
    let k = k.into_iter().find(|v| v.name == "K22").unwrap();
    let l = (0.45f64.powi(2) + 0.012f64.powi(2) + 0.02f64.powi(2)).sqrt();
    for (i, want) in [3.0 * 20.0 / l.powi(3), 3.0 * 30.0 / l.powi(3), 15.0 / l]
        .iter()
        .enumerate()
    {
        assert!((k.at(i, i) - want).abs() <= 1e-9 * want, "K22[{i}]");
    }
    let w = worst_against_reference(&spec, "arm3.pinocchio.json");
    assert!(
        w <= 1e-10,
        "arm3 with a2 flexible differs from Pinocchio at e = 0 by {w:e}"
    );
}

#[test]
fn export_then_import_gives_the_same_model() {
    let spec_text = import("arm6.urdf", |_| {}).unwrap();
    round_trip(&spec_text, |_| {}, 1e-12);
}

/// Export `spec_text`, import the URDF again with `edit`, and compare M, h, g, J, p at e = 0
/// at a few configurations.
fn round_trip(spec_text: &str, edit: impl FnOnce(&mut ImportOptions), tol: f64) -> String {
    let spec = load(spec_text);
    let exported = urdf::export(&spec).unwrap();
    let robot = urdf::parse("exported.urdf", &exported).unwrap();
    let mut opts = ImportOptions::new("exported.urdf");
    edit(&mut opts);
    let again = load(&urdf::import(&robot, &opts).unwrap().to_toml());
    let (a, b) = (Quantities::new(&spec), Quantities::new(&again));
    let n = spec.n_r();
    for k in 0..4 {
        let theta: Vec<f64> = (0..n)
            .map(|i| ((k * 7 + i * 3) as f64).sin() * 2.0)
            .collect();
        let rate: Vec<f64> = (0..n).map(|i| ((k * 5 + i * 11) as f64).cos()).collect();
        for ((key, x), (_, y)) in a.at(&theta, &rate).into_iter().zip(b.at(&theta, &rate)) {
            let r = rel(&y, &x);
            assert!(r <= tol, "{key} differs by {r:e} at {theta:?}");
        }
    }
    exported
}

#[test]
fn export_of_two_bodies_on_one_frame_and_one_on_the_base() {
    // A second body on frame j3 becomes a link of its own on a fixed joint; a body on the
    // base goes to base_link (and, the root being fixed, changes nothing).
    let text = import("arm3.urdf", |_| {}).unwrap().replacen(
        "[energy]",
        "[[bodies]]\nname = \"extra\"\nmass = 'a3_m'\nframe = \"j3\"\nposition = ['a3_cx', 'a3_cz', 'a3_cy']\n\
         inertia = [['a3_iyy', '0', '0'], ['0', 'a3_izz', '0'], ['0', '0', 'a3_ixx']]\n\n\
         [[bodies]]\nname = \"plinth\"\nmass = 'a3_m'\nframe = \"base\"\n\n[energy]",
        1,
    );
    let urdf_text = round_trip(&text, |_| {}, 1e-12);
    assert!(
        urdf_text.contains("<link name=\"extra_body\">"),
        "{urdf_text}"
    );
    assert!(urdf_text.contains("a second body on frame"), "{urdf_text}");
}

#[test]
fn export_of_the_chain_written_flebot2_imports_back_at_zero_deflection() {
    // The rotors and gravity that URDF cannot hold are given back to the import; the beams
    // are fixed joints at [L, 0, 0], the lumped bodies point masses on them.
    let text =
        std::fs::read_to_string(std::path::Path::new(ROOT).join("models/flebot2_chain.toml"))
            .unwrap();
    let urdf_text = round_trip(
        &text,
        |o| {
            o.armature = Some(vec![0.326, 0.326, 0.041]);
            o.gravity = [9.8062, 0.0, 0.0];
        },
        1e-12,
    );
    assert!(urdf_text.contains("armature=\"0.326 0.326 0.041\""));
    assert!(urdf_text.contains("gravity=\"9.8062 0.0 0.0\""));
}
