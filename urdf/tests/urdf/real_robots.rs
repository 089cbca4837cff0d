//! The real robots' URDFs of benches/peer/urdf (UR5 and Panda from `example-robot-data`, the
//! KUKA iiwa from `pybullet_data`; LICENSES.md there) imported as a user would, against
//! Pinocchio 4.1.0's M, h, g, tip J and p stored beside them (`*.pinocchio.json`, made with
//! the same tip and locks by `benches/peer/pinocchio_peer.py`), to 1e-10 at e = 0.

use crate::common::*;

#[test]
fn real_robots_match_pinocchio() {
    for (urdf, flags, reference) in [
        ("ur5.urdf", &[][..], "ur5.pinocchio.json"),
        (
            "panda.urdf",
            &["--lock", "panda_finger_joint1"][..],
            "panda.pinocchio.json",
        ),
        ("iiwa.urdf", &[][..], "iiwa.pinocchio.json"),
        // The arms of issue 26 with their forearm flexible, at e = 0.
        (
            "ur5.urdf",
            &["--flexible", "forearm_link=150"][..],
            "ur5.pinocchio.json",
        ),
        (
            "panda.urdf",
            &[
                "--lock",
                "panda_finger_joint1",
                "--flexible",
                "panda_link4=120",
            ][..],
            "panda.pinocchio.json",
        ),
    ] {
        let t = std::time::Instant::now();
        let spec = load(&import_with(urdf, flags, |_| {}).unwrap());
        let w = worst_against_reference(&spec, reference);
        eprintln!("{urdf}: {w:e} in {:.1} s", t.elapsed().as_secs_f64());
        assert!(w <= 1e-10, "{urdf}: differs from Pinocchio by {w:e}");
    }
}
