//! TR-BDF2: a trapezoidal-rule stage to `t + gamma*h` followed by a BDF2 stage
//! to `t + h`, with `gamma = 2 - sqrt(2)` so that both stages have the same
//! iteration matrix `W = I - d*h*J`, `d = gamma/2`. The method is L-stable and
//! stiffly accurate (one-step, order 2), which lets it take steps of 1e-3 s
//! across time constants of 1e-9 s without ringing.
//!
//! Formulation, error estimate and its filtering follow M. E. Hosea and
//! L. F. Shampine, "Analysis and implementation of TR-BDF2", Applied Numerical
//! Mathematics 20 (1996) 21-37 (the scheme behind MATLAB's `ode23tb`). With
//! the increments `z_n = h f_n`, `z_g = h f(t + gamma h, y_g)`,
//! `z = h f(t + h, y_{n+1})`:
//!
//! ```text
//! y_g     = y_n + d z_n + d z_g                (trapezoidal rule)
//! y_{n+1} = y_n + w z_n + w z_g + d z          (BDF2), w = sqrt(2)/4
//! est     = W^-1 ( (1-sqrt2)/3 z_n + 1/3 z_g + (sqrt2-2)/3 z )
//! ```
//!
//! `est` is the local error `(-3 gamma^2 + 4 gamma - 2) / (12 (2 - gamma)) h^3 y'''`
//! (about -0.0404 h^3 y''') of the 2nd-order solution; multiplying by `W^-1`
//! damps it on stiff components (Shampine's filtering) so that stiff decay is
//! not mistaken for error. Each implicit stage is solved by a simplified Newton
//! iteration with a finite-difference Jacobian, whose convergence test and
//! rate estimate follow Hairer & Wanner, *Solving ODEs II*, section IV.8.
//! Dense output: the cubic Hermite interpolant of y_n, f_n, y_{n+1}, z/h.
//!
//! Quadratures: a state that no derivative depends on (a running integral,
//! e.g. an energy) adds a zero column to J, so W is block lower triangular
//! and the simplified Newton iteration of the other states does not involve
//! it. Newton runs on the other states alone (W of their size); a
//! quadrature's stage increment follows from the converged stage without
//! iteration, `z_q = h f_q(t_stage, u)` with u the converged stage value
//! (one more evaluation of f per stage). The error estimate applies the
//! whole system's `W^-1` as before (`est_q = e_q + d h J_qN est_N`), so
//! the step control is that of the whole system. Every Jacobian also
//! perturbs the quadratures and refuses a declaration that the derivatives
//! contradict (`SolverError::NotAQuadrature`); a dependence too weak to
//! change f at the finite-difference increment goes unseen, as it would in
//! the Jacobian.

// Index loops over the states read like the formulas they implement.
#![allow(clippy::needless_range_loop)]

use super::control;
use super::events::{DenseOutput, Events};
use super::{Advance, OdeSystem, SolverError, Tolerances};

const SQRT2: f64 = std::f64::consts::SQRT_2;
/// gamma = 2 - sqrt(2): the TR stage ends at t + gamma h.
const GAMMA: f64 = 2.0 - SQRT2;
/// d = gamma / 2, the diagonal coefficient of both stages.
const D: f64 = 1.0 - SQRT2 / 2.0;
/// w: weight of z_n and z_g in the BDF2 stage.
const W: f64 = SQRT2 / 4.0;
/// Error estimate weights (they sum to zero, and so do their first moments).
const E1: f64 = (1.0 - SQRT2) / 3.0;
const E2: f64 = 1.0 / 3.0;
const E3: f64 = (SQRT2 - 2.0) / 3.0;
/// Predictor for the BDF2 stage: the line through the derivatives at t and
/// t + gamma h, extrapolated to t + h (Hosea & Shampine).
const P1: f64 = 1.0 - 1.0 / GAMMA;
const P2: f64 = 1.0 / GAMMA;

/// Local error ~ h^3.
const ERR_ORDER: i32 = 3;
/// Largest ratio new/old step: an implicit method's step is limited more than
/// an explicit one's, since a large jump also spoils the Newton predictor.
const FAC_MAX: f64 = 5.0;
/// Newton iterations per stage before declaring non-convergence.
const MAX_NEWTON: usize = 7;
/// Newton stops when the estimated remaining error is below KAPPA in the
/// tolerance-weighted norm (1 = the error allowed per step).
const KAPPA: f64 = 0.01;
/// A rate of contraction above this means the iteration diverges.
const THETA_DIVERGE: f64 = 0.99;
/// A contraction rate above this, even when it converged, asks for a fresh
/// Jacobian at the next step.
const THETA_SLOW: f64 = 0.2;
/// The LU factors of W = I - d h_lu J are reused for a step h with
/// |h / h_lu - 1| <= LU_REUSE: a W for a nearby step size only slows the
/// simplified Newton iteration a little (its solution is that of the step h),
/// and saves a factorization whenever the controller moves h slightly or a
/// step is cut to land on a communication point (Hairer & Wanner's RADAU5
/// keeps h unchanged within a ratio of 1.2 for the same saving).
const LU_REUSE: f64 = 0.2;
/// Consecutive Newton failures with a fresh Jacobian (each cutting h by 4)
/// before giving up with `NewtonFailed`.
const MAX_NEWTON_FAILS: u32 = 25;
/// Consecutive steps with NaN/inf values before giving up with `NotFinite`.
const MAX_NON_FINITE: u32 = 40;

/// Cubic Hermite interpolant on [t0, t0 + h] from the end values and slopes.
#[derive(Debug)]
struct Hermite {
    t0: f64,
    h: f64,
    y0: Vec<f64>,
    f0: Vec<f64>,
    y1: Vec<f64>,
    f1: Vec<f64>,
}

crate::clone_reusing!(Hermite { t0, h, y0, f0, y1, f1 });

impl DenseOutput for Hermite {
    fn eval(&self, t: f64, out: &mut [f64]) {
        let s = (t - self.t0) / self.h;
        let s1 = 1.0 - s;
        // Hermite basis: h00 = (1+2s)(1-s)^2, h10 = s(1-s)^2, h01 = s^2(3-2s), h11 = -s^2(1-s).
        let h00 = (1.0 + 2.0 * s) * s1 * s1;
        let h10 = s * s1 * s1 * self.h;
        let h01 = s * s * (3.0 - 2.0 * s);
        let h11 = -s * s * s1 * self.h;
        for i in 0..out.len() {
            out[i] = h00 * self.y0[i] + h10 * self.f0[i] + h01 * self.y1[i] + h11 * self.f1[i];
        }
    }
}

/// LU factorisation with partial pivoting, in place, of the row-major `n x n`
/// matrix `a` (Golub & Van Loan, Algorithm 3.4.1): afterwards `a` holds the unit
/// lower L (below the diagonal) and U, `piv[k]` the row swapped with row k at
/// step k. Returns false for a zero or non-finite pivot.
fn lu_factor(a: &mut [f64], n: usize, piv: &mut [usize]) -> bool {
    for k in 0..n {
        let mut p = k;
        let mut big = a[k * n + k].abs();
        for i in k + 1..n {
            let v = a[i * n + k].abs();
            if v > big {
                big = v;
                p = i;
            }
        }
        piv[k] = p;
        if !(big > 0.0 && big.is_finite()) {
            return false;
        }
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
        }
        let (upper, lower) = a.split_at_mut((k + 1) * n);
        let pivot_row = &upper[k * n..];
        let pivot = pivot_row[k];
        for row in lower.chunks_exact_mut(n) {
            let l = row[k] / pivot;
            row[k] = l;
            if l != 0.0 {
                for (r, p) in row[k + 1..].iter_mut().zip(&pivot_row[k + 1..]) {
                    *r -= l * p;
                }
            }
        }
    }
    true
}

/// Solves `A x = b` in place with the factors from `lu_factor`. Row slices
/// rather than `a[i * n + j]`, so that the inner products run without bounds
/// checks (the order of the operations, hence the result, is the same).
fn lu_solve(a: &[f64], n: usize, piv: &[usize], b: &mut [f64]) {
    if n == 0 {
        return;
    }
    for k in 0..n {
        b.swap(k, piv[k]);
    }
    for (i, row) in a.chunks_exact(n).enumerate() {
        let (done, rest) = b.split_at_mut(i);
        rest[0] = row[..i].iter().zip(done.iter()).fold(rest[0], |s, (l, x)| s - l * x);
    }
    for (i, row) in a.chunks_exact(n).enumerate().rev() {
        let (head, done) = b.split_at_mut(i + 1);
        let s = row[i + 1..].iter().zip(done.iter()).fold(head[i], |s, (u, x)| s - u * x);
        head[i] = s / row[i];
    }
}

/// How a stage's Newton iteration ended.
enum Newton {
    /// Converged; the largest contraction rate seen (0 if it stopped after one iteration).
    Converged { theta: f64 },
    /// Diverged, too slow, or a NaN/inf: retry with a fresh Jacobian or a smaller step.
    Failed { non_finite: bool },
}

/// Work arrays of the Newton iteration, split from the integrator so that the
/// stage solver can borrow them next to the stage vectors.
#[derive(Debug)]
struct NewtonWork {
    /// The state indices, those Newton solves for first (`order[..m]`),
    /// then the quadratures (`order[m..]`), each ascending.
    order: Vec<usize>,
    m: usize,
    /// Jacobian df/dx restricted to the Newton states' columns: row i,
    /// column c (state `order[c]`) at `jac[i * m + c]`.
    jac: Vec<f64>,
    /// Stage argument `base + d z`.
    u: Vec<f64>,
    /// f at `u`.
    fu: Vec<f64>,
    /// Newton correction of the Newton states (first m entries used).
    delta: Vec<f64>,
    /// Tolerance scale of each state for the convergence test.
    sc: Vec<f64>,
    /// LU factors of the Newton states' W = I - d h J_NN (m x m), and pivots.
    lu: Vec<f64>,
    piv: Vec<usize>,
    /// Hairer's `FACCON`: the last contraction estimate theta/(1-theta),
    /// used to judge the first iteration of the next solve.
    faccon: f64,
}

crate::clone_reusing!(NewtonWork { order, m, jac, u, fu, delta, sc, lu, piv, faccon });

impl NewtonWork {
    /// Solves `z = h f(tc, base + d z)` for z (initial guess in `z`) by
    /// simplified Newton with the factored W on the Newton states; the
    /// quadratures' entries of z follow from the converged stage.
    fn solve(&mut self, sys: &mut dyn OdeSystem, tc: f64, h: f64, base: &[f64], z: &mut [f64]) -> Newton {
        let n = z.len();
        let m = self.m;
        let mut eta = self.faccon.max(f64::EPSILON).powf(0.8);
        let mut norm_prev = 0.0;
        let mut theta_max: f64 = 0.0;
        for k in 0..MAX_NEWTON {
            for (u, (b, z)) in self.u[..n].iter_mut().zip(base[..n].iter().zip(&z[..n])) {
                *u = b + D * z;
            }
            sys.rhs(tc, &self.u, &mut self.fu);
            let delta = &mut self.delta[..m];
            for (d, &i) in delta.iter_mut().zip(&self.order[..m]) {
                *d = h * self.fu[i] - z[i];
            }
            if !control::all_finite(delta) {
                return Newton::Failed { non_finite: true };
            }
            lu_solve(&self.lu[..m * m], m, &self.piv, delta);
            let mut sum = 0.0;
            for (d, &i) in delta.iter().zip(&self.order[..m]) {
                z[i] += d;
                // The change of the stage value is d * delta.
                let r = D * d / self.sc[i];
                sum += r * r;
            }
            let norm = if m > 0 { (sum / m as f64).sqrt() } else { 0.0 };
            if !norm.is_finite() {
                return Newton::Failed { non_finite: true };
            }
            let mut theta = 0.0;
            if k > 0 {
                theta = norm / norm_prev;
                theta_max = theta_max.max(theta);
                if theta >= THETA_DIVERGE {
                    return Newton::Failed { non_finite: false };
                }
                eta = theta / (1.0 - theta);
            }
            // The remaining error is about eta * norm (Hairer & Wanner II,
            // IV.8, (8.10)-(8.11)).
            if eta * norm <= KAPPA || norm == 0.0 {
                self.faccon = eta;
                self.quadrature_stages(sys, tc, h, base, z);
                return Newton::Converged { theta: theta_max };
            }
            // Predicted error after the iterations left still too large: give
            // up early rather than waste them ((8.13) there).
            if k > 0 && theta.powi((MAX_NEWTON - 1 - k) as i32) * eta * norm > KAPPA {
                return Newton::Failed { non_finite: false };
            }
            norm_prev = norm;
        }
        Newton::Failed { non_finite: false }
    }

    /// The quadratures' stage increments `z_q = h f_q(tc, u)` at the
    /// converged stage value `u = base + d z` (one evaluation of f; none
    /// without quadratures). Linearizing instead from the last iterate with
    /// the rows J_qN of the Jacobian would save the evaluation, but the
    /// Jacobian is kept across inputs while J_qN holds them (d(v i)/dv = i),
    /// and the last correction it multiplies can be as large as the
    /// predictor's error: the ledgers of the bundled scenarios then reach 5e-6.
    fn quadrature_stages(&mut self, sys: &mut dyn OdeSystem, tc: f64, h: f64, base: &[f64], z: &mut [f64]) {
        if self.m == self.order.len() {
            return;
        }
        for i in 0..z.len() {
            self.u[i] = base[i] + D * z[i];
        }
        sys.rhs(tc, &self.u, &mut self.fu);
        for &q in &self.order[self.m..] {
            z[q] = h * self.fu[q];
        }
    }

    /// `e <- W^-1 e` with W = I - d h_lu J of the whole system: the Newton
    /// states through the LU factors, then the quadratures' rows, which W
    /// couples to the Newton states only: `e_q + d h_lu J_qN (W_NN^-1 e_N)`.
    fn apply_w_inverse(&mut self, h_lu: f64, e: &mut [f64]) {
        let m = self.m;
        let en = &mut self.delta[..m];
        for (v, &i) in en.iter_mut().zip(&self.order[..m]) {
            *v = e[i];
        }
        lu_solve(&self.lu[..m * m], m, &self.piv, en);
        for (v, &i) in en.iter().zip(&self.order[..m]) {
            e[i] = *v;
        }
        for &q in &self.order[m..] {
            let row = &self.jac[q * m..(q + 1) * m];
            let de: f64 = row.iter().zip(en.iter()).map(|(j, v)| j * v).sum();
            e[q] += D * h_lu * de;
        }
    }
}

#[derive(Debug)]
pub struct TrBdf2 {
    n: usize,
    tol: Tolerances,
    /// Step size the next step tries; 0 = choose one by `control::initial_step`.
    h: f64,
    /// `f0` holds f(t, x) (after a step: z/h of the BDF2 stage, see `advance`).
    have_f0: bool,
    rejected_last: bool,
    accepted: u64,
    rejected: u64,
    f0: Vec<f64>,
    /// A Jacobian has been computed since `new`/`restart`.
    jac_valid: bool,
    /// The Jacobian was computed at the current (t, x).
    jac_current: bool,
    /// Recompute the Jacobian before the next step (slow convergence).
    jac_wanted: bool,
    /// Step size the LU factors were computed for; NaN = none.
    lu_h: f64,
    /// Increments z_n = h f_n, z_g, z.
    zn: Vec<f64>,
    zg: Vec<f64>,
    z: Vec<f64>,
    /// Base vectors of the two stages, then the error estimate.
    base: Vec<f64>,
    y_new: Vec<f64>,
    est: Vec<f64>,
    /// Scratch for the Jacobian and the starting step.
    x_pert: Vec<f64>,
    f_pert: Vec<f64>,
    f_base: Vec<f64>,
    nw: NewtonWork,
    dense: Hermite,
    events: Events,
}

crate::clone_reusing!(TrBdf2 {
    n,
    tol,
    h,
    have_f0,
    rejected_last,
    accepted,
    rejected,
    f0,
    jac_valid,
    jac_current,
    jac_wanted,
    lu_h,
    zn,
    zg,
    z,
    base,
    y_new,
    est,
    x_pert,
    f_pert,
    f_base,
    nw,
    dense,
    events
});

impl TrBdf2 {
    pub fn new(n_states: usize, n_events: usize, tol: Tolerances) -> Self {
        let n = n_states;
        let v = || vec![0.0; n];
        TrBdf2 {
            n,
            tol: control::sanitize(tol),
            h: 0.0,
            have_f0: false,
            rejected_last: false,
            accepted: 0,
            rejected: 0,
            f0: v(),
            jac_valid: false,
            jac_current: false,
            jac_wanted: false,
            lu_h: f64::NAN,
            zn: v(),
            zg: v(),
            z: v(),
            base: v(),
            y_new: v(),
            est: v(),
            x_pert: v(),
            f_pert: v(),
            f_base: v(),
            nw: NewtonWork {
                order: (0..n).collect(),
                m: n,
                jac: vec![0.0; n * n],
                u: v(),
                fu: v(),
                delta: v(),
                sc: v(),
                lu: vec![0.0; n * n],
                piv: vec![0; n],
                faccon: 1.0,
            },
            dense: Hermite { t0: 0.0, h: 1.0, y0: v(), f0: v(), y1: v(), f1: v() },
            events: Events::new(n, n_events),
        }
    }

    /// Declares `states` quadratures: no derivative depends on them (their
    /// own included). Newton then solves for the other states only; see the
    /// module documentation. Panics on an index out of range (the unit's
    /// declarations give valid ones).
    pub fn with_quadratures(mut self, states: &[usize]) -> Self {
        let n = self.n;
        assert!(states.iter().all(|&q| q < n), "quadrature index out of range in {states:?} ({n} states)");
        let (newton, quad): (Vec<usize>, Vec<usize>) = (0..n).partition(|i| !states.contains(i));
        self.nw.m = newton.len();
        self.nw.order = [newton, quad].concat();
        self.restart();
        self
    }

    /// Integrates from `*t` to exactly `t_end`, or to the first located event.
    /// `x.len()` must be the `n_states` given to `new`. A `t_end <= *t` returns
    /// `Reached` at once without touching `t` or `x`.
    pub fn advance(
        &mut self,
        sys: &mut dyn OdeSystem,
        t: &mut f64,
        x: &mut [f64],
        t_end: f64,
    ) -> Result<Advance, SolverError> {
        debug_assert_eq!(x.len(), self.n);
        if !t.is_finite() || t_end.is_nan() || !control::all_finite(x) {
            return Err(SolverError::NotFinite { t: *t });
        }
        if let Some(indicator) = self.events.start(sys, *t, x) {
            return Ok(Advance::Event { indicator });
        }
        if t_end <= *t {
            return Ok(Advance::Reached);
        }
        if !self.have_f0 {
            sys.rhs(*t, x, &mut self.f0);
            if !control::all_finite(&self.f0) {
                return Err(SolverError::NotFinite { t: *t });
            }
            self.have_f0 = true;
            self.jac_current = false;
        }
        if !(self.h > 0.0 && self.h.is_finite()) {
            self.h =
                control::initial_step(sys, &self.tol, 2, *t, t_end, x, &self.f0, &mut self.x_pert, &mut self.f_pert);
        }

        let mut newton_fails = 0u32;
        let mut non_finite = 0u32;
        loop {
            let p = control::plan(*t, t_end, self.h, self.tol.max_step);
            let h = p.h;
            let h_min = control::h_min(*t);
            if !p.last && h < h_min {
                return Err(SolverError::StepTooSmall { t: *t, h_min });
            }
            if !self.jac_valid || (self.jac_wanted && !self.jac_current) {
                self.jacobian(sys, *t, x, h)?;
            }
            // The factors of W for a step size within LU_REUSE of this one
            // serve as well: only the Newton contraction depends on them.
            if !((h / self.lu_h - 1.0).abs() <= LU_REUSE) && !self.factor(h) {
                // W singular for this h (or J not finite): try a smaller step.
                self.rejected += 1;
                self.rejected_last = true;
                newton_fails += 1;
                self.h = 0.25 * h;
                if newton_fails >= MAX_NEWTON_FAILS || self.h < h_min {
                    return Err(SolverError::NewtonFailed { t: *t });
                }
                continue;
            }

            match self.try_step(sys, *t, x, h, p.t_new) {
                Err(non_finite_values) => {
                    self.rejected += 1;
                    self.rejected_last = true;
                    if non_finite_values {
                        non_finite += 1;
                        self.h = 0.25 * h;
                        if non_finite >= MAX_NON_FINITE || self.h < h_min {
                            return Err(SolverError::NotFinite { t: *t });
                        }
                    } else if !self.jac_current {
                        // Perhaps only the Jacobian is out of date: same h, fresh J.
                        self.jacobian(sys, *t, x, h)?;
                    } else {
                        newton_fails += 1;
                        self.h = 0.25 * h;
                        if newton_fails >= MAX_NEWTON_FAILS || self.h < h_min {
                            return Err(SolverError::NewtonFailed { t: *t });
                        }
                    }
                    continue;
                }
                Ok(err) if !err.is_finite() => {
                    self.rejected += 1;
                    self.rejected_last = true;
                    non_finite += 1;
                    self.h = 0.25 * h;
                    if non_finite >= MAX_NON_FINITE || self.h < h_min {
                        return Err(SolverError::NotFinite { t: *t });
                    }
                    continue;
                }
                Ok(err) if err > 1.0 => {
                    self.rejected += 1;
                    self.rejected_last = true;
                    self.h = control::after_reject(h, err, ERR_ORDER);
                    if self.h < h_min {
                        return Err(SolverError::StepTooSmall { t: *t, h_min });
                    }
                    // After a rejection, a stale Jacobian is the usual suspect.
                    self.jac_wanted = true;
                    continue;
                }
                Ok(err) => {
                    self.accepted += 1;
                    self.h = control::after_accept(&p, err, ERR_ORDER, FAC_MAX, self.rejected_last, self.tol.max_step);
                    self.rejected_last = false;
                }
            }

            // Accepted: move to (t_new, y_new). The slope there is z/h from the
            // BDF2 stage: it satisfies the method's equations, whereas
            // f(t_new, y_new) would amplify the Newton residual by the stiff
            // eigenvalues (and cost an evaluation).
            let t0 = *t;
            if self.events.active() {
                let d = &mut self.dense;
                d.t0 = t0;
                d.h = h;
                d.y0.copy_from_slice(x);
                d.f0.copy_from_slice(&self.f0);
                d.y1.copy_from_slice(&self.y_new);
                for i in 0..self.n {
                    d.f1[i] = self.z[i] / h;
                }
            }
            *t = p.t_new;
            x.copy_from_slice(&self.y_new);
            for i in 0..self.n {
                self.f0[i] = self.z[i] / h;
            }
            self.jac_current = false;
            if let Some((indicator, te)) = self.events.after_step(sys, &self.dense, t0, p.t_new, x) {
                *t = te;
                x.copy_from_slice(&self.events.x_event);
                self.have_f0 = false;
                return Ok(Advance::Event { indicator });
            }
            if p.t_new == t_end {
                return Ok(Advance::Reached);
            }
            newton_fails = 0;
            non_finite = 0;
        }
    }

    /// One TR-BDF2 step of size h from (t, x) with `f0` = f(t, x) and W
    /// factored for h. Ok(error norm) with `y_new` and `z` filled, or
    /// Err(non-finite?) when a Newton iteration failed.
    fn try_step(&mut self, sys: &mut dyn OdeSystem, t: f64, x: &[f64], h: f64, t_new: f64) -> Result<f64, bool> {
        let n = self.n;
        // Vectors cut to n, so that the loops run without bounds checks (the
        // same operations in the same order).
        let x = &x[..n];
        {
            let (sc, zn, f0) = (&mut self.nw.sc[..n], &mut self.zn[..n], &self.f0[..n]);
            for i in 0..n {
                sc[i] = control::scale(&self.tol, x[i], x[i]);
                zn[i] = h * f0[i];
            }
        }
        // TR stage: z_g = h f(t + gamma h, x + d z_n + d z_g), guess z_g = z_n.
        {
            let (base, zg, zn) = (&mut self.base[..n], &mut self.zg[..n], &self.zn[..n]);
            for i in 0..n {
                base[i] = x[i] + D * zn[i];
                zg[i] = zn[i];
            }
        }
        let tg = (t + GAMMA * h).min(t_new);
        let theta1 = match self.nw.solve(sys, tg, h, &self.base, &mut self.zg) {
            Newton::Converged { theta } => theta,
            Newton::Failed { non_finite } => return Err(non_finite),
        };
        // BDF2 stage: z = h f(t + h, x + w z_n + w z_g + d z).
        {
            let (base, z, zn, zg) = (&mut self.base[..n], &mut self.z[..n], &self.zn[..n], &self.zg[..n]);
            for i in 0..n {
                base[i] = x[i] + W * (zn[i] + zg[i]);
                z[i] = P1 * zn[i] + P2 * zg[i];
            }
        }
        let theta2 = match self.nw.solve(sys, t_new, h, &self.base, &mut self.z) {
            Newton::Converged { theta } => theta,
            Newton::Failed { non_finite } => return Err(non_finite),
        };
        if theta1.max(theta2) > THETA_SLOW {
            self.jac_wanted = true;
        }
        {
            let (y_new, est, base) = (&mut self.y_new[..n], &mut self.est[..n], &self.base[..n]);
            let (z, zn, zg) = (&self.z[..n], &self.zn[..n], &self.zg[..n]);
            for i in 0..n {
                y_new[i] = base[i] + D * z[i];
                est[i] = E1 * zn[i] + E2 * zg[i] + E3 * z[i];
            }
        }
        self.nw.apply_w_inverse(self.lu_h, &mut self.est);
        if !control::all_finite(&self.y_new) {
            return Ok(f64::NAN);
        }
        Ok(control::rms_norm(&self.tol, &self.est, x, &self.y_new))
    }

    /// Finite-difference Jacobian at (t, x): n + 1 evaluations of f (one per
    /// Newton state for its column, one per quadrature to check that its
    /// column is zero). Increments as in SUNDIALS CVODE's `cvDlsDenseDQJac`:
    /// `max(sqrt(eps) |x_j|, min_inc * scale_j)`, with `min_inc` tied to the
    /// size of a step's change so that states near zero still get an
    /// increment above the round-off of f.
    fn jacobian(&mut self, sys: &mut dyn OdeSystem, t: f64, x: &[f64], h: f64) -> Result<(), SolverError> {
        let n = self.n;
        let srur = f64::EPSILON.sqrt();
        let mut fnorm = 0.0;
        for i in 0..n {
            fnorm += (self.f0[i] / control::scale(&self.tol, x[i], x[i])).powi(2);
        }
        let fnorm = if n > 0 { (fnorm / n as f64).sqrt() } else { 0.0 };
        let min_inc = if fnorm > 0.0 { 1000.0 * h * f64::EPSILON * n as f64 * fnorm } else { 1.0 };
        // The base value must be f(t, x) itself: `f0` may be z/h from the last
        // step, which differs from it by the stiff eigenvalues times the Newton
        // error, more than the differences the quotients are made of.
        sys.rhs(t, x, &mut self.f_base);
        self.x_pert.copy_from_slice(x);
        let m = self.nw.m;
        for c in 0..n {
            let j = self.nw.order[c];
            let xj = x[j];
            let inc = (srur * xj.abs()).max(min_inc * control::scale(&self.tol, xj, xj));
            self.x_pert[j] = xj + inc;
            // The increment actually represented.
            let inc = self.x_pert[j] - xj;
            sys.rhs(t, &self.x_pert, &mut self.f_pert);
            self.x_pert[j] = xj;
            if c >= m {
                if self.f_pert != self.f_base && control::all_finite(&self.f_base) {
                    return Err(SolverError::NotAQuadrature { state: j, t });
                }
                continue;
            }
            for i in 0..n {
                self.nw.jac[i * m + c] = (self.f_pert[i] - self.f_base[i]) / inc;
            }
        }
        if !control::all_finite(&self.nw.jac[..n * m]) {
            return Err(SolverError::NotFinite { t });
        }
        self.jac_valid = true;
        self.jac_current = true;
        self.jac_wanted = false;
        self.lu_h = f64::NAN;
        Ok(())
    }

    /// Factors W_NN = I - d h J_NN (the Newton states) for step h.
    fn factor(&mut self, h: f64) -> bool {
        let nw = &mut self.nw;
        let m = nw.m;
        for (r, &i) in nw.order[..m].iter().enumerate() {
            for c in 0..m {
                nw.lu[r * m + c] = -D * h * nw.jac[i * m + c] + if r == c { 1.0 } else { 0.0 };
            }
        }
        let ok = lu_factor(&mut nw.lu[..m * m], m, &mut nw.piv[..m]);
        self.lu_h = if ok { h } else { f64::NAN };
        ok
    }

    /// Forget f(t, x), the Jacobian, the event signs and the step size (see
    /// `Integrator::restart`).
    pub fn restart(&mut self) {
        self.h = 0.0;
        self.have_f0 = false;
        self.rejected_last = false;
        self.jac_valid = false;
        self.jac_current = false;
        self.jac_wanted = false;
        self.lu_h = f64::NAN;
        self.nw.faccon = 1.0;
        self.events.reset();
    }

    /// New inputs at the current point (see `Integrator::inputs_changed`):
    /// forget f(t, x) and the event signs; keep the step size, the Jacobian,
    /// its factors and the Newton contraction estimate. The Jacobian is no
    /// longer the one at the current point, so a Newton failure refreshes it.
    pub fn inputs_changed(&mut self) {
        self.have_f0 = false;
        self.jac_current = false;
        self.events.reset();
    }

    pub fn step_hint(&self) -> f64 {
        self.h
    }

    /// A non-positive or non-finite `h` means "choose one".
    pub fn set_step_hint(&mut self, h: f64) {
        self.h = if h > 0.0 && h.is_finite() { h } else { 0.0 };
    }

    pub fn counts(&self) -> (u64, u64) {
        (self.accepted, self.rejected)
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::super::{Advance, Integrator, Method, SolverError, Tolerances};
    use super::{lu_factor, lu_solve};
    use std::f64::consts::PI;

    fn tol(rel: f64, abs: f64) -> Tolerances {
        Tolerances { rel, abs, max_step: f64::INFINITY }
    }

    #[test]
    fn lu_solves_with_pivoting() {
        // Needs a row swap at the first column (zero pivot without one).
        let mut a = [0.0, 2.0, 1.0, 1.0, 1.0, 1.0, 2.0, 1.0, 3.0];
        let x = [1.0, -2.0, 3.0];
        let mut b = [0.0; 3];
        for i in 0..3 {
            b[i] = (0..3).map(|j| a[i * 3 + j] * x[j]).sum();
        }
        let mut piv = [0; 3];
        assert!(lu_factor(&mut a, 3, &mut piv));
        lu_solve(&a, 3, &piv, &mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-14, "{b:?}");
        }
        let mut singular = [1.0, 2.0, 2.0, 4.0];
        assert!(!lu_factor(&mut singular, 2, &mut [0; 2]));
    }

    /// x' = -x to t = 1. The error control bounds the error per step, so a
    /// 2nd-order method's global error is about (steps x tol): here ~100 steps,
    /// and it scales like tol^(2/3) (steps ~ tol^(-1/3)).
    #[test]
    fn decay_matches_exp() {
        let err = |rel: f64| {
            let mut s = sys(decay);
            let mut integ = Integrator::new(Method::TrBdf2, 1, 0, tol(rel, 1e-14));
            let (mut t, mut x) = (0.0, [1.0]);
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 1.0), Ok(Advance::Reached));
            assert_eq!(t, 1.0);
            let e = (x[0] - (-1.0f64).exp()).abs() / (-1.0f64).exp();
            eprintln!("trbdf2 decay rel {rel:e}: relative error {e:e}, steps {:?}", integ.counts());
            e
        };
        let (e6, e8) = (err(1e-6), err(1e-8));
        assert!(e8 < 200.0 * 1e-8, "error {e8:e}");
        assert!(e6 < 200.0 * 1e-6, "error {e6:e}");
        let ratio = e6 / e8;
        assert!((10.0..45.0).contains(&ratio), "tolerance proportionality {ratio} (expected ~ 100^(2/3) = 21.5)");
    }

    #[test]
    fn oscillator_ten_periods() {
        let mut s = sys(oscillator);
        let mut integ = Integrator::new(Method::TrBdf2, 2, 0, tol(1e-8, 1e-10));
        let (mut t, mut x) = (0.0, [1.0, 0.0]);
        assert_eq!(integ.advance(&mut s, &mut t, &mut x, 20.0 * PI), Ok(Advance::Reached));
        let amp = (x[0].hypot(x[1]) - 1.0).abs();
        let phase = (-x[1]).atan2(x[0]).abs();
        eprintln!(
            "trbdf2 oscillator 10 periods rel 1e-8: amplitude error {amp:e}, phase error {phase:e}, steps {:?}",
            integ.counts()
        );
        // ~15000 steps of a 2nd-order method: the phase error accumulates (its
        // amplitude error is small because the TR stage conserves energy).
        assert!(amp < 1e-6 && phase < 2e-4, "amplitude {amp:e} phase {phase:e}");
    }

    /// Fixed steps: global error ~ h^2, halving h divides it by about 4.
    #[test]
    fn order_two() {
        let err = |h: f64| {
            let mut s = sys(oscillator);
            let mut integ = Integrator::new(Method::TrBdf2, 2, 0, Tolerances { rel: 1e3, abs: 1e3, max_step: h });
            integ.set_step_hint(h);
            let (mut t, mut x) = (0.0, [1.0, 0.0]);
            integ.advance(&mut s, &mut t, &mut x, 2.0).unwrap();
            assert_eq!(integ.counts(), ((2.0 / h) as u64, 0));
            (x[0] - 2.0f64.cos()).hypot(x[1] + 2.0f64.sin())
        };
        let (e1, e2, e3) = (err(1.0 / 16.0), err(1.0 / 32.0), err(1.0 / 64.0));
        eprintln!("trbdf2 fixed-step errors {e1:e} {e2:e} {e3:e}, ratios {} {}", e1 / e2, e2 / e3);
        for r in [e1 / e2, e2 / e3] {
            assert!((3.6..4.4).contains(&r), "ratio {r}");
        }
    }

    /// x' = -1e6 (x - cos t) - sin t, x(0) = 1: the solution is cos t, with a
    /// stiff eigenvalue of -1e6. An explicit method would need > 1e6 steps.
    #[test]
    fn stiff_cosine() {
        let mut s = sys(|t: f64, x: &[f64], dx: &mut [f64]| dx[0] = -1e6 * (x[0] - t.cos()) - t.sin());
        let mut integ = Integrator::new(Method::TrBdf2, 1, 0, tol(1e-6, 1e-8));
        let (mut t, mut x) = (0.0, [1.0]);
        let mut worst: f64 = 0.0;
        for k in 1..=100 {
            let te = 0.1 * k as f64;
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, te), Ok(Advance::Reached));
            worst = worst.max((x[0] - te.cos()).abs());
        }
        let (acc, rej) = integ.counts();
        eprintln!(
            "trbdf2 stiff cos to t=10: max error {worst:e}, steps {acc} accepted {rej} rejected, {} rhs",
            s.n_rhs
        );
        assert!(worst < 1e-5, "max error {worst:e}");
        assert!(acc + rej < 2000, "{acc} + {rej} steps");
    }

    /// An RC low-pass driven by a sinusoidal current, C v' = i(t) - v/R with
    /// tau = RC = 1e-9 s and steps up to 1e-3 s (h/tau = 1e6), from rest and
    /// from 1 V (a fast transient first). Closed form:
    /// v = A sin(wt - phi) + (v0 + A sin(phi)) e^(-t/tau), A = I R / sqrt(1 + (w tau)^2),
    /// phi = atan(w tau).
    #[test]
    fn stiff_rc_steady_state() {
        let (r, c, i0, w) = (1e3, 1e-12, 1e-3, 2.0 * PI * 10.0);
        let tau = r * c;
        let (a, phi) = (i0 * r / (1.0 + (w * tau).powi(2)).sqrt(), (w * tau).atan());
        for v0 in [0.0, 1.0] {
            let mut s = sys(move |t: f64, x: &[f64], dx: &mut [f64]| dx[0] = (i0 * (w * t).sin() - x[0] / r) / c);
            let mut integ = Integrator::new(Method::TrBdf2, 1, 0, Tolerances { rel: 1e-6, abs: 1e-9, max_step: 1e-3 });
            let exact = |t: f64| a * (w * t - phi).sin() + (v0 + a * phi.sin()) * (-t / tau).exp();
            let (mut t, mut x) = (0.0, [v0]);
            let mut worst: f64 = 0.0;
            for k in 1..=200 {
                let te = 1e-3 * k as f64;
                assert_eq!(integ.advance(&mut s, &mut t, &mut x, te), Ok(Advance::Reached));
                worst = worst.max((x[0] - exact(te)).abs());
            }
            let (acc, rej) = integ.counts();
            eprintln!("trbdf2 RC tau=1e-9, v0 = {v0} V, 200 x 1e-3 s: max error {worst:e} V (amplitude {a} V), steps {acc} accepted {rej} rejected");
            assert!(worst < 1e-6 * a, "max error {worst:e}");
            // From rest ~200 steps of max_step; from 1 V the decay is resolved
            // to rel 1e-6 first (steps of ~0.03 tau until it is below abs/rel),
            // a few hundred more.
            let limit = if v0 == 0.0 { 250 } else { 800 };
            assert!(acc + rej < limit, "{acc} + {rej} steps");
        }
    }

    /// The RC node of the next tests: C v' = i - v / R with its energies
    /// e_in' = v i and e_r' = v^2 / R, driven by i0 sin(w t) given per
    /// communication step of `RC_STEP` as a value and a secant slope (as the
    /// FMU receives it), under power_electronics's tolerances and 2e-5 s cap.
    const RC: (f64, f64, f64, f64) = (8e4, 20e-9, 1e-4, 2.0 * PI * 100.0);
    const RC_STEP: f64 = 1e-4;

    /// The amplitude of the RC node's steady voltage.
    fn rc_amplitude() -> f64 {
        let (r, c, i0, w) = RC;
        i0 * r / (1.0 + (w * r * c).powi(2)).sqrt()
    }

    /// Runs the RC node over `steps` communication steps with `quadratures`
    /// declared, `between` called on the integrator before each step.
    /// Returns the largest error of v against the closed form of the RC
    /// response to the piecewise-linear current, the energy balance
    /// (e_in - C v^2 / 2 - e_r) / e_in, the derivative calls, the final state.
    fn rc_node(quadratures: &[usize], steps: usize, between: impl Fn(&mut Integrator)) -> (f64, f64, u64, [f64; 3]) {
        use std::cell::Cell;
        let (r, c, i0, w) = RC;
        let (tau, h) = (r * c, RC_STEP);
        let current = |t: f64| i0 * (w * t).sin();
        // (value, slope, time set) of the held input
        let input = Cell::new((0.0, 0.0, 0.0));
        let mut s = sys(|t: f64, x: &[f64], dx: &mut [f64]| {
            let (u, du, t0) = input.get();
            let i = u + du * (t - t0);
            dx[0] = (i - x[0] / r) / c;
            dx[1] = x[0] * i;
            dx[2] = x[0] * x[0] / r;
        });
        let mut integ = Integrator::new(Method::TrBdf2, 3, 0, Tolerances { rel: 1e-7, abs: 1e-14, max_step: 2e-5 })
            .with_quadratures(quadratures);
        let (mut t, mut x) = (0.0, [0.0; 3]);
        let (mut worst, mut v_exact): (f64, f64) = (0.0, 0.0);
        for k in 1..=steps {
            let (u, du) = (current(t), (current(t + h) - current(t)) / h);
            input.set((u, du, t));
            // C v' = u + du s - v / R over the step: v = R (u - du tau) + R du s
            // + (v0 - R (u - du tau)) e^(-s / tau).
            let base = r * (u - du * tau);
            v_exact = base + r * du * h + (v_exact - base) * (-h / tau).exp();
            between(&mut integ);
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, k as f64 * h), Ok(Advance::Reached));
            worst = worst.max((x[0] - v_exact).abs());
        }
        let balance = (x[1] - 0.5 * c * x[0] * x[0] - x[2]) / x[1];
        (worst, balance, s.n_rhs, x)
    }

    /// The RC node (energies as ordinary states) run with `inputs_changed`
    /// (the Jacobian kept) and with `restart` (a fresh finite-difference
    /// Jacobian each step): the first needs at least n fewer evaluations per
    /// step, and both match the closed form and the energy balance.
    #[test]
    fn inputs_changed_keeps_the_jacobian_and_the_accuracy() {
        let amp = rc_amplitude();
        let steps = 500;
        let (worst_keep, bal_keep, rhs_keep, x_keep) = rc_node(&[], steps, |integ| integ.inputs_changed());
        let (worst_fresh, bal_fresh, rhs_fresh, x_fresh) = rc_node(&[], steps, |integ| {
            let hint = integ.step_hint();
            integ.restart();
            integ.set_step_hint(hint);
        });
        eprintln!(
            "trbdf2 RC with inputs per step: Jacobian kept {worst_keep:e} V of {amp} V, balance {bal_keep:e}, {rhs_keep} rhs; fresh {worst_fresh:e} V, balance {bal_fresh:e}, {rhs_fresh} rhs"
        );
        for worst in [worst_keep, worst_fresh] {
            assert!(worst < 1e-5 * amp, "worst {worst:e} V");
        }
        for bal in [bal_keep, bal_fresh] {
            assert!(bal.abs() < 1e-5, "balance {bal:e}");
        }
        assert!((x_keep[0] - x_fresh[0]).abs() < 1e-6 * amp);
        assert!(
            rhs_keep + 3 * steps as u64 <= rhs_fresh,
            "{rhs_keep} rhs with the Jacobian kept, {rhs_fresh} with fresh ones"
        );
    }

    /// x0' = -x0, x1' = x0 with x1 a quadrature: x1 = 1 - e^-t, and x0 + x1 = 1
    /// up to Newton's residual on x0 (x1's stages are taken at the converged
    /// x0, so z_1 = -z_0 but for that residual, below KAPPA times the
    /// tolerance per step; a full Newton iteration on both keeps this linear
    /// invariant to rounding, since 1^T W = 1^T).
    #[test]
    fn quadrature_follows_the_converged_stages() {
        let mut s = sys(|_, x: &[f64], dx: &mut [f64]| {
            dx[0] = -x[0];
            dx[1] = x[0];
        });
        let mut integ = Integrator::new(Method::TrBdf2, 2, 0, tol(1e-6, 1e-12)).with_quadratures(&[1]);
        let (mut t, mut x) = (0.0, [1.0, 0.0]);
        let mut worst_sum: f64 = 0.0;
        let mut worst: f64 = 0.0;
        for k in 1..=20 {
            let te = 0.1 * k as f64;
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, te), Ok(Advance::Reached));
            worst_sum = worst_sum.max((x[0] + x[1] - 1.0).abs());
            worst = worst.max((x[1] - (1.0 - (-te).exp())).abs());
        }
        eprintln!(
            "trbdf2 quadrature of e^-t: error {worst:e}, |x0 + x1 - 1| {worst_sum:e}, steps {:?}",
            integ.counts()
        );
        let steps = integ.counts().0 as f64;
        assert!(worst_sum < steps * super::KAPPA * 1e-6, "x0 + x1 - 1 = {worst_sum:e}");
        assert!(worst < 2e-5, "error {worst:e}");
    }

    /// A declared quadrature that a derivative depends on is refused at the
    /// first Jacobian, naming the state, whether another state's derivative
    /// or its own reads it (x1 starts away from 0: at 0 its finite-difference
    /// increment is below the rounding of f, and the dependence is as
    /// invisible to the check as it would be to the Jacobian).
    #[test]
    fn a_wrong_quadrature_declaration_is_an_error() {
        let f = |_: f64, x: &[f64], dx: &mut [f64]| {
            dx[0] = -x[0];
            dx[1] = x[0] - 1e-3 * x[1];
        };
        for q in [0, 1] {
            let mut s = sys(f);
            let mut integ = Integrator::new(Method::TrBdf2, 2, 0, tol(1e-6, 1e-12)).with_quadratures(&[q]);
            let (mut t, mut x) = (0.0, [1.0, 0.5]);
            let r = integ.advance(&mut s, &mut t, &mut x, 1.0);
            assert!(matches!(r, Err(SolverError::NotAQuadrature { state, .. }) if state == q), "{q}: {r:?}");
        }
    }

    /// The RC node with its two energies declared quadratures: the same
    /// closed form, the same energy balance, and the same result as with all
    /// three states in Newton to well within the tolerances.
    #[test]
    fn quadratures_keep_the_rc_node_and_its_energy_balance() {
        let amp = rc_amplitude();
        let (worst_q, bal_q, _, x_q) = rc_node(&[1, 2], 1000, |integ| integ.inputs_changed());
        let (worst_n, bal_n, _, x_n) = rc_node(&[], 1000, |integ| integ.inputs_changed());
        eprintln!(
            "trbdf2 RC, energies as quadratures: {worst_q:e} V of {amp} V, balance {bal_q:e}; in Newton: {worst_n:e} V, balance {bal_n:e}; energies {:e} {:e} vs {:e} {:e}",
            x_q[1], x_q[2], x_n[1], x_n[2]
        );
        for (worst, bal) in [(worst_q, bal_q), (worst_n, bal_n)] {
            assert!(worst < 1e-5 * amp, "worst {worst:e} V");
            assert!(bal.abs() < 1e-6, "balance {bal:e}");
        }
        for i in 1..3 {
            assert!((x_q[i] - x_n[i]).abs() < 1e-6 * x_n[i], "energy {i}: {} vs {}", x_q[i], x_n[i]);
        }
    }

    /// Robertson's chemical kinetics, the classic stiff test (Hairer & Wanner
    /// II, IV.1); reference values at t = 40 from the literature:
    /// (0.7158270687, 9.185534764e-6, 0.2841637457).
    #[test]
    fn robertson() {
        let f = |_: f64, y: &[f64], dy: &mut [f64]| {
            dy[0] = -0.04 * y[0] + 1e4 * y[1] * y[2];
            dy[2] = 3e7 * y[1] * y[1];
            dy[1] = -dy[0] - dy[2];
        };
        let mut s = sys(f);
        let mut integ = Integrator::new(Method::TrBdf2, 3, 0, tol(1e-6, 1e-10));
        let (mut t, mut y) = (0.0, [1.0, 0.0, 0.0]);
        assert_eq!(integ.advance(&mut s, &mut t, &mut y, 40.0), Ok(Advance::Reached));
        let reference = [0.7158270687, 9.185534764e-6, 0.2841637457];
        let rel: Vec<f64> = (0..3).map(|i| ((y[i] - reference[i]) / reference[i]).abs()).collect();
        eprintln!("trbdf2 Robertson t=40: relative errors {rel:?}, steps {:?}", integ.counts());
        for e in &rel {
            assert!(*e < 1e-4, "{rel:?}");
        }
        assert_eq!(integ.advance(&mut s, &mut t, &mut y, 1e5), Ok(Advance::Reached));
        assert!((y.iter().sum::<f64>() - 1.0).abs() < 1e-6, "mass {y:?}");
        eprintln!("trbdf2 Robertson t=1e5: {y:?}, steps {:?}", integ.counts());
    }

    /// Van der Pol with mu = 1000 (relaxation oscillations): the period is
    /// (3 - 2 ln 2) mu + 3 a mu^(-1/3) + O(ln(mu)/mu), a = 2.338 the first zero of
    /// Ai(-x) (Grasman, *Asymptotic Methods for Relaxation Oscillations*, 1987),
    /// = 1614.4 for mu = 1000. Measured between zero crossings of x of the same
    /// direction, located as events.
    #[test]
    fn van_der_pol_period() {
        let mu = 1000.0;
        let f = move |_: f64, x: &[f64], dx: &mut [f64]| {
            dx[0] = x[1];
            dx[1] = mu * (1.0 - x[0] * x[0]) * x[1] - x[0];
        };
        let mut s = sys_ev(f, |_, x: &[f64], z: &mut [f64]| z[0] = x[0]);
        let mut integ = Integrator::new(Method::TrBdf2, 2, 1, tol(1e-6, 1e-6));
        let (mut t, mut x) = (0.0, [2.0, 0.0]);
        let mut crossings = Vec::new();
        while t < 4000.0 {
            if let Advance::Event { .. } = integ.advance(&mut s, &mut t, &mut x, 4000.0).unwrap() {
                crossings.push(t);
                integ.restart();
            }
        }
        let period = crossings[2] - crossings[0];
        let asymptotic = (3.0 - 2.0 * 2f64.ln()) * mu + 3.0 * 2.338107 * mu.powf(-1.0 / 3.0);
        eprintln!(
            "trbdf2 Van der Pol mu=1000: crossings {crossings:?}, period {period} vs {asymptotic}, steps {:?}",
            integ.counts()
        );
        assert!(crossings.len() >= 4);
        assert!((period - asymptotic).abs() < 2.0, "period {period}");
        assert!((crossings[3] - crossings[1] - period).abs() < 0.5);
    }

    #[test]
    fn t_end_exact_and_never_passed() {
        let mut s = sys(|t: f64, x: &[f64], dx: &mut [f64]| dx[0] = -1e6 * (x[0] - t.cos()) - t.sin());
        let mut integ = Integrator::new(Method::TrBdf2, 1, 0, tol(1e-6, 1e-9));
        let (mut t, mut x) = (0.0, [1.0]);
        for k in 1..=37 {
            let t_end = k as f64 * 0.1 + 1e-13;
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, t_end), Ok(Advance::Reached));
            assert_eq!(t, t_end);
            assert!(s.t_max <= t_end, "rhs at {} beyond {t_end}", s.t_max);
        }
    }

    /// `restart` forgets the step size (a fresh starting step follows), and a
    /// hint set afterwards is used as is.
    #[test]
    fn restart_and_step_hint() {
        let mut s = sys(decay);
        let mut integ = Integrator::new(Method::TrBdf2, 1, 0, tol(1e-6, 1e-9));
        let (mut t, mut x) = (0.0, [1.0]);
        integ.advance(&mut s, &mut t, &mut x, 1.0).unwrap();
        assert!(integ.step_hint() > 0.0);
        integ.restart();
        assert_eq!(integ.step_hint(), 0.0);
        integ.set_step_hint(0.125);
        assert_eq!(integ.step_hint(), 0.125);
        integ.set_step_hint(f64::NAN);
        assert_eq!(integ.step_hint(), 0.0);
        integ.set_step_hint(-1.0);
        assert_eq!(integ.step_hint(), 0.0);
    }

    #[test]
    fn falling_ball_event() {
        let mut s = sys_ev(falling, |_, x: &[f64], z: &mut [f64]| z[0] = x[0]);
        let mut integ = Integrator::new(Method::TrBdf2, 2, 1, tol(1e-8, 1e-10));
        let (mut t, mut x) = (0.0, [10.0, 0.0]);
        assert_eq!(integ.advance(&mut s, &mut t, &mut x, 5.0), Ok(Advance::Event { indicator: 0 }));
        let exact = (2.0 * 10.0 / 9.81f64).sqrt();
        eprintln!("trbdf2 falling ball: event time error {:e}", t - exact);
        // TR-BDF2 and the cubic Hermite interpolant are exact on quadratics.
        assert!((t - exact).abs() < 1e-10);
        assert!(x[0] <= 0.0);
    }

    #[test]
    fn cos_zero_at_half_pi() {
        let mut s = sys_ev(oscillator, |_, x: &[f64], z: &mut [f64]| z[0] = x[0]);
        let mut integ = Integrator::new(Method::TrBdf2, 2, 1, tol(1e-10, 1e-12));
        let (mut t, mut x) = (0.0, [1.0, 0.0]);
        assert_eq!(integ.advance(&mut s, &mut t, &mut x, 10.0), Ok(Advance::Event { indicator: 0 }));
        eprintln!("trbdf2 cos zero rel 1e-10: event time error {:e}, steps {:?}", t - PI / 2.0, integ.counts());
        // Dominated by the global error of ~1800 2nd-order steps, not by the
        // location (DOPRI's test shows that to 1e-12).
        assert!((t - PI / 2.0).abs() < 2e-7);
        assert!(x[0] <= 0.0);
    }

    #[test]
    fn clone_continues_bit_identically() {
        let f = |_: f64, x: &[f64], dx: &mut [f64]| {
            dx[0] = x[1];
            dx[1] = 50.0 * (1.0 - x[0] * x[0]) * x[1] - x[0];
        };
        let g = |_: f64, x: &[f64], z: &mut [f64]| z[0] = x[0];
        let mut s = sys_ev(f, g);
        let mut a = Integrator::new(Method::TrBdf2, 2, 1, tol(1e-6, 1e-8));
        let (mut t, mut x) = (0.0, [2.0, 0.0]);
        while t < 30.0 {
            if let Advance::Event { .. } = a.advance(&mut s, &mut t, &mut x, 30.0).unwrap() {
                a.restart();
            }
        }
        let mut b = a.clone();
        let (mut tb, mut xb) = (t, x);
        let mut s2 = sys_ev(f, g);
        let rhs_before_clone = s.n_rhs;
        for k in 1..=40 {
            let te = 30.0 + 2.5 * k as f64;
            loop {
                let ra = a.advance(&mut s, &mut t, &mut x, te).unwrap();
                let rb = b.advance(&mut s2, &mut tb, &mut xb, te).unwrap();
                assert_eq!(ra, rb);
                assert_eq!(t.to_bits(), tb.to_bits());
                assert_eq!((x[0].to_bits(), x[1].to_bits()), (xb[0].to_bits(), xb[1].to_bits()));
                assert_eq!(a.step_hint().to_bits(), b.step_hint().to_bits());
                if ra == Advance::Reached {
                    break;
                }
                a.restart();
                b.restart();
            }
        }
        assert_eq!(a.counts(), b.counts());
        assert_eq!(s.n_rhs - rhs_before_clone, s2.n_rhs);
    }

    #[test]
    fn advance_does_not_allocate() {
        let mu = 20.0;
        let mut s = sys_ev(
            move |_: f64, x: &[f64], dx: &mut [f64]| {
                dx[0] = x[1];
                dx[1] = mu * (1.0 - x[0] * x[0]) * x[1] - x[0];
            },
            |_, x: &[f64], z: &mut [f64]| z[0] = x[0],
        );
        let mut integ = Integrator::new(Method::TrBdf2, 2, 1, tol(1e-6, 1e-8));
        let (mut t, mut x) = (0.0, [2.0, 0.0]);
        let before = allocations();
        let mut events = 0;
        while t < 200.0 {
            if let Advance::Event { .. } = integ.advance(&mut s, &mut t, &mut x, 200.0).unwrap() {
                events += 1;
                integ.restart();
            }
        }
        assert_eq!(allocations() - before, 0);
        assert!(events > 4);
    }

    /// A right-hand side whose Jacobian is garbage at every scale: Newton cannot
    /// converge at any step size the time resolution allows.
    #[test]
    fn hopeless_newton_gives_newton_failed() {
        let mut s = sys(|_, x: &[f64], dx: &mut [f64]| dx[0] = 1e10 * (1e10 * x[0]).sin());
        let mut integ = Integrator::new(Method::TrBdf2, 1, 0, tol(1e-6, 1e-6));
        // Start with a normal step size, so that Newton (not the starting
        // step heuristic) is what fails.
        integ.set_step_hint(1e-3);
        let (mut t, mut x) = (1.0, [0.3]);
        let r = integ.advance(&mut s, &mut t, &mut x, 2.0);
        assert!(matches!(r, Err(SolverError::NewtonFailed { .. })), "{r:?}");
        assert_eq!(t, 1.0);
        eprintln!("trbdf2 hopeless Newton: {r:?}, counts {:?}", integ.counts());
    }

    #[test]
    fn nan_gives_not_finite() {
        let mut s = sys(|t: f64, _: &[f64], dx: &mut [f64]| dx[0] = if t > 0.5 { f64::NAN } else { 1.0 });
        let mut integ = Integrator::new(Method::TrBdf2, 1, 0, tol(1e-6, 1e-6));
        let (mut t, mut x) = (0.0, [0.0]);
        let r = integ.advance(&mut s, &mut t, &mut x, 1.0);
        assert!(matches!(r, Err(SolverError::NotFinite { .. })), "{r:?}");
        assert!(t <= 0.5);
    }
}
