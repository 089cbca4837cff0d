//! Replays the checked-in inputs of the `urdf_import` and `experiment_loader` fuzz targets
//! (`fuzz/corpus/<target>/*`) through the same harness functions the cargo-fuzz targets call
//! (`fuzz/harness_urdf.rs`), on the stable toolchain, in `cargo test --workspace`; and a
//! few thousand structure-aware URDFs from a seeded generator, so that the property (an
//! import returns normally, and what it writes loads, checks and exports) is tested on every
//! run, not only under the fuzzer.

#[path = "../../../fuzz/harness_urdf.rs"]
mod harness_urdf;

use std::path::Path;

fn replay(target: &str, run: fn(&[u8])) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../fuzz/corpus")
        .join(target);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{} is empty", dir.display());
    for f in &files {
        let data = std::fs::read(f).unwrap();
        eprintln!("{}", f.display());
        run(&data);
    }
}

#[test]
fn fuzz_corpus_urdf_import() {
    replay("urdf_import", harness_urdf::urdf_import);
}

#[test]
fn fuzz_corpus_experiment_loader() {
    replay("experiment_loader", harness_urdf::experiment_loader);
}

#[test]
fn seeded_structure_aware_urdfs_import_or_are_refused() {
    // A xorshift stream of inputs: 1000 URDFs of 1 to 10 links.
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut imported = 0;
    for _ in 0..1000 {
        let len = 20 + (x % 200) as usize;
        let data: Vec<u8> = (0..len)
            .map(|_| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 24) as u8
            })
            .collect();
        let (text, opts) = harness_urdf::urdf_case(&data);
        match flebot_urdf::parse("fuzz.urdf", &text).and_then(|u| flebot_urdf::import(&u, &opts)) {
            Ok(_) => imported += 1,
            Err(e) if std::env::var_os("FUZZ_DEBUG").is_some() => eprintln!("WHY {e}"),
            Err(_) => {}
        }
        harness_urdf::urdf_import(&data);
    }
    // The generator reaches the import's writing, not only its refusals.
    eprintln!("{imported} of 1000 imported");
    assert!(imported > 60, "only {imported} of 1000 imported");
}
