//! `--lock`, `<mimic>` joints, the default tip and branches off the chain: locked joints at a
//! value and composed branches reproduce Pinocchio's reduced models (to 1e-10 at e = 0), a
//! branch composed onto its parent gives the same model as the branch kept as fixed frames,
//! and what cannot be imported is refused naming the joint and its line.

use crate::common::*;

use flebot_urdf::UrdfError;

#[test]
fn locked_joints_match_pinocchio_reduced_models() {
    // A revolute joint on the path locked at 0.7 rad (a fixed frame turned by it), and the
    // Panda's fingers open at 30 mm (the second by its <mimic>, locked with the first).
    for (urdf, flags, reference) in [
        (
            "arm6.urdf",
            &["--lock", "j3=0.7"][..],
            "arm6_j3_locked.pinocchio.json",
        ),
        (
            "panda.urdf",
            &["--lock", "panda_finger_joint1=0.03"][..],
            "panda_open.pinocchio.json",
        ),
    ] {
        let spec = load(&import_with(urdf, flags, |_| {}).unwrap());
        let w = worst_against_reference(&spec, reference);
        assert!(
            w <= 1e-10,
            "{urdf} {flags:?}: differs from Pinocchio by {w:e}"
        );
    }
    // The comparison can fail: the fingers closed against the open reference.
    let closed =
        load(&import_with("panda.urdf", &["--lock", "panda_finger_joint1"], |_| {}).unwrap());
    let w = worst_against_reference(&closed, "panda_open.pinocchio.json");
    assert!(w > 1e-6, "closed fingers within {w:e} of the open ones");
}

#[test]
fn a_mimic_joint_follows_its_locked_leader_and_says_so() {
    let u = flebot_urdf::read(&fixture("panda.urdf")).unwrap();
    let mut o = flebot_urdf::ImportOptions::new("panda.urdf");
    o.lock = vec![flebot_urdf::parse_lock("panda_finger_joint1=0.01").unwrap()];
    let imported = flebot_urdf::import(&u, &o).unwrap();
    assert_eq!(imported.notes.len(), 1, "{:?}", imported.notes);
    assert!(
        imported.notes[0].starts_with("joint `panda_finger_joint2` locked at 0.01"),
        "{:?}",
        imported.notes
    );
    assert_eq!(imported.spec.joints.len(), 7);
}

/// `branchy.urdf`: base → j1 → a → j2 → b → tipj → tip, and off `a` a branch of three links
/// on a fixed joint `fa` (rotated), a prismatic `fb` and a revolute `fc`; off the root a fixed
/// `plinth`. With `extra` put into joint `fc`.
fn branchy(extra: &str) -> String {
    let text = std::fs::read_to_string(fixture("branchy.urdf")).unwrap();
    let at = text.find("<joint name=\"fc\"").unwrap();
    let end = at + text[at..].find("</joint>").unwrap();
    format!("{}{extra}{}", &text[..end], &text[end..])
}

fn import_text(
    text: &str,
    edit: impl FnOnce(&mut flebot_urdf::ImportOptions),
) -> Result<String, UrdfError> {
    let u = flebot_urdf::parse("branchy.urdf", text)?;
    let mut o = flebot_urdf::ImportOptions::new("branchy.urdf");
    edit(&mut o);
    Ok(flebot_urdf::import(&u, &o)?.to_toml())
}

fn locks<'a>(list: &'a [&'a str]) -> impl FnOnce(&mut flebot_urdf::ImportOptions) + 'a {
    move |o| {
        o.lock = list
            .iter()
            .map(|l| flebot_urdf::parse_lock(l).unwrap())
            .collect()
    }
}

#[test]
fn a_branch_rides_on_its_parent_as_one_rigid_body() {
    // The branch c, d, e (fixed, prismatic at -0.02 m, revolute at 0.6 rad) composed onto link
    // a, against Pinocchio's reduced model (which merges the locked bodies by itself).
    let text = import_text(&branchy(""), locks(&["fb=-0.02", "fc=0.6"])).unwrap();
    assert!(
        text.contains(
            "URDF links `c`, `d`, `e` (the branch at joint \"fa\"): one rigid body on link \"a\""
        ),
        "{text}"
    );
    assert!(text.contains("the branch at joint `mount` (links `plinth`), off the chain to the tip hangs from the root link"), "{text}");
    let spec = load(&text);
    assert_eq!(spec.bodies.len(), 3, "a, b and the branch");
    let w = worst_against_reference(&spec, "branchy.pinocchio.json");
    assert!(w <= 1e-10, "differs from Pinocchio by {w:e}");
    // The comparison can fail: the revolute lock at another angle moves the branch's mass.
    let other = load(&import_text(&branchy(""), locks(&["fb=-0.02", "fc=0.2"])).unwrap());
    let w = worst_against_reference(&other, "branchy.pinocchio.json");
    assert!(w > 1e-6, "another lock angle within {w:e}");
}

#[test]
fn the_default_tip_is_the_end_of_the_longest_chain() {
    // UR5's file ends with its root link `world`: the tip is `ee_link` (6 free joints, first
    // in the file of the two ends at that depth).
    let text = import("ur5.urdf", |_| {}).unwrap();
    assert!(text.contains("the origin of URDF link \"ee_link\", the end of the longest chain"));
    let text = import("panda.urdf", |o| {
        o.lock = vec![flebot_urdf::parse_lock("panda_finger_joint1").unwrap()]
    })
    .unwrap();
    assert!(text.contains("URDF link \"panda_hand_tcp\""), "{text}");
}

fn err(text: &str, edit: impl FnOnce(&mut flebot_urdf::ImportOptions)) -> String {
    import_text(text, edit).unwrap_err().to_string()
}

#[test]
fn what_cannot_be_imported_is_refused_naming_it() {
    // A prismatic joint not locked, with its line and the flag that would lock it.
    let panda = flebot_urdf::read(&fixture("panda.urdf")).unwrap();
    let e = flebot_urdf::import(&panda, &flebot_urdf::ImportOptions::new("panda.urdf"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("panda.urdf:334: joint `panda_finger_joint1` is prismatic")
            && e.contains("--lock panda_finger_joint1"),
        "{e}"
    );
    let t = branchy("");
    // A free revolute joint on a branch (the default tip would be `e`: as many free joints as
    // `tip`, and more joints).
    let e = err(&t, |o| {
        locks(&["fb"])(o);
        o.tip = Some("tip".into());
    });
    assert!(
        e.contains("branchy.urdf:91: joint `fc`: a free joint on a branch off the chain to the tip (link `tip`)"),
        "{e}"
    );
    // A revolute <mimic> joint whose leader is free.
    let e = err(
        &branchy("<mimic joint=\"j1\" multiplier=\"2\"/>"),
        locks(&["fb"]),
    );
    assert!(
        e.contains("joint `fc`: <mimic joint=\"j1\">") && e.contains("--lock j1"),
        "{e}"
    );
    // Its leader locked: it is locked with it, and says so.
    let ok = import_text(
        &branchy("<mimic joint=\"fb\" multiplier=\"2\" offset=\"0.1\"/>"),
        locks(&["fb=0.25"]),
    )
    .unwrap();
    assert!(
        ok.contains("its <mimic joint=\"fb\"> (q = 2.0 q_fb + 0.1) with `fb` locked at 0.25"),
        "{ok}"
    );
    // --lock: unknown joint, a fixed joint, outside the limits, twice, no name.
    let all = "(its joints: j1, j2, tipj, fa, fb, fc, mount)";
    let e = err(&t, locks(&["nope"]));
    assert!(
        e.contains(&format!("--lock nope: the URDF has no joint `nope` {all}")),
        "{e}"
    );
    let e = err(&t, locks(&["fa"]));
    assert!(
        e.contains(
            "joint `fa` is fixed: only revolute, continuous and prismatic joints can be locked"
        ),
        "{e}"
    );
    let e = err(&t, locks(&["j2=4"]));
    assert!(
        e.contains("4.0 rad is outside joint `j2`'s limits [-3.0, 3.0]"),
        "{e}"
    );
    let e = err(&t, locks(&["fb", "fb"]));
    assert!(e.contains("locked twice"), "{e}");
    assert!(flebot_urdf::parse_lock("=1").is_err());
    assert!(flebot_urdf::parse_lock("j2=nan").is_err());
    // Every free joint locked: nothing moves.
    let e = err(&t, locks(&["j1", "j2", "fb", "fc"]));
    assert!(
        e.contains("no revolute or continuous joint (that is not locked)"),
        "{e}"
    );
    // A flexible link off the chain to the tip.
    let e = err(&t, |o| {
        locks(&["fb", "fc"])(o);
        o.flexible = vec![flebot_urdf::parse_flexible("c=10").unwrap()];
    });
    assert!(
        e.contains("link `c`: it is not on the chain to the tip"),
        "{e}"
    );
}
