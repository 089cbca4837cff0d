//! The derivation's error, apart from `derive.rs` so that the Lagrangian path (`derive.rs`)
//! and the recursive path (`recursive.rs`), which `derive.rs` calls, both name it without
//! importing each other.

/// A derivation failure: a property of the model, not of the spec's syntax.
#[derive(Clone, Debug, PartialEq)]
pub struct DeriveError(pub String);

impl std::fmt::Display for DeriveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}
impl std::error::Error for DeriveError {}

/// A name the lowering could not resolve, as a derivation failure.
pub(crate) fn unres(e: crate::lower::Unresolved) -> DeriveError {
    DeriveError(format!("cannot lower `{}`", e.0))
}
