fn main() {
    for (n, t) in [
        (model_spec::FLEBOT2_PATH, model_spec::FLEBOT2_TOML),
        (model_spec::PLANAR2_PATH, model_spec::PLANAR2_TOML),
    ] {
        match model_spec::load(n, t) {
            Ok(s) => {
                println!(
                    "{} ok: {} defs, {} warnings",
                    s.name,
                    s.definitions.len(),
                    s.warnings.len()
                );
                for w in &s.warnings {
                    print!("{w}");
                }
            }
            Err(e) => println!("{e}"),
        }
    }
    let bad = model_spec::FLEBOT2_TOML
        .replace("'L2 * C2 - ey2 * S2'", "'L2 * * C2 - ey2 * S2'")
        .replace("Kc2 = 'G2J2 / L2'", "Kc2 = 'G2J2 / L22 + sinh(x)'");
    if let Err(e) = model_spec::load("bad.toml", &bad) {
        println!("{e}");
    }
}
