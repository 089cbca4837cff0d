fn main() -> Result<(), flebot_codegen::Error> {
    flebot_codegen::compile_spec("arm.toml")
}
