//! What a run produced.

/// What a run produced.
#[derive(Debug, Clone, Default)]
pub struct RunResult {
    /// `instance.variable` of each recorded column.
    pub columns: Vec<String>,
    pub times: Vec<f64>,
    /// One row per recorded time, in the order of `columns`.
    pub rows: Vec<Vec<f64>>,
    pub steps: u64,
    pub rejected: u64,
    pub retried: u64,
    /// Per bond: energy side a and side b saw (power into each side's unit),
    /// and the energy it carried in either direction (the sum over steps of
    /// the mean of |a| and |b|), which the defect is measured against.
    pub bond_energy: Vec<(String, f64, f64, f64)>,
    /// Per bond: the sum over steps of each step's |defect| (|a + b| of the
    /// step), what the adaptive step bounds. The signed total (a + b of
    /// `bond_energy`) can cancel over a run: with Gauss-Seidel and held
    /// inputs a bond's step defect is h/2 (P(t) - P(t+h)), P the power, so
    /// at a fixed step the total telescopes to h/2 (P(start) - P(stop)).
    pub bond_defect_abs: Vec<f64>,
    /// Per instance with a ledger: (name, injected, stored, dissipated), final values.
    pub ledger: Vec<(String, f64, f64, f64)>,
    pub wall_seconds: f64,
    /// Gauss-Seidel order used (instance names).
    pub order: Vec<String>,
    /// Algebraic loops solved (their names), how many times a loop was
    /// solved, the fixed-point sweeps over all of them, and the most one took.
    pub loops: Vec<String>,
    pub loop_solves: u64,
    pub loop_iterations: u64,
    pub loop_max_iterations: u64,
    /// `algorithm = "one-ode"`: the joint integrator's accepted and
    /// rejected steps, and the joint events (state and time events of any
    /// instance) it handled; none for the other algorithms.
    pub one_ode: Option<(u64, u64, u64)>,
}

impl RunResult {
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }
}
