//! The energy each side of a power bond sees over a step.

/// A bond variable: its observed slot, and where the master sets it when it
/// is an input (node, position in its Real inputs), with the value and slope
/// it held during the current step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BondPort {
    pub(crate) obs: usize,
    pub(crate) input: Option<(usize, usize)>,
    pub(crate) held: f64,
    pub(crate) slope: f64,
}

/// The integral over [0, 1] of the product of two linear functions.
pub(crate) fn product_integral(e0: f64, e1: f64, f0: f64, f1: f64) -> f64 {
    let (de, df) = (e1 - e0, f1 - f0);
    e0 * f0 + 0.5 * (e0 * df + f0 * de) + de * df / 3.0
}
