//! The scalar functions generated code calls: `std`'s when the `std` feature is on (so that
//! generated code and the interpreter agree to the bit), `libm`'s otherwise.
//!
//! Both sets are modules of their own: [`libm_fns`] is always compiled (libm is always a
//! dependency), so that a build with `std` can check the no_std path against the std one
//! without building the crate twice (`flebot_models::libm`, generated code naming a runtime
//! path whose `math` is [`libm_fns`]; `models/tests/libm_matches_std.rs`).

/// The `std` implementations (only with the `std` feature).
#[cfg(feature = "std")]
pub mod std_fns {
    #[inline(always)]
    pub fn sin(x: f64) -> f64 {
        x.sin()
    }
    #[inline(always)]
    pub fn cos(x: f64) -> f64 {
        x.cos()
    }
    #[inline(always)]
    pub fn tan(x: f64) -> f64 {
        x.tan()
    }
    #[inline(always)]
    pub fn sqrt(x: f64) -> f64 {
        x.sqrt()
    }
    #[inline(always)]
    pub fn exp(x: f64) -> f64 {
        x.exp()
    }
    #[inline(always)]
    pub fn ln(x: f64) -> f64 {
        x.ln()
    }
    #[inline(always)]
    pub fn powi(x: f64, n: i32) -> f64 {
        x.powi(n)
    }
}

/// The `libm` implementations: what generated code calls without the `std` feature.
pub mod libm_fns {
    #[inline(always)]
    pub fn sin(x: f64) -> f64 {
        libm::sin(x)
    }
    #[inline(always)]
    pub fn cos(x: f64) -> f64 {
        libm::cos(x)
    }
    #[inline(always)]
    pub fn tan(x: f64) -> f64 {
        libm::tan(x)
    }
    #[inline(always)]
    pub fn sqrt(x: f64) -> f64 {
        libm::sqrt(x)
    }
    #[inline(always)]
    pub fn exp(x: f64) -> f64 {
        libm::exp(x)
    }
    #[inline(always)]
    pub fn ln(x: f64) -> f64 {
        libm::log(x)
    }
    #[inline(always)]
    pub fn powi(x: f64, n: i32) -> f64 {
        libm::pow(x, n as f64)
    }
}

#[cfg(not(feature = "std"))]
pub use libm_fns::*;
#[cfg(feature = "std")]
pub use std_fns::*;
