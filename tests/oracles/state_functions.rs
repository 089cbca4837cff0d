//! The generated functions of the state alone (θ, e, θ̇, ė), from the one table of generated
//! functions (`flebot_runtime::functions::FUNCTIONS`): the scratch programs of
//! `generated_compiles` and `random_specs` call each of them, so a new entry in the table is
//! covered there without editing either test.

use flebot_runtime::functions::{FunctionDesc, FUNCTIONS};

/// The short names the scratch programs give the state's arguments.
fn short(input: &str) -> Option<&'static str> {
    match input {
        "theta" => Some("th"),
        "e" => Some("e"),
        "theta_dot" => Some("thd"),
        "e_dot" => Some("ed"),
        _ => None,
    }
}

/// The table's functions whose inputs are all of the state, in the table's order.
pub fn of_the_state() -> Vec<&'static FunctionDesc> {
    FUNCTIONS
        .iter()
        .filter(|f| f.inputs.iter().all(|i| short(i.name).is_some()))
        .collect()
}

/// One `d!(name(th, e, …) => out1, out2, …);` line per function of the state: the scratch
/// programs' macro `d!` calls the generated method with fresh outputs and prints them.
pub fn dump_calls() -> String {
    let mut s = String::new();
    for f in of_the_state() {
        let args: Vec<&str> = f.inputs.iter().filter_map(|i| short(i.name)).collect();
        let outs: Vec<&str> = f.outputs.iter().map(|o| o.arg).collect();
        s.push_str(&format!(
            "        d!({}({}) => {});\n",
            f.name,
            args.join(", "),
            outs.join(", ")
        ));
    }
    s
}
