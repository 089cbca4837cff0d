//! The module's items besides the functions: the constants (sizes, settings, parameters, op
//! counts), the run-time parameters (`Params`, `PARAM_INFO`), the values computed once per
//! parameter set (`derived`) and `struct Model` with the functions as its methods.

use proc_macro2::{Ident, Literal, TokenStream};
use quote::{format_ident, quote};

use super::body::{computed_count, emit_body, FnEmitter, MAX_LETS};
use super::{arr, lit, rt, ulit, EmitError, Hoist, Settings};
use crate::derive::Model;
use crate::ir::{Node, OpCount, Var, VarKind};

/// The module's constants: name, sizes, the controller's settings, the parameters and the op
/// counts.
pub(super) fn constant_items(
    model: &Model,
    s: &Settings,
    ordered: &[(String, OpCount)],
) -> TokenStream {
    let (n_r, n_f, m) = (ulit(model.n_r), ulit(model.n_f), ulit(model.m));
    let name = &model.name;
    let ts = lit(s.ts);
    let poles: Vec<TokenStream> = s.poles.iter().map(|p| arr(p)).collect();
    let kp = arr(&s.kp);
    let ki = arr(&s.ki);
    let (psi, omega) = (arr(&s.psi), arr(&s.omega));
    let n_act = ulit(s.psi.len());
    let opt = |x: Option<f64>| match x {
        Some(v) => {
            let l = lit(v);
            quote!(Some(#l))
        }
        None => quote!(None),
    };
    let vl = opt(s.voltage_limit);
    let st = opt(s.singularity_threshold);
    let param_entries = model.parameters.iter().map(|p| {
        let (n, v) = (&p.name, lit(p.value));
        let u = p.unit.clone().unwrap_or_default();
        quote!((#n, #v, #u))
    });
    let n_params = ulit(model.parameters.len());
    let op_entries = ordered.iter().map(|(n, c)| {
        let t = ulit(c.total());
        quote!((#n, #t))
    });
    let n_fns = ulit(ordered.len());
    // k: a constant, or computed with the hoisted values.
    let scale_items = match s.k {
        Some(k) => {
            let (kl, mu, eps) = (lit(k), lit(1.0 / k), lit((1.0 / k).sqrt()));
            quote! {
                /// Scale factor k of eq (14).
                pub const K: f64 = #kl;
                /// mu = 1 / k.
                pub const MU: f64 = #mu;
                /// epsilon = sqrt(mu).
                pub const EPSILON: f64 = #eps;
            }
        }
        None => quote!(),
    };
    quote! {
        /// Name of the spec this module was generated from.
        pub const NAME: &str = #name;
        /// Number of joints (theta).
        pub const N_R: usize = #n_r;
        /// Number of deflections (e).
        pub const N_F: usize = #n_f;
        /// Dimension of the tip position p.
        pub const M: usize = #m;
        /// Sampling period Ts, s.
        pub const TS: f64 = #ts;
        #scale_items
        /// Closed-loop poles [a, b] (a +- b j), one pair per deflection, eq (53).
        pub const POLES: [[f64; 2]; #n_f] = [#(#poles),*];
        /// Diagonal of K_P, eq (13).
        pub const KP: [f64; #m] = #kp;
        /// Diagonal of K_I, eq (13).
        pub const KI: [f64; #m] = #ki;
        /// Driver gains Psi, eq (11) (empty when the spec has no actuators).
        pub const PSI: [f64; #n_act] = #psi;
        /// Back-emf coefficients Omega, eq (11).
        pub const OMEGA: [f64; #n_act] = #omega;
        /// Driver voltage limit, V.
        pub const VOLTAGE_LIMIT: Option<f64> = #vl;
        /// Smallest admissible singular value of J_theta.
        pub const SINGULARITY_THRESHOLD: Option<f64> = #st;
        /// The spec's parameters: (name, value, unit); the run-time ones at their defaults.
        pub const PARAMETERS: [(&str, f64, &str); #n_params] = [#(#param_entries),*];
        /// Operation count of each generated function (per call; `set_params`: once per
        /// parameter set).
        pub const OP_COUNTS: [(&str, usize); #n_fns] = [#(#op_entries),*];

    }
}

/// `Params`, `PARAM_INFO` and `impl Params`: the run-time parameters and their metadata.
pub(super) fn params_items(
    model: &Model,
    runtime: &std::collections::BTreeSet<String>,
) -> TokenStream {
    let pinfo = rt("ParamInfo");
    let perr = rt("ParamError");
    let rparams: Vec<&flebot_model_spec::Parameter> = model
        .parameters
        .iter()
        .filter(|p| runtime.contains(&p.name))
        .collect();
    let fields: Vec<Ident> = rparams
        .iter()
        .map(|p| format_ident!("{}", p.name))
        .collect();
    let defaults: Vec<TokenStream> = rparams.iter().map(|p| lit(p.value)).collect();
    let field_docs: Vec<String> = rparams
        .iter()
        .map(|p| {
            let mut d = format!(" `{}`", p.name);
            if let Some(u) = &p.unit {
                d.push_str(&format!(", {u}"));
            }
            if let Some(src) = &p.source {
                d.push_str(&format!(" ({src})"));
            }
            d
        })
        .collect();
    let infos: Vec<TokenStream> = rparams
        .iter()
        .map(|p| {
            let n = &p.name;
            let u = p.unit.clone().unwrap_or_default();
            let src = p.source.clone().unwrap_or_default();
            let v = lit(p.value);
            let pos = match flebot_model_spec::consts::positive_quantity(p.unit.as_deref()) {
                Some(w) => quote!(Some(#w)),
                None => quote!(None),
            };
            quote!(#pinfo { name: #n, unit: #u, source: #src, default: #v, positive: #pos })
        })
        .collect();
    let idx: Vec<Literal> = (0..rparams.len()).map(ulit).collect();
    let names: Vec<&str> = rparams.iter().map(|p| p.name.as_str()).collect();
    let n_rt = ulit(rparams.len());
    quote! {
        /// The run-time parameters (`runtime = true` in the spec, or
        /// `Config::runtime_parameters`); every other parameter is folded into the code.
        /// `Default` is the spec's values.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct Params {
            #(#[doc = #field_docs] pub #fields: f64,)*
        }

        impl Default for Params {
            fn default() -> Self {
                Params { #(#fields: #defaults,)* }
            }
        }

        /// Name, unit, source, default and sign rule of each run-time parameter, in the order
        /// of the fields of [`Params`].
        pub const PARAM_INFO: [#pinfo; #n_rt] = [#(#infos),*];

        impl Params {
            /// The value of the run-time parameter `name`.
            pub fn get(&self, name: &str) -> Option<f64> {
                match name {
                    #(#names => Some(self.#fields),)*
                    _ => None,
                }
            }
            /// Set the run-time parameter `name` (checked: finite, and > 0 where its unit
            /// says so).
            pub fn set(&mut self, name: &str, value: f64) -> Result<(), #perr> {
                match name {
                    #(#names => {
                        PARAM_INFO[#idx].check(value)?;
                        self.#fields = value;
                        Ok(())
                    })*
                    _ => Err(#perr::Unknown),
                }
            }
            /// Check every value: finite, and > 0 where its unit says so.
            pub fn validate(&self) -> Result<(), #perr> {
                #(PARAM_INFO[#idx].check(self.#fields)?;)*
                Ok(())
            }
        }

    }
}

/// `fn derived(p: &Params)`: the values that depend on the run-time parameters alone
/// (`Model::d`), and its op count.
pub(super) fn derived_fn(
    model: &Model,
    hoist: &Hoist,
) -> Result<(TokenStream, OpCount), EmitError> {
    let dorder = model.graph.schedule(&hoist.order);
    let mut dem = FnEmitter::new(model, hoist, &[]);
    let dsource = |var: &Var| -> Result<TokenStream, EmitError> {
        match &var.kind {
            VarKind::Param(p) => {
                let f = format_ident!("{}", p);
                Ok(quote!(p.#f))
            }
            _ => Err(EmitError(format!(
                "internal error: a hoisted value reads the coordinate `{}`",
                var.name
            ))),
        }
    };
    let big = computed_count(&dem, &dorder) > MAX_LETS;
    let dstmts = emit_body(&mut dem, &dorder, &dsource, big)?;
    let demitted = dorder
        .iter()
        .copied()
        .filter(|id| !matches!(model.graph.node(*id), Node::Const(_) | Node::Var(_)));
    let count = model.graph.op_count_nodes(demitted);
    check_derived_finite(model, hoist)?;
    let dvals: Vec<TokenStream> = hoist.order.iter().map(|id| dem.operand(*id)).collect();
    let n_d = ulit(hoist.order.len());
    let item = quote! {
        /// The values that depend on the run-time parameters only, computed once per set.
        fn derived(p: &Params) -> [f64; #n_d] {
            #(#dstmts)*
            [#(#dvals),*]
        }

    };
    Ok((item, count))
}

/// `Model::default()` cannot fail: what depends on the parameters alone must be finite at
/// the spec's values.
fn check_derived_finite(model: &Model, hoist: &Hoist) -> Result<(), EmitError> {
    if !hoist.order.is_empty() {
        let n = hoist.order.len();
        let prog = crate::interp::Program::from_roots(
            &model.graph,
            "derived",
            &[],
            &[("d".to_string(), n, 1, hoist.order.clone())],
            &[],
        );
        let vars: Vec<f64> = model
            .graph
            .vars()
            .iter()
            .map(|v| match &v.kind {
                VarKind::Param(p) => model
                    .parameters
                    .iter()
                    .find(|q| &q.name == p)
                    .map_or(f64::NAN, |q| q.value),
                _ => 0.0,
            })
            .collect();
        let ok = prog
            .eval::<f64>(&vars)
            .map(|v| {
                v.iter()
                    .all(|o| (0..o.rows).all(|r| o.at(r, 0).is_finite()))
            })
            .unwrap_or(false);
        if !ok {
            return Err(EmitError(
                "a value that depends on the run-time parameters alone is not finite at the spec's values".into(),
            ));
        }
    }
    Ok(())
}

/// `struct Model`, its constructors and parameter methods, and the generated functions
/// (`items`) as its methods.
pub(super) fn model_items(
    model: &Model,
    s: &Settings,
    hoist: &Hoist,
    items: &[TokenStream],
) -> TokenStream {
    let perr = rt("ParamError");
    let n_d = ulit(hoist.order.len());
    let scale_expr = match s.k {
        Some(_) => quote!(K),
        None => {
            let i = ulit(hoist.index[&model.k]);
            quote!(self.d[#i])
        }
    };
    let no_trait = if model.m == model.n_r {
        quote!()
    } else {
        let why = format!(
            " It does not implement `ArmModel`: its tip has {} coordinates and {} joints, and the \
             Cartesian controller and the plant need as many tip coordinates as joints.",
            model.m, model.n_r
        );
        quote!(#[doc = ""] #[doc = #why])
    };
    quote! {
    /// The generated model with its run-time parameters: the functions are its methods.
    /// Construction and `set_params` check the parameters and compute what depends on
    /// them alone; the methods do no allocation and do not panic.
    #no_trait
    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct Model {
        params: Params,
        d: [f64; #n_d],
    }

    impl Default for Model {
        /// The spec's parameter values (checked when the module was generated).
        fn default() -> Self {
            let params = <Params as Default>::default();
            Model { params, d: derived(&params) }
        }
    }

    impl Model {
        /// The model with these run-time parameters, or the first one that is wrong.
        pub fn new(params: Params) -> Result<Model, #perr> {
            params.validate()?;
            let d = derived(&params);
            if d.iter().any(|x| !x.is_finite()) {
                return Err(#perr::NonFiniteModel);
            }
            Ok(Model { params, d })
        }
        /// The run-time parameters in force.
        pub fn params(&self) -> &Params {
            &self.params
        }
        /// Replace the run-time parameters; on an error the model is unchanged.
        pub fn set_params(&mut self, params: Params) -> Result<(), #perr> {
            *self = Self::new(params)?;
            Ok(())
        }
        /// Set one run-time parameter by name; on an error the model is unchanged.
        pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), #perr> {
            let mut p = self.params;
            p.set(name, value)?;
            self.set_params(p)
        }
        /// The scale factor k of eq (14).
        pub fn scale(&self) -> f64 {
            #scale_expr
        }
        #(#items)*
    }
    }
}
