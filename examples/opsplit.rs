fn main() {
    let spec = flebot_model_spec::load(
        "flebot2",
        &std::fs::read_to_string("models/flebot2.toml").unwrap(),
    )
    .unwrap();
    let model = flebot_codegen::derive(&spec, &Default::default()).unwrap();
    let f = model.function("control_tick_spec").unwrap();
    let all = model.graph.op_count(&f.roots());
    println!("all {all}");
    for o in &f.outputs {
        let r: Vec<_> = o.mat.data.clone();
        println!("{:10} alone {}", o.name, model.graph.op_count(&r));
        let rest: Vec<_> = f
            .outputs
            .iter()
            .filter(|x| x.name != o.name)
            .flat_map(|x| x.mat.data.clone())
            .chain(f.guards.iter().map(|g| g.node))
            .collect();
        println!(
            "{:10} marginal {}",
            o.name,
            all.total() - model.graph.op_count(&rest).total()
        );
    }
    let ct = model.function("control_terms").unwrap();
    for o in &ct.outputs {
        println!(
            "ct {:14} alone {}",
            o.name,
            model.graph.op_count(&o.mat.data)
        );
    }
}
