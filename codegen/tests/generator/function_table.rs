//! The table of generated functions (`flebot_contract::functions`) is what derivation and
//! emission follow: for the shipped specs every entry is derived with the table's inputs,
//! outputs, shapes and fallibility, emitted as a method of `Model` with that signature, and
//! put in the `ArmModel` impl as its form says (the trait, `ControlTerms` and `Data` are
//! expanded from the same table, so the generated impl compiling in `flebot-models` closes
//! the loop).

use flebot_codegen::{derive, generate, Options};
use flebot_contract::functions::{function, Dim, Form, InputType, Part, Sizes, FUNCTIONS};

fn specs() -> Vec<flebot_model_spec::Spec> {
    [
        (
            "models/flebot2.toml",
            include_str!("../../../models/flebot2.toml"),
        ),
        (
            "models/planar2.toml",
            include_str!("../../../models/planar2.toml"),
        ),
        (
            "models/ur5_flex.toml",
            include_str!("../../../models/ur5_flex.toml"),
        ),
    ]
    .into_iter()
    .map(|(n, t)| flebot_model_spec::load(n, t).expect("shipped spec loads"))
    .collect()
}

/// Whether a spec of this task has the table's entry `f`: a point task (as many tip
/// coordinates as joints) every entry but a pose task's; a pose task (the UR5's, six joints)
/// the pose entries and everything but the closed-form ticks (its tip point has three
/// coordinates for six joints).
fn has_entry(pose: bool, f: &flebot_contract::functions::FunctionDesc) -> bool {
    use flebot_contract::functions::FunctionId as F;
    match pose {
        false => f.part != Part::Pose,
        true => !matches!(f.id, F::ControlTick | F::ControlTickSpec),
    }
}

#[test]
fn every_entry_is_derived_as_the_table_says() {
    for spec in specs() {
        let model = derive(&spec, &Options::default()).expect("derives");
        let names: Vec<&str> = model.functions.iter().map(|f| f.name.as_str()).collect();
        // A point-tip spec has every entry but a pose task's; a pose task's (UR5, six joints
        // on a three-coordinate tip point) no point law's and no closed-form tick.
        let pose = spec.pose_task();
        let table: Vec<&str> = FUNCTIONS
            .iter()
            .filter(|f| has_entry(pose, f))
            .map(|f| f.name)
            .collect();
        assert_eq!(
            names, table,
            "{}: derived functions vs the table",
            spec.name
        );
        let sizes = Sizes {
            n_r: model.n_r,
            n_f: model.n_f,
            m: model.m,
            bodies: spec.bodies.len(),
        };
        for f in &model.functions {
            let d = function(&f.name).expect("in the table");
            assert_eq!(d, f.desc, "{}: desc", f.name);
            assert_eq!(f.doc, d.doc, "{}: doc", f.name);
            assert_eq!(f.fallible, d.fallible, "{}: fallible", f.name);
            let inputs: Vec<&str> = f.inputs.iter().map(|i| i.name()).collect();
            let want: Vec<&str> = d.inputs.iter().map(|i| i.name).collect();
            assert_eq!(inputs, want, "{}: inputs", f.name);
            assert_eq!(f.outputs.len(), d.outputs.len(), "{}: outputs", f.name);
            for (o, od) in f.outputs.iter().zip(d.outputs) {
                assert_eq!(o.name, od.ir, "{}: output name", f.name);
                assert_eq!(o.name.to_lowercase(), od.arg, "{}: argument", f.name);
                let shape = (od.rows.size(sizes), od.cols.size(sizes));
                assert_eq!((o.mat.rows, o.mat.cols), shape, "{}.{}", f.name, o.name);
            }
            if d.form == Form::Pair {
                assert!(d
                    .outputs
                    .iter()
                    .all(|o| o.rows == Dim::One && o.cols == Dim::One));
            }
        }
    }
}

/// The signature `name(&self, inputs…, outputs…)` of each generated method, as emitted, and
/// the trait whose impl it is in (`None`: an inherent method of `Model`). The items are in
/// the one wrapping module `generated`.
#[allow(clippy::type_complexity)]
fn signatures(code: &str) -> Vec<(Option<String>, String, Vec<String>)> {
    let file: syn::File = syn::parse_str(code).expect("generated code parses");
    let mut items = Vec::new();
    for item in file.items {
        match item {
            syn::Item::Mod(m) if m.ident == "generated" => {
                items.extend(m.content.expect("an inline module").1)
            }
            syn::Item::Use(_) => {}
            other => panic!("an item outside the wrapping module: {other:?}"),
        }
    }
    let mut out = Vec::new();
    for item in items {
        let syn::Item::Impl(imp) = item else { continue };
        let is_model = matches!(&*imp.self_ty, syn::Type::Path(p) if p.path.is_ident("Model"));
        if !is_model {
            continue;
        }
        let tr = imp
            .trait_
            .as_ref()
            .map(|(_, p, _)| p.segments.last().expect("a trait path").ident.to_string());
        for it in imp.items {
            let syn::ImplItem::Fn(m) = it else { continue };
            let args = m
                .sig
                .inputs
                .iter()
                .filter_map(|a| match a {
                    syn::FnArg::Typed(t) => match &*t.pat {
                        syn::Pat::Ident(i) => Some(i.ident.to_string()),
                        _ => None,
                    },
                    syn::FnArg::Receiver(_) => None,
                })
                .collect();
            out.push((tr.clone(), m.sig.ident.to_string(), args));
        }
    }
    out
}

#[test]
fn every_entry_is_emitted_and_implemented_as_the_table_says() {
    for spec in specs() {
        let code = generate(&spec, "test").expect("generates").code;
        let sigs = signatures(&code);
        let inherent: Vec<(String, Vec<String>)> = sigs
            .iter()
            .filter(|(t, _, _)| t.is_none())
            .map(|(_, n, a)| (n.clone(), a.clone()))
            .collect();
        for d in FUNCTIONS.iter().filter(|f| has_entry(spec.pose_task(), f)) {
            let inputs = d.inputs.iter().map(|i| i.name.to_string());
            let mut want: Vec<String> = inputs.clone().collect();
            want.extend(d.outputs.iter().map(|o| o.arg.to_string()));
            let got = inherent.iter().find(|(n, _)| n == d.name);
            assert_eq!(
                got.map(|(_, a)| a),
                Some(&want),
                "{}: generated method {}",
                spec.name,
                d.name
            );
            let trait_name = match d.part {
                Part::Dynamics => "ArmModel",
                Part::Tip => "TipModel",
                Part::Law => "ControlModel",
                Part::Pose => "PoseModel",
            };
            let imp = sigs
                .iter()
                .find(|(t, n, _)| t.is_some() && n == d.name)
                .map(|(t, _, a)| {
                    assert_eq!(t.as_deref(), Some(trait_name), "{}: its trait", d.name);
                    a
                });
            let mut want: Vec<String> = inputs.collect();
            if spec.pose_task() && matches!(d.part, Part::Tip | Part::Law) {
                // No point tip of as many coordinates as joints: no TipModel, no ControlModel.
                assert_eq!(imp, None, "{}: {} is in no trait", spec.name, d.name);
                continue;
            }
            match d.form {
                Form::Inherent => {
                    assert_eq!(imp, None, "{}: {} is not in the trait", spec.name, d.name);
                    continue;
                }
                Form::Outputs => want.extend(d.outputs.iter().map(|o| o.arg.to_string())),
                Form::Pair => {}
                Form::Terms | Form::Tick | Form::PoseTick => want.push("out".into()),
            }
            assert_eq!(imp, Some(&want), "{}: trait method {}", spec.name, d.name);
        }
    }
}

#[test]
fn the_table_is_well_formed() {
    for (i, d) in FUNCTIONS.iter().enumerate() {
        assert!(
            FUNCTIONS[..i].iter().all(|e| e.name != d.name),
            "{} twice",
            d.name
        );
        assert!(!d.doc.is_empty(), "{}: doc", d.name);
        for i in d.inputs {
            assert!(
                flebot_codegen::Input::from_name(i.name).is_some(),
                "{}: input {}",
                d.name,
                i.name
            );
            let control = i.name == "x";
            assert_eq!(
                i.ty == InputType::Control,
                control,
                "{}: {}",
                d.name,
                i.name
            );
        }
        let terms = FUNCTIONS.iter().filter(|f| f.form == Form::Terms).count();
        assert_eq!(terms, 1, "one function fills ControlTerms");
        assert_eq!(d.id as usize, i, "{}: its id is its index", d.name);
        assert_eq!(d.id.desc(), d, "{}: the id's entry", d.name);
    }
}
