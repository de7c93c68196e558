//! `x=value`: the one reader of the assignments the command line gives
//! (`--set var=value`, `--set inst.var=value`, `--swap inst=FILE.fmu`, a
//! sweep's `--vary` and `--levels`, `validate --set`'s probe).
//!
//! The text is split at its first `=`; the target (left) and the value
//! (right) are trimmed. What the target must look like (a variable, an
//! instance, `inst.var`) and how the value is read are the caller's: the
//! value is read against its variable by [`crate::value::resolve`].
//! `harness_system::assignment` is this module (re-exported there, since
//! `validate`'s probe, in this crate, reads assignments too).

/// One `target=value`, both trimmed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Assignment {
    /// What is assigned: a variable, `inst.var`, an instance.
    pub target: String,
    /// The value as written, read by the caller against its target.
    pub value: String,
}

/// Text without a `=`: names the flag, the text and the form it should have.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{flag} {text}: expected {usage}")]
pub struct AssignmentError {
    /// The flag the text was given with (`--set`).
    pub flag: String,
    pub text: String,
    /// The form expected (`inst.var=value`).
    pub usage: String,
}

impl AssignmentError {
    /// The place the error concerns, `FLAG TEXT` (a scenario error's entry).
    pub fn entry(&self) -> String {
        format!("{} {}", self.flag, self.text)
    }

    /// What is wrong, without the place: `expected USAGE`.
    pub fn problem(&self) -> String {
        format!("expected {}", self.usage)
    }
}

impl Assignment {
    /// Splits `text` at its first `=`. `flag` and `usage` (`--set`,
    /// `inst.var=value`) are what an error names.
    pub fn parse(flag: &str, usage: &str, text: &str) -> Result<Assignment, AssignmentError> {
        match text.split_once('=') {
            Some((target, value)) => {
                Ok(Assignment { target: target.trim().to_string(), value: value.trim().to_string() })
            }
            None => Err(AssignmentError { flag: flag.to_string(), text: text.to_string(), usage: usage.to_string() }),
        }
    }
}

impl std::fmt::Display for Assignment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}={}", self.target, self.value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_once_and_trims() {
        let a = Assignment::parse("--set", "inst.var=value", " road.profile = iso8608 ").unwrap();
        assert_eq!((a.target.as_str(), a.value.as_str()), ("road.profile", "iso8608"));
        let a = Assignment::parse("--set", "var=value", "file=a=b.csv").unwrap();
        assert_eq!((a.target.as_str(), a.value.as_str()), ("file", "a=b.csv"));
        let a = Assignment::parse("--set", "var=value", "x=").unwrap();
        assert_eq!(a.value, "");
    }

    #[test]
    fn the_error_names_the_flag_and_the_text() {
        let e = Assignment::parse("--swap", "inst=FILE.fmu", "beam").unwrap_err();
        assert_eq!(e.to_string(), "--swap beam: expected inst=FILE.fmu");
        assert_eq!((e.entry(), e.problem()), ("--swap beam".to_string(), "expected inst=FILE.fmu".to_string()));
    }
}
