//! Dormand-Prince 5(4): explicit embedded Runge-Kutta pair with local
//! extrapolation (the 5th-order solution is propagated), FSAL (the last stage
//! is f at the new point, reused as the first stage of the next step) and a
//! 4th-order continuous extension.
//!
//! Coefficients, error estimate, dense output and starting step are those of
//! Hairer, Norsett & Wanner, *Solving Ordinary Differential Equations I*
//! (2nd ed., Springer 1993), section II.5, Table 5.2 (the method, from Dormand
//! & Prince 1980), section II.6 (dense output, the coefficients of Shampine
//! 1986 as used in their code DOPRI5's `CONTD5`) and section II.4 (step-size
//! control and starting step).

use super::control::{self, Plan};
use super::events::{DenseOutput, Events};
use super::{Advance, OdeSystem, SolverError, Tolerances};

// Nodes.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
// Runge-Kutta matrix.
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
// 5th-order weights (= row 7 of the matrix, hence FSAL).
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// Error weights: 5th-order minus 4th-order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output (DOPRI5's CONTD5).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Order of the local error estimate (of the embedded 4th-order solution): err ~ h^5.
const ERR_ORDER: i32 = 5;
/// Largest ratio new/old step (DOPRI5's default `FAC2`).
const FAC_MAX: f64 = 10.0;
/// Consecutive steps with NaN/inf stages (each cutting the step by 4) before
/// giving up with `NotFinite`.
const MAX_NON_FINITE: u32 = 40;

/// The continuous extension of the last accepted step:
/// `x(t0 + th*h) = r1 + th*(r2 + (1-th)*(r3 + th*(r4 + (1-th)*r5)))`.
#[derive(Debug)]
struct Dense {
    t0: f64,
    h: f64,
    r: [Vec<f64>; 5],
}

crate::clone_reusing!(Dense { t0, h, r });

impl DenseOutput for Dense {
    fn eval(&self, t: f64, out: &mut [f64]) {
        let th = (t - self.t0) / self.h;
        let th1 = 1.0 - th;
        let [r1, r2, r3, r4, r5] = &self.r;
        for i in 0..out.len() {
            out[i] = r1[i] + th * (r2[i] + th1 * (r3[i] + th * (r4[i] + th1 * r5[i])));
        }
    }
}

#[derive(Debug)]
pub struct DormandPrince {
    n: usize,
    tol: Tolerances,
    /// Step size the next step tries; 0 = choose one by `control::initial_step`.
    h: f64,
    /// `k[0]` holds f(t, x) (valid when `have_f0`).
    have_f0: bool,
    /// The last attempt was rejected: do not let the step grow on the next acceptance.
    rejected_last: bool,
    accepted: u64,
    rejected: u64,
    /// Stages k1..k7.
    k: [Vec<f64>; 7],
    /// Stage argument, then the 5th-order solution.
    y_stage: Vec<f64>,
    y_new: Vec<f64>,
    err: Vec<f64>,
    dense: Dense,
    events: Events,
    /// Per state (relative, absolute) tolerance, when set by
    /// [`DormandPrince::with_state_tolerances`]; empty: `tol` for every state.
    state_tol: Vec<(f64, f64)>,
}

crate::clone_reusing!(DormandPrince {
    n,
    tol,
    h,
    have_f0,
    rejected_last,
    accepted,
    rejected,
    k,
    y_stage,
    y_new,
    err,
    dense,
    events,
    state_tol
});

impl DormandPrince {
    pub fn new(n_states: usize, n_events: usize, tol: Tolerances) -> Self {
        let n = n_states;
        let v = || vec![0.0; n];
        DormandPrince {
            n,
            tol: control::sanitize(tol),
            h: 0.0,
            have_f0: false,
            rejected_last: false,
            accepted: 0,
            rejected: 0,
            k: [v(), v(), v(), v(), v(), v(), v()],
            y_stage: v(),
            y_new: v(),
            err: v(),
            dense: Dense { t0: 0.0, h: 1.0, r: [v(), v(), v(), v(), v()] },
            events: Events::new(n, n_events),
            state_tol: Vec::new(),
        }
    }

    /// Holds state i to its own tolerances `tols[i]` = (relative, absolute)
    /// in the error norm, instead of `tol`'s for all (whose `max_step` still
    /// applies, and whose pair still sets the first step's guess). For a
    /// system composed of units with tolerances of their own
    /// (`composite::Composite::integrator`). `tols.len()` must be the number
    /// of states.
    pub fn with_state_tolerances(mut self, tols: &[(f64, f64)]) -> Self {
        assert_eq!(tols.len(), self.n, "one tolerance pair per state");
        self.state_tol = tols
            .iter()
            .map(|&(rel, abs)| {
                let t = control::sanitize(Tolerances { rel, abs, max_step: f64::INFINITY });
                (t.rel, t.abs)
            })
            .collect();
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
            sys.rhs(*t, x, &mut self.k[0]);
            if !control::all_finite(&self.k[0]) {
                return Err(SolverError::NotFinite { t: *t });
            }
            self.have_f0 = true;
        }
        if !(self.h > 0.0 && self.h.is_finite()) {
            let [k0, k1, ..] = &mut self.k;
            self.h = control::initial_step(sys, &self.tol, 5, *t, t_end, x, k0, &mut self.y_stage, k1);
        }

        let mut non_finite = 0u32;
        loop {
            let p = control::plan(*t, t_end, self.h, self.tol.max_step);
            let h_min = control::h_min(*t);
            if !p.last && p.h < h_min {
                return Err(SolverError::StepTooSmall { t: *t, h_min });
            }
            let err = self.try_step(sys, *t, x, &p);
            if !err.is_finite() {
                // NaN/inf in a stage: most often a step far too large for a
                // model with a singularity (exp overflow, ...); retry smaller.
                self.rejected += 1;
                self.rejected_last = true;
                non_finite += 1;
                self.h = 0.25 * p.h;
                if non_finite >= MAX_NON_FINITE || self.h < h_min {
                    return Err(SolverError::NotFinite { t: *t });
                }
                continue;
            }
            non_finite = 0;
            if err > 1.0 {
                self.rejected += 1;
                self.rejected_last = true;
                self.h = control::after_reject(p.h, err, ERR_ORDER);
                if self.h < h_min {
                    return Err(SolverError::StepTooSmall { t: *t, h_min });
                }
                continue;
            }

            // Accepted.
            self.accepted += 1;
            self.h = control::after_accept(&p, err, ERR_ORDER, FAC_MAX, self.rejected_last, self.tol.max_step);
            self.rejected_last = false;
            let t0 = *t;
            if self.events.active() {
                self.build_dense(t0, p.h, x);
            }
            *t = p.t_new;
            x.copy_from_slice(&self.y_new);
            // FSAL: k7 = f(t_new, y_new) is the next step's k1.
            self.k.swap(0, 6);
            if let Some((indicator, te)) = self.events.after_step(sys, &self.dense, t0, p.t_new, x) {
                *t = te;
                x.copy_from_slice(&self.events.x_event);
                self.have_f0 = false;
                return Ok(Advance::Event { indicator });
            }
            if p.t_new == t_end {
                return Ok(Advance::Reached);
            }
        }
    }

    /// One Dormand-Prince step of size `p.h` from (t, x) with `k[0]` = f(t, x):
    /// fills `k[1..7]` and `y_new`, returns the RMS error norm (NaN/inf when a
    /// stage was not finite).
    fn try_step(&mut self, sys: &mut dyn OdeSystem, t: f64, x: &[f64], p: &Plan) -> f64 {
        let h = p.h;
        let n = self.n;
        // Stage times stay within [t, t_new] even after rounding, so rhs is
        // never called beyond t_end.
        let at = |c: f64| (t + c * h).min(p.t_new);
        // Every vector cut to n, so that the loops below run without bounds
        // checks (the same operations in the same order).
        let x = &x[..n];
        let [k1, k2, k3, k4, k5, k6, k7] = &mut self.k;
        let (k1, k2, k3, k4, k5, k6, k7) =
            (&mut k1[..n], &mut k2[..n], &mut k3[..n], &mut k4[..n], &mut k5[..n], &mut k6[..n], &mut k7[..n]);
        let y = &mut self.y_stage[..n];

        for i in 0..n {
            y[i] = x[i] + h * (A21 * k1[i]);
        }
        sys.rhs(at(C2), y, k2);
        for i in 0..n {
            y[i] = x[i] + h * (A31 * k1[i] + A32 * k2[i]);
        }
        sys.rhs(at(C3), y, k3);
        for i in 0..n {
            y[i] = x[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        }
        sys.rhs(at(C4), y, k4);
        for i in 0..n {
            y[i] = x[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        }
        sys.rhs(at(C5), y, k5);
        for i in 0..n {
            y[i] = x[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
        }
        sys.rhs(p.t_new, y, k6);
        let y_new = &mut self.y_new[..n];
        for i in 0..n {
            y_new[i] = x[i] + h * (A71 * k1[i] + A73 * k3[i] + A74 * k4[i] + A75 * k5[i] + A76 * k6[i]);
        }
        sys.rhs(p.t_new, y_new, k7);
        let err = &mut self.err[..n];
        for i in 0..n {
            err[i] = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
        }
        if !control::all_finite(y_new) || !control::all_finite(k7) {
            return f64::NAN;
        }
        if self.state_tol.is_empty() {
            control::rms_norm(&self.tol, err, x, y_new)
        } else {
            control::rms_norm_per_state(&self.state_tol, err, x, y_new)
        }
    }

    /// The continuous extension of the step just accepted (before x and k are
    /// moved on): DOPRI5's `RCONT` arrays.
    fn build_dense(&mut self, t0: f64, h: f64, x: &[f64]) {
        let n = self.n;
        let [k1, _, k3, k4, k5, k6, k7] = &self.k;
        let (k1, k3, k4, k5, k6, k7) = (&k1[..n], &k3[..n], &k4[..n], &k5[..n], &k6[..n], &k7[..n]);
        let [r1, r2, r3, r4, r5] = &mut self.dense.r;
        let (r1, r2, r3, r4, r5) = (&mut r1[..n], &mut r2[..n], &mut r3[..n], &mut r4[..n], &mut r5[..n]);
        let (x, y_new) = (&x[..n], &self.y_new[..n]);
        for i in 0..n {
            let ydiff = y_new[i] - x[i];
            let bspl = h * k1[i] - ydiff;
            r1[i] = x[i];
            r2[i] = ydiff;
            r3[i] = bspl;
            r4[i] = ydiff - h * k7[i] - bspl;
            r5[i] = h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
        }
        self.dense.t0 = t0;
        self.dense.h = h;
    }

    /// Forget f(t, x), the event signs and the step size (see `Integrator::restart`).
    pub fn restart(&mut self) {
        self.h = 0.0;
        self.have_f0 = false;
        self.rejected_last = false;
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
    use std::f64::consts::PI;

    fn tol(rel: f64, abs: f64) -> Tolerances {
        Tolerances { rel, abs, max_step: f64::INFINITY }
    }

    fn integrate(
        method: Method,
        tol: Tolerances,
        f: fn(f64, &[f64], &mut [f64]),
        x0: &[f64],
        t_end: f64,
    ) -> (Vec<f64>, Integrator) {
        let mut s = sys(f);
        let mut integ = Integrator::new(method, x0.len(), 0, tol);
        let mut x = x0.to_vec();
        let mut t = 0.0;
        assert_eq!(integ.advance(&mut s, &mut t, &mut x, t_end), Ok(Advance::Reached));
        assert_eq!(t, t_end);
        (x, integ)
    }

    /// Two decoupled oscillators, the second 1e6 times the first in size.
    fn two_oscillators(_t: f64, x: &[f64], dx: &mut [f64]) {
        dx[0] = x[1];
        dx[1] = -x[0];
        dx[2] = x[3];
        dx[3] = -x[2];
    }

    fn run_per_state(tols: Option<&[(f64, f64)]>) -> (Vec<f64>, (u64, u64)) {
        let mut s = sys(two_oscillators);
        let mut integ = super::DormandPrince::new(4, 0, tol(1e-9, 1e-12));
        if let Some(t) = tols {
            integ = integ.with_state_tolerances(t);
        }
        let (mut x, mut t) = (vec![1.0, 0.0, 1e6, 0.0], 0.0);
        assert_eq!(integ.advance(&mut s, &mut t, &mut x, 2.0 * PI), Ok(Advance::Reached));
        (x, integ.counts())
    }

    #[test]
    fn per_state_tolerances_hold_each_state_to_its_own() {
        // The same pair on every state is the scalar tolerance, bit for bit.
        let same = [(1e-9, 1e-12); 4];
        assert_eq!(run_per_state(Some(&same)), run_per_state(None));
        // The large oscillator loosened to 1e-5: fewer steps (the norm is an
        // RMS, so the tight half still sets most of it: 134 -> 125), the
        // small one still within its own tolerance of cos, sin after a
        // period, the large one off by more than before (1.07e-9 against
        // 7.5e-10 of its size).
        let (x_tight, (steps_tight, _)) = run_per_state(None);
        let loose = [(1e-9, 1e-12), (1e-9, 1e-12), (1e-5, 1e-3), (1e-5, 1e-3)];
        let (x, (steps, _)) = run_per_state(Some(&loose));
        assert!(steps < steps_tight, "{steps} steps against {steps_tight}");
        let small = (x[0] - 1.0).abs().max(x[1].abs());
        assert!(small < 1e-8, "small oscillator off by {small:e}");
        let large = ((x[2] - 1e6).abs().max(x[3].abs())) / 1e6;
        let large_tight = ((x_tight[2] - 1e6).abs().max(x_tight[3].abs())) / 1e6;
        assert!(large > large_tight, "loosened {large:e}, tight {large_tight:e}");
    }

    #[test]
    fn decay_matches_exp() {
        let (x, integ) = integrate(Method::DormandPrince, tol(1e-8, 1e-12), decay, &[1.0], 1.0);
        let err = (x[0] - (-1.0f64).exp()).abs();
        eprintln!("dopri decay rel 1e-8: error {err:e}, steps {:?}", integ.counts());
        assert!(err < 1e-8 * (-1.0f64).exp(), "error {err:e}");
    }

    #[test]
    fn oscillator_ten_periods() {
        let (x, integ) = integrate(Method::DormandPrince, tol(1e-8, 1e-10), oscillator, &[1.0, 0.0], 20.0 * PI);
        // Exact: x = cos t, v = -sin t, so amplitude 1 and phase 0 at t = 20 pi.
        let amp = (x[0].hypot(x[1]) - 1.0).abs();
        let phase = (-x[1]).atan2(x[0]).abs();
        eprintln!(
            "dopri oscillator 10 periods rel 1e-8: amplitude error {amp:e}, phase error {phase:e}, steps {:?}",
            integ.counts()
        );
        assert!(amp < 1e-6 && phase < 1e-6, "amplitude {amp:e} phase {phase:e}");
    }

    /// With fixed steps (huge tolerances, max_step = h, first step = h), the
    /// global error of a 5th-order method scales like h^5: halving h divides
    /// it by about 32.
    #[test]
    fn order_five() {
        let err = |h: f64| {
            let mut s = sys(oscillator);
            let mut integ =
                Integrator::new(Method::DormandPrince, 2, 0, Tolerances { rel: 1e3, abs: 1e3, max_step: h });
            integ.set_step_hint(h);
            let (mut t, mut x) = (0.0, [1.0, 0.0]);
            integ.advance(&mut s, &mut t, &mut x, 2.0).unwrap();
            assert_eq!(integ.counts(), ((2.0 / h) as u64, 0));
            (x[0] - 2.0f64.cos()).hypot(x[1] + 2.0f64.sin())
        };
        let (e1, e2, e3) = (err(1.0 / 8.0), err(1.0 / 16.0), err(1.0 / 32.0));
        eprintln!("dopri fixed-step errors {e1:e} {e2:e} {e3:e}, ratios {} {}", e1 / e2, e2 / e3);
        for r in [e1 / e2, e2 / e3] {
            assert!((26.0..40.0).contains(&r), "ratio {r}");
        }
    }

    #[test]
    fn t_end_exact_and_never_passed() {
        let mut s = sys(oscillator);
        let mut integ = Integrator::new(Method::DormandPrince, 2, 0, tol(1e-6, 1e-9));
        let (mut t, mut x) = (0.0, [1.0, 0.0]);
        // Communication points that are not sums of binary fractions.
        for k in 1..=37 {
            let t_end = k as f64 * 0.1 + 1e-13;
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, t_end), Ok(Advance::Reached));
            assert_eq!(t, t_end);
            assert!(s.t_max <= t_end, "rhs at {} beyond {t_end}", s.t_max);
        }
        // t_end == t: nothing to do.
        let t_now = t;
        assert_eq!(integ.advance(&mut s, &mut t, &mut x, t_now), Ok(Advance::Reached));
        assert_eq!(t, t_now);
    }

    #[test]
    fn max_step_respected() {
        // Loose tolerances would allow steps of ~0.5; max_step 0.01 forces 100.
        let mut s = sys(decay);
        let mut integ =
            Integrator::new(Method::DormandPrince, 1, 0, Tolerances { rel: 1e-3, abs: 1e-3, max_step: 0.01 });
        let (mut t, mut x) = (0.0, [1.0]);
        for k in 1..=10 {
            integ.advance(&mut s, &mut t, &mut x, 0.1 * k as f64).unwrap();
            assert!(integ.step_hint() <= 0.01);
        }
        let (acc, rej) = integ.counts();
        assert!(acc >= 100 && rej == 0, "{acc} steps for 1 s with max_step 0.01, {rej} rejected");
        assert!(acc <= 110, "{acc} steps");
    }

    #[test]
    fn falling_ball_event() {
        let mut s = sys_ev(falling, |_, x: &[f64], z: &mut [f64]| z[0] = x[0]);
        let mut integ = Integrator::new(Method::DormandPrince, 2, 1, tol(1e-8, 1e-10));
        let (mut t, mut x) = (0.0, [10.0, 0.0]);
        assert_eq!(integ.advance(&mut s, &mut t, &mut x, 5.0), Ok(Advance::Event { indicator: 0 }));
        let exact = (2.0 * 10.0 / 9.81f64).sqrt();
        eprintln!("dopri falling ball: event time error {:e}, height {:e}", t - exact, x[0]);
        assert!((t - exact).abs() < 1e-10);
        assert!(x[0] <= 0.0, "the indicator has its new sign at the event");
        assert!(t >= exact - 1e-15 * exact);
    }

    #[test]
    fn cos_zero_at_half_pi() {
        let mut s = sys_ev(oscillator, |_, x: &[f64], z: &mut [f64]| z[0] = x[0]);
        let mut integ = Integrator::new(Method::DormandPrince, 2, 1, tol(1e-10, 1e-12));
        let (mut t, mut x) = (0.0, [1.0, 0.0]);
        assert_eq!(integ.advance(&mut s, &mut t, &mut x, 10.0), Ok(Advance::Event { indicator: 0 }));
        eprintln!("dopri cos zero: event time error {:e}", t - PI / 2.0);
        assert!((t - PI / 2.0).abs() < 1e-10);
        // Continue: next zero at 3 pi / 2.
        integ.restart();
        assert_eq!(integ.advance(&mut s, &mut t, &mut x, 10.0), Ok(Advance::Event { indicator: 0 }));
        assert!((t - 1.5 * PI).abs() < 1e-10, "{}", t - 1.5 * PI);
        assert!(x[0] >= 0.0);
    }

    #[test]
    fn clone_continues_bit_identically() {
        let f = |_: f64, x: &[f64], dx: &mut [f64]| {
            // Van der Pol, mu = 2: nonlinear, so any difference would show.
            dx[0] = x[1];
            dx[1] = 2.0 * (1.0 - x[0] * x[0]) * x[1] - x[0];
        };
        let g = |_: f64, x: &[f64], z: &mut [f64]| z[0] = x[0];
        let mut s = sys_ev(f, g);
        let mut a = Integrator::new(Method::DormandPrince, 2, 1, tol(1e-7, 1e-9));
        let (mut t, mut x) = (0.0, [2.0, 0.0]);
        while t < 3.0 {
            if let Advance::Event { .. } = a.advance(&mut s, &mut t, &mut x, 3.0).unwrap() {
                a.restart();
            }
        }
        let mut b = a.clone();
        let (mut tb, mut xb) = (t, x);
        let mut s2 = sys_ev(f, g);
        for k in 1..=40 {
            let te = 3.0 + 0.25 * k as f64;
            loop {
                let ra = a.advance(&mut s, &mut t, &mut x, te).unwrap();
                let rb = b.advance(&mut s2, &mut tb, &mut xb, te).unwrap();
                assert_eq!(ra, rb);
                assert_eq!(t.to_bits(), tb.to_bits());
                assert_eq!(x[0].to_bits(), xb[0].to_bits());
                assert_eq!(x[1].to_bits(), xb[1].to_bits());
                assert_eq!(a.step_hint().to_bits(), b.step_hint().to_bits());
                if ra == Advance::Reached {
                    break;
                }
            }
        }
        assert_eq!(a.counts(), b.counts());
    }

    /// The same continuation after `restart` + `set_step_hint`, as an FMU state
    /// restore does it: DOPRI keeps no other history than h.
    #[test]
    fn restart_with_hint_continues_bit_identically() {
        let mut s = sys(oscillator);
        let mut a = Integrator::new(Method::DormandPrince, 2, 0, tol(1e-7, 1e-9));
        let (mut t, mut x) = (0.0, [1.0, 0.0]);
        a.advance(&mut s, &mut t, &mut x, 1.3).unwrap();
        let mut b = Integrator::new(Method::DormandPrince, 2, 0, tol(1e-7, 1e-9));
        b.set_step_hint(a.step_hint());
        let (mut tb, mut xb) = (t, x);
        for k in 1..20 {
            let te = 1.3 + 0.37 * k as f64;
            a.advance(&mut s, &mut t, &mut x, te).unwrap();
            b.advance(&mut s, &mut tb, &mut xb, te).unwrap();
            assert_eq!((x[0].to_bits(), x[1].to_bits()), (xb[0].to_bits(), xb[1].to_bits()));
        }
    }

    #[test]
    fn advance_does_not_allocate() {
        let mut s = sys_ev(oscillator, |_, x: &[f64], z: &mut [f64]| {
            z[0] = x[0];
            z[1] = x[1] - 0.5;
        });
        let mut integ = Integrator::new(Method::DormandPrince, 2, 2, tol(1e-8, 1e-10));
        let (mut t, mut x) = (0.0, [1.0, 0.0]);
        let before = allocations();
        let mut events = 0;
        while t < 20.0 {
            if let Advance::Event { .. } = integ.advance(&mut s, &mut t, &mut x, 20.0).unwrap() {
                events += 1;
                integ.restart();
            }
        }
        assert_eq!(allocations() - before, 0);
        assert!(events > 10);
    }

    #[test]
    fn blow_up_gives_step_too_small() {
        // x' = x^2, x(0) = 1: x = 1/(1 - t), singular at t = 1.
        let mut s = sys(|_, x: &[f64], dx: &mut [f64]| dx[0] = x[0] * x[0]);
        let mut integ = Integrator::new(Method::DormandPrince, 1, 0, tol(1e-8, 1e-8));
        let (mut t, mut x) = (0.0, [1.0]);
        let r = integ.advance(&mut s, &mut t, &mut x, 2.0);
        assert!(matches!(r, Err(SolverError::StepTooSmall { .. }) | Err(SolverError::NotFinite { .. })), "{r:?}");
        // The numerical solution's own pole is a little off the exact one.
        assert!(t > 0.99 && t < 1.0 + 1e-6, "stopped at {t}");
    }

    #[test]
    fn nan_gives_not_finite() {
        let mut s = sys(|t: f64, _: &[f64], dx: &mut [f64]| dx[0] = if t > 0.5 { f64::NAN } else { 1.0 });
        let mut integ = Integrator::new(Method::DormandPrince, 1, 0, tol(1e-6, 1e-6));
        let (mut t, mut x) = (0.0, [0.0]);
        let r = integ.advance(&mut s, &mut t, &mut x, 1.0);
        assert!(matches!(r, Err(SolverError::NotFinite { .. })), "{r:?}");
        let (mut t, mut x) = (0.0, [f64::NAN]);
        assert!(matches!(integ.advance(&mut s, &mut t, &mut x, 1.0), Err(SolverError::NotFinite { .. })));
    }
}
