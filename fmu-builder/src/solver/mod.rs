//! Shared integrators for the units, used inside `fmi2DoStep`.
//!
//! A unit picks one [`Method`]; the framework owns an [`Integrator`] per instance
//! and calls [`Integrator::advance`] until the communication point is reached,
//! handling each located event (a sign change of an event indicator) between calls.
//!
//! - [`Method::DormandPrince`]: explicit adaptive Runge-Kutta 5(4) with its
//!   4th-order dense output, for smooth mechanics.
//! - [`Method::TrBdf2`]: the L-stable, stiffly accurate TR-BDF2 one-step method
//!   (Hosea & Shampine 1996) with its embedded error estimate and a cubic
//!   Hermite interpolant, for stiff electronics.
//!
//! Events: after every accepted step the indicators are evaluated; if one changed
//! sign, the crossing is located on the step's dense output (Illinois method) and
//! the step is cut back to the crossing, which is where `advance` returns.
//!
//! Details the callers can rely on (`events.rs` has the rest):
//! - A crossing is a value going from < 0 to >= 0 or from > 0 to <= 0. A value of
//!   exactly 0 (or NaN) has no sign yet: an indicator that starts at 0 and moves
//!   away does not fire. So a discrete update that puts a state exactly on its
//!   threshold (a ball set to height 0 and bounced) is not re-triggered.
//! - The returned time is within about 1e-12 max(1, |t|) after the crossing, on
//!   the side where the indicator already has its new sign. With several
//!   crossings in one step the earliest is returned; others at the same point
//!   are returned by the following calls without moving (unless `restart`).
//! - An indicator that crosses and comes back within one step is not seen;
//!   `Tolerances::max_step` bounds the step where that matters.
//! - `Reached` means `t == t_end` exactly; `rhs` is never called beyond `t_end`.
//! - Errors are controlled per step (RMS of err_i / (abs + rel max(|x_i|, |x_new_i|))
//!   <= 1); the global error of the 2nd-order TR-BDF2 is accordingly about
//!   (number of steps) x tolerance, that of DOPRI5 close to the tolerance.
//! - `Clone` continues bit for bit. For DOPRI5, a fresh integrator with the
//!   saved `step_hint` does too; TR-BDF2 also carries its Jacobian, so after a
//!   restore it agrees with the original only to the tolerance.

mod control;
mod dopri;
mod events;
pub mod linear;
#[cfg(test)]
mod test_support;
mod trbdf2;

pub use dopri::DormandPrince;
pub use trbdf2::TrBdf2;

/// The ODE as the integrators see it: states `x`, time `t`.
pub trait OdeSystem {
    /// dx/dt at (t, x).
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]);
    /// The event indicators at (t, x); an event is a change of sign of one of them.
    /// `z.len()` is the number given to [`Integrator::new`].
    fn event_indicators(&mut self, _t: f64, _x: &[f64], _z: &mut [f64]) {}
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    DormandPrince,
    TrBdf2,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance on each state.
    pub rel: f64,
    /// Absolute tolerance on each state.
    pub abs: f64,
    /// Largest internal step [s]; `f64::INFINITY` for none.
    pub max_step: f64,
}

/// Where `advance` stopped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Advance {
    /// `t == t_end`.
    Reached,
    /// An indicator changed sign; `t` is the located crossing (within the
    /// event tolerance, on the side after the crossing), `x` the state there.
    Event { indicator: usize },
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolverError {
    #[error("the step size fell below {h_min:e} s at t = {t} s: the problem is too stiff for this method or the tolerances are too tight")]
    StepTooSmall { t: f64, h_min: f64 },
    #[error("the state became NaN or infinite at t = {t} s")]
    NotFinite { t: f64 },
    #[error("Newton iteration did not converge at t = {t} s")]
    NewtonFailed { t: f64 },
    #[error("state {state} is declared a quadrature, but the derivatives change with it at t = {t} s (a quadrature is a state no derivative depends on: declare this one with `state`)")]
    NotAQuadrature { state: usize, t: f64 },
}

/// One integrator instance: all work arrays allocated in `new`, none in `advance`.
#[derive(Debug)]
pub enum Integrator {
    DormandPrince(DormandPrince),
    TrBdf2(TrBdf2),
}

/// Field by field into an integrator of the same method (no allocation).
impl Clone for Integrator {
    fn clone(&self) -> Self {
        match self {
            Integrator::DormandPrince(a) => Integrator::DormandPrince(a.clone()),
            Integrator::TrBdf2(a) => Integrator::TrBdf2(a.clone()),
        }
    }

    fn clone_from(&mut self, source: &Self) {
        match (self, source) {
            (Integrator::DormandPrince(a), Integrator::DormandPrince(b)) => a.clone_from(b),
            (Integrator::TrBdf2(a), Integrator::TrBdf2(b)) => a.clone_from(b),
            (a, b) => *a = b.clone(),
        }
    }
}

impl Integrator {
    pub fn new(method: Method, n_states: usize, n_events: usize, tol: Tolerances) -> Self {
        match method {
            Method::DormandPrince => Integrator::DormandPrince(DormandPrince::new(n_states, n_events, tol)),
            Method::TrBdf2 => Integrator::TrBdf2(TrBdf2::new(n_states, n_events, tol)),
        }
    }

    /// Declares the states `states` quadratures: running integrals that no
    /// derivative depends on (their own included), such as accumulated
    /// energies. TR-BDF2 solves its implicit stages for the other states and
    /// obtains the quadratures from the converged stages (`trbdf2.rs`), and
    /// its Jacobians check the declaration (`SolverError::NotAQuadrature`).
    /// DOPRI5 is explicit: every state is already computed that way, and the
    /// declaration changes nothing.
    pub fn with_quadratures(self, states: &[usize]) -> Self {
        match self {
            Integrator::DormandPrince(s) => Integrator::DormandPrince(s),
            Integrator::TrBdf2(s) => Integrator::TrBdf2(s.with_quadratures(states)),
        }
    }

    /// Integrates from `*t` towards `t_end`, updating `t` and `x` in place, and
    /// returns at `t_end` or at the first located event, whichever comes first.
    pub fn advance(
        &mut self,
        sys: &mut dyn OdeSystem,
        t: &mut f64,
        x: &mut [f64],
        t_end: f64,
    ) -> Result<Advance, SolverError> {
        match self {
            Integrator::DormandPrince(s) => s.advance(sys, t, x, t_end),
            Integrator::TrBdf2(s) => s.advance(sys, t, x, t_end),
        }
    }

    /// Forget the step history after a discontinuity (event handled, state set,
    /// FMU state restored): the next step starts from a fresh initial step size
    /// and re-evaluates the indicators at the new (t, x).
    pub fn restart(&mut self) {
        match self {
            Integrator::DormandPrince(s) => s.restart(),
            Integrator::TrBdf2(s) => s.restart(),
        }
    }

    /// The inputs changed at the current point (a new value or slope): the
    /// cached f(t, x) and the indicators' signs are stale and are dropped; the
    /// step size is kept. TR-BDF2 also keeps its Jacobian and LU factors: the
    /// inputs enter f, not (much) its Jacobian, and the simplified Newton
    /// iteration refreshes a Jacobian that no longer converges fast
    /// (`restart` is for a discontinuity of the state or the dynamics).
    pub fn inputs_changed(&mut self) {
        match self {
            Integrator::DormandPrince(s) => {
                let h = s.step_hint();
                s.restart();
                s.set_step_hint(h);
            }
            Integrator::TrBdf2(s) => s.inputs_changed(),
        }
    }

    /// The step size the next step will try (0 before the first step). Saved in an
    /// FMU state so that a restored instance continues exactly as the original.
    pub fn step_hint(&self) -> f64 {
        match self {
            Integrator::DormandPrince(s) => s.step_hint(),
            Integrator::TrBdf2(s) => s.step_hint(),
        }
    }

    pub fn set_step_hint(&mut self, h: f64) {
        match self {
            Integrator::DormandPrince(s) => s.set_step_hint(h),
            Integrator::TrBdf2(s) => s.set_step_hint(h),
        }
    }

    /// Accepted and rejected steps since `new`, for diagnostics.
    pub fn counts(&self) -> (u64, u64) {
        match self {
            Integrator::DormandPrince(s) => s.counts(),
            Integrator::TrBdf2(s) => s.counts(),
        }
    }
}
