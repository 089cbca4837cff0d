//! `flebot export-urdf`: the rigid part of a chain spec as a URDF.

use super::UrdfError;

/// The URDF of a spec's `[chain]` with every deflection locked at 0.
pub fn export(spec: &flebot_model_spec::Spec) -> Result<String, UrdfError> {
    Err(UrdfError::Export {
        spec: spec.source.name.clone(),
        message: "not yet".into(),
    })
}
