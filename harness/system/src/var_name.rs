//! `inst.var`: how scenarios, the command line, input tables and result
//! columns name a variable of an instance.

/// A variable of an instance, `inst.var`: the instance is the text before
/// the first `.`, the variable the rest (a variable's own name may hold
/// dots; an instance's may not). Both parts are non-empty.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct VarName {
    pub instance: String,
    pub variable: String,
}

/// Text that is not `inst.var`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("'{0}' is not of the form instance.variable")]
pub struct VarNameError(pub String);

impl VarName {
    pub fn new(instance: impl Into<String>, variable: impl Into<String>) -> VarName {
        VarName { instance: instance.into(), variable: variable.into() }
    }

    /// Splits `text` (untrimmed) at its first `.`; None unless both parts are
    /// non-empty.
    pub fn parse(text: &str) -> Option<VarName> {
        match text.split_once('.') {
            Some((instance, variable)) if !instance.is_empty() && !variable.is_empty() => {
                Some(VarName::new(instance, variable))
            }
            _ => None,
        }
    }
}

impl std::str::FromStr for VarName {
    type Err = VarNameError;
    fn from_str(text: &str) -> Result<VarName, VarNameError> {
        VarName::parse(text).ok_or_else(|| VarNameError(text.to_string()))
    }
}

impl std::fmt::Display for VarName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}.{}", self.instance, self.variable)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_instance_ends_at_the_first_dot() {
        let n: VarName = "car.der(body.z)".parse().unwrap();
        assert_eq!((n.instance.as_str(), n.variable.as_str()), ("car", "der(body.z)"));
        assert_eq!(n.to_string(), "car.der(body.z)");
        for bad in ["car", ".z", "car.", ""] {
            assert_eq!(bad.parse::<VarName>(), Err(VarNameError(bad.into())), "{bad}");
        }
        assert_eq!(VarNameError("car".into()).to_string(), "'car' is not of the form instance.variable");
    }
}
