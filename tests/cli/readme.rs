//! README's "Your own arm" section shows the example crate's files word for word, so that
//! what a user copies is what CI builds and runs (`.ci/run` also checks the printed line).

fn readme() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap()
}

#[test]
fn readme_shows_the_own_arm_files_verbatim() {
    let readme = readme();
    let section = &readme[readme
        .find("## Your own arm")
        .expect("a section \"Your own arm\"")..];
    for (file, fence) in [
        ("Cargo.toml", "```toml\n"),
        ("build.rs", "```rust\n"),
        ("src/main.rs", "```rust\n"),
    ] {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/own-arm/").to_string() + file;
        let text = std::fs::read_to_string(&path).unwrap();
        let block = format!("{fence}{text}```\n");
        assert!(
            section.contains(&block),
            "README's \"Your own arm\" does not show examples/own-arm/{file} verbatim"
        );
    }
}
