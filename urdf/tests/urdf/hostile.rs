//! Hostile URDFs (issue 30): import scales linearly (class 2), writes only specs that load
//! and are right or refuses naming the link and the reason (class 6), says where a number is
//! wrong and what a file that is not a URDF is (class 7); export writes valid XML comments
//! whatever the spec's path (class 8). Each case is built here, not stored.

use std::fmt::Write as _;
use std::time::Instant;

use flebot_urdf::{self as urdf, ImportOptions, UrdfError};

const INERTIAL: &str = r#"<inertial><origin xyz="0.01 0 0" rpy="0 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;

fn revolute(name: &str, parent: &str, child: &str, xyz: &str, axis: &str) -> String {
    format!(
        r#"<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/><origin xyz="{xyz}" rpy="0 0 0"/><axis xyz="{axis}"/><limit lower="-3" upper="3" effort="10" velocity="1"/></joint>"#
    )
}

fn fixed(name: &str, parent: &str, child: &str, xyz: &str) -> String {
    format!(
        r#"<joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/><origin xyz="{xyz}" rpy="0 0 0.0001"/></joint>"#
    )
}

/// A three-joint arm base → l1 → l2 → l3 (the tip), each link's inertial given by `inertial`
/// (the link's name → its `<inertial>`), the axes by `axes`.
fn arm(inertial: &dyn Fn(&str) -> String, axes: [&str; 3]) -> String {
    let mut s =
        String::from("<?xml version=\"1.0\"?>\n<robot name=\"arm\">\n<link name=\"base\"/>\n");
    for l in ["l1", "l2", "l3"] {
        let _ = writeln!(s, "<link name=\"{l}\">{}</link>", inertial(l));
    }
    let _ = writeln!(s, "{}", revolute("j1", "base", "l1", "0 0 0.1", axes[0]));
    let _ = writeln!(s, "{}", revolute("j2", "l1", "l2", "0.3 0 0", axes[1]));
    let _ = writeln!(s, "{}", revolute("j3", "l2", "l3", "0.3 0.05 0", axes[2]));
    s.push_str("</robot>\n");
    s
}

fn import_text(text: &str, edit: impl FnOnce(&mut ImportOptions)) -> Result<String, UrdfError> {
    let u = urdf::parse("hostile.urdf", text)?;
    let mut opts = ImportOptions::new("hostile.urdf");
    edit(&mut opts);
    Ok(urdf::import(&u, &opts)?.to_toml())
}

/// The import's spec loads, and its check finds nothing wrong.
fn loads_and_checks(toml: &str) -> flebot_model_spec::Spec {
    let spec = flebot_model_spec::load("imported.toml", toml)
        .unwrap_or_else(|e| panic!("the imported spec does not load:\n{e}\n{toml}"));
    let bad: Vec<String> = flebot_model_spec::units::check(&spec)
        .iter()
        .filter(|d| d.severity == flebot_model_spec::Severity::Error)
        .map(|d| d.to_string())
        .collect();
    assert!(bad.is_empty(), "{bad:?}");
    spec
}

fn refused(text: &str, edit: impl FnOnce(&mut ImportOptions), wants: &[&str]) {
    let e = match import_text(text, edit) {
        Ok(t) => panic!("imported, not refused:\n{t}"),
        Err(e) => e.to_string(),
    };
    for w in wants {
        assert!(e.contains(w), "`{w}` not in: {e}");
    }
}

fn plain(_: &str) -> String {
    INERTIAL.to_string()
}

const AXES: [&str; 3] = ["0 0 1", "0 1 0", "0 1 0"];

// ---- class 2: scaling ----

/// A revolute joint, a fixed chain of `n` links on a branch (composed onto its parent as
/// one body) or on the path to the tip, and a revolute joint to the tip; link names that all
/// sanitise alike (`f-1-x`, `f.1.x`, … → `f_1_x`) when `alike`.
fn long_chain(n: usize, on_path: bool, alike: bool) -> String {
    let mut s =
        String::from("<?xml version=\"1.0\"?>\n<robot name=\"long\">\n<link name=\"base\"/>\n");
    let _ = writeln!(s, "<link name=\"l0\">{INERTIAL}</link>");
    let _ = writeln!(s, "{}", revolute("j1", "base", "l0", "0 0 0.1", "0 0 1"));
    let seps = ['-', '.', ':', '+', '~', '!', '@', '$', '%', '^', '(', ')'];
    let name = |k: usize| {
        if alike {
            let (a, b, c) = (seps[k % 12], seps[(k / 12) % 12], seps[(k / 144) % 12]);
            format!("f{a}{b}{c}x{}", k / 1728)
        } else {
            format!("f{k}")
        }
    };
    let mut prev = "l0".to_string();
    for k in 0..n {
        let l = name(k);
        let _ = writeln!(
            s,
            "<link name=\"{l}\"><inertial><mass value=\"0.01\"/><inertia ixx=\"1e-5\" ixy=\"0\" ixz=\"0\" iyy=\"1e-5\" iyz=\"0\" izz=\"1e-5\"/></inertial></link>"
        );
        let _ = writeln!(s, "{}", fixed(&format!("j{l}"), &prev, &l, "0.001 0 0"));
        prev = l;
    }
    let tip_parent = if on_path { prev } else { "l0".to_string() };
    let _ = writeln!(s, "<link name=\"tip\">{INERTIAL}</link>");
    let _ = writeln!(
        s,
        "{}",
        revolute("j2", &tip_parent, "tip", "0.1 0 0", "0 1 0")
    );
    s.push_str("</robot>\n");
    s
}

#[test]
fn a_long_fixed_chain_imports_in_linear_time() {
    // 20 000 fixed links (about 5 MB): before, the walks up from every link took 109 s in
    // release for a file like it; now about 3 s.
    let text = long_chain(20_000, false, false);
    assert!(text.len() > 4 << 20, "{} bytes", text.len());
    let t0 = Instant::now();
    let toml = import_text(&text, |_| {}).unwrap();
    let took = t0.elapsed();
    let spec = loads_and_checks(&toml);
    assert_eq!(spec.n_r(), 2);
    // The branch is one body: l0's own, the branch's composite, the tip's.
    assert_eq!(spec.bodies.len(), 3, "{toml}");
    assert!(took.as_secs() < 30, "{took:?}");
}

#[test]
fn many_names_that_sanitise_alike_on_a_long_path_are_refused_at_once() {
    // 6 000 fixed links on the path to the tip, their names alike once sanitised: before, the
    // names' scope probed every suffix (quadratic, more than 120 s), then wrote a spec of
    // 6 002 frames that check refused.
    let text = long_chain(6_000, true, true);
    let t0 = Instant::now();
    let e = import_text(&text, |_| {}).unwrap_err().to_string();
    assert!(t0.elapsed().as_secs() < 30, "{:?}", t0.elapsed());
    for w in ["link `tip`", "6002 frames", "at most 256", "--tip"] {
        assert!(e.contains(w), "`{w}` not in: {e}");
    }
}

// ---- class 6: what import writes loads and is right, or is refused with the link ----

#[test]
fn names_longer_than_the_spec_allows_are_cut_and_load() {
    let long = "a_very_long_link_name_from_a_generator_that_never_stopped_writing_".repeat(3);
    let text = arm(&plain, AXES)
        .replace("\"l2\"", &format!("\"{long}2\""))
        .replace("\"j2\"", &format!("\"{long}j2\""));
    let toml = import_text(&text, |o| {
        o.flexible = vec![urdf::parse_flexible(&format!("{long}2=20")).unwrap()]
    })
    .unwrap();
    let spec = loads_and_checks(&toml);
    assert_eq!((spec.n_r(), spec.n_f()), (3, 2));
    // The URDF's name is kept where a reader looks for it.
    assert!(toml.contains(&format!("URDF link \"{long}2\"")), "{toml}");
}

#[test]
fn inertias_no_rigid_body_has_are_refused_naming_the_link() {
    fn with(
        ixx: &'static str,
        ixy: &'static str,
        iyy: &'static str,
        izz: &'static str,
        mass: &'static str,
    ) -> impl Fn(&str) -> String {
        move |l: &str| {
            if l == "l2" {
                format!(
                    r#"<inertial><mass value="{mass}"/><inertia ixx="{ixx}" ixy="{ixy}" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>"#
                )
            } else {
                INERTIAL.to_string()
            }
        }
    }
    // Not positive semi-definite: every diagonal entry positive, an eigenvalue negative.
    refused(
        &arm(&with("1", "2", "1", "1", "1"), AXES),
        |_| {},
        &["link `l2`", "not positive semi-definite"],
    );
    // Positive definite, but I1 + I2 < I3.
    refused(
        &arm(&with("1", "0", "1", "3", "1"), AXES),
        |_| {},
        &["link `l2`", "triangle inequality"],
    );
    // A tensor without a mass: dropped before (M off by 17-24 % against Pinocchio).
    refused(
        &arm(&with("0.01", "0", "0.01", "0.01", "0"), AXES),
        |_| {},
        &["link `l2`", "mass 0 kg with a non-zero inertia"],
    );
    // The edge cases a real body has: a thin rod (I1 = 0, I2 = I3), a point mass.
    for ok in [
        with("0", "0", "0.01", "0.01", "1"),
        with("0", "0", "0", "0", "1"),
    ] {
        loads_and_checks(&import_text(&arm(&ok, AXES), |_| {}).unwrap());
    }
}

#[test]
fn absurd_axes_are_written_as_directions_and_load() {
    for axis in ["1e200 0 0", "0 1e-300 0", "0 0 -1e-9", "3e7 4e7 0"] {
        let toml = import_text(&arm(&plain, ["0 0 1", axis, "0 1 0"]), |_| {})
            .unwrap_or_else(|e| panic!("{axis}: {e}"));
        loads_and_checks(&toml);
    }
    refused(
        &arm(&plain, ["0 0 1", "0 0 0", "0 1 0"]),
        |_| {},
        &["joint `j2`", "has no direction"],
    );
}

#[test]
fn absurd_stiffnesses_are_refused_naming_the_flag() {
    for ei in ["1e300", "1e-300"] {
        refused(
            &arm(&plain, AXES),
            |o| o.flexible = vec![urdf::parse_flexible(&format!("l2={ei}")).unwrap()],
            &["--flexible l2", "link `l2`", "3 EI/L^3"],
        );
    }
}

#[test]
fn more_frames_than_a_spec_holds_are_refused_naming_the_tip() {
    let text = long_chain(300, true, false);
    refused(&text, |_| {}, &["link `tip`", "302 frames", "at most 256"]);
}

#[test]
fn a_free_mimic_joint_is_refused_and_a_mimic_follows_its_locked_leader() {
    let mimic = |text: String| {
        text.replace(
            r#"<child link="l3"/>"#,
            r#"<child link="l3"/><mimic joint="j2" multiplier="2" offset="0.1"/>"#,
        )
    };
    refused(
        &mimic(arm(&plain, AXES)),
        |_| {},
        &["joint `j3`", "<mimic joint=\"j2\">"],
    );
    let toml = import_text(&mimic(arm(&plain, AXES)), |o| {
        o.lock = vec![urdf::parse_lock("j2=0.5").unwrap()]
    })
    .unwrap();
    let spec = loads_and_checks(&toml);
    assert_eq!(spec.n_r(), 1);
    assert!(
        toml.contains("(q = 2.0 q_j2 + 0.1) with `j2` locked at 0.5"),
        "{toml}"
    );
}

// ---- class 7: errors that say where ----

#[test]
fn number_errors_name_the_line_the_element_and_the_attribute() {
    let base = arm(&plain, AXES);
    for (from, to, wants) in [
        (
            r#"<origin xyz="0.3 0 0""#,
            r#"<origin xyz="0.3 0""#,
            &[
                "line 8",
                "<origin xyz=\"0.3 0\">",
                "expected 3 numbers, found 2",
            ][..],
        ),
        (
            r#"<mass value="1"/>"#,
            r#"<mass value=""/>"#,
            &["line 4", "<mass value=\"\">", "expected 1 number, found 0"][..],
        ),
        (
            r#"effort="10""#,
            r#"effort="ten""#,
            &["line 7", "<limit effort=\"ten\">", "`ten` is not a number"][..],
        ),
        (
            r#"<axis xyz="0 1 0"/>"#,
            r#"<axis xyz="0 1 0 0"/>"#,
            &["line 8", "<axis xyz=", "expected 3 numbers, found 4"][..],
        ),
    ] {
        let text = base.replacen(from, to, 1);
        assert_ne!(text, base, "{from}");
        let e = urdf::parse("bad.urdf", &text).unwrap_err().to_string();
        for w in wants {
            assert!(e.contains(w), "`{w}` not in: {e}");
        }
    }
}

#[test]
fn numbers_that_are_not_finite_are_refused_naming_the_line() {
    // Found by the fuzz target urdf_import (fuzz/REPORT.md): an infinite rpy of a fixed joint
    // off the chain to the tip made a branch's centre of mass NaN, and the spec did not load.
    let base = arm(
        &|l| {
            if l == "l2" {
                INERTIAL.to_string()
            } else {
                String::new()
            }
        },
        AXES,
    );
    let branch = format!(
        "{}\n<link name=\"side\">{INERTIAL}</link>\n</robot>",
        fixed("side_joint", "l1", "side", "0.2 0.2 0.2")
    );
    let base = base.replacen("</robot>", &branch, 1);
    assert!(import_text(&base, |_| {}).is_ok());
    for (from, to, bad) in [
        (r#"rpy="0 0 0.0001""#, r#"rpy="-0.4 inf 0.1""#, "inf"),
        (r#"rpy="0 0 0.0001""#, r#"rpy="nan 0 0""#, "nan"),
        (r#"xyz="0.2 0.2 0.2""#, r#"xyz="0.2 1e999 0.2""#, "1e999"),
        (r#"<mass value="1"/>"#, r#"<mass value="-inf"/>"#, "-inf"),
        (r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 NaN 0"/>"#, "NaN"),
    ] {
        let text = base.replacen(from, to, 1);
        assert_ne!(text, base, "{from}");
        let e = urdf::parse("bad.urdf", &text).unwrap_err().to_string();
        for w in [
            "bad.urdf",
            "line ",
            &format!("`{bad}` is not a finite number"),
        ] {
            assert!(e.contains(w), "`{w}` not in: {e}");
        }
    }
    // An infinite limit is no limit (the import writes no driver limit for it).
    let open = base.replacen(r#"effort="10""#, r#"effort="inf""#, 1);
    assert!(urdf::parse("open.urdf", &open).is_ok());
}

#[test]
fn files_that_are_not_urdf_are_called_what_they_are() {
    let xacro = "<?xml version=\"1.0\"?>\n<robot name=\"r\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\">\n<xacro:macro name=\"m\" params=\"x\"><link name=\"${x}\"/></xacro:macro>\n<xacro:m x=\"a\"/>\n</robot>\n";
    let sdf = "<?xml version=\"1.0\"?>\n<!-- a world -->\n<sdf version=\"1.6\"><model name=\"m\"/></sdf>\n";
    for (text, wants) in [
        (xacro, &["unexpanded xacro", "xacro FILE"][..]),
        (sdf, &["line 3", "root element is <sdf>", "not a URDF"][..]),
        ("", &["empty"][..]),
        ("just text", &["no XML element"][..]),
    ] {
        let e = urdf::parse("x.urdf", text).unwrap_err().to_string();
        for w in wants {
            assert!(e.contains(w), "`{w}` not in: {e}");
        }
    }
    // An expanded URDF keeps the xacro namespace declaration: it imports.
    let expanded = arm(&plain, AXES).replace(
        "<robot name=\"arm\">",
        "<robot name=\"arm\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\">",
    );
    loads_and_checks(&import_text(&expanded, |_| {}).unwrap());
}

#[test]
fn a_tip_that_never_moves_is_refused_naming_it() {
    // One joint about z, and the tip on its axis: before, "sigma(1, 1) of `control_tick` has
    // a constant that is not finite" from `check`.
    let text = format!(
        "<robot name=\"r\">\n<link name=\"base\"/>\n<link name=\"l1\">{INERTIAL}</link>\n<link name=\"tip\">{INERTIAL}</link>\n{}\n{}\n</robot>\n",
        revolute("j1", "base", "l1", "0 0 0.1", "0 0 1"),
        fixed("tool", "l1", "tip", "0 0 0.4").replace("0.0001", "0")
    );
    refused(
        &text,
        |_| {},
        &["link `tip`", "the tip never moves", "--tip"],
    );
}

// ---- class 8: export's comments ----

#[test]
fn export_of_a_path_with_dashes_writes_valid_comments_that_import_again() {
    let toml = import_text(&arm(&plain, AXES), |_| {}).unwrap();
    for path in ["a--b.toml", "x---y-", "--", "-", "a-->b<!--c.toml"] {
        let spec = flebot_model_spec::load(path, &toml).unwrap();
        let xml = urdf::export(&spec).unwrap();
        for c in xml.split("<!--").skip(1) {
            let body = &c[..c.find("-->").expect("a closed comment")];
            assert!(
                !body.contains("--") && !body.ends_with('-'),
                "{path}: comment `{body}`"
            );
        }
        let again = import_text(&xml, |_| {}).unwrap_or_else(|e| panic!("{path}: {e}\n{xml}"));
        loads_and_checks(&again);
    }
}
