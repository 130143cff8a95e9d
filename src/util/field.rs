//! The one error type of a config value that makes no sense, and the trait
//! every config section implements to check itself.

/// A config value out of range: the TOML section, the field's path inside it
/// (`"lighting.lights[0].intensity"`) and why. Displays as
/// `section.field: reason`.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{section}.{field}: {reason}")]
pub struct FieldError {
    pub section: &'static str,
    pub field: String,
    pub reason: String,
}

impl FieldError {
    pub fn new(section: &'static str, field: impl Into<String>, reason: impl Into<String>) -> FieldError {
        FieldError { section, field: field.into(), reason: reason.into() }
    }

    /// The field's full dotted path (`scene.speed_mps`).
    pub fn path(&self) -> String {
        format!("{}.{}", self.section, self.field)
    }
}

/// A config section that checks its own values.
pub trait Validate {
    /// The section's name in TOML (`"scene"`, `"env"`).
    const SECTION: &'static str;

    /// The first field that makes no sense, if any.
    fn validate(&self) -> Result<(), FieldError>;

    /// A [`FieldError`] of this section.
    fn invalid(field: impl Into<String>, reason: impl Into<String>) -> FieldError {
        FieldError::new(Self::SECTION, field, reason)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Speed(f64);

    impl Validate for Speed {
        const SECTION: &'static str = "belt";
        fn validate(&self) -> Result<(), FieldError> {
            if self.0 < 0.0 {
                return Err(Self::invalid("speed_mps", format!("{} is negative", self.0)));
            }
            Ok(())
        }
    }

    #[test]
    fn a_field_error_names_its_section_and_field() {
        let e = Speed(-1.0).validate().unwrap_err();
        assert_eq!(e.to_string(), "belt.speed_mps: -1 is negative");
        assert_eq!(e.path(), "belt.speed_mps");
        assert!(Speed(0.5).validate().is_ok());
    }
}
