//! How a subcommand fails, and the exit code each way gives.

/// Bad input (exit 2) or a failure of the run itself (exit 1).
pub enum Failure {
    BadInput(anyhow::Error),
    Failed(anyhow::Error),
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure::Failed(e.into())
    }
}

/// Bad input: the user's file, option or value was wrong (exit 2).
pub fn bad(e: impl Into<anyhow::Error>) -> Failure {
    Failure::BadInput(e.into())
}

impl Failure {
    /// The process's exit code.
    pub fn code(&self) -> i32 {
        match self {
            Failure::BadInput(_) => 2,
            Failure::Failed(_) => 1,
        }
    }

    /// The error and its causes, each cause that the text so far does not
    /// already say joined with ": " (the libraries' errors name their source
    /// in their own message and also keep it as `source()`).
    pub fn message(&self) -> String {
        let (Failure::BadInput(e) | Failure::Failed(e)) = self;
        let mut text = e.to_string();
        for cause in e.chain().skip(1) {
            let cause = cause.to_string();
            if !text.contains(&cause) {
                text.push_str(": ");
                text.push_str(&cause);
            }
        }
        text
    }
}

/// A master that could not be built: an FMU that cannot be loaded is bad
/// input (as when the scenario named it), any other failure a failed run.
pub fn of_master(e: harness_master::MasterError) -> Failure {
    match e {
        e @ harness_master::MasterError::Load { .. } => Failure::BadInput(e.into()),
        e => Failure::Failed(e.into()),
    }
}
