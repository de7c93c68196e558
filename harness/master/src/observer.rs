//! What watches a run as it goes: the recorded rows and the progress. The
//! results.csv stream is one observer (harness_results::CsvStream), a test's
//! closure another.

/// Told of each recorded row and of the progress of a run
/// ([`crate::Master::run_observed`]).
pub trait Observer {
    /// A recorded row: the time and the values, in the order of the
    /// scenario's record list. An error stops the run.
    fn row(&mut self, t: f64, values: &[f64]) -> std::io::Result<()>;

    /// The fraction of the run done, from 0 to 1, after each step.
    fn progress(&mut self, _fraction: f64) {}
}

/// A closure observes the rows (and ignores the progress).
impl<F: FnMut(f64, &[f64]) -> std::io::Result<()>> Observer for F {
    fn row(&mut self, t: f64, values: &[f64]) -> std::io::Result<()> {
        self(t, values)
    }
}

/// The observer of [`crate::Master::run`]: keeps the rows in memory.
pub(crate) struct Kept<P: FnMut(f64)> {
    pub(crate) times: Vec<f64>,
    pub(crate) rows: Vec<Vec<f64>>,
    pub(crate) progress: P,
}

impl<P: FnMut(f64)> Observer for Kept<P> {
    fn row(&mut self, t: f64, values: &[f64]) -> std::io::Result<()> {
        self.times.push(t);
        self.rows.push(values.to_vec());
        Ok(())
    }

    fn progress(&mut self, fraction: f64) {
        (self.progress)(fraction)
    }
}
