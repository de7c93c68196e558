//! Event location shared by both integrators.
//!
//! The indicators are evaluated at the start of an `advance` after `new` or
//! `restart` ("priming") and at the end of every accepted step. An indicator
//! *crosses* in a step when its value goes from < 0 to >= 0 or from > 0 to <= 0.
//! A value of exactly 0 (or NaN) carries no sign: the sign is taken from the
//! next nonzero value, without an event (an indicator that starts at 0 and
//! moves away does not fire).
//!
//! A crossing is located on the step's dense output with the Illinois method
//! (modified regula falsi: Dowell & Jarratt, BIT 11 (1971) 168-174), which keeps
//! a bracket `[a, b]` with the old sign at `a` and the new sign at `b`. It stops
//! when the bracket is shorter than the time tolerance and reports `b`: the
//! returned (t, x) lies on the far side of the crossing, so the indicator
//! already has its new sign there and evaluating it again at (t, x) gives the
//! same value (the same dense-output arithmetic produced x).
//!
//! With several crossings in one step the earliest is reported (the lowest
//! index on a tie). Other indicators that have crossed at that same point too
//! are kept as *pending* and reported, one per call, by the next `advance`
//! calls without moving, unless `restart` intervenes (then the caller has
//! handled the point and the signs are simply re-evaluated).

use super::OdeSystem;

/// A step's continuous extension: the state at any `t` inside the step.
pub(super) trait DenseOutput {
    fn eval(&self, t: f64, out: &mut [f64]);
}

/// Iterations of the Illinois method before giving up on the tolerance (it is
/// superlinear, and falls back to bisection, so this is far more than needed).
const MAX_ILLINOIS: usize = 200;

#[derive(Debug)]
pub(super) struct Events {
    m: usize,
    /// The indicators have been evaluated at the current point.
    primed: bool,
    /// Indicator values at the current point (start of the next step); their
    /// signs are the signs the next crossing test compares against.
    z_start: Vec<f64>,
    /// Values at the end of the step being checked.
    z_end: Vec<f64>,
    /// Values at a trial point of the root finder.
    z_try: Vec<f64>,
    /// Values at the right end of the current bracket.
    z_right: Vec<f64>,
    /// Values at the earliest located crossing so far.
    z_best: Vec<f64>,
    x_try: Vec<f64>,
    x_right: Vec<f64>,
    /// The state at the located event, valid after `after_step` returned Some.
    pub x_event: Vec<f64>,
    /// Crossed at the current point but not yet reported.
    pending: Vec<bool>,
}

crate::clone_reusing!(Events { m, primed, z_start, z_end, z_try, z_right, z_best, x_try, x_right, x_event, pending });

/// True when an indicator with value `z0` at the step start has crossed zero
/// by the value `z1`.
#[inline]
fn crossed(z0: f64, z1: f64) -> bool {
    (z0 < 0.0 && z1 >= 0.0) || (z0 > 0.0 && z1 <= 0.0)
}

impl Events {
    pub fn new(n_states: usize, n_events: usize) -> Self {
        let m = n_events;
        Events {
            m,
            primed: false,
            z_start: vec![0.0; m],
            z_end: vec![0.0; m],
            z_try: vec![0.0; m],
            z_right: vec![0.0; m],
            z_best: vec![0.0; m],
            x_try: vec![0.0; n_states],
            x_right: vec![0.0; n_states],
            x_event: vec![0.0; n_states],
            pending: vec![false; m],
        }
    }

    /// Whether there are indicators at all (the integrators skip building the
    /// dense output otherwise).
    pub fn active(&self) -> bool {
        self.m > 0
    }

    /// Forget the signs and pending events; they are re-evaluated by `start`.
    pub fn reset(&mut self) {
        self.primed = false;
        self.pending.iter_mut().for_each(|p| *p = false);
    }

    /// At the start of `advance`: prime the signs if needed, or hand out a
    /// pending event (an indicator that crossed at the current point too).
    pub fn start(&mut self, sys: &mut dyn OdeSystem, t: f64, x: &[f64]) -> Option<usize> {
        if self.m == 0 {
            return None;
        }
        if !self.primed {
            sys.event_indicators(t, x, &mut self.z_start);
            self.primed = true;
            return None;
        }
        let k = self.pending.iter().position(|&p| p)?;
        self.pending[k] = false;
        Some(k)
    }

    /// After an accepted step from (t0, .) to (t1, x1): checks for crossings and,
    /// if there are any, locates the earliest on `dense`. Returns the indicator
    /// and the time, with the state in `x_event`; the current point then becomes
    /// the event point. Without a crossing the current point becomes (t1, x1).
    pub fn after_step(
        &mut self,
        sys: &mut dyn OdeSystem,
        dense: &dyn DenseOutput,
        t0: f64,
        t1: f64,
        x1: &[f64],
    ) -> Option<(usize, f64)> {
        if self.m == 0 {
            return None;
        }
        sys.event_indicators(t1, x1, &mut self.z_end);
        if !(0..self.m).any(|i| crossed(self.z_start[i], self.z_end[i])) {
            self.z_start.copy_from_slice(&self.z_end);
            return None;
        }

        // About 1e-12 relative to the time (the spacing of doubles near t is
        // 2.2e-16 |t|, so this is reachable), but finer on very short steps,
        // where the dynamics are fast: never more than 1e-9 of the step.
        let tol = (1e-12 * t1.abs().max(1.0)).min(1e-9 * (t1 - t0)).max(4.0 * f64::EPSILON * t1.abs());

        // Locate each crossing; the earliest wins. An indicator that has not
        // yet crossed at the best point so far crosses later (or crossed and
        // came back, which one step cannot see): skip it. One that crossed
        // less than `tol` before the best point counts as simultaneous: the
        // lower index is reported and the other one is pending there.
        let mut best: Option<(usize, f64)> = None;
        for i in 0..self.m {
            let (b, z_b_i) = match best {
                None => (t1, self.z_end[i]),
                Some((_, tb)) => (tb, self.z_best[i]),
            };
            if !crossed(self.z_start[i], z_b_i) {
                continue;
            }
            match best {
                None => {
                    self.x_right.copy_from_slice(x1);
                    self.z_right.copy_from_slice(&self.z_end);
                }
                Some(_) => {
                    self.x_right.copy_from_slice(&self.x_event);
                    self.z_right.copy_from_slice(&self.z_best);
                }
            }
            let ti = self.illinois(sys, dense, i, t0, b, tol);
            if best.is_none_or(|(_, tb)| ti < tb - tol) {
                best = Some((i, ti));
                self.x_event.copy_from_slice(&self.x_right);
                self.z_best.copy_from_slice(&self.z_right);
            }
        }
        let (k, te) = best?;
        for j in 0..self.m {
            self.pending[j] = j != k && crossed(self.z_start[j], self.z_best[j]);
        }
        self.z_start.copy_from_slice(&self.z_best);
        Some((k, te))
    }

    /// The Illinois method on `g(t) = s * z_i(t)`, `s` the sign at `a`, so that
    /// `g(a) > 0` and `g(b) <= 0` ("crossed"). On entry `x_right`/`z_right`
    /// hold the state and values at `b`; on return they hold them at the
    /// returned time.
    #[allow(clippy::too_many_arguments)]
    fn illinois(
        &mut self,
        sys: &mut dyn OdeSystem,
        dense: &dyn DenseOutput,
        i: usize,
        t0: f64,
        t_b: f64,
        tol: f64,
    ) -> f64 {
        let s = if self.z_start[i] > 0.0 { 1.0 } else { -1.0 };
        let (mut a, mut ga) = (t0, s * self.z_start[i]);
        let (mut b, mut gb) = (t_b, s * self.z_right[i]);
        // Which end the last iteration replaced: +1 = a, -1 = b.
        let mut last = 0;
        for _ in 0..MAX_ILLINOIS {
            if b - a <= tol {
                break;
            }
            // Secant through (a, ga), (b, gb); gb - ga < 0 since gb <= 0 < ga.
            let mut c = b - gb * (b - a) / (gb - ga);
            if !(c > a && c < b) {
                c = 0.5 * (a + b);
                if !(c > a && c < b) {
                    break; // a and b are adjacent doubles
                }
            }
            dense.eval(c, &mut self.x_try);
            sys.event_indicators(c, &self.x_try, &mut self.z_try);
            let gc = s * self.z_try[i];
            if gc <= 0.0 {
                b = c;
                gb = gc;
                self.x_right.copy_from_slice(&self.x_try);
                self.z_right.copy_from_slice(&self.z_try);
                if last == -1 {
                    ga *= 0.5; // a kept twice: Illinois halving
                }
                last = -1;
            } else {
                // Also NaN values land here: they shrink the bracket from the
                // left, and the midpoint fallback keeps the loop finite.
                a = c;
                ga = gc;
                if last == 1 {
                    gb *= 0.5;
                }
                last = 1;
            }
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_support::*;
    use super::super::{Advance, Integrator, Method, Tolerances};

    const METHODS: [Method; 2] = [Method::DormandPrince, Method::TrBdf2];

    fn tol() -> Tolerances {
        Tolerances { rel: 1e-8, abs: 1e-10, max_step: f64::INFINITY }
    }

    fn ramp(_: f64, _: &[f64], dx: &mut [f64]) {
        dx[0] = 1.0;
    }

    /// x = t; indicators x - 0.3 and x - 0.2 both cross in one step [0, 1]:
    /// the earlier one (index 1) comes first, then the other one on the next
    /// call, which only re-checks the rest of the step.
    #[test]
    fn two_crossings_in_one_step_earlier_first() {
        for m in METHODS {
            let mut s = sys_ev(ramp, |_, x: &[f64], z: &mut [f64]| {
                z[0] = x[0] - 0.3;
                z[1] = x[0] - 0.2;
            });
            let mut integ = Integrator::new(m, 1, 2, tol());
            integ.set_step_hint(1.0);
            let (mut t, mut x) = (0.0, [0.0]);
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 1.0), Ok(Advance::Event { indicator: 1 }), "{m:?}");
            assert_eq!(integ.counts(), (1, 0), "{m:?}: both crossings in one step");
            assert!((t - 0.2).abs() < 1e-12 && x[0] >= 0.2, "{m:?}: {t}");
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 1.0), Ok(Advance::Event { indicator: 0 }), "{m:?}");
            assert!((t - 0.3).abs() < 1e-12 && x[0] >= 0.3, "{m:?}: {t}");
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 1.0), Ok(Advance::Reached), "{m:?}");
            assert_eq!(t, 1.0);
            assert!((x[0] - 1.0).abs() < 1e-14);
        }
    }

    /// Two indicators crossing at the same time: the lower index is reported,
    /// the other one by the next call, without moving.
    #[test]
    fn simultaneous_crossings_reported_one_by_one() {
        for m in METHODS {
            let mut s = sys_ev(ramp, |_, x: &[f64], z: &mut [f64]| {
                z[0] = 0.5 - x[0];
                z[1] = x[0] - 0.5;
            });
            let mut integ = Integrator::new(m, 1, 2, tol());
            let (mut t, mut x) = (0.0, [0.0]);
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 1.0), Ok(Advance::Event { indicator: 0 }), "{m:?}");
            let t_event = t;
            assert!((t - 0.5).abs() < 1e-12, "{m:?}: {t}");
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 1.0), Ok(Advance::Event { indicator: 1 }), "{m:?}");
            assert_eq!(t, t_event);
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 1.0), Ok(Advance::Reached), "{m:?}");
        }
    }

    /// A bouncing ball (restitution 0.8) handled as the framework does: at each
    /// event the state is changed and the integrator restarted. Closed form:
    /// first impact at sqrt(2 h0 / g), then flights of 2 v_k / g with
    /// v_k = 0.8^k sqrt(2 g h0).
    #[test]
    fn bouncing_ball_restart_continues() {
        let g = 9.81;
        for m in METHODS {
            let mut s = sys_ev(falling, |_, x: &[f64], z: &mut [f64]| z[0] = x[0]);
            let mut integ = Integrator::new(m, 2, 1, tol());
            let (mut t, mut x) = (0.0, [10.0, 0.0]);
            let v1 = (2.0 * g * 10.0f64).sqrt();
            let mut expected = v1 / g;
            let mut v = v1;
            for bounce in 0..6 {
                assert_eq!(integ.advance(&mut s, &mut t, &mut x, 100.0), Ok(Advance::Event { indicator: 0 }), "{m:?}");
                assert!((t - expected).abs() < 1e-9, "{m:?} bounce {bounce}: {t} vs {expected}");
                // Put the ball on the ground: an indicator at exactly 0 has
                // no sign, so lifting off is no event.
                x[0] = 0.0;
                x[1] *= -0.8;
                integ.restart();
                v *= 0.8;
                expected += 2.0 * v / g;
            }
            eprintln!("{m:?} bouncing ball: 6th impact at {t}, error {:e}", t - (expected - 2.0 * v / g));
        }
    }

    #[test]
    fn indicator_starting_at_zero_does_not_fire() {
        for m in METHODS {
            // z = x = t: zero at the start, then positive.
            let mut s = sys_ev(ramp, |_, x: &[f64], z: &mut [f64]| {
                z[0] = x[0];
                z[1] = -x[0];
            });
            let mut integ = Integrator::new(m, 1, 2, tol());
            let (mut t, mut x) = (0.0, [0.0]);
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 1.0), Ok(Advance::Reached), "{m:?}");
            // x = sin t: zero at the start, positive, then crosses at pi.
            let mut s = sys_ev(oscillator, |_, x: &[f64], z: &mut [f64]| z[0] = x[0]);
            let mut integ = Integrator::new(m, 2, 1, tol());
            let (mut t, mut x) = (0.0, [0.0, 1.0]);
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 5.0), Ok(Advance::Event { indicator: 0 }), "{m:?}");
            assert!((t - std::f64::consts::PI).abs() < 1e-5, "{m:?}: {t}");
        }
    }

    /// A crossing exactly at t_end is an event at t_end; the next call to the
    /// same t_end is then Reached.
    #[test]
    fn crossing_at_t_end() {
        for m in METHODS {
            let mut s = sys_ev(ramp, |t: f64, _: &[f64], z: &mut [f64]| z[0] = t - 1.0);
            let mut integ = Integrator::new(m, 1, 1, tol());
            let (mut t, mut x) = (0.0, [0.0]);
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 1.0), Ok(Advance::Event { indicator: 0 }), "{m:?}");
            assert_eq!(t, 1.0);
            integ.restart();
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 1.0), Ok(Advance::Reached), "{m:?}");
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 2.0), Ok(Advance::Reached), "{m:?}");
            assert_eq!(t, 2.0);
        }
    }

    /// A unit without states but with time indicators. Without states there
    /// is no error to limit the step: a whole advance is one step (unless
    /// max_step says otherwise), so each indicator must change sign at most
    /// once per step to be seen.
    #[test]
    fn no_states_time_indicators() {
        for m in METHODS {
            let mut s = sys_ev(
                |_, _: &[f64], _: &mut [f64]| {},
                |t: f64, _: &[f64], z: &mut [f64]| {
                    z[0] = t - 1.9;
                    z[1] = 0.7 - t;
                },
            );
            let mut integ = Integrator::new(m, 0, 2, tol());
            let (mut t, mut x) = (0.0, []);
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 3.0), Ok(Advance::Event { indicator: 1 }), "{m:?}");
            assert!((t - 0.7).abs() < 1e-12, "{m:?}: {t}");
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 3.0), Ok(Advance::Event { indicator: 0 }), "{m:?}");
            assert!((t - 1.9).abs() < 1e-12, "{m:?}: {t}");
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 3.0), Ok(Advance::Reached), "{m:?}");
            assert_eq!(t, 3.0);
        }
    }

    /// NaN indicators carry no sign: no event, no panic.
    #[test]
    fn nan_indicator_is_ignored() {
        for m in METHODS {
            let mut s =
                sys_ev(ramp, |t: f64, _: &[f64], z: &mut [f64]| z[0] = if t > 0.3 { f64::NAN } else { t - 0.5 });
            let mut integ = Integrator::new(m, 1, 1, tol());
            let (mut t, mut x) = (0.0, [0.0]);
            assert_eq!(integ.advance(&mut s, &mut t, &mut x, 1.0), Ok(Advance::Reached), "{m:?}");
        }
    }
}
