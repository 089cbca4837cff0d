//! `--beam-rotation small-angle|cayley`: the `[chain] beam_rotation` key an import writes.

use crate::common::*;

use flebot_urdf::{parse_beam_rotation, UrdfError};

fn chain_cayley(text: &str) -> bool {
    let spec = flebot_model_spec::load("imported.toml", text).unwrap_or_else(|e| panic!("{e}"));
    spec.chain.expect("a [chain]").cayley
}

#[test]
fn cayley_writes_the_key_and_the_spec_loads_with_it() {
    let flex = ["--flexible", "forearm_link=150"];
    let plain = import_with("ur5.urdf", &flex, |_| {}).unwrap();
    assert!(!plain.contains("beam_rotation"), "no key by default");
    assert!(!chain_cayley(&plain));
    let small = [&flex[..], &["--beam-rotation", "small-angle"]].concat();
    assert_eq!(import_with("ur5.urdf", &small, |_| {}).unwrap(), plain);
    let cayley = [&flex[..], &["--beam-rotation", "cayley"]].concat();
    let text = import_with("ur5.urdf", &cayley, |_| {}).unwrap();
    assert!(text.contains("\nbeam_rotation = \"cayley\"\n"), "{text}");
    assert!(chain_cayley(&text));
}

#[test]
fn a_bad_word_or_cayley_without_a_beam_is_a_flag_error() {
    assert!(parse_beam_rotation("cayley").unwrap());
    assert!(!parse_beam_rotation(" small-angle ").unwrap());
    for bad in ["Cayley", "small_angle", "", "exact"] {
        let e = parse_beam_rotation(bad).unwrap_err();
        assert!(matches!(&e, UrdfError::BadFlag { flag, .. } if flag == "--beam-rotation"));
        assert!(e.to_string().contains("small-angle or cayley"), "{e}");
    }
    let e = import_with("ur5.urdf", &["--beam-rotation", "cayley"], |_| {}).unwrap_err();
    assert!(
        matches!(&e, UrdfError::BadFlag { flag, .. } if flag == "--beam-rotation"),
        "{e}"
    );
    assert!(e.to_string().contains("no link is --flexible"), "{e}");
}
