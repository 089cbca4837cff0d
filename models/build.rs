// The build script the README's "Your own arm" tells a user to write, for the arms flebot
// ships. The payload variants are plant models for the simulator's payload-mismatch runs
// (parameters are folded into the code, so another payload is another module).
fn main() -> Result<(), flebot_codegen::Error> {
    flebot_codegen::compile_spec("planar2.toml")?;
    flebot_codegen::Config::new()
        .variant("flebot2_mp045", &[("mp", 0.45)])
        .variant("flebot2_mp060", &[("mp", 0.60)])
        .compile_specs(&["flebot2.toml"])
}
