//! What a generated model says of its run-time parameters, and how a value is refused.

/// A run-time parameter of a generated model: what `PARAM_INFO` lists, field by field of the
/// generated `Params`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParamInfo {
    pub name: &'static str,
    /// The spec's unit (`"kg"`, `"N*m^2"`; empty when it gives none).
    pub unit: &'static str,
    /// The spec's source (empty when it gives none).
    pub source: &'static str,
    /// The spec's value: the default.
    pub default: f64,
    /// What the unit makes the parameter (`"a mass"`, …) when it must be > 0.
    pub positive: Option<&'static str>,
}

impl ParamInfo {
    /// Check a value for this parameter: finite, and > 0 where the unit says so.
    pub fn check(&self, value: f64) -> Result<(), ParamError> {
        if !value.is_finite() {
            return Err(ParamError::NotFinite {
                name: self.name,
                value,
            });
        }
        match self.positive {
            Some(what) if !(value > 0.0) => Err(ParamError::NotPositive {
                name: self.name,
                value,
                what,
                unit: self.unit,
            }),
            _ => Ok(()),
        }
    }
}

/// A run-time parameter value that a generated model refuses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamError {
    /// The model has no run-time parameter of that name (it is folded, or does not exist).
    Unknown,
    NotFinite {
        name: &'static str,
        value: f64,
    },
    /// The unit makes it `what` (a mass, a stiffness, …), which must be > 0.
    NotPositive {
        name: &'static str,
        value: f64,
        what: &'static str,
        unit: &'static str,
    },
    /// Every parameter is valid on its own, but a value that depends on them (e.g. a
    /// reciprocal of a sum) is not finite.
    NonFiniteModel,
}

impl core::fmt::Display for ParamError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            ParamError::Unknown => write!(f, "no such run-time parameter"),
            ParamError::NotFinite { name, value } => {
                write!(f, "parameter {name} = {value} is not finite")
            }
            ParamError::NotPositive {
                name,
                value,
                what,
                unit,
            } => write!(
                f,
                "parameter {name} = {value} is {what} ({unit}): it must be > 0"
            ),
            ParamError::NonFiniteModel => write!(
                f,
                "these parameter values make a model quantity that is not finite"
            ),
        }
    }
}

impl core::error::Error for ParamError {}
