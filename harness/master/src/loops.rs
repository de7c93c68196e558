//! Algebraic loops: the fixed-point iteration that solves them at a
//! communication point.

use crate::node::Node;
use crate::slave::Slave;
use crate::values::FmiValue;
use crate::values::Signals;
use crate::MasterError;

/// Sweeps of a loop's fixed-point iteration at most.
pub const LOOP_MAX_ITERATIONS: u32 = 100;
/// A loop has converged when no signal changes by more than this, relative,
pub(crate) const LOOP_REL_TOL: f64 = 1e-10;
/// plus this, absolute.
pub(crate) const LOOP_ABS_TOL: f64 = 1e-14;

/// Signal slots of one kind that a loop's members publish, and their values
/// before the current sweep.
#[derive(Debug, Default)]
pub(crate) struct Watched<T> {
    pub(crate) slots: Vec<usize>,
    pub(crate) prev: Vec<T>,
}

impl<T: FmiValue> Watched<T> {
    pub(crate) fn extend(&mut self, slots: &[usize]) {
        self.slots.extend_from_slice(slots);
        self.prev.resize(self.slots.len(), T::default());
    }

    /// Notes the values in `table` before a sweep.
    pub(crate) fn remember(&mut self, table: &[T]) {
        for (p, &k) in self.prev.iter_mut().zip(&self.slots) {
            *p = table[k];
        }
    }

    /// Whether a value in `table` differs from the one noted.
    pub(crate) fn changed(&self, table: &[T]) -> bool {
        self.prev.iter().zip(&self.slots).any(|(&o, &k)| table[k] != o)
    }
}

/// An algebraic loop the master solves by fixed-point iteration.
pub(crate) struct AlgebraicLoop {
    /// The cycle(s), as `inst.var -> inst.var -> ...`.
    pub(crate) name: String,
    /// Member instances, in Gauss-Seidel order.
    pub(crate) members: Vec<usize>,
    /// Position in the Gauss-Seidel order of the last member.
    pub(crate) last_gs: usize,
    /// Signals the members publish, per kind, and the name of each Real one.
    pub(crate) reals: Watched<f64>,
    pub(crate) real_names: Vec<String>,
    pub(crate) ints: Watched<i32>,
    pub(crate) bools: Watched<bool>,
}

/// The feedthrough propagation with loops: single instances and loops.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Propagate {
    One(usize),
    Loop(usize),
}

/// Solves loop `lp` by fixed-point sweeps over its members; `use_state`: save
/// and restore the members' states around the sweeps. Returns the sweeps.
pub(crate) fn solve_loop<S: Slave>(
    nodes: &mut [Node<S>],
    sig: &mut Signals,
    lp: &mut AlgebraicLoop,
    t: f64,
    use_state: bool,
) -> Result<u32, MasterError> {
    if use_state {
        for &i in &lp.members {
            nodes[i].save_loop()?;
        }
    }
    let mut sweeps = 0;
    loop {
        lp.reals.remember(&sig.reals);
        lp.ints.remember(&sig.ints);
        lp.bools.remember(&sig.bools);
        for &i in &lp.members {
            let n = &mut nodes[i];
            n.exchange_in(sig)?;
            n.publish(sig)?;
        }
        sweeps += 1;
        // The worst Real change relative to its tolerance, and where.
        let mut worst: Option<(f64, usize)> = None;
        for (j, (&old, &k)) in lp.reals.prev.iter().zip(&lp.reals.slots).enumerate() {
            let new = sig.reals[k];
            let tol = LOOP_REL_TOL * new.abs() + LOOP_ABS_TOL;
            let d = (new - old).abs();
            if d.is_nan() || d > tol {
                let r = if d.is_nan() { f64::INFINITY } else { d / tol };
                if worst.is_none_or(|(w, _)| r > w) {
                    worst = Some((r, j));
                }
            }
        }
        let discrete = lp.ints.changed(&sig.ints) || lp.bools.changed(&sig.bools);
        if worst.is_none() && !discrete {
            break;
        }
        if sweeps >= LOOP_MAX_ITERATIONS {
            let last = match worst {
                Some((_, j)) => {
                    let (old, new) = (lp.reals.prev[j], sig.reals[lp.reals.slots[j]]);
                    format!(
                        "{} changed by {:e} (from {old} to {new}; tolerance {:e})",
                        lp.real_names[j],
                        (new - old).abs(),
                        LOOP_REL_TOL * new.abs() + LOOP_ABS_TOL
                    )
                }
                None => "an Integer or Boolean signal still changed".to_string(),
            };
            return Err(MasterError::Coupling(format!(
                "algebraic loop {} did not converge at t = {t} s in {LOOP_MAX_ITERATIONS} fixed-point iterations: in the last one {last}. \
                 The loop gain may be 1 or more in magnitude; break the loop or couple those units in one FMU",
                lp.name
            )));
        }
    }
    if use_state {
        for &i in &lp.members {
            nodes[i].restore_loop()?;
        }
        for &i in &lp.members {
            let n = &mut nodes[i];
            n.exchange_in(sig)?;
            n.publish(sig)?;
        }
    }
    Ok(sweeps)
}
