//! The generated impls of the contract's traits: `rt::ArmModel` (the dynamics, every model),
//! `rt::TipModel` and `rt::ControlModel` (a point tip with as many coordinates as joints, and
//! the composite law's terms) and `rt::PoseModel` (a frame tip, a pose task), each method
//! delegating to the generated one as its table entry's [`Form`] says.

use proc_macro2::{Ident, TokenStream};
use quote::{format_ident, quote};

use flebot_contract::functions::{Dim, Form, InputType, OutputDesc, Part, Sizes};

use super::{rt, ulit, Settings};
use crate::derive::{Function, Model};

/// The generated `impl rt::ArmModel for Model`, with `rt::TipModel` and `rt::ControlModel`
/// when the tip has as many coordinates as joints, and `rt::PoseModel` for a pose task: the
/// constants, the parameter methods, and one method per derived function whose table entry
/// puts it in that trait ([`Part`]), delegating to the generated method as the entry's
/// [`Form`] says.
pub(super) fn trait_impls(model: &Model, s: &Settings) -> TokenStream {
    let (n_r, n_f) = (ulit(model.n_r), ulit(model.n_f));
    let t = rt("ArmModel");
    let pinfo = rt("ParamInfo");
    let perr = rt("ParamError");
    let drivers_ty = rt("Drivers");
    let drivers = if s.psi.is_empty() {
        quote!(None)
    } else {
        quote!(Some(#drivers_ty { psi: PSI, omega: OMEGA }))
    };
    let methods = |part: Part| {
        model
            .functions
            .iter()
            .filter(move |f| f.desc.part == part)
            .map(|f| trait_method(model, f))
            .collect::<Vec<_>>()
    };
    let (dynamics, tip, law, pose) = (
        methods(Part::Dynamics),
        methods(Part::Tip),
        methods(Part::Law),
        methods(Part::Pose),
    );
    let (tip_trait, law_trait, pose_trait) = (rt("TipModel"), rt("ControlModel"), rt("PoseModel"));
    // A point tip of as many coordinates as joints: the Cartesian law of eq (13).
    let point = if model.m == model.n_r {
        quote! {
            impl #tip_trait<#n_r, #n_f> for Model {
                #(#tip)*
            }

            impl #law_trait<#n_r, #n_f> for Model {
                const POLES: [[f64; 2]; #n_f] = POLES;
                const KP: [f64; #n_r] = KP;
                const KI: [f64; #n_r] = KI;
                const SINGULARITY_THRESHOLD: Option<f64> = SINGULARITY_THRESHOLD;
                #(#law)*
            }
        }
    } else {
        quote!()
    };
    // A frame tip (a pose task, issue 26).
    let frame = if pose.is_empty() {
        quote!()
    } else {
        quote! {
            impl #pose_trait<#n_r, #n_f> for Model {
                const POLES: [[f64; 2]; #n_f] = POLES;
                const KP: [f64; 6] = KP;
                const KI: [f64; 6] = KI;
                const SINGULARITY_THRESHOLD: Option<f64> = SINGULARITY_THRESHOLD;
                #(#pose)*
            }
        }
    };
    quote! {
        impl #t<#n_r, #n_f> for Model {
            type Params = Params;
            const NAME: &'static str = NAME;
            const TS: f64 = TS;
            const DRIVERS: Option<#drivers_ty<#n_r>> = #drivers;
            const VOLTAGE_LIMIT: Option<f64> = VOLTAGE_LIMIT;
            const PARAM_INFO: &'static [#pinfo] = &PARAM_INFO;
            #[inline]
            fn params(&self) -> &Params { Self::params(self) }
            #[inline]
            fn set_params(&mut self, p: Params) -> Result<(), #perr> { Self::set_params(self, p) }
            #[inline]
            fn param(&self, name: &str) -> Option<f64> { self.params.get(name) }
            #[inline]
            fn set_param(&mut self, name: &str, value: f64) -> Result<(), #perr> { Self::set_param(self, name, value) }
            #[inline]
            fn scale(&self) -> f64 { Self::scale(self) }
            #(#dynamics)*
        }

        #point
        #frame
    }
}

/// `&SVector<f64, n>` for an input vector of the trait.
fn vector_type(model: &Model, d: Dim) -> TokenStream {
    let na = rt("nalgebra");
    let sizes = Sizes {
        n_r: model.n_r,
        n_f: model.n_f,
        m: model.m,
        bodies: 0,
    };
    let n = ulit(d.size(sizes));
    quote!(&#na::SVector<f64, #n>)
}

/// `&mut SVector<f64, r>` for an output the table makes a column, `&mut SMatrix<f64, r, c>`
/// otherwise.
fn output_type(rows: usize, cols: usize, column: bool) -> TokenStream {
    let na = rt("nalgebra");
    let (r, c) = (ulit(rows), ulit(cols));
    if column {
        quote!(&mut #na::SVector<f64, #r>)
    } else {
        quote!(&mut #na::SMatrix<f64, #r, #c>)
    }
}

/// The trait method of one generated function, by its table entry's form (none for
/// [`Form::Inherent`]).
fn trait_method(model: &Model, f: &Function) -> TokenStream {
    let singular = rt("Singular");
    let na = rt("nalgebra");
    let (n_r, n_f) = (ulit(model.n_r), ulit(model.n_f));
    let name = format_ident!("{}", f.name);
    let args: Vec<Ident> = f
        .inputs
        .iter()
        .map(|i| format_ident!("{}", i.name()))
        .collect();
    let params: Vec<TokenStream> = f
        .desc
        .inputs
        .iter()
        .zip(&args)
        .map(|(i, a)| {
            let ty = match i.ty {
                InputType::Vector(d) => vector_type(model, d),
                InputType::Control => {
                    let ci = rt("ControlInput");
                    quote!(&#ci<#n_r, #n_f>)
                }
                InputType::Pose => {
                    let pi = rt("PoseInput");
                    quote!(&#pi<#n_r, #n_f>)
                }
            };
            quote!(#a: #ty)
        })
        .collect();
    let outs: Vec<Ident> = f
        .outputs
        .iter()
        .map(|o| format_ident!("{}", o.name.to_lowercase()))
        .collect();
    let ret = if f.fallible {
        quote!(-> Result<(), #singular>)
    } else {
        quote!()
    };
    match f.desc.form {
        Form::Inherent => quote!(),
        Form::Outputs => {
            let out_params =
                f.desc
                    .outputs
                    .iter()
                    .zip(&f.outputs)
                    .zip(&outs)
                    .map(|((d, o), id)| {
                        let ty = output_type(o.mat.rows, o.mat.cols, d.cols == Dim::One);
                        quote!(#id: #ty)
                    });
            quote! {
                #[inline]
                fn #name(&self, #(#params,)* #(#out_params),*) #ret {
                    Self::#name(self, #(#args,)* #(#outs),*)
                }
            }
        }
        Form::Pair => quote! {
            #[inline]
            fn #name(&self, #(#params),*) -> (f64, f64) {
                #(let mut #outs = #na::SVector::<f64, 1>::zeros();)*
                Self::#name(self, #(#args,)* #(&mut #outs),*);
                (#(#outs[0]),*)
            }
        },
        Form::Terms => {
            let ct = rt("ControlTerms");
            quote! {
                #[inline]
                fn #name(&self, #(#params,)* out: &mut #ct<#n_r, #n_f>) #ret {
                    Self::#name(self, #(#args,)* #(&mut out.#outs),*)
                }
            }
        }
        Form::Tick | Form::PoseTick => {
            let co = if f.desc.form == Form::Tick {
                rt("ControlOutput")
            } else {
                rt("PoseOutput")
            };
            // A 1 × 1 output is an `f64` field of ControlOutput.
            let scalar = |o: &OutputDesc| o.rows == Dim::One && o.cols == Dim::One;
            let scalars: Vec<&Ident> = f
                .desc
                .outputs
                .iter()
                .zip(&outs)
                .filter(|(o, _)| scalar(o))
                .map(|(_, id)| id)
                .collect();
            let dests = f.desc.outputs.iter().zip(&outs).map(|(o, id)| {
                if scalar(o) {
                    quote!(&mut #id)
                } else {
                    quote!(&mut out.#id)
                }
            });
            quote! {
                #[inline]
                fn #name(&self, #(#params,)* out: &mut #co<#n_r, #n_f>) -> Option<Result<(), #singular>> {
                    #(let mut #scalars = #na::SVector::<f64, 1>::zeros();)*
                    let r = Self::#name(self, #(#args,)* #(#dests),*);
                    #(out.#scalars = #scalars[0];)*
                    Some(r)
                }
            }
        }
    }
}
