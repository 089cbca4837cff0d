//! Op counts, module size and generation time of specs, without building the `flebot`
//! command: `cargo run --release -p flebot-codegen --example codegen_stats -- SPEC...`
//! (`FLEBOT_DYNAMICS=lagrange` forces the Lagrangian path of a chain spec;
//! `FLEBOT_FORWARD=articulated|ldlt` the forward dynamics' method on the recursive path;
//! `FLEBOT_CODE_DIR=DIR` writes each module to `DIR/<name>.rs`).

fn main() {
    for path in std::env::args().skip(1) {
        let text = std::fs::read_to_string(&path).expect("read the spec");
        let mut spec = flebot_model_spec::load(&path, &text).expect("a valid spec");
        if let (Ok("lagrange"), Some(c)) = (
            std::env::var("FLEBOT_DYNAMICS").as_deref(),
            spec.chain.as_mut(),
        ) {
            c.dynamics = Some(flebot_model_spec::DynamicsPath::Lagrange);
        }
        if let Some(c) = spec.chain.as_mut() {
            match std::env::var("FLEBOT_FORWARD").as_deref() {
                Ok("ldlt") => c.forward = Some(flebot_model_spec::ForwardMethod::Ldlt),
                Ok("articulated") => {
                    c.forward = Some(flebot_model_spec::ForwardMethod::Articulated)
                }
                _ => {}
            }
        }
        let t = std::time::Instant::now();
        let m = flebot_codegen::derive(&spec, &Default::default()).expect("derivation");
        let derived = t.elapsed();
        drop(m);
        let t = std::time::Instant::now();
        let g = flebot_codegen::generate(&spec, &path).expect("generation");
        let dt = t.elapsed();
        if let Some(dir) = std::env::var_os("FLEBOT_CODE_DIR") {
            let out = std::path::Path::new(&dir).join(format!("{}.rs", spec.name));
            std::fs::write(&out, &g.code).expect("write the module");
        }
        let total: usize = g.op_counts.values().map(|c| c.total()).sum();
        let pick = |n: &str| g.op_counts.get(n).map_or(0, |c| c.total());
        println!(
            "{path}: {} bytes, {total} ops, {:.0} ms (derive {:.0} ms); M {} h {} g {} fd {} J {} terms {} tip {} bodies {} V {}",
            g.code.len(),
            dt.as_secs_f64() * 1e3,
            derived.as_secs_f64() * 1e3,
            pick("mass_matrix"),
            pick("coriolis"),
            pick("gravity"),
            pick("forward_dynamics"),
            pick("jacobians"),
            pick("control_terms"),
            pick("tip_position"),
            pick("body_positions"),
            pick("potential"),
        );
    }
}
